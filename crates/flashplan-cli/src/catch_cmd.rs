//! `flashplan catch`: ball-catching episodes for several rows (planner x latency source x
//! timing) on the same throws, Table I.
use std::path::PathBuf;

use clap::Args;
use flashplan_experiments::catching::{CatchSetup, CatchTask, CatchTiming, ReplanSettings};
use flashplan_experiments::perception::PerceptionSettings;
use flashplan_experiments::table1::{
    catch_queries, noise_csv, run_noise_sweep, run_table1, Latency, Row, Table1Options,
};

use crate::error::CliResult;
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
    /// Ball observations per second from launch (Hz).
    #[arg(long, default_value_t = 200.0)]
    observation_rate: f64,
    /// Gaussian noise of each observed coordinate (m); 0 = the exact ball state at 100 ms.
    #[arg(long, default_value_t = 0.0)]
    perception_noise: f64,
    /// Delay from an observation to the estimator (ms).
    #[arg(long, default_value_t = 10.0)]
    observation_delay_ms: f64,
    /// Add a re-planning row beside every row: re-plan from the moving arm whenever the
    /// predicted catch pose moves beyond the tolerance.
    #[arg(long)]
    replan: bool,
    /// A re-plan starts this far ahead on the executing trajectory; a re-plan that takes
    /// longer to plan and time is dropped (ms).
    #[arg(long, default_value_t = 5.0)]
    replan_lead_ms: f64,
    /// Re-plan when the predicted catch point moves more than this (mm)...
    #[arg(long, default_value_t = 5.0)]
    replan_tolerance_mm: f64,
    /// ...or the catch axis turns more than this (degrees).
    #[arg(long, default_value_t = 2.0)]
    replan_tolerance_deg: f64,
    /// Comma-separated perception noises (m): every row, one-shot and re-planning (implies
    /// --replan), on the first --episodes baseline throws at each; writes noise.csv and
    /// noise.png.
    #[arg(long, value_delimiter = ',')]
    noise_sweep: Vec<f64>,
    /// Also write the baseline episodes' queries (ready pose -> fastest goal, the scene) as a
    /// query file, for the peer latency scripts (bench/peers/ompl_catch_latency.py).
    #[arg(long)]
    queries_out: Option<PathBuf>,
    /// Write baseline episode N of the first row as a 3D page (Fig. 9): the arm, the ball and
    /// the intercept point, played in time (episode-N.html); with re-planning rows also the
    /// first one's (episode-N-replan.html: the estimate and its uncertainty, the catch point
    /// the executing plan aims at, the plan switches).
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
        perception: PerceptionSettings {
            rate_hz: args.observation_rate,
            noise_m: args.perception_noise,
            delay_s: args.observation_delay_ms / 1e3,
        },
        replan: ReplanSettings {
            lead_s: args.replan_lead_ms / 1e3,
            tolerance_m: args.replan_tolerance_mm / 1e3,
            tolerance_deg: args.replan_tolerance_deg,
        },
        ..CatchSetup::default()
    };
    for &noise in &args.noise_sweep {
        PerceptionSettings { noise_m: noise, ..setup.perception }
            .validate()
            .map_err(|e| format!("--noise-sweep: {e}"))?;
    }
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
        let latency = Latency::replay_ms(&crate::read_text(std::path::Path::new(file))?, file)?;
        specs.push((format!("{name} replayed"), name.to_string(), latency));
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
            let replan_too = args.replan || !args.noise_sweep.is_empty();
            let twin = replan_too.then(|| (format!("{label} re-planning"), latency.clone()));
            out.push(Row {
                label,
                planner: make_planner(&name, &args.learned, robot)?,
                latency,
                timing,
                replan: false,
            });
            if let Some((label, latency)) = twin {
                out.push(Row {
                    label,
                    planner: make_planner(&name, &args.learned, robot)?,
                    latency,
                    timing,
                    replan: true,
                });
            }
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
    eprintln!("{}", task.ready.describe());

    let options = Table1Options {
        episodes: args.episodes,
        seed: args.seed,
        sweep_throws: args.sweep_throws,
        sweep_min: args.sweep_min,
        sweep_max: args.sweep_max,
        keep_sweep_episodes: args.sweep_episodes,
    };
    let table = run_table1(&task, &mut rows, &options, &mut Bars::default());
    if !args.noise_sweep.is_empty() {
        let points =
            run_noise_sweep(&task, &mut rows, &args.noise_sweep, args.episodes, args.seed, &mut Bars::default());
        crate::plan_cmd::write_file(&args.out.join("noise.csv"), &noise_csv(&points))?;
        // One panel per mode, one line per row.
        let panel = |replan: bool, title| {
            let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
            for p in points.iter().filter(|p| p.replan == replan) {
                let xy = (p.perception_noise_m * 1e3, 100.0 * p.summary.success_rate);
                match series.iter_mut().find(|(name, _)| *name == p.row) {
                    Some((_, s)) => s.push(xy),
                    None => series.push((p.row.clone(), vec![xy])),
                }
            }
            crate::plot::Panel {
                title,
                x_label: "perception noise per coordinate (mm)",
                y_label: "success (%)",
                series,
                markers: Vec::new(),
            }
        };
        let panels = [
            panel(false, "One-shot: plan once on the estimate at 100 ms"),
            panel(true, "Re-planning from the moving arm as the estimate sharpens"),
        ];
        crate::plot::line_panels(&args.out.join("noise.png"), &panels)?;
        eprintln!("wrote noise.csv and noise.png");
    }
    if let Some(n) = args.view_episode {
        // The first row's episode, and the first re-planning row's beside it.
        let replanning = rows.iter().position(|r| r.replan);
        for (i, name) in std::iter::once((0, format!("episode-{n}.html")))
            .chain(replanning.map(|i| (i, format!("episode-{n}-replan.html"))))
        {
            let page = flashplan::view::catch_episode_page(&task, &mut rows[i], args.seed, n)?;
            let file = args.out.join(name);
            flashplan_scene::io::write_atomic(&file, page.as_bytes())
                .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
            eprintln!("wrote {}", file.display());
        }
    }
    if let Some(path) = &args.queries_out {
        catch_queries(&task, args.seed, args.episodes)
            .ok_or("the robot's collision model was rejected")?
            .write(path)?;
    }

    let md = table.markdown(&task, &options);
    let json = serde_json::to_string_pretty(&table).expect("json");
    let write = |name: &str, text: &str| crate::plan_cmd::write_file(&args.out.join(name), text);
    write("table1.md", &md)?;
    write("table1.csv", &table.summary_csv())?;
    write("table1.json", &json)?;
    write("episodes.csv", &table.episodes_csv())?;
    write("sweep.csv", &table.sweep_csv())?;
    print!("{md}");
    Ok(())
}
