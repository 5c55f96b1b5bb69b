//! The opened device: [`GpuContext`] holds the wgpu device and queue and what we know about the
//! adapter behind them.

use super::adapters::{self, AdapterDescription};
use super::GpuError;
use crate::precision::Precision;

/// An opened device and queue, with the description of the adapter and why it was chosen.
///
/// Open it once per process and share it: kernels and buffers (dem-gpu's
/// `crate::dem::gpu::DemKernels` and `DemGpuBuffers`) are built against it.
pub struct GpuContext {
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's description (name, backend, type, driver, limits).
    pub adapter: AdapterDescription,
    /// Why this adapter was chosen (see [`adapters::select_adapter`]).
    pub reason: String,
    has_f64: bool,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter.name)
            .field("backend", &self.adapter.backend)
            .field("has_f64", &self.has_f64)
            .finish_non_exhaustive()
    }
}

/// Environment variable that opens the device without `SHADER_F64` even where the adapter has it
/// (see [`GpuContext::new`]).
pub const NO_F64_ENV: &str = "GRANHCS_GPU_NO_F64";

impl GpuContext {
    /// Open the adapter that [`adapters::select_adapter`] picks for `name` (a case-insensitive
    /// substring of the adapter name; `None`: the best device type).
    ///
    /// The device gets the adapter's own limits (not WebGPU's defaults, whose 128 MiB storage
    /// binding would cap N needlessly) and `SHADER_F64` when the adapter has it, unless
    /// [`NO_F64_ENV`] is set: then the device is opened as an adapter without SHADER_F64 would
    /// be, so that the f32-only path (and its refusal of `--precision f64`) is testable on
    /// lavapipe, which has f64.
    pub fn new(name: Option<&str>) -> Result<Self, GpuError> {
        let instance = adapters::instance();
        let mut found = adapters::enumerate(&instance);
        let descriptions: Vec<AdapterDescription> = found.iter().map(|(_, d)| d.clone()).collect();
        let choice = adapters::select_adapter(&descriptions, name)?;
        let (adapter, description) = found.swap_remove(choice.index);

        let has_f64 = description.shader_f64 && std::env::var_os(NO_F64_ENV).is_none();
        let mut required_features = wgpu::Features::empty();
        if has_f64 {
            required_features |= wgpu::Features::SHADER_F64;
        }
        let descriptor = wgpu::DeviceDescriptor {
            label: Some("granhcs-gpu"),
            required_features,
            required_limits: adapter.limits(),
            ..Default::default()
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&descriptor)).map_err(|source| {
                GpuError::RequestDevice {
                    adapter: description.name.clone(),
                    source,
                }
            })?;
        Ok(Self {
            device,
            queue,
            adapter: description,
            reason: choice.reason,
            has_f64,
        })
    }

    /// Whether the device was opened with `SHADER_F64`, so f64 kernels can be built.
    pub fn has_f64(&self) -> bool {
        self.has_f64
    }

    /// Whether kernels of `precision` can run here.
    pub fn supports(&self, precision: Precision) -> bool {
        match precision {
            Precision::F32 => true,
            Precision::F64 => self.has_f64,
        }
    }

    /// The device's limits (the adapter's, as requested in [`GpuContext::new`]).
    pub fn limits(&self) -> wgpu::Limits {
        self.device.limits()
    }
}
