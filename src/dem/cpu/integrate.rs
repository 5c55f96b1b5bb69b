//! Velocity-Verlet integration with periodic wrap (mirror of `shaders/kick_drift.wgsl`,
//! `shaders/kick.wgsl` and `shaders/rescale.wgsl`, one file per entry point on the GPU).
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
use crate::dem::real::{dot3, larger, Real, Vec4};

// At their old path for callers outside `dem/` (tests/all/extremes.rs).
pub use crate::dem::integrator::{drift_one, drift_wrapped, kick_one};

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

/// dem-cpu's fast path's first half step after a check: [`kick_drift`]'s kick, drift and wrap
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
