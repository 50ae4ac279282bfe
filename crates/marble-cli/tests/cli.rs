//! The `marble` binary end to end: documented failures give one line and a non-zero exit code;
//! a small run writes the run directory of interface.md.

use std::path::PathBuf;
use std::process::Command;

fn marble(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marble"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marble-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every documented bad input: exit code 2 and exactly one line naming key/file, value and
/// what is allowed — no panic message, no backtrace.
#[test]
fn bad_input_gives_one_line_and_exit_code_2() {
    let d = tmp("bad");
    let bad_scene = d.join("bad.toml");
    std::fs::write(&bad_scene, "[solvent]\ndensity = 0.0\n").unwrap();
    let unknown = d.join("unknown.toml");
    std::fs::write(&unknown, "[colloid]\nradius = 3.0\nmas = 2.0\n").unwrap();
    let syntax = d.join("syntax.toml");
    std::fs::write(&syntax, "[run\nsteps = 3\n").unwrap();
    let bs = bad_scene.to_str().unwrap();
    let us = unknown.to_str().unwrap();
    let ss = syntax.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", bs], "bad.toml: scene key `solvent.density` = 0: must be a finite number > 0 (in σ⁻³)"),
        (vec!["simulate", us], "unknown.toml: unknown scene key `colloid.mas`"),
        (vec!["simulate", ss], "syntax.toml: not valid TOML"),
        (vec!["simulate", "/nonexistent/scene.toml"], "/nonexistent/scene.toml: cannot read scene file"),
        (vec!["simulate", "--set", "run.dt=-0.01"], "scene key `run.dt` = -0.01: must be a finite number > 0 (in τ)"),
        (vec!["simulate", "--set", "run.steps=2.5"], "scene key `run.steps` = 2.5: must be a whole number ≥ 0"),
        (vec!["simulate", "--set", "solvent.cutoff=11"], "scene key `solvent.cutoff` = 11: must be at most box.length/3"),
        (vec!["simulate", "--set", "colloid.mass=-1"], "scene key `colloid.mass` = -1: must be a finite number > 0 (in m)"),
        (vec!["simulate", "--set", "colloid.gamma=-2"], "scene key `colloid.gamma` = -2: must be a finite number ≥ 0"),
        (vec!["simulate", "--set", "colloid.radius=2.0"], "scene key `colloid.radius` = 2: must be larger than colloid.lj.offset = 2"),
        (vec!["simulate", "--set", "box.length=9.0"], "scene key `colloid.radius` = 3: the colloid's reach R + r_c = 4 plus the solvent cutoff must stay below box.length/2"),
        (vec!["simulate", "--set", "nonsense"], "--set `nonsense`: expected KEY=VALUE"),
        (vec!["simulate", "--set", "colloid.coupling=weird"], "scene key `colloid.coupling` = \"weird\": must be one of"),
        (vec!["simulate", "--threads", "0"], "--threads 0: must be a whole number ≥ 1"),
        (vec!["simulate", "--threads", "two"], "invalid value 'two' for '--threads <THREADS>'"),
        (vec!["simulate", "--bogus"], "unexpected argument '--bogus' found"),
        (vec!["frobnicate"], "unrecognized subcommand 'frobnicate'"),
        (vec!["bench", "--steps", "0"], "--steps 0: must be a whole number ≥ 1"),
    ];
    for (args, expected) in cases {
        let (code, stdout, stderr) = marble(&args);
        assert_eq!(code, 2, "{args:?}: exit code {code}, stderr {stderr}");
        assert!(stdout.is_empty(), "{args:?}: stdout {stdout}");
        assert_eq!(
            stderr.lines().count(),
            1,
            "{args:?}: not one line: {stderr}"
        );
        assert!(stderr.starts_with("marble: "), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{args:?}: {stderr:?} does not contain {expected:?}"
        );
        assert!(
            !stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"),
            "{args:?}: {stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble scene` prints TOML with a unit and comment on every key that parses back to the
/// built-in scene.
#[test]
fn scene_output_parses_back_to_the_builtin_scene() {
    let (code, stdout, _) = marble(&["scene"]);
    assert_eq!(code, 0);
    let parsed = marble_core::scene::Scene::from_toml_str(&stdout).unwrap();
    assert_eq!(parsed, marble_core::scene::Scene::builtin());
    for line in stdout
        .lines()
        .filter(|l| l.contains(" = ") && !l.starts_with('#'))
    {
        assert!(line.contains("# ["), "key without unit/comment: {line}");
    }
    // And the printed file works as a scene file.
    let d = tmp("scene");
    let p = d.join("s.toml");
    std::fs::write(&p, &stdout).unwrap();
    let (code, _, stderr) = marble(&[
        "simulate",
        p.to_str().unwrap(),
        "--quiet",
        "--set",
        "run.steps=20",
        "--set",
        "run.equilibration=0",
        "--set",
        "box.length=11",
        "--out",
        d.join("run").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A small run writes scene.toml (resolved, parses back), frames.mtrj and summary.json with the
/// keys of interface.md; the temperature summary is finite.
#[test]
fn simulate_writes_the_run_directory() {
    let d = tmp("run");
    let out = d.join("run");
    let (code, stdout, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--threads",
        "2",
        "--set",
        "box.length=11",
        "--set",
        "run.steps=200",
        "--set",
        "run.equilibration=10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("solvent temperature"));
    let scene = std::fs::read_to_string(out.join("scene.toml")).unwrap();
    let resolved = marble_core::scene::Scene::from_toml_str(&scene).unwrap();
    assert_eq!(resolved.steps, 200);
    assert!((resolved.colloid.unwrap().mass - 339.2920).abs() < 1e-3);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "steps",
        "dt",
        "n_solvent",
        "threads",
        "wall_seconds",
        "particle_steps_per_second",
        "momentum_max_abs",
    ] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    assert_eq!(s["threads"], 2);
    for t in ["solvent", "colloid_translational", "colloid_rotational"] {
        assert!(s["temperature"][t]["mean"].as_f64().unwrap().is_finite());
        assert!(s["temperature"][t]["stderr"].as_f64().unwrap().is_finite());
    }
    assert!(out.join("frames.mtrj").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble bench` ends with the particle-steps per second as a bare number.
#[test]
fn bench_last_line_is_a_bare_number() {
    let (code, stdout, stderr) = marble(&[
        "bench",
        "--set",
        "box.length=11",
        "--steps",
        "5",
        "--warmup",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let last = stdout.lines().last().unwrap();
    assert!(last.parse::<f64>().unwrap() > 0.0, "{last}");
    let j: serde_json::Value = serde_json::from_str(stdout.lines().next().unwrap()).unwrap();
    assert!(j["particle_steps_per_second"].as_f64().unwrap() > 0.0);
}

/// SIGTERM mid-run: the run finishes its step, flushes the frames, writes a checkpoint and
/// exits with 143; the frames are readable, and `--resume` completes the run with frames
/// identical to an uninterrupted run.
#[test]
fn sigterm_leaves_readable_frames_and_a_resumable_checkpoint() {
    let d = tmp("sigterm");
    let (a, b) = (d.join("killed"), d.join("whole"));
    let args = [
        "--set",
        "box.length=11",
        "--set",
        "run.steps=30000",
        "--set",
        "run.equilibration=0",
        "--set",
        "output.every=5",
    ];
    let mut child = Command::new(env!("CARGO_BIN_EXE_marble"))
        .arg("simulate")
        .arg("--quiet")
        .args(args)
        .arg("--out")
        .arg(&a)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let frames = a.join("frames.mtrj");
    let t0 = std::time::Instant::now();
    while std::fs::metadata(&frames).map(|m| m.len()).unwrap_or(0) < 20_000 {
        assert!(t0.elapsed().as_secs() < 60, "run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = marble_core::frames::TrajectoryReader::open(&frames).unwrap();
    assert_eq!(r.trailing_bytes, 0);
    let n_killed = r.n_records;
    assert!(n_killed > 10 && n_killed < 6001, "{n_killed} frames");
    assert!(a.join("checkpoint.bin").exists());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    // Resume to a shorter total than planned, and compare with an uninterrupted run of it.
    let steps = format!("run.steps={}", (n_killed - 1) * 5 + 500);
    let (code, _, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--resume",
        a.to_str().unwrap(),
        "--set",
        &steps,
    ]);
    assert_eq!(code, 0, "{stderr}");
    let mut whole_args: Vec<&str> = vec!["simulate", "--quiet"];
    whole_args.extend_from_slice(&args);
    whole_args.extend_from_slice(&["--set", &steps, "--out", b.to_str().unwrap()]);
    let (code, _, stderr) = marble(&whole_args);
    assert_eq!(code, 0, "{stderr}");
    let rec = |p: PathBuf| {
        let r = marble_core::frames::TrajectoryReader::open(&p).unwrap();
        std::fs::read(&p).unwrap()[r.header.header_bytes as usize..].to_vec()
    };
    let (ra, rb) = (rec(a.join("frames.mtrj")), rec(b.join("frames.mtrj")));
    assert_eq!(ra.len(), rb.len());
    assert!(ra == rb, "resumed frames differ from the uninterrupted run");
    let _ = std::fs::remove_dir_all(&d);
}
