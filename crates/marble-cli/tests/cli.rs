//! The `marble` binary end to end: documented failures give one line and a non-zero exit code;
//! a small run writes the documented run directory (README, "Run directory").
#![allow(clippy::needless_range_loop)]

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{gaussian, marble, tmp};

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
    // A paper study with its viscosity and no run finished yet.
    let study = d.join("paper");
    std::fs::create_dir_all(study.join("viscosity")).unwrap();
    std::fs::copy(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../docs/viscosity-shardlow-0.03/viscosity.json"),
        study.join("viscosity/viscosity.json"),
    )
    .unwrap();
    let st = study.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", bs], "bad.toml: scene key `solvent.density` = 0: must be a finite number > 0 (in σ⁻³)"),
        (vec!["simulate", us], "unknown.toml: unknown scene key `colloid.mas`"),
        (vec!["simulate", ss], "syntax.toml: not valid TOML"),
        (vec!["simulate", "/nonexistent/scene.toml"], "/nonexistent/scene.toml: cannot read scene file"),
        (vec!["simulate", "--set", "run.dt=-0.01"], "scene key `run.dt` = -0.01: must be a finite number > 0 (in τ)"),
        (vec!["simulate", "--set", "run.steps=2.5"], "scene key `run.steps` = 2.5: must be a whole number ≥ 0"),
        (vec!["simulate", "--set", "solvent.cutoff=11"], "scene keys `box.length` = 20 and `solvent.cutoff` = 11: the cell list needs three cells per side, box.length ≥ 3 solvent.cutoff = 33"),
        (vec!["simulate", "--set", "colloid.mass=-1"], "scene key `colloid.mass` = -1: must be a finite number > 0 (in m)"),
        (vec!["simulate", "--set", "colloid.gamma=-2"], "scene key `colloid.gamma` = -2: must be a finite number ≥ 0"),
        (vec!["simulate", "--set", "colloid.radius=2.0"], "scene key `colloid.radius` = 2: must be larger than colloid.lj.offset = 2"),
        (vec!["simulate", "--set", "box.length=9.0"], "scene keys `box.length` = 9 and `colloid.radius` = 3: the colloid's reach 4 σ plus the solvent cutoff 1 σ must stay below box.length/2 or the colloid touches its periodic image; make box.length larger than 10"),
        (vec!["simulate", "--set", "nonsense"], "--set `nonsense`: expected KEY=VALUE"),
        (vec!["simulate", "--set", "colloid.coupling=weird"], "scene key `colloid.coupling` = \"weird\": must be one of"),
        (vec!["simulate", "--threads", "0"], "--threads 0: must be a whole number ≥ 1"),
        (vec!["simulate", "--threads", "two"], "invalid value 'two' for '--threads <THREADS>'"),
        (vec!["simulate", "--bogus"], "unexpected argument '--bogus' found"),
        (vec!["frobnicate"], "unrecognized subcommand 'frobnicate'"),
        (vec!["bench", "--steps", "0"], "--steps 0: must be a whole number ≥ 1"),
        (vec!["bench", "--vs-lammps", "--steps", "0"], "--steps 0: must be a whole number ≥ 1"),
        (vec!["bench", "--load", "-1"], "--load -1: must be a whole number of busy threads from 0 to 256"),
        (vec!["bench", "--accuracy", "--load", "2"], "--load with --accuracy: the accuracy study measures cost on a quiet machine"),
        (vec!["simulate", "--resume", "/nonexistent", "--set", "colloid.gamma=1"], "--resume with --set colloid.gamma: only run.steps and output.checkpoint_every may change"),
        (vec!["simulate", "--resume", "/nonexistent", "--set", "run.steps=10"], "/nonexistent/scene.toml: cannot read"),
        (vec!["bench", "--vs-lammps", "--lammps-dir", "/nonexistent"], "--vs-lammps: /nonexistent/bench.sh not found"),
        (vec!["bench", "--accuracy", "--tau-diffusion", "10"], "--tau-diffusion 10: must be at least 100 τ"),
        (vec!["validate", "--suspensions", "--checks", "nope"], "--checks nope: not a check of data/acceptance-suspensions.toml; allowed: lattice_periodicity, lattice_periodicity_tethered, pair_mobility_reduced, hindered_settling, pair_mobility, dilute_viscosity"),
        (vec!["validate", "--suspensions", "--jobs", "0"], "--jobs 0: must be a whole number ≥ 1"),
        (vec!["bench", "--accuracy", "--tau-temperature=-1"], "--tau-temperature -1: must be a finite number > 0"),
        (vec!["simulate", "--set", "run.integrator=leapfrog"], "scene key `run.integrator` = \"leapfrog\": must be one of"),
        (vec!["validate", "--seeds", "1"], "--seeds 1: must be at least 2"),
        (vec!["reproduce", "--profile", "paper", "--out", st, "--report-only"], "paper has no finished point of the study yet (run `marble reproduce --profile paper --out"),
        (vec!["validate", "--tau", "0"], "--tau 0: must be a finite number > 0"),
        (vec!["validate", "--eta", "-1"], "--eta -1: must be a finite number > 0"),
        (vec!["validate", "--integrator", "leapfrog"], "--integrator \"leapfrog\": must be one of \"velocity-verlet\", \"shardlow\""),
        (vec!["validate", "--forces=-1"], "--forces -1: must be a finite number > 0"),
        (vec!["validate", "--dt", "0"], "--dt 0: must be a finite number > 0"),
        (vec!["analyze", "/nonexistent/run"], "/nonexistent/run: no such file or directory"),
        (vec!["analyze", "/nonexistent/d.csv"], "/nonexistent/d.csv: no such file or directory"),
        (vec!["analyze", "/nonexistent/d.csv", "--eta", "-1"], "--eta -1: must be a finite number > 0"),
        (vec!["export", "/nonexistent/run", "--format", "gsd"], "/nonexistent/run: no such file or directory"),
        (vec!["simulate", "--set", "box.length=2.5", "--set", "colloid.enabled=false"], "scene keys `box.length` = 2.5 and `solvent.cutoff` = 1"),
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
    assert!(stdout.contains("(lab frame, M⟨V²⟩/3)"), "{stdout}");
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

/// A sweep of a run with several colloids is analysed colloid by colloid, with their centre
/// of mass's drift (`collective_drag`) and the same from its fluctuations
/// (`collective_green_kubo`, `collective_msd`), as `marble analyze` reads such a run; and
/// `marble validate --suspensions --report-only` with no runs finished lists every part as
/// pending, writes only its report files and exits 3 (nothing judged).
#[test]
fn sweep_of_a_lattice_reports_the_collective_drift_and_suspensions_report_pending() {
    let d = tmp("sweep-lattice");
    let out = d.join("sweep");
    let (code, _, stderr) = marble(&[
        "sweep",
        "--quiet",
        "--set",
        "box.length=14.0",
        "--set",
        "colloid.lattice=2",
        "--set",
        "colloid.external_force=[3.0,0.0,0.0]",
        "--set",
        "run.equilibration=0",
        "--set",
        "run.steps=400",
        "--grid",
        "run.seed=1,2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis/analysis.json")).unwrap())
            .unwrap();
    let g = &a["groups"][0];
    assert_eq!(g["inputs"].as_array().unwrap().len(), 16, "{g}");
    assert!(g["collective_drag"]["value"].as_f64().unwrap().is_finite());
    for k in ["collective_green_kubo", "collective_msd"] {
        assert!(g[k]["value"].as_f64().unwrap().is_finite(), "{k}: {g}");
    }
    let v = d.join("validate");
    let (code, stdout, stderr) = marble(&[
        "validate",
        "--suspensions",
        "--report-only",
        "--out",
        v.to_str().unwrap(),
    ]);
    assert_eq!(code, 3, "nothing judged is not a pass: {stderr}");
    assert!(
        stdout.contains("pending lattice_periodicity: part lattice has 0 of 4 runs finished"),
        "{stdout}"
    );
    assert!(
        stdout.contains("pending dilute_viscosity: part gamma=20 has 0 of 13 runs finished"),
        "{stdout}"
    );
    assert!(v.join("SUSPENSIONS.md").exists() && v.join("suspensions.json").exists());
    // --report-only runs nothing and plans nothing.
    assert!(!v.join("hindered_settling").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A finished γ of dilute_viscosity is judged from its runs' `viscosity.json`: thirteen runs at
/// γ = 20 whose η_eff is exactly η(k)(1 + (5/2)φ + 6φ²) (the solvent's η(k) of the criterion)
/// give [η] = 2.5 and a PASS against Einstein's 5/2, written to both report files, while the
/// other γ stay pending; the same files with the slope of a perfect-slip sphere (1) FAIL and
/// exit 1.
#[test]
fn a_finished_dilute_viscosity_is_judged_from_its_runs() {
    let d = tmp("dilute");
    let template: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../docs/viscosity-elongated/combined-8x8.json"),
        )
        .unwrap(),
    )
    .unwrap();
    // (φ label, a, seeds, seed 1 also at 0.04)
    let lattices = [
        ("0.025", 16.540, 2, false),
        ("0.05", 13.128, 4, true),
        ("0.1", 10.420, 7, true),
    ];
    let write = |slope: f64| {
        for (label, a, seeds, lr) in lattices {
            let phi = 4.0 / 3.0 * std::f64::consts::PI * 27.0 / f64::powi(a, 3);
            let k = 2.0 * std::f64::consts::PI / (4.0 * a);
            let eta = 1.2558 * (1.0 - 0.1207 * k * k) * (1.0 + slope * phi + 6.0 * phi * phi);
            for seed in 1..=seeds {
                let rates: Vec<f64> = if seed == 1 && lr {
                    vec![0.02, 0.04]
                } else {
                    vec![0.02]
                };
                let amps: Vec<serde_json::Value> = rates
                    .iter()
                    .map(|s| {
                        serde_json::json!({"shear_rate": s, "amplitude": 0.001,
                            "u0": {"value": s / k, "stderr": 0.001},
                            "eta": {"value": eta, "stderr": 0.005 * eta},
                            "thermal_stderr": 0.01 * eta, "block_to_thermal": 0.5,
                            "blocks": 3, "transient_steps": 1, "steps": 1})
                    })
                    .collect();
                let mut v = template.clone();
                v["scene"]["colloids"] = 4.into();
                v["wavelengths"] = serde_json::json!([{"k": k, "length": 4.0 * a,
                    "transverse": [a, a], "mode": 1, "tau_k": 100.0,
                    "eta": {"value": eta, "stderr": 0.01 * eta},
                    "linear_response_z": null, "amplitudes": amps}]);
                let dir = d.join(format!(
                    "v/dilute_viscosity/gamma=20/phi={label}/seed={seed}"
                ));
                std::fs::create_dir_all(&dir).unwrap();
                std::fs::write(dir.join("viscosity.json"), v.to_string()).unwrap();
            }
        }
    };
    write(2.5);
    let v = d.join("v");
    let args = [
        "validate",
        "--suspensions",
        "--report-only",
        "--out",
        v.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = marble(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("PASS dilute_viscosity(γ=20): [η] = 2.50 ± 0.")
            && stdout.contains("0.00 σ, tolerance 2 σ)"),
        "{stdout}"
    );
    assert!(stdout.contains("pending dilute_viscosity: part gamma=0 has 0 of 13 runs finished"));
    let md = std::fs::read_to_string(v.join("SUSPENSIONS.md")).unwrap();
    assert!(
        md.contains("## Dilute viscosity") && md.contains("Einstein"),
        "{md}"
    );
    assert!(md.contains("φ = 0.100: 1.00"), "{md}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(v.join("suspensions.json")).unwrap())
            .unwrap();
    assert_eq!(j["viscosity"][0]["gamma"], 20.0);
    write(1.0);
    let (code, stdout, _) = marble(&args);
    assert_eq!(code, 1, "{stdout}");
    assert!(
        stdout.contains("FAIL dilute_viscosity(γ=20): [η] = 1.0"),
        "{stdout}"
    );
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

/// Without `--threads` the pool has as many threads as the CPUs the process may use: under
/// `taskset -c 0` (util-linux) one, whatever the machine has.
#[test]
fn the_default_thread_count_follows_the_cpu_affinity_mask() {
    let out = Command::new("taskset")
        .args(["-c", "0", env!("CARGO_BIN_EXE_marble"), "bench"])
        .args(["--set", "colloid.enabled=false", "--set", "box.length=8"])
        .args(["--steps", "2", "--warmup", "1", "--json"])
        .output()
        .expect("taskset (util-linux) runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(stdout.lines().next().unwrap()).unwrap();
    assert_eq!(j["threads"].as_u64(), Some(1), "{stdout}");
}

/// `marble scene | head -0`: a reader that has gone before marble prints ends marble quietly
/// with the shell's SIGPIPE status 141, not with an internal-error line.
#[test]
fn a_closed_pipe_on_stdout_ends_quietly() {
    // The reading end is closed before marble starts, so its first write meets a closed pipe
    // whatever the timing (closing it after the spawn raced with marble's write).
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = Command::new(env!("CARGO_BIN_EXE_marble"))
        .arg("scene")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{stderr}");
    assert!(stderr.is_empty(), "{stderr}");
}

/// SIGTERM while two dilute-viscosity runs measure side by side (`--jobs 2`): both stop, one
/// line says so, the exit code is 143, and neither leaves a viscosity.json (a run is written
/// only when it has finished; the same command continues both from their checkpoints).
#[test]
fn sigterm_stops_the_dilute_viscosity_runs_in_progress_without_a_file() {
    use std::io::{BufRead, Read};
    let d = tmp("dilute-sigterm");
    let mut child = Reap(
        Command::new(env!("CARGO_BIN_EXE_marble"))
            .args([
                "validate",
                "--suspensions",
                "--checks",
                "dilute_viscosity",
                "--jobs",
                "2",
            ])
            .arg("--out")
            .arg(&d)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let stdout = child.0.stdout.take().unwrap();
    let mut stderr = child.0.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    let err_text = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    // Both runs have started (each checks for a stop at every progress report, every 100
    // steps, so the signal stops both wherever they are).
    let mut started = 0;
    while started < 2 {
        let line = rx
            .recv_timeout(std::time::Duration::from_secs(120))
            .expect("both runs start");
        if line.contains("dilute_viscosity: run ") {
            started += 1;
        }
    }
    sigterm(child.0.id());
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed().as_secs() < 300, "the runs did not stop");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let err = err_text.join().unwrap();
    assert_eq!(status.code(), Some(143), "{err}");
    assert_eq!(err.matches("interrupted").count(), 1, "{err}");
    assert!(
        err.contains("interrupted; the runs in progress were not finished"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let written: Vec<_> = walk(&d)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n == "viscosity.json"))
        .collect();
    assert!(written.is_empty(), "{written:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble viscosity` stopped by SIGTERM part-way keeps its runs' checkpoints under
/// OUT/restart and no viscosity.json, says how to continue, and the same command then
/// finishes with the viscosity.json of an uninterrupted measurement, byte for byte, and
/// removes the checkpoints.
#[test]
fn a_stopped_viscosity_measurement_continues_from_its_checkpoints() {
    let d = tmp("visc-restart");
    let args = |out: &std::path::Path| -> Vec<String> {
        [
            "viscosity",
            "--quiet",
            "--threads",
            "1",
            "--waves",
            "6:1",
            "--gk-steps",
            "0",
            "--set",
            "run.steps=20000",
            "--set",
            "run.equilibration=100",
            "--set",
            "output.checkpoint_every=200",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
    };
    // Measures into `out` to the end; its viscosity.json.
    let measure = |out: &std::path::Path| {
        let a = args(out);
        let (code, _, stderr) = marble(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(code, 0, "{stderr}");
        std::fs::read(out.join("viscosity.json")).unwrap()
    };
    let whole = measure(&d.join("whole"));
    let part = d.join("part");
    let mut child = Reap(
        Command::new(env!("CARGO_BIN_EXE_marble"))
            .args(args(&part))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Stopped once the checkpoints hold production samples.
    let series = part.join("restart/shear-1/series.f64");
    let t0 = std::time::Instant::now();
    while std::fs::metadata(&series).map_or(0, |m| m.len()) == 0 {
        assert!(
            t0.elapsed().as_secs() < 120,
            "no production checkpoint written"
        );
        assert!(matches!(child.0.try_wait(), Ok(None)), "marble ended");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    sigterm(child.0.id());
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.0.stderr.take().unwrap(), &mut err).unwrap();
    let status = child.0.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(
        err.contains("was not written; the same command continues the runs from their checkpoints"),
        "{err}"
    );
    assert!(!part.join("viscosity.json").exists());
    // A copy whose first kept sample is changed: its result differs, so the continued run
    // does use the samples kept before the stop.
    let changed = d.join("changed");
    std::fs::create_dir_all(changed.join("restart/shear-1")).unwrap();
    for e in std::fs::read_dir(part.join("restart/shear-1")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(
            e.path(),
            changed.join("restart/shear-1").join(e.file_name()),
        )
        .unwrap();
    }
    let kept = changed.join("restart/shear-1/series.f64");
    let mut bytes = std::fs::read(&kept).unwrap();
    bytes[..8].copy_from_slice(&1.0e3f64.to_le_bytes());
    std::fs::write(&kept, bytes).unwrap();
    assert_eq!(measure(&part), whole);
    assert_ne!(measure(&changed), whole);
    assert!(!part.join("restart").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A child marble, killed if a test fails before it has ended, so that no run is left behind.
struct Reap(std::process::Child);

impl Drop for Reap {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// One process per run directory: while a run is being written, a second `simulate --resume`
/// of it and a `simulate --force` into it are refused with one line naming the lock (exit 2)
/// and leave its files alone; once it has stopped (SIGTERM), `--force` replaces it.
#[test]
fn a_run_being_written_is_refused_to_a_second_process() {
    let d = tmp("lock");
    let run = d.join("run");
    let r = run.to_str().unwrap();
    let child = Reap(
        Command::new(env!("CARGO_BIN_EXE_marble"))
            .args(["simulate", "--quiet", "--threads", "1", "--out", r])
            .args(["--set", "box.length=11", "--set", "run.equilibration=0"])
            .args(["--set", "run.steps=10000000", "--set", "output.every=10"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let frames = run.join("frames.mtrj");
    for _ in 0..600 {
        if std::fs::metadata(&frames).is_ok_and(|m| m.len() > 0) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(frames.exists(), "the first run did not start");
    for args in [
        vec!["simulate", "--quiet", "--resume", r],
        vec![
            "simulate",
            "--quiet",
            "--force",
            "--out",
            r,
            "--set",
            "box.length=11",
        ],
    ] {
        let (code, _, stderr) = marble(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains("another marble process is running this run")
                && stderr.contains(".lock"),
            "{stderr}"
        );
        assert!(
            frames.exists() && run.join("scene.toml").exists(),
            "{args:?}"
        );
    }
    sigterm(child.0.id());
    let mut child = child;
    let _ = child.0.wait();
    let (code, _, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--force",
        "--out",
        r,
        "--set",
        "box.length=11",
        "--set",
        "run.steps=100",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Sends SIGTERM to process `pid`.
fn sigterm(pid: u32) {
    let status = Command::new("kill")
        .arg("-TERM")
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(status.success());
}

/// Every file under `d`.
fn walk(d: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(d).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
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
    sigterm(child.id());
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
                format!("5 {} solventcolloid 400 6.0 1", n_beads + 1)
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
    let colloid: Vec<&str> = lines[n_beads + 2].split(' ').collect();
    assert_eq!(
        (colloid[0], colloid[7]),
        ("colloid", "3"),
        "species and radius"
    );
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
        stderr.starts_with("marble: step ")
            && stderr.contains("reduce run.dt (now 0.06 τ), e.g. to 0.03")
            && !stderr.contains("0.0000"),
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
    // Candidates and pairs per bead of the half stencil at ρ = 3: 13.5 ρ r_c³ = 40.5 and
    // (2π/3) ρ r_c³ = 6.28 (the pairs to within their thermal scatter).
    for r in &rows {
        let cols: Vec<&str> = r.split('|').map(str::trim).collect();
        let (cand, pairs): (f64, f64) = (cols[7].parse().unwrap(), cols[8].parse().unwrap());
        assert!((cand - 40.5).abs() < 0.5, "{r}");
        assert!((pairs - 2.0 * std::f64::consts::PI).abs() < 0.1, "{r}");
    }
    let last: f64 = stdout.lines().last().unwrap().parse().unwrap();
    assert!(last > 0.0);
}

/// `marble bench --load 2` measures beside two busy threads and still ends with a bare number,
/// saying how many steps ran on one thread.
#[test]
fn bench_under_load_reports_the_steps_run_alone() {
    let (code, stdout, stderr) = marble(&[
        "bench",
        "--load",
        "2",
        "--threads",
        "2",
        "--steps",
        "40",
        "--warmup",
        "5",
        "--set",
        "box.length=10.0",
        "--set",
        "colloid.enabled=false",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("2 busy threads"), "{stderr}");
    assert!(stdout.contains("ran on one thread"), "{stdout}");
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
    let state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut gauss = gaussian(state);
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

/// Nothing overwrites a user's run unasked: `simulate` into a directory holding a run refuses
/// in one line (exit 2) naming --resume and --force and leaves the run as it was; --force
/// empties it first (exports included); a directory of other files is never emptied; analyze
/// and export refuse to write over files that are not theirs.
#[test]
fn nothing_is_overwritten_unasked() {
    let d = tmp("overwrite");
    let run = d.join("run");
    let r = run.to_str().unwrap();
    let scene = [
        "--quiet",
        "--set",
        "box.length=11",
        "--set",
        "run.steps=100",
        "--set",
        "run.equilibration=0",
        "--set",
        "output.snapshot_every=50",
    ];
    let simulate = |extra: &[&str], out: &str| {
        let mut a = vec!["simulate"];
        a.extend_from_slice(&scene);
        a.extend_from_slice(&["--out", out]);
        a.extend_from_slice(extra);
        marble(&a)
    };
    let (code, _, stderr) = simulate(&[], r);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = marble(&["export", r, "--format", "gsd"]);
    assert_eq!(code, 0, "{stderr}");
    let frames = std::fs::read(run.join("frames.mtrj")).unwrap();
    let seed2 = ["--set", "run.seed=99"];
    let (code, stdout, stderr) = simulate(&seed2, r);
    assert_eq!(code, 2, "{stderr}");
    assert!(stdout.is_empty(), "{stdout}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("already holds a run")
            && stderr.contains(&format!("--resume {r}"))
            && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(run.join("frames.mtrj")).unwrap(), frames);
    assert!(run.join("trajectory.gsd").exists());
    // --force replaces the run, its export included.
    let (code, _, stderr) = simulate(&["--force", "--set", "run.seed=99"], r);
    assert_eq!(code, 0, "{stderr}");
    assert_ne!(std::fs::read(run.join("frames.mtrj")).unwrap(), frames);
    assert!(!run.join("trajectory.gsd").exists(), "stale export left");
    // A directory that is not a run is never emptied, --force or not.
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let o = other.to_str().unwrap();
    let (code, _, stderr) = simulate(&["--force"], o);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("not a marble run (e.g. notes.txt)"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(other.join("notes.txt")).unwrap(),
        "mine"
    );
    // analyze --out onto a directory of other files: refused, then allowed with --force.
    let (code, _, stderr) = marble(&["analyze", r, "--out", o]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("not a marble analysis"), "{stderr}");
    assert!(!other.join("analysis.json").exists());
    // export --out onto the run's own files: refused even with --force.
    for own in ["scene.toml", "frames.mtrj", "summary.json"] {
        let p = run.join(own);
        let before = std::fs::read(&p).unwrap();
        let (code, _, stderr) = marble(&[
            "export",
            r,
            "--format",
            "csv",
            "--out",
            p.to_str().unwrap(),
            "--force",
        ]);
        assert_eq!(code, 2, "{own}: {stderr}");
        assert!(stderr.contains("is a run's own file"), "{stderr}");
        assert_eq!(std::fs::read(&p).unwrap(), before, "{own} changed");
    }
    // export --out onto a foreign file: refused; with --force replaced; onto its own earlier
    // export: replaced without asking.
    let notes = other.join("notes.txt");
    let n = notes.to_str().unwrap();
    let (code, _, stderr) = marble(&["export", r, "--format", "gsd", "--out", n]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("is not a gsd export"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "mine");
    let (code, _, stderr) = marble(&["export", r, "--format", "gsd", "--out", n, "--force"]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = marble(&["export", r, "--format", "gsd", "--out", n]);
    assert_eq!(code, 0, "again onto its own export: {stderr}");
    for format in ["csv", "parquet"] {
        for _ in 0..2 {
            let (code, _, stderr) = marble(&["export", r, "--format", format]);
            assert_eq!(code, 0, "{format} (again onto its own export): {stderr}");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// With stderr not a terminal (as here: a pipe), a run prints a plain progress line every 5 %
/// (count, rate, ETA), and the closing hint is computed from the run: ten times its production
/// steps and the time that takes at its speed.
#[test]
fn batch_progress_lines_and_the_closing_hint() {
    let d = tmp("batch");
    let run = d.join("run");
    let (code, _, stderr) = marble(&[
        "simulate",
        "--set",
        "box.length=8",
        "--set",
        "colloid.enabled=false",
        "--set",
        "run.steps=1000",
        "--set",
        "run.equilibration=0",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let percents: Vec<u64> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("marble: "))
        .filter(|l| l.contains("/1000 steps (") && l.contains("steps/s, ETA "))
        .map(|l| {
            let p = l.split('(').nth(1).unwrap().split(' ').next().unwrap();
            p.parse().unwrap()
        })
        .collect();
    assert_eq!(
        percents,
        (1..=20).map(|k| 5 * k).collect::<Vec<u64>>(),
        "{stderr}"
    );
    let hint = stderr
        .lines()
        .find(|l| l.contains("for a longer run"))
        .unwrap_or_else(|| panic!("no hint: {stderr}"));
    assert!(
        hint.contains("--set run.steps=10000 (now 1000; about "),
        "{hint}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble --version` names the package version and the git revision of the build;
/// `marble completions SHELL` prints a completion script that knows the commands.
#[test]
fn version_and_shell_completions() {
    let (code, stdout, _) = marble(&["--version"]);
    assert_eq!(code, 0);
    assert!(
        stdout.starts_with(&format!("marble {} (git ", env!("CARGO_PKG_VERSION"))),
        "{stdout}"
    );
    for shell in ["bash", "zsh", "fish"] {
        let (code, stdout, stderr) = marble(&["completions", shell]);
        assert_eq!(code, 0, "{shell}: {stderr}");
        for cmd in ["simulate", "analyze", "export", "sweep"] {
            assert!(stdout.contains(cmd), "{shell} script lacks {cmd}");
        }
    }
    let (code, _, stderr) = marble(&["completions", "tcsh"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("[possible values: bash"), "{stderr}");
}

/// A sweep is a plan plus runs: `plan.json` and every run's scene.toml are written; each run
/// is `simulate --resume DIR` ("start or continue": starts a run that has none, does nothing
/// for a finished one, and its frames equal the local runner's); `--status` counts done /
/// not started; `--backend slurm` puts only the unfinished runs in the job array; the row
/// workflow's analysis (`--plan --if-finished`) waits for every run. (The real
/// Slurm and row runs are tests/cluster/slurm.sh and row.sh.)
#[test]
fn a_sweep_is_a_plan_of_start_or_continue_runs() {
    let d = tmp("plan");
    let study = d.join("study");
    let s = study.to_str().unwrap();
    let grid = [
        "--grid",
        "run.seed=1,2",
        "--set",
        "box.length=11",
        "--set",
        "run.steps=200",
        "--set",
        "run.equilibration=0",
        "--set",
        "output.every=10",
    ];
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep"];
        a.extend_from_slice(&grid);
        a.extend_from_slice(&["--out", s, "--quiet"]);
        a.extend_from_slice(extra);
        marble(&a)
    };
    let (code, stdout, stderr) = sweep(&["--backend", "slurm", "--cpus-per-task", "1"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("plan of 2 runs") && stdout.contains("(2 not finished)"),
        "{stdout}"
    );
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(study.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["runs"].as_array().unwrap().len(), 2);
    let one = study.join("runs").join("run.seed=1");
    assert!(one.join("scene.toml").exists() && !one.join("frames.mtrj").exists());
    let array = std::fs::read_to_string(study.join("slurm/array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --requeue") && array.contains("simulate --resume \"$dir\""));
    let submit = std::fs::read_to_string(study.join("submit.sh")).unwrap();
    assert!(submit.contains("--array=0-1") && submit.contains("--dependency=afterok:"));
    // Start or continue: the run of the plan starts from its scene.toml, then is left alone.
    let (code, _, stderr) = marble(&["simulate", "--quiet", "--resume", one.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let frames = std::fs::read(one.join("frames.mtrj")).unwrap();
    let (code, stdout, _) = marble(&["simulate", "--quiet", "--resume", one.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("finished (200 production steps); nothing to do"),
        "{stdout}"
    );
    assert_eq!(std::fs::read(one.join("frames.mtrj")).unwrap(), frames);
    let (code, stdout, _) = marble(&["sweep", "--status", s]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("1 done, 0 running or partial, 1 not started, 0 failed"),
        "{stdout}"
    );
    // Written again, the array holds only the unfinished run.
    let (code, stdout, stderr) = sweep(&["--backend", "slurm", "--cpus-per-task", "1"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("(1 not finished)"), "{stdout}");
    let runs = std::fs::read_to_string(study.join("slurm/runs.txt")).unwrap();
    assert_eq!(runs.lines().count(), 1);
    assert!(runs.contains("run.seed=2"), "{runs}");
    // The row workflow's analysis waits, and runs nothing, while a run is not finished.
    let two = study.join("runs").join("run.seed=2");
    let (code, _, stderr) = marble(&["sweep", "--plan", s, "--if-finished", "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("waits for 1 of 2 runs that have not finished (run.seed=2)"),
        "{stderr}"
    );
    assert!(!two.join("frames.mtrj").exists() && !study.join("analysis").exists());
    assert!(!one.join("analyzed").exists());
    // The local runner finishes the plan; its frames for seed 1 are those of the lone run.
    let (code, _, stderr) = marble(&["sweep", "--plan", s, "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = marble(&["sweep", "--plan", s, "--if-finished", "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(one.join("analyzed").exists() && two.join("analyzed").exists());
    assert!(study.join("analysis").join("analysis.json").exists());
    // Row's next job for directories already analysed finds nothing to do.
    let (code, stdout, stderr) = marble(&[
        "sweep",
        "--plan",
        s,
        "--if-finished",
        "--quiet",
        "--runs",
        "run.seed=2",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("already made of every run"), "{stdout}");
    assert_eq!(std::fs::read(one.join("frames.mtrj")).unwrap(), frames);
    let local = d.join("local");
    let mut a = vec!["sweep"];
    a.extend_from_slice(&grid);
    a.extend_from_slice(&["--out", local.to_str().unwrap(), "--quiet"]);
    let (code, _, stderr) = marble(&a);
    assert_eq!(code, 0, "{stderr}");
    for run in ["run.seed=1", "run.seed=2"] {
        assert!(
            std::fs::read(local.join("runs").join(run).join("frames.mtrj")).unwrap()
                == std::fs::read(study.join("runs").join(run).join("frames.mtrj")).unwrap(),
            "{run}: frames differ from the local runner's"
        );
    }
    let (code, stdout, _) = marble(&["sweep", "--status", s]);
    assert_eq!(code, 0);
    assert!(stdout.contains("2 done"), "{stdout}");
    let (code, _, stderr) = marble(&["sweep", "--status", d.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stderr.contains("plan.json: cannot read"), "{stderr}");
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
    let state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut gauss = gaussian(state);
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
    // Each figure in the wide layout (PNG 2 px per SVG px) and the column one (324 px, 3.375
    // in; PNG at 300 dpi).
    let figures = ["vacf", "msd", "windows"]
        .into_iter()
        .flat_map(|s| [(s.to_string(), 2.0), (format!("{s}-column"), 300.0 / 96.0)]);
    for (stem, scale) in figures {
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
        let px = |n: u32| (n as f64 * scale).round() as u32;
        assert_eq!(
            (be(&png[16..20]), be(&png[20..24])),
            (px(w), px(h)),
            "{stem}.png: pixel size"
        );
        if stem.ends_with("-column") {
            assert_eq!(w, 324, "{stem}.svg: width");
        }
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
        // The page is the SVG's size at 96 px per inch: 0.75 pt per px (a column figure
        // 243 pt, 3.375 in).
        let media = format!("/MediaBox [0 0 {} ", 0.75 * w as f64);
        assert!(text.contains(&media), "{stem}.pdf: no {media}");
    }
    let vacf = std::fs::read_to_string(out.join("vacf.svg")).unwrap();
    assert!(
        vacf.contains("open: |C_v| where C_v &lt; 0"),
        "the negative C_v is not shown as |C_v|"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `marble reproduce --profile smoke` (the paper profile's pipeline in small): every point is
/// run and kept (`points/<point>/point.json` and its analysis), the merged report and the
/// figures across points are written and the acceptance is judged; a copy of the study
/// without its runs and without one point runs only that point and reports the same table;
/// a point record from another plan is refused with one line naming the file.
#[test]
fn a_study_run_point_by_point_continues_from_its_kept_points_alone() {
    let d = tmp("reproduce-points");
    let study = d.join("study");
    let s = study.to_str().unwrap();
    let (code, stdout, stderr) =
        marble(&["reproduce", "--profile", "smoke", "--out", s, "--quiet"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let points = [
        "gamma=0.0_L=11.0",
        "gamma=5.0_L=11.0",
        "gamma=20.0_L=11.0",
        "gamma=0.0_L=11.0_F=3.0",
        "gamma=5.0_L=12.0",
    ];
    for p in points {
        let pdir = study.join("points").join(p);
        assert!(pdir.join("point.json").is_file(), "{p}");
        assert!(pdir.join("analysis/analysis.json").is_file(), "{p}");
        assert!(pdir.join("analysis/vacf.svg").is_file(), "{p}");
    }
    for f in [
        "analysis/diffusion_vs_gamma.svg",
        "analysis/diffusion_vs_box.svg",
        "acceptance.json",
    ] {
        assert!(study.join(f).is_file(), "{f}");
    }
    let merged: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(study.join("analysis/analysis.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        merged["groups"].as_array().unwrap().len(),
        4,
        "the main study's four points"
    );
    let report = std::fs::read_to_string(study.join("REPORT.md")).unwrap();
    assert!(report.contains("5 of 5 points are finished"), "{report}");
    assert!(report.contains("## Acceptance"), "{report}");
    // Keep only what a report directory keeps: the viscosity, the points and the report.
    let copy = d.join("copy");
    std::fs::create_dir_all(copy.join("viscosity")).unwrap();
    std::fs::copy(
        study.join("viscosity/viscosity.json"),
        copy.join("viscosity/viscosity.json"),
    )
    .unwrap();
    // One point not kept: the copy runs it again (the same runs, bit for bit) and merges it
    // with the others, analysed under another directory.
    let rerun = "gamma=0.0_L=11.0";
    for p in points.iter().filter(|p| **p != rerun) {
        let (from, to) = (study.join("points").join(p), copy.join("points").join(p));
        std::fs::create_dir_all(to.join("analysis")).unwrap();
        std::fs::copy(from.join("point.json"), to.join("point.json")).unwrap();
        std::fs::copy(
            from.join("analysis/analysis.json"),
            to.join("analysis/analysis.json"),
        )
        .unwrap();
    }
    let c = copy.to_str().unwrap();
    let (code, stdout, stderr) =
        marble(&["reproduce", "--profile", "smoke", "--out", c, "--quiet"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let mut ran: Vec<String> = std::fs::read_dir(copy.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    ran.sort();
    assert_eq!(
        ran,
        [
            "run.seed=1__colloid.gamma=0.0",
            "run.seed=2__colloid.gamma=0.0"
        ],
        "only the point not kept was run"
    );
    assert!(!copy.join("force-3/runs").exists());
    let again = std::fs::read_to_string(copy.join("REPORT.md")).unwrap();
    // The main table's rows (the claims' tables below it start alike).
    let table = |r: &str| -> Vec<String> {
        r.lines()
            .take_while(|l| !l.starts_with("## Comparisons"))
            .filter(|l| {
                l.starts_with("| 0.0 |") || l.starts_with("| 5.0 |") || l.starts_with("| 20.0 |")
            })
            .map(String::from)
            .collect()
    };
    assert_eq!(table(&again), table(&report));
    assert_eq!(table(&report).len(), 4, "{report}");
    assert!(
        report.contains("## The paper's figures, claim by claim")
            && report.contains("| C_v, 2.5–5 τ |"),
        "{report}"
    );
    // --reanalyze: a kept point whose runs are here is analysed again (an analysis made
    // before marble measured the VACF tails gets them), one whose runs are not is left as
    // kept, and nothing runs.
    let one = copy
        .join("points")
        .join(rerun)
        .join("analysis/analysis.json");
    let mut old: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&one).unwrap()).unwrap();
    assert!(old["groups"][0]["vacf_tails"].is_array());
    old["groups"][0]
        .as_object_mut()
        .unwrap()
        .remove("vacf_tails");
    std::fs::write(&one, old.to_string()).unwrap();
    let frames = copy.join("runs/run.seed=1__colloid.gamma=0.0/frames.mtrj");
    let before = std::fs::read(&frames).unwrap();
    let (code, stdout, stderr) =
        marble(&["reproduce", "--profile", "smoke", "--out", c, "--reanalyze"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.contains(&format!("point {rerun}: analysed again from its 2 runs")),
        "{stdout}"
    );
    assert!(
        stdout.contains("point gamma=5.0_L=12.0: not all of its runs are in")
            && stdout.contains("left as it was kept"),
        "{stdout}"
    );
    let new: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&one).unwrap()).unwrap();
    assert!(new["groups"][0]["vacf_tails"]
        .as_array()
        .is_some_and(|w| !w.is_empty()));
    assert_eq!(
        std::fs::read(&frames).unwrap(),
        before,
        "--reanalyze ran a run"
    );
    assert_eq!(
        table(&std::fs::read_to_string(copy.join("REPORT.md")).unwrap()),
        table(&report)
    );
    let (code, _, stderr) = marble(&["reproduce", "--profile", "quick", "--out", c, "--reanalyze"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("--reanalyze: the quick profile"),
        "{stderr}"
    );
    // One point made by another plan: refused, naming its file.
    let record = copy.join("points/gamma=5.0_L=12.0/point.json");
    let text = std::fs::read_to_string(&record)
        .unwrap()
        .replace("run.steps=3000", "run.steps=2000");
    std::fs::write(&record, text).unwrap();
    let (code, _, stderr) = marble(&[
        "reproduce",
        "--profile",
        "smoke",
        "--out",
        c,
        "--report-only",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("point.json") && stderr.contains("another plan"),
        "{stderr}"
    );
    // A viscosity measured with another time step than the study's is refused, naming it.
    let vpath = copy.join("viscosity/viscosity.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&vpath).unwrap()).unwrap();
    v["scene"]["dt"] = serde_json::json!(0.01);
    std::fs::write(&vpath, v.to_string()).unwrap();
    let (code, _, stderr) = marble(&[
        "reproduce",
        "--profile",
        "smoke",
        "--out",
        c,
        "--report-only",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(
            "viscosity.json: measured with run.dt = 0.01, and this study runs run.dt = 0.03"
        ),
        "{stderr}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}
