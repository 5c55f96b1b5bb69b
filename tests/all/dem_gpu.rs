//! The GPU soft-sphere engine (dem-gpu) against dem-cpu: every kernel on dem-cpu's own input
//! (binning equal up to order within a cell, the multi-level scan exact for 1, 2 and 3 levels,
//! scatter and reorder exact, lists equal as sets, forces within a named tolerance, one
//! integration step within round-off, reductions, the rebuild decision; the mode sums against
//! spectra::direct), whole runs against dem-cpu (f32 within drift, f64 within 1e-9 over 1000
//! steps), and the overflow and NaN stops.
//! Outputs are poisoned (0xFF bytes: NaN or u32::MAX) before each dispatch.

use std::sync::{Arc, OnceLock};

use granhcs_gpu::dem::config::DemConfig;
use granhcs_gpu::dem::cpu::mirror::cell_scan::exclusive_scan_serial;
use granhcs_gpu::dem::cpu::mirror::{
    cell_count, cell_rank, cell_scatter, contact_forces, kick, kick_drift, neighbour_build,
    reduce_final, reduce_particles,
};
use granhcs_gpu::dem::cpu::DemCpu;
use granhcs_gpu::dem::error::DemError;
use granhcs_gpu::dem::gpu::{
    precision_of, DemGpu, DemGpuError, DemKernels, GpuVariants, KernelRun,
};
use granhcs_gpu::dem::params::workgroups;
use granhcs_gpu::dem::real::{Real, Vec4};
use granhcs_gpu::dem::reduction::Reduction;
use granhcs_gpu::dem::setup::RunSetup;
use granhcs_gpu::gpu::GpuContext;
use granhcs_gpu::precision::Precision;
use granhcs_gpu::state::{initial_state, minimum_image, ParticleState};

use crate::common::gpu_or_skip;

/// Forces: |F_gpu − F_cpu| ≤ RTOL · max_i |F_cpu,i| + [`driver_force_error`] per component (the
/// same pairs summed in the same order; the difference is fused multiply-adds and the rounding of
/// the device's sqrt and division).
const F32_FORCE_RTOL: f64 = 1e-5;
/// The same in f64.
const F64_FORCE_RTOL: f64 = 1e-12;

/// ulps of error a conforming driver may give `sqrt` (WGSL and Vulkan: inherited from
/// 1/inverseSqrt, that is inverseSqrt's 2 ulps plus the division's 2.5).
const SQRT_ULPS: f64 = 4.5;
/// ulps of error a conforming driver may give a division x/y (WGSL and Vulkan: 2.5).
const DIV_ULPS: f64 = 2.5;

/// The absolute force error a conforming driver's approximate sqrt and division allow, beyond the
/// correctly rounded arithmetic of dem-cpu (lavapipe rounds both correctly; a GPU need not). Per
/// pair, r = sqrt(r²) is off by SQRT_ULPS relative, so δ = d − r by SQRT_ULPS·ε·d absolute and
/// the spring k·δ by k·SQRT_ULPS·ε·d; n̂ = r·(1/r) is off by (SQRT_ULPS + DIV_ULPS + 1)·ε
/// relative, which moves the pair force |f| ≤ k·δ_max + γm·|v_rel|_max and the dashpot's
/// δ̇ = −n̂·v_rel by that much. A particle sums `max_contacts` pairs. ε is the precision's unit
/// roundoff (f32 2⁻²⁴ for values in [½, 1), here bounded by the machine epsilon, twice that).
fn driver_force_error(
    eps: f64,
    k: f64,
    gamma_m_eff: f64,
    deepest: f64,
    max_speed: f64,
    max_contacts: u32,
) -> f64 {
    let v_rel = 2.0 * max_speed;
    let n_hat = (SQRT_ULPS + DIV_ULPS + 1.0) * eps;
    let per_pair = k * SQRT_ULPS * eps * 1.0 // d = 1
        + n_hat * (k * deepest + gamma_m_eff * v_rel)
        + gamma_m_eff * n_hat * v_rel;
    f64::from(max_contacts) * per_pair
}

/// Seed of every state here.
const SEED: u64 = 0x6465_6d67_7075;

/// The kernels of one precision, compiled once for all tests (the device is shared too).
fn kernels(ctx: &GpuContext, precision: Precision) -> Arc<DemKernels> {
    static F32: OnceLock<Arc<DemKernels>> = OnceLock::new();
    static F64: OnceLock<Arc<DemKernels>> = OnceLock::new();
    let cell = match precision {
        Precision::F32 => &F32,
        Precision::F64 => &F64,
    };
    cell.get_or_init(|| Arc::new(DemKernels::new(ctx, precision).unwrap()))
        .clone()
}

fn config(softness: f64) -> DemConfig {
    DemConfig {
        e: 0.7,
        softness,
        ..Default::default()
    }
}

/// Both engines on one state.
fn engines<R: Real>(
    ctx: &GpuContext,
    state: &ParticleState,
    config: &DemConfig,
) -> (DemCpu<R>, DemGpu<R>) {
    let cpu = DemCpu::<R>::new(state, config).unwrap();
    let gpu = DemGpu::<R>::new(ctx, kernels(ctx, precision_of::<R>()), state, config).unwrap();
    assert_eq!(
        cpu.setup().grid,
        gpu.setup().grid,
        "the same run parameters"
    );
    assert_eq!(cpu.setup().sim, gpu.setup().sim);
    (cpu, gpu)
}

fn max_abs<R: Real>(v: &[Vec4<R>]) -> f64 {
    v.iter()
        .flat_map(|x| x[..3].iter().map(|c| c.to_f64().abs()))
        .fold(0.0, f64::max)
}

fn max_diff<R: Real>(a: &[Vec4<R>], b: &[Vec4<R>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c].to_f64() - y[c].to_f64()).abs()))
        .fold(0.0, f64::max)
}

/// Every kernel of dem-gpu on dem-cpu's buffers after some steps of a gas with contacts.
fn every_kernel_matches_dem_cpu<R: Real>(ctx: &GpuContext, force_rtol: f64) {
    let name = R::NAME;
    let state = initial_state(1000, 0.15, 1.0, SEED).unwrap();
    let (mut cpu, gpu) = engines::<R>(ctx, &state, &config(0.05));
    cpu.advance(40).unwrap();
    let (grid, sim) = (cpu.setup().grid, cpu.setup().sim);
    let n = grid.n as usize;
    let cells = grid.n_cells as usize;
    let c = cpu.buffers().clone();
    let g = gpu.buffers();

    // cell_count: cells exact, counts exact, slots a permutation 0..count within each cell.
    let (mut cell_of, mut cell_slot) = (vec![0u32; n], vec![0u32; n]);
    let mut counts = vec![0u32; cells];
    cell_count::cell_count(
        &grid,
        &sim,
        &c.positions,
        &mut cell_of,
        &mut cell_slot,
        &mut counts,
    );
    gpu.write(&g.positions, &c.positions);
    gpu.write(&g.cell_counts, &vec![0u32; cells + 1]);
    gpu.poison(&g.cell_of);
    gpu.poison(&g.cell_slot);
    gpu.run_kernel(KernelRun::CellCount);
    let gpu_cell_of: Vec<u32> = gpu.read(&g.cell_of).unwrap();
    let gpu_slot: Vec<u32> = gpu.read(&g.cell_slot).unwrap();
    let gpu_counts: Vec<u32> = gpu.read(&g.cell_counts).unwrap();
    assert_eq!(gpu_cell_of, cell_of, "{name}: cell_of");
    assert_eq!(&gpu_counts[..cells], &counts[..], "{name}: counts");
    assert_eq!(gpu_counts[cells], 0);
    let mut seen = vec![Vec::new(); cells];
    for i in 0..n {
        seen[cell_of[i] as usize].push(gpu_slot[i]);
    }
    for (cell, slots) in seen.iter_mut().enumerate() {
        slots.sort_unstable();
        assert_eq!(
            *slots,
            (0..counts[cell]).collect::<Vec<_>>(),
            "{name}: slots of {cell}"
        );
    }

    // cell_scan: exact, and the counts consumed.
    gpu.poison(&g.cell_start);
    gpu.run_kernel(KernelRun::CellScan);
    let starts: Vec<u32> = gpu.read(&g.cell_start).unwrap();
    assert_eq!(starts, exclusive_scan_serial(&counts), "{name}: scan");
    let left: Vec<u32> = gpu.read(&g.cell_counts).unwrap();
    assert!(left.iter().all(|&x| x == 0), "{name}: counts not consumed");

    // cell_scatter on dem-cpu's slots: exact.
    let mut sorted = vec![0u32; n];
    cell_scatter::cell_scatter(&grid, &cell_of, &cell_slot, &starts, &mut sorted);
    gpu.write(&g.cell_of, &cell_of);
    gpu.write(&g.cell_slot, &cell_slot);
    gpu.poison(&g.sorted_index);
    gpu.run_kernel(KernelRun::CellScatter);
    assert_eq!(
        gpu.read::<u32>(&g.sorted_index).unwrap(),
        sorted,
        "{name}: scatter"
    );

    // cell_rank: from slots in another order within each cell (reversed, as atomics could have
    // landed), scattered, the rank of index in each cell is dem-cpu's slot exactly (its serial
    // cell_count runs in index order), on the GPU and in the mirror; scattered again by those
    // ranks, the sorted index is dem-cpu's.
    let reversed: Vec<u32> = (0..n)
        .map(|i| counts[cell_of[i] as usize] - 1 - cell_slot[i])
        .collect();
    let mut unordered = vec![0u32; n];
    cell_scatter::cell_scatter(&grid, &cell_of, &reversed, &starts, &mut unordered);
    assert_ne!(
        unordered, sorted,
        "{name}: a cell with two particles, reversed"
    );
    let mut ranks = vec![0u32; n];
    cell_rank::cell_rank(&grid, &cell_of, &starts, &unordered, &mut ranks);
    assert_eq!(ranks, cell_slot, "{name}: mirror cell_rank");
    gpu.write(&g.cell_slot, &reversed);
    gpu.run_kernel(KernelRun::CellScatter);
    assert_eq!(gpu.read::<u32>(&g.sorted_index).unwrap(), unordered);
    gpu.poison(&g.cell_slot);
    gpu.run_kernel(KernelRun::CellRank);
    assert_eq!(
        gpu.read::<u32>(&g.cell_slot).unwrap(),
        cell_slot,
        "{name}: cell_rank"
    );
    gpu.run_kernel(KernelRun::CellScatter);
    assert_eq!(
        gpu.read::<u32>(&g.sorted_index).unwrap(),
        sorted,
        "{name}: scatter by rank"
    );

    // reorder through that index: exact copies.
    let ids: Vec<u32> = (0..n as u32).map(|i| i * 7 + 3).collect();
    gpu.write(&g.velocities, &c.velocities);
    gpu.write(&g.forces, &c.forces);
    gpu.write(&g.collisions, &c.collisions);
    gpu.write(&g.max_overlap, &c.max_overlap);
    gpu.write(&g.particle_id, &ids);
    for b in &g.back {
        gpu.poison(b);
    }
    gpu.run_kernel(KernelRun::Reorder);
    let gather =
        |v: &[Vec4<R>]| -> Vec<Vec4<R>> { sorted.iter().map(|&s| v[s as usize]).collect() };
    assert_eq!(
        gpu.read::<Vec4<R>>(&g.positions).unwrap(),
        gather(&c.positions)
    );
    assert_eq!(
        gpu.read::<Vec4<R>>(&g.velocities).unwrap(),
        gather(&c.velocities)
    );
    assert_eq!(gpu.read::<Vec4<R>>(&g.forces).unwrap(), gather(&c.forces));
    let id_read: Vec<u32> = gpu.read(&g.particle_id).unwrap();
    assert_eq!(
        id_read,
        sorted.iter().map(|&s| ids[s as usize]).collect::<Vec<_>>()
    );

    // neighbour_build on dem-cpu's last build (positions at build, cell starts): counts exact,
    // lists equal as sets, positions at build copied, displacements zeroed, the flag = max count.
    let cap = grid.max_neighbours as usize;
    let mut counts_nb = vec![0u32; n];
    let mut lists = vec![0u32; n * cap];
    let mut at_build = vec![[R::ZERO; 4]; n];
    let mut moved = vec![[R::ONE; 4]; n];
    neighbour_build::neighbour_build(
        &grid,
        &sim,
        &c.position_at_build,
        &c.cell_start,
        &mut counts_nb,
        &mut lists,
        &mut at_build,
        &mut moved,
        granhcs_gpu::dem::cpu::fast::Simd::detect(),
    );
    gpu.write(&g.positions, &c.position_at_build);
    gpu.write(&g.cell_start, &c.cell_start);
    gpu.write(&g.stats, &[0u32]);
    for b in [
        &g.neighbour_count,
        &g.neighbours,
        &g.position_at_build,
        &g.displacement,
    ] {
        gpu.poison(b);
    }
    gpu.run_kernel(KernelRun::NeighbourBuild);
    let gpu_counts_nb: Vec<u32> = gpu.read(&g.neighbour_count).unwrap();
    assert_eq!(gpu_counts_nb, counts_nb, "{name}: neighbour counts");
    let gpu_lists: Vec<u32> = gpu.read_lists().unwrap();
    for i in 0..n {
        let k = counts_nb[i] as usize;
        assert!(k <= cap);
        let mut a = gpu_lists[i * cap..i * cap + k].to_vec();
        let mut b = lists[i * cap..i * cap + k].to_vec();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b, "{name}: list of {i}");
    }
    // The positions at build carry the list length in w (force_kick_drift reads both in one
    // load); dem-cpu's hold 0 there.
    let gpu_at_build: Vec<Vec4<R>> = gpu.read(&g.position_at_build).unwrap();
    for (i, (a, b)) in gpu_at_build.iter().zip(&at_build).enumerate() {
        assert_eq!(a[..3], b[..3], "{name}: position at build of {i}");
        assert_eq!(
            a[3].to_f64(),
            f64::from(counts_nb[i]),
            "{name}: count in w of {i}"
        );
    }
    assert_eq!(gpu.read::<Vec4<R>>(&g.displacement).unwrap(), moved);
    let stats: Vec<u32> = gpu.read(&g.stats).unwrap();
    assert_eq!(
        stats[0],
        *counts_nb.iter().max().unwrap(),
        "{name}: overflow flag"
    );

    // contact_forces on dem-cpu's current positions, velocities and lists.
    let mut forces = vec![[R::ZERO; 4]; n];
    let mut contacts = vec![0u32; n];
    let mut collisions = c.collisions.clone();
    let mut overlap = c.max_overlap.clone();
    contact_forces::contact_forces(
        &grid,
        &sim,
        &c.positions,
        &c.velocities,
        &c.neighbour_count,
        &c.neighbours,
        &mut forces,
        &mut contacts,
        &mut collisions,
        &mut overlap,
    );
    gpu.write(&g.positions, &c.positions);
    gpu.write(&g.velocities, &c.velocities);
    gpu.write(&g.neighbour_count, &c.neighbour_count);
    gpu.write_lists(&c.neighbours);
    gpu.write(&g.collisions, &c.collisions);
    gpu.write(&g.max_overlap, &c.max_overlap);
    gpu.poison(&g.forces);
    gpu.poison(&g.contacts);
    gpu.run_kernel(KernelRun::ContactForces);
    let gpu_forces: Vec<Vec4<R>> = gpu.read(&g.forces).unwrap();
    let scale = max_abs(&forces);
    let err = max_diff(&gpu_forces, &forces);
    let driver = driver_force_error(
        R::EPSILON.to_f64(),
        sim.k.to_f64(),
        sim.gamma_m_eff.to_f64(),
        overlap.iter().fold(0.0, |m: f64, o| m.max(o.to_f64())),
        max_abs(&c.velocities),
        *contacts.iter().max().unwrap(),
    );
    println!(
        "{name}: forces: max |ΔF| = {err:.3e}, max |F| = {scale:.3e}, driver allowance {driver:.3e}"
    );
    assert!(contacts.iter().sum::<u32>() > 20, "a gas with contacts");
    assert!(
        err <= force_rtol * scale + driver,
        "{name}: force error {err:e} > {force_rtol:e}·{scale:e} + {driver:e}"
    );
    assert_eq!(
        gpu.read::<u32>(&g.contacts).unwrap(),
        contacts,
        "{name}: contacts"
    );
    assert_eq!(
        gpu.read::<u32>(&g.collisions).unwrap(),
        collisions,
        "{name}: collisions"
    );
    // δ = d − sqrt(r²): the driver's sqrt is good to SQRT_ULPS ulps of r ≤ d = 1 (below
    // SQRT_ULPS·ε), plus the subtraction's rounding: within 8ε.
    let gpu_overlap: Vec<R> = gpu.read(&g.max_overlap).unwrap();
    for (a, b) in gpu_overlap.iter().zip(&overlap) {
        assert!(
            (a.to_f64() - b.to_f64()).abs() <= (SQRT_ULPS + 3.5) * R::EPSILON.to_f64(),
            "{name}: overlap"
        );
    }

    // kick_drift and kick: one step within round-off (a few ulps of L and of |v|).
    let mut v = c.velocities.clone();
    let mut x = c.positions.clone();
    let mut disp = c.displacement.clone();
    let mut disp_sq = vec![R::ZERO; n];
    kick_drift::kick_drift(
        &grid,
        &sim,
        &forces,
        &mut v,
        &mut x,
        &mut disp,
        &mut disp_sq,
    );
    gpu.write(&g.forces, &forces);
    gpu.write(&g.velocities, &c.velocities);
    gpu.write(&g.positions, &c.positions);
    gpu.write(&g.displacement, &c.displacement);
    gpu.poison(&g.displacement_sq);
    gpu.run_kernel(KernelRun::KickDrift);
    let eps = R::EPSILON.to_f64();
    let l = sim.box_length.to_f64();
    let dv = max_diff(&gpu.read::<Vec4<R>>(&g.velocities).unwrap(), &v);
    let dx_all: Vec<Vec4<R>> = gpu.read(&g.positions).unwrap();
    let dx = dx_all
        .iter()
        .zip(&x)
        .flat_map(|(a, b)| {
            (0..3).map(move |k| {
                let d = (a[k].to_f64() - b[k].to_f64()).abs();
                d.min(l - d) // a wrap that rounds the other way is a distance near 0 or L
            })
        })
        .fold(0.0, f64::max);
    println!("{name}: kick_drift: max |Δv| = {dv:.3e}, max |Δx| = {dx:.3e}");
    assert!(
        dv <= 4.0 * eps * max_abs(&v),
        "{name}: kick_drift velocities {dv:e}"
    );
    assert!(dx <= 4.0 * eps * l, "{name}: kick_drift positions {dx:e}");
    let gpu_disp_sq: Vec<R> = gpu.read(&g.displacement_sq).unwrap();
    for (a, b) in gpu_disp_sq.iter().zip(&disp_sq) {
        assert!((a.to_f64() - b.to_f64()).abs() <= 8.0 * eps * b.to_f64().max(1e-30) + 1e-30);
    }
    kick::kick(&grid, &sim, &forces, &mut v);
    gpu.run_kernel(KernelRun::Kick);
    let dv = max_diff(&gpu.read::<Vec4<R>>(&g.velocities).unwrap(), &v);
    assert!(dv <= 8.0 * eps * max_abs(&v), "{name}: kick {dv:e}");

    // The reductions on dem-cpu's current buffers.
    gpu.write(&g.velocities, &c.velocities);
    gpu.write(&g.contacts, &c.contacts);
    gpu.write(&g.collisions, &c.collisions);
    gpu.write(&g.max_overlap, &c.max_overlap);
    let mut overlap = c.max_overlap.clone();
    let mut partials = vec![Reduction::default(); workgroups(n)];
    reduce_particles(
        &grid,
        &c.velocities,
        &c.contacts,
        &c.collisions,
        &mut overlap,
        &mut partials,
    );
    let want = reduce_final(&partials);
    let mut gpu = gpu;
    let got = gpu.reduce().unwrap();
    let rel = (got.kinetic_energy.to_f64() - want.kinetic_energy.to_f64()).abs()
        / want.kinetic_energy.to_f64();
    println!("{name}: reduction: KE relative difference {rel:.3e}");
    assert!(rel <= 64.0 * eps, "{name}: KE {rel:e}");
    for k in 0..3 {
        let d = (got.momentum[k].to_f64() - want.momentum[k].to_f64()).abs();
        assert!(
            d <= 64.0 * eps * (2.0 * want.kinetic_energy.to_f64()),
            "{name}: P{k} {d:e}"
        );
    }
    assert_eq!(got.contacts, want.contacts);
    assert_eq!(got.collisions, want.collisions);
    assert_eq!(got.max_overlap, want.max_overlap);
    assert!(got.finite);
    let reset: Vec<R> = gpu.read(&gpu.buffers().max_overlap).unwrap();
    assert!(reset.iter().all(|&o| o == R::ZERO), "max overlap reset");

    // The rebuild decision. kick_drift raises the flag iff a position lies more than skin/2 from
    // its position at the build (dem-cpu: the squared running displacement above (skin/2)², the
    // same displacement up to round-off; at rest, so the positions stay as written, one of them
    // moved across the periodic boundary: the minimum image counts); rebuild_test turns the
    // flag into the full arguments or zeros, consumes it and counts the rebuild.
    let g = gpu.buffers();
    let full: Vec<u32> = gpu.read(&g.full_args).unwrap();
    let threshold = sim.rebuild_displacement_sq.to_f64();
    let rest = vec![[R::ZERO; 4]; n];
    let l = sim.box_length.to_f64();
    let at_rest: Vec<Vec4<R>> = (0..n)
        .map(|i| {
            let x = l * (i as f64 + 0.5) / n as f64;
            [
                R::from_f64(x),
                R::from_f64(0.5 * l),
                R::from_f64(0.25 * l),
                R::ZERO,
            ]
        })
        .collect();
    for (d, rebuild) in [
        (threshold.sqrt() * 0.999, false),
        (threshold.sqrt() * 1.001, true),
    ] {
        // Everyone moved by d/2 along x since the build, particle n/2 by d along y, particle 0
        // by d/2 across x = 0.
        let mut built: Vec<Vec4<R>> = at_rest
            .iter()
            .map(|p| [R::from_f64(p[0].to_f64() - 0.5 * d), p[1], p[2], R::ZERO])
            .collect();
        built[n / 2] = [
            at_rest[n / 2][0],
            R::from_f64(0.5 * l - d),
            at_rest[n / 2][2],
            R::ZERO,
        ];
        built[0][0] = R::from_f64(at_rest[0][0].to_f64() - 0.5 * d + l);
        gpu.write(&g.forces, &rest);
        gpu.write(&g.velocities, &rest);
        gpu.write(&g.positions, &at_rest);
        gpu.write(&g.position_at_build, &built);
        gpu.write(&g.stats, &[0u32; 4]);
        gpu.run_kernel(KernelRun::KickDrift);
        let stats: Vec<u32> = gpu.read(&g.stats).unwrap();
        assert_eq!(stats[3], u32::from(rebuild), "{name}: flag for {d}");
        gpu.poison(&g.dispatch_args);
        gpu.run_kernel(KernelRun::RebuildTest);
        let args: Vec<u32> = gpu.read(&g.dispatch_args).unwrap();
        let expect: Vec<u32> = if rebuild {
            full.clone()
        } else {
            vec![0; full.len()]
        };
        assert_eq!(args, expect, "{name}: rebuild {rebuild}");
        let stats: Vec<u32> = gpu.read(&g.stats).unwrap();
        assert_eq!(
            (stats[1], stats[3]),
            (u32::from(rebuild), 0),
            "{name}: flag consumed"
        );
    }
}

#[test]
fn every_dem_gpu_kernel_matches_dem_cpu_in_f32() {
    let Some(ctx) = gpu_or_skip("every_dem_gpu_kernel_matches_dem_cpu_in_f32") else {
        return;
    };
    every_kernel_matches_dem_cpu::<f32>(&ctx, F32_FORCE_RTOL);
}

#[test]
fn every_dem_gpu_kernel_matches_dem_cpu_in_f64() {
    let Some(ctx) = gpu_or_skip("every_dem_gpu_kernel_matches_dem_cpu_in_f64") else {
        return;
    };
    assert!(ctx.has_f64(), "lavapipe has SHADER_F64");
    every_kernel_matches_dem_cpu::<f64>(&ctx, F64_FORCE_RTOL);
}

#[test]
fn the_multi_level_scan_is_exact_for_one_two_and_three_levels() {
    let Some(ctx) = gpu_or_skip("the_multi_level_scan_is_exact_for_one_two_and_three_levels")
    else {
        return;
    };
    // 217 cells + 1 (one workgroup), 1729 (two levels), 74 089 (> 256², three levels); none a
    // multiple of 256. Counts up to 9, a pattern with long runs of zeros like a dilute gas. (The
    // third was N = 2000 at φ = 0.008; its 42³ cells are above the cap of 16 per particle
    // since `granhcs_gpu::cells`, so 5000 spheres in a box of the same side.)
    for (n, phi, levels) in [(100, 0.1, 1), (1000, 0.15, 2), (5000, 0.02, 3)] {
        let state = initial_state(n, phi, 1.0, SEED).unwrap();
        let gpu = DemGpu::<f32>::with_law(
            &ctx,
            kernels(&ctx, Precision::F32),
            &state,
            granhcs_gpu::dem::contact_law::SpringDashpot::nominal(0.7, 0.05),
            0.001,
            0.2,
        )
        .unwrap();
        let g = gpu.buffers();
        assert_eq!(g.scan_grids.len(), levels, "N = {n}: {:?}", g.scan_grids);
        let cells = gpu.setup().grid.n_cells as usize;
        let mut counts: Vec<u32> = (0..cells as u32)
            .map(|i| {
                if i % 5 == 0 {
                    (i * 2_654_435_761) >> 28
                } else {
                    0
                }
            })
            .collect();
        counts.push(0);
        gpu.write(&g.cell_counts, &counts);
        gpu.poison(&g.cell_start);
        for b in g.scan_totals.iter().chain(&g.scan_outputs) {
            gpu.poison(b);
        }
        gpu.run_kernel(KernelRun::CellScan);
        let starts: Vec<u32> = gpu.read(&g.cell_start).unwrap();
        assert_eq!(
            starts,
            exclusive_scan_serial(&counts[..cells]),
            "{cells} cells"
        );
    }
}

/// Largest position (nearest image) and velocity differences between two states.
fn state_difference(a: &ParticleState, b: &ParticleState) -> (f64, f64) {
    let mut dx: f64 = 0.0;
    let mut dv: f64 = 0.0;
    for i in 0..a.n() {
        let r = minimum_image(a.positions[i] - b.positions[i], a.box_length);
        dx = dx.max(r.abs().max_element());
        dv = dv.max((a.velocities[i] - b.velocities[i]).abs().max_element());
    }
    (dx, dv)
}

fn run_against_dem_cpu<R: Real>(
    ctx: &GpuContext,
    steps: u64,
) -> (f64, f64, f64, DemCpu<R>, DemGpu<R>) {
    let state = initial_state(500, 0.1, 1.0, SEED ^ 1).unwrap();
    let (mut cpu, mut gpu) = engines::<R>(ctx, &state, &config(0.05));
    cpu.advance(steps).unwrap();
    gpu.advance(steps).unwrap();
    let (dx, dv) = state_difference(&cpu.to_state(), &gpu.to_state().unwrap());
    let dke = (cpu.kinetic_energy() - gpu.last_reduction().kinetic_energy.to_f64()).abs()
        / cpu.kinetic_energy();
    println!(
        "{}: {steps} steps: max |Δx| = {dx:.3e}, max |Δv| = {dv:.3e}, ΔKE/KE = {dke:.3e}, \
         collisions cpu {} gpu {}, rebuilds cpu {} gpu {}, submits {}",
        R::NAME,
        cpu.collisions(),
        gpu.collisions(),
        cpu.rebuilds(),
        gpu.rebuilds(),
        gpu.submits()
    );
    (dx, dv, dke, cpu, gpu)
}

#[test]
fn a_run_of_300_steps_matches_dem_cpu_within_f32_drift() {
    let Some(ctx) = gpu_or_skip("a_run_of_300_steps_matches_dem_cpu_within_f32_drift") else {
        return;
    };
    let (dx, dv, dke, cpu, gpu) = run_against_dem_cpu::<f32>(&ctx, 300);
    // Measured on lavapipe: 4.8e-6, 2.7e-5, 8.1e-8 (bitwise-equal kernels; the atomics order
    // the lists differently). A device that fuses multiply-adds drifts more: 20× margin.
    assert!(
        dx < 1e-4 && dv < 1e-3 && dke < 2e-6,
        "{dx:e} {dv:e} {dke:e}"
    );
    assert!(cpu.collisions() > 50);
    assert_eq!(cpu.rebuilds(), gpu.rebuilds());
    assert!((cpu.physical_time() - gpu.physical_time()).abs() < 1e-6 * cpu.physical_time());
}

#[test]
fn a_run_of_1000_steps_matches_dem_cpu_within_1e_9_in_f64() {
    let Some(ctx) = gpu_or_skip("a_run_of_1000_steps_matches_dem_cpu_within_1e_9_in_f64") else {
        return;
    };
    let (dx, dv, dke, cpu, gpu) = run_against_dem_cpu::<f64>(&ctx, 1000);
    // Measured on lavapipe: 1.1e-13, 6.7e-13, 4.5e-16.
    assert!(
        dx < 1e-9 && dv < 1e-9 && dke < 1e-9,
        "{dx:e} {dv:e} {dke:e}"
    );
    assert_eq!(cpu.collisions(), gpu.collisions());
    assert_eq!(cpu.rebuilds(), gpu.rebuilds());
    assert!((cpu.log_velocity_scale() - gpu.log_velocity_scale()).abs() < 1e-9);
}

#[test]
fn overflow_nan_and_overlap_runaway_stop_the_run_naming_the_option() {
    let Some(ctx) = gpu_or_skip("overflow_nan_and_overlap_runaway_stop_the_run_naming_the_option")
    else {
        return;
    };
    let state = initial_state(500, 0.15, 1.0, SEED ^ 2).unwrap();
    let k = kernels(&ctx, Precision::F32);
    // A capacity of 2 behind the engine's back, the flag cleared: the next device-side rebuild
    // overflows, and the host hears of it at the end of that submit.
    let mut gpu = DemGpu::<f32>::new(&ctx, k.clone(), &state, &config(0.05)).unwrap();
    let mut grid = gpu.setup().grid;
    grid.max_neighbours = 2;
    gpu.write_params(grid, gpu.setup().sim);
    gpu.write(&gpu.buffers().stats, &[0u32]);
    let err = gpu.advance(3000).unwrap_err();
    assert!(
        matches!(err, DemGpuError::NeighbourOverflow { capacity: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("--max-neighbours"), "{err}");

    // A NaN velocity: the next check stops with NonFinite naming --steps-per-contact.
    let mut gpu = DemGpu::<f32>::new(&ctx, k, &state, &config(0.05)).unwrap();
    let mut v: Vec<Vec4<f32>> = gpu.read(&gpu.buffers().velocities).unwrap();
    v[17][1] = f32::NAN;
    gpu.write(&gpu.buffers().velocities, &v);
    let err = gpu.advance(25).unwrap_err();
    assert!(
        matches!(err, DemGpuError::Dem(DemError::NonFinite { step: 10 })),
        "{err}"
    );
    assert!(err.to_string().contains("--steps-per-contact"), "{err}");

    // A NaN position (its distance tests are false, so no force carries it into a velocity) and
    // an infinite velocity: the checks' bit tests stop the run at the first check all the same.
    for (what, slot, value) in [
        ("position", 0usize, f32::NAN),
        ("velocity", 1, f32::INFINITY),
    ] {
        let k = kernels(&ctx, Precision::F32);
        let mut gpu = DemGpu::<f32>::new(&ctx, k, &state, &config(0.05)).unwrap();
        let buffer = if slot == 0 {
            &gpu.buffers().positions
        } else {
            &gpu.buffers().velocities
        };
        let mut x: Vec<Vec4<f32>> = gpu.read(buffer).unwrap();
        x[17][2] = value;
        gpu.write(buffer, &x);
        let err = gpu.advance(25).unwrap_err();
        assert!(
            matches!(err, DemGpuError::Dem(DemError::NonFinite { step: 10 })),
            "{what}: {err}"
        );
    }

    // Springs far too soft (ε = 5): the overlap runaway stop names --softness, as in dem-cpu.
    let state = initial_state(400, 0.2, 1.0, 4).unwrap();
    let soft = DemConfig {
        softness: 5.0,
        ..Default::default()
    };
    let k = kernels(&ctx, Precision::F32);
    let mut gpu = DemGpu::<f32>::new(&ctx, k, &state, &soft).unwrap();
    let err = gpu.advance(5000).unwrap_err();
    assert!(
        matches!(err, DemGpuError::Dem(DemError::OverlapRunaway { .. })),
        "{err}"
    );
    assert!(err.to_string().contains("--softness"), "{err}");
    println!("stops: {err}");
}

#[test]
fn gpu_mode_sums_equal_the_cpu_direct_sum_within_f32_tolerance() {
    let Some(ctx) = gpu_or_skip("gpu_mode_sums_equal_the_cpu_direct_sum_within_f32_tolerance")
    else {
        return;
    };
    // N = 1000 (not a multiple of the workgroup), shells 1–4 (128 half-space modes), both
    // precisions. Tolerance: each term's phase is good to ~1e-6 (f32 cos/sin of a phase reduced in
    // `real`), so |Δ| ≤ 1e-6 · Σ|term| (N for ρ̂, Σ|u| for p̂, before the 1/2π): 15× the
    // measured 6.8e-8 (f32) and 3.8e-8 (f64) on lavapipe.
    let state = initial_state(1000, 0.1, 1.0, SEED ^ 4).unwrap();
    let want = granhcs_gpu::spectra::direct::amplitudes(&state, 4);
    let n = state.n() as f64;
    let sum_u: f64 = state.velocities.iter().map(|u| u.abs().max_element()).sum();
    let prefactor = 1.0 / (2.0 * std::f64::consts::PI);
    for precision in [Precision::F32, Precision::F64] {
        let k = kernels(&ctx, precision);
        let law = granhcs_gpu::dem::contact_law::SpringDashpot::nominal(0.7, 0.05);
        let got = match precision {
            Precision::F32 => {
                let mut gpu = DemGpu::<f32>::with_law(&ctx, k, &state, law, 1e-3, 0.2).unwrap();
                gpu.amplitudes(4).unwrap();
                let m = gpu.mode_sums().unwrap();
                gpu.poison(m.partials());
                gpu.poison(m.sums());
                gpu.amplitudes(4).unwrap()
            }
            Precision::F64 => {
                let mut gpu = DemGpu::<f64>::with_law(&ctx, k, &state, law, 1e-3, 0.2).unwrap();
                gpu.amplitudes(4).unwrap();
                let m = gpu.mode_sums().unwrap();
                gpu.poison(m.partials());
                gpu.poison(m.sums());
                gpu.amplitudes(4).unwrap()
            }
        };
        assert_eq!(got.modes, want.modes);
        let mut worst_rho: f64 = 0.0;
        let mut worst_p: f64 = 0.0;
        for m in 0..want.modes.len() {
            worst_rho = worst_rho.max((got.rho[m] - want.rho[m]).norm() / (prefactor * n));
            for c in 0..3 {
                worst_p = worst_p.max((got.p[m][c] - want.p[m][c]).norm() / (prefactor * sum_u));
            }
        }
        println!(
            "{precision:?}: mode sums: worst |Δρ̂|/Σ|term| = {worst_rho:.2e}, |Δp̂| = {worst_p:.2e}"
        );
        assert!(
            worst_rho < 1e-6 && worst_p < 1e-6,
            "{precision:?}: {worst_rho:e} {worst_p:e}"
        );
        let (s_gpu, s_cpu) = (got.spectra(), want.spectra());
        for s in 0..4 {
            let rel = (s_gpu.r[s] - s_cpu.r[s]).abs() / s_cpu.r[s];
            assert!(rel < 1e-4, "{precision:?}: R({}) differs by {rel:e}", s + 1);
        }
    }
}

#[test]
fn two_dimensional_workgroup_grids_give_the_same_run() {
    let Some(ctx) = gpu_or_skip("two_dimensional_workgroup_grids_give_the_same_run") else {
        return;
    };
    // At most 3 workgroups along x: N = 1000 needs 4 (a 3 × 2 grid with one idle workgroup), the
    // scan of 1729 cells 7 (3 × 3), and every kernel must number its workgroups x + y·X and leave
    // the idle ones harmless. f64, 200 steps, against the engine with the device's limit.
    let state = initial_state(1000, 0.15, 1.0, SEED ^ 5).unwrap();
    let cfg = config(0.05);
    let k = kernels(&ctx, Precision::F64);
    let cpu = DemCpu::<f64>::new(&state, &cfg).unwrap();
    let (law, dt, skin) = (cpu.setup().law, cpu.setup().dt, cpu.setup().skin);
    let mut wide = DemGpu::<f64>::with_law(&ctx, k.clone(), &state, law, dt, skin).unwrap();
    let setup = RunSetup::<f64>::with_law(&state, law, dt, skin).unwrap();
    let mut tall =
        DemGpu::batch_from_setup(&ctx, k, std::slice::from_ref(&state), setup, 3).unwrap();
    assert_eq!(tall.buffers().particle_grid, (3, 2));
    assert!(
        tall.buffers().scan_grids[0].1 > 1,
        "{:?}",
        tall.buffers().scan_grids
    );
    wide.set_rescaling(true, 1.0);
    tall.set_rescaling(true, 1.0);
    wide.advance(200).unwrap();
    tall.advance(200).unwrap();
    let (dx, dv) = state_difference(&wide.to_state().unwrap(), &tall.to_state().unwrap());
    println!("2D grids: max |Δx| = {dx:.2e}, max |Δv| = {dv:.2e}");
    assert!(dx < 1e-12 && dv < 1e-12, "{dx:e} {dv:e}");
    assert_eq!(wide.collisions(), tall.collisions());
    assert_eq!(wide.rebuilds(), tall.rebuilds());
    let a = wide.amplitudes(2).unwrap();
    let b = tall.amplitudes(2).unwrap();
    for m in 0..a.modes.len() {
        assert!((a.rho[m] - b.rho[m]).norm() < 1e-9, "mode {m}");
    }
}

#[test]
fn a_batch_of_replicas_equals_the_single_runs() {
    let Some(ctx) = gpu_or_skip("a_batch_of_replicas_equals_the_single_runs") else {
        return;
    };
    // B = 3 replicas of N = 500 (not a multiple of the workgroup, so workgroups would straddle
    // replicas if the reductions were not segmented), same N, L and law, different seeds; f64,
    // 300 steps with rescaling, against three single-replica engines.
    let states: Vec<ParticleState> = (0..3)
        .map(|r| initial_state(500, 0.1, 1.0, SEED ^ (10 + r)).unwrap())
        .collect();
    let cfg = config(0.05);
    let k = kernels(&ctx, Precision::F64);
    let mut batch = DemGpu::<f64>::new_batch(&ctx, k.clone(), &states, &cfg).unwrap();
    assert_eq!(batch.replicas(), 3);
    batch.advance(300).unwrap();
    let batch_states = batch.to_states().unwrap();
    let batch_modes = batch.replica_amplitudes(2).unwrap();
    for (r, state) in states.iter().enumerate() {
        let mut single = DemGpu::<f64>::new(&ctx, k.clone(), state, &cfg).unwrap();
        single.advance(300).unwrap();
        let (dx, dv) = state_difference(&single.to_state().unwrap(), &batch_states[r]);
        println!("replica {r}: max |Δx| = {dx:.2e}, max |Δv| = {dv:.2e}");
        assert!(dx < 1e-9 && dv < 1e-9, "replica {r}: {dx:e} {dv:e}");
        assert_eq!(
            single.collisions() * 2,
            batch.replica_reduction(r).collisions
        );
        assert!(single.collisions() > 10);
        let dl = (single.log_velocity_scale() - batch.replica_log_velocity_scale(r)).abs();
        assert!(dl < 1e-12, "replica {r}: log scale {dl:e}");
        let dt = (single.physical_time() - batch.replica_physical_time(r)).abs();
        assert!(
            dt < 1e-12 * single.physical_time(),
            "replica {r}: time {dt:e}"
        );
        let modes = single.amplitudes(2).unwrap();
        for m in 0..modes.modes.len() {
            assert!(
                (modes.rho[m] - batch_modes[r].rho[m]).norm() < 1e-9,
                "replica {r}"
            );
        }
    }
}

/// a2 from the device's moments (no state readback) against [`ParticleState::a2`] of the state
/// read back. First a batch of two replicas whose velocities carry different mean flows, no
/// rescaling, right after construction (the moments are centred on the previous reduction's
/// mean; the constructor reduces twice, so the second is exactly centred); then 200 steps with
/// rescaling to T0 at every check from states without a mean flow (the reduction is taken before
/// the rescale, the state after it: a2 is scale-free).
/// Expected: equal up to the round-off of sums of N = 1000 terms (f32: a few 1e-6 in ratios of
/// O(1); tolerance 1e-4, still 500× below a2's statistical scatter ≈ 0.05 at this N; f64: 1e-10).
#[test]
fn device_a2_equals_the_a2_of_the_state_read_back() {
    let Some(ctx) = gpu_or_skip("device_a2_equals_the_a2_of_the_state_read_back") else {
        return;
    };
    fn check<R: Real>(ctx: &GpuContext, tol: f64) {
        let states = |flow: f64| -> Vec<ParticleState> {
            (0..2u64)
                .map(|r| {
                    let mut s = initial_state(1000, 0.1, 1.0, SEED ^ (7 + r)).unwrap();
                    let u = glam::DVec3::new(0.3 * (r as f64 + 1.0), -0.2, 0.1) * flow;
                    for v in &mut s.velocities {
                        *v += u;
                    }
                    s
                })
                .collect()
        };
        let k = kernels(ctx, precision_of::<R>());
        let mut cfg = config(0.05);
        cfg.rescale = false;
        let gpu = DemGpu::<R>::new_batch(ctx, k.clone(), &states(1.0), &cfg).unwrap();
        // The constructor reduces twice, so its a2 is centred on the mean already.
        let read = gpu.to_states().unwrap();
        for (r, state) in read.iter().enumerate() {
            let (got, want) = (gpu.replica_a2(r), state.a2());
            println!(
                "{}: mean flow, replica {r}: a2 device {got:.10}, state {want:.10}",
                R::NAME
            );
            assert!(
                (got - want).abs() <= tol,
                "{}: {got} against {want}",
                R::NAME
            );
        }
        cfg.rescale = true;
        let mut gpu = DemGpu::<R>::new_batch(ctx, k, &states(0.0), &cfg).unwrap();
        gpu.advance(200).unwrap();
        let read = gpu.to_states().unwrap();
        for (r, state) in read.iter().enumerate() {
            let (got, want) = (gpu.replica_a2(r), state.a2());
            println!(
                "{}: 200 rescaled steps, replica {r}: a2 {got:.10} against {want:.10}",
                R::NAME
            );
            assert!(
                (got - want).abs() <= tol,
                "{}: {got} against {want}",
                R::NAME
            );
        }
    }
    check::<f32>(&ctx, 1e-4);
    if ctx.supports(Precision::F64) {
        check::<f64>(&ctx, 1e-10);
    }
}

/// Issue 6 item 4 (last part): dem-gpu (ε = 0.01, S = 50, f32, lavapipe or any adapter) against
/// edmd, the exact hard-sphere reference, from the same melted states: N = 2096, φ = 0.05,
/// 40 cpp, seeds 1–9 (one batch of 9 replicas), e = 0.4 and 0.8. Nine seeds, not dem-cpu's three:
/// dem-gpu's runs are not reproducible (f32, atomics order; chaos decorrelates them within a few
/// cpp), and a seed's 30-cpp mean of a2 scatters by ≈ 0.01, so with three seeds the standard
/// error of the a2 difference (≈ 0.008) is as large as the tolerance; with nine it is 0.005. Tolerances are dem-cpu's (issue
/// 5 item 4, TESTING.md): the Haff cooling rate per cpp (−d ln T/d cpp over 0–40 cpp, mean of the
/// seeds) within 2% (the softness error is O(ε) ≈ 1%, the seed-to-seed scatter of the same
/// melted states ≈ 0.5%), a2 (mean over 10–40 cpp, e = 0.4, where a2 ≈ 0.08 is resolved) within
/// 0.01, and ν/√T within 2%. a2 comes from the device moments (no state readback). Prints the
/// table, with each seed's a2 and the standard error of the mean a2 difference (the runs
/// decorrelate by chaos within a few cpp, so the engines' a2 are independent samples);
/// `GRANHCS_SEEDS=K` runs seeds 1..=K in one batch and `GRANHCS_E=0.4` only that e. The last
/// result is in TESTING.md.
#[test]
#[ignore = "validation: dem-gpu against edmd on lavapipe, about 30 minutes on 2 shared cores"]
fn validate_dem_gpu_against_edmd_haff_rate_a2_and_collision_frequency() {
    use granhcs_gpu::engine::dem_gpu::gpu_engine;
    use granhcs_gpu::engine::edmd::{melted_state, run_edmd};
    use granhcs_gpu::protocol::{log_temperature_slope, mean_a2, run_engine, Scene};
    let Some(ctx) =
        gpu_or_skip("validate_dem_gpu_against_edmd_haff_rate_a2_and_collision_frequency")
    else {
        return;
    };
    println!("adapter: {}", ctx.adapter.name);
    let seeds: u64 = std::env::var("GRANHCS_SEEDS").map_or(9, |v| v.parse().unwrap());
    let es: Vec<f64> = std::env::var("GRANHCS_E").map_or_else(
        |_| vec![0.4, 0.8],
        |v| v.split(',').map(|x| x.parse().unwrap()).collect(),
    );
    let mut failures = Vec::new();
    for e in es {
        let scene = |seed| {
            Scene {
                e,
                phi: 0.05,
                n: Some(2096),
                cpp: 40.0,
                sample_every: 1.0,
                spectra: false,
                seed,
                ..Scene::default()
            }
            .resolve()
            .unwrap()
        };
        let mut ed = [0.0; 3];
        let mut ed_a2 = Vec::new();
        let mut states = Vec::new();
        let mut melts = Vec::new();
        for seed in 1..=seeds {
            let (edmd, _) = run_edmd(&scene(seed), None, &mut [], &mut |_| {}).unwrap();
            ed[0] += -log_temperature_slope(&edmd.rows, 0.0, 40.0).unwrap() / seeds as f64;
            ed_a2.push(mean_a2(&edmd.rows, 10.0, 40.0).unwrap());
            ed[1] += ed_a2[ed_a2.len() - 1] / seeds as f64;
            ed[2] += crate::common::reduced_frequency(&edmd.rows) / seeds as f64;
            let (state, melt) = melted_state(&scene(seed), seed, None).unwrap();
            states.push(state);
            melts.push(melt);
        }
        let settings = crate::common::dem_settings(0.01, 50.0, Precision::F32);
        let t = std::time::Instant::now();
        let mut engine = gpu_engine(&ctx, &states, e, &settings).unwrap();
        let mut observers: Vec<Vec<Box<dyn granhcs_gpu::protocol::Observer>>> =
            (0..seeds).map(|_| Vec::new()).collect();
        let records = run_engine(
            &scene(1),
            engine.as_mut(),
            &mut observers,
            &melts,
            &mut |_| {},
        )
        .unwrap();
        let mut dm = [0.0; 3];
        let mut dm_a2 = Vec::new();
        for (rec, _) in &records {
            dm[0] += -log_temperature_slope(&rec.rows, 0.0, 40.0).unwrap() / seeds as f64;
            dm_a2.push(mean_a2(&rec.rows, 10.0, 40.0).unwrap());
            dm[1] += dm_a2[dm_a2.len() - 1] / seeds as f64;
            dm[2] += crate::common::reduced_frequency(&rec.rows) / seeds as f64;
        }
        let d_rate = dm[0] / ed[0] - 1.0;
        let d_a2 = dm[1] - ed[1];
        let d_freq = dm[2] / ed[2] - 1.0;
        // Standard error of the mean a2 difference from the seed-to-seed scatter.
        let var = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() as f64 - 1.0).max(1.0)
        };
        let se = ((var(&ed_a2) + var(&dm_a2)) / seeds as f64).sqrt();
        println!("e = {e}: a2 per seed, edmd {ed_a2:.4?}, dem-gpu {dm_a2:.4?}; standard error of the difference {se:.4}");
        println!(
            "e = {e}, eps = 0.01, f32, {seeds} replicas in one batch ({:.0} s): haff edmd {:.5} \
             dem-gpu {:.5} ({:+.2}%), a2 edmd {:.4} dem-gpu {:.4} ({d_a2:+.4}), nu/sqrtT edmd \
             {:.4} dem-gpu {:.4} ({:+.2}%)",
            t.elapsed().as_secs_f64(),
            ed[0],
            dm[0],
            100.0 * d_rate,
            ed[1],
            dm[1],
            ed[2],
            dm[2],
            100.0 * d_freq
        );
        if d_rate.abs() > 0.02 || d_freq.abs() > 0.02 || (e == 0.4 && d_a2.abs() > 0.01) {
            failures.push((e, d_rate, d_a2, d_freq));
        }
    }
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}

/// force_kick_drift (contact_forces, kick and the next kick_drift in one pass, docs/model.md §4's fast
/// path) against the unfused kernels it replaces, dem-cpu's kernels one by one.
/// 1. The kernel alone, on one engine's buffers after 40 steps of a gas with contacts: the
///    fused pass and contact_forces → kick → kick_drift on the same input give the same
///    positions, velocities, rebuild flag, collision counts and overlap maxima **bit for bit**
///    (the same loop over the same list, the same operations in the same order; the force stays
///    in a register instead of a round trip through memory, which does not round), in f32 and
///    f64; force_kick (DRIFT = false) the same forces, contacts and v after the first kick.
/// 2. Whole runs, 600 steps with rescaling and rebuilds, the fused engine in blocks of 25 steps
///    (an odd number of buffer swaps per submit: the copy back is exercised) against the
///    unfused one in one block: f32 with N = 256 (one workgroup per dispatch, so the binning's
///    atomics run in one order and both build the same lists) bit for bit; f64 with N = 1000
///    (the atomics of 4 workgroups race, so the lists' order and the force sums' rounding
///    differ) within 1e-12, the bound of `two_dimensional_workgroup_grids_give_the_same_run`.
#[test]
fn fused_steps_equal_unfused_steps() {
    let Some(ctx) = gpu_or_skip("fused_steps_equal_unfused_steps") else {
        return;
    };
    fused_kernel_equals_unfused_kernels::<f32>(&ctx);
    fused_kernel_equals_unfused_kernels::<f64>(&ctx);
    let bits = |s: &ParticleState| -> Vec<u64> {
        s.positions
            .iter()
            .chain(&s.velocities)
            .flat_map(|v| v.to_array())
            .map(f64::to_bits)
            .collect()
    };
    for (n, f64_run) in [(256, false), (1000, true)] {
        let state = initial_state(n, 0.15, 1.0, SEED ^ 20).unwrap();
        let cfg = config(0.05);
        let run = |fused: bool| -> (ParticleState, [f64; 4], [u64; 3]) {
            macro_rules! go {
                ($r:ty) => {{
                    let k = kernels(&ctx, precision_of::<$r>());
                    let mut gpu = DemGpu::<$r>::new(&ctx, k, &state, &cfg).unwrap();
                    gpu.set_rescaling(true, 1.0);
                    gpu.set_fused(fused);
                    if fused {
                        gpu.set_steps_per_submit(25);
                    }
                    gpu.advance(600).unwrap();
                    let r = gpu.last_reduction();
                    (
                        gpu.to_state().unwrap(),
                        [
                            r.kinetic_energy.to_f64(),
                            gpu.log_velocity_scale(),
                            gpu.physical_time(),
                            gpu.a2(),
                        ],
                        [gpu.collisions(), gpu.contacts(), gpu.rebuilds()],
                    )
                }};
            }
            if f64_run {
                go!(f64)
            } else {
                go!(f32)
            }
        };
        let (fs, fr, fc) = run(true);
        let (us, ur, uc) = run(false);
        let (dx, dv) = state_difference(&fs, &us);
        println!(
            "fused against unfused, N = {n}, {}: max |Δx| = {dx:.2e}, max |Δv| = {dv:.2e}, \
             collisions, contacts, rebuilds {fc:?} / {uc:?}",
            if f64_run { "f64" } else { "f32" }
        );
        assert!(
            fc[0] > 50 && fc[2] > 1,
            "collisions and rebuilds happen: {fc:?}"
        );
        assert_eq!(fc, uc, "N = {n}: collisions, contacts, rebuilds");
        if f64_run {
            assert!(dx < 1e-12 && dv < 1e-12, "{dx:e} {dv:e}");
            for (a, b) in fr.iter().zip(&ur) {
                assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{fr:?} {ur:?}");
            }
        } else {
            assert!(bits(&fs) == bits(&us), "f32, N = {n}: {dx:e} {dv:e}");
            assert_eq!(fr, ur, "f32, N = {n}: KE, ln scale, time, a2");
        }
    }
}

/// Part 1 of `fused_steps_equal_unfused_steps`: the kernels alone on the same input.
fn fused_kernel_equals_unfused_kernels<R: Real>(ctx: &GpuContext) {
    let name = R::NAME;
    let state = initial_state(1000, 0.15, 1.0, SEED ^ 21).unwrap();
    let k = kernels(ctx, precision_of::<R>());
    let mut gpu = DemGpu::<R>::new(ctx, k, &state, &config(0.05)).unwrap();
    gpu.advance(40).unwrap();
    // After advance the velocities are full-step; one kick_drift makes the input of a fused
    // step (x_n, v_{n−½}), with lists valid for it.
    gpu.run_kernel(KernelRun::KickDrift);
    let g = gpu.buffers();
    let x: Vec<Vec4<R>> = gpu.read(&g.positions).unwrap();
    let v: Vec<Vec4<R>> = gpu.read(&g.velocities).unwrap();
    let disp: Vec<Vec4<R>> = gpu.read(&g.displacement).unwrap();
    let coll: Vec<u32> = gpu.read(&g.collisions).unwrap();
    let overlap: Vec<R> = gpu.read(&g.max_overlap).unwrap();
    let restore = || {
        gpu.write(&g.positions, &x);
        gpu.write(&g.velocities, &v);
        gpu.write(&g.displacement, &disp);
        gpu.write(&g.collisions, &coll);
        gpu.write(&g.max_overlap, &overlap);
    };
    let raw = |b: &wgpu::Buffer| -> Vec<u8> { gpu.read(b).unwrap() };
    // Unfused: contact_forces, kick → forces, contacts, v_n; then kick_drift → v_{n+½}, x_{n+1}.
    gpu.poison(&g.forces);
    gpu.poison(&g.contacts);
    gpu.run_kernel(KernelRun::ContactForces);
    gpu.run_kernel(KernelRun::Kick);
    let (forces, contacts, v_n) = (raw(&g.forces), raw(&g.contacts), raw(&g.velocities));
    let (coll_n, overlap_n) = (raw(&g.collisions), raw(&g.max_overlap));
    assert!(
        gpu.read::<u32>(&g.contacts).unwrap().iter().any(|&c| c > 0),
        "{name}: the input has contacts"
    );
    gpu.write(&g.stats, &[0u32; 4]);
    gpu.run_kernel(KernelRun::KickDrift);
    let flag = |stats: Vec<u32>| stats[3].to_le_bytes().to_vec();
    let unfused = [
        raw(&g.positions),
        raw(&g.velocities),
        flag(gpu.read(&g.stats).unwrap()),
        coll_n.clone(),
        overlap_n.clone(),
    ];
    // force_kick (DRIFT = false): the forces, contacts and v_n, x_n copied.
    restore();
    for b in [&g.forces, &g.contacts, &g.back[0], &g.back[1]] {
        gpu.poison(b);
    }
    gpu.run_kernel(KernelRun::ForceKick);
    assert!(raw(&g.forces) == forces, "{name}: force_kick forces");
    assert!(raw(&g.contacts) == contacts, "{name}: force_kick contacts");
    assert!(raw(&g.back[1]) == v_n, "{name}: force_kick velocities");
    assert!(
        raw(&g.back[0]) == raw(&g.positions),
        "{name}: force_kick positions"
    );
    assert!(
        raw(&g.collisions) == coll_n,
        "{name}: force_kick collisions"
    );
    assert!(
        raw(&g.max_overlap) == overlap_n,
        "{name}: force_kick overlap"
    );
    // force_kick_drift: everything of the three unfused kernels.
    restore();
    gpu.poison(&g.back[0]);
    gpu.poison(&g.back[1]);
    gpu.write(&g.stats, &[0u32; 4]);
    gpu.run_kernel(KernelRun::ForceKickDrift);
    // Between checks force_kick_drift carries the new collisions and the deepest overlap in the
    // w components of v and x instead of updating the buffers (the step before a check adds
    // them): the buffers it left alone plus what it carried must be the unfused kernels'.
    let x_out: Vec<Vec4<R>> = gpu.read(&g.back[0]).unwrap();
    let v_out: Vec<Vec4<R>> = gpu.read(&g.back[1]).unwrap();
    let coll_left: Vec<u32> = gpu.read(&g.collisions).unwrap();
    let overlap_left: Vec<R> = gpu.read(&g.max_overlap).unwrap();
    assert!(
        coll_left == coll && overlap_left == overlap,
        "{name}: buffers left alone"
    );
    let carried_coll: Vec<u32> = coll
        .iter()
        .zip(&v_out)
        .map(|(&c, v)| c + v[3].to_f64() as u32)
        .collect();
    let carried_overlap: Vec<R> = overlap
        .iter()
        .zip(&x_out)
        .map(|(&o, x)| if x[3] > o { x[3] } else { o })
        .collect();
    assert!(
        x_out.iter().any(|x| x[3] > R::ZERO),
        "{name}: the step has overlaps to carry"
    );
    let xyz = |v: &[Vec4<R>]| -> Vec<u8> {
        let zeroed: Vec<Vec4<R>> = v.iter().map(|a| [a[0], a[1], a[2], R::ZERO]).collect();
        bytemuck::cast_slice(&zeroed).to_vec()
    };
    let fused = [
        xyz(&x_out),
        xyz(&v_out),
        flag(gpu.read(&g.stats).unwrap()),
        bytemuck::cast_slice(&carried_coll).to_vec(),
        bytemuck::cast_slice(&carried_overlap).to_vec(),
    ];
    for (what, (a, b)) in [
        "positions",
        "velocities",
        "rebuild flags",
        "collisions",
        "overlap",
    ]
    .iter()
    .zip(fused.iter().zip(&unfused))
    {
        assert!(
            a == b,
            "{name}: force_kick_drift {what} differ from the unfused kernels'"
        );
    }
    println!("{name}: force_kick_drift equals contact_forces → kick → kick_drift bit for bit");
}

/// advance_to_cpp on the fused path records up to a history ring of check blocks per submit and
/// stops on the device (cpp_gate) at the first check that reaches the goal; the unfused path
/// submits one block at a time and stops on the host. Expected: the same steps taken, the same
/// checks (rescale factors, physical time) and the same state, bit for bit in f32 at N = 256
/// (one workgroup: the binning's atomics run in one order, as in
/// `fused_steps_equal_unfused_steps`), within 1e-12 in f64 for a batch of two replicas of 500
/// (the least replica's cpp decides); check_every = 10 (every check on the front buffers) and
/// 7 (odd: a stop on the back pair, copied back after the readback); and far fewer submits.
#[test]
fn advance_to_cpp_stops_at_the_same_check_in_one_submit() {
    let Some(ctx) = gpu_or_skip("advance_to_cpp_stops_at_the_same_check_in_one_submit") else {
        return;
    };
    for (check_every, batch) in [(10, false), (7, false), (10, true)] {
        let n = if batch { 500 } else { 256 };
        let states: Vec<ParticleState> = (0..if batch { 2 } else { 1 })
            .map(|r| initial_state(n, 0.15, 1.0, SEED ^ (30 + r)).unwrap())
            .collect();
        let cfg = DemConfig {
            check_every,
            ..config(0.05)
        };
        macro_rules! go {
            ($r:ty, $fused:expr) => {{
                let k = kernels(&ctx, precision_of::<$r>());
                let mut gpu = DemGpu::<$r>::new_batch(&ctx, k, &states, &cfg).unwrap();
                gpu.set_rescaling(true, 1.0);
                gpu.set_fused($fused);
                let before = gpu.submits();
                // A goal, then a step cap that ends on a partial block (123 = 12 · 10 + 3 =
                // 17 · 7 + 4) before the next goal, then that goal.
                let a = gpu.advance_to_cpp(0.05, u64::MAX).unwrap();
                let capped = gpu.advance_to_cpp(0.3, 123).unwrap();
                assert_eq!(capped, 123);
                let b = gpu.advance_to_cpp(0.3, u64::MAX).unwrap();
                let states = gpu.to_states().unwrap();
                let scalars: Vec<f64> = (0..gpu.replicas())
                    .flat_map(|r| {
                        [
                            gpu.replica_cpp(r),
                            gpu.replica_log_velocity_scale(r),
                            gpu.replica_physical_time(r),
                        ]
                    })
                    .collect();
                (a, b, gpu.steps(), states, scalars, gpu.submits() - before)
            }};
        }
        let (fused, unfused) = if batch {
            (go!(f64, true), go!(f64, false))
        } else {
            (go!(f32, true), go!(f32, false))
        };
        println!(
            "advance_to_cpp, check_every {check_every}, batch {batch}: steps {} + {} / {} + {}, \
             submits fused {} unfused {}",
            fused.0, fused.1, unfused.0, unfused.1, fused.5, unfused.5
        );
        assert_eq!(
            (fused.0, fused.1, fused.2),
            (unfused.0, unfused.1, unfused.2)
        );
        assert!(
            fused.0 > 50 && fused.1 > 0,
            "both goals take steps: {:?}",
            (fused.0, fused.1)
        );
        assert!(
            fused.5 * 5 < unfused.5,
            "submits {} against {}",
            fused.5,
            unfused.5
        );
        for (a, b) in fused.3.iter().zip(&unfused.3) {
            let (dx, dv) = state_difference(a, b);
            if batch {
                assert!(dx < 1e-12 && dv < 1e-12, "{dx:e} {dv:e}");
            } else {
                assert!(dx == 0.0 && dv == 0.0, "{dx:e} {dv:e}");
            }
        }
        for (a, b) in fused.4.iter().zip(&unfused.4) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "{:?} {:?}",
                fused.4,
                unfused.4
            );
        }
    }
}

// The A/B switches (no device).

#[test]
fn variants_parse_by_name_and_refuse_unknown_names() {
    assert_eq!(GpuVariants::parse("").unwrap(), GpuVariants::default());
    assert_eq!(GpuVariants::parse("none").unwrap(), GpuVariants::default());
    assert_eq!(GpuVariants::parse("all").unwrap(), GpuVariants::all());
    let one = GpuVariants::parse(" wide_reduce ").unwrap();
    assert!(one.wide_reduce && !one.chunked_submit);
    assert_eq!(one.names(), "wide_reduce");
    assert_eq!(
        GpuVariants::all().names(),
        "chunked_submit,wide_reduce,slot_major,per_replica_reduce"
    );
    assert_eq!(GpuVariants::default().names(), "none");
    let err = GpuVariants::parse("chunked_submit,fast")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("GRANHCS_GPU_VARIANTS") && err.contains("'fast'"),
        "{err}"
    );
    assert!(
        err.contains("chunked_submit, wide_reduce, slot_major"),
        "{err}"
    );
}

#[test]
fn an_invalid_variants_variable_is_one_line_naming_it() {
    // What variants_from_env returns for each value std::env::var can give (the variable itself
    // is not set here: the kernels of tests running beside this one read it).
    use std::env::VarError;
    assert_eq!(
        GpuVariants::from_var(Err(VarError::NotPresent)),
        Ok(GpuVariants::default())
    );
    assert_eq!(
        GpuVariants::from_var(Ok("per_replica_reduce".into())),
        Ok(GpuVariants {
            per_replica_reduce: true,
            ..GpuVariants::default()
        })
    );
    for bad in [
        GpuVariants::from_var(Ok("wide_reduce,per_replica".into())),
        GpuVariants::from_var(Err(VarError::NotUnicode("\u{0}".into()))),
    ] {
        let reason = bad.unwrap_err();
        assert!(reason.starts_with("GRANHCS_GPU_VARIANTS: "), "{reason}");
        assert!(!reason.contains('\n'), "{reason}");
    }
}

#[test]
fn lists_transpose_to_slot_major_and_back() {
    // 3 particles, 2 entries: row-major [a0 a1 b0 b1 c0 c1] ↔ slot-major [a0 b0 c0 a1 b1 c1].
    let rows = [10, 11, 20, 21, 30, 31];
    let slots = granhcs_gpu::dem::gpu::variants::transpose_lists(&rows, 3, 2, true);
    assert_eq!(slots, [10, 20, 30, 11, 21, 31]);
    assert_eq!(
        granhcs_gpu::dem::gpu::variants::transpose_lists(&slots, 3, 2, false),
        rows
    );
}

#[test]
fn the_wide_reduce_source_rewrites_both_sizes_and_validates() {
    use granhcs_gpu::dem::gpu::kernels::{reduce_particles_source, REDUCE_PARTICLES};
    use granhcs_gpu::gpu::shaders;
    let wide = GpuVariants {
        wide_reduce: true,
        ..Default::default()
    };
    for (variants, wg, per) in [(GpuVariants::default(), 64, 64), (wide, 256, 4)] {
        let source = reduce_particles_source(variants).unwrap();
        for precision in [Precision::F32, Precision::F64] {
            let file = "reduce_particles.wgsl";
            let module = shaders::parse(
                file,
                &REDUCE_PARTICLES.compose(&source, precision),
                precision,
            )
            .unwrap();
            assert_eq!(shaders::workgroup_size(file, &module).unwrap(), [wg, 1, 1]);
            assert_eq!(shaders::u32_constant(&module, "PER_INVOCATION"), Some(per));
        }
    }
}

#[test]
fn every_variant_gives_the_default_run_to_round_off() {
    // Each A/B switch on its own, and all at once, against the default kernels on one batch of
    // B = 3 replicas (so per_replica_reduce runs 3 workgroups and cpp_gate judges 3 replicas;
    // N = 500 is not a multiple of any workgroup): the same collisions, rebuilds and cpp stop,
    // positions and velocities within round-off in every replica. Only wide_reduce sums in
    // another order, which moves the rescale factor by an ulp or so (f64, so 300 steps of a
    // chaotic gas amplify that to far below 1e-9, as the f64 run against dem-cpu); every other
    // variant does the same arithmetic in the same order, so it must give the same bits.
    // Then advance_to_cpp (the gate, one submit per ring of checks).
    let Some(ctx) = gpu_or_skip("every_variant_gives_the_default_run_to_round_off") else {
        return;
    };
    if !ctx.supports(Precision::F64) {
        return;
    }
    let states: Vec<ParticleState> = (0..3)
        .map(|r| initial_state(500, 0.1, 1.0, SEED ^ (9 + 7 * r)).unwrap())
        .collect();
    let run = |variants: GpuVariants| {
        let k = Arc::new(DemKernels::with_variants(&ctx, Precision::F64, variants).unwrap());
        let mut gpu = DemGpu::<f64>::new_batch(&ctx, k, &states, &config(0.05)).unwrap();
        // The switch took effect: the last reduction pass runs a workgroup per replica.
        let last_pass = *gpu.buffers().reduce_grids.last().unwrap();
        let want = if variants.per_replica_reduce { 3 } else { 1 };
        assert_eq!(last_pass, (want, 1), "{}", variants.names());
        // Blocks of 75 steps: 4 blocks in the advance, so chunked_submit records each while the
        // one before is in flight, in 2 chunks each, and an odd block ends between checks on
        // the back pair (the copy back).
        gpu.set_steps_per_submit(75);
        gpu.advance(300).unwrap();
        assert_eq!(gpu.submits(), 4);
        // The gate stops when the last replica reaches the goal.
        let least = (0..3)
            .map(|r| gpu.replica_cpp(r))
            .fold(f64::INFINITY, f64::min);
        let steps = gpu.advance_to_cpp(least + 0.5, 10_000).unwrap();
        let cpp: Vec<u64> = (0..3).map(|r| gpu.replica_cpp(r).to_bits()).collect();
        (gpu.to_states().unwrap(), cpp, gpu.rebuilds(), steps)
    };
    let base = run(GpuVariants::default());
    let mut each: Vec<GpuVariants> = GpuVariants::NAMES
        .iter()
        .map(|name| GpuVariants::parse(name).unwrap())
        .collect();
    each.push(GpuVariants::all());
    for variants in each {
        let got = run(variants);
        for r in 0..3 {
            let (dx, dv) = state_difference(&base.0[r], &got.0[r]);
            println!(
                "{} replica {r}: max |Δx| = {dx:.3e}, max |Δv| = {dv:.3e}",
                variants.names()
            );
            if variants.wide_reduce {
                assert!(
                    dx < 1e-9 && dv < 1e-9,
                    "{} replica {r}: {dx:e} {dv:e}",
                    variants.names()
                );
            } else {
                assert_eq!(
                    (&got.0[r].positions, &got.0[r].velocities),
                    (&base.0[r].positions, &base.0[r].velocities),
                    "{} replica {r}: not the same bits",
                    variants.names()
                );
            }
        }
        assert_eq!(
            (&got.1, got.2, got.3),
            (&base.1, base.2, base.3),
            "{}",
            variants.names()
        );
    }
}
