//! Building the detour library (k-means over the training labels' offsets from the straight
//! line) and its per-row labels; the rows themselves and their probe are
//! [`flashplan_learned::detours`].
use flashplan_dataset::encoding::normalize;
use flashplan_dataset::generate::Sample;
use flashplan_dataset::N_POINTS;
use flashplan_learned::detours::{fraction, is_valid, line_point, probe_into, ROW_LEN};
use flashplan_learned::PathTargets;
use flashplan_planning::progress::Progress;
use flashplan_robot::{RobotModel, DOF};
use flashplan_scene::{CollisionChecker, Scene};
use rayon::prelude::*;

use crate::train::path_targets;
use crate::NetworkError;

/// Lloyd iterations of the k-means that builds a library.
pub const KMEANS_ITERATIONS: usize = 25;

/// Offsets below this (normalized units, every value) mean the label is the straight line.
const STRAIGHT: f32 = 1e-5;

/// The offsets of a feasible sample's label (laid out as subdivided targets: point i about
/// i / (N - 1) of the way) from the straight line, or None when the label is the straight
/// line or the sample is infeasible.
pub fn label_offsets(robot: &RobotModel, sample: &Sample) -> Option<Vec<f32>> {
    if !sample.feasible {
        return None;
    }
    let (_, points) = path_targets(sample, PathTargets::Subdivided);
    let (init, goal) = (normalize(robot, &sample.q_init), normalize(robot, &sample.q_goal));
    let offsets: Vec<f32> = (1..N_POINTS - 1)
        .flat_map(|i| {
            let line = line_point(&init, &goal, fraction(i));
            let p = normalize(robot, &points[i]);
            (0..DOF).map(move |j| p[j] - line[j])
        })
        .collect();
    offsets.iter().any(|v| v.abs() > STRAIGHT).then_some(offsets)
}

fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// A library of `rows` detours: the k-means centres of the detouring labels among `samples`
/// (Lloyd's algorithm, [`KMEANS_ITERATIONS`] rounds from evenly spaced labels, so the same
/// samples give the same library on any thread count), largest cluster first.
pub fn library(robot: &RobotModel, samples: &[&Sample], rows: usize) -> Result<Vec<Vec<f32>>, NetworkError> {
    let data: Vec<Vec<f32>> = samples.par_iter().filter_map(|s| label_offsets(robot, s)).collect();
    if rows == 0 || data.len() < rows {
        return Err(NetworkError::Dataset(format!(
            "a library of {rows} detours needs at least as many detouring labels (the training split has {})",
            data.len()
        )));
    }
    let mut centres: Vec<Vec<f32>> = (0..rows).map(|k| data[k * data.len() / rows].clone()).collect();
    let mut sizes = vec![0usize; rows];
    for _ in 0..KMEANS_ITERATIONS {
        let nearest: Vec<usize> = data
            .par_iter()
            .map(|x| {
                (0..rows)
                    .min_by(|&a, &b| squared_distance(x, &centres[a]).total_cmp(&squared_distance(x, &centres[b])))
                    .expect("rows > 0")
            })
            .collect();
        let mut sums = vec![vec![0f64; ROW_LEN]; rows];
        sizes.fill(0);
        for (x, &k) in data.iter().zip(&nearest) {
            sizes[k] += 1;
            for (s, v) in sums[k].iter_mut().zip(x) {
                *s += *v as f64;
            }
        }
        for k in 0..rows {
            // An emptied cluster keeps its centre.
            if sizes[k] > 0 {
                centres[k] = sums[k].iter().map(|s| (s / sizes[k] as f64) as f32).collect();
            }
        }
    }
    let mut order: Vec<usize> = (0..rows).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(sizes[k]));
    Ok(order.into_iter().map(|k| centres[k].clone()).collect())
}

/// Samples labelled between two progress reports.
const LABEL_CHUNK: usize = 512;

/// Row verdicts and probe values, of one sample or (row-major) of many (see [`row_labels`]).
type RowValues = (Vec<f32>, Vec<f32>);

/// Per sample and library row, row-major (samples x rows): the row's verdict ([`is_valid`], 1
/// or 0: the detour head's targets) and, with `probe_points`, its probe at those points ([`probe_into`]: an input;
/// else empty). On all cores, `progress` advanced chunk by chunk (one step per sample).
pub fn row_labels(
    robot: &RobotModel,
    floor_z: f64,
    samples: &[&Sample],
    library: &[Vec<f32>],
    probe_points: Option<&[usize]>,
    progress: &mut dyn Progress,
) -> Result<RowValues, NetworkError> {
    progress.start("detour labels", samples.len() as u64);
    let empty = CollisionChecker::new(robot, &Scene::empty(floor_z))
        .map_err(|e| NetworkError::Dataset(format!("collision model: {e}")))?;
    // Chunks of samples in parallel: the progress is advanced between them, on this thread.
    let mut rows: Vec<RowValues> = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(LABEL_CHUNK) {
        let done: Result<Vec<RowValues>, NetworkError> = chunk
            .par_iter()
            .map_init(
                || empty.clone(),
                |checker, s| {
                    let scene = s.scene(floor_z).map_err(|e| NetworkError::Dataset(format!("sample {}: {e}", s.id)))?;
                    checker.set_scene(&scene);
                    let valid = library
                        .iter()
                        .map(|row| is_valid(robot, checker, &s.q_init, &s.q_goal, row) as u8 as f32)
                        .collect();
                    let mut probe = vec![0.0; if probe_points.is_some() { library.len() } else { 0 }];
                    if let Some(points) = probe_points {
                        probe_into(robot, checker, &s.q_init, &s.q_goal, library, points, &mut probe);
                    }
                    Ok((valid, probe))
                },
            )
            .collect();
        rows.extend(done?);
        progress.advance(chunk.len() as u64);
    }
    progress.finish();
    let (valid, probe): (Vec<Vec<f32>>, Vec<Vec<f32>>) = rows.into_iter().unzip();
    Ok((valid.concat(), probe.concat()))
}
