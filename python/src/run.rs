//! `run` and `scan` from Python: the CLI's [`granhcs_gpu::cli::run::run_with`] and
//! [`granhcs_gpu::scan::driver::run_scan`] with hooks that collect instead of print, the GIL
//! released while the engines run, and Python's signals (Ctrl-C) looked at between samples.

use std::sync::{Arc, Mutex};

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use granhcs_gpu::cli::run::RunHooks;
use granhcs_gpu::cli::Command;
use granhcs_gpu::engine::Finished;
use granhcs_gpu::error::InputError;
use granhcs_gpu::protocol::output::RunResult;
use granhcs_gpu::protocol::{Observer, Progress, Sample};

use crate::{f64_bytes, parse, to_py};

/// A Python error raised in a callback (or Ctrl-C seen between samples), kept until the run
/// has unwound so that Python gets it back as raised.
type Pending = Arc<Mutex<Option<PyErr>>>;

/// One replica as the run ended: result.json's value, the time series (columns and rows) and
/// the final state.
struct Replica {
    result: serde_json::Value,
    verdict: String,
    columns: Vec<String>,
    rows: Vec<f64>,
    box_length: f64,
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

/// What `run` told its user, collected.
#[derive(Default)]
struct Collected {
    lines: Vec<String>,
    warnings: Vec<String>,
    replicas: Vec<Replica>,
    written: Vec<String>,
}

/// The hooks of a Python `run`.
struct PyHooks {
    collected: Collected,
    observe: Option<Arc<Py<PyAny>>>,
    progress: Option<Py<PyAny>>,
    pending: Pending,
}

/// Keep the first Python error.
fn keep(pending: &Pending, err: PyErr) {
    let mut slot = pending.lock().unwrap_or_else(|p| p.into_inner());
    if slot.is_none() {
        *slot = Some(err);
    }
}

impl RunHooks for PyHooks {
    fn say(&mut self, line: &str) {
        self.collected.lines.push(line.to_string());
    }

    fn warn(&mut self, line: &str) {
        self.collected.warnings.push(line.to_string());
    }

    fn progress(&mut self, p: &Progress) {
        if let Some(cb) = &self.progress {
            let pending = self.pending.clone();
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (p.cpp, p.target_cpp, p.collisions_per_s)) {
                    keep(&pending, e);
                }
            });
        }
    }

    fn observers(&mut self, replica: usize) -> Vec<Box<dyn Observer>> {
        vec![Box::new(PyObserver {
            replica,
            callback: self.observe.clone(),
            pending: self.pending.clone(),
        })]
    }

    fn finished(
        &mut self,
        _replica: usize,
        _replicas: usize,
        result: &RunResult,
        finished: &Finished,
    ) -> anyhow::Result<()> {
        let record = &finished.record;
        let mut rows = Vec::new();
        for r in &record.rows {
            rows.extend([
                r.cpp,
                r.time,
                r.temperature,
                r.a2,
                r.collisions as f64,
                r.events as f64,
            ]);
            rows.extend(&r.extra);
            rows.extend([r.ln_time, r.ln_temperature]);
        }
        let mut columns: Vec<String> = ["cpp", "time", "temperature", "a2", "collisions", "events"]
            .map(String::from)
            .to_vec();
        columns.extend(record.columns.iter().cloned());
        columns.extend(["ln_time".to_string(), "ln_temperature".to_string()]);
        let flat = |v: &[glam::DVec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f64>>();
        self.collected.replicas.push(Replica {
            result: result.to_value(),
            verdict: granhcs_gpu::protocol::output::verdict(result),
            columns,
            rows,
            box_length: finished.state.box_length,
            positions: flat(&finished.state.positions),
            velocities: flat(&finished.state.velocities),
        });
        Ok(())
    }

    fn done(&mut self, _out: Option<&std::path::Path>, written: &[std::path::PathBuf]) {
        self.collected.written = written.iter().map(|p| p.display().to_string()).collect();
    }
}

/// The observer that hands each sample to Python (`observe=`) and looks at Python's signals:
/// a Ctrl-C (or an exception in the callback) ends the run there, as the error of an observer.
struct PyObserver {
    replica: usize,
    callback: Option<Arc<Py<PyAny>>>,
    pending: Pending,
}

impl Observer for PyObserver {
    fn name(&self) -> &str {
        "python"
    }

    fn sample(&mut self, s: &Sample<'_>) -> Result<Vec<f64>, String> {
        let outcome = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            if let Some(cb) = &self.callback {
                let d = PyDict::new(py);
                d.set_item("replica", self.replica)?;
                d.set_item("index", s.index)?;
                d.set_item("cpp", s.cpp)?;
                d.set_item("time", s.time)?;
                d.set_item("temperature", s.temperature)?;
                d.set_item("a2", s.a2)?;
                d.set_item("collisions", s.collisions)?;
                d.set_item("ln_time", s.ln_time)?;
                d.set_item("ln_temperature", s.ln_temperature)?;
                cb.call1(py, (d,))?;
            }
            Ok(())
        });
        outcome.map(|()| Vec::new()).map_err(|e| {
            let text = Python::attach(|py| e.value(py).repr().map(|r| r.to_string()));
            keep(&self.pending, e);
            format!(
                "stopped from Python at cpp {}: {}",
                s.cpp,
                text.unwrap_or_else(|_| "an exception".into())
            )
        })
    }
}

/// One replica as Python gets it: (result.json text, the verdict in words, columns, rows as
/// f64 bytes, L, positions, velocities).
type ReplicaTuple<'py> = (
    String,
    String,
    Vec<String>,
    Bound<'py, PyBytes>,
    f64,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
);

/// `run`: the argv of `granhcs-gpu run` → (status lines, warnings, replicas, files written).
/// `observe(sample)` is called at every sample, `progress(cpp, target_cpp, collisions_per_s)`
/// after each; the GIL is released in between.
#[pyfunction]
#[pyo3(signature = (argv, observe=None, progress=None))]
#[allow(clippy::type_complexity, reason = "one tuple for Python to unpack")]
pub(crate) fn run<'py>(
    py: Python<'py>,
    argv: Vec<String>,
    observe: Option<Py<PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(
    Vec<String>,
    Vec<String>,
    Vec<ReplicaTuple<'py>>,
    Vec<String>,
)> {
    let Command::Run(args) = parse(argv)? else {
        return Err(PyRuntimeError::new_err("not a run command line"));
    };
    let pending: Pending = Arc::default();
    let mut hooks = PyHooks {
        collected: Collected::default(),
        observe: observe.map(Arc::new),
        progress,
        pending: pending.clone(),
    };
    let outcome = py.detach(|| {
        granhcs_gpu::engine::check_environment()
            .map_err(|reason| InputError::new("GRANHCS_GPU_VARIANTS", reason))?;
        granhcs_gpu::cli::run::run_with(*args, &mut hooks)
    });
    if let Some(err) = pending.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(err);
    }
    outcome.map_err(to_py)?;
    let c = hooks.collected;
    let replicas = c
        .replicas
        .into_iter()
        .map(|r| {
            Ok((
                serde_json::to_string(&r.result).map_err(|e| to_py(e.into()))?,
                r.verdict,
                r.columns,
                f64_bytes(py, r.rows.into_iter()),
                r.box_length,
                f64_bytes(py, r.positions.into_iter()),
                f64_bytes(py, r.velocities.into_iter()),
            ))
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok((c.lines, c.warnings, replicas, c.written))
}

/// The scan's progress for Python: lines collected, `progress(done, total)` per replica.
struct PyScanProgress {
    lines: Mutex<Vec<String>>,
    notices: Mutex<Vec<String>>,
    done: Mutex<(usize, usize)>,
    callback: Option<Py<PyAny>>,
    pending: Pending,
}

impl granhcs_gpu::scan::driver::Progress for PyScanProgress {
    fn status(&self, line: &str) {
        self.lines
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(line.to_string());
    }

    fn notice(&self, line: &str) {
        self.notices
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(line.to_string());
    }

    fn start(&self, todo: &[granhcs_gpu::scan::grid::WorkItem], _round: Option<usize>) {
        *self.done.lock().unwrap_or_else(|p| p.into_inner()) = (0, todo.len());
        self.report();
    }

    fn replica_done(&self, _item: &granhcs_gpu::scan::grid::WorkItem) {
        self.done.lock().unwrap_or_else(|p| p.into_inner()).0 += 1;
        self.report();
    }

    fn finish(&self) {}
}

impl PyScanProgress {
    fn report(&self) {
        let (done, total) = *self.done.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(cb) = &self.callback {
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (done, total)) {
                    keep(&self.pending, e);
                }
            });
        }
    }
}

/// `scan`: the argv of `granhcs-gpu scan` → (report.json text, report.md, files written, status
/// lines, notices). `progress(done, total)` after each replica; the GIL is released meanwhile.
#[pyfunction]
#[pyo3(signature = (argv, progress=None))]
#[allow(clippy::type_complexity, reason = "one tuple for Python to unpack")]
pub(crate) fn scan(
    py: Python<'_>,
    argv: Vec<String>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, String, Vec<String>, Vec<String>, Vec<String>)> {
    let Command::Scan(args) = parse(argv)? else {
        return Err(PyRuntimeError::new_err("not a scan command line"));
    };
    let pending: Pending = Arc::default();
    let hooks = PyScanProgress {
        lines: Mutex::default(),
        notices: Mutex::default(),
        done: Mutex::default(),
        callback: progress,
        pending: pending.clone(),
    };
    let outcome = py.detach(|| -> anyhow::Result<_> {
        granhcs_gpu::engine::check_environment()
            .map_err(|reason| InputError::new("GRANHCS_GPU_VARIANTS", reason))?;
        let options = args.options()?;
        granhcs_gpu::scan::driver::run_scan(&options, &hooks)
            .map_err(granhcs_gpu::cli::args::scan_error)
    });
    if let Some(err) = pending.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(err);
    }
    let outcome = outcome.map_err(to_py)?;
    let report = serde_json::to_string(&outcome.report).map_err(|e| to_py(e.into()))?;
    let files = outcome
        .files
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let lines = hooks.lines.into_inner().unwrap_or_else(|p| p.into_inner());
    let notices = hooks
        .notices
        .into_inner()
        .unwrap_or_else(|p| p.into_inner());
    Ok((report, outcome.markdown, files, lines, notices))
}
