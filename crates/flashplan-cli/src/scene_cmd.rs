//! `flashplan scenes` and `flashplan validate`.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;

use clap::Args;
use flashplan_planning::path;
use flashplan_planning::results::{read_results, ResultEntry};
use flashplan_robot::JointVector;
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

/// The CLI's progress bars for the library's runs.
#[derive(Default)]
pub struct Bars(Option<indicatif::ProgressBar>);

impl flashplan_planning::progress::Progress for Bars {
    fn start(&mut self, what: &str, total: u64) {
        self.0 = Some(progress_bar(total, what));
    }
    fn advance(&mut self, steps: u64) {
        if let Some(b) = &self.0 {
            b.inc(steps);
        }
    }
    fn finish(&mut self) {
        if let Some(b) = self.0.take() {
            b.finish_and_clear();
        }
    }
}

pub fn scenes(args: ScenesArgs) -> CliResult<()> {
    if args.count == 0 {
        return Err("--count must be at least 1".into());
    }
    let robot = args.robot.load()?;
    let floor_z = args.floor_z.unwrap_or(robot.default_floor_z);
    if !floor_z.is_finite() {
        return Err("--floor-z must be finite".into());
    }
    let bar = progress_bar(args.count as u64, "scenes");
    let file = generate_queries(&RandomBoxesV1::default(), &robot, floor_z, args.count, args.seed, &|| bar.inc(1))?;
    bar.finish_and_clear();
    file.write(&args.out)?;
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
    /// A results file (from any planner) to check against the queries instead: per id
    /// path_valid, executed_curve_valid, starts_at_q_init, ends_at_q_goal.
    #[arg(long)]
    results: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn validate(args: ValidateArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    let mut checker = CollisionChecker::new(&robot, &Scene::empty(file.floor_z))?;
    if let Some(results) = &args.results {
        return validate_results(&file, &mut checker, results);
    }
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

/// The entries of a results file.
pub fn parse_results(path: &std::path::Path) -> CliResult<Vec<ResultEntry>> {
    Ok(read_results(path)?)
}

fn validate_results(file: &QueryFile, checker: &mut CollisionChecker, results: &std::path::Path) -> CliResult<()> {
    let entries = parse_results(results)?;
    let by_id: std::collections::HashMap<u64, &flashplan_scene::Query> =
        file.queries.iter().map(|q| (q.id, q)).collect();
    let close = |a: &JointVector, b: &JointVector| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6);
    let (mut n_success, mut n_path, mut n_curve, mut n_ends) = (0, 0, 0, 0);
    for e in &entries {
        let q =
            by_id.get(&e.id).ok_or_else(|| CliError::from(format!("results: id {} is not in the query file", e.id)))?;
        checker.set_scene(&q.scene(file.floor_z));
        let has_path = e.success && !e.path.is_empty();
        let path_valid = has_path && path::is_polyline_valid(checker, &e.path);
        let curve_valid = has_path && e.executed().map(|c| c.is_valid(checker)).unwrap_or(false);
        let starts = has_path && close(&e.path[0], &q.q_init);
        let ends = has_path && close(&e.path[e.path.len() - 1], &q.q_goal);
        n_success += e.success as usize;
        n_path += path_valid as usize;
        n_curve += curve_valid as usize;
        n_ends += (starts && ends) as usize;
        println!(
            "{}",
            json!({"id": e.id, "success": e.success, "path_valid": path_valid, "executed_curve_valid": curve_valid,
                   "starts_at_q_init": starts, "ends_at_q_goal": ends})
        );
    }
    println!(
        "{}",
        json!({"summary": {"results": entries.len(), "success": n_success, "path_valid": n_path,
               "executed_curve_valid": n_curve, "starts_and_ends_right": n_ends}})
    );
    eprintln!(
        "{} results: {n_success} claim success, {n_path} paths valid, {n_curve} executed curves valid, {n_ends} start and end right",
        entries.len()
    );
    Ok(())
}
