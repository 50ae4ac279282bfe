//! The marble colloid (paper section 2, Eqs. 5–15): one large sphere coupled to the solvent
//! through the surface point A on the line from its centre O to each bead.
//!
//! * Repulsion (Eq. 5): V(r) = 4ε[(σ/(r − r₀))¹² − (σ/(r − r₀))⁶ + ¼] for r − r₀ ≤ r_c^LJ,
//!   a Lennard-Jones core shifted outwards by r₀ (σ). With the printed cutoff r_c^LJ = 1 σ the
//!   potential jumps by 1 ε and the force by 24 ε/σ at r = r₀ + 1; "wca" (2^(1/6) σ) is continuous.
//! * Surface point (Eq. 6): r_OA = R r̂, v_A = v_O + ω × r_OA; the weight uses the distance
//!   from the surface r_iA = |r − R|.
//! * Couplings: tunable slip (Eqs. 12–13) F_iA = −γ w (v_i − v_A) + √(2kTγw) ξ/√Δt;
//!   transverse (Eqs. 10–11) the same projected by P = I − r̂ r̂; central (Eqs. 8–9) along r̂.
//! * Force and torque (Eqs. 14–15): the colloid receives F_Ai = −F_iA from every bead plus the
//!   repulsion; the torque is Σ r_OA × F_Ai with the surface lever arm (Eq. 15 prints the cross
//!   product as F_Ai × r_OA; taken literally that order anti-damps rotation — a bead sliding past
//!   would spin the sphere the other way — so marble uses the physical order r × F), or
//!   Σ (r_i − r_O) × F_Ai with the bead lever arm, which conserves total angular momentum exactly.
//! * One lever for friction and torque. The contact-point velocity in the friction uses the
//!   same lever r as the torque: v_A = v_O + ω × r with r = R r̂ (surface arm, Eq. 6) or
//!   r = r_i − r_O (bead arm). Only then is the coupling a friction on the generalised velocity
//!   u = v_i − v_O − ω × r whose reaction (−F on v_O, r × (−F) on ω) is the transpose of the
//!   same map, so friction and noise satisfy the fluctuation–dissipation relation and the
//!   colloid's rotation samples kT. (Mixing the two — torque with d, v_A with R r̂ — makes
//!   the rotational noise stronger than its friction: T_rot/kT ≈ ∫w r⁴dh / (R ∫w r³dh) ≈ 1.09
//!   for the squared weight, measured 1.13 ± 0.02.) For r ∥ r̂ (both arms) the central coupling
//!   exerts no torque at all.
//! * Integration. With velocity Verlet the surface friction and noise are explicit forces
//!   ([`forces_cells`]), accurate only while the pair and colloid friction rates times Δt are
//!   small (γ w Δt, ζΔt/M, ζ_rΔt/I ≪ 1). The Shardlow integrator takes them out of the forces
//!   and solves each bead–surface pair exactly in a sequential sweep ([`shardlow_sweep`],
//!   derivation at [`implicit_impulse`]), stable and at kT for any γΔt; the repulsion stays in
//!   the velocity-Verlet forces.
//!
//! Units: R, r₀, σ_LJ (σ); M (m); I (mσ²); γ (m/τ); ε (ε); forces (ε/σ); torques (ε).

use crate::cells::CellList;
use crate::philox::NoiseKey;
use crate::scene::{ColloidSpec, Coupling, TorqueArm, Weight};
use crate::solvent::add_virial;
use crate::team::Shared;
use nalgebra::{UnitQuaternion, Vector3};

/// Id of the (first) colloid in the noise counter (beads have ids 0..N_s); colloid k of
/// several has [`colloid_id`]`(k)`.
pub const COLLOID_ID: u32 = u32::MAX;

/// The noise id of colloid k: [`COLLOID_ID`] − k (beads have ids below 2³¹).
pub fn colloid_id(k: usize) -> u32 {
    COLLOID_ID - k as u32
}

/// The minimum image of a difference of two coordinates wrapped into [0, L) (|dd| < L): the
/// same as dd − L round(dd/L) there, without the libm call that `round` is on baseline x86-64.
#[inline]
pub(crate) fn min_image(dd: f64, l: f64) -> f64 {
    let half = 0.5 * l;
    if dd >= half {
        dd - l
    } else if dd <= -half {
        dd + l
    } else {
        dd
    }
}

/// The evolving state of the colloid.
#[derive(Clone, Debug, PartialEq)]
pub struct ColloidState {
    /// Centre wrapped into [0, L)³ (σ).
    pub position: [f64; 3],
    /// Periodic image counts: unwrapped = position + image · L.
    pub image: [i64; 3],
    /// Centre-of-mass velocity v_O (σ/τ).
    pub velocity: [f64; 3],
    /// Angular velocity ω (1/τ).
    pub omega: [f64; 3],
    /// Orientation (body → lab).
    pub orientation: UnitQuaternion<f64>,
    /// ∫ω dt, the rotation vector whose MSD gives rotational diffusion (rad).
    pub rotation_vector: [f64; 3],
    /// Total force on the colloid from the solvent and the external force (ε/σ).
    pub force: [f64; 3],
    /// Total torque on the colloid (ε).
    pub torque: [f64; 3],
}

impl ColloidState {
    /// At rest at the box centre.
    pub fn at_centre(length: [f64; 3]) -> ColloidState {
        ColloidState {
            position: length.map(|l| 0.5 * l),
            image: [0; 3],
            velocity: [0.0; 3],
            omega: [0.0; 3],
            orientation: UnitQuaternion::identity(),
            rotation_vector: [0.0; 3],
            force: [0.0; 3],
            torque: [0.0; 3],
        }
    }

    /// Unwrapped centre position position + image · L (σ), correctly rounded: the nearest f64
    /// to the exact value (one rounding, by a fused multiply-add), for |image| ≤ 2⁵³. The
    /// state itself stays exact at any image count (the wrapped position and the integer
    /// counts are what is integrated); only this f64 loses the digits an f64 of its size
    /// cannot hold (about 2 × 10⁻³ σ at 10¹² images of L = 11).
    pub fn unwrapped(&self, length: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| (self.image[a] as f64).mul_add(length[a], self.position[a]))
    }
}

/// A bead found inside the hard core: the run cannot continue.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlap {
    /// Id of the bead.
    pub bead: u32,
    /// Its distance from the colloid centre (σ).
    pub distance: f64,
}

/// The shifted-LJ force magnitude (outwards, on the bead) at centre distance r, Eq. 5:
/// F = 24ε/d [2(σ/d)¹² − (σ/d)⁶], d = r − r₀; zero beyond the cutoff.
///
/// ```
/// use marble_core::colloid::lj_force;
/// // WCA point: the force vanishes at d = 2^(1/6) σ.
/// assert!(lj_force(2.0 + 2f64.powf(1.0 / 6.0), 1.0, 1.0, 2.0, 1.2).abs() < 1e-12);
/// // The printed cutoff 1 σ: the force is 24 ε/σ just inside and 0 just outside.
/// assert!((lj_force(3.0, 1.0, 1.0, 2.0, 1.0) - 24.0).abs() < 1e-12);
/// assert_eq!(lj_force(3.0 + 1e-12, 1.0, 1.0, 2.0, 1.0), 0.0);
/// ```
#[inline]
pub fn lj_force(r: f64, epsilon: f64, sigma: f64, offset: f64, cutoff: f64) -> f64 {
    let d = r - offset;
    if d > cutoff || d <= 0.0 {
        return 0.0;
    }
    let s6 = (sigma / d).powi(6);
    24.0 * epsilon / d * (2.0 * s6 * s6 - s6)
}

/// The shifted-LJ energy of Eq. 5 (ε).
pub fn lj_energy(r: f64, epsilon: f64, sigma: f64, offset: f64, cutoff: f64) -> f64 {
    let d = r - offset;
    if d > cutoff || d <= 0.0 {
        return 0.0;
    }
    let s6 = (sigma / d).powi(6);
    4.0 * epsilon * (s6 * s6 - s6 + 0.25)
}

/// The surface weight w(h) at distance h from the surface.
#[inline]
pub fn surface_weight(h: f64, cutoff: f64, weight: Weight) -> f64 {
    if h >= cutoff {
        return 0.0;
    }
    let w = 1.0 - h / cutoff;
    match weight {
        Weight::Squared => w * w,
        Weight::Linear => w,
    }
}

/// Force on one bead from the surface point A (Eqs. 8–13), without the repulsion.
///
/// `e` is r̂ (unit vector from O to the bead), `dv` = v_i − v_A, `xi` the noise vector,
/// `w` the weight, `amp` = √(2kTγ/Δt).
#[inline]
pub fn surface_force(
    coupling: Coupling,
    gamma: f64,
    w: f64,
    amp: f64,
    e: [f64; 3],
    dv: [f64; 3],
    xi: [f64; 3],
) -> [f64; 3] {
    let a = amp * w.sqrt();
    let g = gamma * w;
    match coupling {
        Coupling::TunableSlip => [0, 1, 2].map(|k| -g * dv[k] + a * xi[k]),
        Coupling::Transverse => {
            let dve = dot(dv, e);
            let xie = dot(xi, e);
            [0, 1, 2].map(|k| -g * (dv[k] - dve * e[k]) + a * (xi[k] - xie * e[k]))
        }
        Coupling::Central => {
            let m = -g * dot(dv, e) + a * xi[0];
            [0, 1, 2].map(|k| m * e[k])
        }
    }
}

#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Everything the colloid loop needs besides the beads.
pub struct ColloidParams<'a> {
    pub spec: &'a ColloidSpec,
    pub kt: f64,
    pub dt: f64,
    /// The box's sides (σ).
    pub length: [f64; 3],
    /// Whether the surface friction and noise are explicit forces (velocity Verlet). False for
    /// the Shardlow integrator, whose sweep ([`shardlow_sweep`]) solves them; the forces are
    /// then the repulsion alone.
    pub explicit_surface: bool,
    /// The colloid's id in the noise counter ([`COLLOID_ID`] for the first colloid).
    pub id: u32,
}

/// Sum of the colloid's interactions, to be applied by the caller.
#[derive(Clone, Debug, Default)]
pub struct ColloidForces {
    pub force: [f64; 3],
    pub torque: [f64; 3],
    pub virial: [f64; 6],
}

/// The lever r of the surface coupling for a bead at d = r_i − r_O with r̂ = `e`: the surface
/// arm R r̂ = r_OA, or the bead arm d. The contact-point velocity v_O + ω × r and the torque
/// r × F_Ai both use it.
#[inline]
pub fn lever(s: &ColloidSpec, e: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    match s.torque_arm {
        TorqueArm::Surface => [s.radius * e[0], s.radius * e[1], s.radius * e[2]],
        TorqueArm::Bead => d,
    }
}

/// The interaction of one bead with the colloid: the force on the bead and the torque it puts on
/// the colloid. `d` = r_i − r_O (minimum image). Returns `None` beyond the range.
#[inline]
fn bead_term(
    p: &ColloidParams,
    c: &ColloidState,
    d: [f64; 3],
    vi: [f64; 3],
    noise: impl FnOnce() -> [f64; 3],
) -> Option<([f64; 3], [f64; 3])> {
    let s = p.spec;
    let r = dot(d, d).sqrt();
    let e = [d[0] / r, d[1] / r, d[2] / r];
    let f_lj = lj_force(r, s.lj_epsilon, s.lj_sigma, s.lj_offset, s.lj_cutoff);
    let h = (r - s.radius).abs();
    let w = if s.gamma > 0.0 && p.explicit_surface {
        surface_weight(h, s.coupling_cutoff, s.weight)
    } else {
        0.0
    };
    if f_lj == 0.0 && w == 0.0 {
        return None;
    }
    let mut f = [f_lj * e[0], f_lj * e[1], f_lj * e[2]];
    let mut torque = [0.0; 3];
    if w > 0.0 {
        // One lever for the contact-point velocity and for the torque (module doc): with the
        // bead arm the friction acts on v_i − (v_O + ω × d), so friction and noise obey the
        // fluctuation–dissipation relation together.
        let arm = lever(s, e, d);
        let spin = cross(c.omega, arm);
        let v_a = [0, 1, 2].map(|k| c.velocity[k] + spin[k]);
        let dv = [0, 1, 2].map(|k| vi[k] - v_a[k]);
        let amp = (2.0 * p.kt * s.gamma / p.dt).sqrt();
        let f_s = surface_force(s.coupling, s.gamma, w, amp, e, dv, noise());
        // Torque on the colloid from F_Ai = −F_iA at the lever arm (see module doc on Eq. 15).
        torque = cross(arm, [-f_s[0], -f_s[1], -f_s[2]]);
        for k in 0..3 {
            f[k] += f_s[k];
        }
    }
    Some((f, torque))
}

/// Visits the beads of the cells within `range` of the colloid centre, in a fixed order that is a
/// function of the state alone (the cells around the centre along x, then y, then z, and inside
/// a cell the stable cell sort), calling `visit(i, d, r²)` for each bead i with
/// d = r_i − r_O (minimum image) and |d|² = r² < range². Stops at the first error.
fn for_each_in_shell<E>(
    centre: [f64; 3],
    cells: &CellList,
    pos: [&[f64]; 3],
    range: f64,
    length: [f64; 3],
    mut visit: impl FnMut(usize, [f64; 3], f64) -> Result<(), E>,
) -> Result<(), E> {
    let [x, y, z] = pos;
    let l = length;
    // Unique wrapped cell coordinates per axis around the centre.
    let axis = |a: usize| -> Vec<usize> {
        let reach = (range / cells.side[a]).ceil() as isize;
        let n = cells.n[a] as isize;
        let c0 = cells.coord(a, centre[a]) as isize;
        let mut out: Vec<usize> = Vec::new();
        for dc in -reach..=reach {
            let w = (c0 + dc).rem_euclid(n) as usize;
            if !out.contains(&w) {
                out.push(w);
            }
        }
        out
    };
    let (ax, ay, az) = (axis(0), axis(1), axis(2));
    // Minimum image without `round` (its libm call was most of the colloid's cost). Only
    // beads within the range (< L_a/2) are used.
    let image = |dd: f64, a: usize| min_image(dd, l[a]);
    let range2 = range * range;
    for &cx in &ax {
        for &cy in &ay {
            for &cz in &az {
                let cell = cells.index(cx, cy, cz);
                for i in cells.start[cell] as usize..cells.start[cell + 1] as usize {
                    let d = [
                        image(x[i] - centre[0], 0),
                        image(y[i] - centre[1], 1),
                        image(z[i] - centre[2], 2),
                    ];
                    let r2 = dot(d, d);
                    if r2 >= range2 {
                        continue;
                    }
                    visit(i, d, r2)?;
                }
            }
        }
    }
    Ok(())
}

/// Colloid forces through the cell list: adds the force on each bead within range to
/// (fx, fy, fz) and returns the total on the colloid. Serial: the shell holds a few hundred
/// beads, and a fixed order keeps the sums deterministic.
///
/// # Errors
/// A bead at r ≤ r₀ (hard-core overlap).
#[allow(clippy::too_many_arguments)]
pub fn forces_cells(
    p: &ColloidParams,
    c: &ColloidState,
    cells: &CellList,
    x: &[f64],
    y: &[f64],
    z: &[f64],
    v: [&[f64]; 3],
    id: &[u32],
    key: &NoiseKey,
    step: u64,
    f: [&mut [f64]; 3],
) -> Result<ColloidForces, Overlap> {
    assert!(f.iter().all(|a| a.len() == x.len()) && y.len() == x.len() && z.len() == x.len());
    let f = f.map(Shared::new);
    // SAFETY: the arrays are borrowed exclusively for this call, on this thread.
    unsafe { forces_cells_shared(p, c, cells, [x, y, z], v, id, key, step, &f) }
}

/// [`forces_cells`] with the bead forces behind [`Shared`] handles, so that colloids whose
/// reaches share no bead ([`levels`]) run at once.
///
/// # Safety
/// The force arrays have the length of the position arrays, and while the call runs no
/// other thread reads or writes the force of any bead within `p.spec.range()` of the centre.
#[allow(clippy::too_many_arguments)]
pub unsafe fn forces_cells_shared(
    p: &ColloidParams,
    c: &ColloidState,
    cells: &CellList,
    pos: [&[f64]; 3],
    v: [&[f64]; 3],
    id: &[u32],
    key: &NoiseKey,
    step: u64,
    f: &[Shared<'_, f64>; 3],
) -> Result<ColloidForces, Overlap> {
    let mut out = ColloidForces::default();
    let r0 = p.spec.lj_offset;
    let shell = p.spec.range();
    for_each_in_shell(c.position, cells, pos, shell, p.length, |i, d, r2| {
        if r2 <= r0 * r0 || !r2.is_finite() {
            return Err(Overlap {
                bead: id[i],
                distance: r2.sqrt(),
            });
        }
        let vi = [v[0][i], v[1][i], v[2][i]];
        if let Some((fb, tq)) = bead_term(p, c, d, vi, || key.surface(step, id[i], p.id)) {
            // SAFETY: i indexes the position arrays (the cell list's order), whose length the
            // force arrays have; bead i is within the shell, which no other thread touches.
            unsafe {
                f[0].add(i, fb[0]);
                f[1].add(i, fb[1]);
                f[2].add(i, fb[2]);
            }
            for k in 0..3 {
                out.force[k] -= fb[k];
                out.torque[k] += tq[k];
            }
            add_virial(&mut out.virial, d, fb);
        }
        Ok(())
    })?;
    Ok(out)
}

/// Colloids in levels that may run at once: colloid k is one level after the last earlier
/// colloid whose reach it shares (centre distance, minimum image, below reach_i + reach_k), so
/// two colloids of one level touch no common bead, and colloids that do share beads keep their
/// index order. Running the levels one after another, each level's colloids in any order or
/// at once, gives every bead the updates of the plain index order, in that order: the
/// trajectory does not depend on the levels. Each level lists its colloids in index order.
pub fn levels(positions: &[[f64; 3]], reach: &[f64], length: [f64; 3]) -> Vec<Vec<usize>> {
    let n = positions.len();
    let widest = reach.iter().fold(0.0, |m: f64, &r| m.max(r));
    let mut level = vec![0usize; n];
    // Candidates (a < b, ascending) within twice the widest reach; each b's earlier
    // neighbours come before b's own turn because the pairs are sorted by a.
    let mut earlier: Vec<Vec<usize>> = vec![Vec::new(); n];
    // A margin of 10⁻⁹ against rounding: a pair judged apart must be apart (the levels never
    // change the result, only what may run at once).
    let margin = 1.0 + 1e-9;
    for (a, b) in contact_pairs(positions, 2.0 * widest * margin, length) {
        let d = [0, 1, 2].map(|x| min_image(positions[b][x] - positions[a][x], length[x]));
        if dot(d, d).sqrt() < (reach[a] + reach[b]) * margin {
            earlier[b].push(a);
        }
    }
    for k in 0..n {
        level[k] = earlier[k].iter().map(|&i| level[i] + 1).max().unwrap_or(0);
    }
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); level.iter().max().map_or(0, |m| m + 1)];
    for (k, &l) in level.iter().enumerate() {
        out[l].push(k);
    }
    out
}

/// Plain reference: every bead checked, minimum image, same physics. Returns the force on every
/// bead and the total on the colloid.
///
/// # Errors
/// A bead at r ≤ r₀.
pub fn forces_all_beads(
    p: &ColloidParams,
    c: &ColloidState,
    pos: [&[f64]; 3],
    v: [&[f64]; 3],
    id: &[u32],
    key: &NoiseKey,
    step: u64,
) -> Result<(Vec<[f64; 3]>, ColloidForces), Overlap> {
    let l = p.length;
    let mut fb = vec![[0.0; 3]; id.len()];
    let mut out = ColloidForces::default();
    for i in 0..id.len() {
        let d = [0, 1, 2].map(|k| {
            let dd = pos[k][i] - c.position[k];
            dd - l[k] * (dd / l[k]).round()
        });
        let r = dot(d, d).sqrt();
        if r <= p.spec.lj_offset {
            return Err(Overlap {
                bead: id[i],
                distance: r,
            });
        }
        if r >= p.spec.range() {
            continue;
        }
        let vi = [v[0][i], v[1][i], v[2][i]];
        if let Some((f, tq)) = bead_term(p, c, d, vi, || key.surface(step, id[i], p.id)) {
            fb[i] = f;
            for k in 0..3 {
                out.force[k] -= f[k];
                out.torque[k] += tq[k];
            }
            add_virial(&mut out.virial, d, f);
        }
    }
    Ok((fb, out))
}

/// The reduced mobilities of a bead–surface pair (1/m).
///
/// An impulse J on the bead (and −J on the colloid at the lever r, so Δv_i = J/m,
/// Δv_O = −J/M, Δω = −I⁻¹ r × J) changes the relative velocity u = v_i − v_O − ω × r by
/// Δu = K J with the symmetric mobility tensor
/// K = (1/m + 1/M) 𝟙 + (1/I)(|r|² 𝟙 − r rᵀ)
/// (from −Δω × r = I⁻¹ (r × J) × r = I⁻¹ (|r|² J − (r·J) r)). Both levers lie along r̂, so
/// K has the eigenvalue `normal` = 1/m + 1/M along r̂ and `tangential` = 1/m + 1/M + |r|²/I
/// on the plane perpendicular to it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairMobility {
    /// 1/m + 1/M (1/m).
    pub normal: f64,
    /// 1/m + 1/M + |r|²/I (1/m).
    pub tangential: f64,
}

impl PairMobility {
    /// Mobilities for a bead of mass `m` and a colloid of mass `big_m` and inertia `inertia`
    /// with lever length² `lever2` (σ²).
    pub fn new(m: f64, big_m: f64, inertia: f64, lever2: f64) -> PairMobility {
        let normal = 1.0 / m + 1.0 / big_m;
        PairMobility {
            normal,
            tangential: normal + lever2 / inertia,
        }
    }
}

/// The exact Ornstein–Uhlenbeck update of one relative-velocity component of mobility μ over
/// Δt: returns (u' − u) = (d − 1) u + √(kT μ (1 − d²)) ξ with d = e^{−xμ}, x = γ w Δt.
#[inline]
fn ou_change(x: f64, mu: f64, kt: f64, u: f64, xi: f64) -> f64 {
    let d = (-x * mu).exp();
    // 1 − d² without cancellation at small x μ.
    let var = kt * mu * -(-2.0 * x * mu).exp_m1();
    (d - 1.0) * u + var.sqrt() * xi
}

/// The impulse J on the bead of one bead–surface pair over Δt in the Shardlow sweep
/// ([`shardlow_sweep`]): `x` = γ w Δt, `e` = r̂, `u` = v_i − v_O − ω × r the pair's relative
/// velocity, `xi` three independent standard normal numbers.
///
/// **Derivation.** With the positions frozen, the coupling's friction and noise act on the
/// pair alone: dJ = P(−γ w u dt + √(2kTγw) dW), P the coupling's projector (𝟙 for tunable
/// slip, 𝟙 − r̂r̂ᵀ transverse, r̂r̂ᵀ central), and du = K dJ ([`PairMobility`]). K and P share
/// the eigenvectors r̂ (μ_n = `normal`) and the perpendicular plane (μ_t = `tangential`), so
/// each component u_a along an eigen-direction a kept by P is an independent
/// Ornstein–Uhlenbeck process du_a = −γwμ_a u_a dt + √(2kTγw) μ_a dW_a, with rate γwμ_a and
/// stationary variance 2kTγwμ_a² / (2γwμ_a) = kT μ_a: exactly the variance of u_a when bead
/// and colloid are Maxwell–Boltzmann at kT (⟨u_a²⟩ = kT/m + kT/M [+ kT |r|²/I tangentially]),
/// the fluctuation–dissipation relation of the pair. Its exact solution over Δt is
/// u_a' = d_a u_a + √(kT μ_a (1 − d_a²)) ξ_a, d_a = e^{−γwμ_aΔt} (`ou_change`), for any Δt;
/// the components of u not kept by P do not change. The impulse that makes the change is
/// J = K⁻¹ Δu = Δu_n/μ_n + Δu_t/μ_t (per eigen-direction). Because ξ is isotropic, its
/// projections on r̂ and on the plane are independent normal numbers of the right dimension, so
/// no basis of the plane is needed. Velocities change only by J along the pair's own
/// directions, with the reaction on v_O and ω, so the total momentum is conserved to rounding,
/// and for the bead lever r = r_i − r_O also the total angular momentum. The update of the
/// linear SDE is exact, so it keeps the joint Maxwell–Boltzmann distribution of (v_i, v_O, ω)
/// invariant at any γΔt; the explicit force of velocity Verlet needs γwμΔt ≪ 1. As in the
/// explicit [`surface_force`] the central coupling's scalar noise is ξ₀.
#[inline]
pub fn implicit_impulse(
    coupling: Coupling,
    x: f64,
    kt: f64,
    mob: PairMobility,
    e: [f64; 3],
    u: [f64; 3],
    xi: [f64; 3],
) -> [f64; 3] {
    let u_n = dot(u, e);
    match coupling {
        Coupling::Central => {
            let j = ou_change(x, mob.normal, kt, u_n, xi[0]) / mob.normal;
            [j * e[0], j * e[1], j * e[2]]
        }
        Coupling::Transverse | Coupling::TunableSlip => {
            let xi_n = dot(xi, e);
            // Tangential part: the same OU factor for the whole plane.
            let d = (-x * mob.tangential).exp();
            let a = (kt * mob.tangential * -(-2.0 * x * mob.tangential).exp_m1()).sqrt();
            let jt = [0, 1, 2].map(|k| {
                ((d - 1.0) * (u[k] - u_n * e[k]) + a * (xi[k] - xi_n * e[k])) / mob.tangential
            });
            if coupling == Coupling::Transverse {
                return jt;
            }
            let j_n = ou_change(x, mob.normal, kt, u_n, xi_n) / mob.normal;
            [0, 1, 2].map(|k| jt[k] + j_n * e[k])
        }
    }
}

/// One bead–surface pair update of the Shardlow sweep: the impulse J of [`implicit_impulse`]
/// for the bead at d = r_i − r_O (r̂ = `e`) with `x` = γ w Δt, applied as Δv_i = J (m = 1),
/// Δv_O = −J/M, Δω = −I⁻¹ r × J with the lever r of [`lever`]. Returns J.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn pair_update(
    s: &ColloidSpec,
    kt: f64,
    x: f64,
    e: [f64; 3],
    d: [f64; 3],
    xi: [f64; 3],
    vi: &mut [f64; 3],
    v_o: &mut [f64; 3],
    omega: &mut [f64; 3],
) -> [f64; 3] {
    let arm = lever(s, e, d);
    let spin = cross(*omega, arm);
    let u = [0, 1, 2].map(|k| vi[k] - v_o[k] - spin[k]);
    let mob = PairMobility::new(1.0, s.mass, s.inertia, dot(arm, arm));
    let j = implicit_impulse(s.coupling, x, kt, mob, e, u, xi);
    let tq = cross(arm, j);
    for k in 0..3 {
        vi[k] += j[k];
        v_o[k] -= j[k] / s.mass;
        omega[k] -= tq[k] / s.inertia;
    }
    j
}

/// The Shardlow sweep of the surface coupling: every bead within R + r_c of the centre, in the
/// fixed order of the colloid's cell shell (as [`forces_cells`]: a function of the state, so
/// the same for any thread count), gets the exact pair update of [`implicit_impulse`] with the
/// colloid's mass M and inertia I, sequentially (each update sees v_O and ω left by the
/// previous ones): Δv_i = J, Δv_O = −J/M, Δω = −I⁻¹ r × J, with the lever r of the torque
/// ([`lever`]). Noise: [`NoiseKey::surface_split`] (stream `Split`, counter (step, id, colloid
/// id)). The bead mass is m = 1. Beads at r ≤ r₀ are skipped (the force pass reports them).
/// With `virial`, returns Σ (r_i − r_O) ⊗ J/Δt, the same convention as the explicit forces;
/// otherwise zeros. Nothing happens for γ = 0.
#[allow(clippy::too_many_arguments)]
pub fn shardlow_sweep(
    p: &ColloidParams,
    c: &mut ColloidState,
    cells: &CellList,
    pos: [&[f64]; 3],
    vel: [&mut [f64]; 3],
    id: &[u32],
    key: &NoiseKey,
    step: u64,
    virial: bool,
) -> [f64; 6] {
    let n = pos[0].len();
    assert!(vel.iter().all(|a| a.len() == n) && pos.iter().all(|a| a.len() == n));
    let vel = vel.map(Shared::new);
    // SAFETY: the arrays are borrowed exclusively for this call, on this thread.
    unsafe { shardlow_sweep_shared(p, c, cells, pos, &vel, id, key, step, virial) }
}

/// [`shardlow_sweep`] with the bead velocities behind [`Shared`] handles, so that colloids
/// whose reaches share no bead ([`levels`]) sweep at once.
///
/// # Safety
/// The velocity arrays have the length of the position arrays, and while the call runs no
/// other thread reads or writes the velocity of any bead within `p.spec.range()` of the
/// centre.
#[allow(clippy::too_many_arguments)]
pub unsafe fn shardlow_sweep_shared(
    p: &ColloidParams,
    c: &mut ColloidState,
    cells: &CellList,
    pos: [&[f64]; 3],
    vel: &[Shared<'_, f64>; 3],
    id: &[u32],
    key: &NoiseKey,
    step: u64,
    virial: bool,
) -> [f64; 6] {
    let s = p.spec;
    let mut vir = [0.0; 6];
    if s.gamma <= 0.0 {
        return vir;
    }
    let (mut v_o, mut omega) = (c.velocity, c.omega);
    let r0 = s.lj_offset;
    let gdt = s.gamma * p.dt;
    let shell = s.radius + s.coupling_cutoff;
    let _ = for_each_in_shell::<()>(c.position, cells, pos, shell, p.length, |i, d, r2| {
        if r2 <= r0 * r0 || !r2.is_finite() {
            return Ok(());
        }
        let r = r2.sqrt();
        let e = [d[0] / r, d[1] / r, d[2] / r];
        let w = surface_weight((r - s.radius).abs(), s.coupling_cutoff, s.weight);
        if w == 0.0 {
            return Ok(());
        }
        // SAFETY: i indexes the position arrays, whose length the velocity arrays have; bead
        // i is within the shell (≤ the range), which no other thread touches.
        let mut vi = unsafe { [vel[0].get(i), vel[1].get(i), vel[2].get(i)] };
        let xi = key.surface_split(step, id[i], p.id);
        let j = pair_update(s, p.kt, gdt * w, e, d, xi, &mut vi, &mut v_o, &mut omega);
        // SAFETY: as above.
        unsafe {
            vel[0].set(i, vi[0]);
            vel[1].set(i, vi[1]);
            vel[2].set(i, vi[2]);
        }
        if virial {
            let f = j.map(|q| q / p.dt);
            add_virial(&mut vir, d, f);
        }
        Ok(())
    });
    c.velocity = v_o;
    c.omega = omega;
    vir
}

/// Two colloids whose surfaces overlap by the repulsion's full core: the run cannot continue.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactOverlap {
    /// The two colloids (colloid order).
    pub pair: (usize, usize),
    /// Their centre distance (σ).
    pub distance: f64,
}

/// Every pair a < b of colloids whose centres may lie within `reach` of each other (minimum
/// image in the box of sides `length`), in ascending (a, b) order: the candidates of
/// [`contact_forces`].
///
/// The colloids are binned into cells of side ≥ `reach` (at least three per side; a box with
/// fewer along an axis gets all pairs), and each colloid looks at its own and the 26
/// neighbouring cells. The list is sorted, so it, and the forces summed over it, are a
/// function of the state alone; the pairs it leaves out are beyond `reach` and contribute
/// nothing. [`all_pairs`] is the plain reference.
pub fn contact_pairs(positions: &[[f64; 3]], reach: f64, length: [f64; 3]) -> Vec<(usize, usize)> {
    let n = positions.len();
    let m = length.map(|l| {
        if reach > 0.0 {
            (l / reach).floor().min(1024.0) as usize
        } else {
            0
        }
    });
    if m.iter().any(|&m| m < 3) {
        return all_pairs(n);
    }
    let side = [0, 1, 2].map(|a| length[a] / m[a] as f64);
    let mi = m.map(|m| m as isize);
    let cell_of =
        |p: &[f64; 3]| [0, 1, 2].map(|a| ((p[a] / side[a]).floor() as isize).rem_euclid(mi[a]));
    let index = |c: [isize; 3]| ((c[0] * mi[1] + c[1]) * mi[2] + c[2]) as usize;
    let mut binned: Vec<(usize, usize)> = positions
        .iter()
        .enumerate()
        .map(|(k, p)| (index(cell_of(p)), k))
        .collect();
    binned.sort_unstable();
    let mut out = Vec::new();
    for (a, p) in positions.iter().enumerate() {
        let c = cell_of(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let q = [c[0] + dx, c[1] + dy, c[2] + dz];
                    let q = [0, 1, 2].map(|a| q[a].rem_euclid(mi[a]));
                    let i = index(q);
                    let lo = binned.partition_point(|e| e.0 < i);
                    let hi = binned.partition_point(|e| e.0 <= i);
                    out.extend(binned[lo..hi].iter().filter(|e| e.1 > a).map(|e| (a, e.1)));
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Every pair a < b of `n` colloids in ascending order (the reference of [`contact_pairs`]).
pub fn all_pairs(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .collect()
}

/// The colloid–colloid repulsion over the candidate `pairs` (from [`contact_pairs`] or
/// [`all_pairs`]), colloid k of radius `radii[k]`: the WCA potential of the surface gap,
/// U(r) = 4ε[(σ/s)¹² − (σ/s)⁶ + ¼] for s = r − R_a − R_b + 2^(1/6)σ < 2^(1/6)σ, zero for
/// r ≥ R_a + R_b (surfaces apart); the same shifted LJ as the bead–surface repulsion
/// ([`lj_force`]) with offset R_a + R_b − 2^(1/6)σ and cutoff 2^(1/6)σ. The pairs are summed
/// in the order given (minimum image in the box of sides `length`), so the sums are a function
/// of the state alone. Returns the force on each colloid and the virial Σ r_ab ⊗ F_ab.
///
/// # Errors
/// Two centres at or inside the offset (the potential's singularity).
pub fn contact_forces(
    states: &[ColloidState],
    radii: &[f64],
    pairs: &[(usize, usize)],
    epsilon: f64,
    sigma: f64,
    length: [f64; 3],
) -> Result<(Vec<[f64; 3]>, [f64; 6]), ContactOverlap> {
    let mut f = vec![[0.0; 3]; states.len()];
    let mut vir = [0.0; 6];
    let cutoff = crate::scene::WCA_CUTOFF * sigma;
    for &(a, b) in pairs {
        let contact = radii[a] + radii[b];
        let offset = contact - cutoff;
        let d = [0, 1, 2].map(|k| {
            let dd = states[a].position[k] - states[b].position[k];
            dd - length[k] * (dd / length[k]).round()
        });
        let r2 = dot(d, d);
        if r2 >= contact * contact {
            continue;
        }
        let r = r2.sqrt();
        if r <= offset || !r.is_finite() {
            return Err(ContactOverlap {
                pair: (a, b),
                distance: r,
            });
        }
        let mag = lj_force(r, epsilon, sigma, offset, cutoff);
        let fab = [0, 1, 2].map(|k| mag * d[k] / r);
        for k in 0..3 {
            f[a][k] += fab[k];
            f[b][k] -= fab[k];
        }
        add_virial(&mut vir, d, fab);
    }
    Ok((f, vir))
}

/// The spring of `colloid.pair_spring` on two colloids: U = ½k|Δ|² with Δ = r₁ − r₀ − d₀, the
/// separation's departure from the rest vector `d0`, taken as its minimum image in the box of
/// sides `length` (so a rest vector of L/2, where the separation's own minimum image is
/// ambiguous, is held as well as any other). Returns the forces on colloids 0 and 1 (−kΔ on
/// colloid 1, the opposite on colloid 0) and the virial d ⊗ F₁ with d = d₀ + Δ.
pub fn pair_spring(
    states: &[ColloidState],
    d0: [f64; 3],
    k: f64,
    length: [f64; 3],
) -> (Vec<[f64; 3]>, [f64; 6]) {
    let delta = [0, 1, 2].map(|a| {
        min_image(
            states[1].position[a] - states[0].position[a] - d0[a],
            length[a],
        )
    });
    let f1 = delta.map(|x| -k * x);
    let d = [0, 1, 2].map(|a| d0[a] + delta[a]);
    let mut vir = [0.0; 6];
    add_virial(&mut vir, d, f1);
    (vec![f1.map(|x| -x), f1], vir)
}

/// The forces of `colloid.tether` on every colloid and their virial Σ r ⊗ f: with sites s_k
/// (the initial centres) and e_k = r_k − r₀ − (s_k − s₀) (minimum image, small while the
/// arrangement holds, so it never flips at ±L/2 when the colloids drift together), colloid k
/// feels −k(e_k − ē), ē the mean of the e_k. The forces sum to zero (internal), and so does
/// their effect on the colloids' mean; U = ½k Σ_k |e_k − ē|². The virial uses each colloid's
/// position relative to colloid 0, s_k − s₀ + e_k, which the zero sum makes independent of
/// the origin.
pub fn tether(
    states: &[ColloidState],
    sites: &[[f64; 3]],
    k: f64,
    length: [f64; 3],
) -> (Vec<[f64; 3]>, [f64; 6]) {
    let n = states.len();
    let rel = |i: usize| [0, 1, 2].map(|a| min_image(sites[i][a] - sites[0][a], length[a]));
    let e: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let s = rel(i);
            [0, 1, 2].map(|a| {
                min_image(
                    states[i].position[a] - states[0].position[a] - s[a],
                    length[a],
                )
            })
        })
        .collect();
    let mean = [0, 1, 2].map(|a| e.iter().map(|x| x[a]).sum::<f64>() / n as f64);
    let mut vir = [0.0; 6];
    let f: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let f = [0, 1, 2].map(|a| -k * (e[i][a] - mean[a]));
            let s = rel(i);
            add_virial(&mut vir, [0, 1, 2].map(|a| s[a] + e[i][a]), f);
            f
        })
        .collect();
    (f, vir)
}

/// Advances the orientation by a rotation ω Δt (exact for constant ω).
pub fn rotate(q: &UnitQuaternion<f64>, omega: [f64; 3], dt: f64) -> UnitQuaternion<f64> {
    let rv = Vector3::new(omega[0] * dt, omega[1] * dt, omega[2] * dt);
    UnitQuaternion::from_scaled_axis(rv) * q
}

#[cfg(test)]
mod tests {

    /// The levels of colloid::levels against the plain definition, for 300 colloids of reach
    /// 2–5 σ at random in four boxes: colloids of one level are farther apart than their two
    /// reaches (minimum image), colloid k sits one level after the last earlier colloid it is
    /// that close to, and every colloid is in exactly one level, in index order.
    #[test]
    fn levels_keep_colloids_that_share_beads_in_order() {
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for length in [[30.0; 3], [12.0, 12.0, 90.0], [25.0, 31.0, 40.0], [11.0; 3]] {
            let n = 300;
            let positions: Vec<[f64; 3]> = (0..n)
                .map(|_| [0, 1, 2].map(|a| uniform() * length[a]))
                .collect();
            let reach: Vec<f64> = (0..n).map(|_| 2.0 + 3.0 * uniform()).collect();
            let close = |a: usize, b: usize| {
                let d = [0, 1, 2].map(|x| min_image(positions[b][x] - positions[a][x], length[x]));
                dot(d, d).sqrt() < reach[a] + reach[b]
            };
            let lv = levels(&positions, &reach, length);
            let mut level = vec![usize::MAX; n];
            for (l, ks) in lv.iter().enumerate() {
                assert!(ks.windows(2).all(|w| w[0] < w[1]));
                for &k in ks {
                    assert_eq!(level[k], usize::MAX, "colloid {k} in two levels");
                    level[k] = l;
                }
                for (x, &a) in ks.iter().enumerate() {
                    for &b in &ks[x + 1..] {
                        assert!(!close(a, b), "{a} and {b} share a level");
                    }
                }
            }
            for k in 0..n {
                let want = (0..k)
                    .filter(|&i| close(i, k))
                    .map(|i| level[i] + 1)
                    .max()
                    .unwrap_or(0);
                assert_eq!(level[k], want, "colloid {k} in box {length:?}");
            }
            assert!(lv.len() > 1);
        }
    }
    use super::*;
    use crate::stats::block_mean;

    fn spec(coupling: Coupling, arm: TorqueArm) -> ColloidSpec {
        ColloidSpec {
            coupling,
            torque_arm: arm,
            // A light colloid, so that its share of the pair mobility is visible.
            mass: 20.0,
            inertia: 60.0,
            ..crate::scene::Scene::builtin().colloid.unwrap()
        }
    }

    /// The pair's relative velocity u = v_i − v_O − ω × r.
    fn relative(s: &ColloidSpec, e: [f64; 3], d: [f64; 3], st: &[[f64; 3]; 3]) -> [f64; 3] {
        let spin = cross(st[2], lever(s, e, d));
        [0, 1, 2].map(|k| st[0][k] - st[1][k] - spin[k])
    }

    fn split(u: [f64; 3], e: [f64; 3]) -> (f64, [f64; 3]) {
        let n = dot(u, e);
        (n, [0, 1, 2].map(|k| u[k] - n * e[k]))
    }

    /// One pair update of the Shardlow sweep, without noise, changes the relative velocity at
    /// the contact point by exactly the Ornstein–Uhlenbeck decay of its eigen-directions:
    /// u_n → e^{−xμ_n} u_n and u_t → e^{−xμ_t} u_t with μ_n = 1/m + 1/M and
    /// μ_t = 1/m + 1/M + |r|²/I (the tensor mobility; the transverse coupling leaves u_n, the
    /// central one u_t unchanged); momentum m v_i + M v_O and angular momentum
    /// d × m v_i + I ω (about O) change by the lever's mismatch only: exactly zero for the bead
    /// arm. Tolerance 1e-13 (rounding of O(1) numbers).
    #[test]
    fn pair_update_without_noise_is_the_exact_decay_with_the_pair_mobility() {
        let d = [1.3, -2.1, 1.6];
        let r = dot(d, d).sqrt();
        let e = d.map(|q| q / r);
        let x = 0.7;
        for coupling in [
            Coupling::TunableSlip,
            Coupling::Transverse,
            Coupling::Central,
        ] {
            for arm in [TorqueArm::Surface, TorqueArm::Bead] {
                let s = spec(coupling, arm);
                let mut st = [[0.4, -1.2, 0.9], [0.05, -0.1, 0.02], [0.03, 0.2, -0.1]];
                let u0 = relative(&s, e, d, &st);
                let (n0, t0) = split(u0, e);
                let before = (
                    [0, 1, 2].map(|k| st[0][k] + s.mass * st[1][k]),
                    [0, 1, 2].map(|k| cross(d, st[0])[k] + s.inertia * st[2][k]),
                );
                let [mut vi, mut vo, mut w] = st;
                pair_update(&s, 1.0, x, e, d, [0.0; 3], &mut vi, &mut vo, &mut w);
                st = [vi, vo, w];
                let (n1, t1) = split(relative(&s, e, d, &st), e);
                let arm2 = dot(lever(&s, e, d), lever(&s, e, d));
                let mu_n = 1.0 + 1.0 / s.mass;
                let mu_t = mu_n + arm2 / s.inertia;
                let (dn, dt) = match coupling {
                    Coupling::TunableSlip => ((-x * mu_n).exp(), (-x * mu_t).exp()),
                    Coupling::Transverse => (1.0, (-x * mu_t).exp()),
                    Coupling::Central => ((-x * mu_n).exp(), 1.0),
                };
                let tag = format!("{coupling}/{arm}");
                assert!(
                    (n1 - dn * n0).abs() < 1e-13,
                    "{tag}: u_n {n1} vs {}",
                    dn * n0
                );
                for k in 0..3 {
                    assert!((t1[k] - dt * t0[k]).abs() < 1e-13, "{tag}: u_t[{k}]");
                }
                let p1 = [0, 1, 2].map(|k| st[0][k] + s.mass * st[1][k]);
                let l1 = [0, 1, 2].map(|k| cross(d, st[0])[k] + s.inertia * st[2][k]);
                for k in 0..3 {
                    assert!((p1[k] - before.0[k]).abs() < 1e-13, "{tag}: momentum");
                    if arm == TorqueArm::Bead {
                        assert!(
                            (l1[k] - before.1[k]).abs() < 1e-13,
                            "{tag}: angular momentum"
                        );
                    }
                }
            }
        }
    }

    /// The fluctuation–dissipation relation of the pair: repeated updates of one bead and the
    /// colloid (positions frozen) with the Philox noise of the sweep (fixed seed, 2 × 10⁵
    /// steps) make u a stationary process whose variance along r̂ is kT μ_n and in the plane
    /// 2 kT μ_t, and whose one-step correlation is e^{−xμ} (the mean's decay), for any x = γwΔt
    /// (here 0.6, where an explicit force would be far off). kT = 1.5, bead arm at |d| = 3.4.
    /// Tolerance 4 block errors (20 blocks; about 0.5 % for the variances).
    #[test]
    fn pair_update_samples_the_pair_fluctuation_dissipation_relation() {
        let kt = 1.5;
        let x = 0.6;
        let d = [2.0, -2.0, 1.7];
        let r = dot(d, d).sqrt();
        let e = d.map(|q| q / r);
        let key = NoiseKey::new(321);
        for coupling in [
            Coupling::TunableSlip,
            Coupling::Transverse,
            Coupling::Central,
        ] {
            let s = spec(coupling, TorqueArm::Bead);
            let mu_n = 1.0 + 1.0 / s.mass;
            let mu_t = mu_n + r * r / s.inertia;
            let [mut vi, mut vo, mut w] = [[0.0; 3]; 3];
            let n = 200_000u64;
            let (mut un2, mut ut2, mut cn, mut ct) = (vec![], vec![], vec![], vec![]);
            let (mut prev_n, mut prev_t) = (0.0, [0.0; 3]);
            for step in 0..n {
                let xi = key.surface_split(step, 5, COLLOID_ID);
                pair_update(&s, kt, x, e, d, xi, &mut vi, &mut vo, &mut w);
                let (un, ut) = split(relative(&s, e, d, &[vi, vo, w]), e);
                if step >= 100 {
                    un2.push(un * un);
                    ut2.push(dot(ut, ut));
                    cn.push(un * prev_n);
                    ct.push(dot(ut, prev_t));
                }
                (prev_n, prev_t) = (un, ut);
            }
            let check = |what: &str, series: &[f64], expected: f64| {
                let b = block_mean(series, 20);
                let err = b.stderr.unwrap();
                assert!(
                    (b.value - expected).abs() < 4.0 * err,
                    "{coupling}: {what} = {} ± {err}, expected {expected}",
                    b.value
                );
                assert!(
                    err < 0.01 * expected.abs().max(0.1),
                    "{coupling}: {what} noisy"
                );
            };
            if coupling != Coupling::Transverse {
                check("<u_n²>", &un2, kt * mu_n);
                check("<u_n u_n'>", &cn, kt * mu_n * (-x * mu_n).exp());
            }
            if coupling != Coupling::Central {
                check("<u_t²>", &ut2, 2.0 * kt * mu_t);
                check("<u_t·u_t'>", &ct, 2.0 * kt * mu_t * (-x * mu_t).exp());
            }
        }
    }
}
