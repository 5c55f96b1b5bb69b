//! A scan folder's numbers, owner and meaning (issue 19, items 1–3): replica keys survive the
//! JSON round trip (a finished scan run again runs nothing, for random grids), one process owns a
//! folder at a time, resuming or merging refuses replicas of another seed, sampling, run length or
//! engine, merge never rewrites its inputs, and a closed stdout pipe ends a scan quietly. Issue 24
//! items 4, 9 and 16: every line carries its scan's identity, a resume is the same plan or an
//! explicit `--extend`, and folders written before either resume and merge or say how.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;

use crate::common::{assert_ok, assert_refused, read_json};
use granhcs_gpu::cli::args::parse_list;
use granhcs_gpu::scan::grid::{replica_seed, work_list};
use granhcs_gpu::scan::runner::{pending, read_existing};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};

use crate::common::bin;

/// A fresh scratch folder of this module ([`crate::common::scratch`]).
fn tmp(name: &str) -> PathBuf {
    crate::common::scratch(&format!("folder-{name}"))
}

/// A small grid: 2 points × 1 size × 2 replicas of 20 cpp (about a second in release).
const SMALL: [&str; 12] = [
    "--e",
    "0.5",
    "--phi",
    "0.1,0.15",
    "--l-over-d",
    "5",
    "--replicas",
    "2",
    "--cpp",
    "20",
    "--sample-every",
    "2",
];

fn scan(out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("scan")
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn text(o: &std::process::Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn lines_of(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("replicas.jsonl"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect()
}

/// A replica record as the runner writes it, reduced to what the key and the brackets read.
fn record(e: f64, phi: f64, l: f64, r: usize) -> Value {
    json!({"e": e, "phi": phi, "l_over_d": l, "replica": r, "collapsed": false,
           "cpp_reached": 10.0, "cpp_target": 10.0,
           "vortex": {"unstable": false}, "cluster": {"unstable": false}})
}

fn merge(dirs: &[&Path], out: &Path) -> std::process::Output {
    crate::common::folders_into("merge", dirs, out)
}

#[test]
fn for_random_grids_a_finished_scan_run_again_runs_nothing() {
    // Property: every replica written to replicas.jsonl is found again as done. Grids of random
    // decimal starts and steps (seeded), both as `parse_list` gives them and as raw
    // start + i·step sums, whose binary round-off (0.12000000000000001) is what JSON readers
    // without exact float parsing read back 1 ulp off.
    let mut rng = rand::rngs::StdRng::seed_from_u64(19);
    let dir = tmp("property");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replicas.jsonl");
    for case in 0..40 {
        let start = rng.random_range(1..40) as f64 / 100.0;
        let step = rng.random_range(1..97) as f64 / 1000.0;
        let count = rng.random_range(2..12);
        let stop = start + step * (count - 1) as f64;
        let typed = parse_list("--phi", &format!("{start}:{stop}:{step}")).unwrap();
        let raw: Vec<f64> = (0..count).map(|i| start + i as f64 * step).collect();
        let sizes: Vec<f64> = (0..3)
            .map(|_| rng.random_range(300..2000) as f64 / 100.0 + rng.random::<f64>() * 1e-3)
            .collect();
        for phis in [typed, raw] {
            let es: Vec<f64> = phis.iter().map(|p| 1.0 - p).collect();
            let items = work_list(&es, &phis, &sizes, 2, case);
            let mut text = String::new();
            for w in &items {
                text.push_str(&record(w.e, w.phi, w.l_over_d, w.replica).to_string());
                text.push('\n');
            }
            std::fs::write(&path, text).unwrap();
            let existing = read_existing(&path).unwrap();
            assert_eq!(existing.lines.len(), items.len(), "case {case}");
            let todo = pending(&items, &existing.lines);
            assert!(
                todo.is_empty(),
                "case {case}: {} of {} replicas would run again, e.g. {:?}",
                todo.len(),
                items.len(),
                todo[0]
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_reported_scans_end_and_rerun_nothing() {
    // issue 19's first case: 45 points of phi; the second run must find all 45 done.
    let dir = tmp("phi45");
    let args = [
        "--e",
        "0.5",
        "--phi",
        "0.01:0.45:0.01",
        "--l-over-d",
        "8",
        "--replicas",
        "1",
        "--cpp",
        "2",
        "--sample-every",
        "1",
    ];
    let o = scan(&dir, &args);
    assert!(o.status.success(), "{}", text(&o).1);
    let o = scan(&dir, &args);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("45 already done, 0 to run"), "{err}");
    assert_eq!(lines_of(&dir).len(), 45);
    // The grid holds the values typed: 0.07, not 0.07000000000000001.
    let mut phis: Vec<f64> = lines_of(&dir)
        .iter()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["phi"]
                .as_f64()
                .unwrap()
        })
        .collect();
    phis.sort_by(f64::total_cmp);
    for (i, p) in phis.iter().enumerate() {
        assert_eq!(*p, format!("0.{:02}", i + 1).parse::<f64>().unwrap());
    }

    // issue 19's second case: a bisection whose keys never matched ran for ever. The sequence
    // of one point visits at most MAX_SIZES = 64 sizes of R = 2 replicas: more lines than
    // 2 points × 64 × 2 mean it does not end, and the scan is stopped as failed.
    const BISECT: [&str; 15] = [
        "scan",
        "--e",
        "0.05:0.12:0.07",
        "--phi",
        "0.1",
        "--l-over-d",
        "5,9",
        "--replicas",
        "2",
        "--cpp",
        "5",
        "--sample-every",
        "1",
        "--bisect",
        "--out",
    ];
    let dir2 = tmp("bisect");
    let mut child = crate::common::spawn_quiet(bin().args(BISECT).arg(&dir2));
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        let n =
            std::fs::read_to_string(dir2.join("replicas.jsonl")).map_or(0, |t| t.lines().count());
        if n > 2 * 64 * 2 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the bisection wrote {n} lines, more than it can need: it does not end");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(status.success());
    let before = lines_of(&dir2).len();
    let o = bin().args(BISECT).arg(&dir2).output().unwrap();
    assert!(o.status.success());
    assert_eq!(
        lines_of(&dir2).len(),
        before,
        "a finished bisection reruns nothing"
    );
    for d in [dir, dir2] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_second_scan_on_a_folder_in_use_is_refused_and_a_dead_owner_is_taken_over() {
    let dir = tmp("lock");
    // A long scan holds the folder.
    let mut owner = crate::common::spawn_quiet(
        bin()
            .args([
                "scan",
                "--e",
                "0.5",
                "--phi",
                "0.1",
                "--l-over-d",
                "6",
                "--replicas",
                "50",
                "--jobs",
                "1",
                "--cpp",
                "400",
                "--out",
            ])
            .arg(&dir),
    );
    let file = dir.join("replicas.jsonl");
    // Both of the owner's files: it creates replicas.jsonl before it stores scan.json, and on a
    // loaded machine the kill below came between the two (scan.json missing at its removal).
    while !file.exists() || !dir.join("scan.json").exists() {
        assert!(owner.try_wait().unwrap().is_none(), "the owner ended early");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let o = scan(&dir, &SMALL);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: --out:") && err.contains("in use"),
        "{err}"
    );
    // A merge into the folder is refused the same way.
    let o = merge(&[&dir], &dir);
    assert_eq!(o.status.code(), Some(2));
    // Killed (kill -9 leaves the lock behind): the next scan takes the folder over.
    owner.kill().unwrap();
    owner.wait().unwrap();
    assert!(
        dir.join("scan.lock").exists(),
        "a killed owner leaves its lock"
    );
    std::fs::remove_file(dir.join("scan.json")).unwrap();
    std::fs::remove_file(&file).unwrap();
    let o = scan(&dir, &SMALL);
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(
        !dir.join("scan.lock").exists(),
        "the lock is released at the end"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resuming_refuses_every_option_that_changes_a_replica() {
    let dir = tmp("resume");
    let o = scan(&dir, &SMALL);
    assert!(o.status.success(), "{}", text(&o).1);
    let refused = |extra: &[&str], option: &str| {
        // SMALL with the options of `extra` replaced or added.
        let mut args: Vec<&str> = SMALL.to_vec();
        if let Some(i) = args.iter().position(|a| *a == extra[0]) {
            args[i + 1] = extra[1];
            args.extend_from_slice(&extra[2..]);
        } else {
            args.extend_from_slice(extra);
        }
        let o = scan(&dir, &args);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{extra:?}: {err}");
        assert!(
            err.starts_with(&format!("error: {option}:")),
            "{extra:?}: {err}"
        );
    };
    let cases: [(&[&str], &str); 5] = [
        (&["--seed", "4"], "--seed"),
        (&["--sample-every", "5"], "--sample-every"),
        (&["--tc"], "--tc"),
        (&["--backend", "dem-cpu"], "--backend"),
        (&["--seed", "2", "--tc", "1e-3"], "--tc"),
    ];
    for (extra, option) in cases {
        refused(extra, option);
    }
    // Without the stored plan (a folder of an older version) the lines alone still tell.
    std::fs::remove_file(dir.join("scan.json")).unwrap();
    refused(&["--seed", "4"], "--seed");
    refused(&["--sample-every", "5"], "--sample-every");
    // The same arguments resume (and store the plan again).
    let o = scan(&dir, &SMALL);
    assert!(
        text(&o).1.contains("4 already done, 0 to run"),
        "{}",
        text(&o).0
    );
    assert!(dir.join("scan.json").exists());
    // More replicas are an extension: with --extend they do not change a finished replica
    // (issue 24 item 9; without it, refused: `resume_is_the_same_plan_or_an_explicit_extension`).
    let mut more: Vec<&str> = SMALL.to_vec();
    more[7] = "3";
    more.push("--extend");
    let o = scan(&dir, &more);
    assert!(
        text(&o).1.contains("4 already done, 2 to run"),
        "{}",
        text(&o).0
    );

    // A line repeated with another verdict, and a line of another (e, phi) point: reported.
    let lines = lines_of(&dir);
    let mut twin: Value = serde_json::from_str(&lines[0]).unwrap();
    let flipped = !twin["cluster"]["unstable"].as_bool().unwrap();
    twin["cluster"]["unstable"] = json!(flipped);
    let mut stranger: Value = serde_json::from_str(&lines[1]).unwrap();
    stranger["e"] = json!(0.9);
    let seed = replica_seed(
        1,
        0.9,
        stranger["phi"].as_f64().unwrap(),
        stranger["l_over_d"].as_f64().unwrap(),
        stranger["replica"].as_u64().unwrap() as usize,
    );
    stranger["seed"] = json!(seed);
    let mut all = lines.join("\n");
    all.push_str(&format!("\n{twin}\n{stranger}\n"));
    std::fs::write(dir.join("replicas.jsonl"), all).unwrap();
    let o = scan(&dir, &more);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("with another verdict"), "{err}");
    assert!(err.contains("outside this call's grid"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_refuses_shards_of_different_scans_and_never_rewrites_them() {
    let (a, b, c, m) = (tmp("m-a"), tmp("m-b"), tmp("m-c"), tmp("m-out"));
    assert!(scan(&a, &[&SMALL[..], &["--shard", "0/2"]].concat())
        .status
        .success());
    assert!(scan(&b, &[&SMALL[..], &["--shard", "1/2"]].concat())
        .status
        .success());
    let mut other = SMALL.to_vec();
    other[9] = "10";
    assert!(scan(&c, &[&other[..], &["--shard", "1/2"]].concat())
        .status
        .success());
    // cpp 20 with cpp 10: refused.
    let o = merge(&[&a, &c], &m);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not shards of one scan") && err.contains("cpp"),
        "{err}"
    );
    // Another engine in the lines, without a stored plan to tell: refused too.
    let d = tmp("m-d");
    std::fs::create_dir_all(&d).unwrap();
    let relabelled: String = lines_of(&b)
        .iter()
        .map(|l| l.replace("\"engine\":\"edmd\"", "\"engine\":\"dem-cpu\"") + "\n")
        .collect();
    std::fs::write(d.join("replicas.jsonl"), relabelled).unwrap();
    let o = merge(&[&a, &d], &m);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
    assert!(text(&o).1.contains("engine"), "{}", text(&o).1);
    // Another seed: refused (the stored plans tell).
    let e = tmp("m-e");
    assert!(scan(
        &e,
        &[&SMALL[..], &["--shard", "1/2", "--seed", "7"]].concat()
    )
    .status
    .success());
    let o = merge(&[&a, &e], &m);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("seed"), "{}", text(&o).1);

    // A shard with a torn last line is read, not repaired: its file stays byte for byte.
    let shard = b.join("replicas.jsonl");
    let mut torn = std::fs::read_to_string(&shard).unwrap();
    torn.push_str("{\"e\":0.5,\"phi\"");
    std::fs::write(&shard, &torn).unwrap();
    let o = merge(&[&a, &b], &m);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("truncated or corrupt"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&shard).unwrap(),
        torn,
        "merge rewrote a shard"
    );
    assert_eq!(lines_of(&m).len(), 4);
    // The merged folder is a scan folder of the same plan: the scan resumes it with nothing to do.
    let o = scan(&m, &SMALL);
    assert!(
        text(&o).1.contains("4 already done, 0 to run"),
        "{}",
        text(&o).0
    );
    for x in [a, b, c, d, e, m] {
        let _ = std::fs::remove_dir_all(x);
    }
}

/// SMALL with the values at `changes` (index into SMALL, value) replaced, then `extra`.
fn small_with<'a>(changes: &[(usize, &'a str)], extra: &[&'a str]) -> Vec<&'a str> {
    let mut args: Vec<&str> = SMALL.to_vec();
    for &(i, v) in changes {
        args[i] = v;
    }
    args.extend_from_slice(extra);
    args
}

fn json_lines(dir: &Path) -> Vec<Value> {
    lines_of(dir)
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Issue 24 item 4: every line carries its scan's identity (`scan_seed`, `protocol`), so two
/// scans' shards are told apart when a folder has lost its scan.json, or both have.
#[test]
fn merge_tells_two_scans_apart_by_their_lines_alone() {
    let (a, b, m) = (tmp("id-a"), tmp("id-b"), tmp("id-m"));
    assert_ok(
        &scan(&a, &small_with(&[], &["--seed", "7", "--shard", "0/2"])),
        "a",
    );
    assert_ok(
        &scan(&b, &small_with(&[], &["--seed", "8", "--shard", "1/2"])),
        "b",
    );
    let plan = read_json(&a.join("scan.json"));
    let digest = plan["protocol"].as_str().unwrap().to_string();
    assert!(
        digest.len() == 16 && digest.chars().all(|c| c.is_ascii_hexdigit()),
        "{digest}"
    );
    for (dir, seed) in [(&a, 7), (&b, 8)] {
        for v in json_lines(dir) {
            assert_eq!(v["scan_seed"], json!(seed), "{v}");
            // Another seed, the same protocol: the seed is not part of the digest.
            assert_eq!(v["protocol"], json!(digest), "{v}");
            let want = replica_seed(
                seed,
                v["e"].as_f64().unwrap(),
                v["phi"].as_f64().unwrap(),
                v["l_over_d"].as_f64().unwrap(),
                v["replica"].as_u64().unwrap() as usize,
            );
            assert_eq!(v["seed"], json!(want));
        }
    }
    // The case: b without its scan.json was merged, every size complete.
    std::fs::remove_file(b.join("scan.json")).unwrap();
    assert_refused(
        &merge(&[&a, &b], &m),
        "DIR",
        "not shards of one scan: seed is 7 in one and 8 in the other",
    );
    // Neither has one: the lines still tell.
    std::fs::remove_file(a.join("scan.json")).unwrap();
    assert_refused(
        &merge(&[&a, &b], &m),
        "DIR",
        "seed is 7 in one and 8 in the other",
    );
    assert!(!m.join("replicas.jsonl").exists(), "nothing merged");
    // A line of another protocol (what another melt or queue of a build would write) likewise.
    let c = tmp("id-c");
    std::fs::create_dir_all(&c).unwrap();
    let other: String = lines_of(&a)
        .iter()
        .map(|l| l.replace(&digest, "00000000000000ff") + "\n")
        .collect();
    std::fs::write(c.join("replicas.jsonl"), other).unwrap();
    assert_refused(&merge(&[&a, &c], &m), "DIR", "protocol");
    for x in [a, b, c, m] {
        let _ = std::fs::remove_dir_all(x);
    }
}

/// Issue 24 item 9: a resume asks the folder's plan, or with `--extend` more sizes or more
/// replicas; everything else is refused before anything runs, and the report says what each
/// point holds against its plan.
#[test]
fn resume_is_the_same_plan_or_an_explicit_extension() {
    let dir = tmp("extend");
    assert_ok(&scan(&dir, &SMALL), "scan");
    let before = lines_of(&dir);
    let refused: [(Vec<&str>, &str, &str); 9] = [
        // Fewer replicas (before: `--replicas 2` on a folder of more was accepted without a word).
        (small_with(&[(7, "1")], &[]), "--replicas", "replicas = 2"),
        (
            small_with(&[(7, "1")], &["--extend"]),
            "--replicas",
            "never removes",
        ),
        // More replicas or sizes without --extend.
        (small_with(&[(7, "3")], &[]), "--replicas", "add --extend"),
        (small_with(&[(5, "5,6")], &[]), "--l-over-d", "add --extend"),
        // A size left out, another e or phi (they only warned), another kind of scan.
        (
            small_with(&[(5, "6")], &["--extend"]),
            "--l-over-d",
            "sizes = [5.0]",
        ),
        (small_with(&[(1, "0.6")], &["--extend"]), "--e", "points"),
        (small_with(&[(3, "0.1")], &[]), "--phi", "points"),
        (
            small_with(&[(5, "5,8")], &["--bisect"]),
            "--bisect",
            "a grid",
        ),
        // --extend opens the layout only, never the protocol.
        (
            small_with(&[(7, "3")], &["--extend", "--seed", "4"]),
            "--seed",
            "seed",
        ),
    ];
    for (args, option, words) in &refused {
        assert_refused(&scan(&dir, args), option, words);
    }
    assert_eq!(lines_of(&dir), before, "a refused resume ran nothing");
    assert_refused(
        &scan(&tmp("extend-new"), &small_with(&[], &["--extend"])),
        "--extend",
        "holds no scan to extend",
    );

    // Extended to 3 replicas, this shard running one of the two new ones: the point that got
    // it is complete, the other holds 2 of its 3 and says so.
    let (_, out) = assert_ok(
        &scan(
            &dir,
            &small_with(&[(7, "3")], &["--extend", "--shard", "1/2"]),
        ),
        "extend",
    );
    assert!(out.contains("2 already done, 1 to run"), "{out}");
    assert_eq!(
        read_json(&dir.join("scan.json"))["points"][0]["plan"]["replicas"],
        json!(3)
    );
    let report = read_json(&dir.join("report.json"));
    for p in report["points"].as_array().unwrap() {
        let full = p["phi"] == json!(0.15);
        assert_eq!(p["planned_replicas"], json!(3), "{p}");
        assert_eq!(p["replicas"], json!(if full { 3 } else { 2 }), "{p}");
        assert_eq!(p["complete"], json!(full), "{p}");
        assert_eq!(p["fractions"][0]["complete"], json!(full), "{p}");
    }
    // report.md says which points are incomplete, and only those.
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let said = md
        .lines()
        .find(|l| l.starts_with("Incomplete ("))
        .unwrap_or_else(|| panic!("report.md does not mark the incomplete point: {md}"));
    assert!(
        said.contains("phi = 0.1, vortex") && said.contains("phi = 0.1, cluster"),
        "{said}"
    );
    assert!(!said.contains("phi = 0.15"), "{said}");
    // The extended plan is now the folder's: the same call resumes without --extend, runs the
    // rest, and every point is complete.
    let (_, out) = assert_ok(&scan(&dir, &small_with(&[(7, "3")], &[])), "resume");
    assert!(out.contains("5 already done, 1 to run"), "{out}");
    let report = read_json(&dir.join("report.json"));
    for p in report["points"].as_array().unwrap() {
        assert_eq!(
            (&p["replicas"], &p["complete"]),
            (&json!(3), &json!(true)),
            "{p}"
        );
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(!md.contains("Incomplete ("), "{md}");
    // A new size, extended by a shard whose items are all done already: planned but not yet
    // run, it leaves both points incomplete while every size they hold is complete.
    let (_, out) = assert_ok(
        &scan(
            &dir,
            &small_with(&[(5, "5,6"), (7, "3")], &["--extend", "--shard", "0/7"]),
        ),
        "extend a size",
    );
    assert!(out.contains("2 already done, 0 to run"), "{out}");
    let report = read_json(&dir.join("report.json"));
    for p in report["points"].as_array().unwrap() {
        assert_eq!(p["complete"], json!(false), "{p}");
        assert_eq!(p["fractions"].as_array().unwrap().len(), 1, "{p}");
        assert_eq!(p["fractions"][0]["complete"], json!(true), "{p}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An "old folder" (issue 24 item 16) as the scans of 99e4dbd left it: their lines had no
/// `scan_seed` and `protocol`, their scan.json no `protocol` and `points`, every other key was
/// as now. Emulated by writing a folder with this build and stripping those keys, rather than
/// a checked-in fixture, so the fixture keeps every other key of the current lines (a fixture
/// from 99e4dbd would also lack keys added since for other reasons, and would test those too).
fn make_old(dir: &Path, keep_plan: bool) {
    let stripped: String = json_lines(dir)
        .into_iter()
        .map(|mut v| {
            let o = v.as_object_mut().unwrap();
            o.remove("scan_seed");
            o.remove("protocol");
            format!("{v}\n")
        })
        .collect();
    std::fs::write(dir.join("replicas.jsonl"), stripped).unwrap();
    let plan = dir.join("scan.json");
    if keep_plan {
        let mut p = read_json(&plan);
        let o = p.as_object_mut().unwrap();
        o.remove("protocol");
        o.remove("points");
        std::fs::write(&plan, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    } else {
        std::fs::remove_file(&plan).unwrap();
    }
}

#[test]
fn old_folders_resume_and_merge_with_their_identity_derived_or_say_how() {
    // With its scan.json: it resumes (nothing to run), the plan gains the layout and the
    // protocol, and the old lines stay as they were.
    let old = tmp("old");
    assert_ok(&scan(&old, &SMALL), "scan");
    make_old(&old, true);
    let old_lines = lines_of(&old);
    let (_, out) = assert_ok(&scan(&old, &SMALL), "resume");
    assert!(out.contains("4 already done, 0 to run"), "{out}");
    assert_eq!(lines_of(&old), old_lines);
    let plan = read_json(&old.join("scan.json"));
    assert!(
        plan["points"].is_array() && plan["protocol"].is_string(),
        "{plan}"
    );
    // Its layout is told by its lines: fewer replicas than they were planned with are refused,
    // more need --extend.
    make_old(&old, true);
    assert_refused(
        &scan(&old, &small_with(&[(7, "1")], &[])),
        "--replicas",
        "replicas = 2",
    );
    assert_refused(
        &scan(&old, &small_with(&[(7, "3")], &[])),
        "--replicas",
        "add --extend",
    );
    // Another seed is refused from the lines' replica seeds, as before.
    assert_refused(
        &scan(&old, &small_with(&[], &["--seed", "4"])),
        "--seed",
        "seed",
    );

    // Two old shards with their scan.json merge: the seed and the protocol come from it.
    let (a, b, m) = (tmp("old-a"), tmp("old-b"), tmp("old-m"));
    assert_ok(&scan(&a, &small_with(&[], &["--shard", "0/2"])), "a");
    assert_ok(&scan(&b, &small_with(&[], &["--shard", "1/2"])), "b");
    make_old(&a, true);
    make_old(&b, true);
    assert_ok(&merge(&[&a, &b], &m), "merge of old shards");
    assert_eq!(lines_of(&m).len(), 4);
    // Without scan.json, shards of seeds 1 and 2: nothing tells their scans; refused, saying
    // how to proceed.
    let (c, d, n) = (tmp("old-c"), tmp("old-d"), tmp("old-n"));
    let (sc, sd) = (
        small_with(&[], &["--shard", "0/2"]),
        small_with(&[], &["--shard", "1/2", "--seed", "2"]),
    );
    assert_ok(&scan(&c, &sc), "c");
    assert_ok(&scan(&d, &sd), "d");
    make_old(&c, false);
    make_old(&d, false);
    assert_refused(
        &merge(&[&c, &d], &n),
        "DIR",
        "states no scan seed (no scan.json, and its lines were written before they carried scan_seed): rerun each folder's own scan command",
    );
    // As it says: each folder's scan rerun (it runs nothing) records its plan, and the merge
    // then tells the two scans apart.
    for (dir, args) in [(&c, &sc), (&d, &sd)] {
        let (_, out) = assert_ok(&scan(dir, args), "rerun");
        assert!(out.contains("already done, 0 to run"), "{out}");
    }
    assert_refused(
        &merge(&[&c, &d], &n),
        "DIR",
        "seed is 1 in one and 2 in the other",
    );
    // One old folder without scan.json beside one with it: its replica seeds are checked
    // against the other's scan seed.
    make_old(&d, false);
    assert_refused(&merge(&[&c, &d], &n), "DIR", "another scan seed");
    for x in [old, a, b, m, c, d, n] {
        let _ = std::fs::remove_dir_all(x);
    }
}

#[test]
fn a_closed_stdout_pipe_ends_a_scan_quietly() {
    // `scan … | head -1`: the reader goes away after one line.
    let dir = tmp("pipe");
    let mut child = bin()
        .arg("scan")
        .args(SMALL)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(!first.is_empty());
    // stdout is dropped (closed) here; the scan goes on to print its table into the closed pipe.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
    assert!(
        dir.join("report.json").exists(),
        "the results are written before the table"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
