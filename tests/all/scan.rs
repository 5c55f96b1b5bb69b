//! `granhcs-gpu scan` and `merge`: brackets on synthetic replicas, Clopper–Pearson values, seeds,
//! resume after a kill or a truncated line, shards merged against an unsharded scan, the
//! report.json contract (DESIGN §6), and bad input refused with exit code 2.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use granhcs_gpu::scan::brackets::{bracket, clopper_pearson, Mode, Replica, Status};
use granhcs_gpu::scan::grid::{replica_seed, shard_of, work_list, Shard};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granhcs-gpu"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("granhcs-scan-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn rec(l: f64, replica: usize, unstable: bool, collapsed: bool) -> Replica {
    Replica {
        e: 0.25,
        phi: 0.1,
        l_over_d: l,
        replica,
        collapsed,
        cpp_reached: if collapsed { 100.0 } else { 400.0 },
        cpp_target: 400.0,
        vortex: Some(unstable),
        cluster: Some(false),
        planned: None,
    }
}

fn brk(records: &[Replica]) -> granhcs_gpu::scan::brackets::Bracket {
    let refs: Vec<&Replica> = records.iter().collect();
    bracket(0.25, 0.1, Mode::Vortex, &refs)
}

#[test]
fn brackets_bracketed_inconsistent_not_bracketed_excluded() {
    // 10 stable at 8 and 10, one unstable at 12 and at 14.
    let mut r = Vec::new();
    for k in 0..10 {
        r.push(rec(8.0, k, false, false));
        r.push(rec(10.0, k, false, false));
        r.push(rec(12.0, k, k == 3, false));
        r.push(rec(14.0, k, k < 5, false));
    }
    let b = brk(&r);
    assert_eq!(b.status, Status::Bracketed);
    assert_eq!(
        (b.lower, b.upper, b.critical),
        (Some(10.0), Some(12.0), Some(11.0))
    );
    assert_eq!(b.replicas, 10);
    assert_eq!(b.runs, 40);
    assert_eq!(b.fractions[3].unstable, 5);
    assert_eq!(b.fractions[3].of, 10);

    // A stable size above an unstable one: inconsistent, never averaged.
    let mut r = Vec::new();
    for k in 0..10 {
        r.push(rec(8.0, k, k == 0, false));
        r.push(rec(10.0, k, false, false));
    }
    let b = brk(&r);
    assert_eq!(b.status, Status::Inconsistent);
    assert_eq!(
        (b.lower, b.upper, b.critical),
        (Some(10.0), Some(8.0), None)
    );

    // Only stable sizes.
    let r: Vec<Replica> = (0..5).map(|k| rec(8.0, k, false, false)).collect();
    let b = brk(&r);
    assert_eq!(b.status, Status::NotBracketed);
    assert_eq!((b.lower, b.upper), (Some(8.0), None));

    // 85% rule: 2 of 10 collapsed (80% reached) excludes the size; 1 of 10 (90%) does not.
    let mut r: Vec<Replica> = (0..10).map(|k| rec(8.0, k, false, k < 2)).collect();
    assert_eq!(brk(&r).status, Status::Excluded);
    assert!(brk(&r).fractions[0].excluded);
    r.extend((0..10).map(|k| rec(10.0, k, k == 9, k == 0)));
    let b = brk(&r);
    // The excluded size 8 does not count: only 10 (unstable) remains.
    assert_eq!(b.status, Status::NotBracketed);
    assert_eq!((b.lower, b.upper), (None, Some(10.0)));
    assert_eq!(b.fractions[1].of, 9);
    // An excluded unstable size does not make a bracket inconsistent.
    let mut r: Vec<Replica> = (0..10).map(|k| rec(8.0, k, true, k < 5)).collect();
    r.extend((0..10).map(|k| rec(10.0, k, false, false)));
    r.extend((0..10).map(|k| rec(12.0, k, k == 1, false)));
    let b = brk(&r);
    assert_eq!(b.status, Status::Bracketed);
    assert_eq!(b.critical, Some(11.0));
}

#[test]
fn clopper_pearson_known_values() {
    let cases = [
        (0, 50, 0.0, 0.0711),
        (1, 50, 0.00051, 0.1065),
        (25, 50, 0.3553, 0.6447),
        (50, 50, 0.9289, 1.0),
        (3, 10, 0.0667, 0.6525),
    ];
    for (k, n, lo, hi) in cases {
        let (a, b) = clopper_pearson(k, n, 0.05);
        assert!((a - lo).abs() < 1e-4, "{k}/{n}: lower {a} vs {lo}");
        assert!((b - hi).abs() < 1e-4, "{k}/{n}: upper {b} vs {hi}");
    }
    assert_eq!(clopper_pearson(0, 0, 0.05), (0.0, 1.0));
}

#[test]
fn seeds_are_deterministic_distinct_and_shards_partition() {
    let a = work_list(&[0.25, 0.4], &[0.05, 0.1], &[8.0, 10.0], 50, 7);
    let b = work_list(&[0.25, 0.4], &[0.05, 0.1], &[8.0, 10.0], 50, 7);
    assert_eq!(a, b);
    let mut seeds: Vec<u64> = a.iter().map(|w| w.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds.len(), a.len());
    // A seed depends on its point only, not on the rest of the grid.
    let c = work_list(&[0.4], &[0.1], &[10.0], 50, 7);
    assert_eq!(c[3].seed, replica_seed(7, 0.4, 0.1, 10.0, 3));
    assert!(a.iter().any(|w| w.seed == c[3].seed));
    assert_ne!(replica_seed(8, 0.4, 0.1, 10.0, 3), c[3].seed);
    let s0 = shard_of(a.clone(), Shard::parse("0/3").unwrap());
    let s1 = shard_of(a.clone(), Shard::parse("1/3").unwrap());
    let s2 = shard_of(a.clone(), Shard::parse("2/3").unwrap());
    assert_eq!(s0.len() + s1.len() + s2.len(), a.len());
    for bad in ["3/2", "2/2", "1", "a/2", "0/0", "-1/2"] {
        assert_eq!(Shard::parse(bad).unwrap_err().option, "--shard", "{bad}");
    }
}

const GRID: [&str; 10] = [
    "--e",
    "0.25",
    "--phi",
    "0.1,0.15",
    "--l-over-d",
    "5,6",
    "--replicas",
    "3",
    "--cpp",
    "40",
];

fn scan(out: &Path, extra: &[&str]) -> std::process::Output {
    let o = bin()
        .arg("scan")
        .args(GRID)
        .args(["--jobs", "2", "--seed", "3"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "scan failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The replicas of a scan folder by key, without the wall-clock fields.
fn replicas(dir: &Path) -> BTreeMap<String, Value> {
    let text = std::fs::read_to_string(dir.join("replicas.jsonl")).unwrap();
    let mut m = BTreeMap::new();
    for line in text.lines() {
        let mut v: Value = serde_json::from_str(line).unwrap();
        let o = v.as_object_mut().unwrap();
        for k in ["wall_s", "timing", "collisions_per_s"] {
            o.remove(k);
        }
        let key = format!("{}/{}/{}/{}", v["e"], v["phi"], v["l_over_d"], v["replica"]);
        assert!(m.insert(key, v).is_none(), "a replica appears twice");
    }
    m
}

fn report(dir: &Path) -> Value {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    v["points"].clone()
}

#[test]
fn resume_after_truncation_and_kill_equals_an_uninterrupted_scan() {
    let full = tmp("full");
    scan(&full, &[]);
    let want = replicas(&full);
    assert_eq!(want.len(), 12);
    let text = std::fs::read_to_string(full.join("replicas.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();

    // Truncated mid-way, the last line cut in half (the machine died mid-write).
    let cut = tmp("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let mut partial = lines[..5].join("\n");
    partial.push('\n');
    partial.push_str(&lines[5][..lines[5].len() / 2]);
    std::fs::write(cut.join("replicas.jsonl"), partial).unwrap();
    let o = scan(&cut, &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("5 already done"), "{stdout}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("truncated or corrupt"),
        "the repair is reported"
    );
    assert_eq!(replicas(&cut), want);
    assert_eq!(report(&cut), report(&full));
    // Run again: nothing left to do, nothing duplicated.
    let o = scan(&cut, &[]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 to run"));
    assert_eq!(replicas(&cut), want);

    // A corrupt line before the last is an error, not silently skipped.
    let bad = tmp("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(
        bad.join("replicas.jsonl"),
        format!("{}\n{{oops\n{}\n", lines[0], lines[1]),
    )
    .unwrap();
    let o = bin()
        .arg("scan")
        .args(GRID)
        .arg("--out")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 2"));

    // Killed while running (longer replicas so that the kill lands mid-scan).
    let killed = tmp("killed");
    let longer = ["--cpp", "400", "--jobs", "1"];
    let mut child = bin()
        .arg("scan")
        .args(&GRID[..8])
        .args(longer)
        .args(["--seed", "3", "--out"])
        .arg(&killed)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let file = killed.join("replicas.jsonl");
    let start = std::time::Instant::now();
    while start.elapsed().as_secs() < 20 {
        let n = std::fs::read_to_string(&file).map_or(0, |t| t.lines().count());
        if n >= 2 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
    let o = bin()
        .arg("scan")
        .args(&GRID[..8])
        .args(longer)
        .args(["--seed", "3", "--out"])
        .arg(&killed)
        .output()
        .unwrap();
    assert!(o.status.success());
    let reference = tmp("reference");
    let o2 = bin()
        .arg("scan")
        .args(&GRID[..8])
        .args(longer)
        .args(["--seed", "3", "--out"])
        .arg(&reference)
        .output()
        .unwrap();
    assert!(o2.status.success());
    assert_eq!(replicas(&killed), replicas(&reference));
    assert_eq!(report(&killed), report(&reference));
    for d in [full, cut, bad, killed, reference] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn shards_merged_equal_the_unsharded_scan_and_report_has_the_contract() {
    let full = tmp("unsharded");
    let o = scan(&full, &[]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("| e | phi | mode |"));
    let (a, b, m) = (tmp("shard0"), tmp("shard1"), tmp("merged"));
    scan(&a, &["--shard", "0/2"]);
    scan(&b, &["--shard", "1/2"]);
    assert_eq!(replicas(&a).len() + replicas(&b).len(), 12);
    // Merging a shard twice does not duplicate it.
    let o = bin()
        .arg("merge")
        .arg(&a)
        .arg(&b)
        .arg(&a)
        .arg("--out")
        .arg(&m)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(replicas(&m), replicas(&full));
    assert_eq!(report(&m), report(&full));
    assert!(m.join("critical.svg").is_file());

    let points = report(&full);
    let points = points.as_array().unwrap();
    assert_eq!(points.len(), 4, "2 phi × 2 modes");
    for p in points {
        for k in [
            "e",
            "phi",
            "mode",
            "lower",
            "upper",
            "critical",
            "status",
            "fractions",
            "theory",
            "replicas",
            "runs",
            "excluded",
        ] {
            assert!(p.get(k).is_some(), "report point lacks '{k}'");
        }
        assert!(["vortex", "cluster"].contains(&p["mode"].as_str().unwrap()));
        assert!(p["theory"]["standard"].is_number());
        assert!(p["theory"]["modified"].is_number());
        assert_eq!(p["replicas"], 3);
        assert_eq!(p["runs"], 6);
        for f in p["fractions"].as_array().unwrap() {
            for k in ["l_over_d", "unstable", "of", "ci95"] {
                assert!(f.get(k).is_some(), "fraction lacks '{k}'");
            }
            assert_eq!(f["ci95"].as_array().unwrap().len(), 2);
        }
    }
    let line = replicas(&full).into_values().next().unwrap();
    for k in [
        "e",
        "phi",
        "l_over_d",
        "replica",
        "seed",
        "engine",
        "collapsed",
        "cpp_reached",
        "vortex",
        "cluster",
    ] {
        assert!(line.get(k).is_some(), "replica line lacks '{k}'");
    }
    for d in [full, a, b, m] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_scan_input_is_refused_with_one_line_and_exit_2() {
    let out = tmp("never");
    let cases: [(&[&str], &str); 9] = [
        (&["--replicas", "0"], "--replicas"),
        (&["--shard", "3/2"], "--shard"),
        (&["--shard", "1-2"], "--shard"),
        (&["--l-over-d", "2,5"], "--l-over-d"),
        (&["--l-over-d", ""], "--l-over-d"),
        (&["--e", "1.5"], "--e"),
        (&["--phi", "0.6"], "--phi"),
        (
            &["--l-over-d", "5:104:1", "--replicas", "20000"],
            "--replicas",
        ),
        (&["--cpp", "0"], "--cpp"),
    ];
    for (args, option) in cases {
        let o = bin()
            .arg("scan")
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(option), "{args:?}: {err}");
    }
    assert!(!out.exists(), "nothing is written on bad input");
    let o = bin()
        .args(["scan", "--out", "/nonexistent-parent/x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
    let o = bin()
        .args(["merge", "/nonexistent-dir", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn presets_cover_the_theory_values_and_exclude_explicit_grids() {
    use granhcs_gpu::scan::grid::Preset;
    use granhcs_gpu::theory::{evaluate, Sonine};
    let fig3 = Preset::PaperFig3.points();
    assert_eq!(fig3.len(), 6, "e = 0.25, 0.4 × phi = 0.05, 0.10, 0.15");
    let fig4 = Preset::PaperFig4.points();
    assert_eq!(fig4.len(), 3);
    for (e, phi, sizes) in &fig4 {
        for s in [Sonine::Standard, Sonine::Modified] {
            let c = evaluate(*e, *phi, s);
            for l in [c.l_vortex.unwrap(), c.l_cluster.unwrap()] {
                assert!(sizes[0] < l && l < *sizes.last().unwrap(), "{e} {phi}: {l}");
            }
        }
    }
    let o = bin()
        .args(["scan", "--preset", "paper-fig4", "--e", "0.3", "--out"])
        .arg(tmp("preset"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--preset"));
}

#[test]
fn dem_cpu_scan_lines_carry_the_dem_options_and_resume() {
    // Tiny boxes (N = 24 and 41 at phi = 0.1) and a soft, coarse contact so that it takes
    // a fraction of a second; the contract, not the physics, is under test here.
    let out = tmp("dem-cpu");
    let args = [
        "scan",
        "--e",
        "0.25",
        "--phi",
        "0.1",
        "--l-over-d",
        "5,6",
        "--replicas",
        "2",
        "--cpp",
        "20",
        "--backend",
        "dem-cpu",
        "--softness",
        "0.05",
        "--steps-per-contact",
        "10",
        "--precision",
        "f32",
        "--jobs",
        "2",
        "--out",
    ];
    let o = bin().args(args).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines = replicas(&out);
    assert_eq!(lines.len(), 4);
    for v in lines.values() {
        assert_eq!(v["engine"], "dem-cpu");
        assert_eq!(v["softness"], 0.05);
        assert_eq!(v["steps_per_contact"], 10.0);
        assert_eq!(v["precision"], "f32");
        assert_eq!(v["plan"]["replicas"], 2);
        assert!(v["growth"].get("vortex").is_some() && v["growth"].get("cluster").is_some());
        assert!(v["cpp_reached"].as_f64().unwrap() >= 20.0);
    }
    // Same seeds as edmd's scan of the same grid (seeds depend on the point only).
    let o = bin().args(args).arg(&out).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 to run"));
    assert_eq!(replicas(&out), lines);
    // Options of the other engine are refused before any run.
    for (bad, option) in [
        (
            &["--backend", "edmd", "--softness", "0.01"][..],
            "--softness",
        ),
        (&["--backend", "dem-cpu", "--tc", "1e-4"][..], "--tc"),
        (
            &["--backend", "dem-cpu", "--softness", "2"][..],
            "--softness",
        ),
        (&["--backend", "dem-cpu", "--adapter", "x"][..], "--adapter"),
    ] {
        let never = tmp("dem-never");
        let o = bin()
            .arg("scan")
            .args(bad)
            .arg("--out")
            .arg(&never)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {err}");
        assert!(err.contains(option), "{bad:?}: {err}");
        assert!(!never.exists());
    }
    let _ = std::fs::remove_dir_all(out);
}
