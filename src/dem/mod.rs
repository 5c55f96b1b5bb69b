//! The soft-sphere engine (DEM): a calibrated linear spring-dashpot integrated by velocity Verlet
//! with cell-binned Verlet neighbour lists (docs/model.md §4).
//!
//! - [`contact_law`]: the force law, stated once.
//! - [`accuracy`]: warnings for settings outside what the engines do accurately (measured).
//! - [`config`]: the settings of a run ([`config::DemConfig`]) and the defaults, with their
//!   measurements; [`error`]: the failures both engines report.
//! - [`integrator`]: one particle's velocity-Verlet steps; [`reduction`]: what a check reduces.
//! - [`calibration`]: γ such that the integrator realises the asked restitution; t_c from softness.
//! - [`params`]: the `#[repr(C)]` parameter blocks the kernels and the shaders read.
//! - [`real`]: the float type (f32 or f64) and vec4 helpers.
//! - [`rescaling`]: how often velocities are rescaled to T0 (seldom: each rescale costs energy).
//! - [`setup`]: what both engines fix when they are made (law, step, skin, parameter blocks).
//! - [`cpu`]: the CPU engine dem-cpu; `gpu` (feature `gpu`): the GPU engine dem-gpu.
//!
//! Everything above `cpu` and `gpu` in this list is the core both engines build on; the two
//! engines depend on it and never on each other (`grep -rn "dem::cpu" src/dem/gpu src/dem/*.rs`
//! finds only documentation).

pub mod accuracy;
pub mod calibration;
pub mod config;
pub mod contact_law;
pub mod cpu;
pub mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod integrator;
pub mod params;
pub mod real;
pub mod reduction;
pub mod rescaling;
pub mod setup;
