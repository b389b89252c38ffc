//! Collision checker behaviour on hand-built scenes, and the random-boxes-v1 generator.
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::spatial::rotation_error;
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{generate_queries, AlignedBox, CollisionChecker, ContactKind, RandomBoxesV1, Scene};

fn robot(ee: EndEffector) -> RobotModel {
    RobotModel::panda(ee, LimitProfile::Paper).unwrap()
}

fn ee_position(model: &RobotModel, q: &JointVector) -> [f64; 3] {
    let mut poses = FramePoses::default();
    forward_kinematics(model, q, &mut poses);
    let p = end_effector_pose(model, &poses).position;
    [p.x, p.y, p.z]
}

fn cube(center: [f64; 3], side: f64) -> AlignedBox {
    AlignedBox { center, size: [side; 3] }
}

#[test]
fn boxes_floor_and_limits_decide_validity() {
    let m = robot(EndEffector::Catcher);
    let q = m.ready_configuration;
    let floor = m.default_floor_z;
    let free = CollisionChecker::new(&m, &Scene::empty(floor)).unwrap();
    assert!(free.is_valid(&q));
    assert!(free.clearance(&q) > 0.0);

    let at_cup = CollisionChecker::new(&m, &Scene::new(vec![cube(ee_position(&m, &q), 0.05)], floor).unwrap()).unwrap();
    assert!(!at_cup.is_valid(&q));
    let contacts = at_cup.contacts(&q);
    assert!(
        contacts.iter().any(|c| c.link == "panda_catcher" && c.kind == ContactKind::Box { index: 0 }),
        "{contacts:?}"
    );
    assert!(at_cup.clearance(&q) < 0.0);

    // The bare flange is shorter: a box just beyond it hits the catcher only.
    let flange = robot(EndEffector::None);
    let beyond = {
        let mut poses = FramePoses::default();
        forward_kinematics(&m, &q, &mut poses);
        let p = end_effector_pose(&m, &poses);
        let c = p.position + p.rotation.column(2) * 0.0;
        [c.x, c.y, c.z]
    };
    let scene = Scene::new(vec![cube(beyond, 0.02)], floor).unwrap();
    assert!(!CollisionChecker::new(&m, &scene).unwrap().is_valid(&q));
    assert!(CollisionChecker::new(&flange, &scene).unwrap().is_valid(&q));

    // A raised floor is hit; the base stands on it and is never reported.
    let high = CollisionChecker::new(&m, &Scene::empty(0.2)).unwrap();
    let contacts = high.contacts(&q);
    assert!(!high.is_valid(&q));
    assert!(contacts.iter().all(|c| c.link != "panda_link0"));
    assert!(contacts.iter().any(|c| c.kind == ContactKind::Floor));

    let mut out = q;
    out[3] = 0.1;
    assert!(!free.is_valid(&out));
    assert!(matches!(free.contacts(&out)[0].kind, ContactKind::JointLimit { joint: 4 }));
    let mut nan = q;
    nan[0] = f64::NAN;
    assert!(!free.is_valid(&nan));
}

#[test]
fn each_sphere_is_named_by_its_link_and_the_box_contacts_are_the_links_of_the_spheres_inside() {
    let m = robot(EndEffector::Catcher);
    let q = m.ready_configuration;
    let box_ = cube(ee_position(&m, &q), 0.08);
    let checker = CollisionChecker::new(&m, &Scene::new(vec![box_], m.default_floor_z).unwrap()).unwrap();
    let (spheres, links) = (checker.spheres_at(&q), checker.sphere_links());
    assert_eq!(links.len(), spheres.len());
    for name in &m.collision_groups {
        let owns = m.spheres.iter().filter(|s| &m.collision_groups[s.group] == name).count();
        assert_eq!(links.iter().filter(|l| *l == name).count(), owns, "{name}");
    }
    let (lo, hi) = (box_.min(), box_.max());
    let inside = |(p, r): &([f64; 3], f64)| {
        let d2: f64 = (0..3).map(|i| (lo[i] - p[i]).max(p[i] - hi[i]).max(0.0).powi(2)).sum();
        d2 < r * r
    };
    let mut hit: Vec<&str> = spheres.iter().zip(&links).filter(|(s, _)| inside(s)).map(|(_, l)| *l).collect();
    hit.dedup();
    let mut reported: Vec<String> =
        checker.contacts(&q).into_iter().filter(|c| c.kind == ContactKind::Box { index: 0 }).map(|c| c.link).collect();
    reported.dedup();
    assert!(!hit.is_empty());
    assert_eq!(hit, reported);
}

#[test]
fn touching_is_not_a_collision() {
    let m = robot(EndEffector::Catcher);
    let q = m.ready_configuration;
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    let c = free.clearance(&q);
    // Raise the floor to just below / just above the lowest non-base sphere.
    let lowest = free.spheres_at(&q).iter().skip(1).map(|(p, r)| p[2] - r).fold(f64::INFINITY, f64::min);
    assert!(c <= lowest - m.default_floor_z + 1e-12);
    assert!(CollisionChecker::new(&m, &Scene::empty(lowest - 1e-9)).unwrap().is_valid(&q));
    assert!(!CollisionChecker::new(&m, &Scene::empty(lowest + 1e-9)).unwrap().is_valid(&q));
}

const FOLDED: JointVector = [0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0];

#[test]
fn folded_arm_self_collides() {
    let m = robot(EndEffector::Hand);
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    // Elbow fully bent with the hand folded back onto the upper arm (found by search, then fixed).
    let q = FOLDED;
    let contacts = free.contacts(&q);
    assert!(!free.is_valid(&q));
    assert!(contacts.iter().any(|c| matches!(c.kind, ContactKind::SelfCollision { .. })), "{contacts:?}");
}

#[test]
fn motion_through_a_box_is_invalid_although_both_ends_are_valid() {
    let m = robot(EndEffector::Catcher);
    let a: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    let b: JointVector = [1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    let mid: JointVector = [0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    let scene = Scene::new(vec![cube(ee_position(&m, &mid), 0.1)], m.default_floor_z).unwrap();
    let c = CollisionChecker::new(&m, &scene).unwrap();
    assert!(c.is_valid(&a) && c.is_valid(&b) && !c.is_valid(&mid));
    assert!(!c.is_motion_valid(&a, &b));
    assert!(c.is_motion_valid(&a, &a));
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    assert!(free.is_motion_valid(&a, &b));
    // 2.4 rad on joint 1 at 0.02 rad is 120 segments.
    assert_eq!(free.motion_segments(&a, &b), 120);
    assert!(free.clone().with_resolution(0.0).is_err());
}

#[test]
fn generator_follows_random_boxes_v1() {
    let m = robot(EndEffector::Catcher);
    let g = RandomBoxesV1::default();
    let file = generate_queries(&g, &m, m.default_floor_z, 400, 11, &|| {}).unwrap();
    assert_eq!(file.queries.len(), 400);
    let mut counts = [0usize; 7];
    for q in &file.queries {
        assert!((1..=6).contains(&q.boxes.len()));
        counts[q.boxes.len()] += 1;
        for b in &q.boxes {
            assert!(b.size.iter().all(|s| (0.05..0.35).contains(s)));
            assert!(!g.hits_base(b));
            let r = (b.center[0].powi(2) + b.center[1].powi(2)).sqrt();
            let normal = (0.25..0.85).contains(&r) && (0.05..1.0).contains(&b.center[2]);
            let obstructor = (0.15..0.35).contains(&r) && (0.0..0.35).contains(&b.center[2]);
            assert!(normal || obstructor, "{b:?}");
        }
        let c = CollisionChecker::new(&m, &q.scene(file.floor_z)).unwrap();
        assert!(c.is_valid(&q.q_init) && c.is_valid(&q.q_goal));
    }
    assert!(counts[1..].iter().all(|&c| c > 30), "every box count occurs: {counts:?}");

    // The obstructor is the first box, and only when drawn.
    let radius = |b: &AlignedBox| (b.center[0].powi(2) + b.center[1].powi(2)).sqrt();
    let always = RandomBoxesV1 { obstructor_probability: 1.0, ..g };
    for q in generate_queries(&always, &m, m.default_floor_z, 100, 5, &|| {}).unwrap().queries {
        assert!(radius(&q.boxes[0]) < 0.35 && q.boxes[0].center[2] < 0.35, "{:?}", q.boxes[0]);
    }
    let never = RandomBoxesV1 { obstructor_probability: 0.0, ..g };
    for q in generate_queries(&never, &m, m.default_floor_z, 100, 5, &|| {}).unwrap().queries {
        assert!(q.boxes.iter().all(|b| radius(b) >= 0.25));
    }
}

#[test]
fn generator_is_identical_for_any_thread_count() {
    let m = robot(EndEffector::Hand);
    let g = RandomBoxesV1::default();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generate_queries(&g, &m, -0.031, 64, 99, &|| {}).unwrap())
    };
    let one = run(1);
    assert_eq!(one.to_json(), run(2).to_json());
    assert_eq!(one.to_json(), run(3).to_json());
    assert_ne!(one.to_json(), generate_queries(&g, &m, -0.031, 64, 100, &|| {}).unwrap().to_json());
    // Query k is the same whether 10 or 64 are generated.
    assert_eq!(generate_queries(&g, &m, -0.031, 10, 99, &|| {}).unwrap().queries[..], one.queries[..10]);
}

#[test]
fn ik_solves_poses_of_random_valid_configurations_collision_free() {
    let m = robot(EndEffector::Catcher);
    let checker = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    let file = generate_queries(
        &RandomBoxesV1 { min_boxes: 1, max_boxes: 1, ..Default::default() },
        &m,
        m.default_floor_z,
        5000,
        3,
        &|| {},
    )
    .unwrap();
    let mut poses = FramePoses::default();
    let (mut n, mut ok) = (0, 0);
    for q in file.queries.iter().flat_map(|q| [q.q_init, q.q_goal]) {
        if !checker.is_valid(&q) {
            continue; // valid in its scene, maybe not in this one: skip
        }
        n += 1;
        forward_kinematics(&m, &q, &mut poses);
        let target = end_effector_pose(&m, &poses);
        let Ok(Ok(sol)) = solve_ik(&m, &target, &m.ready_configuration, &IkOptions::default(), |x| checker.is_valid(x))
        else {
            continue;
        };
        assert!(checker.is_valid(&sol[0].q));
        forward_kinematics(&m, &sol[0].q, &mut poses);
        let got = end_effector_pose(&m, &poses);
        if (got.position - target.position).norm() < 1e-3
            && rotation_error(&target.rotation, &got.rotation).norm() < 1e-2
        {
            ok += 1;
        }
    }
    assert!(n >= 9000, "{n}");
    let rate = ok as f64 / n as f64;
    eprintln!("IK: {ok}/{n} = {:.3} %", 100.0 * rate);
    assert!(rate >= 0.995, "IK success {rate}");
}

#[test]
fn penetration_cost_is_zero_with_clearance_and_its_gradient_is_exact() {
    let m = robot(EndEffector::Catcher);
    let q = m.ready_configuration;
    // A box around the catcher (off its centre, where the nearest face is unique), and one
    // the elbow grazes.
    let ee = ee_position(&m, &q);
    let near_ee = [ee[0] + 0.013, ee[1] - 0.021, ee[2] + 0.008];
    let elbow = AlignedBox { center: [0.3, 0.0, 0.5], size: [0.1, 0.4, 0.2] };
    let scene = Scene::new(vec![cube(near_ee, 0.12), elbow], m.default_floor_z).unwrap();
    let checker = CollisionChecker::new(&m, &scene).unwrap();
    let (cost, gradient) = checker.penetration(&q, 0.02);
    assert!(cost > 0.0 && checker.clearance(&q) < 0.02);
    let h = 1e-6;
    for i in 0..7 {
        let (mut up, mut down) = (q, q);
        up[i] += h;
        down[i] -= h;
        let numeric = (checker.penetration(&up, 0.02).0 - checker.penetration(&down, 0.02).0) / (2.0 * h);
        assert!(
            (numeric - gradient[i]).abs() <= 1e-5 * (1.0 + numeric.abs()),
            "joint {i}: {numeric} vs {}",
            gradient[i]
        );
    }
    // A small step down the gradient lowers the cost.
    let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
    let step: JointVector = std::array::from_fn(|i| q[i] - 1e-3 * gradient[i] / norm);
    assert!(checker.penetration(&step, 0.02).0 < cost);

    // Zero exactly when every distance is at least the margin.
    let queries = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 20, 5, &|| {}).unwrap().queries;
    for query in &queries {
        let c = CollisionChecker::new(&m, &query.scene(m.default_floor_z)).unwrap();
        for q in [query.q_init, query.q_goal] {
            for margin in [0.0, 0.05] {
                let (cost, _) = c.penetration(&q, margin);
                assert_eq!(cost == 0.0, c.clearance(&q) >= margin, "margin {margin}");
            }
        }
    }
}

#[test]
fn polyline_checks_agree_with_point_and_segment_checks() {
    // Random 8-point polylines in random-boxes-v1 scenes: the batched polyline check gives the
    // verdict of checking every point and every segment one by one, valid or not.
    let m = robot(EndEffector::Catcher);
    let queries = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 60, 17, &|| {}).unwrap().queries;
    let mut rng = <rand_chacha::ChaCha8Rng as rand_chacha::rand_core::SeedableRng>::seed_from_u64(5);
    let (mut valid, mut invalid) = (0, 0);
    for query in &queries {
        let c = CollisionChecker::new(&m, &query.scene(m.default_floor_z)).unwrap();
        for spread in [0.0, 0.1, 0.4] {
            let points: Vec<JointVector> = (0..8)
                .map(|k| {
                    let t = k as f64 / 7.0;
                    std::array::from_fn(|j| {
                        let wiggle = if k == 0 || k == 7 { 0.0 } else { spread * (2.0 * rand_unit(&mut rng) - 1.0) };
                        query.q_init[j] + (query.q_goal[j] - query.q_init[j]) * t + wiggle
                    })
                })
                .collect();
            let one_by_one =
                points.iter().all(|q| c.is_valid(q)) && points.windows(2).all(|w| c.is_interior_valid(&w[0], &w[1]));
            assert_eq!(c.is_polyline_valid(&points), one_by_one);
            // A motion and its reverse: the same samples, the same verdict.
            let reversed: Vec<JointVector> = points.iter().rev().copied().collect();
            assert_eq!(c.is_polyline_valid(&reversed), one_by_one);
            if one_by_one {
                valid += 1;
            } else {
                invalid += 1;
            }
        }
    }
    assert!(valid > 10 && invalid > 10, "{valid} valid, {invalid} invalid");
    assert!(!CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap().is_polyline_valid(&[]));
}

#[test]
fn extension_and_motion_checks_agree_with_the_end_and_interior_checks() {
    // From a valid state towards random targets (some in collision, some past the limits, one
    // not finite), at the lengths RRT-Connect extends by and shorter: the one-batch extension
    // check gives the verdict of checking the end, then the motion.
    let m = robot(EndEffector::Catcher);
    let queries = generate_queries(&RandomBoxesV1::default(), &m, m.default_floor_z, 40, 23, &|| {}).unwrap().queries;
    let mut rng = <rand_chacha::ChaCha8Rng as rand_chacha::rand_core::SeedableRng>::seed_from_u64(9);
    let (mut valid, mut end_invalid, mut motion_invalid) = (0, 0, 0);
    for query in &queries {
        let c = CollisionChecker::new(&m, &query.scene(m.default_floor_z)).unwrap();
        let from = query.q_init;
        // Random targets, and points towards the goal (whose line is often blocked).
        let targets = [0.01, 0.3, 1.0, 2.6, 6.0]
            .map(|reach| -> JointVector {
                std::array::from_fn(|j| from[j] + reach * (2.0 * rand_unit(&mut rng) - 1.0))
            })
            .into_iter()
            .chain(
                [0.5, 1.0]
                    .map(|t| -> JointVector { std::array::from_fn(|j| from[j] + t * (query.q_goal[j] - from[j])) }),
            );
        for (reach, to) in targets.enumerate() {
            let separate = c.is_valid(&to) && c.is_interior_valid(&from, &to);
            assert_eq!(c.is_extension_valid(&from, &to), separate, "target {reach}");
            // The motion check takes both ends into its first batch: the same verdict too,
            // whichever end is the invalid one.
            assert_eq!(c.is_motion_valid(&from, &to), separate && c.is_valid(&from), "target {reach}");
            assert_eq!(c.is_motion_valid(&to, &from), separate && c.is_valid(&from), "target {reach}");
            match (separate, c.is_valid(&to)) {
                (true, _) => valid += 1,
                (false, false) => end_invalid += 1,
                (false, true) => motion_invalid += 1,
            }
        }
        let mut nan = from;
        nan[3] = f64::NAN;
        assert!(
            !c.is_extension_valid(&from, &nan) && !c.is_motion_valid(&from, &nan) && !c.is_motion_valid(&nan, &from)
        );
    }
    eprintln!("{valid} valid, {end_invalid} with the end invalid, {motion_invalid} with the motion invalid");
    assert!(valid > 10 && end_invalid > 10 && motion_invalid > 5, "{valid} / {end_invalid} / {motion_invalid}");
}

fn rand_unit(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand_chacha::rand_core::Rng;
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn scenes_without_valid_configurations_are_redrawn_or_reported() {
    let m = robot(EndEffector::Catcher);
    let g = RandomBoxesV1::default();
    // Seed 1, id 51828: its first scene leaves no valid q_init in 100,000 samples.
    let (first, _) = g.scene(1, 51828);
    let q = g.query(&m, m.default_floor_z, 1, 51828).unwrap();
    assert_ne!(q.boxes, first, "redrawn");
    let c = CollisionChecker::new(&m, &q.scene(m.default_floor_z)).unwrap();
    assert!(c.is_valid(&q.q_init) && c.is_valid(&q.q_goal));
    assert_eq!(g.query(&m, m.default_floor_z, 1, 51828).unwrap(), q, "deterministic");
    // Queries that need no redraw keep their first scene.
    assert_eq!(g.query(&m, m.default_floor_z, 1, 7).unwrap().boxes, g.scene(1, 7).0);
    // Out of redraws: a clear error, not a panic.
    let stingy = RandomBoxesV1 { max_attempts: 1, max_redraws: 0, ..g };
    let errors = (0..50).filter_map(|id| stingy.query(&m, m.default_floor_z, 1, id).err()).collect::<Vec<_>>();
    assert!(!errors.is_empty());
    assert!(errors.iter().all(|e| matches!(e, flashplan_scene::GeneratorError::NoValidConfiguration { .. })));
    assert!(errors[0].to_string().contains("no valid"), "{}", errors[0]);
}

#[test]
fn query_verdicts_check_both_ends_and_the_line_and_name_out_of_limit_ends() {
    use flashplan_scene::query::query_verdicts;
    use flashplan_scene::{Query, QueryFile};
    let model = robot(EndEffector::Catcher);
    let free = model.ready_configuration;
    let mut far = free;
    far[0] += 1.5;
    let mut out = free;
    out[3] = model.joints[3].upper + 0.2;
    let q = |id, boxes: Vec<AlignedBox>, q_init, q_goal| Query {
        id,
        boxes,
        obstacles: vec![],
        q_init,
        q_goal,
        straight_line_valid: None,
    };
    let wall = cube(ee_position(&model, &midpoint(&free, &far)), 0.08);
    let file = QueryFile {
        name: "t".into(),
        seed: 0,
        robot: "panda".into(),
        floor_z: model.default_floor_z,
        joint_limits: Vec::new(),
        queries: vec![q(0, vec![], free, far), q(1, vec![wall], free, far), q(2, vec![], free, out)],
    };
    let mut checker = CollisionChecker::new(&model, &Scene::empty(file.floor_z)).unwrap();
    let v = query_verdicts(&file, &mut checker);
    assert_eq!(v.len(), 3);
    assert!(v[0].q_init_valid && v[0].q_goal_valid && v[0].straight_line_valid && v[0].errors.is_empty());
    assert!(v[1].q_init_valid && v[1].q_goal_valid && !v[1].straight_line_valid, "the box blocks the middle");
    assert!(!v[2].q_goal_valid && !v[2].straight_line_valid);
    assert!(v[2].errors.len() == 1 && v[2].errors[0].starts_with("query 2: q_goal"), "{:?}", v[2].errors);
    let line = serde_json::to_string(&v[0]).unwrap();
    assert!(!line.contains("errors"), "no errors key for a valid query: {line}");
}

/// The configuration halfway between a and b.
fn midpoint(a: &JointVector, b: &JointVector) -> JointVector {
    std::array::from_fn(|i| 0.5 * (a[i] + b[i]))
}
