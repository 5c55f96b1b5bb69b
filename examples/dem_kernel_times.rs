//! Where a dem-cpu step's time goes: each unfused kernel timed on its own, then the fused fast
//! path (`DemCpu::advance`) against the kernel-by-kernel path (`DemCpu::step`), in interleaved
//! rounds on one thread, by process CPU time (robust to other processes' load, not to their
//! cache pollution).
//!
//! `cargo run --release --no-default-features --example dem_kernel_times -- N PHI SOFTNESS STEPS [f32|f64]`
//! (defaults 19652 0.15 0.0481 2000 f64: the LAMMPS side-by-side system of BENCHMARKS.md).
use std::time::Instant;

use granhcs_gpu::dem::config::DemConfig;
use granhcs_gpu::dem::cpu::fast::{rebuild_bound, Simd};
use granhcs_gpu::dem::cpu::mirror::{kick, kick_drift, reorder};
use granhcs_gpu::dem::cpu::{DemCpu, ListBuild};
use granhcs_gpu::dem::real::Real;
use granhcs_gpu::machine::process_cpu_s;
use granhcs_gpu::state::initial_state;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: f64| a.get(i).map_or(d, |s| s.parse().expect("a number"));
    let (n, phi, eps, steps) = (
        arg(1, 19652.0) as usize,
        arg(2, 0.15),
        arg(3, 0.0481),
        arg(4, 2000.0) as u64,
    );
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("pool");
    match a.get(5).map(String::as_str) {
        Some("f32") => measure::<f32>(n, phi, eps, steps),
        _ => measure::<f64>(n, phi, eps, steps),
    }
}

fn measure<R: Real>(n: usize, phi: f64, eps: f64, steps: u64) {
    let state = initial_state(n, phi, 1.0, 1).expect("state");
    // SKIN=s overrides the default auto_skin (for tuning it).
    let skin = std::env::var("SKIN")
        .ok()
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().expect("SKIN: a number"));
    let config = DemConfig {
        softness: eps,
        steps_per_contact: 50.0,
        skin,
        ..DemConfig::default()
    };
    let mut engine = DemCpu::<R>::new(&state, &config).expect("engine");
    engine.advance(300).expect("warm-up");
    let particle_steps = n as f64 * steps as f64;
    println!(
        "N {n}, phi {phi}, softness {eps}, {}, skin {:.3} d, list capacity {}",
        R::NAME,
        engine.setup().skin,
        engine.setup().grid.max_neighbours
    );

    // 1. Each unfused kernel on its own (DemCpu::step's sequence, on a copy of the buffers).
    let (grid, sim) = (engine.setup().grid, engine.setup().sim);
    let mut b = engine.buffers().clone();
    let names = [
        "kick_drift",
        "max displacement",
        "rebuild",
        "contact_forces",
        "kick",
    ];
    let mut t = [0.0f64; 5];
    let mut rebuilds = 0;
    let half_skin = R::from_f64(0.5 * engine.setup().skin);
    rayon::scope(|_| {
        for _ in 0..steps {
            let t0 = Instant::now();
            kick_drift::kick_drift(
                &grid,
                &sim,
                &b.forces,
                &mut b.velocities,
                &mut b.positions,
                &mut b.displacement,
                &mut b.displacement_sq,
            );
            let t1 = Instant::now();
            let m = rebuild_bound::reduce_max_displacement(
                &grid,
                &b.displacement_sq,
                &mut b.displacement_partials,
            );
            let t2 = Instant::now();
            if m > half_skin * half_skin {
                rebuilds += 1;
                b.bin_cells(&grid, &sim);
                let k = &b.sorted_index;
                reorder::gather(&grid, k, &b.positions, &mut b.back.positions);
                reorder::gather(&grid, k, &b.velocities, &mut b.back.velocities);
                reorder::gather(&grid, k, &b.forces, &mut b.back.forces);
                std::mem::swap(&mut b.positions, &mut b.back.positions);
                std::mem::swap(&mut b.velocities, &mut b.back.velocities);
                std::mem::swap(&mut b.forces, &mut b.back.forces);
                b.build_lists(&grid, &sim, Simd::detect(), ListBuild::HalfStencil);
            }
            let t3 = Instant::now();
            b.contact_forces(&grid, &sim);
            let t4 = Instant::now();
            kick::kick(&grid, &sim, &b.forces, &mut b.velocities);
            let t5 = Instant::now();
            for (k, (x, y)) in [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5)]
                .iter()
                .enumerate()
            {
                t[k] += (*y - *x).as_secs_f64();
            }
        }
    });
    let list: u64 = b.neighbour_count.iter().map(|&c| u64::from(c)).sum();
    println!("unfused kernels ({rebuilds} rebuilds in {steps} steps, {:.2} list entries per particle), wall ns per particle-step:", list as f64 / n as f64);
    for (k, name) in names.iter().enumerate() {
        println!("  {name:>16}: {:6.2}", t[k] / particle_steps * 1e9);
    }

    // 2. Fused (advance) against kernel by kernel (step + check), interleaved, best of 5 rounds.
    let mut slow = engine.clone();
    let mut best = [f64::INFINITY; 2];
    for _ in 0..5 {
        let c0 = process_cpu_s().expect("/proc");
        engine.advance(steps).expect("advance");
        let c1 = process_cpu_s().expect("/proc");
        rayon::scope(|_| {
            for s in 1..=steps {
                slow.step();
                if s % 10 == 0 || s == steps {
                    slow.check().expect("check");
                }
            }
        });
        let c2 = process_cpu_s().expect("/proc");
        best[0] = best[0].min(c1 - c0);
        best[1] = best[1].min(c2 - c1);
    }
    println!(
        "per CPU second, best of 5: fused {:.3e} particle-steps/s, kernel by kernel {:.3e} (fused/unfused {:.2}); load {}",
        particle_steps / best[0],
        particle_steps / best[1],
        best[1] / best[0],
        std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split(' ').next().unwrap_or("?")
    );
}
