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
    /// Index offsets of the 27 neighbours of an interior cell, in [`NEIGHBOURS`] order.
    full: [i32; 27],
    /// Index offsets of the 9 cells that become neighbours after a crossing along axis `k` in
    /// direction −1 (`[k][0]`) or +1 (`[k][1]`), in [`FACES`] order.
    face: [[[i32; 9]; 2]; 3],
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
        let face_offsets = FACES.map(|f| f.map(|layer| layer.map(offset)));
        Self {
            per_side,
            side: box_length / per_side as f64,
            box_length,
            head: vec![NONE; (per_side as usize).pow(3)],
            full: NEIGHBOURS.map(offset),
            face: face_offsets,
        }
    }

    /// True if no neighbour of cell `c` lies across the box boundary: its neighbours are then at
    /// the fixed offsets of [`full_offsets`](Self::full_offsets), seen with no shift.
    #[inline]
    pub fn is_interior(&self, c: [u32; 3]) -> bool {
        let top = self.per_side - 2;
        c.iter().all(|&k| (1..=top).contains(&k))
    }

    /// Index offsets of an interior cell's 27 neighbours ([`NEIGHBOURS`] order).
    #[inline]
    pub fn full_offsets(&self) -> &[i32; 27] {
        &self.full
    }

    /// Index offsets of an interior cell's 9 neighbours of [`face`]`(axis, dir)`.
    #[inline]
    pub fn face_offsets(&self, axis: usize, dir: i8) -> &[i32; 9] {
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
