//! Time correlation functions by FFT, with direct O(N²) references.
//!
//! Autocorrelation (Wiener–Khinchin, zero-padded so that the circular correlation equals the
//! linear one): C(m) = 1/(N − m) Σ_{k=0}^{N−m−1} x(k) x(k+m).
//! Windowed mean squared displacement (Kneller et al. 1995; Calandrini et al. 2011), as in
//! tidynamics and freud: MSD(m) = S₁(m) − 2 S₂(m), S₁(m) = 1/(N − m) Σ_k [r²(k+m) + r²(k)],
//! S₂(m) = the autocorrelation of r summed over components. Positions must be unwrapped.

use realfft::RealFftPlanner;

/// Autocorrelation C(m), m = 0..N−1, of a scalar series by zero-padded FFT.
pub fn autocorrelation(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let size = (2 * n).next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let forward = planner.plan_fft_forward(size);
    let inverse = planner.plan_fft_inverse(size);
    let mut input = vec![0.0; size];
    input[..n].copy_from_slice(x);
    let mut spectrum = forward.make_output_vec();
    forward
        .process(&mut input, &mut spectrum)
        .expect("sizes match the plan");
    for c in spectrum.iter_mut() {
        *c = realfft::num_complex::Complex::new(c.norm_sqr(), 0.0);
    }
    let mut out = vec![0.0; size];
    inverse
        .process(&mut spectrum, &mut out)
        .expect("sizes match the plan");
    (0..n)
        .map(|m| out[m] / (size as f64 * (n - m) as f64))
        .collect()
}

/// Direct O(N²) autocorrelation (reference for tests).
pub fn autocorrelation_direct(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|m| (0..n - m).map(|k| x[k] * x[k + m]).sum::<f64>() / (n - m) as f64)
        .collect()
}

/// ⟨a(0)·a(t)⟩ of a vector series given as components: the sum of the component ACFs.
pub fn vector_autocorrelation(components: &[&[f64]]) -> Vec<f64> {
    let mut total: Vec<f64> = Vec::new();
    for c in components {
        let acf = autocorrelation(c);
        if total.is_empty() {
            total = acf;
        } else {
            for (t, a) in total.iter_mut().zip(acf) {
                *t += a;
            }
        }
    }
    total
}

/// Windowed MSD(m), m = 0..N−1, of an unwrapped trajectory (components) by FFT.
pub fn mean_squared_displacement(components: &[&[f64]]) -> Vec<f64> {
    let n = components.first().map(|c| c.len()).unwrap_or(0);
    if n == 0 {
        return Vec::new();
    }
    // Subtract the first position: the MSD is translation invariant and this keeps the
    // numbers small (no cancellation for long drifting trajectories).
    let shifted: Vec<Vec<f64>> = components
        .iter()
        .map(|c| c.iter().map(|v| v - c[0]).collect())
        .collect();
    let refs: Vec<&[f64]> = shifted.iter().map(|v| v.as_slice()).collect();
    let d: Vec<f64> = (0..n)
        .map(|k| refs.iter().map(|c| c[k] * c[k]).sum())
        .collect();
    let s2 = vector_autocorrelation(&refs);
    let mut q = 2.0 * d.iter().sum::<f64>();
    let mut msd = vec![0.0; n];
    for m in 0..n {
        if m > 0 {
            q -= d[m - 1] + d[n - m];
        }
        msd[m] = (q / (n - m) as f64 - 2.0 * s2[m]).max(0.0);
    }
    msd[0] = 0.0;
    msd
}

/// Direct O(N²) windowed MSD (reference for tests).
pub fn mean_squared_displacement_direct(components: &[&[f64]]) -> Vec<f64> {
    let n = components.first().map(|c| c.len()).unwrap_or(0);
    (0..n)
        .map(|m| {
            (0..n - m)
                .map(|k| {
                    components
                        .iter()
                        .map(|c| (c[k + m] - c[k]).powi(2))
                        .sum::<f64>()
                })
                .sum::<f64>()
                / (n - m) as f64
        })
        .collect()
}

/// Running trapezoidal integral ∫₀^{t_m} f dt with spacing `dt`.
pub fn running_integral(f: &[f64], dt: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(f.len());
    let mut acc = 0.0;
    for m in 0..f.len() {
        if m > 0 {
            acc += 0.5 * dt * (f[m - 1] + f[m]);
        }
        out.push(acc);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize, seed: u64) -> Vec<f64> {
        // A correlated test signal from a simple LCG-driven AR(1).
        let mut s = seed;
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                x = 0.9 * x + u;
                x + 3.0
            })
            .collect()
    }

    #[test]
    fn fft_autocorrelation_equals_direct() {
        for n in [1usize, 2, 7, 64, 1000, 1023] {
            let x = series(n, n as u64);
            let a = autocorrelation(&x);
            let b = autocorrelation_direct(&x);
            let scale = b[0].abs().max(1.0);
            for m in 0..n {
                assert!(
                    (a[m] - b[m]).abs() < 1e-10 * scale,
                    "n={n} m={m}: {} vs {}",
                    a[m],
                    b[m]
                );
            }
        }
    }

    #[test]
    fn fft_msd_equals_direct() {
        for n in [1usize, 3, 100, 777] {
            let (x, y, z) = (series(n, 1), series(n, 2), series(n, 3));
            // Drifting, large coordinates (unwrapped positions far from the origin).
            let x: Vec<f64> = x
                .iter()
                .enumerate()
                .map(|(k, v)| v + 1e4 + 0.01 * k as f64)
                .collect();
            let comps: [&[f64]; 3] = [&x, &y, &z];
            let a = mean_squared_displacement(&comps);
            let b = mean_squared_displacement_direct(&comps);
            for m in 0..n {
                assert!(
                    (a[m] - b[m]).abs() < 1e-10 * b[m].max(1.0),
                    "n={n} m={m}: {} vs {}",
                    a[m],
                    b[m]
                );
            }
        }
    }

    #[test]
    fn running_integral_of_a_constant_is_linear() {
        let r = running_integral(&[2.0; 5], 0.5);
        assert_eq!(r, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
    }
}
