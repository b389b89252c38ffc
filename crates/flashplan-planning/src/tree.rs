//! A search tree with linear-scan nearest neighbours (fast for the tree sizes these queries
//! produce, and exact). The states are also kept joint by joint in blocks of `SCAN_LANES`
//! (an array of structures of arrays) so the scan runs over several states per instruction: on
//! the dev set's hard queries the scan was 82 % of RRT-Connect's time.
use flashplan_robot::{JointVector, DOF};

use crate::space::StateSpace;

/// The root's parent.
pub const NO_PARENT: u32 = u32::MAX;

/// States per step of the nearest-neighbour scan: two AVX2 registers of f64.
const SCAN_LANES: usize = 8;

/// [`SCAN_LANES`] states joint by joint: `block[j][l]` is joint j of state l. Unused lanes
/// of the last block hold +inf, whose distance never wins.
type Block = [[f64; SCAN_LANES]; DOF];

#[derive(Debug, Clone, Default)]
/// A search tree: states, their parents, and a lane-blocked copy for the nearest-neighbour scan.
pub struct Tree {
    states: Vec<JointVector>,
    /// State i is lane i % SCAN_LANES of block i / SCAN_LANES.
    blocks: Vec<Block>,
    /// Parent of each state ([`NO_PARENT`] for the root).
    pub parents: Vec<u32>,
}

impl Tree {
    /// A tree holding `root` alone.
    pub fn with_root(root: JointVector) -> Tree {
        let mut tree = Tree::default();
        tree.push(root, NO_PARENT);
        tree
    }

    /// Adds another root (a tree grown from several states at once: a goal set).
    pub fn add_root(&mut self, q: JointVector) -> usize {
        self.push(q, NO_PARENT);
        self.states.len() - 1
    }

    /// States in the tree.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// No state at all.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// State `i`.
    pub fn state(&self, i: usize) -> &JointVector {
        &self.states[i]
    }

    /// Every state, in insertion order.
    pub fn states(&self) -> &[JointVector] {
        &self.states
    }

    fn push(&mut self, q: JointVector, parent: u32) {
        let lane = self.states.len() % SCAN_LANES;
        if lane == 0 {
            self.blocks.push([[f64::INFINITY; SCAN_LANES]; DOF]);
        }
        let block = self.blocks.last_mut().expect("pushed above");
        for (j, v) in q.iter().enumerate() {
            block[j][lane] = *v;
        }
        self.states.push(q);
        self.parents.push(parent);
    }

    /// Adds `q` with parent `parent`; its index.
    pub fn add(&mut self, q: JointVector, parent: usize) -> usize {
        self.push(q, parent as u32);
        self.states.len() - 1
    }

    /// The first state at the least [`StateSpace::distance_squared`] from `q` (0 for an empty
    /// tree or where every distance is NaN). Each lane computes the distance in the same order as
    /// `distance_squared`, so the answer is the plain scan's, bit for bit (tested).
    pub fn nearest(&self, q: &JointVector) -> usize {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { self.nearest_avx2(q) };
        }
        self.nearest_lanes(q)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn nearest_avx2(&self, q: &JointVector) -> usize {
        self.nearest_lanes(q)
    }

    // Index loops over the lane arrays are what vectorizes.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn nearest_lanes(&self, q: &JointVector) -> usize {
        let mut best_d = [f64::INFINITY; SCAN_LANES];
        let mut best_i = [0usize; SCAN_LANES];
        for (b, block) in self.blocks.iter().enumerate() {
            let mut d = [0.0; SCAN_LANES];
            for j in 0..DOF {
                for l in 0..SCAN_LANES {
                    let x = block[j][l] - q[j];
                    d[l] += x * x;
                }
            }
            for l in 0..SCAN_LANES {
                // Strictly less: each lane keeps its first minimum.
                if d[l] < best_d[l] {
                    best_d[l] = d[l];
                    best_i[l] = b * SCAN_LANES + l;
                }
            }
        }
        let (mut best, mut least) = (0, f64::INFINITY);
        for l in 0..SCAN_LANES {
            if best_d[l] < least || (best_d[l] == least && best_i[l] < best) {
                (best, least) = (best_i[l], best_d[l]);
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The plain scan the lane scan must equal: the first state at the least distance.
    fn plain_nearest(tree: &Tree, q: &JointVector) -> usize {
        let (mut best, mut best_d) = (0, f64::INFINITY);
        for (i, s) in tree.states().iter().enumerate() {
            let d = StateSpace::distance_squared(s, q);
            if d < best_d {
                (best, best_d) = (i, d);
            }
        }
        best
    }

    #[test]
    fn nearest_is_the_first_closest_state_of_a_plain_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        for size in [1, 2, 7, 8, 9, 15, 16, 17, 100, 1000] {
            let mut tree = Tree::with_root(std::array::from_fn(|_| uniform()));
            while tree.len() < size {
                // Duplicates and coarse values make ties: the first of equals must win.
                let q: JointVector = if tree.len() % 5 == 4 {
                    *tree.state(tree.len() / 3)
                } else {
                    std::array::from_fn(|_| (uniform() * 4.0).round() / 4.0)
                };
                tree.add(q, 0);
            }
            for k in 0..200 {
                let q: JointVector = if k % 4 == 0 {
                    *tree.state(k % tree.len())
                } else {
                    std::array::from_fn(|_| (uniform() * 4.0).round() / 4.0)
                };
                assert_eq!(tree.nearest(&q), plain_nearest(&tree, &q), "size {size}, query {k}");
                assert_eq!(tree.nearest_lanes(&q), plain_nearest(&tree, &q), "portable, size {size}");
            }
        }
    }
}
