//! One function per file format FlashPlan reads, each taking raw bytes: the fuzz targets
//! (`src/bin/*.rs`, under cargo-afl) and the regression tests (`tests/regressions.rs`, every
//! input that ever failed) call the same code. Each returns normally on any input: an error
//! is the right answer to a malformed file, a panic is a finding.
use std::sync::OnceLock;

use flashplan_learned::hot::WeightFile;
use flashplan_learned::{HotNetwork, ModelCard};
use flashplan_robot::description::{EndEffector, LimitProfile};
use flashplan_robot::state::{poses_from_json, states_from_json};
use flashplan_robot::RobotModel;
use flashplan_scene::{CollisionChecker, QueryFile};

fn robot() -> &'static RobotModel {
    static ROBOT: OnceLock<RobotModel> = OnceLock::new();
    ROBOT.get_or_init(|| RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).expect("the shipped robot"))
}

fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// A query file: parsed, then every query's scene built into a checker and its start checked.
pub fn query_file(data: &[u8]) {
    let Some(t) = text(data) else { return };
    let Ok(file) = QueryFile::from_json(t) else { return };
    let Ok(robot) = file.robot_for(robot()) else { return };
    for q in file.queries.iter().take(64) {
        if let Ok(checker) = CollisionChecker::new(&robot, &q.scene(file.floor_z)) {
            let _ = checker.is_valid(&q.q_init);
            let _ = checker.is_motion_valid(&q.q_init, &q.q_goal);
        }
    }
}

/// A results file: parsed and checked, then each entry's executed curve built.
pub fn results_file(data: &[u8]) {
    let Some(t) = text(data) else { return };
    if let Ok(entries) = flashplan_planning::results::parse_results(t, "fuzz.json") {
        for e in entries.iter().take(64) {
            let _ = e.executed();
        }
    }
}

/// A robot description: URDF text, a NUL byte, then panda.json text.
pub fn robot_description(data: &[u8]) {
    let Some(split) = data.iter().position(|&b| b == 0) else { return };
    let (Some(urdf), Some(config)) = (text(&data[..split]), text(&data[split + 1..])) else { return };
    for ee in [EndEffector::Catcher, EndEffector::None] {
        let _ = RobotModel::from_strings(urdf, config, ee, LimitProfile::Paper);
    }
}

/// A model directory: config.json text, a NUL byte, then model.safetensors bytes (without a
/// NUL, the input is config.json and the weights are the shipped model's).
pub fn model_dir(data: &[u8]) {
    static SHIPPED: &[u8] = include_bytes!("../../models/default/model.safetensors");
    let (config, weights) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, SHIPPED),
    };
    let Some(config) = text(config) else { return };
    let Ok(card) = ModelCard::parse(config, "fuzz") else { return };
    let Ok(w) = WeightFile::from_bytes(weights, "fuzz") else { return };
    let _ = HotNetwork::from_weights(&card.network, &w);
}

/// A states file (`robot eval --states`, `bench robot --states`).
pub fn states_file(data: &[u8]) {
    if let Some(t) = text(data) {
        let _ = states_from_json(t);
    }
}

/// A poses file (`ik --poses`).
pub fn poses_file(data: &[u8]) {
    if let Some(t) = text(data) {
        let _ = poses_from_json(t);
    }
}

/// A MotionBenchMaker problem (`import mbm`): a MoveIt planning-scene YAML, a NUL byte, then
/// a motion-plan request YAML; both read, then the start and the straight line checked in
/// that scene with MotionBenchMaker's joint limits.
pub fn mbm_problem(data: &[u8]) {
    use flashplan_experiments::mbm::{request_configurations_from_yaml, scene_obstacles_from_yaml, MBM_JOINT_LIMITS};
    static HAND: OnceLock<RobotModel> = OnceLock::new();
    let Some(split) = data.iter().position(|&b| b == 0) else { return };
    let (Some(scene), Some(request)) = (text(&data[..split]), text(&data[split + 1..])) else { return };
    // The box family reads cylinders as boxes, the others as capsules.
    let _ = scene_obstacles_from_yaml(scene, "scene.yaml", "box");
    let Ok(obstacles) = scene_obstacles_from_yaml(scene, "scene.yaml", "cage") else { return };
    let Ok((q_init, q_goal)) = request_configurations_from_yaml(request, "request.yaml") else { return };
    let robot = HAND.get_or_init(|| {
        RobotModel::panda(EndEffector::Hand, LimitProfile::Paper)
            .and_then(|r| r.with_position_limits(&MBM_JOINT_LIMITS))
            .expect("the shipped robot")
    });
    let scene = flashplan_scene::Scene { boxes: vec![], obstacles, floor_z: flashplan_scene::NO_FLOOR };
    if let Ok(checker) = CollisionChecker::new(robot, &scene) {
        let _ = checker.is_valid(&q_init);
        let _ = checker.is_motion_valid(&q_init, &q_goal);
    }
}

/// A fuzz target: any bytes in, never a panic.
pub type Target = fn(&[u8]);

/// The targets by name, as `src/bin` and the regression tests call them.
pub const TARGETS: [(&str, Target); 7] = [
    ("query_file", query_file),
    ("results_file", results_file),
    ("robot_description", robot_description),
    ("model_dir", model_dir),
    ("states_file", states_file),
    ("poses_file", poses_file),
    ("mbm_problem", mbm_problem),
];
