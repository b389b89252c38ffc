//! MotionBenchMaker, the field's Panda benchmark (7 families x 100 problems of rotated boxes and
//! capsules, no floor, the Panda with the Franka hand): every planner on each family's query
//! file beside VAMP's RRT-Connect figures recorded on this machine kind. The files are another
//! project's public data, read from their directory (`../shared/reference/mbm`), never copied.
use std::collections::BTreeMap;
use std::path::Path;

use flashplan_planning::progress::Progress;
use flashplan_planning::results::{plan_queries, Distribution, PlanFileError};
use flashplan_planning::{PlanRequest, QueryPlanner};
use flashplan_robot::RobotModel;
use flashplan_scene::{QueryFile, QueryFileError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The families, in MotionBenchMaker's order.
pub const FAMILIES: [&str; 7] =
    ["bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick"];

/// VAMP's figures' file in the reference directory.
pub const VAMP_SUMMARY: &str = "vamp_rrtc_mbm-summary.json";

/// VAMP's per-problem times in the reference directory.
pub const VAMP_CSV: &str = "vamp_rrtc_mbm.csv";

/// Why the benchmark cannot run.
#[derive(Debug, Error)]
pub enum MbmError {
    /// A family's query file.
    #[error("{family}: {source}")]
    Queries {
        /// The family.
        family: String,
        /// What is wrong with its file.
        source: QueryFileError,
    },
    /// VAMP's summary cannot be read.
    #[error("{path}: {problem}")]
    Vamp {
        /// The file.
        path: String,
        /// What is wrong with it.
        problem: String,
    },
    /// Planning a family failed.
    #[error("{family}: {source}")]
    Plan {
        /// The family.
        family: String,
        /// The planner's error.
        source: PlanFileError,
    },
}

/// VAMP's RRT-Connect on one family with its default settings: the median over its rounds of
/// each round's figure (its percentiles interpolate linearly, as numpy does).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VampFigures {
    /// Problems in the family's file.
    pub problems: usize,
    /// Solved (VAMP is deterministic: the same in every round).
    pub solved: usize,
    /// Planning time over the solved problems (us, VAMP's own timer).
    pub median_us: f64,
    /// 90th percentile (us).
    pub p90_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Slowest (us).
    pub max_us: f64,
}

#[derive(Deserialize)]
struct Summary {
    per_family: BTreeMap<String, BTreeMap<String, serde_json::Value>>,
}

#[derive(Deserialize)]
struct Round {
    n: usize,
    solved: usize,
    us: Percentiles,
}

#[derive(Deserialize)]
struct Percentiles {
    median: f64,
    p90: f64,
    p99: f64,
    max: f64,
}

/// VAMP's default-setting figures per family from the text of [`VAMP_SUMMARY`].
pub fn read_vamp_summary(text: &str, path: &str) -> Result<BTreeMap<String, VampFigures>, MbmError> {
    let bad = |problem: String| MbmError::Vamp { path: path.into(), problem };
    let summary: Summary = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut out = BTreeMap::new();
    for (family, settings) in summary.per_family {
        let rounds = settings.get("default").ok_or_else(|| bad(format!("{family}: no default setting")))?;
        let rounds: Vec<Round> = serde_json::from_value(rounds.clone()).map_err(|e| bad(format!("{family}: {e}")))?;
        if rounds.is_empty() {
            return Err(bad(format!("{family}: no rounds")));
        }
        let figures = VampFigures {
            problems: rounds[0].n,
            solved: rounds[0].solved,
            median_us: median(rounds.iter().map(|r| r.us.median).collect()),
            p90_us: median(rounds.iter().map(|r| r.us.p90).collect()),
            p99_us: median(rounds.iter().map(|r| r.us.p99).collect()),
            max_us: median(rounds.iter().map(|r| r.us.max).collect()),
        };
        out.insert(family, figures);
    }
    Ok(out)
}

/// One planner on one family.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyResult {
    /// The family.
    pub family: String,
    /// The planner.
    pub planner: String,
    /// Problems planned.
    pub problems: usize,
    /// Of those, solved.
    pub solved: usize,
    /// Planning time over the solved ones (us, nearest rank).
    pub latency: Distribution,
    /// VAMP's figures on the family (None where the summary lacks it).
    pub vamp: Option<VampFigures>,
    /// Our median / VAMP's.
    pub median_over_vamp: Option<f64>,
    /// Our p99 / VAMP's.
    pub p99_over_vamp: Option<f64>,
    /// The solved problems' planning times (us), for the plot.
    #[serde(skip)]
    pub solved_times_us: Vec<f64>,
}

/// `flashplan bench mbm`'s report.
#[derive(Debug, Clone, Serialize)]
pub struct MbmBench {
    /// The robot's end effector (MotionBenchMaker's is the Franka hand).
    pub end_effector: &'static str,
    /// Time limit per problem (s).
    pub time_limit_s: Option<f64>,
    /// Problem k of a family plans with seed + k.
    pub seed: u64,
    /// Per family and planner.
    pub results: Vec<FamilyResult>,
    /// VAMP's solved problems' times per family (us; default settings, round 1), for the plot.
    #[serde(skip)]
    pub vamp_times_us: BTreeMap<String, Vec<f64>>,
}

/// VAMP's solved problems' planning times (us) per family, default settings, round 1, from
/// the text of [`VAMP_CSV`] (`family,id,...,setting,round,solved,nanoseconds,...`).
pub fn read_vamp_times(text: &str, path: &str) -> Result<BTreeMap<String, Vec<f64>>, MbmError> {
    let bad = |problem: String| MbmError::Vamp { path: path.into(), problem };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| bad("empty".into()))?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or_else(|| bad(format!("no column {name}")));
    let (family, setting, round, solved, ns) =
        (col("family")?, col("setting")?, col("round")?, col("solved")?, col("nanoseconds")?);
    let mut out: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let get = |k: usize| f.get(k).copied().ok_or_else(|| bad(format!("line {}: too few fields", i + 2)));
        if get(setting)? != "default" || get(round)? != "1" || get(solved)? != "True" {
            continue;
        }
        let t: f64 = get(ns)?.parse().map_err(|_| bad(format!("line {}: nanoseconds", i + 2)))?;
        out.entry(get(family)?.to_string()).or_default().push(t / 1e3);
    }
    Ok(out)
}

/// Plans every family of `dir` with every planner (each family's joint limits honoured), and
/// puts VAMP's recorded figures beside each row; `progress` advances per problem.
pub fn run_mbm_bench(
    dir: &Path,
    planners: &mut [(String, Box<dyn QueryPlanner>)],
    robot: &RobotModel,
    request: &PlanRequest,
    progress: &mut dyn Progress,
) -> Result<MbmBench, MbmError> {
    let path = dir.join(VAMP_SUMMARY);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| MbmError::Vamp { path: path.display().to_string(), problem: e.to_string() })?;
    let vamp = read_vamp_summary(&text, &path.display().to_string())?;
    let csv = dir.join(VAMP_CSV);
    let text = std::fs::read_to_string(&csv)
        .map_err(|e| MbmError::Vamp { path: csv.display().to_string(), problem: e.to_string() })?;
    let vamp_times_us = read_vamp_times(&text, &csv.display().to_string())?;
    let mut results = Vec::new();
    for family in FAMILIES {
        let file = QueryFile::from_path(&dir.join(format!("{family}.json")))
            .map_err(|source| MbmError::Queries { family: family.into(), source })?;
        for (name, planner) in planners.iter_mut() {
            let answers = plan_queries(planner.as_mut(), robot, &file, request, progress)
                .map_err(|source| MbmError::Plan { family: family.into(), source })?;
            let times: Vec<f64> = answers.iter().filter(|(_, r)| r.success).map(|(_, r)| r.planning_time_us).collect();
            let latency = Distribution::of(&times);
            let v = vamp.get(family).copied();
            results.push(FamilyResult {
                family: family.into(),
                planner: name.clone(),
                problems: answers.len(),
                solved: times.len(),
                latency,
                vamp: v,
                median_over_vamp: v.map(|v| latency.median_us / v.median_us),
                p99_over_vamp: v.map(|v| latency.p99_us / v.p99_us),
                solved_times_us: times,
            });
        }
    }
    let time_limit_s = request.termination.time_limit.map(|t| t.as_secs_f64());
    Ok(MbmBench { end_effector: robot.end_effector.name(), time_limit_s, seed: request.seed, results, vamp_times_us })
}

impl MbmBench {
    /// One line per family and planner (mbm.csv).
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "family,planner,problems,solved,median_us,p90_us,p99_us,max_us,vamp_solved,vamp_median_us,vamp_p99_us,vamp_max_us,median_over_vamp,p99_over_vamp\n",
        );
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_default();
        for r in &self.results {
            let l = &r.latency;
            out.push_str(&format!(
                "{},{},{},{},{:.1},{:.1},{:.1},{:.1},{},{},{},{},{},{}\n",
                r.family,
                r.planner,
                r.problems,
                r.solved,
                l.median_us,
                l.p90_us,
                l.p99_us,
                l.max_us,
                r.vamp.map(|v| v.solved.to_string()).unwrap_or_default(),
                opt(r.vamp.map(|v| v.median_us)),
                opt(r.vamp.map(|v| v.p99_us)),
                opt(r.vamp.map(|v| v.max_us)),
                opt(r.median_over_vamp),
                opt(r.p99_over_vamp),
            ));
        }
        out
    }
}
