// contact_forces.wgsl: contact forces, contacts and new collisions (mirror of
// src/dem/cpu/mirror/contact_forces.rs and of the law in src/dem/contact_law.rs).
//
// One invocation takes one particle and sums the linear spring-dashpot forces of its own list,
// F = (k δ + γ m_eff δ̇) n̂, unclamped, no float atomics. It counts its contacts, adds its new
// collisions (a pair overlapping now whose separation before the drift, r − v_rel·dt, did not) to
// its running count, and keeps the largest overlap since the last reduction. The loop is
// include/contact_list.wgsl's and the pair arithmetic common.wgsl's add_contact, both shared
// with force_kick_drift.wgsl. Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

#include "list_layout.wgsl"
#include "contact_list.wgsl"

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&positions), arrayLength(&forces)));
    if i >= n {
        return;
    }
    let count = min(neighbour_count[i], grid.max_neighbours);
    let sums = list_contact_sums(i, count, n, positions[i].xyz, velocities[i].xyz);
    forces[i] = vec4<real>(sums.force, real(0.0));
    contacts[i] = sums.in_contact;
    collisions[i] = collisions[i] + sums.new_collisions;
    max_overlap[i] = max(max_overlap[i], sums.deepest);
}
