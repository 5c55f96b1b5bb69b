//! dem-gpu's per-run device data ([`DemGpuBuffers`]): every buffer the kernels bind, allocated
//! once for a run's N, grid and precision, with the bind groups that tie them to the kernels and
//! the workgroup grids of every dispatch. A step allocates nothing; only growing the neighbour
//! capacity (an overflow at the initial build, or an explicit call) reallocates one buffer.

use bytemuck::Pod;

use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{Real, Vec4};
use crate::gpu::kernels::dispatch_grid;
use crate::gpu::{new_buffer, GpuContext, GpuError};

use super::kernels::DemKernels;
use super::params::PassParams;

/// Per-entry u32 words of the indirect dispatch arguments (x, y, z).
pub const ARGS_WORDS: usize = 3;

/// Inputs per workgroup of `cell_scan` (its `BLOCK`: 64 invocations × 4 inputs); keep in sync
/// with shaders/cell_scan.wgsl (the 1-, 2- and 3-level exactness test fails on a mismatch).
pub const SCAN_BLOCK: u64 = 256;

/// Words of the stats buffer. Word 0: the largest neighbour count at any build (the overflow
/// flag); word 1: rebuilds decided on the device; word 2: reductions recorded in the history;
/// word 3: the rebuild flag (raised by kick_drift, consumed by rebuild_test).
pub const STATS_WORDS: usize = 4;

/// Every device buffer of one run.
#[derive(Debug)]
pub struct DemGpuBuffers {
    /// `GridParams` (uniform).
    pub grid: wgpu::Buffer,
    /// `SimParams<R>` (uniform).
    pub sim: wgpu::Buffer,
    /// Positions in [0, L)³ (vec4 per particle, cell order after each build).
    pub positions: wgpu::Buffer,
    /// Velocities.
    pub velocities: wgpu::Buffer,
    /// Contact forces.
    pub forces: wgpu::Buffer,
    /// Positions at the last build.
    pub position_at_build: wgpu::Buffer,
    /// Displacements since the last build.
    pub displacement: wgpu::Buffer,
    /// Squared displacements since the last build.
    pub displacement_sq: wgpu::Buffer,
    /// Cell of each particle.
    pub cell_of: wgpu::Buffer,
    /// Slot of each particle in its cell.
    pub cell_slot: wgpu::Buffer,
    /// Particles per cell, n_cells + 1 (the last always 0); zero between builds.
    pub cell_counts: wgpu::Buffer,
    /// First sorted slot of each cell, n_cells + 1 (the last is N).
    pub cell_start: wgpu::Buffer,
    /// The gather source of each sorted slot.
    pub sorted_index: wgpu::Buffer,
    /// 0, 1, …, N − 1: the index of reorder's copy back.
    pub identity_index: wgpu::Buffer,
    /// True neighbour count per particle.
    pub neighbour_count: wgpu::Buffer,
    /// Neighbour lists, max_neighbours per particle.
    pub neighbours: wgpu::Buffer,
    /// Contacts per particle.
    pub contacts: wgpu::Buffer,
    /// Collisions per particle since the start.
    pub collisions: wgpu::Buffer,
    /// Largest overlap per particle since the last reduction.
    pub max_overlap: wgpu::Buffer,
    /// The particle held in each slot.
    pub particle_id: wgpu::Buffer,
    /// Back buffers of reorder: positions, velocities, forces, collisions, max overlap, ids.
    pub back: [wgpu::Buffer; 6],
    /// Level k of the scan: the block totals it writes.
    pub scan_totals: Vec<wgpu::Buffer>,
    /// Level k ≥ 1 of the scan: its output (the scanned totals of level k − 1), at index k − 1.
    pub scan_outputs: Vec<wgpu::Buffer>,
    /// Workgroup grid of each scan level.
    pub scan_grids: Vec<(u32, u32)>,
    /// Pass parameters of each scan level: (scan, add).
    pub scan_params: Vec<(wgpu::Buffer, wgpu::Buffer)>,
    /// Reduction partials (real part: 2 vec4 per partial) of each level.
    pub reduce_real: Vec<wgpu::Buffer>,
    /// Reduction partials (u32 part: 1 vec4 per partial) of each level.
    pub reduce_u32: Vec<wgpu::Buffer>,
    /// Workgroup grid of each reduction pass (0: reduce_particles; k ≥ 1: reduce_final into k).
    pub reduce_grids: Vec<(u32, u32)>,
    /// Pass parameters of each reduce_final pass (into level k + 1, at index k).
    pub reduce_params: Vec<wgpu::Buffer>,
    /// The history ring of recorded reductions: real part, 2 vec4 per entry.
    pub history_real: wgpu::Buffer,
    /// The history ring: u32 part, 1 vec4 per entry.
    pub history_u32: wgpu::Buffer,
    /// The stats words ([`STATS_WORDS`]).
    pub stats: wgpu::Buffer,
    /// Indirect arguments of the rebuild when it happens: entry 0 the particle grid, entry
    /// 1 + k scan level k.
    pub full_args: wgpu::Buffer,
    /// The indirect arguments rebuild_test writes (full or zero) for the next rebuild.
    pub dispatch_args: wgpu::Buffer,
    /// The fused path's indirect arguments of every per-particle, reduction and rescale dispatch
    /// (entry 0 the particle grid, entry 1 + k reduction pass k), reset from `gate_full` at the
    /// start of each submit and zeroed by cpp_gate when advance_to_cpp's goal is reached.
    pub gate_args: wgpu::Buffer,
    /// The full values of `gate_args`.
    pub gate_full: wgpu::Buffer,
    /// cpp_gate's goal: collisions (low, high word) and replicas.
    pub goal: wgpu::Buffer,
    /// MAP_READ buffers of the per-submit readback: stats, then history (real), then history
    /// (u32). Blocks alternate between the two ([`super::DemGpu`] with `chunked_submit` maps one
    /// while it records into the other).
    pub staging: [wgpu::Buffer; 2],
    /// Workgroup grid of the per-particle kernels.
    pub particle_grid: (u32, u32),
    /// Checks held by the history ring (each an entry per replica).
    pub history_capacity: u32,
    /// Replicas side by side.
    pub replicas: u32,
}

/// The bind groups of every dispatch.
#[derive(Debug)]
pub struct BindGroups {
    /// cell_count.
    pub cell_count: wgpu::BindGroup,
    /// cell_scan's scan pass at each level.
    pub scan: Vec<wgpu::BindGroup>,
    /// cell_scan's add pass at each level but the top.
    pub scan_add: Vec<wgpu::BindGroup>,
    /// cell_scatter.
    pub cell_scatter: wgpu::BindGroup,
    /// cell_rank.
    pub cell_rank: wgpu::BindGroup,
    /// reorder, front → back through the sorted index.
    pub reorder_gather: wgpu::BindGroup,
    /// reorder, back → front through the identity.
    pub reorder_copy_back: wgpu::BindGroup,
    /// neighbour_build.
    pub neighbour_build: wgpu::BindGroup,
    /// contact_forces.
    pub contact_forces: wgpu::BindGroup,
    /// kick_drift.
    pub kick_drift: wgpu::BindGroup,
    /// force_kick_drift (and force_kick): reads this set's positions and velocities, writes the
    /// other set's.
    pub force_kick_drift: wgpu::BindGroup,
    /// kick.
    pub kick: wgpu::BindGroup,
    /// rescale.
    pub rescale: wgpu::BindGroup,
    /// reduce_particles.
    pub reduce_particles: wgpu::BindGroup,
    /// reduce_final, level k → k + 1 at index k.
    pub reduce_final: Vec<wgpu::BindGroup>,
    /// rebuild_test.
    pub rebuild_test: wgpu::BindGroup,
    /// cpp_gate.
    pub cpp_gate: wgpu::BindGroup,
}

/// (offset, bytes) of the staging regions: stats, history real, history u32, for a ring of
/// `entries` entries (checks × replicas).
pub fn staging_layout(entries: u32, real_bytes: u64) -> [(u64, u64); 3] {
    let stats = (STATS_WORDS * 4) as u64;
    let real = u64::from(entries) * 2 * 4 * real_bytes;
    let words = u64::from(entries) * 16;
    [(0, stats), (stats, real), (stats + real, words)]
}

impl DemGpuBuffers {
    /// Allocate every buffer for `grid` and `sim`, upload the parameters, positions and
    /// velocities, and create the bind groups. The particle buffers start in the given order
    /// (particle_id = 0, 1, …).
    #[expect(clippy::too_many_arguments, reason = "one run's whole setup")]
    pub fn new<R: Real>(
        ctx: &GpuContext,
        kernels: &DemKernels,
        grid: &GridParams,
        sim: &SimParams<R>,
        positions: &[Vec4<R>],
        velocities: &[Vec4<R>],
        history_capacity: u32,
        max_per_dimension: u32,
    ) -> Result<Self, GpuError> {
        let device = &ctx.device;
        // Every per-particle buffer holds all replicas side by side.
        let replicas = u64::from(grid.replicas.max(1));
        let per_replica = grid.n as u64;
        let n = per_replica * replicas;
        let rb = std::mem::size_of::<R>() as u64;
        let limit = ctx.limits().max_storage_buffer_binding_size;
        let neighbour_bytes = n * u64::from(grid.max_neighbours) * 4;
        if neighbour_bytes > limit {
            return Err(GpuError::TooLarge {
                what: format!("the neighbour lists of {n} particles"),
                bytes: neighbour_bytes,
                limit,
            });
        }
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let uniform = |label: &str, bytes: &[u8]| {
            let usage = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
            let b = new_buffer(device, label, bytes.len() as u64, usage);
            ctx.queue.write_buffer(&b, 0, bytes);
            b
        };
        // Exactly sized storage (arrayLength guards depend on it): sizes are multiples of 4,
        // and at least one element.
        let exact = |label: &str, bytes: u64| new_buffer(device, label, bytes.max(4), usage);
        let vec4 = 4 * rb;
        let wg = u64::from(kernels.kick.workgroup_size());
        let groups = |len: u64| len.div_ceil(wg) as u32;
        let particle_grid = dispatch_grid(groups(n), max_per_dimension);

        let grid_buffer = uniform("grid params", bytemuck::bytes_of(grid));
        let sim_buffer = uniform("sim params", bytemuck::bytes_of(sim));
        let positions_buffer = exact("positions", n * vec4);
        let velocities_buffer = exact("velocities", n * vec4);
        ctx.queue
            .write_buffer(&positions_buffer, 0, bytemuck::cast_slice(positions));
        ctx.queue
            .write_buffer(&velocities_buffer, 0, bytemuck::cast_slice(velocities));
        let ids: Vec<u32> = (0..n as u32).collect();
        let particle_id = exact("particle id", n * 4);
        ctx.queue
            .write_buffer(&particle_id, 0, bytemuck::cast_slice(&ids));
        let identity_index = exact("identity index", n * 4);
        ctx.queue
            .write_buffer(&identity_index, 0, bytemuck::cast_slice(&ids));

        // Scan levels: level 0 scans n_cells + 1 counts; each level's block totals are the next
        // level's input, until one block holds a level.
        let mut scan_totals = Vec::new();
        let mut scan_outputs = Vec::new();
        let mut scan_grids = Vec::new();
        let mut scan_params = Vec::new();
        let mut len = u64::from(grid.n_cells) * replicas + 1;
        loop {
            let g = len.div_ceil(SCAN_BLOCK) as u32;
            scan_grids.push(dispatch_grid(g, max_per_dimension));
            scan_params.push((
                uniform(
                    "scan params",
                    bytemuck::bytes_of(&PassParams::new(len as u32, false)),
                ),
                uniform(
                    "scan add params",
                    bytemuck::bytes_of(&PassParams::new(len as u32, true)),
                ),
            ));
            scan_totals.push(exact("scan block totals", u64::from(g) * 4));
            if g == 1 {
                break;
            }
            scan_outputs.push(exact("scanned block totals", u64::from(g) * 4));
            len = u64::from(g);
        }

        // Reduction levels, each replica with its own partials (replica-major): level 0 from
        // reduce_particles, inner reduce_final passes while a replica has more than a workgroup
        // of partials, then the last pass (one workgroup, or one per replica with
        // `per_replica_reduce`; one result per replica, recorded).
        let mut reduce_real = Vec::new();
        let mut reduce_u32 = Vec::new();
        let mut reduce_grids = Vec::new();
        let mut reduce_params = Vec::new();
        let b32 = replicas as u32;
        // reduce_particles: one workgroup per WG · PER_INVOCATION particles (see the shader);
        // reduce_final: one per WG partials.
        let wp = u64::from(kernels.reduce_particles.workgroup_size());
        let wf = u64::from(kernels.reduce_final.workgroup_size());
        let block = wp * u64::from(kernels.reduce_per_invocation());
        let mut per = per_replica.div_ceil(block).max(1);
        let mut push_level = |count: u64, grid: (u32, u32)| {
            reduce_grids.push(grid);
            reduce_real.push(exact("reduction partials (real)", count * 2 * vec4));
            reduce_u32.push(exact("reduction partials (u32)", count * 16));
        };
        push_level(
            per * replicas,
            dispatch_grid((per * replicas) as u32, max_per_dimension),
        );
        loop {
            let last = per <= wf;
            reduce_params.push(uniform(
                "reduce params",
                bytemuck::bytes_of(&PassParams::for_replicas(per as u32, last, b32)),
            ));
            if last {
                // One workgroup for all replicas, or one per replica (`per_replica_reduce`).
                let grid = if kernels.variants().per_replica_reduce {
                    dispatch_grid(b32, max_per_dimension)
                } else {
                    (1, 1)
                };
                push_level(replicas, grid);
                break;
            }
            let next = per.div_ceil(wf);
            push_level(
                next * replicas,
                dispatch_grid((next * replicas) as u32, max_per_dimension),
            );
            per = next;
        }

        let args_entries = 1 + scan_grids.len();
        let mut full: Vec<u32> = vec![particle_grid.0, particle_grid.1, 1];
        for &(x, y) in &scan_grids {
            full.extend([x, y, 1]);
        }
        let full_args = exact(
            "full rebuild arguments",
            (args_entries * ARGS_WORDS * 4) as u64,
        );
        ctx.queue
            .write_buffer(&full_args, 0, bytemuck::cast_slice(&full));
        let dispatch_args = new_buffer(
            device,
            "rebuild dispatch arguments",
            (args_entries * ARGS_WORDS * 4) as u64,
            usage | wgpu::BufferUsages::INDIRECT,
        );
        let mut gate: Vec<u32> = vec![particle_grid.0, particle_grid.1, 1];
        for &(x, y) in &reduce_grids {
            gate.extend([x, y, 1]);
        }
        let gate_full = exact("full gate arguments", (gate.len() * 4) as u64);
        ctx.queue
            .write_buffer(&gate_full, 0, bytemuck::cast_slice(&gate));
        let gate_args = new_buffer(
            device,
            "gate arguments",
            (gate.len() * 4) as u64,
            usage | wgpu::BufferUsages::INDIRECT,
        );
        ctx.queue
            .write_buffer(&gate_args, 0, bytemuck::cast_slice(&gate));
        let goal = exact("cpp goal", 12);
        let entries = u64::from(history_capacity) * replicas;
        let history_real = exact("history (real)", entries * 2 * vec4);
        let history_u32 = exact("history (u32)", entries * 16);
        let stats = exact("stats", (STATS_WORDS * 4) as u64);
        let [_, _, (off, last)] = staging_layout(entries as u32, rb);
        // Two, so that a block's readback can be mapped while the next block records
        // (`chunked_submit`); otherwise only the first is used.
        let staging = ["dem-gpu staging 0", "dem-gpu staging 1"].map(|label| {
            let usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
            new_buffer(device, label, off + last, usage)
        });

        let cells = u64::from(grid.n_cells) * replicas + 1;
        Ok(Self {
            forces: exact("forces", n * vec4),
            position_at_build: exact("positions at build", n * vec4),
            displacement: exact("displacements", n * vec4),
            displacement_sq: exact("squared displacements", n * rb),
            cell_of: exact("cell of particle", n * 4),
            cell_slot: exact("slot in cell", n * 4),
            cell_counts: exact("cell counts", cells * 4),
            cell_start: exact("cell starts", cells * 4),
            sorted_index: exact("sorted index", n * 4),
            identity_index,
            neighbour_count: exact("neighbour counts", n * 4),
            neighbours: exact("neighbours", neighbour_bytes),
            contacts: exact("contacts", n * 4),
            collisions: exact("collisions", n * 4),
            max_overlap: exact("max overlap", n * rb),
            particle_id,
            back: [
                exact("back positions", n * vec4),
                exact("back velocities", n * vec4),
                exact("back forces", n * vec4),
                exact("back collisions", n * 4),
                exact("back max overlap", n * rb),
                exact("back particle id", n * 4),
            ],
            grid: grid_buffer,
            sim: sim_buffer,
            positions: positions_buffer,
            velocities: velocities_buffer,
            scan_totals,
            scan_outputs,
            scan_grids,
            scan_params,
            reduce_real,
            reduce_u32,
            reduce_grids,
            reduce_params,
            history_real,
            history_u32,
            stats,
            full_args,
            dispatch_args,
            gate_args,
            gate_full,
            goal,
            staging,
            particle_grid,
            history_capacity,
            replicas: b32,
        })
    }

    /// Replace the neighbour lists by a buffer for `max_neighbours` per particle slot, `particles`
    /// slots (all replicas'); too large for one binding of `device` is [`GpuError::TooLarge`]. The
    /// bind groups must then be made again.
    pub fn resize_neighbours(
        &mut self,
        device: &wgpu::Device,
        particles: usize,
        max_neighbours: u32,
    ) -> Result<(), GpuError> {
        let bytes = particles as u64 * u64::from(max_neighbours) * 4;
        let limit = device.limits().max_storage_buffer_binding_size;
        if bytes > limit {
            return Err(GpuError::TooLarge {
                what: format!("the neighbour lists of {particles} particles"),
                bytes,
                limit,
            });
        }
        self.neighbours = new_buffer(device, "neighbours", bytes.max(4), self.neighbours.usage());
        Ok(())
    }

    /// The bind groups of every dispatch over these buffers (positions and velocities in
    /// `positions`, `velocities`).
    pub fn bind_groups(&self, device: &wgpu::Device, k: &DemKernels) -> BindGroups {
        self.bind_groups_for(device, k, false)
    }

    /// The bind groups with the current positions and velocities in `positions`, `velocities`
    /// (`swapped` false) or in reorder's back buffers `back[0]`, `back[1]` (`swapped` true; the
    /// front pair is then reorder's scratch). force_kick_drift writes into the other pair, so
    /// the host alternates the two sets from one fused step to the next.
    pub fn bind_groups_for(
        &self,
        device: &wgpu::Device,
        k: &DemKernels,
        swapped: bool,
    ) -> BindGroups {
        let (pos, vel, other_pos, other_vel) = if swapped {
            (
                &self.back[0],
                &self.back[1],
                &self.positions,
                &self.velocities,
            )
        } else {
            (
                &self.positions,
                &self.velocities,
                &self.back[0],
                &self.back[1],
            )
        };
        let levels = self.scan_grids.len();
        let scan_input = |l: usize| {
            if l == 0 {
                &self.cell_counts
            } else {
                &self.scan_totals[l - 1]
            }
        };
        let scan_output = |l: usize| {
            if l == 0 {
                &self.cell_start
            } else {
                &self.scan_outputs[l - 1]
            }
        };
        let front = [
            pos,
            vel,
            &self.forces,
            &self.collisions,
            &self.max_overlap,
            &self.particle_id,
        ];
        let mut back: Vec<&wgpu::Buffer> = self.back.iter().collect();
        back[0] = other_pos;
        back[1] = other_vel;
        let reorder = |index: &wgpu::Buffer, src: &[&wgpu::Buffer], dst: &[&wgpu::Buffer]| {
            let mut all = vec![&self.grid, index];
            all.extend_from_slice(src);
            all.extend_from_slice(dst);
            k.reorder.bind(device, &all)
        };
        let top = self.reduce_real.len() - 1;
        BindGroups {
            cell_count: k.cell_count.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    pos,
                    &self.cell_of,
                    &self.cell_slot,
                    &self.cell_counts,
                ],
            ),
            scan: (0..levels)
                .map(|l| {
                    k.cell_scan.bind(
                        device,
                        &[
                            &self.scan_params[l].0,
                            scan_input(l),
                            scan_output(l),
                            &self.scan_totals[l],
                        ],
                    )
                })
                .collect(),
            scan_add: (0..levels - 1)
                .map(|l| {
                    k.cell_scan.bind(
                        device,
                        &[
                            &self.scan_params[l].1,
                            scan_input(l),
                            scan_output(l),
                            scan_output(l + 1),
                        ],
                    )
                })
                .collect(),
            cell_scatter: k.cell_scatter.bind(
                device,
                &[
                    &self.grid,
                    &self.cell_of,
                    &self.cell_slot,
                    &self.cell_start,
                    &self.sorted_index,
                ],
            ),
            cell_rank: k.cell_rank.bind(
                device,
                &[
                    &self.grid,
                    &self.cell_of,
                    &self.cell_start,
                    &self.sorted_index,
                    &self.cell_slot,
                ],
            ),
            reorder_gather: reorder(&self.sorted_index, &front, &back),
            reorder_copy_back: reorder(&self.identity_index, &back, &front),
            neighbour_build: k.neighbour_build.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    pos,
                    &self.cell_start,
                    &self.neighbour_count,
                    &self.neighbours,
                    &self.position_at_build,
                    &self.displacement,
                    &self.stats,
                ],
            ),
            contact_forces: k.contact_forces.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    pos,
                    vel,
                    &self.neighbour_count,
                    &self.neighbours,
                    &self.forces,
                    &self.contacts,
                    &self.collisions,
                    &self.max_overlap,
                ],
            ),
            kick_drift: k.kick_drift.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    &self.forces,
                    vel,
                    pos,
                    &self.displacement,
                    &self.displacement_sq,
                    &self.stats,
                    &self.position_at_build,
                ],
            ),
            force_kick_drift: k.force_kick_drift.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    pos,
                    vel,
                    &self.position_at_build,
                    &self.neighbours,
                    &self.forces,
                    &self.contacts,
                    &self.collisions,
                    &self.max_overlap,
                    other_pos,
                    other_vel,
                    &self.stats,
                ],
            ),
            kick: k
                .kick
                .bind(device, &[&self.grid, &self.sim, &self.forces, vel]),
            rescale: k.rescale.bind(
                device,
                &[
                    &self.grid,
                    &self.sim,
                    &self.reduce_real[top],
                    &self.stats,
                    vel,
                    &self.history_real,
                ],
            ),
            reduce_particles: k.reduce_particles.bind(
                device,
                &[
                    &self.grid,
                    vel,
                    &self.contacts,
                    &self.collisions,
                    &self.max_overlap,
                    &self.reduce_real[0],
                    &self.reduce_u32[0],
                    &self.reduce_real[top],
                    pos,
                ],
            ),
            reduce_final: (0..top)
                .map(|l| {
                    k.reduce_final.bind(
                        device,
                        &[
                            &self.reduce_params[l],
                            &self.reduce_real[l],
                            &self.reduce_u32[l],
                            &self.reduce_real[l + 1],
                            &self.reduce_u32[l + 1],
                            &self.history_real,
                            &self.history_u32,
                            &self.stats,
                        ],
                    )
                })
                .collect(),
            cpp_gate: k.cpp_gate.bind(
                device,
                &[&self.reduce_u32[top], &self.goal, &self.gate_args],
            ),
            rebuild_test: k
                .rebuild_test
                .bind(device, &[&self.full_args, &self.dispatch_args, &self.stats]),
        }
    }
}

/// Read the whole of `buffer` (COPY_SRC) through a new staging buffer: for tests,
/// dumps and the final state, never per step.
pub fn read_buffer<T: Pod>(
    ctx_device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
) -> Result<Vec<T>, GpuError> {
    let size = buffer.size();
    let usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
    let staging = new_buffer(ctx_device, "readback", size, usage);
    let mut encoder = ctx_device.create_command_encoder(&Default::default());
    encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
    queue.submit([encoder.finish()]);
    let bytes = map_read(ctx_device, &staging, size)?;
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}

/// Map the first `size` bytes of a MAP_READ buffer, wait, copy them out and unmap.
pub fn map_read(
    device: &wgpu::Device,
    staging: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u8>, GpuError> {
    MappedRead::start(staging, size).finish(device, staging, None)
}

/// A map of a MAP_READ buffer requested ([`MappedRead::start`]) and not yet waited for
/// ([`MappedRead::finish`]): in between, the host may record and submit more work (that does
/// not touch this buffer) while the device runs up to the readback's copy.
#[derive(Debug)]
pub struct MappedRead {
    size: u64,
    done: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

impl MappedRead {
    /// Ask for the first `size` bytes of `staging` to be mapped once the work submitted so far
    /// that uses it is done.
    pub fn start(staging: &wgpu::Buffer, size: u64) -> Self {
        let (sender, done) = std::sync::mpsc::channel();
        staging
            .slice(0..size)
            .map_async(wgpu::MapMode::Read, move |result| {
                // The receiver waits in finish; if it is gone there is no one to tell.
                let _ = sender.send(result);
            });
        Self { size, done }
    }

    /// Wait for `submission` (`None`: everything submitted so far), then copy the mapped bytes
    /// out and unmap `staging` (the buffer given to [`Self::start`]).
    pub fn finish(
        self,
        device: &wgpu::Device,
        staging: &wgpu::Buffer,
        submission: Option<wgpu::SubmissionIndex>,
    ) -> Result<Vec<u8>, GpuError> {
        let fail = |message: String| GpuError::Readback {
            what: "a dem-gpu buffer".to_string(),
            message,
        };
        device
            .poll(wgpu::PollType::Wait {
                submission_index: submission,
                timeout: None,
            })
            .map_err(|e| fail(e.to_string()))?;
        self.done
            .recv()
            .map_err(|e| fail(e.to_string()))?
            .map_err(|e| fail(e.to_string()))?;
        let slice = staging.slice(0..self.size);
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| fail(e.to_string()))?
            .to_vec();
        staging.unmap();
        Ok(bytes)
    }
}
