//! A scan folder has one meaning: its plan ([`super::plan`], `scan.json`) stored on first use and
//! compared with the folder's replica lines and with the call's options on every resume and
//! merge (who may write the folder at all is [`crate::folder`]'s).

use std::path::Path;

use super::grid::replica_seed;
use super::line::{json_number, StoredLine};
use super::plan::{ScanPlan, PLAN_FILE};
use super::ScanError;
use crate::error::InputError;

/// Check that the replica `lines` of `dir` and its stored plan agree with `plan` (every field
/// both state, the scan seed checked against each line's replica seed); refuse with one line
/// naming the option that differs. Then store `plan` when the folder had none (a write that
/// fails, a full disk, is a failure while running, not bad input: [`ScanError::Io`]).
pub fn check_and_store(dir: &Path, plan: &ScanPlan, lines: &[StoredLine]) -> Result<(), ScanError> {
    let file = dir.join(PLAN_FILE);
    if let Some(stored) = read_plan(dir)? {
        if let Some(d) = stored.difference(plan) {
            return Err(InputError::new(
                d.option,
                format!(
                    "this folder's scan was started with {} = {} ({}), this call asks {}: resume with the same {} or choose another --out",
                    d.field,
                    d.first,
                    file.display(),
                    d.second,
                    d.option
                ),
            )
            .into());
        }
    }
    check_lines(dir, plan, lines, "--out")?;
    if !file.exists() {
        crate::atomic::write(&file, plan.to_text().as_bytes()).map_err(|source| ScanError::Io {
            path: file.display().to_string(),
            source,
        })?;
    }
    Ok(())
}

/// Check every replica line of `dir` against `plan`; `folder_option` names the folder in the
/// message of a refusal.
pub fn check_lines(
    dir: &Path,
    plan: &ScanPlan,
    lines: &[StoredLine],
    folder_option: &str,
) -> Result<(), InputError> {
    for line in lines {
        if let Some(d) = ScanPlan::recorded_by(line).difference(plan) {
            return Err(InputError::new(
                d.option,
                format!(
                    "{}'s replicas.jsonl holds replicas run with {} = {}, this call asks {}: resume with the same {} or choose another {folder_option}",
                    dir.display(),
                    d.field,
                    d.first,
                    d.second,
                    d.option
                ),
            ));
        }
        if let (Some(scan_seed), Some(seed)) = (plan.seed, line.seed) {
            let r = line.replica;
            let want = replica_seed(scan_seed, line.e, line.phi, line.l_over_d, r);
            if seed != want {
                return Err(InputError::new(
                    "--seed",
                    format!(
                        "{}'s replicas.jsonl holds replicas of another scan seed than --seed {scan_seed} (e = {}, phi = {}, L/d = {}, #{r} has seed {seed}): resume with the same --seed or choose another {folder_option}",
                        dir.display(),
                        json_number(line.e),
                        json_number(line.phi),
                        json_number(line.l_over_d)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The stored plan of `dir` (`None`: none stored, a folder of an older version).
pub fn read_plan(dir: &Path) -> Result<Option<ScanPlan>, InputError> {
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
    // A plan is never empty: 0 bytes are a write cut short by a full disk before scan.json was
    // written whole (crate::atomic), not a plan to restore; the folder's own scan removes it
    // (crate::folder::claim), and until then it counts as no plan.
    if text.is_empty() {
        return Ok(None);
    }
    serde_json::from_str::<ScanPlan>(&text)
        .map(Some)
        .map_err(|_| {
            InputError::new(
                "--out",
                format!(
                    "'{}' is not a scan plan (a JSON object): restore it or choose another folder",
                    file.display()
                ),
            )
        })
}

/// The plan a folder's lines imply (the fields its first line records; no seed): what `merge`
/// compares for folders that store no plan.
pub fn plan_of_lines(lines: &[StoredLine]) -> ScanPlan {
    lines.first().map(ScanPlan::recorded_by).unwrap_or_default()
}
