//! `flashplan ik`: one pose (`--pose x y z roll pitch yaw`) or a file of poses (`--poses`).
use crate::error::CliResult;
use std::path::PathBuf;

use clap::Args;
use flashplan_robot::ik::{solve_ik, IkAnswer, IkOptions};
use flashplan_robot::model::joint_vector;
use flashplan_robot::spatial::Pose;
use flashplan_robot::state::poses_from_json;
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::{CollisionChecker, Scene};

use crate::{read_text, write_output, RobotArgs};

#[derive(Args)]
#[command(group = clap::ArgGroup::new("target").required(true).args(["pose", "poses"]))]
pub struct IkArgs {
    /// Target pose: x y z roll pitch yaw (m, rad; R = Rz(yaw) Ry(pitch) Rx(roll)).
    #[arg(long, num_args = 6, value_names = ["X", "Y", "Z", "ROLL", "PITCH", "YAW"], allow_negative_numbers = true)]
    pose: Option<Vec<f64>>,
    /// JSON list of {"position": [3], "rpy": [3]} or {"position": [3], "rotation": [3 rows]}.
    #[arg(long)]
    poses: Option<PathBuf>,
    /// Seed configuration (7 values; default: the ready configuration). The nearest solution wins.
    #[arg(long, num_args = 7, allow_negative_numbers = true)]
    seed_q: Option<Vec<f64>>,
    /// Kinematics only: accept solutions in collision.
    #[arg(long)]
    ignore_collisions: bool,
    /// Return up to N distinct solutions (sorted by distance to the seed) instead of one.
    #[arg(long, default_value_t = 1)]
    solutions: usize,
    /// Floor height for the collision test (default: just below the base).
    #[arg(long)]
    floor_z: Option<f64>,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

/// Solves one pose and returns the output object; input problems are errors naming `path`.
fn solve_one(
    robot: &RobotModel,
    checker: Option<&CollisionChecker>,
    target: &Pose,
    seed: &JointVector,
    options: &IkOptions,
    path: &str,
) -> CliResult<IkAnswer> {
    let result = solve_ik(robot, target, seed, options, |q| checker.is_none_or(|c| c.is_valid(q)))
        .map_err(|e| format!("{path}: {e}"))?;
    Ok(IkAnswer::of(robot, target, &result, options.solutions > 1))
}

pub fn run(args: IkArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    if args.solutions == 0 {
        return Err("--solutions must be at least 1".into());
    }
    let seed = match &args.seed_q {
        Some(v) => joint_vector("--seed-q", v)?,
        None => robot.ready_configuration,
    };
    robot.check_configuration("--seed-q", &seed)?;
    let floor_z = args.floor_z.unwrap_or(robot.default_floor_z);
    let checker =
        if args.ignore_collisions { None } else { Some(CollisionChecker::new(&robot, &Scene::empty(floor_z))?) };
    let options = IkOptions { solutions: args.solutions, ..IkOptions::default() };
    let text = if let Some(p) = &args.pose {
        let target = Pose::from_xyz_rpy([p[0], p[1], p[2]], [p[3], p[4], p[5]]);
        if p.iter().any(|v| !v.is_finite()) {
            return Err("--pose: values must be finite".into());
        }
        serde_json::to_string_pretty(&solve_one(&robot, checker.as_ref(), &target, &seed, &options, "--pose")?)
    } else {
        let path = args.poses.as_ref().expect("clap requires --pose or --poses");
        let text = read_text(path)?;
        let poses = poses_from_json(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut out = Vec::with_capacity(poses.len());
        for (i, target) in poses.iter().enumerate() {
            out.push(solve_one(&robot, checker.as_ref(), target, &seed, &options, &format!("poses[{i}]"))?);
        }
        let ok = out.iter().filter(|r| r.success).count();
        eprintln!("{ok}/{} poses solved", out.len());
        serde_json::to_string_pretty(&out)
    }
    .expect("json");
    write_output(&args.out, &text)
}
