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
//!
//! A [`Guide`] (`guide`) biases the samples towards polylines a predictor expects the path
//! near (the verified planner's fallback: the network's candidates, which collided), the rest
//! staying uniform; without one the random stream and the search are RRT-Connect's own.
//!
//! [`RrtConnect::vamp`] is VAMP's `rrtc.hh` step for step: range 1 rad, dynamic-domain
//! sampling, the extending tree's own connect step ([`Connect::FromNew`]) and the Halton
//! sequence for samples; on MotionBenchMaker it makes VAMP's recorded iteration count on 690 of
//! the 699 problems (the others part where a motion's verdict differs: VAMP samples at 1/32 rad
//! in float32, this checker at 0.02 rad).
//!
//! With a goal set ([`Planner::solve_goals`]) the straight line to each goal is tried in order,
//! then the goal tree grows from every goal at once (VAMP's multi-goal RRT-Connect).
//!
//! [`RrtConnectSearch`] is the search itself, which can stop between iterations and go on later
//! (the verified planner searches before its network stage and resumes after it).
use flashplan_robot::JointVector;
use rand_chacha::ChaCha8Rng;

use super::{resolve_range, Outcome, Planner};
use crate::context::PlanningContext;
use crate::space::{unit, Halton, StateSpace};
use crate::termination::Termination;
use crate::tree::{join_trees, Tree};

#[derive(Debug, Clone)]
/// RRT-Connect (VAMP's `rrtc.hh`, OMPL's RRTConnect): two trees grown toward each other.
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
    /// Samples drawn near these polylines with its probability (None: uniform samples only).
    pub guide: Option<Guide>,
    /// Dynamic-domain sampling of the extending tree (None: every sample extends, as OMPL
    /// does). On by default with VAMP's settings: it stops the rare searches whose unrestricted
    /// extensions keep growing into obstacles (docs/decisions.md).
    pub dynamic_domain: Option<DynamicDomain>,
    /// How the trees try to meet after an extension.
    pub connect: Connect,
    /// Uniform samples (a guide's uniform share too) from the Halton sequence (VAMP's) instead
    /// of the random stream.
    pub halton: bool,
}

/// The connect step after the extending tree added a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Connect {
    /// The other tree extends towards the new state in steps of the range until it reaches it
    /// or is trapped (Kuffner & LaValle's CONNECT, OMPL's).
    #[default]
    OtherTree,
    /// The extending tree goes on from its new state towards the other tree's nearest state in
    /// equal steps no longer than the range, keeping every valid step (VAMP's `rrtc.hh`).
    FromNew,
}

/// Dynamic-domain sampling (Yershova et al. 2005, as VAMP's RRT-Connect has it): a node whose
/// extension collided gets a domain of `radius`, and a sample farther than that from its
/// nearest node is skipped; the domain shrinks by `alpha` on each further collision (down to
/// `min_radius`) and grows by `alpha` on each success, so boundary nodes stop absorbing
/// samples that lead into obstacles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicDomain {
    /// Domain of a node after its first failed extension (rad, L2).
    pub radius: f64,
    /// Smallest domain (rad).
    pub min_radius: f64,
    /// Relative growth / shrinkage per extension.
    pub alpha: f64,
}

impl Default for DynamicDomain {
    /// VAMP's defaults.
    fn default() -> Self {
        DynamicDomain { radius: 4.0, min_radius: 1.0, alpha: 1e-4 }
    }
}

impl RrtConnect {
    /// VAMP's RRT-Connect: balanced trees, range 1 rad, dynamic-domain sampling, the extending
    /// tree's connect step and Halton samples (the same search for every seed).
    pub fn vamp() -> RrtConnect {
        RrtConnect {
            range: 1.0,
            dynamic_domain: Some(DynamicDomain::default()),
            connect: Connect::FromNew,
            halton: true,
            ..Default::default()
        }
    }
}

impl Default for RrtConnect {
    fn default() -> Self {
        RrtConnect {
            range: 0.0,
            check_direct: true,
            start_chain: Vec::new(),
            goal_chain: Vec::new(),
            balance: true,
            guide: None,
            dynamic_domain: Some(DynamicDomain::default()),
            connect: Connect::OtherTree,
            halton: false,
        }
    }
}

/// A sampling prior: with probability `bias` a sample is uniform in the box of half-width
/// `radius` (rad, clamped to the limits) around a uniform point of one of the `paths` (a path,
/// then one of its segments, chosen uniformly); otherwise it is uniform over the whole space,
/// so every region stays reachable and the search stays probabilistically complete. Learned
/// samplers in the field (Ichter et al. 2018, MPNet) mix a predicted region with uniform
/// samples the same way.
#[derive(Debug, Clone, PartialEq)]
pub struct Guide {
    /// Polylines of 2 or more points (shorter ones are never drawn from).
    pub paths: Vec<Vec<JointVector>>,
    /// Share of samples drawn near the paths (0 = none).
    pub bias: f64,
    /// How far from the paths they are drawn (rad per joint).
    pub radius: f64,
}

impl Guide {
    /// One sample (see the type's docs); uniform where no path has a segment.
    pub fn sample(&self, space: &StateSpace, rng: &mut ChaCha8Rng) -> JointVector {
        self.sample_near_paths(space, rng).unwrap_or_else(|| space.sample_uniform(rng))
    }

    /// A sample near the paths, or None for the uniform share (drawn by the caller).
    pub fn sample_near_paths(&self, space: &StateSpace, rng: &mut ChaCha8Rng) -> Option<JointVector> {
        if self.paths.is_empty() || unit(rng) >= self.bias {
            return None;
        }
        let path = &self.paths[((unit(rng) * self.paths.len() as f64) as usize).min(self.paths.len() - 1)];
        let segments = path.len().saturating_sub(1);
        if segments == 0 {
            return None;
        }
        let k = ((unit(rng) * segments as f64) as usize).min(segments - 1);
        let centre = StateSpace::interpolate(&path[k], &path[k + 1], unit(rng));
        Some(space.sample_near(&centre, self.radius, rng))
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

/// [`extend`] with dynamic-domain sampling: a sample outside its nearest node's domain is
/// skipped, and the node's domain is set, shrunk or grown by the extension's outcome.
fn extend_in_domain(
    ctx: &mut PlanningContext,
    tree: &mut Tree,
    target: &JointVector,
    range: f64,
    dd: DynamicDomain,
    domains: &mut Vec<f64>,
) -> Option<usize> {
    domains.resize(tree.len(), f64::INFINITY);
    let near = tree.nearest(target);
    if StateSpace::distance(tree.state(near), target) > domains[near] {
        return None;
    }
    let q = StateSpace::steer(tree.state(near), target, range);
    if !ctx.is_extension_valid(tree.state(near), &q) {
        domains[near] =
            if domains[near].is_infinite() { dd.radius } else { (domains[near] * (1.0 - dd.alpha)).max(dd.min_radius) };
        return None;
    }
    if domains[near].is_finite() {
        domains[near] *= 1.0 + dd.alpha;
    }
    let id = tree.add(q, near);
    domains.push(f64::INFINITY);
    Some(id)
}

/// [`Connect::OtherTree`]: `b` extends towards `a`'s state `new_a`; the meeting nodes if it
/// reaches it.
fn connect_other(
    ctx: &mut PlanningContext,
    a: &Tree,
    new_a: usize,
    b: &mut Tree,
    range: f64,
    deadline: &Termination,
) -> Option<(usize, usize)> {
    let target = *a.state(new_a);
    loop {
        match extend(ctx, b, &target, range) {
            Extend::Advanced(_) if !deadline.out_of_time() => continue,
            Extend::Advanced(_) | Extend::Trapped => return None,
            Extend::Reached(new_b) => return Some((new_a, new_b)),
        }
    }
}

/// [`Connect::FromNew`]: `a` goes on from `new_a` towards `b`'s nearest state in
/// ceil(distance / range) equal steps, each valid step added to `a`; the meeting nodes if the
/// last step reaches it.
fn connect_from_new(
    ctx: &mut PlanningContext,
    a: &mut Tree,
    new_a: usize,
    b: &Tree,
    range: f64,
    deadline: &Termination,
) -> Option<(usize, usize)> {
    let from = *a.state(new_a);
    let near_b = b.nearest(&from);
    let target = *b.state(near_b);
    let steps = (StateSpace::distance(&from, &target) / range).ceil() as usize;
    let mut prior = new_a;
    for k in 1..=steps {
        let next = if k == steps { target } else { StateSpace::interpolate(&from, &target, k as f64 / steps as f64) };
        if !ctx.is_extension_valid(a.state(prior), &next) {
            return None;
        }
        prior = a.add(next, prior);
        if k < steps && deadline.out_of_time() {
            return None;
        }
    }
    Some((prior, near_b))
}

/// An RRT-Connect search that can stop and go on later where it stopped: the trees, the side
/// that extends next and the iteration count are kept between [`RrtConnectSearch::run`]s. Run
/// with the same random stream, searching in slices gives the same iterations as one
/// uninterrupted search (tested) as long as every slice ends between iterations, which `budget`
/// does and `deadline` does not.
#[derive(Debug, Clone)]
pub struct RrtConnectSearch {
    start_tree: Tree,
    goal_tree: Tree,
    from_start: bool,
    iterations: u64,
    range: f64,
    balance: bool,
    guide: Option<Guide>,
    dynamic_domain: Option<DynamicDomain>,
    connect: Connect,
    /// The sample stream when `params.halton` (None: the random stream).
    halton: Option<Halton>,
    /// Each node's domain per tree (start, goal), infinite until its first failed extension.
    domains: [Vec<f64>; 2],
}

impl RrtConnectSearch {
    /// A search from `q_init` to `q_goal` (both valid; the straight line is not tried) with
    /// `params`' range, balance and chains.
    pub fn new(params: &RrtConnect, ctx: &PlanningContext, q_init: &JointVector, q_goal: &JointVector) -> Self {
        RrtConnectSearch {
            start_tree: chain_tree(*q_init, params.start_chain.iter().copied()),
            goal_tree: chain_tree(*q_goal, params.goal_chain.iter().rev().copied()),
            from_start: true,
            iterations: 0,
            range: resolve_range(params.range, ctx),
            balance: params.balance,
            guide: params.guide.clone(),
            dynamic_domain: params.dynamic_domain,
            connect: params.connect,
            halton: params.halton.then(Halton::default),
            domains: [Vec::new(), Vec::new()],
        }
    }

    /// A search from `q_init` to any of `goals` (all valid, at least one): the goal tree has a
    /// root at each goal (the goal chain is not used).
    pub fn with_goals(params: &RrtConnect, ctx: &PlanningContext, q_init: &JointVector, goals: &[JointVector]) -> Self {
        let mut goal_tree = Tree::with_root(goals[0]);
        for g in &goals[1..] {
            goal_tree.add_root(*g);
        }
        RrtConnectSearch {
            start_tree: chain_tree(*q_init, params.start_chain.iter().copied()),
            goal_tree,
            from_start: true,
            iterations: 0,
            range: resolve_range(params.range, ctx),
            balance: params.balance,
            guide: params.guide.clone(),
            dynamic_domain: params.dynamic_domain,
            connect: params.connect,
            halton: params.halton.then(Halton::default),
            domains: [Vec::new(), Vec::new()],
        }
    }

    /// Replaces the sampling prior from the next iteration on (a search started before the
    /// prediction it is guided by existed).
    pub fn set_guide(&mut self, guide: Option<Guide>) {
        self.guide = guide;
    }

    /// Iterations run so far, over all the runs.
    pub fn iterations(&self) -> u64 {
        self.iterations
    }

    /// Searches until a path is found, or `budget` (checked between iterations, its iteration
    /// limit counting this run's iterations) or `deadline` (also checked inside a connect
    /// step) says stop. Both must have started.
    pub fn run(
        &mut self,
        ctx: &mut PlanningContext,
        budget: &Termination,
        deadline: &Termination,
        rng: &mut ChaCha8Rng,
    ) -> Option<Vec<JointVector>> {
        let mut it = 0;
        // Iterations in a row whose sample the dynamic domain skipped (no motion checked). Such
        // an iteration costs ~0.2 us, against ~25 ns for reading the clock (13 % of a search of
        // 43k samples, 40k of them skipped), so after one the clock is read every 16th only:
        // ~3 us late at most.
        let mut skipped = 0u32;
        loop {
            let clock_due = skipped.is_multiple_of(16);
            if budget.should_stop(it)
                || deadline.iterations_spent(self.iterations)
                || (clock_due && deadline.out_of_time())
            {
                break;
            }
            it += 1;
            let checks_before = ctx.motion_checks;
            self.iterations += 1;
            let near_paths = self.guide.as_ref().and_then(|g| g.sample_near_paths(&ctx.space, rng));
            let q_rand = match (near_paths, &mut self.halton) {
                (Some(q), _) => q,
                (None, Some(halton)) => halton.next(&ctx.space),
                (None, None) => ctx.space.sample_uniform(rng),
            };
            let from_start = self.from_start;
            let (a, b) = if from_start {
                (&mut self.start_tree, &mut self.goal_tree)
            } else {
                (&mut self.goal_tree, &mut self.start_tree)
            };
            let new_a = match self.dynamic_domain {
                None => match extend(ctx, a, &q_rand, self.range) {
                    Extend::Trapped => None,
                    Extend::Advanced(id) | Extend::Reached(id) => Some(id),
                },
                Some(dd) => {
                    let domains = &mut self.domains[usize::from(!from_start)];
                    extend_in_domain(ctx, a, &q_rand, self.range, dd, domains)
                }
            };
            if let Some(new_a) = new_a {
                let met = match self.connect {
                    Connect::OtherTree => connect_other(ctx, a, new_a, b, self.range, deadline),
                    Connect::FromNew => connect_from_new(ctx, a, new_a, b, self.range, deadline),
                };
                if let Some((node_a, node_b)) = met {
                    return Some(join_trees(a, node_a, b, node_b, from_start));
                }
            }
            let (extended, other) =
                if from_start { (&self.start_tree, &self.goal_tree) } else { (&self.goal_tree, &self.start_tree) };
            if !(self.balance && other.len() >= 2 * extended.len()) {
                self.from_start = !from_start;
            }
            skipped = if ctx.motion_checks == checks_before { skipped + 1 } else { 0 };
        }
        None
    }
}

impl Planner for RrtConnect {
    fn name(&self) -> &'static str {
        match (self.balance, self.connect, self.halton) {
            (_, Connect::FromNew, _) | (_, _, true) => "rrtconnect-vamp",
            (true, ..) => "rrtconnect",
            (false, ..) => "rrtconnect-alternating",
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
        let mut search = RrtConnectSearch::new(self, ctx, q_init, q_goal);
        let path = search.run(ctx, &Termination::unlimited(), term, rng);
        Outcome { path, iterations: search.iterations() }
    }

    fn solve_goals(
        &mut self,
        ctx: &mut PlanningContext,
        q_init: &JointVector,
        goals: &[JointVector],
        term: &mut Termination,
        rng: &mut ChaCha8Rng,
    ) -> Outcome {
        match goals {
            [] => return Outcome::default(),
            [goal] => return self.solve(ctx, q_init, goal, term, rng),
            _ => {}
        }
        if self.check_direct {
            if let Some(g) = goals.iter().find(|g| ctx.is_motion_valid(q_init, g)) {
                return Outcome { path: Some(vec![*q_init, *g]), iterations: 0 };
            }
        }
        let mut search = RrtConnectSearch::with_goals(self, ctx, q_init, goals);
        let path = search.run(ctx, &Termination::unlimited(), term, rng);
        Outcome { path, iterations: search.iterations() }
    }
}
