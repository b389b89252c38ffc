//! Results files read back: both shapes, every field, and an error naming the field for each
//! kind of bad input.
use flashplan_planning::path::CurveKind;
use flashplan_planning::results::{read_results, ResultsError};

fn file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("flashplan-results-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const Q: &str = "[0.1, 0.2, 0.3, -1.5, 0.0, 1.5, 0.7]";

#[test]
fn both_shapes_read_with_every_field() {
    let text = format!(
        r#"{{"planner": "flashplan", "results": [
            {{"id": 3, "success": true, "status": "solved", "stage": "network", "path": [{Q}, {Q}],
              "times": [0.0, 1.0], "executed_curve": "polyline"}},
            {{"id": 4, "path": null}}]}}"#
    );
    let entries = read_results(&file("object.json", &text)).unwrap();
    assert_eq!(entries.len(), 2);
    let e = &entries[0];
    assert_eq!((e.id, e.planner.as_str(), e.success, e.status.as_str()), (3, "flashplan", true, "solved"));
    assert_eq!(e.stage.as_deref(), Some("network"));
    assert_eq!((e.path.len(), e.curve, e.times.as_deref()), (2, CurveKind::Polyline, Some(&[0.0, 1.0][..])));
    assert!(e.executed().is_ok());
    let none = &entries[1];
    assert!(!none.success && none.path.is_empty() && none.times.is_none(), "no path, no success");
    assert_eq!(none.curve, CurveKind::Spline);
    let bare = read_results(&file("list.json", &format!(r#"[{{"id": 0, "path": [{Q}]}}]"#))).unwrap();
    assert!(bare[0].success && bare[0].planner.is_empty(), "a path without `success` counts as one");
}

#[test]
fn bad_input_names_the_field() {
    let err = |name: &str, text: &str| read_results(&file(name, text)).unwrap_err().to_string();
    assert!(err("id.json", r#"[{"path": []}]"#).starts_with("results[0].id: expected a non-negative integer"));
    let short = err("short.json", r#"[{"id": 0, "path": [[1, 2, 3, 4, 5, 6]]}]"#);
    assert!(short.contains("results[0] (id 0).path[0]") && short.contains("expected 7 values"), "{short}");
    let nan = err("strings.json", r#"[{"id": 0, "path": [["a"]]}]"#);
    assert_eq!(nan, "results[0] (id 0).path[0]: expected numbers");
    let times = err("times.json", &format!(r#"[{{"id": 1, "path": [{Q}], "times": [0.0, 1.0]}}]"#));
    assert_eq!(times, "results[0] (id 1).times: 2 times for 1 path points");
    let curve = err("curve.json", &format!(r#"[{{"id": 1, "path": [{Q}], "executed_curve": "bezier"}}]"#));
    assert!(curve.starts_with("results[0] (id 1).executed_curve: unknown curve `bezier`"), "{curve}");
    assert!(err("json.json", "{nope").contains("malformed JSON"));
    assert!(err("empty.json", "  \n").ends_with("the file is empty"));
    assert!(err("shape.json", r#"{"queries": []}"#).contains("expected a list of results or an object with `results`"));
    let missing = read_results(std::path::Path::new("/nonexistent/results.json")).unwrap_err();
    assert!(matches!(missing, ResultsError::Io { .. }));
}

#[test]
fn a_written_results_file_reads_back_the_same_plans() {
    use flashplan_planning::results::{ResultRecord, ResultsFile, RunSummary};
    use flashplan_planning::{plan, PlanRequest, Termination};
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use flashplan_scene::{CollisionChecker, QueryFile};
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json");
    let queries = QueryFile::from_path(std::path::Path::new(path)).unwrap();
    let results: Vec<_> = queries.queries[..4]
        .iter()
        .map(|q| {
            let checker = CollisionChecker::new(&robot, &q.scene(queries.floor_z)).unwrap();
            let req = PlanRequest { termination: Termination::iterations(20_000), seed: 1, simplify: false };
            (q.id, plan("rrtconnect", &checker, &q.q_init, &q.q_goal, &req).unwrap())
        })
        .collect();
    let summary = RunSummary {
        planner: "rrtconnect".into(),
        queries: 4,
        solved: results.iter().filter(|(_, r)| r.success).count(),
        median_us: 0.0,
        p90_us: 0.0,
        p99_us: 0.0,
        max_us: 0.0,
        time_limit_s: 1.0,
        seed: 1,
        simplify: false,
        end_effector: "hand".into(),
        limits: "paper".into(),
    };
    let out = ResultsFile {
        planner: "rrtconnect".into(),
        queries: path.into(),
        summary,
        results: results.iter().map(|(id, r)| ResultRecord::of(*id, r)).collect(),
    };
    let text = serde_json::to_string_pretty(&out).unwrap();
    let back = read_results(&file("written.json", &text)).unwrap();
    assert_eq!(back.len(), 4);
    for (e, (id, r)) in back.iter().zip(&results) {
        assert_eq!((e.id, e.success, e.planner.as_str()), (*id, r.success, "rrtconnect"));
        assert_eq!(e.status, serde_json::to_value(r.status).unwrap().as_str().unwrap());
        // serde_json's default float parsing may differ from the written value in the last bit.
        assert_eq!(e.path.len(), r.path.len());
        assert!(e
            .path
            .iter()
            .flatten()
            .zip(r.path.iter().flatten())
            .all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs().max(1.0)));
        assert_eq!(Some(e.curve), r.executed_curve.or(Some(CurveKind::Spline)));
    }
}

#[test]
fn result_verdicts_check_each_plan_against_its_query() {
    use flashplan_planning::results::{result_verdicts, ResultEntry};
    use flashplan_planning::{plan, PlanRequest, Termination};
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use flashplan_scene::{CollisionChecker, QueryFile, Scene};
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json");
    let mut file = QueryFile::from_path(std::path::Path::new(path)).unwrap();
    file.queries.truncate(8);
    let mut checker = CollisionChecker::new(&robot, &Scene::empty(file.floor_z)).unwrap();
    let q = file
        .queries
        .iter()
        .find(|q| {
            checker.set_scene(&q.scene(file.floor_z));
            checker.is_valid(&q.q_init) && checker.is_valid(&q.q_goal)
        })
        .unwrap()
        .clone();
    checker.set_scene(&q.scene(file.floor_z));
    let req = PlanRequest { termination: Termination::iterations(50_000), seed: 0, simplify: false };
    let r = plan("rrtconnect", &checker, &q.q_init, &q.q_goal, &req).unwrap();
    assert!(r.success);
    let entry = |path: Vec<_>| ResultEntry {
        id: q.id,
        planner: "rrtconnect".into(),
        success: true,
        status: "solved".into(),
        stage: None,
        path,
        curve: r.executed_curve.unwrap_or(CurveKind::Spline),
        times: None,
    };
    let mut short = r.path.clone();
    short.pop();
    let v = result_verdicts(&file, &mut checker, &[entry(r.path.clone()), entry(short)]).unwrap();
    assert!(v[0].path_valid && v[0].executed_curve_valid && v[0].starts_at_q_init && v[0].ends_at_q_goal);
    assert!(v[1].starts_at_q_init && !v[1].ends_at_q_goal, "a path cut short misses its goal");
    let mut stranger = entry(r.path.clone());
    stranger.id = 999_999;
    let err = result_verdicts(&file, &mut checker, &[stranger]).unwrap_err();
    assert_eq!(err.to_string(), "results: id 999999 is not in the query file");
}

#[test]
fn a_query_file_is_planned_query_by_query_and_summarized() {
    use flashplan_planning::progress::Silent;
    use flashplan_planning::results::{plan_queries, RunSummary};
    use flashplan_planning::{Classical, PlanRequest, QueryPlanner};
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use flashplan_scene::QueryFile;
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut file = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    file.queries.truncate(6);
    let mut planner = Classical::by_name("rrtconnect").unwrap();
    let request = PlanRequest { seed: 5, ..PlanRequest::default() };
    let results = plan_queries(&mut planner, &robot, &file, &request, false, &mut Silent).unwrap();
    let ids: Vec<u64> = results.iter().map(|(id, _)| *id).collect();
    assert_eq!(ids, file.queries.iter().map(|q| q.id).collect::<Vec<_>>());
    // Query k plans with seed + k: the third query's answer is a plain plan with seed 7.
    let q = &file.queries[2];
    let checker = flashplan_scene::CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap();
    let alone = planner.plan(&checker, &q.q_init, &q.q_goal, &PlanRequest { seed: 7, ..request.clone() }).unwrap();
    assert_eq!(alone.path, results[2].1.path);
    let s = RunSummary::of("rrtconnect", &results, 2.0, 5, false, &robot);
    assert_eq!(s.queries, 6);
    assert_eq!(s.solved, results.iter().filter(|(_, r)| r.success).count());
    assert!(s.median_us <= s.p90_us && s.p90_us <= s.max_us);
    assert_eq!(s.end_effector, "catcher");
}
