//! `run --from DUMP` continues the run the dump was taken from (issue 19, item 6): a run of C1
//! cpp, dumped, then restarted up to C2, agrees with one run of C2 cpp in every scene key and
//! engine option of result.json and, statistically, in how far the gas cooled; a flag that
//! contradicts the dump is refused unless `--override-dump` is given; a dump without the run keys
//! (an older one of ours) runs as before, saying which values are the defaults.
//!
//! Why not bit for bit: the dump holds positions and velocities exactly (shortest round-trip
//! numbers), but an engine's state is more than that: edmd rebuilds its event queue and cells
//! and, at the dump, has advanced every particle to the same time (one rounding each), and dem
//! rebuilds its neighbour lists and starts its rescaling schedule afresh (its collision counter
//! needs no history: a collision is a pair that overlaps after a drift and did not before it).
//! The two trajectories then differ
//! at round-off, which the chaos of a gas amplifies e-fold within a few collisions per particle,
//! so after the restart they are two independent samples of the same physics. What is exact is
//! checked exactly: the restart's first row is the dump's sample (its cpp and time to the bit,
//! its temperature to round-off), and the scene, the engine and its options are those of the
//! single run.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn scratch(name: &str) -> PathBuf {
    let dir = crate::common::scratch_root().join("restart").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run `granhcs-gpu run ARGS`: (exit code, stdout, stderr).
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(crate::common::bin_path())
        .arg("run")
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Run to success; what it said (stderr: the prose, such as what a restart took from its dump).
fn run_ok(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, Some(0), "{args:?}: {out}{err}");
    err
}

/// Restart from `dump` up to `cpp` into `out` (`run --from DUMP --cpp CPP FLAGS --out OUT`), to
/// success; what it said.
fn restart_ok(dump: &Path, cpp: &str, flags: &[&str], out: &Path) -> String {
    let (d, o) = (dump.to_str().unwrap(), out.to_str().unwrap());
    run_ok(&[&["--from", d, "--cpp", cpp], flags, &["--out", o]].concat())
}

/// dem-cpu soft and coarse (ε = 0.1, S = 10: 100 steps per cpp), so that tens of cpp take
/// seconds; with both options away from the defaults (ε = 0.01, S = 30), a restart that lost
/// them would differ in the engine keys.
const SOFT_COARSE_DEM_CPU: &[&str] = &[
    "--backend",
    "dem-cpu",
    "--softness",
    "0.1",
    "--steps-per-contact",
    "10",
];

fn result(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap()
}

/// timeseries.csv rows as (cpp, time, temperature).
fn rows(dir: &Path) -> Vec<(f64, f64, f64)> {
    std::fs::read_to_string(dir.join("timeseries.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').take(3).map(|v| v.parse().unwrap()).collect();
            (c[0], c[1], c[2])
        })
        .collect()
}

/// The last dump a run wrote into `dir` (named by its cpp, so the largest name).
fn last_dump(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "xyz"))
        .max()
        .expect("a dump")
}

/// The result.json keys of the engine and its options.
const ENGINE_KEYS: &[&str] = &[
    "engine",
    "adapter",
    "n",
    "e",
    "phi",
    "l_over_d",
    "seed",
    "tc",
    "queue",
    "softness",
    "steps_per_contact",
    "precision",
    "max_neighbours",
    "batch_replicas",
    "melt_engine",
];

/// For each seed: `engine` for `first` cpp with a dump at the end, a restart from that dump up to
/// `end` (given no engine flag: everything comes from the dump), and one run of `end` cpp.
/// Checks every scene key and engine key, the restart's first row against the dump's sample, and
/// the cooling from `first` to `end` statistically over the seeds.
fn restart_agrees_with_one_run(engine: &[&str], n: &str, first: f64, end: f64, seeds: &[u64]) {
    let name = engine[1];
    let base = scratch(name);
    let (first_s, end_s, every) = (first.to_string(), end.to_string(), "10");
    // Per seed: ln T(end) of the restart minus that of the single run (both from the same state
    // at `first`, so the difference is the scatter of the cooling over end − first cpp alone).
    let mut d_ln_t = Vec::new();
    let mut d_rate = Vec::new();
    for &seed in seeds {
        let seed_s = seed.to_string();
        let common = [
            "--e",
            "0.5",
            "--n",
            n,
            "--sample-every",
            every,
            "--seed",
            &seed_s,
        ];
        let dir = |what: &str| base.join(format!("{what}-{seed}"));
        let (a, r, f) = (dir("first"), dir("restart"), dir("single"));
        let a_s = a.to_str().unwrap().to_string();
        let f_s = f.to_str().unwrap().to_string();
        let mut args: Vec<&str> = engine.to_vec();
        args.extend(common);
        run_ok(
            &[
                &args[..],
                &["--cpp", &first_s, "--dump-every", &first_s, "--out", &a_s],
            ]
            .concat(),
        );
        run_ok(&[&args[..], &["--cpp", &end_s, "--out", &f_s]].concat());
        let dump = last_dump(&a);
        let said = restart_ok(&dump, &end_s, &["--sample-every", every], &r);
        assert!(
            said.contains("from the dump: e = 0.5")
                && said.contains(&format!("seed = {seed}"))
                && said.contains(&format!("engine = {name}"))
                && said.contains("continuing at cpp"),
            "the restart says what it took: {said}"
        );
        // The engine line names the span run, not a melt that did not happen.
        assert!(
            said.contains("from the dump (no melt)") && !said.contains("elastic melt"),
            "{said}"
        );
        let (rr, fr) = (result(&r), result(&f));
        // Every scene key but `from` (the dump the restart came from), with cpp = end.
        let (rs, fs) = (
            rr["scene"].as_object().unwrap(),
            fr["scene"].as_object().unwrap(),
        );
        assert_eq!(rs.keys().collect::<Vec<_>>(), fs.keys().collect::<Vec<_>>());
        for (k, v) in fs {
            if k != "from" {
                assert_eq!(&rs[k], v, "{name} seed {seed}: scene.{k}");
            }
        }
        assert_eq!(rs["cpp"].as_f64(), Some(end));
        assert_eq!(rs["from"].as_str(), dump.to_str());
        for k in ENGINE_KEYS {
            assert_eq!(rr.get(*k), fr.get(*k), "{name} seed {seed}: {k}");
        }
        // The count goes on: edmd's clock is whole collisions, so it ends exactly at `end`;
        // dem's at most a block of steps past it.
        let reached = rr["cpp_reached"].as_f64().unwrap();
        assert!(
            reached >= end && reached < end + 0.5,
            "{name}: cpp_reached {reached}"
        );
        if name == "edmd" {
            assert_eq!(rr["collisions"], fr["collisions"], "{name} seed {seed}");
        }
        // The restart's first row is the dump's sample, the first run's last row: cpp and time
        // to the bit; T to round-off (the engine scales the dump's velocities to T0 once more,
        // which the rescaling factor carries).
        let (ra, rrow) = (rows(&a), rows(&r));
        let (da, dr) = (ra.last().unwrap(), rrow[0]);
        assert_eq!((da.0, da.1), (dr.0, dr.1), "{name} seed {seed}: first row");
        assert!(
            (dr.2 / da.2 - 1.0).abs() < 1e-12,
            "{name} seed {seed}: T {} against the dump's {}",
            dr.2,
            da.2
        );
        // The samples continue on the single run's grid (every 10 cpp from the dump's cpp on).
        let f_rows = rows(&f);
        let grid_f: Vec<f64> = f_rows.iter().map(|r| r.0).filter(|c| *c > dr.0).collect();
        let grid_r: Vec<f64> = rrow.iter().skip(1).map(|r| r.0).collect();
        assert_eq!(grid_r.len(), grid_f.len(), "{name} seed {seed}: rows");
        for (x, y) in grid_r.iter().zip(&grid_f) {
            assert!(
                (x - y).abs() < 0.5,
                "{name} seed {seed}: rows at {x} and {y}"
            );
        }
        let ln_t_end = |rows: &[(f64, f64, f64)]| rows.last().unwrap().2.ln();
        d_ln_t.push(ln_t_end(&rrow) - ln_t_end(&f_rows));
        // The restart's cooling rate (its rows from the dump on) against the single run's over
        // the same rows.
        let slope = |rows: &[(f64, f64, f64)]| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.0 >= dr.0 - 1e-9)
                .map(|r| (r.0, r.2.ln()))
                .collect();
            let k = pts.len() as f64;
            let mx = pts.iter().map(|p| p.0).sum::<f64>() / k;
            let my = pts.iter().map(|p| p.1).sum::<f64>() / k;
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            -sxy / sxx
        };
        let rate_r = rr["haff_rate_measured"].as_f64().unwrap();
        assert!(
            (rate_r - slope(&rrow)).abs() < 1e-9 * rate_r,
            "haff_rate_measured is the restart's own rows' rate"
        );
        d_rate.push(rate_r - slope(&f_rows));
    }
    // The restart and the single run cool alike: the mean difference of ln T(end) (and of the
    // cooling rate) over the seeds is within 5 standard errors of zero, the standard error from
    // the seeds' own scatter (Student's t with k − 1 = 5 or more degrees of freedom: |t| > 5 has
    // probability below 0.5%). A restart at another e, without the rescaling factor or from
    // cpp 0 shifts ln T(end) by 0.1·(end − first) or more (Haff's rate at e = 0.5 against
    // e = 0.4 or 0.6), tens of standard errors here.
    let k = seeds.len() as f64;
    for (what, d) in [("ln T(end)", &d_ln_t), ("cooling rate", &d_rate)] {
        let (m, sd) = crate::common::mean_sd(d);
        assert!(
            m.abs() <= 5.0 * sd / k.sqrt(),
            "{name}: restart − single {what}: mean {m:.4} over {k} seeds, sd {sd:.4}: {d:?}"
        );
    }
}

#[test]
fn an_edmd_restart_at_100_cpp_agrees_with_one_200_cpp_run() {
    // N = 300 at e = 0.5 with the TC model on (so that its setting must come from the dump):
    // 100 + 100 cpp against 200 cpp, six seeds (milliseconds each).
    restart_agrees_with_one_run(
        &["--backend", "edmd", "--tc", "1e-4"],
        "300",
        100.0,
        200.0,
        &[1, 2, 3, 4, 5, 6],
    );
}

#[test]
fn a_dem_cpu_restart_agrees_with_one_run_and_keeps_the_dem_options() {
    // Soft and coarse (ε = 0.1, S = 10: 100 steps per cpp) so that six seeds of 20 + 20 cpp
    // against 40 cpp take seconds; the restart is given neither option, so both come from the
    // dump, and a restart at the defaults (ε = 0.01, S = 30) would differ in the engine keys.
    restart_agrees_with_one_run(SOFT_COARSE_DEM_CPU, "200", 20.0, 40.0, &[1, 2, 3, 4, 5, 6]);
}

/// A short edmd run at e = 0.5 that dumps at cpp 20; the dump.
fn an_edmd_dump(dir: &Path) -> PathBuf {
    an_edmd_dump_with(dir, "first", &[])
}

/// [`an_edmd_dump`] into `dir/name`, with `extra` flags: N = 300, seed 4
/// ([`crate::common::edmd_run_dump`]).
fn an_edmd_dump_with(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let flags = [&["--seed", "4"], extra].concat();
    crate::common::edmd_run_dump(&dir.join(name), "20", &flags)
}

/// `run ARGS` is refused with one line naming `option` and every word of `words`, exit 2.
fn refused(args: &[&str], option: &str, words: &[&str]) {
    let (code, _, err) = run(args);
    assert_eq!(code, Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line: {err}");
    assert!(
        err.starts_with(&format!("error: {option}")),
        "{args:?}: does not name {option}: {err}"
    );
    for w in words {
        assert!(err.contains(w), "{args:?}: does not say '{w}': {err}");
    }
}

/// `run --from DUMP --cpp CPP FLAG VALUE` is refused for each (FLAG, VALUE, what the dump
/// says), naming the flag, the dump's value and `--override-dump`.
fn contradictions_refused(dump: &str, cpp: &str, cases: &[(&str, &str, &str)]) {
    for &(flag, value, dumped) in cases {
        refused(
            &["--from", dump, "--cpp", cpp, flag, value],
            flag,
            &[dumped, "--override-dump"],
        );
    }
}

#[test]
fn a_flag_that_contradicts_the_dump_is_refused_naming_it_and_the_override() {
    let dir = scratch("contradict");
    let dump = an_edmd_dump(&dir);
    let d = dump.to_str().unwrap();
    contradictions_refused(
        d,
        "40",
        &[
            ("--e", "0.9", "e = 0.5"),
            ("--seed", "9", "seed = 4"),
            ("--tc", "1e-3", "tc = off"),
            ("--queue", "heap", "queue = calendar"),
            ("--backend", "dem-cpu", "engine = edmd"),
        ],
    );
    // The same value as the dump's is no contradiction.
    run_ok(&["--from", d, "--cpp", "40", "--e", "0.5", "--no-spectra"]);
    // The count goes on from the dump's cpp 20, so --cpp must be beyond it.
    refused(&["--from", d, "--cpp", "20"], "--cpp", &["cpp 20"]);
    // A dem dump's options are its run's too.
    let dem = dir.join("dem");
    run_ok(
        &[
            SOFT_COARSE_DEM_CPU,
            &["--n", "200"],
            crate::common::DUMP_AT_CPP_2,
            &["--no-spectra", "--out", dem.to_str().unwrap()],
        ]
        .concat(),
    );
    let dem_dump = last_dump(&dem);
    let dd = dem_dump.to_str().unwrap();
    contradictions_refused(
        dd,
        "4",
        &[
            ("--softness", "0.05", "softness = 0.1"),
            ("--steps-per-contact", "20", "steps_per_contact = 10"),
            ("--precision", "f32", "precision = f64"),
        ],
    );
}

#[test]
fn the_override_flag_runs_with_the_given_values_and_says_so() {
    let dir = scratch("override");
    let dump = an_edmd_dump(&dir);
    let out = dir.join("over");
    let said = restart_ok(
        &dump,
        "40",
        &["--e", "0.9", "--override-dump", "--no-spectra"],
        &out,
    );
    assert!(
        said.contains("overridden: e = 0.9 (--e; the dump's 0.5)"),
        "{said}"
    );
    let r = result(&out);
    assert_eq!(r["e"], 0.9);
    // Everything else still comes from the dump, and the count goes on.
    assert_eq!(r["seed"], 4);
    assert_eq!(r["cpp_reached"], 40.0);
    assert_eq!(rows(&out)[0].0, 20.0);
    // Without --from it would be ignored: refused.
    refused(
        &["--override-dump", "--cpp", "20"],
        "--override-dump",
        &["--from"],
    );
}

#[test]
fn a_dump_without_run_keys_runs_as_before_and_says_the_defaults() {
    // What the writer wrote before the run keys (and what ASE or LAMMPS files look like): the
    // state, Time and cpp only. The run uses the flags and the defaults, the count starts at 0.
    let dir = scratch("old");
    let state = granhcs_gpu::state::initial_state(300, 0.05, 1.0, 3).unwrap();
    let old = dir.join("old.xyz");
    granhcs_gpu::dump::extxyz::write_file(&old, &state, Some(7.5), Some(20.0)).unwrap();
    let out = dir.join("run");
    let said = restart_ok(&old, "20", &["--seed", "5", "--no-spectra"], &out);
    assert!(
        said.contains("defaults (the dump does not say): e = 0.4")
            && said.contains("given: seed = 5 (--seed)")
            && said.contains("the count starts at cpp 0")
            && said.contains("no run keys"),
        "{said}"
    );
    let r = result(&out);
    assert_eq!((r["e"].as_f64(), r["seed"].as_u64()), (Some(0.4), Some(5)));
    assert_eq!(r["cpp_reached"], 20.0);
    let first = rows(&out)[0];
    assert_eq!((first.0, first.1), (0.0, 0.0));
    assert!(
        (first.2 - 1.0).abs() < 1e-12,
        "T0 at the start: {}",
        first.2
    );
}

#[test]
fn an_edited_dump_header_is_refused_naming_from_and_the_key() {
    // Issue 24 item 8: a header no run can have written is refused before anything runs (one
    // line naming --from and the key, exit 2); before, velocity_scale=0 ran with an infinite
    // temperature in every row, velocity_scale=-3 with the time running backwards, and a
    // negative cpp or Time continued from there.
    let dir = scratch("edited");
    let dump = an_edmd_dump(&dir);
    let text = std::fs::read_to_string(&dump).unwrap();
    let header = text.lines().nth(1).unwrap();
    let value = |key: &str| {
        let from = header.find(&format!(" {key}=")).unwrap() + key.len() + 2;
        header[from..].split(' ').next().unwrap().to_string()
    };
    let cases = [
        ("velocity_scale", "0"),
        ("velocity_scale", "-3"),
        ("cpp", "-5"),
        ("Time", "-1"),
        ("Time", "0"),
        ("e", "1.5"),
        ("rescale_every", "0"),
        ("ln_velocity_scale", "1"),
    ];
    for (key, bad) in cases {
        let old = format!(" {key}={}", value(key));
        let edited = text.replacen(&old, &format!(" {key}={bad}"), 1);
        assert_ne!(edited, text, "{key}");
        let path = dir.join(format!("edited-{key}{bad}.xyz"));
        std::fs::write(&path, edited).unwrap();
        let out = dir.join(format!("out-{key}{bad}"));
        refused(
            &[
                "--from",
                path.to_str().unwrap(),
                "--cpp",
                "30",
                "--out",
                out.to_str().unwrap(),
            ],
            "--from",
            &[&format!("{key}={bad}")],
        );
        assert!(
            !out.join("result.json").exists(),
            "{key}={bad}: nothing runs"
        );
    }
}

#[test]
fn a_held_runs_dump_continues_the_hold_and_refuses_another() {
    // `--hold-shear K2` changes the dynamics (docs/run.md "Holding the shear modes down"), so a
    // restart that silently dropped it would continue another experiment: the dump carries
    // hold_shear=K2 (only where the run held), `run --from` takes it, and a different value is
    // a contradiction like --e's.
    let dir = scratch("hold");
    let second = dir.join("second");
    let dump = an_edmd_dump_with(&dir, "held", &["--hold-shear", "1"]);
    let d = dump.to_str().unwrap();
    let header = std::fs::read_to_string(&dump).unwrap();
    assert!(
        header.lines().nth(1).unwrap().contains(" hold_shear=1"),
        "the dump does not carry the hold: {}",
        header.lines().nth(1).unwrap()
    );
    restart_ok(&dump, "40", &["--no-spectra"], &second);
    assert_eq!(
        result(&second)["scene"]["hold_shear"],
        1,
        "the restart did not continue the hold"
    );
    contradictions_refused(d, "40", &[("--hold-shear", "2", "hold_shear = 1")]);
    // A run without the hold writes no key, so its dumps read as they did before the option.
    let plain = an_edmd_dump(&dir);
    let text = std::fs::read_to_string(plain).unwrap();
    assert!(!text.lines().nth(1).unwrap().contains("hold_shear"));
}
