//! Loading the robot description: a URDF per end-effector variant plus `panda.json` (limit
//! profiles, self-collision pairs, ready configuration). The project's files under `robot/`
//! are embedded, so everything works without a data directory; [`RobotModel::from_files`]
//! loads a user's own copy.
use std::collections::HashMap;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::Deserialize;

use crate::error::RobotError;
use crate::model::{Body, CollisionSphere, Joint, RobotModel};
use crate::spatial::Pose;
use crate::{JointVector, DOF};

const PANDA_CONFIG: &str = include_str!("../../../robot/panda.json");
const PANDA_NONE: &str = include_str!("../../../robot/panda_none.urdf");
const PANDA_HAND: &str = include_str!("../../../robot/panda_hand.urdf");
const PANDA_CATCHER: &str = include_str!("../../../robot/panda_catcher.urdf");

/// What is mounted on the flange.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EndEffector {
    /// Bare flange; the end-effector frame is `panda_link8`.
    None,
    /// The Franka hand with fixed fingers (the sphere model's); frame `panda_hand_tcp`.
    Hand,
    /// The ball catcher of SPEC 1; frame `panda_catcher` (opening centre, z = opening normal).
    #[default]
    Catcher,
}

impl EndEffector {
    /// Every end effector, in the order of their names.
    pub const ALL: [EndEffector; 3] = [EndEffector::None, EndEffector::Hand, EndEffector::Catcher];
    /// The name used by the CLI, the files and the model cards (`none`, `hand`, `catcher`).
    pub fn name(self) -> &'static str {
        match self {
            EndEffector::None => "none",
            EndEffector::Hand => "hand",
            EndEffector::Catcher => "catcher",
        }
    }
}

impl fmt::Display for EndEffector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EndEffector {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        EndEffector::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| format!("unknown end effector `{s}` (valid: none, hand, catcher)"))
    }
}

/// Named velocity/torque limit profile (SPEC 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LimitProfile {
    /// The FlashPlan paper's limits (default): 2.62/3.14 rad/s, 87/20 Nm.
    #[default]
    Paper,
    /// Franka's published Panda limits: 2.175/2.61 rad/s, 87/12 Nm.
    Franka,
}

impl LimitProfile {
    /// The name used by the CLI, the files and the model cards (`paper`, `franka`).
    pub fn name(self) -> &'static str {
        match self {
            LimitProfile::Paper => "paper",
            LimitProfile::Franka => "franka",
        }
    }
}

impl fmt::Display for LimitProfile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LimitProfile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(LimitProfile::Paper),
            "franka" => Ok(LimitProfile::Franka),
            _ => Err(format!("unknown limit profile `{s}` (valid: paper, franka)")),
        }
    }
}

#[derive(Debug, Deserialize)]
struct RobotConfig {
    base_link: String,
    gravity: [f64; 3],
    end_effectors: HashMap<String, EndEffectorConfig>,
    limit_profiles: HashMap<String, LimitConfig>,
    ready_configuration: JointVector,
    floor_clearance: f64,
    self_collision_pairs: Vec<[String; 2]>,
}

#[derive(Debug, Deserialize)]
struct EndEffectorConfig {
    urdf: String,
    tip_link: String,
}

#[derive(Debug, Deserialize)]
struct LimitConfig {
    velocity: JointVector,
    effort: JointVector,
}

impl RobotModel {
    /// The project's embedded Panda description.
    pub fn panda(end_effector: EndEffector, limits: LimitProfile) -> Result<RobotModel, RobotError> {
        let urdf = match end_effector {
            EndEffector::None => PANDA_NONE,
            EndEffector::Hand => PANDA_HAND,
            EndEffector::Catcher => PANDA_CATCHER,
        };
        Self::from_strings(urdf, PANDA_CONFIG, end_effector, limits)
    }

    /// Loads `DIR/panda.json` and the URDF it names for `end_effector`.
    pub fn from_files(dir: &Path, end_effector: EndEffector, limits: LimitProfile) -> Result<RobotModel, RobotError> {
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|source| RobotError::Io { path: p.display().to_string(), source })
        };
        let config_text = read(&dir.join("panda.json"))?;
        let config: RobotConfig =
            serde_json::from_str(&config_text).map_err(|e| RobotError::Config(format!("panda.json: {e}")))?;
        let ee = config
            .end_effectors
            .get(end_effector.name())
            .ok_or_else(|| RobotError::Config(format!("panda.json: end_effectors has no `{end_effector}`")))?;
        let urdf = read(&dir.join(&ee.urdf))?;
        Self::from_strings(&urdf, &config_text, end_effector, limits)
    }

    /// Builds a model from URDF text and `panda.json` text.
    pub fn from_strings(
        urdf: &str,
        config: &str,
        end_effector: EndEffector,
        limits: LimitProfile,
    ) -> Result<RobotModel, RobotError> {
        let config: RobotConfig =
            serde_json::from_str(config).map_err(|e| RobotError::Config(format!("panda.json: {e}")))?;
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| RobotError::UrdfParse(e.to_string()))?;
        build(&robot, &config, end_effector, limits)
    }
}

/// Mass, centre of mass and inertia about it, in a moving frame.
type InertialPart = (f64, Vector3<f64>, Matrix3<f64>);

fn check_finite(element: &str, field: &str, values: &[f64]) -> Result<(), RobotError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(RobotError::description(element, field, format!("must be finite, got {v}"))),
        None => Ok(()),
    }
}

fn build(
    robot: &urdf_rs::Robot,
    config: &RobotConfig,
    end_effector: EndEffector,
    limits: LimitProfile,
) -> Result<RobotModel, RobotError> {
    let ee = config
        .end_effectors
        .get(end_effector.name())
        .ok_or_else(|| RobotError::Config(format!("end_effectors has no `{end_effector}`")))?;
    let profile = config
        .limit_profiles
        .get(limits.name())
        .ok_or_else(|| RobotError::Config(format!("limit_profiles has no `{limits}`")))?;
    for (field, v) in [("velocity", &profile.velocity), ("effort", &profile.effort)] {
        if v.iter().any(|x| !x.is_finite() || *x <= 0.0) {
            return Err(RobotError::Config(format!(
                "limit_profiles.{limits}.{field}: every limit must be finite and > 0"
            )));
        }
    }

    let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    if !links.contains_key(config.base_link.as_str()) {
        return Err(RobotError::description("robot", "link", format!("base link `{}` not found", config.base_link)));
    }
    if !links.contains_key(ee.tip_link.as_str()) {
        return Err(RobotError::description("robot", "link", format!("end-effector link `{}` not found", ee.tip_link)));
    }
    let mut joint_by_child: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        let element = format!("joint `{}`", j.name);
        if !links.contains_key(j.parent.link.as_str()) {
            return Err(RobotError::description(element, "parent", format!("unknown link `{}`", j.parent.link)));
        }
        if !links.contains_key(j.child.link.as_str()) {
            return Err(RobotError::description(element, "child", format!("unknown link `{}`", j.child.link)));
        }
        check_finite(&element, "origin.xyz", &j.origin.xyz.0)?;
        check_finite(&element, "origin.rpy", &j.origin.rpy.0)?;
        if joint_by_child.insert(j.child.link.as_str(), j).is_some() {
            return Err(RobotError::description(element, "child", format!("link `{}` has two parents", j.child.link)));
        }
    }

    // The chain from the tip back to the base; it must hold exactly DOF revolute joints.
    let mut chain = Vec::new();
    let mut link = ee.tip_link.as_str();
    while link != config.base_link {
        let j = joint_by_child.get(link).ok_or_else(|| {
            RobotError::description(format!("link `{link}`"), "parent", "not connected to the base link")
        })?;
        chain.push(*j);
        link = j.parent.link.as_str();
        if chain.len() > robot.joints.len() {
            return Err(RobotError::description("robot", "joint", "kinematic loop"));
        }
    }
    chain.reverse();

    // Frame of every link: (moving frame index, pose in that frame). Frame 0 is the base.
    let mut frame_of: HashMap<&str, (usize, Pose)> = HashMap::new();
    frame_of.insert(config.base_link.as_str(), (0, Pose::default()));
    let mut arm_joints: Vec<Joint> = Vec::new();
    let mut pending = Pose::default(); // fixed transforms since the last revolute joint
    for j in &chain {
        let element = format!("joint `{}`", j.name);
        let origin = Pose::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        match j.joint_type {
            urdf_rs::JointType::Revolute => {
                if j.axis.xyz.0 != [0.0, 0.0, 1.0] {
                    return Err(RobotError::description(
                        element,
                        "axis.xyz",
                        format!("only revolute joints about z (0 0 1) are supported, got {:?}", j.axis.xyz.0),
                    ));
                }
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if !lo.is_finite() || !hi.is_finite() || lo >= hi {
                    return Err(RobotError::description(
                        element,
                        "limit.lower/upper",
                        format!("need finite lower < upper, got [{lo}, {hi}]"),
                    ));
                }
                let o = pending.compose(&origin);
                arm_joints.push(Joint::new(j.name.clone(), o, lo, hi));
                pending = Pose::default();
                frame_of.insert(j.child.link.as_str(), (arm_joints.len(), Pose::default()));
            }
            urdf_rs::JointType::Fixed => {
                let (frame, parent_pose) = frame_of[j.parent.link.as_str()];
                let pose = parent_pose.compose(&origin);
                if frame != arm_joints.len() {
                    return Err(RobotError::description(element, "parent", "fixed joint off the chain order"));
                }
                pending = pose;
                frame_of.insert(j.child.link.as_str(), (frame, pose));
            }
            ref other => {
                return Err(RobotError::description(
                    element,
                    "type",
                    format!("unsupported joint type {other:?} on the arm chain"),
                ))
            }
        }
    }
    if arm_joints.len() != DOF {
        return Err(RobotError::description(
            "robot",
            "joint",
            format!("expected {DOF} revolute joints from base to tip, found {}", arm_joints.len()),
        ));
    }
    if frame_of[ee.tip_link.as_str()].0 != DOF {
        return Err(RobotError::description(
            format!("link `{}`", ee.tip_link),
            "parent",
            "tip must follow the last joint",
        ));
    }
    let tip_pose = frame_of[ee.tip_link.as_str()].1;

    // Links off the chain (hand, fingers) may hang on fixed joints only.
    let mut changed = true;
    while changed {
        changed = false;
        for j in &robot.joints {
            if frame_of.contains_key(j.child.link.as_str()) {
                continue;
            }
            if let Some(&(frame, parent_pose)) = frame_of.get(j.parent.link.as_str()) {
                if j.joint_type != urdf_rs::JointType::Fixed {
                    return Err(RobotError::description(
                        format!("joint `{}`", j.name),
                        "type",
                        "only fixed joints may branch off the arm chain",
                    ));
                }
                let pose = parent_pose.compose(&Pose::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0));
                frame_of.insert(j.child.link.as_str(), (frame, pose));
                changed = true;
            }
        }
    }

    // Merge every link's inertial into its moving frame's body (as Pinocchio does with fixed joints).
    let mut warnings = Vec::new();
    let mut parts: Vec<Vec<InertialPart>> = vec![Vec::new(); DOF + 1];
    let mut spheres = Vec::new();
    let mut groups: Vec<String> = Vec::new();
    for l in &robot.links {
        let Some(&(frame, pose)) = frame_of.get(l.name.as_str()) else {
            return Err(RobotError::description(
                format!("link `{}`", l.name),
                "parent",
                "not connected to the base link",
            ));
        };
        let element = format!("link `{}`", l.name);
        let inertial = &l.inertial;
        let m = inertial.mass.value;
        if !m.is_finite() || m < 0.0 {
            return Err(RobotError::description(
                &element,
                "inertial.mass",
                format!("must be finite and >= 0, got {m}"),
            ));
        }
        check_finite(&element, "inertial.origin.xyz", &inertial.origin.xyz.0)?;
        check_finite(&element, "inertial.origin.rpy", &inertial.origin.rpy.0)?;
        let i = &inertial.inertia;
        check_finite(&element, "inertial.inertia", &[i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz])?;
        let inertia = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        let eig = SymmetricEigen::new(inertia).eigenvalues;
        if eig.iter().any(|&e| e < -1e-12) {
            return Err(RobotError::description(
                &element,
                "inertial.inertia",
                format!("not positive semi-definite (eigenvalues {eig:?})"),
            ));
        }
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        let tol = 1e-12;
        if m > 0.0 && (a + b < c - tol || a + c < b - tol || b + c < a - tol) {
            warnings.push(format!(
                "link `{}`: inertia principal moments ({a:.5}, {b:.5}, {c:.5}) violate the triangle inequality \
                 (physically inconsistent, kept as published)",
                l.name
            ));
        }
        let inertial_pose = pose.compose(&Pose::from_xyz_rpy(inertial.origin.xyz.0, inertial.origin.rpy.0));
        if m > 0.0 || inertia.abs().max() > 0.0 {
            let r = inertial_pose.rotation;
            parts[frame].push((m, inertial_pose.position, r * inertia * r.transpose()));
        }
        if !l.collision.is_empty() {
            let group = groups.len();
            groups.push(l.name.clone());
            for (k, col) in l.collision.iter().enumerate() {
                let urdf_rs::Geometry::Sphere { radius } = col.geometry else {
                    return Err(RobotError::description(
                        &element,
                        format!("collision[{k}].geometry"),
                        "only spheres are supported in the collision model",
                    ));
                };
                check_finite(&element, &format!("collision[{k}].origin.xyz"), &col.origin.xyz.0)?;
                if !radius.is_finite() || radius <= 0.0 {
                    return Err(RobotError::description(
                        &element,
                        format!("collision[{k}].geometry.sphere.radius"),
                        format!("must be > 0, got {radius}"),
                    ));
                }
                let center = pose.transform_point(&Vector3::from(col.origin.xyz.0));
                spheres.push(CollisionSphere { frame, center, radius, group });
            }
        }
    }
    let bodies: Vec<Body> = parts[1..].iter().map(|p| Body::merge(p)).collect();

    let mut self_collision_pairs = Vec::new();
    for [a, b] in &config.self_collision_pairs {
        let ga = groups.iter().position(|g| g == a);
        let gb = groups.iter().position(|g| g == b);
        // Pairs naming links of another end effector do not apply to this variant.
        if let (Some(x), Some(y)) = (ga, gb) {
            self_collision_pairs.push((x, y));
        }
    }
    let gravity = Vector3::from(config.gravity);
    check_finite("panda.json", "gravity", &config.gravity)?;

    let joints: [Joint; DOF] = arm_joints.try_into().expect("length checked above");
    let ready = config.ready_configuration;
    for (i, j) in joints.iter().enumerate() {
        if !(ready[i] >= j.lower && ready[i] <= j.upper) {
            return Err(RobotError::Config(format!(
                "ready_configuration[{i}] = {} outside the limits of {}",
                ready[i], j.name
            )));
        }
    }
    let separated_self_pairs = crate::separation::separated_pairs(&joints, &spheres, &self_collision_pairs);
    let flange = frame_of.get("panda_link8").map(|&(_, p)| p).unwrap_or_default();
    let base_min_z =
        spheres.iter().filter(|s| s.frame == 0).map(|s| s.center.z - s.radius).fold(f64::INFINITY, f64::min);
    let default_floor_z = if base_min_z.is_finite() { base_min_z.min(0.0) - config.floor_clearance } else { 0.0 };

    Ok(RobotModel {
        name: robot.name.clone(),
        end_effector,
        limit_profile: limits,
        joints,
        bodies: bodies.try_into().expect("DOF bodies"),
        gravity,
        flange,
        tip: tip_pose,
        velocity_limits: profile.velocity,
        effort_limits: profile.effort,
        spheres,
        collision_groups: groups,
        self_collision_pairs,
        separated_self_pairs,
        ready_configuration: ready,
        default_floor_z,
        warnings,
    })
}
