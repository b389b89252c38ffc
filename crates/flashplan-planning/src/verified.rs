//! The verified planner: candidate paths from a [`Proposer`] (in FlashPlan, the network),
//! densely validated, repaired when needed, within a deadline, and never returned invalid.
//!
//! Stages, in order of cost (each runs only if the previous did not give a valid plan):
//! 0. `straight_line`: the segment q_init -> q_goal, densely checked: the shortest plan there
//!    is, rejected in microseconds, and valid for most random queries. Optionally
//!    `search_first` ([`SEARCH_FIRST_S`], 0 by default): RRT-Connect for that long; the
//!    fallback resumes its search ([`RrtConnectSearch`]).
//! 1. `network`: the proposer's candidates in its order, each densely validated on the
//!    rest-to-rest polyline through its points ([`CANDIDATE_CURVE`]) with the joint limits
//!    whatever the feasibility score says: the first (`network`), the others
//!    (`network_alternative`) and library detours (`network_detour`); candidates the proposer
//!    marks [`ProposedPath::blocked`] are skipped unchecked.
//! 2. `local_repair`: RRT-Connect between the first candidate's valid prefix and suffix, for
//!    at most `repair_budget` ([`LOCAL_REPAIR_BUDGET_S`], 0 by default: skipped).
//! 3. `fallback`: RRT-Connect (or the search-first one resumed) for the time that is left,
//!    half its samples near the candidates that failed ([`Guide`], [`GUIDE_BIAS`],
//!    [`GUIDE_RADIUS`]). Below the feasibility score [`INFEASIBLE_SCORE`] the candidates are
//!    skipped and the fallback gets at most [`INFEASIBLE_BUDGET_S`], then the answer is
//!    "predicted infeasible" (no plan).
//!
//! Beside them, from the moment the straight line fails: `second_search`
//! ([`crate::second_search`], [`Verified::set_second_search`]), an unguided RRT-Connect on
//! another core that searches while the network stage runs and then races the fallback; the
//! first to find a path stops the other, and a searched path is reduced and certified in two
//! halves, one per thread ([`crate::second_search`] says how neither thread waits on the other).
//!
//! With `request.simplify` (ball catching) a valid plan is then shortcut and executed on the
//! certified spline when that is valid, as the classical planners' plans are. A goal set
//! ([`QueryPlanner::plan_goals`]) checks every goal's line, asks the proposer for the best
//! [`NETWORK_GOALS`] valid goals at once ([`Proposer::propose_goals`]), checks their
//! candidates goal by goal and runs the fallback towards all of them.
//!
//! Certified ([`Verified::set_certified`], on by default): every plan returned is proved
//! collision-free in continuous time, not only at 0.02 rad samples
//! (`flashplan_scene::collision::certified`): the straight line and the candidates pass the
//! certified check instead of the sampled one (it implies every sample valid, and its coarse
//! screen rejects colliding motions about as fast; a candidate passes the sampled check
//! first, which finds its thin collisions sooner), a searched path is reduced with certified
//! checks before it is returned (stage `certify`, [`crate::path::reduce`]; a kept segment the
//! certification refuses, a contact thinner than the samples, is re-planned by
//! [`certified_search`] for the time left, stage `certified_search`, or the answer is "no
//! plan"), and a simplified plan keeps its shortcuts only when their executed
//! curve is certified. Every certification gives up at the answer's deadline.
//! What it costs, against sampling only (`set_certified(false)`), on 10,000 fresh queries at
//! 2 ms: docs/decisions.md.
//!
//! Invariants: the deadline covers the whole answer; when it passes the result is "no plan
//! within the deadline" (status `timeout`), never an unchecked plan. Stage 1 is skipped when
//! less time is left than [`NETWORK_HEADROOM`] times the running estimate of its duration (an
//! outlier counts at most twice; an estimate older than [`ESTIMATE_LIFETIME`] is re-measured).
//! Why each default is what it is, with its number: docs/decisions.md.
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use flashplan_robot::JointVector;
use flashplan_scene::CollisionChecker;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::path::{CurveKind, ExecutedCurve};
use crate::planners::rrt_connect::{Guide, RrtConnect, RrtConnectSearch};
use crate::second_search::{Race, SecondSearch};
use crate::{
    plan_uncertified, PlanError, PlanRequest, PlanResult, PlanStatus, PlanningContext, QueryPlanner, Stage, Termination,
};

/// The curve a candidate is checked on: the rest-to-rest polyline through its points, which
/// never leaves the joint-limit box and batches its checks points first.
pub const CANDIDATE_CURVE: CurveKind = CurveKind::Polyline;

/// What proposes candidate paths for a query, with a feasibility score: the network, in
/// FlashPlan. The verified planner checks every candidate, so a proposer only has to be
/// useful, never right.
pub trait Proposer: Send {
    /// Candidates for one query whose start and goal the caller checked valid; `None` when
    /// the proposer has nothing to say (e.g. a scene it cannot encode): the search answers.
    fn propose(&mut self, checker: &CollisionChecker, q_init: &JointVector, q_goal: &JointVector) -> Option<Proposal>;

    /// Candidates for one start and several valid goals (one [`Proposal`] per goal, in their
    /// order); by default [`Self::propose`] goal by goal, a network batches them.
    fn propose_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
    ) -> Option<Vec<Proposal>> {
        goals.iter().map(|g| self.propose(checker, q_init, g)).collect()
    }

    /// Proposals scoring below `score` will not be checked: the proposer may skip work for
    /// them (the network its detour probe). Called whenever the cut-off changes.
    fn set_unchecked_below(&mut self, _score: f64) {}
}

/// A proposer's answer for one query.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Proposal {
    /// How likely a valid path exists, in [0, 1].
    pub feasibility: f64,
    /// The candidates, best first.
    pub candidates: Vec<ProposedPath>,
}

/// One proposed path.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProposedPath {
    /// Times of the points, 0 to 1 (the spline [`crate::PlanResult::times`] when it is chosen).
    pub s: Vec<f64>,
    /// The points, q_init first and q_goal last.
    pub q: Vec<JointVector>,
    /// A detour from a fixed library (reported as stage `network_detour`).
    pub detour: bool,
    /// Known to be invalid without a check (the network's probe): skipped, but still a
    /// region the fallback's guide samples near.
    pub blocked: bool,
}

/// The network stage runs only while at least this many times its estimated duration is left,
/// i.e. the fallback keeps twice what the stage takes (see the module docs).
pub const NETWORK_HEADROOM: u32 = 3;

/// Default deadline of the whole answer (s).
pub const DEFAULT_DEADLINE_S: f64 = 2e-3;

/// Default longest local repair before the fallback takes over (s): none. Measured on 10,000
/// fresh queries (docs/decisions.md): budgets of 0.15 and 0.5 ms and no cap all solved fewer
/// queries and had a longer tail than a fresh search right after the network.
pub const LOCAL_REPAIR_BUDGET_S: f64 = 0.0;

/// Default share of the fallback's samples drawn near the network's candidates (0 would turn
/// the guide off), and how near (rad per joint). Tuned on the feasible queries RRT-Connect finds
/// hard (docs/decisions.md): 93.0 % solved within 1.9 ms against 87.4 % uniform.
pub const GUIDE_BIAS: f64 = 0.5;
/// See [`GUIDE_BIAS`].
pub const GUIDE_RADIUS: f64 = 0.8;

/// Default feasibility score below which the fallback is cut short (0 would turn it off).
/// With RRT-Connect's balanced trees, four alternating runs on two fresh 10k sets
/// (docs/decisions.md): the same success as without it (within 1 query of RRT-Connect's either
/// way), and the whole-answer p99 ~0.5 ms instead of the 2 ms deadline (0.32-0.5 ms with the
/// batched extension checks since), as ~85 % of the queries no planner solves score below it.
pub const INFEASIBLE_SCORE: f64 = 0.1;
/// Default longest fallback for a query below [`INFEASIBLE_SCORE`] (s). With the candidates
/// skipped it starts ~60 us into the answer, so such answers end near 0.4 ms; 0.2 ms gave the
/// same success in alternating runs, and the extra 0.1 ms covers slow phases of the machine
/// (docs/decisions.md).
pub const INFEASIBLE_BUDGET_S: f64 = 3e-4;

/// The running estimate after a network stage that took `took`: 1/8 weight per answer, one
/// answer counting at most twice the estimate (a thread preempted once, a page fault) so that a
/// single outlier cannot push the estimate past the deadline's share.
pub fn updated_estimate(estimate: Duration, took: Duration) -> Duration {
    if estimate.is_zero() {
        return took;
    }
    (estimate * 7 + took.min(estimate * 2)) / 8
}

/// How long an estimate that keeps the network stage skipped stays trusted: after that the next
/// query runs the stage anyway and its duration replaces the estimate. Without it, an estimate
/// learned in a slow phase of the machine (or from a slow first answer) skipped the stage for
/// the planner's lifetime (seen once in a bench run: 39 % fallback answers instead of 7 %); a
/// per-skip decay instead retried it every few queries where it genuinely does not fit (at a
/// 0.5 ms deadline: 110 fewer solved of 10,000). One retry per second costs nothing measurable.
pub const ESTIMATE_LIFETIME: Duration = Duration::from_secs(1);

/// Default time RRT-Connect searches before the network stage (s): none, the order,
/// which has the lower p99 (see the module docs).
pub const SEARCH_FIRST_S: f64 = 0.0;

/// Stage names, in the order they run.
pub const STAGES: [&str; 5] = ["straight_line", "search_first", "network", "local_repair", "fallback"];

/// How the fallback's RRT-Connect leans on the network's path ([`Guide`]): the share of its
/// samples drawn near the path and how near (rad, per joint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuideSettings {
    /// Share of the fallback's samples drawn near the path.
    pub bias: f64,
    /// How near (rad, per joint).
    pub radius: f64,
}

/// When to give up early on a query the feasibility head calls infeasible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InfeasibleCutoff {
    /// Feasibility score below which the query is treated as infeasible.
    pub score: f64,
    /// Longest fallback search for such a query.
    pub budget: Duration,
}

/// The verified planner (see the module doc): the proposer's candidates checked, then local
/// repair and RRT-Connect within one deadline.
pub struct Verified<P> {
    name: &'static str,
    proposer: P,
    /// Wall-clock deadline of the whole answer.
    pub deadline: Duration,
    /// Time the local repair may take before the fallback starts.
    pub repair_budget: Duration,
    /// Time RRT-Connect searches before the network stage; the fallback goes on with that
    /// search rather than starting again.
    search_first: Duration,
    /// Early "predicted infeasible" answers (None: every query gets the whole deadline).
    infeasible_cutoff: Option<InfeasibleCutoff>,
    /// The fallback's samples biased towards the candidates (None: uniform).
    fallback_guide: Option<GuideSettings>,
    /// Running mean of the network stage's duration (start/goal checks, proposal, candidate
    /// checks; [`updated_estimate`]), zero until the first proposal.
    inference_estimate: Duration,
    /// When the estimate last learned from a network stage ([`ESTIMATE_LIFETIME`]).
    estimated_at: Option<Instant>,
    estimate_lifetime: Duration,
    /// Goals besides q_goal that the searches may reach too (set by `plan_goals` for one answer).
    other_goals: Vec<JointVector>,
    /// The proposal for the next `plan` call's query, made in `plan_goals`' batch.
    pending: Option<Proposal>,
    /// Which stages after the straight line run (`plan_goals` splits one answer by goal).
    stages: StageSet,
    /// Plans are certified in continuous time (the module doc).
    certified: bool,
    /// The searches' RRT-Connect settings (range, balance, dynamic domain, connect step,
    /// sampler); their chains and guide are the answer's own.
    search: RrtConnect,
    /// A second search on another core ([`crate::second_search`]; [`Verified::set_second_search`]).
    second_search: bool,
    /// Its thread, started on first use.
    second: Option<SecondSearch>,
}

/// The stages after the straight line that one `plan` call runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StageSet {
    All,
    /// The network and its candidates only (no plan when they all fail).
    NetworkOnly,
    /// Straight to the fallback search.
    FallbackOnly,
}

/// Goals whose network candidates `plan_goals` checks, best first.
pub const NETWORK_GOALS: usize = 3;

impl<P: Proposer> Verified<P> {
    /// The planner called `name`, with `proposer`'s candidates and a deadline of `deadline_s`
    /// seconds, the other settings at their defaults.
    pub fn new(name: &'static str, proposer: P, deadline_s: f64) -> Result<Verified<P>, PlanError> {
        if !(deadline_s.is_finite() && deadline_s > 0.0) {
            return Err(invalid(format!("the deadline must be finite and > 0 s, got {deadline_s}")));
        }
        let mut planner = Verified {
            name,
            proposer,
            deadline: Duration::from_secs_f64(deadline_s),
            repair_budget: Duration::from_secs_f64(LOCAL_REPAIR_BUDGET_S),
            search_first: Duration::from_secs_f64(SEARCH_FIRST_S),
            infeasible_cutoff: None,
            fallback_guide: None,
            inference_estimate: Duration::ZERO,
            estimated_at: None,
            estimate_lifetime: ESTIMATE_LIFETIME,
            other_goals: Vec::new(),
            pending: None,
            stages: StageSet::All,
            certified: true,
            search: RrtConnect::default(),
            second_search: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            second: None,
        };
        planner.set_infeasible_cutoff(INFEASIBLE_SCORE, INFEASIBLE_BUDGET_S)?;
        planner.set_fallback_guide(GUIDE_BIAS, GUIDE_RADIUS)?;
        Ok(planner)
    }

    /// The proposer.
    pub fn proposer(&self) -> &P {
        &self.proposer
    }

    /// The proposer, to change its settings.
    pub fn proposer_mut(&mut self) -> &mut P {
        &mut self.proposer
    }

    /// The fallback's sampling prior (None: uniform, RRT-Connect's own).
    pub fn fallback_guide(&self) -> Option<GuideSettings> {
        self.fallback_guide
    }

    /// Draws `bias` of the fallback's samples near the network's candidates, every one of
    /// which failed its check, within `radius` rad per joint ([`Guide`]); `bias` 0 turns it
    /// off. A query below the infeasible cut-off has no candidates and searches uniformly.
    pub fn set_fallback_guide(&mut self, bias: f64, radius: f64) -> Result<(), PlanError> {
        if !(0.0..=1.0).contains(&bias) {
            return Err(invalid(format!("the guide bias must be in [0, 1], got {bias}")));
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(invalid(format!("the guide radius must be finite and > 0 rad, got {radius}")));
        }
        self.fallback_guide = (bias > 0.0).then_some(GuideSettings { bias, radius });
        Ok(())
    }

    /// The planner's estimate of its network stage's duration, inference and candidate checks
    /// (learned from its answers).
    pub fn inference_estimate(&self) -> Duration {
        self.inference_estimate
    }

    /// Overrides that estimate (e.g. with a benchmark's figure before the first query); the
    /// planner goes on updating it.
    pub fn set_inference_estimate(&mut self, estimate: Duration) {
        self.estimated_at = Some(Instant::now());
        self.inference_estimate = estimate;
    }

    /// Overrides [`ESTIMATE_LIFETIME`] (zero: a skip-worthy estimate is always re-measured).
    pub fn set_estimate_lifetime(&mut self, lifetime: Duration) {
        self.estimate_lifetime = lifetime;
    }

    /// The early "predicted infeasible" rule (None: off).
    pub fn infeasible_cutoff(&self) -> Option<InfeasibleCutoff> {
        self.infeasible_cutoff
    }

    /// Gives the fallback at most `budget_s` on queries whose feasibility score is below
    /// `score`, then answers "predicted infeasible"; `score` 0 turns it off.
    pub fn set_infeasible_cutoff(&mut self, score: f64, budget_s: f64) -> Result<(), PlanError> {
        if !(0.0..=1.0).contains(&score) {
            return Err(invalid(format!("the infeasible cut-off score must be in [0, 1], got {score}")));
        }
        if !(budget_s.is_finite() && budget_s >= 0.0) {
            return Err(invalid(format!("the infeasible search budget must be finite and >= 0 s, got {budget_s}")));
        }
        self.infeasible_cutoff =
            (score > 0.0).then(|| InfeasibleCutoff { score, budget: Duration::from_secs_f64(budget_s) });
        // Such a query's candidates are not checked.
        self.proposer.set_unchecked_below(score);
        Ok(())
    }

    /// Sets how long RRT-Connect searches before the network stage (s; 0, the default: not
    /// at all). The search stops between iterations; the fallback resumes it.
    pub fn set_search_first(&mut self, seconds: f64) -> Result<(), PlanError> {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(invalid(format!("the search-first time must be finite and >= 0 s, got {seconds}")));
        }
        self.search_first = Duration::from_secs_f64(seconds);
        Ok(())
    }

    /// How long RRT-Connect searches before the network.
    pub fn search_first(&self) -> Duration {
        self.search_first
    }

    /// Whether a second RRT-Connect search runs on another core from the moment the straight
    /// line fails ([`crate::second_search`]; on by default where the machine has two cores or
    /// more). Requests with an iteration limit (machine-independent budgets) never race one.
    pub fn set_second_search(&mut self, on: bool) {
        self.second_search = on;
        if !on {
            self.second = None;
        }
    }

    /// Whether the second search runs ([`Verified::set_second_search`]).
    pub fn second_search(&self) -> bool {
        self.second_search
    }

    /// A second search for this answer (`ends`: q_init, q_goal, the other goals, both valid)
    /// until `deadline`, where it is on, the request has no iteration limit and a fallback may
    /// follow.
    fn race(
        &mut self,
        checker: &CollisionChecker,
        (q_init, q_goal, other_goals): (&JointVector, &JointVector, &[JointVector]),
        request: &PlanRequest,
        deadline: Instant,
    ) -> Option<Race> {
        if !self.second_search || self.stages == StageSet::NetworkOnly || request.termination.max_iterations.is_some() {
            return None;
        }
        if self.second.is_none() {
            self.second = SecondSearch::start();
        }
        let goals = std::iter::once(*q_goal).chain(other_goals.iter().copied()).collect();
        // Its own random stream, apart from the fallback's.
        let seed = request.seed ^ 0x9e37_79b9_7f4a_7c15;
        let certify = self.certified.then_some(deadline);
        self.second.as_mut()?.race(checker, &self.search, (q_init, goals), seed, (deadline, certify))
    }

    /// Whether plans are certified collision-free in continuous time (true, the default) or
    /// checked at the checker's resolution like the classical planners' (false: faster, the
    /// module doc says by how much).
    pub fn set_certified(&mut self, certified: bool) {
        self.certified = certified;
    }

    /// See [`Self::set_certified`].
    pub fn certified(&self) -> bool {
        self.certified
    }

    /// The RRT-Connect settings of the local repair, the search-first slice and the fallback
    /// ([`RrtConnect::default`] unless set; [`RrtConnect::vamp`] suits cluttered scenes such as
    /// MotionBenchMaker's). Their start and goal chains, guide and direct check are ignored:
    /// each answer sets its own.
    pub fn set_search(&mut self, settings: RrtConnect) {
        self.search = RrtConnect {
            check_direct: false,
            start_chain: Vec::new(),
            goal_chain: Vec::new(),
            guide: None,
            ..settings
        };
    }

    /// See [`Self::set_search`].
    pub fn search(&self) -> &RrtConnect {
        &self.search
    }

    /// Sets the longest local repair (s; 0 goes straight from the network to the fallback).
    pub fn set_repair_budget(&mut self, seconds: f64) -> Result<(), PlanError> {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(invalid(format!("the repair budget must be finite and >= 0 s, got {seconds}")));
        }
        self.repair_budget = Duration::from_secs_f64(seconds);
        Ok(())
    }
}

/// Clock and per-stage bookkeeping of one answer.
struct Stages {
    start: Instant,
    deadline: Duration,
    last: Instant,
    times: Vec<(Stage, f64)>,
}

impl Stages {
    fn lap(&mut self, stage: Stage) {
        let now = Instant::now();
        self.times.push((stage, (now - self.last).as_secs_f64() * 1e6));
        self.last = now;
    }

    fn remaining(&self) -> Option<Duration> {
        self.deadline.checked_sub(self.start.elapsed()).filter(|d| !d.is_zero())
    }
}

/// A search stage's limit: `time`, and the request's iteration limit if it has one (the tests'
/// machine-independent budgets).
fn stage_termination(time: Duration, request: &PlanRequest) -> Termination {
    match request.termination.max_iterations {
        Some(n) => Termination::either(time.as_secs_f64(), n),
        None => Termination::time_limit_s(time.as_secs_f64()),
    }
}

/// RRT-Connect between two valid configurations, its trees started from `chains` (see
/// [`RrtConnect::start_chain`]), for at most `time` (and the request's iteration budget, if
/// any), segments checked, no certification.
fn rrt_connect(
    settings: &RrtConnect,
    checker: &CollisionChecker,
    a: &JointVector,
    b: &JointVector,
    chains: (Vec<JointVector>, Vec<JointVector>),
    time: Duration,
    request: &PlanRequest,
) -> Option<Vec<JointVector>> {
    let req = PlanRequest { termination: stage_termination(time, request), seed: request.seed, simplify: false };
    // The straight line was the first stage.
    let mut planner =
        RrtConnect { check_direct: false, start_chain: chains.0, goal_chain: chains.1, ..settings.clone() };
    let r = plan_uncertified(&mut planner, checker, a, b, &req).ok()?;
    r.success.then_some(r.path)
}

/// The answer's own RRT-Connect search (the search-first slice and the fallback): its context,
/// random stream (`request.seed`, as RRT-Connect alone seeds it) and deadline last for the whole
/// answer, so the fallback goes on where the slice stopped.
pub(crate) struct Search<'c> {
    ctx: PlanningContext<'c>,
    rng: ChaCha8Rng,
    deadline: Termination,
    search: RrtConnectSearch,
    /// Time searched so far.
    searched: Duration,
}

impl<'c> Search<'c> {
    /// A search that stops `time_left` from now (and at the request's iteration limit, if any,
    /// or once `stop` is set), its goal tree rooted at `q_goal` and every one of `other_goals`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        settings: &RrtConnect,
        checker: &'c CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        other_goals: &[JointVector],
        time_left: Duration,
        request: &PlanRequest,
        stop: Option<Arc<AtomicBool>>,
    ) -> Search<'c> {
        let ctx = PlanningContext::new(checker);
        let mut deadline = stage_termination(time_left, request);
        if let Some(stop) = stop {
            deadline = deadline.or_stopped(stop);
        }
        deadline.start();
        // The straight line was the first stage.
        let search = if other_goals.is_empty() {
            RrtConnectSearch::new(settings, &ctx, q_init, q_goal)
        } else {
            let goals: Vec<JointVector> = std::iter::once(*q_goal).chain(other_goals.iter().copied()).collect();
            RrtConnectSearch::with_goals(settings, &ctx, q_init, &goals)
        };
        Search { ctx, rng: ChaCha8Rng::seed_from_u64(request.seed), deadline, search, searched: Duration::ZERO }
    }

    /// Searches for at most `budget` more (None: until the deadline), stopping between
    /// iterations; a found path is valid by construction ([`planned`]).
    pub(crate) fn run(&mut self, budget: Option<Duration>) -> Option<Vec<JointVector>> {
        let mut slice = budget.map_or_else(Termination::unlimited, |b| Termination::time_limit_s(b.as_secs_f64()));
        slice.start();
        let started = Instant::now();
        let path = self.search.run(&mut self.ctx, &slice, &self.deadline, &mut self.rng);
        self.searched += started.elapsed();
        path.map(|p| planned(self.ctx.checker, p))
    }
}

/// The straight motion a -> b passes: certified in continuous time (which implies every
/// sample valid, and whose coarse screen rejects most colliding motions about as fast as the
/// sampled check) until the answer's deadline `certify` (a certification still running then
/// gives up: not certified), or, without one, sampled at the resolution.
fn motion_passes(checker: &CollisionChecker, a: &JointVector, b: &JointVector, certify: Option<Instant>) -> bool {
    match certify {
        Some(deadline) => checker.certify_motion_until(a, b, Some(deadline)).is_some(),
        None => checker.is_motion_valid(a, b),
    }
}

/// [`motion_passes`] for an executed curve (a candidate), sampled first when certifying: where
/// a candidate collides over less than the certification's coarse screen steps, the
/// certification bisects down to the contact record by record (~3 us each) while the sampled
/// check finds it in a few batches; a valid candidate pays one sampled check more. The straight
/// line, valid for most queries, goes to the certification directly (docs/decisions.md).
fn curve_passes(checker: &CollisionChecker, curve: &ExecutedCurve, certify: Option<Instant>) -> bool {
    match certify {
        Some(deadline) => curve.is_valid(checker) && curve.certify_until(checker, Some(deadline)).is_some(),
        None => curve.is_valid(checker),
    }
}

/// A planned path is valid as a polyline by construction: every node passed `is_valid` and
/// every edge `is_interior_valid`, which is what the polyline check runs, and a motion samples
/// the same configurations in either direction (so goal-tree edges walked backwards keep their
/// verdicts). Re-checking it whole cost ~100 us per answer; debug builds (the tests) still do,
/// and `flashplan bench verified` checks every returned plan densely.
fn planned(checker: &CollisionChecker, path: Vec<JointVector>) -> Vec<JointVector> {
    debug_assert!(
        ExecutedCurve::through(CurveKind::Polyline, &path).is_ok_and(|c| c.is_valid(checker)),
        "a planned path failed the polyline check"
    );
    path
}

/// The valid prefix and suffix of `points` (start and goal valid): the interior points
/// reached from the start through valid segments before the first bad one, and those reached
/// back from the goal, in path order.
fn valid_chains(checker: &CollisionChecker, points: &[JointVector]) -> (Vec<JointVector>, Vec<JointVector>) {
    let last = points.len() - 1;
    let step_ok =
        |a: usize, b: usize| checker.is_valid(&points[b]) && checker.is_interior_valid(&points[a], &points[b]);
    let mut head = 0;
    while head < last && step_ok(head, head + 1) {
        head += 1;
    }
    let mut tail = last;
    while tail > head + 1 && step_ok(tail, tail - 1) {
        tail -= 1;
    }
    // An all-valid path never gets here (the network stage returned it).
    let head = head.min(last - 1);
    (points[1..=head].to_vec(), points[tail.max(head + 1)..last].to_vec())
}

impl<P: Proposer> QueryPlanner for Verified<P> {
    fn name(&self) -> &str {
        self.name
    }

    /// `request.termination`'s iteration limit (if any) bounds each RRT-Connect stage, its time
    /// limit the whole answer when shorter than the deadline; `request.seed` seeds them.
    fn plan(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        crate::check_finite(q_init, q_goal)?;
        let other_goals = std::mem::take(&mut self.other_goals);
        let other_goals = other_goals.as_slice();
        let deadline = request.termination.time_limit.map_or(self.deadline, |t| t.min(self.deadline));
        let now = Instant::now();
        let mut stages = Stages { start: now, deadline, last: now, times: Vec::new() };
        // Certifications give up at the answer's deadline.
        let certify = self.certified.then_some(now + deadline);
        // 0. The straight line (`is_motion_valid` checks start and goal first; the learned
        //    planner reports which one is invalid below).
        let line_ok = motion_passes(checker, q_init, q_goal, certify);
        stages.lap(Stage::StraightLine);
        if line_ok {
            let result = PlanResult::empty(self.name, PlanStatus::Solved);
            let path = vec![*q_init, *q_goal];
            // Proved by its own check: straight to the answer.
            let answer = (path, None, CurveKind::Polyline);
            return Ok(finish_solved(result, stages, Stage::StraightLine, answer, checker, request, certify));
        }
        // Checked once for every stage below (the learned planner reports which end is invalid).
        let invalid = invalid_endpoint(checker, q_init, q_goal);
        // The second search, on another core from now on (stopped when this answer ends).
        let race = invalid
            .is_none()
            .then(|| self.race(checker, (q_init, q_goal, other_goals), request, now + deadline))
            .flatten();
        let flag = || race.as_ref().map(Race::found_flag);
        // RRT-Connect first, for `search_first` (the fallback resumes this search).
        let mut search = None;
        if !self.search_first.is_zero() {
            if let Some(status) = invalid {
                stages.lap(Stage::SearchFirst);
                return Ok(invalid_query(PlanResult::empty(self.name, status), stages));
            }
            if let Some(left) = stages.remaining() {
                let mut first = Search::new(&self.search, checker, q_init, q_goal, other_goals, left, request, flag());
                let path = first.run(Some(self.search_first));
                stages.lap(Stage::SearchFirst);
                if let Some(path) = path {
                    let result = PlanResult::empty(self.name, PlanStatus::Solved);
                    return Ok(finish_planned(
                        result,
                        stages,
                        Stage::SearchFirst,
                        path,
                        (checker, &self.search, race.as_ref()),
                        request,
                        certify,
                    ));
                }
                search = Some(first);
            }
        }
        let pending = self.pending.take();
        let stale = self.estimated_at.is_some_and(|at| at.elapsed() > self.estimate_lifetime);
        let fits = stages.remaining().is_some_and(|t| t >= self.inference_estimate * NETWORK_HEADROOM);
        let run_network = self.stages != StageSet::FallbackOnly
            && (pending.is_some() || fits || (stale && stages.remaining().is_some()));
        if !run_network {
            if self.stages == StageSet::NetworkOnly {
                return Ok(no_plan(PlanResult::empty(self.name, PlanStatus::Timeout), stages));
            }
            // Too late for the network stage to leave the fallback its share: the fallback
            // gets the time.
            let result = PlanResult::empty(self.name, invalid.unwrap_or(PlanStatus::Timeout));
            if self.stages != StageSet::FallbackOnly {
                stages.lap(Stage::NetworkSkipped);
            }
            if invalid.is_some() {
                return Ok(invalid_query(result, stages));
            }
            let ends = (q_init, q_goal, other_goals);
            let search = (search, &self.search, race.as_ref());
            return Ok(fallback_only(result, stages, search, checker, ends, request, certify));
        }
        // Start/goal checks and the proposal (a network that cannot encode the scene, e.g.
        // more than 6 boxes, proposes nothing: straight to the fallback).
        let inference_start = Instant::now();
        let batched = pending.is_some();
        let proposal = match (invalid, pending) {
            (Some(_), _) => None,
            // Proposed in `plan_goals`' batch.
            (None, Some(p)) => Some(p),
            (None, None) => self.proposer.propose(checker, q_init, q_goal),
        };
        let mut result = PlanResult::empty(self.name, invalid.unwrap_or(PlanStatus::Timeout));
        result.validity_checks = 2;
        result.iterations = 1;
        stages.lap(Stage::Network);
        if invalid.is_some() {
            return Ok(invalid_query(result, stages));
        }
        let proposal = match proposal {
            Some(p) => p,
            // No proposal: only the fallback can answer.
            None if self.stages == StageSet::NetworkOnly => return Ok(no_plan(result, stages)),
            None => {
                let ends = (q_init, q_goal, other_goals);
                let search = (search, &self.search, race.as_ref());
                return Ok(fallback_only(result, stages, search, checker, ends, request, certify));
            }
        };
        result.feasibility = Some(proposal.feasibility);
        // 1. The candidates on the rest-to-rest polyline through their points (CANDIDATE_CURVE),
        //    densely validated with the limits. `flashplan` executes the spline through the
        //    predicted times, which is as often valid with the shipped model, but checking it
        //    first made this planner slower (p90 198 vs 161-167 us on fresh 10k, two
        //    alternating runs: its samples are evaluated and checked without the polyline's
        //    points-first batching), and the polyline never leaves the limits box;
        //    `request.simplify` upgrades a valid plan to the certified spline afterwards.
        //    A colliding candidate is rejected in a few microseconds. Blocked ones (the
        //    network's probe: a middle point of a detour collides or leaves the limits) are
        //    skipped unchecked (they could only be valid where the executed curve drops that
        //    point as padding near q_goal: a rare plan given up for ~3 us per row).
        //    A query below the infeasible cut-off skips this stage: the network solved ~0.1 %
        //    of all queries there, each of which RRT-Connect solves in under 0.1 ms, and the
        //    fallback's budget starts earlier.
        let cut_off = self.infeasible_cutoff.filter(|c| proposal.feasibility < c.score);
        let mut candidates: Vec<ProposedPath> = if cut_off.is_none() { proposal.candidates } else { Vec::new() };
        // The first candidate to check: the local repair's seeds.
        let knots = candidates.iter().find(|c| !c.blocked).map(|c| c.q.clone());
        // Up to ~20 candidates with a detour library: the deadline is checked before each.
        let valid = candidates.iter().position(|c| {
            !c.blocked
                && stages.remaining().is_some()
                && ExecutedCurve::from_predicted(CANDIDATE_CURVE, &c.s, &c.q)
                    .is_ok_and(|curve| curve_passes(checker, &curve, certify))
        });
        stages.lap(Stage::NetworkCheck);
        let took = inference_start.elapsed();
        // A stale estimate that would have skipped the stage is replaced by what it took (a
        // batched prediction was timed by `plan_goals`).
        if !batched {
            self.inference_estimate = if fits { updated_estimate(self.inference_estimate, took) } else { took };
            self.estimated_at = Some(Instant::now());
        }
        if let Some((rank, c)) = valid.map(|i| (i, candidates.swap_remove(i))) {
            let stage = match (rank, c.detour) {
                (0, _) => Stage::Network,
                (_, true) => Stage::NetworkDetour,
                _ => Stage::NetworkAlternative,
            };
            let answer = (c.q, Some(c.s), CANDIDATE_CURVE);
            return Ok(finish_solved(result, stages, stage, answer, checker, request, certify));
        }
        if self.stages == StageSet::NetworkOnly {
            return Ok(no_plan(result, stages));
        }
        // 2. Local repair, 3. fallback, while time is left; a query below the infeasible
        // cut-off gets only the cut-off's budget of fallback search.
        // Planned paths are valid by construction (`planned`).
        if stages.remaining().is_some() && !self.repair_budget.is_zero() && cut_off.is_none() {
            let chains = valid_chains(checker, knots.as_deref().unwrap_or(&[*q_init, *q_goal]));
            let repaired = stages
                .remaining()
                .and_then(|t| {
                    rrt_connect(&self.search, checker, q_init, q_goal, chains, t.min(self.repair_budget), request)
                })
                .map(|p| planned(checker, p));
            stages.lap(Stage::LocalRepair);
            if let Some(path) = repaired {
                return Ok(finish_planned(
                    result,
                    stages,
                    Stage::LocalRepair,
                    path,
                    (checker, &self.search, race.as_ref()),
                    request,
                    certify,
                ));
            }
        }
        if let Some(time) = stages.remaining() {
            // Below the cut-off the search-first slice counts against the budget.
            let searched = search.as_ref().map_or(Duration::ZERO, |s| s.searched);
            let budget = cut_off.map(|c| c.budget.saturating_sub(searched));
            // Every candidate the network proposed, all of which failed: near one of them
            // there is often a way through (their mixture guided best, docs/decisions.md).
            let guide = self.fallback_guide.filter(|_| !candidates.is_empty()).map(|g| Guide {
                paths: candidates.into_iter().map(|c| c.q).collect(),
                bias: g.bias,
                radius: g.radius,
            });
            let path = if budget.is_some_and(|b| b.is_zero()) {
                None
            } else {
                let search = search.get_or_insert_with(|| {
                    Search::new(&self.search, checker, q_init, q_goal, other_goals, time, request, flag())
                });
                search.search.set_guide(guide);
                search.run(budget)
            };
            stages.lap(Stage::Fallback);
            if let Some((stage, path)) = raced(path, race.as_ref()) {
                return Ok(finish_planned(
                    result,
                    stages,
                    stage,
                    path,
                    (checker, &self.search, race.as_ref()),
                    request,
                    certify,
                ));
            }
        }
        let mut result = no_plan(result, stages);
        if cut_off.is_some() {
            result.status = PlanStatus::PredictedInfeasible;
        }
        Ok(result)
    }

    /// A goal set (best first): the straight line to each goal in turn (stage 0), then one
    /// batched forward for the best [`NETWORK_GOALS`] goals and their candidates goal by goal,
    /// then the fallback's RRT-Connect with its goal tree grown from every goal. The deadline
    /// covers it all.
    fn plan_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        let first = goals.first().ok_or_else(|| PlanError::InvalidInput("the goal set is empty".into()))?;
        for g in goals {
            crate::check_finite(q_init, g)?;
        }
        let now = Instant::now();
        let deadline = request.termination.time_limit.map_or(self.deadline, |t| t.min(self.deadline));
        let mut stages = Stages { start: now, deadline, last: now, times: Vec::new() };
        let certify = self.certified.then_some(now + deadline);
        if let Some(g) = goals.iter().find(|g| motion_passes(checker, q_init, g, certify)) {
            stages.lap(Stage::StraightLine);
            let result = PlanResult::empty(self.name, PlanStatus::Solved);
            let answer = (vec![*q_init, *g], None, CurveKind::Polyline);
            return Ok(finish_solved(result, stages, Stage::StraightLine, answer, checker, request, certify));
        }
        let valid: Vec<JointVector> = goals.iter().copied().filter(|g| checker.is_valid(g)).collect();
        if valid.len() <= 1 {
            // One goal left (or none: the first goal's own InvalidGoal answer).
            return self.plan(checker, q_init, valid.first().unwrap_or(first), request);
        }
        // Each stage's call gets what is left of the answer's deadline.
        let left = |stages: &Stages| {
            let mut r = request.clone();
            r.termination.time_limit = Some(stages.remaining().unwrap_or(Duration::ZERO).max(Duration::from_nanos(1)));
            r
        };
        stages.lap(Stage::StraightLine);
        // One batched forward for the best goals (when it fits the deadline; otherwise each
        // call predicts for itself as time allows), then their candidates goal by goal.
        let batch = &valid[..valid.len().min(NETWORK_GOALS)];
        let fits =
            stages.remaining().is_some_and(|t| t >= self.inference_estimate * batch.len() as u32 * NETWORK_HEADROOM);
        let mut predictions = Vec::new().into_iter();
        if fits && checker.is_valid(q_init) {
            if let Some(p) = self.proposer.propose_goals(checker, q_init, batch) {
                predictions = p.into_iter();
            }
            stages.lap(Stage::NetworkBatch);
        }
        // Every call's stages, in order, are the answer's (each call's own line is in them).
        let mut times = std::mem::take(&mut stages.times);
        let mut result = None;
        for g in batch {
            if stages.remaining().is_none() {
                break;
            }
            self.pending = predictions.next();
            self.stages = StageSet::NetworkOnly;
            let r = self.plan(checker, q_init, g, &left(&stages));
            self.stages = StageSet::All;
            let r = r?;
            times.extend(r.stage_us.iter().cloned());
            if r.success {
                result = Some(r);
                break;
            }
        }
        self.pending = None;
        let mut result = match result {
            Some(r) => r,
            None => {
                self.other_goals = valid[1..].to_vec();
                self.stages = StageSet::FallbackOnly;
                let r = self.plan(checker, q_init, &valid[0], &left(&stages));
                self.stages = StageSet::All;
                let r = r?;
                times.extend(r.stage_us.iter().cloned());
                r
            }
        };
        result.stage_us = times;
        result.planning_time_us = now.elapsed().as_secs_f64() * 1e6;
        Ok(result)
    }
}

/// RRT-Connect for the time that is left (the search-first one resumed, if any), the only
/// stage after the straight line.
/// `ends`: q_init, q_goal and the other goals; `settings`: a new search's, where there is none.
fn fallback_only(
    result: PlanResult,
    mut stages: Stages,
    (search, settings, race): (Option<Search>, &RrtConnect, Option<&Race>),
    checker: &CollisionChecker,
    ends: (&JointVector, &JointVector, &[JointVector]),
    request: &PlanRequest,
    certify: Option<Instant>,
) -> PlanResult {
    let Some(time) = stages.remaining() else {
        return no_plan(result, stages);
    };
    let (q_init, q_goal, other_goals) = ends;
    let flag = race.map(Race::found_flag);
    let path = search
        .unwrap_or_else(|| Search::new(settings, checker, q_init, q_goal, other_goals, time, request, flag))
        .run(None);
    stages.lap(Stage::Fallback);
    match raced(path, race) {
        Some((stage, path)) => finish_planned(result, stages, stage, path, (checker, settings, race), request, certify),
        None => no_plan(result, stages),
    }
}

/// The fallback's own path, or else the second search's if it found one (which stopped the
/// fallback's), with the stage that found it.
fn raced(own: Option<Vec<JointVector>>, race: Option<&Race>) -> Option<(Stage, Vec<JointVector>)> {
    own.map(|p| (Stage::Fallback, p)).or_else(|| race?.path().map(|p| (Stage::SecondSearch, p)))
}

/// For execution quality (`request.simplify`, as ball catching asks): the valid path is
/// shortcut (every shortcut motion checked) and executed on the spline re-timed by arc length
/// when that is densely valid, else on the polyline, as for the classical planners.
fn simplified(
    checker: &CollisionChecker,
    path: &[JointVector],
    request: &PlanRequest,
) -> (Vec<JointVector>, CurveKind) {
    let mut ctx = PlanningContext::new(checker);
    let mut rng = ChaCha8Rng::seed_from_u64(request.seed);
    let p = crate::path::shortcut(&mut ctx, path, 100, &mut rng);
    let kind = crate::path::certify_executed_curve(checker, &p);
    (p, kind)
}

/// [`finish_solved`] for a searched path: a polyline with no predicted times, first reduced
/// ([`crate::path::reduce`]) with every motion checked as the answer's plans are, certified
/// when `certify` (the answer's deadline) is set. A kept segment the certification refuses (a
/// contact between its samples) is replaced by a [`certified_search`]'s path between its ends
/// for the time that is left (stage [`Stage::CertifiedSearch`]); without one by the deadline,
/// there is no plan.
#[allow(clippy::too_many_arguments)]
fn finish_planned(
    result: PlanResult,
    mut stages: Stages,
    stage: Stage,
    path: Vec<JointVector>,
    (checker, settings, race): (&CollisionChecker, &RrtConnect, Option<&Race>),
    request: &PlanRequest,
    certify: Option<Instant>,
) -> PlanResult {
    // Certified, in two halves on two threads where a second search ran.
    let (path, refused) = match race.filter(|_| certify.is_some()) {
        Some(race) => race.reduce(checker, &path, certify),
        None => reduced(checker, &path, certify, &|| false),
    };
    let mut answer = (stage, path);
    if certify.is_some() {
        stages.lap(Stage::Certify);
    }
    if !refused.is_empty() {
        // A segment the certification refuses (a contact between the samples): re-planned
        // with every motion certified. (A sampled check cannot refuse a searched segment.)
        let mut repaired = vec![answer.1[0]];
        for (k, w) in answer.1.windows(2).enumerate() {
            if refused.contains(&k) {
                let piece = stages
                    .remaining()
                    .filter(|_| certify.is_some())
                    .and_then(|t| certified_search(settings, checker, &w[0], &w[1], t, request));
                let Some(piece) = piece else {
                    stages.lap(Stage::CertifiedSearch);
                    return no_plan(result, stages);
                };
                repaired.extend_from_slice(&piece[1..]);
            } else {
                repaired.push(w[1]);
            }
        }
        stages.lap(Stage::CertifiedSearch);
        answer = (Stage::CertifiedSearch, repaired);
    }
    finish_solved(result, stages, answer.0, (answer.1, None, CurveKind::Polyline), checker, request, certify)
}

/// `path` reduced to fewer, shorter segments (and so certified in ~0.83x the time:
/// docs/decisions.md), each one checked as the answer's plans are (certified until `certify`,
/// the answer's deadline, when set), and the segments that failed ([`crate::path::reduce`]);
/// once `stop` says so, every motion left counts as failed.
pub(crate) fn reduced(
    checker: &CollisionChecker,
    path: &[JointVector],
    certify: Option<Instant>,
    stop: &dyn Fn() -> bool,
) -> (Vec<JointVector>, Vec<usize>) {
    match certify {
        Some(deadline) => {
            crate::path::reduce(path, |a, b| !stop() && checker.certify_motion_until(a, b, Some(deadline)).is_some())
        }
        None => crate::path::reduce(path, |a, b| !stop() && checker.is_motion_valid(a, b)),
    }
}

/// RRT-Connect with `settings` from `a` to `b` (both valid) for at most `time` whose every
/// motion is certified in continuous time instead of sampled, so that its path is certified
/// by construction: for a searched segment that failed its certification (a contact between
/// the samples, which a sampled search would take again). Each motion costs about twice a
/// sampled one.
pub fn certified_search(
    settings: &RrtConnect,
    checker: &CollisionChecker,
    a: &JointVector,
    b: &JointVector,
    time: Duration,
    request: &PlanRequest,
) -> Option<Vec<JointVector>> {
    let mut certifying = checker.clone();
    certifying.set_certified_motions(true);
    let path = rrt_connect(settings, &certifying, a, b, (Vec::new(), Vec::new()), time, request)?;
    debug_assert!(checker.certify_polyline(&path).is_some(), "a certified search's path failed its certification");
    Some(path)
}

/// The answer `(path, times, kind)`, simplified when the request asks (the shortcuts kept
/// only if their executed curve is valid, and certified when `certified`).
fn finish_solved(
    mut result: PlanResult,
    mut stages: Stages,
    stage: Stage,
    (path, times, kind): (Vec<JointVector>, Option<Vec<f64>>, CurveKind),
    checker: &CollisionChecker,
    request: &PlanRequest,
    certify: Option<Instant>,
) -> PlanResult {
    let (path, times, kind) = if request.simplify {
        // Shortcutting keeps the path's own segments where it does not shortcut them, and the
        // network stage validated a spline, not those segments: the result is checked whole
        // and kept only if valid.
        let (p, k) = simplified(checker, &path, request);
        let ok = ExecutedCurve::through(k, &p).is_ok_and(|c| curve_passes(checker, &c, certify));
        stages.lap(Stage::Simplify);
        if ok {
            (p, None, k)
        } else {
            (path, times, kind)
        }
    } else {
        (path, times, kind)
    };
    result.success = true;
    result.status = PlanStatus::Solved;
    // Every path that reaches here passed the certified check when `certify` is set (a
    // simplified one kept only if its curve did too).
    result.certified = certify.is_some();
    result.path_length = crate::path::length(&path);
    result.path = path;
    result.times = times;
    result.executed_curve = Some(kind);
    result.stage = Some(stage);
    result.planning_time_us = stages.start.elapsed().as_secs_f64() * 1e6;
    result.stage_us = stages.times;
    result
}

/// An invalid start or goal: the status says which, the time is the whole answer's (the
/// straight line's check included).
fn invalid_query(mut result: PlanResult, stages: Stages) -> PlanResult {
    result.planning_time_us = stages.start.elapsed().as_secs_f64() * 1e6;
    result.stage_us = stages.times;
    result
}

/// No plan within the deadline: reported as such, never the unchecked prediction.
fn no_plan(mut result: PlanResult, stages: Stages) -> PlanResult {
    result.success = false;
    result.status = PlanStatus::Timeout;
    result.path = Vec::new();
    result.path_length = 0.0;
    result.times = None;
    result.executed_curve = None;
    result.stage = None;
    result.planning_time_us = stages.start.elapsed().as_secs_f64() * 1e6;
    result.stage_us = stages.times;
    result
}

/// `InvalidStart` or `InvalidGoal` when that end of the query is out of limits or in collision.
pub fn invalid_endpoint(checker: &CollisionChecker, q_init: &JointVector, q_goal: &JointVector) -> Option<PlanStatus> {
    if !checker.is_valid(q_init) {
        Some(PlanStatus::InvalidStart)
    } else if !checker.is_valid(q_goal) {
        Some(PlanStatus::InvalidGoal)
    } else {
        None
    }
}

fn invalid(message: String) -> PlanError {
    PlanError::InvalidInput(message)
}
