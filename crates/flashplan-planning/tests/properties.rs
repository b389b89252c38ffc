//! Property test: executed curves (spline and polyline) start and end at the path's ends, at
//! rest, and pass through every knot.
#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::JointVector;
use proptest::prelude::*;

#[path = "../../../tests/support/fixed_cases.rs"]
mod support;
use support::fixed_cases;

proptest! {
    #![proptest_config(fixed_cases(256))]

    #[test]
    fn executed_curves_meet_their_endpoints_at_rest(
        points in prop::collection::vec(prop::collection::vec(-2.5..2.5f64, 7), 2..9),
        spline in any::<bool>(),
    ) {
        let path: Vec<JointVector> = points.iter().map(|p| std::array::from_fn(|j| p[j])).collect();
        let kind = if spline { CurveKind::Spline } else { CurveKind::Polyline };
        let curve = ExecutedCurve::through(kind, &path).unwrap();
        let (q0, dq0, _) = curve.evaluate(0.0);
        let (q1, dq1, _) = curve.evaluate(1.0);
        let last = path[path.len() - 1];
        for j in 0..7 {
            prop_assert!((q0[j] - path[0][j]).abs() < 1e-12);
            prop_assert!((q1[j] - last[j]).abs() < 1e-9);
            prop_assert!(dq0[j].abs() < 1e-9 && dq1[j].abs() < 1e-9, "not at rest: {} {}", dq0[j], dq1[j]);
        }
        for (s, knot) in curve.s.iter().zip(&curve.q) {
            let q = curve.position(*s);
            prop_assert!(q.iter().zip(knot).all(|(a, b)| (a - b).abs() < 1e-9));
        }
    }
}
