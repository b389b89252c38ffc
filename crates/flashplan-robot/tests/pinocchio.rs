//! Kinematics and dynamics against Pinocchio (fixture from tools/fixtures/pinocchio_dynamics.py).
use flashplan_robot::dynamics::{aba, crba, gravity, nonlinear_effects, rnea, DynamicsWorkspace};
use flashplan_robot::kinematics::{
    end_effector_jacobian, end_effector_pose, forward_kinematics, link_origins, FramePoses,
};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    variants: std::collections::HashMap<String, Vec<State>>,
}

#[derive(Deserialize)]
struct State {
    q: JointVector,
    qd: JointVector,
    qdd: JointVector,
    tau: JointVector,
    tau_rnea: JointVector,
    mass_matrix: Vec<JointVector>,
    gravity: JointVector,
    nle: JointVector,
    qdd_aba: JointVector,
    link_origins: Vec<[f64; 3]>,
    ee_position: [f64; 3],
    ee_rotation: Vec<[f64; 3]>,
    ee_jacobian: Vec<JointVector>,
}

fn fixture() -> Fixture {
    let text = include_str!("../../../tests/fixtures/pinocchio_dynamics.json");
    serde_json::from_str(text).unwrap()
}

/// max |a - b| / max(max |b|, 1): relative to the vector's scale, absolute near zero.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

fn for_each_state(mut check: impl FnMut(EndEffector, &RobotModel, &State)) {
    let fx = fixture();
    for ee in EndEffector::ALL {
        let model = RobotModel::panda(ee, LimitProfile::Paper).unwrap();
        let states = &fx.variants[ee.name()];
        assert!(states.len() >= 20);
        for s in states {
            check(ee, &model, s);
        }
    }
}

const TOL: f64 = 1e-9;

#[test]
fn rnea_gravity_and_nle_match_pinocchio() {
    let mut ws = DynamicsWorkspace::default();
    for_each_state(|ee, m, s| {
        let e = rel_err(&rnea(m, &mut ws, &s.q, &s.qd, &s.qdd), &s.tau_rnea);
        assert!(e < TOL, "{ee}: rnea rel err {e}");
        let e = rel_err(&gravity(m, &mut ws, &s.q), &s.gravity);
        assert!(e < TOL, "{ee}: gravity rel err {e}");
        let e = rel_err(&nonlinear_effects(m, &mut ws, &s.q, &s.qd), &s.nle);
        assert!(e < TOL, "{ee}: nle rel err {e}");
    });
}

#[test]
fn crba_matches_pinocchio() {
    let mut ws = DynamicsWorkspace::default();
    for_each_state(|ee, m, s| {
        let mm = crba(m, &mut ws, &s.q);
        let ours: Vec<f64> = (0..7).flat_map(|r| (0..7).map(move |c| (r, c))).map(|(r, c)| mm[(r, c)]).collect();
        let theirs: Vec<f64> = s.mass_matrix.iter().flatten().copied().collect();
        let e = rel_err(&ours, &theirs);
        assert!(e < TOL, "{ee}: crba rel err {e}");
    });
}

#[test]
fn aba_matches_pinocchio_relative() {
    let mut ws = DynamicsWorkspace::default();
    for_each_state(|ee, m, s| {
        let qdd = aba(m, &mut ws, &s.q, &s.qd, &s.tau).unwrap();
        let num: f64 = qdd.iter().zip(&s.qdd_aba).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        let den: f64 = s.qdd_aba.iter().map(|b| b * b).sum::<f64>().sqrt();
        assert!(num / den < TOL, "{ee}: aba rel err {}", num / den);
    });
}

#[test]
fn kinematics_match_pinocchio() {
    let mut poses = FramePoses::default();
    for_each_state(|ee, m, s| {
        forward_kinematics(m, &s.q, &mut poses);
        let origins = link_origins(m, &poses);
        for (k, o) in origins.iter().enumerate() {
            let e = rel_err(o.as_slice(), &s.link_origins[k]);
            assert!(e < 1e-12, "{ee}: link{} origin err {e}", k + 1);
        }
        let pose = end_effector_pose(m, &poses);
        assert!(rel_err(pose.position.as_slice(), &s.ee_position) < 1e-12, "{ee}: ee position");
        for r in 0..3 {
            for c in 0..3 {
                assert!((pose.rotation[(r, c)] - s.ee_rotation[r][c]).abs() < 1e-12, "{ee}: ee rotation");
            }
        }
        let jac = end_effector_jacobian(m, &poses);
        for r in 0..6 {
            for c in 0..7 {
                assert!((jac[(r, c)] - s.ee_jacobian[r][c]).abs() < 1e-12, "{ee}: jacobian ({r},{c})");
            }
        }
    });
}

#[test]
fn the_comparison_detects_a_wrong_end_effector() {
    // Guard against a vacuous oracle: the bare-flange model must not match catcher references.
    let fx = fixture();
    let model = RobotModel::panda(EndEffector::None, LimitProfile::Paper).unwrap();
    let mut ws = DynamicsWorkspace::default();
    let worst =
        fx.variants["catcher"].iter().map(|s| rel_err(&gravity(&model, &mut ws, &s.q), &s.gravity)).fold(0.0, f64::max);
    assert!(worst > 1e-3, "catcher mass invisible in gravity: {worst}");
}

#[test]
fn lane_kinematics_is_bit_identical_to_scalar() {
    use flashplan_robot::kinematics::forward_kinematics_lanes;
    let fx = fixture();
    let mut poses = FramePoses::default();
    for ee in EndEffector::ALL {
        let model = RobotModel::panda(ee, LimitProfile::Paper).unwrap();
        for chunk in fx.variants[ee.name()].chunks(4) {
            if chunk.len() < 4 {
                continue;
            }
            let qs: [JointVector; 4] = std::array::from_fn(|l| chunk[l].q);
            let lanes = forward_kinematics_lanes::<4>(&model, &qs);
            for (l, q) in qs.iter().enumerate() {
                forward_kinematics(&model, q, &mut poses);
                for f in 0..8 {
                    for row in 0..3 {
                        assert_eq!(lanes.p[f][row][l].to_bits(), poses.positions[f][row].to_bits(), "{ee} frame {f}");
                        for col in 0..3 {
                            assert_eq!(
                                lanes.r[f][3 * row + col][l].to_bits(),
                                poses.rotations[f][(row, col)].to_bits()
                            );
                        }
                    }
                }
            }
        }
    }
}
