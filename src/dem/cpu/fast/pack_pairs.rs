//! The CPU's compact copy of the neighbour lists: each workgroup's list entries packed end to end
//! with the slot of the particle that owns them, so the fused force pass walks one flat loop of
//! pairs per workgroup instead of one short loop per particle (dem-cpu only; dem-gpu reads the
//! strided lists directly, one invocation per particle).
//!
//! Why: at the paper's densities a particle lists about one partner, and the per-particle loop's
//! exit, taken after 0, 1 or 2 iterations, was mispredicted about once per particle. Measured on
//! one thread (N = 19 652, φ = 0.15, ε = 0.048, f64; `examples/dem_kernel_times.rs`): the
//! per-particle loop 10.7 ns per particle, its body skipped (empty lists) 2.6 ns, partners laid
//! out in memory order 10.9 ns (so not the memory), the flat pair loop 5.5 ns.

use rayon::prelude::*;

use crate::dem::params::{GridParams, WORKGROUP_SIZE};

// The owner of a pair is its slot within the workgroup, held in a byte.
const _: () = assert!(WORKGROUP_SIZE <= 256);

/// Pack the strided lists (`max_neighbours` entries per particle, `neighbour_count` of them used)
/// into per-workgroup regions: workgroup w's pairs are `pair_partner[w·W·cap ..][..pair_count[w]]`
/// (W = [`WORKGROUP_SIZE`], cap = `max_neighbours`), in slot order and, within a slot, list order,
/// so sums over a particle's partners run in the same order as over its own list. The owner of
/// each pair (slot − w·W) is in `pair_owner` at the same index. Counts above the capacity (an
/// overflow the rebuild is about to grow away) are clamped, as the force pass clamps them.
///
/// Bindings in order: grid, neighbour counts (read), neighbours (read), pair partners (write),
/// pair owners (write), pairs per workgroup (write).
pub fn pack_pairs(
    grid: &GridParams,
    neighbour_count: &[u32],
    neighbours: &[u32],
    pair_partner: &mut [u32],
    pair_owner: &mut [u8],
    pair_count: &mut [u32],
) {
    let n = grid.n as usize;
    let cap = grid.max_neighbours as usize;
    let region = WORKGROUP_SIZE * cap;
    neighbour_count[..n]
        .par_chunks(WORKGROUP_SIZE)
        .zip(neighbours[..n * cap].par_chunks(region))
        .zip(pair_partner[..n * cap].par_chunks_mut(region))
        .zip(pair_owner[..n * cap].par_chunks_mut(region))
        .zip(pair_count[..n.div_ceil(WORKGROUP_SIZE)].par_iter_mut())
        .for_each(|((((counts, lists), partners), owners), packed)| {
            let mut k = 0;
            for (local, &count) in counts.iter().enumerate() {
                let c = (count as usize).min(cap);
                // Element loops, not copy_from_slice/fill: the runs are ~1 long, and the calls
                // into memcpy/memset cost more than the copies.
                for (p, o) in (k..k + c).zip(local * cap..) {
                    partners[p] = lists[o];
                    owners[p] = local as u8;
                }
                k += c;
            }
            *packed = k as u32;
        });
}
