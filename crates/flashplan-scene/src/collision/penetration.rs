//! The penetration cost and its gradient (the collision term of training, CHOMP-style).
use super::*;

impl CollisionChecker {
    /// Penetration cost of `q` and its gradient with respect to q: the sum, over every robot
    /// sphere and obstacle (box, floor) or self-collision partner closer than `margin` (m), of
    /// (margin - signed distance)^2. Zero iff the clearance is at least `margin`; smooth where
    /// it is not, so a learner or an optimizer can push a path out of collision (CHOMP's
    /// obstacle cost). Joint limits are not part of it.
    pub fn penetration(&self, q: &JointVector, margin: f64) -> (f64, JointVector) {
        let mut poses = FramePoses::default();
        forward_kinematics(&self.robot, q, &mut poses);
        // Broad phase as in `is_collision_free`, widened by the margin: a link (then a cluster)
        // whose bounding sphere keeps `margin` from an obstacle adds nothing, so its spheres
        // are neither transformed nor tested (most of them, in a random scene). `SLACK` keeps
        // the test conservative against rounding.
        const SLACK: f64 = 1e-9;
        let mut cache = SphereCache::new();
        let bounds: [[f64; 3]; MAX_GROUPS] = std::array::from_fn(|g| {
            self.groups.get(g).map_or([0.0; 3], |group| transform(&poses, group.frame, group.bound_center))
        });
        let n_boxes = self.box_min[0].len();
        let mut cost = 0.0;
        // d cost / d (sphere centre), per sphere.
        let mut force = [[0.0f64; 3]; MAX_SPHERES];
        for (g, group) in self.groups.iter().enumerate() {
            let [bx, by, bz] = bounds[g];
            let reach = group.bound_radius + margin + SLACK;
            let floor_near = group.check_floor && bz - reach < self.floor_z;
            if !floor_near && (0..n_boxes).all(|b| self.box_distance_squared(b, bx, by, bz) >= reach * reach) {
                continue;
            }
            self.fill_clusters(&poses, g, &mut cache);
            for c in group.clusters.0..group.clusters.1 {
                let cl = &self.clusters[c];
                let [cx, cy, cz] = cache.cluster(c);
                let reach = cl.radius + margin + SLACK;
                let near = |b: usize| self.box_distance_squared(b, cx, cy, cz) < reach * reach;
                if floor_near && cz - reach < self.floor_z {
                    self.fill_spheres(&poses, g, c, &mut cache);
                    for k in cl.start..cl.end {
                        let excess = margin - (cache.sphere(k)[2] - self.sr[k] - self.floor_z);
                        if excess > 0.0 {
                            cost += excess * excess;
                            force[k][2] -= 2.0 * excess;
                        }
                    }
                }
                for b in (0..n_boxes).filter(|&b| near(b)) {
                    self.fill_spheres(&poses, g, c, &mut cache);
                    for k in cl.start..cl.end {
                        let (distance, normal) = self.box_signed_distance(b, cache.sphere(k));
                        let excess = margin - (distance - self.sr[k]);
                        if excess > 0.0 {
                            cost += excess * excess;
                            for a in 0..3 {
                                force[k][a] -= 2.0 * excess * normal[a];
                            }
                        }
                    }
                }
            }
        }
        for &(ga, gb) in &self.self_pairs {
            let (a, b) = (&self.groups[ga], &self.groups[gb]);
            let reach = a.bound_radius + b.bound_radius + margin + SLACK;
            if dist2(bounds[ga], bounds[gb]) >= reach * reach {
                continue;
            }
            self.fill_clusters(&poses, ga, &mut cache);
            self.fill_clusters(&poses, gb, &mut cache);
            for ca in a.clusters.0..a.clusters.1 {
                for cb in b.clusters.0..b.clusters.1 {
                    let (ka, kb) = (&self.clusters[ca], &self.clusters[cb]);
                    let reach = ka.radius + kb.radius + margin + SLACK;
                    if dist2(cache.cluster(ca), cache.cluster(cb)) >= reach * reach {
                        continue;
                    }
                    self.fill_spheres(&poses, ga, ca, &mut cache);
                    self.fill_spheres(&poses, gb, cb, &mut cache);
                    for i in ka.start..ka.end {
                        for j in kb.start..kb.end {
                            let (si, sj) = (cache.sphere(i), cache.sphere(j));
                            let d = [si[0] - sj[0], si[1] - sj[1], si[2] - sj[2]];
                            let norm = dist2(d, [0.0; 3]).sqrt();
                            let excess = margin - (norm - self.sr[i] - self.sr[j]);
                            if excess > 0.0 && norm > 0.0 {
                                cost += excess * excess;
                                for axis in 0..3 {
                                    force[i][axis] -= 2.0 * excess * d[axis] / norm;
                                    force[j][axis] += 2.0 * excess * d[axis] / norm;
                                }
                            }
                        }
                    }
                }
            }
        }
        // Chain rule through the revolute joints: d c / d q_i = z_i x (c - o_i) for every joint
        // i before the sphere's frame, so d cost / d q_i = z_i . ((c - o_i) x F).
        let mut gradient = [0.0; flashplan_robot::DOF];
        for group in &self.groups {
            for k in group.start..group.end {
                let f = force[k];
                if f == [0.0; 3] {
                    continue;
                }
                // A sphere with a force was transformed above.
                let c = cache.sphere(k);
                for (i, g) in gradient.iter_mut().enumerate().take(group.frame) {
                    let z = poses.rotations[i + 1].column(2);
                    let o = &poses.positions[i + 1];
                    let r = [c[0] - o.x, c[1] - o.y, c[2] - o.z];
                    let torque = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
                    *g += z[0] * torque[0] + z[1] * torque[1] + z[2] * torque[2];
                }
            }
        }
        (cost, gradient)
    }

    /// Signed distance from `p` to box `b` (negative inside) and its gradient (unit normal).
    pub(super) fn box_signed_distance(&self, b: usize, p: [f64; 3]) -> (f64, [f64; 3]) {
        let mut outside = [0.0; 3];
        let (mut deepest, mut deepest_axis, mut deepest_sign) = (f64::NEG_INFINITY, 0, 1.0);
        for a in 0..3 {
            let below = self.box_min[a][b] - p[a];
            let above = p[a] - self.box_max[a][b];
            let (gap, sign) = if above > below { (above, 1.0) } else { (below, -1.0) };
            outside[a] = gap.max(0.0) * sign;
            if gap > deepest {
                (deepest, deepest_axis, deepest_sign) = (gap, a, sign);
            }
        }
        let distance = dist2(outside, [0.0; 3]).sqrt();
        if distance > 0.0 {
            (distance, outside.map(|v| v / distance))
        } else {
            let mut normal = [0.0; 3];
            normal[deepest_axis] = deepest_sign;
            (deepest, normal)
        }
    }
}
