// reduce_particles.wgsl: pass 1 of the engine's reductions (mirror of src/dem/cpu/reduce.rs,
// reduce_particles): particles → one partial per workgroup.
//
// Each replica has its own ⌈n / WG_SIZE⌉ workgroups (replica-major), so no workgroup mixes two
// replicas. One invocation reads one particle; one workgroup combines its WG_SIZE terms by a tree in
// workgroup memory (no float atomics, the same order on every run) into
//   partials_real[2g]     = (Σ v²/2, Σ vx, Σ vy, Σ vz),
//   partials_real[2g + 1] = (max overlap, 0, 0, 0),
//   partials_u32[g]       = (Σ contacts, Σ collisions as a 64-bit (lo, hi) pair, non-finite count).
// The invocation also resets its particle's running max overlap to 0. Invocations past the last
// particle add zeros. reduce_final combines the partials. Needs common.wgsl prepended.

// A power of two (the tree halves it).
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<storage, read> velocities: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> contacts: array<u32>;
@group(0) @binding(3) var<storage, read> collisions: array<u32>;
@group(0) @binding(4) var<storage, read_write> max_overlap: array<real>;
@group(0) @binding(5) var<storage, read_write> partials_real: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> partials_u32: array<vec4<u32>>;

var<workgroup> sh_sum: array<vec4<real>, WG_SIZE>;
var<workgroup> sh_max: array<real, WG_SIZE>;
var<workgroup> sh_count: array<vec4<u32>, WG_SIZE>;

// (lo, hi) + (lo, hi) with carry: 64-bit sums of 32-bit counts.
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
    let per_replica = (grid.n + WG_SIZE - 1u) / WG_SIZE;
    let replica = group / per_replica;
    let local = (group % per_replica) * WG_SIZE + lid;
    let i = replica * grid.n + local;
    // Bounds guard: never past the buffers, whatever grid says.
    let n = min(grid.n * grid.replicas, min(arrayLength(&velocities), arrayLength(&max_overlap)));

    var sum = vec4<real>(real(0.0));
    var deepest = real(0.0);
    var count = vec4<u32>(0u);
    if local < grid.n && i < n {
        let v = velocities[i].xyz;
        let overlap = max_overlap[i];
        sum = vec4<real>(real(0.5) * dot(v, v), v);
        deepest = overlap;
        count = vec4<u32>(contacts[i], collisions[i], 0u, select(1u, 0u, is_sane(v, overlap)));
        max_overlap[i] = real(0.0);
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

    if lid == 0u && 2u * group + 1u < arrayLength(&partials_real)
        && group < arrayLength(&partials_u32) {
        partials_real[2u * group] = sh_sum[0];
        partials_real[2u * group + 1u] = vec4<real>(sh_max[0], real(0.0), real(0.0), real(0.0));
        partials_u32[group] = sh_count[0];
    }
}
