//! `flashplan robot eval` and `flashplan robot info`.
use crate::error::CliResult;
use std::path::PathBuf;

use clap::{Args, Subcommand};
use flashplan_robot::dynamics::DynamicsWorkspace;
use flashplan_robot::kinematics::FramePoses;
use flashplan_robot::state::{evaluate, states_from_json};

use crate::{read_text, write_output, RobotArgs};

#[derive(Subcommand)]
pub enum RobotCommand {
    /// Evaluate dynamics and kinematics on a JSON list of {"q", "qd", "qdd", "tau"} states.
    Eval(EvalArgs),
    /// Print a summary of the loaded model (masses, limits, spheres, warnings).
    Info(InfoArgs),
}

#[derive(Args)]
pub struct EvalArgs {
    /// JSON list of {"q": [7], "qd": [7], "qdd": [7], "tau": [7]}.
    #[arg(long)]
    states: PathBuf,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Args)]
pub struct InfoArgs {
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run(cmd: RobotCommand) -> CliResult<()> {
    match cmd {
        RobotCommand::Eval(a) => eval(a),
        RobotCommand::Info(a) => info(a),
    }
}

fn eval(args: EvalArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let text = read_text(&args.states)?;
    let states = states_from_json(&text).map_err(|e| format!("{}: {e}", args.states.display()))?;
    let mut ws = DynamicsWorkspace::default();
    let mut poses = FramePoses::default();
    let out = states
        .iter()
        .enumerate()
        .map(|(i, s)| evaluate(&robot, &mut ws, &mut poses, s, i))
        .collect::<Result<Vec<_>, _>>()?;
    write_output(&args.out, &serde_json::to_string_pretty(&out).expect("json"))
}

fn info(args: InfoArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    if args.robot.robot_dir.is_none() {
        crate::print_warnings(&robot);
    }
    let info = robot.info();
    println!("{}", serde_json::to_string_pretty(&info).expect("json"));
    Ok(())
}
