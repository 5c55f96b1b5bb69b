// rebuild_test.wgsl: the neighbour-list rebuild decision, taken on the device (DESIGN §4: rebuild
// when the largest displacement since the last build exceeds half the skin; dem-cpu takes the
// same decision on the host in DemCpu::step, from reduce_max_displacement).
//
// One workgroup (the host dispatches exactly one). Invocation 0 takes the rebuild flag that
// kick_drift raised (stats[3], set when any squared displacement exceeds (skin/2)²), clears it,
// and counts the rebuild in stats[1]. Then every invocation copies its share of the indirect
// dispatch arguments of the rebuild kernels: the full workgroup counts (`full_args`) when the
// lists must be rebuilt, zeros otherwise, so the rebuild's dispatches do nothing without a
// readback. Needs common.wgsl prepended.

const WG_SIZE: u32 = 64u;

#bindings

var<workgroup> sh_rebuild: u32;

@compute @workgroup_size(WG_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        let flag = atomicExchange(&stats[3], 0u);
        sh_rebuild = flag;
        if flag != 0u {
            atomicAdd(&stats[1], 1u);
        }
    }
    let rebuild = workgroupUniformLoad(&sh_rebuild) != 0u;
    // Bounds guard: never past either buffer.
    let len = min(arrayLength(&full_args), arrayLength(&dispatch_args));
    for (var k = lid; k < len; k = k + WG_SIZE) {
        dispatch_args[k] = select(0u, full_args[k], rebuild);
    }
}
