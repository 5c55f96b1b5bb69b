//! `run --backend dem-cpu | dem-gpu`: the output contract (result.json keys, timeseries.csv
//! header), replicas (folders, replicas.jsonl, equal to single runs), options refused with exit 2
//! naming the option, and a short sanity comparison with edmd. Kept small: lavapipe is slow.

use std::path::Path;
use std::process::Output;

use serde_json::Value;

/// A scratch folder under Cargo's test temp dir, removed when dropped.
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let p = crate::common::scratch_root().join(format!("run_dem-{name}"));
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

use crate::common::{bin, read_json};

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

/// `run --backend BACKEND EXTRA --out OUT` of the [`SMALL`] scene.
fn run_small(backend: &str, extra: &[&str], out: &Path) -> Output {
    let out = out.to_str().unwrap();
    run(&[&["--backend", backend], extra, &["--out", out], SMALL].concat())
}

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
    for k in crate::common::RESULT_KEYS.iter().chain(DEM_KEYS) {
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
    run_small("dem-cpu", &[], dir.path());
    check_contract(dir.path(), "dem-cpu", "f64");
}

#[test]
fn run_dem_cpu_replicas_write_folders_and_lines_equal_to_single_runs() {
    let dir = Scratch::new("t2");
    let batch = dir.path().join("batch");
    run_small("dem-cpu", &["--replicas", "2"], &batch);
    let lines: Vec<Value> = std::fs::read_to_string(batch.join("replicas.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for (r, line) in lines.iter().enumerate() {
        let dem_keys = ["softness", "steps_per_contact", "precision"];
        for k in crate::common::REPLICA_LINE_KEYS.iter().chain(&dem_keys) {
            assert!(line.get(k).is_some(), "line {r} lacks {k}");
        }
        assert_eq!(line["replica"], r);
        assert_eq!(line["seed"], 1 + r as u64);
        let single = dir.path().join(format!("single-{r}"));
        let seed = (1 + r).to_string();
        run_small("dem-cpu", &["--seed", &seed], &single);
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
    let out = run(&[
        "--n",
        "250",
        "--cpp",
        "1",
        "--sample-every",
        "1",
        "--no-spectra",
    ]);
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains("auto chose edmd, the fastest engine for N = 250: predicted"),
        "{text}"
    );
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
        run_small("dem-gpu", &[], &single);
        let a = check_contract(&single, "dem-gpu", "f32");
        let batch = dir.path().join("batch");
        run_small("dem-gpu", &["--replicas", "2"], &batch);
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

/// Mean and standard error over replicas.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let m = v.len() as f64;
    let mean = v.iter().sum::<f64>() / m;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
    (mean, (var / m).sqrt())
}

/// What one replica of one engine measured: Haff rate per cpp over the whole run, a2 and the
/// reduced collision frequency from `from_cpp`, and R(1..=4), P(1..=4) averaged over the samples
/// from `from_cpp` (empty without spectra).
struct ReplicaMeasure {
    haff: f64,
    a2: f64,
    frequency: f64,
    spectra: Vec<f64>,
}

fn measure(rows: &[granhcs_gpu::protocol::Row], from_cpp: f64, to_cpp: f64) -> ReplicaMeasure {
    use granhcs_gpu::protocol::{log_temperature_slope, mean_a2};
    let late: Vec<_> = rows.iter().filter(|r| r.cpp >= from_cpp).collect();
    let width = late.first().map_or(0, |r| r.extra.len());
    let spectra = (0..width)
        .map(|c| late.iter().map(|r| r.extra[c]).sum::<f64>() / late.len() as f64)
        .collect();
    ReplicaMeasure {
        haff: -log_temperature_slope(rows, 0.0, to_cpp).unwrap(),
        a2: mean_a2(rows, from_cpp, to_cpp).unwrap(),
        frequency: crate::common::reduced_frequency(rows),
        spectra,
    }
}

/// One validation system: (φ, e, box, replicas, cpp). Boxes below the smaller critical length
/// of `granhcs-gpu theory --sonine standard` stay homogeneous: φ = 0.05, N = 2096 (L = 28.0
/// against L_vortex = 29.5 at e = 0.4, 42.2 at e = 0.8); φ = 0.15, L = 8 (N = 147) at e = 0.4
/// (L_vortex = 8.84) and L = 12 (N = 495) at e = 0.8 (L_vortex = 14.0). The small φ = 0.15
/// boxes need more replicas and cpp: a2 of N = 147 spheres scatters by about 0.1 per sample.
struct System {
    phi: f64,
    e: f64,
    n: Option<usize>,
    l_over_d: Option<f64>,
    seeds: u64,
    cpp: f64,
}

const SYSTEMS: [System; 4] = [
    System {
        phi: 0.05,
        e: 0.4,
        n: Some(2096),
        l_over_d: None,
        seeds: 6,
        cpp: 40.0,
    },
    System {
        phi: 0.05,
        e: 0.8,
        n: Some(2096),
        l_over_d: None,
        seeds: 6,
        cpp: 40.0,
    },
    System {
        phi: 0.15,
        e: 0.4,
        n: None,
        l_over_d: Some(8.0),
        seeds: 32,
        cpp: 100.0,
    },
    System {
        phi: 0.15,
        e: 0.8,
        n: None,
        l_over_d: Some(12.0),
        seeds: 12,
        cpp: 100.0,
    },
];

/// R(s) and P(s)/T for s = 1..=4 at every sample, T the temperature of the sampled (rescaled)
/// velocities. P is quadratic in the velocities: edmd rescales every cpp and samples just before
/// a rescale (T ≈ e^{−0.25} at e = 0.4), dem every 10 steps (T ≈ 1), so raw P(s) differ by that
/// factor (+29% at e = 0.4, measured) while P(s)/T is the same physics.
struct ReducedSpectra;

impl granhcs_gpu::protocol::Observer for ReducedSpectra {
    fn name(&self) -> &str {
        "reduced spectra"
    }
    fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = (1..=4).map(|s| format!("R{s}")).collect();
        c.extend((1..=4).map(|s| format!("P{s}/T")));
        c
    }
    fn sample(&mut self, sample: &granhcs_gpu::protocol::Sample<'_>) -> Result<Vec<f64>, String> {
        let sp = granhcs_gpu::spectra::spectra(sample.state, 4, granhcs_gpu::spectra::Method::Auto)
            .map_err(|e| e.to_string())?;
        let t = sample.state.temperature();
        let mut row = sp.r.clone();
        row.extend(sp.p.iter().map(|p| p / t));
        Ok(row)
    }
}

/// A comma list from the environment variable `name`, or `default`.
fn env_list(name: &str, default: &[f64]) -> Vec<f64> {
    std::env::var(name)
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| default.to_vec())
}

/// issue 5 item 4: dem-cpu (f64) against edmd from the same melted states, replica by replica,
/// in the four [`SYSTEMS`] (φ = 0.05 and 0.15, e = 0.4 and 0.8, homogeneous boxes). At ε = 0.01,
/// S = 50 it asserts: Haff rate per cpp (−d ln T/d cpp, least squares over the run) within 2%,
/// a2 at e = 0.4 (mean from 10 cpp) within 0.01, the reduced collision frequency ν/√T within 2%
/// (the tolerances of issue 5), and R(s), P(s)/T for s = 1..3 (time means from 10 cpp) within
/// their replica scatter: |Δ| below 4 standard errors of the difference of the two engines'
/// replica means (24 comparisons; with about 10–60 degrees of freedom a 4σ bound gives a false
/// alarm in a few % of runs, a systematic difference of one replica σ is caught at φ = 0.15).
/// Prints the table; the last results are in TESTING.md and BENCHMARKS.md.
///
/// `GRANHCS_PHI=0.05` (or 0.15) picks the systems, `GRANHCS_SOFTNESS=0.1,0.03` and
/// `GRANHCS_STEPS=10,20,100` run other ε and S (asserted only at ε = 0.01, S = 50; the spectra
/// only there).
#[test]
#[ignore = "validation: dem-cpu against edmd at phi 0.05 and 0.15, about 70 s on 2 idle cores"]
fn validate_dem_cpu_against_edmd_haff_rate_a2_and_collision_frequency() {
    // cargo test --release --test all validate_dem_cpu_against_edmd -- --ignored --nocapture
    use granhcs_gpu::engine::dem_cpu::cpu_engine;
    use granhcs_gpu::engine::edmd::{melted_state, run_edmd};
    use granhcs_gpu::precision::Precision;
    use granhcs_gpu::protocol::{run_engine, Observer, Scene};
    use rayon::prelude::*;
    let phis = env_list("GRANHCS_PHI", &[0.05, 0.15]);
    let softnesses = env_list("GRANHCS_SOFTNESS", &[0.01]);
    let steps = env_list("GRANHCS_STEPS", &[50.0]);
    let mut failures = Vec::new();
    for sys in SYSTEMS.iter().filter(|s| phis.contains(&s.phi)) {
        for &softness in &softnesses {
            for &s in &steps {
                let asserted = softness == 0.01 && s == 50.0;
                let clock = std::time::Instant::now();
                let pairs: Vec<(ReplicaMeasure, ReplicaMeasure)> = (1..=sys.seeds)
                    .into_par_iter()
                    .map(|seed| {
                        let scene = Scene {
                            e: sys.e,
                            phi: sys.phi,
                            n: sys.n,
                            l_over_d: sys.l_over_d,
                            cpp: sys.cpp,
                            sample_every: 1.0,
                            spectra: asserted,
                            seed,
                            ..Scene::default()
                        }
                        .resolve()
                        .unwrap();
                        let observers = || -> Vec<Box<dyn Observer>> {
                            if asserted {
                                vec![Box::new(ReducedSpectra)]
                            } else {
                                Vec::new()
                            }
                        };
                        let mut obs = observers();
                        let (edmd, _) = run_edmd(&scene, None, &mut obs, &mut |_| {}).unwrap();
                        assert!(!edmd.collapsed, "edmd collapsed, seed {seed}");
                        let (state, melt) = melted_state(&scene, seed, None).unwrap();
                        let settings = crate::common::dem_settings(softness, s, Precision::F64);
                        let mut engine = cpu_engine(&state, sys.e, &settings).unwrap();
                        let (dem, _) = run_engine(
                            &scene,
                            engine.as_mut(),
                            &mut [observers()],
                            &[melt],
                            &mut |_| {},
                        )
                        .unwrap()
                        .swap_remove(0);
                        (
                            measure(&edmd.rows, 10.0, sys.cpp),
                            measure(&dem.rows, 10.0, sys.cpp),
                        )
                    })
                    .collect();
                let pick = |f: &dyn Fn(&ReplicaMeasure) -> f64, dem: bool| -> (f64, f64) {
                    let v: Vec<f64> = pairs
                        .iter()
                        .map(|(a, b)| f(if dem { b } else { a }))
                        .collect();
                    mean_se(&v)
                };
                let stat = |f: &dyn Fn(&ReplicaMeasure) -> f64| (pick(f, false), pick(f, true));
                let (he, hd) = stat(&|m| m.haff);
                let (ae, ad) = stat(&|m| m.a2);
                let (fe, fd) = stat(&|m| m.frequency);
                let d_rate = hd.0 / he.0 - 1.0;
                let d_a2 = ad.0 - ae.0;
                let d_freq = fd.0 / fe.0 - 1.0;
                println!(
                    "phi = {}, e = {}, N = {}, eps = {softness}, S = {s}, {} seeds x {} cpp ({:.0} s): haff edmd {:.5}±{:.5} dem {:.5}±{:.5} ({:+.2}%), a2 edmd {:.4}±{:.4} dem {:.4}±{:.4} ({d_a2:+.4}), nu/sqrtT edmd {:.4} dem {:.4} ({:+.2}%)",
                    sys.phi,
                    sys.e,
                    scene_n(sys),
                    sys.seeds,
                    sys.cpp,
                    clock.elapsed().as_secs_f64(),
                    he.0, he.1, hd.0, hd.1,
                    100.0 * d_rate,
                    ae.0, ae.1, ad.0, ad.1,
                    fe.0, fd.0,
                    100.0 * d_freq
                );
                if !asserted {
                    continue;
                }
                if d_rate.abs() > 0.02 || d_freq.abs() > 0.02 || (sys.e == 0.4 && d_a2.abs() > 0.01)
                {
                    failures.push(format!(
                        "phi {} e {}: haff {d_rate:+.4} a2 {d_a2:+.4} freq {d_freq:+.4}",
                        sys.phi, sys.e
                    ));
                }
                // Shells 1..3 of R (columns 0..3) and P (columns 4..7).
                for (name, offset) in [("R", 0), ("P/T", 4)] {
                    for shell in 0..3 {
                        let c = offset + shell;
                        let (e, d) = stat(&|m| m.spectra[c]);
                        let sd = |se: f64| se * (sys.seeds as f64).sqrt();
                        let z = (d.0 - e.0) / (e.1 * e.1 + d.1 * d.1).sqrt();
                        println!(
                            "    {name}({}) edmd {:.3}±{:.3} (replica sd {:.3}) dem {:.3}±{:.3} (sd {:.3}): diff {:+.3} = {z:+.2} standard errors, {:+.2} replica sd",
                            shell + 1,
                            e.0, e.1, sd(e.1), d.0, d.1, sd(d.1),
                            d.0 - e.0,
                            (d.0 - e.0) / (0.5 * (sd(e.1) + sd(d.1)))
                        );
                        if z.abs() > 4.0 {
                            failures.push(format!(
                                "phi {} e {}: {name}({}) {z:+.2} standard errors",
                                sys.phi,
                                sys.e,
                                shell + 1
                            ));
                        }
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}

/// N of a validation system (from L when L is given).
fn scene_n(sys: &System) -> usize {
    granhcs_gpu::protocol::Scene {
        phi: sys.phi,
        n: sys.n,
        l_over_d: sys.l_over_d,
        ..Default::default()
    }
    .resolve()
    .unwrap()
    .particles()
}
