//! `flashplan tune` and `flashplan eval`: the FlashPlan network's thresholds and evaluation.
use std::path::{Path, PathBuf};

use clap::Args;
use flashplan_dataset::generate::Sample;
use flashplan_dataset::store::read;
use flashplan_learned::planner::{CANDIDATE_CURVE, EXECUTED_CURVE, FEASIBLE_THRESHOLD};
use flashplan_learned::{Candidate, CandidatePath, LearnedPlanner, ModelSource};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::{plan, PlanRequest, Termination};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile, Scene};
use serde_json::json;

use crate::plot::{line_panels, Panel};
use crate::scene_cmd::progress_bar;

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
pub fn run_tune(args: TuneArgs) -> Result<(), String> {
    let (samples, meta) = read(&args.data).map_err(|e| e.to_string())?;
    let robot = dataset_robot(&meta.end_effector, &meta.limits)?;
    let tuned = tune_thresholds(&args.model, &robot, &split(&samples, 1), meta.floor_z)?;
    println!("{}", serde_json::to_string_pretty(&tuned).expect("json"));
    Ok(())
}

/// Thresholds tried for the straight-line candidate.
const LINE_THRESHOLDS: [f64; 5] = [0.5, 0.6, 0.7, 0.8, 0.9];

/// Thresholds tried for the best detour (with a detour library).
const DETOUR_THRESHOLDS: [f64; 7] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 0.9];

/// Picks the straight-line threshold (and with a detour library the detour threshold) with the
/// most valid executed predictions on the feasible validation samples (the first tried on
/// ties) and writes them into the model's config.json. Returns the pairs tried with their
/// valid rates, the chosen first; nothing with a model that has no straight-line candidate.
pub fn tune_thresholds(
    dir: &Path,
    robot: &RobotModel,
    val: &[&Sample],
    floor_z: f64,
) -> Result<serde_json::Value, String> {
    let source = ModelSource::Dir(dir.to_path_buf());
    let mut planner = LearnedPlanner::new(&source, robot).map_err(|e| e.to_string())?;
    let mut card = planner.card().clone();
    if !card.network.straight_line_candidate {
        return Ok(serde_json::Value::Null);
    }
    let detour_thresholds: &[f64] =
        if card.network.detours.is_empty() { &[card.network.detour_threshold] } else { &DETOUR_THRESHOLDS };
    let feasible: Vec<&&Sample> = val.iter().filter(|s| s.feasible).collect();
    let mut checker = CollisionChecker::new(robot, &Scene::empty(floor_z)).map_err(|e| e.to_string())?;
    let pairs: Vec<(f64, f64)> =
        LINE_THRESHOLDS.iter().flat_map(|&line| detour_thresholds.iter().map(move |&detour| (line, detour))).collect();
    let mut valid = vec![0usize; pairs.len()];
    for s in &feasible {
        checker.set_scene(&Scene::new(s.boxes.clone(), floor_z).map_err(|e| e.to_string())?);
        let predictions =
            planner.predict_with_thresholds(&checker, &s.q_init, &s.q_goal, &pairs).map_err(|e| e.to_string())?;
        // Most pairs pick the same candidate: check each distinct one once.
        let mut verdicts: Vec<(Candidate, bool)> = Vec::new();
        for (count, p) in valid.iter_mut().zip(&predictions) {
            let verdict = match verdicts.iter().find(|(c, _)| *c == p.candidate) {
                Some(&(_, v)) => v,
                None => {
                    let v = executes_validly(CANDIDATE_CURVE, &p.s, &p.q, &checker);
                    verdicts.push((p.candidate, v));
                    v
                }
            };
            *count += verdict as usize;
        }
    }
    let rates: Vec<(f64, f64, f64)> = pairs
        .iter()
        .zip(&valid)
        .map(|(&(line, detour), &v)| (line, detour, v as f64 / feasible.len().max(1) as f64))
        .collect();
    let best = rates.iter().copied().fold(rates[0], |b, r| if r.2 > b.2 { r } else { b });
    card.network.straight_line_threshold = best.0;
    card.network.detour_threshold = best.1;
    let text = serde_json::to_string_pretty(&card).expect("card serializes");
    std::fs::write(dir.join(flashplan_learned::store::CONFIG_FILE), text + "\n")
        .map_err(|e| format!("cannot write {}: {e}", dir.display()))?;
    eprintln!(
        "straight-line threshold {}, detour threshold {} (valid rate on the validation split {:.3}; tried {rates:?})",
        best.0, best.1, best.2
    );
    Ok(json!({"chosen": best.0, "detour_threshold": best.1, "valid_rate_by_thresholds": rates}))
}

/// Whether (s, q) executed on `kind` is densely collision-free and within the joint limits.
fn executes_validly(kind: CurveKind, s: &[f64], q: &[JointVector], checker: &CollisionChecker) -> bool {
    ExecutedCurve::from_predicted(kind, s, q).is_ok_and(|curve| curve.verdict(checker) == (true, true))
}

/// The robot a dataset or model was made for, from its end-effector and limit names.
pub fn dataset_robot(end_effector: &str, limits: &str) -> Result<RobotModel, String> {
    let ee: EndEffector = end_effector.parse()?;
    let lp: LimitProfile = limits.parse()?;
    RobotModel::panda(ee, lp).map_err(|e| e.to_string())
}

pub fn split(samples: &[Sample], which: u8) -> Vec<&Sample> {
    samples.iter().filter(|s| s.split == which).collect()
}

/// (epoch, train accuracy, validation accuracy) rows of a metrics.csv.
pub fn parse_metrics(csv: &str) -> Result<Vec<(f64, f64, f64)>, String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("no `{name}` column"));
    let (e, tr, va) = (col("epoch")?, col("train_accuracy")?, col("val_accuracy")?);
    lines
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |k: usize| -> Result<f64, String> {
                f.get(k).and_then(|v| v.trim().parse().ok()).ok_or(format!("line {}: bad number", i + 2))
            };
            Ok((num(e)?, num(tr)?, num(va)?))
        })
        .collect()
}

/// Fig. 8: training and validation accuracy of the feasibility head per epoch.
pub fn plot_feasibility_accuracy(path: &Path, rows: &[(f64, f64, f64)]) -> Result<(), String> {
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

/// One evaluated query.
struct Case {
    scene: Scene,
    q_init: JointVector,
    q_goal: JointVector,
    feasible: bool,
    /// The expert's path points and times (dataset mode).
    expert: Option<(Vec<f64>, Vec<JointVector>)>,
}

pub fn run_eval(args: EvalArgs) -> Result<(), String> {
    let source = ModelSource::from_option(args.model.as_deref());
    let (cases, robot, label) = match (&args.data, &args.queries) {
        (Some(dir), None) => {
            let which = match args.split.as_str() {
                "train" => 0,
                "val" => 1,
                "test" => 2,
                other => return Err(format!("--split `{other}`: expected train, val or test")),
            };
            let (samples, meta) = read(dir).map_err(|e| e.to_string())?;
            let robot = dataset_robot(&meta.end_effector, &meta.limits)?;
            let cases: Vec<Case> = samples
                .iter()
                .filter(|s| s.split == which)
                .map(|s| {
                    Ok(Case {
                        scene: Scene::new(s.boxes.clone(), meta.floor_z).map_err(|e| e.to_string())?,
                        q_init: s.q_init,
                        q_goal: s.q_goal,
                        feasible: s.feasible,
                        expert: Some((s.s.iter().map(|&v| v as f64).collect(), s.q.to_vec())),
                    })
                })
                .collect::<Result<_, String>>()?;
            (cases, robot, format!("dataset {} split {}", dir.display(), args.split))
        }
        (None, Some(file)) => {
            let robot = args.robot.load()?;
            let qf = QueryFile::from_path(file).map_err(|e| e.to_string())?;
            let mut checker = CollisionChecker::new(&robot, &Scene::empty(qf.floor_z)).map_err(|e| e.to_string())?;
            let bar = progress_bar(qf.queries.len() as u64, "labelling (rrtconnect)");
            let req = PlanRequest {
                termination: Termination::either(args.label_time_limit, 100_000),
                seed: 0,
                simplify: false,
            };
            let mut cases = Vec::new();
            for q in &qf.queries {
                let scene = q.scene(qf.floor_z);
                checker.set_scene(&scene);
                let r = plan(flashplan_dataset::generate::EXPERT, &checker, &q.q_init, &q.q_goal, &req)
                    .map_err(|e| e.to_string())?;
                cases.push(Case { scene, q_init: q.q_init, q_goal: q.q_goal, feasible: r.success, expert: None });
                bar.inc(1);
            }
            bar.finish_and_clear();
            let label = format!(
                "queries {} labelled by RRT-Connect ({} s or 100,000 iterations)",
                file.display(),
                args.label_time_limit
            );
            (cases, robot, label)
        }
        _ => return Err("give --data DIR (with --split) or --queries FILE".into()),
    };
    if cases.is_empty() {
        return Err("nothing to evaluate: the split or query file is empty".into());
    }
    let kind = args.curve.as_deref().map_or(Ok(EXECUTED_CURVE), CurveKind::parse)?;
    let mut planner = LearnedPlanner::new(&source, &robot).map_err(|e| e.to_string())?;
    // The alternatives' verdicts are reported too ("some candidate valid").
    planner.set_candidates(flashplan_learned::Candidates::All);
    if let Some(t) = args.detour_threshold {
        planner.set_detour_threshold(t).map_err(|e| e.to_string())?;
    }
    if let Some(t) = args.straight_line_threshold {
        planner.set_straight_line_threshold(t).map_err(|e| e.to_string())?;
    }
    let mut checker = CollisionChecker::new(&robot, &Scene::empty(robot.default_floor_z)).map_err(|e| e.to_string())?;
    let (mut tp, mut fp, mut tn, mut fneg) = (0usize, 0usize, 0usize, 0usize);
    let (mut mse_sum, mut mse_n, mut goal_err) = (0.0, 0usize, Vec::new());
    let (mut labelled_feasible, mut free, mut valid, mut free_when_predicted) = (0usize, 0usize, 0usize, 0usize);
    let (mut predicted_and_feasible, mut line_free, mut expert_valid) = (0usize, 0usize, 0usize);
    let (mut blocked, mut valid_when_blocked, mut valid_when_clear) = (0usize, 0usize, 0usize);
    let (mut line_chosen, mut line_chosen_when_blocked, mut any_valid) = (0usize, 0usize, 0usize);
    let (mut detour_chosen, mut detour_valid, mut best_detour_valid_when_blocked) = (0usize, 0usize, 0usize);
    let bar = progress_bar(cases.len() as u64, "evaluating");
    for c in &cases {
        checker.set_scene(&c.scene);
        let t = planner.predict(&checker, &c.q_init, &c.q_goal).map_err(|e| e.to_string())?;
        let predicted = t.feasibility >= FEASIBLE_THRESHOLD;
        match (predicted, c.feasible) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fneg += 1,
        }
        goal_err.push(t.raw_goal_error);
        if let Some((_, expert)) = &c.expert {
            for (a, b) in t.q.iter().zip(expert) {
                mse_sum += a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
                mse_n += a.len();
            }
        }
        if c.feasible {
            labelled_feasible += 1;
            let (is_free, within) = ExecutedCurve::from_predicted(kind, &t.s, &t.q)
                .map(|curve| curve.verdict(&checker))
                .unwrap_or((false, false));
            free += is_free as usize;
            valid += (is_free && within) as usize;
            // What a verifying planner can reach by checking every candidate.
            any_valid += (is_free && within
                || t.alternatives.iter().any(|a| executes_validly(kind, &a.s, &a.q, &checker)))
                as usize;
            let chose_line = t.candidate == Candidate::StraightLine;
            line_chosen += chose_line as usize;
            if matches!(t.candidate, Candidate::Detour(_)) {
                detour_chosen += 1;
                detour_valid += (is_free && within) as usize;
            }
            // References on the same queries: the straight line, and the expert's own labels
            // executed the same way (the best an imitation of them can do).
            let line = ExecutedCurve::new(CurveKind::Spline, &[0.0, 1.0], &[c.q_init, c.q_goal]);
            let line_ok = line.map(|l| l.verdict(&checker) == (true, true)).unwrap_or(false);
            line_free += line_ok as usize;
            if line_ok {
                valid_when_clear += (is_free && within) as usize;
            } else {
                blocked += 1;
                valid_when_blocked += (is_free && within) as usize;
                // The detour head alone: is its best-scored row a valid plan here?
                let chosen = CandidatePath { candidate: t.candidate, s: t.s.clone(), q: t.q.clone() };
                let best_detour = std::iter::once(&chosen)
                    .chain(&t.alternatives)
                    .find(|c| matches!(c.candidate, Candidate::Detour(_)));
                best_detour_valid_when_blocked +=
                    best_detour.is_some_and(|c| executes_validly(kind, &c.s, &c.q, &checker)) as usize;
                line_chosen_when_blocked += chose_line as usize;
            }
            if let Some((s, q)) = &c.expert {
                expert_valid += executes_validly(kind, s, q, &checker) as usize;
            }
            if predicted {
                predicted_and_feasible += 1;
                free_when_predicted += (is_free && within) as usize;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let n = cases.len();
    let ratio = |a: usize, b: usize| if b == 0 { serde_json::Value::Null } else { json!(a as f64 / b as f64) };
    goal_err.sort_by(f64::total_cmp);
    let summary = json!({
        "model": source.describe(), "evaluated_on": label, "n": n,
        "feasible_labels": labelled_feasible, "infeasible_labels": n - labelled_feasible,
        "feasibility_accuracy": (tp + tn) as f64 / n as f64,
        "precision": ratio(tp, tp + fp), "recall": ratio(tp, tp + fneg),
        "infeasible_recall": ratio(tn, tn + fp),
        "confusion": {"tp": tp, "fp": fp, "tn": tn, "fn": fneg},
        "path_point_mse_rad2": if mse_n > 0 { json!(mse_sum / mse_n as f64) } else { serde_json::Value::Null },
        "raw_goal_error_rad": goal_err.iter().sum::<f64>() / n as f64,
        "raw_goal_error_median_rad": goal_err[n / 2],
        "collision_free_rate": ratio(free, labelled_feasible),
        "valid_rate": ratio(valid, labelled_feasible),
        "valid_rate_when_predicted_feasible": ratio(free_when_predicted, predicted_and_feasible),
        "reference_straight_line_valid_rate": ratio(line_free, labelled_feasible),
        "valid_rate_when_straight_line_blocked": ratio(valid_when_blocked, blocked),
        "valid_rate_when_straight_line_clear": ratio(valid_when_clear, line_free),
        "straight_line_chosen_rate": ratio(line_chosen, labelled_feasible),
        "straight_line_chosen_when_blocked_rate": ratio(line_chosen_when_blocked, blocked),
        "any_candidate_valid_rate": ratio(any_valid, labelled_feasible),
        "detour_chosen_rate": ratio(detour_chosen, labelled_feasible),
        "valid_rate_when_detour_chosen": ratio(detour_valid, detour_chosen),
        "best_detour_valid_rate_when_straight_line_blocked": ratio(best_detour_valid_when_blocked, blocked),
        "reference_expert_labels_valid_rate": if args.data.is_some() { ratio(expert_valid, labelled_feasible) } else { serde_json::Value::Null },
        "straight_line_threshold": args.straight_line_threshold.unwrap_or(planner.card().network.straight_line_threshold),
        "detour_threshold": args.detour_threshold.unwrap_or(planner.card().network.detour_threshold),
        "executed_curve": format!("{} through the post-processed (s_i, q_i), dense check at the checker's resolution", kind.name()),
    });
    crate::write_output(&args.out, &serde_json::to_string_pretty(&summary).expect("json"))?;
    let pct = |v: &serde_json::Value| v.as_f64().map_or("n/a".to_string(), |x| format!("{:.1} %", 100.0 * x));
    eprintln!(
        "{n} queries ({label}): feasibility accuracy {}, precision {}, recall {}, infeasible recall {}; on the {labelled_feasible} feasible: collision-free {}, valid (and within limits) {} (straight line {}, expert labels {}; {} where the straight line is blocked, {} where it is clear; some candidate valid {}); raw goal error mean {:.4} rad",
        pct(&summary["feasibility_accuracy"]),
        pct(&summary["precision"]),
        pct(&summary["recall"]),
        pct(&summary["infeasible_recall"]),
        pct(&summary["collision_free_rate"]),
        pct(&summary["valid_rate"]),
        pct(&summary["reference_straight_line_valid_rate"]),
        pct(&summary["reference_expert_labels_valid_rate"]),
        pct(&summary["valid_rate_when_straight_line_blocked"]),
        pct(&summary["valid_rate_when_straight_line_clear"]),
        pct(&summary["any_candidate_valid_rate"]),
        summary["raw_goal_error_rad"].as_f64().unwrap_or(f64::NAN)
    );
    Ok(())
}
