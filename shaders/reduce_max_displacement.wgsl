// reduce_max_displacement.wgsl: the largest squared displacement since the last list build, pass 1
// (mirror of src/dem/cpu/reduce.rs, reduce_max_displacement).
//
// One invocation reads one particle's squared displacement; one workgroup takes their maximum by a
// tree in workgroup memory and writes it to partials[group]. rebuild_test.wgsl takes the maximum
// over the partials and decides. Invocations past the last particle contribute 0. Needs
// common.wgsl prepended.

// A power of two (the tree halves it).
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<storage, read> displacement_sq: array<real>;
@group(0) @binding(2) var<storage, read_write> partials: array<real>;

var<workgroup> sh_max: array<real, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let group = workgroup_index(wid, nwg);
    let i = group * WG_SIZE + lid;
    // Bounds guard: never past the buffers, whatever grid.n says.
    let n = min(grid.n, arrayLength(&displacement_sq));
    var d = real(0.0);
    if i < n {
        d = displacement_sq[i];
    }
    sh_max[lid] = d;
    workgroupBarrier();
    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_max[lid] = max(sh_max[lid], sh_max[lid + stride]);
        }
        workgroupBarrier();
    }
    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = sh_max[0];
    }
}
