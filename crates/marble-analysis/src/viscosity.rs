//! Shear viscosity from the runs of marble-core::viscosity, each with an error bar.
//!
//! Units: η in m/(στ), A in ε/σ, u₀ in σ/τ, P in ε/σ³, V in σ³, kT in ε.

use crate::correlation::{running_integral, vector_autocorrelation};
use marble_core::stats::{block_estimate, block_means, mean, mean_and_stderr, Estimate};

/// Inverse-variance weighted mean of estimates of η with errors
/// ([`marble_core::stats::inverse_variance_mean`]).
pub use marble_core::stats::inverse_variance_mean as combine;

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
    let m = mean_and_stderr(&block_means(u0, blocks));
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
        (mean(&run[a..b]), run)
    };
    let (value, running) = eta_of(p);
    let per = block_estimate(p, blocks, |b| eta_of(b).0);
    (
        Estimate {
            value,
            stderr: mean_and_stderr(&per).stderr,
        },
        running,
    )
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
}
