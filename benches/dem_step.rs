//! Criterion benchmark of the dem-cpu and dem-gpu steps: particle-steps per second by N, φ and
//! precision, and dem-gpu batches of B × 2096.
//!
//! `cargo bench --no-default-features --bench dem_step` for dem-cpu alone; with the default
//! features the dem-gpu groups run on the adapter wgpu picks (skipped, with a line saying so, when
//! there is none). Add `-- --quick` for a fast look; `GRANHCS_BENCH_LARGE=1` adds N = 2·10⁵ (and
//! 10⁶ for dem-gpu). Each iteration advances 100 steps (with the engine's
//! checks and rescaling every 10) at e = 0.4, ε = 0.01, S = 50 and the default skin; criterion's
//! throughput line is particle-steps per second. Threads: rayon's default, or RAYON_NUM_THREADS;
//! `GRANHCS_BENCH_THREADS=1,2` runs dem-cpu once per listed count, each in its own rayon pool
//! (group `dem-cpu/PRECISION/tT`), so 1 and 2 threads are measured in the same run (issue 5
//! item 6). The side-by-side comparison with LAMMPS is `scripts/peers/lammps.sh`.
#![expect(
    missing_docs,
    reason = "criterion_group! generates an undocumented pub fn"
)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use granhcs_gpu::dem::config::DemConfig;
use granhcs_gpu::dem::cpu::DemCpu;
use granhcs_gpu::dem::real::Real;
use granhcs_gpu::state::initial_state;

const STEPS_PER_ITERATION: u64 = 100;

fn bench_engine<R: Real>(c: &mut Criterion, n: usize, phi: f64, threads: Option<usize>) {
    let state = initial_state(n, phi, 1.0, 1).expect("initial state");
    let mut engine = DemCpu::<R>::new(&state, &DemConfig::default()).expect("engine");
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        builder = builder.num_threads(t);
    }
    let pool = builder.build().expect("thread pool");
    // Warm up past the first rebuilds so the lists have their steady-state size.
    pool.install(|| engine.advance(500)).expect("warm-up");
    let name = match threads {
        Some(t) => format!("dem-cpu/{}/t{t}", R::NAME),
        None => format!("dem-cpu/{}", R::NAME),
    };
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(n as u64 * STEPS_PER_ITERATION));
    group.sample_size(10);
    group.bench_function(BenchmarkId::new(format!("phi={phi}"), n), |b| {
        b.iter(|| {
            pool.install(|| engine.advance(STEPS_PER_ITERATION))
                .expect("step")
        })
    });
    group.finish();
}

fn dem_step(c: &mut Criterion) {
    let mut sizes = vec![2096, 20_000];
    if std::env::var_os("GRANHCS_BENCH_LARGE").is_some() {
        sizes.push(200_000);
    }
    let threads: Vec<Option<usize>> = match std::env::var("GRANHCS_BENCH_THREADS") {
        Ok(list) => list
            .split(',')
            .map(|t| {
                Some(
                    t.trim()
                        .parse()
                        .expect("GRANHCS_BENCH_THREADS: a comma list of counts"),
                )
            })
            .collect(),
        Err(_) => vec![None],
    };
    for &n in &sizes {
        for phi in [0.05, 0.15] {
            for &t in &threads {
                bench_engine::<f32>(c, n, phi, t);
                bench_engine::<f64>(c, n, phi, t);
            }
        }
    }
}

/// dem-gpu at `n` particles (× `replicas`): the same scene and iteration as dem-cpu. Each
/// iteration ends with the engine's own readback of its checks, so it waits for the device.
#[cfg(feature = "gpu")]
fn bench_gpu<R: Real>(
    c: &mut Criterion,
    ctx: &granhcs_gpu::gpu::GpuContext,
    kernels: &std::sync::Arc<granhcs_gpu::dem::gpu::DemKernels>,
    n: usize,
    phi: f64,
    replicas: usize,
) {
    use granhcs_gpu::dem::gpu::DemGpu;
    let states: Vec<_> = (0..replicas)
        .map(|r| initial_state(n, phi, 1.0, 1 + r as u64).expect("initial state"))
        .collect();
    let mut engine = DemGpu::<R>::new_batch(ctx, kernels.clone(), &states, &DemConfig::default())
        .expect("engine");
    engine.advance(500).expect("warm-up");
    let name = format!("dem-gpu/{}/{}", R::NAME, ctx.adapter.name);
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(
        (n * replicas) as u64 * STEPS_PER_ITERATION,
    ));
    group.sample_size(10);
    let id = if replicas == 1 {
        BenchmarkId::new(format!("phi={phi}"), n)
    } else {
        BenchmarkId::new(format!("phi={phi}/batch"), format!("{replicas}x{n}"))
    };
    group.bench_function(id, |b| {
        b.iter(|| engine.advance(STEPS_PER_ITERATION).expect("step"))
    });
    group.finish();
}

#[cfg(feature = "gpu")]
fn dem_gpu_step(c: &mut Criterion) {
    use granhcs_gpu::dem::gpu::DemKernels;
    use granhcs_gpu::gpu::GpuContext;
    use granhcs_gpu::precision::Precision;
    granhcs_gpu::gpu::quiet_vulkan_loader();
    let ctx = match GpuContext::new(None) {
        Ok(ctx) => ctx,
        Err(err) => {
            eprintln!("dem-gpu benchmarks skipped: {err}");
            return;
        }
    };
    let mut sizes = vec![2096, 20_000];
    if std::env::var_os("GRANHCS_BENCH_LARGE").is_some() {
        sizes.extend([200_000, 1_000_000]);
    }
    let f32_kernels = std::sync::Arc::new(DemKernels::new(&ctx, Precision::F32).expect("kernels"));
    for &n in &sizes {
        bench_gpu::<f32>(c, &ctx, &f32_kernels, n, 0.15, 1);
    }
    bench_gpu::<f32>(c, &ctx, &f32_kernels, 2096, 0.15, 16);
    if ctx.has_f64() {
        let f64_kernels =
            std::sync::Arc::new(DemKernels::new(&ctx, Precision::F64).expect("kernels"));
        bench_gpu::<f64>(c, &ctx, &f64_kernels, 2096, 0.15, 1);
    }
}

#[cfg(feature = "gpu")]
criterion_group!(benches, dem_step, dem_gpu_step);
#[cfg(not(feature = "gpu"))]
criterion_group!(benches, dem_step);
criterion_main!(benches);
