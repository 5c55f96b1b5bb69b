//! `granhcs-gpu detect` (issue 26 item 4): a scan's stored spectra (`scan --keep-spectra`) judged
//! again by the paper's detector and by variants of it. The control is the paper's rule: judged
//! again from the stored spectra it must give every verdict the run's own detector gave (the same
//! numbers, stored exactly), and its brackets and L½ must be report.json's.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::common::{assert_ok, assert_refused, bin, read_json, scratch};

/// edmd at e = 0.25, φ = 0.15, L/d = 7 and 11, 6 replicas, 200 cpp, seed 3: at 7 d every replica
/// is stable and at 11 d most are vortex-unstable (L_vortex ≈ 8–10 d: VALIDATION.md), so both
/// verdicts occur and the control can fail either way. About 2 s in release.
fn kept_scan(name: &str) -> PathBuf {
    scan_at(
        name,
        &[
            "7,11",
            "--replicas",
            "6",
            "--cpp",
            "200",
            "--seed",
            "3",
            "--keep-spectra",
        ],
    )
}

/// A scan at e = 0.25, φ = 0.15 into a fresh scratch folder `name`; `sizes_then` is the
/// `--l-over-d` value and the options after it.
fn scan_at(name: &str, sizes_then: &[&str]) -> PathBuf {
    let dir = scratch(name);
    let out = bin()
        .args(["scan", "--e", "0.25", "--phi", "0.15", "--l-over-d"])
        .args(sizes_then)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_ok(&out, &format!("scan {sizes_then:?}"));
    dir
}

/// The study's points of `rule`, by (mode name).
fn points_of<'a>(study: &'a Value, rule: &str) -> Vec<&'a Value> {
    study["points"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["rule"] == rule)
        .collect()
}

/// Unstable count per (mode, L/d) of a rule's points.
fn counts(points: &[&Value]) -> Vec<(String, f64, u64)> {
    let mut v = Vec::new();
    for p in points {
        for s in p["sizes"].as_array().unwrap() {
            v.push((
                p["mode"].as_str().unwrap().to_string(),
                s["l_over_d"].as_f64().unwrap(),
                s["unstable"].as_u64().unwrap(),
            ));
        }
    }
    v
}

#[test]
fn the_paper_rule_judged_again_gives_every_stored_verdict_and_the_reports_brackets() {
    let dir = kept_scan("detect-kept");
    let lines = std::fs::read_to_string(dir.join("replicas.jsonl")).unwrap();
    let parsed: Vec<Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(parsed.len(), 12);
    // Each line carries 21 samples (cpp 0, 10, …, 200) of 4 shells of R and P.
    for l in &parsed {
        let s = &l["spectra"];
        assert_eq!(s["cpp"].as_array().unwrap().len(), 21, "{s}");
        assert_eq!(s["R"][0].as_array().unwrap().len(), 4);
        assert_eq!(s["P"][20].as_array().unwrap().len(), 4);
    }
    let vortex: Vec<bool> = parsed
        .iter()
        .map(|l| l["vortex"]["unstable"] == true)
        .collect();
    assert!(
        vortex.iter().any(|v| *v) && vortex.iter().any(|v| !*v),
        "the control needs both verdicts: {vortex:?}"
    );

    let out_dir = scratch("detect-kept-out");
    let out = crate::common::folders_into("detect", &[&dir], &out_dir);
    let (stdout, _) = assert_ok(&out, "detect");
    assert_eq!(
        stdout,
        std::fs::read_to_string(out_dir.join("detect.md")).unwrap()
    );
    let study = read_json(&out_dir.join("detect.json"));
    assert_eq!(study["lines"], 12);
    assert_eq!(study["without_spectra"], 0);
    assert_eq!(study["paper_mismatches"], Value::Array(vec![]), "{study}");
    assert!(
        stdout.contains("gives every one of the stored verdicts"),
        "{stdout}"
    );
    // Every rule of the table, the paper's first.
    let rules: Vec<&str> = study["rules"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(rules[0], "paper");
    assert_eq!(rules.len(), 7);

    // The paper rule's brackets and thresholds are report.json's.
    let report = read_json(&dir.join("report.json"));
    let paper = points_of(&study, "paper");
    assert_eq!(paper.len(), 2, "vortex and cluster");
    for p in &paper {
        let r = report["points"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["mode"] == p["mode"])
            .unwrap();
        assert_eq!(p["lower"], r["lower"], "{p} vs {r}");
        assert_eq!(p["upper"], r["upper"], "{p} vs {r}");
        assert_eq!(p["l_half"], r["fit"]["l_half"], "{p} vs {r}");
        assert_eq!(
            p["l_half_lower95"], r["fit"]["l_half_lower95"],
            "{p} vs {r}"
        );
    }
    // unstable-above-10 has the paper's onsets and a stricter verdict: never more unstable
    // replicas at any size.
    let strict = counts(&points_of(&study, "unstable-above-10"));
    for ((m, l, k), (m2, l2, k2)) in counts(&paper).iter().zip(&strict) {
        assert_eq!((m, l), (m2, l2));
        assert!(k2 <= k, "{m} at {l}: {k2} > {k}");
    }
}

#[test]
fn detect_refuses_folders_without_spectra_unknown_rules_and_a_folder_with_results() {
    let plain = scan_at("detect-plain", &["5", "--replicas", "2", "--cpp", "20"]);
    let detect =
        |args: &[&str], dir: &Path| bin().arg("detect").arg(dir).args(args).output().unwrap();
    assert_refused(&detect(&[], &plain), "DIR", "--keep-spectra");
    assert_refused(
        &detect(&[], &scratch("detect-none")),
        "DIR",
        "has no replicas.jsonl",
    );
    let kept = kept_scan("detect-kept-2");
    assert_refused(
        &detect(&["--rules", "paper,bogus"], &kept),
        "--rules",
        "'bogus' is not a detector rule",
    );
    // --out into the scan folder itself: it holds a scan's results, which detect would replace.
    let before = std::fs::read_to_string(kept.join("replicas.jsonl")).unwrap();
    let o = crate::common::folders_into("detect", &[&kept], &kept);
    assert_refused(&o, "--out", "the results of a scan");
    assert_eq!(
        before,
        std::fs::read_to_string(kept.join("replicas.jsonl")).unwrap()
    );
    // A subset of rules: the paper's comes too.
    let o = detect(&["--rules", "higher-shells"], &kept);
    let (stdout, _) = assert_ok(&o, "detect --rules higher-shells");
    assert!(
        stdout.contains("| paper |")
            && stdout.contains("| higher-shells |")
            && !stdout.contains("| consecutive-1 |"),
        "{stdout}"
    );
}
