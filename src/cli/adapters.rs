//! `granhcs-gpu adapters`: list every wgpu adapter and say which one the program would use, and
//! why.
//!
//! `--format table` (default) prints one row per adapter, the chosen one marked `*`, then a
//! line `speed: …` (the dem-gpu speed `run --backend auto` assumes on the chosen adapter:
//! measured for lavapipe, an estimate for hardware GPUs), then a line `chosen: #INDEX NAME:
//! REASON`. `--format json` prints one object:
//!
//! ```json
//! {"adapters": [{"index": 0, "name": "...", "backend": "vulkan", "device_type": "cpu",
//!   "driver": "...", "driver_info": "...", "vendor_id": 65541, "device_id": 0,
//!   "shader_f64": true, "max_storage_buffer_binding_size": 134217728,
//!   "max_compute_workgroup_size": [1024, 1024, 1024],
//!   "max_compute_invocations_per_workgroup": 1024}],
//!  "chosen": 0, "reason": "..."}
//! ```
//!
//! Keys, in this order: `adapters` (array, wgpu's order), each with `index` (0-based),
//! `name`, `backend` (`vulkan`, `metal`, `dx12`), `device_type` (`discrete_gpu`,
//! `integrated_gpu`, `virtual_gpu`, `cpu`, `other`), `driver`, `driver_info`, `vendor_id`,
//! `device_id`, `shader_f64` (bool), `max_storage_buffer_binding_size` (bytes),
//! `max_compute_workgroup_size` ([x, y, z]), `max_compute_invocations_per_workgroup`; then
//! `chosen` (the index of the adapter the program would use) and `reason` (one sentence).
//!
//! Exit codes: 0 when an adapter was found; 2 when `--adapter NAME` matches no adapter (the
//! message lists the names); 1 when there is no adapter at all: nothing is printed on stdout and
//! one line `error: no GPU adapter found …` on stderr says how to get the software one (Mesa's
//! lavapipe). Exit 1, not 0, so that scripts and CI can test for an adapter with the exit code.
//! A build without the `gpu` feature prints one line saying it has no GPU support and exits 1.

/// Output formats of `adapters`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AdaptersFormat {
    /// Aligned columns for people.
    Table,
    /// One JSON object: {"adapters": [...], "chosen": INDEX, "reason": "..."}.
    Json,
}

/// Options of `adapters`.
#[derive(Debug, clap::Args)]
pub struct AdaptersArgs {
    /// Output format.
    #[arg(long, value_enum, default_value_t = AdaptersFormat::Table)]
    pub format: AdaptersFormat,
    /// Pick the adapter whose name contains NAME (case-insensitive; among several, the best
    /// device type). Default: the best device type (discrete GPU, integrated, virtual, CPU).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

/// Run `adapters`.
#[cfg(feature = "gpu")]
pub fn run(args: AdaptersArgs) -> anyhow::Result<()> {
    use crate::gpu::{self, GpuError};

    gpu::quiet_vulkan_loader();
    let (adapters, choice) = gpu::adapters::describe_all(args.adapter.as_deref());
    let choice = choice.map_err(|e| GpuError::from(e).into_cli_error())?;
    let text = match args.format {
        AdaptersFormat::Table => table(&adapters, &choice),
        AdaptersFormat::Json => json(&adapters, &choice)?,
    };
    super::write_stdout(&format!("{text}\n"))
}

/// Run `adapters` in a build without GPU support: a failure (exit 1).
#[cfg(not(feature = "gpu"))]
pub fn run(_args: AdaptersArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this build of granhcs-gpu has no GPU support (built without the `gpu` feature); \
         rebuild with default features to list adapters"
    )
}

/// The JSON object described in the module documentation.
#[cfg(feature = "gpu")]
fn json(
    adapters: &[crate::gpu::AdapterDescription],
    choice: &crate::gpu::AdapterChoice,
) -> anyhow::Result<String> {
    #[derive(serde::Serialize)]
    struct Listing<'a> {
        adapters: &'a [crate::gpu::AdapterDescription],
        chosen: usize,
        reason: &'a str,
    }
    Ok(serde_json::to_string_pretty(&Listing {
        adapters,
        chosen: choice.index,
        reason: &choice.reason,
    })?)
}

/// Aligned columns, one row per adapter, the chosen one marked `*`, then the reason.
#[cfg(feature = "gpu")]
fn table(
    adapters: &[crate::gpu::AdapterDescription],
    choice: &crate::gpu::AdapterChoice,
) -> String {
    let header = [
        "",
        "#",
        "name",
        "backend",
        "type",
        "driver",
        "f64",
        "max storage binding",
        "max workgroup (x, y, z; invocations)",
    ];
    let rows: Vec<[String; 9]> = adapters
        .iter()
        .map(|a| {
            let [x, y, z] = a.max_compute_workgroup_size;
            [
                if a.index == choice.index { "*" } else { "" }.to_string(),
                a.index.to_string(),
                a.name.clone(),
                a.backend.clone(),
                a.device_type.describe().to_string(),
                a.driver_text(),
                if a.shader_f64 { "yes" } else { "no" }.to_string(),
                bytes_text(a.max_storage_buffer_binding_size),
                format!("{x}, {y}, {z}; {}", a.max_compute_invocations_per_workgroup),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &[String]| -> String {
        let padded: Vec<String> = cells
            .iter()
            .zip(widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        padded.join("  ").trim_end().to_string()
    };
    let mut out = Vec::new();
    out.push(line(&header.map(str::to_string)));
    for row in &rows {
        out.push(line(row));
    }
    let chosen = &adapters[choice.index];
    let software = chosen.device_type == crate::gpu::DeviceKind::Cpu;
    out.push(format!(
        "speed: {}",
        crate::engine::cost::dem_gpu_speed_note(software)
    ));
    out.push(format!(
        "chosen: #{} {}: {}",
        chosen.index, chosen.name, choice.reason
    ));
    out.join("\n")
}

/// Bytes with a binary-prefixed size, e.g. `2147483648 (2 GiB)`.
#[cfg(feature = "gpu")]
fn bytes_text(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    let short = if value.fract() == 0.0 {
        format!("{value:.0} {}", UNITS[unit])
    } else {
        format!("{value:.1} {}", UNITS[unit])
    };
    format!("{bytes} ({short})")
}
