//! `#[repr(C)]` structs that mirror WGSL structs in `shaders/common.wgsl`, byte for byte.
//!
//! Each is defined once here and once in WGSL; the integration test
//! `reduce_params_layout_matches_wgsl` parses the WGSL with naga and compares sizes and member
//! offsets with these.

use bytemuck::{Pod, Zeroable};

/// Parameters of one pass of a reduction (`reduce_energy.wgsl`, `reduce_partials.wgsl`).
///
/// Keep in sync with `struct ReduceParams` in `shaders/common.wgsl` (same members, order, types,
/// padding; 16 bytes, the size WGSL gives a uniform struct of four 4-byte members).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ReduceParams {
    /// Number of input items of this pass: particles (first pass) or partial sums (later passes).
    pub n: u32,
    /// Particle mass m (first pass only). The f64 kernels widen it exactly, so the f64 result is
    /// exact only for masses that f32 represents (the model's m = 1 is).
    pub mass: f32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
}

impl ReduceParams {
    /// The parameters of a pass over `n` items with particle mass `mass`.
    pub fn new(n: u32, mass: f32) -> Self {
        Self {
            n,
            mass,
            _pad0: 0,
            _pad1: 0,
        }
    }
}

/// One member of a mirrored struct: name, byte offset, WGSL type.
pub type Member = (&'static str, usize, &'static str);

/// The members of [`ReduceParams`] in declaration order, and its size in bytes: what the layout
/// test compares with naga's view of the WGSL struct.
pub const REDUCE_PARAMS_LAYOUT: (&[Member], usize) = (
    &[
        ("n", std::mem::offset_of!(ReduceParams, n), "u32"),
        ("mass", std::mem::offset_of!(ReduceParams, mass), "f32"),
        ("_pad0", std::mem::offset_of!(ReduceParams, _pad0), "u32"),
        ("_pad1", std::mem::offset_of!(ReduceParams, _pad1), "u32"),
    ],
    std::mem::size_of::<ReduceParams>(),
);
