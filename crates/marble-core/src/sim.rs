//! The evolving state and the time step.
//!
//! Velocity Verlet with the dissipative forces evaluated at the half-step ("predicted")
//! velocity, as ESPResSo and LAMMPS `fix nve` do (Groot–Warren λ = ½):
//!
//! ```text
//! v(t+Δt/2) = v(t) + Δt/2 · F(t)/m
//! r(t+Δt)   = r(t) + Δt · v(t+Δt/2)
//! F(t+Δt)   = F(r(t+Δt), v(t+Δt/2), noise of step n+1)
//! v(t+Δt)   = v(t+Δt/2) + Δt/2 · F(t+Δt)/m
//! ```
//! The colloid follows the same scheme for translation and rotation (isotropic inertia).
//!
//! With `run.integrator = "shardlow"` a sweep at the current positions comes first: the solvent
//! pairs ([`solvent::shardlow_sweep`]), then the colloid's bead–surface pairs
//! ([`colloid::shardlow_sweep`]); the velocity-Verlet step that follows has neither the solvent's
//! nor the surface's friction and noise in its forces (the colloid's LJ repulsion stays there).

use crate::cells::{gather_all, CellList};
use crate::colloid::{self, colloid_id, ColloidParams, ColloidState};
use crate::frames::{self, FrameSample};
use crate::philox::{gaussian_pair, unit_interval, NoiseKey};
use crate::scene::{Integrator, Scene};
use crate::solvent::{self, BeadView, PairParams, SweepParams, Virial, CHUNK};
use crate::team::{self, Shared};
use rayon::prelude::*;

/// Purposes of the initial-state draws ([`NoiseKey::initial`]).
const INITIAL_POSITION: u32 = 0;
const INITIAL_VELOCITY: u32 = 1;
const INITIAL_OMEGA: u32 = 2;

/// Bead `id`'s initial position: uniform in the box outside every colloid's exclusion sphere
/// (squared radius `excl2[k]` around `centres[k]`, minimum image; none without colloids).
/// Attempt t = 0, 1, … uses the words (t, Initial, id, 0) → x, y, z = L_a · word/2³²; the
/// first attempt outside every sphere is kept.
fn initial_position(
    key: &NoiseKey,
    id: u32,
    l: [f64; 3],
    centres: &[[f64; 3]],
    excl2: &[f64],
) -> [f64; 3] {
    let image = |dd: f64, a: usize| colloid::min_image(dd, l[a]);
    let mut attempt = 0u64;
    loop {
        let w = key.initial(attempt, id, INITIAL_POSITION);
        let p = [0, 1, 2].map(|a| l[a] * unit_interval(w[a]));
        let outside = centres.iter().zip(excl2).all(|(c, &e2)| {
            let d2: f64 = (0..3)
                .map(|a| image(p[a] - c[a], a) * image(p[a] - c[a], a))
                .sum();
            d2 >= e2
        });
        if outside {
            return p;
        }
        attempt += 1;
    }
}

/// Three standard normal numbers for item `id` (bead or colloid) and a purpose: Box–Muller of
/// the words (0, Initial, id, purpose): (w₀, w₁) → the first two, (w₂, w₃) → the third (its
/// sine partner unused).
fn initial_gaussians(key: &NoiseKey, id: u32, purpose: u32) -> [f64; 3] {
    let w = key.initial(0, id, purpose);
    let [a, b] = gaussian_pair(w[0], w[1]);
    let [c, _] = gaussian_pair(w[2], w[3]);
    [a, b, c]
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// A bead reached the colloid's hard core (r ≤ r₀).
    Overlap { step: u64, bead: u32, distance: f64 },
    /// Two colloids reached the core of their repulsion.
    ColloidContact {
        step: u64,
        pair: (usize, usize),
        distance: f64,
    },
    /// The integration became unstable.
    BlowUp {
        step: u64,
        what: String,
        hint: String,
    },
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::Overlap { step, bead, distance } => write!(
                f,
                "step {step}: solvent bead {bead} entered the colloid's hard core (r = {distance:.4} σ ≤ colloid.lj.offset); reduce run.dt or colloid.external_force, or raise colloid.lj.epsilon"
            ),
            StepError::ColloidContact { step, pair, distance } => write!(
                f,
                "step {step}: colloids {} and {} overlap (centre distance {distance:.4} σ, inside the core of colloid.contact); raise colloid.contact.epsilon or reduce run.dt or colloid.external_force",
                pair.0, pair.1
            ),
            StepError::BlowUp { step, what, hint } => write!(f, "step {step}: {what}; {hint}"),
        }
    }
}
impl std::error::Error for StepError {}

/// Sums over the solvent of one full-step velocity pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    /// Σ m v (m σ/τ).
    pub momentum: [f64; 3],
    /// Σ m v_a v_b as (xx, yy, zz, xy, xz, yz).
    pub kinetic: [f64; 6],
    /// max |v|² (σ²/τ²).
    pub max_v2: f64,
}

/// Instantaneous observables (full-step velocities).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Solvent kinetic temperature Σ m (v − u)²/(3N_s − 3) (ε).
    pub temperature: f64,
    /// Total momentum including the colloid.
    pub momentum: [f64; 3],
    /// Solvent mean velocity u.
    pub solvent_velocity: [f64; 3],
    /// Pressure tensor (xx, yy, zz, xy, xz, yz) (ε/σ³), valid when the virial was computed.
    pub pressure: [f64; 6],
    /// M v²/3 of the colloid, averaged over the colloids (ε).
    pub colloid_translational: f64,
    /// I ω²/3 of the colloid, averaged over the colloids (ε).
    pub colloid_rotational: f64,
}

/// A simulation: the immutable scene and the mutable state.
pub struct Simulation {
    pub scene: Scene,
    /// Steps done since the start (equilibration included).
    pub step: u64,
    pub cells: CellList,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub fz: Vec<f64>,
    /// Permanent id of each (sorted) bead: keys the noise and orders snapshots.
    pub id: Vec<u32>,
    /// The colloids, in colloid order (none for a pure solvent; the lattice's n_x n_y n_z, the
    /// random ones or the list otherwise).
    pub colloids: Vec<ColloidState>,
    pub pair: PairParams,
    pub key: NoiseKey,
    /// −F_ext/N_s on every bead (zero when there is no external force).
    pub balance: [f64; 3],
    /// Each colloid's radius, in colloid order (for the colloid–colloid contacts).
    radii: Vec<f64>,
    /// The rest separation r₁ − r₀ (minimum image) of `colloid.pair_spring`, if there is one.
    hold: Option<[f64; 3]>,
    /// The initial centres of the colloids, for `colloid.tether` (None without a tether).
    tether_sites: Option<Vec<[f64; 3]>>,
    /// Pair + colloid virial of the last force evaluation that asked for it.
    pub virial: Virial,
    /// Moments of the last full-step velocity pass.
    pub moments: Moments,
    perm: Vec<u32>,
    scratch_f: [Vec<f64>; 6],
    scratch_u: Vec<u32>,
    /// cos(k z_i) of every bead at the last force evaluation, k the shear's wavenumber (empty
    /// without a shear force): see [`Simulation::shear_cosines`].
    shear_cos: Vec<f64>,
    /// Steps whose parallel region was called off ([`Simulation::region_fallbacks`]).
    region_fallbacks: u64,
    /// Team or one thread, step by step ([`team::Pacer`]).
    pacer: team::Pacer,
    /// Every colloid in a level of its own (the plain colloid order), for the test that the
    /// levels do not change the trajectory.
    serial_colloids: bool,
}

impl Simulation {
    /// Builds the initial state: uniform beads outside the colloids (no bead inside r < R),
    /// Maxwell–Boltzmann velocities with zero total momentum, the colloids at
    /// [`Scene::colloid_sites`] (one colloid: the box centre).
    ///
    /// Every number comes from Philox stream `Initial` keyed by the seed (bead k has id k):
    /// positions by `initial_position`, velocities √(kT/m) × `initial_gaussians` with purpose
    /// 1 (beads: m = 1; colloid k, id [`colloid_id`]`(k)` = [`colloid::COLLOID_ID`] − k: M, and
    /// √(kT/I) × purpose 2 for ω).
    /// Then the centre-of-mass velocity is subtracted from all. Each bead's draws depend only
    /// on the seed and its id, so they are made in parallel and the state does not depend on
    /// the thread count.
    ///
    /// # Errors
    /// The initial forces fail (cannot happen for a validated scene, but is not assumed).
    pub fn new(scene: &Scene) -> Result<Simulation, StepError> {
        let n = scene.n_solvent();
        let l = scene.box_lengths;
        let key = NoiseKey::new(scene.seed);
        let sites = scene.colloid_sites();
        let mut colloids: Vec<ColloidState> = sites
            .iter()
            .map(|&position| ColloidState {
                position,
                ..ColloidState::at_centre(l)
            })
            .collect();
        let excl2: Vec<f64> = scene
            .colloid_specs()
            .iter()
            .map(|c| c.radius * c.radius)
            .collect();
        let sd = scene.kt.sqrt();
        let mut columns: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
        {
            let out = columns.each_mut().map(|v| Shared::new(v));
            team::for_each(n.div_ceil(CHUNK), |c| {
                let r = team::chunk_range(c, CHUNK, n);
                // SAFETY: chunk c runs once and touches only its own range r of each column.
                let [x, y, z, vx, vy, vz] = out.each_ref().map(|s| unsafe { s.slice(r.clone()) });
                for (k, id) in r.enumerate() {
                    let id = id as u32;
                    [x[k], y[k], z[k]] = initial_position(&key, id, l, &sites, &excl2);
                    let v = initial_gaussians(&key, id, INITIAL_VELOCITY);
                    [vx[k], vy[k], vz[k]] = v.map(|g| sd * g);
                }
            });
        }
        let [x, y, z, mut vx, mut vy, mut vz] = columns;
        let mut total_mass = n as f64;
        let mut p = [
            vx.iter().sum::<f64>(),
            vy.iter().sum::<f64>(),
            vz.iter().sum::<f64>(),
        ];
        for (k, c) in colloids.iter_mut().enumerate() {
            let spec = scene.colloid_spec(k);
            let sv = (scene.kt / spec.mass).sqrt();
            let sw = (scene.kt / spec.inertia).sqrt();
            let cid = colloid_id(k);
            c.velocity = initial_gaussians(&key, cid, INITIAL_VELOCITY).map(|g| sv * g);
            c.omega = initial_gaussians(&key, cid, INITIAL_OMEGA).map(|g| sw * g);
            total_mass += spec.mass;
            for a in 0..3 {
                p[a] += spec.mass * c.velocity[a];
            }
        }
        let v_com = p.map(|q| q / total_mass);
        vx.iter_mut().for_each(|v| *v -= v_com[0]);
        vy.iter_mut().for_each(|v| *v -= v_com[1]);
        vz.iter_mut().for_each(|v| *v -= v_com[2]);
        for c in colloids.iter_mut() {
            for a in 0..3 {
                c.velocity[a] -= v_com[a];
            }
        }
        let n_c = colloids.len() as f64;
        // A shared [colloid] force F is balanced as −N_c F/N_s; a list's forces by their sum.
        let total = if scene.colloid_list.is_empty() {
            scene
                .colloid
                .as_ref()
                .map_or([0.0; 3], |c| c.external_force.map(|f| n_c * f))
        } else {
            let mut t = [0.0; 3];
            for e in &scene.colloid_list {
                for a in 0..3 {
                    t[a] += e.spec.external_force[a];
                }
            }
            t
        };
        let balance = total.map(|f| -f / n as f64);
        let mut sim = Simulation {
            scene: scene.clone(),
            step: 0,
            cells: CellList::new(l, scene.cutoff, n),
            x,
            y,
            z,
            vx,
            vy,
            vz,
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            fz: vec![0.0; n],
            id: (0..n as u32).collect(),
            colloids,
            pair: PairParams::new(
                scene.cutoff,
                scene.solvent_gamma,
                scene.conservative,
                scene.kt,
                scene.dt,
            ),
            key,
            balance,
            radii: scene.colloid_specs().iter().map(|c| c.radius).collect(),
            hold: (scene.pair_spring > 0.0)
                .then(|| [0, 1, 2].map(|a| colloid::min_image(sites[1][a] - sites[0][a], l[a]))),
            tether_sites: (scene.tether > 0.0).then(|| sites.clone()),
            virial: [0.0; 6],
            moments: Moments::default(),
            perm: Vec::new(),
            scratch_f: Default::default(),
            scratch_u: Vec::new(),
            shear_cos: Vec::new(),
            region_fallbacks: 0,
            pacer: team::Pacer::default(),
            serial_colloids: false,
        };
        sim.sort();
        sim.compute_forces(true)?;
        sim.moments = sim.velocity_moments();
        Ok(sim)
    }

    /// The beads as the force kernels see them (positions, half-step velocities, ids).
    pub fn beads(&self) -> BeadView<'_> {
        BeadView {
            x: &self.x,
            y: &self.y,
            z: &self.z,
            vx: &self.vx,
            vy: &self.vy,
            vz: &self.vz,
            id: &self.id,
        }
    }

    /// cos(k z_i) of every bead at the positions of the last force evaluation (as the forces
    /// are: after [`Simulation::step`] or [`Simulation::compute_forces`], the current
    /// positions unless they were changed since), k = [`Scene::shear_wavenumber`]; empty when
    /// the scene has no shear force, and after a checkpoint is restored until the next force
    /// evaluation. The values of `(k * z[i]).cos()`, bit for bit.
    pub fn shear_cosines(&self) -> &[f64] {
        &self.shear_cos
    }

    /// Number of solvent beads.
    pub fn n_solvent(&self) -> usize {
        self.x.len()
    }

    /// Rebuilds the cell list of restored arrays (already in sorted order, so the stable sort
    /// is the identity and the state is unchanged bit for bit), and forgets the shear
    /// cosines of the positions before ([`Simulation::shear_cosines`] is empty until the next
    /// force evaluation).
    pub fn rebuild_cells(&mut self) {
        self.sort();
        self.shear_cos.clear();
    }

    /// Sorts the beads by cell (spatial locality; contiguous cells for the pair loop).
    fn sort(&mut self) {
        self.cells.sort(&self.x, &self.y, &self.z, &mut self.perm);
        gather_all(
            [
                &mut self.x,
                &mut self.y,
                &mut self.z,
                &mut self.vx,
                &mut self.vy,
                &mut self.vz,
            ],
            &mut self.id,
            &self.perm,
            &mut self.scratch_f,
            &mut self.scratch_u,
        );
    }

    /// Forces at the current positions and (half-step) velocities, noise of the current step.
    /// With `virial`, also the pair and colloid virial (needed only on frame steps).
    pub fn compute_forces(&mut self, virial: bool) -> Result<(), StepError> {
        let view = BeadView {
            x: &self.x,
            y: &self.y,
            z: &self.z,
            vx: &self.vx,
            vy: &self.vy,
            vz: &self.vz,
            id: &self.id,
        };
        let step = self.step;
        let shardlow = self.scene.integrator == Integrator::Shardlow;
        // Shardlow: dissipation and noise are in the pair sweep; only a conservative pair force
        // (if any) is left for the force pass.
        let conservative_only = PairParams {
            gamma: 0.0,
            noise: 0.0,
            ..self.pair
        };
        let pair = if shardlow {
            &conservative_only
        } else {
            &self.pair
        };
        let mut vir = if shardlow && self.scene.conservative == 0.0 {
            self.fx.fill(0.0);
            self.fy.fill(0.0);
            self.fz.fill(0.0);
            [0.0; 6]
        } else if virial {
            solvent::forces_half::<true>(
                &self.cells,
                &view,
                pair,
                &self.key,
                step,
                &mut self.fx,
                &mut self.fy,
                &mut self.fz,
            )
        } else {
            solvent::forces_half::<false>(
                &self.cells,
                &view,
                pair,
                &self.key,
                step,
                &mut self.fx,
                &mut self.fy,
                &mut self.fz,
            )
        };
        if self.scene.shear_force != 0.0 {
            // Sinusoidal body force A cos(kz) x̂ for the periodic-shear viscosity method; a
            // separate pass, paid only by scenes that ask for it.
            // The cosines are kept for the flow's mode amplitude after the step.
            let (a, k) = (self.scene.shear_force, self.scene.shear_wavenumber());
            let n = self.fx.len();
            self.shear_cos.resize(n, 0.0);
            let (fx, cs, z) = (
                Shared::new(&mut self.fx),
                Shared::new(&mut self.shear_cos),
                &self.z,
            );
            team::for_each(n.div_ceil(CHUNK), |c| {
                let r = team::chunk_range(c, CHUNK, n);
                // SAFETY: chunk c runs once and touches only its own range r.
                let (f, cs, z) = unsafe { (fx.slice(r.clone()), cs.slice(r.clone()), &z[r]) };
                for i in 0..f.len() {
                    cs[i] = (k * z[i]).cos();
                    f[i] += a * cs[i];
                }
            });
        }
        let contact = if self.colloids.len() > 1 {
            let positions: Vec<[f64; 3]> = self.colloids.iter().map(|c| c.position).collect();
            let reach = 2.0 * self.radii.iter().fold(0.0, |m: f64, &r| m.max(r));
            let pairs = colloid::contact_pairs(&positions, reach, self.scene.box_lengths);
            let (f, v) = colloid::contact_forces(
                &self.colloids,
                &self.radii,
                &pairs,
                self.scene.contact_epsilon,
                self.scene.contact_sigma,
                self.scene.box_lengths,
            )
            .map_err(|o| StepError::ColloidContact {
                step,
                pair: o.pair,
                distance: o.distance,
            })?;
            for a in 0..6 {
                vir[a] += v[a];
            }
            f
        } else {
            Vec::new()
        };
        // The internal springs that hold an arrangement (at most one of them; the scene
        // refuses both), added to the contact forces in the same order as before.
        let held = match (self.hold, &self.tether_sites) {
            (Some(d0), _) => Some(colloid::pair_spring(
                &self.colloids,
                d0,
                self.scene.pair_spring,
                self.scene.box_lengths,
            )),
            (None, Some(sites)) => Some(colloid::tether(
                &self.colloids,
                sites,
                self.scene.tether,
                self.scene.box_lengths,
            )),
            (None, None) => None,
        };
        let contact = match held {
            Some((f, v)) => {
                for a in 0..6 {
                    vir[a] += v[a];
                }
                contact
                    .iter()
                    .zip(&f)
                    .map(|(c, s)| [0, 1, 2].map(|a| c[a] + s[a]))
                    .collect()
            }
            None => contact,
        };
        // Each colloid's shell (LJ core and, with velocity Verlet, the explicit surface
        // coupling), level by level as in the Shardlow sweep: every bead gets the forces of the
        // plain colloid order in that order; the colloids' sums are applied in colloid order.
        let n = self.colloids.len();
        let levels = self.colloid_levels();
        let outs: Vec<Result<colloid::ColloidForces, colloid::Overlap>>;
        {
            let params = |k: usize| ColloidParams {
                spec: self.scene.colloid_spec(k),
                kt: self.scene.kt,
                dt: self.scene.dt,
                length: self.scene.box_lengths,
                explicit_surface: !shardlow,
                id: colloid_id(k),
            };
            let f = [&mut self.fx, &mut self.fy, &mut self.fz].map(|v| Shared::new(v));
            let (cells, id, key, colloids) = (&self.cells, &self.id[..], &self.key, &self.colloids);
            let pos = [&self.x[..], &self.y[..], &self.z[..]];
            let vel = [&self.vx[..], &self.vy[..], &self.vz[..]];
            outs = by_levels(&levels, n, |k| {
                // SAFETY: the colloids of one level reach no common bead, so each item
                // writes the forces of beads no other item of the level touches.
                Some(unsafe {
                    colloid::forces_cells_shared(
                        &params(k),
                        &colloids[k],
                        cells,
                        pos,
                        vel,
                        id,
                        key,
                        step,
                        &f,
                    )
                })
            })
            .into_iter()
            .map(|o| o.expect("every colloid is in one level"))
            .collect();
        }
        for ((k, c), out) in self.colloids.iter_mut().enumerate().zip(outs) {
            let spec = self.scene.colloid_spec(k);
            let out = out.map_err(|o| StepError::Overlap {
                step,
                bead: o.bead,
                distance: o.distance,
            })?;
            c.force = [0, 1, 2].map(|a| out.force[a] + spec.external_force[a]);
            if self.scene.shear_force != 0.0 && self.scene.shear_colloids {
                // The shear's body force per unit mass (A per bead of mass 1): A M cos(kz).
                let (a, kw) = (self.scene.shear_force, self.scene.shear_wavenumber());
                c.force[0] += a * spec.mass * (kw * c.position[2]).cos();
            }
            if let Some(fc) = contact.get(k) {
                for a in 0..3 {
                    c.force[a] += fc[a];
                }
            }
            c.torque = out.torque;
            for a in 0..6 {
                vir[a] += out.virial[a];
            }
        }
        self.virial = vir;
        Ok(())
    }

    /// Σ m v, Σ m v v and max v² of the solvent, in fixed chunks (deterministic).
    fn velocity_moments(&self) -> Moments {
        let parts: Vec<Moments> = self
            .vx
            .par_chunks(CHUNK)
            .zip(self.vy.par_chunks(CHUNK))
            .zip(self.vz.par_chunks(CHUNK))
            .map(|((a, b), c)| moments_of(a, b, c))
            .collect();
        reduce_moments(&parts)
    }

    /// One time step. With `virial`, the new forces include the virial (for a frame).
    ///
    /// # Errors
    /// Overlap with the colloid core, non-finite velocities, or a bead moving more than half a
    /// cell in one step.
    pub fn step(&mut self, virial: bool) -> Result<(), StepError> {
        // One parallel region for the whole step: the pool's threads stay awake between its
        // loops; or the step on one thread, when that has lately been faster (crate::team).
        let mut pacer = std::mem::take(&mut self.pacer);
        let (result, how) = pacer.run(|| self.step_in_region(virial));
        self.pacer = pacer;
        if how == team::Outcome::Fallback {
            self.region_fallbacks += 1;
        }
        result
    }

    /// How many of this simulation's steps ran without the team: their region was called off
    /// because the pool's other threads did not arrive within 2 ms (busy, or descheduled), so
    /// the step ran on plain rayon loops: the same result, more slowly ([`crate::team`]).
    pub fn region_fallbacks(&self) -> u64 {
        self.region_fallbacks
    }

    /// How many of this simulation's steps ran on one thread because that had lately been
    /// faster than the team (a loaded machine), probes included ([`team::Pacer`]).
    pub fn solo_steps(&self) -> u64 {
        self.pacer.solo_steps()
    }

    /// Runs the colloids' shells one after another in colloid order instead of level by level
    /// (only for the test that both give the same trajectory).
    #[doc(hidden)]
    pub fn set_serial_colloids(&mut self, on: bool) {
        self.serial_colloids = on;
    }

    #[doc(hidden)]
    pub fn colloid_level_sizes(&self) -> Vec<usize> {
        self.colloid_levels().iter().map(Vec::len).collect()
    }

    fn step_in_region(&mut self, virial: bool) -> Result<(), StepError> {
        let sweep_virial = if self.scene.integrator == Integrator::Shardlow {
            Some(self.shardlow_sweep(virial))
        } else {
            None
        };
        self.verlet_step(virial)?;
        if let Some(v) = sweep_virial {
            for a in 0..6 {
                self.virial[a] += v[a];
            }
        }
        Ok(())
    }

    /// The Shardlow sweep over Δt at the current positions (noise of this step, stream
    /// `Split`): the solvent pairs ([`solvent::shardlow_sweep`]), then the bead–surface pairs of
    /// the colloid ([`colloid::shardlow_sweep`]); returns their virial when asked.
    fn shardlow_sweep(&mut self, virial: bool) -> Virial {
        let p = SweepParams {
            cutoff: self.scene.cutoff,
            gamma: self.scene.solvent_gamma,
            kt: self.scene.kt,
            dt: self.scene.dt,
        };
        let pos = [&self.x[..], &self.y[..], &self.z[..]];
        let vel = [&mut self.vx[..], &mut self.vy[..], &mut self.vz[..]];
        let mut vir = if virial {
            solvent::shardlow_sweep::<true>(
                &self.cells,
                pos,
                vel,
                &self.id,
                &p,
                &self.key,
                self.step,
            )
        } else {
            solvent::shardlow_sweep::<false>(
                &self.cells,
                pos,
                vel,
                &self.id,
                &p,
                &self.key,
                self.step,
            )
        };
        let n = self.colloids.len();
        let params = |k: usize| ColloidParams {
            spec: self.scene.colloid_spec(k),
            kt: self.scene.kt,
            dt: self.scene.dt,
            length: self.scene.box_lengths,
            explicit_surface: false,
            id: colloid_id(k),
        };
        // Colloids whose reaches share no bead sweep at once, level by level
        // (colloid::levels): the same updates in the same order per bead as one after
        // another, and the virials summed in colloid order.
        let levels = self.colloid_levels();
        let vel = [&mut self.vx, &mut self.vy, &mut self.vz].map(|v| Shared::new(v));
        let cols = Shared::new(&mut self.colloids);
        let (cells, id, key, step) = (&self.cells, &self.id[..], &self.key, self.step);
        let per_colloid = by_levels(&levels, n, |k| {
            // SAFETY: colloid k is one item of its level and touches only itself and the
            // beads within its reach, which no other colloid of the level reaches.
            unsafe {
                let c = &mut cols.slice(k..k + 1)[0];
                colloid::shardlow_sweep_shared(
                    &params(k),
                    c,
                    cells,
                    pos,
                    &vel,
                    id,
                    key,
                    step,
                    virial,
                )
            }
        });
        for v in &per_colloid {
            for a in 0..6 {
                vir[a] += v[a];
            }
        }
        vir
    }

    /// The colloids in levels that may run at once (colloid::levels), each colloid's reach
    /// its range.
    fn colloid_levels(&self) -> Vec<Vec<usize>> {
        if self.colloids.len() <= 1 {
            return vec![(0..self.colloids.len()).collect()];
        }
        if self.serial_colloids {
            return (0..self.colloids.len()).map(|k| vec![k]).collect();
        }
        let positions: Vec<[f64; 3]> = self.colloids.iter().map(|c| c.position).collect();
        let reach: Vec<f64> = (0..self.colloids.len())
            .map(|k| self.scene.colloid_spec(k).range())
            .collect();
        colloid::levels(&positions, &reach, self.scene.box_lengths)
    }

    /// Velocity Verlet for all forces of [`Simulation::compute_forces`].
    fn verlet_step(&mut self, virial: bool) -> Result<(), StepError> {
        let dt = self.scene.dt;
        let h = 0.5 * dt;
        let l = self.scene.box_lengths;
        let bal = self.balance;
        // Half kick and drift of the solvent (bead mass m = 1).
        {
            let n = self.vx.len();
            let [vx, vy, vz, x, y, z] = [
                &mut self.vx,
                &mut self.vy,
                &mut self.vz,
                &mut self.x,
                &mut self.y,
                &mut self.z,
            ]
            .map(|v| Shared::new(v));
            let (fx, fy, fz) = (&self.fx, &self.fy, &self.fz);
            team::for_each(n.div_ceil(CHUNK), |c| {
                let r = team::chunk_range(c, CHUNK, n);
                // SAFETY: chunk c runs once and touches only its own range r.
                let (vx, vy, vz, x, y, z) = unsafe {
                    (
                        vx.slice(r.clone()),
                        vy.slice(r.clone()),
                        vz.slice(r.clone()),
                        x.slice(r.clone()),
                        y.slice(r.clone()),
                        z.slice(r.clone()),
                    )
                };
                let (fx, fy, fz) = (&fx[r.clone()], &fy[r.clone()], &fz[r]);
                for k in 0..vx.len() {
                    vx[k] += h * (fx[k] + bal[0]);
                    vy[k] += h * (fy[k] + bal[1]);
                    vz[k] += h * (fz[k] + bal[2]);
                    x[k] = wrap(x[k] + dt * vx[k], l[0]);
                    y[k] = wrap(y[k] + dt * vy[k], l[1]);
                    z[k] = wrap(z[k] + dt * vz[k], l[2]);
                }
            });
        }
        for (k, c) in self.colloids.iter_mut().enumerate() {
            let spec = self.scene.colloid_spec(k);
            for a in 0..3 {
                c.velocity[a] += h * c.force[a] / spec.mass;
                c.omega[a] += h * c.torque[a] / spec.inertia;
                let moved = c.position[a] + dt * c.velocity[a];
                let shift = (moved / l[a]).floor();
                c.image[a] += shift as i64;
                c.position[a] = moved - shift * l[a];
                if c.position[a] >= l[a] {
                    c.position[a] = 0.0;
                    c.image[a] += 1;
                }
                c.rotation_vector[a] += dt * c.omega[a];
            }
            c.orientation = colloid::rotate(&c.orientation, c.omega, dt);
        }
        self.step += 1;
        self.sort();
        self.compute_forces(virial)?;
        // Second half kick, with the moments of the new full-step velocities.
        let parts: Vec<Moments> = {
            let n = self.vx.len();
            let [vx, vy, vz] = [&mut self.vx, &mut self.vy, &mut self.vz].map(|v| Shared::new(v));
            let (fx, fy, fz) = (&self.fx, &self.fy, &self.fz);
            team::map_collect(n.div_ceil(CHUNK), |c| {
                let r = team::chunk_range(c, CHUNK, n);
                // SAFETY: chunk c runs once and touches only its own range r.
                let (vx, vy, vz) = unsafe {
                    (
                        vx.slice(r.clone()),
                        vy.slice(r.clone()),
                        vz.slice(r.clone()),
                    )
                };
                let (fx, fy, fz) = (&fx[r.clone()], &fy[r.clone()], &fz[r]);
                for k in 0..vx.len() {
                    vx[k] += h * (fx[k] + bal[0]);
                    vy[k] += h * (fy[k] + bal[1]);
                    vz[k] += h * (fz[k] + bal[2]);
                }
                moments_of(vx, vy, vz)
            })
        };
        self.moments = reduce_moments(&parts);
        for (k, c) in self.colloids.iter_mut().enumerate() {
            let spec = self.scene.colloid_spec(k);
            for a in 0..3 {
                c.velocity[a] += h * c.force[a] / spec.mass;
                c.omega[a] += h * c.torque[a] / spec.inertia;
            }
        }
        self.check_stability()
    }

    /// Blow-up detection from quantities the step already has (no extra pass).
    fn check_stability(&self) -> Result<(), StepError> {
        let m = &self.moments;
        let vmax = m.max_v2.sqrt();
        let limit = self
            .cells
            .side
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if !vmax.is_finite() || !m.kinetic[0].is_finite() {
            return Err(StepError::BlowUp {
                step: self.step,
                what: "a solvent velocity is not finite".into(),
                hint: format!(
                    "reduce run.dt (now {} τ), e.g. to {}, or lower the frictions",
                    self.scene.dt,
                    self.scene.dt / 2.0
                ),
            });
        }
        if vmax * self.scene.dt > limit {
            return Err(StepError::BlowUp {
                step: self.step,
                what: format!(
                    "a bead moved {:.3} σ in one step, more than a cell ({limit:.3} σ)",
                    vmax * self.scene.dt
                ),
                hint: format!(
                    "reduce run.dt (now {} τ), e.g. to {}",
                    self.scene.dt,
                    self.scene.dt / 2.0
                ),
            });
        }
        for c in &self.colloids {
            if !c
                .velocity
                .iter()
                .chain(c.omega.iter())
                .all(|v| v.is_finite())
            {
                return Err(StepError::BlowUp {
                    step: self.step,
                    what: "the colloid velocity is not finite".into(),
                    hint: format!(
                        "reduce run.dt (now {} τ), e.g. to {}",
                        self.scene.dt,
                        self.scene.dt / 2.0
                    ),
                });
            }
        }
        Ok(())
    }

    /// Observables of the current full-step state.
    pub fn observables(&self) -> Observables {
        let n = self.n_solvent() as f64;
        let m = &self.moments;
        let u = m.momentum.map(|p| p / n);
        let ke2 = m.kinetic[0] + m.kinetic[1] + m.kinetic[2]
            - n * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        let temperature = ke2 / (3.0 * n - 3.0);
        let mut momentum = m.momentum;
        let mut kin = m.kinetic;
        let (mut ct, mut cr) = (0.0, 0.0);
        if !self.colloids.is_empty() {
            for (k, c) in self.colloids.iter().enumerate() {
                let spec = self.scene.colloid_spec(k);
                let v = c.velocity;
                for a in 0..3 {
                    momentum[a] += spec.mass * v[a];
                }
                let mv = spec.mass;
                kin[0] += mv * v[0] * v[0];
                kin[1] += mv * v[1] * v[1];
                kin[2] += mv * v[2] * v[2];
                kin[3] += mv * v[0] * v[1];
                kin[4] += mv * v[0] * v[2];
                kin[5] += mv * v[1] * v[2];
                ct += spec.mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 3.0;
                let w = c.omega;
                cr += spec.inertia * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) / 3.0;
            }
            let n_c = self.colloids.len().max(1) as f64;
            ct /= n_c;
            cr /= n_c;
        }
        let volume = self.scene.volume();
        let pressure = [0, 1, 2, 3, 4, 5].map(|k| (kin[k] + self.virial[k]) / volume);
        Observables {
            temperature,
            momentum,
            solvent_velocity: u,
            pressure,
            colloid_translational: ct,
            colloid_rotational: cr,
        }
    }

    /// What a frame records of the current state (the quantities of
    /// [`crate::frames::frame_layout`]).
    pub fn frame_sample(&self) -> FrameSample {
        let o = self.observables();
        let mut s = FrameSample {
            step: self.step,
            t: self.step as f64 * self.scene.dt,
            temperature: o.temperature,
            momentum: o.momentum,
            pressure: o.pressure,
            ..FrameSample::default()
        };
        if let Some(c) = self.colloids.first() {
            self.colloid_sample(c, &mut s);
            s.solvent_velocity = o.solvent_velocity;
        }
        s
    }

    /// Fills the colloid part of a frame sample from one colloid's state.
    fn colloid_sample(&self, c: &ColloidState, s: &mut FrameSample) {
        let q = c.orientation.quaternion();
        s.position = c.unwrapped(self.scene.box_lengths);
        s.velocity = c.velocity;
        s.omega = c.omega;
        s.rotation_vector = c.rotation_vector;
        s.orientation = [q.w, q.i, q.j, q.k];
        s.force = c.force;
        s.torque = c.torque;
    }

    /// The frame record of the current state, encoded by the layout table: the sample of
    /// [`Simulation::frame_sample`] (with the first colloid), then for every further colloid
    /// the fields of [`frames::per_colloid_layout`].
    pub fn frame_record(&self) -> Vec<u8> {
        let mut b = frames::encode_sample(&self.frame_sample(), !self.colloids.is_empty());
        for c in self.colloids.iter().skip(1) {
            let mut s = FrameSample::default();
            self.colloid_sample(c, &mut s);
            for f in frames::per_colloid_layout() {
                b.extend_from_slice(&f.encode(&s));
            }
        }
        b
    }

    /// The first colloid's state, if there is a colloid.
    pub fn colloid(&self) -> Option<&ColloidState> {
        self.colloids.first()
    }

    /// Snapshot record: step, t, colloid centre, then per bead in id order (f32).
    pub fn snapshot_record(&self) -> Vec<u8> {
        let n = self.n_solvent();
        let mut by_id = vec![[0f32; 6]; n];
        for k in 0..n {
            by_id[self.id[k] as usize] = [
                self.x[k] as f32,
                self.y[k] as f32,
                self.z[k] as f32,
                self.vx[k] as f32,
                self.vy[k] as f32,
                self.vz[k] as f32,
            ];
        }
        let bytes = frames::SNAPSHOT_HEAD_BYTES + frames::SNAPSHOT_BEAD_BYTES * n as u64;
        let mut b = Vec::with_capacity(bytes as usize);
        b.extend_from_slice(&self.step.to_le_bytes());
        b.extend_from_slice(&(self.step as f64 * self.scene.dt).to_le_bytes());
        let c = self
            .colloids
            .first()
            .map(|c| c.unwrapped(self.scene.box_lengths))
            .unwrap_or([0.0; 3]);
        for q in c {
            b.extend_from_slice(&q.to_le_bytes());
        }
        for row in by_id {
            for q in row {
                b.extend_from_slice(&q.to_le_bytes());
            }
        }
        b
    }
}

#[inline]
fn wrap(x: f64, l: f64) -> f64 {
    if x >= l {
        let y = x - l;
        if y >= l {
            y - l * (y / l).floor()
        } else {
            y
        }
    } else if x < 0.0 {
        let y = x + l;
        if y >= l {
            0.0
        } else if y < 0.0 {
            let z = y - l * (y / l).floor();
            if z >= l {
                0.0
            } else {
                z
            }
        } else {
            y
        }
    } else {
        x
    }
}

fn moments_of(vx: &[f64], vy: &[f64], vz: &[f64]) -> Moments {
    let mut m = Moments::default();
    for k in 0..vx.len() {
        let (a, b, c) = (vx[k], vy[k], vz[k]);
        m.momentum[0] += a;
        m.momentum[1] += b;
        m.momentum[2] += c;
        m.kinetic[0] += a * a;
        m.kinetic[1] += b * b;
        m.kinetic[2] += c * c;
        m.kinetic[3] += a * b;
        m.kinetic[4] += a * c;
        m.kinetic[5] += b * c;
        let v2 = a * a + b * b + c * c;
        // NaN-propagating max, so a non-finite velocity is seen.
        if v2.is_nan() || v2 > m.max_v2 {
            m.max_v2 = v2;
        }
    }
    m
}

fn reduce_moments(parts: &[Moments]) -> Moments {
    let mut t = Moments::default();
    for p in parts {
        for a in 0..3 {
            t.momentum[a] += p.momentum[a];
        }
        for a in 0..6 {
            t.kinetic[a] += p.kinetic[a];
        }
        if p.max_v2.is_nan() || p.max_v2 > t.max_v2 {
            t.max_v2 = p.max_v2;
        }
    }
    t
}

/// `body(k)` for every colloid k, level by level (the colloids of one level at once), collected
/// by colloid.
fn by_levels<T: Send + Default + Clone>(
    levels: &[Vec<usize>],
    n: usize,
    body: impl Fn(usize) -> T + Sync + Send,
) -> Vec<T> {
    let mut out = vec![T::default(); n];
    for level in levels {
        let v = if level.len() == 1 {
            vec![body(level[0])]
        } else {
            team::map_collect(level.len(), |t| body(level[t]))
        };
        for (t, &k) in level.iter().enumerate() {
            out[k] = v[t].clone();
        }
    }
    out
}
