//! `marble validate --suspensions`: the acceptance of several colloids
//! (data/acceptance-suspensions.toml) — each check's runs as resumable sweeps under
//! `OUT/<check>/<part>/`, their analyses, and PASS/FAIL lines, `OUT/SUSPENSIONS.md` and
//! `OUT/suspensions.json`.

use super::common::{bad_input, Failure, Signals};
use super::sweep::{analyze_dirs, run_queue, sweep_failure};
use crate::plan::{planned_runs, write_plan};
use marble_analysis::dilute_viscosity as dilute;
use marble_analysis::report::with_error;
use marble_analysis::study::Plan;
use marble_analysis::suspension::{self, Check, Verdict, NOT_RUNNABLE, RUNNABLE};
use marble_analysis::viscosity_study::{self as vstudy, ViscosityResult};
use marble_core::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A part's D (value, stderr), or why it has none.
type PartValue = Result<(f64, f64), String>;

/// What `suspensions.json` holds.
#[derive(Serialize)]
struct Report {
    criteria_written: String,
    verdicts: Vec<Verdict>,
    /// dilute_viscosity, per γ whose runs have all finished.
    viscosity: Vec<dilute::Verdict>,
    /// Checks whose runs are not all finished: (check, part, finished, planned).
    pending: Vec<(String, String, usize, usize)>,
    not_evaluated: Vec<String>,
}

/// The checks named by `--checks` (all runnable ones when empty): the ones whose runs are run,
/// and whether dilute_viscosity is among them.
fn select(names: &[String]) -> Result<(Vec<Check>, bool), Failure> {
    let all = suspension::checks();
    if names.is_empty() {
        return Ok((all, true));
    }
    let mut out = Vec::new();
    let mut viscosity = false;
    for n in names {
        if n == dilute::ID {
            viscosity = true;
            continue;
        }
        if let Some((_, why)) = NOT_RUNNABLE.iter().find(|(id, _)| id == n) {
            return Err(bad_input(format!(
                "--checks {n}: planned but not runnable yet: {why}"
            )));
        }
        match all.iter().find(|c| c.id == n) {
            Some(c) => out.push(c.clone()),
            None => {
                return Err(bad_input(format!(
                "--checks {n}: not a check of data/acceptance-suspensions.toml; allowed: {}, {}",
                RUNNABLE.join(", "),
                dilute::ID
            )))
            }
        }
    }
    Ok((out, viscosity))
}

/// Runs every unfinished `marble viscosity` run of dilute_viscosity under `OUT/dilute_viscosity/`
/// (γ by γ; a run is finished when its `viscosity.json` exists), `jobs` at a time (default one
/// per core) with the cores shared out, as the sweeps run theirs: a run's result does not
/// depend on its thread count, and in `marble bench` two 1-thread runs at once made 11 % and
/// 14 % more particle-steps per second than one 2-thread run on the study's two larger boxes
/// (about as many on the smallest). A signal stops every run in progress before it writes its
/// viscosity.json; each continues from its checkpoints (`marble viscosity`) the next time.
fn run_dilute(
    out: &Path,
    jobs: Option<usize>,
    quiet: bool,
    signals: &Signals,
) -> Result<(), Failure> {
    let runs = dilute::runs();
    let todo: Vec<_> = runs
        .iter()
        .filter(|r| {
            !out.join(dilute::ID)
                .join(r.dir())
                .join("viscosity.json")
                .is_file()
        })
        .collect();
    let (jobs, threads) = crate::sweep::share_cores(jobs, todo.len());
    let next = AtomicUsize::new(0);
    let completed = AtomicUsize::new(0);
    let failure: Mutex<Option<Failure>> = Mutex::new(None);
    let failed = || failure.lock().unwrap_or_else(|e| e.into_inner()).is_some();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= todo.len() || signals.stop.load(Ordering::Relaxed) || failed() {
                    return;
                }
                let r = todo[i];
                let dir = out.join(dilute::ID).join(r.dir());
                if !quiet {
                    println!(
                        "{}: run {} of {} left: {}",
                        dilute::ID,
                        i + 1,
                        todo.len(),
                        dir.display()
                    );
                }
                let args = super::viscosity::Args {
                    out: dir.clone(),
                    sets: r.sets(),
                    threads: Some(threads),
                    waves: vec![r.lattice.wave()],
                    shear_rates: r.shear_rates.clone(),
                    gk_cutoff: vstudy::DEFAULT_GK_CUTOFF,
                    gk_steps: 0,
                    combine: Vec::new(),
                    // Bars of runs side by side would overwrite each other.
                    quiet: quiet || jobs > 1,
                };
                match super::viscosity::run_until(args, Some(signals)) {
                    Ok(_) => {
                        completed.fetch_add(1, Ordering::SeqCst);
                    }
                    // Stopped by a signal: reported once, below.
                    Err(_) if signals.stop.load(Ordering::Relaxed) => return,
                    Err(Failure(c, e)) => {
                        let mut f = failure.lock().unwrap_or_else(|e| e.into_inner());
                        // Named once: a run's own errors may begin with its directory.
                        let e = if e.starts_with(&dir.display().to_string()) {
                            e
                        } else {
                            format!("{}: {e}", dir.display())
                        };
                        f.get_or_insert(Failure(c, e));
                        return;
                    }
                }
            });
        }
    });
    if let Some(f) = failure.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(f);
    }
    if completed.load(Ordering::SeqCst) < todo.len() {
        // Only a signal leaves runs undone without a failure.
        return Err(Failure(
            signals.exit_code(),
            format!(
                "interrupted; the runs in progress were not finished; the same command continues them from their last checkpoints ({})",
                out.display()
            ),
        ));
    }
    Ok(())
}

/// dilute_viscosity judged for each γ whose runs have all finished; the others' progress.
fn judge_dilute(out: &Path, report: &mut Report) {
    let runs = dilute::runs();
    for gamma in dilute::GAMMAS {
        let mine: Vec<_> = runs.iter().filter(|r| r.gamma == gamma).collect();
        let path = |r: &dilute::Run| out.join(dilute::ID).join(r.dir()).join("viscosity.json");
        let done = mine.iter().filter(|r| path(r).is_file()).count();
        let name = format!("gamma={gamma}");
        if done < mine.len() {
            report
                .pending
                .push((dilute::ID.into(), name, done, mine.len()));
            continue;
        }
        let judged = (|| -> Result<dilute::Verdict, String> {
            let mut points = Vec::new();
            let mut linear = Vec::new();
            for l in dilute::LATTICES {
                let results = mine
                    .iter()
                    .filter(|r| r.lattice == l)
                    .map(|r| vstudy::read_viscosity(&path(r)).map(|v| (r.seed, v)))
                    .collect::<Result<Vec<(u64, ViscosityResult)>, _>>()?;
                let all: Vec<ViscosityResult> = results.iter().map(|x| x.1.clone()).collect();
                let phi = l.volume_fraction();
                let k = l.wave().k();
                if let Some((seed, _)) = results
                    .iter()
                    .find(|(_, v)| v.wavelengths.iter().any(|w| (w.k - k).abs() > 1e-9 * k))
                {
                    return Err(format!(
                        "φ = {}, seed {seed}: its viscosity.json is not at k = {k:.6} of the box {} × {} × {} σ",
                        l.label,
                        l.spacing,
                        l.spacing,
                        4.0 * l.spacing
                    ));
                }
                points.push(
                    dilute::point(phi, &all, dilute::SHEAR_RATE)
                        .map_err(|e| format!("φ = {}: {e}", l.label))?,
                );
                if l.linear_response {
                    let first = std::slice::from_ref(&results[0].1);
                    let a = dilute::point(phi, first, dilute::SHEAR_RATE)?.eta_eff;
                    let b = dilute::point(phi, first, dilute::SHEAR_RATE_CHECK)?.eta_eff;
                    let ratio = b.0 / a.0;
                    linear.push((phi, ratio, ratio * (a.1 / a.0).hypot(b.1 / b.0)));
                }
            }
            dilute::judge(gamma, points, linear)
        })();
        match judged {
            Ok(v) => report.viscosity.push(v),
            Err(e) => report
                .not_evaluated
                .push(format!("{} (γ = {gamma}): {e}", dilute::ID)),
        }
    }
}

/// The run directories of one part's plan and how many of them hold a finished run.
fn part_runs(plan: &Plan, dir: &Path) -> Result<(Vec<PathBuf>, usize), Failure> {
    let mut dirs = Vec::new();
    let mut done = 0;
    for r in planned_runs(std::slice::from_ref(plan)) {
        let scene = Scene::builtin()
            .with_overrides(&r.sets)
            .map_err(|e| bad_input(format!("run {}: {e}", r.name)))?;
        let d = dir.join(&r.dir);
        if crate::sweep::finished(&d, &scene) {
            done += 1;
        }
        dirs.push(d);
    }
    Ok((dirs, done))
}

pub fn run(
    out: &Path,
    names: &[String],
    report_only: bool,
    jobs: Option<usize>,
    quiet: bool,
) -> Result<ExitCode, Failure> {
    let (checks, viscosity) = select(names)?;
    let part_dir =
        |c: &Check, p: &suspension::Part| out.join(p.shared.unwrap_or(c.id)).join(p.name);
    if !report_only {
        // A part shared by two checks is planned and queued once.
        let mut parts: Vec<(&Plan, PathBuf)> = Vec::new();
        for c in &checks {
            for p in &c.parts {
                let d = part_dir(c, p);
                if !parts.iter().any(|(_, q)| *q == d) {
                    write_plan(std::slice::from_ref(&p.plan), &d, None).map_err(sweep_failure)?;
                    parts.push((&p.plan, d));
                }
            }
        }
        let queue: Vec<(&Plan, &Path)> = parts.iter().map(|(p, d)| (*p, d.as_path())).collect();
        let signals = Signals::register();
        run_queue(&queue, jobs, quiet, &signals, out)?;
        if viscosity {
            run_dilute(out, jobs, quiet, &signals)?;
        }
    }
    let (written, _) = suspension::committed();
    let mut report = Report {
        criteria_written: written,
        verdicts: Vec::new(),
        viscosity: Vec::new(),
        pending: Vec::new(),
        not_evaluated: NOT_RUNNABLE
            .iter()
            .map(|(id, why)| format!("{id}: {why}"))
            .collect(),
    };
    // Every check is judged from the runs finished so far, the selected ones and the others;
    // a part shared by two checks is analysed once.
    let mut analysed: Vec<(PathBuf, PartValue)> = Vec::new();
    'checks: for c in &suspension::checks() {
        // Judged only when every part has finished: the parts are analysed after that.
        let mut parts = Vec::new();
        for p in &c.parts {
            let dir = part_dir(c, p);
            let (runs, done) = part_runs(&p.plan, &dir)?;
            if done < runs.len() {
                report
                    .pending
                    .push((c.id.into(), p.name.into(), done, runs.len()));
            }
            parts.push((p, dir, runs));
        }
        if report.pending.iter().any(|(id, ..)| id == c.id) {
            continue;
        }
        let mut values = Vec::new();
        for (p, dir, runs) in &parts {
            let value = match analysed.iter().find(|(d, _)| d == dir) {
                Some((_, v)) => v.clone(),
                None => {
                    let v = analyze_dirs(runs, dir, None, Default::default())
                        .map_err(|Failure(_, e)| e)
                        .and_then(|a| suspension::part_value(&a, p.quantity));
                    analysed.push((dir.clone(), v.clone()));
                    v
                }
            };
            match value {
                Ok(v) => values.push((p.name, v)),
                Err(e) => {
                    report.not_evaluated.push(format!(
                        "{}: part {} ({}): {e}",
                        c.id,
                        p.name,
                        dir.display()
                    ));
                    continue 'checks;
                }
            }
        }
        let get = |name: &str| values.iter().find(|(n, _)| *n == name).map(|x| x.1);
        for cmp in &c.comparisons {
            let (Some(a), Some(b)) = (get(cmp.part), get(cmp.reference)) else {
                continue;
            };
            match suspension::judge(c.id, cmp, a, b) {
                Ok(v) => report.verdicts.push(v),
                Err(e) => report.not_evaluated.push(format!("{}: {e}", cmp.name)),
            }
        }
    }
    judge_dilute(out, &mut report);
    for v in &report.viscosity {
        println!(
            "{} {}(γ={}): [η] = {} against {:.4} ({:+.2} σ, tolerance {} σ)",
            if v.pass { "PASS" } else { "FAIL" },
            dilute::ID,
            v.gamma,
            with_error(v.measured.0, Some(v.measured.1)),
            v.expected,
            v.sigmas,
            v.tolerance
        );
    }
    for v in &report.verdicts {
        println!(
            "{} {}: {} against {:.4} ({:+.2} σ, tolerance {} σ)",
            if v.pass { "PASS" } else { "FAIL" },
            v.name,
            with_error(v.measured.0, Some(v.measured.1)),
            v.expected,
            v.sigmas,
            v.tolerance
        );
    }
    for (c, p, done, all) in &report.pending {
        println!("pending {c}: part {p} has {done} of {all} runs finished");
    }
    for n in &report.not_evaluated {
        println!("not evaluated {n}");
    }
    std::fs::create_dir_all(out).map_err(|e| Failure(1, format!("{}: {e}", out.display())))?;
    let json = out.join("suspensions.json");
    let text = serde_json::to_string_pretty(&report).expect("the report serialises") + "\n";
    std::fs::write(&json, text).map_err(|e| Failure(1, format!("{}: {e}", json.display())))?;
    let md = out.join("SUSPENSIONS.md");
    std::fs::write(&md, markdown(&report))
        .map_err(|e| Failure(1, format!("{}: {e}", md.display())))?;
    println!("report: {} and {}", md.display(), json.display());
    // 1: a check failed; 3: nothing could be judged yet (so that "no verdict" never reads as
    // a pass).
    Ok(
        if report.verdicts.iter().any(|v| !v.pass) || report.viscosity.iter().any(|v| !v.pass) {
            ExitCode::from(1)
        } else if report.verdicts.is_empty() && report.viscosity.is_empty() {
            ExitCode::from(3)
        } else {
            ExitCode::SUCCESS
        },
    )
}

fn markdown(r: &Report) -> String {
    let mut s = format!(
        "# Several colloids: the acceptance\n\nCriteria of data/acceptance-suspensions.toml (written {}), judged by `marble validate --suspensions`. D of one colloid (`single`) from its drag, of several from the drift of their centre of mass; errors from the analysis of each part's runs (the spread between runs, at least the pooled within-run error), the ratio's as relative errors in quadrature.\n\n| check | D (σ²/τ) | reference D | measured | expected | σ | verdict |\n|---|---|---|---|---|---|---|\n",
        r.criteria_written
    );
    for v in &r.verdicts {
        s += &format!(
            "| {} | {} | {} | {} | {:.4} | {:+.2} | {} |\n",
            v.name,
            with_error(v.part.0, Some(v.part.1)),
            with_error(v.reference.0, Some(v.reference.1)),
            with_error(v.measured.0, Some(v.measured.1)),
            v.expected,
            v.sigmas,
            if v.pass { "PASS" } else { "FAIL" }
        );
    }
    if !r.verdicts.is_empty() {
        s += "\nExpected values:\n";
        let mut seen: Vec<(&str, &str)> = Vec::new();
        for v in &r.verdicts {
            if !seen.contains(&(v.check.as_str(), v.source.as_str())) {
                seen.push((&v.check, &v.source));
                s += &format!("- {}: {}\n", v.check, v.source);
            }
        }
    }
    if !r.viscosity.is_empty() {
        s += "\n## Dilute viscosity\n\nη_eff of the suspension by periodic shear (`marble viscosity`, 4 colloids on the lattice of a box a × a × 4a), y = η_eff/η(k) − 1 with the solvent's η(k) of the criterion, fitted by [η] φ + c φ².\n\n| γ | φ | k (1/σ) | runs | η_eff (m/(στ)) | y |\n|---|---|---|---|---|---|\n";
        for v in &r.viscosity {
            for p in &v.points {
                s += &format!(
                    "| {} | {:.4} | {:.4} | {} | {} | {} |\n",
                    v.gamma,
                    p.phi,
                    p.k,
                    p.runs,
                    with_error(p.eta_eff.0, Some(p.eta_eff.1)),
                    with_error(p.y.0, Some(p.y.1))
                );
            }
        }
        s += "\n| γ | [η] (fit) | solvent's error | c | χ² | [η] ± all errors | expected | σ | verdict | η_eff(0.04)/η_eff(0.02), seed 1 |\n|---|---|---|---|---|---|---|---|---|---|\n";
        for v in &r.viscosity {
            let lr: Vec<String> = v
                .linear_response
                .iter()
                .map(|(phi, q, e)| format!("φ = {phi:.3}: {}", with_error(*q, Some(*e))))
                .collect();
            s += &format!(
                "| {} | {} | {:.2} | {} | {:.2} | {} | {} | {:+.2} | {} | {} |\n",
                v.gamma,
                with_error(v.fit.intrinsic.0, Some(v.fit.intrinsic.1)),
                v.fit.solvent_error,
                with_error(v.fit.c.0, Some(v.fit.c.1)),
                v.fit.chi2,
                with_error(v.measured.0, Some(v.measured.1)),
                with_error(v.expected, Some(v.expected_error).filter(|e| *e > 0.0)),
                v.sigmas,
                if v.pass { "PASS" } else { "FAIL" },
                lr.join(", ")
            );
        }
        s += "\nExpected values:\n";
        for v in &r.viscosity {
            s += &format!("- γ = {}: {}\n", v.gamma, v.source);
        }
    }
    if !r.pending.is_empty() {
        s += "\n## Pending\n";
        for (c, p, done, all) in &r.pending {
            s += &format!("- {c}: part `{p}` has {done} of {all} runs finished\n");
        }
    }
    s += "\n## Not evaluated\n";
    for n in &r.not_evaluated {
        s += &format!("- {n}\n");
    }
    s
}
