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

const WG_SIZE: u32 = 64u;

@group(0) @binding(0) var<storage, read> reduction_u32: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read> goal: array<u32>;
@group(0) @binding(2) var<storage, read_write> gate_args: array<u32>;

var<workgroup> sh_met: u32;

@compute @workgroup_size(WG_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        // goal = (low word, high word, replicas).
        var met = 1u;
        if arrayLength(&goal) < 3u {
            met = 0u;
        } else {
            let replicas = min(goal[2], arrayLength(&reduction_u32));
            for (var r = 0u; r < replicas; r = r + 1u) {
                let c = reduction_u32[r];
                // 64-bit c.z:c.y ≥ goal[1]:goal[0].
                let reached = c.z > goal[1] || (c.z == goal[1] && c.y >= goal[0]);
                if !reached {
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
