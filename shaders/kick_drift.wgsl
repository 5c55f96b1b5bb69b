// kick_drift.wgsl: first half of a velocity-Verlet step (mirror of
// src/dem/cpu/mirror/kick_drift.rs).
//
// One invocation takes one particle: v_{n+½} = v_n + F_n·dt/2 (m = 1), x_{n+1} = wrap(x_n +
// v_{n+½}·dt) into [0, L)³, and the displacement since the last list build (Σ v·dt, unwrapped)
// with its square. A new position more than half the skin from the position at the last build
// (common.wgsl's moved_past_half_skin: the same displacement up to round-off) raises the rebuild
// flag stats[3] (atomicOr on a u32, rarely taken: at most once per particle per list lifetime),
// which rebuild_test turns into the rebuild's dispatch arguments. (A tree max-reduction of the squared
// displacements every step, as dem-cpu does, cost more than kick_drift, contact_forces and kick
// together on lavapipe: 1.1 ms of 2 ms per step at N = 20 000, for a yes/no answer.) Needs
// common.wgsl prepended.

const WG_SIZE: u32 = 256u;

// Pipeline constant: first finish the previous step's second kick, v_n = v_{n−½} + F_n·dt/2 (the
// work of kick.wgsl, the same arithmetic), in the same pass over the particle. The host records
// this variant for every step not followed by a check or the end of a submit, so those steps
// need no kick dispatch and no second pass over forces and velocities.
override KICK_FIRST: bool = false;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(
        grid.n * grid.replicas,
        min(min(arrayLength(&velocities), arrayLength(&displacement_sq)),
            arrayLength(&position_at_build)),
    );
    if i >= n {
        return;
    }
    let f = forces[i].xyz;
    var v = velocities[i].xyz;
    if KICK_FIRST {
        v = v + sim.half_dt * f;
    }
    v = v + sim.half_dt * f;
    velocities[i] = vec4<real>(v, real(0.0));
    let x = positions[i].xyz + sim.dt * v;
    let l = sim.box_length;
    let wrapped = vec3<real>(wrap1(x.x, l), wrap1(x.y, l), wrap1(x.z, l));
    positions[i] = vec4<real>(wrapped, real(0.0));
    // The running displacement and its square, dem-cpu's (its test compares them); the
    // decision is common.wgsl's, from the position at the build, as force_kick_drift's.
    let b = displacement[i].xyz + sim.dt * v;
    displacement[i] = vec4<real>(b, real(0.0));
    displacement_sq[i] = dot(b, b);
    if moved_past_half_skin(wrapped, position_at_build[i].xyz, sim) {
        atomicOr(&stats[3], 1u);
    }
}
