//! T-RRT (Jaillet, Cortes & Simeon 2010; OMPL's TRRT): RRT whose expansions pass a
//! Metropolis-like transition test on a state cost, with an adaptive temperature, plus
//! minimum-expansion control (refinement steps are limited to a fraction of the tree).
//! State cost: 1 / max(clearance, 1 mm) (clearance-based, so paths keep away from obstacles).
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};
use crate::termination::Termination;
use crate::tree::Tree;

/// Transition-test parameters shared with BiTRRT (OMPL's defaults).
#[derive(Debug, Clone, Copy)]
pub struct Transition {
    /// Starting temperature.
    pub init_temperature: f64,
    /// Temperature rate alpha: T <- T 2^-alpha after an accepted climb, T 2^alpha after
    /// `max_failures` rejections in a row.
    pub temp_change_factor: f64,
    /// Rejections in a row before the temperature rises.
    pub max_failures: u32,
    /// Refinement (short) expansions allowed per frontier expansion.
    pub frontier_node_ratio: f64,
    /// An expansion shorter than this fraction of the range is a refinement.
    pub frontier_threshold: f64,
}

impl Default for Transition {
    fn default() -> Self {
        Transition {
            init_temperature: 100.0,
            temp_change_factor: 0.1,
            max_failures: 10,
            frontier_node_ratio: 0.1,
            frontier_threshold: 0.5,
        }
    }
}

/// Temperature state of one tree.
#[derive(Debug, Clone)]
pub struct TransitionState {
    /// The parameters.
    pub params: Transition,
    /// The current temperature.
    pub temperature: f64,
    /// Rejections in a row.
    pub failures: u32,
    /// Frontier expansions so far.
    pub frontier: f64,
    /// Refinement expansions so far.
    pub refinement: f64,
    /// Cost normalization (the start's cost).
    pub k: f64,
}

impl TransitionState {
    /// A fresh state with cost normalization `k`.
    pub fn new(params: Transition, k: f64) -> Self {
        TransitionState {
            params,
            temperature: params.init_temperature,
            failures: 0,
            frontier: 1.0,
            refinement: 0.0,
            k: k.max(1e-9),
        }
    }

    /// Accept going from a parent of cost `parent` to a child of cost `child`, `distance` apart.
    pub fn accept(&mut self, child: f64, parent: f64, distance: f64, rng: &mut ChaCha8Rng) -> bool {
        if child <= parent {
            return true;
        }
        let slope = (child - parent) / distance.max(1e-12);
        let p = (-slope / (self.k * self.temperature)).exp();
        // The paper's adaptation: cool after an accepted climb, heat after too many rejections.
        if unit(rng) < p {
            self.temperature *= 2f64.powf(-self.params.temp_change_factor);
            self.failures = 0;
            true
        } else {
            self.failures += 1;
            if self.failures > self.params.max_failures {
                self.temperature *= 2f64.powf(self.params.temp_change_factor);
                self.failures = 0;
            }
            false
        }
    }

    /// Minimum expansion control: may a step of length `d` (range `range`) be taken now?
    pub fn expansion_allowed(&mut self, d: f64, range: f64) -> bool {
        if d >= self.params.frontier_threshold * range {
            self.frontier += 1.0;
            true
        } else if self.refinement / self.frontier < self.params.frontier_node_ratio {
            self.refinement += 1.0;
            true
        } else {
            false
        }
    }
}

pub(crate) fn state_cost(ctx: &mut PlanningContext, q: &JointVector) -> f64 {
    1.0 / ctx.clearance(q).max(1e-3)
}

#[derive(Debug, Clone)]
/// Transition-based RRT (OMPL's TRRT): RRT with a cost-climbing test on the clearance cost.
pub struct Trrt {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Probability of steering toward the goal.
    pub goal_bias: f64,
    /// The transition test's parameters.
    pub transition: Transition,
}

impl Default for Trrt {
    fn default() -> Self {
        Trrt { range: 0.0, goal_bias: 0.05, transition: Transition::default() }
    }
}

impl Planner for Trrt {
    fn name(&self) -> &'static str {
        "trrt"
    }

    fn solve(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        q_goal: &JointVector,
        term: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome {
        let range = resolve_range(self.range, ctx);
        let mut tree = Tree::with_root(*q_init);
        let mut costs = vec![state_cost(ctx, q_init)];
        let mut ts = TransitionState::new(self.transition, costs[0]);
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let target = ctx.space.sample_goal_biased(q_goal, self.goal_bias, rng);
            let near = tree.nearest(&target);
            let q_new = StateSpace::steer(tree.state(near), &target, range);
            let d = StateSpace::distance(tree.state(near), &q_new);
            if !ts.expansion_allowed(d, range) || !ctx.is_valid(&q_new) {
                continue;
            }
            let c = state_cost(ctx, &q_new);
            if !ts.accept(c, costs[near], d, rng) || !ctx.is_motion_valid(tree.state(near), &q_new) {
                continue;
            }
            let id = tree.add(q_new, near);
            costs.push(c);
            if q_new == *q_goal {
                return Outcome { path: Some(tree.path_to(id)), iterations: it };
            }
        }
        Outcome { path: None, iterations: it }
    }
}
