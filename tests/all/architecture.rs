//! The layers of ARCHITECTURE.md, held to the code: every `crate::` path in `src/` is read and an
//! import against the direction (a lower layer naming a higher one, or a sibling naming its
//! sibling) fails, so the next change cannot quietly bring back a circle.
//!
//! The table below is ARCHITECTURE.md's "Layers" section in data; the two must say the same
//! (a test checks that every module named here is named there too).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::common::rust_files;

/// Top-level modules of `src/` and their layer: a module may name `crate::m` only where `m`'s
/// layer is strictly lower. Equal layers are siblings that never import each other (scan and
/// bench; edmd and dem; the instruments).
const LAYERS: &[(&str, u8)] = &[
    // The command line: parses, calls one library function, prints.
    ("cli", 12),
    // The drivers above the engines.
    ("scan", 11),
    ("bench", 11),
    // A command's request becomes running engines; the one admission.
    ("engine", 10),
    // The run protocol and the Engine trait.
    ("protocol", 9),
    // The engines themselves.
    ("edmd", 8),
    ("dem", 8),
    // wgpu: adapters, context, shaders.
    ("gpu", 7),
    // Transport at finite k: an instrument over instruments (it fits with growth_fit's slope),
    // hence above them and beside gpu, which it never names.
    ("finite_k", 7),
    // Instruments that read states and spectra.
    ("pictures", 6),
    ("detector", 6),
    ("dump", 6),
    ("pair_correlation", 6),
    ("growth_fit", 6),
    // Spectra and theory (pure numerics), over the plotting module.
    ("spectra", 5),
    ("theory", 5),
    ("plot", 4),
    // The state and the plain vocabulary every layer uses.
    ("state", 3),
    ("folder", 3),
    ("machine", 2),
    ("precision", 2),
    ("ranges", 2),
    // Whole files through a temporary name, whole-line appends, the write-failure hook.
    ("atomic", 2),
    ("cells", 2),
    // ln Γ, the incomplete beta, Student's t, Clopper–Pearson: pure f64, for every layer.
    ("stats", 2),
    ("error", 1),
];

/// The command modules of `cli/`: none may import another; all may import the shared ones
/// (`args`, `wrote`, and `cli/mod.rs` itself, which dispatches).
const CLI_COMMANDS: &[&str] = &[
    "theory",
    "adapters",
    "spectra",
    "run",
    "scan",
    "merge",
    "detect",
    "bench",
    "transport",
];

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The path below `src/` split into its components ("cli/run/restart.rs" → ["cli", "run",
/// "restart"]); `lib.rs` and `main.rs` are the crate's root.
fn module_path(file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src_dir()).unwrap();
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs").to_string();
    if stem != "mod" {
        parts.push(stem);
    }
    parts
}

/// The code of a file without comments: `//` to the end of the line (doc comments included)
/// and string literals are dropped, so a path named in prose is not an import.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_string = false;
        let mut prev = ' ';
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            if in_string {
                if c == '"' && prev != '\\' {
                    in_string = false;
                }
                prev = if prev == '\\' && c == '\\' { ' ' } else { c };
                continue;
            }
            if c == '/' && chars.peek() == Some(&'/') {
                break;
            }
            if c == '"' {
                in_string = true;
                prev = ' ';
                continue;
            }
            out.push(c);
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// Every `crate::a::b…` path in `code`, as its components (`use crate::{a, b}` gives each).
fn crate_paths(code: &str) -> Vec<Vec<String>> {
    let mut paths = Vec::new();
    let bytes = code.as_bytes();
    let mut i = 0;
    while let Some(at) = code[i..].find("crate::") {
        let start = i + at;
        i = start + "crate::".len();
        // `foo_crate::x` is not ours.
        if start > 0 && (bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'_') {
            continue;
        }
        if code[i..].starts_with('{') {
            // use crate::{a::x, b}: each top-level name of the group.
            let end = code[i..].find('}').map_or(code.len(), |e| i + e);
            let mut depth = 0;
            let mut item = String::new();
            for c in code[i + 1..end].chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        paths.push(split_path(&item));
                        item.clear();
                    }
                    _ => item.push(c),
                }
            }
            paths.push(split_path(&item));
        } else {
            let rest: String = code[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            paths.push(split_path(&rest));
        }
    }
    paths.retain(|p| !p.is_empty());
    paths
}

fn split_path(path: &str) -> Vec<String> {
    path.trim()
        .split("::")
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty() && s.chars().all(|c| c.is_alphanumeric() || c == '_'))
        .collect()
}

fn layer(module: &str) -> Option<u8> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|(_, l)| *l)
}

/// Every import against the layers, as "file: crate::path (why)".
fn violations() -> Vec<String> {
    let mut files = Vec::new();
    rust_files(&src_dir(), &mut files);
    files.sort();
    let mut found = Vec::new();
    for file in &files {
        let here = module_path(file);
        let Some(top) = here.first() else {
            continue; // lib.rs and main.rs: the crate root names every module.
        };
        if top == "main" || top == "lib" {
            continue;
        }
        let Some(own) = layer(top) else {
            found.push(format!(
                "{}: module `{top}` is not in the layer table (add it here and to ARCHITECTURE.md)",
                file.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        let code = code_only(&text);
        let shown = file.strip_prefix(src_dir()).unwrap().display();
        for path in crate_paths(&code) {
            let target = &path[0];
            if target == top {
                // Inside one module: only the cli's command rule applies.
                if top == "cli" {
                    let (Some(from), Some(to)) = (here.get(1), path.get(1)) else {
                        continue;
                    };
                    if from != to
                        && CLI_COMMANDS.contains(&from.as_str())
                        && CLI_COMMANDS.contains(&to.as_str())
                    {
                        found.push(format!(
                            "{shown}: crate::{} (command module `{from}` imports command module `{to}`; share it through cli/args.rs)",
                            path.join("::")
                        ));
                    }
                }
                continue;
            }
            match layer(target) {
                None => {} // a macro, `crate::Type` re-exported at the root, or an extern name
                Some(theirs) if theirs < own => {}
                Some(theirs) => found.push(format!(
                    "{shown}: crate::{} (`{top}`, layer {own}, may not import `{target}`, layer {theirs})",
                    path.join("::")
                )),
            }
        }
    }
    found
}

#[test]
fn every_import_goes_down_the_layers() {
    let found = violations();
    assert!(
        found.is_empty(),
        "{} imports against ARCHITECTURE.md's layers:\n{}",
        found.len(),
        found.join("\n")
    );
}

#[test]
fn the_layer_table_names_every_module_and_architecture_md_names_the_table() {
    // Every top-level module of src/ has a layer (a new module must be placed deliberately).
    let mut modules = BTreeSet::new();
    for entry in std::fs::read_dir(src_dir()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let is_module = path.is_dir() || path.extension().is_some_and(|e| e == "rs");
        if is_module && name != "lib" && name != "main" {
            modules.insert(name);
        }
    }
    let missing: Vec<_> = modules.iter().filter(|m| layer(m).is_none()).collect();
    assert!(missing.is_empty(), "modules without a layer: {missing:?}");
    // And ARCHITECTURE.md says which layer each is in.
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md"))
            .unwrap();
    let undocumented: Vec<_> = LAYERS
        .iter()
        .filter(|(m, _)| modules.contains(*m) && !doc.contains(&format!("`{m}`")))
        .map(|(m, _)| *m)
        .collect();
    assert!(
        undocumented.is_empty(),
        "ARCHITECTURE.md does not name these modules as `name`: {undocumented:?}"
    );
}

#[test]
fn the_checker_sees_an_upward_import_a_command_import_and_ignores_comments() {
    // The parser itself: a grouped use, a full path in code, a path in a comment and a string.
    let code = code_only(
        "use crate::{scan::x, state::{A, B}};\n// crate::cli::run is prose\nlet s = \"crate::bench\";\nlet e = crate::engine::edmd::E::new();\n",
    );
    let paths = crate_paths(&code);
    let tops: Vec<&str> = paths.iter().map(|p| p[0].as_str()).collect();
    assert_eq!(tops, ["scan", "state", "engine"], "{paths:?}");
    // protocol naming engine is upward; engine naming protocol is downward.
    assert!(layer("engine").unwrap() > layer("protocol").unwrap());
    assert_eq!(layer("scan"), layer("bench"), "siblings");
}

/// The one loop steps engines: outside protocol/ and the engines' own files nobody calls an
/// engine's stepping method.
#[test]
fn engines_are_stepped_only_by_the_protocol_loop() {
    let mut files = Vec::new();
    rust_files(&src_dir(), &mut files);
    let allowed = |rel: &str| {
        rel.starts_with("protocol/")
            || rel.starts_with("edmd/")
            || rel.starts_with("dem/")
            || matches!(
                rel,
                "engine/edmd.rs" | "engine/dem_cpu.rs" | "engine/dem_gpu.rs"
            )
    };
    let mut found = Vec::new();
    for file in files {
        let rel = file
            .strip_prefix(src_dir())
            .unwrap()
            .to_string_lossy()
            .into_owned();
        if allowed(&rel) {
            continue;
        }
        let code = code_only(&std::fs::read_to_string(&file).unwrap());
        for (i, line) in code.lines().enumerate() {
            if line.contains(".advance_to_cpp(") {
                found.push(format!("{rel}:{}: {}", i + 1, line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "engines stepped outside the protocol loop:\n{}",
        found.join("\n")
    );
}
