//! `granhcs-gpu detect DIR...`: the detector study (issue 26 item 4). The spectra that scans
//! stored with `--keep-spectra` judged again by the paper's detector and by variants of it
//! ([`crate::scan::detector_study`] does it; this parses, calls it and prints).

use std::path::PathBuf;

use crate::cli::args::scan_error;
use crate::scan::detector_study::{detect, parse_variants, DetectOptions};

/// Options of `detect`.
#[derive(Debug, clap::Args)]
pub struct DetectArgs {
    /// Scan folders whose replicas.jsonl lines carry spectra (`scan --keep-spectra`); shards of
    /// one scan or scans of several points. They are only read.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The detector rules: `all`, or some of paper, consecutive-1, consecutive-5,
    /// onset-after-100, excited-above-10, unstable-above-10, higher-shells (docs/instruments.md
    /// "The detector study"); the paper's is always included, as the control.
    #[arg(long, default_value = "all", value_name = "LIST")]
    pub rules: String,
    /// Output folder for detect.json and detect.md (created if missing; its parent must exist; it
    /// must be new or empty). Without it the Markdown goes to stdout only.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace --out whole when it holds anything (refused otherwise).
    #[arg(long)]
    pub force: bool,
}

/// Run `detect`.
pub fn run(args: DetectArgs) -> anyhow::Result<()> {
    let options = DetectOptions {
        rules: parse_variants(&args.rules)?,
        dirs: args.dirs,
        out: args.out,
        force: args.force,
    };
    let outcome = detect(&options, &|line| eprintln!("{line}")).map_err(scan_error)?;
    crate::cli::write_stdout(&outcome.markdown)?;
    super::wrote::say_wrote(&outcome.files);
    Ok(())
}
