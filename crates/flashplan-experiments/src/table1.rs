//! Table I (SPEC 7): every row (a planner, where its t_plan comes from, a timing) catches the
//! same baseline throws, then a |v_x| sweep in 0.25 m/s steps until every row is below 50 %.
use std::fmt::Write as _;

use flashplan_planning::QueryPlanner;
use flashplan_scene::{CollisionChecker, Query, QueryFile};
use serde::Serialize;

use crate::catching::{
    catch_goals, catch_pose, episode_rng, summarize, CatchTask, CatchTiming, Episode, EpisodeOptions, Outcome,
    PlannerSummary, ReadyPose, Throw,
};
use crate::perception::PerceptionSettings;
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
    /// Replayed latencies from `text`, one per line in milliseconds (blank lines skipped), as
    /// OMPL's peer script writes them; `name` (the file) is named in the errors.
    pub fn replay_ms(text: &str, name: &str) -> Result<Latency, String> {
        let v: Vec<f64> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                l.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && *x >= 0.0)
                    .map(|ms| ms / 1000.0)
                    .ok_or(format!("{name}:{}: not a latency in ms", i + 1))
            })
            .collect::<Result<_, _>>()?;
        if v.is_empty() {
            return Err(format!("{name}: no latencies"));
        }
        Ok(Latency::Replay(v))
    }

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
    /// Whether it re-plans from the moving arm (SPEC 6).
    pub replan: bool,
}

impl Row {
    /// How its episode `k` runs, seeded with `seed` (the planner's).
    pub fn options(&self, k: usize, seed: u64) -> EpisodeOptions {
        EpisodeOptions { timing: self.timing, seed, latency_override: self.latency.at(k), replan: self.replan }
    }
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
            let options = row.options(k, k as u64);
            let e = task.episode_with(&throw, &scene, row.planner.as_mut(), &options);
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
                    let episode = row.options(t, index);
                    let e = task.episode_with(&throw, &scene, row.planner.as_mut(), &episode);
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

/// The header of [`Table1::episodes_csv`].
pub const EPISODES_CSV_HEADER: &str = "set,index,row,timing,speed_x,intercept_y,intercept_z,outcome,t_arr_s,t_plan_s,t_goals_s,t_control_s,t_star_s,goals,distance_m,angle_deg,tracking_error_rad,boxes,perception_noise_m,replan,replans,replans_dropped";

/// The header of [`Table1::summary_csv`].
pub const SUMMARY_CSV_HEADER: &str = "planner,timing,latency,episodes,success_rate,avg_t_control_ms,avg_t_plan_ms,p99_t_plan_ms,median_t_star_s,median_tracking_error_rad,vx75,vx50,no_ik,perception_noise_m,replan,avg_replans,p99_replan_ms";

/// One episodes.csv line (values that were not measured, NaN, are left empty).
fn episode_line(e: &Episode, index: usize, set: &str, label: &str) -> String {
    format!(
        "{set},{index},{label},{},{:.3},{:.4},{:.4},{:?},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.5},{:.3},{:.5},{},{},{},{},{}\n",
        e.timing.name(),
        e.speed_x,
        e.intercept[1],
        e.intercept[2],
        e.outcome,
        e.t_arr,
        e.t_plan,
        e.t_goals,
        e.t_control,
        e.t_star,
        e.goals,
        e.distance,
        e.angle_deg,
        e.tracking_error,
        e.boxes,
        e.perception_noise_m,
        e.replan,
        e.replans,
        e.replans_dropped
    )
    .replace("NaN", "")
}

fn ms(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        String::new()
    }
}

fn speed(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.2}"))
}

impl Table1 {
    /// episodes.csv: every baseline episode of every row (set `baseline`, episode by episode),
    /// then the kept sweep episodes (set `sweep`).
    pub fn episodes_csv(&self) -> String {
        let mut csv = format!("{EPISODES_CSV_HEADER}\n");
        let episodes = self.baseline.first().map_or(0, Vec::len);
        for k in 0..episodes {
            for (p, row) in self.rows.iter().enumerate() {
                csv.push_str(&episode_line(&self.baseline[p][k], k, "baseline", &row.planner));
            }
        }
        for (p, index, e) in &self.sweep_episodes {
            csv.push_str(&episode_line(e, *index as usize, "sweep", &self.rows[*p].planner));
        }
        csv
    }

    /// sweep.csv: per sweep step and row, the throws with an IK solution, the catches and
    /// their rate.
    pub fn sweep_csv(&self) -> String {
        let mut csv = String::from("row,speed_x,throws,caught,success_rate\n");
        let steps = self.sweep.first().map_or(0, Vec::len);
        for step in 0..steps {
            for (p, row) in self.rows.iter().enumerate() {
                let s = &self.sweep[p][step];
                let _ =
                    writeln!(csv, "{},{:.2},{},{},{:.4}", row.planner, s.speed_x, s.throws, s.caught, s.success_rate);
            }
        }
        csv
    }

    /// table1.csv: one line per row.
    pub fn summary_csv(&self) -> String {
        let mut csv = format!("{SUMMARY_CSV_HEADER}\n");
        for s in &self.rows {
            let _ = writeln!(
                csv,
                "{},{},{},{},{:.4},{:.2},{:.3},{:.3},{:.4},{:.5},{},{},{},{},{},{:.2},{}",
                s.planner,
                s.timing.name(),
                s.latency,
                s.episodes,
                s.success_rate,
                s.avg_t_control_ms,
                s.avg_t_plan_ms,
                s.p99_t_plan_ms,
                s.median_t_star_s,
                s.median_tracking_error_rad,
                speed(s.vx75),
                speed(s.vx50),
                s.no_ik,
                s.perception_noise_m,
                s.replan,
                s.avg_replans,
                ms(s.p99_replan_ms)
            );
        }
        csv
    }

    /// table1.md: the set-up (geometry, throws, robot, ready pose) and the table.
    pub fn markdown(&self, task: &CatchTask, options: &Table1Options) -> String {
        let (setup, robot) = (&task.setup, &task.robot);
        let mut md = format!(
            "# Table I: ball catching\n\n{} episodes on |v_x| ~ U[{}, {}] m/s, seed {}, end effector {}, limits {}; \
             plane x = {} m, disk radius {} m around (y, z) = ({}, {}) m, launch x = {} m; torque margin {}.\n\
             Success rate over episodes with an IK solution (those without are counted apart). t_plan covers IK, the \
             goal ranking, planning and the time parametrization.\n\n{}\n\n\
             Perception: {}\n\n\
             | row | episodes | success_rate | avg_t_control_ms | avg_t_plan_ms | p99_t_plan_ms | median T* (s) | vx75 | vx50 | no IK | re-plans | p99 re-plan (ms) |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|\n",
            options.episodes,
            setup.speed.0,
            setup.speed.1,
            options.seed,
            robot.end_effector,
            robot.limit_profile,
            setup.plane_x,
            setup.disk_radius,
            setup.disk_center[1],
            setup.disk_center[2],
            setup.launch_x,
            setup.torque_margin,
            task.ready.describe(),
            perception_line(&setup.perception)
        );
        for s in &self.rows {
            let _ = writeln!(
                md,
                "| {} | {} | {:.1} % | {:.1} | {:.2} | {:.2} | {:.3} | {} | {} | {} | {} | {} |",
                s.planner,
                s.episodes,
                100.0 * s.success_rate,
                s.avg_t_control_ms,
                s.avg_t_plan_ms,
                s.p99_t_plan_ms,
                s.median_t_star_s,
                speed(s.vx75),
                speed(s.vx50),
                s.no_ik,
                if s.replan { format!("{:.1}", s.avg_replans) } else { "-".into() },
                if s.replan { ms(s.p99_replan_ms) } else { "-".into() }
            );
        }
        md.push_str("\nFailure reasons per episode: episodes.csv (outcome column). Sweep: sweep.csv.\n");
        md
    }
}

/// The perception settings in one sentence (table1.md).
pub fn perception_line(p: &PerceptionSettings) -> String {
    if p.noise_m == 0.0 {
        "the exact ball state at perception (noise 0).".into()
    } else {
        format!(
            "ball positions at {} Hz with {} mm Gaussian noise per coordinate, each {} ms late; least-squares ballistic estimate.",
            p.rate_hz,
            p.noise_m * 1e3,
            p.delay_s * 1e3
        )
    }
}

/// One point of the noise sweep: a row at one perception noise.
#[derive(Debug, Clone, Serialize)]
pub struct NoisePoint {
    /// The row's label.
    pub row: String,
    /// Whether the row re-plans.
    pub replan: bool,
    /// The perception noise (m).
    pub perception_noise_m: f64,
    /// The row's summary at this noise.
    pub summary: PlannerSummary,
}

/// Every row on the first `episodes` baseline throws of `seed` at each perception noise of
/// `levels` (m): success against noise, one-shot and re-planning (noise.csv, noise.png).
pub fn run_noise_sweep(
    task: &CatchTask,
    rows: &mut [Row],
    levels: &[f64],
    episodes: usize,
    seed: u64,
    progress: &mut dyn Progress,
) -> Vec<NoisePoint> {
    let mut points = Vec::new();
    progress.start("noise sweep", (levels.len() * episodes) as u64);
    for &noise in levels {
        let noisy = task.with_perception(PerceptionSettings { noise_m: noise, ..task.setup.perception });
        let mut runs: Vec<Vec<Episode>> = vec![Vec::new(); rows.len()];
        for k in 0..episodes {
            let (throw, scene) = baseline_throw(&noisy, seed, k);
            for (p, row) in rows.iter_mut().enumerate() {
                let options = row.options(k, k as u64);
                runs[p].push(noisy.episode_with(&throw, &scene, row.planner.as_mut(), &options));
            }
            progress.advance(1);
        }
        for (p, row) in rows.iter().enumerate() {
            points.push(NoisePoint {
                row: row.label.clone(),
                replan: row.replan,
                perception_noise_m: noise,
                summary: summarize(&row.label, row.latency.name(), &runs[p], &[]),
            });
        }
    }
    progress.finish();
    points
}

/// noise.csv: one line per row and noise level.
pub fn noise_csv(points: &[NoisePoint]) -> String {
    let mut csv = String::from(
        "row,replan,perception_noise_m,episodes,no_ik,success_rate,avg_t_plan_ms,p99_t_plan_ms,avg_replans,p99_replan_ms\n",
    );
    for n in points {
        let s = &n.summary;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{:.4},{:.3},{:.3},{:.2},{}",
            n.row,
            n.replan,
            n.perception_noise_m,
            s.episodes,
            s.no_ik,
            s.success_rate,
            s.avg_t_plan_ms,
            s.p99_t_plan_ms,
            s.avg_replans,
            ms(s.p99_replan_ms)
        );
    }
    csv
}

/// The first `episodes` baseline throws of `seed` as planning queries (id k: the ready pose
/// to the fastest goal of throw k, in its scene), for the peers' latency scripts; throws
/// without a goal are left out. None when the robot's collision model is rejected.
pub fn catch_queries(task: &CatchTask, seed: u64, episodes: usize) -> Option<QueryFile> {
    let robot = &task.robot;
    let mut queries = Vec::new();
    for k in 0..episodes {
        let (throw, scene) = baseline_throw(task, seed, k);
        let checker = CollisionChecker::new(robot, &scene).ok()?;
        if let Some(goal) = catch_goals(task, &catch_pose(&task.setup, &throw), &checker).first() {
            queries.push(Query {
                id: k as u64,
                boxes: scene.boxes.clone(),
                obstacles: scene.obstacles.clone(),
                q_init: task.q_ready,
                q_goal: *goal,
                straight_line_valid: None,
            });
        }
    }
    Some(QueryFile {
        name: format!("catch-seed{seed}"),
        seed,
        robot: "panda".into(),
        floor_z: robot.default_floor_z,
        joint_limits: (0..7).map(|i| [robot.lower_limits()[i], robot.upper_limits()[i]]).collect(),
        queries,
    })
}
