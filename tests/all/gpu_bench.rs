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

use granhcs_gpu::dem::config::DemConfig;
use granhcs_gpu::dem::gpu::{DemGpu, DemKernels};
use granhcs_gpu::precision::Precision;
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
    // The A/B switches in force (GRANHCS_GPU_VARIANTS; "none" is the default shapes).
    println!("variants: {}", kernels.variants().names());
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

/// CPU seconds of this process so far (all threads: lavapipe's workers and rayon's alike;
/// [`granhcs_gpu::machine::process_cpu_s`], NaN where the platform has no such clock). On a
/// shared host the wall clock measures the share of the cores a run got; CPU seconds per
/// particle-step measure the work, whatever the load.
fn cpu_seconds() -> f64 {
    granhcs_gpu::machine::process_cpu_s().unwrap_or(f64::NAN)
}

/// Wall and CPU seconds of `f`.
fn timed(f: impl FnOnce()) -> (f64, f64) {
    let (t, c) = (Instant::now(), cpu_seconds());
    f();
    (t.elapsed().as_secs_f64(), cpu_seconds() - c)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
#[ignore = "measurement: ~2 min on lavapipe; BENCHMARKS.md (dem-gpu): dem-gpu against dem-cpu"]
fn measure_dem_gpu_throughput_against_dem_cpu() {
    let Some(ctx) = gpu_or_skip("measure_dem_gpu_throughput_against_dem_cpu") else {
        return;
    };
    println!("adapter: {}", ctx.adapter.name);
    let kernels = std::sync::Arc::new(DemKernels::new(&ctx, Precision::F32).unwrap());
    let cfg = DemConfig {
        e: 0.4,
        softness: 0.01,
        ..Default::default()
    };
    let rounds = env_u64("GRANHCS_BENCH_ROUNDS", 3) as usize;
    let cases = [(2096, 0.05), (2096, 0.15), (20_000, 0.05), (20_000, 0.15)];
    for (n, phi) in cases {
        let state = initial_state(n, phi, 1.0, SEED ^ 3).unwrap();
        // About 2·10⁷ particle-steps per timing: ~0.3 s of dem-cpu, ~1 s of dem-gpu.
        let steps = (20_000_000 / n as u64).max(100);
        let mut cpu = granhcs_gpu::dem::cpu::DemCpu::<f32>::new(&state, &cfg).unwrap();
        let mut gpu = DemGpu::<f32>::new(&ctx, kernels.clone(), &state, &cfg).unwrap();
        cpu.advance(100).unwrap();
        gpu.advance(100).unwrap();
        let ps = (n as u64 * steps) as f64;
        let (mut cw, mut cc, mut gw, mut gc, mut ratio) = (vec![], vec![], vec![], vec![], vec![]);
        // Alternate the engines so that both see the same load on the shared host.
        for _ in 0..rounds {
            let (w, c) = timed(|| {
                cpu.advance(steps).unwrap();
            });
            cw.push(ps / w);
            cc.push(ps / c);
            let (w2, c2) = timed(|| {
                gpu.advance(steps).unwrap();
            });
            gw.push(ps / w2);
            gc.push(ps / c2);
            ratio.push(w / w2);
        }
        println!(
            "N = {n}, φ = {phi}: dem-cpu {:.3e} particle-steps/s ({:.3e} per CPU second), \
             dem-gpu {:.3e} ({:.3e} per CPU second), dem-gpu/dem-cpu {:.2} (wall, median of \
             {rounds}), {:.2} (CPU seconds); dem-gpu rebuilds {} in {} steps, {} submits",
            median(cw.clone()),
            median(cc.clone()),
            median(gw.clone()),
            median(gc.clone()),
            median(ratio),
            median(gc) / median(cc),
            gpu.rebuilds(),
            gpu.steps(),
            gpu.submits()
        );
    }
    for b in [4u64, 16] {
        let states: Vec<ParticleState> = (0..b)
            .map(|r| initial_state(2096, 0.15, 1.0, SEED ^ (100 + r)).unwrap())
            .collect();
        let mut gpu = DemGpu::<f32>::new_batch(&ctx, kernels.clone(), &states, &cfg).unwrap();
        gpu.advance(100).unwrap();
        let steps = 20_000_000 / (2096 * b);
        let (w, c) = timed(|| {
            gpu.advance(steps).unwrap();
        });
        let ps = (2096 * b * steps) as f64;
        println!(
            "B = {b} × 2096, φ = 0.15: dem-gpu batch {:.3e} particle-steps/s ({:.3e} per CPU \
             second)",
            ps / w,
            ps / c
        );
    }
}

#[test]
#[ignore = "measurement: ~20 s on lavapipe; where a dem-gpu step spends its time"]
fn measure_dem_gpu_time_per_kernel() {
    use granhcs_gpu::dem::gpu::KernelRun;
    let Some(ctx) = gpu_or_skip("measure_dem_gpu_time_per_kernel") else {
        return;
    };
    let kernels = std::sync::Arc::new(DemKernels::new(&ctx, Precision::F32).unwrap());
    let cfg = DemConfig {
        e: 0.4,
        softness: 0.01,
        ..Default::default()
    };
    for n in [2096, 20_000] {
        let state = initial_state(n, 0.15, 1.0, SEED ^ 3).unwrap();
        let mut gpu = DemGpu::<f32>::new(&ctx, kernels.clone(), &state, &cfg).unwrap();
        gpu.advance(50).unwrap();
        let steps = 400;
        let (w, c) = timed(|| {
            gpu.advance(steps).unwrap();
        });
        println!(
            "N = {n}: a whole step {:.1} µs ({:.1} CPU µs), {} rebuilds so far",
            w * 1e6 / steps as f64,
            c * 1e6 / steps as f64,
            gpu.rebuilds()
        );
        // The same in submits of one check each (10 steps), as advance_to_cpp records them
        // (the run protocol and `bench`): the per-submit cost of waiting for the device.
        let (w, c) = timed(|| {
            for _ in 0..steps / 10 {
                gpu.advance(10).unwrap();
            }
        });
        println!(
            "N = {n}: a whole step in submits of 10 {:.1} µs ({:.1} CPU µs)",
            w * 1e6 / steps as f64,
            c * 1e6 / steps as f64,
        );
        // Each kernel recorded `reps` times in one pass, one submit: the time per dispatch
        // without the per-submit cost (and, for the indirect rebuild, with zero workgroups: the
        // cost of the empty dispatches of a step without a rebuild).
        for which in [
            KernelRun::KickDrift,
            KernelRun::RebuildTest,
            KernelRun::IndirectRebuild,
            KernelRun::ContactForces,
            KernelRun::Kick,
            KernelRun::ForceKickDrift,
            KernelRun::ForceKick,
            KernelRun::Reduce,
            KernelRun::CellCount,
            KernelRun::CellScan,
            KernelRun::CellScatter,
            KernelRun::Reorder,
            KernelRun::NeighbourBuild,
        ]
        .into_iter()
        .filter(|w| {
            std::env::var("GRANHCS_BENCH_KERNELS")
                .map_or(true, |k| k.split(',').any(|k| format!("{w:?}") == k))
        }) {
            let reps = env_u64("GRANHCS_BENCH_REPS", 100) as u32;
            gpu.run_kernel_repeated(which, 1);
            let _ = gpu.read::<u32>(&gpu.buffers().stats).unwrap();
            let (w, c) = timed(|| {
                gpu.run_kernel_repeated(which, reps);
                let _ = gpu.read::<u32>(&gpu.buffers().stats).unwrap();
            });
            println!(
                "N = {n}: {which:?}: {:.1} µs ({:.1} CPU µs) per recording",
                w * 1e6 / f64::from(reps),
                c * 1e6 / f64::from(reps)
            );
        }
    }
}

/// The kernel of [`measure_storage_and_uniform_reads`]: v and a copy of x stored per particle
/// (the stores of any one-pass step), x_i read as `OWN` and, with `GATHER`, x at a listed index
/// read as `OTHER`. `x[…]` reads a storage buffer, `xu[…]` a uniform one (4096 vectors, 64 KiB:
/// lavapipe's maxUniformBufferRange), `f32(…)` reads nothing.
const ACCESS_KERNEL: &str = r#"
@group(0) @binding(0) var<storage, read> x: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> v: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> list: array<u32>;
@group(0) @binding(3) var<storage, read_write> x_out: array<vec4<f32>>;
@group(0) @binding(4) var<uniform> xu: array<vec4<f32>, 4096>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = g.x;
    if i >= arrayLength(&v) { return; }
    let xi = OWN;
    var f = vec4<f32>(0.0);
    if GATHER {
        let j = list[i];
        let r = xi - OTHER;
        if dot(r, r) < 1.0 { f = r; }
    }
    let vi = v[i] * 0.999 + f * 1e-3;
    v[i] = vi;
    x_out[i] = xi + vi * 1e-3;
}
"#;

#[test]
#[ignore = "measurement: ~5 s on lavapipe; BENCHMARKS.md (dem-gpu): storage against uniform reads"]
fn measure_storage_and_uniform_reads() {
    use wgpu::util::DeviceExt;
    let Some(ctx) = gpu_or_skip("measure_storage_and_uniform_reads") else {
        return;
    };
    let dev = &ctx.device;
    let n = env_u64("GRANHCS_BENCH_N", 200_000) as u32;
    println!(
        "{} ({}), N = {n}",
        ctx.adapter.name, ctx.adapter.driver_info
    );
    let data: Vec<f32> = (0..4 * n).map(|k| (k % 97) as f32).collect();
    let list: Vec<u32> = (0..n).map(|k| (k * 7919 + 13) % n).collect();
    let buffer = |bytes: &[u8], usage| {
        dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytes,
            usage,
        })
    };
    let storage = wgpu::BufferUsages::STORAGE;
    let buffers = [
        buffer(bytemuck::cast_slice(&data), storage),
        buffer(bytemuck::cast_slice(&data), storage),
        buffer(bytemuck::cast_slice(&list), storage),
        buffer(bytemuck::cast_slice(&data), storage),
        buffer(
            bytemuck::cast_slice(&data[..4 * 4096]),
            wgpu::BufferUsages::UNIFORM,
        ),
    ];
    let variants = [
        ("no read of x", "vec4<f32>(f32(i))", "vec4<f32>(f32(j))"),
        ("x_i from storage", "x[i]", "x[j]"),
        // The same 64 KiB as the uniform reads, so that both gathers hit the same caches.
        ("x_i from storage, j < 4096", "x[i]", "x[j & 4095u]"),
        (
            "x_i from uniform, j < 4096",
            "xu[i & 4095u]",
            "xu[j & 4095u]",
        ),
    ];
    for gather in [false, true] {
        for (name, own, other) in variants {
            let source = ACCESS_KERNEL
                .replace("OWN", own)
                .replace("OTHER", other)
                .replace("GATHER", if gather { "true" } else { "false" });
            let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: None,
                source: wgpu::ShaderSource::Wgsl(source.as_str().into()),
            });
            let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: None,
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            });
            // The automatic layout holds only the bindings the body names.
            let body = &source[source.find("fn main").unwrap()..];
            let entries: Vec<_> = ["x[", "v[", "list[", "x_out[", "xu["]
                .iter()
                .zip(&buffers)
                .enumerate()
                .filter(|(_, (name, _))| body.contains(*name))
                .map(|(b, (_, buf))| wgpu::BindGroupEntry {
                    binding: b as u32,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            let bind_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            });
            let dispatches = (40 * 200_000 / n).max(10);
            let run = |dispatches: u32| {
                let mut encoder = dev.create_command_encoder(&Default::default());
                for _ in 0..dispatches {
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    pass.dispatch_workgroups(n.div_ceil(64), 1, 1);
                }
                ctx.queue.submit([encoder.finish()]);
                dev.poll(wgpu::PollType::wait_indefinitely()).unwrap();
            };
            run(3);
            let per_particle = 1e9 / (f64::from(dispatches) * f64::from(n));
            let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
            for _ in 0..5 {
                let (w, c) = timed(|| run(dispatches));
                wall = wall.min(w * per_particle);
                cpu = cpu.min(c * per_particle);
            }
            let what = if gather { " + a gather" } else { "" };
            println!(
                "{name}{what}: {cpu:.1} ns of CPU, {wall:.1} ns wall per particle (best of 5)"
            );
        }
    }
}
