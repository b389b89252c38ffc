//! FlashPlan: motion planning for time-critical manipulation with a 7-DoF Franka Panda.
//!
//! The crates of the workspace, in the order data flows through them, and a [`prelude`] with
//! what planning a query needs:
//!
//! ```
//! use flashplan::prelude::*;
//!
//! let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper)?;
//! let scene = Scene::new(vec![AlignedBox { center: [0.5, 0.0, 0.4], size: [0.1, 0.6, 0.1] }], -0.05)?;
//! let checker = CollisionChecker::new(&robot, &scene)?;
//! let mut planner = VerifiedPlanner::new(&ModelSource::Embedded, &robot, 2e-3)?; // the shipped model
//! let (q_init, q_goal) = ([0.0, -0.8, 0.0, -2.4, 0.0, 1.6, 0.8], [1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8]);
//! let plan = planner.plan(&checker, &q_init, &q_goal, &PlanRequest::default())?;
//! let profile = topp(&robot, &plan.executed()?, &ToppLimits::default(), 0.0, &mut DynamicsWorkspace::default())?;
//! assert!(plan.success && plan.executed()?.is_valid(&checker) && profile.duration() > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub use flashplan_control as control;
pub use flashplan_experiments as experiments;
pub use flashplan_learned as learned;
pub use flashplan_planning as planning;
pub use flashplan_robot as robot;
pub use flashplan_scene as scene;
pub use flashplan_sim as sim;

pub mod view;

/// What planning, timing and simulating a query needs.
pub mod prelude {
    pub use flashplan_control::controller::{ControlMode, Controller, Gains};
    pub use flashplan_control::topp::{topp, ToppLimits, ToppProfile};
    pub use flashplan_learned::{LearnedPlanner, ModelSource, VerifiedPlanner};
    pub use flashplan_planning::path::ExecutedCurve;
    pub use flashplan_planning::{PlanRequest, PlanResult, QueryPlanner, Termination};
    pub use flashplan_robot::dynamics::DynamicsWorkspace;
    pub use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
    pub use flashplan_scene::{AlignedBox, CollisionChecker, Scene};
    pub use flashplan_sim::{ArmSimulator, StepEvent, DEFAULT_DT};

    /// Any planner by name: `flashplan`, `flashplan-verified` (the embedded model) or a
    /// classical one (`rrtconnect`, `prm`, ...).
    pub fn planner_by_name(
        name: &str,
        robot: &RobotModel,
    ) -> Result<Box<dyn QueryPlanner>, flashplan_learned::NetworkError> {
        flashplan_learned::planner_by_name(name, &flashplan_learned::LearnedOptions::default(), robot)
    }
}
