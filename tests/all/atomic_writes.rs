//! A full disk at any write leaves no partial file (issue 24 item 12): every file but the
//! append-only ones is written whole through a temporary name (src/atomic.rs), appends are cut
//! back to their last whole line, and a folder's next claim removes what an interrupted write
//! of an older version left, with a note. The full disk is the binary's test-only hook
//! `GRANHCS_FAIL_WRITE=K` (the K-th file write and every later one fail with ENOSPC), so each
//! test walks K over every write a small command makes.

use std::path::Path;
use std::process::Output;

use crate::common::{assert_ok, bin, read_json, scratch};

/// A scan of one size and two replicas of 10 cpp (about 0.2 s).
const SCAN: [&str; 12] = [
    "--e",
    "0.5",
    "--phi",
    "0.1",
    "--l-over-d",
    "5",
    "--replicas",
    "2",
    "--cpp",
    "10",
    "--sample-every",
    "2",
];

/// A run of 200 spheres and 20 cpp with two dumps (well under a second).
const RUN: [&str; 14] = [
    "--backend",
    "edmd",
    "--e",
    "0.5",
    "--phi",
    "0.1",
    "--n",
    "200",
    "--cpp",
    "20",
    "--sample-every",
    "5",
    "--dump-every",
    "10",
];

/// Assert that `dir` holds no trace of a write cut short: no temporary name, no empty file but
/// an append-only one, every JSON file whole, every line of the append-only files whole.
fn assert_no_partial_file(dir: &Path, context: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        assert!(
            !name.contains(".tmp."),
            "{context}: a temporary file was left: {name}"
        );
        let len = entry.metadata().unwrap().len();
        if name == "replicas.jsonl" || name == "timeseries.csv" {
            let text = std::fs::read_to_string(&path).unwrap();
            // An empty replicas.jsonl is a scan's before its first line; a timeseries.csv
            // always has its header.
            assert!(
                (text.is_empty() && name == "replicas.jsonl") || text.ends_with('\n'),
                "{context}: {name} ends in a torn line: {text:?}"
            );
            if name == "replicas.jsonl" {
                for line in text.lines() {
                    serde_json::from_str::<serde_json::Value>(line)
                        .unwrap_or_else(|e| panic!("{context}: {name}: {e}: {line}"));
                }
            } else if let Some(header) = text.lines().next() {
                let columns = header.split(',').count();
                for line in text.lines() {
                    assert_eq!(line.split(',').count(), columns, "{context}: {line}");
                }
            }
            continue;
        }
        assert!(len > 0, "{context}: {name} is empty");
        if name.ends_with(".json") {
            read_json(&path);
        }
        if name.ends_with(".png") {
            let bytes = std::fs::read(&path).unwrap();
            assert!(
                bytes.ends_with(&[0xAE, 0x42, 0x60, 0x82]),
                "{context}: {name} has no PNG end chunk"
            );
        }
    }
}

/// One line of stderr that names the full disk (exit 1: a failure while running).
fn assert_disk_full(out: &Output, context: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.trim().lines().last().unwrap_or_default().to_string();
    assert!(
        last.starts_with("error: ") && last.contains("No space left on device"),
        "{context}: {err}"
    );
    assert_eq!(out.status.code(), Some(1), "{context}: {err}");
}

/// `command ARGS --out DIR` (DIR in `out`), with the hook set to `k` and `bytes` when given.
fn command(command: &str, args: &[&str], out: &Path, k: Option<(usize, &str)>) -> Output {
    let mut cmd = bin();
    cmd.arg(command).args(args).arg("--out").arg(out);
    if let Some((k, bytes)) = k {
        cmd.env("GRANHCS_FAIL_WRITE", k.to_string())
            .env("GRANHCS_FAIL_WRITE_BYTES", bytes);
    }
    cmd.output().unwrap()
}

/// Run `name ARGS` with the full disk at its 1st, 2nd, … write (each in a fresh folder, the
/// failing write writing `bytes` first) until it runs past its last write and succeeds; after
/// each failure check the folder, then call `after(dir, context)`. Returns the writes failed.
fn fail_each_write(name: &str, args: &[&str], bytes: &str, after: &dyn Fn(&Path, &str)) -> usize {
    for k in 1..40 {
        let dir = scratch(&format!("atomic-{name}-{k}"));
        let out = command(name, args, &dir, Some((k, bytes)));
        let context = format!("{name} with GRANHCS_FAIL_WRITE={k}");
        assert_no_partial_file(&dir, &context);
        if out.status.success() {
            // Past the last write: every write has been made to fail once.
            let _ = std::fs::remove_dir_all(&dir);
            return k - 1;
        }
        assert_disk_full(&out, &context);
        after(&dir, &context);
        let _ = std::fs::remove_dir_all(&dir);
    }
    panic!("{name} still fails after 39 writes");
}

#[test]
fn a_full_disk_at_any_write_of_a_scan_leaves_whole_files_and_the_resume_finishes_it() {
    let reference = scratch("atomic-scan-reference");
    assert_ok(
        &command("scan", &SCAN, &reference, None),
        "the reference scan",
    );
    let want = |name: &str| std::fs::read(reference.join(name)).unwrap();
    let (report, markdown) = (want("report.json"), want("report.md"));
    let failed = fail_each_write("scan", &SCAN, "", &|dir, context| {
        // The disk has room again: the resume finishes the scan, with the same report.
        let resumed = command("scan", &SCAN, dir, None);
        assert_ok(&resumed, &format!("the resume after {context}"));
        assert_no_partial_file(dir, &format!("the resume after {context}"));
        let got = |name: &str| std::fs::read(dir.join(name)).unwrap();
        assert!(got("report.json") == report, "{context}: report.json");
        assert!(got("report.md") == markdown, "{context}: report.md");
    });
    // scan.json, 2 replica lines, report.json, report.md and 9 figures.
    assert_eq!(failed, 14, "every write of the scan was failed once");
}

#[test]
fn a_full_disk_at_any_write_of_a_run_leaves_no_empty_or_torn_file() {
    // A part-line of 3 bytes before each failure, so a torn row would show.
    let failed = fail_each_write("run", &RUN, "3", &|_, _| {});
    // The streamed header and 5 rows, 3 dumps, timeseries.csv whole, result.json.
    assert_eq!(failed, 11, "every write of the run was failed once");
}

#[test]
fn the_next_claim_removes_what_an_interrupted_write_left_and_says_so() {
    // A run's folder with an older version's empty result.json and a temporary file: it holds
    // no results (a run into it is not refused), and the run says what it removed.
    let dir = scratch("atomic-leftovers-run");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("result.json"), "").unwrap();
    std::fs::write(dir.join(".timeseries.csv.tmp.4242"), "cpp,ti").unwrap();
    let (_, err) = assert_ok(&command("run", &RUN, &dir, None), "a run into leftovers");
    let note = format!(
        "note: removed the leftovers of an interrupted write in '{}': .timeseries.csv.tmp.4242, result.json (empty)",
        dir.display()
    );
    assert!(err.lines().any(|l| l == note), "{err}");
    assert_no_partial_file(&dir, "the run");
    let _ = std::fs::remove_dir_all(&dir);

    // A scan folder whose scan.json an older version left empty (it was refused: "restore
    // it") and a replicas.jsonl.tmp.PID: the resume removes both and stores the plan again;
    // a merge of such a shard reads the empty plan as none.
    let dir = scratch("atomic-leftovers-scan");
    assert_ok(&command("scan", &SCAN, &dir, None), "the scan");
    let plan = std::fs::read(dir.join("scan.json")).unwrap();
    std::fs::write(dir.join("scan.json"), "").unwrap();
    std::fs::write(dir.join("replicas.jsonl.tmp.4242"), "").unwrap();
    let merged = scratch("atomic-leftovers-merged");
    assert_ok(
        &crate::common::folders_into("merge", &[&dir], &merged),
        "a merge of a shard with an empty scan.json",
    );
    let _ = std::fs::remove_dir_all(&merged);
    let (_, err) = assert_ok(&command("scan", &SCAN, &dir, None), "the resume");
    assert!(
        err.contains("replicas.jsonl.tmp.4242, scan.json (empty)"),
        "{err}"
    );
    assert_eq!(std::fs::read(dir.join("scan.json")).unwrap(), plan);
    assert_no_partial_file(&dir, "the resume");
    let _ = std::fs::remove_dir_all(&dir);
}
