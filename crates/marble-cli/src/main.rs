//! `marble`: the command line of the marble toolkit. Glue over marble-core (simulation) and
//! marble-analysis (analysis); it owns all terminal output.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use marble_core::run::{self, Progress, RunConfig};
use marble_core::scene::{builtin_scene_text, Scene};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

mod cmd;
mod sweep;
mod validate;

#[derive(Parser)]
#[command(
    name = "marble",
    version,
    about = "Colloids in a DPD solvent with the marble model of Zhou & Schmid: simulate, analyze, benchmark."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct SceneArgs {
    /// Scene file (TOML), merged over the built-in scene; omitted: the built-in scene.
    scene: Option<PathBuf>,
    /// Override a scene key with a TOML value, e.g. --set colloid.gamma=2.0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write a run directory (scene.toml, frames.mtrj, summary.json).
    Simulate {
        #[command(flatten)]
        scene: SceneArgs,
        /// Run directory.
        #[arg(long, default_value = "marble-run")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Continue the run in DIR from its checkpoint (e.g. with --set run.steps=N, larger).
        #[arg(long, value_name = "DIR")]
        resume: Option<PathBuf>,
    },
    /// Print the built-in scene as TOML, every key with its default, unit and meaning.
    Scene,
    /// Run a grid of scenes (sweep file and/or --grid KEY=V1,V2,...), resumable, then analyze.
    Sweep {
        /// Sweep file: [base] dotted keys = values, [grid] dotted keys = arrays.
        file: Option<PathBuf>,
        /// A grid axis, e.g. --grid colloid.gamma=0,1,5 (repeatable; the grid is the product).
        #[arg(long = "grid", value_name = "KEY=V1,V2,...")]
        grid: Vec<String>,
        /// Override a key in every run.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output directory (runs in DIR/runs, analysis in DIR/analysis).
        #[arg(long, default_value = "marble-sweep")]
        out: PathBuf,
        /// Runs in parallel (default: one per core, the cores shared out).
        #[arg(long)]
        jobs: Option<usize>,
        /// η for the analysis from a `marble viscosity` result.
        #[arg(long, value_name = "FILE")]
        viscosity: Option<PathBuf>,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// The paper's study: viscosity, D against γ (Fig. 4) and L (Fig. 5), figures and REPORT.md.
    Reproduce {
        /// quick: L = 14, 1000 τ per run (Shardlow, dt = 0.03), about 17 min on 2 cores;
        /// paper: L = 20 (and 15, 30, 40), 5000 τ per run (velocity Verlet, dt = 0.01),
        /// 6.7·10¹¹ particle-steps: about 20 h on 2 cores (two 1-thread runs at once, each
        /// 4.8–5.0·10⁶ particle-steps/s), about 2 h on a 32-core node.
        #[arg(long, default_value = "quick", value_parser = ["quick", "paper"])]
        profile: String,
        /// Output directory.
        #[arg(long, default_value = "marble-reproduce")]
        out: PathBuf,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Physics acceptance (long): drag D at γ = 5 against Hasimoto, the three methods against
    /// each other, D decreasing with γ (0, 5, 20), D(L) against Hasimoto; PASS/FAIL lines and
    /// DIR/VALIDATION.md, exit code 1 if a check fails. Resumable like `sweep`. About 45 min
    /// on 2 cores with the defaults.
    Validate {
        /// Output directory.
        #[arg(long, default_value = "marble-validate")]
        out: PathBuf,
        /// Box side for the γ series (σ).
        #[arg(long, default_value_t = 14.0)]
        box_length: f64,
        /// Further boxes at γ = 5 (σ), comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = [11.0, 18.0])]
        boxes: Vec<f64>,
        /// Production time per run (τ, dt = 0.01).
        #[arg(long, default_value_t = 1500.0)]
        tau: f64,
        /// Independent seeds per point.
        #[arg(long, default_value_t = 3)]
        seeds: usize,
        /// Constant force on the colloid (ε/σ).
        #[arg(long, default_value_t = 3.0)]
        force: f64,
        /// A viscosity.json from `marble viscosity` (otherwise measured first, ~5 min).
        #[arg(long)]
        viscosity: Option<PathBuf>,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Measure the solvent's shear viscosity two ways (periodic shear at two amplitudes,
    /// Green–Kubo on the pressure tensor); writes DIR/viscosity.json.
    Viscosity {
        /// Output directory.
        #[arg(long, default_value = "marble-viscosity")]
        out: PathBuf,
        /// Scene overrides (the defaults: pure solvent, box.length = 10, 20000 steps per run).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Shear force amplitudes A (ε/σ); two or more check linear response.
        #[arg(long, value_delimiter = ',', default_values_t = [0.05, 0.1])]
        amplitudes: Vec<f64>,
        /// Green–Kubo cut-off t_c (τ): η averages the running integral over [t_c, 2 t_c].
        #[arg(long, default_value_t = 1.0)]
        gk_cutoff: f64,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Export a run: snapshots as GSD (HOOMD) or extended XYZ, the colloid table as CSV or Parquet.
    Export {
        /// Run directory.
        run_dir: PathBuf,
        /// xyz, gsd (need output.snapshot_every > 0), csv or parquet (the colloid table).
        #[arg(long, value_parser = ["xyz", "gsd", "csv", "parquet"])]
        format: String,
        /// Output file (default: RUN_DIR/trajectory.<format> or RUN_DIR/colloid.<format>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Diffusion three ways (Green–Kubo, MSD, drag) with errors, Hasimoto, tables and figures.
    Analyze {
        /// Run directories or colloid tables (.csv, .parquet); inputs with equal parameters form
        /// one group of independent runs.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "marble-analysis")]
        out: PathBuf,
        /// Parameters of table inputs as scene keys, e.g. --set colloid.gamma=5 --set box.length=20.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Solvent viscosity η (m/(στ)) for theory; default the paper's 1.23.
        #[arg(long)]
        eta: Option<f64>,
        /// Take η from a `marble viscosity` result (DIR/viscosity.json).
        #[arg(long, value_name = "FILE", conflicts_with = "eta")]
        viscosity: Option<PathBuf>,
        /// Start of the MSD fit (τ).
        #[arg(long, default_value_t = 25.0)]
        msd_t_min: f64,
        /// Green–Kubo cut-off t_c (τ): D averages the running integral over [t_c, 2 t_c].
        #[arg(long, default_value_t = 25.0)]
        gk_cutoff: f64,
        /// Discarded start of a driven run before the drift is averaged (τ).
        #[arg(long, default_value_t = 25.0)]
        drag_transient: f64,
        /// Blocks for the within-run error of a single run.
        #[arg(long, default_value_t = 5)]
        blocks: usize,
        /// Do not add the periodic box's hydrodynamic tail beyond the window to Green–Kubo and
        /// MSD (by default added from η: 7 % of D at L = 18, 10 % at L = 20; docs/validation.md).
        #[arg(long)]
        no_tail_correction: bool,
    },
    /// Throughput of whole steps (no frames written); the last line is particle-steps/s.
    Bench(cmd::bench::Args),
}

/// A failure with its exit code: 2 = bad input, 1 = the run failed.
struct Failure(u8, String);

fn bad_input(msg: impl Into<String>) -> Failure {
    Failure(2, msg.into())
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let loc = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "marble: internal error: {}{loc} (this is a bug; please report it)",
            msg.lines().next().unwrap_or("")
        );
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::from(
                    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                        2
                    } else {
                        0
                    },
                );
            }
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("invalid arguments")
                .trim_start_matches("error: ");
            eprintln!("marble: {first} (see marble --help)");
            return ExitCode::from(2);
        }
    };
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(Failure(code, msg)) => {
            eprintln!("marble: {msg}");
            ExitCode::from(code)
        }
    }
}

fn dispatch(cmd: Command) -> Result<ExitCode, Failure> {
    match cmd {
        Command::Scene => {
            print!("{}", builtin_scene_text());
            Ok(ExitCode::SUCCESS)
        }
        Command::Viscosity {
            out,
            sets,
            threads,
            amplitudes,
            gk_cutoff,
            quiet,
        } => viscosity(&out, &sets, threads, &amplitudes, gk_cutoff, quiet),
        Command::Sweep {
            file,
            grid,
            sets,
            out,
            jobs,
            viscosity,
            quiet,
        } => {
            let mut plan = match &file {
                Some(f) => sweep::load_plan(f).map_err(bad_input)?,
                None => sweep::Plan::default(),
            };
            plan.base.extend(sets);
            for g in &grid {
                plan.grid.push(sweep::parse_grid(g).map_err(bad_input)?);
            }
            if let Some(0) = jobs {
                return Err(bad_input("--jobs 0: must be a whole number ≥ 1"));
            }
            let eta = viscosity.map(|p| read_viscosity(&p)).transpose()?;
            sweep_and_analyze(&[plan], &out, jobs, eta, quiet).map(|_| ExitCode::SUCCESS)
        }
        Command::Reproduce {
            profile,
            out,
            quiet,
        } => reproduce(&profile, &out, quiet),
        Command::Export {
            run_dir,
            format,
            out,
        } => export(&run_dir, &format, out),
        Command::Simulate {
            scene,
            out,
            quiet,
            resume,
        } => simulate(&scene, &out, quiet, resume.as_deref()),
        Command::Analyze {
            inputs,
            out,
            sets,
            eta,
            viscosity,
            msd_t_min,
            gk_cutoff,
            drag_transient,
            blocks,
            no_tail_correction,
        } => analyze(
            &inputs,
            &out,
            &sets,
            eta.map(|e| (e, "--eta".to_string()))
                .map(Ok)
                .or_else(|| viscosity.map(|p| read_viscosity(&p)))
                .transpose()?,
            marble_analysis::diffusion::Options {
                msd_t_min,
                gk_cutoff,
                drag_transient,
                blocks,
                tail_correction: !no_tail_correction,
            },
        ),
        Command::Validate {
            out,
            box_length,
            boxes,
            tau,
            seeds,
            force,
            viscosity,
            quiet,
        } => {
            positive_arg("--tau", tau)?;
            positive_arg("--force", force)?;
            positive_arg("--box-length", box_length)?;
            for &l in &boxes {
                positive_arg("--boxes", l)?;
            }
            if seeds < 2 {
                return Err(bad_input(format!(
                    "--seeds {seeds}: must be at least 2 (the error bars come from the spread between seeds)"
                )));
            }
            validate::validate(&validate::Options {
                out,
                box_length,
                boxes,
                tau,
                seeds,
                force,
                viscosity,
                quiet,
            })
        }
        Command::Bench(args) => cmd::bench::run(args),
    }
}

/// Reads the scene file (if any), merges it over the built-in scene and applies --set.
fn load_scene(args: &SceneArgs) -> Result<Scene, Failure> {
    let base = match &args.scene {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad_input(format!("{}: cannot read scene file: {e}", p.display())))?;
            Scene::from_toml_str(&text).map_err(|e| bad_input(format!("{}: {e}", p.display())))?
        }
        None => Scene::builtin(),
    };
    base.with_overrides(&args.sets)
        .map_err(|e| bad_input(e.to_string()))
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    let n = match threads {
        Some(0) => return Err(bad_input("--threads 0: must be a whole number ≥ 1")),
        Some(n) if n > 4096 => {
            return Err(bad_input(format!("--threads {n}: must be at most 4096")))
        }
        Some(n) => n,
        None => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| Failure(1, format!("cannot start {n} threads: {e}")))
}

fn simulate(
    args: &SceneArgs,
    out: &Path,
    quiet: bool,
    resume: Option<&Path>,
) -> Result<ExitCode, Failure> {
    if resume.is_some() && args.scene.is_some() {
        return Err(bad_input(
            "--resume DIR takes its scene from DIR/scene.toml; give no SCENE file",
        ));
    }
    let out = resume.unwrap_or(out);
    let scene = match resume {
        Some(dir) => run::resume_scene(dir, &args.sets).map_err(|e| bad_input(e.to_string()))?,
        None => load_scene(args)?,
    };
    let pool = pool(args.threads)?;
    let stop = Arc::new(AtomicBool::new(false));
    let sigint = Arc::new(AtomicBool::new(false));
    let sigterm = Arc::new(AtomicBool::new(false));
    for (sig, flag) in [
        (signal_hook::consts::SIGINT, &sigint),
        (signal_hook::consts::SIGTERM, &sigterm),
    ] {
        let _ = signal_hook::flag::register(sig, Arc::clone(flag));
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    let total = scene.equilibration + scene.steps;
    let bar = progress_bar(
        total,
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps  {per_sec}  ETA {eta}",
        quiet,
    );
    let threads = pool.current_num_threads();
    let cfg = RunConfig {
        out_dir: Some(out.to_path_buf()),
        stop: Some(stop),
        threads,
    };
    let n = scene.n_solvent();
    if !quiet {
        eprintln!(
            "marble: L = {} σ, {} solvent beads{}, {} + {} steps of {} τ, {} threads → {}",
            scene.box_length,
            n,
            if scene.colloid.is_some() {
                " + 1 colloid"
            } else {
                ""
            },
            scene.equilibration,
            scene.steps,
            scene.dt,
            threads,
            out.display()
        );
    }
    let result = pool.install(|| match resume {
        Some(_) => run::resume(&args.sets, &cfg, &mut |p: Progress| {
            bar.set_position(p.done)
        })
        .map(|r| r.1),
        None => run::run(&scene, &cfg, &mut |p: Progress| bar.set_position(p.done)),
    });
    bar.finish_and_clear();
    let outcome = result.map_err(|e| {
        if e.is_input() {
            bad_input(e.to_string())
        } else {
            Failure(
                1,
                format!("{e} (frames written so far are in {})", out.display()),
            )
        }
    })?;
    let s = &outcome.summary;
    println!("run directory: {}", out.display());
    println!(
        "steps: {} production ({} equilibration), {:.3e} particle-steps/s on {} threads, {:.1} s",
        s.steps, s.equilibration, s.particle_steps_per_second, threads, s.wall_seconds
    );
    let t = &s.temperature;
    println!(
        "solvent temperature: {:.5} ± {:.5} ε (target {})",
        t.solvent.mean, t.solvent.stderr, scene.kt
    );
    if let (Some(a), Some(b)) = (t.colloid_translational, t.colloid_rotational) {
        println!(
            "colloid temperature: translational {:.4} ± {:.4}, rotational {:.4} ± {:.4} ε",
            a.mean, a.stderr, b.mean, b.stderr
        );
    }
    println!(
        "largest |total momentum| component: {:.3e}",
        s.momentum_max_abs
    );
    if s.interrupted {
        let code = if sigterm.load(Ordering::Relaxed) {
            143
        } else {
            130
        };
        eprintln!(
            "marble: interrupted after {} steps; frames so far are readable in {}",
            outcome.steps_done,
            out.display()
        );
        return Ok(ExitCode::from(code));
    }
    if !quiet {
        eprintln!("marble: for a longer run: --set run.steps=200000 (about 10× the time)");
    }
    Ok(ExitCode::SUCCESS)
}

fn positive_arg(name: &str, v: f64) -> Result<(), Failure> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(bad_input(format!(
            "{name} {v}: must be a finite number > 0"
        )))
    }
}

/// η from a `marble viscosity` result.
fn read_viscosity(path: &Path) -> Result<(f64, String), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("{}: cannot read: {e}", path.display())))?;
    let j: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad_input(format!("{}: not JSON: {e}", path.display())))?;
    let v = j["eta"]["value"]
        .as_f64()
        .filter(|v| *v > 0.0 && v.is_finite());
    let v = v.ok_or_else(|| {
        bad_input(format!(
            "{}: no positive eta.value (a marble viscosity result is expected)",
            path.display()
        ))
    })?;
    let s = j["eta"]["stderr"]
        .as_f64()
        .map(|s| format!(" ± {s:.4}"))
        .unwrap_or_default();
    Ok((
        v,
        format!(
            "measured by marble viscosity: {v:.4}{s} ({})",
            path.display()
        ),
    ))
}

fn analyze(
    inputs: &[PathBuf],
    out: &Path,
    sets: &[String],
    eta: Option<(f64, String)>,
    options: marble_analysis::diffusion::Options,
) -> Result<ExitCode, Failure> {
    positive_arg("--msd-t-min", options.msd_t_min)?;
    positive_arg("--gk-cutoff", options.gk_cutoff)?;
    if !(options.drag_transient >= 0.0 && options.drag_transient.is_finite()) {
        return Err(bad_input(format!(
            "--drag-transient {}: must be a finite number ≥ 0",
            options.drag_transient
        )));
    }
    if options.blocks < 2 {
        return Err(bad_input(format!(
            "--blocks {}: must be at least 2",
            options.blocks
        )));
    }
    let mut settings = marble_analysis::Settings {
        options,
        ..Default::default()
    };
    if let Some((e, source)) = eta {
        positive_arg("--eta", e)?;
        settings.eta = e;
        settings.eta_source = source;
    }
    let mut trajectories = Vec::new();
    for p in inputs {
        let t = marble_analysis::input::load(p, sets).map_err(bad_input)?;
        for w in &t.warnings {
            eprintln!("marble: warning: {w}");
        }
        trajectories.push(t);
    }
    let result =
        marble_analysis::analyze(&trajectories, &settings, out).map_err(|e| Failure(1, e))?;
    println!("analysis directory: {}", out.display());
    println!("η = {} ({})", settings.eta, settings.eta_source);
    let fmt = |e: &serde_json::Value| -> String {
        match (e["value"].as_f64(), e["stderr"].as_f64()) {
            (Some(v), Some(s)) => format!("{v:.5} ± {s:.5}"),
            (Some(v), None) => format!("{v:.5} (no error)"),
            _ => "-".into(),
        }
    };
    for g in result["groups"].as_array().into_iter().flatten() {
        let p = &g["params"];
        let d = &g["diffusion"];
        println!(
            "γ = {}, L = {}, {} run(s): D_GK = {}, D_MSD = {}, D_drag = {}, Hasimoto (no slip) = {:.5}, slip length = {}",
            p["gamma"],
            p["box_length"],
            g["inputs"].as_array().map(|a| a.len()).unwrap_or(0),
            fmt(&d["green_kubo"]),
            fmt(&d["msd"]),
            fmt(&d["drag"]),
            g["hasimoto"]["value"].as_f64().unwrap_or(f64::NAN),
            g["slip_length"]
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn export(run_dir: &Path, format: &str, out: Option<PathBuf>) -> Result<ExitCode, Failure> {
    if !run_dir.join(marble_core::frames::FRAMES_FILE).exists() {
        return Err(bad_input(format!(
            "{}: not a run directory (no {})",
            run_dir.display(),
            marble_core::frames::FRAMES_FILE
        )));
    }
    match format {
        "csv" | "parquet" => {
            let path = out.unwrap_or_else(|| run_dir.join(format!("colloid.{format}")));
            let n =
                marble_analysis::input::export_colloid_table(run_dir, &path, format == "parquet")
                    .map_err(bad_input)?;
            println!("wrote {n} rows to {}", path.display());
        }
        _ => {
            let snap = run_dir.join(marble_core::frames::SNAPSHOTS_FILE);
            if !snap.exists() {
                return Err(bad_input(format!(
                    "{}: no snapshots in this run; {format} needs output.snapshot_every > 0 (rerun with --set output.snapshot_every=1000)",
                    run_dir.display()
                )));
            }
            let mut r =
                marble_core::frames::TrajectoryReader::open(&snap).map_err(|e| bad_input(e.0))?;
            let scene = Scene::from_toml_str(&r.header.scene)
                .map_err(|e| bad_input(format!("{}: {e}", snap.display())))?;
            let info = marble_core::export::ExportInfo {
                box_length: scene.box_length,
                colloid_radius: scene.colloid.as_ref().map(|c| c.radius),
                colloid_mass: scene.colloid.as_ref().map(|c| c.mass).unwrap_or(0.0),
            };
            let mut snaps = Vec::new();
            for k in 0..r.n_records {
                snaps.push(r.snapshot(k).map_err(|e| bad_input(e.0))?);
            }
            let path = out.unwrap_or_else(|| run_dir.join(format!("trajectory.{format}")));
            if format == "gsd" {
                marble_core::export::write_gsd(&path, &snaps, &info).map_err(|e| Failure(1, e))?;
            } else {
                marble_core::export::write_xyz(&path, &snaps, &info).map_err(|e| Failure(1, e))?;
            }
            println!("wrote {} frames to {}", snaps.len(), path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn viscosity(
    out: &Path,
    sets: &[String],
    threads: Option<usize>,
    amplitudes: &[f64],
    gk_cutoff: f64,
    quiet: bool,
) -> Result<ExitCode, Failure> {
    use marble_analysis::viscosity as visc;
    positive_arg("--gk-cutoff", gk_cutoff)?;
    for a in amplitudes {
        positive_arg("--amplitudes", *a)?;
    }
    let mut all: Vec<String> = [
        "colloid.enabled=false",
        "box.length=10.0",
        "run.steps=20000",
        "run.equilibration=2000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    all.extend_from_slice(sets);
    let scene = Scene::builtin()
        .with_overrides(&all)
        .map_err(|e| bad_input(e.to_string()))?;
    if scene.colloid.is_some() {
        return Err(bad_input(
            "marble viscosity measures the pure solvent; drop --set colloid.enabled=true",
        ));
    }
    let pool = pool(threads)?;
    let runs = amplitudes.len() as u64 + 1;
    let total = runs * (scene.equilibration + scene.steps);
    let bar = progress_bar(
        total,
        "viscosity [{elapsed_precise}] {wide_bar} {pos}/{len} steps  ETA {eta}",
        quiet,
    );
    let step_err = |e: marble_core::sim::StepError| Failure(1, e.to_string());
    let mut shear = Vec::new();
    let mut per_amplitude = serde_json::Map::new();
    for &a in amplitudes {
        let sc = scene
            .with_overrides(&[format!("solvent.shear_force={a}")])
            .map_err(|e| bad_input(e.to_string()))?;
        let u0 = pool
            .install(|| marble_core::viscosity::shear_profile_amplitude(&sc, &mut |d| bar.inc(d)))
            .map_err(step_err)?;
        let e = visc::from_shear(&u0, a, sc.density, sc.box_length, 10);
        per_amplitude.insert(
            format!("A={a}"),
            serde_json::json!({"value": e.value, "stderr": e.stderr, "amplitude": a}),
        );
        shear.push(e);
    }
    let p = pool
        .install(|| marble_core::viscosity::off_diagonal_pressure(&scene, &mut |d| bar.inc(d)))
        .map_err(step_err)?;
    bar.finish_and_clear();
    let (gk, running) = visc::green_kubo(
        [&p[0], &p[1], &p[2]],
        scene.dt,
        scene.box_length.powi(3),
        scene.kt,
        gk_cutoff,
        10,
    );
    let shear_all = visc::combine(&shear);
    let eta = visc::combine(&[shear_all, gk]);
    std::fs::create_dir_all(out).map_err(|e| Failure(1, format!("{}: {e}", out.display())))?;
    let j = serde_json::json!({
        "eta": {"value": eta.value, "stderr": eta.stderr},
        "methods": {
            "sinusoidal_shear": {"value": shear_all.value, "stderr": shear_all.stderr, "amplitudes": per_amplitude},
            "green_kubo": {"value": gk.value, "stderr": gk.stderr, "window": [gk_cutoff, 2.0 * gk_cutoff]},
        },
        "scene": {"box_length": scene.box_length, "density": scene.density, "gamma": scene.solvent_gamma, "cutoff": scene.cutoff, "kT": scene.kt, "dt": scene.dt, "steps_per_run": scene.steps},
        "green_kubo_running": running.iter().step_by(10).take(1000).copied().collect::<Vec<f64>>(),
    });
    let path = out.join("viscosity.json");
    std::fs::write(&path, serde_json::to_string_pretty(&j).unwrap() + "\n")
        .map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    let f = |e: &marble_analysis::diffusion::Estimate| {
        format!("{:.4} ± {:.4}", e.value, e.stderr.unwrap_or(f64::NAN))
    };
    for (a, e) in amplitudes.iter().zip(&shear) {
        println!("periodic shear, A = {a}: η = {}", f(e));
    }
    println!("Green–Kubo (t_c = {gk_cutoff} τ): η = {}", f(&gk));
    println!(
        "combined: η = {} m/(στ)  (paper: 1.23 ± 0.01; kinetic theory: 0.90) → {}",
        f(&eta),
        path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// A progress bar on stderr with steps/s and ETA, hidden with --quiet or when stderr is not a
/// terminal.
fn progress_bar(total: u64, template: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    b.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

fn signal_flag() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    stop
}

/// Runs the plans, then analyzes every run into OUT/analysis; returns the analysis JSON.
fn sweep_and_analyze(
    plans: &[sweep::Plan],
    out: &Path,
    jobs: Option<usize>,
    eta: Option<(f64, String)>,
    quiet: bool,
) -> Result<serde_json::Value, Failure> {
    let stop = signal_flag();
    let mut dirs = Vec::new();
    for plan in plans {
        let (d, interrupted) =
            sweep::run_plan(plan, out, jobs, quiet, stop.clone()).map_err(|e| {
                if e.is_input() {
                    bad_input(e.to_string())
                } else {
                    Failure(1, e.to_string())
                }
            })?;
        if interrupted {
            return Err(Failure(
                130,
                format!(
                    "interrupted; run the same command again to continue ({})",
                    out.display()
                ),
            ));
        }
        dirs.extend(d);
    }
    let mut settings = marble_analysis::Settings::default();
    if let Some((e, src)) = eta {
        settings.eta = e;
        settings.eta_source = src;
    }
    let trs: Vec<_> = dirs
        .iter()
        .map(|d| marble_analysis::input::load(d, &[]))
        .collect::<Result<_, _>>()
        .map_err(|e| Failure(1, e))?;
    let adir = out.join("analysis");
    let result = marble_analysis::analyze(&trs, &settings, &adir).map_err(|e| Failure(1, e))?;
    println!(
        "{} runs in {}; analysis in {}",
        dirs.len(),
        out.join("runs").display(),
        adir.display()
    );
    Ok(result)
}

fn reproduce(profile: &str, out: &Path, quiet: bool) -> Result<ExitCode, Failure> {
    let started = std::time::Instant::now();
    // quick: Shardlow at dt = 0.03 (its temperature does not drift with dt, and it is stable
    // with the printed LJ cutoff up to dt = 0.04; `bench --accuracy`), 1000 τ per run.
    // paper: the paper's velocity Verlet at dt = 0.01, 5000 τ per run.
    let (l_main, steps, boxes, integrator, dt): (f64, u64, &[f64], &str, f64) =
        if profile == "paper" {
            (20.0, 500_000, &[15.0, 30.0, 40.0], "velocity-verlet", 0.01)
        } else {
            (14.0, 33_334, &[11.0, 18.0], "shardlow", 0.03)
        };
    let gammas = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0];
    // Drift V = F D ≈ 0.02–0.04 σ/τ: Reynolds number ρVR/η ≤ 0.3, below the thermal speed.
    let force = 3.0;
    let integration = vec![
        format!("run.integrator=\"{integrator}\""),
        format!("run.dt={dt:?}"),
    ];
    // 1. Viscosity of the solvent with the same integrator and dt (everything is compared
    // with Hasimoto through η).
    let vdir = out.join("viscosity");
    let vsteps = if profile == "paper" { 200_000 } else { 20_000 };
    if !vdir.join("viscosity.json").exists() {
        let mut sets = integration.clone();
        sets.push(format!("run.steps={vsteps}"));
        viscosity(&vdir, &sets, None, &[0.05, 0.1], 1.0, quiet)?;
    }
    let eta = read_viscosity(&vdir.join("viscosity.json"))?;
    let mut base = vec![
        format!("run.steps={steps}"),
        format!("run.equilibration={}", (20.0 / dt).round() as u64),
        format!("colloid.external_force=[{force:?}, 0.0, 0.0]"),
        format!("output.every={}", (0.1 / dt).round().max(1.0) as u64),
    ];
    base.extend(integration);
    let seeds: Vec<String> = ["1", "2", "3"].iter().map(|s| s.to_string()).collect();
    let mut fig4 = sweep::Plan {
        base: base.clone(),
        grid: vec![
            (
                "colloid.gamma".into(),
                gammas.iter().map(|g| format!("{g:?}")).collect(),
            ),
            ("run.seed".into(), seeds.clone()),
        ],
    };
    fig4.base.push(format!("box.length={l_main:?}"));
    let mut fig5 = sweep::Plan {
        base,
        grid: vec![
            (
                "box.length".into(),
                boxes.iter().map(|l| format!("{l:?}")).collect(),
            ),
            ("run.seed".into(), seeds),
        ],
    };
    fig5.base.push("colloid.gamma=5.0".into());
    let result = sweep_and_analyze(&[fig4, fig5], out, None, Some(eta.clone()), quiet)?;
    // The runs' own wall time (a re-invocation that only re-analyses finished runs is fast).
    let run_seconds: f64 = std::fs::read_dir(out.join("runs"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| run::RunSummary::read(&e.path()).ok())
        .map(|s| s.wall_seconds)
        .sum();
    let report = report_text(
        profile,
        &result,
        &eta,
        (started.elapsed().as_secs_f64(), run_seconds),
        l_main,
        (steps, dt, integrator),
        force,
    );
    let path = out.join("REPORT.md");
    std::fs::write(&path, report).map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    println!("report: {}", path.display());
    Ok(ExitCode::SUCCESS)
}

fn report_text(
    profile: &str,
    a: &serde_json::Value,
    eta: &(f64, String),
    (seconds, run_seconds): (f64, f64),
    l_main: f64,
    (steps, dt, integrator): (u64, f64, &str),
    force: f64,
) -> String {
    let mut r = format!(
        "# marble reproduce --profile {profile}\n\nZhou & Schmid's study of the marble colloid (R = 3, tunable slip) in their DPD solvent, rerun by marble.\n\n- Profile `{profile}`: main box L = {l_main} σ, {steps} production steps of {dt} τ ({:.0} τ) per run with the {integrator} integrator, 3 seeds per point, constant force F = {force} ε/σ on the colloid in every run (drag; GK and MSD from the fluctuations about the drift); η measured with the same integrator and dt.{}\n- Wall time of this invocation: {:.0} s; the runs' own wall times add up to {:.0} s (runs share the cores in parallel jobs).\n- Viscosity (used for Hasimoto): {}.\n\n| γ | L | D Green–Kubo | D MSD | D drag | Hasimoto (no slip) | drag vs Hasimoto | Hasimoto ÷ (1 − φ)² | drag vs it | perfect slip | slip length b | no-slip R_h, marble's frame (GK / MSD / drag) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        steps as f64 * dt,
        if profile == "quick" { " The quick profile uses a smaller box, the Shardlow integrator at 3× the paper's time step and shorter runs than the paper: error bars are larger." } else { "" },
        seconds,
        run_seconds,
        eta.1
    );
    let f = |e: &serde_json::Value| match (e["value"].as_f64(), e["stderr"].as_f64()) {
        (Some(v), Some(s)) => format!("{v:.5} ± {s:.5}"),
        (Some(v), None) => format!("{v:.5}"),
        _ => "–".into(),
    };
    let mut sentences = Vec::new();
    for g in a["groups"].as_array().into_iter().flatten() {
        let (p, d, h) = (&g["params"], &g["diffusion"], &g["hasimoto"]);
        let hv = h["value"].as_f64().unwrap_or(f64::NAN);
        let hr = h["relative_frame"].as_f64().unwrap_or(f64::NAN);
        let against = |t: f64| match (d["drag"]["value"].as_f64(), d["drag"]["stderr"].as_f64()) {
            (Some(v), Some(s)) if s > 0.0 => Some((v - t) / s),
            _ => None,
        };
        let (dev, dev_rel) = (against(hv), against(hr));
        let sig = |x: Option<f64>| x.map(|x| format!("{x:+.1} σ")).unwrap_or("–".into());
        r.push_str(&format!(
            "| {} | {} | {} | {} | {} | {hv:.5} | {} | {hr:.5} | {} | {:.5} | {} | {} |\n",
            p["gamma"],
            p["box_length"],
            f(&d["green_kubo"]),
            f(&d["msd"]),
            f(&d["drag"]),
            sig(dev),
            sig(dev_rel),
            h["full_slip"].as_f64().unwrap_or(f64::NAN),
            match g["slip_length"].as_f64() {
                Some(b) => format!("{b:.2}"),
                None => "∞".to_string(),
            },
            ["green_kubo", "msd", "drag"]
                .map(|m| g["hydrodynamic_radius_relative_frame"][m]
                    .as_f64()
                    .map(|r| format!("{r:.2}"))
                    .unwrap_or("–".into()))
                .join(" / ")
        ));
        if let Some(x) = dev {
            let slip = match (
                d["drag"]["value"].as_f64(),
                d["drag"]["stderr"].as_f64(),
                h["full_slip"].as_f64(),
            ) {
                (Some(v), Some(s), Some(fs)) if s > 0.0 => (v - fs) / s,
                _ => f64::NAN,
            };
            let verdict = |x: f64| {
                if x.abs() <= 2.0 {
                    "agrees within 2σ with"
                } else {
                    "does not agree with"
                }
            };
            sentences.push(format!(
                "- γ = {}, L = {}: the drag D {} Hasimoto's no-slip value ({:+.1} σ; {:+.1} σ against it in marble's frame, ÷ (1 − φ)²) and {} the perfect-slip value ({:+.1} σ).",
                p["gamma"],
                p["box_length"],
                verdict(x),
                x,
                dev_rel.unwrap_or(f64::NAN),
                verdict(slip),
                slip
            ));
        }
        let (gk, ms) = (&d["green_kubo"], &d["msd"]);
        if let (Some(a1), Some(s1), Some(a2), Some(s2)) = (
            gk["value"].as_f64(),
            gk["stderr"].as_f64(),
            ms["value"].as_f64(),
            ms["stderr"].as_f64(),
        ) {
            let z = (a1 - a2) / (s1 * s1 + s2 * s2).sqrt();
            sentences.push(format!(
                "- γ = {}, L = {}: Green–Kubo and MSD {} ({z:+.1} σ).",
                p["gamma"],
                p["box_length"],
                if z.abs() <= 2.0 {
                    "agree within 2σ"
                } else {
                    "disagree"
                }
            ));
        }
    }
    r.push_str("\n## Comparisons\n");
    r.push_str(&sentences.join("\n"));
    let nu = eta.0 / 3.0;
    let vmax = a["groups"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|g| g["diffusion"]["drag"]["value"].as_f64())
        .fold(0.0f64, f64::max)
        * force;
    let re = 3.0 * vmax * 3.0 / eta.0;
    r.push_str(&format!(
        "\n\n## Reading the comparison\n- Hasimoto's formula is evaluated at R = 3 σ. The LJ wall keeps beads at r ≳ 3 σ (V = kT at r ≈ 3.0), but the surface friction acts on every bead with r − R < r_c, i.e. in the shell 3 < r < 4: a no-slip marble can behave like a larger sphere. The last column inverts Eq. 22 in marble's frame (below) for the no-slip radius R_h that each measured D implies; R_h > 3 means more friction than a no-slip sphere of radius 3, not a slip surface. A sphere's R_h must not depend on L, which is the test of the frame conversion.\n- Frame of Eq. 22: Hasimoto's velocity is relative to the zero-volume-flux frame (the sphere's interior included) and his force is balanced by a mean pressure gradient that also acts on the sphere's volume; marble measures the drift relative to the solvent's mean velocity with −F/N_s on each bead. Converting gives D_rel = D_Hasimoto/(1 − φ)², φ = (4π/3)(R/L)³ (derivation in `marble_analysis::theory::hasimoto_relative`): +19 % at L = 11, +8.8 % at L = 14, +4.0 % at L = 18, +2.9 % at L = 20. The column 'Hasimoto ÷ (1 − φ)²' is that value; in large boxes the two agree.\n- Time scales: the Green–Kubo window is [t_c, 2t_c] and the MSD fit [t_min, 4t_min] (25–50 τ and 25–100 τ by default); the viscous time R²/ν = {:.0} τ and the box time L²/(4πν) = {:.0} τ (main box) set where the running integral levels off.\n- The largest drift speed V = F·D is {vmax:.3} σ/τ (the colloid's thermal speed √(kT/M) is 0.054 σ/τ) and the largest drift Reynolds number ρVR/η is {re:.2}.\n",
        9.0 / nu,
        l_main * l_main / (4.0 * std::f64::consts::PI * nu),
    ));
    // The hydrodynamic tail that GK and MSD add beyond their window, per box.
    let mut tails: Vec<(f64, f64)> = a["groups"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|g| {
            Some((
                g["params"]["box_length"].as_f64()?,
                g["green_kubo_tail_added"].as_f64()?,
            ))
        })
        .collect();
    tails.sort_by(|x, y| x.0.total_cmp(&y.0));
    tails.dedup_by(|x, y| x.0 == y.0);
    if tails.iter().any(|t| t.1 > 0.0) {
        r.push_str(&format!(
            "- Tail beyond the window: in a periodic box the slow shear modes keep the Green–Kubo integral rising past 2t_c (decay time L²/(4π²ν)). GK and MSD add the rest of the integral from those modes with the measured η (`marble_analysis::theory::vacf_tail_integral`; `analyze --no-tail-correction` leaves it out); averaged over the GK window it is {} σ²/τ. Uncorrected, a window [25, 50] τ loses 7 % of D at L = 18 and 10 % at L = 20.\n",
            tails
                .iter()
                .map(|(l, t)| format!("{t:.5} at L = {l}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    r.push_str("\n\n## Figures (analysis/)\n- `vacf.svg` (Fig. 2), `msd.svg` (Fig. 3), `diffusion_vs_gamma.svg` (Fig. 4), `diffusion_vs_box.svg` (Fig. 5); tables `summary.csv`, `vacf.csv`, `msd.csv`, `green_kubo.csv`.\n");
    r
}
