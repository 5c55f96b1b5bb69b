//! dem-gpu's compute pipelines, built once per device and precision ([`DemKernels`]), and each
//! kernel's bind-group layout, declared once ([`DemKernel::bindings`], in `@binding` order).
//!
//! Every kernel shares its name with its file in `shaders/` and with its dem-cpu counterpart in
//! `src/dem/cpu/` (STYLE principle 1). The test `dem_kernel_bindings_match_wgsl` compares each
//! declaration here with the `@binding`s naga finds in the WGSL.

use crate::gpu::kernels::{compile_with, CompiledKernel};
use crate::gpu::shaders::{self, Kernel};
use crate::gpu::{GpuContext, GpuError, Precision};

/// How a kernel binds one buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

use Binding::{Read, ReadWrite, Uniform};

/// One kernel of the engine: its WGSL file and its bindings in `@binding` order (0, 1, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DemKernel {
    /// The file in `shaders/` (entry point `main`).
    pub kernel: Kernel,
    /// The bindings of group 0, in order.
    pub bindings: &'static [Binding],
}

/// `cell_count`: grid, sim, positions, cell of particle, slot in cell, cell counts (atomic).
pub const CELL_COUNT: DemKernel = DemKernel {
    kernel: shaders::CELL_COUNT,
    bindings: &[Uniform, Uniform, Read, ReadWrite, ReadWrite, ReadWrite],
};
/// `cell_scan`: pass params, input (zeroed as read), output, block sums.
pub const CELL_SCAN: DemKernel = DemKernel {
    kernel: shaders::CELL_SCAN,
    bindings: &[Uniform, ReadWrite, ReadWrite, ReadWrite],
};
/// `cell_scatter`: grid, cell of particle, slot in cell, cell starts, sorted index.
pub const CELL_SCATTER: DemKernel = DemKernel {
    kernel: shaders::CELL_SCATTER,
    bindings: &[Uniform, Read, Read, Read, ReadWrite],
};
/// `reorder`: grid, index, six sources (positions, velocities, forces, collisions, max overlap,
/// particle id), six destinations in the same order.
pub const REORDER: DemKernel = DemKernel {
    kernel: shaders::REORDER,
    bindings: &[
        Uniform, Read, Read, Read, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite,
        ReadWrite, ReadWrite, ReadWrite,
    ],
};
/// `neighbour_build`: grid, sim, positions, cell starts, neighbour counts, neighbours, positions
/// at build, displacements, stats (atomic; word 0: largest count).
pub const NEIGHBOUR_BUILD: DemKernel = DemKernel {
    kernel: shaders::NEIGHBOUR_BUILD,
    bindings: &[
        Uniform, Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
    ],
};
/// `contact_forces`: grid, sim, positions, velocities, neighbour counts, neighbours, forces,
/// contacts, collisions, max overlap.
pub const CONTACT_FORCES: DemKernel = DemKernel {
    kernel: shaders::CONTACT_FORCES,
    bindings: &[
        Uniform, Uniform, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
    ],
};
/// `kick_drift`: grid, sim, forces, velocities, positions, displacements, squared displacements,
/// stats (atomic; word 3: the rebuild flag), positions at build (the rebuild decision).
pub const KICK_DRIFT: DemKernel = DemKernel {
    kernel: shaders::KICK_DRIFT,
    bindings: &[
        Uniform, Uniform, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read,
    ],
};
/// `kick`: grid, sim, forces, velocities.
pub const KICK: DemKernel = DemKernel {
    kernel: shaders::KICK,
    bindings: &[Uniform, Uniform, Read, ReadWrite],
};
/// `force_kick_drift`: grid, sim, positions, velocities, positions at build (with the list
/// lengths), neighbours, forces, contacts, collisions, max overlap, positions out, velocities
/// out, stats (atomic; word 3: the rebuild flag).
pub const FORCE_KICK_DRIFT: DemKernel = DemKernel {
    kernel: shaders::FORCE_KICK_DRIFT,
    bindings: &[
        Uniform, Uniform, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
        ReadWrite, ReadWrite, ReadWrite,
    ],
};
/// `rescale`: grid, sim, the final reduction, stats, velocities, history (real part).
pub const RESCALE: DemKernel = DemKernel {
    kernel: shaders::RESCALE,
    bindings: &[Uniform, Uniform, Read, Read, ReadWrite, ReadWrite],
};
/// `reduce_particles`: grid, velocities, contacts, collisions, max overlap (reset), partials
/// (real, u32), the previous reduction's totals (the reference of the a2 moments).
pub const REDUCE_PARTICLES: DemKernel = DemKernel {
    kernel: shaders::REDUCE_PARTICLES,
    bindings: &[
        Uniform, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, Read,
    ],
};
/// `reduce_final`: pass params, input partials (real, u32), output partials (real, u32),
/// history (real, u32), stats (atomic; word 2: reductions recorded).
pub const REDUCE_FINAL: DemKernel = DemKernel {
    kernel: shaders::REDUCE_FINAL,
    bindings: &[
        Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
    ],
};
/// `rebuild_test`: full dispatch arguments, dispatch arguments (indirect), stats (atomic; word 1:
/// rebuilds, word 3: the rebuild flag, consumed).
pub const REBUILD_TEST: DemKernel = DemKernel {
    kernel: shaders::REBUILD_TEST,
    bindings: &[Read, ReadWrite, ReadWrite],
};

/// `cpp_gate`: the final reduction (u32 part), the goal (collisions low, high; replicas), the
/// gated dispatches' indirect arguments.
pub const CPP_GATE: DemKernel = DemKernel {
    kernel: shaders::CPP_GATE,
    bindings: &[Read, Read, ReadWrite],
};

/// `structure_factor`: grid, sim, modes, positions, velocities, partials.
pub const STRUCTURE_FACTOR: DemKernel = DemKernel {
    kernel: shaders::STRUCTURE_FACTOR,
    bindings: &[Uniform, Uniform, Read, Read, Read, ReadWrite],
};
/// `structure_factor_sum`: pass params (n = workgroups), partials, sums.
pub const STRUCTURE_FACTOR_SUM: DemKernel = DemKernel {
    kernel: shaders::STRUCTURE_FACTOR_SUM,
    bindings: &[Uniform, Read, ReadWrite],
};

/// Every kernel of the engine.
pub const DEM_KERNELS: &[DemKernel] = &[
    CELL_COUNT,
    CELL_SCAN,
    CELL_SCATTER,
    REORDER,
    NEIGHBOUR_BUILD,
    CONTACT_FORCES,
    KICK_DRIFT,
    KICK,
    FORCE_KICK_DRIFT,
    RESCALE,
    REDUCE_PARTICLES,
    REDUCE_FINAL,
    REBUILD_TEST,
    CPP_GATE,
    STRUCTURE_FACTOR,
    STRUCTURE_FACTOR_SUM,
];

/// A compiled kernel of the engine with its bind-group layout.
#[derive(Debug)]
pub struct DemPipeline {
    /// What it is.
    pub kernel: DemKernel,
    /// Its layout, from [`DemKernel::bindings`].
    pub layout: wgpu::BindGroupLayout,
    /// The pipeline and workgroup size.
    pub compiled: CompiledKernel,
}

impl DemPipeline {
    /// A bind group of `buffers`, one per binding in order (the one place a kernel's buffers are
    /// bound). Panics if the count differs: that is a bug in the caller, not an input error.
    pub fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        assert_eq!(
            buffers.len(),
            self.kernel.bindings.len(),
            "{}: wrong number of buffers",
            self.kernel.kernel.file
        );
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.kernel.kernel.file),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// The workgroup size (x) read from the WGSL.
    pub fn workgroup_size(&self) -> u32 {
        self.compiled.workgroup_size
    }
}

/// The bind-group layout of `kernel`.
pub fn layout(device: &wgpu::Device, kernel: &DemKernel) -> wgpu::BindGroupLayout {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = kernel
        .bindings
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b {
                    Uniform => wgpu::BufferBindingType::Uniform,
                    Read => wgpu::BufferBindingType::Storage { read_only: true },
                    ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(kernel.kernel.file),
        entries: &entries,
    })
}

/// Every pipeline of the engine at one precision, built once per device.
#[derive(Debug)]
pub struct DemKernels {
    precision: Precision,
    /// [`CELL_COUNT`].
    pub cell_count: DemPipeline,
    /// [`CELL_SCAN`].
    pub cell_scan: DemPipeline,
    /// [`CELL_SCATTER`].
    pub cell_scatter: DemPipeline,
    /// [`REORDER`].
    pub reorder: DemPipeline,
    /// [`NEIGHBOUR_BUILD`].
    pub neighbour_build: DemPipeline,
    /// [`CONTACT_FORCES`].
    pub contact_forces: DemPipeline,
    /// [`KICK_DRIFT`].
    pub kick_drift: DemPipeline,
    /// [`KICK_DRIFT`] with `KICK_FIRST = true`: the previous step's kick, then kick_drift (the
    /// same bind groups as `kick_drift`).
    pub kick_kick_drift: DemPipeline,
    /// [`KICK`].
    pub kick: DemPipeline,
    /// [`FORCE_KICK_DRIFT`]: force, both kicks and the drift (the steps between checks).
    pub force_kick_drift: DemPipeline,
    /// [`FORCE_KICK_DRIFT`] with `DRIFT = false`: force and the first kick only (the step before
    /// a check; the same bind groups as `force_kick_drift`).
    pub force_kick: DemPipeline,
    /// [`RESCALE`].
    pub rescale: DemPipeline,
    /// [`REDUCE_PARTICLES`].
    pub reduce_particles: DemPipeline,
    /// [`REDUCE_FINAL`].
    pub reduce_final: DemPipeline,
    /// [`REBUILD_TEST`].
    pub rebuild_test: DemPipeline,
    /// [`CPP_GATE`].
    pub cpp_gate: DemPipeline,
    /// [`STRUCTURE_FACTOR`].
    pub structure_factor: DemPipeline,
    /// [`STRUCTURE_FACTOR_SUM`].
    pub structure_factor_sum: DemPipeline,
}

impl DemKernels {
    /// Compile every kernel at `precision`. f64 needs `SHADER_F64` (else
    /// [`GpuError::F64Unsupported`]); a device that binds fewer storage buffers per kernel than
    /// `reorder` needs is [`GpuError::InvalidInput`].
    pub fn new(ctx: &GpuContext, precision: Precision) -> Result<Self, GpuError> {
        if !ctx.supports(precision) {
            return Err(GpuError::F64Unsupported {
                adapter: ctx.adapter.name.clone(),
            });
        }
        let limit = ctx.limits().max_storage_buffers_per_shader_stage;
        for k in DEM_KERNELS {
            let storage = k.bindings.iter().filter(|b| **b != Uniform).count() as u32;
            if storage > limit {
                return Err(GpuError::InvalidInput(format!(
                    "{} binds {storage} storage buffers; the adapter '{}' allows {limit}",
                    k.kernel.file, ctx.adapter.name
                )));
            }
        }
        let build = |kernel: DemKernel| -> Result<DemPipeline, GpuError> {
            let layout = layout(&ctx.device, &kernel);
            let compiled = compile_with(ctx, kernel.kernel, precision, &layout, &[])?;
            Ok(DemPipeline {
                kernel,
                layout,
                compiled,
            })
        };
        let kick_drift = build(KICK_DRIFT)?;
        let force_kick_drift = build(FORCE_KICK_DRIFT)?;
        Ok(Self {
            precision,
            cell_count: build(CELL_COUNT)?,
            cell_scan: build(CELL_SCAN)?,
            cell_scatter: build(CELL_SCATTER)?,
            reorder: build(REORDER)?,
            neighbour_build: build(NEIGHBOUR_BUILD)?,
            contact_forces: build(CONTACT_FORCES)?,
            kick_kick_drift: DemPipeline {
                kernel: KICK_DRIFT,
                // kick_drift's own layout, so that its bind groups serve both pipelines.
                layout: kick_drift.layout.clone(),
                compiled: compile_with(
                    ctx,
                    KICK_DRIFT.kernel,
                    precision,
                    &kick_drift.layout,
                    &[("KICK_FIRST", 1.0)],
                )?,
            },
            kick_drift,
            kick: build(KICK)?,
            force_kick: DemPipeline {
                kernel: FORCE_KICK_DRIFT,
                layout: force_kick_drift.layout.clone(),
                compiled: compile_with(
                    ctx,
                    FORCE_KICK_DRIFT.kernel,
                    precision,
                    &force_kick_drift.layout,
                    &[("DRIFT", 0.0)],
                )?,
            },
            force_kick_drift,
            rescale: build(RESCALE)?,
            reduce_particles: build(REDUCE_PARTICLES)?,
            reduce_final: build(REDUCE_FINAL)?,
            rebuild_test: build(REBUILD_TEST)?,
            cpp_gate: build(CPP_GATE)?,
            structure_factor: build(STRUCTURE_FACTOR)?,
            structure_factor_sum: build(STRUCTURE_FACTOR_SUM)?,
        })
    }

    /// The precision the kernels were built for.
    pub fn precision(&self) -> Precision {
        self.precision
    }
}
