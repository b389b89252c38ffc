//! The simulator (`Simulator`) and one ball-catching episode (`catch_episode`).
use std::sync::{Arc, Mutex, OnceLock};

use flashplan::experiments::catching::{
    CatchSetup, CatchTask, CatchTiming, Episode as RustEpisode, EpisodeOptions, Recording,
};
use flashplan::experiments::perception::PerceptionSettings;
use flashplan::experiments::table1::baseline_throw;
use flashplan::learned::{planner_by_name, LearnedOptions};
use flashplan::robot::{EndEffector, LimitProfile, RobotModel};
use flashplan::sim::{ArmSimulator, StepEvent, DEFAULT_DT};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{joint_one, joints_out, matrix, value_error};
use crate::planning::snake;
use crate::robot::Robot;
use crate::scene::Checker;

/// The arm integrated under commanded torques (RK4 on ABA), joints stopped at their limits,
/// with optional collision detection against a checker's scene.
#[pyclass(module = "flashplan")]
pub struct Simulator {
    sim: ArmSimulator,
}

#[pymethods]
impl Simulator {
    /// Starts at q (7,) with velocity qd (default: at rest); `dt` the step (s).
    #[new]
    #[pyo3(signature = (robot, q, qd = None, dt = DEFAULT_DT))]
    fn new(robot: &Robot, q: &Bound<'_, PyAny>, qd: Option<&Bound<'_, PyAny>>, dt: f64) -> PyResult<Simulator> {
        let q = joint_one(q, "q")?;
        let qd = qd.map(|v| joint_one(v, "qd")).transpose()?.unwrap_or([0.0; 7]);
        let sim = ArmSimulator::new((*robot.model).clone(), q, qd, dt).map_err(value_error)?;
        Ok(Simulator { sim })
    }

    /// One step under torques tau (7,): "ok", "collision" (with `checker`; the episode
    /// should end) or "joint_limit" (a joint reached its limit and was stopped there).
    #[pyo3(signature = (tau, checker = None))]
    fn step(&mut self, py: Python<'_>, tau: &Bound<'_, PyAny>, checker: Option<&Checker>) -> PyResult<String> {
        let tau = joint_one(tau, "tau")?;
        let sim = &mut self.sim;
        let event = py.detach(|| sim.step(&tau, checker.map(|c| &*c.checker))).map_err(value_error)?;
        Ok(match event {
            StepEvent::Ok => "ok",
            StepEvent::Collision => "collision",
            StepEvent::JointLimit { .. } => "joint_limit",
        }
        .into())
    }

    /// The configuration, shape (7,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sim.q)
    }

    /// The joint velocities, shape (7,).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sim.qd)
    }

    /// Simulated time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.sim.time
    }

    /// The step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.dt
    }
}

/// One catching episode as it ran: the outcome and its times, and the recorded motion.
#[pyclass(module = "flashplan", frozen)]
pub struct Episode {
    episode: RustEpisode,
    recording: Recording,
}

#[pymethods]
impl Episode {
    /// caught, no_ik_solution, planning_failed, too_late, collision, missed_distance or
    /// missed_angle.
    #[getter]
    fn outcome(&self) -> String {
        snake(self.episode.outcome)
    }

    /// The ball is in the catcher.
    #[getter]
    fn caught(&self) -> bool {
        self.outcome() == "caught"
    }

    /// The planner's name.
    #[getter]
    fn planner(&self) -> &str {
        &self.episode.planner
    }

    /// The throw's |v_x| (m/s).
    #[getter]
    fn speed_x(&self) -> f64 {
        self.episode.speed_x
    }

    /// Where the ball crosses the catch plane (m).
    #[getter]
    fn intercept<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.episode.intercept)
    }

    /// Perception to arrival (s).
    #[getter]
    fn t_arr(&self) -> f64 {
        self.episode.t_arr
    }

    /// IK, goal ranking, planning and timing (s), measured live.
    #[getter]
    fn t_plan(&self) -> f64 {
        self.episode.t_plan
    }

    /// Duration of the timed catch motion (s).
    #[getter]
    fn t_star(&self) -> f64 {
        self.episode.t_star
    }

    /// Collision-free IK solutions found for the catch pose.
    #[getter]
    fn goals(&self) -> usize {
        self.episode.goals
    }

    /// Catcher centre to ball when the ball reaches the plane (m).
    #[getter]
    fn distance(&self) -> f64 {
        self.episode.distance
    }

    /// Re-plans that took over the motion (0 without `replan`).
    #[getter]
    fn replans(&self) -> usize {
        self.episode.replans
    }

    /// Re-plans dropped: late (longer than the 5 ms lead), failed, or arriving after the ball.
    #[getter]
    fn replans_dropped(&self) -> usize {
        self.episode.replans_dropped
    }

    /// The perception noise (m; 0: the exact ball state).
    #[getter]
    fn perception_noise(&self) -> f64 {
        self.episode.perception_noise_m
    }

    /// Catcher axis to the reversed ball velocity then (degrees).
    #[getter]
    fn angle_deg(&self) -> f64 {
        self.episode.angle_deg
    }

    /// Sample times from perception (s), shape (M,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.recording.t)
    }

    /// The arm's configuration at each sample, shape (M, 7).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &self.recording.q, false)
    }

    /// The commanded joint torques at each sample (Nm), shape (M, 7).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &self.recording.tau, false)
    }

    /// The ball's position at each sample (m), shape (M, 3).
    #[getter]
    fn ball<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        matrix(py, self.recording.ball.len(), 3, self.recording.ball.iter().flatten().copied().collect())
    }

    fn __repr__(&self) -> String {
        format!(
            "Episode(planner={:?}, outcome={:?}, t_plan={:.6}, t_star={:.3}, t_arr={:.3})",
            self.episode.planner,
            self.outcome(),
            self.episode.t_plan,
            self.episode.t_star,
            self.episode.t_arr
        )
    }
}

/// The catching task of SPEC 6 (catcher, paper limits), its ready pose optimised once.
fn task() -> PyResult<Arc<CatchTask>> {
    static TASK: OnceLock<Mutex<Option<Arc<CatchTask>>>> = OnceLock::new();
    let cell = TASK.get_or_init(|| Mutex::new(None));
    let mut slot = cell.lock().expect("catch task");
    if let Some(t) = &*slot {
        return Ok(t.clone());
    }
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).map_err(value_error)?;
    let t = Arc::new(
        CatchTask::new(robot, CatchSetup::default())
            .ok_or_else(|| PyValueError::new_err("no catch-ready configuration (IK failed at the disk centre)"))?,
    );
    *slot = Some(t.clone());
    Ok(t)
}

/// Runs baseline throw `index` of the run seeded `seed` (the throw and the scene `flashplan
/// catch --seed SEED` gives its episode `index`) with `planner`, timed by `timing` (topp or
/// uniform), t_plan measured live; the motion is recorded every `every` simulator steps.
/// With `perception_noise` (m) > 0 the ball is seen at 200 Hz with that Gaussian noise, 10 ms
/// late, and estimated by least squares; with `replan` the arm re-plans from its moving state
/// whenever the predicted catch point moves (`flashplan catch --perception-noise N --replan`).
#[pyfunction]
#[pyo3(signature = (planner = "flashplan-verified", seed = 0, index = 0, timing = "topp", every = 10, perception_noise = 0.0, replan = false))]
#[allow(clippy::too_many_arguments)]
pub fn catch_episode(
    py: Python<'_>,
    planner: &str,
    seed: u64,
    index: usize,
    timing: &str,
    every: usize,
    perception_noise: f64,
    replan: bool,
) -> PyResult<Episode> {
    let timing = CatchTiming::parse(timing).map_err(value_error)?;
    let perception = PerceptionSettings { noise_m: perception_noise, ..PerceptionSettings::default() };
    perception.validate().map_err(PyValueError::new_err)?;
    if !flashplan::learned::planner_names().contains(&planner) {
        return Err(PyValueError::new_err(format!(
            "unknown planner `{planner}` (valid: {})",
            flashplan::learned::planner_names().join(", ")
        )));
    }
    let task = py.detach(task)?;
    let (episode, recording) = py
        .detach(|| -> Result<_, String> {
            let mut p = planner_by_name(planner, &LearnedOptions::default(), &task.robot).map_err(|e| e.to_string())?;
            let (throw, scene) = baseline_throw(&task, seed, index);
            let task = task.with_perception(perception);
            let options = EpisodeOptions { replan, ..EpisodeOptions::one_shot(timing, index as u64) };
            Ok(task.episode_recorded_with(&throw, &scene, p.as_mut(), &options, every))
        })
        .map_err(PyValueError::new_err)?;
    Ok(Episode { episode, recording })
}
