//! Solvent pair forces (paper Eqs. 1–4, plus the optional Groot–Warren conservative force).
//!
//! F_ij = [a w_R(r) − γ w_D(r) (v_ij·r̂_ij) + σ w_R(r) θ_ij/√Δt] r̂_ij,
//! w_D = w_R² = (1 − r/r_c)² for r < r_c, σ² = 2 k_B T γ.
//!
//! Symbols and units: r_ij = r_i − r_j (σ), v_ij = v_i − v_j (σ/τ), γ (m/τ), k_B T (ε),
//! a (ε/σ), Δt (τ), θ_ij = θ_ji a unit-variance number from Philox. The step uses
//! [`forces_half`]: each pair once, in the conflict-free block order of [`crate::colour`], so
//! every bead's force is a sum in an order fixed by the state and the result is independent of
//! thread count. [`forces_cells`] is the earlier full-stencil kernel (each pair from both
//! sides, about 1.7× slower), kept as a second reference and benchmark.
//!
//! **Pair noise, one Philox block per four pairs.** In the half-stencil loop bead i owns the
//! pairs of its list q = 0, 1, … (the partners within r_c in the fixed scan order). Pair q gets
//! word q mod 4 of the Philox block with counter (step, stream, id_i, 2³¹ + ⌊q/4⌋). Each pair is
//! evaluated once, so θ_ij = θ_ji holds by construction (Newton's third law, exact momentum);
//! every pair of a step has its own word of a counter used nowhere else, so the θ are
//! independent and uniform of unit variance; and the list order is a pure function of the state
//! (the stable cell sort), so the trajectory is the same for any thread count. Philox's four
//! words are all used (the per-pair key (step, min id, max id) used one of four): the noise cost
//! falls about threefold and a step is about 15 % faster. The references draw the per-pair keyed
//! numbers of [`NoiseKey::pair`]; [`forces_half_keyed`] is the same loop with those, so the
//! all-pairs comparison covers the geometry, and a test of the fluctuation–dissipation
//! covariance ⟨F_i·F_j⟩ covers the production noise.

use crate::cells::CellList;
use crate::colour::Block;
use crate::neighbours::{Isa, Neighbours};
use crate::philox::{NoiseKey, Stream};
use crate::team::Shared;
use rayon::prelude::*;

/// The solvent's pair parameters, with the derived noise amplitude.
#[derive(Clone, Copy, Debug)]
pub struct PairParams {
    /// Cutoff r_c (σ).
    pub cutoff: f64,
    /// Friction γ (m/τ).
    pub gamma: f64,
    /// Conservative amplitude a (ε/σ).
    pub conservative: f64,
    /// σ/√Δt = √(2 k_B T γ / Δt).
    pub noise: f64,
}

impl PairParams {
    pub fn new(cutoff: f64, gamma: f64, conservative: f64, kt: f64, dt: f64) -> PairParams {
        PairParams {
            cutoff,
            gamma,
            conservative,
            noise: (2.0 * kt * gamma / dt).sqrt(),
        }
    }

    /// The scalar force along r̂_ij for a pair at distance r with v_ij·r̂_ij = `vdot` and noise θ.
    #[inline(always)]
    pub fn magnitude(&self, r: f64, vdot: f64, theta: f64) -> f64 {
        let w_r = 1.0 - r / self.cutoff;
        let w_d = w_r * w_r;
        self.conservative * w_r - self.gamma * w_d * vdot + self.noise * w_r * theta
    }
}

/// Positions, velocities and ids of the beads (structure of arrays).
pub struct BeadView<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub z: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub vz: &'a [f64],
    pub id: &'a [u32],
}

/// Beads per parallel work item. Fixed, so per-chunk partial sums do not depend on threads.
pub const CHUNK: usize = 512;

/// Virial Σ_pairs r_ij ⊗ F_ij as (xx, yy, zz, xy, xz, yz).
pub type Virial = [f64; 6];

/// Fast solvent forces through the cell list. Writes the forces (overwriting) and, when
/// `VIRIAL`, returns the pair virial; otherwise zeros.
pub fn forces_cells<const VIRIAL: bool>(
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Virial {
    let rc2 = p.cutoff * p.cutoff;
    let partial: Vec<Virial> = fx
        .par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .zip(fz.par_chunks_mut(CHUNK))
        .enumerate()
        .map_init(
            || Neighbours::new(Isa::Scalar),
            |nb, (k, ((ox, oy), oz))| {
                let base = k * CHUNK;
                let mut vir = [0.0; 6];
                let mut current = u32::MAX;
                let mut st = Default::default();
                for o in 0..ox.len() {
                    let i = base + o;
                    let c = cells.cell_of[i];
                    if c != current {
                        st = cells.stencil(c as usize);
                        current = c;
                    }
                    nb.collect::<true>(
                        i,
                        &st.ranges[..st.len],
                        &st.shifts[..st.len],
                        [b.x, b.y, b.z],
                        rc2,
                    );
                    let (vxi, vyi, vzi) = (b.vx[i], b.vy[i], b.vz[i]);
                    let idi = b.id[i];
                    let (mut fxi, mut fyi, mut fzi) = (0.0, 0.0, 0.0);
                    nb.draw_noise_keyed(key, step, idi, b.id);
                    for q in 0..nb.len {
                        let j = nb.j[q] as usize;
                        let (dx, dy, dz, r2) = (nb.dx[q], nb.dy[q], nb.dz[q], nb.r2[q]);
                        let r = r2.sqrt();
                        let inv_r = 1.0 / r;
                        let vdot =
                            ((vxi - b.vx[j]) * dx + (vyi - b.vy[j]) * dy + (vzi - b.vz[j]) * dz)
                                * inv_r;
                        let f = p.magnitude(r, vdot, nb.theta[q]) * inv_r;
                        let (gx, gy, gz) = (f * dx, f * dy, f * dz);
                        fxi += gx;
                        fyi += gy;
                        fzi += gz;
                        if VIRIAL {
                            vir[0] += 0.5 * dx * gx;
                            vir[1] += 0.5 * dy * gy;
                            vir[2] += 0.5 * dz * gz;
                            vir[3] += 0.5 * dx * gy;
                            vir[4] += 0.5 * dx * gz;
                            vir[5] += 0.5 * dy * gz;
                        }
                    }
                    ox[o] = fxi;
                    oy[o] = fyi;
                    oz[o] = fzi;
                }
                vir
            },
        )
        .collect();
    let mut total = [0.0; 6];
    for v in &partial {
        for a in 0..6 {
            total[a] += v[a];
        }
    }
    total
}

/// Fast solvent forces through the cell list with a half stencil: every pair is evaluated once
/// and its force added to both beads, in the conflict-free block order of
/// [`crate::colour::Colouring`] (deterministic for any thread count). Writes the forces
/// (overwriting) and, when `VIRIAL`, returns the pair virial; otherwise zeros. Noise: one
/// Philox block per four pairs of a bead's list (module documentation).
///
/// # Panics
/// Unless every array has the beads of `b.x` and the cell list was sorted for that many beads
/// (checked once per call: the loop's unchecked and concurrent accesses rely on it).
pub fn forces_half<const VIRIAL: bool>(
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Virial {
    half_stencil::<VIRIAL, false>(Isa::detect(), cells, b, p, key, step, fx, fy, fz)
}

/// [`forces_half`] with a chosen instruction set (every choice gives the same bits; for the
/// tests and benchmarks that compare them).
///
/// # Panics
/// As [`forces_half`], and if the CPU lacks `isa`.
pub fn forces_half_isa<const VIRIAL: bool>(
    isa: Isa,
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Virial {
    half_stencil::<VIRIAL, false>(isa, cells, b, p, key, step, fx, fy, fz)
}

/// [`forces_half`] with the per-pair keyed noise θ(step, min id, max id) of the references
/// ([`NoiseKey::pair`]), for testing the loop against [`forces_all_pairs`]. Not used by the step.
///
/// # Panics
/// Unless every array has the beads of `b.x` and the cell list was sorted for that many beads
/// (checked once per call: the loop's unchecked and concurrent accesses rely on it).
pub fn forces_half_keyed<const VIRIAL: bool>(
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Virial {
    half_stencil::<VIRIAL, true>(Isa::detect(), cells, b, p, key, step, fx, fy, fz)
}

#[allow(clippy::too_many_arguments)]
fn half_stencil<const VIRIAL: bool, const KEYED: bool>(
    isa: Isa,
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Virial {
    let n = b.x.len();
    let lens = [b.y, b.z, b.vx, b.vy, b.vz].map(<[f64]>::len);
    assert!(
        lens.iter()
            .chain(&[b.id.len(), fx.len(), fy.len(), fz.len()])
            .all(|&l| l == n),
        "the bead and force arrays must all have the {n} beads of x"
    );
    cells.assert_indexes(n);
    {
        let [sx, sy, sz] = [&mut *fx, &mut *fy, &mut *fz].map(Shared::new);
        crate::team::for_each(n.div_ceil(CHUNK), |c| {
            let r = crate::team::chunk_range(c, CHUNK, n);
            // SAFETY: chunk c runs once and touches only its own range r.
            unsafe {
                sx.slice(r.clone()).fill(0.0);
                sy.slice(r.clone()).fill(0.0);
                sz.slice(r).fill(0.0);
            }
        });
    }
    let out = [Shared::new(fx), Shared::new(fy), Shared::new(fz)];
    let parts = cells.colouring.run(
        || Neighbours::new(isa),
        |nb, blk| block_forces::<VIRIAL, KEYED>(nb, blk, cells, b, p, key, step, &out),
    );
    sum_virials(&parts)
}

/// Adds r ⊗ g to a virial (xx, yy, zz, xy, xz, yz).
#[inline(always)]
pub(crate) fn add_virial(vir: &mut Virial, d: [f64; 3], g: [f64; 3]) {
    vir[0] += d[0] * g[0];
    vir[1] += d[1] * g[1];
    vir[2] += d[2] * g[2];
    vir[3] += d[0] * g[1];
    vir[4] += d[0] * g[2];
    vir[5] += d[1] * g[2];
}

/// Subtracts g from element `j` of three shared arrays (the partner's share, −g, of a pair's
/// force or impulse).
///
/// # Safety
/// As for [`Shared::add`]: `j` is below the arrays' length and no other thread reads or writes
/// element `j` concurrently.
#[inline(always)]
unsafe fn sub3(out: &[Shared<f64>; 3], j: usize, g: [f64; 3]) {
    unsafe {
        out[0].add(j, -g[0]);
        out[1].add(j, -g[1]);
        out[2].add(j, -g[2]);
    }
}

/// The sum of per-block or per-chunk virials, in their fixed order.
fn sum_virials(parts: &[Virial]) -> Virial {
    let mut total = [0.0; 6];
    for v in parts {
        for a in 0..6 {
            total[a] += v[a];
        }
    }
    total
}

/// The half-stencil pair loop over the cells of one block, in cell order.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn block_forces<const VIRIAL: bool, const KEYED: bool>(
    nb: &mut Neighbours,
    blk: &Block,
    cells: &CellList,
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
    out: &[Shared<f64>; 3],
) -> Virial {
    let mut vir = [0.0; 6];
    nb.for_each_in_block(blk, cells, [b.x, b.y, b.z], p.cutoff, |nb, i| {
        let (vxi, vyi, vzi) = (b.vx[i], b.vy[i], b.vz[i]);
        if KEYED {
            nb.draw_noise_keyed(key, step, b.id[i], b.id);
        } else {
            nb.draw_noise(key, step, Stream::SolventPair, b.id[i]);
        }
        let (mut fxi, mut fyi, mut fzi) = (0.0, 0.0, 0.0);
        let len = nb.len;
        if pair_forces_vector(nb, i, [b.vx, b.vy, b.vz], p) {
            let [gxs, gys, gzs, ..] = &nb.w;
            for q in 0..len {
                let (gx, gy, gz) = (gxs[q], gys[q], gzs[q]);
                fxi += gx;
                fyi += gy;
                fzi += gz;
                // SAFETY: as in the scalar loop below.
                unsafe { sub3(out, nb.j[q] as usize, [gx, gy, gz]) };
                if VIRIAL {
                    add_virial(&mut vir, [nb.dx[q], nb.dy[q], nb.dz[q]], [gx, gy, gz]);
                }
            }
        } else {
            for q in 0..len {
                let j = nb.j[q] as usize;
                let (dx, dy, dz, r2, theta) = (nb.dx[q], nb.dy[q], nb.dz[q], nb.r2[q], nb.theta[q]);
                let r = r2.sqrt();
                let inv_r = 1.0 / r;
                // SAFETY: `collect` took j from a range inside x (asserted or bounds-checked), so
                // j < x.len(), the length of every bead array (asserted on entry).
                let (vxj, vyj, vzj) = unsafe {
                    (
                        *b.vx.get_unchecked(j),
                        *b.vy.get_unchecked(j),
                        *b.vz.get_unchecked(j),
                    )
                };
                let vdot = ((vxi - vxj) * dx + (vyi - vyj) * dy + (vzi - vzj) * dz) * inv_r;
                let f = p.magnitude(r, vdot, theta) * inv_r;
                let (gx, gy, gz) = (f * dx, f * dy, f * dz);
                fxi += gx;
                fyi += gy;
                fzi += gz;
                // SAFETY: j < n as above, and j lies in a cell of this block's write footprint
                // (the cells are contiguous index ranges: `start` is non-decreasing, asserted),
                // which no other block of this colour writes or reads (colour module).
                unsafe { sub3(out, j, [gx, gy, gz]) };
                if VIRIAL {
                    add_virial(&mut vir, [dx, dy, dz], [gx, gy, gz]);
                }
            }
        }
        // SAFETY: i < n (`collect` read x[i] bounds-checked) and i lies in a cell of this
        // block, inside its footprint.
        unsafe {
            out[0].add(i, fxi);
            out[1].add(i, fyi);
            out[2].add(i, fzi);
        }
    });
    vir
}

/// Parameters of the Shardlow pair sweep.
#[derive(Clone, Copy, Debug)]
pub struct SweepParams {
    /// Cutoff r_c (σ).
    pub cutoff: f64,
    /// Friction γ (m/τ).
    pub gamma: f64,
    /// k_B T (ε).
    pub kt: f64,
    /// Time step Δt (τ).
    pub dt: f64,
}

impl SweepParams {
    /// The change Δu of a pair's relative normal velocity u = v_ij·r̂_ij over Δt at distance r,
    /// with ξ a unit-variance number. For bead masses m = 1 the pair's dissipative and random
    /// forces (Eqs. 2 and 4) make u an Ornstein–Uhlenbeck process,
    /// du = −2γ w_D(r) u dt + 2σ w_R(r) dW, stationary variance σ²/γ = 2k_BT = k_BT/μ.
    /// Shardlow's S1 step solves it with the implicit midpoint rule: with x = γ w_D Δt,
    /// u' = d u + a ξ, d = (1 − x)/(1 + x), a = √(2k_BT(1 − d²)) = 2√(2k_BTγΔt) w_R/(1 + x),
    /// so Δu = 2(−x u + √(2k_BTγΔt) w_R ξ)/(1 + x): the explicit impulse divided by (1 + x).
    /// Because a² = 2k_BT(1 − d²) holds exactly for every x ≥ 0, each pair update keeps ⟨u²⟩ =
    /// 2k_BT for any Δt (no temperature drift with Δt), and it agrees with the exact solution
    /// e^{−2x} to O(x³). The pair's velocities change by ±(Δu/2) r̂_ij: momentum is exact.
    #[inline(always)]
    pub fn delta_u(&self, r: f64, u: f64, xi: f64) -> f64 {
        let w_r = 1.0 - r / self.cutoff;
        let x = self.gamma * w_r * w_r * self.dt;
        let kick = (2.0 * self.kt * self.gamma * self.dt).sqrt() * w_r * xi;
        2.0 * (kick - x * u) / (1.0 + x)
    }

    /// Δu/2, the impulse per unit mass on each bead of the pair: (kick − x u)/(1 + x), the
    /// bits of 0.5 · [`SweepParams::delta_u`] (scaling by 2 and by ½ is exact, so
    /// 0.5 · (2a/b) = a/b), two multiplications fewer on the sweep's chain of dependent
    /// updates.
    #[inline(always)]
    pub fn half_delta_u(&self, r: f64, u: f64, xi: f64) -> f64 {
        let w_r = 1.0 - r / self.cutoff;
        let x = self.gamma * w_r * w_r * self.dt;
        let kick = (2.0 * self.kt * self.gamma * self.dt).sqrt() * w_r * xi;
        (kick - x * u) / (1.0 + x)
    }
}

/// The Shardlow (S1) sweep: every solvent pair within r_c, in the conflict-free block order of
/// [`crate::colour`] and, inside a block, in cell order with each bead's half stencil, gets the
/// exact update of [`SweepParams::delta_u`], sequentially (each update sees the velocities
/// left by the previous ones). The order is fixed by the state alone, so the result is the
/// same for any thread count. Noise: Philox stream `Split`, one block per four pairs of a
/// bead's list as in [`forces_half`], a uniform number of unit variance (the update keeps the
/// variance exact for any noise distribution of unit variance).
/// With `VIRIAL`, returns Σ r_ij ⊗ J_ij/Δt of the pair impulses J_ij (the dissipative and
/// random part of the pressure tensor); otherwise zeros.
///
/// # Panics
/// Unless every array has the beads of `pos[0]` and the cell list was sorted for that many
/// beads (checked once per call: the sweep's unchecked and concurrent accesses rely on it).
pub fn shardlow_sweep<const VIRIAL: bool>(
    cells: &CellList,
    pos: [&[f64]; 3],
    vel: [&mut [f64]; 3],
    id: &[u32],
    p: &SweepParams,
    key: &NoiseKey,
    step: u64,
) -> Virial {
    shardlow_sweep_isa::<VIRIAL>(Isa::detect(), cells, pos, vel, id, p, key, step)
}

/// [`shardlow_sweep`] with a chosen instruction set (every choice gives the same bits; for the
/// tests and benchmarks that compare them).
///
/// # Panics
/// As [`shardlow_sweep`], and if the CPU lacks `isa`.
pub fn shardlow_sweep_isa<const VIRIAL: bool>(
    isa: Isa,
    cells: &CellList,
    pos: [&[f64]; 3],
    vel: [&mut [f64]; 3],
    id: &[u32],
    p: &SweepParams,
    key: &NoiseKey,
    step: u64,
) -> Virial {
    let n = pos[0].len();
    let lens = [
        pos[1].len(),
        pos[2].len(),
        vel[0].len(),
        vel[1].len(),
        vel[2].len(),
    ];
    assert!(
        lens.iter().chain(&[id.len()]).all(|&l| l == n),
        "the position, velocity and id arrays must all have the {n} beads of x"
    );
    cells.assert_indexes(n);
    let [vx, vy, vz] = vel;
    let v = [Shared::new(vx), Shared::new(vy), Shared::new(vz)];
    let parts = cells.colouring.run(
        || Neighbours::new(isa),
        |nb, blk| {
            let mut vir = [0.0; 6];
            nb.for_each_in_block(blk, cells, pos, p.cutoff, |nb, i| {
                let idi = id[i];
                // SAFETY (all accesses below): i and every j are below n (`collect` read them
                // from x, bounds-checked; every array has n elements, asserted on entry) and lie
                // in this block's footprint, disjoint from the other blocks of its colour
                // (colour module; `start` non-decreasing, asserted).
                let (mut vxi, mut vyi, mut vzi) =
                    unsafe { (v[0].get(i), v[1].get(i), v[2].get(i)) };
                nb.draw_noise(key, step, Stream::Split, idi);
                let len = nb.len;
                if sweep_geometry_vector(nb, p) {
                    let [exs, eys, ezs, xs, kicks, dens] = &nb.w;
                    for q in 0..len {
                        let j = nb.j[q] as usize;
                        let (ex, ey, ez) = (exs[q], eys[q], ezs[q]);
                        let (vxj, vyj, vzj) = unsafe { (v[0].get(j), v[1].get(j), v[2].get(j)) };
                        let u = (vxi - vxj) * ex + (vyi - vyj) * ey + (vzi - vzj) * ez;
                        // = SweepParams::half_delta_u, its operations in its order.
                        let h = (kicks[q] - xs[q] * u) / dens[q];
                        let (jx, jy, jz) = (h * ex, h * ey, h * ez);
                        vxi += jx;
                        vyi += jy;
                        vzi += jz;
                        unsafe { sub3(&v, j, [jx, jy, jz]) };
                        if VIRIAL {
                            let s = 1.0 / p.dt;
                            add_virial(
                                &mut vir,
                                [nb.dx[q], nb.dy[q], nb.dz[q]],
                                [jx * s, jy * s, jz * s],
                            );
                        }
                    }
                } else {
                    for q in 0..len {
                        let j = nb.j[q] as usize;
                        let (dx, dy, dz, r2, xi) =
                            (nb.dx[q], nb.dy[q], nb.dz[q], nb.r2[q], nb.theta[q]);
                        let r = r2.sqrt();
                        let inv_r = 1.0 / r;
                        let (ex, ey, ez) = (dx * inv_r, dy * inv_r, dz * inv_r);
                        let (vxj, vyj, vzj) = unsafe { (v[0].get(j), v[1].get(j), v[2].get(j)) };
                        let u = (vxi - vxj) * ex + (vyi - vyj) * ey + (vzi - vzj) * ez;
                        let h = p.half_delta_u(r, u, xi);
                        let (jx, jy, jz) = (h * ex, h * ey, h * ez);
                        vxi += jx;
                        vyi += jy;
                        vzi += jz;
                        unsafe { sub3(&v, j, [jx, jy, jz]) };
                        if VIRIAL {
                            let s = 1.0 / p.dt;
                            add_virial(&mut vir, [dx, dy, dz], [jx * s, jy * s, jz * s]);
                        }
                    }
                }
                unsafe {
                    v[0].set(i, vxi);
                    v[1].set(i, vyi);
                    v[2].set(i, vzi);
                }
            });
            vir
        },
    );
    sum_virials(&parts)
}

/// Runs [`pair_forces_avx2`] if `nb` is of [`Isa::Avx2`] and returns true; otherwise does
/// nothing and returns false (the caller runs the scalar loop).
#[inline(always)]
fn pair_forces_vector(nb: &mut Neighbours, i: usize, vel: [&[f64]; 3], p: &PairParams) -> bool {
    #[cfg(target_arch = "x86_64")]
    if nb.isa == Isa::Avx2 {
        // SAFETY: a Neighbours of Isa::Avx2 exists only on a CPU with AVX2.
        unsafe { pair_forces_avx2(nb, i, vel, p) };
        return true;
    }
    let _ = (nb, i, vel, p);
    false
}

/// Runs [`sweep_geometry_avx2`] if `nb` is of [`Isa::Avx2`] and returns true; otherwise false.
#[inline(always)]
fn sweep_geometry_vector(nb: &mut Neighbours, p: &SweepParams) -> bool {
    #[cfg(target_arch = "x86_64")]
    if nb.isa == Isa::Avx2 {
        // SAFETY: a Neighbours of Isa::Avx2 exists only on a CPU with AVX2.
        unsafe { sweep_geometry_avx2(nb, p) };
        return true;
    }
    let _ = (nb, p);
    false
}

/// The arithmetic of one bead's pairs in [`forces_half`], four pairs per instruction: into
/// `nb.w[0..3]` the force g_ij on bead i of each pair q < len, with the operations of the
/// scalar loop in its order (no FMA), so the same bits.
///
/// # Safety
/// The CPU must have AVX2; every j of the list below the velocity arrays' length, and `theta`
/// drawn for the list (len rounded up to 4 entries).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn pair_forces_avx2(nb: &mut Neighbours, i: usize, vel: [&[f64]; 3], p: &PairParams) {
    use std::arch::x86_64::*;
    let len = nb.len;
    let padded = (len + 3) & !3;
    assert!(nb.theta.len() >= padded && nb.j.len() >= padded);
    // The lanes beyond len read bead i (a valid index); their results are not used.
    nb.j[len..padded].fill(i as u32);
    let [vx, vy, vz] = vel;
    let (vxi, vyi, vzi) = (
        _mm256_set1_pd(vx[i]),
        _mm256_set1_pd(vy[i]),
        _mm256_set1_pd(vz[i]),
    );
    let one = _mm256_set1_pd(1.0);
    let cut = _mm256_set1_pd(p.cutoff);
    let a = _mm256_set1_pd(p.conservative);
    let g = _mm256_set1_pd(p.gamma);
    let nz = _mm256_set1_pd(p.noise);
    let [gx, gy, gz, ..] = &mut nb.w;
    for q in (0..padded).step_by(4) {
        // SAFETY: q + 4 ≤ padded ≤ the length of every list array (asserted, `reserve`);
        // the j are below the velocity arrays' length (the caller's contract).
        unsafe {
            let dx = _mm256_loadu_pd(nb.dx.as_ptr().add(q));
            let dy = _mm256_loadu_pd(nb.dy.as_ptr().add(q));
            let dz = _mm256_loadu_pd(nb.dz.as_ptr().add(q));
            let r2 = _mm256_loadu_pd(nb.r2.as_ptr().add(q));
            let theta = _mm256_loadu_pd(nb.theta.as_ptr().add(q));
            let j = nb.j.get_unchecked(q..q + 4);
            let gather = |v: &[f64]| {
                _mm256_setr_pd(
                    *v.get_unchecked(j[0] as usize),
                    *v.get_unchecked(j[1] as usize),
                    *v.get_unchecked(j[2] as usize),
                    *v.get_unchecked(j[3] as usize),
                )
            };
            let (vxj, vyj, vzj) = (gather(vx), gather(vy), gather(vz));
            let r = _mm256_sqrt_pd(r2);
            let inv_r = _mm256_div_pd(one, r);
            // ((vxi − vxj) dx + (vyi − vyj) dy) + (vzi − vzj) dz, times 1/r
            let vdot = _mm256_mul_pd(
                _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_mul_pd(_mm256_sub_pd(vxi, vxj), dx),
                        _mm256_mul_pd(_mm256_sub_pd(vyi, vyj), dy),
                    ),
                    _mm256_mul_pd(_mm256_sub_pd(vzi, vzj), dz),
                ),
                inv_r,
            );
            // PairParams::magnitude: (a w_R − (γ w_D) v̂) + (σ' w_R) θ
            let w_r = _mm256_sub_pd(one, _mm256_div_pd(r, cut));
            let w_d = _mm256_mul_pd(w_r, w_r);
            let m = _mm256_add_pd(
                _mm256_sub_pd(
                    _mm256_mul_pd(a, w_r),
                    _mm256_mul_pd(_mm256_mul_pd(g, w_d), vdot),
                ),
                _mm256_mul_pd(_mm256_mul_pd(nz, w_r), theta),
            );
            let f = _mm256_mul_pd(m, inv_r);
            _mm256_storeu_pd(gx.as_mut_ptr().add(q), _mm256_mul_pd(f, dx));
            _mm256_storeu_pd(gy.as_mut_ptr().add(q), _mm256_mul_pd(f, dy));
            _mm256_storeu_pd(gz.as_mut_ptr().add(q), _mm256_mul_pd(f, dz));
        }
    }
}

/// The geometry of one bead's pairs in [`shardlow_sweep`], four pairs per instruction: into
/// `nb.w` r̂ (three arrays), x = γ w_D Δt, the kick √(2k_BTγΔt) w_R ξ and 1 + x of each pair
/// (the parts of [`SweepParams::delta_u`] that do not depend on the velocities), with the
/// operations of the scalar code in its order (no FMA), so the same bits.
///
/// # Safety
/// The CPU must have AVX2, and `theta` drawn for the list (len rounded up to 4 entries).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sweep_geometry_avx2(nb: &mut Neighbours, p: &SweepParams) {
    use std::arch::x86_64::*;
    let padded = (nb.len + 3) & !3;
    assert!(nb.theta.len() >= padded && nb.j.len() >= padded);
    let one = _mm256_set1_pd(1.0);
    let cut = _mm256_set1_pd(p.cutoff);
    let g = _mm256_set1_pd(p.gamma);
    let dt = _mm256_set1_pd(p.dt);
    let c = _mm256_set1_pd((2.0 * p.kt * p.gamma * p.dt).sqrt());
    let [ex, ey, ez, xs, kicks, dens] = &mut nb.w;
    for q in (0..padded).step_by(4) {
        // SAFETY: q + 4 ≤ padded ≤ the length of every list array (asserted, `reserve`).
        unsafe {
            let dx = _mm256_loadu_pd(nb.dx.as_ptr().add(q));
            let dy = _mm256_loadu_pd(nb.dy.as_ptr().add(q));
            let dz = _mm256_loadu_pd(nb.dz.as_ptr().add(q));
            let r2 = _mm256_loadu_pd(nb.r2.as_ptr().add(q));
            let xi = _mm256_loadu_pd(nb.theta.as_ptr().add(q));
            let r = _mm256_sqrt_pd(r2);
            let inv_r = _mm256_div_pd(one, r);
            _mm256_storeu_pd(ex.as_mut_ptr().add(q), _mm256_mul_pd(dx, inv_r));
            _mm256_storeu_pd(ey.as_mut_ptr().add(q), _mm256_mul_pd(dy, inv_r));
            _mm256_storeu_pd(ez.as_mut_ptr().add(q), _mm256_mul_pd(dz, inv_r));
            let w_r = _mm256_sub_pd(one, _mm256_div_pd(r, cut));
            // x = ((γ w_R) w_R) Δt, kick = (√(2k_BTγΔt) w_R) ξ
            let x = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(g, w_r), w_r), dt);
            _mm256_storeu_pd(xs.as_mut_ptr().add(q), x);
            _mm256_storeu_pd(
                kicks.as_mut_ptr().add(q),
                _mm256_mul_pd(_mm256_mul_pd(c, w_r), xi),
            );
            _mm256_storeu_pd(dens.as_mut_ptr().add(q), _mm256_add_pd(one, x));
        }
    }
}

/// The work of one half-stencil pair loop on the current state: (candidates scanned, pairs
/// within the cutoff), summed over all beads (serial; for benchmarks that report the time per
/// candidate and per pair).
pub fn pair_counts(cells: &CellList, pos: [&[f64]; 3], cutoff: f64) -> (u64, u64) {
    let n = pos[0].len();
    cells.assert_indexes(n);
    let mut candidates = 0u64;
    for c in 0..cells.n_cells() {
        let st = cells.half_stencil(c);
        let (c0, c1) = (cells.start[c] as usize, cells.start[c + 1] as usize);
        let all: u64 = st.ranges[..st.len]
            .iter()
            .map(|&(lo, hi)| (hi - lo) as u64)
            .sum();
        // Bead i of the cell scans its own cell only after itself.
        for i in c0..c1 {
            candidates += all - (i + 1 - c0) as u64;
        }
    }
    let mut pairs = 0u64;
    let mut nb = Neighbours::new(Isa::Scalar);
    cells.colouring.for_each_block(|blk| {
        nb.for_each_in_block(blk, cells, pos, cutoff, |nb, _| pairs += nb.len as u64);
    });
    (candidates, pairs)
}

/// Plain all-pairs reference (O(N²), minimum image), for testing the fast kernel.
/// Written for clarity, not speed: each pair once, Newton's third law applied explicitly.
pub fn forces_all_pairs(
    length: [f64; 3],
    b: &BeadView,
    p: &PairParams,
    key: &NoiseKey,
    step: u64,
) -> (Vec<[f64; 3]>, Virial) {
    let n = b.x.len();
    let mut f = vec![[0.0; 3]; n];
    let mut vir = [0.0; 6];
    let image = |d: f64, a: usize| d - length[a] * (d / length[a]).round();
    for i in 0..n {
        for j in (i + 1)..n {
            let d = [
                image(b.x[i] - b.x[j], 0),
                image(b.y[i] - b.y[j], 1),
                image(b.z[i] - b.z[j], 2),
            ];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if r >= p.cutoff {
                continue;
            }
            let e = [d[0] / r, d[1] / r, d[2] / r];
            let v = [b.vx[i] - b.vx[j], b.vy[i] - b.vy[j], b.vz[i] - b.vz[j]];
            let vdot = v[0] * e[0] + v[1] * e[1] + v[2] * e[2];
            let m = p.magnitude(r, vdot, key.pair(step, b.id[i], b.id[j]));
            for a in 0..3 {
                f[i][a] += m * e[a];
                f[j][a] -= m * e[a];
            }
            let g = [m * e[0], m * e[1], m * e[2]];
            vir[0] += d[0] * g[0];
            vir[1] += d[1] * g[1];
            vir[2] += d[2] * g[2];
            vir[3] += d[0] * g[1];
            vir[4] += d[0] * g[2];
            vir[5] += d[1] * g[2];
        }
    }
    (f, vir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use crate::sim::Simulation;

    fn small() -> Simulation {
        let sc = Scene::builtin()
            .with_overrides(&["colloid.enabled=false".into(), "box.length=4.0".into()])
            .unwrap();
        Simulation::new(&sc).unwrap()
    }

    fn half_with(sim: &Simulation, cells: &CellList, n_force: usize) {
        let mut f = [vec![0.0; n_force], vec![0.0; n_force], vec![0.0; n_force]];
        let [fx, fy, fz] = &mut f;
        forces_half::<false>(cells, &sim.beads(), &sim.pair, &sim.key, 0, fx, fy, fz);
    }

    /// A solvent of side 7 after 30 steps (thermal velocities, sorted cells).
    fn thermal() -> Simulation {
        let sc = Scene::builtin()
            .with_overrides(&["colloid.enabled=false".into(), "box.length=7.0".into()])
            .unwrap();
        let mut sim = Simulation::new(&sc).unwrap();
        for _ in 0..30 {
            sim.step(false).unwrap();
        }
        sim
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Every instruction set gives the half-stencil forces and virial of the scalar code bit
    /// for bit (the vector code repeats its operations in its order; neighbours module).
    #[test]
    fn half_stencil_forces_are_the_same_bits_for_every_instruction_set() {
        let sim = thermal();
        let n = sim.n_solvent();
        let run = |isa: Isa| {
            let mut f = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let [fx, fy, fz] = &mut f;
            let vir = forces_half_isa::<true>(
                isa,
                &sim.cells,
                &sim.beads(),
                &sim.pair,
                &sim.key,
                5,
                fx,
                fy,
                fz,
            );
            (f.map(|a| bits(&a)), bits(&vir))
        };
        let reference = run(Isa::Scalar);
        assert!(reference.0[0].iter().any(|&b| b != 0));
        for isa in Isa::all_available() {
            assert_eq!(run(isa), reference, "{}", isa.name());
        }
    }

    /// Every instruction set gives the Shardlow sweep's velocities and virial of the scalar
    /// code bit for bit.
    #[test]
    fn shardlow_sweep_is_the_same_bits_for_every_instruction_set() {
        let sim = thermal();
        let p = SweepParams {
            cutoff: sim.scene.cutoff,
            gamma: 4.5,
            kt: 1.0,
            dt: 0.03,
        };
        let run = |isa: Isa| {
            let (mut vx, mut vy, mut vz) = (sim.vx.clone(), sim.vy.clone(), sim.vz.clone());
            let vir = shardlow_sweep_isa::<true>(
                isa,
                &sim.cells,
                [&sim.x, &sim.y, &sim.z],
                [&mut vx, &mut vy, &mut vz],
                &sim.id,
                &p,
                &sim.key,
                9,
            );
            ([bits(&vx), bits(&vy), bits(&vz)], bits(&vir))
        };
        let reference = run(Isa::Scalar);
        assert_ne!(reference.0[0], bits(&sim.vx));
        for isa in Isa::all_available() {
            assert_eq!(run(isa), reference, "{}", isa.name());
        }
    }

    /// `pair_counts` finds every pair within the cutoff once (against a count of all pairs) and
    /// at least as many candidates.
    #[test]
    fn pair_counts_count_every_pair_once() {
        let sim = thermal();
        let (candidates, pairs) = pair_counts(&sim.cells, [&sim.x, &sim.y, &sim.z], 1.0);
        let l = sim.scene.box_lengths;
        let image = |d: f64, a: usize| d - l[a] * (d / l[a]).round();
        let n = sim.n_solvent();
        let mut want = 0u64;
        for i in 0..n {
            for j in i + 1..n {
                let d = [
                    sim.x[i] - sim.x[j],
                    sim.y[i] - sim.y[j],
                    sim.z[i] - sim.z[j],
                ];
                let d = [0, 1, 2].map(|a| image(d[a], a));
                want += u64::from(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1.0);
            }
        }
        assert_eq!(pairs, want);
        assert!(
            candidates > 5 * pairs,
            "{candidates} candidates for {pairs} pairs"
        );
    }

    /// The matching call runs (the panics below come from the checks, not from the setup).
    #[test]
    fn half_stencil_kernel_runs_on_matching_arrays() {
        let sim = small();
        half_with(&sim, &sim.cells, sim.n_solvent());
    }

    #[test]
    #[should_panic(expected = "must all have the")]
    fn half_stencil_kernel_refuses_a_short_force_array() {
        let sim = small();
        half_with(&sim, &sim.cells, sim.n_solvent() - 1);
    }

    #[test]
    #[should_panic(expected = "the cell list holds")]
    fn half_stencil_kernel_refuses_a_cell_list_of_other_beads() {
        let sim = small();
        let other = CellList::new(sim.scene.box_lengths, sim.scene.cutoff, sim.n_solvent());
        half_with(&sim, &other, sim.n_solvent());
    }

    #[test]
    #[should_panic(expected = "not sorted")]
    fn half_stencil_kernel_refuses_a_tampered_cell_list() {
        let sim = small();
        let mut cells = sim.cells.clone();
        let k = cells.start.len() / 2;
        cells.start[k] = cells.start[k + 1] + 1;
        half_with(&sim, &cells, sim.n_solvent());
    }

    #[test]
    #[should_panic(expected = "must all have the")]
    fn shardlow_sweep_refuses_a_short_velocity_array() {
        let sim = small();
        let n = sim.n_solvent();
        let (mut vx, mut vy, mut vz) = (vec![0.0; n], vec![0.0; n - 1], vec![0.0; n]);
        let p = SweepParams {
            cutoff: 1.0,
            gamma: 1.0,
            kt: 1.0,
            dt: 0.01,
        };
        shardlow_sweep::<false>(
            &sim.cells,
            [&sim.x, &sim.y, &sim.z],
            [&mut vx, &mut vy, &mut vz],
            &sim.id,
            &p,
            &sim.key,
            0,
        );
    }
}
