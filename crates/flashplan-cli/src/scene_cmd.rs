//! `flashplan scenes` and `flashplan validate`.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;

use clap::Args;
use flashplan_planning::path::{self, CurveError, CurveKind, ExecutedCurve};
use flashplan_robot::model::joint_vector;
use flashplan_robot::JointVector;
use flashplan_scene::{generate_queries, CollisionChecker, QueryFile, RandomBoxesV1, Scene};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{json, Value};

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

/// One entry of a results file, as far as validation and the viewer need it.
pub struct ResultEntry {
    pub id: u64,
    /// The file's `planner` ("" where it names none).
    pub planner: String,
    pub success: bool,
    /// The entry's `status` ("" where it has none).
    pub status: String,
    /// The verified planner's `stage` that produced the plan (None for the others).
    pub stage: Option<String>,
    pub path: Vec<JointVector>,
    curve: CurveKind,
    /// The planner's own path-point times (the learned planner), else arc length.
    times: Option<Vec<f64>>,
}

impl ResultEntry {
    /// The curve the planner executes through the path (its own times where it gave them).
    pub fn executed(&self) -> Result<ExecutedCurve, CurveError> {
        match &self.times {
            Some(s) => ExecutedCurve::from_predicted(self.curve, s, &self.path),
            None => ExecutedCurve::through(self.curve, &self.path),
        }
    }
}

pub fn parse_results(path: &std::path::Path) -> CliResult<Vec<ResultEntry>> {
    let text = crate::read_text(path)?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: malformed JSON: {e}", path.display()))?;
    let planner = v.get("planner").and_then(|p| p.as_str()).unwrap_or_default().to_string();
    let list = match &v {
        Value::Array(a) => a,
        Value::Object(o) => o.get("results").and_then(|r| r.as_array()).ok_or_else(|| {
            CliError::from(format!("{}: expected a list of results or an object with `results`", path.display()))
        })?,
        _ => return Err(format!("{}: expected a list of results", path.display()).into()),
    };
    list.iter()
        .enumerate()
        .map(|(i, r)| {
            let at = format!("results[{i}]");
            let id = r
                .get("id")
                .and_then(|x| x.as_u64())
                .ok_or_else(|| CliError::from(format!("{at}.id: expected a non-negative integer")))?;
            let at = format!("{at} (id {id})");
            let points = match r.get("path") {
                None | Some(Value::Null) => Vec::new(),
                Some(Value::Array(a)) => a
                    .iter()
                    .enumerate()
                    .map(|(k, p)| {
                        let nums: Vec<f64> = p
                            .as_array()
                            .ok_or_else(|| CliError::from(format!("{at}.path[{k}]: expected 7 numbers")))?
                            .iter()
                            .map(|x| {
                                x.as_f64().ok_or_else(|| CliError::from(format!("{at}.path[{k}]: expected numbers")))
                            })
                            .collect::<Result<_, _>>()?;
                        Ok(joint_vector(&format!("{at}.path[{k}]"), &nums)?)
                    })
                    .collect::<CliResult<Vec<_>>>()?,
                Some(_) => return Err(format!("{at}.path: expected a list of configurations").into()),
            };
            let success = r.get("success").and_then(|x| x.as_bool()).unwrap_or(!points.is_empty());
            let curve = match r.get("executed_curve").and_then(|x| x.as_str()) {
                None => CurveKind::Spline,
                Some(name) => CurveKind::parse(name).map_err(|e| format!("{at}.executed_curve: {e}"))?,
            };
            let times = match r.get("times") {
                None | Some(Value::Null) => None,
                Some(Value::Array(a)) => Some(
                    a.iter()
                        .map(|x| {
                            x.as_f64()
                                .filter(|v| v.is_finite())
                                .ok_or_else(|| CliError::from(format!("{at}.times: expected numbers")))
                        })
                        .collect::<CliResult<Vec<f64>>>()?,
                ),
                Some(_) => return Err(format!("{at}.times: expected a list of numbers").into()),
            };
            if times.as_ref().is_some_and(|t| t.len() != points.len()) {
                return Err(
                    format!("{at}.times: {} times for {} path points", times.unwrap().len(), points.len()).into()
                );
            }
            let status = r.get("status").and_then(|x| x.as_str()).unwrap_or_default().to_string();
            let stage = r.get("stage").and_then(|x| x.as_str()).map(str::to_string);
            Ok(ResultEntry { id, planner: planner.clone(), success, status, stage, path: points, curve, times })
        })
        .collect()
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
