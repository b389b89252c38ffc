//! `flashplan train`: the FlashPlan network's training (the `train` feature: burn).
use crate::error::CliResult;
use std::path::PathBuf;

use clap::Args;
use flashplan_dataset::generate::Split;
use flashplan_dataset::store::read;
use flashplan_learned::{ModelSource, PathTargets};
use flashplan_train::collision_loss::CollisionLoss;
use flashplan_train::loss::LossWeights;
use flashplan_train::train::{
    train, EpochRow, LrSchedule, NetworkSizes, RunTimes, Tensors, TrainOptions, TrainingSummary,
};

use crate::network_cmd::{dataset_robot, plot_feasibility_accuracy, split, tune_thresholds};

#[derive(Args)]
pub struct TrainArgs {
    /// Dataset directory (from `flashplan dataset generate`).
    #[arg(long)]
    data: PathBuf,
    /// Model directory to write: config.json, model.safetensors (best by validation loss),
    /// metrics.csv, fig8_feasibility_accuracy.png, training.json.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 40)]
    epochs: usize,
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Learning-rate schedule over the steps: `constant` or `cosine` (down to 2 % of --lr).
    #[arg(long, default_value = "constant")]
    lr_schedule: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Widths of the shared MLP's hidden layers, comma-separated (e.g. `512,512`); default:
    /// the preset's.
    #[arg(long, value_delimiter = ',')]
    mlp_hidden: Option<Vec<usize>>,
    /// Channels of the context network's stem and residual blocks; default: the preset's.
    #[arg(long)]
    context_channels: Option<usize>,
    /// Residual blocks of the context network; default: the preset's.
    #[arg(long)]
    residual_blocks: Option<usize>,
    /// Output channels of the map network's stride-2 conv blocks, comma-separated (e.g.
    /// `8,16,16,16`); default: the preset's.
    #[arg(long, value_delimiter = ',')]
    map_channels: Option<Vec<usize>>,
    /// Network sizes: `default` (the shipped model) or `paper`.
    #[arg(long, default_value = "default")]
    preset: String,
    /// Weight of an infeasible sample in the feasibility loss (default: sqrt of the
    /// feasible/infeasible ratio of the training split; 1 = the paper's plain BCE).
    #[arg(long)]
    infeasible_weight: Option<f64>,
    /// How labels are laid on the N points: `padded` (as stored) or `subdivided` (points
    /// inserted along the segments); default: the preset's.
    #[arg(long)]
    targets: Option<String>,
    /// Path hypotheses of the q head (winner-takes-all training; 1 = the paper's single path);
    /// default: the preset's.
    #[arg(long)]
    hypotheses: Option<usize>,
    /// Whether the exact straight line is a candidate of the choice head (`true`/`false`);
    /// default: the preset's.
    #[arg(long)]
    straight_line_candidate: Option<bool>,
    /// Whether the map input carries the straight-line channels (where the robot passes along
    /// q_init -> q_goal and where it hits something; `true`/`false`); default: the preset's.
    #[arg(long)]
    line_channels: Option<bool>,
    /// Configurations along the straight line the line channels sample (ends included);
    /// default: the preset's (16).
    #[arg(long)]
    line_samples: Option<usize>,
    /// Weight of the collision term (mean penetration cost of the predicted polyline, m^2, and
    /// joint-limit excess); 0 = the paper's five terms only. 300: the shipped model's.
    #[arg(long, default_value_t = 300.0)]
    collision_weight: f64,
    /// Clearance (m) below which the collision term penalizes a robot sphere.
    #[arg(long, default_value_t = 0.02)]
    collision_margin: f64,
    /// Rows of the detour library (k-means centres of the training split's detours) that the
    /// detour head scores; 0 = no detour head.
    #[arg(long, default_value_t = 0)]
    detours: usize,
    /// Weight of the detour head's ranking term (softmax mass on the valid rows where the
    /// label detours; 0 = per-row BCE only).
    #[arg(long, default_value_t = 1.0)]
    detour_rank_weight: f64,
    /// Width of the detour head's own hidden layer (0 = logits straight from the shared MLP);
    /// default: the preset's (0), or with --init the model's. With --init a different width
    /// starts a new detour head on the model's other weights.
    #[arg(long)]
    detour_hidden: Option<usize>,
    /// Whether the detour head sees each row's probe in the query's scene (1 where one of its
    /// middle path points collides or leaves the limits; needs --detour-hidden > 0); default:
    /// false, or with --init the model's. With --init `true` adds it to a model without it
    /// (zero weights: the model starts as it was).
    #[arg(long)]
    detour_probe: Option<bool>,
    /// The path points the probe tests (1, 2 or 4 increasing interior indices of the N, e.g.
    /// `3,4`); default: the middle four, 2,3,4,5. Fewer points make the probe cheaper.
    #[arg(long, value_delimiter = ',')]
    probe_points: Option<Vec<usize>>,
    /// Start from this model directory's weights and network config (detour library included)
    /// instead of a fresh network: fine-tuning, or going on with a stopped training. The size
    /// flags (--preset, --hypotheses, --detours, ...) must then be left out.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Continue the killed run in --out (every epoch writes its resume state there) with the
    /// same arguments: it ends with the weights an uninterrupted run writes.
    #[arg(long)]
    resume: bool,
}

pub fn run_train(args: TrainArgs) -> CliResult<()> {
    let (samples, meta) = read(&args.data)?;
    let robot = dataset_robot(&meta.end_effector, &meta.limits)?;
    let lr_schedule = LrSchedule::parse(&args.lr_schedule)?;
    let (train_set, val_set) = (split(&samples, Split::Train), split(&samples, Split::Val));
    let sizes = sizes(&args)?;
    let network = match &args.init {
        Some(dir) => sizes.starting_from(&ModelSource::Dir(dir.clone()), &meta.end_effector, &meta.limits)?,
        None => sizes.fresh(&robot, &train_set)?,
    };
    let feasible = train_set.iter().filter(|s| s.feasible).count();
    let infeasible = train_set.len() - feasible;
    let infeasible_class = match args.infeasible_weight {
        Some(w) if w.is_finite() && w > 0.0 => w,
        Some(w) => return Err(format!("--infeasible-weight must be finite and > 0, got {w}").into()),
        None if infeasible > 0 => (feasible as f64 / infeasible as f64).sqrt(),
        None => 1.0,
    };
    if !(args.detour_rank_weight.is_finite() && args.detour_rank_weight >= 0.0) {
        return Err(format!("--detour-rank-weight must be finite and >= 0, got {}", args.detour_rank_weight).into());
    }
    let weights = LossWeights { infeasible_class, detour_rank: args.detour_rank_weight, ..LossWeights::default() };
    eprintln!(
        "training `{}` ({} multiply-adds per query) on {} samples ({feasible} feasible), validating on {}; infeasible weight {infeasible_class:.2}",
        args.preset,
        network.multiply_adds(),
        train_set.len(),
        val_set.len()
    );
    let opts = TrainOptions {
        network,
        epochs: args.epochs,
        batch: args.batch,
        learning_rate: args.lr,
        lr_schedule,
        seed: args.seed,
        weights,
        collision: CollisionLoss {
            weight: args.collision_weight,
            margin: args.collision_margin,
            ..CollisionLoss::default()
        },
        init: args.init.clone(),
        resume: args.resume,
    };
    let setup = std::time::Instant::now();
    let bars = &mut crate::scene_cmd::Bars::default();
    let train_t = Tensors::from_samples_with(&robot, &train_set, &opts.network, meta.floor_z, bars)?;
    let val_t = Tensors::from_samples_with(&robot, &val_set, &opts.network, meta.floor_z, bars)?;
    let setup_seconds = setup.elapsed().as_secs_f64();
    let report = train(&robot, &train_t, &val_t, &opts, &args.out, bars, |row: &EpochRow| {
        eprintln!(
            "epoch {:>3}: train loss {:.4} acc {:.3} | val loss {:.4} acc {:.3} | {:.1} s",
            row.epoch, row.train.loss, row.train.accuracy, row.val.loss, row.val.accuracy, row.seconds
        );
    })?;
    let tuning = std::time::Instant::now();
    let tuned = tune_thresholds(&args.out, &robot, &val_set, meta.floor_z)?;
    let tuning_seconds = tuning.elapsed().as_secs_f64();
    let rows: Vec<(f64, f64, f64)> =
        report.epochs.iter().map(|r| (r.epoch as f64, r.train.accuracy, r.val.accuracy)).collect();
    plot_feasibility_accuracy(&args.out.join("fig8_feasibility_accuracy.png"), &rows)?;
    let times = RunTimes { setup: setup_seconds, steps: report.time_split, threshold_tuning: tuning_seconds };
    let data = (args.data.display().to_string(), meta.seed, args.preset.clone());
    let summary = TrainingSummary::of(data, &opts, &report, tuned, times);
    let text = serde_json::to_string_pretty(&summary).expect("json") + "\n";
    crate::plan_cmd::write_file(&args.out.join("training.json"), &text)?;
    eprintln!(
        "best epoch {} (val loss {:.4}); {} parameters; {:.0} s -> {}",
        report.best_epoch,
        report.best_val_loss,
        report.parameters,
        report.seconds,
        args.out.display()
    );
    Ok(())
}

/// The flags that size the network (None: the preset's, or with --init the model's).
fn sizes(args: &TrainArgs) -> CliResult<NetworkSizes> {
    Ok(NetworkSizes {
        preset: args.preset.clone(),
        mlp_hidden: args.mlp_hidden.clone(),
        context_channels: args.context_channels,
        residual_blocks: args.residual_blocks,
        map_channels: args.map_channels.clone(),
        path_targets: args.targets.as_deref().map(PathTargets::parse).transpose()?,
        hypotheses: args.hypotheses,
        straight_line_candidate: args.straight_line_candidate,
        line_channels: args.line_channels,
        line_samples: args.line_samples,
        detours: args.detours,
        detour_hidden: args.detour_hidden,
        detour_probe: args.detour_probe,
        probe_points: args.probe_points.clone(),
    })
}
