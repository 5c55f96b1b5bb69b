// reduce_final.wgsl: later passes of the engine's reductions (mirror of
// src/dem/cpu/mirror/reduce_final.rs): partials → fewer partials, in the layout of
// reduce_particles.wgsl.
//
// Inner passes (params.flag = 0): one invocation reads one partial; one workgroup combines WG_SIZE
// of one replica's partials by a tree in workgroup memory (no float atomics) into one partial.
// The host runs them until each replica has at most WG_SIZE partials left, then the last pass
// (params.flag = 1, always run, one workgroup) combines each replica's partials into its result,
// writes the results to `out_*` (one per replica) and appends them to the history ring under one
// slot (slot = reductions recorded mod capacity, counted in stats[2]), each as (sums), (max
// overlap, rescale factor, Σ w², Σ w⁴) with a factor of 1 that rescale.wgsl overwrites when it
// runs: the host reads a whole submit's checks at once. Needs common.wgsl prepended.
//
// PER_REPLICA (the `per_replica_reduce` variant): the last pass runs one workgroup per replica
// (the host dispatches B), each combining its own replica's inputs, and leaves stats[2] alone:
// every workgroup reads the slot from it, so none may move it within the dispatch. The next
// dispatch, this file with COUNT_ONLY (the `reduce_count` pipeline), then counts the check.
// The same tree per replica, so the same bits as the serial loop.

// A power of two (the tree halves it).
const WG_SIZE: u32 = 256u;

override PER_REPLICA: bool = false;
override COUNT_ONLY: bool = false;

#bindings

#include "workgroup_tree.wgsl"

// Load input partial `index` (or zeros) into this invocation's slot of sh_*.
fn load(lid: u32, index: u32, valid: bool) {
    var sum = vec4<real>(real(0.0));
    var extra = vec4<real>(real(0.0));
    var count = vec4<u32>(0u);
    if valid {
        sum = in_real[2u * index];
        extra = in_real[2u * index + 1u];
        count = in_u32[index];
    }
    sh_sum[lid] = sum;
    sh_extra[lid] = extra;
    sh_count[lid] = count;
    workgroupBarrier();
}

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let lid = inv.lid;
    let group = workgroup_index(inv.wid, inv.nwg);
    if COUNT_ONLY {
        // After a PER_REPLICA last pass, with its bind group (any grid: only the first invocation counts).
        if group == 0u && lid == 0u {
            atomicAdd(&stats[2], 1u);
        }
        return;
    }

    // Bounds guard: never past the buffers, whatever params says.
    let available = min(arrayLength(&in_real) / 2u, arrayLength(&in_u32));
    let per_in = params.n;

    if params.flag == 0u {
        // An inner pass: replica r's ⌈n / WG⌉ workgroups each combine WG_SIZE of its n inputs.
        let per_out = (per_in + WG_SIZE - 1u) / WG_SIZE;
        let replica = group / per_out;
        let local = (group % per_out) * WG_SIZE + lid;
        let index = replica * per_in + local;
        load(lid, index, local < per_in && replica < params.replicas && index < available);
        tree(lid);
        if lid == 0u && 2u * group + 1u < arrayLength(&out_real) && group < arrayLength(&out_u32) {
            out_real[2u * group] = sh_sum[0];
            let e = sh_extra[0];
            out_real[2u * group + 1u] = vec4<real>(e.x, real(1.0), e.z, e.w);
            out_u32[group] = sh_count[0];
        }
        return;
    }

    // The last pass: each replica's inputs (n ≤ WG_SIZE per replica) combined into its result,
    // all recorded under one history slot.
    let capacity = min(arrayLength(&history_real) / 2u, arrayLength(&history_u32))
        / max(params.replicas, 1u);
    var slot = 0u;
    if lid == 0u && capacity > 0u {
        slot = atomicLoad(&stats[2]) % capacity;
    }
    if PER_REPLICA {
        // Workgroup r: replica r (the whole workgroup returns or none does).
        if group < params.replicas {
            finish_replica(lid, group, slot, capacity, available);
        }
        return;
    }
    // One workgroup: the replicas in turn.
    for (var replica = 0u; replica < params.replicas; replica = replica + 1u) {
        finish_replica(lid, replica, slot, capacity, available);
        workgroupBarrier();
    }
    if lid == 0u {
        atomicAdd(&stats[2], 1u);
    }
}

// Combine replica `replica`'s inputs into its result: written to out_* and (capacity > 0) to
// its entry under history slot `slot` (read by invocation 0, the one that writes).
fn finish_replica(lid: u32, replica: u32, slot: u32, capacity: u32, available: u32) {
    let index = replica * params.n + lid;
    load(lid, index, lid < params.n && index < available);
    tree(lid);
    if lid == 0u {
        let total_real = sh_sum[0];
        let e = sh_extra[0];
        let extra = vec4<real>(e.x, real(1.0), e.z, e.w);
        var total_u32 = sh_count[0];
        // A non-finite sum (from finite but huge terms) is reported too.
        if !is_sane(total_real.xyz, total_real.w) {
            total_u32.w = total_u32.w + 1u;
        }
        if 2u * replica + 1u < arrayLength(&out_real) && replica < arrayLength(&out_u32) {
            out_real[2u * replica] = total_real;
            out_real[2u * replica + 1u] = extra;
            out_u32[replica] = total_u32;
        }
        let entry = slot * params.replicas + replica;
        if capacity > 0u {
            history_real[2u * entry] = total_real;
            history_real[2u * entry + 1u] = extra;
            history_u32[entry] = total_u32;
        }
    }
}
