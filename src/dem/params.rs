//! The parameter blocks every kernel reads (`#[repr(C)]`, Pod): the layout the WGSL uniforms will
//! mirror in `shaders/common.wgsl` (keep in sync with it: the test
//! `dem_params_layouts_match_wgsl` in tests/all/gpu.rs compares them through naga).
//!
//! Two blocks, because WGSL uniforms cannot mix f64 with u32 without padding rules that differ
//! from Rust's: [`GridParams`] (all u32) and [`SimParams`] (all of the engine's float type). Both
//! have a multiple of four fields so their size is a multiple of 16 bytes, as uniform buffers want.

use bytemuck::{Pod, Zeroable};

use super::real::Real;

/// Invocations per workgroup: the CPU kernels run their invocations in blocks of this size (one
/// rayon task per block), and the blocked scan and reductions use it as the tree's fan-in, exactly
/// as the shaders' `const WG_SIZE` will.
pub const WORKGROUP_SIZE: usize = 256;

/// Number of workgroups (blocks of [`WORKGROUP_SIZE`]) for `n` invocations.
pub fn workgroups(n: usize) -> usize {
    n.div_ceil(WORKGROUP_SIZE)
}

/// Integer sizes of one run: particle count, cell grid, neighbour-list capacity.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GridParams {
    /// Number of particles N.
    pub n: u32,
    /// Cells per box side; the cell side L/cells_per_side is at least the list radius d + skin.
    pub cells_per_side: u32,
    /// cells_per_side³.
    pub n_cells: u32,
    /// Neighbour-list capacity per particle (the list of particle i is
    /// `neighbours[i·max_neighbours ..]`).
    pub max_neighbours: u32,
    /// First cell offset of the search stencil, added modulo cells_per_side: cells_per_side − 1
    /// (that is −1) when there are at least 3 cells per side, else 0.
    pub stencil_start: u32,
    /// Cells of the stencil per dimension: 3, or cells_per_side when fewer (so that no cell is
    /// visited twice in a small box).
    pub stencil_width: u32,
    /// Independent replicas held side by side (dem-gpu batches; 1 in dem-cpu). Replica r owns
    /// particle slots r·n .. (r + 1)·n and cells r·n_cells .. (r + 1)·n_cells.
    pub replicas: u32,
    /// Padding to 32 bytes.
    pub _pad1: u32,
}

/// Float parameters of one run, in the engine's precision `R`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimParams<R> {
    /// Box side L (units of d).
    pub box_length: R,
    /// L/2 (the nearest-image fold).
    pub half_box_length: R,
    /// cells_per_side / L (multiply a coordinate in [0, L) to get its cell coordinate).
    pub inv_cell_side: R,
    /// Time step dt = t_c/S.
    pub dt: R,
    /// dt/2 (the kick of velocity Verlet, m = 1).
    pub half_dt: R,
    /// Particle diameter d.
    pub diameter: R,
    /// (d + skin)²: pairs closer than this at a build enter the neighbour list.
    pub list_radius_sq: R,
    /// Spring constant k.
    pub k: R,
    /// γ m_eff, the dashpot coefficient of δ̇ (calibrated γ).
    pub gamma_m_eff: R,
    /// (skin/2)²: the lists are rebuilt when a squared displacement since the last build
    /// exceeds it (read by dem-gpu's `rebuild_test`; dem-cpu tests the same bound on the host).
    pub rebuild_displacement_sq: R,
    /// The temperature the velocities are rescaled to (dem-gpu's `rescale` computes its factor
    /// from it on the device).
    pub t0: R,
    /// Padding to a multiple of four fields.
    pub _pad2: R,
}

// SAFETY: `SimParams<R>` is `#[repr(C)]` with twelve fields all of the one type R, and R is Pod
// (f32 or f64 through `Real`): a repr(C) struct whose fields all share one type and alignment has
// no padding, every bit pattern of its fields is valid, and it is Copy and 'static. bytemuck's
// derive refuses generic repr(C) structs, so this is stated by hand; the size test below guards it.
unsafe impl<R: Real> Zeroable for SimParams<R> {}
// SAFETY: as above.
unsafe impl<R: Real> Pod for SimParams<R> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parameter_blocks_have_no_hidden_padding_and_uniform_friendly_sizes() {
        assert_eq!(std::mem::size_of::<GridParams>(), 32);
        assert_eq!(std::mem::size_of::<SimParams<f32>>(), 12 * 4);
        assert_eq!(std::mem::size_of::<SimParams<f64>>(), 12 * 8);
        let p = SimParams::<f32> {
            dt: 0.5,
            ..Default::default()
        };
        let bytes = bytemuck::bytes_of(&p);
        assert_eq!(&bytes[12..16], &0.5f32.to_le_bytes());
    }
}
