//! The Markdown reports: `REPORT.md` of `marble reproduce` and `VALIDATION.md` of
//! `marble validate`. Every number comes from the analysis, the plan or the scene.

use crate::acceptance::{Acceptance, Further, TimeStepPoint, TIME_STEP_QUANTITIES};
use crate::result::{AnalysisResult, GroupResult, Method, MethodEstimate, SlipLength};
use crate::study::{reproduce_plan, Point, PointRecord, Profile, ReproducePlan, ValidatePlan};
use crate::theory;
use marble_core::scene::Scene;
use std::f64::consts::PI;

/// `x` with `digits` significant digits in plain decimal notation (-0.254, 1.97, 12.3, 1235).
pub fn significant(x: f64, digits: usize) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i64;
    let decimals = (digits as i64 - 1 - magnitude).max(0) as usize;
    let s = format!("{x:.decimals$}");
    // Rounding can add a digit (9.996 → 10.00): one decimal fewer then.
    let rounded: f64 = s.parse().unwrap_or(x);
    if decimals > 0 && rounded.abs() >= 10f64.powi(magnitude as i32 + 1) {
        let d = decimals - 1;
        return format!("{x:.d$}");
    }
    s
}

/// `value ± error` with the error to 2 significant digits and the value to the same decimal
/// place (0.012346 ± 0.00067 → "0.01235 ± 0.00067"; 1234.4 ± 56 → "1234 ± 56"); the value to
/// 4 significant digits with "(no error)" when the error is missing or not finite.
pub fn with_error(value: f64, error: Option<f64>) -> String {
    if !value.is_finite() {
        return "–".into();
    }
    match error.filter(|e| e.is_finite() && *e > 0.0) {
        Some(e) => {
            let decimals = (1 - e.log10().floor() as i64).max(0) as usize;
            // The error's first digit may round up (0.0996 → 0.10): one decimal fewer then.
            let shown: f64 = format!("{e:.decimals$}").parse().unwrap_or(e);
            let decimals = if decimals > 0 && shown >= 10f64.powi(1 - decimals as i32) * 10.0 {
                decimals - 1
            } else {
                decimals
            };
            format!("{value:.decimals$} ± {e:.decimals$}")
        }
        None => format!("{} (no error)", significant(value, 4)),
    }
}

/// A slip length b to 2 significant digits in σ ("∞" for perfect slip), with the interval of the
/// D one standard error either side ("0.34 σ, -0.12 to 1.2 σ within 1σ of D"); "–" without one.
pub fn slip_text(b: Option<SlipLength>, range: Option<[SlipLength; 2]>) -> String {
    let head = match b {
        Some(SlipLength::Finite(b)) => format!("{} σ", significant(b, 2)),
        Some(SlipLength::Infinite) => "∞ (perfect slip)".into(),
        None => return "–".into(),
    };
    match range {
        Some([lo, hi]) => format!(
            "{head}, {} to {} σ within 1σ of D",
            slip_number(lo),
            slip_number(hi)
        ),
        None => head,
    }
}

/// A slip length to 2 significant digits, or ∞.
fn slip_number(b: SlipLength) -> String {
    match b {
        SlipLength::Finite(b) => significant(b, 2),
        SlipLength::Infinite => "∞".into(),
    }
}

/// A slip length for a table cell (σ in its header): "0.34 (-0.12 to 1.2)", "∞", "–".
fn slip_cell(b: Option<SlipLength>, range: Option<[SlipLength; 2]>) -> String {
    match (b, range) {
        (None, _) => "–".into(),
        (Some(b), None) => slip_number(b),
        (Some(b), Some([lo, hi])) => format!(
            "{} ({} to {})",
            slip_number(b),
            slip_number(lo),
            slip_number(hi)
        ),
    }
}

/// A ratio as a whole number when it is one (3), else to 2 significant digits.
fn ratio(x: f64) -> String {
    if (x - x.round()).abs() < 1e-9 * x.abs().max(1.0) {
        format!("{}", x.round())
    } else {
        significant(x, 2)
    }
}

/// `v ± s` of an estimate with 5 decimals, `v` without an error, `–` without a value.
fn estimate(e: Option<&MethodEstimate>) -> String {
    let Some(e) = e.filter(|e| e.value.is_finite()) else {
        return "–".into();
    };
    with_error(e.value, e.stderr.filter(|s| s.is_finite()))
}

/// (D − t)/σ of the group's drag.
fn drag_against(g: &GroupResult, t: f64) -> Option<f64> {
    let (v, s) = g.diffusion.drag.as_ref()?.with_error()?;
    (v.is_finite() && s > 0.0).then_some((v - t) / s)
}

fn verdict(x: f64) -> &'static str {
    if x.abs() <= 2.0 {
        "agrees within 2σ with"
    } else {
        "does not agree with"
    }
}

/// The viscosity's relative error as the analysis' η source states it ("η ± e"), or that it
/// is not known.
fn eta_error_text(source: &str) -> String {
    // "measured by marble viscosity: 1.2684 ± 0.0141 (…)", "paper (Zhou & Schmid): 1.23 ± 0.01":
    // the last number before the first ± and the number right after it.
    let number = |w: &str| {
        w.trim_matches(|c: char| !(c.is_ascii_digit() || c == '.'))
            .parse::<f64>()
            .ok()
    };
    let parsed = source.split_once('±').and_then(|(left, right)| {
        let v = left.split_whitespace().last().and_then(number)?;
        let e = right.split_whitespace().next().and_then(number)?;
        (v > 0.0 && v.is_finite() && e > 0.0 && e.is_finite()).then_some((v, e))
    });
    match parsed {
        Some((v, e)) => format!("±{} %", significant(100.0 * e / v, 2)),
        None => "not stated".into(),
    }
}

/// Wall times of a `reproduce` invocation (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallTimes {
    /// This invocation.
    pub invocation: f64,
    /// The runs' own wall times, added up.
    pub runs: f64,
}

/// The points section of REPORT.md for a study run point by point (`marble reproduce
/// --profile <profile>`): each point's status, its runs' wall time and core-hours, and where
/// its own figures are.
pub fn points_markdown(profile: Profile, points: &[(&Point, Option<&PointRecord>)]) -> String {
    let done = points.iter().filter(|p| p.1.is_some()).count();
    let mut s = format!(
        "\n## Points\n\nThe study runs point by point. Each finished point is analysed on its own into `points/<point>/analysis/` (its velocity autocorrelation, Fig. 2, its MSD, Fig. 3, its window scan and its rotational diffusion, with their tables; each figure also as `NAME-column.svg`, sized for a journal column) and kept with its record `points/<point>/point.json` (its plan, the marble that analysed it (the last column; each run's summary.json lists the marbles that ran it), its runs' wall time, its colloid temperatures); the table above and the figures in `analysis/` merge the finished points. {done} of {} points are finished. A copy of this directory without its runs (`runs/`, `force-*/runs/`) continues the study on another machine: `marble reproduce --profile {} --out <the copy>` runs only the points still pending.\n\n| point | γ (m/τ) | L (σ) | F (ε/σ) | status | wall time of its runs (s) | core-hours | figures | analysed by |\n|---|---|---|---|---|---|---|---|---|\n",
        points.len(),
        profile.name()
    );
    let mut core_hours = 0.0;
    for (p, r) in points {
        let by = r.map_or("–".to_string(), |r| r.marble.clone());
        let (status, wall, ch, figures) = match r {
            Some(r) => {
                let ch = r.core_seconds / 3600.0;
                core_hours += ch;
                (
                    "finished",
                    format!("{:.0}", r.wall_seconds),
                    format!("{ch:.2}"),
                    format!(
                        "[vacf](points/{n}/analysis/vacf.svg), [msd](points/{n}/analysis/msd.svg), [windows](points/{n}/analysis/windows.svg)",
                        n = p.name
                    ),
                )
            }
            None => ("pending", "–".into(), "–".into(), "–".into()),
        };
        s.push_str(&format!(
            "| {} | {:?} | {:?} | {:?} | {status} | {wall} | {ch} | {figures} | {by} |\n",
            p.name, p.gamma, p.box_length, p.force
        ));
    }
    s.push_str(&format!(
        "\nCore-hours of the finished points' runs: {core_hours:.1} (each run's core-seconds over all its invocations, from its summary.json; points kept before marble recorded those count a continued run's last invocation only).\n"
    ));
    s
}

/// The text of `REPORT.md`: the plan, the table of D by method against theory per group,
/// sentences comparing them, and the scales the comparison rests on. `scene` is the study's
/// scene (its colloid and solvent).
pub fn reproduce_markdown(
    plan: &ReproducePlan,
    scene: &Scene,
    a: &AnalysisResult,
    further: &[(f64, AnalysisResult)],
    acceptance: Option<&Acceptance>,
    times: WallTimes,
) -> String {
    let s = &plan.study;
    let profile = plan.profile.name();
    let eta = a.settings.eta;
    let (radius, reach, lj_edge, mass, coupling) = match &scene.colloid {
        Some(c) => (
            c.radius,
            c.radius + c.coupling_cutoff,
            c.lj_offset + c.lj_sigma,
            c.mass,
            crate::input::Params::from_scene(scene, "")
                .map(|p| p.coupling.replace('-', " "))
                .unwrap_or_default(),
        ),
        None => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, String::new()),
    };
    let paper = reproduce_plan(Profile::Paper).study;
    // How much more run time per point the paper profile has than this one.
    let more =
        paper.production_time() * paper.seeds as f64 / (s.production_time() * s.seeds as f64);
    let mut r = format!(
        "# marble reproduce --profile {profile}\n\nZhou & Schmid's study of the marble colloid (R = {radius}, {coupling}) in their DPD solvent, rerun by marble.\n\n- Profile `{profile}`: main box L = {} σ, {} production steps of {} τ ({:.0} τ) per run with the {} integrator, {} seeds per point, constant force F = {} ε/σ on the colloid in every run (drag; GK and MSD from the fluctuations about the drift); η measured with the same integrator and dt.{}\n- Wall time of this invocation: {:.0} s; the runs' own wall times add up to {:.0} s ({}).\n- Viscosity (used for Hasimoto): {}.\n\n| γ | L | D Green–Kubo | D MSD | D drag | Hasimoto (no slip) | drag vs Hasimoto | Hasimoto ÷ (1 − φ)² | drag vs it | perfect slip ÷ (1 − φ)² | slip length b (σ; D ∓ its error) | no-slip R_h, marble's frame (GK / MSD / drag) (σ) | D_r Green–Kubo (τ⁻¹) | D_r no slip (τ⁻¹) | b from rotation (σ) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        s.box_length,
        s.steps,
        s.dt,
        s.production_time(),
        plan.integrator,
        s.seeds,
        s.force,
        if plan.profile == Profile::Smoke {
            format!(
                " The smoke profile runs the paper profile's pipeline in small boxes for {:.0} τ per run: it checks that a machine runs it, and its numbers are not measurements.",
                s.production_time()
            )
        } else if plan.profile == Profile::Quick {
            format!(
                " The quick profile uses a smaller box and {}× less run time per point than the paper profile (L = {} σ, {} seeds × {:.0} τ): error bars are about {}× larger.",
                ratio((more * 10.0).round() / 10.0),
                paper.box_length,
                paper.seeds,
                paper.production_time(),
                ratio(more.sqrt())
            )
        } else {
            " Zhou & Schmid ran velocity Verlet at dt = 0.01 τ; marble's Shardlow integrator at dt = 0.03 τ has the surface friction inside its sweep, and its D and colloid temperatures are flat in dt up to 0.04 τ (`marble validate`, docs/validation.md).".to_string()
        },
        times.invocation,
        times.runs,
        if plan.by_point {
            "of the points kept so far, whenever they ran; runs share the cores in parallel jobs, and the viscosity step is not counted"
        } else {
            "runs share the cores in parallel jobs; an invocation that finds its runs finished only re-analyses them, and the viscosity step is not counted"
        },
        a.settings.eta_source
    );
    let mut sentences = Vec::new();
    for g in &a.groups {
        let (p, d, h) = (&g.params, &g.diffusion, &g.theory());
        let (hv, hr) = (h.value, h.relative_frame);
        // Perfect slip in marble's frame (the frame conversion holds for any surface).
        let slip_rel = h.full_slip * hr / hv;
        let (dev, dev_rel) = (drag_against(g, hv), drag_against(g, hr));
        let sig = |x: Option<f64>| x.map(|x| format!("{x:+.1} σ")).unwrap_or("–".into());
        r.push_str(&format!(
            "| {:?} | {:?} | {} | {} | {} | {hv:.5} | {} | {hr:.5} | {} | {:.5} | {} | {} | {} | {} | {} |\n",
            p.gamma,
            p.box_length,
            estimate(Some(&d.green_kubo)),
            estimate(Some(&d.msd)),
            estimate(d.drag.as_ref()),
            sig(dev),
            sig(dev_rel),
            slip_rel,
            slip_cell(g.slip_length, g.slip_length_range),
            Method::ALL
                .map(|m| g
                    .radii_relative_frame()
                    .get(m)
                    .map(|r| format!("{r:.2}"))
                    .unwrap_or("–".into()))
                .join(" / "),
            g.diffusion_rotational
                .as_ref()
                .map_or("–".into(), |r| estimate(Some(&r.green_kubo))),
            g.diffusion_rotational
                .as_ref()
                .map_or("–".into(), |r| significant(r.theory.no_slip, 3)),
            g.slip_length_rotational
                .as_ref()
                .map_or("–".into(), |b| with_error(b.value, b.stderr)),
        ));
        if let (Some(x), Some(x_rel)) = (dev, dev_rel) {
            // Judged in marble's frame, as the acceptance checks judge; Eq. 22 as printed
            // beside it. Between the two limits the surface slips.
            let slip = drag_against(g, slip_rel).unwrap_or(f64::NAN);
            let judged = if x_rel > 2.0 && slip < -2.0 {
                format!(
                    "lies above Hasimoto's no-slip value ({x_rel:+.1} σ: R_h < R, as a slipping surface gives) and below the perfect-slip value ({slip:+.1} σ), both in marble's frame, ÷ (1 − φ)² (Eq. 22 as printed: {x:+.1} σ)"
                )
            } else {
                format!(
                    "{} Hasimoto's no-slip value in marble's frame, ÷ (1 − φ)² ({x_rel:+.1} σ; Eq. 22 as printed: {x:+.1} σ) and {} the perfect-slip value in marble's frame ({slip:+.1} σ)",
                    verdict(x_rel),
                    verdict(slip)
                )
            };
            sentences.push(format!(
                "- γ = {:?}, L = {:?}: the drag D {judged}.",
                p.gamma, p.box_length
            ));
        }
        let pair = |a: &crate::result::MethodEstimate,
                    b: Option<&crate::result::MethodEstimate>| {
            let ((a1, s1), (a2, s2)) = (a.with_error()?, b?.with_error()?);
            [a1, s1, a2, s2]
                .iter()
                .all(|x| x.is_finite())
                .then(|| crate::acceptance::sigmas((a1, s1), (a2, s2)))
        };
        let agree = |z: f64| {
            if z.abs() <= 2.0 {
                "agree within 2σ"
            } else {
                "disagree"
            }
        };
        let gk_window = format!(
            "Green–Kubo over {}–{} τ",
            significant(g.green_kubo_window[0], 3),
            significant(g.green_kubo_window[1], 3)
        );
        if let Some(z) = pair(&d.green_kubo, Some(&d.msd)) {
            sentences.push(format!(
                "- γ = {:?}, L = {:?}: Green–Kubo and MSD {} (MSD − Green–Kubo: {:+.1} σ).",
                p.gamma,
                p.box_length,
                agree(z),
                0.0 - z
            ));
        }
        if let Some(z) = pair(&d.green_kubo, d.drag.as_ref()) {
            sentences.push(format!(
                "- γ = {:?}, L = {:?}: drag and Green–Kubo {} (drag − Green–Kubo: {:+.1} σ; {gk_window}).",
                p.gamma,
                p.box_length,
                agree(z),
                0.0 - z
            ));
        }
    }
    r.push_str("\n## Comparisons\n");
    r.push_str(&sentences.join("\n"));
    // Kinematic viscosity ν = η/ρ_m (bead mass 1).
    let nu = eta / scene.density;
    // The drift V = D|F|/kT and its Reynolds number ρV·2R/η (on the diameter), largest over
    // the groups.
    let (mut vmax, mut re) = (0.0f64, 0.0f64);
    for g in &a.groups {
        let Some(d) = g.diffusion.drag.as_ref().filter(|d| d.value.is_finite()) else {
            continue;
        };
        let p = &g.params;
        let v = d.value * p.force() / p.kt;
        vmax = vmax.max(v);
        re = re.max(p.density * v * 2.0 * p.radius / eta);
    }
    let frame = s
        .all_boxes()
        .iter()
        .map(|&l| {
            let phi = theory::volume_fraction(radius, l);
            format!(
                "+{} % at L = {l}",
                significant(100.0 * ((1.0 - phi).powi(-2) - 1.0), 2)
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    let (tc, tmin) = (a.settings.gk_cutoff, a.settings.msd_t_min);
    // The windows: the settings', or with `auto` each group's own.
    let auto_windows = a.settings.gk_cutoff_auto || a.settings.msd_t_min_auto;
    let windows = if auto_windows {
        let w = a
            .groups
            .iter()
            .map(|g| {
                format!(
                    "{}–{} and {}–{} τ at γ = {:?}, L = {:?}",
                    significant(g.green_kubo_window[0], 3),
                    significant(g.green_kubo_window[1], 3),
                    significant(g.msd_fit.t_min, 3),
                    significant(g.msd_fit.t_max, 3),
                    g.params.gamma,
                    g.params.box_length
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        format!("each group's windows as used, chosen where its window scan rises no further where `auto` is set: {w}")
    } else {
        format!("{tc}–{} τ and {tmin}–{} τ here", 2.0 * tc, 4.0 * tmin)
    };
    r.push_str(&format!(
        "\n\n## Reading the comparison\n- Hasimoto's formula is evaluated at R = {radius} σ. The LJ wall keeps beads at r ≳ {lj_edge} σ (its offset plus σ_LJ), but the surface friction acts on every bead with r − R < r_c, i.e. in the shell {radius} < r < {reach}: a no-slip marble can behave like a larger sphere. The column 'no-slip R_h' inverts Eq. 22 in marble's frame (below) for the no-slip radius R_h that each measured D implies; R_h > {radius} means more friction than a no-slip sphere of radius {radius}, not a slip surface. A sphere's R_h must not depend on L, which is the test of the frame conversion.\n- Frame of Eq. 22: Hasimoto's velocity is relative to the zero-volume-flux frame (the sphere's interior included) and his force is balanced by a mean pressure gradient that also acts on the sphere's volume; marble measures the drift relative to the solvent's mean velocity with −F/N_s on each bead. Converting gives D_rel = D_Hasimoto/(1 − φ)², φ = (4π/3)(R/L)³ (derivation in `marble_analysis::theory::hasimoto_relative`): {frame}. The column 'Hasimoto ÷ (1 − φ)²' is that value; in large boxes the two agree.\n- Time scales: the Green–Kubo window is [t_c, 2t_c] and the MSD fit [t_min, 4t_min] ({windows}); the viscous time R²/ν = {:.0} τ and the decay time of the box's slowest shear mode, L²/(4π²ν) = {:.0} τ (main box), set where the running integral levels off.\n- The largest drift speed V = F·D is {vmax:.3} σ/τ (the colloid's thermal speed √(kT/M) is {:.3} σ/τ) and the largest drift Reynolds number ρV·2R/η is {re:.2}.\n- The z-scores against theory (Hasimoto, perfect slip, the rotational no-slip value) use the measured D's error alone: η's error ({eta_err}) enters every theory value in proportion and is not added to them.\n- Slip lengths b invert D(b) = D_no-slip (1 + 3b/R)/(1 + 2b/R) with the periodic box's 1/L term in marble's frame; Eq. 22's (R/L)³ term depends on the boundary condition and is left out, which reads an exact no-slip D as b ≈ 4.19 R (R/L)³ ({slip_bias}): compare b across boxes with that in mind.\n- Green–Kubo against the drag: the plain Green–Kubo plateau misses what the VACF adds after its window{auto_bias}; `window_scan` in each analysis.json and windows.svg show how far the scan rises past the window.\n",
        radius * radius / nu,
        s.box_length * s.box_length / (4.0 * PI * PI * nu),
        (scene.kt / mass).sqrt(),
        eta_err = eta_error_text(&a.settings.eta_source),
        slip_bias = s
            .all_boxes()
            .iter()
            .map(|&l| format!(
                "{} σ at L = {l}",
                significant(4.18879 * radius * (radius / l).powi(3), 2)
            ))
            .collect::<Vec<_>>()
            .join(", "),
        auto_bias = if a.settings.gk_cutoff_auto {
            ", and the automatic window can stop while the scan still rises: in marble's own test of the rule (a synthetic process with 9 % of D in a slow tail, 8 runs of 2000 τ) the chosen D is low by 3.9 ± 1.6 % on average, so it can account for a few per cent of a Green–Kubo value below the drag, not for more"
        } else {
            ", which a fixed window that ends early leaves out"
        },
    ));
    // The hydrodynamic tail that GK and MSD add beyond their window, per box.
    let mut tails: Vec<(f64, f64)> = a
        .groups
        .iter()
        .filter(|g| g.green_kubo_tail_added.is_finite())
        .map(|g| (g.params.box_length, g.green_kubo_tail_added))
        .collect();
    tails.sort_by(|x, y| x.0.total_cmp(&y.0));
    tails.dedup_by(|x, y| x.0 == y.0);
    if tails.iter().any(|t| t.1 > 0.0) {
        r.push_str(&format!(
            "- Tail beyond the window: in a periodic box the slow shear modes keep the Green–Kubo integral rising past 2t_c (decay time L²/(4π²ν)). The tail model (`marble_analysis::theory::vacf_tail_integral`, with the measured η) adds {} σ²/τ averaged over the GK window; it is reported beside the plain values (`green_kubo_corrected`, `msd_corrected` in analysis.json), not in them.\n",
            tails
                .iter()
                .map(|(l, t)| format!("{t:.5} at L = {l}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    r.push_str(&paper_claims(a, s, nu));
    if !further.is_empty() {
        r.push_str("\n## Linear response\n");
        for (f, fa) in further {
            for fg in &fa.groups {
                let (fp, fd) = (&fg.params, fg.diffusion.drag.as_ref());
                let main = a
                    .groups
                    .iter()
                    .find(|g| g.params.gamma == fp.gamma && g.params.box_length == fp.box_length);
                let (Some(fd), Some(md)) = (fd, main.and_then(|g| g.diffusion.drag.as_ref()))
                else {
                    continue;
                };
                let z = match (fd.with_error(), md.with_error()) {
                    (Some(x), Some(y)) => format!("{:+.1} σ", crate::acceptance::sigmas(x, y)),
                    _ => "no error to compare".into(),
                };
                let v = md.value * s.force / fp.kt;
                r.push_str(&format!(
                    "- γ = {:?}, L = {:?}: drag D at F = {f} ε/σ {} against {} at the study's F = {} ε/σ ({z}); the study's drift there is V = {v:.3} σ/τ, Re = ρV·2R/η = {:.2}.\n",
                    fp.gamma,
                    fp.box_length,
                    estimate(Some(fd)),
                    estimate(Some(md)),
                    s.force,
                    fp.density * v * 2.0 * fp.radius / eta,
                ));
            }
        }
    }
    if let Some(acc) = acceptance {
        r.push_str(&format!(
            "\n## Acceptance\n\nThe checks of data/acceptance.toml (written {}), judged on this study at {} seeds per point with the estimators of its [analysis] table.\n\n{}\n\n{} of {} checks failed.\n",
            acc.criteria_written,
            s.seeds,
            acc.checks
                .iter()
                .map(|c| format!("- {}", c.line()))
                .collect::<Vec<_>>()
                .join("\n"),
            acc.failed(),
            acc.checks.len()
        ));
        if !acc.not_evaluated.is_empty() {
            r.push_str(&format!(
                "\nNot evaluated on this study:\n\n{}\n",
                acc.not_evaluated
                    .iter()
                    .map(|n| format!("- {n}"))
                    .collect::<Vec<_>>()
                    .join("\n")
            ));
        }
    }
    if plan.by_point {
        r.push_str("\n\n## Figures\n- In `analysis/`, across the finished points: `diffusion_vs_gamma` (Fig. 4), `diffusion_vs_box` (Fig. 5), each as `.svg`, `.png` and `.pdf`, with the merged `analysis.json`.\n- In each point's `points/<point>/analysis/` (below): `vacf` (Fig. 2), `msd` (Fig. 3), `windows` (both estimators against their window), `rotation` (rotational diffusion); tables `summary`, `vacf`, `msd`, `green_kubo`, `windows`, `rotation` (`.csv` and `.parquet`).\n");
    } else {
        r.push_str("\n\n## Figures (analysis/)\n- `vacf` (Fig. 2), `msd` (Fig. 3), `diffusion_vs_gamma` (Fig. 4), `diffusion_vs_box` (Fig. 5), `windows` (both estimators against their window), `rotation` (rotational diffusion), each as `.svg`, `.png` and `.pdf`; tables `summary`, `vacf`, `msd`, `green_kubo`, `windows`, `rotation` (`.csv` and `.parquet`).\n");
    }
    r
}

/// The text of `VALIDATION.md`: the plan, every check as a PASS/FAIL item, the count of failed
/// checks and the hydrodynamic radii.
pub fn validation_markdown(plan: &ValidatePlan, acc: &Acceptance, further: &Further) -> String {
    let (o, s) = (&plan.options, &plan.study);
    let items = |lines: Vec<String>| {
        lines
            .iter()
            .map(|l| format!("- {l}"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let not_evaluated = if acc.not_evaluated.is_empty() {
        String::new()
    } else {
        format!(
            "\n## Not evaluated here\n\n{}\n",
            items(acc.not_evaluated.clone())
        )
    };
    let forces = if o.forces.is_empty() {
        String::new()
    } else {
        format!(
            " (linear response also at F = {} ε/σ)",
            o.forces
                .iter()
                .map(|f| f.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let integrator = o.integrator.clone().unwrap_or_else(|| {
        marble_core::scene::Scene::builtin()
            .integrator
            .name()
            .to_string()
    });
    let time_steps = match &o.time_steps {
        Some(t) => format!(
            "time-step study at L = {} σ: γ = {:?}, dt = {:?} τ, {}, {} τ per run",
            t.box_length,
            t.gammas,
            t.dts,
            t.integrators.join(" and "),
            t.tau
        ),
        None => "no time-step study".into(),
    };
    format!(
        "# marble validate\n\nL = {} σ (γ = {}) and L = {:?} (γ = {}); {} seeds × {} τ per point; F = {} ε/σ{forces}; {integrator} at dt = {} τ; {time_steps}; η = {:.4} ({}). Criteria: data/acceptance.toml, written {}.\n\n{}\n\n{} of {} checks failed.\n\n## Hydrodynamic radius\n\n{}\n{not_evaluated}{}",
        o.box_length,
        s.gammas
            .iter()
            .map(|g| g.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        o.boxes,
        s.box_gamma,
        o.seeds,
        o.tau,
        o.force,
        s.dt,
        acc.eta,
        acc.eta_source,
        acc.criteria_written,
        items(acc.checks.iter().map(|c| c.line()).collect()),
        acc.failed(),
        acc.checks.len(),
        items(acc.hydrodynamic_radii.iter().map(|r| r.line()).collect()),
        time_step_table(&further.time_steps),
    )
}

/// The time-step study as a Markdown section: one row per (integrator, γ, dt) with every
/// quantity to its error's digits; empty without points.
pub fn time_step_table(points: &[TimeStepPoint]) -> String {
    if points.is_empty() {
        return String::new();
    }
    let mut rows: Vec<&TimeStepPoint> = points.iter().collect();
    rows.sort_by(|a, b| {
        a.integrator
            .cmp(&b.integrator)
            .then(a.gamma.total_cmp(&b.gamma))
            .then(a.dt.total_cmp(&b.dt))
    });
    let mut out = String::from(
        "\n## Time steps\n\nD in σ²/τ (Green–Kubo, MSD and drag), T in kT (T_trans about the drift relative to the solvent; T_rot only where a torque acts).\n\n| integrator | γ | dt | D GK | D MSD | D drag | T_trans | T_rot |\n|---|---|---|---|---|---|---|---|\n",
    );
    for p in rows {
        let cell = |q: &str| {
            p.values
                .iter()
                .find(|(k, _)| k == q)
                .and_then(|(_, v)| *v)
                .map(|(v, e)| with_error(v, Some(e)))
                .unwrap_or_else(|| "–".into())
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            p.integrator,
            p.gamma,
            p.dt,
            TIME_STEP_QUANTITIES.map(cell).join(" | ")
        ));
    }
    out
}

/// (a − b)/√(σ_a² + σ_b²) of two estimates with errors.
fn sigmas_between(a: &MethodEstimate, b: &MethodEstimate) -> Option<f64> {
    let (x, y) = (a.with_error()?, b.with_error()?);
    let z = crate::acceptance::sigmas(x, y);
    z.is_finite().then_some(z)
}

/// "+1.2 σ", or "–".
fn sigma_text(z: Option<f64>) -> String {
    z.map_or("–".into(), |z| format!("{z:+.1} σ"))
}

/// The section of REPORT.md that sets each statement of Zhou & Schmid's Figs. 2–5 beside what
/// the study measured: the VACF tails against mode-coupling theory window by window (Fig. 2),
/// the MSD against Green–Kubo (Fig. 3), D against γ in the main box (Fig. 4: the decrease, no
/// slip from γ = 5, full slip at γ = 0, the drag's smaller errors) and D against L at
/// `box_gamma` (Fig. 5: Eq. 22 as printed and in marble's frame). A point not in `a` (not
/// finished) is named as pending. `nu` is the kinematic viscosity η/ρ_m.
pub fn paper_claims(a: &AnalysisResult, s: &crate::study::DragStudy, nu: f64) -> String {
    let find = |gamma: f64, l: f64| {
        a.groups
            .iter()
            .find(|g| g.params.gamma == gamma && g.params.box_length == l)
    };
    let main = s.box_length;
    let mut r = String::from(
        "\n## The paper's figures, claim by claim\n\nEach statement of Zhou & Schmid's Sec. 4 (their runs: L = 20 σ, three runs per point, velocity Verlet at dt = 0.01 τ), quoted, beside what this study measured; ± is one standard error, and z = (a − b)/√(σ_a² + σ_b²).\n",
    );
    // Fig. 2.
    r.push_str("\n### Fig. 2: the velocity autocorrelation functions\n\n- The paper (γ = 5, L = 20): \"At long times, hydrodynamic interactions lead to a slow relaxation of algebraic decay\"; the translational and rotational VACFs \"are consistent with the theoretical prediction [t^(−3/2) and t^(−5/2)] for t > 10 τ, but both autocorrelation functions exhibit large fluctuation\".\n");
    let windows: Vec<[f64; 2]> = a
        .groups
        .iter()
        .map(|g| {
            g.vacf_tails
                .iter()
                .map(|w| [w.t_start, w.t_end])
                .collect::<Vec<_>>()
        })
        .max_by_key(|w| w.len())
        .unwrap_or_default();
    let radius = a.groups.first().map_or(f64::NAN, |g| g.params.radius);
    let offset = a
        .groups
        .iter()
        .find(|g| !g.vacf_tails.is_empty())
        .map(|g| {
            let p = &g.params;
            format!(
                "{} for the Green–Kubo D and M of γ = {:?}, L = {:?} and T = {} τ",
                significant(
                    -2.0 * g.diffusion.green_kubo.value * p.mass / (p.kt * s.production_time()),
                    2
                ),
                p.gamma,
                p.box_length,
                s.production_time()
            )
        })
        .unwrap_or_default();
    if windows.is_empty() {
        r.push_str("- Here: no group has its tails measured (an analysis made before marble measured them, or one without η).\n");
    } else {
        r.push_str(&format!(
            "- Here: the measured normalised VACF over the mode-coupling tail, Σ C(t) / Σ tail(t) over the frames in each window (translational: Alder–Wainwright with the study's η and the group's Green–Kubo D; rotational: the no-slip tail); 1 is the theory's tail, 0 a VACF that has decayed. \"resolved to\" is the end of the last window whose ratio lies more than 2 standard errors above 0. The tail is the limit t ≫ R²/ν ({} τ) of a sphere's VACF, which lies below it at shorter times; in a periodic box the shear modes that carry it decay by t ≈ L²/(4π²ν) ({} τ at L = {main}, ν = {} σ²/τ), beyond which the tail is cut. Removing each run's mean velocity (its drift) shifts C by about −2DM/(kT·T) at every t ({offset}).\n\n| γ | L | {} | resolved to (τ) | {} | resolved to (τ) |\n|---|---|{}---|{}---|\n",
            significant(radius * radius / nu, 2),
            significant(main * main / (4.0 * PI * PI * nu), 2),
            significant(nu, 3),
            windows
                .iter()
                .map(|w| format!("C_v, {}–{} τ", w[0], w[1]))
                .collect::<Vec<_>>()
                .join(" | "),
            windows
                .iter()
                .map(|w| format!("C_ω, {}–{} τ", w[0], w[1]))
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(windows.len()),
            "---|".repeat(windows.len()),
        ));
        for g in a.groups.iter().filter(|g| !g.vacf_tails.is_empty()) {
            let cells = |pick: &dyn Fn(&crate::result::TailWindow) -> Option<&MethodEstimate>| {
                let mut resolved: Option<f64> = None;
                let mut out = Vec::new();
                for w in &windows {
                    let e = g
                        .vacf_tails
                        .iter()
                        .find(|x| [x.t_start, x.t_end] == *w)
                        .and_then(pick);
                    if let Some((v, se)) = e.and_then(|e| e.with_error()) {
                        if v > 2.0 * se {
                            resolved = Some(w[1]);
                        }
                    }
                    out.push(estimate(e));
                }
                let to = resolved.map_or("–".into(), |t| format!("{t}"));
                format!("{} | {to}", out.join(" | "))
            };
            r.push_str(&format!(
                "| {:?} | {:?} | {} | {} |\n",
                g.params.gamma,
                g.params.box_length,
                cells(&|w| w.translational.as_ref()),
                cells(&|w| w.rotational.as_ref()),
            ));
        }
    }
    // Fig. 3.
    r.push_str("\n### Fig. 3: the mean squared displacement\n\n- The paper: \"A linear fit of the mean squared displacement at t > 25 τ gives the diffusion constant.\"\n");
    let mut zs = Vec::new();
    for g in &a.groups {
        if let Some(z) = sigmas_between(&g.diffusion.msd, &g.diffusion.green_kubo) {
            zs.push((g, z));
        }
    }
    if zs.is_empty() {
        r.push_str("- Here: no group has both estimates with errors.\n");
    } else {
        let within = zs.iter().filter(|(_, z)| z.abs() <= 2.0).count();
        let worst = zs
            .iter()
            .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
            .map(|(g, z)| {
                format!(
                    "{z:+.1} σ at γ = {:?}, L = {:?}",
                    g.params.gamma, g.params.box_length
                )
            })
            .unwrap_or_default();
        let fits: Vec<String> = {
            let mut f: Vec<String> = a
                .groups
                .iter()
                .map(|g| {
                    format!(
                        "{}–{} τ",
                        significant(g.msd_fit.t_min, 3),
                        significant(g.msd_fit.t_max, 3)
                    )
                })
                .collect();
            f.sort();
            f.dedup();
            f
        };
        r.push_str(&format!(
            "- Here: the MSD of the colloid's motion relative to the solvent, fitted over {} (each group's window, [t_min, 4 t_min]); its D agrees within 2σ with Green–Kubo's in {within} of {} groups (the largest difference {worst}).\n",
            fits.join(", "),
            zs.len()
        ));
    }
    // Fig. 4.
    r.push_str(&format!("\n### Fig. 4: D against γ at L = {main}\n\n"));
    let series: Vec<(f64, Option<&GroupResult>)> =
        s.gammas.iter().map(|&gm| (gm, find(gm, main))).collect();
    let pending: Vec<String> = series
        .iter()
        .filter(|x| x.1.is_none())
        .map(|x| format!("{:?}", x.0))
        .collect();
    if !pending.is_empty() {
        r.push_str(&format!(
            "Pending (not finished): γ = {} at L = {main}.\n\n",
            pending.join(", ")
        ));
    }
    let drag = |g: &GroupResult| g.diffusion.drag.clone();
    let pairs: Vec<String> = series
        .windows(2)
        .filter_map(|w| {
            let (a1, a2) = (drag(w[0].1?)?, drag(w[1].1?)?);
            Some(format!(
                "γ = {:?} → {:?}: {} → {} (z = {})",
                w[0].0,
                w[1].0,
                estimate(Some(&a1)),
                estimate(Some(&a2)),
                sigma_text(sigmas_between(&a1, &a2))
            ))
        })
        .collect();
    r.push_str(&format!(
        "- The paper: \"Upon increasing of γ, the surface property changes from slippery to no-slip, and the diffusion constant decreases accordingly.\" Here, the drag D at consecutive γ (z of the first minus the second): {}.\n",
        if pairs.is_empty() {
            "no two consecutive γ finished".to_string()
        } else {
            pairs.join("; ")
        }
    ));
    let no_slip: Vec<String> = series
        .iter()
        .filter(|x| x.0 >= 5.0)
        .filter_map(|(gm, g)| {
            let g = (*g)?;
            let h = g.theory();
            Some(format!(
                "γ = {gm:?}: {} against {} (z = {}), R_h = {} σ",
                estimate(g.diffusion.drag.as_ref()),
                significant(h.relative_frame, 4),
                sigma_text(drag_against(g, h.relative_frame)),
                g.radii_relative_frame()
                    .drag
                    .map_or("–".into(), |x| format!("{x:.2}"))
            ))
        })
        .collect();
    r.push_str(&format!(
        "- The paper: \"No-slip boundary condition can be realized by using a friction coefficient γ > 5 m/τ.\" Here, the drag D from γ = 5 on against Hasimoto's no-slip value for R = {radius} σ in marble's frame (Eq. 22 ÷ (1 − φ)²), and the no-slip radius R_h that D implies: {}.\n",
        if no_slip.is_empty() {
            "pending".to_string()
        } else {
            no_slip.join("; ")
        }
    ));
    let full = series
        .iter()
        .find(|x| x.0 == 0.0)
        .and_then(|x| x.1)
        .map(|g| {
            let h = g.theory();
            // Both limits in marble's frame, as the table and the acceptance checks.
            let slip = h.full_slip * h.relative_frame / h.value;
            format!(
                "at γ = 0 the drag D is {} against the perfect-slip value in marble's frame {} (z = {}; Eq. 22's frame: {}; no slip in marble's frame: {})",
                estimate(g.diffusion.drag.as_ref()),
                significant(slip, 4),
                sigma_text(drag_against(g, slip)),
                significant(h.full_slip, 4),
                significant(h.relative_frame, 4)
            )
        })
        .unwrap_or_else(|| "pending (γ = 0)".into());
    r.push_str(&format!(
        "- The paper: \"By adjusting the γ value, one can set the surface boundary of the colloidal particle from no-slip to full-slip.\" Here, {full}; the slip length b at every point is in the table above.\n"
    ));
    let mut ratios: Vec<(f64, f64)> = Vec::new();
    for g in &a.groups {
        let e = |m: &MethodEstimate| m.stderr.filter(|x| x.is_finite() && *x > 0.0);
        if let Some(sd) = g.diffusion.drag.as_ref().and_then(e) {
            if let (Some(sg), Some(sm)) = (e(&g.diffusion.green_kubo), e(&g.diffusion.msd)) {
                ratios.push((sg / sd, sm / sd));
            }
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    r.push_str(&format!(
        "- The paper: \"The force measurement shows relatively small error bars in comparison to the other two approaches.\" Here, {}.\n",
        if ratios.is_empty() {
            "no group has all three errors".to_string()
        } else {
            format!(
                "the Green–Kubo error is {}× and the MSD error {}× the drag's (medians over {} groups; ranges {}–{} and {}–{})",
                significant(median(ratios.iter().map(|x| x.0).collect()), 2),
                significant(median(ratios.iter().map(|x| x.1).collect()), 2),
                ratios.len(),
                significant(ratios.iter().map(|x| x.0).fold(f64::INFINITY, f64::min), 2),
                significant(ratios.iter().map(|x| x.0).fold(0.0, f64::max), 2),
                significant(ratios.iter().map(|x| x.1).fold(f64::INFINITY, f64::min), 2),
                significant(ratios.iter().map(|x| x.1).fold(0.0, f64::max), 2),
            )
        }
    ));
    // Fig. 5.
    let g5 = s.box_gamma;
    r.push_str(&format!(
        "\n### Fig. 5: D against 1/L at γ = {g5:?}\n\n- The paper: \"The simulation results show relatively well agreement to the Hasimoto formula\" (Eq. 22). Here, the drag D in each box against Eq. 22 as printed and in marble's frame (÷ (1 − φ)²):\n"
    ));
    for l in s.all_boxes() {
        match find(g5, l) {
            Some(g) => {
                let h = g.theory();
                r.push_str(&format!(
                    "  - L = {l:?}: {} against {} as printed (z = {}) and {} in marble's frame (z = {}).\n",
                    estimate(g.diffusion.drag.as_ref()),
                    significant(h.value, 4),
                    sigma_text(drag_against(g, h.value)),
                    significant(h.relative_frame, 4),
                    sigma_text(drag_against(g, h.relative_frame)),
                ));
            }
            None => r.push_str(&format!("  - L = {l:?}: pending.\n")),
        }
    }
    r.push_str("- The slope of D against 1/L, against ξkT/(6πη), is the acceptance check `d_of_l_slope` of data/acceptance.toml, judged on the paper profile's study once all its points are finished (the section Acceptance).\n");
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// η's relative error is read from the two numbers around the η source's "±", never from a
    /// path or a date; a source without a finite, positive error states none.
    #[test]
    fn the_viscosity_error_is_read_beside_its_plus_minus() {
        assert_eq!(
            eta_error_text(
                "measured by marble viscosity: 1.2684 ± 0.0141 (runs-2026/v2/viscosity.json)"
            ),
            "±1.1 %"
        );
        assert_eq!(
            eta_error_text("paper (Zhou & Schmid): 1.23 ± 0.01"),
            "±0.81 %"
        );
        assert_eq!(
            eta_error_text("measured by marble viscosity: 1.2684 ± NaN (runs-2026/viscosity.json)"),
            "not stated"
        );
        assert_eq!(eta_error_text("--eta 1.23"), "not stated");
        assert_eq!(eta_error_text("1.2 ± 0 (x)"), "not stated");
    }
    use crate::acceptance::{evaluate, tests as acc_tests};
    use crate::result::tests::{group, settings};
    use crate::result::SlipLength;

    #[test]
    fn values_are_printed_with_the_digits_their_error_supports() {
        assert_eq!(with_error(0.012346, Some(0.00067)), "0.01235 ± 0.00067");
        assert_eq!(with_error(1234.4, Some(56.0)), "1234 ± 56");
        assert_eq!(with_error(1.2345, Some(0.0996)), "1.23 ± 0.10");
        assert_eq!(
            with_error(-0.25414975210392915, Some(0.031)),
            "-0.254 ± 0.031"
        );
        assert_eq!(with_error(17.191583074531312, Some(2.4)), "17.2 ± 2.4");
        assert_eq!(with_error(0.0123456, None), "0.01235 (no error)");
        assert_eq!(with_error(0.5, Some(f64::NAN)), "0.5000 (no error)");
        assert_eq!(with_error(f64::NAN, Some(0.1)), "–");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(significant(-0.25414975210392915, 3), "-0.254");
        assert_eq!(significant(1.9712, 3), "1.97");
        assert_eq!(significant(12.345, 3), "12.3");
        assert_eq!(significant(1234.4, 3), "1234");
        assert_eq!(significant(9.996, 3), "10.0");
        assert_eq!(significant(0.000123456, 3), "0.000123");
        assert_eq!(significant(0.9996, 3), "1.00");
        assert_eq!(significant(19.44, 2), "19");
        assert_eq!(significant(8.79, 2), "8.8");
        assert_eq!(significant(0.0, 3), "0");
    }

    fn result() -> AnalysisResult {
        let mut slip = group(
            0.0,
            14.0,
            (0.0137, 0.00199),
            (0.01295, 0.00249),
            Some((0.01491, 0.00109)),
        );
        slip.slip_length = Some(SlipLength::Infinite);
        let mut no_drag = group(5.0, 11.0, (0.005, 0.001), (0.0041, 0.0012), None);
        no_drag.slip_length = Some(SlipLength::Finite(0.8812));
        no_drag.diffusion.msd.stderr = None;
        AnalysisResult {
            groups: vec![slip, no_drag],
            settings: settings(),
        }
    }

    /// A slip length with the interval of D ∓ its error; ∞ where D reaches perfect slip.
    #[test]
    fn slip_lengths_are_printed_to_two_digits_with_their_interval() {
        let f = SlipLength::Finite;
        assert_eq!(slip_text(None, None), "–");
        assert_eq!(slip_text(Some(f(0.3446)), None), "0.34 σ");
        assert_eq!(
            slip_text(Some(f(0.3446)), Some([f(-0.1234), SlipLength::Infinite])),
            "0.34 σ, -0.12 to ∞ σ within 1σ of D"
        );
        assert_eq!(
            slip_text(Some(SlipLength::Infinite), None),
            "∞ (perfect slip)"
        );
    }

    #[test]
    fn the_report_has_one_row_per_group_with_its_numbers() {
        let plan = reproduce_plan(Profile::Quick);
        let scene = plan.study.scene().unwrap();
        let a = result();
        let text = reproduce_markdown(
            &plan,
            &scene,
            &a,
            &[],
            None,
            WallTimes {
                invocation: 1034.4,
                runs: 1831.0,
            },
        );
        assert!(text.starts_with("# marble reproduce --profile quick\n"));
        assert!(text.contains("(R = 3, tunable slip)"));
        assert!(text.contains("main box L = 14 σ, 33334 production steps of 0.03 τ (1000 τ) per run with the shardlow integrator, 3 seeds per point, constant force F = 3 ε/σ"));
        assert!(text.contains("8× less run time per point than the paper profile (L = 20 σ, 8 seeds × 3000 τ): error bars are about 2.8× larger"), "{text}");
        assert!(text.contains(
            "Wall time of this invocation: 1034 s; the runs' own wall times add up to 1831 s"
        ));
        let rows: Vec<&str> = text
            .lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| γ"))
            .collect();
        assert_eq!(rows.len(), 2, "{text}");
        let h = &a.groups[0].theory();
        let dev = (0.01491 - h.value) / 0.00109;
        let dev_rel = (0.01491 - h.relative_frame) / 0.00109;
        assert_eq!(
            rows[0],
            format!(
                "| 0.0 | 14.0 | {} | {} | {} | {:.5} | {dev:+.1} σ | {:.5} | {dev_rel:+.1} σ | {:.5} | ∞ | 3.30 / 3.40 / – | – | – | – |",
                with_error(0.0137, Some(0.00199)),
                with_error(0.01295, Some(0.00249)),
                with_error(0.01491, Some(0.00109)),
                h.value,
                h.relative_frame,
                // Perfect slip in marble's frame, as the no-slip value beside it.
                h.full_slip * h.relative_frame / h.value
            )
        );
        // Values to the error's second digit ("0.0149 ± 0.0011"), slip lengths to 2 digits.
        assert!(rows[0].contains("| 0.0149 ± 0.0011 |"), "{}", rows[0]);
        assert!(rows[1].starts_with("| 5.0 | 11.0 | 0.0050 ± 0.0010 | 0.004100 (no error) | – | "));
        assert!(rows[1].contains("| – | ") && rows[1].contains("| 0.88 |"));
        // Judged in marble's frame, both limits: no slip far off, perfect slip within 2σ.
        assert!(text.contains(
            "- γ = 0.0, L = 14.0: the drag D does not agree with Hasimoto's no-slip value in marble's frame, ÷ (1 − φ)² (+7.3 σ; Eq. 22 as printed: +7.8 σ) and agrees within 2σ with the perfect-slip value in marble's frame (+0.6 σ)."
        ), "{text}");
        assert!(text.contains(
            "- γ = 0.0, L = 14.0: Green–Kubo and MSD agree within 2σ (MSD − Green–Kubo: -0.2 σ)."
        ));
        assert!(text.contains(
            "- γ = 0.0, L = 14.0: drag and Green–Kubo agree within 2σ (drag − Green–Kubo: +0.5 σ; Green–Kubo over"
        ), "{text}");
        // No drag and no MSD error in the second group: no sentences for it.
        assert!(!text.contains("- γ = 5.0, L = 11.0"));
        // Scales from the scene and the inputs: R²/ν = 9·3/1.2, V = 3·0.01491, thermal speed
        // √(1/339.29), the frame conversion at the study's boxes, the tail per box.
        assert!(
            text.contains(&format!("R²/ν = {:.0} τ", 9.0 / (1.2 / 3.0))),
            "{text}"
        );
        assert!(text.contains("The largest drift speed V = F·D is 0.045 σ/τ (the colloid's thermal speed √(kT/M) is 0.054 σ/τ) and the largest drift Reynolds number ρV·2R/η is 0.67."), "{text}");
        assert!(
            text.contains("+19 % at L = 11, +8.8 % at L = 14, +4.0 % at L = 18"),
            "{text}"
        );
        assert!(text.contains("(25–50 τ and 25–100 τ here)"));
        assert!(text.contains("adds 0.00040 at L = 11, 0.00040 at L = 14 σ²/τ"));
        assert!(text.contains("in the shell 3 < r < 4"));
        assert!(!text.contains("## Acceptance"));
    }

    /// A paper study reported part-way lists its checks, says how many seeds have finished
    /// and that the verdict is the one at all of them.
    #[test]
    fn a_paper_report_lists_the_checks_and_the_points() {
        let plan = reproduce_plan(Profile::Paper);
        let scene = plan.study.scene().unwrap();
        let check = crate::acceptance::Check {
            name: "perfect_slip(γ=0, L=20)".into(),
            statistic: 0.4,
            rule: crate::acceptance::Rule::AbsBelow,
            tolerance: 2.0,
            pass: true,
            detail: "γ = 0, L = 20: drag D within 0.4σ of perfect slip".into(),
        };
        let acc = Acceptance {
            eta: 1.266,
            eta_source: "measured".into(),
            criteria_written: "2026-12-17".into(),
            checks: vec![check],
            not_evaluated: vec!["dt_convergence: no time-step study".into()],
            hydrodynamic_radii: Vec::new(),
        };
        let times = WallTimes {
            invocation: 1.0,
            runs: 2.0,
        };
        let text = reproduce_markdown(&plan, &scene, &result(), &[], Some(&acc), times);
        assert!(text.contains("8 seeds per point"), "{text}");
        assert!(
            text.contains("judged on this study at 8 seeds per point"),
            "{text}"
        );
        assert!(
            text.contains("In each point's `points/<point>/analysis/`"),
            "{text}"
        );
        assert!(text.contains("- PASS γ = 0, L = 20: drag D within 0.4σ of perfect slip\n"));
        assert!(text.contains("0 of 1 checks failed."));
        assert!(text.contains("- dt_convergence: no time-step study"));
        // Without a verdict (points pending) no acceptance section.
        let text = reproduce_markdown(&plan, &scene, &result(), &[], None, times);
        assert!(!text.contains("## Acceptance"), "{text}");
        // The points' table: a finished point's wall time and core-hours and its figures, a
        // pending one's dashes, and the count.
        let points = plan.points();
        let record = PointRecord {
            name: points[0].name.clone(),
            profile: "paper".into(),
            base: points[0].plan.base.clone(),
            grid: points[0].plan.grid.clone(),
            marble: "0.1.0".into(),
            wall_seconds: 3600.0,
            core_seconds: 7200.0,
            temperatures: Vec::new(),
        };
        let rows: Vec<(&Point, Option<&PointRecord>)> = points
            .iter()
            .enumerate()
            .map(|(k, p)| (p, (k == 0).then_some(&record)))
            .collect();
        let t = points_markdown(Profile::Paper, &rows);
        assert!(t.contains("1 of 11 points are finished"), "{t}");
        assert!(
            t.contains("| gamma=5.0_L=11.0 | 5.0 | 11.0 | 6.0 | finished | 3600 | 2.00 | [vacf](points/gamma=5.0_L=11.0/analysis/vacf.svg)"),
            "{t}"
        );
        assert!(
            t.contains("| gamma=5.0_L=30.0 | 5.0 | 30.0 | 6.0 | pending | – | – | – |"),
            "{t}"
        );
        assert!(
            t.contains("Core-hours of the finished points' runs: 2.0"),
            "{t}"
        );
    }

    /// The claims section quotes each figure's statement beside the measured numbers: the
    /// tail ratios window by window with how far each tail is resolved (more than 2 standard
    /// errors above 0), the MSD–GK agreement, the drag at consecutive γ with z, the no-slip and
    /// full-slip comparisons, the errors' ratio, and the boxes of Fig. 5; a γ or box not
    /// finished is named as pending.
    #[test]
    fn the_paper_claims_are_set_beside_the_measured_numbers() {
        use crate::result::{tests::group, TailWindow};
        let plan = reproduce_plan(Profile::Paper);
        let est = |v: f64, s: f64| MethodEstimate {
            value: v,
            stderr: Some(s),
            error_from: "runs".into(),
        };
        let mut groups = vec![
            group(
                0.0,
                20.0,
                (0.0131, 0.0004),
                (0.0129, 0.0005),
                Some((0.0130, 0.0002)),
            ),
            group(
                5.0,
                20.0,
                (0.0081, 0.0004),
                (0.0090, 0.0003),
                Some((0.0080, 0.0001)),
            ),
            group(
                10.0,
                20.0,
                (0.0079, 0.0004),
                (0.0078, 0.0005),
                Some((0.0079, 0.0001)),
            ),
            group(
                20.0,
                20.0,
                (0.0078, 0.0004),
                (0.0077, 0.0004),
                Some((0.0078, 0.0002)),
            ),
            group(
                5.0,
                11.0,
                (0.0051, 0.0001),
                (0.0052, 0.0001),
                Some((0.0055, 0.0001)),
            ),
        ];
        groups[1].vacf_tails = vec![
            TailWindow {
                t_start: 2.5,
                t_end: 5.0,
                translational: Some(est(0.95, 0.05)),
                rotational: Some(est(0.8, 0.1)),
            },
            TailWindow {
                t_start: 5.0,
                t_end: 10.0,
                translational: Some(est(0.9, 0.1)),
                rotational: Some(est(0.3, 0.2)),
            },
            TailWindow {
                t_start: 10.0,
                t_end: 20.0,
                translational: Some(est(0.5, 0.3)),
                rotational: None,
            },
        ];
        let a = AnalysisResult { groups, ..result() };
        let t = paper_claims(&a, &plan.study, 1.2 / 3.0);
        assert!(
            t.contains(
                "| C_v, 2.5–5 τ | C_v, 5–10 τ | C_v, 10–20 τ | resolved to (τ) | C_ω, 2.5–5 τ"
            ),
            "{t}"
        );
        assert!(
            t.contains("| 5.0 | 20.0 | 0.950 ± 0.050 | 0.90 ± 0.10 | 0.50 ± 0.30 | 10 | 0.80 ± 0.10 | 0.30 ± 0.20 | – | 5 |"),
            "{t}"
        );
        assert!(t.contains("(25 τ at L = 20, ν = 0.400 σ²/τ)"), "{t}");
        // MSD against GK: γ = 5, L = 20 differs by 0.0009/0.0005 = 1.8σ; all 5 within 2σ.
        assert!(
            t.contains("in 5 of 5 groups (the largest difference +1.8 σ at γ = 5.0, L = 20.0)"),
            "{t}"
        );
        assert!(
            t.contains("Pending (not finished): γ = 0.5, 1.0, 2.0 at L = 20."),
            "{t}"
        );
        assert!(
            t.contains("γ = 5.0 → 10.0: 0.00800 ± 0.00010 → 0.00790 ± 0.00010 (z = +0.7 σ)"),
            "{t}"
        );
        assert!(!t.contains("γ = 0.0 → 0.5"), "{t}");
        assert!(t.contains("γ = 20.0: 0.00780 ± 0.00020 against"), "{t}");
        assert!(
            t.contains("at γ = 0 the drag D is 0.01300 ± 0.00020 against the perfect-slip value"),
            "{t}"
        );
        // Errors: GK/drag 4, 4, 2, 1 (and 1 at L = 11): median 2; MSD/drag 2.5, 3, 5, 2, 1.
        assert!(t.contains("the Green–Kubo error is 2.0× and the MSD error 2.5× the drag's (medians over 5 groups; ranges 1.0–4.0 and 1.0–5.0)"), "{t}");
        assert!(t.contains("  - L = 11.0: 0.00550 ± 0.00010 against"), "{t}");
        assert!(t.contains("  - L = 14.0: pending."), "{t}");
    }

    #[test]
    fn validation_markdown_lists_the_checks_and_the_count_of_failures() {
        let plan = acc_tests::plan();
        let mut a = acc_tests::analysis(
            &|_: f64, l: f64| theory::hasimoto_relative(1.0, 1.2, 3.1, l),
            0.0002,
        );
        a.settings.eta_source = "measured".into();
        let acc = evaluate(
            &a,
            &plan.study,
            1.0,
            &crate::acceptance::Criteria::committed(),
            &[],
            &crate::acceptance::Further::default(),
            &[],
        )
        .unwrap();
        let text = validation_markdown(&plan, &acc, &crate::acceptance::Further::default());
        assert!(!text.contains("## Time steps"));
        assert!(text.starts_with("# marble validate\n\nL = 14 σ (γ = 0, 5, 20) and L = [11.0, 18.0] (γ = 5); 3 seeds × 1500 τ per point; F = 3 ε/σ (linear response also at F = 1.5, 6 ε/σ); velocity-verlet at dt = 0.01 τ; no time-step study; η = 1.2000 (measured). Criteria: data/acceptance.toml, written 2026-12-17.\n"), "{text}");
        let items = text
            .lines()
            .filter(|l| l.starts_with("- PASS") || l.starts_with("- FAIL"))
            .count();
        assert_eq!(items, acc.checks.len());
        // Equal D at every γ: no drop, no perfect slip at γ = 0.
        assert!(acc.failed() >= 2);
        assert!(text.contains(&format!(
            "\n\n{} of {} checks failed.\n",
            acc.failed(),
            acc.checks.len()
        )));
        assert!(text.contains("- FAIL the drop from γ = 0 to γ = 20 is significant: 0.00σ"));
        assert!(text.contains(
            "## Hydrodynamic radius\n\n- γ = 0.0, L = 14.0: no-slip hydrodynamic radius"
        ));
    }

    /// One row per point, ordered by integrator, γ and dt, values to their errors' digits.
    #[test]
    fn the_time_step_table_has_a_row_per_point() {
        let p = |dt: f64, gamma: f64| TimeStepPoint {
            integrator: "shardlow".into(),
            dt,
            gamma,
            values: vec![
                ("green_kubo".into(), Some((0.0051234, 0.00041))),
                ("T_rot".into(), None),
            ],
        };
        let t = time_step_table(&[p(0.03, 5.0), p(0.01, 5.0), p(0.01, 0.0)]);
        let rows: Vec<&str> = t.lines().filter(|l| l.starts_with("| shardlow")).collect();
        assert_eq!(rows.len(), 3);
        assert_eq!(
            rows[0],
            "| shardlow | 0 | 0.01 | 0.00512 ± 0.00041 | – | – | – | – |"
        );
        assert!(rows[2].starts_with("| shardlow | 5 | 0.03 |"));
        assert_eq!(time_step_table(&[]), "");
    }
}
