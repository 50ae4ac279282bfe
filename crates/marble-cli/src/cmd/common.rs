//! What the commands share: the failure type and its exit codes, argument checks, the progress
//! bar, the thread pool, the SIGINT/SIGTERM flags, scene loading and η from a viscosity result.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use marble_core::scene::Scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A failure with its exit code: 2 = bad input, 1 = the run failed, 130/143 = interrupted.
pub struct Failure(pub u8, pub String);

pub fn bad_input(msg: impl Into<String>) -> Failure {
    Failure(2, msg.into())
}

/// `name v: must be a finite number > 0` unless it is one.
pub fn positive_arg(name: &str, v: f64) -> Result<(), Failure> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(bad_input(format!(
            "{name} {v}: must be a finite number > 0"
        )))
    }
}

/// Progress on stderr: a bar with rate and ETA on a terminal; a plain line every 5 % (count,
/// rate, ETA) when stderr is not a terminal (Slurm logs, notebooks); nothing with --quiet.
pub struct Meter {
    bar: ProgressBar,
    plain: Option<Mutex<Plain>>,
}

/// The state of the plain-line form of a [`Meter`].
struct Plain {
    label: String,
    unit: &'static str,
    total: u64,
    pos: u64,
    next_percent: u64,
    start: Instant,
    /// The count at `start` (work done before this process, for a continued measurement).
    base: u64,
}

impl Meter {
    /// A meter that shows nothing.
    pub fn hidden() -> Meter {
        Meter {
            bar: ProgressBar::hidden(),
            plain: None,
        }
    }

    /// A meter around an indicatif bar (e.g. one of a `MultiProgress`).
    pub fn from_bar(bar: ProgressBar) -> Meter {
        Meter { bar, plain: None }
    }

    /// Sets the count done.
    pub fn set_position(&self, pos: u64) {
        self.bar.set_position(pos);
        if let Some(p) = &self.plain {
            let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
            p.pos = pos;
            p.report();
        }
    }

    /// Adds `delta` to the count done.
    pub fn inc(&self, delta: u64) {
        self.bar.inc(delta);
        if let Some(p) = &self.plain {
            let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
            p.pos += delta;
            p.report();
        }
    }

    /// Adds `delta` to the count as work done before (e.g. by the earlier invocation of a
    /// measurement continued from its checkpoints): the rate and ETA count from here on.
    pub fn skip(&self, delta: u64) {
        self.bar.inc(delta);
        self.bar.reset_eta();
        if let Some(p) = &self.plain {
            let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
            p.pos += delta;
            p.base = p.pos;
            p.start = Instant::now();
        }
    }

    /// Removes the bar (the plain form has printed its lines already).
    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
    }
}

impl Plain {
    /// Prints a line each time the count passes the next multiple of 5 % of the total.
    fn report(&mut self) {
        if self.total == 0 || self.pos.saturating_mul(100) < self.next_percent * self.total {
            return;
        }
        let percent = (self.pos.saturating_mul(100) / self.total).min(100);
        self.next_percent = (percent / 5 + 1) * 5;
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = self.pos.saturating_sub(self.base) as f64 / elapsed.max(1e-9);
        let left = self.total.saturating_sub(self.pos) as f64 / rate.max(1e-300);
        eprintln!(
            "marble: {}{}/{} {} ({percent} %), {} {}/s, ETA {}",
            self.label,
            self.pos,
            self.total,
            self.unit,
            rate_text(rate),
            self.unit,
            duration_text(left)
        );
    }
}

/// A rate to 3 significant digits: 1234.5 → "1230", 0.5 → "0.500".
pub fn rate_text(r: f64) -> String {
    if !r.is_finite() || r <= 0.0 {
        return "0".into();
    }
    let exponent = r.log10().floor() as i32;
    if exponent >= 2 {
        let scale = 10f64.powi(exponent - 2);
        format!("{:.0}", (r / scale).round() * scale)
    } else {
        format!("{r:.*}", (2 - exponent) as usize)
    }
}

/// Seconds as "45 s", "12 min 5 s", "3 h 20 min".
pub fn duration_text(s: f64) -> String {
    if !s.is_finite() {
        return "unknown".into();
    }
    let s = s.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
    }
}

/// Progress of `total` steps: a bar (with `template`) on a terminal, plain lines otherwise,
/// nothing with `quiet`.
pub fn progress_bar(total: u64, template: &str, quiet: bool) -> Meter {
    progress_meter(total, template, quiet, "", "steps")
}

/// [`progress_bar`] with the plain lines' label (e.g. "sweep ") and unit (e.g. "runs").
pub fn progress_meter(
    total: u64,
    template: &str,
    quiet: bool,
    label: &str,
    unit: &'static str,
) -> Meter {
    if quiet {
        return Meter::hidden();
    }
    if !std::io::stderr().is_terminal() {
        return Meter {
            bar: ProgressBar::hidden(),
            plain: Some(Mutex::new(Plain {
                label: label.into(),
                unit,
                total,
                pos: 0,
                next_percent: 5,
                start: Instant::now(),
                base: 0,
            })),
        };
    }
    let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    b.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    Meter {
        bar: b,
        plain: None,
    }
}

/// A rayon pool of `threads` workers (default: `std::thread::available_parallelism`, which on
/// Linux counts the CPUs of the process's affinity mask and its cgroup CPU quota).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    let n = match threads {
        Some(0) => return Err(bad_input("--threads 0: must be a whole number ≥ 1")),
        Some(n) if n > 4096 => {
            return Err(bad_input(format!("--threads {n}: must be at most 4096")))
        }
        Some(n) => n,
        None => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| Failure(1, format!("cannot start {n} threads: {e}")))
}

/// SIGINT and SIGTERM: both raise `stop` (runs finish their step, flush and checkpoint);
/// which one came decides the exit code.
#[derive(Clone)]
pub struct Signals {
    pub stop: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl Signals {
    /// Registers the handlers, once per process: every call returns the same flags, so a
    /// signal that comes between two sweeps of one command (validate runs several) stops the
    /// next one instead of being lost with the flags of the last.
    pub fn register() -> Signals {
        static SIGNALS: std::sync::OnceLock<Signals> = std::sync::OnceLock::new();
        SIGNALS
            .get_or_init(|| {
                let stop = Arc::new(AtomicBool::new(false));
                let term = Arc::new(AtomicBool::new(false));
                for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                    let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
                }
                let _ =
                    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&term));
                Signals { stop, term }
            })
            .clone()
    }

    /// 143 after SIGTERM, else 130 (SIGINT).
    pub fn exit_code(&self) -> u8 {
        if self.term.load(Ordering::Relaxed) {
            143
        } else {
            130
        }
    }
}

/// A scene: file, built-in, overrides and threads.
#[derive(clap::Args, Clone)]
pub struct SceneArgs {
    /// Scene file (TOML), merged over the built-in scene; omitted: the built-in scene.
    pub scene: Option<PathBuf>,
    /// Override a scene key with a TOML value, e.g. --set colloid.gamma=2.0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Worker threads (default: the CPUs this process may use: its affinity mask and cgroup CPU quota, e.g. a Slurm allocation or `taskset`).
    #[arg(long, allow_negative_numbers = true)]
    pub threads: Option<usize>,
}

/// Reads the scene file (if any), merges it over the built-in scene and applies --set.
pub fn load_scene(args: &SceneArgs) -> Result<Scene, Failure> {
    let base = match &args.scene {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad_input(format!("{}: cannot read scene file: {e}", p.display())))?;
            Scene::from_toml_str(&text).map_err(|e| bad_input(format!("{}: {e}", p.display())))?
        }
        None => Scene::builtin(),
    };
    base.with_overrides(&args.sets)
        .map_err(|e| bad_input(e.to_string()))
}

/// η and where it came from, from a `marble viscosity` result.
pub fn read_viscosity(path: &Path) -> Result<(f64, String), Failure> {
    let v = marble_analysis::viscosity_study::read_viscosity(path).map_err(bad_input)?;
    if v.scene.colloids > 0 {
        return Err(bad_input(format!(
            "--viscosity {}: the effective viscosity of a suspension ({} colloids in the sheared box), not the solvent's; give a marble viscosity result of the pure solvent",
            path.display(),
            v.scene.colloids
        )));
    }
    Ok((v.eta.value, v.source(path)))
}

/// The files a run writes into its directory; a directory holding one of them is a run.
pub const RUN_FILES: [&str; 5] = [
    "scene.toml",
    marble_core::frames::FRAMES_FILE,
    marble_core::frames::SNAPSHOTS_FILE,
    marble_core::run::SUMMARY_FILE,
    marble_core::checkpoint::CHECKPOINT_FILE,
];

/// The entries of `dir` (file names), sorted; empty when it does not exist.
fn entries(dir: &Path) -> Result<Vec<String>, Failure> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "--out {}: is a file, not a directory",
            dir.display()
        )));
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Failure(1, format!("{}: cannot read: {e}", dir.display())))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    Ok(names)
}

/// A new run may go into `dir` only if it does not exist or is empty (but for the lock file
/// of a run, `marble_core::run::LOCK_FILE`). With `force`, a run directory (it holds one of
/// [`RUN_FILES`]) is emptied first, exports and analyses included, unless another process is
/// running there (it holds the lock); a directory of other files is never emptied.
pub fn claim_run_dir(dir: &Path, force: bool) -> Result<(), Failure> {
    let mut names = entries(dir)?;
    // The lock file alone is no run; it is never deleted (a process running there holds it).
    names.retain(|n| n != marble_core::run::LOCK_FILE);
    if names.is_empty() {
        return Ok(());
    }
    let is_run = names.iter().any(|n| RUN_FILES.contains(&n.as_str()));
    if !is_run {
        return Err(bad_input(format!(
            "--out {}: holds files that are not a marble run (e.g. {}); choose another --out",
            dir.display(),
            names[0]
        )));
    }
    if !force {
        return Err(bad_input(format!(
            "--out {}: already holds a run; continue it with --resume {0}, or replace it with --force (deletes the directory's contents, exports included)",
            dir.display()
        )));
    }
    // Not under a run that another process is writing.
    let _held = marble_core::run::lock_run(dir).map_err(|e| Failure(2, e.to_string()))?;
    for n in &names {
        let p = dir.join(n);
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| Failure(1, format!("{}: cannot delete: {e}", p.display())))?;
    }
    Ok(())
}

/// An analysis may write into `dir` if it does not exist, is empty or holds an earlier
/// analysis (`analysis.json`); into another directory only with `force`, and never into a run
/// directory's own files (the analysis writes none of their names).
pub fn claim_analysis_dir(dir: &Path, force: bool) -> Result<(), Failure> {
    let mut names = entries(dir)?;
    // The lock of the row workflow's analysis job is part of an analysis directory.
    names.retain(|n| n != marble_core::run::LOCK_FILE);
    if names.is_empty() || names.iter().any(|n| n == "analysis.json") || force {
        return Ok(());
    }
    Err(bad_input(format!(
        "--out {}: holds files that are not a marble analysis (e.g. {}); choose another --out, or add --force to write beside them",
        dir.display(),
        names[0]
    )))
}

/// Whether the input path exists; a one-line error naming it otherwise.
pub fn existing(path: &Path) -> Result<(), Failure> {
    if path.exists() {
        Ok(())
    } else {
        Err(bad_input(format!(
            "{}: no such file or directory",
            path.display()
        )))
    }
}

/// Whether a file whose first bytes are `head` looks like an earlier export of `format` (xyz,
/// gsd, csv, parquet).
fn looks_like_export(head: &[u8], format: &str) -> bool {
    let first_line = std::str::from_utf8(head)
        .ok()
        .and_then(|s| s.lines().next())
        .unwrap_or("");
    match format {
        "gsd" => head.starts_with(&0x65DF_65DF_65DF_65DFu64.to_le_bytes()),
        "parquet" => head.starts_with(b"PAR1"),
        "xyz" => first_line.trim().parse::<u64>().is_ok(),
        "csv" => ["#", "t,", "step,t,"]
            .iter()
            .any(|h| first_line.starts_with(h)),
        _ => false,
    }
}

/// An export may write `path` if it does not exist or holds an earlier export of the same
/// format; another file only with `force`. The run's own files and marble trajectories are
/// never overwritten.
pub fn claim_export_file(path: &Path, format: &str, force: bool) -> Result<(), Failure> {
    if !path.exists() {
        return Ok(());
    }
    if path.is_dir() {
        return Err(bad_input(format!(
            "--out {}: is a directory; give a file name",
            path.display()
        )));
    }
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let head = &head[..n];
    let trajectory = head.starts_with(&marble_core::frames::FRAMES_MAGIC)
        || head.starts_with(&marble_core::frames::SNAPSHOT_MAGIC);
    if RUN_FILES.contains(&name) || trajectory {
        return Err(bad_input(format!(
            "--out {}: is a run's own file; choose another --out",
            path.display()
        )));
    }
    if force || looks_like_export(head, format) {
        return Ok(());
    }
    Err(bad_input(format!(
        "--out {}: exists and is not a {format} export; choose another --out, or add --force to replace it",
        path.display()
    )))
}

#[cfg(test)]
mod signal_tests {
    use super::Signals;
    use std::sync::Arc;

    /// Every registration returns the same flags: a signal raised between two sweeps of one
    /// command is seen by the next sweep.
    #[test]
    fn signals_are_registered_once_per_process() {
        let (a, b) = (Signals::register(), Signals::register());
        assert!(Arc::ptr_eq(&a.stop, &b.stop));
        assert!(Arc::ptr_eq(&a.term, &b.term));
    }
}
