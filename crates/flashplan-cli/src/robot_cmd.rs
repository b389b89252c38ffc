//! `flashplan robot eval` and `flashplan robot info`.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;

use clap::{Args, Subcommand};
use flashplan_robot::dynamics::{aba, crba, gravity, nonlinear_effects, rnea, DynamicsWorkspace};
use flashplan_robot::kinematics::{
    end_effector_jacobian, end_effector_pose, forward_kinematics, link_origins, FramePoses,
};
use flashplan_robot::model::joint_vector;
use serde_json::{json, Value};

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

fn field(state: &Value, index: usize, name: &str) -> CliResult<flashplan_robot::JointVector> {
    let path = format!("states[{index}].{name}");
    let v = state.get(name).ok_or_else(|| CliError::from(format!("{path}: missing")))?;
    let arr = v.as_array().ok_or_else(|| CliError::from(format!("{path}: expected a list of 7 numbers")))?;
    let nums = arr
        .iter()
        .enumerate()
        .map(|(k, x)| x.as_f64().ok_or_else(|| CliError::from(format!("{path}[{k}]: expected a number, got {x}"))))
        .collect::<CliResult<Vec<f64>>>()?;
    Ok(joint_vector(&path, &nums)?)
}

/// A matrix as a JSON list of rows.
fn rows(n_rows: usize, n_cols: usize, at: impl Fn(usize, usize) -> f64) -> Value {
    json!((0..n_rows).map(|r| (0..n_cols).map(|c| at(r, c)).collect::<Vec<f64>>()).collect::<Vec<_>>())
}

fn eval(args: EvalArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let text = read_text(&args.states)?;
    let parsed: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: malformed JSON: {e}", args.states.display()))?;
    let list = parsed
        .as_array()
        .ok_or_else(|| CliError::from(format!("{}: expected a JSON list of states", args.states.display())))?;
    if list.is_empty() {
        return Err(format!("{}: the list of states is empty", args.states.display()).into());
    }
    let mut ws = DynamicsWorkspace::default();
    let mut poses = FramePoses::default();
    let mut out = Vec::with_capacity(list.len());
    for (i, s) in list.iter().enumerate() {
        if !s.is_object() {
            return Err(format!("states[{i}]: expected an object").into());
        }
        let q = field(s, i, "q")?;
        robot.check_configuration(&format!("states[{i}].q"), &q)?;
        let qd = field(s, i, "qd")?;
        let qdd = field(s, i, "qdd")?;
        let tau = field(s, i, "tau")?;
        let tau_rnea = rnea(&robot, &mut ws, &q, &qd, &qdd);
        let g = gravity(&robot, &mut ws, &q);
        let nle = nonlinear_effects(&robot, &mut ws, &q, &qd);
        let qdd_aba = aba(&robot, &mut ws, &q, &qd, &tau).map_err(|e| format!("states[{i}]: {e}"))?;
        let m = *crba(&robot, &mut ws, &q);
        forward_kinematics(&robot, &q, &mut poses);
        let ee = end_effector_pose(&robot, &poses);
        let jac = end_effector_jacobian(&robot, &poses);
        let origins: Vec<[f64; 3]> = link_origins(&robot, &poses).iter().map(|o| [o.x, o.y, o.z]).collect();
        out.push(json!({
            "tau_rnea": tau_rnea,
            "gravity": g,
            "mass_matrix": rows(7, 7, |r, c| m[(r, c)]),
            "nle": nle,
            "qdd_aba": qdd_aba,
            "ee_position": [ee.position.x, ee.position.y, ee.position.z],
            "ee_rotation": rows(3, 3, |r, c| ee.rotation[(r, c)]),
            "ee_jacobian": rows(6, 7, |r, c| jac[(r, c)]),
            "link_origins": origins,
        }));
    }
    write_output(&args.out, &serde_json::to_string_pretty(&out).expect("json"))
}

fn info(args: InfoArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    if args.robot.robot_dir.is_none() {
        crate::print_warnings(&robot);
    }
    let bodies: Vec<Value> = robot
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| json!({"joint": robot.joints[i].name, "mass": b.mass, "com": [b.com.x, b.com.y, b.com.z]}))
        .collect();
    let info = json!({
        "name": robot.name,
        "end_effector": robot.end_effector.name(),
        "limits": robot.limit_profile.name(),
        "moving_mass_kg": robot.total_mass(),
        "bodies": bodies,
        "position_limits": robot.joints.iter().map(|j| [j.lower, j.upper]).collect::<Vec<_>>(),
        "velocity_limits": robot.velocity_limits,
        "effort_limits": robot.effort_limits,
        "collision_spheres": robot.spheres.len(),
        "collision_groups": robot.collision_groups,
        "self_collision_pairs": robot.self_collision_pairs.len(),
        // Proved never to touch within the position limits; verdicts skip them.
        "separated_self_pairs": robot.separated_self_pairs.iter().map(|&((a, b), clearance)| json!({
            "pair": [&robot.collision_groups[a], &robot.collision_groups[b]], "min_clearance_m": clearance,
        })).collect::<Vec<_>>(),
        "default_floor_z": robot.default_floor_z,
        "ready_configuration": robot.ready_configuration,
        "warnings": robot.warnings,
    });
    println!("{}", serde_json::to_string_pretty(&info).expect("json"));
    Ok(())
}
