// structure_factor_sum.wgsl: the reduction pass of structure_factor.wgsl: each mode's partial sums
// over all workgroups.
//
// One invocation takes one output vec4 q (two per mode and replica; replica r's are r·2H ..
// (r + 1)·2H) and adds partials[(r·G + g)·2H + q mod 2H] over the G = params.n workgroups g of
// replica r serially, in workgroup order (no atomics; the same order on every run).
// Needs common.wgsl prepended.

const WG_SIZE: u32 = 64u;

#bindings

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let q = global_index(inv, WG_SIZE);
    // Bounds guard: never past either buffer.
    let width = arrayLength(&sums) / max(params.replicas, 1u);
    if q >= width * params.replicas {
        return;
    }
    let replica = q / width;
    let column = q % width;
    let groups = params.n;
    let len = arrayLength(&partials);
    var total = vec4<real>(real(0.0));
    for (var g = 0u; g < groups; g = g + 1u) {
        let index = (replica * groups + g) * width + column;
        if index < len {
            total = total + partials[index];
        }
    }
    sums[q] = total;
}
