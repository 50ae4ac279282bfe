//! Conflict-free parallel order for pair loops that write to both beads of a pair.
//!
//! The cells are grouped into blocks of at least 2 × 2 × 2 cells, and the blocks into 8 colours
//! by the parity of their block coordinates (an even number of blocks per side, so the parity
//! is consistent across the periodic wrap). A half-stencil pair loop over the cells of one
//! block writes only to beads in cells at x offsets {0, +1} and y, z offsets {−1, 0, +1} of the
//! block, and two different blocks of one colour are separated by a whole block (≥ 2 cells) in
//! x, y or z, so their write sets are disjoint. Blocks of one colour can
//! therefore run in parallel, the colours run one after another, and every bead receives its
//! contributions in the same order for any number of threads: colour by colour, from the
//! single block of that colour that can touch it, in the block's serial cell order.
//!
//! A side with fewer than 4 cells is one block (its colours are then along the other side, or
//! the loop is serial).

use std::ops::Range;

/// One block of cells: ranges of the x, y and z cell coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub x: Range<usize>,
    pub y: Range<usize>,
    pub z: Range<usize>,
}

/// The blocks of each colour, in a fixed order. Made only by [`Colouring::new`], so the blocks
/// of one colour always have disjoint write sets for its grid (what the pair kernels' concurrent
/// writes rely on).
#[derive(Clone, Debug)]
pub struct Colouring {
    n: [usize; 3],
    colours: Vec<Vec<Block>>,
}

/// Splits `n` cells into an even number of blocks of at least 2 cells (or one block if n < 4).
pub fn partition(n: usize) -> Vec<Range<usize>> {
    if n < 4 {
        return std::iter::once(0..n).collect();
    }
    let mut count = n / 2;
    if count % 2 == 1 {
        count -= 1;
    }
    let (width, extra) = (n / count, n % count);
    let mut out = Vec::with_capacity(count);
    let mut lo = 0;
    for b in 0..count {
        let hi = lo + width + usize::from(b < extra);
        out.push(lo..hi);
        lo = hi;
    }
    out
}

impl Colouring {
    /// The colouring of an n_x × n_y × n_z grid of cells.
    pub fn new(n: [usize; 3]) -> Colouring {
        let parts = n.map(partition);
        let mut colours = vec![Vec::new(); 8];
        for (bx, xr) in parts[0].iter().enumerate() {
            for (by, yr) in parts[1].iter().enumerate() {
                for (bz, zr) in parts[2].iter().enumerate() {
                    colours[(bx % 2) * 4 + (by % 2) * 2 + bz % 2].push(Block {
                        x: xr.clone(),
                        y: yr.clone(),
                        z: zr.clone(),
                    });
                }
            }
        }
        colours.retain(|c| !c.is_empty());
        Colouring { n, colours }
    }

    /// Cells along x, y and z of the grid it colours.
    pub fn n(&self) -> [usize; 3] {
        self.n
    }

    /// Calls `f` on every block in colour-then-block order, serially.
    pub fn for_each_block(&self, mut f: impl FnMut(&Block)) {
        for colour in &self.colours {
            for b in colour {
                f(b);
            }
        }
    }

    /// Runs `work` on every block, the blocks of one colour in parallel (a
    /// [`crate::team::for_each_init`] loop) and the colours in sequence; returns the results in
    /// colour-then-block order (independent of threads). `init` makes per-task scratch space.
    pub fn run<S, T, I, W>(&self, init: I, work: W) -> Vec<T>
    where
        T: Send + Default + Clone,
        I: Fn() -> S + Sync + Send,
        W: Fn(&mut S, &Block) -> T + Sync + Send,
    {
        let mut out = Vec::new();
        for colour in &self.colours {
            let part: Vec<T> =
                crate::team::map_collect_init(colour.len(), &init, |s, k| work(s, &colour[k]));
            out.extend(part);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partition_has_even_count_and_width_at_least_two() {
        for n in 3..60 {
            let p = partition(n);
            assert_eq!(p.first().unwrap().start, 0);
            assert_eq!(p.last().unwrap().end, n);
            for w in p.windows(2) {
                assert_eq!(w[0].end, w[1].start);
            }
            if n >= 4 {
                assert_eq!(p.len() % 2, 0, "n = {n}");
                assert!(p.iter().all(|r| r.len() >= 2), "n = {n}");
            } else {
                assert_eq!(p.len(), 1);
            }
        }
    }

    /// The write footprint of a block (x offsets 0..=+1, y and z offsets −1..=+1, periodic)
    /// never overlaps that of another block of the same colour, and every cell is in exactly
    /// one block.
    #[test]
    fn blocks_of_one_colour_have_disjoint_write_sets() {
        let grids = (3..24)
            .map(|n| [n; 3])
            .chain([[3, 3, 40], [8, 8, 30], [5, 4, 11], [12, 3, 7]]);
        for n in grids {
            let c = Colouring::new(n);
            let [nx, ny, nz] = n;
            let cells = nx * ny * nz;
            let mut covered = vec![0; cells];
            for colour in &c.colours {
                let mut owner = vec![usize::MAX; cells];
                for (k, b) in colour.iter().enumerate() {
                    let mut mine = std::collections::BTreeSet::new();
                    for x in b.x.clone() {
                        for y in b.y.clone() {
                            for z in b.z.clone() {
                                covered[(x * ny + y) * nz + z] += 1;
                                for dx in 0..=1 {
                                    for dy in [ny - 1, 0, 1] {
                                        for dz in [nz - 1, 0, 1] {
                                            mine.insert(
                                                (((x + dx) % nx) * ny + (y + dy) % ny) * nz
                                                    + (z + dz) % nz,
                                            );
                                        }
                                    }
                                }
                            }
                        }
                    }
                    for cell in mine {
                        assert!(
                            owner[cell] == usize::MAX,
                            "n = {n:?}: cell {cell} written twice"
                        );
                        owner[cell] = k;
                    }
                }
            }
            assert!(covered.iter().all(|&c| c == 1), "n = {n:?}");
        }
    }
}
