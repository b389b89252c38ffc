//! Scenes with obstacles the shipped network was not trained on (rotated boxes, cylinders,
//! capsules, spheres): the network encodes them (exact footprints and contacts) and predicts,
//! the verified planner never returns an invalid plan, and a scene with more obstacles than the
//! network's context holds is refused by name and searched by the verified planner alone.
use flashplan_learned::{encode_query, LearnedPlanner, ModelSource, VerifiedPlanner};
use flashplan_planning::{PlanRequest, QueryPlanner, Stage, Termination};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, Obstacle, Scene};

#[test]
fn scenes_with_other_obstacles_are_encoded_and_the_verified_planner_stays_valid() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let q_init = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    let q_goal = [1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    // A tilted post where the arm sweeps from one side to the other.
    let post = Obstacle::Cylinder {
        center: [0.55, 0.0, 0.4],
        radius: 0.06,
        length: 0.5,
        quaternion_xyzw: [0.0, 0.2588190, 0.0, 0.9659258],
    };
    let scene = Scene::with_obstacles(vec![], vec![post], robot.default_floor_z).unwrap();
    let checker = CollisionChecker::new(&robot, &scene).unwrap();
    assert!(checker.is_valid(&q_init) && checker.is_valid(&q_goal) && !checker.is_motion_valid(&q_init, &q_goal));
    let request = PlanRequest { termination: Termination::either(30.0, 100_000), seed: 2, simplify: false };
    let mut learned = LearnedPlanner::new(&ModelSource::Embedded, &robot).unwrap();
    let r = learned.plan(&checker, &q_init, &q_goal, &request).unwrap();
    assert!(r.feasibility.is_some(), "the network predicted");
    // The post reaches the network: the context row and the grid differ from the empty scene's.
    let empty =
        CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], vec![], robot.default_floor_z).unwrap()).unwrap();
    let config = learned.network().config().clone();
    let encode = |c: &CollisionChecker| {
        let (mut grid, mut probe) = (vec![0.0f32; config.grid_len()], vec![0.0f32; config.probe_len()]);
        let context = encode_query(&robot, &config, c, &q_init, &q_goal, (&mut grid, &mut probe)).unwrap();
        (context, grid)
    };
    let ((context, grid), (bare, bare_grid)) = (encode(&checker), encode(&empty));
    assert_eq!(context[2][6], 1.0);
    assert_eq!(bare[2][6], 0.0);
    assert!(grid.iter().zip(&bare_grid).filter(|(a, b)| a != b).count() > 10);
    let mut verified = VerifiedPlanner::new(&ModelSource::Embedded, &robot, 30.0).unwrap();
    let r = verified.plan(&checker, &q_init, &q_goal, &request).unwrap();
    assert!(r.success && r.executed().unwrap().is_valid(&checker));

    // Seven obstacles: more than the context holds; the network says so, the search answers.
    let mut posts: Vec<Obstacle> =
        (0..6).map(|k| Obstacle::Sphere { center: [-0.6 + 0.2 * k as f64, -0.7, 0.3], radius: 0.03 }).collect();
    posts.push(post);
    let crowded =
        CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], posts, robot.default_floor_z).unwrap()).unwrap();
    let err = learned.plan(&crowded, &q_init, &q_goal, &request).unwrap_err().to_string();
    assert!(err.contains("7 obstacles") && err.contains("at most 6"), "{err}");
    let r = verified.plan(&crowded, &q_init, &q_goal, &request).unwrap();
    assert!(r.success && r.executed().unwrap().is_valid(&crowded));
    assert_eq!(r.stage, Some(Stage::Fallback));
    assert_eq!(r.feasibility, None, "no prediction was made");
}
