//! Cell binning, pass 3 of the counting sort: each particle writes its index into its cell's
//! range of the sorted index (mirror of `shaders/cell_scatter.wgsl`).

use crate::dem::params::GridParams;

/// For each particle `gid`: `sorted_index[cell_start[cell_of[gid]] + cell_slot[gid]] = gid`.
/// Destinations are distinct (a slot per particle), so invocations never race; the CPU runs them
/// on one thread because the pass is O(N) with a one-line body and runs only at a rebuild.
///
/// Bindings in order: grid, cell of particle (read), slot in cell (read), cell starts (read),
/// sorted index (write).
pub fn cell_scatter(
    grid: &GridParams,
    cell_of: &[u32],
    cell_slot: &[u32],
    cell_start: &[u32],
    sorted_index: &mut [u32],
) {
    for gid in 0..grid.n as usize {
        let dest = cell_start[cell_of[gid] as usize] + cell_slot[gid];
        sorted_index[dest as usize] = gid as u32;
    }
}
