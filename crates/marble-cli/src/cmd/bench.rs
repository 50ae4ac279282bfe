//! `marble bench`: throughput of whole steps of one scene, the throughput matrix (L = 20 and
//! 40, 1 and 2 threads, solvent and colloid), side by side with LAMMPS, and run time against
//! error (`--accuracy`). Every mode ends with one bare number on its last line.

use super::common::{bad_input, load_scene, pool, positive_arg, progress_bar, Failure, SceneArgs};
use marble_analysis::diffusion::msd_fit;
use marble_analysis::plot::{self, Curve, Figure, Panel, Scale, Style};
use marble_analysis::table;
use marble_core::run;
use marble_core::scene::Scene;
use marble_core::sim::Simulation;
use marble_core::stats::{self, block_estimate, mean_and_stderr, median, Estimate};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

/// Timed and warm-up steps of a plain bench and of the matrix (at L = 20).
const STEPS: u64 = 300;
const WARMUP: u64 = 50;
/// Timed and warm-up steps of `--vs-lammps`: the lengths of LAMMPS' bench.sh.
const LAMMPS_STEPS: u64 = 2000;
const LAMMPS_WARMUP: u64 = 500;

/// `marble bench` (its about text is the subcommand's doc in main.rs).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Timed steps (default 300; --matrix: 300 at L = 20 and an eighth of it at L = 40;
    /// --vs-lammps: 2000, the length of LAMMPS' bench.sh; not used by --accuracy).
    #[arg(long, allow_negative_numbers = true)]
    pub steps: Option<u64>,
    /// Untimed warm-up steps (default 50; --matrix: 50, at most the timed steps; --vs-lammps:
    /// 500, as LAMMPS' bench.sh; not used by --accuracy).
    #[arg(long, allow_negative_numbers = true)]
    pub warmup: Option<u64>,
    /// Print a JSON line before the bare number (per case with --matrix).
    #[arg(long)]
    pub json: bool,
    /// The matrix: L = 20 and 40, solvent and colloid, 1 and N threads (N = --threads, 2).
    #[arg(long, conflicts_with_all = ["vs_lammps", "accuracy"])]
    pub matrix: bool,
    /// Side by side with LAMMPS dpd/tstat on the same fluid (interleaved runs, medians);
    /// the last line is the ratio marble/LAMMPS at the largest thread count.
    #[arg(long, conflicts_with = "accuracy")]
    pub vs_lammps: bool,
    /// Directory of the LAMMPS bench.sh (default: $MARBLE_LAMMPS_BENCH, else bench/lammps in
    /// the current directory if there is one, else the bench/lammps of marble's source tree).
    #[arg(long, value_name = "DIR")]
    pub lammps_dir: Option<PathBuf>,
    /// Interleaved repetitions for --vs-lammps.
    #[arg(long, allow_negative_numbers = true, default_value_t = 3)]
    pub reps: usize,
    /// Run time against error for dt = 0.005…0.05 and both integrators (several minutes);
    /// writes OUT/accuracy.{csv,parquet,svg,png,pdf}.
    #[arg(long)]
    pub accuracy: bool,
    /// Output directory of --accuracy.
    #[arg(long, default_value = "marble-accuracy")]
    pub out: PathBuf,
    /// Length of each temperature run of --accuracy (τ).
    #[arg(long, allow_negative_numbers = true, default_value_t = 100.0)]
    pub tau_temperature: f64,
    /// Length of each colloid diffusion run of --accuracy (τ).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1000.0)]
    pub tau_diffusion: f64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Background load while measuring: N busy threads (as `stress-ng --cpu N`) for the
    /// single run, --matrix or --vs-lammps (LAMMPS then shares the cores with them too).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        allow_negative_numbers = true
    )]
    pub load: i64,
}

/// Busy threads that load the machine until dropped (`--load`).
struct Load {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    fn start(n: usize) -> Load {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|k| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = k as u64 + 1;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = x
                                .wrapping_mul(6364136223846793005)
                                .wrapping_add(1442695040888963407);
                        }
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        Load { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Runs the mode `args` asks for.
///
/// # Errors
/// Bad options or scene (exit code 2), a failed step or LAMMPS run (1).
pub fn run(args: Args) -> Result<ExitCode, Failure> {
    if args.steps == Some(0) {
        return Err(bad_input("--steps 0: must be a whole number ≥ 1"));
    }
    if !(0..=256).contains(&args.load) {
        return Err(bad_input(format!(
            "--load {}: must be a whole number of busy threads from 0 to 256",
            args.load
        )));
    }
    if args.load > 0 && args.accuracy {
        return Err(bad_input(
            "--load with --accuracy: the accuracy study measures cost on a quiet machine; use --load with a single run, --matrix or --vs-lammps",
        ));
    }
    let _load = (args.load > 0).then(|| {
        eprintln!(
            "marble: {} busy threads load the machine while it measures",
            args.load
        );
        Load::start(args.load as usize)
    });
    if args.matrix {
        matrix(
            &load_scene(&args.scene)?,
            args.scene.threads,
            args.steps.unwrap_or(STEPS),
            args.warmup.unwrap_or(WARMUP),
            args.json,
        )
    } else if args.vs_lammps {
        if args.reps == 0 {
            return Err(bad_input("--reps 0: must be a whole number ≥ 1"));
        }
        vs_lammps(
            &load_scene(&args.scene)?,
            args.scene.threads,
            args.steps.unwrap_or(LAMMPS_STEPS),
            args.warmup.unwrap_or(LAMMPS_WARMUP),
            args.reps,
            args.lammps_dir.as_deref(),
        )
    } else if args.accuracy {
        positive_arg("--tau-temperature", args.tau_temperature)?;
        positive_arg("--tau-diffusion", args.tau_diffusion)?;
        if args.tau_diffusion < 100.0 {
            return Err(bad_input(format!(
                "--tau-diffusion {}: must be at least 100 τ (5 blocks of ≥ 20 τ for the MSD fit to 20 τ)",
                args.tau_diffusion
            )));
        }
        let threads = pool(args.scene.threads)?.current_num_threads();
        accuracy(
            &load_scene(&args.scene)?,
            &AccuracyOptions {
                out: args.out,
                tau_temperature: args.tau_temperature,
                tau_diffusion: args.tau_diffusion,
                threads,
                quiet: args.quiet,
            },
        )
    } else {
        single(
            &args.scene,
            args.steps.unwrap_or(STEPS),
            args.warmup.unwrap_or(WARMUP),
            args.json,
        )
    }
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
    pool(Some(threads))?
        .install(|| run::bench(scene, warmup, steps))
        .map_err(|e| Failure(1, e.to_string()))
}

/// One scene: a line (or with `json` a JSON object) and then the bare particle-steps/s.
fn single(args: &SceneArgs, steps: u64, warmup: u64, json: bool) -> Result<ExitCode, Failure> {
    let scene = load_scene(args)?;
    let pool = pool(args.threads)?;
    let threads = pool.current_num_threads();
    let before = marble_core::team::fallbacks();
    let (secs, pss, solo) = pool
        .install(|| run::bench_steps(&scene, warmup, steps))
        .map_err(|e| Failure(1, e.to_string()))?;
    // Steps whose parallel region was called off (helpers not there within 2 ms) and ran on
    // plain rayon loops: the same trajectory, more slowly.
    let fallbacks = marble_core::team::fallbacks() - before;
    let n = scene.n_solvent();
    if json {
        println!(
            "{}",
            serde_json::json!({
                "box_length": scene.cubic_length().map_or_else(|| serde_json::json!(scene.box_lengths), |l| serde_json::json!(l)), "n_solvent": n, "colloid": scene.colloid.is_some(), "n_colloids": scene.n_colloids(),
                "threads": threads, "steps": steps, "seconds": secs, "particle_steps_per_second": pss,
                "region_fallbacks": fallbacks, "solo_steps": solo
            })
        );
    } else {
        println!(
            "L = {} σ, {} beads{}, {}: {} steps in {:.3} s = {:.3} ms/step; {} of {} steps fell back from the parallel region, {} ran on one thread (faster under load)",
            marble_core::scene::show_box(scene.box_lengths),
            n,
            match scene.n_colloids() {
                0 => String::new(),
                1 => " + colloid".to_string(),
                k => format!(" + {k} colloids"),
            },
            if threads == 1 { "1 thread".to_string() } else { format!("{threads} threads") },
            steps,
            secs,
            1e3 * secs / steps as f64,
            fallbacks,
            warmup + steps,
            solo
        );
    }
    println!("{pss:.6e}");
    Ok(ExitCode::SUCCESS)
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
fn matrix(
    base: &Scene,
    threads: Option<usize>,
    steps: u64,
    warmup: u64,
    json: bool,
) -> Result<ExitCode, Failure> {
    println!("| L (σ) | beads | colloid | threads | ms/step | particle-steps/s | candidates/bead | pairs/bead | core-ns/candidate | core-ns/pair |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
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
            let (candidates, pairs) = work_per_step(&scene)?;
            let beads = scene.n_solvent() as f64;
            for &t in &threads {
                let (secs, pss) = throughput(&scene, t, warmup.min(n), n)?;
                let core_ns = 1e9 * secs / n as f64 * t as f64;
                println!(
                    "| {l} | {} | {} | {t} | {:.3} | {pss:.3e} | {:.1} | {:.2} | {:.2} | {:.1} |",
                    scene.n_solvent(),
                    if colloid { "yes" } else { "no" },
                    1e3 * secs / n as f64,
                    candidates as f64 / beads,
                    pairs as f64 / beads,
                    core_ns / candidates as f64,
                    core_ns / pairs as f64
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

/// Candidates scanned and pairs within r_c of one solvent pair loop, on the state after 20
/// steps of `scene` (the whole step's time is divided by them in the matrix).
fn work_per_step(scene: &Scene) -> Result<(u64, u64), Failure> {
    let mut sim = Simulation::new(scene).map_err(|e| Failure(1, e.to_string()))?;
    for _ in 0..20 {
        sim.step(false).map_err(|e| Failure(1, e.to_string()))?;
    }
    Ok(marble_core::solvent::pair_counts(
        &sim.cells,
        [&sim.x, &sim.y, &sim.z],
        scene.cutoff,
    ))
}

/// The directory of LAMMPS' bench.sh: `--lammps-dir`, else $MARBLE_LAMMPS_BENCH, else
/// `bench/lammps` under the current directory if it exists, else the `bench/lammps` of the
/// source tree marble was built from.
fn lammps_dir(given: Option<&Path>) -> PathBuf {
    if let Some(d) = given {
        return d.to_path_buf();
    }
    if let Some(d) = std::env::var_os("MARBLE_LAMMPS_BENCH").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    let local = Path::new("bench/lammps");
    if local.is_dir() {
        return local.to_path_buf();
    }
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../bench/lammps"))
}

/// The LAMMPS benchmark script, `bench.sh` in [`lammps_dir`].
fn lammps_script(dir: Option<&Path>) -> Result<PathBuf, Failure> {
    let script = lammps_dir(dir).join("bench.sh");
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

/// marble and LAMMPS on the same fluid, interleaved (`reps` alternating runs each, medians),
/// for 1 and 2 threads. The scene's colloid is switched off (LAMMPS runs the pure solvent).
/// The last line is the ratio at the largest thread count.
fn vs_lammps(
    base: &Scene,
    threads: Option<usize>,
    steps: u64,
    warmup: u64,
    reps: usize,
    dir: Option<&Path>,
) -> Result<ExitCode, Failure> {
    let script = lammps_script(dir)?;
    let scene = with(base, &["colloid.enabled=false".to_string()])?;
    let Some(box_length) = scene.cubic_length() else {
        return Err(Failure(
            2,
            format!(
                "marble bench --vs-lammps: box.length = {} σ; the LAMMPS harness runs a cubic box, so give one side (e.g. --set box.length=20)",
                marble_core::scene::show_box(scene.box_lengths)
            ),
        ));
    };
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
        box_length,
        scene.n_solvent(),
        scene.dt
    );
    println!("| threads | marble particle-steps/s | LAMMPS particle-steps/s | ratio |");
    println!("|---|---|---|---|");
    let mut ratio = 0.0;
    for t in thread_list(threads) {
        let (mut m, mut lmp) = (Vec::new(), Vec::new());
        for _ in 0..reps.max(1) {
            lmp.push(lammps_once(&script, box_length, t, warmup, steps)?);
            m.push(throughput(&scene, t, warmup, steps)?.1);
        }
        let (m, lmp) = (median(&m), median(&lmp));
        ratio = m / lmp;
        println!("| {t} | {m:.3e} | {lmp:.3e} | {ratio:.2} |");
    }
    println!("{ratio:.4}");
    Ok(ExitCode::SUCCESS)
}

/// Options of `marble bench --accuracy`.
struct AccuracyOptions {
    out: PathBuf,
    /// Duration of each temperature run (τ).
    tau_temperature: f64,
    /// Duration of each colloid diffusion run (τ).
    tau_diffusion: f64,
    threads: usize,
    quiet: bool,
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
    temperature: Estimate,
    diffusion: Option<Estimate>,
    note: String,
    seconds_per_tau: f64,
}

/// Mean and standard error of the kinetic temperature over `tau` after 10 τ (20 blocks).
fn temperature_run(scene: &Scene) -> Result<Estimate, String> {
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
    Ok(stats::block_mean(&t, 20))
}

/// The colloid's D from the MSD (fit window 5–20 τ) and its error from 5 blocks.
fn diffusion_run(scene: &Scene) -> Result<Estimate, String> {
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    let every = (SAMPLE_TAU / scene.dt).round() as u64;
    let equil = (20.0 / scene.dt).round() as u64;
    for _ in 0..equil {
        sim.step(false).map_err(|e| e.to_string())?;
    }
    let l = scene.box_lengths;
    let mut r: [Vec<f64>; 3] = Default::default();
    for k in 0..scene.steps {
        if k % every == 0 {
            let p = sim.colloids.first().expect("colloid scene").unwrapped(l);
            for a in 0..3 {
                r[a].push(p[a]);
            }
        }
        sim.step(false).map_err(|e| e.to_string())?;
    }
    let fit = |x: [&[f64]; 3]| msd_fit(x, SAMPLE_TAU, 5.0, false, None).d;
    let r = [&r[0][..], &r[1][..], &r[2][..]];
    Ok(Estimate {
        value: fit(r),
        stderr: mean_and_stderr(&block_estimate(r, 5, fit)).stderr,
    })
}

/// Run time against error: for each dt and integrator, the solvent's kinetic-temperature error
/// (L = 10), the colloid's D (L = 11, default colloid) against the velocity-Verlet dt = 0.005
/// reference, and the wall time per τ of the L = 20 solvent. Writes OUT/accuracy.{csv,parquet,svg,png,pdf}
/// and prints a table; the last line is how many times less wall time per τ the cheapest
/// setting with |T − kT| < 1 % needs than velocity Verlet at dt = 0.01.
fn accuracy(base: &Scene, o: &AccuracyOptions) -> Result<ExitCode, Failure> {
    std::fs::create_dir_all(&o.out)
        .map_err(|e| Failure(1, format!("{}: cannot create: {e}", o.out.display())))?;
    let pool = pool(Some(o.threads))?;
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
        let nan = f64::NAN;
        let (t, te) = (r.temperature.value, r.temperature.stderr.unwrap_or(nan));
        let (d, de) = r
            .diffusion
            .map_or((nan, nan), |e| (e.value, e.stderr.unwrap_or(nan)));
        let (rel, sig) = match (reference, r.diffusion) {
            (Some(d0), Some(d1)) => {
                let diff = stats::difference(&d1, &d0);
                (
                    100.0 * diff.value / d0.value,
                    diff.stderr.map_or(nan, |s| diff.value / s.max(1e-300)),
                )
            }
            _ => (nan, nan),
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
            100.0 * (t - base.kt) / base.kt,
            100.0 * te / base.kt,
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
    table::write_table(
        &o.out,
        "accuracy",
        &[
            ("integrator", names.into()),
            ("note", notes.into()),
            ("dt", dt.into()),
            ("temperature_error", terr.into()),
            ("temperature_stderr", tse.into()),
            ("diffusion", d.into()),
            ("diffusion_stderr", dse.into()),
            ("diffusion_relative_error_percent", rel.into()),
            ("wall_seconds_per_tau", cost.into()),
        ],
        &table::Meta::new(
            "run time against error: per integrator and time step, the solvent temperature error and the colloid's D against the smallest-dt reference, and the wall time per τ",
            &[
                ("integrator", "-"),
                ("note", "-"),
                ("dt", "τ"),
                ("temperature_error", "ε"),
                ("temperature_stderr", "ε"),
                ("diffusion", "σ²/τ"),
                ("diffusion_stderr", "σ²/τ"),
                ("diffusion_relative_error_percent", "%"),
                ("wall_seconds_per_tau", "s/τ"),
            ],
            serde_json::json!({"kT": base.kt, "tau_temperature": o.tau_temperature, "tau_diffusion": o.tau_diffusion}),
        ),
    )
    .map_err(|e| Failure(1, e))?;
    // Figure: temperature error (%) against cost, one series per integrator, and the 1 % line.
    let mut curves: Vec<Curve> = INTEGRATORS
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let pts: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| r.integrator == i)
                .map(|r| {
                    (
                        1e3 * r.seconds_per_tau,
                        100.0 * (r.temperature.value - base.kt) / base.kt,
                        100.0 * r.temperature.stderr.unwrap_or(f64::NAN) / base.kt,
                    )
                })
                .collect();
            Curve::with_errors(format!("{i} (dt = 0.005 … 0.05)"), &pts, Style::series(k))
        })
        .collect();
    let xmax = rows
        .iter()
        .map(|r| 1e3 * r.seconds_per_tau)
        .fold(0.0, f64::max);
    curves.push(Curve::new(
        "1 % error",
        vec![(0.0, 1.0), (xmax, 1.0)],
        Style::theory(1),
    ));
    let svg = o.out.join("accuracy.svg");
    plot::write(
        &svg,
        &Figure {
            title: "Run time against error: kinetic temperature (L = 10) vs cost (L = 20)".into(),
            panels: vec![Panel::new(
                "wall time per τ of the L = 20 solvent / ms",
                "(T − kT)/kT / %",
                (Scale::Linear, Scale::Linear),
                curves,
            )],
        },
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
        .filter(|r| {
            let t = r.temperature;
            (t.value - base.kt).abs() + 2.0 * t.stderr.unwrap_or(f64::NAN) < 0.01 * base.kt
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `--lammps-dir` wins; without it and without $MARBLE_LAMMPS_BENCH or ./bench/lammps the
    /// harness is the source tree's bench/lammps, found from any working directory.
    #[test]
    fn lammps_dir_prefers_the_option_then_falls_back_to_the_source_tree() {
        assert_eq!(
            lammps_dir(Some(Path::new("/opt/lmp"))),
            PathBuf::from("/opt/lmp")
        );
        if std::env::var_os("MARBLE_LAMMPS_BENCH").is_none() && !Path::new("bench/lammps").is_dir()
        {
            let d = lammps_dir(None);
            assert!(d.starts_with(env!("CARGO_MANIFEST_DIR")), "{d:?}");
            assert!(
                d.is_absolute() && d.ends_with("../../bench/lammps"),
                "{d:?}"
            );
        }
    }
}
