//! Certified executed curves: a certified curve (spline or polyline) has no invalid
//! configuration at 1e-4 rad, most curves the sampled check passes are certified, and a spline
//! that leaves the joint limits between its knots is refused.
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::{plan, PlanRequest, Termination};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{generate_queries, CollisionChecker, RandomBoxesV1};

fn audit(curve: &ExecutedCurve, checker: &CollisionChecker) -> bool {
    curve.dense_samples(1e-4).into_iter().all(|s| checker.is_valid(&curve.position(s)))
}

#[test]
fn certified_curves_pass_a_fine_audit_and_most_valid_curves_certify() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let floor = robot.default_floor_z;
    let file = generate_queries(&RandomBoxesV1::default(), &robot, floor, 40, 17, &|| {}).unwrap();
    let request = PlanRequest { termination: Termination::time_limit_s(1.0), seed: 1, simplify: false };
    let (mut valid, mut certified) = (0, 0);
    for q in &file.queries {
        let checker = CollisionChecker::new(&robot, &q.scene(floor)).unwrap();
        let r = plan("rrtconnect", &checker, &q.q_init, &q.q_goal, &request).unwrap();
        if !r.success {
            continue;
        }
        for kind in [CurveKind::Spline, CurveKind::Polyline] {
            let curve = ExecutedCurve::through(kind, &r.path).unwrap();
            if !curve.is_valid(&checker) {
                continue;
            }
            valid += 1;
            let cert = curve.is_certified(&checker);
            certified += cert as usize;
            assert!(!cert || audit(&curve, &checker), "query {}: a certified {kind:?} fails the audit", q.id);
            assert_eq!(cert, curve.certify(&checker).is_some());
        }
    }
    assert!(valid >= 40, "{valid} valid curves");
    assert!(certified * 20 >= valid * 19, "{certified} of {valid} valid curves certified");
}

#[test]
fn a_spline_that_leaves_the_limits_between_knots_is_not_certified() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let checker = CollisionChecker::new(&robot, &flashplan_scene::Scene::empty(robot.default_floor_z)).unwrap();
    // Joint 7 rises to its upper limit and stays: the clamped spline (zero end slopes) still
    // rises at the middle knot and overshoots the limit after it.
    let mut a: JointVector = robot.ready_configuration;
    let mut mid = a;
    let mut b = a;
    a[6] = 0.0;
    mid[6] = robot.joints[6].upper;
    b[6] = robot.joints[6].upper;
    mid[0] += 0.3;
    b[0] += 0.6;
    let spline = ExecutedCurve::through(CurveKind::Spline, &[a, mid, b]).unwrap();
    let peak = spline.dense_samples(1e-3).into_iter().map(|s| spline.position(s)[6]).fold(f64::MIN, f64::max);
    assert!(peak > robot.joints[6].upper + 1e-3, "the spline overshoots: {peak}");
    assert!(!spline.is_certified(&checker), "the overshoot to {peak} is outside the limits");
    let inside = ExecutedCurve::through(CurveKind::Polyline, &[a, mid, b]).unwrap();
    assert!(inside.is_certified(&checker));
}
