//! Rigid-body dynamics (Featherstone) on the constant model with a reusable workspace:
//! [`rnea`] (inverse dynamics), [`crba`] (mass matrix), [`gravity`], [`nonlinear_effects`]
//! (C(q, qd) qd + g(q)) and [`aba`] (forward dynamics, here CRBA + Cholesky, which is exact and
//! as fast at 7 DoF). Nothing allocates.
use nalgebra::{Matrix3, SVector, Vector3};

use crate::error::RobotError;
use crate::kinematics::joint_rotation_sc;
use crate::model::RobotModel;
use crate::{JointVector, MassMatrix, DOF};

/// Scratch space for the dynamics algorithms (one per thread).
#[derive(Debug, Clone)]
pub struct DynamicsWorkspace {
    /// Rotation of frame i in frame i-1 at the last configuration.
    rot: [Matrix3<f64>; DOF],
    omega: [Vector3<f64>; DOF],
    omega_dot: [Vector3<f64>; DOF],
    acc: [Vector3<f64>; DOF],
    force: [Vector3<f64>; DOF],
    moment: [Vector3<f64>; DOF],
    /// Composite bodies for CRBA: mass, first moment, inertia about the frame origin.
    comp_mass: [f64; DOF],
    comp_h: [Vector3<f64>; DOF],
    comp_inertia: [Matrix3<f64>; DOF],
    /// The last mass matrix computed by [`crba`].
    pub mass_matrix: MassMatrix,
}

impl Default for DynamicsWorkspace {
    fn default() -> Self {
        let z3 = [Vector3::zeros(); DOF];
        DynamicsWorkspace {
            rot: [Matrix3::identity(); DOF],
            omega: z3,
            omega_dot: z3,
            acc: z3,
            force: z3,
            moment: z3,
            comp_mass: [0.0; DOF],
            comp_h: z3,
            comp_inertia: [Matrix3::zeros(); DOF],
            mass_matrix: MassMatrix::zeros(),
        }
    }
}

impl DynamicsWorkspace {
    fn set_configuration(&mut self, model: &RobotModel, q: &JointVector) {
        let sc: [(f64, f64); DOF] = std::array::from_fn(|i| crate::spatial::sin_cos(q[i]));
        for ((rot, joint), sc) in self.rot.iter_mut().zip(&model.joints).zip(sc) {
            *rot = joint_rotation_sc(&joint.origin.rotation, sc);
        }
    }
}

/// Inverse dynamics: tau = M(q) qdd + C(q, qd) qd + g(q).
pub fn rnea(
    model: &RobotModel,
    ws: &mut DynamicsWorkspace,
    q: &JointVector,
    qd: &JointVector,
    qdd: &JointVector,
) -> JointVector {
    ws.set_configuration(model, q);
    rnea_at_configuration(model, ws, Some(qd), Some(qdd), true)
}

/// RNEA on the rotations already in `ws`; `None` velocities/accelerations are zero.
fn rnea_at_configuration(
    model: &RobotModel,
    ws: &mut DynamicsWorkspace,
    qd: Option<&JointVector>,
    qdd: Option<&JointVector>,
    with_gravity: bool,
) -> JointVector {
    let z = Vector3::z();
    let mut omega = Vector3::zeros();
    let mut omega_dot = Vector3::zeros();
    // Gravity enters as an upward acceleration of the base (Featherstone's trick).
    let mut acc = if with_gravity { -model.gravity } else { Vector3::zeros() };
    for i in 0..DOF {
        let rt = ws.rot[i].transpose();
        let p = &model.joints[i].origin.position;
        let qd_i = qd.map_or(0.0, |v| v[i]);
        let qdd_i = qdd.map_or(0.0, |v| v[i]);
        let acc_i = rt * (acc + omega_dot.cross(p) + omega.cross(&omega.cross(p)));
        let omega_parent = rt * omega;
        let omega_i = omega_parent + z * qd_i;
        let omega_dot_i = rt * omega_dot + z * qdd_i + omega_parent.cross(&(z * qd_i));
        let b = &model.bodies[i];
        let acc_com = acc_i + omega_dot_i.cross(&b.com) + omega_i.cross(&omega_i.cross(&b.com));
        ws.force[i] = acc_com * b.mass;
        ws.moment[i] = b.inertia * omega_dot_i + omega_i.cross(&(b.inertia * omega_i));
        ws.omega[i] = omega_i;
        ws.omega_dot[i] = omega_dot_i;
        ws.acc[i] = acc_i;
        omega = omega_i;
        omega_dot = omega_dot_i;
        acc = acc_i;
    }
    let mut tau = [0.0; DOF];
    let mut f_child = Vector3::zeros();
    let mut n_child = Vector3::zeros();
    for i in (0..DOF).rev() {
        let b = &model.bodies[i];
        // Wrench of the child (already in frame i) plus this body's, about frame i's origin.
        let (f_c, n_c) = if i + 1 < DOF {
            let r = &ws.rot[i + 1];
            let fc = r * f_child;
            (fc, r * n_child + model.joints[i + 1].origin.position.cross(&fc))
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        let f = ws.force[i] + f_c;
        let n = ws.moment[i] + b.com.cross(&ws.force[i]) + n_c;
        tau[i] = n.z;
        f_child = f;
        n_child = n;
    }
    tau
}

/// Gravity torques g(q).
pub fn gravity(model: &RobotModel, ws: &mut DynamicsWorkspace, q: &JointVector) -> JointVector {
    ws.set_configuration(model, q);
    rnea_at_configuration(model, ws, None, None, true)
}

/// Nonlinear effects C(q, qd) qd + g(q).
pub fn nonlinear_effects(
    model: &RobotModel,
    ws: &mut DynamicsWorkspace,
    q: &JointVector,
    qd: &JointVector,
) -> JointVector {
    ws.set_configuration(model, q);
    rnea_at_configuration(model, ws, Some(qd), None, true)
}

/// Coriolis and centrifugal torques C(q, qd) qd alone (no gravity).
pub fn coriolis(model: &RobotModel, ws: &mut DynamicsWorkspace, q: &JointVector, qd: &JointVector) -> JointVector {
    ws.set_configuration(model, q);
    rnea_at_configuration(model, ws, Some(qd), None, false)
}

/// Joint-space mass matrix M(q) by the composite-rigid-body algorithm (stored in `ws.mass_matrix`).
pub fn crba<'w>(model: &RobotModel, ws: &'w mut DynamicsWorkspace, q: &JointVector) -> &'w MassMatrix {
    ws.set_configuration(model, q);
    crba_at_configuration(model, ws);
    &ws.mass_matrix
}

fn crba_at_configuration(model: &RobotModel, ws: &mut DynamicsWorkspace) {
    let eye = Matrix3::identity();
    // Composite bodies, tip to base, each about its own frame origin.
    for i in (0..DOF).rev() {
        let b = &model.bodies[i];
        let mut m = b.mass;
        let mut h = b.com * b.mass;
        let mut inertia = b.inertia + (eye * b.com.norm_squared() - b.com * b.com.transpose()) * b.mass;
        if i + 1 < DOF {
            let r = &ws.rot[i + 1];
            let p = &model.joints[i + 1].origin.position;
            let mc = ws.comp_mass[i + 1];
            let hr = r * ws.comp_h[i + 1];
            let ir = r * ws.comp_inertia[i + 1] * r.transpose();
            // Shift of the reference point by p (parallel-axis theorem with a first moment).
            inertia += ir + eye * (2.0 * p.dot(&hr)) - p * hr.transpose() - hr * p.transpose()
                + (eye * p.norm_squared() - p * p.transpose()) * mc;
            m += mc;
            h += hr + p * mc;
        }
        ws.comp_mass[i] = m;
        ws.comp_h[i] = h;
        ws.comp_inertia[i] = inertia;
    }
    let z = Vector3::z();
    for i in 0..DOF {
        // Wrench needed for a unit acceleration of joint i, carried down towards the base.
        let mut f = z.cross(&ws.comp_h[i]);
        let mut n = ws.comp_inertia[i] * z;
        ws.mass_matrix[(i, i)] = n.z;
        for k in (0..i).rev() {
            let r = &ws.rot[k + 1];
            f = r * f;
            n = r * n + model.joints[k + 1].origin.position.cross(&f);
            ws.mass_matrix[(k, i)] = n.z;
            ws.mass_matrix[(i, k)] = n.z;
        }
    }
}

/// Forward dynamics qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)), by CRBA and a Cholesky solve.
pub fn aba(
    model: &RobotModel,
    ws: &mut DynamicsWorkspace,
    q: &JointVector,
    qd: &JointVector,
    tau: &JointVector,
) -> Result<JointVector, RobotError> {
    ws.set_configuration(model, q);
    let nle = rnea_at_configuration(model, ws, Some(qd), None, true);
    crba_at_configuration(model, ws);
    let chol = ws.mass_matrix.cholesky().ok_or(RobotError::SingularMassMatrix)?;
    let rhs = SVector::<f64, DOF>::from_fn(|i, _| tau[i] - nle[i]);
    let qdd = chol.solve(&rhs);
    Ok(std::array::from_fn(|i| qdd[i]))
}
