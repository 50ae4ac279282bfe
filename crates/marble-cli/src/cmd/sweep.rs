//! `marble sweep`: a grid of scenes run on this machine, with resume, then one analysis.

use super::common::{bad_input, read_viscosity, Failure, Signals};
use marble_analysis::study::{load_plan, parse_grid, Plan};
use marble_analysis::AnalysisResult;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Sweep file: [base] dotted keys = values, [grid] dotted keys = arrays.
    pub file: Option<PathBuf>,
    /// A grid axis, e.g. --grid colloid.gamma=0,1,5 (repeatable; the grid is the product).
    #[arg(long = "grid", value_name = "KEY=V1,V2,...")]
    pub grid: Vec<String>,
    /// Override a key in every run.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Output directory (runs in DIR/runs, analysis in DIR/analysis).
    #[arg(long, default_value = "marble-sweep")]
    pub out: PathBuf,
    /// Runs in parallel (default: one per core, the cores shared out).
    #[arg(long, allow_negative_numbers = true)]
    pub jobs: Option<usize>,
    /// η for the analysis from a `marble viscosity` result.
    #[arg(long, value_name = "FILE")]
    pub viscosity: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let mut plan = match &args.file {
        Some(f) => load_plan(f).map_err(bad_input)?,
        None => Plan::default(),
    };
    plan.base.extend(args.sets);
    for g in &args.grid {
        plan.grid.push(parse_grid(g).map_err(bad_input)?);
    }
    if let Some(0) = args.jobs {
        return Err(bad_input("--jobs 0: must be a whole number ≥ 1"));
    }
    let eta = args.viscosity.map(|p| read_viscosity(&p)).transpose()?;
    run_and_analyze(
        &[plan],
        &args.out,
        args.jobs,
        eta,
        marble_analysis::diffusion::Options::default(),
        args.quiet,
    )
    .map(|_| ExitCode::SUCCESS)
}

/// Runs the plans (into OUT/runs), then analyzes every run into OUT/analysis with the
/// estimators' `options` and η and its source if given (else the paper's); returns the
/// analysis and the run directories.
pub fn run_and_analyze(
    plans: &[Plan],
    out: &Path,
    jobs: Option<usize>,
    eta: Option<(f64, String)>,
    options: marble_analysis::diffusion::Options,
    quiet: bool,
) -> Result<(AnalysisResult, Vec<PathBuf>), Failure> {
    let signals = Signals::register();
    let mut dirs = Vec::new();
    for plan in plans {
        let (d, interrupted) = crate::sweep::run_plan(plan, out, jobs, quiet, signals.stop.clone())
            .map_err(|e| {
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
    let mut settings = marble_analysis::Settings {
        options,
        ..Default::default()
    };
    if let Some((e, src)) = eta {
        settings.eta = e;
        settings.eta_source = src;
        settings.eta_stated = true;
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
    for g in &result.groups {
        for w in &g.warnings {
            eprintln!(
                "marble: warning: γ = {}, L = {}: {w}",
                g.params.gamma, g.params.box_length
            );
        }
    }
    Ok((result, dirs))
}
