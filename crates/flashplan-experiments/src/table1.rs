//! Table I (SPEC 7): every row (a planner, where its t_plan comes from, a timing) catches the
//! same baseline throws, then a |v_x| sweep in 0.25 m/s steps until every row is below 50 %.
use flashplan_planning::QueryPlanner;
use serde::Serialize;

use crate::catching::{
    episode_rng, summarize, CatchTask, CatchTiming, Episode, Outcome, PlannerSummary, ReadyPose, Throw,
};
use crate::progress::Progress;

/// Where a row's t_plan comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Latency {
    /// Measured on every episode.
    Live,
    /// Replayed (s): episode k gets value k, cycled (e.g. latencies of another planner's runs).
    Replay(Vec<f64>),
    /// Zero: the upper bound of the geometry and the timing.
    Zero,
}

impl Latency {
    /// The name in table1.csv: live, replay or zero.
    pub fn name(&self) -> &'static str {
        match self {
            Latency::Live => "live",
            Latency::Replay(_) => "replay",
            Latency::Zero => "zero",
        }
    }

    /// The t_plan that replaces the measured one for episode `k`, if any.
    pub fn at(&self, k: usize) -> Option<f64> {
        match self {
            Latency::Live => None,
            Latency::Replay(v) => Some(v[k % v.len()]),
            Latency::Zero => Some(0.0),
        }
    }
}

/// One row of the table.
pub struct Row {
    /// The row's label in the table.
    pub label: String,
    /// The planner.
    pub planner: Box<dyn QueryPlanner>,
    /// Where its t_plan comes from.
    pub latency: Latency,
    /// How its motions are timed.
    pub timing: CatchTiming,
}

/// The run's sizes.
#[derive(Debug, Clone, Copy)]
pub struct Table1Options {
    /// Baseline throws (SPEC 6's distribution).
    pub episodes: usize,
    /// Seed of the throws and scenes.
    pub seed: u64,
    /// Throws per sweep step (0: no sweep).
    pub sweep_throws: usize,
    /// The sweep's first and last |v_x| (m/s).
    pub sweep_min: f64,
    /// See `sweep_min`.
    pub sweep_max: f64,
    /// Keep the sweep's episodes (they are many; their rates are kept either way).
    pub keep_sweep_episodes: bool,
}

/// One sweep step of one row.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SweepPoint {
    /// The step's |v_x| (m/s).
    pub speed_x: f64,
    /// Throws with an IK solution, and of those caught.
    pub throws: usize,
    /// Of those, caught.
    pub caught: usize,
    /// caught / throws.
    pub success_rate: f64,
}

/// What a run gives.
#[derive(Debug, Clone, Serialize)]
pub struct Table1 {
    /// The catch-ready configuration used.
    pub ready_pose: ReadyPose,
    /// Per row, in the rows' order.
    pub rows: Vec<PlannerSummary>,
    /// Per row, its baseline episodes (episode k is throw k).
    #[serde(skip)]
    pub baseline: Vec<Vec<Episode>>,
    /// Per row, its sweep.
    #[serde(skip)]
    pub sweep: Vec<Vec<SweepPoint>>,
    /// With `keep_sweep_episodes`: (row, episode index, episode).
    #[serde(skip)]
    pub sweep_episodes: Vec<(usize, u64, Episode)>,
}

/// The baseline throw `k` of a run seeded with `seed`, with its scene.
pub fn baseline_throw(task: &CatchTask, seed: u64, k: usize) -> (Throw, flashplan_scene::Scene) {
    let mut rng = episode_rng(seed, k as u64);
    let throw = task.setup.baseline_throw(&mut rng);
    let scene = task.setup.scene(&task.robot, &throw, &task.q_ready, &mut rng);
    (throw, scene)
}

/// Runs every row on the same throws.
pub fn run_table1(task: &CatchTask, rows: &mut [Row], options: &Table1Options, progress: &mut dyn Progress) -> Table1 {
    let mut baseline: Vec<Vec<Episode>> = vec![Vec::new(); rows.len()];
    progress.start("catch", options.episodes as u64);
    for k in 0..options.episodes {
        let (throw, scene) = baseline_throw(task, options.seed, k);
        for (p, row) in rows.iter_mut().enumerate() {
            let e = task.episode(&throw, &scene, row.planner.as_mut(), row.timing, k as u64, row.latency.at(k));
            baseline[p].push(e);
        }
        progress.advance(1);
    }
    progress.finish();

    let mut sweep: Vec<Vec<SweepPoint>> = vec![Vec::new(); rows.len()];
    let mut sweep_episodes = Vec::new();
    if options.sweep_throws > 0 {
        let max_steps = ((options.sweep_max - options.sweep_min) / 0.25).round() as usize + 1;
        progress.start("sweep", (max_steps * options.sweep_throws) as u64);
        for step in 0..max_steps {
            let speed = options.sweep_min + 0.25 * step as f64;
            let mut caught = vec![0usize; rows.len()];
            let mut valid = vec![0usize; rows.len()];
            for t in 0..options.sweep_throws {
                // Indices apart from the baseline's, so the streams never meet.
                let index = (1_000_000 + step * options.sweep_throws + t) as u64;
                let mut rng = episode_rng(options.seed, index);
                let throw = task.setup.throw(speed, &mut rng);
                let scene = task.setup.scene(&task.robot, &throw, &task.q_ready, &mut rng);
                for (p, row) in rows.iter_mut().enumerate() {
                    let e = task.episode(&throw, &scene, row.planner.as_mut(), row.timing, index, row.latency.at(t));
                    if e.outcome != Outcome::NoIkSolution {
                        valid[p] += 1;
                        caught[p] += (e.outcome == Outcome::Caught) as usize;
                    }
                    if options.keep_sweep_episodes {
                        sweep_episodes.push((p, index, e));
                    }
                }
                progress.advance(1);
            }
            let mut any_above = false;
            for p in 0..rows.len() {
                let rate = if valid[p] > 0 { caught[p] as f64 / valid[p] as f64 } else { 0.0 };
                any_above |= rate >= 0.5;
                sweep[p].push(SweepPoint { speed_x: speed, throws: valid[p], caught: caught[p], success_rate: rate });
            }
            if !any_above {
                break;
            }
        }
        progress.finish();
    }
    let summaries = rows
        .iter()
        .enumerate()
        .map(|(p, row)| {
            let rates: Vec<(f64, f64)> = sweep[p].iter().map(|s| (s.speed_x, s.success_rate)).collect();
            summarize(&row.label, row.latency.name(), &baseline[p], &rates)
        })
        .collect();
    Table1 { ready_pose: task.ready.clone(), rows: summaries, baseline, sweep, sweep_episodes }
}
