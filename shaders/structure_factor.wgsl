// structure_factor.wgsl: per-workgroup partial mode sums of the density and momentum fields,
// Σ exp(i k·x) and Σ u exp(i k·x) over one block of particles, for every half-space mode of
// shells 1..S (mirror of src/spectra/direct.rs, the phase-table direct sum).
//
// One workgroup takes WG_SIZE particles of one replica (each replica has its own ⌈n / WG_SIZE⌉
// workgroups, replica-major) and copies them to workgroup memory; then each invocation
// takes modes lid, lid + WG_SIZE, … and sums its mode over the block's particles, serially and in
// slot order (no atomics, no tree: the same order on every run). It writes two vec4 per
// (workgroup, mode) to `partials`: (Re ρ, Im ρ, Re px, Im px), (Re py, Im py, Re pz, Im pz).
// structure_factor_sum.wgsl adds the workgroups' partials. The phase 2π·frac(k·x/L) is reduced in
// `real` and its cosine and sine taken in f32 (WGSL has no f64 cos/sin), so the f64 variant is as
// accurate as the f32 one: about 1e-6 per term. Modes are stored as (a + S, b + S, c + S, S) in
// u32. Needs common.wgsl prepended.

const WG_SIZE: u32 = 256u;

#bindings

var<workgroup> sh_x: array<vec4<real>, WG_SIZE>;
var<workgroup> sh_v: array<vec4<real>, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let lid = inv.lid;
    let group = workgroup_index(inv.wid, inv.nwg);
    let per_replica = (grid.n + WG_SIZE - 1u) / WG_SIZE;
    let replica = group / per_replica;
    let first = (group % per_replica) * WG_SIZE;
    // Bounds guard: never past the buffers, whatever grid says.
    let total = min(grid.n * grid.replicas, min(arrayLength(&positions), arrayLength(&velocities)));
    let i = replica * grid.n + first + lid;
    var x = vec4<real>(real(0.0));
    var v = vec4<real>(real(0.0));
    if first + lid < grid.n && i < total {
        x = positions[i];
        v = velocities[i];
    }
    sh_x[lid] = x;
    sh_v[lid] = v;
    workgroupBarrier();

    var count = 0u;
    if first < grid.n && replica < grid.replicas {
        count = min(WG_SIZE, grid.n - first);
    }
    let h = arrayLength(&modes);
    let inv_l = real(1.0) / sim.box_length;
    for (var m = lid; m < h; m = m + WG_SIZE) {
        let code = modes[m];
        let k = vec3<real>(vec3<i32>(code.xyz) - vec3<i32>(i32(code.w)));
        var rho = vec2<real>(real(0.0));
        var px = vec2<real>(real(0.0));
        var py = vec2<real>(real(0.0));
        var pz = vec2<real>(real(0.0));
        for (var p = 0u; p < count; p = p + 1u) {
            let t = dot(k, sh_x[p].xyz) * inv_l;
            let theta = 6.2831853 * f32(t - floor(t));
            let phase = vec2<real>(real(cos(theta)), real(sin(theta)));
            let u = sh_v[p].xyz;
            rho = rho + phase;
            px = px + u.x * phase;
            py = py + u.y * phase;
            pz = pz + u.z * phase;
        }
        let out = 2u * (group * h + m);
        if out + 1u < arrayLength(&partials) {
            partials[out] = vec4<real>(rho, px);
            partials[out + 1u] = vec4<real>(py, pz);
        }
    }
}
