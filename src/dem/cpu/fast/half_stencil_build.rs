//! dem-cpu's own neighbour-list build (no shader has it): the lists of the GPU's
//! `neighbour_build` (its mirror: [`crate::dem::cpu::mirror::neighbour_build()`]), as sets, from
//! half the search.

use crate::dem::cpu::mirror::neighbour_build::{
    stencil_cell, z_runs, Lists, Search, CANDIDATES, LANES,
};
use crate::dem::real::Real;

/// dem-cpu's fast build (not mirrored on the GPU): the same lists as [`neighbour_build`](crate::dem::cpu::mirror::neighbour_build()) as sets,
/// from half the search. Each particle tests only the forward half of its stencil (the cells
/// one row further in x, the next row in y, the next cell in z, and the later slots of its own
/// cell), which finds each pair once, from one of its two particles; a serial pass then appends
/// every pair to the other particle's list. A list holds its forward partners in search order,
/// then its backward ones in increasing slot order, deterministically at any thread count.
///
/// Why: the candidate test and the gathering of stencil runs were most of a rebuild, and a
/// rebuild was about a quarter of a step at N = 2 048, φ = 0.15, where the lists are rebuilt
/// every 37 steps (BENCHMARKS.md, dem-cpu). Boxes of fewer than 3 cells per side, where the
/// stencil wraps onto itself, take [`neighbour_build`](crate::dem::cpu::mirror::neighbour_build()).
///
/// Bindings and outputs as [`neighbour_build`](crate::dem::cpu::mirror::neighbour_build())'s, gathered as its [`Search`] (what it reads) and
/// [`Lists`] (what it writes: the true counts, possibly above capacity, an overflow the host
/// grows the capacity for; the lists; the positions at the build; the zeroed displacements),
/// then a scratch buffer of N counts (overwritten).
pub(in crate::dem::cpu) fn half_stencil_build<R: Real>(
    search: Search<'_, R>,
    lists: Lists<'_, R>,
    forward_count: &mut [u32],
) {
    if search.grid.stencil_width < 3 {
        // neighbour_build's own pass.
        lists.fill(search, Search::build_one);
        return;
    }
    let Lists {
        neighbour_count,
        neighbours,
        position_at_build,
        displacement,
    } = lists;
    // Rebuilt from its parts, so that `fill` consumes it as neighbour_build's does (a `&mut self`
    // fill cost the fast build 2% more instructions, callgrind).
    Lists {
        neighbour_count: &mut *neighbour_count,
        neighbours: &mut *neighbours,
        position_at_build,
        displacement,
    }
    .fill(search, Search::build_forward);
    let (n, cap) = (search.grid.n as usize, search.grid.max_neighbours as usize);
    forward_count[..n].copy_from_slice(&neighbour_count[..n]);
    add_backward_partners(cap, &forward_count[..n], neighbour_count, neighbours);
}

/// The second half of [`half_stencil_build`]: append i to the list of every forward partner j
/// of i, for i in increasing order (so each list's backward part is in increasing order). A
/// count can pass the capacity (an overflow, which the host grows the capacity for and
/// rebuilds): entries past it land on the last place, as in [`neighbour_build`](crate::dem::cpu::mirror::neighbour_build()).
/// `forward` holds each list's forward count, before the backward partners raise `counts`.
fn add_backward_partners(cap: usize, forward: &[u32], counts: &mut [u32], lists: &mut [u32]) {
    for (i, &forward_i) in forward.iter().enumerate() {
        for k in 0..(forward_i as usize).min(cap) {
            let j = lists[i * cap + k] as usize;
            let at = (counts[j] as usize).min(cap - 1);
            lists[j * cap + at] = i as u32;
            counts[j] += 1;
        }
    }
}

impl<R: Real> Search<'_, R> {
    /// One invocation of [`half_stencil_build`] (3 or more cells per side): the partners of
    /// `gid` in the forward half of its stencil, written to `list`; returns their count.
    #[inline(always)]
    fn build_forward(
        self,
        gid: usize,
        list: &mut [u32],
        candidates: &mut [u32; CANDIDATES + LANES],
    ) -> u32 {
        let Search {
            grid, cell_start, ..
        } = self;
        let m = grid.cells_per_side;
        let (xi, c) = self.position_and_cell(gid);
        // The forward runs' slot ranges first, so that the gathering below is one loop (a
        // closure called from several places was not inlined, and cost a fifth of the build).
        // stencil_cell's offsets 0, 1, 2 are −1, 0, +1 (3 or more cells per side).
        let (cx, cy, cz) = (c[0], c[1], c[2] as usize);
        let (x_next, y_last, y_next) = (
            stencil_cell(cx, 2, grid),
            stencil_cell(cy, 0, grid),
            stencil_cell(cy, 2, grid),
        );
        let mut bounds = [(0u32, 0u32); 10];
        let mut used = 0;
        let (runs, used_runs) = z_runs(c[2], grid);
        for (rx, ry) in [
            (x_next, y_last),
            (x_next, cy),
            (x_next, y_next),
            (cx, y_next),
        ] {
            let row = ((rx * m + ry) * m) as usize;
            for &(first, end) in &runs[..used_runs] {
                bounds[used] = (
                    cell_start[row + first as usize],
                    cell_start[row + end as usize],
                );
                used += 1;
            }
        }
        // The own row: the later slots of the own cell, then cell z + 1 (wrapping to 0).
        let own = ((cx * m + cy) * m) as usize;
        let after = gid as u32 + 1;
        if cz + 1 < m as usize {
            bounds[used] = (after, cell_start[own + cz + 2]);
            used += 1;
        } else {
            bounds[used] = (after, cell_start[own + cz + 1]);
            bounds[used + 1] = (cell_start[own], cell_start[own + 1]);
            used += 2;
        }
        // Gathered and tested as in `build_one`.
        let mut count = 0u32;
        let mut gathered = 0usize;
        for &run in &bounds[..used] {
            self.gather_run(xi, gid, run, candidates, &mut gathered, list, &mut count);
        }
        self.test_candidates(xi, gid, candidates, gathered, list, &mut count);
        count
    }
}
