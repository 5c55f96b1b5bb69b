// cell_count.wgsl: cell binning, pass 1 of the counting sort (mirror of src/dem/cpu/mirror/cell_count.rs).
//
// One invocation takes one particle: it finds the particle's cell (in its replica's range of
// cells) and takes the next slot in it,
// the value atomicAdd on the cell's count returns. The order of particles within a cell is
// therefore the order the atomics landed in; cell_rank.wgsl then makes it the order of index
// (tests compare this pass's slots up to order within a cell).
// The counts must be zero before (cell_scan zeroes them as it consumes them, and wgpu creates
// buffers zeroed). Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&positions), arrayLength(&cell_slot)));
    if i >= n {
        return;
    }
    // Replica r's cells are r·n_cells .. (r + 1)·n_cells.
    let local = cell_index(positions[i].xyz, sim.inv_cell_side, grid.cells_per_side);
    let c = min((i / grid.n) * grid.n_cells + local, arrayLength(&cell_counts) - 1u);
    cell_of[i] = c;
    cell_slot[i] = atomicAdd(&cell_counts[c], 1u);
}
