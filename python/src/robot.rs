//! `flashplan.Robot`: the Panda's limits, kinematics, dynamics and inverse kinematics.
use std::sync::Arc;

use flashplan::robot::dynamics::{aba, crba, gravity, rnea, DynamicsWorkspace};
use flashplan::robot::ik::{solve_ik, IkOptions};
use flashplan::robot::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use flashplan::robot::{EndEffector, JointVector, LimitProfile, Pose, RobotModel, DOF};
use nalgebra::{Matrix3, Vector3};
use numpy::{AllowTypeChange, PyArray1, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{bools_out, joint_one, joint_rows, joints_out, matrices_out, matrix, value_error};

/// The Panda with an end effector and a limit profile (constant once made).
#[pyclass(module = "flashplan", frozen)]
pub struct Robot {
    pub model: Arc<RobotModel>,
}

/// A pose as a row-major 4 x 4 homogeneous matrix.
fn pose_flat(p: &Pose) -> [f64; 16] {
    let (r, t) = (&p.rotation, &p.position);
    [
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        t.x, //
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        t.y, //
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
        t.z, //
        0.0,
        0.0,
        0.0,
        1.0,
    ]
}

impl Robot {
    pub fn default_robot() -> PyResult<Robot> {
        Robot::new("catcher", "paper")
    }

    /// `f` on matching rows of three inputs (single or batches of one length).
    fn triple(
        &self,
        py: Python<'_>,
        (a, b, c): (&Bound<'_, PyAny>, &Bound<'_, PyAny>, &Bound<'_, PyAny>),
        names: [&str; 3],
        f: impl Fn(&RobotModel, &mut DynamicsWorkspace, &JointVector, &JointVector, &JointVector) -> PyResult<JointVector>
            + Send
            + Sync,
    ) -> PyResult<Py<PyAny>> {
        let (qa, single) = joint_rows(a, names[0])?;
        let (qb, sb) = joint_rows(b, names[1])?;
        let (qc, sc) = joint_rows(c, names[2])?;
        if qa.len() != qb.len() || qa.len() != qc.len() || single != sb || single != sc {
            return Err(PyValueError::new_err(format!(
                "{}, {} and {} must have the same shape",
                names[0], names[1], names[2]
            )));
        }
        let model = &*self.model;
        let out = py.detach(|| {
            let mut ws = DynamicsWorkspace::default();
            qa.iter().zip(&qb).zip(&qc).map(|((a, b), c)| f(model, &mut ws, a, b, c)).collect::<PyResult<Vec<_>>>()
        })?;
        Ok(joints_out(py, &out, single).unbind())
    }
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (end_effector = "catcher", limits = "paper"))]
    pub fn new(end_effector: &str, limits: &str) -> PyResult<Robot> {
        let ee: EndEffector = end_effector.parse().map_err(value_error)?;
        let profile: LimitProfile = limits.parse().map_err(value_error)?;
        Ok(Robot { model: Arc::new(RobotModel::panda(ee, profile).map_err(value_error)?) })
    }

    /// Joint count (7).
    #[getter]
    fn dof(&self) -> usize {
        DOF
    }

    /// The end effector's name.
    #[getter]
    fn end_effector(&self) -> &'static str {
        self.model.end_effector.name()
    }

    /// The limit profile's name.
    #[getter]
    fn limits(&self) -> &'static str {
        self.model.limit_profile.name()
    }

    /// Lower position limits (rad), shape (7,).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.lower_limits())
    }

    /// Upper position limits (rad), shape (7,).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.upper_limits())
    }

    /// Velocity limits (rad/s) of the profile, shape (7,).
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.velocity_limits)
    }

    /// Torque limits (Nm) of the profile, shape (7,).
    #[getter]
    fn torque_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.effort_limits)
    }

    /// The Panda's collision-free ready configuration, shape (7,).
    #[getter]
    fn ready<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.ready_configuration)
    }

    /// The default floor height (m): just below the base.
    #[getter]
    fn default_floor_z(&self) -> f64 {
        self.model.default_floor_z
    }

    /// Whether q (7,) or each row of Q (N, 7) is within the position limits.
    fn within_limits<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let model = &*self.model;
        bools_out(py, py.detach(|| rows.iter().map(|q| model.within_limits(q)).collect()), single)
    }

    /// End-effector pose(s) as 4 x 4 homogeneous matrices: (4, 4) for q of shape (7,),
    /// (N, 4, 4) for (N, 7).
    fn fk<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let model = &*self.model;
        let flat = py.detach(|| {
            let mut poses = FramePoses::default();
            let mut flat = Vec::with_capacity(16 * rows.len());
            for q in &rows {
                forward_kinematics(model, q, &mut poses);
                flat.extend(pose_flat(&end_effector_pose(model, &poses)));
            }
            flat
        });
        Ok(matrices_out(py, 4, 4, flat, single))
    }

    /// Every frame's pose for q of shape (7,): (8, 4, 4), the base, then the frame after each
    /// joint; the end effector is `fk(q)`.
    fn frames<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q = joint_one(q, "q")?;
        let model = &*self.model;
        let flat: Vec<f64> = py.detach(|| {
            let mut poses = FramePoses::default();
            forward_kinematics(model, &q, &mut poses);
            (0..=DOF).flat_map(|f| pose_flat(&poses.pose(f))).collect()
        });
        Ok(crate::arrays::stack(py, DOF + 1, 4, 4, flat))
    }

    /// The end effector's geometric Jacobian (world frame; rows: linear, then angular
    /// velocity): (6, 7), or (N, 6, 7).
    fn jacobian<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let model = &*self.model;
        let flat = py.detach(|| {
            let mut poses = FramePoses::default();
            let mut flat = Vec::with_capacity(6 * DOF * rows.len());
            for q in &rows {
                forward_kinematics(model, q, &mut poses);
                let j = end_effector_jacobian(model, &poses);
                flat.extend((0..6).flat_map(|r| (0..DOF).map(move |c| j[(r, c)])));
            }
            flat
        });
        Ok(matrices_out(py, 6, DOF, flat, single))
    }

    /// Inverse dynamics tau = M(q) qdd + C(q, qd) qd + g(q) (Nm): (7,), or (N, 7).
    fn rnea(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        qdd: &Bound<'_, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        self.triple(py, (q, qd, qdd), ["q", "qd", "qdd"], |m, ws, q, qd, qdd| Ok(rnea(m, ws, q, qd, qdd)))
    }

    /// Forward dynamics qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)): (7,), or (N, 7).
    fn aba(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        tau: &Bound<'_, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        self.triple(py, (q, qd, tau), ["q", "qd", "tau"], |m, ws, q, qd, tau| {
            aba(m, ws, q, qd, tau).map_err(value_error)
        })
    }

    /// Gravity torques g(q) (Nm): (7,), or (N, 7).
    fn gravity<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let model = &*self.model;
        let out: Vec<JointVector> = py.detach(|| {
            let mut ws = DynamicsWorkspace::default();
            rows.iter().map(|q| gravity(model, &mut ws, q)).collect()
        });
        Ok(joints_out(py, &out, single))
    }

    /// The joint-space mass matrix M(q): (7, 7), or (N, 7, 7).
    fn crba<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = joint_rows(q, "q")?;
        let model = &*self.model;
        let flat = py.detach(|| {
            let mut ws = DynamicsWorkspace::default();
            let mut flat = Vec::with_capacity(DOF * DOF * rows.len());
            for q in &rows {
                let m = crba(model, &mut ws, q);
                flat.extend((0..DOF).flat_map(|r| (0..DOF).map(move |c| m[(r, c)])));
            }
            flat
        });
        Ok(matrices_out(py, DOF, DOF, flat, single))
    }

    /// Inverse kinematics of the end effector for a 4 x 4 pose: up to `solutions` distinct
    /// configurations, nearest to `seed` (default: the ready configuration) first, shape
    /// (K, 7). With `checker`, only collision-free solutions. Raises ValueError naming why
    /// there is none (unreachable, not converged, all in collision).
    #[pyo3(signature = (pose, seed = None, solutions = 1, checker = None))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        seed: Option<&Bound<'py, PyAny>>,
        solutions: usize,
        checker: Option<&crate::scene::Checker>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let target = pose_in(pose)?;
        let seed = match seed {
            Some(s) => joint_one(s, "seed")?,
            None => self.model.ready_configuration,
        };
        if solutions == 0 {
            return Err(PyValueError::new_err("solutions must be at least 1"));
        }
        let options = IkOptions { solutions, ..IkOptions::default() };
        let model = &*self.model;
        let checker = checker.map(|c| &c.checker);
        let found = py
            .detach(|| solve_ik(model, &target, &seed, &options, |q| checker.is_none_or(|c| c.is_valid(q))))
            .map_err(value_error)?
            .map_err(|failure| PyValueError::new_err(format!("no IK solution: {failure}")))?;
        let rows: Vec<JointVector> = found.iter().map(|s| s.q).collect();
        Ok(joints_out(py, &rows, false))
    }

    fn __repr__(&self) -> String {
        format!("Robot(end_effector={:?}, limits={:?})", self.end_effector(), self.limits())
    }
}

/// A 4 x 4 homogeneous pose with a proper rotation.
fn pose_in(obj: &Bound<'_, PyAny>) -> PyResult<Pose> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> =
        obj.extract().map_err(|_| PyValueError::new_err("pose: expected a 4 x 4 array"))?;
    if arr.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("pose: expected shape (4, 4), got {:?}", arr.shape())));
    }
    let v = arr.as_array();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err("pose: non-finite value"));
    }
    let rotation = Matrix3::from_fn(|r, c| v[[r, c]]);
    Ok(Pose { rotation, position: Vector3::new(v[[0, 3]], v[[1, 3]], v[[2, 3]]) })
}

/// `matrix` re-exported for the other modules' (K, 7) outputs.
pub fn path_out<'py>(py: Python<'py>, path: &[JointVector]) -> Bound<'py, PyAny> {
    matrix(py, path.len(), DOF, path.iter().flatten().copied().collect())
}
