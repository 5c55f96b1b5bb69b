//! Output folders: which folder a command may write, and who holds it. Every command that writes
//! a folder (`run --out`, `scan --out`, `merge --out`) goes through here: [`check_parent`] before
//! any work, [`claim`] before the first write. A claim creates the folder and takes its lock
//! (`scan.lock`: one writer per folder, so two processes never append to one `replicas.jsonl`),
//! and [`Claim::kind`] records which command writes it.

use std::path::{Path, PathBuf};

use crate::error::InputError;

/// The lock file inside a folder while a process owns it.
pub const LOCK_FILE: &str = "scan.lock";

/// The command that writes a folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `run --out` (one run: result.json, timeseries.csv, dumps, pictures).
    Run,
    /// `run --replicas B --out` (replica-NNN/ folders and replicas.jsonl).
    Replicas,
    /// `scan --out` (scan.json, replicas.jsonl, the report).
    Scan,
    /// `merge --out` (a scan folder made of others').
    Merge,
}

/// Check that `out` can be created: its parent folder must exist, and `out` must be a folder if
/// it exists.
pub fn check_parent(option: &str, out: &Path) -> Result<(), InputError> {
    if let Some(parent) = out.parent() {
        if !parent.as_os_str().is_empty() && !parent.is_dir() {
            return Err(InputError::new(
                option,
                format!(
                    "the parent folder '{}' of '{}' does not exist",
                    parent.display(),
                    out.display()
                ),
            ));
        }
    }
    if out.exists() && !out.is_dir() {
        return Err(InputError::new(
            option,
            format!("'{}' exists and is not a folder", out.display()),
        ));
    }
    Ok(())
}

/// A folder claimed by this process for one command: created, and locked until this is dropped.
#[derive(Debug)]
pub struct Claim {
    /// The folder.
    pub dir: PathBuf,
    /// The command writing it.
    pub kind: Kind,
    _lock: FolderLock,
}

/// Create `dir` (its parent must exist) and lock it for `kind`, or refuse with one line naming
/// `option` (the folder cannot be created, or another live process holds it).
pub fn claim(dir: &Path, kind: Kind, option: &str) -> Result<Claim, InputError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| InputError::new(option, format!("cannot create '{}': {e}", dir.display())))?;
    Ok(Claim {
        dir: dir.to_path_buf(),
        kind,
        _lock: lock(dir, option)?,
    })
}

/// Ownership of a scan folder: the lock file, removed when this is dropped (a killed process
/// leaves it behind; the next claim sees that its process is gone and takes it over).
#[derive(Debug)]
struct FolderLock {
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

/// Lock `dir` (a folder that exists) for this process, or refuse with one line naming
/// `option` when another live process holds it. The lock is made atomically (a complete file
/// hard-linked into place, so no reader sees it half-written); a lock left by a killed process
/// on this machine is taken over.
fn lock(dir: &Path, option: &str) -> Result<FolderLock, InputError> {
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
