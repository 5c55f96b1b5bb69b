// rescale.wgsl: rescale the velocities to T0 with a factor computed on the device (mirror of
// src/dem/cpu/mirror/rescale.rs, and of the factor in DemCpu::check).
//
// One invocation takes one particle of replica r = i / n. Every invocation of a replica computes
// the same factor from that replica's last reduction (reduce_final's output r: Σ v²/2, Σ v):
// T = (2 KE − |P|²/N)/(3N), factor = √(T0/T) (1 when T ≤ 0), and multiplies its velocity by it.
// The replica's first invocation writes the factor into the replica's history entry, so the host can keep the cumulative factor (physical time
// and temperature) without a readback per check. Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, arrayLength(&velocities));
    let replica = min(i / grid.n, grid.replicas - 1u);
    let sums = reduction[2u * replica];
    let nr = real(grid.n);
    let p = sums.yzw;
    let t = (real(2.0) * sums.x - dot(p, p) / nr) / (real(3.0) * nr);
    var factor = real(1.0);
    if t > real(0.0) {
        factor = sqrt(sim.t0 / t);
    }
    if i < n && i % grid.n == 0u {
        // The entry reduce_final recorded last: (checks recorded − 1) mod capacity, replica r.
        let capacity = arrayLength(&history_real) / (2u * grid.replicas);
        let slot = (stats[2] + capacity - 1u) % capacity;
        history_real[2u * (slot * grid.replicas + replica) + 1u].y = factor;
    }
    if i >= n {
        return;
    }
    velocities[i] = vec4<real>(velocities[i].xyz * factor, real(0.0));
}
