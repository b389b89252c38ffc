//! Joint-space PD control with gravity compensation, as the Franka torque interface runs it
//! (1 kHz), with torques saturated at the active profile's limits; computed-torque
//! feed-forward (M qdd_d + C qd_d) is optional.
use flashplan_robot::dynamics::{gravity, rnea, DynamicsWorkspace};
use flashplan_robot::{JointVector, RobotModel};

/// PD gains per joint (Nm/rad, Nm s/rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub kp: JointVector,
    pub kd: JointVector,
}

impl Default for Gains {
    /// Franka's example joint-impedance gains, stiffer on the wrist for the catcher's light
    /// distal links: kp = 600, 600, 600, 600, 250, 150, 50; kd = 50, 50, 50, 20, 20, 20, 10.
    fn default() -> Self {
        Gains { kp: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0], kd: [50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0] }
    }
}

#[derive(Debug, Clone)]
pub struct Controller {
    pub gains: Gains,
    pub feed_forward: bool,
    ws: DynamicsWorkspace,
}

impl Controller {
    pub fn new(gains: Gains, feed_forward: bool) -> Self {
        Controller { gains, feed_forward, ws: DynamicsWorkspace::default() }
    }

    /// Torque command for the measured (q, qd) and desired (q_d, qd_d, qdd_d), saturated.
    pub fn torque(
        &mut self,
        model: &RobotModel,
        q: &JointVector,
        qd: &JointVector,
        q_d: &JointVector,
        qd_d: &JointVector,
        qdd_d: &JointVector,
    ) -> JointVector {
        // Feed-forward: RNEA at the desired state already contains gravity at q_d; use the
        // measured q for gravity compensation as the Franka interface does.
        let base = if self.feed_forward {
            let ff = rnea(model, &mut self.ws, q_d, qd_d, qdd_d);
            let g_d = gravity(model, &mut self.ws, q_d);
            let g = gravity(model, &mut self.ws, q);
            std::array::from_fn(|i| ff[i] - g_d[i] + g[i])
        } else {
            gravity(model, &mut self.ws, q)
        };
        std::array::from_fn(|i| {
            let tau = base[i] + self.gains.kp[i] * (q_d[i] - q[i]) + self.gains.kd[i] * (qd_d[i] - qd[i]);
            tau.clamp(-model.effort_limits[i], model.effort_limits[i])
        })
    }
}

