//! Golden trajectory in data/golden-run (provenance: data/README.md): the current reader still
//! reads it, the current engine reproduces it bit for bit, and the current analysis gives its
//! stored numbers. Regenerate deliberately with MARBLE_REGENERATE_GOLDEN=1.

mod common;
use marble_core::frames::{TrajectoryReader, FRAMES_FILE};
use marble_core::run::{run, RunConfig};
use std::path::PathBuf;

/// The scene of the golden run (also stored in data/golden-run/scene.toml).
const GOLDEN: &[&str] = &[
    "box.length=11.0",
    "run.steps=2000",
    "run.equilibration=0",
    "output.every=10",
    "run.seed=2024",
];

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/golden-run")
}

fn analyse(dir: &std::path::Path, out: &std::path::Path) -> serde_json::Value {
    let tr = marble_analysis::input::load(dir, &[]).unwrap();
    let mut s = marble_analysis::Settings::default();
    s.options.msd_t_min = 2.0;
    s.options.gk_cutoff = 2.0;
    // The stored D are of the estimators themselves: a 20 τ run is far shorter than the
    // hydrodynamic tail's regime (t ≫ R²/ν ≈ 22 τ), whose model is tested in theory.rs.
    s.options.tail_correction = false;
    serde_json::to_value(marble_analysis::analyze(&[tr], &s, out).unwrap()).unwrap()
}

#[test]
fn golden_trajectory_is_read_reproduced_and_analysed_unchanged() {
    let dir = golden_dir();
    let fresh = std::env::temp_dir().join(format!("marble-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&fresh);
    let sc = common::scene(GOLDEN);
    let cfg = RunConfig {
        out_dir: Some(fresh.clone()),
        stop: None,
        threads: 2,
        program: String::new(),
    };
    run(&sc, &cfg, &mut |_| {}).unwrap();
    if std::env::var("MARBLE_REGENERATE_GOLDEN").is_ok() {
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["scene.toml", FRAMES_FILE] {
            std::fs::copy(fresh.join(f), dir.join(f)).unwrap();
        }
        let a = analyse(&dir, &fresh.join("analysis"));
        let g = &a["groups"][0]["diffusion"];
        let expected = serde_json::json!({"green_kubo": g["green_kubo"]["value"], "msd": g["msd"]["value"], "frames": 201});
        std::fs::write(
            dir.join("expected.json"),
            serde_json::to_string_pretty(&expected).unwrap() + "\n",
        )
        .unwrap();
    }
    let r = TrajectoryReader::open(&dir.join(FRAMES_FILE))
        .expect("the current reader reads the golden file");
    assert_eq!(r.n_records, 201);
    assert_eq!(r.trailing_bytes, 0);
    // The frame records must be identical; the header may only differ by scene keys added
    // since (their defaults must not change the physics, which the records then prove).
    let fresh_r = TrajectoryReader::open(&fresh.join(FRAMES_FILE)).unwrap();
    assert_eq!(
        r.header.fields, fresh_r.header.fields,
        "frame layout changed"
    );
    let records = |p: &std::path::Path, hb: u32| std::fs::read(p).unwrap()[hb as usize..].to_vec();
    assert!(
        records(&dir.join(FRAMES_FILE), r.header.header_bytes) == records(&fresh.join(FRAMES_FILE), fresh_r.header.header_bytes),
        "the engine no longer reproduces the frames of data/golden-run/frames.mtrj bit for bit (regenerate only if the change is intended: data/README.md)"
    );
    let stored = marble_core::scene::Scene::from_toml_str(&r.header.scene)
        .expect("the golden header's scene still parses");
    assert_eq!(stored.steps, sc.steps);
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    let a = analyse(&dir, &fresh.join("analysis"));
    for m in ["green_kubo", "msd"] {
        let (x, y) = (
            a["groups"][0]["diffusion"][m]["value"].as_f64().unwrap(),
            expected[m].as_f64().unwrap(),
        );
        assert!((x - y).abs() <= 1e-12 * y.abs(), "{m}: {x} vs stored {y}");
    }
    let _ = std::fs::remove_dir_all(&fresh);
}
