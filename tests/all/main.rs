//! The one integration-test binary (one link step instead of many: CI has 2 cores).
//!
//! Each module tests one part of the program; `common` holds shared helpers.

mod common;
mod dem_contact;
mod dem_cpu;
