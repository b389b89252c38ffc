//! Motion planning in the style of OMPL: a joint-space [`space::StateSpace`], a
//! [`context::PlanningContext`] that validates states and motions (and counts the checks),
//! [`termination::Termination`] conditions, one module per planner behind the
//! [`planners::Planner`] trait, and [`path`] tools (length, shortcutting, RDP, arc-length
//! re-timing and the executed curve of SPEC 5). [`verified::Verified`] wraps whatever proposes
//! candidate paths ([`verified::Proposer`], in FlashPlan the network) into a planner that
//! checks them, repairs and searches within a deadline, and never returns an invalid plan.
//!
//! ```
//! use flashplan_planning::{plan, PlanRequest, termination::Termination};
//! use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
//! use flashplan_scene::{CollisionChecker, Scene};
//! let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
//! let checker = CollisionChecker::new(&robot, &Scene::empty(robot.default_floor_z)).unwrap();
//! let q_init = robot.ready_configuration;
//! let mut q_goal = q_init;
//! q_goal[0] += 1.0;
//! let result = plan("rrtconnect", &checker, &q_init, &q_goal, &PlanRequest::default()).unwrap();
//! assert!(result.success);
//! ```

#![warn(missing_docs)]

pub mod context;
pub mod path;
pub mod planners;
pub mod progress;
pub mod results;
pub mod second_search;
pub mod space;
pub mod termination;
pub mod tree;
pub mod verified;

use std::time::Instant;

use flashplan_robot::JointVector;
use flashplan_scene::CollisionChecker;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

pub use context::PlanningContext;
pub use planners::{planner_by_name, Planner, PLANNER_NAMES};
pub use termination::Termination;

/// What a planning call is asked to do.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// When the planner stops.
    pub termination: Termination,
    /// Seed of the planner's random stream (same seed, same plan).
    pub seed: u64,
    /// Shortcut the solution (same seed, deterministic) before returning it.
    pub simplify: bool,
}

/// A stage of a verified planner's answer (serialized as its snake_case name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The straight segment q_init -> q_goal.
    StraightLine,
    /// A search before the network (resumed by the fallback).
    SearchFirst,
    /// The network's chosen candidate; its alternatives; a detour of its library.
    Network,
    /// Another of the network's candidates.
    NetworkAlternative,
    /// A detour of the network's library.
    NetworkDetour,
    /// The dense check of the network's candidates (timed apart).
    NetworkCheck,
    /// One batched forward for a goal set's best goals (each goal's own `Network` stage then
    /// only reads its prediction).
    NetworkBatch,
    /// The network stage left out (too little time, or predicted infeasible).
    NetworkSkipped,
    /// Re-planning between the prediction's valid prefix and suffix.
    LocalRepair,
    /// The search after the network.
    Fallback,
    /// The second search, on another core, found the path first.
    SecondSearch,
    /// Shortcutting a valid plan.
    Simplify,
    /// Reducing a searched path and certifying it in continuous time (timed apart).
    Certify,
    /// A search whose every motion is certified, after a searched path failed its
    /// certification (a contact between the samples).
    CertifiedSearch,
}

impl Stage {
    /// The snake_case name, as serialized.
    pub fn name(self) -> &'static str {
        match self {
            Stage::StraightLine => "straight_line",
            Stage::SearchFirst => "search_first",
            Stage::Network => "network",
            Stage::NetworkAlternative => "network_alternative",
            Stage::NetworkDetour => "network_detour",
            Stage::NetworkCheck => "network_check",
            Stage::NetworkBatch => "network_batch",
            Stage::NetworkSkipped => "network_skipped",
            Stage::LocalRepair => "local_repair",
            Stage::Fallback => "fallback",
            Stage::SecondSearch => "second_search",
            Stage::Simplify => "simplify",
            Stage::Certify => "certify",
            Stage::CertifiedSearch => "certified_search",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Stages compare with their names (`stage == "network"`).
impl PartialEq<str> for Stage {
    fn eq(&self, other: &str) -> bool {
        self.name() == other
    }
}

impl PartialEq<&str> for Stage {
    fn eq(&self, other: &&str) -> bool {
        self.name() == *other
    }
}

impl Default for PlanRequest {
    fn default() -> Self {
        PlanRequest { termination: Termination::time_limit_s(2.0), seed: 0, simplify: false }
    }
}

/// How a planning call ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// A valid path was found.
    Solved,
    /// The start is out of limits or in collision.
    InvalidStart,
    /// The goal is out of limits or in collision.
    InvalidGoal,
    /// The termination condition fired before a solution was found.
    Timeout,
    /// A learned planner's feasibility head said no (its trajectory is still reported).
    PredictedInfeasible,
}

/// The result of one planning call.
#[derive(Debug, Clone, Serialize)]
pub struct PlanResult {
    /// The planner's name.
    pub planner: String,
    /// A path was found (for `flashplan`: predicted feasible).
    pub success: bool,
    /// How the call ended.
    pub status: PlanStatus,
    /// From the call to the first collision-free path (plus simplification when requested).
    pub planning_time_us: f64,
    /// Waypoints from q_init to q_goal; empty on failure.
    pub path: Vec<JointVector>,
    /// Joint-space L2 length of the path (rad).
    pub path_length: f64,
    /// Configurations checked (including those inside motion checks).
    pub validity_checks: u64,
    /// Straight motions checked.
    pub motion_checks: u64,
    /// The planner's iterations (samples drawn, network passes).
    pub iterations: u64,
    /// The executed curve this path is certified for (dense validation, SPEC 5): the smooth
    /// spline when it is collision-free, else the rest-to-rest polyline. None on failure.
    pub executed_curve: Option<path::CurveKind>,
    /// Time spent certifying the executed curve (not part of `planning_time_us`).
    pub curve_check_us: f64,
    /// The planner proved the executed curve collision-free in continuous time (flashplan-
    /// verified by default); false: checked at the resolution's samples.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub certified: bool,
    /// Normalized times s_i of the path points when the planner chose them (the learned
    /// planner); None means re-timing by arc length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<f64>>,
    /// A learned planner's feasibility score in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub feasibility: Option<f64>,
    /// The stage of a verified planner that produced the plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage: Option<Stage>,
    /// Microseconds per stage, in the order the stages ran.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stage_us: Vec<(Stage, f64)>,
}

impl PlanResult {
    /// A result without a path (failures, or the base a planner fills in).
    pub fn empty(planner: &str, status: PlanStatus) -> PlanResult {
        PlanResult {
            planner: planner.to_string(),
            success: false,
            status,
            planning_time_us: 0.0,
            path: Vec::new(),
            path_length: 0.0,
            validity_checks: 0,
            motion_checks: 0,
            iterations: 0,
            executed_curve: None,
            curve_check_us: 0.0,
            certified: false,
            times: None,
            feasibility: None,
            stage: None,
            stage_us: Vec::new(),
        }
    }

    /// The executed curve of this result: through the planner's own times when it gave them
    /// (knots closer than [`path::MIN_KNOT_GAP`] merged), else re-timed by arc length.
    pub fn executed(&self) -> Result<path::ExecutedCurve, path::CurveError> {
        let kind = self.executed_curve.unwrap_or(path::CurveKind::Spline);
        match &self.times {
            Some(s) => path::ExecutedCurve::from_predicted(kind, s, &self.path),
            None => path::ExecutedCurve::through(kind, &self.path),
        }
    }
}

/// Anything that answers a planning query: the classical planners (through [`plan_with`]) and
/// the learned planner of the network crate.
pub trait QueryPlanner: Send {
    /// The planner's name, as the registry spells it.
    fn name(&self) -> &str;
    /// Plans from `q_init` to `q_goal` in the scene of `checker`.
    fn plan(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError>;

    /// Plans from `q_init` to any of `goals` (best first, e.g. ranked by how fast the arm
    /// reaches them); the path ends at the goal reached. By default: the first goal.
    fn plan_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        let goal = goals.first().ok_or_else(|| PlanError::InvalidInput("the goal set is empty".into()))?;
        self.plan(checker, q_init, goal, request)
    }
}

/// A classical planner as a [`QueryPlanner`].
pub struct Classical(pub Box<dyn Planner>);

impl Classical {
    /// The planner called `name` (see [`PLANNER_NAMES`]).
    pub fn by_name(name: &str) -> Result<Classical, PlanError> {
        planner_by_name(name).map(Classical).ok_or_else(|| PlanError::UnknownPlanner(name.to_string()))
    }
}

impl QueryPlanner for Classical {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn plan(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        plan_with(self.0.as_mut(), checker, q_init, q_goal, request)
    }

    fn plan_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        plan_with_goals(self.0.as_mut(), checker, q_init, goals, request)
    }
}

#[derive(Debug, Error, PartialEq)]
/// Why a planning call could not run (an outcome such as a timeout is a [`PlanStatus`]).
pub enum PlanError {
    #[error("unknown planner `{0}` (valid: {list})", list = PLANNER_NAMES.join(", "))]
    /// No planner has this name.
    UnknownPlanner(String),
    #[error("{0}")]
    /// An argument is malformed (NaN, wrong length, an empty goal set).
    InvalidInput(String),
}

/// The first check of every planner: start and goal are finite (anything else about them is
/// a planning outcome, e.g. `InvalidStart`, not an error).
pub fn check_finite(q_init: &JointVector, q_goal: &JointVector) -> Result<(), PlanError> {
    for (field, q) in [("q_init", q_init), ("q_goal", q_goal)] {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::InvalidInput(format!("{field} has a non-finite value")));
        }
    }
    Ok(())
}

/// Plans from `q_init` to `q_goal` with the planner called `name`.
pub fn plan(
    name: &str,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    request: &PlanRequest,
) -> Result<PlanResult, PlanError> {
    let mut planner = planner_by_name(name).ok_or_else(|| PlanError::UnknownPlanner(name.to_string()))?;
    plan_with(planner.as_mut(), checker, q_init, q_goal, request)
}

/// Plans with a planner object (reusable between queries); a solution comes with its
/// certified executed curve (spline when densely valid, else the polyline).
pub fn plan_with(
    planner: &mut dyn Planner,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    request: &PlanRequest,
) -> Result<PlanResult, PlanError> {
    let mut result = plan_uncertified(planner, checker, q_init, q_goal, request)?;
    if result.success {
        let t = Instant::now();
        result.executed_curve = Some(path::certify_executed_curve(checker, &result.path));
        result.curve_check_us = t.elapsed().as_secs_f64() * 1e6;
    }
    Ok(result)
}

/// [`plan_with`] to a goal set ([`Planner::solve_goals`]): invalid goals are dropped (status
/// `InvalidGoal` when none is left), the rest keep their order.
pub fn plan_with_goals(
    planner: &mut dyn Planner,
    checker: &CollisionChecker,
    q_init: &JointVector,
    goals: &[JointVector],
    request: &PlanRequest,
) -> Result<PlanResult, PlanError> {
    let mut result = plan_goals_uncertified(planner, checker, q_init, goals, request)?;
    if result.success {
        let t = Instant::now();
        result.executed_curve = Some(path::certify_executed_curve(checker, &result.path));
        result.curve_check_us = t.elapsed().as_secs_f64() * 1e6;
    }
    Ok(result)
}

/// [`plan_with`] without certifying the executed curve: the path's straight segments are valid
/// (every planner checks its motions), `executed_curve` is None (the rest-to-rest polyline is
/// always safe). For callers that splice sub-paths and certify the whole (repairs).
pub fn plan_uncertified(
    planner: &mut dyn Planner,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    request: &PlanRequest,
) -> Result<PlanResult, PlanError> {
    plan_goals_uncertified(planner, checker, q_init, std::slice::from_ref(q_goal), request)
}

/// [`plan_uncertified`] to a goal set (see [`plan_with_goals`]).
pub fn plan_goals_uncertified(
    planner: &mut dyn Planner,
    checker: &CollisionChecker,
    q_init: &JointVector,
    goals: &[JointVector],
    request: &PlanRequest,
) -> Result<PlanResult, PlanError> {
    if goals.is_empty() {
        return Err(PlanError::InvalidInput("the goal set is empty".into()));
    }
    for g in goals {
        check_finite(q_init, g)?;
    }
    let start = Instant::now();
    let mut ctx = PlanningContext::new(checker);
    let mut rng = ChaCha8Rng::seed_from_u64(request.seed);
    let name = planner.name().to_string();
    let finish = |ctx: &PlanningContext, status, path: Vec<JointVector>, iterations| PlanResult {
        success: status == PlanStatus::Solved,
        planning_time_us: start.elapsed().as_secs_f64() * 1e6,
        path_length: path::length(&path),
        path,
        validity_checks: ctx.validity_checks,
        motion_checks: ctx.motion_checks,
        iterations,
        ..PlanResult::empty(&name, status)
    };
    if !ctx.is_valid(q_init) {
        return Ok(finish(&ctx, PlanStatus::InvalidStart, Vec::new(), 0));
    }
    let valid: Vec<JointVector> = goals.iter().copied().filter(|g| ctx.is_valid(g)).collect();
    if valid.is_empty() {
        return Ok(finish(&ctx, PlanStatus::InvalidGoal, Vec::new(), 0));
    }
    let mut term = request.termination.clone();
    term.start();
    let outcome = planner.solve_goals(&mut ctx, q_init, &valid, &mut term, &mut rng);
    let iterations = outcome.iterations;
    match outcome.path {
        Some(mut p) => {
            if request.simplify {
                p = path::shortcut(&mut ctx, &p, 100, &mut rng);
            }
            Ok(finish(&ctx, PlanStatus::Solved, p, iterations))
        }
        None => Ok(finish(&ctx, PlanStatus::Timeout, Vec::new(), iterations)),
    }
}
