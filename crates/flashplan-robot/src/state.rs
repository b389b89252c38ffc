//! Dynamics inputs read from JSON (`[{"q", "qd", "qdd", "tau"}, ...]`, each a list of 7
//! numbers) and everything the model computes at one of them ([`evaluate`]): what
//! `flashplan robot eval` prints and `bench robot --states` times.
use serde::Serialize;
use serde_json::Value;

use crate::dynamics::{aba, crba, gravity, nonlinear_effects, rnea, DynamicsWorkspace};
use crate::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, link_origins, FramePoses};
use crate::model::joint_vector;
use crate::{JointVector, Pose, RobotError, RobotModel};
use nalgebra::Matrix3;

/// One dynamics input: a state and a torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Joint positions (rad).
    pub q: JointVector,
    /// Joint velocities (rad/s).
    pub qd: JointVector,
    /// Joint accelerations (rad/s^2), RNEA's input.
    pub qdd: JointVector,
    /// Joint torques (Nm), ABA's input.
    pub tau: JointVector,
}

fn invalid(field: String, problem: impl Into<String>) -> RobotError {
    RobotError::InvalidInput { field, problem: problem.into() }
}

fn field(state: &Value, index: usize, name: &str) -> Result<JointVector, RobotError> {
    let path = format!("states[{index}].{name}");
    let v = state.get(name).ok_or_else(|| invalid(path.clone(), "missing"))?;
    let arr = v.as_array().ok_or_else(|| invalid(path.clone(), "expected a list of 7 numbers"))?;
    let nums = arr
        .iter()
        .enumerate()
        .map(|(k, x)| x.as_f64().ok_or_else(|| invalid(format!("{path}[{k}]"), format!("expected a number, got {x}"))))
        .collect::<Result<Vec<f64>, _>>()?;
    joint_vector(&path, &nums)
}

/// The states of a JSON list; every field is named in its error (`states[2].qd`), an empty
/// list is an error.
pub fn states_from_json(text: &str) -> Result<Vec<RobotState>, RobotError> {
    let parsed: Value =
        serde_json::from_str(text).map_err(|e| invalid("states".into(), format!("malformed JSON: {e}")))?;
    let list = parsed.as_array().ok_or_else(|| invalid("states".into(), "expected a JSON list of states"))?;
    if list.is_empty() {
        return Err(invalid("states".into(), "the list of states is empty"));
    }
    list.iter()
        .enumerate()
        .map(|(i, s)| {
            if !s.is_object() {
                return Err(invalid(format!("states[{i}]"), "expected an object"));
            }
            Ok(RobotState {
                q: field(s, i, "q")?,
                qd: field(s, i, "qd")?,
                qdd: field(s, i, "qdd")?,
                tau: field(s, i, "tau")?,
            })
        })
        .collect()
}

/// What the model computes at one state (`robot eval`'s output, matrices as lists of rows).
#[derive(Debug, Clone, Serialize)]
pub struct StateEval {
    /// RNEA: the torques for (q, qd, qdd) (Nm).
    pub tau_rnea: JointVector,
    /// The gravity torques (Nm).
    pub gravity: JointVector,
    /// CRBA: the joint-space mass matrix.
    pub mass_matrix: Vec<Vec<f64>>,
    /// Coriolis, centrifugal and gravity torques (Nm).
    pub nle: JointVector,
    /// ABA: the accelerations under tau (rad/s^2).
    pub qdd_aba: JointVector,
    /// End-effector position (m).
    pub ee_position: [f64; 3],
    /// End-effector rotation.
    pub ee_rotation: Vec<Vec<f64>>,
    /// End-effector geometric Jacobian, linear rows first.
    pub ee_jacobian: Vec<Vec<f64>>,
    /// Origins of the joint frames and the flange (m).
    pub link_origins: Vec<[f64; 3]>,
}

/// A matrix as a list of rows.
fn rows(n_rows: usize, n_cols: usize, at: impl Fn(usize, usize) -> f64) -> Vec<Vec<f64>> {
    (0..n_rows).map(|r| (0..n_cols).map(|c| at(r, c)).collect()).collect()
}

/// Dynamics and kinematics at `s` (its q checked against the joint limits; `index` names it
/// in errors).
pub fn evaluate(
    robot: &RobotModel,
    ws: &mut DynamicsWorkspace,
    poses: &mut FramePoses,
    s: &RobotState,
    index: usize,
) -> Result<StateEval, RobotError> {
    robot.check_configuration(&format!("states[{index}].q"), &s.q)?;
    let tau_rnea = rnea(robot, ws, &s.q, &s.qd, &s.qdd);
    let g = gravity(robot, ws, &s.q);
    let nle = nonlinear_effects(robot, ws, &s.q, &s.qd);
    let qdd_aba = aba(robot, ws, &s.q, &s.qd, &s.tau)?;
    let m = *crba(robot, ws, &s.q);
    forward_kinematics(robot, &s.q, poses);
    let ee = end_effector_pose(robot, poses);
    let jac = end_effector_jacobian(robot, poses);
    Ok(StateEval {
        tau_rnea,
        gravity: g,
        mass_matrix: rows(7, 7, |r, c| m[(r, c)]),
        nle,
        qdd_aba,
        ee_position: [ee.position.x, ee.position.y, ee.position.z],
        ee_rotation: rows(3, 3, |r, c| ee.rotation[(r, c)]),
        ee_jacobian: rows(6, 7, |r, c| jac[(r, c)]),
        link_origins: link_origins(robot, poses).iter().map(|o| [o.x, o.y, o.z]).collect(),
    })
}

/// The poses of a JSON list (`[{"position": [3], "rpy": [3]} | {"position": [3], "rotation":
/// [[3], [3], [3]]}, ...]`, what `flashplan ik --poses` reads); every field is named in its
/// error (`poses[1].rpy[2]`), an empty list is an error.
pub fn poses_from_json(text: &str) -> Result<Vec<Pose>, RobotError> {
    let parsed: Value =
        serde_json::from_str(text).map_err(|e| invalid("poses".into(), format!("malformed JSON: {e}")))?;
    let list = parsed.as_array().ok_or_else(|| invalid("poses".into(), "expected a JSON list of poses"))?;
    if list.is_empty() {
        return Err(invalid("poses".into(), "the list of poses is empty"));
    }
    list.iter().enumerate().map(|(i, v)| pose(v, &format!("poses[{i}]"))).collect()
}

fn finite(x: &Value, at: String) -> Result<f64, RobotError> {
    x.as_f64().filter(|f| f.is_finite()).ok_or_else(|| invalid(at, "expected a finite number"))
}

fn pose(v: &Value, path: &str) -> Result<Pose, RobotError> {
    let nums = |name: &str| -> Result<[f64; 3], RobotError> {
        let at = format!("{path}.{name}");
        let arr = v.get(name).and_then(|x| x.as_array()).ok_or_else(|| invalid(at.clone(), "expected 3 numbers"))?;
        if arr.len() != 3 {
            return Err(invalid(at, format!("expected 3 numbers, got {}", arr.len())));
        }
        let mut out = [0.0; 3];
        for (k, x) in arr.iter().enumerate() {
            out[k] = finite(x, format!("{at}[{k}]"))?;
        }
        Ok(out)
    };
    if !v.is_object() {
        return Err(invalid(path.into(), "expected an object"));
    }
    let p = nums("position")?;
    let rotation = if let Some(rows) = v.get("rotation") {
        let at = format!("{path}.rotation");
        let rows = rows.as_array().filter(|r| r.len() == 3).ok_or_else(|| invalid(at.clone(), "expected 3 rows"))?;
        let mut m = Matrix3::zeros();
        for (r, row) in rows.iter().enumerate() {
            let vals = row
                .as_array()
                .filter(|a| a.len() == 3)
                .ok_or_else(|| invalid(format!("{at}[{r}]"), "expected 3 numbers"))?;
            for (c, x) in vals.iter().enumerate() {
                m[(r, c)] = finite(x, format!("{at}[{r}][{c}]"))?;
            }
        }
        m
    } else if v.get("rpy").is_some() {
        crate::spatial::rpy_to_matrix(nums("rpy")?)
    } else {
        return Err(invalid(path.into(), "needs `rpy` or `rotation`"));
    };
    Ok(Pose { rotation, position: nalgebra::Vector3::new(p[0], p[1], p[2]) })
}
