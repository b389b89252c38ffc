//! Cross-check of the collision checker against VAMP's own verdicts
//! (tests/fixtures/vamp_verdicts.json, copied from shared/reference: 200 random-boxes-v1
//! scenes, 20,000 configurations, 5,000 straight motions, Panda with the Franka hand).
//!
//! Every disagreement is classified; see docs/COLLISION.md for the classes.
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};
use serde::Deserialize;

#[derive(Deserialize)]
struct Verdicts {
    floor_z: f64,
    scenes: Vec<VerdictScene>,
}

#[derive(Deserialize)]
struct VerdictScene {
    boxes: Vec<AlignedBox>,
    configs: Vec<JointVector>,
    valid: Vec<bool>,
    motions: Vec<[JointVector; 2]>,
    motion_valid: Vec<bool>,
}

fn load() -> Verdicts {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/vamp_verdicts.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn configuration_and_motion_verdicts_agree_with_vamp() {
    let verdicts = load();
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let (mut configs, mut config_agree, mut config_boundary) = (0usize, 0usize, 0usize);
    let (mut motions, mut motion_agree) = (0usize, 0usize);
    let (mut finer_resolution, mut motion_boundary, mut motion_unexplained) = (0usize, 0usize, 0usize);
    let mut config_unexplained = Vec::new();
    for (s, scene) in verdicts.scenes.iter().enumerate() {
        let scene_obj = Scene::new(scene.boxes.clone(), verdicts.floor_z).unwrap();
        let checker = CollisionChecker::new(&robot, &scene_obj).unwrap();
        // The vectorized batch path gives the scalar verdicts, batch by batch.
        for chunk in scene.configs.chunks(flashplan_scene::LANES) {
            if chunk.len() == flashplan_scene::LANES {
                let batch: [JointVector; flashplan_scene::LANES] = std::array::from_fn(|l| chunk[l]);
                let scalar_any = chunk.iter().any(|q| !checker.is_valid(q));
                assert_eq!(checker.any_collision(&batch), scalar_any, "scene {s}: batch vs scalar");
            }
        }
        for (q, &vamp) in scene.configs.iter().zip(&scene.valid) {
            configs += 1;
            let ours = checker.is_valid(q);
            // The fast path must agree with the exhaustive explanation.
            assert_eq!(ours, checker.contacts(q).is_empty(), "scene {s}: fast path vs contacts at {q:?}");
            if ours == vamp {
                config_agree += 1;
            } else if checker.clearance(q).abs() < 1e-4 {
                // Contact within 0.1 mm: float32 rounding in VAMP decides it.
                config_boundary += 1;
            } else {
                config_unexplained.push((s, *q, vamp, checker.clearance(q)));
            }
        }
        for (m, &vamp) in scene.motions.iter().zip(&scene.motion_valid) {
            motions += 1;
            let ours = checker.is_motion_valid(&m[0], &m[1]);
            if ours == vamp {
                motion_agree += 1;
            } else if !ours && vamp && checker.is_motion_valid_at_vamp_resolution(&m[0], &m[1]) {
                // Our 0.02 rad max-norm sampling is finer than VAMP's 1/32 (L2) and finds a
                // collision between VAMP's samples.
                finer_resolution += 1;
            } else if !ours && vamp {
                motion_boundary += 1;
            } else {
                motion_unexplained += 1;
            }
        }
    }
    let config_rate = config_agree as f64 / configs as f64;
    let motion_rate = motion_agree as f64 / motions as f64;
    eprintln!(
        "configurations: {config_agree}/{configs} agree ({:.3} %), {config_boundary} within 0.1 mm of contact, \
         {} unexplained",
        100.0 * config_rate,
        config_unexplained.len()
    );
    eprintln!(
        "motions: {motion_agree}/{motions} agree ({:.3} %); disagreements: {finer_resolution} finer resolution, \
         {motion_boundary} rejected at VAMP's own sample points (float32 boundary), {motion_unexplained} VAMP-invalid but ours valid",
        100.0 * motion_rate
    );
    assert_eq!(configs, 20_000);
    assert_eq!(motions, 5_000);
    assert!(config_rate >= 0.999, "configuration agreement {config_rate}");
    assert!(motion_rate >= 0.995, "motion agreement {motion_rate}");
    assert!(config_unexplained.is_empty(), "unexplained configuration disagreements: {config_unexplained:?}");
    assert_eq!(motion_unexplained, 0, "motions VAMP rejects but we accept");
}
