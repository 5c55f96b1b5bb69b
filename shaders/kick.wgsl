// kick.wgsl: second half of a velocity-Verlet step (mirror of src/dem/cpu/mirror/kick.rs).
//
// One invocation takes one particle: v_{n+1} = v_{n+½} + F_{n+1}·dt/2 (m = 1). Needs common.wgsl
// prepended.

const WG_SIZE: u32 = 256u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&velocities), arrayLength(&forces)));
    if i >= n {
        return;
    }
    velocities[i] = vec4<real>(velocities[i].xyz + sim.half_dt * forces[i].xyz, real(0.0));
}
