//! `flashplan figures trajectory|paths|spatial`: Figs. 5-7 of the paper for a classical planner
//! (the learned planner joins when it exists).
use crate::error::CliResult;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use flashplan_experiments::catching::{CatchSetup, CatchTask};
use flashplan_experiments::figures::{end_effector_paths, trajectory_figure};
use flashplan_experiments::spatial::{catch_goal, spatial_grid, SPATIAL_SPEED};
use flashplan_scene::{CollisionChecker, QueryFile, Scene};

use crate::plan_cmd::make_planner;
use crate::plot::{heat_map, line_panels, path_projections, Panel};
use crate::scene_cmd::Bars;
use crate::RobotArgs;

#[derive(Subcommand)]
pub enum FiguresCommand {
    /// Fig. 7: a time-normalized joint trajectory (goal marked) and its torques after time scaling.
    Trajectory(FigureArgs),
    /// Fig. 6: end-effector paths of the planners in three dev-set scenes, with the boxes.
    Paths(FigureArgs),
    /// Fig. 5: planning time over a grid of intercept points on the disk, q_init fixed.
    Spatial(SpatialArgs),
    /// Fig. 8: train/validation accuracy of the feasibility head per epoch, from a model's
    /// metrics.csv (default: the embedded default model's).
    Training(TrainingFigureArgs),
}

#[derive(Args, Clone)]
pub struct TrainingFigureArgs {
    /// Model directory (default: the embedded default model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args, Clone)]
pub struct FigureArgs {
    /// Comma-separated planners.
    #[arg(long, default_value = "rrtconnect")]
    planners: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: crate::plan_cmd::LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Args, Clone)]
pub struct SpatialArgs {
    #[command(flatten)]
    common: FigureArgs,
    /// Grid cells per side over the disk's bounding square.
    #[arg(long, default_value_t = 15)]
    grid: usize,
    /// Planning runs per cell (median reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
}

pub fn run(cmd: FiguresCommand) -> CliResult<()> {
    match cmd {
        FiguresCommand::Trajectory(a) => trajectory(&a),
        FiguresCommand::Paths(a) => paths(&a),
        FiguresCommand::Spatial(a) => spatial(&a),
        FiguresCommand::Training(a) => training(&a),
    }
}

fn planners(list: &str) -> CliResult<Vec<String>> {
    let v: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
    for p in &v {
        crate::plan_cmd::check_planner(p)?;
    }
    Ok(v)
}

fn mkdir(p: &Path) -> CliResult<()> {
    Ok(std::fs::create_dir_all(p).map_err(|e| format!("cannot create {}: {e}", p.display()))?)
}

fn trajectory(args: &FigureArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let task = CatchTask::new(robot.clone(), CatchSetup::default()).ok_or("no catch-ready configuration")?;
    let checker = CollisionChecker::new(&robot, &Scene::empty(robot.default_floor_z))?;
    mkdir(&args.out)?;
    let intercept = [task.setup.plane_x, 0.15, 0.45];
    let goal =
        catch_goal(&task, &checker, intercept, SPATIAL_SPEED).ok_or("no IK solution for the figure's catch pose")?;
    for name in planners(&args.planners)? {
        let mut planner = make_planner(&name, &args.learned, &robot)?;
        let Some(f) = trajectory_figure(&robot, &checker, planner.as_mut(), (&task.q_ready, &goal), args.seed)? else {
            eprintln!("warning: {name} found no path for the figure's query (no trajectory figure)");
            continue;
        };
        let title_q = format!("{name}: time-normalized joint trajectory ({:?} curve), goal marked", f.kind);
        let title_t = format!("joint torques after time scaling: T* = {:.3} s ({})", f.t_star, f.binding);
        let panels = [
            Panel {
                title: &title_q,
                x_label: "s",
                y_label: "q (rad)",
                series: f.joints,
                markers: goal.iter().map(|&g| (1.0, g)).collect(),
            },
            Panel { title: &title_t, x_label: "t (s)", y_label: "tau / tau_max", series: f.torques, markers: vec![] },
        ];
        let file = args.out.join(format!("trajectory_{name}.png"));
        line_panels(&file, &panels)?;
        eprintln!("wrote {}", file.display());
    }
    Ok(())
}

fn paths(args: &FigureArgs) -> CliResult<()> {
    let robot = args.robot.load()?;
    let dev = QueryFile::from_json(include_str!("../../../data/queries-dev.json"))?;
    mkdir(&args.out)?;
    let mut planners = planners(&args.planners)?
        .into_iter()
        .map(|n| Ok((n.clone(), make_planner(&n, &args.learned, &robot)?)))
        .collect::<CliResult<Vec<_>>>()?;
    // Three scenes where the straight line is blocked.
    for (q, drawn) in end_effector_paths(&robot, &dev, &mut planners, 3, args.seed)? {
        let boxes: Vec<([f64; 3], [f64; 3])> = q.boxes.iter().map(|b| (b.min(), b.max())).collect();
        let file = args.out.join(format!("paths_query{}.png", q.id));
        let title = format!("end-effector paths, dev query {} ({} boxes)", q.id, q.boxes.len());
        path_projections(&file, &title, &boxes, &drawn)?;
        eprintln!("wrote {}", file.display());
    }
    Ok(())
}

fn spatial(args: &SpatialArgs) -> CliResult<()> {
    let a = &args.common;
    let robot = a.robot.load()?;
    let task = CatchTask::new(robot.clone(), CatchSetup::default()).ok_or("no catch-ready configuration")?;
    mkdir(&a.out)?;
    for name in planners(&a.planners)? {
        let mut planner = make_planner(&name, &a.learned, &robot)?;
        let grid = spatial_grid(&task, planner.as_mut(), args.grid, args.runs, a.seed, &mut Bars::default())
            .ok_or("the robot's collision model was rejected")?;
        let file = a.out.join(format!("spatial_{name}.png"));
        let title = format!("{name}: median planning time (us) over intercept points");
        heat_map(&file, &title, "y (m)", "z (m)", grid.y, grid.z, &grid.cells)?;
        crate::plan_cmd::write_file(&a.out.join(format!("spatial_{name}.csv")), &grid.csv())?;
        eprintln!("wrote {}", file.display());
    }
    Ok(())
}

fn training(args: &TrainingFigureArgs) -> CliResult<()> {
    let source = flashplan_learned::ModelSource::from_option(args.model.as_deref());
    let csv = source.metrics_csv()?;
    let rows =
        crate::network_cmd::parse_metrics(&csv).map_err(|e| format!("{}: metrics.csv: {e}", source.describe()))?;
    mkdir(&args.out)?;
    let file = args.out.join("fig8_feasibility_accuracy.png");
    crate::network_cmd::plot_feasibility_accuracy(&file, &rows)?;
    eprintln!("wrote {}", file.display());
    Ok(())
}
