// contact_forces.wgsl: contact forces, contacts and new collisions (mirror of
// src/dem/cpu/contact_forces.rs and of the law in src/dem/contact_law.rs).
//
// One invocation takes one particle and sums the linear spring-dashpot forces of its own list,
// F = (k δ + γ m_eff δ̇) n̂, unclamped, no float atomics. It counts its contacts, adds its new
// collisions (a pair overlapping now whose separation before the drift, r − v_rel·dt, did not) to
// its running count, and keeps the largest overlap since the last reduction. Needs common.wgsl
// prepended.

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
    let list_start = i * cap;
    let list_end = min(list_start + count, arrayLength(&neighbours));
    let xi = positions[i].xyz;
    let vi = velocities[i].xyz;
    let d = sim.diameter;
    let d2 = d * d;
    var force = vec3<real>(real(0.0));
    var in_contact = 0u;
    var new_collisions = 0u;
    var deepest = real(0.0);
    for (var s = list_start; s < list_end; s = s + 1u) {
        let j = min(neighbours[s], n - 1u);
        let r = minimum_image(xi - positions[j].xyz, sim.box_length, sim.half_box_length);
        let dist2 = dot(r, r);
        if dist2 >= d2 {
            continue;
        }
        let v_rel = vi - velocities[j].xyz;
        let dist = sqrt(dist2);
        let n_hat = r * (real(1.0) / dist);
        let delta = d - dist;
        let delta_dot = -dot(n_hat, v_rel);
        let f = sim.k * delta + sim.gamma_m_eff * delta_dot;
        force = force + f * n_hat;
        in_contact = in_contact + 1u;
        deepest = max(deepest, delta);
        // Separation before the drift (|r| < d ≪ L/2, so no new image).
        let r_prev = r - v_rel * sim.dt;
        if dot(r_prev, r_prev) >= d2 {
            new_collisions = new_collisions + 1u;
        }
    }
    forces[i] = vec4<real>(force, real(0.0));
    contacts[i] = in_contact;
    collisions[i] = collisions[i] + new_collisions;
    max_overlap[i] = max(max_overlap[i], deepest);
}
