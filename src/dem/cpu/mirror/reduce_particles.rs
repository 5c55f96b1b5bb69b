//! Pass 1 of the check's reduction over particles: each workgroup reduces its block into a
//! partial (mirror of `shaders/reduce_particles.wgsl`; pass 2 is [`super::reduce_final()`]).
//! No float atomics, and the same result on any number of threads (blocks are fixed, and the
//! partials are combined serially in block order).

use rayon::prelude::*;

use crate::dem::params::{workgroups, GridParams, WORKGROUP_SIZE};
use crate::dem::real::{Real, Vec4};
use crate::dem::reduction::Reduction;

/// Pass 1: one partial per workgroup. Also resets each particle's running max overlap to 0.
///
/// Bindings in order: grid, velocities (read), contacts (read), collisions (read), max overlap
/// (read-write: reset), partials (write, one per workgroup).
pub fn reduce_particles<R: Real>(
    grid: &GridParams,
    velocities: &[Vec4<R>],
    contacts: &[u32],
    collisions: &[u32],
    max_overlap: &mut [R],
    partials: &mut [Reduction<R>],
) {
    let n = grid.n as usize;
    partials[..workgroups(n)]
        .par_iter_mut()
        .zip(max_overlap[..n].par_chunks_mut(WORKGROUP_SIZE))
        .enumerate()
        .for_each(|(workgroup, (partial, overlap_wg))| {
            let mut acc = Reduction::empty();
            for (local, overlap) in overlap_wg.iter_mut().enumerate() {
                let gid = workgroup * WORKGROUP_SIZE + local;
                acc.add_particle(velocities[gid], contacts[gid], collisions[gid], *overlap);
                *overlap = R::ZERO;
            }
            *partial = acc;
        });
}
