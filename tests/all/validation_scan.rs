//! Validation of `scan` against the paper (issue 7 item 6; results in VALIDATION.md): edmd replica
//! scans at e = 0.25, φ = 0.10 and 0.15, 400 cpp (R = 30) and 800 cpp (R = 20), L/d step 0.25
//! (0.5 at φ = 0.10, 800 cpp). Ignored (5 to 40 minutes each on the shared 2-core host); run with
//!
//! ```text
//! cargo test --release --test all validation_edmd -- --ignored --nocapture --test-threads 1
//! ```
//!
//! `GRANHCS_VALIDATION_OUT=DIR` keeps the scan folders in DIR (DIR/p10-400, …, the layout of
//! scripts/validation-edmd.sh); a scan already there resumes and runs nothing new, so the test
//! re-checks a finished validation in seconds.
//!
//! What is asserted is the paper's qualitative finding (Fig. 4: vortices appear at smaller L/d
//! than clusters, the opposite of the standard-Sonine prediction) and its Fig. 3 statement that
//! the standard-Sonine L_cluster is far too small. The paper's quantitative agreement with the
//! modified values within a bracket is not asserted: here the onset is gradual and the size where
//! half the replicas are unstable lies 10–30% above the modified values (VALIDATION.md).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// The L/d grid and R of scripts/validation-edmd.sh for (φ, cpp) (must stay equal to it).
fn grid(phi: f64, cpp: u32) -> (&'static str, usize) {
    match (phi < 0.125, cpp) {
        (true, 400) => ("10:21:0.25", 30),
        (true, _) => ("12.5:20:0.5", 20),
        (false, 400) => ("7:13:0.25", 30),
        (false, _) => ("7:13:0.25", 20),
    }
}

/// Run (or resume) the scan of (φ, cpp) and return its report.json.
fn scan(phi: f64, cpp: u32) -> (Value, Option<PathBuf>) {
    let keep = std::env::var_os("GRANHCS_VALIDATION_OUT").map(PathBuf::from);
    let root = keep.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("granhcs-validation-{}", std::process::id()))
    });
    std::fs::create_dir_all(&root).unwrap();
    let name = format!("p{}-{cpp}", (phi * 100.0).round() as u32);
    let out = root.join(&name);
    let (sizes, replicas) = grid(phi, cpp);
    let status = Command::new(crate::common::bin_path())
        .args(["scan", "--e", "0.25", "--phi", &phi.to_string()])
        .args(["--l-over-d", sizes, "--replicas", &replicas.to_string()])
        .args(["--cpp", &cpp.to_string(), "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success(), "scan {name} failed");
    check_records(&out, cpp);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    (report, keep.is_none().then_some(root))
}

/// A kept folder could hold another cpp's records (resume keys do not include cpp): refuse it.
fn check_records(out: &Path, cpp: u32) {
    let text = std::fs::read_to_string(out.join("replicas.jsonl")).unwrap();
    for line in text.lines() {
        let v: Value = serde_json::from_str(line).unwrap();
        assert_eq!(
            v["cpp_target"].as_f64(),
            Some(f64::from(cpp)),
            "{} holds a record of another cpp",
            out.display()
        );
    }
}

fn point<'a>(report: &'a Value, mode: &str) -> &'a Value {
    report["points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["mode"] == mode)
        .unwrap()
}

/// (L/d, unstable, of, CP 95% interval) of the sizes that count (the 85% rule).
fn fractions(p: &Value) -> Vec<(f64, u64, u64, f64, f64)> {
    p["fractions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["excluded"] == false)
        .map(|f| {
            (
                f["l_over_d"].as_f64().unwrap(),
                f["unstable"].as_u64().unwrap(),
                f["of"].as_u64().unwrap(),
                f["ci95"][0].as_f64().unwrap(),
                f["ci95"][1].as_f64().unwrap(),
            )
        })
        .collect()
}

fn theory(p: &Value, sonine: &str) -> f64 {
    p["theory"][sonine].as_f64().unwrap_or_else(|| {
        panic!("no theory.{sonine} in {}", p["theory"]);
    })
}

/// The checks on one (φ, cpp); tolerances: one grid step (0.25 or 0.5, a bracket's resolution) and
/// the 95% Clopper–Pearson intervals of the unstable fractions (R = 20 or 30 per size).
fn check(phi: f64, cpp: u32) {
    let (report, tmp) = scan(phi, cpp);
    let v = point(&report, "vortex");
    let c = point(&report, "cluster");
    let step = v["grid_step"].as_f64().unwrap();
    println!(
        "phi {phi}, {cpp} cpp: vortex {} [{}, {}], cluster {} [{}, {}]; theory vortex std {} mod {}, cluster std {} mod {}",
        v["status"], v["lower"], v["upper"], c["status"], c["lower"], c["upper"],
        theory(v, "standard"), theory(v, "modified"), theory(c, "standard"), theory(c, "modified")
    );
    let fv = fractions(v);
    let fc = fractions(c);
    assert!(fv.iter().zip(&fc).all(|(a, b)| a.0 == b.0));
    // The grid spans the vortex onset: no vortex in R replicas at its smallest size. The onset is
    // gradual (a few percent to most replicas over about two diameters) and a single replica's
    // verdict near it is a fluctuation (VALIDATION.md), so the protocol bracket may be
    // `inconsistent` and a lone unstable replica may sit far below the onset (one cluster in 19
    // at L/d = 8.25, 800 cpp). The ordering is therefore asserted on the fractions with their 95%
    // Clopper–Pearson intervals, not on the first unstable replica.
    assert_eq!(fv[0].1, 0, "vortex at the smallest size {}", fv[0].0);
    // Fig. 4, L_vortex < L_cluster: there is a size where vortices are significantly (CP lower
    // bound) in the majority, and at it and every smaller size clusters are significantly (CP
    // upper bound) in the minority. Standard Sonine orders them the other way at both φ.
    let v_major = fv
        .iter()
        .find(|f| f.3 > 0.5)
        .unwrap_or_else(|| panic!("vortices never significantly above 1/2: {fv:?}"))
        .0;
    for f in fc.iter().filter(|f| f.0 <= v_major) {
        assert!(
            f.4 < 0.5,
            "L/d {}: clusters {}/{} not significantly below 1/2 where vortices are above",
            f.0,
            f.1,
            f.2
        );
    }
    // ... and at no counted size are clusters significantly more frequent than vortices (the
    // cluster CP lower bound above the vortex CP upper bound).
    for (a, b) in fv.iter().zip(&fc) {
        assert!(
            b.3 <= a.4,
            "L/d {}: clusters {}/{} significantly above vortices {}/{}",
            a.0,
            b.1,
            b.2,
            a.1,
            a.2
        );
    }
    // Fig. 3, L_cluster: standard Sonine puts the onset at std_c, modified at mod_c (higher by
    // 22–34%). Between std_c and one grid step below mod_c, where the two disagree, clusters are
    // significantly in the minority at every counted size (there is at least one such size), so
    // the MD onset is not where standard puts it; and the vortex onset lies above standard's
    // L_cluster, contradicting the standard order.
    let std_c = theory(c, "standard");
    let mod_c = theory(c, "modified");
    let between: Vec<_> = fc
        .iter()
        .filter(|f| f.0 > std_c && f.0 < mod_c - step)
        .collect();
    assert!(
        !between.is_empty(),
        "no counted size between {std_c} and {mod_c} − {step}"
    );
    for f in between {
        assert!(
            f.4 < 0.5,
            "L/d {}: clusters {}/{} not significantly below 1/2 (standard L_cluster {std_c})",
            f.0,
            f.1,
            f.2
        );
    }
    assert!(
        v_major > std_c,
        "vortex majority at {v_major} below standard L_cluster {std_c}"
    );
    if let Some(d) = tmp {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
#[ignore = "validation: edmd scan, about 5 min on 2 cores; see VALIDATION.md"]
fn validation_edmd_phi015_400cpp() {
    check(0.15, 400);
}

#[test]
#[ignore = "validation: edmd scan, about 15 min on 2 cores; see VALIDATION.md"]
fn validation_edmd_phi010_400cpp() {
    check(0.10, 400);
}

#[test]
#[ignore = "validation: edmd scan, about 10 min on 2 cores; see VALIDATION.md"]
fn validation_edmd_phi015_800cpp() {
    check(0.15, 800);
}

#[test]
#[ignore = "validation: edmd scan, about 30 min on 2 cores; see VALIDATION.md"]
fn validation_edmd_phi010_800cpp() {
    check(0.10, 800);
}
