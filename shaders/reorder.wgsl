// reorder.wgsl: the spatial sort at each neighbour-list build (mirror of src/dem/cpu/mirror/reorder.rs):
// every per-particle buffer is gathered into cell order, so that particles close in space are
// close in memory.
//
// One invocation takes one destination slot k and copies slot index[k] of each source buffer to
// slot k of each destination. The host dispatches it twice per build: front → back with the
// sorted index, then back → front with the identity index. (dem-cpu swaps the front and back
// buffers instead; here the decision to rebuild is taken on the device, and bind groups cannot be
// swapped conditionally, so the second gather copies back.) Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let k = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&index), arrayLength(&src_positions)));
    if k >= n {
        return;
    }
    let j = min(index[k], n - 1u);
    dst_positions[k] = src_positions[j];
    dst_velocities[k] = src_velocities[j];
    dst_forces[k] = src_forces[j];
    dst_collisions[k] = src_collisions[j];
    dst_max_overlap[k] = src_max_overlap[j];
    dst_particle_id[k] = src_particle_id[j];
}
