//! Every key and column the commands write is named in docs/output-contract.md: each command is
//! run on a small system with its optional outputs switched on, every key of every JSON file and
//! JSON stdout (nested keys too) and every CSV column is collected, and a key the document never
//! names in backticks fails the test, with the file it came from.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde_json::Value;

use crate::common::{assert_ok, bin, read_json, scratch, source_dir};

/// The identifiers the document names: every `[A-Za-z_][A-Za-z0-9_]*` inside a backtick span
/// (so `growth_rates[].{k, s_transverse}` names `growth_rates`, `k` and `s_transverse`).
fn named_in_contract() -> BTreeSet<String> {
    let text = std::fs::read_to_string(source_dir().join("docs/output-contract.md")).unwrap();
    // An odd backtick would turn the rest of the document inside out.
    assert_eq!(
        text.matches('`').count() % 2,
        0,
        "docs/output-contract.md: unbalanced `"
    );
    let mut names = BTreeSet::new();
    for (k, span) in text.split('`').enumerate() {
        if k % 2 == 0 {
            continue;
        }
        let mut word = String::new();
        for c in span.chars().chain(std::iter::once(' ')) {
            if c.is_ascii_alphanumeric() || c == '_' {
                word.push(c);
            } else {
                if word.chars().next().is_some_and(|c| !c.is_ascii_digit()) {
                    names.insert(word.clone());
                }
                word.clear();
            }
        }
    }
    names
}

/// Every object key below `value`. Keys that are data rather than names (numbers such as a
/// bracket's `"0.25"`, paths) are not identifiers and are left out.
fn keys_of(value: &Value, into: &mut BTreeSet<String>) {
    match value {
        Value::Object(map) => {
            for (key, inner) in map {
                let identifier = key.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                    && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                if identifier {
                    into.insert(key.clone());
                }
                keys_of(inner, into);
            }
        }
        Value::Array(items) => items.iter().for_each(|item| keys_of(item, into)),
        _ => {}
    }
}

/// The keys of a JSON file, of a JSON-lines file, or the columns of a CSV file's header.
fn keys_of_file(path: &Path) -> BTreeSet<String> {
    let mut keys = BTreeSet::new();
    let name = path.file_name().unwrap().to_string_lossy();
    if name.ends_with(".json") {
        keys_of(&read_json(path), &mut keys);
    } else if name.ends_with(".jsonl") {
        for line in std::fs::read_to_string(path).unwrap().lines() {
            keys_of(&serde_json::from_str(line).unwrap(), &mut keys);
        }
    } else if name.ends_with(".csv") {
        let text = std::fs::read_to_string(path).unwrap();
        let header = text.lines().next().unwrap_or_default();
        keys.extend(header.split(',').map(|c| c.trim().to_string()));
    }
    keys
}

/// Run the program with `args`, returning its stdout (asserting success).
fn run(args: &[&str]) -> String {
    assert_ok(&bin().args(args).output().unwrap(), &args.join(" ")).0
}

#[test]
fn every_key_a_command_writes_is_named_in_the_output_contract() {
    let named = named_in_contract();
    let mut written: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut add = |source: &str, keys: BTreeSet<String>| {
        written.entry(source.to_string()).or_default().extend(keys);
    };
    let files = |dir: &Path, add: &mut dyn FnMut(&str, BTreeSet<String>)| {
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            let keys = keys_of_file(&path);
            if !keys.is_empty() {
                add(&path.file_name().unwrap().to_string_lossy(), keys);
            }
        }
    };
    // run on each CPU engine, with dumps (the dump keys are in result.json's `dumps`).
    for (backend, name) in [
        ("edmd", "contract-run-edmd"),
        ("dem-cpu", "contract-run-dem"),
    ] {
        let dir = scratch(name);
        let d = dir.to_str().unwrap();
        let cpp = if backend == "edmd" { "20" } else { "5" };
        run(&[
            "run",
            "--backend",
            backend,
            "--n",
            "300",
            "--cpp",
            cpp,
            "--sample-every",
            "1",
            "--dump-every",
            cpp,
            "--out",
            d,
        ]);
        files(&dir, &mut add);
    }
    // run --replicas, scan (--keep-spectra), merge and detect: replicas.jsonl, scan.json,
    // report.json, detect.json.
    let replicas = scratch("contract-replicas");
    run(&[
        "run",
        "--backend",
        "edmd",
        "--n",
        "200",
        "--cpp",
        "10",
        "--replicas",
        "2",
        "--out",
        replicas.to_str().unwrap(),
    ]);
    files(&replicas, &mut add);
    let scan_dir = scratch("contract-scan");
    let s = scan_dir.to_str().unwrap();
    run(&[
        "scan",
        "--e",
        "0.25",
        "--l-over-d",
        "8,10",
        "--replicas",
        "2",
        "--cpp",
        "30",
        "--seed",
        "3",
        "--keep-spectra",
        "--out",
        s,
    ]);
    files(&scan_dir, &mut add);
    let merged = scratch("contract-merge");
    run(&["merge", s, "--out", merged.to_str().unwrap()]);
    files(&merged, &mut add);
    let detected = scratch("contract-detect");
    run(&["detect", s, "--out", detected.to_str().unwrap()]);
    files(&detected, &mut add);
    // JSON on stdout: bench, theory (with and without --k and --cooling-rate), spectra.
    let json = |text: &str| {
        let mut keys = BTreeSet::new();
        keys_of(&serde_json::from_str(text).unwrap(), &mut keys);
        keys
    };
    add(
        "bench --format json",
        json(&run(&crate::common::quick_bench("edmd,dem-cpu", "2"))),
    );
    for extra in [
        &[][..],
        &["--k", "1,2", "--l-over-d", "20"][..],
        &["--cooling-rate", "0.3"][..],
    ] {
        let mut args = vec!["theory", "--e", "0.25", "--phi", "0.1", "--format", "json"];
        args.extend_from_slice(extra);
        add(&args.join(" "), json(&run(&args)));
    }
    let dump = std::fs::read_dir(scratch_dir("contract-run-edmd"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "xyz"))
        .expect("a dump");
    add(
        "spectra --format json",
        json(&run(&[
            "spectra",
            dump.to_str().unwrap(),
            "--format",
            "json",
        ])),
    );
    let missing: Vec<String> = written
        .iter()
        .flat_map(|(source, keys)| {
            keys.iter()
                .filter(|k| !named.contains(*k))
                .map(move |k| format!("{source}: {k}"))
        })
        .collect();
    assert!(
        missing.is_empty(),
        "written but not named in docs/output-contract.md:\n{}",
        missing.join("\n")
    );
}

/// A scratch folder's path without removing it (the one [`scratch`] made earlier in a test).
fn scratch_dir(name: &str) -> std::path::PathBuf {
    crate::common::scratch_root().join(name)
}
