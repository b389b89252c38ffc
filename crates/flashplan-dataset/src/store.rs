//! Dataset files: DIR/dataset.safetensors (tensors below, little-endian) and DIR/meta.json.
//!
//! | tensor | dtype | shape |
//! |---|---|---|
//! | id | U64 | n |
//! | split | U8 | n (0 train, 1 val, 2 test) |
//! | feasible | F32 | n (1 / 0) |
//! | context | F32 | n x 8 x 7 |
//! | grid | F32 | n x 64 x 64 |
//! | s | F32 | n x 8 |
//! | q | F32 | n x 8 x 7 (rad) |
//! | q_init, q_goal | F64 | n x 7 (rad, exact, for re-checking) |
//! | boxes | F64 | n x 6 x 6 (centre xyz, size xyz; zeros past box_count) |
//! | box_count | U8 | n |
//! | obstacles | F64 | n x 6 x 11 (kind: 0 box, 1 cylinder, 2 capsule, 3 sphere; centre xyz; box: size xyz, others: radius, length, 0; quaternion xyzw; zeros past obstacle_count) |
//! | obstacle_count | U8 | n (files without these two have no obstacles) |
//!
//! Readable from Python: `safetensors.numpy.load_file("dataset.safetensors")`
//! (tools/read_dataset.py).
use std::collections::HashMap;
use std::path::Path;

use flashplan_robot::DOF;
use flashplan_scene::{AlignedBox, Obstacle};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::generate::{Counts, ExpertConfig, Sample, Split};
use crate::{CONTEXT_ROWS, GRID, MAX_BOXES, N_POINTS};

/// The generator recorded in meta.json.
pub const GENERATOR_VERSION: &str = "flashplan-dataset 1 (rrtconnect expert; the scene generator in expert.scenes)";

#[derive(Debug, Error)]
/// Why a data set cannot be read or written.
pub enum StoreError {
    /// The file cannot be read or written.
    #[error("{path}: {problem}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        problem: String,
    },
    /// The file is not a data set of this format.
    #[error("{path}: {problem}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// meta.json.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Meta {
    /// [`GENERATOR_VERSION`] of the run.
    pub generator: String,
    /// random-boxes-v1 seed.
    pub seed: u64,
    /// End effector the samples are for.
    pub end_effector: String,
    /// Limit profile the samples are for.
    pub limits: String,
    /// Floor height of every scene (m).
    pub floor_z: f64,
    /// The expert's settings.
    pub expert: ExpertConfig,
    /// What the run produced.
    pub counts: Counts,
    /// Share of the samples the expert solved.
    pub feasible_fraction: f64,
    /// `k/n` when the run is one shard of n.
    pub shard: Option<String>,
    /// Wall time of the run and the expert's median planning time (informative only).
    pub seconds: f64,
    /// The expert's median planning time (us).
    pub expert_median_us: f64,
}

fn bytes_f32(v: impl Iterator<Item = f32>) -> Vec<u8> {
    v.flat_map(|x| x.to_le_bytes()).collect()
}

fn bytes_f64(v: impl Iterator<Item = f64>) -> Vec<u8> {
    v.flat_map(|x| x.to_le_bytes()).collect()
}

/// Width of one stored obstacle (the module doc's table).
const OBSTACLE_ROW: usize = 11;

fn obstacle_row(o: &Obstacle) -> [f64; OBSTACLE_ROW] {
    let (kind, c, p, quat) = match *o {
        Obstacle::Box { center, size, quaternion_xyzw } => (0.0, center, size, quaternion_xyzw),
        Obstacle::Cylinder { center, radius, length, quaternion_xyzw } => {
            (1.0, center, [radius, length, 0.0], quaternion_xyzw)
        }
        Obstacle::Capsule { center, radius, length, quaternion_xyzw } => {
            (2.0, center, [radius, length, 0.0], quaternion_xyzw)
        }
        Obstacle::Sphere { center, radius } => (3.0, center, [radius, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
    };
    [kind, c[0], c[1], c[2], p[0], p[1], p[2], quat[0], quat[1], quat[2], quat[3]]
}

fn obstacle_of(r: &[f64]) -> Result<Obstacle, String> {
    let (center, quaternion_xyzw) = ([r[1], r[2], r[3]], [r[7], r[8], r[9], r[10]]);
    let kind = r[0];
    let o = if kind == 0.0 {
        Obstacle::Box { center, size: [r[4], r[5], r[6]], quaternion_xyzw }
    } else if kind == 1.0 {
        Obstacle::Cylinder { center, radius: r[4], length: r[5], quaternion_xyzw }
    } else if kind == 2.0 {
        Obstacle::Capsule { center, radius: r[4], length: r[5], quaternion_xyzw }
    } else if kind == 3.0 {
        Obstacle::Sphere { center, radius: r[4] }
    } else {
        return Err(format!("unknown obstacle kind {kind}"));
    };
    o.check()?;
    Ok(o)
}

/// Writes samples.safetensors and meta.json into `dir` (created if missing).
pub fn write(dir: &Path, samples: &[Sample], meta: &Meta) -> Result<(), StoreError> {
    let io = |p: &Path, e: std::io::Error| StoreError::Io { path: p.display().to_string(), problem: e.to_string() };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let n = samples.len();
    let boxes_of = |s: &Sample| -> Vec<f64> {
        (0..MAX_BOXES)
            .flat_map(|k| match s.boxes.get(k) {
                Some(b) => [b.center, b.size].concat(),
                None => vec![0.0; 6],
            })
            .collect()
    };
    let obstacles_of = |s: &Sample| -> Vec<f64> {
        (0..MAX_BOXES).flat_map(|k| s.obstacles.get(k).map_or([0.0; OBSTACLE_ROW], obstacle_row)).collect()
    };
    if let Some(s) = samples.iter().find(|s| s.boxes.len() > MAX_BOXES || s.obstacles.len() > MAX_BOXES) {
        return Err(StoreError::Format {
            path: dir.display().to_string(),
            problem: format!("sample {}: more than {MAX_BOXES} boxes or obstacles", s.id),
        });
    }
    let tensors: Vec<(&str, Dtype, Vec<usize>, Vec<u8>)> = vec![
        ("id", Dtype::U64, vec![n], samples.iter().flat_map(|s| s.id.to_le_bytes()).collect()),
        ("split", Dtype::U8, vec![n], samples.iter().map(|s| s.split.code()).collect()),
        ("feasible", Dtype::F32, vec![n], bytes_f32(samples.iter().map(|s| if s.feasible { 1.0 } else { 0.0 }))),
        (
            "context",
            Dtype::F32,
            vec![n, CONTEXT_ROWS, DOF],
            bytes_f32(samples.iter().flat_map(|s| s.context.iter().flatten().copied())),
        ),
        ("grid", Dtype::F32, vec![n, GRID, GRID], bytes_f32(samples.iter().flat_map(|s| s.grid.iter().copied()))),
        ("s", Dtype::F32, vec![n, N_POINTS], bytes_f32(samples.iter().flat_map(|s| s.s.iter().copied()))),
        (
            "q",
            Dtype::F32,
            vec![n, N_POINTS, DOF],
            bytes_f32(samples.iter().flat_map(|s| s.q.iter().flatten().map(|&v| v as f32))),
        ),
        ("q_init", Dtype::F64, vec![n, DOF], bytes_f64(samples.iter().flat_map(|s| s.q_init.iter().copied()))),
        ("q_goal", Dtype::F64, vec![n, DOF], bytes_f64(samples.iter().flat_map(|s| s.q_goal.iter().copied()))),
        ("boxes", Dtype::F64, vec![n, MAX_BOXES, 6], bytes_f64(samples.iter().flat_map(boxes_of))),
        ("box_count", Dtype::U8, vec![n], samples.iter().map(|s| s.boxes.len() as u8).collect()),
        ("obstacles", Dtype::F64, vec![n, MAX_BOXES, OBSTACLE_ROW], bytes_f64(samples.iter().flat_map(obstacles_of))),
        ("obstacle_count", Dtype::U8, vec![n], samples.iter().map(|s| s.obstacles.len() as u8).collect()),
    ];
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(name, dtype, shape, data)| {
            (name.to_string(), TensorView::new(*dtype, shape.clone(), data).expect("shapes match data"))
        })
        .collect();
    let info: HashMap<String, String> = [("generator".to_string(), GENERATOR_VERSION.to_string())].into();
    let path = dir.join("dataset.safetensors");
    let bytes = safetensors::tensor::serialize(views, Some(info))
        .map_err(|e| StoreError::Io { path: path.display().to_string(), problem: e.to_string() })?;
    flashplan_scene::io::write_atomic(&path, &bytes).map_err(|e| io(&path, e))?;
    let meta_path = dir.join("meta.json");
    let meta_text = serde_json::to_string_pretty(meta).expect("meta serializes") + "\n";
    flashplan_scene::io::write_atomic(&meta_path, meta_text.as_bytes()).map_err(|e| io(&meta_path, e))
}

fn tensor<'a>(
    st: &'a SafeTensors,
    name: &str,
    dtype: Dtype,
    shape: &[usize],
    path: &str,
) -> Result<TensorView<'a>, StoreError> {
    let t = st
        .tensor(name)
        .map_err(|e| StoreError::Format { path: path.into(), problem: format!("tensor `{name}`: {e}") })?;
    if t.dtype() != dtype || t.shape() != shape {
        return Err(StoreError::Format {
            path: path.into(),
            problem: format!("tensor `{name}`: expected {dtype:?} {shape:?}, found {:?} {:?}", t.dtype(), t.shape()),
        });
    }
    Ok(t)
}

fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect()
}

fn f64s(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()
}

/// Reads a dataset directory back (samples in file order, plus meta).
pub fn read(dir: &Path) -> Result<(Vec<Sample>, Meta), StoreError> {
    let path = dir.join("dataset.safetensors");
    let p = path.display().to_string();
    let bytes = std::fs::read(&path).map_err(|e| StoreError::Io { path: p.clone(), problem: e.to_string() })?;
    let st =
        SafeTensors::deserialize(&bytes).map_err(|e| StoreError::Format { path: p.clone(), problem: e.to_string() })?;
    let n = st
        .tensor("id")
        .map_err(|e| StoreError::Format { path: p.clone(), problem: format!("tensor `id`: {e}") })?
        .shape()
        .first()
        .copied()
        .unwrap_or(0);
    let ids: Vec<u64> = tensor(&st, "id", Dtype::U64, &[n], &p)?
        .data()
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8")))
        .collect();
    let split = tensor(&st, "split", Dtype::U8, &[n], &p)?
        .data()
        .iter()
        .map(|&c| Split::from_code(c).map_err(|e| StoreError::Format { path: p.clone(), problem: e.to_string() }))
        .collect::<Result<Vec<Split>, StoreError>>()?;
    let feasible = f32s(tensor(&st, "feasible", Dtype::F32, &[n], &p)?.data());
    let context = f32s(tensor(&st, "context", Dtype::F32, &[n, CONTEXT_ROWS, DOF], &p)?.data());
    // Decoded sample by sample below, straight from the file's bytes: a flat copy first held the
    // grids twice (3.3 GB more at the peak for 200,000 samples).
    let grid = tensor(&st, "grid", Dtype::F32, &[n, GRID, GRID], &p)?.data();
    let cells = GRID * GRID * 4;
    let s = f32s(tensor(&st, "s", Dtype::F32, &[n, N_POINTS], &p)?.data());
    let q = f32s(tensor(&st, "q", Dtype::F32, &[n, N_POINTS, DOF], &p)?.data());
    let q_init = f64s(tensor(&st, "q_init", Dtype::F64, &[n, DOF], &p)?.data());
    let q_goal = f64s(tensor(&st, "q_goal", Dtype::F64, &[n, DOF], &p)?.data());
    let boxes = f64s(tensor(&st, "boxes", Dtype::F64, &[n, MAX_BOXES, 6], &p)?.data());
    let box_count = tensor(&st, "box_count", Dtype::U8, &[n], &p)?.data().to_vec();
    let format = |problem: String| StoreError::Format { path: p.clone(), problem };
    // Datasets of random-boxes-v1 written before obstacles were stored have none.
    let (obstacles, obstacle_count) = if st.names().contains(&"obstacles") {
        (
            f64s(tensor(&st, "obstacles", Dtype::F64, &[n, MAX_BOXES, OBSTACLE_ROW], &p)?.data()),
            tensor(&st, "obstacle_count", Dtype::U8, &[n], &p)?.data().to_vec(),
        )
    } else {
        (Vec::new(), vec![0; n])
    };
    if let Some(k) = (0..n).find(|&k| box_count[k] as usize > MAX_BOXES || obstacle_count[k] as usize > MAX_BOXES) {
        return Err(format(format!("sample {k}: more than {MAX_BOXES} boxes or obstacles")));
    }
    let sample_obstacles = (0..n)
        .map(|k| {
            (0..obstacle_count[k] as usize)
                .map(|i| {
                    let o = (k * MAX_BOXES + i) * OBSTACLE_ROW;
                    obstacle_of(&obstacles[o..o + OBSTACLE_ROW])
                        .map_err(|e| format(format!("sample {k}, obstacle {i}: {e}")))
                })
                .collect::<Result<Vec<Obstacle>, StoreError>>()
        })
        .collect::<Result<Vec<_>, StoreError>>()?;
    let ctx_len = CONTEXT_ROWS * DOF;
    let samples = (0..n)
        .zip(sample_obstacles)
        .map(|(k, obstacles)| Sample {
            id: ids[k],
            split: split[k],
            feasible: feasible[k] > 0.5,
            context: std::array::from_fn(|r| std::array::from_fn(|c| context[k * ctx_len + r * DOF + c])),
            grid: f32s(&grid[k * cells..(k + 1) * cells]),
            s: std::array::from_fn(|i| s[k * N_POINTS + i]),
            // Stored in f32: path points come back rounded to f32.
            q: std::array::from_fn(|i| std::array::from_fn(|j| q[(k * N_POINTS + i) * DOF + j] as f64)),
            q_init: std::array::from_fn(|j| q_init[k * DOF + j]),
            q_goal: std::array::from_fn(|j| q_goal[k * DOF + j]),
            boxes: (0..box_count[k] as usize)
                .map(|b| {
                    let o = (k * MAX_BOXES + b) * 6;
                    AlignedBox {
                        center: [boxes[o], boxes[o + 1], boxes[o + 2]],
                        size: [boxes[o + 3], boxes[o + 4], boxes[o + 5]],
                    }
                })
                .collect(),
            obstacles,
            expert_us: f64::NAN,
        })
        .collect();
    let meta_path = dir.join("meta.json");
    let text = std::fs::read_to_string(&meta_path)
        .map_err(|e| StoreError::Io { path: meta_path.display().to_string(), problem: e.to_string() })?;
    let meta: Meta = serde_json::from_str(&text)
        .map_err(|e| StoreError::Format { path: meta_path.display().to_string(), problem: e.to_string() })?;
    Ok((samples, meta))
}
