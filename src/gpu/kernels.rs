//! Compute pipelines, built once per device and precision, and how they are dispatched.
//!
//! [`EnergyKernels`] holds the two kernels of the kinetic-energy and momentum reduction
//! (`shaders/reduce_energy.wgsl`, `shaders/reduce_partials.wgsl`) and runs them on an
//! [`EnergyBuffers`]: pass 1 turns N velocities into ⌈N / WG⌉ partial sums, each later pass
//! divides the count by WG, until one (energy, px, py, pz) is left; it is copied to a staging
//! buffer and read back. Sums are trees in workgroup memory (no float atomics), so the result is
//! the same on every run on the same device.

use std::sync::mpsc;

use super::buffers::EnergyBuffers;
use super::params::ReduceParams;
use super::shaders::{self, Kernel};
use super::{GpuContext, GpuError, Precision};

/// Total kinetic energy and momentum of a set of particles, read back from the device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyMomentum {
    /// Σ ½ m v², in units of m and the velocity unit squared.
    pub kinetic_energy: f64,
    /// Σ m v (x, y, z).
    pub momentum: [f64; 3],
}

/// One compiled kernel: its pipeline and its workgroup size (read from the WGSL by naga).
#[derive(Debug)]
pub struct CompiledKernel {
    /// The pipeline, with the layout from [`reduction_layout`].
    pub pipeline: wgpu::ComputePipeline,
    /// `@workgroup_size` of `main` (x; y = z = 1 for these kernels).
    pub workgroup_size: u32,
}

/// The kernels of the energy and momentum reduction at one precision.
#[derive(Debug)]
pub struct EnergyKernels {
    precision: Precision,
    /// The layout both kernels bind (see [`reduction_layout`]).
    pub layout: wgpu::BindGroupLayout,
    /// `reduce_energy.wgsl`: velocities → partial sums.
    pub reduce_energy: CompiledKernel,
    /// `reduce_partials.wgsl`: partial sums → fewer partial sums.
    pub reduce_partials: CompiledKernel,
}

/// The bind group layout of both reduction kernels, declared here only. Keep in sync with the
/// `@binding`s of `reduce_energy.wgsl` and `reduce_partials.wgsl`:
/// 0 = `ReduceParams` (uniform), 1 = input (read-only storage), 2 = output (read-write storage).
pub fn reduction_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("reduction"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<ReduceParams>() as u64
                    ),
                },
                count: None,
            },
            storage(1, true),
            storage(2, false),
        ],
    })
}

/// Compile `kernel` at `precision` with `layout`: naga first (file and line in the message),
/// then wgpu inside a validation error scope.
pub fn compile(
    ctx: &GpuContext,
    kernel: Kernel,
    precision: Precision,
    layout: &wgpu::BindGroupLayout,
) -> Result<CompiledKernel, GpuError> {
    compile_with(ctx, kernel, precision, layout, &[])
}

/// As [`compile`], with values for the kernel's `override` constants.
///
/// Workgroup memory is not zero-initialised: every kernel here writes its `sh_` slots before a
/// barrier and reads them after it, and wgpu's default zeroing costs a loop and one more barrier
/// per workgroup (on lavapipe a barrier switches between every 8-lane slice of the workgroup).
pub fn compile_with(
    ctx: &GpuContext,
    kernel: Kernel,
    precision: Precision,
    layout: &wgpu::BindGroupLayout,
    constants: &[(&str, f64)],
) -> Result<CompiledKernel, GpuError> {
    let source = shaders::compose(kernel.source, precision);
    if shaders::real_type(&source) != Some(precision) {
        return Err(GpuError::ShaderCompile {
            shader: kernel.file.to_string(),
            precision: precision.wgsl_type(),
            message: format!(
                "the composed source does not declare `alias real = {};` exactly once",
                precision.wgsl_type()
            ),
        });
    }
    let module = shaders::parse(kernel.file, &source, precision)?;
    let [wg_x, wg_y, wg_z] = shaders::workgroup_size(kernel.file, &module)?;
    if wg_y != 1 || wg_z != 1 || !wg_x.is_power_of_two() {
        return Err(GpuError::ShaderCompile {
            shader: kernel.file.to_string(),
            precision: precision.wgsl_type(),
            message: format!(
                "workgroup size ({wg_x}, {wg_y}, {wg_z}): the tree reduction needs (2^k, 1, 1)"
            ),
        });
    }
    let label = format!("{} ({})", kernel.file, precision.wgsl_type());
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let desc = wgpu::ShaderModuleDescriptor {
        label: Some(&label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    };
    // wgpu's default checks less one: naga's bounds checks stay, but not the counter it adds to
    // every loop (`force_loop_bounding`) so that an endless loop cannot hang a driver that
    // assumes forward progress. Every loop in shaders/ runs over a bounded integer range (a
    // list, a block, a cell run, a level), and the counter cost 5% of a dem-gpu step on
    // lavapipe (BENCHMARKS.md, dem-gpu).
    let checks = wgpu::ShaderRuntimeChecks {
        force_loop_bounding: false,
        ..wgpu::ShaderRuntimeChecks::checked()
    };
    // SAFETY: the only check left out is the loop bound, and no kernel loops without bound
    // (above); the bounds checks that keep an index inside its buffer are kept.
    let shader = unsafe { ctx.device.create_shader_module_trusted(desc, checks) };
    let pipeline_layout = ctx
        .device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&label),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
    let pipeline = ctx
        .device
        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&label),
            layout: Some(&pipeline_layout),
            module: &shader,
            entry_point: Some(shaders::ENTRY_POINT),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
    if let Some(err) = pollster::block_on(scope.pop()) {
        return Err(GpuError::ShaderCompile {
            shader: kernel.file.to_string(),
            precision: precision.wgsl_type(),
            message: shaders::one_line(&err.to_string()),
        });
    }
    Ok(CompiledKernel {
        pipeline,
        workgroup_size: wg_x,
    })
}

/// The 2D grid `(x, y)` of at least `groups` workgroups with `x ≤ max_per_dimension`; the
/// kernels number a workgroup `x + y·X` and idle the extra ones.
pub fn dispatch_grid(groups: u32, max_per_dimension: u32) -> (u32, u32) {
    debug_assert!(max_per_dimension > 0);
    if groups <= max_per_dimension {
        (groups.max(1), 1)
    } else {
        (max_per_dimension, groups.div_ceil(max_per_dimension))
    }
}

impl EnergyKernels {
    /// Build both kernels at `precision`; f64 needs a device with `SHADER_F64`.
    pub fn new(ctx: &GpuContext, precision: Precision) -> Result<Self, GpuError> {
        if !ctx.supports(precision) {
            return Err(GpuError::F64Unsupported {
                adapter: ctx.adapter.name.clone(),
            });
        }
        let layout = reduction_layout(&ctx.device);
        let reduce_energy = compile(ctx, shaders::REDUCE_ENERGY, precision, &layout)?;
        let reduce_partials = compile(ctx, shaders::REDUCE_PARTIALS, precision, &layout)?;
        Ok(Self {
            precision,
            layout,
            reduce_energy,
            reduce_partials,
        })
    }

    /// The precision the kernels were built for.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Sum ½ m v² and m v over the velocities in `buffers` (uploaded with
    /// [`EnergyBuffers::write_velocities`]), with particle mass `mass`, and read the sums back.
    pub fn reduce(
        &self,
        ctx: &GpuContext,
        buffers: &EnergyBuffers,
        mass: f32,
    ) -> Result<EnergyMomentum, GpuError> {
        if buffers.precision() != self.precision {
            return Err(GpuError::InvalidInput(format!(
                "buffers are {} but the kernels are {}",
                buffers.precision().wgsl_type(),
                self.precision.wgsl_type()
            )));
        }
        for (pass, params) in buffers.pass_params(mass).into_iter().enumerate() {
            ctx.queue
                .write_buffer(&buffers.params[pass], 0, bytemuck::bytes_of(&params));
        }

        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("reduce energy"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("reduce energy"),
                timestamp_writes: None,
            });
            for (level, bind_group) in buffers.bind_groups.iter().enumerate() {
                let kernel = if level == 0 {
                    &self.reduce_energy
                } else {
                    &self.reduce_partials
                };
                let (x, y) = buffers.grids[level];
                pass.set_pipeline(&kernel.pipeline);
                pass.set_bind_group(0, bind_group, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
        }
        let result_bytes = 4 * self.precision.bytes();
        let last = buffers.levels.last().expect("at least one level");
        encoder.copy_buffer_to_buffer(last, 0, &buffers.staging, 0, result_bytes);
        ctx.queue.submit([encoder.finish()]);
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Device {
                during: "the energy reduction".to_string(),
                message: shaders::one_line(&err.to_string()),
            });
        }

        let values = read_back(ctx, &buffers.staging, result_bytes, self.precision)?;
        Ok(EnergyMomentum {
            kinetic_energy: values[0],
            momentum: [values[1], values[2], values[3]],
        })
    }
}

/// Map the first `bytes` of `staging` (MAP_READ), wait for the device, and return its values as
/// f64.
pub fn read_back(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    bytes: u64,
    precision: Precision,
) -> Result<Vec<f64>, GpuError> {
    let fail = |message: String| GpuError::Readback {
        what: "the staging buffer".to_string(),
        message,
    };
    let slice = staging.slice(0..bytes);
    let (sender, receiver) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |result| {
        // The receiver waits below; if it is gone there is no one to tell.
        let _ = sender.send(result);
    });
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| fail(e.to_string()))?;
    receiver
        .recv()
        .map_err(|e| fail(e.to_string()))?
        .map_err(|e| fail(e.to_string()))?;
    let values = {
        let view = slice.get_mapped_range().map_err(|e| fail(e.to_string()))?;
        match precision {
            // pod_collect_to_vec copies, so the view's alignment does not matter.
            Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(&view)
                .into_iter()
                .map(f64::from)
                .collect(),
            Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(&view),
        }
    };
    staging.unmap();
    Ok(values)
}
