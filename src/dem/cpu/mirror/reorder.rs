//! Spatial sort at each neighbour-list build: every per-particle buffer is gathered into cell
//! order, so that particles close in space are close in memory (mirror of
//! `shaders/reorder.wgsl`, one invocation per sorted slot).
//!
//! Without it, the list build and the force pass read positions and cell starts at random
//! addresses; at N = 2·10⁵ that made a step about twice as slow per particle as at N = 2096
//! (measured: 42 against 85 M particle-steps/s at φ = 0.15, f32, on one thread; with the sort,
//! 55 M at N = 2·10⁵ and 85 M at N = 2096). After the gather, slot
//! s of every buffer holds the particle `particle_id[s]`, and the particles of cell c are the slots
//! `cell_start[c] .. cell_start[c + 1]` with no index array in between. The host swaps the front
//! and back buffers afterwards (no copy, no allocation).

use crate::dem::params::GridParams;

/// `dst[k] = src[sorted_index[k]]` for every slot k (one invocation per slot).
///
/// The shader gathers all per-particle buffers in one invocation; the CPU runs one parallel pass
/// per buffer (the order does not matter: each output depends on one input element).
///
/// Bindings in order: grid, sorted index (read), source buffer (read), destination (write).
pub fn gather<T: Copy + Send + Sync>(
    grid: &GridParams,
    sorted_index: &[u32],
    src: &[T],
    dst: &mut [T],
) {
    super::per_slot(grid, dst, |k, o| *o = src[sorted_index[k] as usize]);
}
