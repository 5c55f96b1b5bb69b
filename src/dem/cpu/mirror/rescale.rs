//! The rescale of every velocity to T0 by one factor (mirror of `shaders/rescale.wgsl`, which
//! computes the factor on the device; here the host passes it).

use crate::dem::params::GridParams;
use crate::dem::real::{Real, Vec4};

/// Multiply every velocity by `factor` (the rescale to T0; mirror of a `rescale` entry point).
///
/// Bindings in order: grid, factor, velocities (read-write).
pub fn rescale<R: Real>(grid: &GridParams, factor: R, velocities: &mut [Vec4<R>]) {
    super::per_slot(grid, velocities, |_, v| {
        *v = [v[0] * factor, v[1] * factor, v[2] * factor, R::ZERO];
    });
}
