//! Hydrodynamic theory the measurements are compared with. Reference values with their sources:
//! `data/reference/theory.toml`.
//!
//! Units: kT (ε), η (m/(στ)), R, L, b (σ), ρ_m (m/σ³), D (σ²/τ), t (τ).

use std::f64::consts::PI;

/// Hasimoto's constant of the 1/L term for a simple cubic lattice (Hasimoto 1959).
pub const HASIMOTO_XI: f64 = 2.837297;

/// Translational D of a no-slip sphere in a periodic cube, paper Eq. 22 (Hasimoto 1959):
/// D(L) = kT/(6πηR) [1 − 2.837297 (R/L) + 4.18879 (R/L)³].
///
/// ```
/// // data/reference/theory.toml: R = 3, η = 1.23, kT = 1 → D(20) = 0.008462, D(40) = 0.011343.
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

/// The part of the Green–Kubo integral beyond time t, ∫ₜ^∞ C(s) ds with C(s) = ⟨v_x(s) v_x(0)⟩,
/// that the colloid's velocity autocorrelation still holds in a periodic cube through the slow
/// transverse momentum modes of the fluid:
///
/// ∫ₜ^∞ C ds ≈ (2 kT / (3 ρ_m L³)) Σ_{k ≠ 0} j₀(kR)² e^{−ν k² t} / (ν k²),
/// k = 2π n / L, ν = η / ρ_m, j₀(x) = sin x / x.
///
/// Derivation: an impulse p of the colloid spreads into the fluid's shear modes; mode k holds
/// (I − k̂k̂) p / (ρ_m L³), 2/3 of a component on average over its shell, and decays as
/// e^{−νk²t}. For t ≫ R²/ν the colloid moves with the fluid around it, averaged over its
/// surface (Faxén, no slip: j₀(kR)), and the impulse entered each mode through the same surface
/// average: C(t) = (kT/(ρ_m L³)) Σ (2/3) j₀² e^{−νk²t}, with ⟨v_x p_x⟩ = kT. The k = 0 mode is
/// absent (zero total momentum). For R → 0 and L → ∞ the sum becomes the Alder–Wainwright tail,
/// ∫ₜ^∞ (2kT/(3ρ_m)) (4πνs)^{−3/2} ds = (4kT/(3ρ_m)) (4πν)^{−3/2} t^{−1/2} (tested).
///
/// Size for marble's colloid (R = 3, ρ_m = 3, η = 1.22) averaged over the default window
/// [25, 50] τ: 0.5 % of D at L = 11, 3 % at L = 14, 7 % at L = 18, 10 % at L = 20. A Green–Kubo
/// integral cut off there (or an MSD slope fitted over [25, 100] τ) is low by that much unless
/// it is corrected, which `analyze` does by default (docs/validation.md).
///
/// ```
/// use marble_analysis::theory::vacf_tail_integral;
/// // L = 18 at t = 25 τ: 0.0011 σ²/τ, 13 % of the colloid's D there; gone by 150 τ.
/// let tail = vacf_tail_integral(25.0, 18.0, 1.2216, 3.0, 1.0, 3.0);
/// assert!((tail - 0.00110).abs() < 0.00002);
/// assert!(vacf_tail_integral(150.0, 18.0, 1.2216, 3.0, 1.0, 3.0) < 1e-5);
/// ```
pub fn vacf_tail_integral(
    t: f64,
    length: f64,
    eta: f64,
    density: f64,
    kt: f64,
    radius: f64,
) -> f64 {
    let nu = eta / density;
    let k1 = 2.0 * PI / length;
    // Modes with ν k² t > 40 contribute below e⁻⁴⁰; at most 48 modes per direction.
    let nmax = ((40.0 / (nu * t.max(1e-9))).sqrt() / k1).ceil().min(48.0) as i64;
    // The terms depend on |n|² only: count the lattice vectors of each shell first.
    let mut shells = vec![0u32; (3 * nmax * nmax + 1) as usize];
    for a in -nmax..=nmax {
        for b in -nmax..=nmax {
            for c in -nmax..=nmax {
                shells[(a * a + b * b + c * c) as usize] += 1;
            }
        }
    }
    let mut sum = 0.0;
    for (n2, &count) in shells.iter().enumerate().skip(1) {
        if count == 0 {
            continue;
        }
        let k2 = k1 * k1 * n2 as f64;
        let kr = k2.sqrt() * radius;
        let j0 = if kr > 0.0 { kr.sin() / kr } else { 1.0 };
        sum += count as f64 * j0 * j0 * (-nu * k2 * t).exp() / (nu * k2);
    }
    2.0 * kt / (3.0 * density * length.powi(3)) * sum
}

/// Volume fraction φ = (4π/3)(R/L)³ of one sphere of radius R in a cube of side L.
pub fn volume_fraction(radius: f64, length: f64) -> f64 {
    4.0 * PI / 3.0 * (radius / length).powi(3)
}

/// Eq. 22 restated for what marble measures: the colloid's drift (or diffusion) relative to
/// the solvent's mean velocity ū, with the external force F balanced by −F/N_s on every bead:
/// D_rel = D_Hasimoto / (1 − φ)², φ = (4π/3)(R/L)³.
///
/// Derivation (Stokes flow is linear, so only the definitions of force and velocity differ):
/// 1. Force. In Hasimoto's (and Sangani–Acrivos') periodic array the force F_H on each sphere
///    is balanced by a mean pressure gradient G over the whole cell, F_H = G L³. marble's
///    balance is a body force on the fluid only, F/(L³(1 − φ)) per volume. Written as a
///    pressure gradient it also acts on the sphere's own volume (the buoyancy of the mean
///    gradient), so it is Hasimoto's problem with F_H = F/(1 − φ).
/// 2. Velocity. Hasimoto's U is the sphere's velocity relative to the frame in which the cell
///    average of the velocity vanishes, sphere interior included (the superficial velocity of
///    flow through a fixed array): U = V − [φV + (1 − φ)ū] = (1 − φ)(V − ū).
///
/// Together V − ū = F_H ⋅ (D_H/kT)/(1 − φ) = F D_H/(kT (1 − φ)²). To first order this adds
/// 2φ D_H, i.e. 8.38 (R/L)³ to the bracket of Eq. 22: the same order as its (R/L)³ term, which
/// is why the frame matters only in small boxes (+19 % at R/L = 0.27, +2.9 % at R/L = 0.15).
///
/// ```
/// use marble_analysis::theory::{hasimoto, hasimoto_relative, volume_fraction};
/// let (r, l) = (3.0, 11.0);
/// let phi = volume_fraction(r, l);
/// assert!((phi - 0.084971).abs() < 1e-6);
/// let ratio = hasimoto_relative(1.0, 1.2216, r, l) / hasimoto(1.0, 1.2216, r, l);
/// assert!((ratio - 1.0 / (1.0 - phi).powi(2)).abs() < 1e-12);
/// ```
pub fn hasimoto_relative(kt: f64, eta: f64, radius: f64, length: f64) -> f64 {
    let phi = volume_fraction(radius, length);
    hasimoto(kt, eta, radius, length) / ((1.0 - phi) * (1.0 - phi))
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

/// The effective slip length of a D measured as marble measures it, relative to the solvent
/// with F balanced by −F/N_s on every bead: D × (1 − φ)² is Hasimoto's frame
/// ([`hasimoto_relative`]), then [`slip_length_from_diffusion`]. The frame factor is
/// kinematics and holds for any surface; the (R/L)³ term of Eq. 22 depends on the boundary
/// condition and stays omitted, which reads the exact no-slip value as b ≈ 4.19 R (R/L)³
/// (0.12 σ at R = 3, L = 14; 0.26 σ at L = 11; 0.06 σ at L = 18).
///
/// ```
/// use marble_analysis::theory::{diffusion_with_slip, slip_length_from_relative_diffusion, volume_fraction};
/// let (r, l) = (3.0, 14.0);
/// let d_rel = diffusion_with_slip(1.0, 1.25, r, l, 0.4) / (1.0 - volume_fraction(r, l)).powi(2);
/// assert!((slip_length_from_relative_diffusion(1.0, 1.25, r, l, d_rel) - 0.4).abs() < 1e-9);
/// ```
pub fn slip_length_from_relative_diffusion(
    kt: f64,
    eta: f64,
    radius: f64,
    length: f64,
    d: f64,
) -> f64 {
    let f = (1.0 - volume_fraction(radius, length)).powi(2);
    slip_length_from_diffusion(kt, eta, radius, length, d * f)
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
    invert_radius(|r| hasimoto(kt, eta, r, length), length, d)
}

/// As [`hydrodynamic_radius`], but inverting [`hasimoto_relative`], the form of Eq. 22 for
/// marble's measurement (drift relative to the solvent). A sphere's R_h should not depend on L;
/// this form is the one that stays consistent across box sizes (docs/validation.md).
///
/// ```
/// let d = marble_analysis::theory::hasimoto_relative(1.0, 1.23, 3.2, 11.0);
/// let r = marble_analysis::theory::hydrodynamic_radius_relative(1.0, 1.23, 11.0, d).unwrap();
/// assert!((r - 3.2).abs() < 1e-9);
/// ```
pub fn hydrodynamic_radius_relative(kt: f64, eta: f64, length: f64, d: f64) -> Option<f64> {
    invert_radius(|r| hasimoto_relative(kt, eta, r, length), length, d)
}

/// Bisection for the radius at which `model` (decreasing in R on [0.01 L, 0.4 L]) equals d.
fn invert_radius(model: impl Fn(f64) -> f64, length: f64, d: f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.01 * length, 0.4 * length);
    let f = |r: f64| model(r) - d;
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

/// Rotational friction of a sphere with Navier slip length b (Basset): ζ_r = 8πηR³/(1 + 3b/R);
/// b = ∞ gives 0 (the fluid exerts no torque on a perfectly slipping sphere).
pub fn rotational_friction(eta: f64, radius: f64, slip: f64) -> f64 {
    if slip.is_infinite() {
        return 0.0;
    }
    8.0 * PI * eta * radius.powi(3) / (1.0 + 3.0 * slip / radius)
}

/// The periodic cube's correction to the rotational D, kT/(6ηL³) (1/τ), subtracted from the
/// unbounded value.
///
/// Source: Linke, Köfinger & Hummer, J. Phys. Chem. Lett. 9, 2874–2878 (2018), "Rotational
/// diffusion depends on box size in molecular dynamics simulations", doi:10.1021/acs.jpclett.8b01090: the lattice sum of
/// rotlets with zero mean vorticity gives D_r(L) = D_r⁰ − kT/(6ηL³), for no slip
/// D_r⁰ [1 − (4π/3) R³/L³]. The correction comes from the rotlet far field and the uniform
/// counter-rotation of the background only, so (like Hasimoto's 1/L term for translation) it
/// does not depend on the sphere's boundary condition: the exterior flow of a rotating sphere
/// is a pure rotlet of strength T for any slip length, and a sphere in a uniform vorticity
/// field turns with half of it for any slip length. Higher orders are O((R/L)⁶)… and are omitted.
pub fn rotational_box_correction(kt: f64, eta: f64, length: f64) -> f64 {
    kt / (6.0 * eta * length.powi(3))
}

/// Rotational D (1/τ) in a periodic cube for a sphere with slip length b:
/// D_r(L) = kT (1 + 3b/R)/(8πηR³) − kT/(6ηL³) ([`rotational_friction`],
/// [`rotational_box_correction`]). For no slip this is kT/(8πηR³) [1 − (4π/3)R³/L³];
/// b = ∞ gives ∞ (no torque from the fluid).
///
/// ```
/// use marble_analysis::theory::rotational_diffusion;
/// // data/reference/theory.toml: R = 3, η = 1.23, kT = 1 → 1.1981e-3 unbounded, no slip.
/// let d = rotational_diffusion(1.0, 1.23, 3.0, f64::INFINITY, 0.0);
/// assert!((d - 1.1981e-3).abs() < 1e-7);
/// let phi = 4.0 * std::f64::consts::PI / 3.0 * (3.0f64 / 11.0).powi(3);
/// assert!((rotational_diffusion(1.0, 1.23, 3.0, 11.0, 0.0) - d * (1.0 - phi)).abs() < 1e-15);
/// ```
pub fn rotational_diffusion(kt: f64, eta: f64, radius: f64, length: f64, slip: f64) -> f64 {
    let friction = rotational_friction(eta, radius, slip);
    if friction == 0.0 {
        return f64::INFINITY;
    }
    kt / friction - rotational_box_correction(kt, eta, length)
}

/// The Navier slip length b (σ) of a measured rotational D in a box of side L: inverts
/// [`rotational_diffusion`], b = (R/3) [(D_r + kT/(6ηL³)) 8πηR³/kT − 1]. Linear in D_r, so
/// every finite D_r has a finite b; D_r below the no-slip value gives b < 0, reported as is.
/// None for a D_r that is not finite.
///
/// ```
/// use marble_analysis::theory::{rotational_diffusion, slip_length_from_rotational_diffusion};
/// let d = rotational_diffusion(1.0, 1.23, 3.0, 11.0, 0.4);
/// let b = slip_length_from_rotational_diffusion(1.0, 1.23, 3.0, 11.0, d).unwrap();
/// assert!((b - 0.4).abs() < 1e-12);
/// ```
pub fn slip_length_from_rotational_diffusion(
    kt: f64,
    eta: f64,
    radius: f64,
    length: f64,
    d_r: f64,
) -> Option<f64> {
    if !d_r.is_finite() {
        return None;
    }
    let unbounded = d_r + rotational_box_correction(kt, eta, length);
    Some(radius / 3.0 * (unbounded * 8.0 * PI * eta * radius.powi(3) / kt - 1.0))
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

/// Intrinsic viscosity [η] of a dilute suspension of force- and torque-free Navier-slip spheres
/// of radius `radius` and slip length `slip` (σ; `f64::INFINITY` = perfect slip):
/// η_eff = η (1 + [η] φ + O(φ²)) with [η] = (5/2)(1 + 2λ)/(1 + 5λ), λ = b/R.
///
/// Source: the sphere's stresslet in a pure straining flow E·x. With Lamb's solution
/// u = E·x + A R³ x (x·E·x)/r⁵ + B R⁵ [E·x/r⁵ − (5/2) x (x·E·x)/r⁷], impermeability u·n = 0 at
/// r = R gives A = 3B/2 − 1, and the Navier condition u_t = (b/η) σ_t (the tangential traction
/// there is η (2 + 2A − 8B)(E·n)_t, the tangential velocity R (1 + B)(E·n)_t) gives
/// B = −1/(1 + 5λ), A = −(5/2)(1 + 2λ)/(1 + 5λ). The stresslet S = −(8/3)πηR³ A E, and
/// Batchelor's particle stress n S added to 2ηE gives [η] = S/((4π/3)R³ · 2ηE). Limits:
/// λ = 0 Einstein's 5/2 (Einstein 1906, corrected 1911, Ann. Phys. 34, 591); λ → ∞ the value 1
/// of Taylor's drop formula [η] = (5p + 2)/(2(p + 1)) at viscosity ratio p = 0 (a bubble, whose
/// surface is free of tangential stress; G. I. Taylor, Proc. R. Soc. A 138, 41 (1932)). The
/// same λ makes the drag 6πηR(1 + 2λ)/(1 + 3λ) ([`stokes_friction`]).
pub fn intrinsic_viscosity(radius: f64, slip: f64) -> f64 {
    if slip.is_infinite() {
        return 1.0;
    }
    let l = slip / radius;
    2.5 * (1.0 + 2.0 * l) / (1.0 + 5.0 * l)
}

/// Short-time self-diffusion of no-slip hard spheres at small volume fraction φ,
/// D_s = D₀ (1 − 1.83 φ) (Batchelor, J. Fluid Mech. 74, 1 (1976)); valid to O(φ) for φ ≲ 0.1,
/// at times after the momentum of a sphere has diffused over its radius (t ≫ R²/ν) and before
/// it has moved a fraction of the spacing.
pub fn short_time_self_diffusion(d0: f64, phi: f64) -> f64 {
    d0 * (1.0 - 1.83 * phi)
}

/// Mean sedimentation velocity of a random dilute suspension of no-slip spheres, U/U₀ =
/// 1 − 6.55 φ (Batchelor, J. Fluid Mech. 52, 245 (1972)), relative to the zero-volume-flux frame.
pub fn hindered_settling(phi: f64) -> f64 {
    1.0 - 6.55 * phi
}

/// Far-field mobilities of two equal no-slip spheres at centre distance r (σ), both pushed by
/// the same force F: each moves at (F/(6πηR)) × the returned (along, across) the line of
/// centres: A₁₁ + A₁₂ = 1 + 3/(2ρ) − 1/ρ³ − 15/(4ρ⁴) and B₁₁ + B₁₂ = 1 + 3/(4ρ) + 1/(2ρ³)
/// − 17/(16ρ⁶), ρ = r/R, to O(ρ⁻⁶) (Batchelor, J. Fluid Mech. 74, 1 (1976), Eqs. 3.5–3.6 at
/// λ = 1: A₁₁ = 1 − 60λ³/((1 + λ)⁴ s⁴), A₁₂ = 3/(2s) − 2(1 + λ²)/((1 + λ)² s³), B₁₁ =
/// 1 − 68λ⁵/((1 + λ)⁶ s⁶), B₁₂ = 3/(4s) + (1 + λ²)/((1 + λ)² s³)); in an unbounded fluid.
pub fn pair_mobility_far_field(radius: f64, r: f64) -> (f64, f64) {
    let rho = r / radius;
    let along = 1.0 + 1.5 / rho - rho.powi(-3) - 3.75 * rho.powi(-4);
    let across = 1.0 + 0.75 / rho + 0.5 * rho.powi(-3) - (17.0 / 16.0) * rho.powi(-6);
    (along, across)
}

/// ∫_X^∞ sin²x/x² dx = sin²X/X + π/2 − Si(2X) (integration by parts), Si by Simpson's rule.
fn sinc2_tail(x: f64) -> f64 {
    if x <= 0.0 {
        return std::f64::consts::FRAC_PI_2;
    }
    let b = 2.0 * x;
    let n = (2 * (b * 20.0).ceil() as usize).max(200);
    let h = b / n as f64;
    let f = |t: f64| if t == 0.0 { 1.0 } else { t.sin() / t };
    let mut si = f(0.0) + f(b);
    for k in 1..n {
        si += if k % 2 == 1 { 4.0 } else { 2.0 } * f(k as f64 * h);
    }
    si *= h / 3.0;
    x.sin().powi(2) / x + std::f64::consts::FRAC_PI_2 - si
}

/// Rotne–Prager–Yamakawa mobilities of two equal spheres of radius `radius` at separation
/// vector `d` (σ) in a periodic cubic box of side `box_length`, with zero mean velocity (the
/// k = 0 term left out: marble's balance force on the solvent), in units of 1/(6πηR):
/// (self, pair), μ_11 and μ_12, each a 3×3 tensor.
///
/// The Fourier form of the RPY tensor, μ_ij(r) = (1/(ηV)) Σ_{k≠0} (I − k̂k̂) sinc²(kR)
/// e^{ik·r}/k² (the Fourier form of RPY for spheres that do not overlap; Beenakker, J. Chem.
/// Phys. 85, 1581 (1986), sums the same lattice sum by Ewald's method), summed
/// over the reciprocal lattice k = 2πn/L with |n| ≤ `n_max`; the self term's rest beyond is
/// added as its continuum integral (2R/π)(I) ∫_K^∞ sinc²(kR) dk. Its self term is Hasimoto's
/// 1 − 2.8373 R/L + (4π/3)(R/L)³ (Hasimoto, J. Fluid Mech. 5, 317 (1959)) to O((R/L)⁶); its
/// pair term tends to the RPY tensor of an unbounded fluid, (3R/4r)[(1 + 2R²/3r²) I +
/// (1 − 2R²/r²) r̂r̂], as L → ∞ (both tested). RPY is exact to O(r⁻³) in the pair; for the
/// two-sphere terms beyond, see [`pair_mobility_periodic_drift`]. The sum has (2n_max + 1)³
/// terms: n_max = 48 gives the self term to 10⁻⁵ at R/L = 0.1.
pub fn rpy_periodic(
    radius: f64,
    d: [f64; 3],
    box_length: f64,
    n_max: i64,
) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let two_pi_l = 2.0 * std::f64::consts::PI / box_length;
    let volume = box_length.powi(3);
    let pref = 6.0 * std::f64::consts::PI * radius / volume;
    let mut m_self = [[0.0; 3]; 3];
    let mut m_pair = [[0.0; 3]; 3];
    let n2max = n_max * n_max;
    for i in -n_max..=n_max {
        for j in -n_max..=n_max {
            for l in -n_max..=n_max {
                let n2 = i * i + j * j + l * l;
                if n2 == 0 || n2 > n2max {
                    continue;
                }
                let k = [
                    i as f64 * two_pi_l,
                    j as f64 * two_pi_l,
                    l as f64 * two_pi_l,
                ];
                let k2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
                let kk = k2.sqrt();
                let x = kk * radius;
                let sinc = x.sin() / x;
                let w = pref * sinc * sinc / k2;
                let c = (k[0] * d[0] + k[1] * d[1] + k[2] * d[2]).cos();
                for a in 0..3 {
                    for b in 0..3 {
                        let proj = if a == b { 1.0 } else { 0.0 } - k[a] * k[b] / k2;
                        m_self[a][b] += w * proj;
                        m_pair[a][b] += w * proj * c;
                    }
                }
            }
        }
    }
    let tail = 2.0 / std::f64::consts::PI * sinc2_tail(two_pi_l * n_max as f64 * radius);
    for (a, row) in m_self.iter_mut().enumerate() {
        row[a] += tail;
    }
    (m_self, m_pair)
}

/// The drift of two equal no-slip spheres pushed by the same force along the unit vector
/// `along` while held at separation vector `d`, relative to one sphere's drift in the same
/// periodic box: [(μ₁₁ + μ₁₂)·F̂]·F̂ / (μ_self·F̂)·F̂ from [`rpy_periodic`], with Batchelor's
/// two-sphere terms beyond RPY added as in an unbounded fluid (−15/(4ρ⁴) along the line of
/// centres, −17/(16ρ⁶) across it, ρ = r/R; [`pair_mobility_far_field`]), projected on F̂.
/// In units where one sphere alone in the same box has 1.
pub fn pair_mobility_periodic_drift(
    radius: f64,
    d: [f64; 3],
    along: [f64; 3],
    box_length: f64,
) -> f64 {
    let (m_self, m_pair) = rpy_periodic(radius, d, box_length, 48);
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let rho = r / radius;
    let e = d.map(|x| x / r);
    let cos2 = (e[0] * along[0] + e[1] * along[1] + e[2] * along[2]).powi(2);
    let beyond = -3.75 * rho.powi(-4) * cos2 - (17.0 / 16.0) * rho.powi(-6) * (1.0 - cos2);
    let proj = |m: &[[f64; 3]; 3]| {
        let mut s = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                s += along[a] * m[a][b] * along[b];
            }
        }
        s
    };
    (proj(&m_self) + proj(&m_pair) + beyond) / proj(&m_self)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference values of `data/reference/theory.toml` (Hasimoto 1959 for D(L), Stokes for
    /// the rotational D; R = 3, η = 1.23, kT = 1), recomputed from this module's functions to
    /// the precision they are printed with.
    /// The slip sphere's [η] has Einstein's 5/2 at no slip, Taylor's bubble value 1 at perfect
    /// slip, falls monotonically between them, and its stresslet solution satisfies both
    /// boundary conditions (recomputed here from A and B for several λ).
    /// The periodic RPY self mobility is Hasimoto's 1 − 2.837297 R/L + (4π/3)(R/L)³ (J. Fluid
    /// Mech. 5, 317 (1959); his next term, −1.5593 φ², is O((R/L)⁶) and below 1e-5 here), and
    /// the sum has converged (n_max 32 against 48).
    #[test]
    fn periodic_rpy_self_mobility_is_hasimotos() {
        for (r, l) in [(3.0, 30.0), (3.0, 60.0), (1.0, 40.0)] {
            let (m, _) = rpy_periodic(r, [0.0; 3], l, 48);
            let x: f64 = r / l;
            let hasimoto = 1.0 - 2.837_297 * x + 4.0 * std::f64::consts::PI / 3.0 * x.powi(3);
            for (a, row) in m.iter().enumerate() {
                assert!(
                    (row[a] - hasimoto).abs() < 2e-4,
                    "R/L = {x}: {} against {hasimoto}",
                    row[a]
                );
            }
            assert!(m[0][1].abs() < 1e-9);
            let (m32, _) = rpy_periodic(r, [0.0; 3], l, 32);
            assert!((m32[0][0] - m[0][0]).abs() < 2e-4);
        }
    }

    /// In a large box the periodic pair term is the unbounded RPY tensor plus the box's
    /// correction near r = 0, which is the self term's: μ₁₂(L) − [μ₁₁(L) − 1] → (3R/4r)
    /// (2 − 4R²/3r²) along the line of centres and (3R/4r)(1 + 2R²/3r²) across it (Rotne &
    /// Prager, J. Chem. Phys. 50, 4831 (1969)), up to O(r²/L³) and the sum's truncation, both
    /// below 10⁻³ of the value at L = 200 (measured 2–7·10⁻⁴). These are Batchelor's A₁₂ and
    /// B₁₂ to O(ρ⁻³).
    #[test]
    fn periodic_rpy_pair_term_tends_to_the_unbounded_rpy_tensor() {
        let (r0, l) = (3.0, 200.0);
        for r in [8.0, 12.0] {
            let (m_self, m_pair) = rpy_periodic(r0, [r, 0.0, 0.0], l, 64);
            let shift = m_self[0][0] - 1.0;
            let along = 0.75 * r0 / r * (2.0 - 4.0 * r0 * r0 / (3.0 * r * r));
            let across = 0.75 * r0 / r * (1.0 + 2.0 * r0 * r0 / (3.0 * r * r));
            assert!(
                (m_pair[0][0] - shift - along).abs() < 1.5e-3 * along,
                "r = {r}: along {} against {along}",
                m_pair[0][0] - shift
            );
            assert!(
                (m_pair[1][1] - shift - across).abs() < 1.5e-3 * across,
                "r = {r}: across {} against {across}",
                m_pair[1][1] - shift
            );
            // Batchelor's far field along = 1 + A₁₂ with A₁₂ = 3/(2ρ) − 1/ρ³: RPY's pair.
            let (a, b) = pair_mobility_far_field(r0, r);
            let rho = r / r0;
            assert!((a - 1.0 + 3.75 * rho.powi(-4) - along).abs() < 1e-12);
            assert!((b - 1.0 + (17.0 / 16.0) * rho.powi(-6) - across).abs() < 1e-12);
        }
    }

    /// The held pair of data/acceptance-suspensions.toml (R = 3, L = 20, d = 10 along x): along
    /// the line of centres it drifts faster than one sphere, across it slower, as the periodic
    /// box makes it a denser array; the values 1.2524 and 0.8460 were computed independently
    /// (a NumPy sum of the same Fourier series with n_max = 48) and agree to 10⁻⁴.
    #[test]
    fn a_held_pair_in_a_periodic_box_drifts_faster_along_and_slower_across() {
        let along = pair_mobility_periodic_drift(3.0, [10.0, 0.0, 0.0], [1.0, 0.0, 0.0], 20.0);
        let across = pair_mobility_periodic_drift(3.0, [10.0, 0.0, 0.0], [0.0, 1.0, 0.0], 20.0);
        assert!((along - 1.2524).abs() < 1e-4, "{along}");
        assert!((across - 0.8460).abs() < 1e-4, "{across}");
        // In an unbounded fluid both are above 1.
        let (a, b) = pair_mobility_far_field(3.0, 10.0);
        assert!(a > along && b > 1.0 && b > across);
    }

    #[test]
    fn intrinsic_viscosity_runs_from_einstein_to_the_bubble() {
        assert_eq!(intrinsic_viscosity(3.0, 0.0), 2.5);
        assert_eq!(intrinsic_viscosity(3.0, f64::INFINITY), 1.0);
        assert!((intrinsic_viscosity(3.0, 1e12) - 1.0).abs() < 1e-9);
        let mut last = 2.5;
        for b in [0.1, 0.5, 1.0, 3.0, 10.0, 100.0] {
            let v = intrinsic_viscosity(3.0, b);
            assert!(v < last && v > 1.0, "b = {b}: {v}");
            last = v;
            let l = b / 3.0;
            let bb = -1.0 / (1.0 + 5.0 * l);
            let a = 1.5 * bb - 1.0;
            // u·n = 0: (1 + B) + (A − 5B/2) = 0; Navier: R(1 + B) = b(2 + 2A − 8B) (R = 3).
            assert!((1.0 + bb + a - 2.5 * bb).abs() < 1e-12);
            assert!((3.0 * (1.0 + bb) - b * (2.0 + 2.0 * a - 8.0 * bb)).abs() < 1e-12);
            // [η] = S/((4π/3)R³ · 2ηE) with S = −(8/3)πηR³ A E: [η] = −A.
            assert!((v + a).abs() < 1e-12);
        }
        // Two spheres far apart move as one; along the line of centres faster than across.
        let (al, ac) = pair_mobility_far_field(3.0, 3e6);
        assert!((al - 1.0).abs() < 1e-5 && (ac - 1.0).abs() < 1e-5);
        let (al, ac) = pair_mobility_far_field(3.0, 12.0);
        assert!((al - (1.0 + 1.5 / 4.0 - 1.0 / 64.0 - 3.75 / 256.0)).abs() < 1e-12);
        assert!(al > ac && ac > 1.0);
        assert!((short_time_self_diffusion(2.0, 0.1) - 2.0 * 0.817).abs() < 1e-12);
        assert!((hindered_settling(0.1) - 0.345).abs() < 1e-12);
    }

    #[test]
    fn hasimoto_values_match_theory_reference() {
        let r: toml::Table =
            toml::from_str(include_str!("../../../data/reference/theory.toml")).unwrap();
        let num = |v: &toml::Value| v.as_float().unwrap();
        let h = r["hasimoto"].as_table().unwrap();
        let (eta, radius) = (num(&h["eta"]), num(&h["radius"]));
        let d0 = 1.0 / (6.0 * PI * eta * radius);
        assert!((d0 - num(&h["d_no_slip_infinite"])).abs() < 1e-6);
        let slip = 1.0 / (4.0 * PI * eta * radius);
        assert!((slip - num(&h["d_perfect_slip_infinite"])).abs() < 1e-6);
        let boxes = h["box_length"].as_array().unwrap();
        let ds = h["d"].as_array().unwrap();
        assert_eq!(boxes.len(), ds.len());
        let bound = num(&h["next_term_bound"]);
        for (l, d) in boxes.iter().map(num).zip(ds.iter().map(num)) {
            let got = hasimoto(1.0, eta, radius, l);
            assert!((got - d).abs() < 1e-6, "L = {l}: {got} against {d}");
            let next = hasimoto_with_next_term(1.0, eta, radius, l);
            assert!(next < got && (next - d).abs() < bound);
        }
        let rot = r["rotation"].as_table().unwrap();
        let d_r0 = num(&rot["d_r_no_slip_infinite"]);
        assert!((rotational_diffusion(1.0, eta, radius, f64::INFINITY, 0.0) - d_r0).abs() < 1e-7);
        let boxes = rot["box_length"].as_array().unwrap();
        let ds = rot["d_r_no_slip"].as_array().unwrap();
        assert_eq!(boxes.len(), ds.len());
        for (l, d) in boxes.iter().map(num).zip(ds.iter().map(num)) {
            let got = rotational_diffusion(1.0, eta, radius, l, 0.0);
            assert!((got - d).abs() < 1e-7, "D_r(L = {l}): {got} against {d}");
        }
    }

    /// The frame conversion of Eq. 22 vanishes for L → ∞ and is D_H (1 + 2φ + O(φ²)) in
    /// large boxes (derivation in `hasimoto_relative`).
    #[test]
    fn hasimoto_frame_conversion_is_second_order_in_volume_fraction() {
        for l in [11.0, 20.0, 40.0, 1e4] {
            let (h, hr) = (
                hasimoto(1.0, 1.23, 3.0, l),
                hasimoto_relative(1.0, 1.23, 3.0, l),
            );
            let phi = volume_fraction(3.0, l);
            assert!(hr >= h);
            let first_order = h * (1.0 + 2.0 * phi);
            assert!((hr - first_order).abs() <= h * 4.0 * phi * phi, "L = {l}");
        }
        let far = hasimoto_relative(1.0, 1.23, 3.0, 1e6) / hasimoto(1.0, 1.23, 3.0, 1e6);
        assert!((far - 1.0).abs() < 1e-15);
    }

    /// For a point particle (R = 0) the mode sum is the continuum Alder–Wainwright long-time
    /// tail integrated from t, (4kT/(3ρ))(4πν)^{−3/2} t^{−1/2}, less the missing k = 0 mode: to
    /// first order in 1/L the lattice sum falls short by the fraction ξ √(πνt)/L, with ξ =
    /// 2.837297 Hasimoto's constant (the same lattice sum as Eq. 22's 1/L term). Checked at
    /// L = 200 and 400, t = 50 τ (corrections 11 % and 5.7 %) to 0.2 %; a finite sphere
    /// (j₀² ≤ 1) only lowers it.
    #[test]
    fn periodic_vacf_tail_approaches_the_alder_wainwright_tail() {
        let (eta, rho, kt, t): (f64, f64, f64, f64) = (1.2216, 3.0, 1.0, 50.0);
        let nu = eta / rho;
        let continuum = 4.0 * kt / (3.0 * rho) * (4.0 * PI * nu).powf(-1.5) / t.sqrt();
        for l in [200.0, 400.0] {
            let expected = continuum * (1.0 - HASIMOTO_XI * (PI * nu * t).sqrt() / l);
            let sum = vacf_tail_integral(t, l, eta, rho, kt, 0.0);
            println!("L = {l}: mode sum {sum:.6e}, continuum with the 1/L term {expected:.6e}");
            assert!(
                (sum / expected - 1.0).abs() < 0.002,
                "L = {l}: {sum} vs {expected}"
            );
        }
        let sum = vacf_tail_integral(t, 400.0, eta, rho, kt, 0.0);
        assert!(vacf_tail_integral(t, 400.0, eta, rho, kt, 3.0) < sum);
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

    /// Navier slip for rotation, ζ_r = 8πηR³/(1 + 3b/R) (Basset) with the periodic correction
    /// kT/(6ηL³): the slip length inverted from D_r(b) returns b (b → D_r → b) to rounding, for
    /// no slip to strong slip and in two boxes; negative b for D_r below no slip; the no-slip
    /// box correction is the factor 1 − (4π/3)R³/L³; perfect slip has no rotational friction.
    #[test]
    fn rotational_slip_length_inversion_round_trips() {
        for l in [11.0, 20.0] {
            for b in [0.0, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0] {
                let d = rotational_diffusion(1.0, 1.23, 3.0, l, b);
                let back = slip_length_from_rotational_diffusion(1.0, 1.23, 3.0, l, d).unwrap();
                assert!(
                    (back - b).abs() < 1e-10 * b.max(1.0),
                    "L = {l}, b = {b}: {back}"
                );
            }
            let no_slip = rotational_diffusion(1.0, 1.23, 3.0, l, 0.0);
            let phi = volume_fraction(3.0, l);
            let unbounded = 1.0 / (8.0 * PI * 1.23 * 27.0);
            assert!((no_slip - unbounded * (1.0 - phi)).abs() < 1e-15);
            let below = slip_length_from_rotational_diffusion(1.0, 1.23, 3.0, l, 0.9 * no_slip);
            assert!(below.unwrap() < 0.0);
        }
        assert_eq!(rotational_friction(1.23, 3.0, f64::INFINITY), 0.0);
        assert!(rotational_diffusion(1.0, 1.23, 3.0, 11.0, f64::INFINITY).is_infinite());
        assert_eq!(
            slip_length_from_rotational_diffusion(1.0, 1.23, 3.0, 11.0, f64::NAN),
            None
        );
    }
}
