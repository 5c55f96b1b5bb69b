//! Output folders: which folder a command may write, and who holds it. Every command that writes
//! a folder (`run --out`, `scan --out`, `merge --out`, `detect --out`, `transport --out`) goes through here: [`check_parent`] before
//! any work, [`claim`] before the first write. A claim creates the folder, takes its lock
//! (`scan.lock`: one writer per folder, so two processes never append to one `replicas.jsonl`),
//! reads what the folder holds ([`Contents`]: whose results, by the files each command writes)
//! and refuses, with one line naming what would be lost, to write over another command's or an
//! earlier run's results, unless forced: then the folder is emptied first, so that it is
//! replaced whole, never left a mix of two commands' files.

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
    /// `detect --out` (detect.json, detect.md: scan folders' spectra judged again).
    Detect,
    /// `transport --out` (transport.json, correlations.csv).
    Transport,
}

impl Kind {
    /// The command, as the messages name it.
    pub fn command(self) -> &'static str {
        match self {
            Kind::Run => "run",
            Kind::Replicas => "run --replicas",
            Kind::Scan => "scan",
            Kind::Merge => "merge",
            Kind::Detect => "detect",
            Kind::Transport => "transport",
        }
    }
}

/// What a folder holds, read from the files each command writes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contents {
    /// Whose results the folder holds (`None`: none of ours; a merged folder is a scan folder).
    pub kind: Option<Kind>,
    /// Those results in words, e.g. `["8 replicas in replicas.jsonl", "report.json"]`.
    pub results: Vec<String>,
    /// Entries of the folder other than a lock.
    pub entries: usize,
}

/// Whether `name` is a lock file (or a step of taking one).
fn is_lock(name: &str) -> bool {
    name == LOCK_FILE || name.starts_with(&format!("{LOCK_FILE}."))
}

/// The lines of a file (0 when it cannot be read).
fn line_count(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().filter(|l| !l.trim().is_empty()).count())
}

impl Contents {
    /// Read what `dir` holds (a missing folder holds nothing).
    pub fn of(dir: &Path) -> Contents {
        let names: Vec<String> = std::fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| !is_lock(n))
                    .collect()
            })
            .unwrap_or_default();
        let has = |n: &str| names.iter().any(|m| m == n);
        let count = |pred: &dyn Fn(&str) -> bool| names.iter().filter(|n| pred(n)).count();
        let replica_dirs = count(&|n| n.starts_with("replica-") && !n.contains('.'));
        let dumps = count(&|n| n.starts_with("dump-"));
        let lines = |what: &str| {
            let k = line_count(&dir.join("replicas.jsonl"));
            format!("{k} {what} in replicas.jsonl")
        };
        let mut results = Vec::new();
        let kind = if has("scan.json") || (has("replicas.jsonl") && replica_dirs == 0) {
            results.push(lines("replicas"));
            for f in ["scan.json", "report.json"] {
                if has(f) {
                    results.push(f.to_string());
                }
            }
            Some(Kind::Scan)
        } else if replica_dirs > 0 {
            if has("replicas.jsonl") {
                results.push(lines("replica lines"));
            }
            results.push(format!("{replica_dirs} replica-NNN folders"));
            Some(Kind::Replicas)
        } else if has("transport.json") || has("correlations.csv") {
            for f in ["transport.json", "correlations.csv"] {
                if has(f) {
                    results.push(f.to_string());
                }
            }
            Some(Kind::Transport)
        } else if has("detect.json") || has("detect.md") {
            for f in ["detect.json", "detect.md"] {
                if has(f) {
                    results.push(f.to_string());
                }
            }
            Some(Kind::Detect)
        } else if has("result.json") || has("timeseries.csv") || dumps > 0 {
            for f in ["result.json", "timeseries.csv"] {
                if has(f) {
                    results.push(f.to_string());
                }
            }
            match dumps {
                0 => {}
                1 => results.push("1 dump".to_string()),
                _ => results.push(format!("{dumps} dumps")),
            }
            Some(Kind::Run)
        } else {
            None
        };
        Contents {
            kind,
            results,
            entries: names.len(),
        }
    }

    /// Why `kind` may not write into a folder with these contents (`None`: it may): a scan
    /// resumes its own folder; a merge needs a new or empty folder; a run never writes over
    /// results, an earlier run's included.
    pub fn refusal(&self, kind: Kind) -> Option<String> {
        let allowed = match kind {
            Kind::Scan => self.kind.is_none() || self.kind == Some(Kind::Scan),
            Kind::Merge | Kind::Detect => self.entries == 0,
            Kind::Run | Kind::Replicas | Kind::Transport => self.kind.is_none(),
        };
        if allowed {
            return None;
        }
        let holds = match self.kind {
            Some(Kind::Run) => "the results of an earlier run".to_string(),
            Some(Kind::Replicas) => "the results of a run --replicas".to_string(),
            Some(Kind::Scan | Kind::Merge) => "the results of a scan".to_string(),
            Some(Kind::Detect) => "the results of a detect".to_string(),
            Some(Kind::Transport) => "the results of a transport".to_string(),
            None if self.entries == 1 => "an entry".to_string(),
            None => format!("{} entries", self.entries),
        };
        let what = if self.results.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.results.join(", "))
        };
        Some(format!(
            "holds {holds}{what}, which {} would replace",
            kind.command()
        ))
    }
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
    check_not_a_file(option, out)
}

/// Check that `out`, if it exists, is a folder (`run` creates missing parents, so it checks this
/// part of [`check_parent`] only).
pub fn check_not_a_file(option: &str, out: &Path) -> Result<(), InputError> {
    if out.exists() && !out.is_dir() {
        return Err(InputError::new(
            option,
            format!("'{}' exists and is not a folder", out.display()),
        ));
    }
    Ok(())
}

/// May a write replace what the folder holds?
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// No: refuse, and say that `--force` would (the command has it).
    Refuse,
    /// No, and the command has no `--force`.
    RefuseNoForce,
    /// Yes: empty the folder first (`--force`).
    Force,
}

/// A folder claimed by this process for one command: created, and locked until this is dropped.
#[derive(Debug)]
pub struct Claim {
    /// The folder.
    pub dir: PathBuf,
    /// The command writing it.
    pub kind: Kind,
    /// What the folder held when it was claimed (before a forced replacement emptied it).
    pub found: Contents,
    /// The leftovers of interrupted writes removed by the claim ([`remove_leftovers`]), as paths
    /// inside the folder.
    pub removed: Vec<String>,
    _lock: FolderLock,
}

impl Claim {
    /// The note line a command prints when the claim removed leftovers (`None`: it removed none).
    pub fn note(&self) -> Option<String> {
        (!self.removed.is_empty()).then(|| {
            format!(
                "note: removed the leftovers of an interrupted write in '{}': {}",
                self.dir.display(),
                self.removed.join(", ")
            )
        })
    }
}

/// The files our commands write whole into a folder they claim, none of them ever empty
/// (result.json, timeseries.csv with its header, scan.json, report.json and report.md, dumps,
/// the figures of a scan report, of `run --pictures` and of the bench trade, the trade's
/// tables). Found with 0 bytes, such a file is what a write cut short by a full disk left before
/// writes went through [`crate::atomic`]. The names are listed here, not guessed from an
/// extension, so that a user's own files in a `run --out` folder are never touched.
/// (replicas.jsonl may be empty: a shard with nothing to do.)
fn never_empty(name: &str) -> bool {
    const WHOLE: [&str; 7] = [
        "result.json",
        "timeseries.csv",
        "scan.json",
        "report.json",
        "report.md",
        "trade.csv",
        "trade.md",
    ];
    const FIGURES: [&str; 9] = [
        "critical",
        "critical-vortex",
        "critical-cluster",
        "growth-vortex",
        "growth-cluster",
        "velocity_field",
        "particles_slab",
        "spectra",
        "pareto",
    ];
    let figure = |ext: &str| {
        name.strip_suffix(ext)
            .is_some_and(|stem| FIGURES.contains(&stem))
    };
    WHOLE.contains(&name)
        || figure(".svg")
        || figure(".png")
        || (name.starts_with("dump-") && name.ends_with(".xyz"))
}

/// Remove from `dir` (and its `replica-NNN` folders) what interrupted writes left: temporary
/// files of [`crate::atomic`] for our files (`.NAME.tmp.PID`, and the older
/// `replicas.jsonl.tmp.PID`) and our files with 0 bytes ([`never_empty`]). Called under the folder's lock, so no writer of
/// ours is at work there. Returns the paths removed, relative to `dir`, in name order.
pub fn remove_leftovers(dir: &Path) -> Vec<String> {
    let mut removed = Vec::new();
    let mut folders = vec![(dir.to_path_buf(), String::new())];
    while let Some((folder, prefix)) = folders.pop() {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        let mut entries: Vec<_> = entries.filter_map(|e| e.ok()).collect();
        entries.sort_by_key(|e| e.file_name());
        for entry in entries {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Ok(meta) = entry.metadata() else {
                continue;
            };
            if meta.is_dir() {
                if prefix.is_empty() && name.starts_with("replica-") {
                    folders.push((entry.path(), format!("{name}/")));
                }
                continue;
            }
            let temp = crate::atomic::temp_of(&name)
                .is_some_and(|of| of == "replicas.jsonl" || never_empty(of));
            let empty = meta.len() == 0 && never_empty(&name);
            if (temp || empty) && meta.is_file() && std::fs::remove_file(entry.path()).is_ok() {
                let empty = if temp { "" } else { " (empty)" };
                removed.push(format!("{prefix}{name}{empty}"));
            }
        }
    }
    removed.sort();
    removed
}

/// Create `dir` (its parent must exist) and lock it for `kind`; remove the leftovers of
/// interrupted writes ([`remove_leftovers`]: they are nobody's results, and [`Claim::note`]
/// names them); then refuse, with one line naming `option` and what would be lost, a folder that
/// holds results `kind` may not write over ([`Contents::refusal`]), or with [`Replace::Force`]
/// empty it (every entry but the lock). Also refused: a folder that cannot be created, or that
/// another live process holds.
pub fn claim(dir: &Path, kind: Kind, option: &str, replace: Replace) -> Result<Claim, InputError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| InputError::new(option, format!("cannot create '{}': {e}", dir.display())))?;
    let lock = lock(dir, option)?;
    let removed = remove_leftovers(dir);
    let found = Contents::of(dir);
    if let Some(why) = found.refusal(kind) {
        let hint = match replace {
            Replace::Force => {
                empty(dir).map_err(|e| {
                    InputError::new(
                        option,
                        format!("cannot empty '{}' (--force): {e}", dir.display()),
                    )
                })?;
                None
            }
            Replace::Refuse => Some(format!(
                "choose another {option}, or give --force to replace the folder whole"
            )),
            Replace::RefuseNoForce => Some(format!("choose another {option}")),
        };
        if let Some(hint) = hint {
            return Err(InputError::new(
                option,
                format!("'{}' {why}: {hint}", dir.display()),
            ));
        }
    }
    Ok(Claim {
        dir: dir.to_path_buf(),
        kind,
        found,
        removed,
        _lock: lock,
    })
}

/// Remove every entry of `dir` but the lock.
fn empty(dir: &Path) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if is_lock(&entry.file_name().to_string_lossy()) {
            continue;
        }
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            std::fs::remove_dir_all(&path)?;
        } else {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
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
    if let Err(e) = std::fs::write(&mine, format!("{} {}\n", std::process::id(), host_name())) {
        // A full disk: leave no half-written lock step behind.
        let _ = std::fs::remove_file(&mine);
        return Err(cannot(e));
    }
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
                        "'{}' is in use by another scan, merge or run (process {} on host '{}', per {}): wait for it, choose another {option}, or delete the lock if that process is gone",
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
                "'{}' is contended by several processes: run one command per {option}",
                dir.display()
            ),
        ))
    })();
    let _ = std::fs::remove_file(&mine);
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("granhcs-folder-unit-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_folder_is_read_by_the_files_each_command_writes() {
        let d = tmp("kinds");
        // Empty, or only a lock (a killed process's): nothing of ours, and empty for a merge.
        std::fs::write(d.join(LOCK_FILE), "1 host\n").unwrap();
        assert_eq!(Contents::of(&d), Contents::default());
        assert_eq!(Contents::of(&d).refusal(Kind::Merge), None);
        std::fs::write(d.join("result.json"), "{}").unwrap();
        std::fs::write(d.join("dump-00010.00.xyz"), "").unwrap();
        let run = Contents::of(&d);
        assert_eq!(run.kind, Some(Kind::Run));
        assert_eq!(run.results, vec!["result.json", "1 dump"]);
        // A run never writes over a run; a scan never into one.
        assert!(run.refusal(Kind::Run).unwrap().contains("an earlier run"));
        assert!(run.refusal(Kind::Scan).is_some());
        let s = tmp("scan");
        std::fs::write(s.join("replicas.jsonl"), "{}\n{}\n").unwrap();
        let scan = Contents::of(&s);
        assert_eq!(scan.kind, Some(Kind::Scan));
        assert_eq!(scan.refusal(Kind::Scan), None, "a scan resumes its folder");
        assert!(scan
            .refusal(Kind::Replicas)
            .unwrap()
            .contains("2 replicas in replicas.jsonl"));
        std::fs::create_dir(s.join("replica-000")).unwrap();
        assert_eq!(Contents::of(&s).kind, Some(Kind::Replicas));
        for dir in [d, s] {
            let _ = std::fs::remove_dir_all(dir);
        }
    }

    #[test]
    fn a_claim_removes_what_interrupted_writes_left_and_nothing_else() {
        let d = tmp("leftovers");
        // An older version's 0-byte result.json (a run cut short by a full disk) and temporary
        // files: without the cleanup the folder reads as an earlier run's and a run is refused.
        std::fs::write(d.join("result.json"), "").unwrap();
        std::fs::write(d.join(".timeseries.csv.tmp.123"), "cpp,ti").unwrap();
        std::fs::write(d.join("replicas.jsonl.tmp.77"), "").unwrap();
        std::fs::create_dir(d.join("replica-000")).unwrap();
        std::fs::write(d.join("replica-000/.result.json.tmp.5"), "{").unwrap();
        // Kept: an empty replicas.jsonl (a shard with nothing to do) and a file of the user's.
        std::fs::write(d.join("replicas.jsonl"), "").unwrap();
        std::fs::write(d.join("notes.txt"), "").unwrap();
        std::fs::write(d.join("holiday.png"), "").unwrap();
        std::fs::write(d.join(".notes.txt.tmp.12"), "x").unwrap();
        assert_eq!(
            remove_leftovers(&d),
            vec![
                ".timeseries.csv.tmp.123",
                "replica-000/.result.json.tmp.5",
                "replicas.jsonl.tmp.77",
                "result.json (empty)",
            ]
        );
        for kept in [
            "replicas.jsonl",
            "notes.txt",
            "holiday.png",
            ".notes.txt.tmp.12",
        ] {
            assert!(
                d.join(kept).exists(),
                "{kept} is the user's, not a leftover"
            );
        }
        assert!(d.join("replica-000").is_dir());
        // A run's folder that holds only leftovers is claimed as empty, with a note.
        let r = tmp("leftover-run");
        std::fs::write(r.join("result.json"), "").unwrap();
        std::fs::write(r.join(".dump-00010.00.xyz.tmp.9"), "12\n").unwrap();
        let c = claim(&r, Kind::Run, "--out", Replace::Refuse).unwrap();
        assert_eq!(
            c.note().unwrap(),
            format!(
                "note: removed the leftovers of an interrupted write in '{}': .dump-00010.00.xyz.tmp.9, result.json (empty)",
                r.display()
            )
        );
        assert_eq!(c.found, Contents::default());
        drop(c);
        let again = claim(&r, Kind::Run, "--out", Replace::Refuse).unwrap();
        assert_eq!(again.note(), None, "nothing left to remove");
        drop(again);
        let _ = std::fs::remove_dir_all(r);
        let _ = std::fs::remove_dir_all(d);
    }
}
