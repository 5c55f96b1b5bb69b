//! The GPU soft-sphere engine (dem-gpu): the kernels of dem-cpu as WGSL compute shaders, one file
//! per kernel in `shaders/` with the name of its dem-cpu counterpart, and the host logic that
//! records them (docs/model.md §4).
//!
//! Three types, kept apart (STYLE principle 5): [`GpuContext`] (device, queue, adapter),
//! [`DemKernels`] (pipelines, built once per device and precision, shared through an `Arc`), and
//! [`DemGpuBuffers`] (one run's data, allocated once). [`DemGpu`] sequences them.
//!
//! One step, recorded without any readback:
//! 1. `kick_drift`, which raises a flag (an atomicOr on a u32) when a displacement since the last
//!    build exceeds half the skin; `rebuild_test` (one workgroup) consumes the flag and writes
//!    the indirect dispatch arguments of the rebuild: the full workgroup counts, or zeros;
//! 2. the rebuild, every dispatch indirect (so it costs nothing but empty dispatches when it is not
//!    due): `cell_count` → `cell_scan` (all levels, scan then add) → `cell_scatter` →
//!    `cell_rank` → `cell_scatter` (the order within a cell by index) → `reorder`
//!    (front → back by the sorted index, then back → front) → `neighbour_build`;
//! 3. `contact_forces`; 4. `kick`, only before a check or at the end of a submit: elsewhere the
//!    next step's kick_drift does it first (the `kick_kick_drift` pipeline, kick_drift.wgsl with
//!    `KICK_FIRST`), one pass over forces and velocities instead of two.
//!
//! That is the unfused path, dem-cpu's kernels one by one ([`DemGpu::set_fused`]`(false)`, the
//! slow control). The default records `force_kick_drift` instead of steps 3, 4 and the next
//! step's 1: one pass per particle computes F_n, v_n = v_{n−½} + F_n·dt/2, v_{n+½} = v_n +
//! F_n·dt/2 and x_{n+1}, and raises the rebuild flag as kick_drift does, so a step between
//! checks is rebuild_test, the indirect rebuild and one force_kick_drift. Its outputs go to the other pair of
//! position/velocity buffers (reorder's back pair), so two bind group sets alternate; before a
//! check (and at the end of a submit) the `force_kick` pipeline (`DRIFT = false`) stops after the
//! first kick, and the next step starts with kick_drift. An odd submit ends with one copy back
//! to the front pair. On lavapipe this is 20% less CPU per step at N = 2096 and 20 000
//! (BENCHMARKS.md, dem-gpu); the results are the same bit for bit (test
//! `fused_steps_equal_unfused_steps`).
//!
//! Every [`DemConfig::check_every`] steps, a check: `reduce_particles` + `reduce_final` (the last
//! pass appends the result to a history ring on the device) and, with rescaling on, `rescale`,
//! whose factor √(T0/T) is computed on the device from that reduction and written beside it.
//! The reduction also sums Σ w², Σ w⁴ (w = v − the previous mean), so a2 ([`DemGpu::a2`]) needs
//! no state readback.
//! Many steps are recorded per submit (up to one history ring of checks); after each submit the
//! host reads back only the stats words and the ring (a few dozen numbers per check), then
//! replays the checks in order: NaN and overlap-runaway stops, the neighbour-list overflow flag,
//! the cumulative rescale factor, physical time. So the rebuild is decided on the device, and the
//! flags reach the host once per submit: a stop is reported at the first check that failed, but
//! the device has run on to the end of that submit.
//! [`DemGpu::advance_to_cpp`] (the run protocol's and `bench`'s way to advance) stops at the
//! first check whose collisions reach a goal. On the fused path it too records up to a ring of
//! checks per submit: after each check `cpp_gate` compares the reduction's collision counts with
//! the goal and, once reached, zeroes the indirect arguments of every later per-particle,
//! reduction and rescale dispatch (on the fused path those are all indirect), so the rest of
//! the submit is empty dispatches and the host replays the checks that ran; the unfused path
//! submits one check at a time and decides on the host, as dem-cpu.
//!
//! ## Rebuild decision, steps per submit and where the time goes (measured)
//! The decision is taken on the device (indirect dispatches), so the host never waits inside a
//! submit; the alternative, a flag readback every M steps, would stall the queue M times as often
//! and rebuild up to M − 1 steps late (so it needs a larger skin). Steps per submit: 10 → 100
//! took N = 2096 from 4.0e6 to 6.6e6 particle-steps/s on lavapipe; from 100 on the per-submit cost
//! (encode, submit, map, wait) is gone, and the default records one history ring of checks (320
//! steps at check_every = 10). Per kernel on lavapipe (llvmpipe, LLVM 15.0.6, 256 bits; CPU µs
//! per dispatch, 100 recorded in one pass; the ignored test `measure_dem_gpu_time_per_kernel` in
//! tests/all/gpu_bench.rs; 2026-12-14, the shared 2-core host at load average ≈ 15, so ±30%),
//! N = 20 000, φ = 0.15: kick_drift ≈ 0.6–1.1 ms, contact_forces 1.1 ms, kick 0.2–0.3 ms,
//! rebuild_test 0.01 ms, the 8 empty rebuild dispatches 0.02 ms, a check 0.5 ms; at a rebuild
//! (every ≈ 70 steps) cell_count 0.4 ms, cell_scan 2.8 ms, reorder 1.7 ms, neighbour_build 7 ms.
//! What made it faster on lavapipe (BENCHMARKS.md, dem-gpu, before/after): no wgpu
//! indirect-call validation (it doubled a step's dispatches: [`crate::gpu::adapters::instance`]),
//! reductions of WG² particles per workgroup (3.4 → 0.5 ms: a barrier on llvmpipe switches
//! between every 8-lane slice of the workgroup), a scan of 64 invocations × 4 inputs
//! (9–10 → 2.8 ms), the fused kick, and no zeroing of workgroup memory. Later (BENCHMARKS.md,
//! dem-gpu, "Fewer storage accesses per particle"; 11–35% less CPU per step): llvmpipe runs both
//! sides of every branch for every 8-lane slice and loops over the lanes for each storage
//! access, so the pair loops are do-whiles, the fused pass reads x_build and the list length in
//! one vector, carries collisions and overlaps in w between checks and raises a flag instead of
//! writing the rebuild arguments, and naga's loop counters are off.
//!
//! ## A/B variants
//! [`GpuVariants`] (environment variable `GRANHCS_GPU_VARIANTS`, read when the kernels are
//! built) switches on kernel and recording shapes meant for a hardware GPU beside the ones
//! measured fastest on lavapipe (the default): `chunked_submit` (a block goes to the queue every
//! few checks, so the device runs while the host records, and `advance` records the next
//! block before it waits for a block's readback), `wide_reduce` (reduce_particles
//! with 256 invocations of 4 particles), `slot_major` (lists at k·N + i) and
//! `per_replica_reduce` (a batch's last reduction pass in one workgroup per replica, and
//! cpp_gate judging the replicas in parallel). See `variants.rs`.
//!
//! ## Batches
//! [`DemGpu::new_batch`] holds B replicas (same N, L and law; different states) side by side in
//! the same buffers and advances them in the same dispatches: replica r owns particle slots
//! r·N .. (r + 1)·N and cells r·n_cells .. (r + 1)·n_cells (cells are replica-major, so the spatial
//! sort keeps each replica's slots in place and the neighbour search never leaves a replica). The
//! reductions are segmented (each replica its own workgroups; the last pass one result per
//! replica), the rescale factor is each replica's own, the history ring holds B entries per check,
//! and the host keeps each replica's cumulative factor and physical time. The rebuild flag is
//! shared: all replicas rebuild when one needs it (correct, and cheaper than B decisions). The
//! accessors without `replica_` refer to replica 0; a stop in any replica stops the batch.
//!
//! Where dem-gpu differs from dem-cpu, by design:
//! - the slot of a particle in its cell is first the order the atomics ran in, then its rank of
//!   index (`cell_rank`, a second `cell_scatter`), so the cell order, the lists and the force
//!   sums are dem-cpu's mirror's on any GPU (dem-cpu's engine lists from half the stencil, in
//!   another order, so runs agree to round-off, not bit for bit);
//! - `reorder` copies back instead of swapping (bind groups cannot be swapped on the device);
//! - `cell_scan` zeroes the counts it reads, instead of a clearing pass;
//! - the rebuild test is a flag raised in `kick_drift`, not dem-cpu's max-reduction of the
//!   squared displacements (the same decision; the tree reduction and its single-workgroup
//!   final pass cost 1.1 ms of about 2 ms per step on lavapipe at N = 20 000);
//! - force_kick_drift leaves out what nobody reads before it is rewritten (forces and contact
//!   counts between checks, the running displacements), and between checks carries the new
//!   collisions and the deepest overlap in the w components of v and x, added to their buffers
//!   by the step before the check (the same integer sum and maximum);
//! - the rebuild decision compares x with the position at the build (dem-cpu: the running
//!   displacement Σ v·dt; the same up to round-off), and the position at the build carries the
//!   list length in w, so the fused drift reads one vector for both;
//! - `reduce_particles` takes WG² = 4096 particles per workgroup (1024 with the `wide_reduce`
//!   variant; dem-cpu: blocks of 256), so
//!   the sums agree to round-off, not bit for bit; it also sums the a2 moments, which dem-cpu
//!   leaves to [`ParticleState::a2`] of its state;
//! - the second kick of a step is fused into the next step's kick_drift where no check follows
//!   (the same arithmetic in one pass);
//! - the check's NaN test also reads the positions (a NaN position adds no force, so its velocity
//!   can stay finite), by a bit test on the exponent that fast-math cannot fold away; dem-cpu
//!   tests velocities and overlaps with `is_finite`;
//! - after a rescale the host does not reduce again: the last reduction's energy and momentum are
//!   scaled by the factor (f², f), equal to a re-reduction up to round-off;
//! - a neighbour-list overflow after the initial build is an error (naming `--max-neighbours`),
//!   not a silent regrowth: the steps since the overflowing build missed pairs.

pub mod buffers;
pub mod kernels;
pub mod params;
pub mod structure_factor;
pub mod variants;

use std::sync::Arc;

use bytemuck::Pod;

use crate::dem::config::{DemConfig, MAX_OVERLAP};
use crate::dem::contact_law::{SpringDashpot, DIAMETER};
use crate::dem::error::DemError;
use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{from_dvec3, to_dvec3, Real, Vec4};
use crate::dem::reduction::Reduction;
use crate::dem::setup::{initial_positions, RunSetup};
use crate::gpu::{GpuContext, GpuError};
use crate::precision::Precision;
use crate::state::ParticleState;

pub use buffers::{read_buffer, BindGroups, DemGpuBuffers};
pub use kernels::{DemKernels, DemPipeline};
pub use structure_factor::ModeSums;
pub use variants::GpuVariants;

/// Checks held by the history ring, hence recorded per submit at most.
pub const HISTORY_CAPACITY: u32 = 32;

/// Failures of the GPU soft-sphere engine.
#[derive(Debug, thiserror::Error)]
pub enum DemGpuError {
    /// The same failures as dem-cpu (calibration, box, NaN, overlap runaway).
    #[error(transparent)]
    Dem(#[from] DemError),
    /// The device failed, or lacks what was asked (f64).
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A list held more neighbours than its capacity at some build after the first.
    #[error(
        "the neighbour lists overflowed by step {step}: a particle had {needed} neighbours \
         within d + skin, the capacity is {capacity}; raise --max-neighbours to at least {needed}"
    )]
    NeighbourOverflow {
        /// The last step of the submit in which it was seen.
        step: u64,
        /// The largest list length found.
        needed: u32,
        /// The capacity per particle.
        capacity: u32,
    },
}

/// One kernel (or fixed sequence) run on its own, for tests against dem-cpu.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelRun {
    /// `cell_count` alone.
    CellCount,
    /// Every pass of `cell_scan`.
    CellScan,
    /// `cell_scatter`.
    CellScatter,
    /// `cell_rank`.
    CellRank,
    /// Both passes of `reorder`.
    Reorder,
    /// `neighbour_build`.
    NeighbourBuild,
    /// `contact_forces`.
    ContactForces,
    /// `kick_drift`.
    KickDrift,
    /// `kick`.
    Kick,
    /// `force_kick_drift` (reads the front positions and velocities, writes the back pair:
    /// reorder's back buffers `back[0]`, `back[1]`).
    ForceKickDrift,
    /// `force_kick_drift` with `DRIFT = false` (the same buffers).
    ForceKick,
    /// `rebuild_test`.
    RebuildTest,
    /// The rebuild as a step records it: indirect, through the arguments `rebuild_test` last
    /// wrote (zeros between rebuilds: the cost of a step's empty rebuild dispatches).
    IndirectRebuild,
    /// `reduce_particles` and every `reduce_final` pass (a check, without rescale). For
    /// profiling only: it appends to the device's history ring behind the host's back, so the
    /// engine must not advance afterwards.
    Reduce,
}

/// The GPU soft-sphere engine in precision `R`.
pub struct DemGpu<R: Real> {
    device: wgpu::Device,
    queue: wgpu::Queue,
    kernels: Arc<DemKernels>,
    buffers: DemGpuBuffers,
    /// The bind groups with the current positions and velocities in the front buffers (0) or
    /// in reorder's back buffers (1): force_kick_drift writes the other pair. Between submits
    /// the front pair is current.
    bind: [BindGroups; 2],
    /// Record force_kick_drift (the default) or the unfused kernels (the slow control).
    fused: bool,
    setup: RunSetup<R>,
    steps_per_submit: u64,
    steps: u64,
    host_rebuilds: u64,
    device_rebuilds: u64,
    capacity_growths: u64,
    log_velocity_scale: Vec<f64>,
    physical_time: Vec<f64>,
    recorded: u64,
    submits: u64,
    last: Vec<Reduction<R>>,
    /// Σ w², Σ w⁴ (w = v − the previous mean) of each replica's last reduction: the moments of
    /// a2, scale-free, so a rescale after the reduction does not change what they give.
    moments: Vec<[f64; 2]>,
    /// The staging buffer the next block reads back through (blocks alternate).
    staging_turn: usize,
    /// The mode-sum buffers of the last shell count asked for (made on first use).
    mode_sums: Option<ModeSums>,
}

impl<R: Real> std::fmt::Debug for DemGpu<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DemGpu")
            .field("precision", &R::NAME)
            .field("grid", &self.setup.grid)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

fn dispatch(pass: &mut wgpu::ComputePass, p: &DemPipeline, bg: &wgpu::BindGroup, g: (u32, u32)) {
    pass.set_pipeline(&p.compiled.pipeline);
    pass.set_bind_group(0, bg, &[]);
    pass.dispatch_workgroups(g.0, g.1, 1);
}

/// A per-particle, reduction or rescale dispatch of the fused path: indirect through entry
/// `entry` of the gate arguments (full, or zeroed by cpp_gate once advance_to_cpp's goal is
/// reached).
fn gated(
    pass: &mut wgpu::ComputePass,
    p: &DemPipeline,
    bg: &wgpu::BindGroup,
    gate: &wgpu::Buffer,
    entry: usize,
) {
    pass.set_pipeline(&p.compiled.pipeline);
    pass.set_bind_group(0, bg, &[]);
    pass.dispatch_workgroups_indirect(gate, (entry * buffers::ARGS_WORDS * 4) as u64);
}

/// `p` on `bg`: direct over `grid`, or given `args` indirect through their entry `entry` (the
/// rebuild's arguments from rebuild_test, or the gate's, as [`gated`]).
fn dispatch_or_indirect(
    pass: &mut wgpu::ComputePass,
    p: &DemPipeline,
    bg: &wgpu::BindGroup,
    grid: (u32, u32),
    args: Option<&wgpu::Buffer>,
    entry: usize,
) {
    match args {
        Some(args) => gated(pass, p, bg, args, entry),
        None => dispatch(pass, p, bg, grid),
    }
}

impl<R: Real> DemGpu<R> {
    /// An engine for `state` with the calibrated law of `config`, as [`DemCpu::new`] sets it up.
    ///
    /// [`DemCpu::new`]: crate::dem::cpu::DemCpu::new
    pub fn new(
        ctx: &GpuContext,
        kernels: Arc<DemKernels>,
        state: &ParticleState,
        config: &DemConfig,
    ) -> Result<Self, DemGpuError> {
        Self::new_batch(ctx, kernels, std::slice::from_ref(state), config)
    }

    /// A batch of independent replicas, one per state (same N and box; different seeds), advanced
    /// in the same dispatches, with the law of `config` calibrated at the first state's φ.
    /// Accessors without `replica_` refer to replica 0.
    pub fn new_batch(
        ctx: &GpuContext,
        kernels: Arc<DemKernels>,
        states: &[ParticleState],
        config: &DemConfig,
    ) -> Result<Self, DemGpuError> {
        let state = states
            .first()
            .ok_or_else(|| GpuError::InvalidInput("a batch needs at least one state".into()))?;
        let setup = RunSetup::calibrated(state, config)?;
        let max_dim = ctx.limits().max_compute_workgroups_per_dimension;
        Self::batch_from_setup(ctx, kernels, states, setup, max_dim)
    }

    /// An engine for `state` with an explicit law, time step and skin (as
    /// [`DemCpu::with_law`](crate::dem::cpu::DemCpu::with_law); no rescaling until
    /// [`Self::set_rescaling`]). `kernels` must be of precision `R`. Other workgroup limits and
    /// batches of such replicas: [`Self::batch_from_setup`] with [`RunSetup::with_law`].
    pub fn with_law(
        ctx: &GpuContext,
        kernels: Arc<DemKernels>,
        state: &ParticleState,
        law: SpringDashpot,
        dt: f64,
        skin: f64,
    ) -> Result<Self, DemGpuError> {
        let setup = RunSetup::with_law(state, law, dt, skin)?;
        let max_dim = ctx.limits().max_compute_workgroups_per_dimension;
        Self::batch_from_setup(ctx, kernels, std::slice::from_ref(state), setup, max_dim)
    }

    /// A batch of replicas (one per state: same N and box side) with `setup` (made for the first
    /// state), at most `max_per_dimension` workgroups along x per dispatch (the device's limit is
    /// the default; tests use a small value to exercise the 2D workgroup grids that the scan of
    /// 256³ cells or N > 16.7 M need, without allocating gigabytes).
    pub fn batch_from_setup(
        ctx: &GpuContext,
        kernels: Arc<DemKernels>,
        states: &[ParticleState],
        mut setup: RunSetup<R>,
        max_per_dimension: u32,
    ) -> Result<Self, DemGpuError> {
        let state = states
            .first()
            .ok_or_else(|| GpuError::InvalidInput("a batch needs at least one state".into()))?;
        if let Some(other) = states
            .iter()
            .find(|s| s.n() != state.n() || s.box_length != state.box_length)
        {
            return Err(GpuError::InvalidInput(format!(
                "the replicas of a batch share N and L: {} particles in L = {} against {} in L = {}",
                other.n(),
                other.box_length,
                state.n(),
                state.box_length
            ))
            .into());
        }
        if max_per_dimension == 0 {
            return Err(GpuError::InvalidInput("max_per_dimension must be ≥ 1".to_string()).into());
        }
        if kernels.precision() != precision_of::<R>() {
            return Err(GpuError::InvalidInput(format!(
                "the kernels are {} but the engine is {}",
                kernels.precision().wgsl_type(),
                R::NAME
            ))
            .into());
        }
        let replicas = u32::try_from(states.len())
            .map_err(|_| GpuError::InvalidInput("too many replicas".into()))?;
        setup.grid.replicas = replicas;
        let (grid, sim) = (setup.grid, setup.sim);
        let positions: Vec<Vec4<R>> = states
            .iter()
            .flat_map(|s| initial_positions(s, &sim))
            .collect();
        let velocities: Vec<Vec4<R>> = states
            .iter()
            .flat_map(|s| s.velocities.iter().map(|&v| from_dvec3(v)))
            .collect();
        let b = replicas as usize;
        let max_dim = max_per_dimension;
        let buffers = DemGpuBuffers::new(
            ctx,
            &kernels,
            &grid,
            &sim,
            &positions,
            &velocities,
            HISTORY_CAPACITY,
            max_dim,
        )?;
        let bind = [
            buffers.bind_groups_for(&ctx.device, &kernels, false),
            buffers.bind_groups_for(&ctx.device, &kernels, true),
        ];
        let mut engine = Self {
            device: ctx.device.clone(),
            queue: ctx.queue.clone(),
            kernels,
            buffers,
            bind,
            fused: true,
            steps_per_submit: setup.check_every * u64::from(HISTORY_CAPACITY),
            setup,
            steps: 0,
            host_rebuilds: 0,
            device_rebuilds: 0,
            capacity_growths: 0,
            log_velocity_scale: vec![0.0; b],
            physical_time: vec![0.0; b],
            recorded: 0,
            submits: 0,
            last: vec![Reduction::default(); b],
            moments: vec![[f64::NAN; 2]; b],
            staging_turn: 0,
            mode_sums: None,
        };
        // As dem-cpu: lists and forces at t = 0, then no collision counted so far.
        engine.rebuild_now()?;
        engine.run_kernel(KernelRun::ContactForces);
        let mut encoder = engine.device.create_command_encoder(&Default::default());
        encoder.clear_buffer(&engine.buffers.collisions, 0, None);
        engine.queue.submit([encoder.finish()]);
        // Twice: the a2 moments of a reduction are centred on the previous one's mean, and
        // before the first there is none (a state from a dump may carry a mean flow).
        engine.reduce()?;
        engine.reduce()?;
        Ok(engine)
    }

    /// Turn rescaling to `t0` at each check on or off.
    pub fn set_rescaling(&mut self, on: bool, t0: f64) {
        self.setup.set_rescaling(on, t0);
        self.queue
            .write_buffer(&self.buffers.sim, 0, bytemuck::bytes_of(&self.setup.sim));
    }

    /// Record steps with force_kick_drift (`true`, the default) or with the unfused kernels
    /// kick_drift, contact_forces and kick, dem-cpu's kernels one by one (`false`: the slow
    /// control; the test `fused_steps_equal_unfused_steps` compares the two).
    pub fn set_fused(&mut self, fused: bool) {
        self.fused = fused;
    }

    /// Whether steps are recorded with force_kick_drift.
    pub fn fused(&self) -> bool {
        self.fused
    }

    /// Steps recorded per submit (rounded to whole checks, at most one history ring of checks).
    pub fn set_steps_per_submit(&mut self, steps: u64) {
        self.steps_per_submit =
            steps.clamp(1, self.setup.check_every * u64::from(HISTORY_CAPACITY));
    }

    /// Set the neighbour capacity per particle and rebuild (growing it if the lists need more).
    /// An allocation: for tests of the overflow path and for tuning, never per step.
    pub fn set_neighbour_capacity(&mut self, max_neighbours: u32) -> Result<(), DemGpuError> {
        self.resize_lists(max_neighbours.max(1))?;
        self.rebuild_now()
    }

    fn resize_lists(&mut self, max_neighbours: u32) -> Result<(), DemGpuError> {
        self.setup.grid.max_neighbours = max_neighbours;
        self.queue
            .write_buffer(&self.buffers.grid, 0, bytemuck::bytes_of(&self.setup.grid));
        self.buffers
            .resize_neighbours(&self.device, self.particles(), max_neighbours)?;
        self.bind = [
            self.buffers
                .bind_groups_for(&self.device, &self.kernels, false),
            self.buffers
                .bind_groups_for(&self.device, &self.kernels, true),
        ];
        Ok(())
    }

    /// Bin, sort and build the lists now (direct dispatches), growing the capacity on overflow
    /// as dem-cpu does (one readback of the stats per build).
    fn rebuild_now(&mut self) -> Result<(), DemGpuError> {
        loop {
            let mut encoder = self.device.create_command_encoder(&Default::default());
            // The overflow flag is the largest count of any build: reset it for this one.
            encoder.clear_buffer(&self.buffers.stats, 0, Some(4));
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                self.record_rebuild(&mut pass, 0, None);
            }
            self.queue.submit([encoder.finish()]);
            let stats: Vec<u32> = self.read(&self.buffers.stats)?;
            self.host_rebuilds += 1;
            let needed = stats[0];
            if needed <= self.setup.grid.max_neighbours {
                return Ok(());
            }
            self.resize_lists(needed + needed / 4 + 4)?;
            self.capacity_growths += 1;
        }
    }

    /// Record the rebuild on bind group set `cur`: direct dispatches (`args` None), or indirect
    /// through `args` (rebuild_test's, or the fused path's of set `cur`).
    fn record_rebuild(
        &self,
        pass: &mut wgpu::ComputePass,
        cur: usize,
        args: Option<&wgpu::Buffer>,
    ) {
        let (k, b, g) = (&self.kernels, &self.bind[cur], &self.buffers);
        let run = |pass: &mut wgpu::ComputePass, p, bg, grid, entry| {
            dispatch_or_indirect(pass, p, bg, grid, args, entry);
        };
        let pg = g.particle_grid;
        run(pass, &k.cell_count, &b.cell_count, pg, 0);
        let levels = g.scan_grids.len();
        for l in 0..levels {
            run(pass, &k.cell_scan, &b.scan[l], g.scan_grids[l], 1 + l);
        }
        for l in (0..levels - 1).rev() {
            run(pass, &k.cell_scan, &b.scan_add[l], g.scan_grids[l], 1 + l);
        }
        // The atomics' order, then the rank of index within each cell, then scattered again:
        // the order within a cell by index, whatever order the atomics landed in.
        run(pass, &k.cell_scatter, &b.cell_scatter, pg, 0);
        run(pass, &k.cell_rank, &b.cell_rank, pg, 0);
        run(pass, &k.cell_scatter, &b.cell_scatter, pg, 0);
        run(pass, &k.reorder, &b.reorder_gather, pg, 0);
        run(pass, &k.reorder, &b.reorder_copy_back, pg, 0);
        run(pass, &k.neighbour_build, &b.neighbour_build, pg, 0);
    }

    /// Record one step. `kick_first`: the previous step's second kick was deferred, so this
    /// step's kick_drift does it first (`kick_kick_drift`); `kick_last`: end with the kick (before
    /// a check or the end of a submit, where full-step velocities are needed), else defer it.
    fn record_step(&self, pass: &mut wgpu::ComputePass, kick_first: bool, kick_last: bool) {
        let (k, b, pg) = (&self.kernels, &self.bind[0], self.buffers.particle_grid);
        let kick_drift = if kick_first {
            &k.kick_kick_drift
        } else {
            &k.kick_drift
        };
        dispatch(pass, kick_drift, &b.kick_drift, pg);
        dispatch(pass, &k.rebuild_test, &b.rebuild_test, (1, 1));
        self.record_rebuild(pass, 0, Some(&self.buffers.dispatch_args));
        dispatch(pass, &k.contact_forces, &b.contact_forces, pg);
        if kick_last {
            dispatch(pass, &k.kick, &b.kick, pg);
        }
    }

    /// Record one step with force_kick_drift on bind group set `cur`; returns the set that is
    /// current after it. `drifted`: the previous step's force_kick_drift already did this step's
    /// kick_drift (else kick_drift runs first: the first step of a submit, or after a check);
    /// `kick_last`: stop after the first kick (force_kick), before a check or the end of a
    /// submit, where full-step velocities are needed. Per step between checks this records
    /// rebuild_test, the indirect rebuild and one force_kick_drift, against kick_drift,
    /// rebuild_test, the rebuild and contact_forces unfused: the drift kernels raise the
    /// rebuild flag as kick_drift does (see force_kick_drift.wgsl).
    fn record_fused_step(
        &self,
        pass: &mut wgpu::ComputePass,
        cur: usize,
        drifted: bool,
        kick_last: bool,
    ) -> usize {
        let (k, b, gate) = (&self.kernels, &self.bind[cur], &self.buffers.gate_args);
        if !drifted {
            gated(pass, &k.kick_drift, &b.kick_drift, gate, 0);
        }
        dispatch(pass, &k.rebuild_test, &b.rebuild_test, (1, 1));
        self.record_rebuild(pass, cur, Some(&self.buffers.dispatch_args));
        let fkd = if kick_last {
            &k.force_kick
        } else {
            &k.force_kick_drift
        };
        gated(pass, fkd, &b.force_kick_drift, gate, 0);
        1 - cur
    }

    /// Record a check on bind group set `cur`: direct dispatches, or (`gated`, the fused path)
    /// indirect through the gate arguments.
    fn record_check(&self, pass: &mut wgpu::ComputePass, cur: usize, rescale: bool, gated: bool) {
        let (k, b, g) = (&self.kernels, &self.bind[cur], &self.buffers);
        let gate = gated.then_some(&g.gate_args);
        let run = |pass: &mut wgpu::ComputePass, p, bg, grid, entry| {
            dispatch_or_indirect(pass, p, bg, grid, gate, entry);
        };
        run(
            pass,
            &k.reduce_particles,
            &b.reduce_particles,
            g.reduce_grids[0],
            1,
        );
        for (l, bg) in b.reduce_final.iter().enumerate() {
            run(pass, &k.reduce_final, bg, g.reduce_grids[l + 1], l + 2);
        }
        if k.variants().per_replica_reduce {
            // The last pass (B workgroups) left the count to this dispatch: gated by the same
            // arguments (only its first invocation counts, whatever the grid).
            let last = b.reduce_final.len();
            let bg = b.reduce_final.last().expect("a reduction has a last pass");
            run(pass, &k.reduce_count, bg, (1, 1), last + 1);
        }
        if rescale {
            run(pass, &k.rescale, &b.rescale, g.particle_grid, 0);
        }
    }

    /// Run one kernel (or fixed sequence) now on the current buffers, for tests against dem-cpu.
    pub fn run_kernel(&self, which: KernelRun) {
        self.run_kernel_repeated(which, 1);
    }

    /// Record `which` `reps` times in one pass and submit (profiling: the time per dispatch
    /// without the per-submit cost).
    pub fn run_kernel_repeated(&self, which: KernelRun, reps: u32) {
        let (k, b, pg) = (&self.kernels, &self.bind[0], self.buffers.particle_grid);
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            let p = &mut pass;
            for _ in 0..reps {
                match which {
                    KernelRun::CellCount => dispatch(p, &k.cell_count, &b.cell_count, pg),
                    KernelRun::CellScan => {
                        let grids = &self.buffers.scan_grids;
                        for (l, bg) in b.scan.iter().enumerate() {
                            dispatch(p, &k.cell_scan, bg, grids[l]);
                        }
                        for (l, bg) in b.scan_add.iter().enumerate().rev() {
                            dispatch(p, &k.cell_scan, bg, grids[l]);
                        }
                    }
                    KernelRun::CellScatter => dispatch(p, &k.cell_scatter, &b.cell_scatter, pg),
                    KernelRun::CellRank => dispatch(p, &k.cell_rank, &b.cell_rank, pg),
                    KernelRun::Reorder => {
                        dispatch(p, &k.reorder, &b.reorder_gather, pg);
                        dispatch(p, &k.reorder, &b.reorder_copy_back, pg);
                    }
                    KernelRun::NeighbourBuild => {
                        dispatch(p, &k.neighbour_build, &b.neighbour_build, pg)
                    }
                    KernelRun::ContactForces => {
                        dispatch(p, &k.contact_forces, &b.contact_forces, pg)
                    }
                    KernelRun::KickDrift => dispatch(p, &k.kick_drift, &b.kick_drift, pg),
                    KernelRun::Kick => dispatch(p, &k.kick, &b.kick, pg),
                    KernelRun::RebuildTest => dispatch(p, &k.rebuild_test, &b.rebuild_test, (1, 1)),
                    KernelRun::ForceKickDrift => {
                        dispatch(p, &k.force_kick_drift, &b.force_kick_drift, pg)
                    }
                    KernelRun::ForceKick => dispatch(p, &k.force_kick, &b.force_kick_drift, pg),
                    KernelRun::IndirectRebuild => {
                        self.record_rebuild(p, 0, Some(&self.buffers.dispatch_args))
                    }
                    KernelRun::Reduce => self.record_check(p, 0, false, false),
                }
            }
        }
        self.queue.submit([encoder.finish()]);
    }

    /// One velocity-Verlet step (no checks; see [`Self::advance`]).
    pub fn step(&mut self) -> Result<(), DemGpuError> {
        self.submit_block(self.steps + 1, None, None).map(|_| ())
    }

    /// Advance `steps` steps, checking (and rescaling, if on) every `check_every` steps and at the
    /// end, as [`DemCpu::advance`](crate::dem::cpu::DemCpu::advance). Returns the last reduction.
    pub fn advance(&mut self, steps: u64) -> Result<Reduction<R>, DemGpuError> {
        let end = self.steps + steps;
        let start = self.steps;
        if !self.kernels.variants().chunked_submit {
            while self.steps < end {
                let block_end = (self.steps + self.steps_per_submit).min(end);
                self.submit_block(block_end, Some((start, end)), None)?;
            }
            return Ok(self.last[0]);
        }
        // chunked_submit: block k + 1 is recorded (and its chunks submitted) before block k's
        // readback is waited for, so the device is never idle while the host records, and
        // block k's map completes in the background. Nothing recorded depends on a block's
        // readback here (no goal: every check of a block runs). After a stop in block k the
        // device has also run block k + 1, which is drained, not replayed.
        let mut in_flight: Option<InFlight> = None;
        let mut recorded_to = self.steps;
        while recorded_to < end {
            let block_end = (recorded_to + self.steps_per_submit).min(end);
            let next = self.record_block(recorded_to + 1, block_end, Some((start, end)), None);
            recorded_to = next.last_step;
            if let Some(block) = in_flight.replace(next) {
                if let Err(e) = self.finish_block(block) {
                    if let Some(next) = in_flight.take() {
                        // The error is the one to report; this only frees the staging buffer.
                        // The device counted the drained block's checks (all ran: no goal),
                        // so the host does too, and later reductions find their slots.
                        let _ = next.read.finish(
                            &self.device,
                            &self.buffers.staging[next.staging],
                            Some(next.submission),
                        );
                        self.recorded += next.pending.len() as u64;
                    }
                    return Err(e);
                }
            }
        }
        if let Some(block) = in_flight {
            self.finish_block(block)?;
        }
        Ok(self.last[0])
    }

    /// Advance in blocks of `check_every` steps until the collisions per particle since the start
    /// reach `cpp`, or `max_steps` steps have been taken in this call. Returns the steps taken.
    ///
    /// The fused path records up to a history ring of such blocks per submit, each check
    /// followed by cpp_gate, which empties every later dispatch of the submit once the goal is
    /// reached: the same steps, checks and stop as one submit per block (the unfused path, and
    /// a block shorter than `check_every` at the end of `max_steps`), without waiting for the
    /// device after every block.
    pub fn advance_to_cpp(&mut self, cpp: f64, max_steps: u64) -> Result<u64, DemGpuError> {
        let mut taken = 0;
        let least = |e: &Self| {
            (0..e.replicas())
                .map(|r| e.replica_cpp(r))
                .fold(f64::INFINITY, f64::min)
        };
        while least(self) < cpp && taken < max_steps {
            let blocks =
                ((max_steps - taken) / self.setup.check_every).min(u64::from(HISTORY_CAPACITY));
            if !self.fused || blocks == 0 || !cpp.is_finite() {
                let block = self.setup.check_every.min(max_steps - taken);
                self.advance(block)?;
                taken += block;
                continue;
            }
            let start = self.steps;
            let end = start + blocks * self.setup.check_every;
            let goal = collisions_goal(cpp, self.setup.grid.n);
            self.submit_block(end, Some((start, end)), Some(goal))?;
            taken += self.steps - start;
        }
        Ok(taken)
    }

    /// Record steps up to `block_end` in one submit, with the checks of an advance over
    /// (start, end] (`None`: no checks), read the stats and history back and replay the checks.
    /// `goal`: the collision count at which every replica has reached advance_to_cpp's goal
    /// ([`collisions_goal`]); each check is then followed by cpp_gate, and the submit stops
    /// (on the device) at the first check that reaches it.
    fn submit_block(
        &mut self,
        block_end: u64,
        advance: Option<(u64, u64)>,
        goal: Option<u64>,
    ) -> Result<(), DemGpuError> {
        let block = self.record_block(self.steps + 1, block_end, advance, goal);
        self.finish_block(block)
    }

    /// Record steps `first ..= block_end` (fewer if the history ring fills first: see
    /// [`InFlight::last_step`]) as [`Self::submit_block`] describes, submit them with the copy
    /// of the stats and history into the next staging buffer, and ask for that buffer's map;
    /// [`Self::finish_block`] waits for it and replays. Touches no host state that a replay
    /// reads, so a block may be recorded while the one before it is still in flight.
    fn record_block(
        &mut self,
        first: u64,
        block_end: u64,
        advance: Option<(u64, u64)>,
        goal: Option<u64>,
    ) -> InFlight {
        let mut pending = Vec::with_capacity(HISTORY_CAPACITY as usize);
        let mut encoder = self.device.create_command_encoder(&Default::default());
        let mut last_step = first - 1;
        // The bind group set whose positions and velocities are current (force_kick_drift
        // alternates them).
        let mut cur = 0;
        if self.fused {
            let b = &self.buffers;
            encoder.copy_buffer_to_buffer(&b.gate_full, 0, &b.gate_args, 0, b.gate_full.size());
            if let Some(goal) = goal {
                let words = [goal as u32, (goal >> 32) as u32, self.setup.grid.replicas];
                self.queue
                    .write_buffer(&b.goal, 0, bytemuck::cast_slice(&words));
            }
        }
        let goal = goal.filter(|_| self.fused);
        // With `chunked_submit`, the block goes to the queue every CHECKS_PER_CHUNK checks, so
        // the device runs while the host records the rest; else in one command buffer.
        let chunk = if self.kernels.variants().chunked_submit {
            variants::CHECKS_PER_CHUNK
        } else {
            usize::MAX
        };
        let mut kick_deferred = false;
        let mut t = first;
        loop {
            let mut chunk_checks = 0;
            let mut ring_full = false;
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                while t <= block_end {
                    let check = advance.is_some_and(|(start, end)| {
                        (t - start) % self.setup.check_every == 0 || t == end
                    });
                    // The last step of the block kicks (also where the ring fills: that is a
                    // check).
                    let kick_last = check || t == block_end;
                    if self.fused {
                        cur = self.record_fused_step(&mut pass, cur, kick_deferred, kick_last);
                    } else {
                        self.record_step(&mut pass, kick_deferred, kick_last);
                    }
                    kick_deferred = !kick_last;
                    last_step = t;
                    t += 1;
                    if check {
                        let rescale = self.setup.rescales_at(last_step);
                        self.record_check(&mut pass, cur, rescale, self.fused);
                        if goal.is_some() {
                            let b = &self.bind[cur];
                            dispatch(&mut pass, &self.kernels.cpp_gate, &b.cpp_gate, (1, 1));
                        }
                        pending.push((last_step, rescale, cur));
                        chunk_checks += 1;
                        if pending.len() == HISTORY_CAPACITY as usize {
                            ring_full = true;
                            break;
                        }
                        if chunk_checks == chunk {
                            break;
                        }
                    }
                }
            }
            if ring_full || t > block_end {
                break;
            }
            self.queue.submit([encoder.finish()]);
            // Let wgpu retire what has finished (never waits).
            let _ = self.device.poll(wgpu::PollType::Poll);
            encoder = self.device.create_command_encoder(&Default::default());
        }
        // Between submits the front pair is current (dumps, spectra, tests and the direct
        // rebuild bind it): one copy of 2 N vec4 when a submit ends on the back pair. With a
        // goal the end is known after the readback (a copy in a second submit, which nothing
        // waits for); at check_every even it never happens, each check falls on the front.
        if cur == 1 && goal.is_none() {
            self.copy_back(&mut encoder);
        }
        let staging = self.staging_turn;
        self.staging_turn = 1 - staging;
        let layout = self.copy_to_staging(&mut encoder, staging);
        let submission = self.queue.submit([encoder.finish()]);
        self.submits += 1;
        let (offset, size) = layout[2];
        InFlight {
            first,
            last_step,
            gated: goal.is_some(),
            pending,
            staging,
            layout,
            submission,
            read: buffers::MappedRead::start(&self.buffers.staging[staging], offset + size),
        }
    }

    /// Wait for `block`'s readback and replay its checks on the host (see
    /// [`Self::submit_block`]).
    fn finish_block(&mut self, block: InFlight) -> Result<(), DemGpuError> {
        let InFlight {
            first,
            mut last_step,
            gated,
            mut pending,
            staging,
            layout,
            submission,
            read,
        } = block;
        let bytes = read.finish(
            &self.device,
            &self.buffers.staging[staging],
            Some(submission),
        )?;
        let (stats, real, words) = staging_parts::<R>(&bytes, layout);
        self.device_rebuilds = u64::from(stats[1]);
        if gated {
            // The checks that ran (reduce_final counts them); the submit stopped after the last.
            let ran = (u64::from(stats[2]).wrapping_sub(self.recorded) & 0xFFFF_FFFF) as usize;
            if ran == 0 || ran > pending.len() {
                return Err(GpuError::InvalidInput(format!(
                    "cpp_gate: {ran} of {} checks ran",
                    pending.len()
                ))
                .into());
            }
            pending.truncate(ran);
            let &(stop, _, parity) = pending.last().expect("ran ≥ 1");
            last_step = stop;
            if parity == 1 {
                let mut encoder = self.device.create_command_encoder(&Default::default());
                self.copy_back(&mut encoder);
                self.queue.submit([encoder.finish()]);
            }
        }
        // Replay the block on the host: physical time per step, the checks in order, each
        // replica on its own.
        let replicas = self.replicas();
        let mut result: Result<(), DemGpuError> = Ok(());
        let mut j = 0;
        for t in first..=last_step {
            for r in 0..replicas {
                self.physical_time[r] += self.setup.dt * self.log_velocity_scale[r].exp();
            }
            self.steps = t;
            while j < pending.len() && pending[j].0 == t {
                let (step, rescaled, _) = pending[j];
                let slot = ((self.recorded + j as u64) % u64::from(HISTORY_CAPACITY)) as usize;
                j += 1;
                for r in 0..replicas {
                    let (reduction, factor, moments) =
                        history_entry::<R>(&real, &words, slot * replicas + r);
                    if result.is_err() {
                        continue;
                    }
                    self.last[r] = reduction;
                    self.moments[r] = moments;
                    if let Err(e) = check_reduction(&reduction, step) {
                        result = Err(DemGpuError::Dem(e));
                        continue;
                    }
                    if rescaled && self.replica_temperature(r) > 0.0 {
                        let f = factor.to_f64();
                        self.log_velocity_scale[r] += f.ln();
                        self.last[r].kinetic_energy =
                            R::from_f64(reduction.kinetic_energy.to_f64() * f * f);
                        for c in 0..3 {
                            self.last[r].momentum[c] =
                                R::from_f64(reduction.momentum[c].to_f64() * f);
                        }
                    }
                }
            }
        }
        self.recorded += pending.len() as u64;
        result?;
        if stats[0] > self.setup.grid.max_neighbours {
            return Err(DemGpuError::NeighbourOverflow {
                step: self.steps,
                needed: stats[0],
                capacity: self.setup.grid.max_neighbours,
            });
        }
        Ok(())
    }

    /// Copy the back pair of positions and velocities to the front pair.
    fn copy_back(&self, encoder: &mut wgpu::CommandEncoder) {
        let b = &self.buffers;
        for (src, dst) in [(&b.back[0], &b.positions), (&b.back[1], &b.velocities)] {
            encoder.copy_buffer_to_buffer(src, 0, dst, 0, dst.size());
        }
    }

    /// Copy the stats and history into staging buffer `which`; returns the staging layout.
    fn copy_to_staging(&self, encoder: &mut wgpu::CommandEncoder, which: usize) -> [(u64, u64); 3] {
        let b = &self.buffers;
        let entries = b.history_capacity * b.replicas;
        let layout = buffers::staging_layout(entries, std::mem::size_of::<R>() as u64);
        for (src, (offset, size)) in [&b.stats, &b.history_real, &b.history_u32]
            .into_iter()
            .zip(layout)
        {
            encoder.copy_buffer_to_buffer(src, 0, &b.staging[which], offset, size);
        }
        layout
    }

    /// Run the reductions now (recorded in the history like a check, no rescale) and read them.
    pub fn reduce(&mut self) -> Result<Reduction<R>, DemGpuError> {
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            self.record_check(&mut pass, 0, false, false);
        }
        let layout = self.copy_to_staging(&mut encoder, 0);
        self.queue.submit([encoder.finish()]);
        let (offset, size) = layout[2];
        let bytes = buffers::map_read(&self.device, &self.buffers.staging[0], offset + size)?;
        let (_, real, words) = staging_parts::<R>(&bytes, layout);
        let slot = (self.recorded % u64::from(HISTORY_CAPACITY)) as usize;
        self.recorded += 1;
        let replicas = self.replicas();
        for r in 0..replicas {
            let (reduction, _, moments) = history_entry::<R>(&real, &words, slot * replicas + r);
            self.last[r] = reduction;
            self.moments[r] = moments;
        }
        Ok(self.last[0])
    }

    /// Reduce now and stop on NaN or overlap runaway in any replica, as dem-cpu's check (no
    /// rescale). Returns replica 0's reduction.
    pub fn check(&mut self) -> Result<Reduction<R>, DemGpuError> {
        let r = self.reduce()?;
        for last in &self.last {
            check_reduction(last, self.steps)?;
        }
        Ok(r)
    }

    /// Upload `data` into `buffer` (tests feed kernels dem-cpu's inputs this way).
    pub fn write<T: Pod>(&self, buffer: &wgpu::Buffer, data: &[T]) {
        self.queue
            .write_buffer(buffer, 0, bytemuck::cast_slice(data));
    }

    /// Fill `buffer` with 0xFF bytes: NaN as f32 or f64, u32::MAX as u32 (STYLE principle 11:
    /// tests poison outputs before a dispatch so an unwritten value cannot pass).
    pub fn poison(&self, buffer: &wgpu::Buffer) {
        self.queue
            .write_buffer(buffer, 0, &vec![0xFF; buffer.size() as usize]);
    }

    /// Read a whole buffer back (waits for the device).
    pub fn read<T: Pod>(&self, buffer: &wgpu::Buffer) -> Result<Vec<T>, GpuError> {
        read_buffer(&self.device, &self.queue, buffer)
    }

    /// The neighbour lists read back in the layout i·cap + k (dem-cpu's), whatever layout the
    /// kernels store them in (`slot_major`: k·N + i).
    pub fn read_lists(&self) -> Result<Vec<u32>, GpuError> {
        let lists: Vec<u32> = self.read(&self.buffers.neighbours)?;
        Ok(self.lists_layout(&lists, false))
    }

    /// Upload neighbour lists given in the layout i·cap + k (dem-cpu's) into the kernels' layout.
    pub fn write_lists(&self, lists: &[u32]) {
        let stored = self.lists_layout(lists, true);
        self.write(&self.buffers.neighbours, &stored);
    }

    /// `lists` converted to the kernels' layout (`to_device`) or from it.
    fn lists_layout(&self, lists: &[u32], to_device: bool) -> Vec<u32> {
        if !self.kernels.variants().slot_major {
            return lists.to_vec();
        }
        let total = (self.setup.grid.n * self.setup.grid.replicas) as usize;
        let cap = self.setup.grid.max_neighbours as usize;
        variants::transpose_lists(&lists[..total * cap], total, cap, to_device)
    }

    /// Upload new parameter blocks (tests: a capacity or constants of their own).
    pub fn write_params(&mut self, grid: GridParams, sim: SimParams<R>) {
        self.setup.grid = grid;
        self.setup.sim = sim;
        self.queue
            .write_buffer(&self.buffers.grid, 0, bytemuck::bytes_of(&self.setup.grid));
        self.queue
            .write_buffer(&self.buffers.sim, 0, bytemuck::bytes_of(&self.setup.sim));
    }

    /// The state of replica 0 in f64, particles in the order of the state it was made from.
    pub fn to_state(&self) -> Result<ParticleState, GpuError> {
        Ok(self.to_states()?.swap_remove(0))
    }

    /// Every replica's state in f64, particles in the order of the states the batch was made
    /// from (undoing the spatial sort).
    pub fn to_states(&self) -> Result<Vec<ParticleState>, GpuError> {
        let b = &self.buffers;
        let n = self.setup.grid.n as usize;
        let x: Vec<Vec4<R>> = self.read(&b.positions)?;
        let v: Vec<Vec4<R>> = self.read(&b.velocities)?;
        let id: Vec<u32> = self.read(&b.particle_id)?;
        let mut states: Vec<ParticleState> = (0..self.replicas())
            .map(|_| ParticleState {
                box_length: self.setup.sim.box_length.to_f64(),
                positions: vec![glam::DVec3::ZERO; n],
                velocities: vec![glam::DVec3::ZERO; n],
            })
            .collect();
        for slot in 0..self.particles() {
            let (r, j) = (id[slot] as usize / n, id[slot] as usize % n);
            states[r].positions[j] = to_dvec3(x[slot]);
            states[r].velocities[j] = to_dvec3(v[slot]);
        }
        Ok(states)
    }

    /// Replicas side by side.
    pub fn replicas(&self) -> usize {
        self.setup.grid.replicas as usize
    }

    /// Particles in all replicas.
    pub fn particles(&self) -> usize {
        self.setup.grid.n as usize * self.replicas()
    }

    /// The amplitudes ρ̂(k), p̂(k) of the half-space modes of shells 1..=`shells` from the current
    /// positions and velocities, summed on the device (the buffers are made on the first call for
    /// a shell count and reused). Positions stay on the device; 8 numbers per mode come back.
    pub fn amplitudes(
        &mut self,
        shells: usize,
    ) -> Result<crate::spectra::ModeAmplitudes, GpuError> {
        Ok(self.replica_amplitudes(shells)?.swap_remove(0))
    }

    /// The amplitudes of every replica (as [`Self::amplitudes`], one dispatch pair for all).
    pub fn replica_amplitudes(
        &mut self,
        shells: usize,
    ) -> Result<Vec<crate::spectra::ModeAmplitudes>, GpuError> {
        if self.mode_sums.as_ref().map(|m| m.shells) != Some(shells) {
            self.mode_sums = Some(ModeSums::new(
                &self.device,
                &self.queue,
                &self.kernels,
                &self.buffers,
                &self.setup.grid,
                std::mem::size_of::<R>() as u64,
                shells,
            ));
        }
        let sums = self.mode_sums.as_ref().expect("made above");
        sums.amplitudes::<R>(
            &self.device,
            &self.queue,
            &self.kernels,
            self.setup.sim.box_length.to_f64(),
        )
    }

    /// The mode-sum buffers, once [`Self::amplitudes`] has made them (tests poison them).
    pub fn mode_sums(&self) -> Option<&ModeSums> {
        self.mode_sums.as_ref()
    }

    /// The last reduction of replica 0.
    pub fn last_reduction(&self) -> Reduction<R> {
        self.last[0]
    }

    /// The last reduction of replica `r`.
    pub fn replica_reduction(&self, r: usize) -> Reduction<R> {
        self.last[r]
    }

    /// Temperature of replica 0's last reduction, T = (2 KE − |P|²/N)/(3N).
    pub fn temperature(&self) -> f64 {
        self.replica_temperature(0)
    }

    /// Temperature of replica `r`'s last reduction.
    pub fn replica_temperature(&self, r: usize) -> f64 {
        let n = self.setup.grid.n as f64;
        let p = self.last[r].momentum;
        let p2 = (0..3).map(|c| p[c].to_f64().powi(2)).sum::<f64>();
        (2.0 * self.last[r].kinetic_energy.to_f64() - p2 / n) / (3.0 * n)
    }

    /// The fourth cumulant a2 = ⟨w⁴⟩ / (5⟨w²⟩²/3) − 1 of replica 0's velocities at the last
    /// reduction ([`ParticleState::a2`]'s definition), from the moments summed on the device:
    /// no state readback.
    pub fn a2(&self) -> f64 {
        self.replica_a2(0)
    }

    /// a2 of replica `r` at its last reduction (see [`Self::a2`]). The moments are about the
    /// mean velocity of the reduction before (the reference must be known before the pass);
    /// the mean moves between checks only by round-off, and a shift δ of the centre changes a2
    /// by O(|δ|/√T · skewness), far below a2's statistical error.
    pub fn replica_a2(&self, r: usize) -> f64 {
        let n = self.setup.grid.n as f64;
        let [s2, s4] = self.moments[r];
        let (m2, m4) = (s2 / n, s4 / n);
        m4 / (5.0 * m2 * m2 / 3.0) - 1.0
    }

    /// Physical temperature of replica 0: the simulated one undone by its cumulative factor.
    pub fn physical_temperature(&self) -> f64 {
        self.temperature() * (-2.0 * self.log_velocity_scale[0]).exp()
    }

    /// Physical time of replica 0 since the start.
    pub fn physical_time(&self) -> f64 {
        self.physical_time[0]
    }

    /// Physical time of replica `r` (each replica has its own rescale factors).
    pub fn replica_physical_time(&self, r: usize) -> f64 {
        self.physical_time[r]
    }

    /// ln of replica 0's cumulative rescale factor.
    pub fn log_velocity_scale(&self) -> f64 {
        self.log_velocity_scale[0]
    }

    /// ln of replica `r`'s cumulative rescale factor.
    pub fn replica_log_velocity_scale(&self, r: usize) -> f64 {
        self.log_velocity_scale[r]
    }

    /// Collisions in replica 0 since the start (as of the last reduction).
    pub fn collisions(&self) -> u64 {
        self.last[0].collisions / 2
    }

    /// Collisions per particle in replica 0 (as of the last reduction).
    pub fn cpp(&self) -> f64 {
        self.replica_cpp(0)
    }

    /// Collisions per particle in replica `r`.
    pub fn replica_cpp(&self, r: usize) -> f64 {
        self.last[r].collisions as f64 / self.setup.grid.n as f64
    }

    /// Overlapping pairs in replica 0 now (as of the last reduction).
    pub fn contacts(&self) -> u64 {
        self.last[0].contacts / 2
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// List builds so far: those forced by the host (initial, capacity changes) and those the
    /// device decided (as of the last readback).
    pub fn rebuilds(&self) -> u64 {
        self.host_rebuilds + self.device_rebuilds
    }

    /// Submits so far by [`Self::advance`] and [`Self::step`].
    pub fn submits(&self) -> u64 {
        self.submits
    }

    /// How often the neighbour capacity had to grow.
    pub fn capacity_growths(&self) -> u64 {
        self.capacity_growths
    }

    /// The law, step, skin, rescaling and parameter blocks of the run (as dem-cpu's).
    pub fn setup(&self) -> &RunSetup<R> {
        &self.setup
    }

    /// The device buffers.
    pub fn buffers(&self) -> &DemGpuBuffers {
        &self.buffers
    }
}

/// A block recorded and submitted by [`DemGpu::record_block`], its readback not yet replayed.
#[derive(Debug)]
struct InFlight {
    /// Its first step.
    first: u64,
    /// Its last step recorded (the block's end, or where the history ring filled).
    last_step: u64,
    /// Followed each check by cpp_gate (the device may have stopped early).
    gated: bool,
    /// The checks recorded: (step, rescaled, bind group set current after it).
    pending: Vec<(u64, bool, usize)>,
    /// The staging buffer it reads back through, and that buffer's layout.
    staging: usize,
    layout: [(u64, u64); 3],
    /// Its last submit (the readback's copy).
    submission: wgpu::SubmissionIndex,
    read: buffers::MappedRead,
}

/// The stats words, history (real) and history (u32) in a staging buffer's bytes.
fn staging_parts<R: Real>(bytes: &[u8], layout: [(u64, u64); 3]) -> (Vec<u32>, Vec<R>, Vec<u32>) {
    let part = |(o, s): (u64, u64)| &bytes[o as usize..(o + s) as usize];
    (
        bytemuck::pod_collect_to_vec(part(layout[0])),
        bytemuck::pod_collect_to_vec(part(layout[1])),
        bytemuck::pod_collect_to_vec(part(layout[2])),
    )
}

/// The device precision whose buffers hold `R` (f32 or f64, the two [`Real`] types).
pub fn precision_of<R: Real>() -> Precision {
    if std::mem::size_of::<R>() == 8 {
        Precision::F64
    } else {
        Precision::F32
    }
}

/// The least collision count c (both partners counted, as in a reduction) of a replica of `n`
/// particles with c / n ≥ `cpp` in f64, the host's test in advance_to_cpp: cpp_gate stops the
/// device exactly where the host would.
fn collisions_goal(cpp: f64, n: u32) -> u64 {
    let n = f64::from(n);
    let mut c = (cpp * n).ceil().max(0.0) as u64;
    while c > 0 && (c - 1) as f64 / n >= cpp {
        c -= 1;
    }
    while (c as f64) / n < cpp {
        c += 1;
    }
    c
}

/// dem-cpu's stops on a reduction: NaN (or absurd values), then an overlap beyond
/// [`MAX_OVERLAP`]·d.
fn check_reduction<R: Real>(r: &Reduction<R>, step: u64) -> Result<(), DemError> {
    if !r.finite {
        return Err(DemError::NonFinite { step });
    }
    let overlap = r.max_overlap.to_f64() / DIAMETER;
    if overlap > MAX_OVERLAP {
        return Err(DemError::OverlapRunaway { step, overlap });
    }
    Ok(())
}

/// History entry `slot`: the reduction, the rescale factor written beside it, and the moments
/// Σ w², Σ w⁴ of a2.
fn history_entry<R: Real>(real: &[R], words: &[u32], slot: usize) -> (Reduction<R>, R, [f64; 2]) {
    let r = &real[8 * slot..8 * slot + 8];
    let w = &words[4 * slot..4 * slot + 4];
    let reduction = Reduction {
        kinetic_energy: r[0],
        momentum: [r[1], r[2], r[3], R::ZERO],
        contacts: u64::from(w[0]),
        collisions: u64::from(w[1]) | (u64::from(w[2]) << 32),
        max_overlap: r[4],
        finite: w[3] == 0,
    };
    (reduction, r[5], [r[6].to_f64(), r[7].to_f64()])
}
