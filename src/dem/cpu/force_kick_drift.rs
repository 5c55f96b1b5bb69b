//! The fused fast path of the step: one pass over the particles computes each one's contact force,
//! closes its step with the second half kick and, unless a check follows, opens the next step with
//! the first half kick and the drift: dem-cpu's fast path, the counterpart of
//! `shaders/force_kick_drift.wgsl` (same name, same kicks and drift in the same order). Where the
//! two differ, each for its hardware: the CPU walks per-workgroup packed pairs (see
//! [`super::pack_pairs`]) where the shader loops over each particle's own list, and the CPU tests
//! for a rebuild on a max-speed bound (`DemCpu::advance`) where the shader raises a per-particle
//! displacement flag. The unfused kernels stay the kernel-by-kernel mirror of dem-gpu.
//!
//! Why: the unfused step (`kick_drift`, the max reduction, `contact_forces`, `kick`) walks every
//! per-particle buffer four times; at the paper's dilute densities a particle has about one list
//! entry, so those walks, not the pairs, were most of a step (`examples/dem_kernel_times.rs`:
//! kick_drift + max reduction + kick were a third of the step at N = 19 652, φ = 0.15).
//!
//! Every neighbour reads the positions and velocities of this step, so the new ones go to back
//! buffers (`positions_out`, `velocities_out`) that the engine swaps in after the pass. The
//! arithmetic is that of the unfused kernels in the same order (two [`kick_one`] with F·dt/2, then
//! [`super::integrate::drift_wrapped`]), so a fused run equals the kernel-by-kernel run bit for bit
//! (tested in tests/all/dem_cpu.rs); the unfused kernels stay as its slow control and as the
//! kernel-by-kernel mirror of dem-gpu.

use rayon::prelude::*;

use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, minimum_image3, sub3, Real, Vec4};

use super::contact_forces::is_new_collision;
use super::integrate::{drift_wrapped, kick_one};
use crate::dem::contact_law::pair_force;

/// What the pass does after the force and the closing half kick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Then {
    /// Stop at v_{n+1} (a check, a rescale or the end of `advance` follows): writes
    /// `velocities_out` only; positions, displacements and partials are left alone.
    Stop,
    /// Open the next step: v_{n+3/2} = v_{n+1} + F·dt/2, x_{n+2} = wrap(x_{n+1} + v_{n+3/2}·dt),
    /// and the largest |v_{n+3/2}|² per workgroup (the rebuild bound, see `DemCpu::advance`).
    /// F is not stored: nothing reads it before the next [`Then::Stop`] pass rewrites it.
    KickDrift,
}

/// The fused pass, one workgroup at a time: first the workgroup's pairs in one flat loop (see
/// [`super::pack_pairs`]), accumulating each owner's force, contacts, new collisions and largest
/// overlap exactly as [`super::contact_forces::contacts_of`] does (same pairs, same order, same
/// arithmetic), then a loop over the workgroup's particles for the kicks and the drift. Reads
/// x_{n+1} (`positions`) and v_{n+½} (`velocities`); writes F_{n+1} (`forces`), the contact
/// counters as [`super::contact_forces::contact_forces`] does, and the new velocities (and, with
/// [`Then::KickDrift`], positions and the max-speed partials).
///
/// Bindings in order: grid, sim, positions (read), velocities (read), pair partners, owners and
/// counts per workgroup (read), positions out (write), velocities out (write), forces (write),
/// contacts (write), collisions (read-write), max overlap (read-write), max-speed partials
/// (write, one per workgroup), then.
#[expect(clippy::too_many_arguments, reason = "mirrors the WGSL bindings")]
pub fn force_kick_drift<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    velocities: &[Vec4<R>],
    pairs: PackedPairs<'_>,
    positions_out: &mut [Vec4<R>],
    velocities_out: &mut [Vec4<R>],
    forces: &mut [Vec4<R>],
    contacts: &mut [u32],
    collisions: &mut [u32],
    max_overlap: &mut [R],
    speed_partials: &mut [R],
    then: Then,
) {
    let n = grid.n as usize;
    let w = WORKGROUP_SIZE;
    let region = w * grid.max_neighbours as usize;
    let d2 = sim.diameter * sim.diameter;
    positions_out[..n]
        .par_chunks_mut(w)
        .zip(velocities_out[..n].par_chunks_mut(w))
        .zip(forces[..n].par_chunks_mut(w))
        .zip(contacts[..n].par_chunks_mut(w))
        .zip(collisions[..n].par_chunks_mut(w))
        .zip(max_overlap[..n].par_chunks_mut(w))
        .zip(speed_partials[..n.div_ceil(w)].par_iter_mut())
        .enumerate()
        .for_each(
            |(workgroup, ((((((x_wg, v_wg), f_wg), c_wg), n_wg), o_wg), partial))| {
                let base = workgroup * w;
                let len = v_wg.len();
                // Forces and contacts start from zero each step; collisions and overlaps
                // accumulate. The forces gather on the stack and reach `forces` only when a
                // check follows (one stream of writes fewer per step).
                let mut force_of = [[R::ZERO; 4]; WORKGROUP_SIZE];
                c_wg.fill(0);
                let count = pairs.count[workgroup] as usize;
                let partners = &pairs.partner[workgroup * region..workgroup * region + count];
                let owners = &pairs.owner[workgroup * region..workgroup * region + count];
                for (&j, &local) in partners.iter().zip(owners) {
                    let (i, j, local) = (base + local as usize, j as usize, local as usize);
                    let r = minimum_image3(
                        sub3(positions[i], positions[j]),
                        sim.box_length,
                        sim.half_box_length,
                    );
                    // Most listed pairs are apart: test before loading the velocities.
                    if dot3(r, r) >= d2 {
                        continue;
                    }
                    let v_rel = sub3(velocities[i], velocities[j]);
                    if let Some((f, delta)) =
                        pair_force(r, v_rel, sim.diameter, sim.k, sim.gamma_m_eff)
                    {
                        let acc = &mut force_of[local];
                        *acc = [acc[0] + f[0], acc[1] + f[1], acc[2] + f[2], R::ZERO];
                        c_wg[local] += 1;
                        o_wg[local] = o_wg[local].max(delta);
                        if is_new_collision(r, v_rel, sim.dt, d2) {
                            n_wg[local] += 1;
                        }
                    }
                }
                let mut max_v2 = R::ZERO;
                for local in 0..len {
                    let gid = base + local;
                    let force = force_of[local];
                    let v_full = kick_one(velocities[gid], force, sim.half_dt);
                    if then == Then::Stop {
                        f_wg[local] = force;
                        v_wg[local] = v_full;
                        continue;
                    }
                    let v_half = kick_one(v_full, force, sim.half_dt);
                    x_wg[local] = drift_wrapped(positions[gid], v_half, sim.dt, sim.box_length);
                    v_wg[local] = v_half;
                    max_v2 = max_v2.max(dot3(v_half, v_half));
                }
                if then == Then::KickDrift {
                    *partial = max_v2;
                }
            },
        );
}

/// The packed lists of [`super::pack_pairs`], read-only.
#[derive(Debug, Clone, Copy)]
pub struct PackedPairs<'a> {
    /// Partner slot of each pair.
    pub partner: &'a [u32],
    /// Owner of each pair: its slot within the workgroup.
    pub owner: &'a [u8],
    /// Pairs per workgroup.
    pub count: &'a [u32],
}
