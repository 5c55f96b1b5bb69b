//! The one integration-test binary (one link step instead of many: CI has 2 cores).
//!
//! Each module tests one part of the program; `common` holds shared helpers.

mod architecture;
mod ase;
mod atomic_writes;
mod bench_cli;
mod cli_messages;
mod cli_theory;
mod common;
mod contract_keys;
mod dem_contact;
mod dem_cpu;
#[cfg(feature = "gpu")]
mod dem_gpu;
mod detect;
mod detector;
mod dump;
mod edmd;
mod edmd_neighbours;
mod engine_contract;
mod example_scene;
mod extremes;
mod faults;
mod figures;
mod finite_k;
mod finite_k_convective;
mod finite_k_flux;
mod finite_k_split;
mod first_shell_weighted;
mod folder_guard;
mod golden;
#[cfg(feature = "gpu")]
mod gpu;
#[cfg(feature = "gpu")]
mod gpu_bench;
#[cfg(feature = "gpu")]
mod gpu_cost;
mod growth_rates;
mod growth_regression;
mod growth_regression_sizes;
mod growth_sampling;
mod pair_correlation;
mod python;
mod report_order;
mod repository;
mod restart;
mod run_cli;
mod run_dem;
mod run_refusals;
mod scan;
mod scan_folder;
mod shear_hold;
mod spectra;
mod theory;
mod thresholds;
mod validation_scan;
