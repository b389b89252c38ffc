//! PDST (Ladd & Kavraki 2004; OMPL's PDST, geometric form): the tree is a set of motions
//! (segments); each iteration takes the motion with the highest priority (large cell, rarely
//! selected), starts a new motion from a random point along it, and splits the selected motion's
//! cell of a binary subdivision of a projection of the state space (joints 1-3, normalized).
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};
use crate::termination::Termination;
use crate::tree::NO_PARENT;

const PROJECTED: usize = 3;

#[derive(Debug, Clone)]
pub struct Pdst {
    /// Longest motion (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    pub goal_bias: f64,
}

impl Default for Pdst {
    fn default() -> Self {
        Pdst { range: 0.0, goal_bias: 0.05 }
    }
}

struct Motion {
    start: JointVector,
    end: JointVector,
    parent: u32,
    selections: u32,
    cell: u32,
}

struct Cell {
    lo: [f64; PROJECTED],
    hi: [f64; PROJECTED],
    depth: u32,
}

impl Cell {
    fn volume(&self) -> f64 {
        (0..PROJECTED).map(|i| self.hi[i] - self.lo[i]).product()
    }
}

impl Planner for Pdst {
    fn name(&self) -> &'static str {
        "pdst"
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
        let (lo, hi) = (ctx.space.lower, ctx.space.upper);
        let project =
            |q: &JointVector| -> [f64; PROJECTED] { std::array::from_fn(|i| (q[i] - lo[i]) / (hi[i] - lo[i])) };
        let mut cells = vec![Cell { lo: [0.0; PROJECTED], hi: [1.0; PROJECTED], depth: 0 }];
        let mut motions = vec![Motion { start: *q_init, end: *q_init, parent: NO_PARENT, selections: 0, cell: 0 }];
        // Cells are split in place (lower half keeps the index), so all cells are leaves and
        // they tile the unit box.
        let cell_of = |cells: &[Cell], p: &[f64; PROJECTED]| -> u32 {
            (0..cells.len())
                .find(|&c| (0..PROJECTED).all(|i| p[i] >= cells[c].lo[i] && p[i] <= cells[c].hi[i]))
                .unwrap_or(0) as u32
        };
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            // Highest priority: cell volume / (1 + selections).
            let (sel, _) = motions
                .iter()
                .enumerate()
                .map(|(i, m)| (i, cells[m.cell as usize].volume() / (1.0 + m.selections as f64)))
                .fold((0, f64::NEG_INFINITY), |best, x| if x.1 > best.1 { x } else { best });
            let from = StateSpace::interpolate(&motions[sel].start, &motions[sel].end, unit(rng));
            let target = if unit(rng) < self.goal_bias { *q_goal } else { ctx.space.sample_uniform(rng) };
            let q_new = StateSpace::steer(&from, &target, range);
            motions[sel].selections += 1;
            // Split the selected motion's cell in two along its next axis; motions keep the half
            // containing their end point.
            let c = motions[sel].cell as usize;
            if cells[c].depth < 30 {
                let axis = cells[c].depth as usize % PROJECTED;
                let mid = 0.5 * (cells[c].lo[axis] + cells[c].hi[axis]);
                let mut upper = Cell { lo: cells[c].lo, hi: cells[c].hi, depth: cells[c].depth + 1 };
                upper.lo[axis] = mid;
                cells[c].hi[axis] = mid;
                cells[c].depth += 1;
                let new_cell = cells.len() as u32;
                cells.push(upper);
                for m in motions.iter_mut().filter(|m| m.cell as usize == c) {
                    if project(&m.end)[axis] > mid {
                        m.cell = new_cell;
                    }
                }
            }
            if !ctx.is_valid(&q_new) || !ctx.is_motion_valid(&from, &q_new) {
                continue;
            }
            let cell = cell_of(&cells, &project(&q_new));
            motions.push(Motion { start: from, end: q_new, parent: sel as u32, selections: 0, cell });
            if q_new == *q_goal {
                // Each motion starts on its parent's segment: the path visits the start points.
                let mut chain = Vec::new();
                let mut m = motions.len() - 1;
                while m != 0 {
                    chain.push(m);
                    m = motions[m].parent as usize;
                }
                chain.reverse();
                let mut path = vec![*q_init];
                for &k in &chain {
                    path.push(motions[k].start);
                }
                path.push(*q_goal);
                path.dedup();
                return Outcome { path: Some(path), iterations: it };
            }
        }
        Outcome { path: None, iterations: it }
    }
}
