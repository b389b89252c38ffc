//! End-to-end tests of the `flashplan` binary: outputs, determinism and bad input.
use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

fn flashplan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flashplan")).args(args).output().expect("binary runs")
}

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flashplan-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn write(name: &str, text: &str) -> String {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// The first `n` dev queries as a query file named `name` in the test directory.
fn dev_subset(n: usize, name: &str) -> String {
    let dev = std::fs::read_to_string(repo("data/queries-dev.json")).unwrap();
    let mut v: Value = serde_json::from_str(&dev).unwrap();
    v["queries"] = Value::Array(v["queries"].as_array().unwrap()[..n].to_vec());
    write(name, &v.to_string())
}

/// A clear error: exit code 2 (not a panic's 101) and a message containing every `needle`.
fn assert_clear_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
}

#[test]
fn help_is_everywhere() {
    for args in [
        vec!["--help"],
        vec!["scenes", "--help"],
        vec!["validate", "--help"],
        vec!["robot", "eval", "--help"],
        vec!["ik", "--help"],
    ] {
        let out = flashplan(&args);
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn validate_reproduces_vamp_straight_line_verdicts_on_the_dev_set() {
    let out = flashplan(&["validate", "--queries", &repo("data/queries-dev.json"), "--end-effector", "hand"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let dev: Value = serde_json::from_str(&std::fs::read_to_string(repo("data/queries-dev.json")).unwrap()).unwrap();
    let dev = dev["queries"].as_array().unwrap();
    assert_eq!(lines.len(), dev.len() + 1);
    let mut agree = 0;
    for (row, q) in lines.iter().zip(dev) {
        assert_eq!(row["id"], q["id"]);
        assert_eq!(row["q_init_valid"], Value::Bool(true), "VAMP-valid start");
        assert_eq!(row["q_goal_valid"], Value::Bool(true), "VAMP-valid goal");
        agree += (row["straight_line_valid"] == q["straight_line_valid"]) as usize;
    }
    assert!(agree as f64 >= 0.995 * dev.len() as f64, "{agree}/{}", dev.len());
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["queries"], 300);
    assert_eq!(summary["end_effector"], "hand");
}

#[test]
fn scenes_are_deterministic_and_validate_as_valid() {
    let a = tmp("a.json");
    let b = tmp("b.json");
    for (p, threads) in [(&a, "1"), (&b, "2")] {
        let out = Command::new(env!("CARGO_BIN_EXE_flashplan"))
            .args(["scenes", "--count", "40", "--seed", "9", "--out", p.to_str().unwrap()])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let out = flashplan(&["validate", "--queries", a.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    let summary: Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(summary["summary"]["q_init_valid"], 40);
    assert_eq!(summary["summary"]["q_goal_valid"], 40);
}

#[test]
fn robot_eval_matches_the_pinocchio_fixture() {
    let fixture: Value =
        serde_json::from_str(&std::fs::read_to_string(repo("tests/fixtures/pinocchio_dynamics.json")).unwrap())
            .unwrap();
    let states = &fixture["variants"]["hand"];
    let input: Vec<Value> = states
        .as_array()
        .unwrap()
        .iter()
        .take(5)
        .map(|s| serde_json::json!({"q": s["q"], "qd": s["qd"], "qdd": s["qdd"], "tau": s["tau"]}))
        .collect();
    let path = write("states.json", &serde_json::to_string(&input).unwrap());
    let out = flashplan(&["robot", "eval", "--states", &path, "--end-effector", "hand"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    let flat = |v: &Value| -> Vec<f64> {
        match v {
            Value::Array(a) => a
                .iter()
                .flat_map(|x| match x {
                    Value::Array(_) => x.as_array().unwrap().iter().map(|y| y.as_f64().unwrap()).collect::<Vec<_>>(),
                    _ => vec![x.as_f64().unwrap()],
                })
                .collect(),
            _ => panic!("not an array"),
        }
    };
    for (k, g) in got.as_array().unwrap().iter().enumerate() {
        let s = &states[k];
        for key in [
            "tau_rnea",
            "gravity",
            "mass_matrix",
            "nle",
            "qdd_aba",
            "ee_position",
            "ee_rotation",
            "ee_jacobian",
            "link_origins",
        ] {
            let (a, b) = (flat(&g[key]), flat(&s[key]));
            assert_eq!(a.len(), b.len(), "{key}");
            let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let err = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale;
            assert!(err < 1e-9, "state {k} {key}: {err}");
        }
    }
}

#[test]
fn ik_single_pose_and_file() {
    let out = flashplan(&["ik", "--pose", "0.5", "0.0", "0.5", "3.14159", "0", "0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["success"], true);
    assert!(v["position_error_m"].as_f64().unwrap() < 1e-3);
    assert_eq!(v["q"].as_array().unwrap().len(), 7);

    let poses = write(
        "poses.json",
        r#"[{"position": [0.5, 0.1, 0.4], "rpy": [3.14159, 0, 0]},
            {"position": [3.0, 0, 0], "rpy": [0, 0, 0]},
            {"position": [0.4, -0.2, 0.5], "rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]]}]"#,
    );
    let out = flashplan(&["ik", "--poses", &poses]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0]["success"], true);
    assert_eq!(rows[1]["success"], false);
    assert!(rows[1]["q"].is_null());
    assert!(rows[1]["reason"].as_str().unwrap().contains("unreachable"));
    assert_eq!(rows[2]["success"], true);
}

#[test]
fn bad_input_gets_clear_errors() {
    let dev = std::fs::read_to_string(repo("data/queries-dev.json")).unwrap();
    let mut v: Value = serde_json::from_str(&dev).unwrap();
    v["queries"][2]["q_goal"] = serde_json::json!([0.0, 0.0, 0.0]);
    let short = write("short.json", &v.to_string());
    assert_clear_error(
        &flashplan(&["validate", "--queries", &short]),
        &["queries[2] (id 2).q_goal", "expected 7 numbers"],
    );

    let mut v: Value = serde_json::from_str(&dev).unwrap();
    v["queries"][1]["boxes"][0]["size"] = serde_json::json!([0.1, -0.2, 0.1]);
    let neg = write("neg.json", &v.to_string());
    assert_clear_error(&flashplan(&["validate", "--queries", &neg]), &["queries[1] (id 1).boxes[0]", "size"]);

    let nan = write("nan.json", &dev.replacen("-0.031", "NaN", 1));
    assert_clear_error(&flashplan(&["validate", "--queries", &nan]), &["malformed JSON"]);
    let empty = write("empty.json", "");
    assert_clear_error(&flashplan(&["validate", "--queries", &empty]), &["empty"]);
    assert_clear_error(&flashplan(&["validate", "--queries", "/nonexistent/q.json"]), &["cannot read"]);

    // A start outside the limits is reported per query, with the joint named.
    let mut v: Value = serde_json::from_str(&dev).unwrap();
    v["queries"][0]["q_init"][3] = serde_json::json!(0.5);
    let out = flashplan(&["validate", "--queries", &write("limits.json", &v.to_string())]);
    assert!(out.status.success());
    let first: Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().next().unwrap()).unwrap();
    assert_eq!(first["q_init_valid"], false);
    assert!(first["errors"][0].as_str().unwrap().contains("joint 4"), "{first}");

    let states = write(
        "bad_states.json",
        r#"[{"q": [0, 0, 0, -1.5, 0, 1.5, 0], "qd": [0, 0], "qdd": [0,0,0,0,0,0,0], "tau": [0,0,0,0,0,0,0]}]"#,
    );
    assert_clear_error(
        &flashplan(&["robot", "eval", "--states", &states]),
        &["states[0].qd", "expected 7 values, got 2"],
    );
    let states = write(
        "out_states.json",
        r#"[{"q": [0, 0, 0, 1.5, 0, 1.5, 0], "qd": [0,0,0,0,0,0,0], "qdd": [0,0,0,0,0,0,0], "tau": [0,0,0,0,0,0,0]}]"#,
    );
    assert_clear_error(&flashplan(&["robot", "eval", "--states", &states]), &["states[0].q", "joint 4"]);
    assert_clear_error(&flashplan(&["robot", "eval", "--states", &write("no_states.json", "[]")]), &["empty"]);

    let poses = write("bad_poses.json", r#"[{"position": [0.5, 0.1], "rpy": [0, 0, 0]}]"#);
    assert_clear_error(&flashplan(&["ik", "--poses", &poses]), &["poses[0].position", "expected 3 numbers"]);
    let poses =
        write("rot_poses.json", r#"[{"position": [0.5, 0.1, 0.3], "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}]"#);
    assert_clear_error(&flashplan(&["ik", "--poses", &poses]), &["poses[0]", "rotation"]);
    assert_clear_error(
        &flashplan(&["ik", "--pose", "0.5", "0", "0.5", "0", "0", "0", "--seed-q", "0", "0", "0", "0", "0", "0", "0"]),
        &["--seed-q", "joint 4"],
    );

    let out = flashplan(&["validate", "--queries", &short, "--end-effector", "gripper"]);
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("valid: none, hand, catcher"));

    // The verified benchmark's own settings.
    let dev = repo("data/queries-dev.json");
    let dev = dev.as_str();
    let out_dir = tmp("bad_bench_verified");
    let bench = |extra: &[&str]| {
        flashplan(&[&["bench", "verified", "--queries", dev, "--out", out_dir.to_str().unwrap()][..], extra].concat())
    };
    assert_clear_error(&bench(&["--rounds", "0"]), &["--rounds", "at least 1"]);
    assert_clear_error(&bench(&["--search-first=-0.001"]), &["search-first", ">= 0"]);
    assert_clear_error(&bench(&["--infeasible-below", "1.5"]), &["cut-off score", "[0, 1]"]);
    assert_clear_error(&bench(&["--guide-bias", "1.5"]), &["guide bias", "[0, 1]"]);
    assert_clear_error(&bench(&["--guide-radius", "0"]), &["guide radius", "> 0"]);
}

#[test]
fn plan_then_validate_results_independently() {
    let queries = dev_subset(12, "plan_q.json");
    let results = tmp("plan_r.json");
    let out = flashplan(&[
        "plan",
        "--planner",
        "rrtconnect",
        "--queries",
        &queries,
        "--out",
        results.to_str().unwrap(),
        "--seed",
        "3",
        "--simplify",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("solved"));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    let rows = r["results"].as_array().unwrap();
    assert_eq!(rows.len(), 12);
    for row in rows {
        for key in ["id", "success", "planning_time_us", "path", "path_length", "validity_checks"] {
            assert!(row.get(key).is_some(), "{key} missing");
        }
    }
    let out = flashplan(&["validate", "--queries", &queries, "--results", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    for (l, row) in lines.iter().zip(rows) {
        if row["success"] == true {
            for key in ["path_valid", "executed_curve_valid", "starts_at_q_init", "ends_at_q_goal"] {
                assert_eq!(l[key], true, "{key} for {l}");
            }
        }
    }

    // A tampered path (a waypoint moved into a box) is caught.
    let mut bad = r.clone();
    let (qi, first) = rows.iter().enumerate().find(|(_, x)| x["success"] == true).unwrap();
    let mut path = first["path"].as_array().unwrap().clone();
    path[0] = serde_json::json!([0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0]); // folded: self-collision, wrong start
    bad["results"][qi]["path"] = Value::Array(path);
    let bad_path = write("plan_bad.json", &bad.to_string());
    let out = flashplan(&["validate", "--queries", &queries, "--results", &bad_path]);
    let l: Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().nth(qi).unwrap()).unwrap();
    assert_eq!(l["path_valid"], false);
    assert_eq!(l["starts_at_q_init"], false);

    let out = flashplan(&["plan", "--planner", "astar", "--queries", &queries]);
    assert_clear_error(&out, &["unknown planner `astar`", "rrtconnect"]);
    let out = flashplan(&[
        "validate",
        "--queries",
        &queries,
        "--results",
        &write("r_bad.json", r#"[{"id": 0, "path": [[1, 2]]}]"#),
    ]);
    assert_clear_error(&out, &["results[0] (id 0).path[0]", "expected 7 values"]);
}

/// The data `flashplan view` embedded in its page.
fn page_data(page: &std::path::Path) -> Value {
    let html = std::fs::read_to_string(page).unwrap();
    let start = html.find(r#"<script id="plan-data" type="application/json">"#).expect("data element");
    let body = &html[start..];
    let json = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    serde_json::from_str(json).unwrap()
}

#[test]
fn view_writes_a_page_for_a_results_file_a_planner_or_the_straight_line() {
    let queries = dev_subset(12, "view_q.json");
    let results = tmp("view_r.json");
    let out =
        flashplan(&["plan", "--planner", "rrtconnect", "--queries", &queries, "--out", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    let first_solved = r["results"].as_array().unwrap().iter().find(|x| x["success"] == true).unwrap()["id"].clone();

    // A results file: its first solved query by default.
    let page = tmp("view_results.html");
    let out = flashplan(&[
        "view",
        "--queries",
        &queries,
        "--results",
        results.to_str().unwrap(),
        "--frames",
        "30",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let d = page_data(&page);
    assert!(d["label"].as_str().unwrap().starts_with("rrtconnect: solved"), "{}", d["label"]);
    assert_eq!(d["curve_valid"], true);
    let frames = d["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 30);
    assert!(frames.iter().all(|f| f["valid"] == true));
    assert_eq!(frames[0]["centers"], d["start"]["centers"], "the plan starts at q_init");
    assert_eq!(frames[29]["centers"], d["goal"]["centers"], "and ends at q_goal");
    let title = format!("query {first_solved} of");
    assert!(std::fs::read_to_string(&page).unwrap().contains(&title), "{title}");

    // No plan given: the straight line, which collides in a query where it is blocked.
    let blocked = (0..12u64)
        .find(|id| {
            let out = flashplan(&["validate", "--queries", &queries]);
            let line: Value =
                serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().nth(*id as usize).unwrap()).unwrap();
            line["q_init_valid"] == true && line["q_goal_valid"] == true && line["straight_line_valid"] == false
        })
        .expect("a blocked straight line among the first 12 dev queries");
    let id = blocked.to_string();
    let out =
        flashplan(&["view", "--queries", &queries, "--id", &id, "--frames", "60", "--out", page.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("COLLIDES"));
    let d = page_data(&page);
    assert_eq!(d["curve_valid"], false);
    let hits: Vec<&Value> = d["frames"].as_array().unwrap().iter().filter(|f| f["valid"] == false).collect();
    assert!(!hits.is_empty() && hits.iter().all(|f| !f["contacts"].as_array().unwrap().is_empty()));

    // A planner run on the spot: the verified learned planner never shows an invalid curve.
    let out = flashplan(&[
        "view",
        "--queries",
        &queries,
        "--id",
        &id,
        "--planner",
        "flashplan-verified",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let d = page_data(&page);
    let label = d["label"].as_str().unwrap();
    assert!(label.starts_with("flashplan-verified: "), "{label}");
    assert!(!label.starts_with("flashplan-verified: solved") || label.contains(" by "), "the stage: {label}");
    assert!(d["curve_valid"] == true || d["frames"].as_array().unwrap().is_empty(), "{}", d["curve_valid"]);

    let p = page.to_str().unwrap();
    assert_clear_error(&flashplan(&["view", "--queries", &queries, "--id", "9999", "--out", p]), &["query id 9999"]);
    assert_clear_error(&flashplan(&["view", "--queries", &queries, "--frames", "1", "--out", p]), &["--frames"]);
    assert_clear_error(
        &flashplan(&["view", "--queries", &queries, "--planner", "rrt", "--time-limit=-1", "--out", p]),
        &["--time-limit"],
    );
    let one = write("view_one.json", r#"{"planner": "x", "results": [{"id": 0, "success": false}]}"#);
    assert_clear_error(
        &flashplan(&["view", "--queries", &queries, "--results", &one, "--id", "1", "--out", p]),
        &["query id 1 has no result"],
    );
    let out = flashplan(&["view", "--queries", &queries, "--results", &one, "--planner", "rrt", "--out", p]);
    assert_eq!(out.status.code(), Some(2), "--results and --planner exclude each other");
}

#[test]
fn bench_planners_writes_csvs_and_a_plot() {
    let queries = dev_subset(4, "bench_q.json");
    let dir = tmp("bench_out");
    let out = flashplan(&[
        "bench",
        "planners",
        "--queries",
        &queries,
        "--planners",
        "rrtconnect,prm",
        "--time-limit",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let latency = std::fs::read_to_string(dir.join("latency.csv")).unwrap();
    assert_eq!(latency.lines().count(), 1 + 2 * 4);
    let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert!(summary.starts_with("planner,queries,solved,success_rate,median_us,p90_us,p99_us,max_us"));
    assert_eq!(summary.lines().count(), 3);
    let png = std::fs::read(dir.join("latency.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn bench_collision_reports_single_checks_motions_and_free_batches() {
    let queries = dev_subset(3, "bench_collision_q.json");
    let out_file = tmp("bench_collision.json");
    let out = flashplan(&["bench", "collision", "--queries", &queries, "--out", out_file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    assert_eq!(report["queries"], 3);
    // 3 queries x (q_init, q_goal + 30 random configurations).
    assert_eq!(report["is_valid_all"]["samples"], 96);
    assert_eq!(report["batch_lanes"], 8);
    // The batch and the scalar check time the same batches of free configurations.
    let batches = report["any_collision_free_batch"]["samples"].as_u64().unwrap();
    assert!(batches > 0);
    assert_eq!(report["is_valid_on_the_same_batch"]["samples"].as_u64(), Some(batches));
    let free = report["is_valid_valid_configs"]["samples"].as_u64().unwrap();
    assert!(batches * 8 <= free, "{batches} batches of 8 from {free} free configurations");
}

#[test]
fn bench_verified_compares_with_rrtconnect_and_counts_answers_within_the_deadline() {
    let queries = dev_subset(6, "bench_verified_q.json");
    let dir = tmp("bench_verified_out");
    let args = ["bench", "verified", "--queries", &queries, "--deadline", "0.002", "--rounds", "2"];
    let out = flashplan(&[&args[..], &["--out", dir.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let planners = summary["planners"].as_array().unwrap();
    assert_eq!(planners.len(), 2);
    for p in planners {
        let (solved, in_time) = (p["solved"].as_u64().unwrap(), p["solved_within_deadline"].as_u64().unwrap());
        assert!(in_time <= solved && solved <= 6, "{p}");
        assert_eq!(p["invalid_plans_returned"], 0, "{p}");
    }
    let shares: f64 = summary["verified_stage_share"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
    assert!((shares - 1.0).abs() < 1e-9, "every query has one stage: {shares}");
    // Both rounds counted; the paired difference is what one solved in time and the other did
    // not, over all rounds.
    for p in planners {
        let rounds = p["rounds"].as_array().unwrap();
        assert_eq!(rounds.len(), 2);
        assert_eq!(rounds[0]["solved_within_deadline"], p["solved_within_deadline"], "{p}");
        let total: u64 = rounds.iter().map(|r| r["solved_within_deadline"].as_u64().unwrap()).sum();
        assert_eq!(p["solved_within_deadline_all_rounds"].as_u64(), Some(total), "{p}");
        assert_eq!(p["invalid_plans_returned_all_rounds"], 0, "{p}");
        let (best, first) = (&p["answer_latency_best_of_rounds"], &p["answer_latency"]);
        assert!(best["max_us"].as_f64().unwrap() <= first["max_us"].as_f64().unwrap(), "{p}");
    }
    let only = |name: &str| summary["solved_by_one_only"][name].as_array().unwrap().len() as i64;
    let in_time = |p: usize| planners[p]["solved_within_deadline_all_rounds"].as_i64().unwrap();
    assert_eq!(in_time(0) - in_time(1), only("flashplan-verified") - only("rrtconnect"), "{summary}");
    // Stage times: the straight line runs first on every query of the first round.
    assert_eq!(summary["verified_stage_latency"]["straight_line"]["answers"], 6, "{summary}");
    assert_eq!((summary["guide_bias"].as_f64(), summary["guide_radius"].as_f64()), (Some(0.5), Some(0.8)));
    let by_network = summary["verified_network_solved"]["answers"].as_u64().unwrap();
    let network_share: f64 = ["network", "network_alternative", "network_detour"]
        .iter()
        .map(|s| summary["verified_stage_share"][s].as_f64().unwrap_or(0.0))
        .sum();
    assert_eq!(by_network as f64, (network_share * 6.0).round(), "{summary}");
    let answers = std::fs::read_to_string(dir.join("answers.csv")).unwrap();
    assert_eq!(answers.lines().count(), 1 + 2 * 2 * 6);
    // Every verified answer times its stages, the straight line first.
    for line in answers.lines().skip(1).filter(|l| l.contains(",flashplan-verified,")) {
        assert!(line.rsplit(',').next().unwrap().starts_with("straight_line:"), "{line}");
    }
    for png in ["latency.png", "latency_tail.png"] {
        assert_eq!(&std::fs::read(dir.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
}

#[test]
fn bench_network_reports_each_part_and_the_share_that_skips_the_probe() {
    let out_file = tmp("bench_network.json");
    let out =
        flashplan(&["bench", "network", "--queries", "40", "--burn-queries", "2", "--out", out_file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    let shipped = &report["shipped"];
    for part in ["planner_latency", "forward_only", "forward_same_input_repeated", "encode_only", "machine_floor"] {
        assert_eq!(shipped[part]["samples"], 40, "{part}");
        let (median, max) = (shipped[part]["median_us"].as_f64().unwrap(), shipped[part]["max_us"].as_f64().unwrap());
        assert!(median > 0.0 && median <= max, "{part}: {median} / {max}");
    }
    // The shipped model has the straight-line candidate: some of 40 random queries take it,
    // some do not (their line is blocked).
    let share = shipped["planner_latency"]["line_chosen_share"].as_f64().unwrap();
    assert!(share > 0.0 && share < 1.0, "line chosen on {share} of the queries");
    // Each mode holds its own queries, and the two hold them all.
    let modes = &shipped["planner_latency"];
    let (line, other) =
        (modes["line_chosen"]["samples"].as_u64().unwrap(), modes["line_not_chosen"]["samples"].as_u64().unwrap());
    assert_eq!(line + other, 40);
    assert!((line as f64 / 40.0 - share).abs() < 1e-12);
    // The other probe schedule timed the same queries, and chose the same candidates.
    let lazy = &shipped["planner_latency_probe_when_needed"];
    assert_eq!(lazy["samples"], 40);
    assert_eq!(lazy["line_chosen"]["samples"].as_u64().unwrap(), line);
    // Best of the rounds: each query's fastest call, so every percentile is at most the first
    // round's, with the same queries in each mode.
    assert_eq!(shipped["rounds"], 3);
    for (single, best) in [
        ("planner_latency", "planner_latency_best_of_rounds"),
        ("planner_latency_probe_when_needed", "planner_latency_probe_when_needed_best_of_rounds"),
    ] {
        let (single, best) = (&shipped[single], &shipped[best]);
        assert_eq!(best["line_chosen"]["samples"].as_u64().unwrap(), line);
        for p in ["median_us", "p90_us", "p99_us", "max_us"] {
            assert!(best[p].as_f64().unwrap() <= single[p].as_f64().unwrap(), "{p}: {best} vs {single}");
        }
    }
    assert!(shipped["machine_floor"]["chain_length"].as_u64().unwrap() > 0);
    assert_eq!(report["paper_sized"]["forward_only"]["samples"], 40);
}

#[test]
fn timing_and_catch_commands() {
    let queries = dev_subset(6, "timing_q.json");
    let results = tmp("timing_r.json");
    let out = flashplan(&[
        "plan",
        "--planner",
        "rrtconnect",
        "--queries",
        &queries,
        "--out",
        results.to_str().unwrap(),
        "--end-effector",
        "hand",
    ]);
    assert!(out.status.success());
    let out = flashplan(&["timing", "--results", results.to_str().unwrap(), "--end-effector", "hand"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t: Value = serde_json::from_slice(&out.stdout).unwrap();
    let paths = t["paths"].as_array().unwrap();
    assert!(!paths.is_empty());
    for p in paths {
        assert!(p["t_star"].as_f64().unwrap() > 0.0);
        assert!(["torque", "velocity"].contains(&p["binding"].as_str().unwrap()));
    }
    assert_clear_error(&flashplan(&["timing", "--results", results.to_str().unwrap(), "--alpha", "0"]), &["alpha"]);
    // TOPP: never slower than the uniform scaling, with the sampled trajectories written.
    let traj = tmp("timing_traj.json");
    let out = flashplan(&[
        "timing",
        "--results",
        results.to_str().unwrap(),
        "--end-effector",
        "hand",
        "--method",
        "topp",
        "--trajectory-out",
        traj.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t: Value = serde_json::from_slice(&out.stdout).unwrap();
    for p in t["paths"].as_array().unwrap() {
        let (topp, uniform) = (p["t_topp"].as_f64().unwrap(), p["t_star"].as_f64().unwrap());
        assert!(topp > 0.0 && topp <= uniform * (1.0 + 1e-9), "{topp} vs {uniform}");
    }
    let tr: Value = serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
    let first = &tr["trajectories"][0];
    let t_samples = first["t"].as_array().unwrap();
    assert!(t_samples.len() >= 100 && first["qdd"].as_array().unwrap().len() == t_samples.len());
    assert!((t_samples.last().unwrap().as_f64().unwrap() - first["duration_s"].as_f64().unwrap()).abs() < 1e-9);
    assert_clear_error(
        &flashplan(&["timing", "--results", results.to_str().unwrap(), "--method", "fastest"]),
        &["uniform or topp"],
    );

    let dir = tmp("catch_out");
    let out = flashplan(&[
        "catch",
        "--planners",
        "rrtconnect,prm",
        "--timing",
        "topp,uniform",
        "--episodes",
        "4",
        "--sweep-throws",
        "2",
        "--sweep-min",
        "8",
        "--sweep-max",
        "8.25",
        "--view-episode",
        "1",
        "--sweep-episodes",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Fig. 9: the episode's page carries the ball per frame and the intercept point.
    let page = std::fs::read_to_string(dir.join("episode-1.html")).unwrap();
    assert!(page.contains("\"intercept\":[0.8,") && page.contains("\"ball\":[") && page.contains("\"t\":"));
    let table = std::fs::read_to_string(dir.join("table1.csv")).unwrap();
    assert!(table.starts_with("planner,timing,latency,episodes,success_rate,avg_t_control_ms,avg_t_plan_ms"));
    assert_eq!(table.lines().count(), 5, "two planners x two timings");
    let episodes = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    // Each sweep step's throws run for every row; the sweep stops early when all rows fall below 50 %.
    let sweep_rows = episodes.lines().filter(|l| l.starts_with("sweep,")).count();
    assert_eq!(episodes.lines().filter(|l| l.starts_with("baseline,")).count(), 4 * 4);
    assert!(sweep_rows == 2 * 4 || sweep_rows == 2 * 2 * 4, "{sweep_rows}");
    let md = std::fs::read_to_string(dir.join("table1.md")).unwrap();
    assert!(md.contains("| rrtconnect / topp |") && md.contains("| prm / uniform |"));
    assert!(md.contains("Catch-ready configuration q = ["));
    let lat = write("latency.txt", "1.5\n300\n");
    let queries = tmp("catch_queries.json");
    let out = flashplan(&[
        "catch",
        "--planners",
        "",
        "--replay",
        &format!("rrtconnect={lat}"),
        "--zero-latency",
        "--episodes",
        "2",
        "--sweep-throws",
        "0",
        "--queries-out",
        queries.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("table1.csv")).unwrap();
    assert!(csv.contains("rrtconnect replayed,topp,replay,2,") && csv.contains("zero latency,topp,zero,2,"), "{csv}");
    let episodes = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    // Episode 1 replays 300 ms: more than most flights leave.
    assert!(episodes.lines().any(|l| l.contains("rrtconnect replayed") && l.contains(",0.300000,")), "{episodes}");
    let q = flashplan_scene::QueryFile::from_path(&queries).unwrap();
    assert!(!q.queries.is_empty() && q.queries.len() <= 2);
    assert_clear_error(
        &flashplan(&["catch", "--planners", "nope", "--out", dir.to_str().unwrap()]),
        &["unknown planner"],
    );
    assert_clear_error(
        &flashplan(&["catch", "--replay", "rrtconnect", "--out", dir.to_str().unwrap()]),
        &["NAME=FILE"],
    );
    assert_clear_error(&flashplan(&["catch", "--timing", "fast", "--out", dir.to_str().unwrap()]), &["unknown timing"]);
    assert_clear_error(
        &flashplan(&["catch", "--episodes", "2", "--view-episode", "5", "--out", dir.to_str().unwrap()]),
        &["--view-episode 5"],
    );
    assert_clear_error(
        &flashplan(&["catch", "--launch-x", "0.5", "--out", dir.to_str().unwrap()]),
        &["in front of the plane"],
    );
    assert_clear_error(
        &flashplan(&["catch", "--speed", "10", "--out", dir.to_str().unwrap()]),
        &["two finite numbers"],
    );
}

/// `catch` with perception: re-planning rows beside one-shot ones, the noise sweep's CSV and
/// PNG, the re-planning episode's page, and bad perception settings as clear errors.
#[test]
fn catch_with_noisy_perception_replans_sweeps_the_noise_and_rejects_bad_settings() {
    let dir = tmp("catch_perception");
    let d = dir.to_str().unwrap();
    let out = flashplan(&[
        "catch",
        "--planners",
        "rrtconnect",
        "--episodes",
        "3",
        "--sweep-throws",
        "0",
        "--perception-noise",
        "0.005",
        "--noise-sweep",
        "0,0.01",
        "--view-episode",
        "0",
        "--out",
        d,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = std::fs::read_to_string(dir.join("table1.csv")).unwrap();
    assert!(table.lines().next().unwrap().ends_with(",perception_noise_m,replan,avg_replans,p99_replan_ms"));
    assert!(table.contains("\nrrtconnect,topp,live,3,") && table.contains("\nrrtconnect re-planning,topp,live,3,"));
    assert!(table.lines().filter(|l| l.contains(",0.005,")).count() == 2, "{table}");
    let noise = std::fs::read_to_string(dir.join("noise.csv")).unwrap();
    assert_eq!(noise.lines().count(), 1 + 2 * 2, "two rows at two noises:\n{noise}");
    assert!(noise.contains("rrtconnect re-planning,true,0.01,3,"), "{noise}");
    assert!(std::fs::metadata(dir.join("noise.png")).unwrap().len() > 1000);
    let page = std::fs::read_to_string(dir.join("episode-0-replan.html")).unwrap();
    assert!(page.contains("\"estimate\":[0.8,") && page.contains("\"estimate_std\":[") && page.contains("\"plan\":"));
    for (flag, value, needle) in [
        ("--perception-noise", "-0.001", "perception noise"),
        ("--observation-rate", "0", "observation rate"),
        ("--observation-delay-ms", "-5", "observation delay"),
        ("--replan-lead-ms", "0", "re-plan lead"),
        ("--noise-sweep", "0,-0.01", "--noise-sweep"),
    ] {
        assert_clear_error(&flashplan(&["catch", &format!("{flag}={value}"), "--out", d]), &[needle]);
    }
}

#[test]
fn quick_report_regenerates_figures_and_table() {
    let dir = tmp("report");
    let out = flashplan(&["report", "--quick", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let index = std::fs::read_to_string(dir.join("index.md")).unwrap();
    for needle in [
        "Fig. 4",
        "Fig. 5",
        "Fig. 6",
        "Fig. 7",
        "Fig. 8",
        "Table I",
        "| rrtconnect / topp |",
        "| flashplan / topp |",
        "| flashplan-verified / uniform |",
        "| zero latency / topp |",
        "feasibility_accuracy",
    ] {
        assert!(index.contains(needle), "{needle} missing from index.md");
    }
    for png in [
        "fig4/latency.png",
        "figures/trajectory_rrtconnect.png",
        "figures/spatial_rrtconnect.png",
        "figures/spatial_flashplan.png",
        "figures/fig8_feasibility_accuracy.png",
    ] {
        assert_eq!(&std::fs::read(dir.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
    assert!(std::fs::read_dir(dir.join("figures"))
        .unwrap()
        .filter_map(|e| e.ok())
        .any(|e| e.file_name().to_string_lossy().starts_with("paths_")));
}

#[test]
fn dataset_generation_is_byte_identical_across_threads_and_shards() {
    let gen = |dir: &PathBuf, threads: &str, shard: Option<&str>| {
        let mut args = vec!["dataset", "generate", "--samples", "24", "--seed", "4", "--out", dir.to_str().unwrap()];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        let out = Command::new(env!("CARGO_BIN_EXE_flashplan"))
            .args(&args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    };
    let (a, b, s0, s1, m) = (tmp("ds_a"), tmp("ds_b"), tmp("ds_s0"), tmp("ds_s1"), tmp("ds_m"));
    gen(&a, "1", None);
    gen(&b, "2", None);
    gen(&s0, "2", Some("0/2"));
    gen(&s1, "1", Some("1/2"));
    let out =
        flashplan(&["dataset", "merge", "--out", m.to_str().unwrap(), s0.to_str().unwrap(), s1.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = |d: &PathBuf| std::fs::read(d.join("dataset.safetensors")).unwrap();
    assert_eq!(bytes(&a), bytes(&b), "thread count changed the dataset");
    assert_eq!(bytes(&a), bytes(&m), "merged shards differ from the unsharded dataset");
    let meta: Value = serde_json::from_str(&std::fs::read_to_string(m.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["counts"]["requested"], 24);
    assert_clear_error(
        &flashplan(&["dataset", "generate", "--samples", "5", "--shard", "3/2", "--out", a.to_str().unwrap()]),
        &["--shard"],
    );
    assert_clear_error(
        &flashplan(&["dataset", "generate", "--samples", "5", "--expert-restarts", "0", "--out", a.to_str().unwrap()]),
        &["--expert-restarts"],
    );
    let out =
        flashplan(&["dataset", "merge", "--out", m.to_str().unwrap(), s0.to_str().unwrap(), s0.to_str().unwrap()]);
    assert_clear_error(&out, &["overlap"]);
}

#[test]
fn train_with_a_detour_library_tunes_both_thresholds_and_tune_redoes_it() {
    let data = tmp("detour_ds");
    let out = flashplan(&["dataset", "generate", "--samples", "40", "--seed", "3", "--out", data.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = tmp("detour_model");
    let (d, m) = (data.to_str().unwrap(), model.to_str().unwrap());
    let train =
        |rows: &str| flashplan(&["train", "--data", d, "--out", m, "--epochs", "1", "--batch", "8", "--detours", rows]);
    let out = train("4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let config: Value = serde_json::from_slice(&std::fs::read(model.join("config.json")).unwrap()).unwrap();
    let rows = config["network"]["detours"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.as_array().map(Vec::len) == Some(42)), "rows of (N - 2) x 7 offsets");
    let training: Value = serde_json::from_slice(&std::fs::read(model.join("training.json")).unwrap()).unwrap();
    assert_eq!(training["detours"], 4);
    let tuned = &training["straight_line_threshold"];
    assert_eq!(tuned["valid_rate_by_thresholds"].as_array().map(Vec::len), Some(35), "5 x 7 pairs tried: {tuned}");
    assert_eq!(config["network"]["detour_threshold"], tuned["detour_threshold"]);
    assert!(std::fs::read_to_string(model.join("metrics.csv")).unwrap().contains("val_detour_loss"));
    // `tune` redoes the search and rewrites config.json with the same choice.
    let out = flashplan(&["tune", "--model", m, "--data", d]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((&again["chosen"], &again["detour_threshold"]), (&tuned["chosen"], &tuned["detour_threshold"]));
    // eval reports what the detour head did.
    let out = flashplan(&["eval", "--model", m, "--data", d, "--split", "train", "--detour-threshold", "0.1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["detour_threshold"], 0.1);
    assert!(e["detour_chosen_rate"].as_f64().is_some_and(|v| (0.0..=1.0).contains(&v)), "{}", e["detour_chosen_rate"]);
    assert!(std::fs::read_to_string(model.join("metrics.csv")).unwrap().contains("val_detour_rank_loss"));
    // --init goes on from the model: same network config (library included), recorded.
    let tuned_model = tmp("detour_model_tuned");
    let t = tuned_model.to_str().unwrap();
    let init = |extra: &[&str]| {
        let mut a = vec!["train", "--data", d, "--out", t, "--epochs", "1", "--batch", "8", "--init", m];
        a.extend_from_slice(extra);
        flashplan(&a)
    };
    let out = init(&["--detour-rank-weight", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again: Value = serde_json::from_slice(&std::fs::read(tuned_model.join("config.json")).unwrap()).unwrap();
    assert_eq!(again["network"]["detours"], config["network"]["detours"], "the library is the initial model's");
    let training: Value = serde_json::from_slice(&std::fs::read(tuned_model.join("training.json")).unwrap()).unwrap();
    assert_eq!(training["init"], m);
    assert_eq!(training["loss_weights"]["detour_rank"], 2.0);
    // A detour hidden layer on the model's other weights: a new detour head, the rest kept.
    let out = init(&["--detour-hidden", "8"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let widened: Value = serde_json::from_slice(&std::fs::read(tuned_model.join("config.json")).unwrap()).unwrap();
    assert_eq!(widened["network"]["detour_hidden"], 8);
    assert_eq!(widened["network"]["detours"], config["network"]["detours"]);
    let out = flashplan(&["eval", "--model", t, "--data", d, "--split", "train"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The detour probe added to the widened model (zero weights: it starts as it was), then
    // planned with: the probe is encoded for every query.
    let probed = tmp("detour_model_probed");
    let p = probed.to_str().unwrap();
    let args =
        ["train", "--data", d, "--out", p, "--epochs", "1", "--batch", "8", "--init", t, "--detour-probe", "true"];
    let out = flashplan(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let config_p: Value = serde_json::from_slice(&std::fs::read(probed.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        (&config_p["network"]["detour_probe"], &config_p["network"]["detour_hidden"]),
        (&serde_json::json!(true), &serde_json::json!(8))
    );
    let out = flashplan(&["eval", "--model", p, "--data", d, "--split", "train"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Not without a detour hidden layer (the first model has none).
    assert_clear_error(&init(&["--detour-probe", "true"]), &["detour_probe", "detour_hidden"]);
    assert_clear_error(&init(&["--detours", "8"]), &["--init", "--detours"]);
    assert_clear_error(&init(&["--detour-rank-weight=-1"]), &["--detour-rank-weight", "-1"]);
    let out = flashplan(&["train", "--data", d, "--out", t, "--epochs", "1", "--init", "/nonexistent/model"]);
    assert_clear_error(&out, &["/nonexistent/model"]);
    // More rows than the training split has detours: a clear error.
    assert_clear_error(&train("1000"), &["1000 detours", "detouring labels"]);
    let out = flashplan(&["tune", "--model", "/nonexistent/model", "--data", d]);
    assert_clear_error(&out, &["/nonexistent/model"]);
}

#[test]
fn train_eval_and_plan_with_the_learned_planner() {
    let data = tmp("net_ds");
    let out = flashplan(&["dataset", "generate", "--samples", "40", "--seed", "3", "--out", data.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = tmp("net_model");
    let out = flashplan(&[
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--epochs",
        "2",
        "--batch",
        "8",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["config.json", "model.safetensors", "metrics.csv", "training.json"] {
        assert!(model.join(f).is_file(), "{f} missing");
    }
    assert_eq!(&std::fs::read(model.join("fig8_feasibility_accuracy.png")).unwrap()[1..4], b"PNG");
    assert_eq!(std::fs::read_to_string(model.join("metrics.csv")).unwrap().lines().count(), 3);
    // The straight-line threshold was tuned on the validation split and written into config.json.
    let training: Value = serde_json::from_slice(&std::fs::read(model.join("training.json")).unwrap()).unwrap();
    let config: Value = serde_json::from_slice(&std::fs::read(model.join("config.json")).unwrap()).unwrap();
    let tuned = &training["straight_line_threshold"];
    assert_eq!(tuned["valid_rate_by_thresholds"].as_array().map(Vec::len), Some(5), "{tuned}");
    assert_eq!(config["network"]["straight_line_threshold"], tuned["chosen"]);
    assert_eq!(config["network"]["probe_points"], serde_json::json!([2, 3, 4, 5]), "the default probe points");
    // Probe points that are not 1, 2 or 4 increasing interior ones are refused before training.
    let refused = tmp("net_model_bad_probe");
    let (d, m) = (data.to_str().unwrap(), refused.to_str().unwrap());
    let args = ["train", "--data", d, "--out", m, "--epochs", "1", "--detours", "2", "--detour-hidden", "4"];
    let out = flashplan(&[&args[..], &["--detour-probe", "true", "--probe-points", "4,3"]].concat());
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("probe_points [4, 3]"));
    let out = flashplan(&[&args[..], &["--probe-points", "3,4"]].concat());
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("needs --detour-probe true"));
    // The network's sizes from flags: the config saved beside the weights holds them.
    let small = tmp("net_model_small");
    let sizes =
        ["--context-channels", "4", "--residual-blocks", "1", "--map-channels", "4,8,8,8", "--mlp-hidden", "16"];
    let out =
        flashplan(&[&["train", "--data", d, "--out", small.to_str().unwrap(), "--epochs", "1"][..], &sizes].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let config: Value = serde_json::from_slice(&std::fs::read(small.join("config.json")).unwrap()).unwrap();
    let n = &config["network"];
    assert_eq!((&n["context_channels"], &n["residual_blocks"]), (&serde_json::json!(4), &serde_json::json!(1)));
    assert_eq!((&n["map_channels"], &n["mlp_hidden"]), (&serde_json::json!([4, 8, 8, 8]), &serde_json::json!([16])));
    let out = flashplan(&[
        "plan",
        "--planner",
        "flashplan",
        "--model",
        small.to_str().unwrap(),
        "--queries",
        &dev_subset(2, "small_q.json"),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Sizes cannot change under --init (the weights would not fit), nor be unusable.
    let init = ["--init", small.to_str().unwrap(), "--context-channels", "8"];
    let out = flashplan(&[&["train", "--data", d, "--out", m, "--epochs", "1"][..], &init].concat());
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--context-channels"));
    let out =
        flashplan(&[&["train", "--data", d, "--out", m, "--epochs", "1"][..], &["--map-channels", "8,0"]].concat());
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("map_channels"));

    // eval on a dataset split: the documented keys, rates in [0, 1].
    let out =
        flashplan(&["eval", "--model", model.to_str().unwrap(), "--data", data.to_str().unwrap(), "--split", "train"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["n"], 32);
    for key in ["feasibility_accuracy", "collision_free_rate", "valid_rate", "raw_goal_error_rad"] {
        let v = e[key].as_f64().unwrap_or_else(|| panic!("{key}: {}", e[key]));
        assert!(v >= 0.0 && (key == "raw_goal_error_rad" || v <= 1.0), "{key} = {v}");
    }
    assert!(e.get("precision").is_some() && e.get("recall").is_some());
    assert!(e["valid_rate"].as_f64().unwrap() <= e["collision_free_rate"].as_f64().unwrap());
    // The valid rate splits into the queries whose straight line is clear and those where it is blocked.
    let line = e["reference_straight_line_valid_rate"].as_f64().unwrap();
    let part = |key: &str, weight: f64| e[key].as_f64().map_or(0.0, |v| v * weight);
    let recombined =
        part("valid_rate_when_straight_line_clear", line) + part("valid_rate_when_straight_line_blocked", 1.0 - line);
    assert!((recombined - e["valid_rate"].as_f64().unwrap()).abs() < 1e-9, "{e}");

    // plan with the embedded default model, then validate its results independently.
    let queries = dev_subset(5, "net_q.json");
    let results = tmp("net_results.json");
    let out = flashplan(&["plan", "--planner", "flashplan", "--queries", &queries, "--out", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    for row in r["results"].as_array().unwrap() {
        if row["status"] == "invalid_start" || row["status"] == "invalid_goal" {
            continue;
        }
        let f = row["feasibility"].as_f64().unwrap();
        assert_eq!(row["success"].as_bool().unwrap(), f >= 0.5);
        assert_eq!(row["path"].as_array().unwrap().len(), 8);
        assert_eq!(row["times"].as_array().unwrap().len(), 8);
    }
    let out = flashplan(&["validate", "--queries", &queries, "--results", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The probe on every query plans the same paths; an unknown schedule is refused.
    let every = tmp("net_results_every.json");
    let out = flashplan(&[
        "plan",
        "--planner",
        "flashplan",
        "--probe",
        "every-query",
        "--queries",
        &queries,
        "--out",
        every.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: Value = serde_json::from_str(&std::fs::read_to_string(&every).unwrap()).unwrap();
    for (a, b) in r["results"].as_array().unwrap().iter().zip(e["results"].as_array().unwrap()) {
        assert_eq!((&a["path"], &a["feasibility"], &a["status"]), (&b["path"], &b["feasibility"], &b["status"]));
    }
    let out = flashplan(&["plan", "--planner", "flashplan", "--probe", "always", "--queries", &queries]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("every-query"));
    // The same queries with the freshly trained model (and its own card) also plan.
    let out = flashplan(&["plan", "--planner", "flashplan", "--model", model.to_str().unwrap(), "--queries", &queries]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    // Bad input: clear errors.
    assert_clear_error(&flashplan(&["eval", "--split", "test"]), &["--data", "--queries"]);
    assert_clear_error(&flashplan(&["eval", "--data", data.to_str().unwrap(), "--split", "nope"]), &["--split `nope`"]);
    assert_clear_error(
        &flashplan(&["train", "--data", data.to_str().unwrap(), "--out", model.to_str().unwrap(), "--preset", "huge"]),
        &["unknown preset"],
    );
    assert_clear_error(
        &flashplan(&["plan", "--planner", "flashplan", "--model", "/nonexistent/model", "--queries", &queries]),
        &["/nonexistent/model", "not a directory"],
    );
    assert_clear_error(
        &flashplan(&[
            "plan",
            "--planner",
            "flashplan",
            "--model",
            model.to_str().unwrap(),
            "--queries",
            &queries,
            "--end-effector",
            "hand",
        ]),
        &["trained for end effector `catcher`"],
    );
}

#[test]
fn bench_planners_all_with_another_end_effector_runs_without_the_catcher_model() {
    let queries = dev_subset(2, "bench_hand_q.json");
    let dir = tmp("bench_hand");
    let args = ["bench", "planners", "--queries", &queries, "--time-limit", "0.05", "--end-effector", "hand"];
    let out = flashplan(&[&args[..], &["--planners", "all", "--out", dir.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("without flashplan"));
    let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 8, "the paper's eight planners: {summary}");
    assert!(!summary.contains("flashplan"));
    // Asked for by name, the mismatch is an error before any planner runs.
    let named = tmp("bench_hand_named");
    let out =
        flashplan(&[&args[..], &["--planners", "rrtconnect,flashplan", "--out", named.to_str().unwrap()]].concat());
    assert_clear_error(&out, &["trained for end effector `catcher`"]);
    assert!(!named.join("summary.csv").exists());
}

#[test]
fn the_shipped_models_inertia_warning_is_printed_by_robot_info_only() {
    let info = flashplan(&["robot", "info"]);
    assert!(info.status.success());
    assert!(String::from_utf8_lossy(&info.stderr).contains("panda_link4"));
    assert!(String::from_utf8_lossy(&info.stdout).contains("triangle inequality"));
    let file = tmp("quiet_scenes.json");
    let out = flashplan(&["scenes", "--count", "2", "--seed", "1", "--out", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning:"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn primitive_scenes_go_through_every_command() {
    let queries = tmp("prim.json");
    let q = queries.to_str().unwrap();
    let out = flashplan(&["scenes", "--count", "12", "--seed", "3", "--generator", "random-primitives-v1", "--out", q]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let file: Value = serde_json::from_str(&std::fs::read_to_string(&queries).unwrap()).unwrap();
    assert!(file["queries"].as_array().unwrap().iter().all(|q| !q["obstacles"].as_array().unwrap().is_empty()));
    let out = flashplan(&["validate", "--queries", q]);
    assert!(out.status.success());
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains(r#""q_init_valid":12"#) && summary.contains(r#""q_goal_valid":12"#), "{summary}");
    for planner in ["rrtconnect", "prm", "flashplan-verified"] {
        let results = tmp(&format!("prim_{planner}.json"));
        let out = flashplan(&["plan", "--planner", planner, "--queries", q, "--out", results.to_str().unwrap()]);
        assert!(out.status.success(), "{planner}: {}", String::from_utf8_lossy(&out.stderr));
        let out = flashplan(&["validate", "--queries", q, "--results", results.to_str().unwrap()]);
        let text = String::from_utf8_lossy(&out.stdout);
        let last: Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
        let s = &last["summary"];
        assert_eq!(s["success"], s["executed_curve_valid"], "{planner}: every claimed plan valid: {s}");
        assert!(s["success"].as_u64().unwrap() >= 10, "{planner}: {s}");
    }
    // The plain network encodes the primitives and predicts (its raw trajectories are not
    // verified: validate reports how many hold).
    let results = tmp("prim_flashplan.json");
    let out = flashplan(&["plan", "--planner", "flashplan", "--queries", q, "--out", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = flashplan(&["validate", "--queries", q, "--results", results.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = tmp("prim.html");
    let out = flashplan(&["view", "--queries", q, "--planner", "rrtconnect", "--out", page.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&page).unwrap().contains(r#""obstacles":[["#));
    let out = flashplan(&["bench", "collision", "--queries", q]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_clear_error(
        &flashplan(&["import", "mbm", "/nonexistent-mbm", "--out", tmp("mbm").to_str().unwrap()]),
        &["cannot read"],
    );
}

/// Output piped into a reader that stops after one line (`| head -1`) ends the run without a
/// panic message.
#[test]
fn a_closed_output_pipe_ends_the_run_quietly() {
    use std::io::{BufRead, BufReader};
    // More verdict lines than a pipe buffers (64 KiB), so writes go on after the reader is gone.
    let queries = tmp("many.json");
    let q = queries.to_str().unwrap();
    assert!(flashplan(&["scenes", "--count", "3000", "--seed", "5", "--out", q]).status.success());
    let mut child = Command::new(env!("CARGO_BIN_EXE_flashplan"))
        .args(["validate", "--queries", q])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs");
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.contains("\"id\":0"), "{first}");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `validate --results --certified` certifies each executed curve in continuous time beside the
/// sampled verdicts; `--resolution` sets the sampled checks' step.
#[test]
fn validate_certifies_results_and_takes_a_resolution() {
    let queries = dev_subset(20, "cert.json");
    let results = tmp("cert_results.json");
    let r = results.to_str().unwrap();
    assert!(flashplan(&["plan", "--planner", "rrtconnect", "--queries", &queries, "--out", r]).status.success());
    let out = flashplan(&["validate", "--queries", &queries, "--results", r, "--certified"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let last: Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    let s = &last["summary"];
    let (valid, certified) =
        (s["executed_curve_valid"].as_u64().unwrap(), s["executed_curve_certified"].as_u64().unwrap());
    assert!(valid >= 10 && certified <= valid && certified + 2 >= valid, "{s}");
    let first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert!(first["executed_curve_certified"].is_boolean());
    // Without --certified the field is absent.
    let plain = flashplan(&["validate", "--queries", &queries, "--results", r]);
    assert!(!String::from_utf8_lossy(&plain.stdout).contains("certified"));
    let coarse = flashplan(&["validate", "--queries", &queries, "--resolution", "0.2"]);
    assert!(coarse.status.success());
    assert!(String::from_utf8_lossy(&coarse.stdout).contains(r#""motion_resolution_rad":0.2"#));
    assert_clear_error(&flashplan(&["validate", "--queries", &queries, "--resolution", "0"]), &["resolution"]);
    assert_clear_error(
        &flashplan(&["validate", "--queries", &queries, "--certified"]),
        &["--certified applies to --results"],
    );
}

/// `dataset generate --resume-shards`: a run killed after some shards are written, started
/// again with the same arguments, skips them and ends with the dataset an uninterrupted
/// (unsharded) run writes.
#[test]
fn a_killed_dataset_run_resumes_by_shard_to_the_same_dataset() {
    let (killed, whole) = (tmp("ds_killed"), tmp("ds_whole"));
    let _ = std::fs::remove_dir_all(&killed);
    let args = |out: &std::path::Path| {
        ["dataset", "generate", "--samples", "400", "--seed", "9", "--out", out.to_str().unwrap()]
            .map(str::to_string)
            .to_vec()
    };
    let mut resumable = args(&killed);
    resumable.extend(["--resume-shards".to_string(), "8".to_string()]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_flashplan"))
        .args(&resumable)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("binary runs");
    let first = killed.join("shards").join("0-of-8").join("meta.json");
    while !first.exists() {
        assert!(child.try_wait().unwrap().is_none() || first.exists(), "the run ended without shard 0");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = std::fs::metadata(&first).unwrap().modified().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_flashplan")).args(&resumable).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("shard 0/8: already written, skipped"));
    assert_eq!(std::fs::metadata(&first).unwrap().modified().unwrap(), kept, "shard 0 was not rewritten");
    assert!(flashplan(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>()).status.success());
    let bytes = |d: &std::path::Path| std::fs::read(d.join("dataset.safetensors")).unwrap();
    assert!(bytes(&killed) == bytes(&whole), "the resumed dataset differs from an uninterrupted run's");
    assert_clear_error(
        &flashplan(&[
            "dataset",
            "generate",
            "--samples",
            "4",
            "--out",
            killed.to_str().unwrap(),
            "--resume-shards",
            "0",
        ]),
        &["--resume-shards must be at least 1"],
    );
}

/// `train --resume`: a training (on a random-primitives-v1 dataset) killed (SIGKILL) after its
/// first epoch, started again with `--resume` and the same arguments, ends with the weights
/// and the tuned config of an uninterrupted run.
#[test]
fn a_killed_training_resumes_to_the_weights_of_an_uninterrupted_run() {
    // On rotated boxes, cylinders, capsules and spheres: training encodes them too.
    let data = tmp("resume_ds");
    let d = data.to_str().unwrap();
    let generate = ["dataset", "generate", "--samples", "48", "--seed", "4", "--generator", "random-primitives-v1"];
    let out = flashplan(&[&generate[..], &["--out", d]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: Value = serde_json::from_slice(&std::fs::read(data.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["expert"]["scenes"], "random-primitives-v1");
    let (killed, whole) = (tmp("resume_killed"), tmp("resume_whole"));
    let _ = std::fs::remove_dir_all(&killed);
    let args = |out: &std::path::Path| {
        let d = data.to_str().unwrap();
        ["train", "--data", d, "--out", out.to_str().unwrap(), "--epochs", "6", "--batch", "8", "--seed", "2"]
            .map(str::to_string)
            .to_vec()
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_flashplan"))
        .args(args(&killed))
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("binary runs");
    let state = killed.join("resume.json");
    while !state.exists() {
        assert!(child.try_wait().unwrap().is_none() || state.exists(), "the run ended without a resume state");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done: Value = serde_json::from_slice(&std::fs::read(&state).unwrap()).unwrap();
    assert!(done["epoch"].as_u64().unwrap() < 6, "killed before the end: {}", done["epoch"]);
    let mut resume = args(&killed);
    resume.push("--resume".into());
    let out = Command::new(env!("CARGO_BIN_EXE_flashplan")).args(&resume).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = flashplan(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tensors = |d: &std::path::Path| {
        let bytes = std::fs::read(d.join("model.safetensors")).unwrap();
        let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let mut all: Vec<(String, Vec<u8>)> =
            file.tensors().into_iter().map(|(name, view)| (name, view.data().to_vec())).collect();
        all.sort();
        all
    };
    assert!(tensors(&killed) == tensors(&whole), "the resumed weights differ from an uninterrupted run's");
    let config = |d: &std::path::Path| std::fs::read_to_string(d.join("config.json")).unwrap();
    assert_eq!(config(&killed), config(&whole), "config.json (the tuned thresholds)");
    // Resuming where no run was is a clear error.
    let mut nothing = args(&tmp("resume_nothing"));
    nothing.push("--resume".into());
    assert_clear_error(
        &flashplan(&nothing.iter().map(String::as_str).collect::<Vec<_>>()),
        &["--resume", "resume.json"],
    );
}

/// `bench soak`: every answer checked, certified or audited, panics counted, memory reported.
#[test]
fn a_short_soak_checks_every_answer() {
    let out = tmp("soak.json");
    let run = flashplan(&[
        "bench",
        "soak",
        "--queries",
        "40",
        "--verified-queries",
        "60",
        "--planners",
        "rrtconnect,flashplan-verified",
        "--chunk",
        "25",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let rows = report.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, queries) in rows.iter().zip([40, 60]) {
        assert_eq!(row["queries"], queries, "{row}");
        assert!(row["solved"].as_u64().unwrap() * 10 >= queries * 8, "{row}");
        for zero in ["invalid_sampled", "audit_failures", "errors", "panics"] {
            assert_eq!(row[zero], 0, "{zero}: {row}");
        }
        assert!(
            row["rss_start_mib"].as_f64().unwrap() > 0.0
                && row["rss_peak_mib"].as_f64().unwrap() >= row["rss_start_mib"].as_f64().unwrap()
        );
        // One reading per chunk that completes a tenth of the run (chunks of 25: 40 queries
        // cross tenths after 25 and 40, 60 after 25, 50 and 60), none above the peak.
        let tenths: Vec<f64> = row["rss_tenths_mib"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(tenths.len(), if queries == 40 { 2 } else { 3 }, "{row}");
        assert!(tenths.iter().all(|&r| r > 0.0 && r <= row["rss_peak_mib"].as_f64().unwrap()), "{row}");
    }
    assert_clear_error(&flashplan(&["bench", "soak", "--chunk", "0"]), &["--chunk must be at least 1"]);
}
