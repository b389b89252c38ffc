//! MotionBenchMaker, the field's Panda benchmark (7 families x 100 problems of rotated boxes and
//! capsules, no floor, the Panda with the Franka hand): every planner on each family's query
//! file beside VAMP's RRT-Connect figures recorded on this machine kind. The files are another
//! project's public data, read from their directory (`../shared/reference/mbm`), never copied.
use std::collections::BTreeMap;
use std::path::Path;

use flashplan_planning::progress::Progress;
use flashplan_planning::results::{plan_queries, Distribution, PlanFileError};
use flashplan_planning::{PlanRequest, QueryPlanner};
use flashplan_robot::RobotModel;
use flashplan_scene::{QueryFile, QueryFileError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The families, in MotionBenchMaker's order.
pub const FAMILIES: [&str; 7] =
    ["bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick"];

/// VAMP's figures' file in the reference directory.
pub const VAMP_SUMMARY: &str = "vamp_rrtc_mbm-summary.json";

/// VAMP's per-problem times in the reference directory.
pub const VAMP_CSV: &str = "vamp_rrtc_mbm.csv";

/// Why the benchmark cannot run.
#[derive(Debug, Error)]
pub enum MbmError {
    /// A family's query file.
    #[error("{family}: {source}")]
    Queries {
        /// The family.
        family: String,
        /// What is wrong with its file.
        source: QueryFileError,
    },
    /// VAMP's summary cannot be read.
    #[error("{path}: {problem}")]
    Vamp {
        /// The file.
        path: String,
        /// What is wrong with it.
        problem: String,
    },
    /// Planning a family failed.
    #[error("{family}: {source}")]
    Plan {
        /// The family.
        family: String,
        /// The planner's error.
        source: PlanFileError,
    },
}

/// VAMP's RRT-Connect on one family with its default settings: the median over its rounds of
/// each round's figure (its percentiles interpolate linearly, as numpy does).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VampFigures {
    /// Problems in the family's file.
    pub problems: usize,
    /// Solved (VAMP is deterministic: the same in every round).
    pub solved: usize,
    /// Planning time over the solved problems (us, VAMP's own timer).
    pub median_us: f64,
    /// 90th percentile (us).
    pub p90_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Slowest (us).
    pub max_us: f64,
}

#[derive(Deserialize)]
struct Summary {
    per_family: BTreeMap<String, BTreeMap<String, serde_json::Value>>,
}

#[derive(Deserialize)]
struct Round {
    n: usize,
    solved: usize,
    us: Percentiles,
}

#[derive(Deserialize)]
struct Percentiles {
    median: f64,
    p90: f64,
    p99: f64,
    max: f64,
}

/// VAMP's default-setting figures per family from the text of [`VAMP_SUMMARY`].
pub fn read_vamp_summary(text: &str, path: &str) -> Result<BTreeMap<String, VampFigures>, MbmError> {
    let bad = |problem: String| MbmError::Vamp { path: path.into(), problem };
    let summary: Summary = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut out = BTreeMap::new();
    for (family, settings) in summary.per_family {
        let rounds = settings.get("default").ok_or_else(|| bad(format!("{family}: no default setting")))?;
        let rounds: Vec<Round> = serde_json::from_value(rounds.clone()).map_err(|e| bad(format!("{family}: {e}")))?;
        if rounds.is_empty() {
            return Err(bad(format!("{family}: no rounds")));
        }
        let figures = VampFigures {
            problems: rounds[0].n,
            solved: rounds[0].solved,
            median_us: median(rounds.iter().map(|r| r.us.median).collect()),
            p90_us: median(rounds.iter().map(|r| r.us.p90).collect()),
            p99_us: median(rounds.iter().map(|r| r.us.p99).collect()),
            max_us: median(rounds.iter().map(|r| r.us.max).collect()),
        };
        out.insert(family, figures);
    }
    Ok(out)
}

/// One planner on one family.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyResult {
    /// The family.
    pub family: String,
    /// The planner.
    pub planner: String,
    /// Problems planned.
    pub problems: usize,
    /// Of those, solved.
    pub solved: usize,
    /// Solved answers whose executed curve fails the dense check at the checker's resolution.
    pub invalid: usize,
    /// Solved answers whose executed curve is certified collision-free in continuous time.
    pub certified: usize,
    /// Planning time over the solved ones (us, nearest rank).
    pub latency: Distribution,
    /// VAMP's figures on the family (None where the summary lacks it).
    pub vamp: Option<VampFigures>,
    /// Our median / VAMP's.
    pub median_over_vamp: Option<f64>,
    /// Our p99 / VAMP's.
    pub p99_over_vamp: Option<f64>,
    /// The solved problems' planning times (us), for the plot.
    #[serde(skip)]
    pub solved_times_us: Vec<f64>,
}

/// `flashplan bench mbm`'s report.
#[derive(Debug, Clone, Serialize)]
pub struct MbmBench {
    /// The robot's end effector (MotionBenchMaker's is the Franka hand).
    pub end_effector: &'static str,
    /// Time limit per problem (s).
    pub time_limit_s: Option<f64>,
    /// Problem k of a family plans with seed + k.
    pub seed: u64,
    /// Per family and planner.
    pub results: Vec<FamilyResult>,
    /// VAMP's solved problems' times per family (us; default settings, round 1), for the plot.
    #[serde(skip)]
    pub vamp_times_us: BTreeMap<String, Vec<f64>>,
}

/// VAMP's solved problems' planning times (us) per family, default settings, round 1, from
/// the text of [`VAMP_CSV`] (`family,id,...,setting,round,solved,nanoseconds,...`).
pub fn read_vamp_times(text: &str, path: &str) -> Result<BTreeMap<String, Vec<f64>>, MbmError> {
    let bad = |problem: String| MbmError::Vamp { path: path.into(), problem };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| bad("empty".into()))?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or_else(|| bad(format!("no column {name}")));
    let (family, setting, round, solved, ns) =
        (col("family")?, col("setting")?, col("round")?, col("solved")?, col("nanoseconds")?);
    let mut out: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let get = |k: usize| f.get(k).copied().ok_or_else(|| bad(format!("line {}: too few fields", i + 2)));
        if get(setting)? != "default" || get(round)? != "1" || get(solved)? != "True" {
            continue;
        }
        let t: f64 = get(ns)?.parse().map_err(|_| bad(format!("line {}: nanoseconds", i + 2)))?;
        out.entry(get(family)?.to_string()).or_default().push(t / 1e3);
    }
    Ok(out)
}

/// Plans every family of `dir` with every planner (each family's joint limits honoured), and
/// puts VAMP's recorded figures beside each row; `progress` advances per problem.
pub fn run_mbm_bench(
    dir: &Path,
    planners: &mut [(String, Box<dyn QueryPlanner>)],
    robot: &RobotModel,
    request: &PlanRequest,
    progress: &mut dyn Progress,
) -> Result<MbmBench, MbmError> {
    let path = dir.join(VAMP_SUMMARY);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| MbmError::Vamp { path: path.display().to_string(), problem: e.to_string() })?;
    let vamp = read_vamp_summary(&text, &path.display().to_string())?;
    let csv = dir.join(VAMP_CSV);
    let text = std::fs::read_to_string(&csv)
        .map_err(|e| MbmError::Vamp { path: csv.display().to_string(), problem: e.to_string() })?;
    let vamp_times_us = read_vamp_times(&text, &csv.display().to_string())?;
    let mut results = Vec::new();
    for family in FAMILIES {
        let file = QueryFile::from_path(&dir.join(format!("{family}.json")))
            .map_err(|source| MbmError::Queries { family: family.into(), source })?;
        for (name, planner) in planners.iter_mut() {
            let answers = plan_queries(planner.as_mut(), robot, &file, request, false, progress)
                .map_err(|source| MbmError::Plan { family: family.into(), source })?;
            let (invalid, certified) =
                audit(robot, &file, &answers).map_err(|source| MbmError::Plan { family: family.into(), source })?;
            let times: Vec<f64> = answers.iter().filter(|(_, r)| r.success).map(|(_, r)| r.planning_time_us).collect();
            let latency = Distribution::of(&times);
            let v = vamp.get(family).copied();
            results.push(FamilyResult {
                family: family.into(),
                planner: name.clone(),
                problems: answers.len(),
                solved: times.len(),
                invalid,
                certified,
                latency,
                vamp: v,
                median_over_vamp: v.map(|v| latency.median_us / v.median_us),
                p99_over_vamp: v.map(|v| latency.p99_us / v.p99_us),
                solved_times_us: times,
            });
        }
    }
    let time_limit_s = request.termination.time_limit.map(|t| t.as_secs_f64());
    Ok(MbmBench { end_effector: robot.end_effector.name(), time_limit_s, seed: request.seed, results, vamp_times_us })
}

/// Of the solved `answers` to `file`'s queries: how many executed curves fail the dense check
/// (invalid) and how many are certified in continuous time.
fn audit(
    robot: &RobotModel,
    file: &QueryFile,
    answers: &[(u64, flashplan_planning::PlanResult)],
) -> Result<(usize, usize), PlanFileError> {
    let scene_error = |id: u64| move |source| PlanFileError::Scene { id, source };
    let mut checker = flashplan_scene::CollisionChecker::for_file(robot, file)
        .map_err(scene_error(file.queries.first().map_or(0, |q| q.id)))?;
    let (mut invalid, mut certified) = (0, 0);
    for (q, (_, r)) in file.queries.iter().zip(answers).filter(|(_, (_, r))| r.success) {
        checker.set_scene(&q.scene(file.floor_z));
        match r.executed() {
            Ok(curve) => {
                invalid += !curve.is_valid(&checker) as usize;
                certified += curve.is_certified(&checker) as usize;
            }
            Err(_) => invalid += 1,
        }
    }
    Ok((invalid, certified))
}

impl MbmBench {
    /// One line per family and planner (mbm.csv).
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "family,planner,problems,solved,invalid,certified,median_us,p90_us,p99_us,max_us,vamp_solved,vamp_median_us,vamp_p99_us,vamp_max_us,median_over_vamp,p99_over_vamp\n",
        );
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_default();
        for r in &self.results {
            let l = &r.latency;
            out.push_str(&format!(
                "{},{},{},{},{},{},{:.1},{:.1},{:.1},{:.1},{},{},{},{},{},{}\n",
                r.family,
                r.planner,
                r.problems,
                r.solved,
                r.invalid,
                r.certified,
                l.median_us,
                l.p90_us,
                l.p99_us,
                l.max_us,
                r.vamp.map(|v| v.solved.to_string()).unwrap_or_default(),
                opt(r.vamp.map(|v| v.median_us)),
                opt(r.vamp.map(|v| v.p99_us)),
                opt(r.vamp.map(|v| v.max_us)),
                opt(r.median_over_vamp),
                opt(r.p99_over_vamp),
            ));
        }
        out
    }
}

/// The joint limits of MotionBenchMaker's problems: the Panda's published hard limits (its
/// URDF's, to 4 decimals), slightly wider than the parameter sheet's on joint 4 and 6. Joint
/// 4's lower limit is -3.1416 as the files write it, not pi.
#[allow(clippy::approx_constant)]
pub const MBM_JOINT_LIMITS: [[f64; 2]; 7] = [
    [-2.9671, 2.9671],
    [-1.8326, 1.8326],
    [-2.9671, 2.9671],
    [-3.1416, 0.0873],
    [-2.9671, 2.9671],
    [-0.0873, 3.8223],
    [-2.9671, 2.9671],
];

/// Why a MotionBenchMaker problem cannot be imported.
#[derive(Debug, Error)]
pub enum ImportError {
    /// A file cannot be read.
    #[error("cannot read {path}: {problem}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        problem: String,
    },
    /// A file that is not the YAML MotionBenchMaker writes, or lacks a field.
    #[error("{path}: {problem}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong (the field named).
        problem: String,
    },
    /// The robot's collision model was rejected.
    #[error("collision model: {0}")]
    Collision(String),
}

fn read_text(path: &Path) -> Result<String, ImportError> {
    std::fs::read_to_string(path)
        .map_err(|e| ImportError::Io { path: path.display().to_string(), problem: e.to_string() })
}

/// The first YAML document of `text` (read from `path`, named in errors).
fn parse_yaml(text: &str, path: &str) -> Result<yaml_rust2::Yaml, ImportError> {
    let format = |problem: String| ImportError::Format { path: path.to_string(), problem };
    let mut docs = yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| format(e.to_string()))?;
    if docs.is_empty() {
        return Err(format("no YAML document".into()));
    }
    Ok(docs.swap_remove(0))
}

/// A number of the YAML (integers included: MoveIt writes `0` for 0.0).
fn number(y: &yaml_rust2::Yaml) -> Option<f64> {
    y.as_f64().or_else(|| y.as_i64().map(|i| i as f64))
}

fn numbers<const N: usize>(y: &yaml_rust2::Yaml, what: &str, path: &str) -> Result<[f64; N], ImportError> {
    let bad = || ImportError::Format { path: path.to_string(), problem: format!("{what}: expected {N} numbers") };
    let v = y.as_vec().ok_or_else(bad)?;
    let nums: Vec<f64> = v.iter().map(number).collect::<Option<_>>().ok_or_else(bad)?;
    nums.try_into().map_err(|_| bad())
}

/// The obstacles of a MoveIt planning-scene file, as VAMP's evaluation checks them: boxes as
/// boxes, cylinders as capsules (radius r, segment length = the cylinder's length), except in
/// the `box` family, where a cylinder is the box (2r, 2r, length); spheres as spheres.
/// Quaternions keep MoveIt's values, their sign flipped where w < 0. In VAMP's order: the
/// cylinders' shapes first, then the boxes, then the spheres, each in the file's order.
pub fn scene_obstacles(path: &Path, family: &str) -> Result<Vec<flashplan_scene::Obstacle>, ImportError> {
    scene_obstacles_from_yaml(&read_text(path)?, &path.display().to_string(), family)
}

/// [`scene_obstacles`] of a planning-scene file's text (`path` names it in errors).
pub fn scene_obstacles_from_yaml(
    text: &str,
    path: &str,
    family: &str,
) -> Result<Vec<flashplan_scene::Obstacle>, ImportError> {
    use flashplan_scene::Obstacle;
    let doc = parse_yaml(text, path)?;
    let format = |problem: String| ImportError::Format { path: path.to_string(), problem };
    let objects =
        doc["world"]["collision_objects"].as_vec().ok_or_else(|| format("world.collision_objects: missing".into()))?;
    let (mut cylinders, mut boxes, mut spheres) = (Vec::new(), Vec::new(), Vec::new());
    for (i, object) in objects.iter().enumerate() {
        let at = format!("world.collision_objects[{i}]");
        let primitives = object["primitives"].as_vec().ok_or_else(|| format(format!("{at}.primitives: missing")))?;
        let poses =
            object["primitive_poses"].as_vec().ok_or_else(|| format(format!("{at}.primitive_poses: missing")))?;
        if primitives.len() != poses.len() {
            return Err(format(format!("{at}: {} primitives but {} poses", primitives.len(), poses.len())));
        }
        for (k, (p, pose)) in primitives.iter().zip(poses).enumerate() {
            let at = format!("{at}.primitives[{k}]");
            let center: [f64; 3] = numbers(&pose["position"], &format!("{at} position"), path)?;
            let mut q: [f64; 4] = numbers(&pose["orientation"], &format!("{at} orientation"), path)?;
            if q[3] < 0.0 {
                q = q.map(|v| if v == 0.0 { 0.0 } else { -v });
            }
            let dims = p["dimensions"].as_vec().ok_or_else(|| format(format!("{at}.dimensions: missing")))?;
            let dims: Vec<f64> = dims
                .iter()
                .map(number)
                .collect::<Option<_>>()
                .ok_or_else(|| format(format!("{at}.dimensions: not numbers")))?;
            let (o, list) = match (p["type"].as_str(), dims.as_slice()) {
                (Some("box"), &[x, y, z]) => {
                    (Obstacle::Box { center, size: [x, y, z], quaternion_xyzw: q }, &mut boxes)
                }
                (Some("cylinder"), &[length, radius]) if family == "box" => {
                    let size = [2.0 * radius, 2.0 * radius, length];
                    (Obstacle::Box { center, size, quaternion_xyzw: q }, &mut cylinders)
                }
                (Some("cylinder"), &[length, radius]) => {
                    (Obstacle::Capsule { center, radius, length, quaternion_xyzw: q }, &mut cylinders)
                }
                (Some("sphere"), &[radius]) => (Obstacle::Sphere { center, radius }, &mut spheres),
                (t, d) => return Err(format(format!("{at}: unsupported primitive {t:?} with {} dimensions", d.len()))),
            };
            o.check().map_err(|problem| format(format!("{at}: {problem}")))?;
            list.push(o);
        }
    }
    Ok(cylinders.into_iter().chain(boxes).chain(spheres).collect())
}

/// q_init and q_goal of a MoveIt motion-plan request file: the start state's and the first
/// goal's joint constraints, by joint name (panda_joint1..7).
pub fn request_configurations(
    path: &Path,
) -> Result<(flashplan_robot::JointVector, flashplan_robot::JointVector), ImportError> {
    request_configurations_from_yaml(&read_text(path)?, &path.display().to_string())
}

/// [`request_configurations`] of a request file's text (`path` names it in errors).
pub fn request_configurations_from_yaml(
    text: &str,
    path: &str,
) -> Result<(flashplan_robot::JointVector, flashplan_robot::JointVector), ImportError> {
    let doc = parse_yaml(text, path)?;
    let format = |problem: String| ImportError::Format { path: path.to_string(), problem };
    let joint = |i: usize| format!("panda_joint{}", i + 1);
    let names = doc["start_state"]["joint_state"]["name"]
        .as_vec()
        .ok_or_else(|| format("start_state.joint_state.name: missing".into()))?;
    let positions = doc["start_state"]["joint_state"]["position"]
        .as_vec()
        .ok_or_else(|| format("start_state.joint_state.position: missing".into()))?;
    let mut q_init = [f64::NAN; 7];
    for (n, p) in names.iter().zip(positions) {
        if let Some(i) = (0..7).find(|&i| n.as_str() == Some(joint(i).as_str())) {
            q_init[i] = number(p).ok_or_else(|| format(format!("start_state: {} is not a number", joint(i))))?;
        }
    }
    let constraints = doc["goal_constraints"][0]["joint_constraints"]
        .as_vec()
        .ok_or_else(|| format("goal_constraints[0].joint_constraints: missing".into()))?;
    let mut q_goal = [f64::NAN; 7];
    for c in constraints {
        if let Some(i) = (0..7).find(|&i| c["joint_name"].as_str() == Some(joint(i).as_str())) {
            q_goal[i] = number(&c["position"]).ok_or_else(|| format(format!("goal: {} is not a number", joint(i))))?;
        }
    }
    for (what, q) in [("start_state", &q_init), ("goal_constraints", &q_goal)] {
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(format(format!("{what}: {} missing", joint(i))));
        }
    }
    Ok((q_init, q_goal))
}

/// One family of the unpacked problems archive (`<problems>/<family>_panda/scene%04d.yaml` and
/// `request%04d.yaml`) as a v2 query file: ids are the problem numbers; problems whose start or
/// goal collides with the hand (`robot`) are left out, as VAMP's evaluation leaves them out.
pub fn import_family(problems: &Path, family: &str, robot: &RobotModel) -> Result<QueryFile, ImportError> {
    let dir = problems.join(format!("{family}_panda"));
    let robot = robot.with_position_limits(&MBM_JOINT_LIMITS).map_err(|e| ImportError::Collision(e.to_string()))?;
    let mut ids: Vec<u64> = std::fs::read_dir(&dir)
        .map_err(|e| ImportError::Io { path: dir.display().to_string(), problem: e.to_string() })?
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_prefix("scene")?.strip_suffix(".yaml")?.parse().ok())
        .collect();
    ids.sort_unstable();
    let mut queries = Vec::new();
    for id in ids {
        let obstacles = scene_obstacles(&dir.join(format!("scene{id:04}.yaml")), family)?;
        let (q_init, q_goal) = request_configurations(&dir.join(format!("request{id:04}.yaml")))?;
        let scene = flashplan_scene::Scene { boxes: vec![], obstacles, floor_z: flashplan_scene::NO_FLOOR };
        let checker = flashplan_scene::CollisionChecker::new(&robot, &scene)
            .map_err(|e| ImportError::Collision(e.to_string()))?;
        if !(checker.is_valid(&q_init) && checker.is_valid(&q_goal)) {
            continue;
        }
        let straight_line_valid = Some(checker.is_motion_valid_at_vamp_resolution(&q_init, &q_goal));
        queries.push(flashplan_scene::Query {
            id,
            boxes: vec![],
            obstacles: scene.obstacles,
            q_init,
            q_goal,
            straight_line_valid,
        });
    }
    Ok(QueryFile {
        name: format!("mbm-{family}"),
        seed: 0,
        robot: "panda".into(),
        floor_z: flashplan_scene::NO_FLOOR,
        joint_limits: MBM_JOINT_LIMITS.to_vec(),
        queries,
    })
}
