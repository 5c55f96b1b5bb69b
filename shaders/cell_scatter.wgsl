// cell_scatter.wgsl: cell binning, pass 3 of the counting sort (mirror of
// src/dem/cpu/mirror/cell_scatter.rs).
//
// One invocation takes one particle and writes its index into its cell's range of the sorted
// index: sorted_index[cell_start[cell_of[i]] + cell_slot[i]] = i. Destinations are distinct (one
// slot per particle), so invocations never race. Needs common.wgsl prepended.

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
    let dest = cell_start[min(cell_of[i], arrayLength(&cell_start) - 1u)] + cell_slot[i];
    if dest < arrayLength(&sorted_index) {
        sorted_index[dest] = i;
    }
}
