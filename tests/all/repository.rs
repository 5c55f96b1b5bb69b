//! The repository as a user meets it: every path a document names exists, and every script
//! answers `--help` with its usage and does no work.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{scratch, source_dir};

/// The folders whose paths a document may name as repository paths (example output folders such
/// as `out/` are not repository paths).
const REPOSITORY_FOLDERS: [&str; 7] = [
    "src", "scripts", "docs", "tests", "examples", "shaders", "benches",
];

/// Every file below `dir` whose name ends in `ext`, skipping build output, git's folder and
/// hidden folders.
fn files_below(dir: &Path, ext: &str, into: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            if !name.starts_with('.') && name != "target" && name != "node_modules" {
                files_below(&path, ext, into);
            }
        } else if name.ends_with(ext) {
            into.push(path);
        }
    }
}

/// The repository paths named in `text`: a run of path characters that starts with one of
/// [`REPOSITORY_FOLDERS`] and a slash, not inside a longer word, with trailing punctuation
/// removed; placeholders (`<kernel>`), globs and brace lists are not paths and are left out.
fn named_paths(text: &str) -> Vec<String> {
    let is_path_char = |c: char| c.is_ascii_alphanumeric() || "_./-".contains(c);
    let mut found = Vec::new();
    let chars: Vec<(usize, char)> = text.char_indices().collect();
    for (k, &(at, _)) in chars.iter().enumerate() {
        let before = k.checked_sub(1).map(|j| chars[j].1);
        if before.is_some_and(|c| is_path_char(c) || c == '<' || c == '~' || c == '$') {
            continue;
        }
        let rest = &text[at..];
        let Some(folder) = REPOSITORY_FOLDERS
            .iter()
            .find(|f| rest.starts_with(&format!("{f}/")))
        else {
            continue;
        };
        let end = rest.find(|c: char| !is_path_char(c)).unwrap_or(rest.len());
        let next = rest[end..].chars().next();
        if next.is_some_and(|c| "<*{…".contains(c)) {
            continue;
        }
        let path = rest[..end].trim_end_matches(['.', ',', ':', ';', '-']);
        if path.len() > folder.len() + 1 {
            found.push(path.to_string());
        }
    }
    found
}

#[test]
fn the_path_scanner_finds_paths_and_leaves_placeholders_and_urls() {
    let text = "see `src/scan/plan.rs`, scripts/peers/dynamo.sh. and shaders/<kernel>.wgsl, \
                src/dem/*.rs, https://x.org/docs/a.md, out/docs/b, not_src/c.rs";
    assert_eq!(
        named_paths(text),
        ["src/scan/plan.rs", "scripts/peers/dynamo.sh"]
    );
}

#[test]
fn every_repository_path_a_document_names_exists() {
    let root = source_dir();
    if !root.join("README.md").exists() {
        println!(
            "skipped: no documents under {} (a carried test binary)",
            root.display()
        );
        return;
    }
    let mut docs = Vec::new();
    files_below(&root, ".md", &mut docs);
    docs.sort();
    assert!(docs.len() > 10, "{} documents found", docs.len());
    let mut missing = Vec::new();
    for doc in &docs {
        let text = std::fs::read_to_string(doc).unwrap();
        for path in named_paths(&text) {
            if !root.join(&path).exists() {
                let doc = doc.strip_prefix(&root).unwrap().display().to_string();
                missing.push(format!("{doc}: {path}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "paths named but not in the repository:\n{}",
        missing.join("\n")
    );
}

#[test]
fn every_script_answers_help_with_its_usage_and_does_no_work() {
    let root = source_dir();
    let mut scripts = Vec::new();
    for ext in [".sh", ".py"] {
        files_below(&root.join("scripts"), ext, &mut scripts);
    }
    scripts.sort();
    if scripts.is_empty() {
        println!(
            "skipped: no scripts/ under {} (a carried test binary)",
            root.display()
        );
        return;
    }
    for script in &scripts {
        // A fresh empty folder as the working directory: a script that did work would write
        // there, or run long.
        let cwd = scratch(&format!(
            "script-help-{}",
            script.file_name().unwrap().to_string_lossy()
        ));
        std::fs::create_dir_all(&cwd).unwrap();
        let interpreter = if script.extension().is_some_and(|e| e == "py") {
            "python3"
        } else {
            "bash"
        };
        for flag in ["--help", "-h"] {
            let mut child = Command::new(interpreter)
                .arg(script)
                .arg(flag)
                .current_dir(&cwd)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let start = Instant::now();
            while child.try_wait().unwrap().is_none() {
                if start.elapsed() > Duration::from_secs(20) {
                    let _ = child.kill();
                    panic!("{} {flag} still runs after 20 s", script.display());
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let out = child.wait_with_output().unwrap();
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{} {flag}: {}\n{}",
                script.display(),
                out.status,
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(
                stdout.to_lowercase().contains("usage:"),
                "{} {flag} prints no usage:\n{stdout}",
                script.display()
            );
            let left: Vec<_> = std::fs::read_dir(&cwd).unwrap().flatten().collect();
            assert!(
                left.is_empty(),
                "{} {flag} wrote {left:?}",
                script.display()
            );
        }
    }
}

#[test]
fn every_test_docs_reliability_names_exists() {
    // docs/reliability.md names, for each promise, the tests that hold it: `module::test` of
    // tests/all/module.rs, or `src/path.rs::test` for a unit test. A renamed or removed test
    // must not leave a promise pointing at nothing.
    let root = source_dir();
    let Ok(text) = std::fs::read_to_string(root.join("docs/reliability.md")) else {
        println!(
            "skipped: no docs/reliability.md under {} (a carried test binary)",
            root.display()
        );
        return;
    };
    let mut named = 0;
    let mut missing = Vec::new();
    for (k, span) in text.split('`').enumerate() {
        let Some((place, test)) = span.rsplit_once("::") else {
            continue;
        };
        let is_name = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        };
        if k % 2 == 0 || !is_name(test) {
            continue;
        }
        let file = if place.starts_with("src/") && place.ends_with(".rs") {
            root.join(place)
        } else if is_name(place) {
            root.join("tests/all").join(format!("{place}.rs"))
        } else {
            continue;
        };
        named += 1;
        let source = std::fs::read_to_string(&file).unwrap_or_default();
        if !source.contains(&format!("fn {test}(")) {
            missing.push(span.to_string());
        }
    }
    assert!(named >= 30, "only {named} tests named");
    assert!(
        missing.is_empty(),
        "docs/reliability.md names tests that do not exist: {missing:?}"
    );
}
