// reduce_partials.wgsl: later passes of a reduction of vec4 partial sums (reduce_energy's
// (energy, px, py, pz), and any future four-component sum).
//
// One invocation reads one partial sum; one workgroup adds its WG_SIZE values by a tree in
// workgroup memory (no float atomics) and writes one partial sum to `partials_out[group]`.
// Invocations past the last input add zeros. The host runs this pass until one value is left:
// ⌈n / WG_SIZE⌉ outputs per pass. Workgroups may be laid out in 2D, as in reduce_energy.wgsl.
// Needs common.wgsl prepended (`real`, `ReduceParams`).

// A power of two (the tree halves it; src/gpu/kernels.rs checks). Read by the host through naga.
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> params: ReduceParams;
@group(0) @binding(1) var<storage, read> partials_in: array<vec4<real>>;
@group(0) @binding(2) var<storage, read_write> partials_out: array<vec4<real>>;

var<workgroup> sh_sum: array<vec4<real>, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let group = wid.x + wid.y * nwg.x;
    let i = group * WG_SIZE + lid;
    // Bounds guard: never read past the buffer, whatever params.n says.
    let n = min(params.n, arrayLength(&partials_in));

    var value = vec4<real>(0.0, 0.0, 0.0, 0.0);
    if i < n {
        value = partials_in[i];
    }
    sh_sum[lid] = value;
    workgroupBarrier();

    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_sum[lid] = sh_sum[lid] + sh_sum[lid + stride];
        }
        workgroupBarrier();
    }

    if lid == 0u && group < arrayLength(&partials_out) {
        partials_out[group] = sh_sum[0];
    }
}
