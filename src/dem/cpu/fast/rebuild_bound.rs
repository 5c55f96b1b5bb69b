//! dem-cpu's own rebuild test: max reductions over the particles (squared speed, squared
//! displacement) in blocks of a workgroup, then over the blocks in order (no float atomics; the
//! same result on any number of threads). dem-gpu replaces them by a flag raised in
//! `kick_drift.wgsl` (see `DemCpu::advance` for the bound).

use rayon::prelude::*;

use crate::dem::params::{workgroups, GridParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, Real, Vec4};

/// Largest squared displacement since the last build: a max per workgroup into `partials`, then
/// over the partials. NaN compares false and is skipped here; [`crate::dem::cpu::mirror::reduce_particles()`] reports it.
///
/// Bindings in order: grid, squared displacements (read), partials (write, one per workgroup).
pub fn reduce_max_displacement<R: Real>(
    grid: &GridParams,
    displacement_sq: &[R],
    partials: &mut [R],
) -> R {
    workgroup_max(grid, displacement_sq, partials, |&d| d)
}

/// Largest squared speed |v|²: a max per workgroup into `partials`, then over the partials (the
/// rebuild bound of dem-cpu, see `DemCpu::advance`; NaN is skipped here and reported by
/// [`crate::dem::cpu::mirror::reduce_particles()`]).
///
/// Bindings in order: grid, velocities (read), partials (write, one per workgroup).
pub fn reduce_max_speed_sq<R: Real>(
    grid: &GridParams,
    velocities: &[Vec4<R>],
    partials: &mut [R],
) -> R {
    workgroup_max(grid, velocities, partials, |v| dot3(*v, *v))
}

/// The largest `value(item)` over the first N `items`: the max of each workgroup's block into
/// `partials` (in parallel), then [`max_of`] the partials in block order, so that the result is
/// the same on any number of threads (`value` is inlined into each block's loop).
#[inline(always)]
fn workgroup_max<T: Sync, R: Real>(
    grid: &GridParams,
    items: &[T],
    partials: &mut [R],
    value: impl Fn(&T) -> R + Sync,
) -> R {
    let n = grid.n as usize;
    partials[..workgroups(n)]
        .par_iter_mut()
        .zip(items[..n].par_chunks(WORKGROUP_SIZE))
        .for_each(|(partial, block)| {
            *partial = block.iter().fold(R::ZERO, |m, x| m.max(value(x)));
        });
    max_of(&partials[..workgroups(n)])
}

/// The largest of `partials` (0 when empty): pass 2 of a max reduction, in block order.
pub fn max_of<R: Real>(partials: &[R]) -> R {
    partials.iter().fold(R::ZERO, |m, &d| m.max(d))
}
