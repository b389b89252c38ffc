//! A search tree with linear-scan nearest neighbours over contiguous states (fast for the
//! tree sizes these queries produce, and exact).
use flashplan_robot::JointVector;

use crate::space::StateSpace;

pub const NO_PARENT: u32 = u32::MAX;

#[derive(Debug, Clone, Default)]
pub struct Tree {
    pub states: Vec<JointVector>,
    pub parents: Vec<u32>,
}

impl Tree {
    pub fn with_root(root: JointVector) -> Tree {
        Tree { states: vec![root], parents: vec![NO_PARENT] }
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn add(&mut self, q: JointVector, parent: usize) -> usize {
        self.states.push(q);
        self.parents.push(parent as u32);
        self.states.len() - 1
    }

    pub fn nearest(&self, q: &JointVector) -> usize {
        let mut best = 0;
        let mut best_d = f64::INFINITY;
        for (i, s) in self.states.iter().enumerate() {
            let d = StateSpace::distance_squared(s, q);
            if d < best_d {
                best_d = d;
                best = i;
            }
        }
        best
    }

    /// Indices within `radius` of `q`.
    pub fn near(&self, q: &JointVector, radius: f64) -> Vec<usize> {
        let r2 = radius * radius;
        (0..self.states.len()).filter(|&i| StateSpace::distance_squared(&self.states[i], q) <= r2).collect()
    }

    /// States from the root to `node`.
    pub fn path_to(&self, mut node: usize) -> Vec<JointVector> {
        let mut p = vec![self.states[node]];
        while self.parents[node] != NO_PARENT {
            node = self.parents[node] as usize;
            p.push(self.states[node]);
        }
        p.reverse();
        p
    }
}

/// The start-to-goal path through two trees that meet: `a` reached state `node_a`, `b` reached
/// the same state as `node_b`. `a_is_start` says which tree grew from the start.
pub fn join_trees(a: &Tree, node_a: usize, b: &Tree, node_b: usize, a_is_start: bool) -> Vec<JointVector> {
    let mut path = a.path_to(node_a);
    let mut rest = b.path_to(node_b);
    rest.pop(); // the meeting state is in both
    rest.reverse();
    path.extend(rest);
    if !a_is_start {
        path.reverse();
    }
    path
}
