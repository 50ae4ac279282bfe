//! A study as a plan plus runs that execute anywhere: `DIR/plan.json` and the resolved
//! `DIR/runs/<name>/scene.toml` of every run are written first; any executor then runs
//! `marble simulate --resume DIR/runs/<name>` ("start or continue") on each. The local runner
//! (`crate::sweep::run_plan`), a Slurm job array (`submit.sh`) and a row workflow
//! (`workflow.toml`) are three executors of one plan; `marble sweep --status DIR` reads the
//! runs' files to say how far each has got.

use crate::sweep::{scene_difference, SweepError};
use marble_analysis::study::{expand, Plan};
use marble_core::run::{self, RunStatus};
use marble_core::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File name of the plan in a study directory.
pub const PLAN_FILE: &str = "plan.json";
/// The `format` field of a plan file.
const FORMAT: &str = "marble study plan";

/// One run of a plan: its name and directory (relative to the study directory) and the scene
/// overrides that make its scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedRun {
    pub name: String,
    pub dir: PathBuf,
    pub sets: Vec<String>,
}

/// `DIR/plan.json`: the plans (base overrides and grid axes), their runs, and what the
/// analysis at the end takes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    pub format: String,
    pub version: u32,
    pub plans: Vec<Plan>,
    pub runs: Vec<PlannedRun>,
    /// The `marble viscosity` result the analysis takes η from (absolute path), if any.
    pub viscosity: Option<PathBuf>,
    /// The analysis directory, relative to the study directory.
    pub analysis: PathBuf,
}

impl PlanFile {
    /// Reads `dir/plan.json`.
    ///
    /// # Errors
    /// Missing, unreadable or not a marble plan (one line naming the file).
    pub fn read(dir: &Path) -> Result<PlanFile, String> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            format!(
                "{}: cannot read: {e} (is {} a study directory written by marble sweep?)",
                path.display(),
                dir.display()
            )
        })?;
        let p: PlanFile = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a marble study plan: {e}", path.display()))?;
        if p.format != FORMAT || p.version != 1 {
            return Err(format!(
                "{}: not a marble study plan of version 1 (format {:?}, version {})",
                path.display(),
                p.format,
                p.version
            ));
        }
        Ok(p)
    }

    /// The scene of every run, in plan order.
    ///
    /// # Errors
    /// A run's overrides do not make a valid scene.
    pub fn scenes(&self) -> Result<Vec<Scene>, String> {
        self.runs
            .iter()
            .map(|r| {
                Scene::builtin()
                    .with_overrides(&r.sets)
                    .map_err(|e| format!("plan run {}: {e}", r.name))
            })
            .collect()
    }
}

/// The runs of `plans` as the local runner names them (`runs/<name>`).
pub fn planned_runs(plans: &[Plan]) -> Vec<PlannedRun> {
    let mut runs: Vec<PlannedRun> = Vec::new();
    for plan in plans {
        for (name, sets) in expand(plan) {
            let name = if name.is_empty() { "run".into() } else { name };
            if runs.iter().any(|r| r.name == name) {
                continue;
            }
            runs.push(PlannedRun {
                dir: PathBuf::from("runs").join(&name),
                name,
                sets,
            });
        }
    }
    runs
}

/// Writes the plan into `out`: `plan.json` and each run's resolved `scene.toml` (a run
/// directory that already holds a run of another scene is refused; one of the same scene is
/// left as it is). Returns the plan written.
///
/// # Errors
/// A scene is invalid, a run directory holds another scene, or a file cannot be written.
pub fn write_plan(
    plans: &[Plan],
    out: &Path,
    viscosity: Option<&Path>,
) -> Result<PlanFile, SweepError> {
    let runs = planned_runs(plans);
    let mut scenes = Vec::new();
    for r in &runs {
        let sc = Scene::builtin()
            .with_overrides(&r.sets)
            .map_err(|e| SweepError::Input(format!("sweep run {}: {e}", r.name)))?;
        scenes.push(sc);
    }
    let io = |p: &Path, e: std::io::Error| SweepError::Failed(format!("{}: {e}", p.display()));
    for (r, sc) in runs.iter().zip(&scenes) {
        let dir = out.join(&r.dir);
        if let Some((key, old, new)) = scene_difference(&dir, sc) {
            return Err(SweepError::Input(format!(
                "sweep run {}: already holds a run of a different scene (scene key `{key}` = {old}, this sweep wants {new}); use another --out or remove that directory",
                dir.display()
            )));
        }
        let sp = dir.join("scene.toml");
        if !sp.exists() {
            std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
            std::fs::write(&sp, sc.to_resolved_toml()).map_err(|e| io(&sp, e))?;
        }
    }
    let viscosity = viscosity.map(|v| std::fs::canonicalize(v).unwrap_or_else(|_| v.to_path_buf()));
    let plan = PlanFile {
        format: FORMAT.into(),
        version: 1,
        plans: plans.to_vec(),
        runs,
        viscosity,
        analysis: PathBuf::from("analysis"),
    };
    let path = out.join(PLAN_FILE);
    let text = serde_json::to_string_pretty(&plan)
        .map_err(|e| SweepError::Failed(format!("{}: {e}", path.display())))?;
    std::fs::write(&path, text + "\n").map_err(|e| io(&path, e))?;
    Ok(plan)
}

/// One row of `marble sweep --status`.
pub struct StatusRow {
    pub name: String,
    pub status: RunStatus,
    /// Steps reached and in all (equilibration + production).
    pub step: u64,
    pub total: u64,
    /// Core-seconds of the run's invocations so far (wall time × threads), if it wrote a
    /// summary.
    pub core_seconds: Option<f64>,
    /// Core-seconds per bead-step measured by that invocation.
    pub cost: Option<f64>,
    /// Beads (the colloid counted as one).
    pub beads: u64,
}

/// The status of every run of the plan in `dir`.
///
/// # Errors
/// No readable plan, or a run's scene is invalid.
pub fn status(dir: &Path) -> Result<Vec<StatusRow>, String> {
    let plan = PlanFile::read(dir)?;
    let scenes = plan.scenes()?;
    let mut rows = Vec::new();
    for (r, sc) in plan.runs.iter().zip(&scenes) {
        let rd = dir.join(&r.dir);
        let st = run::status(&rd, sc);
        let total = sc.equilibration + sc.steps;
        let summary = run::RunSummary::read(&rd).ok();
        let step = match &st {
            RunStatus::Finished(_) => total,
            RunStatus::Partial { step, .. } => *step,
            _ => 0,
        };
        rows.push(StatusRow {
            name: r.name.clone(),
            status: st,
            step,
            total,
            core_seconds: summary
                .as_ref()
                .map(|s| s.core_seconds.max(s.wall_seconds * s.threads as f64)),
            cost: summary
                .as_ref()
                .filter(|s| s.particle_steps_per_second > 0.0)
                .map(|s| s.threads as f64 / s.particle_steps_per_second),
            beads: sc.n_solvent() as u64 + sc.colloid.is_some() as u64,
        });
    }
    Ok(rows)
}

/// Absolute form of `p` (it need not exist).
pub fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// Slurm options of `marble sweep --backend slurm`.
pub struct SlurmOptions {
    pub partition: Option<String>,
    pub cpus_per_task: usize,
    pub time: Option<String>,
}

/// Single-quotes `s` for a POSIX shell.
fn sh(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Writes `out/slurm/runs.txt` (the runs not finished, one directory per line),
/// `out/slurm/array.sbatch` (one array task per line: `marble simulate --resume DIR`, threads
/// from SLURM_CPUS_PER_TASK, requeue-safe: a preempted task checkpoints on SIGTERM and the
/// requeued one continues), `out/slurm/analyze.sbatch` (the analysis, `marble sweep --plan`)
/// and `out/submit.sh` (sbatch of the array, then of the analysis with
/// `--dependency=afterok` on it; prints both job ids). Returns the number of runs in the array.
///
/// # Errors
/// A file cannot be written, or the plan's scenes are invalid.
pub fn write_slurm(
    out: &Path,
    plan: &PlanFile,
    o: &SlurmOptions,
    marble: &Path,
) -> Result<usize, String> {
    let out = absolute(out);
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let scenes = plan.scenes()?;
    let todo: Vec<PathBuf> = plan
        .runs
        .iter()
        .zip(&scenes)
        .filter(|(r, sc)| !matches!(run::status(&out.join(&r.dir), sc), RunStatus::Finished(_)))
        .map(|(r, _)| out.join(&r.dir))
        .collect();
    let list: String = todo.iter().map(|d| format!("{}\n", d.display())).collect();
    let write = |name: &str, text: &str, exec: bool| -> Result<(), String> {
        let p = if name == "submit.sh" {
            out.join(name)
        } else {
            dir.join(name)
        };
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
        if exec {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755))
                .map_err(|e| format!("{}: {e}", p.display()))?;
        }
        Ok(())
    };
    write("runs.txt", &list, false)?;
    let mut opts = String::new();
    if let Some(p) = &o.partition {
        opts += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        opts += &format!("#SBATCH --time={t}\n");
    }
    let m = sh(&marble.display().to_string());
    let d = sh(&dir.display().to_string());
    let array = format!(
        "#!/bin/bash\n\
         # One task per unfinished run of the study in {out}: start or continue it.\n\
         # Requeue-safe: on SIGTERM (preemption, time limit) marble checkpoints and exits; the\n\
         # requeued task continues from the checkpoint, and a finished run is left alone.\n\
         #SBATCH --job-name=marble-runs\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --signal=TERM@60\n\
         #SBATCH --output={log}/run-%A_%a.log\n\
         {opts}\
         set -eu\n\
         dir=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {d}/runs.txt)\n\
         exec {m} simulate --resume \"$dir\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        out = out.display(),
        cpus = o.cpus_per_task,
        log = dir.display(),
    );
    write("array.sbatch", &array, false)?;
    let analyze = format!(
        "#!/bin/bash\n\
         # The study's analysis, after every run has finished (marble sweep --plan runs what is\n\
         # left, if anything, then analyzes into {out}/analysis).\n\
         #SBATCH --job-name=marble-analyze\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}/analyze-%j.log\n\
         {opts}\
         set -eu\n\
         exec {m} sweep --plan {o} --jobs 1 --quiet\n",
        out = out.display(),
        log = dir.display(),
        o = sh(&out.display().to_string()),
    );
    write("analyze.sbatch", &analyze, false)?;
    let n = todo.len();
    let submit = if n > 0 {
        format!(
            "#!/bin/bash\n\
             # Submits the {n} unfinished runs of this study as one Slurm job array and the\n\
             # analysis after it (written by marble sweep --backend slurm; write it again to\n\
             # leave out the runs that have finished since).\n\
             set -euo pipefail\n\
             array=$(sbatch --parsable --array=0-{last} {d}/array.sbatch | cut -d';' -f1)\n\
             analysis=$(sbatch --parsable --dependency=afterok:\"$array\" {d}/analyze.sbatch | cut -d';' -f1)\n\
             echo \"runs: job array $array ({n} tasks); analysis: job $analysis (after the array)\"\n",
            last = n - 1,
        )
    } else {
        format!(
            "#!/bin/bash\n\
             # Every run of this study has finished: only the analysis is submitted.\n\
             set -euo pipefail\n\
             analysis=$(sbatch --parsable {d}/analyze.sbatch | cut -d';' -f1)\n\
             echo \"runs: none left; analysis: job $analysis\"\n"
        )
    };
    write("submit.sh", &submit, true)?;
    Ok(n)
}

/// Writes a row project into `out`: `workflow.toml` with the workspace `runs/` (each run
/// directory's `value.json` holds its name and overrides), an action `simulate` per directory
/// (`marble simulate --resume`, product `finished`, written only when the run has finished:
/// `summary.json` alone is also written by an interrupted run) and an action `analyze` after
/// it (`marble sweep --plan --if-finished`, into `out/analysis`; product `analyzed` in every
/// run directory, so that a new run makes the analysis due again). The analysis waits, and
/// runs nothing, until every run of the plan has finished: row submits `analyze` for the
/// directories whose `simulate` is complete, which after a stopped or failed run is part of
/// the plan only (and `submit_whole` would then refuse the whole submission, the runs left
/// included).
///
/// # Errors
/// A file cannot be written.
pub fn write_row(out: &Path, plan: &PlanFile, threads: usize, marble: &Path) -> Result<(), String> {
    for r in &plan.runs {
        let p = out.join(&r.dir).join("value.json");
        let v = serde_json::json!({ "name": r.name, "sets": r.sets });
        std::fs::write(&p, format!("{v:#}\n")).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    let m = sh(&marble.display().to_string());
    let text = format!(
        "# A row project (https://row.readthedocs.io) over the runs of this marble study, written\n\
         # by marble sweep --backend row. `row submit` runs what is left, here or on a cluster.\n\
         [workspace]\n\
         path = \"runs\"\n\
         value_file = \"value.json\"\n\
         \n\
         [[action]]\n\
         name = \"simulate\"\n\
         command = \"{m} simulate --resume runs/{{directory}} --threads {threads} && touch runs/{{directory}}/finished\"\n\
         products = [\"finished\"]\n\
         [action.resources]\n\
         threads_per_process = {threads}\n\
         \n\
         [[action]]\n\
         name = \"analyze\"\n\
         command = \"{m} sweep --plan {d} --if-finished --jobs 1 --quiet --runs {{directories}}\"\n\
         previous_actions = [\"simulate\"]\n\
         products = [\"analyzed\"]\n",
        m = m.replace('\\', "\\\\").replace('"', "\\\""),
        d = sh(&absolute(out).display().to_string())
            .replace('\\', "\\\\")
            .replace('"', "\\\""),
    );
    let p = out.join("workflow.toml");
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
}
