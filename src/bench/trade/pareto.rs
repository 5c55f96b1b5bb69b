//! The Pareto front of the trade (error against cost, both engines' points in one front) and the
//! default rule that picks a point from it.

use super::TradePoint;
use crate::protocol::engine::EngineKind;

/// Mark the points no other point dominates (cheaper or as cheap, and more accurate or as
/// accurate, strictly better in one).
pub fn mark_pareto(points: &mut [TradePoint]) {
    let keys: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.cpu_s_per_100cpp, p.error()))
        .collect();
    for (i, p) in points.iter_mut().enumerate() {
        let (c, e) = keys[i];
        p.pareto = !keys
            .iter()
            .enumerate()
            .any(|(j, &(cj, ej))| j != i && cj <= c && ej <= e && (cj < c || ej < e));
    }
}

/// The default rule: the cheapest point whose Haff-rate and frequency errors are within
/// `tolerance` even at two standard errors (|mean| + 2·se ≤ tolerance).
pub fn choose_default(points: &[TradePoint], tolerance: f64) -> Option<&TradePoint> {
    points
        .iter()
        .filter(|p| {
            p.haff_error.mean.abs() + 2.0 * p.haff_error.se <= tolerance
                && p.frequency_error.mean.abs() + 2.0 * p.frequency_error.se <= tolerance
        })
        .min_by(|a, b| a.cpu_s_per_100cpp.total_cmp(&b.cpu_s_per_100cpp))
}

/// The default rule's choice for `engine`'s points alone (see [`choose_default`]).
pub fn choose_default_for(
    points: &[TradePoint],
    engine: EngineKind,
    tolerance: f64,
) -> Option<TradePoint> {
    let own: Vec<TradePoint> = points
        .iter()
        .filter(|p| p.engine == engine)
        .copied()
        .collect();
    choose_default(&own, tolerance).copied()
}
