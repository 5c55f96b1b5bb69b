// common.wgsl: declarations shared by every kernel in shaders/. It holds no kernel: WGSL has no
// #include, so src/gpu/shaders.rs prepends this file to each kernel file before compiling it.
//
// Precision. `real` is the floating-point type of particle data and sums. This file says f32;
// the f64 variant of every kernel is made by replacing the one line `alias real = f32;` with
// `alias real = f64;` (needs Features::SHADER_F64). Uniform parameters stay f32/u32 in both
// variants, so one Rust struct describes them.

alias real = f32;

// Parameters of one pass of a reduction (reduce_energy.wgsl, reduce_partials.wgsl).
// Keep in sync with `ReduceParams` in src/gpu/params.rs: same members, order, types and padding
// (16 bytes); the test `reduce_params_layout_matches_wgsl` compares them through naga.
struct ReduceParams {
    // Number of input items of this pass: particles (reduce_energy) or partial sums
    // (reduce_partials).
    n: u32,
    // Particle mass m, in units of the particle mass (1 in the model of DESIGN §1); read by
    // reduce_energy only.
    mass: f32,
    // Padding to the 16-byte size of a uniform struct.
    _pad0: u32,
    _pad1: u32,
}
