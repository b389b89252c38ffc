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

/// The reference directory (another project's data, never copied into the repository).
fn reference_dir() -> std::path::PathBuf {
    std::env::var_os("FLASHPLAN_MBM")
        .map(Into::into)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/mbm"))
}

#[test]
#[ignore = "reads ../shared/reference/mbm (not in the repository) and unpacks its archive with tar"]
fn importing_the_raw_problems_gives_the_reference_query_files() {
    use flashplan_experiments::mbm::import_family;
    let dir = reference_dir();
    let unpacked = std::env::temp_dir().join(format!("flashplan-mbm-raw-{}", std::process::id()));
    std::fs::create_dir_all(&unpacked).unwrap();
    let status = std::process::Command::new("tar")
        .args(["xjf", dir.join("raw/problems.tar.bz2").to_str().unwrap(), "-C", unpacked.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let mut total = 0;
    for family in FAMILIES {
        let ours = import_family(&unpacked.join("problems"), family, &robot).unwrap();
        let reference = flashplan_scene::QueryFile::from_path(&dir.join(format!("{family}.json"))).unwrap();
        assert_eq!(ours.queries.len(), reference.queries.len(), "{family}");
        // Equal but for the last bit: VAMP's loader composes each primitive's pose with the
        // object's identity pose and converts the joint values, which rounds some by 1 ulp.
        for (a, b) in ours.queries.iter().zip(&reference.queries) {
            assert_eq!((a.id, a.straight_line_valid), (b.id, b.straight_line_valid), "{family}");
            let close = |u: &[f64; 7], w: &[f64; 7]| u.iter().zip(w).all(|(p, q)| (p - q).abs() <= 1e-12);
            assert!(close(&a.q_init, &b.q_init) && close(&a.q_goal, &b.q_goal), "{family} problem {}", b.id);
            assert_eq!(a.obstacles.len(), b.obstacles.len(), "{family} problem {}", b.id);
            for (x, y) in a.obstacles.iter().zip(&b.obstacles) {
                let (jx, jy) = (serde_json::to_value(x).unwrap(), serde_json::to_value(y).unwrap());
                assert_eq!(jx["type"], jy["type"], "{family} problem {}", b.id);
                for field in ["center", "size", "radius", "length", "quaternion_xyzw"] {
                    let flat = |v: &serde_json::Value| -> Vec<f64> {
                        v.as_array().map_or_else(
                            || v.as_f64().into_iter().collect(),
                            |a| a.iter().map(|x| x.as_f64().unwrap()).collect(),
                        )
                    };
                    let (u, w) = (flat(&jx[field]), flat(&jy[field]));
                    assert_eq!(u.len(), w.len(), "{family} {} {field}", b.id);
                    assert!(
                        u.iter().zip(&w).all(|(p, q)| (p - q).abs() <= 1e-12),
                        "{family} {} {field}: {u:?} vs {w:?}",
                        b.id
                    );
                }
            }
        }
        assert_eq!(
            (&ours.name, ours.floor_z, &ours.joint_limits),
            (&reference.name, reference.floor_z, &reference.joint_limits)
        );
        let back = flashplan_scene::QueryFile::from_json(&ours.to_json()).unwrap();
        assert_eq!((back.queries.len(), back.floor_z), (ours.queries.len(), ours.floor_z), "written and read back");
        total += ours.queries.len();
    }
    assert_eq!(total, 699);
    let _ = std::fs::remove_dir_all(&unpacked);
}

const SCENE: &str = r#"world:
  collision_objects:
    - id: shelf
      primitive_poses:
        - position: [0.6, 0, 0.3]
          orientation: [0, 0, -0.3826834, -0.9238795]
      primitives:
        - type: box
          dimensions: [0.3, 0.6, 0.02]
    - id: can
      primitives:
        - type: cylinder
          dimensions: [0.14, 0.03]
      primitive_poses:
        - orientation: [0, 0, 0, 1]
          position: [0.5, 0.2, 0.4]
"#;

const REQUEST: &str = r#"goal_constraints:
  - joint_constraints:
      - joint_name: panda_joint1
        position: 0.5
      - position: -0.785
        joint_name: panda_joint2
      - joint_name: panda_joint3
        position: 0
      - joint_name: panda_joint4
        position: -2.356
      - joint_name: panda_joint5
        position: 0
      - joint_name: panda_joint6
        position: 1.571
      - joint_name: panda_joint7
        position: 0.785
start_state:
  joint_state:
    position: [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.035, 0.035]
    name: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7, panda_finger_joint1, panda_finger_joint2]
"#;

#[test]
fn moveit_problems_become_v2_queries_with_vamps_shapes() {
    use flashplan_experiments::mbm::{import_family, request_configurations, scene_obstacles, MBM_JOINT_LIMITS};
    use flashplan_scene::{Obstacle, NO_FLOOR};
    let dir = std::env::temp_dir().join(format!("flashplan-mbm-yaml-{}", std::process::id()));
    for family in ["box", "cage"] {
        let d = dir.join(format!("{family}_panda"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("scene0003.yaml"), SCENE).unwrap();
        std::fs::write(d.join("request0003.yaml"), REQUEST).unwrap();
    }
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let cage = import_family(&dir, "cage", &robot).unwrap();
    assert_eq!(
        (cage.name.as_str(), cage.floor_z, cage.joint_limits.as_slice()),
        ("mbm-cage", NO_FLOOR, &MBM_JOINT_LIMITS[..])
    );
    let q = &cage.queries[0];
    assert_eq!(q.id, 3);
    assert_eq!(q.q_init, [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], "the fingers are not arm joints");
    assert_eq!(q.q_goal[0], 0.5);
    // The cylinder first, as a capsule; the box's quaternion with w >= 0.
    assert!(matches!(q.obstacles[0], Obstacle::Capsule { radius, length, .. } if radius == 0.03 && length == 0.14));
    assert!(
        matches!(q.obstacles[1], Obstacle::Box { quaternion_xyzw, .. } if quaternion_xyzw == [0.0, 0.0, 0.3826834, 0.9238795])
    );
    assert!(q.straight_line_valid.is_some());
    // In the box family a cylinder is its bounding box.
    let boxed = scene_obstacles(&dir.join("box_panda/scene0003.yaml"), "box").unwrap();
    assert!(matches!(boxed[0], Obstacle::Box { size, .. } if size == [0.06, 0.06, 0.14]));
    // Bad input is named: a missing joint, an unknown primitive, not YAML.
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, REQUEST.replace("panda_joint5", "other_joint")).unwrap();
    assert!(request_configurations(&bad).unwrap_err().to_string().contains("panda_joint5 missing"));
    std::fs::write(&bad, SCENE.replace("type: box", "type: mesh")).unwrap();
    assert!(scene_obstacles(&bad, "cage").unwrap_err().to_string().contains("unsupported primitive"));
    std::fs::write(&bad, "world: [unclosed").unwrap();
    assert!(scene_obstacles(&bad, "cage").is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rrtconnect-vamp` is VAMP's RRT-Connect (its Halton samples, range, dynamic domain, balance
/// and connect step): on MotionBenchMaker it makes VAMP's recorded iteration count on nearly
/// every problem. The rest differ where a motion's verdict does (VAMP samples at 1/32 rad in
/// float32, this checker at 0.02 rad in f64), after which the searches part.
#[test]
#[ignore = "reads ../shared/reference/mbm (not in the repository)"]
fn rrtconnect_vamp_makes_vamps_iterations_on_motionbenchmaker() {
    use flashplan_planning::planners::rrt_connect::RrtConnect;
    use flashplan_planning::{plan_uncertified, Termination};
    let dir = reference_dir();
    let csv = std::fs::read_to_string(dir.join("vamp_rrtc_mbm.csv")).unwrap();
    let mut vamp = std::collections::HashMap::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f[5] == "default" && f[6] == "1" {
            vamp.insert((f[0].to_string(), f[1].parse::<u64>().unwrap()), f[9].parse::<u64>().unwrap());
        }
    }
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let (mut same, mut total) = (0, 0);
    for family in FAMILIES {
        let file = flashplan_scene::QueryFile::from_path(&dir.join(format!("{family}.json"))).unwrap();
        let robot = file.robot_for(&robot).unwrap();
        for q in &file.queries {
            let checker = flashplan_scene::CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap();
            let req = PlanRequest { termination: Termination::iterations(200_000), seed: 0, simplify: false };
            let r = plan_uncertified(&mut RrtConnect::vamp(), &checker, &q.q_init, &q.q_goal, &req).unwrap();
            assert!(r.success, "{family} problem {}", q.id);
            total += 1;
            same += (r.iterations == vamp[&(family.to_string(), q.id)]) as usize;
        }
    }
    eprintln!("{same} of {total} problems in VAMP's iteration count");
    assert_eq!(total, 699);
    assert!(same >= 690, "{same} of {total} problems in VAMP's iteration count");
}
