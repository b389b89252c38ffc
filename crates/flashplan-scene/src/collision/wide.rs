//! The batch check: [`LANES`] configurations at once in f32, eight lanes per AVX2 register (as
//! VAMP checks), with the exact f64 check of [`CollisionChecker::is_collision_free`] deciding
//! the rare lanes that come within [`BAND`] of a contact, so the verdicts are the f64 check's.
//!
//! Why exact: f32 sphere centres are off by less than 1e-6 m (7 chained frames; tested below
//! against the f64 ones) and the f32 box bounds, floor and radii by less than 1e-7 m, so a
//! sphere whose f32 distance to an obstacle clears its radius by more than [`BAND`] = 1e-4 m
//! clears it in f64 too, and one that penetrates by more than [`BAND`] penetrates in f64 too.
//! Only a lane with a distance inside the band is re-checked in f64.
use std::mem::MaybeUninit;

use flashplan_robot::kinematics::{forward_kinematics, forward_kinematics_lanes_into, FramePoses, LanePosesOf};
use flashplan_robot::JointVector;

use super::{greater, Cache, CollisionChecker, MAX_GROUPS};

/// Configurations checked together by [`CollisionChecker::any_collision`].
pub const LANES: usize = 8;

/// Half-width (m) of the band around contact where the f32 verdict defers to the f64 check:
/// 100x the f32 sphere centres' error bound; thin enough that few lanes land in it.
const BAND: f64 = 1e-4;

type Lanes = [f32; LANES];
type LaneCache = Cache<Lanes>;
type WidePoses = LanePosesOf<f32, LANES>;

/// The checker's tables in f32. Sphere radii are stored as the two thresholds of the three-way
/// test: `r_hit` (a distance below radius - BAND is a contact in f64 too) and `r_near` (below
/// radius + BAND: possibly one); cluster bounds as the squared `near` threshold.
#[derive(Debug, Clone, Default)]
pub(super) struct WideTables {
    sx: Vec<f32>,
    sy: Vec<f32>,
    sz: Vec<f32>,
    /// Sphere radius - BAND (may be negative: then never a sure hit) and + BAND.
    r_hit: Vec<f32>,
    r_near: Vec<f32>,
    cluster_center: Vec<[f32; 3]>,
    cluster_near2: Vec<f32>,
    group_center: Vec<[f32; 3]>,
    group_radius: Vec<f32>,
    box_min: [Vec<f32>; 3],
    box_max: [Vec<f32>; 3],
    /// The other obstacles' cores ([`crate::obstacle::Core`]) in f32.
    cores: Vec<CoreF32>,
    floor_z: f32,
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

fn f32x3(p: [f64; 3]) -> [f32; 3] {
    p.map(|x| x as f32)
}

/// An obstacle's core in f32: rotations and centres are off by ~1e-7 m, far inside [`BAND`].
#[derive(Debug, Clone, Copy, Default)]
struct CoreF32 {
    center: [f32; 3],
    axes: [[f32; 3]; 3],
    half: [f32; 3],
    inflation: f32,
    cylinder: bool,
    /// The core's bounding-sphere radius about its centre: a point farther than this plus a
    /// reach from the centre is farther than the reach from the core (one distance instead of
    /// the rotated one; most link bounds are far from most obstacles).
    bound_radius: f32,
}

impl CoreF32 {
    fn of(c: &crate::obstacle::Core) -> CoreF32 {
        CoreF32 {
            center: f32x3(c.center),
            axes: c.axes.map(f32x3),
            half: f32x3(c.half),
            inflation: c.inflation as f32,
            cylinder: c.cylinder,
            bound_radius: (c.half.iter().map(|h| h * h).sum::<f64>().sqrt() + 1e-6) as f32,
        }
    }

    /// [`crate::obstacle::Core::distance_squared`] in f32 for every lane, the shape's branch
    /// taken once so that the lane loop is branch-free (and vectorizes as the box loop does).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn lanes_distance_squared(&self, x: &Lanes, y: &Lanes, z: &Lanes) -> Lanes {
        let mut out = [0.0; LANES];
        let [a0, a1, a2] = self.axes;
        let c = self.center;
        if self.cylinder {
            for l in 0..LANES {
                let d = [x[l] - c[0], y[l] - c[1], z[l] - c[2]];
                let (lx, ly, lz) = (dot3(a0, d), dot3(a1, d), dot3(a2, d));
                let dz = (lz.abs() - self.half[2]).max(0.0);
                let dr = ((lx * lx + ly * ly).sqrt() - self.half[0]).max(0.0);
                out[l] = dr * dr + dz * dz;
            }
        } else {
            for l in 0..LANES {
                let d = [x[l] - c[0], y[l] - c[1], z[l] - c[2]];
                let (lx, ly, lz) = (dot3(a0, d), dot3(a1, d), dot3(a2, d));
                let dx = (lx.abs() - self.half[0]).max(0.0);
                let dy = (ly.abs() - self.half[1]).max(0.0);
                let dz = (lz.abs() - self.half[2]).max(0.0);
                out[l] = dx * dx + dy * dy + dz * dz;
            }
        }
        out
    }
}

#[inline(always)]
fn dot3(a: [f32; 3], d: [f32; 3]) -> f32 {
    a[0] * d[0] + a[1] * d[1] + a[2] * d[2]
}

impl WideTables {
    pub(super) fn new(c: &CollisionChecker) -> WideTables {
        let near2 = |r: f64| ((r + BAND) * (r + BAND)) as f32;
        WideTables {
            sx: f32s(&c.sx),
            sy: f32s(&c.sy),
            sz: f32s(&c.sz),
            r_hit: c.sr.iter().map(|&r| (r - BAND) as f32).collect(),
            r_near: c.sr.iter().map(|&r| (r + BAND) as f32).collect(),
            cluster_center: c.clusters.iter().map(|k| f32x3(k.center)).collect(),
            cluster_near2: c.clusters.iter().map(|k| near2(k.radius)).collect(),
            group_center: c.groups.iter().map(|g| f32x3(g.bound_center)).collect(),
            group_radius: c.groups.iter().map(|g| g.bound_radius as f32).collect(),
            box_min: std::array::from_fn(|a| f32s(&c.box_min[a])),
            box_max: std::array::from_fn(|a| f32s(&c.box_max[a])),
            cores: c.cores.iter().map(CoreF32::of).collect(),
            floor_z: c.floor_z as f32,
        }
    }

    /// The obstacles of a new scene (the robot's tables stay).
    pub(super) fn set_obstacles(
        &mut self,
        box_min: &[Vec<f64>; 3],
        box_max: &[Vec<f64>; 3],
        floor_z: f64,
        cores: &[crate::obstacle::Core],
    ) {
        self.cores.clear();
        self.cores.extend(cores.iter().map(CoreF32::of));
        for axis in 0..3 {
            self.box_min[axis].clear();
            self.box_min[axis].extend(box_min[axis].iter().map(|&v| v as f32));
            self.box_max[axis].clear();
            self.box_max[axis].extend(box_max[axis].iter().map(|&v| v as f32));
        }
        self.floor_z = floor_z as f32;
    }

    #[inline(always)]
    fn box_distance_squared(&self, b: usize, x: f32, y: f32, z: f32) -> f32 {
        let d = |axis: usize, v: f32| greater(greater(self.box_min[axis][b] - v, v - self.box_max[axis][b]), 0.0);
        let (dx, dy, dz) = (d(0, x), d(1, y), d(2, z));
        dx * dx + dy * dy + dz * dz
    }
}

/// How a lane comparison becomes a bit mask (bit l for lane l). LLVM turns a loop over the
/// lanes into per-lane extracts (~20 instructions a mask, as costly as the distance test before
/// it), so the AVX2 build uses one compare and one movemask.
trait LaneMask: Copy {
    /// The lanes where `v[l] < threshold`.
    fn below(self, v: &Lanes, threshold: f32) -> u32;
}

/// Any CPU: a loop over the lanes.
#[derive(Clone, Copy)]
struct Portable;

impl LaneMask for Portable {
    #[inline(always)]
    fn below(self, v: &Lanes, threshold: f32) -> u32 {
        let mut mask = 0u32;
        for (l, x) in v.iter().enumerate() {
            mask |= ((*x < threshold) as u32) << l;
        }
        mask
    }
}

/// Proof that the CPU has AVX2: made only by [`Avx2::detect`].
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    fn detect() -> Option<Avx2> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Avx2(()))
    }
}

#[cfg(target_arch = "x86_64")]
impl LaneMask for Avx2 {
    #[inline(always)]
    fn below(self, v: &Lanes, threshold: f32) -> u32 {
        use std::arch::x86_64::{_mm256_cmp_ps, _mm256_loadu_ps, _mm256_movemask_ps, _mm256_set1_ps, _CMP_LT_OQ};
        const _: () = assert!(LANES == 8, "one AVX register of f32 lanes");
        // SAFETY: an `Avx2` exists only where the CPU has AVX2; `v` holds 8 f32.
        unsafe {
            let below = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_loadu_ps(v.as_ptr()), _mm256_set1_ps(threshold));
            _mm256_movemask_ps(below) as u32
        }
    }
}

/// The lanes where `value(l) < threshold`: the values as one lane array, then one mask.
macro_rules! lanes_below {
    ($mask:expr, |$l:ident| $value:expr, $threshold:expr) => {{
        let mut values = [0.0f32; LANES];
        for $l in 0..LANES {
            values[$l] = $value;
        }
        $mask.below(&values, $threshold)
    }};
}

/// Sure hit, or where f32 cannot tell: a three-way sphere test over the lanes.
#[inline(always)]
fn classify(m: impl LaneMask, d2: &Lanes, hit: f32, near: f32) -> (u32, u32) {
    let hit2 = if hit > 0.0 { hit * hit } else { -1.0 };
    (m.below(d2, hit2), m.below(d2, near * near))
}

// Plain index loops below, not `array::from_fn`: its closures were left as calls in the AVX2
// function, which then spilled every register around them.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn transform(poses: &WidePoses, frame: usize, p: [f32; 3]) -> [Lanes; 3] {
    let (r, t) = (&poses.r[frame], &poses.p[frame]);
    let mut out = [[0.0; LANES]; 3];
    for i in 0..3 {
        for l in 0..LANES {
            out[i][l] = r[3 * i][l] * p[0] + r[3 * i + 1][l] * p[1] + r[3 * i + 2][l] * p[2] + t[i][l];
        }
    }
    out
}

#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn dist2_lanes(a: &[Lanes; 3], b: &[Lanes; 3]) -> Lanes {
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        let (dx, dy, dz) = (a[0][l] - b[0][l], a[1][l] - b[1][l], a[2][l] - b[2][l]);
        out[l] = dx * dx + dy * dy + dz * dz;
    }
    out
}

impl CollisionChecker {
    /// True iff any of the configurations (finite, within limits: the self-collision pairs proved
    /// separated there are skipped) is in collision: the same
    /// verdict as [`Self::is_collision_free`] on each (f32 lanes, f64 where they cannot tell;
    /// see the module docs). Compiled for AVX2 when the CPU has it.
    pub fn any_collision(&self, qs: &[JointVector; LANES]) -> bool {
        self.collisions_until(qs, |found| found != 0) != 0
    }

    /// The lanes (bit l for `qs[l]`, finite and within limits) found in collision, searching
    /// until `done(found)` holds or every test ran: with a `done` that never holds, exactly the
    /// lanes [`Self::is_collision_free`] rejects. A caller that packs several questions in one
    /// batch (e.g. two 4-point paths) stops as soon as each has its answer.
    pub fn collisions_until(&self, qs: &[JointVector; LANES], done: impl Fn(u32) -> bool) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = Avx2::detect() {
            // SAFETY: the CPU supports AVX2 (an `Avx2` proves it).
            return unsafe { self.collisions_avx2(avx2, qs, done) };
        }
        self.collisions_wide(Portable, qs, done)
    }

    /// The kinematics and the sphere stage compiled for AVX2: one register per 8 lanes.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn collisions_avx2(&self, avx2: Avx2, qs: &[JointVector; LANES], done: impl Fn(u32) -> bool) -> u32 {
        self.collisions_wide(avx2, qs, done)
    }

    #[inline(always)]
    fn collisions_wide(&self, m: impl LaneMask, qs: &[JointVector; LANES], done: impl Fn(u32) -> bool) -> u32 {
        let mut poses = MaybeUninit::uninit();
        let poses = forward_kinematics_lanes_into::<f32, LANES>(&self.robot, qs, &mut poses);
        let (mut found, unsure) = self.wide_verdict(m, poses, &done);
        for l in 0..LANES {
            if done(found) {
                break;
            }
            if unsure & (1 << l) != 0 {
                let mut frames = FramePoses::default();
                forward_kinematics(&self.robot, &qs[l], &mut frames);
                if !self.collision_free_with(&frames, &self.verdict_pairs) {
                    found |= 1 << l;
                }
            }
        }
        found
    }

    /// The f32 sphere stage: link bounds, then cluster bounds, then spheres, against the floor,
    /// the boxes and the self-collision pairs, until `done(sure hits)`. Returns the lanes with a
    /// sure hit and the other lanes that came within [`BAND`] of a contact.
    #[inline(always)]
    fn wide_verdict(&self, m: impl LaneMask, poses: &WidePoses, done: &impl Fn(u32) -> bool) -> (u32, u32) {
        let w = &self.wide;
        let mut cache = LaneCache::new();
        let cache = &mut cache;
        let (mut found, mut unsure) = (0u32, 0u32);
        let mut bounds = [MaybeUninit::<[Lanes; 3]>::uninit(); MAX_GROUPS];
        for (g, group) in self.groups.iter().enumerate() {
            bounds[g].write(transform(poses, group.frame, w.group_center[g]));
        }
        // SAFETY: every group's bound was written just above.
        let bound = |g: usize| unsafe { bounds[g].assume_init_ref() };
        let floor = w.floor_z;
        let n_boxes = w.box_min[0].len();
        for &g in &self.env_order {
            let group = &self.groups[g];
            let [cx, cy, cz] = bound(g);
            let near = w.group_radius[g] + BAND as f32;
            if group.check_floor && lanes_below!(m, |l| cz[l] - near, floor) != 0 {
                self.fill_clusters_wide(poses, g, cache);
                for c in group.clusters.0..group.clusters.1 {
                    let cl = &self.clusters[c];
                    let cnear = cl.radius as f32 + BAND as f32;
                    if lanes_below!(m, |l| cache.cluster(c)[2][l] - cnear, floor) == 0 {
                        continue;
                    }
                    self.fill_spheres_wide(poses, g, c, cache);
                    for k in cl.start..cl.end {
                        let [_, _, z] = cache.sphere(k);
                        found |= lanes_below!(m, |l| z[l] - w.r_hit[k], floor);
                        if found != 0 && done(found) {
                            return (found, 0);
                        }
                        unsure |= lanes_below!(m, |l| z[l] - w.r_near[k], floor);
                    }
                }
            }
            let near2 = near * near;
            for b in 0..n_boxes {
                if lanes_below!(m, |l| w.box_distance_squared(b, cx[l], cy[l], cz[l]), near2) == 0 {
                    continue;
                }
                self.fill_clusters_wide(poses, g, cache);
                for c in group.clusters.0..group.clusters.1 {
                    let cl = &self.clusters[c];
                    let [x, y, z] = cache.cluster(c);
                    let cnear2 = w.cluster_near2[c];
                    if lanes_below!(m, |l| w.box_distance_squared(b, x[l], y[l], z[l]), cnear2) == 0 {
                        continue;
                    }
                    self.fill_spheres_wide(poses, g, c, cache);
                    for k in cl.start..cl.end {
                        let [x, y, z] = cache.sphere(k);
                        let mut d2 = [0.0; LANES];
                        for l in 0..LANES {
                            d2[l] = w.box_distance_squared(b, x[l], y[l], z[l]);
                        }
                        let (hit, near) = classify(m, &d2, w.r_hit[k], w.r_near[k]);
                        found |= hit;
                        if hit != 0 && done(found) {
                            return (found, 0);
                        }
                        unsure |= near;
                    }
                }
            }
        }
        // The other obstacles, in a loop of their own so that a scene of axis-aligned boxes
        // runs the loop above unchanged (one inside it cost ~6 % of a batch): the same
        // hierarchy, thresholds widened by the inflation.
        if !w.cores.is_empty() {
            for &g in &self.env_order {
                let group = &self.groups[g];
                let [cx, cy, cz] = bound(g);
                let near = w.group_radius[g] + BAND as f32;
                for core in &w.cores {
                    let reach = near + core.inflation;
                    let far = reach + core.bound_radius;
                    let c = core.center;
                    if lanes_below!(
                        m,
                        |l| (cx[l] - c[0]).powi(2) + (cy[l] - c[1]).powi(2) + (cz[l] - c[2]).powi(2),
                        far * far
                    ) == 0
                    {
                        continue;
                    }
                    if m.below(&core.lanes_distance_squared(cx, cy, cz), reach * reach) == 0 {
                        continue;
                    }
                    self.fill_clusters_wide(poses, g, cache);
                    for c in group.clusters.0..group.clusters.1 {
                        let cl = &self.clusters[c];
                        let [x, y, z] = cache.cluster(c);
                        let reach = cl.radius as f32 + BAND as f32 + core.inflation;
                        if m.below(&core.lanes_distance_squared(&x, &y, &z), reach * reach) == 0 {
                            continue;
                        }
                        self.fill_spheres_wide(poses, g, c, cache);
                        for k in cl.start..cl.end {
                            let [x, y, z] = cache.sphere(k);
                            let d2 = core.lanes_distance_squared(&x, &y, &z);
                            let (hit, near) =
                                classify(m, &d2, w.r_hit[k] + core.inflation, w.r_near[k] + core.inflation);
                            found |= hit;
                            if hit != 0 && done(found) {
                                return (found, 0);
                            }
                            unsure |= near;
                        }
                    }
                }
            }
        }
        for &(a, b) in &self.verdict_pairs {
            let near = w.group_radius[a] + w.group_radius[b] + BAND as f32;
            if m.below(&dist2_lanes(bound(a), bound(b)), near * near) == 0 {
                continue;
            }
            self.fill_clusters_wide(poses, a, cache);
            self.fill_clusters_wide(poses, b, cache);
            let (ga, gb) = (self.groups[a], self.groups[b]);
            for ca in ga.clusters.0..ga.clusters.1 {
                for cb in gb.clusters.0..gb.clusters.1 {
                    let (ka, kb) = (&self.clusters[ca], &self.clusters[cb]);
                    let near = (ka.radius + kb.radius + BAND) as f32;
                    if m.below(&dist2_lanes(&cache.cluster(ca), &cache.cluster(cb)), near * near) == 0 {
                        continue;
                    }
                    self.fill_spheres_wide(poses, a, ca, cache);
                    self.fill_spheres_wide(poses, b, cb, cache);
                    for i in ka.start..ka.end {
                        let si = cache.sphere(i);
                        for j in kb.start..kb.end {
                            let r = self.sr[i] + self.sr[j];
                            let (hit, near) =
                                classify(m, &dist2_lanes(&si, &cache.sphere(j)), (r - BAND) as f32, (r + BAND) as f32);
                            found |= hit;
                            if hit != 0 && done(found) {
                                return (found, 0);
                            }
                            unsure |= near;
                        }
                    }
                }
            }
        }
        (found, unsure & !found)
    }

    // The same shape as the scalar `fill_clusters` / `fill_spheres`, kept apart: one generic
    // `Cache` helper taking the transform as a closure made the batch ~20 % slower (a free
    // batch 1,023-1,082 -> 1,252-1,352 ns in alternating runs).
    #[inline(always)]
    fn fill_clusters_wide(&self, poses: &WidePoses, g: usize, cache: &mut LaneCache) {
        if !cache.claim_group(g) {
            return;
        }
        let group = &self.groups[g];
        for c in group.clusters.0..group.clusters.1 {
            cache.set_cluster(c, transform(poses, group.frame, self.wide.cluster_center[c]));
        }
    }

    #[inline(always)]
    fn fill_spheres_wide(&self, poses: &WidePoses, g: usize, c: usize, cache: &mut LaneCache) {
        if !cache.claim_cluster(c) {
            return;
        }
        let w = &self.wide;
        let frame = self.groups[g].frame;
        for k in self.clusters[c].start..self.clusters[c].end {
            cache.set_sphere(k, transform(poses, frame, [w.sx[k], w.sy[k], w.sz[k]]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{AlignedBox, Scene};
    use flashplan_robot::kinematics::forward_kinematics_lanes_of;
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use rand_chacha::rand_core::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_q(robot: &RobotModel, rng: &mut ChaCha8Rng) -> JointVector {
        std::array::from_fn(|j| {
            let (lo, hi) = (robot.joints[j].lower, robot.joints[j].upper);
            lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        })
    }

    fn checker(robot: &RobotModel) -> CollisionChecker {
        let boxes = vec![
            AlignedBox { center: [0.5, 0.0, 0.4], size: [0.2, 0.3, 0.4] },
            AlignedBox { center: [0.0, 0.5, 0.6], size: [0.3, 0.1, 0.5] },
            AlignedBox { center: [-0.4, -0.3, 0.3], size: [0.2, 0.2, 0.2] },
        ];
        CollisionChecker::new(robot, &Scene::new(boxes, 0.0).unwrap()).unwrap()
    }

    /// The band is only sound while the f32 sphere centres stay well within it of the f64 ones.
    #[test]
    fn f32_sphere_centres_stay_within_a_hundredth_of_the_band() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let c = checker(&robot);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut worst = 0.0f64;
        for _ in 0..500 {
            let qs: [JointVector; LANES] = std::array::from_fn(|_| random_q(&robot, &mut rng));
            let poses = forward_kinematics_lanes_of::<f32, LANES>(&robot, &qs);
            for (l, q) in qs.iter().enumerate() {
                let mut frames = FramePoses::default();
                forward_kinematics(&robot, q, &mut frames);
                let exact = c.world_spheres_at(&frames);
                for g in &c.groups {
                    for k in g.start..g.end {
                        let p = transform(&poses, g.frame, [c.wide.sx[k], c.wide.sy[k], c.wide.sz[k]]);
                        let e = [exact[k].0, exact[k].1, exact[k].2];
                        for a in 0..3 {
                            worst = worst.max((p[a][l] as f64 - e[a]).abs());
                        }
                    }
                }
            }
        }
        assert!(worst < BAND / 100.0, "f32 sphere centres off by {worst} m");
    }

    /// A checker moved to another scene (its buffers reused) checks as one built for it.
    #[test]
    fn set_scene_replaces_the_obstacles_of_the_batch_check() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let mut reused = checker(&robot);
        let other = Scene::new(vec![AlignedBox { center: [0.4, 0.2, 0.5], size: [0.3, 0.3, 0.6] }], -0.05).unwrap();
        reused.set_scene(&other);
        let fresh = CollisionChecker::new(&robot, &other).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut differ_from_before = 0;
        let before = checker(&robot);
        for _ in 0..500 {
            let qs: [JointVector; LANES] = std::array::from_fn(|_| random_q(&robot, &mut rng));
            let exact = qs.iter().enumerate().fold(0u32, |m, (l, q)| m | ((!fresh.is_valid(q) as u32) << l));
            assert_eq!(reused.collisions_until(&qs, |_| false), exact);
            differ_from_before += (before.collisions_until(&qs, |_| false) != exact) as usize;
        }
        assert!(differ_from_before > 50, "the two scenes should give different verdicts ({differ_from_before})");
    }

    /// Configurations a hair from contact (bisected to 1e-12 of the boundary between a free and
    /// a colliding configuration) land in the band, and the f64 check decides them.
    #[test]
    fn batch_verdicts_equal_the_f64_check_at_the_contact_boundary() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let c = checker(&robot);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let free = |q: &JointVector| c.is_valid(q);
        let (mut boundary, mut unsure, mut disagreements) = (Vec::new(), 0, 0);
        while boundary.len() < 400 {
            let (a, b) = (random_q(&robot, &mut rng), random_q(&robot, &mut rng));
            if !free(&a) || free(&b) {
                continue;
            }
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                let q: JointVector = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * mid);
                if free(&q) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            for t in [lo, hi] {
                boundary.push(std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t));
            }
        }
        for q in &boundary {
            let batch = [*q; LANES];
            let (_, deferred) =
                c.wide_verdict(Portable, &forward_kinematics_lanes_of::<f32, LANES>(&robot, &batch), &|_| false);
            unsure += (deferred != 0) as usize;
            disagreements += (c.any_collision(&batch) == c.is_valid(q)) as usize;
        }
        assert_eq!(disagreements, 0);
        assert!(
            unsure > boundary.len() / 2,
            "only {unsure} of {} boundary configurations were deferred",
            boundary.len()
        );
        // And mixed batches of random configurations: any lane in collision <=> the batch is.
        for _ in 0..3000 {
            let qs: [JointVector; LANES] = std::array::from_fn(|_| {
                if rng.next_u32() % 3 == 0 {
                    boundary[rng.next_u32() as usize % boundary.len()]
                } else {
                    random_q(&robot, &mut rng)
                }
            });
            assert_eq!(c.any_collision(&qs), qs.iter().any(|q| !c.is_valid(q)));
            let exact = qs.iter().enumerate().fold(0u32, |m, (l, q)| m | ((!c.is_valid(q) as u32) << l));
            assert_eq!(c.collisions_until(&qs, |_| false), exact);
            // The portable masks (CPUs without AVX2) give the same lanes.
            assert_eq!(c.collisions_wide(Portable, &qs, |_| false), exact);
            // Stopping once each half has an answer keeps that answer.
            let halves = |m: u32| m & 0x0f != 0 && m & 0xf0 != 0;
            let found = c.collisions_until(&qs, halves);
            assert_eq!(found & !exact, 0, "only lanes in collision are reported");
            assert_eq!(found & 0x0f != 0, exact & 0x0f != 0);
            assert_eq!(found & 0xf0 != 0, exact & 0xf0 != 0);
        }
    }
}
