//! `granhcs-gpu run` refuses what it would otherwise ignore, clip, wrap or crash on (issue 19,
//! items 3 and 4): one line `error: …` naming the option to change, exit status 2, before any
//! heavy work.

use std::path::PathBuf;
use std::process::Command;

/// A scratch folder of this module's own, emptied.
fn scratch(name: &str) -> PathBuf {
    let dir = crate::common::scratch_root()
        .join("run-refusals")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An extended-XYZ dump of particles at `positions` with velocities `velocities` in a box of
/// side `l` (the format `run --dump-every` writes, without momenta).
fn write_dump(
    dir: &std::path::Path,
    l: f64,
    positions: &[[f64; 3]],
    velocities: &[[f64; 3]],
) -> PathBuf {
    let mut text = format!(
        "{}\nLattice=\"{l} 0 0 0 {l} 0 0 0 {l}\" Properties=species:S:1:pos:R:3:velo:R:3:masses:R:1:radius:R:1 pbc=\"T T T\"\n",
        positions.len()
    );
    for (x, v) in positions.iter().zip(velocities) {
        text.push_str(&format!(
            "X {:e} {:e} {:e} {:e} {:e} {:e} 1 0.5\n",
            x[0], x[1], x[2], v[0], v[1], v[2]
        ));
    }
    let path = dir.join("start.xyz");
    std::fs::write(&path, text).unwrap();
    path
}

/// Eight spheres on a simple cubic lattice of spacing 2 in a box of side 4 (no overlaps, L/d = 4),
/// with velocities of zero total momentum scaled by `speed`.
fn lattice_dump(dir: &std::path::Path, speed: f64) -> PathBuf {
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for i in 0..8 {
        positions.push([
            1.0 + 2.0 * (i & 1) as f64,
            1.0 + 2.0 * ((i >> 1) & 1) as f64,
            1.0 + 2.0 * ((i >> 2) & 1) as f64,
        ]);
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        velocities.push([sign * speed, 0.5 * sign * speed, -0.25 * sign * speed]);
    }
    write_dump(dir, 4.0, &positions, &velocities)
}

/// Run `granhcs-gpu run ARGS` and check it is refused with one line naming `option` (and every
/// word of `words`), exit 2.
fn refused(args: &[&str], option: &str, words: &[&str]) {
    let out = Command::new(crate::common::bin_path())
        .arg("run")
        .args(args)
        .output()
        .unwrap();
    let err = crate::common::assert_one_line_naming(&out, &format!("{args:?}"), option);
    for w in words {
        assert!(err.contains(w), "{args:?}: does not say '{w}': {err}");
    }
}

/// `run --from DUMP --cpp 1` on edmd and on dem-cpu is refused naming `--from` and saying `word`.
fn refused_from_on_each_engine(dump: &std::path::Path, word: &str) {
    for backend in ["edmd", "dem-cpu"] {
        let args = [
            "--from",
            dump.to_str().unwrap(),
            "--cpp",
            "1",
            "--backend",
            backend,
        ];
        refused(&args, "--from", &[word]);
    }
}

#[test]
fn a_dump_fixes_n_phi_and_the_melt_so_those_flags_are_refused_with_from() {
    let dir = scratch("from-flags");
    let dump = lattice_dump(&dir, 1.0);
    let dump = dump.to_str().unwrap();
    for (flag, value) in [
        ("--n", "400"),
        ("--phi", "0.1"),
        ("--l-over-d", "10"),
        ("--melt-cpp", "5"),
    ] {
        refused(
            &["--from", dump, flag, value, "--cpp", "1"],
            flag,
            &["--from"],
        );
    }
}

#[test]
fn a_run_shorter_than_one_sample_is_refused() {
    // A verdict from the cpp-0 sample alone is no verdict; scan refuses the same.
    refused(
        &["--cpp", "1", "--sample-every", "5", "--n", "500"],
        "--sample-every",
        &["--cpp"],
    );
}

#[test]
fn a_run_shorter_than_the_default_sample_interval_is_refused() {
    // --cpp 5 with the default --sample-every 10: the same cpp-0-only verdict, refused naming
    // --cpp and saying how to sample the short run (issue 19, item 3).
    refused(
        &["--cpp", "5", "--n", "500", "--backend", "edmd"],
        "--cpp",
        &["--sample-every 10", "--sample-every 5 or less"],
    );
    // A scene file's cpp likewise.
    let dir = scratch("short-scene");
    let file = dir.join("short.toml");
    std::fs::write(&file, "cpp = 2\nn = 500\n").unwrap();
    refused(&[file.to_str().unwrap()], "--cpp", &["--sample-every"]);
}

#[test]
fn a_scene_file_that_disagrees_with_the_dump_is_refused_and_one_that_agrees_runs() {
    // A scene file's n, phi, l_over_d (and e, seed, … of a dump that carries its run) were
    // silently replaced by the dump's; now a contradiction is one line naming the file's key.
    let dir = scratch("scene-and-dump");
    let state = granhcs_gpu::state::initial_state(300, 0.05, 1.0, 3).unwrap();
    let dump = dir.join("start.xyz");
    granhcs_gpu::dump::extxyz::write_file(&dump, &state, None, None).unwrap();
    let d = dump.to_str().unwrap();
    let scene = dir.join("scene.toml");
    let s = scene.to_str().unwrap();
    for (text, key) in [
        ("n = 400\nphi = 0.05\n", "n"),
        ("n = 300\nphi = 0.1\n", "phi"),
        ("l_over_d = 20\nphi = 0.05\n", "l_over_d"),
    ] {
        std::fs::write(&scene, text).unwrap();
        refused(
            &[s, "--from", d, "--cpp", "2", "--sample-every", "1"],
            &format!("{s}: {key}"),
            &["disagrees", "N = 300"],
        );
    }
    // The same N and phi as the dump's: the file can restart its own run.
    std::fs::write(&scene, "n = 300\nphi = 0.05\ne = 0.7\n").unwrap();
    let out = Command::new(crate::common::bin_path())
        .args(["run", s, "--from", d, "--cpp", "2", "--sample-every", "1"])
        .args(["--no-spectra", "--backend", "edmd"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stderr);
    crate::common::assert_ok(&out, "the command");
    assert!(text.contains(&format!("e = 0.7 ({s}: e)")), "{text}");
    // A dump that carries its run (e = 0.5): the file's e = 0.7 contradicts it.
    let ours = crate::common::edmd_run_dump(&dir.join("first"), "2", &["--sample-every", "1"]);
    refused(
        &[
            s,
            "--from",
            ours.to_str().unwrap(),
            "--cpp",
            "4",
            "--sample-every",
            "1",
        ],
        &format!("{s}: e"),
        &["e = 0.5", "--override-dump"],
    );
}

#[test]
fn a_sample_finer_than_one_collision_is_refused() {
    // One collision advances the cpp count by 2/N = 0.004 at N = 500: a sample every 0.001 cpp
    // cannot be taken (edmd's clock is whole collisions), so it is refused, not clipped.
    refused(
        &["--n", "500", "--cpp", "1", "--sample-every", "0.001"],
        "--sample-every",
        &["collision"],
    );
}

#[test]
fn a_run_that_would_never_end_is_refused_with_its_predicted_cost() {
    refused(
        &["--cpp", "1e30", "--backend", "edmd"],
        "--cpp",
        &["predicted"],
    );
    refused(
        &["--cpp", "1e30", "--backend", "dem-cpu"],
        "--cpp",
        &["predicted"],
    );
}

/// Issue 24 item 6: the time bound is 7 days (engine/admission.rs, `MAX_PREDICTED_S`), and its
/// refusal names `--cpp` and `--no-time-limit`. 1.5·10⁹ cpp at N = 2096 on edmd is about 30
/// days (1.75e-3 s per cpp in the cost model): within the one-year bound it replaced, beyond a
/// week. `--no-time-limit` lifts the bound: the same `--cpp 1e308` on dem-cpu then passes the
/// admission and the next check speaks (a softness whose contacts overlap by more than 0.4 d at
/// φ = 0.01), where without it the time is refused first.
#[test]
fn a_run_beyond_seven_days_names_no_time_limit_which_lifts_the_bound() {
    refused(
        &["--cpp", "1e308"],
        "--cpp",
        &["7-day bound", "--no-time-limit"],
    );
    // A box so dilute that its cell crossings alone put one cpp beyond the bound: no run length
    // helps, so the refusal names --phi (it named --cpp before 2026-12-25).
    refused(
        &["--phi", "1e-300", "--n", "100"],
        "--phi",
        &[
            "a box this dilute",
            "for any run",
            "7-day bound",
            "--no-time-limit",
        ],
    );
    refused(
        &["--backend", "edmd", "--cpp", "1.5e9"],
        "--cpp",
        &["7-day bound", "--no-time-limit"],
    );
    let dem = [
        "--backend",
        "dem-cpu",
        "--phi",
        "0.01",
        "--softness",
        "0.5",
        "--cpp",
        "1e308",
    ];
    refused(&dem, "--cpp", &["7-day bound"]);
    let mut lifted = dem.to_vec();
    lifted.push("--no-time-limit");
    refused(&lifted, "--softness", &["overlaps"]);
}

#[test]
fn replica_seeds_that_would_wrap_past_2_to_the_64_are_refused() {
    let dir = scratch("seed-wrap");
    refused(
        &[
            "--seed",
            "18446744073709551615",
            "--replicas",
            "2",
            "--n",
            "500",
            "--cpp",
            "1",
            "--sample-every",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
        "--seed",
        &[],
    );
}

#[test]
fn a_missing_required_argument_is_one_line_naming_it() {
    let out = Command::new(crate::common::bin_path())
        .args(["scan", "--phi", "0.1"])
        .output()
        .unwrap();
    crate::common::assert_one_line_naming(&out, "scan --phi 0.1", "--out");
}

#[test]
fn a_dump_with_overlapping_spheres_says_overlap() {
    let dir = scratch("overlap");
    let dump = write_dump(
        &dir,
        10.0,
        &[[1.0, 1.0, 1.0], [1.5, 1.0, 1.0], [5.0, 5.0, 5.0]],
        &[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    );
    refused_from_on_each_engine(&dump, "overlap");
}

#[test]
fn a_dump_whose_box_is_smaller_than_a_diameter_names_the_box() {
    let dir = scratch("tiny-box");
    let dump = write_dump(
        &dir,
        0.8,
        &[[0.1, 0.1, 0.1], [0.5, 0.5, 0.5]],
        &[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
    );
    let out = Command::new(crate::common::bin_path())
        .args(["run", "--cpp", "1", "--from", dump.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--from") && err.contains("box"), "{err}");
    assert!(!err.contains("--phi"), "blames --phi: {err}");
}

#[test]
fn a_dump_with_velocities_whose_energy_overflows_is_refused_not_a_panic() {
    // 1e300² overflows f64: the temperature is infinite and edmd's rescale factor 0 (a panic,
    // exit 101, before this was refused).
    let dir = scratch("huge-velocities");
    let dump = lattice_dump(&dir, 1e300);
    refused_from_on_each_engine(&dump, "velocit");
    // All at rest: no temperature to rescale to.
    let dump = lattice_dump(&dir, 0.0);
    refused(
        &[
            "--from",
            dump.to_str().unwrap(),
            "--cpp",
            "1",
            "--backend",
            "edmd",
        ],
        "--from",
        &["velocit"],
    );
}

#[test]
fn a_killed_run_leaves_the_timeseries_rows_it_had() {
    // timeseries.csv is written row by row as the samples arrive (flushed), result.json at the
    // end: a run killed part way leaves its rows (before: an empty folder). The run would take
    // an hour (10⁷ cpp); it is killed as soon as three rows after the header are there, or after
    // 60 s, which fails the test.
    let dir = scratch("killed");
    let mut child = crate::common::spawn_quiet(
        Command::new(crate::common::bin_path())
            .args([
                "run",
                "--backend",
                "edmd",
                "--n",
                "500",
                "--cpp",
                "10000000",
                "--sample-every",
                "1",
                "--no-spectra",
                "--out",
            ])
            .arg(&dir),
    );
    let text = crate::common::wait_for_lines(&dir.join("timeseries.csv"), 4, 60, 50);
    child.kill().unwrap();
    child.wait().unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 4, "no rows while the run went: {text:?}");
    assert!(
        lines[0].starts_with("cpp,time,temperature,a2,collisions,events"),
        "{}",
        lines[0]
    );
    let first: Vec<f64> = lines[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(
        first[0], 0.0,
        "the first row is the cpp-0 sample: {}",
        lines[1]
    );
    assert!(
        !dir.join("result.json").exists(),
        "result.json before the end"
    );
}

#[test]
fn on_an_80_column_terminal_the_verdict_stays_and_a_run_without_out_says_so() {
    // Under a pseudo-terminal (util-linux `script`) of 80 columns the progress bar is drawn; the
    // verdict must come after the bar's last erase (ESC[2K), not before it, where the final
    // clear wiped it. Skipped where `script` is missing.
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("a_verdict_under_a_pty: skipped: no `script` (util-linux)");
        return;
    }
    let bin = crate::common::bin_path();
    let inner = format!(
        "stty cols 80 2>/dev/null; '{}' run --backend edmd --n 2096 --cpp 300 --no-spectra",
        bin.display()
    );
    let out = Command::new("script")
        .args(["-qec", &inner, "/dev/null"])
        .env_remove("CI")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let after_last_erase = text.rsplit("\x1b[2K").next().unwrap_or("");
    assert!(
        after_last_erase.contains("verdict:"),
        "the verdict is not after the bar's last erase: {text:?}"
    );
    assert!(text.contains("nothing was written"), "{text:?}");
}

/// `--force` replaces the `--out` folder; without `--out` there is nothing to replace, and an
/// accepted flag that does nothing is refused rather than ignored.
#[test]
fn force_without_an_out_folder_is_refused() {
    refused(
        &["--backend", "edmd", "--n", "100", "--cpp", "20", "--force"],
        "--force",
        &["no --out"],
    );
}

/// Each error names what the user typed (issue 24 item 14): on 99e4dbd `--melt-cpp 1e12` and
/// `--softness 1e-320` were refused under `--cpp`, `--l-over-d 1e5` under `--n`, and `scan
/// --sample-every 1e-320` was accepted though `run` refuses an interval under 2/N. Numbers are
/// shown as typed (1e-320, not 320 digits).
#[test]
fn each_refusal_names_the_option_the_user_typed() {
    refused(&["--melt-cpp", "1e12"], "--melt-cpp", &["1e12", "melt"]);
    refused(
        &["--backend", "dem-cpu", "--softness", "1e-320"],
        "--softness",
        &["1e-320"],
    );
    refused(&["--l-over-d", "1e5"], "--l-over-d", &["particles"]);
    let dir = scratch("scan-sample-every");
    let out = crate::common::bin()
        .args(["scan", "--e", "0.25", "--l-over-d", "10", "--replicas", "1"])
        .args(["--sample-every", "1e-320", "--out"])
        .arg(dir.join("scan"))
        .output()
        .unwrap();
    crate::common::assert_refused(
        &out,
        "--sample-every: 1e-320 cpp is finer than one collision",
        "",
    );
}

#[test]
fn a_bad_scene_file_is_one_line_with_its_file_line_column_and_the_key() {
    // Issue 27 item 2: the toml crate's messages ("duplicate key", "invalid type: string
    // \"2096\", expected usize") lost the place; now FILE:LINE:COLUMN and the line itself.
    let dir = scratch("bad-scene-files");
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "type.toml",
            "e = 0.3\nn = \"2096\"\n",
            ":2:5:",
            "`n = \"2096\"`",
        ),
        (
            "dup.toml",
            "e = 0.3\ncpp = 50\ne = 0.4\n",
            ":3:1:",
            "`e = 0.4`",
        ),
        ("unknown.toml", "e = 0.3\nnn = 20\n", ":2:1:", "`nn = 20`"),
    ];
    for (name, text, place, quoted) in cases {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let out = crate::common::bin().arg("run").arg(&file).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: {stderr}");
        assert!(
            stderr.contains(&format!("{name}{place}")),
            "{name}: {stderr}"
        );
        assert!(stderr.contains(quoted), "{name}: {stderr}");
    }
    // Both sizes in one scene file: the message names the scene keys too.
    let file = dir.join("both.toml");
    std::fs::write(&file, "n = 100\nl_over_d = 10\n").unwrap();
    let out = crate::common::bin().arg("run").arg(&file).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("n or l_over_d"), "{stderr}");
}

#[test]
fn an_out_that_is_a_file_is_refused_before_anything_is_said() {
    // Issue 27 item 3: the refusal came after the engine line, as "cannot create 'afile': File
    // exists (os error 17)"; now one line, the same as scan's, and nothing before it.
    let dir = scratch("out-is-a-file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("afile");
    std::fs::write(&file, "mine").unwrap();
    let out = crate::common::bin()
        .args(["run", "--n", "300", "--cpp", "10", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    crate::common::assert_refused(&out, "--out:", "exists and is not a folder");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
}
