// cell_rank.wgsl: cell binning, the deterministic slot (mirror of src/dem/cpu/mirror/cell_rank.rs).
//
// cell_count's slot of a particle in its cell is the value its atomicAdd returned, so the order
// within a cell is the order in which the atomics landed, which no GPU promises. This pass, run
// after a first cell_scatter, replaces each particle's slot by its rank of index within its cell:
// the number of particles of the same cell with a lower index (the cell's run of the sorted
// index holds exactly the cell's particles, in whatever order). A second cell_scatter with these
// slots gives the sorted index in increasing index within each cell, the order dem-cpu's serial
// cell_count gives, so binning, lists and force sums are the same on every run and every
// conforming GPU. A cell holds a few particles, so the O(count²) work per cell is small.
// Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&cell_of), arrayLength(&cell_slot)));
    if i >= n {
        return;
    }
    let c = min(cell_of[i], arrayLength(&cell_start) - 2u);
    let first = cell_start[c];
    let end = min(cell_start[c + 1u], arrayLength(&sorted_index));
    var rank = 0u;
    for (var s = first; s < end; s = s + 1u) {
        rank = rank + select(0u, 1u, sorted_index[s] < i);
    }
    cell_slot[i] = rank;
}
