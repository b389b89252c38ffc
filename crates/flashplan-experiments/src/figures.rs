//! The data of Figs. 6-7: one catch motion's time-normalized joint trajectory and its torques
//! after time scaling, and the end-effector paths of several planners on the same queries.
use flashplan_control::timing::{TimingError, TimingSamples, DEFAULT_SAMPLES};
use flashplan_planning::path::{certify_executed_curve, CurveError, CurveKind, ExecutedCurve};
use flashplan_planning::{PlanError, PlanRequest, QueryPlanner, Termination};
use flashplan_robot::dynamics::DynamicsWorkspace;
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::collision::CollisionError;
use flashplan_scene::{CollisionChecker, Query, QueryFile};
use thiserror::Error;

/// Why a figure's data cannot be computed.
#[derive(Debug, Error)]
pub enum FigureError {
    /// A scene the checker rejects.
    #[error(transparent)]
    Collision(#[from] CollisionError),
    /// The planner refused the query.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The plan's curve cannot be built.
    #[error(transparent)]
    Curve(#[from] CurveError),
    /// The curve cannot be time-scaled.
    #[error(transparent)]
    Timing(#[from] TimingError),
}

/// Named (x, y) series.
pub type Series = Vec<(String, Vec<(f64, f64)>)>;

/// Fig. 6-7 for one planner: the motion from the ready pose to a catch goal.
#[derive(Debug, Clone)]
pub struct TrajectoryFigure {
    /// The executed curve's kind.
    pub kind: CurveKind,
    /// q_i(s), s in [0, 1] (201 points per joint).
    pub joints: Series,
    /// tau_i(t) / tau_max,i after time scaling.
    pub torques: Series,
    /// The scaled duration (s).
    pub t_star: f64,
    /// What binds it (torque or velocity) and on which joint, as text.
    pub binding: String,
}

/// The trajectory figure of `planner`'s plan from `q_ready` to `goal` in `checker`'s scene
/// (1 s, simplified; a classical path certified, a learned one executed as predicted); None
/// when it finds no path.
pub fn trajectory_figure(
    robot: &RobotModel,
    checker: &CollisionChecker,
    planner: &mut dyn QueryPlanner,
    (q_ready, goal): (&JointVector, &JointVector),
    seed: u64,
) -> Result<Option<TrajectoryFigure>, FigureError> {
    let req = PlanRequest { termination: Termination::time_limit_s(1.0), seed, simplify: true };
    let r = planner.plan(checker, q_ready, goal, &req)?;
    if !r.success {
        return Ok(None);
    }
    let curve = match r.times {
        Some(_) => r.executed()?,
        None => ExecutedCurve::through(certify_executed_curve(checker, &r.path), &r.path)?,
    };
    let mut ws = DynamicsWorkspace::default();
    let samples = TimingSamples::new(robot, &curve, DEFAULT_SAMPLES, &mut ws)?;
    let scaled = samples.solve(robot, 1.0)?;
    let t = scaled.t_star.max(1e-9);
    let joints = (0..7)
        .map(|i| {
            let pts = (0..=200).map(|k| (k as f64 / 200.0, curve.position(k as f64 / 200.0)[i])).collect();
            (format!("q{}", i + 1), pts)
        })
        .collect();
    let torques = (0..7)
        .map(|i| {
            let pts = samples.s.iter().zip(samples.a.iter().zip(&samples.g));
            let pts = pts.map(|(s, (a, g))| (s * t, (a[i] / (t * t) + g[i]) / robot.effort_limits[i])).collect();
            (format!("tau{} / max", i + 1), pts)
        })
        .collect();
    let binding = format!("{:?}-bound, joint {}", scaled.binding, scaled.binding_joint);
    Ok(Some(TrajectoryFigure { kind: curve.kind, joints, torques, t_star: scaled.t_star, binding }))
}

/// End-effector positions along each planner's executed curve (201 points), per query.
pub type EndEffectorPaths = Vec<(String, Vec<[f64; 3]>)>;

/// The first `count` queries of `file` whose straight line is blocked (start and goal valid),
/// each with the end-effector path of every planner that solves it (2 s, simplified).
pub fn end_effector_paths(
    robot: &RobotModel,
    file: &QueryFile,
    planners: &mut [(String, Box<dyn QueryPlanner>)],
    count: usize,
    seed: u64,
) -> Result<Vec<(Query, EndEffectorPaths)>, FigureError> {
    let mut poses = FramePoses::default();
    let mut out = Vec::new();
    for q in &file.queries {
        if out.len() == count {
            break;
        }
        let checker = CollisionChecker::new(robot, &q.scene(file.floor_z))?;
        if !checker.is_valid(&q.q_init) || !checker.is_valid(&q.q_goal) || checker.is_motion_valid(&q.q_init, &q.q_goal)
        {
            continue;
        }
        let mut paths = Vec::new();
        for (name, planner) in planners.iter_mut() {
            let req = PlanRequest { termination: Termination::time_limit_s(2.0), seed, simplify: true };
            let r = planner.plan(&checker, &q.q_init, &q.q_goal, &req)?;
            if !r.success {
                continue;
            }
            let curve = r.executed()?;
            let pts = (0..=200)
                .map(|k| {
                    forward_kinematics(robot, &curve.position(k as f64 / 200.0), &mut poses);
                    let p = end_effector_pose(robot, &poses).position;
                    [p.x, p.y, p.z]
                })
                .collect();
            paths.push((name.clone(), pts));
        }
        out.push((q.clone(), paths));
    }
    Ok(out)
}
