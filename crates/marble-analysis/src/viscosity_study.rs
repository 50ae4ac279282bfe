//! The solvent's shear viscosity as `marble viscosity` measures it: which runs, which
//! estimators, how they combine, and the typed `viscosity.json`.
//!
//! Runs (pure solvent, by default L = 10 with 2000 + 20000 steps): one periodic-shear run per
//! amplitude A (η from the velocity profile's amplitude, [`viscosity::from_shear`]) and one
//! equilibrium run for Green–Kubo on the off-diagonal pressure ([`viscosity::green_kubo`]).
//! The shear amplitudes combine by inverse variance into the shear estimate, which combines
//! the same way with Green–Kubo into η.
//!
//! Units: η in m/(στ), A in ε/σ, times in τ.

use crate::diffusion::Estimate;
use crate::result::nan_if_null;
use crate::viscosity;
use marble_core::scene::Scene;
use marble_core::sim::StepError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The scene keys of the viscosity runs before the user's overrides.
pub const DEFAULT_OVERRIDES: [&str; 4] = [
    "colloid.enabled=false",
    "box.length=10.0",
    "run.steps=20000",
    "run.equilibration=2000",
];
/// Shear amplitudes A (ε/σ): two check linear response.
pub const DEFAULT_AMPLITUDES: [f64; 2] = [0.05, 0.1];
/// Green–Kubo cut-off t_c (τ): η averages the running integral over [t_c, 2 t_c].
pub const DEFAULT_GK_CUTOFF: f64 = 1.0;
/// Blocks per run for the error bars.
pub const BLOCKS: usize = 10;
/// Every how many samples of the running Green–Kubo integral `viscosity.json` keeps, and how
/// many at most.
const RUNNING_STRIDE: usize = 10;
const RUNNING_POINTS: usize = 1000;

/// The runs of one viscosity measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct ViscosityPlan {
    /// The equilibrium (Green–Kubo) scene; the shear runs add `solvent.shear_force`.
    pub scene: Scene,
    pub amplitudes: Vec<f64>,
    pub gk_cutoff: f64,
}

/// The plan for the user's overrides `sets` (after [`DEFAULT_OVERRIDES`]).
///
/// # Errors
/// An override is invalid, or the scene has a colloid (the measurement is of the pure solvent).
pub fn plan(sets: &[String], amplitudes: &[f64], gk_cutoff: f64) -> Result<ViscosityPlan, String> {
    let mut all: Vec<String> = DEFAULT_OVERRIDES.iter().map(|s| s.to_string()).collect();
    all.extend_from_slice(sets);
    let scene = Scene::builtin()
        .with_overrides(&all)
        .map_err(|e| e.to_string())?;
    if scene.colloid.is_some() {
        return Err(
            "marble viscosity measures the pure solvent; drop --set colloid.enabled=true".into(),
        );
    }
    Ok(ViscosityPlan {
        scene,
        amplitudes: amplitudes.to_vec(),
        gk_cutoff,
    })
}

/// Why a measurement stopped.
#[derive(Debug)]
pub enum MeasureError {
    /// A scene override is invalid (bad input).
    Scene(String),
    /// A run failed.
    Step(StepError),
}

/// The measured series of the runs: the shear profile amplitude u₀ per step of each shear run
/// (in the order of the amplitudes) and the three off-diagonal pressures of the equilibrium run.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub shear_profiles: Vec<Vec<f64>>,
    pub pressure: [Vec<f64>; 3],
}

impl ViscosityPlan {
    /// The shear runs: (A, scene with `solvent.shear_force = A`).
    ///
    /// # Errors
    /// An amplitude the scene refuses.
    pub fn shear_scenes(&self) -> Result<Vec<(f64, Scene)>, String> {
        self.amplitudes
            .iter()
            .map(|&a| {
                self.scene
                    .with_overrides(&[format!("solvent.shear_force={a}")])
                    .map(|s| (a, s))
                    .map_err(|e| e.to_string())
            })
            .collect()
    }

    /// Steps of all runs together (for a progress bar).
    pub fn total_steps(&self) -> u64 {
        (self.amplitudes.len() as u64 + 1) * (self.scene.equilibration + self.scene.steps)
    }

    /// Runs every scene with marble-core (on the current rayon pool), reporting finished steps
    /// to `progress`, and evaluates them.
    ///
    /// # Errors
    /// A shear amplitude the scene refuses, or a run fails.
    pub fn measure(&self, progress: &mut dyn FnMut(u64)) -> Result<ViscosityResult, MeasureError> {
        let mut shear_profiles = Vec::new();
        for (_, sc) in self.shear_scenes().map_err(MeasureError::Scene)? {
            shear_profiles.push(
                marble_core::viscosity::shear_profile_amplitude(&sc, progress)
                    .map_err(MeasureError::Step)?,
            );
        }
        let pressure = marble_core::viscosity::off_diagonal_pressure(&self.scene, progress)
            .map_err(MeasureError::Step)?;
        Ok(self.evaluate(&Series {
            shear_profiles,
            pressure,
        }))
    }

    /// η by each method and combined, from the measured series.
    pub fn evaluate(&self, s: &Series) -> ViscosityResult {
        let sc = &self.scene;
        let shear: Vec<Estimate> = self
            .amplitudes
            .iter()
            .zip(&s.shear_profiles)
            .map(|(&a, u0)| viscosity::from_shear(u0, a, sc.density, sc.box_length, BLOCKS))
            .collect();
        let (gk, running) = viscosity::green_kubo(
            [&s.pressure[0], &s.pressure[1], &s.pressure[2]],
            sc.dt,
            sc.box_length.powi(3),
            sc.kt,
            self.gk_cutoff,
            BLOCKS,
        );
        let shear_all = viscosity::combine(&shear);
        let eta = viscosity::combine(&[shear_all, gk]);
        ViscosityResult {
            eta: Value::from(&eta),
            methods: Methods {
                sinusoidal_shear: ShearMethod {
                    value: shear_all.value,
                    stderr: shear_all.stderr,
                    amplitudes: self
                        .amplitudes
                        .iter()
                        .zip(&shear)
                        .map(|(&a, e)| {
                            (
                                format!("A={a}"),
                                AmplitudeEstimate {
                                    value: e.value,
                                    stderr: e.stderr,
                                    amplitude: a,
                                },
                            )
                        })
                        .collect(),
                },
                green_kubo: GreenKuboMethod {
                    value: gk.value,
                    stderr: gk.stderr,
                    window: [self.gk_cutoff, 2.0 * self.gk_cutoff],
                },
            },
            scene: SceneRecord {
                box_length: sc.box_length,
                density: sc.density,
                gamma: sc.solvent_gamma,
                cutoff: sc.cutoff,
                kt: sc.kt,
                dt: sc.dt,
                steps_per_run: sc.steps,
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

/// `methods.sinusoidal_shear`: the amplitudes combined, and each (keyed `A=<amplitude>`).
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
    pub box_length: f64,
    pub density: f64,
    pub gamma: f64,
    pub cutoff: f64,
    #[serde(rename = "kT")]
    pub kt: f64,
    pub dt: f64,
    pub steps_per_run: u64,
}

/// The content of `viscosity.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViscosityResult {
    /// The combined estimate (m/(στ)).
    pub eta: Value,
    pub methods: Methods,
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

    /// Writes `viscosity.json` (or any path).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        std::fs::write(path, self.to_json()).map_err(|e| format!("{}: {e}", path.display()))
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

    fn plan_for_test() -> ViscosityPlan {
        plan(
            &["box.length=6.0".into(), "run.steps=1000".into()],
            &DEFAULT_AMPLITUDES,
            0.5,
        )
        .unwrap()
    }

    #[test]
    fn the_plan_is_the_pure_solvent_with_one_shear_run_per_amplitude() {
        let p = plan_for_test();
        assert!(p.scene.colloid.is_none());
        assert_eq!(p.scene.box_length, 6.0);
        assert_eq!(p.scene.equilibration, 2000);
        let shear = p.shear_scenes().unwrap();
        assert_eq!(shear.len(), 2);
        assert_eq!(shear[1].0, 0.1);
        assert_eq!(shear[1].1.shear_force, 0.1);
        assert_eq!(p.scene.shear_force, 0.0);
        assert_eq!(p.total_steps(), 3 * 3000);
        let e = plan(
            &["colloid.enabled=true".into(), "box.length=12.0".into()],
            &[0.05],
            1.0,
        )
        .unwrap_err();
        assert!(e.contains("pure solvent"), "{e}");
        let e = plan(&["box.length=-1".into()], &[0.05], 1.0).unwrap_err();
        assert!(e.contains("box.length"), "{e}");
    }

    /// Profiles of a fluid of viscosity η = 1.3 (u₀ = ρA/(ηk²), fluctuating ±2 % in blocks):
    /// each amplitude gives 1.3 within its error, and η combines shear and Green–Kubo by
    /// inverse variance.
    #[test]
    fn shear_profiles_of_a_known_viscosity_give_it_back_and_combine_by_inverse_variance() {
        let p = plan_for_test();
        let (rho, l, eta) = (p.scene.density, p.scene.box_length, 1.3);
        let k = 2.0 * std::f64::consts::PI / l;
        let n = 1000;
        let profile = |a: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let wiggle = if (i / 100) % 2 == 0 { 1.02 } else { 0.98 };
                    rho * a / (eta * k * k) * wiggle
                })
                .collect()
        };
        // Pressure: a decaying pattern, enough for a finite Green–Kubo value.
        let pressure: [Vec<f64>; 3] = std::array::from_fn(|c| {
            (0..n)
                .map(|i| ((i * (c + 3)) as f64 * 0.7).sin() * 0.1)
                .collect()
        });
        let r = p.evaluate(&Series {
            shear_profiles: DEFAULT_AMPLITUDES.iter().map(|&a| profile(a)).collect(),
            pressure,
        });
        let shear = &r.methods.sinusoidal_shear;
        assert_eq!(shear.amplitudes.len(), 2);
        for (key, a) in &shear.amplitudes {
            assert!(key.starts_with("A="));
            assert!(
                (a.value - eta).abs() < 3.0 * a.stderr.unwrap(),
                "{key}: {a:?}"
            );
        }
        let gk = &r.methods.green_kubo;
        assert_eq!(gk.window, [0.5, 1.0]);
        let (ws, wg) = (shear.stderr.unwrap().powi(-2), gk.stderr.unwrap().powi(-2));
        let expected = (shear.value * ws + gk.value * wg) / (ws + wg);
        assert!((r.eta.value - expected).abs() < 1e-12 * expected.abs().max(1.0));
        assert!(r.green_kubo_running.len() <= RUNNING_POINTS);
        assert_eq!(r.scene.steps_per_run, 1000);
        assert_eq!(r.scene.kt, p.scene.kt);
    }

    #[test]
    fn viscosity_json_round_trips_and_is_checked_on_reading() {
        let dir = std::env::temp_dir().join(format!("marble-visc-study-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = plan_for_test();
        let u = vec![vec![1.0; 200], vec![2.0; 200]];
        let pressure: [Vec<f64>; 3] =
            std::array::from_fn(|c| (0..200).map(|i| ((i + c) as f64).cos()).collect());
        let mut r = p.evaluate(&Series {
            shear_profiles: u,
            pressure,
        });
        r.eta = Value {
            value: 1.25,
            stderr: Some(0.01),
        };
        let path = dir.join("viscosity.json");
        r.write(&path).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v["eta"]["value"], 1.25);
        assert!(v["methods"]["sinusoidal_shear"]["amplitudes"]["A=0.05"]["amplitude"].is_number());
        assert!(v["methods"]["green_kubo"]["window"].is_array());
        assert!(v["scene"]["kT"].is_number());
        let back = read_viscosity(&path).unwrap();
        // serde_json parses long decimals to within an ulp: compare the short ones exactly.
        assert_eq!(back.eta, r.eta);
        assert_eq!(back.scene, r.scene);
        assert_eq!(back.methods.green_kubo.window, r.methods.green_kubo.window);
        assert_eq!(
            back.methods
                .sinusoidal_shear
                .amplitudes
                .keys()
                .collect::<Vec<_>>(),
            vec!["A=0.05", "A=0.1"]
        );
        assert_eq!(back.green_kubo_running.len(), r.green_kubo_running.len());
        assert!(back
            .source(&path)
            .starts_with("measured by marble viscosity: 1.2500 ± 0.0100 ("));
        r.eta.value = -1.0;
        r.write(&path).unwrap();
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
