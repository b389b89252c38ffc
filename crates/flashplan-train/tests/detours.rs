//! The detour library and head: the k-means library, row paths, dense labels, the loss term,
//! post-processing order, configuration checks.
use burn::tensor::{Tensor, TensorData};
use flashplan_dataset::encoding::normalize;
use flashplan_dataset::generate::{generate, ExpertConfig, Sample};
use flashplan_learned::detours::{self, ROW_LEN};
use flashplan_learned::hot::RawOutput;
use flashplan_learned::planner::{post_process_with, Choice, MAX_DETOUR_CANDIDATES};
use flashplan_learned::{Candidate, NetworkConfig};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};
use flashplan_train::detour_library;
use flashplan_train::loss::{bce_with_logits, loss, valid_mass_nll, LossWeights, Targets};
use flashplan_train::model::Prediction;
use flashplan_train::train::Tensors;

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

fn samples(n: usize, seed: u64) -> Vec<Sample> {
    let r = robot();
    generate(&r, r.default_floor_z, n, seed, (0, 1), &ExpertConfig::default(), &|| {}).unwrap().0
}

fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

#[test]
fn the_library_is_the_k_means_of_the_detouring_labels_largest_cluster_first() {
    let r = robot();
    let data = samples(120, 11);
    let refs: Vec<&Sample> = data.iter().collect();
    let labels: Vec<Vec<f32>> = refs.iter().filter_map(|s| detour_library::label_offsets(&r, s)).collect();
    assert!(labels.len() >= 8, "the fixture needs detouring labels (got {})", labels.len());
    // Straight labels and infeasible samples give no offsets; detouring ones do.
    for s in &refs {
        let checker = CollisionChecker::new(&r, &Scene::new(s.boxes.clone(), r.default_floor_z).unwrap()).unwrap();
        let straight = checker.is_motion_valid(&s.q_init, &s.q_goal);
        assert_eq!(detour_library::label_offsets(&r, s).is_some(), s.feasible && !straight, "sample {}", s.id);
    }
    let library = detour_library::library(&r, &refs, 4).unwrap();
    assert_eq!(library.len(), 4);
    assert!(library.iter().all(|row| row.len() == ROW_LEN));
    assert_eq!(library, detour_library::library(&r, &refs, 4).unwrap(), "deterministic");
    // Largest cluster first: the labels' nearest rows, counted.
    let mut sizes = [0usize; 4];
    for l in &labels {
        let k = (0..4).min_by(|&a, &b| distance(l, &library[a]).total_cmp(&distance(l, &library[b]))).unwrap();
        sizes[k] += 1;
    }
    assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "cluster sizes {sizes:?}");
    // One row per label: the centres are the labels themselves.
    let all = detour_library::library(&r, &refs, labels.len()).unwrap();
    assert!(labels.iter().all(|l| all.iter().any(|row| distance(row, l) < 1e-10)));
    // More rows than labels is refused, naming both counts.
    let err = detour_library::library(&r, &refs, labels.len() + 1).unwrap_err().to_string();
    assert!(err.contains(&format!("{}", labels.len() + 1)) && err.contains(&format!("{}", labels.len())), "{err}");
    assert!(detour_library::library(&r, &refs, 0).is_err());
}

#[test]
fn a_row_is_an_offset_from_the_straight_line_at_the_interior_points() {
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 1.0;
    q_goal[3] -= 0.4;
    let line = detours::path(&r, &q_init, &q_goal, &[0.0; ROW_LEN]);
    assert_eq!(line.len(), 8);
    assert_eq!((line[0], line[7]), (q_init, q_goal));
    for (i, p) in line.iter().enumerate() {
        let expected = flashplan_planning::space::StateSpace::interpolate(&q_init, &q_goal, i as f64 / 7.0);
        assert!(p.iter().zip(&expected).all(|(a, b)| (a - b).abs() < 1e-5), "point {i} is off the line");
    }
    // Offset 0.1 (normalized) on joint 2 at the third interior point only.
    let mut row = [0.0f32; ROW_LEN];
    row[2 * 7 + 2] = 0.1;
    let bent = detours::path(&r, &q_init, &q_goal, &row);
    let (a, b) = (normalize(&r, &bent[3]), normalize(&r, &line[3]));
    assert!((a[2] - b[2] - 0.1).abs() < 1e-5 && (0..7).filter(|&j| j != 2).all(|j| (a[j] - b[j]).abs() < 1e-6));
    assert!(bent.iter().zip(&line).enumerate().all(|(i, (p, l))| i == 3 || p == l));
}

#[test]
fn detour_labels_are_each_rows_dense_verdict_on_each_query() {
    let r = robot();
    let data = samples(40, 12);
    let refs: Vec<&Sample> = data.iter().collect();
    let library = detour_library::library(&r, &refs, 3).unwrap();
    let cfg = NetworkConfig { detours: library.clone(), ..NetworkConfig::default_model() };
    let t = Tensors::from_samples(&r, &refs, &cfg, r.default_floor_z).unwrap();
    assert_eq!((t.detour_rows, t.detour_valid.len()), (3, 3 * refs.len()));
    for (i, s) in refs.iter().enumerate() {
        let checker = CollisionChecker::new(&r, &Scene::new(s.boxes.clone(), r.default_floor_z).unwrap()).unwrap();
        for (k, row) in library.iter().enumerate() {
            let valid = detours::is_valid(&r, &checker, &s.q_init, &s.q_goal, row);
            assert_eq!(t.detour_valid[i * 3 + k], valid as u8 as f32, "sample {i}, row {k}");
        }
    }
    // Not a constant: some rows clear some scenes and not others.
    assert!(t.detour_valid.contains(&1.0) && t.detour_valid.contains(&0.0));
    // Without a library, no labels.
    let plain = Tensors::from_samples(&r, &refs, &NetworkConfig::default_model(), r.default_floor_z).unwrap();
    assert!(plain.detour_valid.is_empty() && plain.detour_rows == 0);
}

#[test]
fn the_probe_marks_rows_whose_middle_points_collide_or_leave_the_limits() {
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 1.0;
    let straight = vec![0.0f32; ROW_LEN];
    // Joint 3 bent by 0.3 (normalized) at every interior point; joint 0 pushed past its upper
    // limit at one probed point (2 normalized units beyond the line).
    let bent: Vec<f32> = (0..ROW_LEN).map(|v| if v % 7 == 3 { 0.3 } else { 0.0 }).collect();
    let mut beyond = straight.clone();
    beyond[(detours::PROBE_POINTS[1] - 1) * 7] = 2.0;
    let library = vec![straight.clone(), bent.clone(), beyond];
    let mut probe = [9.0f32; 3];
    let empty = CollisionChecker::new(&r, &Scene::empty(r.default_floor_z)).unwrap();
    detours::probe_into(&r, &empty, &q_init, &q_goal, &library, &detours::PROBE_POINTS, &mut probe);
    assert_eq!(probe, [0.0, 0.0, 1.0], "empty scene: only the row beyond the limits is marked");
    // A small box on the straight row's middle point (the hand's position there) marks it.
    let middle = &detours::path(&r, &q_init, &q_goal, &straight)[detours::PROBE_POINTS[1]];
    let (hand, _) = *empty.spheres_at(middle).last().unwrap();
    let boxed = Scene::new(vec![AlignedBox { center: hand, size: [0.05; 3] }], r.default_floor_z).unwrap();
    let checker = CollisionChecker::new(&r, &boxed).unwrap();
    detours::probe_into(&r, &checker, &q_init, &q_goal, &library, &detours::PROBE_POINTS, &mut probe);
    assert_eq!(probe[0], 1.0, "the box on the straight row's middle point");
    assert_eq!(probe[2], 1.0);
    assert!(!detours::is_valid(&r, &checker, &q_init, &q_goal, &straight));
    // The probe on random scenes, as training computes it: a marked row is never valid.
    let data = samples(40, 12);
    let refs: Vec<&Sample> = data.iter().collect();
    let library = detour_library::library(&r, &refs, 3).unwrap();
    let cfg = NetworkConfig {
        detours: library.clone(),
        detour_hidden: 8,
        detour_probe: true,
        ..NetworkConfig::default_model()
    };
    let t = Tensors::from_samples(&r, &refs, &cfg, r.default_floor_z).unwrap();
    assert_eq!(t.detour_probe.len(), 3 * refs.len());
    for (i, s) in refs.iter().enumerate() {
        let checker = CollisionChecker::new(&r, &Scene::new(s.boxes.clone(), r.default_floor_z).unwrap()).unwrap();
        detours::probe_into(&r, &checker, &s.q_init, &s.q_goal, &library, &detours::PROBE_POINTS, &mut probe);
        assert_eq!(probe[..], t.detour_probe[i * 3..(i + 1) * 3], "sample {i}");
        for (k, (marked, valid)) in probe.iter().zip(&t.detour_valid[i * 3..(i + 1) * 3]).enumerate() {
            assert!(!(*marked == 1.0 && *valid == 1.0), "sample {i}, row {k}: marked yet valid");
            // The batched probe against one scalar check per probe point.
            let points = detours::path(&r, &s.q_init, &s.q_goal, &library[k]);
            let blocked = detours::PROBE_POINTS.iter().any(|&p| !checker.is_valid(&points[p]));
            assert_eq!(*marked == 1.0, blocked, "sample {i}, row {k}");
        }
    }
    assert!(t.detour_probe.contains(&1.0) && t.detour_probe.contains(&0.0));
    // Without the probe in the config, none.
    let plain = Tensors::from_samples(&r, &refs, &NetworkConfig { detour_probe: false, ..cfg }, r.default_floor_z);
    assert!(plain.unwrap().detour_probe.is_empty());
}

#[test]
fn the_probe_at_one_two_or_four_points_marks_exactly_the_rows_blocked_there() {
    // 1, 2 or 4 points per row, 11 rows (partial batches), one row out of the limits, and a
    // library longer than one 64-row block; each value against one scalar check per point.
    let r = robot();
    let data = samples(80, 31);
    let refs: Vec<&Sample> = data.iter().collect();
    let mut library = detour_library::library(&r, &refs, 10).unwrap();
    let mut beyond = vec![0.0f32; ROW_LEN];
    for v in beyond.iter_mut().step_by(7) {
        *v = 2.0; // joint 0 two normalized units off the line at every interior point
    }
    library.insert(3, beyond);
    let long: Vec<Vec<f32>> = library.iter().cycle().take(70).cloned().collect();
    let (mut marked, mut clear) = (0, 0);
    let runs = [&[4][..], &[3, 4], &[1, 3, 4, 6], &detours::PROBE_POINTS].map(|points| (points, &library, 80));
    for (points, library, queries) in runs.into_iter().chain([(&detours::PROBE_POINTS[..], &long, 10)]) {
        for s in &refs[..queries] {
            let checker = CollisionChecker::new(&r, &Scene::new(s.boxes.clone(), r.default_floor_z).unwrap()).unwrap();
            let mut probe = vec![9.0f32; library.len()];
            detours::probe_into(&r, &checker, &s.q_init, &s.q_goal, library, points, &mut probe);
            for (k, row) in library.iter().enumerate() {
                let path = detours::path(&r, &s.q_init, &s.q_goal, row);
                let blocked = points.iter().any(|&p| !(r.within_limits(&path[p]) && checker.is_valid(&path[p])));
                assert_eq!(probe[k], blocked as u8 as f32, "points {points:?}, sample {}, row {k}", s.id);
                (marked, clear) = if blocked { (marked + 1, clear) } else { (marked, clear + 1) };
            }
            assert_eq!(probe[3], 1.0, "the row beyond the limits");
        }
    }
    assert!(marked > 0 && clear > 0, "{marked} marked, {clear} clear");
    // A model's probe points are checked with its config.
    let base =
        NetworkConfig { detours: library, detour_hidden: 8, detour_probe: true, ..NetworkConfig::default_model() };
    assert_eq!(base.probe_points, detours::PROBE_POINTS.to_vec(), "the default");
    base.validate().unwrap();
    for bad in [vec![], vec![3, 4, 5], vec![0, 3], vec![4, 3], vec![3, 7], vec![1, 2, 3, 4, 5, 6, 6, 6]] {
        let err = NetworkConfig { probe_points: bad.clone(), ..base.clone() }.validate().unwrap_err().to_string();
        assert!(err.contains("probe_points"), "{bad:?}: {err}");
    }
    // Older model directories have no probe_points: the middle four.
    let mut json = serde_json::to_value(&base).unwrap();
    json.as_object_mut().unwrap().remove("probe_points");
    let old: NetworkConfig = serde_json::from_value(json).unwrap();
    assert_eq!(old.probe_points, detours::PROBE_POINTS.to_vec());
}

#[test]
fn the_detour_term_is_the_bce_of_the_detour_head_on_every_row() {
    let device = flashplan_train::device();
    let t2 = |v: Vec<f32>, s: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, s), &device);
    let pred = |detour: Option<Tensor<2>>| Prediction {
        feasibility_logit: t2(vec![0.0, 0.0], [2, 1]),
        s: t2(vec![0.0, 1.0, 0.0, 1.0], [2, 2]),
        q: Tensor::<4>::from_data(TensorData::new(vec![0.0f32; 28], [2, 1, 2, 7]), &device),
        choice_logits: None,
        detour_logits: detour,
    };
    let targets = |valid: Option<Tensor<2>>| Targets {
        feasible: t2(vec![1.0, 0.0], [2, 1]),
        s: t2(vec![0.0, 1.0, 0.0, 1.0], [2, 2]),
        q: Tensor::<3>::from_data(TensorData::new(vec![0.0f32; 28], [2, 2, 7]), &device),
        q_goal: t2(vec![0.0; 14], [2, 7]),
        detour_valid: valid,
    };
    let logits = vec![2.0, -1.0, 0.5, 0.0];
    let valid = vec![1.0, 0.0, 0.0, 1.0];
    let with = loss(
        &pred(Some(t2(logits.clone(), [2, 2]))),
        &targets(Some(t2(valid.clone(), [2, 2]))),
        &LossWeights::default(),
    );
    let without = loss(&pred(None), &targets(None), &LossWeights::default());
    let v = |t: &Tensor<1>| t.to_data().as_slice::<f32>().unwrap()[0] as f64;
    // Hand-computed: mean over the 4 entries of -log sigmoid(+-logit).
    let softplus = |x: f64| (1.0 + x.exp()).ln();
    let expected = (softplus(-2.0) + softplus(-1.0) + softplus(0.5) + softplus(0.0)) / 4.0;
    assert!((v(&with.detour) - expected).abs() < 1e-5, "{} vs {expected}", v(&with.detour));
    assert!((v(&with.total) - v(&without.total) - expected).abs() < 1e-5, "the term enters the total at weight 1");
    assert_eq!(v(&without.detour), 0.0, "no term without a detour head");
    let bce = bce_with_logits(t2(logits, [2, 2]), t2(valid, [2, 2]), 1.0);
    assert!((v(&bce) - expected).abs() < 1e-5);
}

#[test]
fn the_ranking_term_is_the_softmax_mass_on_the_valid_rows_where_the_label_detours() {
    let device = flashplan_train::device();
    let t2 = |v: Vec<f32>, s: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, s), &device);
    // Four samples, 3 points, 3 rows. Labels: sample 2 goes straight (middle point on the
    // segment), the others bend; sample 3 is infeasible; sample 1 has no valid row.
    let mut q = vec![0.0f32; 4 * 3 * 7];
    for b in 0..4 {
        q[(b * 3 + 2) * 7] = 1.0;
        q[(b * 3 + 1) * 7] = 0.5;
        if b != 2 {
            q[(b * 3 + 1) * 7 + 1] = 0.3;
        }
    }
    let logits = vec![1.0, 2.0, 0.0, 0.5, 0.5, 0.5, 3.0, -1.0, 0.0, 0.0, 4.0, 0.0];
    let valid = vec![1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
    let pred = Prediction {
        feasibility_logit: t2(vec![0.0; 4], [4, 1]),
        s: t2([0.0, 0.5, 1.0].repeat(4), [4, 3]),
        q: Tensor::<4>::from_data(TensorData::new(q.clone(), [4, 1, 3, 7]), &device),
        choice_logits: None,
        detour_logits: Some(t2(logits.clone(), [4, 3])),
    };
    let targets = Targets {
        feasible: t2(vec![1.0, 1.0, 1.0, 0.0], [4, 1]),
        s: t2([0.0, 0.5, 1.0].repeat(4), [4, 3]),
        q: Tensor::<3>::from_data(TensorData::new(q, [4, 3, 7]), &device),
        q_goal: t2([vec![1.0], vec![0.0; 6]].concat().repeat(4), [4, 7]),
        detour_valid: Some(t2(valid.clone(), [4, 3])),
    };
    let v = |t: &Tensor<1>| t.to_data().as_slice::<f32>().unwrap()[0] as f64;
    let on = loss(&pred, &targets, &LossWeights::default());
    let off = loss(&pred, &targets, &LossWeights { detour_rank: 0.0, ..LossWeights::default() });
    // Only sample 0 counts: -log((e^1 + e^0) / (e^1 + e^2 + e^0)).
    let e = f64::exp;
    let expected = -((e(1.0) + e(0.0)) / (e(1.0) + e(2.0) + e(0.0))).ln();
    assert!((v(&on.detour_rank) - expected).abs() < 1e-5, "{} vs {expected}", v(&on.detour_rank));
    assert!((v(&on.total) - v(&off.total) - expected).abs() < 1e-4, "the term enters the total at weight 1");
    assert_eq!(v(&off.detour_rank), 0.0, "weight 0 turns it off");
    // The function alone: a row with all weight on valid rows costs ~0, none counted costs 0.
    let sure = valid_mass_nll(t2(vec![20.0, -20.0], [1, 2]), t2(vec![1.0, 0.0], [1, 2]), &[1.0]);
    assert!(v(&sure) < 1e-6);
    let wrong = valid_mass_nll(t2(vec![-20.0, 20.0], [1, 2]), t2(vec![1.0, 0.0], [1, 2]), &[1.0]);
    assert!((v(&wrong) - 40.0).abs() < 1e-3, "{}", v(&wrong));
    assert_eq!(v(&valid_mass_nll(t2(logits, [4, 3]), t2(valid, [4, 3]), &[0.0; 4])), 0.0);
}

#[test]
fn post_processing_puts_confident_detours_before_the_hypotheses() {
    let r = robot();
    let q_init = r.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 0.5;
    let library: Vec<Vec<f32>> = (0..3).map(|k| vec![0.05 * (k as f32 + 1.0); ROW_LEN]).collect();
    // Candidates of the choice head: the line (unlikely), hypotheses 0 and 1.
    let raw = RawOutput {
        feasibility_logit: 1.0,
        s: (0..8).map(|i| i as f32 / 7.0).collect(),
        q: [vec![0.1f32; 56], vec![-0.2f32; 56]].concat(),
        choice: vec![-3.0, 1.0, 2.0],
        // sigmoid: 0.12, 0.95, 0.62.
        detour: vec![-2.0, 3.0, 0.5],
    };
    let choice =
        |detour_threshold: f64, line_threshold: f64| Choice { line_threshold, detours: &library, detour_threshold };
    let order = |t: &flashplan_learned::Trajectory| -> Vec<Candidate> {
        std::iter::once(t.candidate).chain(t.alternatives.iter().map(|c| c.candidate)).collect()
    };
    use Candidate::{Detour, Hypothesis, StraightLine};
    let t = post_process_with(&r, &raw, &q_init, &q_goal, &choice(0.5, 0.5));
    assert_eq!(order(&t), vec![Detour(1), Detour(2), Hypothesis(1), Hypothesis(0), Detour(0), StraightLine]);
    assert_eq!(t.q, detours::path(&r, &q_init, &q_goal, &library[1]), "a detour's points are its row's path");
    assert!(t.s.iter().enumerate().all(|(i, &s)| (s - i as f64 / 7.0).abs() < 1e-12), "evenly timed");
    // The raw goal error is still the best-scored hypothesis's.
    let last = flashplan_dataset::encoding::denormalize(&r, &[-0.2; 7]);
    let err = last.iter().zip(&q_goal).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    assert!((t.raw_goal_error - err).abs() < 1e-6);
    // No detour confident enough: the hypotheses first, then every detour best-scored first.
    let t = post_process_with(&r, &raw, &q_init, &q_goal, &choice(0.99, 0.5));
    assert_eq!(order(&t), vec![Hypothesis(1), Hypothesis(0), Detour(1), Detour(2), Detour(0), StraightLine]);
    // The straight line chosen stays first.
    let sure_line = RawOutput { choice: vec![5.0, 1.0, 2.0], ..raw.clone() };
    let t = post_process_with(&r, &sure_line, &q_init, &q_goal, &choice(0.5, 0.5));
    assert_eq!(order(&t)[..3], [StraightLine, Detour(1), Detour(2)]);
    // At most MAX_DETOUR_CANDIDATES detours are kept.
    let big: Vec<Vec<f32>> = (0..40).map(|_| vec![0.0; ROW_LEN]).collect();
    let many = RawOutput { detour: (0..40).map(|k| k as f32 * 0.1).collect(), ..raw.clone() };
    let c = Choice { line_threshold: 0.5, detours: &big, detour_threshold: 0.5 };
    let t = post_process_with(&r, &many, &q_init, &q_goal, &c);
    let kept: Vec<Candidate> = order(&t).into_iter().filter(|c| matches!(c, Detour(_))).collect();
    assert_eq!(kept.len(), MAX_DETOUR_CANDIDATES);
    assert_eq!(kept[0], Detour(39), "best-scored first");
}

#[test]
fn detour_rows_of_the_wrong_size_or_not_finite_are_rejected() {
    let bad =
        NetworkConfig { detours: vec![vec![0.0; ROW_LEN], vec![0.0; ROW_LEN - 1]], ..NetworkConfig::default_model() };
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("detour 1") && err.contains(&ROW_LEN.to_string()), "{err}");
    let nan = NetworkConfig { detours: vec![vec![f32::NAN; ROW_LEN]], ..NetworkConfig::default_model() };
    assert!(nan.validate().unwrap_err().to_string().contains("detour 0"));
    let threshold = NetworkConfig { detour_threshold: 0.0, ..NetworkConfig::default_model() };
    assert!(threshold.validate().unwrap_err().to_string().contains("detour_threshold"));
    let ok = NetworkConfig { detours: vec![vec![0.1; ROW_LEN]; 3], ..NetworkConfig::default_model() };
    ok.validate().unwrap();
    assert_eq!(ok.head_outputs().detour, 3);
    assert_eq!(ok.multiply_adds() - NetworkConfig::default_model().multiply_adds(), 256 * 3);
}
