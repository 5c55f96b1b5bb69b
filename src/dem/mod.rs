//! The soft-sphere engine (DEM): a calibrated linear spring-dashpot integrated by velocity Verlet
//! with cell-binned Verlet neighbour lists (DESIGN §4).
//!
//! - [`contact_law`]: the force law, stated once.
//! - [`accuracy`]: warnings for settings outside what the engines do accurately (measured).
//! - [`calibration`]: γ such that the integrator realises the asked restitution; t_c from softness.
//! - [`params`]: the `#[repr(C)]` parameter blocks the kernels and the shaders read.
//! - [`real`]: the float type (f32 or f64) and vec4 helpers.
//! - [`rescaling`]: how often velocities are rescaled to T0 (seldom: each rescale costs energy).
//! - [`setup`]: what both engines fix when they are made (law, step, skin, parameter blocks).
//! - [`cpu`]: the CPU engine, one file per kernel, the mirror of `shaders/*.wgsl`.
//! - `gpu` (feature `gpu`): the GPU engine dem-gpu, those kernels in WGSL.

pub mod accuracy;
pub mod calibration;
pub mod contact_law;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod params;
pub mod real;
pub mod rescaling;
pub mod setup;
