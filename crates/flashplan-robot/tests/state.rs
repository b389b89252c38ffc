//! Dynamics inputs read from JSON (every bad field named) and the model evaluated at them.
use flashplan_robot::dynamics::{rnea, DynamicsWorkspace};
use flashplan_robot::kinematics::FramePoses;
use flashplan_robot::state::{evaluate, states_from_json};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

const Q: &str = "[0.1, 0.2, 0.3, -1.5, 0.0, 1.5, 0.7]";

fn state(q: &str) -> String {
    format!(r#"{{"q": {q}, "qd": [0,0,0,0,0,0,0], "qdd": [1,0,0,0,0,0,0], "tau": [0,0,0,0,0,0,0]}}"#)
}

#[test]
fn states_are_read_and_evaluated() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let states = states_from_json(&format!("[{}, {}]", state(Q), state(Q))).unwrap();
    assert_eq!(states.len(), 2);
    assert_eq!(states[0].qdd[0], 1.0);
    let (mut ws, mut poses) = (DynamicsWorkspace::default(), FramePoses::default());
    let e = evaluate(&robot, &mut ws, &mut poses, &states[0], 0).unwrap();
    assert_eq!(e.tau_rnea, rnea(&robot, &mut ws, &states[0].q, &states[0].qd, &states[0].qdd));
    assert_eq!((e.mass_matrix.len(), e.ee_jacobian.len(), e.ee_jacobian[0].len()), (7, 6, 7));
    // ABA inverts RNEA: tau = RNEA(qdd) gives back qdd.
    let mut s = states[0];
    s.tau = e.tau_rnea;
    let back = evaluate(&robot, &mut ws, &mut poses, &s, 0).unwrap().qdd_aba;
    assert!(back.iter().zip(&s.qdd).all(|(a, b)| (a - b).abs() < 1e-8), "{back:?}");
    // Out of the limits: named.
    let mut out = states[0];
    out.q[3] = 1.0;
    let err = evaluate(&robot, &mut ws, &mut poses, &out, 4).unwrap_err().to_string();
    assert!(err.contains("states[4].q"), "{err}");
}

#[test]
fn every_bad_field_is_named() {
    for (text, want) in [
        ("not json", "malformed JSON"),
        ("{}", "expected a JSON list"),
        ("[]", "empty"),
        ("[1]", "states[0]"),
        (&format!("[{}]", state("[1, 2]")), "expected 7 values, got 2"),
        (&format!("[{}]", state(r#"[1, 2, 3, 4, 5, 6, "x"]"#)), "states[0].q[6]"),
        (r#"[{"q": [0,0,0,0,0,0,0]}]"#, "states[0].qd"),
    ] {
        let err = states_from_json(text).unwrap_err().to_string();
        assert!(err.contains(want), "{text}: {err}");
    }
}
