//! The second half of a velocity-Verlet step, v_{n+1} = v_{n+½} + F_{n+1}·dt/2 (mirror of
//! `shaders/kick.wgsl`).

use crate::dem::integrator::kick_one;
use crate::dem::params::{GridParams, SimParams};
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
    super::per_slot(grid, velocities, |gid, v| {
        *v = kick_one(*v, forces[gid], sim.half_dt);
    });
}
