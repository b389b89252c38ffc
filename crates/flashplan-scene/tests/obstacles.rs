//! The other obstacles (rotated boxes, cylinders, capsules, spheres): closed-form distances
//! against dense surface sampling, identity-rotated boxes against the axis-aligned path, scenes
//! without a floor, and query format v2 with its errors.
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
use flashplan_scene::{CollisionChecker, Obstacle, QueryFile, Scene, NO_FLOOR};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64)
}

fn random_quaternion(rng: &mut ChaCha8Rng) -> [f64; 4] {
    let q: [f64; 4] = std::array::from_fn(|_| uniform(rng, -1.0, 1.0));
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

fn random_obstacles(rng: &mut ChaCha8Rng) -> Vec<Obstacle> {
    let center = [0.5, -0.2, 0.4];
    let quaternion_xyzw = random_quaternion(rng);
    vec![
        Obstacle::Box { center, size: [0.3, 0.1, 0.2], quaternion_xyzw },
        Obstacle::Cylinder { center, radius: 0.08, length: 0.3, quaternion_xyzw },
        Obstacle::Capsule { center, radius: 0.05, length: 0.25, quaternion_xyzw },
        Obstacle::Sphere { center, radius: 0.12 },
    ]
}

#[test]
fn closed_form_distances_match_dense_surface_sampling() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for round in 0..5 {
        for o in random_obstacles(&mut rng) {
            let core = o.core();
            let surface = o.surface_points(60);
            for _ in 0..200 {
                let p: [f64; 3] = std::array::from_fn(|i| o.center()[i] + uniform(&mut rng, -0.4, 0.4));
                let sampled = surface
                    .iter()
                    .map(|s| ((s[0] - p[0]).powi(2) + (s[1] - p[1]).powi(2) + (s[2] - p[2]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                // The signed clearance of a point (radius 0): the surface distance outside.
                let clearance = core.clearance(p, 0.0);
                if clearance > 0.0 {
                    // The sampled surface is within a grid step of the exact one.
                    assert!(
                        sampled >= clearance - 1e-9 && sampled - clearance < 0.02,
                        "round {round}, {o:?} at {p:?}: closed form {clearance}, sampled {sampled}"
                    );
                    // A robot sphere just short of the surface is free, one just past it hits.
                    assert!(!core.hits(p, clearance - 1e-6) && core.hits(p, clearance + 1e-6));
                } else {
                    assert!(core.hits(p, 1e-9), "{o:?}: a point inside must collide");
                }
            }
        }
    }
}

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap()
}

fn random_q(robot: &RobotModel, rng: &mut ChaCha8Rng) -> JointVector {
    std::array::from_fn(|i| uniform(rng, robot.joints[i].lower, robot.joints[i].upper))
}

#[test]
fn identity_rotated_boxes_give_the_axis_aligned_verdicts() {
    let r = robot();
    let file = generate_queries(&RandomBoxesV1::default(), &r, r.default_floor_z, 20, 11, &|| {}).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut checked, mut colliding) = (0, 0);
    for q in &file.queries {
        let aligned = CollisionChecker::new(&r, &q.scene(file.floor_z)).unwrap();
        let obstacles = q
            .boxes
            .iter()
            .map(|b| Obstacle::Box { center: b.center, size: b.size, quaternion_xyzw: [0.0, 0.0, 0.0, 1.0] })
            .collect();
        let rotated =
            CollisionChecker::new(&r, &Scene::with_obstacles(vec![], obstacles, file.floor_z).unwrap()).unwrap();
        for _ in 0..100 {
            let c = random_q(&r, &mut rng);
            let v = aligned.is_valid(&c);
            assert_eq!(rotated.is_valid(&c), v, "query {} at {c:?}", q.id);
            assert_eq!(rotated.contacts(&c).is_empty(), v, "contacts agree with the verdict");
            assert!((rotated.clearance(&c) - aligned.clearance(&c)).abs() < 1e-12);
            checked += 1;
            colliding += !v as usize;
        }
        let batch: [JointVector; flashplan_scene::LANES] = std::array::from_fn(|_| random_q(&r, &mut rng));
        assert_eq!(rotated.any_collision(&batch), aligned.any_collision(&batch), "batch, query {}", q.id);
        assert_eq!(rotated.is_motion_valid(&q.q_init, &q.q_goal), aligned.is_motion_valid(&q.q_init, &q.q_goal));
    }
    assert!(colliding > 100 && colliding < checked - 100, "{colliding} of {checked} collide");
}

#[test]
fn the_batch_check_agrees_with_the_scalar_one_near_primitives() {
    let r = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut hits = 0;
    for _ in 0..20 {
        let scene = Scene::with_obstacles(vec![], random_obstacles(&mut rng), NO_FLOOR).unwrap();
        let checker = CollisionChecker::new(&r, &scene).unwrap();
        for _ in 0..20 {
            let batch: [JointVector; flashplan_scene::LANES] = std::array::from_fn(|_| random_q(&r, &mut rng));
            let scalar = batch.iter().filter(|q| !checker.is_valid(q)).count();
            let lanes = checker.collisions_until(&batch, |_| false);
            assert_eq!(lanes.count_ones() as usize, scalar);
            hits += scalar;
        }
    }
    assert!(hits > 50, "{hits}");
}

#[test]
fn without_a_floor_nothing_below_collides() {
    let r = robot();
    let free = CollisionChecker::new(&r, &Scene::empty(NO_FLOOR)).unwrap();
    let floored = CollisionChecker::new(&r, &Scene::empty(r.default_floor_z)).unwrap();
    // Reaching down: the hand goes below the floor.
    let mut q = r.ready_configuration;
    q[1] = 1.7;
    q[3] = -0.1;
    assert!(!floored.is_valid(&q) && free.is_valid(&q), "{:?}", floored.contacts(&q));
    assert!(Scene::new(vec![], f64::NAN).is_err() && Scene::new(vec![], f64::INFINITY).is_err());
}

const V2: &str = r#"{"name": "t", "seed": 0, "robot": "panda", "floor_z": null,
  "queries": [{"id": 7, "boxes": [], "obstacles": [
     {"type": "box", "center": [0.5, 0, 0.3], "size": [0.1, 0.2, 0.3], "quaternion_xyzw": [0, 0, 0.3826834, 0.9238795]},
     {"type": "cylinder", "center": [0.5, 0.3, 0.3], "radius": 0.05, "length": 0.4},
     {"type": "capsule", "center": [0.5, -0.3, 0.3], "radius": 0.05, "length": 0.4, "quaternion_xyzw": [1, 0, 0, 0]},
     {"type": "sphere", "center": [0.3, 0, 0.8], "radius": 0.1}],
   "q_init": [0, -0.785, 0, -2.356, 0, 1.571, 0.785], "q_goal": [0.5, -0.785, 0, -2.356, 0, 1.571, 0.785]}]}"#;

#[test]
fn query_files_v2_load_and_round_trip() {
    let f = QueryFile::from_json(V2).unwrap();
    assert_eq!(f.floor_z, NO_FLOOR);
    assert_eq!(f.queries[0].obstacles.len(), 4);
    assert!(matches!(f.queries[0].obstacles[1], Obstacle::Cylinder { quaternion_xyzw: [0.0, 0.0, 0.0, 1.0], .. }));
    let back = QueryFile::from_json(&f.to_json()).unwrap();
    assert_eq!(back, f, "written and read back");
    assert!(f.to_json().contains("\"floor_z\": null"));
    // A v1 file writes no obstacles field.
    let r = robot();
    let v1 = generate_queries(&RandomBoxesV1::default(), &r, r.default_floor_z, 2, 1, &|| {}).unwrap();
    assert!(!v1.to_json().contains("obstacles"));
}

#[test]
fn bad_obstacles_are_named_by_query_index_and_field() {
    for (from, to, want) in [
        (r#""type": "sphere""#, r#""type": "cone""#, "obstacles[3]"),
        (r#""radius": 0.1}"#, r#""radius": -0.1}"#, "radius must be finite and > 0"),
        (r#""size": [0.1, 0.2, 0.3]"#, r#""size": [0.1, 0, 0.3]"#, "size[1]"),
        (r#""quaternion_xyzw": [1, 0, 0, 0]"#, r#""quaternion_xyzw": [0, 0, 0, 0]"#, "unit quaternion"),
        (r#""quaternion_xyzw": [1, 0, 0, 0]"#, r#""quaternion_xyzw": [1, 1, 0, 0]"#, "unit quaternion"),
        (r#""radius": 0.05, "length": 0.4}"#, r#""length": 0.4}"#, "radius"),
        (r#""center": [0.3, 0, 0.8]"#, r#""center": [0.3, 0]"#, "obstacles[3]"),
    ] {
        assert!(V2.contains(from), "{from}");
        let err = QueryFile::from_json(&V2.replacen(from, to, 1)).unwrap_err().to_string();
        assert!(err.contains("queries[0] (id 7).obstacles[") && err.contains(want), "{to}: {err}");
    }
}

#[test]
fn a_files_joint_limits_widen_the_robot() {
    let r = robot();
    let mut f = QueryFile::from_json(V2).unwrap();
    let same = f.robot_for(&r).unwrap();
    assert!(
        same.joints.iter().zip(&r.joints).all(|(a, b)| (a.lower, a.upper) == (b.lower, b.upper)),
        "no limits: the robot's own"
    );
    f.joint_limits = vec![
        [-2.9671, 2.9671],
        [-1.8326, 1.8326],
        [-2.9671, 2.9671],
        [-3.0, 0.0873],
        [-2.9671, 2.9671],
        [-0.0873, 3.8223],
        [-2.9671, 2.9671],
    ];
    let wide = f.robot_for(&r).unwrap();
    let mut q = r.ready_configuration;
    q[3] = 0.05;
    assert!(!r.within_limits(&q) && wide.within_limits(&q));
    f.joint_limits[2] = [1.0, -1.0];
    assert!(f.robot_for(&r).unwrap_err().to_string().contains("joint_limits[2]"));
}

#[test]
fn a_files_own_limits_keep_the_pairs_proved_apart() {
    let r = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let dev = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    let same = dev.robot_for(&r).unwrap();
    assert_eq!(same.separated_self_pairs.len(), r.separated_self_pairs.len());
}

#[test]
fn random_primitives_v1_draws_every_shape_deterministically_with_valid_ends() {
    use flashplan_scene::RandomPrimitivesV1;
    let r = robot();
    let g = RandomPrimitivesV1::default();
    let a = generate_queries(&g, &r, r.default_floor_z, 40, 8, &|| {}).unwrap();
    let b = generate_queries(&g, &r, r.default_floor_z, 40, 8, &|| {}).unwrap();
    assert_eq!(a, b, "the same seed gives the same file");
    assert!(a.name.starts_with("random-primitives-v1"));
    let mut kinds = [0usize; 4];
    for q in &a.queries {
        assert!(q.boxes.is_empty() && (1..=6).contains(&q.obstacles.len()), "query {}", q.id);
        let checker = CollisionChecker::new(&r, &q.scene(a.floor_z)).unwrap();
        assert!(checker.is_valid(&q.q_init) && checker.is_valid(&q.q_goal), "query {}", q.id);
        for o in &q.obstacles {
            o.check().unwrap();
            kinds[match o {
                Obstacle::Box { .. } => 0,
                Obstacle::Cylinder { .. } => 1,
                Obstacle::Capsule { .. } => 2,
                Obstacle::Sphere { .. } => 3,
            }] += 1;
        }
    }
    assert!(kinds.iter().all(|&k| k >= 10), "every shape is drawn: {kinds:?}");
    // random-boxes-v1 is unchanged by the generator trait: its first query's boxes.
    let boxes = generate_queries(&RandomBoxesV1::default(), &r, r.default_floor_z, 1, 8, &|| {}).unwrap();
    assert_eq!(boxes.queries[0].boxes, RandomBoxesV1::default().scene(8, 0).0);
}

/// `Core::outward` (the certified check's supporting planes): the vector from the nearest core
/// point, so its length is the distance and its direction the distance's gradient (central
/// differences), and the core lies behind the plane through p it is normal to (no surface
/// sample in front of it by more than the distance).
#[test]
fn outward_vectors_are_the_distance_and_its_gradient() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut outside = 0;
    for _ in 0..5 {
        for o in random_obstacles(&mut rng) {
            let core = o.core();
            let surface = o.surface_points(40);
            for _ in 0..200 {
                let p: [f64; 3] = std::array::from_fn(|i| o.center()[i] + uniform(&mut rng, -0.4, 0.4));
                let d = core.distance_squared(p).sqrt();
                let v = core.outward(p);
                let length = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!((length - d).abs() < 1e-9, "{o:?} at {p:?}: outward {length}, distance {d}");
                if d < 1e-3 {
                    continue;
                }
                outside += 1;
                let n = v.map(|x| x / length);
                let e = 1e-6;
                for i in 0..3 {
                    let (mut lo, mut hi) = (p, p);
                    lo[i] -= e;
                    hi[i] += e;
                    let slope = (core.distance_squared(hi).sqrt() - core.distance_squared(lo).sqrt()) / (2.0 * e);
                    assert!((slope - n[i]).abs() < 1e-4, "{o:?} at {p:?}: axis {i} slope {slope}, normal {}", n[i]);
                }
                // Surface samples lie on the inflated surface, `inflation` beyond the core.
                for s in &surface {
                    let ahead = (0..3).map(|i| (s[i] - p[i]) * n[i]).sum::<f64>();
                    assert!(ahead <= -d + core.inflation + 1e-9, "{o:?}: a surface point {ahead} in front of {p:?}");
                }
            }
        }
    }
    assert!(outside > 1500, "only {outside} points outside");
}

/// The exact top-down footprint (what the network's occupancy grid marks) against a dense
/// search along the vertical line, and the world bounding box against the surface samples.
#[test]
fn footprints_and_bounding_boxes_match_dense_sampling() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut inside = 0;
    for _ in 0..5 {
        for o in random_obstacles(&mut rng) {
            let core = o.core();
            let half = core.aabb_half_extents();
            let surface = o.surface_points(60);
            for a in 0..3 {
                let reach = surface.iter().map(|s| (s[a] - o.center()[a]).abs()).fold(0.0, f64::max);
                assert!(reach <= half[a] + 1e-9 && half[a] - reach < 0.01, "{o:?} axis {a}: {reach} vs {}", half[a]);
            }
            for _ in 0..400 {
                let (x, y) =
                    (o.center()[0] + uniform(&mut rng, -0.3, 0.3), o.center()[1] + uniform(&mut rng, -0.3, 0.3));
                // The closest approach of the vertical line, sampled every 0.5 mm.
                let closest = (0..4000)
                    .map(|k| core.distance_squared([x, y, o.center()[2] - 1.0 + k as f64 * 5e-4]).sqrt())
                    .fold(f64::INFINITY, f64::min)
                    - core.inflation;
                let exact = core.footprint_contains(x, y);
                inside += exact as usize;
                // Exact: inside when the sampled line passes within a hair, outside when it
                // stays clear by more than the sampling step can hide.
                if closest <= 1e-9 {
                    assert!(exact, "{o:?}: ({x}, {y}) meets the obstacle");
                } else if closest > 1e-3 {
                    assert!(!exact, "{o:?}: ({x}, {y}) passes {closest} m away");
                }
            }
        }
    }
    assert!(inside > 500, "only {inside} points inside a footprint");
}

#[test]
fn an_identity_rotated_box_has_the_axis_aligned_footprint() {
    let o = Obstacle::Box { center: [0.5, -0.25, 0.3], size: [0.2, 0.1, 0.4], quaternion_xyzw: [0.0, 0.0, 0.0, 1.0] };
    let core = o.core();
    assert_eq!(core.aabb_half_extents(), [0.1, 0.05, 0.2]);
    for (x, y, expected) in [(0.5, -0.25, true), (0.6, -0.2, true), (0.61, -0.25, false), (0.5, -0.31, false)] {
        assert_eq!(core.footprint_contains(x, y), expected, "({x}, {y})");
    }
}
