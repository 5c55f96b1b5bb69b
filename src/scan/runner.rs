//! Running a scan's work list: replicas in parallel (`--jobs`), one JSON line per finished
//! replica appended to `replicas.jsonl` and flushed before the next is written, and resume: the
//! lines already there are read first and their replicas skipped. A truncated or corrupt last
//! line (the machine died mid-write) is reported, removed and its replica rerun.

use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::sync::Mutex;

use super::brackets::Mode;
use super::grid::{key, Key, WorkItem};
use super::line::{json_number, LineGrowth, Plan, ScanLine, SpectraSeries, StoredLine};
use super::{growth, ScanError};
use crate::engine::{run_replicas, EngineSpec, Finished};
use crate::protocol::growth_sampling::GrowthSampler;
use crate::protocol::observers::SpectraObserver;
use crate::protocol::{Observer, ProtocolError, Scene};

/// The file name of the replica records inside a scan folder.
pub const REPLICAS_FILE: &str = "replicas.jsonl";

/// How each replica runs.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Collisions per particle after the melt.
    pub cpp: f64,
    /// Collisions per particle between samples.
    pub sample_every: f64,
    /// The engine.
    pub engine: EngineSpec,
    /// edmd's TC model time (off when `None`).
    pub tc: Option<f64>,
    /// edmd's shear hold (`--hold-shear K2`; off when `None`).
    pub hold_shear: Option<u32>,
    /// Replicas run at the same time (threads on the CPU, the batch size on the GPU).
    pub jobs: usize,
    /// The scan's plan, stored in every line as `plan`.
    pub plan: Plan,
    /// Per-point plans `(e, φ, plan)` that replace `plan` for their point (a bisection's ends).
    pub plans: Vec<(f64, f64, Plan)>,
    /// The scan's `--seed`, stored in every line as `scan_seed`.
    pub scan_seed: u64,
    /// The scan's protocol digest ([`super::identity`]), stored in every line as `protocol`.
    pub protocol: String,
    /// Store the shell spectra of every sample in the line (`spectra`; `--keep-spectra`).
    pub keep_spectra: bool,
}

impl RunConfig {
    /// The plan stored in the lines of point (e, φ).
    pub fn plan_of(&self, e: f64, phi: f64) -> Plan {
        self.plans
            .iter()
            .find(|p| p.0 == e && p.1 == phi)
            .map_or_else(|| self.plan.clone(), |p| p.2.clone())
    }
}

/// The records of a replicas.jsonl file, and what reading it found.
#[derive(Debug, Default)]
pub struct Existing {
    /// The parsed lines, first occurrence of each key only.
    pub lines: Vec<StoredLine>,
    /// What was repaired (or, read only, would be), for the user.
    pub repaired: Option<String>,
    /// Lines that repeat a replica with another verdict (the first is kept), for the user.
    pub conflicts: Vec<String>,
    /// Whether the file on disk differs from `lines` in more than repeated lines (a torn or
    /// corrupt last line, blank lines, no final newline).
    pub needs_rewrite: bool,
}

/// The key of a record line: the exact bits of (e, φ, L/d) as written (JSON floats are written
/// and parsed exactly: serde_json's `float_roundtrip`) and the replica index.
pub fn line_key(line: &StoredLine) -> Key {
    key(line.e, line.phi, line.l_over_d, line.replica)
}

/// What a line says happened: collapsed, cpp reached, vortex and cluster verdicts.
fn verdict(line: &StoredLine) -> (bool, f64, Option<bool>, Option<bool>) {
    (
        line.collapsed,
        line.cpp_reached,
        line.unstable(Mode::Vortex),
        line.unstable(Mode::Cluster),
    )
}

/// Read folder `dir`'s replicas.jsonl as a reader of other commands' folders does (`merge`,
/// `detect`): only read, never repaired (a folder without one is refused, naming `DIR`); a torn last line is left out and said to `notice`,
/// with `left_out` saying where it is missing (e.g. "not in the merge"), and so is every repeated
/// replica with another verdict.
pub fn read_folder(
    dir: &Path,
    left_out: &str,
    notice: &dyn Fn(&str),
) -> Result<Existing, ScanError> {
    let path = dir.join(REPLICAS_FILE);
    if !path.is_file() {
        return Err(crate::error::InputError::new(
            "DIR",
            format!("'{}' has no {REPLICAS_FILE}", dir.display()),
        )
        .into());
    }
    let ex = read_lines(&path)?;
    if let Some(m) = &ex.repaired {
        notice(&format!(
            "warning: {m} ({left_out}; {} is left as it is)",
            dir.display()
        ));
    }
    for c in &ex.conflicts {
        notice(&format!("warning: {c}"));
    }
    Ok(ex)
}

/// Read `path` (missing: empty) without changing it: a bad last line is left out (`repaired`
/// says so), a bad line before the last is an error, never silently skipped, and a repeated
/// replica with another verdict is listed in `conflicts`.
pub fn read_lines(path: &Path) -> Result<Existing, ScanError> {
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
    let mut out = Existing {
        needs_rewrite: !text.is_empty() && !text.ends_with('\n'),
        ..Existing::default()
    };
    // Key → (1-based line, index in out.lines).
    let mut seen: HashMap<Key, (usize, usize)> = HashMap::new();
    for (i, line) in raw.iter().enumerate() {
        if line.trim().is_empty() {
            out.needs_rewrite = true;
            continue;
        }
        let parsed = StoredLine::parse(line).map(|v| {
            let k = line_key(&v);
            (v, k)
        });
        match parsed {
            Ok((v, k)) => match seen.get(&k) {
                None => {
                    seen.insert(k, (i + 1, out.lines.len()));
                    out.lines.push(v);
                }
                Some(&(first, at)) => {
                    if verdict(&out.lines[at]) != verdict(&v) {
                        out.conflicts.push(format!(
                            "{}: line {} repeats the replica of line {first} (e = {}, phi = {}, L/d = {}, #{}) with another verdict: line {first} is kept",
                            path.display(),
                            i + 1,
                            json_number(v.e),
                            json_number(v.phi),
                            json_number(v.l_over_d),
                            v.replica
                        ));
                    }
                }
            },
            Err(message) if i + 1 == raw.len() => {
                out.repaired = Some(format!(
                    "{}: line {} is truncated or corrupt ({message}): removed, its replica runs again",
                    path.display(),
                    i + 1
                ));
                out.needs_rewrite = true;
            }
            Err(message) => {
                return Err(ScanError::Corrupt {
                    path: path.display().to_string(),
                    line: i + 1,
                    message,
                })
            }
        }
    }
    Ok(out)
}

/// [`read_lines`], then the file rewritten without what was left out when it has to be (a torn
/// last line; only the folder's owner may do this: `scan`, under its lock).
pub fn read_existing(path: &Path) -> Result<Existing, ScanError> {
    let out = read_lines(path)?;
    if out.needs_rewrite {
        write_lines(path, &out.lines)?;
    }
    Ok(out)
}

/// Write `lines` to `path`, one per line, each as it was read (replacing the file whole:
/// [`crate::atomic::write`], so a reader never sees half a file).
pub fn write_lines(path: &Path, lines: &[StoredLine]) -> Result<(), ScanError> {
    let mut text = String::new();
    for v in lines {
        text.push_str(&v.text);
        text.push('\n');
    }
    crate::atomic::write(path, text.as_bytes()).map_err(|source| ScanError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn scene_of(item: &WorkItem, cfg: &RunConfig) -> Result<Scene, String> {
    Scene {
        e: item.e,
        phi: item.phi,
        l_over_d: Some(item.l_over_d),
        cpp: cfg.cpp,
        sample_every: cfg.sample_every,
        seed: item.seed,
        tc: cfg.tc,
        hold_shear: cfg.hold_shear,
        ..Scene::default()
    }
    .resolve()
    .map_err(|e| e.to_string())
}

fn failure(item: &WorkItem) -> impl Fn(String) -> ScanError + '_ {
    move |message| ScanError::Replica {
        e: item.e,
        phi: item.phi,
        l_over_d: item.l_over_d,
        replica: item.replica,
        message,
    }
}

/// The replicas.jsonl line (its text) of a finished run.
fn record_line(
    item: &WorkItem,
    cfg: &RunConfig,
    mut finished: Finished,
) -> Result<String, ScanError> {
    let mut result = finished
        .result(None)
        .map_err(|e| failure(item)(e.to_string()))?;
    result.l_over_d = item.l_over_d;
    let dense = result.observers.remove("growth_dense");
    let unstable = |v: &crate::protocol::output::Verdict| v.unstable == Some(true);
    let growth: LineGrowth = growth::record_growth(
        &finished.record,
        dense.as_ref(),
        unstable(&result.vortex),
        unstable(&result.cluster),
    );
    let line = ScanLine {
        result,
        replica: item.replica,
        l_over_d_actual: finished.record.box_length,
        cpp_target: cfg.cpp,
        plan: cfg.plan_of(item.e, item.phi),
        growth,
        scan_seed: cfg.scan_seed,
        protocol: cfg.protocol.clone(),
        spectra: cfg
            .keep_spectra
            .then(|| SpectraSeries::of(&finished.record))
            .flatten(),
    };
    serde_json::to_string(&line).map_err(|e| failure(item)(e.to_string()))
}

/// Run `items` (one (e, φ, L/d), different replicas): one after another, or as one batch on
/// dem-gpu; their lines' texts in order. On dem-gpu `wall_s` of each is the batch's wall time.
pub fn run_group(items: &[WorkItem], cfg: &RunConfig) -> Result<Vec<String>, ScanError> {
    let scenes = items
        .iter()
        .map(|w| scene_of(w, cfg).map_err(failure(w)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut lines = Vec::with_capacity(items.len());
    run_replicas(
        &cfg.engine,
        &scenes,
        None,
        &mut |_| {
            vec![
                Box::new(SpectraObserver::new()) as Box<dyn Observer>,
                Box::new(GrowthSampler::new()),
            ]
        },
        &mut |_| {},
        |r, finished| -> Result<(), GroupError> {
            lines.push(record_line(&items[r], cfg, finished)?);
            Ok(())
        },
    )
    .map_err(|e| match e {
        GroupError::Scan(e) => e,
        GroupError::Protocol(e) => failure(&items[0])(e.to_string()),
    })?;
    Ok(lines)
}

/// A group's failure: in the protocol (named after the group's first replica) or in its lines.
enum GroupError {
    Protocol(ProtocolError),
    Scan(ScanError),
}

impl From<ProtocolError> for GroupError {
    fn from(e: ProtocolError) -> Self {
        GroupError::Protocol(e)
    }
}

impl From<ScanError> for GroupError {
    fn from(e: ScanError) -> Self {
        GroupError::Scan(e)
    }
}

/// The items of `items` not yet in `existing`.
pub fn pending(items: &[WorkItem], existing: &[StoredLine]) -> Vec<WorkItem> {
    let done: HashSet<Key> = existing.iter().map(line_key).collect();
    items
        .iter()
        .filter(|w| !done.contains(&w.key()))
        .copied()
        .collect()
}

// The whole-line append (a failed write cut back) is the one of `crate::atomic`, which the run's
// streamed timeseries.csv shares; named here too, where the scan's appends use it.
pub use crate::atomic::{append_whole_line, AppendTarget};

/// Run `todo` with `cfg.jobs` threads, appending each finished replica's line to `path` and
/// flushing it at once. `on_done(item)` is called after each item's line is written (the caller
/// counts and weighs them: the CLI's progress and ETA).
pub fn run_items(
    todo: &[WorkItem],
    cfg: &RunConfig,
    path: &Path,
    on_done: &(dyn Fn(&WorkItem) + Sync),
) -> Result<(), ScanError> {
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.jobs.max(1))
        .build()
        .map_err(|e| io(std::io::Error::other(e.to_string())))?;
    let write = |items: &[WorkItem], lines: Vec<String>| -> Result<(), ScanError> {
        for (item, mut text) in items.iter().zip(lines) {
            text.push('\n');
            {
                let mut f = file.lock().unwrap_or_else(|p| p.into_inner());
                append_whole_line(&mut *f, text.as_bytes()).map_err(io)?;
            }
            on_done(item);
        }
        Ok(())
    };
    if cfg.engine.batches() {
        // One batch per (e, φ, L/d), at most `jobs` replicas each, one after another: the
        // device is shared, the batch is what fills it.
        for group in batches(todo, cfg.jobs.max(1)) {
            write(&group, run_group(&group, cfg)?)?;
        }
        return Ok(());
    }
    // Longest first (the cost of a replica is ∝ N ∝ φ (L/d)³ at a fixed cpp), each worker taking
    // the next one as it frees: the round ends when its last, smallest replicas end, so cores
    // do not idle behind one big replica started last (list scheduling, LPT).
    let order = longest_first(todo);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed: Mutex<Option<ScanError>> = Mutex::new(None);
    pool.scope(|scope| {
        for _ in 0..cfg.jobs.max(1) {
            scope.spawn(|_| loop {
                if failed.lock().map(|f| f.is_some()).unwrap_or(true) {
                    return;
                }
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&i) = order.get(k) else {
                    return;
                };
                let one = std::slice::from_ref(&todo[i]);
                let result = run_group(one, cfg).and_then(|lines| write(one, lines));
                if let Err(e) = result {
                    let mut f = failed.lock().unwrap_or_else(|p| p.into_inner());
                    f.get_or_insert(e);
                    return;
                }
            });
        }
    });
    match failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The indices of `todo` by decreasing cost φ (L/d)³ (ties: in order).
pub fn longest_first(todo: &[WorkItem]) -> Vec<usize> {
    let cost = |w: &WorkItem| w.phi * w.l_over_d.powi(3);
    let mut order: Vec<usize> = (0..todo.len()).collect();
    order.sort_by(|&a, &b| cost(&todo[b]).total_cmp(&cost(&todo[a])).then(a.cmp(&b)));
    order
}

/// `todo` cut into batches of at most `size` items of the same (e, φ, L/d), in order.
pub fn batches(todo: &[WorkItem], size: usize) -> Vec<Vec<WorkItem>> {
    let mut out: Vec<Vec<WorkItem>> = Vec::new();
    for w in todo {
        match out.last_mut() {
            Some(b)
                if b.len() < size
                    && (b[0].e, b[0].phi, b[0].l_over_d) == (w.e, w.phi, w.l_over_d) =>
            {
                b.push(*w)
            }
            _ => out.push(vec![*w]),
        }
    }
    out
}

#[cfg(test)]
mod tests {

    /// A file that takes at most `room` more bytes, then fails like a full disk.
    struct FullDisk {
        bytes: Vec<u8>,
        room: usize,
    }

    impl std::io::Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.room == 0 {
                return Err(std::io::Error::other("No space left on device"));
            }
            let n = buf.len().min(self.room);
            self.bytes.extend_from_slice(&buf[..n]);
            self.room -= n;
            Ok(n)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl super::AppendTarget for FullDisk {
        fn len_now(&self) -> std::io::Result<u64> {
            Ok(self.bytes.len() as u64)
        }
        fn cut_to(&mut self, len: u64) -> std::io::Result<()> {
            self.bytes.truncate(len as usize);
            Ok(())
        }
    }

    #[test]
    fn a_line_that_fails_part_way_is_cut_back_so_the_next_lands_whole() {
        // Room for one line and 5 bytes of the next: the second append fails after writing
        // its first 5 bytes, which must be removed; once room is made (the disk freed), the
        // third line follows the first, and every line of the file is whole.
        let mut disk = FullDisk {
            bytes: Vec::new(),
            room: 13,
        };
        super::append_whole_line(&mut disk, b"{\"a\":1}\n").unwrap();
        assert!(super::append_whole_line(&mut disk, b"{\"b\":22}\n").is_err());
        assert_eq!(disk.bytes, b"{\"a\":1}\n", "the fragment was cut back");
        disk.room = 100;
        super::append_whole_line(&mut disk, b"{\"c\":3}\n").unwrap();
        assert_eq!(disk.bytes, b"{\"a\":1}\n{\"c\":3}\n");
    }

    use super::*;

    #[test]
    fn longest_first_orders_by_particle_count_and_keeps_ties_in_order() {
        let item = |phi: f64, l: f64, replica: usize| WorkItem {
            e: 0.25,
            phi,
            l_over_d: l,
            replica,
            seed: 0,
        };
        // N ∝ φ L³: 0.05·20³ = 400 > 0.15·12³ = 259.2 > 0.1·12³ = 172.8.
        let todo = [
            item(0.1, 12.0, 0),
            item(0.05, 20.0, 0),
            item(0.15, 12.0, 0),
            item(0.05, 20.0, 1),
        ];
        assert_eq!(longest_first(&todo), vec![1, 3, 2, 0]);
    }
}
