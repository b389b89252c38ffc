//! Certified motion checking: a path proved collision-free in continuous time for the sphere
//! model (floor, boxes, the other obstacles, self-collision), by clearance bounds and adaptive
//! bisection (Schwarzer, Saha and Latombe, IEEE T-RO 2005).
//!
//! The bound. Sphere k sits on frame f (the frame after joint f; the base is frame 0) at the
//! constant offset c_k. When joint j turns by dθ, every point distal to it moves by at most
//! dθ times its distance ρ_kj to joint j's axis. Along any path on which joint j varies by at
//! most V_j in total, the centre travels at most `D_k = sum_{j<=f} V_j ρ_kj`, with ρ_kj an
//! upper bound on that distance over the path; its distance to an obstacle changes by at most
//! the distance travelled. Two bounds on ρ_kj, the smaller is taken:
//! - the model's: `R_kj = |c_k| + sum_{i=j+1..f} |o_i - o_(i-1)|` (the link offsets are
//!   constants: joint i's origin in frame i-1), exactly `sqrt(c_x^2 + c_y^2)` for j = f (the
//!   axis is frame f's z);
//! - the configuration's: the distance at either end (measured for the link's bounding sphere
//!   centre, plus the sphere's distance from that centre, a constant of the model), plus how
//!   far the centre can move relative to joint j's frame over the path, which only joints
//!   j+1..f do: `sum_{i=j+1..f} V_i ρ_ki`. Computed from the last joint inward, so each ρ
//!   uses the ones after it. Where the arm is not stretched out this is well below R (a hand
//!   sphere's distance to the base axis is ~0.5 m, R ~1.1 m).
//!
//! On a straight joint-space segment (a motion, a polyline's pieces) a second bound, the
//! Taylor bound, follows the centre's velocity instead of adding up every joint's share:
//! along q(s) = a + s dq the centre moves at c' = sum_j dq_j ω_j x (c - o_j) (ω_j, o_j: joint
//! j's axis and a point on it), a rigid body's velocity field, `w x c - m` per frame, exact at
//! each end. Its change is bounded by differentiating once more: ω_j and o_j ride on the
//! joints before j, so |ω_j'| <= S_j = sum_{i<j} |dq_i| and |c' - o_j'| <= S_j R_j +
//! sum_{i>=j} |dq_i| R_i, with R_j the centre's distance from o_j (a model constant), hence
//! `|c''| <= A = sum_j |dq_j| (2 S_j R_j + sum_{i>=j} |dq_i| R_i)`. Over an interval of
//! length h the speed is at most h|c'(s0)| + τ h²A from one end and h|c'(s1)| + (1 - τ) h²A
//! from the other, and the path length at most the integral of the lesser of the two. The
//! travel D to the environment is the smaller of the two bounds (the self-collision pairs,
//! which move relative to a link below them, keep the sum). On short intervals, where most of
//! the records are, the centre moves almost straight and the Taylor bound is ~0.6x the sum
//! over the joints (a link's: its bounding centre's speed plus its spheres' spread times the
//! turn rate |w|): searched paths certify with 37 % fewer records, 28 % fewer instructions.
//!
//! On the same segments a third bound, the directional bound, uses which way a sphere moves
//! (Taylor: the bisection near a surface the path runs along otherwise halves its intervals
//! until the sphere's whole travel fits in its clearance, though it never comes nearer). Every
//! obstacle is convex (the floor, a box, a cylinder, a capsule's segment, a sphere's centre), so
//! its distance φ is convex and lies above its tangent plane everywhere: with n the unit
//! gradient at the centre's position c(0) (from the nearest obstacle point),
//! φ(c(τ)) >= φ(c(0)) + n·(c(τ) - c(0)) >= φ(c(0)) - τ h (-n·c'(0)) - τ² h²A/2, using the
//! Taylor bound's A per unit s. So the sphere clears the obstacle up to the first root of
//! d(a) - τ v_a - τ² b/2 (v_a its approach speed to the plane, b = h²A), and from the other end
//! likewise; the segment is free of the obstacle when the two reaches add up to more than the
//! interval. For a link, the planes at its bounding centre serve for all of its spheres, each
//! approaching them at most at the centre's speed plus the turn rate times the spread. It is
//! tested per obstacle, only where the isotropic bounds fail: searched paths certify with
//! 30 % fewer records than with the Taylor bound alone.
//!
//! With clearances d(a), d(b) at the two ends, a point after travelling λ is at least
//! max(d(a) - λ, d(b) - (D - λ)) away, which stays positive for every λ in [0, D] iff
//! **d(a) + d(b) > D**. A self-collision pair (spheres on
//! frames lo <= hi) changes its distance only through joints lo+1..hi (the joints below move
//! both rigidly), so its D sums those joints only, with the distal sphere's ρ. A segment where
//! every sphere and pair meets the condition is free; otherwise it is split at its midpoint
//! (which must itself be valid) and both halves are certified, breadth first (a colliding
//! path meets an invalid midpoint at a coarse level), down to 1e-9 of the path's parameter,
//! where a touching contact is reported as not certified. The bounds are tested link first
//! (bounding spheres), then cluster and sphere, each level only where the one above does not
//! settle the segment. Motions are screened first by a sampling [`SCREEN_COARSENESS`] times
//! coarser than the resolution, which rejects most colliding ones for a few batches and cannot
//! change a verdict. The joint limits are a box: a straight segment between admissible ends
//! stays inside; curved paths check their extrema themselves ([`CertifiedPath`]).
use super::*;
use flashplan_robot::DOF;
use std::time::Instant;

/// Shortest parameter interval the bisection splits (a path that touches an obstacle, or
/// passes closer than the bound can resolve, is not certified).
const MIN_INTERVAL: f64 = 1e-9;
/// Most configurations one certification evaluates before it gives up (not certified).
const MAX_EVALUATIONS: usize = 200_000;
/// Segments left to prove above which the bisection goes depth first ([`CollisionChecker::certify`]).
const BREADTH_FIRST: usize = 64;
/// Records a thread keeps between certifications (~1.5 MB; most certifications need < 100).
const KEPT_RECORDS: usize = 256;
/// Most verdict pairs (every pair of groups).
const MAX_PAIRS: usize = MAX_GROUPS * (MAX_GROUPS - 1) / 2;
/// A bound must clear by this much to settle a configuration's verdict without the exact
/// check (rounding in the bounds' square roots).
const BOUND_SLACK: f64 = 1e-9;

/// The length bound of a curve over τ in [0, 1] whose speed is a0 at 0 and a1 at 1 and changes
/// by at most b per unit τ (the module doc's Taylor bound): the integral of the lesser of the
/// two speed bounds a0 + bτ and a1 + b(1 - τ), with a relative margin for the rounding.
fn taylor_length(a0: f64, a1: f64, b: f64) -> f64 {
    let length = if b > 0.0 {
        let t = ((a1 - a0 + b) / (2.0 * b)).clamp(0.0, 1.0);
        a0 * t + 0.5 * b * t * t + a1 * (1.0 - t) + 0.5 * b * (1.0 - t) * (1.0 - t)
    } else {
        a0.max(a1)
    };
    length * (1.0 + 1e-9) + BOUND_SLACK
}

/// How far into a unit interval a centre stays clear of a supporting plane it starts `c` in
/// front of, approaching it at `towards` per unit interval and bending by at most `b`: the
/// first root of c - towards τ - b τ²/2 (the module doc's directional bound; +inf when none).
fn advance(c: f64, towards: f64, b: f64) -> f64 {
    if b > 0.0 {
        (-towards + (towards * towards + 2.0 * b * c).sqrt()) / b
    } else if towards > 0.0 {
        c / towards
    } else {
        f64::INFINITY
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A path to certify over s in [0, 1]: its configuration at s, and for any [s0, s1] an upper
/// bound on how much each joint varies over it (its total variation).
pub trait CertifiedPath {
    /// The configuration at `s`.
    fn at(&self, s: f64) -> JointVector;
    /// Per joint, an upper bound on the total variation of q_j over [s0, s1] (rad).
    fn variation(&self, s0: f64, s1: f64) -> JointVector;
    /// dq/ds where the path is a straight line in joint space over all of [s0, s1] (a
    /// motion, a polyline's piece), None (the default) elsewhere: the certification then also
    /// bounds each sphere's travel by its velocity at the two ends (the module doc's Taylor
    /// bound; docs/COLLISION.md says why curves keep the sum bound).
    fn velocity(&self, _s0: f64, _s1: f64) -> Option<JointVector> {
        None
    }
}

/// The straight joint-space segment a -> b.
struct Segment<'a> {
    a: &'a JointVector,
    b: &'a JointVector,
}

/// A polyline through `q`, piece i over s in [i, i + 1] / (n - 1).
struct Polyline<'a> {
    q: &'a [JointVector],
}

impl Polyline<'_> {
    fn pieces(&self) -> f64 {
        (self.q.len() - 1) as f64
    }
}

impl CertifiedPath for Polyline<'_> {
    fn at(&self, s: f64) -> JointVector {
        let x = s * self.pieces();
        let node = x.round();
        if (x - node).abs() < 1e-9 {
            // The nodes themselves, not a rounding of them.
            return self.q[node as usize];
        }
        let i = (x.floor() as usize).min(self.q.len() - 2);
        let t = x - i as f64;
        let (a, b) = (&self.q[i], &self.q[i + 1]);
        std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t)
    }

    fn variation(&self, s0: f64, s1: f64) -> JointVector {
        let (x0, x1) = (s0 * self.pieces(), s1 * self.pieces());
        let mut total = [0.0; DOF];
        let last = self.q.len() - 2;
        for i in (x0.floor() as usize).min(last)..=(x1.ceil() as usize).saturating_sub(1).min(last) {
            let overlap = (x1.min(i as f64 + 1.0) - x0.max(i as f64)).max(0.0);
            for j in 0..DOF {
                total[j] += (self.q[i + 1][j] - self.q[i][j]).abs() * overlap;
            }
        }
        total
    }

    fn velocity(&self, s0: f64, s1: f64) -> Option<JointVector> {
        // Within one piece (the bisection never crosses a node: the nodes are its knots).
        let (x0, x1) = (s0 * self.pieces(), s1 * self.pieces());
        let i = ((x0 + 1e-9).floor() as usize).min(self.q.len() - 2);
        (x1 <= i as f64 + 1.0 + 1e-9)
            .then(|| std::array::from_fn(|j| (self.q[i + 1][j] - self.q[i][j]) * self.pieces()))
    }
}

impl CertifiedPath for Segment<'_> {
    fn at(&self, s: f64) -> JointVector {
        std::array::from_fn(|j| self.a[j] + (self.b[j] - self.a[j]) * s)
    }

    fn variation(&self, s0: f64, s1: f64) -> JointVector {
        std::array::from_fn(|j| (self.b[j] - self.a[j]).abs() * (s1 - s0))
    }

    fn velocity(&self, _s0: f64, _s1: f64) -> Option<JointVector> {
        Some(std::array::from_fn(|j| self.b[j] - self.a[j]))
    }
}

/// How far each sphere's centre can move per radian of each joint (the module doc's R_kj; 0
/// for the joints after the sphere's frame), and the same for each group (the most of its
/// spheres'). Joint-major, so that one pass over the joints computes every group's travel
/// at once.
#[derive(Debug, Clone)]
pub(super) struct Reach {
    per_sphere: [[f64; MAX_SPHERES]; DOF],
    per_group: [[f64; MAX_GROUPS]; DOF],
    /// Per sphere: its centre's distance from its group's bounding sphere centre; per group:
    /// the most of its spheres'. A sphere's distance to an axis is at most the bounding centre's
    /// plus its own spread.
    sphere_spread: [f64; MAX_SPHERES],
    centre_spread: [f64; MAX_GROUPS],
    /// Per joint and group: the most of its spheres' centre distance from the joint's origin
    /// (a constant of the model), for the Taylor bound's second-order term.
    origin_group: [[f64; MAX_GROUPS]; DOF],
}

impl Default for Reach {
    fn default() -> Reach {
        Reach {
            per_sphere: [[0.0; MAX_SPHERES]; DOF],
            per_group: [[0.0; MAX_GROUPS]; DOF],
            centre_spread: [0.0; MAX_GROUPS],
            sphere_spread: [0.0; MAX_SPHERES],
            origin_group: [[0.0; MAX_GROUPS]; DOF],
        }
    }
}

impl Reach {
    pub(super) fn new(robot: &RobotModel, groups: &[Group], centres: (&[f64], &[f64], &[f64])) -> Reach {
        let link: Vec<f64> = robot.joints.iter().map(|j| j.origin.position.norm()).collect();
        let mut reach = Reach::default();
        for (g, group) in groups.iter().enumerate() {
            let f = group.frame;
            for k in group.start..group.end {
                let (x, y, z) = (centres.0[k], centres.1[k], centres.2[k]);
                let spread = dist2([x, y, z], group.bound_center).sqrt();
                reach.centre_spread[g] = reach.centre_spread[g].max(spread);
                reach.sphere_spread[k] = spread;
                for j in 0..f {
                    let joint = j + 1;
                    // The distance from joint `joint`'s origin (the Taylor bound's R).
                    let from_origin = (x * x + y * y + z * z).sqrt() + link[joint..f].iter().sum::<f64>();
                    reach.per_sphere[j][k] = if joint == f { (x * x + y * y).sqrt() } else { from_origin };
                    reach.per_group[j][g] = reach.per_group[j][g].max(reach.per_sphere[j][k]);
                    reach.origin_group[j][g] = reach.origin_group[j][g].max(from_origin);
                }
            }
        }
        reach
    }
}

/// Per-segment travel tables: `group[lo][g]` bounds how far group g's spheres move relative
/// to frame `lo` (joints lo+1..frame) over the segment; `sphere[lo][k]` the same for sphere k,
/// filled per group on demand (`spheres_done`).
struct Travel {
    group: [[f64; MAX_GROUPS]; DOF],
    sphere: [[f64; MAX_SPHERES]; DOF],
    spheres_done: u32,
}

/// What the certification knows at one configuration: the frame poses, a lower bound on each
/// link's clearance to the environment and on each verdict pair's distance (from the links'
/// bounding spheres: cheap, and enough where the robot is far from everything), the links'
/// distances to the joint axes, and the sphere and cluster centres and exact clearances,
/// computed per link only where a bound does not settle a segment.
struct Record {
    poses: FramePoses,
    /// Per group: the bounding sphere's clearance to the floor and every obstacle.
    group_env: [f64; MAX_GROUPS],
    /// Per group, the same to each obstacle apart ([`CollisionChecker::obstacle_slots`] per
    /// group: boxes, then the other obstacles, then the floor), and the nearest one's slot: a
    /// lower bound on each of the group's spheres' clearance to that obstacle, so a sphere's
    /// clearance skips every obstacle whose bound is past the nearest found.
    group_rows: Vec<f64>,
    group_nearest: [usize; MAX_GROUPS],
    /// Per joint and group: an upper bound on the group's sphere centres' distance to the
    /// joint's axis (0 for the joints after the group's frame, which do not move it).
    axis: [[f64; MAX_GROUPS]; DOF],
    /// Per verdict pair: the bounding spheres' distance less their radii.
    pair_bound: [f64; MAX_PAIRS],
    /// Per sphere: world centre (for the groups in `centred`) and clearance (for the spheres
    /// in `cleared`).
    centres: [[f64; 3]; MAX_SPHERES],
    sphere_env: [f64; MAX_SPHERES],
    /// Per cluster: world centre (for the groups in `clustered`).
    cluster_centres: [[f64; 3]; MAX_CLUSTERS],
    centred: u32,
    cleared: u64,
    clustered: u32,
    /// Per group: the bounding sphere's world centre.
    group_centres: [[f64; 3]; MAX_GROUPS],
    /// The velocity field of every frame for the joint velocity `twist_of` (NaN: none yet): a
    /// point p of frame f moves at `twist_w[f] x p - twist_m[f]` (a rigid body's twist).
    twist_of: JointVector,
    twist_w: [[f64; 3]; DOF + 1],
    twist_m: [[f64; 3]; DOF + 1],
}

impl Record {
    fn empty() -> Record {
        Record {
            poses: FramePoses::default(),
            group_env: [0.0; MAX_GROUPS],
            group_rows: Vec::new(),
            group_nearest: [0; MAX_GROUPS],
            axis: [[0.0; MAX_GROUPS]; DOF],
            pair_bound: [0.0; MAX_PAIRS],
            centres: [[0.0; 3]; MAX_SPHERES],
            sphere_env: [0.0; MAX_SPHERES],
            cluster_centres: [[0.0; 3]; MAX_CLUSTERS],
            centred: 0,
            cleared: 0,
            clustered: 0,
            group_centres: [[0.0; 3]; MAX_GROUPS],
            twist_of: [f64::NAN; DOF],
            twist_w: [[0.0; 3]; DOF + 1],
            twist_m: [[0.0; 3]; DOF + 1],
        }
    }
}

/// One certification's memory: its records, the current segment's travel tables and the
/// segments left to prove (start, end, and their records).
struct Workspace {
    records: Vec<Record>,
    /// Per record slot: the segments left to prove that end at it (0: the slot is free).
    refs: Vec<u8>,
    /// Free slots.
    free: Vec<usize>,
    travel: Box<Travel>,
    queue: std::collections::VecDeque<(f64, f64, usize, usize)>,
    /// The verdict pairs whose link bounds overlap at the configuration being recorded.
    overlapping: Vec<(usize, usize)>,
}

thread_local! {
    /// The records of one certification, kept between calls so that a certification allocates
    /// nothing once its thread has run one of its size.
    static WORKSPACE: std::cell::RefCell<Option<Workspace>> = const { std::cell::RefCell::new(None) };
}

impl CollisionChecker {
    /// True iff the straight segment a -> b is collision-free and within the limits at every
    /// point in continuous time (the module doc), not only at the resolution's samples.
    pub fn is_motion_certified(&self, a: &JointVector, b: &JointVector) -> bool {
        self.certify_motion(a, b).is_some()
    }

    /// [`Self::is_motion_certified`]'s configurations evaluated, None when not certified.
    pub fn certify_motion(&self, a: &JointVector, b: &JointVector) -> Option<usize> {
        self.certify_motion_until(a, b, None)
    }

    /// [`Self::certify_motion`] that gives up (None: not certified) once `until` has passed.
    pub fn certify_motion_until(&self, a: &JointVector, b: &JointVector, until: Option<Instant>) -> Option<usize> {
        (self.admissible(a) && self.admissible(b) && self.screen_motion(a, b))
            .then(|| self.certify_from(&Segment { a, b }, &[0.0, 1.0], until))?
    }

    /// True iff the polyline through `path` is collision-free and within the limits at every
    /// point in continuous time: [`Self::is_motion_certified`] for each segment, the nodes'
    /// records shared by the segments that meet there.
    pub fn is_polyline_certified(&self, path: &[JointVector]) -> bool {
        self.certify_polyline(path).is_some()
    }

    /// [`Self::is_polyline_certified`]'s configurations evaluated, None when not certified.
    pub fn certify_polyline(&self, path: &[JointVector]) -> Option<usize> {
        self.certify_polyline_until(path, None)
    }

    /// [`Self::certify_polyline`] that gives up (None: not certified) once `until` has passed.
    pub fn certify_polyline_until(&self, path: &[JointVector], until: Option<Instant>) -> Option<usize> {
        match path.len() {
            0 => Some(0),
            1 => self.is_valid(&path[0]).then_some(1),
            n => {
                if !path.iter().all(|q| self.admissible(q))
                    || !path.windows(2).all(|w| self.screen_motion(&w[0], &w[1]))
                {
                    return None;
                }
                let knots: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
                self.certify_from(&Polyline { q: path }, &knots, until)
            }
        }
    }

    /// True iff every configuration of `path` over [0, 1] is collision-free, proved by the
    /// clearance bound and bisection (the module doc). The path's joint limits between the
    /// configurations it evaluates are the caller's to check (straight segments stay inside).
    pub fn is_path_certified(&self, path: &impl CertifiedPath) -> bool {
        self.certify(path).is_some()
    }

    /// The number of configurations a certification evaluated, None when not certified.
    pub fn certify(&self, path: &impl CertifiedPath) -> Option<usize> {
        self.certify_until(path, None)
    }

    /// [`Self::certify`] that gives up (None: not certified) once `until` has passed: a
    /// planner with a deadline cannot wait for a path that passes within a hair of an
    /// obstacle, whose certification can take thousands of configurations.
    pub fn certify_until(&self, path: &impl CertifiedPath, until: Option<Instant>) -> Option<usize> {
        self.certify_from(path, &[0.0, 1.0], until)
    }

    /// [`Self::certify_until`] starting from the segments between `knots` (increasing, 0 to 1).
    fn certify_from(&self, path: &impl CertifiedPath, knots: &[f64], until: Option<Instant>) -> Option<usize> {
        let mut workspace = WORKSPACE.with(|w| w.borrow_mut().take()).unwrap_or_else(|| Workspace {
            records: Vec::new(),
            refs: Vec::new(),
            free: Vec::new(),
            travel: Box::new(Travel {
                group: [[0.0; MAX_GROUPS]; DOF],
                sphere: [[0.0; MAX_SPHERES]; DOF],
                spheres_done: 0,
            }),
            queue: std::collections::VecDeque::new(),
            overlapping: Vec::with_capacity(MAX_PAIRS),
        });
        let answer = self.certify_with(path, knots, until, &mut workspace);
        // A path that passes within a hair of an obstacle can take thousands of records
        // (~6 KB each); keep a typical certification's worth, not the largest one's.
        if workspace.records.len() > KEPT_RECORDS {
            workspace.records.truncate(KEPT_RECORDS);
            workspace.records.shrink_to(KEPT_RECORDS);
            workspace.queue = std::collections::VecDeque::new();
        }
        WORKSPACE.with(|w| *w.borrow_mut() = Some(workspace));
        answer
    }

    fn certify_with(
        &self,
        path: &impl CertifiedPath,
        knots: &[f64],
        until: Option<Instant>,
        Workspace { records, refs, free, travel, queue, overlapping }: &mut Workspace,
    ) -> Option<usize> {
        // A record lives while a segment left to prove ends at it (`refs` counts them), then
        // its slot takes the next configuration: the live records are the queue's ends, not
        // every configuration evaluated (a path within a hair of an obstacle evaluates
        // thousands, ~6 KB each: growing that store was most of such a certification's time).
        // Slots are reused: a record's every field is written before it is read (the lazy ones
        // behind their bits), so a reused one needs no clearing.
        refs.clear();
        refs.resize(records.len(), 0);
        free.clear();
        free.extend((0..records.len()).rev());
        let mut evaluate = |records: &mut Vec<Record>, refs: &mut Vec<u8>, free: &mut Vec<usize>, s: f64, uses: u8| {
            let slot = free.pop().unwrap_or_else(|| {
                records.push(Record::empty());
                refs.push(0);
                records.len() - 1
            });
            refs[slot] = uses;
            self.record(&path.at(s), &mut records[slot], overlapping).then_some(slot)
        };
        let mut slots = Vec::with_capacity(knots.len());
        for (k, &s) in knots.iter().enumerate() {
            let uses = if k == 0 || k == knots.len() - 1 { 1 } else { 2 };
            slots.push(evaluate(records, refs, free, s, uses)?);
        }
        let release = |refs: &mut Vec<u8>, free: &mut Vec<usize>, slot: usize| {
            refs[slot] -= 1;
            if refs[slot] == 0 {
                free.push(slot);
            }
        };
        // Breadth first, as the sampled check's bisection order: a colliding path meets an
        // invalid midpoint at a coarse level, not after its first half is certified. Past
        // BREADTH_FIRST segments left, depth first: every segment must be settled either way
        // (the same configurations), and the live records stay ~BREADTH_FIRST + the depth
        // instead of the frontier (1,128 of 2,239 on a MotionBenchMaker path that grazes a
        // shelf).
        queue.clear();
        queue.extend(knots.windows(2).enumerate().map(|(i, w)| (w[0], w[1], slots[i], slots[i + 1])));
        let mut evaluated = knots.len();
        while let Some((s0, s1, i0, i1)) =
            if queue.len() > BREADTH_FIRST { queue.pop_back() } else { queue.pop_front() }
        {
            let velocity = || path.velocity(s0, s1).map(|dq| (dq, s1 - s0));
            if self.segment_free(records, (i0, i1), &path.variation(s0, s1), velocity, travel) {
                release(refs, free, i0);
                release(refs, free, i1);
                continue;
            }
            if s1 - s0 < MIN_INTERVAL || evaluated >= MAX_EVALUATIONS {
                return None;
            }
            // The clock every 4 configurations (~10 us; reading it costs ~1 % of them).
            if evaluated.is_multiple_of(4) && until.is_some_and(|t| Instant::now() >= t) {
                return None;
            }
            // The halves take over the segment's ends; the midpoint ends both.
            let sm = 0.5 * (s0 + s1);
            let im = evaluate(records, refs, free, sm, 2)?;
            evaluated += 1;
            queue.push_back((s0, sm, i0, im));
            queue.push_back((sm, s1, im, i1));
        }
        Some(evaluated)
    }

    /// Writes the record of `q` into `r`; false when `q` is not valid. Where every link bound
    /// clears the environment, those bounds prove its part of the verdict, and only the pairs
    /// whose bounds overlap go to the configuration check.
    fn record(&self, q: &JointVector, r: &mut Record, overlapping: &mut Vec<(usize, usize)>) -> bool {
        if !self.admissible(q) {
            return false;
        }
        r.centred = 0;
        r.cleared = 0;
        r.clustered = 0;
        r.twist_of = [f64::NAN; DOF];
        forward_kinematics(&self.robot, q, &mut r.poses);
        let mut settled = true;
        let slots = self.obstacle_slots();
        r.group_rows.resize(self.groups.len() * slots, 0.0);
        for (g, group) in self.groups.iter().enumerate() {
            let c = transform(&r.poses, group.frame, group.bound_center);
            r.group_centres[g] = c;
            let row = &mut r.group_rows[g * slots..(g + 1) * slots];
            (r.group_env[g], r.group_nearest[g]) =
                self.obstacle_clearances(group.check_floor, c, group.bound_radius, row);
            settled &= r.group_env[g] > BOUND_SLACK;
            for j in 0..group.frame {
                // Joint j + 1 turns about frame j + 1's z axis through its origin.
                let (o, z) = (&r.poses.positions[j + 1], r.poses.rotations[j + 1].column(2));
                let d = [c[0] - o.x, c[1] - o.y, c[2] - o.z];
                let along = d[0] * z.x + d[1] * z.y + d[2] * z.z;
                let off_axis = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - along * along).max(0.0).sqrt();
                r.axis[j][g] = off_axis + self.reach.centre_spread[g];
            }
        }
        overlapping.clear();
        for (p, &(a, b)) in self.verdict_pairs.iter().enumerate() {
            let gap = dist2(r.group_centres[a], r.group_centres[b]).sqrt()
                - self.groups[a].bound_radius
                - self.groups[b].bound_radius;
            r.pair_bound[p] = gap;
            if gap <= BOUND_SLACK {
                overlapping.push((a, b));
            }
        }
        let pairs = overlapping.as_slice();
        (settled || self.environment_free_near(&r.poses, &r.group_rows, slots))
            && self.self_collision_free(&r.poses, pairs)
    }

    /// The environment part of a configuration's verdict from its record's per-obstacle link
    /// clearances `rows`: only the (link, obstacle) pairs whose link bound does not clear go
    /// down to the clusters and spheres ([`Self::spheres_reach`], as in
    /// [`Self::collision_free_with`], whose own link pass over every obstacle is what these rows
    /// already hold: it was ~a quarter of a record on MotionBenchMaker's 7-21 obstacles).
    fn environment_free_near(&self, poses: &FramePoses, rows: &[f64], slots: usize) -> bool {
        let boxes = self.box_min[0].len();
        // Whether a sphere (or cluster bound) at p of radius r reaches obstacle `slot`.
        let reaches = |slot: usize, [x, y, z]: [f64; 3], r: f64| {
            if slot < boxes {
                self.box_distance_squared(slot, x, y, z) < r * r
            } else if slot < boxes + self.cores.len() {
                self.cores[slot - boxes].hits([x, y, z], r)
            } else {
                z - r < self.floor_z
            }
        };
        let mut cache = SphereCache::new();
        for &g in &self.env_order {
            for (slot, &clear) in rows[g * slots..(g + 1) * slots].iter().enumerate() {
                // The floor's slot holds +inf for a link that does not check it.
                if clear <= BOUND_SLACK && self.spheres_reach(poses, g, &mut cache, |p, r| reaches(slot, p, r)) {
                    return false;
                }
            }
        }
        true
    }

    /// Obstacles of the environment, one slot each: the boxes, the other obstacles, the floor.
    fn obstacle_slots(&self) -> usize {
        self.box_min[0].len() + self.cores.len() + 1
    }

    /// The signed clearance of a sphere at `p` of radius r to obstacle `slot` (the floor's
    /// only when `floor`; +inf otherwise).
    #[inline(always)]
    fn slot_clearance(&self, floor: bool, p: [f64; 3], r: f64, slot: usize) -> f64 {
        let boxes = self.box_min[0].len();
        if slot < boxes {
            self.box_distance_squared(slot, p[0], p[1], p[2]).sqrt() - r
        } else if slot < boxes + self.cores.len() {
            self.cores[slot - boxes].clearance(p, r)
        } else if floor {
            p[2] - r - self.floor_z
        } else {
            f64::INFINITY
        }
    }

    /// A sphere's clearance to each obstacle written into `row`
    /// ([`Self::obstacle_slots`] long): the least and its slot.
    fn obstacle_clearances(&self, floor: bool, p: [f64; 3], r: f64, row: &mut [f64]) -> (f64, usize) {
        let (mut best, mut nearest) = (f64::INFINITY, 0);
        for (slot, d) in row.iter_mut().enumerate() {
            *d = self.slot_clearance(floor, p, r, slot);
            if *d < best {
                (best, nearest) = (*d, slot);
            }
        }
        (best, nearest)
    }

    /// The unit normal of obstacle `slot`'s supporting plane nearest to `p` (outside it): the
    /// gradient of the distance to it, which is convex, so the obstacle lies behind the plane.
    fn slot_normal(&self, slot: usize, p: [f64; 3]) -> Option<[f64; 3]> {
        let boxes = self.box_min[0].len();
        let v = if slot < boxes {
            std::array::from_fn(|i| p[i] - p[i].clamp(self.box_min[i][slot], self.box_max[i][slot]))
        } else if slot < boxes + self.cores.len() {
            self.cores[slot - boxes].outward(p)
        } else {
            return Some([0.0, 0.0, 1.0]);
        };
        let n = norm(v);
        (n > 0.0).then(|| v.map(|x| x / n))
    }

    /// How fast the points within `spread` of `p` (on frame f, in `r`'s velocity field) come
    /// nearer obstacle `slot`'s supporting plane at p, moving forwards and backwards along the
    /// path (per unit s): the velocity's component towards the plane, plus the turn rate times
    /// the spread. None inside the obstacle, where there is no plane.
    fn approach(&self, r: &Record, f: usize, p: [f64; 3], slot: usize, spread: f64) -> Option<[f64; 2]> {
        let n = self.slot_normal(slot, p)?;
        let u = Self::velocity_at(r, f, p);
        let along = n[0] * u[0] + n[1] * u[1] + n[2] * u[2];
        let turn = spread * norm(r.twist_w[f]);
        Some([turn - along, turn + along])
    }

    /// The module doc's directional bound for group g's spheres over a straight segment
    /// (`taylor`: their frame f, the interval h and the bend b per unit interval), for sphere
    /// `k` or, with None, for all of them from the bounding sphere: every obstacle whose
    /// clearances at the two ends do not add up to `travel` is checked against its supporting
    /// planes there, which a sphere comes nearer only as fast as it moves towards them.
    fn directional_free(
        &self,
        (r0, r1): (&Record, &Record),
        g: usize,
        k: Option<usize>,
        (f, h, b): (usize, f64, f64),
        travel: f64,
    ) -> bool {
        let slots = self.obstacle_slots();
        let (rows0, rows1) = (&r0.group_rows[g * slots..(g + 1) * slots], &r1.group_rows[g * slots..(g + 1) * slots]);
        let (p0, p1, spread) = match k {
            Some(k) => (r0.centres[k], r1.centres[k], 0.0),
            None => (r0.group_centres[g], r1.group_centres[g], self.reach.centre_spread[g]),
        };
        for slot in 0..slots {
            // The link's clearances are below its spheres' own.
            if rows0[slot] + rows1[slot] > travel {
                continue;
            }
            let (c0, c1) = match k {
                Some(k) => {
                    let floor = self.groups[g].check_floor;
                    (self.slot_clearance(floor, p0, self.sr[k], slot), self.slot_clearance(floor, p1, self.sr[k], slot))
                }
                None => (rows0[slot], rows1[slot]),
            };
            if c0 + c1 > travel {
                continue;
            }
            if !(c0 > 0.0 && c1 > 0.0) {
                return false;
            }
            let (Some(a0), Some(a1)) = (self.approach(r0, f, p0, slot, spread), self.approach(r1, f, p1, slot, spread))
            else {
                return false;
            };
            if advance(c0, h * a0[0], b) + advance(c1, h * a1[1], b) <= 1.0 + 1e-9 {
                return false;
            }
        }
        true
    }

    /// The clearance of a sphere at `p` of radius r inside a bounding sphere whose clearance
    /// to each obstacle is `row` (nearest at slot `nearest`): the nearest obstacle's first, then
    /// only the obstacles whose bound is not already past it (a contained sphere is no nearer
    /// to an obstacle than its bounding sphere: distances are 1-Lipschitz).
    fn pruned_clearance(&self, floor: bool, p: [f64; 3], r: f64, row: &[f64], nearest: usize) -> f64 {
        let mut best = self.slot_clearance(floor, p, r, nearest);
        for (slot, &bound) in row.iter().enumerate() {
            if slot != nearest && bound < best {
                best = lesser(best, self.slot_clearance(floor, p, r, slot));
            }
        }
        best
    }

    /// Group g's sphere centres in `r`.
    #[inline(always)]
    fn centre_group(&self, r: &mut Record, g: usize) {
        if r.centred & (1 << g) == 0 {
            self.fill_centres(r, g);
        }
    }

    /// [`Self::centre_group`]'s first call for a group (out of line: the check above runs once
    /// per sphere clearance, the fill once per group).
    #[inline(never)]
    fn fill_centres(&self, r: &mut Record, g: usize) {
        r.centred |= 1 << g;
        let group = &self.groups[g];
        for k in group.start..group.end {
            r.centres[k] = transform(&r.poses, group.frame, [self.sx[k], self.sy[k], self.sz[k]]);
        }
    }

    /// Sphere k's (of group g) exact clearance in `r`.
    #[inline(always)]
    fn sphere_clearance(&self, r: &mut Record, g: usize, k: usize) -> f64 {
        if r.cleared & (1 << k) == 0 {
            r.cleared |= 1 << k;
            self.centre_group(r, g);
            let slots = self.obstacle_slots();
            let row = &r.group_rows[g * slots..(g + 1) * slots];
            r.sphere_env[k] =
                self.pruned_clearance(self.groups[g].check_floor, r.centres[k], self.sr[k], row, r.group_nearest[g]);
        }
        r.sphere_env[k]
    }

    /// Group g's sphere and cluster centres in `r`.
    fn cluster_group(&self, r: &mut Record, g: usize) {
        self.centre_group(r, g);
        if r.clustered & (1 << g) != 0 {
            return;
        }
        r.clustered |= 1 << g;
        let group = &self.groups[g];
        for c in group.clusters.0..group.clusters.1 {
            r.cluster_centres[c] = transform(&r.poses, group.frame, self.clusters[c].center);
        }
    }

    /// The frames' velocity fields in `r` for the joint velocity `dq` (module doc): joint j
    /// turns about frame j + 1's z axis through its origin, so frame f's twist sums joints < f.
    fn twist(&self, r: &mut Record, dq: &JointVector) {
        if r.twist_of == *dq {
            return;
        }
        r.twist_of = *dq;
        let (mut w, mut m) = ([0.0; 3], [0.0; 3]);
        for j in 0..DOF {
            let (o, z) = (&r.poses.positions[j + 1], r.poses.rotations[j + 1].column(2));
            let zo = [z.y * o.z - z.z * o.y, z.z * o.x - z.x * o.z, z.x * o.y - z.y * o.x];
            for i in 0..3 {
                w[i] += dq[j] * z[i];
                m[i] += dq[j] * zo[i];
            }
            r.twist_w[j + 1] = w;
            r.twist_m[j + 1] = m;
        }
    }

    /// The velocity of point `p` of frame f in `r`'s velocity field ([`Self::twist`]).
    fn velocity_at(r: &Record, f: usize, p: [f64; 3]) -> [f64; 3] {
        let (w, m) = (&r.twist_w[f], &r.twist_m[f]);
        [w[1] * p[2] - w[2] * p[1] - m[0], w[2] * p[0] - w[0] * p[2] - m[1], w[0] * p[1] - w[1] * p[0] - m[2]]
    }

    /// The speed of point `p` of frame f in `r`'s velocity field ([`Self::twist`]).
    fn speed(r: &Record, f: usize, p: [f64; 3]) -> f64 {
        norm(Self::velocity_at(r, f, p))
    }

    /// Per joint, the weight of its origin distance in the module doc's bound A on |d²c/ds²|
    /// along the joint velocity `dq` (per unit s): A = sum_j R_j |dq_j| (3 S_j + |dq_j|), S_j =
    /// sum_{i<j} |dq_i|, the doc's double sum regrouped by R_j, so that each link's A is one
    /// dot product.
    fn second_order_weights(dq: &JointVector) -> JointVector {
        let mut before = 0.0;
        std::array::from_fn(|j| {
            let v = dq[j].abs();
            let w = v * (3.0 * before + v);
            before += v;
            w
        })
    }

    /// Group g's bound A from [`Self::second_order_weights`] (its spheres' origin distances are
    /// 0 for the joints after its frame, which do not move it).
    fn second_order(&self, g: usize, weights: &JointVector) -> f64 {
        (0..DOF).map(|j| self.reach.origin_group[j][g] * weights[j]).sum()
    }

    /// Fills `t.group` for the segment between records r0 and r1 with joint variations `v`:
    /// from the last joint inward, each joint's ρ the smaller of the model's reach and the
    /// ends' axis distance plus the travel from the joints after it (the module doc).
    fn group_travel(&self, r0: &Record, r1: &Record, v: &JointVector, t: &mut Travel) {
        let reach = &self.reach.per_group;
        let mut moved = [0.0; MAX_GROUPS];
        for j in (0..DOF).rev() {
            for g in 0..MAX_GROUPS {
                let axis = lesser(r0.axis[j][g], r1.axis[j][g]);
                moved[g] += v[j] * lesser(reach[j][g], axis + moved[g]);
            }
            t.group[j] = moved;
        }
        t.spheres_done = 0;
    }

    /// Fills `t.sphere` for group g's spheres.
    fn sphere_travel(&self, r0: &Record, r1: &Record, v: &JointVector, g: usize, t: &mut Travel) {
        if t.spheres_done & (1 << g) != 0 {
            return;
        }
        t.spheres_done |= 1 << g;
        let group = &self.groups[g];
        let (spheres, reach) = (group.start..group.end, &self.reach.per_sphere);
        let mut moved = [0.0; MAX_SPHERES];
        for j in (0..DOF).rev() {
            // Beyond the group's frame its reach is 0: the rows stay 0 (no motion relative to
            // its own frame).
            let centre_axis = lesser(r0.axis[j][g], r1.axis[j][g]) - self.reach.centre_spread[g];
            for k in spheres.clone() {
                // The group centre's distance to the axis, plus this sphere's offset from it.
                // (Past the group's frame the reach is 0 and so is the term.)
                let axis = greater(centre_axis + self.reach.sphere_spread[k], 0.0);
                moved[k] += v[j] * lesser(reach[j][k], axis + moved[k]);
                t.sphere[j][k] = moved[k];
            }
        }
    }

    /// The module doc's condition d(a) + d(b) > D for every sphere and pair between the
    /// configurations of records i0 and i1, with the joint variations `v` over the segment:
    /// first with the links' bounds, then exactly for the links and pairs they do not settle.
    fn segment_free(
        &self,
        records: &mut [Record],
        (i0, i1): (usize, usize),
        v: &JointVector,
        velocity: impl FnOnce() -> Option<(JointVector, f64)>,
        t: &mut Travel,
    ) -> bool {
        let (r0, r1) = if i0 < i1 {
            let (lo, hi) = records.split_at_mut(i1);
            (&mut lo[i0], &mut hi[0])
        } else {
            let (lo, hi) = records.split_at_mut(i0);
            (&mut hi[0], &mut lo[i1])
        };
        self.group_travel(r0, r1, v, t);
        // The path's velocity over the segment, looked up once a link needs it (most segments
        // clear with the sums alone).
        let mut velocity = Some(velocity);
        let mut known: Option<(JointVector, f64, JointVector)> = None;
        for (g, group) in self.groups.iter().enumerate() {
            let mut group_travel = t.group[0][g];
            let group_clear = r0.group_env[g] + r1.group_env[g];
            if group_clear > group_travel {
                continue;
            }
            // On a straight segment, the Taylor bound from the link's velocity at the ends (its
            // bounding centre's speed plus the spheres' spread times the turn rate).
            let mut taylor = None;
            if let Some(compute) = velocity.take() {
                known = compute().map(|(dq, h)| (dq, h, Self::second_order_weights(&dq)));
            }
            if let Some((dq, h, weights)) = &known {
                self.twist(r0, dq);
                self.twist(r1, dq);
                let (f, spread) = (group.frame, self.reach.centre_spread[g]);
                let turn = |r: &Record| norm(r.twist_w[f]);
                let a0 = h * (Self::speed(r0, f, r0.group_centres[g]) + turn(r0) * spread);
                let a1 = h * (Self::speed(r1, f, r1.group_centres[g]) + turn(r1) * spread);
                let b = h * h * self.second_order(g, weights);
                group_travel = lesser(group_travel, taylor_length(a0, a1, b));
                if group_clear > group_travel || self.directional_free((r0, r1), g, None, (f, *h, b), group_travel) {
                    continue;
                }
                taylor = Some((f, *h, b));
            }
            // A sphere travels no farther than its group's bound says (its reach is at most the
            // group's, its axis distance at most the group centre's plus the spread): most of
            // them clear that, and their own travel table is not needed.
            for k in group.start..group.end {
                let clear = self.sphere_clearance(r0, g, k) + self.sphere_clearance(r1, g, k);
                if clear > group_travel {
                    continue;
                }
                self.sphere_travel(r0, r1, v, g, t);
                let mut travel = t.sphere[0][k];
                if let Some((f, h, b)) = taylor {
                    let (a0, a1) = (h * Self::speed(r0, f, r0.centres[k]), h * Self::speed(r1, f, r1.centres[k]));
                    travel = lesser(travel, taylor_length(a0, a1, b));
                }
                if clear <= travel && !taylor.is_some_and(|t| self.directional_free((r0, r1), g, Some(k), t, travel)) {
                    return false;
                }
            }
        }
        for (p, &(a, b)) in self.verdict_pairs.iter().enumerate() {
            let (ga, gb) = (&self.groups[a], &self.groups[b]);
            if ga.frame == gb.frame {
                // One rigid body: the distances do not change along the path.
                continue;
            }
            let (lo, distal) = if ga.frame < gb.frame { (ga.frame, b) } else { (gb.frame, a) };
            if r0.pair_bound[p] + r1.pair_bound[p] > t.group[lo][distal] {
                continue;
            }
            // Cluster pairs next (bounding spheres of 4), then their spheres.
            for r in [&mut *r0, &mut *r1] {
                self.cluster_group(r, a);
                self.cluster_group(r, b);
            }
            self.sphere_travel(r0, r1, v, distal, t);
            let cluster_gap = |r: &Record, ca: usize, cb: usize| {
                dist2(r.cluster_centres[ca], r.cluster_centres[cb]).sqrt()
                    - self.clusters[ca].radius
                    - self.clusters[cb].radius
            };
            let gap =
                |r: &Record, i: usize, j: usize| dist2(r.centres[i], r.centres[j]).sqrt() - self.sr[i] - self.sr[j];
            for ca in ga.clusters.0..ga.clusters.1 {
                for cb in gb.clusters.0..gb.clusters.1 {
                    let far = if distal == b { &self.clusters[cb] } else { &self.clusters[ca] };
                    let most = (far.start..far.end).map(|k| t.sphere[lo][k]).fold(0.0, greater);
                    if cluster_gap(r0, ca, cb) + cluster_gap(r1, ca, cb) > most {
                        continue;
                    }
                    let (ka, kb) = (&self.clusters[ca], &self.clusters[cb]);
                    for i in ka.start..ka.end {
                        for j in kb.start..kb.end {
                            let d = t.sphere[lo][if distal == b { j } else { i }];
                            if gap(r0, i, j) + gap(r1, i, j) <= d {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AlignedBox, Obstacle};
    use flashplan_robot::{EndEffector, LimitProfile};
    use rand_chacha::rand_core::{Rng, SeedableRng};

    /// The robot with `end_effector` in an empty scene, and the travel tables and two records
    /// the bound tests fill.
    fn free_space(end_effector: EndEffector) -> (RobotModel, CollisionChecker, Travel, (Record, Record)) {
        in_scene(end_effector, Scene::with_obstacles(vec![], vec![], f64::NEG_INFINITY).unwrap())
    }

    fn in_scene(end_effector: EndEffector, scene: Scene) -> (RobotModel, CollisionChecker, Travel, (Record, Record)) {
        let robot = RobotModel::panda(end_effector, LimitProfile::Paper).unwrap();
        let checker = CollisionChecker::new(&robot, &scene).unwrap();
        let t = Travel { group: [[0.0; MAX_GROUPS]; DOF], sphere: [[0.0; MAX_SPHERES]; DOF], spheres_done: 0 };
        (robot, checker, t, (Record::empty(), Record::empty()))
    }

    /// A random straight segment a -> b (each joint moving up to `longest` rad, within the
    /// limits) and an interval [s0, s0 + h] of it: by `case`, the whole segment or ever shorter
    /// ones (h = 1, 0.5, 0.1, 0.02).
    fn random_interval(
        u: &mut impl FnMut(f64, f64) -> f64,
        robot: &RobotModel,
        longest: f64,
        case: usize,
    ) -> (JointVector, JointVector, f64, f64) {
        let a: JointVector = std::array::from_fn(|j| u(robot.joints[j].lower, robot.joints[j].upper));
        let step = u(0.05, longest);
        let b = std::array::from_fn(|j| (a[j] + u(-step, step)).clamp(robot.joints[j].lower, robot.joints[j].upper));
        let h = [1.0, 0.5, 0.1, 0.02][case % 4];
        (a, b, u(0.0, 1.0 - h), h)
    }

    #[test]
    fn no_sphere_comes_nearer_an_obstacle_than_the_directional_bound_allows() {
        // A box, a tilted cylinder, a tilted capsule and the floor around the arm; on random
        // segments and sub-intervals, each sphere's and each link's lower bound on its
        // clearance to each obstacle (from the two ends' supporting planes) against the
        // clearances along the interval.
        let tilt = [0.382_683_4, 0.0, 0.0, 0.923_879_5];
        let scene = Scene::with_obstacles(
            vec![AlignedBox { center: [0.45, 0.0, 0.35], size: [0.2, 0.3, 0.2] }],
            vec![
                Obstacle::Cylinder { center: [0.0, 0.45, 0.5], radius: 0.08, length: 0.4, quaternion_xyzw: tilt },
                Obstacle::Capsule { center: [-0.35, -0.3, 0.6], radius: 0.05, length: 0.3, quaternion_xyzw: tilt },
            ],
            0.0,
        )
        .unwrap();
        let (robot, checker, _, (mut r0, mut r1)) = in_scene(EndEffector::Catcher, scene);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64);
        let (mut poses, mut pairs) = (FramePoses::default(), Vec::new());
        let slots = checker.obstacle_slots();
        let (mut tested, mut near) = (0, 0);
        for case in 0..400 {
            let (a, b, s0, h) = random_interval(&mut u, &robot, 1.5, case);
            let (segment, s1) = (Segment { a: &a, b: &b }, s0 + h);
            if !checker.record(&segment.at(s0), &mut r0, &mut pairs)
                || !checker.record(&segment.at(s1), &mut r1, &mut pairs)
            {
                continue;
            }
            let dq = segment.velocity(s0, s1).unwrap();
            checker.twist(&mut r0, &dq);
            checker.twist(&mut r1, &dq);
            // Each sphere's clearance to each obstacle along the interval.
            let steps = 200;
            let along: Vec<Vec<f64>> = (0..=steps)
                .map(|i| {
                    forward_kinematics(&robot, &segment.at(s0 + h * i as f64 / steps as f64), &mut poses);
                    let mut row = vec![f64::INFINITY; checker.sr.len() * slots];
                    for group in &checker.groups {
                        for k in group.start..group.end {
                            let p = transform(&poses, group.frame, [checker.sx[k], checker.sy[k], checker.sz[k]]);
                            for slot in 0..slots {
                                row[k * slots + slot] =
                                    checker.slot_clearance(group.check_floor, p, checker.sr[k], slot);
                            }
                        }
                    }
                    row
                })
                .collect();
            for (g, group) in checker.groups.iter().enumerate() {
                let f = group.frame;
                let bend = h * h * checker.second_order(g, &CollisionChecker::second_order_weights(&dq));
                checker.centre_group(&mut r0, g);
                checker.centre_group(&mut r1, g);
                // The link's bound (None) covers all of its spheres, a sphere's only itself.
                let bounds = std::iter::once(None).chain((group.start..group.end).map(Some));
                for k in bounds {
                    let (p0, p1, spread, spheres) = match k {
                        Some(k) => (r0.centres[k], r1.centres[k], 0.0, k..k + 1),
                        None => (
                            r0.group_centres[g],
                            r1.group_centres[g],
                            checker.reach.centre_spread[g],
                            group.start..group.end,
                        ),
                    };
                    for slot in 0..slots {
                        let clearance = |r: &Record, p| match k {
                            Some(k) => checker.slot_clearance(group.check_floor, p, checker.sr[k], slot),
                            None => r.group_rows[g * slots + slot],
                        };
                        let (c0, c1) = (clearance(&r0, p0), clearance(&r1, p1));
                        if !(c0.is_finite() && c1.is_finite() && c0 > 0.0 && c1 > 0.0) {
                            continue;
                        }
                        let a0 = checker.approach(&r0, f, p0, slot, spread).unwrap()[0];
                        let a1 = checker.approach(&r1, f, p1, slot, spread).unwrap()[1];
                        tested += 1;
                        for (i, row) in along.iter().enumerate() {
                            let tau = i as f64 / steps as f64;
                            let bound = greater(
                                c0 - h * a0 * tau - 0.5 * bend * tau * tau,
                                c1 - h * a1 * (1.0 - tau) - 0.5 * bend * (1.0 - tau) * (1.0 - tau),
                            );
                            let least = spheres.clone().map(|k| row[k * slots + slot]).fold(f64::INFINITY, lesser);
                            assert!(
                                least >= bound - 1e-9,
                                "case {case}, group {g}, sphere {k:?}, obstacle {slot}: clearance {least} at {tau}, bound {bound}"
                            );
                            near += (bound > 0.0 && bound > 0.5 * least) as usize;
                        }
                    }
                }
            }
        }
        assert!(tested > 1000 && near > 1000, "{tested} bounds tested, {near} samples within 2x of the bound");
    }

    /// The Taylor bound against the spheres' sampled world paths: over random straight
    /// segments and sub-intervals of them (as the bisection makes), every sphere centre's path
    /// length (sampled at 400 points) stays within the bound from the sub-interval's end
    /// records, for the group's bound (centre speed plus spread) and the sphere's own; and the
    /// bound is well below the travel table on short intervals, where most records are.
    #[test]
    fn no_sphere_moves_farther_than_the_taylor_bound_allows() {
        let (robot, checker, mut t, (mut r0, mut r1)) = free_space(EndEffector::Catcher);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64);
        let mut poses = FramePoses::default();
        let (mut ratios, mut pairs) = (Vec::new(), Vec::new());
        for case in 0..60 {
            let (a, b, s0, h) = random_interval(&mut u, &robot, 2.0, case);
            let (segment, s1) = (Segment { a: &a, b: &b }, s0 + h);
            checker.record(&segment.at(s0), &mut r0, &mut pairs);
            checker.record(&segment.at(s1), &mut r1, &mut pairs);
            let dq = segment.velocity(s0, s1).unwrap();
            let v = segment.variation(s0, s1);
            checker.group_travel(&r0, &r1, &v, &mut t);
            checker.twist(&mut r0, &dq);
            checker.twist(&mut r1, &dq);
            let mut length = vec![0.0f64; checker.sr.len()];
            let mut last: Option<Vec<[f64; 3]>> = None;
            for i in 0..=400 {
                forward_kinematics(&robot, &segment.at(s0 + h * i as f64 / 400.0), &mut poses);
                let now: Vec<[f64; 3]> = checker
                    .groups
                    .iter()
                    .flat_map(|g| {
                        (g.start..g.end)
                            .map(|k| transform(&poses, g.frame, [checker.sx[k], checker.sy[k], checker.sz[k]]))
                    })
                    .collect();
                if let Some(prev) = &last {
                    for k in 0..now.len() {
                        length[k] += dist2(now[k], prev[k]).sqrt();
                    }
                }
                last = Some(now);
            }
            for (g, group) in checker.groups.iter().enumerate() {
                let f = group.frame;
                let b2 = h * h * checker.second_order(g, &CollisionChecker::second_order_weights(&dq));
                let spread = checker.reach.centre_spread[g];
                let group_speed =
                    |r: &Record| CollisionChecker::speed(r, f, r.group_centres[g]) + norm(r.twist_w[f]) * spread;
                let group_bound = taylor_length(h * group_speed(&r0), h * group_speed(&r1), b2);
                checker.sphere_travel(&r0, &r1, &v, g, &mut t);
                for k in group.start..group.end {
                    checker.centre_group(&mut r0, g);
                    checker.centre_group(&mut r1, g);
                    let (a0, a1) = (
                        h * CollisionChecker::speed(&r0, f, r0.centres[k]),
                        h * CollisionChecker::speed(&r1, f, r1.centres[k]),
                    );
                    let bound = taylor_length(a0, a1, b2);
                    let m = length[k];
                    assert!(m <= bound, "case {case}: sphere {k} moved {m}, Taylor bound {bound}");
                    assert!(
                        m <= group_bound,
                        "case {case}: sphere {k} moved {m}, its link's Taylor bound {group_bound}"
                    );
                    if h <= 0.1 && m > 1e-6 {
                        ratios.push(bound / t.sphere[0][k]);
                    }
                }
            }
        }
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        assert!(median < 0.7, "the Taylor bound is {median} of the travel table at the median on short intervals");
    }

    /// The travel tables against the spheres' sampled paths: over random straight segments,
    /// the length of every sphere centre's path relative to every frame below it (sampled
    /// at 2,000 points) stays within the sphere's and its group's bound.
    #[test]
    fn no_sphere_moves_farther_than_the_travel_tables_allow() {
        let (robot, checker, mut t, (mut r0, mut r1)) = free_space(EndEffector::Hand);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64);
        let mut poses = FramePoses::default();
        let mut tight = 0usize;
        for _ in 0..40 {
            let a: JointVector = std::array::from_fn(|j| u(robot.joints[j].lower, robot.joints[j].upper));
            let step = u(0.05, 1.5);
            let b: JointVector =
                std::array::from_fn(|j| (a[j] + u(-step, step)).clamp(robot.joints[j].lower, robot.joints[j].upper));
            // The records' bounds only; validity does not matter for the tables.
            let mut pairs = Vec::new();
            checker.record(&a, &mut r0, &mut pairs);
            checker.record(&b, &mut r1, &mut pairs);
            let v: JointVector = std::array::from_fn(|j| (b[j] - a[j]).abs());
            checker.group_travel(&r0, &r1, &v, &mut t);
            let mut moved = vec![[0.0f64; DOF]; checker.sr.len()];
            let mut last: Option<Vec<[[f64; 3]; DOF]>> = None;
            for s in 0..=2000 {
                let q: JointVector = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * s as f64 / 2000.0);
                forward_kinematics(&robot, &q, &mut poses);
                // Every sphere centre in every frame lo's coordinates.
                let now: Vec<[[f64; 3]; DOF]> = (0..checker.sr.len())
                    .map(|k| {
                        let g = checker.groups.iter().position(|g| (g.start..g.end).contains(&k)).unwrap();
                        let w =
                            transform(&poses, checker.groups[g].frame, [checker.sx[k], checker.sy[k], checker.sz[k]]);
                        std::array::from_fn(|lo| {
                            let d = nalgebra::Vector3::from(w) - poses.positions[lo];
                            let l = poses.rotations[lo].transpose() * d;
                            [l.x, l.y, l.z]
                        })
                    })
                    .collect();
                if let Some(prev) = &last {
                    for k in 0..now.len() {
                        for lo in 0..DOF {
                            moved[k][lo] += dist2(now[k][lo], prev[k][lo]).sqrt();
                        }
                    }
                }
                last = Some(now);
            }
            for (g, group) in checker.groups.iter().enumerate() {
                checker.sphere_travel(&r0, &r1, &v, g, &mut t);
                for k in group.start..group.end {
                    for lo in 0..group.frame.min(DOF) {
                        let (m, bound) = (moved[k][lo], t.sphere[lo][k]);
                        assert!(m <= bound + 1e-9, "sphere {k} relative to frame {lo}: moved {m}, bound {bound}");
                        assert!(bound <= t.group[lo][g] + 1e-12, "sphere {k}'s bound above its group's");
                        tight += (bound < 2.0 * m) as usize;
                    }
                }
            }
        }
        // The bound is not vacuous: within 2x of the sampled travel for a good share.
        assert!(tight > 3000, "only {tight} sphere bounds within 2x of the travel");
    }
}
