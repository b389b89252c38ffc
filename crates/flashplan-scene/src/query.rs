//! The query file format of SPEC 2, used by every command that takes queries:
//! `{"name", "seed", "robot": "panda", "floor_z", "joint_limits": [[lo, hi] x 7],
//!   "queries": [{"id", "boxes": [{"center", "size"}], "obstacles": [...], "q_init", "q_goal"}]}`;
//! `floor_z` may be `null` (no floor) and `obstacles` (format v2, [`crate::obstacle`]) left out.
//! Unknown fields are ignored; malformed files get an error naming the query and field.
use std::collections::HashSet;
use std::path::Path;

use flashplan_robot::{JointVector, DOF};
use serde::Serialize;
use serde_json::Value;
use thiserror::Error;

use crate::obstacle::Obstacle;
use crate::scene::{AlignedBox, Scene, NO_FLOOR};

/// One planning query: a scene's boxes plus start and goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Query {
    /// The query's id (unique in its file).
    pub id: u64,
    /// The scene's axis-aligned boxes.
    pub boxes: Vec<AlignedBox>,
    /// Its other obstacles (format v2).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
    /// Start configuration.
    pub q_init: JointVector,
    /// Goal configuration.
    pub q_goal: JointVector,
    /// A reference checker's verdict on the straight line q_init -> q_goal, where the file
    /// records one (VAMP's, in the dev set and MotionBenchMaker's files).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub straight_line_valid: Option<bool>,
}

impl Query {
    /// The query's scene with the file's floor.
    pub fn scene(&self, floor_z: f64) -> Scene {
        Scene { boxes: self.boxes.clone(), obstacles: self.obstacles.clone(), floor_z }
    }
}

/// A whole query file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QueryFile {
    /// The generator or source (e.g. `random-boxes-v1`).
    pub name: String,
    /// The generator's seed.
    pub seed: u64,
    /// The robot the queries are for (e.g. `panda`).
    pub robot: String,
    /// Height of the floor's top face (m), shared by every query; [`NO_FLOOR`] (written
    /// `null`) without a floor.
    pub floor_z: f64,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    /// The joint limits the configurations were drawn in (lower, upper; empty: the robot's).
    pub joint_limits: Vec<[f64; 2]>,
    /// The queries.
    pub queries: Vec<Query>,
}

#[derive(Debug, Error, PartialEq)]
/// Why a query file cannot be read or written.
pub enum QueryFileError {
    /// The file cannot be read or written.
    #[error("cannot read {path}: {problem}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        problem: String,
    },
    #[error("malformed JSON: {0}")]
    /// Not JSON.
    Json(String),
    /// A field is missing or invalid.
    #[error("{path}: {problem}")]
    Field {
        /// The JSON path of the field (e.g. `queries[3].q_init`).
        path: String,
        /// What is wrong with it.
        problem: String,
    },
}

fn field_err(path: impl Into<String>, problem: impl Into<String>) -> QueryFileError {
    QueryFileError::Field { path: path.into(), problem: problem.into() }
}

/// A finite number, or what is wrong with `v`.
fn number(v: &Value) -> Result<f64, String> {
    let x = v.as_f64().ok_or_else(|| format!("expected a number, got {v}"))?;
    if !x.is_finite() {
        return Err("must be finite".into());
    }
    Ok(x)
}

/// N finite numbers; `path` names the field in an error. It is built only then: formatting
/// every field's path up front was ~60 % of loading a query file.
fn numbers<const N: usize>(v: Option<&Value>, path: impl Fn() -> String) -> Result<[f64; N], QueryFileError> {
    let v = v.ok_or_else(|| field_err(path(), "missing"))?;
    let arr = v.as_array().ok_or_else(|| field_err(path(), format!("expected a list of {N} numbers")))?;
    if arr.len() != N {
        return Err(field_err(path(), format!("expected {N} numbers, got {}", arr.len())));
    }
    let mut out = [0.0; N];
    for (i, x) in arr.iter().enumerate() {
        out[i] = number(x).map_err(|problem| field_err(format!("{}[{i}]", path()), problem))?;
    }
    Ok(out)
}

/// Parses one box object, naming `path` in errors.
pub fn parse_box(v: &Value, path: &str) -> Result<AlignedBox, QueryFileError> {
    if !v.is_object() {
        return Err(field_err(path, "expected an object with center and size"));
    }
    let b = AlignedBox {
        center: numbers::<3>(v.get("center"), || format!("{path}.center"))?,
        size: numbers::<3>(v.get("size"), || format!("{path}.size"))?,
    };
    b.check().map_err(|p| field_err(path, p))?;
    Ok(b)
}

/// Parses one obstacle of format v2 (`type` box, cylinder, capsule or sphere), naming `path`
/// and the field in errors.
pub fn parse_obstacle(v: &Value, path: &str) -> Result<Obstacle, QueryFileError> {
    if !v.is_object() {
        return Err(field_err(path, "expected an object with a type"));
    }
    let o: Obstacle = serde_json::from_value(v.clone()).map_err(|e| field_err(path, e.to_string()))?;
    o.check().map_err(|p| field_err(path, p))?;
    Ok(o)
}

impl QueryFile {
    /// Reads and validates a query file (every field checked, errors name the JSON path).
    pub fn from_path(path: &Path) -> Result<QueryFile, QueryFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| QueryFileError::Io { path: path.display().to_string(), problem: e.to_string() })?;
        Self::from_json(&text)
    }

    /// Parses and validates the text of a query file.
    pub fn from_json(text: &str) -> Result<QueryFile, QueryFileError> {
        if text.trim().is_empty() {
            return Err(QueryFileError::Json("the file is empty".into()));
        }
        let root: Value = serde_json::from_str(text).map_err(|e| QueryFileError::Json(e.to_string()))?;
        let obj = root.as_object().ok_or_else(|| field_err("(root)", "expected a JSON object"))?;
        let name = match obj.get("name") {
            None => String::new(),
            Some(v) => v.as_str().ok_or_else(|| field_err("name", "expected a string"))?.to_string(),
        };
        let seed = match obj.get("seed") {
            None => 0,
            Some(v) => v.as_u64().ok_or_else(|| field_err("seed", "expected a non-negative integer"))?,
        };
        let robot = match obj.get("robot") {
            None => "panda".to_string(),
            Some(v) => v.as_str().ok_or_else(|| field_err("robot", "expected a string"))?.to_string(),
        };
        if robot != "panda" {
            return Err(field_err("robot", format!("unsupported robot `{robot}` (only `panda`)")));
        }
        let floor_z = match obj.get("floor_z") {
            None => return Err(field_err("floor_z", "missing")),
            Some(Value::Null) => NO_FLOOR,
            Some(v) => number(v).map_err(|problem| field_err("floor_z", problem))?,
        };
        let joint_limits = match obj.get("joint_limits") {
            None => Vec::new(),
            Some(v) => {
                let arr = v.as_array().ok_or_else(|| field_err("joint_limits", "expected 7 [lo, hi] pairs"))?;
                if arr.len() != DOF {
                    return Err(field_err("joint_limits", format!("expected {DOF} pairs, got {}", arr.len())));
                }
                let mut out = Vec::new();
                for (i, p) in arr.iter().enumerate() {
                    let path = format!("joint_limits[{i}]");
                    let pair = numbers::<2>(Some(p), || path.clone())?;
                    if pair[0] >= pair[1] {
                        return Err(field_err(path, "lower must be below upper"));
                    }
                    out.push(pair);
                }
                out
            }
        };
        let list = obj
            .get("queries")
            .ok_or_else(|| field_err("queries", "missing"))?
            .as_array()
            .ok_or_else(|| field_err("queries", "expected a list"))?;
        if list.is_empty() {
            return Err(field_err("queries", "the list is empty"));
        }
        let mut queries = Vec::with_capacity(list.len());
        let mut ids = HashSet::new();
        for (i, q) in list.iter().enumerate() {
            let at = format!("queries[{i}]");
            if !q.is_object() {
                return Err(field_err(at, "expected an object"));
            }
            let id = q
                .get("id")
                .ok_or_else(|| field_err(format!("{at}.id"), "missing"))?
                .as_u64()
                .ok_or_else(|| field_err(format!("{at}.id"), "expected a non-negative integer"))?;
            let at = format!("{at} (id {id})");
            if !ids.insert(id) {
                return Err(field_err(format!("{at}.id"), "duplicate id"));
            }
            let boxes = match q.get("boxes") {
                None => Vec::new(),
                Some(v) => {
                    let arr = v.as_array().ok_or_else(|| field_err(format!("{at}.boxes"), "expected a list"))?;
                    arr.iter()
                        .enumerate()
                        .map(|(k, b)| parse_box(b, &format!("{at}.boxes[{k}]")))
                        .collect::<Result<Vec<_>, _>>()?
                }
            };
            let obstacles = match q.get("obstacles") {
                None | Some(Value::Null) => Vec::new(),
                Some(v) => {
                    let arr = v.as_array().ok_or_else(|| field_err(format!("{at}.obstacles"), "expected a list"))?;
                    arr.iter()
                        .enumerate()
                        .map(|(k, o)| parse_obstacle(o, &format!("{at}.obstacles[{k}]")))
                        .collect::<Result<Vec<_>, _>>()?
                }
            };
            queries.push(Query {
                id,
                boxes,
                obstacles,
                q_init: numbers::<DOF>(q.get("q_init"), || format!("{at}.q_init"))?,
                q_goal: numbers::<DOF>(q.get("q_goal"), || format!("{at}.q_goal"))?,
                straight_line_valid: match q.get("straight_line_valid") {
                    None | Some(Value::Null) => None,
                    Some(v) => Some(
                        v.as_bool()
                            .ok_or_else(|| field_err(format!("{at}.straight_line_valid"), "expected true or false"))?,
                    ),
                },
            });
        }
        Ok(QueryFile { name, seed, robot, floor_z, joint_limits, queries })
    }

    /// `robot` with the file's `joint_limits` (the robot itself when the file gives none):
    /// the limits its configurations were drawn in, which the checker and the planners honour.
    pub fn robot_for(
        &self,
        robot: &flashplan_robot::RobotModel,
    ) -> Result<flashplan_robot::RobotModel, flashplan_robot::RobotError> {
        if self.joint_limits.is_empty() {
            return Ok(robot.clone());
        }
        robot.with_position_limits(&self.joint_limits)
    }

    /// The file as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("query files always serialize")
    }

    /// Writes the file as JSON (whole or not at all).
    pub fn write(&self, path: &Path) -> Result<(), QueryFileError> {
        crate::io::write_atomic(path, self.to_json().as_bytes())
            .map_err(|e| QueryFileError::Io { path: path.display().to_string(), problem: e.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> String {
        r#"{"name": "t", "seed": 1, "robot": "panda", "floor_z": -0.031, "extra": 5,
            "queries": [{"id": 3, "boxes": [{"center": [0.5, 0, 0.3], "size": [0.1, 0.1, 0.1]}],
                         "q_init": [0, 0, 0, -1.5, 0, 1.5, 0], "q_goal": [0.1, 0, 0, -1.5, 0, 1.5, 0],
                         "straight_line_valid": true}]}"#
            .to_string()
    }

    fn err_of(text: &str) -> String {
        QueryFile::from_json(text).unwrap_err().to_string()
    }

    #[test]
    fn parses_and_round_trips_ignoring_unknown_fields() {
        let f = QueryFile::from_json(&good()).unwrap();
        assert_eq!(f.queries.len(), 1);
        assert_eq!(f.queries[0].id, 3);
        assert_eq!(f.queries[0].boxes[0].size, [0.1, 0.1, 0.1]);
        let back = QueryFile::from_json(&f.to_json()).unwrap();
        assert_eq!(back, f);
    }

    #[test]
    fn errors_name_the_query_and_field() {
        let e = err_of(&good().replace("\"q_init\": [0, 0, 0, -1.5, 0, 1.5, 0]", "\"q_init\": [0, 0, 0]"));
        assert!(e.contains("queries[0] (id 3).q_init") && e.contains("expected 7 numbers, got 3"), "{e}");
        let e = err_of(&good().replace("[0.1, 0.1, 0.1]", "[0.1, -0.1, 0.1]"));
        assert!(e.contains("queries[0] (id 3).boxes[0]") && e.contains("size"), "{e}");
        let e = err_of(&good().replace("[0.1, 0.1, 0.1]", "[0.1, 0, 0.1]"));
        assert!(e.contains("boxes[0]") && e.contains("> 0"), "{e}");
        let e = err_of(&good().replace("\"q_goal\": [0.1,", "\"q_goal\": [\"a\","));
        assert!(e.contains("q_goal[0]") && e.contains("expected a number"), "{e}");
        let e = err_of(&good().replace("\"floor_z\": -0.031,", ""));
        assert!(e.contains("floor_z") && e.contains("missing"), "{e}");
        let e = err_of(&good().replace("\"id\": 3", "\"id\": -3"));
        assert!(e.contains("queries[0].id"), "{e}");
    }

    #[test]
    fn rejects_nan_empty_and_malformed_json() {
        assert!(err_of("").contains("empty"));
        assert!(err_of("{\"queries\": [").contains("malformed JSON"));
        // JSON has no NaN literal; a file that writes one is malformed, not silently accepted.
        assert!(err_of(&good().replace("-0.031", "NaN")).contains("malformed JSON"));
        let huge = good().replace("-0.031", "1e400");
        assert!(QueryFile::from_json(&huge).is_err(), "1e400 overflows to inf and must be rejected");
        let empty = r#"{"floor_z": 0, "queries": []}"#;
        assert!(err_of(empty).contains("empty"));
    }
}

/// One query's verdicts (a line of `flashplan validate`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QueryVerdict {
    /// The query.
    pub id: u64,
    /// q_init is collision-free and within the limits.
    pub q_init_valid: bool,
    /// q_goal is.
    pub q_goal_valid: bool,
    /// Both are, and so is the straight line between them.
    pub straight_line_valid: bool,
    /// Configurations outside the limits, named (none for a valid query).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<String>,
}

/// Every query of `file` checked with `checker` (its scene set per query): the two ends and
/// the straight line at the checker's resolution.
pub fn query_verdicts(file: &QueryFile, checker: &mut crate::CollisionChecker) -> Vec<QueryVerdict> {
    let robot = checker.robot().clone();
    file.queries
        .iter()
        .map(|q| {
            checker.set_scene(&q.scene(file.floor_z));
            let errors = [("q_init", &q.q_init), ("q_goal", &q.q_goal)]
                .iter()
                .filter_map(|(field, v)| {
                    robot.check_configuration(field, v).err().map(|e| format!("query {}: {e}", q.id))
                })
                .collect();
            let (init, goal) = (checker.is_valid(&q.q_init), checker.is_valid(&q.q_goal));
            let line = init && goal && checker.is_interior_valid(&q.q_init, &q.q_goal);
            QueryVerdict { id: q.id, q_init_valid: init, q_goal_valid: goal, straight_line_valid: line, errors }
        })
        .collect()
}

/// The `summary` line of `flashplan validate`: how many of the verdicts hold.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VerdictSummary {
    /// Queries checked.
    pub queries: usize,
    /// Of those, with a valid start.
    pub q_init_valid: usize,
    /// With a valid goal.
    pub q_goal_valid: usize,
    /// With a valid straight line.
    pub straight_line_valid: usize,
    /// The robot's end effector.
    pub end_effector: &'static str,
    /// Its limit profile.
    pub limits: &'static str,
    /// The floor's height (m).
    pub floor_z: f64,
    /// The motion checks' resolution (rad).
    pub motion_resolution_rad: f64,
}

impl VerdictSummary {
    /// The counts of `verdicts`, checked with `checker` on a file with floor `floor_z`.
    pub fn of(verdicts: &[QueryVerdict], checker: &crate::CollisionChecker, floor_z: f64) -> VerdictSummary {
        let count = |f: fn(&QueryVerdict) -> bool| verdicts.iter().filter(|v| f(v)).count();
        VerdictSummary {
            queries: verdicts.len(),
            q_init_valid: count(|v| v.q_init_valid),
            q_goal_valid: count(|v| v.q_goal_valid),
            straight_line_valid: count(|v| v.straight_line_valid),
            end_effector: checker.robot().end_effector.name(),
            limits: checker.robot().limit_profile.name(),
            floor_z,
            motion_resolution_rad: checker.resolution(),
        }
    }
}
