// force_kick_drift.wgsl: contact_forces, the step's second kick and the next step's kick_drift in
// one pass over a particle. It has no CPU mirror file: dem-cpu's fused pass
// (src/dem/cpu/fast/packed_step.rs) does the same step by another algorithm, and this kernel is
// tested against the unfused kernels contact_forces.wgsl, kick.wgsl and kick_drift.wgsl, which
// stay the kernel-by-kernel mirror of dem-cpu and the slow control.
//
// One invocation takes one particle i at x_n, v_{n−½} (after the drift and any rebuild of step n):
// 1. F_n from its own list, exactly as contact_forces.wgsl (the same loop, include/contact_list.wgsl,
//    and the pair arithmetic in one place, common.wgsl's add_contact; the test
//    `fused_steps_equal_unfused_steps` compares the paths), with the contact count, the new
//    collisions and the deepest overlap;
// 2. v_n = v_{n−½} + F_n·dt/2 (kick.wgsl's arithmetic);
// 3. with DRIFT (the default): v_{n+½} = v_n + F_n·dt/2, x_{n+1} = wrap(x_n + v_{n+½}·dt) and
//    the rebuild flag, as kick_drift.wgsl.
// Neighbours read x_j and v_j while others move, so the new x and v go to a second pair of
// buffers (`positions_out`, `velocities_out`): the host alternates two bind groups.
//
// The rebuild decision: a particle more than half the skin from its position at the build
// (common.wgsl's moved_past_half_skin; the list length comes with that position, in w, so one
// load serves both) raises the flag stats[3], as kick_drift.wgsl does, and the next step's rebuild_test turns it into the
// rebuild's indirect arguments. (The drift kernels once wrote those arguments themselves, one
// dispatch fewer per step, but on llvmpipe the code of a branch runs masked for every 8-lane
// slice whether or not a lane takes it, and the argument writes and clears, with their loops,
// cost more than the dispatch from N ≈ 2 000 up: BENCHMARKS.md, dem-gpu.)
//
// What the fast path (DRIFT) leaves out, because nobody reads it before it is written again:
// the forces (only the kick after a check needs F_n, and that step runs with DRIFT = false),
// the contact counts (read by the reduction only, after a DRIFT = false step) and the running
// displacements (read by no kernel; kick_drift.wgsl writes them for its test). The new
// collisions and the deepest overlap ride in the w components of v and x (0 everywhere else)
// until the step before the check adds them to their buffers: on llvmpipe each buffer access of
// a non-uniform index is a loop over the 8 lanes of a slice with a bounds check, run masked even
// where no lane takes its branch, and most particles touch no contact most steps. Every other
// kernel reads x and v as .xyz, and the w components are 0 again from the step before the check
// on (reductions, rescale, the host's reads). Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

// Pipeline constant. true: force, both kicks and the drift (the steps between checks). false:
// stop after the first kick, v_n (a check follows, which reduces and rescales v_n): forces and
// contacts are written, x_n is copied to positions_out unchanged.
override DRIFT: bool = true;

// position_at_build is neighbour_build's positions at the build, the list length in w
// (neighbour_count's value).
#bindings

#include "list_layout.wgsl"
#include "contact_list.wgsl"

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let i = global_index(inv, WG_SIZE);
    // Bounds guard: never past the buffers, whatever grid.n says (the outputs are as long as the
    // inputs: the host binds two buffers of one size).
    let n = min(
        grid.n * grid.replicas,
        min(min(arrayLength(&positions), arrayLength(&positions_out)),
            min(arrayLength(&velocities_out), arrayLength(&position_at_build))),
    );
    if i >= n {
        return;
    }
    // 1. The force, as contact_forces.wgsl.
    let at_build = position_at_build[i];
    let count = min(u32(at_build.w), grid.max_neighbours);
    let xi4 = positions[i];
    let vi4 = velocities[i];
    let xi = xi4.xyz;
    let vi = vi4.xyz;
    let sums = list_contact_sums(i, count, n, xi, vi);
    // The new collisions and the deepest overlap since the last check, carried in the w
    // components of v and x (unused otherwise) from one DRIFT step to the next, then added to
    // the buffers by the step before the check (DRIFT = false): the same integer sum and the
    // same maximum as updating the buffers every step, without the four (masked) accesses.
    // max(m, 0) = m for the maximum m ≥ 0 that the reduction resets to 0.
    let carried_collisions = vi4.w + real(sums.new_collisions);
    let carried_overlap = max(xi4.w, sums.deepest);
    // 2. v_n, as kick.wgsl (the force in a register is the value it would store and read back).
    var v = vi + sim.half_dt * sums.force;
    if !DRIFT {
        forces[i] = vec4<real>(sums.force, real(0.0));
        contacts[i] = sums.in_contact;
        collisions[i] = collisions[i] + u32(carried_collisions);
        max_overlap[i] = max(max_overlap[i], carried_overlap);
        velocities_out[i] = vec4<real>(v, real(0.0));
        positions_out[i] = vec4<real>(xi, real(0.0));
        return;
    }
    // 3. v_{n+½}, x_{n+1}, the displacement and the rebuild decision, as kick_drift.wgsl.
    v = v + sim.half_dt * sums.force;
    velocities_out[i] = vec4<real>(v, carried_collisions);
    let x = xi + sim.dt * v;
    let l = sim.box_length;
    let wrapped = vec3<real>(wrap1(x.x, l), wrap1(x.y, l), wrap1(x.z, l));
    positions_out[i] = vec4<real>(wrapped, carried_overlap);
    if moved_past_half_skin(wrapped, at_build.xyz, sim) {
        atomicOr(&stats[3], 1u);
    }
}
