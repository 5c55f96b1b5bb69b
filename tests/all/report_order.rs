//! A report is a function of the set of replica lines, not of their order (issue 24 item 11):
//! the lines of a scan arrive in the order replicas finished, a resume appended them or shards
//! were merged, and every reduction of the report (growth means, std and sem, mean box sides,
//! cooling rates, fits, zero crossings, brackets, the bisection summary) reads them in one
//! canonical order. Here the same lines, in order, shuffled, and shuffled then split into shards
//! merged in another order, give byte-identical report.json, report.md and SVG figures.

use std::path::{Path, PathBuf};

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde_json::json;

use crate::common::{assert_ok, scratch};

/// Replica lines of two points × three sizes × 8 replicas: vortex-unstable from L = 10 on with
/// growth rates and box sides of many magnitudes (so that a sum in another order differs in
/// its last bits), stable ones with their cooling rates.
fn lines() -> Vec<String> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(24);
    let mut out = Vec::new();
    for phi in [0.1, 0.15] {
        for l in [8.0, 10.0, 12.0] {
            for replica in 0..8usize {
                let unstable = l >= 10.0 && replica % 4 != 0;
                let rate = rng.random_range(0.001..0.1) * 10f64.powi(rng.random_range(-2..2));
                let growth = if unstable {
                    json!({"vortex": {"rate": rate, "stderr": rate * 0.1, "from_cpp": 10.0,
                                      "to_cpp": 40.0, "samples": 12},
                           "cluster": null, "dense": true})
                } else {
                    json!({"vortex": null, "cluster": null, "dense": true})
                };
                let line = json!({
                    "e": 0.25, "phi": phi, "l_over_d": l, "replica": replica,
                    "engine": "edmd", "collapsed": false,
                    "cpp_reached": 100.0, "cpp_target": 100.0,
                    "vortex": {"unstable": unstable}, "cluster": {"unstable": false},
                    "haff_rate_measured": 0.3 + rng.random_range(-0.05..0.05),
                    "l_over_d_actual": l + rng.random_range(-0.01..0.01),
                    "growth": growth,
                    // One scan's identity on every line (a merge refuses folders that state
                    // none, or different ones: docs/scan.md, "Resume and extend").
                    "scan_seed": 7, "protocol": "0123456789abcdef",
                });
                out.push(line.to_string());
            }
        }
    }
    out
}

/// A scan folder holding `lines` as its replicas.jsonl.
fn shard(name: &str, lines: &[String]) -> PathBuf {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("replicas.jsonl"), text).unwrap();
    dir
}

/// Merge `shards` into a new folder `name` and return it.
fn merged(name: &str, shards: &[PathBuf]) -> PathBuf {
    let out = scratch(name);
    assert_ok(&crate::common::folders_into("merge", shards, &out), name);
    out
}

/// The report's files whose bytes must agree: report.json, report.md and the SVG figures.
fn report_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("report.") || n.ends_with(".svg"))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let bytes = std::fs::read(dir.join(&n)).unwrap();
            (n, bytes)
        })
        .collect()
}

#[test]
fn the_same_lines_in_any_order_or_shards_give_byte_identical_reports() {
    let ordered = lines();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut shuffled = ordered.clone();
    shuffled.shuffle(&mut rng);
    let mut sharded = ordered.clone();
    sharded.shuffle(&mut rng);
    let parts: Vec<PathBuf> = sharded
        .chunks(17)
        .enumerate()
        .map(|(i, c)| shard(&format!("order-shard-{i}"), c))
        .collect();
    let a = merged("order-a", &[shard("order-ordered", &ordered)]);
    let b = merged("order-b", &[shard("order-shuffled", &shuffled)]);
    // The shards merged last first: yet another order.
    let reversed: Vec<PathBuf> = parts.iter().rev().cloned().collect();
    let c = merged("order-c", &reversed);
    let reference = report_files(&a);
    assert!(reference.len() >= 7, "report.json, report.md and the SVGs");
    let report: serde_json::Value =
        serde_json::from_slice(&reference.iter().find(|f| f.0 == "report.json").unwrap().1)
            .unwrap();
    assert_eq!(
        report["growth"].as_array().unwrap().len(),
        4,
        "growth at 2 sizes × 2 φ"
    );
    for (dir, how) in [(&b, "shuffled"), (&c, "shuffled and merged from 3 shards")] {
        let files = report_files(dir);
        assert_eq!(
            files.iter().map(|f| &f.0).collect::<Vec<_>>(),
            reference.iter().map(|f| &f.0).collect::<Vec<_>>()
        );
        for ((name, bytes), (_, want)) in files.iter().zip(&reference) {
            assert!(bytes == want, "{name} differs when the lines are {how}");
        }
    }
}
