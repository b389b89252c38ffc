//! Every planner on every query of a file, single-threaded, with one collision checker per
//! query built before any timing (Fig. 4; `flashplan bench planners`). Query k plans with
//! seed `seed + k`; a planner's latency distribution is over the queries it solved.
use std::fmt::Write as _;

use flashplan_planning::progress::Progress;
use flashplan_planning::{PlanError, PlanRequest, QueryPlanner, Termination};
use flashplan_scene::{CollisionChecker, QueryFile};
use serde::Serialize;

use crate::deadline::Distribution;

/// One planning call (latency.csv).
#[derive(Debug, Clone, Serialize)]
pub struct Call {
    /// The planner.
    pub planner: String,
    /// The query.
    pub id: u64,
    /// A path was found (for `flashplan`: predicted feasible).
    pub success: bool,
    /// The planner's own time (us).
    pub planning_time_us: f64,
    /// Joint-space length of the path (rad).
    pub path_length: f64,
    /// Configurations checked.
    pub validity_checks: u64,
}

/// One planner over the file (summary.csv).
#[derive(Debug, Clone, Serialize)]
pub struct PlannerLatency {
    /// The planner.
    pub planner: String,
    /// Queries planned.
    pub queries: usize,
    /// Of those, solved.
    pub solved: usize,
    /// solved / queries.
    pub success_rate: f64,
    /// Planning times of the solved queries (us).
    pub latency: Distribution,
    /// The same times, for plots.
    #[serde(skip)]
    pub solved_times_us: Vec<f64>,
}

/// A run's results.
#[derive(Debug, Clone, Serialize)]
pub struct PlannersBench {
    /// Every call, planner by planner, query by query.
    pub calls: Vec<Call>,
    /// Per planner.
    pub planners: Vec<PlannerLatency>,
}

/// Plans every query of `file` (its checker `checkers[k]`) with every planner in turn.
pub fn run_planners_bench(
    planners: &mut [(String, Box<dyn QueryPlanner>)],
    file: &QueryFile,
    checkers: &[CollisionChecker],
    termination: &Termination,
    seed: u64,
    progress: &mut dyn Progress,
) -> Result<PlannersBench, PlanError> {
    if checkers.len() != file.queries.len() {
        return Err(PlanError::InvalidInput(format!(
            "{} checkers for {} queries: one per query is needed",
            checkers.len(),
            file.queries.len()
        )));
    }
    let (mut calls, mut summaries) = (Vec::new(), Vec::new());
    for (name, planner) in planners.iter_mut() {
        progress.start(name, file.queries.len() as u64);
        let mut times = Vec::new();
        for (k, (q, checker)) in file.queries.iter().zip(checkers).enumerate() {
            let req = PlanRequest { termination: termination.clone(), seed: seed + k as u64, simplify: false };
            let r = planner.plan(checker, &q.q_init, &q.q_goal, &req)?;
            calls.push(Call {
                planner: name.clone(),
                id: q.id,
                success: r.success,
                planning_time_us: r.planning_time_us,
                path_length: r.path_length,
                validity_checks: r.validity_checks,
            });
            if r.success {
                times.push(r.planning_time_us);
            }
            progress.advance(1);
        }
        progress.finish();
        let n = file.queries.len();
        summaries.push(PlannerLatency {
            planner: name.clone(),
            queries: n,
            solved: times.len(),
            success_rate: times.len() as f64 / n.max(1) as f64,
            latency: Distribution::of(&times),
            solved_times_us: times,
        });
    }
    Ok(PlannersBench { calls, planners: summaries })
}

impl PlannersBench {
    /// latency.csv: one line per call.
    pub fn latency_csv(&self) -> String {
        let mut csv = String::from("planner,id,success,planning_time_us,path_length,validity_checks\n");
        for c in &self.calls {
            let _ = writeln!(
                csv,
                "{},{},{},{:.3},{:.6},{}",
                c.planner, c.id, c.success, c.planning_time_us, c.path_length, c.validity_checks
            );
        }
        csv
    }

    /// summary.csv: one line per planner.
    pub fn summary_csv(&self) -> String {
        let mut csv = String::from("planner,queries,solved,success_rate,median_us,p90_us,p99_us,max_us\n");
        for p in &self.planners {
            let d = &p.latency;
            let _ = writeln!(
                csv,
                "{},{},{},{:.4},{:.1},{:.1},{:.1},{:.1}",
                p.planner, p.queries, p.solved, p.success_rate, d.median_us, d.p90_us, d.p99_us, d.max_us
            );
        }
        csv
    }
}
