//! Ball catching (SPEC 6). A throw starts 4 m in front of the interception plane x = 0.5 m and
//! crosses it at an intercept point on the disk of radius 0.25 m around (0.5, 0, 0.55); the
//! robot learns the ball's state 100 ms after launch, computes the catch pose (catcher centre at
//! the intercept point, flange z axis against the ball's velocity there), solves IK for q_goal,
//! plans from the catch-ready configuration with any planner (t_plan measured live), time-scales
//! the executed curve, and executes it in the simulator from t_plan on. Success: the plan
//! exists, the robot never collides, and when the ball reaches the plane the catcher centre is
//! within 5 cm of it and the flange z axis within 20 degrees of the reversed ball velocity.
use std::time::Instant;

use flashplan_control::timing::time_scale;
use flashplan_control::{ControlMode, Controller, Gains};
use flashplan_planning::{PlanRequest, QueryPlanner, Termination};
use flashplan_robot::dynamics::DynamicsWorkspace;
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{JointVector, Pose, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, RandomBoxesV1, Scene};
use flashplan_sim::{ArmSimulator, Ball, StepEvent, DEFAULT_DT};
use nalgebra::{Matrix3, Vector3};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Distinct IK solutions computed per catch pose (the nearest to the ready pose is used).
pub const CATCH_IK_SOLUTIONS: usize = 8;

/// Geometry and timing of the catching task (SPEC 6 values by default).
#[derive(Debug, Clone, Copy)]
pub struct CatchSetup {
    pub plane_x: f64,
    pub disk_center: [f64; 3],
    pub disk_radius: f64,
    pub launch_x: f64,
    pub launch_height: (f64, f64),
    pub launch_lateral: (f64, f64),
    pub perception_latency: f64,
    pub gravity: f64,
    pub success_distance: f64,
    pub success_angle_deg: f64,
    /// Scenes: up to this many boxes from random-boxes-v1 (0..=max, uniform).
    pub max_boxes: usize,
    /// Planner budget per episode (s).
    pub planning_time_limit: f64,
    /// Controller bandwidth (computed torque) when executing.
    pub bandwidth: f64,
}

impl Default for CatchSetup {
    fn default() -> Self {
        CatchSetup {
            plane_x: 0.5,
            disk_center: [0.5, 0.0, 0.55],
            disk_radius: 0.25,
            launch_x: 4.5,
            launch_height: (0.8, 1.4),
            launch_lateral: (-0.3, 0.3),
            perception_latency: 0.1,
            gravity: 9.81,
            success_distance: 0.05,
            success_angle_deg: 20.0,
            max_boxes: 3,
            planning_time_limit: 1.0,
            bandwidth: 40.0,
        }
    }
}

/// One throw.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Throw {
    pub launch: [f64; 3],
    pub velocity: [f64; 3],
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
            let scene = Scene { boxes: trial, floor_z: robot.default_floor_z };
            if CollisionChecker::new(robot, &scene).map(|c| c.is_valid(q_ready)).unwrap_or(false) {
                boxes.push(b);
            }
        }
        Scene { boxes, floor_z: robot.default_floor_z }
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

/// The catch-ready configuration: the catcher 5 cm behind the disk centre, facing the thrower
/// (+x, tilted up towards the incoming ball by 20 degrees, or 10 or 0 where the arm cannot). The pose is cramped for the Panda (facing away from the base only 0.45 m in front of
/// it) and has many IK branches, so the branch is chosen for the task: among up to 32 distinct
/// collision-free solutions, the one whose velocity-weighted max-norm distance to the nearest
/// IK solution of 39 catch poses spread over the disk (13 points x 3 tilts) is smallest on average (the time it takes
/// to reach a catch pose is what matters). Deterministic.
pub fn catch_ready_configuration(robot: &RobotModel, setup: &CatchSetup) -> Option<JointVector> {
    let checker = CollisionChecker::new(robot, &Scene::empty(robot.default_floor_z)).ok()?;
    // Balls arrive descending (10-40 degrees on the baseline throws), so the catcher faces the
    // thrower tilted up by the typical 20 degrees, and the branch is scored on tilts 10-40.
    let facing_up = |deg: f64| {
        let a = deg.to_radians();
        catch_rotation([-a.cos(), 0.0, -a.sin()], -Vector3::z())
    };
    let pose_at = |p: [f64; 3], deg: f64| Pose { rotation: facing_up(deg), position: Vector3::from(p) };
    let [cx, cy, cz] = setup.disk_center;
    let seed = robot.ready_configuration;
    let many = IkOptions { max_attempts: 2000, solutions: 32, free_roll: true, ..IkOptions::default() };
    // The largest tilt (of 20, 10, 0 degrees) the arm reaches there.
    let candidates = [20.0, 10.0, 0.0].into_iter().find_map(|deg| {
        solve_ik(robot, &pose_at([cx - 0.05, cy, cz], deg), &seed, &many, |q| checker.is_valid(q)).ok()?.ok()
    })?;
    let mut targets = vec![[cx, cy, cz]];
    for ring in [0.5, 1.0] {
        for k in 0..6 {
            let a = std::f64::consts::TAU * k as f64 / 6.0;
            let r = ring * setup.disk_radius;
            targets.push([cx, cy + r * a.cos(), cz + r * a.sin()]);
        }
    }
    let some = IkOptions { max_attempts: 600, solutions: 16, free_roll: true, ..IkOptions::default() };
    let target_solutions: Vec<Vec<JointVector>> = targets
        .iter()
        .flat_map(|&t| [10.0, 25.0, 40.0].map(|deg| (t, deg)))
        .filter_map(|(t, deg)| solve_ik(robot, &pose_at(t, deg), &seed, &some, |q| checker.is_valid(q)).ok()?.ok())
        .map(|s| s.into_iter().map(|x| x.q).collect())
        .collect();
    let time_to = |a: &JointVector, b: &JointVector| {
        (0..7).map(|i| (a[i] - b[i]).abs() / robot.velocity_limits[i]).fold(0.0, f64::max)
    };
    let score = |c: &JointVector| -> f64 {
        target_solutions
            .iter()
            .map(|sols| sols.iter().map(|s| time_to(c, s)).fold(f64::INFINITY, f64::min))
            .sum::<f64>()
    };
    candidates.into_iter().map(|s| s.q).min_by(|a, b| score(a).total_cmp(&score(b)))
}

/// Why an episode failed (or `Caught`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Caught,
    /// No valid IK solution for the catch pose: a failure of the episode, not of the planner.
    NoIkSolution,
    PlanningFailed,
    /// The fastest feasible execution ends after the ball arrives.
    TooLate,
    Collision,
    MissedDistance,
    MissedAngle,
}

/// The record of one episode.
#[derive(Debug, Clone, Serialize)]
pub struct Episode {
    pub planner: String,
    pub speed_x: f64,
    pub outcome: Outcome,
    /// Perception to arrival (s).
    pub t_arr: f64,
    pub t_plan: f64,
    pub t_control: f64,
    pub t_star: f64,
    pub distance: f64,
    pub angle_deg: f64,
    pub boxes: usize,
}

/// What every episode shares: the robot, the task and the catch-ready configuration.
#[derive(Debug, Clone)]
pub struct CatchTask {
    pub robot: RobotModel,
    pub setup: CatchSetup,
    pub q_ready: JointVector,
}

impl CatchTask {
    /// The task with its catch-ready configuration (None when no IK solution exists).
    pub fn new(robot: RobotModel, setup: CatchSetup) -> Option<CatchTask> {
        let q_ready = catch_ready_configuration(&robot, &setup)?;
        Some(CatchTask { robot, setup, q_ready })
    }

    /// Runs one episode; see [`run_episode`].
    pub fn episode(
        &self,
        throw: &Throw,
        scene: &Scene,
        planner: &mut dyn QueryPlanner,
        seed: u64,
        latency_override: Option<f64>,
    ) -> Episode {
        run_episode(self, throw, scene, planner, seed, latency_override)
    }
}

/// Runs one episode with `planner` (t_plan measured live, or taken from `latency_override`).
pub fn run_episode(
    task: &CatchTask,
    throw: &Throw,
    scene: &Scene,
    planner: &mut dyn QueryPlanner,
    seed: u64,
    latency_override: Option<f64>,
) -> Episode {
    let (robot, setup, q_ready) = (&task.robot, &task.setup, &task.q_ready);
    let t_arr = throw.flight_time - setup.perception_latency;
    let mut episode = Episode {
        planner: planner.name().to_string(),
        speed_x: throw.speed_x,
        outcome: Outcome::PlanningFailed,
        t_arr,
        t_plan: f64::NAN,
        t_control: f64::NAN,
        t_star: f64::NAN,
        distance: f64::NAN,
        angle_deg: f64::NAN,
        boxes: scene.boxes.len(),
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
    let (_, v_at_plane) = ball.state(throw.flight_time);
    let mut poses = FramePoses::default();
    forward_kinematics(robot, q_ready, &mut poses);
    let ready_x = end_effector_pose(robot, &poses).rotation.column(0).into_owned();
    let target = Pose { rotation: catch_rotation(v_at_plane, ready_x), position: Vector3::from(throw.intercept) };

    // Perception happened; the clock for t_plan starts with the catch-pose computation.
    let t0 = Instant::now();
    // Several distinct solutions, nearest first: the seed's own descent often ends at a joint
    // limit in this cramped workspace, and the first restart may land in another branch.
    let ik = solve_ik(
        robot,
        &target,
        q_ready,
        &IkOptions { free_roll: true, solutions: CATCH_IK_SOLUTIONS, ..IkOptions::default() },
        |q| checker.is_valid(q),
    );
    let q_goal = match ik {
        Ok(Ok(s)) => s[0].q,
        _ => {
            episode.outcome = Outcome::NoIkSolution;
            return episode;
        }
    };
    let request =
        PlanRequest { termination: Termination::time_limit_s(setup.planning_time_limit), seed, simplify: true };
    let result = match planner.plan(&checker, q_ready, &q_goal, &request) {
        Ok(r) if r.success => r,
        _ => return episode,
    };
    let measured = t0.elapsed().as_secs_f64();
    let t_plan = latency_override.unwrap_or(measured);
    episode.t_plan = t_plan;
    episode.t_control = t_arr - t_plan;
    // The planner's own times when it gives them (the learned planner), else arc length.
    let curve = match result.executed() {
        Ok(c) => c,
        Err(_) => return episode,
    };
    let mut ws = DynamicsWorkspace::default();
    let t_star = match time_scale(robot, &curve, 1.0, &mut ws) {
        Ok(t) => t.t_star,
        Err(_) => return episode,
    };
    episode.t_star = t_star;
    if t_star > episode.t_control {
        episode.outcome = Outcome::TooLate;
        return episode;
    }
    // Execute from t_plan to the ball's arrival, then read the catch.
    let mut sim = match ArmSimulator::new(robot.clone(), *q_ready, [0.0; 7], DEFAULT_DT) {
        Ok(s) => s,
        Err(_) => return episode,
    };
    let mut ctrl = Controller::new(
        Gains::for_model(robot, setup.bandwidth),
        ControlMode::ComputedTorque { bandwidth: setup.bandwidth },
    );
    let duration = episode.t_control;
    let steps = (duration / DEFAULT_DT).round() as usize;
    let t_scale = t_star.max(1e-6);
    for k in 0..steps {
        let s = (k as f64 * DEFAULT_DT / t_scale).min(1.0);
        let (q_d, dq, ddq) = curve.evaluate(s);
        let moving = s < 1.0;
        let qd_d: JointVector = std::array::from_fn(|i| if moving { dq[i] / t_scale } else { 0.0 });
        let qdd_d: JointVector = std::array::from_fn(|i| if moving { ddq[i] / (t_scale * t_scale) } else { 0.0 });
        let tau = ctrl.torque(robot, &sim.q, &sim.qd, &q_d, &qd_d, &qdd_d);
        match sim.step(&tau, Some(&checker)) {
            Ok(StepEvent::Collision) | Err(_) => {
                episode.outcome = Outcome::Collision;
                return episode;
            }
            _ => {}
        }
    }
    forward_kinematics(robot, &sim.q, &mut poses);
    let ee = end_effector_pose(robot, &poses);
    let (ball_p, ball_v) = ball.state(throw.flight_time);
    let (outcome, distance, angle) = judge_catch(setup, false, &ee, ball_p, ball_v);
    episode.distance = distance;
    episode.angle_deg = angle;
    episode.outcome = outcome;
    episode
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

/// Table I metrics for one planner.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerSummary {
    pub planner: String,
    pub episodes: usize,
    pub no_ik: usize,
    pub success_rate: f64,
    pub avg_t_control_ms: f64,
    pub avg_t_plan_ms: f64,
    pub vx75: Option<f64>,
    pub vx50: Option<f64>,
}

/// Highest swept speed whose success rate is at least `level` (the sweep is (speed, rate)).
pub fn highest_speed_at(sweep: &[(f64, f64)], level: f64) -> Option<f64> {
    sweep.iter().filter(|(_, r)| *r >= level).map(|(v, _)| *v).fold(None, |m, v| Some(m.map_or(v, |x: f64| x.max(v))))
}
