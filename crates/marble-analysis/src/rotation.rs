//! Rotational diffusion of the colloid, D_r (1/τ), measured from its angular velocity and its
//! orientation, and compared with Stokes' law with Navier slip in a periodic cube.
//!
//! # Estimators
//! * **Green–Kubo**: D_r = (1/3) ∫₀^∞ ⟨ω(0)·ω(t)⟩ dt of the lab-frame angular velocity ω. The
//!   running integral is averaged over its plateau [t_c, 2 t_c] ([`Options::gk_cutoff`]), the
//!   same estimator as the translational one ([`crate::diffusion::green_kubo`]). No tail is
//!   added: the value is the plain plateau.
//! * **Orientation**: the three body axes u_i(t) = R(q(t)) e_i, rotated by the orientation
//!   quaternion q, decorrelate as ⟨P₁(u_i(0)·u_i(t))⟩ = ⟨u_i(0)·u_i(t)⟩ = e^(−2 D_r t) for free
//!   rotational diffusion of a sphere (Debye; l = 1). Their average over the three axes is
//!   C(t) = ⟨tr(R(0)ᵀR(t))⟩/3 = ⟨(1 + 2 cos θ(t))/3⟩, θ the angle of the rotation between the
//!   two times; it is the sum of the autocorrelations of the nine entries of R, computed by FFT
//!   ([`orientation_correlation`]; the direct O(N²) reference [`orientation_correlation_direct`]
//!   uses (4 (q(0)·q(t))² − 1)/3 instead). D_r is minus half the slope of a straight line
//!   fitted to ln C(t) over [t_min, 4 t_min] ([`Options::t_min`]), shortened to where C(t) is
//!   still above e⁻² and to half the run ([`orientation_window`]). The intercept is free: with inertia and hydrodynamic
//!   memory the decay is e^(−2 D_r (t − t₀)) only once ω has decorrelated (t₀ ≈ I/ζ_r, 1.5 τ for
//!   the paper's colloid), so the window starts well after that.
//! * **Rotation-vector MSD** (cross-check): φ(t) = ∫₀ᵗ ω dt' with ω in the lab frame. For a
//!   sphere the dynamics of ω does not depend on the orientation, so φ is a plain random walk
//!   and ⟨|φ(t) − φ(0)|²⟩ = 6 D_r t exactly at times long compared with ω's correlation time,
//!   at any angle — it is the time integral of the Green–Kubo integrand, not a property of the
//!   orientation. (The often quoted 4 D_r t is the small-angle form of the orientation
//!   vector's MSD, ⟨|u(t) − u(0)|²⟩ = 2 (1 − e^(−2 D_r t)), which is bounded by 2.) D_r is the
//!   slope over 6 of a straight line fitted to the MSD over [t_min, 4 t_min]
//!   ([`crate::diffusion::msd_fit`]).
//!
//! Without quaternion columns (foreign tables) the orientation is integrated from ω over the
//! frames, q(k+1) = exp(ω̄ Δt) q(k) with ω̄ the mean of the two frames' ω, and the rotation
//! vector by the trapezoid rule; `orientation_from` in `analysis.json` says which was used.
//!
//! # Errors
//! As for the translational estimators: within a run from the scatter of the estimator over
//! independent blocks (only when a block is long enough for the estimator's window: 4 t_c for
//! Green–Kubo, twice the end of the fit window for the other two), and for a group of runs from
//! the scatter between runs, at least the pooled block error below 8 runs
//! ([`crate::combine`]).
//!
//! # Theory
//! Stokes with Navier slip length b (Basset): rotational friction ζ_r = 8πηR³/(1 + 3b/R), in a
//! periodic cube of side L D_r(L) = kT/ζ_r − kT/(6ηL³) (Linke, Köfinger & Hummer 2018;
//! [`crate::theory::rotational_diffusion`]), i.e. kT/(8πηR³) [1 − (4π/3)R³/L³] for no slip.
//! Inverting it for each measured D_r gives a rotational slip length, reported beside the
//! translational one: a colloid that obeys the Navier slip model has the same b in both.

use crate::correlation::vector_autocorrelation;
use crate::diffusion::{block_estimate, green_kubo, line_fit, msd_fit, Estimate};
use crate::input::Trajectory;
use crate::report::significant;
use crate::result::{DiffusionRotational, MethodEstimate, RotationalSlipLength, RotationalTheory};
use crate::{binned_mean, boxes, combine_boxes, mean_curve, plot, rows, spread, table, theory};
use std::path::Path;

/// Windows of the rotational estimators (τ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Green–Kubo cut-off t_c: D_r is the mean of the running integral over [t_c, 2 t_c].
    pub gk_cutoff: f64,
    /// Start of the orientation-correlation and rotation-vector MSD fits; both end at 4 t_min.
    pub t_min: f64,
}

impl Default for Options {
    /// 25 τ for both, the translational windows' start: the paper's colloid has an
    /// angular-velocity relaxation time I/ζ_r ≈ 1.5 τ and a viscous time R²/ν ≈ 22 τ.
    fn default() -> Self {
        Options {
            gk_cutoff: 25.0,
            t_min: 25.0,
        }
    }
}

/// The orientation fit stops where the body-axis correlation falls below this (e⁻²).
pub const CORRELATION_FLOOR: f64 = 0.135_335_283_236_612_7;

/// Where a run's orientation came from.
pub const FROM_QUATERNION: &str = "quaternion";
/// … or when the input has no quaternion columns.
pub const FROM_ANGULAR_VELOCITY: &str = "angular velocity integrated over the frames";

/// The rotation matrix (body → lab) of a quaternion (w, x, y, z), normalised first.
pub fn rotation_matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The body-axis orientation correlation C(m) = (1/3) Σ_i ⟨u_i(k)·u_i(k+m)⟩ over time origins
/// k, m = 0..N−1, from the quaternion components (w, x, y, z): the sum of the FFT
/// autocorrelations of the nine entries of the rotation matrix, over 3. C(0) = 1.
pub fn orientation_correlation(q: [&[f64]; 4]) -> Vec<f64> {
    let n = q[0].len();
    let mut entries: Vec<Vec<f64>> = (0..9).map(|_| Vec::with_capacity(n)).collect();
    for (((&w, &x), &y), &z) in q[0].iter().zip(q[1]).zip(q[2]).zip(q[3]) {
        let r = rotation_matrix([w, x, y, z]);
        for (e, v) in entries.iter_mut().zip(r.iter().flatten()) {
            e.push(*v);
        }
    }
    let refs: Vec<&[f64]> = entries.iter().map(|e| e.as_slice()).collect();
    vector_autocorrelation(&refs)
        .into_iter()
        .map(|c| c / 3.0)
        .collect()
}

/// Direct O(N²) reference of [`orientation_correlation`] from the quaternions alone: the
/// relative rotation of q(k) and q(k+m) turns by θ with cos(θ/2) = |q(k)·q(k+m)| (4-vector dot
/// product of unit quaternions), so (1/3) tr(R(k)ᵀR(k+m)) = (1 + 2 cos θ)/3 = (4 (q·q')² − 1)/3.
pub fn orientation_correlation_direct(q: [&[f64]; 4]) -> Vec<f64> {
    let n = q[0].len();
    let unit: Vec<[f64; 4]> = (0..n)
        .map(|k| {
            let v = [q[0][k], q[1][k], q[2][k], q[3][k]];
            let s = v.iter().map(|c| c * c).sum::<f64>().sqrt();
            v.map(|c| c / s)
        })
        .collect();
    (0..n)
        .map(|m| {
            (0..n - m)
                .map(|k| {
                    let d: f64 = (0..4).map(|a| unit[k][a] * unit[k + m][a]).sum();
                    (4.0 * d * d - 1.0) / 3.0
                })
                .sum::<f64>()
                / (n - m) as f64
        })
        .collect()
}

/// The lag window [t_lo, t_hi] (τ) of the orientation fit for a correlation C with spacing
/// `dt`: t_hi = 4 t_min, at most half the series and at most the last lag before C first falls
/// below [`CORRELATION_FLOOR`]; t_lo = t_min, or t_hi/4 when t_hi is shorter than 2 t_min
/// (a correlation that decays fast, or a short series). None if it holds fewer than two lags.
pub fn orientation_window(c: &[f64], dt: f64, t_min: f64) -> Option<(f64, f64)> {
    let usable = c.len() / 2;
    let floor = c
        .iter()
        .position(|&x| x < CORRELATION_FLOOR || x.is_nan())
        .unwrap_or(c.len());
    let last = usable.min(floor).checked_sub(1)?;
    let t_hi = (4.0 * t_min).min(last as f64 * dt);
    let t_lo = if t_hi >= 2.0 * t_min {
        t_min
    } else {
        t_hi / 4.0
    };
    let (a, b) = lag_range(dt, t_lo, t_hi);
    (b > a + 1).then_some((t_lo, t_hi))
}

/// Lag indices [a, b) of the times [t_lo, t_hi].
fn lag_range(dt: f64, t_lo: f64, t_hi: f64) -> (usize, usize) {
    (
        (t_lo / dt).round() as usize,
        (t_hi / dt).round() as usize + 1,
    )
}

/// D_r and ln A of ln C(t) = ln A − 2 D_r t fitted over [t_lo, t_hi] (least squares, every lag
/// weighted alike). None if a lag of the window is missing or has C ≤ 0.
pub fn orientation_fit(c: &[f64], dt: f64, window: (f64, f64)) -> Option<(f64, f64)> {
    let (a, b) = lag_range(dt, window.0, window.1);
    if b > c.len() || b < a + 2 || c[a..b].iter().any(|&x| x <= 0.0 || x.is_nan()) {
        return None;
    }
    let t: Vec<f64> = (a..b).map(|k| k as f64 * dt).collect();
    let y: Vec<f64> = c[a..b].iter().map(|x| x.ln()).collect();
    let (slope, intercept) = line_fit(&t, &y);
    Some((-slope / 2.0, intercept))
}

/// The orientation of a trajectory, from its quaternion columns or integrated from ω.
fn orientation(tr: &Trajectory, w: &[Vec<f64>; 3]) -> ([Vec<f64>; 4], &'static str) {
    if let Some(q) = &tr.q {
        return (q.clone(), FROM_QUATERNION);
    }
    let n = w[0].len();
    let mut q: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut cur = [1.0, 0.0, 0.0, 0.0];
    for k in 0..n {
        if k > 0 {
            let rv: [f64; 3] = std::array::from_fn(|a| 0.5 * tr.dt * (w[a][k - 1] + w[a][k]));
            cur = quaternion_product(exp_rotation(rv), cur);
        }
        for a in 0..4 {
            q[a].push(cur[a]);
        }
    }
    (q, FROM_ANGULAR_VELOCITY)
}

/// The unit quaternion of the rotation by the rotation vector rv (angle |rv| about rv).
pub fn exp_rotation(rv: [f64; 3]) -> [f64; 4] {
    let angle = (rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]).sqrt();
    if angle == 0.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let s = (0.5 * angle).sin() / angle;
    [(0.5 * angle).cos(), rv[0] * s, rv[1] * s, rv[2] * s]
}

/// The Hamilton product a b (w, x, y, z): the rotation b followed by a.
pub fn quaternion_product(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The rotation vector of a trajectory, from its columns or ∫ω dt by the trapezoid rule.
fn rotation_vector(tr: &Trajectory, w: &[Vec<f64>; 3]) -> [Vec<f64>; 3] {
    if let Some(phi) = &tr.phi {
        return phi.clone();
    }
    std::array::from_fn(|a| {
        let mut acc = 0.0;
        let mut out = Vec::with_capacity(w[a].len());
        for k in 0..w[a].len() {
            if k > 0 {
                acc += 0.5 * tr.dt * (w[a][k - 1] + w[a][k]);
            }
            out.push(acc);
        }
        out
    })
}

/// One run's rotational measurement.
#[derive(Clone, Debug)]
pub struct RunRotation {
    /// Green–Kubo D_r and its block values (empty when the blocks are too short).
    pub gk: f64,
    pub gk_blocks: Vec<f64>,
    /// The running integral (1/3)∫₀ᵗ⟨ω(0)·ω(t')⟩dt' (1/τ).
    pub gk_running: Vec<f64>,
    /// The body-axis correlation C(t).
    pub correlation: Vec<f64>,
    /// Orientation fit: window, D_r, ln A, block values; None where the fit is not defined.
    pub orientation: Option<OrientationRun>,
    /// MSD of the rotation vector (rad²), its fitted D_r, window and block values.
    pub msd_curve: Vec<f64>,
    pub msd: f64,
    pub msd_window: (f64, f64),
    pub msd_blocks: Vec<f64>,
    pub orientation_from: &'static str,
}

/// The orientation estimate of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationRun {
    pub window: (f64, f64),
    pub d: f64,
    pub ln_amplitude: f64,
    pub blocks: Vec<f64>,
}

/// Whether the angular velocity of `tr` never changes (to 10⁻¹² of its size): a colloid that
/// feels no torque (γ = 0: the LJ core is radial and there is no tangential friction) rotates
/// freely, its orientation drifts ballistically and it has no rotational diffusion to measure.
pub fn is_free_rotor(tr: &Trajectory) -> bool {
    let Some(w) = tr.w.as_ref() else {
        return false;
    };
    let size = w
        .iter()
        .flat_map(|c| c.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    w.iter().all(|c| {
        let (lo, hi) = c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        c.len() >= 2 && hi - lo <= 1e-12 * size
    })
}

/// Measures D_r three ways in one trajectory with an angular velocity (None without one, and
/// for a free rotor, [`is_free_rotor`]). `blocks` is the number of blocks of the within-run
/// errors.
pub fn analyse_run(tr: &Trajectory, o: &Options, blocks: usize) -> Option<RunRotation> {
    if is_free_rotor(tr) {
        return None;
    }
    let w = tr.w.as_ref()?;
    let dt = tr.dt;
    let n = w[0].len();
    let block_t = dt * n as f64 / blocks.max(1) as f64;
    let wr = [w[0].as_slice(), w[1].as_slice(), w[2].as_slice()];
    let (gk_running, gk) = green_kubo(wr, dt, o.gk_cutoff, false, None);
    let gk_blocks = if block_t >= 4.0 * o.gk_cutoff {
        block_estimate(wr, blocks, |b| {
            green_kubo(b, dt, o.gk_cutoff, false, None).1
        })
    } else {
        Vec::new()
    };
    let (q, orientation_from) = orientation(tr, w);
    let qr = [
        q[0].as_slice(),
        q[1].as_slice(),
        q[2].as_slice(),
        q[3].as_slice(),
    ];
    let correlation = orientation_correlation(qr);
    let orientation = orientation_window(&correlation, dt, o.t_min).and_then(|window| {
        let (d, ln_amplitude) = orientation_fit(&correlation, dt, window)?;
        let blocks = if block_t >= 2.0 * window.1 {
            let v = block_estimate(qr, blocks, |b| {
                orientation_fit(&orientation_correlation(b), dt, window).map_or(f64::NAN, |f| f.0)
            });
            if v.iter().all(|x| x.is_finite()) {
                v
            } else {
                Vec::new()
            }
        } else {
            Vec::new()
        };
        Some(OrientationRun {
            window,
            d,
            ln_amplitude,
            blocks,
        })
    });
    let phi = rotation_vector(tr, w);
    let pr = [phi[0].as_slice(), phi[1].as_slice(), phi[2].as_slice()];
    let fit = msd_fit(pr, dt, o.t_min, false, None);
    let msd_blocks = if block_t >= 8.0 * o.t_min {
        block_estimate(pr, blocks, |b| msd_fit(b, dt, o.t_min, false, None).d)
    } else {
        Vec::new()
    };
    Some(RunRotation {
        gk,
        gk_blocks,
        gk_running,
        correlation,
        orientation,
        msd_curve: fit.msd,
        msd: fit.d,
        msd_window: fit.t_range,
        msd_blocks,
        orientation_from,
    })
}

/// The group estimate of per-run values with their block values, the colloids of one box
/// (`bx`, indices into `runs`) averaged within it first ([`crate::combine_boxes`]); None
/// without a finite value.
fn group_estimate(runs: &[(f64, &[f64])], bx: &[Vec<usize>]) -> Option<MethodEstimate> {
    let values: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let blocks: Vec<&[f64]> = runs.iter().map(|r| r.1).collect();
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (e, from) = combine_boxes(bx, &values, &blocks);
    Some(MethodEstimate::new(&e, from))
}

/// A group's rotational result and the curves of its figure and table.
pub struct GroupRotation {
    pub result: DiffusionRotational,
    /// The rotational slip lengths, for `slip_length_rotational` beside `slip_length`.
    pub slip_length: Option<RotationalSlipLength>,
    curves: Curves,
}

/// Curves averaged over a group's runs.
struct Curves {
    dt: f64,
    gk_running: Vec<f64>,
    correlation: Vec<f64>,
    msd: Vec<f64>,
    /// Each run's curves, for the error bars of the figure (the spread between runs).
    runs_gk_running: Vec<Vec<f64>>,
    runs_correlation: Vec<Vec<f64>>,
    runs_msd: Vec<Vec<f64>>,
}

/// Physical parameters the theory needs.
#[derive(Clone, Copy, Debug)]
pub struct Physics {
    pub kt: f64,
    pub eta: f64,
    pub radius: f64,
    pub box_length: f64,
}

/// The rotational measurement of a group of runs (None if no run has an angular velocity).
pub fn analyse_group(
    members: &[&Trajectory],
    o: &Options,
    blocks: usize,
    physics: Physics,
) -> Option<GroupRotation> {
    let (measured, runs): (Vec<&Trajectory>, Vec<RunRotation>) = members
        .iter()
        .filter_map(|t| Some((*t, analyse_run(t, o, blocks)?)))
        .unzip();
    if runs.is_empty() {
        return None;
    }
    // Colloids that share a box are averaged within it before the error is taken.
    let bx = boxes(&measured);
    let dt = members[0].dt;
    let gk = group_estimate(
        &runs
            .iter()
            .map(|r| (r.gk, r.gk_blocks.as_slice()))
            .collect::<Vec<_>>(),
        &bx,
    )?;
    let fits: Vec<&OrientationRun> = runs.iter().filter_map(|r| r.orientation.as_ref()).collect();
    let orientation = if fits.len() == runs.len() {
        group_estimate(
            &fits
                .iter()
                .map(|f| (f.d, f.blocks.as_slice()))
                .collect::<Vec<_>>(),
            &bx,
        )
    } else {
        None
    };
    let msd = group_estimate(
        &runs
            .iter()
            .map(|r| (r.msd, r.msd_blocks.as_slice()))
            .collect::<Vec<_>>(),
        &bx,
    );
    let Physics {
        kt,
        eta,
        radius,
        box_length,
    } = physics;
    let theory = RotationalTheory {
        no_slip: theory::rotational_diffusion(kt, eta, radius, box_length, 0.0),
        no_slip_unbounded: theory::rotational_diffusion(kt, eta, radius, f64::INFINITY, 0.0),
        box_correction: theory::rotational_box_correction(kt, eta, box_length),
        eta,
    };
    let slip_length = slip_lengths(&gk, orientation.as_ref(), physics);
    let from = runs[0].orientation_from;
    let orientation_from = if runs.iter().all(|r| r.orientation_from == from) {
        from.to_string()
    } else {
        format!("{FROM_QUATERNION} or {FROM_ANGULAR_VELOCITY}, by run")
    };
    let result = DiffusionRotational {
        green_kubo: gk,
        orientation,
        rotation_vector_msd: msd,
        green_kubo_window: [o.gk_cutoff, 2.0 * o.gk_cutoff],
        orientation_window: fits.first().map(|f| [f.window.0, f.window.1]),
        rotation_vector_msd_window: [runs[0].msd_window.0, runs[0].msd_window.1],
        orientation_from,
        runs: runs.len(),
        theory,
    };
    // The runs' curves move into the group's (the figure's error bars are their spread).
    let (mut runs_gk_running, mut runs_correlation, mut runs_msd) =
        (Vec::new(), Vec::new(), Vec::new());
    for r in runs {
        runs_gk_running.push(r.gk_running);
        runs_correlation.push(r.correlation);
        runs_msd.push(r.msd_curve);
    }
    let curves = Curves {
        dt,
        gk_running: mean_curve(&runs_gk_running.iter().collect::<Vec<_>>()),
        correlation: mean_curve(&runs_correlation.iter().collect::<Vec<_>>()),
        msd: mean_curve(&runs_msd.iter().collect::<Vec<_>>()),
        runs_gk_running,
        runs_correlation,
        runs_msd,
    };
    Some(GroupRotation {
        result,
        slip_length,
        curves,
    })
}

/// The slip lengths of the two main estimates, with their errors (b is linear in D_r), and
/// the one of the more precise estimate.
fn slip_lengths(
    gk: &MethodEstimate,
    orientation: Option<&MethodEstimate>,
    p: Physics,
) -> Option<RotationalSlipLength> {
    let invert = |d: f64| {
        theory::slip_length_from_rotational_diffusion(p.kt, p.eta, p.radius, p.box_length, d)
    };
    // db/dD_r = (R/3) 8πηR³/kT.
    let gain = p.radius / 3.0 * 8.0 * std::f64::consts::PI * p.eta * p.radius.powi(3) / p.kt;
    let of = |e: &MethodEstimate| -> Option<Estimate> {
        Some(Estimate {
            value: invert(e.value)?,
            stderr: e.stderr.map(|s| s * gain),
        })
    };
    let b_gk = of(gk);
    let b_or = orientation.and_then(of);
    let precise = |e: &Option<Estimate>| e.and_then(|e| e.stderr).unwrap_or(f64::INFINITY);
    let (best, from) = match (b_gk, b_or) {
        (Some(_), Some(o)) if precise(&b_or) < precise(&b_gk) => (o, "orientation"),
        (Some(g), _) => (g, "green_kubo"),
        (None, Some(o)) => (o, "orientation"),
        (None, None) => return None,
    };
    Some(RotationalSlipLength {
        value: best.value,
        stderr: best.stderr,
        from: from.into(),
        green_kubo: b_gk.map(|e| e.value),
        orientation: b_or.map(|e| e.value),
    })
}

/// Writes `rotation.csv`/`.parquet` (columns `group`, `t`, `d_r_running`: the Green–Kubo
/// running integral, `orientation`: C(t), `msd_rotation`: the rotation vector's MSD) and the
/// figure `rotation.svg` for the groups that have a rotational result (`None` entries are
/// left out; the group numbers are those of `analysis.json`).
///
/// # Errors
/// A file cannot be written.
pub fn write_outputs(
    out: &Path,
    groups: &[(String, Option<&GroupRotation>)],
    params: &serde_json::Value,
) -> Result<(), String> {
    let mut cols: [Vec<f64>; 5] = Default::default();
    let mut gk_panel = Vec::new();
    let mut corr_panel = Vec::new();
    // Beyond three groups the legend names each group once; the estimates are in analysis.json
    // and the summary table.
    let many = groups.iter().filter(|(_, r)| r.is_some()).count() > 3;
    for (g, (label, rot)) in groups.iter().enumerate() {
        let Some(rot) = rot else { continue };
        let c = &rot.curves;
        let (t, d) = rows(c.dt, &c.gk_running);
        let (_, corr) = rows(c.dt, &c.correlation);
        let (_, msd) = rows(c.dt, &c.msd);
        cols[0].extend(std::iter::repeat_n(g as f64, t.len()));
        cols[1].extend(&t);
        cols[2].extend(&d);
        cols[3].extend(&corr);
        cols[4].extend(&msd);
        figure_curves(g, label, rot, many, &mut gk_panel, &mut corr_panel);
    }
    if cols[0].is_empty() {
        return Ok(());
    }
    let [g, t, d, corr, msd] = cols;
    table::write_table(
        out,
        "rotation",
        &[
            (
                "group",
                table::Values::I64(g.iter().map(|x| *x as i64).collect()),
            ),
            ("t", t.into()),
            ("d_r_running", d.into()),
            ("orientation", corr.into()),
            ("msd_rotation", msd.into()),
        ],
        &table::Meta::new(
            "rotational diffusion of the colloid per group against the lag t: running Green-Kubo integral of ω, orientation correlation <u(0)·u(t)>, MSD of the rotation vector ∫ω dt",
            &[
                ("group", "-"),
                ("t", "τ"),
                ("d_r_running", "1/τ"),
                ("orientation", "-"),
                ("msd_rotation", "rad²"),
            ],
            params.clone(),
        ),
    )?;
    // A logarithmic D_r axis when the groups' D_r differ tenfold (a freely rotating colloid at
    // γ = 0 beside no-slip ones), else linear, where a plateau is easiest to judge.
    let d_r: Vec<f64> = groups
        .iter()
        .filter_map(|(_, r)| r.map(|r| r.result.green_kubo.value))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    let spread =
        d_r.iter().copied().fold(0.0, f64::max) / d_r.iter().copied().fold(f64::INFINITY, f64::min);
    let y_scale = if spread > 10.0 {
        plot::Scale::Log
    } else {
        plot::Scale::Linear
    };
    let mut gk = plot::Panel::new("t / τ", "D_r / τ⁻¹", (plot::Scale::Log, y_scale), gk_panel);
    gk.subtitle = "Running Green–Kubo integral (●) and rotation-vector MSD/6t (■)".into();
    let mut corr = plot::Panel::new(
        "t / τ",
        "C(t) = ⟨u(0)·u(t)⟩, body axes",
        (plot::Scale::Linear, plot::Scale::Log),
        corr_panel,
    );
    corr.quantity = "C".into();
    gk.quantity = "D_r".into();
    plot::write(
        &out.join("rotation.svg"),
        &plot::Figure {
            title: "Rotational diffusion of the colloid".into(),
            panels: vec![gk, corr],
        },
    )
}

/// The curves of group `g` in the two panels: the Green–Kubo running integral and the
/// rotation-vector MSD/(6t) against the lag (the group's colour; ● and ■ as the methods
/// everywhere), the estimates as lines over their windows and the no-slip theory over the
/// whole range; the orientation correlation with the fit over its window and the
/// theoretical exp(−2 D_r t).
fn figure_curves(
    g: usize,
    label: &str,
    rot: &GroupRotation,
    many: bool,
    gk_panel: &mut Vec<plot::Curve>,
    corr_panel: &mut Vec<plot::Curve>,
) {
    use plot::{Curve, Dash, Draw, Marker, Style};
    let c = &rot.curves;
    let r = &rot.result;
    let half = c.gk_running.len() / 2;
    let t_end = c.dt * half as f64;
    let colour = plot::PALETTE[g % plot::PALETTE.len()];
    let markers = |m: Marker| Style {
        colour,
        draw: Draw::Markers(m),
    };
    let line = |dash: Dash| Style {
        colour,
        draw: Draw::Line(dash),
    };
    // With many groups: one legend entry per group (its ● curve), the ■ curve, the estimates
    // and fits unlabelled, one theory entry without the box's value.
    let named = |text: String| if many { String::new() } else { text };
    gk_panel.push(Curve::with_errors(
        if many {
            label.to_string()
        } else {
            format!("{label}: Green–Kubo running integral")
        },
        &binned_mean(c.dt, &slices(&c.runs_gk_running), half),
        markers(Marker::Circle),
    ));
    let apparent: Vec<Vec<f64>> = c
        .runs_msd
        .iter()
        .map(|m| {
            m.iter()
                .enumerate()
                .map(|(k, m)| {
                    if k == 0 {
                        0.0
                    } else {
                        m / (6.0 * k as f64 * c.dt)
                    }
                })
                .collect()
        })
        .collect();
    gk_panel.push(Curve::with_errors(
        named(format!("{label}: rotation-vector MSD / 6t")),
        &binned_mean(c.dt, &slices(&apparent), half)
            .into_iter()
            .filter(|p| p.0 >= r.green_kubo_window[0] / 10.0)
            .collect::<Vec<_>>(),
        markers(Marker::Square),
    ));
    let [w0, w1] = r.green_kubo_window;
    gk_panel.push(Curve::new(
        named(format!(
            "{label}: Green–Kubo D_r = {} τ⁻¹ over [{}, {}] τ",
            value(&r.green_kubo),
            plot::number(w0),
            plot::number(w1)
        )),
        vec![(w0, r.green_kubo.value), (w1, r.green_kubo.value)],
        line(Dash::Solid),
    ));
    if let (Some(o), Some([o0, o1])) = (&r.orientation, r.orientation_window) {
        gk_panel.push(Curve::new(
            named(format!(
                "{label}: orientation D_r = {} τ⁻¹, fit over [{}, {}] τ",
                value(o),
                plot::number(o0),
                plot::number(o1)
            )),
            vec![(o0, o.value), (o1, o.value)],
            line(Dash::DashDot),
        ));
    }
    let theory = |eta: f64| {
        format!(
            "no slip, kT/(8πηR³) − kT/(6ηL³): η = {} m/(στ)",
            significant(eta, 3)
        )
    };
    if r.theory.no_slip.is_finite() {
        gk_panel.push(Curve::new(
            if many {
                format!("{}, per box", theory(r.theory.eta))
            } else {
                format!(
                    "{} = {} τ⁻¹",
                    theory(r.theory.eta),
                    significant(r.theory.no_slip, 3)
                )
            },
            vec![(c.dt, r.theory.no_slip), (t_end, r.theory.no_slip)],
            Style::theory(1),
        ));
    }
    // The orientation correlation out to where it is still informative.
    let shown = c
        .correlation
        .iter()
        .position(|&x| x <= 0.5 * CORRELATION_FLOOR || x.is_nan())
        .unwrap_or(c.correlation.len())
        .min(half.max(2));
    // About 40 points (300 for one group), so that the error bars stay readable.
    let stride = (shown / if many { 40 } else { 300 }).max(1);
    corr_panel.push(Curve::with_errors(
        if many {
            label.to_string()
        } else {
            format!("{label}: body-axis correlation")
        },
        &(1..shown)
            .step_by(stride)
            .map(|k| {
                let at_k: Vec<f64> = c.runs_correlation.iter().map(|r| r[k]).collect();
                (k as f64 * c.dt, c.correlation[k], spread(&at_k))
            })
            .collect::<Vec<_>>(),
        markers(Marker::Circle),
    ));
    let t_shown = shown as f64 * c.dt;
    let exp_curve = |d: f64, ln_a: f64, (t0, t1): (f64, f64)| -> Vec<(f64, f64)> {
        (0..=40)
            .map(|k| {
                let t = t0 + (t1 - t0) * k as f64 / 40.0;
                (t, (ln_a - 2.0 * d * t).exp())
            })
            .collect()
    };
    if let (Some(o), Some(w)) = (&r.orientation, r.orientation_window) {
        // The fit's amplitude at the group's mean curve.
        if let Some((_, ln_a)) = orientation_fit(&c.correlation, c.dt, (w[0], w[1])) {
            corr_panel.push(Curve::new(
                named(format!(
                    "{label}: A exp(−2 D_r t), D_r = {} τ⁻¹, fit over [{}, {}] τ",
                    value(o),
                    plot::number(w[0]),
                    plot::number(w[1])
                )),
                exp_curve(o.value, ln_a, (w[0], w[1])),
                line(Dash::Solid),
            ));
        }
    }
    if r.theory.no_slip.is_finite() {
        corr_panel.push(Curve::new(
            format!("exp(−2 D_r t), {}", theory(r.theory.eta)),
            exp_curve(r.theory.no_slip, 0.0, (0.0, t_shown)),
            Style::theory(1),
        ));
    }
}

/// The curves as slices.
fn slices(curves: &[Vec<f64>]) -> Vec<&[f64]> {
    curves.iter().map(|c| &c[..]).collect()
}

/// `value ± error` of an estimate (to the error's 2 significant digits), or the value alone.
fn value(e: &MethodEstimate) -> String {
    with_error(e.value, e.stderr)
}

/// Values with the digits their error supports (one formatter for the whole crate).
pub use crate::report::with_error;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::block_error;
    use crate::correlation::{autocorrelation, autocorrelation_direct, mean_squared_displacement};
    use crate::input::Params;
    use marble_core::philox::PhiloxRng;
    use marble_core::stats::mean_and_stderr;

    /// A rotational Ornstein–Uhlenbeck process: the angular velocity of a sphere with moment
    /// of inertia I and rotational friction ζ, I dω/dt = −ζω + noise, sampled exactly (each
    /// component an AR(1) with a = e^(−ζh/I) and stationary variance kT/I) on a fine step
    /// h = dt / `sub`; the orientation turned by exp(ωh) after each fine step (marble's
    /// `colloid::rotate`, exact for ω constant over the step), the rotation vector summed as
    /// ωh. Frames every dt. Its D_r = kT/ζ up to O((h ζ/I)²) from holding ω over a fine step.
    #[derive(Clone)]
    struct Synthetic {
        w: [Vec<f64>; 3],
        q: [Vec<f64>; 4],
        phi: [Vec<f64>; 3],
    }

    fn rotational_ou(
        n: usize,
        dt: f64,
        sub: usize,
        inertia: f64,
        zeta: f64,
        seed: u64,
    ) -> Synthetic {
        let mut g = PhiloxRng::seeded(seed);
        let h = dt / sub as f64;
        let a = (-zeta * h / inertia).exp();
        let s = (1.0 / inertia).sqrt();
        let b = s * (1.0 - a * a).sqrt();
        let mut w = [s * g.gaussian(), s * g.gaussian(), s * g.gaussian()];
        let mut q = [1.0, 0.0, 0.0, 0.0];
        let mut phi = [0.0; 3];
        let mut out = Synthetic {
            w: Default::default(),
            q: Default::default(),
            phi: Default::default(),
        };
        for _ in 0..n {
            for c in 0..3 {
                out.w[c].push(w[c]);
                out.phi[c].push(phi[c]);
            }
            for (c, x) in out.q.iter_mut().zip(q) {
                c.push(x);
            }
            for _ in 0..sub {
                q = quaternion_product(exp_rotation(w.map(|x| x * h)), q);
                for c in 0..3 {
                    phi[c] += w[c] * h;
                    w[c] = a * w[c] + b * g.gaussian();
                }
            }
        }
        out
    }

    fn trajectory(s: Synthetic, dt: f64, with_orientation: bool) -> Trajectory {
        let n = s.w[0].len();
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let zero = || [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        Trajectory {
            source: "synthetic".into(),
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
                colloids: 1,
                colloid: None,
                listed: false,
            },
            dt,
            t,
            r: zero(),
            v: zero(),
            w: Some(s.w),
            q: with_orientation.then_some(s.q),
            phi: with_orientation.then_some(s.phi),
            f: None,
            u: None,
            warnings: Vec::new(),
            collective: None,
            shared_box: None,
        }
    }

    /// A colloid without torque (γ = 0) keeps its initial angular velocity: such a run is a
    /// free rotor and gets no D_r (the Green–Kubo integral of a constant grows without bound),
    /// while the same run with ω changing by one part in 10⁹ is measured.
    #[test]
    fn a_free_rotor_has_no_rotational_diffusion() {
        let mut s = rotational_ou(2000, 0.05, 1, 1.0, 10.0, 7);
        for c in s.w.iter_mut() {
            let w0 = c[0];
            c.iter_mut().for_each(|x| *x = w0);
        }
        let o = Options {
            gk_cutoff: 1.0,
            t_min: 1.0,
        };
        let tr = trajectory(s.clone(), 0.05, true);
        assert!(is_free_rotor(&tr));
        assert!(analyse_run(&tr, &o, 5).is_none());
        let mut moving = s;
        moving.w[2][1000] *= 1.0 + 1e-9;
        let tr = trajectory(moving, 0.05, true);
        assert!(!is_free_rotor(&tr));
        assert!(analyse_run(&tr, &o, 5).is_some());
    }

    /// Rotational Ornstein–Uhlenbeck, D_r = kT/ζ (Langevin; the ω autocorrelation is
    /// (kT/I) e^(−ζt/I) per component, whose integral is kT/ζ): with kT = I = 1, ζ = 10
    /// (D_r = 0.1, ω relaxing in 0.1, D_r I/ζ = 0.01), 12 runs of 20 000 frames at dt = 0.05
    /// (1000 rotational diffusion times 1/(2D_r)), windows t_c = 1 and t_min = 1 (10 I/ζ):
    /// Green–Kubo, the orientation correlation and the rotation-vector MSD each recover D_r
    /// within 3 standard errors of the mean over runs; each run's own block error gives z-scores
    /// (value − D_r)/error whose RMS over the runs is O(1) (between 0.5 and 1.8: 12 runs with
    /// 5 blocks each), and the mean of the block errors agrees with the scatter between runs
    /// within a factor 1.6. With the orientation integrated from ω over the frames instead (no
    /// quaternion columns) the orientation estimate of the same runs moves by less than 3.5 %:
    /// the frames' discretisation, O((ζΔt/I)²), large here (ζΔt/I = 0.5; marble's default
    /// frames with the paper's colloid: 0.07).
    #[test]
    fn rotational_ornstein_uhlenbeck_diffusion_is_recovered_by_green_kubo_and_orientation() {
        let (dt, inertia, zeta) = (0.05, 1.0, 10.0);
        let exact = 1.0 / zeta;
        let o = Options {
            gk_cutoff: 1.0,
            t_min: 1.0,
        };
        let mut per_method: [Vec<(f64, f64)>; 3] = Default::default();
        let mut integrated = Vec::new();
        for seed in 0..12 {
            let s = rotational_ou(20_000, dt, 5, inertia, zeta, 100 + seed);
            let tr = trajectory(s, dt, true);
            let r = analyse_run(&tr, &o, 5).unwrap();
            assert_eq!(r.orientation_from, FROM_QUATERNION);
            let or = r.orientation.clone().unwrap();
            for (k, (v, b)) in [
                (r.gk, &r.gk_blocks),
                (or.d, &or.blocks),
                (r.msd, &r.msd_blocks),
            ]
            .into_iter()
            .enumerate()
            {
                per_method[k].push((v, block_error(b).expect("5 blocks")));
            }
            let mut bare = tr.clone();
            bare.q = None;
            bare.phi = None;
            let rb = analyse_run(&bare, &o, 5).unwrap();
            assert_eq!(rb.orientation_from, FROM_ANGULAR_VELOCITY);
            integrated.push(rb.orientation.unwrap().d - or.d);
        }
        for (name, runs) in ["green-kubo", "orientation", "rotation-vector msd"]
            .iter()
            .zip(&per_method)
        {
            let values: Vec<f64> = runs.iter().map(|r| r.0).collect();
            let m = mean_and_stderr(&values);
            let scatter = m.stderr.unwrap() * (values.len() as f64).sqrt();
            let mean_block = runs.iter().map(|r| r.1).sum::<f64>() / runs.len() as f64;
            let z_rms = (runs
                .iter()
                .map(|(v, s)| ((v - exact) / s).powi(2))
                .sum::<f64>()
                / runs.len() as f64)
                .sqrt();
            println!(
                "{name}: {m:?} exact {exact}; scatter of runs {scatter:.2e}, mean block error {mean_block:.2e}, z rms {z_rms:.2}"
            );
            assert!(
                (m.value - exact).abs() < 3.0 * m.stderr.unwrap(),
                "{name}: {m:?} against {exact}"
            );
            assert!(m.stderr.unwrap() < 0.03 * exact, "{name}: {m:?}");
            assert!((0.5..1.8).contains(&z_rms), "{name}: z-scores rms {z_rms}");
            let ratio = mean_block / scatter;
            assert!(
                (1.0 / 1.6..1.6).contains(&ratio),
                "{name}: block/scatter {ratio}"
            );
        }
        let m = mean_and_stderr(&integrated);
        println!("orientation integrated from ω less from the quaternion: {m:?}");
        assert!(m.value.abs() < 0.035 * exact, "{m:?}");
    }

    /// Windows of 1 τ for both rotational estimators.
    fn unit_windows() -> Options {
        Options {
            gk_cutoff: 1.0,
            t_min: 1.0,
        }
    }

    /// kT = η = R = 1 in an unbounded box.
    fn unit_physics() -> Physics {
        Physics {
            kt: 1.0,
            eta: 1.0,
            radius: 1.0,
            box_length: 1e6,
        }
    }

    /// D_r of colloids that share a box is taken from the box's mean: 8 colloids that rotate
    /// as one (copies of one rotational Ornstein–Uhlenbeck run, D_r = 0.1) in one box have the
    /// value and error of that one run (from its blocks) for Green–Kubo, orientation and the
    /// rotation-vector MSD; as 8 independent runs their scatter would give an error of zero.
    #[test]
    fn colloids_rotating_as_one_in_a_shared_box_have_the_rotational_error_of_one() {
        let dt = 0.05;
        let (o, physics) = (unit_windows(), unit_physics());
        let one = trajectory(rotational_ou(20_000, dt, 5, 1.0, 10.0, 41), dt, true);
        let alone = analyse_group(&[&one], &o, 5, physics).unwrap().result;
        let mut copies: Vec<Trajectory> = (0..8).map(|_| one.clone()).collect();
        for t in &mut copies {
            t.shared_box = Some("box".into());
        }
        let refs: Vec<&Trajectory> = copies.iter().collect();
        let shared = analyse_group(&refs, &o, 5, physics).unwrap().result;
        for t in &mut copies {
            t.shared_box = None;
        }
        let refs: Vec<&Trajectory> = copies.iter().collect();
        let independent = analyse_group(&refs, &o, 5, physics).unwrap().result;
        let pick = |r: &DiffusionRotational| {
            [
                Some(r.green_kubo.clone()),
                r.orientation.clone(),
                r.rotation_vector_msd.clone(),
            ]
        };
        for ((a, b), c) in pick(&alone)
            .iter()
            .zip(pick(&shared))
            .zip(pick(&independent))
        {
            let (a, b, c) = (a.clone().unwrap(), b.unwrap(), c.unwrap());
            let ea = a.stderr.unwrap();
            println!(
                "one {} ± {ea}; shared box {:?}; independent {:?}",
                a.value, b.stderr, c.stderr
            );
            assert!((a.value - b.value).abs() <= 1e-14 * a.value.abs());
            assert!((ea - b.stderr.unwrap()).abs() <= 1e-12 * ea);
            assert!(c.stderr.unwrap_or(0.0) < 1e-12 * ea);
        }
    }

    /// The rotation figure (docs/figures.md): with up to three groups every curve and estimate
    /// has its legend entry; with more, each group is named once and the estimates are left to
    /// analysis.json; the running curves of several runs carry error bars (the spread between
    /// runs), and D_r that differ tenfold get a logarithmic D_r axis.
    #[test]
    fn the_rotation_figure_names_each_group_once_when_there_are_many_and_draws_error_bars() {
        let (o, physics) = (unit_windows(), unit_physics());
        // ζ = 40 and 0.2: D_r = 0.025 and 5 (about 1 over the window [1, 2] τ, which ω with
        // its relaxation time 5 τ has not left): far more than tenfold apart.
        let group = |zeta: f64, seed: u64, runs: u64| {
            let runs: Vec<Trajectory> = (0..runs)
                .map(|k| {
                    trajectory(
                        rotational_ou(2_000, 0.05, 2, 1.0, zeta, seed + k),
                        0.05,
                        true,
                    )
                })
                .collect();
            analyse_group(&runs.iter().collect::<Vec<_>>(), &o, 5, physics).unwrap()
        };
        let dir = std::env::temp_dir().join(format!("marble-rotation-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let labels = ["γ = 1", "γ = 2", "γ = 3", "γ = 4"];
        // The figure's SVG and its text elements, trimmed, joined by " | ".
        let draw = |groups: &[GroupRotation]| {
            let named: Vec<(String, Option<&GroupRotation>)> = groups
                .iter()
                .zip(labels)
                .map(|(g, l)| (l.to_string(), Some(g)))
                .collect();
            write_outputs(&dir, &named, &serde_json::json!({})).unwrap();
            let svg = std::fs::read_to_string(dir.join("rotation.svg")).unwrap();
            let text = svg
                .split("<text")
                .skip(1)
                .filter_map(|t| {
                    t.split_once('>')
                        .map(|(_, r)| r.split('<').next().unwrap_or("").trim())
                })
                .collect::<Vec<_>>()
                .join(" | ");
            (svg, text)
        };
        let lines = |svg: &str| svg.matches("<polyline").count() + svg.matches("<line").count();
        let (svg, text) = draw(&[group(40.0, 1, 3), group(0.2, 11, 3)]);
        assert!(
            text.contains("γ = 1: Green–Kubo running integral"),
            "{text}"
        );
        assert!(text.contains("γ = 2: Green–Kubo D_r = "), "{text}");
        // The D_r panel (before the correlation panel's title) has no zero tick: log.
        let first = text.split("C(t) =").next().unwrap_or("");
        assert!(
            !first.contains("| 0 |") && !first.contains("| 0.0 |") && first.contains("| 0.1 |"),
            "{text}"
        );
        // Error bars between runs: the same figure from one run per group has none, so at
        // least one line element fewer per plotted point (about 50 per curve, 6 curves).
        let (single, _) = draw(&[group(40.0, 1, 1), group(0.2, 11, 1)]);
        assert!(
            lines(&svg) > lines(&single) + 150,
            "{} against {}",
            lines(&svg),
            lines(&single)
        );
        let many: Vec<GroupRotation> = (0..4).map(|k| group(10.0, 20 + 10 * k, 3)).collect();
        let (_, text) = draw(&many);
        for l in labels {
            assert_eq!(
                text.matches(&format!("| {l} |")).count(),
                2,
                "{l} once per panel: {text}"
            );
        }
        assert!(!text.contains("Green–Kubo D_r = "), "{text}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The FFT orientation correlation (nine rotation-matrix entries) equals the direct O(N²)
    /// sum over time origins of (4 (q·q')² − 1)/3 to rounding (1e-12), for short and
    /// odd lengths and for quaternions that are not normalised; C(0) = 1.
    #[test]
    fn fft_orientation_correlation_equals_direct_quaternion_sum() {
        for (n, seed) in [(1usize, 1u64), (2, 2), (7, 3), (300, 4), (1001, 5)] {
            let s = rotational_ou(n, 0.2, 3, 1.0, 2.0, seed);
            let mut q = s.q;
            for c in q.iter_mut() {
                for x in c.iter_mut() {
                    *x *= 1.0 + 1e-3;
                }
            }
            let qr = [&q[0][..], &q[1][..], &q[2][..], &q[3][..]];
            let a = orientation_correlation(qr);
            let b = orientation_correlation_direct(qr);
            assert!((a[0] - 1.0).abs() < 1e-12 && (b[0] - 1.0).abs() < 1e-12);
            for m in 0..n {
                assert!(
                    (a[m] - b[m]).abs() < 1e-12,
                    "n = {n}, m = {m}: {} vs {}",
                    a[m],
                    b[m]
                );
            }
        }
        // The scalar FFT autocorrelation it is built on, against its own direct sum.
        let x: Vec<f64> = (0..50).map(|k| (k as f64 * 0.37).sin()).collect();
        let (a, b) = (autocorrelation(&x), autocorrelation_direct(&x));
        assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    /// Rotation identities the estimators rely on: the matrix of a quaternion is orthogonal
    /// with determinant 1; exp_rotation turns e_z by the angle about the axis; composing two
    /// rotations about one axis adds the angles; the rotation-vector MSD of the window is
    /// the FFT MSD.
    #[test]
    fn quaternion_rotation_identities() {
        let q = quaternion_product(
            exp_rotation([0.3, -0.2, 0.5]),
            exp_rotation([0.1, 0.7, 0.0]),
        );
        let r = rotation_matrix(q);
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|a| r[a][i] * r[a][j]).sum();
                assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert!((det - 1.0).abs() < 1e-14);
        // A quarter turn about x takes e_z to −e_y.
        let r = rotation_matrix(exp_rotation([std::f64::consts::FRAC_PI_2, 0.0, 0.0]));
        assert!((r[1][2] + 1.0).abs() < 1e-15 && r[2][2].abs() < 1e-15);
        let two = quaternion_product(exp_rotation([0.0, 0.0, 0.4]), exp_rotation([0.0, 0.0, 0.5]));
        let one = exp_rotation([0.0, 0.0, 0.9]);
        assert!((0..4).all(|a| (two[a] - one[a]).abs() < 1e-15));
        let phi = [vec![0.0, 1.0, 3.0], vec![0.0; 3], vec![0.0; 3]];
        let m = mean_squared_displacement(&[&phi[0], &phi[1], &phi[2]]);
        assert!((m[1] - 2.5).abs() < 1e-12 && (m[2] - 9.0).abs() < 1e-12);
    }

    /// The orientation window: 4 t_min, shortened to half the series and to where C falls
    /// below e⁻²; the fit recovers the rate of an exact exponential with any amplitude.
    #[test]
    fn orientation_window_and_fit_of_an_exponential() {
        let (dt, d, amp) = (0.1, 0.05, 0.97);
        let c: Vec<f64> = (0..2000)
            .map(|k| amp * (-2.0 * d * k as f64 * dt).exp())
            .collect();
        assert_eq!(orientation_window(&c, dt, 2.0), Some((2.0, 8.0)));
        // C = e⁻² at t = 20 (less the amplitude): the window ends before, and starts earlier
        // than t_min once it would span less than a factor 2.
        let w = orientation_window(&c, dt, 8.0).unwrap();
        assert!(w.1 < 20.0 && w.1 > 19.0 && w.0 == 8.0, "{w:?}");
        let short = orientation_window(&c, dt, 10.0).unwrap();
        assert!(short.1 == w.1 && short.0 == w.1 / 4.0, "{short:?}");
        let (fit_d, ln_a) = orientation_fit(&c, dt, w).unwrap();
        assert!((fit_d - d).abs() < 1e-12 && (ln_a - amp.ln()).abs() < 1e-12);
        assert_eq!(
            orientation_window(&c[..30], dt, 2.0).map(|w| (w.1 / dt).round()),
            Some(14.0)
        );
        assert_eq!(orientation_window(&c[..3], dt, 2.0), None);
        let mut neg = c.clone();
        neg[50] = -0.1;
        assert_eq!(orientation_fit(&neg, dt, (2.0, 8.0)), None);
    }
}
