//! Scenes with obstacles the shipped network was not trained on (rotated boxes, cylinders,
//! capsules, spheres): the learned planner refuses them by name, the verified planner answers
//! with its search alone and never returns an invalid plan.
use flashplan_learned::{LearnedPlanner, ModelSource, VerifiedPlanner};
use flashplan_planning::{PlanRequest, QueryPlanner, Stage, Termination};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, Obstacle, Scene};

#[test]
fn scenes_with_other_obstacles_are_refused_by_the_network_and_searched_by_the_verified_planner() {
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
    let err = learned.plan(&checker, &q_init, &q_goal, &request).unwrap_err().to_string();
    assert!(err.contains("axis-aligned boxes only") && err.contains("1 other obstacles"), "{err}");
    let mut verified = VerifiedPlanner::new(&ModelSource::Embedded, &robot, 30.0).unwrap();
    let r = verified.plan(&checker, &q_init, &q_goal, &request).unwrap();
    assert!(r.success && r.executed().unwrap().is_valid(&checker));
    assert_eq!(r.stage, Some(Stage::Fallback));
    assert_eq!(r.feasibility, None, "no prediction was made");
}
