//! `granhcs._native`: the extension module under the Python package `granhcs` (python/granhcs/).
//!
//! It calls only the library's public API (`granhcs_gpu::…`), the same functions the CLI's
//! commands call. Keywords arrive as the command line they stand for ([`keywords`] turns
//! `n=300` into `--n=300`), so clap parses them and the library checks them exactly as for
//! `granhcs-gpu run` or `scan`: one validation. Errors go back through the same table
//! ([`keywords::to_python`]), naming `n=` where the CLI names `--n`. Arrays cross as bytes of
//! little-endian f64 (numpy reads them without a copy); everything else as JSON text.

mod keywords;
mod run;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use granhcs_gpu::cli::{Cli, Command};
use granhcs_gpu::error::InputError;

/// An error of the library as Python sees it: bad input (an [`InputError`], or a keyword clap
/// rejects) is a `ValueError` naming the keyword; anything else a `RuntimeError` with the CLI's
/// one line.
pub(crate) fn to_py(err: anyhow::Error) -> PyErr {
    if let Some(input) = err.downcast_ref::<InputError>() {
        PyValueError::new_err(keywords::to_python(&input.to_string()))
    } else {
        PyRuntimeError::new_err(keywords::to_python(&granhcs_gpu::cli::one_line(&err)))
    }
}

/// Parse `argv` (the command and its flags, without the program name) as the CLI does.
pub(crate) fn parse(argv: Vec<String>) -> PyResult<Command> {
    let full = std::iter::once("granhcs-gpu".to_string()).chain(argv);
    match <Cli as clap::Parser>::try_parse_from(full) {
        Ok(cli) => Ok(cli.command),
        Err(err) => {
            let line = granhcs_gpu::cli::one_line_clap_error(&err);
            let line = line.strip_prefix("error: ").unwrap_or(&line);
            Err(PyValueError::new_err(keywords::to_python(line)))
        }
    }
}

/// f64s as little-endian bytes.
pub(crate) fn f64_bytes<'py>(
    py: Python<'py>,
    values: impl Iterator<Item = f64>,
) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

/// Little-endian f64 bytes as 3-vectors.
fn vectors(bytes: &[u8], what: &str) -> PyResult<Vec<glam::DVec3>> {
    if bytes.len() % 24 != 0 {
        return Err(PyValueError::new_err(format!(
            "{what}: {} bytes are not a whole number of (x, y, z) rows of f64",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(24)
        .map(|c| {
            let f = |i: usize| f64::from_le_bytes(c[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
            glam::DVec3::new(f(0), f(1), f(2))
        })
        .collect())
}

/// `theory`: the argv of `granhcs-gpu theory` → (the rows of `--format json` as JSON text, the
/// warnings it prints).
#[pyfunction]
fn theory(argv: Vec<String>) -> PyResult<(String, Vec<String>)> {
    let Command::Theory(args) = parse(argv)? else {
        return Err(PyRuntimeError::new_err("not a theory command line"));
    };
    let (rows, warnings) = granhcs_gpu::cli::theory::json_rows(&args).map_err(to_py)?;
    let text = serde_json::to_string(&rows).map_err(|e| to_py(e.into()))?;
    Ok((text, warnings))
}

/// The state of extended-XYZ `text` as `spectra`, `run --from` and ASE read it: (N, L, positions,
/// velocities or None, mass or None, time, cpp, notes).
#[pyfunction]
#[allow(clippy::type_complexity, reason = "one tuple for Python to unpack")]
fn read_extxyz<'py>(
    py: Python<'py>,
    text: &str,
    name: &str,
) -> PyResult<(
    usize,
    f64,
    Bound<'py, PyBytes>,
    Option<Bound<'py, PyBytes>>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Vec<String>,
)> {
    let d = granhcs_gpu::dump::read_dump_str(text, name, None)
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let flat = |v: &[glam::DVec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f64>>();
    Ok((
        d.state.n(),
        d.state.box_length,
        f64_bytes(py, flat(&d.state.positions).into_iter()),
        d.has_velocities
            .then(|| f64_bytes(py, flat(&d.state.velocities).into_iter())),
        d.mass,
        d.time,
        d.cpp,
        d.notes,
    ))
}

/// Extended XYZ of a state as the program writes its dumps (species X, m = 1, radius ½).
#[pyfunction]
fn write_extxyz(
    positions: &[u8],
    velocities: &[u8],
    box_length: f64,
    time: Option<f64>,
    cpp: Option<f64>,
) -> PyResult<String> {
    let state = state_of(positions, Some(velocities), box_length)?;
    let mut out = Vec::new();
    granhcs_gpu::dump::extxyz::write(&mut out, &state, time, cpp)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    String::from_utf8(out).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// A state from positions (wrapped into the box) and velocities (zero when `None`).
fn state_of(
    positions: &[u8],
    velocities: Option<&[u8]>,
    box_length: f64,
) -> PyResult<granhcs_gpu::state::ParticleState> {
    if !(box_length.is_finite() && box_length > 0.0) {
        return Err(PyValueError::new_err(keywords::to_python(&format!(
            "--box: box side {box_length} must be > 0"
        ))));
    }
    let positions: Vec<glam::DVec3> = vectors(positions, "positions")?
        .into_iter()
        .map(|p| granhcs_gpu::state::wrap_position(p, box_length))
        .collect();
    let velocities = match velocities {
        Some(v) => vectors(v, "velocities")?,
        None => vec![glam::DVec3::ZERO; positions.len()],
    };
    if velocities.len() != positions.len() {
        return Err(PyValueError::new_err(format!(
            "velocities: {} rows, and positions has {}: one velocity per particle",
            velocities.len(),
            positions.len()
        )));
    }
    if positions.is_empty() {
        return Err(PyValueError::new_err(
            "positions: no particles: the spectra need at least one",
        ));
    }
    if let Some(bad) = positions.iter().chain(&velocities).find(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "positions, velocities: {bad} is not finite"
        )));
    }
    Ok(granhcs_gpu::state::ParticleState {
        box_length,
        positions,
        velocities,
    })
}

/// `spectra`: R, P, P⊥ of shells 1..=shells of one state (m = `mass`), as `spectra --format
/// json` gives them: JSON text with n, box, R, P, modes_per_shell, P_transverse, k, mass, method.
#[pyfunction]
#[pyo3(signature = (positions, velocities, box_length, shells, method, mass))]
fn spectra(
    py: Python<'_>,
    positions: &[u8],
    velocities: Option<&[u8]>,
    box_length: f64,
    shells: usize,
    method: &str,
    mass: f64,
) -> PyResult<String> {
    use granhcs_gpu::cli::spectra::{check_shells, method_name, MethodChoice};
    check_shells(shells).map_err(|e| to_py(e.into()))?;
    let choice = <MethodChoice as clap::ValueEnum>::from_str(method, true).map_err(|_| {
        PyValueError::new_err(format!(
            "method=: '{method}' is not one of 'auto', 'direct', 'mesh'"
        ))
    })?;
    if !(mass.is_finite() && mass > 0.0) {
        return Err(PyValueError::new_err(format!(
            "mass=: {mass} must be a positive number"
        )));
    }
    let state = state_of(positions, velocities, box_length)?;
    let has_velocities = velocities.is_some();
    let method = choice.method(state.n(), shells);
    let spec = py
        .detach(|| granhcs_gpu::spectra::spectra(&state, shells, method))
        .map_err(|e| to_py(e.into()))?
        .scaled_to_mass(mass);
    let l = state.box_length;
    let k: Vec<f64> = (1..=shells)
        .map(|s| 2.0 * std::f64::consts::PI * s as f64 / l)
        .collect();
    let out = serde_json::json!({
        "n": state.n(),
        "box": l,
        "R": spec.r,
        "P": has_velocities.then_some(&spec.p),
        "modes_per_shell": spec.modes_per_shell,
        "P_transverse": has_velocities.then_some(&spec.p_transverse),
        "k": k,
        "mass": mass,
        "method": method_name(method),
    });
    Ok(out.to_string())
}

/// `detect`: the paper's detector over a time series, (cpp, R, P) per sample, both fields as the
/// run feeds them: JSON text `{"vortex": …, "cluster": …}` with result.json's verdict keys.
#[pyfunction]
fn detect(cpp: Vec<f64>, r: Vec<Vec<f64>>, p: Vec<Vec<f64>>) -> PyResult<String> {
    let mut d = granhcs_gpu::detector::Detectors::new();
    for ((c, r), p) in cpp.iter().zip(&r).zip(&p) {
        d.push(*c, r, p)
            .map_err(|e| PyValueError::new_err(format!("spectra_series: {e}")))?;
    }
    let (vortex, cluster) = d.results();
    Ok(serde_json::json!({ "vortex": vortex, "cluster": cluster }).to_string())
}

/// The keyword table: (Python keyword, CLI option) for every keyword that is not the option's
/// name with `_` for `-`.
#[pyfunction]
fn keyword_table() -> Vec<(&'static str, &'static str)> {
    keywords::IRREGULAR.to_vec()
}

/// Whether this build has the `gpu` feature (dem-gpu, `adapters`).
#[pyfunction]
fn has_gpu() -> bool {
    cfg!(feature = "gpu")
}

/// The crate version and git revision the module was built from.
#[pyfunction]
fn version() -> (&'static str, &'static str) {
    (
        granhcs_gpu::protocol::output::VERSION,
        granhcs_gpu::protocol::output::git_rev(),
    )
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(theory, m)?)?;
    m.add_function(wrap_pyfunction!(spectra, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(read_extxyz, m)?)?;
    m.add_function(wrap_pyfunction!(write_extxyz, m)?)?;
    m.add_function(wrap_pyfunction!(keyword_table, m)?)?;
    m.add_function(wrap_pyfunction!(keywords::argv, m)?)?;
    m.add_function(wrap_pyfunction!(has_gpu, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::scan, m)?)?;
    Ok(())
}
