//! The WGSL sources in `shaders/`, and how one kernel's source is put together and checked.
//!
//! WGSL has no `#include`: a kernel's source is `common.wgsl` followed by the kernel file, in
//! which a line `#include "NAME"` stands for the file `shaders/include/NAME` ([`INCLUDES`]: the
//! pieces that a few kernels share but that read those kernels' own bindings, so they cannot live
//! in `common.wgsl`), and the line `#bindings` stands for the kernel's `@group(0)` declarations,
//! which its engine's registry generates (`crate::dem::gpu::kernels`: the one list of each
//! kernel's bindings, their kinds and types, so that no kernel file restates it). The f64 variant replaces the one line `alias real = f32;` of `common.wgsl`
//! with `alias real = f64;` (textual substitution; every kernel writes its float type as `real`).
//! [`parse`] runs naga's parser and validator on the result, so a broken kernel is reported with
//! its file and line (mapped back through the `// @source` lines that [`compose`] writes) before
//! wgpu sees it, and it gives the kernel's workgroup size, so the host never repeats a `WG_SIZE`.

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

/// The pieces of `shaders/include/` a kernel may name in a line `#include "NAME"`, by name: the
/// neighbour-list layout (`list_layout.wgsl`: both force kernels and the list build), the sum
/// over one particle's list (`contact_list.wgsl`: both force kernels, so that the fused and
/// unfused paths run the same loop) and the workgroup tree of the reductions
/// (`workgroup_tree.wgsl`). A name missing here is left as written, which naga then rejects at
/// that line of the kernel.
pub const INCLUDES: &[(&str, &str)] = &[
    (
        "list_layout.wgsl",
        include_str!("../../shaders/include/list_layout.wgsl"),
    ),
    (
        "contact_list.wgsl",
        include_str!("../../shaders/include/contact_list.wgsl"),
    ),
    (
        "workgroup_tree.wgsl",
        include_str!("../../shaders/include/workgroup_tree.wgsl"),
    ),
];

/// The start of the marker line [`compose`] writes before each piece: `// @source NAME LINE`
/// says that the next line is line LINE of NAME (the kernel itself is [`KERNEL_MARK`]).
const SOURCE_MARK: &str = "// @source ";

/// The name a marker gives the kernel file, which [`parse`] replaces by the file's name.
const KERNEL_MARK: &str = "<kernel>";

/// The line of a kernel file that stands for its binding declarations (see [`compose`]).
pub const BINDINGS_LINE: &str = "#bindings";

/// The name a marker gives the declarations put for [`BINDINGS_LINE`], which [`parse`] reports
/// as `FILE #bindings` (the kernel's file, the registry's lines).
const BINDINGS_MARK: &str = "<bindings>";

/// The included piece a kernel line names, if it is an `#include "NAME"` line of [`INCLUDES`].
fn included(line: &str) -> Option<(&'static str, &'static str)> {
    let name = line.trim().strip_prefix("#include \"")?.strip_suffix('"')?;
    INCLUDES.iter().copied().find(|(file, _)| *file == name)
}

/// The complete source of `kernel_source` (a kernel file's text) at `precision`: common
/// declarations first, then the kernel with its `#include` lines replaced by the pieces they
/// name and its [`BINDINGS_LINE`] by `bindings` (the declarations of its registry: one line per
/// binding), each piece behind a `// @source` marker line. For f64, every line of `common.wgsl` that
/// is exactly [`REAL_F32_LINE`] (there is one; a test checks) becomes [`REAL_F64_LINE`]; whole
/// lines only, so a mention of the alias in a comment is left alone.
pub fn compose(kernel_source: &str, bindings: &str, precision: Precision) -> String {
    let mut out = String::with_capacity(COMMON.len() + kernel_source.len() + bindings.len() + 1);
    let mut push = |name: &str, first_line: usize, text: &str| {
        out.push_str(&format!("{SOURCE_MARK}{name} {first_line}\n"));
        for line in text.lines() {
            let line = match precision {
                Precision::F64 if line.trim() == REAL_F32_LINE => REAL_F64_LINE,
                _ => line,
            };
            out.push_str(line);
            out.push('\n');
        }
    };
    push("common.wgsl", 1, COMMON);
    let lines: Vec<&str> = kernel_source.lines().collect();
    let mut first = 0;
    for (index, line) in lines.iter().enumerate() {
        let piece = match included(line) {
            Some(piece) => piece,
            None if line.trim() == BINDINGS_LINE => (BINDINGS_MARK, bindings),
            None => continue,
        };
        push(KERNEL_MARK, first + 1, &lines[first..index].join("\n"));
        push(piece.0, 1, piece.1);
        first = index + 1;
    }
    push(KERNEL_MARK, first + 1, &lines[first..].join("\n"));
    out
}

/// Where line `line` (1-based) of a composed source came from: the file (`kernel` for the kernel
/// itself) and its line there, read off the nearest `// @source` marker above it.
fn source_place(source: &str, line: u32, kernel: &str) -> (String, u32) {
    let lines: Vec<&str> = source.lines().collect();
    let at = (line as usize).clamp(1, lines.len().max(1)) - 1;
    for marker in (0..=at.min(lines.len().saturating_sub(1))).rev() {
        let Some(rest) = lines.get(marker).and_then(|l| l.strip_prefix(SOURCE_MARK)) else {
            continue;
        };
        let (name, first) = rest.rsplit_once(' ').unwrap_or((rest, "1"));
        let first: u32 = first.parse().unwrap_or(1);
        let name = match name {
            KERNEL_MARK => kernel.to_string(),
            BINDINGS_MARK => format!("{kernel} {BINDINGS_LINE}"),
            _ => name.to_string(),
        };
        return (name, (first + (at - marker) as u32).saturating_sub(1));
    }
    (kernel.to_string(), line)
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
/// `FILE:LINE:COLUMN: message: cause: …`, with the position mapped back to `common.wgsl`, an
/// included piece or the kernel file `file`.
pub fn parse(file: &str, source: &str, precision: Precision) -> Result<naga::Module, GpuError> {
    let fail = |location: Option<naga::SourceLocation>, message: String| {
        let place = match location {
            Some(loc) => {
                let (name, line) = source_place(source, loc.line_number, file);
                format!("{name}:{line}:{}", loc.line_position)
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
