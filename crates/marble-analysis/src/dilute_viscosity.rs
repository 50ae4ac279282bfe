//! The `dilute_viscosity` check of data/acceptance-suspensions.toml: the intrinsic viscosity
//! [η] of marble colloids from the periodic shear of dilute lattices, against Einstein's 5/2
//! (no slip), 1 (perfect slip) and the Navier-slip value between them
//! ([`theory::intrinsic_viscosity`]).
//!
//! Each run is one `marble viscosity` measurement (crate::viscosity_study) of 4 colloids on
//! the simple-cubic lattice of spacing a in a box a × a × 4a, sheared at k = 2π/(4a): its
//! `viscosity.json` holds η_eff(k) of the suspension. The runs of one γ and φ (seeds) are
//! combined into one η_eff, divided by the pure solvent's η(k) at the same k, and
//! y = η_eff/η − 1 is fitted by [η] φ + c φ² over the three φ. Every number of the runs is the
//! committed criterion's `runs_fixed`; [`runs`] builds them.

use crate::acceptance::weighted_fit2;
use crate::theory;
use crate::viscosity_study::{ViscosityResult, Wave};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::PathBuf;

/// The check's id in data/acceptance-suspensions.toml.
pub const ID: &str = "dilute_viscosity";
/// Colloid radius (σ), the built-in scene's.
pub const RADIUS: f64 = 3.0;
/// The surface frictions, in the order they run.
pub const GAMMAS: [f64; 3] = [20.0, 0.0, 5.0];
/// The peak shear rate judged (τ⁻¹).
pub const SHEAR_RATE: f64 = 0.02;
/// The shear rate of the linear-response runs (seed 1 at φ = 0.05 and 0.1), reported only.
pub const SHEAR_RATE_CHECK: f64 = 0.04;
/// The pure solvent's η(k) = η₀(1 − c k²) (Shardlow, dt = 0.03): the k → 0 fit of the four
/// 8 × 8 × L_z waves, docs/viscosity-elongated/combined-8x8.json (`k_fit`), as the criterion
/// fixes it: η₀ = 1.2558 ± 0.0065 m/(στ), c = 0.1207 σ².
pub const SOLVENT_ETA0: (f64, f64) = (1.2558, 0.0065);
pub const SOLVENT_C: f64 = 0.1207;
/// The translational slip length at γ = 5 the criterion fixes: b = 0.021 σ (−0.16 to 0.26),
/// docs/reproduce-quick/REPORT.md, L = 18.
pub const SLIP_AT_5: (f64, f64, f64) = (0.021, -0.16, 0.26);

/// One lattice of the check: its volume fraction's label, spacing, production steps per run
/// and seeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    pub label: &'static str,
    pub spacing: f64,
    pub steps: u64,
    pub seeds: u64,
    /// Seed 1 also at [`SHEAR_RATE_CHECK`].
    pub linear_response: bool,
}

/// The three lattices of `runs_fixed`, densest last.
pub const LATTICES: [Lattice; 3] = [
    Lattice {
        label: "0.025",
        spacing: 16.540,
        steps: 54_334,
        seeds: 2,
        linear_response: false,
    },
    Lattice {
        label: "0.05",
        spacing: 13.128,
        steps: 56_667,
        seeds: 4,
        linear_response: true,
    },
    Lattice {
        label: "0.1",
        spacing: 10.420,
        steps: 66_667,
        seeds: 7,
        linear_response: true,
    },
];

impl Lattice {
    /// φ = (4π/3)R³/a³ (one colloid per cell of the lattice).
    pub fn volume_fraction(&self) -> f64 {
        4.0 / 3.0 * PI * RADIUS.powi(3) / self.spacing.powi(3)
    }

    /// The shear wave: the box a × a × 4a, mode 1.
    pub fn wave(&self) -> Wave {
        Wave {
            length: 4.0 * self.spacing,
            mode: 1,
            transverse: Some([self.spacing; 2]),
        }
    }

    /// The four colloids at (a/2, a/2, (j + ½)a), as a `colloids=[…]` override.
    pub fn colloids(&self) -> String {
        let a = self.spacing;
        let h = a / 2.0;
        let entries: Vec<String> = (0..4)
            .map(|j| format!("{{position=[{h:?},{h:?},{:?}]}}", (j as f64 + 0.5) * a))
            .collect();
        format!("colloids=[{}]", entries.join(","))
    }
}

/// One `marble viscosity` run of the check.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub gamma: f64,
    pub lattice: Lattice,
    pub seed: u64,
    pub shear_rates: Vec<f64>,
}

impl Run {
    /// Its directory below the check's: `gamma=20/phi=0.1/seed=1`.
    pub fn dir(&self) -> PathBuf {
        PathBuf::from(format!("gamma={}", self.gamma))
            .join(format!("phi={}", self.lattice.label))
            .join(format!("seed={}", self.seed))
    }

    /// The scene overrides of `marble viscosity --set` (the plan sets the box and the shear).
    pub fn sets(&self) -> Vec<String> {
        vec![
            "run.integrator=\"shardlow\"".into(),
            "run.dt=0.03".into(),
            format!("run.seed={}", self.seed),
            format!("run.steps={}", self.lattice.steps),
            "colloid.enabled=true".into(),
            format!("colloid.gamma={:?}", self.gamma),
            self.lattice.colloids(),
        ]
    }
}

/// Every run of the check, γ by γ in the order of [`GAMMAS`], the largest box first.
pub fn runs() -> Vec<Run> {
    let mut v = Vec::new();
    for gamma in GAMMAS {
        for lattice in LATTICES {
            for seed in 1..=lattice.seeds {
                let mut shear_rates = vec![SHEAR_RATE];
                if seed == 1 && lattice.linear_response {
                    shear_rates.push(SHEAR_RATE_CHECK);
                }
                v.push(Run {
                    gamma,
                    lattice,
                    seed,
                    shear_rates,
                });
            }
        }
    }
    v
}

/// The pure solvent's η(k) and its error (that of η₀).
pub fn solvent_eta(k: f64) -> (f64, f64) {
    let f = 1.0 - SOLVENT_C * k * k;
    (SOLVENT_ETA0.0 * f, SOLVENT_ETA0.1 * f)
}

/// The expected [η] at surface friction γ, its error and its source.
pub fn expected(gamma: f64) -> (f64, f64, String) {
    if gamma == 0.0 {
        (
            theory::intrinsic_viscosity(RADIUS, f64::INFINITY),
            0.0,
            "perfect slip (no tangential friction at γ = 0): Taylor's bubble limit of the Navier-slip [η] = (5/2)(1 + 2λ)/(1 + 5λ), λ → ∞".into(),
        )
    } else if gamma == 5.0 {
        let (b, lo, hi) = SLIP_AT_5;
        let at = |b: f64| theory::intrinsic_viscosity(RADIUS, b);
        (
            at(b),
            (at(lo) - at(hi)).abs() / 2.0,
            format!("Navier slip (5/2)(1 + 2λ)/(1 + 5λ) at b = {b} σ ({lo} to {hi}; docs/reproduce-quick/REPORT.md, L = 18): the error is half the spread over that interval"),
        )
    } else {
        (
            2.5,
            0.0,
            "Einstein's no-slip value 5/2 (A. Einstein, Ann. Phys. 19, 289 (1906); 34, 591 (1911))"
                .into(),
        )
    }
}

/// The suspension's η_eff(k) at one shear rate, from the runs of one γ and φ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub phi: f64,
    pub k: f64,
    pub shear_rate: f64,
    pub runs: usize,
    /// η_eff (m/(στ)) and its error: the runs' mean, the error the larger of the thermal
    /// error of the mean and the runs' scatter (standard error, with three or more runs).
    pub eta_eff: (f64, f64),
    /// η_eff/η(k) − 1 and its error from η_eff's alone.
    pub y: (f64, f64),
}

/// η_eff of one run at `shear_rate`: (k, value, thermal error, block error).
fn run_eta(r: &ViscosityResult, shear_rate: f64) -> Result<(f64, f64, f64, f64), String> {
    let [w] = r.wavelengths.as_slice() else {
        return Err(format!(
            "expected one wavelength, found {}",
            r.wavelengths.len()
        ));
    };
    if r.scene.colloids != 4 {
        return Err(format!(
            "expected a suspension of 4 colloids, found {}",
            r.scene.colloids
        ));
    }
    let a = w
        .amplitudes
        .iter()
        .find(|a| (a.shear_rate - shear_rate).abs() < 1e-12)
        .ok_or_else(|| format!("no run at the shear rate {shear_rate}"))?;
    let block = a.eta.stderr.unwrap_or(0.0);
    if !(a.eta.value.is_finite() && a.thermal_stderr.is_finite() && a.thermal_stderr > 0.0) {
        return Err(format!("no finite η at the shear rate {shear_rate}"));
    }
    Ok((w.k, a.eta.value, a.thermal_stderr, block))
}

/// Combines the runs of one φ (their `viscosity.json`) at `shear_rate` into one [`Point`].
///
/// # Errors
/// No runs, or a run without one wavelength, four colloids or that shear rate.
pub fn point(phi: f64, results: &[ViscosityResult], shear_rate: f64) -> Result<Point, String> {
    if results.is_empty() {
        return Err("no runs".into());
    }
    let rows = results
        .iter()
        .map(|r| run_eta(r, shear_rate))
        .collect::<Result<Vec<_>, _>>()?;
    let n = rows.len() as f64;
    let k = rows[0].0;
    if let Some(r) = rows.iter().find(|r| (r.0 - k).abs() > 1e-9 * k) {
        return Err(format!("runs of one φ at different k: {k} and {}", r.0));
    }
    let mean = rows.iter().map(|r| r.1).sum::<f64>() / n;
    // The thermal error of the mean of n equal runs, and (n ≥ 3) the scatter's; one run's
    // block error where it exceeds its thermal one.
    let thermal = (rows.iter().map(|r| r.2 * r.2).sum::<f64>()).sqrt() / n;
    let mut err = thermal;
    if rows.len() >= 3 {
        let var = rows.iter().map(|r| (r.1 - mean).powi(2)).sum::<f64>() / (n - 1.0);
        err = err.max((var / n).sqrt());
    } else if rows.len() == 1 {
        err = err.max(rows[0].3);
    }
    let (eta, _) = solvent_eta(k);
    Ok(Point {
        phi,
        k,
        shear_rate,
        runs: rows.len(),
        eta_eff: (mean, err),
        y: (mean / eta - 1.0, err / eta),
    })
}

/// The fit y = [η] φ + c φ² over the points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// [η] and its error from the points' errors.
    pub intrinsic: (f64, f64),
    /// The change of [η] when the solvent's η₀ moves by its error (a shift common to every
    /// point).
    pub solvent_error: f64,
    pub c: (f64, f64),
    pub chi2: f64,
}

/// Weighted least squares of y = [η] φ + c φ² (errors of y), with the solvent's error
/// propagated: the fit repeated with η₀ + its error, the change of [η] taken as its error.
///
/// # Errors
/// Fewer than two points or a singular fit.
pub fn fit(points: &[Point]) -> Result<Fit, String> {
    let rows = |shift: f64| -> Vec<(f64, f64, f64, f64)> {
        points
            .iter()
            .map(|p| {
                let (eta, eta_err) = solvent_eta(p.k);
                let e = eta + shift * eta_err;
                (p.phi, p.phi * p.phi, p.eta_eff.0 / e - 1.0, p.eta_eff.1 / e)
            })
            .collect()
    };
    let base = rows(0.0);
    let (coef, cov) = weighted_fit2(&base).ok_or("the fit [η] φ + c φ² is singular")?;
    let (shifted, _) = weighted_fit2(&rows(1.0)).ok_or("the fit [η] φ + c φ² is singular")?;
    let chi2 = base
        .iter()
        .map(|&(f0, f1, y, s)| ((y - coef[0] * f0 - coef[1] * f1) / s).powi(2))
        .sum();
    Ok(Fit {
        intrinsic: (coef[0], cov[0][0].sqrt()),
        solvent_error: (shifted[0] - coef[0]).abs(),
        c: (coef[1], cov[1][1].sqrt()),
        chi2,
    })
}

/// The check judged at one γ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub gamma: f64,
    pub points: Vec<Point>,
    pub fit: Fit,
    /// [η] and its whole error (fit, solvent and prediction in quadrature).
    pub measured: (f64, f64),
    pub expected: f64,
    pub expected_error: f64,
    pub source: String,
    pub sigmas: f64,
    pub tolerance: f64,
    pub pass: bool,
    /// η_eff(0.04)/η_eff(0.02) of seed 1 per φ with a linear-response run: (φ, ratio, error).
    pub linear_response: Vec<(f64, f64, f64)>,
}

/// Judges γ's points by the committed criterion (`abs_below` its tolerance).
///
/// # Errors
/// No committed criterion, another rule, or the fit fails.
pub fn judge(
    gamma: f64,
    points: Vec<Point>,
    linear_response: Vec<(f64, f64, f64)>,
) -> Result<Verdict, String> {
    let k = crate::suspension::abs_below(ID)?;
    let f = fit(&points)?;
    let (expected, expected_error, source) = expected(gamma);
    let err = (f.intrinsic.1.powi(2) + f.solvent_error.powi(2) + expected_error.powi(2)).sqrt();
    let sigmas = (f.intrinsic.0 - expected) / err;
    Ok(Verdict {
        gamma,
        points,
        measured: (f.intrinsic.0, err),
        fit: f,
        expected,
        expected_error,
        source,
        sigmas,
        tolerance: k.tolerance,
        pass: sigmas.abs() < k.tolerance,
        linear_response,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::viscosity_study::{AmplitudeRun, WaveResult};

    /// The runs are those the criterion fixes: φ = 0.025, 0.05, 0.1 (to 0.1 %), the boxes
    /// a × a × 4a, 2 + 4 + 7 seeds per γ with the linear-response rate in seed 1 at φ = 0.05
    /// and 0.1, production of 1.7·10⁸ bead-τ per φ within 10 %, and scenes marble accepts.
    #[test]
    fn the_runs_are_those_the_criterion_fixes() {
        for (l, phi) in LATTICES.iter().zip([0.025, 0.05, 0.1]) {
            assert!(
                (l.volume_fraction() / phi - 1.0).abs() < 1e-3,
                "{}",
                l.label
            );
            let beads = 3.0 * (4.0 * l.spacing.powi(3)) * (1.0 - phi);
            let bead_tau = beads * l.steps as f64 * 0.03 * l.seeds as f64;
            assert!(
                (bead_tau / 1.7e8 - 1.0).abs() < 0.1,
                "{}: {bead_tau:e}",
                l.label
            );
            assert_eq!(l.wave().sides(), [l.spacing, l.spacing, 4.0 * l.spacing]);
        }
        let runs = runs();
        assert_eq!(runs.len(), 3 * 13);
        assert_eq!(
            runs.iter().filter(|r| r.shear_rates.len() == 2).count(),
            3 * 2
        );
        assert_eq!(runs[0].dir(), PathBuf::from("gamma=20/phi=0.025/seed=1"));
        let (_, criteria) = crate::suspension::committed();
        let text = criteria.iter().find(|k| k.id == ID).unwrap();
        assert!(text.compares.contains("φ = 0.025, 0.05, 0.1"));
        for r in runs.iter().filter(|r| r.seed == 1) {
            let plan = crate::viscosity_study::plan(
                &r.sets(),
                &[r.lattice.wave()],
                &r.shear_rates,
                1.0,
                0,
            )
            .unwrap_or_else(|e| panic!("{}: {e}", r.dir().display()));
            assert_eq!(plan.shear[0].scene.n_colloids(), 4);
        }
    }

    /// The solvent reference is the committed fit of docs/viscosity-elongated/combined-8x8.json.
    #[test]
    fn the_solvent_reference_is_the_committed_fit() {
        let r: ViscosityResult = serde_json::from_str(include_str!(
            "../../../docs/viscosity-elongated/combined-8x8.json"
        ))
        .unwrap();
        let f = r.k_fit.unwrap();
        assert!((f.eta0.value - SOLVENT_ETA0.0).abs() < 1e-4);
        assert!((f.eta0.stderr.unwrap() - SOLVENT_ETA0.1).abs() < 1e-4);
        assert!((f.c.value - SOLVENT_C).abs() < 1e-4);
    }

    /// The predictions: 5/2 at γ = 20, 1 at γ = 0, and at γ = 5 the Navier-slip value at
    /// b = 0.021 σ (2.449) with half the spread over b ∈ [−0.16, 0.26] (2.05 to 3.05).
    #[test]
    fn the_predictions_are_einstein_the_bubble_and_navier_slip() {
        assert_eq!(expected(20.0).0, 2.5);
        assert_eq!(expected(0.0).0, 1.0);
        let (v, e, _) = expected(5.0);
        assert!((v - 2.449).abs() < 1e-3, "{v}");
        assert!((e - 0.499).abs() < 2e-3, "{e}");
    }

    fn result(k: f64, eta: f64, thermal: f64, rates: &[f64]) -> ViscosityResult {
        let mut r: ViscosityResult = serde_json::from_str(include_str!(
            "../../../docs/viscosity-elongated/combined-8x8.json"
        ))
        .unwrap();
        r.scene.colloids = 4;
        r.wavelengths = vec![WaveResult {
            k,
            length: 2.0 * PI / k,
            transverse: None,
            mode: 1,
            tau_k: 1.0,
            eta: crate::viscosity_study::Value {
                value: eta,
                stderr: Some(thermal),
            },
            linear_response_z: None,
            amplitudes: rates
                .iter()
                .map(|&s| AmplitudeRun {
                    shear_rate: s,
                    amplitude: 0.0,
                    u0: crate::viscosity_study::Value {
                        value: 0.0,
                        stderr: None,
                    },
                    eta: crate::viscosity_study::Value {
                        value: eta,
                        stderr: Some(0.5 * thermal),
                    },
                    thermal_stderr: thermal,
                    block_to_thermal: Some(0.5),
                    blocks: 3,
                    transient_steps: 0,
                    steps: 0,
                })
                .collect(),
        }];
        r
    }

    /// The fit recovers [η] and c of exact data η_eff = η(k)(1 + 2.5 φ + 6 φ²) and has the
    /// error of the design: ±1 % on η_eff at φ = 0.025, 0.05, 0.1 gives [η] ± 0.37 (±1 % on
    /// y = η_eff/η − 1 would give 0.33); a solvent η₀ one error higher moves [η] by about 0.2.
    #[test]
    fn the_fit_recovers_einsteins_slope_from_exact_data() {
        let points: Vec<Point> = LATTICES
            .iter()
            .map(|l| {
                let phi = l.volume_fraction();
                let k = l.wave().k();
                let eta = solvent_eta(k).0 * (1.0 + 2.5 * phi + 6.0 * phi * phi);
                let rs = vec![result(k, eta, 0.01 * eta, &[SHEAR_RATE])];
                point(phi, &rs, SHEAR_RATE).unwrap()
            })
            .collect();
        let f = fit(&points).unwrap();
        assert!((f.intrinsic.0 - 2.5).abs() < 1e-9 && (f.c.0 - 6.0).abs() < 1e-7);
        assert!((f.intrinsic.1 - 0.37).abs() < 0.02, "{:?}", f.intrinsic);
        assert!((f.solvent_error - 0.19).abs() < 0.05, "{}", f.solvent_error);
        assert!(f.chi2 < 1e-12);
        let v = judge(20.0, points.clone(), Vec::new()).unwrap();
        assert!(v.pass && v.sigmas.abs() < 1e-6);
        // The same data judged at γ = 0 (expected 1) is about 4 σ off: a FAIL.
        let v = judge(0.0, points, Vec::new()).unwrap();
        assert!(!v.pass && v.sigmas > 3.0, "{}", v.sigmas);
    }

    /// Runs of one φ combine to their mean; the error is the thermal error of the mean, or
    /// the scatter's standard error when that is larger (three or more runs); a run without
    /// the shear rate or without colloids is refused.
    #[test]
    fn runs_of_one_volume_fraction_combine_to_their_mean() {
        let rs = vec![
            result(0.1, 1.60, 0.02, &[0.02]),
            result(0.1, 1.64, 0.02, &[0.02]),
        ];
        let p = point(0.1, &rs, 0.02).unwrap();
        assert!((p.eta_eff.0 - 1.62).abs() < 1e-12);
        assert!((p.eta_eff.1 - 0.02 / 2f64.sqrt()).abs() < 1e-12);
        let rs3 = vec![
            result(0.1, 1.50, 0.01, &[0.02]),
            result(0.1, 1.60, 0.01, &[0.02]),
            result(0.1, 1.70, 0.01, &[0.02]),
        ];
        let p = point(0.1, &rs3, 0.02).unwrap();
        assert!(
            (p.eta_eff.1 - (0.01f64 / 3.0).sqrt()).abs() < 1e-12,
            "{}",
            p.eta_eff.1
        );
        assert!(point(0.1, &rs, 0.04).is_err());
        let mut solvent = result(0.1, 1.6, 0.02, &[0.02]);
        solvent.scene.colloids = 0;
        assert!(point(0.1, &[solvent], 0.02).is_err());
        assert!(point(0.1, &[], 0.02).is_err());
    }
}
