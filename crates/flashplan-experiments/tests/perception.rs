//! Perception and re-planning: the estimator converges to the true flight (exactly with noise
//! 0), a re-plan from a moving arm continues its position and velocity within the limits,
//! re-planning at noise 0 catches no fewer than one-shot planning, noisy episodes are
//! deterministic per seed, and bad settings are errors naming the setting.
mod common;
use common::{rrtc, task};

use flashplan_experiments::catching::{
    catch_pose, episode_rng, replan_motion, CatchSetup, CatchTiming, EpisodeOptions, Outcome, START_SPEED_SLACK,
};
use flashplan_experiments::perception::{available, estimate, observe, PerceptionSettings};
use flashplan_robot::dynamics::{rnea, DynamicsWorkspace};
use flashplan_scene::{CollisionChecker, Scene};
use flashplan_sim::Ball;

#[test]
fn noise_zero_gives_the_exact_state_and_crossing() {
    let setup = CatchSetup::default();
    let settings = PerceptionSettings::default();
    let mut rng = episode_rng(1, 0);
    for _ in 0..20 {
        let throw = setup.baseline_throw(&mut rng);
        let ball = Ball { position: throw.launch, velocity: throw.velocity, gravity: setup.gravity };
        let obs = observe(&ball, &settings, throw.flight_time, &mut rng);
        let seen = available(&obs, settings.delay_s, setup.perception_latency);
        // Taken at 0, 5, ..., 90 ms: the 10 ms delay holds back the last two.
        assert_eq!(seen.len(), 19);
        let e = estimate(seen, setup.gravity, 0.0).unwrap();
        for i in 0..3 {
            assert!((e.position[i] - throw.launch[i]).abs() < 1e-9, "{:?} vs {:?}", e.position, throw.launch);
            assert!((e.velocity[i] - throw.velocity[i]).abs() < 1e-8);
        }
        let c = e.intercept(setup.plane_x).unwrap();
        assert!((c.time - throw.flight_time).abs() < 1e-9);
        assert!((c.point[1] - throw.intercept[1]).abs() < 1e-9 && (c.point[2] - throw.intercept[2]).abs() < 1e-9);
        assert_eq!((c.point_std, c.time_std, c.direction_std), ([0.0, 0.0], 0.0, 0.0));
    }
}

#[test]
fn the_estimate_sharpens_as_observations_accumulate_and_its_spread_is_honest() {
    let setup = CatchSetup::default();
    let settings = PerceptionSettings { noise_m: 0.005, ..PerceptionSettings::default() };
    let mut rng = episode_rng(2, 0);
    let (mut early, mut late, mut within) = (0.0, 0.0, 0);
    let throws = 200;
    for _ in 0..throws {
        let throw = setup.baseline_throw(&mut rng);
        let ball = Ball { position: throw.launch, velocity: throw.velocity, gravity: setup.gravity };
        let obs = observe(&ball, &settings, throw.flight_time, &mut rng);
        let true_v = ball.state(throw.flight_time).1;
        let error_at = |now: f64| {
            let e = estimate(available(&obs, settings.delay_s, now), setup.gravity, settings.noise_m).unwrap();
            let c = e.intercept(setup.plane_x).unwrap();
            let d = ((c.point[1] - throw.intercept[1]).powi(2) + (c.point[2] - throw.intercept[2]).powi(2)).sqrt();
            let cos = c.velocity.iter().zip(&true_v).map(|(a, b)| a * b).sum::<f64>()
                / (c.velocity.iter().map(|v| v * v).sum::<f64>() * true_v.iter().map(|v| v * v).sum::<f64>()).sqrt();
            (d, (c.time - throw.flight_time).abs(), cos.clamp(-1.0, 1.0).acos(), c)
        };
        let (d0, ..) = error_at(setup.perception_latency);
        let (d1, dt, da, c) = error_at(throw.flight_time - 0.05);
        early += d0;
        late += d1;
        // The errors within 3 standard deviations (99.7 % for a Gaussian, a little less for
        // the distance of two components).
        let std = c.point_std;
        within += (d1 <= 3.0 * (std[0].powi(2) + std[1].powi(2)).sqrt()
            && dt <= 3.0 * c.time_std
            && da <= 3.0 * c.direction_std) as usize;
    }
    let (early, late) = (early / throws as f64, late / throws as f64);
    assert!(late < 0.3 * early, "mean crossing error {early:.4} m at perception, {late:.4} m 50 ms before the plane");
    assert!(late < 0.005, "mean crossing error {late:.4} m just before the plane");
    assert!(within as f64 >= 0.9 * throws as f64, "{within}/{throws} errors within 3 sigma");
}

#[test]
fn a_replan_from_a_moving_arm_continues_its_position_and_velocity_within_the_limits() {
    let task = task();
    let setup = &task.setup;
    let robot = &task.robot;
    let checker = CollisionChecker::new(robot, &Scene::empty(robot.default_floor_z)).unwrap();
    let mut rng = episode_rng(5, 0);
    let mut planner = rrtc();
    let mut ws = DynamicsWorkspace::default();
    let mut checked = 0;
    for k in 0..6 {
        let first_throw = setup.baseline_throw(&mut rng);
        // The estimate moves: the same throw aimed 3 cm away on the plane.
        let mut second_throw = first_throw;
        second_throw.intercept[1] += 0.03 * (k as f64).cos();
        second_throw.intercept[2] += 0.03 * (k as f64).sin();
        // A first motion toward one catch pose, then a third of the way a re-plan toward the other.
        let first = replan_motion(
            &task,
            &checker,
            &mut planner,
            &catch_pose(setup, &first_throw),
            (&task.q_ready, &[0.0; 7]),
            &task.q_ready,
            k,
            1.0,
            &mut ws,
        );
        let Some(first) = first else { continue };
        let t_switch = 0.3 * first.profile.duration();
        let (q, qd, _) = first.state(t_switch);
        assert!(qd.iter().any(|v| v.abs() > 0.05), "the arm moves at the switch");
        let target = catch_pose(setup, &second_throw);
        let Some(next) = replan_motion(&task, &checker, &mut planner, &target, (&q, &qd), &first.goal, k, 1.0, &mut ws)
        else {
            continue;
        };
        let (q0, qd0, _) = next.state(0.0);
        for j in 0..7 {
            assert!((q0[j] - q[j]).abs() < 1e-9, "joint {j}: position jumps from {} to {}", q[j], q0[j]);
            // Continuous up to the slack a re-plan from an arm at its velocity limit takes.
            let slack = START_SPEED_SLACK * qd[j].abs() + 1e-9;
            assert!((qd0[j] - qd[j]).abs() <= slack, "joint {j}: velocity {} then {}", qd[j], qd0[j]);
        }
        // Within every velocity and torque limit along the new motion (the timing uses 90 % of
        // the torque).
        let steps = 200;
        for i in 0..=steps {
            let (q, qd, qdd) = next.state(next.profile.duration() * i as f64 / steps as f64);
            let tau = rnea(robot, &mut ws, &q, &qd, &qdd);
            for j in 0..7 {
                // TOPP meets the limits on its grid; between grid points within 0.1 %.
                assert!(qd[j].abs() <= robot.velocity_limits[j] * 1.001, "joint {j} speed {}", qd[j]);
                assert!(tau[j].abs() <= robot.effort_limits[j] * 1.02, "joint {j} torque {} Nm", tau[j]);
            }
        }
        assert!(next.curve.is_certified(&checker));
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} of 6 re-plans to check");
}

#[test]
fn at_noise_zero_replanning_catches_no_fewer_and_noisy_episodes_are_deterministic() {
    let task = task();
    let noisy = task.with_perception(PerceptionSettings { noise_m: 0.005, ..task.setup.perception });
    let (mut one_shot, mut replanned, mut replans) = (0, 0, 0);
    for k in 0..12 {
        let mut rng = episode_rng(9, k);
        let throw = task.setup.baseline_throw(&mut rng);
        let scene = Scene::empty(task.robot.default_floor_z);
        let options =
            EpisodeOptions { latency_override: Some(0.001), ..EpisodeOptions::one_shot(CatchTiming::Topp, k) };
        let replan = EpisodeOptions { replan: true, ..options };
        one_shot += (task.episode_with(&throw, &scene, &mut rrtc(), &options).outcome == Outcome::Caught) as usize;
        replanned += (task.episode_with(&throw, &scene, &mut rrtc(), &replan).outcome == Outcome::Caught) as usize;
        // Noisy re-planning with a fixed latency: the same seed gives the same episode.
        let a = noisy.episode_with(&throw, &scene, &mut rrtc(), &replan);
        let b = noisy.episode_with(&throw, &scene, &mut rrtc(), &replan);
        assert_eq!((a.outcome, a.replans, a.replans_dropped), (b.outcome, b.replans, b.replans_dropped));
        assert!(a.distance.to_bits() == b.distance.to_bits() || (a.distance.is_nan() && b.distance.is_nan()));
        replans += a.replans;
    }
    assert!(replanned >= one_shot, "re-planning caught {replanned}, one-shot {one_shot}");
    assert!(replans > 0, "5 mm of noise moves the estimate: some re-plan takes over");
}

#[test]
fn bad_perception_and_replanning_settings_are_errors_naming_the_setting() {
    let with = |p: PerceptionSettings| CatchSetup { perception: p, ..CatchSetup::default() }.validate();
    let base = PerceptionSettings::default();
    let cases = [
        (PerceptionSettings { noise_m: -0.001, ..base }, "perception noise"),
        (PerceptionSettings { noise_m: f64::NAN, ..base }, "perception noise"),
        (PerceptionSettings { rate_hz: 0.0, ..base }, "observation rate"),
        (PerceptionSettings { delay_s: -0.01, ..base }, "observation delay"),
    ];
    for (p, what) in cases {
        let err = with(p).unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    }
    let mut setup = CatchSetup::default();
    setup.replan.lead_s = 0.0;
    assert!(setup.validate().unwrap_err().to_string().contains("re-plan lead"));
    let mut setup = CatchSetup::default();
    setup.replan.tolerance_m = -1.0;
    assert!(setup.validate().unwrap_err().to_string().contains("re-plan tolerances"));
    assert!(CatchSetup::default().validate().is_ok());
}
