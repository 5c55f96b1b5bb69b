//! Compute pipelines: how one kernel is compiled ([`compile_with`]: naga's checks first, then
//! wgpu inside an error scope) and how a dispatch too large for one grid dimension is laid out
//! ([`dispatch_grid`]). The engines' kernels and their layouts are in their own registries
//! (`crate::dem::gpu::kernels`).

use super::shaders::{self, Kernel};
use super::{GpuContext, GpuError};
use crate::precision::Precision;

/// One compiled kernel: its pipeline and its workgroup size (read from the WGSL by naga).
#[derive(Debug)]
pub struct CompiledKernel {
    /// The pipeline, with the layout it was compiled against.
    pub pipeline: wgpu::ComputePipeline,
    /// `@workgroup_size` of `main` (x; y = z = 1 for these kernels).
    pub workgroup_size: u32,
}

/// Compile `kernel` at `precision` with `layout` and values for its `override` constants, its
/// `#bindings` line replaced by `bindings` (the declarations its engine's registry generates;
/// see [`shaders::compose`]): naga first (file and line in the message), then wgpu inside a
/// validation error scope.
///
/// Workgroup memory is not zero-initialised: every kernel here writes its `sh_` slots before a
/// barrier and reads them after it, and wgpu's default zeroing costs a loop and one more barrier
/// per workgroup (on lavapipe a barrier switches between every 8-lane slice of the workgroup).
pub fn compile_with(
    ctx: &GpuContext,
    kernel: Kernel,
    bindings: &str,
    precision: Precision,
    layout: &wgpu::BindGroupLayout,
    constants: &[(&str, f64)],
) -> Result<CompiledKernel, GpuError> {
    compile_source(
        ctx,
        kernel.file,
        kernel.source,
        bindings,
        precision,
        layout,
        constants,
    )
}

/// As [`compile_with`], for a kernel's text that is not one of the files as they are (a variant
/// whose constants an engine rewrote, e.g. dem-gpu's `wide_reduce`); `file` names it in errors.
pub fn compile_source(
    ctx: &GpuContext,
    file: &str,
    kernel_source: &str,
    bindings: &str,
    precision: Precision,
    layout: &wgpu::BindGroupLayout,
    constants: &[(&str, f64)],
) -> Result<CompiledKernel, GpuError> {
    let source = shaders::compose(kernel_source, bindings, precision);
    if shaders::real_type(&source) != Some(precision) {
        return Err(GpuError::ShaderCompile {
            shader: file.to_string(),
            precision: precision.wgsl_type(),
            message: format!(
                "the composed source does not declare `alias real = {};` exactly once",
                precision.wgsl_type()
            ),
        });
    }
    let module = shaders::parse(file, &source, precision)?;
    let [wg_x, wg_y, wg_z] = shaders::workgroup_size(file, &module)?;
    if wg_y != 1 || wg_z != 1 || !wg_x.is_power_of_two() {
        return Err(GpuError::ShaderCompile {
            shader: file.to_string(),
            precision: precision.wgsl_type(),
            message: format!(
                "workgroup size ({wg_x}, {wg_y}, {wg_z}): the tree reduction needs (2^k, 1, 1)"
            ),
        });
    }
    let label = format!("{} ({})", file, precision.wgsl_type());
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
            shader: file.to_string(),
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
