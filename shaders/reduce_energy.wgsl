// reduce_energy.wgsl: first pass of the kinetic-energy and momentum reduction.
//
// One invocation reads one particle's velocity (three consecutive `real`s x, y, z in `vel`) and
// forms (½ m v², m vx, m vy, m vz); one workgroup adds its WG_SIZE values by a tree in workgroup
// memory (no float atomics, the same order on every run) and writes one partial sum, a
// vec4(energy, px, py, pz), to `partials[group]`. Invocations past the last particle add zeros, so
// any n ≥ 1 works. reduce_partials.wgsl then adds the partial sums until one is left.
// Workgroups may be laid out in 2D (x, y) when there are more than a dimension's limit (65535).
// Needs common.wgsl prepended (`real`, `ReduceParams`).

// A power of two (the tree halves it; src/gpu/kernels.rs checks). Read by the host through naga.
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> params: ReduceParams;
@group(0) @binding(1) var<storage, read> vel: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<vec4<real>>;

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
    let n = min(params.n, arrayLength(&vel) / 3u);

    var term = vec4<real>(0.0, 0.0, 0.0, 0.0);
    if i < n {
        let v = vec3<real>(vel[3u * i], vel[3u * i + 1u], vel[3u * i + 2u]);
        let m = real(params.mass);
        term = vec4<real>(real(0.5) * m * (v.x * v.x + v.y * v.y + v.z * v.z), m * v);
    }
    sh_sum[lid] = term;
    workgroupBarrier();

    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_sum[lid] = sh_sum[lid] + sh_sum[lid + stride];
        }
        workgroupBarrier();
    }

    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = sh_sum[0];
    }
}
