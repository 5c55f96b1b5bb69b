//! Criterion benchmark of the dem-cpu step: particle-steps per second by N, φ and precision.
//!
//! `cargo bench --no-default-features --bench dem_step` (add `-- --quick` for a fast look;
//! `GRANHCS_BENCH_LARGE=1` adds N = 2·10⁵). Each iteration advances 100 steps (with the engine's
//! checks and rescaling every 10) at e = 0.4, ε = 0.01, S = 50 and the default skin; criterion's
//! throughput line is particle-steps per second. Threads: rayon's default, or RAYON_NUM_THREADS.
#![expect(
    missing_docs,
    reason = "criterion_group! generates an undocumented pub fn"
)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use granhcs_gpu::dem::cpu::{DemConfig, DemCpu};
use granhcs_gpu::dem::real::Real;
use granhcs_gpu::state::initial_state;

const STEPS_PER_ITERATION: u64 = 100;

fn bench_engine<R: Real>(c: &mut Criterion, n: usize, phi: f64) {
    let state = initial_state(n, phi, 1.0, 1).expect("initial state");
    let mut engine = DemCpu::<R>::new(&state, &DemConfig::default()).expect("engine");
    // Warm up past the first rebuilds so the lists have their steady-state size.
    engine.advance(500).expect("warm-up");
    let mut group = c.benchmark_group(format!("dem-cpu/{}", R::NAME));
    group.throughput(Throughput::Elements(n as u64 * STEPS_PER_ITERATION));
    group.sample_size(10);
    group.bench_function(BenchmarkId::new(format!("phi={phi}"), n), |b| {
        b.iter(|| engine.advance(STEPS_PER_ITERATION).expect("step"))
    });
    group.finish();
}

fn dem_step(c: &mut Criterion) {
    let mut sizes = vec![2096, 20_000];
    if std::env::var_os("GRANHCS_BENCH_LARGE").is_some() {
        sizes.push(200_000);
    }
    for &n in &sizes {
        for phi in [0.05, 0.15] {
            bench_engine::<f32>(c, n, phi);
            bench_engine::<f64>(c, n, phi);
        }
    }
}

criterion_group!(benches, dem_step);
criterion_main!(benches);
