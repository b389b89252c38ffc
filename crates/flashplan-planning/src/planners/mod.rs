//! The eight classical planners, one module each, behind [`Planner`]. All are seeded through
//! the caller's rng and deterministic; tunables have documented defaults close to OMPL's
//! (range = 0.2 x the joint-limit box diagonal, goal bias 0.05, ...).
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use crate::context::PlanningContext;
use crate::termination::Termination;

pub mod bitrrt;
pub mod est;
pub mod pdst;
pub mod prm;
pub mod rrt;
pub mod rrt_connect;
pub mod rrt_star;
pub mod trrt;

/// What a planner returns: the path (start to goal) when solved, and its iteration count.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Start to goal, when solved.
    pub path: Option<Vec<JointVector>>,
    /// Iterations run.
    pub iterations: u64,
}

/// One planning algorithm.
pub trait Planner: Send {
    /// The registry name (`rrtconnect`, ...).
    fn name(&self) -> &'static str;
    /// Plans between two valid configurations until solved or `termination` fires.
    fn solve(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        q_goal: &JointVector,
        termination: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome;

    /// Plans from `q_init` to any of `goals` (all valid, best first), as OMPL's `GoalStates`:
    /// the path ends at the goal it reached. By default the planner aims at the first goal;
    /// planners that can grow from every goal at once (RRT-Connect) override it.
    fn solve_goals(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        goals: &[JointVector],
        termination: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome {
        match goals.first() {
            Some(goal) => self.solve(ctx, q_init, goal, termination, rng),
            None => Outcome::default(),
        }
    }
}

/// Names accepted by [`planner_by_name`] (`rrtstar` stops at the first solution;
/// `rrtstar-anytime` keeps improving until the termination condition; `rrtconnect` balances
/// its trees and samples in its dynamic domain as VAMP does, `rrtconnect-alternating` swaps
/// them every iteration and extends every sample as OMPL does and is the dataset's expert, `rrtconnect-vamp` is VAMP's RRT-Connect: range 1 rad,
/// dynamic-domain sampling, its connect step and its Halton samples, so it makes VAMP's
/// iterations, problem by problem).
pub const PLANNER_NAMES: [&str; 11] = [
    "rrt",
    "prm",
    "rrtstar",
    "rrtstar-anytime",
    "rrtconnect",
    "rrtconnect-alternating",
    "rrtconnect-vamp",
    "trrt",
    "bitrrt",
    "pdst",
    "est",
];

/// The eight planners of the paper (RRT* in first-solution mode).
pub const PAPER_PLANNERS: [&str; 8] = ["rrt", "prm", "rrtstar", "rrtconnect", "trrt", "bitrrt", "pdst", "est"];

/// The planner called `name`, with its default settings (None: no such planner).
pub fn planner_by_name(name: &str) -> Option<Box<dyn Planner>> {
    Some(match name {
        "rrt" => Box::new(rrt::Rrt::default()),
        "prm" => Box::new(prm::Prm::default()),
        "rrtstar" => Box::new(rrt_star::RrtStar::default()),
        "rrtstar-anytime" => Box::new(rrt_star::RrtStar { anytime: true, ..Default::default() }),
        "rrtconnect" => Box::new(rrt_connect::RrtConnect::default()),
        "rrtconnect-alternating" => {
            Box::new(rrt_connect::RrtConnect { balance: false, dynamic_domain: None, ..Default::default() })
        }
        "rrtconnect-vamp" => Box::new(rrt_connect::RrtConnect::vamp()),
        "trrt" => Box::new(trrt::Trrt::default()),
        "bitrrt" => Box::new(bitrrt::BiTrrt::default()),
        "pdst" => Box::new(pdst::Pdst::default()),
        "est" => Box::new(est::Est::default()),
        _ => return None,
    })
}

/// OMPL's default range: a fifth of the state space's maximum extent.
pub(crate) fn default_range(ctx: &PlanningContext) -> f64 {
    0.2 * ctx.space.maximum_extent()
}

/// The range to use: the planner's own, or OMPL's default when unset (<= 0).
pub(crate) fn resolve_range(range: f64, ctx: &PlanningContext) -> f64 {
    if range > 0.0 {
        range
    } else {
        default_range(ctx)
    }
}
