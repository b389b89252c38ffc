//! `flashplan view`: one query's plan as a self-contained HTML page (`flashplan::view`: plain
//! JavaScript on a canvas, no download) that plays the executed curve with the robot's collision
//! spheres, the boxes and the end-effector path, and marks every frame where the robot collides.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;

use clap::Args;
use flashplan::view::{view_data, viewer_page, Shown};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::{PlanRequest, Stage};
use flashplan_scene::{CollisionChecker, QueryFile};

use crate::plan_cmd::{make_planner, termination, LearnedArgs};
use crate::scene_cmd::parse_results;
use crate::RobotArgs;

#[derive(Args)]
pub struct ViewArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Query id (default: the first query, or the first result that claims success).
    #[arg(long)]
    id: Option<u64>,
    /// A results file (`flashplan plan`) holding the plan to show.
    #[arg(long, conflicts_with = "planner")]
    results: Option<PathBuf>,
    /// Plan the query now with this planner (any `flashplan plan --planner` name) instead.
    /// Without --results or --planner the page shows the straight line q_init -> q_goal.
    #[arg(long)]
    planner: Option<String>,
    /// --planner's time limit (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// --planner's seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frames sampled along the executed curve (evenly in its normalized time s).
    #[arg(long, default_value_t = 200)]
    frames: usize,
    /// Output HTML file.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run(args: ViewArgs) -> CliResult<()> {
    if args.frames < 2 {
        return Err("--frames must be at least 2".into());
    }
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    let results = args.results.as_ref().map(|p| parse_results(p)).transpose()?;
    let id = match (args.id, &results) {
        (Some(id), _) => id,
        (None, Some(entries)) => entries
            .iter()
            .find(|e| e.success)
            .or(entries.first())
            .map(|e| e.id)
            .ok_or("the results file holds no results")?,
        (None, None) => file.queries.first().map(|q| q.id).ok_or("the query file holds no queries")?,
    };
    let query = file
        .queries
        .iter()
        .find(|q| q.id == id)
        .ok_or_else(|| CliError::from(format!("query id {id} is not in {}", args.queries.display())))?;
    let checker = CollisionChecker::new(&file.robot_for(&robot)?, &query.scene(file.floor_z))?;
    let shown = if let Some(entries) = &results {
        let e = entries
            .iter()
            .find(|e| e.id == id)
            .ok_or_else(|| CliError::from(format!("query id {id} has no result in the results file")))?;
        // A path without success (the learned planner's "predicted infeasible") is shown too.
        let curve = (!e.path.is_empty()).then(|| e.executed()).transpose()?;
        let planner = if e.planner.is_empty() { "results" } else { &e.planner };
        let status = if e.status.is_empty() { "?" } else { &e.status };
        Shown { label: format!("{planner}: {status}{}", by_stage(e.stage.as_deref())), curve }
    } else if let Some(name) = &args.planner {
        let mut planner = make_planner(name, &args.learned, &robot)?;
        let req = PlanRequest { termination: termination(args.time_limit, None)?, seed: args.seed, simplify: false };
        let r = planner.plan(&checker, &query.q_init, &query.q_goal, &req)?;
        let status = serde_json::to_value(r.status).ok().and_then(|v| v.as_str().map(str::to_string));
        let (status, stage) = (status.unwrap_or_else(|| "?".into()), by_stage(r.stage.map(Stage::name)));
        let label = format!("{name}: {status}{stage} in {:.0} us", r.planning_time_us);
        Shown { label, curve: (!r.path.is_empty()).then(|| r.executed()).transpose()? }
    } else {
        let line = ExecutedCurve::through(CurveKind::Polyline, &[query.q_init, query.q_goal])?;
        Shown { label: "the straight line q_init -> q_goal".into(), curve: Some(line) }
    };
    let data = view_data(&checker, query, &shown, args.frames);
    let title = format!("query {id} of {}", args.queries.display());
    flashplan_scene::io::write_atomic(&args.out, viewer_page(&title, &data).as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    let verdict = match data.curve_valid {
        Some(true) => "valid",
        Some(false) => "COLLIDES or leaves the limits",
        None => "no plan",
    };
    eprintln!("wrote {} ({}; executed curve {verdict})", args.out.display(), shown.label);
    Ok(())
}

/// " by STAGE" for the verified planner's answers, else nothing.
fn by_stage(stage: Option<&str>) -> String {
    stage.map(|s| format!(" by {s}")).unwrap_or_default()
}
