//! The physics acceptance of the paper's study (`marble validate`), as typed checks.
//!
//! From the analysis of a [`DragStudy`] (γ series in the main box, L series at `box_gamma`):
//! 1. at `box_gamma` the drag D agrees with Hasimoto (Eq. 22, no slip, the analysis' η) within
//!    2σ, in marble's frame (Eq. 22 ÷ (1 − φ)², `theory::hasimoto_relative`; Eq. 22 as printed
//!    is reported beside it);
//! 2. Green–Kubo, MSD and drag agree with each other within 2σ in every group;
//! 3. D decreases with γ: consecutive γ within 2σ, the drop from the first to the last γ above
//!    3σ, D at the first γ (0) near the perfect-slip value, D at the last γ (20) no-slip-like
//!    (between the no-slip values of radius R and R + r_c, the edge of the friction shell);
//! 4. D(L) at `box_gamma` follows Hasimoto (marble's frame) in every box within 2σ.
//!
//! Every statistic is a deviation in standard errors (σ).

use crate::result::{AnalysisResult, GroupResult, Method, RadiusByMethod};
use crate::study::{DragStudy, TimeStepOptions};
use crate::theory;
use serde::{Deserialize, Serialize};

/// The committed acceptance criteria (`data/acceptance.toml`), compiled into the binary.
pub const CRITERIA_TOML: &str = include_str!("../../../data/acceptance.toml");

/// Whether `marble validate` evaluates a criterion or only states it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Evaluated,
    Planned,
}

/// One criterion of the acceptance file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criterion {
    pub id: String,
    pub compares: String,
    pub statistic: String,
    pub rule: Rule,
    pub tolerance: f64,
    pub status: Status,
    /// The runs a planned criterion needs.
    #[serde(default)]
    pub runs: Option<String>,
}

/// The estimators the criteria are judged with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisChoice {
    pub tail_correction: bool,
    /// A time (τ) or "auto".
    pub gk_cutoff: String,
    pub msd_t_min: String,
}

/// A study's size in the acceptance file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySize {
    pub box_length: f64,
    pub boxes: Vec<f64>,
    pub gammas: Vec<f64>,
    pub box_gamma: f64,
    pub seeds: usize,
    pub tau: f64,
    pub force: f64,
    /// Further forces in the main box for `linear_response` (ε/σ), at `forces_gamma`.
    #[serde(default)]
    pub forces: Vec<f64>,
    /// The γ of the further forces (None: `box_gamma`).
    #[serde(default)]
    pub forces_gamma: Option<f64>,
    /// Checks the study does not evaluate, and why.
    #[serde(default)]
    pub skip: Vec<String>,
    #[serde(default)]
    pub skip_reason: Option<String>,
}

/// A changed criterion: the old form, the new form and the evidence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct History {
    pub id: String,
    pub date: String,
    pub old: String,
    pub new: String,
    pub evidence: String,
}

/// The acceptance file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    pub written: String,
    pub analysis: AnalysisChoice,
    pub study: StudySize,
    pub reduced: StudySize,
    /// The time-step study of `dt_convergence` (run by the full validation only).
    pub time_steps: TimeStepOptions,
    /// The paper-scale study (`marble reproduce --profile paper`), judged by the same checks.
    pub paper: StudySize,
    pub check: Vec<Criterion>,
    #[serde(default)]
    pub history: Vec<History>,
}

impl Criteria {
    /// A check named `name` = `id(…)` with the rule and tolerance of criterion `id`.
    ///
    /// # Errors
    /// The file has no criterion `id`.
    fn check(&self, name: String, statistic: f64, detail: String) -> Result<Check, String> {
        let id = name.split('(').next().unwrap_or(&name);
        let c = self.get(id)?;
        Ok(Check::new(name, statistic, c.rule, c.tolerance, detail))
    }

    /// The committed criteria.
    ///
    /// # Errors
    /// The text is not a valid acceptance file.
    pub fn parse(text: &str) -> Result<Criteria, String> {
        toml::from_str(text).map_err(|e| format!("data/acceptance.toml: {e}"))
    }

    /// The compiled-in `data/acceptance.toml` (tested to parse).
    pub fn committed() -> Criteria {
        Criteria::parse(CRITERIA_TOML).expect("data/acceptance.toml parses (tested)")
    }

    /// The criterion `id`.
    ///
    /// # Errors
    /// The file has no such criterion.
    pub fn get(&self, id: &str) -> Result<&Criterion, String> {
        self.check
            .iter()
            .find(|c| c.id == id)
            .ok_or_else(|| format!("data/acceptance.toml has no check `{id}`"))
    }

    /// The planned criteria (stated, not evaluated).
    pub fn planned(&self) -> impl Iterator<Item = &Criterion> {
        self.check.iter().filter(|c| c.status == Status::Planned)
    }
}

/// How a check's statistic is compared with its tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// |statistic| < tolerance.
    AbsBelow,
    /// statistic > tolerance.
    Above,
    /// statistic < tolerance.
    Below,
}

impl Rule {
    /// Whether `x` passes; NaN never does.
    pub fn holds(self, x: f64, tolerance: f64) -> bool {
        match self {
            Rule::AbsBelow => x.abs() < tolerance,
            Rule::Above => x > tolerance,
            Rule::Below => x < tolerance,
        }
    }
}

/// One acceptance check with its numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is checked, e.g. `drag_vs_hasimoto(γ=5, L=14)`.
    pub name: String,
    /// The deviation (σ); NaN (`null`) when it cannot be formed, which fails.
    #[serde(deserialize_with = "crate::result::nan_if_null")]
    pub statistic: f64,
    pub rule: Rule,
    pub tolerance: f64,
    pub pass: bool,
    /// The sentence with the numbers (the PASS/FAIL line without its verdict).
    pub detail: String,
}

impl Check {
    fn new(name: String, statistic: f64, rule: Rule, tolerance: f64, detail: String) -> Check {
        Check {
            name,
            statistic,
            rule,
            tolerance,
            pass: rule.holds(statistic, tolerance),
            detail,
        }
    }

    /// `PASS …` or `FAIL …`.
    pub fn line(&self) -> String {
        format!(
            "{} {}",
            if self.pass { "PASS" } else { "FAIL" },
            self.detail
        )
    }
}

/// Information, not a check: the no-slip hydrodynamic radius each method implies for a group.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RadiusInfo {
    pub gamma: f64,
    pub box_length: f64,
    /// The colloid's radius R (σ).
    pub radius: f64,
    /// How far beyond R the surface friction reaches, r_c (σ).
    pub surface_range: f64,
    /// R_h in marble's frame per method (σ).
    pub relative_frame: RadiusByMethod,
}

impl RadiusInfo {
    pub fn line(&self) -> String {
        let rh = Method::ALL.map(|m| {
            self.relative_frame
                .get(m)
                .map(|r| format!("{r:.2}"))
                .unwrap_or("–".into())
        });
        format!(
            "γ = {:?}, L = {:?}: no-slip hydrodynamic radius R_h in marble's frame (GK / MSD / drag) = {} / {} / {} σ (R = {}; the surface friction reaches r_c = {} beyond R)",
            self.gamma, self.box_length, rh[0], rh[1], rh[2], self.radius, self.surface_range
        )
    }
}

/// The checks of one validation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Acceptance {
    /// The η the comparisons used (m/(στ)) and where it came from.
    pub eta: f64,
    pub eta_source: String,
    /// When the criteria file was written (`written` of data/acceptance.toml).
    #[serde(default)]
    pub criteria_written: String,
    pub checks: Vec<Check>,
    /// Criteria stated but not judged here: skipped by the study size, or planned.
    #[serde(default)]
    pub not_evaluated: Vec<String>,
    pub hydrodynamic_radii: Vec<RadiusInfo>,
}

/// A group's colloid temperatures: the inverse-variance mean over its runs, (value, stderr)
/// in ε. The translational one is that of the colloid's motion relative to the solvent about
/// its drift ([`temperature_about_drift`]), which equipartition puts at kT.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupTemperatures {
    pub gamma: f64,
    pub box_length: f64,
    pub kt: f64,
    pub translational: Option<(f64, f64)>,
    pub rotational: Option<(f64, f64)>,
    /// No torque acts on the colloid (γ = 0, or the central coupling): its angular velocity
    /// keeps its initial value, and T_rot is not a temperature.
    pub rotation_free: bool,
}

/// The colloid's translational temperature μ⟨(δV_rel)²⟩/3 of its velocity relative to the
/// solvent, V_rel = V − ū, about its mean (the drift under a force), μ = M M_s/(M + M_s) the
/// reduced mass with the solvent's mass M_s, from what a run measures: the lab-frame
/// `lab` = M⟨V²⟩/3 and the mean colloid velocity `mean_velocity` of a run with zero total
/// momentum (marble's: the force F on the colloid is balanced by −F/N_s on every bead).
///
/// With M V + M_s ū = 0, V_rel = V (M + M_s)/M_s, so μ⟨δV_rel²⟩/3 = (M⟨δV²⟩/3)(M + M_s)/M_s
/// and M⟨δV²⟩/3 = lab − M|V̄|²/3. The lab-frame value is not kT: at rest it is
/// kT M_s/(M + M_s) (0.915 kT at L = 11, 0.960 at L = 14: the colloid shares the zero total
/// momentum with the solvent), and the drift adds M|V̄|²/3 (≈ 0.19 kT at γ = 0, L = 14,
/// F = 3 ε/σ). The same factor scales the error.
///
/// `mean_variance` is Σ_a Var(V̄_a), the variance of the run's mean velocity (≈ 6 D_lab/T for a
/// run of length T): |V̄|² of one run holds it beside the drift², so it is added back (without
/// it T reads low by 2 M D_lab/T, 0.6 % at γ = 0, L = 14, 1500 τ).
pub fn temperature_about_drift(
    lab: f64,
    mean_velocity: [f64; 3],
    mean_variance: f64,
    mass: f64,
    solvent_mass: f64,
) -> f64 {
    let v2: f64 = mean_velocity.iter().map(|v| v * v).sum();
    (lab - mass * (v2 - mean_variance) / 3.0) * (mass + solvent_mass) / solvent_mass
}

/// The translational temperature of a run's colloids about their drift, relative to the
/// solvent, from their frames: for colloid k (velocity series v_k, mass M_k) the series
/// M_k|v_k − V̄_k|²/3 · M_sys/(M_sys − M_k), averaged over the colloids frame by frame, with
/// M_k Σ_a Var(V̄_k,a)/3 added back (|v − V̄|² of one run misses the variance of its own mean;
/// Var from 20 blocks of each component). `system_mass` is M_sys = M_s + Σ M_k, the mass of
/// everything that shares the zero total momentum: with it, M_k⟨δv_k²⟩/3 = kT(1 − M_k/M_sys) in
/// the lab frame (the canonical ensemble at fixed total momentum), so the factor makes the value
/// kT at equipartition. For one colloid it is [`temperature_about_drift`] with the drift and its
/// variance taken from the frames. Returns (mean, stderr from 20 blocks of the averaged series),
/// or None with fewer than 40 frames.
pub fn frames_temperature_about_drift(
    colloids: &[([&[f64]; 3], f64)],
    system_mass: f64,
) -> Option<(f64, f64)> {
    const BLOCKS: usize = 20;
    let n = colloids.iter().map(|(v, _)| v[0].len()).min()?;
    if n < 2 * BLOCKS {
        return None;
    }
    let mut series = vec![0.0; n];
    let mut added = 0.0;
    let count = colloids.len() as f64;
    for (v, mass) in colloids {
        let factor = system_mass / (system_mass - mass);
        let mut mean = [0.0; 3];
        for a in 0..3 {
            mean[a] = marble_core::stats::mean(&v[a][..n]);
            let var = marble_core::stats::block_mean(&v[a][..n], BLOCKS)
                .stderr
                .unwrap_or(0.0)
                .powi(2);
            added += mass * var / 3.0 * factor / count;
        }
        for (t, s) in series.iter_mut().enumerate() {
            let d2: f64 = (0..3).map(|a| (v[a][t] - mean[a]).powi(2)).sum();
            *s += mass * d2 / 3.0 * factor / count;
        }
    }
    let e = marble_core::stats::block_mean(&series, BLOCKS);
    Some((e.value + added, e.stderr.unwrap_or(f64::NAN)))
}

/// The runs of the checks beyond the drag study.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Further {
    /// The main box analysed at the further forces: (F, its analysis).
    pub linear_response: Vec<(f64, AnalysisResult)>,
    /// The γ of the further forces' runs: `box_gamma` when None (the paper study drives them
    /// at γ = 0, where the drift is fastest).
    pub linear_response_gamma: Option<f64>,
    /// The time-step study, one point per (integrator, dt, γ) that ran.
    pub time_steps: Vec<TimeStepPoint>,
    /// Series of the time-step study that failed (integrator, dt, what happened).
    pub time_step_failures: Vec<(String, f64, String)>,
}

/// One point of the time-step study: its estimates (value, stderr) by quantity
/// (`green_kubo`, `msd`, `drag`, `T_trans`, `T_rot`), None where not measured.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepPoint {
    pub integrator: String,
    pub dt: f64,
    pub gamma: f64,
    pub values: Vec<(String, Option<(f64, f64)>)>,
}

impl TimeStepPoint {
    /// The estimate of quantity `q`: None when the point does not list it, Some(None) when it
    /// lists it without a value.
    pub fn get(&self, q: &str) -> Option<Option<(f64, f64)>> {
        self.values.iter().find(|(k, _)| k == q).map(|(_, v)| *v)
    }
}

/// The quantities of the time-step study, in the order of its checks.
pub const TIME_STEP_QUANTITIES: [&str; 5] = ["green_kubo", "msd", "drag", "T_trans", "T_rot"];

/// Weighted least squares y ≈ c₀ f₀ + c₁ f₁ over rows (f₀, f₁, y, σ_y): the coefficients and
/// their covariance, None when the normal matrix is singular or an error is not positive.
pub fn weighted_fit2(rows: &[(f64, f64, f64, f64)]) -> Option<([f64; 2], [[f64; 2]; 2])> {
    let (mut a, mut b, mut c, mut u, mut v) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(f0, f1, y, s) in rows {
        if !(s > 0.0 && s.is_finite() && y.is_finite()) {
            return None;
        }
        let w = 1.0 / (s * s);
        a += w * f0 * f0;
        b += w * f0 * f1;
        c += w * f1 * f1;
        u += w * f0 * y;
        v += w * f1 * y;
    }
    let det = a * c - b * b;
    if det.is_nan() || det.abs() <= 1e-12 * (a * c).abs() || rows.len() < 2 {
        return None;
    }
    let cov = [[c / det, -b / det], [-b / det, a / det]];
    Some((
        [cov[0][0] * u + cov[0][1] * v, cov[1][0] * u + cov[1][1] * v],
        cov,
    ))
}

/// `d_of_l_slope`: D(L) at `box_gamma`, converted to Hasimoto's frame (× (1 − φ)²), fitted with
/// D∞ [1 + 4.18879 (R/L)³] − S/L, the (R/L)³ term of Eq. 22 with the geometric R; S against
/// ξ kT/(6πη). The plain straight line D = D∞ − S/L through the measured values is reported
/// beside it, as is D∞ against Stokes.
fn d_of_l_slope(a: &AnalysisResult, study: &DragStudy, crit: &Criteria) -> Result<Check, String> {
    let g5 = study.box_gamma;
    let eta = a.settings.eta;
    let mut rows = Vec::new();
    let mut plain = Vec::new();
    let mut text = Vec::new();
    let p = &drag_of(a, g5, study.box_length)?.0.params;
    let (kt, r) = (p.kt, p.radius);
    for l in study.all_boxes() {
        let d = drag_of(a, g5, l)?.1;
        let f = (1.0 - theory::volume_fraction(r, l)).powi(2);
        rows.push((1.0 + 4.18879 * (r / l).powi(3), -1.0 / l, d.0 * f, d.1 * f));
        plain.push((1.0, -1.0 / l, d.0, d.1));
        text.push(format!("L = {l}: {:.5} ± {:.5}", d.0, d.1));
    }
    let expected = theory::HASIMOTO_XI * kt / (6.0 * std::f64::consts::PI * eta);
    let stokes = kt / (6.0 * std::f64::consts::PI * eta * r);
    let fit = weighted_fit2(&rows);
    let (stat, main) = match fit {
        Some((c, cov)) => {
            let (s, ds) = (c[1], cov[1][1].sqrt());
            let z = (s - expected) / ds;
            (
                z,
                format!(
                    "slope S = {s:.5} ± {ds:.5} σ³/τ against ξkT/(6πη) = {expected:.5} (η = {eta:.4}): {z:+.2}σ; D∞ = {:.5} ± {:.5} against Stokes (no slip, R = {r}) {stokes:.5}",
                    c[0],
                    cov[0][0].sqrt()
                ),
            )
        }
        None => (
            f64::NAN,
            "the fit is undefined (fewer than two boxes with errors)".into(),
        ),
    };
    let plain_text = weighted_fit2(&plain)
        .map(|(c, cov)| {
            format!(
                "; the plain straight line through the measured D: S = {:.5} ± {:.5}",
                c[1],
                cov[1][1].sqrt()
            )
        })
        .unwrap_or_default();
    crit.check(
        format!("d_of_l_slope(γ={g5})"),
        stat,
        format!(
            "γ = {g5}: D(L) ({}) in Hasimoto's frame fitted with D∞[1 + 4.19(R/L)³] − S/L: {main}{plain_text}",
            text.join(", ")
        ),
    )
}

/// `rotational_slip`: the slip length from D_r (value ± error) against the one from the drag
/// (its error the side of the interval b(D ∓ σ) that faces the rotational value).
fn rotational_slip(gamma: f64, g: &GroupResult, crit: &Criteria) -> Result<Check, String> {
    let l = g.params.box_length;
    let name = format!("rotational_slip(γ={gamma}, L={l})");
    let rot = g
        .slip_length_rotational
        .as_ref()
        .and_then(|b| Some((b.value, b.stderr?)));
    let trans = g.finite_slip_length();
    let (Some((br, sr)), Some(bt)) = (rot, trans) else {
        return crit.check(
            name,
            f64::NAN,
            format!("γ = {gamma}, L = {l}: a slip length is missing (translational {:?}, rotational {rot:?})", g.slip_length),
        );
    };
    let side = match g.slip_length_range {
        Some([lo, hi]) => {
            let edge = if br > bt { hi } else { lo };
            edge.finite().map_or(f64::INFINITY, |e| (e - bt).abs())
        }
        None => f64::NAN,
    };
    let z = (br - bt) / (sr * sr + side * side).sqrt();
    let z = if side.is_infinite() { 0.0 } else { z };
    crit.check(
        name,
        z,
        format!(
            "γ = {gamma}, L = {l}: slip length from rotation {br:.3} ± {sr:.3} σ against translation (drag) {bt:.3} σ (−/+ {side:.3} toward it): {z:+.2}σ"
        ),
    )
}

/// `linear_response`: the drag D at `box_gamma` in the main box at every force, pairwise.
fn linear_response(
    a: &AnalysisResult,
    study: &DragStudy,
    further: &[(f64, AnalysisResult)],
    gamma: f64,
    crit: &Criteria,
) -> Result<Check, String> {
    let (g5, l0) = (gamma, study.box_length);
    let (g, d) = drag_of(a, g5, l0)?;
    let mut points = vec![(study.force, d)];
    for (f, other) in further {
        // A force whose runs give no drag fails the check instead of stopping the validation.
        let d = drag_of(other, g5, l0).map_or((f64::NAN, f64::NAN), |x| x.1);
        points.push((*f, d));
    }
    points.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut worst = 0.0f64;
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            worst = worst.max(sigmas(points[i].1, points[j].1).abs());
        }
    }
    let p = &g.params;
    let (f_max, d_max) = points.last().map(|x| (x.0, x.1 .0)).unwrap_or((0.0, 0.0));
    let v = f_max * d_max / p.kt;
    let re = p.density * v * 2.0 * p.radius / a.settings.eta;
    crit.check(
        format!("linear_response(γ={g5}, L={l0})"),
        worst,
        format!(
            "γ = {g5}, L = {l0}: drag D {} agree within {worst:.2}σ; at F = {f_max} the drift is {v:.4} σ/τ, Re = ρV·2R/η = {re:.2}",
            points
                .iter()
                .map(|(f, d)| format!("at F = {f}: {:.5} ± {:.5}", d.0, d.1))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )
}

/// `dt_convergence`: per integrator, γ and quantity, the weighted straight line q(dt) through
/// the time steps; the statistic is its slope in standard errors (the change across the range
/// over its error).
fn dt_convergence(further: &Further, crit: &Criteria) -> Result<Vec<Check>, String> {
    let mut out = Vec::new();
    let mut keys: Vec<(String, f64)> = further
        .time_steps
        .iter()
        .map(|p| (p.integrator.clone(), p.gamma))
        .collect();
    keys.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    keys.dedup();
    for (integrator, gamma) in keys {
        let mut pts: Vec<&TimeStepPoint> = further
            .time_steps
            .iter()
            .filter(|p| p.integrator == integrator && p.gamma == gamma)
            .collect();
        pts.sort_by(|x, y| x.dt.total_cmp(&y.dt));
        for q in TIME_STEP_QUANTITIES {
            // A quantity no point lists (T_rot where no torque acts) forms no check; one that
            // a point lists without a value fails its series.
            if pts.iter().all(|p| p.get(q).is_none()) {
                continue;
            }
            let series: Vec<(f64, (f64, f64))> = pts
                .iter()
                .filter_map(|p| Some((p.dt, p.get(q)??)))
                .collect();
            let rows: Vec<(f64, f64, f64, f64)> =
                series.iter().map(|&(dt, (v, e))| (1.0, dt, v, e)).collect();
            let (z, change) = match (weighted_fit2(&rows), series.first(), series.last()) {
                (Some((c, cov)), Some(lo), Some(hi)) if series.len() == pts.len() => {
                    let span = hi.0 - lo.0;
                    (
                        c[1] / cov[1][1].sqrt(),
                        format!("{:+.5} ± {:.5}", c[1] * span, cov[1][1].sqrt() * span),
                    )
                }
                _ if series.len() < 2 => (
                    f64::NAN,
                    "– (fewer than two time steps with this estimate)".into(),
                ),
                _ => (f64::NAN, "– (a time step without this estimate)".into()),
            };
            out.push(crit.check(
                format!("dt_convergence({integrator}, γ={gamma}, {q})"),
                z,
                format!(
                    "{integrator}, γ = {gamma}: {q} at dt = {}: change across the range {change} ({z:+.2}σ)",
                    series
                        .iter()
                        .map(|(dt, (v, e))| format!("{dt}: {v:.5} ± {e:.5}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )?);
        }
    }
    for (integrator, dt, what) in &further.time_step_failures {
        out.push(crit.check(
            format!("dt_convergence({integrator}, dt={dt})"),
            f64::NAN,
            format!("{integrator} at dt = {dt}: {what}"),
        )?);
    }
    Ok(out)
}

impl Acceptance {
    pub fn failed(&self) -> usize {
        self.checks.iter().filter(|c| !c.pass).count()
    }

    pub fn passed(&self) -> bool {
        self.failed() == 0
    }
}

/// (a − b) in units of their combined standard error.
pub fn sigmas(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0) / (a.1 * a.1 + b.1 * b.1).sqrt().max(1e-300)
}

fn missing(g: f64, l: f64) -> String {
    format!("no analysed group for γ = {g}, L = {l}")
}

/// The group and its drag (value, stderr).
fn drag_of(a: &AnalysisResult, gamma: f64, l: f64) -> Result<(&GroupResult, (f64, f64)), String> {
    let g = a.group(gamma, l).ok_or_else(|| missing(gamma, l))?;
    let d = g
        .diffusion
        .drag
        .as_ref()
        .and_then(|d| d.with_error())
        .ok_or_else(|| missing(gamma, l))?;
    Ok((g, d))
}

/// Runs the checks on the analysis of `study`. `surface_range` is the colloid's coupling
/// cut-off r_c (σ): the no-slip check allows a hydrodynamic radius up to R + r_c.
///
/// # Errors
/// A group of the study (or its drag) is missing from the analysis.
pub fn evaluate(
    a: &AnalysisResult,
    study: &DragStudy,
    surface_range: f64,
    crit: &Criteria,
    temperatures: &[GroupTemperatures],
    further: &Further,
    skip: &[String],
) -> Result<Acceptance, String> {
    let eta = a.settings.eta;
    let (l0, g5) = (study.box_length, study.box_gamma);
    let mut checks = Vec::new();
    // 1. Drag at box_gamma against Hasimoto, in marble's frame (drift relative to the solvent,
    // −F/N_s on each bead: Eq. 22 ÷ (1 − φ)²); Eq. 22 as printed beside it.
    let (g, drag) = drag_of(a, g5, l0)?;
    let (h, hr) = (g.theory().value, g.theory().relative_frame);
    let (n, n_plain) = (sigmas(drag, (hr, 0.0)), sigmas(drag, (h, 0.0)));
    checks.push(crit.check(
        format!("drag_vs_hasimoto(γ={g5}, L={l0})"),
        n,
        format!(
            "γ = {g5}, L = {l0}: drag D = {:.5} ± {:.5} against Hasimoto in marble's frame {hr:.5} (η = {eta:.4}): {n:+.2}σ (Eq. 22 as printed, {h:.5}: {n_plain:+.2}σ)",
            drag.0, drag.1
        ),
    )?);
    // 2. The three methods agree in every group.
    for g in &a.groups {
        let (gamma, l) = (g.params.gamma, g.params.box_length);
        let m: Vec<(&str, (f64, f64))> = Method::ALL
            .iter()
            .filter_map(|&k| Some((k.key(), g.diffusion.get(k)?.with_error()?)))
            .collect();
        let mut worst = 0.0f64;
        let mut text = Vec::new();
        for i in 0..m.len() {
            text.push(format!("{} {:.5} ± {:.5}", m[i].0, m[i].1 .0, m[i].1 .1));
            for j in i + 1..m.len() {
                worst = worst.max(sigmas(m[i].1, m[j].1).abs());
            }
        }
        let statistic = if m.len() == Method::ALL.len() {
            worst
        } else {
            f64::NAN
        };
        checks.push(crit.check(
            format!("methods_agree(γ={gamma}, L={l})"),
            statistic,
            format!(
                "γ = {gamma}, L = {l}: methods agree within {worst:.2}σ ({})",
                text.join(", ")
            ),
        )?);
    }
    // 3. D decreases with γ from near perfect slip to near no slip.
    let drags: Vec<(f64, &GroupResult, (f64, f64))> = study
        .gammas
        .iter()
        .map(|&gamma| drag_of(a, gamma, l0).map(|(g, d)| (gamma, g, d)))
        .collect::<Result<_, _>>()?;
    let (Some(first), Some(last)) = (drags.first(), drags.last()) else {
        return Err("the study has no γ series".into());
    };
    for w in drags.windows(2) {
        let s = sigmas(w[0].2, w[1].2);
        checks.push(crit.check(
            format!("d_decreases(γ={} → {}, L={l0})", w[0].0, w[1].0),
            s,
            format!(
                "D(γ = {}) = {:.5} ± {:.5} ≥ D(γ = {}) = {:.5} ± {:.5} within 2σ ({s:+.2}σ)",
                w[0].0, w[0].2 .0, w[0].2 .1, w[1].0, w[1].2 .0, w[1].2 .1
            ),
        )?);
    }
    let drop = sigmas(first.2, last.2);
    checks.push(crit.check(
        format!("drop_is_significant(γ={} → {}, L={l0})", first.0, last.0),
        drop,
        format!(
            "the drop from γ = {} to γ = {} is significant: {drop:.2}σ",
            first.0, last.0
        ),
    )?);
    // Both limits in marble's frame (the conversion holds for any surface condition).
    let hs = &first.1.theory();
    let slip = hs.full_slip * hs.relative_frame / hs.value;
    let s0 = sigmas(first.2, (slip, 0.0));
    checks.push(crit.check(
        format!("perfect_slip(γ={}, L={l0})", first.0),
        s0,
        format!(
            "γ = {}: D = {:.5} ± {:.5} against perfect slip {slip:.5} (marble's frame): {s0:+.2}σ",
            first.0, first.2 .0, first.2 .1
        ),
    )?);
    // No slip for a marble: its friction acts on beads up to r_c beyond R, so a no-slip marble
    // is a no-slip sphere whose hydrodynamic radius lies in that shell, R ≤ R_h ≤ R + r_c
    // (docs/validation.md: R_h = 3.25 ± 0.1 σ at γ = 20 with 10 seeds). The check is that D
    // lies between the no-slip values of those two radii within 2σ; a slipping surface
    // (R_h < R) fails it. The statistic is how far D lies outside that interval (σ, ≤ 0
    // inside); the deviation from the radius-R value is printed beside it.
    let p = &last.1.params;
    let r = p.radius;
    let noslip = last.1.theory().relative_frame;
    let s20 = sigmas(last.2, (noslip, 0.0));
    let outer = theory::hasimoto_relative(p.kt, eta, r + surface_range, l0);
    let s_outer = sigmas(last.2, (outer, 0.0));
    let outside = if s20.is_nan() || s_outer.is_nan() {
        f64::NAN
    } else {
        s20.max(-s_outer)
    };
    let rh = last
        .1
        .radii_relative_frame()
        .drag
        .map(|x| format!("{x:.2}"))
        .unwrap_or("–".into());
    checks.push(crit.check(
        format!("no_slip(γ={}, L={l0})", last.0),
        outside,
        format!(
            "γ = {}: D = {:.5} ± {:.5} lies between no slip at R = {r} ({noslip:.5}: {s20:+.2}σ) and at R + r_c = {} ({outer:.5}: {s_outer:+.2}σ), marble's frame; R_h = {rh} σ",
            last.0,
            last.2 .0,
            last.2 .1,
            r + surface_range
        ),
    )?);
    // 4. D(L) at box_gamma follows Hasimoto.
    for l in study.all_boxes() {
        let (g, d) = drag_of(a, g5, l)?;
        let (hl, plain) = (g.theory().relative_frame, g.theory().value);
        let (s, s_plain) = (sigmas(d, (hl, 0.0)), sigmas(d, (plain, 0.0)));
        checks.push(crit.check(
            format!("d_of_l_vs_hasimoto(γ={g5}, L={l})"),
            s,
            format!(
                "γ = {g5}, L = {l}: drag D = {:.5} ± {:.5} against Hasimoto in marble's frame {hl:.5}: {s:+.2}σ (Eq. 22 as printed, {plain:.5}: {s_plain:+.2}σ)",
                d.0, d.1
            ),
        )?);
    }
    // 5. Errors small enough for the comparisons to mean something.
    for g in &a.groups {
        let (gamma, l) = (g.params.gamma, g.params.box_length);
        let rel: Vec<(&str, f64)> = Method::ALL
            .iter()
            .filter_map(|&k| {
                let (v, e) = g.diffusion.get(k)?.with_error()?;
                Some((k.key(), 100.0 * e / v.abs()))
            })
            .collect();
        let worst = if rel.len() == Method::ALL.len() {
            rel.iter().map(|r| r.1).fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        checks.push(crit.check(
            format!("relative_errors(γ={gamma}, L={l})"),
            worst,
            format!(
                "γ = {gamma}, L = {l}: relative errors {} (largest {worst:.1} %)",
                rel.iter()
                    .map(|(k, r)| format!("{k} {r:.1} %"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )?);
    }
    // 6. The colloid's kinetic temperatures.
    for t in temperatures {
        let rot = if t.rotation_free { None } else { t.rotational };
        let parts: Vec<(&str, (f64, f64))> = [("T_trans", t.translational), ("T_rot", rot)]
            .into_iter()
            .filter_map(|(n, x)| Some((n, x?)))
            .collect();
        let free = if t.rotation_free {
            "; T_rot not judged: no torque acts, the rotation keeps its initial ω"
        } else {
            ""
        };
        let expected = if t.rotation_free { 1 } else { 2 };
        let worst = if parts.len() == expected {
            parts
                .iter()
                .map(|(_, (v, e))| 100.0 * ((v / t.kt - 1.0).abs() + 2.0 * e / t.kt))
                .fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        checks.push(crit.check(
            format!("colloid_temperatures(γ={}, L={})", t.gamma, t.box_length),
            worst,
            format!(
                "γ = {}, L = {}: {} (|T/kT − 1| + 2σ up to {worst:.2} %){free}",
                t.gamma,
                t.box_length,
                parts
                    .iter()
                    .map(|(n, (v, e))| format!("{n} = {v:.4} ± {e:.4} kT"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )?);
    }
    let skipped = |id: &str| skip.iter().any(|s| s == id);
    let mut absent = Vec::new();
    // 7. The slip length from rotation against the one from translation, every γ > 0 of the
    // main box (at γ = 0 the translational b is infinite or meaningless).
    for (gamma, g, _) in drags.iter().filter(|d| d.0 > 0.0) {
        checks.push(rotational_slip(*gamma, g, crit)?);
    }
    // 8. The slope of D(1/L) against the measured η.
    if study.all_boxes().len() >= 3 {
        checks.push(d_of_l_slope(a, study, crit)?);
    } else if !skipped("d_of_l_slope") {
        absent.push("d_of_l_slope: needs three boxes or more".to_string());
    }
    // 9. Linear response in the force.
    if !further.linear_response.is_empty() {
        let gamma = further.linear_response_gamma.unwrap_or(study.box_gamma);
        checks.push(linear_response(
            a,
            study,
            &further.linear_response,
            gamma,
            crit,
        )?);
    } else if !skipped("linear_response") {
        absent.push("linear_response: no runs at further forces".to_string());
    }
    // 10. Time-step convergence.
    if !further.time_steps.is_empty() || !further.time_step_failures.is_empty() {
        checks.extend(dt_convergence(further, crit)?);
    } else if !skipped("dt_convergence") {
        absent.push("dt_convergence: no time-step study".to_string());
    }
    // Skipped families, and the planned criteria, are listed, not judged.
    checks.retain(|c| {
        let id = c.name.split('(').next().unwrap_or(&c.name);
        !skip.iter().any(|s| s == id)
    });
    let mut not_evaluated: Vec<String> = skip
        .iter()
        .map(|id| format!("{id}: skipped by this study size"))
        .collect();
    not_evaluated.extend(absent);
    not_evaluated.extend(crit.planned().map(|c| {
        format!(
            "{}: planned ({}; needs {})",
            c.id,
            c.compares,
            c.runs.as_deref().unwrap_or("runs not in validate")
        )
    }));
    let hydrodynamic_radii = a
        .groups
        .iter()
        .map(|g| RadiusInfo {
            gamma: g.params.gamma,
            box_length: g.params.box_length,
            radius: g.params.radius,
            surface_range,
            relative_frame: g.radii_relative_frame(),
        })
        .collect();
    Ok(Acceptance {
        eta,
        eta_source: a.settings.eta_source.clone(),
        criteria_written: crit.written.clone(),
        checks,
        not_evaluated,
        hydrodynamic_radii,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::result::tests::{group, settings};
    use crate::result::{RotationalSlipLength, SlipLength};
    use crate::study::{validate_plan, ValidateOptions, ValidatePlan};

    pub(crate) fn plan() -> ValidatePlan {
        validate_plan(&ValidateOptions {
            box_length: 14.0,
            boxes: vec![11.0, 18.0],
            tau: 1500.0,
            seeds: 3,
            force: 3.0,
            forces: vec![1.5, 6.0],
            integrator: None,
            dt: None,
            time_steps: None,
        })
    }

    /// The committed criteria on `a` as the default plan's study, without temperatures or
    /// further runs.
    fn judge(a: &AnalysisResult) -> Result<Acceptance, String> {
        evaluate(
            a,
            &plan().study,
            1.0,
            &Criteria::committed(),
            &[],
            &Further::default(),
            &[],
        )
    }

    /// An analysis where every drag D is `at(γ, L)` with error `s`, GK and MSD equal to it.
    pub(crate) fn analysis(at: &dyn Fn(f64, f64) -> f64, s: f64) -> AnalysisResult {
        let p = plan();
        let mut points: Vec<(f64, f64)> = p.study.gammas.iter().map(|&g| (g, 14.0)).collect();
        points.extend([(5.0, 11.0), (5.0, 18.0)]);
        AnalysisResult {
            groups: points
                .into_iter()
                .map(|(g, l)| {
                    let d = at(g, l);
                    let mut r = group(g, l, (d, s), (d, s), Some((d, s)));
                    r.slip_length_range = Some([SlipLength::Finite(0.2), SlipLength::Finite(0.4)]);
                    r.slip_length_rotational = Some(RotationalSlipLength {
                        value: 0.3,
                        stderr: Some(0.1),
                        from: "green_kubo".into(),
                        green_kubo: Some(0.3),
                        orientation: None,
                    });
                    r
                })
                .collect(),
            settings: settings(),
        }
    }

    /// marble's no-slip value at R_h = 3.2 (inside the friction shell), perfect slip at γ = 0,
    /// linear in between up to γ = 5.
    fn physical(g: f64, l: f64) -> f64 {
        let (kt, eta) = (1.0, settings().eta);
        let noslip = theory::hasimoto_relative(kt, eta, 3.0, l);
        let slip = theory::diffusion_with_slip(kt, eta, 3.0, l, f64::INFINITY)
            * (noslip / theory::hasimoto(kt, eta, 3.0, l));
        let near = theory::hasimoto_relative(kt, eta, 3.05, l);
        if g >= 5.0 {
            near
        } else {
            slip + (near - slip) * g / 5.0
        }
    }

    #[test]
    fn a_study_that_follows_the_theory_passes_every_check() {
        let a = analysis(&physical, 0.0002);
        let temps = [temperatures(1.002, 0.001)];
        let acc = evaluate(
            &a,
            &plan().study,
            1.0,
            &Criteria::committed(),
            &temps,
            &Further::default(),
            &[],
        )
        .unwrap();
        // 1 + 5 groups + 2 steps + drop + slip + no slip + 3 boxes + 5 groups' errors + 1
        // group's temperatures + 2 rotational slip lengths + the D(1/L) slope; without the
        // further runs, linear response and the time steps are listed as not evaluated.
        assert_eq!(acc.checks.len(), 1 + 5 + 2 + 1 + 1 + 1 + 3 + 5 + 1 + 2 + 1);
        assert_eq!(
            acc.not_evaluated,
            vec![
                "linear_response: no runs at further forces",
                "dt_convergence: no time-step study"
            ]
        );
        assert_eq!(Criteria::committed().planned().count(), 0);
        assert!(acc.passed(), "{:#?}", acc.checks);
        assert_eq!(acc.hydrodynamic_radii.len(), 5);
        assert!(acc.checks[0]
            .line()
            .starts_with("PASS γ = 5, L = 14: drag D = "));
        assert!(acc.hydrodynamic_radii[0]
            .line()
            .starts_with("γ = 0.0, L = 14.0: no-slip hydrodynamic radius"));
        assert!(acc.hydrodynamic_radii[0]
            .line()
            .ends_with("(R = 3; the surface friction reaches r_c = 1 beyond R)"));
        let back: Acceptance = serde_json::from_str(&serde_json::to_string(&acc).unwrap()).unwrap();
        for (b, c) in back.checks.iter().zip(&acc.checks) {
            assert_eq!(
                (&b.name, b.pass, b.rule, &b.detail),
                (&c.name, c.pass, c.rule, &c.detail)
            );
            assert!((b.statistic - c.statistic).abs() <= 1e-12 * c.statistic.abs().max(1.0));
        }
        assert_eq!(back.checks.len(), acc.checks.len());
    }

    /// Drag at γ = 5 in the main box moved to 1.99σ and 2.01σ from Hasimoto in marble's frame.
    #[test]
    fn the_drag_check_passes_just_inside_two_sigma_and_fails_just_outside() {
        let s = 0.0002;
        for (k, pass) in [(1.99, true), (2.01, false), (-1.99, true), (-2.01, false)] {
            let at = |g: f64, l: f64| {
                if g == 5.0 && l == 14.0 {
                    theory::hasimoto_relative(1.0, settings().eta, 3.0, 14.0) + k * s
                } else {
                    physical(g, l)
                }
            };
            let acc = judge(&analysis(&at, s)).unwrap();
            let c = &acc.checks[0];
            assert!((c.statistic - k).abs() < 1e-9, "{}", c.statistic);
            assert_eq!(c.pass, pass, "{k}: {}", c.line());
            assert_eq!(c.line().starts_with("PASS"), pass);
        }
    }

    #[test]
    fn methods_that_disagree_or_are_missing_fail_their_check() {
        let mut a = analysis(&physical, 0.0002);
        // GK 2.1 combined σ above MSD and drag (σ_combined = √2 · 0.0002).
        a.groups[1].diffusion.green_kubo.value += 2.1 * 0.0002 * 2f64.sqrt();
        a.groups[2].diffusion.drag = None;
        let acc = judge(&a);
        // γ = 20 lacks its drag: the study cannot be checked.
        assert!(acc
            .unwrap_err()
            .contains("no analysed group for γ = 20, L = 14"));
        a.groups[2] = analysis(&physical, 0.0002).groups[2].clone();
        a.groups[3].diffusion.msd.stderr = None;
        let acc = judge(&a).unwrap();
        let agree: Vec<&Check> = acc
            .checks
            .iter()
            .filter(|c| c.name.starts_with("methods_agree"))
            .collect();
        assert!(!agree[1].pass && (agree[1].statistic - 2.1).abs() < 1e-9);
        assert!(!agree[3].pass && agree[3].statistic.is_nan());
        assert!(agree[0].pass && agree[2].pass && agree[4].pass);
        // The missing error also fails that group's relative-error check.
        assert_eq!(acc.failed(), 3);
        assert!(acc
            .checks
            .iter()
            .any(|c| c.name.starts_with("relative_errors(γ=5, L=11)") && !c.pass));
    }

    #[test]
    fn a_slipping_surface_at_high_friction_fails_the_no_slip_check() {
        // D(γ = 20) at perfect slip: R_h < R.
        let at = |g: f64, l: f64| {
            if g == 20.0 {
                physical(0.0, l)
            } else {
                physical(g, l)
            }
        };
        let acc = judge(&analysis(&at, 0.0002)).unwrap();
        let c = acc
            .checks
            .iter()
            .find(|c| c.name.starts_with("no_slip"))
            .unwrap();
        assert!(!c.pass && c.statistic > 2.0, "{}", c.line());
        let step = acc
            .checks
            .iter()
            .find(|c| c.name.starts_with("d_decreases(γ=5 → 20"))
            .unwrap();
        assert!(!step.pass, "{}", step.line());
        // A no-slip sphere larger than R + r_c fails it from the other side.
        let big = |g: f64, l: f64| {
            if g == 20.0 {
                theory::hasimoto_relative(1.0, settings().eta, 4.5, l)
            } else {
                physical(g, l)
            }
        };
        let acc = judge(&analysis(&big, 0.0002)).unwrap();
        let c = acc
            .checks
            .iter()
            .find(|c| c.name.starts_with("no_slip"))
            .unwrap();
        assert!(!c.pass, "{}", c.line());
        // With r_c = 2 the shell reaches R = 5 and the same D passes.
        let acc = evaluate(
            &analysis(&big, 0.0002),
            &plan().study,
            2.0,
            &Criteria::committed(),
            &[],
            &Further::default(),
            &[],
        )
        .unwrap();
        let c = acc
            .checks
            .iter()
            .find(|c| c.name.starts_with("no_slip"))
            .unwrap();
        assert!(c.pass, "{}", c.line());
    }

    /// Runs at F = 1.5 and 6 that agree with F = 3, and a flat time-step study.
    fn further() -> Further {
        let flat = |integrator: &str, dt: f64| TimeStepPoint {
            integrator: integrator.into(),
            dt,
            gamma: 5.0,
            values: TIME_STEP_QUANTITIES
                .iter()
                .map(|q| (q.to_string(), Some((1.0, 0.01))))
                .collect(),
        };
        Further {
            linear_response: vec![
                (1.5, analysis(&physical, 0.0004)),
                (6.0, analysis(&physical, 0.0001)),
            ],
            time_steps: vec![flat("shardlow", 0.01), flat("shardlow", 0.03)],
            time_step_failures: Vec::new(),
            linear_response_gamma: None,
        }
    }

    /// Linear response passes when the drag is the same at every force and fails when the
    /// largest force's drag is 3σ off; the Reynolds number is stated.
    #[test]
    fn linear_response_compares_the_drag_at_every_force() {
        let c = Criteria::committed();
        let a = analysis(&physical, 0.0002);
        let run = |f: &Further| {
            let acc = evaluate(&a, &plan().study, 1.0, &c, &[], f, &[]).unwrap();
            acc.checks
                .into_iter()
                .find(|k| k.name.starts_with("linear_response"))
                .unwrap()
        };
        let ok = run(&further());
        assert!(ok.pass && ok.statistic < 1e-9, "{}", ok.line());
        // At another γ of the main box when the further forces ran there (the paper study
        // drives them at γ = 0, where the drift is fastest).
        let at0 = run(&Further {
            linear_response_gamma: Some(0.0),
            ..further()
        });
        assert!(at0.name.starts_with("linear_response(γ=0,"), "{}", at0.name);
        assert!(
            ok.detail.contains("at F = 6: ") && ok.detail.contains("Re = "),
            "{}",
            ok.detail
        );
        let mut off = further();
        let shift = 3.0 * (0.0002f64.powi(2) + 0.0001f64.powi(2)).sqrt();
        for g in &mut off.linear_response[1].1.groups {
            if let Some(d) = g.diffusion.drag.as_mut() {
                d.value += shift;
            }
        }
        let bad = run(&off);
        assert!(
            !bad.pass && (bad.statistic - 3.0).abs() < 1e-6,
            "{}",
            bad.line()
        );
    }

    /// A series flat within its errors passes; one whose value grows by 5 errors across the
    /// dt range fails; a time step that blew up fails its series.
    #[test]
    fn dt_convergence_fits_a_line_through_the_time_steps() {
        let c = Criteria::committed();
        let point = |dt: f64, v: f64| TimeStepPoint {
            integrator: "velocity-verlet".into(),
            dt,
            gamma: 20.0,
            values: vec![("T_trans".into(), Some((v, 0.01)))],
        };
        let dts = [0.005, 0.01, 0.02, 0.03];
        let run = |pts: Vec<TimeStepPoint>, failures: Vec<(String, f64, String)>| {
            dt_convergence(
                &Further {
                    linear_response: Vec::new(),
                    time_steps: pts,
                    time_step_failures: failures,
                    linear_response_gamma: None,
                },
                &c,
            )
            .unwrap()
        };
        let flat = run(dts.iter().map(|&dt| point(dt, 1.0)).collect(), Vec::new());
        let t = flat.iter().find(|k| k.name.ends_with("T_trans)")).unwrap();
        assert!(t.pass && t.statistic.abs() < 1e-9, "{}", t.line());
        // A quantity no point measures forms no check; one that some points lack fails.
        assert!(flat.iter().all(|k| !k.name.ends_with("drag)")));
        let mut gap: Vec<TimeStepPoint> = dts.iter().map(|&dt| point(dt, 1.0)).collect();
        gap[1].values[0].1 = None;
        let t = run(gap, Vec::new());
        assert!(!t[0].pass && t[0].statistic.is_nan(), "{}", t[0].line());
        // A slope of 5 errors of the line: T = 1 + a dt with a chosen so that a/σ_a = 5.
        let rows: Vec<(f64, f64, f64, f64)> = dts.iter().map(|&dt| (1.0, dt, 1.0, 0.01)).collect();
        let sa = weighted_fit2(&rows).unwrap().1[1][1].sqrt();
        let drifting = run(
            dts.iter()
                .map(|&dt| point(dt, 1.0 + 5.0 * sa * dt))
                .collect(),
            Vec::new(),
        );
        let t = drifting
            .iter()
            .find(|k| k.name.ends_with("T_trans)"))
            .unwrap();
        assert!(!t.pass && (t.statistic - 5.0).abs() < 1e-6, "{}", t.line());
        let failed = run(
            vec![point(0.005, 1.0)],
            vec![("velocity-verlet".into(), 0.03, "blew up at step 6".into())],
        );
        let f = failed.last().unwrap();
        assert!(!f.pass && f.detail.contains("blew up"), "{}", f.line());
    }

    /// Exact Hasimoto values in marble's frame (R = 3, the test's η) over L = 11, 14, 18 give
    /// the slope ξkT/(6πη) with the fit of the criterion, while the plain straight line finds
    /// 65 % of it (data/acceptance.toml, history of d_of_l_slope).
    #[test]
    fn the_d_of_l_slope_of_exact_hasimoto_values_is_xi_kt_over_6_pi_eta() {
        let eta = settings().eta;
        let exact = |_: f64, l: f64| theory::hasimoto_relative(1.0, eta, 3.0, l);
        let a = analysis(&exact, 1e-6);
        let k = d_of_l_slope(&a, &plan().study, &Criteria::committed()).unwrap();
        assert!(k.pass && k.statistic.abs() < 0.05, "{}", k.line());
        let expected = theory::HASIMOTO_XI / (6.0 * std::f64::consts::PI * eta);
        let plain: f64 = k
            .detail
            .rsplit("S = ")
            .next()
            .and_then(|t| t.split(' ').next())
            .and_then(|t| t.parse().ok())
            .unwrap();
        assert!(
            (plain / expected - 0.652).abs() < 0.01,
            "{plain} against {expected}"
        );
        // A slope 20 % steeper fails.
        let steep = |g: f64, l: f64| exact(g, l) - 0.2 * expected / l;
        let k = d_of_l_slope(
            &analysis(&steep, 1e-5),
            &plan().study,
            &Criteria::committed(),
        )
        .unwrap();
        assert!(!k.pass, "{}", k.line());
    }

    /// The translational b = 0.25 has the interval [0.2, 0.4]: a rotational 0.3 ± 0.1 above it
    /// is compared with the upper side (0.15, +0.27σ), one below it, 0.1 ± 0.1, with the lower
    /// (0.05, −1.34σ); 3σ off fails; a missing rotational b fails.
    #[test]
    fn rotational_slip_uses_the_side_of_the_interval_toward_the_rotational_value() {
        let c = Criteria::committed();
        let mut g = analysis(&physical, 0.0002).groups[1].clone();
        let k = rotational_slip(5.0, &g, &c).unwrap();
        let z = 0.05 / (0.01f64 + 0.15 * 0.15).sqrt();
        assert!(k.pass && (k.statistic - z).abs() < 1e-9, "{}", k.line());
        g.slip_length_rotational.as_mut().unwrap().value = 0.1;
        let k = rotational_slip(5.0, &g, &c).unwrap();
        let z = -0.15 / (0.01f64 + 0.05 * 0.05).sqrt();
        assert!(k.pass && (k.statistic - z).abs() < 1e-9, "{}", k.line());
        g.slip_length_rotational.as_mut().unwrap().value = 0.25 + 3.0 * (0.01f64 + 0.0225).sqrt();
        let k = rotational_slip(5.0, &g, &c).unwrap();
        assert!(!k.pass && (k.statistic - 3.0).abs() < 1e-9, "{}", k.line());
        g.slip_length_rotational = None;
        assert!(!rotational_slip(5.0, &g, &c).unwrap().pass);
    }

    /// The lab-frame M⟨V²⟩/3 at rest, kT M_s/(M + M_s), plus the drift's M|V̄|²/3, gives kT; so
    /// does a sampled run (its mean's scatter added back) on average, within 4 errors.
    #[test]
    fn temperature_about_drift_undoes_the_zero_momentum_share_and_the_drift() {
        let (m, ms, v) = (339.29, 8232.0, [0.02, -0.001, 0.0]);
        let v2: f64 = v.iter().map(|x| x * x).sum();
        let lab = ms / (m + ms) + m * v2 / 3.0;
        assert!((temperature_about_drift(lab, v, 0.0, m, ms) - 1.0).abs() < 1e-12);
        assert!((temperature_about_drift(ms / (m + ms), [0.0; 3], 0.0, m, ms) - 1.0).abs() < 1e-12);
        // A sampled run: V = V̄ + δ with Var(δ_a) = kT M_s/(M(M + M_s)) per component (sums of
        // 12 uniforms from splitmix64), 400 runs of 1000 samples; each run's mean scatter is
        // added back, and the runs average to kT within 4 errors.
        let mut state = 7u64;
        let mut uniform = move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let var = ms / (m * (m + ms));
        let (n, mut est) = (1000usize, Vec::new());
        for _ in 0..400 {
            let mut sum = [0.0; 3];
            let mut sq = 0.0;
            for _ in 0..n {
                for a in 0..3 {
                    let g: f64 = (0..12).map(|_| uniform()).sum::<f64>() - 6.0;
                    let x = v[a] + g * var.sqrt();
                    sum[a] += x;
                    sq += x * x;
                }
            }
            let mean = sum.map(|s| s / n as f64);
            let lab = m * sq / n as f64 / 3.0;
            est.push(temperature_about_drift(
                lab,
                mean,
                3.0 * var / n as f64,
                m,
                ms,
            ));
        }
        let avg = est.iter().sum::<f64>() / est.len() as f64;
        let sd = (est.iter().map(|t| (t - avg).powi(2)).sum::<f64>() / est.len() as f64).sqrt();
        let err = sd / (est.len() as f64).sqrt();
        assert!((avg - 1.0).abs() < 4.0 * err, "{avg} ± {err}");
    }

    /// Equipartition at fixed total momentum: each colloid's lab-frame ⟨M_k δv_k²⟩/3 is
    /// kT(1 − M_k/M_sys). Two colloids of masses 339 and 100 in a system of mass 5000, each
    /// velocity an AR(1) series (correlation 0.9 per frame, so the blocks matter) about its
    /// own drift with that variance: over 100 runs of 4000 frames the estimates average to kT
    /// within 4 errors of their mean, and the errors the function gives agree with the runs'
    /// scatter within 30 %. It resolves the momentum factor (without it the mean is 4 % low,
    /// about 15 of the band's errors) but not the added-back variance of the mean (0.5 % here).
    #[test]
    fn frames_temperature_about_drift_is_equipartition_at_fixed_momentum() {
        use marble_core::philox::PhiloxRng;
        let (ms, drift): (f64, [[f64; 3]; 2]) = (5000.0, [[0.03, 0.0, -0.01], [0.0, 0.05, 0.0]]);
        let masses: [f64; 2] = [339.0, 100.0];
        let (n, rho) = (4000usize, 0.9f64);
        let mut g = PhiloxRng::seeded(11);
        let (mut est, mut errs) = (Vec::new(), Vec::new());
        for _ in 0..100 {
            let mut series: Vec<[Vec<f64>; 3]> = Vec::new();
            for (k, &m) in masses.iter().enumerate() {
                let sd = ((1.0 - m / ms) / m).sqrt();
                let mut v: [Vec<f64>; 3] = Default::default();
                for a in 0..3 {
                    let mut x = sd * g.gaussian();
                    for _ in 0..n {
                        v[a].push(drift[k][a] + x);
                        x = rho * x + sd * (1.0 - rho * rho).sqrt() * g.gaussian();
                    }
                }
                series.push(v);
            }
            let input: Vec<([&[f64]; 3], f64)> = series
                .iter()
                .zip(masses)
                .map(|(v, m)| ([&v[0][..], &v[1][..], &v[2][..]], m))
                .collect();
            let (t, e) = frames_temperature_about_drift(&input, ms).unwrap();
            est.push(t);
            errs.push(e);
        }
        let k = est.len() as f64;
        let avg = est.iter().sum::<f64>() / k;
        let sd = (est.iter().map(|t| (t - avg).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
        assert!(
            (avg - 1.0).abs() < 4.0 * sd / k.sqrt(),
            "{avg} ± {}",
            sd / k.sqrt()
        );
        let typical = errs.iter().sum::<f64>() / k;
        assert!(
            (typical / sd - 1.0).abs() < 0.3,
            "error {typical} against scatter {sd}"
        );
        assert!(frames_temperature_about_drift(&[([&[0.0; 10][..]; 3], 1.0)], 10.0).is_none());
    }

    fn temperatures(t: f64, e: f64) -> GroupTemperatures {
        GroupTemperatures {
            gamma: 20.0,
            box_length: 14.0,
            kt: 1.0,
            translational: Some((t, e)),
            rotational: Some((1.0, e)),
            rotation_free: false,
        }
    }

    /// The committed data/acceptance.toml parses; every evaluated criterion is a family of
    /// checks that `evaluate` forms, every family it forms has a criterion, and the planned
    /// ones say which runs they need.
    #[test]
    fn committed_acceptance_file_names_every_evaluated_check() {
        let c = Criteria::committed();
        assert!(!c.written.is_empty());
        let temps = [temperatures(1.0, 0.001)];
        let acc = evaluate(
            &analysis(&physical, 0.0002),
            &plan().study,
            1.0,
            &c,
            &temps,
            &further(),
            &[],
        )
        .unwrap();
        assert!(acc.not_evaluated.is_empty(), "{:?}", acc.not_evaluated);
        let mut formed: Vec<&str> = acc
            .checks
            .iter()
            .map(|k| k.name.split('(').next().unwrap())
            .collect();
        formed.sort();
        formed.dedup();
        let mut evaluated: Vec<&str> = c
            .check
            .iter()
            .filter(|k| k.status == Status::Evaluated)
            .map(|k| k.id.as_str())
            .collect();
        evaluated.sort();
        assert_eq!(formed, evaluated);
        for p in c.planned() {
            assert!(p.runs.is_some(), "{}", p.id);
        }
        for id in &c.reduced.skip {
            assert!(c.get(id).is_ok(), "{id}");
        }
        assert_eq!(c.study.seeds, plan().options.seeds);
        assert!(Criteria::parse("written = 1").is_err());
    }

    /// The acceptance file's `[paper]` is the study `marble reproduce --profile paper` runs.
    #[test]
    fn the_paper_study_of_the_acceptance_file_is_the_paper_profile() {
        let c = Criteria::committed().paper;
        let p = crate::study::reproduce_plan(crate::study::Profile::Paper);
        let s = &p.study;
        assert_eq!(c.box_length, s.box_length);
        assert_eq!(c.boxes, s.boxes);
        assert_eq!(c.gammas, s.gammas);
        assert_eq!(c.box_gamma, s.box_gamma);
        assert_eq!(c.seeds, s.seeds);
        assert!((c.tau - s.production_time()).abs() < 1e-9);
        assert_eq!(c.force, s.force);
        let forces: Vec<f64> = p.linear_response.iter().map(|(f, _)| *f).collect();
        assert_eq!(c.forces, forces);
        for (_, lr) in &p.linear_response {
            assert_eq!(lr.gammas, vec![c.forces_gamma.unwrap_or(c.box_gamma)]);
            assert_eq!(lr.box_length, c.box_length);
            assert_eq!(lr.seeds, c.seeds);
        }
        assert!(c.skip.is_empty());
    }

    /// Without a torque (γ = 0) T_rot keeps its initial value and is not judged: T_rot = 2
    /// with no error passes beside a T_trans at kT; the same T_rot with a torque fails.
    #[test]
    fn free_rotation_is_not_a_temperature() {
        let c = Criteria::committed();
        let a = analysis(&physical, 0.0002);
        let mut t = temperatures(1.0, 0.001);
        t.rotational = Some((2.0, 0.0));
        let judge = |t: &GroupTemperatures| {
            evaluate(
                &a,
                &plan().study,
                1.0,
                &c,
                std::slice::from_ref(t),
                &Further::default(),
                &[],
            )
            .unwrap()
            .checks
            .into_iter()
            .find(|k| k.name.starts_with("colloid_temperatures"))
            .unwrap()
        };
        assert!(!judge(&t).pass);
        t.rotation_free = true;
        let k = judge(&t);
        assert!(
            k.pass && k.detail.contains("T_rot not judged"),
            "{}",
            k.line()
        );
    }

    /// A temperature 2 % off fails the 1 % criterion; a skipped family is listed, not judged.
    #[test]
    fn hot_colloid_fails_and_skipped_checks_are_listed() {
        let c = Criteria::committed();
        let a = analysis(&physical, 0.0002);
        let acc = evaluate(
            &a,
            &plan().study,
            1.0,
            &c,
            &[temperatures(1.02, 0.001)],
            &Further::default(),
            &[],
        )
        .unwrap();
        let t = acc
            .checks
            .iter()
            .find(|k| k.name.starts_with("colloid_temperatures"))
            .unwrap();
        assert!(!t.pass && (t.statistic - 2.2).abs() < 1e-9, "{t:?}");
        let skip = vec!["colloid_temperatures".to_string()];
        let acc = evaluate(
            &a,
            &plan().study,
            1.0,
            &c,
            &[temperatures(1.02, 0.001)],
            &Further::default(),
            &skip,
        )
        .unwrap();
        assert!(acc.passed());
        assert!(acc.not_evaluated[0].starts_with("colloid_temperatures: skipped"));
    }

    #[test]
    fn sigma_rule_boundaries() {
        assert!(Rule::AbsBelow.holds(-1.999, 2.0) && !Rule::AbsBelow.holds(2.0, 2.0));
        assert!(Rule::Above.holds(3.001, 3.0) && !Rule::Above.holds(3.0, 3.0));
        assert!(Rule::Below.holds(1.999, 2.0) && !Rule::Below.holds(f64::NAN, 2.0));
        assert!((sigmas((1.0, 0.3), (0.5, 0.4)) - 1.0).abs() < 1e-12);
    }
}
