//! `flashplan scenes` and `flashplan validate`.
use crate::error::CliResult;
use std::path::PathBuf;

use clap::Args;
use flashplan_planning::results::{read_results, result_verdicts_with, ResultEntry, ResultsSummary};
use flashplan_scene::query::{query_verdicts, VerdictSummary};
use flashplan_scene::{
    generate_queries, CollisionChecker, QueryFile, RandomBoxesV1, RandomPrimitivesV1, SceneGenerator,
};
use indicatif::{ProgressBar, ProgressStyle};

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
    /// random-boxes-v1 (axis-aligned boxes) or random-primitives-v1 (rotated boxes, cylinders,
    /// capsules, spheres; the same placement).
    #[arg(long, default_value = "random-boxes-v1", value_parser = ["random-boxes-v1", "random-primitives-v1"])]
    generator: String,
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
    let generator: &dyn SceneGenerator = match args.generator.as_str() {
        "random-primitives-v1" => &RandomPrimitivesV1::default(),
        _ => &RandomBoxesV1::default(),
    };
    let file = generate_queries(generator, &robot, floor_z, args.count, args.seed, &|| bar.inc(1))?;
    bar.finish_and_clear();
    file.write(&args.out)?;
    eprintln!(
        "wrote {} {} queries (seed {}, end effector {}, floor_z {:.4}) to {}",
        args.count,
        generator.name(),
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
    /// With --results: also certify each executed curve collision-free in continuous time
    /// (clearance bounds and bisection, docs/COLLISION.md): executed_curve_certified.
    #[arg(long)]
    certified: bool,
    /// Resolution of the sampled motion and curve checks (rad, max-norm).
    #[arg(long, default_value_t = flashplan_scene::DEFAULT_MOTION_RESOLUTION)]
    resolution: f64,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn validate(args: ValidateArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    let mut checker = CollisionChecker::for_file(&robot, &file)?.with_resolution(args.resolution)?;
    if let Some(results) = &args.results {
        return validate_results(&file, &mut checker, results, args.certified);
    }
    if args.certified {
        return Err("--certified applies to --results".into());
    }
    let verdicts = query_verdicts(&file, &mut checker);
    for v in &verdicts {
        println!("{}", serde_json::to_string(v).expect("json"));
    }
    let s = VerdictSummary::of(&verdicts, &checker, file.floor_z);
    println!("{}", serde_json::to_string(&Summary { summary: &s }).expect("json"));
    eprintln!(
        "{} queries: q_init valid {}, q_goal valid {}, straight line valid {} (end effector {}, resolution {} rad max-norm)",
        s.queries, s.q_init_valid, s.q_goal_valid, s.straight_line_valid, robot.end_effector, s.motion_resolution_rad
    );
    Ok(())
}

/// A summary line: `{"summary": {...}}`.
#[derive(serde::Serialize)]
struct Summary<'a, T> {
    summary: &'a T,
}

/// The entries of a results file.
pub fn parse_results(path: &std::path::Path) -> CliResult<Vec<ResultEntry>> {
    Ok(read_results(path)?)
}

fn validate_results(
    file: &QueryFile,
    checker: &mut CollisionChecker,
    results: &std::path::Path,
    certified: bool,
) -> CliResult<()> {
    let verdicts = result_verdicts_with(file, checker, &parse_results(results)?, certified)?;
    for v in &verdicts {
        println!("{}", serde_json::to_string(v).expect("json"));
    }
    let s = ResultsSummary::of(&verdicts);
    println!("{}", serde_json::to_string(&Summary { summary: &s }).expect("json"));
    eprintln!(
        "{} results: {} claim success, {} paths valid, {} executed curves valid, {} start and end right{}",
        s.results,
        s.success,
        s.path_valid,
        s.executed_curve_valid,
        s.starts_and_ends_right,
        s.executed_curve_certified.map_or(String::new(), |n| format!(", {n} executed curves certified"))
    );
    Ok(())
}
