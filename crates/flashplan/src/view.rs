//! The HTML viewer (Fig. 6 and Fig. 9 in motion): a self-contained page (`viewer.html`: plain
//! JavaScript on a canvas, no download) that plays a curve or a recorded episode with the
//! robot's collision spheres, the boxes and the end-effector path, and marks every frame where
//! the robot collides. [`view_data`] and [`catch_view_data`] build the page's data,
//! [`viewer_page`] the page. Lengths are rounded to 0.1 mm: the page's scale, and a third of
//! the file size of full precision.
use flashplan_experiments::catching::Recording;
use flashplan_planning::path::ExecutedCurve;
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::JointVector;
use flashplan_scene::{CollisionChecker, ContactKind, Obstacle, Query};
use serde::Serialize;

/// What the page shows: the curve to play (None: no plan, only the two ends) and its caption.
pub struct Shown {
    /// The caption.
    pub label: String,
    /// The curve, if there is a plan.
    pub curve: Option<ExecutedCurve>,
}

/// The robot at one configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewPose {
    /// Sphere centres, x, y, z per sphere (m).
    pub centers: Vec<f64>,
    /// Collision-free and within the limits.
    pub valid: bool,
    /// One line per link and obstacle in contact, at its deepest sphere.
    pub contacts: Vec<String>,
    /// The links in contact (both of a self-collision), as indices into [`ViewData::links`].
    pub hit_links: Vec<usize>,
    /// The end effector's position (m).
    pub end_effector: [f64; 3],
    /// Where along the curve (0 to 1), for a frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub s: Option<f64>,
    /// Time from perception (s), for a catch episode's frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    /// The ball's position (m), for a catch episode's frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ball: Option<[f64; 3]>,
    /// The predicted crossing point the episode knows by then (m), with perception.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate: Option<[f64; 3]>,
    /// Its standard deviations in y and z (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate_std: Option<[f64; 2]>,
    /// The catch point the executing plan aims at (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aim: Option<[f64; 3]>,
    /// Which plan the arm executes (0: the first; each re-plan that took over adds one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan: Option<usize>,
}

/// The page's data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewData {
    /// The caption.
    pub label: String,
    /// Height of the floor's top face (m).
    pub floor_z: f64,
    /// Each box as its min and max corners (m).
    pub boxes: Vec<[f64; 6]>,
    /// The other obstacles (rotated boxes, cylinders, capsules, spheres), each as the quads of
    /// its surface: 4 corners of 3 coordinates (m) per quad.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Vec<[f64; 12]>>,
    /// The sphere model's links, in order.
    pub links: Vec<String>,
    /// Each sphere's link (an index into `links`).
    pub sphere_link: Vec<usize>,
    /// Each sphere's radius (m).
    pub radii: Vec<f64>,
    /// The start configuration.
    pub start: ViewPose,
    /// The goal configuration.
    pub goal: ViewPose,
    /// The frames played.
    pub frames: Vec<ViewPose>,
    /// The dense check of the whole curve (None without a plan); for an episode, every frame
    /// valid.
    pub curve_valid: Option<bool>,
    /// Where the ball crosses the interception plane (m), for a catch episode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intercept: Option<[f64; 3]>,
}

/// Quads covering an obstacle's surface (16 segments around, 8 along a sphere or a cap).
fn obstacle_quads(o: &Obstacle) -> Vec<[f64; 12]> {
    use std::f64::consts::{FRAC_PI_2, PI, TAU};
    let r = o.rotation();
    let c = o.center();
    let world = |l: [f64; 3]| {
        std::array::from_fn::<f64, 3, _>(|i| r[(i, 0)] * l[0] + r[(i, 1)] * l[1] + r[(i, 2)] * l[2] + c[i]).map(mm)
    };
    let quad = |p: [[f64; 3]; 4]| {
        let mut q = [0.0; 12];
        for (i, v) in p.iter().enumerate() {
            q[3 * i..3 * i + 3].copy_from_slice(&world(*v));
        }
        q
    };
    // A surface of revolution about the local z axis: (radius, z) at `n + 1` profile points.
    let revolve = |profile: &[(f64, f64)]| {
        let mut out = Vec::new();
        for i in 0..16 {
            let (a, b) = (TAU * i as f64 / 16.0, TAU * (i + 1) as f64 / 16.0);
            for w in profile.windows(2) {
                let ((r0, z0), (r1, z1)) = (w[0], w[1]);
                let at = |r: f64, z: f64, t: f64| [r * t.cos(), r * t.sin(), z];
                out.push(quad([at(r0, z0, a), at(r0, z0, b), at(r1, z1, b), at(r1, z1, a)]));
            }
        }
        out
    };
    match *o {
        Obstacle::Box { size, .. } => {
            let h = size.map(|s| 0.5 * s);
            let v = |i: usize| [[-h[0], h[0]][i & 1], [-h[1], h[1]][(i >> 1) & 1], [-h[2], h[2]][(i >> 2) & 1]];
            [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
                .iter()
                .map(|f| quad(f.map(v)))
                .collect()
        }
        Obstacle::Cylinder { radius, length, .. } => {
            let h = 0.5 * length;
            revolve(&[(0.0, -h), (radius, -h), (radius, h), (0.0, h)])
        }
        Obstacle::Capsule { radius, length, .. } => {
            let h = 0.5 * length;
            let cap = |sign: f64| {
                (0..=8).map(move |k| {
                    let t = FRAC_PI_2 * k as f64 / 8.0;
                    (radius * t.sin(), sign * (h + radius * t.cos()))
                })
            };
            let profile: Vec<(f64, f64)> = cap(-1.0).chain(cap(1.0).collect::<Vec<_>>().into_iter().rev()).collect();
            revolve(&profile)
        }
        Obstacle::Sphere { radius, .. } => {
            let profile: Vec<(f64, f64)> =
                (0..=8).map(|k| PI * k as f64 / 8.0).map(|t| (radius * t.sin(), -radius * t.cos())).collect();
            revolve(&profile)
        }
    }
}

fn mm(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// The robot's spheres at `q`, what it collides with, and the end effector's position.
/// `links` names the sphere model's links in order.
fn pose(checker: &CollisionChecker, q: &JointVector, poses: &mut FramePoses, links: &[String]) -> ViewPose {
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
            ContactKind::Obstacle { index } => (format!("{} - obstacle {index}", c.link), false, vec![c.link.as_str()]),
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
    let contacts = deepest
        .iter()
        .map(|(what, depth, joint)| match joint {
            true => format!("{what} (by {depth:.4} rad)"),
            false => format!("{what} ({:.1} mm deep)", depth * 1e3),
        })
        .collect();
    forward_kinematics(checker.robot(), q, poses);
    let ee = end_effector_pose(checker.robot(), poses).position;
    ViewPose {
        centers,
        valid: checker.is_valid(q),
        contacts,
        hit_links: hit,
        end_effector: [mm(ee.x), mm(ee.y), mm(ee.z)],
        s: None,
        t: None,
        ball: None,
        estimate: None,
        estimate_std: None,
        aim: None,
        plan: None,
    }
}

/// The data of a query's page: the scene, the sphere model, the two ends and `frames` poses
/// along the curve (evenly in s) with their verdicts, and the dense check of the whole curve.
pub fn view_data(checker: &CollisionChecker, query: &Query, shown: &Shown, frames: usize) -> ViewData {
    let sphere_links = checker.sphere_links();
    let mut links: Vec<String> = Vec::new();
    for l in &sphere_links {
        if links.last().map(String::as_str) != Some(l) {
            links.push(l.to_string()); // the spheres of a link are contiguous
        }
    }
    let sphere_link = sphere_links.iter().map(|l| links.iter().position(|n| n == l).unwrap_or(0)).collect();
    let radii = checker.spheres_at(&query.q_init).iter().map(|(_, r)| mm(*r)).collect();
    let mut poses = FramePoses::default();
    let samples = match &shown.curve {
        Some(curve) => (0..frames)
            .map(|k| {
                let s = k as f64 / (frames.max(2) - 1) as f64;
                ViewPose { s: Some(s), ..pose(checker, &curve.position(s), &mut poses, &links) }
            })
            .collect(),
        None => vec![],
    };
    let boxes = checker
        .boxes()
        .iter()
        .map(|b| {
            let (lo, hi) = (b.min(), b.max());
            [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]].map(mm)
        })
        .collect();
    ViewData {
        label: shown.label.clone(),
        floor_z: checker.floor_z(),
        boxes,
        obstacles: checker.obstacles().iter().map(obstacle_quads).collect(),
        sphere_link,
        radii,
        start: pose(checker, &query.q_init, &mut poses, &links),
        goal: pose(checker, &query.q_goal, &mut poses, &links),
        links,
        frames: samples,
        curve_valid: shown.curve.as_ref().map(|c| c.is_valid(checker)),
        intercept: None,
    }
}

/// The data of a catch episode's page (Fig. 9): the scene, the ready pose and the goal as the
/// two ends, and the recorded frames with the ball's position and the time from perception;
/// `intercept` marks where the ball crosses the plane.
pub fn catch_view_data(
    checker: &CollisionChecker,
    q_ready: &JointVector,
    rec: &Recording,
    intercept: [f64; 3],
    label: &str,
) -> ViewData {
    let goal = rec.goal.unwrap_or(*q_ready);
    let query = Query {
        id: 0,
        boxes: checker.boxes().to_vec(),
        obstacles: checker.obstacles().to_vec(),
        q_init: *q_ready,
        q_goal: goal,
        straight_line_valid: None,
    };
    let mut data = view_data(checker, &query, &Shown { label: label.to_string(), curve: None }, 2);
    let mut poses = FramePoses::default();
    let last = rec.t.last().copied().unwrap_or(1.0).max(1e-9);
    data.frames = rec
        .t
        .iter()
        .zip(&rec.q)
        .zip(&rec.ball)
        .map(|((t, q), b)| {
            // What the episode knew and executed at t: the latest estimate and plan by then.
            let estimate = rec.estimates.iter().rev().find(|e| e.t <= *t + 1e-9);
            let plan = rec.plans.iter().rposition(|p| p.0 <= *t + 1e-9);
            ViewPose {
                s: Some(t / last),
                t: Some(*t),
                ball: Some(b.map(mm)),
                estimate: estimate.map(|e| e.point.map(mm)),
                estimate_std: estimate.map(|e| e.point_std.map(mm)),
                aim: plan.map(|i| rec.plans[i].1.map(mm)),
                plan,
                ..pose(checker, q, &mut poses, &data.links)
            }
        })
        .collect();
    data.intercept = Some(intercept.map(mm));
    data.curve_valid = Some(data.frames.iter().all(|f| f.valid));
    data
}

/// The viewer page of baseline episode `n` of a Table I run with `seed`, replayed with `row`
/// (the throw, the scene and the recording at 10 ms; the label gives the outcome).
pub fn catch_episode_page(
    task: &flashplan_experiments::catching::CatchTask,
    row: &mut flashplan_experiments::table1::Row,
    seed: u64,
    n: usize,
) -> Result<String, flashplan_scene::collision::CollisionError> {
    let (throw, scene) = flashplan_experiments::table1::baseline_throw(task, seed, n);
    let options = row.options(n, n as u64);
    let (e, rec) = task.episode_recorded_with(&throw, &scene, row.planner.as_mut(), &options, 10);
    let checker = CollisionChecker::new(&task.robot, &scene)?;
    let mut label = format!(
        "episode {n}, {}: |v_x| {:.2} m/s, {:?}, t_plan {:.2} ms, T* {:.3} s, miss {:.1} mm",
        row.label,
        e.speed_x,
        e.outcome,
        e.t_plan * 1e3,
        e.t_star,
        e.distance * 1e3
    );
    if e.perception_noise_m > 0.0 || e.replan {
        label.push_str(&format!(
            "; perception noise {:.1} mm, {} re-plans took over ({} dropped)",
            e.perception_noise_m * 1e3,
            e.replans,
            e.replans_dropped
        ));
    }
    let data = catch_view_data(&checker, &task.q_ready, &rec, throw.intercept, &label);
    Ok(viewer_page("FlashPlan catch", &data))
}

/// `viewer.html` with the title and the data filled in (the JSON inside a script element,
/// with `</` escaped so that no string in it can close the element).
pub fn viewer_page(title: &str, data: &impl Serialize) -> String {
    let escape = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let json = serde_json::to_string(data).expect("viewer data serializes");
    include_str!("viewer.html").replace("{{TITLE}}", &escape(title)).replace("{{DATA}}", &json.replace("</", "<\\/"))
}
