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

/// `CollisionChecker::set_certified_motions`: every classical planner plans with the certified
/// motion validator, and each answer's path and executed curve are certified (checked by a
/// checker in the sampled mode) and pass the fine audit.
#[test]
fn classical_planners_with_the_certified_motion_validator_return_certified_plans() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let floor = robot.default_floor_z;
    let file = generate_queries(&RandomBoxesV1::default(), &robot, floor, 12, 29, &|| {}).unwrap();
    let request = PlanRequest { termination: Termination::time_limit_s(1.0), seed: 3, simplify: true };
    let mut solved = 0;
    for name in ["rrtconnect", "rrt", "est", "prm"] {
        for q in &file.queries {
            let judge = CollisionChecker::new(&robot, &q.scene(floor)).unwrap();
            let mut checker = judge.clone();
            checker.set_certified_motions(true);
            assert!(checker.certified_motions() && !judge.certified_motions());
            let r = plan(name, &checker, &q.q_init, &q.q_goal, &request).unwrap();
            if !r.success {
                continue;
            }
            solved += 1;
            for w in r.path.windows(2) {
                assert!(judge.is_motion_certified(&w[0], &w[1]), "{name}, query {}: an uncertified edge", q.id);
            }
            let curve = r.executed().unwrap();
            assert!(curve.is_certified(&judge), "{name}, query {}: the executed curve is not certified", q.id);
            assert!(audit(&curve, &judge), "{name}, query {}: fails the audit", q.id);
        }
    }
    assert!(solved >= 30, "{solved} of 48 solved");
}

/// In the certified mode the motion checks are the certified check, and on random motions
/// they never pass a motion the sampled check refuses.
#[test]
fn the_certified_mode_checks_motions_by_certification() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let floor = robot.default_floor_z;
    let file = generate_queries(&RandomBoxesV1::default(), &robot, floor, 30, 31, &|| {}).unwrap();
    let (mut sampled_only, mut both) = (0, 0);
    for q in &file.queries {
        let sampled = CollisionChecker::new(&robot, &q.scene(floor)).unwrap();
        let mut certified = sampled.clone();
        certified.set_certified_motions(true);
        let (a, b) = (q.q_init, q.q_goal);
        let verdict = certified.is_motion_valid(&a, &b);
        assert_eq!(verdict, sampled.is_motion_certified(&a, &b), "query {}", q.id);
        assert_eq!(certified.is_interior_valid(&a, &b), sampled.is_motion_certified(&a, &b));
        assert_eq!(certified.is_polyline_valid(&[a, b]), verdict);
        if verdict {
            assert!(sampled.is_motion_valid(&a, &b), "query {}: certified but refused when sampled", q.id);
            both += 1;
        } else {
            sampled_only += sampled.is_motion_valid(&a, &b) as usize;
        }
    }
    assert!(both > 0, "some straight lines are free");
    assert!(sampled_only <= 3, "{sampled_only} lines pass the sampled check only");
}

/// The variation a certification bounds each joint's motion by is the curve's exact total
/// variation: never below the sum of |Δq| over 20,000 samples of the interval, and within
/// 0.1 % of it (peak speed times length, the looser bound, is up to 1.875x above it).
#[test]
fn a_curves_variation_is_its_exact_total_variation() {
    use flashplan_scene::CertifiedPath;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64);
    for case in 0..60 {
        let n = 2 + case % 7;
        let points: Vec<JointVector> = (0..n).map(|_| std::array::from_fn(|_| u(-2.0, 2.0))).collect();
        let kind = if case % 3 == 0 { CurveKind::Polyline } else { CurveKind::Spline };
        let curve = ExecutedCurve::through(kind, &points).unwrap();
        let (a, b) = (u(0.0, 1.0), u(0.0, 1.0));
        let (s0, s1) = if case % 5 == 0 { (0.0, 1.0) } else { (a.min(b), a.max(b)) };
        let bound = curve.variation(s0, s1);
        let mut sampled = [0.0; 7];
        let mut last = curve.position(s0);
        for k in 1..=20_000 {
            let q = curve.position(s0 + (s1 - s0) * k as f64 / 20_000.0);
            for j in 0..7 {
                sampled[j] += (q[j] - last[j]).abs();
            }
            last = q;
        }
        for j in 0..7 {
            assert!(bound[j] >= sampled[j] - 1e-12, "case {case} joint {j}: {} below {}", bound[j], sampled[j]);
            assert!(
                bound[j] <= sampled[j] * 1.001 + 1e-9,
                "case {case} joint {j}: {} far above {}",
                bound[j],
                sampled[j]
            );
        }
    }
}
