//! `granhcs-gpu merge DIR... --out DIR`: combine the `replicas.jsonl` of scan shards (each
//! replica once, by its (e, φ, L/d, replica) key) and rebuild the report from them. Only shards of
//! one scan are merged (same engine, options and seed: [`crate::scan::folder`]), and the shards are
//! only read, never rewritten.

use super::outln;

use std::collections::HashSet;
use std::path::PathBuf;

use serde_json::{Map, Value};

use crate::cli::scan::check_out_dir;
use crate::error::InputError;
use crate::scan::folder;
use crate::scan::report::write_all;
use crate::scan::runner::{line_key, read_lines, write_lines, REPLICAS_FILE};

/// Options of `merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Scan folders (each with a replicas.jsonl), e.g. the shards of a job array.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for the merged replicas.jsonl, report.json, report.md and critical.svg
    /// (created if missing; its parent must exist).
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `merge`.
pub fn run(args: MergeArgs) -> anyhow::Result<()> {
    for d in &args.dirs {
        if !d.join(REPLICAS_FILE).is_file() {
            return Err(InputError::new(
                "DIR",
                format!("'{}' has no {REPLICAS_FILE}", d.display()),
            )
            .into());
        }
    }
    check_out_dir("--out", &args.out)?;
    // Read every shard without changing it (a torn last line is left out here, and repaired by
    // the shard's own scan when it resumes), and check that all are shards of one scan.
    let mut shards: Vec<(&PathBuf, Map<String, Value>, Vec<Value>)> = Vec::new();
    for d in &args.dirs {
        let ex = read_lines(&d.join(REPLICAS_FILE))?;
        if let Some(m) = &ex.repaired {
            eprintln!(
                "warning: {m} (not in the merge; {} is left as it is)",
                d.display()
            );
        }
        for c in &ex.conflicts {
            eprintln!("warning: {c}");
        }
        let plan = match folder::read_plan(d)? {
            Some(p) => p,
            None => folder::plan_of_lines(&ex.lines),
        };
        folder::check_lines(d, &plan, &ex.lines, "DIR")?;
        if let Some((first, first_plan, _)) = shards.first() {
            if let Some((field, a, b)) = folder::difference(first_plan, &plan) {
                return Err(InputError::new(
                    "DIR",
                    format!(
                        "'{}' and '{}' are not shards of one scan: {field} is {a} in one and {b} in the other",
                        first.display(),
                        d.display()
                    ),
                )
                .into());
            }
        }
        shards.push((d, plan, ex.lines));
    }
    let mut seen = HashSet::new();
    let mut lines = Vec::new();
    for (_, _, shard_lines) in &shards {
        for v in shard_lines {
            if let Ok(k) = line_key(v) {
                if seen.insert(k) {
                    lines.push(v.clone());
                }
            }
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| {
        InputError::new(
            "--out",
            format!("cannot create '{}': {e}", args.out.display()),
        )
    })?;
    let _lock = folder::claim(&args.out, "--out")?;
    if args
        .dirs
        .iter()
        .any(|d| d.canonicalize().ok() == args.out.canonicalize().ok())
    {
        return Err(InputError::new(
            "--out",
            "is one of the folders merged: merge into a new folder (merge never rewrites its inputs)",
        )
        .into());
    }
    // The merged folder is a scan folder like the shards: the plan of the shards that store one.
    if let Some((_, plan, _)) = shards
        .iter()
        .find(|(d, ..)| folder::read_plan(d).ok().flatten().is_some())
    {
        folder::check_and_store(&args.out, plan, &[])?;
    }
    write_lines(&args.out.join(REPLICAS_FILE), &lines)?;
    let table = write_all(&args.out, &lines)?;
    crate::cli::write_stdout(&table)?;
    outln!(
        "merged {} replicas from {} folders into {}",
        lines.len(),
        args.dirs.len(),
        args.out.display()
    );
    let mut files = vec![args.out.join(REPLICAS_FILE)];
    files.extend(super::wrote::report_files(&args.out));
    super::wrote::say_wrote(&files);
    Ok(())
}
