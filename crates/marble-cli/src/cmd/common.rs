//! What the commands share: the failure type and its exit codes, argument checks, the progress
//! bar, the thread pool, the SIGINT/SIGTERM flags, scene loading and η from a viscosity result.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use marble_core::scene::Scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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

/// A progress bar on stderr with steps/s and ETA, hidden with --quiet or when stderr is not a
/// terminal.
pub fn progress_bar(total: u64, template: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    b.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

/// A rayon pool of `threads` workers (default: all cores).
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
pub struct Signals {
    pub stop: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl Signals {
    /// Registers the handlers.
    pub fn register() -> Signals {
        let stop = Arc::new(AtomicBool::new(false));
        let term = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
        }
        let _ = signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&term));
        Signals { stop, term }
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
    /// Worker threads (default: all cores).
    #[arg(long)]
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
    Ok((v.eta.value, v.source(path)))
}
