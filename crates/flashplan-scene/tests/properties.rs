//! Property tests: the batched check against the scalar one, and certified motions against
//! very fine sampling, on random scenes and configurations.
#![allow(clippy::needless_range_loop)] // joint loops index several arrays at once
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Obstacle, Scene, LANES};
use proptest::prelude::*;

#[path = "../../../tests/support/fixed_cases.rs"]
mod support;
use support::fixed_cases;

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

/// A configuration from 7 numbers in [0, 1] (the limits' interior and bounds).
fn config(robot: &RobotModel, u: &[f64]) -> JointVector {
    std::array::from_fn(|j| robot.joints[j].lower + (robot.joints[j].upper - robot.joints[j].lower) * u[j])
}

fn scene(robot: &RobotModel, b: &[(f64, f64, f64, f64)], sphere: (f64, f64, f64, f64)) -> Scene {
    let boxes = b
        .iter()
        .map(|&(x, y, z, s)| AlignedBox { center: [x, y, z], size: [s, 0.6 * s + 0.02, 0.4 * s + 0.02] })
        .collect();
    let (x, y, z, r) = sphere;
    let obstacles = vec![Obstacle::Sphere { center: [x, y, z], radius: r }];
    Scene::with_obstacles(boxes, obstacles, robot.default_floor_z).unwrap()
}

fn placement() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (-0.8..0.8f64, -0.8..0.8f64, 0.0..1.0f64, 0.05..0.4f64)
}

proptest! {
    #![proptest_config(fixed_cases(64))]

    #[test]
    fn the_batch_check_equals_the_scalar_check(
        boxes in prop::collection::vec(placement(), 0..6),
        ball in placement(),
        u in prop::collection::vec(prop::collection::vec(0.0..=1.0f64, 7), LANES),
    ) {
        let robot = robot();
        let checker = CollisionChecker::new(&robot, &scene(&robot, &boxes, ball)).unwrap();
        let batch: [JointVector; LANES] = std::array::from_fn(|l| config(&robot, &u[l]));
        prop_assert_eq!(checker.any_collision(&batch), batch.iter().any(|q| !checker.is_valid(q)));
    }

    #[test]
    fn a_certified_motion_is_valid_at_1e_4_rad(
        boxes in prop::collection::vec(placement(), 1..5),
        ball in placement(),
        a in prop::collection::vec(0.0..=1.0f64, 7),
        step in prop::collection::vec(-0.05..0.05f64, 7),
    ) {
        let robot = robot();
        let checker = CollisionChecker::new(&robot, &scene(&robot, &boxes, ball)).unwrap();
        let qa = config(&robot, &a);
        let u: Vec<f64> = a.iter().zip(&step).map(|(x, d)| (x + d).clamp(0.0, 1.0)).collect();
        let qb = config(&robot, &u);
        if checker.is_motion_certified(&qa, &qb) {
            let n = 2000;
            for k in 0..=n {
                let t = k as f64 / n as f64;
                let q: JointVector = std::array::from_fn(|j| qa[j] + (qb[j] - qa[j]) * t);
                prop_assert!(checker.is_valid(&q), "certified, yet invalid at t = {}", t);
            }
        }
    }
}
