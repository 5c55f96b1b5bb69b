//! The device buffers of one energy and momentum reduction: velocities, the partial sums of
//! every pass, the per-pass parameters, and the staging buffer the result is read through.
//!
//! Level 0 holds ⌈N / WG⌉ partial sums (one per workgroup of `reduce_energy.wgsl`), level k+1
//! holds ⌈len(k) / WG⌉, down to a level of one. Each level is sized exactly, so the kernels'
//! `arrayLength` guards are exact. Everything is allocated once per N and reused.

use super::kernels::{dispatch_grid, EnergyKernels};
use super::params::ReduceParams;
use super::{GpuContext, GpuError, GpuReal, Precision};

/// Buffers for reducing N particles' velocities at one precision.
#[derive(Debug)]
pub struct EnergyBuffers {
    n: u32,
    precision: Precision,
    /// The velocities: 3N reals, x, y, z of particle 0, then of particle 1, …
    pub velocities: wgpu::Buffer,
    /// One uniform `ReduceParams` per pass.
    pub params: Vec<wgpu::Buffer>,
    /// The partial sums of each pass (vec4 of reals each); the last holds one: the result.
    pub levels: Vec<wgpu::Buffer>,
    /// Item counts of `levels`.
    pub level_lens: Vec<u32>,
    /// Workgroup grid (x, y) of each pass.
    pub grids: Vec<(u32, u32)>,
    /// One bind group per pass (params, input, output).
    pub bind_groups: Vec<wgpu::BindGroup>,
    /// MAP_READ buffer the result is copied to.
    pub staging: wgpu::Buffer,
    /// log2 of the workgroup size of each pass: the depth of the addition tree is their sum.
    pass_depths: Vec<u32>,
}

impl EnergyBuffers {
    /// Allocate the buffers for `n ≥ 1` particles for `kernels`.
    pub fn new(ctx: &GpuContext, kernels: &EnergyKernels, n: usize) -> Result<Self, GpuError> {
        let max = ctx.limits().max_compute_workgroups_per_dimension;
        Self::with_dispatch_limit(ctx, kernels, n, max)
    }

    /// As [`EnergyBuffers::new`], with at most `max_per_dimension` workgroups along x per
    /// dispatch (the device's limit is the default). Tests use a small value to exercise the 2D
    /// workgroup grid that very large N needs, without allocating gigabytes.
    pub fn with_dispatch_limit(
        ctx: &GpuContext,
        kernels: &EnergyKernels,
        n: usize,
        max_per_dimension: u32,
    ) -> Result<Self, GpuError> {
        let precision = kernels.precision();
        if n == 0 {
            return Err(GpuError::InvalidInput(
                "a reduction needs at least one particle".to_string(),
            ));
        }
        if max_per_dimension == 0 {
            return Err(GpuError::InvalidInput(
                "max_per_dimension must be ≥ 1".to_string(),
            ));
        }
        let limit = ctx.limits().max_storage_buffer_binding_size;
        let velocity_bytes = 3 * n as u64 * precision.bytes();
        if velocity_bytes > limit {
            return Err(GpuError::TooLarge {
                what: format!("the velocities of {n} particles"),
                bytes: velocity_bytes,
                limit,
            });
        }
        let n32 = u32::try_from(n).map_err(|_| GpuError::TooLarge {
            what: format!("the velocities of {n} particles"),
            bytes: velocity_bytes,
            limit,
        })?;
        let device = &ctx.device;
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let velocities = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("velocities"),
            size: velocity_bytes,
            usage: storage,
            mapped_at_creation: false,
        });

        let item_bytes = 4 * precision.bytes();
        let mut levels = Vec::new();
        let mut level_lens = Vec::new();
        let mut grids = Vec::new();
        let mut pass_depths = Vec::new();
        let mut input_len = n32;
        loop {
            let kernel = if levels.is_empty() {
                &kernels.reduce_energy
            } else {
                &kernels.reduce_partials
            };
            let wg = kernel.workgroup_size;
            let groups = input_len.div_ceil(wg);
            grids.push(dispatch_grid(groups, max_per_dimension));
            pass_depths.push(wg.trailing_zeros());
            levels.push(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("partial sums, level {}", levels.len())),
                size: u64::from(groups) * item_bytes,
                usage: storage,
                mapped_at_creation: false,
            }));
            level_lens.push(groups);
            input_len = groups;
            if groups == 1 {
                break;
            }
        }
        let params: Vec<wgpu::Buffer> = (0..levels.len())
            .map(|pass| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(&format!("reduce params, pass {pass}")),
                    size: std::mem::size_of::<ReduceParams>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            })
            .collect();
        let bind_groups = (0..levels.len())
            .map(|pass| {
                let input = if pass == 0 {
                    &velocities
                } else {
                    &levels[pass - 1]
                };
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(&format!("reduction, pass {pass}")),
                    layout: &kernels.layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: params[pass].as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: input.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: levels[pass].as_entire_binding(),
                        },
                    ],
                })
            })
            .collect();
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("reduction staging"),
            size: item_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Self {
            n: n32,
            precision,
            velocities,
            params,
            levels,
            level_lens,
            grids,
            bind_groups,
            staging,
            pass_depths,
        })
    }

    /// The number of particles.
    pub fn n(&self) -> usize {
        self.n as usize
    }

    /// The precision of the buffers.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The number of passes (dispatches) of one reduction.
    pub fn passes(&self) -> usize {
        self.levels.len()
    }

    /// The depth of the addition tree: the most additions any one particle's term takes part in
    /// (the sum of log2(workgroup size) over the passes). Error bounds of the sum scale with it.
    pub fn summation_depth(&self) -> u32 {
        self.pass_depths.iter().sum()
    }

    /// The parameters of each pass for particle mass `mass`.
    pub fn pass_params(&self, mass: f32) -> Vec<ReduceParams> {
        std::iter::once(self.n)
            .chain(self.level_lens[..self.level_lens.len() - 1].iter().copied())
            .map(|n| ReduceParams::new(n, mass))
            .collect()
    }

    /// Upload the velocities, one `[x, y, z]` per particle; `T` must match the precision.
    pub fn write_velocities<T: GpuReal>(
        &self,
        ctx: &GpuContext,
        velocities: &[[T; 3]],
    ) -> Result<(), GpuError> {
        if T::PRECISION != self.precision {
            return Err(GpuError::InvalidInput(format!(
                "velocities are {} but the buffers are {}",
                T::PRECISION.wgsl_type(),
                self.precision.wgsl_type()
            )));
        }
        if velocities.len() != self.n() {
            return Err(GpuError::InvalidInput(format!(
                "{} velocities given for {} particles",
                velocities.len(),
                self.n
            )));
        }
        ctx.queue
            .write_buffer(&self.velocities, 0, bytemuck::cast_slice(velocities));
        Ok(())
    }

    /// Fill every output buffer (each level of partial sums and the staging buffer) with NaN, so
    /// that a value the kernels fail to write shows as NaN in the result instead of passing for
    /// an old one (STYLE principle 11; tests call it before each reduction).
    pub fn poison(&self, ctx: &GpuContext) {
        let nan_bytes = |bytes: u64| -> Vec<u8> {
            match self.precision {
                Precision::F32 => {
                    bytemuck::cast_slice(&vec![f32::NAN; (bytes / 4) as usize]).to_vec()
                }
                Precision::F64 => {
                    bytemuck::cast_slice(&vec![f64::NAN; (bytes / 8) as usize]).to_vec()
                }
            }
        };
        for level in self.levels.iter().chain(std::iter::once(&self.staging)) {
            ctx.queue.write_buffer(level, 0, &nan_bytes(level.size()));
        }
    }
}
