//! Verlet neighbour lists: each particle lists every other particle within d + skin, searching
//! the cells of its stencil (mirror of the future `shaders/neighbour_build.wgsl`).
//!
//! The lists are full (each pair appears in both particles' lists) so that the force pass can sum
//! each particle's force from its own list without atomics on floats. A list holds at most
//! `max_neighbours` entries; the true count is written anyway, so the host sees an overflow (a
//! count above the capacity), grows the capacity to fit and rebuilds, instead of losing pairs.
//! Each invocation also records its particle's position at the build, from which `kick_drift`
//! measures the displacement that triggers the next rebuild.

use rayon::prelude::*;

use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, minimum_image3, sub3, Real, Vec4};

use super::cell_count::cell_coordinate;

/// Build every particle's list (one invocation per particle).
///
/// Bindings in order: grid, sim, positions (read), cell starts (read), sorted index (read),
/// neighbour counts (write: the true count, possibly above capacity), neighbours (write,
/// `max_neighbours` per particle), positions at build (write).
#[expect(clippy::too_many_arguments, reason = "mirrors the WGSL bindings")]
pub fn neighbour_build<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    cell_start: &[u32],
    sorted_index: &[u32],
    neighbour_count: &mut [u32],
    neighbours: &mut [u32],
    position_at_build: &mut [Vec4<R>],
) {
    let n = grid.n as usize;
    let cap = grid.max_neighbours as usize;
    neighbour_count[..n]
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(neighbours[..n * cap].par_chunks_mut(WORKGROUP_SIZE * cap))
        .zip(position_at_build[..n].par_chunks_mut(WORKGROUP_SIZE))
        .enumerate()
        .for_each(|(workgroup, ((count_wg, list_wg), build_wg))| {
            for local in 0..count_wg.len() {
                let gid = workgroup * WORKGROUP_SIZE + local;
                let list = &mut list_wg[local * cap..(local + 1) * cap];
                count_wg[local] =
                    build_one(gid, grid, sim, positions, cell_start, sorted_index, list);
                build_wg[local] = positions[gid];
            }
        });
}

/// One invocation: scan the stencil cells of particle `gid`, write its list, return its count.
#[inline(always)]
fn build_one<R: Real>(
    gid: usize,
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    cell_start: &[u32],
    sorted_index: &[u32],
    list: &mut [u32],
) -> u32 {
    let m = grid.cells_per_side;
    let xi = positions[gid];
    let c = [
        cell_coordinate(xi[0], sim.inv_cell_side, m),
        cell_coordinate(xi[1], sim.inv_cell_side, m),
        cell_coordinate(xi[2], sim.inv_cell_side, m),
    ];
    let mut count = 0u32;
    for ox in 0..grid.stencil_width {
        let cx = (c[0] + grid.stencil_start + ox) % m;
        for oy in 0..grid.stencil_width {
            let cy = (c[1] + grid.stencil_start + oy) % m;
            for oz in 0..grid.stencil_width {
                let cz = (c[2] + grid.stencil_start + oz) % m;
                let cell = ((cx * m + cy) * m + cz) as usize;
                for s in cell_start[cell]..cell_start[cell + 1] {
                    let j = sorted_index[s as usize];
                    if j as usize == gid {
                        continue;
                    }
                    let r = minimum_image3(
                        sub3(xi, positions[j as usize]),
                        sim.box_length,
                        sim.inv_box_length,
                    );
                    if dot3(r, r) < sim.list_radius_sq {
                        if (count as usize) < list.len() {
                            list[count as usize] = j;
                        }
                        count += 1;
                    }
                }
            }
        }
    }
    count
}

/// The slow control: every pair within d + skin by an O(N²) search, as sorted lists.
pub fn all_pairs_lists<R: Real>(sim: &SimParams<R>, positions: &[Vec4<R>]) -> Vec<Vec<u32>> {
    let n = positions.len();
    let mut lists = vec![Vec::new(); n];
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let r = minimum_image3(
                sub3(positions[i], positions[j]),
                sim.box_length,
                sim.inv_box_length,
            );
            if dot3(r, r) < sim.list_radius_sq {
                lists[i].push(j as u32);
            }
        }
    }
    lists
}
