//! The Franka Emika Panda as a constant [`RobotModel`] plus reusable workspaces, in the style of
//! Pinocchio: forward kinematics and the geometric Jacobian ([`kinematics`]), rigid-body dynamics
//! ([`dynamics`]: RNEA, CRBA, gravity, nonlinear effects, forward dynamics) and inverse
//! kinematics ([`ik`]); [`state`] reads dynamics inputs and evaluates the model at them. The model is loaded from the project's own URDF and configuration files
//! (embedded by default, see [`description`]); no robot-specific number lives in code.
//!
//! ```
//! use flashplan_robot::{RobotModel, EndEffector, LimitProfile, kinematics::FramePoses};
//! let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
//! let mut poses = FramePoses::default();
//! model.forward_kinematics(&model.ready_configuration, &mut poses);
//! let ee = model.end_effector_pose(&poses);
//! assert!(ee.position.norm() > 0.3);
//! ```

#![warn(missing_docs)]

pub mod description;
pub mod dynamics;
pub mod error;
pub mod ik;
pub mod kinematics;
pub mod model;
pub mod separation;
pub mod spatial;
pub mod state;

pub use description::{EndEffector, LimitProfile};
pub use error::RobotError;
pub use model::{Body, CollisionSphere, Joint, RobotModel};
pub use spatial::Pose;

/// Degrees of freedom of the Panda arm.
pub const DOF: usize = 7;
/// A joint-space vector (positions, velocities, accelerations or torques).
pub type JointVector = [f64; DOF];
/// The joint-space mass matrix.
pub type MassMatrix = nalgebra::SMatrix<f64, DOF, DOF>;
/// The 6 x 7 geometric Jacobian, linear rows first.
pub type Jacobian = nalgebra::SMatrix<f64, 6, DOF>;
