//! The `marble` binary end to end: documented failures give one line and a non-zero exit code;
//! a small run writes the documented run directory (README, "Run directory").
#![allow(clippy::needless_range_loop)]

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{marble, tmp};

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
        (vec!["bench", "--vs-lammps", "--steps", "0"], "--steps 0: must be a whole number ≥ 1"),
        (vec!["simulate", "--resume", "/nonexistent", "--set", "colloid.gamma=1"], "--resume with --set colloid.gamma: only run.steps and output.checkpoint_every may change"),
        (vec!["simulate", "--resume", "/nonexistent", "--set", "run.steps=10"], "/nonexistent/scene.toml: cannot read"),
        (vec!["bench", "--vs-lammps", "--lammps-dir", "/nonexistent"], "--vs-lammps: /nonexistent/bench.sh not found"),
        (vec!["bench", "--accuracy", "--tau-diffusion", "10"], "--tau-diffusion 10: must be at least 100 τ"),
        (vec!["bench", "--accuracy", "--tau-temperature=-1"], "--tau-temperature -1: must be a finite number > 0"),
        (vec!["simulate", "--set", "run.integrator=leapfrog"], "scene key `run.integrator` = \"leapfrog\": must be one of"),
        (vec!["validate", "--seeds", "1"], "--seeds 1: must be at least 2"),
        (vec!["validate", "--tau", "0"], "--tau 0: must be a finite number > 0"),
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
/// documented keys (README, "Run directory"); the temperature summary is finite.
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
    let child = Command::new(env!("CARGO_BIN_EXE_marble"))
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

/// A minimal GSD reader written from the file-layer specification, independent of the writer:
/// returns (name → (N, M, type, bytes)) for one frame.
fn gsd_frame(
    path: &std::path::Path,
    frame: u64,
) -> std::collections::HashMap<String, (u64, u32, u8, Vec<u8>)> {
    let b = std::fs::read(path).unwrap();
    let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
    assert_eq!(u64_at(0), 0x65DF65DF65DF65DF, "GSD magic");
    let (index_loc, index_n, names_loc, names_n) = (
        u64_at(8) as usize,
        u64_at(16) as usize,
        u64_at(24) as usize,
        u64_at(32) as usize,
    );
    let version = u32::from_le_bytes(b[44..48].try_into().unwrap());
    assert_eq!(version >> 16, 2);
    assert_eq!(&b[112..117], b"hoomd");
    let names: Vec<String> = b[names_loc..names_loc + 64 * names_n]
        .split(|c| *c == 0)
        .filter(|s| !s.is_empty())
        .map(|s| String::from_utf8(s.to_vec()).unwrap())
        .collect();
    let mut out = std::collections::HashMap::new();
    for k in 0..index_n {
        let o = index_loc + 32 * k;
        let loc = u64_at(o + 16) as usize;
        if loc == 0 {
            break;
        }
        let (f, n) = (u64_at(o), u64_at(o + 8));
        let m = u32::from_le_bytes(b[o + 24..o + 28].try_into().unwrap());
        let id = u16::from_le_bytes(b[o + 28..o + 30].try_into().unwrap()) as usize;
        let ty = b[o + 30];
        let size = [0usize, 1, 2, 4, 8, 1, 2, 4, 8, 4, 8][ty as usize];
        if f == frame {
            out.insert(
                names[id].clone(),
                (
                    n,
                    m,
                    ty,
                    b[loc..loc + size * (n as usize) * m as usize].to_vec(),
                ),
            );
        }
    }
    out
}

/// Every export format round-trips: GSD read back by an independent reader (and by the `gsd`
/// Python package when installed — .ci/run installs it and sets MARBLE_REQUIRE_GSD=1), XYZ
/// frame structure, and the CSV / Parquet colloid tables analysed to the same D as the run.
#[test]
fn export_formats_round_trip() {
    let d = tmp("export");
    let run = d.join("run");
    let (code, _, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--set",
        "box.length=11",
        "--set",
        "run.steps=400",
        "--set",
        "run.equilibration=0",
        "--set",
        "output.snapshot_every=100",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    for f in ["xyz", "gsd", "csv", "parquet"] {
        let (code, _, stderr) = marble(&["export", run.to_str().unwrap(), "--format", f]);
        assert_eq!(code, 0, "{f}: {stderr}");
    }
    let mut snaps =
        marble_core::frames::TrajectoryReader::open(&run.join("snapshots.mtrj")).unwrap();
    let last = snaps.snapshot(4).unwrap();
    let gsd = run.join("trajectory.gsd");
    let fr = gsd_frame(&gsd, 4);
    let n_beads = last.beads.len();
    assert_eq!(
        u32::from_le_bytes(fr["particles/N"].3[..4].try_into().unwrap()) as usize,
        n_beads + 1
    );
    assert_eq!(
        u64::from_le_bytes(fr["configuration/step"].3[..8].try_into().unwrap()),
        400
    );
    let pos = &fr["particles/position"];
    assert_eq!((pos.0 as usize, pos.1, pos.2), (n_beads + 1, 3, 9));
    let p0: Vec<f32> = pos.3[..12]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    for a in 0..3 {
        assert_eq!(
            p0[a],
            last.beads[0][a] - 5.5,
            "GSD positions are centred on the origin"
        );
    }
    let diam = &fr["particles/diameter"].3;
    assert_eq!(
        f32::from_le_bytes(diam[diam.len() - 4..].try_into().unwrap()),
        6.0
    );
    let py = "import gsd.hoomd,sys\nt=gsd.hoomd.open(sys.argv[1],'r')\nf=t[-1]\nprint(len(t),f.particles.N,''.join(f.particles.types),f.configuration.step,f.particles.diameter[-1],f.particles.typeid[-1])";
    match Command::new("python3")
        .args(["-c", py, gsd.to_str().unwrap()])
        .output()
    {
        Ok(o) if o.status.success() => {
            assert_eq!(
                String::from_utf8_lossy(&o.stdout).trim(),
                format!("5 {} SC 400 6.0 1", n_beads + 1)
            );
        }
        other => {
            assert!(
                std::env::var("MARBLE_REQUIRE_GSD").is_err(),
                "python gsd reader unavailable: {other:?}"
            );
            eprintln!(
                "note: python package gsd not installed; checked with the built-in reader only"
            );
        }
    }
    let xyz = std::fs::read_to_string(run.join("trajectory.xyz")).unwrap();
    let lines: Vec<&str> = xyz.lines().collect();
    assert_eq!(lines.len(), 5 * (n_beads + 3));
    assert!(lines[1].starts_with("Lattice=\"11 0 0 0 11 0 0 0 11\""));
    assert!(lines[n_beads + 2].starts_with("C ") && lines[n_beads + 2].ends_with(" 3"));
    // Tables analysed as "another engine's" trajectories give the run's own numbers.
    let analyse = |input: &str, extra: &[&str]| -> serde_json::Value {
        let out = d.join(format!("an-{}", input.replace('/', "_")));
        let mut args = vec![
            "analyze",
            input,
            "--out",
            out.to_str().unwrap(),
            "--msd-t-min",
            "0.5",
            "--gk-cutoff",
            "0.5",
        ];
        args.extend_from_slice(extra);
        let (code, stdout, stderr) = marble(&args);
        assert_eq!(code, 0, "{stderr}");
        // The theory line ends with the slip length to 2 significant digits and its unit.
        let line = stdout
            .lines()
            .find(|l| l.contains("slip length "))
            .unwrap_or_else(|| panic!("{stdout}"));
        let b = line.rsplit("slip length ").next().unwrap();
        if let Some(num) = b.strip_suffix(" σ") {
            let x: f64 = num.parse().unwrap_or_else(|_| panic!("{line}"));
            let digits = num.trim_start_matches(['-', '0', '.']).replace('.', "");
            assert!(digits.len() <= 2 || x.abs() >= 100.0, "{line}");
        } else {
            assert_eq!(b, "∞ (perfect slip)", "{line}");
        }
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap()
    };
    let base = analyse(run.to_str().unwrap(), &[]);
    for t in ["colloid.csv", "colloid.parquet"] {
        let p = run.join(t);
        let a = analyse(
            p.to_str().unwrap(),
            &["--set", "box.length=11", "--eta", "1.23"],
        );
        for m in ["green_kubo", "msd"] {
            let (x, y) = (
                a["groups"][0]["diffusion"][m]["value"].as_f64().unwrap(),
                base["groups"][0]["diffusion"][m]["value"].as_f64().unwrap(),
            );
            assert!((x - y).abs() <= 1e-9 * y.abs(), "{t} {m}: {x} vs {y}");
        }
    }
    // A run without snapshots cannot give GSD, and says how to get them.
    let (code, _, stderr) = marble(&["export", d.to_str().unwrap(), "--format", "gsd"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("not a run directory"), "{stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A blow-up stops the run with one line naming the step, what failed and a hint (exit 1);
/// the frames written so far stay readable and the last good checkpoint is kept.
#[test]
fn blow_up_stops_with_one_line_and_keeps_frames_and_checkpoint() {
    let d = tmp("blowup");
    let out = d.join("run");
    let (code, _, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--set",
        "box.length=12",
        "--set",
        "run.seed=3",
        "--set",
        "run.dt=0.06",
        "--set",
        "colloid.lj.cutoff=wca",
        "--set",
        "run.equilibration=0",
        "--set",
        "run.steps=2000",
        "--set",
        "output.checkpoint_every=100",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("marble: step ") && stderr.contains("reduce run.dt below"),
        "{stderr}"
    );
    let step: u64 = stderr["marble: step ".len()..]
        .split(':')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        step > 100,
        "fails too early to test the checkpoint: {stderr}"
    );
    let r = marble_core::frames::TrajectoryReader::open(&out.join("frames.mtrj")).unwrap();
    assert_eq!(r.trailing_bytes, 0);
    // Frames at steps 0, 10, … before the failing step.
    assert_eq!(r.n_records, step.div_ceil(10));
    assert!(
        out.join("checkpoint.bin").exists(),
        "last good checkpoint kept"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["error"]
        .as_str()
        .unwrap()
        .starts_with(&format!("step {step}")));
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble viscosity` writes viscosity.json with eta.{value,stderr} (η₀ of the k → 0 fit),
/// wavelengths[] and methods.<name>, refuses a box.length of its own, and
/// `marble analyze --viscosity` uses it. (Tiny runs: the physics check is the ignored
/// `viscosity_methods_agree_at_k_to_zero` in tests/validation.rs.)
#[test]
fn viscosity_writes_its_result_and_analyze_uses_it() {
    let d = tmp("visc");
    let out = d.join("v");
    let (code, stdout, stderr) = marble(&[
        "viscosity",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--waves",
        "6:1,6:2",
        "--set",
        "run.steps=600",
        "--set",
        "run.equilibration=100",
        "--gk-steps",
        "600",
        "--gk-cutoff",
        "0.5",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("η₀ = "), "{stdout}");
    assert!(
        stdout.contains("k = 1.047 /σ (L = 6, n = 1): η(k) = "),
        "{stdout}"
    );
    assert!(stdout.contains("fit η(k) = η₀(1 − c k²)"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("viscosity.json")).unwrap())
            .unwrap();
    assert!(j["eta"]["value"].as_f64().unwrap() > 0.0);
    assert!(j["eta"]["stderr"].as_f64().unwrap() > 0.0);
    assert_eq!(j["wavelengths"].as_array().unwrap().len(), 2);
    assert_eq!(j["scene"]["integrator"], "velocity-verlet");
    let (code, _, stderr) = marble(&[
        "viscosity",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "box.length=6",
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--waves"), "{stderr}");
    for m in ["sinusoidal_shear", "green_kubo"] {
        assert!(
            j["methods"][m]["value"].as_f64().unwrap().is_finite(),
            "{m}"
        );
        assert!(j["methods"][m]["stderr"].is_number(), "{m}");
    }
    let (code, _, stderr) = marble(&[
        "analyze",
        "/nonexistent",
        "--viscosity",
        out.join("viscosity.json").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    let (code, _, stderr) = marble(&[
        "analyze",
        d.to_str().unwrap(),
        "--viscosity",
        "/nonexistent.json",
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("/nonexistent.json: cannot read"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble sweep`: the grid is the product of its axes, every run gets its directory, the
/// analysis sees one group per γ, a second invocation skips the finished runs, and one that
/// asks the same directories for a different scene is refused.
#[test]
fn sweep_runs_the_grid_once_and_analyzes_it() {
    let d = tmp("sweep");
    let file = d.join("sweep.toml");
    std::fs::write(&file, "[base]\n\"box.length\" = 11.0\n\"run.steps\" = 300\n\"run.equilibration\" = 20\n[grid]\n\"run.seed\" = [1, 2]\n").unwrap();
    let out = d.join("s");
    let args = [
        "sweep",
        file.to_str().unwrap(),
        "--grid",
        "colloid.gamma=0,5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = marble(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("4 runs"), "{stdout}");
    let runs: Vec<_> = std::fs::read_dir(out.join("runs")).unwrap().collect();
    assert_eq!(runs.len(), 4);
    let summary = out.join("runs/run.seed=1__colloid.gamma=5/summary.json");
    let before = std::fs::metadata(&summary).unwrap().modified().unwrap();
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis/analysis.json")).unwrap())
            .unwrap();
    assert_eq!(a["groups"].as_array().unwrap().len(), 2);
    assert_eq!(a["groups"][0]["inputs"].as_array().unwrap().len(), 2);
    let (code, _, stderr) = marble(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        std::fs::metadata(&summary).unwrap().modified().unwrap(),
        before,
        "a finished run was run again"
    );
    // The same directories asked for a different scene: refused, nothing is reused.
    let mut changed = args.to_vec();
    changed.extend(["--set", "colloid.external_force=[1.0,0.0,0.0]"]);
    let (code, _, stderr) = marble(&changed);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("already holds a run of a different scene")
            && stderr.contains("colloid.external_force")
            && stderr.lines().count() == 1,
        "{stderr}"
    );
    let (code, _, stderr) = marble(&[
        "sweep",
        "--grid",
        "colloid.gamma=-1",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("colloid.gamma") && stderr.lines().count() == 1,
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble bench --matrix` prints the L = 20/40 × solvent/colloid × 1/2 threads table and ends
/// with a bare number (tiny step counts: the throughput itself is not checked here).
#[test]
fn bench_matrix_prints_every_case() {
    let (code, stdout, stderr) = marble(&["bench", "--matrix", "--steps", "8", "--warmup", "1"]);
    assert_eq!(code, 0, "{stderr}");
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("| 20 ") || l.starts_with("| 40 "))
        .collect();
    assert_eq!(rows.len(), 8, "{stdout}");
    assert!(
        rows.iter().any(|r| r.contains("| 192000 | no | 2 |")),
        "{stdout}"
    );
    let last: f64 = stdout.lines().last().unwrap().parse().unwrap();
    assert!(last > 0.0);
}

/// The paper's physics acceptance: `marble validate` must
/// pass every check (drag D at γ = 5 against Hasimoto with the measured η within 2σ, the three
/// methods within 2σ of each other, D falling with γ from the perfect-slip towards the no-slip
/// value, D(L) against Hasimoto in marble's frame, Eq. 22 ÷ (1 − φ)², see docs/validation.md).
/// About 50 min of runs on 2 cores plus the η measurement: `cargo test --release --workspace --test cli -- --ignored`.
#[test]
#[ignore]
fn paper_physics_acceptance() {
    let d = tmp("validate");
    let (code, stdout, stderr) = marble(&["validate", "--quiet", "--out", d.to_str().unwrap()]);
    println!("{stdout}");
    assert_eq!(code, 0, "{stdout}\n{stderr}");
}

/// A foreign table of a synthetic Ornstein–Uhlenbeck colloid (velocity relaxation τ_v = 2 τ,
/// ⟨v_a²⟩ = 0.01 σ²/τ², so D = ⟨v_a²⟩ τ_v = 0.02 σ²/τ exactly, and no hydrodynamic tail): the
/// plain Green–Kubo and MSD values recover D within 3 standard errors; a table that states no
/// box gets no Hasimoto comparison and says so in one line; the tail model is applied only on
/// request and only with L and η known, and then reported beside the plain value, never in it.
#[test]
fn plain_estimators_on_a_tail_free_table_and_the_tail_model_only_on_request() {
    let d = tmp("ou-table");
    let (dt, tau, s2, n) = (0.5f64, 2.0f64, 0.01f64, 100_000usize);
    let exact = s2 * tau;
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut uni = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (a, b) = (1.0 - uni(), uni());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    let a = (-dt / tau).exp();
    let b = (s2 * (1.0 - a * a)).sqrt();
    let (mut v, mut r) = (
        [
            s2.sqrt() * gauss(),
            s2.sqrt() * gauss(),
            s2.sqrt() * gauss(),
        ],
        [0.0; 3],
    );
    let mut csv = String::from("t,x,y,z,vx,vy,vz\n");
    for k in 0..n {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            k as f64 * dt,
            r[0],
            r[1],
            r[2],
            v[0],
            v[1],
            v[2]
        ));
        for c in 0..3 {
            let next = a * v[c] + b * gauss();
            r[c] += 0.5 * dt * (v[c] + next);
            v[c] = next;
        }
    }
    let table = d.join("ou.csv");
    std::fs::write(&table, csv).unwrap();
    let run = |name: &str, extra: &[&str]| -> (String, String, serde_json::Value) {
        let out = d.join(name);
        let mut args = vec![
            "analyze",
            table.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let (code, stdout, stderr) = marble(&args);
        assert_eq!(code, 0, "{stderr}");
        let j = serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap())
            .unwrap();
        (stdout, stderr, j)
    };
    let value = |j: &serde_json::Value, m: &str| -> (f64, f64) {
        let e = &j["groups"][0]["diffusion"][m];
        (e["value"].as_f64().unwrap(), e["stderr"].as_f64().unwrap())
    };
    // No box stated: plain values, no theory, one line saying why.
    let (stdout, _, j) = run("plain", &[]);
    for m in ["green_kubo", "msd"] {
        let (x, s) = value(&j, m);
        assert!(
            (x - exact).abs() < 3.0 * s,
            "{m}: {x} ± {s} against {exact}"
        );
        assert!(s < 0.05 * exact, "{m}: error {s}");
    }
    let g = &j["groups"][0];
    assert!(g["hasimoto"].is_null() && g["slip_length"].is_null(), "{g}");
    assert!(g["params"]["box_length"].is_null());
    assert!(g["diffusion"].get("green_kubo_corrected").is_none());
    assert!(
        stdout.contains(
            "no theory comparison: the input states no box size (give --set box.length=L)"
        ),
        "{stdout}"
    );
    // The tail model asked for, box stated, but no η for another engine's solvent: not applied.
    let (_, stderr, j) = run(
        "tail-no-eta",
        &["--tail-correction", "--set", "box.length=20"],
    );
    assert!(stderr.contains("tail correction not applied"), "{stderr}");
    assert!(j["groups"][0]["diffusion"]
        .get("green_kubo_corrected")
        .is_none());
    assert!(j["groups"][0]["hasimoto"].is_null());
    // --set describes tables only: on a run directory it is refused, not ignored.
    let (code, _, stderr) = marble(&["analyze", d.to_str().unwrap(), "--set", "colloid.gamma=7"]);
    assert_eq!(code, 2);
    assert!(
        stderr.starts_with("marble: --set colloid.gamma=7: ")
            && stderr.contains("is a run directory"),
        "{stderr}"
    );
    // With L and η: the correction is reported beside the unchanged plain value.
    let (stdout, _, j) = run(
        "tail",
        &[
            "--tail-correction",
            "--set",
            "box.length=20",
            "--eta",
            "1.23",
        ],
    );
    let (plain, s) = value(&j, "green_kubo");
    let (corrected, _) = value(&j, "green_kubo_corrected");
    assert!((plain - exact).abs() < 3.0 * s, "{plain} ± {s}");
    // The correction is the model's tail averaged over the window, reported as such.
    let added = j["groups"][0]["green_kubo_tail_added"].as_f64().unwrap();
    assert!(added > 0.0);
    assert!(
        ((corrected - plain) - added).abs() < 0.02 * added,
        "{corrected} − {plain} against the tail added {added}"
    );
    assert!(j["groups"][0]["hasimoto"]["value"].as_f64().unwrap() > 0.0);
    assert!(
        stdout.contains("with the tail model beyond the window"),
        "{stdout}"
    );
    println!(
        "exact {exact}; plain GK {plain} ± {s}; with the tail model {corrected} ({:+.1} %)",
        100.0 * (corrected / exact - 1.0)
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `analyze` writes every figure as SVG, PNG and PDF with the same stem: the PNG has the PNG
/// signature and twice the SVG's pixel size, the PDF (feature `pdf`, on by default) is a PDF
/// with the font embedded. The
/// table's velocity has an anticorrelated part, so C_v is negative at the first lag and the
/// log-log VACF figure shows |C_v| with open markers and says so in its legend.
#[test]
fn analyze_writes_each_figure_as_svg_png_and_pdf() {
    let d = tmp("figures");
    let (dt, tau, s2, n) = (0.5f64, 2.0f64, 0.01f64, 20_000usize);
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uni = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (a, b) = (1.0 - uni(), uni());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    // v = OU + (e_k − e_{k−1}): the second part has variance 4⟨v_OU²⟩ and C(dt) = −1/2 of it,
    // which outweighs the OU part's e^(−dt/τ) = 0.78.
    let a = (-dt / tau).exp();
    let b = (s2 * (1.0 - a * a)).sqrt();
    let e_sd = (2.0 * s2).sqrt();
    let mut ou = [0.0f64; 3].map(|_| s2.sqrt() * gauss());
    let mut e_prev = [0.0f64; 3].map(|_| e_sd * gauss());
    let mut r = [0.0f64; 3];
    let mut csv = String::from("t,x,y,z,vx,vy,vz\n");
    for k in 0..n {
        let mut v = [0.0; 3];
        for c in 0..3 {
            let e = e_sd * gauss();
            v[c] = ou[c] + e - e_prev[c];
            e_prev[c] = e;
        }
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            k as f64 * dt,
            r[0],
            r[1],
            r[2],
            v[0],
            v[1],
            v[2]
        ));
        for c in 0..3 {
            r[c] += dt * v[c];
            ou[c] = a * ou[c] + b * gauss();
        }
    }
    let table = d.join("anticorrelated.csv");
    std::fs::write(&table, csv).unwrap();
    let out = d.join("analysis");
    let (code, _, stderr) = marble(&[
        "analyze",
        table.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    for stem in ["vacf", "msd", "windows"] {
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        let attr = |name: &str| -> u32 {
            let head = &svg[..svg.find('>').unwrap()];
            let at = head.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
            head[at..].split('"').next().unwrap().parse().unwrap()
        };
        let (w, h) = (attr("width"), attr("height"));
        let png = std::fs::read(out.join(format!("{stem}.png"))).unwrap();
        assert_eq!(
            &png[..8],
            b"\x89PNG\r\n\x1a\n",
            "{stem}.png: no PNG signature"
        );
        assert_eq!(&png[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
        assert_eq!(
            (be(&png[16..20]), be(&png[20..24])),
            (2 * w, 2 * h),
            "{stem}.png: pixel size"
        );
        assert!(png.len() > 20_000, "{stem}.png: {} bytes", png.len());
        if !cfg!(feature = "pdf") {
            continue;
        }
        let pdf = std::fs::read(out.join(format!("{stem}.pdf"))).unwrap();
        assert!(pdf.starts_with(b"%PDF-"), "{stem}.pdf: no PDF header");
        assert!(pdf.len() > 10_000, "{stem}.pdf: {} bytes", pdf.len());
        let text = String::from_utf8_lossy(&pdf);
        assert!(
            text.contains("/FontFile2") && text.trim_end().ends_with("%%EOF"),
            "{stem}.pdf: no embedded font or truncated"
        );
    }
    let vacf = std::fs::read_to_string(out.join("vacf.svg")).unwrap();
    assert!(
        vacf.contains("open: |C_v| where C_v &lt; 0"),
        "the negative C_v is not shown as |C_v|"
    );
    let _ = std::fs::remove_dir_all(&d);
}
