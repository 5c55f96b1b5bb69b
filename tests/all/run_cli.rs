//! `granhcs-gpu run`: the protocol (melt, rescaling, collapse, TC) and the result files' contract
//! (docs/output-contract.md), through the library and through the binary.

use granhcs_gpu::engine::edmd::run_edmd;
use granhcs_gpu::protocol::{Observer, Scene};

use crate::common::bin;

fn scene(e: f64, phi: f64, n: usize, cpp: f64) -> Scene {
    Scene {
        e,
        phi,
        n: Some(n),
        cpp,
        spectra: false,
        ..Scene::default()
    }
    .resolve()
    .unwrap()
}

fn run(s: &Scene) -> granhcs_gpu::protocol::RunRecord {
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    run_edmd(s, None, &mut observers, &mut |_| {}).unwrap().0
}

#[test]
fn a_dense_gas_at_e_005_collapses_and_the_tc_model_prevents_it() {
    // Inelastic collapse (McNamara & Young 1994) sets in within a few cpp at e = 0.05, phi = 0.25;
    // the TC model (Luding & McNamara 1998, tc = 1e-4) makes the run reach its 30 cpp.
    let plain = run(&scene(0.05, 0.25, 1000, 30.0));
    assert!(
        plain.collapsed,
        "no collapse: reached {} cpp",
        plain.cpp_reached
    );
    assert!(plain.cpp_reached < 30.0);
    let tc = run(&Scene {
        tc: Some(1e-4),
        ..scene(0.05, 0.25, 1000, 30.0)
    });
    assert!(!tc.collapsed, "collapsed at {} cpp with TC", tc.cpp_reached);
    assert!((tc.cpp_reached - 30.0).abs() < 1e-9);
}

#[test]
fn the_physical_temperature_is_reconstructed_through_the_rescalings() {
    // e = 1: no cooling, T stays T0 = 1 to round-off and time advances at the Enskog rate.
    // e = 0.8: T falls (Haff) while the engine is rescaled every cpp; the reconstructed T must
    // fall monotonically by orders of magnitude, and the time grow.
    let elastic = run(&scene(1.0, 0.05, 1000, 20.0));
    for r in &elastic.rows {
        assert!(
            (r.temperature - 1.0).abs() < 1e-9,
            "T = {} at {} cpp",
            r.temperature,
            r.cpp
        );
    }
    let cooling = run(&scene(0.8, 0.05, 1000, 100.0));
    assert_eq!(cooling.rows.len(), 11);
    let last = cooling.rows.last().unwrap();
    // First-Sonine rate at e = 0.8 is 0.121 per cpp: T(100) ≈ e^−12 ≈ 6e-6.
    assert!(
        last.temperature < 1e-4 && last.temperature > 1e-7,
        "T(100) = {}",
        last.temperature
    );
    for w in cooling.rows.windows(2) {
        assert!(w[1].temperature < w[0].temperature && w[1].time > w[0].time);
    }
    assert!(cooling.velocity_scale > 100.0);
}

use crate::common::read_json;

use crate::common::scratch as out_dir;

#[test]
fn run_writes_result_json_and_timeseries_csv_with_the_contract_keys() {
    let dir = out_dir("run-contract");
    let out = bin()
        .args([
            "run",
            "--backend",
            "edmd",
            "--e",
            "0.25",
            "--phi",
            "0.05",
            "--n",
            "600",
        ])
        .args([
            "--cpp",
            "40",
            "--sample-every",
            "10",
            "--seed",
            "3",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("verdict:"), "{stdout}");
    let r = read_json(&dir.join("result.json"));
    let edmd_keys = ["collisions", "events", "timing"];
    for key in crate::common::RESULT_KEYS.iter().chain(&edmd_keys) {
        assert!(r.get(key).is_some(), "result.json lacks {key}");
    }
    assert_eq!(r["engine"], "edmd");
    assert_eq!(r["n"], 600);
    assert_eq!(r["seed"], 3);
    for field in ["vortex", "cluster"] {
        for key in ["unstable", "onset_cpp", "mean_pct_diff", "shell"] {
            assert!(r[field].get(key).is_some(), "{field} lacks {key}");
        }
    }
    // cpp_reached = 2·collisions/N, and the scene is embedded whole.
    let n = r["n"].as_f64().unwrap();
    let cpp = r["cpp_reached"].as_f64().unwrap();
    assert!((cpp - 2.0 * r["collisions"].as_f64().unwrap() / n).abs() < 1e-12);
    assert_eq!(r["scene"]["e"], 0.25);
    assert!(r["events"].as_u64().unwrap() >= r["collisions"].as_u64().unwrap());
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["cpp", "time", "temperature", "a2"]);
    for c in ["R1", "R2", "R3", "R4", "P1", "P2", "P3", "P4"] {
        assert!(header.contains(&c), "timeseries.csv lacks {c}: {header:?}");
    }
    assert_eq!(lines.count(), 5, "samples at 0, 10, 20, 30, 40 cpp");
    // The detector ran: `unstable` is a boolean, not null.
    assert!(r["vortex"]["unstable"].is_boolean() && r["cluster"]["unstable"].is_boolean());
}

#[test]
fn the_same_seed_gives_the_same_physics_on_a_rerun() {
    let mut results = Vec::new();
    for k in 0..2 {
        let dir = out_dir(&format!("run-seed-{k}"));
        let status = bin()
            .args([
                "run", "--e", "0.4", "--n", "500", "--cpp", "20", "--seed", "11", "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap()
            .status;
        assert!(status.success());
        let mut r = read_json(&dir.join("result.json"));
        // Wall-clock figures differ between runs; everything else must not.
        for key in ["wall_s", "timing", "collisions_per_s"] {
            r.as_object_mut().unwrap().remove(key);
        }
        results.push((
            r,
            std::fs::read_to_string(dir.join("timeseries.csv")).unwrap(),
        ));
    }
    assert_eq!(results[0], results[1]);
}

#[test]
fn bad_input_is_refused_before_any_work_naming_the_option() {
    for (args, option) in [
        (vec!["--e", "1.5"], "--e"),
        (vec!["--phi", "0.6"], "--phi"),
        (vec!["--n", "2", "--phi", "0.05"], "--n"),
        (vec!["--cpp", "-1"], "--cpp"),
        (vec!["--sample-every", "0"], "--sample-every"),
        (vec!["--l-over-d", "2"], "--l-over-d"),
        (vec!["--pictures"], "--pictures"),
    ] {
        let out = bin().arg("run").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(option), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

#[test]
fn a_scene_file_sets_the_run_and_flags_override_it() {
    let dir = out_dir("run-scene");
    let file = crate::common::scene_file(
        &dir,
        "e = 0.9\nphi = 0.1\nn = 400\ncpp = 10\nspectra = false\n",
    );
    let out = bin()
        .arg("run")
        .arg(&file)
        .args(["--cpp", "5", "--sample-every", "5", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "the command");
    let r = read_json(&dir.join("result.json"));
    assert_eq!(r["e"], 0.9);
    assert_eq!(r["n"], 400);
    assert_eq!(r["cpp_reached"], 5.0);
    std::fs::write(&file, "e = 0.9\nbogus = 1\n").unwrap();
    let out = bin().arg("run").arg(&file).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus"));
}

#[test]
fn the_total_momentum_stays_zero_through_hundreds_of_rescalings() {
    // Regression: rescaling by factors > 1 every cpp multiplies the round-off momentum (1e-15)
    // by the cumulative factor (e^{0.143·cpp} at e = 0.4: 10¹⁸ at 290 cpp), until the whole gas
    // drifts and cell crossings swamp the run. The rescale removes the mean velocity, so |P|/√T
    // must stay at round-off.
    let s = scene(0.4, 0.05, 500, 300.0);
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    let (record, state) = run_edmd(&s, None, &mut observers, &mut |_| {}).unwrap();
    assert!(
        record.velocity_scale > 1e15,
        "S = {}",
        record.velocity_scale
    );
    let p = state.total_momentum().length() / state.temperature().sqrt();
    assert!(p < 1e-9, "|P|/sqrt(T) = {p}");
}

#[test]
fn extreme_scenes_run_or_are_refused_with_a_clear_message() {
    // phi = 0.001 (L/d = 80 for N = 1000: a mean free path longer than the box) and phi = 0.45
    // (fcc start) run; e = 1 does not cool.
    for (e, phi, n) in [(0.5, 0.001, 1000), (0.9, 0.45, 1372), (1.0, 0.05, 500)] {
        let r = run(&scene(e, phi, n, 5.0));
        assert!(
            (r.cpp_reached - 5.0).abs() < 1e-9,
            "e {e} phi {phi}: {}",
            r.cpp_reached
        );
        if e == 1.0 {
            assert!((r.rows.last().unwrap().temperature - 1.0).abs() < 1e-9);
        }
    }
    // N = 2 at phi = 0.05 has L/d = 2.76 < 3: refused naming --n.
    let err = Scene {
        n: Some(2),
        ..Scene::default()
    }
    .resolve()
    .unwrap_err();
    assert_eq!(err.option, "--n");
    assert!(err.message.contains("below the 3 diameters"), "{err}");
}

#[test]
fn dumps_restart_a_run_and_pictures_are_drawn() {
    // --dump-every writes extended XYZ; --from starts a second run from the last dump with the
    // dump's N and box, continuing its count (cpp 20 → 25); --pictures draws the paper's
    // figures; a haff-law scene has no spectra.
    let dir = out_dir("run-dumps");
    let out = bin()
        .args([
            "run",
            "--n",
            "400",
            "--cpp",
            "20",
            "--dump-every",
            "10",
            "--pictures",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "the command");
    let dumps: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xyz"))
        .collect();
    assert_eq!(dumps.len(), 3, "{dumps:?}");
    for f in ["velocity_field.svg", "particles_slab.png", "spectra.svg"] {
        assert!(dir.join(f).is_file(), "no {f}");
    }
    let last = dumps.iter().max().unwrap();
    let dir2 = out_dir("run-from");
    let out = bin()
        .args([
            "run",
            "--cpp",
            "25",
            "--sample-every",
            "5",
            "--no-spectra",
            "--from",
        ])
        .arg(last)
        .arg("--out")
        .arg(&dir2)
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "the command");
    let r = read_json(&dir2.join("result.json"));
    assert_eq!(r["n"], 400);
    assert_eq!(r["melt_collisions"], 0);
    assert!(r["vortex"]["unstable"].is_null(), "no spectra, no verdict");
    let header = std::fs::read_to_string(dir2.join("timeseries.csv")).unwrap();
    assert!(!header.lines().next().unwrap().contains("P1"));
}

/// `run ARGS --out DIR` on the binary, which must succeed: its stdout.
fn run_bin(args: &[&str], dir: &std::path::Path) -> String {
    let out = bin()
        .arg("run")
        .args(args)
        .arg("--out")
        .arg(dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{args:?}: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

#[test]
fn a_long_run_keeps_its_time_and_temperature_exact_in_logarithms() {
    // Issue 24 item 7: at e = 0.4 the physical temperature falls by e^-0.27 per cpp, so by cpp
    // 6000 ln T ≈ -1600: T passes below the smallest normal f64 (ln 2.2e-308 = -708.4) near cpp
    // 2600 and the time (which grows like 1/√T) above the largest (ln 1.8e308 = 709.8) near
    // cpp 5200. Before, the columns showed 0 and inf and result.json null there; now ln_time
    // and ln_temperature carry them, the plain cells are empty beyond the range (never 0 or inf),
    // and Haff's law holds to the end: at late times T ∝ t^-2, so ln T + 2 ln t is constant.
    let dir = out_dir("long-run-logs");
    let args = [
        "--backend",
        "edmd",
        "--e",
        "0.4",
        "--n",
        "300",
        "--cpp",
        "6000",
    ];
    run_bin(
        &[
            &args[..],
            &[
                "--sample-every",
                "100",
                "--seed",
                "1",
                "--dump-every",
                "6000",
            ],
        ]
        .concat(),
        &dir,
    );
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|c| *c == name).unwrap();
    assert_eq!(&header[header.len() - 2..], &["ln_time", "ln_temperature"]);
    let (c_time, c_temp, c_ln_time, c_ln_temp) = (
        at("time"),
        at("temperature"),
        at("ln_time"),
        at("ln_temperature"),
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 61, "samples at 0, 100, …, 6000 cpp");
    let ln_min = f64::MIN_POSITIVE.ln();
    let ln_max = f64::MAX.ln();
    let mut previous = (f64::NEG_INFINITY, f64::INFINITY);
    for (k, r) in rows.iter().enumerate().skip(1) {
        let (ln_time, ln_temp): (f64, f64) =
            (r[c_ln_time].parse().unwrap(), r[c_ln_temp].parse().unwrap());
        assert!(ln_time.is_finite() && ln_temp.is_finite(), "row {k}: {r:?}");
        // Time goes on and every inelastic collision takes energy away.
        assert!(
            ln_time > previous.0 && ln_temp < previous.1,
            "row {k}: {r:?}"
        );
        previous = (ln_time, ln_temp);
        for (plain, ln) in [(r[c_time], ln_time), (r[c_temp], ln_temp)] {
            if ln > ln_min && ln < ln_max {
                let v: f64 = plain.parse().unwrap();
                assert_eq!(
                    v.ln(),
                    ln,
                    "row {k}: the two columns agree to the bit in range"
                );
            } else {
                assert_eq!(
                    plain, "",
                    "row {k}: out of range is an empty cell, not 0 or inf"
                );
            }
        }
    }
    let last = |c: usize| rows[60][c].parse::<f64>().unwrap();
    assert!(
        last(c_ln_temp) < -1000.0 && last(c_ln_time) > ln_max,
        "{:?}",
        rows[60]
    );
    let haff = |k: usize| {
        rows[k][c_ln_temp].parse::<f64>().unwrap()
            + 2.0 * rows[k][c_ln_time].parse::<f64>().unwrap()
    };
    assert!(
        // Within 0.5 of ln values near ±1700: the cooling rate per collision drifts a little
        // as the gas's structure changes (0.11 at seed 1); a time off by its rescaling, or
        // stuck at inf, would be hundreds off.
        (haff(60) - haff(30)).abs() < 0.5,
        "ln T + 2 ln t: {} at cpp 3000, {} at 6000",
        haff(30),
        haff(60)
    );
    let r = read_json(&dir.join("result.json"));
    assert!(
        r["time"].is_null() && r["velocity_scale"].is_null(),
        "beyond the range: {r}"
    );
    let ln_s = r["ln_velocity_scale"].as_f64().unwrap();
    let rate = r["haff_rate_measured"].as_f64().unwrap();
    // T = T_engine/S²: the engine is rescaled to T0 = 1 every cpp and has cooled since by at
    // most one cpp's worth (e^-rate), so ln T_engine = ln T + 2 ln S lies in (-rate, 0].
    let ln_t_engine = last(c_ln_temp) + 2.0 * ln_s;
    assert!(
        ln_t_engine <= 1e-9 && ln_t_engine > -1.1 * rate,
        "ln S {ln_s}, ln T {}",
        last(c_ln_temp)
    );
    assert_eq!(r["ln_time"].as_f64().unwrap(), last(c_ln_time));
    // The measured cooling rate is that of the whole run, not of the rows before underflow.
    let mean = -(last(c_ln_temp) - rows[1][c_ln_temp].parse::<f64>().unwrap()) / 5900.0;
    assert!(
        (rate / mean - 1.0).abs() < 0.01,
        "rate {rate}, mean slope {mean}"
    );
    // The dump at cpp 6000 carries the clock as logarithms only (Time and velocity_scale would
    // be inf), and a restart from it continues there: its first row is the dump's sample.
    let dump = dir.join("dump-06000.00.xyz");
    let header = std::fs::read_to_string(&dump).unwrap();
    let header = header.lines().nth(1).unwrap().to_string();
    assert!(
        !header.contains(" Time=") && !header.contains(" velocity_scale="),
        "{header}"
    );
    assert!(
        header.contains(&format!(" ln_time={}", rows[60][c_ln_time])),
        "{header}"
    );
    let again = out_dir("long-run-logs-restart");
    run_bin(
        &[
            "--from",
            dump.to_str().unwrap(),
            "--cpp",
            "6100",
            "--sample-every",
            "100",
        ],
        &again,
    );
    let csv = std::fs::read_to_string(again.join("timeseries.csv")).unwrap();
    let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[0], "6000");
    assert_eq!(first[c_ln_time], rows[60][c_ln_time], "the time to the bit");
    let ln_temp: f64 = first[c_ln_temp].parse().unwrap();
    assert!((ln_temp / last(c_ln_temp) - 1.0).abs() < 1e-12, "{ln_temp}");
}

#[test]
fn a_verdict_is_withheld_below_27_particles_and_after_a_collapse() {
    // Issue 24 item 15. Two particles in a box of φ = 0.001 collide with each other alone: the
    // detector's "stable" meant nothing (docs/run.md "Verdicts": below 27 particles the lowest
    // 26 modes are the whole gas), and the cooling rate is said to be of 2 particles.
    let dir = out_dir("verdict-few");
    let stdout = run_bin(
        &["--n", "2", "--phi", "0.001", "--cpp", "20", "--seed", "1"],
        &dir,
    );
    assert!(
        stdout.contains("no verdict") && stdout.contains("of 2 particles"),
        "{stdout}"
    );
    let r = read_json(&dir.join("result.json"));
    for mode in ["vortex", "cluster"] {
        assert!(r[mode]["unstable"].is_null(), "{mode}: {}", r[mode]);
        assert_eq!(r[mode]["withheld"], "too_few_particles");
    }
    // e = 0.05, φ = 0.25, N = 1000 collapses within a few cpp (the test above) before any
    // instability: a run cut short is not known to be stable.
    let dir = out_dir("verdict-collapse");
    run_bin(
        &[
            "--backend",
            "edmd",
            "--e",
            "0.05",
            "--phi",
            "0.25",
            "--n",
            "1000",
            "--cpp",
            "30",
            "--sample-every",
            "1",
            "--seed",
            "1",
        ],
        &dir,
    );
    let r = read_json(&dir.join("result.json"));
    assert_eq!(r["collapsed"], true);
    for mode in ["vortex", "cluster"] {
        let v = &r[mode];
        assert_ne!(
            v["unstable"], false,
            "{mode}: a collapsed run is never called stable: {v}"
        );
        if v["unstable"].is_null() {
            assert_eq!(v["withheld"], "collapsed", "{mode}: {v}");
        }
    }
    // A run of enough particles that ran to its end has a verdict (withheld: null).
    let dir = out_dir("verdict-given");
    run_bin(
        &[
            "--backend",
            "edmd",
            "--n",
            "300",
            "--cpp",
            "20",
            "--seed",
            "1",
        ],
        &dir,
    );
    let r = read_json(&dir.join("result.json"));
    assert!(
        r["vortex"]["unstable"].is_boolean() && r["vortex"]["withheld"].is_null(),
        "{r}"
    );
}

/// Issue 24 item 6: a dilute box costs what its particles cost. 100 spheres at φ = 10⁻⁷ (L =
/// 806 d) asked for 12.5 GB of placement cells and aborted in the allocation; every grid now has
/// at most k·N cells (`granhcs_gpu::cells`), so the run completes (in about a second), with
/// result.json's `cells_per_side`³ ≤ k·N (11 per side: 1331 ≤
/// 1600, where the 806 per side of cells of side d would have been 5.2·10⁸), and the estimate,
/// time and memory, printed before the work.
#[test]
fn a_dilute_box_runs_on_a_grid_of_at_most_k_n_cells() {
    let dir = crate::common::scratch("run-dilute");
    let out = bin()
        .args([
            "run",
            "--backend",
            "edmd",
            "--phi",
            "1e-7",
            "--n",
            "100",
            "--cpp",
            "2",
            "--sample-every",
            "1",
            "--melt-cpp",
            "0",
            "--no-spectra",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let (_, stdout) = crate::common::assert_ok(&out, "run --phi 1e-7 --n 100");
    let result = crate::common::read_json(&dir.join("result.json"));
    assert_eq!(result["cpp_reached"].as_f64(), Some(2.0), "{result}");
    let per_side = result["cells_per_side"].as_f64().unwrap();
    assert_eq!(per_side, 11.0);
    assert!(per_side.powi(3) <= granhcs_gpu::cells::CELLS_PER_PARTICLE * 100.0);
    // The estimate is one line before the work, with the cell grids at kilobytes.
    let cost = stdout
        .lines()
        .find(|l| l.starts_with("cost: predicted "))
        .unwrap_or_else(|| panic!("no estimate line: {stdout}"));
    // 11³ heads of 4 B and their occupancy bitmap (976 B): 6.3 kB.
    assert!(cost.contains("cell grids 6 kB"), "{cost}");
    assert!(
        cost.contains("for the cell crossings of a box this dilute"),
        "{cost}"
    );
    // Said before the work: before the `wrote:` line that ends it (both on stderr; the results
    // are on stdout).
    let wrote = stdout.lines().position(|l| l.starts_with("wrote: "));
    assert!(
        stdout.lines().position(|l| l == cost) < wrote,
        "the estimate comes before the work: {stdout}"
    );
}
