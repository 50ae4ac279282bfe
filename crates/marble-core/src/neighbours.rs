//! The beads within the cutoff of one bead: the candidate scan of the pair loops.
//!
//! For bead i the scan runs over the index ranges of its stencil (contiguous in the sorted
//! arrays), computes r_ij − shift and r² for every candidate, and keeps those with r² < r_c² in
//! a structure of arrays (j, dx, dy, dz, r²), in scan order. It is the largest part of a pair
//! loop: about 40 candidates per bead for 6.3 pairs in the half stencil.
//!
//! Two implementations give the same list, bit for bit: the scalar scan (any CPU) and an AVX2
//! scan (x86-64 with AVX2, detected at run time) that tests four candidates at once and
//! compresses the kept ones with one permutation per array. The AVX2 scan uses the same
//! operations in the same order as the scalar one (subtractions, then (dx² + dy²) + dz², no
//! fused multiply–add), and IEEE arithmetic is exact per lane, so the kept candidates and their
//! distances are identical: the choice changes the speed, never the trajectory (tested, and
//! the golden run is the same with either). `MARBLE_SIMD=off` in the environment selects the
//! scalar scan, for comparison.

use crate::cells::{CellList, HalfStencil};
use crate::colour::Block;
use crate::philox::{NoiseKey, Stream};
use std::sync::OnceLock;

/// Instruction set of the candidate scan and of the vectorised pair arithmetic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Plain Rust, any CPU.
    Scalar,
    /// x86-64 AVX2 (four f64 lanes), without FMA.
    Avx2,
}

impl Isa {
    /// The fastest available on this CPU, unless `MARBLE_SIMD=off` (decided once per process).
    pub fn detect() -> Isa {
        static ISA: OnceLock<Isa> = OnceLock::new();
        *ISA.get_or_init(|| {
            let off = std::env::var("MARBLE_SIMD").is_ok_and(|v| v == "off");
            if !off && Isa::avx2_available() {
                Isa::Avx2
            } else {
                Isa::Scalar
            }
        })
    }

    /// Whether this CPU has AVX2.
    pub fn avx2_available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// Every instruction set this CPU can run (the scalar one first), for tests and benchmarks.
    pub fn all_available() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar];
        if Isa::avx2_available() {
            v.push(Isa::Avx2);
        }
        v
    }

    /// Lower-case name, as printed by `marble bench`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
        }
    }
}

/// The neighbour list of one bead, in scan order, with scratch for the pair arithmetic.
pub(crate) struct Neighbours {
    pub isa: Isa,
    pub len: usize,
    pub j: Vec<u32>,
    pub dx: Vec<f64>,
    pub dy: Vec<f64>,
    pub dz: Vec<f64>,
    pub r2: Vec<f64>,
    pub theta: Vec<f64>,
    /// Per-pair scratch of the vectorised pair arithmetic (as long as `j`).
    pub w: [Vec<f64>; 6],
}

impl Neighbours {
    pub fn new(isa: Isa) -> Neighbours {
        if isa == Isa::Avx2 {
            assert!(Isa::avx2_available(), "AVX2 requested on a CPU without it");
        }
        Neighbours {
            isa,
            len: 0,
            j: Vec::new(),
            dx: Vec::new(),
            dy: Vec::new(),
            dz: Vec::new(),
            r2: Vec::new(),
            theta: Vec::new(),
            w: Default::default(),
        }
    }

    /// Makes room for `need` entries plus the 4 that a vector store may write beyond them.
    #[inline(always)]
    fn reserve(&mut self, need: usize) {
        let need = need + 4;
        if self.j.len() < need {
            let cap = need.next_power_of_two();
            self.j.resize(cap, 0);
            for v in [&mut self.dx, &mut self.dy, &mut self.dz, &mut self.r2] {
                v.resize(cap, 0.0);
            }
            for v in &mut self.w {
                v.resize(cap, 0.0);
            }
        }
    }

    /// θ for the pairs q = 0 … len − 1 of bead i's list: word q mod 4 of the Philox block
    /// (step, stream, id_i, 2³¹ + ⌊q/4⌋) (documentation of [`crate::solvent`]). Only for loops
    /// that evaluate each pair once (half stencil). Fills whole blocks, so `theta` has at least
    /// len rounded up to 4 entries.
    #[inline(always)]
    pub fn draw_noise(&mut self, key: &NoiseKey, step: u64, stream: Stream, idi: u32) {
        let need = (self.len + 3) & !3;
        if self.theta.len() < need {
            self.theta.resize(need.max(self.j.len()), 0.0);
        }
        for (t, c) in self.theta[..need].chunks_exact_mut(4).enumerate() {
            c.copy_from_slice(&key.pair_block(step, stream, idi, t as u32));
        }
    }

    /// θ_ij = θ(step, min id, max id) for every neighbour (the references' keyed noise; the
    /// same from either side of a pair). Fills `theta` to len rounded up to 4 (zeros beyond len).
    #[inline(always)]
    pub fn draw_noise_keyed(&mut self, key: &NoiseKey, step: u64, idi: u32, id: &[u32]) {
        let need = (self.len + 3) & !3;
        if self.theta.len() < need {
            self.theta.resize(need.max(self.j.len()), 0.0);
        }
        for (t, &j) in self.theta[..self.len].iter_mut().zip(&self.j[..self.len]) {
            *t = key.pair(step, idi, id[j as usize]);
        }
        self.theta[self.len..need].fill(0.0);
    }

    /// Visits the beads of one block in cell order (the fixed order of the colour module): for
    /// each bead i, collects its half-stencil neighbours within `cutoff` and calls `visit`.
    #[inline(always)]
    pub fn for_each_in_block(
        &mut self,
        blk: &Block,
        cells: &CellList,
        pos: [&[f64]; 3],
        cutoff: f64,
        mut visit: impl FnMut(&mut Neighbours, usize),
    ) {
        let rc2 = cutoff * cutoff;
        let mut st = HalfStencil::default();
        for cx in blk.x.clone() {
            for cy in blk.y.clone() {
                let col = cells.half_columns(cx, cy);
                for cz in blk.z.clone() {
                    let c = cells.index(cx, cy, cz);
                    let (c0, c1) = (cells.start[c] as usize, cells.start[c + 1] as usize);
                    if c0 == c1 {
                        continue;
                    }
                    cells.half_stencil_into(&col, cz, &mut st);
                    for i in c0..c1 {
                        st.ranges[0].0 = i as u32 + 1;
                        self.collect::<false>(
                            i,
                            &st.ranges[..st.len],
                            &st.shifts[..st.len],
                            pos,
                            rc2,
                        );
                        visit(self, i);
                    }
                }
            }
        }
    }

    /// Candidates from `ranges` (each with the periodic shift to subtract from bead i); with
    /// `SKIP_SELF`, bead i itself is excluded (full stencil; always the scalar scan).
    ///
    /// # Panics
    /// If a range is not inside the position arrays.
    #[inline(always)]
    pub fn collect<const SKIP_SELF: bool>(
        &mut self,
        i: usize,
        ranges: &[(u32, u32)],
        shifts: &[[f64; 3]],
        pos: [&[f64]; 3],
        rc2: f64,
    ) {
        #[cfg(target_arch = "x86_64")]
        if !SKIP_SELF && self.isa == Isa::Avx2 {
            // SAFETY: `new` asserted that the CPU has AVX2.
            unsafe { self.collect_avx2(i, ranges, shifts, pos, rc2) };
            return;
        }
        self.collect_scalar::<SKIP_SELF>(i, ranges, shifts, pos, rc2);
    }

    /// The scalar scan: every candidate written unconditionally, kept by advancing the count
    /// (branch-free).
    #[inline(always)]
    fn collect_scalar<const SKIP_SELF: bool>(
        &mut self,
        i: usize,
        ranges: &[(u32, u32)],
        shifts: &[[f64; 3]],
        pos: [&[f64]; 3],
        rc2: f64,
    ) {
        self.len = 0;
        let [x, y, z] = pos;
        let (xi, yi, zi) = (x[i], y[i], z[i]);
        for s in 0..ranges.len() {
            let (lo, hi) = (ranges[s].0 as usize, ranges[s].1 as usize);
            self.reserve(self.len + hi.saturating_sub(lo));
            let [sx, sy, sz] = shifts[s];
            let (xs, ys, zs) = (xi - sx, yi - sy, zi - sz);
            let mut n = self.len;
            let (xr, yr, zr) = (&x[lo..hi], &y[lo..hi], &z[lo..hi]);
            let cap = self.j.len();
            let (jb, db) = (
                &mut self.j[..cap],
                [&mut self.dx, &mut self.dy, &mut self.dz],
            );
            let rb = &mut self.r2[..cap];
            let [bx, by, bz] = db.map(|v| &mut v[..cap]);
            for (k, ((&xj, &yj), &zj)) in xr.iter().zip(yr).zip(zr).enumerate() {
                let j = lo + k;
                let dx = xs - xj;
                let dy = ys - yj;
                let dz = zs - zj;
                let r2 = dx * dx + dy * dy + dz * dz;
                // SAFETY: n ≤ self.len + k < self.len + (hi − lo) + 4 ≤ cap (n grows by at most
                // one per candidate; `reserve` made room).
                unsafe {
                    *jb.get_unchecked_mut(n) = j as u32;
                    *bx.get_unchecked_mut(n) = dx;
                    *by.get_unchecked_mut(n) = dy;
                    *bz.get_unchecked_mut(n) = dz;
                    *rb.get_unchecked_mut(n) = r2;
                }
                n += ((r2 < rc2) & (!SKIP_SELF | (j != i))) as usize;
            }
            self.len = n;
        }
    }

    /// The AVX2 scan: four candidates per iteration, the kept lanes compressed to the front by
    /// one permutation per array (table [`COMPRESS`]) and stored whole; the count advances by
    /// the number kept. A range's last partial group reads on into the following beads where the
    /// arrays have them (their lanes masked off), else it is done by the scalar code.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn collect_avx2(
        &mut self,
        i: usize,
        ranges: &[(u32, u32)],
        shifts: &[[f64; 3]],
        pos: [&[f64]; 3],
        rc2: f64,
    ) {
        use std::arch::x86_64::*;
        self.len = 0;
        let [x, y, z] = pos;
        let n_all = x.len();
        assert!(
            y.len() == n_all && z.len() == n_all,
            "position arrays of unequal length"
        );
        let (xi, yi, zi) = (x[i], y[i], z[i]);
        let vrc2 = _mm256_set1_pd(rc2);
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 0, 0, 0, 0);
        for s in 0..ranges.len() {
            let (lo, hi) = (ranges[s].0 as usize, ranges[s].1 as usize);
            assert!(lo <= hi && hi <= n_all, "range {lo}..{hi} of {n_all} beads");
            self.reserve(self.len + (hi - lo));
            let [sx, sy, sz] = shifts[s];
            let (xs, ys, zs) = (xi - sx, yi - sy, zi - sz);
            let (vxs, vys, vzs) = (_mm256_set1_pd(xs), _mm256_set1_pd(ys), _mm256_set1_pd(zs));
            let mut n = self.len;
            let mut k = lo;
            let (px, py, pz) = (x.as_ptr(), y.as_ptr(), z.as_ptr());
            let (oj, ox, oy, oz, or) = (
                self.j.as_mut_ptr(),
                self.dx.as_mut_ptr(),
                self.dy.as_mut_ptr(),
                self.dz.as_mut_ptr(),
                self.r2.as_mut_ptr(),
            );
            // SAFETY (loads): k + 4 ≤ n_all, the length of x, y and z. (Stores): n ≤ self.len +
            // (k − lo) < self.len + (hi − lo), and `reserve` gave every buffer 4 more entries.
            while k < hi && k + 4 <= n_all {
                unsafe {
                    let dx = _mm256_sub_pd(vxs, _mm256_loadu_pd(px.add(k)));
                    let dy = _mm256_sub_pd(vys, _mm256_loadu_pd(py.add(k)));
                    let dz = _mm256_sub_pd(vzs, _mm256_loadu_pd(pz.add(k)));
                    let r2 = _mm256_add_pd(
                        _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                        _mm256_mul_pd(dz, dz),
                    );
                    let mut m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, vrc2)) as usize;
                    if hi - k < 4 {
                        m &= (1 << (hi - k)) - 1;
                    }
                    let p = _mm256_loadu_si256(COMPRESS[m].as_ptr() as *const __m256i);
                    let pack = |v: __m256d| {
                        _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), p))
                    };
                    _mm256_storeu_pd(ox.add(n), pack(dx));
                    _mm256_storeu_pd(oy.add(n), pack(dy));
                    _mm256_storeu_pd(oz.add(n), pack(dz));
                    _mm256_storeu_pd(or.add(n), pack(r2));
                    let jv = _mm256_add_epi32(_mm256_set1_epi32(k as i32), lanes);
                    let jp = _mm256_loadu_si256(COMPRESS_J[m].as_ptr() as *const __m256i);
                    let js = _mm256_permutevar8x32_epi32(jv, jp);
                    _mm_storeu_si128(oj.add(n) as *mut __m128i, _mm256_castsi256_si128(js));
                    n += m.count_ones() as usize;
                }
                k += 4;
            }
            // The end of the arrays: the scalar code for the last (< 4) candidates.
            while k < hi {
                let dx = xs - x[k];
                let dy = ys - y[k];
                let dz = zs - z[k];
                let r2 = dx * dx + dy * dy + dz * dz;
                self.j[n] = k as u32;
                self.dx[n] = dx;
                self.dy[n] = dy;
                self.dz[n] = dz;
                self.r2[n] = r2;
                n += (r2 < rc2) as usize;
                k += 1;
            }
            self.len = n;
        }
    }
}

/// For each 4-bit mask of kept lanes, the 32-bit permutation indices that move the kept f64
/// lanes, in order, to the front of a 256-bit vector.
const COMPRESS: [[i32; 8]; 16] = compress_table(2);
/// The same for four 32-bit lanes (the j indices).
const COMPRESS_J: [[i32; 8]; 16] = compress_table(1);

const fn compress_table(width: usize) -> [[i32; 8]; 16] {
    let mut t = [[0i32; 8]; 16];
    let mut m = 0;
    while m < 16 {
        let mut out = 0;
        let mut lane = 0;
        while lane < 4 {
            if m & (1 << lane) != 0 {
                let mut w = 0;
                while w < width {
                    t[m][out * width + w] = (lane * width + w) as i32;
                    w += 1;
                }
                out += 1;
            }
            lane += 1;
        }
        m += 1;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 scan keeps the same candidates with the same bits as the scalar scan, on ranges
    /// of every length 0–13 at every offset, up to the arrays' end (the scalar tail), with
    /// beads at exactly the cutoff, and with a periodic shift.
    #[test]
    fn avx2_scan_equals_the_scalar_scan() {
        if !Isa::avx2_available() {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let m = 61;
        let mut state = 99u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0
        };
        let mut pos: Vec<Vec<f64>> = (0..3).map(|_| (0..m).map(|_| next()).collect()).collect();
        // Bead 5 exactly at the cutoff of bead 0 (r² = rc² is not kept).
        pos[0][5] = pos[0][0] + 1.0;
        pos[1][5] = pos[1][0];
        pos[2][5] = pos[2][0];
        let p = [&pos[0][..], &pos[1][..], &pos[2][..]];
        let (mut a, mut b) = (Neighbours::new(Isa::Scalar), Neighbours::new(Isa::Avx2));
        let mut compared = 0;
        for i in [0, 7, 60] {
            for lo in 0..m {
                for len in 0..14 {
                    let hi = (lo + len).min(m);
                    for shift in [[0.0; 3], [2.0, 0.0, -2.0]] {
                        let ranges = [(lo as u32, hi as u32), (0, 3)];
                        let shifts = [shift, [0.0; 3]];
                        a.collect::<false>(i, &ranges, &shifts, p, 1.0);
                        b.collect::<false>(i, &ranges, &shifts, p, 1.0);
                        assert_eq!(a.len, b.len, "i = {i}, {lo}..{hi}");
                        let n = a.len;
                        assert_eq!(a.j[..n], b.j[..n]);
                        for (u, v) in [
                            (&a.dx, &b.dx),
                            (&a.dy, &b.dy),
                            (&a.dz, &b.dz),
                            (&a.r2, &b.r2),
                        ] {
                            let (u, v): (Vec<u64>, Vec<u64>) = (
                                u[..n].iter().map(|x| x.to_bits()).collect(),
                                v[..n].iter().map(|x| x.to_bits()).collect(),
                            );
                            assert_eq!(u, v);
                        }
                        compared += n;
                    }
                }
            }
        }
        assert!(compared > 5_000, "only {compared} neighbours compared");
    }

    /// The compression tables move exactly the kept lanes, in order.
    #[test]
    fn compress_tables_keep_the_masked_lanes_in_order() {
        for m in 0..16usize {
            let kept: Vec<i32> = (0..4).filter(|l| m & (1 << l) != 0).collect();
            for (o, &l) in kept.iter().enumerate() {
                assert_eq!(COMPRESS_J[m][o], l);
                assert_eq!(COMPRESS[m][2 * o], 2 * l);
                assert_eq!(COMPRESS[m][2 * o + 1], 2 * l + 1);
            }
        }
    }
}
