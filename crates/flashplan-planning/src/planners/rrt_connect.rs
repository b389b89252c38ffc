//! RRT-Connect (Kuffner & LaValle 2000): two trees, one extends towards a sample, the other
//! greedily connects to the new state. As VAMP does, the straight segment start-goal is tried
//! first (`check_direct`), and the trees are balanced (`balance`): the tree that extended goes
//! on extending while it holds fewer than half the other's states, so a tree stuck in a
//! narrow region gets the samples it needs to leave it (OMPL swaps the roles every iteration:
//! `balance: false`). On the 4,221 fresh queries whose straight line is blocked, balancing
//! took RRT-Connect's p99 from ~610-690 us to ~390-500 us and solved 8-15 more within 2 ms
//! (docs/PLANNING.md).
//!
//! The trees can start from chains of known-valid states instead of their roots alone
//! (`start_chain`, `goal_chain`): repairing a learned path grows them from its valid prefix
//! and suffix, so only the gap between is searched while the whole space stays reachable.
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::StateSpace;
use crate::termination::Termination;
use crate::tree::{join_trees, Tree};

#[derive(Debug, Clone)]
pub struct RrtConnect {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Try the straight line first (one motion check) before growing trees.
    pub check_direct: bool,
    /// States after q_init, each reachable from the previous one by a valid motion (the
    /// caller's promise; they are not re-checked), added to the start tree as a chain.
    pub start_chain: Vec<JointVector>,
    /// The same before q_goal, in path order (the last one connects to q_goal).
    pub goal_chain: Vec<JointVector>,
    /// Balanced trees (VAMP's `balance` with `tree_ratio` 1): after an iteration the tree that
    /// extended extends again while the other holds at least twice its states; otherwise (and
    /// always when false, as OMPL does) the roles swap.
    pub balance: bool,
}

impl Default for RrtConnect {
    fn default() -> Self {
        RrtConnect { range: 0.0, check_direct: true, start_chain: Vec::new(), goal_chain: Vec::new(), balance: true }
    }
}

fn chain_tree(root: JointVector, chain: impl Iterator<Item = JointVector>) -> Tree {
    let mut tree = Tree::with_root(root);
    for q in chain {
        tree.add(q, tree.len() - 1);
    }
    tree
}

#[derive(PartialEq)]
enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend(ctx: &mut PlanningContext, tree: &mut Tree, target: &JointVector, range: f64) -> Extend {
    let near = tree.nearest(target);
    let q = StateSpace::steer(tree.state(near), target, range);
    if !ctx.is_extension_valid(tree.state(near), &q) {
        return Extend::Trapped;
    }
    let id = tree.add(q, near);
    if q == *target {
        Extend::Reached(id)
    } else {
        Extend::Advanced(id)
    }
}

impl Planner for RrtConnect {
    fn name(&self) -> &'static str {
        if self.balance {
            "rrtconnect"
        } else {
            "rrtconnect-alternating"
        }
    }

    fn solve(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        q_goal: &JointVector,
        term: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome {
        if self.check_direct && ctx.is_motion_valid(q_init, q_goal) {
            return Outcome { path: Some(vec![*q_init, *q_goal]), iterations: 0 };
        }
        let range = resolve_range(self.range, ctx);
        let mut start_tree = chain_tree(*q_init, self.start_chain.iter().copied());
        let mut goal_tree = chain_tree(*q_goal, self.goal_chain.iter().rev().copied());
        let mut from_start = true;
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let q_rand = ctx.space.sample_uniform(rng);
            let (a, b) = if from_start { (&mut start_tree, &mut goal_tree) } else { (&mut goal_tree, &mut start_tree) };
            let new_a = match extend(ctx, a, &q_rand, range) {
                Extend::Trapped => None,
                Extend::Advanced(id) | Extend::Reached(id) => Some(id),
            };
            if let Some(new_a) = new_a {
                let target = *a.state(new_a);
                loop {
                    match extend(ctx, b, &target, range) {
                        Extend::Advanced(_) if !term.out_of_time() => continue,
                        Extend::Advanced(_) | Extend::Trapped => break,
                        Extend::Reached(new_b) => {
                            return Outcome { path: Some(join_trees(a, new_a, b, new_b, from_start)), iterations: it };
                        }
                    }
                }
            }
            let (extended, other) = if from_start { (&start_tree, &goal_tree) } else { (&goal_tree, &start_tree) };
            if !(self.balance && other.len() >= 2 * extended.len()) {
                from_start = !from_start;
            }
        }
        Outcome { path: None, iterations: it }
    }
}
