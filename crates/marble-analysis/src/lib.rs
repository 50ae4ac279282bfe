//! marble-analysis: from colloid trajectories to diffusion coefficients, theory comparisons,
//! tables and figures (paper section 3).
//!
//! Numerics take plain slices ([`correlation`], [`diffusion`], [`theory`]); only [`table`]
//! touches polars and only [`plot`] touches plotters. [`analyze`] returns the typed
//! [`result::AnalysisResult`] it writes as `analysis.json`. The study design lives here too,
//! unit-tested without the binary: the sweep plans of `sweep`, `reproduce` and `validate`
//! ([`study`]), the viscosity measurement ([`viscosity_study`]), the acceptance checks
//! ([`acceptance`]) and the REPORT.md / VALIDATION.md writers ([`report`]). This crate prints
//! nothing.

pub mod acceptance;
pub mod correlation;
pub mod diffusion;
pub mod dilute_viscosity;
pub mod foreign;
pub mod input;
pub mod plot;
mod render;
pub mod report;
pub mod result;
pub mod rotation;
pub mod study;
pub mod suspension;
pub mod table;
pub mod theory;
pub mod viscosity;
pub mod viscosity_study;

use correlation::vector_autocorrelation;
use diffusion::{
    block_estimate, drag, green_kubo, mean_and_stderr, msd_fit, Estimate, Options, Tail,
};
use input::Trajectory;
use report::{significant, with_error};
pub use result::AnalysisResult;
use result::{
    AnalysisSettings, Comparison, Diffusion, DiffusionRotational, GroupParams, GroupResult,
    Hasimoto, Method, MethodEstimate, MsdFitWindow, RadiusByMethod, SlipLength,
};
use std::path::Path;

/// The paper's solvent viscosity η_s = 1.23 m/(στ), used until a measured one is given.
pub const PAPER_VISCOSITY: f64 = 1.23;

/// Settings of one analysis.
#[derive(Clone, Debug)]
pub struct Settings {
    pub options: Options,
    /// Solvent shear viscosity for theory (m/(στ)).
    pub eta: f64,
    /// Where η came from (for the report).
    pub eta_source: String,
    /// η was given (`--eta`, `--viscosity`, or measured by the study): theory is compared for
    /// any solvent. Otherwise only runs with the paper's solvent get the paper's η.
    pub eta_stated: bool,
    /// Windows of the rotational estimators ([`rotation`]).
    pub rotation: rotation::Options,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            options: Options::default(),
            eta: PAPER_VISCOSITY,
            eta_source: "paper (Zhou & Schmid): 1.23 ± 0.01".into(),
            eta_stated: false,
            rotation: rotation::Options::default(),
        }
    }
}

/// Everything measured for one trajectory.
struct RunResult {
    gk: f64,
    gk_blocks: Vec<f64>,
    msd: f64,
    msd_blocks: Vec<f64>,
    /// GK and MSD with the tail model (`--tail-correction`, where L and η are known).
    corrected: Option<Estimators>,
    drag: Option<Estimate>,
    cv: Vec<f64>,
    cw: Option<Vec<f64>>,
    d_running: Vec<f64>,
    msd_curve: Vec<f64>,
    msd_fit: (f64, f64, f64, f64),
}

/// The colloid's velocity and displacement relative to the solvent's mean motion, when the
/// trajectory has the solvent mean velocity u: v − u, and r − ∫u dt (trapezoid rule on the
/// frames). With zero total momentum u = −M V/(N_s m), so this is the lab-frame motion scaled
/// by 1 + M/(N_s m) (1.09 at L = 11, 1.04 at L = 14, 1.014 at L = 20): the relative motion is
/// what Hasimoto's D describes and what the drag measures (`theory::hasimoto_relative`), and using it for
/// Green–Kubo and MSD too puts the three methods in the same frame.
fn relative_motion(tr: &Trajectory) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
    let Some(u) = &tr.u else {
        return (tr.v.clone(), tr.r.clone());
    };
    let v = std::array::from_fn(|a| tr.v[a].iter().zip(&u[a]).map(|(v, u)| v - u).collect());
    let r = std::array::from_fn(|a| {
        let mut shift = 0.0;
        let mut out = Vec::with_capacity(tr.r[a].len());
        for k in 0..tr.r[a].len() {
            if k > 0 {
                shift += 0.5 * tr.dt * (u[a][k - 1] + u[a][k]);
            }
            out.push(tr.r[a][k] - shift);
        }
        out
    });
    (v, r)
}

/// GK and MSD of one run with one tail model (None: plain), with their block values.
struct Estimators {
    gk: f64,
    gk_blocks: Vec<f64>,
    msd: f64,
    msd_blocks: Vec<f64>,
}

/// `whole`: the GK and MSD values of the whole run when the caller has them already.
fn estimators(
    v: [&[f64]; 3],
    r: [&[f64]; 3],
    dt: f64,
    o: &Options,
    driven: bool,
    tail: Tail,
    whole: Option<(f64, f64)>,
) -> Estimators {
    let (gk, msd) = whole.unwrap_or_else(|| {
        (
            green_kubo(v, dt, o.gk_cutoff, driven, tail).1,
            msd_fit(r, dt, o.msd_t_min, driven, tail).d,
        )
    });
    // Block errors only where a block is long enough for the estimator's window (the GK
    // plateau ends at 2 t_c, the MSD fit at 4 t_min; a block must hold twice that lag): a
    // shorter block would silently move the window and give a meaningless spread.
    let block_t = dt * v[0].len() as f64 / o.blocks.max(1) as f64;
    let gk_blocks = if block_t >= 4.0 * o.gk_cutoff {
        block_estimate(v, o.blocks, |b| {
            green_kubo(b, dt, o.gk_cutoff, driven, tail).1
        })
    } else {
        Vec::new()
    };
    let msd_blocks = if block_t >= 8.0 * o.msd_t_min {
        block_estimate(r, o.blocks, |b| msd_fit(b, dt, o.msd_t_min, driven, tail).d)
    } else {
        Vec::new()
    };
    Estimators {
        gk,
        gk_blocks,
        msd,
        msd_blocks,
    }
}

/// The plain GK plateau and MSD slope of one run at every window start, and of its blocks (a
/// block's values only where the window fits in it).
struct RunScan {
    gk: Vec<Option<f64>>,
    gk_blocks: Vec<Vec<f64>>,
    msd: Vec<Option<f64>>,
    msd_blocks: Vec<Vec<f64>>,
}

fn scan_run(tr: &Trajectory, o: &Options, starts: &[f64]) -> RunScan {
    let dt = tr.dt;
    let (v_rel, r_rel) = relative_motion(tr);
    let v: [&[f64]; 3] = std::array::from_fn(|a| v_rel[a].as_slice());
    let r: [&[f64]; 3] = std::array::from_fn(|a| r_rel[a].as_slice());
    let driven = tr.params.external_force != [0.0; 3];
    let n = v[0].len();
    // Both scans of a series of `len` samples.
    let scan = |v: [&[f64]; 3], r: [&[f64]; 3], len: usize| {
        (
            diffusion::green_kubo_scan(
                &diffusion::green_kubo_running(v, dt, driven),
                dt,
                len,
                driven,
                starts,
            ),
            diffusion::msd_scan(&diffusion::msd_curve(r, driven), dt, len, driven, starts),
        )
    };
    let (gk, msd) = scan(v, r, n);
    let b = n / o.blocks.max(1);
    let mut gk_blocks = vec![Vec::new(); starts.len()];
    let mut msd_blocks = vec![Vec::new(); starts.len()];
    if b >= 8 {
        for k in 0..o.blocks {
            let vb: [&[f64]; 3] = std::array::from_fn(|a| &v[a][k * b..(k + 1) * b]);
            let rb: [&[f64]; 3] = std::array::from_fn(|a| &r[a][k * b..(k + 1) * b]);
            let (g, m) = scan(vb, rb, b);
            for i in 0..starts.len() {
                // Block values only where the window is at most a quarter of the block, as for
                // the estimators' block errors.
                if 8.0 * starts[i] <= dt * b as f64 {
                    if let Some(x) = g[i] {
                        gk_blocks[i].push(x);
                    }
                }
                if 32.0 * starts[i] <= dt * b as f64 {
                    if let Some(x) = m[i] {
                        msd_blocks[i].push(x);
                    }
                }
            }
        }
    }
    RunScan {
        gk,
        gk_blocks,
        msd,
        msd_blocks,
    }
}

/// A group's scan of one method: per start, the runs' values combined as the estimators are,
/// colloids that share a box averaged within it first ([`per_box`]).
fn combine_scan(
    values: &[&Vec<Option<f64>>],
    blocks: &[&Vec<Vec<f64>>],
    starts: &[f64],
    bx: &[Vec<usize>],
) -> Vec<Option<Estimate>> {
    (0..starts.len())
        .map(|i| {
            let v: Option<Vec<f64>> = values.iter().map(|r| r[i]).collect();
            let v = v?;
            let b: Vec<&[f64]> = blocks.iter().map(|b| b[i].as_slice()).collect();
            Some(combine_boxes(bx, &v, &b).0)
        })
        .collect()
}

/// The paired samples of a scan from which its flatness is judged: one per box (the mean of
/// its members' values at each start) when there are two boxes or more, else the blocks of the
/// one box's mean (block b at start i: the mean of its members' block b there).
fn scan_samples(
    values: &[&Vec<Option<f64>>],
    blocks: &[&Vec<Vec<f64>>],
    bx: &[Vec<usize>],
    nblocks: usize,
) -> Vec<Vec<Option<f64>>> {
    let starts = values.first().map_or(0, |v| v.len());
    let mean = |b: &[usize], get: &dyn Fn(usize) -> Option<f64>| -> Option<f64> {
        let s: Option<Vec<f64>> = b.iter().map(|&k| get(k)).collect();
        s.map(|s| s.iter().sum::<f64>() / s.len() as f64)
    };
    if bx.len() >= 2 {
        bx.iter()
            .map(|b| (0..starts).map(|i| mean(b, &|k| values[k][i])).collect())
            .collect()
    } else {
        let b = bx.first().map_or(&[][..], |b| b.as_slice());
        (0..nblocks)
            .map(|j| {
                (0..starts)
                    .map(|i| mean(b, &|k| blocks[k][i].get(j).copied()))
                    .collect()
            })
            .collect()
    }
}

/// `tail_eta`: the viscosity of the tail model when the corrected estimates are asked for and
/// the box is known.
fn analyse_run(tr: &Trajectory, o: &Options, tail_eta: Option<f64>) -> RunResult {
    let dt = tr.dt;
    let p = &tr.params;
    let (v_rel, r_rel) = relative_motion(tr);
    let v = [
        v_rel[0].as_slice(),
        v_rel[1].as_slice(),
        v_rel[2].as_slice(),
    ];
    let r = [
        r_rel[0].as_slice(),
        r_rel[1].as_slice(),
        r_rel[2].as_slice(),
    ];
    let driven = tr.params.external_force != [0.0; 3];
    let (d_running, gk) = green_kubo(v, dt, o.gk_cutoff, driven, None);
    let fit = msd_fit(r, dt, o.msd_t_min, driven, None);
    let plain = estimators(v, r, dt, o, driven, None, Some((gk, fit.d)));
    // The periodic box's tail beyond the estimators' windows; ρ_m = solvent density × bead
    // mass m = 1.
    let corrected = tail_eta.map(|eta| {
        let rest =
            |t: f64| theory::vacf_tail_integral(t, p.box_length, eta, p.density, p.kt, p.radius);
        estimators(v, r, dt, o, driven, Some(&rest), None)
    });
    // v is already relative to the solvent (see relative_motion).
    let drag = drag(
        v,
        None,
        tr.params.external_force,
        tr.params.kt,
        dt,
        o.drag_transient,
        o.blocks,
    );
    let centred = |c: &[f64]| -> Vec<f64> {
        let m = if driven {
            c.iter().sum::<f64>() / c.len() as f64
        } else {
            0.0
        };
        c.iter().map(|x| x - m).collect()
    };
    let vc: Vec<Vec<f64>> = v.iter().map(|c| centred(c)).collect();
    let acf = vector_autocorrelation(&vc.iter().map(|c| c.as_slice()).collect::<Vec<_>>());
    let cv: Vec<f64> = acf.iter().map(|a| a / acf[0]).collect();
    let cw = tr.w.as_ref().map(|w| {
        let wc: Vec<Vec<f64>> = w.iter().map(|c| centred(c)).collect();
        let a = vector_autocorrelation(&wc.iter().map(|c| c.as_slice()).collect::<Vec<_>>());
        a.iter().map(|x| x / a[0]).collect()
    });
    RunResult {
        gk: plain.gk,
        gk_blocks: plain.gk_blocks,
        msd: plain.msd,
        msd_blocks: plain.msd_blocks,
        corrected,
        drag,
        cv,
        cw,
        d_running,
        msd_fit: (fit.d, fit.intercept, fit.t_range.0, fit.t_range.1),
        msd_curve: fit.msd,
    }
}

/// The collective drift from the fluctuations of the centre of mass: N times its Green–Kubo
/// integral and N times its MSD slope, for each run with several colloids of one mass,
/// combined across runs as the drag is.
///
/// Linear response: the same force F on each of N colloids of one mass moves their centre of mass V
/// (relative to the solvent) at ⟨V⟩ = (N F/kT) ∫⟨V(t) V(0)⟩ dt per component, so
/// kT⟨V·F̂⟩/|F| = N D_cm, D_cm the centre of mass's diffusion coefficient (Green–Kubo, or the
/// slope of its MSD over 2 per component). For independent colloids N D_cm is their own D; in
/// a suspension it is the hindered settling coefficient, measured here without a drive.
/// A driven run's fluctuations are taken along F̂ (the component the drift measures; a held
/// pair is not isotropic), an undriven run's averaged over the three axes. The windows are the
/// group's (`o`).
fn collective_fluctuations(
    members: &[&Trajectory],
    o: &Options,
    warnings: &mut Vec<String>,
) -> (Option<MethodEstimate>, Option<MethodEstimate>) {
    let mut gks = Vec::new();
    let mut msds = Vec::new();
    for t in members {
        let Some(c) = t.collective.as_ref() else {
            continue;
        };
        if !c.equal_masses || !c.equal_forces {
            warnings.push(format!(
                "{}: colloids of different {}; no collective Green–Kubo or MSD (N D_cm is the collective drift of colloids of one mass pulled by one force)",
                t.source,
                if c.equal_masses { "forces" } else { "masses" }
            ));
            continue;
        }
        let f = c.force;
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let driven = norm > 0.0;
        let along = |x: &[Vec<f64>; 3]| -> Vec<f64> {
            (0..x[0].len())
                .map(|i| (x[0][i] * f[0] + x[1][i] * f[1] + x[2][i] * f[2]) / norm)
                .collect()
        };
        let (vp, rp);
        let (v, r): ([&[f64]; 3], [&[f64]; 3]) = if driven {
            vp = along(&c.velocity);
            rp = along(&c.position);
            ([&vp, &vp, &vp], [&rp, &rp, &rp])
        } else {
            (
                std::array::from_fn(|a| c.velocity[a].as_slice()),
                std::array::from_fn(|a| c.position[a].as_slice()),
            )
        };
        let e = estimators(v, r, t.dt, o, driven, None, None);
        let n = c.colloids as f64;
        gks.push((n * e.gk, block_error(&e.gk_blocks).map(|s| n * s)));
        msds.push((n * e.msd, block_error(&e.msd_blocks).map(|s| n * s)));
    }
    let combined = |x: &[(f64, Option<f64>)]| -> Option<MethodEstimate> {
        if x.is_empty() {
            return None;
        }
        let values: Vec<f64> = x.iter().map(|e| e.0).collect();
        let within: Vec<Option<f64>> = x.iter().map(|e| e.1).collect();
        let (e, from) = combine(&values, &within);
        Some(MethodEstimate::new(&e, from))
    };
    (combined(&gks), combined(&msds))
}

/// The members of a group by box: indices of the members that share one (`shared_box`), in
/// the order of their first member; a member of no shared box alone.
///
/// Members of one box whose frames differ in number or first time (a table whose colloids
/// have rows over different stretches) would have blocks of different times: each is then its
/// own box.
pub(crate) fn boxes(members: &[&Trajectory]) -> Vec<Vec<usize>> {
    let mut out: Vec<(Option<&str>, Vec<usize>)> = Vec::new();
    let same_times =
        |a: &Trajectory, b: &Trajectory| a.v[0].len() == b.v[0].len() && a.t.first() == b.t.first();
    for (i, t) in members.iter().enumerate() {
        let key = t.shared_box.as_deref();
        match out
            .iter_mut()
            .find(|(k, v)| key.is_some() && *k == key && same_times(members[v[0]], t))
        {
            Some((_, v)) => v.push(i),
            None => out.push((key, vec![i])),
        }
    }
    out.into_iter().map(|(_, v)| v).collect()
}

/// The drag of the driven colloids of one box together: the mean over them of each one's
/// series kT v_k·F̂_k/|F_k| (v_k relative to the solvent; each colloid its own force), whose
/// mean is the mean of their drags, with the block error of that one series, which carries
/// the colloids' correlation through the box. None without a driven member, or when their
/// frames differ in number or start.
fn box_drag(members: &[&Trajectory], b: &[usize], o: &Options) -> Option<Estimate> {
    let driven: Vec<&Trajectory> = b
        .iter()
        .map(|&i| members[i])
        .filter(|t| t.params.external_force != [0.0; 3])
        .collect();
    let first = driven.first()?;
    let len = first.v[0].len();
    if driven
        .iter()
        .any(|t| t.v[0].len() != len || t.t.first() != first.t.first())
    {
        return None;
    }
    let mut series = vec![0.0; len];
    for t in &driven {
        let f = t.params.external_force;
        let f2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
        let v = relative_motion(t).0;
        for (k, x) in series.iter_mut().enumerate() {
            *x += (v[0][k] * f[0] + v[1][k] * f[1] + v[2][k] * f[2]) / f2 / driven.len() as f64;
        }
    }
    let zero = vec![0.0; len];
    drag(
        [&series, &zero, &zero],
        None,
        [1.0, 0.0, 0.0],
        first.params.kt,
        first.dt,
        o.drag_transient,
        o.blocks,
    )
}

/// One value per box: the mean of its members' values, with the error of that mean from the
/// means of their block values (blocks are the same stretches of time for colloids of one
/// run, so the mean of block b is block b of the colloids' mean, and their correlation through
/// the box is in its scatter); a box of one member keeps its own error. None where the
/// members' blocks differ in number or are missing.
pub(crate) fn per_box(
    boxes: &[Vec<usize>],
    values: &[f64],
    blocks: &[&[f64]],
    within: &[Option<f64>],
) -> (Vec<f64>, Vec<Option<f64>>) {
    boxes
        .iter()
        .map(|b| {
            if let [i] = b[..] {
                return (values[i], within[i]);
            }
            let value = b.iter().map(|&i| values[i]).sum::<f64>() / b.len() as f64;
            let nb = blocks[b[0]].len();
            let error = (nb > 0 && b.iter().all(|&i| blocks[i].len() == nb))
                .then(|| {
                    let mean: Vec<f64> = (0..nb)
                        .map(|k| b.iter().map(|&i| blocks[i][k]).sum::<f64>() / b.len() as f64)
                        .collect();
                    block_error(&mean)
                })
                .flatten();
            (value, error)
        })
        .unzip()
}

/// [`combine`] of per-run values with their block values, the colloids of one box (`bx`,
/// indices into `values`) averaged within it first ([`per_box`]).
pub(crate) fn combine_boxes(
    bx: &[Vec<usize>],
    values: &[f64],
    blocks: &[&[f64]],
) -> (Estimate, &'static str) {
    let within: Vec<Option<f64>> = blocks.iter().map(|b| block_error(b)).collect();
    let (v, w) = per_box(bx, values, blocks, &within);
    combine(&v, &w)
}

/// Below this many runs, a group's error is at least the pooled within-run error.
const FEW_RUNS: usize = 8;

/// Group estimate: mean over runs; error from the spread between runs (≥ 2 runs, as the paper
/// does with three), at least the pooled within-run block error below [`FEW_RUNS`] runs, or
/// else from blocks within the single run.
pub(crate) fn combine(values: &[f64], within: &[Option<f64>]) -> (Estimate, &'static str) {
    if values.len() >= 2 {
        let between = mean_and_stderr(values);
        // The scatter of a few runs has few degrees of freedom (3 runs: 2) and can come out far
        // too small by chance (L = 18 in docs/validation.md: 0.00019 from 3 runs against
        // single-run errors of 0.0007–0.0018). Below FEW_RUNS runs the runs' own block errors,
        // an independent estimate of the same spread, are pooled and the larger of the two is
        // reported. From FEW_RUNS runs on, the scatter alone (block errors of short blocks are
        // inflated by the short-block corrections, e.g. 1.6× for GK at L = 11 with 15 runs).
        let pooled = if values.len() < FEW_RUNS {
            marble_core::stats::pooled_stderr(within)
        } else {
            None
        };
        match (between.stderr, pooled) {
            (Some(b), Some(w)) if w > b => (
                Estimate {
                    value: between.value,
                    stderr: Some(w),
                },
                "runs (pooled within-run block errors, larger than the scatter between runs)",
            ),
            _ => (between, "runs"),
        }
    } else {
        (
            Estimate {
                value: values.first().copied().unwrap_or(f64::NAN),
                stderr: within.first().copied().flatten(),
            },
            "blocks",
        )
    }
}

/// The block error of one run's estimate (None without enough blocks).
pub(crate) fn block_error(blocks: &[f64]) -> Option<f64> {
    if blocks.len() >= 2 {
        mean_and_stderr(blocks).stderr
    } else {
        None
    }
}

/// A group's summary, kept for figures across groups.
struct GroupSummary {
    gamma: f64,
    box_length: f64,
    gk: Estimate,
    msd: Estimate,
    drag: Option<Estimate>,
}

/// Averages curves of several runs, truncated to the shortest.
pub(crate) fn mean_curve(curves: &[&Vec<f64>]) -> Vec<f64> {
    let n = curves.iter().map(|c| c.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| curves.iter().map(|c| c[k]).sum::<f64>() / curves.len() as f64)
        .collect()
}

/// Log-spaced bin averages of (t, y) for t > 0 — the readable form of a noisy tail on log axes.
pub(crate) fn log_bins(dt: f64, y: &[f64], per_decade: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut k = 1usize;
    while k < y.len() {
        let end = ((k as f64 * 10f64.powf(1.0 / per_decade)).ceil() as usize)
            .max(k + 1)
            .min(y.len());
        let m = y[k..end].iter().sum::<f64>() / (end - k) as f64;
        let tm = dt * (k + end - 1) as f64 / 2.0;
        out.push((tm, m));
        k = end;
    }
    out
}

/// The standard error of the mean of `values` (NaN below two).
pub(crate) fn spread(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return f64::NAN;
    }
    let m = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// Log-spaced bin averages ([`log_bins`]) of each run's curve up to lag `n`, and their mean
/// over the runs with its standard error (NaN for one run): (t, mean, error).
pub(crate) fn binned_mean(dt: f64, runs: &[&[f64]], n: usize) -> Vec<(f64, f64, f64)> {
    let n = runs.iter().map(|r| r.len()).min().unwrap_or(0).min(n);
    let per_run: Vec<Vec<(f64, f64)>> = runs.iter().map(|r| log_bins(dt, &r[..n], 12.0)).collect();
    let Some(first) = per_run.first() else {
        return Vec::new();
    };
    (0..first.len())
        .map(|k| {
            let vals: Vec<f64> = per_run.iter().map(|b| b[k].1).collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            (first[k].0, mean, spread(&vals))
        })
        .collect()
}

/// The windows of `GroupResult::vacf_tails`: [2.5·2ᵏ, 5·2ᵏ) τ, k = 0, 1, …, as long as a
/// window ends within `t_max` and by 80 τ. Later windows say nothing: a periodic box of
/// L ≤ 40 σ has cut the tail by L²/(4π²ν) ≲ 100 τ, and there the tail, ≲ 10⁻² of C(0), is
/// below the offset that removing each run's mean velocity (its drift) puts on the
/// correlation, about −2DM/(kT·T) for a run of length T (−1.5·10⁻³ at D = 0.0065, 3000 τ).
pub(crate) fn tail_windows(t_max: f64) -> Vec<[f64; 2]> {
    (0..)
        .map(|k| [2.5 * 2f64.powi(k), 5.0 * 2f64.powi(k)])
        .take_while(|w| w[1] <= t_max.min(80.0))
        .collect()
}

/// The runs' normalised VACFs (`cvs`, frames `dt` apart; `cws` rotational) against the tails
/// `tail_v` and `tail_w` in the [`tail_windows`] of half the shortest run: in each window, each
/// run's Σ C(t_k) / Σ tail(t_k) over the lags t_k = k·dt with t_start ≤ t_k < t_end, and the
/// mean of the runs' ratios with its standard error.
pub(crate) fn tails_against_theory(
    dt: f64,
    cvs: &[&[f64]],
    cws: Option<&[&[f64]]>,
    tail_v: &dyn Fn(f64) -> f64,
    tail_w: &dyn Fn(f64) -> f64,
) -> Vec<result::TailWindow> {
    let n = cvs.iter().map(|c| c.len()).min().unwrap_or(0) / 2;
    if n == 0 || dt.is_nan() || dt <= 0.0 {
        return Vec::new();
    }
    let ratio = |runs: &[&[f64]], tail: &dyn Fn(f64) -> f64, w: [f64; 2]| {
        let ks: Vec<usize> = (0..n)
            .filter(|&k| k as f64 * dt >= w[0] && (k as f64 * dt) < w[1])
            .collect();
        let theory: f64 = ks.iter().map(|&k| tail(k as f64 * dt)).sum();
        let per_run: Vec<f64> = runs
            .iter()
            .map(|c| ks.iter().map(|&k| c[k]).sum::<f64>() / theory)
            .collect();
        let mean = per_run.iter().sum::<f64>() / per_run.len() as f64;
        let se = spread(&per_run);
        (mean.is_finite() && !ks.is_empty()).then(|| result::MethodEstimate {
            value: mean,
            stderr: se.is_finite().then_some(se),
            error_from: "runs".into(),
        })
    };
    tail_windows(n as f64 * dt)
        .into_iter()
        .map(|w| result::TailWindow {
            t_start: w[0],
            t_end: w[1],
            translational: ratio(cvs, tail_v, w),
            rotational: cws
                .filter(|c| c.len() == cvs.len() && c.iter().all(|c| c.len() >= n))
                .and_then(|c| ratio(c, tail_w, w)),
        })
        .collect()
}

/// Rows of a curve up to lag `max` (half the run), thinned to at most 20 000 rows.
pub(crate) fn rows(dt: f64, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = (y.len() / 2).max(1).min(y.len());
    let stride = n.div_ceil(20_000).max(1);
    let idx: Vec<usize> = (0..n).step_by(stride).collect();
    (
        idx.iter().map(|&k| lag_time(k as f64, dt)).collect(),
        idx.iter().map(|&k| y[k]).collect(),
    )
}

/// Lag `k · dt` as a table prints it: the frame spacing taken to 12 significant digits (a
/// spacing measured from a time column, 0.09999999999999787, is 0.1) and the product rounded
/// to its decimals, so that lags read 0.3, not 0.30000000000000004.
pub(crate) fn lag_time(k: f64, dt: f64) -> f64 {
    let spacing: f64 = format!("{dt:.11e}").parse().unwrap_or(dt);
    marble_core::export::round_decimals(k * spacing, marble_core::export::decimals(spacing))
}

/// A table's group column: the group indices as integers.
fn group_column(rows: &[f64]) -> table::Values {
    table::Values::I64(rows.iter().map(|g| *g as i64).collect())
}

/// Analyses trajectories: groups them by parameters, computes the three D's with errors,
/// compares with theory, writes `analysis.json`, the tables and the figures into `out`.
/// Returns the result written to `analysis.json`.
///
/// # Errors
/// An output file cannot be written.
pub fn analyze(
    trajectories: &[Trajectory],
    settings: &Settings,
    out: &Path,
) -> Result<AnalysisResult, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    // Groups in the order of their parameters as numbers (γ = 2 before γ = 20, then L, R, kT,
    // M), not of their names or of the input's order.
    let mut firsts: Vec<(String, &input::Params)> = Vec::new();
    for t in trajectories {
        let k = t.params.group_key();
        if !firsts.iter().any(|(f, _)| *f == k) {
            firsts.push((k, &t.params));
        }
    }
    firsts.sort_by(|a, b| a.1.order(b.1));
    let keys: Vec<String> = firsts.into_iter().map(|(k, _)| k).collect();
    let eta = settings.eta;
    let mut groups: Vec<GroupResult> = Vec::new();
    let mut summaries = Vec::new();
    let mut vacf_rows: Vec<[f64; 4]> = Vec::new();
    let mut msd_rows: Vec<[f64; 3]> = Vec::new();
    let mut gk_rows: Vec<[f64; 3]> = Vec::new();
    let mut vacf_panels: (Vec<plot::Curve>, Vec<plot::Curve>) = (Vec::new(), Vec::new());
    let mut msd_curves = Vec::new();
    let mut window_rows: Vec<[f64; 6]> = Vec::new();
    let mut window_panels: (Vec<plot::Curve>, Vec<plot::Curve>) = (Vec::new(), Vec::new());
    let mut rotations = Vec::new();
    for (g, key) in keys.iter().enumerate() {
        let members: Vec<&Trajectory> = trajectories
            .iter()
            .filter(|t| &t.params.group_key() == key)
            .collect();
        let p = members[0].params.clone();
        let dt = members[0].dt;
        let l_known = p.box_length.is_finite();
        let eta_known = settings.eta_stated || members.iter().all(|t| t.params.paper_solvent);
        let elongated = p.box_sides.iter().all(|l| l.is_finite());
        let theory_omitted = if !l_known && elongated {
            let [x, y, z] = p.box_sides;
            Some(format!(
                "no theory comparison: the box is {x} × {y} × {z} σ, not a cube; the finite-size theory (Hasimoto) is for a cubic box"
            ))
        } else if !l_known {
            Some(
                "no theory comparison: the input states no box size (give --set box.length=L)"
                    .to_string(),
            )
        } else if !eta_known {
            Some("no theory comparison: the solvent's viscosity is not known (give --eta or --viscosity)".to_string())
        } else {
            None
        };
        let mut warnings = Vec::new();
        let tail_eta = match (settings.options.tail_correction, &theory_omitted) {
            (true, None) => Some(eta),
            (true, Some(why)) => {
                warnings.push(format!(
                    "tail correction not applied: it needs L and η ({})",
                    why.trim_start_matches("no theory comparison: ")
                ));
                None
            }
            (false, _) => None,
        };
        // The window scan (plain estimators against their window), and the windows of this
        // group: the requested ones, or with `auto` the first flat ones.
        let n_min = members.iter().map(|t| t.v[0].len()).min().unwrap_or(0);
        let starts = diffusion::window_starts(dt, 0.25 * dt * n_min as f64);
        let scans: Vec<RunScan> = members
            .iter()
            .map(|t| scan_run(t, &settings.options, &starts))
            .collect();
        // Colloids that share a box are averaged within it first (`per_box`): the group's
        // error then comes from independent boxes, or from the blocks of one box's mean.
        let bx = boxes(&members);
        let gk_values: Vec<&Vec<Option<f64>>> = scans.iter().map(|s| &s.gk).collect();
        let gk_blocks: Vec<&Vec<Vec<f64>>> = scans.iter().map(|s| &s.gk_blocks).collect();
        let msd_values: Vec<&Vec<Option<f64>>> = scans.iter().map(|s| &s.msd).collect();
        let msd_blocks: Vec<&Vec<Vec<f64>>> = scans.iter().map(|s| &s.msd_blocks).collect();
        let gk_scan = combine_scan(&gk_values, &gk_blocks, &starts, &bx);
        let msd_scan = combine_scan(&msd_values, &msd_blocks, &starts, &bx);
        // Flatness from paired samples: the boxes, or the blocks of a single box.
        let nblocks = settings.options.blocks;
        let gk_samples = scan_samples(&gk_values, &gk_blocks, &bx, nblocks);
        let msd_samples = scan_samples(&msd_values, &msd_blocks, &bx, nblocks);
        let gk_i = diffusion::flat_from(&gk_samples, 2.0);
        let msd_i = diffusion::flat_from(&msd_samples, 2.0);
        let (gk_flat, msd_flat) = (gk_i.map(|i| starts[i]), msd_i.map(|i| starts[i]));
        let gk_fall = gk_i.and_then(|i| diffusion::largest_fall(&gk_samples, i));
        let msd_fall = msd_i.and_then(|i| diffusion::largest_fall(&msd_samples, i));
        let mut o = settings.options;
        for (auto, flat, fall, name, value) in [
            (
                o.gk_cutoff_auto,
                gk_flat,
                gk_fall,
                "Green–Kubo",
                &mut o.gk_cutoff,
            ),
            (
                o.msd_t_min_auto,
                msd_flat,
                msd_fall,
                "MSD",
                &mut o.msd_t_min,
            ),
        ] {
            if auto {
                match flat {
                    Some(t) => {
                        *value = t;
                        if let Some(z) = fall.filter(|&z| z < -3.0) {
                            warnings.push(format!(
                                "{name}: a later window lies {:.1}σ below the window chosen from {} τ; the automatic window assumes estimators that approach D from below (a VACF that stays positive past the window), so look at windows.svg",
                                -z,
                                significant(t, 3)
                            ));
                        }
                    }
                    None => warnings.push(format!(
                        "{name}: no window from which the scan rises no further than 2σ (too few runs or too short); used {} τ",
                        significant(*value, 3)
                    )),
                }
            }
        }
        let point = |scan: &[Option<Estimate>], factor: f64| -> Vec<result::WindowPoint> {
            starts
                .iter()
                .zip(scan)
                .map(|(&t, e)| result::WindowPoint {
                    t_start: t,
                    t_end: factor * t,
                    value: e.map(|e| e.value),
                    stderr: e.and_then(|e| e.stderr),
                })
                .collect()
        };
        let window_scan = result::WindowScan {
            green_kubo: point(&gk_scan, 2.0),
            msd: point(&msd_scan, 4.0),
            green_kubo_flat_from: gk_flat,
            msd_flat_from: msd_flat,
            green_kubo_fall_z: gk_fall.filter(|_| o.gk_cutoff_auto),
            msd_fall_z: msd_fall.filter(|_| o.msd_t_min_auto),
        };
        let label = if l_known {
            format!("γ = {}, L = {}", p.gamma, p.box_length)
        } else {
            format!("γ = {}", p.gamma)
        };
        for (k, &t) in starts.iter().enumerate() {
            let get = |e: &Option<Estimate>| {
                (
                    e.map_or(f64::NAN, |e| e.value),
                    e.and_then(|e| e.stderr).unwrap_or(f64::NAN),
                )
            };
            let (a, b) = (get(&gk_scan[k]), get(&msd_scan[k]));
            let t_shown: f64 = format!("{t:.11e}").parse().unwrap_or(t);
            window_rows.push([g as f64, t_shown, a.0, a.1, b.0, b.1]);
        }
        for (panel, scan) in [
            (&mut window_panels.0, &gk_scan),
            (&mut window_panels.1, &msd_scan),
        ] {
            let points: Vec<(f64, f64, f64)> = starts
                .iter()
                .zip(scan.iter())
                .filter_map(|(&t, e)| {
                    let e = (*e)?;
                    Some((t, e.value, e.stderr.unwrap_or(f64::NAN)))
                })
                .collect();
            panel.push(plot::Curve::with_errors(
                label.clone(),
                &points,
                plot::Style::series(g),
            ));
        }
        let results: Vec<RunResult> = members
            .iter()
            .map(|t| analyse_run(t, &o, tail_eta))
            .collect();
        let by_box = |vals: Vec<f64>, blocks: Vec<&[f64]>| combine_boxes(&bx, &vals, &blocks);
        let (gk, gk_from) = by_box(
            results.iter().map(|r| r.gk).collect(),
            results.iter().map(|r| r.gk_blocks.as_slice()).collect(),
        );
        let (msd, msd_from) = by_box(
            results.iter().map(|r| r.msd).collect(),
            results.iter().map(|r| r.msd_blocks.as_slice()).collect(),
        );
        let corrected = if results.iter().all(|r| r.corrected.is_some()) && tail_eta.is_some() {
            let c: Vec<&Estimators> = results
                .iter()
                .filter_map(|r| r.corrected.as_ref())
                .collect();
            let g = by_box(
                c.iter().map(|e| e.gk).collect(),
                c.iter().map(|e| e.gk_blocks.as_slice()).collect(),
            );
            let m = by_box(
                c.iter().map(|e| e.msd).collect(),
                c.iter().map(|e| e.msd_blocks.as_slice()).collect(),
            );
            Some((g, m))
        } else {
            None
        };
        // The drag of a box's colloids together, from the mean of their drag series (each its
        // own force), with its own block error.
        let drag_est = if results.iter().any(|r| r.drag.is_some()) {
            let (values, within): (Vec<f64>, Vec<Option<f64>>) = bx
                .iter()
                .filter_map(|b| {
                    if let [i] = b[..] {
                        return results[i].drag.map(|d| (d.value, d.stderr));
                    }
                    box_drag(&members, b, &settings.options).map(|d| (d.value, d.stderr))
                })
                .unzip();
            Some(combine(&values, &within))
        } else {
            None
        };
        // The centre-of-mass drift of the runs with several colloids (one per run).
        let collectives: Vec<Estimate> = members
            .iter()
            .filter_map(|t| {
                let c = t.collective.as_ref()?;
                let v = [&c.velocity[0][..], &c.velocity[1][..], &c.velocity[2][..]];
                drag(
                    v,
                    None,
                    c.force,
                    t.params.kt,
                    t.dt,
                    settings.options.drag_transient,
                    settings.options.blocks,
                )
            })
            .collect();
        let collective_drag = if collectives.is_empty() {
            None
        } else {
            let values: Vec<f64> = collectives.iter().map(|d| d.value).collect();
            let within: Vec<Option<f64>> = collectives.iter().map(|d| d.stderr).collect();
            let (e, from) = combine(&values, &within);
            Some(MethodEstimate::new(&e, from))
        };
        let (collective_green_kubo, collective_msd) =
            collective_fluctuations(&members, &o, &mut warnings);
        // The windows actually used (the shortest run decides), and a line where they are not
        // the requested ones or an error cannot be estimated.
        let o = &o;
        let (gk_window, gk_as_asked) = diffusion::green_kubo_window(n_min, dt, o.gk_cutoff);
        let run_t = dt * n_min as f64;
        if !gk_as_asked {
            warnings.push(format!(
                "Green–Kubo window [{}, {}] τ does not fit a {} τ run (it needs 4 t_c); used [{}, {}] τ",
                significant(o.gk_cutoff, 3),
                significant(2.0 * o.gk_cutoff, 3),
                significant(run_t, 3),
                significant(gk_window[0], 3),
                significant(gk_window[1], 3)
            ));
        }
        let shortest = results
            .iter()
            .zip(&members)
            .min_by_key(|(_, t)| t.v[0].len())
            .map(|(r, _)| r.msd_fit)
            .unwrap_or(results[0].msd_fit);
        let msd_window = (shortest.2, shortest.3);
        let asked_max = (4.0 * o.msd_t_min).min(run_t / 2.0);
        if (msd_window.0 - o.msd_t_min).abs() > 1.5 * dt
            || (msd_window.1 - asked_max).abs() > 1.5 * dt
        {
            warnings.push(format!(
                "MSD fit window [{}, {}] τ does not fit a {} τ run; used [{}, {}] τ",
                significant(o.msd_t_min, 3),
                significant(4.0 * o.msd_t_min, 3),
                significant(run_t, 3),
                significant(msd_window.0, 3),
                significant(msd_window.1, 3)
            ));
        }
        for (name, e, need) in [
            ("Green–Kubo", &gk, 4.0 * o.gk_cutoff),
            ("MSD", &msd, 8.0 * o.msd_t_min),
        ] {
            if e.stderr.is_none() {
                warnings.push(format!(
                    "no error for D ({name}): one run, and its {} blocks are shorter than {} τ (run {} τ or more, or several seeds)",
                    o.blocks,
                    significant(need, 3),
                    significant(need * o.blocks as f64, 3)
                ));
            }
        }
        let theory_ok = theory_omitted.is_none();
        let hasimoto = theory::hasimoto(p.kt, eta, p.radius, p.box_length);
        let relative = theory::hasimoto_relative(p.kt, eta, p.radius, p.box_length);
        // Effective slip length from the most precise available estimate.
        let best = drag_est.map(|d| d.0).unwrap_or(gk);
        // In marble's frame, as every measured D (the frame factor, not a model of the data).
        let slip_of = |d: f64| {
            theory::slip_length_from_relative_diffusion(p.kt, eta, p.radius, p.box_length, d)
        };
        let slip = slip_of(best.value);
        let slip_range = best
            .stderr
            .filter(|s| s.is_finite() && *s > 0.0 && best.value - s > 0.0)
            .map(|s| {
                [
                    SlipLength::from_value(slip_of(best.value - s)),
                    SlipLength::from_value(slip_of(best.value + s)),
                ]
            });
        let comparisons: Vec<Comparison> = if theory_ok {
            [
                (Method::GreenKubo, Some(gk)),
                (Method::Msd, Some(msd)),
                (Method::Drag, drag_est.map(|d| d.0)),
            ]
            .iter()
            .filter_map(|(m, e)| {
                let e = (*e)?;
                let s = e.stderr?;
                Some(Comparison {
                    method: m.key().into(),
                    deviation_sigma: (e.value - hasimoto) / s,
                    deviation_sigma_relative_frame: (e.value - relative) / s,
                })
            })
            .collect()
        } else {
            Vec::new()
        };
        let radii = |invert: &dyn Fn(f64) -> Option<f64>| RadiusByMethod {
            green_kubo: invert(gk.value),
            msd: invert(msd.value),
            drag: drag_est.and_then(|d| invert(d.0.value)),
        };
        let tail_added = if tail_eta.is_some() {
            let (t0, t1) = (gk_window[0], gk_window[1]);
            (0..=50)
                .map(|k| {
                    theory::vacf_tail_integral(
                        t0 + (t1 - t0) * k as f64 / 50.0,
                        p.box_length,
                        eta,
                        p.density,
                        p.kt,
                        p.radius,
                    )
                })
                .sum::<f64>()
                / 51.0
        } else {
            0.0
        };
        let physics = rotation::Physics {
            kt: p.kt,
            eta,
            radius: p.radius,
            box_length: p.box_length,
        };
        let mut rot = rotation::analyse_group(
            &members,
            &settings.rotation,
            settings.options.blocks,
            physics,
        );
        let free = members
            .iter()
            .filter(|t| rotation::is_free_rotor(t))
            .count();
        let rotor_warning = (free > 0).then(|| {
            format!(
                "no rotational diffusion from {free} of {} run(s): the angular velocity is constant there (no torque on the colloid, as at γ = 0: a free rotor)",
                members.len()
            )
        });
        if !theory_ok {
            // No theory without L and η: the measured D_r only.
            if let Some(r) = rot.as_mut() {
                r.slip_length = None;
                let t = &mut r.result.theory;
                t.no_slip = f64::NAN;
                t.no_slip_unbounded = f64::NAN;
                t.box_correction = f64::NAN;
                t.eta = f64::NAN;
            }
        }
        // The VACFs' long-time tails against mode-coupling theory (with η: where the theory
        // is known; the rotational one not for a free rotor, whose C_ω stays 1).
        let vacf_tails = if theory_ok {
            let cvs: Vec<&[f64]> = results.iter().map(|r| &r.cv[..]).collect();
            let cws: Option<Vec<&[f64]>> = (free == 0)
                .then(|| results.iter().map(|r| r.cw.as_deref()).collect())
                .flatten();
            tails_against_theory(
                dt,
                &cvs,
                cws.as_deref(),
                &|t| theory::translational_tail(p.mass, p.density, eta, gk.value, t),
                &|t| theory::rotational_tail(p.inertia, p.density, eta, t),
            )
        } else {
            Vec::new()
        };
        groups.push(GroupResult {
            inputs: members.iter().map(|t| t.source.clone()).collect(),
            params: GroupParams {
                gamma: p.gamma,
                box_length: p.box_length,
                box_lengths: (p.box_length.is_nan() && p.box_sides.iter().all(|l| l.is_finite()))
                    .then_some(p.box_sides),
                radius: p.radius,
                kt: p.kt,
                mass: p.mass,
                inertia: p.inertia,
                density: p.density,
                coupling: p.coupling.clone(),
                external_force: p.external_force,
                frame_dt: dt,
            },
            diffusion: Diffusion {
                green_kubo: MethodEstimate::new(&gk, gk_from),
                msd: MethodEstimate::new(&msd, msd_from),
                drag: drag_est.map(|(d, from)| MethodEstimate::new(&d, from)),
                green_kubo_corrected: corrected.map(|(g, _)| MethodEstimate::new(&g.0, g.1)),
                msd_corrected: corrected.map(|(_, m)| MethodEstimate::new(&m.0, m.1)),
            },
            hasimoto: theory_ok.then(|| Hasimoto {
                value: hasimoto,
                eta,
                eta_source: settings.eta_source.clone(),
                next_term: theory::hasimoto_with_next_term(p.kt, eta, p.radius, p.box_length),
                relative_frame: relative,
                volume_fraction: theory::volume_fraction(p.radius, p.box_length),
                full_slip: theory::diffusion_with_slip(
                    p.kt,
                    eta,
                    p.radius,
                    p.box_length,
                    f64::INFINITY,
                ),
            }),
            comparison_with_hasimoto: comparisons,
            slip_length: theory_ok.then(|| SlipLength::from_value(slip)),
            slip_length_range: slip_range.filter(|_| theory_ok),
            hydrodynamic_radius: theory_ok
                .then(|| radii(&|d: f64| theory::hydrodynamic_radius(p.kt, eta, p.box_length, d))),
            hydrodynamic_radius_relative_frame: theory_ok.then(|| {
                radii(&|d: f64| theory::hydrodynamic_radius_relative(p.kt, eta, p.box_length, d))
            }),
            theory_omitted,
            rotational_diffusion_no_slip: if theory_ok {
                theory::rotational_diffusion(p.kt, eta, p.radius, p.box_length, 0.0)
            } else {
                f64::NAN
            },
            diffusion_rotational: rot.as_ref().map(|r| r.result.clone()),
            slip_length_rotational: rot.as_ref().and_then(|r| r.slip_length.clone()),
            msd_fit: MsdFitWindow {
                t_min: msd_window.0,
                t_max: msd_window.1,
            },
            green_kubo_window: gk_window,
            green_kubo_tail_added: tail_added,
            window_scan: Some(window_scan),
            vacf_tails,
            collective_drag,
            collective_green_kubo,
            collective_msd,
            warnings: warnings.into_iter().chain(rotor_warning).collect(),
        });
        summaries.push(GroupSummary {
            gamma: p.gamma,
            box_length: p.box_length,
            gk,
            msd,
            drag: drag_est.map(|d| d.0),
        });
        // Curves averaged over the group's runs.
        let cv = mean_curve(&results.iter().map(|r| &r.cv).collect::<Vec<_>>());
        let cws: Vec<&Vec<f64>> = results.iter().filter_map(|r| r.cw.as_ref()).collect();
        let cw = if cws.len() == results.len() {
            mean_curve(&cws)
        } else {
            vec![f64::NAN; cv.len()]
        };
        let msd_c = mean_curve(&results.iter().map(|r| &r.msd_curve).collect::<Vec<_>>());
        let d_run = mean_curve(&results.iter().map(|r| &r.d_running).collect::<Vec<_>>());
        let (t, cvr) = rows(dt, &cv);
        let (_, cwr) = rows(dt, &cw);
        for k in 0..t.len() {
            vacf_rows.push([g as f64, t[k], cvr[k], cwr[k]]);
        }
        let (t, m) = rows(dt, &msd_c);
        for k in 0..t.len() {
            msd_rows.push([g as f64, t[k], m[k]]);
        }
        let (t, d) = rows(dt, &d_run);
        for k in 0..t.len() {
            gk_rows.push([g as f64, t[k], d[k]]);
        }
        rotations.push((label.clone(), rot));
        let half = cv.len() / 2;
        let style = plot::Style::series(g);
        vacf_panels.0.push(plot::Curve::with_errors(
            label.clone(),
            &binned_mean(
                dt,
                &results.iter().map(|r| &r.cv[..]).collect::<Vec<_>>(),
                half,
            ),
            style,
        ));
        if cws.len() == results.len() && cw.iter().all(|x| x.is_finite()) {
            vacf_panels.1.push(plot::Curve::with_errors(
                label.clone(),
                &binned_mean(dt, &cws.iter().map(|c| &c[..]).collect::<Vec<_>>(), half),
                style,
            ));
        }
        if g == 0 {
            let ts: Vec<f64> = (0..=80)
                .map(|k| 10f64.powf(-2.0 + 6.0 * k as f64 / 80.0))
                .collect();
            let rho_m = p.density;
            let eta_text = format!("η = {} m/(στ)", significant(eta, 3));
            vacf_panels.0.push(plot::Curve::new(
                format!(
                    "t^(−3/2) tail (Alder–Wainwright), {label}: {eta_text}, D = {} σ²/τ",
                    significant(gk.value, 3)
                ),
                ts.iter()
                    .map(|&t| {
                        (
                            t,
                            theory::translational_tail(p.mass, rho_m, eta, gk.value, t),
                        )
                    })
                    .collect(),
                plot::Style::theory(1),
            ));
            vacf_panels.1.push(plot::Curve::new(
                format!("t^(−5/2) tail (no slip), {label}: {eta_text}"),
                ts.iter()
                    .map(|&t| (t, theory::rotational_tail(p.inertia, rho_m, eta, t)))
                    .collect(),
                plot::Style::theory(1),
            ));
        }
        // The MSD to twice the fit window's end, 40 points with the spread between runs; the
        // fit over its window only.
        let fit = results[0].msd_fit;
        let tmax = (dt * (msd_c.len() / 2) as f64).min(fit.3 * 2.0);
        let n_shown = ((tmax / dt) as usize + 1).min(msd_c.len());
        let stride = (n_shown / 40).max(1);
        let runs_msd: Vec<&Vec<f64>> = results.iter().map(|r| &r.msd_curve).collect();
        let shown: Vec<(f64, f64, f64)> = (0..n_shown)
            .step_by(stride)
            .map(|k| {
                let vals: Vec<f64> = runs_msd.iter().map(|m| m[k]).collect();
                (k as f64 * dt, msd_c[k], spread(&vals))
            })
            .collect();
        msd_curves.push(plot::Curve::with_errors(label.clone(), &shown, style));
        // The group's slope through the group's mean curve over the window (one run's
        // intercept where the window has no frame).
        let (k0, k1) = (
            ((fit.2 / dt).round() as usize).min(msd_c.len()),
            ((fit.3 / dt).round() as usize + 1).min(msd_c.len()),
        );
        let intercept = if k1 > k0 {
            let n = (k1 - k0) as f64;
            let mean_m = msd_c[k0..k1].iter().sum::<f64>() / n;
            let mean_t = (k0..k1).map(|k| k as f64 * dt).sum::<f64>() / n;
            mean_m - 6.0 * msd.value * mean_t
        } else {
            fit.1
        };
        msd_curves.push(plot::Curve::new(
            format!(
                "{label}: fit over [{}, {}] τ, D = {} σ²/τ",
                plot::number(fit.2),
                plot::number(fit.3),
                with_error(msd.value, msd.stderr)
            ),
            vec![
                (fit.2, intercept + 6.0 * msd.value * fit.2),
                (fit.3, intercept + 6.0 * msd.value * fit.3),
            ],
            plot::Style::series_line(g, plot::Dash::Solid),
        ));
    }
    // Tables, with their units and the parameters they were made with.
    let params = serde_json::json!({
        "groups": groups
            .iter()
            .enumerate()
            .map(|(g, r)| serde_json::json!({"group": g, "inputs": r.inputs, "params": r.params}))
            .collect::<Vec<_>>(),
        "eta": eta,
        "eta_source": settings.eta_source,
        "msd_t_min": settings.options.msd_t_min,
        "gk_cutoff": settings.options.gk_cutoff,
        "blocks": settings.options.blocks,
    });
    let meta = |what: &str, units: &[(&str, &str)]| table::Meta::new(what, units, params.clone());
    let col = |rows: &[[f64; 4]], k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    let col3 = |rows: &[[f64; 3]], k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    table::write_table(
        out,
        "vacf",
        &[
            ("group", group_column(&col(&vacf_rows, 0))),
            ("t", col(&vacf_rows, 1).into()),
            ("cv", col(&vacf_rows, 2).into()),
            ("cw", col(&vacf_rows, 3).into()),
        ],
        &meta(
            "normalised velocity (cv) and angular-velocity (cw) autocorrelations of the colloid against the lag t, per group",
            &[("group", "-"), ("t", "τ"), ("cv", "-"), ("cw", "-")],
        ),
    )?;
    table::write_table(
        out,
        "msd",
        &[
            ("group", group_column(&col3(&msd_rows, 0))),
            ("t", col3(&msd_rows, 1).into()),
            ("msd", col3(&msd_rows, 2).into()),
        ],
        &meta(
            "mean squared displacement of the colloid against the lag t, per group",
            &[("group", "-"), ("t", "τ"), ("msd", "σ²")],
        ),
    )?;
    table::write_table(
        out,
        "green_kubo",
        &[
            ("group", group_column(&col3(&gk_rows, 0))),
            ("t", col3(&gk_rows, 1).into()),
            ("d_running", col3(&gk_rows, 2).into()),
        ],
        &meta(
            "running Green-Kubo integral (1/3)∫<v(0)·v(t)>dt of the colloid up to t, per group",
            &[("group", "-"), ("t", "τ"), ("d_running", "σ²/τ")],
        ),
    )?;
    let num = |f: &dyn Fn(&GroupSummary) -> f64| summaries.iter().map(f).collect::<Vec<f64>>();
    let or_nan = |e: Option<f64>| e.unwrap_or(f64::NAN);
    let d = "σ²/τ";
    let per_group = |f: &dyn Fn(&GroupResult) -> f64| groups.iter().map(f).collect::<Vec<f64>>();
    let rot = |f: &dyn Fn(&DiffusionRotational) -> f64| {
        per_group(&|g| g.diffusion_rotational.as_ref().map_or(f64::NAN, f))
    };
    table::write_table(
        out,
        "summary",
        &[
            (
                "inputs",
                table::Values::Str(groups.iter().map(|g| g.inputs.join(";")).collect()),
            ),
            (
                "group",
                table::Values::I64((0..summaries.len() as i64).collect()),
            ),
            ("gamma", num(&|s| s.gamma).into()),
            ("box_length", num(&|s| s.box_length).into()),
            ("d_green_kubo", num(&|s| s.gk.value).into()),
            ("d_green_kubo_stderr", num(&|s| or_nan(s.gk.stderr)).into()),
            ("d_msd", num(&|s| s.msd.value).into()),
            ("d_msd_stderr", num(&|s| or_nan(s.msd.stderr)).into()),
            (
                "d_drag",
                num(&|s| s.drag.map(|d| d.value).unwrap_or(f64::NAN)).into(),
            ),
            (
                "d_drag_stderr",
                num(&|s| or_nan(s.drag.and_then(|d| d.stderr))).into(),
            ),
            (
                "d_hasimoto",
                per_group(&|g| g.hasimoto.as_ref().map_or(f64::NAN, |h| h.value)).into(),
            ),
            (
                "d_hasimoto_relative_frame",
                per_group(&|g| g.hasimoto.as_ref().map_or(f64::NAN, |h| h.relative_frame)).into(),
            ),
            ("d_r_green_kubo", rot(&|r| r.green_kubo.value).into()),
            (
                "d_r_green_kubo_stderr",
                rot(&|r| or_nan(r.green_kubo.stderr)).into(),
            ),
            (
                "d_r_orientation",
                rot(&|r| r.orientation.as_ref().map_or(f64::NAN, |e| e.value)).into(),
            ),
            (
                "d_r_orientation_stderr",
                rot(&|r| or_nan(r.orientation.as_ref().and_then(|e| e.stderr))).into(),
            ),
            ("d_r_no_slip", rot(&|r| r.theory.no_slip).into()),
            (
                "slip_length",
                per_group(&|g| or_nan(g.slip_length.and_then(|b| b.finite()))).into(),
            ),
            (
                "slip_length_low",
                per_group(&|g| or_nan(g.slip_length_range.and_then(|r| r[0].finite()))).into(),
            ),
            (
                "slip_length_high",
                per_group(&|g| or_nan(g.slip_length_range.and_then(|r| r[1].finite()))).into(),
            ),
            (
                "slip_length_rotational",
                per_group(&|g| g.slip_length_rotational.as_ref().map_or(f64::NAN, |b| b.value))
                    .into(),
            ),
            (
                "slip_length_rotational_stderr",
                per_group(&|g| or_nan(g.slip_length_rotational.as_ref().and_then(|b| b.stderr)))
                    .into(),
            ),
        ],
        &meta(
            "per group: its inputs, γ, L, the translational D by Green-Kubo, MSD and drag with standard errors (NaN: not measured) and Hasimoto's, the rotational D_r by Green-Kubo and orientation with the no-slip value in the box, and the slip lengths from translation (with those of D ∓ its error) and from rotation (NaN: infinite or not known)",
            &[
                ("inputs", "-"),
                ("group", "-"),
                ("gamma", "m/τ"),
                ("box_length", "σ"),
                ("d_green_kubo", d),
                ("d_green_kubo_stderr", d),
                ("d_msd", d),
                ("d_msd_stderr", d),
                ("d_drag", d),
                ("d_drag_stderr", d),
                ("d_hasimoto", d),
                ("d_hasimoto_relative_frame", d),
                ("d_r_green_kubo", "1/τ"),
                ("d_r_green_kubo_stderr", "1/τ"),
                ("d_r_orientation", "1/τ"),
                ("d_r_orientation_stderr", "1/τ"),
                ("d_r_no_slip", "1/τ"),
                ("slip_length", "σ"),
                ("slip_length_low", "σ"),
                ("slip_length_high", "σ"),
                ("slip_length_rotational", "σ"),
                ("slip_length_rotational_stderr", "σ"),
            ],
        ),
    )?;
    let col6 = |k: usize| window_rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    table::write_table(
        out,
        "windows",
        &[
            ("group", group_column(&col6(0))),
            ("t_start", col6(1).into()),
            ("d_green_kubo", col6(2).into()),
            ("d_green_kubo_stderr", col6(3).into()),
            ("d_msd", col6(4).into()),
            ("d_msd_stderr", col6(5).into()),
        ],
        &meta(
            "window scan: D by Green-Kubo over [t_start, 2 t_start] and by the MSD slope over [t_start, 4 t_start], per group",
            &[
                ("group", "-"),
                ("t_start", "τ"),
                ("d_green_kubo", d),
                ("d_green_kubo_stderr", d),
                ("d_msd", d),
                ("d_msd_stderr", d),
            ],
        ),
    )?;
    // Figures.
    use plot::{Figure, Panel, Scale};
    let mut gk_panel = Panel::new(
        "window start t / τ",
        "D / (σ²/τ)",
        (Scale::Log, Scale::Linear),
        window_panels.0,
    );
    gk_panel.subtitle = "Green–Kubo: the running integral averaged over [t, 2t]".into();
    let mut msd_panel = Panel::new(
        "window start t / τ",
        "D / (σ²/τ)",
        (Scale::Log, Scale::Linear),
        window_panels.1,
    );
    msd_panel.subtitle = "MSD: slope/6 of a straight line over [t, 4t]".into();
    plot::write(
        &out.join("windows.svg"),
        &Figure {
            title: "Plain estimators against their window".into(),
            panels: vec![gk_panel, msd_panel],
        },
    )?;
    let mut cv_panel = Panel::new(
        "t / τ",
        "C_v(t) = ⟨v(0)·v(t)⟩ / ⟨v²⟩",
        (Scale::Log, Scale::Log),
        vacf_panels.0,
    );
    cv_panel.quantity = "C_v".into();
    let mut cw_panel = Panel::new(
        "t / τ",
        "C_ω(t) = ⟨ω(0)·ω(t)⟩ / ⟨ω²⟩",
        (Scale::Log, Scale::Log),
        vacf_panels.1,
    );
    cw_panel.quantity = "C_ω".into();
    // The rotational panel only where some input has the angular velocity.
    let rotational_data = cw_panel
        .curves
        .iter()
        .any(|c| matches!(c.style.draw, plot::Draw::Markers(_)));
    let mut panels = vec![cv_panel];
    if rotational_data {
        panels.push(cw_panel);
    }
    plot::write(
        &out.join("vacf.svg"),
        &Figure {
            title: "Velocity autocorrelation of the colloid (paper Fig. 2)".into(),
            panels,
        },
    )?;
    plot::write(
        &out.join("msd.svg"),
        &Figure {
            title: "Mean squared displacement (paper Fig. 3)".into(),
            panels: vec![Panel::new(
                "t / τ",
                "⟨Δr²⟩ / σ²",
                (Scale::Linear, Scale::Linear),
                msd_curves,
            )],
        },
    )?;
    let theory_curves = groups.iter().all(|g| g.hasimoto.is_some());
    if let Some(g) = groups.first() {
        figures_across_groups(out, &summaries, &g.params, theory_curves.then_some(eta))?;
    }
    let rotation_outputs: Vec<(String, Option<&rotation::GroupRotation>)> = rotations
        .iter()
        .map(|(l, r)| (l.clone(), r.as_ref()))
        .collect();
    rotation::write_outputs(out, &rotation_outputs, &params)?;
    let result = AnalysisResult {
        groups,
        settings: AnalysisSettings {
            eta,
            eta_source: settings.eta_source.clone(),
            msd_t_min: settings.options.msd_t_min,
            gk_cutoff: settings.options.gk_cutoff,
            drag_transient: settings.options.drag_transient,
            blocks: settings.options.blocks,
            tail_correction: settings.options.tail_correction,
            gk_cutoff_auto: settings.options.gk_cutoff_auto,
            msd_t_min_auto: settings.options.msd_t_min_auto,
            rotation_gk_cutoff: settings.rotation.gk_cutoff,
            rotation_t_min: settings.rotation.t_min,
        },
    };
    result.write(&out.join("analysis.json"))?;
    Ok(result)
}

/// The figures across the groups of an analysis result, into `out`: D against γ (paper Fig. 4)
/// and against 1/L (Fig. 5), with Hasimoto's curves at the result's η when every group has its
/// theory — for a result merged from parts ([`AnalysisResult::merge`]), whose own analyses
/// each drew only their groups. Nothing is drawn without groups.
///
/// # Errors
/// A figure cannot be written.
pub fn figures_of(out: &Path, a: &AnalysisResult) -> Result<(), String> {
    let Some(first) = a.groups.first() else {
        return Ok(());
    };
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let estimate = |m: &result::MethodEstimate| Estimate {
        value: m.value,
        stderr: m.stderr,
    };
    let summaries: Vec<GroupSummary> = a
        .groups
        .iter()
        .map(|g| GroupSummary {
            gamma: g.params.gamma,
            box_length: g.params.box_length,
            gk: estimate(&g.diffusion.green_kubo),
            msd: estimate(&g.diffusion.msd),
            drag: g.diffusion.drag.as_ref().map(estimate),
        })
        .collect();
    let theory = a.groups.iter().all(|g| g.hasimoto.is_some());
    figures_across_groups(
        out,
        &summaries,
        &first.params,
        theory.then_some(a.settings.eta),
    )
}

/// A method's D at each x, with its error, in the method's style, shifted `dx` pixels.
fn method_series(m: Method, label: &str, pts: Vec<(f64, Estimate)>, dx: i32) -> plot::Curve {
    let pts: Vec<(f64, f64, f64)> = pts
        .into_iter()
        .map(|(x, e)| (x, e.value, e.stderr.unwrap_or(f64::NAN)))
        .collect();
    plot::Curve::with_errors(label, &pts, plot::Style::method(m)).shifted(dx)
}

/// The legend names of the three methods, the same in every figure.
const GK_LABEL: &str = "Green–Kubo (VACF)";
const MSD_LABEL: &str = "MSD";
const DRAG_LABEL: &str = "constant force (drag)";

/// Fig. 4 (D against γ) and Fig. 5 (D against 1/L) when the groups differ in γ or L; theory
/// curves only with a viscosity (`eta`: every group's L and η known).
fn figures_across_groups(
    out: &Path,
    s: &[GroupSummary],
    p: &GroupParams,
    eta: Option<f64>,
) -> Result<(), String> {
    let mut gammas: Vec<f64> = s.iter().map(|g| g.gamma).collect();
    gammas.sort_by(f64::total_cmp);
    gammas.dedup();
    let mut lengths: Vec<f64> = s
        .iter()
        .map(|g| g.box_length)
        .filter(|l| l.is_finite())
        .collect();
    lengths.sort_by(f64::total_cmp);
    lengths.dedup();
    if gammas.len() > 1 {
        // At the most common box size (all groups when no input states its box).
        let l = lengths
            .iter()
            .max_by_key(|l| s.iter().filter(|g| g.box_length == **l).count())
            .copied()
            .unwrap_or(f64::NAN);
        let at: Vec<&GroupSummary> = s
            .iter()
            .filter(|g| g.box_length == l || (l.is_nan() && g.box_length.is_nan()))
            .collect();
        let errors = vec![
            method_series(
                Method::GreenKubo,
                GK_LABEL,
                at.iter().map(|g| (g.gamma, g.gk)).collect(),
                -7,
            ),
            method_series(
                Method::Msd,
                MSD_LABEL,
                at.iter().map(|g| (g.gamma, g.msd)).collect(),
                7,
            ),
            method_series(
                Method::Drag,
                DRAG_LABEL,
                at.iter()
                    .filter_map(|g| g.drag.map(|d| (g.gamma, d)))
                    .collect(),
                0,
            ),
        ];
        // γ on a log axis, γ = 0 left of the decades; a linear one if some γ < 0.
        let positive: Vec<f64> = gammas.iter().copied().filter(|g| *g > 0.0).collect();
        let x_scale = if gammas.iter().any(|g| *g < 0.0) || positive.is_empty() {
            plot::Scale::Linear
        } else if gammas.contains(&0.0) {
            plot::Scale::LogWithZero
        } else {
            plot::Scale::Log
        };
        // Theory lines across the γ axis.
        let (x0, x1) = match x_scale {
            plot::Scale::Log => (positive[0] / 2.0, 2.0 * gammas.last().unwrap()),
            plot::Scale::LogWithZero => (0.0, 2.0 * gammas.last().unwrap()),
            plot::Scale::Linear => (gammas[0], *gammas.last().unwrap()),
        };
        let params = |eta: f64| {
            format!(
                "η = {} m/(στ), R = {} σ, L = {l} σ",
                significant(eta, 3),
                p.radius
            )
        };
        let curves = match eta.filter(|_| l.is_finite()) {
            None => Vec::new(),
            Some(eta) => {
                let no_slip = theory::hasimoto(p.kt, eta, p.radius, l);
                let no_slip_rel = theory::hasimoto_relative(p.kt, eta, p.radius, l);
                // Perfect slip in the same frame as the data (the conversion holds for any
                // surface).
                let full = theory::diffusion_with_slip(p.kt, eta, p.radius, l, f64::INFINITY)
                    * no_slip_rel
                    / no_slip;
                vec![
                    plot::Curve::new(
                        format!("no slip, Hasimoto Eq. 22: {}", params(eta)),
                        vec![(x0, no_slip), (x1, no_slip)],
                        plot::Style::theory(0),
                    ),
                    plot::Curve::new(
                        "no slip relative to the solvent, ÷ (1 − φ)²",
                        vec![(x0, no_slip_rel), (x1, no_slip_rel)],
                        plot::Style::theory(1),
                    ),
                    plot::Curve::new(
                        "perfect slip (b = ∞) relative to the solvent, ÷ (1 − φ)², same η, R, L",
                        vec![(x0, full), (x1, full)],
                        plot::Style::theory(2),
                    ),
                ]
            }
        };
        let title = if l.is_finite() {
            format!("Colloid diffusion against surface friction, L = {l} σ (paper Fig. 4)")
        } else {
            "Colloid diffusion against surface friction (paper Fig. 4)".to_string()
        };
        let mut all = curves;
        all.extend(errors);
        plot::write(
            &out.join("diffusion_vs_gamma.svg"),
            &plot::Figure {
                title,
                panels: vec![plot::Panel::new(
                    "γ / (m/τ)",
                    "D / (σ²/τ)",
                    (x_scale, plot::Scale::Linear),
                    all,
                )],
            },
        )?;
    }
    if lengths.len() > 1 {
        let g0 = *gammas
            .iter()
            .max_by_key(|g| s.iter().filter(|x| x.gamma == **g).count())
            .unwrap();
        let at: Vec<&GroupSummary> = s
            .iter()
            .filter(|g| g.gamma == g0 && g.box_length.is_finite())
            .collect();
        let errors = vec![
            method_series(
                Method::GreenKubo,
                GK_LABEL,
                at.iter().map(|g| (1.0 / g.box_length, g.gk)).collect(),
                -7,
            ),
            method_series(
                Method::Msd,
                MSD_LABEL,
                at.iter().map(|g| (1.0 / g.box_length, g.msd)).collect(),
                7,
            ),
            method_series(
                Method::Drag,
                DRAG_LABEL,
                at.iter()
                    .filter_map(|g| g.drag.map(|d| (1.0 / g.box_length, d)))
                    .collect(),
                0,
            ),
        ];
        let (a, b) = (1.0 / lengths.last().unwrap() * 0.8, 1.0 / lengths[0] * 1.1);
        let curves = match eta {
            None => Vec::new(),
            Some(eta) => {
                let curve: Vec<(f64, f64)> = (0..50)
                    .map(|k| a + (b - a) * k as f64 / 49.0)
                    .map(|x| (x, theory::hasimoto(p.kt, eta, p.radius, 1.0 / x)))
                    .collect();
                let relative: Vec<(f64, f64)> = curve
                    .iter()
                    .map(|&(x, _)| (x, theory::hasimoto_relative(p.kt, eta, p.radius, 1.0 / x)))
                    .collect();
                vec![
                    plot::Curve::new(
                        format!(
                            "Hasimoto, Eq. 22: η = {} m/(στ), R = {} σ",
                            significant(eta, 3),
                            p.radius
                        ),
                        curve,
                        plot::Style::theory(0),
                    ),
                    plot::Curve::new(
                        "Eq. 22 relative to the solvent, ÷ (1 − φ)²",
                        relative,
                        plot::Style::theory(1),
                    ),
                ]
            }
        };
        let mut all = curves;
        all.extend(errors);
        plot::write(
            &out.join("diffusion_vs_box.svg"),
            &plot::Figure {
                title: format!("Finite-size effect, γ = {g0} m/τ (paper Fig. 5)"),
                panels: vec![plot::Panel::new(
                    "1/L / σ⁻¹",
                    "D / (σ²/τ)",
                    (plot::Scale::Linear, plot::Scale::Linear),
                    all,
                )],
            },
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::tests::ou;
    use crate::input::{Collective, Params};

    /// The tail windows double from 2.5 τ and end within half the run and by 80 τ; in each, a run's ratio
    /// is its VACF's sum over the theory's (curves c·tail give c, whatever the tail), and the
    /// runs' ratios give the mean and its standard error |c₁ − c₂|/2 for two runs; a window
    /// with no theory (no rotational VACF) is None.
    #[test]
    fn vacf_tails_are_the_ratio_of_sums_over_doubling_windows() {
        assert_eq!(tail_windows(19.9), vec![[2.5, 5.0], [5.0, 10.0]]);
        assert_eq!(tail_windows(20.0).len(), 3);
        assert_eq!(tail_windows(1500.0).last(), Some(&[40.0, 80.0]));
        let dt = 0.1;
        let tail = |t: f64| (t + 0.5).powf(-1.5);
        // 600 frames: half the run is 30 τ, so the windows 2.5–5, 5–10, 10–20.
        let curve = |c: f64, wiggle: f64| -> Vec<f64> {
            (0..600)
                .map(|k| {
                    let t = k as f64 * dt;
                    c * tail(t) * (1.0 + wiggle * (7.0 * t).sin())
                })
                .collect()
        };
        let (a, b) = (curve(0.8, 0.0), curve(1.2, 0.0));
        let w = tails_against_theory(dt, &[&a, &b], None, &tail, &tail);
        assert_eq!(w.len(), 3);
        for x in &w {
            let t = x.translational.as_ref().unwrap();
            assert!((t.value - 1.0).abs() < 1e-12, "{t:?}");
            assert!((t.stderr.unwrap() - 0.2).abs() < 1e-12, "{t:?}");
            assert!(x.rotational.is_none());
        }
        // Against a tail it does not follow, the ratio is that of the sums, not of the means
        // of the pointwise ratios: checked against the sums written out for 5–10 τ.
        let other = |t: f64| t.powf(-2.5);
        let c = curve(1.0, 0.3);
        let w = tails_against_theory(dt, &[&c], Some(&[&c]), &tail, &other);
        let ks = 50..100;
        let expect =
            ks.clone().map(|k| c[k]).sum::<f64>() / ks.map(|k| other(k as f64 * dt)).sum::<f64>();
        let r = w[1].rotational.as_ref().unwrap();
        assert!((r.value - expect).abs() < 1e-12 * expect, "{r:?} {expect}");
        assert_eq!(r.stderr, None);
    }

    /// The figures across groups of a merged result, drawn from the result alone (no
    /// trajectory): D against γ from the groups in the main box and D against 1/L from the
    /// boxes at one γ, both with Hasimoto's curves; nothing without groups.
    #[test]
    fn figures_of_a_merged_result_show_every_group() {
        use crate::result::tests::{group, settings};
        let out = std::env::temp_dir().join(format!("marble-figures-of-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let parts: Vec<AnalysisResult> = [(0.0, 20.0), (5.0, 20.0), (20.0, 20.0), (5.0, 11.0)]
            .iter()
            .map(|&(g, l)| AnalysisResult {
                groups: vec![group(
                    g,
                    l,
                    (0.02, 0.001),
                    (0.021, 0.001),
                    Some((0.019, 0.001)),
                )],
                settings: settings(),
            })
            .collect();
        let merged = AnalysisResult::merge(&parts).unwrap();
        figures_of(&out, &merged).unwrap();
        let gamma = std::fs::read_to_string(out.join("diffusion_vs_gamma.svg")).unwrap();
        let boxes = std::fs::read_to_string(out.join("diffusion_vs_box.svg")).unwrap();
        assert!(
            gamma.contains("Hasimoto"),
            "theory curves with the result's η"
        );
        assert!(boxes.contains("Hasimoto"));
        // Nothing to draw without groups.
        let empty = out.join("empty");
        figures_of(
            &empty,
            &AnalysisResult {
                groups: Vec::new(),
                settings: settings(),
            },
        )
        .unwrap();
        assert!(!empty.join("diffusion_vs_gamma.svg").exists());
        std::fs::remove_dir_all(&out).unwrap();
    }

    /// A run of `n` colloids of one mass whose velocities are v_k = c + w_k: c an
    /// Ornstein–Uhlenbeck velocity common to all (D_c = s_c τ) and w_k independent ones
    /// (D_w = s_w τ each), with a drift `drift` along x added to every colloid; only the
    /// centre of mass is stored (`Trajectory::collective`), as `input::load_all` does.
    fn run_of(
        n: usize,
        frames: usize,
        dt: f64,
        s_c: f64,
        s_w: f64,
        drift: f64,
        seed: u64,
    ) -> Trajectory {
        let tau = 2.0;
        let (vc, rc) = ou(frames, dt, tau, s_c, 1_000 * seed);
        let mut velocity = vc.clone();
        let mut position = rc.clone();
        for k in 0..n {
            let (vw, rw) = ou(frames, dt, tau, s_w, 1_000 * seed + 1 + k as u64);
            for a in 0..3 {
                for i in 0..frames {
                    velocity[a][i] += vw[a][i] / n as f64;
                    position[a][i] += rw[a][i] / n as f64;
                }
            }
        }
        if drift != 0.0 {
            // Twice the motion across the drive: only the component along F̂ is the drift's.
            for a in 1..3 {
                velocity[a].iter_mut().for_each(|x| *x *= 2.0);
                position[a].iter_mut().for_each(|x| *x *= 2.0);
            }
        }
        for i in 0..frames {
            velocity[0][i] += drift;
            position[0][i] += drift * dt * i as f64;
        }
        let zero = || [vec![0.0; frames], vec![0.0; frames], vec![0.0; frames]];
        Trajectory {
            source: format!("synthetic {seed}"),
            params: Params {
                gamma: 1.0,
                box_length: 1e6,
                box_sides: [1e6; 3],
                radius: 1.0,
                kt: 1.0,
                mass: 1.0,
                inertia: 1.0,
                density: 1.0,
                coupling: "tunable-slip".into(),
                external_force: [0.0; 3],
                paper_solvent: true,
                lattice: [1; 3],
                colloids: n as u64,
                colloid: None,
                listed: false,
            },
            dt,
            t: (0..frames).map(|i| i as f64 * dt).collect(),
            r: zero(),
            v: zero(),
            w: None,
            q: None,
            phi: None,
            f: None,
            u: None,
            warnings: Vec::new(),
            collective: Some(Collective {
                velocity,
                position,
                force: if drift != 0.0 {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0; 3]
                },
                colloids: n,
                equal_masses: true,
                equal_forces: true,
            }),
            shared_box: None,
        }
    }

    /// The error of the mean over colloids that share a box: with block values
    /// b_{k,j} = c_j + w_{k,j} (c common to the box's K = 8 colloids, variance s_c² = 1; w each
    /// colloid's own, s_w² = 1; J = 5 blocks), the box's colloid mean has variance
    /// (s_c² + s_w²/K)/J = 0.225, which the mean square of `per_box`'s error recovers over
    /// 4000 boxes within 5 % (its expected spread, √(2/4)/√4000 relative, is 1.1 %), while the
    /// error from the colloids' scatter, as if they were independent, recovers only
    /// s_w²/(K J) = 0.025. A box of one member keeps its own error; colloids of no shared box
    /// are each their own box.
    #[test]
    fn colloids_sharing_a_box_are_averaged_within_it_before_their_error_is_taken() {
        let mut g = marble_core::philox::PhiloxRng::seeded(11);
        let (k, j, n) = (8, 5, 4000);
        let (mut shared, mut naive, mut sq_dev) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let c: Vec<f64> = (0..j).map(|_| g.gaussian()).collect();
            let blocks: Vec<Vec<f64>> = (0..k)
                .map(|_| c.iter().map(|c| c + g.gaussian()).collect())
                .collect();
            let values: Vec<f64> = blocks
                .iter()
                .map(|b| b.iter().sum::<f64>() / j as f64)
                .collect();
            let within: Vec<Option<f64>> = blocks.iter().map(|b| block_error(b)).collect();
            let refs: Vec<&[f64]> = blocks.iter().map(|b| b.as_slice()).collect();
            let (v, e) = per_box(&[(0..k).collect()], &values, &refs, &within);
            shared += e[0].unwrap().powi(2) / n as f64;
            sq_dev += v[0].powi(2) / n as f64;
            naive += mean_and_stderr(&values).stderr.unwrap().powi(2) / n as f64;
        }
        let exact = (1.0 + 1.0 / k as f64) / j as f64;
        println!(
            "per box {shared}, squared deviation {sq_dev}, colloid scatter {naive}; exact {exact}"
        );
        assert!((shared / exact - 1.0).abs() < 0.05, "{shared} vs {exact}");
        assert!((sq_dev / exact - 1.0).abs() < 0.08, "{sq_dev} vs {exact}");
        assert!(naive < 0.2 * exact, "{naive}");
        let (v, e) = per_box(
            &[vec![0], vec![1]],
            &[1.0, 2.0],
            &[&[], &[]],
            &[Some(0.5), None],
        );
        assert_eq!((v, e), (vec![1.0, 2.0], vec![Some(0.5), None]));
    }

    /// The collective drift from fluctuations is N D_cm, not the colloids' self-diffusion:
    /// with v_k = c + w_k (a common OU part of D_c = 0.01 and independent ones of D_w = 0.02
    /// each, τ_v = 2, N = 4) the centre of mass has D_cm = D_c + D_w/N, so N D_cm =
    /// N D_c + D_w = 0.06, while a colloid's own D is D_c + D_w = 0.03. 32 runs of 60 000
    /// frames at dt = 0.1, windows t_c = t_min = 20 (10 τ_v): both estimators within 3 standard
    /// errors of 0.06 (errors from the runs' scatter, below 5 % of it), undriven and with a
    /// drift along x (then along F̂ only, with the drift-removal correction; the y and z motion
    /// is made twice as large there, so that an average over the axes would give 0.18).
    #[test]
    fn the_collective_drift_from_fluctuations_is_n_times_the_centre_of_mass_diffusion() {
        let (n, dt, tau) = (4, 0.1, 2.0);
        let (s_c, s_w) = (0.01 / tau, 0.02 / tau);
        let exact = n as f64 * 0.01 + 0.02;
        let o = Options {
            gk_cutoff: 20.0,
            msd_t_min: 20.0,
            ..Options::default()
        };
        for drift in [0.0, 0.05] {
            let runs: Vec<Trajectory> = (1..=32)
                .map(|s| run_of(n, 60_000, dt, s_c, s_w, drift, s))
                .collect();
            let members: Vec<&Trajectory> = runs.iter().collect();
            let mut warnings = Vec::new();
            let (gk, msd) = collective_fluctuations(&members, &o, &mut warnings);
            assert!(warnings.is_empty(), "{warnings:?}");
            for (name, e) in [("GK", gk.unwrap()), ("MSD", msd.unwrap())] {
                let s = e.stderr.unwrap();
                println!("drift {drift}: {name} {} ± {s} against {exact}", e.value);
                assert!(s < 0.05 * exact, "{name}: error {s}");
                assert!(
                    (e.value - exact).abs() < 3.0 * s,
                    "{name}: {} ± {s} vs {exact}",
                    e.value
                );
                // A colloid's own D (0.03) is far outside.
                assert!((e.value - 0.03).abs() > 6.0 * s);
            }
        }
        // Colloids of different masses get no fluctuation estimate, and say why.
        let mut run = run_of(n, 2_000, dt, s_c, s_w, 0.0, 9);
        run.collective.as_mut().unwrap().equal_masses = false;
        let mut warnings = Vec::new();
        let (gk, msd) = collective_fluctuations(&[&run], &o, &mut warnings);
        assert!(gk.is_none() && msd.is_none());
        assert!(warnings[0].contains("different masses"), "{warnings:?}");
        let mut run = run_of(n, 2_000, dt, s_c, s_w, 0.0, 9);
        run.collective.as_mut().unwrap().equal_forces = false;
        let mut warnings = Vec::new();
        let (gk, msd) = collective_fluctuations(&[&run], &o, &mut warnings);
        assert!(gk.is_none() && msd.is_none());
        assert!(warnings[0].contains("different forces"), "{warnings:?}");
        // Boxes: members of one shared box together, in the order of their first member;
        // members whose frames differ from the box's first apart.
        let mut ts: Vec<Trajectory> = (0..5).map(|_| run.clone()).collect();
        for (t, b) in ts
            .iter_mut()
            .zip([Some("a"), None, Some("a"), None, Some("a")])
        {
            t.shared_box = b.map(String::from);
        }
        ts[4].t[0] = -1.0;
        let refs: Vec<&Trajectory> = ts.iter().collect();
        assert_eq!(boxes(&refs), vec![vec![0, 2], vec![1], vec![3], vec![4]]);
    }

    /// The window scan and the flatness behind `auto` windows take a shared box as one
    /// sample: 8 colloids that move as one (copies of one Ornstein–Uhlenbeck run, D = 0.01)
    /// in one box have at every window the error of one colloid alone (its blocks), and the
    /// flatness samples are that colloid's blocks; marked as 8 independent runs instead, their
    /// scatter would give an error of zero.
    #[test]
    fn colloids_moving_as_one_in_a_shared_box_have_the_window_scan_error_of_one() {
        let mut one = run_of(1, 40_000, 0.1, 0.005, 0.0, 0.0, 5);
        let c = one.collective.take().unwrap();
        one.v = c.velocity;
        one.r = c.position;
        let o = Options::default();
        let starts = diffusion::window_starts(one.dt, 0.25 * one.dt * 40_000.0);
        let alone = scan_run(&one, &o, &starts);
        let values = [&alone.gk];
        let blocks = [&alone.gk_blocks];
        let single = combine_scan(&values, &blocks, &starts, &[vec![0]]);
        let mut copies: Vec<Trajectory> = (0..8).map(|_| one.clone()).collect();
        for t in &mut copies {
            t.shared_box = Some("box".into());
        }
        let refs: Vec<&Trajectory> = copies.iter().collect();
        let bx = boxes(&refs);
        assert_eq!(bx, vec![(0..8).collect::<Vec<_>>()]);
        let values = [&alone.gk; 8];
        let blocks = [&alone.gk_blocks; 8];
        let shared = combine_scan(&values, &blocks, &starts, &bx);
        let apart: Vec<Vec<usize>> = (0..8).map(|k| vec![k]).collect();
        let independent = combine_scan(&values, &blocks, &starts, &apart);
        let mut compared = 0;
        for ((a, b), c) in single.iter().zip(&shared).zip(&independent) {
            let (Some(a), Some(b), Some(c)) = (a, b, c) else {
                continue;
            };
            let (Some(ea), Some(eb)) = (a.stderr, b.stderr) else {
                continue;
            };
            assert!((a.value - b.value).abs() <= 1e-15 * a.value.abs());
            assert!((ea - eb).abs() <= 1e-12 * ea, "{ea} vs {eb}");
            assert!(c.stderr.unwrap_or(0.0) < 1e-12 * ea);
            compared += 1;
        }
        assert!(compared >= 5, "{compared} windows with an error");
        let samples = scan_samples(&values, &blocks, &bx, o.blocks);
        let own = scan_samples(&[&alone.gk], &[&alone.gk_blocks], &[vec![0]], o.blocks);
        assert_eq!(samples.len(), o.blocks);
        for (a, b) in samples.iter().flatten().zip(own.iter().flatten()) {
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-14 * b.abs(), "{a} vs {b}"),
                _ => assert_eq!(a.is_some(), b.is_some()),
            }
        }
        assert_eq!(
            diffusion::flat_from(&samples, 2.0),
            diffusion::flat_from(&own, 2.0)
        );
    }

    /// The drag of a box's colloids is the mean of their drags, each along its own force: two
    /// colloids pulled in opposite directions along x (F = ±2), each drifting along its pull at
    /// 0.01 σ/τ with the same noise, have D = kT·0.01/2 = 0.005 each and together, where the
    /// drift of their mean velocity would be zero; an undriven member is left out.
    #[test]
    fn a_box_of_colloids_pulled_apart_has_the_mean_of_their_drags() {
        let base = run_of(1, 20_000, 0.1, 0.005, 0.0, 0.0, 3);
        let c = base.collective.clone().unwrap();
        let colloid = |sign: f64| {
            let mut t = base.clone();
            t.collective = None;
            t.shared_box = Some("box".into());
            t.params.external_force = [2.0 * sign, 0.0, 0.0];
            t.v = c.velocity.clone();
            t.v[0].iter_mut().for_each(|x| *x = sign * (*x + 0.01));
            t
        };
        let (a, b) = (colloid(1.0), colloid(-1.0));
        let mut still = colloid(1.0);
        still.params.external_force = [0.0; 3];
        let o = Options::default();
        let d = box_drag(&[&a, &b, &still], &[0, 1, 2], &o).unwrap();
        let one = drag(
            [&a.v[0], &a.v[1], &a.v[2]],
            None,
            a.params.external_force,
            1.0,
            a.dt,
            o.drag_transient,
            o.blocks,
        )
        .unwrap();
        assert!((d.value - one.value).abs() < 1e-15, "{d:?} vs {one:?}");
        assert!((d.value - 0.005).abs() < 3.0 * d.stderr.unwrap(), "{d:?}");
        assert!(box_drag(&[&still], &[0], &o).is_none());
    }
}
