//! The GPU benchmark that `scripts/gpu-check.sh` runs: dem-gpu's throughput in particle-steps/s
//! for one N (or a batch of B replicas of N), set by environment variables, printed as one
//! parseable line. Ignored by default (it is a measurement, not a check); run it with
//!
//! ```text
//! GRANHCS_BENCH_N=100000 GRANHCS_BENCH_REPLICAS=1 GRANHCS_BENCH_STEPS=200 \
//!     cargo test --release --test all -- --ignored --exact gpu_bench::bench_dem_gpu_particle_steps
//! ```
//!
//! It prints `particle_steps_per_s N=… B=… steps=… value=…` (φ = 0.15, f32, e = 0.4, softness
//! 0.01, the defaults of everything else) after a warm-up of `GRANHCS_BENCH_WARMUP` steps.

use std::time::Instant;

use granhcs_gpu::dem::cpu::DemConfig;
use granhcs_gpu::dem::gpu::{DemGpu, DemKernels};
use granhcs_gpu::gpu::Precision;
use granhcs_gpu::state::{initial_state, ParticleState};

use crate::common::gpu_or_skip;

/// Seed of the first replica; replica r uses `SEED ^ r`.
const SEED: u64 = 0x6265_6e63_6800;

/// An environment variable as a number, or `default` when it is unset.
fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v:?} is not a whole number")),
        Err(_) => default,
    }
}

#[test]
#[ignore = "measurement: gpu-check.sh's benchmark; N, B and steps from GRANHCS_BENCH_* variables"]
fn bench_dem_gpu_particle_steps() {
    let Some(ctx) = gpu_or_skip("bench_dem_gpu_particle_steps") else {
        return;
    };
    let n = env_u64("GRANHCS_BENCH_N", 10_000) as usize;
    let b = env_u64("GRANHCS_BENCH_REPLICAS", 1).max(1);
    let steps = env_u64("GRANHCS_BENCH_STEPS", 200).max(1);
    let warmup = env_u64("GRANHCS_BENCH_WARMUP", 20);
    let phi = 0.15;
    println!("adapter: {}", ctx.adapter.name);
    let cfg = DemConfig {
        e: 0.4,
        softness: 0.01,
        ..Default::default()
    };
    let t = Instant::now();
    let states: Vec<ParticleState> = (0..b)
        .map(|r| initial_state(n, phi, 1.0, SEED ^ r).unwrap())
        .collect();
    println!("states: {:.2} s", t.elapsed().as_secs_f64());
    let kernels = std::sync::Arc::new(DemKernels::new(&ctx, Precision::F32).unwrap());
    let mut gpu = if b == 1 {
        DemGpu::<f32>::new(&ctx, kernels, &states[0], &cfg).unwrap()
    } else {
        DemGpu::<f32>::new_batch(&ctx, kernels, &states, &cfg).unwrap()
    };
    drop(states);
    gpu.advance(warmup).unwrap();
    let rebuilds = gpu.rebuilds();
    let t = Instant::now();
    gpu.advance(steps).unwrap();
    let seconds = t.elapsed().as_secs_f64();
    let value = (n as u64 * b * steps) as f64 / seconds;
    println!(
        "timed: {steps} steps in {seconds:.3} s, {} rebuilds, {} submits",
        gpu.rebuilds() - rebuilds,
        gpu.submits()
    );
    println!(
        "particle_steps_per_s N={n} B={b} steps={steps} phi={phi} precision=f32 value={value:.4e}"
    );
}
