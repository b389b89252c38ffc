//! `flashplan report --out DIR [--quick]`: regenerates Fig. 4-8, the FlashPlan evaluation and
//! Table I on the shipped model and default settings into DIR with an index.md.
//! Each part runs as this same binary with the documented command, so the report is exactly
//! what a user gets by running them one by one.
use crate::error::CliResult;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Args;

#[derive(Args)]
pub struct ReportArgs {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// CI-sized run (30 dev queries, 50 catching episodes, a short sweep, a coarse grid).
    #[arg(long)]
    quick: bool,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(args: ReportArgs) -> CliResult<()> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let dir = |name: &str| args.out.join(name).display().to_string();
    let seed = args.seed.to_string();
    let queries = if args.quick {
        let dev = flashplan_scene::QueryFile::from_json(include_str!("../../../data/queries-dev.json"))?;
        let mut sub = dev.clone();
        sub.queries.truncate(30);
        let p = args.out.join("queries-dev-30.json");
        sub.write(&p)?;
        p.display().to_string()
    } else {
        let p = args.out.join("queries-dev.json");
        crate::plan_cmd::write_file(&p, include_str!("../../../data/queries-dev.json"))?;
        p.display().to_string()
    };
    let (episodes, sweep, grid) = if args.quick { ("50", "5", "7") } else { ("1000", "100", "15") };
    let (fresh_count, fresh) = (if args.quick { "50" } else { "1000" }, dir("queries-fresh.json"));
    let fresh_seed = (1000 + args.seed).to_string();
    let eval = dir("flashplan_eval.json");
    let fig4 = dir("fig4");
    let table1 = dir("table1");
    let figs = dir("figures");
    // OMPL's RRT-Connect and EST latencies on the same catching queries
    // (bench/peers/ompl_catch_latency.py).
    let mut replays = Vec::new();
    for (name, text) in [
        ("rrtconnect", include_str!("../../../bench/results/catch/ompl_rrtconnect_latency_ms.txt")),
        ("est", include_str!("../../../bench/results/catch/ompl_est_latency_ms.txt")),
    ] {
        let file = args.out.join(format!("ompl_{name}_latency_ms.txt"));
        flashplan_scene::io::write_atomic(&file, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        replays.push(format!("{name}={}", file.display()));
    }
    let steps: Vec<(&str, Vec<&str>)> = vec![
        (
            "Fig. 4",
            vec!["bench", "planners", "--queries", &queries, "--planners", "all", "--time-limit", "2", "--out", &fig4],
        ),
        ("Fig. 5", vec!["figures", "spatial", "--planners", "rrtconnect,flashplan", "--grid", grid, "--out", &figs]),
        ("Fig. 6", vec!["figures", "paths", "--planners", "rrtconnect,flashplan", "--out", &figs]),
        ("Fig. 7", vec!["figures", "trajectory", "--planners", "rrtconnect,flashplan", "--out", &figs]),
        ("Fig. 8", vec!["figures", "training", "--out", &figs]),
        ("fresh queries", vec!["scenes", "--count", fresh_count, "--seed", &fresh_seed, "--out", &fresh]),
        ("FlashPlan eval", vec!["eval", "--queries", &fresh, "--out", &eval]),
        (
            "Table I",
            vec![
                "catch",
                "--planners",
                "flashplan,flashplan-verified,rrtconnect,est",
                "--timing",
                "topp,uniform",
                "--replay",
                &replays[0],
                "--replay",
                &replays[1],
                "--zero-latency",
                "--episodes",
                episodes,
                "--sweep-throws",
                sweep,
                "--seed",
                &seed,
                "--out",
                &table1,
            ],
        ),
    ];
    let mut timings = Vec::new();
    for (what, cmd) in &steps {
        eprintln!("== {what}: flashplan {}", cmd.join(" "));
        let t = Instant::now();
        let status = Command::new(&exe).args(cmd).status().map_err(|e| format!("{what}: {e}"))?;
        if !status.success() {
            return Err(format!("{what} failed ({status})").into());
        }
        timings.push((what.to_string(), cmd.join(" "), t.elapsed().as_secs_f64()));
    }
    let table = std::fs::read_to_string(args.out.join("table1/table1.md")).unwrap_or_default();
    let summary = std::fs::read_to_string(args.out.join("fig4/summary.csv")).unwrap_or_default();
    let pngs = |prefix: &str| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(args.out.join("figures"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .filter(|n| n.starts_with(prefix) && n.ends_with(".png"))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    };
    let mut md = format!(
        "# FlashPlan report{}\n\nRegenerated by `flashplan report --out DIR{}` (seed {}).\n\n",
        if args.quick { " (quick)" } else { "" },
        if args.quick { " --quick" } else { "" },
        args.seed
    );
    md.push_str(
        "## Fig. 4: planning latency (dev set, catcher; FlashPlan's \"solved\" = predicted feasible)\n\n![Fig. 4](fig4/latency.png)\n\n```\n",
    );
    md.push_str(&summary);
    md.push_str("```\n\n## Fig. 5: planning time over intercept points (RRT-Connect, FlashPlan)\n\n");
    for p in pngs("spatial_") {
        md.push_str(&format!("![{p}](figures/{p})\n\n"));
    }
    md.push_str("## Fig. 6: end-effector paths in three scenes\n\n");
    for p in pngs("paths_") {
        md.push_str(&format!("![{p}](figures/{p})\n\n"));
    }
    md.push_str("## Fig. 7: joint trajectory and torques after time scaling\n\n");
    for p in pngs("trajectory_") {
        md.push_str(&format!("![{p}](figures/{p})\n\n"));
    }
    md.push_str("## Fig. 8: feasibility head accuracy during training (shipped model)\n\n");
    for p in pngs("fig8_") {
        md.push_str(&format!("![{p}](figures/{p})\n\n"));
    }
    let eval_text = std::fs::read_to_string(args.out.join("flashplan_eval.json")).unwrap_or_default();
    md.push_str(&format!(
        "## FlashPlan on fresh random-boxes-v1 queries (seed {fresh_seed})\n\n```json\n{}\n```\n\n",
        eval_text.trim()
    ));
    md.push_str("## Table I: ball catching\n\n");
    md.push_str(table.trim_start_matches("# Table I: ball catching\n\n"));
    md.push_str("\n## Commands and times\n\n| part | command | seconds |\n|---|---|---|\n");
    for (what, cmd, s) in &timings {
        md.push_str(&format!("| {what} | `flashplan {cmd}` | {s:.1} |\n"));
    }
    crate::plan_cmd::write_file(&args.out.join("index.md"), &md)?;
    eprintln!("wrote {}/index.md", args.out.display());
    Ok(())
}
