//! The robot and collision timing loops: every algorithm timed on every input, the inputs
//! split by their verdicts, nothing timed from nothing.
use flashplan_experiments::timing_loops::{per_input_ns, random_states, time_collision, time_robot, NsDistribution};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

#[test]
fn distributions_are_nearest_rank_over_the_inputs() {
    let d = NsDistribution::of((1..=100).rev().map(f64::from).collect());
    assert_eq!((d.median_ns, d.p90_ns, d.p99_ns, d.max_ns, d.samples), (51.0, 90.0, 99.0, 100.0, 100));
    assert_eq!(NsDistribution::of(Vec::new()).samples, 0);
    let mut calls = 0;
    let times = per_input_ns(&[1, 2, 3], 4, |_| calls += 1);
    assert_eq!(times.len(), 3);
    assert!(times.iter().all(|t| t.is_finite() && *t >= 0.0));
    assert_eq!(calls, 3 + 5 * 3 * 4, "one warm-up per input, then 5 rounds of 4 calls");
}

#[test]
fn the_robot_timings_cover_every_algorithm_and_state() {
    let model = robot();
    let states = random_states(&model, 6);
    assert_eq!(states, random_states(&model, 6), "deterministic");
    for s in &states {
        assert!((0..7).all(|i| (model.joints[i].lower..=model.joints[i].upper).contains(&s.q[i])));
        assert!((0..7).all(|i| s.tau[i].abs() <= model.effort_limits[i]));
    }
    let t = time_robot(&model, &states, 3, 1).unwrap();
    let names: Vec<&str> = t.results.keys().copied().collect();
    assert_eq!(names, ["aba", "crba", "fk", "fk_jacobian", "gravity", "ik", "rnea"]);
    assert!(t.results.values().all(|d| d.samples == 6 && d.median_ns > 0.0 && d.max_ns >= d.median_ns));
    assert_eq!((t.end_effector, t.states), ("catcher", 6));
    assert!(time_robot(&model, &[], 3, 1).is_none(), "nothing to time");
}

#[test]
fn the_collision_timings_split_configurations_and_lines_by_their_verdicts() {
    let model = robot();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json");
    let mut file = QueryFile::from_path(std::path::Path::new(path)).unwrap();
    file.queries.truncate(6);
    let t = time_collision(&model, &file).unwrap();
    assert_eq!(t.queries, 6);
    assert_eq!(t.is_valid_all.samples, 6 * 32, "q_init, q_goal and 30 random configurations per query");
    assert_eq!(t.is_valid_valid_configs.samples + t.is_valid_invalid_configs.samples, 6 * 32);
    let mut checker = CollisionChecker::new(&model, &file.queries[0].scene(file.floor_z)).unwrap();
    let free_lines = file
        .queries
        .iter()
        .filter(|q| {
            checker.set_scene(&q.scene(file.floor_z));
            checker.is_motion_valid(&q.q_init, &q.q_goal)
        })
        .count();
    assert_eq!(t.is_motion_valid_valid_lines.samples, free_lines);
    assert_eq!(t.is_motion_valid_invalid_lines.samples, 6 - free_lines);
    assert_eq!(t.any_collision_free_batch.samples, t.is_valid_on_the_same_batch.samples);
}
