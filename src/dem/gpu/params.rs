//! The parameter block of dem-gpu's multi-pass kernels ([`PassParams`]) and the member lists that
//! the layout test `dem_params_layouts_match_wgsl` (tests/all/gpu.rs) compares with naga's view of
//! `shaders/common.wgsl`, for [`PassParams`] and for the engine blocks
//! [`GridParams`] and [`SimParams`] shared with dem-cpu.

use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};

use crate::dem::params::{GridParams, SimParams};
/// One member of a mirrored struct: name, byte offset, WGSL type (what the layout tests compare
/// with naga's view of the WGSL struct).
pub type Member = (&'static str, usize, &'static str);

/// One pass of `cell_scan.wgsl` or `reduce_final.wgsl`: the pass's input length and a switch.
///
/// Keep in sync with `struct PassParams` in `shaders/common.wgsl` (16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct PassParams {
    /// Items this pass reads (cells + 1, block totals, or partials).
    pub n: u32,
    /// `cell_scan`: 1 = add the block offsets (0 = scan blocks); `reduce_final`: 1 = this is the
    /// last pass, record the result in the history ring.
    pub flag: u32,
    /// `reduce_final`: replicas reduced side by side (each reads its own `n` inputs).
    pub replicas: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
}

impl PassParams {
    /// A pass over `n` items with switch `flag`, for one replica.
    pub fn new(n: u32, flag: bool) -> Self {
        Self::for_replicas(n, flag, 1)
    }

    /// A pass over `n` items per replica for `replicas` replicas side by side.
    pub fn for_replicas(n: u32, flag: bool, replicas: u32) -> Self {
        Self {
            n,
            flag: u32::from(flag),
            replicas,
            _pad1: 0,
        }
    }
}

/// Members (name, offset, WGSL type) and size of [`PassParams`].
pub const PASS_PARAMS_LAYOUT: (&[Member], usize) = (
    &[
        ("n", offset_of!(PassParams, n), "u32"),
        ("flag", offset_of!(PassParams, flag), "u32"),
        ("replicas", offset_of!(PassParams, replicas), "u32"),
        ("_pad1", offset_of!(PassParams, _pad1), "u32"),
    ],
    size_of::<PassParams>(),
);

/// Members and size of [`GridParams`].
pub const GRID_PARAMS_LAYOUT: (&[Member], usize) = (
    &[
        ("n", offset_of!(GridParams, n), "u32"),
        (
            "cells_per_side",
            offset_of!(GridParams, cells_per_side),
            "u32",
        ),
        ("n_cells", offset_of!(GridParams, n_cells), "u32"),
        (
            "max_neighbours",
            offset_of!(GridParams, max_neighbours),
            "u32",
        ),
        (
            "stencil_start",
            offset_of!(GridParams, stencil_start),
            "u32",
        ),
        (
            "stencil_width",
            offset_of!(GridParams, stencil_width),
            "u32",
        ),
        ("replicas", offset_of!(GridParams, replicas), "u32"),
        ("_pad1", offset_of!(GridParams, _pad1), "u32"),
    ],
    size_of::<GridParams>(),
);

/// Members and size of [`SimParams<R>`] with `real` = `wgsl_real` (`"f32"` or `"f64"`).
pub fn sim_params_layout<R>(wgsl_real: &'static str) -> (Vec<Member>, usize) {
    macro_rules! members {
        ($($field:ident),*) => {
            vec![$((stringify!($field), offset_of!(SimParams<R>, $field), wgsl_real)),*]
        };
    }
    (
        members!(
            box_length,
            half_box_length,
            inv_cell_side,
            dt,
            half_dt,
            diameter,
            list_radius_sq,
            k,
            gamma_m_eff,
            rebuild_displacement_sq,
            t0,
            _pad2
        ),
        size_of::<SimParams<R>>(),
    )
}
