// reduce_particles.wgsl: pass 1 of the engine's reductions (mirror of
// src/dem/cpu/mirror/reduce_particles.rs): particles → one partial per workgroup.
//
// One workgroup takes a block of WG_SIZE · PER_INVOCATION particles of one replica (each replica
// has its own ⌈n / block⌉ workgroups, replica-major, so no workgroup mixes two replicas); one
// invocation accumulates PER_INVOCATION of them serially, strided by WG_SIZE (neighbouring invocations read
// neighbouring particles), then the workgroup combines its WG_SIZE accumulators by a tree in
// workgroup memory (no float atomics, the same order on every run) into
//   partials_real[2g]     = (Σ v²/2, Σ vx, Σ vy, Σ vz),
//   partials_real[2g + 1] = (max overlap, 0, Σ w², Σ w⁴),   w = v − u_ref,
//   partials_u32[g]       = (Σ contacts, Σ collisions as a 64-bit (lo, hi) pair, non-finite count:
//                            particles with a NaN, infinite or overflowing velocity, overlap or
//                            position).
// u_ref is the replica's mean velocity at the previous reduction (reduce_final's last output,
// `last_totals`, zero before the first): the moments of a2 = ⟨w⁴⟩/(5⟨w²⟩²/3) − 1 about the mean,
// in one pass (the mean moves between checks only by the round-off of the pair forces and by
// the rescale of an already near-zero mean). The invocation also resets each particle's running
// max overlap to 0. Particles past the last add nothing. reduce_final combines the partials.
//
// Why serial accumulation: a workgroup barrier on lavapipe switches between the coroutines of
// every 8-lane slice of the workgroup, so the tree's cost is per workgroup; one workgroup per
// 256 particles made the reduction cost 3.4 ms at N = 20 000 (a third of a step's kernels,
// amortised over 10 steps), one per 4096 particles ≈ 0.1 ms. On a GPU the loads stay coalesced.
// Needs common.wgsl prepended.

// A power of two (the tree halves it); the host sizes the partials by WG_SIZE · PER_INVOCATION
// particles per workgroup. dem-gpu's `wide_reduce` variant (src/dem/gpu/variants.rs) rewrites
// these two lines to 256 invocations of 4 particles, the shape for a hardware GPU.
const WG_SIZE: u32 = 64u;
// Particles each invocation accumulates serially, strided by WG_SIZE.
const PER_INVOCATION: u32 = 64u;

#bindings

#include "workgroup_tree.wgsl"

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let lid = inv.lid;
    let group = workgroup_index(inv.wid, inv.nwg);
    let block = WG_SIZE * PER_INVOCATION;
    let per_replica = (grid.n + block - 1u) / block;
    let replica = group / per_replica;
    let first = (group % per_replica) * block;
    // Bounds guard: never past the buffers, whatever grid says.
    let n = min(
        grid.n * grid.replicas,
        min(arrayLength(&velocities), min(arrayLength(&max_overlap), arrayLength(&positions))),
    );

    // The reference velocity: the previous mean, when there is a sane one.
    var u = vec3<real>(real(0.0));
    if 2u * replica < arrayLength(&last_totals) && grid.n > 0u {
        let p = last_totals[2u * replica].yzw / real(grid.n);
        if is_sane(p, real(0.0)) {
            u = p;
        }
    }

    var sum = vec4<real>(real(0.0));
    var extra = vec4<real>(real(0.0));
    var count = vec4<u32>(0u);
    for (var k = 0u; k < PER_INVOCATION; k = k + 1u) {
        let local = first + k * WG_SIZE + lid;
        let i = replica * grid.n + local;
        if local >= grid.n || i >= n {
            break;
        }
        let v = velocities[i].xyz;
        let overlap = max_overlap[i];
        let w = v - u;
        let w2 = dot(w, w);
        sum = sum + vec4<real>(real(0.5) * dot(v, v), v);
        extra = vec4<real>(max(extra.x, overlap), real(0.0), extra.z + w2, extra.w + w2 * w2);
        let c = add64(count.yz, vec2<u32>(collisions[i], 0u));
        // Positions too: a NaN position adds no force (its distance tests are false), so its
        // velocity can stay finite while the particle is lost. (w may carry counters: not read.)
        let sane = is_sane(v, overlap) && is_sane(positions[i].xyz, real(0.0));
        count = vec4<u32>(count.x + contacts[i], c, count.w + select(1u, 0u, sane));
        max_overlap[i] = real(0.0);
    }
    sh_sum[lid] = sum;
    sh_extra[lid] = extra;
    sh_count[lid] = count;
    workgroupBarrier();

    tree(lid);

    if lid == 0u && 2u * group + 1u < arrayLength(&partials_real)
        && group < arrayLength(&partials_u32) {
        partials_real[2u * group] = sh_sum[0];
        partials_real[2u * group + 1u] = sh_extra[0];
        partials_u32[group] = sh_count[0];
    }
}
