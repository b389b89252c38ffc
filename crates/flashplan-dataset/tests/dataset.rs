//! Encodings on hand-built scenes; labels; determinism across thread counts; shards merge into
//! the same dataset; storage round trip.
use flashplan_dataset::encoding::{
    denormalize, encode_context, encode_grid, encode_line_channels_into, encode_map_into, normalize, EncodeError,
    Shapes, LINE_GRID_CHANNELS, LINE_SAMPLES,
};
use flashplan_dataset::generate::{generate, split_of, ExpertConfig, Split, SplitError};
use flashplan_dataset::store::{read, write, Meta, GENERATOR_VERSION};
use flashplan_dataset::{GRID, N_POINTS};
use flashplan_planning::path::is_polyline_valid;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

#[test]
fn context_and_grid_encode_hand_built_scenes() {
    let m = robot();
    let lo = m.lower_limits();
    let hi = m.upper_limits();
    let mid: [f64; 7] = std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]));
    let b = AlignedBox { center: [0.5, -0.25, 0.3], size: [0.2, 0.1, 0.4] };
    let c = encode_context(&m, &lo, &mid, Shapes::boxes(&[b])).unwrap();
    assert!(c[0].iter().all(|&v| (v + 1.0).abs() < 1e-6), "lower limits map to -1");
    assert!(c[1].iter().all(|&v| v.abs() < 1e-6), "mid-range maps to 0");
    assert_eq!(c[2], [0.5, -0.25, 0.3, 0.2, 0.1, 0.4, 1.0]);
    assert!(c[3..].iter().all(|row| row.iter().all(|&v| v == 0.0)), "absent boxes are zeros");
    let back = denormalize(&m, &normalize(&m, &mid));
    assert!(back.iter().zip(&mid).all(|(a, b)| (a - b).abs() < 1e-6));

    let g = encode_grid(Shapes::boxes(&[b]));
    // Cells of 1/32 m; centres inside x in [0.4, 0.6] are columns 45..50, y in [-0.3, -0.2] rows 22..25.
    let occupied: Vec<(usize, usize)> =
        (0..GRID * GRID).filter(|&k| g[k] == 1.0).map(|k| (k / GRID, k % GRID)).collect();
    let rows: Vec<usize> = occupied.iter().map(|p| p.0).collect();
    let cols: Vec<usize> = occupied.iter().map(|p| p.1).collect();
    assert_eq!((*rows.iter().min().unwrap(), *rows.iter().max().unwrap()), (22, 25));
    assert_eq!((*cols.iter().min().unwrap(), *cols.iter().max().unwrap()), (45, 50));
    assert_eq!(occupied.len(), 4 * 6);
    assert!(encode_grid(Shapes::boxes(&[])).iter().all(|&v| v == 0.0));

    let seven = vec![b; 7];
    assert_eq!(encode_context(&m, &lo, &mid, Shapes::boxes(&seven)), Err(EncodeError::TooManyBoxes(7)));
    let mut nan = mid;
    nan[2] = f64::NAN;
    assert!(encode_context(&m, &nan, &mid, Shapes::boxes(&[])).is_err());
}

/// Cell of a world point, computed here independently of the encoder.
fn cell(x: f64, y: f64) -> Option<usize> {
    let (col, row) = (((x + 1.0) * 32.0).floor(), ((y + 1.0) * 32.0).floor());
    ((0.0..64.0).contains(&col) && (0.0..64.0).contains(&row)).then(|| row as usize * GRID + col as usize)
}

fn marked(channel: &[f32]) -> std::collections::BTreeSet<usize> {
    (0..GRID * GRID).filter(|&k| channel[k] == 1.0).collect()
}

#[test]
fn line_channels_mark_the_robots_sweep_and_its_contacts() {
    let m = robot();
    let floor = m.default_floor_z;
    let ready = m.ready_configuration;
    let empty = Scene { boxes: vec![], obstacles: Vec::new(), floor_z: floor };
    let checker = CollisionChecker::new(&m, &empty).unwrap();
    let mut out = vec![0.0f32; 2 * GRID * GRID];
    // A line of zero length: the sweep is the cells under the checker's own world spheres.
    encode_line_channels_into(&m, Shapes::boxes(&[]), floor, &ready, &ready, LINE_SAMPLES, &mut out);
    let spheres = checker.spheres_at(&ready);
    let expected: std::collections::BTreeSet<usize> = spheres.iter().filter_map(|(c, _)| cell(c[0], c[1])).collect();
    assert_eq!(marked(&out[..GRID * GRID]), expected);
    assert!(marked(&out[GRID * GRID..]).is_empty(), "a valid configuration touches nothing");

    // A box around the last sphere: exactly the cells of the spheres it intersects are contacts.
    let (tip, _) = spheres[spheres.len() - 1];
    let b = AlignedBox { center: tip, size: [0.06, 0.06, 0.06] };
    encode_line_channels_into(&m, Shapes::boxes(&[b]), floor, &ready, &ready, LINE_SAMPLES, &mut out);
    let (lo, hi) = (b.min(), b.max());
    let hits: std::collections::BTreeSet<usize> = spheres
        .iter()
        .filter(|(c, r)| {
            let d2: f64 = (0..3).map(|a| (lo[a] - c[a]).max(c[a] - hi[a]).max(0.0).powi(2)).sum();
            d2 < r * r
        })
        .filter_map(|(c, _)| cell(c[0], c[1]))
        .collect();
    assert!(!hits.is_empty());
    assert_eq!(marked(&out[GRID * GRID..]), hits);

    // A line whose ends are clear and whose middle passes through a box: contacts appear, and
    // the sweep covers more cells than either end alone.
    let mut a = ready;
    let mut z = ready;
    a[0] -= 0.8;
    z[0] += 0.8;
    let blocker = AlignedBox { center: tip, size: [0.1, 0.1, 0.1] };
    let blocked =
        CollisionChecker::new(&m, &Scene { boxes: vec![blocker], obstacles: Vec::new(), floor_z: floor }).unwrap();
    assert!(blocked.is_valid(&a) && blocked.is_valid(&z) && !blocked.is_motion_valid(&a, &z));
    encode_line_channels_into(&m, Shapes::boxes(&[blocker]), floor, &a, &z, LINE_SAMPLES, &mut out);
    assert!(!marked(&out[GRID * GRID..]).is_empty(), "the blocked middle is marked");
    let mut end_only = vec![0.0f32; 2 * GRID * GRID];
    encode_line_channels_into(&m, Shapes::boxes(&[blocker]), floor, &a, &a, LINE_SAMPLES, &mut end_only);
    assert!(marked(&end_only[GRID * GRID..]).is_empty());
    assert!(marked(&out[..GRID * GRID]).len() > marked(&end_only[..GRID * GRID]).len());
    // 31 samples include the 16 (t = k / 15 = 2k / 30): both channels can only grow.
    let mut finer = vec![0.0f32; 2 * GRID * GRID];
    encode_line_channels_into(&m, Shapes::boxes(&[blocker]), floor, &a, &z, 2 * LINE_SAMPLES - 1, &mut finer);
    assert!(marked(&finer[..GRID * GRID]).is_superset(&marked(&out[..GRID * GRID])));
    assert!(marked(&finer[GRID * GRID..]).is_superset(&marked(&out[GRID * GRID..])));

    // The floor: raised above the robot's lower links, they touch it (the base never does).
    // World spheres in the model's order, to know each one's frame.
    encode_line_channels_into(&m, Shapes::boxes(&[]), 0.3, &ready, &ready, LINE_SAMPLES, &mut out);
    let mut poses = flashplan_robot::kinematics::FramePoses::default();
    m.forward_kinematics(&ready, &mut poses);
    let below: std::collections::BTreeSet<usize> = m
        .spheres
        .iter()
        .filter(|s| s.frame != 0)
        .map(|s| (poses.rotations[s.frame] * s.center + poses.positions[s.frame], s.radius))
        .filter(|(c, r)| c.z - r < 0.3)
        .filter_map(|(c, _)| cell(c.x, c.y))
        .collect();
    assert!(!below.is_empty());
    assert_eq!(marked(&out[GRID * GRID..]), below);

    // The map input: occupancy first, then the line channels when asked for.
    let mut map = vec![0.0f32; LINE_GRID_CHANNELS * GRID * GRID];
    encode_map_into(&m, Shapes::boxes(&[blocker]), floor, &a, &z, Some(LINE_SAMPLES), &mut map);
    assert_eq!(map[..GRID * GRID], encode_grid(Shapes::boxes(&[blocker]))[..]);
    assert_eq!(map[GRID * GRID..], out_for(&m, blocker, floor, &a, &z)[..]);
    let mut single = vec![0.0f32; GRID * GRID];
    encode_map_into(&m, Shapes::boxes(&[blocker]), floor, &a, &z, None, &mut single);
    assert_eq!(single, encode_grid(Shapes::boxes(&[blocker])));
}

fn out_for(m: &RobotModel, b: AlignedBox, floor: f64, a: &[f64; 7], z: &[f64; 7]) -> Vec<f32> {
    let mut out = vec![0.0f32; 2 * GRID * GRID];
    encode_line_channels_into(m, Shapes::boxes(&[b]), floor, a, z, LINE_SAMPLES, &mut out);
    out
}

#[test]
fn labels_follow_spec_4() {
    let m = robot();
    let (samples, counts) = generate(&m, m.default_floor_z, 60, 5, (0, 1), &ExpertConfig::default(), &|| {}).unwrap();
    assert_eq!(counts.requested, 60);
    assert_eq!(counts.samples + counts.dropped, 60);
    assert!(counts.feasible > 40, "{counts:?}");
    for s in &samples {
        assert_eq!(s.split, split_of(s.id));
        assert_eq!(s.s[0], 0.0);
        assert!(s.s.windows(2).all(|w| w[1] >= w[0]), "s non-decreasing");
        assert_eq!(s.q[0], s.q_init);
        let checker = CollisionChecker::new(
            &m,
            &Scene { boxes: s.boxes.clone(), obstacles: Vec::new(), floor_z: m.default_floor_z },
        )
        .unwrap();
        if s.feasible {
            assert_eq!(s.s[N_POINTS - 1], 1.0);
            assert_eq!(s.q[N_POINTS - 1], s.q_goal);
            assert!(is_polyline_valid(&checker, &s.q), "labelled path {} invalid", s.id);
        } else {
            assert!(s.q.iter().all(|q| *q == s.q_init), "infeasible: all points q_init");
        }
    }
}

fn meta(counts: flashplan_dataset::generate::Counts) -> Meta {
    Meta {
        generator: GENERATOR_VERSION.into(),
        seed: 2,
        end_effector: "catcher".into(),
        limits: "paper".into(),
        floor_z: -0.031,
        expert: ExpertConfig::default(),
        feasible_fraction: 0.0,
        counts,
        shard: None,
        seconds: 0.0,
        expert_median_us: 0.0,
    }
}

#[test]
fn identical_for_any_thread_count_and_shards_merge_to_the_same_dataset() {
    let m = robot();
    let run = |threads: usize, shard: (usize, usize)| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generate(&m, m.default_floor_z, 30, 2, shard, &ExpertConfig::default(), &|| {}).unwrap())
    };
    let (one, counts) = run(1, (0, 1));
    let (two, _) = run(2, (0, 1));
    let strip = |v: &[flashplan_dataset::generate::Sample]| {
        v.iter()
            .map(|s| {
                let mut s = s.clone();
                s.expert_us = 0.0;
                s
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&one), strip(&two));

    let dir = std::env::temp_dir().join(format!("flashplan-ds-{}", std::process::id()));
    write(&dir.join("full"), &one, &meta(counts.clone())).unwrap();
    let (back, back_meta) = read(&dir.join("full")).unwrap();
    assert_eq!(back.len(), one.len());
    assert_eq!(back_meta.counts, counts);
    for (a, b) in back.iter().zip(&one) {
        assert_eq!(
            (a.id, a.split, a.feasible, a.context, &a.grid, a.s),
            (b.id, b.split, b.feasible, b.context, &b.grid, b.s)
        );
        assert_eq!((a.q_init, a.q_goal, &a.boxes), (b.q_init, b.q_goal, &b.boxes), "exact f64 fields");
        assert!(a.q.iter().flatten().zip(b.q.iter().flatten()).all(|(x, y)| (x - y).abs() < 1e-6));
    }
    // Shards 0/3, 1/3, 2/3 together hold exactly the unsharded samples.
    let mut merged: Vec<_> = (0..3).flat_map(|i| run(2, (i, 3)).0).collect();
    merged.sort_by_key(|s| s.id);
    assert_eq!(strip(&merged), strip(&one));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unreadable_datasets_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("flashplan-ds-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert!(read(&dir).unwrap_err().to_string().contains("dataset.safetensors"));
    std::fs::write(dir.join("dataset.safetensors"), b"not a safetensors file").unwrap();
    assert!(read(&dir).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn expert_restarts_label_detours_with_the_shortest_run() {
    let m = robot();
    let config = |restarts| ExpertConfig { restarts, ..ExpertConfig::default() };
    let run = |threads: usize, restarts: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generate(&m, m.default_floor_z, 40, 3, (0, 1), &config(restarts), &|| {}).unwrap().0)
    };
    let (single, best, best_two_threads) = (run(2, 1), run(1, 4), run(2, 4));
    let labels =
        |v: &[flashplan_dataset::generate::Sample]| v.iter().map(|s| (s.id, s.feasible, s.q)).collect::<Vec<_>>();
    assert_eq!(labels(&best), labels(&best_two_threads), "restarts stay deterministic for any thread count");
    assert_eq!(single.len(), best.len());
    let (mut detours, mut changed, mut single_length, mut best_length) = (0, 0, 0.0, 0.0);
    for (a, b) in single.iter().zip(&best) {
        assert_eq!((a.id, a.feasible), (b.id, b.feasible), "restarts never change the feasibility label");
        let checker = CollisionChecker::new(
            &m,
            &Scene { boxes: b.boxes.clone(), obstacles: Vec::new(), floor_z: m.default_floor_z },
        )
        .unwrap();
        assert!(is_polyline_valid(&checker, &b.q), "label {} invalid", b.id);
        let straight = a.q[1..].iter().all(|q| *q == a.q_goal);
        if straight {
            assert_eq!(a.q, b.q, "a straight label is kept as it is");
            continue;
        }
        detours += 1;
        changed += (a.q != b.q) as usize;
        single_length += flashplan_planning::path::length(&a.q);
        best_length += flashplan_planning::path::length(&b.q);
    }
    assert!(detours >= 5, "too few detours to compare ({detours})");
    assert!(changed >= 1, "no restart found a shorter detour in {detours}");
    assert!(best_length < single_length, "detours with restarts {best_length} vs one run {single_length}");
}

#[test]
fn splits_are_80_10_10_by_id_and_keep_their_names_and_codes() {
    let mut counts = [0usize; 3];
    for id in 0..1000 {
        counts[split_of(id).code() as usize] += 1;
    }
    assert_eq!(counts, [800, 100, 100]);
    for s in Split::ALL {
        assert_eq!(Split::parse(s.name()), Ok(s));
        assert_eq!(Split::from_code(s.code()), Ok(s));
        assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{}\"", s.name()));
    }
    assert_eq!((Split::Train.code(), Split::Val.code(), Split::Test.code()), (0, 1, 2), "the stored codes");
    assert_eq!(Split::parse("validation"), Err(SplitError::Unknown("validation".into())));
    assert_eq!(Split::from_code(3), Err(SplitError::Code(3)));
}

/// The other primitives: an identity-rotated box encodes exactly as the same axis-aligned box;
/// a rotated primitive's grid is its exact footprint (cell centres inside, not its bounding
/// box), its context row its bounding box, and its line contacts the spheres it touches.
#[test]
fn primitives_encode_their_exact_footprint_and_contacts() {
    use flashplan_scene::Obstacle;
    let m = robot();
    let floor = m.default_floor_z;
    let mid: [f64; 7] = std::array::from_fn(|i| 0.5 * (m.lower_limits()[i] + m.upper_limits()[i]));
    let b = AlignedBox { center: [0.5, -0.25, 0.3], size: [0.2, 0.1, 0.4] };
    let same = Obstacle::Box { center: b.center, size: b.size, quaternion_xyzw: [0.0, 0.0, 0.0, 1.0] }.core();
    let as_core = Shapes { boxes: &[], cores: &[same] };
    assert_eq!(encode_grid(as_core), encode_grid(Shapes::boxes(&[b])));
    assert_eq!(encode_context(&m, &mid, &mid, as_core), encode_context(&m, &mid, &mid, Shapes::boxes(&[b])));

    // A long thin box turned 45 degrees about z: a diagonal band, far fewer cells than its
    // bounding square.
    let h = std::f64::consts::FRAC_PI_8;
    let diagonal = Obstacle::Box {
        center: [0.4, 0.2, 0.3],
        size: [0.8, 0.06, 0.1],
        quaternion_xyzw: [0.0, 0.0, h.sin(), h.cos()],
    };
    let core = diagonal.core();
    let g = encode_grid(Shapes { boxes: &[], cores: &[core] });
    let centre = |i: usize| -1.0 + (i as f64 + 0.5) * 2.0 / GRID as f64;
    for (k, v) in g.iter().enumerate() {
        assert_eq!(*v == 1.0, core.footprint_contains(centre(k % GRID), centre(k / GRID)), "cell {k}");
    }
    let c = encode_context(&m, &mid, &mid, Shapes { boxes: &[b], cores: &[core] }).unwrap();
    let half = core.aabb_half_extents();
    assert_eq!(c[3][..6], [0.4, 0.2, 0.3, 2.0 * half[0], 2.0 * half[1], 2.0 * half[2]].map(|v| v as f32));
    assert_eq!(c[3][6], 1.0);
    let square = (0..GRID * GRID)
        .filter(|&k| (centre(k % GRID) - 0.4).abs() <= half[0] && (centre(k / GRID) - 0.2).abs() <= half[1])
        .count();
    let band = g.iter().filter(|&&v| v == 1.0).count();
    assert!(band > 20 && 3 * band < square, "{band} cells of a {square}-cell bounding square");

    // A sphere around the robot's last sphere: the contacts are the robot spheres it touches.
    let ready = m.ready_configuration;
    let checker = CollisionChecker::new(&m, &Scene { boxes: vec![], obstacles: Vec::new(), floor_z: floor }).unwrap();
    let spheres = checker.spheres_at(&ready);
    let (tip, _) = spheres[spheres.len() - 1];
    let ball = Obstacle::Sphere { center: tip, radius: 0.04 };
    let mut out = vec![0.0f32; 2 * GRID * GRID];
    encode_line_channels_into(
        &m,
        Shapes { boxes: &[], cores: &[ball.core()] },
        floor,
        &ready,
        &ready,
        LINE_SAMPLES,
        &mut out,
    );
    let hits: std::collections::BTreeSet<usize> = spheres
        .iter()
        .filter(|(c, r)| ((0..3).map(|a| (c[a] - tip[a]).powi(2)).sum::<f64>()).sqrt() < r + 0.04)
        .filter_map(|(c, _)| cell(c[0], c[1]))
        .collect();
    assert!(!hits.is_empty());
    assert_eq!(marked(&out[GRID * GRID..]), hits);
    let seven = [core; 7];
    assert_eq!(encode_context(&m, &mid, &mid, Shapes { boxes: &[], cores: &seven }), Err(EncodeError::TooManyBoxes(7)));
}

/// random-primitives-v1 datasets: every obstacle labelled around (the labels valid in the scene
/// with its primitives), encoded into the grid, and stored and read back exactly; a stored
/// obstacle of an unknown kind is an error naming the sample.
#[test]
fn primitive_scenes_are_labelled_encoded_and_stored() {
    use flashplan_dataset::generate::Scenes;
    let m = robot();
    let floor = m.default_floor_z;
    let expert = ExpertConfig { scenes: Scenes::RandomPrimitivesV1, ..ExpertConfig::default() };
    let (samples, counts) = generate(&m, floor, 24, 6, (0, 1), &expert, &|| {}).unwrap();
    assert!(samples.iter().all(|s| s.boxes.is_empty()) && samples.iter().any(|s| !s.obstacles.is_empty()));
    assert!(counts.feasible > 12, "{counts:?}");
    for s in &samples {
        let checker = CollisionChecker::new(&m, &s.scene(floor).unwrap()).unwrap();
        if s.feasible {
            assert!(is_polyline_valid(&checker, &s.q), "labelled path {} invalid among its primitives", s.id);
        }
        // The grid is the primitives' (nothing but the floor in an empty scene's).
        let cores = s.cores();
        assert_eq!(s.grid, encode_grid(Shapes { boxes: &[], cores: &cores }));
        if !s.obstacles.is_empty() {
            assert_ne!(s.grid, encode_grid(Shapes::boxes(&[])), "sample {}: its primitives are in the grid", s.id);
        }
    }
    let dir = std::env::temp_dir().join(format!("flashplan-primitives-ds-{}", std::process::id()));
    let meta = Meta { expert, ..meta(counts) };
    write(&dir, &samples, &meta).unwrap();
    let (back, meta_back) = read(&dir).unwrap();
    assert_eq!(meta_back.expert.scenes, Scenes::RandomPrimitivesV1);
    for (a, b) in samples.iter().zip(&back) {
        assert_eq!((a.id, &a.obstacles, &a.boxes, &a.grid), (b.id, &b.obstacles, &b.boxes, &b.grid));
    }
    // Corrupt the first stored obstacle's kind.
    let path = dir.join("dataset.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let k = samples.iter().position(|s| !s.obstacles.is_empty()).unwrap();
    let view = st.tensor("obstacles").unwrap();
    let offset = view.data().as_ptr() as usize - bytes.as_ptr() as usize + k * 6 * 11 * 8;
    let mut bad = bytes.clone();
    bad[offset..offset + 8].copy_from_slice(&7.0f64.to_le_bytes());
    std::fs::write(&path, &bad).unwrap();
    let err = read(&dir).unwrap_err().to_string();
    assert!(err.contains(&format!("sample {k}, obstacle 0")) && err.contains("unknown obstacle kind"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
