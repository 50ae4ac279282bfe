//! Diffusion coefficients three ways (paper section 3): Green–Kubo (Eq. 18), mean squared
//! displacement (Eq. 19) and constant-force drag (Eqs. 20–21), each with an error estimate.
//!
//! Units: positions σ, velocities σ/τ, times τ, D σ²/τ, forces ε/σ, kT ε.

use crate::correlation::{mean_squared_displacement, running_integral, vector_autocorrelation};
use faer::prelude::*;
use faer::Mat;
use marble_core::stats::{block_means, mean};

// The statistics live in marble_core::stats; re-exported here for the estimators' users.
pub use marble_core::stats::{block_estimate, block_values, mean_and_stderr, Estimate};

/// Options of the estimators.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Start of the MSD fit window (τ); the paper fits t > 25 τ.
    pub msd_t_min: f64,
    /// Green–Kubo cut-off t_c (τ): D is the mean of the running integral over [t_c, 2 t_c].
    pub gk_cutoff: f64,
    /// Part of a driven run discarded before the drift is averaged (τ).
    pub drag_transient: f64,
    /// Number of blocks for the within-run error of a single run. GK and MSD get a block error
    /// only when a block spans at least 4 t_c (GK) or 8 t_min (MSD); otherwise none is given.
    pub blocks: usize,
    /// Also report GK and MSD with the periodic box's hydrodynamic tail beyond the window
    /// added ([`crate::theory::vacf_tail_integral`] with the analysis' η), beside the plain
    /// values; off by default, and never applied where L or η is not known.
    pub tail_correction: bool,
    /// Choose t_c per group as the first window from which the GK scan rises by no more than
    /// 2σ ([`flat_from`]); `gk_cutoff` when none is.
    pub gk_cutoff_auto: bool,
    /// The same for the MSD fit's t_min.
    pub msd_t_min_auto: bool,
}

/// ∫ₜ^∞ C(s) ds, the part of the Green–Kubo integral beyond lag t that the estimators add back
/// (None: no correction).
pub type Tail<'a> = Option<&'a dyn Fn(f64) -> f64>;

impl Default for Options {
    fn default() -> Self {
        Options {
            msd_t_min: 25.0,
            gk_cutoff: 25.0,
            drag_transient: 25.0,
            blocks: 5,
            tail_correction: false,
            gk_cutoff_auto: false,
            msd_t_min_auto: false,
        }
    }
}

/// Green–Kubo (Eq. 18): the running integral D(t) = (1/3) ∫₀ᵗ ⟨v(0)·v(t')⟩ dt' of the velocity
/// (of its fluctuations about the mean drift when `driven`: an equilibrium run keeps its mean,
/// which is itself a fluctuation that belongs to the integral), and D = mean of D(t) over
/// [t_c, 2 t_c]. Why a plateau window: the integrand has a t^(−3/2) tail and ever larger noise,
/// so a single endpoint is noisy; averaging over a window of the plateau halves that noise.
/// If the series is shorter than 4 t_c the window is the middle third of the available lags.
///
/// Removing the run's own mean velocity (driven runs) biases the running integral: the
/// centred correlation is C(t) − 2D/T on average (Var v̄ = 2D/T per component for a run of
/// length T), so D(t) → D (1 − 2t/T). The value is corrected for it, D(t)/(1 − 2t/T) over the
/// window; the returned running integral is the raw one. Without the correction a 1500 τ run
/// loses 5 % at the default window [25, 50] τ, a 1000 τ run 7.5 %.
///
/// With `tail`, each D(t) of the window gets the rest of the integral beyond t,
/// D(t) + ∫ₜ^∞ C(s) ds: in a periodic box the slow shear modes keep the integral rising past
/// the window (7 % of D at L = 18 for [25, 50] τ; [`crate::theory::vacf_tail_integral`]).
pub fn green_kubo(v: [&[f64]; 3], dt: f64, t_c: f64, driven: bool, tail: Tail) -> (Vec<f64>, f64) {
    let running = green_kubo_running(v, dt, driven);
    let (lo, hi) = window(running.len(), dt, t_c, 2.0 * t_c);
    let total = dt * v[0].len() as f64;
    let plateau: Vec<f64> = (lo..hi)
        .map(|k| {
            let t = k as f64 * dt;
            let d = if driven {
                running[k] / (1.0 - 2.0 * t / total)
            } else {
                running[k]
            };
            d + tail.map_or(0.0, |f| f(t))
        })
        .collect();
    (running, mean(&plateau))
}

/// The running Green–Kubo integral D(t) = (1/3) ∫₀ᵗ ⟨v(0)·v(t')⟩ dt' (σ²/τ) at every lag, of
/// the velocity about its mean when `driven` ([`green_kubo`]).
pub fn green_kubo_running(v: [&[f64]; 3], dt: f64, driven: bool) -> Vec<f64> {
    let centred: Vec<Vec<f64>> = v
        .iter()
        .map(|c| {
            let m = if driven { mean(c) } else { 0.0 };
            c.iter().map(|x| x - m).collect()
        })
        .collect();
    let refs: Vec<&[f64]> = centred.iter().map(|c| c.as_slice()).collect();
    let acf = vector_autocorrelation(&refs);
    running_integral(&acf, dt).iter().map(|x| x / 3.0).collect()
}

/// The window starts of a window scan (τ): 1, 1.5, 2, 3, 5, 7 × 10ᵏ, from 4 frames up to
/// `max`.
pub fn window_starts(dt: f64, max: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in -3..8 {
        for m in [1.0, 1.5, 2.0, 3.0, 5.0, 7.0] {
            let t = m * 10f64.powi(k);
            if t >= 4.0 * dt && t <= max {
                out.push(t);
            }
        }
    }
    out
}

/// For each window start t, the Green–Kubo plateau over [t, 2t] of the running integral of a
/// series of `n` samples (driven runs corrected as in [`green_kubo`]); None where the window
/// does not fit in the first half of the lags. No fallback: a scan shows only real windows.
pub fn green_kubo_scan(
    running: &[f64],
    dt: f64,
    n: usize,
    driven: bool,
    starts: &[f64],
) -> Vec<Option<f64>> {
    let total = dt * n as f64;
    let usable = (n / 2).min(running.len());
    starts
        .iter()
        .map(|&t| {
            let (lo, hi) = (
                (t / dt).round() as usize,
                (2.0 * t / dt).round() as usize + 1,
            );
            (hi <= usable && lo < hi).then(|| {
                mean(
                    &(lo..hi)
                        .map(|k| {
                            let tk = k as f64 * dt;
                            if driven {
                                running[k] / (1.0 - 2.0 * tk / total)
                            } else {
                                running[k]
                            }
                        })
                        .collect::<Vec<_>>(),
                )
            })
        })
        .collect()
}

/// For each window start t, D from the MSD's straight-line fit over [t, 4t] (the regressor of
/// [`msd_fit`]); None where 4t exceeds half the run.
pub fn msd_scan(msd: &[f64], dt: f64, n: usize, driven: bool, starts: &[f64]) -> Vec<Option<f64>> {
    let total = dt * n.saturating_sub(1) as f64;
    let regressor = |t: f64| if driven { t * (1.0 - t / total) } else { t };
    starts
        .iter()
        .map(|&t| {
            let (lo, hi) = (
                (t / dt).round() as usize,
                (4.0 * t / dt).round() as usize + 1,
            );
            (4.0 * t <= total / 2.0 && hi <= msd.len() && hi >= lo + 2).then(|| {
                let x: Vec<f64> = (lo..hi).map(|m| regressor(m as f64 * dt)).collect();
                line_fit(&x, &msd[lo..hi]).0 / 6.0
            })
        })
        .collect()
}

/// The first window from which a scan is flat: the smallest index i such that no later window
/// j lies more than `k` standard errors above it. `samples[s][i]` is the estimate of
/// independent sample s (a run, or a block of a single run) at window i; the change is judged
/// from the paired differences v_sj − v_si over the samples, whose error is far smaller than
/// either window's own (the windows of one sample share most of their data), so a systematic
/// rise that the noise of the longer windows would hide is resolved. A window needs at least one
/// later window judged this way: the scan's last window is never flat by default.
///
/// The test is one-sided. It assumes that the plain Green–Kubo plateau and MSD slope approach D
/// from below, as they do while the VACF stays positive past the window (the hydrodynamic tail
/// is): what a window can then miss is a later rise, and a later window below it is taken for
/// noise. A negative lobe of the VACF past the window would break that premise; the analysis
/// records the largest fall ([`largest_fall`], `window_scan.*_fall_z`) and warns beyond 3σ.
/// A two-sided test (the first form of this rule) let the noisiest, last windows veto every
/// earlier one: in the paper study's L = 14 box the MSD's last window lay 2.0–2.2σ below the
/// windows from 15 to 100 τ, the rule moved to 150 τ, and D went from 0.00663 ± 0.00010 to
/// 0.00554 ± 0.00082 (docs/validation.md, "A one-sided flatness test").
/// None without two samples at some window and a later one.
pub fn flat_from(samples: &[Vec<Option<f64>>], k: f64) -> Option<usize> {
    let n = samples.iter().map(|s| s.len()).max().unwrap_or(0);
    let at = |i: usize| {
        samples
            .iter()
            .filter(|s| s.get(i).copied().flatten().is_some())
            .count()
    };
    (0..n).find(|&i| {
        if at(i) < 2 {
            return false;
        }
        // Flat if no later window that can be judged lies more than k standard errors above
        // it, and at least one can: a window with nothing after it to judge it by (the scan's
        // last) is not flat by default.
        let z = paired_z(samples, i);
        !z.is_empty() && z.iter().all(|&z| z <= k)
    })
}

/// The z of each later window that can be judged against window i: the mean of the paired
/// differences v_sj − v_si over the samples in units of its standard error (windows with fewer
/// than two pairs are left out; pairs without spread give ±∞, or 0 where they are equal).
fn paired_z(samples: &[Vec<Option<f64>>], i: usize) -> Vec<f64> {
    let n = samples.iter().map(|s| s.len()).max().unwrap_or(0);
    (i + 1..n)
        .filter_map(|j| {
            let d: Vec<f64> = samples
                .iter()
                .filter_map(|s| Some(s.get(j).copied().flatten()? - s.get(i).copied().flatten()?))
                .collect();
            if d.len() < 2 {
                return None;
            }
            let e = mean_and_stderr(&d);
            // Pairs without spread: a difference of exactly zero, or one beyond any error.
            e.stderr.map(|se| {
                if se > 0.0 {
                    e.value / se
                } else if e.value > 0.0 {
                    f64::INFINITY
                } else if e.value < 0.0 {
                    f64::NEG_INFINITY
                } else {
                    0.0
                }
            })
        })
        .collect()
}

/// How far the later windows fall below window i: the smallest z of [`paired_z`] (negative
/// when some later window lies below), None when none can be judged. [`flat_from`] ignores a
/// fall; the analysis records it and warns beyond 3σ, where the premise of a one-sided test
/// (estimators that approach D from below, a VACF that stays positive past the window) fails.
pub fn largest_fall(samples: &[Vec<Option<f64>>], i: usize) -> Option<f64> {
    paired_z(samples, i).into_iter().reduce(f64::min)
}

/// The Green–Kubo plateau window [t₀, t₁] (τ) that [`green_kubo`] uses for a series of `n`
/// samples at spacing `dt` and cut-off `t_c`, and whether it is the requested [t_c, 2 t_c]
/// (false: the series is shorter than 4 t_c and the window fell back to the middle third of
/// the usable lags).
pub fn green_kubo_window(n: usize, dt: f64, t_c: f64) -> ([f64; 2], bool) {
    let (a, b) = window(n, dt, t_c, 2.0 * t_c);
    let requested = (t_c / dt).round() as usize == a && (2.0 * t_c / dt).round() as usize + 1 == b;
    ([a as f64 * dt, (b - 1) as f64 * dt], requested)
}

/// Lag index window [a, b) for times [t0, t1], falling back to the middle third of the
/// usable lags (the first half of the series) when the series is too short.
fn window(n: usize, dt: f64, t0: f64, t1: f64) -> (usize, usize) {
    let usable = (n / 2).max(1);
    let a = (t0 / dt).round() as usize;
    let b = (t1 / dt).round() as usize + 1;
    if b <= usable && a < b {
        (a, b)
    } else {
        let a = usable / 3;
        let b = (2 * usable / 3).max(a + 1).min(n);
        (a.min(b - 1), b)
    }
}

/// Result of the MSD fit.
#[derive(Clone, Debug)]
pub struct MsdFit {
    pub msd: Vec<f64>,
    /// D from the slope: MSD = a + 6 D t.
    pub d: f64,
    pub intercept: f64,
    /// Fit window (τ).
    pub t_range: (f64, f64),
}

/// MSD (Eq. 19) of the unwrapped positions (minus the mean drift when `driven`), and D from a
/// least-squares straight line MSD = a + 6 D t (faer QR) over [t_min, t_max], t_max = 4 t_min,
/// at most T/2 (the statistical error of the MSD grows with the lag, so a short window just
/// past the ballistic regime is the most precise).
///
/// Removing the drift measured from the run's own end points (driven runs) makes each
/// coordinate a Brownian bridge, whose MSD is 2D t (1 − t/T) per component, not 2D t; the fit
/// is therefore MSD = a + 6 D t (1 − t/T) for driven runs (without it a 1500 τ run loses 8 %
/// at the default window [25, 100] τ).
///
/// With `tail`, the slope of the MSD at lag t is 6 D(t) = 6 (D − ∫ₜ^∞ C), still rising in a
/// periodic box; the fit is made to MSD(t) + 6 ∫_{t₀}^{t} ∫ₛ^∞ C ds' ds over the window
/// [t₀, t₁], whose slope is 6D (the constant part goes into the intercept).
pub fn msd_fit(r: [&[f64]; 3], dt: f64, t_min: f64, driven: bool, tail: Tail) -> MsdFit {
    let n = r[0].len();
    let msd = msd_curve(r, driven);
    let total = dt * n.saturating_sub(1) as f64;
    let t_max = (4.0 * t_min).min(total / 2.0);
    let (lo, hi) = window(n, dt, t_min, t_max);
    let hi = hi.max(lo + 2).min(n);
    let lo = lo.min(hi.saturating_sub(2));
    let regressor = |t: f64| if driven { t * (1.0 - t / total) } else { t };
    let mut y = msd[lo..hi].to_vec();
    if let Some(f) = tail {
        // Trapezoid rule over the lags of the window.
        let mut acc = 0.0;
        let mut prev = f(lo as f64 * dt);
        for (k, y) in y.iter_mut().enumerate().skip(1) {
            let next = f((lo + k) as f64 * dt);
            acc += 0.5 * dt * (prev + next);
            prev = next;
            *y += 6.0 * acc;
        }
    }
    let (d, intercept) = line_fit(
        &(lo..hi)
            .map(|m| regressor(m as f64 * dt))
            .collect::<Vec<_>>(),
        &y,
    );
    MsdFit {
        msd,
        d: d / 6.0,
        intercept,
        t_range: (lo as f64 * dt, (hi - 1) as f64 * dt),
    }
}

/// The MSD (σ²) at every lag of the unwrapped positions, minus the drift between the end points
/// when `driven` ([`msd_fit`]).
pub fn msd_curve(r: [&[f64]; 3], driven: bool) -> Vec<f64> {
    let n = r[0].len();
    let detrended: Vec<Vec<f64>> = r
        .iter()
        .map(|c| {
            let drift = if driven && n > 1 {
                (c[n - 1] - c[0]) / (n - 1) as f64
            } else {
                0.0
            };
            c.iter()
                .enumerate()
                .map(|(k, x)| x - c[0] - drift * k as f64)
                .collect()
        })
        .collect();
    let refs: Vec<&[f64]> = detrended.iter().map(|c| c.as_slice()).collect();
    mean_squared_displacement(&refs)
}

/// Least-squares straight line y = a + s x by QR (faer); returns (s, a).
pub fn line_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n < 2 {
        return (0.0, y.first().copied().unwrap_or(0.0));
    }
    let x0 = mean(x);
    let a = Mat::<f64>::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { x[i] - x0 });
    let b = Mat::<f64>::from_fn(n, 1, |i, _| y[i]);
    let sol = a.qr().solve_lstsq(&b);
    let slope = sol[(1, 0)];
    (slope, sol[(0, 0)] - slope * x0)
}

/// Constant-force drag (Eqs. 20–21): D = kT v_rel·F̂/|F| with v_rel the colloid velocity
/// relative to the solvent's mean velocity, averaged after the transient. Returns the estimate
/// with a block-averaging error, or None without a force.
pub fn drag(
    v: [&[f64]; 3],
    u: Option<[&[f64]; 3]>,
    force: [f64; 3],
    kt: f64,
    dt: f64,
    transient: f64,
    blocks: usize,
) -> Option<Estimate> {
    let f = (force[0] * force[0] + force[1] * force[1] + force[2] * force[2]).sqrt();
    if f == 0.0 {
        return None;
    }
    let e = force.map(|q| q / f);
    let n = v[0].len();
    let start = ((transient / dt).round() as usize).min(n.saturating_sub(1));
    let proj: Vec<f64> = (start..n)
        .map(|k| {
            (0..3)
                .map(|a| (v[a][k] - u.map(|u| u[a][k]).unwrap_or(0.0)) * e[a])
                .sum::<f64>()
        })
        .collect();
    let err = mean_and_stderr(&block_means(&proj, blocks)).stderr;
    Some(Estimate {
        value: kt * mean(&proj) / f,
        stderr: err.map(|e| kt * e / f),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    use marble_core::philox::PhiloxRng;

    /// An exact Ornstein–Uhlenbeck velocity: ⟨v_a(0)v_a(t)⟩ = (kT/M) e^(−t/τ_v), so
    /// D = (kT/M) τ_v exactly; positions are the exact integral of v.
    pub(crate) fn ou(
        n: usize,
        dt: f64,
        tau: f64,
        s2: f64,
        seed: u64,
    ) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
        let mut g = PhiloxRng::seeded(seed);
        let a = (-dt / tau).exp();
        let b = (s2 * (1.0 - a * a)).sqrt();
        let mut v: [Vec<f64>; 3] = Default::default();
        let mut r: [Vec<f64>; 3] = Default::default();
        for c in 0..3 {
            let mut x = s2.sqrt() * g.gaussian();
            let mut pos = 0.0;
            for _ in 0..n {
                v[c].push(x);
                r[c].push(pos);
                let xn = a * x + b * g.gaussian();
                pos += 0.5 * dt * (x + xn);
                x = xn;
            }
        }
        (v, r)
    }

    /// Green–Kubo and MSD recover D = (kT/M) τ_v of synthetic OU processes within 3 standard
    /// errors from the scatter of 8 independent realisations. Exact value: ⟨v²⟩/3 · τ_v.
    #[test]
    fn green_kubo_and_msd_recover_ornstein_uhlenbeck_diffusion() {
        let (dt, tau, s2) = (0.1, 2.0, 0.01);
        let exact = s2 * tau;
        let (mut gk, mut ms) = (Vec::new(), Vec::new());
        for seed in 0..8 {
            let (v, r) = ou(100_000, dt, tau, s2, seed + 1);
            let (_, d) = green_kubo([&v[0], &v[1], &v[2]], dt, 10.0 * tau, false, None);
            gk.push(d);
            let fit = msd_fit([&r[0], &r[1], &r[2]], dt, 10.0 * tau, false, None);
            ms.push(fit.d);
        }
        let g = mean_and_stderr(&gk);
        let m = mean_and_stderr(&ms);
        // The OU MSD is 6D[t − τ(1 − e^(−t/τ))]: the slope at t ≫ τ is 6D.
        assert!(
            (g.value - exact).abs() < 3.0 * g.stderr.unwrap(),
            "GK {g:?} vs {exact}"
        );
        assert!(
            (m.value - exact).abs() < 3.0 * m.stderr.unwrap(),
            "MSD {m:?} vs {exact}"
        );
        println!("GK {g:?} MSD {m:?} exact {exact}");
        assert!(g.stderr.unwrap() < 0.05 * exact && m.stderr.unwrap() < 0.05 * exact);
    }

    /// With a drift removed from each run (driven runs), Green–Kubo and MSD still recover the
    /// OU process's D = ⟨v²⟩/3 · τ_v within 3 standard errors (128 runs of T = 250 τ_v), while
    /// the uncorrected estimates, D(t) and a straight-line MSD fit, are low by the expected
    /// 2t/T (GK, 12 % at the window) and about 2t/T (MSD, 20 %), each more than 3 standard errors.
    #[test]
    fn drift_removal_bias_is_corrected_for_driven_runs() {
        let (dt, tau, s2, n) = (0.1, 2.0, 0.01, 5000);
        let exact = s2 * tau;
        let drift = 0.05;
        let (mut gk, mut gk_raw, mut ms, mut ms_raw) = (vec![], vec![], vec![], vec![]);
        for seed in 0..128 {
            let (mut v, mut r) = ou(n, dt, tau, s2, 1000 + seed);
            for k in 0..n {
                v[0][k] += drift;
                r[0][k] += drift * k as f64 * dt;
            }
            let (running, d) = green_kubo([&v[0], &v[1], &v[2]], dt, 10.0 * tau, true, None);
            gk.push(d);
            let (lo, hi) = ((10.0 * tau / dt) as usize, (20.0 * tau / dt) as usize + 1);
            gk_raw.push(running[lo..hi].iter().sum::<f64>() / (hi - lo) as f64);
            let fit = msd_fit([&r[0], &r[1], &r[2]], dt, 10.0 * tau, true, None);
            ms.push(fit.d);
            let t: Vec<f64> = (lo..4 * lo + 1).map(|m| m as f64 * dt).collect();
            ms_raw.push(line_fit(&t, &fit.msd[lo..4 * lo + 1]).0 / 6.0);
        }
        let [g, g_raw, m, m_raw] = [&gk, &gk_raw, &ms, &ms_raw].map(|x| mean_and_stderr(x));
        println!("GK {g:?} raw {g_raw:?}; MSD {m:?} raw {m_raw:?}; exact {exact}");
        for (name, e) in [("GK", &g), ("MSD", &m)] {
            let s = e.stderr.unwrap();
            assert!((e.value - exact).abs() < 3.0 * s, "{name} {e:?} vs {exact}");
        }
        for (name, e) in [("GK", &g_raw), ("MSD", &m_raw)] {
            let s = e.stderr.unwrap();
            assert!(exact - e.value > 3.0 * s, "{name} raw {e:?} vs {exact}");
        }
    }

    /// A velocity whose correlation has a slow part beyond the window, C(t) = s e^{−t/τ} +
    /// s' e^{−t/τ'} per component (two independent OU processes, τ = 2, τ' = 30, the window
    /// [20, 40] τ for GK and [20, 80] τ for MSD), has D = sτ + s'τ'. Given the exact rest of the
    /// integral, ∫ₜ^∞ C = sτ e^{−t/τ} + s'τ' e^{−t/τ'}, GK and MSD recover D within 3 standard
    /// errors (64 runs of 2000 τ); without it GK is low by more than 3 standard errors (by the
    /// mean of s'τ' e^{−t/τ'} over the window, 9 %; the MSD slope, fitted out to 80 τ, loses
    /// about 5 %, too little to resolve here).
    #[test]
    fn tail_beyond_the_window_is_added_back() {
        let (dt, n) = (0.1, 20_000);
        let (tau, s2, tau_slow, s2_slow) = (2.0, 0.01, 30.0, 0.0002);
        let exact = s2 * tau + s2_slow * tau_slow;
        let rest =
            |t: f64| s2 * tau * (-t / tau).exp() + s2_slow * tau_slow * (-t / tau_slow).exp();
        let (mut gk, mut gk_raw, mut ms, mut ms_raw) = (vec![], vec![], vec![], vec![]);
        for seed in 0..64 {
            let (mut v, mut r) = ou(n, dt, tau, s2, 5000 + seed);
            let (vs, rs) = ou(n, dt, tau_slow, s2_slow, 9000 + seed);
            for a in 0..3 {
                for k in 0..n {
                    v[a][k] += vs[a][k];
                    r[a][k] += rs[a][k];
                }
            }
            let vv = [&v[0][..], &v[1][..], &v[2][..]];
            let rr = [&r[0][..], &r[1][..], &r[2][..]];
            gk.push(green_kubo(vv, dt, 20.0, false, Some(&rest)).1);
            gk_raw.push(green_kubo(vv, dt, 20.0, false, None).1);
            ms.push(msd_fit(rr, dt, 20.0, false, Some(&rest)).d);
            ms_raw.push(msd_fit(rr, dt, 20.0, false, None).d);
        }
        let [g, g_raw, m, m_raw] = [&gk, &gk_raw, &ms, &ms_raw].map(|x| mean_and_stderr(x));
        println!("GK {g:?} raw {g_raw:?}; MSD {m:?} raw {m_raw:?}; exact {exact}");
        for (name, e) in [("GK", &g), ("MSD", &m)] {
            let s = e.stderr.unwrap();
            assert!((e.value - exact).abs() < 3.0 * s, "{name} {e:?} vs {exact}");
        }
        let s = g_raw.stderr.unwrap();
        assert!(exact - g_raw.value > 3.0 * s, "GK raw {g_raw:?} vs {exact}");
        assert!(
            m_raw.value < m.value,
            "MSD raw {m_raw:?} against corrected {m:?}"
        );
    }

    /// The plain window scan finds the slow tail without a model: the same two-timescale
    /// process as above (D = sτ + s'τ' = 0.026 σ²/τ, τ' = 30 τ), 64 runs of 2000 τ. The fixed
    /// window [20, 40] τ is low by more than 3 standard errors (the rest s'τ' e^{−t/τ'} is 9 % of
    /// D there); the first window from which the scan rises by no more than 2σ (paired differences
    /// over the runs) recovers D within 3 standard errors, and starts at or beyond τ'.
    #[test]
    fn flat_window_of_the_scan_recovers_a_slow_tail_without_a_model() {
        let (dt, n) = (0.1, 20_000);
        let (tau, s2, tau_slow, s2_slow) = (2.0, 0.01, 30.0, 0.0002);
        let exact = s2 * tau + s2_slow * tau_slow;
        let starts = window_starts(dt, 0.25 * dt * n as f64);
        let mut per_start: Vec<Vec<f64>> = vec![Vec::new(); starts.len()];
        let mut samples = Vec::new();
        let mut fixed = Vec::new();
        for seed in 0..64 {
            let (mut v, _) = ou(n, dt, tau, s2, 5000 + seed);
            let (vs, _) = ou(n, dt, tau_slow, s2_slow, 9000 + seed);
            for a in 0..3 {
                for k in 0..n {
                    v[a][k] += vs[a][k];
                }
            }
            let vv = [&v[0][..], &v[1][..], &v[2][..]];
            let running = green_kubo_running(vv, dt, false);
            let scan = green_kubo_scan(&running, dt, n, false, &starts);
            for (k, d) in scan.iter().enumerate() {
                if let Some(d) = d {
                    per_start[k].push(*d);
                }
            }
            samples.push(scan);
            fixed.push(green_kubo(vv, dt, 20.0, false, None).1);
        }
        let scan: Vec<Option<Estimate>> = per_start
            .iter()
            .map(|x| (x.len() >= 2).then(|| mean_and_stderr(x)))
            .collect();
        let f = mean_and_stderr(&fixed);
        let i = flat_from(&samples, 2.0).expect("a flat window");
        let chosen = scan[i].unwrap();
        println!(
            "fixed [20, 40] τ: {f:?}; flat from {} τ: {chosen:?}; exact {exact}",
            starts[i]
        );
        assert!(exact - f.value > 3.0 * f.stderr.unwrap(), "{f:?}");
        assert!(
            (chosen.value - exact).abs() < 3.0 * chosen.stderr.unwrap(),
            "{chosen:?} vs {exact}"
        );
        assert!(starts[i] >= tau_slow, "flat from {} τ", starts[i]);
    }

    /// A window with no later window to judge it by is not flat: a scan that rises at every
    /// window (paired differences far beyond 2σ) has no flat window, where the vacuous rule
    /// took its last one; a scan flat from its second window is found there.
    #[test]
    fn the_last_window_of_a_scan_is_not_flat_by_default() {
        let rising: Vec<Vec<Option<f64>>> = (0..3)
            .map(|s| (0..6).map(|i| Some(i as f64 + 0.01 * s as f64)).collect())
            .collect();
        assert_eq!(flat_from(&rising, 2.0), None);
        let flat: Vec<Vec<Option<f64>>> = (0..3)
            .map(|s| {
                (0..6)
                    .map(|i| {
                        Some(if i == 0 {
                            0.0
                        } else {
                            1.0 + 0.01 * ((i + s) % 3) as f64
                        })
                    })
                    .collect()
            })
            .collect();
        assert_eq!(flat_from(&flat, 2.0), Some(1));
    }

    /// The flatness test is one-sided ([`flat_from`]). A scan flat from its second window
    /// whose last window lies 2.5 standard errors (of the paired differences) below the
    /// others, the pattern of the paper study's L = 14 MSD: the two-sided rule found no flat
    /// window, the one-sided one finds the second, and [`largest_fall`] reports the fall
    /// (−2.5). With the last window as far above instead, no window before it is flat, and the
    /// last has nothing after it to judge it by.
    #[test]
    fn a_scan_is_flat_from_a_window_that_no_later_window_rises_above() {
        // Four samples; the last window's differences are shift ± 0.208, whose standard error
        // is 0.208·√(4/3)/2 = 0.120.
        let scan = |shift: f64| -> Vec<Vec<Option<f64>>> {
            (0..4)
                .map(|s| {
                    let spread = if s % 2 == 0 { 0.208 } else { -0.208 };
                    (0..6)
                        .map(|i| {
                            Some(match i {
                                0 => 0.0,
                                5 => 1.0 + shift + spread,
                                _ => 1.0 + 0.001 * ((i + s) % 3) as f64,
                            })
                        })
                        .collect()
                })
                .collect()
        };
        let low = scan(-0.3);
        assert_eq!(flat_from(&low, 2.0), Some(1));
        let fall = largest_fall(&low, 1).unwrap();
        assert!((fall + 2.5).abs() < 0.05, "fall {fall}");
        // The old, two-sided rule on the same scan: no window.
        let two_sided = (0..6).find(|&i| {
            let z = paired_z(&low, i);
            !z.is_empty() && z.iter().all(|z| z.abs() <= 2.0)
        });
        assert_eq!(two_sided, None);
        assert_eq!(flat_from(&scan(0.3), 2.0), None);
        // Within the noise both ways, both rules agree.
        assert_eq!(flat_from(&scan(0.0), 2.0), Some(1));
    }

    /// The scans evaluate the same windows as the estimators: at t_c the GK scan equals
    /// [`green_kubo`] and the MSD scan equals [`msd_fit`], to rounding.
    #[test]
    fn window_scans_agree_with_the_estimators_at_their_windows() {
        let (v, r) = ou(4000, 0.1, 2.0, 0.01, 77);
        let vv = [&v[0][..], &v[1][..], &v[2][..]];
        let rr = [&r[0][..], &r[1][..], &r[2][..]];
        for driven in [false, true] {
            let running = green_kubo_running(vv, 0.1, driven);
            let gk = green_kubo_scan(&running, 0.1, 4000, driven, &[20.0])[0].unwrap();
            assert!((gk - green_kubo(vv, 0.1, 20.0, driven, None).1).abs() < 1e-15);
            let msd = msd_curve(rr, driven);
            let m = msd_scan(&msd, 0.1, 4000, driven, &[20.0])[0].unwrap();
            assert!((m - msd_fit(rr, 0.1, 20.0, driven, None).d).abs() < 1e-12);
        }
        // Windows that do not fit are absent, not moved.
        let running = green_kubo_running(vv, 0.1, false);
        assert!(green_kubo_scan(&running, 0.1, 4000, false, &[150.0])[0].is_none());
    }

    #[test]
    fn drag_of_a_constant_drift_is_kt_v_over_f() {
        let v = vec![0.02; 1000];
        let z = vec![0.0; 1000];
        let u = vec![-0.001; 1000];
        let e = drag(
            [&v, &z, &z],
            Some([&u, &z, &z]),
            [2.0, 0.0, 0.0],
            1.0,
            0.1,
            5.0,
            5,
        )
        .unwrap();
        assert!((e.value - 0.021 / 2.0).abs() < 1e-12);
        assert!(drag([&v, &z, &z], None, [0.0; 3], 1.0, 0.1, 5.0, 5).is_none());
    }

    #[test]
    fn line_fit_recovers_a_line() {
        let x: Vec<f64> = (0..50).map(|k| k as f64 * 0.3 + 100.0).collect();
        let y: Vec<f64> = x.iter().map(|x| 2.5 * x - 7.0).collect();
        let (s, a) = line_fit(&x, &y);
        assert!((s - 2.5).abs() < 1e-10 && (a + 7.0).abs() < 1e-8);
    }
}
#[cfg(test)]
mod window_choice {
    use super::tests::ou;
    use super::*;

    /// A measurement of the `auto` rule's power, not a law (docs/validation.md, "How far the
    /// auto window can be trusted"): the process of
    /// `flat_window_of_the_scan_recovers_a_slow_tail_without_a_model` (D = 0.026 σ²/τ, 9 % of
    /// it in a tail of τ' = 30 τ), 30 trials of 2, 3 and 8 runs of 2000 τ. Prints how often the
    /// rule stops before the tail (t < τ') and the mean deviation of the chosen window's D;
    /// fails only if the rule finds no window in more than 10 % of trials.
    #[test]
    #[ignore = "a measurement for docs/validation.md (about 10 s)"]
    fn window_choice_against_the_number_of_runs() {
        let (dt, n) = (0.1, 20_000);
        let exact = 0.01 * 2.0 + 0.0002 * 30.0;
        let starts = window_starts(dt, 0.25 * dt * n as f64);
        for runs in [2u64, 3, 8] {
            let mut chosen = Vec::new();
            for trial in 0..30u64 {
                let samples: Vec<Vec<Option<f64>>> = (0..runs)
                    .map(|s| {
                        let (mut v, _) = ou(n, dt, 2.0, 0.01, 100_000 * trial + s);
                        let (vs, _) = ou(n, dt, 30.0, 0.0002, 700_000 + 100_000 * trial + s);
                        for a in 0..3 {
                            for k in 0..n {
                                v[a][k] += vs[a][k];
                            }
                        }
                        let vv = [&v[0][..], &v[1][..], &v[2][..]];
                        green_kubo_scan(&green_kubo_running(vv, dt, false), dt, n, false, &starts)
                    })
                    .collect();
                if let Some(i) = flat_from(&samples, 2.0) {
                    let d = samples.iter().map(|s| s[i].unwrap()).sum::<f64>() / runs as f64;
                    chosen.push((starts[i], d / exact - 1.0));
                }
            }
            let early = chosen.iter().filter(|c| c.0 < 30.0).count();
            let dev: Vec<f64> = chosen.iter().map(|c| c.1).collect();
            let e = mean_and_stderr(&dev);
            let mut t: Vec<f64> = chosen.iter().map(|c| c.0).collect();
            t.sort_by(f64::total_cmp);
            println!(
                "{runs} runs: a window in {}/30 trials, before τ' in {early}, median start {} τ, D/D_exact − 1 = {:.3} ± {:.3}",
                chosen.len(),
                t[t.len() / 2],
                e.value,
                e.stderr.unwrap_or(f64::NAN)
            );
            assert!(chosen.len() >= 27, "{runs} runs: {} of 30", chosen.len());
        }
    }
}
