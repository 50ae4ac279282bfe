//! `marble viscosity`: the solvent's shear viscosity η₀ = η(k → 0) (the method is
//! `marble_analysis::viscosity_study`); this command supplies threads, progress and output.

use super::common::{bad_input, pool, positive_arg, progress_bar, Failure, Signals};
use marble_analysis::viscosity_study::{self as study, MeasureError, Wave};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "marble-viscosity")]
    pub out: PathBuf,
    /// Scene overrides (the defaults: pure solvent, at least 10000 production steps per shear
    /// run; box.length and solvent.shear_* are set per run).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Worker threads (default: the CPUs this process may use: its affinity mask and cgroup CPU quota, e.g. a Slurm allocation or `taskset`).
    #[arg(long, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Flow wavelengths of the k → 0 fit: L:n (a cube of side L σ, mode n; k = 2πn/L) or
    /// LxxLyxLz:n (a box elongated along the shear axis z, e.g. 8x8x40:1; k = 2πn/L_z).
    #[arg(long, value_delimiter = ',', default_values_t = study::DEFAULT_WAVES)]
    pub waves: Vec<Wave>,
    /// Peak shear rates γ̇ = k u₀ (1/τ), one run each per wave; two or more check linear
    /// response.
    #[arg(long, value_delimiter = ',', default_values_t = study::DEFAULT_SHEAR_RATES)]
    pub shear_rates: Vec<f64>,
    /// Green–Kubo cut-off t_c (τ): η averages the running integral over [t_c, 2 t_c].
    #[arg(long, allow_negative_numbers = true, default_value_t = study::DEFAULT_GK_CUTOFF)]
    pub gk_cutoff: f64,
    /// Steps of the equilibrium (Green–Kubo) run, in the smallest box of --waves.
    #[arg(long, allow_negative_numbers = true, default_value_t = study::DEFAULT_GK_STEPS)]
    pub gk_steps: u64,
    /// Instead of measuring, merge these viscosity.json files of parts of one study (e.g.
    /// different --waves run side by side) into OUT/viscosity.json.
    #[arg(long, value_delimiter = ',', value_name = "FILE")]
    pub combine: Vec<PathBuf>,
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
            waves: study::DEFAULT_WAVES.to_vec(),
            shear_rates: study::DEFAULT_SHEAR_RATES.to_vec(),
            gk_cutoff: study::DEFAULT_GK_CUTOFF,
            gk_steps: study::DEFAULT_GK_STEPS,
            combine: Vec::new(),
            quiet,
        }
    }
}

/// `value ± error` with the value to the error's first significant digit (two when that digit
/// is 1 or 2).
pub fn with_error(value: f64, stderr: Option<f64>) -> String {
    match stderr {
        Some(e) if e > 0.0 && e.is_finite() && value.is_finite() => {
            let mag = e.log10().floor();
            let lead = e / 10f64.powf(mag);
            let digits = if lead < 2.95 { 1.0 - mag } else { -mag };
            let d = digits.max(0.0) as usize;
            format!("{value:.d$} ± {e:.d$}")
        }
        _ => format!("{value:.4} ± ?"),
    }
}

/// The measurement, stopped by SIGINT or SIGTERM at its next progress report ([`run_until`]).
pub fn run(args: Args) -> Result<ExitCode, Failure> {
    run_until(args, Some(&Signals::register()))
}

/// Unwinds a measurement out of its progress callback when a signal has asked to stop
/// (`std::panic::resume_unwind` does not run the panic hook, so nothing is printed).
struct Interrupted;

/// [`run`], ending with `signals`' exit code and the line "interrupted; OUT/viscosity.json was
/// not written …" at the first progress report after SIGINT or SIGTERM. viscosity.json is
/// written only when every run has finished; until then each run checkpoints under
/// OUT/restart/ (`ViscosityPlan::measure`), so the same command continues a stopped
/// measurement from its last checkpoints, and removes them once viscosity.json is written.
/// Several measurements may run at once on threads of one process: each one stops and returns
/// its own error.
pub fn run_until(args: Args, signals: Option<&Signals>) -> Result<ExitCode, Failure> {
    if !args.combine.is_empty() {
        let parts = args
            .combine
            .iter()
            .map(|p| study::read_viscosity(p))
            .collect::<Result<Vec<_>, _>>()
            .map_err(bad_input)?;
        let result = study::merge(&parts).map_err(bad_input)?;
        return report(&args.out, &result);
    }
    positive_arg("--gk-cutoff", args.gk_cutoff)?;
    for a in &args.shear_rates {
        positive_arg("--shear-rates", *a)?;
    }
    let plan = study::plan(
        &args.sets,
        &args.waves,
        &args.shear_rates,
        args.gk_cutoff,
        args.gk_steps,
    )
    .map_err(bad_input)?;
    let pool = pool(args.threads)?;
    let bar = progress_bar(
        plan.total_steps(),
        "viscosity [{elapsed_precise}] {wide_bar} {pos}/{len} steps  ETA {eta}",
        args.quiet,
    );
    let measured = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        pool.install(|| {
            let mut first = true;
            plan.measure(Some(&args.out), &mut |d| {
                if signals.is_some_and(|s| s.stop.load(std::sync::atomic::Ordering::Relaxed)) {
                    std::panic::resume_unwind(Box::new(Interrupted));
                }
                // The first report of a continued measurement holds the steps done before
                // (of a fresh one, its first 100): the rate and ETA count from there.
                if std::mem::take(&mut first) {
                    bar.skip(d);
                } else {
                    bar.inc(d);
                }
            })
        })
    }));
    bar.finish_and_clear();
    let result = match measured {
        Ok(r) => r.map_err(|e| match e {
            MeasureError::Scene(e) => bad_input(e),
            MeasureError::Step(e) => Failure(1, e.to_string()),
            MeasureError::Restart(e) => Failure(1, e),
            MeasureError::Refused(e) => bad_input(format!(
                "{e} (or remove {} to start the whole measurement afresh)",
                args.out.join(study::RESTART_DIR).display()
            )),
        })?,
        Err(p) if p.is::<Interrupted>() => {
            let code = signals.map_or(130, |s| s.exit_code());
            return Err(Failure(
                code,
                format!(
                    "interrupted; {} was not written; the same command continues the runs from their checkpoints in {}",
                    args.out.join("viscosity.json").display(),
                    args.out.join(study::RESTART_DIR).display()
                ),
            ));
        }
        Err(p) => std::panic::resume_unwind(p),
    };
    let code = report(&args.out, &result)?;
    // The result is written: the runs' restart files are not needed any more (a file that
    // cannot be removed is only worth a warning now).
    if let Err(e) = plan.remove_restart(&args.out) {
        eprintln!(
            "warning: {e} (the restart files of a finished measurement; remove them by hand)"
        );
    }
    Ok(code)
}

/// Writes `out/viscosity.json` and prints per-k η, the fit, the checks and η₀, holding
/// stdout's lock so that two measurements finishing at once print their lines apart.
fn report(out: &Path, result: &study::ViscosityResult) -> Result<ExitCode, Failure> {
    let _lines = std::io::stdout().lock();
    std::fs::create_dir_all(out).map_err(|e| Failure(1, format!("{}: {e}", out.display())))?;
    let path = out.join("viscosity.json");
    result.write(&path).map_err(|e| Failure(1, e))?;
    let f = |v: &study::Value| with_error(v.value, v.stderr);
    for w in &result.wavelengths {
        let per: Vec<String> = w
            .amplitudes
            .iter()
            .map(|a| {
                format!(
                    "γ̇ = {} (A = {:.4}): {}",
                    a.shear_rate,
                    a.amplitude,
                    f(&a.eta)
                )
            })
            .collect();
        let z = w
            .linear_response_z
            .map(|z| format!(", differ by {z:.1}σ"))
            .unwrap_or_default();
        println!(
            "k = {:.3} /σ ({}, n = {}): η(k) = {} m/(στ)  [{}{z}]",
            w.k,
            box_label(w.length, w.transverse),
            w.mode,
            f(&w.eta),
            per.join("; ")
        );
    }
    if let Some(fit) = &result.k_fit {
        let chi = fit
            .chi2_dof
            .map(|c| format!(", χ²/dof = {c:.2}"))
            .unwrap_or_default();
        println!(
            "fit η(k) = η₀(1 − c k²): η₀ = {} m/(στ), c = {} σ²{chi}",
            f(&fit.eta0),
            f(&fit.c)
        );
    }
    if let Some(m) = &result.equilibrium_mode {
        println!(
            "thermal check ({}, k = {:.3} /σ): ⟨u₀²⟩ = {:.3e} ± {:.1e}, 2kT/M = {:.3e}; error of ⟨u₀⟩ {:.1e} by blocks, {:.1e} thermal",
            box_label(m.length, m.transverse),
            m.k,
            m.variance.value,
            m.variance.stderr.unwrap_or(f64::NAN),
            m.expected_variance,
            m.mean.stderr.unwrap_or(f64::NAN),
            m.thermal_stderr
        );
    }
    let gk = &result.methods.green_kubo;
    if result.scene.steps_per_run > 0 {
        println!(
            "Green–Kubo ({}, {} steps, plateau [{}, {}] τ): η = {} m/(στ)",
            box_label(result.scene.box_length, result.scene.transverse),
            result.scene.steps_per_run,
            gk.window[0],
            gk.window[1],
            with_error(gk.value, gk.stderr)
        );
    } else {
        println!("Green–Kubo: not run (--gk-steps 0)");
    }
    if result.scene.colloids > 0 {
        println!(
            "η_eff(k → 0) = {} m/(στ) of the suspension ({} colloids, mass density {:.4} m/σ³) → {}",
            f(&result.eta),
            result.scene.colloids,
            result.scene.mass_density.unwrap_or(f64::NAN),
            path.display()
        );
    } else {
        println!(
            "η₀ = {} m/(στ)  (paper: 1.23 ± 0.01; kinetic theory: 0.90) → {}",
            f(&result.eta),
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// "L = 10" for a cube, "box 8 × 8 × 40" for an elongated box.
fn box_label(length: f64, transverse: Option<[f64; 2]>) -> String {
    match transverse {
        Some([x, y]) => format!("box {x} × {y} × {length}"),
        None => format!("L = {length}"),
    }
}
