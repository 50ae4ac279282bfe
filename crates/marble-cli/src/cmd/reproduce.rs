//! `marble reproduce`: the paper's study (plan: `marble_analysis::study::reproduce_plan`,
//! report: `marble_analysis::report`); this command runs it and writes the files.

use super::common::{bad_input, read_viscosity, Failure, Signals};
use super::{sweep, viscosity};
use marble_analysis::acceptance::{self, Criteria};
use marble_analysis::report::{points_markdown, reproduce_markdown, WallTimes};
use marble_analysis::result::AnalysisResult;
use marble_analysis::study::{
    expand, reproduce_plan, Plan, Point, PointRecord, Profile, ReproducePlan,
};
use marble_core::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// quick: L = 14 (and 11, 18), 3 seeds × 1000 τ per point, 17–34 min on 2 cores;
    /// paper: L = 20 (and 11, 14, 30), 8 seeds × 3000 τ per point, F = 6 (and F = 3 at
    /// γ = 0), for errors ≤ 5 %: 2.3·10¹¹ particle-steps, about 8.5 h on 2 cores, run point
    /// by point, each point analysed into OUT/points/<point>/ when its seeds finish, so that
    /// it can be stopped (Ctrl-C) and continued over several days, also on another machine
    /// from a copy of OUT without its runs; smoke: the paper profile's pipeline at L = 11
    /// (and 12), γ = 0, 5, 20, 2 seeds × 90 τ, in half a minute on 2 cores: a check that a
    /// machine runs it, not a measurement. All Shardlow at dt = 0.03.
    #[arg(long, default_value = "quick", value_parser = ["quick", "paper", "smoke"])]
    pub profile: String,
    /// Output directory.
    #[arg(long, default_value = "marble-reproduce")]
    pub out: PathBuf,
    /// Run nothing: write REPORT.md for what is finished so far. quick: the seeds finished
    /// (every run of seeds 1…k); paper: the points finished (OUT/points/), its acceptance
    /// verdict once every point is.
    #[arg(long)]
    pub report_only: bool,
    /// paper and smoke profiles: analyse every kept point again whose runs are all here and
    /// finished (with this marble, whose analysis may measure more than the one that kept
    /// it), then report; runs nothing. A point whose runs are not here is left as kept.
    #[arg(long, conflicts_with = "report_only")]
    pub reanalyze: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Checks that the viscosity in `path` (a study's own, kept from an earlier invocation) was
/// measured on this study's solvent with its integrator and time step: η enters every
/// comparison with theory.
///
/// # Errors
/// A key differs (a one-line error naming the file, the key and both values).
fn same_solvent(path: &Path, plan: &ReproducePlan) -> Result<(), Failure> {
    let v = marble_analysis::viscosity_study::read_viscosity(path).map_err(bad_input)?;
    let sc = plan.study.scene().map_err(bad_input)?;
    let r = &v.scene;
    let numbers = [
        ("solvent.density", r.density, sc.density),
        ("solvent.gamma", r.gamma, sc.solvent_gamma),
        ("solvent.cutoff", r.cutoff, sc.cutoff),
        ("run.kT", r.kt, sc.kt),
        ("run.dt", r.dt, sc.dt),
    ];
    let differs = numbers
        .iter()
        .find(|(_, a, b)| a != b)
        .map(|(k, a, b)| (k.to_string(), format!("{a}"), format!("{b}")))
        .or_else(|| {
            r.integrator
                .as_deref()
                .filter(|i| *i != sc.integrator.name())
                .map(|i| {
                    (
                        "run.integrator".into(),
                        i.to_string(),
                        sc.integrator.name().into(),
                    )
                })
        });
    match differs {
        None => Ok(()),
        Some((k, a, b)) => Err(bad_input(format!(
            "{}: measured with {k} = {a}, and this study runs {k} = {b}; remove {} to measure it again, or use another --out",
            path.display(),
            path.parent().unwrap_or(path).display()
        ))),
    }
}

/// The directories of a plan's runs under `out` with their scenes.
fn run_dirs(plans: &[Plan], out: &Path) -> Result<Vec<(PathBuf, Scene)>, Failure> {
    let mut dirs = Vec::new();
    for p in plans {
        for (name, sets) in expand(p) {
            let sc = Scene::builtin()
                .with_overrides(&sets)
                .map_err(|e| bad_input(format!("sweep run {name}: {e}")))?;
            let name = if name.is_empty() { "run".into() } else { name };
            dirs.push((out.join("runs").join(name), sc));
        }
    }
    Ok(dirs)
}

/// How many seeds (1, 2, … in order) have every run finished, in every directory of the study.
fn finished_seeds(plan: &ReproducePlan, out: &Path) -> Result<usize, Failure> {
    for k in 1..=plan.study.seeds {
        let cut = plan.at_seeds(k);
        for r in cut.rounds() {
            for (dir, sc) in run_dirs(&r.plans, &out.join(&r.dir))? {
                if !crate::sweep::finished(&dir, &sc) {
                    return Ok(k - 1);
                }
            }
        }
    }
    Ok(plan.study.seeds)
}

/// The plan of each directory of `runs` (directory, plan; in order), so that `marble sweep
/// --status` of a directory shows its runs.
fn write_plans<'a>(
    runs: impl IntoIterator<Item = (&'a str, &'a Plan)>,
    out: &Path,
) -> Result<(), Failure> {
    let mut by_dir: Vec<(&str, Vec<Plan>)> = Vec::new();
    for (d, p) in runs {
        match by_dir.iter_mut().find(|(x, _)| *x == d) {
            Some((_, plans)) => plans.push(p.clone()),
            None => by_dir.push((d, vec![p.clone()])),
        }
    }
    for (d, plans) in &by_dir {
        crate::plan::write_plan(plans, &out.join(d), None).map_err(|e| bad_input(e.to_string()))?;
    }
    Ok(())
}

/// Writes OUT/acceptance.json.
fn write_acceptance(out: &Path, acc: &acceptance::Acceptance) -> Result<(), Failure> {
    let json = out.join("acceptance.json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(acc).unwrap_or_default() + "\n",
    )
    .map_err(|e| Failure(1, format!("{}: {e}", json.display())))
}

/// Runs every round of the plan (the quick profile's study and its further forces) on this
/// machine's cores as one queue, longest first; finished runs are skipped, interrupted ones
/// continue from their checkpoints.
fn run_rounds(plan: &ReproducePlan, out: &Path, quiet: bool) -> Result<(), Failure> {
    let rounds = plan.rounds();
    // Every directory's plan first, so that `marble sweep --status` shows the whole study.
    write_plans(
        rounds
            .iter()
            .flat_map(|r| r.plans.iter().map(move |p| (r.dir.as_str(), p))),
        out,
    )?;
    let signals = Signals::register();
    let dirs: Vec<PathBuf> = rounds.iter().map(|r| out.join(&r.dir)).collect();
    let queue: Vec<(&Plan, &Path)> = rounds
        .iter()
        .zip(&dirs)
        .flat_map(|(r, d)| r.plans.iter().map(move |p| (p, d.as_path())))
        .collect();
    sweep::run_queue(&queue, None, quiet, &signals, out)?;
    Ok(())
}

/// The runs' own wall times (s), from their summaries.
fn run_seconds(runs: &Path) -> f64 {
    std::fs::read_dir(runs)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| marble_core::run::RunSummary::read(&e.path()).ok())
        .map(|s| s.wall_seconds)
        .sum()
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let started = std::time::Instant::now();
    let profile = Profile::from_name(&args.profile).ok_or_else(|| {
        bad_input(format!(
            "--profile {}: must be quick, paper or smoke",
            args.profile
        ))
    })?;
    let plan = reproduce_plan(profile);
    if args.reanalyze && !plan.by_point {
        return Err(bad_input(format!(
            "--reanalyze: the {} profile analyses its finished runs again at every invocation; it is for the paper and smoke profiles, which keep their points",
            profile.name()
        )));
    }
    let out = &args.out;
    // 1. Viscosity of the solvent with the same integrator and dt (everything is compared
    // with Hasimoto through η).
    let vdir = out.join("viscosity");
    if !vdir.join("viscosity.json").exists() && !args.report_only && !args.reanalyze {
        let mut v = viscosity::Args::defaults(&vdir, plan.viscosity_overrides(), args.quiet);
        v.waves = plan.viscosity_waves.clone();
        v.gk_steps = plan.viscosity_gk_steps;
        viscosity::run(v)?;
    }
    let eta = read_viscosity(&vdir.join("viscosity.json"))?;
    same_solvent(&vdir.join("viscosity.json"), &plan)?;
    let crit = Criteria::committed();
    let options = match profile {
        Profile::Paper | Profile::Smoke => super::validate::analysis_options(&crit)?,
        Profile::Quick => marble_analysis::diffusion::Options::default(),
    };
    if plan.by_point {
        return by_point(&plan, out, &args, eta, options, &crit, started);
    }
    // 2. The drag study (and the further forces), round by round, then its analysis with
    // `marble analyze`'s defaults (the quick profile; the paper profile runs point by point,
    // with the acceptance file's estimators, and its checks are judged on it).
    let plan = if args.report_only {
        let k = finished_seeds(&plan, out)?;
        if k == 0 {
            return Err(bad_input(format!(
                "--report-only: {} has no seed with every run finished yet (run `marble reproduce --profile {}` to start or continue it)",
                out.display(),
                args.profile
            )));
        }
        plan.at_seeds(k)
    } else {
        run_rounds(&plan, out, args.quiet)?;
        plan
    };
    let analyse = |dir: &str| -> Result<_, Failure> {
        let d = out.join(dir);
        let dirs: Vec<PathBuf> = run_dirs(&plan.plans_in(dir), &d)?
            .into_iter()
            .map(|x| x.0)
            .collect();
        sweep::analyze_dirs(&dirs, &d, Some(eta.clone()), options)
    };
    let mut further = Vec::new();
    for (f, _) in &plan.linear_response {
        further.push((*f, analyse(&ReproducePlan::force_dir(*f))?));
    }
    let result = analyse("")?;
    let scene = plan.study.scene().map_err(bad_input)?;
    let report = reproduce_markdown(
        &plan,
        &scene,
        &result,
        &further,
        None,
        WallTimes {
            invocation: started.elapsed().as_secs_f64(),
            // A re-invocation that only re-analyses finished runs is fast.
            runs: run_seconds(&out.join("runs"))
                + plan
                    .linear_response
                    .iter()
                    .map(|(f, _)| run_seconds(&out.join(ReproducePlan::force_dir(*f)).join("runs")))
                    .sum::<f64>(),
        },
    );
    let path = out.join("REPORT.md");
    std::fs::write(&path, report).map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    println!("report: {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// A finished point of a study run point by point: its record and its analysis.
struct Kept {
    point: Point,
    record: PointRecord,
    analysis: AnalysisResult,
}

/// The points of `plan` kept under `out`, in the plan's order, each checked against this
/// invocation before anything runs: its record's plan is the point's, and its analysis is one
/// group at the point's γ, L and F, made with this study's η and estimators. A kept point
/// that fails a check is refused with one line naming its directory (remove it to run the
/// point again), never merged or run over.
fn kept_points(
    plan: &ReproducePlan,
    out: &Path,
    eta: &(f64, String),
    options: &marble_analysis::diffusion::Options,
) -> Result<Vec<Kept>, Failure> {
    let mut kept = Vec::new();
    for point in plan.points() {
        let Some(record) = PointRecord::read(out, &point).map_err(bad_input)? else {
            continue;
        };
        let pdir = PointRecord::dir(out, &point);
        let refuse = |why: String| {
            bad_input(format!(
                "{}: {why}; remove that directory to run the point again",
                pdir.display()
            ))
        };
        let path = pdir.join("analysis").join("analysis.json");
        let analysis = AnalysisResult::read(&path).map_err(&refuse)?;
        let [g] = analysis.groups.as_slice() else {
            return Err(refuse(format!(
                "analysis/analysis.json holds {} groups, not the point's one",
                analysis.groups.len()
            )));
        };
        let (p, st) = (&g.params, &analysis.settings);
        if (p.gamma, p.box_length, p.external_force)
            != (point.gamma, point.box_length, [point.force, 0.0, 0.0])
        {
            return Err(refuse(format!(
                "analysis/analysis.json is the analysis of γ = {}, L = {}, F = {:?}, not of the point",
                p.gamma, p.box_length, p.external_force
            )));
        }
        if st.eta != eta.0 {
            return Err(refuse(format!(
                "analysed with η = {}, but this study's viscosity is η = {} ({})",
                st.eta, eta.0, eta.1
            )));
        }
        let theirs = (
            st.gk_cutoff,
            st.msd_t_min,
            st.drag_transient,
            st.blocks,
            st.tail_correction,
            st.gk_cutoff_auto,
            st.msd_t_min_auto,
        );
        let ours = (
            options.gk_cutoff,
            options.msd_t_min,
            options.drag_transient,
            options.blocks,
            options.tail_correction,
            options.gk_cutoff_auto,
            options.msd_t_min_auto,
        );
        if theirs != ours {
            return Err(refuse(format!(
                "analysed with other estimators (gk_cutoff, msd_t_min, drag_transient, blocks, tail_correction, auto windows: {theirs:?}) than this study's ({ours:?})"
            )));
        }
        kept.push(Kept {
            point,
            record,
            analysis,
        });
    }
    Ok(kept)
}

/// Runs a point's unfinished runs (finished ones are skipped, interrupted ones continue from
/// their checkpoints), then keeps the point: its analysis in `OUT/points/<point>/analysis/`
/// and its record `point.json`, written last and atomically (a point is finished when its
/// record exists).
fn run_point(
    point: &Point,
    profile: Profile,
    out: &Path,
    quiet: bool,
    signals: &Signals,
    eta: &(f64, String),
    options: marble_analysis::diffusion::Options,
) -> Result<(), Failure> {
    let runs = out.join(&point.dir);
    let dirs = sweep::run_queue(&[(&point.plan, runs.as_path())], None, quiet, signals, out)?;
    let pdir = PointRecord::dir(out, point);
    let analysis = sweep::analyze_into(&dirs, &pdir.join("analysis"), Some(eta.clone()), options)?;
    sweep::print_warnings(&analysis);
    // A temperature that is not a finite number is kept as none (JSON has no NaN, and a
    // record that did not read back would keep the point pending for ever).
    let finite = |t: Option<(f64, f64)>| t.filter(|(v, e)| v.is_finite() && e.is_finite());
    let temperatures: Vec<_> = super::validate::group_temperatures(&dirs, &analysis)?
        .into_iter()
        .map(|mut t| {
            t.translational = finite(t.translational);
            t.rotational = finite(t.rotational);
            t
        })
        .collect();
    let summaries: Vec<_> = dirs
        .iter()
        .filter_map(|d| marble_core::run::RunSummary::read(d).ok())
        .collect();
    let record = PointRecord {
        name: point.name.clone(),
        profile: profile.name().into(),
        base: point.plan.base.clone(),
        grid: point.plan.grid.clone(),
        marble: crate::VERSION.into(),
        wall_seconds: summaries.iter().map(|s| s.wall_seconds).sum(),
        // Summaries written before marble added up core-seconds hold none: the last
        // invocation's wall time × threads then, as `sweep --status` counts it.
        core_seconds: summaries
            .iter()
            .map(|s| s.core_seconds.max(s.wall_seconds * s.threads as f64))
            .sum(),
        temperatures,
    };
    let path = pdir.join("point.json");
    let json = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
    marble_core::run::write_atomically(&path, json.as_bytes())
        .map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    if !quiet {
        println!(
            "point {} finished: {} runs, {:.0} s of runs; kept in {}",
            point.name,
            dirs.len(),
            record.wall_seconds,
            pdir.display()
        );
    }
    Ok(())
}

/// `marble reproduce` of a plan run point by point (the paper profile): the kept points are
/// checked, every pending point is run and kept in turn, and after each (or at once, with
/// none pending or `--report-only`) the kept points are reported ([`report_points`]).
fn by_point(
    plan: &ReproducePlan,
    out: &Path,
    args: &Args,
    eta: (f64, String),
    options: marble_analysis::diffusion::Options,
    crit: &Criteria,
    started: std::time::Instant,
) -> Result<ExitCode, Failure> {
    let points = plan.points();
    let kept = kept_points(plan, out, &eta, &options)?;
    let pending: Vec<(usize, &Point)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| !kept.iter().any(|k| k.point.name == p.name))
        .collect();
    let report = || report_points(plan, out, &eta, &options, crit, started);
    if args.reanalyze {
        let signals = Signals::register();
        for k in &kept {
            let p = &k.point;
            let runs = run_dirs(std::slice::from_ref(&p.plan), &out.join(&p.dir))?;
            if runs.iter().all(|(d, sc)| crate::sweep::finished(d, sc)) {
                run_point(p, plan.profile, out, true, &signals, &eta, options)?;
                if !args.quiet {
                    println!(
                        "point {}: analysed again from its {} runs",
                        p.name,
                        runs.len()
                    );
                }
            } else if !args.quiet {
                println!(
                    "point {}: not all of its runs are in {}; left as it was kept",
                    p.name,
                    out.join(&p.dir).join("runs").display()
                );
            }
        }
        return report();
    }
    if args.report_only || pending.is_empty() {
        return report();
    }
    // The pending points' plans, so that `marble sweep --status` shows what is left (a kept
    // point has no runs here).
    write_plans(pending.iter().map(|(_, p)| (p.dir.as_str(), &p.plan)), out)?;
    let signals = Signals::register();
    let mut code = ExitCode::SUCCESS;
    for (k, point) in pending {
        if !args.quiet {
            println!(
                "point {} of {}: {} ({} runs)",
                k + 1,
                points.len(),
                point.name,
                plan.study.seeds
            );
        }
        run_point(
            point,
            plan.profile,
            out,
            args.quiet,
            &signals,
            &eta,
            options,
        )?;
        // After every point, so that a study stopped later has reported what it kept.
        code = report()?;
    }
    Ok(code)
}

/// Merges the points kept under `out` into one result (OUT/analysis/: analysis.json and the
/// figures across points), judges the acceptance file's checks on it once every point is
/// kept (OUT/acceptance.json), and writes OUT/REPORT.md.
fn report_points(
    plan: &ReproducePlan,
    out: &Path,
    eta: &(f64, String),
    options: &marble_analysis::diffusion::Options,
    crit: &Criteria,
    started: std::time::Instant,
) -> Result<ExitCode, Failure> {
    let points = plan.points();
    let kept = kept_points(plan, out, eta, options)?;
    let main: Vec<AnalysisResult> = kept
        .iter()
        .filter(|k| k.point.dir.is_empty())
        .map(|k| k.analysis.clone())
        .collect();
    if main.is_empty() {
        return Err(bad_input(format!(
            "{} has no finished point of the study yet (run `marble reproduce --profile {} --out {}` to start or continue it)",
            out.display(),
            plan.profile.name(),
            out.display()
        )));
    }
    let merge = |parts: &[AnalysisResult]| {
        AnalysisResult::merge(parts)
            .map_err(|e| Failure(1, format!("{}: {e}", out.join("points").display())))
    };
    let mut result = merge(&main)?;
    // Every kept point was analysed with this η (kept_points); its source is this study's.
    result.settings.eta_source = eta.1.clone();
    let mut further = Vec::new();
    for (f, _) in &plan.linear_response {
        let dir = ReproducePlan::force_dir(*f);
        let parts: Vec<AnalysisResult> = kept
            .iter()
            .filter(|k| k.point.dir == dir)
            .map(|k| k.analysis.clone())
            .collect();
        if !parts.is_empty() {
            let mut r = merge(&parts)?;
            r.settings.eta_source = eta.1.clone();
            further.push((*f, r));
        }
    }
    let adir = out.join("analysis");
    std::fs::create_dir_all(&adir).map_err(|e| Failure(1, format!("{}: {e}", adir.display())))?;
    result
        .write(&adir.join("analysis.json"))
        .map_err(|e| Failure(1, e))?;
    marble_analysis::figures_of(&adir, &result).map_err(|e| Failure(1, e))?;
    let scene = plan.study.scene().map_err(bad_input)?;
    let acceptance = if kept.len() == points.len() {
        let temperatures: Vec<_> = kept
            .iter()
            .filter(|k| k.point.dir.is_empty())
            .flat_map(|k| k.record.temperatures.iter().cloned())
            .collect();
        let more = acceptance::Further {
            linear_response: further.clone(),
            linear_response_gamma: crit.paper.forces_gamma,
            ..Default::default()
        };
        let surface_range = scene.colloid.as_ref().map_or(0.0, |c| c.coupling_cutoff);
        let acc = acceptance::evaluate(
            &result,
            &plan.study,
            surface_range,
            crit,
            &temperatures,
            &more,
            &[],
        )
        .map_err(|e| Failure(1, e))?;
        write_acceptance(out, &acc)?;
        println!(
            "acceptance: {} of {} checks failed",
            acc.failed(),
            acc.checks.len()
        );
        Some(acc)
    } else {
        println!(
            "acceptance: judged when every point is finished ({} of {} are)",
            kept.len(),
            points.len()
        );
        None
    };
    let mut report = reproduce_markdown(
        plan,
        &scene,
        &result,
        &further,
        acceptance.as_ref(),
        WallTimes {
            invocation: started.elapsed().as_secs_f64(),
            runs: kept.iter().map(|k| k.record.wall_seconds).sum(),
        },
    );
    let finished: Vec<(&Point, Option<&PointRecord>)> = points
        .iter()
        .map(|p| {
            (
                p,
                kept.iter()
                    .find(|k| k.point.name == p.name)
                    .map(|k| &k.record),
            )
        })
        .collect();
    report.push_str(&points_markdown(plan.profile, &finished));
    let path = out.join("REPORT.md");
    std::fs::write(&path, report).map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    println!("report: {}", path.display());
    Ok(ExitCode::SUCCESS)
}
