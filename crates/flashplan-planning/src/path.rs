//! Path tools: length, validity of the straight segments, the shortcut simplifier,
//! Ramer-Douglas-Peucker reduction in joint space, re-timing by normalized arc length, and the
//! EXECUTED curve of SPEC 5 with its dense validation. Anything that executes or validates a
//! trajectory uses these.
use flashplan_robot::{JointVector, DOF};
use flashplan_scene::collision::{LANES, SCREEN_COARSENESS};
use flashplan_scene::CollisionChecker;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use crate::context::PlanningContext;
use crate::space::{unit, StateSpace};

/// Sum of joint-space L2 segment lengths.
pub fn length(path: &[JointVector]) -> f64 {
    path.windows(2).map(|w| StateSpace::distance(&w[0], &w[1])).sum()
}

/// Every waypoint valid and every straight segment valid at the checker's resolution.
pub fn is_polyline_valid(checker: &CollisionChecker, path: &[JointVector]) -> bool {
    checker.is_polyline_valid(path)
}

/// Random shortcutting (OMPL's `reduceVertices` in spirit): pick two waypoints, connect them
/// straight when the motion is valid, drop what lay between. `attempts` tries; deterministic
/// for a given rng state. Never lengthens the path.
pub fn shortcut(
    ctx: &mut PlanningContext,
    path: &[JointVector],
    attempts: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<JointVector> {
    let mut p = path.to_vec();
    // Straight line first: the best shortcut there is.
    if p.len() > 2 && ctx.is_motion_valid(&p[0], &p[p.len() - 1]) {
        return vec![p[0], p[p.len() - 1]];
    }
    let mut failures = 0;
    for _ in 0..attempts {
        if p.len() <= 2 || failures > attempts / 4 + 5 {
            break;
        }
        let n = p.len();
        let i = (unit(rng) * n as f64) as usize % n;
        let j = (unit(rng) * n as f64) as usize % n;
        let (a, b) = (i.min(j), i.max(j));
        if b <= a + 1 {
            continue;
        }
        if ctx.is_motion_valid(&p[a], &p[b]) {
            p.drain(a + 1..b);
            failures = 0;
        } else {
            failures += 1;
        }
    }
    p
}

/// Greedy shortcutting (as VAMP simplifies): from each waypoint, straight to the farthest later
/// one whose motion `valid` accepts, after dropping the waypoints that continue a segment in
/// the same direction (a connect step's, which need no check). Where `valid` accepts no
/// shortcut the path's own next segment is kept, checked too: the second list holds the
/// indices of the kept segments `valid` refused (none for a path valid by the same test).
/// Deterministic; never lengthens the path (each new segment replaces the polyline between its
/// ends); at most n(n - 1)/2 checks for n waypoints, most of which a collision ends early.
pub fn reduce(
    path: &[JointVector],
    mut valid: impl FnMut(&JointVector, &JointVector) -> bool,
) -> (Vec<JointVector>, Vec<usize>) {
    let mut straight: Vec<JointVector> = Vec::with_capacity(path.len());
    for q in path {
        if let [.., a, b] = straight[..] {
            if same_direction(&a, &b, q) {
                straight.pop();
            }
        }
        straight.push(*q);
    }
    let (mut out, mut refused) = (Vec::with_capacity(straight.len()), Vec::new());
    let mut i = 0;
    while i + 1 < straight.len() {
        out.push(straight[i]);
        i = match (i + 1..straight.len()).rev().find(|&j| valid(&straight[i], &straight[j])) {
            Some(j) => j,
            None => {
                refused.push(out.len() - 1);
                i + 1
            }
        };
    }
    out.extend(straight.last());
    (out, refused)
}

/// Whether b -> c goes on from a -> b in the same direction (to rounding).
fn same_direction(a: &JointVector, b: &JointVector, c: &JointVector) -> bool {
    let (u, v): (JointVector, JointVector) =
        (std::array::from_fn(|i| b[i] - a[i]), std::array::from_fn(|i| c[i] - b[i]));
    let dot: f64 = (0..DOF).map(|i| u[i] * v[i]).sum();
    let (nu, nv) = (StateSpace::distance(a, b), StateSpace::distance(b, c));
    nu > 0.0 && nv > 0.0 && dot >= nu * nv * (1.0 - 1e-12)
}

/// Distance of `p` from the segment a-b in joint space (L2).
pub fn point_segment_distance(p: &JointVector, a: &JointVector, b: &JointVector) -> f64 {
    let ab: JointVector = std::array::from_fn(|i| b[i] - a[i]);
    let len2: f64 = ab.iter().map(|x| x * x).sum();
    let t =
        if len2 > 0.0 { ((0..DOF).map(|i| (p[i] - a[i]) * ab[i]).sum::<f64>() / len2).clamp(0.0, 1.0) } else { 0.0 };
    StateSpace::distance(p, &StateSpace::interpolate(a, b, t))
}

/// Ramer-Douglas-Peucker with a tolerance (rad, joint-space L2).
pub fn rdp(path: &[JointVector], tolerance: f64) -> Vec<JointVector> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut keep = vec![false; path.len()];
    keep[0] = true;
    keep[path.len() - 1] = true;
    let mut stack = vec![(0, path.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if let Some((k, d)) = farthest(path, a, b) {
            if d > tolerance {
                keep[k] = true;
                stack.push((a, k));
                stack.push((k, b));
            }
        }
    }
    path.iter().zip(keep).filter(|(_, k)| *k).map(|(q, _)| *q).collect()
}

/// RDP to a target point count: repeatedly keeps the point farthest from the current
/// simplification (the RDP order), until `count` points are kept or the path is exact.
pub fn rdp_to_count(path: &[JointVector], count: usize) -> Vec<JointVector> {
    if path.len() <= count.max(2) {
        return path.to_vec();
    }
    let mut kept = vec![0, path.len() - 1];
    while kept.len() < count {
        let best = kept.windows(2).filter_map(|w| farthest(path, w[0], w[1])).max_by(|x, y| x.1.total_cmp(&y.1));
        match best {
            Some((k, d)) if d > 0.0 => {
                let pos = kept.partition_point(|&i| i < k);
                kept.insert(pos, k);
            }
            _ => break,
        }
    }
    kept.iter().map(|&i| path[i]).collect()
}

/// The same polyline through exactly `count` points: every waypoint kept, and points inserted
/// evenly along the segments, each next one on the segment whose pieces are longest. The
/// geometry is unchanged, and the points sit at nearly even arc length, so a two-point path
/// becomes `count` points evenly spaced on the straight line. Paths with `count` or more
/// points, or with fewer than two, are returned as they are.
pub fn subdivide_to_count(path: &[JointVector], count: usize) -> Vec<JointVector> {
    if path.len() < 2 || path.len() >= count {
        return path.to_vec();
    }
    let lengths: Vec<f64> = path.windows(2).map(|w| StateSpace::distance(&w[0], &w[1])).collect();
    let mut pieces = vec![1usize; lengths.len()];
    for _ in path.len()..count {
        let longest = (0..lengths.len())
            .max_by(|&a, &b| (lengths[a] / pieces[a] as f64).total_cmp(&(lengths[b] / pieces[b] as f64)))
            .expect("at least one segment");
        pieces[longest] += 1;
    }
    let mut out = Vec::with_capacity(count);
    for (k, w) in path.windows(2).enumerate() {
        for j in 0..pieces[k] {
            let t = j as f64 / pieces[k] as f64;
            out.push(StateSpace::interpolate(&w[0], &w[1], t));
        }
    }
    out.push(path[path.len() - 1]);
    out
}

fn farthest(path: &[JointVector], a: usize, b: usize) -> Option<(usize, f64)> {
    (a + 1..b).map(|k| (k, point_segment_distance(&path[k], &path[a], &path[b]))).max_by(|x, y| x.1.total_cmp(&y.1))
}

/// Normalized cumulative arc length of each waypoint: s_0 = 0, s_last = 1 (a path of identical
/// points gets evenly spaced s).
pub fn arc_length_times(path: &[JointVector]) -> Vec<f64> {
    let n = path.len();
    if n == 0 {
        return Vec::new();
    }
    if n == 1 {
        return vec![0.0];
    }
    let mut s = vec![0.0; n];
    for i in 1..n {
        s[i] = s[i - 1] + StateSpace::distance(&path[i - 1], &path[i]);
    }
    let total = s[n - 1];
    if total <= 0.0 {
        return (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    }
    s.iter_mut().for_each(|v| *v /= total);
    s[n - 1] = 1.0;
    s
}

/// How the executed curve passes through its knots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveKind {
    /// Per-joint clamped cubic spline through (s_i, q_i) with q'(0) = q'(1) = 0: C2, smooth,
    /// may bulge between knots (so it is validated densely, limits included).
    Spline,
    /// Rest-to-rest polyline: each straight segment with a quintic time law (zero velocity and
    /// acceleration at every knot): C2 and exactly on the straight segments.
    Polyline,
}

impl CurveKind {
    /// The names, in the order of the variants.
    pub const NAMES: [&'static str; 2] = ["spline", "polyline"];

    /// The name files and the command line use (`spline`, `polyline`).
    pub fn name(self) -> &'static str {
        match self {
            CurveKind::Spline => Self::NAMES[0],
            CurveKind::Polyline => Self::NAMES[1],
        }
    }

    /// The kind of a [`Self::name`], with an error naming the valid ones.
    pub fn parse(name: &str) -> Result<CurveKind, CurveError> {
        match name {
            "spline" => Ok(CurveKind::Spline),
            "polyline" => Ok(CurveKind::Polyline),
            other => Err(CurveError::UnknownKind(other.to_string())),
        }
    }
}

/// Why an executed curve cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CurveError {
    #[error("need as many times as points (got {times} and {points})")]
    /// Times and points differ in number (or there are none).
    Lengths {
        /// Times given.
        times: usize,
        /// Points given.
        points: usize,
    },
    #[error("times and points must be finite")]
    /// A time or a point is NaN or infinite.
    NonFinite,
    #[error("times must be non-decreasing")]
    /// A time is smaller than the one before it.
    Decreasing,
    #[error("points {0} and {1} share a time but differ")]
    /// Two points share a time but differ.
    SharedTime(usize, usize),
    #[error("unknown curve `{0}` (spline or polyline)")]
    /// No curve kind has this name.
    UnknownKind(String),
}

/// 0..n in coarse-to-fine order: the ends, then the middle, then the quarter points, ...
pub fn bisection_order(n: usize) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    let mut order = vec![0];
    if n > 1 {
        order.push(n - 1);
    }
    let mut seen = vec![false; n];
    seen[0] = true;
    seen[n - 1] = true;
    let mut step = (n - 1).next_power_of_two();
    while step > 1 {
        let half = step / 2;
        let mut k = half;
        while k < n - 1 {
            if !seen[k] {
                seen[k] = true;
                order.push(k);
            }
            k += step;
        }
        step = half;
    }
    order
}

/// Smallest gap in s between two knots of a predicted trajectory's executed curve.
pub const MIN_KNOT_GAP: f64 = 1e-3;

/// Interior points of a predicted trajectory this close (max-norm, rad) to its last point are
/// taken as the network's padding (see [`ExecutedCurve::from_predicted`]).
pub const PADDING_TOLERANCE: f64 = 0.05;

/// Interior points predicted this close to s = 1 are padding too: in the labels only padding
/// sits there (a real last via point is at least this far from the end unless the last
/// segment is under 5 % of the path), and kept, such a knot makes a final segment of
/// almost no time and a huge speed (a T* of 37 s measured on a catch with the shipped model).
pub const PADDING_TIME: f64 = 0.05;

/// The executed curve q(s), s in [0, 1] (SPEC 5: t = s T, qdot = q'/T, qddot = q''/T^2).
#[derive(Debug, Clone)]
pub struct ExecutedCurve {
    /// Spline or polyline.
    pub kind: CurveKind,
    /// The knots' times, 0 to 1, increasing.
    pub s: Vec<f64>,
    /// The knots.
    pub q: Vec<JointVector>,
    /// Spline second derivatives at the knots (Spline only).
    m: Vec<JointVector>,
}

impl ExecutedCurve {
    /// Builds the curve through (s_i, q_i). Knots with equal s (padding) are merged; s must be
    /// non-decreasing from 0 to 1 and finite.
    pub fn new(kind: CurveKind, s: &[f64], q: &[JointVector]) -> Result<ExecutedCurve, CurveError> {
        if s.len() != q.len() || s.is_empty() {
            return Err(CurveError::Lengths { times: s.len(), points: q.len() });
        }
        if s.iter().any(|v| !v.is_finite()) || q.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CurveError::NonFinite);
        }
        if s.windows(2).any(|w| w[1] < w[0]) {
            return Err(CurveError::Decreasing);
        }
        let (mut ks, mut kq) = (vec![s[0]], vec![q[0]]);
        for i in 1..s.len() {
            if s[i] - ks[ks.len() - 1] > 1e-12 {
                ks.push(s[i]);
                kq.push(q[i]);
            } else if StateSpace::distance(&q[i], &kq[kq.len() - 1]) > 1e-9 {
                return Err(CurveError::SharedTime(i - 1, i));
            }
        }
        if ks.len() == 1 {
            // A single configuration: the curve stays there.
            ks = vec![0.0, 1.0];
            kq = vec![kq[0], kq[0]];
        }
        let m = match kind {
            CurveKind::Spline => clamped_spline_moments(&ks, &kq, &[0.0; DOF]),
            CurveKind::Polyline => Vec::new(),
        };
        Ok(ExecutedCurve { kind, s: ks, q: kq, m })
    }

    /// Curve through a learned planner's (s_i, q_i). The network pads short paths by repeating
    /// q_goal at s = 1 (SPEC 4), and predicts that padding only approximately: interior points
    /// within [`PADDING_TOLERANCE`] (max-norm, rad) of the last point, or within
    /// [`PADDING_TIME`] of its time, are padding and dropped; knots closer than
    /// [`MIN_KNOT_GAP`] in s to the previous kept knot are merged (the earlier kept), so
    /// near-equal predictions never make a spike or an error.
    pub fn from_predicted(kind: CurveKind, s: &[f64], q: &[JointVector]) -> Result<ExecutedCurve, CurveError> {
        if s.len() != q.len() || s.is_empty() {
            return Err(CurveError::Lengths { times: s.len(), points: q.len() });
        }
        let n = s.len();
        let last = q[n - 1];
        let near_last = |p: &JointVector| p.iter().zip(&last).all(|(a, b)| (a - b).abs() < PADDING_TOLERANCE);
        let (mut ks, mut kq) = (vec![s[0]], vec![q[0]]);
        for i in 1..n - 1 {
            let padding = near_last(&q[i]) || s[n - 1] - s[i] < PADDING_TIME;
            if padding || s[i] - ks[ks.len() - 1] < MIN_KNOT_GAP {
                continue;
            }
            ks.push(s[i]);
            kq.push(q[i]);
        }
        ks.push(s[n - 1].max(ks[ks.len() - 1] + MIN_KNOT_GAP));
        kq.push(last);
        Self::new(kind, &ks, &kq)
    }

    /// The spline through `path` (re-timed by arc length) that leaves `path[0]` with the joint
    /// velocity `qd` and ends at rest: q'(0) = qd / sd0, returned with sd0 = |qd| / L (L the
    /// path's length), so a time law starting at s' = sd0 continues a motion that is at
    /// `path[0]` with velocity `qd` (a re-plan from a moving arm). `qd = 0` gives
    /// [`Self::through`]'s spline and sd0 = 0.
    pub fn through_with_start_velocity(
        path: &[JointVector],
        qd: &JointVector,
    ) -> Result<(ExecutedCurve, f64), CurveError> {
        let mut curve = Self::through(CurveKind::Spline, path)?;
        if qd.iter().any(|v| !v.is_finite()) {
            return Err(CurveError::NonFinite);
        }
        let speed = qd.iter().map(|v| v * v).sum::<f64>().sqrt();
        let total = length(path);
        if speed == 0.0 || total == 0.0 {
            return Ok((curve, 0.0));
        }
        let sd0 = speed / total;
        let d0: JointVector = std::array::from_fn(|j| qd[j] / sd0);
        curve.m = clamped_spline_moments(&curve.s, &curve.q, &d0);
        Ok((curve, sd0))
    }

    /// Curve through `path` re-timed by arc length.
    pub fn through(kind: CurveKind, path: &[JointVector]) -> Result<ExecutedCurve, CurveError> {
        Self::new(kind, &arc_length_times(path), path)
    }

    fn segment(&self, s: f64) -> usize {
        let n = self.s.len();
        self.s.partition_point(|&x| x <= s).clamp(1, n - 1) - 1
    }

    /// q(s), q'(s), q''(s).
    pub fn evaluate(&self, s: f64) -> (JointVector, JointVector, JointVector) {
        let s = s.clamp(0.0, 1.0);
        self.evaluate_in(self.segment(s), s)
    }

    /// The formulas of segment `i` (knots i, i+1) at `s`.
    fn evaluate_in(&self, i: usize, s: f64) -> (JointVector, JointVector, JointVector) {
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let h = s1 - s0;
        let (a, b) = (&self.q[i], &self.q[i + 1]);
        match self.kind {
            CurveKind::Polyline => {
                let u = (s - s0) / h;
                let (_, dp, ddp) = quintic(u);
                (
                    std::array::from_fn(|j| self.joint_in(i, j, s)),
                    std::array::from_fn(|j| (b[j] - a[j]) * dp / h),
                    std::array::from_fn(|j| (b[j] - a[j]) * ddp / (h * h)),
                )
            }
            CurveKind::Spline => {
                let (ma, mb) = (&self.m[i], &self.m[i + 1]);
                let (t0, t1) = (s1 - s, s - s0);
                let q = std::array::from_fn(|j| self.joint_in(i, j, s));
                let dq = std::array::from_fn(|j| {
                    -ma[j] * t0 * t0 / (2.0 * h) + mb[j] * t1 * t1 / (2.0 * h) - (a[j] / h - ma[j] * h / 6.0)
                        + (b[j] / h - mb[j] * h / 6.0)
                });
                let ddq = std::array::from_fn(|j| (ma[j] * t0 + mb[j] * t1) / h);
                (q, dq, ddq)
            }
        }
    }

    /// q(s) (without the derivatives: the checks' hot path).
    pub fn position(&self, s: f64) -> JointVector {
        let s = s.clamp(0.0, 1.0);
        let i = self.segment(s);
        std::array::from_fn(|j| self.joint_in(i, j, s))
    }

    /// q_j(s) by segment `i`'s formula.
    #[inline(always)]
    fn joint_in(&self, i: usize, j: usize, s: f64) -> f64 {
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let h = s1 - s0;
        let (a, b) = (self.q[i][j], self.q[i + 1][j]);
        match self.kind {
            CurveKind::Polyline => a + (b - a) * quintic_position((s - s0) / h),
            CurveKind::Spline => {
                let (ma, mb) = (self.m[i][j], self.m[i + 1][j]);
                let (t0, t1) = (s1 - s, s - s0);
                (ma * t0 * t0 * t0 + mb * t1 * t1 * t1) / (6.0 * h)
                    + (a / h - ma * h / 6.0) * t0
                    + (b / h - mb * h / 6.0) * t1
            }
        }
    }

    /// Sample parameters such that consecutive configurations differ by at most `resolution`
    /// (max-norm): per segment, the exact maximum of |q'| bounds the step.
    pub fn dense_samples(&self, resolution: f64) -> Vec<f64> {
        let mut out = vec![0.0];
        for i in 0..self.s.len() - 1 {
            let (s0, s1) = (self.s[i], self.s[i + 1]);
            let bound = self.max_speed(i) * (s1 - s0);
            let n = ((bound / resolution).ceil() as usize).max(1);
            for k in 1..=n {
                out.push(s0 + (s1 - s0) * k as f64 / n as f64);
            }
        }
        out
    }

    /// max over the segment of max_j |q_j'(s)|.
    fn max_speed(&self, i: usize) -> f64 {
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let h = s1 - s0;
        match self.kind {
            // Quintic law: peak speed 15/8 of the mean.
            CurveKind::Polyline => {
                (0..DOF).map(|j| (self.q[i + 1][j] - self.q[i][j]).abs() / h * 1.875).fold(0.0, f64::max)
            }
            CurveKind::Spline => {
                // q' is quadratic in s on the segment: check ends and the stationary point.
                let mut cands = vec![s0, s1];
                for j in 0..DOF {
                    let (ma, mb) = (self.m[i][j], self.m[i + 1][j]);
                    if (mb - ma).abs() > 1e-15 {
                        // q'' = (ma (s1 - s) + mb (s - s0)) / h = 0.
                        let s = (ma * s1 - mb * s0) / (ma - mb);
                        if s > s0 && s < s1 {
                            cands.push(s);
                        }
                    }
                }
                let mut best: f64 = 0.0;
                for s in cands {
                    let (_, dq, _) = self.evaluate_in(i, s);
                    best = best.max(dq.iter().map(|v| v.abs()).fold(0.0, f64::max));
                }
                best
            }
        }
    }

    /// Dense validation: every sample valid (limits, collisions) at the checker's resolution.
    /// Limits are checked first (cheap), then collisions coarse-to-fine (bisection order over
    /// all samples, [`LANES`] configurations per batch): an obstacle the curve passes through
    /// covers several consecutive samples, so a colliding curve is usually rejected after a
    /// few batches, while a valid one costs the same as in order.
    ///
    /// A polyline runs exactly on its straight segments (any time law), so it is valid when
    /// its knots are and every segment passes the motion check at the resolution: the same
    /// check the planners make, on fewer samples than the time law's dense sampling.
    pub fn is_valid(&self, checker: &CollisionChecker) -> bool {
        if self.kind == CurveKind::Polyline {
            return checker.is_polyline_valid(&self.q);
        }
        if checker.certified_motions() {
            // The checker certifies motions: the curve is valid when certified.
            return self.is_certified(checker);
        }
        let qs: Vec<JointVector> =
            self.dense_samples(checker.resolution()).into_iter().map(|s| self.position(s)).collect();
        let robot = checker.robot();
        if !qs.iter().all(|q| q.iter().all(|v| v.is_finite()) && robot.within_limits(q)) {
            return false;
        }
        let order = bisection_order(qs.len());
        order.chunks(LANES).all(|chunk| {
            let batch: [JointVector; LANES] = std::array::from_fn(|l| qs[chunk[l.min(chunk.len() - 1)]]);
            !checker.any_collision(&batch)
        })
    }

    /// Dense validation split by cause: (collision-free, within joint limits). A sample outside
    /// the limits is still checked for collisions at the configuration it reaches.
    pub fn verdict(&self, checker: &CollisionChecker) -> (bool, bool) {
        let robot = checker.robot();
        if self.kind == CurveKind::Polyline && self.q.iter().all(|q| robot.within_limits(q)) {
            // On the segments, inside the (convex) limit box: as in `is_valid`.
            return (self.is_valid(checker), true);
        }
        let mut poses = flashplan_robot::kinematics::FramePoses::default();
        let (mut free, mut within) = (true, true);
        for s in self.dense_samples(checker.resolution()) {
            let q = self.position(s);
            within &= robot.within_limits(&q);
            if free {
                robot.forward_kinematics(&q, &mut poses);
                free = checker.is_collision_free(&poses);
            }
            if !free && !within {
                break;
            }
        }
        (free, within)
    }

    /// The first invalid sample parameter, if any.
    pub fn first_invalid(&self, checker: &CollisionChecker) -> Option<f64> {
        self.dense_samples(checker.resolution()).into_iter().find(|&s| !checker.is_valid(&self.position(s)))
    }

    /// Certified validation: the whole curve collision-free and within the joint limits in
    /// continuous time, not only at samples (`flashplan_scene::collision::certified`). A
    /// polyline's segments are straight, so each is a certified motion; a spline's limits are
    /// checked at each segment's exact extrema, and its collisions certified with each joint's
    /// exact total variation over each interval.
    pub fn is_certified(&self, checker: &CollisionChecker) -> bool {
        self.certify(checker).is_some()
    }

    /// [`Self::is_certified`]'s configurations evaluated (None when not certified).
    pub fn certify(&self, checker: &CollisionChecker) -> Option<usize> {
        self.certify_until(checker, None)
    }

    /// [`Self::certify`] that gives up (None: not certified) once `until` has passed.
    pub fn certify_until(&self, checker: &CollisionChecker, until: Option<std::time::Instant>) -> Option<usize> {
        if self.q.len() == 1 {
            return checker.is_valid(&self.q[0]).then_some(1);
        }
        match self.kind {
            CurveKind::Polyline => checker.certify_polyline_until(&self.q, until),
            CurveKind::Spline => {
                // A coarse sampled pass first: it rejects most colliding curves in a few
                // batches, and cannot change the verdict (it only finds real collisions).
                let coarse = self.dense_samples(checker.resolution() * SCREEN_COARSENESS as f64);
                let qs: Vec<JointVector> = coarse.into_iter().map(|s| self.position(s)).collect();
                (self.within_limits_exactly(checker.robot()) && checker.all_valid(&qs))
                    .then(|| checker.certify_until(self, until))?
            }
        }
    }

    /// Every joint within its limits at every s: the knots and each segment's stationary
    /// points (q' is quadratic on a segment; its roots are the extrema).
    fn within_limits_exactly(&self, robot: &flashplan_robot::RobotModel) -> bool {
        let inside = |q: &JointVector| q.iter().all(|v| v.is_finite()) && robot.within_limits(q);
        if !self.q.iter().all(inside) {
            return false;
        }
        for i in 0..self.s.len() - 1 {
            let (s0, s1) = (self.s[i], self.s[i + 1]);
            let h = s1 - s0;
            for j in 0..DOF {
                let (ma, mb, a, b) = (self.m[i][j], self.m[i + 1][j], self.q[i][j], self.q[i + 1][j]);
                // q'(s0 + t) = A t^2 + B t + C.
                let (qa, qb, qc) = ((mb - ma) / (2.0 * h), ma, -ma * h / 2.0 + (b - a) / h - (mb - ma) * h / 6.0);
                let roots: [Option<f64>; 2] = if qa.abs() < 1e-300 {
                    [(qb != 0.0).then(|| -qc / qb), None]
                } else {
                    let disc = qb * qb - 4.0 * qa * qc;
                    if disc < 0.0 {
                        [None, None]
                    } else {
                        [Some((-qb - disc.sqrt()) / (2.0 * qa)), Some((-qb + disc.sqrt()) / (2.0 * qa))]
                    }
                };
                for t in roots.into_iter().flatten().filter(|t| *t > 0.0 && *t < h) {
                    let v = self.evaluate_in(i, s0 + t).0[j];
                    if !(v >= robot.joints[j].lower && v <= robot.joints[j].upper) {
                        return false;
                    }
                }
            }
        }
        true
    }
}

/// The executed curve as a path to certify: q(s), and each joint's exact total variation over
/// [s0, s1], segment by segment.
impl flashplan_scene::CertifiedPath for ExecutedCurve {
    fn at(&self, s: f64) -> JointVector {
        self.position(s)
    }

    fn variation(&self, s0: f64, s1: f64) -> JointVector {
        let mut total = [0.0; DOF];
        let mut i = self.segment(s0);
        let mut u0 = s0;
        loop {
            let u1 = s1.min(self.s[i + 1]);
            let piece = self.piece_variation(i, u0, u1);
            for j in 0..DOF {
                total[j] += piece[j];
            }
            if u1 >= s1 || i + 2 >= self.s.len() {
                break;
            }
            i += 1;
            u0 = u1;
        }
        // Rounding in the differences above (relative 1e-16) must not shrink a bound.
        total.map(|v| v * (1.0 + 1e-12) + 1e-15)
    }
}

impl ExecutedCurve {
    /// Per joint, the exact total variation of q_j over [u0, u1] within segment i: the sum of
    /// |Δq| between the ends and the stationary points inside (a spline's q_j' is quadratic
    /// on a segment, so at most two; a polyline's quintic law is monotone). Tighter than peak
    /// speed times length, which overestimates a rest-to-rest piece by up to 1.875x.
    fn piece_variation(&self, i: usize, u0: f64, u1: f64) -> JointVector {
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let h = s1 - s0;
        let (a, b) = (&self.q[i], &self.q[i + 1]);
        if self.kind == CurveKind::Polyline {
            let dp = (quintic_position((u1 - s0) / h) - quintic_position((u0 - s0) / h)).abs();
            return std::array::from_fn(|j| (b[j] - a[j]).abs() * dp);
        }
        let (ma, mb) = (&self.m[i], &self.m[i + 1]);
        let inv_h = 1.0 / h;
        let (t0, t1) = (u0 - s0, u1 - s0);
        const SIXTH: f64 = 1.0 / 6.0;
        std::array::from_fn(|j| {
            // q(s0 + t) = a + c1 t + c2 t^2 + c3 t^3 (the segment's formula expanded).
            let (c1, c2, c3) = (
                (b[j] - a[j]) * inv_h - h * (2.0 * ma[j] + mb[j]) * SIXTH,
                0.5 * ma[j],
                (mb[j] - ma[j]) * inv_h * SIXTH,
            );
            let q = |t: f64| t * (c1 + t * (c2 + t * c3));
            // q'(t) = qa t^2 + qb t + c1, q''(t) = 2 qa t + qb.
            let (qa, qb) = (3.0 * c3, 2.0 * c2);
            let dq = |t: f64| c1 + t * (qb + t * qa);
            let ddq = |t: f64| qb + 2.0 * qa * t;
            // Monotone on [t0, t1] (the common case on short intervals) when q' has one sign at
            // both ends and its vertex, where q'' changes sign, is not inside.
            if dq(t0) * dq(t1) > 0.0 && ddq(t0) * ddq(t1) > 0.0 {
                return (q(t1) - q(t0)).abs();
            }
            // Otherwise the roots of q' (in the cancellation-free form) clamped into [t0, t1]
            // are the breakpoints: a spurious one (no real root: the vertex; one outside: an
            // end) leaves the sum exact, as |Δq| adds up within a monotone stretch.
            let disc = (qb * qb - 4.0 * qa * c1).max(0.0);
            let k = -0.5 * (qb + disc.sqrt().copysign(qb));
            // (NaN, from a zero k or qa, becomes t1.)
            let clamp = |x: f64| x.min(t1).max(t0);
            let (x, y) = (clamp(k / qa), clamp(c1 / k));
            let (lo, hi) = (x.min(y), x.max(y));
            let (q0, ql, qh, q1) = (q(t0), q(lo), q(hi), q(t1));
            (ql - q0).abs() + (qh - ql).abs() + (q1 - qh).abs()
        })
    }
}

/// The curve a valid polyline path will be executed on: the spline when its dense validation
/// passes, else the rest-to-rest polyline, which stays on the (already valid) segments.
pub fn certify_executed_curve(checker: &CollisionChecker, path: &[JointVector]) -> CurveKind {
    match ExecutedCurve::through(CurveKind::Spline, path) {
        Ok(c) if c.is_valid(checker) => CurveKind::Spline,
        _ => CurveKind::Polyline,
    }
}

/// Quintic rest-to-rest law p(u) = 10u^3 - 15u^4 + 6u^5 with its derivatives.
fn quintic(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    (quintic_position(u), 30.0 * u2 * (1.0 - 2.0 * u + u2), 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2))
}

/// [`quintic`]'s p(u) alone.
fn quintic_position(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// Second derivatives of the clamped cubic spline (zero end slopes), per joint, by the
/// tridiagonal (Thomas) algorithm.
fn clamped_spline_moments(s: &[f64], q: &[JointVector], start_derivative: &JointVector) -> Vec<JointVector> {
    let n = s.len();
    let h: Vec<f64> = (0..n - 1).map(|i| s[i + 1] - s[i]).collect();
    let mut m = vec![[0.0; DOF]; n];
    for j in 0..DOF {
        // Rows: 2h0 m0 + h0 m1 = 6((q1-q0)/h0 - q'(0)); h_{i-1} m_{i-1} + 2(h_{i-1}+h_i) m_i + h_i m_{i+1}
        // = 6(slope_i - slope_{i-1}); h_{n-2} m_{n-2} + 2h_{n-2} m_{n-1} = 6(0 - slope_{n-2}).
        let slope: Vec<f64> = (0..n - 1).map(|i| (q[i + 1][j] - q[i][j]) / h[i]).collect();
        let mut diag = vec![0.0; n];
        let mut upper = vec![0.0; n];
        let mut lower = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        diag[0] = 2.0 * h[0];
        upper[0] = h[0];
        rhs[0] = 6.0 * (slope[0] - start_derivative[j]);
        for i in 1..n - 1 {
            lower[i] = h[i - 1];
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            upper[i] = h[i];
            rhs[i] = 6.0 * (slope[i] - slope[i - 1]);
        }
        lower[n - 1] = h[n - 2];
        diag[n - 1] = 2.0 * h[n - 2];
        rhs[n - 1] = -6.0 * slope[n - 2];
        for i in 1..n {
            let w = lower[i] / diag[i - 1];
            diag[i] -= w * upper[i - 1];
            rhs[i] -= w * rhs[i - 1];
        }
        m[n - 1][j] = rhs[n - 1] / diag[n - 1];
        for i in (0..n - 1).rev() {
            m[i][j] = (rhs[i] - upper[i] * m[i + 1][j]) / diag[i];
        }
    }
    m
}
