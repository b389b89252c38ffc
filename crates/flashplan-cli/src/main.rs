//! `flashplan`: the command-line face of the FlashPlan toolkit.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use error::CliResult;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

mod bench_cmd;
mod bench_mbm_cmd;
#[cfg(feature = "train")]
mod bench_network_cmd;
mod bench_planners_cmd;
mod bench_soak_cmd;
mod catch_cmd;
mod dataset_cmd;
mod error;
mod figures_cmd;
mod ik_cmd;
mod import_cmd;
mod network_cmd;
mod plan_cmd;
mod plot;
mod report_cmd;
mod robot_cmd;
mod scene_cmd;
mod timing_cmd;
#[cfg(feature = "train")]
mod train_cmd;
mod view_cmd;

/// Motion planning for time-critical manipulation with a 7-DoF Franka Panda.
#[derive(Parser)]
#[command(name = "flashplan", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options shared by every command that touches the robot.
#[derive(Args, Clone, Debug)]
pub struct RobotArgs {
    /// End effector mounted on the flange: none, hand or catcher.
    #[arg(long, default_value = "catcher", value_parser = parse_end_effector)]
    pub end_effector: EndEffector,
    /// Velocity/torque limit profile: paper or franka.
    #[arg(long, default_value = "paper", value_parser = parse_limits)]
    pub limits: LimitProfile,
    /// Directory with panda.json and the URDFs (default: the embedded robot/ description).
    #[arg(long)]
    pub robot_dir: Option<PathBuf>,
}

/// clap's parser for `--end-effector` (its errors are clap's usage messages).
fn parse_end_effector(s: &str) -> Result<EndEffector, String> {
    s.parse()
}

/// The model's load warnings on stderr.
pub fn print_warnings(model: &RobotModel) {
    for w in &model.warnings {
        eprintln!("warning: {w}");
    }
}

/// clap's parser for `--limits`.
fn parse_limits(s: &str) -> Result<LimitProfile, String> {
    s.parse()
}

impl RobotArgs {
    /// Loads the model. A description given with --robot-dir reports its warnings on stderr;
    /// the shipped one's are known and listed by `robot info`.
    pub fn load(&self) -> CliResult<RobotModel> {
        let model = match &self.robot_dir {
            Some(dir) => RobotModel::from_files(dir, self.end_effector, self.limits),
            None => RobotModel::panda(self.end_effector, self.limits),
        }?;
        if self.robot_dir.is_some() {
            print_warnings(&model);
        }
        Ok(model)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Generate random-boxes-v1 (SPEC 2) or random-primitives-v1 queries into a query file.
    Scenes(scene_cmd::ScenesArgs),
    /// Check the start, goal and straight segment of every query in a query file.
    Validate(scene_cmd::ValidateArgs),
    /// Robot model tools: dynamics and kinematics evaluation, model summary.
    Robot {
        #[command(subcommand)]
        command: robot_cmd::RobotCommand,
    },
    /// Inverse kinematics for one pose or a file of poses.
    Ik(ik_cmd::IkArgs),
    /// Plan every query of a query file with one planner (classical or learned).
    Plan(plan_cmd::PlanArgs),
    /// Torque-constrained time scaling (T*) of every path in a results file.
    Timing(timing_cmd::TimingArgs),
    /// Ball catching with several planners on the same throws: Table I (SPEC 6).
    Catch(Box<catch_cmd::CatchArgs>),
    /// Expert datasets for the FlashPlan network (SPEC 4).
    Dataset {
        #[command(subcommand)]
        command: dataset_cmd::DatasetCommand,
    },
    /// Train the FlashPlan network on a dataset (SPEC 4).
    #[cfg(feature = "train")]
    Train(train_cmd::TrainArgs),
    /// Evaluate a FlashPlan model on a dataset split or a query file.
    Eval(network_cmd::EvalArgs),
    /// Re-tune a model's straight-line and detour thresholds on a dataset's validation split
    /// (what `train` does after its last epoch), rewriting its config.json.
    Tune(network_cmd::TuneArgs),
    /// Regenerate Fig. 4-7 and Table I into one directory with an index.md.
    Report(report_cmd::ReportArgs),
    /// The paper's figures 5-7 as PNG files.
    Figures {
        #[command(subcommand)]
        command: figures_cmd::FiguresCommand,
    },
    /// One query's plan as an HTML page that plays it in 3D (robot spheres, boxes, collisions).
    View(view_cmd::ViewArgs),
    /// Timing loops for the hot paths (JSON out), used with the peer scripts in bench/peers/.
    Bench {
        #[command(subcommand)]
        command: bench_cmd::BenchCommand,
    },
    /// Convert another benchmark's problems to query files (MotionBenchMaker).
    Import {
        #[command(subcommand)]
        command: import_cmd::ImportCommand,
    },
}

fn main() -> ExitCode {
    // Output piped into a reader that stops early (`| head`) ends the process quietly, as for
    // other Unix tools, instead of a panic in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Scenes(a) => scene_cmd::scenes(a),
        Command::Validate(a) => scene_cmd::validate(a),
        Command::Robot { command } => robot_cmd::run(command),
        Command::Ik(a) => ik_cmd::run(a),
        Command::Plan(a) => plan_cmd::run_plan(a),
        Command::Timing(a) => timing_cmd::run(a),
        Command::Catch(a) => catch_cmd::run(*a),
        Command::Dataset { command } => dataset_cmd::run(command),
        #[cfg(feature = "train")]
        Command::Train(a) => train_cmd::run_train(a),
        Command::Eval(a) => network_cmd::run_eval(a),
        Command::Tune(a) => network_cmd::run_tune(a),
        Command::Report(a) => report_cmd::run(a),
        Command::Figures { command } => figures_cmd::run(command),
        Command::View(a) => view_cmd::run(a),
        Command::Bench { command } => bench_cmd::run(command),
        Command::Import { command } => import_cmd::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// Reads a whole file with an error naming it.
pub fn read_text(path: &std::path::Path) -> CliResult<String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if text.trim().is_empty() {
        return Err(format!("{}: the file is empty", path.display()).into());
    }
    Ok(text)
}

/// Writes `text` to `out`, or stdout when `out` is None.
pub fn write_output(out: &Option<PathBuf>, text: &str) -> CliResult<()> {
    match out {
        Some(p) => Ok(flashplan_scene::io::write_atomic(p, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", p.display()))?),
        None => {
            println!("{text}");
            Ok(())
        }
    }
}
