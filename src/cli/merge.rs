//! `granhcs-gpu merge DIR... --out DIR`: combine the `replicas.jsonl` of scan shards (each
//! replica once, by its (e, φ, L/d, replica) key) and rebuild the report from them.

use super::outln;

use std::collections::HashSet;
use std::path::PathBuf;

use crate::cli::scan::check_out_dir;
use crate::error::InputError;
use crate::scan::report::write_all;
use crate::scan::runner::{line_key, read_existing, write_lines, REPLICAS_FILE};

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
    let mut seen = HashSet::new();
    let mut lines = Vec::new();
    for d in &args.dirs {
        let ex = read_existing(&d.join(REPLICAS_FILE))?;
        if let Some(m) = &ex.repaired {
            eprintln!("warning: {m}");
        }
        for v in ex.lines {
            if let Ok(k) = line_key(&v) {
                if seen.insert(k) {
                    lines.push(v);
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
    write_lines(&args.out.join(REPLICAS_FILE), &lines)?;
    let table = write_all(&args.out, &lines)?;
    print!("{table}");
    outln!(
        "merged {} replicas from {} folders into {}",
        lines.len(),
        args.dirs.len(),
        args.out.display()
    );
    Ok(())
}
