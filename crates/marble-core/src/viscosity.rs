//! Runs for the solvent's shear viscosity (the analysis is in marble-analysis::viscosity).
//!
//! * Periodic (sinusoidal) shear: a body force A cos(kz) x̂ on every bead (and, with
//!   `solvent.shear_colloids`, A M cos(kz) x̂ on a colloid of mass M: A is a force per unit
//!   mass), k = 2πn/L_z
//!   (`solvent.shear_mode` = n), drives the steady profile u_x(z) = u₀ cos(kz) with
//!   η(k) k² u₀ = ρ A (Stokes equation with a body force density ρA cos(kz), ρ the mass
//!   density); u₀ = (2/N) Σ v_x,i cos(k z_i) is sampled every step (with colloids, the mode
//!   of the whole momentum density, [`system_mode_amplitude`]).
//! * Green–Kubo: the off-diagonal pressure tensor P_xy, P_xz, P_yz every step at A = 0;
//!   η = V/(kT) ∫₀^∞ ⟨P_xy(0) P_xy(t)⟩ dt.

use crate::scene::Scene;
use crate::sim::{Simulation, StepError};

/// The flow's mode amplitude u₀ = (2/N) Σ v_x,i cos(k z_i) (σ/τ) of the solvent beads.
pub fn mode_amplitude(vx: &[f64], z: &[f64], k: f64) -> f64 {
    2.0 / vx.len().max(1) as f64
        * vx.iter()
            .zip(z)
            .map(|(v, z)| v * (k * z).cos())
            .sum::<f64>()
}

/// The mode amplitude of the whole system's momentum density: with colloids of mass M_c,
/// u₀ = 2 (Σ_i m v_x,i cos kz_i + Σ_c M_c V_x,c cos kz_c) / (N m + Σ_c M_c) (bead mass m = 1),
/// the flow of a suspension driven by the shear's force per unit mass; without colloids exactly
/// [`mode_amplitude`]. In equilibrium ⟨u₀²⟩ = 2kT/M_total.
pub fn system_mode_amplitude(sim: &Simulation, k: f64) -> f64 {
    let beads: f64 = sim
        .vx
        .iter()
        .zip(&sim.z)
        .map(|(v, z)| v * (k * z).cos())
        .sum();
    from_bead_sum(sim, k, beads)
}

/// [`system_mode_amplitude`] right after a step of a sheared scene at k = the scene's shear
/// wavenumber, from the cosines the step's shear force computed
/// ([`Simulation::shear_cosines`]) instead of computing them again: the same value, bit for
/// bit (the same products summed in the same order), without N cosines on one thread.
fn mode_after_step(sim: &Simulation, k: f64) -> f64 {
    let cos = sim.shear_cosines();
    if cos.len() != sim.vx.len() || k != sim.scene.shear_wavenumber() {
        return system_mode_amplitude(sim, k);
    }
    from_bead_sum(sim, k, sim.vx.iter().zip(cos).map(|(v, c)| v * c).sum())
}

/// The system's mode amplitude from the beads' Σ v_x cos(k z) and the colloids' momenta
/// (without colloids [`mode_amplitude`]'s (2/N) Σ, in its order of operations).
fn from_bead_sum(sim: &Simulation, k: f64, beads: f64) -> f64 {
    if sim.colloids.is_empty() {
        return 2.0 / sim.vx.len().max(1) as f64 * beads;
    }
    let (mut p, mut mass) = (beads, sim.vx.len() as f64);
    for (j, c) in sim.colloids.iter().enumerate() {
        let m = sim.scene.colloid_spec(j).mass;
        p += m * c.velocity[0] * (k * c.position[2]).cos();
        mass += m;
    }
    2.0 * p / mass
}

/// Where a measurement run keeps what it needs to continue after it was stopped: a directory
/// of its own (created if missing) and the steps between checkpoints. The directory holds the
/// run's scene (`scene.toml`), the restart checkpoint of marble-core (`checkpoint.bin`, every
/// `every` steps and at the end), the samples so far (`series.f64`, little-endian f64, a whole
/// step's values at a time, appended before each checkpoint) and a lock (`lock`, held while
/// the run is going, where the file system has locks). A run continued from it gives the
/// series of an uninterrupted run, bit for bit; a finished one is read back without a step.
/// The scenes must agree but for their `[output]` table (how often to write or checkpoint
/// changes no result).
///
/// [`remove_restart`] removes these files.
#[derive(Clone, Copy, Debug)]
pub struct Restart<'a> {
    pub dir: &'a std::path::Path,
    pub every: u64,
}

/// File of a restartable run's samples so far.
pub const SERIES_FILE: &str = "series.f64";
/// File of a restartable run's scene.
pub const SCENE_FILE: &str = "scene.toml";
/// Lock file of a restartable run.
pub const LOCK_FILE: &str = "lock";

/// Removes the restart files of [`Restart`] from `dir`, and `dir` itself if nothing else is
/// left in it (a missing `dir`, or one whose run another process holds, is left alone).
///
/// # Errors
/// A file or the directory cannot be removed.
pub fn remove_restart(dir: &std::path::Path) -> std::io::Result<()> {
    use crate::checkpoint::CHECKPOINT_FILE;
    if !dir.exists() {
        return Ok(());
    }
    // A run that another marble is measuring now keeps its files.
    if let Ok(f) = std::fs::File::open(dir.join(LOCK_FILE)) {
        if let Err(std::fs::TryLockError::WouldBlock) = f.try_lock() {
            return Ok(());
        }
    }
    // With the temporary files of a write cut short (checkpoint::write, run::write_atomically).
    let checkpoint_tmp = dir.join(format!("{CHECKPOINT_FILE}.tmp"));
    let scene_tmp = dir.join(SCENE_FILE).with_extension("tmp");
    for f in [SCENE_FILE, SERIES_FILE, CHECKPOINT_FILE, LOCK_FILE]
        .map(|f| dir.join(f))
        .into_iter()
        .chain([checkpoint_tmp, scene_tmp])
    {
        match std::fs::remove_file(&f) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
    }
    remove_if_empty(dir)
}

/// Removes `dir` if it is empty.
///
/// # Errors
/// `dir` is empty and cannot be removed.
pub fn remove_if_empty(dir: &std::path::Path) -> std::io::Result<()> {
    let empty = std::fs::read_dir(dir).is_ok_and(|mut it| it.next().is_none());
    if empty {
        std::fs::remove_dir(dir)
    } else {
        Ok(())
    }
}

/// Why a measurement run stopped.
#[derive(Debug)]
pub enum RunFailure {
    /// A step failed.
    Step(StepError),
    /// Its restart files cannot be written or read (one line naming the file).
    Restart(String),
    /// Its restart directory belongs to another scene, holds corrupt files, or is in use by
    /// another process (one line naming it): bad input.
    Refused(String),
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunFailure::Step(e) => write!(f, "{e}"),
            RunFailure::Restart(e) | RunFailure::Refused(e) => f.write_str(e),
        }
    }
}

impl From<StepError> for RunFailure {
    fn from(e: StepError) -> Self {
        RunFailure::Step(e)
    }
}

/// u₀(t) at the scene's shear wavenumber ([`Scene::shear_wavenumber`]) after `equilibration`
/// steps, one value per step, for the scene's `solvent.shear_force`. `start_profile` (σ/τ) is
/// added to the initial velocities as `start_profile · cos(kz)` (a start near the steady
/// profile shortens the transient); 0 starts from rest. With `restart`, the run continues from
/// the directory's checkpoint if it has one, and checkpoints there as it goes.
///
/// # Errors
/// A step fails, or the restart files (see [`Restart`]).
pub fn shear_profile_amplitude(
    scene: &Scene,
    start_profile: f64,
    restart: Option<Restart>,
    progress: &mut dyn FnMut(u64),
) -> Result<Vec<f64>, RunFailure> {
    let k = scene.shear_wavenumber();
    let start = |sim: &mut Simulation| {
        if start_profile != 0.0 {
            for (v, z) in sim.vx.iter_mut().zip(&sim.z) {
                *v += start_profile * (k * z).cos();
            }
            // The colloids of a sheared suspension start in the profile too (no net momentum
            // from the start beyond the beads' own).
            if scene.shear_colloids {
                for c in &mut sim.colloids {
                    c.velocity[0] += start_profile * (k * c.position[2]).cos();
                }
            }
        }
    };
    drive(scene, restart, 1, false, start, progress, |sim, out| {
        out.push(mode_after_step(sim, k));
    })
}

/// The equilibrium run: P_xy, P_xz, P_yz (ε/σ³) and the mode amplitude u₀ at the scene's shear
/// wavenumber (whose thermal fluctuation the shear error bars are checked against), every
/// production step. With `restart` as for [`shear_profile_amplitude`].
///
/// # Errors
/// A step fails, or the restart files.
pub fn equilibrium_series(
    scene: &Scene,
    restart: Option<Restart>,
    progress: &mut dyn FnMut(u64),
) -> Result<([Vec<f64>; 3], Vec<f64>), RunFailure> {
    let k = scene.shear_wavenumber();
    let flat = drive(
        scene,
        restart,
        4,
        true,
        |_| {},
        progress,
        |sim, out| {
            let p = sim.observables().pressure;
            out.extend_from_slice(&[p[3], p[4], p[5], system_mode_amplitude(sim, k)]);
        },
    )?;
    let mut out: [Vec<f64>; 3] = Default::default();
    let mut mode = Vec::with_capacity(flat.len() / 4);
    for v in flat.chunks_exact(4) {
        for a in 0..3 {
            out[a].push(v[a]);
        }
        mode.push(v[3]);
    }
    Ok((out, mode))
}

/// Runs the scene's equilibration and production, `sample` appending `width` values after
/// every production step (with the step's virial if `virial`), from a fresh simulation
/// (`start` applied) or from the restart directory's checkpoint.
fn drive(
    scene: &Scene,
    restart: Option<Restart>,
    width: usize,
    virial: bool,
    start: impl FnOnce(&mut Simulation),
    progress: &mut dyn FnMut(u64),
    mut sample: impl FnMut(&Simulation, &mut Vec<f64>),
) -> Result<Vec<f64>, RunFailure> {
    let mut sim = Simulation::new(scene)?;
    let total = scene.equilibration + scene.steps;
    let production = |done: u64| done.saturating_sub(scene.equilibration) as usize * width;
    let mut out = Vec::with_capacity(production(total));
    let mut files = match restart {
        Some(r) => Some(RestartFiles::open(
            r, scene, &mut sim, &mut out, total, production,
        )?),
        None => None,
    };
    if sim.step == 0 {
        start(&mut sim);
    } else if sim.step == total {
        progress(total);
    } else {
        // The steps before the last report due (every 100 steps, report_steps) are done.
        progress(sim.step - sim.step % 100);
    }
    let mut kept = out.len();
    for s in sim.step..total {
        let sampled = s >= scene.equilibration;
        sim.step(sampled && virial)?;
        if sampled {
            sample(&sim, &mut out);
        }
        if let Some(f) = &mut files {
            // At the end too, so that a measurement continued later reads a finished run back.
            if (s + 1).is_multiple_of(f.every) || s + 1 == total {
                f.save(&sim, &out[kept..])?;
                kept = out.len();
            }
        }
        report_steps(s, total, progress);
    }
    Ok(out)
}

/// The open restart files of one run.
struct RestartFiles {
    dir: std::path::PathBuf,
    every: u64,
    /// Held (an advisory lock, released when the process ends) while the run goes.
    _lock: std::fs::File,
}

/// A scene's resolved TOML without its `[output]` table, for comparing two scenes' physics.
fn physics_of(toml_text: &str) -> Option<toml::Table> {
    let mut t: toml::Table = toml::from_str(toml_text).ok()?;
    t.remove("output");
    Some(t)
}

impl RestartFiles {
    /// Prepares `r.dir`: a fresh run writes its scene there; a run with a checkpoint of the
    /// same scene continues from it (its samples so far into `out`).
    fn open(
        r: Restart,
        scene: &Scene,
        sim: &mut Simulation,
        out: &mut Vec<f64>,
        total: u64,
        production: impl Fn(u64) -> usize,
    ) -> Result<RestartFiles, RunFailure> {
        use crate::checkpoint::{self, CHECKPOINT_FILE};
        let dir = r.dir.to_path_buf();
        let fail = |p: &std::path::Path, e: std::io::Error| {
            RunFailure::Restart(format!("{}: {e}", p.display()))
        };
        let refuse = |what: String| {
            RunFailure::Refused(format!(
                "{}: {what}; remove the directory to start this run afresh",
                dir.display()
            ))
        };
        std::fs::create_dir_all(&dir).map_err(|e| fail(&dir, e))?;
        let lock_path = dir.join(LOCK_FILE);
        let lock = std::fs::File::create(&lock_path).map_err(|e| fail(&lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(RunFailure::Refused(format!(
                "{}: another marble is measuring this run now; wait for it, or give another --out",
                dir.display()
            )))
            }
            // A file system without locks (some network ones): the run goes unlocked.
            Err(std::fs::TryLockError::Error(_)) => {}
        }
        let scene_path = dir.join(SCENE_FILE);
        let series_path = dir.join(SERIES_FILE);
        let resolved = scene.to_resolved_toml();
        if dir.join(CHECKPOINT_FILE).exists() {
            let saved = std::fs::read_to_string(&scene_path).map_err(|e| {
                if e.kind() == std::io::ErrorKind::NotFound {
                    refuse(format!("a checkpoint without its {SCENE_FILE}"))
                } else {
                    fail(&scene_path, e)
                }
            })?;
            match (physics_of(&saved), physics_of(&resolved)) {
                (Some(a), Some(b)) if a == b => {}
                (None, _) => return Err(refuse(format!("{SCENE_FILE} is not a scene"))),
                _ => return Err(refuse("the checkpoint there is of another scene".into())),
            }
            checkpoint::read(&dir, sim).map_err(RunFailure::Refused)?;
            // Only a damaged directory gets here: the scenes, hence the steps, agree.
            if sim.step > total {
                return Err(refuse(format!(
                    "the checkpoint is at step {}, beyond the run's {total} steps",
                    sim.step
                )));
            }
            let bytes = std::fs::read(&series_path).map_err(|e| fail(&series_path, e))?;
            // Samples appended after the checkpoint's step (a run stopped between the two
            // writes) are cut off: the checkpoint's step decides.
            let need = production(sim.step);
            if bytes.len() / 8 < need {
                return Err(refuse(format!(
                    "{SERIES_FILE} holds {} samples, the checkpoint at step {} needs {need}",
                    bytes.len() / 8,
                    sim.step
                )));
            }
            out.extend(
                bytes[..8 * need]
                    .chunks_exact(8)
                    .map(|b| f64::from_le_bytes(b.try_into().unwrap())),
            );
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&series_path)
                .map_err(|e| fail(&series_path, e))?;
            f.set_len(8 * need as u64)
                .map_err(|e| fail(&series_path, e))?;
        } else {
            crate::run::write_atomically(&scene_path, resolved.as_bytes())
                .map_err(|e| fail(&scene_path, e))?;
            std::fs::File::create(&series_path).map_err(|e| fail(&series_path, e))?;
        }
        Ok(RestartFiles {
            dir,
            every: r.every.max(1),
            _lock: lock,
        })
    }

    /// Appends the samples since the last checkpoint, then checkpoints the simulation.
    fn save(&mut self, sim: &Simulation, new: &[f64]) -> Result<(), RunFailure> {
        use std::io::Write;
        let path = self.dir.join(SERIES_FILE);
        let fail = |e: std::io::Error| RunFailure::Restart(format!("{}: {e}", path.display()));
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(fail)?;
        let bytes: Vec<u8> = new.iter().flat_map(|v| v.to_le_bytes()).collect();
        f.write_all(&bytes).map_err(fail)?;
        f.sync_all().map_err(fail)?;
        crate::checkpoint::write(&self.dir, sim, &crate::checkpoint::RunState::default())
            .map_err(RunFailure::Restart)
    }
}

/// After step `s` (from 0) of `total`: reports the steps finished since the last report, every
/// 100 steps and at the end (so the reports add up to `total`).
fn report_steps(s: u64, total: u64, progress: &mut dyn FnMut(u64)) {
    if (s + 1).is_multiple_of(100) || s + 1 == total {
        progress(s % 100 + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mode amplitude from the step's cached cosines is the one computed afresh, bit for
    /// bit, for the solvent alone and for a sheared suspension; a scene without shear keeps
    /// no cosines.
    #[test]
    fn mode_amplitude_from_the_steps_cosines_is_bit_identical() {
        let cases: [&[&str]; 2] = [
            &["colloid.enabled=false", "box.length=6.0"],
            &[
                "colloid.enabled=true",
                "box.length=11.0",
                "solvent.shear_colloids=true",
            ],
        ];
        for sets in cases {
            let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            all.push("solvent.shear_force=0.05".into());
            all.push("run.integrator=\"shardlow\"".into());
            let scene = Scene::builtin().with_overrides(&all).unwrap();
            let mut sim = Simulation::new(&scene).unwrap();
            let k = scene.shear_wavenumber();
            for _ in 0..20 {
                sim.step(false).unwrap();
                let cos: Vec<f64> = sim.z.iter().map(|z| (k * z).cos()).collect();
                assert_eq!(sim.shear_cosines(), &cos[..], "{sets:?}");
                let (a, b) = (mode_after_step(&sim, k), system_mode_amplitude(&sim, k));
                assert_eq!(a.to_bits(), b.to_bits(), "{sets:?}: {a} against {b}");
            }
        }
        let scene = Scene::builtin()
            .with_overrides(&["colloid.enabled=false".into(), "box.length=6.0".into()])
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        sim.step(false).unwrap();
        assert!(sim.shear_cosines().is_empty());
        let k = 2.0 * std::f64::consts::PI / 6.0;
        assert_eq!(
            mode_after_step(&sim, k).to_bits(),
            system_mode_amplitude(&sim, k).to_bits()
        );
    }

    /// A sheared suspension's run and an equilibrium run, stopped part-way on two threads (by
    /// a progress callback that unwinds, as a signal stops them; the equilibrium run's last
    /// checkpoint in its equilibration) and continued on one from their restart directories,
    /// give the series of uninterrupted runs bit for bit, whatever was appended after the
    /// checkpoint; the progress reports of the two parts add up to the steps; a finished run
    /// is read back without a step; a directory in use, or of another scene, is refused in one
    /// line; removing the restart files leaves a user's own files.
    #[test]
    fn a_stopped_run_continues_from_its_checkpoint_bit_for_bit() {
        let base = std::env::temp_dir().join(format!("marble-restart-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let sets = |extra: &[&str]| {
            let mut all: Vec<String> = [
                "colloid.enabled=true",
                "box.length=11.0",
                "solvent.shear_colloids=true",
                "run.integrator=\"shardlow\"",
                "run.dt=0.03",
                "run.equilibration=30",
                "run.steps=370",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            all.extend(extra.iter().map(|s| s.to_string()));
            Scene::builtin().with_overrides(&all).unwrap()
        };
        let sheared = sets(&["solvent.shear_force=0.05"]);
        // The equilibrium run's last checkpoint before the stop falls in its equilibration.
        let still = sets(&["colloid.enabled=false", "run.equilibration=150"]);
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let whole = two.install(|| shear_profile_amplitude(&sheared, 0.3, None, &mut |_| {}));
        let whole = whole.unwrap();
        let (p_whole, m_whole) = two
            .install(|| equilibrium_series(&still, None, &mut |_| {}))
            .unwrap();
        assert_eq!((whole.len(), m_whole.len()), (370, 370));
        // Stopped at the progress report after step 200 (of 400 and 520), checkpoints every
        // 30 steps: the last at step 180. Run on two threads, continued on one.
        let stop_at = |limit: u64| {
            let mut done = 0;
            move |n: u64| {
                done += n;
                if done >= limit {
                    std::panic::resume_unwind(Box::new("stop"));
                }
            }
        };
        let (dir_s, dir_e) = (base.join("shear"), base.join("equilibrium"));
        let r = |dir| Some(Restart { dir, every: 30 });
        let mut stop = stop_at(200);
        let stopped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            two.install(|| shear_profile_amplitude(&sheared, 0.3, r(&dir_s), &mut stop))
        }));
        assert!(stopped.is_err());
        let ckpt = |d: &std::path::Path, sc: &Scene| {
            let mut sim = Simulation::new(sc).unwrap();
            crate::checkpoint::read(d, &mut sim).unwrap();
            assert!(sim.shear_cosines().is_empty());
            sim.step
        };
        assert_eq!(ckpt(&dir_s, &sheared), 180);
        let mut stop = stop_at(100);
        let stopped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            two.install(|| equilibrium_series(&still, r(&dir_e), &mut stop))
        }));
        assert!(stopped.is_err());
        assert_eq!(ckpt(&dir_e, &still), 90);
        // While a run holds its directory, a second one there is refused.
        let held = std::fs::File::open(dir_s.join(LOCK_FILE)).unwrap();
        held.lock().unwrap();
        let e = shear_profile_amplitude(&sheared, 0.3, r(&dir_s), &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("another marble is measuring"), "{e}");
        drop(held);
        // Samples appended after the checkpoint (whole ones and a torn one) are cut off.
        {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(dir_s.join(SERIES_FILE))
                .unwrap();
            f.write_all(&[7.0f64.to_le_bytes(), 8.0f64.to_le_bytes()].concat())
                .unwrap();
            f.write_all(&[1, 2, 3]).unwrap();
        }
        // How often to checkpoint is no part of the comparison of scenes.
        let later = sheared
            .with_overrides(&["output.checkpoint_every=7".into()])
            .unwrap();
        let mut reported = 0;
        let again = one
            .install(|| shear_profile_amplitude(&later, 0.3, r(&dir_s), &mut |n| reported += n))
            .unwrap();
        assert_eq!(reported, 400);
        let (p_again, m_again) = one
            .install(|| equilibrium_series(&still, r(&dir_e), &mut |_| {}))
            .unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&again), bits(&whole));
        assert_eq!(bits(&m_again), bits(&m_whole));
        for a in 0..3 {
            assert_eq!(bits(&p_again[a]), bits(&p_whole[a]));
        }
        // A finished run is read back without a step: one report of all its steps.
        let mut reports = Vec::new();
        let read = shear_profile_amplitude(&sheared, 0.3, r(&dir_s), &mut |n| reports.push(n));
        assert_eq!(bits(&read.unwrap()), bits(&whole));
        assert_eq!(reports, [400]);
        // The shear run's directory holds a checkpoint of the sheared scene: the still one is
        // refused there, in one line naming it.
        let e = equilibrium_series(&still, r(&dir_s), &mut |_| {}).unwrap_err();
        assert!(matches!(e, RunFailure::Refused(_)));
        let e = e.to_string();
        assert!(e.contains("of another scene") && e.contains("shear"), "{e}");
        assert_eq!(e.lines().count(), 1);
        // Removing the restart files leaves nothing else behind.
        std::fs::write(dir_e.join("notes.txt"), "mine").unwrap();
        remove_restart(&dir_s).unwrap();
        remove_restart(&dir_e).unwrap();
        assert!(!dir_s.exists());
        let left: Vec<_> = std::fs::read_dir(&dir_e)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["notes.txt"]);
        let _ = std::fs::remove_dir_all(&base);
    }

    /// The progress reports of a run add up to its steps, whatever their count.
    #[test]
    fn progress_reports_add_up_to_the_steps() {
        for total in [1, 99, 100, 101, 6132] {
            let mut sum = 0;
            for s in 0..total {
                super::report_steps(s, total, &mut |n| sum += n);
            }
            assert_eq!(sum, total);
        }
    }
}
