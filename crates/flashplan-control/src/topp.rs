//! Time-optimal path parametrization by reachability analysis (TOPP-RA: Pham & Pham, "A New
//! Approach to Time-Optimal Path Parameterization Based on Reachability Analysis", IEEE T-RO
//! 2018) over an executed curve q(s).
//!
//! On a grid s_0 < ... < s_N with x = s'^2 and u = s'' (constant on each interval, so
//! x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i), every limit at grid point i is a linear row
//! lo <= a u + b x <= hi (collocation, as toppra's default for torques):
//! - torque: tau = M q' u + (M q'' + C(q, q') q') x + g, i.e. a = RNEA(q, 0, q') - g,
//!   b = RNEA(q, q', q'') - g, the row's bounds +-tau_max - g;
//! - acceleration (optional): qdd = q' u + q'' x;
//! - velocity: |q'_j| sqrt(x) <= v_max,j, an upper bound on x.
//!
//! The backward pass computes the controllable sets K_i (the x at s_i from which rest at s_N
//! can still be reached), each a two-variable linear program; the forward pass starts at the
//! given x_0 and takes the largest u that stays in K_{i+1}. The result is the fastest profile on
//! the grid; [`ToppProfile::sample`] turns it into (t, q, qd, qdd).
use flashplan_planning::path::ExecutedCurve;
use flashplan_robot::dynamics::{gravity, rnea, DynamicsWorkspace};
use flashplan_robot::{JointVector, RobotModel, DOF};
use thiserror::Error;

/// Grid intervals of [`ToppLimits::default`]. On the dev set's RRT-Connect paths T at 100
/// intervals is 1.0 % longer (median, 2.5 % at most) than at 400, in a quarter of the time
/// (~0.25 ms): the catch's t_plan includes it.
pub const DEFAULT_GRID: usize = 100;

/// Bound on x = s'^2 and |u| where no limit binds (a joint at rest on the curve, q' = 0).
const UNBOUNDED: f64 = 1e9;

#[derive(Debug, Error, PartialEq)]
/// Why TOPP-RA cannot time a curve.
pub enum ToppError {
    #[error("need at least 2 grid intervals, got {0}")]
    /// Fewer than two grid intervals.
    TooFewGridPoints(usize),
    #[error("{0} must be in (0, 1], got {1}")]
    /// A limit fraction (its name, its value) outside (0, 1].
    InvalidFraction(&'static str, f64),
    /// An acceleration limit that is not finite and positive.
    #[error("acceleration limit of joint {joint} must be finite and > 0, got {value}")]
    InvalidAcceleration {
        /// The joint (0-based).
        joint: usize,
        /// The rejected limit.
        value: f64,
    },
    #[error("start velocity s' = {0} must be finite and >= 0")]
    /// A start velocity that is negative or not finite.
    InvalidStartVelocity(f64),
    /// No profile reaches rest at the goal.
    #[error("no velocity profile reaches rest at the goal from s = {s:.3} (the limits cannot hold there: gravity alone over a torque limit, or no way to stop in time)")]
    Infeasible {
        /// Where along the path.
        s: f64,
    },
    /// The start velocity is too fast to stop by the goal.
    #[error("the start velocity s' = {start:.4} is too fast to stop by the goal (at most {max:.4})")]
    StartTooFast {
        /// The given start velocity s'.
        start: f64,
        /// The fastest start that can still stop.
        max: f64,
    },
}

/// One sample of a timed trajectory: (t, q, qd, qdd).
pub type TrajectorySample = (f64, JointVector, JointVector, JointVector);

/// The limits TOPP respects.
#[derive(Debug, Clone, PartialEq)]
pub struct ToppLimits {
    /// Fraction of the model's torque limits used (the rest is left for feedback).
    pub torque_fraction: f64,
    /// Fraction of the model's velocity limits used.
    pub velocity_fraction: f64,
    /// Optional joint acceleration limits (rad/s^2).
    pub acceleration: Option<JointVector>,
    /// Grid intervals along s.
    pub grid: usize,
}

impl Default for ToppLimits {
    fn default() -> Self {
        ToppLimits { torque_fraction: 1.0, velocity_fraction: 1.0, acceleration: None, grid: DEFAULT_GRID }
    }
}

/// One linear limit at a grid point: lo <= a u + b x <= hi.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Coefficient of u = s''.
    pub a: f64,
    /// Coefficient of x = s'^2.
    pub b: f64,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// The limits at one grid point: rows and the largest x.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridLimits {
    /// The linear limits on (u, x).
    pub rows: Vec<Row>,
    /// The largest x the velocity limits allow.
    pub x_max: f64,
}

/// The fastest profile on the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ToppProfile {
    /// Grid s_0 = 0 .. s_N = 1.
    pub s: Vec<f64>,
    /// x_i = s'^2 at the grid points.
    pub x: Vec<f64>,
    /// u_i = s'' on interval i.
    pub u: Vec<f64>,
    /// Time at each grid point (t_0 = 0).
    pub t: Vec<f64>,
    /// The controllable sets [min, max] of x.
    pub controllable: Vec<(f64, f64)>,
}

impl ToppProfile {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap_or(&0.0)
    }

    /// (s, s', s'') at time `t` (clamped to [0, duration]).
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        let t = t.clamp(0.0, self.duration());
        let i = self.t.partition_point(|&ti| ti <= t).clamp(1, n - 1) - 1;
        let tau = t - self.t[i];
        let v0 = self.x[i].max(0.0).sqrt();
        let u = self.u[i];
        let sd = (v0 + u * tau).max(0.0);
        let s = (self.s[i] + v0 * tau + 0.5 * u * tau * tau).clamp(self.s[i], self.s[i + 1]);
        (s, sd, u)
    }

    /// `count` >= 2 samples uniform in time of the curve.
    pub fn sample(&self, curve: &ExecutedCurve, count: usize) -> Vec<TrajectorySample> {
        let count = count.max(2);
        let duration = self.duration();
        (0..count)
            .map(|k| {
                let t = duration * k as f64 / (count - 1) as f64;
                let (s, sd, sdd) = self.at(t);
                let (q, dq, ddq) = curve.evaluate(s);
                let qd = std::array::from_fn(|j| dq[j] * sd);
                let qdd = std::array::from_fn(|j| dq[j] * sdd + ddq[j] * sd * sd);
                (t, q, qd, qdd)
            })
            .collect()
    }
}

/// The robot's limits along `curve` on a uniform grid of `limits.grid` intervals.
pub fn robot_grid_limits(
    model: &RobotModel,
    curve: &ExecutedCurve,
    limits: &ToppLimits,
    ws: &mut DynamicsWorkspace,
) -> Result<(Vec<f64>, Vec<GridLimits>), ToppError> {
    if limits.grid < 2 {
        return Err(ToppError::TooFewGridPoints(limits.grid));
    }
    for (name, f) in [("torque_fraction", limits.torque_fraction), ("velocity_fraction", limits.velocity_fraction)] {
        if !(f > 0.0 && f <= 1.0) {
            return Err(ToppError::InvalidFraction(name, f));
        }
    }
    if let Some(acc) = &limits.acceleration {
        if let Some(j) = acc.iter().position(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(ToppError::InvalidAcceleration { joint: j + 1, value: acc[j] });
        }
    }
    let n = limits.grid;
    let zero = [0.0; DOF];
    let mut grid = Vec::with_capacity(n + 1);
    let mut all = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let s = i as f64 / n as f64;
        let (q, dq, ddq) = curve.evaluate(s);
        let g = gravity(model, ws, &q);
        let m_dq = rnea(model, ws, &q, &zero, &dq);
        let full = rnea(model, ws, &q, &dq, &ddq);
        let mut rows = Vec::with_capacity(2 * DOF);
        let mut x_max = UNBOUNDED;
        for j in 0..DOF {
            let tau = limits.torque_fraction * model.effort_limits[j];
            rows.push(Row { a: m_dq[j] - g[j], b: full[j] - g[j], lo: -tau - g[j], hi: tau - g[j] });
            if let Some(acc) = &limits.acceleration {
                rows.push(Row { a: dq[j], b: ddq[j], lo: -acc[j], hi: acc[j] });
            }
            let v = limits.velocity_fraction * model.velocity_limits[j];
            if dq[j].abs() > 1e-12 {
                x_max = x_max.min((v / dq[j]).powi(2));
            }
        }
        grid.push(s);
        all.push(GridLimits { rows, x_max });
    }
    Ok((grid, all))
}

/// TOPP-RA on `curve` for `model` from s' = `start_velocity` at s = 0 to rest at s = 1.
pub fn topp(
    model: &RobotModel,
    curve: &ExecutedCurve,
    limits: &ToppLimits,
    start_velocity: f64,
    ws: &mut DynamicsWorkspace,
) -> Result<ToppProfile, ToppError> {
    let (grid, rows) = robot_grid_limits(model, curve, limits, ws)?;
    topp_on_grid(&grid, &rows, start_velocity)
}

/// TOPP-RA on given grid limits (any system whose limits are linear in (u, x)).
pub fn topp_on_grid(grid: &[f64], limits: &[GridLimits], start_velocity: f64) -> Result<ToppProfile, ToppError> {
    let n = grid.len().saturating_sub(1);
    if n < 2 || limits.len() != grid.len() {
        return Err(ToppError::TooFewGridPoints(n));
    }
    if !(start_velocity.is_finite() && start_velocity >= 0.0) {
        return Err(ToppError::InvalidStartVelocity(start_velocity));
    }
    // Backward pass: K_N = {0} (rest at the goal), checked against the goal's own limits.
    let mut k = vec![(0.0, 0.0); n + 1];
    let mut planes = Vec::with_capacity(4 * limits[0].rows.len() + 6);
    if x_interval(&limits[n], None, &mut planes).is_none() {
        return Err(ToppError::Infeasible { s: grid[n] });
    }
    for i in (0..n).rev() {
        let step = 2.0 * (grid[i + 1] - grid[i]);
        k[i] = x_interval(&limits[i], Some((&limits[i + 1], step, k[i + 1])), &mut planes)
            .ok_or(ToppError::Infeasible { s: grid[i] })?;
    }
    let x0 = start_velocity * start_velocity;
    let tolerance = 1e-9 * (1.0 + k[0].1);
    if x0 > k[0].1 + tolerance || x0 < k[0].0 - tolerance {
        return Err(ToppError::StartTooFast { start: start_velocity, max: k[0].1.max(0.0).sqrt() });
    }
    // Forward pass: the largest admissible u at each step.
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    let mut t = vec![0.0; n + 1];
    x[0] = x0.clamp(k[0].0, k[0].1);
    for i in 0..n {
        let step = 2.0 * (grid[i + 1] - grid[i]);
        let (lo, hi) = u_interval(&limits[i], &limits[i + 1], x[i], step, k[i + 1], &mut planes);
        // Rounding can leave the interval empty by a hair: the upper end still lands in K_{i+1}.
        let ui = if hi >= lo { hi } else { 0.5 * (lo + hi) };
        let next = (x[i] + step * ui).clamp(k[i + 1].0, k[i + 1].1).max(0.0);
        u[i] = (next - x[i]) / step;
        x[i + 1] = next;
        let speed = x[i].sqrt() + next.sqrt();
        t[i + 1] = t[i] + if speed > 0.0 { 2.0 * (grid[i + 1] - grid[i]) / speed } else { 0.0 };
    }
    Ok(ToppProfile { s: grid.to_vec(), x, u, t, controllable: k })
}

/// Half-planes alpha u + beta x <= gamma of interval i: the rows of its first grid point `l`,
/// those of the next one (`next`: its limits, the step 2 (s_{i+1} - s_i) and K_{i+1}) at
/// x + step u, x + step u in K_{i+1}, and the box bounds.
fn half_planes(l: &GridLimits, next: Option<(&GridLimits, f64, (f64, f64))>, out: &mut Vec<(f64, f64, f64)>) {
    out.clear();
    for r in &l.rows {
        out.push((r.a, r.b, r.hi));
        out.push((-r.a, -r.b, -r.lo));
    }
    if let Some((l1, step, (lo, hi))) = next {
        for r in &l1.rows {
            let a = r.a + r.b * step;
            out.push((a, r.b, r.hi));
            out.push((-a, -r.b, -r.lo));
        }
        out.push((step, 1.0, hi));
        out.push((-step, -1.0, -lo));
    }
    out.push((1.0, 0.0, UNBOUNDED));
    out.push((-1.0, 0.0, UNBOUNDED));
    out.push((0.0, 1.0, l.x_max.min(UNBOUNDED)));
    out.push((0.0, -1.0, 0.0));
}

/// The feasible u for a fixed x: [max of lower bounds, min of upper bounds].
fn u_range(planes: &[(f64, f64, f64)], x: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for &(alpha, beta, gamma) in planes {
        let rhs = gamma - beta * x;
        if alpha > 1e-12 {
            hi = hi.min(rhs / alpha);
        } else if alpha < -1e-12 {
            lo = lo.max(rhs / alpha);
        } else if rhs < -1e-9 * (1.0 + gamma.abs()) {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
    }
    (lo, hi)
}

/// [min x, max x] over the feasible (u, x) of an interval: a two-variable linear program.
/// For a fixed x the feasible u form [L(x), U(x)] (L the largest lower bound, U the smallest
/// upper one), so h(x) = U(x) - L(x) is concave and piecewise linear and the feasible x are the
/// interval where h >= 0 within the x-only bounds. From either end of those bounds a Newton
/// step on h (through a supergradient) never overshoots its root and lands on it after a few
/// pieces; [`x_interval_by_vertices`] (every vertex, ~30x slower) is the test's reference.
fn x_interval(
    l: &GridLimits,
    next: Option<(&GridLimits, f64, (f64, f64))>,
    planes: &mut Vec<(f64, f64, f64)>,
) -> Option<(f64, f64)> {
    half_planes(l, next, planes);
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for &(alpha, beta, gamma) in planes.iter() {
        if alpha.abs() > 1e-12 {
            continue;
        }
        if beta > 1e-12 {
            hi = hi.min(gamma / beta);
        } else if beta < -1e-12 {
            lo = lo.max(gamma / beta);
        } else if gamma < -1e-9 {
            return None;
        }
    }
    if lo > hi + 1e-12 {
        return None;
    }
    let x_max = root_from(planes, hi, lo, -1.0)?;
    let x_min = root_from(planes, lo, x_max, 1.0)?;
    Some((x_min, x_max))
}

/// h(x) = U(x) - L(x) and a supergradient of it at x.
fn h_and_slope(planes: &[(f64, f64, f64)], x: f64) -> (f64, f64) {
    let (mut u, mut su, mut l, mut sl) = (f64::INFINITY, 0.0, f64::NEG_INFINITY, 0.0);
    for &(alpha, beta, gamma) in planes {
        if alpha.abs() <= 1e-12 {
            continue;
        }
        let v = (gamma - beta * x) / alpha;
        if alpha > 0.0 && v < u {
            (u, su) = (v, -beta / alpha);
        } else if alpha < 0.0 && v > l {
            (l, sl) = (v, -beta / alpha);
        }
    }
    (u - l, su - sl)
}

/// Starting at `x` and moving in `direction` (-1: down, +1: up) no further than `limit`, the
/// first x with h(x) >= 0; None when h stays negative.
fn root_from(planes: &[(f64, f64, f64)], mut x: f64, limit: f64, direction: f64) -> Option<f64> {
    for _ in 0..64 {
        let (h, slope) = h_and_slope(planes, x);
        let tolerance = 1e-9 * (1.0 + x.abs());
        if h >= -tolerance {
            return Some(x.max(0.0));
        }
        // Moving in `direction` must raise h: the slope must point back towards the root.
        if slope * direction <= 0.0 {
            return None;
        }
        let next = x - h / slope;
        if (next - limit) * direction > tolerance {
            return None;
        }
        if (next - x).abs() <= 1e-15 * (1.0 + x.abs()) {
            return None;
        }
        x = next;
    }
    None
}

/// The same linear program solved at every vertex (pairwise intersections of a lower and an
/// upper bound on u, and the x-only bounds): the reference [`x_interval`] is tested against.
#[cfg(test)]
fn x_interval_by_vertices(l: &GridLimits, next: Option<(&GridLimits, f64, (f64, f64))>) -> Option<(f64, f64)> {
    let mut planes = Vec::with_capacity(4 * l.rows.len() + 6);
    half_planes(l, next, &mut planes);
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |x: f64| {
        if x.is_finite() && x >= -1e-12 && feasible(&planes, x) {
            let x = x.max(0.0);
            best = Some(best.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
        }
    };
    for (i, &(a1, b1, g1)) in planes.iter().enumerate() {
        if a1.abs() <= 1e-12 {
            if b1.abs() > 1e-12 {
                consider(g1 / b1);
            }
            continue;
        }
        for &(a2, b2, g2) in &planes[i + 1..] {
            if a2.abs() <= 1e-12 || (a1 > 0.0) == (a2 > 0.0) {
                continue;
            }
            // (g1 - b1 x) / a1 = (g2 - b2 x) / a2
            let den = b1 * a2 - b2 * a1;
            if den.abs() > 1e-15 {
                consider((g1 * a2 - g2 * a1) / den);
            }
        }
    }
    best
}

#[cfg(test)]
fn feasible(planes: &[(f64, f64, f64)], x: f64) -> bool {
    let (lo, hi) = u_range(planes, x);
    lo.is_finite() && hi.is_finite() && hi - lo >= -1e-9 * (1.0 + lo.abs().min(hi.abs()))
}

/// The admissible u at x (the limits at the grid point and x + step u in `next`).
fn u_interval(
    l: &GridLimits,
    l1: &GridLimits,
    x: f64,
    step: f64,
    next: (f64, f64),
    planes: &mut Vec<(f64, f64, f64)>,
) -> (f64, f64) {
    half_planes(l, Some((l1, step, next)), planes);
    // The x-only rows (x bounds) are not the forward pass's to enforce: x is given.
    planes.retain(|p| p.0.abs() > 1e-12);
    u_range(planes, x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn newton_solution_of_the_linear_program_equals_the_vertex_solution() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut r = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        let (mut both, mut neither) = (0, 0);
        for case in 0..3000 {
            let row = |r: &mut dyn FnMut() -> f64| {
                // Rows hold the origin; the next set may not be reachable from it.
                Row { a: 3.0 * r(), b: 3.0 * r(), lo: -0.2 - 2.0 * r().abs(), hi: 0.2 + 2.0 * r().abs() }
            };
            let l = GridLimits { rows: (0..4).map(|_| row(&mut r)).collect(), x_max: 1.0 + 5.0 * r().abs() };
            let l1 = GridLimits { rows: (0..4).map(|_| row(&mut r)).collect(), x_max: 1.0 + 5.0 * r().abs() };
            let k_lo = (2.0 * r()).max(0.0);
            let next = (&l1, 0.02 + 0.1 * r().abs(), (k_lo, k_lo + 3.0 * r().abs()));
            let fast = x_interval(&l, Some(next), &mut Vec::new());
            let slow = x_interval_by_vertices(&l, Some(next));
            match (fast, slow) {
                (Some(a), Some(b)) => {
                    both += 1;
                    assert!((a.0 - b.0).abs() < 1e-7 && (a.1 - b.1).abs() < 1e-7, "case {case}: {a:?} vs {b:?}");
                }
                (None, None) => neither += 1,
                _ => panic!("case {case}: {fast:?} vs {slow:?}"),
            }
        }
        assert!(both > 300 && neither > 300, "both {both}, neither {neither}");
    }
}

/// A trajectory sampled in time (`flashplan timing --trajectory-out`'s entries).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SampledTrajectory {
    /// The query's id.
    pub id: u64,
    /// Its duration (s).
    pub duration_s: f64,
    /// The sample times (s), uniform from 0 to the duration.
    pub t: Vec<f64>,
    /// Joint positions at each (rad).
    pub q: Vec<JointVector>,
    /// Joint velocities (rad/s).
    pub qd: Vec<JointVector>,
    /// Joint accelerations (rad/s^2).
    pub qdd: Vec<JointVector>,
}

impl SampledTrajectory {
    /// The trajectory of query `id` from its samples.
    pub fn new(id: u64, duration_s: f64, samples: &[TrajectorySample]) -> SampledTrajectory {
        SampledTrajectory {
            id,
            duration_s,
            t: samples.iter().map(|s| s.0).collect(),
            q: samples.iter().map(|s| s.1).collect(),
            qd: samples.iter().map(|s| s.2).collect(),
            qdd: samples.iter().map(|s| s.3).collect(),
        }
    }
}
