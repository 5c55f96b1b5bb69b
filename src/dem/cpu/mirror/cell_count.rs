//! Cell binning, pass 1 of the counting sort: each particle finds its cell and takes the next
//! slot in it (mirror of `shaders/cell_count.wgsl`).
//!
//! On the GPU the slot is the value `atomicAdd(&cell_counts[c], 1u)` returns, so the order of
//! particles within a cell is whatever order the invocations ran in. The CPU runs the invocations
//! in slot order on one thread (the pass is O(N) with a tiny body and runs only at a rebuild), so
//! its order within a cell is by current slot and the whole engine is deterministic. dem-gpu
//! makes its order the same with `cell_rank` (see [`super::cell_rank()`]); tests compare this
//! pass's slots up to order within a cell.

use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{Real, Vec4};

/// Cell coordinate of one position coordinate in [0, L): floor(x·cells/L), clamped to the grid
/// (x·cells/L can round up to `cells` for x a few ulps below L).
#[inline(always)]
pub fn cell_coordinate<R: Real>(x: R, inv_cell_side: R, cells_per_side: u32) -> u32 {
    let c = (x * inv_cell_side).max(R::ZERO).to_u32();
    c.min(cells_per_side - 1)
}

/// Linear cell index of a position: (cx·cells + cy)·cells + cz.
#[inline(always)]
pub fn cell_index<R: Real>(x: Vec4<R>, grid: &GridParams, sim: &SimParams<R>) -> u32 {
    let m = grid.cells_per_side;
    let cx = cell_coordinate(x[0], sim.inv_cell_side, m);
    let cy = cell_coordinate(x[1], sim.inv_cell_side, m);
    let cz = cell_coordinate(x[2], sim.inv_cell_side, m);
    (cx * m + cy) * m + cz
}

/// Zero the cell counts (the GPU clears them with a small kernel or `clear_buffer`).
pub fn clear_counts(grid: &GridParams, cell_counts: &mut [u32]) {
    cell_counts[..grid.n_cells as usize].fill(0);
}

/// For each particle (invocation `gid`): its cell, and its slot within the cell (an atomic
/// fetch-add on the cell's count).
///
/// Bindings in order: grid, sim, positions (read), cell of particle (write), slot in cell
/// (write), cell counts (atomic read-write, cleared before).
pub fn cell_count<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    cell_of: &mut [u32],
    cell_slot: &mut [u32],
    cell_counts: &mut [u32],
) {
    for gid in 0..grid.n as usize {
        let c = cell_index(positions[gid], grid, sim);
        cell_of[gid] = c;
        // atomicAdd(&cell_counts[c], 1u) returns the old value.
        cell_slot[gid] = cell_counts[c as usize];
        cell_counts[c as usize] += 1;
    }
}
