//! Post-processing (SPEC 4 / issue item 3) and the learned planner behind the planning
//! interface: a query in, one forward pass, a time-normalized trajectory out.
use std::time::Instant;

use flashplan_dataset::encoding::{denormalize, encode_context, encode_map_into, Context, Shapes};
use flashplan_planning::path::{length, CurveKind};
use flashplan_planning::planners::rrt_connect::RrtConnect;
use flashplan_planning::space::StateSpace;
use flashplan_planning::verified::invalid_endpoint;
use flashplan_planning::{PlanError, PlanRequest, PlanResult, PlanStatus, QueryPlanner};
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::CollisionChecker;
use rayon::prelude::*;

use crate::config::NetworkConfig;
use crate::hot::{HotNetwork, RawOutput, Workspace};
use crate::store::{ModelCard, ModelSource};
use crate::NetworkError;

/// A post-processed prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The feasibility head's score in [0, 1].
    pub feasibility: f64,
    /// Sorted, clamped to [0, 1], s_1 = 0, s_N = 1 (evenly spread on the straight line).
    pub s: Vec<f64>,
    /// Path points in rad of the chosen candidate, q_1 = q_init and q_N = q_goal pinned.
    pub q: Vec<JointVector>,
    /// |q_N - q_goal| (Euclidean, rad) of the best-scored hypothesis's own last point, before
    /// pinning (the straight line has no error of its own, so it is never the one measured).
    pub raw_goal_error: f64,
    /// What was chosen.
    pub candidate: Candidate,
    /// The other candidates, best-scored first, pinned like `q` (empty for a single-candidate
    /// model): what a verifying planner tries next when `q` collides.
    pub alternatives: Vec<CandidatePath>,
}

/// One candidate of a prediction, post-processed like [`Trajectory::q`] and [`Trajectory::s`].
#[derive(Debug, Clone, PartialEq)]
pub struct CandidatePath {
    /// Which candidate this is.
    pub candidate: Candidate,
    /// Times of the points, 0 to 1.
    pub s: Vec<f64>,
    /// The points, q_init first and q_goal last.
    pub q: Vec<JointVector>,
}

/// Which candidate path a prediction executes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Candidate {
    /// The exact straight line q_init -> q_goal.
    StraightLine,
    /// Hypothesis k of the q head.
    Hypothesis(usize),
    /// Row k of the detour library (`config.json`'s `detours`).
    Detour(usize),
}

/// Score threshold of "predicted feasible".
pub const FEASIBLE_THRESHOLD: f64 = 0.5;

/// The curve `flashplan` executes a prediction on: the clamped cubic spline through the
/// predicted (s_i, q_i), as the paper does. With the shipped model it is as often collision-free
/// as the rest-to-rest polyline through the same points (81.6 % of the fresh 10,000 feasible
/// queries on either; within the limits too 81.4 % vs 81.6 %), and it does not stop at every
/// point: ball catching 36.0 % instead of 16.1 % on the same throws (docs/NETWORK.md,
/// docs/CONTROL.md). Earlier models without the detour library predicted unevenly timed knots
/// the spline bulged between (56.9 % vs 61.3 %), hence the polyline before.
pub const EXECUTED_CURVE: CurveKind = CurveKind::Spline;

/// The curve a candidate is validated on where validity is what counts: training's detour row
/// labels and threshold tuning, and the verified planner's checks. The rest-to-rest polyline
/// stays on its segments inside the (convex) limit box and its check is the cheaper one (points
/// first, then the segments' bisection levels, batched). Kept apart from [`EXECUTED_CURVE`] so
/// that the shipped model's recipe trains the same model.
pub const CANDIDATE_CURVE: CurveKind = flashplan_planning::verified::CANDIDATE_CURVE;

/// Detours a prediction keeps as candidates at most (best-scored first): a colliding one is
/// rejected in a few microseconds, but the verified planner checks them in turn.
pub const MAX_DETOUR_CANDIDATES: usize = 16;

/// What post-processing needs of a model beside its raw output: the straight-line threshold,
/// and the detour library with its threshold (empty without a detour head).
#[derive(Debug, Clone, Copy)]
pub struct Choice<'a> {
    /// Choice-head probability from which the straight line is executed.
    pub line_threshold: f64,
    /// The detour library's rows.
    pub detours: &'a [Vec<f32>],
    /// Score from which the best detour is executed.
    pub detour_threshold: f64,
}

impl<'a> Choice<'a> {
    /// The choice rule a model directory's config.json describes.
    pub fn of(config: &'a NetworkConfig) -> Choice<'a> {
        Choice {
            line_threshold: config.straight_line_threshold,
            detours: &config.detours,
            detour_threshold: config.detour_threshold,
        }
    }

    /// Whether the straight line is the chosen candidate: the model has one and the choice
    /// head gives it at least `line_threshold` (the choice head was taught "the expert went
    /// straight" against "it detoured along hypothesis k", so the detour's probability is
    /// split among the hypotheses and a plain arg-max would favour the line).
    pub fn line_first(&self, raw: &RawOutput) -> bool {
        if raw.s.is_empty() {
            return false; // no forward yet
        }
        let hypotheses = raw.q.len() / (raw.s.len() * DOF);
        raw.choice.len() == hypotheses + 1 && {
            let max = raw.choice.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let total: f32 = raw.choice.iter().map(|&c| (c - max).exp()).sum();
            ((raw.choice[0] - max).exp() / total) as f64 >= self.line_threshold
        }
    }
}

/// Sorts and clamps the times (s_1 = 0, s_N = 1; the path order is the index order, so q is
/// not permuted), picks the candidate (the straight line when the choice head gives it at least
/// `line_threshold`, else the likeliest hypothesis; the only one of a single-candidate model),
/// denormalizes the points and pins the endpoints. For a model without a detour library.
pub fn post_process(
    robot: &RobotModel,
    raw: &RawOutput,
    q_init: &JointVector,
    q_goal: &JointVector,
    line_threshold: f64,
) -> Trajectory {
    let choice = Choice { line_threshold, detours: &[], detour_threshold: 1.0 };
    post_process_with(robot, raw, q_init, q_goal, &choice)
}

/// [`post_process`] with a detour library: where the straight line is not chosen, the
/// best-scored detour is when its score (sigmoid of its logit) reaches
/// `choice.detour_threshold`, else the likeliest hypothesis. Candidates follow in this order:
/// the line if chosen, the detours at or above the threshold, the hypotheses, the other
/// detours (at most [`MAX_DETOUR_CANDIDATES`] detours in all), the line if not chosen.
pub fn post_process_with(
    robot: &RobotModel,
    raw: &RawOutput,
    q_init: &JointVector,
    q_goal: &JointVector,
    choice: &Choice,
) -> Trajectory {
    post_process_candidates(robot, raw, q_init, q_goal, choice, Candidates::All)
}

/// [`post_process_with`] building only what `candidates` asks for: with
/// [`Candidates::Chosen`] the chosen candidate (same as with `All`) and no alternatives.
pub fn post_process_candidates(
    robot: &RobotModel,
    raw: &RawOutput,
    q_init: &JointVector,
    q_goal: &JointVector,
    choice: &Choice,
    wanted: Candidates,
) -> Trajectory {
    let n = raw.s.len();
    let hypotheses = raw.q.len() / (n * DOF);
    let straight = raw.choice.len() == hypotheses + 1;
    // Hypotheses in choice order. The straight line (choice index 0 when there is one) goes
    // first when chosen ([`Choice::line_first`]), else last.
    let hypothesis_choices = straight as usize..raw.choice.len().max(1);
    let hypothesis = |c: usize| Candidate::Hypothesis(c - straight as usize);
    let line_first = choice.line_first(raw);
    let rows = choice.detours.len().min(raw.detour.len());
    let confident = |k: usize| sigmoid(raw.detour[k]) as f64 >= choice.detour_threshold;
    let top_choice = best(hypothesis_choices.clone(), |c| raw.choice[c]);
    let candidates: Vec<Candidate> = match wanted {
        // The first of the `All` order without sorting: the line if chosen, else the
        // best-scored detour if confident, else the best-scored hypothesis (ties to the lower
        // index, as the stable sorts below keep them).
        Candidates::Chosen => {
            let best_detour = (rows > 0).then(|| best(0..rows, |k| raw.detour[k]));
            vec![match best_detour {
                _ if line_first => Candidate::StraightLine,
                Some(k) if confident(k) => Candidate::Detour(k),
                _ => hypothesis(top_choice),
            }]
        }
        Candidates::All => {
            let mut order: Vec<usize> = hypothesis_choices.collect();
            order.sort_by(|&a, &b| raw.choice[b].total_cmp(&raw.choice[a]));
            let mut detours: Vec<usize> = (0..rows).collect();
            detours.sort_by(|&a, &b| raw.detour[b].total_cmp(&raw.detour[a]));
            detours.truncate(MAX_DETOUR_CANDIDATES);
            let sure = detours.iter().take_while(|&&k| confident(k)).count();
            let mut candidates: Vec<Candidate> = Vec::with_capacity(order.len() + detours.len() + 1);
            if line_first {
                candidates.push(Candidate::StraightLine);
            }
            candidates.extend(detours[..sure].iter().map(|&k| Candidate::Detour(k)));
            candidates.extend(order.iter().map(|&c| hypothesis(c)));
            candidates.extend(detours[sure..].iter().map(|&k| Candidate::Detour(k)));
            if straight && !line_first {
                candidates.push(Candidate::StraightLine);
            }
            candidates
        }
    };
    let hypothesis_point = |k: usize, i: usize| -> JointVector {
        let c = &raw.q[(k * n + i) * DOF..(k * n + i + 1) * DOF];
        denormalize(robot, &std::array::from_fn(|j| c[j]))
    };
    let points = |c: Candidate| -> Vec<JointVector> {
        match c {
            Candidate::StraightLine => {
                (0..n).map(|i| StateSpace::interpolate(q_init, q_goal, i as f64 / (n - 1) as f64)).collect()
            }
            Candidate::Hypothesis(k) => (0..n).map(|i| hypothesis_point(k, i)).collect(),
            Candidate::Detour(k) => crate::detours::path(robot, q_init, q_goal, &choice.detours[k]),
        }
    };
    // The raw goal error is the best-scored hypothesis's own last point, before pinning.
    let last = hypothesis_point(top_choice - straight as usize, n - 1);
    let raw_goal_error = last.iter().zip(q_goal).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    let mut pinned: Vec<CandidatePath> = candidates
        .into_iter()
        .map(|candidate| {
            let mut q = points(candidate);
            q[0] = *q_init;
            q[n - 1] = *q_goal;
            let s = match candidate {
                Candidate::Hypothesis(_) => predicted_times(raw),
                // Fixed paths: evenly timed, as the straight line.
                Candidate::StraightLine | Candidate::Detour(_) => even_times(n),
            };
            CandidatePath { candidate, s, q }
        })
        .collect();
    let CandidatePath { candidate: chosen, s, q } = pinned.remove(0);
    Trajectory { feasibility: feasibility(raw), s, q, raw_goal_error, candidate: chosen, alternatives: pinned }
}

/// The feasibility head's score in [0, 1].
fn feasibility(raw: &RawOutput) -> f64 {
    1.0 / (1.0 + (-(raw.feasibility_logit as f64)).exp())
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The first index of `range` with the largest `score` (what a stable descending sort puts
/// first); `score` is not called on a single-index range.
fn best(mut range: std::ops::Range<usize>, score: impl Fn(usize) -> f32) -> usize {
    let first = range.next().expect("a non-empty range");
    range.fold(first, |b, i| if score(i).total_cmp(&score(b)).is_gt() { i } else { b })
}

/// The time head's output sorted and clamped, s_1 = 0, s_N = 1.
pub fn predicted_times(raw: &RawOutput) -> Vec<f64> {
    let n = raw.s.len();
    let mut s: Vec<f64> = raw.s.iter().map(|&v| (v as f64).clamp(0.0, 1.0)).collect();
    s.sort_by(f64::total_cmp);
    s[0] = 0.0;
    s[n - 1] = 1.0;
    s
}

/// N evenly spread times (those of a straight line by arc length).
pub fn even_times(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

/// Which candidates a prediction scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Candidates {
    /// Every candidate, in the order of [`post_process_with`]: for callers that go on to the
    /// alternatives (the verified planner, `flashplan eval`).
    All,
    /// What picking the chosen one needs: no alternatives are built, and with
    /// [`ProbeSchedule::WhenNeeded`] the detour probe and head (which only order the detours)
    /// are skipped where the straight line is chosen. The chosen candidate (and the raw goal
    /// error) are the same as with [`Candidates::All`].
    Chosen,
}

/// When a [`Candidates::Chosen`] prediction runs the detour probe and the detour head (with
/// [`Candidates::All`] they always run). Either way the plan is the same; only the latency
/// differs (`flashplan bench network` times both in one run, docs/decisions.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProbeSchedule {
    /// Only where the straight line is not chosen: the lowest median (~25 us lower), but the
    /// latency has two modes ~30 us apart (the probe's ~19 batched collision tests and the
    /// detour head), p99 / median ~1.6-1.75, for the same p99.
    WhenNeeded,
    /// On every query, also where the line is chosen (the detour scores then go unused): every
    /// query does the same work, so the latency has one mode and p99 / median falls to about
    /// the machine's own jitter (1.22-1.26 measured) at the same p99 (within ~1 us). The
    /// default: a caller that budgets time for a plan budgets for the tail, which is the same
    /// either way, and one mode makes the answer's time predictable.
    #[default]
    EveryQuery,
}

impl ProbeSchedule {
    /// The names, in the order of the variants.
    pub const NAMES: [&'static str; 2] = ["when-needed", "every-query"];

    /// The CLI's name for the schedule.
    pub fn name(self) -> &'static str {
        match self {
            ProbeSchedule::WhenNeeded => Self::NAMES[0],
            ProbeSchedule::EveryQuery => Self::NAMES[1],
        }
    }

    /// The schedule called `name`.
    pub fn parse(name: &str) -> Result<ProbeSchedule, NetworkError> {
        match name {
            "when-needed" => Ok(ProbeSchedule::WhenNeeded),
            "every-query" => Ok(ProbeSchedule::EveryQuery),
            _ => Err(NetworkError::Config(format!(
                "unknown probe schedule `{name}` (valid: {})",
                Self::NAMES.join(", ")
            ))),
        }
    }
}

/// The learned planner: the model is loaded once; a query costs encode + forward +
/// post-process, with all buffers reused.
pub struct LearnedPlanner {
    robot: RobotModel,
    net: HotNetwork,
    card: ModelCard,
    ws: Workspace,
    raw: RawOutput,
    grid: Vec<f32>,
    /// The detour probe input (empty without `detour_probe`).
    probe: Vec<f32>,
    /// Probability from which the straight-line candidate is executed (the model's own).
    line_threshold: f64,
    /// Score from which the best detour is executed (the model's own).
    detour_threshold: f64,
    /// What [`Self::predict`] scores: [`Candidates::Chosen`] unless set.
    candidates: Candidates,
    /// When a `Chosen` prediction runs the probe: [`ProbeSchedule::EveryQuery`] unless set.
    probe_schedule: ProbeSchedule,
    /// Feasibility score below which no prediction runs the probe (0 unless set).
    probe_floor: f64,
    /// The last prediction (for callers that want the raw goal error).
    pub last: Option<Trajectory>,
    /// Buffers of [`Self::predict_goals`].
    batch: Batch,
}

/// The buffers of a batch, one per query of the largest batch so far.
#[derive(Default)]
struct Batch {
    ws: Vec<Workspace>,
    raw: Vec<RawOutput>,
    grid: Vec<Vec<f32>>,
    probe: Vec<Vec<f32>>,
}

impl LearnedPlanner {
    /// Loads the model and checks it was trained for `robot`.
    pub fn new(source: &ModelSource, robot: &RobotModel) -> Result<LearnedPlanner, NetworkError> {
        let (net, card) = source.load_hot()?;
        if card.end_effector != robot.end_effector.name() || card.limits != robot.limit_profile.name() {
            return Err(NetworkError::ModelDir {
                path: source.describe(),
                problem: format!(
                    "trained for end effector `{}` with `{}` limits; this robot has `{}` with `{}` limits",
                    card.end_effector,
                    card.limits,
                    robot.end_effector.name(),
                    robot.limit_profile.name()
                ),
            });
        }
        let mut ws = net.workspace();
        let grid = vec![0.0; card.network.grid_len()];
        let probe = vec![0.0; net.probe_len()];
        // One forward at load time: the first query should not pay for first-touch page faults
        // and the GEMM's one-time set-up (27 ms measured on the first dev query without it).
        let mut raw = RawOutput::new();
        let context = vec![0.0; card.network.context_rows * card.network.context_cols];
        net.forward(&context, &grid, &probe, &mut ws, &mut raw);
        let line_threshold = card.network.straight_line_threshold;
        let detour_threshold = card.network.detour_threshold;
        Ok(LearnedPlanner {
            robot: robot.clone(),
            net,
            card,
            ws,
            raw,
            grid,
            probe,
            line_threshold,
            detour_threshold,
            candidates: Candidates::Chosen,
            probe_schedule: ProbeSchedule::default(),
            probe_floor: 0.0,
            last: None,
            batch: Batch::default(),
        })
    }

    /// The model's card (config.json).
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The choice-head probability from which the straight line is executed.
    pub fn straight_line_threshold(&self) -> f64 {
        self.line_threshold
    }

    /// The score from which the best detour is executed.
    pub fn detour_threshold(&self) -> f64 {
        self.detour_threshold
    }

    /// Overrides the model's straight-line threshold (for tuning it on a validation split).
    pub fn set_straight_line_threshold(&mut self, threshold: f64) -> Result<(), NetworkError> {
        if !(threshold > 0.0 && threshold <= 1.0) {
            return Err(NetworkError::Config(format!("straight-line threshold {threshold} must be in (0, 1]")));
        }
        self.line_threshold = threshold;
        Ok(())
    }

    /// Overrides the model's detour threshold (for tuning it on a validation split).
    pub fn set_detour_threshold(&mut self, threshold: f64) -> Result<(), NetworkError> {
        if !(threshold > 0.0 && threshold <= 1.0) {
            return Err(NetworkError::Config(format!("detour threshold {threshold} must be in (0, 1]")));
        }
        self.detour_threshold = threshold;
        Ok(())
    }

    /// Sets which candidates [`Self::predict`], [`Self::predict_batch`] and planning score.
    pub fn set_candidates(&mut self, candidates: Candidates) {
        self.candidates = candidates;
    }

    /// Sets when a [`Candidates::Chosen`] prediction runs the detour probe.
    pub fn set_probe_schedule(&mut self, schedule: ProbeSchedule) {
        self.probe_schedule = schedule;
    }

    /// When a `Chosen` prediction runs the detour probe.
    pub fn probe_schedule(&self) -> ProbeSchedule {
        self.probe_schedule
    }

    /// Skips the detour probe and the detour head, whatever the candidates and the schedule,
    /// on a query whose feasibility score is below `score` (0, the default: never): for a
    /// caller that does not use the candidates of such a query (the verified planner sends it
    /// to its search). Its prediction then holds no detours.
    pub fn set_probe_floor(&mut self, score: f64) {
        self.probe_floor = score;
    }

    /// The loaded network.
    pub fn network(&self) -> &HotNetwork {
        &self.net
    }

    /// The detour probe (one value per library row, 1 = the row is blocked at one of its
    /// probe points) of the last prediction that ran it (see [`ProbeSchedule`]): the buffer is
    /// not rewritten where the probe was skipped.
    pub fn last_probe(&self) -> &[f32] {
        &self.probe
    }

    /// Encode + forward + post-process for one query in the scene of `checker`, scoring the
    /// candidates [`Self::set_candidates`] asks for.
    pub fn predict(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
    ) -> Result<Trajectory, NetworkError> {
        let choice = overridden(&self.net, self.line_threshold, self.detour_threshold);
        let buffers = (&mut self.ws, &mut self.raw, &mut self.grid, &mut self.probe);
        let wanted = (self.candidates, self.probe_schedule, self.probe_floor);
        predict_with(&self.robot, &self.net, &choice, checker, q_init, q_goal, buffers, wanted)
    }

    /// One forward for one query, post-processed with each (straight-line threshold, detour
    /// threshold) pair of `thresholds` in turn: tuning the thresholds without re-running the
    /// network for every pair.
    pub fn predict_with_thresholds(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        thresholds: &[(f64, f64)],
    ) -> Result<Vec<Trajectory>, NetworkError> {
        let inputs = (&mut self.grid[..], &mut self.probe[..]);
        let context = encode_query(&self.robot, self.net.config(), checker, q_init, q_goal, inputs)?;
        self.net.forward(context.as_flattened(), &self.grid, &self.probe, &mut self.ws, &mut self.raw);
        Ok(thresholds
            .iter()
            .map(|&(line, detour)| {
                let choice = overridden(&self.net, line, detour);
                post_process_with(&self.robot, &self.raw, q_init, q_goal, &choice)
            })
            .collect())
    }

    /// One start, several goals, in the scene of `checker`: each query encoded, one batched
    /// forward ([`HotNetwork::forward_batch_before_detours`]: the dense layers read their
    /// weights once for all), each post-processed as [`Self::predict`] does. Every goal must
    /// be valid (checked by the caller, as [`QueryPlanner::plan`] checks it).
    pub fn predict_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
    ) -> Result<Vec<Trajectory>, NetworkError> {
        let cfg = self.net.config();
        let b = &mut self.batch;
        while b.ws.len() < goals.len() {
            b.ws.push(self.net.workspace());
            b.raw.push(RawOutput::new());
            b.grid.push(vec![0.0; cfg.grid_len()]);
            b.probe.push(vec![0.0; self.net.probe_len()]);
        }
        let mut contexts = Vec::with_capacity(goals.len());
        for (grid, g) in b.grid.iter_mut().zip(goals) {
            contexts.push(encode_inputs(&self.robot, cfg, checker, q_init, g, grid)?);
        }
        let inputs: Vec<(&[f32], &[f32])> =
            contexts.iter().zip(&b.grid).map(|(c, grid)| (c.as_flattened(), grid.as_slice())).collect();
        self.net.forward_batch_before_detours(&inputs, &mut b.ws, &mut b.raw);
        let choice = overridden(&self.net, self.line_threshold, self.detour_threshold);
        let mut out = Vec::with_capacity(goals.len());
        for (k, g) in goals.iter().enumerate() {
            let raw = &mut b.raw[k];
            let wanted_probe = self.candidates == Candidates::All
                || self.probe_schedule == ProbeSchedule::EveryQuery
                || !choice.line_first(raw);
            if feasibility(raw) >= self.probe_floor && wanted_probe {
                encode_probe(&self.robot, cfg, checker, q_init, g, &mut b.probe[k]);
                self.net.detour_scores(&b.probe[k], &mut b.ws[k], raw);
            }
            out.push(post_process_candidates(&self.robot, raw, q_init, g, &choice, self.candidates));
        }
        Ok(out)
    }

    /// The detour probe of query `k` of the last [`Self::predict_goals`] (as [`Self::last_probe`]).
    pub fn batch_probe(&self, k: usize) -> &[f32] {
        self.batch.probe.get(k).map_or(&[], |p| p.as_slice())
    }

    /// [`QueryPlanner::plan`]'s answer for a prediction made for the query (`start`: when the
    /// query began); the prediction becomes [`Self::last`].
    pub fn answer(&mut self, t: Trajectory, start: Instant) -> PlanResult {
        let mut result = PlanResult::empty("flashplan", PlanStatus::PredictedInfeasible);
        result.validity_checks = 2;
        result.iterations = 1;
        result.planning_time_us = start.elapsed().as_secs_f64() * 1e6;
        result.success = t.feasibility >= FEASIBLE_THRESHOLD;
        if result.success {
            result.status = PlanStatus::Solved;
        }
        result.path_length = length(&t.q);
        result.path.clone_from(&t.q);
        result.times = Some(t.s.clone());
        result.feasibility = Some(t.feasibility);
        result.executed_curve = Some(EXECUTED_CURVE);
        self.last = Some(t);
        result
    }

    /// Many queries at once (all cores, one workspace per worker); `scenes[k]` holds the
    /// obstacles of query k.
    pub fn predict_batch(
        &self,
        checkers: &[&CollisionChecker],
        queries: &[(JointVector, JointVector)],
    ) -> Vec<Result<Trajectory, NetworkError>> {
        let choice = overridden(&self.net, self.line_threshold, self.detour_threshold);
        let wanted = (self.candidates, self.probe_schedule, self.probe_floor);
        queries
            .par_iter()
            .zip(checkers.par_iter())
            .map_init(
                || {
                    (
                        self.net.workspace(),
                        RawOutput::new(),
                        vec![0.0f32; self.grid.len()],
                        vec![0.0f32; self.probe.len()],
                    )
                },
                |(ws, raw, grid, probe), ((q_init, q_goal), checker)| {
                    let buffers = (ws, raw, grid, probe);
                    predict_with(&self.robot, &self.net, &choice, checker, q_init, q_goal, buffers, wanted)
                },
            )
            .collect()
    }
}

/// The model's choice rule with the planner's thresholds (which may override the model's).
fn overridden(net: &HotNetwork, line_threshold: f64, detour_threshold: f64) -> Choice<'_> {
    Choice { line_threshold, detour_threshold, ..Choice::of(net.config()) }
}

/// Encode + forward + post-process with the caller's buffers (workspace, raw output, grid,
/// probe); the probe and the detour scores where `candidates` needs them or `schedule` says,
/// unless the feasibility score is below `floor`.
#[allow(clippy::too_many_arguments)]
fn predict_with(
    robot: &RobotModel,
    net: &HotNetwork,
    choice: &Choice,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    (ws, raw, grid, probe): (&mut Workspace, &mut RawOutput, &mut Vec<f32>, &mut Vec<f32>),
    (candidates, schedule, floor): (Candidates, ProbeSchedule, f64),
) -> Result<Trajectory, NetworkError> {
    let context = encode_inputs(robot, net.config(), checker, q_init, q_goal, grid)?;
    net.forward_before_detours(context.as_flattened(), grid, ws, raw);
    if feasibility(raw) < floor {
        return Ok(post_process_candidates(robot, raw, q_init, q_goal, choice, candidates));
    }
    if candidates == Candidates::All || schedule == ProbeSchedule::EveryQuery || !choice.line_first(raw) {
        encode_probe(robot, net.config(), checker, q_init, q_goal, probe);
        net.detour_scores(probe, ws, raw);
    }
    Ok(post_process_candidates(robot, raw, q_init, q_goal, choice, candidates))
}

/// The network's inputs for one query in the scene of `checker`: the context tensor, the map
/// input (occupancy grid, then the line channels if `config` has them) written into `grid`
/// ([`NetworkConfig::grid_len`] values) and, with `detour_probe`, the detour probe written into
/// `probe` (one value per library row; empty otherwise). Training encodes its samples with the
/// same functions.
pub fn encode_query(
    robot: &RobotModel,
    config: &NetworkConfig,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    (grid, probe): (&mut [f32], &mut [f32]),
) -> Result<Context, NetworkError> {
    let context = encode_inputs(robot, config, checker, q_init, q_goal, grid)?;
    encode_probe(robot, config, checker, q_init, q_goal, probe);
    Ok(context)
}

/// The context tensor and the map input of [`encode_query`], without the probe.
fn encode_inputs(
    robot: &RobotModel,
    config: &NetworkConfig,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    grid: &mut [f32],
) -> Result<Context, NetworkError> {
    let shapes = Shapes::of(checker);
    let context = encode_context(robot, q_init, q_goal, shapes).map_err(|e| NetworkError::Query(e.to_string()))?;
    encode_map_into(robot, shapes, checker.floor_z(), q_init, q_goal, config.line_channel_samples(), grid);
    Ok(context)
}

/// The detour probe of [`encode_query`] (nothing without `detour_probe`).
fn encode_probe(
    robot: &RobotModel,
    config: &NetworkConfig,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    probe: &mut [f32],
) {
    if config.detour_probe {
        crate::detours::probe_into(robot, checker, q_init, q_goal, &config.detours, &config.probe_points, probe);
    }
}

impl QueryPlanner for LearnedPlanner {
    fn name(&self) -> &str {
        "flashplan"
    }

    /// `success` is "predicted feasible"; `path` and `times` are the network's trajectory as
    /// predicted (post-processed, never repaired), executed on [`EXECUTED_CURVE`] through them.
    /// Start and goal are checked first like every planner does.
    fn plan(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        _request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        flashplan_planning::check_finite(q_init, q_goal)?;
        let start = Instant::now();
        let invalid = invalid_endpoint(checker, q_init, q_goal);
        let mut result = PlanResult::empty("flashplan", PlanStatus::PredictedInfeasible);
        result.validity_checks = 2;
        result.iterations = 1;
        if let Some(status) = invalid {
            result.status = status;
            result.planning_time_us = start.elapsed().as_secs_f64() * 1e6;
            return Ok(result);
        }
        let t = self.predict(checker, q_init, q_goal).map_err(|e| PlanError::InvalidInput(e.to_string()))?;
        Ok(self.answer(t, start))
    }
}

/// Names accepted by [`planner_by_name`]: the classical planners, `flashplan` and
/// `flashplan-verified`.
pub fn planner_names() -> Vec<&'static str> {
    let mut names = flashplan_planning::PLANNER_NAMES.to_vec();
    names.extend(["flashplan", "flashplan-verified"]);
    names
}

/// What the learned planners are built from.
#[derive(Debug, Clone)]
pub struct LearnedOptions {
    /// The model to load.
    pub model: ModelSource,
    /// Deadline of `flashplan-verified` (s).
    pub deadline_s: f64,
    /// Longest local repair of `flashplan-verified` before its fallback (s).
    pub repair_budget_s: f64,
    /// `flashplan-verified`'s early "predicted infeasible": feasibility score below which the
    /// fallback gets at most `infeasible_budget_s` (0 = off).
    pub infeasible_score: f64,
    /// The fallback's budget below that score (s).
    pub infeasible_budget_s: f64,
    /// How long `flashplan-verified` runs RRT-Connect before the network (s; 0 = not at all).
    pub search_first_s: f64,
    /// Share of `flashplan-verified`'s fallback samples drawn near the network's path (0 = off)
    /// and how near (rad per joint).
    pub guide_bias: f64,
    /// How near, rad per joint.
    pub guide_radius: f64,
    /// When `flashplan` runs the detour probe.
    pub probe_schedule: ProbeSchedule,
    /// `flashplan-verified` certifies its plans in continuous time (true, the default) or
    /// checks them at the resolution only (false).
    pub certified: bool,
    /// `flashplan-verified`'s RRT-Connect (repair, search-first slice, fallback):
    /// [`RrtConnect::default`], or [`RrtConnect::vamp`] for cluttered scenes.
    pub search: RrtConnect,
    /// `flashplan-verified` races a second search on another core
    /// (`flashplan_planning::second_search`; default: where there are two cores or more).
    pub second_search: bool,
}

impl Default for LearnedOptions {
    fn default() -> Self {
        LearnedOptions {
            model: ModelSource::Embedded,
            deadline_s: crate::verified::DEFAULT_DEADLINE_S,
            repair_budget_s: crate::verified::LOCAL_REPAIR_BUDGET_S,
            infeasible_score: crate::verified::INFEASIBLE_SCORE,
            infeasible_budget_s: crate::verified::INFEASIBLE_BUDGET_S,
            search_first_s: crate::verified::SEARCH_FIRST_S,
            guide_bias: crate::verified::GUIDE_BIAS,
            guide_radius: crate::verified::GUIDE_RADIUS,
            probe_schedule: ProbeSchedule::default(),
            certified: true,
            search: RrtConnect::default(),
            second_search: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
        }
    }
}

/// Any planner by name, classical or learned (`flashplan`, `flashplan-verified`), as one
/// [`QueryPlanner`].
pub fn planner_by_name(
    name: &str,
    options: &LearnedOptions,
    robot: &RobotModel,
) -> Result<Box<dyn QueryPlanner>, NetworkError> {
    match name {
        "flashplan" => {
            let mut planner = LearnedPlanner::new(&options.model, robot)?;
            planner.set_probe_schedule(options.probe_schedule);
            return Ok(Box::new(planner));
        }
        "flashplan-verified" => {
            let mut planner = crate::verified::VerifiedPlanner::new(&options.model, robot, options.deadline_s)?;
            planner.set_repair_budget(options.repair_budget_s)?;
            planner.set_infeasible_cutoff(options.infeasible_score, options.infeasible_budget_s)?;
            planner.set_search_first(options.search_first_s)?;
            planner.set_fallback_guide(options.guide_bias, options.guide_radius)?;
            planner.set_certified(options.certified);
            planner.set_search(options.search.clone());
            planner.set_second_search(options.second_search);
            return Ok(Box::new(planner));
        }
        _ => {}
    }
    flashplan_planning::Classical::by_name(name)
        .map(|p| Box::new(p) as Box<dyn QueryPlanner>)
        .map_err(|_| NetworkError::Query(format!("unknown planner `{name}` (valid: {})", planner_names().join(", "))))
}
