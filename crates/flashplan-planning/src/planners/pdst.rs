//! PDST (Ladd & Kavraki 2004; OMPL's PDST, geometric form): the tree is a set of motions
//! (segments); each iteration takes the motion with the highest priority (large cell, rarely
//! selected), starts a new motion from a random point along it, and splits the selected motion's
//! cell of a binary subdivision of a projection of the state space (joints 1-3, normalized).
use std::cmp::Ordering;
use std::collections::BinaryHeap;

use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};
use crate::termination::Termination;
use crate::tree::NO_PARENT;

const PROJECTED: usize = 3;

#[derive(Debug, Clone)]
/// Path-directed subdivision trees (OMPL's PDST).
pub struct Pdst {
    /// Longest motion (rad, L2); 0 = OMPL's default (0.2 x maximum extent).
    pub range: f64,
    /// Probability of steering toward the goal.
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
    /// Bumped whenever the motion's priority changes (stale heap entries are skipped).
    version: u32,
}

struct Cell {
    lo: [f64; PROJECTED],
    hi: [f64; PROJECTED],
    depth: u32,
    members: Vec<u32>,
}

enum Node {
    Leaf(usize),
    Split { axis: usize, mid: f64, lower: usize, upper: usize },
}

/// Heap entry: higher score first, then the lower motion index (deterministic ties).
struct Entry {
    score: f64,
    motion: usize,
    version: u32,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        self.score.total_cmp(&o.score).then_with(|| o.motion.cmp(&self.motion))
    }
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
        let mut cells = vec![Cell { lo: [0.0; PROJECTED], hi: [1.0; PROJECTED], depth: 0, members: vec![0] }];
        let mut motions =
            vec![Motion { start: *q_init, end: *q_init, parent: NO_PARENT, selections: 0, cell: 0, version: 0 }];
        // Binary space partition for point location; cells are its leaves.
        let mut bsp = vec![Node::Leaf(0)];
        let mut leaf_of = vec![0usize];
        // Max-heap of (priority, lowest index first) with lazy invalidation by version.
        let mut heap = BinaryHeap::new();
        let push = |heap: &mut BinaryHeap<Entry>, m: usize, motions: &[Motion], cells: &[Cell]| {
            let score = cells[motions[m].cell as usize].volume() / (1.0 + motions[m].selections as f64);
            heap.push(Entry { score, motion: m, version: motions[m].version });
        };
        push(&mut heap, 0, &motions, &cells);
        let mut it = 0;
        while !term.should_stop(it) {
            it += 1;
            // Highest priority: cell volume / (1 + selections).
            let sel = loop {
                let e = heap.pop().expect("every motion has a current entry");
                if e.version == motions[e.motion].version {
                    break e.motion;
                }
            };
            let from = StateSpace::interpolate(&motions[sel].start, &motions[sel].end, unit(rng));
            let target = if unit(rng) < self.goal_bias { *q_goal } else { ctx.space.sample_uniform(rng) };
            let q_new = StateSpace::steer(&from, &target, range);
            motions[sel].selections += 1;
            // Split the selected motion's cell in two along its next axis; its motions keep the
            // half containing their end point.
            let c = motions[sel].cell as usize;
            if cells[c].depth < 30 {
                let axis = cells[c].depth as usize % PROJECTED;
                let mid = 0.5 * (cells[c].lo[axis] + cells[c].hi[axis]);
                let mut upper =
                    Cell { lo: cells[c].lo, hi: cells[c].hi, depth: cells[c].depth + 1, members: Vec::new() };
                upper.lo[axis] = mid;
                cells[c].hi[axis] = mid;
                cells[c].depth += 1;
                let new_cell = cells.len();
                let (lower_node, upper_node) = (bsp.len(), bsp.len() + 1);
                bsp[leaf_of[c]] = Node::Split { axis, mid, lower: lower_node, upper: upper_node };
                bsp.push(Node::Leaf(c));
                bsp.push(Node::Leaf(new_cell));
                leaf_of[c] = lower_node;
                leaf_of.push(upper_node);
                let members = std::mem::take(&mut cells[c].members);
                for m in members {
                    let dest = if project(&motions[m as usize].end)[axis] > mid { new_cell } else { c };
                    motions[m as usize].cell = dest as u32;
                    motions[m as usize].version += 1;
                    if dest == c {
                        cells[c].members.push(m);
                    } else {
                        upper.members.push(m);
                    }
                }
                cells.push(upper);
                for k in 0..2 {
                    let cell = if k == 0 { c } else { new_cell };
                    for i in 0..cells[cell].members.len() {
                        let m = cells[cell].members[i] as usize;
                        push(&mut heap, m, &motions, &cells);
                    }
                }
            }
            // The selected motion's priority changed (and maybe its cell): one fresh entry.
            motions[sel].version += 1;
            push(&mut heap, sel, &motions, &cells);
            // `from` lies between the parent motion's checked samples: it becomes a waypoint,
            // so it is checked itself (a thin contact there once reached a returned path).
            if !ctx.is_valid(&from) || !ctx.is_extension_valid(&from, &q_new) {
                continue;
            }
            let p = project(&q_new);
            let mut node = 0;
            let cell = loop {
                match bsp[node] {
                    Node::Leaf(c) => break c,
                    Node::Split { axis, mid, lower, upper } => node = if p[axis] > mid { upper } else { lower },
                }
            };
            motions.push(Motion {
                start: from,
                end: q_new,
                parent: sel as u32,
                selections: 0,
                cell: cell as u32,
                version: 0,
            });
            cells[cell].members.push(motions.len() as u32 - 1);
            push(&mut heap, motions.len() - 1, &motions, &cells);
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
                // A motion's start lies inside its parent's segment, so the path's segments are
                // pieces of checked motions sampled afresh: at the resolution they can land on
                // a thin contact the motion's own samples stepped over (22 of 100,000 soak
                // answers; 3 more had an unchecked start in a contact). Such a path is not
                // returned; the search goes on.
                if path.windows(2).all(|w| ctx.is_motion_valid(&w[0], &w[1])) {
                    return Outcome { path: Some(path), iterations: it };
                }
            }
        }
        Outcome { path: None, iterations: it }
    }
}
