//! granhcs-gpu: freely cooling granular gases, their critical lengths for vortices and clusters,
//! and the kinetic theory they are compared with.
//!
//! Module map (see ARCHITECTURE.md):
//! - [`theory`]: Enskog Navier–Stokes transport coefficients (standard and modified Sonine),
//!   critical lengths, growth rates of the linearised equations, Haff's cooling rate.
//! - [`state`]: the particle state every engine and observer shares, and seeded initial states.
//! - `gpu` (feature `gpu`): adapter choice, device, compute kernels in `shaders/`.
//! - [`edmd`]: event-driven hard spheres, the exact reference engine, and its all-pairs control.
//! - [`protocol`]: the run protocol (melt, rescaling, cpp clock, observers) and its result files.
//! - [`cli`]: the command line.
//! - [`error`]: the input error shared by all modules.

pub mod cli;
pub mod edmd;
pub mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod protocol;
pub mod state;
pub mod theory;
