// cpp_gate.wgsl: the stop of DemGpu::advance_to_cpp, taken on the device (dem-cpu takes it on the
// host, in DemCpu::advance_to_cpp, after each block of check_every steps; so did dem-gpu, one
// submit per check).
//
// One workgroup (the host dispatches exactly one), recorded after each check of a submit that
// advances to a cpp goal. Invocation 0 compares each replica's collision count in the reduction
// just made (reduce_final's output, u32 part: contacts, collisions low and high word, NaN count)
// with the goal `goal` = (low, high): the least count at which the host's test cpp ≥ goal holds.
// When every replica has reached it, every invocation zeroes its share of `gate_args`, the
// indirect arguments of every later per-particle, reduction and rescale dispatch of the submit
// (and force_kick_drift then writes no rebuild arguments, so the rebuild dispatches stay empty
// too): the rest of the submit does nothing, and the host replays only the checks that ran
// (reduce_final counts them in stats[2]). Needs common.wgsl prepended.
//
// PER_REPLICA (the `per_replica_reduce` variant): invocation i judges replicas i, i + WG_SIZE, …
// and flags a replica short of the goal in workgroup memory, instead of invocation 0 judging
// them in turn. Either way the B results were written by the previous dispatch (reduce_final's
// last pass, one or B workgroups), which the kernel boundary orders before this one.

const WG_SIZE: u32 = 64u;

override PER_REPLICA: bool = false;

#bindings

var<workgroup> sh_met: u32;
var<workgroup> sh_short: atomic<u32>;

// Replica r's collision count in the reduction has reached the goal: 64-bit c.z:c.y ≥
// goal[1]:goal[0].
fn reached(r: u32) -> bool {
    let c = reduction_u32[r];
    return c.z > goal[1] || (c.z == goal[1] && c.y >= goal[0]);
}

// The replicas the goal and the reduction both cover (goal = (low word, high word, replicas)).
fn replica_count() -> u32 {
    return min(goal[2], arrayLength(&reduction_u32));
}

@compute @workgroup_size(WG_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    let valid = arrayLength(&goal) >= 3u;
    if PER_REPLICA {
        if lid == 0u {
            atomicStore(&sh_short, 0u);
        }
        workgroupBarrier();
        if valid {
            for (var r = lid; r < replica_count(); r = r + WG_SIZE) {
                if !reached(r) {
                    atomicOr(&sh_short, 1u);
                }
            }
        }
        workgroupBarrier();
        if lid == 0u {
            sh_met = select(0u, 1u, valid && atomicLoad(&sh_short) == 0u);
        }
    } else if lid == 0u {
        var met = select(0u, 1u, valid);
        if valid {
            for (var r = 0u; r < replica_count(); r = r + 1u) {
                if !reached(r) {
                    met = 0u;
                }
            }
        }
        sh_met = met;
    }
    let met = workgroupUniformLoad(&sh_met) != 0u;
    if !met {
        return;
    }
    for (var k = lid; k < arrayLength(&gate_args); k = k + WG_SIZE) {
        gate_args[k] = 0u;
    }
}
