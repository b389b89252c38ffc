//! `flashplan catch`: ball-catching episodes for several planners on the same throws, Table I.
use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use flashplan_experiments::catching::{episode_rng, highest_speed_at, CatchSetup, CatchTask, Episode, Outcome};
use rand_chacha::rand_core::Rng;

use crate::plan_cmd::{check_planner, make_planner};
use crate::scene_cmd::progress_bar;
use crate::RobotArgs;

#[derive(Args)]
pub struct CatchArgs {
    /// Comma-separated planners, all run on the same throws.
    #[arg(long, default_value = "rrtconnect,est")]
    planners: String,
    /// Episodes on the baseline throw distribution (|v_x| uniform in [5, 10] m/s).
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Throws per 0.25 m/s step of the |v_x| sweep (for v_x,75 and v_x,50); 0 skips the sweep.
    #[arg(long, default_value_t = 100)]
    sweep_throws: usize,
    /// Sweep range of |v_x| (m/s).
    #[arg(long, default_value_t = 5.0)]
    sweep_min: f64,
    #[arg(long, default_value_t = 12.0)]
    sweep_max: f64,
    /// `replay:FILE`: replay planning latencies (one value in ms per line, cycled) instead of
    /// measuring them live; labelled in the table.
    #[arg(long)]
    latency: Option<String>,
    /// Output directory: table1.md, table1.csv, episodes.csv, sweep.csv.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: crate::plan_cmd::LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

fn csv_row(e: &Episode, index: usize, set: &str) -> String {
    format!(
        "{set},{index},{},{:.3},{:?},{:.6},{:.6},{:.6},{:.6},{:.5},{:.3},{}\n",
        e.planner, e.speed_x, e.outcome, e.t_arr, e.t_plan, e.t_control, e.t_star, e.distance, e.angle_deg, e.boxes
    )
    .replace("NaN", "")
}

pub fn run(args: CatchArgs) -> Result<(), String> {
    let planners: Vec<String> = args.planners.split(',').map(|s| s.trim().to_string()).collect();
    for p in &planners {
        check_planner(p)?;
    }
    if args.episodes == 0 {
        return Err("--episodes must be at least 1".into());
    }
    if !(args.sweep_min > 0.0 && args.sweep_max >= args.sweep_min) {
        return Err("--sweep-min must be > 0 and <= --sweep-max".into());
    }
    let replay: Option<Vec<f64>> = match &args.latency {
        None => None,
        Some(spec) => {
            let file = spec.strip_prefix("replay:").ok_or("--latency must be replay:FILE")?;
            let text = crate::read_text(std::path::Path::new(file))?;
            let v: Vec<f64> = text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .enumerate()
                .map(|(i, l)| {
                    l.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite() && *x >= 0.0)
                        .ok_or(format!("{file}:{}: not a latency in ms", i + 1))
                })
                .collect::<Result<_, _>>()?;
            if v.is_empty() {
                return Err(format!("{file}: no latencies"));
            }
            Some(v.into_iter().map(|ms| ms / 1000.0).collect())
        }
    };
    let robot = args.robot.load()?;
    let setup = CatchSetup::default();
    let task = CatchTask::new(robot.clone(), setup).ok_or("no catch-ready configuration (IK failed)")?;
    let q_ready = task.q_ready;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let latency_at = |k: usize| replay.as_ref().map(|v| v[k % v.len()]);
    let mut objects = planners.iter().map(|n| make_planner(n, &args.learned, &robot)).collect::<Result<Vec<_>, _>>()?;

    let mut episodes_csv = String::from(
        "set,index,planner,speed_x,outcome,t_arr_s,t_plan_s,t_control_s,t_star_s,distance_m,angle_deg,boxes\n",
    );
    let mut baseline: Vec<Vec<Episode>> = vec![Vec::new(); planners.len()];
    let bar = progress_bar(args.episodes as u64, "catch");
    for k in 0..args.episodes {
        let mut rng = episode_rng(args.seed, k as u64);
        let speed = 5.0 + 5.0 * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
        let throw = setup.throw(speed, &mut rng);
        let scene = setup.scene(&robot, &throw, &q_ready, &mut rng);
        for (p, planner) in objects.iter_mut().enumerate() {
            let e = task.episode(&throw, &scene, planner.as_mut(), k as u64, latency_at(k));
            episodes_csv.push_str(&csv_row(&e, k, "baseline"));
            baseline[p].push(e);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();

    let steps = ((args.sweep_max - args.sweep_min) / 0.25).round() as usize + 1;
    let mut sweep: Vec<Vec<(f64, f64)>> = vec![Vec::new(); planners.len()];
    let mut sweep_csv = String::from("planner,speed_x,throws,caught,success_rate\n");
    if args.sweep_throws > 0 {
        let bar = progress_bar((steps * args.sweep_throws) as u64, "sweep");
        for step in 0..steps {
            let speed = args.sweep_min + 0.25 * step as f64;
            let mut caught = vec![0usize; planners.len()];
            let mut valid = vec![0usize; planners.len()];
            for t in 0..args.sweep_throws {
                let index = (1_000_000 + step * args.sweep_throws + t) as u64;
                let mut rng = episode_rng(args.seed, index);
                let throw = setup.throw(speed, &mut rng);
                let scene = setup.scene(&robot, &throw, &q_ready, &mut rng);
                for (p, planner) in objects.iter_mut().enumerate() {
                    let e = task.episode(&throw, &scene, planner.as_mut(), index, latency_at(t));
                    if e.outcome != Outcome::NoIkSolution {
                        valid[p] += 1;
                        caught[p] += (e.outcome == Outcome::Caught) as usize;
                    }
                    episodes_csv.push_str(&csv_row(&e, index as usize, "sweep"));
                }
                bar.inc(1);
            }
            for p in 0..planners.len() {
                let rate = if valid[p] > 0 { caught[p] as f64 / valid[p] as f64 } else { 0.0 };
                sweep[p].push((speed, rate));
                let _ = writeln!(sweep_csv, "{},{speed:.2},{},{},{rate:.4}", planners[p], valid[p], caught[p]);
            }
        }
        bar.finish_and_clear();
    }

    let label = if replay.is_some() { " (replayed latency)" } else { "" };
    let mut md = format!(
        "# Table I: ball catching\n\n{} episodes on |v_x| ~ U[5, 10] m/s, seed {}, end effector {}, limits {}{label}.\n\
         Success rate over episodes with an IK solution (those without are listed apart).\n\n\
         | planner | episodes | success_rate | avg_t_control_ms | avg_t_plan_ms | vx75 | vx50 | no IK |\n|---|---|---|---|---|---|---|---|\n",
        args.episodes, args.seed, robot.end_effector, robot.limit_profile
    );
    let mut csv =
        String::from("planner,episodes,success_rate,avg_t_control_ms,avg_t_plan_ms,vx75,vx50,no_ik,latency\n");
    for (p, name) in planners.iter().enumerate() {
        let eps = &baseline[p];
        let with_ik: Vec<&Episode> = eps.iter().filter(|e| e.outcome != Outcome::NoIkSolution).collect();
        let caught = with_ik.iter().filter(|e| e.outcome == Outcome::Caught).count();
        let planned: Vec<&&Episode> = with_ik.iter().filter(|e| e.t_plan.is_finite()).collect();
        let avg = |f: &dyn Fn(&Episode) -> f64| {
            if planned.is_empty() {
                f64::NAN
            } else {
                planned.iter().map(|e| f(e)).sum::<f64>() / planned.len() as f64
            }
        };
        let sr = if with_ik.is_empty() { 0.0 } else { caught as f64 / with_ik.len() as f64 };
        let (tc, tp) = (avg(&|e| e.t_control * 1e3), avg(&|e| e.t_plan * 1e3));
        let v75 = highest_speed_at(&sweep[p], 0.75);
        let v50 = highest_speed_at(&sweep[p], 0.5);
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
        let no_ik = eps.len() - with_ik.len();
        let name_l = format!("{name}{label}");
        let _ = writeln!(
            md,
            "| {name_l} | {} | {:.1} % | {tc:.1} | {tp:.2} | {} | {} | {no_ik} |",
            eps.len(),
            100.0 * sr,
            fmt(v75),
            fmt(v50)
        );
        let _ = writeln!(
            csv,
            "{name},{},{sr:.4},{tc:.2},{tp:.3},{},{},{no_ik},{}",
            eps.len(),
            fmt(v75),
            fmt(v50),
            if replay.is_some() { "replay" } else { "live" }
        );
    }
    md.push_str("\nFailure reasons per episode: episodes.csv (outcome column). Sweep: sweep.csv.\n");
    let write = |name: &str, text: &str| {
        std::fs::write(args.out.join(name), text).map_err(|e| format!("cannot write {name}: {e}"))
    };
    write("table1.md", &md)?;
    write("table1.csv", &csv)?;
    write("episodes.csv", &episodes_csv)?;
    write("sweep.csv", &sweep_csv)?;
    print!("{md}");
    Ok(())
}
