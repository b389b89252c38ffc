//! Ball catching: throws follow the ballistics, the success test on hand-built cases, the
//! ready pose's optimisation, the fastest of many goals, whole episodes (a central throw is
//! caught, a throw faster than perception is late) and determinism with replayed latencies.
mod common;
use common::{rrtc, task};

use flashplan_experiments::catching::{
    catch_goals, catch_pose, catch_rotation, episode_rng, judge_catch, optimise_ready_pose, roll_toward,
    straight_line_time, CatchSetup, CatchTiming, Outcome, Throw, CATCH_IK_SOLUTIONS,
};
use flashplan_robot::dynamics::DynamicsWorkspace;
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::Pose;
use flashplan_scene::{CollisionChecker, Scene};
use flashplan_sim::Ball;
use nalgebra::Vector3;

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
        assert!((t.launch[0] - 4.8).abs() < 1e-12 && (0.8..=1.4).contains(&t.launch[2]) && t.launch[1].abs() <= 0.3);
        assert!((t.velocity[0] + t.speed_x).abs() < 1e-12);
    }
}

#[test]
fn success_test_on_hand_built_cases() {
    let setup = CatchSetup::default();
    let v = [-7.0, 0.0, -2.0];
    let ball = [0.8, 0.1, 0.5];
    let facing = catch_rotation(v, -Vector3::z());
    let at = |p: [f64; 3], rotation| Pose { rotation, position: Vector3::from(p) };
    let (o, d, a) = judge_catch(&setup, false, &at(ball, facing), ball, v);
    assert_eq!(o, Outcome::Caught);
    assert!(d < 1e-12 && a < 1e-6);
    assert_eq!(judge_catch(&setup, false, &at([0.8, 0.16, 0.5], facing), ball, v).0, Outcome::MissedDistance);
    assert_eq!(
        judge_catch(&setup, false, &at([0.8, 0.14, 0.5], facing), ball, v).0,
        Outcome::Caught,
        "4 cm is within 5 cm"
    );
    let tilted = catch_rotation([-7.0, 0.0, 3.0], -Vector3::z()); // about 39 degrees off
    assert_eq!(judge_catch(&setup, false, &at(ball, tilted), ball, v).0, Outcome::MissedAngle);
    assert_eq!(judge_catch(&setup, true, &at(ball, facing), ball, v).0, Outcome::Collision);
}

#[test]
fn a_central_throw_is_caught_and_a_throw_faster_than_perception_is_late() {
    let task = task();
    let setup = task.setup;
    let free = Scene::empty(task.robot.default_floor_z);
    // 8 m/s, 15 cm off the disk centre.
    let intercept = [setup.plane_x, 0.1, setup.disk_center[2] + 0.1];
    let launch = [setup.launch_x, 0.0, 1.1];
    let (velocity, flight_time) = Ball::launch_velocity(launch, intercept, -8.0, setup.gravity).unwrap();
    let throw = Throw { launch, velocity, intercept, speed_x: 8.0, flight_time };
    for timing in [CatchTiming::Topp, CatchTiming::Uniform] {
        let e = task.episode(&throw, &free, &mut rrtc(), timing, 0, None);
        assert_eq!(e.outcome, Outcome::Caught, "{e:?}");
        assert!(e.t_plan > 0.0 && e.t_control < e.t_arr && e.t_star <= e.t_control);
        assert!(e.distance <= 0.05 && e.angle_deg <= 20.0);
        // Computed-torque tracking with the torque margin: the arm is where the plan says.
        assert!(e.tracking_error < 0.01, "{timing:?}: tracking error {} rad", e.tracking_error);
        assert!(e.goals >= CATCH_IK_SOLUTIONS / 2, "only {} goals", e.goals);
    }
    let topp = task.episode(&throw, &free, &mut rrtc(), CatchTiming::Topp, 0, None);
    let uniform = task.episode(&throw, &free, &mut rrtc(), CatchTiming::Uniform, 0, None);
    assert!(topp.t_star < uniform.t_star, "time-optimal {} vs uniform {}", topp.t_star, uniform.t_star);

    let (velocity, flight_time) = Ball::launch_velocity(launch, intercept, -60.0, setup.gravity).unwrap();
    let fast = Throw { launch, velocity, intercept, speed_x: 60.0, flight_time };
    assert_eq!(task.episode(&fast, &free, &mut rrtc(), CatchTiming::Topp, 0, None).outcome, Outcome::TooLate);

    // A replayed latency longer than the flight leaves no time to move.
    let e = task.episode(&throw, &free, &mut rrtc(), CatchTiming::Topp, 0, Some(5.0));
    assert_eq!(e.outcome, Outcome::TooLate);
    assert_eq!(e.t_plan, 5.0);
}

#[test]
fn the_ready_pose_optimisation_is_deterministic_and_collision_free() {
    let task = task();
    let again = optimise_ready_pose(&task.robot, &task.setup).unwrap();
    assert_eq!(again.q, task.q_ready);
    assert_eq!(again.p90_s, task.ready.p90_s);
    let checker = CollisionChecker::new(&task.robot, &Scene::empty(task.robot.default_floor_z)).unwrap();
    assert!(checker.is_valid(&task.q_ready));
    assert!(task.ready.candidates >= 8 && task.ready.reachable_poses * 10 >= task.ready.sample_poses * 9);
    assert!(task.ready.p90_s > 0.0 && task.ready.p90_s <= task.ready.max_s);
    assert!(task.ready.p90_s < 0.4, "p90 {} s", task.ready.p90_s);
}

#[test]
fn the_fastest_goal_is_never_slower_than_the_first_ik_solution() {
    let task = task();
    let setup = task.setup;
    let free = CollisionChecker::new(&task.robot, &Scene::empty(task.robot.default_floor_z)).unwrap();
    let mut ws = DynamicsWorkspace::default();
    let alpha = 1.0 - setup.torque_margin;
    let mut rng = episode_rng(4, 0);
    let (mut faster, mut compared) = (0, 0);
    for _ in 0..30 {
        let throw = setup.baseline_throw(&mut rng);
        let pose = catch_pose(&setup, &throw);
        let goals = catch_goals(&task, &pose, &free);
        // The plain IK's answer: the solution nearest the ready pose.
        let opts = IkOptions { free_roll: true, ..IkOptions::default() };
        let Ok(Ok(first)) = solve_ik(&task.robot, &pose, &task.q_ready, &opts, |q| free.is_valid(q)) else {
            continue;
        };
        assert!(!goals.is_empty());
        let best = straight_line_time(&task.robot, &task.q_ready, &goals[0], alpha, &mut ws);
        let plain = straight_line_time(&task.robot, &task.q_ready, &first[0].q, alpha, &mut ws);
        assert!(best <= plain + 1e-9, "the chosen goal ({best} s) is slower than the first IK solution ({plain} s)");
        compared += 1;
        faster += (best < plain * 0.99) as usize;
        // Ranked fastest first, distinct, collision-free.
        let times: Vec<f64> =
            goals.iter().map(|g| straight_line_time(&task.robot, &task.q_ready, g, alpha, &mut ws)).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
        assert!(goals.iter().all(|g| free.is_valid(g)));
    }
    assert!(compared >= 25, "{compared}");
    assert!(faster > 0, "the goal set never beat the nearest solution");
}

#[test]
fn catching_is_deterministic_per_seed_with_replayed_latencies() {
    let task = task();
    let setup = task.setup;
    let run = || {
        let mut planner = rrtc();
        (0..6)
            .map(|k| {
                let mut rng = episode_rng(11, k);
                let throw = setup.baseline_throw(&mut rng);
                let scene = setup.scene(&task.robot, &throw, &task.q_ready, &mut rng);
                let e = task.episode(&throw, &scene, &mut planner, CatchTiming::Topp, k, Some(0.05));
                (e.outcome, e.t_star.to_bits(), e.distance.to_bits(), e.goals)
            })
            .collect::<Vec<_>>()
    };
    let first = run();
    assert_eq!(first, run());
    assert!(first.iter().any(|e| e.0 == Outcome::Caught));
}

#[test]
fn catch_scenes_spare_the_ball_and_the_ready_pose() {
    let task = task();
    let setup = task.setup;
    let mut rng = episode_rng(9, 1);
    for _ in 0..20 {
        let t = setup.throw(7.0, &mut rng);
        assert!(CatchSetup { launch_x: 0.5, ..setup }.validate().is_err());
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

#[test]
fn the_catchers_free_roll_turns_the_wrist_toward_the_ready_pose_and_keeps_the_catch() {
    use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
    let t = task();
    let mut poses = FramePoses::default();
    let mut goal = t.ready.table[3].1[0];
    goal[6] = if t.q_ready[6] > 0.0 { -2.5 } else { 2.5 };
    let rolled = roll_toward(&t.robot, &goal, &t.q_ready, &mut poses).expect("the catcher sits on the last axis");
    assert_eq!(rolled[6], t.q_ready[6]);
    assert_eq!(&rolled[..6], &goal[..6]);
    forward_kinematics(&t.robot, &goal, &mut poses);
    let before = end_effector_pose(&t.robot, &poses);
    forward_kinematics(&t.robot, &rolled, &mut poses);
    let after = end_effector_pose(&t.robot, &poses);
    assert!((before.position - after.position).norm() < 1e-9);
    let mut ws = DynamicsWorkspace::default();
    let alpha = 1.0 - t.setup.torque_margin;
    assert!(
        straight_line_time(&t.robot, &t.q_ready, &rolled, alpha, &mut ws)
            < straight_line_time(&t.robot, &t.q_ready, &goal, alpha, &mut ws)
    );
}

/// Counts what a run reports.
#[derive(Default)]
struct Counted(Vec<(String, u64, u64)>);

impl flashplan_experiments::progress::Progress for Counted {
    fn start(&mut self, what: &str, total: u64) {
        self.0.push((what.to_string(), total, 0));
    }
    fn advance(&mut self, steps: u64) {
        self.0.last_mut().unwrap().2 += steps;
    }
    fn finish(&mut self) {}
}

#[test]
fn table_one_runs_every_row_on_the_same_throws_and_reports_its_progress() {
    use flashplan_experiments::table1::{self, run_table1, Latency, Row, Table1Options};
    let task = task();
    let row = |label: &str, latency| Row {
        label: label.into(),
        planner: Box::new(rrtc()),
        latency,
        timing: CatchTiming::Topp,
        replan: false,
    };
    let mut rows =
        vec![row("live", Latency::Live), row("zero", Latency::Zero), row("slow", Latency::Replay(vec![0.5]))];
    let options = Table1Options {
        episodes: 4,
        seed: 3,
        sweep_throws: 2,
        sweep_min: 9.0,
        sweep_max: 9.5,
        keep_sweep_episodes: true,
    };
    let mut progress = Counted::default();
    let table = run_table1(&task, &mut rows, &options, &mut progress);
    assert_eq!(table.rows.len(), 3);
    assert!(table.baseline.iter().all(|b| b.len() == 4));
    // The same throws: the same intercepts, row by row.
    for k in 0..4 {
        assert_eq!(table.baseline[0][k].intercept, table.baseline[1][k].intercept);
        assert_eq!(table.baseline[1][k].t_plan, 0.0);
        assert_eq!(table.baseline[2][k].t_plan, 0.5);
    }
    // Half a second of planning leaves no time for any of these throws.
    assert!(table.baseline[2].iter().all(|e| e.outcome != Outcome::Caught));
    assert!(table.rows[2].success_rate <= table.rows[1].success_rate);
    let steps = table.sweep[0].len();
    assert!((1..=3).contains(&steps) && table.sweep.iter().all(|s| s.len() == steps));
    assert_eq!(table.sweep_episodes.len(), 3 * 2 * steps);
    assert_eq!(progress.0[0], ("catch".to_string(), 4, 4));
    assert_eq!(progress.0[1].0, "sweep");
    assert_eq!(progress.0[1].2, 2 * steps as u64);
    // The files: a header, then one line per episode / row / step.
    let episodes = table.episodes_csv();
    assert_eq!(episodes.lines().count(), 1 + 3 * 4 + 3 * 2 * steps);
    assert_eq!(episodes.lines().filter(|l| l.starts_with("baseline,")).count(), 3 * 4);
    let columns = table1::EPISODES_CSV_HEADER.split(',').count();
    assert!(episodes.lines().all(|l| l.split(',').count() == columns));
    let summary = table.summary_csv();
    assert_eq!(summary.lines().count(), 1 + 3);
    assert!(summary.lines().nth(3).unwrap().starts_with("slow,topp,replay,4,"));
    assert_eq!(table.sweep_csv().lines().count(), 1 + 3 * steps);
    let md = table.markdown(&task, &options);
    assert!(["| live |", "| zero |", "| slow |"].iter().all(|r| md.contains(r)), "{md}");
    assert!(md.contains(&task.ready.describe()));
    // The same throws as planning queries: the ready pose to each throw's fastest goal.
    let queries = table1::catch_queries(&task, options.seed, 4).unwrap();
    assert!(!queries.queries.is_empty() && queries.queries.len() <= 4);
    assert!(queries.queries.windows(2).all(|w| w[0].id < w[1].id));
    assert!(queries.queries.iter().all(|q| q.q_init == task.q_ready));
}

#[test]
fn the_spatial_grid_times_the_cells_inside_the_disk() {
    use flashplan_experiments::spatial::spatial_grid;
    let task = task();
    let mut planner = rrtc();
    let mut progress = Counted::default();
    let grid = spatial_grid(&task, &mut planner, 4, 1, 0, &mut progress).unwrap();
    assert_eq!(grid.cells.len(), 4);
    // The corner cells' centres lie outside the disk (1.06 r from its centre); the inner ones
    // are reached from the ready pose.
    for (i, j) in [(0, 0), (0, 3), (3, 0), (3, 3)] {
        assert!(grid.cells[j][i].is_none(), "corner ({i}, {j})");
    }
    assert!([(1, 1), (1, 2), (2, 1), (2, 2)].iter().all(|&(i, j)| grid.cells[j][i].is_some_and(|t| t > 0.0)));
    let timed = grid.cells.iter().flatten().filter(|c| c.is_some()).count();
    assert_eq!(grid.csv().lines().count(), 1 + timed);
    let (y, z) = grid.centre(0, 0);
    let (c, r) = (task.setup.disk_center, task.setup.disk_radius);
    assert!((y - (c[1] - 0.75 * r)).abs() < 1e-12 && (z - (c[2] - 0.75 * r)).abs() < 1e-12);
    assert_eq!(progress.0[0].1, 16, "one step per cell");
}

#[test]
fn replayed_latencies_are_read_in_ms_and_bad_lines_named() {
    use flashplan_experiments::table1::Latency;
    assert_eq!(Latency::replay_ms("1.5\n\n 2 \n", "f.txt").unwrap(), Latency::Replay(vec![1.5e-3, 2e-3]));
    for (text, want) in [("1\nx\n", "f.txt:2"), ("-1\n", "f.txt:1"), ("\n\n", "no latencies"), ("inf", "f.txt:1")] {
        let err = Latency::replay_ms(text, "f.txt").unwrap_err();
        assert!(err.contains(want), "{text:?}: {err}");
    }
}
