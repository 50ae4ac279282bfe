//! `marble`: the command line of the marble toolkit. Glue over marble-core (simulation) and
//! marble-analysis (analysis); it owns all terminal output. This file parses the arguments
//! and dispatches; each command lives in its module under `cmd/`.

use clap::{Parser, Subcommand};
use cmd::common::{bad_input, load_scene, pool, positive_arg, Failure, SceneArgs};
// For the bench module.
use cmd::common::progress_bar;
use marble_core::run;
use std::path::PathBuf;
use std::process::ExitCode;

mod bench;
mod cmd;
mod sweep;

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

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write a run directory (scene.toml, frames.mtrj, summary.json).
    Simulate(cmd::simulate::Args),
    /// Print the built-in scene as TOML, every key with its default, unit and meaning.
    Scene(cmd::scene::Args),
    /// Run a grid of scenes (sweep file and/or --grid KEY=V1,V2,...), resumable, then analyze.
    Sweep(cmd::sweep::Args),
    /// The paper's study: viscosity, D against γ (Fig. 4) and L (Fig. 5), figures and REPORT.md.
    Reproduce(cmd::reproduce::Args),
    /// Physics acceptance (long): drag D at γ = 5 against Hasimoto, the three methods against
    /// each other, D decreasing with γ (0, 5, 20), D(L) against Hasimoto; PASS/FAIL lines and
    /// DIR/VALIDATION.md, exit code 1 if a check fails. Resumable like `sweep`. About 45 min
    /// on 2 cores with the defaults.
    Validate(cmd::validate::Args),
    /// Measure the solvent's shear viscosity two ways (periodic shear at two amplitudes,
    /// Green–Kubo on the pressure tensor); writes DIR/viscosity.json.
    Viscosity(cmd::viscosity::Args),
    /// Export a run: snapshots as GSD (HOOMD) or extended XYZ, the colloid table as CSV or Parquet.
    Export(cmd::export::Args),
    /// Diffusion three ways (Green–Kubo, MSD, drag) with errors, Hasimoto, tables and figures.
    Analyze(cmd::analyze::Args),
    /// Throughput of whole steps (no frames written); the last line is particle-steps/s.
    Bench {
        #[command(flatten)]
        scene: SceneArgs,
        /// Timed steps.
        #[arg(long, default_value_t = 300)]
        steps: u64,
        /// Untimed warm-up steps.
        #[arg(long, default_value_t = 50)]
        warmup: u64,
        /// Print a JSON line before the bare number.
        #[arg(long)]
        json: bool,
        /// The matrix: L = 20 and 40, solvent and colloid, 1 and N threads (N = --threads, 2).
        #[arg(long, conflicts_with_all = ["vs_lammps", "accuracy"])]
        matrix: bool,
        /// Side by side with LAMMPS dpd/tstat on the same fluid (interleaved runs, medians);
        /// both run 2000 timed steps after 500 warm-up (bench.sh's lengths) unless --steps or
        /// --warmup are given; the last line is the ratio marble/LAMMPS at the largest thread count.
        #[arg(long, conflicts_with = "accuracy")]
        vs_lammps: bool,
        /// Directory of the LAMMPS bench.sh (default $MARBLE_LAMMPS_BENCH or ../shared/bench/lammps).
        #[arg(long, value_name = "DIR")]
        lammps_dir: Option<PathBuf>,
        /// Interleaved repetitions for --vs-lammps.
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Run time against error for dt = 0.005…0.05 and both integrators (several minutes);
        /// writes OUT/accuracy.{csv,parquet,svg}.
        #[arg(long)]
        accuracy: bool,
        /// Output directory of --accuracy.
        #[arg(long, default_value = "marble-accuracy")]
        out: PathBuf,
        /// Length of each temperature run of --accuracy (τ).
        #[arg(long, default_value_t = 100.0)]
        tau_temperature: f64,
        /// Length of each colloid diffusion run of --accuracy (τ).
        #[arg(long, default_value_t = 1000.0)]
        tau_diffusion: f64,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn dispatch(cmd: Command) -> Result<ExitCode, Failure> {
    match cmd {
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Scene(a) => cmd::scene::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Validate(a) => cmd::validate::run(a),
        Command::Viscosity(a) => cmd::viscosity::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::Bench {
            scene,
            steps,
            warmup,
            json,
            matrix,
            vs_lammps,
            lammps_dir,
            reps,
            accuracy,
            out,
            tau_temperature,
            tau_diffusion,
            quiet,
        } => {
            if steps == 0 {
                return Err(bad_input("--steps 0: must be a whole number ≥ 1"));
            }
            if matrix {
                bench::matrix(&load_scene(&scene)?, scene.threads, steps, warmup, json)
            } else if vs_lammps {
                if reps == 0 {
                    return Err(bad_input("--reps 0: must be a whole number ≥ 1"));
                }
                // Both codes run the same steps: LAMMPS' bench.sh lengths (2000 timed after 500
                // warm-up) unless --steps or --warmup were given.
                bench::vs_lammps(
                    &load_scene(&scene)?,
                    scene.threads,
                    if steps == 300 { 2000 } else { steps },
                    if warmup == 50 { 500 } else { warmup },
                    reps,
                    lammps_dir.as_deref(),
                )
            } else if accuracy {
                positive_arg("--tau-temperature", tau_temperature)?;
                positive_arg("--tau-diffusion", tau_diffusion)?;
                if tau_diffusion < 100.0 {
                    return Err(bad_input(format!(
                        "--tau-diffusion {tau_diffusion}: must be at least 100 τ (5 blocks of ≥ 20 τ for the MSD fit to 20 τ)"
                    )));
                }
                let threads = pool(scene.threads)?.current_num_threads();
                bench::accuracy(
                    &load_scene(&scene)?,
                    &bench::AccuracyOptions {
                        out,
                        tau_temperature,
                        tau_diffusion,
                        threads,
                        quiet,
                    },
                )
            } else {
                bench(&scene, steps, warmup, json)
            }
        }
    }
}

fn bench(args: &SceneArgs, steps: u64, warmup: u64, json: bool) -> Result<ExitCode, Failure> {
    if steps == 0 {
        return Err(bad_input("--steps 0: must be a whole number ≥ 1"));
    }
    let scene = load_scene(args)?;
    let pool = pool(args.threads)?;
    let threads = pool.current_num_threads();
    let (secs, pss) = pool
        .install(|| run::bench(&scene, warmup, steps))
        .map_err(|e| Failure(1, e.to_string()))?;
    let n = scene.n_solvent();
    if json {
        println!(
            "{}",
            serde_json::json!({
                "box_length": scene.box_length, "n_solvent": n, "colloid": scene.colloid.is_some(),
                "threads": threads, "steps": steps, "seconds": secs, "particle_steps_per_second": pss
            })
        );
    } else {
        println!(
            "L = {} σ, {} beads{}, {} threads: {} steps in {:.3} s = {:.3} ms/step",
            scene.box_length,
            n,
            if scene.colloid.is_some() {
                " + colloid"
            } else {
                ""
            },
            threads,
            steps,
            secs,
            1e3 * secs / steps as f64
        );
    }
    println!("{pss:.6e}");
    Ok(ExitCode::SUCCESS)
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
