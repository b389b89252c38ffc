//! Simulation (SPEC 6): the arm with its end effector integrated by classical RK4 on forward
//! dynamics (the robot crate's ABA) with the torque held over each step (zero-order hold, as a
//! 1 kHz torque interface delivers it), joint limits enforced, collisions with boxes, floor and
//! itself detected after every step, and the ball as a point mass under gravity (closed form;
//! no drag). Deterministic: no randomness, no threads.
#![warn(missing_docs)]

use flashplan_robot::dynamics::{aba, DynamicsWorkspace};
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::CollisionChecker;
use thiserror::Error;

/// Default step: 1 kHz, the controller rate.
pub const DEFAULT_DT: f64 = 1e-3;

#[derive(Debug, Error, PartialEq)]
/// Why a simulator cannot be built or stepped.
pub enum SimError {
    #[error("step must be finite and > 0, got {0}")]
    /// A step that is not finite and positive.
    InvalidStep(f64),
    #[error("{0}")]
    /// The dynamics rejected the state (the robot crate's message).
    Dynamics(String),
    #[error("torque command has a non-finite entry")]
    /// A torque command with a NaN or an infinity.
    NonFiniteTorque,
}

/// What happened during a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEvent {
    /// Nothing happened.
    Ok,
    /// The arm collided (boxes, floor or itself): the episode ends.
    Collision,
    /// A joint reached its limit; it was stopped there (velocity zeroed).
    JointLimit {
        /// The joint (0-based).
        joint: usize,
    },
}

/// The arm's state and the integrator.
#[derive(Debug, Clone)]
pub struct ArmSimulator {
    /// The robot simulated.
    pub model: RobotModel,
    /// Joint positions (rad).
    pub q: JointVector,
    /// Joint velocities (rad/s).
    pub qd: JointVector,
    /// Simulated time (s).
    pub time: f64,
    /// Integration step (s).
    pub dt: f64,
    ws: DynamicsWorkspace,
}

impl ArmSimulator {
    /// A simulator at (q, qd) stepping by `dt` seconds (RK4).
    pub fn new(model: RobotModel, q: JointVector, qd: JointVector, dt: f64) -> Result<Self, SimError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SimError::InvalidStep(dt));
        }
        Ok(ArmSimulator { model, q, qd, time: 0.0, dt, ws: DynamicsWorkspace::default() })
    }

    fn acceleration(&mut self, q: &JointVector, qd: &JointVector, tau: &JointVector) -> Result<JointVector, SimError> {
        aba(&self.model, &mut self.ws, q, qd, tau).map_err(|e| SimError::Dynamics(e.to_string()))
    }

    /// One RK4 step with torque `tau`; then limits and (when a checker is given) collisions.
    pub fn step(&mut self, tau: &JointVector, checker: Option<&CollisionChecker>) -> Result<StepEvent, SimError> {
        if tau.iter().any(|t| !t.is_finite()) {
            return Err(SimError::NonFiniteTorque);
        }
        let h = self.dt;
        let (q0, v0) = (self.q, self.qd);
        let add =
            |a: &JointVector, b: &JointVector, s: f64| -> JointVector { std::array::from_fn(|i| a[i] + b[i] * s) };
        let a1 = self.acceleration(&q0, &v0, tau)?;
        let (q2, v2) = (add(&q0, &v0, h / 2.0), add(&v0, &a1, h / 2.0));
        let a2 = self.acceleration(&q2, &v2, tau)?;
        let (q3, v3) = (add(&q0, &v2, h / 2.0), add(&v0, &a2, h / 2.0));
        let a3 = self.acceleration(&q3, &v3, tau)?;
        let (q4, v4) = (add(&q0, &v3, h), add(&v0, &a3, h));
        let a4 = self.acceleration(&q4, &v4, tau)?;
        for i in 0..DOF {
            self.q[i] = q0[i] + h / 6.0 * (v0[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            self.qd[i] = v0[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        self.time += h;
        let mut event = StepEvent::Ok;
        for (i, j) in self.model.joints.iter().enumerate() {
            if self.q[i] < j.lower || self.q[i] > j.upper {
                self.q[i] = self.q[i].clamp(j.lower, j.upper);
                self.qd[i] = 0.0;
                event = StepEvent::JointLimit { joint: i + 1 };
            }
        }
        if let Some(c) = checker {
            if !c.is_valid(&self.q) {
                return Ok(StepEvent::Collision);
            }
        }
        Ok(event)
    }

    /// Kinetic energy 0.5 qd^T M(q) qd.
    pub fn kinetic_energy(&mut self) -> f64 {
        let m = *flashplan_robot::dynamics::crba(&self.model, &mut self.ws, &self.q);
        let mut e = 0.0;
        for i in 0..DOF {
            for j in 0..DOF {
                e += self.qd[i] * m[(i, j)] * self.qd[j];
            }
        }
        0.5 * e
    }
}

/// A ball in free flight: position and velocity at time 0 (world frame), gravity along -z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    /// Position at time 0 (m, world frame).
    pub position: [f64; 3],
    /// Velocity at time 0 (m/s).
    pub velocity: [f64; 3],
    /// Gravity's magnitude (m/s^2), along -z.
    pub gravity: f64,
}

impl Ball {
    /// A ball under Earth's gravity (9.81 m/s^2).
    pub fn new(position: [f64; 3], velocity: [f64; 3]) -> Ball {
        Ball { position, velocity, gravity: 9.81 }
    }

    /// Closed-form state at time `t`.
    pub fn state(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let p = [
            self.position[0] + self.velocity[0] * t,
            self.position[1] + self.velocity[1] * t,
            self.position[2] + self.velocity[2] * t - 0.5 * self.gravity * t * t,
        ];
        let v = [self.velocity[0], self.velocity[1], self.velocity[2] - self.gravity * t];
        (p, v)
    }

    /// Launch velocity that takes the ball from `from` to `to` with horizontal speed `vx`
    /// along x (|vx| > 0), by ballistics: flight time |dx| / |vx|.
    pub fn launch_velocity(from: [f64; 3], to: [f64; 3], vx: f64, gravity: f64) -> Option<([f64; 3], f64)> {
        let dx = to[0] - from[0];
        if vx.abs() < 1e-9 || dx.abs() < 1e-9 || dx.signum() != vx.signum() {
            return None;
        }
        let t = dx / vx;
        let vy = (to[1] - from[1]) / t;
        let vz = (to[2] - from[2] + 0.5 * gravity * t * t) / t;
        Some(([vx, vy, vz], t))
    }
}
