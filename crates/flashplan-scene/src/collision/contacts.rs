//! Explaining a verdict: every contact with its depth, the clearance, the world spheres.
use super::*;

impl CollisionChecker {
    /// Every contact at `q` with its depth: the slow, exhaustive explanation of a verdict
    /// (no bounding spheres, no early exit). Empty iff [`Self::is_valid`] is true for finite q.
    pub fn contacts(&self, q: &JointVector) -> Vec<Contact> {
        let mut out = Vec::new();
        for (i, j) in self.robot.joints.iter().enumerate() {
            if !(q[i] >= j.lower && q[i] <= j.upper) {
                let depth = (j.lower - q[i]).max(q[i] - j.upper);
                out.push(Contact { link: String::new(), kind: ContactKind::JointLimit { joint: i + 1 }, depth });
            }
        }
        let world = self.world_spheres(q);
        let name = |g: usize| self.group_name(g);
        for (g, group) in self.groups.iter().enumerate() {
            for k in group.start..group.end {
                let (x, y, z) = world[k];
                let r = self.sr[k];
                if group.check_floor && z - r < self.floor_z {
                    out.push(Contact { link: name(g), kind: ContactKind::Floor, depth: self.floor_z - (z - r) });
                }
                for b in 0..self.box_min[0].len() {
                    let d2 = self.box_distance_squared(b, x, y, z);
                    if d2 < r * r {
                        out.push(Contact { link: name(g), kind: ContactKind::Box { index: b }, depth: r - d2.sqrt() });
                    }
                }
                for (index, core) in self.cores.iter().enumerate() {
                    let clearance = core.clearance([x, y, z], r);
                    if core.hits([x, y, z], r) {
                        out.push(Contact { link: name(g), kind: ContactKind::Obstacle { index }, depth: -clearance });
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for i in self.groups[a].start..self.groups[a].end {
                for j in self.groups[b].start..self.groups[b].end {
                    let (p, q) = (world[i], world[j]);
                    let d = dist2([p.0, p.1, p.2], [q.0, q.1, q.2]).sqrt();
                    let r = self.sr[i] + self.sr[j];
                    if d < r {
                        out.push(Contact {
                            link: name(a),
                            kind: ContactKind::SelfCollision { other: name(b) },
                            depth: r - d,
                        });
                    }
                }
            }
        }
        out
    }

    /// Smallest signed distance between the robot and the obstacles or itself (m; negative
    /// when penetrating). Box distances are exact outside a box and 0 - r inside it.
    pub fn clearance(&self, q: &JointVector) -> f64 {
        let world = self.world_spheres(q);
        let mut best = f64::INFINITY;
        for group in &self.groups {
            for k in group.start..group.end {
                let (x, y, z) = world[k];
                let r = self.sr[k];
                if group.check_floor {
                    best = best.min(z - r - self.floor_z);
                }
                for b in 0..self.box_min[0].len() {
                    best = best.min(self.box_distance_squared(b, x, y, z).sqrt() - r);
                }
                for core in &self.cores {
                    best = best.min(core.clearance([x, y, z], r));
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for i in self.groups[a].start..self.groups[a].end {
                for j in self.groups[b].start..self.groups[b].end {
                    let (p, q) = (world[i], world[j]);
                    best = best.min(dist2([p.0, p.1, p.2], [q.0, q.1, q.2]).sqrt() - self.sr[i] - self.sr[j]);
                }
            }
        }
        best
    }

    /// World centres and radii of all robot spheres at `q` (for drawing and debugging).
    pub fn spheres_at(&self, q: &JointVector) -> Vec<([f64; 3], f64)> {
        self.world_spheres(q).into_iter().zip(&self.sr).map(|((x, y, z), r)| ([x, y, z], *r)).collect()
    }

    /// The link (collision group) of each sphere of [`Self::spheres_at`], in the same order.
    pub fn sphere_links(&self) -> Vec<&str> {
        let mut links = vec![""; self.sr.len()];
        for (g, group) in self.groups.iter().enumerate() {
            links[group.start..group.end].fill(&self.group_names[g]);
        }
        links
    }

    pub(super) fn world_spheres(&self, q: &JointVector) -> Vec<(f64, f64, f64)> {
        let mut poses = FramePoses::default();
        forward_kinematics(&self.robot, q, &mut poses);
        self.world_spheres_at(&poses)
    }

    pub(super) fn world_spheres_at(&self, poses: &FramePoses) -> Vec<(f64, f64, f64)> {
        let mut cache = SphereCache::new();
        for (g, group) in self.groups.iter().enumerate() {
            for c in group.clusters.0..group.clusters.1 {
                self.fill_spheres(poses, g, c, &mut cache);
            }
        }
        (0..self.sr.len()).map(|k| cache.sphere(k).into()).collect()
    }

    pub(super) fn group_name(&self, g: usize) -> String {
        self.group_names[g].clone()
    }
}
