//! `marble sweep`: a grid of scenes run on this machine, with resume, then one analysis.

use super::common::{bad_input, read_viscosity, Failure, Signals};
use crate::plan::{absolute, write_plan, write_slurm, PlanFile, SlurmOptions};
use marble_analysis::study::{load_plan, parse_grid, Plan};
use marble_analysis::AnalysisResult;
use marble_core::run::RunStatus;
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
    /// Who runs the plan: `local` (this machine's cores, then the analysis), `slurm` (writes
    /// DIR/submit.sh: a job array over the unfinished runs and the analysis after it) or `row`
    /// (writes DIR/workflow.toml and a row workspace).
    #[arg(long, default_value = "local", value_parser = ["local", "slurm", "row"])]
    pub backend: String,
    /// Slurm partition of the jobs (--backend slurm).
    #[arg(long)]
    pub partition: Option<String>,
    /// Cores per run (--backend slurm): each task runs with --threads $SLURM_CPUS_PER_TASK.
    #[arg(long, default_value_t = 2, allow_negative_numbers = true)]
    pub cpus_per_task: usize,
    /// Time limit per run (--backend slurm), e.g. 04:00:00; a run stopped by it continues from
    /// its checkpoint when the array is submitted again.
    #[arg(long)]
    pub time: Option<String>,
    /// Submit DIR/submit.sh with sbatch and print the job ids (--backend slurm).
    #[arg(long)]
    pub submit: bool,
    /// Print how far each run of the study in DIR has got (done / partial / not started), the
    /// core-hours used and an estimate of what is left; runs nothing.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "grid", "plan"])]
    pub status: Option<PathBuf>,
    /// Run the plan already written in DIR (DIR/plan.json) on this machine, then analyze it.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "grid"])]
    pub plan: Option<PathBuf>,
    /// With --plan: the names of runs the caller expects in the plan (a workflow tool's
    /// directory list); each must be one of the plan's runs.
    #[arg(long, num_args = 1.., requires = "plan", hide = true)]
    pub runs: Vec<String>,
    /// With --plan: run nothing and write no plan; analyse the plan only once every run has
    /// finished, and then write the empty file `analyzed` in every run directory (the product
    /// of the row workflow's `analyze` action); with runs left, say which and exit 0.
    #[arg(long, requires = "plan", hide = true)]
    pub if_finished: bool,
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    if let Some(0) = args.jobs {
        return Err(bad_input("--jobs 0: must be a whole number ≥ 1"));
    }
    if let Some(dir) = &args.status {
        return print_status(dir);
    }
    if let Some(dir) = &args.plan {
        let plan = PlanFile::read(dir).map_err(bad_input)?;
        if let Some(r) = args
            .runs
            .iter()
            .find(|r| !plan.runs.iter().any(|p| &&p.name == r))
        {
            return Err(bad_input(format!(
                "--runs {r}: not a run of the plan in {}",
                dir.display()
            )));
        }
        if args.if_finished {
            return analyze_if_finished(dir, &plan, &args.runs);
        }
        let eta = plan.viscosity.as_deref().map(read_viscosity).transpose()?;
        run_and_analyze(
            &plan.plans,
            dir,
            args.jobs,
            eta,
            plan.viscosity.as_deref(),
            marble_analysis::diffusion::Options::default(),
            args.quiet,
        )?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut plan = match &args.file {
        Some(f) => load_plan(f).map_err(bad_input)?,
        None => Plan::default(),
    };
    plan.base.extend(args.sets);
    for g in &args.grid {
        plan.grid.push(parse_grid(g).map_err(bad_input)?);
    }
    if args.cpus_per_task == 0 {
        return Err(bad_input("--cpus-per-task 0: must be a whole number ≥ 1"));
    }
    if args.backend != "slurm" && (args.submit || args.partition.is_some() || args.time.is_some()) {
        return Err(bad_input(format!(
            "--submit, --partition and --time are for --backend slurm (this is --backend {})",
            args.backend
        )));
    }
    let eta = args.viscosity.as_deref().map(read_viscosity).transpose()?;
    match args.backend.as_str() {
        "slurm" => {
            let written =
                write_plan(&[plan], &args.out, args.viscosity.as_deref()).map_err(sweep_failure)?;
            let marble = std::env::current_exe()
                .map_err(|e| Failure(1, format!("cannot find the marble binary: {e}")))?;
            let opts = SlurmOptions {
                partition: args.partition.clone(),
                cpus_per_task: args.cpus_per_task,
                time: args.time.clone(),
            };
            let n = write_slurm(&args.out, &written, &opts, &marble).map_err(|e| Failure(1, e))?;
            let submit = absolute(&args.out).join("submit.sh");
            println!(
                "plan of {} runs in {} ({n} not finished); submit with: {}",
                written.runs.len(),
                args.out.display(),
                submit.display()
            );
            if args.submit {
                let out = std::process::Command::new("bash")
                    .arg(&submit)
                    .output()
                    .map_err(|e| Failure(1, format!("{}: cannot run: {e}", submit.display())))?;
                if !out.status.success() {
                    return Err(Failure(
                        1,
                        format!(
                            "{}: sbatch failed: {}",
                            submit.display(),
                            String::from_utf8_lossy(&out.stderr).trim()
                        ),
                    ));
                }
                print!("{}", String::from_utf8_lossy(&out.stdout));
            }
            Ok(ExitCode::SUCCESS)
        }
        "row" => {
            let written =
                write_plan(&[plan], &args.out, args.viscosity.as_deref()).map_err(sweep_failure)?;
            let marble = std::env::current_exe()
                .map_err(|e| Failure(1, format!("cannot find the marble binary: {e}")))?;
            crate::plan::write_row(&args.out, &written, args.cpus_per_task, &marble)
                .map_err(|e| Failure(1, e))?;
            println!(
                "plan of {} runs in {} with a row workflow; run it with: cd {} && row submit",
                written.runs.len(),
                args.out.display(),
                args.out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        _ => run_and_analyze(
            &[plan],
            &args.out,
            args.jobs,
            eta,
            args.viscosity.as_deref(),
            marble_analysis::diffusion::Options::default(),
            args.quiet,
        )
        .map(|_| ExitCode::SUCCESS),
    }
}

/// `sweep --plan DIR --if-finished` (the row workflow's `analyze` action): runs nothing and
/// writes no plan. While a run of the plan is not finished (by the runner's own test, so that
/// nothing the runner would still run counts as done), it says which, failed ones marked, and
/// exits 0. Otherwise, under the lock of DIR/analysis (a second such job waits for the first),
/// it analyses every run into DIR/analysis as `sweep --plan` does and writes the empty file
/// `analyzed` in every run directory, unless the directories `runs` (row's job) all hold it
/// already and the analysis exists: then there is nothing to do.
fn analyze_if_finished(dir: &Path, plan: &PlanFile, runs: &[String]) -> Result<ExitCode, Failure> {
    let scenes = plan.scenes().map_err(bad_input)?;
    let dirs: Vec<PathBuf> = plan.runs.iter().map(|r| dir.join(&r.dir)).collect();
    let left: Vec<String> = plan
        .runs
        .iter()
        .zip(&scenes)
        .zip(&dirs)
        .filter(|((_, sc), d)| !crate::sweep::finished(d, sc))
        .map(|((r, sc), d)| match marble_core::run::status(d, sc) {
            marble_core::run::RunStatus::Failed(e) => format!("{} (failed: {e})", r.name),
            _ => r.name.clone(),
        })
        .collect();
    if !left.is_empty() {
        eprintln!(
            "marble: the analysis of {} waits for {} of {} runs that have not finished ({}); it runs when they have",
            dir.display(),
            left.len(),
            plan.runs.len(),
            left.join(", ")
        );
        return Ok(ExitCode::SUCCESS);
    }
    let adir = dir.join("analysis");
    let lock = marble_core::run::lock_file(&adir).map_err(|e| Failure(1, e.to_string()))?;
    // Waits for another analysis of the study; a file system without locks goes on unguarded.
    let _held = lock.lock().is_ok();
    let named = |r: &&crate::plan::PlannedRun| runs.is_empty() || runs.contains(&r.name);
    if adir.join("analysis.json").exists()
        && plan
            .runs
            .iter()
            .filter(named)
            .all(|r| dir.join(&r.dir).join("analyzed").exists())
    {
        println!("analysis in {}: already made of every run", adir.display());
        return Ok(ExitCode::SUCCESS);
    }
    let eta = plan.viscosity.as_deref().map(read_viscosity).transpose()?;
    analyze_dirs(
        &dirs,
        dir,
        eta,
        marble_analysis::diffusion::Options::default(),
    )?;
    for d in &dirs {
        let p = d.join("analyzed");
        std::fs::write(&p, b"").map_err(|e| Failure(1, format!("{}: {e}", p.display())))?;
    }
    Ok(ExitCode::SUCCESS)
}

pub fn sweep_failure(e: crate::sweep::SweepError) -> Failure {
    if e.is_input() {
        bad_input(e.to_string())
    } else {
        Failure(1, e.to_string())
    }
}

/// `marble sweep --status DIR`: one line per run and the totals.
fn print_status(dir: &Path) -> Result<ExitCode, Failure> {
    let rows = crate::plan::status(dir).map_err(bad_input)?;
    let width = rows.iter().map(|r| r.name.len()).max().unwrap_or(3).max(3);
    println!(
        "{:width$}  {:<22}  {:>13}  core-h",
        "run", "status", "steps"
    );
    let (mut done, mut partial, mut fresh, mut failed) = (0, 0, 0, 0);
    let mut used = 0.0;
    let mut left_bead_steps = 0.0;
    let costs: Vec<f64> = rows.iter().filter_map(|r| r.cost).collect();
    for r in &rows {
        let st = match &r.status {
            RunStatus::Finished(_) => {
                done += 1;
                "done".to_string()
            }
            RunStatus::Partial { checkpoint, .. } => {
                partial += 1;
                if *checkpoint {
                    "running or partial".into()
                } else {
                    "partial, no checkpoint".into()
                }
            }
            RunStatus::NotStarted => {
                fresh += 1;
                "not started".into()
            }
            RunStatus::Failed(_) => {
                failed += 1;
                "FAILED".into()
            }
        };
        used += r.core_seconds.unwrap_or(0.0);
        if !matches!(r.status, RunStatus::Finished(_)) {
            left_bead_steps += (r.total - r.step.min(r.total)) as f64 * r.beads as f64;
        }
        println!(
            "{:width$}  {st:<22}  {:>13}  {}",
            r.name,
            format!("{}/{}", r.step, r.total),
            r.core_seconds
                .map_or("-".to_string(), |c| format!("{:.3}", c / 3600.0))
        );
        if let RunStatus::Failed(e) = &r.status {
            println!("{:width$}  error: {e}", "");
        }
    }
    let left = if costs.is_empty() {
        "unknown until a run has written its summary".to_string()
    } else {
        // Core-seconds per bead-step of the runs so far: their mean (what the study has cost
        // on this machine as it was loaded) and the fastest run's (an unloaded machine).
        let mean = costs.iter().sum::<f64>() / costs.len() as f64;
        let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
        format!(
            "about {:.2} core-hours left at the runs' mean rate so far ({:.2} at the fastest run's)",
            left_bead_steps * mean / 3600.0,
            left_bead_steps * best / 3600.0
        )
    };
    println!(
        "total: {} runs: {done} done, {partial} running or partial, {fresh} not started, {failed} failed; {:.3} core-hours used; {left}",
        rows.len(),
        used / 3600.0
    );
    Ok(ExitCode::SUCCESS)
}

/// Writes the plan (OUT/plan.json and every run's scene.toml), runs it (into OUT/runs), then analyzes every run into OUT/analysis with the
/// estimators' `options` and η and its source if given (else the paper's); returns the
/// analysis and the run directories.
#[allow(clippy::too_many_arguments)]
pub fn run_and_analyze(
    plans: &[Plan],
    out: &Path,
    jobs: Option<usize>,
    eta: Option<(f64, String)>,
    viscosity_file: Option<&Path>,
    options: marble_analysis::diffusion::Options,
    quiet: bool,
) -> Result<(AnalysisResult, Vec<PathBuf>), Failure> {
    write_plan(plans, out, viscosity_file).map_err(sweep_failure)?;
    let signals = Signals::register();
    let queue: Vec<(&Plan, &Path)> = plans.iter().map(|p| (p, out)).collect();
    let dirs = run_queue(&queue, jobs, quiet, &signals, out)?;
    let result = analyze_dirs(&dirs, out, eta, options)?;
    Ok((result, dirs))
}

/// [`crate::sweep::run_plans`] with the CLI's failures: bad input exits 2, a failed run 1, and
/// a signal 130 (SIGINT) or 143 (SIGTERM) with how to continue the study in `study`.
///
/// # Errors
/// As above.
pub fn run_queue(
    queue: &[(&Plan, &Path)],
    jobs: Option<usize>,
    quiet: bool,
    signals: &Signals,
    study: &Path,
) -> Result<Vec<PathBuf>, Failure> {
    let (dirs, interrupted) =
        crate::sweep::run_plans(queue, jobs, quiet, signals.stop.clone()).map_err(sweep_failure)?;
    if interrupted {
        return Err(Failure(
            signals.exit_code(),
            format!(
                "interrupted; run the same command again to continue ({})",
                study.display()
            ),
        ));
    }
    Ok(dirs)
}

/// Analyses finished run directories into `out/analysis` (η from `eta` when given), printing
/// where the analysis went and each group's warnings.
///
/// # Errors
/// A run directory cannot be read, or the analysis fails.
pub fn analyze_dirs(
    dirs: &[PathBuf],
    out: &Path,
    eta: Option<(f64, String)>,
    options: marble_analysis::diffusion::Options,
) -> Result<AnalysisResult, Failure> {
    let adir = out.join("analysis");
    let result = analyze_into(dirs, &adir, eta, options)?;
    println!(
        "{} runs in {}; analysis in {}",
        dirs.len(),
        out.join("runs").display(),
        adir.display()
    );
    print_warnings(&result);
    Ok(result)
}

/// Analyses finished run directories into `adir` (η from `eta` when given), printing nothing.
///
/// # Errors
/// A run directory cannot be read, or the analysis fails.
pub fn analyze_into(
    dirs: &[PathBuf],
    adir: &Path,
    eta: Option<(f64, String)>,
    options: marble_analysis::diffusion::Options,
) -> Result<AnalysisResult, Failure> {
    let mut settings = marble_analysis::Settings {
        options,
        ..Default::default()
    };
    if let Some((e, src)) = eta {
        settings.eta = e;
        settings.eta_source = src;
        settings.eta_stated = true;
    }
    // One trajectory per colloid (a run of several gives several, with the centre of mass
    // of them all on the first), as `marble analyze` reads them.
    let mut trs = Vec::new();
    for d in dirs {
        let foreign = marble_analysis::input::Foreign::default();
        trs.extend(marble_analysis::input::load_all(d, &[], &foreign).map_err(|e| Failure(1, e))?);
    }
    marble_analysis::analyze(&trs, &settings, adir).map_err(|e| Failure(1, e))
}

/// Each group's warnings, one line each on stderr.
pub fn print_warnings(result: &AnalysisResult) {
    for g in &result.groups {
        for w in &g.warnings {
            let box_ = match g.params.box_lengths {
                Some(sides) => format!("box {}", marble_core::scene::show_box(sides)),
                None => format!("L = {}", g.params.box_length),
            };
            eprintln!("marble: warning: γ = {}, {box_}: {w}", g.params.gamma);
        }
    }
}
