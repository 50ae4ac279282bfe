//! Running a scene: equilibration, production with streamed frames, statistics, summary.

use crate::checkpoint::{self, RunState};
use crate::frames::{encode_frame, FrameWriter, Header, FRAMES_FILE, SNAPSHOTS_FILE};
use crate::scene::Scene;
use crate::sim::{Simulation, StepError};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Block averages of a time series: mean and the standard error from the scatter of block means.
#[derive(Clone, Debug)]
pub struct BlockAverage {
    block: u64,
    sum: f64,
    count: u64,
    means: Vec<f64>,
}

impl BlockAverage {
    /// Blocks of `block` samples (at least 1).
    pub fn new(block: u64) -> BlockAverage {
        BlockAverage {
            block: block.max(1),
            sum: 0.0,
            count: 0,
            means: Vec::new(),
        }
    }

    pub fn push(&mut self, x: f64) {
        self.sum += x;
        self.count += 1;
        if self.count == self.block {
            self.means.push(self.sum / self.block as f64);
            self.sum = 0.0;
            self.count = 0;
        }
    }

    /// (mean, standard error) over complete blocks; stderr is NaN-free (0 with < 2 blocks).
    pub fn result(&self) -> (f64, f64) {
        let n = self.means.len();
        if n == 0 {
            let m = if self.count > 0 {
                self.sum / self.count as f64
            } else {
                0.0
            };
            return (m, 0.0);
        }
        let mean = self.means.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return (mean, 0.0);
        }
        let var = self
            .means
            .iter()
            .map(|m| (m - mean) * (m - mean))
            .sum::<f64>()
            / (n - 1) as f64;
        (mean, (var / n as f64).sqrt())
    }
}

/// How a run is carried out.
#[derive(Clone, Debug, Default)]
pub struct RunConfig {
    /// Run directory; `None` writes nothing (benchmarks).
    pub out_dir: Option<PathBuf>,
    /// Set from a signal handler to stop after the current step.
    pub stop: Option<Arc<AtomicBool>>,
    /// Worker threads (recorded in the summary only; the caller owns the pool).
    pub threads: usize,
}

/// Progress of a run, for the caller's progress bar.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub done: u64,
    pub total: u64,
}

/// How a run ended.
#[derive(Debug)]
pub enum RunError {
    Step(StepError),
    Io(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Step(e) => write!(f, "{e}"),
            RunError::Io(e) => f.write_str(e),
        }
    }
}
impl std::error::Error for RunError {}

/// The run's results (written as `summary.json`).
#[derive(Clone, Debug)]
pub struct Summary {
    pub json: serde_json::Value,
    pub interrupted: bool,
    pub steps_done: u64,
    pub particle_steps_per_second: f64,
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
) -> Result<Summary, RunError> {
    drive(scene, cfg, progress, false)
}

/// Continues the run in `cfg.out_dir` from its checkpoint. `sets` may change only `run.steps`
/// and `output.checkpoint_every`: everything else must stay as the run was started.
///
/// # Errors
/// No run directory or checkpoint, a forbidden change, or the errors of [`run`].
pub fn resume(
    sets: &[String],
    cfg: &RunConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<(Scene, Summary), RunError> {
    let dir = cfg
        .out_dir
        .as_ref()
        .ok_or_else(|| RunError::Io("resume needs a run directory".into()))?;
    let sp = dir.join("scene.toml");
    let text = std::fs::read_to_string(&sp).map_err(|e| {
        RunError::Io(format!(
            "{}: cannot read: {e} (is {} a run directory?)",
            sp.display(),
            dir.display()
        ))
    })?;
    let base =
        Scene::from_toml_str(&text).map_err(|e| RunError::Io(format!("{}: {e}", sp.display())))?;
    for s in sets {
        let key = s.split('=').next().unwrap_or("").trim();
        if key != "run.steps" && key != "output.checkpoint_every" {
            return Err(RunError::Io(format!("--resume with --set {key}: only run.steps and output.checkpoint_every may change when a run continues")));
        }
    }
    let scene = base
        .with_overrides(sets)
        .map_err(|e| RunError::Io(e.to_string()))?;
    let summary = drive(&scene, cfg, progress, true)?;
    Ok((scene, summary))
}

fn truncate_records(path: &Path, header: &Header, records: u64) -> Result<(), RunError> {
    let len = header.header_bytes as u64 + records * header.record_bytes as u64;
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| io(path, e))?;
    let have = f.metadata().map_err(|e| io(path, e))?.len();
    if have < len {
        return Err(RunError::Io(format!(
            "{}: holds fewer frames than the checkpoint ({have} < {len} bytes); cannot resume",
            path.display()
        )));
    }
    f.set_len(len).map_err(|e| io(path, e))
}

fn drive(
    scene: &Scene,
    cfg: &RunConfig,
    progress: &mut dyn FnMut(Progress),
    resuming: bool,
) -> Result<Summary, RunError> {
    let started = Instant::now();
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
    let frames_header = Header::frames(n, scene.colloid.is_some(), &resolved);
    let snap_header = Header::snapshots(n, scene.colloid.is_some(), &resolved);
    if resuming {
        let dir = cfg.out_dir.as_ref().unwrap();
        state = checkpoint::read(dir, &mut sim).map_err(RunError::Io)?;
        for (b, saved) in blocks.iter_mut().zip(&state.blocks) {
            *b = BlockAverage {
                block: saved.0,
                sum: saved.1,
                count: saved.2,
                means: saved.3.clone(),
            };
        }
        if sim.step > total {
            return Err(RunError::Io(format!("{}: the checkpoint is at step {}, beyond run.equilibration + run.steps = {total}; raise run.steps", dir.display(), sim.step)));
        }
        truncate_records(&dir.join(FRAMES_FILE), &frames_header, state.frames_written)?;
        if scene.snapshot_every > 0 {
            truncate_records(
                &dir.join(SNAPSHOTS_FILE),
                &snap_header,
                state.snapshots_written,
            )?;
        }
        std::fs::write(dir.join("scene.toml"), &resolved).map_err(|e| io(dir, e))?;
    }
    let writer = match &cfg.out_dir {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
            if !resuming {
                let sp = dir.join("scene.toml");
                std::fs::write(&sp, &resolved).map_err(|e| io(&sp, e))?;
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
                w.write(0, encode_frame(s, &sim.frame_values()));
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
        if sim.colloid.is_some() {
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
            w.flush();
            st.blocks = blocks
                .iter()
                .map(|b| (b.block, b.sum, b.count, b.means.clone()))
                .collect();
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
        (n + scene.colloid.is_some() as u64) as f64 * done as f64 / loop_seconds
    } else {
        0.0
    };
    let ts = blocks[0].result();
    let mut temps = serde_json::json!({
        "solvent": {"mean": ts.0, "stderr": ts.1},
    });
    if scene.colloid.is_some() {
        let a = blocks[1].result();
        let b = blocks[2].result();
        temps["colloid_translational"] = serde_json::json!({"mean": a.0, "stderr": a.1});
        temps["colloid_rotational"] = serde_json::json!({"mean": b.0, "stderr": b.1});
    }
    let json = serde_json::json!({
        "steps": sim.step.saturating_sub(equil),
        "equilibration": equil.min(sim.step),
        "dt": scene.dt,
        "n_solvent": n,
        "colloid": scene.colloid.is_some(),
        "threads": cfg.threads,
        "wall_seconds": started.elapsed().as_secs_f64(),
        "particle_steps_per_second": pss,
        "temperature": temps,
        "momentum_max_abs": state.momentum_max,
        "interrupted": interrupted,
        "resumed": resuming,
        "error": failure.as_ref().map(|e| e.to_string()),
        "frames_file": FRAMES_FILE,
        "frames": state.frames_written,
    });
    if let Some(dir) = &cfg.out_dir {
        let p = dir.join("summary.json");
        std::fs::write(&p, serde_json::to_string_pretty(&json).unwrap() + "\n")
            .map_err(|e| io(&p, e))?;
    }
    if let Some(e) = failure {
        return Err(RunError::Step(e));
    }
    Ok(Summary {
        json,
        interrupted,
        steps_done: done,
        particle_steps_per_second: pss,
    })
}

/// Throughput of whole steps without writing anything: `warmup` untimed steps, then `steps`
/// timed ones. Returns (seconds, particle-steps per second).
///
/// # Errors
/// A step fails.
pub fn bench(scene: &Scene, warmup: u64, steps: u64) -> Result<(f64, f64), StepError> {
    let mut sim = Simulation::new(scene)?;
    for _ in 0..warmup {
        sim.step(false)?;
    }
    let t0 = Instant::now();
    for k in 0..steps {
        sim.step(k % scene.output_every == 0)?;
    }
    let s = t0.elapsed().as_secs_f64();
    let particles = (sim.n_solvent() + sim.colloid.is_some() as usize) as f64;
    Ok((s, particles * steps as f64 / s))
}
