// neighbour_build.wgsl: Verlet neighbour lists (mirror of src/dem/cpu/mirror/neighbour_build.rs).
//
// One invocation takes one particle (positions in cell order: the particles of cell c are the
// slots cell_start[c] .. cell_start[c + 1]) and lists every other particle within d + skin,
// searching the stencil cells, each row of z cells as at most two runs of consecutive cells. The
// lists are full (each pair in both lists), so contact_forces sums a particle's force from its own
// list without float atomics. At most max_neighbours entries are written; the true count is
// stored anyway, and its largest value goes to stats[0] (atomicMax): the overflow flag the host
// reads. The invocation also records its position at the build (with the count in w) and zeroes
// its displacement.
// Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

// (c + stencil_start + o) mod m for c < m, o < 3, without a division.
fn stencil_cell(c: u32, o: u32) -> u32 {
    let m = grid.cells_per_side;
    var v = c + grid.stencil_start + o;
    if v >= m {
        v = v - m;
    }
    if v >= m {
        v = v - m;
    }
    return v;
}

#include "list_layout.wgsl"

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&positions), arrayLength(&neighbour_count)));
    if i >= n {
        return;
    }
    let m = grid.cells_per_side;
    let cap = grid.max_neighbours;
    // Entry k at list_start + k·stride: i·cap + k, or k·N + i with SLOT_MAJOR (`count < cap`
    // keeps either inside the list).
    let stride = list_stride();
    let list_start = list_first(i);
    let list_end = select(min((i + 1u) * cap, arrayLength(&neighbours)),
                          arrayLength(&neighbours), SLOT_MAJOR);
    let xi = positions[i].xyz;
    let cx = cell_coordinate(xi.x, sim.inv_cell_side, m);
    let cy = cell_coordinate(xi.y, sim.inv_cell_side, m);
    let cz = cell_coordinate(xi.z, sim.inv_cell_side, m);
    // The z cells of the stencil as two runs [first, end) (see dem-cpu's z_runs).
    var runs = array<vec2<u32>, 2>(vec2<u32>(cz - 1u, cz + 2u), vec2<u32>(0u, 0u));
    if grid.stencil_width < 3u {
        runs = array<vec2<u32>, 2>(vec2<u32>(0u, m), vec2<u32>(0u, 0u));
    } else if cz == 0u {
        runs = array<vec2<u32>, 2>(vec2<u32>(0u, 2u), vec2<u32>(m - 1u, m));
    } else if cz == m - 1u {
        runs = array<vec2<u32>, 2>(vec2<u32>(m - 2u, m), vec2<u32>(0u, 1u));
    }
    let last_cell = arrayLength(&cell_start) - 1u;
    let replica_cells = (i / grid.n) * grid.n_cells;
    var count = 0u;
    for (var ox = 0u; ox < grid.stencil_width; ox = ox + 1u) {
        let sx = stencil_cell(cx, ox);
        for (var oy = 0u; oy < grid.stencil_width; oy = oy + 1u) {
            // Cells of this particle's replica only (replica-major cells, so a replica's
            // particles are slots r·n .. (r + 1)·n after the sort).
            let row = replica_cells + (sx * m + stencil_cell(cy, oy)) * m;
            for (var r = 0u; r < 2u; r = r + 1u) {
                let first = cell_start[min(row + runs[r].x, last_cell)];
                let end = cell_start[min(row + runs[r].y, last_cell)];
                for (var j = first; j < end; j = j + 1u) {
                    if j == i {
                        continue;
                    }
                    let d = minimum_image(xi - positions[j].xyz, sim.box_length,
                                          sim.half_box_length);
                    if dot(d, d) < sim.list_radius_sq {
                        let slot = list_start + count * stride;
                        if count < cap && slot < list_end {
                            neighbours[slot] = j;
                        }
                        count = count + 1u;
                    }
                }
            }
        }
    }
    neighbour_count[i] = count;
    // A plain load first: the line is shared read-only until a count beats the maximum, so the
    // invocations do not all serialise on one atomic (the same maximum as an unconditional
    // atomicMax).
    if count > atomicLoad(&stats[0]) {
        atomicMax(&stats[0], count);
    }
    // The position at the build, with the true count in w: the drift kernels decide the next
    // rebuild from x − x_build, and force_kick_drift takes its list length from the same load
    // (on llvmpipe each storage access costs about as much per particle as the arithmetic of a
    // step: BENCHMARKS.md, dem-gpu). Exact in f32 up to 2^24 entries.
    position_at_build[i] = vec4<real>(xi, real(count));
    displacement[i] = vec4<real>(real(0.0));
}
