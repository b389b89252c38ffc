//! Torque-constrained uniform time scaling of an executed curve q(s), s in [0, 1], t = s T.
//!
//! With qdot = q'/T and qddot = q''/T^2, inverse dynamics is quadratic in the velocity, so at
//! every sample s_k:  tau(s_k; T) = a_k / T^2 + g_k,  a_k = RNEA(q_k, q'_k, q''_k) - g(q_k).
//! The normalized peak torque Phi(T) = max_{i,k} |tau_i(s_k; T)| / tau_max,i decreases in T, and
//! the smallest T with Phi(T) <= alpha has a closed form in x = 1/T^2: every (i, k) gives
//! -alpha tau_max - g <= a x <= alpha tau_max - g, an upper bound on x. Velocity limits add
//! T >= max |q'_i| / v_max,i. [`time_scale`] uses the closed form (the hot path);
//! [`time_scale_bisection`] is the paper's binary search on Phi, kept to test against.
use flashplan_planning::path::ExecutedCurve;
use flashplan_robot::dynamics::{gravity, rnea, DynamicsWorkspace};
use flashplan_robot::{JointVector, RobotModel, DOF};
use serde::Serialize;
use thiserror::Error;

/// Samples per curve. Chosen by convergence: on the dev-set RRT-Connect paths T* changes by
/// less than 0.5 % from K to 2K for K >= 64 (see docs/CONTROL.md); 200 leaves margin.
pub const DEFAULT_SAMPLES: usize = 200;

#[derive(Debug, Error, PartialEq)]
/// Why a curve cannot be time-scaled.
pub enum TimingError {
    /// Gravity alone exceeds a torque limit somewhere on the curve: no duration works.
    #[error("gravity alone needs {ratio:.2} x the torque limit of joint {joint} at s = {s:.3}: no duration works")]
    GravityExceedsLimit {
        /// The joint (1-based).
        joint: usize,
        /// Where along the curve.
        s: f64,
        /// Gravity torque over the (margined) limit.
        ratio: f64,
    },
    #[error("need at least 2 samples, got {0}")]
    /// Fewer than two samples of the curve.
    TooFewSamples(usize),
    #[error("safety margin alpha must be in (0, 1], got {0}")]
    /// A torque margin outside (0, 1].
    InvalidMargin(f64),
}

/// Which constraint fixes T*.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Binding {
    /// A torque limit binds.
    Torque,
    /// A velocity limit binds.
    Velocity,
    /// The curve does not move (T* = 0).
    None,
}

/// The result of time scaling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimeScaling {
    /// Shortest duration (s) meeting the torque (with margin) and velocity limits.
    pub t_star: f64,
    /// Joint (1-based) and constraint that bind at T*.
    pub binding_joint: usize,
    /// Which constraint binds at T*.
    pub binding: Binding,
    /// The torque-only and velocity-only bounds.
    pub t_torque: f64,
    /// The velocity-only bound (s).
    pub t_velocity: f64,
}

/// a_k, g_k and q'_k at K samples of a curve: everything Phi(T) needs, for any T.
#[derive(Debug, Clone)]
pub struct TimingSamples {
    /// The sample points along the curve, 0 to 1.
    pub s: Vec<f64>,
    /// a_k = M(q) q'' + C(q, q') q' at each sample: the torque per unit s'^2.
    pub a: Vec<JointVector>,
    /// g_k = g(q) at each sample: the gravity torque.
    pub g: Vec<JointVector>,
    /// q'_k at each sample: the joint speed per unit s'.
    pub dq: Vec<JointVector>,
}

impl TimingSamples {
    /// K uniformly spaced samples (s = 0 and 1 included); 2K RNEA calls.
    pub fn new(
        model: &RobotModel,
        curve: &ExecutedCurve,
        k: usize,
        ws: &mut DynamicsWorkspace,
    ) -> Result<Self, TimingError> {
        if k < 2 {
            return Err(TimingError::TooFewSamples(k));
        }
        let mut out = TimingSamples {
            s: Vec::with_capacity(k),
            a: Vec::with_capacity(k),
            g: Vec::with_capacity(k),
            dq: Vec::with_capacity(k),
        };
        for j in 0..k {
            let s = j as f64 / (k - 1) as f64;
            let (q, dq, ddq) = curve.evaluate(s);
            let g = gravity(model, ws, &q);
            let tau = rnea(model, ws, &q, &dq, &ddq);
            out.s.push(s);
            out.a.push(std::array::from_fn(|i| tau[i] - g[i]));
            out.g.push(g);
            out.dq.push(dq);
        }
        Ok(out)
    }

    /// Phi(T): the peak of |tau_i| / tau_max,i over joints and samples.
    pub fn phi(&self, model: &RobotModel, t: f64) -> f64 {
        let x = 1.0 / (t * t);
        let mut worst: f64 = 0.0;
        for (a, g) in self.a.iter().zip(&self.g) {
            for i in 0..DOF {
                worst = worst.max((a[i] * x + g[i]).abs() / model.effort_limits[i]);
            }
        }
        worst
    }

    fn velocity_bound(&self, model: &RobotModel) -> (f64, usize) {
        let mut best = (0.0, 0);
        for dq in &self.dq {
            for (i, (v, limit)) in dq.iter().zip(&model.velocity_limits).enumerate() {
                let t = v.abs() / limit;
                if t > best.0 {
                    best = (t, i);
                }
            }
        }
        best
    }

    /// The exact T* from the samples (closed form), with safety margin `alpha` (Phi <= alpha).
    pub fn solve(&self, model: &RobotModel, alpha: f64) -> Result<TimeScaling, TimingError> {
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(TimingError::InvalidMargin(alpha));
        }
        let mut x_max = f64::INFINITY;
        let mut torque_joint = 0;
        for (k, (a, g)) in self.a.iter().zip(&self.g).enumerate() {
            for i in 0..DOF {
                let limit = alpha * model.effort_limits[i];
                if g[i].abs() > limit {
                    return Err(TimingError::GravityExceedsLimit {
                        joint: i + 1,
                        s: self.s[k],
                        ratio: g[i].abs() / model.effort_limits[i],
                    });
                }
                let bound = if a[i] > 0.0 {
                    (limit - g[i]) / a[i]
                } else if a[i] < 0.0 {
                    (-limit - g[i]) / a[i]
                } else {
                    f64::INFINITY
                };
                if bound < x_max {
                    x_max = bound;
                    torque_joint = i;
                }
            }
        }
        let t_torque = if x_max.is_finite() { 1.0 / x_max.sqrt() } else { 0.0 };
        let (t_velocity, velocity_joint) = self.velocity_bound(model);
        let (t_star, binding_joint, binding) = if t_torque == 0.0 && t_velocity == 0.0 {
            (0.0, 0, Binding::None)
        } else if t_torque >= t_velocity {
            (t_torque, torque_joint + 1, Binding::Torque)
        } else {
            (t_velocity, velocity_joint + 1, Binding::Velocity)
        };
        Ok(TimeScaling { t_star, binding_joint, binding, t_torque, t_velocity })
    }
}

/// Time scaling with the closed form on [`DEFAULT_SAMPLES`] samples (the hot path).
pub fn time_scale(
    model: &RobotModel,
    curve: &ExecutedCurve,
    alpha: f64,
    ws: &mut DynamicsWorkspace,
) -> Result<TimeScaling, TimingError> {
    TimingSamples::new(model, curve, DEFAULT_SAMPLES, ws)?.solve(model, alpha)
}

/// The paper's method: binary search on Phi(T) <= alpha (relative tolerance `tol`), then the
/// velocity limits. Agrees with [`time_scale`] to within `tol`.
pub fn time_scale_bisection(
    samples: &TimingSamples,
    model: &RobotModel,
    alpha: f64,
    tol: f64,
) -> Result<f64, TimingError> {
    let exact = samples.solve(model, alpha)?; // also validates gravity feasibility and alpha
    let (t_velocity, _) = samples.velocity_bound(model);
    if exact.t_torque == 0.0 {
        return Ok(t_velocity);
    }
    let (mut lo, mut hi) = (1e-6, 1.0);
    while samples.phi(model, hi) > alpha {
        hi *= 2.0;
    }
    while (hi - lo) > tol * hi {
        let mid = 0.5 * (lo + hi);
        if samples.phi(model, mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(hi.max(t_velocity))
}

/// One path's timing (an entry of `flashplan timing`'s report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathTiming {
    /// The query's id.
    pub id: u64,
    /// The uniform scaling's duration T* (s).
    pub t_star: f64,
    /// The joint (1-based) that binds at T*.
    pub binding_joint: usize,
    /// Which of its limits binds.
    pub binding: Binding,
    /// The torque-only bound (s).
    pub t_torque: f64,
    /// The velocity-only bound (s).
    pub t_velocity: f64,
    /// The executed curve's knot times, 0 to 1.
    pub knots_s: Vec<f64>,
    /// Its knots.
    pub knots_q: Vec<JointVector>,
    /// The duration of the chosen method's timing (s).
    pub duration_s: f64,
    /// TOPP-RA's duration (s), when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_topp: Option<f64>,
    /// The chosen method's computing time (us).
    pub time_us: f64,
}

impl PathTiming {
    /// The record of query `id`'s curve with its uniform scaling (TOPP's fields unset).
    pub fn uniform(id: u64, curve: &ExecutedCurve, scaled: &TimeScaling, time_us: f64) -> PathTiming {
        PathTiming {
            id,
            t_star: scaled.t_star,
            binding_joint: scaled.binding_joint,
            binding: scaled.binding,
            t_torque: scaled.t_torque,
            t_velocity: scaled.t_velocity,
            knots_s: curve.s.clone(),
            knots_q: curve.q.clone(),
            duration_s: scaled.t_star,
            t_topp: None,
            time_us,
        }
    }
}

/// `flashplan timing`'s report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingReport {
    /// The executed curve's kind.
    pub curve: String,
    /// `uniform` or `topp`.
    pub method: String,
    /// TOPP-RA's grid intervals.
    pub grid: usize,
    /// The fraction of the torque limits used.
    pub alpha: f64,
    /// The limit profile.
    pub limits: String,
    /// The end effector.
    pub end_effector: String,
    /// One entry per successful path.
    pub paths: Vec<PathTiming>,
}

/// The file `flashplan timing --trajectory-out` writes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoryFile {
    /// `uniform` or `topp`.
    pub method: String,
    /// One trajectory per successful path.
    pub trajectories: Vec<crate::topp::SampledTrajectory>,
}
