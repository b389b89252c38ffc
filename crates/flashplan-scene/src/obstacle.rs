//! Obstacles besides axis-aligned boxes (query format v2): boxes with any rotation,
//! cylinders, capsules and spheres. Each is a *core* (a box, a segment or a point, or for the
//! cylinder a solid cylinder) plus an *inflation* radius; a robot sphere of radius r collides
//! with it iff the distance from the sphere's centre to the core is below r + inflation, the
//! strict comparison the box path uses.
//!
//! Definitions (docs/COLLISION.md): `box`: centre, FULL side lengths along its local axes,
//! rotation. `cylinder`: centre, radius, length along its local z axis (flat ends at +-length/2),
//! rotation. `capsule`: the segment of that length along the local z axis, centred at the centre,
//! plus hemispherical caps of the radius (total extent length + 2 radius). `sphere`: centre and
//! radius. Rotations are unit quaternions `[x, y, z, w]`, body to world.
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One obstacle of a v2 query file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Obstacle {
    /// A box with any rotation.
    Box {
        /// Centre (m).
        center: [f64; 3],
        /// FULL side lengths along the local axes (m), > 0.
        size: [f64; 3],
        /// Rotation `[x, y, z, w]` (unit).
        #[serde(default = "identity")]
        quaternion_xyzw: [f64; 4],
    },
    /// A solid cylinder along its local z axis.
    Cylinder {
        /// Centre (m).
        center: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
        /// Length along the local z axis (m), > 0.
        length: f64,
        /// Rotation `[x, y, z, w]` (unit).
        #[serde(default = "identity")]
        quaternion_xyzw: [f64; 4],
    },
    /// A segment along the local z axis plus hemispherical caps.
    Capsule {
        /// Centre (m).
        center: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
        /// Length of the segment (m), >= 0.
        length: f64,
        /// Rotation `[x, y, z, w]` (unit).
        #[serde(default = "identity")]
        quaternion_xyzw: [f64; 4],
    },
    /// A sphere.
    Sphere {
        /// Centre (m).
        center: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
    },
}

fn identity() -> [f64; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

/// How far from unit a quaternion's norm may be (files round to ~6 digits).
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// An obstacle prepared for distance queries: the world-to-local rotation, the core's half
/// extents and the inflation (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Core {
    /// Centre (m).
    pub center: [f64; 3],
    /// Rows: the local axes in world coordinates (world to local).
    pub axes: [[f64; 3]; 3],
    /// Half extents of the core box (a capsule's are (0, 0, length/2), a sphere's zero); for a
    /// cylinder (radius, radius, length/2).
    pub half: [f64; 3],
    /// Added to the robot sphere's radius (capsule, sphere), else 0.
    pub inflation: f64,
    /// The core is a solid cylinder (radial distance in the local xy plane).
    pub cylinder: bool,
}

impl Core {
    /// Distance squared from `p` to the core (0 inside).
    #[inline(always)]
    pub fn distance_squared(&self, p: [f64; 3]) -> f64 {
        let d = [p[0] - self.center[0], p[1] - self.center[1], p[2] - self.center[2]];
        let l = self.axes.map(|a| a[0] * d[0] + a[1] * d[1] + a[2] * d[2]);
        let dz = (l[2].abs() - self.half[2]).max(0.0);
        if self.cylinder {
            let dr = ((l[0] * l[0] + l[1] * l[1]).sqrt() - self.half[0]).max(0.0);
            dr * dr + dz * dz
        } else {
            let dx = (l[0].abs() - self.half[0]).max(0.0);
            let dy = (l[1].abs() - self.half[1]).max(0.0);
            dx * dx + dy * dy + dz * dz
        }
    }

    /// Whether a sphere at `p` of radius `r` touches the obstacle (distance below r + inflation).
    #[inline(always)]
    pub fn hits(&self, p: [f64; 3], r: f64) -> bool {
        let rr = r + self.inflation;
        self.distance_squared(p) < rr * rr
    }

    /// The signed clearance of a sphere at `p` of radius `r` outside the core (m; negative when
    /// it touches, down to -r - inflation at the core).
    pub fn clearance(&self, p: [f64; 3], r: f64) -> f64 {
        self.distance_squared(p).sqrt() - r - self.inflation
    }

    /// The vector from the core's nearest point to `p`, in world coordinates (zero inside):
    /// normalized, the gradient of the distance to the core, whose tangent plane at `p` a
    /// convex core lies wholly behind (the certified check's directional bound).
    pub fn outward(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.center[0], p[1] - self.center[1], p[2] - self.center[2]];
        let l = self.axes.map(|a| a[0] * d[0] + a[1] * d[1] + a[2] * d[2]);
        let excess = |v: f64, half: f64| v.signum() * (v.abs() - half).max(0.0);
        let e = if self.cylinder {
            let radial = (l[0] * l[0] + l[1] * l[1]).sqrt();
            let scale = if radial > 0.0 { (radial - self.half[0]).max(0.0) / radial } else { 0.0 };
            [l[0] * scale, l[1] * scale, excess(l[2], self.half[2])]
        } else {
            std::array::from_fn(|i| excess(l[i], self.half[i]))
        };
        // Local to world: the rows of `axes` are the local axes in world coordinates.
        std::array::from_fn(|i| self.axes[0][i] * e[0] + self.axes[1][i] * e[1] + self.axes[2][i] * e[2])
    }

    /// Half side lengths of the world-axis-aligned box bounding the obstacle (centred at
    /// `center`).
    pub fn aabb_half_extents(&self) -> [f64; 3] {
        std::array::from_fn(|i| {
            // Column i of the world-to-local rotation: how each local axis projects on world axis i.
            let a = self.axes.map(|axis| axis[i].abs());
            self.inflation
                + if self.cylinder {
                    a[2] * self.half[2] + self.half[0] * (1.0 - a[2] * a[2]).max(0.0).sqrt()
                } else {
                    a[0] * self.half[0] + a[1] * self.half[1] + a[2] * self.half[2]
                }
        })
    }

    /// Whether the vertical line through (x, y) meets the obstacle (the solid with its
    /// inflation, boundary included): the obstacle's exact top-down footprint, which the
    /// network's occupancy grid marks.
    pub fn footprint_contains(&self, x: f64, y: f64) -> bool {
        let o = [x - self.center[0], y - self.center[1], -self.center[2]];
        // The line o + t * z_world in local coordinates.
        let lo = self.axes.map(|a| a[0] * o[0] + a[1] * o[1] + a[2] * o[2]);
        let d = self.axes.map(|a| a[2]);
        if self.inflation > 0.0 {
            // Capsule or sphere: the distance from a point to a vertical line is horizontal, so
            // the line meets it iff (x, y) lies within the radius of the segment's projection.
            let axis = self.axes[2];
            let (ax, ay) = (axis[0] * self.half[2], axis[1] * self.half[2]);
            let (px, py) = (x - self.center[0], y - self.center[1]);
            let len2 = 4.0 * (ax * ax + ay * ay);
            let t = if len2 > 0.0 { ((px + ax) * 2.0 * ax + (py + ay) * 2.0 * ay) / len2 } else { 0.5 };
            let t = t.clamp(0.0, 1.0);
            let (qx, qy) = (-ax + 2.0 * ax * t, -ay + 2.0 * ay * t);
            return (px - qx).powi(2) + (py - qy).powi(2) <= self.inflation * self.inflation;
        }
        // Parameters t where the line is inside the slab |l_k + t d_k| <= h_k.
        let slab = |k: usize, (t0, t1): (f64, f64)| -> Option<(f64, f64)> {
            if d[k].abs() < 1e-12 {
                return (lo[k].abs() <= self.half[k]).then_some((t0, t1));
            }
            let (a, b) = ((-self.half[k] - lo[k]) / d[k], (self.half[k] - lo[k]) / d[k]);
            let (a, b) = (a.min(b), a.max(b));
            let (t0, t1) = (t0.max(a), t1.min(b));
            (t0 <= t1).then_some((t0, t1))
        };
        let all = (f64::NEG_INFINITY, f64::INFINITY);
        let Some(span) = slab(2, all) else { return false };
        if !self.cylinder {
            return slab(0, span).and_then(|s| slab(1, s)).is_some();
        }
        // Solid cylinder: |(lo + t d)_xy|^2 <= r^2 is a quadratic a t^2 + b t + c <= 0.
        let r = self.half[0];
        let a = d[0] * d[0] + d[1] * d[1];
        let b = 2.0 * (lo[0] * d[0] + lo[1] * d[1]);
        let c = lo[0] * lo[0] + lo[1] * lo[1] - r * r;
        if a < 1e-12 {
            return c <= 0.0;
        }
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return false;
        }
        let (r0, r1) = ((-b - disc.sqrt()) / (2.0 * a), (-b + disc.sqrt()) / (2.0 * a));
        r0.max(span.0) <= r1.min(span.1)
    }

    /// A sphere bounding the obstacle: centre and radius.
    pub fn bounding_radius(&self) -> f64 {
        let h = self.half;
        if self.cylinder {
            (h[0] * h[0] + h[2] * h[2]).sqrt()
        } else {
            (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt() + self.inflation
        }
    }
}

impl Obstacle {
    /// Rejects non-finite values, non-positive sizes and non-unit or zero quaternions, naming
    /// the field.
    pub fn check(&self) -> Result<(), String> {
        let finite3 = |name: &str, v: &[f64; 3]| match v.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(format!("{name} has a non-finite value {x}")),
            None => Ok(()),
        };
        let positive = |name: &str, v: f64, zero_ok: bool| {
            if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
                Ok(())
            } else {
                Err(format!("{name} must be finite and {}, got {v}", if zero_ok { ">= 0" } else { "> 0" }))
            }
        };
        let quaternion = |q: &[f64; 4]| {
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if q.iter().all(|x| x.is_finite()) && (n - 1.0).abs() <= QUATERNION_TOLERANCE {
                Ok(())
            } else {
                Err(format!("quaternion_xyzw must be a unit quaternion, got {q:?} (norm {n})"))
            }
        };
        match self {
            Obstacle::Box { center, size, quaternion_xyzw } => {
                finite3("center", center)?;
                for (axis, s) in size.iter().enumerate() {
                    positive(&format!("size[{axis}]"), *s, false)?;
                }
                quaternion(quaternion_xyzw)
            }
            Obstacle::Cylinder { center, radius, length, quaternion_xyzw } => {
                finite3("center", center)?;
                positive("radius", *radius, false)?;
                positive("length", *length, false)?;
                quaternion(quaternion_xyzw)
            }
            Obstacle::Capsule { center, radius, length, quaternion_xyzw } => {
                finite3("center", center)?;
                positive("radius", *radius, false)?;
                positive("length", *length, true)?;
                quaternion(quaternion_xyzw)
            }
            Obstacle::Sphere { center, radius } => {
                finite3("center", center)?;
                positive("radius", *radius, false)
            }
        }
    }

    /// The obstacle's centre (m).
    pub fn center(&self) -> [f64; 3] {
        match self {
            Obstacle::Box { center, .. }
            | Obstacle::Cylinder { center, .. }
            | Obstacle::Capsule { center, .. }
            | Obstacle::Sphere { center, .. } => *center,
        }
    }

    /// Its rotation, body to world (the quaternion normalized).
    pub fn rotation(&self) -> Matrix3<f64> {
        let q = match self {
            Obstacle::Box { quaternion_xyzw: q, .. }
            | Obstacle::Cylinder { quaternion_xyzw: q, .. }
            | Obstacle::Capsule { quaternion_xyzw: q, .. } => *q,
            Obstacle::Sphere { .. } => identity(),
        };
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix().into_inner()
    }

    /// The core and inflation of a checked obstacle.
    pub fn core(&self) -> Core {
        let r = self.rotation();
        let axes = [0, 1, 2].map(|i| [r[(0, i)], r[(1, i)], r[(2, i)]]);
        let (half, inflation, cylinder) = match *self {
            Obstacle::Box { size, .. } => (size.map(|s| 0.5 * s), 0.0, false),
            Obstacle::Cylinder { radius, length, .. } => ([radius, radius, 0.5 * length], 0.0, true),
            Obstacle::Capsule { radius, length, .. } => ([0.0, 0.0, 0.5 * length], radius, false),
            Obstacle::Sphere { radius, .. } => ([0.0; 3], radius, false),
        };
        Core { center: self.center(), axes, half, inflation, cylinder }
    }

    /// Points on the obstacle's surface, about `n` per unit of its parameter ranges: the
    /// brute-force reference the tests compare the closed-form distances with.
    pub fn surface_points(&self, n: usize) -> Vec<[f64; 3]> {
        let c = self.core();
        let to_world = |l: Vector3<f64>| {
            let w = self.rotation() * l;
            [w.x + c.center[0], w.y + c.center[1], w.z + c.center[2]]
        };
        let mut out = Vec::new();
        let steps = |k: usize| (0..=n).map(move |i| -1.0 + 2.0 * i as f64 / n as f64).map(move |t| (k, t));
        match *self {
            Obstacle::Box { size, .. } => {
                let h = size.map(|s| 0.5 * s);
                for face in 0..3 {
                    for sign in [-1.0, 1.0] {
                        for (_, a) in steps(0) {
                            for (_, b) in steps(0) {
                                let mut l = [0.0; 3];
                                l[face] = sign * h[face];
                                l[(face + 1) % 3] = a * h[(face + 1) % 3];
                                l[(face + 2) % 3] = b * h[(face + 2) % 3];
                                out.push(to_world(Vector3::from(l)));
                            }
                        }
                    }
                }
            }
            Obstacle::Cylinder { radius, length, .. } | Obstacle::Capsule { radius, length, .. } => {
                let capsule = matches!(self, Obstacle::Capsule { .. });
                let h = 0.5 * length;
                for i in 0..4 * n {
                    let phi = i as f64 / (4 * n) as f64 * std::f64::consts::TAU;
                    for (_, t) in steps(0) {
                        out.push(to_world(Vector3::new(radius * phi.cos(), radius * phi.sin(), t * h)));
                    }
                    for j in 0..=n {
                        let s = j as f64 / n as f64;
                        for sign in [-1.0, 1.0] {
                            let l = if capsule {
                                // A hemisphere: polar angle from the cap's pole.
                                let theta = s * std::f64::consts::FRAC_PI_2;
                                Vector3::new(
                                    radius * theta.sin() * phi.cos(),
                                    radius * theta.sin() * phi.sin(),
                                    sign * (h + radius * theta.cos()),
                                )
                            } else {
                                Vector3::new(radius * s * phi.cos(), radius * s * phi.sin(), sign * h)
                            };
                            out.push(to_world(l));
                        }
                    }
                }
            }
            Obstacle::Sphere { radius, .. } => {
                for i in 0..4 * n {
                    let phi = i as f64 / (4 * n) as f64 * std::f64::consts::TAU;
                    for j in 0..=2 * n {
                        let theta = j as f64 / (2 * n) as f64 * std::f64::consts::PI;
                        out.push(to_world(Vector3::new(
                            radius * theta.sin() * phi.cos(),
                            radius * theta.sin() * phi.sin(),
                            radius * theta.cos(),
                        )));
                    }
                }
            }
        }
        out
    }
}
