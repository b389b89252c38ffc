//! Results files: what `flashplan plan` writes ([`ResultsFile`]: an object with `planner`,
//! `summary` and `results`), and read back from that or a bare list as far as validation,
//! timing and the viewer need: per entry its id, success, status, stage, path, executed curve
//! and the planner's own times.
use std::path::Path;

use flashplan_robot::model::joint_vector;
use flashplan_robot::JointVector;
use serde::Serialize;
use serde_json::Value;
use thiserror::Error;

use crate::path::{CurveError, CurveKind, ExecutedCurve};
use crate::{PlanResult, PlanStatus, Stage};

/// Why a results file cannot be read.
#[derive(Debug, Error, PartialEq)]
pub enum ResultsError {
    /// The file cannot be read.
    #[error("cannot read {path}: {problem}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        problem: String,
    },
    /// The file holds nothing.
    #[error("{0}: the file is empty")]
    Empty(String),
    /// Not JSON.
    #[error("{path}: malformed JSON: {problem}")]
    Json {
        /// The file.
        path: String,
        /// The parser's message.
        problem: String,
    },
    /// JSON of another shape.
    #[error("{path}: expected a list of results or an object with `results`")]
    Shape {
        /// The file.
        path: String,
    },
    /// An entry's field is missing or invalid.
    #[error("{at}: {problem}")]
    Field {
        /// Where (e.g. `results[3] (id 7).path[2]`).
        at: String,
        /// What is wrong.
        problem: String,
    },
}

/// One entry of a results file.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultEntry {
    /// The query's id.
    pub id: u64,
    /// The file's `planner` ("" where it names none).
    pub planner: String,
    /// The entry's `success` (without one: it has a path).
    pub success: bool,
    /// The entry's `status` ("" where it has none).
    pub status: String,
    /// The verified planner's `stage` that produced the plan (None for the others).
    pub stage: Option<String>,
    /// The waypoints.
    pub path: Vec<JointVector>,
    /// The executed curve's kind (spline unless the entry says otherwise).
    pub curve: CurveKind,
    /// The planner's own path-point times (the learned planner), else None (arc length).
    pub times: Option<Vec<f64>>,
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

fn field(at: &str, problem: impl Into<String>) -> ResultsError {
    ResultsError::Field { at: at.to_string(), problem: problem.into() }
}

/// Reads and checks a results file (every field it reads named in the error).
pub fn read_results(path: &Path) -> Result<Vec<ResultEntry>, ResultsError> {
    let name = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| ResultsError::Io { path: name.clone(), problem: e.to_string() })?;
    parse_results(&text, &name)
}

/// Parses and checks results-file text; `name` is the file the errors name.
pub fn parse_results(text: &str, name: &str) -> Result<Vec<ResultEntry>, ResultsError> {
    let name = name.to_string();
    if text.trim().is_empty() {
        return Err(ResultsError::Empty(name));
    }
    let v: Value =
        serde_json::from_str(text).map_err(|e| ResultsError::Json { path: name.clone(), problem: e.to_string() })?;
    let planner = v.get("planner").and_then(|p| p.as_str()).unwrap_or_default().to_string();
    let list = match &v {
        Value::Array(a) => a,
        Value::Object(o) => o.get("results").and_then(|r| r.as_array()).ok_or(ResultsError::Shape { path: name })?,
        _ => return Err(ResultsError::Shape { path: name }),
    };
    list.iter().enumerate().map(|(i, r)| entry(i, r, &planner)).collect()
}

fn entry(i: usize, r: &Value, planner: &str) -> Result<ResultEntry, ResultsError> {
    let at = format!("results[{i}]");
    let id = r
        .get("id")
        .and_then(|x| x.as_u64())
        .ok_or_else(|| field(&format!("{at}.id"), "expected a non-negative integer"))?;
    let at = format!("{at} (id {id})");
    let path = match r.get("path") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let here = format!("{at}.path[{k}]");
                let nums: Vec<f64> = p
                    .as_array()
                    .ok_or_else(|| field(&here, "expected 7 numbers"))?
                    .iter()
                    .map(|x| x.as_f64().ok_or_else(|| field(&here, "expected numbers")))
                    .collect::<Result<_, _>>()?;
                joint_vector(&here, &nums).map_err(|e| match e {
                    flashplan_robot::RobotError::InvalidInput { field: f, problem } => field(&f, problem),
                    other => field(&here, other.to_string()),
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
        Some(_) => return Err(field(&format!("{at}.path"), "expected a list of configurations")),
    };
    let success = r.get("success").and_then(|x| x.as_bool()).unwrap_or(!path.is_empty());
    let curve = match r.get("executed_curve").and_then(|x| x.as_str()) {
        None => CurveKind::Spline,
        Some(name) => CurveKind::parse(name).map_err(|e| field(&format!("{at}.executed_curve"), e.to_string()))?,
    };
    let times = match r.get("times") {
        None | Some(Value::Null) => None,
        Some(Value::Array(a)) => Some(
            a.iter()
                .map(|x| {
                    x.as_f64()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| field(&format!("{at}.times"), "expected numbers"))
                })
                .collect::<Result<Vec<f64>, _>>()?,
        ),
        Some(_) => return Err(field(&format!("{at}.times"), "expected a list of numbers")),
    };
    if let Some(t) = times.as_ref().filter(|t| t.len() != path.len()) {
        return Err(field(&format!("{at}.times"), format!("{} times for {} path points", t.len(), path.len())));
    }
    let status = r.get("status").and_then(|x| x.as_str()).unwrap_or_default().to_string();
    let stage = r.get("stage").and_then(|x| x.as_str()).map(str::to_string);
    Ok(ResultEntry { id, planner: planner.to_string(), success, status, stage, path, curve, times })
}

/// One entry as `flashplan plan` writes it: the query's id and what its planner returned.
#[derive(Debug, Clone, Serialize)]
pub struct ResultRecord<'a> {
    /// The query's id.
    pub id: u64,
    /// A path was found (for `flashplan`: predicted feasible).
    pub success: bool,
    /// How the call ended.
    pub status: PlanStatus,
    /// The planner's time (us).
    pub planning_time_us: f64,
    /// The waypoints, q_init to q_goal (empty without a plan).
    pub path: &'a [JointVector],
    /// Joint-space length of the path (rad).
    pub path_length: f64,
    /// Configurations checked.
    pub validity_checks: u64,
    /// Motions checked.
    pub motion_checks: u64,
    /// The planner's iterations.
    pub iterations: u64,
    /// The curve the path is certified for.
    pub executed_curve: Option<CurveKind>,
    /// The planner's own path-point times (the learned planner).
    pub times: Option<&'a [f64]>,
    /// The feasibility score (the learned planners).
    pub feasibility: Option<f64>,
    /// The stage that answered (the verified planner).
    pub stage: Option<Stage>,
    /// Each stage's time (us).
    pub stage_us: &'a [(Stage, f64)],
}

impl<'a> ResultRecord<'a> {
    /// The record of query `id`'s result `r`.
    pub fn of(id: u64, r: &'a PlanResult) -> ResultRecord<'a> {
        ResultRecord {
            id,
            success: r.success,
            status: r.status,
            planning_time_us: r.planning_time_us,
            path: &r.path,
            path_length: r.path_length,
            validity_checks: r.validity_checks,
            motion_checks: r.motion_checks,
            iterations: r.iterations,
            executed_curve: r.executed_curve,
            times: r.times.as_deref(),
            feasibility: r.feasibility,
            stage: r.stage,
            stage_us: &r.stage_us,
        }
    }
}

/// The run's summary in a results file.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// The planner.
    pub planner: String,
    /// Queries planned.
    pub queries: usize,
    /// Of those, solved.
    pub solved: usize,
    /// Planning time over the solved queries: median (us).
    pub median_us: f64,
    /// 90th percentile (us).
    pub p90_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Maximum (us).
    pub max_us: f64,
    /// The time limit per query (s).
    pub time_limit_s: f64,
    /// Query k planned with seed + k.
    pub seed: u64,
    /// Solutions were shortcut.
    pub simplify: bool,
    /// The robot's end effector.
    pub end_effector: String,
    /// Its limit profile.
    pub limits: String,
}

/// Median, p90, p99 and max of a set of times (us); zeros for an empty set.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Distribution {
    /// Median (us).
    pub median_us: f64,
    /// 90th percentile (us).
    pub p90_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Maximum (us).
    pub max_us: f64,
}

impl Distribution {
    /// Nearest-rank percentiles of `v`.
    pub fn of(v: &[f64]) -> Distribution {
        if v.is_empty() {
            return Distribution::default();
        }
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Distribution { median_us: q(0.5), p90_us: q(0.9), p99_us: q(0.99), max_us: q(1.0) }
    }
}

impl RunSummary {
    /// The summary of `results` (planning times over the solved ones) planned by `planner`
    /// for `robot` with a time limit of `time_limit_s`, query k with seed `seed + k`.
    pub fn of(
        planner: &str,
        results: &[(u64, PlanResult)],
        time_limit_s: f64,
        seed: u64,
        simplify: bool,
        robot: &flashplan_robot::RobotModel,
    ) -> RunSummary {
        let times: Vec<f64> = results.iter().filter(|(_, r)| r.success).map(|(_, r)| r.planning_time_us).collect();
        let d = Distribution::of(&times);
        RunSummary {
            planner: planner.into(),
            queries: results.len(),
            solved: times.len(),
            median_us: d.median_us,
            p90_us: d.p90_us,
            p99_us: d.p99_us,
            max_us: d.max_us,
            time_limit_s,
            seed,
            simplify,
            end_effector: robot.end_effector.name().into(),
            limits: robot.limit_profile.name().into(),
        }
    }
}

/// Why planning a query file stopped.
#[derive(Debug, Error)]
pub enum PlanFileError {
    /// A query's scene cannot be checked.
    #[error("query {id}: {source}")]
    Scene {
        /// The query.
        id: u64,
        /// What is wrong with its scene.
        source: flashplan_scene::collision::CollisionError,
    },
    /// The planner refused a query.
    #[error("query {id}: {source}")]
    Plan {
        /// The query.
        id: u64,
        /// The planner's error.
        source: crate::PlanError,
    },
}

/// Plans every query of `file` in turn with `planner` (query k with `request.seed + k`), each
/// in its own scene; with `certified_motions` every motion the planner checks is certified in
/// continuous time (`CollisionChecker::set_certified_motions`), else sampled at the
/// resolution; `progress` advances once per query.
pub fn plan_queries(
    planner: &mut dyn crate::QueryPlanner,
    robot: &flashplan_robot::RobotModel,
    file: &flashplan_scene::QueryFile,
    request: &crate::PlanRequest,
    certified_motions: bool,
    progress: &mut dyn crate::progress::Progress,
) -> Result<Vec<(u64, PlanResult)>, PlanFileError> {
    let mut checker = flashplan_scene::CollisionChecker::for_file(robot, file)
        .map_err(|source| PlanFileError::Scene { id: file.queries.first().map_or(0, |q| q.id), source })?;
    checker.set_certified_motions(certified_motions);
    progress.start(planner.name(), file.queries.len() as u64);
    let mut results = Vec::with_capacity(file.queries.len());
    for (k, q) in file.queries.iter().enumerate() {
        checker.set_scene(&q.scene(file.floor_z));
        let req = crate::PlanRequest { seed: request.seed + k as u64, ..request.clone() };
        let r = planner
            .plan(&checker, &q.q_init, &q.q_goal, &req)
            .map_err(|source| PlanFileError::Plan { id: q.id, source })?;
        results.push((q.id, r));
        progress.advance(1);
    }
    progress.finish();
    Ok(results)
}

/// A results file as `flashplan plan` writes it (and [`read_results`] reads back).
#[derive(Debug, Clone, Serialize)]
pub struct ResultsFile<'a> {
    /// The planner.
    pub planner: String,
    /// The query file planned.
    pub queries: String,
    /// The run's summary.
    pub summary: RunSummary,
    /// One record per query, in the file's order.
    pub results: Vec<ResultRecord<'a>>,
}

/// One result checked against its query (a line of `flashplan validate --results`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultVerdict {
    /// The query.
    pub id: u64,
    /// The result claims success.
    pub success: bool,
    /// Its waypoints and straight segments are valid at the checker's resolution.
    pub path_valid: bool,
    /// Its executed curve is valid (dense check, limits included).
    pub executed_curve_valid: bool,
    /// The path starts at q_init (within 1e-6 rad).
    pub starts_at_q_init: bool,
    /// It ends at q_goal (within 1e-6 rad).
    pub ends_at_q_goal: bool,
    /// Its executed curve is certified collision-free in continuous time
    /// ([`ExecutedCurve::is_certified`]; only when asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub executed_curve_certified: Option<bool>,
}

/// The `summary` line of `flashplan validate --results`: how many of the verdicts hold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultsSummary {
    /// Results checked.
    pub results: usize,
    /// Of those, claiming success.
    pub success: usize,
    /// With a valid path.
    pub path_valid: usize,
    /// With a valid executed curve.
    pub executed_curve_valid: usize,
    /// Starting at q_init and ending at q_goal.
    pub starts_and_ends_right: usize,
    /// With a certified executed curve (only when asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub executed_curve_certified: Option<usize>,
}

impl ResultsSummary {
    /// The counts of `verdicts`.
    pub fn of(verdicts: &[ResultVerdict]) -> ResultsSummary {
        let count = |f: fn(&ResultVerdict) -> bool| verdicts.iter().filter(|v| f(v)).count();
        ResultsSummary {
            results: verdicts.len(),
            success: count(|v| v.success),
            path_valid: count(|v| v.path_valid),
            executed_curve_valid: count(|v| v.executed_curve_valid),
            starts_and_ends_right: count(|v| v.starts_at_q_init && v.ends_at_q_goal),
            executed_curve_certified: verdicts
                .first()
                .and_then(|v| v.executed_curve_certified)
                .map(|_| count(|v| v.executed_curve_certified == Some(true))),
        }
    }
}

/// Checks every result of `entries` against its query of `file` in the query's scene (set on
/// `checker`); an id the file does not hold is an error naming it.
pub fn result_verdicts(
    file: &flashplan_scene::QueryFile,
    checker: &mut flashplan_scene::CollisionChecker,
    entries: &[ResultEntry],
) -> Result<Vec<ResultVerdict>, ResultsError> {
    result_verdicts_with(file, checker, entries, false)
}

/// [`result_verdicts`], with each executed curve also certified in continuous time when
/// `certified`.
pub fn result_verdicts_with(
    file: &flashplan_scene::QueryFile,
    checker: &mut flashplan_scene::CollisionChecker,
    entries: &[ResultEntry],
    certified: bool,
) -> Result<Vec<ResultVerdict>, ResultsError> {
    let by_id: std::collections::HashMap<u64, &flashplan_scene::Query> =
        file.queries.iter().map(|q| (q.id, q)).collect();
    let close = |a: &JointVector, b: &JointVector| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6);
    entries
        .iter()
        .map(|e| {
            let q =
                by_id.get(&e.id).ok_or_else(|| field("results", format!("id {} is not in the query file", e.id)))?;
            checker.set_scene(&q.scene(file.floor_z));
            let has_path = e.success && !e.path.is_empty();
            Ok(ResultVerdict {
                id: e.id,
                success: e.success,
                path_valid: has_path && crate::path::is_polyline_valid(checker, &e.path),
                executed_curve_valid: has_path && e.executed().map(|c| c.is_valid(checker)).unwrap_or(false),
                starts_at_q_init: has_path && close(&e.path[0], &q.q_init),
                ends_at_q_goal: has_path && close(&e.path[e.path.len() - 1], &q.q_goal),
                executed_curve_certified: certified
                    .then(|| has_path && e.executed().is_ok_and(|c| c.is_certified(checker))),
            })
        })
        .collect()
}
