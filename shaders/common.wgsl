// common.wgsl: declarations shared by every kernel in shaders/. It holds no kernel: WGSL has no
// #include, so src/gpu/shaders.rs prepends this file to each kernel file before compiling it.
//
// Precision. `real` is the floating-point type of particle data and sums. This file says f32;
// the f64 variant of every kernel is made by replacing the one line `alias real = f32;` with
// `alias real = f64;` (needs Features::SHADER_F64). The integer blocks stay u32 in both variants;
// SimParams is in `real`, like its Rust mirror `SimParams<R>` (src/dem/params.rs).

alias real = f32;

// ---------------------------------------------------------------------------------------------
// The soft-sphere engine (dem-gpu, DESIGN §4): parameter blocks and helpers shared by its
// kernels. Keep GridParams and SimParams in sync with src/dem/params.rs and PassParams with
// src/dem/gpu/params.rs; the test `dem_params_layouts_match_wgsl` compares them through naga.

// Integer sizes of one run (32 bytes).
struct GridParams {
    n: u32,
    cells_per_side: u32,
    n_cells: u32,
    max_neighbours: u32,
    stencil_start: u32,
    stencil_width: u32,
    // Replicas side by side: replica r owns slots r·n .. (r + 1)·n and cells r·n_cells ...
    replicas: u32,
    _pad1: u32,
}

// Float parameters of one run, in `real` (12 members: 48 bytes in f32, 96 in f64).
struct SimParams {
    box_length: real,
    half_box_length: real,
    inv_cell_side: real,
    dt: real,
    half_dt: real,
    diameter: real,
    list_radius_sq: real,
    k: real,
    gamma_m_eff: real,
    rebuild_displacement_sq: real,
    t0: real,
    _pad2: real,
}

// One pass of a multi-pass kernel (cell_scan, reduce_final, structure_factor_sum): its input
// length (per replica) and a switch
// (cell_scan: 1 = add the block offsets; reduce_final: 1 = record the result in the history).
struct PassParams {
    n: u32,
    flag: u32,
    // reduce_final: replicas reduced side by side, `n` inputs each.
    replicas: u32,
    _pad1: u32,
}

// The linear index of a workgroup in a 2D grid (more than 65535 workgroups need a second row).
fn workgroup_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

// Cell coordinate of one coordinate in [0, L), clamped to the grid (x·cells/L can round up to
// `cells` for x a few ulps below L). Mirror of dem::cpu::cell_count::cell_coordinate.
fn cell_coordinate(x: real, inv_cell_side: real, cells_per_side: u32) -> u32 {
    let c = u32(max(x * inv_cell_side, real(0.0)));
    return min(c, cells_per_side - 1u);
}

// Linear cell index (cx·m + cy)·m + cz of a position.
fn cell_index(x: vec3<real>, inv_cell_side: real, m: u32) -> u32 {
    let cx = cell_coordinate(x.x, inv_cell_side, m);
    let cy = cell_coordinate(x.y, inv_cell_side, m);
    let cz = cell_coordinate(x.z, inv_cell_side, m);
    return (cx * m + cy) * m + cz;
}

// Nearest periodic image of a separation in (−3L/2, 3L/2): a compare and a subtraction per
// component. Mirror of dem::real::minimum_image3.
fn minimum_image(r: vec3<real>, l: real, half_l: real) -> vec3<real> {
    var out = r;
    out = select(out, out - vec3<real>(l), out > vec3<real>(half_l));
    out = select(out, out + vec3<real>(l), out < vec3<real>(-half_l));
    return out;
}

// Wrap one coordinate in [−L, 2L) into [0, L). Mirror of dem::real::wrap1.
fn wrap1(x: real, l: real) -> real {
    var w = x;
    if w < real(0.0) {
        w = w + l;
    }
    if w >= l {
        w = w - l;
    }
    return w;
}

// Magnitudes beyond this count as non-finite in the NaN check (overflow: velocities, positions
// and overlaps are O(1), at most O(L), in the model's units).
const NON_FINITE_BOUND: f32 = 1.0e30;

// The exponent field of an f32: all ones in NaN and ±inf only.
const F32_EXPONENT: u32 = 0x7f800000u;

// Whether no component of `v` is NaN or ±inf, by the bits of its f32 value (an f64 beyond f32's
// range converts to ±inf, and the magnitude test of is_sane catches it anyway). A bit test,
// because WGSL has no isnan and a driver compiling with fast-math may assume NaN away in any
// float comparison (`x != x` folded to false, `!(abs(x) < b)` to `abs(x) >= b`, both false for
// NaN), but not in an integer comparison of the bits.
fn finite_bits(v: vec3<real>) -> bool {
    let e = bitcast<vec3<u32>>(vec3<f32>(v)) & vec3<u32>(F32_EXPONENT);
    return all(e != vec3<u32>(F32_EXPONENT));
}

// Whether every component of `v` and `s` is finite (bit test) and below NON_FINITE_BOUND in
// magnitude (false for NaN, ±inf and overflowing values).
fn is_sane(v: vec3<real>, s: real) -> bool {
    let b = real(NON_FINITE_BOUND);
    return finite_bits(v) && finite_bits(vec3<real>(s)) && all(abs(v) < vec3<real>(b))
        && abs(s) < b;
}

// What a particle's contacts sum to over its list (contact_forces.wgsl, force_kick_drift.wgsl).
struct ContactSums {
    force: vec3<real>,
    // Contacts now, and contacts new since the step before (a pair overlapping now whose
    // separation before the drift, r − v_rel·dt, did not).
    in_contact: u32,
    new_collisions: u32,
    // The deepest overlap.
    deepest: real,
}

// One overlapping pair (|r| < d; `p` is the kernel's `sim`) added to `acc`: the linear
// spring-dashpot force
// F = (k δ + γ m_eff δ̇) n̂, unclamped (mirror of dem::contact_law). The one copy of the pair
// arithmetic of both force kernels, so that the fused and unfused paths agree bit for bit
// (test `fused_steps_equal_unfused_steps`).
fn add_contact(
    acc: ContactSums,
    r: vec3<real>,
    dist2: real,
    v_rel: vec3<real>,
    p: SimParams,
) -> ContactSums {
    var out = acc;
    let d = p.diameter;
    let dist = sqrt(dist2);
    let n_hat = r * (real(1.0) / dist);
    let delta = d - dist;
    let delta_dot = -dot(n_hat, v_rel);
    let f = p.k * delta + p.gamma_m_eff * delta_dot;
    out.force = out.force + f * n_hat;
    out.in_contact = out.in_contact + 1u;
    out.deepest = max(out.deepest, delta);
    // Separation before the drift (|r| < d ≪ L/2, so no new image).
    let r_prev = r - v_rel * p.dt;
    if dot(r_prev, r_prev) >= d * d {
        out.new_collisions = out.new_collisions + 1u;
    }
    return out;
}

// The rebuild decision of the drift kernels (kick_drift.wgsl, force_kick_drift.wgsl; `p` is the
// kernel's `sim`): whether the wrapped position `x` lies more than half the skin from the
// position at the last build. dem-cpu compares the running sum Σ v·dt instead, the same
// displacement up to round-off (both positions lie in [0, L), so one minimum image suffices);
// this way the drift reads one vector per particle instead of reading and writing one.
fn moved_past_half_skin(x: vec3<real>, at_build: vec3<real>, p: SimParams) -> bool {
    let e = minimum_image(x - at_build, p.box_length, p.half_box_length);
    return dot(e, e) > p.rebuild_displacement_sq;
}

// The builtins of an entry point as one argument: every kernel's `main` takes `inv: Invocation`
// (WGSL lets an entry point take its builtins as the members of a struct).
struct Invocation {
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
}

// The invocation's index over the whole dispatch, for the kernels that take one item (particle,
// slot, mode) per invocation; `wg_size` is the kernel's WG_SIZE.
fn global_index(inv: Invocation, wg_size: u32) -> u32 {
    return workgroup_index(inv.wid, inv.nwg) * wg_size + inv.lid;
}
