//! Runs for the solvent's shear viscosity (the analysis is in marble-analysis::viscosity).
//!
//! * Periodic (sinusoidal) shear: a body force A cos(kz) x̂ on every bead, k = 2π/L, drives the
//!   steady profile u_x(z) = u₀ cos(kz) with η k² u₀ = ρ A (Stokes equation with a body force
//!   density ρA cos(kz)); u₀ = (2/N) Σ v_x,i cos(k z_i) is sampled every step.
//! * Green–Kubo: the off-diagonal pressure tensor P_xy, P_xz, P_yz every step at A = 0;
//!   η = V/(kT) ∫₀^∞ ⟨P_xy(0) P_xy(t)⟩ dt.

use crate::scene::Scene;
use crate::sim::{Simulation, StepError};

/// u₀(t) after `equilibration` steps, one value per step, for the scene's `solvent.shear_force`.
///
/// # Errors
/// A step fails.
pub fn shear_profile_amplitude(
    scene: &Scene,
    progress: &mut dyn FnMut(u64),
) -> Result<Vec<f64>, StepError> {
    let mut sim = Simulation::new(scene)?;
    let k = 2.0 * std::f64::consts::PI / scene.box_length;
    let n = sim.n_solvent() as f64;
    let mut out = Vec::with_capacity(scene.steps as usize);
    for s in 0..scene.equilibration + scene.steps {
        sim.step(false)?;
        if s >= scene.equilibration {
            let u0 = 2.0 / n
                * sim
                    .vx
                    .iter()
                    .zip(&sim.z)
                    .map(|(v, z)| v * (k * z).cos())
                    .sum::<f64>();
            out.push(u0);
        }
        if s % 100 == 0 {
            progress(100);
        }
    }
    Ok(out)
}

/// P_xy, P_xz, P_yz (ε/σ³) every production step.
///
/// # Errors
/// A step fails.
pub fn off_diagonal_pressure(
    scene: &Scene,
    progress: &mut dyn FnMut(u64),
) -> Result<[Vec<f64>; 3], StepError> {
    let mut sim = Simulation::new(scene)?;
    let mut out: [Vec<f64>; 3] = Default::default();
    for s in 0..scene.equilibration + scene.steps {
        let production = s >= scene.equilibration;
        sim.step(production)?;
        if production {
            let p = sim.observables().pressure;
            out[0].push(p[3]);
            out[1].push(p[4]);
            out[2].push(p[5]);
        }
        if s % 100 == 0 {
            progress(100);
        }
    }
    Ok(out)
}
