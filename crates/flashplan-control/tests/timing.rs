//! Time scaling: monotone Phi, tightness of T*, closed form on a single-joint move, agreement of
//! the exact solution with the paper's binary search, and errors.
use flashplan_control::timing::{
    time_scale, time_scale_bisection, Binding, TimingError, TimingSamples, DEFAULT_SAMPLES,
};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::{crba, DynamicsWorkspace};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use nalgebra::Vector3;

fn model() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

const A: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const B: JointVector = [1.2, -0.2, 0.4, -1.2, 0.5, 1.6, -0.3];
const C: JointVector = [0.4, 0.6, -0.5, -2.2, 0.3, 2.4, 1.0];

#[test]
fn phi_is_monotone_and_t_star_is_tight() {
    let m = model();
    let mut ws = DynamicsWorkspace::default();
    for kind in [CurveKind::Spline, CurveKind::Polyline] {
        let curve = ExecutedCurve::through(kind, &[A, C, B]).unwrap();
        let samples = TimingSamples::new(&m, &curve, DEFAULT_SAMPLES, &mut ws).unwrap();
        let mut last = f64::INFINITY;
        for k in 1..200 {
            let phi = samples.phi(&m, 0.05 * k as f64);
            assert!(phi <= last + 1e-12, "{kind:?}: Phi not monotone");
            last = phi;
        }
        let r = time_scale(&m, &curve, 1.0, &mut ws).unwrap();
        assert!(r.t_star > 0.0);
        assert!(samples.phi(&m, r.t_star) <= 1.0 + 1e-9);
        if r.binding == Binding::Torque {
            assert!(samples.phi(&m, 0.99 * r.t_star) > 1.0, "{kind:?}: T* is not the smallest");
        } else {
            // Velocity binds: going faster breaks the joint's velocity limit.
            let j = r.binding_joint - 1;
            let peak = samples.dq.iter().map(|d| d[j].abs()).fold(0.0, f64::max);
            assert!(peak / (0.99 * r.t_star) > m.velocity_limits[j]);
        }
        let bisect = time_scale_bisection(&samples, &m, 1.0, 1e-9).unwrap();
        assert!((bisect - r.t_star).abs() <= 1e-6 * r.t_star, "{kind:?}: bisection {bisect} vs exact {}", r.t_star);
        // A safety margin slows the motion down.
        let slow = time_scale(&m, &curve, 0.8, &mut ws).unwrap();
        assert!(slow.t_torque > r.t_torque);
    }
}

#[test]
fn single_joint_move_matches_the_closed_form() {
    // Without gravity, joint 1 alone: tau_1 = M_11 q1'' / T^2 (M_11 does not depend on q1, so
    // there is no Coriolis term on joint 1). The quintic rest-to-rest law has
    // max |p''| = 10 / sqrt(3) and max |p'| = 15 / 8.
    let mut m = model();
    m.gravity = Vector3::zeros();
    let mut ws = DynamicsWorkspace::default();
    let delta = 2.5;
    let mut b = A;
    b[0] += delta;
    let curve = ExecutedCurve::through(CurveKind::Polyline, &[A, b]).unwrap();
    let m11 = crba(&m, &mut ws, &A)[(0, 0)];
    let t_torque = (m11 * delta * 10.0 / 3f64.sqrt() / m.effort_limits[0]).sqrt();
    let t_velocity = 15.0 / 8.0 * delta / m.velocity_limits[0];
    let r = time_scale(&m, &curve, 1.0, &mut ws).unwrap();
    assert!((r.t_velocity - t_velocity).abs() < 1e-3 * t_velocity, "{} vs {t_velocity}", r.t_velocity);
    // Joint 1's torque bound; other joints feel only reaction torques of this move.
    let samples = TimingSamples::new(&m, &curve, 2000, &mut ws).unwrap();
    let x_joint1 = samples.a.iter().map(|a| a[0].abs()).fold(0.0, f64::max) / m.effort_limits[0];
    let t_joint1 = x_joint1.sqrt();
    assert!((t_joint1 - t_torque).abs() < 1e-4 * t_torque, "{t_joint1} vs {t_torque}");
    assert!(r.t_star >= t_velocity.max(t_torque) * (1.0 - 1e-3));
}

#[test]
fn gravity_beyond_the_limits_and_bad_inputs_are_errors() {
    let mut m = model();
    m.effort_limits = [1.0; 7];
    let mut ws = DynamicsWorkspace::default();
    let curve = ExecutedCurve::through(CurveKind::Spline, &[A, B]).unwrap();
    assert!(matches!(time_scale(&m, &curve, 1.0, &mut ws), Err(TimingError::GravityExceedsLimit { .. })));
    let m = model();
    assert!(matches!(time_scale(&m, &curve, 0.0, &mut ws), Err(TimingError::InvalidMargin(_))));
    assert!(matches!(TimingSamples::new(&m, &curve, 1, &mut ws), Err(TimingError::TooFewSamples(1))));
    // A curve that does not move takes no time.
    let still = ExecutedCurve::through(CurveKind::Spline, &[A, A]).unwrap();
    let r = time_scale(&m, &still, 1.0, &mut ws).unwrap();
    assert_eq!(r.t_star, 0.0);
    assert_eq!(r.binding, Binding::None);
}

#[test]
fn k_is_converged() {
    // T* changes by less than 0.5 % from K to 2K at the default K.
    let m = model();
    for path in [vec![A, B], vec![A, C, B], vec![C, A]] {
        let curve = ExecutedCurve::through(CurveKind::Spline, &path).unwrap();
        let t = |k| {
            TimingSamples::new(&m, &curve, k, &mut DynamicsWorkspace::default()).unwrap().solve(&m, 1.0).unwrap().t_star
        };
        let (a, b) = (t(DEFAULT_SAMPLES), t(2 * DEFAULT_SAMPLES));
        assert!((a - b).abs() < 0.005 * b, "{a} vs {b}");
    }
}
