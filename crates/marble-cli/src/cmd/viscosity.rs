//! `marble viscosity`: the solvent's shear viscosity (the method is
//! `marble_analysis::viscosity_study`); this command supplies threads, progress and output.

use super::common::{bad_input, pool, positive_arg, progress_bar, Failure};
use marble_analysis::viscosity_study::{self as study, MeasureError};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "marble-viscosity")]
    pub out: PathBuf,
    /// Scene overrides (the defaults: pure solvent, box.length = 10, 20000 steps per run).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Shear force amplitudes A (ε/σ); two or more check linear response.
    #[arg(long, value_delimiter = ',', default_values_t = study::DEFAULT_AMPLITUDES)]
    pub amplitudes: Vec<f64>,
    /// Green–Kubo cut-off t_c (τ): η averages the running integral over [t_c, 2 t_c].
    #[arg(long, default_value_t = study::DEFAULT_GK_CUTOFF)]
    pub gk_cutoff: f64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    /// The defaults in `out` with the scene overrides `sets` (how `reproduce` and `validate`
    /// measure η).
    pub fn defaults(out: &Path, sets: Vec<String>, quiet: bool) -> Args {
        Args {
            out: out.to_path_buf(),
            sets,
            threads: None,
            amplitudes: study::DEFAULT_AMPLITUDES.to_vec(),
            gk_cutoff: study::DEFAULT_GK_CUTOFF,
            quiet,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    positive_arg("--gk-cutoff", args.gk_cutoff)?;
    for a in &args.amplitudes {
        positive_arg("--amplitudes", *a)?;
    }
    let plan = study::plan(&args.sets, &args.amplitudes, args.gk_cutoff).map_err(bad_input)?;
    let pool = pool(args.threads)?;
    let bar = progress_bar(
        plan.total_steps(),
        "viscosity [{elapsed_precise}] {wide_bar} {pos}/{len} steps  ETA {eta}",
        args.quiet,
    );
    let result = pool
        .install(|| plan.measure(&mut |d| bar.inc(d)))
        .map_err(|e| match e {
            MeasureError::Scene(e) => bad_input(e),
            MeasureError::Step(e) => Failure(1, e.to_string()),
        })?;
    bar.finish_and_clear();
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| Failure(1, format!("{}: {e}", out.display())))?;
    let path = out.join("viscosity.json");
    result.write(&path).map_err(|e| Failure(1, e))?;
    let f =
        |value: f64, stderr: Option<f64>| format!("{value:.4} ± {:.4}", stderr.unwrap_or(f64::NAN));
    for a in &args.amplitudes {
        if let Some(e) = result
            .methods
            .sinusoidal_shear
            .amplitudes
            .get(&format!("A={a}"))
        {
            println!("periodic shear, A = {a}: η = {}", f(e.value, e.stderr));
        }
    }
    let gk = &result.methods.green_kubo;
    println!(
        "Green–Kubo (t_c = {} τ): η = {}",
        args.gk_cutoff,
        f(gk.value, gk.stderr)
    );
    println!(
        "combined: η = {} m/(στ)  (paper: 1.23 ± 0.01; kinetic theory: 0.90) → {}",
        f(result.eta.value, result.eta.stderr),
        path.display()
    );
    Ok(ExitCode::SUCCESS)
}
