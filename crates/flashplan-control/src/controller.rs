//! Joint-space PD control with gravity compensation, as the Franka torque interface runs it
//! (1 kHz), with torques saturated at the active profile's limits; computed-torque
//! feed-forward (M qdd_d + C qd_d) is optional.
use flashplan_robot::dynamics::{gravity, rnea, DynamicsWorkspace};
use flashplan_robot::{JointVector, RobotModel};

/// PD gains per joint (Nm/rad, Nm s/rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Proportional gains (Nm/rad).
    pub kp: JointVector,
    /// Derivative gains (Nm s/rad).
    pub kd: JointVector,
}

/// Closed-loop bandwidth of [`Gains::for_model`] (rad/s).
pub const DEFAULT_BANDWIDTH: f64 = 40.0;

impl Gains {
    /// Critically damped per joint around the ready configuration: kp = M_ii w^2,
    /// kd = 2 M_ii w. Scaling by the joint's own inertia matters here: the rigid-body model has
    /// no motor armature, so the wrist with the catcher has M_77 ~ 2e-3 kg m^2 and gains sized for
    /// the real arm (Franka's examples: kp 600 / kd 50 on the shoulder, 50 / 10 on the wrist)
    /// make a 1 kHz zero-order-hold loop unstable on it.
    pub fn for_model(model: &RobotModel, bandwidth: f64) -> Gains {
        let mut ws = DynamicsWorkspace::default();
        let m = *flashplan_robot::dynamics::crba(model, &mut ws, &model.ready_configuration);
        Gains {
            kp: std::array::from_fn(|i| m[(i, i)] * bandwidth * bandwidth),
            kd: std::array::from_fn(|i| 2.0 * m[(i, i)] * bandwidth),
        }
    }
}

/// Control law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlMode {
    /// tau = Kp e + Kd e_dot + g(q): what the Franka torque interface runs.
    PdGravity,
    /// Computed torque: tau = M(q) (qdd_d + w^2 e + 2 w e_dot) + C(q, qd) qd + g(q), with the
    /// same bandwidth w on every joint: decouples the arm, so tracking does not depend on the
    /// (here very uneven, see [`Gains::for_model`]) inertia of the joints.
    ComputedTorque {
        /// The closed-loop bandwidth w (rad/s).
        bandwidth: f64,
    },
}

#[derive(Debug, Clone)]
/// A joint-space tracking controller: the torque command for a desired (q, qd, qdd).
pub struct Controller {
    /// The PD gains (`PdGravity`).
    pub gains: Gains,
    /// The control law.
    pub mode: ControlMode,
    ws: DynamicsWorkspace,
}

impl Controller {
    /// A controller with its own dynamics workspace.
    pub fn new(gains: Gains, mode: ControlMode) -> Self {
        Controller { gains, mode, ws: DynamicsWorkspace::default() }
    }

    /// Torque command for the measured (q, qd) and desired (q_d, qd_d, qdd_d), saturated at
    /// the model's effort limits.
    pub fn torque(
        &mut self,
        model: &RobotModel,
        q: &JointVector,
        qd: &JointVector,
        q_d: &JointVector,
        qd_d: &JointVector,
        qdd_d: &JointVector,
    ) -> JointVector {
        let raw: JointVector = match self.mode {
            ControlMode::PdGravity => {
                let g = gravity(model, &mut self.ws, q);
                std::array::from_fn(|i| {
                    g[i] + self.gains.kp[i] * (q_d[i] - q[i]) + self.gains.kd[i] * (qd_d[i] - qd[i])
                })
            }
            ControlMode::ComputedTorque { bandwidth: w } => {
                // RNEA with the commanded acceleration gives M a + C qd + g in one pass.
                let a: JointVector =
                    std::array::from_fn(|i| qdd_d[i] + w * w * (q_d[i] - q[i]) + 2.0 * w * (qd_d[i] - qd[i]));
                rnea(model, &mut self.ws, q, qd, &a)
            }
        };
        std::array::from_fn(|i| raw[i].clamp(-model.effort_limits[i], model.effort_limits[i]))
    }
}
