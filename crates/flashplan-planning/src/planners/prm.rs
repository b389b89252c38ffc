//! PRM (Kavraki et al. 1996): sample valid milestones, connect each to its k nearest
//! neighbours in other connected components with straight motions, and answer the query with
//! the shortest roadmap path (Dijkstra) once start and goal share a component.
use std::cmp::Ordering;
use std::collections::BinaryHeap;

use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::StateSpace;
use crate::termination::Termination;

#[derive(Debug, Clone)]
/// Probabilistic roadmap (OMPL's PRM), grown until start and goal connect.
pub struct Prm {
    /// Neighbours tried per new milestone (OMPL's default for PRM: 10).
    pub neighbors: usize,
}

impl Default for Prm {
    fn default() -> Self {
        Prm { neighbors: 10 }
    }
}

struct Roadmap {
    states: Vec<JointVector>,
    edges: Vec<Vec<(u32, f64)>>,
    component: Vec<u32>,
}

impl Roadmap {
    fn find(&mut self, mut i: usize) -> usize {
        while self.component[i] as usize != i {
            let p = self.component[i] as usize;
            self.component[i] = self.component[p];
            i = p;
        }
        i
    }

    fn add(&mut self, q: JointVector) -> usize {
        self.states.push(q);
        self.edges.push(Vec::new());
        self.component.push(self.states.len() as u32 - 1);
        self.states.len() - 1
    }

    /// Connects `i` to its k nearest neighbours lying in other components.
    fn connect(&mut self, ctx: &mut PlanningContext, i: usize, k: usize) {
        let q = self.states[i];
        let mut order: Vec<(f64, usize)> = (0..self.states.len())
            .filter(|&j| j != i)
            .map(|j| (StateSpace::distance_squared(&self.states[j], &q), j))
            .collect();
        let k = k.min(order.len());
        if k == 0 {
            return;
        }
        order.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        order.truncate(k);
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (d2, j) in order {
            if self.find(i) == self.find(j) {
                continue;
            }
            if ctx.is_motion_valid(&q, &self.states[j]) {
                let d = d2.sqrt();
                self.edges[i].push((j as u32, d));
                self.edges[j].push((i as u32, d));
                let (ri, rj) = (self.find(i), self.find(j));
                self.component[ri] = rj as u32;
            }
        }
    }

    fn shortest_path(&self, from: usize, to: usize) -> Option<Vec<JointVector>> {
        #[derive(PartialEq)]
        struct Item(f64, usize);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0)
            }
        }
        let n = self.states.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        dist[from] = 0.0;
        heap.push(Item(0.0, from));
        while let Some(Item(d, u)) = heap.pop() {
            if u == to {
                break;
            }
            if d > dist[u] {
                continue;
            }
            for &(v, w) in &self.edges[u] {
                let nd = d + w;
                if nd < dist[v as usize] {
                    dist[v as usize] = nd;
                    prev[v as usize] = u;
                    heap.push(Item(nd, v as usize));
                }
            }
        }
        if !dist[to].is_finite() {
            return None;
        }
        let mut path = vec![self.states[to]];
        let mut u = to;
        while u != from {
            u = prev[u];
            path.push(self.states[u]);
        }
        path.reverse();
        Some(path)
    }
}

impl Planner for Prm {
    fn name(&self) -> &'static str {
        "prm"
    }

    fn solve(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        q_goal: &JointVector,
        term: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome {
        let mut map = Roadmap { states: Vec::new(), edges: Vec::new(), component: Vec::new() };
        let start = map.add(*q_init);
        let goal = map.add(*q_goal);
        map.connect(ctx, goal, self.neighbors);
        let mut it = 0;
        loop {
            if map.find(start) == map.find(goal) {
                return Outcome { path: map.shortest_path(start, goal), iterations: it };
            }
            if term.should_stop(it) {
                return Outcome { path: None, iterations: it };
            }
            it += 1;
            let q = ctx.space.sample_uniform(rng);
            if !ctx.is_valid(&q) {
                continue;
            }
            let id = map.add(q);
            map.connect(ctx, id, self.neighbors);
        }
    }
}
