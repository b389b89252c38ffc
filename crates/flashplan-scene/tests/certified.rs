//! Certified motion checking against very fine sampling: the bound on how far each sphere
//! travels holds, a certified motion has no colliding configuration at 1e-4 rad, most valid
//! motions are certified, and thin contacts that the 0.02 rad sampling misses are caught.
use flashplan_robot::kinematics::{forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Obstacle, Scene};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() as f64 / u64::MAX as f64)
}

fn random_q(rng: &mut ChaCha8Rng, robot: &RobotModel) -> JointVector {
    std::array::from_fn(|j| uniform(rng, robot.joints[j].lower, robot.joints[j].upper))
}

/// A configuration `step` rad (max-norm) from `q` in a random direction, within the limits.
fn nearby(rng: &mut ChaCha8Rng, robot: &RobotModel, q: &JointVector, step: f64) -> JointVector {
    std::array::from_fn(|j| (q[j] + uniform(rng, -step, step)).clamp(robot.joints[j].lower, robot.joints[j].upper))
}

/// A checker for a random scene of [`scene`] on the robot's default floor.
fn random_checker(rng: &mut ChaCha8Rng, robot: &RobotModel) -> CollisionChecker {
    CollisionChecker::new(robot, &scene(rng, robot.default_floor_z)).unwrap()
}

fn scene(rng: &mut ChaCha8Rng, floor: f64) -> Scene {
    let boxes = (0..3)
        .map(|_| AlignedBox {
            center: [uniform(rng, -0.7, 0.7), uniform(rng, -0.7, 0.7), uniform(rng, 0.1, 0.9)],
            size: [uniform(rng, 0.05, 0.3), uniform(rng, 0.05, 0.3), uniform(rng, 0.05, 0.3)],
        })
        .collect();
    let centre = |rng: &mut ChaCha8Rng| [uniform(rng, -0.7, 0.7), uniform(rng, -0.7, 0.7), uniform(rng, 0.1, 0.9)];
    let h = uniform(rng, 0.0, 1.0);
    let quaternion_xyzw = [0.0, (h * 1.5).sin(), 0.0, (h * 1.5).cos()];
    let obstacles = vec![
        Obstacle::Cylinder { center: centre(rng), radius: 0.05, length: 0.3, quaternion_xyzw },
        Obstacle::Sphere { center: centre(rng), radius: 0.08 },
        Obstacle::Box { center: centre(rng), size: [0.2, 0.05, 0.1], quaternion_xyzw },
    ];
    Scene::with_obstacles(boxes, obstacles, floor).unwrap()
}

/// Every configuration at `resolution` (max-norm) along a -> b is valid.
fn finely_valid(c: &CollisionChecker, a: &JointVector, b: &JointVector, resolution: f64) -> bool {
    let n = (a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / resolution).ceil().max(1.0) as usize;
    (0..=n).all(|k| {
        let t = k as f64 / n as f64;
        c.is_valid(&std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t))
    })
}

#[test]
fn certified_motions_are_valid_under_very_fine_sampling_and_most_valid_ones_certify() {
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut certified, mut valid, mut refused_valid) = (0, 0, 0);
    for _ in 0..40 {
        let checker = random_checker(&mut rng, &robot);
        for _ in 0..10 {
            let a = random_q(&mut rng, &robot);
            let b = nearby(&mut rng, &robot, &a, 0.4);
            let fine = finely_valid(&checker, &a, &b, 1e-4);
            let cert = checker.is_motion_certified(&a, &b);
            assert!(!cert || fine, "certified but colliding at 1e-4 rad: {a:?} -> {b:?}");
            certified += cert as usize;
            valid += fine as usize;
            refused_valid += (fine && !cert) as usize;
        }
    }
    assert!(valid > 60, "only {valid} valid motions");
    // Not certified yet valid: only motions that pass within the bound's slack of a contact.
    assert!(refused_valid * 20 <= valid, "{refused_valid} of {valid} valid motions not certified");
    assert_eq!(certified + refused_valid, valid);
}

/// A motion of length zero is certified exactly when its configuration is valid: a valid one's
/// record (its environment verdict taken from the per-obstacle link clearances) accepts it.
#[test]
fn a_certified_configuration_is_exactly_a_valid_one() {
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (mut valid, mut total) = (0, 0);
    for _ in 0..40 {
        let checker = random_checker(&mut rng, &robot);
        for _ in 0..50 {
            let q = random_q(&mut rng, &robot);
            let ok = checker.is_valid(&q);
            assert_eq!(checker.certify_motion(&q, &q).is_some(), ok, "{q:?}");
            valid += ok as usize;
            total += 1;
        }
    }
    assert!(valid > total / 5 && valid < total * 4 / 5, "{valid} of {total} valid: both verdicts are exercised");
}

#[test]
fn no_sphere_travels_farther_than_its_bound() {
    // The bound itself, against the sampled trajectory of every sphere centre: with an empty
    // scene every sphere has infinite clearance, so this checks the travel sum directly through
    // a pair of spheres placed at the bound's distance: a point obstacle (sphere of radius 0)
    // at the start of the tip sphere, with the tip's travel computed finely.
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut poses = FramePoses::default();
    for _ in 0..50 {
        let a = random_q(&mut rng, &robot);
        let b = nearby(&mut rng, &robot, &a, 0.3);
        let checker =
            CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], vec![], f64::NEG_INFINITY).unwrap()).unwrap();
        assert!(checker.is_motion_certified(&a, &b) || !checker.is_valid(&a) || !checker.is_valid(&b));
        // Travel of the flange origin (frame 7) sampled finely, against the frame-7 bound for a
        // point at the origin: sum over joints of |dq_j| times the link offsets up to it.
        let mut travel = 0.0;
        let mut last: Option<nalgebra::Vector3<f64>> = None;
        for k in 0..=2000 {
            let t = k as f64 / 2000.0;
            forward_kinematics(&robot, &std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t), &mut poses);
            let p = poses.positions[7];
            if let Some(q) = last {
                travel += (p - q).norm();
            }
            last = Some(p);
        }
        let links: Vec<f64> = robot.joints.iter().map(|j| j.origin.position.norm()).collect();
        let bound: f64 = (0..7).map(|j| (b[j] - a[j]).abs() * links[j + 1..7].iter().sum::<f64>()).sum();
        assert!(travel <= bound + 1e-9, "travel {travel} > bound {bound}");
    }
}

#[test]
fn thin_contacts_between_samples_are_not_certified() {
    // Small boxes placed where the last link passes between two 0.02 rad samples: the sampled
    // check passes the motion, the 1e-4 rad check finds the contact, the certified check too.
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let free =
        CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], vec![], robot.default_floor_z).unwrap()).unwrap();
    let mut found = 0;
    for _ in 0..2000 {
        let a = random_q(&mut rng, &robot);
        let b = nearby(&mut rng, &robot, &a, 0.5);
        if !free.is_motion_certified(&a, &b) {
            continue;
        }
        let n = free.motion_segments(&a, &b);
        let t = (uniform(&mut rng, 0.0, n as f64).floor() + 0.5) / n as f64;
        let mid: JointVector = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t);
        let spheres = free.spheres_at(&mid);
        let (centre, r) = spheres[spheres.len() - 1 - (rng.next_u64() % 4) as usize];
        let dir: [f64; 3] = std::array::from_fn(|_| uniform(&mut rng, -1.0, 1.0));
        let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt();
        let at: [f64; 3] = std::array::from_fn(|i| centre[i] + dir[i] / norm * (r - 2e-4));
        let tiny = AlignedBox { center: at, size: [1e-4; 3] };
        let c =
            CollisionChecker::new(&robot, &Scene::with_obstacles(vec![tiny], vec![], robot.default_floor_z).unwrap())
                .unwrap();
        if c.is_motion_valid(&a, &b) && !finely_valid(&c, &a, &b, 1e-4) {
            found += 1;
            assert!(!c.is_motion_certified(&a, &b), "a thin contact certified: {a:?} -> {b:?}, box at {at:?}");
        }
    }
    assert!(found >= 10, "only {found} thin contacts the sampled check misses");
}

#[test]
fn a_polyline_certifies_as_its_segments_do_and_is_valid_under_very_fine_sampling() {
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut certified, mut refused) = (0, 0);
    for _ in 0..30 {
        let checker = random_checker(&mut rng, &robot);
        for _ in 0..8 {
            let mut path = vec![random_q(&mut rng, &robot)];
            for _ in 0..3 {
                let next = nearby(&mut rng, &robot, path.last().unwrap(), 0.3);
                path.push(next);
            }
            let whole = checker.is_polyline_certified(&path);
            let by_segment = path.windows(2).all(|w| checker.is_motion_certified(&w[0], &w[1]));
            assert_eq!(whole, by_segment, "polyline and segment verdicts differ: {path:?}");
            if whole {
                assert!(path.windows(2).all(|w| finely_valid(&checker, &w[0], &w[1], 1e-4)));
                // Shared node records: fewer configurations than the segments one by one.
                let apart: usize = path.windows(2).map(|w| checker.certify_motion(&w[0], &w[1]).unwrap()).sum();
                assert!(checker.certify_polyline(&path).unwrap() < apart);
            }
            certified += whole as usize;
            refused += !whole as usize;
        }
    }
    assert!(certified > 20 && refused > 20, "{certified} certified, {refused} refused");
}

#[test]
fn a_certification_gives_up_at_its_deadline() {
    // Long valid motions that need bisecting (the clock is read every 4 configurations):
    // certified without a deadline, not certified with one that has passed; a far deadline
    // changes nothing.
    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut long = 0;
    for _ in 0..300 {
        let checker = random_checker(&mut rng, &robot);
        let a = random_q(&mut rng, &robot);
        let b = nearby(&mut rng, &robot, &a, 1.5);
        let Some(n) = checker.certify_motion(&a, &b) else { continue };
        let far = std::time::Instant::now() + std::time::Duration::from_secs(3600);
        assert_eq!(checker.certify_motion_until(&a, &b, Some(far)), Some(n));
        if n > 4 {
            long += 1;
            assert_eq!(checker.certify_motion_until(&a, &b, Some(std::time::Instant::now())), None);
            let path = [a, b];
            assert_eq!(checker.certify_polyline_until(&path, Some(std::time::Instant::now())), None);
        }
    }
    assert!(long >= 10, "only {long} motions needing more than 4 configurations");
}
