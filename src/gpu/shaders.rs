//! The WGSL sources in `shaders/`, and how one kernel's source is put together and checked.
//!
//! WGSL has no `#include`: a kernel's source is `common.wgsl` followed by the kernel file. The f64
//! variant replaces the one line `alias real = f32;` of `common.wgsl` with `alias real = f64;`
//! (textual substitution; every kernel writes its float type as `real`). [`parse`] runs naga's
//! parser and validator on the result, so a broken kernel is reported with its file and line
//! before wgpu sees it, and it gives the kernel's workgroup size, so the host never repeats a
//! `WG_SIZE`.

use wgpu::naga;

use super::{GpuError, Precision};

/// `shaders/common.wgsl`: declarations shared by every kernel (no entry point).
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// The line of [`COMMON`] that the f64 variant replaces.
pub const REAL_F32_LINE: &str = "alias real = f32;";

/// One kernel file of `shaders/`, entry point `main`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kernel {
    /// File name in `shaders/`, e.g. `reduce_energy.wgsl`.
    pub file: &'static str,
    /// The file's text.
    pub source: &'static str,
}

/// `shaders/reduce_energy.wgsl`: velocities → per-workgroup (energy, momentum) sums.
pub const REDUCE_ENERGY: Kernel = Kernel {
    file: "reduce_energy.wgsl",
    source: include_str!("../../shaders/reduce_energy.wgsl"),
};

/// `shaders/reduce_partials.wgsl`: vec4 partial sums → fewer partial sums.
pub const REDUCE_PARTIALS: Kernel = Kernel {
    file: "reduce_partials.wgsl",
    source: include_str!("../../shaders/reduce_partials.wgsl"),
};

/// `shaders/cell_count.wgsl`: positions → each particle's cell and slot, cell counts (dem-gpu).
pub const CELL_COUNT: Kernel = Kernel {
    file: "cell_count.wgsl",
    source: include_str!("../../shaders/cell_count.wgsl"),
};

/// `shaders/cell_scan.wgsl`: one level of the multi-level exclusive scan of the cell counts (dem-gpu).
pub const CELL_SCAN: Kernel = Kernel {
    file: "cell_scan.wgsl",
    source: include_str!("../../shaders/cell_scan.wgsl"),
};

/// `shaders/cell_scatter.wgsl`: cells and slots → the sorted index (dem-gpu).
pub const CELL_SCATTER: Kernel = Kernel {
    file: "cell_scatter.wgsl",
    source: include_str!("../../shaders/cell_scatter.wgsl"),
};

/// `shaders/reorder.wgsl`: the spatial sort's gather of every per-particle buffer (dem-gpu).
pub const REORDER: Kernel = Kernel {
    file: "reorder.wgsl",
    source: include_str!("../../shaders/reorder.wgsl"),
};

/// `shaders/neighbour_build.wgsl`: Verlet lists with the overflow count (dem-gpu).
pub const NEIGHBOUR_BUILD: Kernel = Kernel {
    file: "neighbour_build.wgsl",
    source: include_str!("../../shaders/neighbour_build.wgsl"),
};

/// `shaders/contact_forces.wgsl`: spring-dashpot forces, contacts, new collisions (dem-gpu).
pub const CONTACT_FORCES: Kernel = Kernel {
    file: "contact_forces.wgsl",
    source: include_str!("../../shaders/contact_forces.wgsl"),
};

/// `shaders/kick_drift.wgsl`: first half of a velocity-Verlet step (dem-gpu).
pub const KICK_DRIFT: Kernel = Kernel {
    file: "kick_drift.wgsl",
    source: include_str!("../../shaders/kick_drift.wgsl"),
};

/// `shaders/kick.wgsl`: second half of a velocity-Verlet step (dem-gpu).
pub const KICK: Kernel = Kernel {
    file: "kick.wgsl",
    source: include_str!("../../shaders/kick.wgsl"),
};

/// `shaders/force_kick_drift.wgsl`: contact_forces, kick and the next kick_drift in one pass (dem-gpu).
pub const FORCE_KICK_DRIFT: Kernel = Kernel {
    file: "force_kick_drift.wgsl",
    source: include_str!("../../shaders/force_kick_drift.wgsl"),
};

/// `shaders/rescale.wgsl`: velocities rescaled to T0 by a factor computed on the device (dem-gpu).
pub const RESCALE: Kernel = Kernel {
    file: "rescale.wgsl",
    source: include_str!("../../shaders/rescale.wgsl"),
};

/// `shaders/reduce_particles.wgsl`: particles → per-workgroup energy, momentum, counts, overlap, NaN count (dem-gpu).
pub const REDUCE_PARTICLES: Kernel = Kernel {
    file: "reduce_particles.wgsl",
    source: include_str!("../../shaders/reduce_particles.wgsl"),
};

/// `shaders/reduce_final.wgsl`: those partials → fewer, the last into the history ring (dem-gpu).
pub const REDUCE_FINAL: Kernel = Kernel {
    file: "reduce_final.wgsl",
    source: include_str!("../../shaders/reduce_final.wgsl"),
};

/// `shaders/rebuild_test.wgsl`: kick_drift's rebuild flag → indirect dispatch arguments (dem-gpu).
pub const REBUILD_TEST: Kernel = Kernel {
    file: "rebuild_test.wgsl",
    source: include_str!("../../shaders/rebuild_test.wgsl"),
};

/// `shaders/cpp_gate.wgsl`: advance_to_cpp's stop on the device, after each check (dem-gpu).
pub const CPP_GATE: Kernel = Kernel {
    file: "cpp_gate.wgsl",
    source: include_str!("../../shaders/cpp_gate.wgsl"),
};

/// `shaders/structure_factor.wgsl`: per-workgroup partial sums of exp(i k·x) and u exp(i k·x) (dem-gpu).
pub const STRUCTURE_FACTOR: Kernel = Kernel {
    file: "structure_factor.wgsl",
    source: include_str!("../../shaders/structure_factor.wgsl"),
};

/// `shaders/structure_factor_sum.wgsl`: those partials summed over workgroups (dem-gpu).
pub const STRUCTURE_FACTOR_SUM: Kernel = Kernel {
    file: "structure_factor_sum.wgsl",
    source: include_str!("../../shaders/structure_factor_sum.wgsl"),
};

/// Every kernel compiled into the program.
pub const KERNELS: &[Kernel] = &[
    REDUCE_ENERGY,
    REDUCE_PARTIALS,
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

/// The entry point every kernel file defines.
pub const ENTRY_POINT: &str = "main";

/// The line of [`COMMON`] that the f64 variant puts in place of [`REAL_F32_LINE`].
pub const REAL_F64_LINE: &str = "alias real = f64;";

/// The complete source of `kernel_source` (a kernel file's text) at `precision`: common
/// declarations first, then the kernel. For f64, every line of `common.wgsl` that is exactly
/// [`REAL_F32_LINE`] (there is one; a test checks) becomes [`REAL_F64_LINE`]; whole lines only,
/// so a mention of the alias in a comment is left alone.
pub fn compose(kernel_source: &str, precision: Precision) -> String {
    let mut out = String::with_capacity(COMMON.len() + kernel_source.len() + 1);
    for line in COMMON.lines() {
        let line = match precision {
            Precision::F64 if line.trim() == REAL_F32_LINE => REAL_F64_LINE,
            _ => line,
        };
        out.push_str(line);
        out.push('\n');
    }
    out.push_str(kernel_source);
    out
}

/// The precision a composed source declares: `Some` when exactly one line is
/// [`REAL_F32_LINE`] or [`REAL_F64_LINE`] and no line is the other.
pub fn real_type(source: &str) -> Option<Precision> {
    let count = |wanted: &str| source.lines().filter(|l| l.trim() == wanted).count();
    match (count(REAL_F32_LINE), count(REAL_F64_LINE)) {
        (1, 0) => Some(Precision::F32),
        (0, 1) => Some(Precision::F64),
        _ => None,
    }
}

/// naga's validator capabilities for `precision`: nothing beyond core WGSL, plus FLOAT64 for f64.
pub fn capabilities(precision: Precision) -> naga::valid::Capabilities {
    match precision {
        Precision::F32 => naga::valid::Capabilities::empty(),
        Precision::F64 => naga::valid::Capabilities::FLOAT64,
    }
}

/// Parse and validate a composed source (from [`compose`]) with naga. Errors are one line,
/// `FILE:LINE:COLUMN: message: cause: …`, with the position mapped back to `common.wgsl` or to
/// the kernel file `file`.
pub fn parse(file: &str, source: &str, precision: Precision) -> Result<naga::Module, GpuError> {
    let fail = |location: Option<naga::SourceLocation>, message: String| {
        let place = match location {
            Some(loc) => {
                let common_lines = COMMON.lines().count() as u32;
                if loc.line_number <= common_lines {
                    format!("common.wgsl:{}:{}", loc.line_number, loc.line_position)
                } else {
                    let line = loc.line_number - common_lines;
                    format!("{file}:{line}:{}", loc.line_position)
                }
            }
            None => file.to_string(),
        };
        GpuError::ShaderCompile {
            shader: file.to_string(),
            precision: precision.wgsl_type(),
            message: format!("{place}: {message}"),
        }
    };
    let module = naga::front::wgsl::parse_str(source)
        .map_err(|e| fail(e.location(source), e.message().to_string()))?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), capabilities(precision))
        .validate(&module)
        .map_err(|e| fail(e.location(source), error_chain(e.as_inner())))?;
    Ok(module)
}

/// An error and its sources on one line, joined by `: `.
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

/// A multi-line message (wgpu's errors span several lines) as one line: trimmed lines joined
/// by `; `, without wgpu's `Caused by:` headings.
pub fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "Caused by:")
        .collect::<Vec<_>>()
        .join("; ")
}

/// The workgroup size of entry point `main` in a parsed kernel.
pub fn workgroup_size(file: &str, module: &naga::Module) -> Result<[u32; 3], GpuError> {
    module
        .entry_points
        .iter()
        .find(|ep| ep.name == ENTRY_POINT)
        .map(|ep| ep.workgroup_size)
        .ok_or_else(|| GpuError::ShaderCompile {
            shader: file.to_string(),
            precision: "any",
            message: format!("no entry point `{ENTRY_POINT}`"),
        })
}
