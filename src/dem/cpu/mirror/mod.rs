//! The CPU mirror of dem-gpu: one file per WGSL kernel with the kernel's name
//! (`shaders/X.wgsl` ↔ `mirror/X.rs`), the same invocations in workgroup blocks on rayon, the
//! same bindings in the same order, so that each kernel is tested against its mirror
//! (tests/all/dem_gpu.rs) and dem-cpu's kernel-by-kernel step ([`super::DemCpu::step`]) is the
//! slow control of its fast paths ([`super::fast`]).
//!
//! Kernels with no file here, and why: `force_kick_drift.wgsl` is tested against the sequence
//! `contact_forces`, `kick`, `kick_drift` it fuses; `rebuild_test` and `cpp_gate` only rewrite
//! indirect dispatch arguments (tested on the device against the decision they encode);
//! `structure_factor` and `structure_factor_sum` against `crate::spectra`'s direct sum.

pub mod cell_count;
pub mod cell_rank;
pub mod cell_scan;
pub mod cell_scatter;
pub mod contact_forces;
pub mod kick;
pub mod kick_drift;
pub mod neighbour_build;
pub mod reduce_final;
pub mod reduce_particles;
pub mod reorder;
pub mod rescale;

pub use cell_count::{cell_count, clear_counts};
pub use cell_rank::cell_rank;
pub use cell_scan::cell_scan;
pub use cell_scatter::cell_scatter;
pub use contact_forces::contact_forces;
pub use kick::kick;
pub use kick_drift::kick_drift;
pub use neighbour_build::neighbour_build;
pub use reduce_final::reduce_final;
pub use reduce_particles::reduce_particles;
pub use reorder::gather;
pub use rescale::rescale;

use rayon::prelude::*;

use crate::dem::params::{GridParams, WORKGROUP_SIZE};

/// The dispatch of a kernel with one per-particle output: one invocation per slot `gid` below
/// `grid.n`, in workgroups of [`WORKGROUP_SIZE`] slots on rayon, each writing its own slot
/// `out[gid]` (`invocation(gid, &mut out[gid])`).
pub fn per_slot<T: Send>(
    grid: &GridParams,
    out: &mut [T],
    invocation: impl Fn(usize, &mut T) + Sync,
) {
    let n = grid.n as usize;
    out[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .enumerate()
        .for_each(|(workgroup, slots)| {
            for (local, slot) in slots.iter_mut().enumerate() {
                invocation(workgroup * WORKGROUP_SIZE + local, slot);
            }
        });
}
