//! Perception of a thrown ball (SPEC 6, perception): positions observed from launch at a
//! fixed rate with Gaussian noise, each available a fixed delay after it was taken, and the
//! ballistic state estimated from the observations so far by least squares with gravity known.
//! The estimate gives the predicted crossing of the interception plane (point, time, velocity)
//! with their standard deviations (the velocity's as the spread of its direction). Noise 0
//! gives the exact state from the first observation on.
use flashplan_sim::Ball;
use rand_chacha::rand_core::Rng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// How the ball is seen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerceptionSettings {
    /// Observations per second, from launch on (Hz).
    pub rate_hz: f64,
    /// Standard deviation of each observed coordinate (m); 0: exact positions.
    pub noise_m: f64,
    /// From an observation's time to when the estimator has it (s).
    pub delay_s: f64,
}

impl Default for PerceptionSettings {
    fn default() -> Self {
        PerceptionSettings { rate_hz: 200.0, noise_m: 0.0, delay_s: 0.010 }
    }
}

impl PerceptionSettings {
    /// Rejects a rate that is not positive, a negative noise or delay, and non-finite values;
    /// the message names the setting.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(format!("the observation rate must be a finite number of Hz > 0, got {}", self.rate_hz));
        }
        if !(self.noise_m.is_finite() && self.noise_m >= 0.0) {
            return Err(format!("the perception noise must be a finite number of metres >= 0, got {}", self.noise_m));
        }
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0) {
            return Err(format!("the observation delay must be a finite number of seconds >= 0, got {}", self.delay_s));
        }
        Ok(())
    }
}

/// One observed ball position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Observation {
    /// When it was taken, from launch (s).
    pub t: f64,
    /// The observed position (m).
    pub position: [f64; 3],
}

/// A standard normal draw (Box-Muller; two uniforms per draw keeps the stream simple).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let unit = |rng: &mut ChaCha8Rng| ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
    let (u1, u2) = (unit(rng), unit(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The observations of `ball` from launch until `until` (s), every 1 / rate.
pub fn observe(ball: &Ball, settings: &PerceptionSettings, until: f64, rng: &mut ChaCha8Rng) -> Vec<Observation> {
    let count = (until * settings.rate_hz).floor().max(0.0) as usize + 1;
    (0..count)
        .map(|k| {
            let t = k as f64 / settings.rate_hz;
            let p = ball.state(t).0;
            let mut position = p;
            if settings.noise_m > 0.0 {
                position.iter_mut().for_each(|c| *c += settings.noise_m * normal(rng));
            }
            Observation { t, position }
        })
        .collect()
}

/// The least-squares ballistic state: per axis, position and velocity at launch with their
/// 2x2 covariance (from the known observation noise).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BallEstimate {
    /// Position at launch (m).
    pub position: [f64; 3],
    /// Velocity at launch (m/s).
    pub velocity: [f64; 3],
    /// Per axis, the covariance of (position, velocity): [var p, cov, var v].
    pub covariance: [[f64; 3]; 3],
    /// Observations used.
    pub observations: usize,
    /// Gravity's magnitude (m/s^2), along -z.
    pub gravity: f64,
}

/// Where and when the estimated ball crosses the plane x = plane_x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PredictedIntercept {
    /// Time from launch (s).
    pub time: f64,
    /// The crossing point (m).
    pub point: [f64; 3],
    /// The ball's velocity there (m/s).
    pub velocity: [f64; 3],
    /// Standard deviation of the crossing time (s).
    pub time_std: f64,
    /// Standard deviations of the crossing point's y and z (m).
    pub point_std: [f64; 2],
    /// Standard deviation of the direction of the velocity there (rad): the catch axis'.
    pub direction_std: f64,
}

impl BallEstimate {
    /// The ball the estimate describes.
    pub fn ball(&self) -> Ball {
        Ball { position: self.position, velocity: self.velocity, gravity: self.gravity }
    }

    /// The predicted crossing of the plane x = `plane_x`, None when the estimated ball never
    /// reaches it (moving away or not at all).
    pub fn intercept(&self, plane_x: f64) -> Option<PredictedIntercept> {
        let (px, vx) = (self.position[0], self.velocity[0]);
        let time = (plane_x - px) / vx;
        if !(vx.abs() > 1e-9 && time.is_finite() && time > 0.0) {
            return None;
        }
        let (point, velocity) = self.ball().state(time);
        // First order: t_c = (plane_x - px) / vx; y_c = py + vy t_c; z_c = pz + vz t_c - g t_c^2 / 2.
        let var = |c: &[f64; 3], a: f64, b: f64| a * a * c[0] + 2.0 * a * b * c[1] + b * b * c[2];
        let var_t = var(&self.covariance[0], -1.0 / vx, -time / vx);
        let point_var = |axis: usize| var(&self.covariance[axis], 1.0, time) + velocity[axis].powi(2) * var_t;
        // v_x and v_y are constant; v_z(t_c) = v0z - g t_c. The direction moves by the
        // velocity's error across it over its length.
        let speed2: f64 = velocity.iter().map(|v| v * v).sum();
        let velocity_var =
            self.covariance[0][2] + self.covariance[1][2] + self.covariance[2][2] + self.gravity * self.gravity * var_t;
        Some(PredictedIntercept {
            time,
            point,
            velocity,
            time_std: var_t.max(0.0).sqrt(),
            point_std: [point_var(1).max(0.0).sqrt(), point_var(2).max(0.0).sqrt()],
            direction_std: (velocity_var.max(0.0) / speed2).sqrt(),
        })
    }
}

/// Least squares of p(t) = p0 + v0 t (- g t^2 / 2 on z) over `observations` with the noise
/// `sigma` (m) for the covariance. None with fewer than two distinct times.
pub fn estimate(observations: &[Observation], gravity: f64, sigma: f64) -> Option<BallEstimate> {
    let n = observations.len() as f64;
    // Times centred on their mean keep the normal equations well conditioned.
    let mean_t = observations.iter().map(|o| o.t).sum::<f64>() / n;
    let stt: f64 = observations.iter().map(|o| (o.t - mean_t).powi(2)).sum();
    if observations.len() < 2 || stt <= 1e-18 {
        return None;
    }
    let mut position = [0.0; 3];
    let mut velocity = [0.0; 3];
    for axis in 0..3 {
        let y = |o: &Observation| o.position[axis] + if axis == 2 { 0.5 * gravity * o.t * o.t } else { 0.0 };
        let mean_y = observations.iter().map(y).sum::<f64>() / n;
        let sty: f64 = observations.iter().map(|o| (o.t - mean_t) * (y(o) - mean_y)).sum();
        velocity[axis] = sty / stt;
        position[axis] = mean_y - velocity[axis] * mean_t;
    }
    // Cov(p0, v0) = sigma^2 (A^T A)^-1 with A's rows (1, t).
    let s2 = sigma * sigma;
    let cov = [s2 * (1.0 / n + mean_t * mean_t / stt), -s2 * mean_t / stt, s2 / stt];
    Some(BallEstimate { position, velocity, covariance: [cov; 3], observations: observations.len(), gravity })
}

/// The observations the estimator has at time `now` (from launch): those taken at or before
/// `now - delay`.
pub fn available(observations: &[Observation], delay: f64, now: f64) -> &[Observation] {
    let count = observations.partition_point(|o| o.t + delay <= now + 1e-12);
    &observations[..count]
}
