//! The viewer's data: the frames are the curve's poses with their verdicts and the colliding
//! spheres, and the page embeds the data so that no string can end its script.
use flashplan::view::{view_data, viewer_page, Shown};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Query};
use serde_json::{json, Value};

fn query(boxes: Vec<AlignedBox>) -> (CollisionChecker, Query) {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let q_init = robot.ready_configuration;
    let mut q_goal = q_init;
    q_goal[0] += 1.2;
    let query = Query { id: 3, boxes, obstacles: vec![], q_init, q_goal, straight_line_valid: None };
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
    assert_eq!(data.frames.len(), 21);
    assert_eq!(data.radii.len(), checker.sphere_count());
    assert_eq!(data.sphere_link.len(), checker.sphere_count());
    for (k, f) in data.frames.iter().enumerate() {
        let qk = line.position(k as f64 / 20.0);
        let expected: Vec<f64> = checker.spheres_at(&qk).iter().flat_map(|(c, _)| *c).collect();
        assert_eq!(f.centers.len(), expected.len());
        assert!(f.centers.iter().zip(&expected).all(|(a, b)| (a - b).abs() <= 5e-5), "frame {k}: 0.1 mm");
        assert_eq!(f.valid, checker.is_valid(&qk), "frame {k}");
        assert_eq!(f.hit_links.is_empty(), checker.is_valid(&qk), "frame {k}");
        assert_eq!(f.contacts.is_empty(), checker.is_valid(&qk), "frame {k}");
        assert_eq!(f.s, Some(k as f64 / 20.0));
    }
    assert!(!data.frames[10].valid, "the box sits at the middle frame");
    assert!(data.frames[10].contacts[0].contains("box 0"), "{}", data.frames[10].contacts[0]);
    assert_eq!(data.curve_valid, Some(false));
    assert!(data.start.valid);
    // The JSON the page reads: the keys its script uses, a frame's s, no episode fields.
    let v = serde_json::to_value(&data).unwrap();
    for key in ["label", "floor_z", "boxes", "links", "sphere_link", "radii", "start", "goal", "frames", "curve_valid"]
    {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert!(v["frames"][3].get("s").is_some() && v["frames"][3].get("ball").is_none() && v.get("intercept").is_none());
    // Without the box every frame and the dense check are valid; without a plan, no frames.
    let data = view_data(&free, &q, &shown, 5);
    assert!(data.frames.iter().all(|f| f.valid));
    assert_eq!(data.curve_valid, Some(true));
    let none = view_data(&free, &q, &Shown { label: "no plan".into(), curve: None }, 5);
    assert!(none.frames.is_empty() && none.curve_valid.is_none());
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

#[test]
fn other_obstacles_are_drawn_as_quads_on_their_surfaces_and_no_floor_is_null() {
    use flashplan_scene::{Obstacle, Scene, NO_FLOOR};
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let quaternion_xyzw = [0.2, -0.1, 0.3, (1.0f64 - 0.14).sqrt()];
    let obstacles = vec![
        Obstacle::Box { center: [0.5, 0.2, 0.3], size: [0.1, 0.2, 0.3], quaternion_xyzw },
        Obstacle::Cylinder { center: [0.5, -0.3, 0.3], radius: 0.05, length: 0.3, quaternion_xyzw },
        Obstacle::Capsule { center: [0.3, 0.5, 0.6], radius: 0.04, length: 0.2, quaternion_xyzw },
        Obstacle::Sphere { center: [0.2, -0.5, 0.8], radius: 0.1 },
    ];
    let checker =
        CollisionChecker::new(&robot, &Scene::with_obstacles(vec![], obstacles.clone(), NO_FLOOR).unwrap()).unwrap();
    let q = Query {
        id: 1,
        boxes: vec![],
        obstacles: obstacles.clone(),
        q_init: robot.ready_configuration,
        q_goal: robot.ready_configuration,
        straight_line_valid: None,
    };
    let data = view_data(&checker, &q, &Shown { label: "shapes".into(), curve: None }, 2);
    assert_eq!(data.obstacles.len(), 4);
    for (o, quads) in obstacles.iter().zip(&data.obstacles) {
        assert!(quads.len() >= 6, "{o:?}");
        let core = o.core();
        for corner in quads.iter().flat_map(|q| q.chunks(3)) {
            let d = core.clearance([corner[0], corner[1], corner[2]], 0.0);
            assert!(d.abs() < 1e-3, "{o:?}: a corner {d} m off the surface");
        }
    }
    let page: Value = serde_json::to_value(&data).unwrap();
    assert_eq!(page["floor_z"], Value::Null, "no floor is written as null");
    assert!(viewer_page("t", &data).contains("obstacleFaces"));
}
