//! The verified planner: every stage exercised with hand-made models whose output is known, no
//! invalid plan ever returned, the deadline honoured, deterministic per seed.

use flashplan_learned::store::{ModelCard, CONFIG_FILE, WEIGHTS_FILE};
use flashplan_learned::verified::{GuideSettings, GUIDE_BIAS, GUIDE_RADIUS};
use flashplan_learned::{LearnedPlanner, ModelSource, NetworkConfig, VerifiedPlanner};
use flashplan_planning::{PlanRequest, PlanResult, PlanStatus, QueryPlanner, Stage, Termination};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, QueryFile, Scene};
use flashplan_train::checkpoint::to_bytes;
use flashplan_train::model::FlashPlanNet;
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

fn small_config() -> NetworkConfig {
    NetworkConfig {
        context_channels: 4,
        residual_blocks: 1,
        map_channels: vec![4, 4, 4, 4],
        map_pool: 1,
        mlp_hidden: vec![8],
        hypotheses: 1,
        straight_line_candidate: false,
        ..NetworkConfig::default_model()
    }
}

/// A model whose every weight is zero, so its outputs are its head biases: feasibility logit
/// `logit`, times sigmoid(`s_logits`), path points = the straight line + `offsets`.
fn hand_made_model(tag: &str, logit: f32, s_logits: [f32; 8], offsets: [f32; 56]) -> ModelSource {
    hand_made_model_with(tag, small_config(), logit, s_logits, &offsets, &[])
}

/// [`hand_made_model_with`] whose detour head's logits are `detour` (one per library row of `cfg`).
fn hand_made_model_with_detours(
    tag: &str,
    cfg: NetworkConfig,
    offsets: &[f32],
    choice: &[f32],
    detour: &[f32],
) -> ModelSource {
    let source = hand_made_model_with(tag, cfg, 5.0, uniform_times(), offsets, choice);
    let ModelSource::Dir(dir) = &source else { unreachable!() };
    let path = dir.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let tensors: Vec<(String, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let data = if name == "head_detour.bias" {
                detour.iter().flat_map(|x| x.to_le_bytes()).collect()
            } else {
                view.data().to_vec()
            };
            (name, view.shape().to_vec(), data)
        })
        .collect();
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(name, shape, b)| (name.clone(), TensorView::new(Dtype::F32, shape.clone(), b).unwrap()))
        .collect();
    safetensors::tensor::serialize_to_file(views, None, &path).unwrap();
    source
}

/// [`hand_made_model`] for any configuration: `offsets` holds every hypothesis's, `choice`
/// the choice head's logits.
fn hand_made_model_with(
    tag: &str,
    cfg: NetworkConfig,
    logit: f32,
    s_logits: [f32; 8],
    offsets: &[f32],
    choice: &[f32],
) -> ModelSource {
    let model = FlashPlanNet::new(&cfg, &flashplan_train::device());
    let bytes = to_bytes(&model).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
    for (name, view) in st.tensors() {
        let n: usize = view.shape().iter().product();
        let mut data = vec![0.0f32; n];
        if name.ends_with("bn.gamma") || name.ends_with("running_var") {
            data.fill(1.0);
        }
        match name.as_str() {
            "head_feasibility.bias" => data[0] = logit,
            "head_s.bias" => data.copy_from_slice(&s_logits),
            "head_q.bias" => data.copy_from_slice(offsets),
            "head_choice.bias" => data.copy_from_slice(choice),
            _ => {}
        }
        tensors.push((name, view.shape().to_vec(), data));
    }
    let raw: Vec<Vec<u8>> = tensors.iter().map(|(_, _, d)| d.iter().flat_map(|x| x.to_le_bytes()).collect()).collect();
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .zip(&raw)
        .map(|((name, shape, _), b)| (name.clone(), TensorView::new(Dtype::F32, shape.clone(), b).unwrap()))
        .collect();
    let dir = std::env::temp_dir().join(format!("flashplan-verified-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    safetensors::tensor::serialize_to_file(views, None, &dir.join(WEIGHTS_FILE)).unwrap();
    let card = ModelCard::new(cfg, "catcher", "paper");
    std::fs::write(dir.join(CONFIG_FILE), serde_json::to_string(&card).unwrap()).unwrap();
    ModelSource::Dir(dir)
}

fn logit(p: f32) -> f32 {
    (p / (1.0 - p)).ln()
}

/// Times i / 7: the points sit where a straight-line motion passes at those times.
fn uniform_times() -> [f32; 8] {
    std::array::from_fn(|i| logit((i as f32 / 7.0).clamp(0.01, 0.99)))
}

fn request(iterations: u64, seed: u64) -> PlanRequest {
    PlanRequest { termination: Termination::either(30.0, iterations), seed, simplify: false }
}

/// Budgets in iterations only (the request's), so stages do not depend on the machine's speed.
/// A verified planner with room for every stage: 30 s deadline and repair budget, no early
/// "predicted infeasible" (its budget is wall-clock time; the tests bound searches by
/// iterations).
fn verified(source: &ModelSource) -> VerifiedPlanner {
    let mut planner = VerifiedPlanner::new(source, &robot(), 30.0).unwrap();
    planner.repair_budget = std::time::Duration::from_secs(30);
    planner.set_infeasible_cutoff(0.0, 0.0).unwrap();
    planner
}

/// A returned plan is valid: densely checked on the executed curve it names, from q_init to q_goal.
fn assert_valid(r: &PlanResult, checker: &CollisionChecker, q_init: &JointVector, q_goal: &JointVector) {
    assert!(r.success, "{:?}", r.status);
    assert_eq!(r.path[0], *q_init);
    assert_eq!(r.path[r.path.len() - 1], *q_goal);
    assert!(r.executed().unwrap().is_valid(checker), "stage {:?} returned an invalid plan", r.stage);
}

fn empty_checker() -> CollisionChecker {
    let r = robot();
    CollisionChecker::new(&r, &Scene::empty(r.default_floor_z)).unwrap()
}

/// A box where the catcher passes half way along the straight line q_init -> q_goal, and
/// path-point offsets that raise the shoulder (joint 2) at the interior points, around it.
fn box_on_the_line(
    q_init: &JointVector,
    q_goal: &JointVector,
    extra: Vec<AlignedBox>,
) -> (CollisionChecker, [f32; 56]) {
    use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
    let r = robot();
    let mut poses = FramePoses::default();
    forward_kinematics(&r, &std::array::from_fn(|j| 0.5 * (q_init[j] + q_goal[j])), &mut poses);
    let p = end_effector_pose(&r, &poses).position;
    let mut boxes = vec![AlignedBox { center: [p.x, p.y, p.z], size: [0.08; 3] }];
    boxes.extend(extra);
    let checker = CollisionChecker::new(&r, &Scene::new(boxes, r.default_floor_z).unwrap()).unwrap();
    assert!(!checker.is_motion_valid(q_init, q_goal), "the box blocks the straight line");
    let offsets = std::array::from_fn(|k| if (1..7).contains(&(k / 7)) && k % 7 == 1 { -0.25 } else { 0.0 });
    (checker, offsets)
}

/// The ready configuration to a goal 1.5 rad away in joint 0, the straight line between them
/// blocked by [`box_on_the_line`] (plus `extra` boxes): (q_init, q_goal, checker, detour).
fn blocked_query(extra: Vec<AlignedBox>) -> (JointVector, JointVector, CollisionChecker, [f32; 56]) {
    let q_init = robot().ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 1.5;
    let (checker, detour) = box_on_the_line(&q_init, &q_goal, extra);
    (q_init, q_goal, checker, detour)
}

#[test]
fn a_valid_straight_line_is_returned_before_any_inference() {
    let source = hand_made_model("line", 5.0, uniform_times(), [0.0; 56]);
    let checker = empty_checker();
    let q_init = robot().ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 0.6;
    let r = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&r, &checker, &q_init, &q_goal);
    assert_eq!(r.stage.map(Stage::name), Some("straight_line"));
    assert_eq!(r.path, vec![q_init, q_goal]);
    assert!(r.stage_us.iter().all(|(s, _)| s != "network"), "{:?}", r.stage_us);
}

#[test]
fn a_valid_prediction_is_returned_from_the_network_stage() {
    let (q_init, q_goal, checker, detour) = blocked_query(Vec::new());
    let source = hand_made_model("network", 5.0, uniform_times(), detour);
    let r = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&r, &checker, &q_init, &q_goal);
    assert_eq!(r.stage.map(Stage::name), Some("network"));
    assert_eq!(r.times.as_ref().map(Vec::len), Some(8));
    assert!(r.stage_us.iter().any(|(s, _)| s == "network"));
}

#[test]
fn the_network_stage_executes_the_polyline_where_the_spline_would_leave_the_limits() {
    // Times bunched at the end: the spline through the points overshoots the goal, which sits
    // next to joint 1's upper limit; the polyline stays on its segments.
    let bunched: [f32; 8] = std::array::from_fn(|i| if i == 0 { logit(0.01) } else { logit(0.90 + 0.012 * i as f32) });
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] = r.joints[0].upper - 0.01;
    let (checker, detour) = box_on_the_line(&q_init, &q_goal, Vec::new());
    let source = hand_made_model("polyline", 5.0, bunched, detour);
    // The learned planner alone executes its prediction on the spline, which leaves the limits.
    let mut plain = LearnedPlanner::new(&source, &r).unwrap();
    let plain = plain.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(plain.executed_curve, Some(flashplan_planning::path::CurveKind::Spline));
    assert!(!plain.executed().unwrap().is_valid(&checker));
    let learned = LearnedPlanner::new(&source, &r).unwrap();
    let mut planner = VerifiedPlanner::from_learned(learned, 30.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("network"));
    assert_eq!(res.executed_curve, Some(flashplan_planning::path::CurveKind::Polyline));
    assert_eq!(res.path, plain.path, "the same points");
    // The spline through the same predicted (s_i, q_i) is invalid: why the verified planner
    // checks the polyline.
    let spline = flashplan_planning::path::ExecutedCurve::from_predicted(
        flashplan_planning::path::CurveKind::Spline,
        res.times.as_ref().unwrap(),
        &res.path,
    )
    .unwrap();
    assert!(!spline.is_valid(&checker));
}

/// The first dev query whose straight line is blocked (start and goal valid, for the catcher).
fn blocked_dev_query() -> (CollisionChecker, JointVector, JointVector) {
    let r = robot();
    let dev = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    for q in &dev.queries {
        let c = CollisionChecker::new(&r, &q.scene(dev.floor_z)).unwrap();
        if c.is_valid(&q.q_init) && c.is_valid(&q.q_goal) && !c.is_motion_valid(&q.q_init, &q.q_goal) {
            return (c, q.q_init, q.q_goal);
        }
    }
    panic!("no blocked dev query");
}

#[test]
fn a_colliding_prediction_is_repaired_locally_and_deterministically() {
    // Points on the blocked straight line: the polyline collides; only the bad stretch is
    // re-planned.
    let source = hand_made_model("repair", 5.0, uniform_times(), [0.0; 56]);
    let (checker, q_init, q_goal) = blocked_dev_query();
    let mut planner = verified(&source);
    let a = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 3)).unwrap();
    assert_valid(&a, &checker, &q_init, &q_goal);
    assert_eq!(a.stage.map(Stage::name), Some("local_repair"));
    assert!(a.times.is_none(), "a repaired path is re-timed by arc length");
    let b = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 3)).unwrap();
    assert_eq!(a.path, b.path, "same seed and budget, same plan");
    // A repair out of time hands over to the fallback, which searches from scratch...
    planner.repair_budget = std::time::Duration::from_nanos(1);
    let c = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 3)).unwrap();
    assert_valid(&c, &checker, &q_init, &q_goal);
    assert_eq!(c.stage.map(Stage::name), Some("fallback"));
    assert!(c.stage_us.iter().any(|(s, _)| s == "local_repair"), "{:?}", c.stage_us);
    // ...and without a budget (the default) the repair is skipped.
    let mut default = VerifiedPlanner::new(&source, &robot(), 30.0).unwrap();
    assert!(default.set_repair_budget(-1.0).is_err() && default.set_repair_budget(f64::NAN).is_err());
    let d = default.plan(&checker, &q_init, &q_goal, &request(20_000, 3)).unwrap();
    assert_valid(&d, &checker, &q_init, &q_goal);
    assert_eq!(d.stage.map(Stage::name), Some("fallback"));
    assert!(d.stage_us.iter().all(|(s, _)| s != "local_repair"), "{:?}", d.stage_us);
}

#[test]
fn a_search_first_answers_before_the_network_and_the_fallback_resumes_it() {
    // The prediction collides (points on the blocked line), so without a search first the
    // fallback answers.
    let source = hand_made_model("search-first", 5.0, uniform_times(), [0.0; 56]);
    let (checker, q_init, q_goal) = blocked_dev_query();
    let mut planner = VerifiedPlanner::new(&source, &robot(), 30.0).unwrap();
    planner.set_infeasible_cutoff(0.0, 0.0).unwrap();
    // Unguided, so that the fallback searches as the search-first slice does (the guide is
    // tested below).
    planner.set_fallback_guide(0.0, 1.0).unwrap();
    assert!(planner.set_search_first(-1.0).is_err() && planner.set_search_first(f64::INFINITY).is_err());
    assert_eq!(planner.search_first(), std::time::Duration::ZERO, "the network first by default");
    let fallback = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&fallback, &checker, &q_init, &q_goal);
    assert_eq!(fallback.stage.map(Stage::name), Some("fallback"));
    assert!(fallback.stage_us.iter().all(|(s, _)| s != "search_first"), "{:?}", fallback.stage_us);
    // With time for it the search answers first; the network never runs.
    planner.set_search_first(30.0).unwrap();
    let first = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&first, &checker, &q_init, &q_goal);
    assert_eq!(first.stage.map(Stage::name), Some("search_first"));
    assert!(first.stage_us.iter().all(|(s, _)| s != "network"), "{:?}", first.stage_us);
    // The same search as the fallback's (same seed, same iterations): the same path.
    assert_eq!(first.path, fallback.path);
    // Stopped after a moment, the search is resumed by the fallback: still the same search.
    planner.set_search_first(1e-9).unwrap();
    let resumed = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&resumed, &checker, &q_init, &q_goal);
    assert_eq!(resumed.stage.map(Stage::name), Some("fallback"));
    assert!(resumed.stage_us.iter().any(|(s, _)| s == "search_first"), "{:?}", resumed.stage_us);
    assert_eq!(resumed.path, fallback.path);
    // An invalid end is reported before any search.
    let mut bad = q_goal;
    bad[0] = 10.0;
    let res = planner.plan(&checker, &q_init, &bad, &request(20_000, 4)).unwrap();
    assert_eq!(res.status, PlanStatus::InvalidGoal);
    assert!(!res.success && res.path.is_empty());
}

#[test]
fn the_fallback_is_guided_by_the_failed_candidates_and_stays_deterministic() {
    // The prediction collides, so the fallback answers: by default half its samples are drawn
    // near the failed candidates, which changes its search (another path) but not its
    // validity or its determinism per seed; bias 0 is RRT-Connect's own search.
    let source = hand_made_model("guided", 5.0, uniform_times(), [0.0; 56]);
    let (checker, q_init, q_goal) = blocked_dev_query();
    let mut planner = VerifiedPlanner::new(&source, &robot(), 30.0).unwrap();
    planner.set_infeasible_cutoff(0.0, 0.0).unwrap();
    assert_eq!(planner.fallback_guide(), Some(GuideSettings { bias: GUIDE_BIAS, radius: GUIDE_RADIUS }));
    const { assert!(GUIDE_BIAS > 0.0, "on by default") };
    let guided = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&guided, &checker, &q_init, &q_goal);
    assert_eq!(guided.stage.map(Stage::name), Some("fallback"));
    let again = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_eq!((&again.path, again.iterations), (&guided.path, guided.iterations), "deterministic per seed");
    planner.set_fallback_guide(0.0, 1.0).unwrap();
    assert_eq!(planner.fallback_guide(), None);
    let uniform = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&uniform, &checker, &q_init, &q_goal);
    assert_ne!(uniform.path, guided.path, "the guide changed the search");
    let alone = flashplan_planning::plan("rrtconnect", &checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    let reduced = flashplan_planning::path::reduce(&alone.path, |a, b| checker.is_motion_certified(a, b)).0;
    assert_eq!(uniform.path, reduced, "unguided, the fallback is RRT-Connect's own search, reduced");
    // A search begun before the network (search-first; 1 ns ends the slice before its first
    // iteration) is guided from the fallback on: a valid, deterministic answer, not the
    // unguided resumed search's.
    planner.set_search_first(1e-9).unwrap();
    let resumed_uniform = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    planner.set_fallback_guide(GUIDE_BIAS, GUIDE_RADIUS).unwrap();
    let resumed = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_valid(&resumed, &checker, &q_init, &q_goal);
    assert_eq!(resumed.stage.map(Stage::name), Some("fallback"));
    assert!(resumed.stage_us.iter().any(|(s, _)| s == "search_first"), "{:?}", resumed.stage_us);
    let again = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 4)).unwrap();
    assert_eq!(again.path, resumed.path, "deterministic per seed");
    assert_ne!(resumed.path, resumed_uniform.path, "the guide reached the resumed search");
    for (bias, radius) in [(-0.1, 1.0), (1.5, 1.0), (0.5, 0.0), (0.5, f64::NAN), (f64::NAN, 1.0)] {
        assert!(planner.set_fallback_guide(bias, radius).is_err(), "bias {bias}, radius {radius}");
    }
}

#[test]
fn the_other_hypotheses_are_tried_in_the_choice_heads_order() {
    // Three candidates: the straight line (rejected by stage 0), hypothesis 0 on the blocked
    // line (ranked first by the choice head), hypothesis 1 around the box (ranked second).
    let r = robot();
    let (q_init, q_goal, checker, around) = blocked_query(Vec::new());
    let cfg = NetworkConfig { hypotheses: 2, straight_line_candidate: true, ..small_config() };
    let offsets = [vec![0.0; 56], around.to_vec()].concat();
    let source = hand_made_model_with("alternative", cfg.clone(), 5.0, uniform_times(), &offsets, &[3.0, 2.0, 1.0]);
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("network_alternative"));
    // The learned planner itself returns the choice head's first hypothesis, as predicted.
    let mut learned = LearnedPlanner::new(&source, &r).unwrap();
    let plain = learned.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert!(!plain.executed().unwrap().is_valid(&checker), "hypothesis 0 lies on the blocked line");
    // Ranked first, the valid hypothesis is the network stage's own answer.
    let source = hand_made_model_with("alternative-first", cfg, 5.0, uniform_times(), &offsets, &[3.0, 1.0, 2.0]);
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("network"));
}

#[test]
fn detours_are_tried_in_the_detour_heads_order_after_the_prediction() {
    // The straight line blocked; hypothesis 0 and detour row 0 on it, detour row 1 around the box.
    let r = robot();
    let (q_init, q_goal, checker, around) = blocked_query(Vec::new());
    let rows = vec![vec![0.0; 42], around[7..49].to_vec()];
    let cfg = NetworkConfig { hypotheses: 1, straight_line_candidate: true, detours: rows.clone(), ..small_config() };
    let source = hand_made_model_with_detours("detour", cfg.clone(), &[0.0; 56], &[-3.0, 3.0], &[3.0, 1.0]);
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("network_detour"));
    assert_eq!(res.path, flashplan_learned::detours::path(&r, &q_init, &q_goal, &rows[1]));
    // The learned planner executes the best-scored detour (row 0, on the line), as predicted.
    let mut learned = LearnedPlanner::new(&source, &r).unwrap();
    let plain = learned.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(plain.path, flashplan_learned::detours::path(&r, &q_init, &q_goal, &rows[0]));
    assert!(!plain.executed().unwrap().is_valid(&checker));
    // Row 1 scored first: the network stage's own answer.
    let source = hand_made_model_with_detours("detour-first", cfg, &[0.0; 56], &[-3.0, 3.0], &[1.0, 3.0]);
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("network"));
}

#[test]
fn scenes_the_network_cannot_encode_go_to_the_fallback() {
    let source = hand_made_model("fallback", 5.0, uniform_times(), [0.0; 56]);
    let far: Vec<AlignedBox> =
        (0..6).map(|i| AlignedBox { center: [-0.6, -0.6 + 0.2 * i as f64, 0.8], size: [0.05; 3] }).collect();
    let (q_init, q_goal, checker, _) = blocked_query(far);
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("fallback"));
}

#[test]
fn the_network_is_skipped_when_its_inference_cannot_end_before_the_deadline() {
    // A valid prediction around the box: the network stage answers while time allows.
    let r = robot();
    let (q_init, q_goal, checker, around) = blocked_query(Vec::new());
    let source = hand_made_model("late", 5.0, uniform_times(), around);
    let mut planner = verified(&source);
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.stage.map(Stage::name), Some("network"));
    assert!(!planner.inference_estimate().is_zero(), "the stage's duration is learned");
    // An estimate longer than the deadline: straight to the fallback, still a valid plan.
    planner.set_inference_estimate(std::time::Duration::from_secs(3600));
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("fallback"));
    assert!(res.stage_us.iter().any(|(name, _)| name == "network_skipped"), "{:?}", res.stage_us);
    let s = std::time::Duration::from_secs;
    assert_eq!(planner.inference_estimate(), s(3600), "no inference, no update");
    // The stage must leave the fallback twice as long as it takes itself (NETWORK_HEADROOM =
    // 3): with the 30 s deadline, an estimate of 11 s skips it and one of 9 s does not.
    assert_eq!(flashplan_learned::verified::NETWORK_HEADROOM, 3);
    planner.set_inference_estimate(s(11));
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.stage.map(Stage::name), Some("fallback"));
    // A stale estimate (older than the lifetime, here zero) is re-measured: the stage runs and
    // what it took replaces the estimate, so a slow phase does not disable the stage for good.
    planner.set_estimate_lifetime(std::time::Duration::ZERO);
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.stage.map(Stage::name), Some("network"));
    assert!(planner.inference_estimate() < s(1), "replaced: {:?}", planner.inference_estimate());
    planner.set_estimate_lifetime(flashplan_learned::verified::ESTIMATE_LIFETIME);
    planner.set_inference_estimate(s(9));
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.stage.map(Stage::name), Some("network"));
    assert!(planner.inference_estimate() < std::time::Duration::from_secs(9), "updated by the stage's duration");
    // Invalid start and goal are still reported as such.
    let mut bad = q_init;
    bad[3] = r.joints[3].upper + 1.0;
    let res = planner.plan(&checker, &bad, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.status, flashplan_planning::PlanStatus::InvalidStart);
    let res = planner.plan(&checker, &q_init, &bad, &request(1000, 0)).unwrap();
    assert_eq!(res.status, flashplan_planning::PlanStatus::InvalidGoal);
    // Whether the network stage ran or was skipped, the answer's time covers its stages.
    for estimate in [9, 11] {
        planner.set_inference_estimate(s(estimate));
        let res = planner.plan(&checker, &bad, &q_goal, &request(1000, 0)).unwrap();
        assert_eq!(res.status, flashplan_planning::PlanStatus::InvalidStart);
        let stages: f64 = res.stage_us.iter().map(|(_, us)| us).sum();
        assert!(res.stage_us.len() == 2 && res.planning_time_us >= stages, "{estimate} s: {res:?}");
    }
}

#[test]
fn without_budget_the_answer_is_no_plan_never_an_invalid_one() {
    let source = hand_made_model("budget", 5.0, uniform_times(), [0.0; 56]);
    let (checker, q_init, q_goal) = blocked_dev_query();
    // One RRT-Connect iteration per repair: not enough, so no plan...
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1, 0)).unwrap();
    assert!(!res.success);
    assert_eq!(res.status, PlanStatus::Timeout);
    assert!(res.path.is_empty());
    // ...and a deadline already spent after the prediction gives the same honest answer.
    let mut tight = VerifiedPlanner::new(&source, &robot(), 1e-9).unwrap();
    assert!(VerifiedPlanner::new(&source, &robot(), f64::NAN).is_err());
    let res = tight.plan(&checker, &q_init, &q_goal, &request(20_000, 0)).unwrap();
    assert!(!res.success && res.path.is_empty());
    assert!(res.stage_us.iter().all(|(s, _)| s != "local_repair" && s != "fallback"), "{:?}", res.stage_us);
    // A prediction the head calls infeasible is checked like any other: here it collides and
    // is repaired.
    let doubtful = hand_made_model("doubtful", -5.0, uniform_times(), [0.0; 56]);
    let res = verified(&doubtful).plan(&checker, &q_init, &q_goal, &request(20_000, 1)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_ne!(res.stage.map(Stage::name), Some("network"));
}

#[test]
fn a_query_the_head_calls_infeasible_can_be_cut_short() {
    let (checker, q_init, q_goal) = blocked_dev_query();
    // Feasibility score sigmoid(-5) = 0.0067; the prediction collides (points on the line).
    let doubtful = hand_made_model("cutoff-doubtful", -5.0, uniform_times(), [0.0; 56]);
    let default = VerifiedPlanner::new(&doubtful, &robot(), 30.0).unwrap();
    let cutoff = default.infeasible_cutoff().expect("on by default");
    assert_eq!(cutoff.score, flashplan_learned::verified::INFEASIBLE_SCORE);
    assert_eq!(cutoff.budget.as_secs_f64(), flashplan_learned::verified::INFEASIBLE_BUDGET_S);
    let mut planner = verified(&doubtful);
    assert!(planner.set_infeasible_cutoff(1.5, 0.0).is_err() && planner.set_infeasible_cutoff(0.5, -1.0).is_err());
    // Below the cut-off with no search budget: "predicted infeasible", no plan, no search.
    planner.set_infeasible_cutoff(0.5, 0.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 1)).unwrap();
    assert_eq!(res.status, PlanStatus::PredictedInfeasible);
    assert!(!res.success && res.path.is_empty());
    // With a search budget the fallback still runs (here it finds a plan within the iterations).
    planner.set_infeasible_cutoff(0.5, 30.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 1)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("fallback"));
    // Above the cut-off score, or with the cut-off off (score 0), the whole deadline is used.
    for score in [0.005, 0.0] {
        planner.set_infeasible_cutoff(score, 0.0).unwrap();
        let res = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 1)).unwrap();
        assert_valid(&res, &checker, &q_init, &q_goal);
    }
    let confident = hand_made_model("cutoff-confident", 5.0, uniform_times(), [0.0; 56]);
    let mut planner = verified(&confident);
    planner.set_infeasible_cutoff(0.5, 0.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 1)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
}

#[test]
fn the_shipped_model_never_returns_an_invalid_plan_on_the_dev_set() {
    let r = robot();
    let dev = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    let mut planner = VerifiedPlanner::new(&ModelSource::Embedded, &r, 30.0).unwrap();
    let mut stages = std::collections::BTreeMap::new();
    for (k, q) in dev.queries.iter().take(60).enumerate() {
        let c = CollisionChecker::new(&r, &q.scene(dev.floor_z)).unwrap();
        let res = planner.plan(&c, &q.q_init, &q.q_goal, &request(50_000, k as u64)).unwrap();
        if res.success {
            assert_valid(&res, &c, &q.q_init, &q.q_goal);
        }
        *stages.entry(res.stage.map_or_else(|| format!("{:?}", res.status), |s| s.name().to_string())).or_insert(0) +=
            1;
    }
    assert!(stages.get("network").copied().unwrap_or(0) > 0, "{stages:?}");
}

#[test]
fn simplified_answers_stay_valid_and_get_the_certified_curve() {
    let source = hand_made_model("simplify", 5.0, uniform_times(), [0.0; 56]);
    let (checker, q_init, q_goal) = blocked_dev_query();
    let req = PlanRequest { simplify: true, ..request(20_000, 5) };
    let r = verified(&source).plan(&checker, &q_init, &q_goal, &req).unwrap();
    assert_valid(&r, &checker, &q_init, &q_goal);
    assert!(r.times.is_none(), "simplified paths are re-timed by arc length");
    assert!(r.stage_us.iter().any(|(s, _)| s == "simplify"));
    let plain = verified(&source).plan(&checker, &q_init, &q_goal, &request(20_000, 5)).unwrap();
    assert!(r.path.len() <= plain.path.len(), "shortcutting never adds points");
}

/// The blocked query and a model with the detour probe whose detour row 0 (scored first) lies
/// on the blocked line and row 1 goes around the box: (q_init, q_goal, checker, rows, model).
fn probed_detour_model(tag: &str) -> (JointVector, JointVector, CollisionChecker, Vec<Vec<f32>>, ModelSource) {
    let (q_init, q_goal, checker, around) = blocked_query(Vec::new());
    let rows = vec![vec![0.0; 42], around[7..49].to_vec()];
    let cfg = NetworkConfig {
        hypotheses: 1,
        straight_line_candidate: true,
        detours: rows.clone(),
        detour_hidden: 8,
        detour_probe: true,
        ..small_config()
    };
    let source = hand_made_model_with_detours(tag, cfg, &[0.0; 56], &[-3.0, 3.0], &[3.0, 1.0]);
    (q_init, q_goal, checker, rows, source)
}

#[test]
fn detours_the_probe_marks_are_skipped_and_the_next_valid_one_is_the_plan() {
    // As above with the detour probe: row 0 (on the blocked line) is scored first and marked
    // by the probe, so the verified planner goes on to row 1 (around the box) without checking it.
    let r = robot();
    let (q_init, q_goal, checker, rows, source) = probed_detour_model("probe-skip");
    let mut learned = LearnedPlanner::new(&source, &r).unwrap();
    learned.set_candidates(flashplan_learned::Candidates::All);
    let t = learned.predict(&checker, &q_init, &q_goal).unwrap();
    assert_eq!(t.candidate, flashplan_learned::Candidate::Detour(0), "row 0 scored first");
    assert_eq!(learned.last_probe(), &[1.0, 0.0], "the probe marks the row on the box, not the one around it");
    let res = verified(&source).plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.path, flashplan_learned::detours::path(&r, &q_init, &q_goal, &rows[1]));
    // Ranked after the skipped row: still reported as a detour behind the first candidate.
    assert_eq!(res.stage.map(Stage::name), Some("network_detour"));
}

#[test]
fn a_query_below_the_cut_off_skips_the_probe_and_goes_to_the_search() {
    // The probe-skip model above (feasibility score sigmoid(5) = 0.993): its row 1 is a valid
    // plan, which the network stage returns unless the cut-off's score is above 0.993.
    let r = robot();
    let (q_init, q_goal, checker, _, source) = probed_detour_model("cut-off-probe");
    let mut learned = LearnedPlanner::new(&source, &r).unwrap();
    learned.set_candidates(flashplan_learned::Candidates::All);
    learned.set_probe_floor(0.999);
    let t = learned.predict(&checker, &q_init, &q_goal).unwrap();
    assert_eq!(learned.last_probe(), &[0.0, 0.0], "no probe ran");
    let detour = |c: &flashplan_learned::Candidate| matches!(c, flashplan_learned::Candidate::Detour(_));
    assert!(!detour(&t.candidate) && !t.alternatives.iter().any(|c| detour(&c.candidate)), "no detour scored");
    learned.set_probe_floor(0.99);
    let t = learned.predict(&checker, &q_init, &q_goal).unwrap();
    assert_eq!(learned.last_probe(), &[1.0, 0.0], "above the floor the probe runs");
    assert_eq!(t.candidate, flashplan_learned::Candidate::Detour(0));
    // The verified planner: the network's valid detour above the cut-off, the search below it.
    let mut planner = verified(&source);
    planner.set_infeasible_cutoff(0.99, 30.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(1000, 0)).unwrap();
    assert_eq!(res.stage.map(Stage::name), Some("network_detour"));
    planner.set_infeasible_cutoff(0.999, 30.0).unwrap();
    let res = planner.plan(&checker, &q_init, &q_goal, &request(20_000, 0)).unwrap();
    assert_valid(&res, &checker, &q_init, &q_goal);
    assert_eq!(res.stage.map(Stage::name), Some("fallback"));
}

#[test]
fn one_slow_network_stage_moves_the_estimate_by_at_most_an_eighth() {
    use flashplan_learned::verified::updated_estimate;
    let us = std::time::Duration::from_micros;
    assert_eq!(updated_estimate(us(0), us(700)), us(700), "the first answer sets it");
    assert_eq!(updated_estimate(us(200), us(280)), us(210), "1/8 weight per answer");
    // A 5 ms hiccup counts as twice the estimate: 200 -> 225 us, not 800 us.
    assert_eq!(updated_estimate(us(200), us(5000)), us(225));
}

#[test]
fn a_goal_set_takes_the_first_free_line_then_the_network_then_the_fallback() {
    let (q_init, q_goal, checker, detour) = blocked_query(Vec::new());
    // A second goal whose straight line is free: the answer is that line, no inference.
    let mut near = q_init;
    near[0] -= 0.3;
    assert!(checker.is_motion_valid(&q_init, &near));
    let source = hand_made_model("goals", 5.0, uniform_times(), detour);
    let r = verified(&source).plan_goals(&checker, &q_init, &[q_goal, near], &request(1000, 0)).unwrap();
    assert_valid(&r, &checker, &q_init, &near);
    assert_eq!(r.stage.map(Stage::name), Some("straight_line"));

    // Every line blocked, the first goal in collision (a box at its catcher): the network's
    // detour to the second.
    use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
    let mut bad = q_goal;
    bad[0] += 0.8;
    let mut poses = FramePoses::default();
    forward_kinematics(&robot(), &bad, &mut poses);
    let p = end_effector_pose(&robot(), &poses).position;
    let (_, _, walled, _) = blocked_query(vec![AlignedBox { center: [p.x, p.y, p.z], size: [0.1; 3] }]);
    assert!(!walled.is_valid(&bad), "the first goal is in collision");
    let r = verified(&source).plan_goals(&walled, &q_init, &[bad, q_goal], &request(1000, 0)).unwrap();
    assert_valid(&r, &walled, &q_init, &q_goal);
    assert_eq!(r.stage.map(Stage::name), Some("network"));

    // Points on the blocked line for every goal: the fallback reaches one of the goals, and the
    // same seed reaches it the same way.
    let flat = hand_made_model("goals-flat", 5.0, uniform_times(), [0.0; 56]);
    let mut other = q_goal;
    other[0] += 0.2;
    let goals = [q_goal, other];
    assert!(goals.iter().all(|g| checker.is_valid(g) && !checker.is_motion_valid(&q_init, g)));
    let mut planner = verified(&flat);
    planner.repair_budget = std::time::Duration::ZERO;
    let a = planner.plan_goals(&checker, &q_init, &goals, &request(20_000, 4)).unwrap();
    let end = *a.path.last().unwrap();
    assert!(goals.contains(&end), "the path ends at a goal");
    assert_eq!(a.stage.map(Stage::name), Some("fallback"));
    let networks = a.stage_us.iter().filter(|(s, _)| s == "network").count();
    assert_eq!(networks, 2, "the network's candidates for each valid goal first: {:?}", a.stage_us);
    let batches = a.stage_us.iter().filter(|(s, _)| s == "network_batch").count();
    assert_eq!(batches, 1, "one batched forward for both goals: {:?}", a.stage_us);
    assert_valid(&a, &checker, &q_init, &end);
    let mut b = verified(&flat);
    b.repair_budget = std::time::Duration::ZERO;
    let b = b.plan_goals(&checker, &q_init, &goals, &request(20_000, 4)).unwrap();
    assert_eq!(a.path, b.path);

    assert!(verified(&flat).plan_goals(&checker, &q_init, &[], &request(10, 0)).is_err());
}
