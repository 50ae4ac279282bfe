//! `marble validate --suspensions`: the acceptance of several colloids
//! (data/acceptance-suspensions.toml) — each check's runs as resumable sweeps under
//! `OUT/<check>/<part>/`, their analyses, and PASS/FAIL lines, `OUT/SUSPENSIONS.md` and
//! `OUT/suspensions.json`.

use super::common::{bad_input, Failure, Signals};
use super::sweep::{analyze_dirs, run_queue, sweep_failure};
use crate::plan::{planned_runs, write_plan};
use marble_analysis::report::with_error;
use marble_analysis::study::Plan;
use marble_analysis::suspension::{self, Check, Verdict, NOT_RUNNABLE, RUNNABLE};
use marble_core::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A part's D (value, stderr), or why it has none.
type PartValue = Result<(f64, f64), String>;

/// What `suspensions.json` holds.
#[derive(Serialize)]
struct Report {
    criteria_written: String,
    verdicts: Vec<Verdict>,
    /// Checks whose runs are not all finished: (check, part, finished, planned).
    pending: Vec<(String, String, usize, usize)>,
    not_evaluated: Vec<String>,
}

/// The checks named by `--checks` (all runnable ones when empty): the ones whose runs are run.
fn select(names: &[String]) -> Result<Vec<Check>, Failure> {
    let all = suspension::checks();
    if names.is_empty() {
        return Ok(all);
    }
    let mut out = Vec::new();
    for n in names {
        if let Some((_, why)) = NOT_RUNNABLE.iter().find(|(id, _)| id == n) {
            return Err(bad_input(format!(
                "--checks {n}: planned but not runnable yet: {why}"
            )));
        }
        match all.iter().find(|c| c.id == n) {
            Some(c) => out.push(c.clone()),
            None => {
                return Err(bad_input(format!(
                    "--checks {n}: not a check of data/acceptance-suspensions.toml; allowed: {}",
                    RUNNABLE.join(", ")
                )))
            }
        }
    }
    Ok(out)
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
    let checks = select(names)?;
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
    }
    let (written, _) = suspension::committed();
    let mut report = Report {
        criteria_written: written,
        verdicts: Vec::new(),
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
    Ok(if report.verdicts.iter().any(|v| !v.pass) {
        ExitCode::from(1)
    } else if report.verdicts.is_empty() {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    })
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
