//! Inverse kinematics: accuracy on FK-generated poses, nearest-solution behaviour, failures.
use flashplan_robot::ik::{solve_ik, IkFailure, IkOptions};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::spatial::{rotation_error, Pose};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_q(model: &RobotModel, rng: &mut ChaCha8Rng) -> JointVector {
    std::array::from_fn(|i| {
        let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        model.joints[i].lower + (model.joints[i].upper - model.joints[i].lower) * u
    })
}

#[test]
fn solves_poses_reached_by_random_configurations() {
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut poses = FramePoses::default();
    let n = 2000;
    let mut ok = 0;
    for _ in 0..n {
        let q = random_q(&model, &mut rng);
        forward_kinematics(&model, &q, &mut poses);
        let target = end_effector_pose(&model, &poses);
        if let Ok(Ok(sol)) = solve_ik(&model, &target, &model.ready_configuration, &IkOptions::default(), |_| true) {
            forward_kinematics(&model, &sol[0].q, &mut poses);
            let got = end_effector_pose(&model, &poses);
            let pe = (got.position - target.position).norm();
            let oe = rotation_error(&target.rotation, &got.rotation).norm();
            assert!(model.within_limits(&sol[0].q));
            if pe < 1e-3 && oe < 1e-2 {
                ok += 1;
            }
        }
    }
    let rate = ok as f64 / n as f64;
    assert!(rate >= 0.995, "IK success {rate}");
}

#[test]
fn the_seed_itself_is_the_nearest_solution_of_its_own_pose() {
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut poses = FramePoses::default();
    let q = model.ready_configuration;
    forward_kinematics(&model, &q, &mut poses);
    let target = end_effector_pose(&model, &poses);
    let opts = IkOptions { solutions: 3, ..IkOptions::default() };
    let sols = solve_ik(&model, &target, &q, &opts, |_| true).unwrap().unwrap();
    assert_eq!(sols.len(), 3, "a 7-DoF arm has many solutions");
    let d = |a: &JointVector| a.iter().zip(&q).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(d(&sols[0].q) < 1e-6);
    assert!(d(&sols[0].q) <= d(&sols[1].q) && d(&sols[1].q) <= d(&sols[2].q));
}

#[test]
fn rejected_unreachable_and_bad_inputs_are_reported() {
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let seed = model.ready_configuration;
    let far = Pose::from_xyz_rpy([2.0, 0.0, 0.5], [0.0, 0.0, 0.0]);
    let r = solve_ik(&model, &far, &seed, &IkOptions::default(), |_| true).unwrap();
    assert!(matches!(r, Err(IkFailure::Unreachable { .. })));

    let near = Pose::from_xyz_rpy([0.5, 0.0, 0.4], [std::f64::consts::PI, 0.0, 0.0]);
    let opts = IkOptions { max_attempts: 5, ..IkOptions::default() };
    let r = solve_ik(&model, &near, &seed, &opts, |_| false).unwrap();
    assert!(matches!(r, Err(IkFailure::AllRejected { .. })), "{r:?}");

    let mut bad = near;
    bad.position.x = f64::NAN;
    assert!(solve_ik(&model, &bad, &seed, &opts, |_| true).is_err());
    let mut skew = near;
    skew.rotation[(0, 0)] = 2.0;
    assert!(solve_ik(&model, &skew, &seed, &opts, |_| true).unwrap_err().to_string().contains("rotation"));
    let mut out = seed;
    out[0] = 4.0;
    assert!(solve_ik(&model, &near, &out, &opts, |_| true).unwrap_err().to_string().contains("seed"));
}

#[test]
fn results_are_deterministic() {
    let model = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let target = Pose::from_xyz_rpy([0.4, 0.3, 0.3], [3.0, 0.2, 0.5]);
    let a = solve_ik(&model, &target, &model.ready_configuration, &IkOptions::default(), |_| true).unwrap();
    let b = solve_ik(&model, &target, &model.ready_configuration, &IkOptions::default(), |_| true).unwrap();
    assert_eq!(a, b);
}

#[test]
fn free_roll_matches_the_tool_axis_only() {
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut poses = FramePoses::default();
    let q: JointVector = [0.3, 0.2, -0.2, -1.9, 0.4, 2.0, 0.3];
    forward_kinematics(&model, &q, &mut poses);
    let mut target = end_effector_pose(&model, &poses);
    // Spin the target about its own z axis: the same catch for a round end effector.
    let spin = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 1.2).into_inner();
    target.rotation *= spin;
    let opts = IkOptions { free_roll: true, ..IkOptions::default() };
    let sol = solve_ik(&model, &target, &model.ready_configuration, &opts, |_| true).unwrap().unwrap();
    forward_kinematics(&model, &sol[0].q, &mut poses);
    let got = end_effector_pose(&model, &poses);
    assert!((got.position - target.position).norm() < 1e-5);
    assert!((got.rotation.column(2) - target.rotation.column(2)).norm() < 1e-4);
    // With full orientation the spun target is matched about z too.
    let full = solve_ik(&model, &target, &model.ready_configuration, &IkOptions::default(), |_| true).unwrap().unwrap();
    forward_kinematics(&model, &full[0].q, &mut poses);
    assert!(rotation_error(&target.rotation, &end_effector_pose(&model, &poses).rotation).norm() < 1e-4);
}

#[test]
fn position_first_descents_reach_a_pose_at_the_rim_within_a_tilt() {
    // Catcher ahead at full stretch, axis near +x: the descents of this budget end short of
    // it within 0.05 rad; weighting the orientation down, they meet it within a tilt.
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let z = nalgebra::Vector3::new(1.0, 0.0, 0.2).normalize();
    let x = nalgebra::Vector3::z().cross(&z).cross(&z).normalize();
    let rotation = nalgebra::Matrix3::from_columns(&[x, z.cross(&x), z]);
    let target = Pose { rotation, position: nalgebra::Vector3::new(0.8, 0.0, 0.55) };
    let seed = model.ready_configuration;
    let base = IkOptions {
        free_roll: true,
        max_attempts: 16,
        max_iterations: 60,
        near_tolerance: Some((0.01, 0.05)),
        ..IkOptions::default()
    };
    assert!(solve_ik(&model, &target, &seed, &base, |_| true).unwrap().is_err(), "not reachable within 0.05 rad");
    let rim = IkOptions { orientation_weight: 0.1, near_tolerance: Some((0.01, 0.2)), ..base };
    let sols = solve_ik(&model, &target, &seed, &rim, |_| true).unwrap().expect("a near solution");
    let mut poses = FramePoses::default();
    for s in &sols {
        forward_kinematics(&model, &s.q, &mut poses);
        let got = end_effector_pose(&model, &poses);
        assert!((got.position - target.position).norm() < 0.01);
        let angle = got.rotation.column(2).dot(&z).clamp(-1.0, 1.0).acos();
        assert!(angle < 0.2, "axis off by {angle} rad");
        assert!(model.within_limits(&s.q));
    }
}
