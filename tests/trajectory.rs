//! The frames file: determinism across thread counts, round trip, damaged files.

mod common;
use common::*;
use marble_core::frames::{TrajectoryReader, FRAMES_FILE, SNAPSHOTS_FILE};
use marble_core::run::{run, RunConfig};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marble-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run_in(dir: &std::path::Path, sets: &[&str], threads: usize) {
    let sc = scene(sets);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let cfg = RunConfig {
        out_dir: Some(dir.to_path_buf()),
        stop: None,
        threads,
        program: "marble first".into(),
    };
    pool.install(|| run(&sc, &cfg, &mut |_| {})).unwrap();
}

const SHORT: &[&str] = &[
    "box.length=12.0",
    "run.steps=300",
    "run.equilibration=20",
    "output.every=10",
    "output.snapshot_every=100",
    "colloid.external_force=[1.0,0,0]",
];

/// Same scene and seed on 1 and 2 threads (and 3, an odd split) give identical frame-file and
/// snapshot bytes: the determinism contract of marble-core. For both integrators (the Shardlow
/// sweep updates velocities sequentially in coloured blocks).
#[test]
fn trajectory_is_bit_identical_for_any_thread_count() {
    for integrator in ["velocity-verlet", "shardlow"] {
        let mut sets = SHORT.to_vec();
        let choice = format!("run.integrator={integrator}");
        sets.push(&choice);
        bit_identical_for_any_thread_count(&sets, integrator);
    }
}

fn bit_identical_for_any_thread_count(sets: &[&str], tag: &str) {
    let dirs: Vec<PathBuf> = [1usize, 2, 3]
        .iter()
        .map(|t| tmp(&format!("threads{t}-{tag}")))
        .collect();
    for (d, t) in dirs.iter().zip([1usize, 2, 3]) {
        run_in(d, sets, t);
    }
    let a = std::fs::read(dirs[0].join(FRAMES_FILE)).unwrap();
    assert!(a.len() > 1000);
    for d in &dirs[1..] {
        assert_eq!(
            a,
            std::fs::read(d.join(FRAMES_FILE)).unwrap(),
            "frames differ for {}",
            d.display()
        );
        assert_eq!(
            std::fs::read(dirs[0].join(SNAPSHOTS_FILE)).unwrap(),
            std::fs::read(d.join(SNAPSHOTS_FILE)).unwrap()
        );
    }
    // A different seed gives a different trajectory (the comparison can fail).
    let other = tmp(&format!("seed-{tag}"));
    let mut sets = sets.to_vec();
    sets.push("run.seed=5");
    run_in(&other, &sets, 2);
    assert_ne!(a, std::fs::read(other.join(FRAMES_FILE)).unwrap());
    for d in dirs.iter().chain([&other]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Written frames read back: header, field names, scene, count, and values that match the
/// run's summary (last frame's step; momentum at round-off).
#[test]
fn frames_round_trip_through_the_reader() {
    let d = tmp("roundtrip");
    run_in(&d, SHORT, 2);
    let mut r = TrajectoryReader::open(&d.join(FRAMES_FILE)).unwrap();
    assert_eq!(r.n_records, 31);
    assert_eq!(r.trailing_bytes, 0);
    assert!(r.header.colloid);
    assert_eq!(r.header.fields.len(), 37);
    assert!(r.header.scene.contains("external_force"));
    let frames: Vec<_> = r.frames().unwrap().collect();
    assert_eq!(frames.len(), 31);
    assert_eq!(frames[0].step, 20);
    assert_eq!(frames[30].step, 320);
    assert_eq!(r.frame(30).unwrap(), frames[30]);
    let t = r.field("t").unwrap();
    assert!((frames[1].values[t] - 0.3).abs() < 1e-12);
    let px = r.field("px").unwrap();
    assert!(frames.iter().all(|f| f.values[px].abs() < 1e-9));
    // The colloid's fields are recorded and finite in every frame, and its unwrapped centre
    // moves continuously (less than 0.5 σ between frames 10 steps apart). Its drift along the
    // force, F t/ζ ≈ 0.01 σ over these 3 τ, is far below its Brownian spread (≈ 0.1 σ), so
    // this short run cannot show it.
    let x = r.field("x").unwrap();
    let colloid: Vec<usize> = marble_core::frames::COLLOID_FIELDS
        .iter()
        .map(|f| r.field(f).unwrap())
        .collect();
    assert!(frames
        .iter()
        .all(|f| colloid.iter().all(|&k| f.values[k].is_finite())));
    assert!(frames
        .windows(2)
        .all(|w| (w[1].values[x] - w[0].values[x]).abs() < 0.5));
    let mut s = TrajectoryReader::open(&d.join(SNAPSHOTS_FILE)).unwrap();
    assert_eq!(s.n_records, 4);
    let snap = s.snapshot(3).unwrap();
    assert_eq!(snap.step, 320);
    assert_eq!(snap.beads.len() as u64, s.header.n_solvent);
    assert!(snap.beads.iter().all(|b| b[0] >= 0.0 && b[0] <= 12.0));
    let _ = std::fs::remove_dir_all(&d);
}

/// A file cut mid-record (a killed run) yields every complete frame and reports the rest;
/// wrong magic, unknown version and impossible header sizes give one-line errors naming the
/// file, without large allocations.
#[test]
fn damaged_trajectory_files_are_read_or_refused_cleanly() {
    let d = tmp("damaged");
    run_in(&d, SHORT, 2);
    let path = d.join(FRAMES_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let r = TrajectoryReader::open(&path).unwrap();
    let (hb, rb) = (
        r.header.header_bytes as usize,
        r.header.record_bytes as usize,
    );
    let cut = d.join("cut.mtrj");
    std::fs::write(&cut, &bytes[..hb + 7 * rb + 13]).unwrap();
    let r = TrajectoryReader::open(&cut).unwrap();
    assert_eq!(r.n_records, 7);
    assert_eq!(r.trailing_bytes, 13);
    assert_eq!(r.frames().unwrap().count(), 7);

    let write_err = |name: &str, b: &[u8]| -> String {
        let p = d.join(name);
        std::fs::write(&p, b).unwrap();
        TrajectoryReader::open(&p).err().expect("must be refused").0
    };
    let mut bad = bytes.clone();
    bad[0] = b'X';
    let e = write_err("magic.mtrj", &bad);
    assert!(e.contains("magic.mtrj: not a marble trajectory"), "{e}");
    let mut bad = bytes.clone();
    bad[8..12].copy_from_slice(&7u32.to_le_bytes());
    let e = write_err("version.mtrj", &bad);
    assert!(
        e.contains("version.mtrj: trajectory format version 7 is not supported"),
        "{e}"
    );
    let mut bad = bytes.clone();
    bad[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = write_err("header.mtrj", &bad);
    assert!(e.contains("header.mtrj: corrupt header"), "{e}");
    let mut bad = bytes.clone();
    bad[40..44].copy_from_slice(&(u32::MAX - 8).to_le_bytes());
    let e = write_err("scene.mtrj", &bad);
    assert!(e.contains("scene.mtrj: corrupt header"), "{e}");
    let e = write_err("short.mtrj", &bytes[..20]);
    assert!(e.contains("short.mtrj: not a marble trajectory"), "{e}");
    assert!(!e.contains('\n'));
    let _ = std::fs::remove_dir_all(&d);
}

fn records(path: &std::path::Path) -> Vec<u8> {
    let r = TrajectoryReader::open(path).unwrap();
    let b = std::fs::read(path).unwrap();
    b[r.header.header_bytes as usize..].to_vec()
}

/// A run of 2N steps and a run of N steps resumed for N more give byte-identical frames and
/// snapshots files, headers (which hold the scene, run.steps included) too: the counter-based
/// noise and the checkpoint hold the whole state, and a resumed file gets the new scene's header.
#[test]
fn resumed_run_gives_identical_frames() {
    let full = tmp("full");
    let half = tmp("half");
    let long: Vec<&str> = [SHORT, &["run.steps=600", "output.checkpoint_every=170"]].concat();
    run_in(&full, &long, 2);
    let first: Vec<&str> = [SHORT, &["output.checkpoint_every=170"]].concat();
    run_in(&half, &first, 1);
    let cfg = RunConfig {
        out_dir: Some(half.clone()),
        stop: None,
        threads: 2,
        program: "marble second".into(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (scene, _) = pool
        .install(|| marble_core::run::resume(&["run.steps=600".into()], &cfg, &mut |_| {}))
        .unwrap();
    assert_eq!(scene.steps, 600);
    // The summary names the program of each invocation, in order.
    let summary = marble_core::run::RunSummary::read(&half).unwrap();
    assert_eq!(summary.marble, ["marble first", "marble second"]);
    for f in [FRAMES_FILE, SNAPSHOTS_FILE] {
        assert_eq!(
            records(&full.join(f)),
            records(&half.join(f)),
            "{f}: records"
        );
        assert!(
            std::fs::read(full.join(f)).unwrap() == std::fs::read(half.join(f)).unwrap(),
            "{f}: the files differ (header)"
        );
    }
    assert_eq!(
        TrajectoryReader::open(&half.join(FRAMES_FILE))
            .unwrap()
            .n_records,
        61
    );
    // A forbidden change is refused.
    let e = marble_core::run::resume(&["colloid.gamma=1".into()], &cfg, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("only run.steps and output.checkpoint_every may change"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&full);
    let _ = std::fs::remove_dir_all(&half);
}

/// The state after 40 steps is bit-identical on 1, 2, 3 and 4 threads, for both integrators
/// and with the colloid (γ = 20; Shardlow with both torque arms, so the sequential surface
/// sweep is covered too). The step is one parallel region (marble_core::team) whose items are
/// handed out dynamically; 3 and 4 threads on a 2-core machine also exercise the waiting
/// threads' yield and the region's fallback when a helper is late. Expected value: the
/// 1-thread state (determinism contract, ARCHITECTURE.md).
#[test]
fn state_is_bit_identical_on_one_to_four_threads() {
    for (integrator, arm) in [
        ("velocity-verlet", "surface"),
        ("shardlow", "surface"),
        ("shardlow", "bead"),
    ] {
        let integ = format!("run.integrator=\"{integrator}\"");
        let arm = format!("colloid.torque_arm=\"{arm}\"");
        let sc = scene(&[
            "box.length=12.0",
            &integ,
            &arm,
            "colloid.gamma=20.0",
            "colloid.external_force=[1.0,0,0]",
        ]);
        let reference = run_steps(&sc, 40, 1);
        for t in 2..=4 {
            let sim = run_steps(&sc, 40, t);
            let same =
                |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
            assert!(
                same(&sim.x, &reference.x)
                    && same(&sim.vz, &reference.vz)
                    && sim.id == reference.id,
                "{integrator}: solvent state on {t} threads differs from 1 thread"
            );
            let (c, r) = (&sim.colloids[0], &reference.colloids[0]);
            assert!(
                same(&c.position, &r.position)
                    && same(&c.velocity, &r.velocity)
                    && same(&c.omega, &r.omega),
                "{integrator}: colloid state on {t} threads differs from 1 thread"
            );
        }
    }
}

/// A box elongated along z (11 × 11 × 24 σ) with a colloid off its centre: the cell grid of
/// 11 × 11 × 24 cells has other block counts per axis, and the state after 40 Shardlow steps
/// is bit-identical on 1 to 4 threads (determinism contract, ARCHITECTURE.md).
#[test]
fn elongated_box_state_is_bit_identical_on_one_to_four_threads() {
    let sc = scene(&[
        "box.length=[11.0, 11.0, 24.0]",
        "run.integrator=\"shardlow\"",
        "run.dt=0.03",
        "colloid.gamma=20.0",
        "colloid.external_force=[0,0,5.0]",
        "colloids=[{position=[5.5, 5.5, 3.0]}]",
    ]);
    assert_eq!(
        sc.n_solvent(),
        (3.0 * (11.0 * 11.0 * 24.0 - 36.0 * std::f64::consts::PI)).round() as usize
    );
    let reference = run_steps(&sc, 40, 1);
    assert_eq!(reference.cells.n, [11, 11, 24]);
    for t in 2..=4 {
        let sim = run_steps(&sc, 40, t);
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(
            same(&sim.x, &reference.x) && same(&sim.vz, &reference.vz) && sim.id == reference.id,
            "solvent state on {t} threads differs from 1 thread"
        );
        let (c, r) = (&sim.colloids[0], &reference.colloids[0]);
        assert!(
            same(&c.position, &r.position)
                && same(&c.velocity, &r.velocity)
                && same(&c.omega, &r.omega),
            "colloid state on {t} threads differs from 1 thread"
        );
    }
}
