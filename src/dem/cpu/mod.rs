//! The CPU soft-sphere engine (dem-cpu).

pub mod integrate;
