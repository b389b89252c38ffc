//! `flashplan plan`, and what the commands that plan share (planner names, learned options).
use crate::error::CliResult;
use std::path::{Path, PathBuf};

use clap::Args;
use flashplan_learned::{planner_names, LearnedOptions, ModelSource};
use flashplan_planning::planners::rrt_connect::RrtConnect;
use flashplan_planning::results::{plan_queries, ResultRecord, ResultsFile, RunSummary};
use flashplan_planning::{PlanRequest, QueryPlanner, Termination};
use flashplan_robot::RobotModel;
use flashplan_scene::{CollisionChecker, QueryFile};

use crate::scene_cmd::Bars;
use crate::{write_output, RobotArgs};

#[derive(Args)]
pub struct PlanArgs {
    /// Planner: rrt, prm, rrtstar, rrtstar-anytime, rrtconnect (balanced trees and
    /// dynamic-domain sampling, as VAMP's), rrtconnect-alternating (OMPL's; the dataset's
    /// expert), rrtconnect-vamp (VAMP's RRT-Connect: range 1, dynamic-domain sampling, its
    /// connect step and Halton samples), trrt, bitrrt, pdst, est,
    /// flashplan (the learned planner: success = predicted feasible, path and times = the
    /// network's trajectory as predicted) or flashplan-verified (validated and repaired within
    /// --deadline; never an invalid plan).
    #[arg(long)]
    planner: String,
    /// With --planner flashplan: verify and repair (the same as flashplan-verified).
    #[arg(long)]
    verify: bool,
    #[command(flatten)]
    learned: LearnedArgs,
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Results file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Time limit per query (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Optional iteration limit per query (the first limit reached stops).
    #[arg(long)]
    max_iterations: Option<u64>,
    /// Seed; query k plans with seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Shortcut the solution before returning it.
    #[arg(long)]
    simplify: bool,
    /// Certify every motion the planner checks collision-free in continuous time (the motion
    /// validator of every planner; about twice the sampled check's cost) instead of sampling
    /// it every 0.02 rad.
    #[arg(long)]
    certified_motions: bool,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn check_planner(name: &str) -> CliResult<()> {
    if !planner_names().contains(&name) {
        return Err(format!("unknown planner `{name}` (valid: {})", planner_names().join(", ")).into());
    }
    Ok(())
}

/// Options of the learned planners shared by the commands that plan.
#[derive(Args, Clone, Debug)]
pub struct LearnedArgs {
    /// FlashPlan model directory (default: the embedded default model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Deadline of flashplan-verified for the whole answer (s).
    #[arg(long, default_value_t = flashplan_learned::verified::DEFAULT_DEADLINE_S)]
    pub deadline: f64,
    /// Longest local repair of flashplan-verified before its fallback search (s).
    #[arg(long, default_value_t = flashplan_learned::verified::LOCAL_REPAIR_BUDGET_S)]
    pub repair_budget: f64,
    /// flashplan-verified: feasibility score below which a query skips the network's candidates
    /// and gets only --infeasible-budget of fallback search, then "predicted infeasible"
    /// (0 = off: every query gets the whole deadline).
    #[arg(long, default_value_t = flashplan_learned::verified::INFEASIBLE_SCORE)]
    pub infeasible_below: f64,
    /// flashplan-verified: longest fallback search for such a query (s).
    #[arg(long, default_value_t = flashplan_learned::verified::INFEASIBLE_BUDGET_S)]
    pub infeasible_budget: f64,
    /// flashplan-verified: RRT-Connect searches this long before the network, and its fallback
    /// resumes that search (s; 0 = the network first). Below the infeasible cut-off this time
    /// counts against --infeasible-budget.
    #[arg(long, default_value_t = flashplan_learned::verified::SEARCH_FIRST_S)]
    pub search_first: f64,
    /// flashplan-verified: share of the fallback's RRT-Connect samples drawn near the network's
    /// path that collided (0 = uniform, RRT-Connect's own sampling).
    #[arg(long, default_value_t = flashplan_learned::verified::GUIDE_BIAS)]
    pub guide_bias: f64,
    /// flashplan-verified: how near those samples are drawn (rad per joint).
    #[arg(long, default_value_t = flashplan_learned::verified::GUIDE_RADIUS)]
    pub guide_radius: f64,
    /// flashplan: run the detour probe on every query (one latency mode, p99 / median ~1.25)
    /// or only where the straight line is not chosen (median ~25 us lower, two modes, the same
    /// p99); the plans are the same.
    #[arg(long, default_value = "every-query", value_parser = flashplan_learned::ProbeSchedule::NAMES)]
    pub probe: String,
    /// flashplan-verified: check plans at the motion resolution only (0.02 rad samples)
    /// instead of certifying them collision-free in continuous time (faster: docs/NETWORK.md)
    #[arg(long)]
    pub sampled: bool,
    /// flashplan-verified: the RRT-Connect of its repair and fallback: rrtconnect, or
    /// rrtconnect-vamp (VAMP's: range 1, dynamic domain; for cluttered scenes such as
    /// MotionBenchMaker's).
    #[arg(long, default_value = "rrtconnect", value_parser = ["rrtconnect", "rrtconnect-vamp"])]
    pub search: String,
    /// flashplan-verified: plan on one core, without the second search that otherwise runs on
    /// another core from the moment the straight line fails (the default where the machine
    /// has two cores or more).
    #[arg(long)]
    pub one_core: bool,
}

impl LearnedArgs {
    pub fn options(&self) -> LearnedOptions {
        LearnedOptions {
            probe_schedule: flashplan_learned::ProbeSchedule::parse(&self.probe).expect("clap checked the name"),
            model: ModelSource::from_option(self.model.as_deref()),
            deadline_s: self.deadline,
            repair_budget_s: self.repair_budget,
            infeasible_score: self.infeasible_below,
            infeasible_budget_s: self.infeasible_budget,
            search_first_s: self.search_first,
            guide_bias: self.guide_bias,
            guide_radius: self.guide_radius,
            certified: !self.sampled,
            search: match self.search.as_str() {
                "rrtconnect-vamp" => RrtConnect::vamp(),
                _ => RrtConnect::default(),
            },
            second_search: !self.one_core && LearnedOptions::default().second_search,
        }
    }
}

/// A planner object by name; the learned planners load their model once.
pub fn make_planner(name: &str, learned: &LearnedArgs, robot: &RobotModel) -> CliResult<Box<dyn QueryPlanner>> {
    check_planner(name)?;
    Ok(flashplan_learned::planner_by_name(name, &learned.options(), robot)?)
}

pub fn termination(time_limit: f64, max_iterations: Option<u64>) -> CliResult<Termination> {
    if !(time_limit.is_finite() && time_limit > 0.0) {
        return Err(format!("--time-limit must be finite and > 0, got {time_limit}").into());
    }
    Ok(match max_iterations {
        Some(n) => Termination::either(time_limit, n),
        None => Termination::time_limit_s(time_limit),
    })
}

/// One collision checker per query of `file` (its scene), built once before any timing.
pub fn checkers_per_query(robot: &RobotModel, file: &QueryFile) -> CliResult<Vec<CollisionChecker>> {
    let robot = file.robot_for(robot)?;
    file.queries.iter().map(|q| Ok(CollisionChecker::new(&robot, &q.scene(file.floor_z))?)).collect()
}

pub fn run_plan(args: PlanArgs) -> CliResult<()> {
    let term = termination(args.time_limit, args.max_iterations)?;
    let robot = args.robot.load()?;
    let name = match (args.planner.as_str(), args.verify) {
        ("flashplan", true) => "flashplan-verified".to_string(),
        (other, true) if other != "flashplan-verified" => {
            return Err(format!("--verify applies to the learned planner, not `{other}`").into())
        }
        (other, _) => other.to_string(),
    };
    let mut planner = make_planner(&name, &args.learned, &robot)?;
    let file = QueryFile::from_path(&args.queries)?;
    let request = PlanRequest { termination: term, seed: args.seed, simplify: args.simplify };
    let results =
        plan_queries(planner.as_mut(), &robot, &file, &request, args.certified_motions, &mut Bars::default())?;
    let summary = RunSummary::of(&args.planner, &results, args.time_limit, args.seed, args.simplify, &robot);
    let (solved, median, p90, p99, max) =
        (summary.solved, summary.median_us, summary.p90_us, summary.p99_us, summary.max_us);
    let out = ResultsFile {
        planner: args.planner.clone(),
        queries: args.queries.display().to_string(),
        summary,
        results: results.iter().map(|(id, r)| ResultRecord::of(*id, r)).collect(),
    };
    write_output(&args.out, &serde_json::to_string_pretty(&out).expect("json"))?;
    eprintln!(
        "{}: solved {solved}/{} queries; planning time over solved: median {median:.0} us, p90 {p90:.0}, p99 {p99:.0}, max {max:.0}",
        args.planner,
        file.queries.len()
    );
    Ok(())
}

pub fn write_file(path: &Path, text: &str) -> CliResult<()> {
    Ok(flashplan_scene::io::write_atomic(path, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?)
}
