//! Tests of `granhcs-gpu theory`: the docs/output-contract.md contract (JSON keys, CSV header), the table's
//! statements, growth rates, the figure, and every bad input (exit code 2, one `error:` line
//! naming the option).

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

const CONTRACT_KEYS: [&str; 14] = [
    "e",
    "phi",
    "sonine",
    "chi",
    "a2",
    "zeta0",
    "eta",
    "kappa",
    "mu",
    "cp",
    "g",
    "l_vortex",
    "l_cluster",
    "haff_rate",
];

fn theory(args: &[&str]) -> Output {
    Command::new(crate::common::bin_path())
        .arg("theory")
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A scratch folder per test under the target dir (no tempfile dependency).
fn scratch(name: &str) -> PathBuf {
    let dir = crate::common::scratch_root().join(format!("cli_theory_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json(args: &[&str]) -> Vec<Value> {
    let mut all = vec!["--format", "json"];
    all.extend_from_slice(args);
    let o = theory(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    match serde_json::from_str(&stdout(&o)).expect("stdout is JSON") {
        Value::Array(rows) => rows,
        other => panic!("not an array: {other}"),
    }
}

#[test]
fn json_has_every_contract_key_in_every_row() {
    let rows = json(&["--e", "0.25", "--phi", "0.05:0.15:0.05", "--sonine", "both"]);
    assert_eq!(rows.len(), 6);
    for row in &rows {
        let obj = row.as_object().unwrap();
        let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        // Contract keys first and in order; extras after.
        assert_eq!(&keys[..14], &CONTRACT_KEYS, "{keys:?}");
        for k in [
            "e", "phi", "chi", "a2", "zeta0", "eta", "kappa", "mu", "cp", "g",
        ] {
            assert!(obj[k].is_f64(), "{k}");
        }
        assert!(obj["l_vortex"].as_f64().unwrap() > 0.0);
        assert!(obj["l_cluster"].as_f64().unwrap() > 0.0);
        // haff_rate is −d ln T/d cpp (docs/output-contract.md): 0.3231 at e = 0.25 (docs/theory.md).
        assert!((obj["haff_rate"].as_f64().unwrap() - 0.3231).abs() < 1e-4);
        assert_eq!(obj["zeta_u"].as_f64(), Some(0.0));
    }
    let phis: Vec<f64> = rows.iter().map(|r| r["phi"].as_f64().unwrap()).collect();
    // The range's 0.15000000000000002 is reported as the 0.15 the user wrote.
    assert_eq!(phis, [0.05, 0.05, 0.1, 0.1, 0.15, 0.15]);
    let variants: Vec<&str> = rows.iter().map(|r| r["sonine"].as_str().unwrap()).collect();
    assert_eq!(variants[..2], ["standard", "modified"]);
}

#[test]
fn json_gives_null_where_stable_at_every_length() {
    // e = 1: no cooling, so neither instability at any L.
    let rows = json(&["--e", "1", "--phi", "0.1", "--sonine", "standard"]);
    assert_eq!(rows.len(), 1);
    assert!(rows[0]["l_vortex"].is_null());
    assert!(rows[0]["l_cluster"].is_null());
    assert_eq!(rows[0]["haff_rate"].as_f64(), Some(0.0));
}

#[test]
fn csv_header_is_the_json_keys() {
    let o = theory(&["--format", "csv", "--e", "0.25,0.4", "--phi", "0.1"]);
    assert!(o.status.success());
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 4);
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(&header[..14], &CONTRACT_KEYS);
    for line in &lines[1..] {
        assert_eq!(line.split(',').count(), header.len());
    }
    // The same numbers as JSON.
    let rows = json(&["--e", "0.25,0.4", "--phi", "0.1"]);
    let first: Vec<&str> = lines[1].split(',').collect();
    let lv: f64 = first[11].parse().unwrap();
    assert_eq!(lv, rows[0]["l_vortex"].as_f64().unwrap());
}

#[test]
fn table_shows_the_papers_statements() {
    let o = theory(&["--e", "0.25", "--phi", "0.05:0.15:0.05", "--sonine", "both"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for phi in ["0.05", "0.1", "0.15"] {
        let line = format!(
            "e = 0.25, phi = {phi}: standard: L_cluster < L_vortex; modified: L_vortex < L_cluster"
        );
        assert!(text.contains(&line), "missing '{line}' in\n{text}");
    }
    assert!(text.contains("d ln T/d(cpp) = -0.32308"));
    assert!(text.contains("zeta_U = 0"));
}

#[test]
fn defaults_run() {
    let o = theory(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("L_vortex/d"));
}

/// One point of the theory (e = 0.25, φ = 0.1, modified Sonine).
const POINT: &[&str] = &["--e", "0.25", "--phi", "0.1", "--sonine", "modified"];

/// [`POINT`] at three wavenumbers in one box: the growth-rate rows of `growth_rates_per_k`.
fn growth_args() -> Vec<&'static str> {
    [POINT, &["--k", "1,2,3", "--l-over-d", "40"]].concat()
}

#[test]
fn growth_rates_per_k() {
    let rows = json(&growth_args());
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["l_over_d"].as_f64(), Some(40.0));
    let g = rows[0]["growth_rates"].as_array().unwrap();
    assert_eq!(g.len(), 3);
    let l_vortex = rows[0]["l_vortex"].as_f64().unwrap();
    let l_cluster = rows[0]["l_cluster"].as_f64().unwrap();
    for (i, gk) in g.iter().enumerate() {
        let m = (i + 1) as f64;
        let k = gk["k"].as_f64().unwrap();
        assert!((k - m * 2.0 * std::f64::consts::PI / 40.0).abs() < 1e-15);
        let s_perp = gk["s_transverse"].as_f64().unwrap();
        let s_long = gk["s_longitudinal"].as_array().unwrap();
        assert_eq!(s_long.len(), 3);
        // A mode grows exactly when its wavelength 40/m exceeds its critical length.
        assert_eq!(s_perp > 0.0, 40.0 / m > l_vortex, "k = {m}");
        let lead = s_long[0]["re"].as_f64().unwrap();
        assert_eq!(lead > 0.0, 40.0 / m > l_cluster, "k = {m}");
        assert!(s_long.iter().all(|z| z["im"].is_f64()));
    }
    // CSV: one line per k with the eigenvalue columns.
    let o = theory(&[&["--format", "csv"], &growth_args()[..]].concat());
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].ends_with(
        "k,s_transverse,s_long1_re,s_long1_im,s_long2_re,s_long2_im,s_long3_re,s_long3_im"
    ));
    // Table: the growth-rate section.
    let o = theory(&[
        "--e",
        "0.25",
        "--phi",
        "0.1",
        "--k",
        "1",
        "--l-over-d",
        "40",
    ]);
    assert!(stdout(&o).contains("Growth rates per collision per particle at L/d = 40"));
}

#[test]
fn plots_are_written_as_svg_and_png() {
    let dir = scratch("plot");
    let svg = dir.join("lengths.svg");
    let png = dir.join("lengths.PNG");
    for path in [&svg, &png] {
        let o = theory(&["--e", "0.25,0.4", "--plot", path.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.contains("solids fraction"));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 10_000);
}

#[test]
fn phi_above_0_3_warns_but_runs() {
    let o = theory(&["--e", "0.5", "--phi", "0.35"]);
    assert!(o.status.success());
    assert!(stderr(&o).starts_with("warning: --phi 0.35"));
}

#[test]
fn help_documents_units_and_defaults() {
    let o = theory(&["--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for needle in [
        "--e <LIST>",
        "(0, 1]",
        "default: 0.25,0.4",
        "--phi <LIST>",
        "default: 0.05:0.15:0.05",
        "--sonine",
        "--format",
        "units of 2π/L",
        "in 1/d",
        "per collision per particle",
        "units of the particle diameter d",
        "--plot <FILE>",
    ] {
        assert!(text.contains(needle), "--help lacks '{needle}':\n{text}");
    }
}

/// Exit code 2 and one line `error: …` that names `option`.
fn assert_bad(args: &[&str], option: &str) {
    let o = theory(args);
    crate::common::assert_one_line_naming(&o, &format!("{args:?}"), option);
    assert!(
        stdout(&o).is_empty(),
        "{args:?}: printed output despite the error"
    );
}

#[test]
fn bad_restitution() {
    for e in ["0", "1.5", "-0.5", "1.0000001"] {
        assert_bad(&["--e", e], "--e");
    }
    assert_bad(&["--e=-0.2"], "--e");
    let o = theory(&["--e", "1.5"]);
    assert!(stderr(&o).contains("(0, 1]"));
}

#[test]
fn bad_phi() {
    for phi in ["0", "-0.1", "0.494", "0.6"] {
        assert_bad(&["--phi", phi], "--phi");
    }
    let o = theory(&["--phi", "0.5"]);
    assert!(stderr(&o).contains("(0, 0.494)"));
}

#[test]
fn bad_lists() {
    for list in [
        "",
        "0.3:0.1:0.1",
        "0.1:0.2:0",
        "0.1:0.2:-0.05",
        "0.1,,0.2",
        "0.1:0.2",
        "abc",
    ] {
        assert_bad(&["--phi", list], "--phi");
    }
    assert_bad(&["--e", "0.9:0.2:0.1"], "--e");
}

#[test]
fn nan_and_inf_are_rejected() {
    for v in ["nan", "NaN", "inf", "-inf", "0.1,nan", "0.1:inf:0.1"] {
        assert_bad(&["--phi", v], "--phi");
        assert_bad(&["--e", v], "--e");
    }
    assert_bad(&["--k", "1", "--l-over-d", "nan"], "--l-over-d");
    assert_bad(&["--k", "inf", "--l-over-d", "10"], "--k");
}

#[test]
fn unknown_sonine_and_format() {
    assert_bad(&["--sonine", "bogus"], "--sonine");
    assert_bad(&["--format", "xml"], "--format");
}

#[test]
fn k_and_l_over_d_need_each_other_and_positive_values() {
    assert_bad(&["--k", "1"], "--l-over-d");
    assert_bad(&["--l-over-d", "10"], "--k");
    assert_bad(&["--k", "0", "--l-over-d", "10"], "--k");
    assert_bad(&["--k", "-1", "--l-over-d", "10"], "--k");
    assert_bad(&["--k", "1", "--l-over-d", "0"], "--l-over-d");
    assert_bad(&["--k", "1", "--l-over-d", "-5"], "--l-over-d");
}

#[test]
fn bad_plot_paths() {
    assert_bad(
        &["--plot", "/nonexistent-granhcs-folder/lengths.svg"],
        "--plot",
    );
    let dir = scratch("badplot");
    for name in ["lengths.pdf", "lengths", "lengths.svg.txt"] {
        let path = dir.join(name);
        assert_bad(&["--plot", path.to_str().unwrap()], "--plot");
        assert!(!path.exists());
    }
}

#[test]
fn too_many_points_are_refused() {
    assert_bad(
        &["--e", "0.001:1:0.00001", "--phi", "0.001:0.4:0.0001"],
        "--e",
    );
    assert_bad(
        &[
            "--phi",
            "0.01:0.4:0.0001",
            "--k",
            "1:1000:1",
            "--l-over-d",
            "10",
        ],
        "--k",
    );
}

#[test]
fn a_closed_pipe_is_not_a_panic() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(crate::common::bin_path())
        .args(["theory", "--format", "csv", "--phi", "0.01:0.4:0.0001"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte, then close the pipe before the ~2 MB of output is written.
    let mut first = [0u8; 1];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut first)
        .unwrap();
    drop(child.stdout.take());
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{status:?}: {err}");
}

// --- theory --cooling-rate (issue 17, item 2) ---

#[test]
fn cooling_rate_scales_zeta_and_keeps_the_contract_keys() {
    let plain = json(&["--e", "0.25", "--phi", "0.1"]);
    let haff = plain[0]["haff_rate"].as_f64().unwrap();
    // R = haff_rate reproduces the plain theory (both scopes), with cooling_rate = haff_rate. The
    // CLI rounds list values to 12 significant digits, and L_cluster's argument (κ*C_p − μ*) is a
    // difference that amplifies that rounding ~100-fold here: 1e-9 (the library's own test holds
    // R = haff_rate to 1e-12, tests/all/theory.rs).
    for scope in ["everywhere", "stability"] {
        let same = json(&[
            "--e",
            "0.25",
            "--phi",
            "0.1",
            "--cooling-rate",
            &format!("{haff}"),
            "--zeta-scope",
            scope,
        ]);
        assert_eq!(same.len(), plain.len());
        for (a, b) in same.iter().zip(&plain) {
            for k in CONTRACT_KEYS {
                assert!(a.get(k).is_some(), "{k} missing");
            }
            for k in ["l_vortex", "l_cluster", "eta", "kappa", "mu", "zeta0"] {
                let (x, y) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
                assert!((x - y).abs() <= 1e-9 * y.abs(), "{scope} {k}: {x} vs {y}");
            }
            assert_eq!(a["zeta_scope"], scope);
            assert!((a["cooling_rate"].as_f64().unwrap() - haff).abs() < 1e-11);
        }
    }
    // Two rates: two rows per point; haff_rate keeps the theory's value, cooling_rate the given
    // one. With the scope `stability` only ζ₀* in L ∝ 1/√ζ₀* changes: L(R) = L·√(haff/R).
    let rates = ["--cooling-rate", "0.25,0.3", "--zeta-scope", "stability"];
    let rows = json(&[POINT, &rates].concat());
    assert_eq!(rows.len(), 2);
    let l0 = plain[1]["l_vortex"].as_f64().unwrap();
    for (row, r) in rows.iter().zip([0.25, 0.3]) {
        assert_eq!(row["sonine"], "modified");
        assert!((row["haff_rate"].as_f64().unwrap() - haff).abs() < 1e-15);
        assert!((row["cooling_rate"].as_f64().unwrap() - r).abs() < 1e-15);
        let want = l0 * (haff / r).sqrt();
        let got = row["l_vortex"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
    }
    // The plain theory's rows say which rate they used.
    assert!((plain[0]["cooling_rate"].as_f64().unwrap() - haff).abs() < 1e-15);
    assert!(plain[0].get("zeta_scope").is_none());
}

#[test]
fn bad_cooling_rates() {
    for r in ["0", "-0.2", "abc", "nan"] {
        assert_bad(&["--cooling-rate", r], "--cooling-rate");
    }
    assert_bad(&["--zeta-scope", "stability"], "--zeta-scope");
    assert_bad(&["--cooling-rate", "0.3", "--plot", "x.svg"], "--plot");
}
