//! The one folder guard (`src/folder.rs`, issue 23 item 5): a command never writes over another
//! command's or an earlier run's results. `run --replicas` into a scan folder, `merge --out` into
//! a folder that holds anything, `run --out` into an earlier run's folder and `scan --out` into a
//! run's folder are refused with one line naming `--out` and what would be lost, and the folder is
//! left as it was; `--force` (run, merge) replaces the folder whole, never leaving a mix.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::bin;

/// A fresh scratch folder of this module ([`crate::common::scratch`]).
fn tmp(name: &str) -> PathBuf {
    crate::common::scratch(&format!("guard-{name}"))
}

fn run(args: &[&str], out: &Path) -> Output {
    bin().args(args).arg("--out").arg(out).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn lines(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("replicas.jsonl")).map_or(0, |t| t.lines().count())
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A scan of 2 sizes × 2 replicas at 20 cpp, seed 7 (a second in release): 4 lines.
const SCAN: [&str; 13] = [
    "scan",
    "--e",
    "0.5",
    "--l-over-d",
    "5,6",
    "--replicas",
    "2",
    "--cpp",
    "20",
    "--seed",
    "7",
    "--jobs",
    "2",
];

/// A small edmd run (N = 60, milliseconds) with `flags` (the run length and what it writes).
fn small_edmd<'a>(flags: &[&'a str]) -> Vec<&'a str> {
    [&["run", "--backend", "edmd", "--n", "60"], flags].concat()
}

/// Two replicas of a small edmd run.
fn replicas() -> Vec<&'static str> {
    small_edmd(&["--cpp", "10", "--replicas", "2"])
}

/// Assert a refusal: exit code 2 (bad input), one line naming `--out` and `lost`.
fn assert_refused(o: &Output, lost: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains("--out") && err.contains(lost), "{err}");
    assert!(!err.contains("scan.lock"), "{err}");
}

#[test]
fn run_replicas_into_a_scan_folder_is_refused_and_force_replaces_the_folder_whole() {
    let dir = tmp("replicas-into-scan");
    assert!(run(&SCAN, &dir).status.success());
    assert_eq!(lines(&dir), 4);
    let before = names(&dir);
    // The scan's 4 replicas would go: refused, naming them, and the folder untouched.
    let o = run(&replicas(), &dir);
    assert_refused(&o, "4 replicas in replicas.jsonl");
    assert_eq!(lines(&dir), 4);
    assert_eq!(names(&dir), before, "a refusal leaves the folder as it was");
    // --force: the run's files only, no scan.json or report beside them.
    let mut forced = replicas();
    forced.push("--force");
    let o = run(&forced, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lines(&dir), 2);
    assert_eq!(
        names(&dir),
        vec!["replica-000", "replica-001", "replicas.jsonl"],
        "replaced whole"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_out_must_be_new_or_empty() {
    let (a, m) = (tmp("merge-a"), tmp("merge-into-scan"));
    assert!(run(&SCAN, &a).status.success());
    // Into a scan folder (its own replicas would be replaced): refused.
    let mut other = SCAN.to_vec();
    other[4] = "7,8";
    assert!(run(&other, &m).status.success());
    let o = crate::common::folders_into("merge", &[&a], &m);
    assert_refused(&o, "4 replicas in replicas.jsonl");
    assert_eq!(lines(&m), 4);
    // An empty folder is a new one.
    let empty = tmp("merge-empty");
    std::fs::create_dir(&empty).unwrap();
    let o = crate::common::folders_into("merge", &[&a], &empty);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lines(&empty), 4);
    // --force replaces the scan folder whole: a's replicas only, not m's beside them.
    let o = bin()
        .arg("merge")
        .arg(&a)
        .arg("--out")
        .arg(&m)
        .arg("--force")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(m.join("replicas.jsonl")).unwrap(),
        std::fs::read_to_string(a.join("replicas.jsonl")).unwrap()
    );
    for d in [a, m, empty] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn run_out_into_an_earlier_runs_folder_is_refused_and_force_leaves_no_old_dump() {
    let dir = tmp("run-into-run");
    let first = small_edmd(&["--cpp", "20", "--dump-every", "10"]);
    assert!(run(&first, &dir).status.success());
    let dumps = |d: &Path| {
        names(d)
            .into_iter()
            .filter(|n| n.starts_with("dump-"))
            .count()
    };
    assert_eq!(dumps(&dir), 3, "dumps at cpp 0, 10, 20");
    let result = std::fs::read_to_string(dir.join("result.json")).unwrap();
    let second = small_edmd(&["--cpp", "10"]);
    let o = run(&second, &dir);
    assert_refused(&o, "result.json, timeseries.csv, 3 dumps");
    assert_eq!(
        std::fs::read_to_string(dir.join("result.json")).unwrap(),
        result,
        "the earlier run's result is kept"
    );
    let mut forced = second.clone();
    forced.push("--force");
    let o = run(&forced, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        dumps(&dir),
        0,
        "no dump of the earlier run beside the new result"
    );
    assert_eq!(names(&dir), vec!["result.json", "timeseries.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scan_into_a_runs_folder_is_refused_but_resumes_its_own() {
    let dir = tmp("scan-into-run");
    let one = small_edmd(&["--cpp", "10"]);
    assert!(run(&one, &dir).status.success());
    let o = run(&SCAN, &dir);
    assert_refused(&o, "result.json");
    assert!(!dir.join("replicas.jsonl").exists());
    // Its own folder: a resume, nothing refused.
    let own = tmp("scan-own");
    assert!(run(&SCAN, &own).status.success());
    let o = run(&SCAN, &own);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lines(&own), 4);
    for d in [dir, own] {
        let _ = std::fs::remove_dir_all(&d);
    }
}
