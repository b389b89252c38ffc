//! TOPP-RA: against closed forms and a brute-force dynamic program on small systems, the robot's
//! limits at every sample, never slower than uniform scaling, and the start velocity.
use flashplan_control::timing::time_scale;
use flashplan_control::topp::{topp, topp_on_grid, GridLimits, Row, ToppError, ToppLimits};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::{rnea, DynamicsWorkspace};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};

fn model() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

const A: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const B: JointVector = [1.2, -0.2, 0.4, -1.2, 0.5, 1.6, -0.3];
const C: JointVector = [0.4, 0.6, -0.5, -2.2, 0.3, 2.4, 1.0];

fn uniform_grid(n: usize) -> Vec<f64> {
    (0..=n).map(|i| i as f64 / n as f64).collect()
}

/// The fastest rest-to-rest profile over discretized x levels (a brute-force dynamic program
/// over every pair of levels at every step, each interval's u within the rows of both its ends).
fn brute_force(grid: &[f64], limits: &[GridLimits], x_top: f64, levels: usize) -> f64 {
    let xs: Vec<f64> = (0..levels).map(|k| x_top * k as f64 / (levels - 1) as f64).collect();
    let mut best = vec![f64::INFINITY; levels];
    best[0] = 0.0;
    for i in 0..grid.len() - 1 {
        let step = 2.0 * (grid[i + 1] - grid[i]);
        let mut next = vec![f64::INFINITY; levels];
        for (a, &xa) in xs.iter().enumerate() {
            if !best[a].is_finite() || xa > limits[i].x_max {
                continue;
            }
            for (b, &xb) in xs.iter().enumerate() {
                if xb > limits[i + 1].x_max {
                    continue;
                }
                let u = (xb - xa) / step;
                let within = |rows: &[Row], x: f64| {
                    rows.iter().all(|r| {
                        let v = r.a * u + r.b * x;
                        v >= r.lo - 1e-12 && v <= r.hi + 1e-12
                    })
                };
                if !within(&limits[i].rows, xa) || !within(&limits[i + 1].rows, xb) {
                    continue;
                }
                let speed = xa.sqrt() + xb.sqrt();
                if speed == 0.0 {
                    continue;
                }
                let t = best[a] + step / speed;
                if t < next[b] {
                    next[b] = t;
                }
            }
        }
        best = next;
    }
    best[0]
}

#[test]
fn one_dof_double_integrator_matches_bang_bang_and_brute_force() {
    // q(s) = D s, |qdd| <= acc, |qd| <= vel: q' = D, q'' = 0, so qdd = D u and qd = D sqrt(x).
    let (d, acc) = (1.5, 4.0);
    for vel in [10.0, 1.2] {
        let n = 400;
        let grid = uniform_grid(n);
        let limits: Vec<GridLimits> = grid
            .iter()
            .map(|_| GridLimits { rows: vec![Row { a: d, b: 0.0, lo: -acc, hi: acc }], x_max: (vel / d).powi(2) })
            .collect();
        let profile = topp_on_grid(&grid, &limits, 0.0).unwrap();
        // Bang-bang (triangle) or bang-coast-bang (trapezoid).
        let exact = if vel * vel >= d * acc { 2.0 * (d / acc).sqrt() } else { d / vel + vel / acc };
        let rel = (profile.duration() - exact).abs() / exact;
        assert!(rel < 0.01, "vel {vel}: TOPP {} vs closed form {exact}", profile.duration());
        let coarse: Vec<f64> = uniform_grid(40);
        let coarse_limits = limits[..41].to_vec();
        let topp_coarse = topp_on_grid(&coarse, &coarse_limits, 0.0).unwrap().duration();
        // Levels a twentieth of the largest change of x per step apart, so that full
        // acceleration and braking land on them.
        let spacing = 2.0 / 40.0 * (acc / d) / 20.0;
        let levels = ((vel / d).powi(2).min(3.0) / spacing) as usize + 1;
        let brute = brute_force(&coarse, &coarse_limits, spacing * (levels - 1) as f64, levels);
        assert!(brute >= topp_coarse * (1.0 - 1e-9), "brute force {brute} beat TOPP {topp_coarse}");
        assert!((brute - topp_coarse) / topp_coarse < 0.02, "brute force {brute} vs TOPP {topp_coarse}");
    }
}

#[test]
fn two_joint_path_matches_brute_force() {
    // A curved 2-joint path q(s) = (sin(2 s), s^2 - s) with acceleration and velocity limits.
    let n = 40;
    let grid = uniform_grid(n);
    let (acc, vel) = ([3.0, 2.0], [1.5, 0.8]);
    let limits: Vec<GridLimits> = grid
        .iter()
        .map(|&s| {
            let dq = [2.0 * (2.0 * s).cos(), 2.0 * s - 1.0];
            let ddq = [-4.0 * (2.0 * s).sin(), 2.0];
            let rows = (0..2).map(|j| Row { a: dq[j], b: ddq[j], lo: -acc[j], hi: acc[j] }).collect();
            let x_max = (0..2).filter(|&j| dq[j].abs() > 1e-12).map(|j| (vel[j] / dq[j]).powi(2)).fold(1e9, f64::min);
            GridLimits { rows, x_max }
        })
        .collect();
    let t = topp_on_grid(&grid, &limits, 0.0).unwrap().duration();
    let brute = brute_force(&grid, &limits, 3.0, 800);
    assert!(brute >= t * (1.0 - 1e-9), "brute force {brute} beat TOPP {t}");
    assert!((brute - t) / t < 0.02, "brute force {brute} vs TOPP {t}");
}

#[test]
fn robot_profile_respects_every_limit_and_beats_uniform_scaling() {
    let m = model();
    let mut ws = DynamicsWorkspace::default();
    for (kind, path) in
        [(CurveKind::Spline, vec![A, C, B]), (CurveKind::Polyline, vec![A, B]), (CurveKind::Spline, vec![A, B])]
    {
        let curve = ExecutedCurve::through(kind, &path).unwrap();
        let limits = ToppLimits { acceleration: Some([12.0; 7]), ..ToppLimits::default() };
        let profile = topp(&m, &curve, &limits, 0.0, &mut ws).unwrap();
        let uniform = time_scale(&m, &curve, 1.0, &mut ws).unwrap().t_star;
        assert!(profile.duration() > 0.0 && profile.duration() <= uniform * (1.0 + 1e-9), "{kind:?}");
        // At the grid points (where TOPP-RA imposes them) every limit holds exactly.
        for i in 0..profile.s.len() - 1 {
            let (q, dq, ddq) = curve.evaluate(profile.s[i]);
            let (sd, sdd) = (profile.x[i].sqrt(), profile.u[i]);
            let qd: JointVector = std::array::from_fn(|j| dq[j] * sd);
            let qdd: JointVector = std::array::from_fn(|j| dq[j] * sdd + ddq[j] * sd * sd);
            let tau = rnea(&m, &mut ws, &q, &qd, &qdd);
            for j in 0..7 {
                assert!(
                    tau[j].abs() <= m.effort_limits[j] * (1.0 + 1e-6),
                    "{kind:?} s {} joint {j}: tau {}",
                    profile.s[i],
                    tau[j]
                );
                assert!(qd[j].abs() <= m.velocity_limits[j] * (1.0 + 1e-6));
                assert!(qdd[j].abs() <= 12.0 * (1.0 + 1e-6));
            }
        }
        // Between them (constant s'' per interval) an independent recomputation of the sampled
        // trajectory stays within a few percent.
        let samples = profile.sample(&curve, 1000);
        assert!((samples[999].0 - profile.duration()).abs() < 1e-12);
        let mut worst: f64 = 0.0;
        for (_, q, qd, qdd) in &samples {
            let tau = rnea(&m, &mut ws, q, qd, qdd);
            for j in 0..7 {
                let r = (tau[j].abs() / m.effort_limits[j]).max(qd[j].abs() / m.velocity_limits[j]);
                worst = worst.max(r);
            }
        }
        assert!(worst <= 1.05, "{kind:?}: sampled trajectory reaches {worst:.3} x a limit");
        let end = samples.last().unwrap();
        assert!(end.2.iter().all(|v| v.abs() < 1e-6), "rest at the goal");
    }
}

#[test]
fn starts_at_the_given_velocity_and_refuses_one_too_fast() {
    let m = model();
    let mut ws = DynamicsWorkspace::default();
    let curve = ExecutedCurve::through(CurveKind::Spline, &[A, C, B]).unwrap();
    let limits = ToppLimits::default();
    let rest = topp(&m, &curve, &limits, 0.0, &mut ws).unwrap();
    let sd0 = 0.5 * rest.controllable[0].1.sqrt().min(rest.x[rest.x.len() / 2].sqrt());
    let moving = topp(&m, &curve, &limits, sd0, &mut ws).unwrap();
    assert!((moving.x[0].sqrt() - sd0).abs() < 1e-9);
    let (_, sd, _) = moving.at(0.0);
    assert!((sd - sd0).abs() < 1e-9);
    assert!(moving.duration() < rest.duration(), "a moving start is faster");
    let too_fast = 2.0 * rest.controllable[0].1.sqrt() + 100.0;
    assert!(matches!(topp(&m, &curve, &limits, too_fast, &mut ws), Err(ToppError::StartTooFast { .. })));
    assert!(matches!(topp(&m, &curve, &limits, f64::NAN, &mut ws), Err(ToppError::InvalidStartVelocity(_))));
    let bad = ToppLimits { torque_fraction: 1.5, ..ToppLimits::default() };
    assert!(matches!(topp(&m, &curve, &bad, 0.0, &mut ws), Err(ToppError::InvalidFraction(..))));
    let bad = ToppLimits { grid: 1, ..ToppLimits::default() };
    assert!(matches!(topp(&m, &curve, &bad, 0.0, &mut ws), Err(ToppError::TooFewGridPoints(1))));
}

#[test]
fn the_reported_records_hold_the_profile_and_its_samples() {
    use flashplan_control::timing::PathTiming;
    use flashplan_control::topp::SampledTrajectory;
    let m = model();
    let mut ws = DynamicsWorkspace::default();
    let curve = ExecutedCurve::through(CurveKind::Spline, &[A, C, B]).unwrap();
    let scaled = time_scale(&m, &curve, 1.0, &mut ws).unwrap();
    let row = PathTiming::uniform(7, &curve, &scaled, 12.0);
    assert_eq!((row.id, row.duration_s, row.t_topp, row.time_us), (7, scaled.t_star, None, 12.0));
    assert_eq!((row.knots_s.clone(), row.knots_q.clone()), (curve.s.clone(), curve.q.clone()));
    let json = serde_json::to_value(&row).unwrap();
    assert!(json.get("t_topp").is_none() && json["binding"].is_string(), "{json}");
    let profile = topp(&m, &curve, &ToppLimits::default(), 0.0, &mut ws).unwrap();
    let samples = profile.sample(&curve, 120);
    let t = SampledTrajectory::new(7, profile.duration(), &samples);
    assert_eq!((t.t.len(), t.q.len(), t.qd.len(), t.qdd.len()), (120, 120, 120, 120));
    assert!((t.t[119] - profile.duration()).abs() < 1e-9 && t.t[0] == 0.0);
    assert_eq!((t.q[0], t.q[119]), (samples[0].1, samples[119].1));
}
