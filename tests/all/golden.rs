//! The output files key for key against the ones the binary wrote at 688dfd3, before the glue
//! between the engines was redesigned (issue 16): `tests/golden/688dfd3/` holds what
//! `run`, `scan` and `bench --format json` wrote there with fixed seeds. The output contract may
//! grow but never rename (docs/output-contract.md): every key of 688dfd3 must still be there, and
//! a key that appeared since must be one of [`ADDED`], each named with the issue that added it;
//! timeseries.csv keeps 688dfd3's columns first, in their order.
//!
//! Values: at the redesign (issue 16) edmd and dem-cpu were compared value for value and
//! timeseries.csv byte for byte, and passed. Since then two issues changed values on purpose,
//! so what is compared is:
//! - edmd: every deterministic value (all but [`VOLATILE`]) and the old columns of
//!   timeseries.csv byte for byte, except the scan lines' `growth`, which issue 17 item 4
//!   replaced by a fit of dense samples (the old fit was 2.5–4x low), and the spectra columns
//!   R1…R4, P1…P4, equal to round-off ([`ROUND_OFF_COLUMNS`]);
//! - dem-cpu: the keys only, since issue 19 item 5 rescales to T0 only as often as the softness
//!   needs (src/dem/rescaling.rs), which changes every dem trajectory after the first rescale;
//! - dem-gpu: the keys only: at 688dfd3 three runs of one replica gave `time` 4.648033184,
//!   4.648026198 and 4.648033184, and three of the 2-replica batch gave replica 0 a cpp_reached
//!   of 3.2933, 3.2800 and 3.2867 (the device's atomics ordered the float sums differently from
//!   run to run).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Keys whose values depend on the machine's speed or the build, not on the physics.
const VOLATILE: &[&str] = &[
    "wall_s",
    "timing",
    "collisions_per_s",
    "particle_steps_per_s",
    "git_rev",
];

/// Keys added to the contract since 688dfd3, with the issue that added them.
pub(crate) const ADDED: &[(&str, &str)] = &[
    // issue 17 item 1: the energy in the lowest momentum modes (result.json, replica lines).
    ("mode_energy", "17"),
    // issue 17 item 4: whether the growth fit used the dense samples.
    ("dense", "17"),
    // issue 24 item 7: the time and the rescaling factor as logarithms (result.json, scan lines).
    ("ln_time", "24"),
    ("ln_velocity_scale", "24"),
    // issue 24 item 15: why a verdict is null (in `vortex` and `cluster`).
    ("withheld", "24"),
    // issue 24 item 4: a scan line's identity, its scan's seed and protocol digest.
    ("scan_seed", "24"),
    ("protocol", "24"),
    // issue 26 item 3: the dense series in the scan lines, the pooled growth rate and the theory's
    // rate with the measured cooling rate in report.json's growth points.
    ("growth_series", "26"),
    ("pooled", "26"),
    // issue 26 item 3: the pooled rate of the replicas aligned at their half-rise crossings.
    ("pooled_aligned", "26"),
    ("theory_measured_zeta", "26"),
    // issue 26 item 3: shell 1's complex amplitudes in the scan lines, the regression growth rate
    // in report.json's growth points.
    ("growth_amplitudes", "26"),
    ("regression", "26"),
];

/// Keys whose values changed on purpose since 688dfd3 (see the module documentation).
const CHANGED: &[&str] = &["growth"];

/// timeseries.csv columns compared to round-off, not byte for byte: issue 25 item 2 takes the
/// direct sum's exponentials exp(2πi x/L) from a vectorised polynomial (`spectra::direct::
/// cis_turns`, within a few ulp of libm's sin and cos) instead of libm, which moves R and P in
/// their last digits; the trajectory and every other column are unchanged. Bound: the amplitudes
/// of N particles and S shells stay within Δ = (2N + 130·S)·ε·N/(2π) of the exact sum
/// (tests/all/spectra.rs, `round_off_bound`), and a shell sum R ~ M·N/(4π²) of M modes then
/// within 2Δ·2π/√N relative, 3.5·10⁻¹¹ for the golden runs' N ≤ 1 000 and S = 4; measured at
/// the change: 1.0·10⁻¹⁴ (R1 of run-edmd).
const ROUND_OFF_COLUMNS: &[&str] = &["R1", "R2", "R3", "R4", "P1", "P2", "P3", "P4"];

/// The relative tolerance of [`ROUND_OFF_COLUMNS`].
const ROUND_OFF: f64 = 3.5e-11;

/// timeseries.csv columns added since 688dfd3 (issue 17 item 1; issue 24 item 7: the logarithms),
/// after the old ones.
fn added_column(c: &str) -> bool {
    c == "temperature_thermal" || c.starts_with("ke_") || c == "ln_time" || c == "ln_temperature"
}

fn golden(dir: &str) -> PathBuf {
    crate::common::source_dir()
        .join("tests/golden/688dfd3")
        .join(dir)
}

fn scratch(name: &str) -> PathBuf {
    let p = crate::common::scratch_root().join(format!("golden-{name}"));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn bin(args: &[&str], out: Option<&Path>) -> String {
    let mut cmd = Command::new(crate::common::bin_path());
    cmd.args(args);
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "{args:?} failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `new` has every key of `old`, recursively, and no other key but [`ADDED`] ones; with `values`,
/// equal values too (except [`VOLATILE`] and [`CHANGED`] keys).
fn same_json(at: &str, old: &Value, new: &Value, values: bool) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut missing: Vec<&String> = a.keys().filter(|k| !b.contains_key(*k)).collect();
            let mut extra: Vec<&String> = b
                .keys()
                .filter(|k| !a.contains_key(*k) && !ADDED.iter().any(|(n, _)| n == k))
                .collect();
            missing.sort();
            extra.sort();
            assert!(
                missing.is_empty() && extra.is_empty(),
                "{at}: keys missing {missing:?}, keys added {extra:?} (a new key goes into ADDED \
                 with its issue; an old key is never removed or renamed)"
            );
            for (k, v) in a {
                if !VOLATILE.contains(&k.as_str()) {
                    let values = values && !CHANGED.contains(&k.as_str());
                    same_json(&format!("{at}.{k}"), v, &b[k], values);
                }
            }
        }
        _ if values => assert_eq!(old, new, "{at}: value changed"),
        _ => {}
    }
}

/// timeseries.csv: 688dfd3's columns first, in order, then only [`added_column`]s; with
/// `values`, the old columns of every line byte for byte ([`ROUND_OFF_COLUMNS`] to round-off).
fn same_csv(at: &str, old: &str, new: &str, values: bool) {
    let cells = |line: &str| line.split(',').map(str::to_string).collect::<Vec<_>>();
    let (old_lines, new_lines): (Vec<&str>, Vec<&str>) =
        (old.lines().collect(), new.lines().collect());
    let (oh, nh) = (cells(old_lines[0]), cells(new_lines[0]));
    assert!(
        nh.len() >= oh.len() && nh[..oh.len()] == oh[..],
        "{at}: the old columns {oh:?} are not first in {nh:?}"
    );
    let extra: Vec<&String> = nh[oh.len()..].iter().filter(|c| !added_column(c)).collect();
    assert!(extra.is_empty(), "{at}: columns added {extra:?}");
    if values {
        assert_eq!(old_lines.len(), new_lines.len(), "{at}: rows");
        for (k, (a, b)) in old_lines.iter().zip(&new_lines).enumerate().skip(1) {
            let (a, b) = (cells(a), cells(b));
            for (c, name) in oh.iter().enumerate() {
                if ROUND_OFF_COLUMNS.contains(&name.as_str()) {
                    let (x, y): (f64, f64) = (a[c].parse().unwrap(), b[c].parse().unwrap());
                    let rel = (x - y).abs() / x.abs();
                    assert!(
                        rel <= ROUND_OFF,
                        "{at}: row {k}, {name}: {x} → {y} ({rel:e})"
                    );
                } else {
                    assert_eq!(a[c], b[c], "{at}: row {k}, {name} changed");
                }
            }
        }
    }
}

/// A replicas.jsonl's lines in a fixed order (scans finish replicas in any order).
fn lines(text: &str) -> Vec<Value> {
    let mut v: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let key = |x: &Value| {
        (
            x["l_over_d"].as_f64().unwrap_or(0.0).to_bits(),
            x["replica"].as_u64().unwrap_or(0),
        )
    };
    v.sort_by_key(key);
    v
}

/// Compare the files `files` (relative to the folder) of a fresh output folder with the golden
/// one; `values`: the values too (false for dem-gpu, which is not reproducible run to run).
fn compare(name: &str, new: &Path, files: &[&str], values: bool) {
    for f in files {
        let old_text = read(&golden(name).join(f));
        let new_text = read(&new.join(f));
        let at = format!("{name}/{f}");
        if f.ends_with(".csv") {
            same_csv(&at, &old_text, &new_text, values);
        } else if f.ends_with(".jsonl") {
            let (a, b) = (lines(&old_text), lines(&new_text));
            assert_eq!(a.len(), b.len(), "{at}: line count");
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                same_json(&format!("{at}:{k}"), x, y, values);
            }
        } else {
            let (a, b): (Value, Value) = (
                serde_json::from_str(&old_text).unwrap(),
                serde_json::from_str(&new_text).unwrap(),
            );
            same_json(&at, &a, &b, values);
        }
    }
}

const RUN: &[&str] = &["run", "--e", "0.4", "--phi", "0.05", "--seed", "3"];
const SINGLE: &[&str] = &["result.json", "timeseries.csv"];
const REPLICAS: &[&str] = &[
    "replicas.jsonl",
    "replica-001/result.json",
    "replica-001/timeseries.csv",
];

fn run_case(name: &str, extra: &[&str], files: &[&str], values: bool) {
    let out = scratch(name);
    let args: Vec<&str> = RUN.iter().chain(extra).copied().collect();
    bin(&args, Some(&out));
    compare(name, &out, files, values);
    let _ = std::fs::remove_dir_all(&out);
}

fn scan_case(name: &str, extra: &[&str], values: bool) {
    let out = scratch(name);
    let args: Vec<&str> = ["scan", "--e", "0.4", "--phi", "0.05", "--replicas", "2"]
        .iter()
        .chain(extra)
        .copied()
        .collect();
    bin(&args, Some(&out));
    compare(name, &out, &["replicas.jsonl"], values);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_edmd_files_are_key_for_key_and_value_for_value_those_of_688dfd3() {
    let args = ["--backend", "edmd", "--n", "1000", "--cpp", "50"];
    run_case("run-edmd", &args, SINGLE, true);
    let args = [
        "--backend",
        "edmd",
        "--n",
        "500",
        "--cpp",
        "20",
        "--replicas",
        "2",
    ];
    run_case("run-edmd-rep", &args, REPLICAS, true);
}

#[test]
fn run_dem_cpu_files_are_key_for_key_those_of_688dfd3() {
    // Keys only, so an explicit --sample-every (issue 19 item 3 refuses --cpp below the default
    // 10) changes nothing compared.
    let args = [
        "--backend",
        "dem-cpu",
        "--n",
        "500",
        "--cpp",
        "5",
        "--sample-every",
        "5",
    ];
    run_case("run-demcpu", &args, SINGLE, false);
    let args = [
        &["--backend", "dem-cpu"],
        SMALL_DEM_RUN,
        &["--max-neighbours", "40", "--replicas", "2"],
    ]
    .concat();
    run_case("run-demcpu-rep", &args, REPLICAS, false);
}

/// The small golden dem run (after `--backend`): N = 300, 3 cpp, one sample at the end.
const SMALL_DEM_RUN: &[&str] = &["--n", "300", "--cpp", "3", "--sample-every", "3"];

/// The dem engines' golden scan (after `--backend`): one size, 2 cpp.
const DEM_SCAN: &[&str] = &[
    "--l-over-d",
    "7",
    "--cpp",
    "2",
    "--sample-every",
    "1",
    "--seed",
    "5",
];

#[test]
fn scan_lines_are_key_for_key_and_value_for_value_those_of_688dfd3() {
    let args = ["--l-over-d", "8,10", "--cpp", "20", "--seed", "5"];
    scan_case("scan-edmd", &args, true);
    let args = [&["--backend", "dem-cpu"], DEM_SCAN, &["--jobs", "1"]].concat();
    scan_case("scan-demcpu", &args, false);
}

#[test]
fn bench_json_has_the_keys_and_systems_of_688dfd3() {
    let text = bin(&crate::common::quick_bench("edmd,dem-cpu", "0.5"), None);
    let new: Vec<Value> = serde_json::from_str(&text).unwrap();
    let old: Vec<Value> = serde_json::from_str(&read(&golden("bench.json"))).unwrap();
    assert_eq!(new.len(), 2);
    for (a, b) in old.iter().zip(&new) {
        same_json("bench.json", a, b, false);
        for k in ["engine", "n", "phi", "e", "softness", "steps_per_contact"] {
            assert_eq!(a[k], b[k], "bench.json: {k}");
        }
    }
}

#[cfg(feature = "gpu")]
#[test]
fn run_and_scan_dem_gpu_files_are_key_for_key_those_of_688dfd3() {
    let Some(ctx) =
        crate::common::gpu_or_skip("run_and_scan_dem_gpu_files_are_key_for_key_those_of_688dfd3")
    else {
        return;
    };
    drop(ctx);
    // Keys only: dem-gpu is not reproducible run to run (see the module documentation).
    let small = [&["--backend", "dem-gpu"], SMALL_DEM_RUN].concat();
    run_case("run-demgpu", &small, SINGLE, false);
    let args: Vec<&str> = small.iter().chain(&["--replicas", "2"]).copied().collect();
    run_case("run-demgpu-rep", &args, REPLICAS, false);
    let args = [&["--backend", "dem-gpu"], DEM_SCAN].concat();
    scan_case("scan-demgpu", &args, false);
}
