//! Network inputs, one implementation for training and inference:
//! - the context tensor, CONTEXT_ROWS x 7: row 0 q_init and row 1 q_goal normalized to [-1, 1]
//!   by the joint limits, rows 2.. one obstacle each as centre xyz, size xyz (m) and a presence
//!   flag (zeros for absent ones): an axis-aligned box as it is, any other primitive as its
//!   world-aligned bounding box (the seven numbers a row holds);
//! - the top-down occupancy grid, GRID x GRID over [-1, 1] m in x (columns) and y (rows): a cell
//!   is 1 when its centre lies inside an obstacle's exact x-y footprint (the vertical line
//!   through it meets the obstacle at any height: [`Core::footprint_contains`]), else 0;
//! - optionally two more channels of that grid about the straight line q_init -> q_goal
//!   ([`encode_line_channels_into`]): where the robot's spheres pass along it (top-down), and
//!   where they hit an obstacle or the floor in 3D (exact distances). The occupancy grid alone has no heights and the
//!   network would have to learn the kinematics to tell whether the line is clear; these say it.
//!
//! Scenes with more than MAX_BOXES obstacles are rejected, never truncated.
use flashplan_robot::kinematics::forward_kinematics_lanes;
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::obstacle::Core;
use flashplan_scene::{AlignedBox, CollisionChecker};
use thiserror::Error;

use crate::{CONTEXT_ROWS, GRID, MAX_BOXES};

#[derive(Debug, Error, PartialEq)]
/// Why a query cannot be encoded for the network.
pub enum EncodeError {
    #[error("the scene has {0} obstacles; the network encodes at most {MAX_BOXES}")]
    /// More obstacles than the context tensor has rows for.
    TooManyBoxes(usize),
    #[error("{0}: non-finite value")]
    /// A NaN or infinite input (the input's name).
    NonFinite(&'static str),
}

/// The context tensor (SPEC 4): q_init, q_goal and one row per obstacle, normalized.
pub type Context = [[f32; DOF]; CONTEXT_ROWS];

/// The obstacles the network sees: axis-aligned boxes, then the other primitives as prepared
/// by the checker ([`CollisionChecker::cores`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Shapes<'a> {
    /// Axis-aligned boxes.
    pub boxes: &'a [AlignedBox],
    /// Rotated boxes, cylinders, capsules and spheres.
    pub cores: &'a [Core],
}

impl<'a> Shapes<'a> {
    /// A scene of axis-aligned boxes only.
    pub fn boxes(boxes: &'a [AlignedBox]) -> Shapes<'a> {
        Shapes { boxes, cores: &[] }
    }

    /// Every obstacle of the checker's scene.
    pub fn of(checker: &'a CollisionChecker) -> Shapes<'a> {
        Shapes { boxes: checker.boxes(), cores: checker.cores() }
    }

    /// How many obstacles.
    pub fn len(&self) -> usize {
        self.boxes.len() + self.cores.len()
    }

    /// No obstacles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Obstacle k's axis-aligned bounding box as (min, max).
    fn bounds(&self, k: usize) -> ([f64; 3], [f64; 3]) {
        match self.boxes.get(k) {
            Some(b) => (b.min(), b.max()),
            None => {
                let c = &self.cores[k - self.boxes.len()];
                let h = c.aabb_half_extents();
                (std::array::from_fn(|a| c.center[a] - h[a]), std::array::from_fn(|a| c.center[a] + h[a]))
            }
        }
    }
}

/// q normalized to [-1, 1] by the joint limits.
pub fn normalize(robot: &RobotModel, q: &JointVector) -> [f32; DOF] {
    std::array::from_fn(|i| {
        let (lo, hi) = (robot.joints[i].lower, robot.joints[i].upper);
        (2.0 * (q[i] - lo) / (hi - lo) - 1.0) as f32
    })
}

/// Inverse of [`normalize`].
pub fn denormalize(robot: &RobotModel, x: &[f32; DOF]) -> JointVector {
    let mut q = [0.0; DOF];
    JointScale::of(robot).denormalize_into(x, &mut q);
    q
}

/// The joint limits as plain arrays, for callers that denormalize many configurations of one
/// robot (the detour probe: ~140 per query); [`denormalize`] is one call of it.
#[derive(Debug, Clone, Copy)]
pub struct JointScale {
    lower: [f64; DOF],
    upper: [f64; DOF],
    range: [f64; DOF],
}

impl JointScale {
    /// The scale of `robot`'s joint limits.
    pub fn of(robot: &RobotModel) -> JointScale {
        let lower: [f64; DOF] = std::array::from_fn(|j| robot.joints[j].lower);
        let upper: [f64; DOF] = std::array::from_fn(|j| robot.joints[j].upper);
        JointScale { lower, upper, range: std::array::from_fn(|j| upper[j] - lower[j]) }
    }

    /// [`denormalize`] into `q`; true when every joint is within its limits (and finite).
    #[inline(always)]
    pub fn denormalize_into(&self, x: &[f32; DOF], q: &mut JointVector) -> bool {
        self.denormalize_with(|j| x[j], q)
    }

    /// [`Self::denormalize_into`] of the normalized values `x(j)` (computed in the same loop:
    /// the probe's knots, line point + offset, without an intermediate array).
    #[inline(always)]
    pub fn denormalize_with(&self, x: impl Fn(usize) -> f32, q: &mut JointVector) -> bool {
        let mut within = true;
        for (j, v) in q.iter_mut().enumerate() {
            *v = self.lower[j] + (x(j) as f64 + 1.0) * 0.5 * self.range[j];
            // NaN fails both comparisons.
            within &= *v >= self.lower[j] && *v <= self.upper[j];
        }
        within
    }
}

/// The context tensor of a query: normalized q_init and q_goal, then the obstacles (SPEC 4).
pub fn encode_context(
    robot: &RobotModel,
    q_init: &JointVector,
    q_goal: &JointVector,
    shapes: Shapes,
) -> Result<Context, EncodeError> {
    if shapes.len() > MAX_BOXES {
        return Err(EncodeError::TooManyBoxes(shapes.len()));
    }
    if q_init.iter().chain(q_goal).any(|v| !v.is_finite()) {
        return Err(EncodeError::NonFinite("q_init/q_goal"));
    }
    let mut c = [[0.0f32; DOF]; CONTEXT_ROWS];
    c[0] = normalize(robot, q_init);
    c[1] = normalize(robot, q_goal);
    for k in 0..shapes.len() {
        let (lo, hi) = shapes.bounds(k);
        if lo.iter().chain(&hi).any(|v| !v.is_finite()) {
            return Err(EncodeError::NonFinite("obstacles"));
        }
        let row = &mut c[2 + k];
        for a in 0..3 {
            row[a] = (0.5 * (lo[a] + hi[a])) as f32;
            row[3 + a] = (hi[a] - lo[a]) as f32;
        }
        row[6] = 1.0;
    }
    Ok(c)
}

/// Occupancy grid, row-major: index = row (y) * GRID + column (x).
pub fn encode_grid(shapes: Shapes) -> Vec<f32> {
    let mut g = vec![0.0f32; GRID * GRID];
    encode_grid_into(shapes, &mut g);
    g
}

/// [`encode_grid`] into a reused buffer of GRID x GRID cells (the planning hot path).
pub fn encode_grid_into(shapes: Shapes, g: &mut [f32]) {
    assert_eq!(g.len(), GRID * GRID, "grid buffer must hold {GRID} x {GRID} cells");
    g.fill(0.0);
    let cell = 2.0 / GRID as f64;
    let centre = |i: usize| -1.0 + (i as f64 + 0.5) * cell;
    for k in 0..shapes.len() {
        let (lo, hi) = shapes.bounds(k);
        // The columns whose centres lie in [lo x, hi x] (a contiguous range), found once per
        // obstacle; then every row whose centre lies in [lo y, hi y] gets them (a box fills
        // them, another primitive the cells within its exact footprint).
        let Some(first) = (0..GRID).find(|&col| centre(col) >= lo[0] && centre(col) <= hi[0]) else {
            continue;
        };
        let end = (first..GRID).find(|&col| centre(col) > hi[0]).unwrap_or(GRID);
        let core = k.checked_sub(shapes.boxes.len()).map(|i| &shapes.cores[i]);
        for row in (0..GRID).filter(|&row| centre(row) >= lo[1] && centre(row) <= hi[1]) {
            let cells = &mut g[row * GRID + first..row * GRID + end];
            match core {
                None => cells.fill(1.0),
                Some(core) => {
                    for (col, v) in (first..end).zip(cells) {
                        if core.footprint_contains(centre(col), centre(row)) {
                            *v = 1.0;
                        }
                    }
                }
            }
        }
    }
}

/// Default configurations sampled along the straight line for the line channels, ends included.
pub const LINE_SAMPLES: usize = 16;
/// Configurations the line channels push through the kinematics at once.
const LANES: usize = 4;
/// Grid channels with the line channels: occupancy, line sweep, line contacts.
pub const LINE_GRID_CHANNELS: usize = 3;

/// Grid cell (row-major index) of the point (x, y), None outside [-1, 1) m.
#[inline(always)]
fn cell_of(x: f64, y: f64) -> Option<usize> {
    // Truncation is the floor for the non-negative values left after the range test (and,
    // unlike `f64::floor` on baseline x86-64, not a library call).
    let to_index = |v: f64| (-1.0..1.0).contains(&v).then(|| (((v + 1.0) * 0.5 * GRID as f64) as usize).min(GRID - 1));
    Some(to_index(y)? * GRID + to_index(x)?)
}

/// The two line channels, each GRID x GRID (row-major as [`encode_grid`]), into `out`
/// (2 x GRID x GRID): at `samples` (>= 2) configurations evenly along q_init -> q_goal in joint
/// space (the network's config says how many; [`LINE_SAMPLES`] by default), channel 0 is 1 in
/// the cell under every robot sphere's centre, channel 1 is 1 in the cell under every sphere
/// that intersects an obstacle or the floor (the base, which stands on the floor, is not tested
/// against it; self-collision is not included). Only the cells of sphere
/// centres are marked (the convolutions spread them). At most 64 obstacles (callers encode the
/// context first, which refuses more than [`MAX_BOXES`]).
pub fn encode_line_channels_into(
    robot: &RobotModel,
    shapes: Shapes,
    floor_z: f64,
    q_init: &JointVector,
    q_goal: &JointVector,
    samples: usize,
    out: &mut [f32],
) {
    let line = Line { robot, shapes, floor_z, q_init, q_goal, samples };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2.
        return unsafe { line_channels_avx2(&line, out) };
    }
    line_channels(&line, out)
}

/// The arguments of [`encode_line_channels_into`].
#[derive(Clone, Copy)]
struct Line<'a> {
    robot: &'a RobotModel,
    shapes: Shapes<'a>,
    floor_z: f64,
    q_init: &'a JointVector,
    q_goal: &'a JointVector,
    samples: usize,
}

/// [`line_channels`] compiled for AVX2: its 4-lane f64 loops in one register each, the same
/// operations in the same order (no fused multiply-adds), so the same cells.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn line_channels_avx2(line: &Line, out: &mut [f32]) {
    line_channels(line, out)
}

#[inline(always)]
fn line_channels(line: &Line, out: &mut [f32]) {
    let Line { robot, shapes, floor_z, q_init, q_goal, samples } = *line;
    let (boxes, cores) = (shapes.boxes, shapes.cores);
    assert!(samples >= 2, "the line channels need at least the two ends");
    // The broad phase keeps a bit per obstacle; the network encodes at most MAX_BOXES anyway.
    assert!(shapes.len() <= 64, "the line channels take at most 64 obstacles, got {}", shapes.len());
    assert_eq!(out.len(), 2 * GRID * GRID, "line channels buffer must hold 2 x {GRID} x {GRID} cells");
    out.fill(0.0);
    let (sweep, contact) = out.split_at_mut(GRID * GRID);
    // One bounding sphere per frame (in the frame) for a broad phase: a frame's spheres are
    // tested against a box only when its bound reaches the box (5x fewer tests than all pairs).
    let mut bound_center = [[0.0f64; 3]; DOF + 1];
    let mut bound_radius = [0.0f64; DOF + 1];
    let mut count = [0usize; DOF + 1];
    for s in &robot.spheres {
        count[s.frame] += 1;
        for (sum, v) in bound_center[s.frame].iter_mut().zip(s.center.iter()) {
            *sum += v;
        }
    }
    for f in 0..=DOF {
        bound_center[f] = bound_center[f].map(|v| v / count[f].max(1) as f64);
    }
    for s in &robot.spheres {
        let c = &bound_center[s.frame];
        let d = ((s.center.x - c[0]).powi(2) + (s.center.y - c[1]).powi(2) + (s.center.z - c[2]).powi(2)).sqrt();
        bound_radius[s.frame] = bound_radius[s.frame].max(d + s.radius);
    }
    // Corners once per call, not per sphere test.
    let mut corners = [([0.0f64; 3], [0.0f64; 3]); 64];
    for (c, b) in corners.iter_mut().zip(boxes) {
        *c = (b.min(), b.max());
    }
    // Whether a sphere of radius r at (x, y, z) touches obstacle b (boxes first, then cores).
    let hits = |b: usize, x: f64, y: f64, z: f64, r: f64| {
        if b >= boxes.len() {
            return cores[b - boxes.len()].hits([x, y, z], r);
        }
        let (lo, hi) = &corners[b];
        let d = |a: usize, v: f64| (lo[a] - v).max(v - hi[a]).max(0.0);
        let (dx, dy, dz) = (d(0, x), d(1, y), d(2, z));
        dx * dx + dy * dy + dz * dz < r * r
    };
    // LANES configurations at a time (the kinematics and sphere tests as loops over lanes);
    // the last chunk repeats the final sample, which marks the same cells again.
    for first in (0..samples).step_by(LANES) {
        let qs: [JointVector; LANES] = std::array::from_fn(|l| {
            let t = (first + l).min(samples - 1) as f64 / (samples - 1) as f64;
            std::array::from_fn(|i| q_init[i] + (q_goal[i] - q_init[i]) * t)
        });
        let poses = forward_kinematics_lanes::<LANES>(robot, &qs);
        let to_world = |frame: usize, c: [f64; 3]| -> [[f64; LANES]; 3] {
            let (r, p) = (&poses.r[frame], &poses.p[frame]);
            std::array::from_fn(|row| {
                std::array::from_fn(|l| {
                    r[3 * row][l] * c[0] + r[3 * row + 1][l] * c[1] + r[3 * row + 2][l] * c[2] + p[row][l]
                })
            })
        };
        // Obstacles (bit b) and floor each frame's bound reaches in some lane.
        let mut near_boxes = [0u64; DOF + 1];
        let mut near_floor = [false; DOF + 1];
        for f in (0..=DOF).filter(|&f| count[f] > 0) {
            let [x, y, z] = to_world(f, bound_center[f]);
            near_floor[f] = f != 0 && (0..LANES).any(|l| z[l] - bound_radius[f] < floor_z);
            for b in 0..shapes.len() {
                if (0..LANES).any(|l| hits(b, x[l], y[l], z[l], bound_radius[f])) {
                    near_boxes[f] |= 1 << b;
                }
            }
        }
        for sphere in &robot.spheres {
            let f = sphere.frame;
            let [x, y, z] = to_world(f, [sphere.center.x, sphere.center.y, sphere.center.z]);
            let mut hit: [bool; LANES] = std::array::from_fn(|l| near_floor[f] && z[l] - sphere.radius < floor_z);
            let mut bits = near_boxes[f];
            while bits != 0 {
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                for l in 0..LANES {
                    hit[l] |= hits(b, x[l], y[l], z[l], sphere.radius);
                }
            }
            for l in 0..LANES {
                if let Some(cell) = cell_of(x[l], y[l]) {
                    sweep[cell] = 1.0;
                    if hit[l] {
                        contact[cell] = 1.0;
                    }
                }
            }
        }
    }
}

/// The network's map input into `out`: the occupancy grid, followed by the line channels at
/// `line_samples` configurations when that is Some (then `out` holds [`LINE_GRID_CHANNELS`] x
/// GRID x GRID, else GRID x GRID).
pub fn encode_map_into(
    robot: &RobotModel,
    shapes: Shapes,
    floor_z: f64,
    q_init: &JointVector,
    q_goal: &JointVector,
    line_samples: Option<usize>,
    out: &mut [f32],
) {
    let (occupancy, line) = out.split_at_mut(GRID * GRID);
    encode_grid_into(shapes, occupancy);
    if let Some(samples) = line_samples {
        encode_line_channels_into(robot, shapes, floor_z, q_init, q_goal, samples, line);
    } else {
        assert!(line.is_empty(), "map buffer must hold {GRID} x {GRID} cells without the line channels");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flashplan_robot::{EndEffector, LimitProfile};
    use flashplan_scene::{generate_queries, RandomBoxesV1};

    /// The AVX2 build of the line channels marks the same cells as the portable one.
    #[test]
    fn the_dispatched_line_channels_equal_the_portable_ones() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let floor = robot.default_floor_z;
        let file = generate_queries(&RandomBoxesV1::default(), &robot, floor, 60, 5, &|| {}).unwrap();
        let (mut dispatched, mut portable) = (vec![0.0f32; 2 * GRID * GRID], vec![0.0f32; 2 * GRID * GRID]);
        let mut contacts = 0;
        for q in &file.queries {
            let boxes = q.scene(floor).boxes;
            encode_line_channels_into(
                &robot,
                Shapes::boxes(&boxes),
                floor,
                &q.q_init,
                &q.q_goal,
                LINE_SAMPLES,
                &mut dispatched,
            );
            let line = Line {
                robot: &robot,
                shapes: Shapes::boxes(&boxes),
                floor_z: floor,
                q_init: &q.q_init,
                q_goal: &q.q_goal,
                samples: LINE_SAMPLES,
            };
            line_channels(&line, &mut portable);
            assert_eq!(dispatched, portable, "query {}", q.id);
            contacts += dispatched[GRID * GRID..].contains(&1.0) as usize;
        }
        assert!(contacts > 10, "only {contacts} lines touch a box");
    }
}
