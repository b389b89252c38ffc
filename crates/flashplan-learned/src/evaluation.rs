//! The network's evaluation (SPEC 4's metrics): feasibility accuracy, and on the feasible
//! queries the validity of the executed prediction, of every candidate, and of references (the
//! straight line, the expert's labels), on a dataset split or on queries labelled by the expert.
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::progress::Progress;
use flashplan_planning::{plan, PlanRequest, Termination};
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile, Scene};
use serde::Serialize;

use crate::planner::FEASIBLE_THRESHOLD;
use crate::{Candidate, CandidatePath, Candidates, LearnedPlanner, NetworkError};

/// One evaluated query.
#[derive(Debug, Clone)]
pub struct EvalCase {
    /// The query's obstacles.
    pub scene: Scene,
    /// Start configuration.
    pub q_init: JointVector,
    /// Goal configuration.
    pub q_goal: JointVector,
    /// The label: does the query have a solution.
    pub feasible: bool,
    /// The expert's path points and times, when the query comes from a dataset.
    pub expert: Option<(Vec<f64>, Vec<JointVector>)>,
}

/// Labels the queries of a file with the dataset's expert (RRT-Connect, alternating trees)
/// within `time_limit` s or 100,000 iterations.
pub fn label_queries(
    robot: &RobotModel,
    file: &QueryFile,
    time_limit: f64,
    progress: &mut dyn Progress,
) -> Result<Vec<EvalCase>, NetworkError> {
    let mut checker = CollisionChecker::new(robot, &Scene::empty(file.floor_z))
        .map_err(|e| NetworkError::Query(format!("collision model: {e}")))?;
    let request = PlanRequest { termination: Termination::either(time_limit, 100_000), seed: 0, simplify: false };
    progress.start("labelling (rrtconnect)", file.queries.len() as u64);
    let mut cases = Vec::new();
    for q in &file.queries {
        let scene = q.scene(file.floor_z);
        checker.set_scene(&scene);
        let r = plan(flashplan_dataset::generate::EXPERT, &checker, &q.q_init, &q.q_goal, &request)
            .map_err(|e| NetworkError::Query(format!("query {}: {e}", q.id)))?;
        cases.push(EvalCase { scene, q_init: q.q_init, q_goal: q.q_goal, feasible: r.success, expert: None });
        progress.advance(1);
    }
    progress.finish();
    Ok(cases)
}

/// The feasibility head's confusion counts (feasible = positive).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Confusion {
    /// Feasible queries predicted feasible.
    pub tp: usize,
    /// Infeasible queries predicted feasible.
    pub fp: usize,
    /// Infeasible queries predicted infeasible.
    pub tn: usize,
    #[serde(rename = "fn")]
    /// Feasible queries predicted infeasible (`fn` in JSON).
    pub fn_: usize,
}

/// The evaluation's report (the JSON `flashplan eval` writes). Rates are over the queries
/// labelled feasible unless named otherwise; `None` (null) where nothing was counted.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The model evaluated, and on what.
    pub model: String,
    /// The queries (a file or a dataset split).
    pub evaluated_on: String,
    /// Queries evaluated.
    pub n: usize,
    /// Of those, labelled feasible.
    pub feasible_labels: usize,
    /// Of those, labelled infeasible.
    pub infeasible_labels: usize,
    /// Feasibility head (score >= 0.5 means feasible) against the labels.
    pub feasibility_accuracy: f64,
    /// Of the predicted feasible, labelled feasible.
    pub precision: Option<f64>,
    /// Of the labelled feasible, predicted feasible.
    pub recall: Option<f64>,
    /// Of the labelled infeasible, predicted infeasible.
    pub infeasible_recall: Option<f64>,
    /// The counts behind the three rates.
    pub confusion: Confusion,
    /// Mean squared error of the path points against the expert's (rad^2; datasets only).
    pub path_point_mse_rad2: Option<f64>,
    /// Distance of the raw (not yet pinned) last point from q_goal, mean and median (rad).
    pub raw_goal_error_rad: f64,
    /// The median of that distance (rad).
    pub raw_goal_error_median_rad: f64,
    /// The executed prediction densely collision-free; and also within the joint limits.
    pub collision_free_rate: Option<f64>,
    /// Collision-free and within the joint limits.
    pub valid_rate: Option<f64>,
    /// Collision-free and within the limits over the queries also predicted feasible.
    pub valid_rate_when_predicted_feasible: Option<f64>,
    /// The straight line q_init -> q_goal valid (the baseline the network must beat).
    pub reference_straight_line_valid_rate: Option<f64>,
    /// Valid where the straight line is blocked.
    pub valid_rate_when_straight_line_blocked: Option<f64>,
    /// Valid where the straight line is free.
    pub valid_rate_when_straight_line_clear: Option<f64>,
    /// The choice head picked the straight line.
    pub straight_line_chosen_rate: Option<f64>,
    /// It picked the straight line where the line is blocked.
    pub straight_line_chosen_when_blocked_rate: Option<f64>,
    /// Some candidate (chosen or alternative) valid: what a verifying planner can reach.
    pub any_candidate_valid_rate: Option<f64>,
    /// The choice picked a detour of the library.
    pub detour_chosen_rate: Option<f64>,
    /// Valid where a detour was picked.
    pub valid_rate_when_detour_chosen: Option<f64>,
    /// The best-scored detour valid where the straight line is blocked.
    pub best_detour_valid_rate_when_straight_line_blocked: Option<f64>,
    /// The expert's own labels executed the same way (datasets only).
    pub reference_expert_labels_valid_rate: Option<f64>,
    /// The straight-line threshold used.
    pub straight_line_threshold: f64,
    /// The detour threshold used.
    pub detour_threshold: f64,
    /// How predictions were executed and checked.
    pub executed_curve: String,
}

/// Whether (s, q) executed on `kind` is densely collision-free and within the joint limits.
pub fn executes_validly(kind: CurveKind, s: &[f64], q: &[JointVector], checker: &CollisionChecker) -> bool {
    ExecutedCurve::from_predicted(kind, s, q).is_ok_and(|curve| curve.verdict(checker) == (true, true))
}

/// Evaluates `planner` (its thresholds as set) on `cases`, its predictions executed on `kind`.
/// Every candidate's verdict is computed, so the planner's candidate set is widened to all.
pub fn evaluate(
    planner: &mut LearnedPlanner,
    robot: &RobotModel,
    cases: &[EvalCase],
    kind: CurveKind,
    (model, evaluated_on): (&str, &str),
    progress: &mut dyn Progress,
) -> Result<Evaluation, NetworkError> {
    if cases.is_empty() {
        return Err(NetworkError::Dataset("nothing to evaluate: the split or query file is empty".into()));
    }
    planner.set_candidates(Candidates::All);
    let mut checker = CollisionChecker::new(robot, &Scene::empty(robot.default_floor_z))
        .map_err(|e| NetworkError::Query(format!("collision model: {e}")))?;
    let mut confusion = Confusion::default();
    let (mut mse_sum, mut mse_n, mut goal_err) = (0.0, 0usize, Vec::new());
    let (mut labelled_feasible, mut free, mut valid, mut free_when_predicted) = (0usize, 0usize, 0usize, 0usize);
    let (mut predicted_and_feasible, mut line_free, mut expert_valid) = (0usize, 0usize, 0usize);
    let (mut blocked, mut valid_when_blocked, mut valid_when_clear) = (0usize, 0usize, 0usize);
    let (mut line_chosen, mut line_chosen_when_blocked, mut any_valid) = (0usize, 0usize, 0usize);
    let (mut detour_chosen, mut detour_valid, mut best_detour_valid_when_blocked) = (0usize, 0usize, 0usize);
    progress.start("evaluating", cases.len() as u64);
    for c in cases {
        checker.set_scene(&c.scene);
        let t = planner.predict(&checker, &c.q_init, &c.q_goal)?;
        let predicted = t.feasibility >= FEASIBLE_THRESHOLD;
        match (predicted, c.feasible) {
            (true, true) => confusion.tp += 1,
            (true, false) => confusion.fp += 1,
            (false, false) => confusion.tn += 1,
            (false, true) => confusion.fn_ += 1,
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
        progress.advance(1);
    }
    progress.finish();
    let n = cases.len();
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    let from_dataset = cases.iter().any(|c| c.expert.is_some());
    goal_err.sort_by(f64::total_cmp);
    let Confusion { tp, fp, tn, fn_ } = confusion;
    Ok(Evaluation {
        model: model.to_string(),
        evaluated_on: evaluated_on.to_string(),
        n,
        feasible_labels: labelled_feasible,
        infeasible_labels: n - labelled_feasible,
        feasibility_accuracy: (tp + tn) as f64 / n as f64,
        precision: ratio(tp, tp + fp),
        recall: ratio(tp, tp + fn_),
        infeasible_recall: ratio(tn, tn + fp),
        confusion,
        path_point_mse_rad2: (mse_n > 0).then(|| mse_sum / mse_n as f64),
        raw_goal_error_rad: goal_err.iter().sum::<f64>() / n as f64,
        raw_goal_error_median_rad: goal_err[n / 2],
        collision_free_rate: ratio(free, labelled_feasible),
        valid_rate: ratio(valid, labelled_feasible),
        valid_rate_when_predicted_feasible: ratio(free_when_predicted, predicted_and_feasible),
        reference_straight_line_valid_rate: ratio(line_free, labelled_feasible),
        valid_rate_when_straight_line_blocked: ratio(valid_when_blocked, blocked),
        valid_rate_when_straight_line_clear: ratio(valid_when_clear, line_free),
        straight_line_chosen_rate: ratio(line_chosen, labelled_feasible),
        straight_line_chosen_when_blocked_rate: ratio(line_chosen_when_blocked, blocked),
        any_candidate_valid_rate: ratio(any_valid, labelled_feasible),
        detour_chosen_rate: ratio(detour_chosen, labelled_feasible),
        valid_rate_when_detour_chosen: ratio(detour_valid, detour_chosen),
        best_detour_valid_rate_when_straight_line_blocked: ratio(best_detour_valid_when_blocked, blocked),
        reference_expert_labels_valid_rate: if from_dataset { ratio(expert_valid, labelled_feasible) } else { None },
        straight_line_threshold: planner.straight_line_threshold(),
        detour_threshold: planner.detour_threshold(),
        executed_curve: format!(
            "{} through the post-processed (s_i, q_i), dense check at the checker's resolution",
            kind.name()
        ),
    })
}

/// Straight-line thresholds [`tune_model_thresholds`] tries.
pub const LINE_THRESHOLDS: [f64; 5] = [0.5, 0.6, 0.7, 0.8, 0.9];

/// Detour thresholds it tries (with a detour library).
pub const DETOUR_THRESHOLDS: [f64; 7] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 0.9];

/// What the threshold search chose and tried (`flashplan tune`'s JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThresholdTuning {
    /// The chosen straight-line threshold.
    pub chosen: f64,
    /// The chosen detour threshold (the model's own without a library).
    pub detour_threshold: f64,
    /// The chosen pair's valid rate on the feasible validation samples.
    #[serde(skip)]
    pub valid_rate: f64,
    /// Every pair tried: (straight-line threshold, detour threshold, valid rate).
    pub valid_rate_by_thresholds: Vec<(f64, f64, f64)>,
}

/// Picks the straight-line threshold (and with a detour library the detour threshold) with the
/// most valid executed predictions on the feasible samples of `val` (the first tried on ties)
/// and writes them into the config.json of the model directory `dir`. None (nothing written)
/// for a model without a straight-line candidate.
pub fn tune_model_thresholds(
    dir: &std::path::Path,
    robot: &RobotModel,
    val: &[&flashplan_dataset::generate::Sample],
    floor_z: f64,
) -> Result<Option<ThresholdTuning>, NetworkError> {
    let source = crate::ModelSource::Dir(dir.to_path_buf());
    let mut planner = LearnedPlanner::new(&source, robot)?;
    let mut card = planner.card().clone();
    if !card.network.straight_line_candidate {
        return Ok(None);
    }
    let detour_thresholds: &[f64] =
        if card.network.detours.is_empty() { &[card.network.detour_threshold] } else { &DETOUR_THRESHOLDS };
    let feasible: Vec<_> = val.iter().filter(|s| s.feasible).collect();
    let query = |e: String| NetworkError::Query(e);
    let mut checker = CollisionChecker::new(robot, &Scene::empty(floor_z)).map_err(|e| query(e.to_string()))?;
    let pairs: Vec<(f64, f64)> =
        LINE_THRESHOLDS.iter().flat_map(|&line| detour_thresholds.iter().map(move |&detour| (line, detour))).collect();
    let mut valid = vec![0usize; pairs.len()];
    for s in &feasible {
        checker.set_scene(&s.scene(floor_z).map_err(|e| query(e.to_string()))?);
        let predictions = planner.predict_with_thresholds(&checker, &s.q_init, &s.q_goal, &pairs)?;
        // Most pairs pick the same candidate: check each distinct one once.
        let mut verdicts: Vec<(Candidate, bool)> = Vec::new();
        for (count, p) in valid.iter_mut().zip(&predictions) {
            let verdict = match verdicts.iter().find(|(c, _)| *c == p.candidate) {
                Some(&(_, v)) => v,
                None => {
                    let v = executes_validly(crate::planner::CANDIDATE_CURVE, &p.s, &p.q, &checker);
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
    let path = dir.join(crate::store::CONFIG_FILE);
    flashplan_scene::io::write_atomic(&path, (text + "\n").as_bytes()).map_err(|e| NetworkError::ModelDir {
        path: dir.display().to_string(),
        problem: format!("cannot write {}: {e}", path.display()),
    })?;
    Ok(Some(ThresholdTuning {
        chosen: best.0,
        detour_threshold: best.1,
        valid_rate: best.2,
        valid_rate_by_thresholds: rates,
    }))
}
