//! `flashplan plan`, `flashplan validate --results` (in scene_cmd) and `flashplan bench planners`.
use crate::error::CliResult;
use std::path::{Path, PathBuf};

use clap::Args;
use flashplan_learned::{planner_names, LearnedOptions, ModelSource};
use flashplan_planning::planners::PAPER_PLANNERS;
use flashplan_planning::results::{ResultRecord, ResultsFile, RunSummary};
use flashplan_planning::{PlanRequest, QueryPlanner, Termination};
use flashplan_robot::RobotModel;
use flashplan_scene::{CollisionChecker, QueryFile, Scene};

use crate::scene_cmd::{progress_bar, Bars};
use crate::{write_output, RobotArgs};
use flashplan_experiments::planners_bench::run_planners_bench;

#[derive(Args)]
pub struct PlanArgs {
    /// Planner: rrt, prm, rrtstar, rrtstar-anytime, rrtconnect (balanced trees, as VAMP's),
    /// rrtconnect-alternating (OMPL's; the dataset's expert), trrt, bitrrt, pdst, est,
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
    file.queries.iter().map(|q| Ok(CollisionChecker::new(robot, &q.scene(file.floor_z))?)).collect()
}

/// Median, p90, p99, max of `v`; zeros when empty.
pub fn percentiles(v: &[f64]) -> [f64; 4] {
    let d = flashplan_experiments::deadline::Distribution::of(v);
    [d.median_us, d.p90_us, d.p99_us, d.max_us]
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
    let mut checker = CollisionChecker::new(&robot, &Scene::empty(file.floor_z))?;
    let bar = progress_bar(file.queries.len() as u64, &args.planner);
    let mut results = Vec::new();
    let mut times = Vec::new();
    for (k, q) in file.queries.iter().enumerate() {
        checker.set_scene(&q.scene(file.floor_z));
        let req = PlanRequest { termination: term.clone(), seed: args.seed + k as u64, simplify: args.simplify };
        let r = planner.plan(&checker, &q.q_init, &q.q_goal, &req).map_err(|e| format!("query {}: {e}", q.id))?;
        if r.success {
            times.push(r.planning_time_us);
        }
        results.push((q.id, r));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let solved = times.len();
    let [median, p90, p99, max] = percentiles(&times);
    let summary = RunSummary {
        planner: args.planner.clone(),
        queries: results.len(),
        solved,
        median_us: median,
        p90_us: p90,
        p99_us: p99,
        max_us: max,
        time_limit_s: args.time_limit,
        seed: args.seed,
        simplify: args.simplify,
        end_effector: robot.end_effector.name().into(),
        limits: robot.limit_profile.name().into(),
    };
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

#[derive(Args)]
pub struct BenchPlannersArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Comma-separated planner names, or `all` (the paper's eight and flashplan; its
    /// "solved" is "predicted feasible").
    #[arg(long, default_value = "all")]
    planners: String,
    /// Time limit per query (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Seed; query k plans with seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory: latency.csv, summary.csv, latency.png.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run_bench(args: BenchPlannersArgs) -> CliResult<()> {
    let all = args.planners == "all";
    let names: Vec<String> = if all {
        PAPER_PLANNERS.iter().chain(&["flashplan"]).map(|s| s.to_string()).collect()
    } else {
        args.planners.split(',').map(|s| s.trim().to_string()).collect()
    };
    for n in &names {
        check_planner(n)?;
    }
    let term = termination(args.time_limit, None)?;
    let robot = args.robot.load()?;
    // Every planner is built before any runs, so a model that does not fit the robot is
    // reported at once, not after the others' minutes of work. `all` leaves such a model out.
    let mut planners = Vec::new();
    for name in names {
        match make_planner(&name, &args.learned, &robot) {
            Ok(planner) => planners.push((name, planner)),
            Err(e) if all && name == "flashplan" => eprintln!("note: `all` runs without flashplan here: {e}"),
            Err(e) => return Err(e),
        }
    }
    let file = QueryFile::from_path(&args.queries)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let checkers = checkers_per_query(&robot, &file)?;
    let bench = run_planners_bench(&mut planners, &file, &checkers, &term, args.seed, &mut Bars::default())?;
    for p in &bench.planners {
        let d = &p.latency;
        eprintln!(
            "{:>12}: {}/{} solved, median {:.0} us, p90 {:.0}, p99 {:.0}, max {:.0}",
            p.planner, p.solved, p.queries, d.median_us, d.p90_us, d.p99_us, d.max_us
        );
    }
    let groups: Vec<(String, Vec<f64>)> =
        bench.planners.iter().map(|p| (p.planner.clone(), p.solved_times_us.clone())).collect();
    write_file(&args.out.join("latency.csv"), &bench.latency_csv())?;
    write_file(&args.out.join("summary.csv"), &bench.summary_csv())?;
    let title = format!("Planning time on {} ({} queries, solved only)", file.name, file.queries.len());
    crate::plot::latency_boxplot(&args.out.join("latency.png"), &title, &groups)?;
    eprintln!("wrote {0}/latency.csv, {0}/summary.csv, {0}/latency.png", args.out.display());
    Ok(())
}

pub fn write_file(path: &Path, text: &str) -> CliResult<()> {
    Ok(std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?)
}
