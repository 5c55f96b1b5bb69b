//! GPU access through wgpu: which adapter to use, the device, and the compute kernels in
//! `shaders/`.
//!
//! The three kinds of object are kept apart (STYLE principle 5):
//! - [`GpuContext`] (in [`context`]): device, queue, and what we know about the adapter, opened once;
//! - kernels (in [`kernels`]): how a compute pipeline is compiled, once per device and precision;
//! - buffers: the data of one computation, built per problem size by the engine that owns them
//!   (dem-gpu's in `crate::dem::gpu::buffers`).
//!
//! [`adapters`] holds adapter enumeration and the choice of adapter, the latter as a pure function
//! over adapter descriptions so it is tested without a device. [`shaders`] holds how a kernel's
//! source is put together (common declarations + kernel, f32 or f64) and checked; the kernels
//! are listed once, in the registry of the engine that runs them (`crate::dem::gpu::kernels`).

pub mod adapters;
pub mod context;
pub mod kernels;
pub mod shaders;

pub use adapters::{select_adapter, AdapterChoice, AdapterDescription, DeviceKind, SelectError};
pub use context::GpuContext;

use crate::error::InputError;
use crate::precision::Precision;

/// A host scalar type that matches a device [`Precision`] (f32 or f64).
pub trait GpuReal: bytemuck::Pod {
    /// The precision whose buffers hold this type.
    const PRECISION: Precision;
    /// Convert to f64 (exact for both types).
    fn to_f64(self) -> f64;
}

impl GpuReal for f32 {
    const PRECISION: Precision = Precision::F32;
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl GpuReal for f64 {
    const PRECISION: Precision = Precision::F64;
    fn to_f64(self) -> f64 {
        self
    }
}

/// What can go wrong while finding, opening or using a GPU (exit code 1, except
/// [`GpuError::NoMatchingAdapter`], which is bad input: see [`GpuError::into_cli_error`]).
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// wgpu found no adapter at all.
    #[error(
        "no GPU adapter found (wgpu saw none through Vulkan, Metal or DX12); for a software \
         adapter that runs on the CPU, install Mesa's lavapipe: \
         apt-get install mesa-vulkan-drivers libvulkan1"
    )]
    NoAdapter,
    /// `--adapter NAME` matched none of the adapters.
    #[error("'{name}' matches no adapter name; available: {}", available.join("; "))]
    NoMatchingAdapter {
        /// The substring that was asked for.
        name: String,
        /// The names of all adapters found.
        available: Vec<String>,
    },
    /// The adapter refused to open a device with the features and limits asked for.
    #[error("the adapter '{adapter}' could not open a device: {source}")]
    RequestDevice {
        /// The adapter's name.
        adapter: String,
        /// wgpu's reason.
        #[source]
        source: wgpu::RequestDeviceError,
    },
    /// A WGSL kernel did not compile (parse, validation, or pipeline creation).
    #[error("shader {shader} ({precision}) failed to compile: {message}")]
    ShaderCompile {
        /// The file in `shaders/`.
        shader: String,
        /// `f32` or `f64`.
        precision: &'static str,
        /// The compiler's message, with the source line it points at.
        message: String,
    },
    /// f64 kernels were asked for on a device without `SHADER_F64`.
    #[error(
        "the adapter '{adapter}' has no 64-bit float support (SHADER_F64): use --precision f32"
    )]
    F64Unsupported {
        /// The adapter's name.
        adapter: String,
    },
    /// A computation was asked for with inconsistent or empty input.
    #[error("invalid GPU input: {0}")]
    InvalidInput(String),
    /// A buffer would exceed what the device can bind.
    #[error(
        "{what} needs {bytes} bytes, more than this device binds in one storage buffer \
         ({limit} bytes); use fewer particles"
    )]
    TooLarge {
        /// The buffer.
        what: String,
        /// Its size in bytes.
        bytes: u64,
        /// The device's `max_storage_buffer_binding_size`.
        limit: u64,
    },
    /// The device reported an error while running work (validation, out of memory, lost device).
    #[error("the device reported an error during {during}: {message}")]
    Device {
        /// What was being done.
        during: String,
        /// wgpu's message.
        message: String,
    },
    /// Reading results back from the device failed.
    #[error("reading back {what} from the device failed: {message}")]
    Readback {
        /// The buffer being read.
        what: String,
        /// Why.
        message: String,
    },
}

impl GpuError {
    /// Turn this error into the binary's error: [`GpuError::NoMatchingAdapter`] becomes an
    /// [`InputError`] naming `--adapter` (exit code 2), everything else stays a failure (exit 1).
    pub fn into_cli_error(self) -> anyhow::Error {
        match self {
            GpuError::NoMatchingAdapter { .. } => {
                let message = self.to_string();
                InputError::new("--adapter", message).into()
            }
            other => other.into(),
        }
    }
}

/// Point the Vulkan loader's `XDG_RUNTIME_DIR` at the temporary folder when it is unset, so the
/// loader does not print `error: XDG_RUNTIME_DIR is invalid or not set` (harmless, but it breaks
/// the one-line error promise of the binary). Call it before the first wgpu instance, while the
/// process has one thread.
pub fn quiet_vulkan_loader() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
}

/// A new buffer of `size` bytes for `usage`, unmapped: the one description every engine's
/// buffers are created by (`label` names it in validation errors and GPU captures).
pub fn new_buffer(
    device: &wgpu::Device,
    label: &str,
    size: u64,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage,
        mapped_at_creation: false,
    })
}
