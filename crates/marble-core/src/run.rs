//! Running a scene: equilibration, production with streamed frames, statistics, summary.

use crate::checkpoint::{self, RunState};
use crate::frames::{FrameWriter, Header, FRAMES_FILE, SNAPSHOTS_FILE};
use crate::scene::Scene;
use crate::sim::{Simulation, StepError};
use crate::stats::BlockAverage;
use serde::{Deserialize, Deserializer, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// How a run is carried out.
#[derive(Clone, Debug, Default)]
pub struct RunConfig {
    /// Run directory; `None` writes nothing (benchmarks).
    pub out_dir: Option<PathBuf>,
    /// Set from a signal handler to stop after the current step.
    pub stop: Option<Arc<AtomicBool>>,
    /// Worker threads (recorded in the summary only; the caller owns the pool).
    pub threads: usize,
    /// The program that runs it, e.g. "marble 0.1.0 (git 1a2b3c4)", recorded in the summary's
    /// `marble` list (empty: not recorded).
    pub program: String,
}

/// Progress of a run, for the caller's progress bar.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub done: u64,
    pub total: u64,
}

/// The scene keys a resumed run may change; every other key must stay as the run started.
pub const RESUMABLE_KEYS: [&str; 2] = ["run.steps", "output.checkpoint_every"];

/// File name of the run summary in a run directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// Why a run could not be carried out, or how it ended early.
#[derive(Debug)]
pub enum RunError {
    /// The input is wrong: a scene that does not parse or validate, a directory that holds no
    /// run, a resumed run asked to end before its checkpoint. Nothing was run.
    Input(String),
    /// [`resume`] was asked to change `key`, which is not one of [`RESUMABLE_KEYS`].
    ForbiddenChange { key: String },
    /// A step failed (overlap, blow-up); the frames written so far stay readable.
    Step(StepError),
    /// A file could not be read or written (the message names it).
    Io(String),
}

impl RunError {
    /// Whether the error is the caller's input ([`RunError::Input`],
    /// [`RunError::ForbiddenChange`]) rather than a run or a file that failed.
    pub fn is_input(&self) -> bool {
        matches!(self, RunError::Input(_) | RunError::ForbiddenChange { .. })
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Input(e) | RunError::Io(e) => f.write_str(e),
            RunError::ForbiddenChange { key } => write!(
                f,
                "--resume with --set {key}: only {} may change when a run continues",
                RESUMABLE_KEYS.join(" and ")
            ),
            RunError::Step(e) => write!(f, "{e}"),
        }
    }
}
impl std::error::Error for RunError {}

/// Mean and standard error of a quantity over the production run, from block averages
/// ([`BlockAverage`], 40 blocks).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStderr {
    #[serde(deserialize_with = "number_or_nan")]
    pub mean: f64,
    #[serde(deserialize_with = "number_or_nan")]
    pub stderr: f64,
}

impl From<(f64, f64)> for MeanStderr {
    fn from((mean, stderr): (f64, f64)) -> Self {
        MeanStderr { mean, stderr }
    }
}

/// Kinetic temperatures (ε): the solvent's, and the colloid's translational M v²/3 and
/// rotational I ω²/3 when the scene has a colloid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Temperatures {
    pub solvent: MeanStderr,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colloid_translational: Option<MeanStderr>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colloid_rotational: Option<MeanStderr>,
}

/// The run's results, written as `summary.json` ([`SUMMARY_FILE`]) in the run directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Production steps done (after the equilibration).
    pub steps: u64,
    /// Equilibration steps done.
    pub equilibration: u64,
    /// Time step (τ).
    pub dt: f64,
    /// Solvent beads.
    pub n_solvent: u64,
    /// Whether the scene has a colloid.
    pub colloid: bool,
    /// Worker threads of the (last) invocation.
    pub threads: usize,
    /// Wall time of the (last) invocation (s).
    pub wall_seconds: f64,
    /// Core-seconds (wall time × threads) of every invocation of the run so far, resumed ones
    /// included.
    #[serde(default)]
    pub core_seconds: f64,
    /// The programs that ran it ([`RunConfig::program`]), in the order of its invocations, a
    /// repeat of the last one not listed again (absent in summaries written before).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub marble: Vec<String>,
    /// Beads (the colloid counted as one) × steps per second of the step loop.
    pub particle_steps_per_second: f64,
    /// Kinetic temperatures over the production steps.
    pub temperature: Temperatures,
    /// Largest |component of the total momentum| seen in production (m σ/τ).
    #[serde(deserialize_with = "number_or_nan")]
    pub momentum_max_abs: f64,
    /// Stopped by a signal before the end; resumable.
    pub interrupted: bool,
    /// Continued from a checkpoint.
    pub resumed: bool,
    /// The failed step's error, or null.
    pub error: Option<String>,
    /// Name of the frames file in the run directory.
    pub frames_file: String,
    /// Frames in the frames file.
    pub frames: u64,
}

/// A number, or null for NaN (serde_json writes a non-finite number as null).
fn number_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl RunSummary {
    /// Reads `dir/summary.json`.
    ///
    /// # Errors
    /// The file is missing or is not a marble run summary (one line naming the file).
    pub fn read(dir: &Path) -> Result<RunSummary, RunError> {
        let path = dir.join(SUMMARY_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| io(&path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| RunError::Io(format!("{}: not a marble run summary: {e}", path.display())))
    }

    /// Writes `dir/summary.json` (pretty-printed, one key per line).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, dir: &Path) -> Result<(), RunError> {
        let path = dir.join(SUMMARY_FILE);
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| RunError::Io(format!("{}: {e}", path.display())))?;
        write_atomically(&path, (text + "\n").as_bytes()).map_err(|e| io(&path, e))
    }
}

/// Writes a file through a temporary one beside it (`.tmp`), synced and renamed over it, so
/// that a process killed at any moment leaves the old file or the new one, never a part.
///
/// # Errors
/// The temporary file cannot be written or renamed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(&tmp, path)
}

/// How far the run in a directory has got, judged from its files alone (for "start or
/// continue" executors and status tables).
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// No frames and no checkpoint.
    NotStarted,
    /// Started and not finished (killed, interrupted or still running): the last step whose
    /// frame is written, and whether a checkpoint exists to continue from.
    Partial { step: u64, checkpoint: bool },
    /// The summary says the production steps of `scene` are done.
    Finished(RunSummary),
    /// The last invocation failed (its error).
    Failed(String),
}

/// The [`RunStatus`] of the run of `scene` in `dir`.
pub fn status(dir: &Path, scene: &Scene) -> RunStatus {
    if let Ok(s) = RunSummary::read(dir) {
        if let Some(e) = &s.error {
            return RunStatus::Failed(e.clone());
        }
        if !s.interrupted && s.steps >= scene.steps {
            return RunStatus::Finished(s);
        }
    }
    let checkpoint = dir.join(checkpoint::CHECKPOINT_FILE).exists();
    let frames = crate::frames::TrajectoryReader::open(&dir.join(FRAMES_FILE))
        .map(|r| r.n_records)
        .ok();
    match (frames, checkpoint) {
        (None | Some(0), false) => RunStatus::NotStarted,
        (n, checkpoint) => RunStatus::Partial {
            step: match n {
                Some(n) if n > 0 => scene.equilibration + (n - 1) * scene.output_every,
                _ => 0,
            },
            checkpoint,
        },
    }
}

/// What [`run`] and [`resume`] return: the summary (also written to the run directory) and the
/// steps this call took.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub summary: RunSummary,
    pub steps_done: u64,
}

fn io(path: &Path, e: std::io::Error) -> RunError {
    RunError::Io(format!("{}: {e}", path.display()))
}

/// Runs a scene to the end (or until `stop`), streaming frames to `out_dir`.
///
/// # Errors
/// A step fails (overlap, blow-up: the frames written so far stay readable) or a file cannot
/// be written.
pub fn run(
    scene: &Scene,
    cfg: &RunConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    drive(scene, cfg, progress, false)
}

/// Checks the overrides of a resumed run: each `KEY=VALUE` may set only one of
/// [`RESUMABLE_KEYS`].
///
/// # Errors
/// [`RunError::ForbiddenChange`] naming the first other key.
pub fn check_resume_overrides(sets: &[String]) -> Result<(), RunError> {
    for s in sets {
        let key = s.split('=').next().unwrap_or("").trim();
        if !RESUMABLE_KEYS.contains(&key) {
            return Err(RunError::ForbiddenChange { key: key.into() });
        }
    }
    Ok(())
}

/// The scene a run in `dir` continues with: its `scene.toml` with the overrides `sets`, which
/// [`check_resume_overrides`] allows.
///
/// # Errors
/// A forbidden override, no readable `dir/scene.toml`, or a bad override value (all
/// [`RunError::is_input`]).
pub fn resume_scene(dir: &Path, sets: &[String]) -> Result<Scene, RunError> {
    check_resume_overrides(sets)?;
    let sp = dir.join("scene.toml");
    let text = std::fs::read_to_string(&sp).map_err(|e| {
        RunError::Input(format!(
            "{}: cannot read: {e} (is {} a run directory?)",
            sp.display(),
            dir.display()
        ))
    })?;
    if text.trim().is_empty() {
        // Not the built-in scene: a run's scene file is never empty.
        return Err(RunError::Input(format!(
            "{}: empty (not a run's scene; write the run's scene there, or remove {} to start it afresh)",
            sp.display(),
            dir.display()
        )));
    }
    Scene::from_toml_str(&text)
        .map_err(|e| RunError::Input(format!("{}: {e}", sp.display())))?
        .with_overrides(sets)
        .map_err(|e| RunError::Input(e.to_string()))
}

/// Continues the run in `cfg.out_dir` from its checkpoint, with the scene of
/// [`resume_scene`]: `sets` may change only [`RESUMABLE_KEYS`].
///
/// # Errors
/// No run directory or checkpoint, a forbidden change, or the errors of [`run`].
pub fn resume(
    sets: &[String],
    cfg: &RunConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<(Scene, Outcome), RunError> {
    let dir = cfg
        .out_dir
        .as_ref()
        .ok_or_else(|| RunError::Input("resume needs a run directory".into()))?;
    let scene = resume_scene(dir, sets)?;
    let outcome = drive(&scene, cfg, progress, true)?;
    Ok((scene, outcome))
}

/// Prepares a frames or snapshots file to continue after `records` records: the records
/// beyond them are cut off, and the header is replaced by `header` (the continued run's scene,
/// e.g. a larger run.steps), so that the file is byte-identical to one of an uninterrupted run.
/// When the header's length changes, the records are copied behind the new header through a
/// temporary file that replaces the old one in one rename.
fn continue_records(path: &Path, header: &Header, records: u64) -> Result<(), RunError> {
    let old = crate::frames::TrajectoryReader::open(path)
        .map_err(|e| RunError::Io(e.0))?
        .header;
    if old.record_bytes != header.record_bytes || old.magic != header.magic {
        return Err(RunError::Io(format!(
            "{}: records of {} bytes, the scene writes {}; cannot resume",
            path.display(),
            old.record_bytes,
            header.record_bytes
        )));
    }
    let body = records * old.record_bytes as u64;
    let len = old.header_bytes as u64 + body;
    let have = std::fs::metadata(path).map_err(|e| io(path, e))?.len();
    if have < len {
        return Err(RunError::Io(format!(
            "{}: holds fewer frames than the checkpoint ({have} < {len} bytes); cannot resume",
            path.display()
        )));
    }
    let new = header.to_bytes();
    if old.header_bytes == header.header_bytes {
        use std::io::{Seek, SeekFrom, Write};
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        f.set_len(len).map_err(|e| io(path, e))?;
        f.seek(SeekFrom::Start(0)).map_err(|e| io(path, e))?;
        f.write_all(&new).map_err(|e| io(path, e))?;
        return f.sync_data().map_err(|e| io(path, e));
    }
    use std::io::{Read, Seek, SeekFrom, Write};
    let tmp = path.with_extension("mtrj.tmp");
    let mut src = std::fs::File::open(path).map_err(|e| io(path, e))?;
    src.seek(SeekFrom::Start(old.header_bytes as u64))
        .map_err(|e| io(path, e))?;
    let mut dst = std::fs::File::create(&tmp).map_err(|e| io(&tmp, e))?;
    dst.write_all(&new).map_err(|e| io(&tmp, e))?;
    let copied = std::io::copy(&mut src.take(body), &mut dst).map_err(|e| io(&tmp, e))?;
    if copied != body {
        return Err(RunError::Io(format!(
            "{}: could not copy its records ({copied} of {body} bytes)",
            path.display()
        )));
    }
    dst.sync_all().map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io(path, e))
}

/// The lock file of a run directory: [`drive`] holds an exclusive lock on it while the run
/// writes there, released when the process ends, however it ends.
pub const LOCK_FILE: &str = ".lock";

/// Takes the run directory's lock ([`LOCK_FILE`]), creating the directory. None where the file
/// system refuses locks (the run goes on unguarded). Where locks are local to a node (NFS
/// mounted `nolock`, Lustre `localflock`), they guard only against processes on that node.
///
/// # Errors
/// Another process holds the lock ([`RunError::Input`]: nothing was run), or the file cannot
/// be created.
pub fn lock_run(dir: &Path) -> Result<Option<std::fs::File>, RunError> {
    let f = lock_file(dir)?;
    let p = dir.join(LOCK_FILE);
    match f.try_lock() {
        Ok(()) => Ok(Some(f)),
        Err(std::fs::TryLockError::WouldBlock) => Err(RunError::Input(format!(
            "{}: another marble process is running this run (it holds the lock on {}); wait for it to end or stop it",
            dir.display(),
            p.display()
        ))),
        // No locks here (ENOSYS, or ENOLCK on NFS without a lock daemon): unguarded.
        Err(std::fs::TryLockError::Error(_)) => Ok(None),
    }
}

/// The lock file of `dir` ([`LOCK_FILE`]), opened for locking (created with the directory if
/// missing, never truncated).
///
/// # Errors
/// The directory or the file cannot be created.
pub fn lock_file(dir: &Path) -> Result<std::fs::File, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let p = dir.join(LOCK_FILE);
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&p)
        .map_err(|e| io(&p, e))
}

fn drive(
    scene: &Scene,
    cfg: &RunConfig,
    progress: &mut dyn FnMut(Progress),
    resuming: bool,
) -> Result<Outcome, RunError> {
    let started = Instant::now();
    // One process per run directory: two (a run continued twice at once, a local sweep beside
    // a job array over the same study) would interleave their records in the same files.
    let _lock = match &cfg.out_dir {
        Some(dir) => lock_run(dir)?,
        None => None,
    };
    let mut sim = Simulation::new(scene).map_err(RunError::Step)?;
    let n = sim.n_solvent() as u64;
    let resolved = scene.to_resolved_toml();
    let equil = scene.equilibration;
    let total = equil + scene.steps;
    let block = (scene.steps / 40).max(1);
    let mut blocks = [
        BlockAverage::new(block),
        BlockAverage::new(block),
        BlockAverage::new(block),
    ];
    let mut state = RunState::default();
    let frames_header = Header::frames_n(n, scene.n_colloids() as u32, &resolved);
    let snap_header = Header::snapshots(n, scene.colloid.is_some(), &resolved);
    // The core-seconds and programs of the invocations before this one (a resumed run's
    // summary holds them).
    let earlier = match (&cfg.out_dir, resuming) {
        (Some(dir), true) => RunSummary::read(dir).ok(),
        _ => None,
    };
    let earlier_core_seconds = earlier.as_ref().map_or(0.0, |s| s.core_seconds);
    let mut programs = earlier.map_or_else(Vec::new, |s| s.marble);
    if !cfg.program.is_empty() && programs.last() != Some(&cfg.program) {
        programs.push(cfg.program.clone());
    }
    if resuming {
        let dir = cfg.out_dir.as_ref().unwrap();
        state = checkpoint::read(dir, &mut sim).map_err(RunError::Io)?;
        for (b, (block, sum, count, means)) in blocks.iter_mut().zip(&state.blocks) {
            *b = BlockAverage::from_parts(*block, *sum, *count, means.clone());
        }
        if sim.step > total {
            return Err(RunError::Input(format!("{}: the checkpoint is at step {}, beyond run.equilibration + run.steps = {total}; raise run.steps", dir.display(), sim.step)));
        }
        continue_records(&dir.join(FRAMES_FILE), &frames_header, state.frames_written)?;
        if scene.snapshot_every > 0 {
            continue_records(
                &dir.join(SNAPSHOTS_FILE),
                &snap_header,
                state.snapshots_written,
            )?;
        }
        // Atomically: a run killed here must not leave a part of its scene (an empty
        // scene.toml would read as the built-in one).
        let sp = dir.join("scene.toml");
        if std::fs::read_to_string(&sp).ok().as_deref() != Some(resolved.as_str()) {
            write_atomically(&sp, resolved.as_bytes()).map_err(|e| io(&sp, e))?;
        }
    }
    let writer = match &cfg.out_dir {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
            if !resuming {
                let sp = dir.join("scene.toml");
                write_atomically(&sp, resolved.as_bytes()).map_err(|e| io(&sp, e))?;
                let _ = std::fs::remove_file(dir.join(checkpoint::CHECKPOINT_FILE));
            }
            let mut files = vec![(dir.join(FRAMES_FILE), frames_header.clone(), resuming)];
            if scene.snapshot_every > 0 {
                files.push((dir.join(SNAPSHOTS_FILE), snap_header.clone(), resuming));
            } else if !resuming {
                let _ = std::fs::remove_file(dir.join(SNAPSHOTS_FILE));
            }
            Some(FrameWriter::create(files).map_err(|e| io(dir, e))?)
        }
        None => None,
    };
    let wants = |s: u64, every: u64| every > 0 && s >= equil && (s - equil).is_multiple_of(every);
    let record = |sim: &Simulation, w: &Option<FrameWriter>, st: &mut RunState| {
        let s = sim.step;
        if let Some(w) = w {
            if wants(s, scene.output_every) {
                w.write(0, sim.frame_record());
                st.frames_written += 1;
            }
            if wants(s, scene.snapshot_every) {
                w.write(1, sim.snapshot_record());
                st.snapshots_written += 1;
            }
        }
    };
    let stats = |sim: &Simulation, blocks: &mut [BlockAverage; 3], st: &mut RunState| {
        let o = sim.observables();
        blocks[0].push(o.temperature);
        if !sim.colloids.is_empty() {
            blocks[1].push(o.colloid_translational);
            blocks[2].push(o.colloid_rotational);
        }
        for p in o.momentum {
            st.momentum_max = st.momentum_max.max(p.abs());
        }
    };
    let save = |sim: &Simulation,
                w: &Option<FrameWriter>,
                st: &mut RunState,
                blocks: &[BlockAverage; 3]|
     -> Result<(), RunError> {
        if let (Some(dir), Some(w)) = (&cfg.out_dir, w) {
            w.flush().map_err(RunError::Io)?;
            st.blocks = blocks.iter().map(BlockAverage::parts).collect();
            checkpoint::write(dir, sim, st).map_err(RunError::Io)?;
        }
        Ok(())
    };
    // The initial state is production step 0 when there is no equilibration.
    if equil == 0 && !resuming {
        record(&sim, &writer, &mut state);
        stats(&sim, &mut blocks, &mut state);
    }
    let mut interrupted = false;
    let mut failure = None;
    let loop_start = Instant::now();
    let mut done = 0u64;
    while sim.step < total {
        if cfg.stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
            interrupted = true;
            break;
        }
        let next = sim.step + 1;
        if let Err(e) = sim.step(wants(next, scene.output_every)) {
            failure = Some(e);
            break;
        }
        done += 1;
        if sim.step >= equil {
            record(&sim, &writer, &mut state);
            stats(&sim, &mut blocks, &mut state);
        }
        if scene.checkpoint_every > 0
            && sim.step.is_multiple_of(scene.checkpoint_every)
            && sim.step < total
        {
            save(&sim, &writer, &mut state, &blocks)?;
        }
        if sim.step.is_multiple_of(50) || sim.step == total {
            progress(Progress {
                done: sim.step,
                total,
            });
        }
    }
    let loop_seconds = loop_start.elapsed().as_secs_f64();
    // A failed step leaves the last good checkpoint in place; a finished or interrupted run
    // checkpoints its final state so that it can be continued.
    if failure.is_none() {
        save(&sim, &writer, &mut state, &blocks)?;
    }
    if let Some(w) = writer {
        w.finish().map_err(RunError::Io)?;
    }
    let pss = if loop_seconds > 0.0 {
        (n + scene.n_colloids() as u64) as f64 * done as f64 / loop_seconds
    } else {
        0.0
    };
    let colloid = scene.colloid.is_some();
    let summary = RunSummary {
        steps: sim.step.saturating_sub(equil),
        equilibration: equil.min(sim.step),
        dt: scene.dt,
        n_solvent: n,
        colloid,
        threads: cfg.threads,
        wall_seconds: started.elapsed().as_secs_f64(),
        core_seconds: earlier_core_seconds
            + started.elapsed().as_secs_f64() * cfg.threads.max(1) as f64,
        marble: programs,
        particle_steps_per_second: pss,
        temperature: Temperatures {
            solvent: blocks[0].result().into(),
            colloid_translational: colloid.then(|| blocks[1].result().into()),
            colloid_rotational: colloid.then(|| blocks[2].result().into()),
        },
        momentum_max_abs: state.momentum_max,
        interrupted,
        resumed: resuming,
        error: failure.as_ref().map(|e| e.to_string()),
        frames_file: FRAMES_FILE.into(),
        frames: state.frames_written,
    };
    if let Some(dir) = &cfg.out_dir {
        summary.write(dir)?;
    }
    if let Some(e) = failure {
        return Err(RunError::Step(e));
    }
    Ok(Outcome {
        summary,
        steps_done: done,
    })
}

/// Throughput of whole steps without writing anything: `warmup` untimed steps, then `steps`
/// timed ones. Returns (seconds, particle-steps per second).
///
/// # Errors
/// A step fails.
pub fn bench(scene: &Scene, warmup: u64, steps: u64) -> Result<(f64, f64), StepError> {
    bench_steps(scene, warmup, steps).map(|(s, p, _)| (s, p))
}

/// [`bench`], also returning how many of all steps (warm-up included) ran on one thread
/// because that had lately been faster than the team ([`Simulation::solo_steps`]).
pub fn bench_steps(scene: &Scene, warmup: u64, steps: u64) -> Result<(f64, f64, u64), StepError> {
    let mut sim = Simulation::new(scene)?;
    for _ in 0..warmup {
        sim.step(false)?;
    }
    let t0 = Instant::now();
    for k in 0..steps {
        sim.step(k % scene.output_every == 0)?;
    }
    let s = t0.elapsed().as_secs_f64();
    let particles = (sim.n_solvent() + sim.colloids.len()) as f64;
    Ok((s, particles * steps as f64 / s, sim.solo_steps()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("marble-run-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn summary(colloid: bool) -> RunSummary {
        let t = MeanStderr {
            mean: 1.01,
            stderr: 0.002,
        };
        RunSummary {
            steps: 200,
            equilibration: 10,
            dt: 0.01,
            n_solvent: 3993,
            colloid,
            threads: 2,
            wall_seconds: 1.5,
            core_seconds: 3.0,
            marble: vec!["marble 0.1.0 (git 1a2b3c4)".into()],
            particle_steps_per_second: 2.5e6,
            temperature: Temperatures {
                solvent: t,
                colloid_translational: colloid.then_some(t),
                colloid_rotational: colloid.then_some(t),
            },
            momentum_max_abs: 3e-12,
            interrupted: false,
            resumed: false,
            error: None,
            frames_file: FRAMES_FILE.into(),
            frames: 21,
        }
    }

    /// summary.json is written with the documented keys (colloid temperatures only with a
    /// colloid, `error` null) and reads back equal.
    #[test]
    fn run_summary_round_trips_through_summary_json() {
        let d = tmp("summary");
        for colloid in [true, false] {
            let s = summary(colloid);
            s.write(&d).unwrap();
            let j: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.join(SUMMARY_FILE)).unwrap())
                    .unwrap();
            for k in [
                "steps",
                "equilibration",
                "dt",
                "n_solvent",
                "colloid",
                "threads",
                "wall_seconds",
                "core_seconds",
                "marble",
                "particle_steps_per_second",
                "momentum_max_abs",
                "interrupted",
                "resumed",
                "frames_file",
                "frames",
            ] {
                assert!(j.get(k).is_some(), "summary.json lacks {k}");
            }
            assert!(j["error"].is_null());
            assert_eq!(j["temperature"]["solvent"]["stderr"], 0.002);
            assert_eq!(
                j["temperature"].get("colloid_rotational").is_some(),
                colloid
            );
            assert_eq!(RunSummary::read(&d).unwrap(), s);
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A NaN temperature (written as null) reads back as NaN; a missing or foreign file gives
    /// one line naming it.
    #[test]
    fn run_summary_reads_null_as_nan_and_names_a_bad_file() {
        let d = tmp("summary-bad");
        let mut s = summary(false);
        s.temperature.solvent.mean = f64::NAN;
        s.write(&d).unwrap();
        assert!(RunSummary::read(&d)
            .unwrap()
            .temperature
            .solvent
            .mean
            .is_nan());
        std::fs::write(d.join(SUMMARY_FILE), "{\"steps\": 3}").unwrap();
        let e = RunSummary::read(&d).unwrap_err().to_string();
        assert!(
            e.contains("summary.json: not a marble run summary") && e.lines().count() == 1,
            "{e}"
        );
        let e = RunSummary::read(&d.join("nothing"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nothing/summary.json"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Continuing a file after k records cuts what follows and replaces the header, in place
    /// when its length is unchanged and through a copy when it grows: either way the file is
    /// the new header followed by the first k records.
    #[test]
    fn continued_files_get_the_new_header_and_keep_their_records() {
        let d = std::env::temp_dir().join(format!("marble-continue-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join(FRAMES_FILE);
        for scene in [
            "steps = 300",
            "steps = 600",
            &format!("steps = 600\n#{}", "x".repeat(100)),
        ] {
            let old = Header::frames(10, false, "steps = 300");
            let mut bytes = old.to_bytes();
            let records: Vec<u8> = (0..5 * old.record_bytes).map(|i| i as u8).collect();
            bytes.extend_from_slice(&records);
            bytes.extend_from_slice(&[7, 7, 7]); // a torn record after a kill
            std::fs::write(&path, &bytes).unwrap();
            let new = Header::frames(10, false, scene);
            continue_records(&path, &new, 3).unwrap();
            let mut expected = new.to_bytes();
            expected.extend_from_slice(&records[..3 * old.record_bytes as usize]);
            assert!(std::fs::read(&path).unwrap() == expected, "{scene}");
        }
        let new = Header::frames(10, false, "steps = 300");
        let e = continue_records(&path, &new, 100).unwrap_err().to_string();
        assert!(e.contains("holds fewer frames than the checkpoint"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn resume_overrides_allow_only_the_resumable_keys() {
        let ok = [
            "run.steps=10".to_string(),
            "output.checkpoint_every=5".into(),
        ];
        assert!(check_resume_overrides(&ok).is_ok());
        let e = check_resume_overrides(&["run.steps=10".into(), " colloid.gamma = 1".into()])
            .unwrap_err();
        assert!(
            matches!(&e, RunError::ForbiddenChange { key } if key == "colloid.gamma"),
            "{e:?}"
        );
        assert!(e.is_input());
        assert_eq!(
            e.to_string(),
            "--resume with --set colloid.gamma: only run.steps and output.checkpoint_every may change when a run continues"
        );
        let e = resume_scene(Path::new("/nonexistent-run"), &ok).unwrap_err();
        assert!(
            e.is_input()
                && e.to_string()
                    .contains("is /nonexistent-run a run directory?")
        );
    }

    /// An empty scene.toml (a write cut short) is refused, not read as the built-in scene;
    /// the scene and summary are written whole through a renamed temporary file.
    #[test]
    fn an_empty_scene_file_is_not_the_built_in_scene() {
        let d = std::env::temp_dir().join(format!("marble-empty-scene-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("scene.toml"), "").unwrap();
        let e = resume_scene(&d, &[]).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("scene.toml: empty"),
            "{e}"
        );
        write_atomically(&d.join("scene.toml"), b"[run]\nsteps = 3\n").unwrap();
        assert_eq!(resume_scene(&d, &[]).unwrap().steps, 3);
        summary(false).write(&d).unwrap();
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["scene.toml", "summary.json"]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
