//! `granhcs-gpu bench`: the JSON contract of docs/output-contract.md, identities between its numbers, the
//! dem-gpu skip, every bad input (exit 2, one `error:` line naming the option), and the trade
//! (its CSV's engine column, dem-gpu's points, the Pareto front over both engines).

use serde_json::Value;

use crate::common::bin;

fn bench_json(args: &[&str]) -> Vec<Value> {
    let out = bin().arg("bench").args(args).output().unwrap();
    crate::common::assert_ok(&out, &format!("{args:?}"));
    let v: Value = serde_json::from_slice(&out.stdout).expect("bench --format json parses");
    v.as_array().expect("an array of records").clone()
}

const KEYS: [&str; 14] = [
    "engine",
    "adapter",
    "threads",
    "cores",
    "n",
    "phi",
    "e",
    "softness",
    "steps_per_contact",
    "precision",
    "collisions_per_s",
    "particle_steps_per_s",
    "wall_s_per_100cpp",
    "speedup",
];

#[test]
fn bench_json_has_the_contract_keys_and_its_numbers_are_consistent() {
    let n = 2096.0;
    let records = bench_json(&[
        "--engines",
        "edmd,dem-cpu",
        "--n",
        "2096",
        "--phi",
        "0.05",
        "--e",
        "0.4",
        "--cpp",
        "1",
        "--repeats",
        "1",
        "--threads",
        "1",
        "--format",
        "json",
    ]);
    assert_eq!(records.len(), 2);
    for r in &records {
        for k in KEYS {
            assert!(r.get(k).is_some(), "key {k} missing in {r}");
        }
        assert_eq!(r["n"], 2096);
        assert_eq!(r["threads"], 1);
        assert!(r["cores"].as_u64().unwrap() >= 1);
        // By definition wall_s_per_100cpp = 100 cpp · (N/2 collisions per cpp) / (collisions/s).
        let c = r["collisions_per_s"].as_f64().unwrap();
        let w = r["wall_s_per_100cpp"].as_f64().unwrap();
        assert!(c > 0.0 && w > 0.0, "{r}");
        assert!((w * c / (50.0 * n) - 1.0).abs() < 1e-9, "{r}");
    }
    let (edmd, dem) = (&records[0], &records[1]);
    assert_eq!(edmd["engine"], "edmd");
    assert!(edmd["particle_steps_per_s"].is_null() && edmd["softness"].is_null());
    assert_eq!(edmd["speedup"].as_f64().unwrap(), 1.0);
    assert_eq!(dem["engine"], "dem-cpu");
    assert_eq!(dem["adapter"], "cpu");
    assert_eq!(dem["precision"], "f64");
    let ratio =
        edmd["wall_s_per_100cpp"].as_f64().unwrap() / dem["wall_s_per_100cpp"].as_f64().unwrap();
    assert!((dem["speedup"].as_f64().unwrap() / ratio - 1.0).abs() < 1e-9);
    // One cpp is about t_E = t_c/ε = S·dt/ε, so a dem collision costs 2S/ε particle-steps
    // (N particle-steps per step, N/2 collisions per cpp): 4000 at the defaults ε = 0.01, S = 20. The measured
    // frequency differs from Enskog's ω_E by the a2 correction (≈ 1.5%) and the softness (≈ 1%);
    // the window's ≥ 1 cpp holds ≥ 1048 collisions (±3%), so 10% is over three standard errors.
    // (At N = 500 a finite-size offset of about +5% adds to it.)
    let per_collision =
        dem["particle_steps_per_s"].as_f64().unwrap() / dem["collisions_per_s"].as_f64().unwrap();
    use granhcs_gpu::dem::config::{DEFAULT_SOFTNESS, DEFAULT_STEPS_PER_CONTACT};
    let expected = 2.0 * DEFAULT_STEPS_PER_CONTACT / DEFAULT_SOFTNESS;
    assert!(
        (per_collision / expected - 1.0).abs() < 0.1,
        "{per_collision} particle-steps per collision, expected ≈ {expected}"
    );
}

#[test]
fn bench_table_lists_every_engine_and_says_why_dem_gpu_was_skipped() {
    // Without the gpu feature, or with no adapter, dem-gpu is skipped with the reason; with an
    // adapter (lavapipe here) it runs, and its line shows the adapter's name.
    let out = bin()
        .args([
            "bench",
            "--engines",
            "edmd,dem-gpu",
            "--n",
            "500",
            "--cpp",
            "0.1",
            "--warmup-cpp",
            "0",
            "--repeats",
            "1",
        ])
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "bench");
    let table = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(table.contains("speedup"), "{table}");
    let gpu_line = table
        .lines()
        .find(|l| l.starts_with("dem-gpu ") && l.contains(" 500 "))
        .expect("a dem-gpu line");
    if gpu_line.contains("skipped:") {
        assert!(stderr.contains("dem-gpu was skipped"), "{stderr}");
    } else {
        assert!(gpu_line.contains('×'), "{gpu_line}");
    }
}

#[test]
fn bench_refuses_bad_input_naming_the_option() {
    for (args, option) in [
        (&["--engines", "edmd,lammps"][..], "--engines"),
        (&["--n", "1.5"], "--n"),
        (&["--n", "1"], "--n"),
        (&["--n", "10", "--phi", "0.3"], "--n"),
        (&["--phi", "0.6"], "--phi"),
        (&["--e", "0"], "--e"),
        (&["--softness", "0"], "--softness"),
        (&["--steps-per-contact", "2"], "--steps-per-contact"),
        (&["--precision", "f16"], "--precision"),
        (&["--threads", "0"], "--threads"),
        (&["--cpp", "-1"], "--cpp"),
        (&["--repeats", "0"], "--repeats"),
        (&["--seeds", "3"], "--seeds"),
        (&["--trade"], "--out"),
        (&["--trade", "--out", "x", "--phi", "0.05,0.1"], "--n"),
        (
            &["--trade", "--out", "x", "--trade-engines", "edmd"],
            "--trade-engines",
        ),
        (
            &["--trade", "--out", "x", "--trade-engines", "dem-cpu,lammps"],
            "--trade-engines",
        ),
        (&["--trade-engines", "dem-cpu"], "--trade-engines"),
        (&["--replot"], "--replot"),
        (
            &["--trade", "--out", "x", "--adapter", "no-such-adapter"],
            "--adapter",
        ),
        (
            &["--trade", "--out", "x", "--engines", "dem-cpu"],
            "--engines",
        ),
    ] {
        let out = bin().arg("bench").args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("error:") && err.contains(option),
            "{args:?}: {err}"
        );
    }
}

/// bench admits its plan through the one admission, as `run` does, before melting anything:
/// windows of `--cpp 100000` (bench's largest) at N = 10⁷ on edmd are predicted at 26 days
/// (22.7 s per cpp in the cost model), beyond the 7-day bound, and refused in one line naming
/// --cpp and `--no-time-limit`, within milliseconds. (Its memory case, 10⁷ spheres at φ = 0.001
/// refused for a 25.8 GB placement grid, is gone with the cap on cells: that plan now needs
/// 3.1 GB, its grids at most 16 cells per particle, engine/admission.rs; and bench takes no N
/// above 10⁷, which fits this machine class on every engine.)
#[test]
fn bench_refuses_a_plan_beyond_the_time_bound() {
    let out = bin()
        .args([
            "bench",
            "--engines",
            "edmd",
            "--n",
            "10000000",
            "--cpp",
            "100000",
        ])
        .output()
        .unwrap();
    crate::common::assert_refused(&out, "--cpp:", "7-day bound");
    crate::common::assert_refused(&out, "--cpp:", "--no-time-limit");
}

/// `--max-neighbours` (shared with `run` and `scan`, and now handed to bench's dem engines) is
/// checked as `run` checks it: refused at 0, naming it, in one line with exit 2.
#[test]
fn bench_checks_max_neighbours_like_run() {
    let out = bin()
        .args(["bench", "--engines", "dem-cpu", "--max-neighbours", "0"])
        .output()
        .unwrap();
    crate::common::assert_refused(&out, "", "--max-neighbours");
}

/// The trade's bookkeeping on planted points: the standard error of the mean, the Pareto front
/// (a point is on it unless another is at most as costly and as wrong, and better in one), and
/// the default rule (cheapest point within the tolerance at two standard errors).
#[test]
fn the_trade_marks_the_pareto_front_and_picks_the_cheapest_accurate_point() {
    use granhcs_gpu::bench::trade::pareto::{choose_default, choose_default_for, mark_pareto};
    use granhcs_gpu::bench::trade::{Estimate, Observables, TradePoint};
    use granhcs_gpu::precision::Precision;
    use granhcs_gpu::protocol::engine::EngineKind;
    // Samples 1, 2, 3: mean 2, sample variance 1, standard error 1/√3.
    let e = Estimate::of(&[1.0, 2.0, 3.0]);
    assert!((e.mean - 2.0).abs() < 1e-15 && (e.se - 1.0 / 3f64.sqrt()).abs() < 1e-15);
    let point = |cost: f64, haff: f64, se: f64| TradePoint {
        engine: EngineKind::DemCpu,
        softness: 0.01,
        steps_per_contact: 20.0,
        precision: Precision::F64,
        dem: Observables::default(),
        haff_error: Estimate { mean: haff, se },
        a2_error: Estimate::default(),
        frequency_error: Estimate { mean: 0.0, se: 0.0 },
        cpu_s_per_100cpp: cost,
        particle_steps_per_cpu_s: 1.0,
        pareto: false,
    };
    // (cost, error): A (1, 3%) front, B (2, 1%) front, C (3, 2%) dominated by B, D (4, 0.5%) front.
    let mut pts = vec![
        point(1.0, -0.03, 0.001),
        point(2.0, 0.01, 0.004),
        point(3.0, -0.02, 0.001),
        point(4.0, 0.005, 0.001),
    ];
    mark_pareto(&mut pts);
    let front: Vec<bool> = pts.iter().map(|p| p.pareto).collect();
    assert_eq!(front, [true, true, false, true]);
    // Within 2% at 2 se: B (1% + 0.8%) and D qualify, A and C do not; B is cheaper.
    assert_eq!(choose_default(&pts, 0.02).unwrap().cpu_s_per_100cpp, 2.0);
    // Within 1.5%: B's 1.8% fails, D remains.
    assert_eq!(choose_default(&pts, 0.015).unwrap().cpu_s_per_100cpp, 4.0);
    assert!(choose_default(&pts, 0.001).is_none());
    // Both engines' points form one front. dem-gpu: E (5, 0.2%) is on it (the most accurate),
    // F (2.5, 1%) is dominated by dem-cpu's B (2, 1%), G (0.5, 5%) is on it (the cheapest);
    // dem-cpu's H (0.6, 6%) is dominated by dem-gpu's G alone, and A, B, D stay on it.
    let gpu = |cost, haff| TradePoint {
        engine: EngineKind::DemGpu,
        ..point(cost, haff, 0.0)
    };
    pts.extend([
        gpu(5.0, 0.002),
        gpu(2.5, 0.01),
        gpu(0.5, 0.05),
        point(0.6, 0.06, 0.0),
    ]);
    mark_pareto(&mut pts);
    let front: Vec<bool> = pts.iter().map(|p| p.pareto).collect();
    assert_eq!(front, [true, true, false, true, true, false, true, false]);
    // The default rule per engine: dem-gpu's E and F are within 2% (F: 1%, se 0), F is cheaper;
    // dem-cpu's choice is B as before.
    let g = choose_default_for(&pts, EngineKind::DemGpu, 0.02).unwrap();
    assert_eq!((g.engine, g.cpu_s_per_100cpp), (EngineKind::DemGpu, 2.5));
    let c = choose_default_for(&pts, EngineKind::DemCpu, 0.02).unwrap();
    assert_eq!((c.engine, c.cpu_s_per_100cpp), (EngineKind::DemCpu, 2.0));
}

type CsvRow = std::collections::HashMap<String, String>;

/// A tiny trade (N = 500, ε = 0.1, S = 10, 2 cpp) through the command line, returning the rows
/// of trade.csv as header → value maps. `extra` adds flags.
fn tiny_trade(dir: &std::path::Path, extra: &[&str]) -> Vec<CsvRow> {
    tiny_trade_with(dir, extra, &[]).0
}

/// [`tiny_trade`] with environment variables `env`; also returns stderr.
fn tiny_trade_with(
    dir: &std::path::Path,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (Vec<CsvRow>, String) {
    let out = bin()
        .envs(env.iter().copied())
        .args(crate::common::quick_trade("500"))
        .arg("--out")
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    crate::common::assert_ok(&out, &format!("{extra:?}"));
    for f in ["trade.csv", "trade.md", "pareto.svg", "pareto.png"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let text = std::fs::read_to_string(dir.join("trade.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert_eq!(header, granhcs_gpu::bench::trade::csv::CSV_HEADER);
    let keys: Vec<&str> = header.split(',').collect();
    let rows = lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(v.len(), keys.len(), "{l}");
            keys.iter()
                .zip(v)
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        })
        .collect();
    (rows, String::from_utf8_lossy(&out.stderr).into_owned())
}

fn number(row: &CsvRow, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

#[test]
fn the_trade_csv_names_the_engine_of_every_row() {
    let dir = std::env::temp_dir().join(format!("granhcs-trade-cpu-{}", std::process::id()));
    let rows = tiny_trade(&dir, &["--trade-engines", "dem-cpu", "--precision", "f64"]);
    let engines: Vec<&str> = rows.iter().map(|r| r["engine"].as_str()).collect();
    assert_eq!(engines, ["edmd", "dem-cpu"]);
    let dem = &rows[1];
    assert_eq!(
        (dem["softness"].as_str(), dem["precision"].as_str()),
        ("0.1", "f64")
    );
    // error = max(|Haff error|, |ν error|) by definition; the cost is positive.
    let e = number(dem, "error");
    let (h, f) = (number(dem, "haff_error"), number(dem, "frequency_error"));
    assert!(e.is_finite() && e == h.abs().max(f.abs()), "{dem:?}");
    assert!(number(dem, "cpu_s_per_100cpp") > 0.0);
    let md = std::fs::read_to_string(dir.join("trade.md")).unwrap();
    assert!(md.contains("| dem-cpu | 0.1 | 10 | f64 |"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--replot` redraws the plot from trade.csv alone, and the CSV reads back to itself: reading
/// it and writing it again gives the same text, digit for digit (Rust prints the shortest
/// decimal that parses back to the same f64).
#[test]
fn the_trade_csv_reads_back_and_replots() {
    let dir = std::env::temp_dir().join(format!("granhcs-trade-replot-{}", std::process::id()));
    tiny_trade(&dir, &["--trade-engines", "dem-cpu"]);
    let text = std::fs::read_to_string(dir.join("trade.csv")).unwrap();
    use granhcs_gpu::bench::plan::System;
    use granhcs_gpu::bench::trade;
    let system = System {
        n: 500,
        phi: 0.05,
        e: 0.4,
    };
    let back = trade::csv::read_csv(&text, system).unwrap();
    assert_eq!(back.points.len(), 2);
    assert_eq!(trade::csv::csv(&back), text);
    assert!(trade::csv::read_csv("engine,x\n", system).is_err());
    for f in ["pareto.svg", "pareto.png"] {
        std::fs::remove_file(dir.join(f)).unwrap();
    }
    let out = bin()
        .args(["bench", "--trade", "--replot", "--n", "500", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "bench");
    for f in ["pareto.svg", "pareto.png"] {
        assert!(dir.join(f).is_file(), "{f} not redrawn");
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("trade.csv")).unwrap(),
        text
    );
    // Without a trade.csv: one error line naming --replot.
    let empty = dir.join("none");
    let out = bin()
        .args(["bench", "--trade", "--replot", "--out"])
        .arg(&empty)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error:") && err.contains("--replot") && err.trim().lines().count() == 1,
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without an adapter (the Vulkan loader pointed at no driver) the default engines shrink to
/// dem-cpu with one note saying why; where an adapter opens anyway (another backend), dem-gpu's
/// rows are there instead.
#[test]
fn the_trade_without_an_adapter_runs_dem_cpu_and_says_dem_gpu_was_skipped() {
    let dir = std::env::temp_dir().join(format!("granhcs-trade-noadapter-{}", std::process::id()));
    let (rows, stderr) = tiny_trade_with(
        &dir,
        &["--precision", "f64"],
        &[
            ("VK_ICD_FILENAMES", "/nonexistent.json"),
            ("VK_DRIVER_FILES", "/nonexistent.json"),
        ],
    );
    let engines: Vec<&str> = rows.iter().map(|r| r["engine"].as_str()).collect();
    if stderr.contains("dem-gpu was skipped") {
        assert_eq!(engines, ["edmd", "dem-cpu"], "{stderr}");
        assert_eq!(stderr.matches("dem-gpu was skipped").count(), 1, "{stderr}");
    } else {
        assert_eq!(engines, ["edmd", "dem-cpu", "dem-gpu"], "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// dem-gpu in the trade on the adapter (lavapipe here): its rows are filled and finite, and its
/// Haff rate agrees with dem-cpu's on the same melted state. Both integrate the same model with
/// the same scheme; even if rounding (f32 on both) decorrelates the trajectories within 2 cpp, a
/// single N = 500 replica's Haff rate over 2 cpp scatters by about 2.3% (edmd's two seeds here: a
/// standard error of 1.6% of the mean), so two independent ones differ by under 10% (3 standard
/// deviations of the difference); a broken GPU path (no contacts, no rescale) misses by far more.
#[cfg(feature = "gpu")]
#[test]
fn the_trade_runs_dem_gpu_and_its_errors_are_finite() {
    let Some(_gpu) = crate::common::gpu_or_skip("the_trade_runs_dem_gpu_and_its_errors_are_finite")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("granhcs-trade-gpu-{}", std::process::id()));
    let rows = tiny_trade(
        &dir,
        &["--trade-engines", "dem-cpu,dem-gpu", "--precision", "f32"],
    );
    let engines: Vec<&str> = rows.iter().map(|r| r["engine"].as_str()).collect();
    assert_eq!(engines, ["edmd", "dem-cpu", "dem-gpu"]);
    let (cpu, gpu) = (&rows[1], &rows[2]);
    for key in [
        "haff_error",
        "a2_error",
        "frequency_error",
        "error",
        "cpu_s_per_100cpp",
    ] {
        assert!(number(gpu, key).is_finite(), "{key}: {gpu:?}");
    }
    assert!(number(gpu, "cpu_s_per_100cpp") > 0.0);
    let (hc, hg) = (number(cpu, "haff_rate"), number(gpu, "haff_rate"));
    assert!((hg / hc - 1.0).abs() < 0.1, "dem-gpu {hg}, dem-cpu {hc}");
    let md = std::fs::read_to_string(dir.join("trade.md")).unwrap();
    assert!(md.contains("| dem-gpu | 0.1 | 10 | f32 |"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}
