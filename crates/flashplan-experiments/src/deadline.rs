//! Two planners against one deadline on the same queries, in rounds with the same seeds (only
//! the timing differs between rounds): what `flashplan bench verified` runs, verified
//! FlashPlan against RRT-Connect. Every returned plan is checked densely on its executed curve.
use std::collections::BTreeMap;

use flashplan_planning::progress::Progress;
use flashplan_planning::{PlanError, PlanRequest, PlanStatus, QueryPlanner, Stage, Termination};
use flashplan_robot::RobotModel;
use flashplan_scene::collision::CollisionError;
use flashplan_scene::{CollisionChecker, QueryFile};
use serde::Serialize;

pub use flashplan_planning::results::Distribution;

/// One round of one planner.
#[derive(Debug, Clone, Serialize)]
pub struct RoundSummary {
    /// Queries solved within the deadline.
    pub solved_within_deadline: usize,
    /// Plans returned that fail the dense check (must be 0).
    pub invalid_plans_returned: usize,
    /// Answer times over the queries with a valid start and goal.
    pub answer_latency: Distribution,
}

/// One planner over all rounds; the unqualified fields are the first round's.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerRun {
    /// The planner's name.
    pub planner: String,
    /// Queries solved (first round).
    pub solved: usize,
    /// Solved over the queries with a valid start and goal.
    pub success_rate: f64,
    /// Solved within the deadline (first round).
    pub solved_within_deadline: usize,
    /// Plans returned that fail the dense check (first round; must be 0).
    pub invalid_plans_returned: usize,
    /// Over the queries with a valid start and goal (a failure counts at its time).
    pub answer_latency: Distribution,
    /// Over the solved queries.
    pub answer_latency_solved: Distribution,
    /// Every round's summary.
    pub rounds: Vec<RoundSummary>,
    /// Solved within the deadline, summed over the rounds.
    pub solved_within_deadline_all_rounds: usize,
    /// Invalid plans returned, summed over the rounds.
    pub invalid_plans_returned_all_rounds: usize,
    /// Each query's fastest answer over the rounds: the planner's own cost without the
    /// machine's preemptions.
    pub answer_latency_best_of_rounds: Distribution,
}

/// A query one planner solved within the deadline and the other did not, in the same round.
#[derive(Debug, Clone, Serialize)]
pub struct OneOnly {
    /// The round.
    pub round: usize,
    /// The query.
    pub id: u64,
    /// The first planner's answer time (us).
    pub first_us: f64,
    /// The second planner's (us).
    pub second_us: f64,
    /// The first planner's feasibility score, when it has one.
    pub feasibility: Option<f64>,
}

/// A stage's times over the first round's answers where it ran.
#[derive(Debug, Clone, Serialize)]
pub struct StageLatency {
    #[serde(flatten)]
    /// The stage's times (us).
    pub latency: Distribution,
    /// Answers in which the stage ran.
    pub answers: usize,
}

/// The network stage and its check on the answers it solved (first planner, first round).
#[derive(Debug, Clone, Serialize)]
pub struct NetworkSolved {
    /// Answers the network stage solved.
    pub answers: usize,
    /// The network stage's times (us).
    pub network_us: Distribution,
    /// The dense check's times (us).
    pub network_check_us: Distribution,
    /// Median check time over median network time.
    pub check_over_network_median: f64,
}

/// One answer (answers.csv).
#[derive(Debug, Clone)]
pub struct Answer {
    /// The round.
    pub round: usize,
    /// The query.
    pub id: u64,
    /// The planner.
    pub planner: String,
    /// A plan was returned.
    pub success: bool,
    /// How the call ended.
    pub status: PlanStatus,
    /// The stage that answered.
    pub stage: Option<Stage>,
    /// Answer time (us).
    pub answer_us: f64,
    /// The returned plan passes the dense check.
    pub plan_valid: bool,
    /// The feasibility score, for a learned planner.
    pub feasibility: Option<f64>,
    /// Each stage's time (us).
    pub stage_us: Vec<(Stage, f64)>,
}

/// The run's report (summary.json).
#[derive(Debug, Clone, Serialize)]
pub struct DeadlineBench {
    /// Queries in the file.
    pub queries: usize,
    /// Queries with a valid start and goal.
    pub answerable: usize,
    /// Rounds over the queries.
    pub rounds: usize,
    /// The deadline (s).
    pub deadline_s: f64,
    /// Per planner, its summary.
    pub planners: Vec<PlannerRun>,
    /// The first planner's answering stage, share of the queries (first round). The JSON
    /// names say "verified": the first planner of `flashplan bench verified`.
    #[serde(rename = "verified_stage_share")]
    pub stage_share: BTreeMap<String, f64>,
    #[serde(rename = "verified_stage_latency")]
    /// The first planner's stage times.
    pub stage_latency: BTreeMap<String, StageLatency>,
    #[serde(rename = "verified_network_solved")]
    /// The first planner's network stage where it answered.
    pub network_solved: NetworkSolved,
    /// By planner name, what it alone solved in time.
    pub solved_by_one_only: BTreeMap<String, Vec<OneOnly>>,
    #[serde(skip)]
    /// Every answer (answers.csv).
    pub answers: Vec<Answer>,
    /// The first round's answer times per planner (for plots).
    #[serde(skip)]
    pub first_round_times: [Vec<f64>; 2],
}

/// What the benchmark needs besides the planners.
#[derive(Debug, Clone, Copy)]
pub struct DeadlineOptions {
    /// The deadline (s).
    pub deadline_s: f64,
    /// Rounds over the queries.
    pub rounds: usize,
    /// Query k is planned with seed `seed + k` in every round.
    pub seed: u64,
}

#[derive(Default)]
struct Tally {
    times: Vec<f64>,
    solved_times: Vec<f64>,
    solved: usize,
    in_time: usize,
    invalid: usize,
}

/// Runs both planners on every query of `file`, `options.rounds` times.
pub fn run_deadline_bench(
    robot: &RobotModel,
    file: &QueryFile,
    planners: &mut [Box<dyn QueryPlanner>; 2],
    options: &DeadlineOptions,
    progress: &mut dyn Progress,
) -> Result<DeadlineBench, PlanError> {
    let collision = |e: CollisionError| PlanError::InvalidInput(format!("collision model: {e}"));
    let mut checker = CollisionChecker::for_file(robot, file).map_err(collision)?;
    let n = file.queries.len();
    let names = [planners[0].name().to_string(), planners[1].name().to_string()];
    let mut rounds: Vec<[Tally; 2]> = Vec::new();
    let mut best: [Vec<f64>; 2] = [vec![f64::INFINITY; n], vec![f64::INFINITY; n]];
    let mut answerable = 0usize;
    // Both planners check their clocks between steps, so both can overshoot by a step: a plan
    // handed over after the deadline missed it.
    let deadline_us = options.deadline_s * 1e6;
    let mut stages: BTreeMap<String, usize> = BTreeMap::new();
    let mut stage_times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut network_solved: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut one_only: [Vec<OneOnly>; 2] = [Vec::new(), Vec::new()];
    let mut answers = Vec::new();
    progress.start("verified vs rrtconnect", (n * options.rounds) as u64);
    for round in 0..options.rounds {
        let mut tally: [Tally; 2] = Default::default();
        for (k, q) in file.queries.iter().enumerate() {
            checker.set_scene(&q.scene(file.floor_z));
            let valid_ends = checker.is_valid(&q.q_init) && checker.is_valid(&q.q_goal);
            answerable += (round == 0 && valid_ends) as usize;
            let mut in_time_at: [(bool, f64); 2] = [(false, 0.0); 2];
            let mut score = None;
            // The planner that goes first on a query pays the first touch of the memory a
            // larger search than any before needs (~7 % of a 1.8 ms search, measured): the
            // order alternates between queries and between rounds.
            let order = if (round + k) % 2 == 0 { [0, 1] } else { [1, 0] };
            for p in order {
                let request = PlanRequest {
                    termination: Termination::time_limit_s(options.deadline_s),
                    seed: options.seed + k as u64,
                    simplify: false,
                };
                let r = planners[p]
                    .plan(&checker, &q.q_init, &q.q_goal, &request)
                    .map_err(|e| PlanError::InvalidInput(format!("query {}: {e}", q.id)))?;
                let valid = r.success && r.executed().map(|c| c.is_valid(&checker)).unwrap_or(false);
                let in_time = r.success && r.planning_time_us <= deadline_us;
                let t = &mut tally[p];
                t.solved += r.success as usize;
                t.in_time += in_time as usize;
                t.invalid += (r.success && !valid) as usize;
                if valid_ends {
                    t.times.push(r.planning_time_us);
                    best[p][k] = best[p][k].min(r.planning_time_us);
                }
                if r.success {
                    t.solved_times.push(r.planning_time_us);
                }
                in_time_at[p] = (in_time, r.planning_time_us);
                score = score.or(r.feasibility);
                if p == 0 && round == 0 {
                    let none =
                        if r.status == PlanStatus::PredictedInfeasible { "predicted_infeasible" } else { "none" };
                    *stages.entry(r.stage.map_or(none, Stage::name).to_string()).or_insert(0) += 1;
                    for (name, us) in &r.stage_us {
                        stage_times.entry(name.to_string()).or_default().push(*us);
                    }
                    let stage_us = |stage: Stage| r.stage_us.iter().find(|(s, _)| *s == stage).map(|(_, us)| *us);
                    if let (true, Some(net), Some(check)) = (
                        r.stage.is_some_and(|s| s.name().starts_with("network")),
                        stage_us(Stage::Network),
                        stage_us(Stage::NetworkCheck),
                    ) {
                        network_solved[0].push(net);
                        network_solved[1].push(check);
                    }
                }
                answers.push(Answer {
                    round,
                    id: q.id,
                    planner: names[p].clone(),
                    success: r.success,
                    status: r.status,
                    stage: r.stage,
                    answer_us: r.planning_time_us,
                    plan_valid: valid,
                    feasibility: r.feasibility,
                    stage_us: r.stage_us.clone(),
                });
            }
            if in_time_at[0].0 != in_time_at[1].0 {
                let p = if in_time_at[0].0 { 0 } else { 1 };
                one_only[p].push(OneOnly {
                    round,
                    id: q.id,
                    first_us: in_time_at[0].1,
                    second_us: in_time_at[1].1,
                    feasibility: score,
                });
            }
            progress.advance(1);
        }
        rounds.push(tally);
    }
    progress.finish();
    let runs: Vec<PlannerRun> = (0..2)
        .map(|p| {
            let first = &rounds[0][p];
            let best: Vec<f64> = best[p].iter().copied().filter(|t| t.is_finite()).collect();
            PlannerRun {
                planner: names[p].clone(),
                solved: first.solved,
                success_rate: first.solved as f64 / answerable.max(1) as f64,
                solved_within_deadline: first.in_time,
                invalid_plans_returned: first.invalid,
                answer_latency: Distribution::of(&first.times),
                answer_latency_solved: Distribution::of(&first.solved_times),
                rounds: rounds
                    .iter()
                    .map(|r| RoundSummary {
                        solved_within_deadline: r[p].in_time,
                        invalid_plans_returned: r[p].invalid,
                        answer_latency: Distribution::of(&r[p].times),
                    })
                    .collect(),
                solved_within_deadline_all_rounds: rounds.iter().map(|r| r[p].in_time).sum(),
                invalid_plans_returned_all_rounds: rounds.iter().map(|r| r[p].invalid).sum(),
                answer_latency_best_of_rounds: Distribution::of(&best),
            }
        })
        .collect();
    let network = NetworkSolved {
        answers: network_solved[0].len(),
        network_us: Distribution::of(&network_solved[0]),
        network_check_us: Distribution::of(&network_solved[1]),
        check_over_network_median: Distribution::of(&network_solved[1]).median_us
            / Distribution::of(&network_solved[0]).median_us,
    };
    let first_round_times = {
        let [a, b] = &rounds[0];
        [a.times.clone(), b.times.clone()]
    };
    Ok(DeadlineBench {
        queries: n,
        answerable,
        rounds: options.rounds,
        deadline_s: options.deadline_s,
        planners: runs,
        stage_share: stages.iter().map(|(s, c)| (s.clone(), *c as f64 / n.max(1) as f64)).collect(),
        stage_latency: stage_times
            .iter()
            .map(|(s, v)| (s.clone(), StageLatency { latency: Distribution::of(v), answers: v.len() }))
            .collect(),
        network_solved: network,
        solved_by_one_only: names.iter().cloned().zip(one_only).collect(),
        answers,
        first_round_times,
    })
}
