//! Property test: time scaling never exceeds a limit where it imposes them (uniform T* at its
//! samples, with the torque margin; TOPP-RA at its grid points).
#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once
use flashplan_control::timing::{time_scale, TimingError, TimingSamples, DEFAULT_SAMPLES};
use flashplan_control::topp::{topp, ToppLimits};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::{rnea, DynamicsWorkspace};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use proptest::prelude::*;

#[path = "../../../tests/support/fixed_cases.rs"]
mod support;
use support::fixed_cases;

fn config(robot: &RobotModel, u: &[f64]) -> JointVector {
    // The middle 60 % of each joint's range, where gravity stays within the torque limits.
    std::array::from_fn(|j| {
        let (lo, hi) = (robot.joints[j].lower, robot.joints[j].upper);
        lo + (hi - lo) * (0.2 + 0.6 * u[j])
    })
}

proptest! {
    #![proptest_config(fixed_cases(48))]

    #[test]
    fn scaled_and_time_optimal_trajectories_stay_within_the_limits(
        points in prop::collection::vec(prop::collection::vec(0.0..=1.0f64, 7), 2..6),
        alpha in 0.5..=1.0f64,
        spline in any::<bool>(),
    ) {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let path: Vec<JointVector> = points.iter().map(|u| config(&robot, u)).collect();
        let kind = if spline { CurveKind::Spline } else { CurveKind::Polyline };
        let curve = ExecutedCurve::through(kind, &path).unwrap();
        let mut ws = DynamicsWorkspace::default();
        // A curve whose gravity load alone exceeds alpha times a limit has no T* (an error).
        let scaled = time_scale(&robot, &curve, alpha, &mut ws);
        prop_assume!(!matches!(scaled, Err(TimingError::GravityExceedsLimit { .. })));
        let scaled = scaled.unwrap();
        let samples = TimingSamples::new(&robot, &curve, DEFAULT_SAMPLES, &mut ws).unwrap();
        let t = scaled.t_star;
        prop_assume!(t > 0.0);
        for &s in &samples.s {
            let (q, dq, ddq) = curve.evaluate(s);
            let qd: JointVector = std::array::from_fn(|j| dq[j] / t);
            let qdd: JointVector = std::array::from_fn(|j| ddq[j] / (t * t));
            let tau = rnea(&robot, &mut ws, &q, &qd, &qdd);
            for j in 0..7 {
                prop_assert!(tau[j].abs() <= alpha * robot.effort_limits[j] * (1.0 + 1e-9), "torque {} at s {}", j, s);
                prop_assert!(qd[j].abs() <= robot.velocity_limits[j] * (1.0 + 1e-9), "velocity {} at s {}", j, s);
            }
        }
        let limits = ToppLimits { torque_fraction: alpha, ..ToppLimits::default() };
        let profile = topp(&robot, &curve, &limits, 0.0, &mut ws);
        prop_assert!(profile.is_ok(), "TOPP-RA fails where uniform scaling succeeds: {:?}", profile.err());
        let profile = profile.unwrap();
        for (i, &s) in profile.s.iter().enumerate() {
            let sd = profile.x[i].max(0.0).sqrt();
            let (_, dq, _) = curve.evaluate(s);
            for j in 0..7 {
                prop_assert!((dq[j] * sd).abs() <= robot.velocity_limits[j] * (1.0 + 1e-6), "TOPP velocity {} at s {}", j, s);
            }
        }
        prop_assert!(profile.duration() <= t * (1.0 + 1e-6) || profile.duration() <= t + 1e-3);
    }
}
