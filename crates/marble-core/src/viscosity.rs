//! Runs for the solvent's shear viscosity (the analysis is in marble-analysis::viscosity).
//!
//! * Periodic (sinusoidal) shear: a body force A cos(kz) x̂ on every bead (and, with
//!   `solvent.shear_colloids`, A M cos(kz) x̂ on a colloid of mass M: A is a force per unit
//!   mass), k = 2πn/L_z
//!   (`solvent.shear_mode` = n), drives the steady profile u_x(z) = u₀ cos(kz) with
//!   η(k) k² u₀ = ρ A (Stokes equation with a body force density ρA cos(kz), ρ the mass
//!   density); u₀ = (2/N) Σ v_x,i cos(k z_i) is sampled every step (with colloids, the mode
//!   of the whole momentum density, [`system_mode_amplitude`]).
//! * Green–Kubo: the off-diagonal pressure tensor P_xy, P_xz, P_yz every step at A = 0;
//!   η = V/(kT) ∫₀^∞ ⟨P_xy(0) P_xy(t)⟩ dt.

use crate::scene::Scene;
use crate::sim::{Simulation, StepError};

/// The flow's mode amplitude u₀ = (2/N) Σ v_x,i cos(k z_i) (σ/τ) of the solvent beads.
pub fn mode_amplitude(vx: &[f64], z: &[f64], k: f64) -> f64 {
    2.0 / vx.len().max(1) as f64
        * vx.iter()
            .zip(z)
            .map(|(v, z)| v * (k * z).cos())
            .sum::<f64>()
}

/// The mode amplitude of the whole system's momentum density: with colloids of mass M_c,
/// u₀ = 2 (Σ_i m v_x,i cos kz_i + Σ_c M_c V_x,c cos kz_c) / (N m + Σ_c M_c) (bead mass m = 1),
/// the flow of a suspension driven by the shear's force per unit mass; without colloids exactly
/// [`mode_amplitude`]. In equilibrium ⟨u₀²⟩ = 2kT/M_total.
pub fn system_mode_amplitude(sim: &Simulation, k: f64) -> f64 {
    if sim.colloids.is_empty() {
        return mode_amplitude(&sim.vx, &sim.z, k);
    }
    let beads: f64 = sim
        .vx
        .iter()
        .zip(&sim.z)
        .map(|(v, z)| v * (k * z).cos())
        .sum();
    with_colloids(sim, k, beads)
}

/// [`system_mode_amplitude`] right after a step of a sheared scene at k = the scene's shear
/// wavenumber, from the cosines the step's shear force computed
/// ([`Simulation::shear_cosines`]) instead of computing them again: the same value, bit for
/// bit (the same products summed in the same order), without N cosines on one thread.
fn mode_after_step(sim: &Simulation, k: f64) -> f64 {
    let cos = sim.shear_cosines();
    if cos.len() != sim.vx.len() || k != sim.scene.shear_wavenumber() {
        return system_mode_amplitude(sim, k);
    }
    let beads: f64 = sim.vx.iter().zip(cos).map(|(v, c)| v * c).sum();
    if sim.colloids.is_empty() {
        return 2.0 / sim.vx.len().max(1) as f64 * beads;
    }
    with_colloids(sim, k, beads)
}

/// The system's mode amplitude from the beads' Σ v_x cos(k z) and the colloids' momenta.
fn with_colloids(sim: &Simulation, k: f64, beads: f64) -> f64 {
    let (mut p, mut mass) = (beads, sim.vx.len() as f64);
    for (j, c) in sim.colloids.iter().enumerate() {
        let m = sim.scene.colloid_spec(j).mass;
        p += m * c.velocity[0] * (k * c.position[2]).cos();
        mass += m;
    }
    2.0 * p / mass
}

/// u₀(t) at the scene's shear wavenumber ([`Scene::shear_wavenumber`]) after `equilibration`
/// steps, one value per step, for the scene's `solvent.shear_force`. `start_profile` (σ/τ) is
/// added to the initial velocities as `start_profile · cos(kz)` (a start near the steady
/// profile shortens the transient); 0 starts from rest.
///
/// # Errors
/// A step fails.
pub fn shear_profile_amplitude(
    scene: &Scene,
    start_profile: f64,
    progress: &mut dyn FnMut(u64),
) -> Result<Vec<f64>, StepError> {
    let mut sim = Simulation::new(scene)?;
    let k = scene.shear_wavenumber();
    if start_profile != 0.0 {
        for (v, z) in sim.vx.iter_mut().zip(&sim.z) {
            *v += start_profile * (k * z).cos();
        }
        // The colloids of a sheared suspension start in the profile too (no net momentum
        // from the start beyond the beads' own).
        if scene.shear_colloids {
            for c in &mut sim.colloids {
                c.velocity[0] += start_profile * (k * c.position[2]).cos();
            }
        }
    }
    let mut out = Vec::with_capacity(scene.steps as usize);
    let total = scene.equilibration + scene.steps;
    for s in 0..total {
        sim.step(false)?;
        if s >= scene.equilibration {
            out.push(mode_after_step(&sim, k));
        }
        report_steps(s, total, progress);
    }
    Ok(out)
}

/// The equilibrium run: P_xy, P_xz, P_yz (ε/σ³) and the mode amplitude u₀ at the scene's shear
/// wavenumber (whose thermal fluctuation the shear error bars are checked against), every
/// production step.
///
/// # Errors
/// A step fails.
pub fn equilibrium_series(
    scene: &Scene,
    progress: &mut dyn FnMut(u64),
) -> Result<([Vec<f64>; 3], Vec<f64>), StepError> {
    let mut sim = Simulation::new(scene)?;
    let k = scene.shear_wavenumber();
    let mut out: [Vec<f64>; 3] = Default::default();
    let mut mode = Vec::with_capacity(scene.steps as usize);
    let total = scene.equilibration + scene.steps;
    for s in 0..total {
        let production = s >= scene.equilibration;
        sim.step(production)?;
        if production {
            let p = sim.observables().pressure;
            out[0].push(p[3]);
            out[1].push(p[4]);
            out[2].push(p[5]);
            mode.push(system_mode_amplitude(&sim, k));
        }
        report_steps(s, total, progress);
    }
    Ok((out, mode))
}

/// After step `s` (from 0) of `total`: reports the steps finished since the last report, every
/// 100 steps and at the end (so the reports add up to `total`).
fn report_steps(s: u64, total: u64, progress: &mut dyn FnMut(u64)) {
    if (s + 1).is_multiple_of(100) || s + 1 == total {
        progress(s % 100 + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mode amplitude from the step's cached cosines is the one computed afresh, bit for
    /// bit, for the solvent alone and for a sheared suspension; a scene without shear keeps
    /// no cosines.
    #[test]
    fn mode_amplitude_from_the_steps_cosines_is_bit_identical() {
        let cases: [&[&str]; 2] = [
            &["colloid.enabled=false", "box.length=6.0"],
            &[
                "colloid.enabled=true",
                "box.length=11.0",
                "solvent.shear_colloids=true",
            ],
        ];
        for sets in cases {
            let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            all.push("solvent.shear_force=0.05".into());
            all.push("run.integrator=\"shardlow\"".into());
            let scene = Scene::builtin().with_overrides(&all).unwrap();
            let mut sim = Simulation::new(&scene).unwrap();
            let k = scene.shear_wavenumber();
            for _ in 0..20 {
                sim.step(false).unwrap();
                let cos: Vec<f64> = sim.z.iter().map(|z| (k * z).cos()).collect();
                assert_eq!(sim.shear_cosines(), &cos[..], "{sets:?}");
                let (a, b) = (mode_after_step(&sim, k), system_mode_amplitude(&sim, k));
                assert_eq!(a.to_bits(), b.to_bits(), "{sets:?}: {a} against {b}");
            }
        }
        let scene = Scene::builtin()
            .with_overrides(&["colloid.enabled=false".into(), "box.length=6.0".into()])
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        sim.step(false).unwrap();
        assert!(sim.shear_cosines().is_empty());
        let k = 2.0 * std::f64::consts::PI / 6.0;
        assert_eq!(
            mode_after_step(&sim, k).to_bits(),
            system_mode_amplitude(&sim, k).to_bits()
        );
    }

    /// The progress reports of a run add up to its steps, whatever their count.
    #[test]
    fn progress_reports_add_up_to_the_steps() {
        for total in [1, 99, 100, 101, 6132] {
            let mut sum = 0;
            for s in 0..total {
                super::report_steps(s, total, &mut |n| sum += n);
            }
            assert_eq!(sum, total);
        }
    }
}
