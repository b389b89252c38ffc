//! The configuration check: a configuration against the floor, the boxes, the other obstacles
//! and the robot itself,
//! through link, cluster and sphere bounds with early exit.
use super::*;

impl CollisionChecker {
    /// Finite and within the joint limits: what a configuration must be before its collision
    /// test means anything (and what lets the batch check skip the pairs proved apart there).
    #[inline]
    pub(super) fn admissible(&self, q: &JointVector) -> bool {
        q.iter().all(|v| v.is_finite()) && self.robot.within_limits(q)
    }

    /// True iff `q` is finite, within limits and collision-free.
    pub fn is_valid(&self, q: &JointVector) -> bool {
        if !self.admissible(q) {
            return false;
        }
        let mut poses = FramePoses::default();
        forward_kinematics(&self.robot, q, &mut poses);
        self.collision_free_with(&poses, &self.verdict_pairs)
    }

    /// Collision test on precomputed frame poses, of a configuration that may lie outside the
    /// limits (which are not checked): every self-collision pair is tested.
    pub fn is_collision_free(&self, poses: &FramePoses) -> bool {
        self.collision_free_with(poses, &self.self_pairs)
    }

    /// [`Self::is_collision_free`] testing the self-collision `pairs` given: all of them, or,
    /// for a configuration within the limits, `verdict_pairs`.
    pub(super) fn collision_free_with(&self, poses: &FramePoses, pairs: &[(usize, usize)]) -> bool {
        let mut cache = SphereCache::new();
        let mut bounds = [[0.0f64; 3]; MAX_GROUPS];
        for (g, group) in self.groups.iter().enumerate() {
            bounds[g] = transform(poses, group.frame, group.bound_center);
        }
        let n_boxes = self.box_min[0].len();
        let floor = |[_, _, z]: [f64; 3], r: f64| z - r < self.floor_z;
        for &g in &self.env_order {
            let (group, bound) = (&self.groups[g], bounds[g]);
            let br = group.bound_radius;
            if group.check_floor && floor(bound, br) && self.spheres_reach(poses, g, &mut cache, floor) {
                return false;
            }
            for b in 0..n_boxes {
                let hits = |[x, y, z]: [f64; 3], r: f64| self.box_distance_squared(b, x, y, z) < r * r;
                if hits(bound, br) && self.spheres_reach(poses, g, &mut cache, hits) {
                    return false;
                }
            }
        }
        // The other obstacles after the boxes, in a loop of their own, so that a scene of
        // axis-aligned boxes runs the loop above unchanged (one inside it cost ~3 %).
        if !self.cores.is_empty() && self.env_order.iter().any(|&g| !self.cores_free(poses, g, bounds[g], &mut cache)) {
            return false;
        }
        self.pairs_free(poses, &bounds, pairs, &mut cache)
    }

    /// The self-collision `pairs` of [`Self::collision_free_with`] alone (the certified check
    /// settles the environment with its own bounds).
    pub(super) fn self_collision_free(&self, poses: &FramePoses, pairs: &[(usize, usize)]) -> bool {
        let mut bounds = [[0.0f64; 3]; MAX_GROUPS];
        for &(a, b) in pairs {
            bounds[a] = transform(poses, self.groups[a].frame, self.groups[a].bound_center);
            bounds[b] = transform(poses, self.groups[b].frame, self.groups[b].bound_center);
        }
        self.pairs_free(poses, &bounds, pairs, &mut SphereCache::new())
    }

    /// The self-collision part of the check: link bounds, cluster bounds, spheres.
    #[inline(always)]
    fn pairs_free(
        &self,
        poses: &FramePoses,
        bounds: &[[f64; 3]; MAX_GROUPS],
        pairs: &[(usize, usize)],
        cache: &mut SphereCache,
    ) -> bool {
        for &(a, b) in pairs {
            let rr = self.groups[a].bound_radius + self.groups[b].bound_radius;
            if dist2(bounds[a], bounds[b]) >= rr * rr {
                continue;
            }
            self.fill_clusters(poses, a, cache);
            self.fill_clusters(poses, b, cache);
            let (ga, gb) = (self.groups[a], self.groups[b]);
            for ca in ga.clusters.0..ga.clusters.1 {
                for cb in gb.clusters.0..gb.clusters.1 {
                    let (ka, kb) = (&self.clusters[ca], &self.clusters[cb]);
                    let rr = ka.radius + kb.radius;
                    if dist2(cache.cluster(ca), cache.cluster(cb)) >= rr * rr {
                        continue;
                    }
                    self.fill_spheres(poses, a, ca, cache);
                    self.fill_spheres(poses, b, cb, cache);
                    for i in ka.start..ka.end {
                        for j in kb.start..kb.end {
                            let r = self.sr[i] + self.sr[j];
                            let d = dist2(cache.sphere(i), cache.sphere(j));
                            if d < r * r {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }

    /// The other obstacles against group `g` (link bound at `bound`): the box path's hierarchy,
    /// each bound widened by the inflation. Kept out of line so that a scene of axis-aligned
    /// boxes runs the same code as without it.
    #[inline(never)]
    fn cores_free(&self, poses: &FramePoses, g: usize, bound: [f64; 3], cache: &mut SphereCache) -> bool {
        let br = self.groups[g].bound_radius;
        !self
            .cores
            .iter()
            .any(|core| core.hits(bound, br) && self.spheres_reach(poses, g, cache, |p, r| core.hits(p, r)))
    }

    /// Whether a sphere of group `g` touches an obstacle, given `touches(centre, radius)` for
    /// a sphere: each cluster's bounding sphere first, then the spheres of the clusters that
    /// touch. The caller has tested the link's bound. The link -> cluster -> sphere descent of
    /// every environment test (floor, boxes, the other obstacles, the certified records').
    #[inline(always)]
    pub(super) fn spheres_reach(
        &self,
        poses: &FramePoses,
        g: usize,
        cache: &mut SphereCache,
        touches: impl Fn([f64; 3], f64) -> bool,
    ) -> bool {
        let group = &self.groups[g];
        self.fill_clusters(poses, g, cache);
        for c in group.clusters.0..group.clusters.1 {
            let cl = &self.clusters[c];
            if !touches(cache.cluster(c), cl.radius) {
                continue;
            }
            self.fill_spheres(poses, g, c, cache);
            if (cl.start..cl.end).any(|k| touches(cache.sphere(k), self.sr[k])) {
                return true;
            }
        }
        false
    }

    #[inline(always)]
    pub(super) fn box_distance_squared(&self, b: usize, x: f64, y: f64, z: f64) -> f64 {
        let d = |axis: usize, v: f64| {
            let lo = self.box_min[axis][b] - v;
            let hi = v - self.box_max[axis][b];
            greater(greater(lo, hi), 0.0)
        };
        let (dx, dy, dz) = (d(0, x), d(1, y), d(2, z));
        dx * dx + dy * dy + dz * dz
    }

    #[inline(always)]
    pub(super) fn fill_clusters(&self, poses: &FramePoses, g: usize, cache: &mut SphereCache) {
        if !cache.claim_group(g) {
            return;
        }
        let group = &self.groups[g];
        for c in group.clusters.0..group.clusters.1 {
            cache.set_cluster(c, transform(poses, group.frame, self.clusters[c].center));
        }
    }

    #[inline(always)]
    pub(super) fn fill_spheres(&self, poses: &FramePoses, g: usize, c: usize, cache: &mut SphereCache) {
        if !cache.claim_cluster(c) {
            return;
        }
        let frame = self.groups[g].frame;
        let r = &poses.rotations[frame];
        let p = &poses.positions[frame];
        let cl = &self.clusters[c];
        for k in cl.start..cl.end {
            let (x, y, z) = (self.sx[k], self.sy[k], self.sz[k]);
            cache.set_sphere(
                k,
                [
                    r[(0, 0)] * x + r[(0, 1)] * y + r[(0, 2)] * z + p.x,
                    r[(1, 0)] * x + r[(1, 1)] * y + r[(1, 2)] * z + p.y,
                    r[(2, 0)] * x + r[(2, 1)] * y + r[(2, 2)] * z + p.z,
                ],
            );
        }
    }
}
