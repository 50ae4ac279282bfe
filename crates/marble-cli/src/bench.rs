//! `marble bench` beyond one scene: the throughput matrix (L = 20 and 40, 1 and 2 threads,
//! solvent and colloid), side by side with LAMMPS, and run time against error (`--accuracy`).

use crate::{bad_input, progress_bar, Failure};
use marble_analysis::diffusion::{block_estimate, mean_and_stderr, msd_fit};
use marble_analysis::plot::{self, Curve, ErrorSeries};
use marble_analysis::table;
use marble_core::run;
use marble_core::scene::Scene;
use marble_core::sim::Simulation;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn pool(threads: usize) -> Result<rayon::ThreadPool, Failure> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure(1, format!("cannot start {threads} threads: {e}")))
}

fn with(scene: &Scene, sets: &[String]) -> Result<Scene, Failure> {
    scene
        .with_overrides(sets)
        .map_err(|e| bad_input(e.to_string()))
}

/// (seconds, particle-steps/s) of `steps` whole steps on `threads` threads.
fn throughput(
    scene: &Scene,
    threads: usize,
    warmup: u64,
    steps: u64,
) -> Result<(f64, f64), Failure> {
    pool(threads)?
        .install(|| run::bench(scene, warmup, steps))
        .map_err(|e| Failure(1, e.to_string()))
}

/// Thread counts of the matrix: 1 and 2, or 1 and `max` when given.
fn thread_list(max: Option<usize>) -> Vec<usize> {
    let m = max.unwrap_or(2).max(1);
    if m == 1 {
        vec![1]
    } else {
        vec![1, m]
    }
}

/// L = 20 and 40, solvent and colloid, 1 and 2 threads; `steps` at L = 20 (L = 40 runs an
/// eighth as many, the same work). Prints a table; the last line is the L = 20 solvent
/// throughput at the largest thread count.
pub fn matrix(
    base: &Scene,
    threads: Option<usize>,
    steps: u64,
    warmup: u64,
    json: bool,
) -> Result<ExitCode, Failure> {
    println!("| L (σ) | beads | colloid | threads | ms/step | particle-steps/s |");
    println!("|---|---|---|---|---|---|");
    let mut headline = 0.0;
    let threads = thread_list(threads);
    for l in [20.0, 40.0] {
        for colloid in [false, true] {
            let scene = with(
                base,
                &[
                    format!("box.length={l:?}"),
                    format!("colloid.enabled={colloid}"),
                ],
            )?;
            let n = if l > 30.0 { (steps / 8).max(10) } else { steps };
            for &t in &threads {
                let (secs, pss) = throughput(&scene, t, warmup.min(n), n)?;
                println!(
                    "| {l} | {} | {} | {t} | {:.3} | {pss:.3e} |",
                    scene.n_solvent(),
                    if colloid { "yes" } else { "no" },
                    1e3 * secs / n as f64
                );
                if json {
                    println!(
                        "{}",
                        serde_json::json!({"box_length": l, "n_solvent": scene.n_solvent(), "colloid": colloid,
                            "threads": t, "steps": n, "seconds": secs, "particle_steps_per_second": pss})
                    );
                }
                if l < 30.0 && !colloid {
                    headline = pss;
                }
            }
        }
    }
    println!("{headline:.6e}");
    Ok(ExitCode::SUCCESS)
}

/// The LAMMPS benchmark script: `--lammps-dir`, else $MARBLE_LAMMPS_BENCH, else
/// ../shared/bench/lammps relative to the working directory.
fn lammps_script(dir: Option<&Path>) -> Result<PathBuf, Failure> {
    let dir = dir
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os("MARBLE_LAMMPS_BENCH").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("../shared/bench/lammps"));
    let script = dir.join("bench.sh");
    if script.is_file() {
        Ok(script)
    } else {
        Err(bad_input(format!(
            "--vs-lammps: {} not found; pass --lammps-dir DIR (the directory of bench.sh) and install LAMMPS with DIR/install.sh",
            script.display()
        )))
    }
}

/// Particle-steps/s of one LAMMPS run (`bench.sh L THREADS auto 0.4 WARMUP STEPS`, its last line).
fn lammps_once(
    script: &Path,
    l: f64,
    threads: usize,
    warmup: u64,
    steps: u64,
) -> Result<f64, Failure> {
    let out = Command::new("bash")
        .arg(script)
        .arg(format!("{}", l.round() as i64))
        .arg(threads.to_string())
        .args(["auto", "0.4"])
        .arg(warmup.to_string())
        .arg(steps.to_string())
        .output()
        .map_err(|e| Failure(1, format!("{}: cannot run: {e}", script.display())))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or("").trim().to_string();
    match last.parse::<f64>() {
        Ok(v) if out.status.success() && v > 0.0 => Ok(v),
        _ => Err(Failure(
            1,
            format!(
                "{}: LAMMPS run failed (exit {:?}); last line {last:?}; stderr: {}; is LAMMPS installed (install.sh)?",
                script.display(),
                out.status.code(),
                String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
            ),
        )),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// marble and LAMMPS on the same fluid, interleaved (`reps` alternating runs each, medians),
/// for 1 and 2 threads. The scene's colloid is switched off (LAMMPS runs the pure solvent).
/// The last line is the ratio at the largest thread count.
pub fn vs_lammps(
    base: &Scene,
    threads: Option<usize>,
    steps: u64,
    warmup: u64,
    reps: usize,
    dir: Option<&Path>,
) -> Result<ExitCode, Failure> {
    let script = lammps_script(dir)?;
    let scene = with(base, &["colloid.enabled=false".to_string()])?;
    let paper = scene.density == 3.0
        && scene.solvent_gamma == 5.0
        && scene.cutoff == 1.0
        && scene.kt == 1.0
        && scene.dt == 0.01
        && scene.conservative == 0.0;
    if !paper {
        eprintln!("marble: warning: the scene's solvent differs from LAMMPS' in.bench (ρ = 3, γ = 5, r_c = 1, kT = 1, dt = 0.01, a = 0)");
    }
    println!(
        "L = {} σ, {} beads, dt = {}; {steps} timed steps after {warmup} warm-up, {reps} interleaved runs each, medians",
        scene.box_length,
        scene.n_solvent(),
        scene.dt
    );
    println!("| threads | marble particle-steps/s | LAMMPS particle-steps/s | ratio |");
    println!("|---|---|---|---|");
    let mut ratio = 0.0;
    for t in thread_list(threads) {
        let (mut m, mut lmp) = (Vec::new(), Vec::new());
        for _ in 0..reps.max(1) {
            lmp.push(lammps_once(&script, scene.box_length, t, warmup, steps)?);
            m.push(throughput(&scene, t, warmup, steps)?.1);
        }
        let (m, lmp) = (median(m), median(lmp));
        ratio = m / lmp;
        println!("| {t} | {m:.3e} | {lmp:.3e} | {ratio:.2} |");
    }
    println!("{ratio:.4}");
    Ok(ExitCode::SUCCESS)
}

/// Options of `marble bench --accuracy`.
pub struct AccuracyOptions {
    pub out: PathBuf,
    /// Duration of each temperature run (τ).
    pub tau_temperature: f64,
    /// Duration of each colloid diffusion run (τ).
    pub tau_diffusion: f64,
    pub threads: usize,
    pub quiet: bool,
}

const DTS: [f64; 5] = [0.005, 0.01, 0.02, 0.04, 0.05];
const INTEGRATORS: [&str; 2] = ["velocity-verlet", "shardlow"];
/// Box of the colloid diffusion runs (σ): the smallest the default colloid fits in.
const DIFFUSION_BOX: f64 = 11.0;
/// Colloid sampling interval (τ): a whole number of steps for every dt above.
const SAMPLE_TAU: f64 = 0.2;

struct Row {
    integrator: &'static str,
    dt: f64,
    temperature: (f64, f64),
    diffusion: Option<(f64, f64)>,
    note: String,
    seconds_per_tau: f64,
}

/// Mean and standard error of the kinetic temperature over `tau` after 10 τ (20 blocks).
fn temperature_run(scene: &Scene) -> Result<(f64, f64), String> {
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    let equil = (10.0 / scene.dt).round() as u64;
    for _ in 0..equil {
        sim.step(false).map_err(|e| e.to_string())?;
    }
    let mut t = Vec::with_capacity(scene.steps as usize);
    for _ in 0..scene.steps {
        sim.step(false).map_err(|e| e.to_string())?;
        t.push(sim.observables().temperature);
    }
    let b = t.len() / 20;
    let means: Vec<f64> = (0..20)
        .map(|k| t[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
        .collect();
    let e = mean_and_stderr(&means);
    Ok((e.value, e.stderr.unwrap_or(f64::NAN)))
}

/// The colloid's D from the MSD (fit window 5–20 τ) and its error from 5 blocks.
fn diffusion_run(scene: &Scene) -> Result<(f64, f64), String> {
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    let every = (SAMPLE_TAU / scene.dt).round() as u64;
    let equil = (20.0 / scene.dt).round() as u64;
    for _ in 0..equil {
        sim.step(false).map_err(|e| e.to_string())?;
    }
    let l = scene.box_length;
    let mut r: [Vec<f64>; 3] = Default::default();
    for k in 0..scene.steps {
        if k % every == 0 {
            let p = sim.colloid.as_ref().expect("colloid scene").unwrapped(l);
            for a in 0..3 {
                r[a].push(p[a]);
            }
        }
        sim.step(false).map_err(|e| e.to_string())?;
    }
    let fit = |x: [&[f64]; 3]| msd_fit(x, SAMPLE_TAU, 5.0, false, None).d;
    let d = fit([&r[0], &r[1], &r[2]]);
    let blocks = block_estimate([&r[0], &r[1], &r[2]], 5, fit);
    let e = mean_and_stderr(&blocks);
    Ok((d, e.stderr.unwrap_or(f64::NAN)))
}

/// Run time against error: for each dt and integrator, the solvent's kinetic-temperature error
/// (L = 10), the colloid's D (L = 11, default colloid) against the velocity-Verlet dt = 0.005
/// reference, and the wall time per τ of the L = 20 solvent. Writes OUT/accuracy.{csv,parquet,svg}
/// and prints a table; the last line is how many times less wall time per τ the cheapest
/// setting with |T − kT| < 1 % needs than velocity Verlet at dt = 0.01.
pub fn accuracy(base: &Scene, o: &AccuracyOptions) -> Result<ExitCode, Failure> {
    std::fs::create_dir_all(&o.out)
        .map_err(|e| Failure(1, format!("{}: cannot create: {e}", o.out.display())))?;
    let pool = pool(o.threads)?;
    let cases: Vec<(&'static str, f64)> = INTEGRATORS
        .iter()
        .flat_map(|&i| DTS.iter().map(move |&dt| (i, dt)))
        .collect();
    let total_steps: f64 = cases
        .iter()
        .map(|&(_, dt)| (o.tau_temperature + o.tau_diffusion + 30.0) / dt)
        .sum();
    let bar = progress_bar(
        total_steps as u64,
        "{elapsed_precise} [{bar:40}] {percent}% accuracy table, ETA {eta}",
        o.quiet,
    );
    let mut rows = Vec::new();
    for &(integrator, dt) in &cases {
        let common = [
            format!("run.integrator=\"{integrator}\""),
            format!("run.dt={dt:?}"),
        ];
        let mut sets = common.to_vec();
        sets.extend([
            "colloid.enabled=false".to_string(),
            "box.length=10.0".to_string(),
            format!("run.steps={}", (o.tau_temperature / dt).round() as u64),
        ]);
        let ts = with(base, &sets)?;
        let mut sets = common.to_vec();
        sets.extend([
            "colloid.enabled=true".to_string(),
            format!("box.length={DIFFUSION_BOX:?}"),
            format!("run.steps={}", (o.tau_diffusion / dt).round() as u64),
        ]);
        let ds = with(base, &sets)?;
        let mut sets = common.to_vec();
        sets.extend([
            "colloid.enabled=false".to_string(),
            "box.length=20.0".to_string(),
        ]);
        let cs = with(base, &sets)?;
        let temperature = pool
            .install(|| temperature_run(&ts))
            .map_err(|e| Failure(1, format!("{integrator}, dt = {dt}: {e}")))?;
        bar.inc(((o.tau_temperature + 10.0) / dt) as u64);
        let (diffusion, note) = match pool.install(|| diffusion_run(&ds)) {
            Ok(d) => (Some(d), String::new()),
            Err(e) => (None, format!("colloid run unstable: {e}")),
        };
        bar.inc(((o.tau_diffusion + 20.0) / dt) as u64);
        let (secs, _) = throughput(&cs, o.threads, 20, 200)?;
        rows.push(Row {
            integrator,
            dt,
            temperature,
            diffusion,
            note,
            seconds_per_tau: secs / 200.0 / dt,
        });
    }
    bar.finish_and_clear();
    let reference = rows
        .iter()
        .find(|r| r.integrator == "velocity-verlet" && r.dt == DTS[0])
        .and_then(|r| r.diffusion);
    println!(
        "T: L = 10 σ solvent, {} τ; D: L = {DIFFUSION_BOX} σ colloid, {} τ, MSD fit 5–20 τ, reference velocity Verlet at dt = 0.005; cost: wall s per τ of the L = 20 solvent on {} threads",
        o.tau_temperature, o.tau_diffusion, o.threads
    );
    println!(
        "| integrator | dt (τ) | T − kT (%) | ± | D (σ²/τ) | ± | D − D_ref (%) | (σ) | wall s/τ |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut cols: [Vec<f64>; 8] = Default::default();
    let mut names = Vec::new();
    let mut notes = Vec::new();
    for r in &rows {
        let (t, te) = r.temperature;
        let (d, de) = r.diffusion.unwrap_or((f64::NAN, f64::NAN));
        let (rel, sig) = match (reference, r.diffusion) {
            (Some((d0, e0)), Some(_)) => (
                100.0 * (d - d0) / d0,
                (d - d0) / (de * de + e0 * e0).sqrt().max(1e-300),
            ),
            _ => (f64::NAN, f64::NAN),
        };
        let show = |v: f64, p: usize| {
            if v.is_finite() {
                format!("{v:.p$}")
            } else {
                "–".to_string()
            }
        };
        println!(
            "| {} | {} | {:+.3} | {:.3} | {} | {} | {} | {} | {:.4} |{}",
            r.integrator,
            r.dt,
            100.0 * (t - 1.0),
            100.0 * te,
            show(d, 5),
            show(de, 5),
            show(rel, 1),
            show(sig, 1),
            r.seconds_per_tau,
            if r.note.is_empty() {
                String::new()
            } else {
                format!(" {}", r.note)
            }
        );
        names.push(r.integrator.to_string());
        notes.push(r.note.clone());
        for (c, v) in cols
            .iter_mut()
            .zip([r.dt, t - base.kt, te, d, de, rel, r.seconds_per_tau, t])
        {
            c.push(v);
        }
    }
    let [dt, terr, tse, d, dse, rel, cost, _] = cols;
    table::write_mixed_table(
        &o.out,
        "accuracy",
        &[("integrator", names), ("note", notes)],
        &[
            ("dt", dt),
            ("temperature_error", terr),
            ("temperature_stderr", tse),
            ("diffusion", d),
            ("diffusion_stderr", dse),
            ("diffusion_relative_error_percent", rel),
            ("wall_seconds_per_tau", cost),
        ],
    )
    .map_err(|e| Failure(1, e))?;
    // Figure: temperature error (%) against cost, one series per integrator, and the 1 % line.
    let errors: Vec<ErrorSeries> = INTEGRATORS
        .iter()
        .map(|&i| ErrorSeries {
            label: format!("{i} (dt = 0.005 … 0.05)"),
            points: rows
                .iter()
                .filter(|r| r.integrator == i)
                .map(|r| {
                    (
                        1e3 * r.seconds_per_tau,
                        100.0 * (r.temperature.0 - base.kt),
                        100.0 * r.temperature.1,
                    )
                })
                .collect(),
        })
        .collect();
    let xmax = rows
        .iter()
        .map(|r| 1e3 * r.seconds_per_tau)
        .fold(0.0, f64::max);
    let svg = o.out.join("accuracy.svg");
    plot::linear(
        &svg,
        "Run time against error: kinetic temperature (L = 10) vs cost (L = 20)",
        "wall time per τ of the L = 20 solvent (ms)",
        "T − kT (% of kT)",
        &[Curve {
            label: "1 % error".into(),
            points: vec![(0.0, 1.0), (xmax, 1.0)],
            markers: false,
            dashed: true,
        }],
        &errors,
    )
    .map_err(|e| Failure(1, e))?;
    // Speed-up at 1 % temperature error against velocity Verlet at dt = 0.01.
    let vv = rows
        .iter()
        .find(|r| r.integrator == "velocity-verlet" && r.dt == 0.01)
        .map(|r| r.seconds_per_tau)
        .unwrap_or(f64::NAN);
    let best = rows
        .iter()
        .filter(|r| (r.temperature.0 - base.kt).abs() + 2.0 * r.temperature.1 < 0.01 * base.kt)
        .min_by(|a, b| a.seconds_per_tau.total_cmp(&b.seconds_per_tau));
    match best {
        Some(b) => {
            println!(
                "cheapest setting with |T − kT| < 1 % (2σ): {} at dt = {}: {:.4} s/τ against {:.4} s/τ for velocity Verlet at dt = 0.01",
                b.integrator, b.dt, b.seconds_per_tau, vv
            );
            println!(
                "wrote {} and {}",
                o.out.join("accuracy.csv").display(),
                svg.display()
            );
            println!("{:.3}", vv / b.seconds_per_tau);
        }
        None => {
            println!("no setting reached |T − kT| < 1 %");
            println!("nan");
        }
    }
    Ok(ExitCode::SUCCESS)
}
