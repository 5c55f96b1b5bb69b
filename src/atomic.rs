//! Whole files written atomically, append-only files appended a whole record at a time, and the
//! test-only write-failure hook both honour (issue 24 item 12).
//!
//! Every output file of the program but the append-only ones (a scan's `replicas.jsonl`, the
//! rows `run` streams into `timeseries.csv` while it runs) is written by [`write`] or
//! [`write_with`]: into a temporary file in the same folder, named `.NAME.tmp.PID` ([`temp_path`],
//! recognised by [`is_temp`]), synced to disk, then renamed over `NAME`. A reader, a resume or a
//! later merge therefore sees the old file or the new one, never a 0-byte or half-written one;
//! a write that fails removes its temporary file, and one cut short by a killed process leaves
//! only a `.NAME.tmp.PID`, which [`crate::folder::claim`] removes the next time the folder is
//! claimed. Appends go through [`append_whole_line`]: a record reaches the file whole or the
//! file is cut back to where it ended.
//!
//! **The write-failure hook (for tests only).** `GRANHCS_FAIL_WRITE=K` makes the K-th write of
//! the process (1-based, counting each whole-file write and each append, in the order the
//! process makes them) and every later one fail with ENOSPC, as a disk that has filled up stays
//! full. The failing write first writes `GRANHCS_FAIL_WRITE_BYTES` bytes of its data (default:
//! half), so that a partial temporary file or a torn record exists and its cleanup is exercised.
//! The integration tests (tests/all/atomic_writes.rs) run the binary with it; it is how the
//! fault-injection suite injects a full disk without a tmpfs. It is compiled in every build
//! (a cargo feature would keep `cargo test` from testing the binary users run) and costs one
//! environment read per process and one atomic increment per file written, against the file's
//! own system calls; unset, it changes nothing. It is not a user option.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

/// The environment variable of the write-failure hook (test-only, see the module text).
pub const FAIL_WRITE_ENV: &str = "GRANHCS_FAIL_WRITE";
/// How many bytes the failing write writes first (test-only).
pub const FAIL_WRITE_BYTES_ENV: &str = "GRANHCS_FAIL_WRITE_BYTES";

/// The hook as read from the environment once: (K, bytes written before failing).
fn hook() -> Option<(u64, Option<usize>)> {
    static HOOK: OnceLock<Option<(u64, Option<usize>)>> = OnceLock::new();
    *HOOK.get_or_init(|| {
        let k = std::env::var(FAIL_WRITE_ENV)
            .ok()?
            .trim()
            .parse::<u64>()
            .ok()?;
        let bytes = std::env::var(FAIL_WRITE_BYTES_ENV)
            .ok()
            .and_then(|b| b.trim().parse::<usize>().ok());
        Some((k.max(1), bytes))
    })
}

/// Count one write of `len` bytes; `Some(b)`: this write must fail after its first `b` bytes.
fn injected_failure(len: usize) -> Option<usize> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let (k, bytes) = hook()?;
    let n = WRITES.fetch_add(1, Ordering::Relaxed) + 1;
    (n >= k).then(|| bytes.unwrap_or(len / 2).min(len))
}

/// The error a full disk gives.
fn disk_full() -> std::io::Error {
    #[cfg(unix)]
    {
        // ENOSPC is 28 on Linux and the BSDs (macOS included).
        std::io::Error::from_raw_os_error(28)
    }
    #[cfg(not(unix))]
    {
        std::io::Error::new(std::io::ErrorKind::StorageFull, "no space left on device")
    }
}

/// The temporary name [`write`] writes `path` under first: `.NAME.tmp.PID` in the same folder
/// (the same file system, so the rename is atomic; hidden, and named for the file it replaces).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp.{}", std::process::id()))
}

/// The file a temporary file of an interrupted write was for: `NAME` of `.NAME.tmp.PID`
/// ([`temp_path`]) or of `NAME.tmp.PID` (the versions before it, whose replicas.jsonl rewrite
/// left `replicas.jsonl.tmp.PID` behind on a full disk); `None` for any other name.
pub fn temp_of(name: &str) -> Option<&str> {
    let (stem, pid) = name.rsplit_once(".tmp.")?;
    let stem = stem.strip_prefix('.').unwrap_or(stem);
    (!stem.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())).then_some(stem)
}

/// Whether a file name is the temporary file of an interrupted write ([`temp_of`]).
pub fn is_temp(name: &str) -> bool {
    temp_of(name).is_some()
}

/// Write `bytes` to `path` whole or not at all ([`write_with`]).
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Write `path` whole or not at all: `fill` writes the content into `.NAME.tmp.PID`, which is
/// synced and renamed over `path` (then the folder is synced, so the rename survives a crash).
/// On any failure the temporary file is removed and `path` is left as it was.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut out = std::io::BufWriter::new(Hooked {
            file,
            fail_after: None,
            counted: false,
        });
        fill(&mut out)?;
        out.flush()?;
        let hooked = out.into_inner().map_err(|e| e.into_error())?;
        hooked.finish()?;
        std::fs::rename(&tmp, path)?;
        sync_folder(path);
        Ok(())
    })();
    if result.is_err() {
        // Best effort: the write's error is the one that matters.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Sync the folder holding `path`, so that a rename into it is on disk (best effort: not every
/// platform or file system can open a folder for it).
fn sync_folder(path: &Path) {
    #[cfg(unix)]
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// The temporary file of [`write_with`]: the hook is asked once per file, at its first write
/// (the whole file is one write in its count), and a failing file stops after its bytes.
struct Hooked {
    file: std::fs::File,
    /// Bytes still allowed before the injected failure (`None`: no failure).
    fail_after: Option<usize>,
    counted: bool,
}

impl Hooked {
    /// Count a file that was never written to (an empty file is a write too), then sync it.
    fn finish(mut self) -> std::io::Result<()> {
        if !self.counted {
            self.counted = true;
            if injected_failure(0).is_some() {
                return Err(disk_full());
            }
        }
        self.file.sync_all()
    }
}

impl Write for Hooked {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if !self.counted {
            self.counted = true;
            self.fail_after = injected_failure(buf.len());
        }
        match self.fail_after {
            None => self.file.write(buf),
            Some(0) => Err(disk_full()),
            Some(left) => {
                let n = self.file.write(&buf[..left.min(buf.len())])?;
                self.fail_after = Some(left - n);
                Ok(n)
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// A file that a failed append can be cut back on (the real file; a failing one in tests).
pub trait AppendTarget: Write {
    /// The length now.
    fn len_now(&self) -> std::io::Result<u64>;
    /// Cut back to `len` bytes.
    fn cut_to(&mut self, len: u64) -> std::io::Result<()>;
}

impl AppendTarget for std::fs::File {
    fn len_now(&self) -> std::io::Result<u64> {
        Ok(self.metadata()?.len())
    }
    fn cut_to(&mut self, len: u64) -> std::io::Result<()> {
        self.set_len(len)
    }
}

/// Append `line` (ending in `\n`) whole or not at all: a write that fails part-way (a full
/// disk) is cut back to where the file ended, so the next line, which another thread may
/// append at once, never lands on a fragment in the middle of the file (issue 24 item 5: resume
/// then refused the file). Called under the file's lock. Each append is one write of the
/// write-failure hook.
pub fn append_whole_line(target: &mut impl AppendTarget, line: &[u8]) -> std::io::Result<()> {
    let before = target.len_now()?;
    let written = match injected_failure(line.len()) {
        None => target.write_all(line).and_then(|()| target.flush()),
        Some(b) => target
            .write_all(&line[..b])
            .and_then(|()| target.flush())
            .and_then(|()| Err(disk_full())),
    };
    if let Err(e) = written {
        // Best effort: if even the cut fails, the error that matters is the write's, and
        // resume repairs a truncated last line.
        let _ = target.cut_to(before);
        return Err(e);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised_and_nothing_else() {
        let t = temp_path(Path::new("/x/report.json"));
        assert_eq!(
            t.file_name().unwrap().to_string_lossy(),
            format!(".report.json.tmp.{}", std::process::id())
        );
        assert!(is_temp(&t.file_name().unwrap().to_string_lossy()));
        assert!(
            is_temp("replicas.jsonl.tmp.4242"),
            "the older versions' name"
        );
        assert_eq!(temp_of(".report.json.tmp.12"), Some("report.json"));
        assert_eq!(temp_of("replicas.jsonl.tmp.4242"), Some("replicas.jsonl"));
        for name in [
            "report.json",
            "scan.lock.77",
            "scan.lock.stale.77",
            "a.tmp.",
            ".tmp.12",
            "x.tmp.12a",
            "dump-00010.00.xyz",
        ] {
            assert!(!is_temp(name), "{name}");
        }
    }

    #[test]
    fn a_whole_file_replaces_the_old_one_and_leaves_no_temporary() {
        let d = std::env::temp_dir().join(format!("granhcs-atomic-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("a.json");
        write(&p, b"old\n").unwrap();
        write_with(&p, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        // A fill that fails leaves the old file and no temporary name.
        let e = write_with(&p, |w| {
            w.write_all(b"half")?;
            Err(disk_full())
        })
        .unwrap_err();
        assert_eq!(e.raw_os_error(), disk_full().raw_os_error());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        let names: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["a.json".to_string()]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
