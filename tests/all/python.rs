//! The Python package (python/, issue 28): built with maturin into a wheel, installed into a
//! scratch folder of its own and tested there by its pytest suite (python/tests/), which compares
//! it with this build's binary (`GRANHCS_BIN`).
//!
//! Needs a Python with `maturin`, `pytest` and `numpy` (`pip install maturin pytest numpy`, plus
//! `ase` for the ASE round trips; `GRANHCS_PYTHON` picks the Python). Without one the test says
//! "skipped"; with `GRANHCS_REQUIRE_PYTHON=1` (set by .ci/run) a missing one is a failure
//! instead, and so is a pytest skip. The package is built with the `gpu` feature exactly where
//! this test binary is. The build shares cargo's target folder, so after the first time only
//! the package's own crate is compiled.

use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

use crate::common::{bin_path, scratch, source_dir};

fn require_python() -> bool {
    std::env::var("GRANHCS_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

/// The first Python that imports maturin, pytest and numpy: `$GRANHCS_PYTHON` when set, else
/// `python3` on the PATH.
fn python_with_maturin() -> Option<String> {
    let candidates: Vec<String> = match std::env::var("GRANHCS_PYTHON") {
        Ok(p) => vec![p],
        Err(_) => vec!["python3".into()],
    };
    candidates.into_iter().find(|py| {
        Command::new(py)
            .args(["-c", "import maturin, pytest, numpy"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// cargo's target folder for this build (`CARGO_TARGET_DIR`, else the one holding this test
/// binary: target/release/deps/all-… → target).
fn target_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("CARGO_TARGET_DIR") {
        return PathBuf::from(dir);
    }
    let exe = std::env::current_exe().unwrap();
    exe.ancestors()
        .nth(3)
        .map_or_else(|| source_dir().join("target"), PathBuf::from)
}

fn run(what: &str, cmd: &mut Command) -> String {
    let o = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{what} failed:\n{text}");
    text
}

#[test]
fn the_python_package_builds_and_its_pytest_suite_passes() {
    let Some(py) = python_with_maturin() else {
        assert!(
            !require_python(),
            "no python3 with maturin, pytest and numpy (pip install maturin pytest numpy ase), and GRANHCS_REQUIRE_PYTHON=1 makes a skip a failure"
        );
        let _ = writeln!(
            std::io::stderr(),
            "python: skipped: no python3 with maturin, pytest and numpy"
        );
        return;
    };
    let dir = scratch("python-package");
    std::fs::create_dir_all(&dir).unwrap();
    let wheels = dir.join("wheels");
    let mut build = Command::new(&py);
    build
        .args(["-m", "maturin", "build", "--release", "--manifest-path"])
        .arg(source_dir().join("python/Cargo.toml"))
        .arg("--out")
        .arg(&wheels)
        .env("CARGO_TARGET_DIR", target_dir());
    if !cfg!(feature = "gpu") {
        build.arg("--no-default-features");
    }
    run("maturin build", &mut build);
    let wheel = std::fs::read_dir(&wheels)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .expect("maturin wrote no wheel");
    // The wheel installed into a folder of its own, put first on the Python's path: the
    // package as `pip install` gives it, nothing of the source tree (a venv made from a venv
    // would not see the first one's numpy and pytest).
    let site = dir.join("site");
    run(
        "pip install the wheel",
        Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--no-deps",
                "--no-index",
                "--quiet",
                "--target",
            ])
            .arg(&site)
            .arg(&wheel),
    );
    let mut pytest = Command::new(&py);
    pytest
        .args(["-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider"])
        .arg(source_dir().join("python/tests"))
        .current_dir(&dir)
        .env("PYTHONPATH", &site)
        .env("GRANHCS_BIN", bin_path());
    let out = run("pytest", &mut pytest);
    let _ = writeln!(std::io::stderr(), "{out}");
    // A skip inside the suite (no ase, no pandas) is a failure where CI asks for everything
    // but pandas (optional, and said so in docs/python.md).
    if require_python() {
        let skipped: Vec<&str> = out
            .lines()
            .filter(|l| l.starts_with("SKIPPED") && !l.contains("pandas"))
            .collect();
        assert!(
            skipped.is_empty(),
            "GRANHCS_REQUIRE_PYTHON=1 and pytest skipped: {skipped:?}"
        );
    }
}
