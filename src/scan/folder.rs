//! A scan folder has one meaning: its plan ([`super::plan`], `scan.json`) stored on first use and
//! compared with the folder's replica lines and with the call's options on every resume and
//! merge (who may write the folder at all is [`crate::folder`]'s).

use std::path::Path;

use super::grid::replica_seed;
use super::line::{json_number, StoredLine};
use super::plan::{layout_change, layout_of_lines, Known, Layout, ScanPlan, PLAN_FILE};
use super::ScanError;
use crate::error::InputError;

/// Check that the replica `lines` of `dir` and its stored plan agree with `plan` (every field
/// both state, the scan seed checked against each line's replica seed); refuse with one line
/// naming the option that differs. Then the layout (issue 24 item 9): the same as the stored
/// plan's, or with `extend` more sizes or more replicas ([`layout_change`]); a folder whose plan
/// states no layout (written before it) is compared with what its lines hold. Then store `plan`
/// when the folder had none, had one without the layout or protocol (an older version's, now
/// completed), or is extended (a write that fails, a full disk, is a failure while running,
/// not bad input: [`ScanError::Io`]).
pub fn check_and_store(
    dir: &Path,
    plan: &ScanPlan,
    lines: &[StoredLine],
    extend: bool,
) -> Result<(), ScanError> {
    let file = dir.join(PLAN_FILE);
    let stored = read_plan(dir)?;
    if let Some(stored) = &stored {
        if let Some(d) = stored.difference(plan) {
            return Err(InputError::new(
                d.option,
                if d.field == "protocol" {
                    format!(
                        "this folder's replicas were run with protocol {} ({}), this build runs {} with the same options (another version's melt, rescaling or queue): choose another --out",
                        d.first,
                        file.display(),
                        d.second
                    )
                } else {
                    format!(
                        "this folder's scan was started with {} = {} ({}), this call asks {}: resume with the same {} or choose another --out",
                        d.field,
                        d.first,
                        file.display(),
                        d.second,
                        d.option
                    )
                },
            ).into());
        }
    }
    check_lines(dir, plan, lines, "--out")?;
    let call = plan.points.clone().unwrap_or_default();
    let held = stored.as_ref().and_then(|s| s.points.clone());
    let change = match &held {
        Some(held) => layout_change(held, &call, Known::Plan),
        None => layout_change(&layout_of_lines(lines, &call), &call, Known::Lines),
    };
    let whence = if held.is_some() {
        file.display().to_string()
    } else {
        format!("{}'s replicas", dir.display())
    };
    let extended = match change {
        Err(d) => {
            let grow = matches!(d.field, "sizes" | "replicas");
            return Err(InputError::new(
                d.option,
                format!(
                    "this folder's scan has {} = {} ({whence}), this call asks {}: resume with the same {}{} or choose another --out",
                    d.field,
                    d.first,
                    d.second,
                    d.option,
                    if grow { " (--extend adds sizes or replicas, never removes them)" } else { "" }
                ),
            ).into());
        }
        Ok(Layout::Extends(more)) if !extend => {
            let words: Vec<&str> = more.iter().map(|m| m.1.as_str()).collect();
            return Err(InputError::new(
                more[0].0,
                format!(
                    "this call asks more than this folder's scan ({whence}): {}: add --extend to extend the scan, or resume with the folder's {}",
                    words.join("; "),
                    more[0].0
                ),
            ).into());
        }
        Ok(Layout::Extends(_)) => true,
        Ok(Layout::Same) => false,
    };
    if extend && stored.is_none() && lines.is_empty() {
        return Err(InputError::new(
            "--extend",
            format!(
                "'{}' holds no scan to extend: leave --extend out to start one",
                dir.display()
            ),
        )
        .into());
    }
    let complete = stored
        .as_ref()
        .is_some_and(|s| s.points.is_some() && s.protocol.is_some());
    if extended || !complete {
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
    // A resume names the option to change; a merge the folders (it has no such options).
    let name = |option: &str| {
        if folder_option == "--out" {
            option.to_string()
        } else {
            folder_option.to_string()
        }
    };
    for line in lines {
        if let Some(d) = ScanPlan::recorded_by(line).difference(plan) {
            if d.field == "protocol" {
                return Err(InputError::new(
                    folder_option,
                    format!(
                        "{}'s replicas.jsonl holds replicas of protocol {}, this call's is {} with the same options (another version's melt, rescaling or queue): choose another {folder_option}",
                        dir.display(),
                        d.first,
                        d.second
                    ),
                ));
            }
            return Err(InputError::new(
                name(d.option),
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
        // The replica's own seed follows from the scan seed: the check of a line written before
        // `scan_seed` existed (issue 24 item 16), and of one whose keys were edited.
        if let (Some(scan_seed), Some(seed)) = (plan.seed.or(line.scan_seed), line.seed) {
            let r = line.replica;
            let want = replica_seed(scan_seed, line.e, line.phi, line.l_over_d, r);
            if seed != want {
                return Err(InputError::new(
                    name("--seed"),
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

/// The plan a folder's lines imply (the fields its first line records, the scan seed the first
/// that states one; no layout): what `merge` compares for folders that store no plan.
pub fn plan_of_lines(lines: &[StoredLine]) -> ScanPlan {
    let mut plan = lines.first().map(ScanPlan::recorded_by).unwrap_or_default();
    plan.seed = plan.seed.or_else(|| lines.iter().find_map(|v| v.scan_seed));
    plan
}

/// Claim `out` (`--out`) for `kind` through [`crate::folder::claim`], replacing what it holds
/// only with `force` (`--force`), and pass the claim's note (the leftovers of interrupted writes
/// it removed) to `notice`: the claim of `merge` and `detect`. The folder stays locked while the
/// returned claim lives.
pub fn claim_out(
    out: &Path,
    kind: crate::folder::Kind,
    force: bool,
    notice: &dyn Fn(&str),
) -> Result<crate::folder::Claim, InputError> {
    let replace = if force {
        crate::folder::Replace::Force
    } else {
        crate::folder::Replace::Refuse
    };
    let claim = crate::folder::claim(out, kind, "--out", replace)?;
    if let Some(note) = claim.note() {
        notice(&note);
    }
    Ok(claim)
}
