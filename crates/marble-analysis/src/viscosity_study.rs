//! The solvent's shear viscosity as `marble viscosity` measures it: which runs, which
//! estimators, how they combine, and the typed `viscosity.json`.
//!
//! A fluid's viscosity depends on the wavenumber of the flow, η(k) = η₀(1 − c k² + …), and
//! hydrodynamics (and Hasimoto's drag) needs η₀ = η(k → 0). Runs (pure solvent):
//! * periodic shear at several wavenumbers k = 2πn/L ([`DEFAULT_WAVES`]: L = 20 with n = 1, 2,
//!   3 and L = 10 with n = 1, k σ = 0.31–0.94), each at two peak shear rates γ̇ = k u₀
//!   ([`DEFAULT_SHEAR_RATES`]) that check linear response: the force amplitude is
//!   A = η k γ̇/ρ (η = [`ETA_GUESS`]), the run starts from the expected profile, discards
//!   [`TRANSIENT_TIMES`] momentum-diffusion times τ_k = ρ/(ηk²) and averages at least
//!   [`MIN_RUN_TIMES`] τ_k; η(k) from the profile's amplitude ([`viscosity::from_shear`]) with
//!   the error of blocks ≥ 2 τ_k long, checked against the thermal error of u₀
//!   ([`viscosity::thermal_stderr`]);
//! * the fit η(k) = η₀(1 − c k²) over the wavenumbers ([`viscosity::fit_k_squared`]): η₀ is
//!   the result `eta`;
//! * one equilibrium run in the smallest box for Green–Kubo on the off-diagonal pressure
//!   ([`viscosity::green_kubo`]), which also measures the thermal fluctuation of u₀.
//!
//! Units: η in m/(στ), A in ε/σ, k in σ⁻¹, γ̇ in τ⁻¹, times in τ.

use crate::diffusion::Estimate;
use crate::result::nan_if_null;
use crate::viscosity;
use marble_core::scene::Scene;
use marble_core::sim::StepError;
use marble_core::stats::block_mean;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The scene keys of the viscosity runs before the user's overrides: production steps per
/// shear run (at least [`MIN_RUN_TIMES`] τ_k) and the least transient.
pub const DEFAULT_OVERRIDES: [&str; 3] = [
    "colloid.enabled=false",
    "run.steps=6000",
    "run.equilibration=500",
];
/// One flow wavelength: the box's side L_z (σ) along the shear axis and mode n, k = 2πn/L_z;
/// the box is a cube of side L_z, or has the sides `transverse` = [L_x, L_y] across the flow's
/// gradient (an elongated box reaches small k at a fraction of a cube's beads).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wave {
    pub length: f64,
    pub mode: u64,
    pub transverse: Option<[f64; 2]>,
}

impl Wave {
    /// A cubic box of side `length`, mode `mode`.
    pub const fn cube(length: f64, mode: u64) -> Wave {
        Wave {
            length,
            mode,
            transverse: None,
        }
    }

    /// k = 2πn/L_z (σ⁻¹).
    pub fn k(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.mode as f64 / self.length
    }

    /// The box's sides [L_x, L_y, L_z] (σ).
    pub fn sides(&self) -> [f64; 3] {
        match self.transverse {
            Some([x, y]) => [x, y, self.length],
            None => [self.length; 3],
        }
    }

    /// The `box.length` value of its scene: `20.0` or `[8.0, 8.0, 40.0]`.
    fn box_value(&self) -> String {
        match self.transverse {
            Some([x, y]) => format!("[{x:?}, {y:?}, {:?}]", self.length),
            None => format!("{:?}", self.length),
        }
    }

    /// The box as `L` (a cube) or `LxxLyxLz`.
    fn box_label(&self) -> String {
        match self.transverse {
            Some([x, y]) => format!("{x}x{y}x{}", self.length),
            None => format!("{}", self.length),
        }
    }
}

impl std::str::FromStr for Wave {
    type Err = String;
    /// `L:n` (a cube, e.g. `20:1`) or `LxxLyxLz:n` (e.g. `8x8x40:1`, the shear along z).
    fn from_str(s: &str) -> Result<Wave, String> {
        let bad = || {
            format!(
                "--waves {s}: expected L:n (cubic box side and mode ≥ 1, e.g. 20:1) or LxxLyxLz:n (box sides and mode, the flow's wavenumber along z, e.g. 8x8x40:1)"
            )
        };
        let (l, n) = s.split_once(':').ok_or_else(bad)?;
        let sides: Vec<f64> = l
            .split('x')
            .map(|v| v.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        let mode: u64 = n.trim().parse().map_err(|_| bad())?;
        if !sides.iter().all(|v| v.is_finite() && *v > 0.0) || mode == 0 {
            return Err(bad());
        }
        match sides[..] {
            [l] => Ok(Wave::cube(l, mode)),
            [x, y, z] if x == z && y == z => Ok(Wave::cube(z, mode)),
            [x, y, z] => Ok(Wave {
                length: z,
                mode,
                transverse: Some([x, y]),
            }),
            _ => Err(bad()),
        }
    }
}

impl std::fmt::Display for Wave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.box_label(), self.mode)
    }
}

/// The wavelengths of the k → 0 fit: k σ = 0.31, 0.63, 0.94 (L = 20) and 0.63 again at
/// L = 10 (the same k in a box of an eighth of the volume: a finite-size check).
pub const DEFAULT_WAVES: [Wave; 4] = [
    Wave::cube(20.0, 1),
    Wave::cube(20.0, 2),
    Wave::cube(20.0, 3),
    Wave::cube(10.0, 1),
];
/// Peak shear rates γ̇ = k u₀ (τ⁻¹) of the two runs at each wavelength. The relative error of
/// η at a fixed γ̇ does not depend on k (u₀ = γ̇/k, thermal error ∝ √τ_k ∝ 1/k), and a
/// non-Newtonian correction is even in γ̇: agreement at 0.1 and 0.2 bounds it at 0.1 by a
/// quarter of the difference.
pub const DEFAULT_SHEAR_RATES: [f64; 2] = [0.1, 0.2];
/// η (m/(στ)) that sets the force amplitudes, the start profile and the transient (the paper's
/// value; the measurement does not depend on it beyond that).
pub const ETA_GUESS: f64 = 1.23;
/// Transient discarded before averaging, in momentum-diffusion times τ_k.
pub const TRANSIENT_TIMES: f64 = 3.0;
/// Shortest production run, in τ_k (at least three blocks of 2 τ_k).
pub const MIN_RUN_TIMES: f64 = 6.0;
/// Green–Kubo cut-off t_c (τ): η averages the running integral over [t_c, 2 t_c].
pub const DEFAULT_GK_CUTOFF: f64 = 2.0;
/// Steps of the equilibrium (Green–Kubo) run (0: none).
pub const DEFAULT_GK_STEPS: u64 = 100_000;
/// Blocks for the Green–Kubo error bars.
pub const BLOCKS: usize = 10;
/// Bead mass (m).
const MASS: f64 = 1.0;
/// Every how many samples of the running Green–Kubo integral `viscosity.json` keeps, and how
/// many at most.
const RUNNING_STRIDE: usize = 10;
const RUNNING_POINTS: usize = 1000;

/// The runs of one viscosity measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct ViscosityPlan {
    /// The equilibrium (Green–Kubo) scene, in the smallest box of the waves.
    pub scene: Scene,
    pub shear: Vec<ShearRun>,
    pub waves: Vec<Wave>,
    pub shear_rates: Vec<f64>,
    pub gk_cutoff: f64,
}

/// One periodic-shear run.
#[derive(Clone, Debug, PartialEq)]
pub struct ShearRun {
    pub wave: Wave,
    /// Peak shear rate γ̇ = k u₀ aimed at (τ⁻¹).
    pub shear_rate: f64,
    /// Force amplitude A = η k γ̇/ρ (ε/σ).
    pub amplitude: f64,
    /// Expected profile amplitude u₀ = γ̇/k, the start profile (σ/τ).
    pub start_profile: f64,
    /// τ_k = ρ/(ηk²) with η = [`ETA_GUESS`] (τ).
    pub tau_k: f64,
    pub scene: Scene,
}

/// Scene keys that the plan sets per run.
const PLANNED_KEYS: [&str; 4] = [
    "box.length",
    "solvent.shear_force",
    "solvent.shear_mode",
    "solvent.shear_colloids",
];

/// The plan for the user's overrides `sets` (after [`DEFAULT_OVERRIDES`]): one shear run per
/// wave and shear rate, and the Green–Kubo run of `gk_steps` steps.
///
/// # Errors
/// An override is invalid or sets a key the plan sets per run, a scene with colloids asks for
/// Green–Kubo (which measures the pure solvent's stress), or no wave or shear rate.
pub fn plan(
    sets: &[String],
    waves: &[Wave],
    shear_rates: &[f64],
    gk_cutoff: f64,
    gk_steps: u64,
) -> Result<ViscosityPlan, String> {
    for s in sets {
        let key = s.split('=').next().unwrap_or("").trim();
        if PLANNED_KEYS.contains(&key) {
            return Err(format!(
                "--set {s}: marble viscosity sets {key} per run; choose the wavelengths with --waves L:n,... and the shear with --shear-rates"
            ));
        }
    }
    if waves.is_empty() || shear_rates.is_empty() {
        return Err(
            "marble viscosity needs at least one wave (--waves) and one shear rate (--shear-rates)"
                .into(),
        );
    }
    // The base scene in the first wave's box, so that colloid positions are checked against
    // a box the runs use (every wave's scene checks its own).
    let mut all: Vec<String> = DEFAULT_OVERRIDES.iter().map(|s| s.to_string()).collect();
    all.push(format!("box.length={}", waves[0].box_value()));
    all.extend_from_slice(sets);
    let mut base = Scene::builtin()
        .with_overrides(&all)
        .map_err(|e| e.to_string())?;
    if base.colloid.is_some() {
        if gk_steps > 0 {
            return Err(format!(
                "marble viscosity --gk-steps {gk_steps} with colloids: Green–Kubo here is the pure solvent's stress; give --gk-steps 0 for a suspension's periodic shear (or drop --set colloid.enabled=true)"
            ));
        }
        // The suspension is sheared as one medium: the force per unit mass on the colloids too.
        // η = ρ_m A/(k²u₀) with u₀ the mode of the whole momentum density holds when the
        // colloids are density-matched (Σ m cos²kz = M_total/2 to sampling); otherwise a
        // colloid's weight in the mode depends on its height.
        for (j, c) in base.colloid_specs().iter().enumerate() {
            let matched = base.density * 4.0 / 3.0 * std::f64::consts::PI * c.radius.powi(3);
            if (c.mass - matched).abs() > 1e-9 * matched {
                return Err(format!(
                    "colloid {j}: mass {} with marble viscosity; a sheared suspension needs density-matched colloids, mass ρ(4π/3)R³ = {matched} (colloid.mass = \"auto\")",
                    c.mass
                ));
            }
        }
        base = base
            .with_overrides(&["solvent.shear_colloids=true".to_string()])
            .map_err(|e| e.to_string())?;
    }
    let mut shear = Vec::new();
    for &wave in waves {
        let k = wave.k();
        let sized = base
            .with_overrides(&[
                format!("box.length={}", wave.box_value()),
                format!("solvent.shear_mode={}", wave.mode),
            ])
            .map_err(|e| format!("wave {wave}: {e}"))?;
        let rho = flow_density(&sized);
        let tau_k = viscosity::momentum_diffusion_time(rho, ETA_GUESS, k);
        let transient = base
            .equilibration
            .max((TRANSIENT_TIMES * tau_k / base.dt).ceil() as u64);
        let steps = base
            .steps
            .max((MIN_RUN_TIMES * tau_k / base.dt).ceil() as u64);
        for &rate in shear_rates {
            let amplitude = ETA_GUESS * k * rate / rho;
            let scene = sized
                .with_overrides(&[
                    format!("solvent.shear_force={amplitude:?}"),
                    format!("run.equilibration={transient}"),
                    format!("run.steps={steps}"),
                ])
                .map_err(|e| format!("wave {wave}: {e}"))?;
            shear.push(ShearRun {
                wave,
                shear_rate: rate,
                amplitude,
                start_profile: rate / k,
                tau_k,
                scene,
            });
        }
    }
    // The smallest box (its volume; the first of equal ones).
    let volume = |w: &Wave| w.sides().iter().product::<f64>();
    let gk_wave = waves
        .iter()
        .copied()
        .reduce(|a, b| if volume(&b) < volume(&a) { b } else { a })
        .expect("at least one wave");
    let scene = base
        .with_overrides(&[
            format!("box.length={}", gk_wave.box_value()),
            format!("run.steps={gk_steps}"),
        ])
        .map_err(|e| format!("Green–Kubo run: {e}"))?;
    Ok(ViscosityPlan {
        scene,
        shear,
        waves: waves.to_vec(),
        shear_rates: shear_rates.to_vec(),
        gk_cutoff,
    })
}

/// Steps between a run's checkpoints: the scene's `output.checkpoint_every`, or
/// [`CHECKPOINT_EVERY`].
fn restart_every(scene: &Scene) -> u64 {
    if scene.checkpoint_every > 0 {
        scene.checkpoint_every
    } else {
        CHECKPOINT_EVERY
    }
}

/// Why a measurement stopped.
#[derive(Debug)]
pub enum MeasureError {
    /// A scene override is invalid (bad input).
    Scene(String),
    /// A run failed.
    Step(StepError),
    /// A run's restart files cannot be written or read (one line naming the file).
    Restart(String),
    /// A run's restart directory is of another scene, corrupt, or in use (bad input, one line).
    Refused(String),
}

impl From<marble_core::viscosity::RunFailure> for MeasureError {
    fn from(e: marble_core::viscosity::RunFailure) -> Self {
        match e {
            marble_core::viscosity::RunFailure::Step(e) => MeasureError::Step(e),
            marble_core::viscosity::RunFailure::Restart(e) => MeasureError::Restart(e),
            marble_core::viscosity::RunFailure::Refused(e) => MeasureError::Refused(e),
        }
    }
}

/// Steps between a measurement run's checkpoints when the scene's `output.checkpoint_every`
/// is 0: 300 τ at dt = 0.03, a few minutes of a 50 000-bead box on one core.
pub const CHECKPOINT_EVERY: u64 = 10_000;

/// The subdirectory of `restart` where a measurement keeps its runs' restart files
/// ([`ViscosityPlan::measure`]).
pub const RESTART_DIR: &str = "restart";

/// The measured series of the runs: the shear profile amplitude u₀ per production step of each
/// shear run (in the plan's order), and of the equilibrium run the three off-diagonal
/// pressures and u₀ at k = 2π/L.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub shear_profiles: Vec<Vec<f64>>,
    pub pressure: [Vec<f64>; 3],
    pub equilibrium_mode: Vec<f64>,
}

impl ViscosityPlan {
    /// Steps of all runs together (for a progress bar).
    pub fn total_steps(&self) -> u64 {
        let gk = if self.scene.steps == 0 {
            0
        } else {
            self.scene.equilibration + self.scene.steps
        };
        self.shear
            .iter()
            .map(|r| r.scene.equilibration + r.scene.steps)
            .sum::<u64>()
            + gk
    }

    /// The restart directories of the runs under `restart/`[`RESTART_DIR`], in the order they
    /// run.
    fn restart_dirs(&self, restart: &Path) -> Vec<std::path::PathBuf> {
        let root = restart.join(RESTART_DIR);
        let mut dirs: Vec<_> = (1..=self.shear.len())
            .map(|i| root.join(format!("shear-{i}")))
            .collect();
        dirs.push(root.join("equilibrium"));
        dirs
    }

    /// Removes the restart files [`ViscosityPlan::measure`] kept under `restart`, and the
    /// directories that held nothing else.
    ///
    /// # Errors
    /// A file cannot be removed (one line naming it).
    pub fn remove_restart(&self, restart: &Path) -> Result<(), String> {
        for d in self.restart_dirs(restart) {
            marble_core::viscosity::remove_restart(&d)
                .map_err(|e| format!("{}: {e}", d.display()))?;
        }
        let root = restart.join(RESTART_DIR);
        marble_core::viscosity::remove_if_empty(&root)
            .map_err(|e| format!("{}: {e}", root.display()))
    }

    /// Runs every scene with marble-core (on the current rayon pool), reporting finished steps
    /// to `progress`, and evaluates them. With `restart`, each run keeps restart files in a
    /// directory of its own under `restart/`[`RESTART_DIR`] (`shear-1`, `shear-2`, … in the
    /// plan's order, `equilibrium`), checkpointing every `output.checkpoint_every` steps
    /// ([`CHECKPOINT_EVERY`] if 0), and a run stopped part-way continues from its last
    /// checkpoint when the same plan is measured again: the same result, bit for bit.
    ///
    /// # Errors
    /// A run fails, or its restart files.
    pub fn measure(
        &self,
        restart: Option<&Path>,
        progress: &mut dyn FnMut(u64),
    ) -> Result<ViscosityResult, MeasureError> {
        let dirs = restart.map(|d| self.restart_dirs(d));
        // Run i's restart files (the shear runs in order, then the equilibrium run).
        let at = |scene: &Scene, i: usize| {
            dirs.as_ref().map(|d| marble_core::viscosity::Restart {
                dir: &d[i],
                every: restart_every(scene),
            })
        };
        let mut shear_profiles = Vec::new();
        for (i, r) in self.shear.iter().enumerate() {
            shear_profiles.push(marble_core::viscosity::shear_profile_amplitude(
                &r.scene,
                r.start_profile,
                at(&r.scene, i),
                progress,
            )?);
        }
        let (pressure, equilibrium_mode) = if self.scene.steps == 0 {
            (Default::default(), Vec::new())
        } else {
            let restart = at(&self.scene, self.shear.len());
            marble_core::viscosity::equilibrium_series(&self.scene, restart, progress)?
        };
        Ok(self.evaluate(&Series {
            shear_profiles,
            pressure,
            equilibrium_mode,
        }))
    }

    /// η(k) per run and wavelength, the k → 0 fit, Green–Kubo and the thermal check, from the
    /// measured series.
    pub fn evaluate(&self, s: &Series) -> ViscosityResult {
        let sc = &self.scene;
        let mut runs: Vec<AmplitudeRun> = Vec::new();
        for (r, u0) in self.shear.iter().zip(&s.shear_profiles) {
            let k = r.wave.k();
            let duration = u0.len() as f64 * r.scene.dt;
            let blocks = viscosity::shear_blocks(duration, r.tau_k);
            let rho = flow_density(&r.scene);
            let e = viscosity::from_shear(u0, r.amplitude, rho, k, blocks);
            let m = block_mean(u0, blocks);
            let tau = viscosity::momentum_diffusion_time(rho, e.value, k);
            let var = flow_mode_variance(&r.scene);
            let thermal_u = viscosity::thermal_stderr(var, tau, duration);
            let thermal = e.value * thermal_u / m.value.abs();
            runs.push(AmplitudeRun {
                shear_rate: r.shear_rate,
                amplitude: r.amplitude,
                u0: Value::from(&m),
                eta: Value::from(&e),
                thermal_stderr: thermal,
                block_to_thermal: e.stderr.map(|s| s / thermal),
                blocks,
                transient_steps: r.scene.equilibration,
                steps: r.scene.steps,
            });
        }
        let wavelengths: Vec<WaveResult> = self
            .waves
            .iter()
            .map(|&wave| {
                let at: Vec<AmplitudeRun> = self
                    .shear
                    .iter()
                    .zip(&runs)
                    .filter(|(r, _)| r.wave == wave)
                    .map(|(_, a)| a.clone())
                    .collect();
                let rho = self
                    .shear
                    .iter()
                    .find(|r| r.wave == wave)
                    .map_or(sc.density, |r| flow_density(&r.scene));
                wave_result(wave, at, rho)
            })
            .collect();
        let (shear_all, k_fit) = k_to_zero(&wavelengths);
        let (gk, running) = if s.pressure[0].is_empty() {
            (
                Estimate {
                    value: f64::NAN,
                    stderr: None,
                },
                Vec::new(),
            )
        } else {
            viscosity::green_kubo(
                [&s.pressure[0], &s.pressure[1], &s.pressure[2]],
                sc.dt,
                sc.volume(),
                sc.kt,
                self.gk_cutoff,
                BLOCKS,
            )
        };
        let mode_check = (!s.equilibrium_mode.is_empty()).then(|| {
            let u = &s.equilibrium_mode;
            let k = sc.shear_wavenumber();
            let duration = u.len() as f64 * sc.dt;
            let tau = viscosity::momentum_diffusion_time(flow_density(sc), shear_all.value, k);
            let blocks = viscosity::shear_blocks(duration, tau);
            let sq: Vec<f64> = u.iter().map(|x| x * x).collect();
            let expected = flow_mode_variance(sc);
            let mean = block_mean(u, blocks);
            ModeCheck {
                k,
                length: sc.box_lengths[2],
                transverse: transverse_of(sc),
                n_beads: sc.n_solvent(),
                variance: Value::from(&block_mean(&sq, blocks)),
                expected_variance: expected,
                mean: Value::from(&mean),
                thermal_stderr: viscosity::thermal_stderr(expected, tau, duration),
                blocks,
            }
        });
        let amplitudes: BTreeMap<String, AmplitudeEstimate> = self
            .shear
            .iter()
            .zip(&runs)
            .map(|(r, a)| {
                (
                    format!(
                        "L={},n={},A={}",
                        r.wave.box_label(),
                        r.wave.mode,
                        a.amplitude
                    ),
                    AmplitudeEstimate {
                        value: a.eta.value,
                        stderr: a.eta.stderr,
                        amplitude: a.amplitude,
                    },
                )
            })
            .collect();
        ViscosityResult {
            eta: Value::from(&shear_all),
            methods: Methods {
                sinusoidal_shear: ShearMethod {
                    value: shear_all.value,
                    stderr: shear_all.stderr,
                    amplitudes,
                },
                green_kubo: GreenKuboMethod {
                    value: gk.value,
                    stderr: gk.stderr,
                    window: [self.gk_cutoff, 2.0 * self.gk_cutoff],
                },
            },
            wavelengths,
            k_fit,
            equilibrium_mode: mode_check,
            scene: SceneRecord {
                box_length: sc.box_lengths[2],
                transverse: transverse_of(sc),
                colloids: self.shear.first().map_or(0, |r| r.scene.n_colloids()),
                mass_density: self
                    .shear
                    .first()
                    .filter(|r| r.scene.n_colloids() > 0)
                    .map(|r| flow_density(&r.scene)),
                density: sc.density,
                gamma: sc.solvent_gamma,
                cutoff: sc.cutoff,
                kt: sc.kt,
                dt: sc.dt,
                steps_per_run: sc.steps,
                integrator: Some(sc.integrator.name().to_string()),
            },
            green_kubo_running: running
                .iter()
                .step_by(RUNNING_STRIDE)
                .take(RUNNING_POINTS)
                .copied()
                .collect(),
        }
    }
}

/// The mass density ρ_m of the driven medium (m/σ³): the solvent's ρ m without colloids, and
/// (N m + Σ_c M_c)/V with them (the shear's force is per unit mass, so ρ_m A is its density).
fn flow_density(s: &Scene) -> f64 {
    if s.n_colloids() == 0 {
        s.density
    } else {
        flow_mass(s) / s.volume()
    }
}

/// N m + Σ_c M_c (m).
fn flow_mass(s: &Scene) -> f64 {
    s.n_solvent() as f64 * MASS + s.colloid_specs().iter().map(|c| c.mass).sum::<f64>()
}

/// ⟨u₀²⟩ in equilibrium, 2kT/(N m) (and 2kT/(N m + Σ M) with colloids,
/// marble_core::viscosity::system_mode_amplitude).
fn flow_mode_variance(s: &Scene) -> f64 {
    if s.n_colloids() == 0 {
        viscosity::mode_variance(s.n_solvent(), s.kt, MASS)
    } else {
        2.0 * s.kt / flow_mass(s)
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// [L_x, L_y] of a scene's box unless it is a cube.
fn transverse_of(s: &Scene) -> Option<[f64; 2]> {
    let [x, y, _] = s.box_lengths;
    s.cubic_length().is_none().then_some([x, y])
}

/// One wavelength's result from its runs: η(k) combined by inverse variance (each run with
/// max(block, thermal) error), the largest
/// pairwise difference in σ (linear response) and τ_k = ρ/(η(k) k²).
fn wave_result(wave: Wave, runs: Vec<AmplitudeRun>, density: f64) -> WaveResult {
    // Each run counts with the larger of its block and thermal errors: with the 3–5 blocks of
    // 2 τ_k that a long-wavelength run affords, a block error alone can come out far too small.
    let est: Vec<Estimate> = runs
        .iter()
        .map(|a| Estimate {
            value: a.eta.value,
            stderr: a.eta.stderr.map(|s| s.max(a.thermal_stderr)),
        })
        .collect();
    let combined = viscosity::combine(&est);
    let mut z: Option<f64> = None;
    for (i, a) in est.iter().enumerate() {
        for b in &est[i + 1..] {
            if let (Some(sa), Some(sb)) = (a.stderr, b.stderr) {
                let zi = (a.value - b.value).abs() / (sa * sa + sb * sb).sqrt();
                z = Some(z.map_or(zi, |x: f64| x.max(zi)));
            }
        }
    }
    let k = wave.k();
    WaveResult {
        k,
        length: wave.length,
        transverse: wave.transverse,
        mode: wave.mode,
        tau_k: viscosity::momentum_diffusion_time(density, combined.value, k),
        eta: Value::from(&combined),
        linear_response_z: z,
        amplitudes: runs,
    }
}

/// η₀ from the wavelengths: the k² fit (errors × max(1, √(χ²/dof))), or with a single
/// wavenumber the inverse-variance mean and no fit.
fn k_to_zero(wavelengths: &[WaveResult]) -> (Estimate, Option<KFitRecord>) {
    let points: Vec<(f64, f64, f64)> = wavelengths
        .iter()
        .map(|w| (w.k, w.eta.value, w.eta.stderr.unwrap_or(f64::NAN)))
        .collect();
    match viscosity::fit_k_squared(&points) {
        Some(f) => {
            let scale = chi2_scale(&f);
            let eta0 = Value {
                value: f.eta0,
                stderr: Some(f.eta0_stderr * scale),
            };
            (
                Estimate {
                    value: eta0.value,
                    stderr: eta0.stderr,
                },
                Some(KFitRecord {
                    eta0,
                    c: Value {
                        value: f.c,
                        stderr: Some(f.c_stderr * scale),
                    },
                    chi2_dof: (f.dof > 0).then(|| f.chi2 / f.dof as f64),
                    dof: f.dof,
                    error_scale: scale,
                }),
            )
        }
        None => (
            viscosity::combine(
                &wavelengths
                    .iter()
                    .map(|w| Estimate {
                        value: w.eta.value,
                        stderr: w.eta.stderr,
                    })
                    .collect::<Vec<_>>(),
            ),
            None,
        ),
    }
}

/// Merges the results of `marble viscosity` runs on parts of one study (the same solvent,
/// integrator and dt; different waves or shear rates): the runs of each wavelength together,
/// the k → 0 fit over all, Green–Kubo and the thermal check from the part with the longest
/// equilibrium run. Every run is seeded by its own scene, so the parts together are the
/// study run at once.
///
/// # Errors
/// No parts, a part from before the k → 0 study, or parts of different solvents.
pub fn merge(parts: &[ViscosityResult]) -> Result<ViscosityResult, String> {
    let first = parts.first().ok_or("nothing to merge")?;
    let same = |a: &SceneRecord, b: &SceneRecord| {
        (a.density, a.gamma, a.cutoff, a.kt, a.dt, &a.integrator)
            == (b.density, b.gamma, b.cutoff, b.kt, b.dt, &b.integrator)
            && a.colloids == 0
            && b.colloids == 0
    };
    let mut by_wave: Vec<(Wave, Vec<AmplitudeRun>)> = Vec::new();
    let mut amplitudes = BTreeMap::new();
    for p in parts {
        if p.wavelengths.is_empty() {
            return Err("a viscosity.json without wavelengths (older than the k → 0 study) cannot be merged".into());
        }
        if !same(&p.scene, &first.scene) {
            return Err("the parts are of different solvents, integrators or time steps, or a part is a suspension's (only solvent parts are merged)".into());
        }
        for w in &p.wavelengths {
            let wave = Wave {
                length: w.length,
                mode: w.mode,
                transverse: w.transverse,
            };
            match by_wave.iter_mut().find(|(x, _)| *x == wave) {
                Some((_, runs)) => runs.extend(w.amplitudes.iter().cloned()),
                None => by_wave.push((wave, w.amplitudes.clone())),
            }
        }
        amplitudes.extend(
            p.methods
                .sinusoidal_shear
                .amplitudes
                .iter()
                .map(|(k, v)| (k.clone(), v.clone())),
        );
    }
    let gk_part = parts
        .iter()
        .filter(|p| p.methods.green_kubo.value.is_finite())
        .max_by_key(|p| p.scene.steps_per_run)
        .unwrap_or(first);
    let wavelengths: Vec<WaveResult> = by_wave
        .into_iter()
        .map(|(w, runs)| wave_result(w, runs, first.scene.density))
        .collect();
    let (eta0, k_fit) = k_to_zero(&wavelengths);
    Ok(ViscosityResult {
        eta: Value::from(&eta0),
        methods: Methods {
            sinusoidal_shear: ShearMethod {
                value: eta0.value,
                stderr: eta0.stderr,
                amplitudes,
            },
            green_kubo: gk_part.methods.green_kubo.clone(),
        },
        wavelengths,
        k_fit,
        equilibrium_mode: gk_part.equilibrium_mode.clone(),
        scene: gk_part.scene.clone(),
        green_kubo_running: gk_part.green_kubo_running.clone(),
    })
}

/// √(χ²/dof) when it exceeds 1 (the points scatter more than their errors), else 1.
fn chi2_scale(f: &viscosity::KSquaredFit) -> f64 {
    if f.dof > 0 {
        (f.chi2 / f.dof as f64).sqrt().max(1.0)
    } else {
        1.0
    }
}

/// One shear run's result (`wavelengths[].amplitudes[]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AmplitudeRun {
    /// Peak shear rate aimed at, γ̇ = k u₀ (τ⁻¹).
    pub shear_rate: f64,
    /// Force amplitude A (ε/σ).
    pub amplitude: f64,
    /// Measured profile amplitude (σ/τ), block error.
    pub u0: Value,
    /// η(k) (m/(στ)), block error.
    pub eta: Value,
    /// The thermal error of η(k) from the fluctuation of u₀ (2 τ_k ⟨δu₀²⟩/T, ⟨δu₀²⟩ = 2kT/(Nm)).
    pub thermal_stderr: f64,
    /// Block error / thermal error (≈ 0.75–1 for blocks of 2 τ_k, see docs/viscosity.md).
    pub block_to_thermal: Option<f64>,
    pub blocks: usize,
    pub transient_steps: u64,
    pub steps: u64,
}

/// One wavelength (`wavelengths[]`): η(k) of its runs combined by inverse variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WaveResult {
    /// k = 2πn/L_z (σ⁻¹).
    pub k: f64,
    /// L_z (σ): the box's side along the shear axis (all sides for a cube).
    pub length: f64,
    /// [L_x, L_y] (σ) of an elongated box; absent for a cube.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transverse: Option<[f64; 2]>,
    pub mode: u64,
    /// ρ/(η(k) k²) (τ).
    pub tau_k: f64,
    pub eta: Value,
    /// Largest |η_a − η_b|/σ between the shear rates (linear response: ≲ 2).
    pub linear_response_z: Option<f64>,
    pub amplitudes: Vec<AmplitudeRun>,
}

/// `k_fit`: η(k) = η₀(1 − c k²), errors scaled by `error_scale` = max(1, √(χ²/dof)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KFitRecord {
    pub eta0: Value,
    /// c (σ²).
    pub c: Value,
    pub chi2_dof: Option<f64>,
    pub dof: usize,
    pub error_scale: f64,
}

/// `equilibrium_mode`: the thermal fluctuation of u₀ in the equilibrium run against 2kT/(Nm),
/// and the block error of its mean against √(2 τ_k ⟨δu₀²⟩/T).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeCheck {
    pub k: f64,
    /// L_z (σ).
    pub length: f64,
    /// [L_x, L_y] (σ) of an elongated box; absent for a cube.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transverse: Option<[f64; 2]>,
    pub n_beads: usize,
    /// ⟨u₀²⟩ measured, block error ((σ/τ)²).
    pub variance: Value,
    /// 2kT/(Nm).
    pub expected_variance: f64,
    /// ⟨u₀⟩ (0 expected), block error.
    pub mean: Value,
    /// The thermal error of ⟨u₀⟩.
    pub thermal_stderr: f64,
    pub blocks: usize,
}

/// A value with its standard error (`eta`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Value {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub stderr: Option<f64>,
}

impl From<&Estimate> for Value {
    fn from(e: &Estimate) -> Value {
        Value {
            value: e.value,
            stderr: e.stderr,
        }
    }
}

/// η at one shear amplitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AmplitudeEstimate {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub stderr: Option<f64>,
    pub amplitude: f64,
}

/// `methods.sinusoidal_shear`: η₀ of the k → 0 fit, and each run (keyed `L=<L>,n=<n>,A=<A>`;
/// `A=<A>` in older files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShearMethod {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub stderr: Option<f64>,
    pub amplitudes: BTreeMap<String, AmplitudeEstimate>,
}

/// `methods.green_kubo`, with its plateau window [t_c, 2 t_c] (τ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GreenKuboMethod {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub stderr: Option<f64>,
    pub window: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Methods {
    pub sinusoidal_shear: ShearMethod,
    pub green_kubo: GreenKuboMethod,
}

/// The solvent the viscosity belongs to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// The Green–Kubo run's L_z (σ; every side for a cube).
    pub box_length: f64,
    /// [L_x, L_y] (σ) of an elongated Green–Kubo box; absent for a cube.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transverse: Option<[f64; 2]>,
    pub density: f64,
    pub gamma: f64,
    pub cutoff: f64,
    #[serde(rename = "kT")]
    pub kt: f64,
    pub dt: f64,
    /// Steps of the Green–Kubo run (the shear runs' are in `wavelengths`).
    pub steps_per_run: u64,
    /// The integrator (absent in files before the k → 0 study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<String>,
    /// Colloids in the sheared box: a suspension's effective viscosity, not the solvent's
    /// (absent: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub colloids: usize,
    /// The suspension's mass density ρ_m = (N m + Σ M)/V (m/σ³) that converts A into the force
    /// density; absent for the pure solvent (ρ m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_density: Option<f64>,
}

/// The content of `viscosity.json`: `eta` is η₀ = η(k → 0) (in files before the k → 0 study,
/// shear at L = 10 combined with Green–Kubo).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViscosityResult {
    /// The combined estimate (m/(στ)).
    pub eta: Value,
    pub methods: Methods,
    /// η(k) per wavelength (empty in files before the k → 0 study).
    #[serde(default)]
    pub wavelengths: Vec<WaveResult>,
    /// The k → 0 fit (absent with one wavelength and in older files).
    #[serde(default)]
    pub k_fit: Option<KFitRecord>,
    /// The thermal check of the mode amplitude (absent in older files).
    #[serde(default)]
    pub equilibrium_mode: Option<ModeCheck>,
    pub scene: SceneRecord,
    /// Every 10th sample of the running Green–Kubo integral (at most 1000).
    #[serde(deserialize_with = "nan_if_null_vec")]
    pub green_kubo_running: Vec<f64>,
}

impl ViscosityResult {
    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a viscosity result serialises") + "\n"
    }

    /// Writes `viscosity.json` (or any path), whole or not at all (through a `.part` file).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        // Written beside and renamed, so that a file of this name is always whole (a
        // resumable study counts a run as finished when it exists).
        let part = path.with_extension("json.part");
        std::fs::write(&part, self.to_json())
            .and_then(|_| std::fs::rename(&part, path))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Where η came from, for reports: `measured by marble viscosity: 1.2000 ± 0.0100 (FILE)`.
    pub fn source(&self, path: &Path) -> String {
        let s = self
            .eta
            .stderr
            .map(|s| format!(" ± {s:.4}"))
            .unwrap_or_default();
        format!(
            "measured by marble viscosity: {:.4}{s} ({})",
            self.eta.value,
            path.display()
        )
    }
}

/// Reads a `viscosity.json` and checks that its η is a positive number.
///
/// # Errors
/// Unreadable, not JSON, not a viscosity result, or no positive `eta.value`.
pub fn read_viscosity(path: &Path) -> Result<ViscosityResult, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let no_eta =
        || format!("{name}: no positive eta.value (a marble viscosity result is expected)");
    let r: ViscosityResult = serde_json::from_str(&text).map_err(|e| {
        if e.is_data() {
            no_eta()
        } else {
            format!("{name}: not JSON: {e}")
        }
    })?;
    if !(r.eta.value > 0.0 && r.eta.value.is_finite()) {
        return Err(no_eta());
    }
    Ok(r)
}

fn nan_if_null_vec<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(sets: &[&str], waves: &[Wave], rates: &[f64], gk_steps: u64) -> ViscosityPlan {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        plan(&sets, waves, rates, 0.5, gk_steps).unwrap()
    }

    const W6: Wave = Wave::cube(6.0, 1);

    #[test]
    fn the_plan_runs_each_wave_at_each_shear_rate_with_a_transient_of_three_diffusion_times() {
        let p = plan(&[], &DEFAULT_WAVES, &DEFAULT_SHEAR_RATES, 2.0, 1000).unwrap();
        assert!(p.scene.colloid.is_none());
        assert_eq!(p.scene.cubic_length(), Some(10.0));
        assert_eq!(p.scene.steps, 1000);
        assert_eq!(p.shear.len(), 8);
        let r = &p.shear[1];
        assert_eq!((r.wave, r.shear_rate), (DEFAULT_WAVES[0], 0.2));
        let k = 2.0 * std::f64::consts::PI / 20.0;
        assert!((r.scene.shear_wavenumber() - k).abs() < 1e-15);
        assert_eq!(r.scene.shear_mode, 1);
        assert!((r.amplitude - ETA_GUESS * k * 0.2 / 3.0).abs() < 1e-15);
        assert_eq!(r.scene.shear_force, r.amplitude);
        assert!((r.start_profile - 0.2 / k).abs() < 1e-15);
        let tau = 3.0 / (ETA_GUESS * k * k);
        assert_eq!(r.scene.equilibration, (3.0 * tau / 0.01).ceil() as u64);
        assert_eq!(r.scene.steps, (6.0 * tau / 0.01).ceil() as u64);
        // n = 3: τ_k is short, the default run length and the least transient apply.
        let r = &p.shear[4];
        assert_eq!(r.scene.shear_mode, 3);
        assert_eq!(r.scene.steps, 6000);
        assert!(r.scene.equilibration >= 500);
        assert_eq!(p.shear[6].scene.cubic_length(), Some(10.0));
        assert_eq!(
            p.total_steps(),
            p.shear
                .iter()
                .map(|r| r.scene.equilibration + r.scene.steps)
                .sum::<u64>()
                + 500
                + 1000
        );
        // The integrator and dt pass through to every run.
        let p = small(
            &["run.integrator=shardlow", "run.dt=0.03"],
            &[W6],
            &[0.1],
            100,
        );
        assert_eq!(p.shear[0].scene.dt, 0.03);
        assert_eq!(p.scene.integrator.name(), "shardlow");
        assert_eq!(p.shear[0].scene.integrator.name(), "shardlow");
        for (sets, what) in [
            (vec!["colloid.enabled=true".to_string()], "colloid's reach"),
            (vec!["box.length=12".to_string()], "--waves"),
            (vec!["solvent.shear_mode=2".to_string()], "--waves"),
            (vec!["run.dt=-1".to_string()], "run.dt"),
        ] {
            let e = plan(&sets, &[W6], &[0.1], 1.0, 100).unwrap_err();
            assert!(e.contains(what), "{e}");
        }
        assert!(plan(&[], &[], &[0.1], 1.0, 100).is_err());
        assert_eq!("20:3".parse::<Wave>().unwrap().mode, 3);
        for bad in [
            "20",
            "20:0",
            "x:1",
            "-5:1",
            "8x40:1",
            "8x8x0:1",
            "8x8x40x2:1",
        ] {
            assert!(bad.parse::<Wave>().unwrap_err().contains("L:n"), "{bad}");
        }
    }

    /// `LxxLyxLz:n` plans an elongated box with the flow's wavenumber along z, and the
    /// Green–Kubo run takes the smallest box by volume.
    #[test]
    fn an_elongated_wave_runs_in_its_box_with_k_along_z() {
        let long: Wave = "6x6x24:1".parse().unwrap();
        assert_eq!(long.transverse, Some([6.0, 6.0]));
        assert_eq!(long.to_string(), "6x6x24:1");
        assert_eq!("7x7x7:2".parse::<Wave>().unwrap(), Wave::cube(7.0, 2));
        let p = small(&[], &[Wave::cube(10.0, 1), long], &[0.1], 100);
        let r = &p.shear[1];
        assert_eq!(r.scene.box_lengths, [6.0, 6.0, 24.0]);
        assert_eq!(r.scene.cubic_length(), None);
        let k = 2.0 * std::f64::consts::PI / 24.0;
        assert!((r.scene.shear_wavenumber() - k).abs() < 1e-15);
        assert_eq!(r.scene.n_solvent(), 3 * 6 * 6 * 24);
        // 864 σ³ against the cube's 1000.
        assert_eq!(p.scene.box_lengths, [6.0, 6.0, 24.0]);
    }

    /// A suspension's periodic shear: the colloids are part of the driven medium, whose mass
    /// density ρ_m = (N m + Σ M)/V sets the force amplitude for the shear rate, and whose
    /// equilibrium mode fluctuates by 2kT/(N m + Σ M); Green–Kubo is refused with colloids.
    #[test]
    fn a_suspension_is_sheared_as_one_medium() {
        let sets = [
            "colloid.enabled=true",
            "colloids=[{position=[6.0, 6.0, 3.0]},{position=[6.0, 6.0, 15.0]}]",
        ];
        let w: Wave = "12x12x24:1".parse().unwrap();
        let p = small(&sets, &[w], &[0.1], 0);
        let sc = &p.shear[0].scene;
        assert_eq!(sc.n_colloids(), 2);
        let mass = sc.n_solvent() as f64 + 2.0 * sc.colloid_spec(0).mass;
        let rho = mass / (12.0 * 12.0 * 24.0);
        assert!((flow_density(sc) - rho).abs() < 1e-15);
        // Density-matched colloids (mass "auto" = ρ V_c): ρ_m is the solvent's ρ to rounding.
        assert!((rho - 3.0).abs() < 1e-3, "{rho}");
        assert!((p.shear[0].amplitude - ETA_GUESS * w.k() * 0.1 / rho).abs() < 1e-15);
        assert!((flow_mode_variance(sc) - 2.0 / mass).abs() < 1e-18);
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let e = plan(&sets, &[w], &[0.1], 0.5, 100).unwrap_err();
        assert!(e.contains("--gk-steps 0"), "{e}");
    }

    /// The thermal error of the flow amplitude: in equilibrium (A = 0, L = 5, N = 375,
    /// 20000 steps = 200 τ, and a box of 4 × 4 × 8 σ, N = 384, 400 τ; fixed seed) u₀ = (2/N) Σ v_x cos(kz) fluctuates with
    /// ⟨δu₀²⟩ = 2kT/(Nm) within 3 block errors, and the block error of its mean agrees with
    /// √(2 τ_k ⟨δu₀²⟩/T), τ_k = ρ/(ηk²) (η = 1.23), within 3 times the relative uncertainty
    /// 1/√(2(B − 1)) of a B-block error.
    #[test]
    fn mode_amplitude_fluctuates_by_2kt_over_nm_and_averages_with_time_1_over_nu_k2() {
        // The cube, and a box elongated along the shear axis (momentum diffusion across
        // the short sides of its cell list).
        for (wave, steps, beads) in [("5:1", 20000, 375), ("4x4x8:1", 40000, 384)] {
            let w: Wave = wave.parse().unwrap();
            let p = small(&["run.seed=11"], &[w], &[0.1], steps);
            let (_, u) =
                marble_core::viscosity::equilibrium_series(&p.scene, None, &mut |_| {}).unwrap();
            let sc = &p.scene;
            let n = sc.n_solvent();
            assert_eq!(n, beads);
            let expected = viscosity::mode_variance(n, sc.kt, MASS);
            let blocks = 10;
            let sq: Vec<f64> = u.iter().map(|x| x * x).collect();
            let var = block_mean(&sq, blocks);
            let vs = var.stderr.unwrap();
            assert!(
                (var.value - expected).abs() < 3.0 * vs,
                "{wave}: ⟨u₀²⟩ = {} ± {vs}, 2kT/(Nm) = {expected}",
                var.value
            );
            let k = sc.shear_wavenumber();
            let tau = viscosity::momentum_diffusion_time(sc.density, ETA_GUESS, k);
            let duration = u.len() as f64 * sc.dt;
            assert!(
                duration / blocks as f64 > 10.0 * tau,
                "{wave}: blocks ≫ τ_k"
            );
            let thermal = viscosity::thermal_stderr(expected, tau, duration);
            let block = block_mean(&u, blocks).stderr.unwrap();
            let tol = 3.0 / (2.0 * (blocks as f64 - 1.0)).sqrt();
            assert!(
                (block / thermal - 1.0).abs() < tol,
                "{wave}: block error {block}, thermal {thermal}"
            );
        }
    }

    /// Linear response: a shear run at L = 6 (n = 1, 10000 steps each, fixed seed) at peak
    /// shear rates 0.1 and 0.2 gives the same η within 3 combined errors, each error below
    /// 15 % and within a factor 2 of the thermal error; the study's record holds them.
    #[test]
    fn shear_at_two_amplitudes_gives_the_same_viscosity() {
        let p = small(&["run.steps=10000"], &[W6], &DEFAULT_SHEAR_RATES, 200);
        let r = p.measure(None, &mut |_| {}).unwrap();
        let w = &r.wavelengths[0];
        assert_eq!(w.amplitudes.len(), 2);
        let (a, b) = (&w.amplitudes[0].eta, &w.amplitudes[1].eta);
        let (sa, sb) = (
            a.stderr.unwrap().max(w.amplitudes[0].thermal_stderr),
            b.stderr.unwrap().max(w.amplitudes[1].thermal_stderr),
        );
        println!("η(0.1) = {} ± {sa}, η(0.2) = {} ± {sb}", a.value, b.value);
        assert!((a.value - b.value).abs() < 3.0 * (sa * sa + sb * sb).sqrt());
        assert!(
            (w.linear_response_z.unwrap() - (a.value - b.value).abs() / (sa * sa + sb * sb).sqrt())
                .abs()
                < 1e-12
        );
        for x in &w.amplitudes {
            assert!(x.eta.stderr.unwrap() < 0.15 * x.eta.value, "{x:?}");
            let q = x.block_to_thermal.unwrap();
            assert!((0.5..2.0).contains(&q), "{x:?}");
        }
        assert!(r.k_fit.is_none(), "one wavelength: no fit");
        assert!((r.eta.value - w.eta.value).abs() < 1e-12);
        assert_eq!(r.scene.integrator.as_deref(), Some("velocity-verlet"));
    }

    fn synthetic(p: &ViscosityPlan, eta0: f64, c: f64) -> Series {
        // Profiles of η(k) = η₀(1 − c k²), wiggling ±1 % between blocks of 2 τ_k.
        let shear_profiles = p
            .shear
            .iter()
            .map(|r| {
                let k = r.wave.k();
                let u = r.scene.density * r.amplitude / (eta0 * (1.0 - c * k * k) * k * k);
                let block = (2.0 * r.tau_k / r.scene.dt).ceil() as usize;
                (0..r.scene.steps as usize)
                    .map(|i| {
                        u * if (i / block).is_multiple_of(2) {
                            1.01
                        } else {
                            0.99
                        }
                    })
                    .collect()
            })
            .collect();
        let n = p.scene.steps as usize;
        let pressure: [Vec<f64>; 3] = std::array::from_fn(|c| {
            (0..n)
                .map(|i| ((i * (c + 3)) as f64 * 0.7).sin() * 0.1)
                .collect()
        });
        Series {
            shear_profiles,
            pressure,
            equilibrium_mode: (0..n).map(|i| (i as f64 * 0.3).sin() * 0.03).collect(),
        }
    }

    /// Profiles of a fluid with η(k) = 1.3 (1 − 0.1 k²) at three wavenumbers: every run and
    /// wavelength gives its η(k) back within its error, and the fit gives η₀ and c.
    #[test]
    fn profiles_of_a_known_eta_of_k_give_eta0_back() {
        let waves = [W6, Wave::cube(6.0, 2), Wave::cube(8.0, 1)];
        let p = small(&["run.steps=4000"], &waves, &DEFAULT_SHEAR_RATES, 1000);
        let r = p.evaluate(&synthetic(&p, 1.3, 0.1));
        assert_eq!(r.wavelengths.len(), 3);
        for w in &r.wavelengths {
            let truth = 1.3 * (1.0 - 0.1 * w.k * w.k);
            assert!(
                (w.eta.value - truth).abs() < 3.0 * w.eta.stderr.unwrap(),
                "{w:?}"
            );
            assert_eq!(w.amplitudes.len(), 2);
        }
        let f = r.k_fit.as_ref().unwrap();
        assert!(
            (f.eta0.value - 1.3).abs() < 3.0 * f.eta0.stderr.unwrap(),
            "{f:?}"
        );
        assert!((f.c.value - 0.1).abs() < 3.0 * f.c.stderr.unwrap(), "{f:?}");
        assert_eq!(f.dof, 1);
        assert_eq!(r.eta, f.eta0);
        assert_eq!(r.methods.sinusoidal_shear.amplitudes.len(), 6);
        assert!(r
            .methods
            .sinusoidal_shear
            .amplitudes
            .keys()
            .all(|k| k.starts_with("L=6,n=1,A=")
                || k.starts_with("L=6,n=2,A=")
                || k.starts_with("L=8,n=1,A=")));
        assert_eq!(r.methods.green_kubo.window, [0.5, 1.0]);
        assert!(r.green_kubo_running.len() <= RUNNING_POINTS);
        let m = r.equilibrium_mode.as_ref().unwrap();
        assert_eq!(m.length, 6.0);
        assert!((m.expected_variance - 2.0 / 648.0).abs() < 1e-15);
    }

    #[test]
    fn viscosity_json_round_trips_and_older_files_still_read() {
        let dir = std::env::temp_dir().join(format!("marble-visc-study-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = small(
            &["run.steps=2000"],
            &[W6, Wave::cube(8.0, 1)],
            &DEFAULT_SHEAR_RATES,
            400,
        );
        let r = p.evaluate(&synthetic(&p, 1.25, 0.05));
        let path = dir.join("viscosity.json");
        r.write(&path).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert!(v["eta"]["value"].is_number() && v["eta"]["stderr"].is_number());
        for key in [
            "k",
            "length",
            "mode",
            "eta",
            "linear_response_z",
            "amplitudes",
        ] {
            assert!(!v["wavelengths"][0][key].is_null(), "wavelengths[0].{key}");
        }
        for key in [
            "amplitude",
            "shear_rate",
            "u0",
            "eta",
            "thermal_stderr",
            "block_to_thermal",
        ] {
            assert!(
                !v["wavelengths"][0]["amplitudes"][1][key].is_null(),
                "{key}"
            );
        }
        assert!(v["k_fit"]["eta0"]["value"].is_number());
        assert!(v["k_fit"]["c"]["stderr"].is_number());
        assert_eq!(v["scene"]["integrator"], "velocity-verlet");
        assert!(v["scene"]["dt"].is_number() && v["scene"]["kT"].is_number());
        let back = read_viscosity(&path).unwrap();
        assert_eq!(back.wavelengths.len(), 2);
        assert_eq!(back.scene, r.scene);
        assert_eq!(back.k_fit.as_ref().unwrap().dof, 0);
        assert!((back.eta.value - r.eta.value).abs() < 1e-12);
        // A file of the L = 10 study before the k → 0 fit (no wavelengths, k_fit, integrator).
        let old = r#"{
  "eta": {"value": 1.2215554301877498, "stderr": 0.0078},
  "methods": {
    "sinusoidal_shear": {"value": 1.22, "stderr": 0.01,
      "amplitudes": {"A=0.05": {"value": 1.21, "stderr": 0.02, "amplitude": 0.05},
                     "A=0.1": {"value": 1.22, "stderr": 0.01, "amplitude": 0.1}}},
    "green_kubo": {"value": 1.23, "stderr": null, "window": [1.0, 2.0]}
  },
  "scene": {"box_length": 10.0, "density": 3.0, "gamma": 5.0, "cutoff": 1.0, "kT": 1.0,
            "dt": 0.01, "steps_per_run": 20000},
  "green_kubo_running": [0.0, 0.5, null]
}"#;
        std::fs::write(&path, old).unwrap();
        let o = read_viscosity(&path).unwrap();
        assert_eq!(o.eta.value, 1.2215554301877498);
        assert!(o.wavelengths.is_empty() && o.k_fit.is_none() && o.equilibrium_mode.is_none());
        assert_eq!(o.scene.integrator, None);
        assert!(o.methods.green_kubo.stderr.is_none());
        assert!(o.green_kubo_running[2].is_nan());
        assert!(o
            .source(&path)
            .starts_with("measured by marble viscosity: 1.2216 ± 0.0078 ("));
        let mut bad = r.clone();
        bad.eta.value = -1.0;
        bad.write(&path).unwrap();
        assert!(read_viscosity(&path)
            .unwrap_err()
            .contains("no positive eta.value"));
        std::fs::write(&path, "{\"eta\": 3}").unwrap();
        assert!(read_viscosity(&path)
            .unwrap_err()
            .contains("no positive eta.value"));
        std::fs::write(&path, "{eta").unwrap();
        assert!(read_viscosity(&path).unwrap_err().contains("not JSON"));
        assert!(read_viscosity(&dir.join("none.json"))
            .unwrap_err()
            .contains("cannot read"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
