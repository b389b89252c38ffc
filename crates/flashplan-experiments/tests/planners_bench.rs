//! Every planner on every query: one call per (planner, query), the summaries count them, the
//! files have one line each, and a checker per query is required.
use flashplan_experiments::planners_bench::run_planners_bench;
use flashplan_planning::progress::Silent;
use flashplan_planning::{Classical, QueryPlanner, Termination};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

#[test]
fn every_planner_plans_every_query_and_the_files_list_them() {
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json");
    let mut file = QueryFile::from_path(std::path::Path::new(path)).unwrap();
    file.queries.truncate(5);
    let checkers: Vec<CollisionChecker> =
        file.queries.iter().map(|q| CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap()).collect();
    let mut planners: Vec<(String, Box<dyn QueryPlanner>)> = ["rrtconnect", "prm"]
        .iter()
        .map(|n| (n.to_string(), Box::new(Classical::by_name(n).unwrap()) as Box<dyn QueryPlanner>))
        .collect();
    let term = Termination::iterations(20_000);
    let bench = run_planners_bench(&mut planners, &file, &checkers, &term, 0, &mut Silent).unwrap();
    assert_eq!(bench.calls.len(), 2 * 5);
    for p in &bench.planners {
        let solved = bench.calls.iter().filter(|c| c.planner == p.planner && c.success).count();
        assert_eq!((p.queries, p.solved, p.solved_times_us.len()), (5, solved, solved));
        assert_eq!(p.success_rate, solved as f64 / 5.0);
        assert!(p.latency.median_us <= p.latency.max_us);
    }
    assert!(bench.planners[0].solved > 0, "RRT-Connect solves some of the first dev queries");
    assert_eq!(bench.latency_csv().lines().count(), 1 + 10);
    assert_eq!(bench.summary_csv().lines().count(), 1 + 2);
    // The same seeds, the same plans.
    let again = run_planners_bench(&mut planners, &file, &checkers, &term, 0, &mut Silent).unwrap();
    let key = |b: &flashplan_experiments::planners_bench::PlannersBench| -> Vec<(bool, u64)> {
        b.calls.iter().map(|c| (c.success, c.validity_checks)).collect()
    };
    assert_eq!(key(&bench), key(&again));
    let err = run_planners_bench(&mut planners, &file, &checkers[..2], &term, 0, &mut Silent).unwrap_err();
    assert!(err.to_string().contains("one per query"));
}
