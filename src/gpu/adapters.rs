//! Adapter enumeration and the choice of adapter.
//!
//! [`select_adapter`] is a pure function over [`AdapterDescription`]s, so the rule is tested
//! without a device: with no name, the best device type wins (discrete GPU, then integrated,
//! then virtual, then software/CPU, then other/unknown), ties going to the adapter listed first;
//! with a name, the same rule among the adapters whose name contains it (case-insensitive).

use serde::Serialize;

use super::GpuError;

/// The kind of device behind an adapter, in the order of preference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceKind {
    /// A GPU with its own memory: the fastest for the soft-sphere engine.
    DiscreteGpu,
    /// A GPU sharing memory with the CPU.
    IntegratedGpu,
    /// A virtual or hosted GPU (a VM's passthrough or remoting layer).
    VirtualGpu,
    /// A software driver running on the CPU (Mesa's lavapipe, WARP).
    Cpu,
    /// A type the driver does not report.
    Other,
}

impl DeviceKind {
    /// Rank in the order of preference: 0 is best.
    pub fn rank(self) -> u8 {
        match self {
            DeviceKind::DiscreteGpu => 0,
            DeviceKind::IntegratedGpu => 1,
            DeviceKind::VirtualGpu => 2,
            DeviceKind::Cpu => 3,
            DeviceKind::Other => 4,
        }
    }

    /// Words for tables and reasons.
    pub fn describe(self) -> &'static str {
        match self {
            DeviceKind::DiscreteGpu => "discrete GPU",
            DeviceKind::IntegratedGpu => "integrated GPU",
            DeviceKind::VirtualGpu => "virtual GPU",
            DeviceKind::Cpu => "software/CPU",
            DeviceKind::Other => "other/unknown",
        }
    }
}

impl From<wgpu::DeviceType> for DeviceKind {
    fn from(kind: wgpu::DeviceType) -> Self {
        match kind {
            wgpu::DeviceType::DiscreteGpu => DeviceKind::DiscreteGpu,
            wgpu::DeviceType::IntegratedGpu => DeviceKind::IntegratedGpu,
            wgpu::DeviceType::VirtualGpu => DeviceKind::VirtualGpu,
            wgpu::DeviceType::Cpu => DeviceKind::Cpu,
            wgpu::DeviceType::Other => DeviceKind::Other,
        }
    }
}

/// What the program needs to know about one adapter: plain data, built from wgpu or by hand.
///
/// Serialized (for `adapters --format json`) with the field names below as keys, in this order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdapterDescription {
    /// Position in wgpu's enumeration (0-based); `--adapter` and `chosen` refer to the same list.
    pub index: usize,
    /// The adapter's name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// The wgpu backend: `vulkan`, `metal`, `dx12`.
    pub backend: String,
    /// The kind of device.
    pub device_type: DeviceKind,
    /// The driver's name.
    pub driver: String,
    /// The driver's version text.
    pub driver_info: String,
    /// PCI vendor id (or the backend's equivalent).
    pub vendor_id: u32,
    /// PCI device id (or the backend's equivalent).
    pub device_id: u32,
    /// Whether `Features::SHADER_F64` is supported (the f64 kernels need it).
    pub shader_f64: bool,
    /// `max_storage_buffer_binding_size` in bytes: the largest buffer one kernel binds, which
    /// caps N (3 reals of velocity per particle).
    pub max_storage_buffer_binding_size: u64,
    /// `max_compute_workgroup_size_x`, `_y`, `_z`.
    pub max_compute_workgroup_size: [u32; 3],
    /// `max_compute_invocations_per_workgroup`.
    pub max_compute_invocations_per_workgroup: u32,
}

impl AdapterDescription {
    /// Describe a wgpu adapter found at position `index` of the enumeration.
    pub fn from_wgpu(index: usize, adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let limits = adapter.limits();
        Self {
            index,
            name: info.name,
            backend: info.backend.to_str().to_string(),
            device_type: info.device_type.into(),
            driver: info.driver,
            driver_info: info.driver_info,
            vendor_id: info.vendor,
            device_id: info.device,
            shader_f64: adapter.features().contains(wgpu::Features::SHADER_F64),
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_compute_workgroup_size: [
                limits.max_compute_workgroup_size_x,
                limits.max_compute_workgroup_size_y,
                limits.max_compute_workgroup_size_z,
            ],
            max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
        }
    }

    /// Driver and driver version in one text, e.g. `llvmpipe (Mesa 22.3.6 (LLVM 15.0.6))`.
    pub fn driver_text(&self) -> String {
        match (self.driver.is_empty(), self.driver_info.is_empty()) {
            (true, true) => "unknown".to_string(),
            (false, true) => self.driver.clone(),
            (true, false) => self.driver_info.clone(),
            (false, false) => format!("{} ({})", self.driver, self.driver_info),
        }
    }
}

/// The adapter the program would use, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterChoice {
    /// Index into the list given to [`select_adapter`].
    pub index: usize,
    /// One sentence saying why this one.
    pub reason: String,
}

/// Why no adapter could be chosen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SelectError {
    /// The list is empty.
    #[error("no adapter to choose from")]
    NoAdapter,
    /// No adapter name contains the name asked for.
    #[error("'{name}' matches no adapter name; available: {}", available.join("; "))]
    NoMatch {
        /// The substring asked for.
        name: String,
        /// Every adapter's name.
        available: Vec<String>,
    },
}

impl From<SelectError> for GpuError {
    fn from(err: SelectError) -> Self {
        match err {
            SelectError::NoAdapter => GpuError::NoAdapter,
            SelectError::NoMatch { name, available } => {
                GpuError::NoMatchingAdapter { name, available }
            }
        }
    }
}

const ORDER: &str = "discrete GPU > integrated GPU > virtual GPU > software/CPU > other";

/// Choose an adapter: the best [`DeviceKind`] (see [`DeviceKind::rank`]), the first listed among
/// equals; with `name`, only among adapters whose name contains it, ignoring case.
pub fn select_adapter(
    adapters: &[AdapterDescription],
    name: Option<&str>,
) -> Result<AdapterChoice, SelectError> {
    if adapters.is_empty() {
        return Err(SelectError::NoAdapter);
    }
    let wanted = name.map(str::to_lowercase);
    let candidates: Vec<usize> = (0..adapters.len())
        .filter(|&i| match &wanted {
            Some(w) => adapters[i].name.to_lowercase().contains(w.as_str()),
            None => true,
        })
        .collect();
    // `min_by_key` keeps the first of equal minima: ties go to the adapter listed first.
    let Some(&best) = candidates
        .iter()
        .min_by_key(|&&i| adapters[i].device_type.rank())
    else {
        return Err(SelectError::NoMatch {
            name: name.unwrap_or_default().to_string(),
            available: adapters.iter().map(|a| a.name.clone()).collect(),
        });
    };
    let kind = adapters[best].device_type.describe();
    let reason = match (name, candidates.len()) {
        (Some(n), 1) => format!("the only adapter whose name contains '{n}' (--adapter)"),
        (Some(n), k) => format!(
            "{k} adapters have '{n}' in their name (--adapter); this one has the best device \
             type among them: {kind} (order: {ORDER})"
        ),
        (None, 1) => format!("the only adapter found; its device type is {kind}"),
        (None, _) => format!("the best device type found: {kind} (order: {ORDER})"),
    };
    Ok(AdapterChoice {
        index: best,
        reason,
    })
}

/// A wgpu instance on the native backends (Vulkan, Metal, DX12), honouring `WGPU_BACKEND` and
/// the other `WGPU_*` variables that wgpu reads.
///
/// Without wgpu's indirect-call validation (`InstanceFlags::VALIDATION_INDIRECT_CALL`, on by
/// default in release builds): it records an extra one-workgroup dispatch, two pipeline and bind
/// group switches and two barriers before every indirect dispatch, to clamp arguments that a
/// shader wrote. dem-gpu's only indirect arguments are written by `rebuild_test.wgsl`, which
/// copies either the host's workgroup counts (computed within the device limits by
/// `dispatch_grid`) or zeros, so there is nothing to clamp; and the validation doubled the
/// dispatches of a step (8 of its 13 are the indirect rebuild; measured on lavapipe in
/// BENCHMARKS.md, dem-gpu). `WGPU_VALIDATION_INDIRECT_CALL=1`
/// turns it back on (the environment is read after this default).
pub fn instance() -> wgpu::Instance {
    let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle();
    descriptor
        .flags
        .remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
    wgpu::Instance::new(descriptor.with_env())
}

/// Every adapter wgpu finds, with its description, in wgpu's order.
pub fn enumerate(instance: &wgpu::Instance) -> Vec<(wgpu::Adapter, AdapterDescription)> {
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    adapters
        .into_iter()
        .enumerate()
        .map(|(i, adapter)| {
            let description = AdapterDescription::from_wgpu(i, &adapter);
            (adapter, description)
        })
        .collect()
}

/// The descriptions of every adapter, and the one [`select_adapter`] picks for `name`.
pub fn describe_all(
    name: Option<&str>,
) -> (Vec<AdapterDescription>, Result<AdapterChoice, SelectError>) {
    let found = enumerate(&instance());
    let descriptions: Vec<AdapterDescription> = found.into_iter().map(|(_, d)| d).collect();
    let choice = select_adapter(&descriptions, name);
    (descriptions, choice)
}
