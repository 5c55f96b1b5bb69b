//! `granhcs-gpu scan` and `merge`: brackets on synthetic replicas, Clopper–Pearson values, seeds,
//! resume after a kill or a truncated line, shards merged against an unsharded scan, the
//! report.json contract (docs/output-contract.md), and bad input refused with exit code 2.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use granhcs_gpu::scan::brackets::{bracket, Mode, Replica, Status};
use granhcs_gpu::scan::grid::{replica_seed, shard_of, work_list, Shard};
use granhcs_gpu::scan::line::StoredLine;
use granhcs_gpu::stats::clopper_pearson;
use serde_json::{json, Value};

use crate::common::read_json;

use crate::common::bin;

/// A fresh scratch folder of this module ([`crate::common::scratch`]).
fn tmp(name: &str) -> PathBuf {
    crate::common::scratch(&format!("scan-{name}"))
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

/// Issue 24 item 9: after `--extend` raised R from 4 to 8, a size whose lines all predate it
/// holds 4 of 8 and is incomplete (no lower bound), though its own lines planned 4.
#[test]
fn a_size_with_fewer_replicas_than_its_point_planned_is_incomplete() {
    let planned = |l: f64, k: usize, r: usize| Replica {
        planned: Some(r),
        ..rec(l, k, false, false)
    };
    let mut records: Vec<Replica> = (0..4).map(|k| planned(10.0, k, 4)).collect();
    records.extend((0..8).map(|k| planned(12.0, k, 8)));
    records.push(Replica {
        vortex: Some(true),
        ..planned(14.0, 0, 8)
    });
    records.extend((1..8).map(|k| planned(14.0, k, 8)));
    let b = brk(&records);
    let complete: Vec<(f64, bool)> = b
        .fractions
        .iter()
        .map(|f| (f.l_over_d, f.complete))
        .collect();
    assert_eq!(complete, [(10.0, false), (12.0, true), (14.0, true)]);
    assert_eq!((b.replicas, b.planned), (8, 8));
    assert_eq!((b.bounds.lower, b.bounds.upper), (Some(12.0), Some(14.0)));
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
        (b.bounds.lower, b.bounds.upper, b.bounds.critical),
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
        (b.bounds.lower, b.bounds.upper, b.bounds.critical),
        (Some(10.0), Some(8.0), None)
    );

    // Only stable sizes.
    let r: Vec<Replica> = (0..5).map(|k| rec(8.0, k, false, false)).collect();
    let b = brk(&r);
    assert_eq!(b.status, Status::NotBracketed);
    assert_eq!((b.bounds.lower, b.bounds.upper), (Some(8.0), None));

    // 85% rule: 2 of 10 collapsed (80% reached) excludes the size; 1 of 10 (90%) does not.
    let mut r: Vec<Replica> = (0..10).map(|k| rec(8.0, k, false, k < 2)).collect();
    assert_eq!(brk(&r).status, Status::Excluded);
    assert!(brk(&r).fractions[0].excluded);
    r.extend((0..10).map(|k| rec(10.0, k, k == 9, k == 0)));
    let b = brk(&r);
    // The excluded size 8 does not count: only 10 (unstable) remains.
    assert_eq!(b.status, Status::NotBracketed);
    assert_eq!((b.bounds.lower, b.bounds.upper), (None, Some(10.0)));
    assert_eq!(b.fractions[1].of, 9);
    // An excluded unstable size does not make a bracket inconsistent.
    let mut r: Vec<Replica> = (0..10).map(|k| rec(8.0, k, true, k < 5)).collect();
    r.extend((0..10).map(|k| rec(10.0, k, false, false)));
    r.extend((0..10).map(|k| rec(12.0, k, k == 1, false)));
    let b = brk(&r);
    assert_eq!(b.status, Status::Bracketed);
    assert_eq!(b.bounds.critical, Some(11.0));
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

/// `scan` with the pieces of `args` in order and `--out out`, asserted to succeed.
fn scan_ok(out: &Path, args: &[&[&str]]) -> std::process::Output {
    let o = bin()
        .arg("scan")
        .args(args.concat())
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    crate::common::assert_ok(&o, "scan");
    o
}

fn scan(out: &Path, extra: &[&str]) -> std::process::Output {
    scan_ok(out, &[&GRID, &["--jobs", "2", "--seed", "3"], extra])
}

/// The replicas of a scan folder by key, without the wall-clock fields.
fn replicas(dir: &Path) -> BTreeMap<String, Value> {
    crate::common::replica_lines(dir)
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
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("5 already done"), "{stderr}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("truncated or corrupt"),
        "the repair is reported"
    );
    assert_eq!(replicas(&cut), want);
    assert_eq!(report(&cut), report(&full));
    // Run again: nothing left to do, nothing duplicated.
    let o = scan(&cut, &[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 to run"));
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
    let mut child = crate::common::spawn_quiet(
        bin()
            .arg("scan")
            .args(&GRID[..8])
            .args(longer)
            .args(["--seed", "3", "--out"])
            .arg(&killed),
    );
    crate::common::wait_for_lines(&killed.join("replicas.jsonl"), 2, 20, 2);
    let _ = child.kill();
    let _ = child.wait();
    let resumed: [&[&str]; 3] = [&GRID[..8], &longer, &["--seed", "3"]];
    scan_ok(&killed, &resumed);
    let reference = tmp("reference");
    scan_ok(&reference, &resumed);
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
    let o = crate::common::folders_into("merge", &[&a, &b, &a], &m);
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
    for k in crate::common::REPLICA_LINE_KEYS {
        assert!(line.get(k).is_some(), "replica line lacks '{k}'");
    }
    for d in [full, a, b, m] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_scan_input_is_refused_with_one_line_and_exit_2() {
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
        crate::common::assert_refused_before_out("scan", args, option, "scan-never");
    }
    let o = bin()
        .args(["scan", "--out", "/nonexistent-parent/x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
    let o = bin()
        .args(["merge", "/nonexistent-dir", "--out"])
        .arg(tmp("never"))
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
    // Both figures: Fig. 4's e = 0.25 points (shared by Fig. 3) and Fig. 3's e = 0.4 ones; the
    // bisection is steered by the modes each figure shows.
    let figs = Preset::PaperFigs.points();
    let mut expected: Vec<_> = fig4.clone();
    expected.extend(fig3.iter().filter(|p| p.0 == 0.4).cloned());
    assert_eq!(figs, expected);
    assert_eq!(Preset::PaperFigs.steering(0.25), [true, true]);
    assert_eq!(Preset::PaperFigs.steering(0.4), [false, true]);
    assert_eq!(Preset::PaperFig3.steering(0.25), [false, true]);
    assert_eq!(Preset::PaperFig4.steering(0.25), [true, true]);
    let o = bin()
        .args(["scan", "--preset", "paper-fig4", "--e", "0.3", "--out"])
        .arg(tmp("preset"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--preset"));
}

/// A tiny dem scan's arguments, `scan` first and `--out` last (the folder follows): e = 0.25,
/// φ = 0.1, the sizes `l_over_d`, 2 replicas of 20 cpp on `backend` with a soft, coarse contact
/// (ε = 0.05, S = 10), then `extra`. Tiny boxes (N = 24 at L/d = 5, 41 at 6) so that a replica
/// takes a fraction of a second; the contract, not the physics, is under test with it.
fn tiny_dem_scan<'a>(backend: &'a str, l_over_d: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let scan = [
        "scan",
        "--e",
        "0.25",
        "--phi",
        "0.1",
        "--l-over-d",
        l_over_d,
        "--replicas",
        "2",
        "--cpp",
        "20",
        "--backend",
        backend,
        "--softness",
        "0.05",
        "--steps-per-contact",
        "10",
    ];
    [&scan[..], extra, &["--out"]].concat()
}

#[test]
fn dem_cpu_scan_lines_carry_the_dem_options_and_resume() {
    // L/d = 5 and 6: N = 24 and 41 ([`tiny_dem_scan`]).
    let out = tmp("dem-cpu");
    let args = tiny_dem_scan("dem-cpu", "5,6", &["--precision", "f32", "--jobs", "2"]);
    let o = bin().args(&args).arg(&out).output().unwrap();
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
        // The digest a line states is the one its own keys imply (issue 24 item 16: how a
        // line written before `protocol` existed is checked) and the one scan.json states.
        let line = StoredLine::parse(&v.to_string()).unwrap();
        let implied = granhcs_gpu::scan::identity::Protocol::of_line(&line).unwrap();
        assert_eq!(v["protocol"], json!(implied.digest()));
        assert_eq!(v["protocol"], read_json(&out.join("scan.json"))["protocol"]);
    }
    // Same seeds as edmd's scan of the same grid (seeds depend on the point only).
    let o = bin().args(&args).arg(&out).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 to run"));
    assert_eq!(replicas(&out), lines);
    // Resuming with other physics (run length, contact) is refused, naming the option, and the
    // folder is left as it was: pooling two run lengths in one bracket would be silent.
    for (i, option, value) in [(10, "--cpp", "30"), (16, "--steps-per-contact", "12")] {
        let mut other = args.clone();
        assert_eq!(other[i - 1], option);
        other[i] = value;
        let o = bin().args(other).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{option}: {err}");
        assert!(err.contains(option) && err.contains("resume"), "{err}");
        assert_eq!(replicas(&out), lines);
    }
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
        crate::common::assert_refused_before_out("scan", bad, option, "scan-dem-never");
    }
    let _ = std::fs::remove_dir_all(out);
}

/// A synthetic engine for the bisection: replica r at size L is vortex-unstable iff
/// L ≥ 12.3 + δ_r and cluster-unstable iff L ≥ 16.6 + δ'_r, with δ in [0, 2) hashed from r, and
/// (for `collapse`) replica 7 collapses everywhere. Unstable sets grow with L, as in the HCS.
fn oracle(l: f64, r: usize, collapse: bool) -> granhcs_gpu::scan::bisect::Outcome {
    let h = |salt: u64| {
        let x = replica_seed(salt, 0.0, 0.0, 0.0, r);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0
    };
    granhcs_gpu::scan::bisect::Outcome {
        reached: !(collapse && r == 7),
        vortex: l >= 12.3 + h(1),
        cluster: l >= 16.6 + h(2),
    }
}

fn oracle_record(l: f64, r: usize, planned: usize) -> Replica {
    let o = oracle(l, r, false);
    Replica {
        e: 0.25,
        phi: 0.1,
        l_over_d: l,
        replica: r,
        collapsed: !o.reached,
        cpp_reached: 400.0,
        cpp_target: 400.0,
        vortex: Some(o.vortex),
        cluster: Some(o.cluster),
        planned: Some(planned),
    }
}

type Done = std::collections::HashMap<
    u64,
    std::collections::HashMap<usize, granhcs_gpu::scan::bisect::Outcome>,
>;

/// Drive `replay` to the end from `done`, returning the finished replicas in the order run.
fn drive(
    settings: &granhcs_gpu::scan::bisect::Settings,
    done: &mut Done,
    order: &mut Vec<(f64, usize)>,
) -> Vec<f64> {
    use granhcs_gpu::scan::bisect::{replay, Step};
    loop {
        match replay(0.25, 0.1, (8.0, 24.0), settings, done) {
            Step::Done(sizes) => return sizes,
            Step::Pending(items) => {
                assert!(!items.is_empty());
                for w in items {
                    assert_eq!(
                        w.seed,
                        replica_seed(settings.seed, 0.25, 0.1, w.l_over_d, w.replica)
                    );
                    done.entry(w.l_over_d.to_bits())
                        .or_default()
                        .insert(w.replica, oracle(w.l_over_d, w.replica, false));
                    order.push((w.l_over_d, w.replica));
                }
            }
        }
    }
}

/// Replicas per size of the bisection tests' oracle.
const ORACLE_R: usize = 10;

/// The paper's way for the oracle: every whole diameter from 8 to 24, [`ORACLE_R`] replicas each,
/// as (L/d, replica).
fn oracle_grid() -> Vec<(f64, usize)> {
    (8..=24)
        .flat_map(|l| (0..ORACLE_R).map(move |r| (f64::from(l), r)))
        .collect()
}

/// The brackets of both modes (status, lower, upper) that the report computes from the oracle's
/// replicas at `runs`, (L/d, replica) pairs each planned for [`ORACLE_R`].
fn oracle_brackets(runs: &[(f64, usize)]) -> [(Status, Option<f64>, Option<f64>); 2] {
    let recs: Vec<Replica> = runs
        .iter()
        .map(|&(l, r)| oracle_record(l, r, ORACLE_R))
        .collect();
    let refs: Vec<&Replica> = recs.iter().collect();
    Mode::BOTH.map(|m| {
        let b = bracket(0.25, 0.1, m, &refs);
        (b.status, b.bounds.lower, b.bounds.upper)
    })
}

#[test]
fn bisection_finds_the_full_grid_bracket_resumes_and_saves_runs() {
    use granhcs_gpu::scan::bisect::{Settings, Tolerance};
    const R: usize = ORACLE_R;
    let grid = oracle_grid();
    let want = oracle_brackets(&grid);
    assert!(want.iter().all(|w| w.0 == Status::Bracketed), "{want:?}");
    for (early_stop, chunk) in [(false, 1), (true, 1), (true, 3)] {
        let s = Settings {
            replicas: R,
            tolerance: Tolerance::Absolute(1.0),
            early_stop,
            chunk,
            seed: 5,
            min_size: 3.0,
            steering: [true, true],
        };
        let mut done = Done::new();
        let mut order = Vec::new();
        let sizes = drive(&s, &mut done, &mut order);
        // The brackets the report computes from the bisection's replicas equal the grid's.
        let got = oracle_brackets(&order);
        assert_eq!(
            got, want,
            "early stop {early_stop}, chunk {chunk}: sizes {sizes:?}"
        );
        assert!(
            order.len() < grid.len() * 6 / 10,
            "{} runs against the grid's {}: sizes {sizes:?}",
            order.len(),
            grid.len()
        );
        // Early stopping runs fewer replicas, and the chunk (--jobs) never changes the sizes.
        if early_stop {
            let mut d1 = Done::new();
            let sizes1 = drive(&Settings { chunk: 1, ..s }, &mut d1, &mut Vec::new());
            assert_eq!(sizes, sizes1);
            let mut without = Vec::new();
            drive(
                &Settings {
                    early_stop: false,
                    ..s
                },
                &mut Done::new(),
                &mut without,
            );
            assert!(
                order.len() < without.len() * 6 / 10,
                "early stop: {} runs, without: {}",
                order.len(),
                without.len()
            );
        }
        // Killed after k finished replicas and resumed: the same replicas, the same sizes.
        for k in [1, 7, order.len() / 2, order.len() - 1] {
            let mut part = Done::new();
            for &(l, r) in &order[..k] {
                part.entry(l.to_bits())
                    .or_default()
                    .insert(r, oracle(l, r, false));
            }
            let mut rest = Vec::new();
            let again = drive(&s, &mut part, &mut rest);
            assert_eq!(again, sizes, "resumed after {k}");
            let mut all: Vec<(f64, usize)> = order[..k].to_vec();
            all.extend(rest);
            let mut a = all.clone();
            let mut b = order.clone();
            a.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            b.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            assert_eq!(a, b, "resumed after {k}");
        }
    }
    // With early stopping the tolerance is honoured: both final brackets at most 1 d wide.
    for w in &want {
        assert!(w.2.unwrap() - w.1.unwrap() <= 1.0 + 1e-9);
    }
}

/// `Settings::steering`: steered by one mode, the bisection finds that mode's full-grid bracket
/// with fewer runs than when both steer, and never visits a size only the other mode asks for;
/// the other mode's bracket from the same replicas still holds the grid's (it is wider or equal).
#[test]
fn bisection_steered_by_one_mode_finds_its_bracket_with_fewer_runs() {
    use granhcs_gpu::scan::bisect::{Settings, Tolerance};
    const R: usize = ORACLE_R;
    let want = oracle_brackets(&oracle_grid());
    let both = Settings {
        replicas: R,
        tolerance: Tolerance::Absolute(1.0),
        early_stop: false,
        chunk: 1,
        seed: 5,
        min_size: 3.0,
        steering: [true, true],
    };
    let mut all_runs = Vec::new();
    drive(&both, &mut Done::new(), &mut all_runs);
    for (k, steering) in [(0, [true, false]), (1, [false, true])] {
        let mut order = Vec::new();
        let sizes = drive(&Settings { steering, ..both }, &mut Done::new(), &mut order);
        let got = oracle_brackets(&order);
        assert_eq!(got[k], want[k], "steered by {steering:?}: sizes {sizes:?}");
        assert!(
            order.len() < all_runs.len(),
            "steered by {steering:?}: {} runs, both modes: {}",
            order.len(),
            all_runs.len()
        );
        // The other mode: whatever it has is a true (if wider) bracket of the grid's.
        if let (_, Some(lo), Some(up)) = got[1 - k] {
            assert!(lo <= want[1 - k].1.unwrap() && up >= want[1 - k].2.unwrap());
        }
    }
}

const BISECT: [&str; 12] = [
    "--e",
    "0.25",
    "--phi",
    "0.1,0.15",
    "--l-over-d",
    "4,9",
    "--bisect",
    "--replicas",
    "2",
    "--cpp",
    "40",
    "--jobs",
];

fn bisect_scan(out: &Path, extra: &[&str]) -> std::process::Output {
    scan_ok(out, &[&BISECT, &["1", "--seed", "3"], extra])
}

#[test]
fn bisecting_scan_resumes_shards_over_points_and_reports_the_saving() {
    let full = tmp("bisect-full");
    bisect_scan(&full, &[]);
    let want = replicas(&full);
    let text = std::fs::read_to_string(full.join("replicas.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines.len() >= 8,
        "both ends of both points: {}",
        lines.len()
    );
    // Killed after k replicas (the file holds the first k lines): resumed, it ends the same.
    for k in [1, 5, lines.len() - 1] {
        let cut = tmp(&format!("bisect-cut{k}"));
        std::fs::create_dir_all(&cut).unwrap();
        std::fs::write(cut.join("replicas.jsonl"), lines[..k].join("\n") + "\n").unwrap();
        bisect_scan(&cut, &[]);
        assert_eq!(replicas(&cut), want, "resumed after {k} lines");
        assert_eq!(report(&cut), report(&full));
        let _ = std::fs::remove_dir_all(cut);
    }
    // Shards over (e, phi) points, merged, equal the unsharded scan.
    let (a, b, m) = (tmp("bisect-s0"), tmp("bisect-s1"), tmp("bisect-m"));
    bisect_scan(&a, &["--shard", "0/2"]);
    bisect_scan(&b, &["--shard", "1/2"]);
    let phis = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = replicas(d).values().map(|x| x["phi"].to_string()).collect();
        v.dedup();
        v
    };
    assert_eq!(
        phis(&a),
        vec!["0.1".to_string()],
        "shard 0 holds point 0 only"
    );
    // More shards than points: an empty shard still leaves a replicas.jsonl to merge.
    let c = tmp("bisect-s2");
    bisect_scan(&c, &["--shard", "2/3"]);
    assert_eq!(
        std::fs::read_to_string(c.join("replicas.jsonl")).unwrap(),
        ""
    );
    let o = crate::common::folders_into("merge", &[&a, &b, &c], &m);
    assert!(o.status.success());
    assert_eq!(replicas(&m), want);
    assert_eq!(report(&m), report(&full));
    // The saving against the full grid at the tolerance's spacing (4..9 by 1: 6 sizes × 2).
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("report.json")).unwrap()).unwrap();
    let bis = &r["bisection"];
    assert_eq!(bis["points"].as_array().unwrap().len(), 2);
    assert_eq!(bis["points"][0]["full_grid_runs"], 12);
    assert_eq!(
        bis["runs"].as_u64().unwrap() as usize,
        want.len(),
        "every run counted"
    );
    assert_eq!(
        bis["saved"].as_i64().unwrap(),
        bis["full_grid_runs"].as_i64().unwrap() - want.len() as i64
    );
    assert!(std::fs::read_to_string(full.join("report.md"))
        .unwrap()
        .contains("Bisection:"));
    // The figures: per mode, SVG and PNG, non-trivial, with the engine and R in the caption.
    for mode in ["vortex", "cluster"] {
        for kind in ["critical", "growth"] {
            let svg = std::fs::read_to_string(full.join(format!("{kind}-{mode}.svg"))).unwrap();
            assert!(
                svg.contains("<svg") && svg.len() > 5_000,
                "{kind}-{mode}.svg"
            );
            assert!(svg.contains("edmd, R = 2"), "{kind}-{mode}.svg caption");
            let png = std::fs::read(full.join(format!("{kind}-{mode}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{kind}-{mode}.png");
            assert!(
                png.len() > 10_000,
                "{kind}-{mode}.png is {} bytes",
                png.len()
            );
        }
    }
    assert!(full.join("critical.svg").is_file());
    // Bad bisection input: one line, exit 2, nothing written.
    for (bad, option) in [
        (&["--bisect", "--l-over-d", "5,6,7"][..], "--l-over-d"),
        (&["--bisect", "--l-over-d", "9,5"][..], "--l-over-d"),
        (&["--bisect", "--tolerance", "0"][..], "--tolerance"),
        (&["--bisect", "--tolerance", "150%"][..], "--tolerance"),
        (&["--tolerance", "1"][..], "--tolerance"),
        (&["--early-stop", "on"][..], "--early-stop"),
    ] {
        crate::common::assert_refused_before_out("scan", bad, option, "scan-bisect-never");
    }
    for d in [full, a, b, c, m] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn growth_fit_recovers_a_noisy_exponential_and_theory_crosses_zero_at_the_critical_size() {
    use granhcs_gpu::growth_fit::fit;
    use granhcs_gpu::scan::growth::theory_rate;
    use granhcs_gpu::theory::{evaluate, Sonine};
    // X = F (1 + G/(1 + G/S)), G = exp(2 s c): noise floor F, exponential growth of the
    // amplitude at s per cpp, saturation at S·F; times log-normal noise of 10%, sampled every
    // 2 cpp. The window rule's bias on this shape is below 6% of s (module documentation of
    // scan::growth: the local slope at both window ends), the noise adds a few fit standard
    // errors: tolerance 6% of s + 4 standard errors.
    let mut state = 12345u64;
    let mut gauss = || {
        let mut u = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    for s in [0.01, 0.03, 0.08] {
        let c: Vec<f64> = (0..=300).map(|i| 2.0 * i as f64).collect();
        let x: Vec<f64> = c
            .iter()
            .map(|&c| {
                let g = (2.0 * s * c).exp();
                1e3 * (1.0 + g / (1.0 + g / 1e4)) * (0.1 * gauss()).exp()
            })
            .collect();
        let f = fit(&c, &x).expect("a fit");
        let tol = 0.06 * s + 4.0 * f.stderr;
        assert!(
            (f.rate - s).abs() < tol,
            "s = {s}: fitted {f:?}, tolerance {tol}"
        );
        assert!(f.samples >= 3);
        // The window lies on the rise: after the floor, before saturation (ln S/(2s) cpp).
        assert!(f.to_cpp < (1e4f64).ln() / (2.0 * s) + 10.0, "{f:?}");
    }
    // A fast rise to a first saturation (S = 200, reached at ln 200/(2s) ≈ 44 cpp), a pause, then
    // a slow drift up from 100 cpp (as edmd's unstable boxes do: e = 0.25, φ = 0.05, L = 35):
    // the fit keeps to the rise and does not return the drift's 0.005 (a window cut from the whole
    // rise, drift included, would end on the drift, past 100 cpp). With S = 200 the window
    // ends nearer saturation than above, where the local slope is 0.85·2s: tolerance 15% of s
    // plus 4 standard errors. Samples every 5 cpp (10 leave fewer than 3 in the window).
    let s = 0.06;
    let c: Vec<f64> = (0..=80).map(|i| 5.0 * i as f64).collect();
    let x: Vec<f64> = c
        .iter()
        .map(|&c| {
            let g = (2.0 * s * c).exp();
            let drift = 0.01 * (c - 100.0).max(0.0);
            1e3 * (1.0 + g / (1.0 + g / 200.0)) * (drift + 0.05 * gauss()).exp()
        })
        .collect();
    let f = fit(&c, &x).expect("a fit");
    assert!(f.to_cpp <= 60.0, "{f:?}");
    assert!((f.rate - s).abs() < 0.15 * s + 4.0 * f.stderr, "{f:?}");
    // Theory: s(2π/L) changes sign at the closed-form critical lengths of src/theory (Eqs. 7–8),
    // which the growth rates come from independently (eigenvalues against closed forms).
    for sonine in [Sonine::Standard, Sonine::Modified] {
        let c = evaluate(0.25, 0.1, sonine);
        for (mode, l) in [
            (Mode::Vortex, c.l_vortex.unwrap()),
            (Mode::Cluster, c.l_cluster.unwrap()),
        ] {
            assert!(
                theory_rate(0.25, 0.1, 0.99 * l, mode, sonine) < 0.0,
                "{mode:?} {sonine:?}"
            );
            assert!(
                theory_rate(0.25, 0.1, 1.01 * l, mode, sonine) > 0.0,
                "{mode:?} {sonine:?}"
            );
            assert!(theory_rate(0.25, 0.1, l, mode, sonine).abs() < 1e-6);
        }
        // Far above threshold the vortex rate tends to ζ/(2ω) = half the Haff rate per cpp
        // (docs/theory.md: s⊥ = ζ/2 − ηk²/n, ζ/ω = −d ln T/d cpp).
        let big = theory_rate(0.25, 0.1, 1e4, Mode::Vortex, sonine);
        assert!(
            (big - 0.5 * c.haff_rate()).abs() < 1e-3 * big,
            "{big} vs {}",
            c.haff_rate()
        );
    }
}

#[cfg(feature = "gpu")]
#[test]
fn dem_gpu_scan_runs_a_size_as_one_batch() {
    // Holding the lock keeps GPU work serial (the binary opens its own device).
    let Some(_ctx) = crate::common::gpu_or_skip("dem_gpu_scan_runs_a_size_as_one_batch") else {
        return;
    };
    let out = tmp("dem-gpu");
    let o = bin()
        .args(tiny_dem_scan("dem-gpu", "6", &[]))
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines = replicas(&out);
    assert_eq!(lines.len(), 2);
    for v in lines.values() {
        assert_eq!(v["engine"], "dem-gpu");
        assert_eq!(v["precision"], "f32");
        assert_eq!(v["batch_replicas"], 2, "--jobs defaults to R on dem-gpu");
        assert!(v["cpp_reached"].as_f64().unwrap() >= 20.0);
    }
    let _ = std::fs::remove_dir_all(out);
}

/// scan admits its work through the one admission, as `run` does, before it creates its folder:
/// `--cpp 1e308` is predicted at about 10²⁹⁶ years (beyond the 7-day bound; the refusal names
/// `--no-time-limit` too) and `--l-over-d 1000` at φ = 0.05 with two replicas held at once
/// (`--jobs 2`) needs 35.6 GB (N = 9.5·10⁷: 117 B per particle, 28 B of calendar and a 1000³
/// edmd grid of 4-byte heads, engine/admission.rs; 17.8 GB a replica), beyond this machine
/// class's 24 GB. On 99e4dbd the first started and never ended and the second aborted in an
/// allocation. (One replica of that box was refused while the estimate was 27.7 GB; at 22.8 GB,
/// and since 17.4 GB, a machine with 23 GB free would run it for real, so the case holds two.)
#[test]
fn scan_refuses_what_the_admission_refuses_before_creating_its_folder() {
    let dir = tmp("admission");
    let mut cases: Vec<(Vec<&str>, &str, &str)> = vec![(
        vec!["--replicas", "1", "--l-over-d", "14", "--cpp", "1e308"],
        "--cpp",
        "7-day bound (docs/run.md, \"Admission\"): ask for fewer cpp, or add --no-time-limit",
    )];
    // The estimate is 2 × 17.8 GB: a machine with less than 35.6 GB free refuses it.
    let need = 35.6e9;
    match granhcs_gpu::machine::mem_available_bytes() {
        Some(free) if free < need => {
            cases.push((
                vec![
                    "--replicas",
                    "2",
                    "--jobs",
                    "2",
                    "--l-over-d",
                    "1000",
                    "--cpp",
                    "400",
                ],
                "--l-over-d",
                "cell grids",
            ));
        }
        other => eprintln!(
            "scan admission memory case: skipped: {other:?} bytes available, above {need}"
        ),
    }
    for (args, option, words) in cases {
        let out = bin()
            .args(["scan", "--e", "0.25"])
            .args(&args)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        crate::common::assert_refused(&out, &format!("{option}:"), words);
        assert!(
            !dir.exists(),
            "{args:?}: the folder was created before the refusal"
        );
    }
}

/// With `--no-time-limit` a scan predicted at years is admitted: into a folder holding a run's
/// result.json it is then refused by the folder guard alone (one line: the estimate is held
/// until the work starts), and into a fresh folder it starts and says its estimate first (then
/// it is killed). Without the flag the time is refused first (the test above).
#[test]
fn no_time_limit_lets_the_scan_past_the_time_bound_with_its_estimate_said() {
    let args = ["scan", "--e", "0.25", "--replicas", "1", "--l-over-d", "14"];
    let dir = tmp("no-time-limit");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("result.json"), "{}").unwrap();
    let out = bin()
        .args(args)
        .args(["--cpp", "1e308", "--no-time-limit", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    crate::common::assert_refused(&out, "--out:", "result.json");
    let fresh = tmp("no-time-limit-fresh");
    let mut child = bin()
        .args(args)
        .args(["--cpp", "1e308", "--no-time-limit", "--out"])
        .arg(&fresh)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let cost = std::io::BufRead::lines(stderr)
        .map_while(Result::ok)
        .find(|l| l.starts_with("cost: predicted "));
    let _ = child.kill();
    let _ = child.wait();
    let cost = cost.expect("the scan started without saying its estimate");
    assert!(
        cost.contains("years") && cost.contains("peak memory about"),
        "{cost}"
    );
}

/// A repeated list value runs once, and `--jobs` beyond the work is capped, each with a note
/// (issue 24 items 10 and 13): on 99e4dbd `--e 0.25,0.25 --l-over-d 10,10 --replicas 2` ran every
/// replica four times (8 lines) and `--jobs 2000` for 2 replicas started 2000 threads (49 s).
/// Expected: 2 lines (one size, two replicas), the notes on stderr.
#[test]
fn repeated_list_values_run_once_and_jobs_are_capped_at_the_work() {
    let dir = tmp("distinct");
    let out = bin()
        .args([
            "scan",
            "--e",
            "0.25,0.25",
            "--l-over-d",
            "10,10",
            "--replicas",
            "2",
        ])
        .args(["--cpp", "30", "--jobs", "2000", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let (_, stderr) = crate::common::assert_ok(&out, "scan with repeated values");
    let lines = std::fs::read_to_string(dir.join("replicas.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2, "{lines}");
    assert!(stderr.contains("note: --e repeats 1 value(s)"), "{stderr}");
    assert!(
        stderr.contains("note: --l-over-d repeats 1 value(s)"),
        "{stderr}"
    );
    assert!(
        stderr.contains("--jobs 2000 is more than this scan can use; running 2 at once"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
