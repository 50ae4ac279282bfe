//! `marble validate`: the physics acceptance of the paper's study (plan:
//! `marble_analysis::study::validate_plan`, checks: `marble_analysis::acceptance`, text:
//! `marble_analysis::report::validation_markdown`); this command runs it, prints the PASS/FAIL
//! lines and writes VALIDATION.md and validation.json. Exit code 1 if a check fails.

use super::common::{bad_input, positive_arg, read_viscosity, Failure};
use super::{sweep, viscosity};
use marble_analysis::acceptance;
use marble_analysis::report::validation_markdown;
use marble_analysis::study::{validate_plan, ValidateOptions};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "marble-validate")]
    pub out: PathBuf,
    /// Box side for the γ series (σ).
    #[arg(long, default_value_t = 14.0)]
    pub box_length: f64,
    /// Further boxes at γ = 5 (σ), comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [11.0, 18.0])]
    pub boxes: Vec<f64>,
    /// Production time per run (τ, dt = 0.01).
    #[arg(long, default_value_t = 1500.0)]
    pub tau: f64,
    /// Independent seeds per point.
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Constant force on the colloid (ε/σ).
    #[arg(long, default_value_t = 3.0)]
    pub force: f64,
    /// A viscosity.json from `marble viscosity` (otherwise measured first, ~5 min).
    #[arg(long)]
    pub viscosity: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    /// The study's choices, checked.
    fn options(&self) -> Result<ValidateOptions, Failure> {
        positive_arg("--tau", self.tau)?;
        positive_arg("--force", self.force)?;
        positive_arg("--box-length", self.box_length)?;
        for &l in &self.boxes {
            positive_arg("--boxes", l)?;
        }
        if self.seeds < 2 {
            return Err(bad_input(format!(
                "--seeds {}: must be at least 2 (the error bars come from the spread between seeds)",
                self.seeds
            )));
        }
        Ok(ValidateOptions {
            box_length: self.box_length,
            boxes: self.boxes.clone(),
            tau: self.tau,
            seeds: self.seeds,
            force: self.force,
        })
    }
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let plan = validate_plan(&args.options()?);
    let eta = match &args.viscosity {
        Some(p) => read_viscosity(p)?,
        None => {
            let vdir = args.out.join("viscosity");
            if !vdir.join("viscosity.json").exists() {
                viscosity::run(viscosity::Args::defaults(&vdir, Vec::new(), args.quiet))?;
            }
            read_viscosity(&vdir.join("viscosity.json"))?
        }
    };
    let a = sweep::run_and_analyze(&plan.plans(), &args.out, None, Some(eta), args.quiet)?;
    let scene = plan.study.scene().map_err(bad_input)?;
    let surface_range = scene.colloid.as_ref().map_or(0.0, |c| c.coupling_cutoff);
    let acc = acceptance::evaluate(&a, &plan.study, surface_range).map_err(|e| Failure(1, e))?;
    let path = args.out.join("VALIDATION.md");
    std::fs::write(&path, validation_markdown(&plan, &acc))
        .map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    let json = args.out.join("validation.json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(&acc).unwrap_or_default() + "\n",
    )
    .map_err(|e| Failure(1, format!("{}: {e}", json.display())))?;
    for c in &acc.checks {
        println!("{}", c.line());
    }
    for r in &acc.hydrodynamic_radii {
        println!("{}", r.line());
    }
    println!(
        "{} of {} checks failed; {}",
        acc.failed(),
        acc.checks.len(),
        path.display()
    );
    Ok(if acc.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
