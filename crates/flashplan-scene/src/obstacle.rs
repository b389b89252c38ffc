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
