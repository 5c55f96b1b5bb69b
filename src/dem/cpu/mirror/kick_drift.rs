//! The first half of a velocity-Verlet step with periodic wrap (mirror of
//! `shaders/kick_drift.wgsl`; the second half is [`super::kick()`], the rescale [`super::rescale()`]).
//!
//! One step of velocity Verlet with m = 1, as LAMMPS' `fix nve` orders it:
//!   kick_drift: v_{n+½} = v_n + F_n·dt/2,  x_{n+1} = wrap(x_n + v_{n+½}·dt)
//!   (contact forces F_{n+1} from x_{n+1} and, for the dashpot, v_{n+½})
//!   kick:       v_{n+1} = v_{n+½} + F_{n+1}·dt/2.
//! `kick_drift` also accumulates each particle's displacement since the last neighbour-list build
//! (Σ v·dt, unwrapped, so no nearest-image fold is needed) and writes its square, which the
//! rebuild test reduces. Folding x − x_build to the nearest image instead cost a third of this
//! kernel (measured). The per-particle steps are [`crate::dem::integrator`]'s, which the two-body
//! calibration calls too.

use rayon::prelude::*;

use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, Real, Vec4};

use crate::dem::integrator::{drift_one, drift_wrapped, kick_one};

/// First half of the step for every particle (one invocation per particle): half kick, drift,
/// wrap into [0, L)³, displacement since the last build and its square.
///
/// Bindings in order: grid, sim, forces (read), velocities (read-write), positions (read-write),
/// displacements since the last build (read-write), squared displacements (write).
pub fn kick_drift<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    forces: &[Vec4<R>],
    velocities: &mut [Vec4<R>],
    positions: &mut [Vec4<R>],
    displacement: &mut [Vec4<R>],
    displacement_sq: &mut [R],
) {
    let n = grid.n as usize;
    // The invocation id is implicit: workgroup blocks of every buffer are zipped, and within a
    // block the elements are walked together (no index arithmetic, no bounds checks).
    velocities[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(positions[..n].par_chunks_mut(WORKGROUP_SIZE))
        .zip(displacement_sq[..n].par_chunks_mut(WORKGROUP_SIZE))
        .zip(forces[..n].par_chunks(WORKGROUP_SIZE))
        .zip(displacement[..n].par_chunks_mut(WORKGROUP_SIZE))
        .for_each(|((((v_wg, x_wg), d_wg), f_wg), b_wg)| {
            for ((((v, x), d), f), b) in v_wg
                .iter_mut()
                .zip(x_wg.iter_mut())
                .zip(d_wg.iter_mut())
                .zip(f_wg)
                .zip(b_wg)
            {
                *v = kick_one(*v, *f, sim.half_dt);
                *x = drift_wrapped(*x, *v, sim.dt, sim.box_length);
                *b = drift_one(*b, *v, sim.dt);
                *d = dot3(*b, *b);
            }
        });
}
