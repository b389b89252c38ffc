//! Planning from Python: `plan` and `plan_many` for every planner name the CLI accepts, the
//! result (`Plan`) with its executed curve (`Curve`), and time scaling (`time_scale`,
//! `time_optimal`).
use std::cell::RefCell;
use std::sync::Arc;

use flashplan::control::timing::{time_scale as rust_time_scale, Binding};
use flashplan::control::topp::{topp, ToppLimits, ToppProfile};
use flashplan::learned::{planner_by_name, planner_names as names, LearnedOptions};
use flashplan::planning::path::ExecutedCurve;
use flashplan::planning::{PlanRequest, PlanResult, QueryPlanner, Termination};
use flashplan::robot::dynamics::DynamicsWorkspace;
use flashplan::robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan::scene::CollisionChecker;
use numpy::{AllowTypeChange, PyArray1, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::arrays::{joint_rows, joints_out, value_error};
use crate::robot::{path_out, Robot};
use crate::scene::{Checker, Scene};

/// The name of a serde enum (its snake_case spelling).
pub fn snake(v: impl serde::Serialize) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}

/// What a planning call returned: status, path, executed curve, stage and timings.
#[pyclass(module = "flashplan", frozen)]
pub struct Plan {
    pub result: PlanResult,
}

#[pymethods]
impl Plan {
    /// A valid path was found (for `flashplan`: predicted feasible).
    #[getter]
    fn success(&self) -> bool {
        self.result.success
    }

    /// How the call ended: solved, invalid_start, invalid_goal, timeout, predicted_infeasible.
    #[getter]
    fn status(&self) -> String {
        snake(self.result.status)
    }

    /// The planner's name.
    #[getter]
    fn planner(&self) -> &str {
        &self.result.planner
    }

    /// Waypoints q_init .. q_goal, shape (K, 7); (0, 7) without a plan.
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        path_out(py, &self.result.path)
    }

    /// The planner's own time (us), from the call to the answer.
    #[getter]
    fn planning_time_us(&self) -> f64 {
        self.result.planning_time_us
    }

    /// Joint-space length of the path (rad).
    #[getter]
    fn path_length(&self) -> f64 {
        self.result.path_length
    }

    /// The planner's iterations (samples drawn, network passes).
    #[getter]
    fn iterations(&self) -> u64 {
        self.result.iterations
    }

    /// Configurations checked.
    #[getter]
    fn validity_checks(&self) -> u64 {
        self.result.validity_checks
    }

    /// The verified planner's stage that answered (straight_line, network, network_detour,
    /// network_alternative, repair, fallback, ...), None for the other planners.
    #[getter]
    fn stage(&self) -> Option<String> {
        self.result.stage.map(snake)
    }

    /// Microseconds per stage, in the order the stages ran.
    #[getter]
    fn stage_us<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (stage, us) in &self.result.stage_us {
            d.set_item(snake(*stage), us)?;
        }
        Ok(d)
    }

    /// The learned planners' feasibility score in [0, 1] (None for the others).
    #[getter]
    fn feasibility(&self) -> Option<f64> {
        self.result.feasibility
    }

    /// The executed curve through the path (a callable `q, qd, qdd = curve(s)`), None without
    /// a plan.
    #[getter]
    fn curve(&self) -> PyResult<Option<Curve>> {
        if self.result.path.is_empty() {
            return Ok(None);
        }
        Ok(Some(Curve { curve: Arc::new(self.result.executed().map_err(value_error)?) }))
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan(planner={:?}, status={:?}, waypoints={}, planning_time_us={:.1})",
            self.result.planner,
            self.status(),
            self.result.path.len(),
            self.result.planning_time_us
        )
    }
}

/// The curve a plan executes, over s in [0, 1]: `q, qd, qdd = curve(s)` (derivatives in s);
/// s a number gives (7,) arrays, s an array of M values (M, 7) arrays.
#[pyclass(module = "flashplan", frozen)]
pub struct Curve {
    pub curve: Arc<ExecutedCurve>,
}

/// Samples of a curve-like sampler at scalar or array times.
fn sample_at<'py>(
    py: Python<'py>,
    s: &Bound<'py, PyAny>,
    f: impl Fn(f64) -> (JointVector, JointVector, JointVector) + Send + Sync,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    if let Ok(x) = s.extract::<f64>() {
        if !x.is_finite() {
            return Err(PyValueError::new_err(format!("s must be finite, got {x}")));
        }
        let (q, qd, qdd) = py.detach(|| f(x));
        return Ok((joints_out(py, &[q], true), joints_out(py, &[qd], true), joints_out(py, &[qdd], true)));
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> =
        s.extract().map_err(|_| PyValueError::new_err("expected a number or a 1-D array of numbers"))?;
    let values: Vec<f64> = arr.as_array().iter().copied().collect();
    if arr.as_array().ndim() != 1 {
        return Err(PyValueError::new_err("expected a number or a 1-D array of numbers"));
    }
    if let Some(x) = values.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("non-finite value {x}")));
    }
    let (q, qd, qdd) = py.detach(|| {
        let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
        for x in values {
            let (a, b, c) = f(x);
            q.push(a);
            qd.push(b);
            qdd.push(c);
        }
        (q, qd, qdd)
    });
    Ok((joints_out(py, &q, false), joints_out(py, &qd, false), joints_out(py, &qdd, false)))
}

#[pymethods]
impl Curve {
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        s: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        sample_at(py, s, |x| self.curve.evaluate(x.clamp(0.0, 1.0)))
    }

    /// spline or polyline.
    #[getter]
    fn kind(&self) -> String {
        snake(self.curve.kind)
    }

    /// The knots the curve passes through, shape (K, 7).
    #[getter]
    fn knots<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        path_out(py, &self.curve.q)
    }

    /// Whether the whole curve is collision-free and within the limits (checked densely, as
    /// the planners certify it).
    fn is_valid(&self, py: Python<'_>, checker: &Checker) -> bool {
        py.detach(|| self.curve.is_valid(&checker.checker))
    }

    /// Whether the whole curve is collision-free and within the limits in continuous time
    /// (clearance bounds and bisection, not samples).
    fn is_certified(&self, py: Python<'_>, checker: &Checker) -> bool {
        py.detach(|| self.curve.is_certified(&checker.checker))
    }
}

/// Which planner a `plan` call wants: name, robot (end effector, limit profile), deadline bits.
type PlannerKey = (String, EndEffector, LimitProfile, u64);

thread_local! {
    /// Planners made by `plan` on this thread: the learned ones load their model once. A short
    /// list searched without allocating (a call's overhead is a few microseconds).
    static PLANNERS: RefCell<Vec<(PlannerKey, Box<dyn QueryPlanner>)>> = const { RefCell::new(Vec::new()) };
}

fn options(deadline: f64) -> PyResult<LearnedOptions> {
    if !(deadline.is_finite() && deadline > 0.0) {
        return Err(PyValueError::new_err(format!("deadline must be finite and > 0, got {deadline}")));
    }
    Ok(LearnedOptions { deadline_s: deadline, ..LearnedOptions::default() })
}

fn check_name(name: &str) -> PyResult<()> {
    if flashplan::planning::PLANNER_NAMES.contains(&name) || name == "flashplan" || name == "flashplan-verified" {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!("unknown planner `{name}` (valid: {})", names().join(", "))))
    }
}

fn request(deadline: f64, seed: u64, simplify: bool) -> PlanRequest {
    // The classical planners stop at the deadline; the verified planner has it as its own.
    PlanRequest { termination: Termination::time_limit_s(deadline), seed, simplify }
}

/// The robot (default: catcher, paper limits) and the checker for a scene or a checker.
fn resolve(robot: Option<&Robot>, scene: &Bound<'_, PyAny>) -> PyResult<(Arc<RobotModel>, Arc<CollisionChecker>)> {
    if let Ok(c) = scene.cast::<Checker>() {
        let c = c.get();
        if let Some(r) = robot {
            if r.model.end_effector != c.robot.end_effector || r.model.limit_profile != c.robot.limit_profile {
                return Err(PyValueError::new_err("robot differs from the checker's robot"));
            }
        }
        return Ok((c.robot.clone(), c.checker.clone()));
    }
    let scene = scene
        .cast::<Scene>()
        .map_err(|_| PyValueError::new_err("scene: expected a flashplan.Scene or a flashplan.Checker"))?;
    let model = match robot {
        Some(r) => r.model.clone(),
        None => default_robot()?,
    };
    let checker = scene.borrow().checker_for(&model)?;
    Ok((model, checker))
}

pub fn default_robot() -> PyResult<Arc<RobotModel>> {
    static ROBOT: std::sync::OnceLock<Arc<RobotModel>> = std::sync::OnceLock::new();
    if let Some(r) = ROBOT.get() {
        return Ok(r.clone());
    }
    let r = Robot::default_robot()?.model;
    Ok(ROBOT.get_or_init(|| r).clone())
}

/// Plans q_init -> q_goal in `scene` (a Scene or a Checker) with the planner called
/// `planner` (any name `flashplan plan` accepts). `deadline` (s) is the verified planner's
/// deadline and the classical planners' time limit; `seed` the planner's random stream (same
/// seed, same plan); `simplify` shortcuts the solution as catching does.
#[pyfunction]
#[pyo3(signature = (q_init, q_goal, scene, planner = "flashplan-verified", robot = None, deadline = 0.002, seed = 0, simplify = false))]
#[allow(clippy::too_many_arguments)]
pub fn plan(
    py: Python<'_>,
    q_init: &Bound<'_, PyAny>,
    q_goal: &Bound<'_, PyAny>,
    scene: &Bound<'_, PyAny>,
    planner: &str,
    robot: Option<&Robot>,
    deadline: f64,
    seed: u64,
    simplify: bool,
) -> PyResult<Plan> {
    let q_init = crate::arrays::joint_one(q_init, "q_init")?;
    let q_goal = crate::arrays::joint_one(q_goal, "q_goal")?;
    check_name(planner)?;
    let opts = options(deadline)?;
    let (model, checker) = resolve(robot, scene)?;
    let req = request(deadline, seed, simplify);
    let wanted = |k: &PlannerKey| {
        k.0 == planner && k.1 == model.end_effector && k.2 == model.limit_profile && k.3 == deadline.to_bits()
    };
    let result = py.detach(|| {
        PLANNERS.with(|cell| {
            let mut planners = cell.borrow_mut();
            let index = match planners.iter().position(|(k, _)| wanted(k)) {
                Some(i) => i,
                None => {
                    let p = planner_by_name(planner, &opts, &model).map_err(|e| e.to_string())?;
                    let key = (planner.to_string(), model.end_effector, model.limit_profile, deadline.to_bits());
                    planners.push((key, p));
                    planners.len() - 1
                }
            };
            planners[index].1.plan(&checker, &q_init, &q_goal, &req).map_err(|e| e.to_string())
        })
    });
    Ok(Plan { result: result.map_err(PyValueError::new_err)? })
}

/// Plans a batch: row k of `q_inits` / `q_goals` (N, 7) in `scenes` (one Scene or Checker for
/// all, or a list of N), with seed + k as `flashplan plan` seeds query k; on every core, the GIL
/// released. Returns N Plans in order.
#[pyfunction]
#[pyo3(signature = (q_inits, q_goals, scenes, planner = "flashplan-verified", robot = None, deadline = 0.002, seed = 0, simplify = false))]
#[allow(clippy::too_many_arguments)]
pub fn plan_many(
    py: Python<'_>,
    q_inits: &Bound<'_, PyAny>,
    q_goals: &Bound<'_, PyAny>,
    scenes: &Bound<'_, PyAny>,
    planner: &str,
    robot: Option<&Robot>,
    deadline: f64,
    seed: u64,
    simplify: bool,
) -> PyResult<Vec<Plan>> {
    let (a, _) = joint_rows(q_inits, "q_inits")?;
    let (b, _) = joint_rows(q_goals, "q_goals")?;
    if a.len() != b.len() {
        return Err(PyValueError::new_err(format!("q_inits has {} rows, q_goals {}", a.len(), b.len())));
    }
    check_name(planner)?;
    // The batch uses every core already: no second search per planner.
    let opts = LearnedOptions { second_search: false, ..options(deadline)? };
    let checkers: Vec<Arc<CollisionChecker>> = if scenes.cast::<Scene>().is_ok() || scenes.cast::<Checker>().is_ok() {
        vec![resolve(robot, scenes)?.1; a.len()]
    } else {
        let list: Vec<Bound<'_, PyAny>> = scenes
            .try_iter()
            .map_err(|_| PyValueError::new_err("scenes: expected a Scene, a Checker or a list of them"))?
            .collect::<PyResult<_>>()?;
        if list.len() != a.len() {
            return Err(PyValueError::new_err(format!("{} scenes for {} queries", list.len(), a.len())));
        }
        list.iter().map(|s| resolve(robot, s).map(|r| r.1)).collect::<PyResult<_>>()?
    };
    let model = match (robot, checkers.first()) {
        (Some(r), _) => r.model.clone(),
        (None, Some(c)) => Arc::new(c.robot().clone()),
        (None, None) => return Ok(Vec::new()),
    };
    // One planner per worker (the learned ones load their model once per worker).
    let results: Result<Vec<PlanResult>, String> = py.detach(|| {
        (0..a.len())
            .into_par_iter()
            .map_init(
                || planner_by_name(planner, &opts, &model).map_err(|e| e.to_string()),
                |p, k| {
                    let p = p.as_mut().map_err(|e| e.clone())?;
                    let req = request(deadline, seed + k as u64, simplify);
                    p.plan(&checkers[k], &a[k], &b[k], &req).map_err(|e| e.to_string())
                },
            )
            .collect()
    });
    Ok(results.map_err(PyValueError::new_err)?.into_iter().map(|result| Plan { result }).collect())
}

/// Every planner name `plan` accepts.
#[pyfunction]
pub fn planner_names() -> Vec<&'static str> {
    names().to_vec()
}

/// The uniform time scaling of a curve (SPEC 5): the shortest duration T* meeting the torque
/// limits (times `alpha`) and the velocity limits, with the joint and constraint that bind;
/// `trajectory(t)` samples it in seconds.
#[pyclass(module = "flashplan", frozen)]
pub struct TimeScaling {
    /// The shortest duration (s).
    #[pyo3(get)]
    t_star: f64,
    /// The joint (1-based) that binds at T*.
    #[pyo3(get)]
    binding_joint: usize,
    /// torque, velocity or none.
    #[pyo3(get)]
    binding: String,
    /// The torque-only and velocity-only bounds (s).
    #[pyo3(get)]
    t_torque: f64,
    #[pyo3(get)]
    t_velocity: f64,
    curve: Arc<ExecutedCurve>,
}

#[pymethods]
impl TimeScaling {
    /// q, qd, qdd at time t (s, clamped to [0, T*]); t a number or a 1-D array.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let big_t = self.t_star;
        sample_at(py, t, |t| {
            if big_t <= 0.0 {
                let (q, _, _) = self.curve.evaluate(0.0);
                return (q, [0.0; 7], [0.0; 7]);
            }
            let (q, dq, ddq) = self.curve.evaluate((t / big_t).clamp(0.0, 1.0));
            (q, dq.map(|v| v / big_t), ddq.map(|v| v / (big_t * big_t)))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "TimeScaling(t_star={:.4}, binding={:?}, binding_joint={})",
            self.t_star, self.binding, self.binding_joint
        )
    }
}

/// Uniform time scaling of `curve` for `robot` (default: catcher, paper limits): T* with the
/// torque limits times `alpha` (0 < alpha <= 1) and the velocity limits.
#[pyfunction]
#[pyo3(signature = (curve, robot = None, alpha = 1.0))]
pub fn time_scale(py: Python<'_>, curve: &Curve, robot: Option<&Robot>, alpha: f64) -> PyResult<TimeScaling> {
    let model = robot.map_or_else(default_robot, |r| Ok(r.model.clone()))?;
    let c = curve.curve.clone();
    let s = py.detach(|| rust_time_scale(&model, &c, alpha, &mut DynamicsWorkspace::default())).map_err(value_error)?;
    let binding = match s.binding {
        Binding::Torque => "torque",
        Binding::Velocity => "velocity",
        Binding::None => "none",
    };
    Ok(TimeScaling {
        t_star: s.t_star,
        binding_joint: s.binding_joint,
        binding: binding.into(),
        t_torque: s.t_torque,
        t_velocity: s.t_velocity,
        curve: c,
    })
}

/// The time-optimal execution of a curve (TOPP-RA): its `duration` (s) and `trajectory(t)`
/// sampling it in seconds.
#[pyclass(module = "flashplan", frozen)]
pub struct TimeOptimal {
    profile: ToppProfile,
    curve: Arc<ExecutedCurve>,
}

#[pymethods]
impl TimeOptimal {
    /// The duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.profile.duration()
    }

    /// q, qd, qdd at time t (s, clamped to [0, duration]); t a number or a 1-D array.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        sample_at(py, t, |t| {
            let (s, sd, sdd) = self.profile.at(t);
            let (q, dq, ddq) = self.curve.evaluate(s);
            (q, std::array::from_fn(|j| dq[j] * sd), std::array::from_fn(|j| dq[j] * sdd + ddq[j] * sd * sd))
        })
    }

    /// The grid's times (s), shape (G,).
    #[getter]
    fn grid_times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.profile.t)
    }
}

/// TOPP-RA on `curve` for `robot` (default: catcher, paper limits) with `torque_fraction` of
/// the torque limits, from rest to rest.
#[pyfunction]
#[pyo3(signature = (curve, robot = None, torque_fraction = 1.0))]
pub fn time_optimal(
    py: Python<'_>,
    curve: &Curve,
    robot: Option<&Robot>,
    torque_fraction: f64,
) -> PyResult<TimeOptimal> {
    let model = robot.map_or_else(default_robot, |r| Ok(r.model.clone()))?;
    let c = curve.curve.clone();
    let limits = ToppLimits { torque_fraction, ..ToppLimits::default() };
    let profile =
        py.detach(|| topp(&model, &c, &limits, 0.0, &mut DynamicsWorkspace::default())).map_err(value_error)?;
    Ok(TimeOptimal { profile, curve: c })
}

/// The Rust side of `bench/peers/python_api.py`: the mean wall time (us) of the planner's own
/// `plan` call on these inputs, `repeats` times in Rust, with the same seed each time.
#[pyfunction]
#[pyo3(signature = (q_init, q_goal, scene, planner = "flashplan-verified", deadline = 0.002, seed = 0, repeats = 100))]
#[allow(clippy::too_many_arguments)]
pub fn _time_plan(
    py: Python<'_>,
    q_init: &Bound<'_, PyAny>,
    q_goal: &Bound<'_, PyAny>,
    scene: &Bound<'_, PyAny>,
    planner: &str,
    deadline: f64,
    seed: u64,
    repeats: usize,
) -> PyResult<f64> {
    let q_init = crate::arrays::joint_one(q_init, "q_init")?;
    let q_goal = crate::arrays::joint_one(q_goal, "q_goal")?;
    check_name(planner)?;
    let (model, checker) = resolve(None, scene)?;
    let mut p = planner_by_name(planner, &options(deadline)?, &model).map_err(value_error)?;
    let req = request(deadline, seed, false);
    py.detach(|| -> Result<f64, String> {
        let start = std::time::Instant::now();
        for _ in 0..repeats.max(1) {
            std::hint::black_box(p.plan(&checker, &q_init, &q_goal, &req).map_err(|e| e.to_string())?);
        }
        Ok(start.elapsed().as_secs_f64() * 1e6 / repeats.max(1) as f64)
    })
    .map_err(PyValueError::new_err)
}
