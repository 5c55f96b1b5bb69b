//! Contact forces: each particle sums the spring-dashpot forces of its own neighbour list (no
//! atomics on floats) and counts its contacts and its new collisions (mirror of
//! `shaders/contact_forces.wgsl`).
//!
//! A new collision is a pair that overlaps after this step's drift and did not before it. The
//! previous separation is recomputed from the drift velocity, r_{n−1} = r_n − (v_i − v_j)·dt
//! (x_{n−1} = x_n − v_{n−½}·dt, docs/model.md §4), which is exact and needs no memory of past contacts.
//! (Testing with the end-of-step velocity instead misses 2–3% of contacts at S = 50, 14–19% at
//! S = 10.) Every pair is seen by both partners, so each partner counts the collision once: the
//! sum over particles is twice the number of collisions, and cpp = Σ_i collisions_i / N.

use rayon::prelude::*;

use crate::dem::contact_law::pair_force;
use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, minimum_image3, sub3, Real, Vec4};

/// What one invocation produces for its particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleContacts<R> {
    /// Total contact force on the particle.
    pub force: Vec4<R>,
    /// Partners overlapping now.
    pub contacts: u32,
    /// Partners that overlap now and did not before the drift.
    pub new_collisions: u32,
    /// Largest overlap with any partner (0 without contacts).
    pub max_overlap: R,
}

/// The read-only bindings of [`contact_forces`], in binding order: what every invocation reads.
#[derive(Clone, Copy)]
pub struct ContactInputs<'a, R> {
    /// Grid parameters (N, the list capacity).
    pub grid: &'a GridParams,
    /// Simulation parameters (box, law, dt).
    pub sim: &'a SimParams<R>,
    /// Positions.
    pub positions: &'a [Vec4<R>],
    /// Drift velocities v_{n+½}.
    pub velocities: &'a [Vec4<R>],
    /// True neighbour counts (possibly above capacity).
    pub neighbour_count: &'a [u32],
    /// Neighbour lists, `max_neighbours` per particle.
    pub neighbours: &'a [u32],
}

impl<R: Real> ContactInputs<'_, R> {
    /// One invocation: particle `gid` against its own list.
    #[inline(always)]
    pub fn contacts_of(self, gid: usize) -> ParticleContacts<R> {
        let (sim, positions, velocities) = (self.sim, self.positions, self.velocities);
        let cap = self.grid.max_neighbours as usize;
        let count = (self.neighbour_count[gid] as usize).min(cap);
        let list = &self.neighbours[gid * cap..gid * cap + count];
        let (xi, vi) = (positions[gid], velocities[gid]);
        let d2 = sim.diameter * sim.diameter;
        let mut out = ParticleContacts {
            force: [R::ZERO; 4],
            contacts: 0,
            new_collisions: 0,
            max_overlap: R::ZERO,
        };
        for &j in list {
            let j = j as usize;
            let r = minimum_image3(sub3(xi, positions[j]), sim.box_length, sim.half_box_length);
            let v_rel = sub3(vi, velocities[j]);
            if let Some((f, delta)) = pair_force(r, v_rel, sim.diameter, sim.k, sim.gamma_m_eff) {
                out.force = [
                    out.force[0] + f[0],
                    out.force[1] + f[1],
                    out.force[2] + f[2],
                    R::ZERO,
                ];
                out.contacts += 1;
                out.max_overlap = out.max_overlap.max(delta);
                if is_new_collision(r, v_rel, sim.dt, d2) {
                    out.new_collisions += 1;
                }
            }
        }
        out
    }
}

/// Whether an overlapping pair at separation `r` (relative drift velocity `v_rel`) was apart
/// before this step's drift: |r − v_rel·dt|² ≥ d² (|r| < d ≪ L/2, so no new image).
#[inline(always)]
pub fn is_new_collision<R: Real>(r: Vec4<R>, v_rel: Vec4<R>, dt: R, d2: R) -> bool {
    let r_prev = [
        r[0] - v_rel[0] * dt,
        r[1] - v_rel[1] * dt,
        r[2] - v_rel[2] * dt,
        R::ZERO,
    ];
    dot3(r_prev, r_prev) >= d2
}

/// Forces, contact counts, collision counts and overlaps of every particle (one invocation per
/// particle). `collisions` accumulates over steps; `max_overlap` keeps the largest overlap since
/// the reduction last reset it.
///
/// Bindings in order: grid, sim, positions (read), velocities (read: v_{n+½}, the drift
/// velocity), neighbour counts (read), neighbours (read), forces (write), contacts (write),
/// collisions (read-write), max overlap (read-write).
#[expect(clippy::too_many_arguments, reason = "mirrors the WGSL bindings")]
pub fn contact_forces<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    velocities: &[Vec4<R>],
    neighbour_count: &[u32],
    neighbours: &[u32],
    forces: &mut [Vec4<R>],
    contacts: &mut [u32],
    collisions: &mut [u32],
    max_overlap: &mut [R],
) {
    let n = grid.n as usize;
    let inputs = ContactInputs {
        grid,
        sim,
        positions,
        velocities,
        neighbour_count,
        neighbours,
    };
    forces[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(contacts[..n].par_chunks_mut(WORKGROUP_SIZE))
        .zip(collisions[..n].par_chunks_mut(WORKGROUP_SIZE))
        .zip(max_overlap[..n].par_chunks_mut(WORKGROUP_SIZE))
        .enumerate()
        .for_each(|(workgroup, (((f_wg, c_wg), n_wg), o_wg))| {
            for local in 0..f_wg.len() {
                let gid = workgroup * WORKGROUP_SIZE + local;
                let p = inputs.contacts_of(gid);
                f_wg[local] = p.force;
                c_wg[local] = p.contacts;
                n_wg[local] += p.new_collisions;
                o_wg[local] = o_wg[local].max(p.max_overlap);
            }
        });
}
