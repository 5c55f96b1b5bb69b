//! Reductions over particles in a two-pass tree: each workgroup reduces its block into a partial,
//! then one pass combines the partials in order (mirror of `shaders/reduce_particles.wgsl` and
//! `shaders/reduce_final.wgsl`; dem-gpu replaces the max-displacement reduction by a flag raised
//! in `kick_drift.wgsl`).
//! No float atomics, and the same result on any number of threads (blocks are fixed, and the
//! partials are combined serially in block order).
//!
//! [`reduce_max_displacement`] runs every step (the rebuild test); [`reduce_particles`] +
//! [`reduce_final`] give kinetic energy, momentum, contacts, collisions and the largest overlap
//! when an observer or a check needs them.

use rayon::prelude::*;

use crate::dem::params::{GridParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, Real, Vec4};
pub use crate::dem::reduction::Reduction;

/// Number of workgroups (blocks) for `n` invocations.
pub fn workgroups(n: usize) -> usize {
    n.div_ceil(WORKGROUP_SIZE)
}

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

/// Pass 2: combine the partials in block order.
pub fn reduce_final<R: Real>(partials: &[Reduction<R>]) -> Reduction<R> {
    let mut total = Reduction::<R>::empty();
    for p in partials {
        total.kinetic_energy += p.kinetic_energy;
        for c in 0..3 {
            total.momentum[c] += p.momentum[c];
        }
        total.contacts += p.contacts;
        total.collisions += p.collisions;
        total.max_overlap = total.max_overlap.max(p.max_overlap);
        total.finite &= p.finite;
    }
    total.finite &= total.kinetic_energy.is_finite();
    total
}

/// Largest squared displacement since the last build: a max per workgroup into `partials`, then
/// over the partials. NaN compares false and is skipped here; [`reduce_particles`] reports it.
///
/// Bindings in order: grid, squared displacements (read), partials (write, one per workgroup).
pub fn reduce_max_displacement<R: Real>(
    grid: &GridParams,
    displacement_sq: &[R],
    partials: &mut [R],
) -> R {
    let n = grid.n as usize;
    partials[..workgroups(n)]
        .par_iter_mut()
        .zip(displacement_sq[..n].par_chunks(WORKGROUP_SIZE))
        .for_each(|(partial, block)| {
            *partial = block.iter().fold(R::ZERO, |m, &d| m.max(d));
        });
    max_of(&partials[..workgroups(n)])
}

/// Largest squared speed |v|²: a max per workgroup into `partials`, then over the partials (the
/// rebuild bound of dem-cpu, see `DemCpu::advance`; NaN is skipped here and reported by
/// [`reduce_particles`]).
///
/// Bindings in order: grid, velocities (read), partials (write, one per workgroup).
pub fn reduce_max_speed_sq<R: Real>(
    grid: &GridParams,
    velocities: &[Vec4<R>],
    partials: &mut [R],
) -> R {
    let n = grid.n as usize;
    partials[..workgroups(n)]
        .par_iter_mut()
        .zip(velocities[..n].par_chunks(WORKGROUP_SIZE))
        .for_each(|(partial, block)| {
            *partial = block.iter().fold(R::ZERO, |m, v| m.max(dot3(*v, *v)));
        });
    max_of(&partials[..workgroups(n)])
}

/// The largest of `partials` (0 when empty): pass 2 of a max reduction, in block order.
pub fn max_of<R: Real>(partials: &[R]) -> R {
    partials.iter().fold(R::ZERO, |m, &d| m.max(d))
}
