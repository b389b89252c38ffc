//! VAMP's collision verdicts on the MotionBenchMaker scenes (rotated boxes and capsules, no
//! floor): ../shared/reference/mbm/vamp_verdicts_mbm.json, another project's public data that
//! is read from there and never copied into this repository, so the test is ignored by default:
//! `cargo test --release -p flashplan-scene --test mbm -- --ignored` (FLASHPLAN_MBM overrides
//! the directory). Every disagreement is classified as in tests/vamp_verdicts.rs.
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, Obstacle, Scene, NO_FLOOR};
use serde::Deserialize;

#[derive(Deserialize)]
struct Verdicts {
    joint_limits: Vec<[f64; 2]>,
    scenes: Vec<VerdictScene>,
}

#[derive(Deserialize)]
struct VerdictScene {
    family: String,
    obstacles: Vec<Obstacle>,
    configs: Vec<JointVector>,
    valid: Vec<bool>,
    endpoints: Vec<JointVector>,
    endpoints_valid: Vec<bool>,
    motions: Vec<[JointVector; 2]>,
    motion_valid: Vec<bool>,
}

fn mbm_dir() -> std::path::PathBuf {
    std::env::var_os("FLASHPLAN_MBM")
        .map(Into::into)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/mbm"))
}

#[test]
#[ignore = "reads ../shared/reference/mbm (not in the repository)"]
fn mbm_verdicts_agree_with_vamp() {
    let path = mbm_dir().join("vamp_verdicts_mbm.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let verdicts: Verdicts = serde_json::from_str(&text).unwrap();
    let base = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let robot = base.with_position_limits(&verdicts.joint_limits).unwrap();
    let (mut configs, mut agree, mut boundary, mut unexplained) = (0, 0, 0, Vec::new());
    let (mut motions, mut motion_agree, mut finer, mut motion_boundary, mut motion_unexplained) = (0, 0, 0, 0, 0);
    let mut between = 0;
    for (s, scene) in verdicts.scenes.iter().enumerate() {
        let checker =
            CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], scene.obstacles.clone(), NO_FLOOR).unwrap())
                .unwrap();
        let all = scene.configs.iter().zip(&scene.valid).chain(scene.endpoints.iter().zip(&scene.endpoints_valid));
        for (q, &vamp) in all {
            configs += 1;
            let ours = checker.is_valid(q);
            assert_eq!(ours, checker.contacts(q).is_empty(), "scene {s}: fast path vs contacts");
            if ours == vamp {
                agree += 1;
            } else if checker.clearance(q).abs() < 1e-4 {
                boundary += 1;
            } else {
                unexplained.push((s, scene.family.clone(), *q, vamp, checker.clearance(q)));
            }
        }
        for (m, &vamp) in scene.motions.iter().zip(&scene.motion_valid) {
            motions += 1;
            let ours = checker.is_motion_valid(&m[0], &m[1]);
            if ours == vamp {
                motion_agree += 1;
            } else if !ours && vamp && checker.is_motion_valid_at_vamp_resolution(&m[0], &m[1]) {
                finer += 1; // our 0.02 rad max-norm sampling finds a contact between VAMP's
            } else if !ours && vamp {
                motion_boundary += 1;
            } else if !checker.is_motion_valid_at_vamp_resolution(&m[0], &m[1]) {
                // Our checker at VAMP's own states finds VAMP's contact: it lies between our
                // 0.02 rad samples (a sampling difference, not a verdict difference).
                between += 1;
            } else {
                motion_unexplained += 1;
            }
        }
    }
    let (rate, motion_rate) = (agree as f64 / configs as f64, motion_agree as f64 / motions as f64);
    eprintln!(
        "MBM configurations: {agree}/{configs} agree ({:.3} %), {boundary} within 0.1 mm, {} unexplained {:?}",
        100.0 * rate,
        unexplained.len(),
        &unexplained[..unexplained.len().min(5)]
    );
    eprintln!(
        "MBM motions: {motion_agree}/{motions} agree ({:.3} %); {finer} finer resolution, {motion_boundary} at VAMP's samples, {between} with VAMP's contact between our samples, {motion_unexplained} unexplained",
        100.0 * motion_rate
    );
    assert_eq!((configs, motions), (15_400, 7_000));
    assert!(rate >= 0.999 && motion_rate >= 0.995, "{rate} / {motion_rate}");
    assert!(unexplained.is_empty());
    assert_eq!(motion_unexplained, 0);
}

#[test]
#[ignore = "reads ../shared/reference/mbm (not in the repository)"]
fn all_699_problems_load_with_valid_ends_and_vamps_straight_line_verdicts() {
    let base = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let families =
        ["bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick"];
    let (mut problems, mut lines, mut line_agree) = (0, 0, 0);
    for family in families {
        let path = mbm_dir().join(format!("{family}.json"));
        let file = flashplan_scene::QueryFile::from_path(&path).unwrap();
        let raw: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(file.floor_z, NO_FLOOR, "{family}");
        let robot = file.robot_for(&base).unwrap();
        for (q, r) in file.queries.iter().zip(raw["queries"].as_array().unwrap()) {
            problems += 1;
            let checker = CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap();
            assert!(checker.is_valid(&q.q_init) && checker.is_valid(&q.q_goal), "{family} {}", q.id);
            if let Some(vamp) = r["straight_line_valid"].as_bool() {
                lines += 1;
                line_agree += (checker.is_motion_valid_at_vamp_resolution(&q.q_init, &q.q_goal) == vamp) as usize;
            }
        }
    }
    eprintln!("MBM: {problems} problems; straight lines at VAMP's resolution agree on {line_agree}/{lines}");
    assert_eq!(problems, 699);
    assert_eq!(line_agree, lines);
}
