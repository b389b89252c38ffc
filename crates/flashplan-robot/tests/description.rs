//! The robot description: variants, limit profiles, warnings, and errors on malformed input.
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, LimitProfile, RobotError, RobotModel};

const CONFIG: &str = include_str!("../../../robot/panda.json");
const CATCHER: &str = include_str!("../../../robot/panda_catcher.urdf");

fn load(urdf: &str) -> Result<RobotModel, RobotError> {
    RobotModel::from_strings(urdf, CONFIG, EndEffector::Catcher, LimitProfile::Paper)
}

#[test]
#[allow(clippy::approx_constant)] // 3.14 rad/s is the paper's number, not pi
fn limit_profiles_follow_the_spec() {
    let paper = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    assert_eq!(paper.velocity_limits, [2.62, 2.62, 2.62, 2.62, 3.14, 3.14, 3.14]);
    assert_eq!(paper.effort_limits, [87.0, 87.0, 87.0, 87.0, 20.0, 20.0, 20.0]);
    let franka = RobotModel::panda(EndEffector::Catcher, LimitProfile::Franka).unwrap();
    assert_eq!(franka.velocity_limits, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]);
    assert_eq!(franka.effort_limits, [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    assert_eq!(paper.joints[3].lower, -3.0718);
    assert_eq!(paper.joints[5].upper, 3.7525);
}

#[test]
fn end_effector_variants_differ_in_mass_frame_and_spheres() {
    let none = RobotModel::panda(EndEffector::None, LimitProfile::Paper).unwrap();
    let hand = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let catcher = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    assert!((catcher.total_mass() - none.total_mass() - 0.35).abs() < 1e-12);
    assert!((hand.total_mass() - none.total_mass() - (0.6544 + 2.0 * 0.0291)).abs() < 1e-12);
    assert_eq!(hand.spheres.len(), 59, "VAMP's sphere model has 59 spheres");
    assert_eq!(none.spheres.len(), 59 - 18 - 4);
    assert!(catcher.spheres.len() > none.spheres.len());

    // The catcher frame sits 0.12 m along the flange z axis, with the same orientation.
    let mut poses = FramePoses::default();
    let q = catcher.ready_configuration;
    forward_kinematics(&none, &q, &mut poses);
    let flange = end_effector_pose(&none, &poses);
    forward_kinematics(&catcher, &q, &mut poses);
    let cup = end_effector_pose(&catcher, &poses);
    let expected = flange.position + flange.rotation.column(2) * 0.12;
    assert!((cup.position - expected).norm() < 1e-12);
    assert!((cup.rotation - flange.rotation).abs().max() < 1e-12);
}

#[test]
fn inconsistent_link4_inertia_warns_but_loads() {
    let m = RobotModel::panda(EndEffector::None, LimitProfile::Paper).unwrap();
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert!(m.warnings[0].contains("panda_link4") && m.warnings[0].contains("triangle"));
}

#[test]
fn malformed_descriptions_name_the_element_and_field() {
    let err = |urdf: String| load(&urdf).unwrap_err().to_string();

    let e = err(CATCHER.replacen("<mass value=\"2.7907\"/>", "<mass value=\"-2.7907\"/>", 1));
    assert!(e.contains("panda_link1") && e.contains("inertial.mass"), "{e}");

    let e = err(CATCHER.replacen("<mass value=\"2.7907\"/>", "<mass value=\"heavy\"/>", 1));
    assert!(e.contains("URDF parse error"), "{e}");

    let e = err(CATCHER.replacen("lower=\"-1.7628\"", "lower=\"1.7628\"", 1));
    assert!(e.contains("panda_joint2") && e.contains("limit"), "{e}");

    let e = err(CATCHER.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"1 0 0\"/>", 1));
    assert!(e.contains("panda_joint1") && e.contains("axis"), "{e}");

    let e = err(CATCHER.replacen("<sphere radius=\"0.08\"/>", "<sphere radius=\"0.0\"/>", 1));
    assert!(e.contains("panda_link0") && e.contains("radius"), "{e}");

    let e = err(CATCHER.replacen("<parent link=\"panda_link3\"/>", "<parent link=\"panda_link33\"/>", 1));
    assert!(e.contains("panda_joint4") && e.contains("parent"), "{e}");

    let e = err(CATCHER.replacen("ixx=\"0.01564782655\"", "ixx=\"-1.0\"", 1));
    assert!(e.contains("panda_link1") && e.contains("inertia"), "{e}");

    let e = err("<robot name=\"x\"><link name=\"a\"".to_string());
    assert!(e.contains("URDF parse error"), "{e}");

    let e = RobotModel::from_strings(CATCHER, "{\"base_link\": 3}", EndEffector::Catcher, LimitProfile::Paper)
        .unwrap_err()
        .to_string();
    assert!(e.contains("panda.json"), "{e}");
}

#[test]
fn files_on_disk_load_like_the_embedded_ones() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../robot"));
    let a = RobotModel::from_files(dir, EndEffector::Hand, LimitProfile::Franka).unwrap();
    let b = RobotModel::panda(EndEffector::Hand, LimitProfile::Franka).unwrap();
    assert_eq!(a.spheres.len(), b.spheres.len());
    assert_eq!(a.total_mass(), b.total_mass());
    let e = RobotModel::from_files(std::path::Path::new("/nonexistent"), EndEffector::Hand, LimitProfile::Paper);
    assert!(e.unwrap_err().to_string().contains("cannot read"));
}

#[test]
fn configuration_checks_name_field_and_joint() {
    let m = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut q = m.ready_configuration;
    q[3] = 0.5;
    let e = m.check_configuration("q_goal", &q).unwrap_err().to_string();
    assert!(e.contains("q_goal") && e.contains("joint 4"), "{e}");
    q[3] = f64::NAN;
    let e = m.check_configuration("q", &q).unwrap_err().to_string();
    assert!(e.contains("finite"), "{e}");
    let e = flashplan_robot::model::joint_vector("qd", &[1.0, 2.0]).unwrap_err().to_string();
    assert!(e.contains("qd") && e.contains("expected 7 values, got 2"), "{e}");
}
