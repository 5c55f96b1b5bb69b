//! The second half of a velocity-Verlet step, v_{n+1} = v_{n+½} + F_{n+1}·dt/2 (mirror of
//! `shaders/kick.wgsl`).

use rayon::prelude::*;

use crate::dem::integrator::kick_one;
use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{Real, Vec4};

/// Second half of the step for every particle: v_{n+1} = v_{n+½} + F_{n+1}·dt/2.
///
/// Bindings in order: grid, sim, forces (read), velocities (read-write).
pub fn kick<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    forces: &[Vec4<R>],
    velocities: &mut [Vec4<R>],
) {
    let n = grid.n as usize;
    velocities[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .enumerate()
        .for_each(|(workgroup, v_wg)| {
            for (local, v) in v_wg.iter_mut().enumerate() {
                let gid = workgroup * WORKGROUP_SIZE + local;
                *v = kick_one(*v, forces[gid], sim.half_dt);
            }
        });
}
