//! BiTRRT (Devaurs, Simeon & Cortes 2013; OMPL's BiTRRT): T-RRT's transition test on two trees
//! that grow towards samples and greedily connect, RRT-Connect style; each tree keeps its own
//! temperature. State cost as in T-RRT: 1 / max(clearance, 1 mm).
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::trrt::{state_cost, Transition, TransitionState};
use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::StateSpace;
use crate::termination::Termination;
use crate::tree::{join_trees, Tree};

#[derive(Debug, Clone)]
/// Bidirectional transition-based RRT (OMPL's BiTRRT): RRT-Connect on the clearance cost map.
pub struct BiTrrt {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// The transition test's parameters.
    pub transition: Transition,
}

impl Default for BiTrrt {
    fn default() -> Self {
        BiTrrt { range: 0.0, transition: Transition::default() }
    }
}

struct CostTree {
    tree: Tree,
    costs: Vec<f64>,
    ts: TransitionState,
}

enum Step {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend(ctx: &mut PlanningContext, t: &mut CostTree, target: &JointVector, range: f64, rng: &mut ChaCha8Rng) -> Step {
    let near = t.tree.nearest(target);
    let from = *t.tree.state(near);
    let q = StateSpace::steer(&from, target, range);
    let d = StateSpace::distance(&from, &q);
    if !ctx.is_valid(&q) {
        return Step::Trapped;
    }
    let c = state_cost(ctx, &q);
    if !t.ts.accept(c, t.costs[near], d, rng) || !ctx.is_motion_valid(&from, &q) {
        return Step::Trapped;
    }
    let id = t.tree.add(q, near);
    t.costs.push(c);
    if q == *target {
        Step::Reached(id)
    } else {
        Step::Advanced(id)
    }
}

impl Planner for BiTrrt {
    fn name(&self) -> &'static str {
        "bitrrt"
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
        let c0 = state_cost(ctx, q_init);
        let c1 = state_cost(ctx, q_goal);
        let mut start =
            CostTree { tree: Tree::with_root(*q_init), costs: vec![c0], ts: TransitionState::new(self.transition, c0) };
        let mut goal =
            CostTree { tree: Tree::with_root(*q_goal), costs: vec![c1], ts: TransitionState::new(self.transition, c1) };
        let mut from_start = true;
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let q_rand = ctx.space.sample_uniform(rng);
            let (a, b) = if from_start { (&mut start, &mut goal) } else { (&mut goal, &mut start) };
            if let Step::Advanced(id) | Step::Reached(id) = extend(ctx, a, &q_rand, range, rng) {
                let target = *a.tree.state(id);
                loop {
                    match extend(ctx, b, &target, range, rng) {
                        Step::Advanced(_) if !term.out_of_time() => continue,
                        Step::Advanced(_) | Step::Trapped => break,
                        Step::Reached(bid) => {
                            return Outcome {
                                path: Some(join_trees(&a.tree, id, &b.tree, bid, from_start)),
                                iterations: it,
                            };
                        }
                    }
                }
            }
            from_start = !from_start;
        }
        Outcome { path: None, iterations: it }
    }
}
