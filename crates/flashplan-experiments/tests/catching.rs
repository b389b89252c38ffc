//! Ball catching: throws follow the ballistics, the success test on hand-built cases, and
//! whole episodes (a slow central throw is caught, a throw faster than perception is late).
use flashplan_experiments::catching::{catch_rotation, episode_rng, judge_catch, CatchSetup, CatchTask, Outcome};
use flashplan_robot::{EndEffector, LimitProfile, Pose, RobotModel};
use flashplan_scene::Scene;
use flashplan_sim::Ball;
use nalgebra::Vector3;

fn task() -> CatchTask {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    CatchTask::new(robot, CatchSetup::default()).unwrap()
}

#[test]
fn throws_cross_the_plane_at_their_intercept_point() {
    let setup = CatchSetup::default();
    let mut rng = episode_rng(3, 0);
    for k in 0..50 {
        let t = setup.throw(5.0 + 0.1 * k as f64, &mut rng);
        let (p, _) = Ball::new(t.launch, t.velocity).state(t.flight_time);
        assert!((p[0] - setup.plane_x).abs() < 1e-12);
        assert!((Vector3::from(p) - Vector3::from(t.intercept)).norm() < 1e-12);
        let r =
            ((t.intercept[1] - setup.disk_center[1]).powi(2) + (t.intercept[2] - setup.disk_center[2]).powi(2)).sqrt();
        assert!(r <= setup.disk_radius);
        assert!((t.launch[0] - 4.5).abs() < 1e-12 && (0.8..=1.4).contains(&t.launch[2]) && t.launch[1].abs() <= 0.3);
        assert!((t.velocity[0] + t.speed_x).abs() < 1e-12);
    }
}

#[test]
fn success_test_on_hand_built_cases() {
    let setup = CatchSetup::default();
    let v = [-7.0, 0.0, -2.0];
    let ball = [0.5, 0.1, 0.5];
    let facing = catch_rotation(v, -Vector3::z());
    let at = |p: [f64; 3], rotation| Pose { rotation, position: Vector3::from(p) };
    let (o, d, a) = judge_catch(&setup, false, &at(ball, facing), ball, v);
    assert_eq!(o, Outcome::Caught);
    assert!(d < 1e-12 && a < 1e-6);
    assert_eq!(judge_catch(&setup, false, &at([0.5, 0.16, 0.5], facing), ball, v).0, Outcome::MissedDistance);
    assert_eq!(
        judge_catch(&setup, false, &at([0.5, 0.14, 0.5], facing), ball, v).0,
        Outcome::Caught,
        "4 cm is within 5 cm"
    );
    let tilted = catch_rotation([-7.0, 0.0, 3.0], -Vector3::z()); // about 39 degrees off
    assert_eq!(judge_catch(&setup, false, &at(ball, tilted), ball, v).0, Outcome::MissedAngle);
    assert_eq!(judge_catch(&setup, true, &at(ball, facing), ball, v).0, Outcome::Collision);
}

#[test]
fn a_slow_central_throw_is_caught_and_a_throw_faster_than_perception_is_late() {
    let task = task();
    let setup = task.setup;
    let free = Scene::empty(task.robot.default_floor_z);
    // 10 m/s from 0.6 m height to the disk centre: it arrives 12 degrees down, near the tilt of
    // the ready pose, so the catch pose is close to the ready pose.
    let intercept = setup.disk_center;
    let launch = [4.5, 0.0, 0.6];
    let (velocity, flight_time) = Ball::launch_velocity(launch, intercept, -10.0, setup.gravity).unwrap();
    let slow = flashplan_experiments::catching::Throw { launch, velocity, intercept, speed_x: 10.0, flight_time };
    let e = task.episode(&slow, &free, &mut rrtc(), 0, None);
    assert_eq!(e.outcome, Outcome::Caught, "{e:?}");
    assert!(e.t_plan > 0.0 && e.t_control < e.t_arr && e.t_star <= e.t_control);
    assert!(e.distance <= 0.05 && e.angle_deg <= 20.0);

    let (velocity, flight_time) = Ball::launch_velocity(launch, intercept, -60.0, setup.gravity).unwrap();
    let fast = flashplan_experiments::catching::Throw { launch, velocity, intercept, speed_x: 60.0, flight_time };
    assert_eq!(task.episode(&fast, &free, &mut rrtc(), 0, None).outcome, Outcome::TooLate);

    // A replayed latency longer than the flight leaves no time to move.
    let e = task.episode(&slow, &free, &mut rrtc(), 0, Some(5.0));
    assert_eq!(e.outcome, Outcome::TooLate);
    assert_eq!(e.t_plan, 5.0);
}

#[test]
fn catch_scenes_spare_the_ball_and_the_ready_pose() {
    let task = task();
    let setup = task.setup;
    let mut rng = episode_rng(9, 1);
    for _ in 0..20 {
        let t = setup.throw(7.0, &mut rng);
        let scene = setup.scene(&task.robot, &t, &task.q_ready, &mut rng);
        assert!(scene.boxes.len() <= setup.max_boxes);
        let ball = Ball::new(t.launch, t.velocity);
        for k in 0..=100 {
            let (p, _) = ball.state(t.flight_time * k as f64 / 100.0);
            assert!(scene.boxes.iter().all(|b| b.distance_squared(p) > 0.0), "a box blocks the flight");
        }
        let checker = flashplan_scene::CollisionChecker::new(&task.robot, &scene).unwrap();
        assert!(checker.is_valid(&task.q_ready));
    }
}

fn rrtc() -> flashplan_planning::Classical {
    flashplan_planning::Classical::by_name("rrtconnect").unwrap()
}
