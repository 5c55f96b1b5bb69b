//! dem-cpu's own fast paths, which no shader mirrors: each does what a sequence of mirror kernels
//! does, by an algorithm shaped for a CPU, and is tested against that sequence (bit for bit where
//! the arithmetic is the same, as sets where only the order differs).
//!
//! - [`packed_step`](mod@packed_step): the fused force, kick and drift pass over [`pack_pairs`](mod@pack_pairs)' packed lists
//!   (what `contact_forces` + `kick` + the next `kick_drift` do; dem-gpu's fused pass,
//!   `force_kick_drift.wgsl`, is another algorithm for the same step);
//! - [`half_stencil_build`](mod@half_stencil_build): the lists of `neighbour_build` from half the search;
//! - [`kick_drift_max_speed`](mod@kick_drift_max_speed) and [`rebuild_bound`]: the rebuild test on a max-speed bound (dem-gpu
//!   raises a displacement flag instead);
//! - `avx2` (x86-64): the pair filter and the kicks of the passes above in AVX2, chosen at run
//!   time by [`Simd`].

#[cfg(target_arch = "x86_64")]
pub(in crate::dem::cpu) mod avx2;
pub mod half_stencil_build;
pub mod kick_drift_max_speed;
pub mod pack_pairs;
pub mod packed_step;
pub mod rebuild_bound;

pub(in crate::dem::cpu) use half_stencil_build::half_stencil_build;
pub use kick_drift_max_speed::kick_drift_max_speed;
pub use pack_pairs::pack_pairs;
pub use packed_step::{packed_step, PackedPairs, Then};

/// Which instruction set the pass runs in. The arithmetic is the same IEEE operations in the same
/// order in both (Rust never contracts a·b + c into an FMA), so the results are the same bit for
/// bit (tested: tests/all/dem_cpu.rs, `the_fused_pass_is_the_same_in_avx2_and_baseline`); AVX2 only lets a `Vec4` of f64 live in one 256-bit register
/// instead of two 128-bit halves and a shuffle. On baseline x86-64 (SSE2) a particle's kicks,
/// drift and wrap took about 100 instructions; in AVX2 the pass costs about a quarter less
/// (`examples/dem_kernel_times.rs`, N = 2048, φ = 0.05; BENCHMARKS.md, dem-cpu).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    /// The target's baseline (SSE2 on x86-64; NEON on aarch64).
    Baseline,
    /// x86-64 with AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Simd {
    /// The best this CPU has.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Simd::Avx2;
        }
        Simd::Baseline
    }
}
