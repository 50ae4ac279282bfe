//! Cell list with spatial sorting.
//!
//! The box of sides L_x, L_y, L_z is cut into n_x n_y n_z cells of sides L_a/n_a ≥ r_c. After every drift the beads
//! are counting-sorted by cell (stable, so the order is a pure function of the state), which
//! keeps neighbours close in memory and makes each cell a contiguous index range
//! `start[c]..start[c + 1]`. The pair loop then streams over the 27 neighbouring ranges.

use crate::colour::Colouring;
use crate::team::{self, Shared};

/// Cell geometry and the contiguous ranges of the current sort.
#[derive(Clone, Debug)]
pub struct CellList {
    /// Cells along x, y and z.
    pub n: [usize; 3],
    /// Cell sides L_a/n_a (σ).
    pub side: [f64; 3],
    /// Box sides L_a (σ).
    pub length: [f64; 3],
    /// `start[c]..start[c+1]` are the beads of cell c; length n_x n_y n_z + 1.
    pub start: Vec<u32>,
    /// Cell of each (sorted) bead.
    pub cell_of: Vec<u32>,
    /// Conflict-free parallel order of the (x, y) columns for half-stencil loops.
    pub colouring: Colouring,
    scratch_cell: Vec<u32>,
    scratch_hist: Vec<u32>,
}

/// Half stencil of one cell: the cell itself and 13 of its 26 neighbours, chosen so that every
/// unordered pair of neighbouring cells appears exactly once (x offsets {0, +1}, y offsets
/// {−1, 0, +1}). `ranges[0]` is the cell's own column from the cell's first bead up to the end
/// of the cell above it in z (the caller starts it after bead i, so pairs inside the cell are
/// taken once); up to 10 ranges in all.
#[derive(Clone, Copy, Debug, Default)]
pub struct HalfStencil {
    pub len: usize,
    pub ranges: [(u32, u32); 10],
    pub shifts: [[f64; 3]; 10],
}

/// Sorted-neighbour stencil of one cell: the index ranges of its 27 neighbouring cells (itself
/// included) with the periodic shift of each. The three cells along z of one (x, y) column are
/// contiguous in the sorted array, so they are merged into one range where they share a shift:
/// 9 ranges in the interior, up to 18 at a z face.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stencil {
    pub len: usize,
    pub ranges: [(u32, u32); 18],
    pub shifts: [[f64; 3]; 18],
}

impl CellList {
    /// Cells of sides at least `min_side` in a box of sides `length` (needs L_a/min_side ≥ 3),
    /// at most about 2 cells per bead (a tiny cutoff must not allocate a huge empty grid;
    /// larger cells are always correct, only slower).
    pub fn new(length: [f64; 3], min_side: f64, n_beads: usize) -> CellList {
        let cells = 2.0 * n_beads.max(14) as f64;
        let cubic = crate::scene::is_cube(length);
        let n = [0, 1, 2].map(|a| {
            // The cap keeps the grid's shape: cap_a³ ≈ 2 N L_a³/V (for a cube, ∛(2N)).
            let share = if cubic {
                cells
            } else {
                cells * length[a].powi(3) / length.iter().product::<f64>()
            };
            let cap = (share.cbrt().floor() as usize).max(3);
            ((length[a] / min_side).floor().min(1e6) as usize).clamp(3, cap)
        });
        CellList {
            n,
            side: [0, 1, 2].map(|a| length[a] / n[a] as f64),
            length,
            start: vec![0; n[0] * n[1] * n[2] + 1],
            cell_of: Vec::new(),
            colouring: Colouring::new(n),
            scratch_cell: Vec::new(),
            scratch_hist: Vec::new(),
        }
    }

    /// Number of cells n_x n_y n_z.
    #[inline(always)]
    pub fn n_cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Panics unless this cell list indexes exactly `n_beads` beads: n_x n_y n_z + 1 cell
    /// starts, non-decreasing (every cell a contiguous index range, disjoint from the others)
    /// and ending at `n_beads`, with the colouring of this grid. O(cells) once per call of a
    /// pair kernel: their unchecked indexing and their concurrent writes by the blocks of one
    /// colour are sound only for such a list, and the fields are public.
    pub fn assert_indexes(&self, n_beads: usize) {
        let n_cells = self.n_cells();
        assert!(
            self.start.len() == n_cells + 1 && self.colouring.n() == self.n,
            "cell list of {:?} cells with {} cell starts and a colouring for {:?}",
            self.n,
            self.start.len(),
            self.colouring.n()
        );
        assert_eq!(
            self.start[n_cells] as usize, n_beads,
            "the cell list holds {} beads, the arrays {n_beads}",
            self.start[n_cells]
        );
        assert!(
            self.start.windows(2).all(|w| w[0] <= w[1]),
            "the cell starts are not sorted"
        );
    }

    /// Cell coordinate along axis `a` of a wrapped coordinate in [0, L_a).
    #[inline(always)]
    pub fn coord(&self, a: usize, x: f64) -> usize {
        ((x / self.side[a]) as usize).min(self.n[a] - 1)
    }

    /// Linear index of cell (cx, cy, cz).
    #[inline(always)]
    pub fn index(&self, cx: usize, cy: usize, cz: usize) -> usize {
        (cx * self.n[1] + cy) * self.n[2] + cz
    }

    /// The coordinates (cx, cy, cz) of cell `c`.
    #[inline(always)]
    fn coords(&self, c: usize) -> [isize; 3] {
        let cz = c % self.n[2];
        let cy = (c / self.n[2]) % self.n[1];
        let cx = c / (self.n[1] * self.n[2]);
        [cx as isize, cy as isize, cz as isize]
    }

    /// The cell of a wrapped position.
    #[inline(always)]
    pub fn cell_of_position(&self, x: f64, y: f64, z: f64) -> usize {
        self.index(self.coord(0, x), self.coord(1, y), self.coord(2, z))
    }

    /// Computes the stable counting-sort permutation of beads by cell: `perm[k]` is the old index
    /// of the bead that goes to place k. Fills `start` and `cell_of` for the sorted order.
    ///
    /// Parallel and still exact: the beads are cut into one contiguous chunk per thread; each
    /// chunk computes its beads' cells and its own histogram, one serial pass over the cells
    /// turns the histograms into per-chunk write offsets (cell by cell, chunks in order), and
    /// each chunk scatters its beads to its own slots. A stable sort has only one result, so
    /// `perm` does not depend on the number of chunks (tested against the serial sort).
    pub fn sort(&mut self, x: &[f64], y: &[f64], z: &[f64], perm: &mut Vec<u32>) {
        let n_beads = x.len();
        let n_cells = self.n_cells();
        // At most 8 chunks: the histograms take chunks × cells words (cells ≤ 2 N).
        let chunks = rayon::current_num_threads()
            .clamp(1, n_beads / 2048 + 1)
            .min(8);
        let mut cell = std::mem::take(&mut self.scratch_cell);
        cell.resize(n_beads, 0);
        let mut hist = std::mem::take(&mut self.scratch_hist);
        hist.resize(chunks * n_cells, 0);
        let bound = |p: usize| n_beads * p / chunks;
        {
            let (cells_out, hist_out) = (Shared::new(&mut cell), Shared::new(&mut hist));
            let me = &*self;
            team::for_each(chunks, |p| {
                let base = bound(p);
                // SAFETY: chunk p runs once and owns beads bound(p)..bound(p + 1) and
                // histogram p.
                let (out, h) = unsafe {
                    (
                        cells_out.slice(base..bound(p + 1)),
                        hist_out.slice(p * n_cells..(p + 1) * n_cells),
                    )
                };
                h.fill(0);
                for (o, c) in out.iter_mut().enumerate() {
                    let i = base + o;
                    let k = me.cell_of_position(x[i], y[i], z[i]);
                    *c = k as u32;
                    h[k] += 1;
                }
            });
        }
        self.start.clear();
        self.start.resize(n_cells + 1, 0);
        let mut running = 0u32;
        for c in 0..n_cells {
            self.start[c] = running;
            for p in 0..chunks {
                let h = &mut hist[p * n_cells + c];
                let count = *h;
                *h = running;
                running += count;
            }
        }
        self.start[n_cells] = running;
        perm.resize(n_beads, 0);
        self.cell_of.resize(n_beads, 0);
        let out_perm = Shared::new(perm);
        let out_cell = Shared::new(&mut self.cell_of);
        let cell_ref: &[u32] = &cell;
        let hist_next = Shared::new(&mut hist);
        team::for_each(chunks, |p| {
            // SAFETY: chunk p runs once and owns its histogram (now its write offsets).
            let next = unsafe { hist_next.slice(p * n_cells..(p + 1) * n_cells) };
            for i in bound(p)..bound(p + 1) {
                let c = cell_ref[i];
                let slot = &mut next[c as usize];
                // SAFETY: the slots of chunk p for cell c are [offset, offset + its count),
                // disjoint from every other chunk's and cell's, and all < n_beads.
                unsafe {
                    out_perm.set(*slot as usize, i as u32);
                    out_cell.set(*slot as usize, c);
                }
                *slot += 1;
            }
        });
        self.scratch_cell = cell;
        self.scratch_hist = hist;
    }

    /// The serial stable counting sort (reference for [`CellList::sort`]).
    pub fn sort_serial(&self, x: &[f64], y: &[f64], z: &[f64]) -> (Vec<u32>, Vec<u32>) {
        let n_cells = self.n_cells();
        let cell: Vec<usize> = (0..x.len())
            .map(|i| self.cell_of_position(x[i], y[i], z[i]))
            .collect();
        let mut start = vec![0u32; n_cells + 1];
        for &c in &cell {
            start[c + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut perm = vec![0; x.len()];
        for (i, &c) in cell.iter().enumerate() {
            perm[next[c] as usize] = i as u32;
            next[c] += 1;
        }
        (perm, start)
    }

    /// A cell coordinate along axis `a` one step outside [0, n_a) wrapped back, with the
    /// periodic shift (σ) of the image it stands for.
    #[inline(always)]
    fn wrap(&self, a: usize, v: isize) -> (usize, f64) {
        let n = self.n[a] as isize;
        if v < 0 {
            ((v + n) as usize, -self.length[a])
        } else if v >= n {
            ((v - n) as usize, self.length[a])
        } else {
            (v as usize, 0.0)
        }
    }

    /// The cells cz−1..=cz+1 of a column as contiguous segments (first cell, last cell, z
    /// shift): one segment inside, two at a z face.
    #[inline(always)]
    fn z_segments(&self, cz: isize) -> ([(usize, usize, f64); 2], usize) {
        let (nz, lz) = (self.n[2], self.length[2]);
        if cz == 0 {
            ([(nz - 1, nz - 1, -lz), (0, 1, 0.0)], 2)
        } else if cz == nz as isize - 1 {
            ([((cz - 1) as usize, cz as usize, 0.0), (0, 0, lz)], 2)
        } else {
            (
                [((cz - 1) as usize, (cz + 1) as usize, 0.0), (0, 0, 0.0)],
                1,
            )
        }
    }

    /// The neighbour ranges of cell `c` (itself included) and the shift to subtract from the
    /// bead's position so that each neighbour is the nearest periodic image.
    pub fn stencil(&self, c: usize) -> Stencil {
        let [cx, cy, cz] = self.coords(c);
        let (zseg, nz) = self.z_segments(cz);
        let mut s = Stencil::default();
        for dx in -1..=1 {
            let (nx, sx) = self.wrap(0, cx + dx);
            for dy in -1..=1 {
                let (ny, sy) = self.wrap(1, cy + dy);
                for &(z0, z1, sz) in &zseg[..nz] {
                    let lo = self.start[self.index(nx, ny, z0)];
                    let hi = self.start[self.index(nx, ny, z1) + 1];
                    s.ranges[s.len] = (lo, hi);
                    s.shifts[s.len] = [sx, sy, sz];
                    s.len += 1;
                }
            }
        }
        s
    }
}

/// The columns a half stencil reads from, for one (x, y) column of cells: the linear index of
/// cell z = 0 of the column itself and of its four forward neighbour columns, with the periodic
/// (x, y) shift of each. Computed once per column, so that the half stencil of a cell away from
/// the z faces is ten loads of `start` (about 8× fewer instructions than
/// [`CellList::half_stencil`]; the stencils were 5 % of a step's instructions).
#[derive(Clone, Copy, Debug)]
pub struct HalfColumns {
    own: usize,
    base: [usize; 4],
    shift: [[f64; 2]; 4],
}

impl CellList {
    /// The columns of the half stencil of column (cx, cy) (see [`HalfColumns`]).
    pub fn half_columns(&self, cx: usize, cy: usize) -> HalfColumns {
        let mut base = [0; 4];
        let mut shift = [[0.0; 2]; 4];
        for (k, (dx, dy)) in [(1, -1), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
            let (nx, sx) = self.wrap(0, cx as isize + dx);
            let (ny, sy) = self.wrap(1, cy as isize + dy);
            base[k] = self.index(nx, ny, 0);
            shift[k] = [sx, sy];
        }
        HalfColumns {
            own: self.index(cx, cy, 0),
            base,
            shift,
        }
    }

    /// Writes the half stencil of cell z = `cz` of a column into `s`; the same ranges and
    /// shifts as [`CellList::half_stencil`] (tested), by a short path away from the z faces.
    #[inline(always)]
    pub fn half_stencil_into(&self, col: &HalfColumns, cz: usize, s: &mut HalfStencil) {
        if cz == 0 || cz + 1 >= self.n[2] {
            *s = self.half_stencil(col.own + cz);
            return;
        }
        let c = col.own + cz;
        s.ranges[0] = (self.start[c], self.start[c + 2]);
        s.shifts[0] = [0.0; 3];
        for k in 0..4 {
            let b = col.base[k] + cz;
            s.ranges[k + 1] = (self.start[b - 1], self.start[b + 2]);
            s.shifts[k + 1] = [col.shift[k][0], col.shift[k][1], 0.0];
        }
        s.len = 5;
    }

    /// The half stencil of cell `c` (see [`HalfStencil`]).
    pub fn half_stencil(&self, c: usize) -> HalfStencil {
        let nz = self.n[2] as isize;
        let [cx, cy, cz] = self.coords(c);
        let mut s = HalfStencil::default();
        let mut push = |lo: u32, hi: u32, shift: [f64; 3]| {
            s.ranges[s.len] = (lo, hi);
            s.shifts[s.len] = shift;
            s.len += 1;
        };
        // Own column: this cell and the one above it.
        if cz < nz - 1 {
            push(self.start[c], self.start[c + 2], [0.0; 3]);
        } else {
            push(self.start[c], self.start[c + 1], [0.0; 3]);
            let top = self.index(cx as usize, cy as usize, 0);
            push(
                self.start[top],
                self.start[top + 1],
                [0.0, 0.0, self.length[2]],
            );
        }
        let (zseg, nz) = self.z_segments(cz);
        for (dx, dy) in [(1, -1), (1, 0), (1, 1), (0, 1)] {
            let (nx, sx) = self.wrap(0, cx + dx);
            let (ny, sy) = self.wrap(1, cy + dy);
            for &(z0, z1, sz) in &zseg[..nz] {
                let lo = self.start[self.index(nx, ny, z0)];
                let hi = self.start[self.index(nx, ny, z1) + 1];
                push(lo, hi, [sx, sy, sz]);
            }
        }
        s
    }
}

/// Applies a sort permutation to the six position and velocity arrays and the ids: place k
/// gets the old element `perm[k]`. One parallel pass into the scratch buffers (one fork-join
/// instead of seven; each costs thread wake-ups on small systems), then the buffers are swapped.
pub fn gather_all(
    v: [&mut Vec<f64>; 6],
    id: &mut Vec<u32>,
    perm: &[u32],
    scratch: &mut [Vec<f64>; 6],
    scratch_id: &mut Vec<u32>,
) {
    let n = id.len();
    for s in scratch.iter_mut() {
        s.resize(n, 0.0);
    }
    scratch_id.resize(n, 0);
    {
        let src: [&[f64]; 6] = [
            &v[0][..],
            &v[1][..],
            &v[2][..],
            &v[3][..],
            &v[4][..],
            &v[5][..],
        ];
        let src_id: &[u32] = id;
        let [s0, s1, s2, s3, s4, s5] = scratch;
        let outs = [s0, s1, s2, s3, s4, s5].map(|s| Shared::new(s));
        let out_id = Shared::new(scratch_id);
        team::for_each(n.div_ceil(4096), |k| {
            let r = team::chunk_range(k, 4096, n);
            let perm = &perm[r.clone()];
            // SAFETY: chunk k runs once and writes only its own range r of each buffer.
            let g = unsafe { out_id.slice(r.clone()) };
            for (o, &p) in perm.iter().enumerate() {
                g[o] = src_id[p as usize];
            }
            for (out, s) in outs.iter().zip(src.iter()) {
                let out = unsafe { out.slice(r.clone()) };
                for (o, &p) in perm.iter().enumerate() {
                    out[o] = s[p as usize];
                }
            }
        });
    }
    for (a, s) in v.into_iter().zip(scratch.iter_mut()) {
        std::mem::swap(a, s);
    }
    std::mem::swap(id, scratch_id);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parallel counting sort gives exactly the serial stable sort (permutation, cell
    /// ranges and cells) for 1 to 4 threads, with beads on cell faces and the box's edge.
    /// The per-column short path gives every cell the same half stencil as the general one.
    #[test]
    fn column_half_stencil_equals_the_general_one() {
        let grids = (3..9)
            .map(|n| [n; 3])
            .chain([[3, 3, 8], [4, 3, 12], [8, 5, 3], [3, 7, 4]]);
        for n in grids {
            let l = n.map(|n| n as f64 * 1.05);
            let total = n[0] * n[1] * n[2];
            let mut cells = CellList::new(l, 1.0, 10 * total);
            assert_eq!(cells.n, n);
            let m = 3 * total;
            // A deterministic scatter of beads over the box.
            let coord = |s: usize, a: usize| -> Vec<f64> {
                (0..m)
                    .map(|k| ((k * s) % 9973) as f64 / 9973.0 * l[a])
                    .collect()
            };
            let (x, y, z) = (coord(7, 0), coord(31, 1), coord(101, 2));
            let mut perm = Vec::new();
            cells.sort(&x, &y, &z, &mut perm);
            let mut fast = HalfStencil::default();
            for cx in 0..n[0] {
                for cy in 0..n[1] {
                    let col = cells.half_columns(cx, cy);
                    for cz in 0..n[2] {
                        let slow = cells.half_stencil(cells.index(cx, cy, cz));
                        cells.half_stencil_into(&col, cz, &mut fast);
                        assert_eq!(slow.len, fast.len, "n = {n:?} ({cx}, {cy}, {cz})");
                        assert_eq!(slow.ranges[..slow.len], fast.ranges[..fast.len]);
                        assert_eq!(slow.shifts[..slow.len], fast.shifts[..fast.len]);
                    }
                }
            }
        }
    }

    /// Every unordered pair of neighbouring cells (periodic) is in exactly one half stencil,
    /// with the shift of the nearest image, and each full stencil holds the 27 neighbours, in
    /// cubic and elongated grids.
    #[test]
    fn half_stencils_cover_each_neighbouring_pair_of_cells_once() {
        for n in [[3, 3, 3], [4, 4, 4], [3, 3, 9], [5, 3, 4], [4, 6, 3]] {
            let l = n.map(|n| n as f64 * 1.05);
            let total = n[0] * n[1] * n[2];
            let mut cells = CellList::new(l, 1.0, 10 * total);
            assert_eq!(cells.n, n);
            // One bead per cell, at its centre, so that a range names its cells.
            let mut pos: [Vec<f64>; 3] = Default::default();
            for cx in 0..n[0] {
                for cy in 0..n[1] {
                    for cz in 0..n[2] {
                        for (a, c) in [cx, cy, cz].into_iter().enumerate() {
                            pos[a].push((c as f64 + 0.5) * cells.side[a]);
                        }
                    }
                }
            }
            let mut perm = Vec::new();
            cells.sort(&pos[0], &pos[1], &pos[2], &mut perm);
            assert!(perm.iter().enumerate().all(|(k, &p)| k == p as usize));
            let mut seen = std::collections::BTreeMap::new();
            for c in 0..total {
                let s = cells.half_stencil(c);
                for r in 0..s.len {
                    let (lo, hi) = s.ranges[r];
                    for j in lo..hi {
                        let j = j as usize;
                        if j == c && r == 0 {
                            continue;
                        }
                        // The shifted image of j is a neighbour of c.
                        for a in 0..3 {
                            let d = pos[a][c] - (pos[a][j] + s.shifts[r][a]);
                            assert!(d.abs() < 1.5 * cells.side[a] + 1e-9, "{n:?} {c} {j}");
                        }
                        *seen.entry((c.min(j), c.max(j))).or_insert(0) += 1;
                    }
                }
            }
            for c in 0..total {
                let full = cells.stencil(c);
                let count: u32 = (0..full.len)
                    .map(|r| full.ranges[r].1 - full.ranges[r].0)
                    .sum();
                assert_eq!(count, 27, "{n:?} cell {c}");
            }
            assert_eq!(seen.len(), total * 13, "{n:?}");
            assert!(seen.values().all(|&v| v == 1), "{n:?}");
        }
    }

    #[test]
    fn parallel_sort_equals_the_serial_stable_sort() {
        let (length, n_beads) = ([7.5, 5.25, 12.0], 9001);
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pos: Vec<Vec<f64>> = (0..3)
            .map(|a| (0..n_beads).map(|_| next() * length[a]).collect())
            .collect();
        for (k, v) in [0.0, 1.5, 3.0, 5.25 - 1e-12, 12.0 - 1e-12]
            .into_iter()
            .enumerate()
        {
            pos[[0, 1, 2, 1, 2][k]][k] = v;
        }
        let reference = CellList::new(length, 1.0, n_beads);
        let (perm_ref, start_ref) = reference.sort_serial(&pos[0], &pos[1], &pos[2]);
        for threads in 1..=4 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut cells = CellList::new(length, 1.0, n_beads);
            let mut perm = Vec::new();
            pool.install(|| cells.sort(&pos[0], &pos[1], &pos[2], &mut perm));
            assert_eq!(perm, perm_ref, "{threads} threads");
            assert_eq!(cells.start, start_ref, "{threads} threads");
            for (k, &old) in perm.iter().enumerate() {
                let o = old as usize;
                let c = cells.cell_of_position(pos[0][o], pos[1][o], pos[2][o]);
                assert_eq!(cells.cell_of[k] as usize, c);
            }
        }
    }
}
