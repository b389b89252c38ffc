//! RRT (LaValle 1998): grow one tree from the start towards uniform samples, sampling the goal
//! with probability `goal_bias`; solved when a new state reaches the goal.
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::StateSpace;
use crate::termination::Termination;
use crate::tree::Tree;

#[derive(Debug, Clone)]
/// Rapidly-exploring random tree (OMPL's RRT).
pub struct Rrt {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Probability of steering toward the goal.
    pub goal_bias: f64,
}

impl Default for Rrt {
    fn default() -> Self {
        Rrt { range: 0.0, goal_bias: 0.05 }
    }
}

impl Planner for Rrt {
    fn name(&self) -> &'static str {
        "rrt"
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
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let target = ctx.space.sample_goal_biased(q_goal, self.goal_bias, rng);
            let near = tree.nearest(&target);
            let q_new = StateSpace::steer(tree.state(near), &target, range);
            if !ctx.is_extension_valid(tree.state(near), &q_new) {
                continue;
            }
            let id = tree.add(q_new, near);
            if q_new == *q_goal {
                return Outcome { path: Some(tree.path_to(id)), iterations: it };
            }
        }
        Outcome { path: None, iterations: it }
    }
}
