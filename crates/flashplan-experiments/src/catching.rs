//! Ball catching (SPEC 6, version 2). A throw starts 4 m in front of the interception plane
//! x = 0.8 m and crosses it at an intercept point on the disk of radius 0.20 m around
//! (0.8, 0, 0.40); the robot learns the ball's state 100 ms after launch. Then, all of it
//! counted in t_plan and measured live: the catch pose (catcher centre at the intercept point,
//! flange z axis against the ball's velocity there, roll free), up to [`CATCH_IK_SOLUTIONS`]
//! collision-free IK solutions warm-started from the ready pose's table of solutions over the
//! disk, the goals ranked by their time-scaled straight line, planning to the goal set with any
//! planner, and the time parametrization of the executed curve (TOPP-RA by default, or the
//! paper's uniform scaling). The trajectory runs in the simulator from t_plan on under
//! computed-torque control. Success: the plan exists, the robot never collides, and when the
//! ball reaches the plane the catcher centre is within 5 cm of it and the flange z axis within
//! 20 degrees of the reversed ball velocity.
use std::time::Instant;

use flashplan_control::timing::{time_scale, TimingSamples};
use flashplan_control::topp::{topp, ToppError, ToppLimits, ToppProfile};
use flashplan_control::{ControlMode, Controller, Gains};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::{PlanRequest, QueryPlanner, Termination};
use flashplan_robot::dynamics::{gravity, DynamicsWorkspace};
use flashplan_robot::ik::{solve_ik_seeded, IkOptions};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{JointVector, Pose, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, RandomBoxesV1, Scene};
use flashplan_sim::{ArmSimulator, Ball, StepEvent, DEFAULT_DT};
use nalgebra::{Matrix3, Vector3};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::perception::{available, estimate, observe, PerceptionSettings, PredictedIntercept};

/// Distinct IK solutions sought per catch pose; the fastest reachable one is the goal.
pub const CATCH_IK_SOLUTIONS: usize = 16;

/// Distinct IK solutions a re-plan seeks: the one nearest the previous goal continues the
/// motion, so a few suffice.
pub const REPLAN_IK_SOLUTIONS: usize = 4;

/// Solutions closer than this (max-norm, rad) count as one goal.
pub const DISTINCT_GOAL_RAD: f64 = 0.05;

/// Samples of the straight-line time scaling that ranks the goals (the closed form of
/// [`TimingSamples::solve`]; 24 samples rank like 200 and cost an eighth).
pub const RANKING_SAMPLES: usize = 24;

/// A catch pose with no exact IK solution is taken within this distance (m) and angle (rad) of
/// the catcher axis: 1/5 of the success test's 5 cm and 1/7 of its 20 degrees.
pub const GOAL_POSITION_TOLERANCE: f64 = 0.01;
/// See [`GOAL_POSITION_TOLERANCE`].
pub const GOAL_ANGLE_TOLERANCE: f64 = 0.05;

/// Catch poses with no goal within the tolerances above get one within [`RIM_ANGLE_TOLERANCE`]
/// of the axis, from the first [`RIM_SEEDS`] warm starts (the ready pose and the nearest sample
/// pose's solutions) and [`RIM_RESTARTS`] random restarts weighting orientation by
/// [`RIM_ORIENTATION_WEIGHT`] (position first).
pub const RIM_ANGLE_TOLERANCE: f64 = 0.2;
/// See [`RIM_ANGLE_TOLERANCE`].
pub const RIM_SEEDS: usize = 1 + TABLE_SOLUTIONS;

/// See [`RIM_ANGLE_TOLERANCE`].
pub const RIM_RESTARTS: usize = 8;
/// See [`RIM_ANGLE_TOLERANCE`].
pub const RIM_ORIENTATION_WEIGHT: f64 = 0.1;

/// Solutions per sample pose kept in the ready pose's table (the fastest from it).
pub const TABLE_SOLUTIONS: usize = 8;

/// Random restarts of the table's second search, from the chosen ready pose: fast solutions
/// of the upper disk lie in branches the candidates' warm starts miss (two more catches of
/// 1,000 at zero latency, seed 0; docs/decisions.md).
pub const TABLE_RESTARTS: usize = 200;

/// Sample poses nearest the catch pose whose table solutions warm-start the catch IK.
pub const WARM_START_POSES: usize = 3;

/// Why a catching set-up is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CatchError {
    #[error("unknown timing `{0}` (valid: topp, uniform)")]
    /// No timing has this name.
    UnknownTiming(String),
    /// A geometry or distribution that cannot make throws (the message names the value).
    #[error("catch setup: {0}")]
    InvalidSetup(String),
}

/// How the catch motion is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CatchTiming {
    /// Time-optimal parametrization (TOPP-RA) of the executed curve: the default.
    Topp,
    /// The paper's uniform torque-constrained scaling t = s T*.
    Uniform,
}

impl CatchTiming {
    /// The CLI's name (`topp`, `uniform`).
    pub fn name(self) -> &'static str {
        match self {
            CatchTiming::Topp => "topp",
            CatchTiming::Uniform => "uniform",
        }
    }

    /// The timing called `name`.
    pub fn parse(name: &str) -> Result<CatchTiming, CatchError> {
        match name {
            "topp" => Ok(CatchTiming::Topp),
            "uniform" => Ok(CatchTiming::Uniform),
            other => Err(CatchError::UnknownTiming(other.to_string())),
        }
    }
}

/// Geometry and timing of the catching task (SPEC 6 v2 values by default).
#[derive(Debug, Clone, Copy)]
pub struct CatchSetup {
    /// x of the interception plane (m).
    pub plane_x: f64,
    /// Centre of the interception disk (m; its x is `plane_x`).
    pub disk_center: [f64; 3],
    /// Radius of the interception disk (m).
    pub disk_radius: f64,
    /// x of the launch points (m).
    pub launch_x: f64,
    /// Range of the launch height (m).
    pub launch_height: (f64, f64),
    /// Range of the launch's lateral offset y (m).
    pub launch_lateral: (f64, f64),
    /// Baseline approach speeds |v_x| (m/s), uniform.
    pub speed: (f64, f64),
    /// Perception to the start of planning (s): the time the ball flies before t_arr counts.
    pub perception_latency: f64,
    /// Gravity's magnitude (m/s^2).
    pub gravity: f64,
    /// Success: the catcher centre within this distance of the ball (m).
    pub success_distance: f64,
    /// Success: the catcher axis within this angle of the reversed ball velocity (degrees).
    pub success_angle_deg: f64,
    /// Scenes: up to this many boxes from random-boxes-v1 (0..=max, uniform).
    pub max_boxes: usize,
    /// Planner budget per episode (s).
    pub planning_time_limit: f64,
    /// Controller bandwidth (computed torque) when executing.
    pub bandwidth: f64,
    /// Fraction of every torque limit the timing leaves to the feedback (0.1: the trajectory
    /// uses 90 %): a time-optimal trajectory rides its limits, and the controller saturates.
    pub torque_margin: f64,
    /// How the ball is seen (noise 0: the exact state at `perception_latency`, the paper's).
    pub perception: PerceptionSettings,
    /// When and how a re-planning episode re-plans.
    pub replan: ReplanSettings,
}

/// When a re-planning episode re-plans (SPEC 6, re-planning).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplanSettings {
    /// A re-plan starts this far (s) ahead on the executing trajectory; one that takes longer
    /// to plan and time is late and dropped, so the motion never waits for the planner.
    pub lead_s: f64,
    /// Re-plan when the predicted catch point moves more than this (m) from the executing
    /// plan's...
    pub tolerance_m: f64,
    /// ...or its catch axis turns more than this (degrees).
    pub tolerance_deg: f64,
}

impl Default for ReplanSettings {
    fn default() -> Self {
        ReplanSettings { lead_s: 0.005, tolerance_m: 0.005, tolerance_deg: 2.0 }
    }
}

impl Default for CatchSetup {
    fn default() -> Self {
        CatchSetup {
            plane_x: 0.8,
            disk_center: [0.8, 0.0, 0.40],
            disk_radius: 0.20,
            launch_x: 4.8,
            launch_height: (0.8, 1.4),
            launch_lateral: (-0.3, 0.3),
            speed: (5.0, 10.0),
            perception_latency: 0.1,
            gravity: 9.81,
            success_distance: 0.05,
            success_angle_deg: 20.0,
            max_boxes: 3,
            planning_time_limit: 1.0,
            bandwidth: 40.0,
            torque_margin: 0.1,
            perception: PerceptionSettings::default(),
            replan: ReplanSettings::default(),
        }
    }
}

impl CatchSetup {
    /// Rejects geometry that cannot make throws (the launch behind the plane, a negative
    /// radius, empty or reversed ranges, non-finite values).
    pub fn validate(&self) -> Result<(), CatchError> {
        let invalid = |m: String| Err(CatchError::InvalidSetup(m));
        let finite = [
            self.plane_x,
            self.disk_radius,
            self.launch_x,
            self.launch_height.0,
            self.launch_height.1,
            self.launch_lateral.0,
            self.launch_lateral.1,
            self.speed.0,
            self.speed.1,
            self.perception_latency,
            self.gravity,
            self.torque_margin,
        ]
        .iter()
        .chain(&self.disk_center)
        .all(|v| v.is_finite());
        if !finite {
            return invalid("every value must be finite".into());
        }
        if self.launch_x <= self.plane_x {
            return invalid(format!(
                "the launch x ({}) must be in front of the plane x ({})",
                self.launch_x, self.plane_x
            ));
        }
        if (self.disk_center[0] - self.plane_x).abs() > 1e-9 {
            return invalid(format!(
                "the disk centre x ({}) must be the plane x ({})",
                self.disk_center[0], self.plane_x
            ));
        }
        if self.disk_radius < 0.0 {
            return invalid(format!("the disk radius must be >= 0, got {}", self.disk_radius));
        }
        for (name, (lo, hi)) in
            [("launch height", self.launch_height), ("launch lateral", self.launch_lateral), ("speed", self.speed)]
        {
            if lo > hi {
                return invalid(format!("{name}: the range [{lo}, {hi}] is reversed"));
            }
        }
        if self.speed.0 <= 0.0 {
            return invalid(format!("speeds must be > 0 m/s, got {}", self.speed.0));
        }
        if !(0.0..1.0).contains(&self.torque_margin) {
            return invalid(format!("the torque margin must be in [0, 1), got {}", self.torque_margin));
        }
        self.perception.validate().map_err(CatchError::InvalidSetup)?;
        let r = &self.replan;
        if !(r.lead_s.is_finite() && r.lead_s >= DEFAULT_DT) {
            return invalid(format!(
                "the re-plan lead must be >= one simulator step ({DEFAULT_DT} s), got {}",
                r.lead_s
            ));
        }
        if !(r.tolerance_m.is_finite() && r.tolerance_m >= 0.0 && r.tolerance_deg.is_finite() && r.tolerance_deg >= 0.0)
        {
            return invalid(format!(
                "the re-plan tolerances must be finite and >= 0, got {} m and {} degrees",
                r.tolerance_m, r.tolerance_deg
            ));
        }
        Ok(())
    }

    /// A baseline throw: |v_x| uniform in `speed`, then [`CatchSetup::throw`].
    pub fn baseline_throw(&self, rng: &mut ChaCha8Rng) -> Throw {
        let speed = uniform(rng, self.speed);
        self.throw(speed, rng)
    }
}
/// One throw.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Throw {
    /// Where the ball leaves (m).
    pub launch: [f64; 3],
    /// Its initial velocity (m/s).
    pub velocity: [f64; 3],
    /// Where it crosses the interception plane (m).
    pub intercept: [f64; 3],
    /// |v_x| (m/s).
    pub speed_x: f64,
    /// Launch to plane (s).
    pub flight_time: f64,
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * unit(rng)
}

impl CatchSetup {
    /// A throw at approach speed `speed_x` with a uniform intercept point on the disk.
    pub fn throw(&self, speed_x: f64, rng: &mut ChaCha8Rng) -> Throw {
        let r = self.disk_radius * unit(rng).sqrt();
        let a = std::f64::consts::TAU * unit(rng);
        let intercept = [self.plane_x, self.disk_center[1] + r * a.cos(), self.disk_center[2] + r * a.sin()];
        let launch = [self.launch_x, uniform(rng, self.launch_lateral), uniform(rng, self.launch_height)];
        let (velocity, flight_time) = Ball::launch_velocity(launch, intercept, -speed_x.abs(), self.gravity)
            .expect("the launch is in front of the plane");
        Throw { launch, velocity, intercept, speed_x: speed_x.abs(), flight_time }
    }

    /// Boxes that block neither the ball's flight (sampled every 2 cm, 0.05 m clearance) nor the
    /// catch (0.25 m around the intercept point), nor the catch-ready configuration.
    pub fn scene(&self, robot: &RobotModel, throw: &Throw, q_ready: &JointVector, rng: &mut ChaCha8Rng) -> Scene {
        let count = (unit(rng) * (self.max_boxes + 1) as f64) as usize;
        let generator = RandomBoxesV1::default();
        let ball = Ball { position: throw.launch, velocity: throw.velocity, gravity: self.gravity };
        let mut boxes: Vec<AlignedBox> = Vec::new();
        let mut tries = 0;
        while boxes.len() < count.min(self.max_boxes) && tries < 200 {
            tries += 1;
            let (mut candidates, _) = generator.scene(rng.next_u64(), 0);
            let b = candidates.swap_remove(0);
            let near = |p: [f64; 3], margin: f64| b.distance_squared(p) < margin * margin;
            let steps = (throw.flight_time / 0.002).ceil() as usize;
            let blocks_flight =
                (0..=steps).any(|k| near(ball.state(throw.flight_time * k as f64 / steps as f64).0, 0.05));
            if blocks_flight || near(throw.intercept, 0.25) {
                continue;
            }
            let mut trial = boxes.clone();
            trial.push(b);
            let scene = Scene { boxes: trial, obstacles: Vec::new(), floor_z: robot.default_floor_z };
            if CollisionChecker::new(robot, &scene).map(|c| c.is_valid(q_ready)).unwrap_or(false) {
                boxes.push(b);
            }
        }
        Scene { boxes, obstacles: Vec::new(), floor_z: robot.default_floor_z }
    }
}

/// Flange orientation for a catch: z against the ball's velocity; x the component of
/// `reference_x` orthogonal to it (the catcher is round, so roll about z is free).
pub fn catch_rotation(ball_velocity: [f64; 3], reference_x: Vector3<f64>) -> Matrix3<f64> {
    let z = -Vector3::from(ball_velocity).normalize();
    let mut x = reference_x - z * reference_x.dot(&z);
    if x.norm() < 1e-6 {
        x = Vector3::z() - z * z.z;
    }
    let x = x.normalize();
    let y = z.cross(&x);
    Matrix3::from_columns(&[x, y, z])
}

/// The catch pose of a throw: catcher centre at the intercept point, flange z against the
/// ball's velocity there.
pub fn catch_pose(setup: &CatchSetup, throw: &Throw) -> Pose {
    let ball = Ball { position: throw.launch, velocity: throw.velocity, gravity: setup.gravity };
    let (_, v) = ball.state(throw.flight_time);
    Pose { rotation: catch_rotation(v, -Vector3::z()), position: Vector3::from(throw.intercept) }
}

/// Duration of the uniform torque-constrained scaling of the straight line a -> b (the spline
/// through the two points, [`RANKING_SAMPLES`] samples, the closed form): how the goals rank.
pub fn straight_line_time(
    robot: &RobotModel,
    a: &JointVector,
    b: &JointVector,
    alpha: f64,
    ws: &mut DynamicsWorkspace,
) -> f64 {
    let Ok(curve) = ExecutedCurve::through(CurveKind::Spline, &[*a, *b]) else {
        return f64::INFINITY;
    };
    TimingSamples::new(robot, &curve, RANKING_SAMPLES, ws)
        .and_then(|t| t.solve(robot, alpha))
        .map_or(f64::INFINITY, |t| t.t_star)
}

/// A lower bound of [`straight_line_time`]: the spline's peak joint speed is 1.5 |dq| / T.
fn velocity_bound(robot: &RobotModel, a: &JointVector, b: &JointVector) -> f64 {
    (0..7).map(|i| 1.5 * (a[i] - b[i]).abs() / robot.velocity_limits[i]).fold(0.0, f64::max)
}

/// The catch poses the ready pose is optimised for, and whose IK solutions warm-start the
/// catch IK: the disk centre and two rings (6 points at half the radius, 12 at the rim), each
/// for the slowest, middle and fastest baseline speed from the middle launch point.
pub fn disk_sample_poses(setup: &CatchSetup) -> Vec<Pose> {
    let [cx, cy, cz] = setup.disk_center;
    let mut points = vec![[cx, cy, cz]];
    for (ring, count) in [(0.5, 6), (1.0, 12)] {
        for k in 0..count {
            let a = std::f64::consts::TAU * k as f64 / count as f64;
            let r = ring * setup.disk_radius;
            points.push([setup.plane_x, cy + r * a.cos(), cz + r * a.sin()]);
        }
    }
    let launch = [
        setup.launch_x,
        0.5 * (setup.launch_lateral.0 + setup.launch_lateral.1),
        0.5 * (setup.launch_height.0 + setup.launch_height.1),
    ];
    let speeds = [setup.speed.0, 0.5 * (setup.speed.0 + setup.speed.1), setup.speed.1];
    let mut poses = Vec::new();
    for p in &points {
        for &v in &speeds {
            if let Some((velocity, flight_time)) = Ball::launch_velocity(launch, *p, -v, setup.gravity) {
                let throw = Throw { launch, velocity, intercept: *p, speed_x: v, flight_time };
                poses.push(catch_pose(setup, &throw));
            }
        }
    }
    poses
}

/// The catch-ready configuration and how it was chosen.
#[derive(Debug, Clone, Serialize)]
pub struct ReadyPose {
    /// The configuration.
    pub q: JointVector,
    /// The objective: p90 over [`disk_sample_poses`] of the time (uniform scaling of the
    /// straight line, s) to the fastest of that pose's IK solutions.
    pub p90_s: f64,
    /// The median of the same times (s).
    pub median_s: f64,
    /// Their maximum (s).
    pub max_s: f64,
    /// Collision-free IK solutions of the disk-centre pose that were compared.
    pub candidates: usize,
    /// Sample poses (and how many have an IK solution).
    pub sample_poses: usize,
    /// Of those, with an IK solution.
    pub reachable_poses: usize,
    /// Per sample pose, its [`TABLE_SOLUTIONS`] fastest IK solutions from `q`: the warm starts
    /// of the catch IK.
    #[serde(skip)]
    pub table: Vec<(Pose, Vec<JointVector>)>,
}

impl ReadyPose {
    /// The configuration and how it was chosen, in one sentence (table1.md, `flashplan catch`).
    pub fn describe(&self) -> String {
        format!(
            "Catch-ready configuration q = [{}]: of {} collision-free IK solutions of the disk-centre catch pose, the one with the lowest p90 time to the fastest IK solution of {} catch poses over the disk ({} reachable): p90 {:.3} s, median {:.3} s, max {:.3} s (uniform scaling of the straight line).",
            self.q.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
            self.candidates,
            self.sample_poses,
            self.reachable_poses,
            self.p90_s,
            self.median_s,
            self.max_s
        )
    }
}

/// Chooses the catch-ready configuration (SPEC 6): among up to 32 distinct collision-free IK
/// solutions of the disk-centre catch pose (the middle throw's direction, roll free), the one
/// that minimises the p90 over [`disk_sample_poses`] of the time to reach the pose's fastest IK
/// solution, timed by the uniform scaling of the straight line (ties: the lower median).
/// The sample poses' solutions are found warm-started from every candidate, plus random
/// restarts; the table of warm starts then comes from a second search per pose around the
/// chosen configuration ([`TABLE_RESTARTS`]). Deterministic (fixed IK seeds).
pub fn optimise_ready_pose(robot: &RobotModel, setup: &CatchSetup) -> Option<ReadyPose> {
    let checker = CollisionChecker::new(robot, &Scene::empty(robot.default_floor_z)).ok()?;
    let poses = disk_sample_poses(setup);
    // The centre pose of the middle speed.
    let centre = poses[1.min(poses.len().checked_sub(1)?)];
    let many = IkOptions { max_attempts: 3000, solutions: 32, free_roll: true, distinct: 0.1, ..IkOptions::default() };
    let seed = [robot.ready_configuration];
    let candidates: Vec<JointVector> = solve_ik_seeded(robot, &centre, &seed, &many, |q| checker.is_valid(q))
        .ok()?
        .ok()?
        .into_iter()
        .map(|s| s.q)
        .collect();
    let some = IkOptions {
        max_attempts: candidates.len() + 200,
        solutions: 48,
        free_roll: true,
        distinct: DISTINCT_GOAL_RAD,
        // A pose at the rim of the workspace gets the solutions within the goal tolerances.
        near_tolerance: Some((GOAL_POSITION_TOLERANCE, GOAL_ANGLE_TOLERANCE)),
        ..IkOptions::default()
    };
    let table: Vec<(Pose, Vec<JointVector>)> = poses
        .iter()
        .map(|p| {
            let sols = solve_ik_seeded(robot, p, &candidates, &some, |q| checker.is_valid(q))
                .ok()
                .and_then(|r| r.ok())
                .map(|v| v.into_iter().map(|s| s.q).collect())
                .unwrap_or_default();
            (*p, sols)
        })
        .collect();
    let reachable = table.iter().filter(|(_, s)| !s.is_empty()).count();
    let mut ws = DynamicsWorkspace::default();
    let alpha = 1.0 - setup.torque_margin;
    let mut best: Option<(f64, f64, f64, JointVector)> = None;
    for c in &candidates {
        let mut times: Vec<f64> = table
            .iter()
            .filter(|(_, s)| !s.is_empty())
            .map(|(_, sols)| {
                let mut order: Vec<&JointVector> = sols.iter().collect();
                order.sort_by(|a, b| velocity_bound(robot, c, a).total_cmp(&velocity_bound(robot, c, b)));
                let mut fastest = f64::INFINITY;
                for s in order {
                    if velocity_bound(robot, c, s) >= fastest {
                        break;
                    }
                    fastest = fastest.min(straight_line_time(robot, c, s, alpha, &mut ws));
                }
                fastest
            })
            .collect();
        if times.is_empty() {
            continue;
        }
        times.sort_by(f64::total_cmp);
        let at = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
        let (p90, median, max) = (at(0.9), at(0.5), at(1.0));
        if best.is_none_or(|(bp, bm, _, _)| (p90, median) < (bp, bm)) {
            best = Some((p90, median, max, *c));
        }
    }
    let (p90_s, median_s, max_s, q) = best?;
    // The table keeps each pose's fastest solutions from the chosen pose: the catch IK's warm
    // starts land on fast goals. A second search per pose, from the chosen pose, the first
    // search's solutions and random restarts, finds the branches the candidates missed.
    let table = table
        .into_iter()
        .map(|(pose, first)| {
            let mut seeds = vec![q];
            seeds.extend(first.iter().copied());
            let thorough = IkOptions { max_attempts: seeds.len() + TABLE_RESTARTS, solutions: 400, ..some };
            let sols = match solve_ik_seeded(robot, &pose, &seeds, &thorough, |x| checker.is_valid(x)) {
                Ok(Ok(found)) => found.into_iter().map(|s| s.q).collect(),
                _ => first,
            };
            let mut timed: Vec<(f64, JointVector)> =
                sols.into_iter().map(|s| (straight_line_time(robot, &q, &s, alpha, &mut ws), s)).collect();
            timed.sort_by(|a, b| a.0.total_cmp(&b.0));
            (pose, timed.into_iter().take(TABLE_SOLUTIONS).map(|(_, s)| s).collect())
        })
        .collect();
    Some(ReadyPose {
        q,
        p90_s,
        median_s,
        max_s,
        candidates: candidates.len(),
        sample_poses: poses.len(),
        reachable_poses: reachable,
        table,
    })
}

/// Why an episode failed (or `Caught`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The ball is in the catcher.
    Caught,
    /// No valid IK solution for the catch pose: a failure of the episode, not of the planner.
    NoIkSolution,
    /// The planner gave no path.
    PlanningFailed,
    /// The fastest feasible execution ends after the ball arrives.
    TooLate,
    /// The arm hit an obstacle, the floor or itself.
    Collision,
    /// The catcher was too far from the ball.
    MissedDistance,
    /// The catcher faced the ball at too large an angle.
    MissedAngle,
}

/// The record of one episode.
#[derive(Debug, Clone, Serialize)]
pub struct Episode {
    /// The row's planner.
    pub planner: String,
    /// The row's timing.
    pub timing: CatchTiming,
    /// The throw's |v_x| (m/s).
    pub speed_x: f64,
    /// Where the ball crosses the plane.
    pub intercept: [f64; 3],
    /// How it ended.
    pub outcome: Outcome,
    /// Perception to arrival (s).
    pub t_arr: f64,
    /// IK, goal ranking, planning and time parametrization (s), or the replayed latency.
    pub t_plan: f64,
    /// The measured part of t_plan spent in IK and goal ranking (s).
    pub t_goals: f64,
    /// t_arr - t_plan: the time left to move (s).
    pub t_control: f64,
    /// Duration of the timed catch motion (s).
    pub t_star: f64,
    /// Distinct collision-free IK solutions found for the catch pose.
    pub goals: usize,
    /// Catcher centre to ball when the ball reaches the plane (m).
    pub distance: f64,
    /// Catcher axis to reversed ball velocity then (degrees).
    pub angle_deg: f64,
    /// Joint tracking error (max-norm, rad) when the ball reaches the plane, and its peak
    /// during the motion.
    pub tracking_error: f64,
    /// See `tracking_error`.
    pub peak_tracking_error: f64,
    /// Boxes in the scene.
    pub boxes: usize,
    /// Standard deviation of the perception noise (m; 0: the exact state).
    pub perception_noise_m: f64,
    /// Whether the episode re-planned from the moving arm.
    pub replan: bool,
    /// Re-plans that took over the motion.
    pub replans: usize,
    /// Re-plans dropped: late (longer than the lead), failed, or arriving after the ball.
    pub replans_dropped: usize,
    /// Each re-plan's IK, goal ranking, planning and timing (s), measured or overridden.
    #[serde(skip)]
    pub replan_times: Vec<f64>,
}

/// What every episode shares: the robot, the task and the catch-ready configuration.
#[derive(Debug, Clone)]
pub struct CatchTask {
    /// The robot.
    pub robot: RobotModel,
    /// The geometry, the throws and the success test.
    pub setup: CatchSetup,
    /// The catch-ready configuration every episode starts from.
    pub q_ready: JointVector,
    /// How it was chosen, with the warm-start table.
    pub ready: ReadyPose,
}

/// The catch motion in time: the executed curve and its parametrization.
enum Timed {
    Uniform(f64),
    Topp(ToppProfile),
}

impl Timed {
    fn duration(&self) -> f64 {
        match self {
            Timed::Uniform(t) => *t,
            Timed::Topp(p) => p.duration(),
        }
    }

    /// (s, s', s'') at time t (at rest at s = 1 afterwards).
    fn at(&self, t: f64) -> (f64, f64, f64) {
        match self {
            Timed::Uniform(total) => {
                if *total <= 0.0 || t >= *total {
                    (1.0, 0.0, 0.0)
                } else {
                    (t / total, 1.0 / total, 0.0)
                }
            }
            Timed::Topp(p) => {
                if t >= p.duration() {
                    (1.0, 0.0, 0.0)
                } else {
                    p.at(t)
                }
            }
        }
    }
}

/// The catch pose's goals: distinct collision-free IK solutions warm-started from the ready
/// pose and the table's solutions of the [`WARM_START_POSES`] nearest sample poses, ranked by
/// [`straight_line_time`] from the ready pose. When no descent meets the pose exactly, those
/// within [`GOAL_POSITION_TOLERANCE`] and [`GOAL_ANGLE_TOLERANCE`] are the goals; when there
/// are none either, position-first descents within [`RIM_ANGLE_TOLERANCE`], then 16 random
/// restarts.
pub fn catch_goals(task: &CatchTask, target: &Pose, checker: &CollisionChecker) -> Vec<JointVector> {
    catch_goals_from(task, target, checker, &task.q_ready, None)
}

/// [`catch_goals`] for a motion from `from` (a re-plan from a moving arm): the goals are
/// ranked by their straight-line time from `from`, and `previous` (the executing plan's goal,
/// near the new pose) is the first warm start.
pub fn catch_goals_from(
    task: &CatchTask,
    target: &Pose,
    checker: &CollisionChecker,
    from: &JointVector,
    previous: Option<&JointVector>,
) -> Vec<JointVector> {
    let (robot, setup) = (&task.robot, &task.setup);
    let gap = |p: &Pose| {
        (p.position - target.position).norm() + 0.3 * (p.rotation.column(2) - target.rotation.column(2)).norm()
    };
    let mut near: Vec<&(Pose, Vec<JointVector>)> = task.ready.table.iter().filter(|(_, s)| !s.is_empty()).collect();
    near.sort_by(|a, b| gap(&a.0).total_cmp(&gap(&b.0)));
    let mut seeds: Vec<JointVector> = previous.into_iter().copied().chain([task.q_ready]).collect();
    for (_, sols) in near.iter().take(WARM_START_POSES) {
        seeds.extend(sols.iter().copied());
    }
    // A pose the arm cannot reach exactly (the rim of the workspace) is taken within the goal
    // tolerances (TRAC-IK style bounds), from the same descents.
    let warm = IkOptions {
        max_attempts: seeds.len(),
        solutions: if previous.is_some() { REPLAN_IK_SOLUTIONS } else { CATCH_IK_SOLUTIONS },
        free_roll: true,
        distinct: DISTINCT_GOAL_RAD,
        near_tolerance: Some((GOAL_POSITION_TOLERANCE, GOAL_ANGLE_TOLERANCE)),
        max_iterations: 40,
        ..IkOptions::default()
    };
    let solve = |starts: &[JointVector], options: &IkOptions| -> Vec<JointVector> {
        match solve_ik_seeded(robot, target, starts, options, |q| checker.is_valid(q)) {
            Ok(Ok(s)) => s.into_iter().map(|x| x.q).collect(),
            _ => Vec::new(),
        }
    };
    let mut goals = solve(&seeds, &warm);
    if goals.is_empty() {
        // Beyond the rim the position comes first: the catch needs the catcher at the ball
        // and tolerates a tilt of its axis (the success cone is 20 degrees).
        let rim = IkOptions {
            max_attempts: RIM_SEEDS.min(seeds.len()) + RIM_RESTARTS,
            orientation_weight: RIM_ORIENTATION_WEIGHT,
            near_tolerance: Some((GOAL_POSITION_TOLERANCE, RIM_ANGLE_TOLERANCE)),
            max_iterations: 60,
            ..warm
        };
        goals = solve(&seeds[..RIM_SEEDS.min(seeds.len())], &rim);
    }
    if goals.is_empty() {
        goals = solve(&seeds[..1], &IkOptions { max_attempts: 16, max_iterations: 60, ..warm });
    }
    let mut poses = FramePoses::default();
    let mut ws = DynamicsWorkspace::default();
    let alpha = 1.0 - setup.torque_margin;
    let mut time = |g: &JointVector| straight_line_time(robot, from, g, alpha, &mut ws);
    // Each goal as found or with its free roll turned toward the start, whichever is faster.
    let mut timed: Vec<(f64, JointVector)> = goals
        .into_iter()
        .map(|g| {
            let own = (time(&g), g);
            let rolled = roll_toward(robot, &g, from, &mut poses).filter(|r| *r != g && checker.is_valid(r));
            match rolled.map(|r| (time(&r), r)) {
                Some(rolled) if rolled.0 < own.0 => rolled,
                _ => own,
            }
        })
        .collect();
    timed.sort_by(|a, b| a.0.total_cmp(&b.0));
    if let Some(previous) = previous {
        // A moving arm heads for the previous goal: the goal nearest it continues the motion
        // (the straight-line time counts from rest and would turn the arm around).
        let gap = |g: &JointVector| g.iter().zip(previous).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        timed.sort_by(|a, b| gap(&a.1).total_cmp(&gap(&b.1)));
    }
    timed.into_iter().map(|(_, g)| g).collect()
}

/// `goal` with the last joint turned to `reference`'s (within its limits) when that leaves the
/// catcher's centre and axis where they are: the catcher is round, so its roll is free, and a
/// free roll left far from the ready pose would make the wrist joint the slowest of the move.
pub fn roll_toward(
    robot: &RobotModel,
    goal: &JointVector,
    reference: &JointVector,
    poses: &mut FramePoses,
) -> Option<JointVector> {
    let last = robot.joints.len() - 1;
    let mut rolled = *goal;
    rolled[last] = reference[last].clamp(robot.joints[last].lower, robot.joints[last].upper);
    forward_kinematics(robot, goal, poses);
    let before = end_effector_pose(robot, poses);
    forward_kinematics(robot, &rolled, poses);
    let after = end_effector_pose(robot, poses);
    let same = (before.position - after.position).norm() < 1e-9
        && (before.rotation.column(2) - after.rotation.column(2)).norm() < 1e-9;
    same.then_some(rolled)
}

/// How one episode runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOptions {
    /// How the first plan is timed (re-plans start moving, so they always use TOPP).
    pub timing: CatchTiming,
    /// The planner's seed (and, with the throw, the perception noise's).
    pub seed: u64,
    /// Replaces every measured plan-and-time step (the first plan and each re-plan) when given
    /// (s): replayed latencies, or zero.
    pub latency_override: Option<f64>,
    /// Re-plan from the moving arm whenever the predicted catch pose moves (SPEC 6).
    pub replan: bool,
}

impl EpisodeOptions {
    /// One-shot planning with `timing`, the planner seeded with `seed`, measured latencies.
    pub fn one_shot(timing: CatchTiming, seed: u64) -> EpisodeOptions {
        EpisodeOptions { timing, seed, latency_override: None, replan: false }
    }
}

impl CatchTask {
    /// The task with its optimised catch-ready configuration (None when the disk centre has no
    /// collision-free IK solution).
    pub fn new(robot: RobotModel, setup: CatchSetup) -> Option<CatchTask> {
        let ready = optimise_ready_pose(&robot, &setup)?;
        Some(CatchTask { robot, setup, q_ready: ready.q, ready })
    }

    /// The same task seen through `perception` (the ready pose does not depend on it).
    pub fn with_perception(&self, perception: PerceptionSettings) -> CatchTask {
        let mut task = self.clone();
        task.setup.perception = perception;
        task
    }

    /// Runs one one-shot episode: t_plan measured live, or `latency_override` (replayed) in
    /// its place.
    pub fn episode(
        &self,
        throw: &Throw,
        scene: &Scene,
        planner: &mut dyn QueryPlanner,
        timing: CatchTiming,
        seed: u64,
        latency_override: Option<f64>,
    ) -> Episode {
        let options = EpisodeOptions { latency_override, ..EpisodeOptions::one_shot(timing, seed) };
        run_episode(self, throw, scene, planner, &options, None)
    }

    /// Runs one episode as `options` say.
    pub fn episode_with(
        &self,
        throw: &Throw,
        scene: &Scene,
        planner: &mut dyn QueryPlanner,
        options: &EpisodeOptions,
    ) -> Episode {
        run_episode(self, throw, scene, planner, options, None)
    }

    /// [`CatchTask::episode`], recording the arm and the ball every `every` simulator steps
    /// (and at the catch) for the viewer.
    #[allow(clippy::too_many_arguments)]
    pub fn episode_recorded(
        &self,
        throw: &Throw,
        scene: &Scene,
        planner: &mut dyn QueryPlanner,
        timing: CatchTiming,
        seed: u64,
        latency_override: Option<f64>,
        every: usize,
    ) -> (Episode, Recording) {
        let options = EpisodeOptions { latency_override, ..EpisodeOptions::one_shot(timing, seed) };
        self.episode_recorded_with(throw, scene, planner, &options, every)
    }

    /// [`CatchTask::episode_with`], recording as [`CatchTask::episode_recorded`] does.
    pub fn episode_recorded_with(
        &self,
        throw: &Throw,
        scene: &Scene,
        planner: &mut dyn QueryPlanner,
        options: &EpisodeOptions,
        every: usize,
    ) -> (Episode, Recording) {
        let mut rec = Recording { every: every.max(1), ..Recording::default() };
        let e = run_episode(self, throw, scene, planner, options, Some(&mut rec));
        (e, rec)
    }
}

/// One estimate an episode acted on.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EstimateSample {
    /// When (from perception, s).
    pub t: f64,
    /// The predicted crossing point (m)...
    pub point: [f64; 3],
    /// ...the standard deviations of its y and z (m)...
    pub point_std: [f64; 2],
    /// ...and the predicted crossing time (from perception, s).
    pub crossing: f64,
}

/// An episode as it ran: times from perception (s), the simulated arm and the ball.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Recording {
    /// Simulator steps between samples.
    pub every: usize,
    /// The goal of the plan that ran last (None: no plan).
    pub goal: Option<JointVector>,
    /// Sample times from perception (s).
    pub t: Vec<f64>,
    /// The arm's configuration at each.
    pub q: Vec<JointVector>,
    /// The ball's position at each (m).
    pub ball: Vec<[f64; 3]>,
    /// The joint torques commanded then (Nm): gravity compensation while the arm waits for
    /// the plan, the controller's command while it moves.
    pub tau: Vec<JointVector>,
    /// The estimates the episode decided on (one per decision).
    pub estimates: Vec<EstimateSample>,
    /// Each plan that took over the motion: its start (from perception, s), its catch point
    /// and its goal.
    pub plans: Vec<(f64, [f64; 3], JointVector)>,
}

/// A plan in time: from `start` (s from launch) the arm follows `curve` timed by `timed`.
struct Plan {
    start: f64,
    curve: ExecutedCurve,
    timed: Timed,
    target: Pose,
    goal: JointVector,
}

impl Plan {
    /// (q, qd, qdd) `local` seconds after the plan's start.
    fn state(&self, local: f64) -> (JointVector, JointVector, JointVector) {
        let (s, sd, sdd) = self.timed.at(local.max(0.0));
        curve_state(&self.curve, s, sd, sdd)
    }

    fn arrival(&self) -> f64 {
        self.start + self.timed.duration()
    }
}

/// The joint state on `curve` at s with s' = sd and s'' = sdd (the chain rule).
fn curve_state(curve: &ExecutedCurve, s: f64, sd: f64, sdd: f64) -> (JointVector, JointVector, JointVector) {
    let (q, dq, ddq) = curve.evaluate(s);
    (q, std::array::from_fn(|i| dq[i] * sd), std::array::from_fn(|i| dq[i] * sdd + ddq[i] * sd * sd))
}

/// The plan in force at `tau` (s from launch): the last one started by then (the first
/// before it starts).
fn plan_at(plans: &[Plan], tau: f64) -> &Plan {
    let i = plans.partition_point(|p| p.start <= tau);
    &plans[i.saturating_sub(1)]
}

/// What the episode knows of the ball: the exact state (noise 0, the paper's) or
/// observations and their least-squares estimate.
struct Sensing {
    exact: Option<PredictedIntercept>,
    observations: Vec<crate::perception::Observation>,
    settings: PerceptionSettings,
    gravity: f64,
    plane_x: f64,
}

impl Sensing {
    fn new(setup: &CatchSetup, throw: &Throw, ball: &Ball, seed: u64) -> Sensing {
        let settings = setup.perception;
        let (exact, observations) = if settings.noise_m == 0.0 {
            let velocity = ball.state(throw.flight_time).1;
            let exact = PredictedIntercept {
                time: throw.flight_time,
                point: throw.intercept,
                velocity,
                time_std: 0.0,
                point_std: [0.0; 2],
                direction_std: 0.0,
            };
            (Some(exact), Vec::new())
        } else {
            // The noise stream is the episode's: its seed and its throw.
            let mut rng = ChaCha8Rng::seed_from_u64(
                seed ^ throw.launch[1].to_bits().rotate_left(17) ^ throw.launch[2].to_bits().rotate_left(41),
            );
            rng.set_stream(0x0b5e);
            (None, observe(ball, &settings, throw.flight_time, &mut rng))
        };
        Sensing { exact, observations, settings, gravity: setup.gravity, plane_x: setup.plane_x }
    }

    /// The predicted crossing from what is known at `now` (s from launch).
    fn predict(&self, now: f64) -> Option<PredictedIntercept> {
        self.exact.or_else(|| {
            estimate(available(&self.observations, self.settings.delay_s, now), self.gravity, self.settings.noise_m)?
                .intercept(self.plane_x)
        })
    }

    /// When each observation reaches the estimator (s from launch), in order.
    fn arrivals(&self) -> impl Iterator<Item = f64> + '_ {
        let (rate, delay) = (self.settings.rate_hz, self.settings.delay_s);
        (0..).map(move |k| k as f64 / rate + delay)
    }
}

/// The catch pose of a predicted crossing.
fn aim(intercept: &PredictedIntercept) -> Pose {
    Pose { rotation: catch_rotation(intercept.velocity, -Vector3::z()), position: Vector3::from(intercept.point) }
}

/// A re-plan may start this much (relative) slower than the arm moves, when the arm rides a
/// velocity limit (see [`replan_motion`]).
pub const START_SPEED_SLACK: f64 = 0.002;

/// A re-planned catch motion: the curve from the moving arm and its time law.
#[derive(Debug, Clone)]
pub struct Replan {
    /// The spline that leaves the start with the arm's velocity.
    pub curve: ExecutedCurve,
    /// Its time-optimal parametrization from that velocity to rest.
    pub profile: ToppProfile,
    /// The goal it reaches.
    pub goal: JointVector,
}

impl Replan {
    /// (q, qd, qdd) `t` seconds after the re-plan's start (at rest at the goal after it ends).
    pub fn state(&self, t: f64) -> (JointVector, JointVector, JointVector) {
        let (s, sd, sdd) = if t >= self.profile.duration() { (1.0, 0.0, 0.0) } else { self.profile.at(t.max(0.0)) };
        curve_state(&self.curve, s, sd, sdd)
    }
}

/// One re-plan from the moving arm at (q, qd): goals for `target` ranked from q (warm-started
/// from `previous_goal`), a plan within `budget` seconds, the spline that leaves q with
/// velocity qd ([`ExecutedCurve::through_with_start_velocity`], certified collision-free in
/// continuous time), and its time-optimal parametrization from that velocity. None when any
/// step fails.
#[allow(clippy::too_many_arguments)]
pub fn replan_motion(
    task: &CatchTask,
    checker: &CollisionChecker,
    planner: &mut dyn QueryPlanner,
    target: &Pose,
    (q, qd): (&JointVector, &JointVector),
    previous_goal: &JointVector,
    seed: u64,
    budget: f64,
    ws: &mut DynamicsWorkspace,
) -> Option<Replan> {
    let goals = catch_goals_from(task, target, checker, q, Some(previous_goal));
    if goals.is_empty() {
        return None;
    }
    let request = PlanRequest { termination: Termination::time_limit_s(budget), seed, simplify: true };
    let result = planner.plan_goals(checker, q, &goals, &request).ok().filter(|r| r.success)?;
    let (curve, sd0) = ExecutedCurve::through_with_start_velocity(&result.path, qd).ok()?;
    if !curve.is_certified(checker) {
        return None;
    }
    let limits = ToppLimits { torque_fraction: 1.0 - task.setup.torque_margin, ..ToppLimits::default() };
    let profile = match topp(&task.robot, &curve, &limits, sd0, ws) {
        // An arm riding a velocity limit exceeds it between the executing profile's grid
        // points by up to 0.1 %: the re-plan starts at the limit (a speed step under 0.2 %).
        Err(ToppError::StartTooFast { max, .. }) if sd0 <= max * (1.0 + START_SPEED_SLACK) => {
            topp(&task.robot, &curve, &limits, max, ws).ok()?
        }
        other => other.ok()?,
    };
    Some(Replan { curve, profile, goal: *result.path.last()? })
}

/// See [`CatchTask::episode_with`]; `record` collects the motion when given.
///
/// The first plan starts from rest at the ready pose on the estimate at `perception_latency`
/// and moves once it is planned and timed (t_plan later). With `replan`, every observation
/// that reaches the estimator once the planner is free is a decision: when the predicted catch
/// point moved more than the tolerance from the executing plan's (or its axis turned, or the
/// plan would arrive after the predicted crossing), a re-plan starts `lead_s` ahead on the
/// executing trajectory, from its position and velocity there; it takes over only when its
/// plan-and-time step (measured, or the override) fits in the lead and it arrives before the
/// predicted crossing. Before any plan exists the arm waits at rest and each decision tries a
/// first plan. The arm then runs in the simulator until the ball really crosses the plane.
pub fn run_episode(
    task: &CatchTask,
    throw: &Throw,
    scene: &Scene,
    planner: &mut dyn QueryPlanner,
    options: &EpisodeOptions,
    mut record: Option<&mut Recording>,
) -> Episode {
    let (robot, setup, q_ready) = (&task.robot, &task.setup, &task.q_ready);
    let t_arr = throw.flight_time - setup.perception_latency;
    let mut episode = Episode {
        planner: planner.name().to_string(),
        timing: options.timing,
        speed_x: throw.speed_x,
        intercept: throw.intercept,
        outcome: Outcome::PlanningFailed,
        t_arr,
        t_plan: f64::NAN,
        t_goals: f64::NAN,
        t_control: f64::NAN,
        t_star: f64::NAN,
        goals: 0,
        distance: f64::NAN,
        angle_deg: f64::NAN,
        tracking_error: f64::NAN,
        peak_tracking_error: f64::NAN,
        boxes: scene.boxes.len(),
        perception_noise_m: setup.perception.noise_m,
        replan: options.replan,
        replans: 0,
        replans_dropped: 0,
        replan_times: Vec::new(),
    };
    if t_arr <= 0.0 {
        // The ball arrives before it is even perceived.
        episode.outcome = Outcome::TooLate;
        return episode;
    }
    let checker = match CollisionChecker::new(robot, scene) {
        Ok(c) => c,
        Err(_) => return episode,
    };
    let ball = Ball { position: throw.launch, velocity: throw.velocity, gravity: setup.gravity };
    let sensing = Sensing::new(setup, throw, &ball, options.seed);
    let mut ws = DynamicsWorkspace::default();
    let alpha = 1.0 - setup.torque_margin;
    let lead = setup.replan.lead_s;
    let since = |t: f64| t - setup.perception_latency;

    // Decisions: at perception, then (re-planning) at every observation's arrival.
    let later = sensing.arrivals().filter(|&a| a > setup.perception_latency);
    let decisions = std::iter::once(setup.perception_latency).chain(later.take_while(|_| options.replan));
    let mut plans: Vec<Plan> = Vec::new();
    let mut busy_until = f64::NEG_INFINITY;
    for now in decisions {
        if now >= throw.flight_time {
            break;
        }
        if now < busy_until {
            continue;
        }
        let Some(predicted) = sensing.predict(now) else { continue };
        if now >= predicted.time {
            break;
        }
        let target = aim(&predicted);
        if let Some(rec) = record.as_deref_mut() {
            rec.estimates.push(EstimateSample {
                t: since(now),
                point: predicted.point,
                point_std: predicted.point_std,
                crossing: since(predicted.time),
            });
        }
        let Some(executing) = plans.last() else {
            // The first plan, from rest: the arm waits for it. The clock for t_plan starts
            // with the catch pose's IK.
            let t0 = Instant::now();
            let goals = catch_goals(task, &target, &checker);
            episode.t_goals = t0.elapsed().as_secs_f64();
            episode.goals = goals.len();
            let request = PlanRequest {
                termination: Termination::time_limit_s(setup.planning_time_limit),
                seed: options.seed,
                simplify: true,
            };
            let planned = if goals.is_empty() {
                Err(Outcome::NoIkSolution)
            } else {
                match planner.plan_goals(&checker, q_ready, &goals, &request) {
                    // The planner's own times when it gives them (the learned planner), else
                    // arc length. Executed only when certified collision-free in continuous
                    // time: by the planner (verified FlashPlan) or here (the classical
                    // planners sample their motions at 0.02 rad; the time counts in t_plan).
                    Ok(r) if r.success => r
                        .executed()
                        .ok()
                        .filter(|c| r.certified || c.is_certified(&checker))
                        .map(|c| (c, r.path.last().copied()))
                        .ok_or(Outcome::PlanningFailed),
                    _ => Err(Outcome::PlanningFailed),
                }
            };
            let timed = planned.and_then(|(curve, goal)| {
                let timed = match options.timing {
                    CatchTiming::Uniform => {
                        time_scale(robot, &curve, alpha, &mut ws).ok().map(|t| Timed::Uniform(t.t_star))
                    }
                    CatchTiming::Topp => {
                        let limits = ToppLimits { torque_fraction: alpha, ..ToppLimits::default() };
                        topp(robot, &curve, &limits, 0.0, &mut ws).ok().map(Timed::Topp)
                    }
                };
                timed.map(|t| (curve, t, goal.unwrap_or(*q_ready))).ok_or(Outcome::PlanningFailed)
            });
            let t_plan = options.latency_override.unwrap_or(t0.elapsed().as_secs_f64());
            busy_until = now + t_plan;
            if !goals.is_empty() {
                episode.t_plan = t_plan;
                episode.t_control = throw.flight_time - (now + t_plan);
            }
            match timed {
                Ok((curve, timed, goal)) => {
                    episode.t_star = timed.duration();
                    if now + t_plan + timed.duration() > predicted.time {
                        episode.outcome = Outcome::TooLate;
                    } else {
                        if let Some(rec) = record.as_deref_mut() {
                            rec.plans.push((since(now + t_plan), predicted.point, goal));
                        }
                        plans.push(Plan { start: now + t_plan, curve, timed, target, goal });
                    }
                }
                Err(outcome) => episode.outcome = outcome,
            }
            continue;
        };
        let axis_turn = executing.target.rotation.column(2).dot(&target.rotation.column(2)).clamp(-1.0, 1.0).acos();
        let moved = (executing.target.position - target.position).norm() > setup.replan.tolerance_m
            || axis_turn.to_degrees() > setup.replan.tolerance_deg
            || executing.arrival() > predicted.time;
        if !moved {
            continue;
        }
        let start = now + lead;
        let current = plan_at(&plans, start);
        let (q_s, qd_s, _) = current.state(start - current.start);
        let previous_goal = executing.goal;
        let t0 = Instant::now();
        let motion =
            replan_motion(task, &checker, planner, &target, (&q_s, &qd_s), &previous_goal, options.seed, lead, &mut ws);
        let took = options.latency_override.unwrap_or(t0.elapsed().as_secs_f64());
        busy_until = now + took;
        episode.replan_times.push(took);
        match motion {
            Some(Replan { curve, profile, goal }) if took <= lead && start + profile.duration() <= predicted.time => {
                if let Some(rec) = record.as_deref_mut() {
                    rec.plans.push((since(start), predicted.point, goal));
                }
                plans.push(Plan { start, curve, timed: Timed::Topp(profile), target, goal });
                episode.replans += 1;
            }
            _ => episode.replans_dropped += 1,
        }
    }
    let Some(first) = plans.first() else {
        return episode;
    };
    let start0 = first.start;

    // Execute from the first plan's start to the ball's arrival, then read the catch.
    let Ok(mut sim) = ArmSimulator::new(robot.clone(), *q_ready, [0.0; 7], DEFAULT_DT) else {
        return episode;
    };
    let mut ctrl = Controller::new(
        Gains::for_model(robot, setup.bandwidth),
        ControlMode::ComputedTorque { bandwidth: setup.bandwidth },
    );
    let steps = ((throw.flight_time - start0) / DEFAULT_DT).round() as usize;
    let mut peak: f64 = 0.0;
    let mut q_d = *q_ready;
    if let Some(rec) = record.as_deref_mut() {
        rec.goal = plans.last().map(|p| p.goal);
    }
    // Times from perception: the arm waits for the plan, then moves.
    let sample = |rec: Option<&mut Recording>, t: f64, q: &JointVector, tau: &JointVector| {
        if let Some(rec) = rec {
            rec.t.push(t);
            rec.q.push(*q);
            rec.ball.push(ball.state(setup.perception_latency + t).0);
            rec.tau.push(*tau);
        }
    };
    let mut tau = gravity(robot, &mut DynamicsWorkspace::default(), q_ready);
    sample(record.as_deref_mut(), 0.0, q_ready, &tau);
    for k in 0..steps {
        let elapsed = k as f64 * DEFAULT_DT;
        let plan = plan_at(&plans, start0 + elapsed);
        let (q, qd_d, qdd_d) = plan.state(elapsed - (plan.start - start0));
        q_d = q;
        peak = peak.max(max_error(&sim.q, &q_d));
        tau = ctrl.torque(robot, &sim.q, &sim.qd, &q_d, &qd_d, &qdd_d);
        if k % record.as_ref().map_or(usize::MAX, |r| r.every) == 0 && k > 0 {
            sample(record.as_deref_mut(), since(start0) + elapsed, &sim.q, &tau);
        }
        match sim.step(&tau, Some(&checker)) {
            Ok(StepEvent::Collision) | Err(_) => {
                episode.outcome = Outcome::Collision;
                return episode;
            }
            _ => {}
        }
    }
    episode.tracking_error = max_error(&sim.q, &q_d);
    episode.peak_tracking_error = peak.max(episode.tracking_error);
    sample(record, t_arr, &sim.q, &tau);
    let mut poses = FramePoses::default();
    forward_kinematics(robot, &sim.q, &mut poses);
    let ee = end_effector_pose(robot, &poses);
    let (ball_p, ball_v) = ball.state(throw.flight_time);
    let (outcome, distance, angle) = judge_catch(setup, false, &ee, ball_p, ball_v);
    episode.distance = distance;
    episode.angle_deg = angle;
    episode.outcome = outcome;
    episode
}

fn max_error(a: &JointVector, b: &JointVector) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The success test of SPEC 6 when the ball reaches the plane: no collision, catcher centre
/// within `success_distance` of the ball, flange z axis within `success_angle_deg` of the
/// reversed ball velocity. Returns the outcome, the distance (m) and the angle (deg).
pub fn judge_catch(
    setup: &CatchSetup,
    collided: bool,
    catcher: &Pose,
    ball_position: [f64; 3],
    ball_velocity: [f64; 3],
) -> (Outcome, f64, f64) {
    let distance = (catcher.position - Vector3::from(ball_position)).norm();
    let reversed = -Vector3::from(ball_velocity).normalize();
    let angle = catcher.rotation.column(2).dot(&reversed).clamp(-1.0, 1.0).acos().to_degrees();
    let outcome = if collided {
        Outcome::Collision
    } else if distance > setup.success_distance {
        Outcome::MissedDistance
    } else if angle > setup.success_angle_deg {
        Outcome::MissedAngle
    } else {
        Outcome::Caught
    };
    (outcome, distance, angle)
}

/// Deterministic stream for episode `index` of a run seeded with `seed`.
pub fn episode_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// Table I metrics for one row (a planner, its latency source and its timing).
#[derive(Debug, Clone, Serialize)]
pub struct PlannerSummary {
    /// The row's label: planner, then the latency source and timing when not the default.
    pub planner: String,
    /// The row's timing.
    pub timing: CatchTiming,
    /// live, replay or zero.
    pub latency: String,
    /// Baseline episodes.
    pub episodes: usize,
    /// Episodes without an IK solution (excluded from the rates).
    pub no_ik: usize,
    /// Caught / episodes with an IK solution.
    pub success_rate: f64,
    /// Over the episodes that planned.
    pub avg_t_control_ms: f64,
    /// Mean t_plan over the episodes that planned (ms).
    pub avg_t_plan_ms: f64,
    /// Its 99th percentile (ms).
    pub p99_t_plan_ms: f64,
    /// Median duration of the timed catch motions (s).
    pub median_t_star_s: f64,
    /// Median joint tracking error at the catch (rad) over the motions that ran.
    pub median_tracking_error_rad: f64,
    /// Highest swept |v_x| with success >= 75 % / 50 % (m/s).
    pub vx75: Option<f64>,
    /// See `vx75`.
    pub vx50: Option<f64>,
    /// The episodes' perception noise (m).
    pub perception_noise_m: f64,
    /// Whether the row re-plans.
    pub replan: bool,
    /// Mean re-plans that took over, per episode with an IK solution.
    pub avg_replans: f64,
    /// 99th percentile of one re-plan's IK, goals, planning and timing (ms; NaN: none).
    pub p99_replan_ms: f64,
}

/// The row's summary over its baseline episodes and its sweep of (speed, success rate).
pub fn summarize(label: &str, latency: &str, episodes: &[Episode], sweep: &[(f64, f64)]) -> PlannerSummary {
    let with_ik: Vec<&Episode> = episodes.iter().filter(|e| e.outcome != Outcome::NoIkSolution).collect();
    let caught = with_ik.iter().filter(|e| e.outcome == Outcome::Caught).count();
    let planned: Vec<&&Episode> = with_ik.iter().filter(|e| e.t_plan.is_finite()).collect();
    let mean = |f: &dyn Fn(&Episode) -> f64| {
        if planned.is_empty() {
            f64::NAN
        } else {
            planned.iter().map(|e| f(e)).sum::<f64>() / planned.len() as f64
        }
    };
    let quantile = |mut v: Vec<f64>, q: f64| {
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            f64::NAN
        } else {
            v[((v.len() - 1) as f64 * q).round() as usize]
        }
    };
    PlannerSummary {
        planner: label.to_string(),
        timing: episodes.first().map_or(CatchTiming::Topp, |e| e.timing),
        latency: latency.to_string(),
        episodes: episodes.len(),
        no_ik: episodes.len() - with_ik.len(),
        success_rate: if with_ik.is_empty() { 0.0 } else { caught as f64 / with_ik.len() as f64 },
        avg_t_control_ms: mean(&|e| e.t_control * 1e3),
        avg_t_plan_ms: mean(&|e| e.t_plan * 1e3),
        p99_t_plan_ms: quantile(planned.iter().map(|e| e.t_plan * 1e3).collect(), 0.99),
        median_t_star_s: quantile(with_ik.iter().map(|e| e.t_star).collect(), 0.5),
        median_tracking_error_rad: quantile(with_ik.iter().map(|e| e.tracking_error).collect(), 0.5),
        vx75: highest_speed_at(sweep, 0.75),
        vx50: highest_speed_at(sweep, 0.5),
        perception_noise_m: episodes.first().map_or(0.0, |e| e.perception_noise_m),
        replan: episodes.first().is_some_and(|e| e.replan),
        avg_replans: if with_ik.is_empty() {
            0.0
        } else {
            with_ik.iter().map(|e| e.replans as f64).sum::<f64>() / with_ik.len() as f64
        },
        p99_replan_ms: quantile(episodes.iter().flat_map(|e| e.replan_times.iter().map(|t| t * 1e3)).collect(), 0.99),
    }
}

/// Highest swept speed whose success rate is at least `level` (the sweep is (speed, rate)).
pub fn highest_speed_at(sweep: &[(f64, f64)], level: f64) -> Option<f64> {
    sweep.iter().filter(|(_, r)| *r >= level).map(|(v, _)| *v).fold(None, |m, v| Some(m.map_or(v, |x: f64| x.max(v))))
}
