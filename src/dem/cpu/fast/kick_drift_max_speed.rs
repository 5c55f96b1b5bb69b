//! dem-cpu's own first half step after a check: [`super::super::mirror::kick_drift()`]'s kick,
//! drift and wrap with the rebuild bound's max-speed partials in the same pass (no shader has
//! it: dem-gpu raises a displacement flag instead).

use rayon::prelude::*;

use crate::dem::integrator::{drift_wrapped, kick_one};
use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, larger, Real, Vec4};

/// dem-cpu's fast path's first half step after a check: `kick_drift`'s kick, drift and wrap
/// (the same arithmetic) and, in the same pass, each workgroup's largest |v_{n+½}|² into
/// `speed_partials` (the rebuild bound, see `DemCpu::advance`). It leaves out the displacement
/// stream, which only the kernel-by-kernel mirror of dem-gpu keeps. One pass where
/// `kick_drift` + `reduce::reduce_max_speed_sq` were two, with two streams fewer.
///
/// Bindings in order: grid, sim, forces (read), velocities (read-write), positions
/// (read-write), max-speed partials (write, one per workgroup).
pub fn kick_drift_max_speed<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    forces: &[Vec4<R>],
    velocities: &mut [Vec4<R>],
    positions: &mut [Vec4<R>],
    speed_partials: &mut [R],
) {
    let n = grid.n as usize;
    velocities[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(positions[..n].par_chunks_mut(WORKGROUP_SIZE))
        .zip(forces[..n].par_chunks(WORKGROUP_SIZE))
        .zip(speed_partials[..n.div_ceil(WORKGROUP_SIZE)].par_iter_mut())
        .for_each(|(((v_wg, x_wg), f_wg), partial)| {
            let mut max_v2 = R::ZERO;
            for ((v, x), f) in v_wg.iter_mut().zip(x_wg.iter_mut()).zip(f_wg) {
                // In locals: reading *v back after storing it stalled on store forwarding
                // (the lanes are stored in pieces), 40% of this pass (perf).
                let v_half = kick_one(*v, *f, sim.half_dt);
                *x = drift_wrapped(*x, v_half, sim.dt, sim.box_length);
                *v = v_half;
                max_v2 = larger(max_v2, dot3(v_half, v_half));
            }
            *partial = max_v2;
        });
}
