//! The detour library: a fixed set of detours around the straight line q_init -> q_goal that
//! the detour head scores, query by query, as "a valid plan here" (multi-label).
//!
//! Why: where the straight line is blocked, the q head regresses a detour from random expert
//! examples (left of a box in one sample, right in a similar one) and executes a valid one for
//! under a third of those queries. A library of the expert's typical detours (k-means centres
//! of the training labels' offsets from the straight line) holds a valid plan for most of them
//! (64 rows: 82 % of the blocked test queries, ~9 rows valid each, docs/NETWORK.md), and
//! telling which rows clear a scene is a classification the network can learn from dense
//! labels: every row's verdict on every training query.
//!
//! A row holds the offsets, normalized by the joint limits, at the N - 2 interior points of the
//! line at fractions i / (N - 1) — the q head's own baseline — so a row is a path for any query.
use flashplan_dataset::encoding::{denormalize, normalize, JointScale};
use flashplan_dataset::N_POINTS;
use flashplan_planning::path::ExecutedCurve;
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::{CollisionChecker, LANES};

use crate::planner::{even_times, CANDIDATE_CURVE};

/// Values in one library row: (N - 2) interior points x 7 joints.
pub const ROW_LEN: usize = (N_POINTS - 2) * DOF;

/// The normalized line point at fraction `f`.
pub fn line_point(init: &[f32; DOF], goal: &[f32; DOF], f: f32) -> [f32; DOF] {
    std::array::from_fn(|j| init[j] + (goal[j] - init[j]) * f)
}

/// How far along the path point `i` of N is (i / (N - 1)).
pub fn fraction(i: usize) -> f32 {
    i as f32 / (N_POINTS - 1) as f32
}

/// The N path points of library row `row` for a query (q_init and q_goal exact).
pub fn path(robot: &RobotModel, q_init: &JointVector, q_goal: &JointVector, row: &[f32]) -> Vec<JointVector> {
    let (init, goal) = (normalize(robot, q_init), normalize(robot, q_goal));
    let mut points = Vec::with_capacity(N_POINTS);
    points.push(*q_init);
    for i in 1..N_POINTS - 1 {
        let line = line_point(&init, &goal, fraction(i));
        let x: [f32; DOF] = std::array::from_fn(|j| line[j] + row[(i - 1) * DOF + j]);
        points.push(denormalize(robot, &x));
    }
    points.push(*q_goal);
    points
}

/// Whether row `row` is a valid plan for the query: its rest-to-rest polyline
/// ([`CANDIDATE_CURVE`], what the shipped model's row labels were computed on) densely
/// collision-free and within the joint limits.
pub fn is_valid(
    robot: &RobotModel,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    row: &[f32],
) -> bool {
    let q = path(robot, q_init, q_goal, row);
    ExecutedCurve::from_predicted(CANDIDATE_CURVE, &even_times(q.len()), &q).is_ok_and(|c| c.is_valid(checker))
}

/// The path points the shipped model's probe checks: the middle four of the N (where a
/// detour's offsets are largest; the points next to q_init and q_goal stay close to the valid
/// ends). A model's own are [`crate::NetworkConfig::probe_points`].
pub const PROBE_POINTS: [usize; 4] = [2, 3, 4, 5];
const _: () = assert!(PROBE_POINTS[3] < N_POINTS - 1, "probe points must be interior");

/// What is wrong with `points` as a probe's path points, if anything: they must be 1, 2 or 4
/// increasing interior indices of the N (the sizes the probe first packed in whole batches; the
/// models trained since use them). The config's check and the probe's own guard.
pub fn probe_points_problem(points: &[usize]) -> Option<String> {
    let interior = points.iter().all(|i| (1..N_POINTS - 1).contains(i));
    (!matches!(points.len(), 1 | 2 | 4) || !interior || !points.windows(2).all(|w| w[0] < w[1])).then(|| {
        format!("probe_points {points:?} must be 1, 2 or 4 increasing interior path points (1..={})", N_POINTS - 2)
    })
}

/// The detour probe (the detour head's input with `detour_probe`) into `out`, one value per
/// library row: 1 when one of the row's `points` (path point indices, 1, 2 or 4 interior ones;
/// the model's [`crate::NetworkConfig::probe_points`]) for this query collides in the scene of
/// `checker` or leaves the joint limits, else 0. A row that the probe marks is invalid (those
/// points lie on its executed curve, unless the curve drops one as padding within 0.05 rad of
/// q_goal); an unmarked one may still collide between them, which the head has to judge.
///
/// Point by point, middle points first (a detour's offsets, and so its collisions, are largest
/// there), each in [`LANES`]-row batches of the rows not yet marked: a row marked at one point is
/// not tested at the others, and every batch but a point's last is full. Against the earlier
/// layout (two rows of four points per batch, 32 batches) this tests 140 configurations in 19
/// batches per query on average (fresh queries: most marked rows are marked at their first
/// point), ~15 % less time. No allocation.
pub fn probe_into(
    robot: &RobotModel,
    checker: &CollisionChecker,
    q_init: &JointVector,
    q_goal: &JointVector,
    library: &[Vec<f32>],
    points: &[usize],
    out: &mut [f32],
) {
    if let Some(problem) = probe_points_problem(points) {
        panic!("{problem}");
    }
    assert_eq!(out.len(), library.len(), "the probe holds one value per library row");
    let (init, goal) = (normalize(robot, q_init), normalize(robot, q_goal));
    // Per query, not per knot: the line points and the joint limits (the function calls and
    // `Joint` lookups per knot were a fifth of the probe's time).
    let mut lines = [[0.0f32; DOF]; 4];
    for (line, &i) in lines.iter_mut().zip(points) {
        *line = line_point(&init, &goal, fraction(i));
    }
    let scale = JointScale::of(robot);
    // The knot (as `denormalize` gives it) and whether it is finite and within the limits.
    let knot = |row: &[f32], p: usize, out: &mut JointVector| -> bool {
        let offsets = &row[(points[p] - 1) * DOF..points[p] * DOF];
        scale.denormalize_with(|j| lines[p][j] + offsets[j], out)
    };
    // Indices into `points`, nearest the path's middle first.
    let middle = (N_POINTS - 1) as f64 / 2.0;
    let mut order = [0usize, 1, 2, 3];
    let order = &mut order[..points.len()];
    order.sort_by(|&a, &b| (points[a] as f64 - middle).abs().total_cmp(&(points[b] as f64 - middle).abs()));
    // Tests the `filled` lanes (the rest repeat lane 0) until each is known, marking the rows of
    // the colliding ones.
    let test = |batch: &mut [JointVector; LANES], rows: &[usize; LANES], filled: usize, marked: &mut u64| {
        for l in filled..LANES {
            batch[l] = batch[0];
        }
        let lanes = (1u32 << filled) - 1;
        let found = checker.collisions_until(batch, |m| m & lanes == lanes) & lanes;
        for (l, &row) in rows[..filled].iter().enumerate() {
            *marked |= ((found >> l) as u64 & 1) << row;
        }
    };
    for (block, values) in library.chunks(64).zip(out.chunks_mut(64)) {
        let mut marked = 0u64;
        for &p in order.iter() {
            let (mut batch, mut rows, mut filled) = ([[0.0; DOF]; LANES], [0usize; LANES], 0);
            for (r, row) in block.iter().enumerate() {
                if marked >> r & 1 == 1 {
                    continue;
                }
                if !knot(row, p, &mut batch[filled]) {
                    marked |= 1 << r; // out of the limits: marked without a test
                    continue;
                }
                rows[filled] = r;
                filled += 1;
                if filled == LANES {
                    test(&mut batch, &rows, filled, &mut marked);
                    filled = 0;
                }
            }
            if filled > 0 {
                test(&mut batch, &rows, filled, &mut marked);
            }
        }
        for (r, v) in values.iter_mut().enumerate() {
            *v = (marked >> r & 1) as f32;
        }
    }
}
