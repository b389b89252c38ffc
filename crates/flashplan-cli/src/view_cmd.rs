//! `flashplan view`: one query's plan as a self-contained HTML page (`viewer.html`: plain
//! JavaScript on a canvas, no download) that plays the executed curve with the robot's collision
//! spheres, the boxes and the end-effector path, and marks every frame where the robot collides.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;

use clap::Args;
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::{PlanRequest, Stage};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::JointVector;
use flashplan_scene::{CollisionChecker, ContactKind, Query, QueryFile};
use serde_json::{json, Value};

use crate::plan_cmd::{make_planner, termination, LearnedArgs};
use crate::scene_cmd::parse_results;
use crate::RobotArgs;

#[derive(Args)]
pub struct ViewArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Query id (default: the first query, or the first result that claims success).
    #[arg(long)]
    id: Option<u64>,
    /// A results file (`flashplan plan`) holding the plan to show.
    #[arg(long, conflicts_with = "planner")]
    results: Option<PathBuf>,
    /// Plan the query now with this planner (any `flashplan plan --planner` name) instead.
    /// Without --results or --planner the page shows the straight line q_init -> q_goal.
    #[arg(long)]
    planner: Option<String>,
    /// --planner's time limit (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// --planner's seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frames sampled along the executed curve (evenly in its normalized time s).
    #[arg(long, default_value_t = 200)]
    frames: usize,
    /// Output HTML file.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

/// What the page shows: the curve to play (None: no plan, only the two ends) and its caption.
pub struct Shown {
    pub label: String,
    pub curve: Option<ExecutedCurve>,
}

pub fn run(args: ViewArgs) -> CliResult<()> {
    if args.frames < 2 {
        return Err("--frames must be at least 2".into());
    }
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    let results = args.results.as_ref().map(|p| parse_results(p)).transpose()?;
    let id = match (args.id, &results) {
        (Some(id), _) => id,
        (None, Some(entries)) => entries
            .iter()
            .find(|e| e.success)
            .or(entries.first())
            .map(|e| e.id)
            .ok_or("the results file holds no results")?,
        (None, None) => file.queries.first().map(|q| q.id).ok_or("the query file holds no queries")?,
    };
    let query = file
        .queries
        .iter()
        .find(|q| q.id == id)
        .ok_or_else(|| CliError::from(format!("query id {id} is not in {}", args.queries.display())))?;
    let checker = CollisionChecker::new(&robot, &query.scene(file.floor_z))?;
    let shown = if let Some(entries) = &results {
        let e = entries
            .iter()
            .find(|e| e.id == id)
            .ok_or_else(|| CliError::from(format!("query id {id} has no result in the results file")))?;
        // A path without success (the learned planner's "predicted infeasible") is shown too.
        let curve = (!e.path.is_empty()).then(|| e.executed()).transpose()?;
        let planner = if e.planner.is_empty() { "results" } else { &e.planner };
        let status = if e.status.is_empty() { "?" } else { &e.status };
        Shown { label: format!("{planner}: {status}{}", by_stage(e.stage.as_deref())), curve }
    } else if let Some(name) = &args.planner {
        let mut planner = make_planner(name, &args.learned, &robot)?;
        let req = PlanRequest { termination: termination(args.time_limit, None)?, seed: args.seed, simplify: false };
        let r = planner.plan(&checker, &query.q_init, &query.q_goal, &req)?;
        let status = json!(r.status);
        let (status, stage) = (status.as_str().unwrap_or("?"), by_stage(r.stage.map(Stage::name)));
        let label = format!("{name}: {status}{stage} in {:.0} us", r.planning_time_us);
        Shown { label, curve: (!r.path.is_empty()).then(|| r.executed()).transpose()? }
    } else {
        let line = ExecutedCurve::through(CurveKind::Polyline, &[query.q_init, query.q_goal])?;
        Shown { label: "the straight line q_init -> q_goal".into(), curve: Some(line) }
    };
    let data = view_data(&checker, query, &shown, args.frames);
    let title = format!("query {id} of {}", args.queries.display());
    std::fs::write(&args.out, viewer_page(&title, &data))
        .map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    let verdict = match data["curve_valid"].as_bool() {
        Some(true) => "valid",
        Some(false) => "COLLIDES or leaves the limits",
        None => "no plan",
    };
    eprintln!("wrote {} ({}; executed curve {verdict})", args.out.display(), shown.label);
    Ok(())
}

/// " by STAGE" for the verified planner's answers, else nothing.
fn by_stage(stage: Option<&str>) -> String {
    stage.map(|s| format!(" by {s}")).unwrap_or_default()
}

/// Rounds to 0.1 mm: the page's scale, and a third of the file size of full precision.
fn mm(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// The robot's spheres at `q` (x, y, z per sphere, flattened), what it collides with, and the
/// end effector's position. `links` names the sphere model's links in order.
fn pose_data(checker: &CollisionChecker, q: &JointVector, poses: &mut FramePoses, links: &[&str]) -> Value {
    let centers: Vec<f64> = checker.spheres_at(q).iter().flat_map(|(c, _)| c.map(mm)).collect();
    // One line per link and obstacle, at its deepest sphere (joint limits: by how far, in
    // rad), and the links in contact (both of a self-collision) as indices into `links`.
    let mut deepest: Vec<(String, f64, bool)> = Vec::new();
    let mut hit: Vec<usize> = Vec::new();
    for c in checker.contacts(q) {
        let (what, joint, touching) = match &c.kind {
            ContactKind::JointLimit { joint } => (format!("joint {joint} outside its limits"), true, vec![]),
            ContactKind::Floor => (format!("{} - the floor", c.link), false, vec![c.link.as_str()]),
            ContactKind::Box { index } => (format!("{} - box {index}", c.link), false, vec![c.link.as_str()]),
            ContactKind::SelfCollision { other } => {
                (format!("{} - {other}", c.link), false, vec![c.link.as_str(), other.as_str()])
            }
        };
        hit.extend(touching.iter().filter_map(|n| links.iter().position(|l| l == n)));
        match deepest.iter_mut().find(|(w, ..)| *w == what) {
            Some((_, d, _)) => *d = d.max(c.depth),
            None => deepest.push((what, c.depth, joint)),
        }
    }
    hit.sort_unstable();
    hit.dedup();
    let contacts: Vec<String> = deepest
        .iter()
        .map(|(what, depth, joint)| match joint {
            true => format!("{what} (by {depth:.4} rad)"),
            false => format!("{what} ({:.1} mm deep)", depth * 1e3),
        })
        .collect();
    forward_kinematics(checker.robot(), q, poses);
    let ee = end_effector_pose(checker.robot(), poses).position;
    json!({"centers": centers, "valid": checker.is_valid(q), "contacts": contacts, "hit_links": hit,
           "end_effector": [mm(ee.x), mm(ee.y), mm(ee.z)]})
}

/// The page's data: the scene, the sphere model, the two ends and `frames` poses along the
/// curve with their verdicts, and the dense check of the whole curve (`curve_valid`, null
/// without a plan).
pub fn view_data(checker: &CollisionChecker, query: &Query, shown: &Shown, frames: usize) -> Value {
    let links = checker.sphere_links();
    let mut names: Vec<&str> = Vec::new();
    for l in &links {
        if names.last() != Some(l) {
            names.push(l); // the spheres of a link are contiguous
        }
    }
    let sphere_link: Vec<usize> = links.iter().map(|l| names.iter().position(|n| n == l).unwrap_or(0)).collect();
    let radii: Vec<f64> = checker.spheres_at(&query.q_init).iter().map(|(_, r)| mm(*r)).collect();
    let mut poses = FramePoses::default();
    let samples: Vec<Value> = match &shown.curve {
        Some(curve) => (0..frames)
            .map(|k| {
                let s = k as f64 / (frames - 1) as f64;
                let mut pose = pose_data(checker, &curve.position(s), &mut poses, &names);
                pose["s"] = json!(s);
                pose
            })
            .collect(),
        None => vec![],
    };
    let boxes: Vec<[f64; 6]> = checker
        .boxes()
        .iter()
        .map(|b| {
            let (lo, hi) = (b.min(), b.max());
            [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]].map(mm)
        })
        .collect();
    json!({
        "label": shown.label,
        "floor_z": checker.floor_z(),
        "boxes": boxes,
        "links": names,
        "sphere_link": sphere_link,
        "radii": radii,
        "start": pose_data(checker, &query.q_init, &mut poses, &names),
        "goal": pose_data(checker, &query.q_goal, &mut poses, &names),
        "frames": samples,
        "curve_valid": shown.curve.as_ref().map(|c| c.is_valid(checker)),
    })
}

/// The page's data for a catch episode (Fig. 9): the scene, the ready pose and the goal as the
/// two ends, and the recorded frames with the ball's position (`ball`) and the time from
/// perception (`t`); `intercept` marks where the ball crosses the plane.
pub fn catch_view_data(
    checker: &CollisionChecker,
    q_ready: &JointVector,
    rec: &flashplan_experiments::catching::Recording,
    intercept: [f64; 3],
    label: &str,
) -> Value {
    let goal = rec.goal.unwrap_or(*q_ready);
    let query = Query { id: 0, boxes: checker.boxes().to_vec(), q_init: *q_ready, q_goal: goal };
    let mut data = view_data(checker, &query, &Shown { label: label.to_string(), curve: None }, 2);
    let links: Vec<String> = serde_json::from_value(data["links"].clone()).unwrap_or_default();
    let names: Vec<&str> = links.iter().map(String::as_str).collect();
    let mut poses = FramePoses::default();
    let last = rec.t.last().copied().unwrap_or(1.0).max(1e-9);
    let frames: Vec<Value> = rec
        .t
        .iter()
        .zip(&rec.q)
        .zip(&rec.ball)
        .map(|((t, q), b)| {
            let mut pose = pose_data(checker, q, &mut poses, &names);
            pose["s"] = json!(t / last);
            pose["t"] = json!(t);
            pose["ball"] = json!(b.map(mm));
            pose
        })
        .collect();
    data["frames"] = json!(frames);
    data["intercept"] = json!(intercept.map(mm));
    data["curve_valid"] = json!(frames.iter().all(|f| f["valid"] == json!(true)));
    data
}

/// `viewer.html` with the title and the data filled in (the JSON inside a script element,
/// with `</` escaped so that no string in it can close the element).
pub fn viewer_page(title: &str, data: &Value) -> String {
    let escape = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    include_str!("viewer.html")
        .replace("{{TITLE}}", &escape(title))
        .replace("{{DATA}}", &data.to_string().replace("</", "<\\/"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use flashplan_scene::AlignedBox;

    fn query(boxes: Vec<AlignedBox>) -> (CollisionChecker, Query) {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let q_init = robot.ready_configuration;
        let mut q_goal = q_init;
        q_goal[0] += 1.2;
        let query = Query { id: 3, boxes, q_init, q_goal };
        let checker = CollisionChecker::new(&robot, &query.scene(robot.default_floor_z)).unwrap();
        (checker, query)
    }

    #[test]
    fn the_frames_are_the_curves_poses_with_their_verdicts_and_the_colliding_spheres() {
        let (free, q) = query(vec![]);
        // A box where the end effector passes at s = 0.5.
        let line = ExecutedCurve::through(CurveKind::Polyline, &[q.q_init, q.q_goal]).unwrap();
        let mut poses = FramePoses::default();
        forward_kinematics(free.robot(), &line.position(0.5), &mut poses);
        let ee = end_effector_pose(free.robot(), &poses).position;
        let ee = [ee.x, ee.y, ee.z];
        let (checker, q) = query(vec![AlignedBox { center: ee, size: [0.06; 3] }]);
        let shown = Shown { label: "line".into(), curve: Some(line.clone()) };
        let data = view_data(&checker, &q, &shown, 21);
        let frames = data["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 21);
        assert_eq!(data["radii"].as_array().unwrap().len(), checker.sphere_count());
        assert_eq!(data["sphere_link"].as_array().unwrap().len(), checker.sphere_count());
        for (k, f) in frames.iter().enumerate() {
            let qk = line.position(k as f64 / 20.0);
            let centers: Vec<f64> = f["centers"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let expected: Vec<f64> = checker.spheres_at(&qk).iter().flat_map(|(c, _)| *c).collect();
            assert_eq!(centers.len(), expected.len());
            assert!(centers.iter().zip(&expected).all(|(a, b)| (a - b).abs() <= 5e-5), "frame {k}: 0.1 mm");
            assert_eq!(f["valid"].as_bool(), Some(checker.is_valid(&qk)), "frame {k}");
            assert_eq!(f["hit_links"].as_array().unwrap().is_empty(), checker.is_valid(&qk), "frame {k}");
            assert_eq!(f["contacts"].as_array().unwrap().is_empty(), checker.is_valid(&qk), "frame {k}");
        }
        assert_eq!(frames[10]["valid"], json!(false), "the box sits at the middle frame");
        let hit = frames[10]["contacts"][0].as_str().unwrap();
        assert!(hit.contains("box 0"), "{hit}");
        assert_eq!(data["curve_valid"], json!(false));
        assert_eq!(data["start"]["valid"], json!(true));
        // Without the box every frame and the dense check are valid; without a plan, no frames.
        let data = view_data(&free, &q, &shown, 5);
        assert!(data["frames"].as_array().unwrap().iter().all(|f| f["valid"] == json!(true)));
        assert_eq!(data["curve_valid"], json!(true));
        let none = view_data(&free, &q, &Shown { label: "no plan".into(), curve: None }, 5);
        assert!(none["frames"].as_array().unwrap().is_empty() && none["curve_valid"].is_null());
    }

    #[test]
    fn the_page_embeds_the_data_so_that_no_string_can_end_its_script() {
        let data = json!({"label": "</script><script>alert(1)</script>", "frames": []});
        let page = viewer_page("a <b> & c", &data);
        let start = page.find("<script id=\"plan-data\" type=\"application/json\">").unwrap();
        let body = &page[start..];
        let end = body.find("</script>").unwrap();
        let json_text = &body[body.find('>').unwrap() + 1..end];
        let parsed: Value = serde_json::from_str(json_text).unwrap();
        assert_eq!(parsed, data);
        assert!(page.contains("a &lt;b&gt; &amp; c") && !page.contains("{{"));
    }
}
