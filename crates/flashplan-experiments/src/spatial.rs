//! Fig. 5: a planner's median planning time over a grid of intercept points on the disk, from
//! the catch-ready configuration to each point's fastest catch goal (the ball thrown at a
//! fixed |v_x| from the launch point straight in front of it), in an empty scene.
use std::fmt::Write as _;

use flashplan_planning::progress::Progress;
use flashplan_planning::{PlanRequest, QueryPlanner, Termination};
use flashplan_robot::JointVector;
use flashplan_scene::CollisionChecker;
use flashplan_sim::Ball;

use crate::catching::{catch_goals, catch_pose, CatchTask, Throw};

/// |v_x| of the grid's throws (m/s).
pub const SPATIAL_SPEED: f64 = 8.0;

/// Height of the grid's launch points (m).
pub const SPATIAL_LAUNCH_HEIGHT: f64 = 1.1;

/// The catch goal (the fastest IK solution) for an intercept point, the ball thrown at
/// `speed` from the launch point straight in front of it at [`SPATIAL_LAUNCH_HEIGHT`].
pub fn catch_goal(
    task: &CatchTask,
    checker: &CollisionChecker,
    intercept: [f64; 3],
    speed: f64,
) -> Option<JointVector> {
    let launch = [task.setup.launch_x, intercept[1], SPATIAL_LAUNCH_HEIGHT];
    let (v0, t) = Ball::launch_velocity(launch, intercept, -speed, task.setup.gravity)?;
    let throw = Throw { launch, velocity: v0, intercept, speed_x: speed, flight_time: t };
    catch_goals(task, &catch_pose(&task.setup, &throw), checker).first().copied()
}

/// The grid of one planner.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialGrid {
    /// `cells[j][i]`: row j (z, bottom up), column i (y): the median planning time (us), None
    /// outside the disk, without a catch goal or never solved.
    pub cells: Vec<Vec<Option<f64>>>,
    /// The y and z ranges the cells cover (m): the disk's bounding square.
    pub y: (f64, f64),
    /// See `y`.
    pub z: (f64, f64),
}

impl SpatialGrid {
    /// The cell centre (y, z) of column i, row j.
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        let n = self.cells.len() as f64;
        (
            self.y.0 + (self.y.1 - self.y.0) * (i as f64 + 0.5) / n,
            self.z.0 + (self.z.1 - self.z.0) * (j as f64 + 0.5) / n,
        )
    }

    /// spatial_NAME.csv: `y,z,median_planning_time_us` for every cell with a time.
    pub fn csv(&self) -> String {
        let mut csv = String::from("y,z,median_planning_time_us\n");
        for (j, row) in self.cells.iter().enumerate() {
            for (i, cell) in row.iter().enumerate() {
                if let Some(median) = cell {
                    let (y, z) = self.centre(i, j);
                    let _ = writeln!(csv, "{y:.4},{z:.4},{median:.1}");
                }
            }
        }
        csv
    }
}

/// `planner`'s grid: `n` x `n` cells (at least 2) over the disk, `runs` seeds (`seed`, `seed` + 1,
/// ...) per cell with a 1 s limit each, the median of the solved ones kept.
pub fn spatial_grid(
    task: &CatchTask,
    planner: &mut dyn QueryPlanner,
    n: usize,
    runs: usize,
    seed: u64,
    progress: &mut dyn Progress,
) -> Option<SpatialGrid> {
    let robot = &task.robot;
    let checker = CollisionChecker::new(robot, &flashplan_scene::Scene::empty(robot.default_floor_z)).ok()?;
    let n = n.max(2);
    let (c, r) = (task.setup.disk_center, task.setup.disk_radius);
    let mut grid = SpatialGrid { cells: vec![vec![None; n]; n], y: (c[1] - r, c[1] + r), z: (c[2] - r, c[2] + r) };
    progress.start(planner.name().to_string().as_str(), (n * n) as u64);
    for j in 0..n {
        for i in 0..n {
            progress.advance(1);
            let (y, z) = grid.centre(i, j);
            if (y - c[1]).powi(2) + (z - c[2]).powi(2) > r * r {
                continue;
            }
            let Some(goal) = catch_goal(task, &checker, [task.setup.plane_x, y, z], SPATIAL_SPEED) else { continue };
            let mut times: Vec<f64> = (0..runs.max(1))
                .filter_map(|k| {
                    let req = PlanRequest {
                        termination: Termination::time_limit_s(1.0),
                        seed: seed + k as u64,
                        simplify: false,
                    };
                    let r = planner.plan(&checker, &task.q_ready, &goal, &req).ok()?;
                    r.success.then_some(r.planning_time_us)
                })
                .collect();
            if times.is_empty() {
                continue;
            }
            times.sort_by(f64::total_cmp);
            grid.cells[j][i] = Some(times[times.len() / 2]);
        }
    }
    progress.finish();
    Some(grid)
}
