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
//!
//! Units: R, r₀, σ_LJ (σ); M (m); I (mσ²); γ (m/τ); ε (ε); forces (ε/σ); torques (ε).

use crate::cells::CellList;
use crate::philox::NoiseKey;
use crate::scene::{ColloidSpec, Coupling, TorqueArm, Weight};
use crate::solvent::add_virial;
use nalgebra::{UnitQuaternion, Vector3};

/// Id of the colloid in the noise counter (beads have ids 0..N_s).
pub const COLLOID_ID: u32 = u32::MAX;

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
    pub fn at_centre(length: f64) -> ColloidState {
        ColloidState {
            position: [0.5 * length; 3],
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
    pub fn unwrapped(&self, length: f64) -> [f64; 3] {
        [0, 1, 2].map(|a| (self.image[a] as f64).mul_add(length, self.position[a]))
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
    pub length: f64,
}

/// Sum of the colloid's interactions, to be applied by the caller.
#[derive(Clone, Debug, Default)]
pub struct ColloidForces {
    pub force: [f64; 3],
    pub torque: [f64; 3],
    pub virial: [f64; 6],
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
    let w = if s.gamma > 0.0 {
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
        let r_oa = [s.radius * e[0], s.radius * e[1], s.radius * e[2]];
        let spin = cross(c.omega, r_oa);
        let v_a = [0, 1, 2].map(|k| c.velocity[k] + spin[k]);
        let dv = [0, 1, 2].map(|k| vi[k] - v_a[k]);
        let amp = (2.0 * p.kt * s.gamma / p.dt).sqrt();
        let f_s = surface_force(s.coupling, s.gamma, w, amp, e, dv, noise());
        let arm = match s.torque_arm {
            TorqueArm::Surface => r_oa,
            TorqueArm::Bead => d,
        };
        // Torque on the colloid from F_Ai = −F_iA at the lever arm (see module doc on Eq. 15).
        torque = cross(arm, [-f_s[0], -f_s[1], -f_s[2]]);
        for k in 0..3 {
            f[k] += f_s[k];
        }
    }
    Some((f, torque))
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
    let [fx, fy, fz] = f;
    let range = p.spec.range();
    let l = p.length;
    let reach = (range / cells.side).ceil() as isize;
    let n = cells.n as isize;
    // Unique wrapped cell coordinates per axis around the centre.
    let axis = |x0: f64| -> Vec<usize> {
        let c0 = cells.coord(x0) as isize;
        let mut out: Vec<usize> = Vec::new();
        for dc in -reach..=reach {
            let w = (c0 + dc).rem_euclid(n) as usize;
            if !out.contains(&w) {
                out.push(w);
            }
        }
        out
    };
    let (ax, ay, az) = (
        axis(c.position[0]),
        axis(c.position[1]),
        axis(c.position[2]),
    );
    // Minimum image of a difference of two wrapped coordinates (|dd| < L): the same as
    // dd − L round(dd/L) there, without the libm call that `round` is on baseline x86-64 (it
    // was most of the colloid's cost). Only beads within the range (< L/2) are used.
    let half = 0.5 * l;
    let image = |dd: f64| {
        if dd >= half {
            dd - l
        } else if dd <= -half {
            dd + l
        } else {
            dd
        }
    };
    let mut out = ColloidForces::default();
    let range2 = range * range;
    let r0 = p.spec.lj_offset;
    for &cx in &ax {
        for &cy in &ay {
            for &cz in &az {
                let cell = cells.index(cx, cy, cz);
                for i in cells.start[cell] as usize..cells.start[cell + 1] as usize {
                    let d = [
                        image(x[i] - c.position[0]),
                        image(y[i] - c.position[1]),
                        image(z[i] - c.position[2]),
                    ];
                    let r2 = dot(d, d);
                    if r2 >= range2 {
                        continue;
                    }
                    if r2 <= r0 * r0 || !r2.is_finite() {
                        return Err(Overlap {
                            bead: id[i],
                            distance: r2.sqrt(),
                        });
                    }
                    let vi = [v[0][i], v[1][i], v[2][i]];
                    if let Some((fb, tq)) =
                        bead_term(p, c, d, vi, || key.surface(step, id[i], COLLOID_ID))
                    {
                        fx[i] += fb[0];
                        fy[i] += fb[1];
                        fz[i] += fb[2];
                        for k in 0..3 {
                            out.force[k] -= fb[k];
                            out.torque[k] += tq[k];
                        }
                        add_virial(&mut out.virial, d, fb);
                    }
                }
            }
        }
    }
    Ok(out)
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
            dd - l * (dd / l).round()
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
        if let Some((f, tq)) = bead_term(p, c, d, vi, || key.surface(step, id[i], COLLOID_ID)) {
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

/// Advances the orientation by a rotation ω Δt (exact for constant ω).
pub fn rotate(q: &UnitQuaternion<f64>, omega: [f64; 3], dt: f64) -> UnitQuaternion<f64> {
    let rv = Vector3::new(omega[0] * dt, omega[1] * dt, omega[2] * dt);
    UnitQuaternion::from_scaled_axis(rv) * q
}
