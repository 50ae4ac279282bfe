//! Hydrodynamic theory the measurements are compared with (`../shared/reference/theory.md`).
//!
//! Units: kT (ε), η (m/(στ)), R, L, b (σ), ρ_m (m/σ³), D (σ²/τ), t (τ).

use std::f64::consts::PI;

/// Hasimoto's constant of the 1/L term for a simple cubic lattice (Hasimoto 1959).
pub const HASIMOTO_XI: f64 = 2.837297;

/// Translational D of a no-slip sphere in a periodic cube, paper Eq. 22 (Hasimoto 1959):
/// D(L) = kT/(6πηR) [1 − 2.837297 (R/L) + 4.18879 (R/L)³].
///
/// ```
/// // theory.md: R = 3, η = 1.23, kT = 1 → D(20) = 0.008462, D(40) = 0.011343.
/// let d = marble_analysis::theory::hasimoto(1.0, 1.23, 3.0, 20.0);
/// assert!((d - 0.008462).abs() < 1e-6);
/// ```
pub fn hasimoto(kt: f64, eta: f64, radius: f64, length: f64) -> f64 {
    let x = radius / length;
    kt / (6.0 * PI * eta * radius) * (1.0 - HASIMOTO_XI * x + 4.18879 * x.powi(3))
}

/// Eq. 22 with its next term, −27.36 (R/L)⁶ (Yeh–Hummer 2004; Sangani–Acrivos).
pub fn hasimoto_with_next_term(kt: f64, eta: f64, radius: f64, length: f64) -> f64 {
    let x = radius / length;
    hasimoto(kt, eta, radius, length) - kt / (6.0 * PI * eta * radius) * 27.36 * x.powi(6)
}

/// Stokes friction with Navier slip length b (Basset): ζ = 6πηR (1 + 2b/R)/(1 + 3b/R);
/// b = ∞ gives 4πηR.
pub fn stokes_friction(eta: f64, radius: f64, slip: f64) -> f64 {
    if slip.is_infinite() {
        return 4.0 * PI * eta * radius;
    }
    6.0 * PI * eta * radius * (1.0 + 2.0 * slip / radius) / (1.0 + 3.0 * slip / radius)
}

/// D in a periodic cube for a sphere with slip length b: the unbounded kT/ζ(b) minus the
/// boundary-condition-independent 1/L correction kT ξ/(6πηL). For b = 0 this is Hasimoto's
/// series to first order; the higher terms depend on the boundary condition and are omitted.
pub fn diffusion_with_slip(kt: f64, eta: f64, radius: f64, length: f64, slip: f64) -> f64 {
    kt / stokes_friction(eta, radius, slip) - kt * HASIMOTO_XI / (6.0 * PI * eta * length)
}

/// The effective slip length of a measured D in a box of side L: inverts
/// [`diffusion_with_slip`]. Returns 0 for D at or below the no-slip value (b < 0 is reported as
/// is) and +∞ at or above the perfect-slip value.
pub fn slip_length_from_diffusion(kt: f64, eta: f64, radius: f64, length: f64, d: f64) -> f64 {
    let d_inf = d + kt * HASIMOTO_XI / (6.0 * PI * eta * length);
    let f = kt / d_inf / (6.0 * PI * eta * radius);
    if f <= 2.0 / 3.0 {
        return f64::INFINITY;
    }
    radius * (1.0 - f) / (3.0 * f - 2.0)
}

/// The no-slip hydrodynamic radius R_h of a measured D in a box of side L: the radius for
/// which Hasimoto's Eq. 22 gives D (bisection; D(R) decreases monotonically for R < 0.4 L).
/// The marble's friction acts on beads up to r_c beyond its surface, so its R_h can exceed R.
/// Returns None for D outside the range Eq. 22 covers (R_h between 0.01 L and 0.4 L).
///
/// ```
/// let d = marble_analysis::theory::hasimoto(1.0, 1.23, 3.5, 14.0);
/// let r = marble_analysis::theory::hydrodynamic_radius(1.0, 1.23, 14.0, d).unwrap();
/// assert!((r - 3.5).abs() < 1e-9);
/// ```
pub fn hydrodynamic_radius(kt: f64, eta: f64, length: f64, d: f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.01 * length, 0.4 * length);
    let f = |r: f64| hasimoto(kt, eta, r, length) - d;
    if !d.is_finite() || f(lo) < 0.0 || f(hi) > 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Rotational D in a periodic cube: D_r(L) = kT(1 + 3b/R)/(8πηR³) [1 − (4π/3)R³/L³].
pub fn rotational_diffusion(kt: f64, eta: f64, radius: f64, length: f64, slip: f64) -> f64 {
    let slip_factor = if slip.is_infinite() {
        f64::INFINITY
    } else {
        1.0 + 3.0 * slip / radius
    };
    kt * slip_factor / (8.0 * PI * eta * radius.powi(3))
        * (1.0 - 4.0 * PI / 3.0 * (radius / length).powi(3))
}

/// Long-time tail of the normalised translational VACF (Alder–Wainwright), Eq. 16 normalised:
/// C_v(t) ≈ (2M/(3ρ_m)) [4π(D + ν)t]^(−3/2), ν = η/ρ_m.
pub fn translational_tail(mass: f64, rho_m: f64, eta: f64, d: f64, t: f64) -> f64 {
    let nu = eta / rho_m;
    2.0 * mass / (3.0 * rho_m) * (4.0 * PI * (d + nu) * t).powf(-1.5)
}

/// Long-time tail of the normalised rotational VACF (no-slip limit):
/// C_ω(t) ≈ π I / [32 ρ_m (πνt)^(5/2)].
pub fn rotational_tail(inertia: f64, rho_m: f64, eta: f64, t: f64) -> f64 {
    let nu = eta / rho_m;
    PI * inertia / (32.0 * rho_m * (PI * nu * t).powf(2.5))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference numbers of theory.md (R = 3, η = 1.23, kT = 1).
    #[test]
    fn hasimoto_values_match_theory_reference() {
        let d0 = 1.0 / (6.0 * PI * 1.23 * 3.0);
        assert!((d0 - 0.014377).abs() < 1e-6);
        assert!((1.0 / (4.0 * PI * 1.23 * 3.0) - 0.021566).abs() < 1e-6);
        for (l, d) in [
            (20.0, 0.008462),
            (30.0, 0.010359),
            (40.0, 0.011343),
            (60.0, 0.012345),
        ] {
            assert!(
                (hasimoto(1.0, 1.23, 3.0, l) - d).abs() < 1e-6,
                "L = {l}: {}",
                hasimoto(1.0, 1.23, 3.0, l)
            );
            let next = hasimoto_with_next_term(1.0, 1.23, 3.0, l);
            assert!(next < hasimoto(1.0, 1.23, 3.0, l) && (next - d).abs() < 6e-6);
        }
        assert!(
            (rotational_diffusion(1.0, 1.23, 3.0, f64::INFINITY, 0.0) - 1.1981e-3).abs() < 1e-7
        );
    }

    #[test]
    fn slip_length_inversion_round_trips() {
        for b in [0.0, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0] {
            let d = diffusion_with_slip(1.0, 1.23, 3.0, 20.0, b);
            let back = slip_length_from_diffusion(1.0, 1.23, 3.0, 20.0, d);
            assert!((back - b).abs() < 1e-9 * b.max(1.0), "b = {b}: {back}");
        }
        let full = diffusion_with_slip(1.0, 1.23, 3.0, 20.0, f64::INFINITY);
        assert!(slip_length_from_diffusion(1.0, 1.23, 3.0, 20.0, full * 1.01).is_infinite());
    }
}
