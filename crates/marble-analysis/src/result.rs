//! The typed result of [`crate::analyze`], written as `analysis.json` and read back from it.
//!
//! Keys and nesting of the file: `groups[]` with `inputs`, `params`, `diffusion.<method>`
//! (`green_kubo`, `msd`, `drag` when a force was applied) `.{value,stderr,error_from}`,
//! `hasimoto.{value,eta,…}`, `slip_length` (a number, or the string `"infinite"`), the
//! hydrodynamic radii, …, `diffusion_rotational` (when the inputs have an angular velocity:
//! `green_kubo`, `orientation`, `rotation_vector_msd` `.{value,stderr,error_from}`, their
//! windows and `theory`) with `slip_length_rotational` beside `slip_length`; `settings` with
//! the options of the analysis.
//!
//! JSON has no NaN or ∞: serde_json writes a non-finite number as `null`, and the numbers read
//! back here turn `null` into NaN.

use crate::diffusion::Estimate;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::path::Path;

/// `null` (how serde_json writes NaN and ±∞) as NaN.
pub(crate) fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan() -> f64 {
    f64::NAN
}

/// One of the three estimators of the translational D.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    GreenKubo,
    Msd,
    Drag,
}

impl Method {
    /// The three, in the order tables and reports list them.
    pub const ALL: [Method; 3] = [Method::GreenKubo, Method::Msd, Method::Drag];

    /// The method's key in `analysis.json`.
    pub fn key(self) -> &'static str {
        match self {
            Method::GreenKubo => "green_kubo",
            Method::Msd => "msd",
            Method::Drag => "drag",
        }
    }
}

/// A group's D by one method: the value, its standard error and where the error comes from
/// (`runs`: the spread between runs; `blocks`: blocks within the single run).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodEstimate {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub stderr: Option<f64>,
    pub error_from: String,
}

impl MethodEstimate {
    pub fn new(e: &Estimate, error_from: &str) -> MethodEstimate {
        MethodEstimate {
            value: e.value,
            stderr: e.stderr,
            error_from: error_from.into(),
        }
    }

    pub fn estimate(&self) -> Estimate {
        Estimate {
            value: self.value,
            stderr: self.stderr,
        }
    }

    /// (value, stderr) when the error is known.
    pub fn with_error(&self) -> Option<(f64, f64)> {
        Some((self.value, self.stderr?))
    }
}

/// `diffusion` of a group (σ²/τ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diffusion {
    pub green_kubo: MethodEstimate,
    pub msd: MethodEstimate,
    /// Only for driven runs (`colloid.external_force` ≠ 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag: Option<MethodEstimate>,
    /// Green–Kubo with the periodic box's hydrodynamic tail beyond the window added
    /// (`--tail-correction`, a model-based correction reported beside the plain value; only
    /// where L and η are known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub green_kubo_corrected: Option<MethodEstimate>,
    /// The MSD fit with the same tail model (`--tail-correction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub msd_corrected: Option<MethodEstimate>,
}

impl Diffusion {
    pub fn get(&self, m: Method) -> Option<&MethodEstimate> {
        match m {
            Method::GreenKubo => Some(&self.green_kubo),
            Method::Msd => Some(&self.msd),
            Method::Drag => self.drag.as_ref(),
        }
    }
}

/// The physical parameters of a group (`params`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupParams {
    pub gamma: f64,
    /// `null` when the input did not state it (a table without `--set box.length`) or the box
    /// is not a cube.
    #[serde(deserialize_with = "nan_if_null")]
    pub box_length: f64,
    /// [L_x, L_y, L_z] (σ) of a box that is not a cube; absent for a cube.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_lengths: Option<[f64; 3]>,
    pub radius: f64,
    #[serde(rename = "kT")]
    pub kt: f64,
    pub mass: f64,
    pub inertia: f64,
    /// Solvent number density ρ (σ⁻³; with bead mass 1 also the mass density).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub density: f64,
    pub coupling: String,
    pub external_force: [f64; 3],
    /// Spacing of the frames (τ).
    pub frame_dt: f64,
}

impl GroupParams {
    /// |F| (ε/σ).
    pub fn force(&self) -> f64 {
        self.external_force
            .iter()
            .map(|f| f * f)
            .sum::<f64>()
            .sqrt()
    }
}

/// `hasimoto`: theory for the group's box with the analysis' η (σ²/τ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hasimoto {
    /// Eq. 22, no slip.
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    pub eta: f64,
    pub eta_source: String,
    /// Eq. 22 with its (R/L)⁶ term.
    #[serde(deserialize_with = "nan_if_null")]
    pub next_term: f64,
    /// Eq. 22 ÷ (1 − φ)², marble's frame.
    #[serde(deserialize_with = "nan_if_null")]
    pub relative_frame: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub volume_fraction: f64,
    /// Perfect slip (b = ∞), Eq. 22's frame.
    #[serde(deserialize_with = "nan_if_null")]
    pub full_slip: f64,
}

/// One entry of `comparison_with_hasimoto`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub method: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub deviation_sigma: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub deviation_sigma_relative_frame: f64,
}

/// The effective slip length b (σ): a number, or `"infinite"` at or above the perfect-slip D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlipLength {
    Finite(f64),
    Infinite,
}

impl SlipLength {
    /// From [`crate::theory::slip_length_from_diffusion`]: anything not finite is infinite.
    pub fn from_value(b: f64) -> SlipLength {
        if b.is_finite() {
            SlipLength::Finite(b)
        } else {
            SlipLength::Infinite
        }
    }

    pub fn finite(self) -> Option<f64> {
        match self {
            SlipLength::Finite(b) => Some(b),
            SlipLength::Infinite => None,
        }
    }
}

impl Serialize for SlipLength {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            SlipLength::Finite(b) => s.serialize_f64(*b),
            SlipLength::Infinite => s.serialize_str("infinite"),
        }
    }
}

impl<'de> Deserialize<'de> for SlipLength {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(b) => Ok(SlipLength::Finite(b)),
            Raw::Text(t) if t == "infinite" => Ok(SlipLength::Infinite),
            Raw::Text(t) => Err(serde::de::Error::custom(format!(
                "slip_length `{t}`: must be a number or \"infinite\""
            ))),
        }
    }
}

/// A no-slip hydrodynamic radius (σ) per method; None where the D is outside the range the
/// inversion covers (or there is no drag).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RadiusByMethod {
    pub green_kubo: Option<f64>,
    pub msd: Option<f64>,
    pub drag: Option<f64>,
}

impl RadiusByMethod {
    pub fn get(&self, m: Method) -> Option<f64> {
        match m {
            Method::GreenKubo => self.green_kubo,
            Method::Msd => self.msd,
            Method::Drag => self.drag,
        }
    }
}

/// The MSD fit window actually used (τ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MsdFitWindow {
    #[serde(deserialize_with = "nan_if_null")]
    pub t_min: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub t_max: f64,
}

/// One window of a window scan: the plain estimate over [t_start, t_end] (τ; GK [t, 2t], MSD
/// [t, 4t]) with its error (σ²/τ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowPoint {
    pub t_start: f64,
    pub t_end: f64,
    pub value: Option<f64>,
    pub stderr: Option<f64>,
}

/// One window of `vacf_tails`: the measured VACF, normalised by its own value at t = 0, over the
/// mode-coupling tail, as the ratio of their sums over the frames' lags t_start ≤ t < t_end (1
/// where the tail is as theory has it, 0 where the VACF has decayed). The mean of the
/// trajectories' ratios (one per colloid; in a run of several colloids they are not
/// independent) and its standard error (None for one trajectory).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TailWindow {
    pub t_start: f64,
    pub t_end: f64,
    /// C_v over `theory::translational_tail` (Alder–Wainwright t^(−3/2), with the group's
    /// Green–Kubo D and η).
    pub translational: Option<MethodEstimate>,
    /// C_ω over `theory::rotational_tail` (t^(−5/2), no slip); None without an angular
    /// velocity.
    pub rotational: Option<MethodEstimate>,
}

/// `window_scan`: the plain Green–Kubo plateau and MSD slope against the window, and the first
/// window from which no later window rises more than 2 standard errors above it (τ; None
/// when none is).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowScan {
    pub green_kubo: Vec<WindowPoint>,
    pub msd: Vec<WindowPoint>,
    pub green_kubo_flat_from: Option<f64>,
    pub msd_flat_from: Option<f64>,
    /// The largest fall of a later window below the chosen one, in standard errors of the
    /// paired differences (the smallest z; negative when a later window lies below), for the
    /// windows chosen by `auto`: the one-sided flatness test does not judge it, and beyond
    /// −3 the analysis warns. None where no window was chosen (or in results written before).
    #[serde(default)]
    pub green_kubo_fall_z: Option<f64>,
    #[serde(default)]
    pub msd_fall_z: Option<f64>,
}

/// Everything measured and compared for one group of independent runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupResult {
    pub inputs: Vec<String>,
    pub params: GroupParams,
    pub diffusion: Diffusion,
    /// Hydrodynamic theory for the group's box; absent (`null`) when the box size or the
    /// viscosity is not known (see `theory_omitted`), as are the comparisons, the slip length
    /// and the radii derived from it.
    pub hasimoto: Option<Hasimoto>,
    pub comparison_with_hasimoto: Vec<Comparison>,
    /// From the drag D when there is one, else from Green–Kubo.
    pub slip_length: Option<SlipLength>,
    /// The slip lengths of that D minus and plus its standard error (b is not linear in D and
    /// is infinite from the perfect-slip D on, so an interval, not a ± error).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_length_range: Option<[SlipLength; 2]>,
    pub hydrodynamic_radius: Option<RadiusByMethod>,
    pub hydrodynamic_radius_relative_frame: Option<RadiusByMethod>,
    /// Why there is no theory comparison (None when there is one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theory_omitted: Option<String>,
    #[serde(deserialize_with = "nan_if_null")]
    pub rotational_diffusion_no_slip: f64,
    /// Rotational diffusion measured (None without an angular velocity in the inputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffusion_rotational: Option<DiffusionRotational>,
    /// The slip length of the rotational D_r, beside the translational `slip_length`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_length_rotational: Option<RotationalSlipLength>,
    /// The MSD fit window actually used (τ).
    pub msd_fit: MsdFitWindow,
    /// The Green–Kubo plateau window actually used (τ).
    pub green_kubo_window: [f64; 2],
    /// The periodic box's tail beyond the window that `green_kubo_corrected` adds, averaged
    /// over the GK window (σ²/τ; 0 without the tail correction).
    #[serde(deserialize_with = "nan_if_null")]
    pub green_kubo_tail_added: f64,
    /// The estimators against their window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_scan: Option<WindowScan>,
    /// The VACFs' long-time tails against mode-coupling theory in windows of t that double,
    /// 2.5–5, 5–10, … τ, up to half the run and 80 τ (empty where the analysis has no η to form the
    /// theory with, and in an analysis made before marble measured them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vacf_tails: Vec<TailWindow>,
    /// Runs of several driven colloids: kT⟨V·F̂⟩/|F| of the centre of mass of all the run's
    /// colloids (V = ΣM_k v_k/ΣM_k relative to the solvent, F the mean force per colloid),
    /// the collective drift (in a suspension, the hindered settling velocity as a D), σ²/τ;
    /// the runs' values combined as the drag's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collective_drag: Option<MethodEstimate>,
    /// The same from the fluctuations of the centre of mass, measured in the same runs: N times
    /// its Green–Kubo integral (N colloids of one mass; along F̂ in driven runs, over the three
    /// axes otherwise), σ²/τ. Linear response makes it equal to `collective_drag`; without a
    /// drive it is the collective drift a drive would give.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collective_green_kubo: Option<MethodEstimate>,
    /// N times the slope of the centre of mass's MSD (per component, over 2), as
    /// `collective_green_kubo`, σ²/τ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collective_msd: Option<MethodEstimate>,
    /// What the analysis changed or could not do for this group, one line each (a window
    /// shortened to fit the run, an error that cannot be estimated, a correction not applied).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl GroupResult {
    /// The theory values, NaN where there is no theory (a check formed from them then fails).
    pub fn theory(&self) -> Hasimoto {
        self.hasimoto.clone().unwrap_or(Hasimoto {
            value: f64::NAN,
            eta: f64::NAN,
            eta_source: "none".into(),
            next_term: f64::NAN,
            relative_frame: f64::NAN,
            volume_fraction: f64::NAN,
            full_slip: f64::NAN,
        })
    }

    /// The radii in marble's frame, None everywhere without theory.
    pub fn radii_relative_frame(&self) -> RadiusByMethod {
        self.hydrodynamic_radius_relative_frame
            .clone()
            .unwrap_or(RadiusByMethod {
                green_kubo: None,
                msd: None,
                drag: None,
            })
    }

    /// The finite slip length (σ), None when infinite or without theory.
    pub fn finite_slip_length(&self) -> Option<f64> {
        self.slip_length.and_then(SlipLength::finite)
    }
}

/// `diffusion_rotational` of a group (1/τ; see [`crate::rotation`]): D_r by Green–Kubo of ω,
/// by the body-axis orientation correlation and by the rotation vector's MSD, with the windows
/// used and the theory. A method without a value (the fit undefined, e.g. a correlation that
/// decays too fast) is `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiffusionRotational {
    pub green_kubo: MethodEstimate,
    pub orientation: Option<MethodEstimate>,
    pub rotation_vector_msd: Option<MethodEstimate>,
    /// The plateau window [t_c, 2 t_c] of the Green–Kubo running integral (τ).
    pub green_kubo_window: [f64; 2],
    /// The lags [t_lo, t_hi] of the fit of ln C(t) (τ; of the group's first run).
    pub orientation_window: Option<[f64; 2]>,
    /// The MSD fit window (τ).
    pub rotation_vector_msd_window: [f64; 2],
    /// `quaternion`, or `angular velocity integrated over the frames` for inputs without one.
    pub orientation_from: String,
    /// Runs with an angular velocity.
    pub runs: usize,
    pub theory: RotationalTheory,
}

impl DiffusionRotational {
    /// The estimate of a method by its key (`green_kubo`, `orientation`, `rotation_vector_msd`).
    pub fn get(&self, key: &str) -> Option<&MethodEstimate> {
        match key {
            "green_kubo" => Some(&self.green_kubo),
            "orientation" => self.orientation.as_ref(),
            "rotation_vector_msd" => self.rotation_vector_msd.as_ref(),
            _ => None,
        }
    }
}

/// `diffusion_rotational.theory` (1/τ), with the analysis' η: Stokes' kT/(8πηR³) for no slip,
/// in the box (less kT/(6ηL³), [`crate::theory::rotational_diffusion`]) and unbounded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RotationalTheory {
    /// `null` (NaN) without a known box and viscosity, as for every theory value.
    #[serde(deserialize_with = "nan_if_null")]
    pub no_slip: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub no_slip_unbounded: f64,
    /// kT/(6ηL³), the periodic cube's reduction of D_r.
    #[serde(deserialize_with = "nan_if_null")]
    pub box_correction: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub eta: f64,
}

/// `slip_length_rotational` (σ): the Navier slip length b for which
/// kT(1 + 3b/R)/(8πηR³) − kT/(6ηL³) is the measured D_r, from the more precise of the
/// Green–Kubo and orientation estimates (`from`), with its error; and from each of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RotationalSlipLength {
    pub value: f64,
    pub stderr: Option<f64>,
    pub from: String,
    pub green_kubo: Option<f64>,
    pub orientation: Option<f64>,
}

/// The options an analysis ran with (`settings`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalysisSettings {
    pub eta: f64,
    pub eta_source: String,
    pub msd_t_min: f64,
    pub gk_cutoff: f64,
    pub drag_transient: f64,
    pub blocks: usize,
    pub tail_correction: bool,
    /// Windows chosen per group where the scan is flat (`--gk-cutoff auto`, `--msd-t-min
    /// auto`); the windows used are the groups' `green_kubo_window` and `msd_fit`.
    #[serde(default)]
    pub gk_cutoff_auto: bool,
    #[serde(default)]
    pub msd_t_min_auto: bool,
    /// Windows of the rotational estimators (τ).
    #[serde(default = "default_rotation_window")]
    pub rotation_gk_cutoff: f64,
    #[serde(default = "default_rotation_window")]
    pub rotation_t_min: f64,
}

fn default_rotation_window() -> f64 {
    crate::rotation::Options::default().t_min
}

/// The content of `analysis.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalysisResult {
    pub groups: Vec<GroupResult>,
    pub settings: AnalysisSettings,
}

impl AnalysisResult {
    /// The group at friction γ in the box of side L, if analysed.
    pub fn group(&self, gamma: f64, box_length: f64) -> Option<&GroupResult> {
        self.groups
            .iter()
            .find(|g| g.params.gamma == gamma && g.params.box_length == box_length)
    }

    /// The groups of several analyses made with the same settings as one result: the points of
    /// a study analysed one by one (`marble reproduce --profile paper`), in the order given.
    /// η's source may differ (the same viscosity.json read from another directory); the
    /// result keeps the first's.
    ///
    /// # Errors
    /// No parts, parts made with other settings than the first, or one group (γ, L, F) in
    /// two parts.
    pub fn merge(parts: &[AnalysisResult]) -> Result<AnalysisResult, String> {
        let first = parts.first().ok_or("no analysis to merge")?;
        let mut groups: Vec<GroupResult> = Vec::new();
        for (k, p) in parts.iter().enumerate() {
            let same = AnalysisSettings {
                eta_source: first.settings.eta_source.clone(),
                ..p.settings.clone()
            };
            if same != first.settings {
                return Err(format!(
                    "analysis {} of {} was made with other settings than the first ({:?} against {:?})",
                    k + 1,
                    parts.len(),
                    p.settings,
                    first.settings
                ));
            }
            for g in &p.groups {
                let same = |h: &GroupResult| {
                    (h.params.gamma, h.params.box_length, h.params.external_force)
                        == (g.params.gamma, g.params.box_length, g.params.external_force)
                };
                if groups.iter().any(same) {
                    return Err(format!(
                        "the group γ = {}, L = {}, F = {:?} is in two of the analyses merged",
                        g.params.gamma, g.params.box_length, g.params.external_force
                    ));
                }
                groups.push(g.clone());
            }
        }
        Ok(AnalysisResult {
            groups,
            settings: first.settings.clone(),
        })
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("an analysis result serialises") + "\n"
    }

    /// Writes `analysis.json` (or any path).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        std::fs::write(path, self.to_json()).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Reads an `analysis.json`.
    ///
    /// # Errors
    /// The file cannot be read or is not an analysis result.
    pub fn read(path: &Path) -> Result<AnalysisResult, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a marble analysis result: {e}", path.display()))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn est(value: f64, stderr: f64) -> MethodEstimate {
        MethodEstimate {
            value,
            stderr: Some(stderr),
            error_from: "runs".into(),
        }
    }

    /// A group with the given D's (σ²/τ) and Hasimoto values, the rest plausible.
    pub(crate) fn group(
        gamma: f64,
        box_length: f64,
        gk: (f64, f64),
        msd: (f64, f64),
        drag: Option<(f64, f64)>,
    ) -> GroupResult {
        let kt = 1.0;
        let eta = 1.2;
        let r = 3.0;
        GroupResult {
            inputs: vec![format!("run-{gamma}-{box_length}")],
            params: GroupParams {
                gamma,
                box_length,
                box_lengths: None,
                radius: r,
                kt,
                mass: 339.292,
                inertia: 1221.45,
                density: 3.0,
                coupling: marble_core::scene::Coupling::TunableSlip.name().into(),
                external_force: [3.0, 0.0, 0.0],
                frame_dt: 0.1,
            },
            diffusion: Diffusion {
                green_kubo: est(gk.0, gk.1),
                msd: est(msd.0, msd.1),
                drag: drag.map(|d| est(d.0, d.1)),
                green_kubo_corrected: None,
                msd_corrected: None,
            },
            hasimoto: Some(Hasimoto {
                value: crate::theory::hasimoto(kt, eta, r, box_length),
                eta,
                eta_source: "test".into(),
                next_term: crate::theory::hasimoto_with_next_term(kt, eta, r, box_length),
                relative_frame: crate::theory::hasimoto_relative(kt, eta, r, box_length),
                volume_fraction: crate::theory::volume_fraction(r, box_length),
                full_slip: crate::theory::diffusion_with_slip(
                    kt,
                    eta,
                    r,
                    box_length,
                    f64::INFINITY,
                ),
            }),
            comparison_with_hasimoto: Vec::new(),
            slip_length: Some(SlipLength::Finite(0.25)),
            hydrodynamic_radius: Some(RadiusByMethod {
                green_kubo: Some(3.1),
                msd: None,
                drag: Some(3.2),
            }),
            hydrodynamic_radius_relative_frame: Some(RadiusByMethod {
                green_kubo: Some(3.3),
                msd: Some(3.4),
                drag: None,
            }),
            theory_omitted: None,
            rotational_diffusion_no_slip: 0.001,
            diffusion_rotational: None,
            slip_length_rotational: None,
            slip_length_range: None,
            msd_fit: MsdFitWindow {
                t_min: 25.0,
                t_max: 100.0,
            },
            green_kubo_window: [25.0, 50.0],
            green_kubo_tail_added: 0.0004,
            window_scan: None,
            vacf_tails: Vec::new(),
            collective_drag: None,
            collective_green_kubo: None,
            collective_msd: None,
            warnings: Vec::new(),
        }
    }

    /// Points analysed one by one merge into one result in their order; parts made with other
    /// settings, or one group in two parts, are refused, naming the difference.
    #[test]
    fn analyses_of_separate_points_merge_into_one_result() {
        let part = |gamma: f64, l: f64| AnalysisResult {
            groups: vec![group(
                gamma,
                l,
                (0.02, 0.001),
                (0.021, 0.001),
                Some((0.019, 0.001)),
            )],
            settings: settings(),
        };
        let (a, b, c) = (part(0.0, 20.0), part(5.0, 20.0), part(5.0, 11.0));
        let m = AnalysisResult::merge(&[a.clone(), b.clone(), c.clone()]).unwrap();
        assert_eq!(m.settings, settings());
        let keys: Vec<(f64, f64)> = m
            .groups
            .iter()
            .map(|g| (g.params.gamma, g.params.box_length))
            .collect();
        assert_eq!(keys, [(0.0, 20.0), (5.0, 20.0), (5.0, 11.0)]);
        assert_eq!(m.group(5.0, 11.0), Some(&c.groups[0]));
        let e = AnalysisResult::merge(&[a.clone(), b.clone(), a.clone()]).unwrap_err();
        assert!(e.contains("γ = 0, L = 20") && e.contains("two"), "{e}");
        // The same η read from another path merges.
        let mut moved = b.clone();
        moved.settings.eta_source = "elsewhere/viscosity.json".into();
        let m = AnalysisResult::merge(&[a.clone(), moved]).unwrap();
        assert_eq!(m.settings, a.settings);
        let mut other = b.clone();
        other.settings.gk_cutoff = 10.0;
        let e = AnalysisResult::merge(&[a, other]).unwrap_err();
        assert!(
            e.contains("analysis 2 of 2") && e.contains("other settings"),
            "{e}"
        );
        assert!(AnalysisResult::merge(&[]).is_err());
    }

    pub(crate) fn settings() -> AnalysisSettings {
        AnalysisSettings {
            eta: 1.2,
            eta_source: "test".into(),
            msd_t_min: 25.0,
            gk_cutoff: 25.0,
            drag_transient: 25.0,
            blocks: 5,
            tail_correction: true,
            gk_cutoff_auto: false,
            msd_t_min_auto: false,
            rotation_gk_cutoff: 25.0,
            rotation_t_min: 25.0,
        }
    }

    /// A rotational result with short decimals (serde_json parses long ones to an ulp).
    pub(crate) fn rotational(orientation: Option<(f64, f64)>) -> DiffusionRotational {
        DiffusionRotational {
            green_kubo: est(0.00121, 0.00004),
            orientation: orientation.map(|o| est(o.0, o.1)),
            rotation_vector_msd: Some(est(0.00119, 0.00005)),
            green_kubo_window: [25.0, 50.0],
            orientation_window: orientation.map(|_| [25.0, 100.0]),
            rotation_vector_msd_window: [25.0, 100.0],
            orientation_from: "quaternion".into(),
            runs: 3,
            theory: RotationalTheory {
                no_slip: 0.0010963,
                no_slip_unbounded: 0.0011981,
                box_correction: 0.0001018,
                eta: 1.23,
            },
        }
    }

    /// The rotational keys of `analysis.json` as documented (`diffusion_rotational.green_kubo.
    /// {value,stderr}`, `diffusion_rotational.orientation.{value,stderr}`, the theory values
    /// and `slip_length_rotational` beside `slip_length`) exist with numbers, a missing
    /// orientation estimate is `null` (never NaN), a group without an angular velocity has no
    /// rotational keys, and the whole result reads back equal through serde.
    #[test]
    fn rotational_diffusion_keys_exist_and_round_trip() {
        let mut with = group(20.0, 11.0, (0.005, 0.0002), (0.0051, 0.0003), None);
        with.diffusion_rotational = Some(rotational(Some((0.00118, 0.00003))));
        with.slip_length_rotational = Some(RotationalSlipLength {
            value: 0.08,
            stderr: Some(0.02),
            from: "orientation".into(),
            green_kubo: Some(0.11),
            orientation: Some(0.08),
        });
        let mut no_fit = group(20.0, 14.0, (0.006, 0.0002), (0.0061, 0.0003), None);
        no_fit.diffusion_rotational = Some(rotational(None));
        let without = group(5.0, 20.0, (0.008, 0.0002), (0.0081, 0.0003), None);
        let a = AnalysisResult {
            groups: vec![with, no_fit, without],
            settings: settings(),
        };
        let text = a.to_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let g = &v["groups"][0];
        let rot = &g["diffusion_rotational"];
        for m in ["green_kubo", "orientation", "rotation_vector_msd"] {
            assert!(rot[m]["value"].is_number(), "{m}.value");
            assert!(rot[m]["stderr"].is_number(), "{m}.stderr");
        }
        for k in ["no_slip", "no_slip_unbounded", "box_correction", "eta"] {
            assert!(rot["theory"][k].is_number(), "theory.{k}");
        }
        assert!(rot["green_kubo_window"].is_array() && rot["orientation_window"].is_array());
        assert!(g["slip_length"].is_number());
        assert!(g["slip_length_rotational"]["value"].is_number());
        assert!(g["slip_length_rotational"]["stderr"].is_number());
        assert!(g["rotational_diffusion_no_slip"].is_number());
        let missing = &v["groups"][1]["diffusion_rotational"];
        assert!(missing["orientation"].is_null() && missing["orientation_window"].is_null());
        assert!(missing["green_kubo"]["value"].is_number());
        assert!(v["groups"][2].get("diffusion_rotational").is_none());
        assert!(v["groups"][2].get("slip_length_rotational").is_none());
        assert!(!text.contains("NaN"));
        assert_eq!(v["settings"]["rotation_t_min"], 25.0);
        let back: AnalysisResult = serde_json::from_str(&text).unwrap();
        assert_eq!(back, a);
        let r = back.groups[0].diffusion_rotational.as_ref().unwrap();
        assert_eq!(r.get("orientation").unwrap().value, 0.00118);
        assert!(r.get("drag").is_none());
    }

    #[test]
    fn analysis_json_round_trips_with_its_documented_keys() {
        // Short decimals: serde_json parses long ones only to within an ulp.
        let short = |mut g: GroupResult| {
            g.hasimoto = Some(Hasimoto {
                value: 0.00639,
                eta: 1.2,
                eta_source: "test".into(),
                next_term: 0.00638,
                relative_frame: 0.00695,
                volume_fraction: 0.0412,
                full_slip: 0.01315,
            });
            g
        };
        let mut g2 = short(group(0.0, 14.0, (0.013, 0.002), (0.012, 0.002), None));
        g2.slip_length = Some(SlipLength::Infinite);
        // A table that stated no box: no theory, and the reason.
        let mut g3 = short(group(1.0, f64::NAN, (0.013, 0.002), (0.012, 0.002), None));
        g3.hasimoto = None;
        g3.slip_length = None;
        g3.hydrodynamic_radius = None;
        g3.hydrodynamic_radius_relative_frame = None;
        g3.rotational_diffusion_no_slip = 0.5;
        g3.theory_omitted = Some("no box size".into());
        g3.warnings = vec!["a warning".into()];
        g3.diffusion.green_kubo_corrected = Some(est(0.014, 0.002));
        let a = AnalysisResult {
            groups: vec![
                short(group(
                    5.0,
                    14.0,
                    (0.0054, 0.001),
                    (0.0053, 0.0015),
                    Some((0.0055, 0.0007)),
                )),
                g2,
                g3,
            ],
            settings: settings(),
        };
        let text = a.to_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let g = &v["groups"][0];
        for k in [
            "gamma",
            "box_length",
            "radius",
            "kT",
            "mass",
            "inertia",
            "frame_dt",
        ] {
            assert!(g["params"][k].is_number(), "params.{k}");
        }
        for m in ["green_kubo", "msd", "drag"] {
            assert!(g["diffusion"][m]["value"].is_number(), "{m}");
            assert!(g["diffusion"][m]["stderr"].is_number(), "{m}");
            assert_eq!(g["diffusion"][m]["error_from"], "runs");
        }
        assert!(v["groups"][1]["diffusion"].get("drag").is_none());
        assert_eq!(g["slip_length"], 0.25);
        assert_eq!(v["groups"][1]["slip_length"], "infinite");
        assert!(g["hydrodynamic_radius"]["msd"].is_null());
        assert!(g["hasimoto"]["eta"].is_number());
        assert!(g.get("theory_omitted").is_none() && g.get("warnings").is_none());
        assert!(g["diffusion"].get("green_kubo_corrected").is_none());
        let g3 = &v["groups"][2];
        assert!(g3["params"]["box_length"].is_null() && g3["hasimoto"].is_null());
        assert!(g3["slip_length"].is_null());
        assert_eq!(g3["theory_omitted"], "no box size");
        assert_eq!(g3["diffusion"]["green_kubo_corrected"]["value"], 0.014);
        assert_eq!(v["settings"]["blocks"], 5);
        let back: AnalysisResult = serde_json::from_str(&text).unwrap();
        assert!(back.groups[2].params.box_length.is_nan());
        let mut a2 = a.clone();
        a2.groups[2].params.box_length = 0.0;
        let mut back2 = back.clone();
        back2.groups[2].params.box_length = 0.0;
        assert_eq!(back2, a2);
    }

    #[test]
    fn non_finite_numbers_are_written_as_null_and_read_as_nan() {
        let mut g = group(5.0, 14.0, (f64::NAN, 0.001), (0.005, 0.001), None);
        g.diffusion.msd.stderr = None;
        let a = AnalysisResult {
            groups: vec![g],
            settings: settings(),
        };
        let back: AnalysisResult = serde_json::from_str(&a.to_json()).unwrap();
        assert!(back.groups[0].diffusion.green_kubo.value.is_nan());
        assert_eq!(back.groups[0].diffusion.msd.stderr, None);
    }

    #[test]
    fn a_slip_length_that_is_neither_a_number_nor_infinite_is_refused() {
        let e = serde_json::from_str::<SlipLength>("\"large\"").unwrap_err();
        assert!(e.to_string().contains("slip_length `large`"), "{e}");
        assert_eq!(
            serde_json::from_str::<SlipLength>("-0.5").unwrap(),
            SlipLength::Finite(-0.5)
        );
    }
}
