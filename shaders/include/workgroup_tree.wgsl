// workgroup_tree.wgsl: the workgroup memory of the dem reductions and the tree that combines it
// (included by reduce_particles.wgsl and reduce_final.wgsl, whose WG_SIZE, a power of two, sizes
// it). Each invocation fills its element of sh_sum, sh_extra and sh_count (reduce_particles.wgsl
// says what their components hold: sums, except sh_extra.x, a maximum, sh_extra.y, unused, and
// sh_count.yz, a 64-bit (lo, hi) count); tree(lid) combines them into element 0.
var<workgroup> sh_sum: array<vec4<real>, WG_SIZE>;
var<workgroup> sh_extra: array<vec4<real>, WG_SIZE>;
var<workgroup> sh_count: array<vec4<u32>, WG_SIZE>;

// (lo, hi) + (lo, hi) with carry: 64-bit sums of 32-bit counts.
fn add64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

// The tree over sh_*: on return, element 0 holds the workgroup's combination.
fn tree(lid: u32) {
    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_sum[lid] = sh_sum[lid] + sh_sum[lid + stride];
            let e = sh_extra[lid];
            let f = sh_extra[lid + stride];
            sh_extra[lid] = vec4<real>(max(e.x, f.x), real(0.0), e.z + f.z, e.w + f.w);
            let a = sh_count[lid];
            let b = sh_count[lid + stride];
            sh_count[lid] = vec4<u32>(a.x + b.x, add64(a.yz, b.yz), a.w + b.w);
        }
        workgroupBarrier();
    }
}
