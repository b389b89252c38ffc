//! `flashplan tune` and `flashplan eval`: the FlashPlan network's thresholds and evaluation.
use crate::error::{CliError, CliResult};
use std::path::{Path, PathBuf};

use clap::Args;
use flashplan_dataset::generate::{Sample, Split};
use flashplan_dataset::store::read;
use flashplan_learned::evaluation::{evaluate, label_queries, tune_model_thresholds, EvalCase, ThresholdTuning};
use flashplan_learned::planner::EXECUTED_CURVE;
use flashplan_learned::{LearnedPlanner, ModelSource};
use flashplan_planning::path::CurveKind;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::QueryFile;

use crate::plot::{line_panels, Panel};
use crate::scene_cmd::Bars;

#[derive(Args)]
pub struct TuneArgs {
    /// Model directory whose config.json gets the tuned thresholds.
    #[arg(long)]
    model: PathBuf,
    /// Dataset directory: its validation split is used.
    #[arg(long)]
    data: PathBuf,
}

/// `flashplan tune`: the threshold search of `train`, for a model directory (e.g. a training
/// stopped early, whose best checkpoint is kept).
pub fn run_tune(args: TuneArgs) -> CliResult<()> {
    let (samples, meta) = read(&args.data)?;
    let robot = dataset_robot(&meta.end_effector, &meta.limits)?;
    let tuned = tune_thresholds(&args.model, &robot, &split(&samples, Split::Val), meta.floor_z)?;
    println!("{}", serde_json::to_string_pretty(&tuned).expect("json"));
    Ok(())
}

/// The thresholds tuned on `val` written into the model directory `dir`'s config.json, and
/// what was tried (JSON null for a model without a straight-line candidate).
pub fn tune_thresholds(
    dir: &Path,
    robot: &RobotModel,
    val: &[&Sample],
    floor_z: f64,
) -> CliResult<Option<ThresholdTuning>> {
    let tuned = tune_model_thresholds(dir, robot, val, floor_z)?;
    if let Some(t) = &tuned {
        eprintln!(
            "straight-line threshold {}, detour threshold {} (valid rate on the validation split {:.3}; tried {:?})",
            t.chosen, t.detour_threshold, t.valid_rate, t.valid_rate_by_thresholds
        );
    }
    Ok(tuned)
}

/// The robot a dataset or model was made for, from its end-effector and limit names.
pub fn dataset_robot(end_effector: &str, limits: &str) -> CliResult<RobotModel> {
    let ee: EndEffector = end_effector.parse()?;
    let lp: LimitProfile = limits.parse()?;
    Ok(RobotModel::panda(ee, lp)?)
}

pub fn split(samples: &[Sample], which: Split) -> Vec<&Sample> {
    samples.iter().filter(|s| s.split == which).collect()
}

/// (epoch, train accuracy, validation accuracy) rows of a metrics.csv.
pub fn parse_metrics(csv: &str) -> CliResult<Vec<(f64, f64, f64)>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("no `{name}` column"));
    let (e, tr, va) = (col("epoch")?, col("train_accuracy")?, col("val_accuracy")?);
    lines
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |k: usize| -> CliResult<f64> {
                f.get(k)
                    .and_then(|v| v.trim().parse().ok())
                    .ok_or_else(|| CliError::from(format!("line {}: bad number", i + 2)))
            };
            Ok((num(e)?, num(tr)?, num(va)?))
        })
        .collect()
}

/// Fig. 8: training and validation accuracy of the feasibility head per epoch.
pub fn plot_feasibility_accuracy(path: &Path, rows: &[(f64, f64, f64)]) -> CliResult<()> {
    let series = |f: fn(&(f64, f64, f64)) -> f64| rows.iter().map(|r| (r.0, 100.0 * f(r))).collect::<Vec<_>>();
    line_panels(
        path,
        &[Panel {
            title: "Fig. 8: feasibility head accuracy",
            x_label: "epoch",
            y_label: "accuracy (%)",
            series: vec![("train".into(), series(|r| r.1)), ("validation".into(), series(|r| r.2))],
            markers: Vec::new(),
        }],
    )
}

#[derive(Args)]
pub struct EvalArgs {
    /// Model directory (default: the embedded default model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Dataset directory to evaluate on (with --split).
    #[arg(long, conflicts_with = "queries")]
    data: Option<PathBuf>,
    /// train, val or test.
    #[arg(long, default_value = "test")]
    split: String,
    /// A query file instead: each query is labelled by the dataset's expert (RRT-Connect
    /// alternating its trees) with --label-time-limit.
    #[arg(long)]
    queries: Option<PathBuf>,
    /// Budget of the RRT-Connect labels for --queries (s; 100,000 iterations at most).
    #[arg(long, default_value_t = 1.0)]
    label_time_limit: f64,
    /// JSON summary file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Executed curve the predictions are checked on: spline (clamped cubic through
    /// (s_i, q_i), what `--planner flashplan` executes) or polyline (rest-to-rest through the
    /// points, what training checks).
    #[arg(long, value_parser = CurveKind::NAMES)]
    curve: Option<String>,
    /// Probability of the choice head from which the straight line is executed (default: the
    /// model's `straight_line_threshold`); for tuning it on the validation split.
    #[arg(long)]
    straight_line_threshold: Option<f64>,
    /// Score from which the best detour is executed instead of a hypothesis (default: the
    /// model's `detour_threshold`; only with a detour library).
    #[arg(long)]
    detour_threshold: Option<f64>,
    #[command(flatten)]
    robot: crate::RobotArgs,
}

pub fn run_eval(args: EvalArgs) -> CliResult<()> {
    let source = ModelSource::from_option(args.model.as_deref());
    let mut bars = Bars::default();
    let (cases, robot, label) = match (&args.data, &args.queries) {
        (Some(dir), None) => {
            let which = Split::parse(&args.split)
                .map_err(|_| format!("--split `{}`: expected train, val or test", args.split))?;
            let (samples, meta) = read(dir)?;
            let robot = dataset_robot(&meta.end_effector, &meta.limits)?;
            let cases: Vec<EvalCase> = samples
                .iter()
                .filter(|s| s.split == which)
                .map(|s| {
                    Ok(EvalCase {
                        scene: s.scene(meta.floor_z)?,
                        q_init: s.q_init,
                        q_goal: s.q_goal,
                        feasible: s.feasible,
                        expert: Some((s.s.iter().map(|&v| v as f64).collect(), s.q.to_vec())),
                    })
                })
                .collect::<CliResult<_>>()?;
            (cases, robot, format!("dataset {} split {}", dir.display(), args.split))
        }
        (None, Some(file)) => {
            let robot = args.robot.load()?;
            let qf = QueryFile::from_path(file)?;
            let cases = label_queries(&robot, &qf, args.label_time_limit, &mut bars)?;
            let label = format!(
                "queries {} labelled by RRT-Connect ({} s or 100,000 iterations)",
                file.display(),
                args.label_time_limit
            );
            (cases, robot, label)
        }
        _ => return Err("give --data DIR (with --split) or --queries FILE".into()),
    };
    let kind = args.curve.as_deref().map_or(Ok(EXECUTED_CURVE), CurveKind::parse)?;
    let mut planner = LearnedPlanner::new(&source, &robot)?;
    if let Some(t) = args.detour_threshold {
        planner.set_detour_threshold(t)?;
    }
    if let Some(t) = args.straight_line_threshold {
        planner.set_straight_line_threshold(t)?;
    }
    let e = evaluate(&mut planner, &robot, &cases, kind, (&source.describe(), &label), &mut bars)?;
    crate::write_output(&args.out, &serde_json::to_string_pretty(&e).expect("json"))?;
    let pct = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{:.1} %", 100.0 * x));
    eprintln!(
        "{} queries ({label}): feasibility accuracy {}, precision {}, recall {}, infeasible recall {}; on the {} feasible: collision-free {}, valid (and within limits) {} (straight line {}, expert labels {}; {} where the straight line is blocked, {} where it is clear; some candidate valid {}); raw goal error mean {:.4} rad",
        e.n,
        pct(Some(e.feasibility_accuracy)),
        pct(e.precision),
        pct(e.recall),
        pct(e.infeasible_recall),
        e.feasible_labels,
        pct(e.collision_free_rate),
        pct(e.valid_rate),
        pct(e.reference_straight_line_valid_rate),
        pct(e.reference_expert_labels_valid_rate),
        pct(e.valid_rate_when_straight_line_blocked),
        pct(e.valid_rate_when_straight_line_clear),
        pct(e.any_candidate_valid_rate),
        e.raw_goal_error_rad
    );
    Ok(())
}
