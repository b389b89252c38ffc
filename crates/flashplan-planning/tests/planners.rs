//! Every planner on fixed scenes: solved, valid (dense executed curve), deterministic; limits,
//! infeasible and invalid problems handled.
use flashplan_planning::path::{self, CurveKind, ExecutedCurve};
use flashplan_planning::planners::{PAPER_PLANNERS, PLANNER_NAMES};
use flashplan_planning::{plan, PlanRequest, PlanStatus, Termination};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Obstacle, QueryFile, Scene};

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

fn ee(m: &RobotModel, q: &JointVector) -> [f64; 3] {
    let mut poses = FramePoses::default();
    forward_kinematics(m, q, &mut poses);
    let p = end_effector_pose(m, &poses).position;
    [p.x, p.y, p.z]
}

const A: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const B: JointVector = [1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const MID: JointVector = [0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];

/// Scenes: (name, checker, start, goal), each solvable, several with the straight line blocked.
fn scenes() -> Vec<(String, CollisionChecker, JointVector, JointVector)> {
    let m = robot();
    let floor = m.default_floor_z;
    let mut out = Vec::new();
    out.push(("free".to_string(), CollisionChecker::new(&m, &Scene::empty(floor)).unwrap(), A, B));
    // A box on the straight line between A and B.
    let blocker = AlignedBox { center: ee(&m, &MID), size: [0.15, 0.15, 0.15] };
    let blocked = CollisionChecker::new(&m, &Scene::new(vec![blocker], floor).unwrap()).unwrap();
    assert!(!blocked.is_motion_valid(&A, &B));
    out.push(("blocked".to_string(), blocked, A, B));
    // Narrow passage: a slot between two large boxes, 0.26 m high, where the end effector
    // crosses the plane y = 0 on its way from A to B; the rest of the plane is closed off.
    let c = ee(&m, &MID);
    let (gap, x0, x1) = (0.13, 0.25, 1.0);
    let slab = |z0: f64, z1: f64| AlignedBox {
        center: [0.5 * (x0 + x1), 0.0, 0.5 * (z0 + z1)],
        size: [x1 - x0, 0.06, z1 - z0],
    };
    let boxes = vec![slab(0.0, c[2] - gap), slab(c[2] + gap, 1.4)];
    let narrow = CollisionChecker::new(&m, &Scene::new(boxes, floor).unwrap()).unwrap();
    assert!(narrow.is_valid(&A) && narrow.is_valid(&B) && !narrow.is_motion_valid(&A, &B));
    out.push(("narrow".to_string(), narrow, A, B));
    // A shelf turned 30 degrees about z and tilted 20 degrees, and a capsule post beside it.
    let c = ee(&m, &MID);
    // q_z(30 deg) * q_x(20 deg), from the half angles.
    let (sz, cz, sx, cx) =
        (15f64.to_radians().sin(), 15f64.to_radians().cos(), 10f64.to_radians().sin(), 10f64.to_radians().cos());
    let shelf =
        Obstacle::Box { center: c, size: [0.3, 0.12, 0.12], quaternion_xyzw: [cz * sx, sz * sx, sz * cx, cz * cx] };
    let post = Obstacle::Capsule {
        center: [c[0], c[1] + 0.35, c[2]],
        radius: 0.04,
        length: 0.4,
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let rotated = CollisionChecker::new(&m, &Scene::with_obstacles(vec![], vec![shelf, post], floor).unwrap()).unwrap();
    assert!(rotated.is_valid(&A) && rotated.is_valid(&B) && !rotated.is_motion_valid(&A, &B));
    out.push(("rotated shelf".to_string(), rotated, A, B));
    // Dev-set queries whose straight line is blocked (VAMP's verdict), with the catcher.
    let dev = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    for q in dev.queries.iter().take(40) {
        let c = CollisionChecker::new(&m, &q.scene(dev.floor_z)).unwrap();
        if c.is_valid(&q.q_init) && c.is_valid(&q.q_goal) && !c.is_motion_valid(&q.q_init, &q.q_goal) {
            out.push((format!("dev{}", q.id), c, q.q_init, q.q_goal));
        }
        if out.len() >= 6 {
            break;
        }
    }
    assert!(out.len() >= 6, "{}", out.len());
    out
}

#[test]
fn every_planner_solves_every_scene_with_a_valid_executed_curve() {
    for (name, checker, start, goal) in scenes() {
        for planner in PAPER_PLANNERS {
            let req = PlanRequest { termination: Termination::either(20.0, 200_000), seed: 1, simplify: false };
            let r = plan(planner, &checker, &start, &goal, &req).unwrap();
            assert!(r.success, "{planner} failed on {name}: {:?}", r.status);
            assert_eq!(r.path.first(), Some(&start), "{planner}/{name}");
            assert_eq!(r.path.last(), Some(&goal), "{planner}/{name}");
            assert!(path::is_polyline_valid(&checker, &r.path), "{planner}/{name}: invalid segments");
            let kind = r.executed_curve.unwrap();
            let curve = ExecutedCurve::through(kind, &r.path).unwrap();
            assert!(curve.is_valid(&checker), "{planner}/{name}: executed curve invalid");
            assert!(r.validity_checks > 0 && r.planning_time_us > 0.0);
        }
    }
}

#[test]
fn planners_are_deterministic_per_seed() {
    let (_, checker, start, goal) = scenes().swap_remove(1);
    for planner in PAPER_PLANNERS {
        let req = |seed| PlanRequest { termination: Termination::iterations(100_000), seed, simplify: true };
        let a = plan(planner, &checker, &start, &goal, &req(7)).unwrap();
        let b = plan(planner, &checker, &start, &goal, &req(7)).unwrap();
        assert_eq!(a.path, b.path, "{planner}");
        assert_eq!(a.validity_checks, b.validity_checks, "{planner}");
    }
}

/// A goal whose end effector sits in a dense lattice of small cubes: the goal is valid, but no
/// motion of more than a few millimetres leaves it.
fn caged() -> (CollisionChecker, JointVector, JointVector) {
    let m = robot();
    let goal: JointVector = [0.6, 0.5, 0.0, -1.6, 0.0, 2.1, 0.8];
    let start = m.ready_configuration;
    let probe = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    let c = ee(&m, &goal);
    let mut boxes = Vec::new();
    let (n, spacing, side) = (9, 0.045, 0.025);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let off = |t: usize| (t as f64 - (n - 1) as f64 / 2.0) * spacing;
                let b = AlignedBox { center: [c[0] + off(i), c[1] + off(j), c[2] + off(k)], size: [side; 3] };
                let one = CollisionChecker::new(&m, &Scene::new(vec![b], m.default_floor_z).unwrap()).unwrap();
                if one.is_valid(&goal) && one.is_valid(&start) {
                    boxes.push(b);
                }
            }
        }
    }
    assert!(probe.is_valid(&goal) && probe.is_valid(&start));
    let checker = CollisionChecker::new(&m, &Scene::new(boxes, m.default_floor_z).unwrap()).unwrap();
    assert!(checker.is_valid(&goal) && checker.is_valid(&start));
    (checker, start, goal)
}

#[test]
fn infeasible_problem_fails_cleanly_at_the_iteration_limit() {
    let (checker, start, goal) = caged();
    for planner in PLANNER_NAMES {
        let req = PlanRequest { termination: Termination::iterations(60), seed: 3, simplify: false };
        let r = plan(planner, &checker, &start, &goal, &req).unwrap();
        assert!(!r.success, "{planner} escaped the cage");
        assert_eq!(r.status, PlanStatus::Timeout);
        assert_eq!(r.iterations, 60, "{planner} did not stop at the iteration limit");
        assert!(r.path.is_empty() && r.executed_curve.is_none());
    }
}

#[test]
fn invalid_start_or_goal_is_reported_not_planned() {
    let (_, checker, start, goal) = scenes().swap_remove(1);
    let bad = MID; // inside the blocker
    assert!(!checker.is_valid(&bad));
    let req = PlanRequest::default();
    let r = plan("rrtconnect", &checker, &bad, &goal, &req).unwrap();
    assert_eq!(r.status, PlanStatus::InvalidStart);
    assert_eq!(r.iterations, 0);
    let r = plan("rrt", &checker, &start, &bad, &req).unwrap();
    assert_eq!(r.status, PlanStatus::InvalidGoal);
    let mut out = start;
    out[3] = 0.5; // beyond joint 4's limit
    assert_eq!(plan("prm", &checker, &out, &goal, &req).unwrap().status, PlanStatus::InvalidStart);
    let e = plan("dijkstra", &checker, &start, &goal, &req).unwrap_err().to_string();
    assert!(e.contains("rrtconnect") && e.contains("est"), "{e}");
}

#[test]
fn anytime_rrt_star_uses_its_budget_and_does_not_lengthen() {
    let (_, checker, start, goal) = scenes().swap_remove(1);
    let first = plan(
        "rrtstar",
        &checker,
        &start,
        &goal,
        &PlanRequest { termination: Termination::iterations(3000), seed: 5, simplify: false },
    )
    .unwrap();
    let any = plan(
        "rrtstar-anytime",
        &checker,
        &start,
        &goal,
        &PlanRequest { termination: Termination::iterations(3000), seed: 5, simplify: false },
    )
    .unwrap();
    assert!(first.success && any.success);
    assert!(first.iterations < 3000);
    assert_eq!(any.iterations, 3000);
    assert!(any.path_length <= first.path_length + 1e-9);
}

#[test]
fn executed_curves_interpolate_and_rest_at_the_ends() {
    let path = vec![A, MID, B];
    for kind in [CurveKind::Spline, CurveKind::Polyline] {
        let c = ExecutedCurve::through(kind, &path).unwrap();
        let s = path::arc_length_times(&path);
        for (si, qi) in s.iter().zip(&path) {
            let q = c.position(*si);
            assert!(q.iter().zip(qi).all(|(a, b)| (a - b).abs() < 1e-12), "{kind:?} misses a knot");
        }
        let (_, v0, _) = c.evaluate(0.0);
        let (_, v1, _) = c.evaluate(1.0);
        assert!(v0.iter().chain(&v1).all(|v| v.abs() < 1e-12), "{kind:?} does not rest");
        // Continuity of q' and q'' across the interior knot (C2).
        let (_, da, aa) = c.evaluate(s[1] - 1e-9);
        let (_, db, ab) = c.evaluate(s[1] + 1e-9);
        assert!(da.iter().zip(&db).all(|(x, y)| (x - y).abs() < 1e-5));
        assert!(aa.iter().zip(&ab).all(|(x, y)| (x - y).abs() < 1e-3));
        // Dense samples never step more than the resolution.
        let samples = c.dense_samples(0.02);
        for w in samples.windows(2) {
            let (a, b) = (c.position(w[0]), c.position(w[1]));
            assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 0.02 + 1e-12));
        }
    }
    // The polyline stays on the segments.
    let c = ExecutedCurve::through(CurveKind::Polyline, &path).unwrap();
    let q = c.position(0.25);
    assert!(path::point_segment_distance(&q, &A, &MID) < 1e-12);
    assert!(ExecutedCurve::new(CurveKind::Spline, &[0.0, 0.5], &[A]).is_err());
    assert!(ExecutedCurve::new(CurveKind::Spline, &[0.5, 0.0], &[A, B]).is_err());
}

#[test]
fn rdp_and_shortcut_reduce_paths() {
    let line: Vec<JointVector> =
        (0..=10).map(|k| flashplan_planning::space::StateSpace::interpolate(&A, &B, k as f64 / 10.0)).collect();
    assert_eq!(path::rdp(&line, 1e-9).len(), 2, "collinear points drop");
    // A single corner M' with collinear points on both legs.
    let mut corner = MID;
    corner[1] += 0.5;
    let leg =
        |from: &JointVector, to: &JointVector, t: f64| flashplan_planning::space::StateSpace::interpolate(from, to, t);
    let bent = vec![A, leg(&A, &corner, 0.5), corner, leg(&corner, &B, 0.5), B];
    assert_eq!(path::rdp(&bent, 0.1), vec![A, corner, B]);
    assert_eq!(path::rdp(&bent, 1.0).len(), 2);
    let reduced = path::rdp_to_count(&bent, 3);
    assert_eq!(reduced, vec![A, corner, B]);
    assert_eq!(path::rdp_to_count(&bent, 20).len(), bent.len());
    let s = path::arc_length_times(&line);
    assert_eq!(s[0], 0.0);
    assert_eq!(*s.last().unwrap(), 1.0);
    assert!((s[5] - 0.5).abs() < 1e-12);

    let m = robot();
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    let mut ctx = flashplan_planning::PlanningContext::new(&free);
    let mut rng = <rand_chacha::ChaCha8Rng as rand_chacha::rand_core::SeedableRng>::seed_from_u64(1);
    let short = path::shortcut(&mut ctx, &bent, 50, &mut rng);
    assert_eq!(short, vec![A, B]);
    assert!(path::length(&short) <= path::length(&bent));
}

#[test]
fn greedy_reduction_checks_what_it_keeps_and_reports_what_it_refuses() {
    let interpolate = flashplan_planning::space::StateSpace::interpolate;
    let mut corner = MID;
    corner[1] += 0.5;
    // Two legs of collinear points: the connect steps drop without a check.
    let bent = vec![A, interpolate(&A, &corner, 0.5), corner, interpolate(&corner, &B, 0.5), B];
    let mut asked = Vec::new();
    let (out, refused) = path::reduce(&bent, |a, b| {
        asked.push((*a, *b));
        *a != A || *b != B
    });
    assert_eq!(out, vec![A, corner, B], "the corner stays where the straight line is refused");
    assert!(refused.is_empty());
    assert_eq!(asked, vec![(A, B), (A, corner), (corner, B)], "farthest first, only the legs' ends");
    // Everything accepted: the straight line.
    assert_eq!(path::reduce(&bent, |_, _| true), (vec![A, B], vec![]));
    // Nothing accepted: the legs are kept and both reported refused.
    assert_eq!(path::reduce(&bent, |_, _| false), (vec![A, corner, B], vec![0, 1]));
    // A path around a box: reduced with the sampled check, valid, never longer, deterministic.
    for (name, checker, a, b) in scenes() {
        let r = plan("rrtconnect", &checker, &a, &b, &PlanRequest { seed: 3, simplify: false, ..Default::default() })
            .unwrap();
        assert!(r.success, "{name}");
        let (out, refused) = path::reduce(&r.path, |p, q| checker.is_motion_valid(p, q));
        assert!(refused.is_empty(), "{name}: a searched path's segments are valid");
        assert!(checker.is_polyline_valid(&out), "{name}");
        assert!(path::length(&out) <= path::length(&r.path) + 1e-12, "{name}");
        assert_eq!((out.first(), out.last()), (r.path.first(), r.path.last()), "{name}");
        assert_eq!(path::reduce(&r.path, |p, q| checker.is_motion_valid(p, q)).0, out, "{name}");
    }
}

#[test]
fn subdivision_keeps_the_polyline_and_spreads_points_by_length() {
    // Two points: evenly spaced on the straight line.
    let line = path::subdivide_to_count(&[A, B], 8);
    assert_eq!(line.len(), 8);
    for (k, q) in line.iter().enumerate() {
        let expected = flashplan_planning::space::StateSpace::interpolate(&A, &B, k as f64 / 7.0);
        assert!(flashplan_planning::space::StateSpace::distance(q, &expected) < 1e-12, "point {k}");
    }
    // A corner: kept exactly, and the longer leg gets more of the inserted points.
    let mut corner = A;
    corner[0] += 0.3;
    let bent = [A, corner, B];
    let out = path::subdivide_to_count(&bent, 8);
    assert_eq!(out.len(), 8);
    assert_eq!(out[0], A);
    assert_eq!(out[7], B);
    let at = out.iter().position(|q| *q == corner).expect("corner kept");
    let dist = flashplan_planning::space::StateSpace::distance;
    let (first, second) = (dist(&A, &corner), dist(&corner, &B));
    assert!((at < 4) == (first < second), "corner at {at}: legs {first:.2} and {second:.2}");
    assert!((path::length(&out) - path::length(&bent)).abs() < 1e-9, "same geometry");
    for w in out.windows(3) {
        let on_segment = path::point_segment_distance(&w[1], &w[0], &w[2]) < 1e-9;
        assert!(on_segment || w[1] == corner, "inserted points lie on the legs");
    }
    // Already long enough, or degenerate: unchanged.
    assert_eq!(path::subdivide_to_count(&bent, 3), bent.to_vec());
    assert_eq!(path::subdivide_to_count(&[A], 8), vec![A]);
}

#[test]
fn dense_validation_catches_a_curve_through_a_box() {
    let m = robot();
    let scene = Scene::new(vec![AlignedBox { center: ee(&m, &MID), size: [0.1; 3] }], m.default_floor_z).unwrap();
    let checker = CollisionChecker::new(&m, &scene).unwrap();
    for kind in [CurveKind::Spline, CurveKind::Polyline] {
        let c = ExecutedCurve::through(kind, &[A, B]).unwrap();
        assert!(!c.is_valid(&checker), "{kind:?}");
        let s = c.first_invalid(&checker).unwrap();
        assert!(s > 0.0 && s < 1.0);
    }
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    assert!(ExecutedCurve::through(CurveKind::Spline, &[A, B]).unwrap().is_valid(&free));
}

#[test]
fn first_solution_termination_is_a_switch() {
    let (_, checker, start, goal) = scenes().swap_remove(1);
    let term = Termination::iterations(2000).anytime();
    let r =
        plan("rrtstar", &checker, &start, &goal, &PlanRequest { termination: term, seed: 5, simplify: false }).unwrap();
    assert!(r.success);
    assert_eq!(r.iterations, 2000, "anytime termination keeps RRT* running");
}

#[test]
fn rrt_connect_grows_from_given_chains() {
    use flashplan_planning::plan_uncertified;
    use flashplan_planning::planners::rrt_connect::RrtConnect;
    let (_, blocked, a, b) = scenes().swap_remove(1);
    // A valid detour up and over the box, as two chains that stop short of each other.
    let mut over = MID;
    over[1] -= 0.6;
    let lift =
        |from: &JointVector, to: &JointVector, t: f64| flashplan_planning::space::StateSpace::interpolate(from, to, t);
    let (head, tail) = (lift(&a, &over, 0.9), lift(&over, &b, 0.1));
    assert!(blocked.is_motion_valid(&a, &head) && blocked.is_motion_valid(&tail, &b));
    let req = PlanRequest { termination: Termination::iterations(5_000), seed: 3, simplify: false };
    let mut seeded =
        RrtConnect { check_direct: false, start_chain: vec![head], goal_chain: vec![tail], ..Default::default() };
    let r = plan_uncertified(&mut seeded, &blocked, &a, &b, &req).unwrap();
    assert!(r.success);
    assert!(path::is_polyline_valid(&blocked, &r.path));
    assert_eq!((r.path[0], r.path[r.path.len() - 1]), (a, b));
    assert!(r.path.contains(&head) && r.path.contains(&tail), "the gap between the chains was bridged");
    let plain = plan_uncertified(&mut RrtConnect::default(), &blocked, &a, &b, &req).unwrap();
    assert!(r.iterations <= plain.iterations, "{} vs {}", r.iterations, plain.iterations);
}

#[test]
fn balanced_trees_need_fewer_checks_than_alternating_ones_on_blocked_queries() {
    // Fresh random-boxes-v1 queries with a blocked straight line, the same seeds for both:
    // the balanced RRT-Connect (the default) solves as many and, on those both solve, does
    // less work in total (the unsolved ones spend the whole budget either way).
    use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
    let m = robot();
    let file = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 400, 2, &|| {}).unwrap();
    let (mut work, mut solved) = ([0u64; 2], [0usize; 2]);
    let mut differs = false;
    for (k, q) in file.queries.iter().enumerate() {
        let c = CollisionChecker::new(&m, &q.scene(file.floor_z)).unwrap();
        if !(c.is_valid(&q.q_init) && c.is_valid(&q.q_goal)) || c.is_motion_valid(&q.q_init, &q.q_goal) {
            continue;
        }
        let req = PlanRequest { termination: Termination::iterations(3_000), seed: 11 + k as u64, simplify: false };
        let balanced = plan("rrtconnect", &c, &q.q_init, &q.q_goal, &req).unwrap();
        let alternating = plan("rrtconnect-alternating", &c, &q.q_init, &q.q_goal, &req).unwrap();
        assert_eq!((balanced.planner.as_str(), alternating.planner.as_str()), ("rrtconnect", "rrtconnect-alternating"));
        for (i, r) in [&balanced, &alternating].into_iter().enumerate() {
            if balanced.success && alternating.success {
                work[i] += r.validity_checks;
            }
            solved[i] += r.success as usize;
        }
        differs |= balanced.iterations != alternating.iterations;
    }
    assert!(differs, "balancing changed no search");
    assert!(solved[0] >= solved[1], "solved {solved:?}");
    eprintln!("solved {solved:?}, validity checks {work:?}");
    assert!(work[0] < work[1], "validity checks, balanced vs alternating: {work:?}");
}

#[test]
fn an_rrt_connect_search_run_in_slices_makes_the_uninterrupted_searchs_iterations() {
    // Blocked fresh queries: the search stopped every 7 iterations and resumed (the same
    // random stream) returns the path of the planner run in one go, after the same iterations.
    use flashplan_planning::planners::rrt_connect::{RrtConnect, RrtConnectSearch};
    use flashplan_planning::PlanningContext;
    use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
    use rand_chacha::rand_core::SeedableRng;
    let m = robot();
    let file = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 200, 5, &|| {}).unwrap();
    let mut sliced_queries = 0;
    for (k, q) in file.queries.iter().enumerate() {
        let c = CollisionChecker::new(&m, &q.scene(file.floor_z)).unwrap();
        if !(c.is_valid(&q.q_init) && c.is_valid(&q.q_goal)) || c.is_motion_valid(&q.q_init, &q.q_goal) {
            continue;
        }
        let req = PlanRequest { termination: Termination::iterations(2_000), seed: k as u64, simplify: false };
        let whole = plan("rrtconnect", &c, &q.q_init, &q.q_goal, &req).unwrap();
        let mut ctx = PlanningContext::new(&c);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
        let mut search = RrtConnectSearch::new(&RrtConnect::default(), &ctx, &q.q_init, &q.q_goal);
        let mut deadline = Termination::iterations(2_000);
        deadline.start();
        let mut path = None;
        let mut runs = 0;
        while path.is_none() && search.iterations() < 2_000 {
            let mut slice = Termination::iterations(7);
            slice.start();
            path = search.run(&mut ctx, &slice, &deadline, &mut rng);
            runs += 1;
        }
        assert_eq!(path.is_some(), whole.success, "query {k}");
        assert_eq!(path.unwrap_or_default(), whole.path, "query {k}");
        assert_eq!(search.iterations(), whole.iterations, "query {k}");
        sliced_queries += (runs > 1) as usize;
    }
    assert!(sliced_queries > 10, "only {sliced_queries} searches took more than one slice");
}

#[test]
fn a_guides_samples_fall_near_its_paths_at_its_bias_and_the_rest_are_uniform() {
    use flashplan_planning::planners::rrt_connect::Guide;
    use flashplan_planning::space::StateSpace;
    use rand_chacha::rand_core::SeedableRng;
    let space = StateSpace::new(&robot());
    let near = |x: &JointVector, c: &JointVector, r: f64| x.iter().zip(c).all(|(a, b)| (a - b).abs() <= r + 1e-12);
    let inside = |x: &JointVector| (0..7).all(|i| x[i] >= space.lower[i] && x[i] <= space.upper[i]);
    // A path that stays at MID: its samples lie in the 0.1 rad box around it, which a uniform
    // sample practically never hits (0.2^7 of the ranges' product).
    let guide = Guide { paths: vec![vec![MID, MID]], bias: 0.5, radius: 0.1 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let samples: Vec<JointVector> = (0..4000).map(|_| guide.sample(&space, &mut rng)).collect();
    let share = samples.iter().filter(|x| near(x, &MID, 0.1)).count() as f64 / 4000.0;
    assert!((0.46..=0.54).contains(&share), "share near the path {share}");
    assert!(samples.iter().all(inside));
    // A segment, always guided: every sample is within the radius of a point on it.
    let guide = Guide { paths: vec![vec![A, B]], bias: 1.0, radius: 0.05 };
    for _ in 0..500 {
        let x = guide.sample(&space, &mut rng);
        let t = ((x[0] - A[0]) / (B[0] - A[0])).clamp(0.0, 1.0);
        assert!(near(&x, &StateSpace::interpolate(&A, &B, t), 0.05 + 1e-9), "{x:?}");
    }
    // No path to draw from: the uniform sampler's own stream.
    let (mut r1, mut r2) = (rand_chacha::ChaCha8Rng::seed_from_u64(4), rand_chacha::ChaCha8Rng::seed_from_u64(4));
    let empty = Guide { paths: vec![], bias: 0.5, radius: 0.1 };
    for _ in 0..20 {
        assert_eq!(empty.sample(&space, &mut r1), space.sample_uniform(&mut r2));
    }
}

#[test]
fn a_guide_through_the_narrow_passage_makes_rrt_connect_find_it_sooner() {
    // The slot scene, over the same 24 seeds: guided along a path through the slot (one RRT-
    // Connect found), RRT-Connect needs fewer iterations in total than with uniform samples;
    // guided along the straight line, which hits the slab, it needs more but still solves
    // every seed (half the samples stay uniform). Every path is valid.
    use flashplan_planning::plan_uncertified;
    use flashplan_planning::planners::rrt_connect::{Guide, RrtConnect};
    let (_, narrow, a, b) = scenes().swap_remove(2);
    let req = |seed| PlanRequest { termination: Termination::iterations(20_000), seed, simplify: false };
    let through = plan_uncertified(&mut RrtConnect::default(), &narrow, &a, &b, &req(1000)).unwrap();
    assert!(through.success);
    let guide = |paths| Some(Guide { paths, bias: 0.5, radius: 0.8 });
    let guides = [None, guide(vec![through.path.clone()]), guide(vec![vec![a, MID, b]])];
    let mut iterations = [0u64; 3];
    for seed in 0..24 {
        for (k, g) in guides.iter().enumerate() {
            let mut planner = RrtConnect { guide: g.clone(), ..Default::default() };
            let r = plan_uncertified(&mut planner, &narrow, &a, &b, &req(seed)).unwrap();
            assert!(r.success && path::is_polyline_valid(&narrow, &r.path), "seed {seed}, guide {k}");
            iterations[k] += r.iterations;
        }
    }
    eprintln!("iterations uniform / through the slot / straight line: {iterations:?}");
    assert!(iterations[1] < iterations[0], "{iterations:?}");
}

#[test]
fn multi_goal_rrt_connect_reaches_one_of_its_goals_with_a_valid_path() {
    use flashplan_planning::{plan_with_goals, planner_by_name};
    let (caged_checker, _, caged_goal) = caged();
    let req = PlanRequest { termination: Termination::iterations(20_000), seed: 5, simplify: false };
    let mut planner = planner_by_name("rrtconnect").unwrap();
    for (name, checker, a, b) in scenes().into_iter().skip(1) {
        // Another goal beside the scene's own: whichever the search reaches ends the path.
        let mut near_b = b;
        near_b[6] -= 0.4;
        let goals: Vec<JointVector> = [b, near_b].into_iter().filter(|g| checker.is_valid(g)).collect();
        let r = plan_with_goals(planner.as_mut(), &checker, &a, &goals, &req).unwrap();
        assert!(r.success, "{name}");
        let end = *r.path.last().unwrap();
        assert!(goals.contains(&end), "{name}: ended at {end:?}, not a goal");
        assert_eq!(r.path[0], a);
        let curve = ExecutedCurve::through(r.executed_curve.unwrap(), &r.path).unwrap();
        assert!(curve.is_valid(&checker), "{name}: the path does not validate");
    }
    // The goal tree grows from every goal: with the caged goal first, the search reaches the
    // free second one.
    let reachable = robot().ready_configuration;
    let mut start = reachable;
    start[0] += 0.3;
    start[3] += 0.3;
    assert!(caged_checker.is_valid(&start) && !caged_checker.is_motion_valid(&start, &caged_goal));
    let r = plan_with_goals(planner.as_mut(), &caged_checker, &start, &[caged_goal, reachable], &req).unwrap();
    assert!(r.success);
    assert_eq!(*r.path.last().unwrap(), reachable);
    // Invalid goals are dropped (none left: InvalidGoal); an empty set is an error.
    let (_, blocked, a, b) = scenes().swap_remove(1);
    assert!(!blocked.is_valid(&MID));
    let r = plan_with_goals(planner.as_mut(), &blocked, &a, &[MID, b], &req).unwrap();
    assert!(r.success && *r.path.last().unwrap() == b);
    let r = plan_with_goals(planner.as_mut(), &blocked, &a, &[MID], &req).unwrap();
    assert_eq!(r.status, PlanStatus::InvalidGoal);
    assert!(plan_with_goals(planner.as_mut(), &blocked, &a, &[], &req).is_err());
}

#[test]
fn stages_serialize_as_their_names() {
    use flashplan_planning::Stage;
    let all = [
        Stage::StraightLine,
        Stage::SearchFirst,
        Stage::Network,
        Stage::NetworkAlternative,
        Stage::NetworkDetour,
        Stage::NetworkCheck,
        Stage::NetworkBatch,
        Stage::NetworkSkipped,
        Stage::LocalRepair,
        Stage::Fallback,
        Stage::Simplify,
        Stage::Certify,
        Stage::CertifiedSearch,
    ];
    for s in all {
        assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{}\"", s.name()));
        assert!(s == s.name());
        assert_eq!(format!("{s}"), s.name());
    }
    assert_eq!(Stage::NetworkDetour.name(), "network_detour");
}

#[test]
fn dynamic_domain_sampling_changes_the_search_and_keeps_it_valid() {
    use flashplan_planning::plan_uncertified;
    use flashplan_planning::planners::rrt_connect::{DynamicDomain, RrtConnect};
    let (_, narrow, a, b) = scenes().swap_remove(2);
    let req = |seed| PlanRequest { termination: Termination::iterations(50_000), seed, simplify: false };
    let (mut plain, mut domain) = (0u64, 0u64);
    for seed in 0..12 {
        let mut without = RrtConnect { range: 1.0, dynamic_domain: None, ..Default::default() };
        let mut with = RrtConnect { dynamic_domain: Some(DynamicDomain::default()), ..without.clone() };
        let (r0, r1) = (
            plan_uncertified(&mut without, &narrow, &a, &b, &req(seed)).unwrap(),
            plan_uncertified(&mut with, &narrow, &a, &b, &req(seed)).unwrap(),
        );
        assert!(r1.success && path::is_polyline_valid(&narrow, &r1.path), "seed {seed}");
        plain += r0.iterations;
        domain += r1.iterations;
    }
    eprintln!("iterations over 12 seeds, range 1 without / with dynamic domain: {plain} / {domain}");
    assert_ne!(plain, domain, "skipped samples change the search");
}

#[test]
fn halton_points_are_radical_inverses_spread_one_per_cell() {
    use flashplan_planning::space::{Halton, StateSpace};
    let m = robot();
    let space = StateSpace::new(&m);
    let unit = |q: &JointVector, j: usize| (q[j] - space.lower[j]) / (space.upper[j] - space.lower[j]);
    let mut h = Halton::default();
    let first: Vec<JointVector> = (0..243).map(|_| h.next(&space)).collect();
    // Index 1 in every base b is 1/b; index 2 in base 3 is 2/3, index 4 is 1/9 + 1/3.
    for (j, b) in Halton::BASES.iter().enumerate() {
        assert!((unit(&first[0], j) - 1.0 / *b as f64).abs() < 1e-12, "joint {j}");
    }
    assert!((unit(&first[1], 0) - 2.0 / 3.0).abs() < 1e-12);
    assert!((unit(&first[3], 0) - (1.0 / 3.0 + 1.0 / 9.0)).abs() < 1e-12);
    // Points 0..3^5 of base 3 are the multiples of 1/243, each once (point 0 is the origin).
    let mut cells = vec![0; 243];
    cells[0] += 1;
    for q in &first[..242] {
        cells[(unit(q, 0) * 243.0).round() as usize] += 1;
    }
    assert!(cells.iter().all(|&c| c == 1), "{cells:?}");
    assert!(first.iter().all(|q| m.within_limits(q)));
}

#[test]
fn vamps_connect_and_halton_samples_solve_the_same_way_for_every_seed() {
    use flashplan_planning::plan_uncertified;
    use flashplan_planning::planners::rrt_connect::{Connect, RrtConnect};
    let (_, narrow, a, b) = scenes().swap_remove(2);
    let req = |seed| PlanRequest { termination: Termination::iterations(50_000), seed, simplify: false };
    let vamp = RrtConnect::vamp();
    assert_eq!((vamp.connect, vamp.halton, vamp.range), (Connect::FromNew, true, 1.0));
    let first = plan_uncertified(&mut vamp.clone(), &narrow, &a, &b, &req(0)).unwrap();
    assert!(first.success && path::is_polyline_valid(&narrow, &first.path));
    assert_eq!(first.planner, "rrtconnect-vamp");
    for seed in 1..4 {
        let r = plan_uncertified(&mut vamp.clone(), &narrow, &a, &b, &req(seed)).unwrap();
        assert_eq!(
            (r.iterations, &r.path),
            (first.iterations, &first.path),
            "seed {seed}: the Halton stream is seedless"
        );
    }
    // The extending tree's connect, with random samples: valid paths, another search.
    let mut differ = 0;
    for seed in 0..8 {
        let mut p = RrtConnect { connect: Connect::FromNew, ..RrtConnect::default() };
        let r = plan_uncertified(&mut p, &narrow, &a, &b, &req(seed)).unwrap();
        assert!(r.success && path::is_polyline_valid(&narrow, &r.path), "seed {seed}");
        assert_eq!((r.path[0], *r.path.last().unwrap()), (a, b));
        let other = plan_uncertified(&mut RrtConnect::default(), &narrow, &a, &b, &req(seed)).unwrap();
        differ += (r.path != other.path) as u32;
    }
    assert!(differ > 0, "the connect step changes the search");
}

/// PDST's path runs through each motion's start, a point inside its parent's motion: the
/// path's segments are pieces of checked motions, sampled afresh by every later check, and the
/// start itself lies between the parent's samples. Query 481 of random-boxes-v1 seed 2 once came
/// back with a piece that grazes a box between the motion's own samples, query 536 of seed 22
/// with a waypoint in a contact (the soak found 25 such answers in 100,000); every waypoint and
/// segment must pass the checks the validator runs.
#[test]
fn pdst_returns_only_paths_whose_segments_pass_the_motion_check() {
    let m = robot();
    let floor = m.default_floor_z;
    let mut solved = 0;
    // (scene seed, query, planner seed): the soak's failures, then others.
    let cases = [(2, 481, 482), (2, 951, 952), (22, 536, 21_537), (4, 0, 7), (4, 1, 7), (4, 2, 7)];
    for (seed, id, planner_seed) in cases {
        let q = flashplan_scene::RandomBoxesV1::default().query(&m, floor, seed, id).unwrap();
        let checker = CollisionChecker::new(&m, &q.scene(floor)).unwrap();
        {
            let request =
                PlanRequest { termination: Termination::iterations(2_000), seed: planner_seed, simplify: false };
            let r = plan("pdst", &checker, &q.q_init, &q.q_goal, &request).unwrap();
            if r.success {
                solved += 1;
                assert!(r.path.iter().all(|q| checker.is_valid(q)), "seed {seed} query {id}: an invalid waypoint");
                assert!(
                    r.path.windows(2).all(|w| checker.is_motion_valid(&w[0], &w[1])),
                    "seed {seed} query {id}, planner seed {planner_seed}: a segment fails the motion check"
                );
            }
        }
    }
    assert!(solved >= 4, "{solved} of 6 solved");
}

#[test]
fn named_rrt_connects_run_their_documented_settings() {
    // `rrtconnect` samples in VAMP's dynamic domain; the dataset's expert keeps OMPL's search
    // (no dynamic domain, alternating trees), so the shipped model's data stays reproducible.
    use flashplan_planning::plan_with;
    use flashplan_planning::planners::rrt_connect::{DynamicDomain, RrtConnect};
    use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
    let m = robot();
    let file = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 200, 5, &|| {}).unwrap();
    let with_domain = RrtConnect { dynamic_domain: Some(DynamicDomain::default()), ..Default::default() };
    let expert = RrtConnect { balance: false, dynamic_domain: None, ..Default::default() };
    let (mut searched, mut differs) = (0, false);
    for (k, q) in file.queries.iter().enumerate() {
        let c = CollisionChecker::new(&m, &q.scene(file.floor_z)).unwrap();
        if !(c.is_valid(&q.q_init) && c.is_valid(&q.q_goal)) || c.is_motion_valid(&q.q_init, &q.q_goal) {
            continue;
        }
        searched += 1;
        let req = PlanRequest { termination: Termination::iterations(2_000), seed: k as u64, simplify: false };
        let named = plan("rrtconnect", &c, &q.q_init, &q.q_goal, &req).unwrap();
        let own = plan_with(&mut with_domain.clone(), &c, &q.q_init, &q.q_goal, &req).unwrap();
        assert_eq!((&named.path, named.iterations), (&own.path, own.iterations), "query {k}: rrtconnect");
        let mut plain = RrtConnect { dynamic_domain: None, ..Default::default() };
        let without = plan_with(&mut plain, &c, &q.q_init, &q.q_goal, &req).unwrap();
        differs |= without.iterations != own.iterations;
        let named = plan("rrtconnect-alternating", &c, &q.q_init, &q.q_goal, &req).unwrap();
        let own = plan_with(&mut expert.clone(), &c, &q.q_init, &q.q_goal, &req).unwrap();
        assert_eq!((&named.path, named.iterations), (&own.path, own.iterations), "query {k}: the expert");
    }
    assert!(searched > 20, "{searched} queries needed a search");
    assert!(differs, "the dynamic domain changes some search");
}
