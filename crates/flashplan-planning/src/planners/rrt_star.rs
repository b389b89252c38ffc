//! RRT* (Karaman & Frazzoli 2011): RRT that picks the cheapest valid parent among near nodes
//! and rewires them through the new node; path length is the cost. `anytime = false` returns
//! the first solution (latency mode); `anytime = true` keeps improving until termination.
use flashplan_robot::{JointVector, DOF};
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::StateSpace;
use crate::termination::Termination;
use crate::tree::Tree;

#[derive(Debug, Clone)]
/// Asymptotically optimal RRT (OMPL's RRT*).
pub struct RrtStar {
    /// Longest edge (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Probability of steering toward the goal.
    pub goal_bias: f64,
    /// OMPL's rewire factor on the asymptotically optimal radius.
    pub rewire_factor: f64,
    /// Keep improving after the first solution until the termination fires.
    pub anytime: bool,
}

impl Default for RrtStar {
    fn default() -> Self {
        RrtStar { range: 0.0, goal_bias: 0.05, rewire_factor: 1.1, anytime: false }
    }
}

impl Planner for RrtStar {
    fn name(&self) -> &'static str {
        if self.anytime {
            "rrtstar-anytime"
        } else {
            "rrtstar"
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
        let range = resolve_range(self.range, ctx);
        let d = DOF as f64;
        // gamma_RRG (OMPL): rewire * 2 (1 + 1/d)^(1/d) (measure / unit-ball volume)^(1/d).
        let measure: f64 = (0..DOF).map(|i| ctx.space.upper[i] - ctx.space.lower[i]).product();
        let unit_ball = std::f64::consts::PI.powf(d / 2.0) / gamma_half_integer(DOF);
        let gamma = self.rewire_factor * 2.0 * (1.0 + 1.0 / d).powf(1.0 / d) * (measure / unit_ball).powf(1.0 / d);
        let mut tree = Tree::with_root(*q_init);
        let mut cost = vec![0.0f64];
        let mut children: Vec<Vec<u32>> = vec![Vec::new()];
        let mut best_goal: Option<usize> = None;
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            let target = ctx.space.sample_goal_biased(q_goal, self.goal_bias, rng);
            let nearest = tree.nearest(&target);
            let q_new = StateSpace::steer(tree.state(nearest), &target, range);
            if !ctx.is_extension_valid(tree.state(nearest), &q_new) {
                continue;
            }
            let n = tree.len() as f64 + 1.0;
            let radius = range.min(gamma * (n.ln() / n).powf(1.0 / d));
            let mut near = tree.near(&q_new, radius);
            // Choose parent: cheapest through-cost first, lazily motion-checked.
            let through = |i: usize| cost[i] + StateSpace::distance(tree.state(i), &q_new);
            near.sort_by(|&a, &b| through(a).total_cmp(&through(b)));
            let mut parent = nearest;
            let mut parent_cost = through(nearest);
            for &i in &near {
                if through(i) >= parent_cost {
                    break;
                }
                if i == nearest || ctx.is_motion_valid(tree.state(i), &q_new) {
                    parent = i;
                    parent_cost = through(i);
                    break;
                }
            }
            let id = tree.add(q_new, parent);
            cost.push(parent_cost);
            children.push(Vec::new());
            children[parent].push(id as u32);
            // Rewire neighbours through the new node.
            for &i in &near {
                if i == parent {
                    continue;
                }
                let c = parent_cost + StateSpace::distance(&q_new, tree.state(i));
                if c + 1e-12 < cost[i] && ctx.is_motion_valid(&q_new, tree.state(i)) {
                    let old = tree.parents[i] as usize;
                    children[old].retain(|&k| k as usize != i);
                    tree.parents[i] = id as u32;
                    children[id].push(i as u32);
                    let delta = cost[i] - c;
                    let mut stack = vec![i];
                    while let Some(k) = stack.pop() {
                        cost[k] -= delta;
                        stack.extend(children[k].iter().map(|&c| c as usize));
                    }
                }
            }
            if q_new == *q_goal && best_goal.is_none_or(|g| cost[id] < cost[g]) {
                best_goal = Some(id);
            }
            if let Some(g) = best_goal {
                if !self.anytime && term.first_solution {
                    return Outcome { path: Some(tree.path_to(g)), iterations: it };
                }
            }
        }
        Outcome { path: best_goal.map(|g| tree.path_to(g)), iterations: it }
    }
}

/// Gamma(n/2 + 1), the denominator of the n-ball volume.
fn gamma_half_integer(n: usize) -> f64 {
    // Gamma(k + 1) = k!; Gamma(k + 1/2) = (2k)! sqrt(pi) / (4^k k!).
    let mut g = if n.is_multiple_of(2) { 1.0 } else { std::f64::consts::PI.sqrt() / 2.0 };
    let mut x = if n.is_multiple_of(2) { 1.0 } else { 1.5 };
    let target = n as f64 / 2.0 + 1.0;
    while x < target - 1e-9 {
        g *= x;
        x += 1.0;
    }
    g
}
