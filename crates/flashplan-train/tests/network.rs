//! The network: hot path vs burn, weights round trip, loss terms, overfitting, post-processing,
//! bad model directories.
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use flashplan_dataset::generate::{generate, ExpertConfig, Sample};
use flashplan_learned::hot::{HotNetwork, RawOutput, WeightFile};
use flashplan_learned::store::ModelCard;
use flashplan_learned::{post_process, LearnedPlanner, ModelSource, NetworkConfig, NetworkError, PathTargets};
use flashplan_planning::progress::Silent;
use flashplan_planning::{PlanRequest, QueryPlanner};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};
use flashplan_train::checkpoint::{load_burn, save, to_bytes};
use flashplan_train::collision_loss::CollisionLoss;
use flashplan_train::loss::{bce_with_logits, loss, LossWeights, Targets};
use flashplan_train::model::{FlashPlanNet, Prediction};
use flashplan_train::train::{train, LrSchedule, Tensors, TrainOptions};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

fn small_config() -> NetworkConfig {
    NetworkConfig {
        context_channels: 4,
        residual_blocks: 1,
        map_channels: vec![4, 8, 8],
        map_pool: 2,
        mlp_hidden: vec![32, 16],
        dropout: 0.1,
        ..NetworkConfig::default_model()
    }
}

/// Random context, map and detour probe inputs for `batch` queries.
fn random_inputs(rng: &mut ChaCha8Rng, batch: usize, cfg: &NetworkConfig) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut uniform = || (rng.next_u32() as f64 / u32::MAX as f64) as f32 * 2.0 - 1.0;
    let ctx: Vec<f32> = (0..batch * cfg.context_rows * cfg.context_cols).map(|_| uniform()).collect();
    let grid: Vec<f32> = (0..batch * cfg.grid_len()).map(|_| (uniform() > 0.3) as u8 as f32).collect();
    let probe: Vec<f32> = (0..batch * cfg.probe_len()).map(|_| (uniform() > 0.0) as u8 as f32).collect();
    (ctx, grid, probe)
}

fn burn_forward(
    model: &FlashPlanNet,
    cfg: &NetworkConfig,
    (ctx, grid, probe): (&[f32], &[f32], &[f32]),
    device: &Device,
) -> Prediction {
    let b = ctx.len() / (cfg.context_rows * cfg.context_cols);
    let c = Tensor::<4>::from_data(TensorData::new(ctx.to_vec(), [b, 1, cfg.context_rows, cfg.context_cols]), device);
    let g =
        Tensor::<4>::from_data(TensorData::new(grid.to_vec(), [b, cfg.grid_channels(), cfg.grid, cfg.grid]), device);
    let p =
        cfg.detour_probe.then(|| Tensor::<2>::from_data(TensorData::new(probe.to_vec(), [b, cfg.probe_len()]), device));
    model.forward(c, g, p)
}

fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
    t.to_data().as_slice::<f32>().unwrap().to_vec()
}

/// A model whose BatchNorm statistics and weights moved away from their initial values (a
/// few training steps on random data), so that folding is really exercised.
fn trained_model(cfg: &NetworkConfig, seed: u64) -> FlashPlanNet {
    let r = robot();
    let samples = tiny_dataset(16, seed);
    let refs: Vec<&Sample> = samples.iter().collect();
    let t = Tensors::from_samples(
        &r,
        &refs,
        &NetworkConfig { path_targets: PathTargets::Padded, ..cfg.clone() },
        r.default_floor_z,
    )
    .unwrap();
    let dir = tempdir("trained");
    let opts = TrainOptions {
        network: cfg.clone(),
        epochs: 3,
        batch: 8,
        learning_rate: 1e-2,
        lr_schedule: LrSchedule::Constant,
        seed,
        weights: LossWeights::default(),
        collision: CollisionLoss::default(),
        init: None,
        resume: false,
    };
    train(&r, &t, &t, &opts, &dir, &mut Silent, |_| {}).unwrap();
    load_burn(&ModelSource::Dir(dir), &flashplan_train::device()).unwrap().0
}

fn tiny_dataset(n: usize, seed: u64) -> Vec<Sample> {
    let r = robot();
    generate(&r, r.default_floor_z, n, seed, (0, 1), &ExpertConfig::default(), &|| {}).unwrap().0
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "flashplan-net-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn hot_path_matches_burn_within_1e4() {
    // With a detour head (three rows), so the stacked heads' split is exercised too, with and
    // without its own hidden layer, and with the detour probe into that layer.
    for (detour_hidden, detour_probe) in [(0, false), (16, false), (16, true)] {
        hot_path_matches_burn_with_detour_head(detour_hidden, detour_probe, vec![4, 8, 8], 2);
    }
    // Seven stride-2 blocks take the map down to 2 x 2 and then 1 x 1, where most of a 3 x 3
    // window lies in the zero border.
    hot_path_matches_burn_with_detour_head(16, true, vec![4; 7], 1);
}

fn hot_path_matches_burn_with_detour_head(
    detour_hidden: usize,
    detour_probe: bool,
    map_channels: Vec<usize>,
    map_pool: usize,
) {
    let rows = (0..3).map(|k| (0..42).map(|i| 0.01 * ((i * 7 + k) % 11) as f32 - 0.05).collect()).collect();
    let cfg = NetworkConfig { detours: rows, detour_hidden, detour_probe, map_channels, map_pool, ..small_config() };
    let device = flashplan_train::device();
    // Seeds whose short training leaves the outputs input-dependent (a dead ReLU layer would
    // make the comparison trivial; the checks at the end catch it).
    let model = trained_model(&cfg, if detour_hidden == 0 { 3 } else { 5 });
    let bytes = to_bytes(&model).unwrap();
    let hot = HotNetwork::from_weights(&cfg, &WeightFile::from_bytes(&bytes, "test").unwrap()).unwrap();
    let mut ws = hot.workspace();
    let mut out = RawOutput::new();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (ctx, grid, probe) = random_inputs(&mut rng, 8, &cfg);
    let pred = burn_forward(&model, &cfg, (&ctx, &grid, &probe), &device);
    let (logits, s, q) = (values(&pred.feasibility_logit), values(&pred.s), values(&pred.q));
    let choice = values(pred.choice_logits.as_ref().expect("the default layout has a choice head"));
    let detour = values(pred.detour_logits.as_ref().expect("a library gives a detour head"));
    let (cl, gl, pl) = (cfg.context_rows * cfg.context_cols, cfg.grid_len(), cfg.probe_len());
    assert_eq!(hot.probe_len(), pl);
    let (qn, cn) = (cfg.hypotheses * 56, cfg.candidates());
    assert!(cfg.hypotheses > 1 && cn == cfg.hypotheses + 1, "exercise several hypotheses and the straight line");
    let mut worst = 0.0f32;
    for b in 0..8 {
        let probe = &probe[b * pl..(b + 1) * pl];
        hot.forward(&ctx[b * cl..(b + 1) * cl], &grid[b * gl..(b + 1) * gl], probe, &mut ws, &mut out);
        worst = worst.max((out.feasibility_logit - logits[b]).abs());
        for (x, y) in out.s.iter().zip(&s[b * 8..(b + 1) * 8]) {
            worst = worst.max((x - y).abs());
        }
        assert_eq!((out.q.len(), out.choice.len(), out.detour.len()), (qn, cn, 3));
        for (x, y) in out
            .q
            .iter()
            .zip(&q[b * qn..(b + 1) * qn])
            .chain(out.choice.iter().zip(&choice[b * cn..(b + 1) * cn]))
            .chain(out.detour.iter().zip(&detour[b * 3..(b + 1) * 3]))
        {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(
        worst < 1e-4,
        "hot path differs from burn by {worst} (detour_hidden {detour_hidden}, probe {detour_probe})"
    );
    // The outputs are not trivially equal (a model that ignores its inputs would pass above).
    assert!(
        logits.iter().any(|&l| (l - logits[0]).abs() > 1e-4),
        "logits do not depend on the input (detour_hidden {detour_hidden})"
    );
    assert!(detour.iter().any(|&l| (l - detour[0]).abs() > 1e-4), "detour logits do not depend on the input");
    if detour_probe {
        // Training moved the probe's weights off their zeros, and the probe moves the logits.
        let flipped: Vec<f32> = probe.iter().map(|v| 1.0 - v).collect();
        let other =
            values(burn_forward(&model, &cfg, (&ctx, &grid, &flipped), &device).detour_logits.as_ref().unwrap());
        assert!(other.iter().zip(&detour).any(|(a, b)| (a - b).abs() > 1e-4), "the probe does not reach the logits");
    }
}

#[test]
fn weights_round_trip_through_safetensors_to_identical_outputs() {
    let cfg = small_config();
    let device = flashplan_train::device();
    let model = trained_model(&cfg, 4);
    let dir = tempdir("roundtrip");
    save(&dir, &model, &ModelCard::new(cfg.clone(), "catcher", "paper")).unwrap();
    let (loaded, card) = load_burn(&ModelSource::Dir(dir.clone()), &device).unwrap();
    assert_eq!(card.network, cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (ctx, grid, probe) = random_inputs(&mut rng, 4, &cfg);
    let a = burn_forward(&model, &cfg, (&ctx, &grid, &probe), &device);
    let b = burn_forward(&loaded, &cfg, (&ctx, &grid, &probe), &device);
    assert_eq!(values(&a.q), values(&b.q));
    assert_eq!(values(&a.feasibility_logit), values(&b.feasibility_logit));
    // Inference is deterministic: the hot path gives bit-identical answers twice.
    let (hot, _) = ModelSource::Dir(dir).load_hot().unwrap();
    let (mut ws, mut o1, mut o2) = (hot.workspace(), RawOutput::new(), RawOutput::new());
    let gl = cfg.grid_len();
    hot.forward(&ctx[..56], &grid[..gl], &[], &mut ws, &mut o1);
    hot.forward(&ctx[56..112], &grid[gl..2 * gl], &[], &mut ws, &mut o2);
    hot.forward(&ctx[..56], &grid[..gl], &[], &mut ws, &mut o2);
    assert_eq!(o1, o2);
}

#[test]
fn loss_terms_match_hand_computed_values() {
    let device = flashplan_train::device();
    let t2 = |v: Vec<f32>, s: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, s), &device);
    let t3 = |v: Vec<f32>, s: [usize; 3]| Tensor::<3>::from_data(TensorData::new(v, s), &device);
    let t4 = |v: Vec<f32>, s: [usize; 4]| Tensor::<4>::from_data(TensorData::new(v, s), &device);
    // Batch 1, one hypothesis, N = 2, 7 joints.
    let pred = Prediction {
        feasibility_logit: t2(vec![0.0], [1, 1]),
        s: t2(vec![0.1, 0.9], [1, 2]),
        q: t4((0..14).map(|i| i as f32 * 0.1).collect(), [1, 1, 2, 7]),
        choice_logits: None,
        detour_logits: None,
    };
    let targets = Targets {
        feasible: t2(vec![1.0], [1, 1]),
        s: t2(vec![0.0, 1.0], [1, 2]),
        q: t3(vec![0.0; 14], [1, 2, 7]),
        q_goal: t2(vec![1.0; 7], [1, 7]),
        detour_valid: None,
    };
    let terms = loss(&pred, &targets, &LossWeights::default());
    let v = |t: &Tensor<1>| values(t)[0] as f64;
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    close(v(&terms.feasibility), std::f64::consts::LN_2); // BCE(sigmoid(0), 1)
    close(v(&terms.times), (0.01 + 0.01) / 2.0);
    let q: Vec<f64> = (0..14).map(|i| i as f64 * 0.1).collect();
    close(v(&terms.points), q.iter().map(|x| x * x).sum::<f64>() / 14.0);
    close(v(&terms.goal), q[7..].iter().map(|x| (x - 1.0) * (x - 1.0)).sum::<f64>() / 7.0);
    // First differences: every joint moves 0.7 in the prediction, 0 in the target.
    close(v(&terms.differences), 0.49);
    let total =
        v(&terms.feasibility) + v(&terms.times) + 5.0 * v(&terms.points) + v(&terms.goal) + 5.0 * v(&terms.differences);
    close(v(&terms.total), total);
    assert_eq!(v(&terms.choice), 0.0, "no choice term with a single candidate");
    // The infeasible-class weight scales only the negative samples' BCE.
    let bce = bce_with_logits(t2(vec![2.0, 2.0], [2, 1]), t2(vec![1.0, 0.0], [2, 1]), 3.0);
    let expected = ((1.0 + (-2.0f64).exp()).ln() + 3.0 * (1.0 + 2.0f64.exp()).ln()) / 2.0;
    close(v(&bce), expected);
}

#[test]
fn winner_takes_all_fits_the_nearest_hypothesis_and_teaches_the_choice() {
    use flashplan_train::loss::RELAXED_WTA_EPSILON;
    let device = flashplan_train::device();
    let t2 = |v: Vec<f32>, s: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, s), &device);
    let t3 = |v: Vec<f32>, s: [usize; 3]| Tensor::<3>::from_data(TensorData::new(v, s), &device);
    let t4 = |v: Vec<f32>, s: [usize; 4]| Tensor::<4>::from_data(TensorData::new(v, s), &device);
    // N = 3, every joint alike: a path is (0, m, 0) by its middle value m. Hypotheses m = 0.2
    // and m = -0.5, the straight line m = 0 is candidate 0. Labels: sample 0 detours to -0.4
    // (hypothesis 1 wins), sample 1 is straight (the line is the choice; hypothesis 0 is
    // nearer and takes the path loss), sample 2 detours to 0.3 but is infeasible (no choice term).
    let path = |m: f32| [vec![0.0f32; 7], vec![m; 7], vec![0.0; 7]].concat();
    let q: Vec<f32> = (0..3).flat_map(|_| [path(0.2), path(-0.5)].concat()).collect();
    let targets = Targets {
        feasible: t2(vec![1.0, 1.0, 0.0], [3, 1]),
        s: t2([0.0, 0.5, 1.0].repeat(3), [3, 3]),
        q: t3([path(-0.4), path(0.0), path(0.3)].concat(), [3, 3, 7]),
        q_goal: t2(vec![0.0; 21], [3, 7]),
        detour_valid: None,
    };
    // Choice logits (line, h0, h1): sample 0 (0, 0, ln 2), sample 1 all equal.
    let pred = Prediction {
        feasibility_logit: t2(vec![0.0; 3], [3, 1]),
        s: t2([0.0, 0.5, 1.0].repeat(3), [3, 3]),
        q: t4(q, [3, 2, 3, 7]),
        choice_logits: Some(t2(vec![0.0, 0.0, 2f32.ln(), 0.0, 0.0, 0.0, 5.0, -5.0, 0.0], [3, 3])),
        detour_logits: None,
    };
    let terms = loss(&pred, &targets, &LossWeights::default());
    assert_eq!(terms.winners, vec![2, 0, 1]);
    let v = |t: &Tensor<1>| values(t)[0] as f64;
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    // Errors of hypothesis middle h against label middle m: points (h - m)^2 / 3, first
    // differences (h - m)^2 (both steps), goal 0.
    let eps = RELAXED_WTA_EPSILON;
    let labels = [-0.4f64, 0.0, 0.3];
    let shares = [[eps, 1.0 - eps], [1.0 - eps, eps], [1.0 - eps, eps]];
    let weighted = |f: &dyn Fn(f64) -> f64| {
        (0..3).map(|b| (0..2).map(|k| shares[b][k] * f([0.2, -0.5][k] - labels[b])).sum::<f64>()).sum::<f64>() / 3.0
    };
    let points = weighted(&|d| d * d / 3.0);
    let differences = weighted(&|d| d * d);
    close(v(&terms.points), points);
    close(v(&terms.differences), differences);
    close(v(&terms.goal), 0.0);
    // Cross-entropy against the choices of the two feasible samples.
    let ce0 = -(2.0f64 / 4.0).ln(); // softmax(0, 0, ln 2)[2] = 2 / 4
    let ce1 = -(1.0f64 / 3.0).ln();
    close(v(&terms.choice), (ce0 + ce1) / 2.0);
    let total = v(&terms.feasibility) + v(&terms.times) + 5.0 * points + 5.0 * differences + v(&terms.choice);
    close(v(&terms.total), total);
    // With the collision term's verdicts, the choice goes to the free hypothesis nearest the
    // label (sample 0: hypothesis 0 is free, 1 is not), while the path loss still goes to the nearest.
    let free = [true, false, true, true, false, false];
    let with_free = flashplan_train::loss::loss_with(&pred, &targets, &LossWeights::default(), Some(&free));
    assert_eq!(with_free.winners, vec![1, 0, 1]);
    close(v(&with_free.points), points);
    let none_free = flashplan_train::loss::loss_with(&pred, &targets, &LossWeights::default(), Some(&[false; 6]));
    assert_eq!(none_free.winners, vec![2, 0, 1]);
    // Padded straight labels (the goal repeated) count as straight too.
    let padded = Targets {
        q: t3([path(-0.4), [vec![0.0; 7], vec![0.1; 7], vec![0.1; 7]].concat(), path(0.3)].concat(), [3, 3, 7]),
        ..targets
    };
    assert_eq!(loss(&pred, &padded, &LossWeights::default()).winners[1], 0);
}

#[test]
fn a_tiny_training_run_overfits_16_samples() {
    let r = robot();
    let samples = tiny_dataset(16, 11);
    let refs: Vec<&Sample> = samples.iter().collect();
    let padded = NetworkConfig { path_targets: PathTargets::Padded, ..small_config() };
    let t = Tensors::from_samples(&r, &refs, &padded, r.default_floor_z).unwrap();
    let dir = tempdir("overfit");
    let opts = TrainOptions {
        network: NetworkConfig { dropout: 0.0, ..small_config() },
        epochs: 400,
        batch: 16,
        learning_rate: 3e-3,
        lr_schedule: LrSchedule::Constant,
        seed: 2,
        weights: LossWeights::default(),
        collision: CollisionLoss::default(),
        init: None,
        resume: false,
    };
    let report = train(&r, &t, &t, &opts, &dir, &mut Silent, |_| {}).unwrap();
    let first = report.epochs[0].train.loss;
    let last = report.epochs.last().unwrap().train.loss;
    assert!(last * 10.0 <= first, "loss fell only from {first} to {last}");
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 401, "header + one row per epoch");
    assert!(dir.join("model.safetensors").is_file() && dir.join("config.json").is_file());
    // The time split covers the steps' phases and fits in the run's time.
    let t = report.time_split;
    let phases = [t.batch, t.forward, t.collision_term, t.loss, t.backward, t.optimizer, t.validation];
    assert!(
        phases.iter().all(|&p| p >= 0.0) && [t.forward, t.backward, t.validation].iter().all(|&p| p > 0.0),
        "{t:?}"
    );
    assert!(phases.iter().sum::<f64>() <= report.seconds, "{t:?} vs {} s", report.seconds);
}

#[test]
fn post_processing_sorts_clamps_and_pins() {
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 0.5;
    let raw = RawOutput {
        feasibility_logit: 2.0,
        s: vec![0.3, 0.2, 0.5, 0.4, 0.6, 0.8, 0.7, 0.95],
        q: vec![0.1; 56],
        choice: vec![],
        detour: vec![],
    };
    let t = post_process(&r, &raw, &q_init, &q_goal, 0.5);
    assert_eq!(t.s[0], 0.0);
    assert_eq!(t.s[7], 1.0);
    assert!(t.s.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(t.q[0], q_init);
    assert_eq!(t.q[7], q_goal);
    assert!((t.feasibility - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-12);
    // The raw goal error is the distance of the network's own last point to q_goal.
    let own = flashplan_dataset::encoding::denormalize(&r, &[0.1; 7]);
    let err = own.iter().zip(&q_goal).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    assert!((t.raw_goal_error - err).abs() < 1e-6);
}

#[test]
fn post_processing_executes_the_best_scored_candidate_and_keeps_the_others_in_order() {
    use flashplan_learned::Candidate;
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 0.5;
    let mut q = vec![0.1f32; 56];
    q.extend([-0.2f32; 56]);
    let s = vec![0.3, 0.2, 0.5, 0.4, 0.6, 0.8, 0.7, 0.95];
    // Candidates: straight line, hypothesis 0, hypothesis 1.
    let raw =
        |choice: Vec<f32>| RawOutput { feasibility_logit: 0.0, s: s.clone(), q: q.clone(), choice, detour: vec![] };
    let t = post_process(&r, &raw(vec![3.0, -1.0, 1.0]), &q_init, &q_goal, 0.5);
    assert_eq!(t.candidate, Candidate::StraightLine);
    for (i, p) in t.q.iter().enumerate() {
        let expected = flashplan_planning::space::StateSpace::interpolate(&q_init, &q_goal, i as f64 / 7.0);
        assert!(p.iter().zip(&expected).all(|(a, b)| (a - b).abs() < 1e-12), "point {i} is off the line");
    }
    assert!(t.s.iter().enumerate().all(|(i, &v)| (v - i as f64 / 7.0).abs() < 1e-12), "even times on the line");
    let order: Vec<Candidate> = t.alternatives.iter().map(|c| c.candidate).collect();
    assert_eq!(order, vec![Candidate::Hypothesis(1), Candidate::Hypothesis(0)]);
    let minus = flashplan_dataset::encoding::denormalize(&r, &[-0.2; 7]);
    assert_eq!(t.alternatives[0].q[3], minus);
    assert_eq!((t.alternatives[0].q[0], t.alternatives[0].q[7]), (q_init, q_goal));
    // The raw goal error is the best-scored hypothesis's (1), not the line's zero.
    let err = minus.iter().zip(&q_goal).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    assert!((t.raw_goal_error - err).abs() < 1e-6);
    // A hypothesis chosen: its points, the predicted times sorted.
    let t = post_process(&r, &raw(vec![-3.0, 2.0, 1.0]), &q_init, &q_goal, 0.5);
    assert_eq!(t.candidate, Candidate::Hypothesis(0));
    assert_eq!(t.q[4], flashplan_dataset::encoding::denormalize(&r, &[0.1; 7]));
    assert!(t.s.windows(2).all(|w| w[0] <= w[1]) && t.s[0] == 0.0 && t.s[7] == 1.0);
    assert_eq!(
        t.alternatives.iter().map(|c| c.candidate).collect::<Vec<_>>(),
        vec![Candidate::Hypothesis(1), Candidate::StraightLine]
    );
    // The line's logit is the highest but its probability under one half: a detour is likelier.
    let t = post_process(&r, &raw(vec![1.0, 0.8, 0.8]), &q_init, &q_goal, 0.5);
    assert_eq!(t.candidate, Candidate::Hypothesis(0));
    assert_eq!(t.alternatives.last().map(|c| c.candidate), Some(Candidate::StraightLine));
}

#[test]
fn bad_model_directories_give_clear_errors() {
    let missing = ModelSource::Dir("/nonexistent/flashplan-model".into());
    assert!(matches!(missing.load_hot(), Err(NetworkError::ModelDir { .. })));
    let dir = tempdir("bad");
    let cfg = small_config();
    let device = flashplan_train::device();
    let model = FlashPlanNet::new(&cfg, &device);
    save(&dir, &model, &ModelCard::new(cfg.clone(), "catcher", "paper")).unwrap();
    // Malformed config.json.
    std::fs::write(dir.join("config.json"), "{ not json").unwrap();
    let e = ModelSource::Dir(dir.clone()).load_hot().unwrap_err().to_string();
    assert!(e.contains("config.json"), "{e}");
    // Configs that do not match the weights, or are invalid: refused with the reason.
    let refusal = |config: NetworkConfig| -> String {
        let card = serde_json::to_string(&ModelCard::new(config, "catcher", "paper")).unwrap();
        std::fs::write(dir.join("config.json"), card).unwrap();
        ModelSource::Dir(dir.clone()).load_hot().unwrap_err().to_string()
    };
    let e = refusal(NetworkConfig { context_channels: 6, ..cfg.clone() });
    assert!(e.contains("shape"), "{e}");
    let e = refusal(NetworkConfig { mlp_hidden: vec![], ..cfg.clone() });
    assert!(e.contains("mlp_hidden"), "{e}");
    let e = refusal(NetworkConfig { line_samples: 1, ..cfg.clone() });
    assert!(e.contains("line_samples"), "{e}");
    // Weights trained with the line channels, read as a one-channel model.
    let e = refusal(NetworkConfig { line_channels: false, ..cfg.clone() });
    assert!(e.contains("shape"), "{e}");
    // A config.json written before the line channels existed reads as one channel.
    let mut old: serde_json::Value = serde_json::to_value(NetworkConfig::default_model()).unwrap();
    old.as_object_mut().unwrap().retain(|k, _| k != "line_channels" && k != "line_samples");
    let old: NetworkConfig = serde_json::from_value(old).unwrap();
    assert_eq!((old.line_channels, old.grid_channels(), old.line_samples), (false, 1, 16));
    assert_eq!(NetworkConfig::default_model().grid_channels(), 3);
    // Weights that are not safetensors.
    std::fs::write(
        dir.join("config.json"),
        serde_json::to_string(&ModelCard::new(cfg.clone(), "catcher", "paper")).unwrap(),
    )
    .unwrap();
    std::fs::write(dir.join("model.safetensors"), b"garbage").unwrap();
    let e = ModelSource::Dir(dir.clone()).load_hot().unwrap_err().to_string();
    assert!(e.contains("safetensors"), "{e}");
    // A model trained for another robot.
    save(&dir, &model, &ModelCard::new(cfg, "hand", "paper")).unwrap();
    let e = LearnedPlanner::new(&ModelSource::Dir(dir), &robot()).err().unwrap().to_string();
    assert!(e.contains("trained for end effector `hand`"), "{e}");
}

#[test]
fn the_embedded_default_model_plans_behind_the_planning_interface() {
    let r = robot();
    let mut planner = LearnedPlanner::new(&ModelSource::Embedded, &r).unwrap();
    let scene =
        Scene::new(vec![AlignedBox { center: [0.5, 0.4, 0.3], size: [0.2, 0.2, 0.2] }], r.default_floor_z).unwrap();
    let checker = CollisionChecker::new(&r, &scene).unwrap();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] -= 1.0;
    let res = planner.plan(&checker, &q_init, &q_goal, &PlanRequest::default()).unwrap();
    assert_eq!(res.path.len(), 8);
    assert_eq!(res.path[0], q_init);
    assert_eq!(res.path[7], q_goal);
    let f = res.feasibility.unwrap();
    assert!((0.0..=1.0).contains(&f));
    assert_eq!(res.success, f >= 0.5);
    let curve = res.executed().unwrap();
    assert!(curve.position(0.0).iter().zip(&q_init).all(|(a, b)| (a - b).abs() < 1e-9));
    assert!(curve.position(1.0).iter().zip(&q_goal).all(|(a, b)| (a - b).abs() < 1e-9));
    // Same query twice: same answer (the model is loaded once, buffers reused).
    let again = planner.plan(&checker, &q_init, &q_goal, &PlanRequest::default()).unwrap();
    assert_eq!(again.path, res.path);
    assert_eq!(again.times, res.times);
    // Batch inference gives the same trajectories as one at a time.
    let batch = planner.predict_batch(&[&checker, &checker], &[(q_init, q_goal), (q_init, q_goal)]);
    assert_eq!(batch[0].as_ref().unwrap().q, res.path);
    // One forward post-processed with several thresholds: each as if the planner had them.
    let pairs = [(1e-30, 0.5), (1.0, 0.5)];
    let each = planner.predict_with_thresholds(&checker, &q_init, &q_goal, &pairs).unwrap();
    for (&(line, _), p) in pairs.iter().zip(&each) {
        planner.set_straight_line_threshold(line).unwrap();
        assert_eq!(p.q, planner.predict(&checker, &q_init, &q_goal).unwrap().q);
    }
    assert_eq!(each[0].candidate, flashplan_learned::Candidate::StraightLine, "a threshold of ~0 takes the line");
    // Bad input is an error, not a panic.
    let mut nan = q_goal;
    nan[3] = f64::NAN;
    assert!(planner.plan(&checker, &q_init, &nan, &PlanRequest::default()).is_err());
    let many: Vec<AlignedBox> =
        (0..7).map(|i| AlignedBox { center: [0.6, -0.6 + 0.2 * i as f64, 0.1], size: [0.05; 3] }).collect();
    let crowded = CollisionChecker::new(&r, &Scene::new(many, r.default_floor_z).unwrap()).unwrap();
    let e = planner.plan(&crowded, &q_init, &q_goal, &PlanRequest::default()).unwrap_err().to_string();
    assert!(e.contains("7 obstacles"), "{e}");
}

#[test]
fn a_new_detour_hidden_layer_keeps_every_other_weight_of_the_model() {
    let rows: Vec<Vec<f32>> = (0..3).map(|k| vec![0.02 * k as f32; 42]).collect();
    let cfg = NetworkConfig { detours: rows, ..small_config() };
    let wide = NetworkConfig { detour_hidden: 16, ..cfg.clone() };
    let device = flashplan_train::device();
    let trained = trained_model(&cfg, 4);
    let widened = FlashPlanNet::new(&wide, &device).with_trunk_of(trained.clone());
    let (ctx, grid, probe) = random_inputs(&mut ChaCha8Rng::seed_from_u64(2), 4, &cfg);
    let inputs = (&ctx[..], &grid[..], &probe[..]);
    let (a, b) = (burn_forward(&trained, &cfg, inputs, &device), burn_forward(&widened, &wide, inputs, &device));
    assert_eq!(values(&a.feasibility_logit), values(&b.feasibility_logit));
    assert_eq!((values(&a.s), values(&a.q)), (values(&b.s), values(&b.q)));
    assert_eq!(values(a.choice_logits.as_ref().unwrap()), values(b.choice_logits.as_ref().unwrap()));
    let (da, db) = (values(a.detour_logits.as_ref().unwrap()), values(b.detour_logits.as_ref().unwrap()));
    assert_eq!(da.len(), db.len());
    assert_ne!(da, db, "the detour head is the new one");
    // Its cost is counted: width x hidden + hidden x rows instead of width x rows.
    assert_eq!(wide.multiply_adds(), cfg.multiply_adds() - 16 * 3 + 16 * 16 + 16 * 3);
    let err = NetworkConfig { detour_hidden: 8, ..small_config() }.validate().unwrap_err().to_string();
    assert!(err.contains("detour_hidden") && err.contains("detour library"), "{err}");
}

#[test]
fn gaining_the_detour_probe_keeps_the_models_outputs_until_it_is_trained() {
    let rows: Vec<Vec<f32>> = (0..3).map(|k| vec![0.02 * k as f32; 42]).collect();
    let cfg = NetworkConfig { detours: rows, detour_hidden: 16, ..small_config() };
    let probed = NetworkConfig { detour_probe: true, ..cfg.clone() };
    let device = flashplan_train::device();
    let trained = trained_model(&cfg, 5);
    let gained = FlashPlanNet::new(&probed, &device).with_probe_on(trained.clone());
    let (ctx, grid, probe) = random_inputs(&mut ChaCha8Rng::seed_from_u64(3), 4, &probed);
    assert!(probe.contains(&1.0) && probe.contains(&0.0));
    let a = burn_forward(&trained, &cfg, (&ctx, &grid, &[]), &device);
    let b = burn_forward(&gained, &probed, (&ctx, &grid, &probe), &device);
    assert_eq!(values(a.detour_logits.as_ref().unwrap()), values(b.detour_logits.as_ref().unwrap()));
    assert_eq!((values(&a.s), values(&a.q)), (values(&b.s), values(&b.q)));
    // Its cost is counted: rows x hidden more.
    assert_eq!(probed.multiply_adds(), cfg.multiply_adds() + 3 * 16);
    let err = NetworkConfig { detour_hidden: 0, ..probed.clone() }.validate().unwrap_err().to_string();
    assert!(err.contains("detour_probe") && err.contains("detour_hidden"), "{err}");
    // The hot path refuses a probe of the wrong length instead of reading past it.
    let bytes = to_bytes(&gained).unwrap();
    let hot = HotNetwork::from_weights(&probed, &WeightFile::from_bytes(&bytes, "test").unwrap()).unwrap();
    assert_eq!(hot.probe_len(), 3);
    let result = std::panic::catch_unwind(|| {
        let (mut ws, mut out) = (hot.workspace(), RawOutput::new());
        hot.forward(&ctx[..56], &grid[..probed.grid_len()], &[0.0], &mut ws, &mut out);
    });
    assert!(result.is_err(), "a probe of 1 value for 3 rows must be refused");
    // A weight file without the probe's weights is refused with their name.
    let err = HotNetwork::from_weights(&probed, &WeightFile::from_bytes(&to_bytes(&trained).unwrap(), "t").unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("head_detour_probe"), "{err}");
}

#[test]
fn model_size_helpers_are_consistent() {
    let cfg = NetworkConfig::default_model();
    cfg.validate().unwrap();
    let model = FlashPlanNet::new(&cfg, &flashplan_train::device());
    // Parameters of convs, BN (gamma, beta) and linears.
    assert!(model.num_params() > 100_000);
    assert_eq!(cfg.map_resolution(), 4);
    assert!(cfg.multiply_adds() < NetworkConfig::paper().multiply_adds());
}

#[test]
fn hot_path_matches_burn_on_the_shipped_model() {
    let device = flashplan_train::device();
    let (model, card) = load_burn(&ModelSource::Embedded, &device).unwrap();
    let (hot, _) = ModelSource::Embedded.load_hot().unwrap();
    let cfg = card.network;
    let (mut ws, mut out) = (hot.workspace(), RawOutput::new());
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (ctx, grid, probe) = random_inputs(&mut rng, 6, &cfg);
    let (cl, gl, pl) = (cfg.context_rows * cfg.context_cols, cfg.grid_len(), cfg.probe_len());
    let mut worst = 0.0f32;
    for b in 0..6 {
        let (c, g, p) = (&ctx[b * cl..(b + 1) * cl], &grid[b * gl..(b + 1) * gl], &probe[b * pl..(b + 1) * pl]);
        let reference = model.forward_one(c, g, p, &device);
        hot.forward(c, g, p, &mut ws, &mut out);
        worst = worst.max((out.feasibility_logit - reference.feasibility_logit).abs());
        for (x, y) in out
            .s
            .iter()
            .chain(&out.q)
            .chain(&out.detour)
            .zip(reference.s.iter().chain(&reference.q).chain(&reference.detour))
        {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-4, "hot path differs from burn by {worst} on the shipped model");
}

#[test]
fn the_collision_term_sees_obstacles_and_its_gradient_pushes_out_of_them() {
    use flashplan_dataset::encoding::normalize;
    use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
    use flashplan_train::collision_loss::{collision_cost, SampleScene};
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 1.2;
    let n = NetworkConfig::default_model().n_points;
    let line: Vec<f32> = (0..n)
        .flat_map(|k| {
            let t = k as f64 / (n - 1) as f64;
            normalize(&r, &std::array::from_fn(|j| q_init[j] + (q_goal[j] - q_init[j]) * t))
        })
        .collect();
    // A box where the catcher passes half way.
    let mut poses = FramePoses::default();
    forward_kinematics(&r, &std::array::from_fn(|j| 0.5 * (q_init[j] + q_goal[j])), &mut poses);
    let p = end_effector_pose(&r, &poses).position;
    let blocked = SampleScene {
        boxes: vec![AlignedBox { center: [p.x + 0.011, p.y - 0.007, p.z + 0.005], size: [0.1; 3] }],
        obstacles: Vec::new(),
        q_init,
        q_goal,
        feasible: true,
    };
    let free = SampleScene { boxes: Vec::new(), ..blocked.clone() };
    // No margin: the ready pose is closer than 2 cm to itself (hand and forearm spheres).
    let config = CollisionLoss { weight: 1.0, margin: 0.0, ..CollisionLoss::default() };
    let floor = r.default_floor_z;

    let (cost, grad) = collision_cost(&r, floor, &[&free], &line, &config);
    assert_eq!(cost, 0.0);
    assert!(grad.iter().all(|g| *g == 0.0));
    let (cost, grad) = collision_cost(&r, floor, &[&blocked], &line, &config);
    assert!(cost > 0.0);
    let dof = 7;
    assert!(grad[..dof].iter().chain(&grad[(n - 1) * dof..]).all(|g| *g == 0.0), "pinned endpoints");
    // The gradient matches finite differences, and a step against it lowers the cost.
    let h = 1e-3f32;
    for idx in [dof + 1, 3 * dof + 3, 4 * dof] {
        let (mut up, mut down) = (line.clone(), line.clone());
        up[idx] += h;
        down[idx] -= h;
        let numeric = (collision_cost(&r, floor, &[&blocked], &up, &config).0
            - collision_cost(&r, floor, &[&blocked], &down, &config).0)
            / (2.0 * h as f64);
        assert!((numeric - grad[idx] as f64).abs() <= 0.02 * numeric.abs().max(1e-3), "{numeric} vs {}", grad[idx]);
    }
    let norm = grad.iter().map(|g| g * g).sum::<f32>().sqrt();
    let stepped: Vec<f32> = line.iter().zip(&grad).map(|(q, g)| q - 0.01 * g / norm).collect();
    assert!(collision_cost(&r, floor, &[&blocked], &stepped, &config).0 < cost);
    // A point beyond a joint limit costs its squared excess (normalized units) and is pulled back.
    let mut outside = line.clone();
    outside[3 * dof] = 1.2;
    let (cost, grad) = collision_cost(&r, floor, &[&free], &outside, &config);
    assert!((cost - 0.04).abs() < 1e-3, "{cost}");
    assert!(grad[3 * dof] > 0.0);
    // Infeasible samples carry no path: no cost.
    let infeasible = SampleScene { feasible: false, ..blocked.clone() };
    assert_eq!(collision_cost(&r, floor, &[&infeasible], &line, &config).0, 0.0);
    // Per row: the cost and the planner's own verdict (dense check and limits), which at the
    // training margin of 2 cm a zero cost would never give.
    let rows = [&free, &blocked, &free, &infeasible];
    let q = [line.clone(), line.clone(), outside, line.clone()].concat();
    let at_margin = CollisionLoss { margin: 0.02, ..config };
    let per_row = flashplan_train::collision_loss::collision_costs(&r, floor, &rows, &q, &at_margin);
    assert_eq!(per_row.valid, vec![true, false, false, false]);
    assert!(per_row.costs[0] > 0.0, "the ready pose is within 2 cm of itself, yet valid");
}

#[test]
fn path_targets_and_the_collision_term_are_checked_and_backward_compatible() {
    assert_eq!(PathTargets::parse("subdivided").unwrap(), PathTargets::Subdivided);
    assert!(PathTargets::parse("zigzag").unwrap_err().to_string().contains("padded, subdivided"));
    // A config.json written before `path_targets` existed reads as the padded layout.
    let mut json = serde_json::to_value(NetworkConfig::default_model()).unwrap();
    json.as_object_mut().unwrap().remove("path_targets");
    let old: NetworkConfig = serde_json::from_value(json).unwrap();
    assert_eq!(old.path_targets, PathTargets::Padded);
    // Subdivided targets keep the label's polyline; padded ones are the label itself.
    let r = robot();
    let samples = tiny_dataset(16, 4);
    let bent = samples.iter().find(|s| s.feasible && s.q[2] != s.q_goal).expect("a detour label");
    let (s_pad, q_pad) = flashplan_train::train::path_targets(bent, PathTargets::Padded);
    assert_eq!((s_pad, q_pad), (bent.s, bent.q));
    let (s_sub, q_sub) = flashplan_train::train::path_targets(bent, PathTargets::Subdivided);
    let length = |q: &[flashplan_robot::JointVector]| flashplan_planning::path::length(q);
    assert!((length(&q_sub) - length(&bent.q)).abs() < 1e-9);
    assert_eq!((q_sub[0], q_sub[7], s_sub[0], s_sub[7]), (bent.q_init, bent.q_goal, 0.0, 1.0));
    assert!(s_sub.windows(2).all(|w| w[0] < w[1]), "no padding left: {s_sub:?}");
    // Bad collision settings are refused before training starts.
    let refs: Vec<&Sample> = samples.iter().collect();
    let t = Tensors::from_samples(&r, &refs, &small_config(), r.default_floor_z).unwrap();
    let opts = TrainOptions {
        network: small_config(),
        epochs: 1,
        batch: 8,
        learning_rate: 1e-3,
        lr_schedule: LrSchedule::Constant,
        seed: 0,
        weights: LossWeights::default(),
        collision: CollisionLoss { weight: f64::NAN, ..CollisionLoss::default() },
        init: None,
        resume: false,
    };
    let err = train(&r, &t, &t, &opts, &tempdir("badcollision"), &mut Silent, |_| {}).unwrap_err();
    assert!(matches!(err, NetworkError::Config(_)), "{err}");
}

#[test]
fn the_cosine_schedule_falls_from_the_rate_to_its_floor() {
    let steps = 50;
    let rates: Vec<f64> = (0..steps).map(|k| LrSchedule::Cosine.rate(1e-3, k, steps)).collect();
    assert!((rates[0] - 1e-3).abs() < 1e-15);
    assert!((rates[steps - 1] - 1e-3 * flashplan_train::train::COSINE_FLOOR).abs() < 1e-15);
    assert!(rates.windows(2).all(|w| w[1] < w[0]), "strictly falling: {rates:?}");
    assert!((rates[(steps - 1) / 2] - 1e-3 * (1.0 + flashplan_train::train::COSINE_FLOOR) / 2.0).abs() < 2e-5);
    assert!((0..steps).all(|k| LrSchedule::Constant.rate(1e-3, k, steps) == 1e-3));
    assert_eq!(LrSchedule::parse("cosine").unwrap(), LrSchedule::Cosine);
    let err = LrSchedule::parse("step").unwrap_err().to_string();
    assert!(err.contains("`step`") && err.contains("cosine"), "{err}");
}

#[test]
fn scoring_only_the_chosen_candidate_picks_what_scoring_all_does() {
    // The embedded model (detour library + probe) on random-boxes-v1 queries: the lazy mode
    // skips the probe and the detour scores where the line is chosen, and nothing else.
    use flashplan_learned::{Candidate, Candidates};
    let r = robot();
    let mut planner = LearnedPlanner::new(&ModelSource::Embedded, &r).unwrap();
    assert!(planner.card().network.detour_probe, "the shipped model has the probe");
    let mut checker = CollisionChecker::new(&r, &Scene::empty(r.default_floor_z)).unwrap();
    let (mut line, mut other) = (0, 0);
    for s in tiny_dataset(40, 21) {
        checker.set_scene(&Scene::new(s.boxes.clone(), r.default_floor_z).unwrap());
        planner.set_candidates(Candidates::All);
        let all = planner.predict(&checker, &s.q_init, &s.q_goal).unwrap();
        planner.set_candidates(Candidates::Chosen);
        let chosen = planner.predict(&checker, &s.q_init, &s.q_goal).unwrap();
        assert_eq!((chosen.candidate, &chosen.q, &chosen.s), (all.candidate, &all.q, &all.s));
        assert_eq!((chosen.feasibility, chosen.raw_goal_error), (all.feasibility, all.raw_goal_error));
        let detours = |t: &flashplan_learned::Trajectory| {
            t.alternatives.iter().filter(|c| matches!(c.candidate, Candidate::Detour(_))).count()
        };
        assert!(detours(&all) > 0, "every prediction of a library model lists detours");
        assert!(chosen.alternatives.is_empty(), "only the chosen candidate is built");
        if all.candidate == Candidate::StraightLine {
            line += 1;
        } else {
            other += 1;
        }
    }
    assert!(line > 0 && other > 0, "both cases exercised ({line} line, {other} other)");
}

#[test]
fn the_probe_schedule_changes_when_the_probe_runs_and_not_the_plan() {
    // Every query: the probe buffer holds this query's probe after each prediction. Only when
    // needed: where the line is chosen, it still holds the previous query's.
    use flashplan_learned::{detours, Candidate, ProbeSchedule};
    let r = robot();
    let mut planner = LearnedPlanner::new(&ModelSource::Embedded, &r).unwrap();
    assert_eq!(planner.probe_schedule(), ProbeSchedule::EveryQuery, "the default");
    let library = planner.card().network.detours.clone();
    let mut checker = CollisionChecker::new(&r, &Scene::empty(r.default_floor_z)).unwrap();
    let (mut stale, mut line_chosen) = (0, 0);
    for s in tiny_dataset(40, 22) {
        checker.set_scene(&Scene::new(s.boxes.clone(), r.default_floor_z).unwrap());
        let mut expected = vec![0.0f32; library.len()];
        detours::probe_into(
            &r,
            &checker,
            &s.q_init,
            &s.q_goal,
            &library,
            &planner.card().network.probe_points,
            &mut expected,
        );
        planner.set_probe_schedule(ProbeSchedule::WhenNeeded);
        let before = planner.last_probe().to_vec();
        let lazy = planner.predict(&checker, &s.q_init, &s.q_goal).unwrap();
        if lazy.candidate == Candidate::StraightLine {
            line_chosen += 1;
            assert_eq!(planner.last_probe(), &before[..], "skipped where the line is chosen");
            stale += (before != expected) as usize;
        } else {
            assert_eq!(planner.last_probe(), &expected[..]);
        }
        planner.set_probe_schedule(ProbeSchedule::EveryQuery);
        let every = planner.predict(&checker, &s.q_init, &s.q_goal).unwrap();
        assert_eq!(planner.last_probe(), &expected[..], "run on every query");
        assert_eq!((every.candidate, &every.q, &every.s), (lazy.candidate, &lazy.q, &lazy.s));
        assert_eq!((every.feasibility, every.raw_goal_error), (lazy.feasibility, lazy.raw_goal_error));
    }
    assert!(line_chosen > 0 && stale > 0, "a skipped probe that differs ({line_chosen} line, {stale} stale)");
    assert_eq!(ProbeSchedule::parse("every-query").unwrap(), ProbeSchedule::EveryQuery);
    for schedule in [ProbeSchedule::WhenNeeded, ProbeSchedule::EveryQuery] {
        assert_eq!(ProbeSchedule::parse(schedule.name()).unwrap(), schedule);
    }
    let err = ProbeSchedule::parse("always").unwrap_err().to_string();
    assert!(err.contains("`always`") && err.contains("every-query"), "{err}");
}

#[test]
fn the_chosen_candidate_without_sorting_is_the_first_of_all_candidates() {
    // Synthetic raw outputs, scores drawn from a few values so that ties occur, with and
    // without the straight line and the detour library: `Chosen` picks (and measures the raw
    // goal error of) what `All` puts first.
    use flashplan_learned::planner::{post_process_candidates, Choice};
    use flashplan_learned::{Candidate, Candidates};
    let r = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut pick = |values: &[f32]| values[rng.next_u32() as usize % values.len()];
    let n = 8;
    let library: Vec<Vec<f32>> = (0..5).map(|k| vec![0.01 * k as f32; (n - 2) * 7]).collect();
    let (q_init, q_goal) = (r.ready_configuration, r.lower_limits().map(|v| v + 0.5));
    let mut seen = std::collections::HashSet::new();
    for case in 0..600 {
        let (hypotheses, straight, rows) = (1 + case % 3, case % 2 == 0, [0, 5][(case / 2) % 2]);
        let raw = RawOutput {
            feasibility_logit: 0.3,
            s: (0..n).map(|i| i as f32 / (n - 1) as f32).collect(),
            q: (0..hypotheses * n * 7).map(|_| pick(&[-0.2, 0.0, 0.3])).collect(),
            choice: if hypotheses == 1 && !straight {
                vec![]
            } else {
                (0..hypotheses + straight as usize).map(|_| pick(&[-1.0, 0.5, 2.0, 3.0])).collect()
            },
            detour: (0..rows).map(|_| pick(&[-3.0, -1.0, 1.0])).collect(),
        };
        let choice = Choice { line_threshold: 0.6, detours: &library[..rows], detour_threshold: 0.5 };
        let all = post_process_candidates(&r, &raw, &q_init, &q_goal, &choice, Candidates::All);
        let chosen = post_process_candidates(&r, &raw, &q_init, &q_goal, &choice, Candidates::Chosen);
        assert_eq!((chosen.candidate, &chosen.q, &chosen.s), (all.candidate, &all.q, &all.s), "case {case}");
        assert_eq!(chosen.raw_goal_error, all.raw_goal_error, "case {case}");
        assert!(chosen.alternatives.is_empty());
        seen.insert(std::mem::discriminant(&all.candidate));
    }
    let kinds = [Candidate::StraightLine, Candidate::Hypothesis(0), Candidate::Detour(0)];
    assert!(kinds.iter().all(|k| seen.contains(&std::mem::discriminant(k))), "every kind of candidate chosen");
}
