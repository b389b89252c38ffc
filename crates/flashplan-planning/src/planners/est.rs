//! EST (Hsu, Latombe & Motwani 1997; OMPL's EST): expand the tree from nodes chosen with
//! probability inversely proportional to their local density (neighbours within half the
//! range), towards a random state near the chosen node, or the goal with `goal_bias`.
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};
use crate::termination::Termination;
use crate::tree::Tree;

#[derive(Debug, Clone)]
pub struct Est {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    pub goal_bias: f64,
}

impl Default for Est {
    fn default() -> Self {
        Est { range: 0.0, goal_bias: 0.05 }
    }
}

impl Planner for Est {
    fn name(&self) -> &'static str {
        "est"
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
        let density_radius2 = (0.5 * range).powi(2);
        let mut tree = Tree::with_root(*q_init);
        let mut density = vec![0u32];
        let mut weight_sum = 1.0;
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            // Roulette selection with weight 1 / (1 + density).
            let mut r = unit(rng) * weight_sum;
            let mut chosen = tree.len() - 1;
            for (i, d) in density.iter().enumerate() {
                r -= 1.0 / (1.0 + *d as f64);
                if r <= 0.0 {
                    chosen = i;
                    break;
                }
            }
            let from = tree.states[chosen];
            let target = if unit(rng) < self.goal_bias { *q_goal } else { ctx.space.sample_near(&from, range, rng) };
            let q_new = StateSpace::steer(&from, &target, range);
            if !ctx.is_valid(&q_new) || !ctx.is_motion_valid(&from, &q_new) {
                continue;
            }
            let mut own = 0;
            for (i, s) in tree.states.iter().enumerate() {
                if StateSpace::distance_squared(s, &q_new) <= density_radius2 {
                    weight_sum += 1.0 / (2.0 + density[i] as f64) - 1.0 / (1.0 + density[i] as f64);
                    density[i] += 1;
                    own += 1;
                }
            }
            let id = tree.add(q_new, chosen);
            density.push(own);
            weight_sum += 1.0 / (1.0 + own as f64);
            if q_new == *q_goal {
                return Outcome { path: Some(tree.path_to(id)), iterations: it };
            }
        }
        Outcome { path: None, iterations: it }
    }
}
