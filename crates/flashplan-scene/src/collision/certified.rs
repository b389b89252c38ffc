//! Certified motion checking: a path proved collision-free in continuous time for the sphere
//! model (floor, boxes, the other obstacles, self-collision), by clearance bounds and adaptive
//! bisection (Schwarzer, Saha and Latombe, IEEE T-RO 2005).
//!
//! The bound. Sphere k sits on frame f (the frame after joint f; the base is frame 0) at the
//! constant offset c_k. When joint j turns by dθ, every point distal to it moves by at most
//! dθ times its distance to joint j's axis. That distance is at most
//! `R_kj = |c_k| + sum_{i=j+1..f} |o_i - o_(i-1)|` (the link offsets |o_i - o_(i-1)| are
//! constants of the model: joint i's origin in frame i-1), and exactly `sqrt(c_x^2 + c_y^2)`
//! for j = f (the axis is frame f's z). So along any path on which joint j varies by at most
//! V_j in total, the centre travels at most `D_k = sum_{j<=f} V_j R_kj`, and its distance to
//! an obstacle changes by at most the distance travelled. With clearances d(a), d(b) at the two
//! ends, a point after travelling λ is at least max(d(a) - λ, d(b) - (D - λ)) away, which stays
//! positive for every λ in [0, D] iff **d(a) + d(b) > D**. A self-collision pair (spheres on
//! frames lo <= hi) changes its distance only through joints lo+1..hi (the joints below move
//! both rigidly), so its D sums those joints only, with the distal sphere's R. A segment where
//! every sphere and pair meets the condition is free; otherwise it is split at its midpoint
//! (which must itself be valid) and both halves are certified, down to 1e-9 of the path's
//! parameter, where a touching contact is reported as not certified. The joint limits are a
//! box: a straight segment between admissible ends stays inside; curved paths check their
//! extrema themselves ([`CertifiedPath`]).
use super::*;
use flashplan_robot::DOF;

/// Shortest parameter interval the bisection splits (a path that touches an obstacle, or
/// passes closer than the bound can resolve, is not certified).
const MIN_INTERVAL: f64 = 1e-9;
/// Most configurations one certification evaluates before it gives up (not certified).
const MAX_EVALUATIONS: usize = 200_000;

/// A path to certify over s in [0, 1]: its configuration at s, and for any [s0, s1] an upper
/// bound on how much each joint varies over it (its total variation).
pub trait CertifiedPath {
    /// The configuration at `s`.
    fn at(&self, s: f64) -> JointVector;
    /// Per joint, an upper bound on the total variation of q_j over [s0, s1] (rad).
    fn variation(&self, s0: f64, s1: f64) -> JointVector;
}

/// The straight joint-space segment a -> b.
struct Segment<'a> {
    a: &'a JointVector,
    b: &'a JointVector,
}

impl CertifiedPath for Segment<'_> {
    fn at(&self, s: f64) -> JointVector {
        std::array::from_fn(|j| self.a[j] + (self.b[j] - self.a[j]) * s)
    }

    fn variation(&self, s0: f64, s1: f64) -> JointVector {
        std::array::from_fn(|j| (self.b[j] - self.a[j]).abs() * (s1 - s0))
    }
}

/// How far each sphere's centre can move per radian of each joint (the module doc's R_kj; 0
/// for the joints after the sphere's frame), and each sphere's frame.
#[derive(Debug, Clone, Default)]
pub(super) struct Reach {
    per_joint: Vec<JointVector>,
    frame: Vec<usize>,
    cluster_frame: Vec<usize>,
}

impl Reach {
    pub(super) fn new(robot: &RobotModel, groups: &[Group], centres: (&[f64], &[f64], &[f64])) -> Reach {
        let link: Vec<f64> = robot.joints.iter().map(|j| j.origin.position.norm()).collect();
        let mut reach = Reach::default();
        for g in groups {
            for k in g.start..g.end {
                let (x, y, z) = (centres.0[k], centres.1[k], centres.2[k]);
                let f = g.frame;
                let r: JointVector = std::array::from_fn(|j| {
                    let joint = j + 1;
                    if joint > f {
                        0.0
                    } else if joint == f {
                        (x * x + y * y).sqrt()
                    } else {
                        (x * x + y * y + z * z).sqrt() + link[joint..f].iter().sum::<f64>()
                    }
                });
                reach.per_joint.push(r);
                reach.frame.push(f);
            }
            reach.cluster_frame.extend((g.clusters.0..g.clusters.1).map(|_| g.frame));
        }
        reach
    }
}

/// What the certification knows at one configuration: the frame poses, a lower bound on each
/// link's clearance to the environment and on each verdict pair's distance (from the links'
/// bounding spheres: cheap, and enough where the robot is far from everything), and the exact
/// per-sphere clearances, computed only for the links and pairs whose bound does not settle a
/// segment.
struct Record {
    /// Every sphere's world centre.
    centres: Vec<[f64; 3]>,
    /// Per group: the bounding sphere's clearance to the floor and every obstacle.
    group_env: Vec<f64>,
    /// Per verdict pair: the bounding spheres' distance less their radii.
    pair_bound: Vec<f64>,
    /// Per sphere (NaN until computed, group by group).
    sphere_env: Vec<f64>,
    /// Every cluster's world centre (the pairs' second level of bounds).
    cluster_centres: Vec<[f64; 3]>,
}

impl CollisionChecker {
    /// True iff the straight segment a -> b is collision-free and within the limits at every
    /// point in continuous time (the module doc), not only at the resolution's samples.
    pub fn is_motion_certified(&self, a: &JointVector, b: &JointVector) -> bool {
        self.certify_motion(a, b).is_some()
    }

    /// [`Self::is_motion_certified`]'s configurations evaluated, None when not certified.
    pub fn certify_motion(&self, a: &JointVector, b: &JointVector) -> Option<usize> {
        (self.admissible(a) && self.admissible(b)).then(|| self.certify(&Segment { a, b }))?
    }

    /// True iff every configuration of `path` over [0, 1] is collision-free, proved by the
    /// clearance bound and bisection (the module doc). The path's joint limits between the
    /// configurations it evaluates are the caller's to check (straight segments stay inside).
    pub fn is_path_certified(&self, path: &impl CertifiedPath) -> bool {
        self.certify(path).is_some()
    }

    /// The number of configurations a certification evaluated, None when not certified.
    pub fn certify(&self, path: &impl CertifiedPath) -> Option<usize> {
        let mut records = vec![self.record(&path.at(0.0))?, self.record(&path.at(1.0))?];
        let mut stack: Vec<(f64, f64, usize, usize)> = vec![(0.0, 1.0, 0, 1)];
        while let Some((s0, s1, i0, i1)) = stack.pop() {
            if self.segment_free(&mut records, (i0, i1), &path.variation(s0, s1)) {
                continue;
            }
            if s1 - s0 < MIN_INTERVAL || records.len() >= MAX_EVALUATIONS {
                return None;
            }
            let sm = 0.5 * (s0 + s1);
            records.push(self.record(&path.at(sm))?);
            let im = records.len() - 1;
            stack.push((sm, s1, im, i1));
            stack.push((s0, sm, i0, im));
        }
        Some(records.len())
    }

    /// The record of a valid configuration, None when `q` is not valid.
    fn record(&self, q: &JointVector) -> Option<Record> {
        if !self.admissible(q) {
            return None;
        }
        // One forward kinematics for the verdict and the record.
        let mut poses = FramePoses::default();
        forward_kinematics(&self.robot, q, &mut poses);
        if !self.collision_free_with(&poses, &self.verdict_pairs) {
            return None;
        }
        let centres = (0..self.sr.len())
            .map(|k| {
                let f = self.reach.frame[k];
                let c = poses.rotations[f] * nalgebra::Vector3::new(self.sx[k], self.sy[k], self.sz[k])
                    + poses.positions[f];
                [c.x, c.y, c.z]
            })
            .collect();
        let cluster_centres = self
            .clusters
            .iter()
            .zip(&self.reach.cluster_frame)
            .map(|(c, &f)| {
                let w = poses.rotations[f] * nalgebra::Vector3::from(c.center) + poses.positions[f];
                [w.x, w.y, w.z]
            })
            .collect();
        let bound = |g: &Group| {
            let c = poses.rotations[g.frame] * nalgebra::Vector3::from(g.bound_center) + poses.positions[g.frame];
            ((c.x, c.y, c.z), g.bound_radius)
        };
        let group_env = self
            .groups
            .iter()
            .map(|g| {
                let ((x, y, z), r) = bound(g);
                self.environment_clearance(g.check_floor, x, y, z, r)
            })
            .collect();
        let pair_bound = self
            .verdict_pairs
            .iter()
            .map(|&(a, b)| {
                let ((pa, ra), (pb, rb)) = (bound(&self.groups[a]), bound(&self.groups[b]));
                dist2([pa.0, pa.1, pa.2], [pb.0, pb.1, pb.2]).sqrt() - ra - rb
            })
            .collect();
        Some(Record { centres, group_env, pair_bound, sphere_env: vec![f64::NAN; self.sr.len()], cluster_centres })
    }

    /// The signed clearance of a sphere at (x, y, z) of radius r to the floor (when `floor`)
    /// and every obstacle.
    fn environment_clearance(&self, floor: bool, x: f64, y: f64, z: f64, r: f64) -> f64 {
        let mut best = if floor { z - r - self.floor_z } else { f64::INFINITY };
        for b in 0..self.box_min[0].len() {
            best = best.min(self.box_distance_squared(b, x, y, z).sqrt() - r);
        }
        for core in &self.cores {
            best = best.min(core.clearance([x, y, z], r));
        }
        best
    }

    /// Fills group g's exact sphere clearances in `record`.
    fn fill_group(&self, record: &mut Record, g: usize) {
        let group = &self.groups[g];
        if !record.sphere_env[group.start].is_nan() {
            return;
        }
        for k in group.start..group.end {
            let [x, y, z] = record.centres[k];
            record.sphere_env[k] = self.environment_clearance(group.check_floor, x, y, z, self.sr[k]);
        }
    }

    /// The module doc's condition d(a) + d(b) > D for every sphere and pair between the
    /// configurations of records i0 and i1, with the joint variations `v` over the segment:
    /// first with the links' bounds, then exactly for the links and pairs they do not settle.
    fn segment_free(&self, records: &mut [Record], (i0, i1): (usize, usize), v: &JointVector) -> bool {
        let reach = &self.reach;
        let n = self.sr.len();
        // Suffix sums: travel[k][lo] = sum over joints lo+1..=frame of v_j R_kj.
        let mut travel = [[0.0f64; DOF + 1]; MAX_SPHERES];
        for k in 0..n {
            let r = &reach.per_joint[k];
            let mut sum = 0.0;
            for lo in (0..DOF).rev() {
                sum += v[lo] * r[lo];
                travel[k][lo] = sum;
            }
        }
        for (g, group) in self.groups.iter().enumerate() {
            let most = (group.start..group.end).map(|k| travel[k][0]).fold(0.0, f64::max);
            if records[i0].group_env[g] + records[i1].group_env[g] > most {
                continue;
            }
            self.fill_group(&mut records[i0], g);
            self.fill_group(&mut records[i1], g);
            let (r0, r1) = (&records[i0], &records[i1]);
            if (group.start..group.end).any(|k| r0.sphere_env[k] + r1.sphere_env[k] <= travel[k][0]) {
                return false;
            }
        }
        for (p, &(a, b)) in self.verdict_pairs.iter().enumerate() {
            let (ga, gb) = (&self.groups[a], &self.groups[b]);
            if ga.frame == gb.frame {
                // One rigid body: the distances do not change along the path.
                continue;
            }
            let (lo, distal) = if ga.frame < gb.frame { (ga.frame, gb) } else { (gb.frame, ga) };
            let most = (distal.start..distal.end).map(|k| travel[k][lo]).fold(0.0, f64::max);
            if records[i0].pair_bound[p] + records[i1].pair_bound[p] > most {
                continue;
            }
            // Cluster pairs next (bounding spheres of 4), then their spheres.
            let (r0, r1) = (&records[i0], &records[i1]);
            let lower = |r: &Record, ca: usize, cb: usize| {
                dist2(r.cluster_centres[ca], r.cluster_centres[cb]).sqrt()
                    - self.clusters[ca].radius
                    - self.clusters[cb].radius
            };
            let gap =
                |r: &Record, i: usize, j: usize| dist2(r.centres[i], r.centres[j]).sqrt() - self.sr[i] - self.sr[j];
            for ca in ga.clusters.0..ga.clusters.1 {
                for cb in gb.clusters.0..gb.clusters.1 {
                    let far = if ga.frame < gb.frame { &self.clusters[cb] } else { &self.clusters[ca] };
                    let most = (far.start..far.end).map(|k| travel[k][lo]).fold(0.0, f64::max);
                    if lower(r0, ca, cb) + lower(r1, ca, cb) > most {
                        continue;
                    }
                    let (ka, kb) = (&self.clusters[ca], &self.clusters[cb]);
                    for i in ka.start..ka.end {
                        for j in kb.start..kb.end {
                            let d = travel[if ga.frame < gb.frame { j } else { i }][lo];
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
