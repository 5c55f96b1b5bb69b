//! The WGSL sources in `shaders/`, and how one kernel's source is put together and checked.
//!
//! WGSL has no `#include`: a kernel's source is `common.wgsl` followed by the kernel file. The f64
//! variant replaces the one line `alias real = f32;` of `common.wgsl` with `alias real = f64;`
//! (textual substitution; every kernel writes its float type as `real`). [`parse`] runs naga's
//! parser and validator on the result, so a broken kernel is reported with its file and line
//! before wgpu sees it, and it gives the kernel's workgroup size, so the host never repeats a
//! `WG_SIZE`.

use wgpu::naga;

use super::GpuError;
use crate::precision::Precision;

/// `shaders/common.wgsl`: declarations shared by every kernel (no entry point).
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// The line of [`COMMON`] that the f64 variant replaces.
pub const REAL_F32_LINE: &str = "alias real = f32;";

/// One kernel file of `shaders/`, entry point `main` (the kernels themselves are listed once, in
/// the registry of their engine: `crate::dem::gpu::kernels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kernel {
    /// File name in `shaders/`, e.g. `kick.wgsl`.
    pub file: &'static str,
    /// The file's text.
    pub source: &'static str,
}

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

/// The value of the module-scope `const NAME: u32 = …u;` of a parsed kernel, if it declares one
/// as a literal (a host that sizes buffers by a kernel's constant reads it here instead of
/// repeating it).
pub fn u32_constant(module: &naga::Module, name: &str) -> Option<u32> {
    module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .and_then(|(_, c)| match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => Some(v),
            _ => None,
        })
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
