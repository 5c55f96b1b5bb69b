// structure_factor_sum.wgsl: the reduction pass of structure_factor.wgsl: each mode's partial sums
// over all workgroups.
//
// One invocation takes one output vec4 q (two per mode) and adds partials[g·2H + q] over the
// params.n workgroups g serially, in workgroup order (no atomics; the same order on every run).
// Needs common.wgsl prepended.

const WG_SIZE: u32 = 64u;

@group(0) @binding(0) var<uniform> params: PassParams;
@group(0) @binding(1) var<storage, read> partials: array<vec4<real>>;
@group(0) @binding(2) var<storage, read_write> sums: array<vec4<real>>;

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let q = workgroup_index(wid, nwg) * WG_SIZE + lid;
    // Bounds guard: never past either buffer.
    let width = arrayLength(&sums);
    if q >= width {
        return;
    }
    let groups = min(params.n, arrayLength(&partials) / width);
    var total = vec4<real>(real(0.0));
    for (var g = 0u; g < groups; g = g + 1u) {
        total = total + partials[g * width + q];
    }
    sums[q] = total;
}
