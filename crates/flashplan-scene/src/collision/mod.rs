//! Sphere-based collision checking in the style of VAMP: robot spheres as structure of arrays,
//! one bounding sphere per link as a cheap pre-filter, early exit on the first contact.
//!
//! A configuration is valid iff it is within the joint limits, no robot sphere intersects a
//! box or the floor, and no self-collision pair intersects (SPEC 2). As in VAMP, contacts are
//! strict: touching (distance == radius) is not a collision. The fixed base link is mounted on
//! the floor and is not tested against it.
// Index loops over parallel structure-of-arrays slices are the point of this module.
#![allow(clippy::needless_range_loop)]

use flashplan_robot::kinematics::{forward_kinematics, FramePoses};
use std::mem::MaybeUninit;

use flashplan_robot::{JointVector, RobotModel};
use thiserror::Error;

use crate::scene::Scene;

mod certified;
mod configuration;
mod contacts;
mod motion;
mod penetration;
mod wide;
pub use certified::CertifiedPath;
pub use motion::SCREEN_COARSENESS;
use wide::WideTables;
pub use wide::LANES;

/// Joint-space resolution of motion checks (max-norm, rad). SPEC 2 asks for at most 0.02.
pub const DEFAULT_MOTION_RESOLUTION: f64 = 0.02;
/// Upper bound on robot spheres, so world positions live on the stack.
pub const MAX_SPHERES: usize = 64;
const MAX_GROUPS: usize = 16;
const MAX_CLUSTERS: usize = 32;
/// Spheres per cluster: the second level of bounding spheres, between link and sphere.
const CLUSTER_SIZE: usize = 4;

#[derive(Debug, Error, PartialEq)]
/// Why a checker cannot be built for a robot model or a setting is rejected.
pub enum CollisionError {
    #[error("the robot model has {0} collision spheres; at most {MAX_SPHERES} are supported")]
    /// More spheres than the packed layout holds.
    TooManySpheres(usize),
    #[error("the robot model has {0} collision groups; at most {MAX_GROUPS} are supported")]
    /// More collision groups than the self-collision masks hold.
    TooManyGroups(usize),
    #[error("motion resolution must be finite and > 0, got {0}")]
    /// A motion-check resolution that is not finite and positive.
    InvalidResolution(f64),
    /// A query file's joint limits that the robot cannot take (the robot's error, as text).
    #[error("the query file's joint limits: {0}")]
    Limits(String),
}

#[derive(Debug, Clone, Copy)]
struct Cluster {
    start: usize,
    end: usize,
    center: [f64; 3],
    radius: f64,
}

#[derive(Debug, Clone, Copy)]
struct Group {
    frame: usize,
    start: usize,
    end: usize,
    clusters: (usize, usize),
    /// Bounding sphere in the frame.
    bound_center: [f64; 3],
    bound_radius: f64,
    /// False for the base, which stands on the floor.
    check_floor: bool,
}

/// What a robot sphere touches.
#[derive(Debug, Clone, PartialEq)]
pub enum ContactKind {
    /// The configuration is outside joint `joint`'s limits.
    JointLimit {
        /// The joint (0-based).
        joint: usize,
    },
    /// The floor.
    Floor,
    /// Box `index` of the scene.
    Box {
        /// The box's index in the scene.
        index: usize,
    },
    /// Obstacle `index` of the scene's `obstacles`.
    Obstacle {
        /// The obstacle's index in the scene.
        index: usize,
    },
    /// Another link of the robot (its collision group's name).
    SelfCollision {
        /// The other link's collision group.
        other: String,
    },
}

/// One contact found by [`CollisionChecker::contacts`].
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// The robot link (collision group) involved; empty for joint limits.
    pub link: String,
    /// What the link touches.
    pub kind: ContactKind,
    /// Penetration depth (m), > 0.
    pub depth: f64,
}

/// Validity checker for one robot in one scene. Cheap to clone; `&self` methods are thread-safe.
#[derive(Debug, Clone)]
pub struct CollisionChecker {
    robot: RobotModel,
    sx: Vec<f64>,
    sy: Vec<f64>,
    sz: Vec<f64>,
    sr: Vec<f64>,
    groups: Vec<Group>,
    clusters: Vec<Cluster>,
    group_names: Vec<String>,
    /// Groups in the order the environment test visits them (end effector first: it moves most).
    env_order: Vec<usize>,
    /// Every self-collision pair (contacts, clearance, penetration measure them all).
    self_pairs: Vec<(usize, usize)>,
    /// The pairs the verdicts test: `self_pairs` less those the robot model proved never touch
    /// within the position limits (`RobotModel::separated_self_pairs`; the Panda's link 5 and
    /// link 7, whose bounds overlap everywhere: ~18 % of a batch check).
    verdict_pairs: Vec<(usize, usize)>,
    box_min: [Vec<f64>; 3],
    box_max: [Vec<f64>; 3],
    floor_z: f64,
    resolution: f64,
    /// Motions are certified in continuous time instead of sampled at `resolution`.
    certified_motions: bool,
    /// The scene's boxes as given (the learned planner encodes them).
    boxes: Vec<crate::scene::AlignedBox>,
    /// The other obstacles as given, and prepared for distance queries.
    obstacles: Vec<crate::obstacle::Obstacle>,
    cores: Vec<crate::obstacle::Core>,
    /// The same tables in f32 for the batch check.
    wide: WideTables,
    /// How far each sphere can move per radian of each joint (the certified check).
    reach: certified::Reach,
}

/// World positions of cluster centres (filled per group) and robot spheres (filled per
/// cluster), computed on demand so a configuration far from everything transforms few spheres.
type SphereCache = Cache<f64>;

/// World positions of cluster centres and robot spheres, one `T` per coordinate (`f64` for one
/// configuration, `[f32; LANES]` for a batch). Left uninitialized: a check runs ~10^5 times per
/// planning second, and zeroing the 2-5 KB cost several percent of it; an entry is only read
/// after it was written (the `fill_*` functions test and set the `*_done` bits first), which
/// the readers assert in debug builds.
struct Cache<T: Copy> {
    x: [MaybeUninit<T>; MAX_SPHERES],
    y: [MaybeUninit<T>; MAX_SPHERES],
    z: [MaybeUninit<T>; MAX_SPHERES],
    cluster: [MaybeUninit<[T; 3]>; MAX_CLUSTERS],
    groups_done: u64,
    clusters_done: u64,
    /// Which cluster centres and which spheres were written (checked in debug builds only).
    #[cfg(debug_assertions)]
    written: (u64, u64),
}

impl<T: Copy> Cache<T> {
    #[inline(always)]
    fn new() -> Self {
        let mut cache = MaybeUninit::<Self>::uninit();
        let c = cache.as_mut_ptr();
        // SAFETY: only the bit fields are written (through raw places); the position arrays are
        // `MaybeUninit` and may stay uninitialized, so the whole is initialized after. Built this
        // way because LLVM merged the arrays' undefined bytes into one 3 KB memset with the bits.
        // A field added to `Cache` that is not `MaybeUninit` must be written here too.
        unsafe {
            std::ptr::addr_of_mut!((*c).groups_done).write(0);
            std::ptr::addr_of_mut!((*c).clusters_done).write(0);
            #[cfg(debug_assertions)]
            std::ptr::addr_of_mut!((*c).written).write((0, 0));
            cache.assume_init()
        }
    }

    /// Marks group `g`'s cluster centres as being filled; false if they already were.
    #[inline(always)]
    fn claim_group(&mut self, g: usize) -> bool {
        let fresh = self.groups_done & (1 << g) == 0;
        self.groups_done |= 1 << g;
        fresh
    }

    /// Marks cluster `c`'s spheres as being filled; false if they already were.
    #[inline(always)]
    fn claim_cluster(&mut self, c: usize) -> bool {
        let fresh = self.clusters_done & (1 << c) == 0;
        self.clusters_done |= 1 << c;
        fresh
    }

    #[inline(always)]
    fn set_cluster(&mut self, c: usize, centre: [T; 3]) {
        self.cluster[c].write(centre);
        #[cfg(debug_assertions)]
        {
            self.written.0 |= 1 << c;
        }
    }

    #[inline(always)]
    fn set_sphere(&mut self, k: usize, [x, y, z]: [T; 3]) {
        self.x[k].write(x);
        self.y[k].write(y);
        self.z[k].write(z);
        #[cfg(debug_assertions)]
        {
            self.written.1 |= 1 << k;
        }
    }

    /// Cluster `c`'s centre (its group filled).
    #[inline(always)]
    fn cluster(&self, c: usize) -> [T; 3] {
        #[cfg(debug_assertions)]
        assert!(self.written.0 & (1 << c) != 0, "cluster {c} read before it was filled");
        // SAFETY: written by `set_cluster` before any read (asserted in debug builds).
        unsafe { self.cluster[c].assume_init() }
    }

    /// Sphere `k`'s centre (its cluster filled).
    #[inline(always)]
    fn sphere(&self, k: usize) -> [T; 3] {
        #[cfg(debug_assertions)]
        assert!(self.written.1 & (1 << k) != 0, "sphere {k} read before it was filled");
        // SAFETY: written by `set_sphere` before any read (asserted in debug builds).
        unsafe { [self.x[k].assume_init(), self.y[k].assume_init(), self.z[k].assume_init()] }
    }
}

/// Bounding sphere (centre, radius) of spheres `range` of the SoA arrays.
fn bounding_sphere(x: &[f64], y: &[f64], z: &[f64], r: &[f64], range: std::ops::Range<usize>) -> ([f64; 3], f64) {
    let count = range.len() as f64;
    let mean = |v: &[f64]| v[range.clone()].iter().sum::<f64>() / count;
    let center = [mean(x), mean(y), mean(z)];
    let radius = range.map(|k| dist2([x[k], y[k], z[k]], center).sqrt() + r[k]).fold(0.0, f64::max);
    (center, radius)
}

impl CollisionChecker {
    /// Builds the checker for `robot` in `scene` (the scene is assumed validated, see [`Scene::new`]).
    pub fn new(robot: &RobotModel, scene: &Scene) -> Result<CollisionChecker, CollisionError> {
        let n = robot.spheres.len();
        if n > MAX_SPHERES {
            return Err(CollisionError::TooManySpheres(n));
        }
        if robot.collision_groups.len() > MAX_GROUPS {
            return Err(CollisionError::TooManyGroups(robot.collision_groups.len()));
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&k| robot.spheres[k].group);
        // Within a link, sort along its longest extent so that consecutive spheres form compact
        // clusters.
        let mut begin = 0;
        while begin < n {
            let g = robot.spheres[order[begin]].group;
            let end = (begin..n).find(|&k| robot.spheres[order[k]].group != g).unwrap_or(n);
            let extent = |axis: usize| {
                let v = order[begin..end].iter().map(|&k| robot.spheres[k].center[axis]);
                v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
            };
            let axis = (0..3).max_by(|&a, &b| extent(a).total_cmp(&extent(b))).unwrap_or(0);
            order[begin..end].sort_by(|&a, &b| robot.spheres[a].center[axis].total_cmp(&robot.spheres[b].center[axis]));
            begin = end;
        }
        if n.div_ceil(CLUSTER_SIZE) + robot.collision_groups.len() > MAX_CLUSTERS {
            return Err(CollisionError::TooManySpheres(n));
        }
        let mut c = CollisionChecker {
            robot: robot.clone(),
            sx: order.iter().map(|&k| robot.spheres[k].center.x).collect(),
            sy: order.iter().map(|&k| robot.spheres[k].center.y).collect(),
            sz: order.iter().map(|&k| robot.spheres[k].center.z).collect(),
            sr: order.iter().map(|&k| robot.spheres[k].radius).collect(),
            groups: Vec::new(),
            clusters: Vec::new(),
            group_names: Vec::new(),
            env_order: Vec::new(),
            self_pairs: Vec::new(),
            verdict_pairs: Vec::new(),
            box_min: Default::default(),
            box_max: Default::default(),
            floor_z: scene.floor_z,
            boxes: Vec::new(),
            obstacles: Vec::new(),
            cores: Vec::new(),
            resolution: DEFAULT_MOTION_RESOLUTION,
            certified_motions: false,
            wide: WideTables::default(),
            reach: certified::Reach::default(),
        };
        // Group index in the model -> index in `groups` (only groups that own spheres exist).
        let mut group_index = vec![usize::MAX; robot.collision_groups.len()];
        let mut start = 0;
        while start < n {
            let g = robot.spheres[order[start]].group;
            let mut end = start;
            while end < n && robot.spheres[order[end]].group == g {
                end += 1;
            }
            let (center, radius) = bounding_sphere(&c.sx, &c.sy, &c.sz, &c.sr, start..end);
            let first_cluster = c.clusters.len();
            for cs in (start..end).step_by(CLUSTER_SIZE) {
                let ce = (cs + CLUSTER_SIZE).min(end);
                let (cc, cr) = bounding_sphere(&c.sx, &c.sy, &c.sz, &c.sr, cs..ce);
                c.clusters.push(Cluster { start: cs, end: ce, center: cc, radius: cr });
            }
            let frame = robot.spheres[order[start]].frame;
            group_index[g] = c.groups.len();
            c.group_names.push(robot.collision_groups[g].clone());
            c.groups.push(Group {
                frame,
                start,
                end,
                clusters: (first_cluster, c.clusters.len()),
                bound_center: center,
                bound_radius: radius,
                check_floor: frame != 0,
            });
            start = end;
        }
        c.env_order = (0..c.groups.len()).rev().collect();
        let groups_of = |&(a, b): &(usize, usize)| {
            let (ga, gb) = (group_index[a], group_index[b]);
            (ga != usize::MAX && gb != usize::MAX).then_some((ga, gb))
        };
        c.self_pairs = robot.self_collision_pairs.iter().filter_map(groups_of).collect();
        c.verdict_pairs = robot
            .self_collision_pairs
            .iter()
            .filter(|pair| !robot.separated_self_pairs.iter().any(|(separated, _)| separated == *pair))
            .filter_map(groups_of)
            .collect();
        c.wide = WideTables::new(&c);
        c.reach = certified::Reach::new(robot, &c.groups, (&c.sx, &c.sy, &c.sz));
        c.set_scene(scene);
        Ok(c)
    }

    /// A checker for the queries of `file`: `robot` with the file's joint limits
    /// ([`crate::QueryFile::robot_for`]) and the file's floor; each query's scene is then set
    /// with [`Self::set_scene`].
    pub fn for_file(robot: &RobotModel, file: &crate::QueryFile) -> Result<CollisionChecker, CollisionError> {
        let robot = file.robot_for(robot).map_err(|e| CollisionError::Limits(e.to_string()))?;
        CollisionChecker::new(&robot, &Scene::empty(file.floor_z))
    }

    /// Replaces the obstacles (keeps the robot tables).
    /// Reuses the tables' buffers: row labels and catch episodes set a scene per query.
    pub fn set_scene(&mut self, scene: &Scene) {
        for axis in 0..3 {
            self.box_min[axis].clear();
            self.box_min[axis].extend(scene.boxes.iter().map(|b| b.min()[axis]));
            self.box_max[axis].clear();
            self.box_max[axis].extend(scene.boxes.iter().map(|b| b.max()[axis]));
        }
        self.floor_z = scene.floor_z;
        self.boxes.clone_from(&scene.boxes);
        self.obstacles.clone_from(&scene.obstacles);
        self.cores.clear();
        self.cores.extend(scene.obstacles.iter().map(|o| o.core()));
        self.wide.set_obstacles(&self.box_min, &self.box_max, self.floor_z, &self.cores);
    }

    /// The axis-aligned boxes of the current scene.
    pub fn boxes(&self) -> &[crate::scene::AlignedBox] {
        &self.boxes
    }

    /// The other obstacles of the current scene (rotated boxes, cylinders, capsules, spheres).
    pub fn obstacles(&self) -> &[crate::obstacle::Obstacle] {
        &self.obstacles
    }

    /// The other obstacles prepared for distance queries, one per [`Self::obstacles`] entry.
    pub fn cores(&self) -> &[crate::obstacle::Core] {
        &self.cores
    }

    /// Sets the motion-check resolution (max-norm, rad).
    pub fn with_resolution(mut self, resolution: f64) -> Result<Self, CollisionError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(CollisionError::InvalidResolution(resolution));
        }
        self.resolution = resolution;
        Ok(self)
    }

    /// Makes every motion check (`is_motion_valid`, `is_interior_valid`, `is_extension_valid`
    /// and the path checks built on them) certify the segment collision-free in continuous
    /// time ([`Self::is_motion_certified`]) instead of sampling it at the resolution: the
    /// motion validator of every planner that plans with this checker, at about twice the
    /// sampled check's cost (docs/BENCHMARKS.md). Off by default.
    pub fn set_certified_motions(&mut self, on: bool) {
        self.certified_motions = on;
    }

    /// Whether motions are certified (see [`Self::set_certified_motions`]).
    pub fn certified_motions(&self) -> bool {
        self.certified_motions
    }

    /// The largest joint step (max-norm, rad) between two checked configurations of a motion.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The robot model the checker was built for.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// Height of the floor's top face (m; [`crate::NO_FLOOR`] without a floor).
    pub fn floor_z(&self) -> f64 {
        self.floor_z
    }

    /// Robot collision spheres the checker tests.
    pub fn sphere_count(&self) -> usize {
        self.sr.len()
    }
}

#[inline(always)]
fn transform(poses: &FramePoses, frame: usize, p: [f64; 3]) -> [f64; 3] {
    let r = &poses.rotations[frame];
    let t = &poses.positions[frame];
    std::array::from_fn(|i| r[(i, 0)] * p[0] + r[(i, 1)] * p[1] + r[(i, 2)] * p[2] + t[i])
}

/// The smaller of two numbers that are not NaN: one `minsd`/`minps`, where `f64::min`'s NaN
/// handling adds a compare and a blend (~9 % of a certification in its travel loops). The
/// checks' inputs are finite: configurations are checked finite first.
#[inline(always)]
fn lesser<T: PartialOrd>(a: T, b: T) -> T {
    if a < b {
        a
    } else {
        b
    }
}

/// The larger of two numbers that are not NaN ([`lesser`]).
#[inline(always)]
fn greater<T: PartialOrd>(a: T, b: T) -> T {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate_queries, RandomBoxesV1};
    use flashplan_robot::{EndEffector, LimitProfile};

    /// The penetration cost summed over every sphere, obstacle and self-collision pair, no
    /// broad phase: what [`CollisionChecker::penetration`] must equal.
    fn exhaustive_cost(c: &CollisionChecker, q: &JointVector, margin: f64) -> f64 {
        let world = c.world_spheres(q);
        let mut cost = 0.0;
        let mut add = |excess: f64| cost += if excess > 0.0 { excess * excess } else { 0.0 };
        for group in &c.groups {
            for k in group.start..group.end {
                let p = [world[k].0, world[k].1, world[k].2];
                if group.check_floor {
                    add(margin - (p[2] - c.sr[k] - c.floor_z));
                }
                for b in 0..c.box_min[0].len() {
                    add(margin - (c.box_signed_distance(b, p).0 - c.sr[k]));
                }
            }
        }
        for &(ga, gb) in &c.self_pairs {
            for i in c.groups[ga].start..c.groups[ga].end {
                for j in c.groups[gb].start..c.groups[gb].end {
                    let (a, b) = (world[i], world[j]);
                    let norm = dist2([a.0, a.1, a.2], [b.0, b.1, b.2]).sqrt();
                    if norm > 0.0 {
                        add(margin - (norm - c.sr[i] - c.sr[j]));
                    }
                }
            }
        }
        cost
    }

    #[test]
    fn the_broad_phase_keeps_every_penetration_term() {
        let m = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let queries = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 40, 3, &|| {}).unwrap();
        let (mut touching, mut clear) = (0, 0);
        for (n, query) in queries.queries.iter().enumerate() {
            let c = CollisionChecker::new(&m, &query.scene(m.default_floor_z)).unwrap();
            // Configurations along the straight line (through the boxes where it is blocked).
            for step in 0..=10 {
                let t = step as f64 / 10.0;
                let q: JointVector = std::array::from_fn(|j| query.q_init[j] + t * (query.q_goal[j] - query.q_init[j]));
                for margin in [0.0, 0.02, 0.1, 0.3] {
                    let (cost, _) = c.penetration(&q, margin);
                    let expected = exhaustive_cost(&c, &q, margin);
                    assert!(
                        (cost - expected).abs() <= 1e-12 * expected.max(1e-12),
                        "query {n}, step {step}, margin {margin}: {cost} vs {expected}"
                    );
                    if expected > 0.0 {
                        touching += 1;
                    } else {
                        clear += 1;
                    }
                }
            }
        }
        // Both kinds occur, so a broad phase that skipped too much (or too little) would show.
        assert!(touching > 200 && clear > 200, "{touching} touching, {clear} clear");
    }

    /// The verdicts skip the pairs the robot model proved apart within the limits: within them
    /// no verdict changes (random configurations, every pair tested against the verdict
    /// pairs), and outside them, where such a pair can touch, `is_collision_free` still sees it.
    #[test]
    fn pairs_proved_apart_are_skipped_only_within_the_limits() {
        use rand_chacha::rand_core::{Rng, SeedableRng};
        let m = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let c = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
        assert_eq!(c.verdict_pairs.len() + m.separated_self_pairs.len(), c.self_pairs.len());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let mut poses = FramePoses::default();
        let mut self_colliding = 0;
        for _ in 0..20_000 {
            let q: JointVector = std::array::from_fn(|j| uniform(m.joints[j].lower, m.joints[j].upper));
            forward_kinematics(&m, &q, &mut poses);
            let all = c.is_collision_free(&poses);
            assert_eq!(c.collision_free_with(&poses, &c.verdict_pairs), all, "{q:?}");
            assert_eq!(c.is_valid(&q), all);
            self_colliding += !all as usize;
        }
        assert!(self_colliding > 100, "only {self_colliding} self-colliding configurations");
        // Joint 6 beyond its lower limit folds link 7 back onto link 5.
        let link = |name: &str| m.collision_groups.iter().position(|g| g == name).unwrap();
        let pair = (link("panda_link5"), link("panda_link7"));
        assert_eq!(m.separated_self_pairs[0].0, pair);
        let touching = (0..200).find_map(|i| {
            let mut q = m.ready_configuration;
            q[5] = -3.0 + 2.9 * i as f64 / 200.0;
            forward_kinematics(&m, &q, &mut poses);
            (!c.is_collision_free(&poses) && c.collision_free_with(&poses, &c.verdict_pairs)).then_some(q)
        });
        assert!(touching.is_some(), "no configuration outside the limits where only the skipped pair touches");
    }
}
