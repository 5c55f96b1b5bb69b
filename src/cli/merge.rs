//! `granhcs-gpu merge DIR... --out DIR`: combine the `replicas.jsonl` of scan shards and rebuild
//! the report from them ([`crate::scan::merge`] does it; this parses, calls it and prints).

use std::path::PathBuf;

use crate::cli::args::scan_error;
use crate::scan::merge::{merge, MergeOptions};

/// Options of `merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Scan folders (each with a replicas.jsonl), e.g. the shards of a job array.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for the merged replicas.jsonl, report.json, report.md and critical.svg
    /// (created if missing; its parent must exist). It must be new or empty.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out whole when it holds anything (refused otherwise).
    #[arg(long)]
    pub force: bool,
    /// A folder (or file) of kept `transport` boxes (transport.json) at the scan's (e, phi), the
    /// option repeated for more: the
    /// report's regression table then puts the modified theory with their measured cooling rate,
    /// η* and κ*C_p − μ* beside the measured growth rate at every size (boxes whose lowest shear
    /// mode grew are left out, as by `transport --thresholds`) [default: none]
    #[arg(long, value_name = "DIR")]
    pub transport: Vec<PathBuf>,
}

/// Run `merge`.
pub fn run(args: MergeArgs) -> anyhow::Result<()> {
    let options = MergeOptions {
        dirs: args.dirs,
        out: args.out,
        force: args.force,
        transport: args.transport,
    };
    let outcome = merge(&options, &|line| eprintln!("{line}")).map_err(scan_error)?;
    crate::cli::write_stdout(&outcome.markdown)?;
    eprintln!(
        "merged {} replicas from {} folders into {}",
        outcome.replicas,
        options.dirs.len(),
        options.out.display()
    );
    super::wrote::say_wrote(&outcome.files);
    Ok(())
}
