//! `marble validate`: the physics acceptance of the paper's study (plan:
//! `marble_analysis::study::validate_plan`, checks: `marble_analysis::acceptance`, text:
//! `marble_analysis::report::validation_markdown`); this command runs it, prints the PASS/FAIL
//! lines and writes VALIDATION.md and validation.json. Exit code 1 if a check fails.

use super::common::{bad_input, positive_arg, read_viscosity, Failure};
use super::{sweep, viscosity};
use marble_analysis::acceptance::{self, Criteria, GroupTemperatures};
use marble_analysis::report::validation_markdown;
use marble_analysis::study::{validate_plan, ValidateOptions};
use marble_core::run::RunSummary;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "marble-validate")]
    pub out: PathBuf,
    /// Box side for the γ series (σ).
    #[arg(long, allow_negative_numbers = true, default_value_t = 14.0)]
    pub box_length: f64,
    /// Further boxes at γ = 5 (σ), comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [11.0, 18.0])]
    pub boxes: Vec<f64>,
    /// Production time per run (τ; the steps follow from --dt, default the built-in 0.01).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1500.0)]
    pub tau: f64,
    /// Independent seeds per point.
    #[arg(long, allow_negative_numbers = true, default_value_t = 3)]
    pub seeds: usize,
    /// Constant force on the colloid (ε/σ).
    #[arg(long, allow_negative_numbers = true, default_value_t = 3.0)]
    pub force: f64,
    /// Further forces at γ = 5 in the main box, for the linear-response check (ε/σ), comma
    /// separated.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [1.5, 6.0])]
    pub forces: Vec<f64>,
    /// Integrator of the drag study (velocity-verlet or shardlow; default the built-in
    /// scene's). The viscosity it measures uses the same.
    #[arg(long)]
    pub integrator: Option<String>,
    /// Time step of the drag study (τ; default the built-in scene's 0.01).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Leave out the time-step study of data/acceptance.toml [time_steps] (about 40 minutes
    /// on 2 cores); dt_convergence is then listed as not evaluated.
    #[arg(long)]
    pub skip_time_steps: bool,
    /// A viscosity.json from `marble viscosity` (otherwise measured first by its k → 0 study:
    /// about an hour of one core; see docs/viscosity.md).
    #[arg(long)]
    pub viscosity: Option<PathBuf>,
    /// The solvent viscosity η (m/(στ)) instead of a measurement, e.g. the paper's 1.23.
    #[arg(long, allow_negative_numbers = true, conflicts_with = "viscosity")]
    pub eta: Option<f64>,
    /// The reduced acceptance of data/acceptance.toml ([reduced]: small boxes, short runs,
    /// the checks its errors can resolve); overrides the study options.
    #[arg(long)]
    pub reduced: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// The acceptance of several colloids (data/acceptance-suspensions.toml) instead: each
    /// check's runs as resumable sweeps under OUT/<check>/<part>/, then PASS/FAIL lines,
    /// OUT/SUSPENSIONS.md and OUT/suspensions.json (the study options above do not apply).
    #[arg(long)]
    pub suspensions: bool,
    /// With --suspensions: the checks whose runs to run, comma separated (default all
    /// runnable ones: lattice_periodicity, lattice_periodicity_tethered,
    /// pair_mobility_reduced, hindered_settling, pair_mobility); the report judges every check
    /// whose runs are finished.
    #[arg(long, value_delimiter = ',', requires = "suspensions")]
    pub checks: Vec<String>,
    /// With --suspensions: judge the runs finished so far, run nothing.
    #[arg(long, requires = "suspensions")]
    pub report_only: bool,
    /// With --suspensions: runs in parallel (default one per core, the cores shared out).
    #[arg(long, requires = "suspensions")]
    pub jobs: Option<usize>,
}

impl Args {
    /// The study's choices, checked.
    fn options(&self) -> Result<ValidateOptions, Failure> {
        if self.reduced {
            let r = Criteria::committed().reduced;
            return Ok(ValidateOptions {
                box_length: r.box_length,
                boxes: r.boxes,
                tau: r.tau,
                seeds: r.seeds,
                force: r.force,
                forces: r.forces,
                integrator: None,
                dt: None,
                time_steps: None,
            });
        }
        for &f in &self.forces {
            positive_arg("--forces", f)?;
        }
        if let Some(dt) = self.dt {
            positive_arg("--dt", dt)?;
        }
        if let Some(i) = &self.integrator {
            i.parse::<marble_core::scene::Integrator>()
                .map_err(|e| bad_input(format!("--integrator {e}")))?;
        }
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
            forces: self.forces.clone(),
            integrator: self.integrator.clone(),
            dt: self.dt,
            time_steps: (!self.skip_time_steps).then(|| Criteria::committed().time_steps),
        })
    }

    /// The scene keys the drag study sets beyond the built-in scene's (integrator, dt): the
    /// viscosity is measured with them.
    fn integration(&self) -> Vec<String> {
        let mut sets = Vec::new();
        if let Some(i) = &self.integrator {
            sets.push(format!("run.integrator=\"{i}\""));
        }
        if let Some(dt) = self.dt {
            sets.push(format!("run.dt={dt:?}"));
        }
        sets
    }
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    if args.suspensions {
        if let Some(0) = args.jobs {
            return Err(bad_input("--jobs 0: must be a whole number ≥ 1"));
        }
        return super::suspensions::run(
            &args.out,
            &args.checks,
            args.report_only,
            args.jobs,
            args.quiet,
        );
    }
    let plan = validate_plan(&args.options()?);
    let eta = match (&args.viscosity, args.eta) {
        (_, Some(e)) => {
            positive_arg("--eta", e)?;
            (e, "--eta".to_string())
        }
        (Some(p), None) => read_viscosity(p)?,
        (None, None) => {
            let vdir = args.out.join("viscosity");
            if !vdir.join("viscosity.json").exists() {
                viscosity::run(viscosity::Args::defaults(
                    &vdir,
                    args.integration(),
                    args.quiet,
                ))?;
            }
            read_viscosity(&vdir.join("viscosity.json"))?
        }
    };
    let crit = Criteria::committed();
    let options = analysis_options(&crit)?;
    let study = |plans: &[marble_analysis::study::Plan],
                 dir: &std::path::Path,
                 options: marble_analysis::diffusion::Options| {
        sweep::run_and_analyze(
            plans,
            dir,
            None,
            Some(eta.clone()),
            args.viscosity.as_deref(),
            options,
            args.quiet,
        )
    };
    let (a, dirs) = study(&plan.plans(), &args.out, options)?;
    let temperatures = group_temperatures(&dirs, &a)?;
    let mut further = acceptance::Further::default();
    for (f, s) in &plan.linear_response {
        let (r, _) = study(&s.plans(), &args.out.join(format!("force-{f}")), options)?;
        further.linear_response.push((*f, r));
    }
    if let Some(t) = &plan.options.time_steps {
        // Fixed windows: only the time step differs between the runs of a series.
        let fixed = marble_analysis::diffusion::Options {
            gk_cutoff: t.gk_cutoff,
            msd_t_min: t.msd_t_min,
            gk_cutoff_auto: false,
            msd_t_min_auto: false,
            ..options
        };
        for series in &plan.time_steps {
            match study(&series.study.plans(), &args.out.join(&series.dir), fixed) {
                Ok((r, dirs)) => {
                    let temps = group_temperatures(&dirs, &r)?;
                    further.time_steps.extend(time_step_points(
                        &series.integrator,
                        series.dt,
                        &r,
                        &temps,
                    ));
                }
                // Interrupted (the same command continues), or bad input such as a directory
                // holding another scene: stop. A run that fails (blows up) fails its series.
                Err(Failure(code @ (2 | 130), e)) => return Err(Failure(code, e)),
                Err(Failure(_, e)) => {
                    further
                        .time_step_failures
                        .push((series.integrator.clone(), series.dt, e));
                }
            }
        }
    }
    let skip = if args.reduced {
        crit.reduced.skip.clone()
    } else {
        Vec::new()
    };
    let scene = plan.study.scene().map_err(bad_input)?;
    let surface_range = scene.colloid.as_ref().map_or(0.0, |c| c.coupling_cutoff);
    let acc = acceptance::evaluate(
        &a,
        &plan.study,
        surface_range,
        &crit,
        &temperatures,
        &further,
        &skip,
    )
    .map_err(|e| Failure(1, e))?;
    let path = args.out.join("VALIDATION.md");
    std::fs::write(&path, validation_markdown(&plan, &acc, &further))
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
    for n in &acc.not_evaluated {
        println!("NOT EVALUATED {n}");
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

/// The estimators of data/acceptance.toml's [analysis].
pub(super) fn analysis_options(
    crit: &Criteria,
) -> Result<marble_analysis::diffusion::Options, Failure> {
    let mut o = marble_analysis::diffusion::Options {
        tail_correction: crit.analysis.tail_correction,
        ..Default::default()
    };
    let window = |text: &str, name: &str| -> Result<(Option<f64>, bool), Failure> {
        if text == "auto" {
            return Ok((None, true));
        }
        text.parse::<f64>()
            .ok()
            .filter(|x| *x > 0.0)
            .map(|x| (Some(x), false))
            .ok_or_else(|| Failure(1, format!("data/acceptance.toml: [analysis] {name} = {text}: must be a time in τ or \"auto\"")))
    };
    let (gk, gk_auto) = window(&crit.analysis.gk_cutoff, "gk_cutoff")?;
    let (msd, msd_auto) = window(&crit.analysis.msd_t_min, "msd_t_min")?;
    o.gk_cutoff = gk.unwrap_or(o.gk_cutoff);
    o.msd_t_min = msd.unwrap_or(o.msd_t_min);
    o.gk_cutoff_auto = gk_auto;
    o.msd_t_min_auto = msd_auto;
    Ok(o)
}

/// The colloid's temperatures per (γ, L) group of the runs: the inverse-variance mean of the
/// runs' production averages (summary.json), with its error.
///
/// The translational one is taken about the run's drift ([`acceptance::temperature_about_drift`]),
/// with the scatter of the run's mean velocity, 6 D_lab/T, from the group's D in `a` (drag, else
/// Green–Kubo; D_lab = D (M_s/(M + M_s))², the colloid's share of the zero total momentum).
pub(super) fn group_temperatures(
    dirs: &[PathBuf],
    a: &marble_analysis::result::AnalysisResult,
) -> Result<Vec<GroupTemperatures>, Failure> {
    // Per group: its temperatures and the runs' (mean, stderr) of T_trans and T_rot.
    type Runs = Vec<(f64, f64)>;
    let mut out: Vec<(GroupTemperatures, Runs, Runs)> = Vec::new();
    for d in dirs {
        let summary = RunSummary::read(d).map_err(|e| Failure(1, e.to_string()))?;
        let scene =
            marble_core::run::resume_scene(d, &[]).map_err(|e| Failure(1, e.to_string()))?;
        let Some(c) = scene.colloid.as_ref() else {
            continue;
        };
        let key = (c.gamma, scene.cubic_length().unwrap_or(f64::NAN));
        let pos = match out
            .iter()
            .position(|(g, _, _)| (g.gamma, g.box_length) == key)
        {
            Some(p) => p,
            None => {
                out.push((
                    GroupTemperatures {
                        gamma: key.0,
                        box_length: key.1,
                        kt: scene.kt,
                        translational: None,
                        rotational: None,
                        rotation_free: c.gamma == 0.0
                            || c.coupling == marble_core::scene::Coupling::Central,
                    },
                    Vec::new(),
                    Vec::new(),
                ));
                out.len() - 1
            }
        };
        let t = &summary.temperature;
        if let Some(m) = &t.colloid_translational {
            // About the drift, relative to the solvent (acceptance::temperature_about_drift).
            let traj = marble_analysis::input::load(d, &[]).map_err(|e| Failure(1, e))?;
            let mean = traj
                .v
                .each_ref()
                .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64);
            let solvent_mass = summary.n_solvent as f64;
            let factor = (c.mass + solvent_mass) / solvent_mass;
            let d = a
                .groups
                .iter()
                .find(|g| g.params.gamma == key.0 && g.params.box_length == key.1)
                .map(|g| {
                    let m = &g.diffusion;
                    m.drag.as_ref().map_or(m.green_kubo.value, |d| d.value)
                })
                .filter(|d| d.is_finite() && *d > 0.0)
                .unwrap_or(0.0);
            let span = match (traj.t.first(), traj.t.last()) {
                (Some(t0), Some(t1)) if t1 > t0 => t1 - t0,
                _ => f64::INFINITY,
            };
            let mean_variance = 6.0 * d / (factor * factor) / span;
            out[pos].1.push((
                acceptance::temperature_about_drift(
                    m.mean,
                    mean,
                    mean_variance,
                    c.mass,
                    solvent_mass,
                ),
                m.stderr * factor,
            ));
        }
        if let Some(m) = &t.colloid_rotational {
            out[pos].2.push((m.mean, m.stderr));
        }
    }
    let pool = |x: &[(f64, f64)]| -> Option<(f64, f64)> {
        let est: Vec<marble_core::stats::Estimate> = x
            .iter()
            .map(|&(value, s)| marble_core::stats::Estimate {
                value,
                stderr: s.is_finite().then_some(s),
            })
            .collect();
        let e = marble_core::stats::inverse_variance_mean(&est);
        Some((e.value, e.stderr?)).filter(|p| p.0.is_finite())
    };
    Ok(out
        .into_iter()
        .map(|(mut g, tr, rot)| {
            g.translational = pool(&tr);
            g.rotational = pool(&rot);
            g
        })
        .collect())
}

/// The time-step study's points of one (integrator, dt) series: D by each method and the
/// colloid's temperatures per γ.
fn time_step_points(
    integrator: &str,
    dt: f64,
    a: &marble_analysis::result::AnalysisResult,
    temps: &[GroupTemperatures],
) -> Vec<acceptance::TimeStepPoint> {
    a.groups
        .iter()
        .map(|g| {
            let gamma = g.params.gamma;
            let t = temps.iter().find(|t| t.gamma == gamma);
            let mut values: Vec<(String, Option<(f64, f64)>)> =
                marble_analysis::result::Method::ALL
                    .iter()
                    .map(|&m| {
                        (
                            m.key().to_string(),
                            g.diffusion.get(m).and_then(|e| e.with_error()),
                        )
                    })
                    .collect();
            values.push(("T_trans".into(), t.and_then(|t| t.translational)));
            // Where no torque acts T_rot is not a temperature: the point does not list it.
            if !t.is_some_and(|t| t.rotation_free) {
                values.push(("T_rot".into(), t.and_then(|t| t.rotational)));
            }
            acceptance::TimeStepPoint {
                integrator: integrator.into(),
                dt,
                gamma,
                values,
            }
        })
        .collect()
}
