//! Cell binning, the deterministic slot: each particle's slot in its cell becomes its rank of
//! index there, the number of particles of the same cell with a lower index (mirror of
//! `shaders/cell_rank.wgsl`, which dem-gpu runs between two `cell_scatter`s so that its order
//! within a cell does not depend on the order in which `cell_count`'s atomics landed).
//!
//! dem-cpu's own `cell_count` runs its invocations in index order on one thread, so its slots
//! are already these ranks and the engine does not run this pass; tests compare the GPU's pass
//! with this one, and this one with dem-cpu's slots.

use crate::dem::params::GridParams;

/// For each particle (invocation `gid`): the number of particles in its cell's run of
/// `sorted_index` whose index is below `gid`.
///
/// Bindings in order: grid, cell of particle (read), cell starts (read), sorted index (read:
/// each cell's run holds its particles in any order), slot in cell (write).
pub fn cell_rank(
    grid: &GridParams,
    cell_of: &[u32],
    cell_start: &[u32],
    sorted_index: &[u32],
    cell_slot: &mut [u32],
) {
    super::per_slot(grid, cell_slot, |gid, slot| {
        let c = cell_of[gid] as usize;
        let run = &sorted_index[cell_start[c] as usize..cell_start[c + 1] as usize];
        *slot = run.iter().filter(|&&j| (j as usize) < gid).count() as u32;
    });
}
