//! The CLI's files from Python, read and written by the same code: query files, results files
//! and expert datasets.
use std::path::PathBuf;

use flashplan::planning::path::ExecutedCurve;
use flashplan::planning::results::{read_results, ResultEntry, ResultRecord, ResultsFile, RunSummary};
use flashplan::robot::{JointVector, DOF};
use flashplan::scene::{Query as RustQuery, QueryFile, QueryFileError, NO_FLOOR};
use flashplan_dataset::generate::Sample;
use flashplan_dataset::store::{read, write, Meta};
use flashplan_dataset::{CONTEXT_ROWS, GRID, N_POINTS};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;

use crate::arrays::{joint_one, joints_out, value_error};
use crate::planning::{default_robot, Curve, Plan};
use crate::robot::{path_out, Robot};
use crate::scene::{from_json_text, Scene};
use std::sync::Arc;

/// An IO error on a missing file as FileNotFoundError, any other problem as ValueError, with
/// the CLI's message.
fn file_error(path: &std::path::Path, message: String) -> PyErr {
    if !path.exists() {
        PyFileNotFoundError::new_err(message)
    } else {
        PyValueError::new_err(message)
    }
}

/// One planning query: id, start, goal and scene.
#[pyclass(module = "flashplan", frozen)]
pub struct Query {
    /// The query's id (unique in its file).
    #[pyo3(get)]
    id: u64,
    q_init: JointVector,
    q_goal: JointVector,
    /// The query's scene (the file's floor included).
    #[pyo3(get)]
    scene: Py<Scene>,
    /// A reference checker's verdict on the straight line, where the file records one.
    #[pyo3(get)]
    straight_line_valid: Option<bool>,
}

#[pymethods]
impl Query {
    #[new]
    fn new(id: u64, q_init: &Bound<'_, PyAny>, q_goal: &Bound<'_, PyAny>, scene: Py<Scene>) -> PyResult<Query> {
        Ok(Query {
            id,
            q_init: joint_one(q_init, "q_init")?,
            q_goal: joint_one(q_goal, "q_goal")?,
            scene,
            straight_line_valid: None,
        })
    }

    /// Start configuration, shape (7,).
    #[getter]
    fn q_init<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &[self.q_init], true)
    }

    /// Goal configuration, shape (7,).
    #[getter]
    fn q_goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &[self.q_goal], true)
    }

    fn __repr__(&self) -> String {
        format!("Query(id={})", self.id)
    }
}

/// Reads a query file (the format `flashplan scenes` writes and every command reads; errors
/// name the query and field as the CLI does).
#[pyfunction]
pub fn load_queries(py: Python<'_>, path: PathBuf) -> PyResult<Vec<Query>> {
    let file = py.detach(|| QueryFile::from_path(&path)).map_err(|e| match &e {
        QueryFileError::Io { .. } => file_error(&path, e.to_string()),
        _ => value_error(e),
    })?;
    file.queries
        .iter()
        .map(|q| {
            Ok(Query {
                id: q.id,
                q_init: q.q_init,
                q_goal: q.q_goal,
                scene: Py::new(py, Scene::of(q.scene(file.floor_z)))?,
                straight_line_valid: q.straight_line_valid,
            })
        })
        .collect()
}

/// Writes queries as a query file, whole or not at all. Every query's scene must have the
/// same floor (the file holds one).
#[pyfunction]
#[pyo3(signature = (path, queries, name = "python", seed = 0))]
pub fn save_queries(
    py: Python<'_>,
    path: PathBuf,
    queries: Vec<Bound<'_, Query>>,
    name: &str,
    seed: u64,
) -> PyResult<()> {
    let mut out = Vec::new();
    let mut floor: Option<f64> = None;
    for (k, q) in queries.iter().enumerate() {
        let q = q.get();
        let scene = q.scene.borrow(py).scene.clone();
        match floor {
            Some(f) if f.to_bits() != scene.floor_z.to_bits() => {
                return Err(PyValueError::new_err(format!(
                    "queries[{k}]: floor_z {} differs from the first query's {f} (a file has one floor)",
                    scene.floor_z
                )))
            }
            _ => floor = Some(scene.floor_z),
        }
        out.push(RustQuery {
            id: q.id,
            boxes: scene.boxes,
            obstacles: scene.obstacles,
            q_init: q.q_init,
            q_goal: q.q_goal,
            straight_line_valid: q.straight_line_valid,
        });
    }
    let file = QueryFile {
        name: name.into(),
        seed,
        robot: "panda".into(),
        floor_z: floor.unwrap_or(NO_FLOOR),
        joint_limits: Vec::new(),
        queries: out,
    };
    py.detach(|| file.write(&path)).map_err(value_error)
}

/// One entry of a results file: the query's id and what its planner returned.
#[pyclass(module = "flashplan", name = "Result", frozen)]
pub struct StoredResult {
    entry: ResultEntry,
}

#[pymethods]
impl StoredResult {
    /// The query's id.
    #[getter]
    fn id(&self) -> u64 {
        self.entry.id
    }

    /// The file's planner.
    #[getter]
    fn planner(&self) -> &str {
        &self.entry.planner
    }

    /// The entry claims a plan.
    #[getter]
    fn success(&self) -> bool {
        self.entry.success
    }

    /// How the call ended.
    #[getter]
    fn status(&self) -> &str {
        &self.entry.status
    }

    /// The verified planner's stage (None for the others).
    #[getter]
    fn stage(&self) -> Option<String> {
        self.entry.stage.clone()
    }

    /// The waypoints, shape (K, 7).
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        path_out(py, &self.entry.path)
    }

    /// The executed curve through the path, None without one.
    #[getter]
    fn curve(&self) -> PyResult<Option<Curve>> {
        if self.entry.path.is_empty() {
            return Ok(None);
        }
        let c: ExecutedCurve = self.entry.executed().map_err(value_error)?;
        Ok(Some(Curve { curve: Arc::new(c) }))
    }

    fn __repr__(&self) -> String {
        format!("Result(id={}, success={}, waypoints={})", self.entry.id, self.entry.success, self.entry.path.len())
    }
}

/// Reads a results file as `flashplan validate --results` does.
#[pyfunction]
pub fn load_results(py: Python<'_>, path: PathBuf) -> PyResult<Vec<StoredResult>> {
    let entries = py.detach(|| read_results(&path)).map_err(|e| file_error(&path, e.to_string()))?;
    Ok(entries.into_iter().map(|entry| StoredResult { entry }).collect())
}

/// Writes plans as a results file in the format `flashplan plan` writes (readable by
/// `flashplan validate --results` and `timing`), whole or not at all; `ids` default to 0..N,
/// `deadline` and `seed` go into the summary.
#[pyfunction]
#[pyo3(signature = (path, plans, ids = None, queries = "", robot = None, deadline = 0.002, seed = 0))]
#[allow(clippy::too_many_arguments)]
pub fn save_results(
    py: Python<'_>,
    path: PathBuf,
    plans: Vec<Bound<'_, Plan>>,
    ids: Option<Vec<u64>>,
    queries: &str,
    robot: Option<&Robot>,
    deadline: f64,
    seed: u64,
) -> PyResult<()> {
    let ids = ids.unwrap_or_else(|| (0..plans.len() as u64).collect());
    if ids.len() != plans.len() {
        return Err(PyValueError::new_err(format!("{} ids for {} plans", ids.len(), plans.len())));
    }
    let results: Vec<(u64, flashplan::planning::PlanResult)> =
        ids.iter().zip(&plans).map(|(id, p)| (*id, p.get().result.clone())).collect();
    let planner = results.first().map(|(_, r)| r.planner.clone()).unwrap_or_default();
    let model = robot.map_or_else(default_robot, |r| Ok(r.model.clone()))?;
    let file = ResultsFile {
        planner: planner.clone(),
        queries: queries.into(),
        summary: RunSummary::of(&planner, &results, deadline, seed, false, &model),
        results: results.iter().map(|(id, r)| ResultRecord::of(*id, r)).collect(),
    };
    let text = serde_json::to_string_pretty(&file).map_err(value_error)?;
    py.detach(|| flashplan::scene::io::write_atomic(&path, text.as_bytes()))
        .map_err(|e| PyValueError::new_err(format!("cannot write {}: {e}", path.display())))
}

/// An expert dataset (`flashplan dataset generate`): its samples as arrays and its meta.
#[pyclass(module = "flashplan", frozen)]
pub struct Dataset {
    samples: Vec<Sample>,
    meta: Meta,
}

#[pymethods]
impl Dataset {
    fn __len__(&self) -> usize {
        self.samples.len()
    }

    /// Query ids, shape (N,).
    #[getter]
    fn id<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_vec(py, self.samples.iter().map(|s| s.id).collect())
    }

    /// Split of each sample: "train", "val" or "test".
    #[getter]
    fn split(&self) -> Vec<String> {
        self.samples.iter().map(|s| crate::planning::snake(s.split)).collect()
    }

    /// The expert solved the query, shape (N,).
    #[getter]
    fn feasible<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.samples.iter().map(|s| s.feasible).collect())
    }

    /// Context tensors, shape (N, 8, 7), float32.
    #[getter]
    fn context<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let flat: Vec<f32> = self.samples.iter().flat_map(|s| s.context.iter().flatten().copied()).collect();
        Array3::from_shape_vec((self.samples.len(), CONTEXT_ROWS, DOF), flat)
            .expect("shape")
            .into_pyarray(py)
            .into_any()
    }

    /// Occupancy grids, shape (N, 64, 64), float32.
    #[getter]
    fn grid<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let flat: Vec<f32> = self.samples.iter().flat_map(|s| s.grid.iter().copied()).collect();
        Array3::from_shape_vec((self.samples.len(), GRID, GRID), flat).expect("shape").into_pyarray(py).into_any()
    }

    /// Label times s_i, shape (N, 8).
    #[getter]
    fn s<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let flat: Vec<f32> = self.samples.iter().flat_map(|s| s.s).collect();
        Array2::from_shape_vec((self.samples.len(), N_POINTS), flat).expect("shape").into_pyarray(py).into_any()
    }

    /// Label paths, shape (N, 8, 7).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let flat: Vec<f64> = self.samples.iter().flat_map(|s| s.q.iter().flatten().copied()).collect();
        Array3::from_shape_vec((self.samples.len(), N_POINTS, DOF), flat).expect("shape").into_pyarray(py).into_any()
    }

    /// Starts, shape (N, 7).
    #[getter]
    fn q_init<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &self.samples.iter().map(|s| s.q_init).collect::<Vec<_>>(), false)
    }

    /// Goals, shape (N, 7).
    #[getter]
    fn q_goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        joints_out(py, &self.samples.iter().map(|s| s.q_goal).collect::<Vec<_>>(), false)
    }

    /// Each sample's scene (the dataset's floor).
    #[getter]
    fn scenes(&self, py: Python<'_>) -> PyResult<Vec<Py<Scene>>> {
        let floor = self.meta.floor_z;
        self.samples
            .iter()
            .map(|s| {
                Py::new(
                    py,
                    Scene::of(flashplan::scene::Scene {
                        boxes: s.boxes.clone(),
                        obstacles: Vec::new(),
                        floor_z: floor,
                    }),
                )
            })
            .collect()
    }

    /// meta.json as a dict.
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json_text(py, &serde_json::to_string(&self.meta).map_err(value_error)?)
    }

    /// The samples at `indices`, in that order (the same meta).
    fn subset(&self, indices: Vec<usize>) -> PyResult<Dataset> {
        let samples = indices
            .iter()
            .map(|&i| {
                self.samples.get(i).cloned().ok_or_else(|| {
                    PyValueError::new_err(format!("index {i} out of range (the dataset has {})", self.samples.len()))
                })
            })
            .collect::<PyResult<_>>()?;
        Ok(Dataset { samples, meta: self.meta.clone() })
    }

    /// Writes the dataset (dataset.safetensors + meta.json) into `dir`, as `flashplan dataset
    /// generate` does.
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        py.detach(|| write(&dir, &self.samples, &self.meta)).map_err(value_error)
    }
}

/// Reads an expert dataset directory (dataset.safetensors + meta.json).
#[pyfunction]
pub fn load_dataset(py: Python<'_>, dir: PathBuf) -> PyResult<Dataset> {
    let (samples, meta) =
        py.detach(|| read(&dir)).map_err(|e| file_error(&dir.join("dataset.safetensors"), e.to_string()))?;
    Ok(Dataset { samples, meta })
}
