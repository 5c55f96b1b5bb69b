//! The cell grid of the event-driven engine: M³ cubic cells of side L/M ≥ d, linked lists of the
//! particles in each cell, the periodic images of neighbour cells, and the wall-crossing time.
//!
//! With cells at least one diameter wide, two spheres can touch only if they sit in neighbouring
//! cells (the 27 around and including a particle's own). With M ≥ 3 the 27 neighbours of a cell
//! are distinct cells, and each is reached through exactly one periodic image, the shift returned
//! by [`CellGrid::neighbour`]. Using that shift instead of the minimum image keeps M = 3 correct
//! (there two spheres in "adjacent" cells can be more than L/2 apart along an axis).
//!
//! Fast path: a cell with no face on the box boundary ([`CellGrid::is_interior`], 88% of the
//! cells at M = 48) reaches its neighbours at fixed index offsets with no shift
//! ([`CellGrid::full_offsets`], [`CellGrid::face_offsets`]), in the same order as the
//! [`NEIGHBOURS`] / face loops through [`CellGrid::neighbour`], which stays the control (tested
//! cell by cell). Boundary cells combine per-axis (coordinate, shift) pairs
//! ([`CellGrid::boundary_axes`], [`CellGrid::boundary_neighbour`]), tested against `neighbour`
//! too. Particles keep their cell as packed coordinates ([`CellCoords`]).
//!
//! Which cells hold a particle is also kept as a bitmap ([`CellGrid::occupancy`]: a row of bits
//! per (x, y), the z cells in order, padded with a copy of each end cell so that the three cells
//! z − 1, z, z + 1 of a row are three adjacent bits whatever z). A scan asks it for the occupied
//! cells of a neighbourhood ([`CellGrid::full_mask`], [`CellGrid::face_mask`]: 3 or 9 row reads
//! of a bitmap that stays in L1, where reading the 27 or 9 heads of the cells touched a cache
//! line per row of the 4 B heads and cost a load, a store and a compare per cell) and reads the
//! heads of those cells only. [`CellGrid::mask_by_heads`], the same mask from the heads one
//! cell at a time through [`CellGrid::neighbour`], is its control (tested cell by cell).
//!
//! How many cells: [`crate::edmd::sim::cells_per_side`], on the one rule of [`crate::cells`]
//! (cells at least d wide, at most 16 per particle, at least 3 per side). The cap leaves every
//! box at φ ≥ 0.033 on cells of side d; below, it trades crossings for fuller cells: a dilute gas
//! crosses 3λ/s walls per collision (λ the mean free path, s the cell side), so wider cells cut
//! the events per collision, and at φ = 10⁻³ the capped grid does 6.6 times the collisions per
//! CPU second of the uncapped one (BENCHMARKS.md, "edmd: the cell cap", where k = 8 was better
//! still below φ = 0.03 but would change the grids at 0.05). M = 3 (N ≤ 3 at k = 16 in a large
//! box) is the fewest: the interior cell (1, 1, 1) then takes the fast path and every other cell
//! the shifts; tests/all/edmd.rs runs N = 2..30 at φ = 10⁻⁶ on 3 to 12 cells per side against
//! the all-pairs reference.

use glam::DVec3;

use super::dynamics::wall_time;
use super::event::NONE;

/// The cell grid and its linked lists.
#[derive(Debug, Clone)]
pub struct CellGrid {
    /// Cells per side, M ≥ 3.
    pub per_side: u32,
    /// Cell side L/M.
    pub side: f64,
    /// Box side L.
    pub box_length: f64,
    /// First particle of each cell, or [`NONE`]. The lists are singly linked, their next links
    /// living with the particles: a particle leaving a cell is found by walking its list from
    /// the head (about one particle at φ = 0.05, two at 0.45), which costs less than the 4 B
    /// per particle of back links (issue 25's memory) costs the large runs.
    pub head: Vec<u32>,
    /// One bit per cell, set while its list is not empty: row (x, y) is `row_words` words from
    /// word (x·M + y)·`row_words`, bit z + 1 for cell z, bit 0 a copy of cell M − 1's and bit
    /// M + 1 of cell 0's, so that cells z − 1, z, z + 1 (wrapped) are bits z, z + 1, z + 2. One
    /// spare word at the end (a read of two words at a row's last word stays in the vector).
    /// Kept by [`CellGrid::mark`] where the engine moves a particle between cells and rebuilt
    /// from the heads by [`CellGrid::fill_occupancy`]; empty where the engine does not scan by
    /// cells (neighbour lists) or has given its heads back.
    pub occupancy: Vec<u64>,
    /// Words per row of `occupancy`: ⌈(M + 2)/64⌉.
    row_words: usize,
    /// Index offsets of the 27 neighbours of an interior cell, in [`NEIGHBOURS`] order (5 spare
    /// zeros: an index below 32 needs no bounds check).
    full: [i32; 32],
    /// Index offsets of the 9 cells that become neighbours after a crossing along axis `k` in
    /// direction −1 (`[k][0]`) or +1 (`[k][1]`), in [`FACES`] order (7 spare zeros, as `full`).
    face: [[[i32; 16]; 2]; 3],
}

/// The 27 offsets of a cell's neighbourhood (itself included), x slowest.
pub const NEIGHBOURS: [[i32; 3]; 27] = {
    let mut out = [[0; 3]; 27];
    let mut k = 0;
    while k < 27 {
        out[k] = [
            (k / 9) as i32 - 1,
            ((k / 3) % 3) as i32 - 1,
            (k % 3) as i32 - 1,
        ];
        k += 1;
    }
    out
};

/// The 9 offsets of the face layer a crossing along axis `k` in direction −1 (`FACES[k][0]`) or
/// +1 (`FACES[k][1]`) brings into the neighbourhood: d[k] = ±1, the two other axes (k+1, k+2
/// mod 3) from −1 to 1, the first slowest.
pub const FACES: [[[[i32; 3]; 9]; 2]; 3] = {
    let mut out = [[[[0; 3]; 9]; 2]; 3];
    let mut axis = 0;
    while axis < 3 {
        let mut s = 0;
        while s < 2 {
            let mut k = 0;
            while k < 9 {
                out[axis][s][k][axis] = 2 * s as i32 - 1;
                out[axis][s][k][(axis + 1) % 3] = (k / 3) as i32 - 1;
                out[axis][s][k][(axis + 2) % 3] = (k % 3) as i32 - 1;
                k += 1;
            }
            s += 1;
        }
        axis += 1;
    }
    out
};

/// The face layer of a crossing along `axis` in direction `dir` (±1): see [`FACES`].
#[inline]
pub fn face(axis: usize, dir: i8) -> &'static [[i32; 3]; 9] {
    &FACES[axis][usize::from(dir > 0)]
}

/// `offsets` followed by zeros up to `N` (the grid's offset tables: an index masked below `N`
/// then needs no bounds check).
fn padded<const N: usize>(offsets: &[i32]) -> [i32; N] {
    let mut out = [0; N];
    out[..offsets.len()].copy_from_slice(offsets);
    out
}

/// The cell coordinates of a cell index (three integer divisions: the engine keeps each
/// particle's cell as [`CellCoords`] instead, and uses this at set-up and in tests).
#[inline]
pub fn coords(cell: u32, m: u32) -> [u32; 3] {
    [cell / (m * m), (cell / m) % m, cell % m]
}

/// A cell's coordinates packed 10 bits each into a u32 (M ≤ 2^10 per side): what the engine
/// stores per particle, so that the coordinates every event needs are two shifts and masks,
/// and the cell index two multiplications ([`CellGrid::index`]), where [`coords`] of a stored
/// index costs three integer divisions (tens of cycles per event, which instruction counts do
/// not show).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellCoords(u32);

impl CellCoords {
    /// Pack coordinates, each below 2^10.
    #[inline]
    pub fn pack(c: [u32; 3]) -> Self {
        debug_assert!(c.iter().all(|&k| k < 1 << 10), "{c:?}");
        Self((c[0] << 20) | (c[1] << 10) | c[2])
    }

    /// The coordinates.
    #[inline]
    pub fn unpack(self) -> [u32; 3] {
        [self.0 >> 20, (self.0 >> 10) & 1023, self.0 & 1023]
    }
}

impl CellGrid {
    /// A grid of `per_side`³ empty cells in a box of side `box_length`.
    pub fn new(box_length: f64, per_side: u32) -> Self {
        let m = per_side as i32;
        let offset = |d: [i32; 3]| (d[0] * m + d[1]) * m + d[2];
        let face_offsets = FACES.map(|f| f.map(|layer| padded::<16>(&layer.map(offset))));
        Self {
            per_side,
            side: box_length / per_side as f64,
            box_length,
            head: vec![NONE; (per_side as usize).pow(3)],
            occupancy: Vec::new(),
            row_words: Self::row_words(per_side),
            full: padded::<32>(&NEIGHBOURS.map(offset)),
            face: face_offsets,
        }
    }

    /// Words per occupancy row of a grid of `per_side` cells per side.
    fn row_words(per_side: u32) -> usize {
        (per_side as usize + 2).div_ceil(64)
    }

    /// Bytes of a grid of `per_side` cells per side: a 4 B head per cell and the occupancy
    /// bitmap ([`CellGrid::occupancy`]). What the admission counts as edmd's cell grid.
    pub fn bytes_for(per_side: u32) -> usize {
        let m = per_side as usize;
        m.pow(3) * std::mem::size_of::<u32>()
            + (m * m * Self::row_words(per_side) + 1) * std::mem::size_of::<u64>()
    }

    /// The occupancy bitmap from the heads (every cell whose head is not [`NONE`]).
    pub fn fill_occupancy(&mut self) {
        let m = self.per_side as usize;
        self.occupancy.clear();
        self.occupancy.resize(m * m * self.row_words + 1, 0);
        let mut cell = 0;
        for x in 0..self.per_side {
            for y in 0..self.per_side {
                for z in 0..self.per_side {
                    if self.head[cell] != NONE {
                        self.mark([x, y, z], true);
                    }
                    cell += 1;
                }
            }
        }
    }

    /// Call `f` with every occupied cell's index, in increasing order (the order of a walk of
    /// every head that skips the empty ones: 10 cells per particle at φ = 0.05, one in ten
    /// occupied), from the bitmap's rows without their end copies.
    pub fn for_each_occupied(&self, mut f: impl FnMut(u32)) {
        let m = self.per_side as usize;
        for row in 0..m * m {
            let words = &self.occupancy[row * self.row_words..(row + 1) * self.row_words];
            for (k, &word) in words.iter().enumerate() {
                // Padded positions 64k.. in this word; the cells are positions 1..=M.
                let first = 64 * k;
                let mut bits = if k == 0 { word & !1 } else { word };
                let keep = m + 1 - first;
                if keep < 64 {
                    bits &= (1u64 << keep) - 1;
                }
                while bits != 0 {
                    let pos = first + bits.trailing_zeros() as usize;
                    f((row * m + pos - 1) as u32);
                    bits &= bits - 1;
                }
            }
        }
    }

    /// Set (`occupied`) or clear cell `c`'s occupancy bit, and its copy where `c` is at either
    /// end of its row (a branch taken at 2 crossings in M along z, which the predictor keeps).
    #[inline(always)]
    pub fn mark(&mut self, c: [u32; 3], occupied: bool) {
        let m = self.per_side;
        let row = (c[0] * m + c[1]) as usize * self.row_words;
        let z = c[2];
        let on = u64::from(occupied).wrapping_neg();
        let mut set = |pos: u32| {
            let word = &mut self.occupancy[row + (pos >> 6) as usize];
            let bit = 1u64 << (pos & 63);
            *word = (*word & !bit) | (bit & on);
        };
        set(z + 1);
        if z == 0 || z == m - 1 {
            set(if z == 0 { m + 1 } else { 0 });
        }
    }

    /// The occupancy bits of cells z − 1, z, z + 1 (wrapped) of row (x, y) = `row`, as bits 0–2.
    #[inline(always)]
    fn row_bits(&self, row: u32, z: u32) -> u32 {
        let word = row as usize * self.row_words + (z >> 6) as usize;
        let sh = z & 63;
        let lo = self.occupancy[word] >> sh;
        let bits = if self.row_words == 1 {
            lo
        } else {
            // The bits above word's end from the next word (shifted in two steps: no shift by 64).
            lo | (self.occupancy[word + 1] << 1) << (63 - sh)
        };
        (bits & 7) as u32
    }

    /// The occupancy bit of padded position `pos` (cell `pos` − 1, wrapped) of row `row`.
    #[inline(always)]
    fn row_bit(&self, row: u32, pos: u32) -> u32 {
        let word = row as usize * self.row_words + (pos >> 6) as usize;
        ((self.occupancy[word] >> (pos & 63)) & 1) as u32
    }

    /// Coordinate `k` − 1, `k`, `k` + 1 along an axis of `m` cells, wrapped (without branches,
    /// as [`boundary_axes`](Self::boundary_axes)).
    #[inline(always)]
    fn around(k: u32, m: u32) -> [u32; 3] {
        let a = k + 1;
        [
            k.wrapping_sub(1).min(m - 1),
            k,
            a & u32::from(a != m).wrapping_neg(),
        ]
    }

    /// The occupied cells among the 27 neighbours of cell `c`: bit k set where cell
    /// [`NEIGHBOURS`]`[k]` from `c` holds a particle (9 row reads of the bitmap).
    #[inline(always)]
    pub fn full_mask(&self, c: [u32; 3]) -> u32 {
        let m = self.per_side;
        let (xs, ys) = (Self::around(c[0], m), Self::around(c[1], m));
        let mut mask = 0;
        for (a, &x) in xs.iter().enumerate() {
            for (b, &y) in ys.iter().enumerate() {
                mask |= self.row_bits(x * m + y, c[2]) << (9 * a + 3 * b);
            }
        }
        mask
    }

    /// The occupied cells of the face layer [`face`]`(axis, dir)` of cell `c`: bit k set where
    /// cell `face(axis, dir)[k]` from `c` holds a particle. Along x the 9 cells are 3 rows of 3
    /// adjacent bits in [`FACES`] order; along y the same 3 × 3 bits transposed (FACES takes z
    /// slowest there); along z one bit from each of 9 rows.
    #[inline(always)]
    pub fn face_mask(&self, c: [u32; 3], axis: usize, dir: i8) -> u32 {
        let m = self.per_side;
        let up = usize::from(dir > 0);
        let (xs, ys) = (Self::around(c[0], m), Self::around(c[1], m));
        if axis == 2 {
            // Padded position of cell z ± 1: z + 1 ± 1, the row's end copies covering the wrap.
            let pos = c[2] + 2 * up as u32;
            let mut mask = 0;
            for (a, &x) in xs.iter().enumerate() {
                for (b, &y) in ys.iter().enumerate() {
                    mask |= self.row_bit(x * m + y, pos) << (3 * a + b);
                }
            }
            return mask;
        }
        // Along x rows (x ± 1, y + k − 1), along y rows (x + k − 1, y ± 1).
        let along_x = axis == 0;
        // Row k's cells (k, dz) for dz = 0, 1, 2 as its bits 0–2; along y FACES wants them at
        // bit 3·dz + k, along x at 3·k + dz.
        let spread = |r: u32| (r & 1) | (r & 2) << 2 | (r & 4) << 4;
        let mut mask = 0;
        for k in 0..3 {
            let x = if along_x { xs[2 * up] } else { xs[k] };
            let y = if along_x { ys[k] } else { ys[2 * up] };
            let bits = self.row_bits(x * m + y, c[2]);
            mask |= if along_x {
                bits << (3 * k)
            } else {
                spread(bits) << k
            };
        }
        mask
    }

    /// [`full_mask`](Self::full_mask) / [`face_mask`](Self::face_mask) the plain way, the
    /// control they are tested against: bit k set where the head of cell `ds[k]` from `c`
    /// ([`neighbour`](Self::neighbour)) is not [`NONE`].
    pub fn mask_by_heads(&self, c: [u32; 3], ds: &[[i32; 3]]) -> u32 {
        ds.iter().enumerate().fold(0, |mask, (k, &d)| {
            mask | u32::from(self.head[self.neighbour(c, d).0 as usize] != NONE) << k
        })
    }

    /// True if no neighbour of cell `c` lies across the box boundary: its neighbours are then at
    /// the fixed offsets of [`full_offsets`](Self::full_offsets), seen with no shift.
    #[inline]
    pub fn is_interior(&self, c: [u32; 3]) -> bool {
        let top = self.per_side - 2;
        c.iter().all(|&k| (1..=top).contains(&k))
    }

    /// Index offsets of an interior cell's 27 neighbours ([`NEIGHBOURS`] order), padded with
    /// zeros to 32 (a bit index of a 27-bit mask then needs no bounds check).
    #[inline]
    pub fn full_offsets(&self) -> &[i32; 32] {
        &self.full
    }

    /// Index offsets of an interior cell's 9 neighbours of [`face`]`(axis, dir)`, padded with
    /// zeros to 16.
    #[inline]
    pub fn face_offsets(&self, axis: usize, dir: i8) -> &[i32; 16] {
        &self.face[axis][usize::from(dir > 0)]
    }

    /// Index of a cell from its coordinates.
    #[inline]
    pub fn index(&self, c: [u32; 3]) -> u32 {
        (c[0] * self.per_side + c[1]) * self.per_side + c[2]
    }

    /// The cell holding a position in [0, L)³ (clamped, so a round-off at L stays in the grid).
    #[inline]
    pub fn cell_of(&self, x: DVec3) -> u32 {
        let m = self.per_side;
        let c = |v: f64| ((v / self.side).floor().max(0.0) as u32).min(m - 1);
        self.index([c(x.x), c(x.y), c(x.z)])
    }

    /// The neighbour of cell coordinates `c` at offset `d` (each component −1, 0, 1): its index
    /// and the shift to add to the positions of its particles to get the image next to `c`.
    #[inline]
    pub fn neighbour(&self, c: [u32; 3], d: [i32; 3]) -> (u32, DVec3) {
        let m = self.per_side as i32;
        let mut shift = [0.0; 3];
        let mut n = [0u32; 3];
        for k in 0..3 {
            let mut v = c[k] as i32 + d[k];
            if v < 0 {
                v += m;
                shift[k] = -self.box_length;
            } else if v >= m {
                v -= m;
                shift[k] = self.box_length;
            }
            n[k] = v as u32;
        }
        (self.index(n), DVec3::from_array(shift))
    }

    /// For each axis of cell `c` and each offset −1, 0, 1 along it: the neighbour's coordinate
    /// and the periodic shift of its particles, as [`neighbour`](Self::neighbour) finds them
    /// axis by axis. A boundary cell's scan computes these 9 once and combines them for its 27
    /// (or 9) neighbours in [`boundary_neighbour`](Self::boundary_neighbour), instead of 27
    /// calls of `neighbour` with their 81 unpredictable wrap tests (tested equal cell by cell).
    #[inline]
    pub fn boundary_axes(&self, c: [u32; 3]) -> [[(u32, f64); 4]; 3] {
        let m = self.per_side;
        // Without branches (a boundary cell is on the boundary along one axis, not the others):
        // the wrapped coordinate by min / mask, the shift L or +0.0 by masking L's bits.
        let l = self.box_length;
        let masked =
            |x: f64, keep: bool| f64::from_bits(x.to_bits() & u64::from(keep).wrapping_neg());
        c.map(|k| {
            let below = (k.wrapping_sub(1).min(m - 1), masked(-l, k == 0));
            let a = k + 1;
            let above = (a & u32::from(a != m).wrapping_neg(), masked(l, a == m));
            // A fourth, unused entry, so that an index masked to 2 bits needs no bounds check.
            [below, (k, 0.0), above, (k, 0.0)]
        })
    }

    /// The neighbour at offset `d` (each component −1, 0, 1) from the axes of
    /// [`boundary_axes`](Self::boundary_axes) (`m` cells per side): its index and shift, the
    /// values [`neighbour`](Self::neighbour) returns.
    #[inline(always)]
    pub fn boundary_neighbour(axes: &[[(u32, f64); 4]; 3], m: u32, d: [i32; 3]) -> (u32, DVec3) {
        let pick = |k: usize| axes[k][(d[k] + 1) as usize & 3];
        let (a, b, c) = (pick(0), pick(1), pick(2));
        ((a.0 * m + b.0) * m + c.0, DVec3::new(a.1, b.1, c.1))
    }

    /// Time until a particle at `x` moving at `v` leaves cell `c`, with the axis and direction
    /// (+1 or −1) of the wall it crosses.
    ///
    /// Written as selects, not branches: the sign of each velocity component is a coin toss, and
    /// this runs at every event. [`wall_time`] is the same rule with branches, and the control
    /// it is tested against bit for bit.
    #[inline]
    pub fn crossing(&self, c: [u32; 3], x: DVec3, v: DVec3) -> (f64, u8, i8) {
        let mut best = (f64::INFINITY, 0u8, 1i8);
        for k in 0..3 {
            let lower = c[k] as f64 * self.side;
            let upper = lower + self.side;
            let up = v[k] > 0.0;
            let wall = if up { upper } else { lower };
            let t = ((wall - x[k]) / v[k]).max(0.0);
            let t = if v[k] == 0.0 { f64::INFINITY } else { t };
            let dir = if up { 1 } else { -1 };
            if t < best.0 {
                best = (t, k as u8, dir);
            }
        }
        best
    }

    /// [`crossing`](Self::crossing) through [`wall_time`], the plain statement of the rule.
    pub fn crossing_by_walls(&self, c: [u32; 3], x: DVec3, v: DVec3) -> (f64, u8, i8) {
        let mut best = (f64::INFINITY, 0u8, 1i8);
        for k in 0..3 {
            let lower = c[k] as f64 * self.side;
            let upper = lower + self.side;
            let t = wall_time(x[k], v[k], lower, upper);
            if t < best.0 {
                best = (t, k as u8, if v[k] > 0.0 { 1 } else { -1 });
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interior_offsets_reach_the_cells_neighbour_reaches_with_no_shift() {
        for m in [3u32, 4, 7] {
            let g = CellGrid::new(m as f64 * 1.5, m);
            let mut interior = 0;
            for cell in 0..m * m * m {
                let c = coords(cell, m);
                if !g.is_interior(c) {
                    continue;
                }
                interior += 1;
                let check = |d: [i32; 3], off: i32| {
                    let (nc, shift) = g.neighbour(c, d);
                    assert_eq!((cell as i32 + off) as u32, nc, "m {m} cell {c:?} d {d:?}");
                    assert_eq!(shift, DVec3::ZERO);
                };
                for (d, &off) in NEIGHBOURS.iter().zip(g.full_offsets()) {
                    check(*d, off);
                }
                for axis in 0..3 {
                    for dir in [-1i8, 1] {
                        for (d, &off) in face(axis, dir).iter().zip(g.face_offsets(axis, dir)) {
                            check(*d, off);
                        }
                    }
                }
            }
            assert_eq!(interior, (m - 2).pow(3));
        }
    }

    #[test]
    fn boundary_axes_give_every_cell_the_neighbours_and_shifts_neighbour_gives() {
        for m in [3u32, 4, 7] {
            let g = CellGrid::new(m as f64 * 1.5, m);
            for cell in 0..m * m * m {
                let c = coords(cell, m);
                let axes = g.boundary_axes(c);
                for d in NEIGHBOURS {
                    let (a, b) = (g.neighbour(c, d), CellGrid::boundary_neighbour(&axes, m, d));
                    assert_eq!(a.0, b.0, "m {m} cell {c:?} d {d:?}");
                    assert_eq!(
                        a.1.to_array().map(f64::to_bits),
                        b.1.to_array().map(f64::to_bits)
                    );
                }
            }
        }
    }

    /// Cells of `m` per side to test a mask at: every cell up to M = 8; beyond, every cell whose
    /// coordinates are at a row's ends, a word's ends (61–65) or the middle.
    fn test_cells(m: u32) -> Vec<[u32; 3]> {
        let ks: Vec<u32> = if m <= 8 {
            (0..m).collect()
        } else {
            let mut ks = vec![0, 1, 2, m / 2, m - 2, m - 1];
            ks.extend((61..66).filter(|&k| k < m));
            ks.sort_unstable();
            ks.dedup();
            ks
        };
        let mut out = Vec::new();
        for &x in &ks {
            for &y in &ks {
                for &z in &ks {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    #[test]
    fn the_occupancy_masks_and_cells_are_the_heads_cell_by_cell() {
        // Rows of one word (M ≤ 62), of exactly one word and a bit (63, 64: the end copies
        // straddle words) and of several (65, 130); a third of the cells occupied at random.
        let mut r = crate::edmd::uniform(777u64);
        for m in [3u32, 4, 7, 62, 63, 64, 65, 130] {
            let mut g = CellGrid::new(m as f64, m);
            for h in g.head.iter_mut() {
                if r() < 0.3 {
                    *h = 5;
                }
            }
            g.fill_occupancy();
            let mut listed = Vec::new();
            g.for_each_occupied(|cell| listed.push(cell));
            let occupied: Vec<u32> = (0..m.pow(3))
                .filter(|&c| g.head[c as usize] != NONE)
                .collect();
            assert_eq!(listed, occupied, "M {m}: the occupied cells in order");
            for c in test_cells(m) {
                assert_eq!(
                    g.full_mask(c),
                    g.mask_by_heads(c, &NEIGHBOURS),
                    "M {m} {c:?}"
                );
                for axis in 0..3 {
                    for dir in [-1i8, 1] {
                        let (got, want) = (
                            g.face_mask(c, axis, dir),
                            g.mask_by_heads(c, face(axis, dir)),
                        );
                        assert_eq!(got, want, "M {m} {c:?} axis {axis} dir {dir}");
                    }
                }
            }
        }
    }

    #[test]
    fn marking_cells_keeps_the_bitmap_a_fresh_fill_gives() {
        // Random cells emptied and filled one at a time through `mark` (as a crossing does),
        // the row ends (and their copies) often among them: the bitmap equals one filled from
        // the heads after every change.
        let mut r = crate::edmd::uniform(4242u64);
        for m in [3u32, 5, 63, 64, 66] {
            let mut g = CellGrid::new(m as f64, m);
            g.fill_occupancy();
            for _ in 0..3000 {
                let pick = |r: &mut dyn FnMut() -> f64| {
                    let k = (r() * m as f64) as u32;
                    if r() < 0.3 {
                        [0, m - 1][usize::from(r() < 0.5)]
                    } else {
                        k
                    }
                };
                let c = [pick(&mut r), pick(&mut r), pick(&mut r)];
                let occupied = r() < 0.5;
                let cell = g.index(c) as usize;
                g.head[cell] = if occupied { 1 } else { NONE };
                g.mark(c, occupied);
                let mut fresh = g.clone();
                fresh.fill_occupancy();
                assert_eq!(g.occupancy, fresh.occupancy, "M {m} after {c:?} {occupied}");
            }
        }
    }

    #[test]
    fn packed_coordinates_round_trip_and_index_like_the_divisions() {
        for m in [3u32, 27, 1024] {
            let g = CellGrid::new(m as f64, m);
            for cell in [
                0,
                1,
                m - 1,
                m,
                m * m - 1,
                m * m,
                m * m * m / 2,
                m * m * m - 1,
            ] {
                let c = coords(cell, m);
                assert_eq!(CellCoords::pack(c).unpack(), c);
                assert_eq!(g.index(CellCoords::pack(c).unpack()), cell);
            }
        }
    }

    #[test]
    fn neighbours_across_the_boundary_carry_the_periodic_shift() {
        let g = CellGrid::new(3.0, 3);
        let (idx, shift) = g.neighbour([0, 2, 1], [-1, 1, 0]);
        assert_eq!(coords(idx, 3), [2, 0, 1]);
        assert_eq!(shift, DVec3::new(-3.0, 3.0, 0.0));
    }

    #[test]
    fn the_branch_free_crossing_equals_the_wall_by_wall_rule_bit_for_bit() {
        let g = CellGrid::new(10.0, 5);
        // Random points in and a round-off outside cell (1, 2, 3), velocities with zero and
        // signed-zero components among them.
        let mut r = crate::edmd::uniform(12345u64);
        let comps = [0.0, -0.0, 1e-300, -2.5];
        for k in 0..20_000 {
            let x = DVec3::new(1.9 + 2.2 * r(), 3.9 + 2.2 * r(), 5.9 + 2.2 * r());
            let mut v = DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * 4.0;
            if k % 7 == 0 {
                v[k % 3] = comps[k % 4];
            }
            let (a, b) = (
                g.crossing([1, 2, 3], x, v),
                g.crossing_by_walls([1, 2, 3], x, v),
            );
            assert_eq!(
                (a.0.to_bits(), a.1, a.2),
                (b.0.to_bits(), b.1, b.2),
                "x {x} v {v}"
            );
        }
    }

    #[test]
    fn the_crossing_is_on_the_wall_the_velocity_points_to() {
        let g = CellGrid::new(10.0, 5);
        let (t, axis, dir) = g.crossing(
            [1, 1, 1],
            DVec3::new(2.5, 3.9, 3.0),
            DVec3::new(1.0, 1.0, 0.0),
        );
        assert_eq!((axis, dir), (1, 1));
        assert!((t - 0.1).abs() < 1e-12);
    }
}
