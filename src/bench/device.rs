//! The device dem-gpu runs on in `bench` (the table and the trade), or why it cannot run there:
//! a missing adapter or precision skips dem-gpu with its reason instead of failing the bench.

use crate::engine::EngineSpec;
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;

/// The device dem-gpu runs on (opened as every command opens it, [`crate::engine::open_device`]),
/// or why it cannot run.
pub struct Device {
    #[cfg(feature = "gpu")]
    ctx: Result<std::sync::Arc<crate::gpu::GpuContext>, String>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.adapter_name())
    }
}

impl Device {
    /// Open the adapter (`name`: a substring of its name) when `wanted`; otherwise none.
    pub fn open(wanted: bool, name: Option<&str>) -> Self {
        #[cfg(feature = "gpu")]
        {
            let ctx = if wanted {
                crate::engine::open_device(name)
                    .map(std::sync::Arc::new)
                    .map_err(|e| e.to_string())
            } else {
                Err("not asked for".into())
            };
            Self { ctx }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = (wanted, name);
            Self {}
        }
    }

    /// The adapter's name, or why there is none.
    pub fn adapter_name(&self) -> String {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Ok(c) => c.adapter.name.clone(),
                Err(e) => format!("none ({e})"),
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            "none (this build has no gpu feature)".into()
        }
    }

    /// Why dem-gpu cannot run `precision` here, or `None` when it can.
    pub fn unavailable(&self, precision: Precision) -> Option<String> {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Err(e) => Some(format!("no adapter: {e}")),
                Ok(c) if precision == Precision::F64 && !c.has_f64() => Some(format!(
                    "f64 needs SHADER_F64, which '{}' lacks",
                    c.adapter.name
                )),
                Ok(_) => None,
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = precision;
            Some("this build has no gpu feature (built with --no-default-features)".into())
        }
    }

    /// Whether the adapter is a software driver on the CPU cores (lavapipe): its work is then
    /// CPU time of this process.
    pub fn is_software(&self) -> bool {
        #[cfg(feature = "gpu")]
        {
            self.ctx
                .as_ref()
                .is_ok_and(|c| c.adapter.device_type == crate::gpu::adapters::DeviceKind::Cpu)
        }
        #[cfg(not(feature = "gpu"))]
        {
            false
        }
    }

    /// dem-gpu with `settings` on this device, as every command asks for it, or why it cannot
    /// run here.
    pub fn spec(&self, settings: DemSettings) -> Result<EngineSpec, String> {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Ok(ctx) => Ok(EngineSpec::DemGpu(settings, ctx.clone())),
                Err(e) => Err(e.clone()),
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = settings;
            Err("this build has no gpu feature".into())
        }
    }
}
