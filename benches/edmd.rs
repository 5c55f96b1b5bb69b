//! edmd throughput: collisions per second on one core by queue × N × φ × e, after an elastic
//! melt of 10 cpp (untimed), with velocities rescaled to T0 after every timed batch as the run
//! protocol does (rescale cost included). `cargo bench --profile release --no-default-features
//! --bench edmd`; set EDMD_BENCH_QUICK=1 for N ≤ 10⁴ only. The BENCHMARKS.md table comes from
//! `examples/edmd_rate.rs`, which reports CPU time (the build host is shared).

#![expect(
    missing_docs,
    reason = "criterion_group! generates an undocumented pub fn"
)]

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use granhcs_gpu::edmd::{CalendarQueue, Edmd, EdmdConfig, EventQueue, HeapQueue, RunEnd};
use granhcs_gpu::state::initial_state;

/// A melted engine at restitution `e`.
fn melted<Q: EventQueue>(n: usize, phi: f64, e: f64, q: Q) -> Edmd<Q> {
    let state = initial_state(n, phi, 1.0, 1).expect("initial state");
    let mut sim = Edmd::new(&state, EdmdConfig::elastic(), q).expect("engine");
    sim.run_collisions(5 * n as u64, |_| {});
    sim.set_restitution(e).expect("e");
    sim
}

fn bench_queue<Q: EventQueue>(c: &mut Criterion, name: &str, make: fn() -> Q) {
    let quick = std::env::var_os("EDMD_BENCH_QUICK").is_some();
    let mut group = c.benchmark_group(format!("edmd/{name}"));
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    let batch = 20_000u64;
    group.throughput(Throughput::Elements(batch));
    let sizes: &[usize] = if quick {
        &[2096, 10_000]
    } else {
        &[2096, 10_000, 100_000]
    };
    for &n in sizes {
        for phi in [0.05, 0.15] {
            for e in [1.0, 0.25] {
                let mut sim = melted(n, phi, e, make());
                let id = BenchmarkId::from_parameter(format!("N={n}/phi={phi}/e={e}"));
                group.bench_function(id, |b| {
                    b.iter_custom(|iters| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            let target = sim.collisions() + batch;
                            if sim.run_collisions(target, |_| {}) != RunEnd::Reached {
                                // Collapse: start again from a fresh melt (outside the timing
                                // would be fairer, but collapse-free systems are the ones to
                                // compare; BENCHMARKS.md says which collapsed).
                                sim = melted(n, phi, e, make());
                            }
                            let t = sim.temperature();
                            sim.scale_velocities((1.0 / t).sqrt());
                        }
                        t0.elapsed()
                    })
                });
            }
        }
    }
    group.finish();
}

fn edmd(c: &mut Criterion) {
    bench_queue(c, "calendar", CalendarQueue::new);
    bench_queue(c, "heap", HeapQueue::new);
}

criterion_group!(benches, edmd);
criterion_main!(benches);
