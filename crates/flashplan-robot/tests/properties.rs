//! Property test: the end-effector Jacobian against finite differences of forward kinematics.
#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once
use flashplan_robot::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use nalgebra::Matrix3;
use proptest::prelude::*;

#[path = "../../../tests/support/fixed_cases.rs"]
mod support;
use support::fixed_cases;

fn pose(robot: &RobotModel, q: &JointVector) -> (nalgebra::Vector3<f64>, Matrix3<f64>) {
    let mut poses = FramePoses::default();
    forward_kinematics(robot, q, &mut poses);
    let p = end_effector_pose(robot, &poses);
    (p.position, p.rotation)
}

proptest! {
    #![proptest_config(fixed_cases(128))]

    #[test]
    fn the_jacobian_is_the_derivative_of_forward_kinematics(u in prop::collection::vec(0.0..=1.0f64, 7)) {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let q: JointVector = std::array::from_fn(|j| robot.joints[j].lower + (robot.joints[j].upper - robot.joints[j].lower) * u[j]);
        let mut poses = FramePoses::default();
        forward_kinematics(&robot, &q, &mut poses);
        let jac = end_effector_jacobian(&robot, &poses);
        let h = 1e-6;
        for j in 0..7 {
            let (mut plus, mut minus) = (q, q);
            plus[j] += h;
            minus[j] -= h;
            let ((pp, rp), (pm, rm)) = (pose(&robot, &plus), pose(&robot, &minus));
            let linear = (pp - pm) / (2.0 * h);
            // Angular velocity: the skew part of dR R^T.
            let (_, r) = pose(&robot, &q);
            let w = ((rp - rm) / (2.0 * h)) * r.transpose();
            let angular = nalgebra::Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) * 0.5;
            for i in 0..3 {
                prop_assert!((jac[(i, j)] - linear[i]).abs() < 1e-6, "linear row {} joint {}: {} vs {}", i, j, jac[(i, j)], linear[i]);
                prop_assert!((jac[(3 + i, j)] - angular[i]).abs() < 1e-6, "angular row {} joint {}", i, j);
            }
        }
    }
}
