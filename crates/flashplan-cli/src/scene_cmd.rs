//! `flashplan scenes` and `flashplan validate`.
use std::path::PathBuf;

use clap::Args;
use flashplan_scene::{generate_queries, CollisionChecker, QueryFile, RandomBoxesV1, Scene};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use crate::RobotArgs;

#[derive(Args)]
pub struct ScenesArgs {
    /// Number of queries.
    #[arg(long)]
    count: usize,
    /// Seed: the same seed gives the same file on every machine and thread count.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output query file.
    #[arg(long)]
    out: PathBuf,
    /// Floor height (default: just below the robot's base sphere).
    #[arg(long)]
    floor_z: Option<f64>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {per_sec} ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

pub fn scenes(args: ScenesArgs) -> Result<(), String> {
    if args.count == 0 {
        return Err("--count must be at least 1".into());
    }
    let robot = args.robot.load()?;
    let floor_z = args.floor_z.unwrap_or(robot.default_floor_z);
    if !floor_z.is_finite() {
        return Err("--floor-z must be finite".into());
    }
    let bar = progress_bar(args.count as u64, "scenes");
    let file = generate_queries(
        &RandomBoxesV1::default(),
        &robot,
        floor_z,
        args.count,
        args.seed,
        &|| bar.inc(1),
    )
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    file.write(&args.out).map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {} random-boxes-v1 queries (seed {}, end effector {}, floor_z {:.4}) to {}",
        args.count,
        args.seed,
        robot.end_effector,
        floor_z,
        args.out.display()
    );
    Ok(())
}

#[derive(Args)]
pub struct ValidateArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn validate(args: ValidateArgs) -> Result<(), String> {
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries).map_err(|e| e.to_string())?;
    let mut checker =
        CollisionChecker::new(&robot, &Scene::empty(file.floor_z)).map_err(|e| e.to_string())?;
    let (mut init_ok, mut goal_ok, mut line_ok) = (0, 0, 0);
    for q in &file.queries {
        checker.set_scene(&q.scene(file.floor_z));
        let mut errors = Vec::new();
        for (field, v) in [("q_init", &q.q_init), ("q_goal", &q.q_goal)] {
            if let Err(e) = robot.check_configuration(field, v) {
                errors.push(format!("query {}: {e}", q.id));
            }
        }
        let init = checker.is_valid(&q.q_init);
        let goal = checker.is_valid(&q.q_goal);
        let line = init && goal && checker.is_interior_valid(&q.q_init, &q.q_goal);
        init_ok += init as usize;
        goal_ok += goal as usize;
        line_ok += line as usize;
        let mut row = json!({"id": q.id, "q_init_valid": init, "q_goal_valid": goal, "straight_line_valid": line});
        if !errors.is_empty() {
            row["errors"] = json!(errors);
        }
        println!("{row}");
    }
    let n = file.queries.len();
    println!(
        "{}",
        json!({"summary": {"queries": n, "q_init_valid": init_ok, "q_goal_valid": goal_ok,
               "straight_line_valid": line_ok, "end_effector": robot.end_effector.name(),
               "limits": robot.limit_profile.name(), "floor_z": file.floor_z,
               "motion_resolution_rad": checker.resolution()}})
    );
    eprintln!(
        "{n} queries: q_init valid {init_ok}, q_goal valid {goal_ok}, straight line valid {line_ok} \
         (end effector {}, resolution {} rad max-norm)",
        robot.end_effector,
        checker.resolution()
    );
    Ok(())
}
