//! Motion checks: straight segments, extensions and polylines sampled at the checker's
//! resolution, in batches of [`LANES`](super::LANES) configurations, bisection order.
use super::*;

/// How much coarser than the resolution the screen before a certification samples (a motion
/// or curve it finds colliding is rejected without certifying).
pub const SCREEN_COARSENESS: usize = 16;

impl CollisionChecker {
    /// Number of segments a straight motion is split into at this checker's resolution.
    pub fn motion_segments(&self, qa: &JointVector, qb: &JointVector) -> usize {
        let max = qa.iter().zip(qb).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        ((max / self.resolution).ceil() as usize).max(1)
    }

    /// True iff every configuration on the straight joint-space segment qa -> qb is valid,
    /// checked at the resolution (max-norm). Endpoints first, then the interior in bisection
    /// order, so a colliding motion is usually rejected after few samples.
    pub fn is_motion_valid(&self, qa: &JointVector, qb: &JointVector) -> bool {
        // Both ends in the first batch (the verdict of checking them one by one first).
        self.admissible(qa) && self.admissible(qb) && self.interior_valid_after(qa, qb, &[*qb, *qa])
    }

    /// Like [`Self::is_motion_valid`] for a segment whose endpoints are known to be valid.
    /// Interior samples are visited in bisection order and checked [`LANES`] at a time.
    /// A motion and its reverse sample bit-identical configurations (from the lexicographically
    /// smaller end), so a path of tree edges keeps their verdicts whichever way it walks them.
    pub fn is_interior_valid(&self, qa: &JointVector, qb: &JointVector) -> bool {
        self.interior_valid_after(qa, qb, &[])
    }

    /// `is_valid(to) && is_interior_valid(from, to)` for a tree extension from the valid
    /// `from`, the same verdict with `to` checked in the motion's first batch instead of by
    /// itself: the scalar check of each new state was a quarter of RRT-Connect's time on hard
    /// queries, and an extension needs the batches anyway (VAMP checks the end of an extension
    /// among its motion's samples too).
    pub fn is_extension_valid(&self, from: &JointVector, to: &JointVector) -> bool {
        self.admissible(to) && self.interior_valid_after(from, to, &[*to])
    }

    /// [`Self::is_interior_valid`], with the configurations `first` (finite and within the
    /// limits, so valid iff collision-free; fewer than [`LANES`]) leading the first batch.
    pub(super) fn interior_valid_after(&self, qa: &JointVector, qb: &JointVector, first: &[JointVector]) -> bool {
        debug_assert!(first.len() < LANES, "the leading configurations fill less than one batch");
        if self.certified_motions {
            return self.is_motion_certified(qa, qb);
        }
        self.sampled_interior_valid(qa, qb, first, self.motion_segments(qa, qb))
    }

    /// True unless a sampling of qa -> qb at [`SCREEN_COARSENESS`] times the resolution finds
    /// a collision: a few batches that reject most colliding motions before a certification
    /// (whose verdict they cannot change: they only find real collisions).
    pub(super) fn screen_motion(&self, qa: &JointVector, qb: &JointVector) -> bool {
        let n = self.motion_segments(qa, qb).div_ceil(SCREEN_COARSENESS);
        self.sampled_interior_valid(qa, qb, &[*qb, *qa], n)
    }

    /// The interior of qa -> qb split into `n` segments, sampled in bisection order after
    /// `first`.
    fn sampled_interior_valid(&self, qa: &JointVector, qb: &JointVector, first: &[JointVector], n: usize) -> bool {
        let (qa, qb) = if qb < qa { (qb, qa) } else { (qa, qb) };
        let delta: JointVector = std::array::from_fn(|i| qb[i] - qa[i]);
        let mut batch = [*first.first().unwrap_or(qa); LANES];
        batch[..first.len()].copy_from_slice(first);
        let mut filled = first.len();
        let mut step = n.next_power_of_two();
        while step > 1 {
            let half = step / 2;
            let mut k = half;
            while k < n {
                let t = k as f64 / n as f64;
                batch[filled] = std::array::from_fn(|i| qa[i] + delta[i] * t);
                filled += 1;
                if filled == LANES {
                    if self.any_collision(&batch) {
                        return false;
                    }
                    filled = 0;
                }
                k += step;
            }
            step = half;
        }
        // Pad a partial batch with its first member (already a sample of this motion).
        for l in filled..LANES {
            batch[l] = batch[0];
        }
        filled == 0 || !self.any_collision(&batch)
    }

    /// True iff the polyline through `points` is valid: every point and every segment sample
    /// of [`Self::is_interior_valid`] (the same configurations, so the same verdict), visited
    /// in an order that finds a collision early and fills every batch: the points first, then
    /// the segments' bisection levels round by round across all segments (every midpoint, then
    /// every quarter point, ...), [`LANES`] configurations per check. Allocates nothing.
    pub fn is_polyline_valid(&self, points: &[JointVector]) -> bool {
        if points.is_empty() || !points.iter().all(|q| self.admissible(q)) {
            return false;
        }
        if self.certified_motions {
            return self.is_polyline_certified(points);
        }
        let mut batch = [points[0]; LANES];
        let mut filled = 0;
        let mut push = |q: JointVector, batch: &mut [JointVector; LANES]| -> bool {
            batch[filled] = q;
            filled += 1;
            if filled == LANES {
                filled = 0;
                return self.any_collision(batch);
            }
            false
        };
        for q in points {
            if push(*q, &mut batch) {
                return false;
            }
        }
        let rounds = points
            .windows(2)
            .map(|w| self.motion_segments(&w[0], &w[1]).next_power_of_two().trailing_zeros())
            .max()
            .unwrap_or(0);
        for round in 0..rounds {
            for w in points.windows(2) {
                // As in `is_interior_valid`: samples from the lexicographically smaller end.
                let (qa, qb) = if w[1] < w[0] { (&w[1], &w[0]) } else { (&w[0], &w[1]) };
                let n = self.motion_segments(qa, qb);
                let step = n.next_power_of_two() >> round;
                if step <= 1 {
                    continue;
                }
                let delta: JointVector = std::array::from_fn(|i| qb[i] - qa[i]);
                let mut k = step / 2;
                while k < n {
                    let t = k as f64 / n as f64;
                    if push(std::array::from_fn(|i| qa[i] + delta[i] * t), &mut batch) {
                        return false;
                    }
                    k += step;
                }
            }
        }
        // Pad a partial batch with its first member (already checked or about to be).
        let first = batch[0];
        for slot in batch.iter_mut().skip(filled) {
            *slot = first;
        }
        filled == 0 || !self.any_collision(&batch)
    }

    /// True iff every configuration is valid (limits and collisions), checked [`LANES`] at a time.
    pub fn all_valid(&self, qs: &[JointVector]) -> bool {
        if !qs.iter().all(|q| self.admissible(q)) {
            return false;
        }
        qs.chunks(LANES).all(|chunk| {
            let batch: [JointVector; LANES] = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)]);
            !self.any_collision(&batch)
        })
    }

    /// The straight-line check of VAMP's RRT-Connect (the reference verdicts and
    /// MotionBenchMaker's `straight_line_valid`): the states t = j / (8n), j = 1..8n, with
    /// n = ceil(32 d / 8) for the segment's joint-space length d; coarser than
    /// [`Self::is_motion_valid`]'s 0.02 rad steps, so a contact between its states is missed.
    pub fn is_motion_valid_at_vamp_resolution(&self, a: &JointVector, b: &JointVector) -> bool {
        let d = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
        let n = 8 * ((32.0 * d / 8.0).ceil() as usize).max(1);
        (1..=n).all(|k| {
            let t = k as f64 / n as f64;
            self.is_valid(&std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t))
        })
    }
}
