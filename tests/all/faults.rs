//! The fault-injection suite (docs/reliability.md): a scan and a merge killed with SIGKILL at 20
//! moments each, two writers on one folder, and `run`/`merge`/`scan` aimed at a live scan. After
//! every fault the folder is finished by rerunning the command; then no replica is lost, none is
//! duplicated, and report.json and report.md equal an uninterrupted scan's byte for byte. Write
//! failures at every write are tests/all/atomic_writes.rs (the same promise under a full disk).
//!
//! The kill moments come from a fixed seed as fractions of the uninterrupted command's own wall
//! time on this machine, so they fall across the whole run on a fast or a slow machine alike
//! (where they fall exactly still depends on the machine: what is fixed is that 20 moments from
//! start to end are tried). Budget: about 30 s on 2 loaded cores.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::{bin, scratch};

/// The scan every test here runs (the example: 2 sizes × 4 replicas, about 1 s), less
/// its seed, run length and `--jobs`, which [`SCAN`] and the live-folder test give.
const SCAN_POINTS: [&str; 7] = [
    "scan",
    "--e",
    "0.25",
    "--l-over-d",
    "14,16",
    "--replicas",
    "4",
];

/// [`SCAN_POINTS`] with seed 7 at 100 cpp, two replicas at once.
const SCAN: [&str; 13] = [
    SCAN_POINTS[0],
    SCAN_POINTS[1],
    SCAN_POINTS[2],
    SCAN_POINTS[3],
    SCAN_POINTS[4],
    SCAN_POINTS[5],
    SCAN_POINTS[6],
    "--seed",
    "7",
    "--cpp",
    "100",
    "--jobs",
    "2",
];

/// Kills per command.
const KILLS: usize = 20;

/// A reproducible stream of fractions in [0, 1) (a 64-bit LCG; Knuth's MMIX constants).
struct Moments(u64);

impl Moments {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `args` with `--out dir` (and `extra`) as a child with its output discarded.
fn spawn(args: &[&str], dir: &Path, extra: &[&str]) -> Child {
    bin()
        .args(args)
        .arg("--out")
        .arg(dir)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Run `args --out dir` to its end; its stderr (asserting success).
fn finish(args: &[&str], dir: &Path, extra: &[&str]) -> String {
    let out = spawn(args, dir, extra).wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?} {extra:?}: {stderr}");
    stderr
}

/// The replica lines of `dir` by (e, φ, L/d, replica), without the wall-clock fields; panics on
/// a replica that stands twice or a line that is not whole.
fn replicas(dir: &Path) -> BTreeMap<String, Value> {
    crate::common::replica_lines(dir)
}

/// report.json and report.md of `dir`, as bytes.
fn reports(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    (read("report.json"), read("report.md"))
}

/// An uninterrupted scan into `name`, and its wall time.
fn reference(name: &str, extra: &[&str]) -> (PathBuf, Duration) {
    let dir = scratch(name);
    let start = Instant::now();
    finish(&SCAN, &dir, extra);
    (dir, start.elapsed())
}

/// Kill `child` with SIGKILL after `delay` (or let it end first), and reap it.
fn kill_after(mut child: Child, delay: Duration) {
    let start = Instant::now();
    while start.elapsed() < delay {
        if child.try_wait().unwrap().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn a_scan_killed_at_twenty_moments_loses_and_repeats_no_replica_and_reports_the_same() {
    let (want_dir, wall) = reference("faults-scan-reference", &[]);
    let want = replicas(&want_dir);
    assert_eq!(want.len(), 8);
    let dir = scratch("faults-scan-killed");
    let mut moments = Moments(24);
    for _ in 0..KILLS {
        // Each restart resumes the folder; the moment is a fraction of a whole scan's time, so
        // early kills land in the start-up (plan, lock, first lines) and late ones in the
        // report and figures.
        let delay = wall.mul_f64(moments.next());
        kill_after(spawn(&SCAN, &dir, &[]), delay);
        // What a kill leaves is always a folder the next run may resume: whole lines only, each
        // replica once, none that the reference lacks.
        let held = replicas(&dir);
        assert!(
            held.iter().all(|(k, v)| want.get(k) == Some(v)),
            "a line the reference lacks"
        );
    }
    finish(&SCAN, &dir, &[]);
    assert_eq!(replicas(&dir), want, "replicas lost or changed");
    assert!(
        reports(&dir) == reports(&want_dir),
        "the reports differ from an uninterrupted scan's"
    );
}

#[test]
fn a_merge_killed_at_twenty_moments_leaves_its_inputs_whole_and_a_rerun_gives_the_same() {
    // Two shards and their uninterrupted merge.
    let shard = |k: usize| {
        let dir = scratch(&format!("faults-merge-shard{k}"));
        finish(&SCAN, &dir, &["--shard", &format!("{k}/2")]);
        dir
    };
    let (s0, s1) = (shard(0), shard(1));
    let (whole, _) = reference("faults-merge-whole", &[]);
    let merge = |out: &Path, extra: &[&str]| {
        let mut args = vec!["merge", s0.to_str().unwrap(), s1.to_str().unwrap()];
        args.extend_from_slice(extra);
        spawn(&args, out, &[])
    };
    let reference_merge = scratch("faults-merge-reference");
    let start = Instant::now();
    assert!(merge(&reference_merge, &[]).wait().unwrap().success());
    let wall = start.elapsed();
    assert!(
        reports(&reference_merge) == reports(&whole),
        "shards merged differ from one scan"
    );
    let inputs = (replicas(&s0), replicas(&s1));
    let out = scratch("faults-merge-killed");
    let mut moments = Moments(25);
    for _ in 0..KILLS {
        // A killed merge leaves a folder that only it wrote; rerunning it with --force replaces
        // that folder whole.
        kill_after(merge(&out, &["--force"]), wall.mul_f64(moments.next()));
        assert_eq!(
            (replicas(&s0), replicas(&s1)),
            inputs,
            "a merge changed its inputs"
        );
    }
    assert!(merge(&out, &["--force"]).wait().unwrap().success());
    assert_eq!(replicas(&out), replicas(&reference_merge));
    assert!(
        reports(&out) == reports(&reference_merge),
        "the merged reports differ"
    );
    // Into one of its inputs: a kill leaves that input's lines or the merged ones, never fewer.
    let s0_lines = replicas(&s0);
    let merged_lines = replicas(&reference_merge);
    for _ in 0..KILLS / 2 {
        let child = crate::common::spawn_quiet(
            bin()
                .args(["merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "--out"])
                .arg(&s0),
        );
        kill_after(child, wall.mul_f64(moments.next()));
        let held = replicas(&s0);
        assert!(
            held == s0_lines || held == merged_lines,
            "{} lines",
            held.len()
        );
    }
}

#[test]
fn two_scans_started_together_on_one_folder_run_each_replica_once() {
    let (want_dir, _) = reference("faults-two-reference", &[]);
    let dir = scratch("faults-two-writers");
    let (a, b) = (spawn(&SCAN, &dir, &[]), spawn(&SCAN, &dir, &[]));
    let outcomes = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
    for o in &outcomes {
        // Each either ran (to the end: exit 0) or was refused in one line (the folder in use).
        let stderr = String::from_utf8_lossy(&o.stderr);
        if !o.status.success() {
            assert_eq!(o.status.code(), Some(2), "{stderr}");
            assert_eq!(stderr.lines().count(), 1, "{stderr}");
            assert!(stderr.contains("--out"), "{stderr}");
        }
    }
    assert!(outcomes.iter().any(|o| o.status.success()));
    finish(&SCAN, &dir, &[]);
    assert_eq!(replicas(&dir), replicas(&want_dir));
    assert!(reports(&dir) == reports(&want_dir));
}

#[test]
fn run_merge_and_scan_aimed_at_a_live_scan_are_refused_and_it_finishes_whole() {
    // A longer scan, so that it is still running while the others are tried.
    let long = ["--seed", "7", "--cpp", "400", "--jobs", "1"];
    let want_dir = scratch("faults-live-reference");
    finish(&SCAN_POINTS, &want_dir, &long);
    // The other scan whose folder `merge` is given, made first so that the live scan is still
    // young when the attempts come.
    let other = scratch("faults-live-other");
    finish(&SCAN_POINTS, &other, &["--cpp", "20", "--seed", "8"]);
    let o = other.to_str().unwrap();
    let dir = scratch("faults-live");
    let mut owner = spawn(&SCAN_POINTS, &dir, &long);
    let start = Instant::now();
    while !dir.join("replicas.jsonl").exists() && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let d = dir.to_str().unwrap();
    let run_edmd = ["run", "--backend", "edmd", "--n", "200", "--cpp", "5"];
    let same_scan = [&SCAN_POINTS[..], &long[..], &["--out", d]].concat();
    let attempts: [Vec<&str>; 5] = [
        [&run_edmd[..], &["--replicas", "2", "--out", d]].concat(),
        [&run_edmd[..], &["--out", d, "--force"]].concat(),
        vec!["merge", o, "--out", d],
        vec!["merge", o, "--out", d, "--force"],
        same_scan,
    ];
    let still_running = owner.try_wait().unwrap().is_none();
    for args in &attempts {
        let out = bin().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        if still_running {
            assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
            assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        }
    }
    assert!(
        still_running,
        "the scan ended before the others were tried: make it longer"
    );
    assert!(owner.wait().unwrap().success());
    assert_eq!(replicas(&dir), replicas(&want_dir));
    assert!(reports(&dir) == reports(&want_dir));
}
