// contact_forces.wgsl: contact forces, contacts and new collisions (mirror of
// src/dem/cpu/mirror/contact_forces.rs and of the law in src/dem/contact_law.rs).
//
// One invocation takes one particle and sums the linear spring-dashpot forces of its own list,
// F = (k δ + γ m_eff δ̇) n̂, unclamped, no float atomics. It counts its contacts, adds its new
// collisions (a pair overlapping now whose separation before the drift, r − v_rel·dt, did not) to
// its running count, and keeps the largest overlap since the last reduction. The pair arithmetic
// is common.wgsl's add_contact, shared with force_kick_drift.wgsl. Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<uniform> sim: SimParams;
@group(0) @binding(2) var<storage, read> positions: array<vec4<real>>;
@group(0) @binding(3) var<storage, read> velocities: array<vec4<real>>;
@group(0) @binding(4) var<storage, read> neighbour_count: array<u32>;
@group(0) @binding(5) var<storage, read> neighbours: array<u32>;
@group(0) @binding(6) var<storage, read_write> forces: array<vec4<real>>;
@group(0) @binding(7) var<storage, read_write> contacts: array<u32>;
@group(0) @binding(8) var<storage, read_write> collisions: array<u32>;
@group(0) @binding(9) var<storage, read_write> max_overlap: array<real>;

// dem-gpu's `slot_major` variant (src/dem/gpu/variants.rs): entry k of particle i's list at
// k·N + i (the entries k of neighbouring invocations side by side, coalesced across a warp)
// instead of i·cap + k (each invocation's list contiguous, what lavapipe's lanes want).
override SLOT_MAJOR: bool = false;

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = workgroup_index(wid, nwg) * WG_SIZE + lid;
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&positions), arrayLength(&forces)));
    if i >= n {
        return;
    }
    let cap = grid.max_neighbours;
    let count = min(neighbour_count[i], cap);
    // Entry k at list_start + k·stride: i·cap + k, or k·N + i with SLOT_MAJOR.
    let stride = select(1u, grid.n * grid.replicas, SLOT_MAJOR);
    let list_start = select(i * cap, i, SLOT_MAJOR);
    let list_end = min(list_start + count * stride, arrayLength(&neighbours));
    let xi = positions[i].xyz;
    let vi = velocities[i].xyz;
    let d2 = sim.diameter * sim.diameter;
    var sums = ContactSums(vec3<real>(real(0.0)), 0u, 0u, real(0.0));
    // A do-while over the list: on llvmpipe every loop iteration runs for all 8 lanes of a SIMD
    // slice, and the iteration whose test ends the loop runs its body masked; most particles
    // list 0 or 1 partners, so the test after the body saves about one body per slice.
    var s = list_start;
    loop {
        if s < list_end {
            let j = min(neighbours[s], n - 1u);
            let r = minimum_image(xi - positions[j].xyz, sim.box_length, sim.half_box_length);
            let dist2 = dot(r, r);
            // Not `dist2 < d2`: a NaN separation counts as a contact, as in dem-cpu, so that
            // it reaches the force and the NaN check.
            if !(dist2 >= d2) {
                sums = add_contact(sums, r, dist2, vi - velocities[j].xyz, sim);
            }
        }
        s = s + stride;
        if s >= list_end {
            break;
        }
    }
    forces[i] = vec4<real>(sums.force, real(0.0));
    contacts[i] = sums.in_contact;
    collisions[i] = collisions[i] + sums.new_collisions;
    max_overlap[i] = max(max_overlap[i], sums.deepest);
}
