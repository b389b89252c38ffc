//! The constant robot model: joints, merged rigid bodies, end-effector frame, limits, spheres.
use nalgebra::{Matrix3, Vector3};

use crate::description::{EndEffector, LimitProfile};
use crate::error::RobotError;
use crate::spatial::Pose;
use crate::{JointVector, DOF};

/// A revolute joint about its own z axis.
#[derive(Debug, Clone)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Pose of the joint frame in the previous moving frame at q = 0 (fixed joints folded in).
    pub origin: Pose,
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// When the origin rotation is a signed permutation (as every Panda joint's is: 0 or
    /// +-90 deg about x), column j of it is `sign * e_index`: FK then permutes columns instead of
    /// multiplying matrices.
    pub signed_permutation: Option<[(usize, f64); 3]>,
}

impl Joint {
    /// A joint, with its signed-permutation shortcut detected.
    pub fn new(name: String, origin: Pose, lower: f64, upper: f64) -> Joint {
        let r = origin.rotation;
        let mut perm = [(0usize, 0.0f64); 3];
        let mut ok = true;
        for (j, slot) in perm.iter_mut().enumerate() {
            let col = r.column(j);
            match (0..3).find(|&i| (col[i].abs() - 1.0).abs() < 1e-12) {
                Some(i) if (0..3).all(|k| k == i || col[k].abs() < 1e-12) => *slot = (i, col[i].signum()),
                _ => ok = false,
            }
        }
        Joint { name, origin, lower, upper, signed_permutation: ok.then_some(perm) }
    }
}

/// The rigid body moved by one joint: its link plus every link fixed to it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Body {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of the joint frame.
    pub inertia: Matrix3<f64>,
}

impl Body {
    /// Combines (mass, com, inertia about com) parts expressed in one frame.
    pub fn merge(parts: &[(f64, Vector3<f64>, Matrix3<f64>)]) -> Body {
        let mass: f64 = parts.iter().map(|p| p.0).sum();
        if mass <= 0.0 {
            return Body::default();
        }
        let com = parts.iter().fold(Vector3::zeros(), |acc, p| acc + p.1 * p.0) / mass;
        let inertia = parts.iter().fold(Matrix3::zeros(), |acc, (m, c, i)| {
            let d = c - com;
            acc + i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m
        });
        Body { mass, com, inertia }
    }
}

/// A collision sphere fixed to a moving frame (0 = base, i = after joint i).
#[derive(Debug, Clone, Copy)]
pub struct CollisionSphere {
    /// The moving frame the sphere is fixed to.
    pub frame: usize,
    /// Centre in that frame.
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Index into [`RobotModel::collision_groups`] (the URDF link that owns the sphere).
    pub group: usize,
}

/// The Panda with one end effector and one limit profile. Constant once loaded.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The URDF robot name.
    pub name: String,
    /// The end effector mounted on the flange.
    pub end_effector: EndEffector,
    /// Which velocity and torque limits apply.
    pub limit_profile: LimitProfile,
    /// The seven revolute joints, base to flange.
    pub joints: [Joint; DOF],
    /// The body each joint moves (link plus fixed links, the end effector in the last).
    pub bodies: [Body; DOF],
    /// Gravity in the world (base) frame.
    pub gravity: Vector3<f64>,
    /// `panda_link8` (flange) in the frame of joint 7.
    pub flange: Pose,
    /// The end-effector frame in the frame of joint 7.
    pub tip: Pose,
    /// Joint speed limits (rad/s) of the limit profile.
    pub velocity_limits: JointVector,
    /// Joint torque limits (Nm) of the limit profile.
    pub effort_limits: JointVector,
    /// The collision spheres of every link (SPEC 2).
    pub spheres: Vec<CollisionSphere>,
    /// The URDF link name of each collision group.
    pub collision_groups: Vec<String>,
    /// Pairs of collision groups checked for self-collision.
    pub self_collision_pairs: Vec<(usize, usize)>,
    /// The pairs of `self_collision_pairs` proved at load never to touch within the position
    /// limits ([`crate::separation`]), with the smallest clearance the proof saw (m): collision
    /// verdicts skip them (contacts, clearance and penetration still measure them).
    pub separated_self_pairs: Vec<((usize, usize), f64)>,
    /// A collision-free configuration well inside the limits (the Panda's usual ready pose).
    pub ready_configuration: JointVector,
    /// Floor height for this model: just below the lowest base sphere (SPEC 2).
    pub default_floor_z: f64,
    /// Non-fatal findings while loading (e.g. physically inconsistent inertias).
    pub warnings: Vec<String>,
}

impl RobotModel {
    /// The lower position limits of the seven joints.
    pub fn lower_limits(&self) -> JointVector {
        std::array::from_fn(|i| self.joints[i].lower)
    }

    /// The upper position limits of the seven joints.
    pub fn upper_limits(&self) -> JointVector {
        std::array::from_fn(|i| self.joints[i].upper)
    }

    /// True when every joint is finite and within its position limits (inclusive).
    pub fn within_limits(&self, q: &JointVector) -> bool {
        q.iter().zip(&self.joints).all(|(v, j)| *v >= j.lower && *v <= j.upper)
    }

    /// Checks a configuration, naming `field` and the first bad joint in the error.
    pub fn check_configuration(&self, field: &str, q: &JointVector) -> Result<(), RobotError> {
        check_finite_vector(field, q)?;
        for (i, (v, j)) in q.iter().zip(&self.joints).enumerate() {
            if *v < j.lower || *v > j.upper {
                return Err(RobotError::InvalidInput {
                    field: field.to_string(),
                    problem: format!("joint {} = {v} outside limits [{}, {}]", i + 1, j.lower, j.upper),
                });
            }
        }
        Ok(())
    }

    /// Total moving mass (arm links 1-7 plus the end effector).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}

/// Rejects NaN and infinite entries, naming the field and joint.
pub fn check_finite_vector(field: &str, v: &[f64]) -> Result<(), RobotError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(RobotError::InvalidInput {
            field: field.to_string(),
            problem: format!("entry {} is {} (must be finite)", i + 1, v[i]),
        }),
        None => Ok(()),
    }
}

/// Converts a slice to a joint vector, naming `field` on a wrong length or a non-finite entry.
pub fn joint_vector(field: &str, v: &[f64]) -> Result<JointVector, RobotError> {
    let q: JointVector = v.try_into().map_err(|_| RobotError::InvalidInput {
        field: field.to_string(),
        problem: format!("expected {DOF} values, got {}", v.len()),
    })?;
    check_finite_vector(field, &q)?;
    Ok(q)
}

/// One body's mass properties in [`RobotInfo`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct BodyInfo {
    /// The joint that moves it.
    pub joint: String,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
}

/// A self-collision pair that never touches within the position limits (verdicts skip it).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SeparatedPair {
    /// The two collision groups.
    pub pair: [String; 2],
    /// Their smallest clearance over the limits box (m).
    pub min_clearance_m: f64,
}

/// The model's summary (`flashplan robot info`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobotInfo {
    /// The robot's name.
    pub name: String,
    /// The end effector.
    pub end_effector: &'static str,
    /// The limit profile.
    pub limits: &'static str,
    /// Mass of the moving bodies (kg).
    pub moving_mass_kg: f64,
    /// Each body's mass properties.
    pub bodies: Vec<BodyInfo>,
    /// Position limits per joint, [lower, upper] (rad).
    pub position_limits: Vec<[f64; 2]>,
    /// Velocity limits (rad/s).
    pub velocity_limits: JointVector,
    /// Effort limits (Nm).
    pub effort_limits: JointVector,
    /// Collision spheres.
    pub collision_spheres: usize,
    /// The collision groups.
    pub collision_groups: Vec<String>,
    /// Self-collision pairs checked.
    pub self_collision_pairs: usize,
    /// Pairs proved never to touch.
    pub separated_self_pairs: Vec<SeparatedPair>,
    /// The floor's height by default (m).
    pub default_floor_z: f64,
    /// The ready configuration (rad).
    pub ready_configuration: JointVector,
    /// What the model's files left questionable.
    pub warnings: Vec<String>,
}

impl RobotModel {
    /// The model's summary.
    pub fn info(&self) -> RobotInfo {
        let group = |k: usize| self.collision_groups[k].clone();
        RobotInfo {
            name: self.name.clone(),
            end_effector: self.end_effector.name(),
            limits: self.limit_profile.name(),
            moving_mass_kg: self.total_mass(),
            bodies: self
                .bodies
                .iter()
                .zip(&self.joints)
                .map(|(b, j)| BodyInfo { joint: j.name.clone(), mass: b.mass, com: [b.com.x, b.com.y, b.com.z] })
                .collect(),
            position_limits: self.joints.iter().map(|j| [j.lower, j.upper]).collect(),
            velocity_limits: self.velocity_limits,
            effort_limits: self.effort_limits,
            collision_spheres: self.spheres.len(),
            collision_groups: self.collision_groups.clone(),
            self_collision_pairs: self.self_collision_pairs.len(),
            separated_self_pairs: self
                .separated_self_pairs
                .iter()
                .map(|&((a, b), clearance)| SeparatedPair { pair: [group(a), group(b)], min_clearance_m: clearance })
                .collect(),
            default_floor_z: self.default_floor_z,
            ready_configuration: self.ready_configuration,
            warnings: self.warnings.clone(),
        }
    }
}

impl RobotModel {
    /// The model with other position limits (e.g. a query file's `joint_limits`), each
    /// `[lower, upper]` finite with lower < upper; the self-collision pairs proved apart are
    /// proved again within them (wider limits may let a pair touch).
    pub fn with_position_limits(&self, limits: &[[f64; 2]]) -> Result<RobotModel, RobotError> {
        if limits.len() != DOF {
            return Err(RobotError::InvalidInput {
                field: "joint_limits".into(),
                problem: format!("expected {DOF} [lower, upper] pairs, got {}", limits.len()),
            });
        }
        let mut out = self.clone();
        for (i, (j, &[lo, hi])) in out.joints.iter_mut().zip(limits).enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(RobotError::InvalidInput {
                    field: format!("joint_limits[{i}]"),
                    problem: format!("expected finite lower < upper, got [{lo}, {hi}]"),
                });
            }
            (j.lower, j.upper) = (lo, hi);
        }
        out.separated_self_pairs =
            crate::separation::separated_pairs(&out.joints, &out.spheres, &out.self_collision_pairs);
        Ok(out)
    }
}
