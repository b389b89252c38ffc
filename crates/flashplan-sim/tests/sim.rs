//! Simulator: energy conservation, a falling arm against a fine-step ABA reference, PD tracking
//! at the catcher, ballistics, collisions and joint limits.
use flashplan_control::controller::DEFAULT_BANDWIDTH;
use flashplan_control::{ControlMode, Controller, Gains};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};
use flashplan_sim::{ArmSimulator, Ball, StepEvent, DEFAULT_DT};
use nalgebra::Vector3;

fn model() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

const Q0: JointVector = [0.2, 0.1, -0.3, -1.6, 0.4, 1.8, 0.5];

#[test]
fn kinetic_energy_is_conserved_without_gravity_and_torque() {
    let mut m = model();
    m.gravity = Vector3::zeros();
    let qd = [0.3, -0.2, 0.25, 0.2, -0.3, 0.25, 0.4];
    let mut sim = ArmSimulator::new(m, Q0, qd, DEFAULT_DT).unwrap();
    let e0 = sim.kinetic_energy();
    for _ in 0..1000 {
        assert_eq!(sim.step(&[0.0; 7], None).unwrap(), StepEvent::Ok);
    }
    let e1 = sim.kinetic_energy();
    assert!(((e1 - e0) / e0).abs() < 1e-6, "energy drift {}", (e1 - e0) / e0);
    assert!((sim.time - 1.0).abs() < 1e-9);
}

#[test]
fn falling_arm_matches_a_fine_step_reference() {
    let m = model();
    let mut sim = ArmSimulator::new(m.clone(), Q0, [0.0; 7], DEFAULT_DT).unwrap();
    let mut reference = ArmSimulator::new(m, Q0, [0.0; 7], DEFAULT_DT / 20.0).unwrap();
    for _ in 0..200 {
        sim.step(&[0.0; 7], None).unwrap();
        for _ in 0..20 {
            reference.step(&[0.0; 7], None).unwrap();
        }
    }
    let err = sim.q.iter().zip(&reference.q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let moved = sim.q.iter().zip(&Q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved > 0.05, "the unactuated arm falls ({moved} rad in 0.2 s)");
    assert!(err < 1e-6, "1 kHz RK4 vs 20 kHz reference: {err} rad");
}

#[test]
fn computed_torque_tracks_a_slow_trajectory_within_a_millimetre() {
    let m = model();
    let goal: JointVector = [0.8, 0.3, -0.1, -1.9, 0.6, 2.1, 0.9];
    let curve = ExecutedCurve::through(CurveKind::Spline, &[Q0, goal]).unwrap();
    let duration = 6.0;
    let mut sim = ArmSimulator::new(m.clone(), Q0, [0.0; 7], DEFAULT_DT).unwrap();
    let mut ctrl = Controller::new(
        Gains::for_model(&m, DEFAULT_BANDWIDTH),
        ControlMode::ComputedTorque { bandwidth: DEFAULT_BANDWIDTH },
    );
    let mut poses = FramePoses::default();
    let ee = |q: &JointVector, poses: &mut FramePoses| {
        forward_kinematics(&m, q, poses);
        end_effector_pose(&m, poses).position
    };
    let mut worst: f64 = 0.0;
    let steps = (duration / DEFAULT_DT) as usize;
    for k in 0..steps {
        let s = k as f64 / steps as f64;
        let (q_d, dq, ddq) = curve.evaluate(s);
        let qd_d: JointVector = std::array::from_fn(|i| dq[i] / duration);
        let qdd_d: JointVector = std::array::from_fn(|i| ddq[i] / (duration * duration));
        let tau = ctrl.torque(&m, &sim.q, &sim.qd, &q_d, &qd_d, &qdd_d);
        sim.step(&tau, None).unwrap();
        let (q_next, _, _) = curve.evaluate((k + 1) as f64 / steps as f64);
        worst = worst.max((ee(&sim.q, &mut poses) - ee(&q_next, &mut poses)).norm());
    }
    assert!(worst < 1e-3, "tracking error {worst} m");
}

#[test]
fn torques_saturate_at_the_profile_limits() {
    let m = model();
    let mut ctrl = Controller::new(Gains::for_model(&m, DEFAULT_BANDWIDTH), ControlMode::PdGravity);
    let far: JointVector = std::array::from_fn(|i| Q0[i] + 1.0);
    let tau = ctrl.torque(&m, &Q0, &[0.0; 7], &far, &[0.0; 7], &[0.0; 7]);
    for (t, limit) in tau.iter().zip(&m.effort_limits) {
        assert!(t.abs() <= limit + 1e-12);
    }
    assert_eq!(tau[0], m.effort_limits[0]);
}

#[test]
fn ballistics_are_exact() {
    let from = [4.5, 0.2, 1.1];
    let to = [0.5, -0.1, 0.55];
    let (v, t) = Ball::launch_velocity(from, to, -7.0, 9.81).unwrap();
    let ball = Ball::new(from, v);
    let (p, vel) = ball.state(t);
    for i in 0..3 {
        assert!((p[i] - to[i]).abs() < 1e-12);
    }
    assert!((t - 4.0 / 7.0).abs() < 1e-15);
    assert!((vel[2] - (v[2] - 9.81 * t)).abs() < 1e-12);
    assert!(Ball::launch_velocity(from, to, 7.0, 9.81).is_none(), "thrown away from the plane");
}

#[test]
fn collisions_and_joint_limits_are_detected() {
    let m = model();
    // A box right under the catcher: letting the arm fall ends in a collision.
    let mut poses = FramePoses::default();
    forward_kinematics(&m, &Q0, &mut poses);
    let p = end_effector_pose(&m, &poses).position;
    let scene =
        Scene::new(vec![AlignedBox { center: [p.x, p.y, p.z - 0.2], size: [0.4, 0.4, 0.1] }], m.default_floor_z)
            .unwrap();
    let checker = CollisionChecker::new(&m, &scene).unwrap();
    assert!(checker.is_valid(&Q0));
    let mut sim = ArmSimulator::new(m.clone(), Q0, [0.0; 7], DEFAULT_DT).unwrap();
    let mut hit = false;
    for _ in 0..2000 {
        if sim.step(&[0.0; 7], Some(&checker)).unwrap() == StepEvent::Collision {
            hit = true;
            break;
        }
    }
    assert!(hit, "the falling arm must hit the box");

    let mut q = Q0;
    q[0] = m.joints[0].upper - 1e-3;
    let mut sim = ArmSimulator::new(m.clone(), q, [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], DEFAULT_DT).unwrap();
    let mut limit = None;
    for _ in 0..10 {
        if let StepEvent::JointLimit { joint } = sim.step(&[0.0; 7], None).unwrap() {
            limit = Some(joint);
            break;
        }
    }
    assert_eq!(limit, Some(1));
    assert_eq!(sim.q[0], m.joints[0].upper);
    assert_eq!(sim.qd[0], 0.0);
    assert!(ArmSimulator::new(m.clone(), Q0, [0.0; 7], 0.0).is_err());
    assert!(sim.step(&[f64::NAN; 7], None).is_err());
}

#[test]
fn pd_with_gravity_compensation_holds_and_reaches_a_setpoint() {
    // Regulation with plain PD + gravity compensation, gains for a 10 rad/s bandwidth.
    let m = model();
    let target: JointVector = std::array::from_fn(|i| Q0[i] + 0.05);
    let mut sim = ArmSimulator::new(m.clone(), Q0, [0.0; 7], DEFAULT_DT).unwrap();
    let mut ctrl = Controller::new(Gains::for_model(&m, 10.0), ControlMode::PdGravity);
    for _ in 0..4000 {
        let tau = ctrl.torque(&m, &sim.q, &sim.qd, &target, &[0.0; 7], &[0.0; 7]);
        sim.step(&tau, None).unwrap();
    }
    let err = sim.q.iter().zip(&target).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(err < 1e-3, "PD regulation error {err} rad");
}
