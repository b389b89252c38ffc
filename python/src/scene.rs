//! `flashplan.Scene` (boxes, the other primitives, an optional floor) and `flashplan.Checker`
//! (the sphere collision checker of one robot in one scene).
use std::sync::{Arc, Mutex};

use flashplan::robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan::scene::query::parse_obstacle;
use flashplan::scene::{AlignedBox, CollisionChecker, ContactKind, Obstacle, Scene as RustScene, NO_FLOOR};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{bools_out, fixed, joint_one, joint_rows, value_error};
use crate::robot::Robot;

/// The default floor height: just below the Panda's base (the same for every end effector).
pub fn default_floor_z() -> f64 {
    static FLOOR: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *FLOOR.get_or_init(|| {
        RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).map(|r| r.default_floor_z).unwrap_or(-0.031)
    })
}

/// Obstacles for planning: axis-aligned boxes, rotated boxes, cylinders, capsules, spheres and
/// an optional floor. Built from lists, from a query file (`load_queries`) or step by step.
#[pyclass(module = "flashplan")]
pub struct Scene {
    pub scene: RustScene,
    /// The checker last built from this scene, for the robot it was built for (planning calls
    /// on an unchanged scene reuse it).
    cache: Mutex<Option<CachedChecker>>,
}

/// A checker and the robot (end effector, limit profile) it was built for.
type CachedChecker = ((EndEffector, LimitProfile), Arc<CollisionChecker>);

impl Scene {
    pub fn of(scene: RustScene) -> Scene {
        Scene { scene, cache: Mutex::new(None) }
    }

    /// This scene's checker for `robot` (built once per robot and scene version).
    pub fn checker_for(&self, robot: &Arc<RobotModel>) -> PyResult<Arc<CollisionChecker>> {
        let key = (robot.end_effector, robot.limit_profile);
        let mut cache = self.cache.lock().expect("scene cache");
        if let Some((k, c)) = &*cache {
            if *k == key {
                return Ok(c.clone());
            }
        }
        let c = Arc::new(CollisionChecker::new(robot, &self.scene).map_err(value_error)?);
        *cache = Some((key, c.clone()));
        Ok(c)
    }

    fn changed(&mut self) {
        *self.cache.get_mut().expect("scene cache") = None;
    }

    fn push(&mut self, o: Obstacle) -> PyResult<()> {
        o.check().map_err(|p| PyValueError::new_err(format!("obstacles[{}]: {p}", self.scene.obstacles.len())))?;
        self.scene.obstacles.push(o);
        self.changed();
        Ok(())
    }
}

/// A Python object (dict, list) as JSON, through Python's own json module.
pub fn to_json_value(obj: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let text: String = obj.py().import("json")?.call_method1("dumps", (obj,))?.extract()?;
    serde_json::from_str(&text).map_err(value_error)
}

/// JSON as a Python object.
pub fn from_json_text<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl Scene {
    /// `boxes`: (center, size) pairs or {"center", "size"} dicts (axis-aligned, FULL side
    /// lengths, m); `obstacles`: dicts of the query file's v2 format (`{"type": "box" |
    /// "cylinder" | "capsule" | "sphere", ...}`); `floor_z`: the floor's height, None for no
    /// floor.
    #[new]
    #[pyo3(signature = (boxes = None, obstacles = None, floor_z = Some(default_floor_z())))]
    fn new(
        boxes: Option<&Bound<'_, PyAny>>,
        obstacles: Option<&Bound<'_, PyAny>>,
        floor_z: Option<f64>,
    ) -> PyResult<Scene> {
        let mut parsed = Vec::new();
        for (i, b) in boxes.map(|b| b.try_iter()).transpose()?.into_iter().flatten().enumerate() {
            let b = b?;
            let (center, size) = if let Ok(d) = b.cast::<PyDict>() {
                let get =
                    |k: &str| d.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("boxes[{i}]: missing {k}")));
                (
                    fixed::<3>(&get("center")?, &format!("boxes[{i}].center"))?,
                    fixed::<3>(&get("size")?, &format!("boxes[{i}].size"))?,
                )
            } else {
                let (c, s): (Bound<'_, PyAny>, Bound<'_, PyAny>) = b
                    .extract()
                    .map_err(|_| PyValueError::new_err(format!("boxes[{i}]: expected (center, size) or a dict")))?;
                (fixed::<3>(&c, &format!("boxes[{i}].center"))?, fixed::<3>(&s, &format!("boxes[{i}].size"))?)
            };
            parsed.push(AlignedBox { center, size });
        }
        let mut others = Vec::new();
        if let Some(list) = obstacles {
            let value = to_json_value(list)?;
            let items = value.as_array().ok_or_else(|| PyValueError::new_err("obstacles: expected a list"))?;
            for (i, v) in items.iter().enumerate() {
                others.push(parse_obstacle(v, &format!("obstacles[{i}]")).map_err(value_error)?);
            }
        }
        let floor = floor_z.unwrap_or(NO_FLOOR);
        Ok(Scene::of(RustScene::with_obstacles(parsed, others, floor).map_err(value_error)?))
    }

    /// Adds an axis-aligned box (centre, FULL side lengths; m).
    fn add_box(&mut self, center: &Bound<'_, PyAny>, size: &Bound<'_, PyAny>) -> PyResult<()> {
        let b = AlignedBox { center: fixed(center, "center")?, size: fixed(size, "size")? };
        b.check().map_err(|p| PyValueError::new_err(format!("boxes[{}]: {p}", self.scene.boxes.len())))?;
        self.scene.boxes.push(b);
        self.changed();
        Ok(())
    }

    /// Adds a box with any rotation (unit quaternion x, y, z, w; body to world).
    #[pyo3(signature = (center, size, quaternion_xyzw = None))]
    fn add_rotated_box(
        &mut self,
        center: &Bound<'_, PyAny>,
        size: &Bound<'_, PyAny>,
        quaternion_xyzw: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let q = quaternion(quaternion_xyzw)?;
        self.push(Obstacle::Box { center: fixed(center, "center")?, size: fixed(size, "size")?, quaternion_xyzw: q })
    }

    /// Adds a solid cylinder along its local z axis (flat ends at +-length/2).
    #[pyo3(signature = (center, radius, length, quaternion_xyzw = None))]
    fn add_cylinder(
        &mut self,
        center: &Bound<'_, PyAny>,
        radius: f64,
        length: f64,
        quaternion_xyzw: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let q = quaternion(quaternion_xyzw)?;
        self.push(Obstacle::Cylinder { center: fixed(center, "center")?, radius, length, quaternion_xyzw: q })
    }

    /// Adds a capsule: a segment of `length` along the local z axis plus hemispherical caps.
    #[pyo3(signature = (center, radius, length, quaternion_xyzw = None))]
    fn add_capsule(
        &mut self,
        center: &Bound<'_, PyAny>,
        radius: f64,
        length: f64,
        quaternion_xyzw: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let q = quaternion(quaternion_xyzw)?;
        self.push(Obstacle::Capsule { center: fixed(center, "center")?, radius, length, quaternion_xyzw: q })
    }

    /// Adds a sphere.
    fn add_sphere(&mut self, center: &Bound<'_, PyAny>, radius: f64) -> PyResult<()> {
        self.push(Obstacle::Sphere { center: fixed(center, "center")?, radius })
    }

    /// The axis-aligned boxes as {"center", "size"} dicts.
    #[getter]
    fn boxes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json_text(py, &serde_json::to_string(&self.scene.boxes).map_err(value_error)?)
    }

    /// The other obstacles as query-file v2 dicts.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json_text(py, &serde_json::to_string(&self.scene.obstacles).map_err(value_error)?)
    }

    /// The floor's height (m), None without a floor.
    #[getter]
    fn floor_z(&self) -> Option<f64> {
        self.scene.floor_z.is_finite().then_some(self.scene.floor_z)
    }

    fn __len__(&self) -> usize {
        self.scene.boxes.len() + self.scene.obstacles.len()
    }

    fn __repr__(&self) -> String {
        let floor = self.floor_z().map_or("None".to_string(), |z| z.to_string());
        format!(
            "Scene({} boxes, {} other obstacles, floor_z={floor})",
            self.scene.boxes.len(),
            self.scene.obstacles.len()
        )
    }
}

fn quaternion(q: Option<&Bound<'_, PyAny>>) -> PyResult<[f64; 4]> {
    q.map_or(Ok([0.0, 0.0, 0.0, 1.0]), |q| fixed(q, "quaternion_xyzw"))
}

/// The collision checker of one robot in one scene: validity of configurations and motions,
/// contacts, clearance, and whole plans.
#[pyclass(module = "flashplan", frozen)]
pub struct Checker {
    pub checker: Arc<CollisionChecker>,
    pub robot: Arc<RobotModel>,
}

impl Checker {
    /// `verdict` on matching rows of a and b ((7,) each: a bool; (N, 7) each: a bool array).
    fn motions<'py>(
        &self,
        py: Python<'py>,
        a: &Bound<'py, PyAny>,
        b: &Bound<'py, PyAny>,
        verdict: fn(&CollisionChecker, &JointVector, &JointVector) -> bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (qa, single) = joint_rows(a, "a")?;
        let (qb, sb) = joint_rows(b, "b")?;
        if qa.len() != qb.len() || single != sb {
            return Err(PyValueError::new_err("a and b must have the same shape"));
        }
        let checker = &*self.checker;
        let verdicts = py.detach(|| qa.iter().zip(&qb).map(|(a, b)| verdict(checker, a, b)).collect());
        bools_out(py, verdicts, single)
    }
}

#[pymethods]
impl Checker {
    /// `resolution`: the largest joint step (max-norm, rad) between checked configurations of
    /// a motion (0.02, as OMPL and VAMP check).
    #[new]
    #[pyo3(signature = (robot, scene, resolution = None))]
    fn new(robot: &Robot, scene: &Scene, resolution: Option<f64>) -> PyResult<Checker> {
        let checker = match resolution {
            None => scene.checker_for(&robot.model)?,
            Some(r) => Arc::new(
                CollisionChecker::new(&robot.model, &scene.scene)
                    .and_then(|c| c.with_resolution(r))
                    .map_err(value_error)?,
            ),
        };
        Ok(Checker { checker, robot: robot.model.clone() })
    }

    /// Whether q (7,) is valid (within the limits, no collision): a bool; for Q (N, 7) a bool
    /// array (N,).
    fn is_valid<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let checker = &*self.checker;
        // One configuration (~0.3 us) is checked holding the GIL: releasing and re-taking it
        // costs about as much as the check (0.5-1.0 us per call with, 0.4-0.75 us without).
        let verdicts = if single {
            vec![checker.is_valid(&rows[0])]
        } else {
            py.detach(|| rows.iter().map(|q| checker.is_valid(q)).collect())
        };
        bools_out(py, verdicts, single)
    }

    /// Whether the straight motion a -> b is valid at the checker's resolution (both ends
    /// included); a and b of shape (7,) give a bool, (N, 7) a bool array.
    fn is_motion_valid<'py>(
        &self,
        py: Python<'py>,
        a: &Bound<'py, PyAny>,
        b: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.motions(py, a, b, CollisionChecker::is_motion_valid)
    }

    /// Every contact at q (7,): dicts with the link, what it touches (`kind`: joint_limit,
    /// floor, box, obstacle or self), the obstacle's `index` or the `other` link, and the
    /// penetration `depth` (m). Empty exactly when `is_valid(q)`.
    fn contacts<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyList>> {
        let q = joint_one(q, "q")?;
        let contacts = py.detach(|| self.checker.contacts(&q));
        let out = PyList::empty(py);
        for c in contacts {
            let d = PyDict::new(py);
            d.set_item("link", &c.link)?;
            d.set_item("depth", c.depth)?;
            match c.kind {
                ContactKind::JointLimit { joint } => {
                    d.set_item("kind", "joint_limit")?;
                    d.set_item("joint", joint)?;
                }
                ContactKind::Floor => d.set_item("kind", "floor")?,
                ContactKind::Box { index } => {
                    d.set_item("kind", "box")?;
                    d.set_item("index", index)?;
                }
                ContactKind::Obstacle { index } => {
                    d.set_item("kind", "obstacle")?;
                    d.set_item("index", index)?;
                }
                ContactKind::SelfCollision { other } => {
                    d.set_item("kind", "self")?;
                    d.set_item("other", other)?;
                }
            }
            out.append(d)?;
        }
        Ok(out)
    }

    /// The smallest signed distance between the robot and the obstacles or itself at q (m;
    /// negative when penetrating).
    fn clearance(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let q = joint_one(q, "q")?;
        Ok(py.detach(|| self.checker.clearance(&q)))
    }

    /// Whether the straight motion a -> b is collision-free in continuous time (clearance
    /// bounds and bisection: certified, not sampled); a and b of shape (7,) or (N, 7).
    fn is_motion_certified<'py>(
        &self,
        py: Python<'py>,
        a: &Bound<'py, PyAny>,
        b: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.motions(py, a, b, CollisionChecker::is_motion_certified)
    }

    /// A plan checked as `flashplan validate --results` checks it: {"path_valid",
    /// "executed_curve_valid", "starts_and_ends_right"} (the last against q_init / q_goal when
    /// given), and with `certified` "executed_curve_certified" (continuous time).
    #[pyo3(signature = (plan, q_init = None, q_goal = None, certified = false))]
    fn validate<'py>(
        &self,
        py: Python<'py>,
        plan: &crate::planning::Plan,
        q_init: Option<&Bound<'py, PyAny>>,
        q_goal: Option<&Bound<'py, PyAny>>,
        certified: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let ends: Option<(JointVector, JointVector)> = match (q_init, q_goal) {
            (Some(a), Some(b)) => Some((joint_one(a, "q_init")?, joint_one(b, "q_goal")?)),
            (None, None) => None,
            _ => return Err(PyValueError::new_err("give both q_init and q_goal, or neither")),
        };
        let path = &plan.result.path;
        let checker = &*self.checker;
        let (path_valid, curve_valid, curve_certified) = py.detach(|| {
            let path_valid = !path.is_empty() && flashplan::planning::path::is_polyline_valid(checker, path);
            let curve = plan.result.executed();
            let curve_valid = path_valid && curve.as_ref().is_ok_and(|c| c.is_valid(checker));
            let certified = certified && !path.is_empty() && curve.is_ok_and(|c| c.is_certified(checker));
            (path_valid, curve_valid, certified)
        });
        let ends_right = match (ends, path.first(), path.last()) {
            (Some((a, b)), Some(first), Some(last)) => close(first, &a) && close(last, &b),
            (None, Some(_), Some(_)) => true,
            _ => false,
        };
        let d = PyDict::new(py);
        d.set_item("path_valid", path_valid)?;
        d.set_item("executed_curve_valid", curve_valid)?;
        d.set_item("starts_and_ends_right", ends_right)?;
        if certified {
            d.set_item("executed_curve_certified", curve_certified)?;
        }
        Ok(d)
    }

    /// The motion-check resolution (rad).
    #[getter]
    fn resolution(&self) -> f64 {
        self.checker.resolution()
    }
}

fn close(a: &JointVector, b: &JointVector) -> bool {
    // The tolerance `validate --results` uses.
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
}

/// The Rust side of `bench/peers/python_api.py`: ns per configuration of `is_valid` over the
/// rows of Q, `repeats` passes, in Rust.
#[pyfunction]
#[pyo3(signature = (checker, q, repeats = 100))]
pub fn _time_is_valid(py: Python<'_>, checker: &Checker, q: &Bound<'_, PyAny>, repeats: usize) -> PyResult<f64> {
    let (rows, _) = joint_rows(q, "q")?;
    let c = &*checker.checker;
    Ok(py.detach(|| {
        let start = std::time::Instant::now();
        for _ in 0..repeats.max(1) {
            for q in &rows {
                std::hint::black_box(c.is_valid(std::hint::black_box(q)));
            }
        }
        start.elapsed().as_secs_f64() * 1e9 / (repeats.max(1) * rows.len().max(1)) as f64
    }))
}
