//! Merging scan folders: the `replicas.jsonl` of scan shards combined (each replica once, by its
//! (e, φ, L/d, replica) key, the first folder's line kept) into a new folder, and the report
//! rebuilt from them. Only shards of one scan are merged (same engine, options and seed:
//! [`super::plan`]), and the shards are only read, never rewritten.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::folder;
use super::line::StoredLine;
use super::plan::{layout_change, Known, Layout, ScanPlan, PLAN_FILE};
use super::report::{self, Report};
use super::runner::{line_key, read_folder, write_lines, REPLICAS_FILE};
use crate::engine::transport_inputs::{self, PointBoxes};

/// The option that names the kept transport boxes.
const TRANSPORT: &str = "--transport";
use super::ScanError;
use crate::error::InputError;

/// What a merge is asked to do.
#[derive(Debug, Clone)]
pub struct MergeOptions {
    /// The scan folders to merge, in order (a replica in several is taken from the first).
    pub dirs: Vec<PathBuf>,
    /// The folder to merge into: new or empty (a merge never mixes its replicas with others').
    pub out: PathBuf,
    /// Empty `out` first when it holds anything (instead of refusing).
    pub force: bool,
    /// Folders (or files) of kept transport.json boxes: the theory with their measured
    /// transport beside the regression rates ([`crate::engine::transport_inputs`]; empty: none).
    pub transport: Vec<PathBuf>,
}

/// What a finished merge hands back.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    /// Replicas in the merged replicas.jsonl.
    pub replicas: usize,
    /// report.json as written.
    pub report: Report,
    /// report.md as written.
    pub markdown: String,
    /// The files written, replicas.jsonl first.
    pub files: Vec<PathBuf>,
}

/// One folder read for the merge.
struct Shard<'a> {
    dir: &'a Path,
    plan: ScanPlan,
    stored_plan: bool,
    lines: Vec<StoredLine>,
}

/// Merge `options.dirs` into `options.out`; `notice` gets the warnings (torn last lines left
/// out, repeated replicas with another verdict).
pub fn merge(options: &MergeOptions, notice: &dyn Fn(&str)) -> Result<MergeOutcome, ScanError> {
    let out = &options.out;
    crate::folder::check_parent("--out", out)?;
    // Only the boxes whose lowest shear mode decayed are inputs (points with none are dropped).
    let mut transport = transport_inputs::read(&options.transport, TRANSPORT)?;
    transport.retain(|p| !p.boxes.is_empty());
    if transport.is_empty() && !options.transport.is_empty() {
        return Err(InputError::new(
            TRANSPORT,
            "its transport.json boxes all grew (their lowest shear mode did not decay: above the vortex threshold, not a stationary state): give boxes below it, or leave --transport out",
        )
        .into());
    }
    // Read every shard without changing it (a folder without replicas.jsonl is refused; a torn
    // last line is left out here, and repaired by the shard's own scan when it resumes), and
    // check that all are shards of one scan.
    let mut shards: Vec<Shard> = Vec::new();
    for d in &options.dirs {
        let ex = read_folder(d, "not in the merge", notice)?;
        let stored = folder::read_plan(d)?;
        let stored_plan = stored.is_some();
        let plan = stored.unwrap_or_else(|| folder::plan_of_lines(&ex.lines));
        folder::check_lines(d, &plan, &ex.lines, "DIR")?;
        if let Some(first) = shards.first() {
            let not_one = |what: String| -> ScanError {
                InputError::new(
                    "DIR",
                    format!(
                        "'{}' and '{}' are not shards of one scan: {what}",
                        first.dir.display(),
                        d.display(),
                    ),
                )
                .into()
            };
            if let Some(diff) = first.plan.difference(&plan) {
                return Err(not_one(format!(
                    "{} is {} in one and {} in the other",
                    diff.field, diff.first, diff.second
                )));
            }
            // Shards of one scan store one layout (every shard's scan.json has all points).
            if let (Some(a), Some(b)) = (&first.plan.points, &plan.points) {
                match layout_change(a, b, Known::Plan) {
                    Ok(Layout::Same) => {}
                    Ok(Layout::Extends(more)) => {
                        return Err(not_one(format!(
                            "the second asks more ({}): extend the first with `scan --extend` and the second's options, then merge",
                            more[0].1
                        )))
                    }
                    Err(diff) => {
                        return Err(not_one(format!(
                            "{} is {} in one and {} in the other",
                            diff.field, diff.first, diff.second
                        )))
                    }
                }
            }
        }
        shards.push(Shard {
            dir: d,
            plan,
            stored_plan,
            lines: ex.lines,
        });
    }
    // The scan seed: a folder that states none (no scan.json, and lines written before they
    // carried `scan_seed`, issue 24 item 16) is checked by its replicas' own seeds against the
    // seed another folder states. With none stated anywhere, nothing tells the folders to be one
    // scan's: refused, saying how to record it.
    let seed = shards.iter().find_map(|s| s.plan.seed);
    if let (None, true) = (seed, shards.len() > 1) {
        if let Some(s) = shards.iter().find(|s| !s.lines.is_empty()) {
            return Err(InputError::new(
                "DIR",
                format!(
                    "'{}' states no scan seed (no {PLAN_FILE}, and its lines were written before they carried scan_seed): rerun each folder's own scan command (its --seed) once, which records its plan, then merge",
                    s.dir.display()
                ),
            )
            .into());
        }
    }
    if let Some(first) = shards.first() {
        let reference = ScanPlan {
            seed,
            ..first.plan.clone()
        };
        for shard in &shards {
            folder::check_lines(shard.dir, &reference, &shard.lines, "DIR")?;
        }
    }
    let mut seen = HashSet::new();
    let mut lines: Vec<StoredLine> = Vec::new();
    for shard in &shards {
        for v in &shard.lines {
            if seen.insert(line_key(v)) {
                lines.push(v.clone());
            }
        }
    }
    check_transport_points(&transport, &lines, notice)?;
    if options
        .dirs
        .iter()
        .any(|d| d.canonicalize().ok() == out.canonicalize().ok())
    {
        return Err(InputError::new(
            "--out",
            "is one of the folders merged: merge into a new folder (merge never rewrites its inputs)",
        )
        .into());
    }
    // Held (locked) until this function returns.
    let _claim = folder::claim_out(out, crate::folder::Kind::Merge, options.force, notice)?;
    // The merged folder is a scan folder like the shards: the plan of the shards that store one.
    if let Some(shard) = shards.iter().find(|s| s.stored_plan) {
        folder::check_and_store(out, &shard.plan, &[], false)?;
    }
    let path = out.join(REPLICAS_FILE);
    write_lines(&path, &lines)?;
    // The layout the merged folder's plan states (the first stored plan's), as a scan's report
    // uses its own.
    let layout = shards
        .iter()
        .find(|s| s.stored_plan)
        .and_then(|s| s.plan.points.clone())
        .unwrap_or_default();
    let written = report::write_all_with(out, &lines, &layout, &transport)?;
    let mut files = vec![path];
    files.extend(written.files);
    Ok(MergeOutcome {
        replicas: lines.len(),
        report: written.report,
        markdown: written.markdown,
        files,
    })
}

/// Transport boxes are used beside the regression rates, so only at an (e, φ) whose lines hold
/// amplitudes (`growth_amplitudes`); elsewhere they would be read and never used: with none at
/// such a point the option is refused, the others are named in a notice.
fn check_transport_points(
    transport: &[PointBoxes],
    lines: &[StoredLine],
    notice: &dyn Fn(&str),
) -> Result<(), ScanError> {
    if transport.is_empty() {
        return Ok(());
    }
    let (used, unused): (Vec<&PointBoxes>, Vec<&PointBoxes>) = transport.iter().partition(|p| {
        lines
            .iter()
            .any(|v| v.at(p.e, p.phi) && v.growth_amplitudes.is_some())
    });
    let names = |ps: &[&PointBoxes]| -> String {
        ps.iter()
            .map(|p| format!("e = {}, phi = {}", p.e, p.phi))
            .collect::<Vec<_>>()
            .join("; ")
    };
    if used.is_empty() {
        return Err(InputError::new(
            TRANSPORT,
            format!(
                "its boxes ({}) are at no point of the merged scan whose lines hold growth_amplitudes (the regression rates they stand beside): give the boxes of such a point, or leave --transport out",
                names(&unused)
            ),
        )
        .into());
    }
    if !unused.is_empty() {
        notice(&format!(
            "notice: --transport boxes at {} match no point of the merged scan with growth_amplitudes and are not used",
            names(&unused)
        ));
    }
    Ok(())
}
