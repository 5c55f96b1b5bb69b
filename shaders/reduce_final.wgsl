// reduce_final.wgsl: later passes of the engine's reductions (mirror of src/dem/cpu/reduce.rs,
// reduce_final): partials → fewer partials, in the layout of reduce_particles.wgsl.
//
// One invocation reads one partial; one workgroup combines WG_SIZE of them by a tree in workgroup
// memory (no float atomics) into one partial. The host runs this pass until one partial is left
// (at least once). On that last pass (params.flag = 1) invocation 0 of the single workgroup also
// appends the result to the history ring (slot = checks recorded mod capacity, counted in
// stats[2]), with a rescale factor of 1 that rescale.wgsl overwrites when it runs: the host reads
// a whole submit's checks at once. Needs common.wgsl prepended.

// A power of two (the tree halves it).
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> params: PassParams;
@group(0) @binding(1) var<storage, read> in_real: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> in_u32: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read_write> out_real: array<vec4<real>>;
@group(0) @binding(4) var<storage, read_write> out_u32: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read_write> history_real: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> history_u32: array<vec4<u32>>;
@group(0) @binding(7) var<storage, read_write> stats: array<atomic<u32>>;

var<workgroup> sh_sum: array<vec4<real>, WG_SIZE>;
var<workgroup> sh_max: array<real, WG_SIZE>;
var<workgroup> sh_count: array<vec4<u32>, WG_SIZE>;

fn add64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let group = workgroup_index(wid, nwg);
    let i = group * WG_SIZE + lid;
    // Bounds guard: never past the buffers, whatever params.n says.
    let n = min(params.n, min(arrayLength(&in_real) / 2u, arrayLength(&in_u32)));

    var sum = vec4<real>(real(0.0));
    var deepest = real(0.0);
    var count = vec4<u32>(0u);
    if i < n {
        sum = in_real[2u * i];
        deepest = in_real[2u * i + 1u].x;
        count = in_u32[i];
    }
    sh_sum[lid] = sum;
    sh_max[lid] = deepest;
    sh_count[lid] = count;
    workgroupBarrier();

    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_sum[lid] = sh_sum[lid] + sh_sum[lid + stride];
            sh_max[lid] = max(sh_max[lid], sh_max[lid + stride]);
            let a = sh_count[lid];
            let b = sh_count[lid + stride];
            sh_count[lid] = vec4<u32>(a.x + b.x, add64(a.yz, b.yz), a.w + b.w);
        }
        workgroupBarrier();
    }

    if lid != 0u {
        return;
    }
    let total_real = sh_sum[0];
    let extra = vec4<real>(sh_max[0], real(1.0), real(0.0), real(0.0));
    var total_u32 = sh_count[0];
    // A non-finite sum (from finite but huge terms) is reported too.
    if !is_sane(total_real.xyz, total_real.w) {
        total_u32.w = total_u32.w + 1u;
    }
    if 2u * group + 1u < arrayLength(&out_real) && group < arrayLength(&out_u32) {
        out_real[2u * group] = total_real;
        out_real[2u * group + 1u] = extra;
        out_u32[group] = total_u32;
    }
    let capacity = min(arrayLength(&history_real) / 2u, arrayLength(&history_u32));
    if params.flag == 1u && group == 0u && capacity > 0u {
        let slot = atomicAdd(&stats[2], 1u) % capacity;
        history_real[2u * slot] = total_real;
        history_real[2u * slot + 1u] = extra;
        history_u32[slot] = total_u32;
    }
}
