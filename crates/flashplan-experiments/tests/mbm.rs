//! The MotionBenchMaker benchmark on a small synthetic reference directory (the real one is
//! another project's data, outside the repository): VAMP's files read, every family planned
//! with its joint limits and no floor, ratios against VAMP's figures.
use flashplan_experiments::mbm::{read_vamp_summary, read_vamp_times, run_mbm_bench, FAMILIES};
use flashplan_planning::progress::Silent;
use flashplan_planning::{Classical, PlanRequest, QueryPlanner};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

const Q0: &str = "[-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8]";
const Q1: &str = "[1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8]";

fn family_file(family: &str) -> String {
    // A tilted slab in front of the robot, away from the straight line's sweep, and no floor.
    format!(
        r#"{{"name": "mbm-{family}", "seed": 0, "robot": "panda", "floor_z": null,
  "joint_limits": [[-2.9671, 2.9671], [-1.8326, 1.8326], [-2.9671, 2.9671], [-3.0718, 0.0873], [-2.9671, 2.9671], [-0.0873, 3.8223], [-2.9671, 2.9671]],
  "queries": [{{"id": 1, "boxes": [], "obstacles": [
     {{"type": "box", "center": [0.0, 0.0, 1.6], "size": [0.4, 0.4, 0.05], "quaternion_xyzw": [0.0, 0.1305262, 0.0, 0.9914449]}},
     {{"type": "capsule", "center": [-0.6, 0.0, 0.2], "radius": 0.03, "length": 0.2}}],
   "q_init": {Q0}, "q_goal": {Q1}}}]}}"#
    )
}

fn summary() -> String {
    let per: Vec<String> = FAMILIES
        .iter()
        .map(|f| {
            let round = |median: f64| {
                format!(r#"{{"round": 1, "n": 1, "solved": 1, "us": {{"median": {median}, "p90": 20.0, "p99": 30.0, "max": 40.0}}}}"#)
            };
            format!(r#""{f}": {{"default": [{}, {}, {}], "1e4": []}}"#, round(10.0), round(12.0), round(11.0))
        })
        .collect();
    format!(r#"{{"per_family": {{{}}}}}"#, per.join(", "))
}

fn csv() -> String {
    let mut out = String::from("family,id,vamp_valid,straight_line_valid,n_obstacles,setting,round,solved,nanoseconds,iterations,wall_ns,carried_over\n");
    for f in FAMILIES {
        out += &format!("{f},1,True,True,2,default,1,True,11000,1,20000,False\n{f},1,True,True,2,default,2,True,12000,1,20000,False\n{f},1,True,True,2,1e4,1,True,9000,1,9000,False\n");
    }
    out
}

#[test]
fn vamp_figures_are_the_median_over_rounds() {
    let v = read_vamp_summary(&summary(), "s.json").unwrap();
    assert_eq!(v.len(), 7);
    assert_eq!((v["box"].median_us, v["box"].p99_us, v["box"].solved), (11.0, 30.0, 1));
    let t = read_vamp_times(&csv(), "v.csv").unwrap();
    assert_eq!(t["cage"], vec![11.0], "default setting, round 1, in us");
    assert!(read_vamp_summary("{}", "s.json").is_err());
    assert!(read_vamp_times("family,id\nbox,1\n", "v.csv").unwrap_err().to_string().contains("no column"));
}

#[test]
fn every_family_is_planned_beside_vamps_figures() {
    let dir = std::env::temp_dir().join(format!("flashplan-mbm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in FAMILIES {
        std::fs::write(dir.join(format!("{f}.json")), family_file(f)).unwrap();
    }
    std::fs::write(dir.join("vamp_rrtc_mbm-summary.json"), summary()).unwrap();
    std::fs::write(dir.join("vamp_rrtc_mbm.csv"), csv()).unwrap();
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let mut planners: Vec<(String, Box<dyn QueryPlanner>)> =
        vec![("rrtconnect".into(), Box::new(Classical::by_name("rrtconnect").unwrap()))];
    let bench = run_mbm_bench(&dir, &mut planners, &robot, &PlanRequest::default(), &mut Silent).unwrap();
    assert_eq!(bench.results.len(), 7);
    for r in &bench.results {
        assert_eq!((r.problems, r.solved), (1, 1), "{}", r.family);
        let ratio = r.median_over_vamp.unwrap();
        assert!((ratio - r.latency.median_us / 11.0).abs() < 1e-9);
    }
    assert!(bench.csv().lines().count() == 8 && bench.csv().contains("table_under_pick,rrtconnect,1,1,"));
    assert_eq!(bench.vamp_times_us["box"], vec![11.0]);
    // A family missing from the directory is named.
    std::fs::remove_file(dir.join("cage.json")).unwrap();
    let err = run_mbm_bench(&dir, &mut planners, &robot, &PlanRequest::default(), &mut Silent).unwrap_err();
    assert!(err.to_string().contains("cage"), "{err}");
}
