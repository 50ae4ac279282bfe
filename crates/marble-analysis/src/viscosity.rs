//! Shear viscosity from the runs of marble-core::viscosity, each with an error bar.
//!
//! Units: η in m/(στ), A in ε/σ, u₀ in σ/τ, P in ε/σ³, V in σ³, kT in ε.

use crate::correlation::{running_integral, vector_autocorrelation};
use crate::diffusion::{block_values, mean_and_stderr, Estimate};

/// Periodic shear: η = ρA/(k² ⟨u₀⟩), k = 2π/L; error by block averaging of u₀ (blocks long
/// against the momentum relaxation time ρ/(ηk²)).
pub fn from_shear(
    u0: &[f64],
    amplitude: f64,
    density: f64,
    length: f64,
    blocks: usize,
) -> Estimate {
    let k = 2.0 * std::f64::consts::PI / length;
    let per: Vec<f64> = block_values(u0, blocks, |b| b.iter().sum::<f64>() / b.len() as f64);
    let m = mean_and_stderr(&per);
    let eta = density * amplitude / (k * k * m.value);
    Estimate {
        value: eta,
        stderr: m.stderr.map(|s| eta * s / m.value.abs()),
    }
}

/// Green–Kubo: η = V/kT · ∫ (1/3) Σ ⟨P_ab(0)P_ab(t)⟩ dt over the three off-diagonal components,
/// the integral averaged over the plateau window [t_c, 2t_c]; error by blocks. Returns the
/// estimate and the running integral.
pub fn green_kubo(
    p: [&[f64]; 3],
    dt: f64,
    volume: f64,
    kt: f64,
    t_c: f64,
    blocks: usize,
) -> (Estimate, Vec<f64>) {
    let eta_of = |p: [&[f64]; 3]| -> (f64, Vec<f64>) {
        let acf = vector_autocorrelation(&p);
        let run: Vec<f64> = running_integral(&acf, dt)
            .iter()
            .map(|x| x * volume / (3.0 * kt))
            .collect();
        let (a, b) = (
            (t_c / dt).round() as usize,
            ((2.0 * t_c / dt).round() as usize + 1).min(run.len()),
        );
        let a = a.min(b.saturating_sub(1));
        (run[a..b].iter().sum::<f64>() / (b - a).max(1) as f64, run)
    };
    let (value, running) = eta_of(p);
    let n = p[0].len() / blocks.max(1);
    let per: Vec<f64> = (0..blocks)
        .map(|k| {
            eta_of([
                &p[0][k * n..(k + 1) * n],
                &p[1][k * n..(k + 1) * n],
                &p[2][k * n..(k + 1) * n],
            ])
            .0
        })
        .collect();
    (
        Estimate {
            value,
            stderr: mean_and_stderr(&per).stderr,
        },
        running,
    )
}

/// Inverse-variance weighted mean of estimates with errors.
pub fn combine(estimates: &[Estimate]) -> Estimate {
    let with: Vec<(f64, f64)> = estimates
        .iter()
        .filter_map(|e| e.stderr.filter(|s| *s > 0.0).map(|s| (e.value, s)))
        .collect();
    if with.is_empty() {
        return mean_and_stderr(&estimates.iter().map(|e| e.value).collect::<Vec<_>>());
    }
    let w: f64 = with.iter().map(|(_, s)| 1.0 / (s * s)).sum();
    let v = with.iter().map(|(x, s)| x / (s * s)).sum::<f64>() / w;
    Estimate {
        value: v,
        stderr: Some(1.0 / w.sqrt()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shear_formula_inverts_a_known_profile() {
        // η = 1.2, ρ = 3, A = 0.05, L = 10: u₀ = ρA/(ηk²).
        let k = 2.0 * std::f64::consts::PI / 10.0;
        let u0 = 3.0 * 0.05 / (1.2 * k * k);
        let e = from_shear(&vec![u0; 1000], 0.05, 3.0, 10.0, 5);
        assert!((e.value - 1.2).abs() < 1e-12);
    }

    #[test]
    fn combined_estimate_weights_by_inverse_variance() {
        let c = combine(&[
            Estimate {
                value: 1.0,
                stderr: Some(0.1),
            },
            Estimate {
                value: 2.0,
                stderr: Some(0.2),
            },
        ]);
        assert!((c.value - 1.2).abs() < 1e-12);
        assert!((c.stderr.unwrap() - (1.0f64 / 125.0).sqrt()).abs() < 1e-12);
    }
}
