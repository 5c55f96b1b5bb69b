//! Running a scan's work list: replicas in parallel (`--jobs`), one JSON line per finished
//! replica appended to `replicas.jsonl` and flushed before the next is written, and resume: the
//! lines already there are read first and their replicas skipped. A truncated or corrupt last
//! line (the machine died mid-write) is reported, removed and its replica rerun.

use std::collections::HashSet;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use serde_json::{json, Value};

use super::brackets::Replica;
use super::grid::{key, Key, WorkItem};
use super::ScanError;
use crate::protocol::observers::SpectraObserver;
use crate::protocol::output::result_json;
use crate::protocol::{run_edmd, Observer, Scene};

/// The file name of the replica records inside a scan folder.
pub const REPLICAS_FILE: &str = "replicas.jsonl";

/// How each replica runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Collisions per particle after the melt.
    pub cpp: f64,
    /// TC model time (edmd), off when `None`.
    pub tc: Option<f64>,
    /// Replicas run at the same time (threads).
    pub jobs: usize,
}

/// The records of a replicas.jsonl file, and a message when its last line had to be dropped.
#[derive(Debug, Default)]
pub struct Existing {
    /// The parsed lines, first occurrence of each key only.
    pub lines: Vec<Value>,
    /// What was repaired, for the user.
    pub repaired: Option<String>,
}

/// The key of a record line.
pub fn line_key(v: &Value) -> Result<Key, String> {
    let r = Replica::from_json(v)?;
    Ok(key(r.e, r.phi, r.l_over_d, r.replica))
}

/// Read `path` (missing: empty). A bad last line is dropped and the file rewritten without it
/// (`repaired` says so); a bad line before the last is an error, never silently skipped.
pub fn read_existing(path: &Path) -> Result<Existing, ScanError> {
    let io = |source| ScanError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Existing::default()),
        Err(e) => return Err(io(e)),
    };
    let raw: Vec<&str> = text.lines().collect();
    let mut out = Existing::default();
    let mut seen = HashSet::new();
    let mut rewrite = !text.is_empty() && !text.ends_with('\n');
    for (i, line) in raw.iter().enumerate() {
        if line.trim().is_empty() {
            rewrite = true;
            continue;
        }
        let parsed: Result<Value, String> = serde_json::from_str::<Value>(line)
            .map_err(|e| e.to_string())
            .and_then(|v| line_key(&v).map(|k| (v, k)))
            .map(|(v, k)| {
                if seen.insert(k) {
                    out.lines.push(v.clone());
                }
                v
            });
        if let Err(message) = parsed {
            if i + 1 == raw.len() {
                out.repaired = Some(format!(
                    "{}: line {} is truncated or corrupt ({message}): removed, its replica runs again",
                    path.display(),
                    i + 1
                ));
                rewrite = true;
            } else {
                return Err(ScanError::Corrupt {
                    path: path.display().to_string(),
                    line: i + 1,
                    message,
                });
            }
        }
    }
    if rewrite {
        write_lines(path, &out.lines)?;
    }
    Ok(out)
}

/// Write `lines` to `path`, one per line (replacing it; through a temporary file and a rename).
pub fn write_lines(path: &Path, lines: &[Value]) -> Result<(), ScanError> {
    let io = |source| ScanError::Io {
        path: path.display().to_string(),
        source,
    };
    let tmp = path.with_extension("jsonl.tmp");
    let mut text = String::new();
    for v in lines {
        text.push_str(&v.to_string());
        text.push('\n');
    }
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Run one replica on edmd and return its replicas.jsonl record: `result.json`'s keys (DESIGN
/// §6) with `l_over_d` the grid value, plus `replica`, `l_over_d_actual` and `cpp_target`.
pub fn run_replica(item: &WorkItem, cfg: &RunConfig) -> Result<Value, ScanError> {
    let fail = |message: String| ScanError::Replica {
        e: item.e,
        phi: item.phi,
        l_over_d: item.l_over_d,
        replica: item.replica,
        message,
    };
    let wall = Instant::now();
    let scene = Scene {
        e: item.e,
        phi: item.phi,
        l_over_d: Some(item.l_over_d),
        cpp: cfg.cpp,
        seed: item.seed,
        tc: cfg.tc,
        ..Scene::default()
    }
    .resolve()
    .map_err(|e| fail(e.to_string()))?;
    let mut observers: Vec<Box<dyn Observer>> = vec![Box::new(SpectraObserver::new())];
    let (record, state) =
        run_edmd(&scene, None, &mut observers, &mut |_| {}).map_err(|e| fail(e.to_string()))?;
    let mut keys = Vec::new();
    for o in observers.iter_mut() {
        keys.extend(o.finish(&state, &record).map_err(fail)?);
    }
    let mut v = result_json(&scene, &record, keys, wall.elapsed().as_secs_f64());
    if let Value::Object(m) = &mut v {
        m.insert("l_over_d".into(), json!(item.l_over_d));
        m.insert("replica".into(), json!(item.replica));
        m.insert("l_over_d_actual".into(), json!(record.box_length));
        m.insert("cpp_target".into(), json!(cfg.cpp));
    }
    Ok(v)
}

/// The items of `items` not yet in `existing`.
pub fn pending(items: &[WorkItem], existing: &[Value]) -> Vec<WorkItem> {
    let done: HashSet<Key> = existing.iter().filter_map(|v| line_key(v).ok()).collect();
    items
        .iter()
        .filter(|w| !done.contains(&w.key()))
        .copied()
        .collect()
}

/// Run `todo` with `cfg.jobs` threads, appending each finished replica's line to `path` and
/// flushing it at once. `on_done(done, total)` is called after each line.
pub fn run_items(
    todo: &[WorkItem],
    cfg: &RunConfig,
    path: &Path,
    on_done: &(dyn Fn(usize, usize) + Sync),
) -> Result<(), ScanError> {
    use rayon::prelude::*;
    let io = |source| ScanError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    let file = Mutex::new(file);
    let done = Mutex::new(0usize);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.jobs.max(1))
        .build()
        .map_err(|e| io(std::io::Error::other(e.to_string())))?;
    pool.install(|| {
        todo.par_iter().with_max_len(1).try_for_each(|item| {
            let line = run_replica(item, cfg)?;
            let mut text = line.to_string();
            text.push('\n');
            {
                let mut f = file.lock().unwrap_or_else(|p| p.into_inner());
                f.write_all(text.as_bytes()).map_err(io)?;
                f.flush().map_err(io)?;
            }
            let mut d = done.lock().unwrap_or_else(|p| p.into_inner());
            *d += 1;
            on_done(*d, todo.len());
            Ok(())
        })
    })
}
