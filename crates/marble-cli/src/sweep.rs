//! Runs the scenes of a plan (`marble_analysis::study`) on this machine: several runs at
//! once sharing the cores, finished runs skipped, interrupted ones resumed.

use crate::cmd::common::{pool, progress_meter, Failure, Meter};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use marble_analysis::study::{expand, Plan};
use marble_core::run::{self, Progress, RunConfig};
use marble_core::scene::Scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Whether a run directory holds a finished run of `scene`.
pub fn finished(dir: &Path, scene: &Scene) -> bool {
    run::RunSummary::read(dir)
        .is_ok_and(|s| !s.interrupted && s.error.is_none() && s.steps == scene.steps)
}

/// The order in which runs start: by their work, beads × (equilibration + production)
/// steps, largest first; equal ones in their given order.
pub fn longest_first(scenes: &[Scene]) -> Vec<usize> {
    let work = |s: &Scene| s.n_solvent() as f64 * (s.equilibration + s.steps) as f64;
    let mut order: Vec<usize> = (0..scenes.len()).collect();
    order.sort_by(|&a, &b| work(&scenes[b]).total_cmp(&work(&scenes[a])));
    order
}

/// Why a sweep stopped.
#[derive(Debug)]
pub enum SweepError {
    /// A scene of the grid is invalid, or a run directory holds a run of another scene.
    Input(String),
    /// A run failed (its directory and error), or its threads could not be started.
    Failed(String),
}

impl SweepError {
    /// Whether the sweep's input is at fault ([`SweepError::Input`]).
    pub fn is_input(&self) -> bool {
        matches!(self, SweepError::Input(_))
    }
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepError::Input(e) | SweepError::Failed(e) => f.write_str(e),
        }
    }
}

/// The first scene key (other than run.steps and output.checkpoint_every, which a resumed run
/// may change) in which the run already in `dir` differs from `scene`, as (key, old, new).
pub fn scene_difference(dir: &Path, scene: &Scene) -> Option<(String, String, String)> {
    let old = std::fs::read_to_string(dir.join("scene.toml")).ok()?;
    let old: toml::Table = toml::from_str(&old).ok()?;
    let new: toml::Table = toml::from_str(&scene.to_resolved_toml()).ok()?;
    fn flat(prefix: &str, t: &toml::Table, out: &mut std::collections::BTreeMap<String, String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => flat(&key, t, out),
                v => {
                    out.insert(key, v.to_string());
                }
            }
        }
    }
    let (mut a, mut b) = (Default::default(), Default::default());
    flat("", &old, &mut a);
    flat("", &new, &mut b);
    let keys: std::collections::BTreeSet<String> = a.keys().chain(b.keys()).cloned().collect();
    let key = keys
        .into_iter()
        .filter(|k| k != "run.steps" && k != "output.checkpoint_every")
        // A key missing from the old scene was added to marble later with a neutral default.
        .find(|k| a.contains_key(k) && a.get(k) != b.get(k))?;
    let show = |m: &std::collections::BTreeMap<String, String>| {
        m.get(&key).cloned().unwrap_or_else(|| "(absent)".into())
    };
    let (x, y) = (show(&a), show(&b));
    Some((key, x, y))
}

/// How `runs` runs share this process's cores: `jobs` at a time (default one per core, never
/// more than there are runs) with `threads` each (the cores over the jobs, at least one).
pub fn share_cores(jobs: Option<usize>, runs: usize) -> (usize, usize) {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let jobs = jobs.unwrap_or(cores).clamp(1, runs.max(1));
    (jobs, (cores / jobs).max(1))
}

/// Runs every scene of several plans, each under its own `out/runs/`, `jobs` at a time with
/// `threads` each, as one queue: the runs start longest first (beads × steps; ties in the
/// plans' order), so that the cores are not left idle beside one long run at the end.
/// Finished runs are skipped, interrupted ones resumed from their checkpoint. Returns the run
/// directories in the plans' order and whether a signal stopped the sweep.
///
/// # Errors
/// A scene is invalid (before anything runs) or a run fails.
pub fn run_plans(
    plans: &[(&Plan, &Path)],
    jobs: Option<usize>,
    quiet: bool,
    stop: Arc<AtomicBool>,
) -> Result<(Vec<PathBuf>, bool), SweepError> {
    let mut runs = Vec::new();
    let mut dirs: Vec<PathBuf> = Vec::new();
    for (plan, out) in plans {
        for (n, sets) in expand(plan) {
            dirs.push(out.join("runs").join(if n.is_empty() { "run" } else { &n }));
            runs.push((n, sets));
        }
    }
    let mut scenes = Vec::new();
    for (name, sets) in &runs {
        let sc = Scene::builtin()
            .with_overrides(sets)
            .map_err(|e| SweepError::Input(format!("sweep run {name}: {e}")))?;
        scenes.push(sc);
    }
    let order = longest_first(&scenes);
    let (jobs, threads) = share_cores(jobs, runs.len());
    // On a terminal: an overall bar and one per running run; otherwise plain lines for both.
    let terminal = !quiet && std::io::stderr().is_terminal();
    let mp = MultiProgress::with_draw_target(if terminal {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall_template = "sweep [{elapsed_precise}] {wide_bar} {pos}/{len} runs  ETA {eta}";
    let overall = if terminal {
        let b = mp.add(ProgressBar::new(runs.len() as u64));
        b.set_style(
            ProgressStyle::with_template(overall_template)
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Meter::from_bar(b)
    } else {
        progress_meter(
            runs.len() as u64,
            overall_template,
            quiet,
            "sweep: ",
            "runs",
        )
    };
    let next = AtomicUsize::new(0);
    let failure: Mutex<Option<SweepError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                let pool = match pool(Some(threads)) {
                    Ok(p) => p,
                    Err(Failure(_, e)) => {
                        *failure.lock().unwrap() = Some(SweepError::Failed(e));
                        return;
                    }
                };
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= runs.len()
                        || stop.load(Ordering::Relaxed)
                        || failure.lock().unwrap().is_some()
                    {
                        return;
                    }
                    let k = order[i];
                    let (dir, sc) = (&dirs[k], &scenes[k]);
                    if let Some((key, old, new)) = scene_difference(dir, sc) {
                        *failure.lock().unwrap() = Some(SweepError::Input(format!(
                            "sweep run {}: already holds a run of a different scene (scene key `{key}` = {old}, this sweep wants {new}); use another --out or remove that directory",
                            dir.display()
                        )));
                        return;
                    }
                    if finished(dir, sc) {
                        overall.inc(1);
                        continue;
                    }
                    let steps = sc.equilibration + sc.steps;
                    let bar = if terminal {
                        let b = mp.add(ProgressBar::new(steps));
                        b.set_style(
                            ProgressStyle::with_template(
                                "  {msg:40} {bar:30} {pos}/{len} {per_sec}",
                            )
                            .unwrap_or_else(|_| ProgressStyle::default_bar()),
                        );
                        b.set_message(runs[k].0.clone());
                        Meter::from_bar(b)
                    } else {
                        let label = format!("{}: ", runs[k].0);
                        progress_meter(steps, "", quiet, &label, "steps")
                    };
                    let cfg = RunConfig {
                        out_dir: Some(dir.clone()),
                        stop: Some(stop.clone()),
                        threads,
                        program: format!("marble {}", crate::VERSION),
                    };
                    let mut cb = |p: Progress| bar.set_position(p.done);
                    let result = pool.install(|| {
                        if dir.join(marble_core::checkpoint::CHECKPOINT_FILE).exists()
                            && dir.join("scene.toml").exists()
                        {
                            run::resume(&[format!("run.steps={}", sc.steps)], &cfg, &mut cb)
                                .map(|r| r.1)
                        } else {
                            run::run(sc, &cfg, &mut cb)
                        }
                    });
                    bar.finish_and_clear();
                    match result {
                        Ok(o) if !o.summary.interrupted => overall.inc(1),
                        Ok(_) => return,
                        Err(e) => {
                            let msg = format!("sweep run {}: {e}", dir.display());
                            *failure.lock().unwrap() = Some(if e.is_input() {
                                SweepError::Input(msg)
                            } else {
                                SweepError::Failed(msg)
                            });
                            return;
                        }
                    }
                }
            });
        }
    });
    overall.finish_and_clear();
    if let Some(e) = failure.into_inner().unwrap() {
        return Err(e);
    }
    Ok((dirs, stop.load(Ordering::Relaxed)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The runs of a study start longest first: L = 30 before the L = 20 runs, those before
    /// L = 11; equal runs keep their order.
    #[test]
    fn runs_start_longest_first() {
        let scene = |l: f64| {
            Scene::builtin()
                .with_overrides(&[format!("box.length={l:?}"), "run.steps=100".into()])
                .unwrap()
        };
        let scenes: Vec<Scene> = [20.0, 20.0, 11.0, 30.0, 20.0].map(scene).into();
        assert_eq!(longest_first(&scenes), [3, 0, 1, 4, 2]);
        let longer = Scene::builtin()
            .with_overrides(&["box.length=11.0".into(), "run.steps=100000".into()])
            .unwrap();
        assert_eq!(longest_first(&[scene(20.0), longer]), [1, 0]);
    }
}
