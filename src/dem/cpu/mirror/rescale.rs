//! The rescale of every velocity to T0 by one factor (mirror of `shaders/rescale.wgsl`, which
//! computes the factor on the device; here the host passes it).

use rayon::prelude::*;

use crate::dem::params::{GridParams, WORKGROUP_SIZE};
use crate::dem::real::{Real, Vec4};

/// Multiply every velocity by `factor` (the rescale to T0; mirror of a `rescale` entry point).
///
/// Bindings in order: grid, factor, velocities (read-write).
pub fn rescale<R: Real>(grid: &GridParams, factor: R, velocities: &mut [Vec4<R>]) {
    let n = grid.n as usize;
    velocities[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .for_each(|v_wg| {
            for v in v_wg {
                *v = [v[0] * factor, v[1] * factor, v[2] * factor, R::ZERO];
            }
        });
}
