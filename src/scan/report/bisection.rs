//! The bisection summary of `report.json` (`null` for a full grid): per (e, φ) point the sizes
//! visited, the runs, and the runs of the full grid at the tolerance's spacing between the same
//! ends ([`bisect::full_grid_runs`]), with the totals.

use serde::Serialize;

use crate::scan::bisect;
use crate::scan::brackets::Mode;
use crate::scan::line::{Plan, StoredLine};

/// `bisection` of report.json.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Per (e, φ), ascending.
    pub points: Vec<PointSummary>,
    /// Replicas run, all points.
    pub runs: usize,
    /// Replicas the full grids would have run.
    pub full_grid_runs: usize,
    /// The difference.
    pub saved: i64,
}

/// One point of [`Summary`].
#[derive(Debug, Clone, Serialize)]
pub struct PointSummary {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The stable end.
    pub lo: f64,
    /// The unstable end.
    pub hi: f64,
    /// `--tolerance` as written.
    pub tolerance: String,
    /// Whether sizes stopped at their first unstable replica.
    pub early_stop: bool,
    /// The steering modes (both for lines written before `--modes`).
    pub modes: Vec<Mode>,
    /// R.
    pub replicas: usize,
    /// The sizes run, ascending.
    pub sizes: Vec<f64>,
    /// Replicas run.
    pub runs: usize,
    /// Replicas of the full grid.
    pub full_grid_runs: usize,
    /// The difference.
    pub saved: i64,
}

/// The summary of a scan's lines: `None` when no line was run by a bisection (the plan of a
/// point is that of its first bisection line).
pub fn summary(lines: &[StoredLine]) -> Option<Summary> {
    let mut pts: Vec<(f64, f64, &Plan)> = Vec::new();
    for v in lines {
        let Some(plan @ Plan::Bisect { .. }) = &v.plan else {
            continue;
        };
        if !pts.iter().any(|p| p.0 == v.e && p.1 == v.phi) {
            pts.push((v.e, v.phi, plan));
        }
    }
    if pts.is_empty() {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let (mut runs_all, mut full_all) = (0usize, 0usize);
    let mut out = Vec::new();
    for (e, phi, plan) in pts {
        let Plan::Bisect {
            replicas,
            lo,
            hi,
            tolerance,
            early_stop,
            modes,
        } = plan
        else {
            continue;
        };
        let here: Vec<&StoredLine> = lines.iter().filter(|v| v.at(e, phi)).collect();
        let sizes = crate::stats::distinct(here.iter().map(|v| v.l_over_d).collect());
        let tol = bisect::Tolerance::parse(tolerance).unwrap_or(bisect::Tolerance::Absolute(1.0));
        let full = bisect::full_grid_runs((*lo, *hi), tol, *replicas);
        runs_all += here.len();
        full_all += full;
        out.push(PointSummary {
            e,
            phi,
            lo: *lo,
            hi: *hi,
            tolerance: tol.text(),
            early_stop: *early_stop,
            modes: modes.clone().unwrap_or_else(|| Mode::BOTH.to_vec()),
            replicas: *replicas,
            sizes,
            runs: here.len(),
            full_grid_runs: full,
            saved: full as i64 - here.len() as i64,
        });
    }
    Some(Summary {
        points: out,
        runs: runs_all,
        full_grid_runs: full_all,
        saved: full_all as i64 - runs_all as i64,
    })
}
