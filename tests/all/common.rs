//! Helpers shared by the integration tests: where the program and the source tree are, the
//! program as a command, its output checked, scratch folders and JSON files read, the GPU context
//! (or a skip that says so), the lock that keeps GPU tests serial; the small runs, scans and
//! settings several test modules start from (`quick_bench`, `quick_trade`, `DUMP_AT_CPP_2`,
//! `edmd_run_dump`, `dem_settings`), command runners (`folders_into`, `spawn_quiet`,
//! `wait_for_lines`) and assertion helpers that state their rule once. Look here before writing
//! a helper in a test module.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The program under test: `GRANHCS_BIN` when set, else the binary cargo built beside these
/// tests. A test binary carried to another machine without the build tree (scripts/gpu-pack.sh,
/// scripts/gpu-check.sh) is given the carried program this way. Every test that launches the
/// program resolves it here.
pub(crate) fn bin_path() -> PathBuf {
    std::env::var_os("GRANHCS_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_granhcs-gpu")),
        PathBuf::from,
    )
}

/// Where tests write their scratch folders: `GRANHCS_TARGET_TMPDIR` when set (a folder of the
/// carried check's own), else cargo's `target/tmp`.
pub(crate) fn scratch_root() -> PathBuf {
    std::env::var_os("GRANHCS_TARGET_TMPDIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")), PathBuf::from)
}

/// The source tree's root (for `shaders/` and `tests/data/`): `GRANHCS_SOURCE_DIR` when set (the
/// pack, which carries both), else the tree these tests were built from.
pub(crate) fn source_dir() -> PathBuf {
    std::env::var_os("GRANHCS_SOURCE_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
}

/// The program under test as a command (stdout and stderr are pipes, so every message takes its
/// plain form).
pub(crate) fn bin() -> Command {
    Command::new(bin_path())
}

/// `name`'s scratch folder below [`scratch_root`], removed if an earlier run left it (not
/// created: the commands under test create their `--out`).
pub(crate) fn scratch(name: &str) -> PathBuf {
    let dir = scratch_root().join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `out`'s stdout and stderr, after asserting that the command succeeded (the panic shows both
/// and `context`, typically the arguments).
pub(crate) fn assert_ok(out: &Output, context: &str) -> (String, String) {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "{context} failed ({:?}): {stdout}{stderr}",
        out.status.code()
    );
    (stdout, stderr)
}

/// Assert that `out` is a refusal of bad input: exit 2 and one line on stderr that starts
/// `error: OPTION:` (the option to change) and holds `words`; returns that line.
pub(crate) fn assert_refused(out: &Output, option: &str, words: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    assert!(
        err.starts_with(&format!("error: {option}")) && err.contains(words),
        "expected a refusal naming {option} and saying '{words}': {err}"
    );
    err
}

/// A JSON file, parsed (panics naming the file).
pub(crate) fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[cfg(feature = "gpu")]
pub(crate) use gpu_helpers::*;

#[cfg(feature = "gpu")]
mod gpu_helpers {
    use std::io::Write;
    use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};

    use granhcs_gpu::gpu::{GpuContext, GpuError};

    /// The one device every GPU test shares, or `None` when there is no adapter. Behind a mutex:
    /// holding the guard is what makes GPU tests run one at a time.
    static GPU: OnceLock<Option<Mutex<GpuContext>>> = OnceLock::new();

    /// Whether `GRANHCS_REQUIRE_GPU=1`: then a test that would skip for lack of an adapter fails.
    pub(crate) fn require_gpu() -> bool {
        std::env::var("GRANHCS_REQUIRE_GPU").is_ok_and(|v| v == "1")
    }

    /// Print a line that the test harness does not capture, so skips are seen in every run.
    pub(crate) fn note(line: &str) {
        let _ = writeln!(std::io::stderr(), "{line}");
    }

    /// The shared GPU context, locked for the caller's test; `None` (after printing
    /// `TEST: skipped: no adapter`) when wgpu finds no adapter. With `GRANHCS_REQUIRE_GPU=1` a
    /// missing adapter panics instead. Any other failure to open the device panics.
    pub(crate) fn gpu_or_skip(test: &str) -> Option<MutexGuard<'static, GpuContext>> {
        let slot = GPU.get_or_init(|| {
            granhcs_gpu::gpu::quiet_vulkan_loader();
            match GpuContext::new(None) {
                Ok(ctx) => Some(Mutex::new(ctx)),
                Err(GpuError::NoAdapter) => None,
                Err(err) => panic!("an adapter exists but the device did not open: {err}"),
            }
        });
        match slot {
            // A test that panicked while holding the lock leaves the context usable.
            Some(lock) => Some(lock.lock().unwrap_or_else(PoisonError::into_inner)),
            None if require_gpu() => {
                panic!("{test}: no adapter, and GRANHCS_REQUIRE_GPU=1 makes a skip a failure")
            }
            None => {
                note(&format!("{test}: skipped: no adapter"));
                None
            }
        }
    }
}

/// The replica lines of a scan folder by (e, φ, L/d, replica), without the wall-clock fields
/// (`wall_s`, `timing`, `collisions_per_s`), so that two runs of one replica compare equal; panics
/// on a replica that stands twice or a torn last line (a missing file is no lines).
pub(crate) fn replica_lines(dir: &Path) -> std::collections::BTreeMap<String, serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("replicas.jsonl")).unwrap_or_default();
    assert!(text.is_empty() || text.ends_with('\n'), "a torn last line");
    let mut by_key = std::collections::BTreeMap::new();
    for line in text.lines() {
        let mut v: serde_json::Value = serde_json::from_str(line).unwrap();
        let o = v.as_object_mut().unwrap();
        for k in ["wall_s", "timing", "collisions_per_s"] {
            o.remove(k);
        }
        let key = format!("{}/{}/{}/{}", v["e"], v["phi"], v["l_over_d"], v["replica"]);
        assert!(
            by_key.insert(key.clone(), v).is_none(),
            "replica {key} twice"
        );
    }
    by_key
}

/// Reduced collision frequency ν/√T: Σ Δcpp / Σ Δt·√(T̄) over the samples (T̄ the geometric mean
/// of the interval's ends), which removes the cooling: the validations compare engines by it.
pub(crate) fn reduced_frequency(rows: &[granhcs_gpu::protocol::Row]) -> f64 {
    let (mut c, mut t) = (0.0, 0.0);
    for w in rows.windows(2) {
        c += w[1].cpp - w[0].cpp;
        t += (w[1].time - w[0].time) * (w[0].temperature * w[1].temperature).powf(0.25);
    }
    c / t
}

/// The keys every engine's `result.json` has (docs/output-contract.md), whatever the engine.
pub(crate) const RESULT_KEYS: &[&str] = &[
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

/// Run `granhcs-gpu COMMAND ARGS --out FOLDER` (a fresh scratch folder named `name`) and assert
/// that it is refused before any work: exit 2, one line on stderr naming `option`, the folder
/// not created.
pub(crate) fn assert_refused_before_out(command: &str, args: &[&str], option: &str, name: &str) {
    let never = scratch(name);
    let o = bin()
        .arg(command)
        .args(args)
        .arg("--out")
        .arg(&never)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    assert!(err.contains(option), "{args:?}: {err}");
    assert!(!never.exists(), "{args:?}: {} was created", never.display());
}

/// The keys every engine's replica line has (`replicas.jsonl` of `run --replicas` and `scan`;
/// docs/output-contract.md).
pub(crate) const REPLICA_LINE_KEYS: &[&str] = &[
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
];

/// The smallest `bench` the tests run, as its arguments: `engines` at N = 300, `cpp` per window,
/// one window each, JSON on stdout.
pub(crate) fn quick_bench<'a>(engines: &'a str, cpp: &'a str) -> [&'a str; 11] {
    [
        "bench",
        "--engines",
        engines,
        "--n",
        "300",
        "--cpp",
        cpp,
        "--repeats",
        "1",
        "--format",
        "json",
    ]
}

/// The smallest trade study the tests run (`bench --trade`), as its arguments: N = `n`, ε = 0.1,
/// S = 10, 2 cpp, one dem seed and two edmd seeds; `--out` and any other flags follow.
pub(crate) fn quick_trade(n: &str) -> [&str; 14] {
    [
        "bench",
        "--trade",
        "--n",
        n,
        "--softness",
        "0.1",
        "--steps-per-contact",
        "10",
        "--cpp",
        "2",
        "--seeds",
        "1",
        "--edmd-seeds",
        "2",
    ]
}

/// The dem settings ε = `softness`, S = `steps_per_contact` in `precision`, with the engine's
/// default neighbour-list capacity (`max_neighbours: None`): what the tests that build a dem
/// engine directly, not through the command line, run it with.
pub(crate) fn dem_settings(
    softness: f64,
    steps_per_contact: f64,
    precision: granhcs_gpu::precision::Precision,
) -> granhcs_gpu::protocol::dem::DemSettings {
    granhcs_gpu::protocol::dem::DemSettings {
        softness,
        steps_per_contact,
        precision,
        max_neighbours: None,
    }
}

/// The shortest run that leaves a dump (after the scene's flags): 2 cpp, a sample every cpp (a
/// `--cpp` below the default sample interval is refused) and one dump at its end,
/// `dump-00002.00.xyz`.
pub(crate) const DUMP_AT_CPP_2: &[&str] =
    &["--cpp", "2", "--sample-every", "1", "--dump-every", "2"];

/// A short edmd run at e = 0.5, N = 300 into `out` that dumps once, at its end (`run --backend
/// edmd --e 0.5 --n 300 --cpp CPP --dump-every CPP --no-spectra --out OUT`, then `extra`),
/// asserted to succeed. Returns the dump, which carries its run (e, seed, …) for a restart.
pub(crate) fn edmd_run_dump(out: &Path, cpp: &str, extra: &[&str]) -> PathBuf {
    let o = bin()
        .args(["run", "--backend", "edmd", "--e", "0.5", "--n", "300"])
        .args(["--cpp", cpp, "--dump-every", cpp, "--no-spectra", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert_ok(&o, &format!("the edmd run to cpp {cpp} {extra:?}"));
    let at: f64 = cpp.parse().unwrap();
    out.join(format!("dump-{at:08.2}.xyz"))
}

/// Every `.rs` file below `dir`, recursively, appended to `out` in the order the folders are read
/// (callers that need an order sort).
pub(crate) fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// A scene file for `run FILE`: `dir/scene.toml` holding `text` (`dir` created); its path.
pub(crate) fn scene_file(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join("scene.toml");
    std::fs::write(&file, text).unwrap();
    file
}

/// The mean and the sample standard deviation (n − 1 in the denominator) of `x`.
pub(crate) fn mean_sd(x: &[f64]) -> (f64, f64) {
    let k = x.len() as f64;
    let m = x.iter().sum::<f64>() / k;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (k - 1.0);
    (m, v.sqrt())
}

/// `command` started with its stdout and stderr discarded (a run the test kills or waits on and
/// whose messages it does not read).
pub(crate) fn spawn_quiet(command: &mut Command) -> std::process::Child {
    command
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// Poll `file` every `poll_ms` ms until it holds at least `lines` lines or `within_s` seconds have
/// passed (a file a running child writes); the text last read (empty while the file is missing).
pub(crate) fn wait_for_lines(file: &Path, lines: usize, within_s: u64, poll_ms: u64) -> String {
    let start = std::time::Instant::now();
    let mut text = String::new();
    while start.elapsed().as_secs() < within_s {
        text = std::fs::read_to_string(file).unwrap_or_default();
        if text.lines().count() >= lines {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(poll_ms));
    }
    text
}

/// The two-body collision of `granhcs_gpu::dem::calibration::two_body_collision` in precision
/// `R` with calibration `c`'s law (k, γ) and step dt, at unit approach speed along `direction`,
/// at contact `phase`, centred at `center`, within 10 000 steps (a calibrated collision ends in
/// far fewer: panics if it does not).
pub(crate) fn calibrated_collision<R: granhcs_gpu::dem::real::Real>(
    c: &granhcs_gpu::dem::calibration::Calibration,
    direction: [f64; 3],
    phase: f64,
    center: [f64; 3],
) -> granhcs_gpu::dem::calibration::CollisionOutcome {
    granhcs_gpu::dem::calibration::two_body_collision::<R>(
        c.k, c.gamma, c.dt, 1.0, direction, phase, center, 10_000,
    )
    .unwrap()
}

/// `granhcs-gpu COMMAND INPUTS… --out OUT`, the shape of the commands that read folders and write
/// one (merge, detect); its output, unchecked.
pub(crate) fn folders_into<P: AsRef<std::ffi::OsStr>>(
    command: &str,
    inputs: &[P],
    out: &Path,
) -> Output {
    bin()
        .arg(command)
        .args(inputs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// Assert that `out` is a one-line refusal that names `option` anywhere in its line: exit 2 and
/// exactly one line on stderr, starting `error: ` (unlike [`assert_refused`], the option need not
/// come first); `context` (typically the arguments) leads each failure message. Returns stderr.
pub(crate) fn assert_one_line_naming(out: &Output, context: &str, option: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{context}: {err}");
    assert_eq!(err.lines().count(), 1, "{context}: not one line: {err}");
    assert!(err.starts_with("error: "), "{context}: {err}");
    assert!(
        err.contains(option),
        "{context}: does not name {option}: {err}"
    );
    err
}
