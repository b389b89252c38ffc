//! Training: Adam on the multi-task loss, BatchNorm and dropout in train mode on the autodiff
//! device and in eval mode for validation, per-epoch metrics, best checkpoint by validation loss.
//!
//! Train-split metrics are accumulated over the epoch's training batches (train mode, dropout
//! on); validation metrics come from a separate eval-mode pass.
use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use flashplan_dataset::encoding::{encode_map_into, normalize, Shapes};
use flashplan_dataset::generate::Sample;
use flashplan_dataset::N_POINTS;
use flashplan_planning::path;
use flashplan_planning::progress::Progress;
use flashplan_robot::{JointVector, RobotModel, DOF};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{load_resume, save, save_resume, ResumeState};
use crate::collision_loss::{collision_costs, CollisionLoss, SampleScene};
use crate::loss::{loss_with, LossTerms, LossWeights, Targets};
use crate::model::FlashPlanNet;
use crate::NetworkError;
use flashplan_learned::config::{NetworkConfig, PathTargets};
use flashplan_learned::store::ModelCard;

#[derive(Debug, Clone)]
/// What a training run does.
pub struct TrainOptions {
    /// The network's sizes.
    pub network: NetworkConfig,
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Adam's learning rate (the start of the schedule).
    pub learning_rate: f64,
    /// The learning-rate schedule.
    pub lr_schedule: LrSchedule,
    /// Seed of the initialization and the batch order.
    pub seed: u64,
    /// The loss terms' weights.
    pub weights: LossWeights,
    /// The collision term (off with weight 0).
    pub collision: CollisionLoss,
    /// A model directory whose weights training starts from (fine-tuning; its network config
    /// must be `network`), instead of a fresh initialization.
    pub init: Option<std::path::PathBuf>,
    /// Continue the run whose resume state is in the output directory (written after every
    /// epoch, [`crate::checkpoint::ResumeState`]) with the same options: the final weights are
    /// those of an uninterrupted run.
    pub resume: bool,
}

impl TrainOptions {
    /// What a resumed run must share with the run it continues (every option but `resume`).
    pub fn fingerprint(&self) -> String {
        format!("{:?}", TrainOptions { resume: false, ..self.clone() })
    }
}

/// How the learning rate moves over the training steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// The given rate throughout (the paper's).
    #[default]
    Constant,
    /// Half a cosine from the given rate down to [`COSINE_FLOOR`] of it at the last step: the
    /// late small steps settle what a constant rate keeps shaking.
    Cosine,
}

/// Share of the initial rate the cosine schedule ends at.
pub const COSINE_FLOOR: f64 = 0.02;

impl LrSchedule {
    /// The schedule called `name`.
    pub fn parse(name: &str) -> Result<LrSchedule, NetworkError> {
        match name {
            "constant" => Ok(LrSchedule::Constant),
            "cosine" => Ok(LrSchedule::Cosine),
            other => {
                Err(NetworkError::Config(format!("learning-rate schedule `{other}`: expected constant or cosine")))
            }
        }
    }

    /// The rate at `step` of `steps` (0-based) for an initial rate `lr`.
    pub fn rate(&self, lr: f64, step: usize, steps: usize) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                let progress = step as f64 / (steps.max(2) - 1) as f64;
                lr * (COSINE_FLOOR + (1.0 - COSINE_FLOOR) * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
            }
        }
    }
}

/// Network inputs and targets of a set of samples, flattened (one row per sample).
#[derive(Debug, Clone, Default)]
pub struct Tensors {
    /// Samples.
    pub n: usize,
    /// Context tensors, CONTEXT_ROWS x 7 per sample.
    pub context: Vec<f32>,
    /// Map inputs, `grid_channels` x GRID x GRID per sample, one byte per cell: every channel
    /// is 0 or 1 (occupancy, line sweep, line contacts); in f32 the map input was 48 KB per
    /// sample, 7.7 GB of the 160,000 training samples of a 200,000-sample dataset.
    pub grid: Vec<u8>,
    /// Channels of the map input.
    pub grid_channels: usize,
    /// 1 feasible, 0 not.
    pub feasible: Vec<f32>,
    /// Times of the path points.
    pub s: Vec<f32>,
    /// Normalized path points.
    pub q: Vec<f32>,
    /// Normalized goal configurations.
    pub q_goal: Vec<f32>,
    /// Scenes and endpoints, for the collision term.
    pub scenes: Vec<SampleScene>,
    /// The floor height of every scene (m).
    pub floor_z: f64,
    /// Each detour library row's verdict per sample (samples x rows; empty without a library).
    pub detour_valid: Vec<f32>,
    /// Rows of the detour library.
    pub detour_rows: usize,
    /// Each row's detour probe per sample (an input, samples x rows; empty without `detour_probe`).
    pub detour_probe: Vec<f32>,
}

impl Tensors {
    /// Flattens `samples` as inputs of a network with `config`'s inputs (the line channels are
    /// computed from each sample's scene and endpoints, as the planner does), with their paths
    /// laid out as `config.path_targets`; path points are normalized by the joint limits of `robot`.
    /// With a detour library in `config`, every row is checked on every sample
    /// ([`crate::detour_library::row_labels`]: the detour head's targets, and its probe input with
    /// `detour_probe`).
    pub fn from_samples(
        robot: &RobotModel,
        samples: &[&Sample],
        config: &NetworkConfig,
        floor_z: f64,
    ) -> Result<Tensors, NetworkError> {
        Tensors::from_samples_with(robot, samples, config, floor_z, &mut flashplan_planning::progress::Silent)
    }

    /// [`Self::from_samples`], the detour rows' checks reported to `progress` (one step per
    /// sample).
    pub fn from_samples_with(
        robot: &RobotModel,
        samples: &[&Sample],
        config: &NetworkConfig,
        floor_z: f64,
        progress: &mut dyn Progress,
    ) -> Result<Tensors, NetworkError> {
        let targets = config.path_targets;
        let grid_channels = config.grid_channels();
        let mut t = Tensors { n: samples.len(), floor_z, grid_channels, ..Default::default() };
        let mut map = vec![0.0f32; config.grid_len()];
        t.grid.reserve_exact(samples.len() * map.len());
        for s in samples {
            t.context.extend(s.context.iter().flatten());
            let line = config.line_channel_samples();
            let cores = s.cores();
            let shapes = Shapes { boxes: &s.boxes, cores: &cores };
            encode_map_into(robot, shapes, floor_z, &s.q_init, &s.q_goal, line, &mut map);
            t.grid.extend(map.iter().map(|&v| {
                assert!(v == 0.0 || v == 1.0, "map cells are 0 or 1, got {v}");
                v as u8
            }));
            t.feasible.push(s.feasible as u8 as f32);
            let (times, points) = path_targets(s, targets);
            t.s.extend_from_slice(&times);
            for q in &points {
                t.q.extend(normalize(robot, q));
            }
            t.q_goal.extend(normalize(robot, &s.q_goal));
            t.scenes.push(SampleScene {
                boxes: s.boxes.clone(),
                obstacles: s.obstacles.clone(),
                q_init: s.q_init,
                q_goal: s.q_goal,
                feasible: s.feasible,
            });
        }
        if !config.detours.is_empty() {
            (t.detour_valid, t.detour_probe) = crate::detour_library::row_labels(
                robot,
                floor_z,
                samples,
                &config.detours,
                config.detour_probe.then_some(&config.probe_points[..]),
                progress,
            )?;
            t.detour_rows = config.detours.len();
        }
        Ok(t)
    }

    /// Inputs (context, map, detour probe) and targets of the samples at `idx` as tensors on `device`.
    fn batch(&self, idx: &[usize], device: &Device) -> (Tensor<4>, Tensor<4>, Option<Tensor<2>>, Targets) {
        let b = idx.len();
        let ctx_len = self.context.len() / self.n;
        let grid_len = self.grid.len() / self.n;
        let rows = ctx_len / DOF;
        let side = ((grid_len / self.grid_channels) as f64).sqrt() as usize;
        let n_points = self.s.len() / self.n;
        let gather = |v: &[f32], w: usize| -> Vec<f32> {
            idx.iter().flat_map(|&i| v[i * w..(i + 1) * w].iter().copied()).collect()
        };
        let t4 = |v: Vec<f32>, shape: [usize; 4]| Tensor::<4>::from_data(TensorData::new(v, shape), device);
        let t2 = |v: Vec<f32>, shape: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, shape), device);
        let context = t4(gather(&self.context, ctx_len), [b, 1, rows, DOF]);
        let cells: Vec<f32> =
            idx.iter().flat_map(|&i| self.grid[i * grid_len..(i + 1) * grid_len].iter().map(|&v| v as f32)).collect();
        let grid = t4(cells, [b, self.grid_channels, side, side]);
        let probe = (!self.detour_probe.is_empty())
            .then(|| t2(gather(&self.detour_probe, self.detour_rows), [b, self.detour_rows]));
        let targets = Targets {
            feasible: t2(gather(&self.feasible, 1), [b, 1]),
            s: t2(gather(&self.s, n_points), [b, n_points]),
            q: Tensor::<3>::from_data(TensorData::new(gather(&self.q, n_points * DOF), [b, n_points, DOF]), device),
            q_goal: t2(gather(&self.q_goal, DOF), [b, DOF]),
            detour_valid: (self.detour_rows > 0)
                .then(|| t2(gather(&self.detour_valid, self.detour_rows), [b, self.detour_rows])),
        };
        (context, grid, probe, targets)
    }

    /// The collision term of the samples at `idx` for predicted hypotheses `q` [B, K, N, 7]: the
    /// mean cost per hypothesis, the weighted surrogate whose gradient is the cost's, and
    /// whether each hypothesis (row-major [B, K]) is a valid plan (all but the cost None when
    /// the term is off). The mean over hypotheses keeps the term's pull
    /// on the shared layers that of one path: weighted in full per hypothesis, 3 hypotheses at
    /// weight 300 left the feasibility head at "always feasible" after 7 epochs, as weight 1000
    /// did with one.
    fn collision_term(
        &self,
        robot: &RobotModel,
        idx: &[usize],
        q: &Tensor<4>,
        config: &CollisionLoss,
        device: &Device,
    ) -> (f64, Option<Tensor<1>>, Option<Vec<bool>>) {
        if config.weight == 0.0 {
            return (0.0, None, None);
        }
        let hypotheses = q.dims()[1];
        let data = q.clone().into_data();
        let values = data.as_slice::<f32>().expect("f32 path points");
        let scenes: Vec<&SampleScene> =
            idx.iter().flat_map(|&i| std::iter::repeat_n(&self.scenes[i], hypotheses)).collect();
        let rows = collision_costs(robot, self.floor_z, &scenes, values, config);
        let g = Tensor::<4>::from_data(TensorData::new(rows.grad, q.dims()), device);
        let mean = rows.costs.iter().sum::<f64>() / rows.costs.len().max(1) as f64;
        (mean, Some((q.clone() * g).sum() * config.weight), Some(rows.valid))
    }
}

/// The (s, q) targets of one sample. Infeasible samples and the padded layout are the stored
/// label; a feasible path is otherwise its waypoints (the label up to where the repetition of
/// the last point starts) subdivided to N points, timed by arc length.
pub fn path_targets(sample: &Sample, targets: PathTargets) -> ([f32; N_POINTS], [JointVector; N_POINTS]) {
    if targets == PathTargets::Padded || !sample.feasible {
        return (sample.s, sample.q);
    }
    let last = sample.q[N_POINTS - 1];
    let Some(before_last) = sample.q.iter().rposition(|q| *q != last) else {
        return (sample.s, sample.q); // q_init = q_goal: nothing to lay out
    };
    let waypoints = before_last + 2;
    let points = path::subdivide_to_count(&sample.q[..waypoints], N_POINTS);
    let times = path::arc_length_times(&points);
    (std::array::from_fn(|k| times[k] as f32), std::array::from_fn(|k| points[k]))
}

/// Running sums of the loss terms and the feasibility confusion counts.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// The weighted loss.
    pub loss: f64,
    /// Feasibility BCE.
    pub feasibility: f64,
    /// Time MSE.
    pub times: f64,
    /// Path-point MSE.
    pub points: f64,
    /// Goal term.
    pub goal: f64,
    /// Smoothness term.
    pub differences: f64,
    /// Mean penetration cost of the collision term (unweighted; 0 when it is off).
    pub collision: f64,
    /// Cross-entropy of the choice head (0 with a single candidate).
    pub choice: f64,
    /// Binary cross-entropy of the detour head (0 without a library).
    pub detour: f64,
    /// Ranking term of the detour head (0 without a library).
    pub detour_rank: f64,
    /// Feasibility-head accuracy.
    pub accuracy: f64,
    #[serde(skip)]
    samples: usize,
    #[serde(skip)]
    correct: usize,
}

fn scalar(t: &Tensor<1>) -> f64 {
    t.to_data().as_slice::<f32>().expect("f32 loss")[0] as f64
}

impl Metrics {
    fn add(&mut self, terms: &LossTerms, collision: (f64, f64), logits: &Tensor<2>, feasible: &[f32]) {
        let b = feasible.len();
        let w = b as f64;
        let (collision, collision_weight) = collision;
        self.loss += (scalar(&terms.total) + collision_weight * collision) * w;
        self.collision += collision * w;
        self.feasibility += scalar(&terms.feasibility) * w;
        self.times += scalar(&terms.times) * w;
        self.points += scalar(&terms.points) * w;
        self.goal += scalar(&terms.goal) * w;
        self.differences += scalar(&terms.differences) * w;
        self.choice += scalar(&terms.choice) * w;
        self.detour += scalar(&terms.detour) * w;
        self.detour_rank += scalar(&terms.detour_rank) * w;
        let data = logits.to_data();
        let logits = data.as_slice::<f32>().expect("f32 logits");
        self.correct += logits.iter().zip(feasible).filter(|(l, y)| (**l >= 0.0) == (**y > 0.5)).count();
        self.samples += b;
    }

    fn finish(mut self) -> Metrics {
        let n = self.samples.max(1) as f64;
        for v in [
            &mut self.loss,
            &mut self.feasibility,
            &mut self.times,
            &mut self.points,
            &mut self.goal,
            &mut self.differences,
            &mut self.collision,
            &mut self.choice,
            &mut self.detour,
            &mut self.detour_rank,
        ] {
            *v /= n;
        }
        self.accuracy = self.correct as f64 / n;
        self
    }
}

/// One row of metrics.csv.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct EpochRow {
    /// The epoch (1-based).
    pub epoch: usize,
    /// Training-set metrics.
    pub train: Metrics,
    /// Validation-set metrics.
    pub val: Metrics,
    /// Wall time of the epoch (s).
    pub seconds: f64,
}

/// The header of metrics.csv.
pub const METRICS_HEADER: &str = "epoch,train_loss,train_feasibility_loss,train_times_loss,train_points_loss,train_goal_loss,train_differences_loss,train_collision_loss,train_choice_loss,train_detour_loss,train_detour_rank_loss,train_accuracy,val_loss,val_feasibility_loss,val_times_loss,val_points_loss,val_goal_loss,val_differences_loss,val_collision_loss,val_choice_loss,val_detour_loss,val_detour_rank_loss,val_accuracy,seconds";

impl EpochRow {
    /// The row as a metrics.csv line.
    pub fn csv(&self) -> String {
        let m = |m: &Metrics| {
            format!(
                "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4}",
                m.loss,
                m.feasibility,
                m.times,
                m.points,
                m.goal,
                m.differences,
                m.collision,
                m.choice,
                m.detour,
                m.detour_rank,
                m.accuracy
            )
        };
        format!("{},{},{},{:.2}", self.epoch, m(&self.train), m(&self.val), self.seconds)
    }
}

#[derive(Debug, Clone, Serialize)]
/// What a training run reports (training.json).
pub struct TrainReport {
    /// Every epoch's metrics.
    pub epochs: Vec<EpochRow>,
    /// Where the training steps' time went, over all epochs.
    pub time_split: TimeSplit,
    /// The epoch with the lowest validation loss (its weights are kept).
    pub best_epoch: usize,
    /// That loss.
    pub best_val_loss: f64,
    /// Wall time of the run (s).
    pub seconds: f64,
    /// Trainable parameters.
    pub parameters: usize,
    /// Training samples.
    pub train_samples: usize,
    /// Validation samples.
    pub val_samples: usize,
    /// The loss weights used.
    pub weights: LossWeights,
    /// The collision term used.
    pub collision: CollisionLoss,
}

/// Seconds spent in each phase of the training steps, summed over the run: where a faster
/// training has to look (docs/decisions.md).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct TimeSplit {
    /// Gathering the batch's tensors.
    pub batch: f64,
    /// The network's forward pass (burn, autodiff).
    pub forward: f64,
    /// The collision term (penetration costs and gradients of the predicted paths, on all cores).
    pub collision_term: f64,
    /// The other loss terms.
    pub loss: f64,
    /// The backward pass.
    pub backward: f64,
    /// The Adam step.
    pub optimizer: f64,
    /// The validation pass after each epoch.
    pub validation: f64,
}

/// Adds the time since the last lap to `slot` and starts the next lap.
fn lap(last: &mut Instant, slot: &mut f64) {
    let now = Instant::now();
    *slot += (now - *last).as_secs_f64();
    *last = now;
}

/// Mean loss and accuracy of `model` (eval mode) over `data`.
pub fn evaluate(
    robot: &RobotModel,
    model: &FlashPlanNet,
    data: &Tensors,
    batch: usize,
    w: &LossWeights,
    collision: &CollisionLoss,
    device: &Device,
) -> Metrics {
    let mut m = Metrics::default();
    let idx: Vec<usize> = (0..data.n).collect();
    for chunk in idx.chunks(batch) {
        let (context, grid, probe, targets) = data.batch(chunk, device);
        let pred = model.forward(context, grid, probe);
        let (cost, _, free) = data.collision_term(robot, chunk, &pred.q, collision, device);
        let terms = loss_with(&pred, &targets, w, free.as_deref());
        let feasible: Vec<f32> = chunk.iter().map(|&i| data.feasible[i]).collect();
        m.add(&terms, (cost, collision.weight), &pred.feasibility_logit, &feasible);
    }
    m.finish()
}

/// Trains on `train`, selects by loss on `val`, and writes the best checkpoint (and
/// metrics.csv after every epoch) into `out`. `progress` advances once per optimizer step;
/// `on_epoch` sees each row as it is done.
pub fn train(
    robot: &RobotModel,
    train: &Tensors,
    val: &Tensors,
    opts: &TrainOptions,
    out: &Path,
    progress: &mut dyn Progress,
    mut on_epoch: impl FnMut(&EpochRow),
) -> Result<TrainReport, NetworkError> {
    opts.network.validate()?;
    if train.n == 0 || val.n == 0 {
        return Err(NetworkError::Dataset(format!(
            "need training and validation samples (got {} and {})",
            train.n, val.n
        )));
    }
    if opts.batch == 0 || opts.epochs == 0 || !(opts.learning_rate.is_finite() && opts.learning_rate > 0.0) {
        return Err(NetworkError::Config("epochs and batch must be > 0 and the learning rate finite and > 0".into()));
    }
    let c = &opts.collision;
    if !(c.weight.is_finite() && c.weight >= 0.0 && c.margin.is_finite() && c.margin >= 0.0) {
        return Err(NetworkError::Config(format!(
            "the collision term's weight ({}) and margin ({} m) must be finite and >= 0",
            c.weight, c.margin
        )));
    }
    let started = Instant::now();
    let plain = crate::device();
    plain.seed(opts.seed);
    let device = plain.clone().autodiff();
    let mut model = match &opts.init {
        None => FlashPlanNet::new(&opts.network, &device),
        Some(dir) => {
            let (model, card) =
                crate::checkpoint::load_burn(&flashplan_learned::store::ModelSource::Dir(dir.clone()), &device)?;
            let (old, new) = (&card.network, &opts.network);
            let gains_probe = NetworkConfig { detour_probe: true, ..old.clone() } == *new && !old.detour_probe;
            let new_detour_head = old.detour_hidden != new.detour_hidden
                && NetworkConfig { detour_hidden: new.detour_hidden, detour_probe: new.detour_probe, ..old.clone() }
                    == *new;
            if old == new {
                model
            } else if gains_probe {
                // Zero weights for the probe on the whole model, whose outputs stay as they were.
                FlashPlanNet::new(new, &device).with_probe_on(model)
            } else if new_detour_head {
                // Another detour hidden layer: a fresh detour head on the model's other weights.
                FlashPlanNet::new(new, &device).with_trunk_of(model)
            } else {
                return Err(NetworkError::Config(format!(
                    "the model to start from ({}) has another network config than the one to train (only detour_hidden may differ, or detour_probe be added)",
                    dir.display()
                )));
            }
        }
    };
    let mut optim = AdamConfig::new().init();
    let card = ModelCard::new(opts.network.clone(), robot.end_effector.name(), robot.limit_profile.name());
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut rows: Vec<EpochRow> = Vec::new();
    let (mut best_epoch, mut best_val) = (0, f64::INFINITY);
    let steps = train.n.div_ceil(opts.batch);
    std::fs::create_dir_all(out)
        .map_err(|e| NetworkError::ModelDir { path: out.display().to_string(), problem: e.to_string() })?;
    let mut step = 0;
    let mut done = 0;
    if opts.resume {
        let (m, o, state) = load_resume(out, &opts.network, &opts.fingerprint(), &device)?;
        (model, optim, step, done, rows) = (m, o, state.step, state.epoch, state.rows);
        (best_epoch, best_val) = (state.best_epoch, state.best_val.unwrap_or(f64::INFINITY));
    }
    let parameters = model.num_params();
    progress.start("training steps", (opts.epochs * steps) as u64);
    progress.advance((done * steps) as u64);
    let mut split = TimeSplit::default();
    for epoch in 1..=opts.epochs {
        let t0 = Instant::now();
        let mut order: Vec<usize> = (0..train.n).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        if epoch <= done {
            // Done before the resume: its shuffle replayed, nothing else.
            continue;
        }
        // Dropout's stream restarts at every epoch, so a resumed epoch draws what an
        // uninterrupted one does.
        plain.seed(opts.seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let mut m = Metrics::default();
        for chunk in order.chunks(opts.batch) {
            if chunk.len() < 2 {
                continue; // BatchNorm needs two samples for batch statistics
            }
            let mut last = Instant::now();
            let (context, grid, probe, targets) = train.batch(chunk, &device);
            lap(&mut last, &mut split.batch);
            let pred = model.forward(context, grid, probe);
            lap(&mut last, &mut split.forward);
            let (cost, surrogate, free) = train.collision_term(robot, chunk, &pred.q, &opts.collision, &device);
            lap(&mut last, &mut split.collision_term);
            let terms = loss_with(&pred, &targets, &opts.weights, free.as_deref());
            let feasible: Vec<f32> = chunk.iter().map(|&i| train.feasible[i]).collect();
            m.add(&terms, (cost, opts.collision.weight), &pred.feasibility_logit, &feasible);
            let total = match surrogate {
                Some(s) => terms.total.clone() + s,
                None => terms.total.clone(),
            };
            lap(&mut last, &mut split.loss);
            let grads = GradientsParams::from_grads(total.backward(), &model);
            lap(&mut last, &mut split.backward);
            model = optim.step(opts.lr_schedule.rate(opts.learning_rate, step, opts.epochs * steps), model, grads);
            lap(&mut last, &mut split.optimizer);
            step += 1;
            progress.advance(1);
        }
        let mut last = Instant::now();
        let eval_model = model.valid();
        let val_m = evaluate(robot, &eval_model, val, 256, &opts.weights, &opts.collision, &plain);
        lap(&mut last, &mut split.validation);
        let row = EpochRow { epoch, train: m.finish(), val: val_m, seconds: t0.elapsed().as_secs_f64() };
        if row.val.loss < best_val {
            best_val = row.val.loss;
            best_epoch = epoch;
            save(out, &eval_model, &card)?;
        }
        rows.push(row);
        let csv: String = std::iter::once(METRICS_HEADER.to_string())
            .chain(rows.iter().map(EpochRow::csv))
            .collect::<Vec<_>>()
            .join("\n");
        flashplan_scene::io::write_atomic(&out.join("metrics.csv"), (csv + "\n").as_bytes())
            .map_err(|e| NetworkError::ModelDir { path: out.display().to_string(), problem: e.to_string() })?;
        let state = ResumeState {
            options: opts.fingerprint(),
            epoch,
            step,
            best_epoch,
            best_val: best_val.is_finite().then_some(best_val),
            rows: rows.clone(),
            param_ids: Vec::new(),
            weights_fnv: 0,
            optimizer_fnv: 0,
        };
        save_resume(out, &model, &optim, state)?;
        on_epoch(&row);
    }
    progress.finish();
    Ok(TrainReport {
        epochs: rows,
        time_split: split,
        best_epoch,
        best_val_loss: best_val,
        seconds: started.elapsed().as_secs_f64(),
        parameters,
        train_samples: train.n,
        val_samples: val.n,
        weights: opts.weights,
        collision: opts.collision,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use flashplan_dataset::generate::{generate, ExpertConfig};
    use flashplan_robot::{EndEffector, LimitProfile};

    /// The byte-per-cell map input goes into the network as the planner's f32 encoding.
    #[test]
    fn a_batch_holds_the_planners_map_encoding() {
        let r = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let (samples, _) = generate(&r, r.default_floor_z, 12, 3, (0, 1), &ExpertConfig::default(), &|| {}).unwrap();
        let refs: Vec<&Sample> = samples.iter().collect();
        let config = NetworkConfig::default_model();
        let t = Tensors::from_samples(&r, &refs, &config, r.default_floor_z).unwrap();
        let device = crate::device();
        let idx = [7, 2, 11];
        let (_, grid, _, _) = t.batch(&idx, &device);
        assert_eq!(grid.dims(), [3, config.grid_channels(), config.grid, config.grid]);
        let got: Vec<f32> = grid.into_data().try_to_vec().unwrap();
        let mut map = vec![0.0f32; config.grid_len()];
        let mut ones = 0;
        for (k, &i) in idx.iter().enumerate() {
            let s = refs[i];
            let line = config.line_channel_samples();
            encode_map_into(&r, Shapes::boxes(&s.boxes), r.default_floor_z, &s.q_init, &s.q_goal, line, &mut map);
            assert_eq!(got[k * map.len()..(k + 1) * map.len()], map[..], "sample {i}");
            ones += map.iter().filter(|&&v| v == 1.0).count();
        }
        assert!(ones > 100, "only {ones} occupied cells");
    }
}

/// Where a run's time went besides the training steps (s).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RunTimes {
    /// Encoding the samples into tensors.
    pub setup: f64,
    /// The training steps, by part.
    pub steps: TimeSplit,
    /// The threshold search on the validation split.
    pub threshold_tuning: f64,
}

/// What `flashplan train` writes to training.json: the data, the settings, the network's
/// sizes, the outcome and where the time went.
#[derive(Debug, Clone, Serialize)]
pub struct TrainingSummary {
    /// The dataset directory.
    pub dataset: String,
    /// Its random-boxes-v1 seed.
    pub dataset_seed: u64,
    /// The network preset trained.
    pub preset: String,
    /// Passes over the training split.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Adam's initial learning rate.
    pub learning_rate: f64,
    /// The learning-rate schedule.
    pub lr_schedule: LrSchedule,
    /// Seed of the initialization and the batch order.
    pub seed: u64,
    /// The shared MLP's widths.
    pub mlp_hidden: Vec<usize>,
    /// Channels of the context network.
    pub context_channels: usize,
    /// Its residual blocks.
    pub residual_blocks: usize,
    /// Channels of the map network's blocks.
    pub map_channels: Vec<usize>,
    /// Trainable parameters.
    pub parameters: usize,
    /// Multiply-adds of one forward pass.
    pub multiply_adds: usize,
    /// The loss weights.
    pub loss_weights: LossWeights,
    /// The collision term.
    pub collision_loss: CollisionLoss,
    /// How path labels are shaped.
    pub path_targets: flashplan_learned::PathTargets,
    /// Path hypotheses K.
    pub hypotheses: usize,
    /// The straight line is a candidate.
    pub straight_line_candidate: bool,
    /// The map input has the straight line's channels.
    pub line_channels: bool,
    /// Samples along the line for those channels.
    pub line_samples: usize,
    /// Rows of the detour library.
    pub detours: usize,
    /// Width of the detour head's hidden layer (0: none).
    pub detour_hidden: usize,
    /// The detour probe is an input.
    pub detour_probe: bool,
    /// The probe's points along each detour.
    pub probe_points: Vec<usize>,
    /// The model directory training started from, if any.
    pub init: Option<String>,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Its validation loss.
    pub best_val_loss: f64,
    /// The tuned thresholds (null for a model without a straight-line candidate).
    pub straight_line_threshold: Option<flashplan_learned::evaluation::ThresholdTuning>,
    /// Training samples.
    pub train_samples: usize,
    /// Validation samples.
    pub val_samples: usize,
    /// Wall time of the training steps and validation (s).
    pub seconds: f64,
    /// Where the run's time went (s).
    pub time_split_s: RunTimes,
    /// Threads of the run's pool.
    pub threads: usize,
}

impl TrainingSummary {
    /// The summary of a run on `dataset` (its directory and seed) with the network `preset`,
    /// from its options, its report, the tuned thresholds and where its time went.
    pub fn of(
        (dataset, dataset_seed, preset): (String, u64, String),
        opts: &TrainOptions,
        report: &TrainReport,
        straight_line_threshold: Option<flashplan_learned::evaluation::ThresholdTuning>,
        time_split_s: RunTimes,
    ) -> TrainingSummary {
        let n = &opts.network;
        TrainingSummary {
            dataset,
            dataset_seed,
            preset,
            epochs: opts.epochs,
            batch: opts.batch,
            learning_rate: opts.learning_rate,
            lr_schedule: opts.lr_schedule,
            seed: opts.seed,
            mlp_hidden: n.mlp_hidden.clone(),
            context_channels: n.context_channels,
            residual_blocks: n.residual_blocks,
            map_channels: n.map_channels.clone(),
            parameters: report.parameters,
            multiply_adds: n.multiply_adds(),
            loss_weights: report.weights,
            collision_loss: report.collision,
            path_targets: n.path_targets,
            hypotheses: n.hypotheses,
            straight_line_candidate: n.straight_line_candidate,
            line_channels: n.line_channels,
            line_samples: n.line_samples,
            detours: n.detours.len(),
            detour_hidden: n.detour_hidden,
            detour_probe: n.detour_probe,
            probe_points: n.probe_points.clone(),
            init: opts.init.as_ref().map(|p| p.display().to_string()),
            best_epoch: report.best_epoch,
            best_val_loss: report.best_val_loss,
            straight_line_threshold,
            train_samples: report.train_samples,
            val_samples: report.val_samples,
            seconds: report.seconds,
            time_split_s,
            threads: rayon::current_num_threads(),
        }
    }
}

/// The network a training run starts from, as its flags size it: a preset with overrides, or
/// (with `--init`) a model's own config, whose sizes must then not be overridden.
#[derive(Debug, Clone, Default)]
pub struct NetworkSizes {
    /// `default` (the shipped model's sizes) or `paper`.
    pub preset: String,
    /// Widths of the shared MLP's hidden layers.
    pub mlp_hidden: Option<Vec<usize>>,
    /// Channels of the context network.
    pub context_channels: Option<usize>,
    /// Residual blocks of the context network.
    pub residual_blocks: Option<usize>,
    /// Output channels of the map network's conv blocks.
    pub map_channels: Option<Vec<usize>>,
    /// How labels are laid on the N points.
    pub path_targets: Option<PathTargets>,
    /// Path hypotheses of the q head.
    pub hypotheses: Option<usize>,
    /// Whether the straight line is a candidate of the choice head.
    pub straight_line_candidate: Option<bool>,
    /// Whether the map input carries the straight-line channels.
    pub line_channels: Option<bool>,
    /// Configurations the line channels sample.
    pub line_samples: Option<usize>,
    /// Rows of the detour library computed on the training split (0: none).
    pub detours: usize,
    /// Width of the detour head's own hidden layer.
    pub detour_hidden: Option<usize>,
    /// Whether the detour head sees each row's probe.
    pub detour_probe: Option<bool>,
    /// The path points the probe tests.
    pub probe_points: Option<Vec<usize>>,
}

impl NetworkSizes {
    /// Whether any size besides the detour head's width and probe is set.
    fn sizes_set(&self) -> bool {
        self.mlp_hidden.is_some()
            || self.context_channels.is_some()
            || self.residual_blocks.is_some()
            || self.map_channels.is_some()
            || self.preset != "default"
            || self.path_targets.is_some()
            || self.hypotheses.is_some()
            || self.straight_line_candidate.is_some()
            || self.line_channels.is_some()
            || self.line_samples.is_some()
            || self.detours > 0
            || self.probe_points.is_some()
    }

    /// The config of the model of `source` (trained for `end_effector` / `limits`, or an
    /// error), with the detour head's width and probe overridden.
    pub fn starting_from(
        &self,
        source: &flashplan_learned::ModelSource,
        end_effector: &str,
        limits: &str,
    ) -> Result<NetworkConfig, NetworkError> {
        if self.sizes_set() {
            return Err(NetworkError::Config("--init takes the network sizes from the model it starts from (all but --detour-hidden and --detour-probe): leave out --preset, --mlp-hidden, --context-channels, --residual-blocks, --map-channels, --targets, --hypotheses, --straight-line-candidate, --line-channels, --line-samples, --detours and --probe-points".into()));
        }
        let (card, _) = source.read()?;
        if card.end_effector != end_effector || card.limits != limits {
            return Err(NetworkError::Config(format!(
                "--init {}: trained for end effector `{}` / limits `{}`, the dataset is for `{end_effector}` / `{limits}`",
                source.describe(),
                card.end_effector,
                card.limits
            )));
        }
        let mut network = card.network;
        network.detour_hidden = self.detour_hidden.unwrap_or(network.detour_hidden);
        network.detour_probe = self.detour_probe.unwrap_or(network.detour_probe);
        network.validate()?;
        Ok(network)
    }

    /// The preset with these sizes, its detour library computed on `train_set`.
    pub fn fresh(&self, robot: &RobotModel, train_set: &[&Sample]) -> Result<NetworkConfig, NetworkError> {
        let mut network = NetworkConfig::preset(&self.preset)?;
        network.path_targets = self.path_targets.unwrap_or(network.path_targets);
        network.hypotheses = self.hypotheses.unwrap_or(network.hypotheses);
        network.straight_line_candidate = self.straight_line_candidate.unwrap_or(network.straight_line_candidate);
        network.line_channels = self.line_channels.unwrap_or(network.line_channels);
        network.line_samples = self.line_samples.unwrap_or(network.line_samples);
        if let Some(widths) = &self.mlp_hidden {
            network.mlp_hidden.clone_from(widths);
        }
        network.context_channels = self.context_channels.unwrap_or(network.context_channels);
        network.residual_blocks = self.residual_blocks.unwrap_or(network.residual_blocks);
        if let Some(channels) = &self.map_channels {
            network.map_channels.clone_from(channels);
        }
        network.validate()?;
        if self.detours > 0 {
            network.detours = crate::detour_library::library(robot, train_set, self.detours)?;
        }
        network.detour_hidden = self.detour_hidden.unwrap_or(network.detour_hidden);
        network.detour_probe = self.detour_probe.unwrap_or(network.detour_probe);
        if let Some(points) = &self.probe_points {
            if !network.detour_probe {
                return Err(NetworkError::Config(
                    "--probe-points sets the detour probe's points: it needs --detour-probe true".into(),
                ));
            }
            network.probe_points.clone_from(points);
        }
        network.validate()?;
        Ok(network)
    }
}
