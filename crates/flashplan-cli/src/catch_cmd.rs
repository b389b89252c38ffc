//! `flashplan catch`: ball-catching episodes for several rows (planner x latency source x
//! timing) on the same throws, Table I.
use crate::error::CliResult;
use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use flashplan_experiments::catching::{
    catch_goals, catch_pose, CatchSetup, CatchTask, CatchTiming, Episode, PlannerSummary,
};
use flashplan_experiments::table1::{baseline_throw, run_table1, Latency, Row, Table1Options};
use flashplan_scene::{CollisionChecker, Query, QueryFile};

use crate::plan_cmd::{check_planner, make_planner};
use crate::scene_cmd::Bars;
use crate::RobotArgs;

#[derive(Args)]
pub struct CatchArgs {
    /// Comma-separated planners measured live, all run on the same throws.
    #[arg(long, default_value = "flashplan-verified,rrtconnect,est")]
    planners: String,
    /// Comma-separated timings of the catch motion, each its own rows: topp (time-optimal,
    /// TOPP-RA) and/or uniform (the paper's torque-constrained uniform scaling).
    #[arg(long, default_value = "topp")]
    timing: String,
    /// NAME=FILE: a row of planner NAME with planning latencies replayed from FILE (one value in
    /// ms per line; line k is episode k's, cycled) instead of measured; repeatable.
    #[arg(long)]
    replay: Vec<String>,
    /// Add a zero-latency row (RRT-Connect's paths with t_plan = 0): the upper bound of the
    /// geometry and the timing.
    #[arg(long)]
    zero_latency: bool,
    /// Episodes on the baseline throw distribution (|v_x| uniform in --speed).
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Throws per 0.25 m/s step of the |v_x| sweep (for v_x,75 and v_x,50); 0 skips the sweep.
    #[arg(long, default_value_t = 100)]
    sweep_throws: usize,
    /// The sweep starts here and goes on until every row's success is below 50 % or
    /// --sweep-max (m/s).
    /// Also list the sweep's episodes in episodes.csv (set `sweep`; sweep.csv has their rates).
    #[arg(long)]
    sweep_episodes: bool,
    #[arg(long, default_value_t = 5.0)]
    sweep_min: f64,
    #[arg(long, default_value_t = 20.0)]
    sweep_max: f64,
    /// Interception plane x (m); the disk centre's x follows it.
    #[arg(long, default_value_t = 0.8)]
    plane_x: f64,
    /// Disk centre y,z on the plane (m).
    #[arg(long, default_value = "0,0.40", value_parser = pair)]
    disk_center: (f64, f64),
    #[arg(long, default_value_t = 0.20)]
    disk_radius: f64,
    /// Launch x (m).
    #[arg(long, default_value_t = 4.8)]
    launch_x: f64,
    /// Launch height range lo,hi (m).
    #[arg(long, default_value = "0.8,1.4", value_parser = pair)]
    launch_height: (f64, f64),
    /// Launch lateral offset range lo,hi (m).
    #[arg(long, default_value = "-0.3,0.3", value_parser = pair)]
    launch_lateral: (f64, f64),
    /// Baseline approach speed range lo,hi (|v_x|, m/s).
    #[arg(long, default_value = "5,10", value_parser = pair)]
    speed: (f64, f64),
    /// Fraction of the torque limits the timing leaves to the feedback.
    #[arg(long, default_value_t = 0.1)]
    torque_margin: f64,
    /// Also write the baseline episodes' queries (ready pose -> fastest goal, the scene) as a
    /// query file, for the peer latency scripts (bench/peers/ompl_catch_latency.py).
    #[arg(long)]
    queries_out: Option<PathBuf>,
    /// Write baseline episode N of the first row as a 3D page (Fig. 9): the arm, the ball and
    /// the intercept point, played in time (episode-N.html).
    #[arg(long)]
    view_episode: Option<usize>,
    /// Output directory: table1.md, table1.csv, table1.json, episodes.csv, sweep.csv.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: crate::plan_cmd::LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

fn pair(s: &str) -> CliResult<(f64, f64)> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| e.to_string())?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() => Ok((a, b)),
        _ => Err(format!("expected two finite numbers `a,b`, got `{s}`").into()),
    }
}

fn read_latencies(file: &str) -> CliResult<Vec<f64>> {
    let text = crate::read_text(std::path::Path::new(file))?;
    let v: Vec<f64> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            l.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .map(|ms| ms / 1000.0)
                .ok_or(format!("{file}:{}: not a latency in ms", i + 1))
        })
        .collect::<Result<_, _>>()?;
    if v.is_empty() {
        return Err(format!("{file}: no latencies").into());
    }
    Ok(v)
}

fn csv_row(e: &Episode, index: usize, set: &str, label: &str) -> String {
    format!(
        "{set},{index},{label},{},{:.3},{:.4},{:.4},{:?},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.5},{:.3},{:.5},{}\n",
        e.timing.name(),
        e.speed_x,
        e.intercept[1],
        e.intercept[2],
        e.outcome,
        e.t_arr,
        e.t_plan,
        e.t_goals,
        e.t_control,
        e.t_star,
        e.goals,
        e.distance,
        e.angle_deg,
        e.tracking_error,
        e.boxes
    )
    .replace("NaN", "")
}

fn setup_from(args: &CatchArgs) -> CliResult<CatchSetup> {
    let setup = CatchSetup {
        plane_x: args.plane_x,
        disk_center: [args.plane_x, args.disk_center.0, args.disk_center.1],
        disk_radius: args.disk_radius,
        launch_x: args.launch_x,
        launch_height: args.launch_height,
        launch_lateral: args.launch_lateral,
        speed: args.speed,
        torque_margin: args.torque_margin,
        ..CatchSetup::default()
    };
    setup.validate()?;
    Ok(setup)
}

fn rows(args: &CatchArgs, robot: &flashplan_robot::RobotModel) -> CliResult<Vec<Row>> {
    let timings: Vec<CatchTiming> =
        args.timing.split(',').map(|t| CatchTiming::parse(t.trim())).collect::<Result<_, _>>()?;
    let mut specs: Vec<(String, String, Latency)> = Vec::new();
    for name in args.planners.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        check_planner(name)?;
        specs.push((name.to_string(), name.to_string(), Latency::Live));
    }
    for r in &args.replay {
        let (name, file) = r.split_once('=').ok_or(format!("--replay: expected NAME=FILE, got `{r}`"))?;
        check_planner(name)?;
        specs.push((format!("{name} replayed"), name.to_string(), Latency::Replay(read_latencies(file)?)));
    }
    if args.zero_latency {
        specs.push(("zero latency".into(), "rrtconnect".into(), Latency::Zero));
    }
    if specs.is_empty() {
        return Err("no rows: give --planners, --replay or --zero-latency".into());
    }
    let mut out = Vec::new();
    for (label, name, latency) in specs {
        for &timing in &timings {
            let latency = match &latency {
                Latency::Live => Latency::Live,
                Latency::Replay(v) => Latency::Replay(v.clone()),
                Latency::Zero => Latency::Zero,
            };
            let label = if timings.len() > 1 || timing != CatchTiming::Topp {
                format!("{label} / {}", timing.name())
            } else {
                label.clone()
            };
            out.push(Row { label, planner: make_planner(&name, &args.learned, robot)?, latency, timing });
        }
    }
    Ok(out)
}

pub fn run(args: CatchArgs) -> CliResult<()> {
    if args.episodes == 0 {
        return Err("--episodes must be at least 1".into());
    }
    if !(args.sweep_min > 0.0 && args.sweep_max >= args.sweep_min) {
        return Err("--sweep-min must be > 0 and <= --sweep-max".into());
    }
    if let Some(n) = args.view_episode.filter(|n| *n >= args.episodes) {
        return Err(format!("--view-episode {n}: the run has episodes 0..{}", args.episodes).into());
    }
    let setup = setup_from(&args)?;
    let robot = args.robot.load()?;
    let mut rows = rows(&args, &robot)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    eprintln!("choosing the catch-ready configuration (SPEC 6)...");
    let task =
        CatchTask::new(robot.clone(), setup).ok_or("no catch-ready configuration (IK failed at the disk centre)")?;
    let ready = &task.ready;
    let ready_line = format!(
        "Catch-ready configuration q = [{}]: of {} collision-free IK solutions of the disk-centre catch pose, the one with the lowest p90 time to the fastest IK solution of {} catch poses over the disk ({} reachable): p90 {:.3} s, median {:.3} s, max {:.3} s (uniform scaling of the straight line).",
        task.q_ready.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        ready.candidates,
        ready.sample_poses,
        ready.reachable_poses,
        ready.p90_s,
        ready.median_s,
        ready.max_s
    );
    eprintln!("{ready_line}");

    let options = Table1Options {
        episodes: args.episodes,
        seed: args.seed,
        sweep_throws: args.sweep_throws,
        sweep_min: args.sweep_min,
        sweep_max: args.sweep_max,
        keep_sweep_episodes: args.sweep_episodes,
    };
    let table = run_table1(&task, &mut rows, &options, &mut Bars::default());
    if let Some(n) = args.view_episode {
        let (throw, scene) = baseline_throw(&task, args.seed, n);
        let row = &mut rows[0];
        let latency = row.latency.at(n);
        let (e, rec) = task.episode_recorded(&throw, &scene, row.planner.as_mut(), row.timing, n as u64, latency, 10);
        let checker = CollisionChecker::new(&robot, &scene)?;
        let label = format!(
            "episode {n}, {}: |v_x| {:.2} m/s, {:?}, t_plan {:.2} ms, T* {:.3} s, miss {:.1} mm",
            row.label,
            e.speed_x,
            e.outcome,
            e.t_plan * 1e3,
            e.t_star,
            e.distance * 1e3
        );
        let data = crate::view_cmd::catch_view_data(&checker, &task.q_ready, &rec, throw.intercept, &label);
        let page = crate::view_cmd::viewer_page("FlashPlan catch", &data);
        let file = args.out.join(format!("episode-{n}.html"));
        std::fs::write(&file, page).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("wrote {}", file.display());
    }
    if let Some(path) = &args.queries_out {
        let mut queries = Vec::new();
        for k in 0..args.episodes {
            let (throw, scene) = baseline_throw(&task, args.seed, k);
            let checker = CollisionChecker::new(&robot, &scene)?;
            if let Some(goal) = catch_goals(&task, &catch_pose(&setup, &throw), &checker).first() {
                queries.push(Query { id: k as u64, boxes: scene.boxes.clone(), q_init: task.q_ready, q_goal: *goal });
            }
        }
        let file = QueryFile {
            name: format!("catch-seed{}", args.seed),
            seed: args.seed,
            robot: "panda".into(),
            floor_z: robot.default_floor_z,
            joint_limits: (0..7).map(|i| [robot.lower_limits()[i], robot.upper_limits()[i]]).collect(),
            queries,
        };
        file.write(path)?;
    }

    let header = "set,index,row,timing,speed_x,intercept_y,intercept_z,outcome,t_arr_s,t_plan_s,t_goals_s,t_control_s,t_star_s,goals,distance_m,angle_deg,tracking_error_rad,boxes\n";
    let mut episodes_csv = String::from(header);
    for k in 0..args.episodes {
        for (p, row) in rows.iter().enumerate() {
            episodes_csv.push_str(&csv_row(&table.baseline[p][k], k, "baseline", &row.label));
        }
    }
    for (p, index, e) in &table.sweep_episodes {
        episodes_csv.push_str(&csv_row(e, *index as usize, "sweep", &rows[*p].label));
    }
    let mut sweep_csv = String::from("row,speed_x,throws,caught,success_rate\n");
    let steps = table.sweep.first().map_or(0, Vec::len);
    for step in 0..steps {
        for (p, row) in rows.iter().enumerate() {
            let s = &table.sweep[p][step];
            let _ =
                writeln!(sweep_csv, "{},{:.2},{},{},{:.4}", row.label, s.speed_x, s.throws, s.caught, s.success_rate);
        }
    }
    let summaries = &table.rows;
    let md = table_markdown(&args, &setup, &robot, &ready_line, summaries);
    let mut csv = String::from(
        "planner,timing,latency,episodes,success_rate,avg_t_control_ms,avg_t_plan_ms,p99_t_plan_ms,median_t_star_s,median_tracking_error_rad,vx75,vx50,no_ik\n",
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
    for s in summaries {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.4},{:.2},{:.3},{:.3},{:.4},{:.5},{},{},{}",
            s.planner,
            s.timing.name(),
            s.latency,
            s.episodes,
            s.success_rate,
            s.avg_t_control_ms,
            s.avg_t_plan_ms,
            s.p99_t_plan_ms,
            s.median_t_star_s,
            s.median_tracking_error_rad,
            fmt(s.vx75),
            fmt(s.vx50),
            s.no_ik
        );
    }
    let json = serde_json::to_string_pretty(&table).expect("json");
    let write = |name: &str, text: &str| {
        std::fs::write(args.out.join(name), text).map_err(|e| format!("cannot write {name}: {e}"))
    };
    write("table1.md", &md)?;
    write("table1.csv", &csv)?;
    write("table1.json", &json)?;
    write("episodes.csv", &episodes_csv)?;
    write("sweep.csv", &sweep_csv)?;
    print!("{md}");
    Ok(())
}

fn table_markdown(
    args: &CatchArgs,
    setup: &CatchSetup,
    robot: &flashplan_robot::RobotModel,
    ready_line: &str,
    summaries: &[PlannerSummary],
) -> String {
    let mut md = format!(
        "# Table I: ball catching\n\n{} episodes on |v_x| ~ U[{}, {}] m/s, seed {}, end effector {}, limits {}; \
         plane x = {} m, disk radius {} m around (y, z) = ({}, {}) m, launch x = {} m; torque margin {}.\n\
         Success rate over episodes with an IK solution (those without are counted apart). t_plan covers IK, the \
         goal ranking, planning and the time parametrization.\n\n{ready_line}\n\n\
         | row | episodes | success_rate | avg_t_control_ms | avg_t_plan_ms | p99_t_plan_ms | median T* (s) | vx75 | vx50 | no IK |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        args.episodes,
        setup.speed.0,
        setup.speed.1,
        args.seed,
        robot.end_effector,
        robot.limit_profile,
        setup.plane_x,
        setup.disk_radius,
        setup.disk_center[1],
        setup.disk_center[2],
        setup.launch_x,
        setup.torque_margin
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
    for s in summaries {
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} % | {:.1} | {:.2} | {:.2} | {:.3} | {} | {} | {} |",
            s.planner,
            s.episodes,
            100.0 * s.success_rate,
            s.avg_t_control_ms,
            s.avg_t_plan_ms,
            s.p99_t_plan_ms,
            s.median_t_star_s,
            fmt(s.vx75),
            fmt(s.vx50),
            s.no_ik
        );
    }
    md.push_str("\nFailure reasons per episode: episodes.csv (outcome column). Sweep: sweep.csv.\n");
    md
}
