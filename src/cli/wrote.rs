//! How every command says which files it wrote: one line `wrote: A, B, …` on stderr, the last
//! line of the command (stdout carries the tables and JSON that scripts parse, so it stays clean).
//! A numbered series (dumps, replica folders) is shortened to its first and last file and a count.
//! `run` without `--out` says `nothing was written …` instead.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

/// The `wrote: …` line for `files` in the order given; `None` when there are none.
pub fn wrote_line(files: &[PathBuf]) -> Option<String> {
    if files.is_empty() {
        return None;
    }
    // Files whose paths differ only in their digits form a series (dump-00010.00.xyz, …,
    // replica-003/result.json): grouped in the order of their first appearance.
    let mut series: Vec<(String, Vec<&PathBuf>)> = Vec::new();
    for f in files {
        let pattern: String = f
            .display()
            .to_string()
            .chars()
            .map(|c| if c.is_ascii_digit() { '#' } else { c })
            .collect();
        match series.iter_mut().find(|s| s.0 == pattern) {
            Some(s) => {
                if !s.1.contains(&f) {
                    s.1.push(f)
                }
            }
            None => series.push((pattern, vec![f])),
        }
    }
    let parts: Vec<String> = series
        .iter()
        .flat_map(|(_, members)| -> Vec<String> {
            match members.as_slice() {
                [first, .., last] if members.len() > 2 => vec![format!(
                    "{} … {} ({} files)",
                    first.display(),
                    last.display(),
                    members.len()
                )],
                _ => members.iter().map(|p| p.display().to_string()).collect(),
            }
        })
        .collect();
    Some(format!("wrote: {}", parts.join(", ")))
}

/// Print the `wrote: …` line for `files` on stderr (nothing when there are none).
pub fn say_wrote(files: &[PathBuf]) {
    if let Some(line) = wrote_line(files) {
        eprintln!("{line}");
    }
}

/// The files a run wrote into `dir`: result.json, timeseries.csv and the dumps and pictures its
/// result lists (result.json's `dumps` and `pictures`, among the observers' keys).
pub fn run_files(dir: &Path, observers: &Map<String, Value>) -> Vec<PathBuf> {
    let mut files = vec![dir.join("result.json"), dir.join("timeseries.csv")];
    for key in ["dumps", "pictures"] {
        if let Some(list) = observers.get(key).and_then(Value::as_array) {
            files.extend(list.iter().filter_map(Value::as_str).map(PathBuf::from));
        }
    }
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_numbered_series_is_shortened_and_other_files_are_listed() {
        let files: Vec<PathBuf> = [
            "out/result.json",
            "out/timeseries.csv",
            "out/dump-00010.00.xyz",
            "out/dump-00020.00.xyz",
            "out/dump-00030.00.xyz",
            "out/spectra.svg",
        ]
        .iter()
        .map(PathBuf::from)
        .collect();
        assert_eq!(
            wrote_line(&files).unwrap(),
            "wrote: out/result.json, out/timeseries.csv, out/dump-00010.00.xyz … \
             out/dump-00030.00.xyz (3 files), out/spectra.svg"
        );
        // Two of a kind are both named; nothing written is no line.
        let two: Vec<PathBuf> = ["a/dump-1.xyz", "a/dump-2.xyz"]
            .iter()
            .map(PathBuf::from)
            .collect();
        assert_eq!(
            wrote_line(&two).unwrap(),
            "wrote: a/dump-1.xyz, a/dump-2.xyz"
        );
        assert_eq!(wrote_line(&[]), None);
    }
}
