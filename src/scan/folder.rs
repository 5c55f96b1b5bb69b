//! A scan folder has one owner and one meaning: a lock file so that two processes never write one
//! `replicas.jsonl`, and the scan's plan (`scan.json`: the engine and every option that changes a
//! replica's result) stored on first use and compared on every resume and merge, so replicas run
//! with another seed, run length, sampling or model are refused instead of silently pooled.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::grid::replica_seed;
use crate::error::InputError;

/// The lock file inside a scan folder while a process owns it.
pub const LOCK_FILE: &str = "scan.lock";
/// The plan of a scan folder: the options that make its replicas what they are.
pub const PLAN_FILE: &str = "scan.json";

/// The plan's fields, the option that sets each, and where a replica line records it. A field a
/// line does not record (a line written before the field existed) is not compared.
const FIELDS: &[(&str, &str, &[&str])] = &[
    ("engine", "--backend", &["engine"]),
    ("cpp", "--cpp", &["cpp_target"]),
    ("sample_every", "--sample-every", &["scene", "sample_every"]),
    ("tc", "--tc", &["scene", "tc"]),
    ("softness", "--softness", &["softness"]),
    (
        "steps_per_contact",
        "--steps-per-contact",
        &["steps_per_contact"],
    ),
    ("precision", "--precision", &["precision"]),
    ("max_neighbours", "--max-neighbours", &["max_neighbours"]),
];

/// Ownership of a scan folder: the lock file, removed when this is dropped (a killed process
/// leaves it behind; the next claim sees that its process is gone and takes it over).
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// Whether the lock text `pid host` names a process that is certainly gone: same host, and
/// /proc (Linux) shows no such process. Elsewhere a lock is never taken over automatically.
fn is_stale(text: &str) -> bool {
    let mut words = text.split_whitespace();
    let (Some(pid), host) = (
        words.next().and_then(|p| p.parse::<u32>().ok()),
        words.next(),
    ) else {
        return false;
    };
    host.unwrap_or("") == host_name()
        && Path::new("/proc/self").exists()
        && !Path::new("/proc").join(pid.to_string()).exists()
}

/// Claim `dir` (a scan folder that exists) for this process, or refuse with one line naming
/// `option` when another live process holds it. The lock is made atomically (a complete file
/// hard-linked into place, so no reader sees it half-written); a lock left by a killed process
/// on this machine is taken over.
pub fn claim(dir: &Path, option: &str) -> Result<FolderLock, InputError> {
    let lock = dir.join(LOCK_FILE);
    let cannot = |e: std::io::Error| {
        InputError::new(
            option,
            format!("cannot create the lock '{}': {e}", lock.display()),
        )
    };
    let mine = dir.join(format!("{LOCK_FILE}.{}", std::process::id()));
    std::fs::write(&mine, format!("{} {}\n", std::process::id(), host_name())).map_err(cannot)?;
    let result = (|| {
        for _ in 0..3 {
            match std::fs::hard_link(&mine, &lock) {
                Ok(()) => return Ok(FolderLock { path: lock.clone() }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(cannot(e)),
            }
            let held = std::fs::read_to_string(&lock).unwrap_or_default();
            if !is_stale(&held) {
                return Err(InputError::new(
                    option,
                    format!(
                        "'{}' is in use by another scan or merge (process {} on host '{}', per {}): wait for it, choose another {option}, or delete the lock if that process is gone",
                        dir.display(),
                        held.split_whitespace().next().unwrap_or("?"),
                        held.split_whitespace().nth(1).unwrap_or(""),
                        lock.display()
                    ),
                ));
            }
            // Take the stale lock over: move it aside (only one process can), then check that
            // what was moved is still the dead process's lock and not a new owner's.
            let aside = dir.join(format!("{LOCK_FILE}.stale.{}", std::process::id()));
            if std::fs::rename(&lock, &aside).is_ok() {
                let moved = std::fs::read_to_string(&aside).unwrap_or_default();
                if moved == held {
                    let _ = std::fs::remove_file(&aside);
                } else {
                    let _ = std::fs::hard_link(&aside, &lock);
                    let _ = std::fs::remove_file(&aside);
                }
            }
        }
        Err(InputError::new(
            option,
            format!(
                "'{}' is contended by several processes: run one scan per {option}",
                dir.display()
            ),
        ))
    })();
    let _ = std::fs::remove_file(&mine);
    result
}

/// A plan value at `path` of a line (`None` when the line does not record it; `null` is a value:
/// `tc` off).
fn recorded<'a>(line: &'a Value, path: &[&str]) -> Option<&'a Value> {
    path.iter().try_fold(line, |v, k| v.get(*k))
}

fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Check that the replica `lines` of `dir` and its stored plan agree with `plan` (fields as
/// [`FIELDS`], plus `seed`, the scan seed, checked against each line's replica seed); refuse with
/// one line naming the option that differs. Then store `plan` when the folder had none.
pub fn check_and_store(
    dir: &Path,
    plan: &Map<String, Value>,
    lines: &[Value],
) -> Result<(), InputError> {
    let file = dir.join(PLAN_FILE);
    if let Some(stored) = read_plan(dir)? {
        for (field, option, _) in FIELDS.iter().copied().chain([("seed", "--seed", &[][..])]) {
            let (Some(old), Some(new)) = (stored.get(field), plan.get(field)) else {
                continue;
            };
            if !same(old, new) {
                return Err(InputError::new(
                    option,
                    format!(
                        "this folder's scan was started with {field} = {old} ({}), this call asks {new}: resume with the same {option} or choose another --out",
                        file.display()
                    ),
                ));
            }
        }
    }
    check_lines(dir, plan, lines, "--out")?;
    if !file.exists() {
        let text = serde_json::to_string_pretty(plan).unwrap_or_default() + "\n";
        std::fs::write(&file, text).map_err(|e| {
            InputError::new("--out", format!("cannot write '{}': {e}", file.display()))
        })?;
    }
    Ok(())
}

/// Check every replica line of `dir` against `plan`; `folder_option` names the folder in the
/// message of a refusal.
pub fn check_lines(
    dir: &Path,
    plan: &Map<String, Value>,
    lines: &[Value],
    folder_option: &str,
) -> Result<(), InputError> {
    for line in lines {
        for (field, option, at) in FIELDS {
            let (Some(old), Some(new)) = (recorded(line, at), plan.get(*field)) else {
                continue;
            };
            if !same(old, new) {
                return Err(InputError::new(
                    *option,
                    format!(
                        "{}'s replicas.jsonl holds replicas run with {field} = {old}, this call asks {new}: resume with the same {option} or choose another {folder_option}",
                        dir.display()
                    ),
                ));
            }
        }
        if let (Some(scan_seed), Some(seed)) = (
            plan.get("seed").and_then(Value::as_u64),
            line["seed"].as_u64(),
        ) {
            let f = |k: &str| line[k].as_f64().unwrap_or(f64::NAN);
            let r = line["replica"].as_u64().unwrap_or(0) as usize;
            let want = replica_seed(scan_seed, f("e"), f("phi"), f("l_over_d"), r);
            if seed != want {
                return Err(InputError::new(
                    "--seed",
                    format!(
                        "{}'s replicas.jsonl holds replicas of another scan seed than --seed {scan_seed} (e = {}, phi = {}, L/d = {}, #{r} has seed {seed}): resume with the same --seed or choose another {folder_option}",
                        dir.display(),
                        line["e"],
                        line["phi"],
                        line["l_over_d"]
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The stored plan of `dir` (`None`: none stored, a folder of an older version).
pub fn read_plan(dir: &Path) -> Result<Option<Map<String, Value>>, InputError> {
    let file = dir.join(PLAN_FILE);
    let text = match std::fs::read_to_string(&file) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(InputError::new(
                "--out",
                format!("cannot read '{}': {e}", file.display()),
            ))
        }
    };
    match serde_json::from_str::<Value>(&text) {
        Ok(Value::Object(m)) => Ok(Some(m)),
        _ => Err(InputError::new(
            "--out",
            format!(
                "'{}' is not a scan plan (a JSON object): restore it or choose another folder",
                file.display()
            ),
        )),
    }
}

/// The plan a folder's lines imply (fields as [`FIELDS`] from its first line; no seed): what
/// `merge` compares for folders that store no plan.
pub fn plan_of_lines(lines: &[Value]) -> Map<String, Value> {
    let mut m = Map::new();
    if let Some(first) = lines.first() {
        for (field, _, at) in FIELDS {
            if let Some(v) = recorded(first, at) {
                m.insert((*field).to_string(), v.clone());
            }
        }
    }
    m
}

/// The first field in which two plans differ (of those both state): `(field, a's, b's)`.
pub fn difference(
    a: &Map<String, Value>,
    b: &Map<String, Value>,
) -> Option<(String, Value, Value)> {
    FIELDS
        .iter()
        .map(|f| f.0)
        .chain(["seed"])
        .find_map(|field| {
            let (x, y) = (a.get(field)?, b.get(field)?);
            (!same(x, y)).then(|| (field.to_string(), x.clone(), y.clone()))
        })
}
