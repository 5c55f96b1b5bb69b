//! The measured cooling rate of a scan's stable replicas per (e, φ, L/d) and the measured-ζ
//! theory's self-consistent critical length (issue 17, item 2; docs/theory-measured-zeta.md):
//! the L at which the critical length of the theory with ζ₀* scaled by R(L)/haff_rate(e) equals
//! L, R(L) interpolated linearly between the measured sizes (constant beyond them).
//!
//! Only replicas stable in both modes that reached their final cpp count: an unstable box cools
//! more slowly once its energy sits in a grown mode, which is not the homogeneous cooling the
//! theory's ζ₀ describes. The rate of a replica is its `haff_rate_measured` (−d ln T/d cpp fitted
//! over the whole run).

use serde::Serialize;

use super::brackets::{Mode, Replica};
use super::line::StoredLine;
use crate::theory::measured::{evaluate_measured, interpolate, self_consistent_length, ZetaScope};
use crate::theory::Sonine;

/// The cooling rate measured at one size; serialized as an element of a report.json point's
/// `cooling` (docs/output-contract.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizeRate {
    /// Grid L/d.
    pub l_over_d: f64,
    /// Mean −d ln T/d(cpp) of the stable replicas (the key `haff_rate_measured`).
    #[serde(rename = "haff_rate_measured")]
    pub mean: f64,
    /// Its standard error (`None` below two replicas).
    pub sem: Option<f64>,
    /// Stable replicas measured.
    pub replicas: usize,
}

/// The stable replicas' cooling rates of point (e, φ) per size, ascending L/d.
pub fn size_rates(lines: &[StoredLine], e: f64, phi: f64) -> Vec<SizeRate> {
    let mut by_size: Vec<(f64, Vec<f64>)> = Vec::new();
    for v in lines {
        let r = Replica::of(v);
        let stable = r.vortex == Some(false) && r.cluster == Some(false);
        if r.e != e || r.phi != phi || !stable || !r.reached() {
            continue;
        }
        let Some(rate) = v.haff_rate_measured else {
            continue;
        };
        match by_size.iter_mut().find(|s| s.0 == r.l_over_d) {
            Some(s) => s.1.push(rate),
            None => by_size.push((r.l_over_d, vec![rate])),
        }
    }
    by_size.sort_by(|a, b| a.0.total_cmp(&b.0));
    by_size
        .into_iter()
        .map(|(l, mut rates)| {
            // In a fixed order, so that a merge of shards (other line order) gives the same sums.
            rates.sort_by(f64::total_cmp);
            let n = rates.len();
            let mean = rates.iter().sum::<f64>() / n as f64;
            let sem = (n >= 2).then(|| {
                let var = rates.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
                (var / n as f64).sqrt()
            });
            SizeRate {
                l_over_d: l,
                mean,
                sem,
                replicas: n,
            }
        })
        .collect()
}

/// The self-consistent critical length of `mode` in variant `sonine` from the measured rates
/// (`None` without rates or where no L in [L_min/2, 2 L_max] is self-consistent).
pub fn self_consistent(
    e: f64,
    phi: f64,
    mode: Mode,
    sonine: Sonine,
    rates: &[SizeRate],
    scope: ZetaScope,
) -> Option<f64> {
    let pts: Vec<(f64, f64)> = rates.iter().map(|r| (r.l_over_d, r.mean)).collect();
    let (first, last) = (pts.first()?.0, pts.last()?.0);
    let rate = |l: f64| interpolate(&pts, l).unwrap_or(f64::NAN);
    let critical = |r: f64| {
        let c = evaluate_measured(e, phi, sonine, r, scope);
        match mode {
            Mode::Vortex => c.l_vortex,
            Mode::Cluster => c.l_cluster,
        }
    };
    self_consistent_length(&rate, &critical, (0.5 * first, 2.0 * last))
}
