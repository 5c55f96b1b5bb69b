//! `run --backend dem-cpu | dem-gpu`: the output contract (result.json keys, timeseries.csv
//! header), replicas (folders, replicas.jsonl, equal to single runs), options refused with exit 2
//! naming the option, and a short sanity comparison with edmd. Kept small: lavapipe is slow.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

/// A scratch folder under Cargo's test temp dir, removed when dropped.
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("run_dem-{name}"));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granhcs-gpu"))
}

fn run(args: &[&str]) -> Output {
    let out = bin().arg("run").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "run {args:?} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A short, soft, coarse dem scene: 250 spheres, 4 cpp at ε = 0.05, S = 20 (400 steps per cpp).
const SMALL: &[&str] = &[
    "--e",
    "0.8",
    "--phi",
    "0.05",
    "--n",
    "250",
    "--cpp",
    "4",
    "--sample-every",
    "1",
    "--softness",
    "0.05",
    "--steps-per-contact",
    "20",
];

const CONTRACT: &[&str] = &[
    "engine",
    "adapter",
    "seed",
    "e",
    "phi",
    "n",
    "l_over_d",
    "cpp_reached",
    "collapsed",
    "wall_s",
    "scene",
    "version",
    "git_rev",
    "vortex",
    "cluster",
];
const DEM_KEYS: &[&str] = &[
    "steps",
    "dt",
    "softness",
    "steps_per_contact",
    "precision",
    "collisions",
    "particle_steps_per_s",
];

fn check_contract(dir: &Path, engine: &str, precision: &str) -> Value {
    let r = read_json(&dir.join("result.json"));
    for k in CONTRACT.iter().chain(DEM_KEYS) {
        assert!(
            r.get(*k).is_some_and(|v| !v.is_null()),
            "result.json lacks {k}: {r}"
        );
    }
    for mode in ["vortex", "cluster"] {
        for k in ["unstable", "onset_cpp", "mean_pct_diff", "shell"] {
            assert!(r[mode].get(k).is_some(), "{mode} lacks {k}");
        }
    }
    assert_eq!(r["engine"], engine);
    assert_eq!(r["precision"], precision);
    assert!(r["cpp_reached"].as_f64().unwrap() >= 4.0);
    assert!(r["steps"].as_u64().unwrap() > 1000);
    assert!(r["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for c in ["cpp", "time", "temperature", "a2", "R1", "R4", "P1", "P4"] {
        assert!(
            header.split(',').any(|h| h == c),
            "no column {c} in {header}"
        );
    }
    assert_eq!(csv.lines().count(), 1 + 5, "samples at cpp 0..=4");
    r
}

#[test]
fn run_dem_cpu_writes_the_whole_contract() {
    let dir = Scratch::new("t1");
    let out = dir.path().to_str().unwrap();
    run(&[&["--backend", "dem-cpu", "--out", out], SMALL].concat());
    check_contract(dir.path(), "dem-cpu", "f64");
}

#[test]
fn run_dem_cpu_replicas_write_folders_and_lines_equal_to_single_runs() {
    let dir = Scratch::new("t2");
    let batch = dir.path().join("batch");
    run(&[
        &[
            "--backend",
            "dem-cpu",
            "--replicas",
            "2",
            "--out",
            batch.to_str().unwrap(),
        ],
        SMALL,
    ]
    .concat());
    let lines: Vec<Value> = std::fs::read_to_string(batch.join("replicas.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for (r, line) in lines.iter().enumerate() {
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
            "softness",
            "steps_per_contact",
            "precision",
        ] {
            assert!(line.get(k).is_some(), "line {r} lacks {k}");
        }
        assert_eq!(line["replica"], r);
        assert_eq!(line["seed"], 1 + r as u64);
        let single = dir.path().join(format!("single-{r}"));
        let seed = (1 + r).to_string();
        run(&[
            &[
                "--backend",
                "dem-cpu",
                "--seed",
                &seed,
                "--out",
                single.to_str().unwrap(),
            ],
            SMALL,
        ]
        .concat());
        let a = check_contract(&batch.join(format!("replica-{r:03}")), "dem-cpu", "f64");
        let b = read_json(&single.join("result.json"));
        for k in [
            "collisions",
            "steps",
            "cpp_reached",
            "haff_rate_measured",
            "a2_mean",
        ] {
            assert_eq!(a[k], b[k], "replica {r}: {k} differs from the single run");
        }
    }
}

#[test]
fn run_dem_options_are_refused_with_exit_2_naming_the_option() {
    let cases: &[(&[&str], &str)] = &[
        (&["--backend", "dem-cpu", "--softness", "0"], "--softness"),
        (&["--backend", "dem-cpu", "--softness", "nan"], "--softness"),
        (
            &["--backend", "dem-cpu", "--steps-per-contact", "1"],
            "--steps-per-contact",
        ),
        (
            &["--backend", "dem-cpu", "--max-neighbours", "0"],
            "--max-neighbours",
        ),
        (&["--backend", "dem-cpu", "--tc", "1e-4"], "--tc"),
        (&["--backend", "dem-cpu", "--queue", "heap"], "--queue"),
        (&["--backend", "dem-cpu", "--adapter", "x"], "--adapter"),
        (&["--backend", "dem-cpu", "--replicas", "0"], "--replicas"),
        (&["--backend", "dem-cpu", "--replicas", "2"], "--replicas"),
        (&["--backend", "edmd", "--softness", "0.01"], "--softness"),
        (&["--backend", "edmd", "--precision", "f32"], "--precision"),
        (&["--steps-per-contact", "50"], "--steps-per-contact"),
        #[cfg(not(feature = "gpu"))]
        (&["--backend", "dem-gpu"], "--backend"),
    ];
    for (args, option) in cases {
        let out = bin().arg("run").args(*args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(option),
            "{args:?}: '{err}' does not name {option}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
    }
}

#[test]
fn run_auto_says_which_engine_and_why() {
    let out = run(&["--n", "250", "--cpp", "1", "--no-spectra"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("engine: edmd (auto: predicted"), "{text}");
}

/// dem-cpu against edmd on the same melted state (N = 500, e = 0.8, 20 cpp): cooling rate per cpp
/// and collision frequency within a tolerance from the scatter of so short a run (the rigorous
/// comparison is the ignored validation in this file).
#[test]
fn run_dem_cpu_cooling_and_collision_frequency_are_sane_against_edmd() {
    let dir = Scratch::new("t3");
    let common = [
        "--e",
        "0.8",
        "--phi",
        "0.05",
        "--n",
        "500",
        "--cpp",
        "20",
        "--sample-every",
        "2",
        "--no-spectra",
    ];
    let mut res = Vec::new();
    for engine in ["edmd", "dem-cpu"] {
        let d = dir.path().join(engine);
        run(&[
            &["--backend", engine, "--out", d.to_str().unwrap()],
            &common[..],
        ]
        .concat());
        let r = read_json(&d.join("result.json"));
        let csv = std::fs::read_to_string(d.join("timeseries.csv")).unwrap();
        let row1: Vec<f64> = csv
            .lines()
            .nth(2)
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        // cpp per unit physical time over the first 2 cpp (T ≈ T0 there).
        let frequency = row1[0] / row1[1];
        res.push((r["haff_rate_measured"].as_f64().unwrap(), frequency));
    }
    let (edmd, dem) = (res[0], res[1]);
    assert!(
        (dem.0 / edmd.0 - 1.0).abs() < 0.1,
        "cooling rates {edmd:?} {dem:?}"
    );
    assert!(
        (dem.1 / edmd.1 - 1.0).abs() < 0.15,
        "collision frequencies {edmd:?} {dem:?}"
    );
}

#[cfg(feature = "gpu")]
mod gpu {
    use super::*;
    use crate::common::gpu_or_skip;

    #[test]
    fn run_dem_gpu_writes_the_whole_contract_and_a_batch_matches_single_runs() {
        // Holding the lock keeps GPU work serial (the binary opens its own device).
        let Some(_ctx) =
            gpu_or_skip("run_dem_gpu_writes_the_whole_contract_and_a_batch_matches_single_runs")
        else {
            return;
        };
        let dir = Scratch::new("t4");
        let single = dir.path().join("single");
        run(&[
            &["--backend", "dem-gpu", "--out", single.to_str().unwrap()],
            SMALL,
        ]
        .concat());
        let a = check_contract(&single, "dem-gpu", "f32");
        let batch = dir.path().join("batch");
        run(&[
            &[
                "--backend",
                "dem-gpu",
                "--replicas",
                "2",
                "--out",
                batch.to_str().unwrap(),
            ],
            SMALL,
        ]
        .concat());
        let lines = std::fs::read_to_string(batch.join("replicas.jsonl")).unwrap();
        assert_eq!(lines.lines().count(), 2);
        let b = check_contract(&batch.join("replica-000"), "dem-gpu", "f32");
        check_contract(&batch.join("replica-001"), "dem-gpu", "f32");
        assert_eq!(b["batch_replicas"], 2);
        // Replica 0 of the batch is the single run with seed 1, up to f32 round-off (atomics
        // order) amplified by 4 cpp of chaos, and the batch's sampling at the slowest replica.
        let (ha, hb) = (
            a["haff_rate_measured"].as_f64().unwrap(),
            b["haff_rate_measured"].as_f64().unwrap(),
        );
        assert!((ha / hb - 1.0).abs() < 0.05, "cooling rates {ha} {hb}");
        assert_eq!(a["cluster"]["unstable"], b["cluster"]["unstable"]);
        assert_eq!(a["vortex"]["unstable"], b["vortex"]["unstable"]);
    }
}

/// Reduced collision frequency ν/√T: Σ Δcpp / Σ Δt·√(T̄) over the samples (T̄ the geometric mean
/// of the interval's ends), which removes the cooling.
fn reduced_frequency(rows: &[granhcs_gpu::protocol::Row]) -> f64 {
    let (mut c, mut t) = (0.0, 0.0);
    for w in rows.windows(2) {
        c += w[1].cpp - w[0].cpp;
        t += (w[1].time - w[0].time) * (w[0].temperature * w[1].temperature).powf(0.25);
    }
    c / t
}

/// issue 5 item 4: dem-cpu (ε = 0.01, S = 50, f64) against edmd from the same melted states,
/// N = 2096, φ = 0.05, 40 cpp, 3 seeds each: Haff rate per cpp within 2%, a2 (e = 0.4, from
/// 10 cpp) within 0.01, reduced collision frequency within 2%. Prints the table; the last
/// results are in TESTING.md.
#[test]
#[ignore = "validation: dem-cpu against edmd, about 2 minutes"]
fn validate_dem_cpu_against_edmd_haff_rate_a2_and_collision_frequency() {
    use granhcs_gpu::protocol::dem::{
        cpu_engine, melted_state, run_dem, DemPrecision, DemSettings,
    };
    use granhcs_gpu::protocol::{log_temperature_slope, mean_a2, run_edmd, Scene};
    let softnesses: Vec<f64> = std::env::var("GRANHCS_SOFTNESS")
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![0.01]);
    let mut failures = Vec::new();
    for e in [0.4, 0.8] {
        for &softness in &softnesses {
            let (mut ed, mut dm) = ([0.0; 3], [0.0; 3]);
            let seeds = 3;
            for seed in 1..=seeds {
                let scene = Scene {
                    e,
                    phi: 0.05,
                    n: Some(2096),
                    cpp: 40.0,
                    sample_every: 1.0,
                    spectra: false,
                    seed,
                    ..Scene::default()
                };
                let scene = scene.resolve().unwrap();
                let (edmd, _) = run_edmd(&scene, None, &mut [], &mut |_| {}).unwrap();
                let (state, melt) = melted_state(&scene, seed, None).unwrap();
                let settings = DemSettings {
                    softness,
                    steps_per_contact: 50.0,
                    precision: DemPrecision::F64,
                    max_neighbours: None,
                };
                let mut engine = cpu_engine(&state, e, &settings).unwrap();
                let (dem, _) = run_dem(
                    &scene,
                    engine.as_mut(),
                    &mut [Vec::new()],
                    &[melt],
                    &mut |_| {},
                )
                .unwrap()
                .swap_remove(0);
                for (acc, rec) in [(&mut ed, &edmd), (&mut dm, &dem)] {
                    acc[0] += -log_temperature_slope(&rec.rows, 0.0, 40.0).unwrap() / seeds as f64;
                    acc[1] += mean_a2(&rec.rows, 10.0, 40.0).unwrap() / seeds as f64;
                    acc[2] += reduced_frequency(&rec.rows) / seeds as f64;
                }
            }
            let d_rate = dm[0] / ed[0] - 1.0;
            let d_a2 = dm[1] - ed[1];
            let d_freq = dm[2] / ed[2] - 1.0;
            println!(
                "e = {e}, eps = {softness}: haff edmd {:.5} dem {:.5} ({:+.2}%), a2 edmd {:.4} dem {:.4} ({d_a2:+.4}), nu/sqrtT edmd {:.4} dem {:.4} ({:+.2}%)",
                ed[0], dm[0], 100.0 * d_rate, ed[1], dm[1], ed[2], dm[2], 100.0 * d_freq
            );
            if softness == 0.01
                && (d_rate.abs() > 0.02 || d_freq.abs() > 0.02 || (e == 0.4 && d_a2.abs() > 0.01))
            {
                failures.push((e, d_rate, d_a2, d_freq));
            }
        }
    }
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}
