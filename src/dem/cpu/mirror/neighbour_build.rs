//! Verlet neighbour lists: each particle lists every other particle within d + skin, searching
//! the cells of its stencil (mirror of `shaders/neighbour_build.wgsl`).
//!
//! The lists are full (each pair appears in both particles' lists) so that the force pass can sum
//! each particle's force from its own list without atomics on floats. A list holds at most
//! `max_neighbours` entries; the true count is written anyway, so the host sees an overflow (a
//! count above the capacity), grows the capacity to fit and rebuilds, instead of losing pairs.
//! Each invocation also records its particle's position at the build (for checks) and zeroes its
//! displacement, which `kick_drift` accumulates to trigger the next rebuild.
//!
//! [`neighbour_build`] is the GPU kernel's mirror (tests compare the two); the engine builds with
//! [`crate::dem::cpu::fast::half_stencil_build()`], which finds the same pairs from half the search and lists them in
//! another order (tested against both the mirror and the all-pairs control).

use rayon::prelude::*;

use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, minimum_image3, minimum_image3_general, sub3, Real, Vec4};

use super::cell_count::cell_coordinate;
use crate::dem::cpu::fast::Simd;

/// Build every particle's list (one invocation per particle).
///
/// Positions are in cell order (see [`super::reorder`]): the particles of cell c are the slots
/// `cell_start[c] .. cell_start[c + 1]`.
///
/// Bindings in order: grid, sim, positions (read, cell-sorted), cell starts (read), neighbour counts (write: the true count, possibly above capacity), neighbours (write,
/// `max_neighbours` per particle), positions at build (write), displacements since the build
/// (write: zeroed).
#[expect(clippy::too_many_arguments, reason = "mirrors the WGSL bindings")]
pub fn neighbour_build<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    cell_start: &[u32],
    neighbour_count: &mut [u32],
    neighbours: &mut [u32],
    position_at_build: &mut [Vec4<R>],
    displacement: &mut [Vec4<R>],
    simd: Simd,
) {
    let search = Search {
        grid,
        sim,
        positions,
        cell_start,
        simd,
    };
    let lists = Lists {
        neighbour_count,
        neighbours,
        position_at_build,
        displacement,
    };
    lists.fill(search, Search::build_one);
}

/// The per-particle outputs of a build: counts, lists, positions at build, displacements.
pub(in crate::dem::cpu) struct Lists<'a, R> {
    pub(in crate::dem::cpu) neighbour_count: &'a mut [u32],
    pub(in crate::dem::cpu) neighbours: &'a mut [u32],
    pub(in crate::dem::cpu) position_at_build: &'a mut [Vec4<R>],
    pub(in crate::dem::cpu) displacement: &'a mut [Vec4<R>],
}

impl<R: Real> Lists<'_, R> {
    /// Run `build_one` (a [`Search`] method: particle, its list, the candidate scratch → count)
    /// for every particle, one workgroup per rayon task, and record each particle's position at
    /// the build and zero its displacement.
    #[inline(always)]
    pub(in crate::dem::cpu) fn fill<'s>(
        self,
        search: Search<'s, R>,
        build_one: impl Fn(Search<'s, R>, usize, &mut [u32], &mut [u32; CANDIDATES + LANES]) -> u32
            + Sync,
    ) {
        let n = search.grid.n as usize;
        let cap = search.grid.max_neighbours as usize;
        self.neighbour_count[..n]
            .par_chunks_mut(WORKGROUP_SIZE)
            .zip(self.neighbours[..n * cap].par_chunks_mut(WORKGROUP_SIZE * cap))
            .zip(self.position_at_build[..n].par_chunks_mut(WORKGROUP_SIZE))
            .zip(self.displacement[..n].par_chunks_mut(WORKGROUP_SIZE))
            .enumerate()
            .for_each(|(workgroup, (((count_wg, list_wg), build_wg), moved_wg))| {
                let mut candidates = [0u32; CANDIDATES + LANES];
                for local in 0..count_wg.len() {
                    let gid = workgroup * WORKGROUP_SIZE + local;
                    let list = &mut list_wg[local * cap..(local + 1) * cap];
                    count_wg[local] = build_one(search, gid, list, &mut candidates);
                    build_wg[local] = search.positions[gid];
                    moved_wg[local] = [R::ZERO; 4];
                }
            });
    }
}

/// Periodic cell coordinate (c + stencil_start + o) mod m for c < m, o < 3, without a division
/// (the value is below 3m; two `u32` divisions per stencil cell made rebuilds cost four times
/// more, measured).
#[inline(always)]
pub(in crate::dem::cpu) fn stencil_cell(c: u32, o: u32, grid: &GridParams) -> u32 {
    let m = grid.cells_per_side;
    let mut v = c + grid.stencil_start + o;
    if v >= m {
        v -= m;
    }
    if v >= m {
        v -= m;
    }
    v
}

/// The z cells of the stencil as at most two runs of consecutive cells [first, end): cells that are
/// consecutive in z are consecutive in the sorted index, so one slot range covers a run. Three
/// single cells per row cost 27 cell visits per particle; in a dilute gas (0.16 particles per
/// cell at φ = 0.05) those visits, not the pairs, were the build's cost.
/// Also returns how many of the two are used: the second only where the stencil wraps around
/// the z faces (2 in m particles), and visiting an empty second run in every row had been a
/// third of a build's run visits.
#[inline(always)]
pub(in crate::dem::cpu) fn z_runs(cz: u32, grid: &GridParams) -> ([(u32, u32); 2], usize) {
    let m = grid.cells_per_side;
    if grid.stencil_width < 3 {
        ([(0, m), (0, 0)], 1)
    } else if cz == 0 {
        ([(0, 2), (m - 1, m)], 2)
    } else if cz == m - 1 {
        ([(m - 2, m), (0, 1)], 2)
    } else {
        ([(cz - 1, cz + 2), (0, 0)], 1)
    }
}

/// Longest stencil run whose slots are gathered without a branch (see [`Search::build_one`]).
const RUN_CHUNK: usize = 8;
/// Room for the gathered candidates: 18 runs (9 rows of at most two z runs) of RUN_CHUNK.
pub(in crate::dem::cpu) const CANDIDATES: usize = 18 * RUN_CHUNK;
/// Lanes of the vector candidate test: the candidate array has this many slots of room past its
/// last run for the padding.
pub(in crate::dem::cpu) const LANES: usize = 4;

/// What every invocation reads: the bindings of [`neighbour_build`] that are read-only.
#[derive(Clone, Copy)]
pub(in crate::dem::cpu) struct Search<'a, R> {
    pub(in crate::dem::cpu) grid: &'a GridParams,
    pub(in crate::dem::cpu) sim: &'a SimParams<R>,
    /// Cell-sorted positions.
    pub(in crate::dem::cpu) positions: &'a [Vec4<R>],
    pub(in crate::dem::cpu) cell_start: &'a [u32],
    /// Read only on x86-64, where there is an AVX2 variant to choose.
    #[cfg_attr(
        not(target_arch = "x86_64"),
        expect(dead_code, reason = "only x86-64 has a variant to choose")
    )]
    pub(in crate::dem::cpu) simd: Simd,
}

impl<R: Real> Search<'_, R> {
    /// One invocation: scan the stencil cells of particle `gid`, write its list, return its count.
    #[inline(always)]
    pub(in crate::dem::cpu) fn build_one(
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
        let mut count = 0u32;
        // The candidates are gathered first and tested in one loop: a stencil run holds 0–2
        // particles in a dilute gas, so a loop per run exited unpredictably nine times per particle
        // (most of a build at φ = 0.05); see `gather_run`. The lists are the same, in the same
        // order.
        let mut gathered = 0usize;
        let (runs, used_runs) = z_runs(c[2], grid);
        let runs = &runs[..used_runs];
        for ox in 0..grid.stencil_width {
            let cx = stencil_cell(c[0], ox, grid);
            for oy in 0..grid.stencil_width {
                let cy = stencil_cell(c[1], oy, grid);
                let row = (cx * m + cy) * m;
                for &(first, end) in runs {
                    let start = cell_start[(row + first) as usize];
                    let stop = cell_start[(row + end) as usize];
                    self.gather_run(
                        xi,
                        gid,
                        (start, stop),
                        candidates,
                        &mut gathered,
                        list,
                        &mut count,
                    );
                }
            }
        }
        self.test_candidates(xi, gid, candidates, gathered, list, &mut count);
        count
    }

    /// Particle `gid`'s position and cell coordinates.
    #[inline(always)]
    pub(in crate::dem::cpu) fn position_and_cell(self, gid: usize) -> (Vec4<R>, [u32; 3]) {
        let (sim, m) = (self.sim, self.grid.cells_per_side);
        let xi = self.positions[gid];
        let c = [
            cell_coordinate(xi[0], sim.inv_cell_side, m),
            cell_coordinate(xi[1], sim.inv_cell_side, m),
            cell_coordinate(xi[2], sim.inv_cell_side, m),
        ];
        (xi, c)
    }

    /// Add the slots `start..stop` of one stencil run to `candidates[..gathered]`. A run of up
    /// to RUN_CHUNK slots is written as RUN_CHUNK consecutive slot numbers without a branch and
    /// the write position moves by its length; a longer run (dense gases, tiny boxes) first has
    /// the gathered ones tested, then is tested itself in pieces of at most CANDIDATES.
    #[expect(
        clippy::too_many_arguments,
        reason = "the build's state, kept in registers"
    )]
    #[inline(always)]
    pub(in crate::dem::cpu) fn gather_run(
        self,
        xi: Vec4<R>,
        gid: usize,
        (start, stop): (u32, u32),
        candidates: &mut [u32; CANDIDATES + LANES],
        gathered: &mut usize,
        list: &mut [u32],
        count: &mut u32,
    ) {
        let len = (stop - start) as usize;
        if len <= RUN_CHUNK && *gathered + RUN_CHUNK <= CANDIDATES {
            for (k, slot) in candidates[*gathered..*gathered + RUN_CHUNK]
                .iter_mut()
                .enumerate()
            {
                *slot = start + k as u32;
            }
            *gathered += len;
            return;
        }
        self.test_candidates(xi, gid, candidates, *gathered, list, count);
        *gathered = 0;
        for piece_start in (start..stop).step_by(CANDIDATES) {
            let piece = piece_start..stop.min(piece_start + CANDIDATES as u32);
            let len = piece.len();
            for (slot, j) in candidates.iter_mut().zip(piece) {
                *slot = j;
            }
            self.test_candidates(xi, gid, candidates, len, list, count);
        }
    }

    /// Test `candidates[..gathered]` against particle `gid` at `xi` and append the partners to
    /// `list`, in order. The append is branch-free: each candidate is written at the next place (the
    /// last one once full, which only an overflow reaches, and an overflow rebuilds every list) and
    /// counted if it is a partner; about one candidate in twenty is, and the branch this replaced was
    /// mispredicted often enough to matter (the build went from about 190 to 145 ns per particle at
    /// N = 19 652, φ = 0.15, one thread). In f64 on an AVX2 CPU four candidates are tested at once: their
    /// positions are transposed into x, y and z vectors, folded to the nearest image with compares
    /// and blends instead of branches, with the same arithmetic in the same order as the scalar test
    /// (so the same lists): the scalar test, about 45 instructions and six branches per candidate,
    /// was most of a build.
    #[inline(always)]
    pub(in crate::dem::cpu) fn test_candidates(
        self,
        xi: Vec4<R>,
        gid: usize,
        candidates: &mut [u32; CANDIDATES + LANES],
        gathered: usize,
        list: &mut [u32],
        count: &mut u32,
    ) {
        let Search { sim, positions, .. } = self;
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx2 {
            use crate::dem::cpu::fast::avx2::is;
            use bytemuck::{cast, cast_ref, cast_slice};
            // Pad to whole vectors with the particle itself, which is never its own partner.
            let padded = gathered.div_ceil(LANES) * LANES;
            candidates[gathered..padded].fill(gid as u32);
            let four = &candidates[..padded];
            // R is f64 or f32 (`is`): the casts change the type's name only (bytemuck checks
            // the sizes).
            // SAFETY (both): `Simd::Avx2` is only detected on a CPU with AVX2.
            if is::<R, f64>() {
                let (x, p, xi) = (
                    cast_slice(positions),
                    cast_ref(sim),
                    cast::<_, Vec4<f64>>(xi),
                );
                unsafe { test_candidates_avx2(xi, gid as u32, p, x, four, list, count) };
                return;
            }
            if is::<R, f32>() {
                let (x, p, xi) = (
                    cast_slice(positions),
                    cast_ref(sim),
                    cast::<_, Vec4<f32>>(xi),
                );
                unsafe { test_candidates_avx2(xi, gid as u32, p, x, four, list, count) };
                return;
            }
        }
        let last = list.len() - 1;
        for &j in &candidates[..gathered] {
            let r = minimum_image3(
                sub3(xi, positions[j as usize]),
                sim.box_length,
                sim.half_box_length,
            );
            let partner = (dot3(r, r) < sim.list_radius_sq) & (j as usize != gid);
            list[(*count as usize).min(last)] = j;
            *count += u32::from(partner);
        }
    }
}

/// [`Search::test_candidates`] in f64 or f32, four candidates at a time; `candidates.len()` is a multiple of
/// four.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn test_candidates_avx2<L: crate::dem::cpu::fast::avx2::Lanes>(
    xi: Vec4<L>,
    gid: u32,
    sim: &SimParams<L>,
    positions: &[Vec4<L>],
    candidates: &[u32],
    list: &mut [u32],
    count: &mut u32,
) {
    use crate::dem::cpu::fast::avx2::{below, equal_to, Columns, Fold};
    let last = list.len() - 1;
    let fold = Fold::new(sim.box_length, sim.half_box_length);
    let me = Columns::splat(xi);
    let mut n = *count;
    for four in candidates.chunks_exact(4) {
        let four: &[u32; 4] = four.try_into().expect("four");
        let them = Columns::of(four.map(|j| &positions[j as usize]));
        let near = below::<L>(fold.squared_distance(me, them), sim.list_radius_sq);
        let partners = near & !equal_to(four, gid);
        for (k, &j) in four.iter().enumerate() {
            list[(n as usize).min(last)] = j;
            n += (partners >> k) & 1;
        }
    }
    *count = n;
}

/// The slow control: every pair within d + skin by an O(N²) search with the general nearest
/// image, as sorted lists.
pub fn all_pairs_lists<R: Real>(sim: &SimParams<R>, positions: &[Vec4<R>]) -> Vec<Vec<u32>> {
    let n = positions.len();
    let mut lists = vec![Vec::new(); n];
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let r = minimum_image3_general(sub3(positions[i], positions[j]), sim.box_length);
            if dot3(r, r) < sim.list_radius_sq {
                lists[i].push(j as u32);
            }
        }
    }
    lists
}
