//! EST (Hsu, Latombe & Motwani 1997), in OMPL's form: the tree's states are binned in a grid over
//! a projection of the state space (joints 1-3, 16 cells per axis); expansion picks a cell with
//! probability proportional to 1 / (1 + its size), so sparsely covered regions grow first, then a
//! state in it uniformly, and tries the straight motion to a random state within `range` of it
//! per joint (OMPL's sampleUniformNear) or, with probability `goal_bias`, to the goal itself
//! (OMPL connects to the goal sample directly, without a range limit). Solved when a motion
//! reaches the goal.
use std::collections::HashMap;

use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};

use crate::termination::Termination;
use crate::tree::Tree;

/// Grid cells per projected axis.
const CELLS: f64 = 16.0;

#[derive(Debug, Clone)]
/// Expansive space trees (OMPL's EST): grows from states in sparsely covered cells.
pub struct Est {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Probability of steering toward the goal.
    pub goal_bias: f64,
}

impl Default for Est {
    fn default() -> Self {
        Est { range: 0.0, goal_bias: 0.05 }
    }
}

/// The projection grid with per-cell weights 1 / (1 + size).
struct Density {
    index: HashMap<[u8; 3], usize>,
    members: Vec<Vec<u32>>,
    total_weight: f64,
}

impl Density {
    fn key(q: &JointVector, space: &StateSpace) -> [u8; 3] {
        std::array::from_fn(|i| {
            (((q[i] - space.lower[i]) / (space.upper[i] - space.lower[i]) * CELLS) as i64).clamp(0, CELLS as i64 - 1)
                as u8
        })
    }

    fn add(&mut self, node: usize, q: &JointVector, space: &StateSpace) {
        let key = Self::key(q, space);
        let next = self.members.len();
        let cell = *self.index.entry(key).or_insert(next);
        if cell == next {
            self.members.push(Vec::new());
        }
        let n = self.members[cell].len() as f64;
        self.total_weight += 1.0 / (2.0 + n) - if n > 0.0 { 1.0 / (1.0 + n) } else { 0.0 };
        self.members[cell].push(node as u32);
    }

    fn select(&self, rng: &mut ChaCha8Rng) -> usize {
        let mut r = unit(rng) * self.total_weight;
        for m in &self.members {
            r -= 1.0 / (1.0 + m.len() as f64);
            if r <= 0.0 {
                return m[(unit(rng) * m.len() as f64) as usize % m.len()] as usize;
            }
        }
        let last = self.members.last().expect("the root's cell exists");
        last[(unit(rng) * last.len() as f64) as usize % last.len()] as usize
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
        let space = ctx.space;
        let mut tree = Tree::with_root(*q_init);
        let mut density = Density { index: HashMap::new(), members: Vec::new(), total_weight: 0.0 };
        density.add(0, q_init, &space);
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let chosen = density.select(rng);
            let from = *tree.state(chosen);
            let q_new = if unit(rng) < self.goal_bias { *q_goal } else { space.sample_near(&from, range, rng) };
            if !ctx.is_extension_valid(&from, &q_new) {
                continue;
            }
            let id = tree.add(q_new, chosen);
            density.add(id, &q_new, &space);
            if q_new == *q_goal {
                return Outcome { path: Some(tree.path_to(id)), iterations: it };
            }
        }
        Outcome { path: None, iterations: it }
    }
}
