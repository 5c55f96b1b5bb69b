//! Bisection in L/d (issue 7, item 2; docs/model.md §5): per (e, φ) point, between a known stable and a
//! known unstable size, instead of the paper's full grid.
//!
//! **One sequence driven by both modes.** Every replica gives a vortex and a cluster verdict, so
//! a point has one sequence of sizes serving both bisections: at each step each mode proposes a
//! size (an expansion when its bracket is open, else the midpoint of its bracket while that is
//! wider than the tolerance), and the proposal of the mode with the widest bracket in units of
//! the tolerance runs (expansions first; ties: vortex). A run size informs both modes.
//!
//! **A pure function of the finished replicas.** [`replay`] rebuilds the whole sequence from the
//! replica records alone (the first two sizes are the plan's ends; each later size follows from
//! the verdicts before it), so a killed scan resumes exactly where it stopped, shards over (e, φ)
//! points agree with an unsharded scan, and `--jobs` changes only how many replicas run at once.
//!
//! **Verdicts of a size, per mode.** Replicas are taken in index order. Unstable: at least one
//! counted (reached the final cpp without collapse) replica is unstable; stable: all R replicas
//! ran and none is; undecided otherwise, or when the size fails the 85% rule. With early stopping
//! a size stops at the first replica index after which every mode that needs the size (whose open
//! bracket contains it, or whose proposal it is) is unstable. Replicas run in aligned blocks of
//! `--jobs` (a started block is finished); those past the stopping index are kept in
//! replicas.jsonl (the report counts them) but do not steer the sequence, so the sizes visited do
//! not depend on `--jobs`, and for a given `--jobs` the replicas run do not depend on when the
//! scan was killed.
//! Early stopping is on by default only where no replica can collapse (the dem engines): with
//! collapse, the 85% rule needs all R replicas of a size (docs/model.md §5).
//!
//! **Steering modes.** `Settings::steering` names the modes whose brackets drive the sequence
//! (default both; the paper's Fig. 3 shows clusters only, so its preset steers by clusters at
//! e = 0.4 and saves the vortex-only sizes). The other mode still gets verdicts at every size run.
//!
//! **Expansion.** When the lower end is not stable for a mode, the next size is the smallest so
//! far divided by 1.25 (not below [`Settings::min_size`]); when no size is unstable, the largest times 1.25; at most
//! [`MAX_EXPANSIONS`] each way, then the mode is left not bracketed. Sizes are rounded to 0.01 d.

use std::collections::HashMap;

use super::brackets::{Mode, MIN_REACHED_SHARE};
use super::grid::{replica_seed, WorkItem};
use crate::error::InputError;

/// Expansions beyond each initial end per point.
pub const MAX_EXPANSIONS: usize = 3;
/// The factor of an expansion.
pub const EXPANSION: f64 = 1.25;
/// Sizes are multiples of this (d).
pub const RESOLUTION: f64 = 0.01;
/// The smallest size (edmd needs 3 d).
pub const MIN_SIZE: f64 = 3.0;
/// A guard: the most sizes one point visits.
pub const MAX_SIZES: usize = 64;

/// `--tolerance`: the bracket width at which a mode's bisection stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// In particle diameters.
    Absolute(f64),
    /// A fraction of the lower bound.
    Relative(f64),
}

impl Tolerance {
    /// Parse `1` / `0.5` (diameters) or `5%` (of the lower bound).
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let t = text.trim();
        let bad = |m: String| InputError::new("--tolerance", m);
        let (num, rel) = match t.strip_suffix('%') {
            Some(n) => (n, true),
            None => (t, false),
        };
        let v: f64 = num.trim().parse().map_err(|_| {
            bad(format!(
                "'{t}' is not a number of diameters or a percentage"
            ))
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(format!("'{t}' must be positive")));
        }
        if rel {
            if v >= 100.0 {
                return Err(bad(format!("'{t}' must be below 100%")));
            }
            Ok(Tolerance::Relative(v / 100.0))
        } else {
            if v < 2.0 * RESOLUTION {
                return Err(bad(format!(
                    "'{t}' is below twice the size resolution of {RESOLUTION} d"
                )));
            }
            Ok(Tolerance::Absolute(v))
        }
    }

    /// The width allowed for a bracket with lower end `lower`.
    pub fn width(self, lower: f64) -> f64 {
        match self {
            Tolerance::Absolute(w) => w,
            Tolerance::Relative(r) => (r * lower).max(2.0 * RESOLUTION),
        }
    }

    /// As written in the plan (`"1"` or `"5%"`).
    pub fn text(self) -> String {
        match self {
            Tolerance::Absolute(w) => format!("{w}"),
            Tolerance::Relative(r) => format!("{}%", r * 100.0),
        }
    }
}

/// The bisection settings shared by all points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Replicas per size (R).
    pub replicas: usize,
    /// Bracket width to stop at.
    pub tolerance: Tolerance,
    /// Stop a size at its first unstable replica (for the modes that need it).
    pub early_stop: bool,
    /// Replicas started at once at a size when stopping early (`--jobs`); they only decide how
    /// much may run past the stopping index, never the sequence.
    pub chunk: usize,
    /// The scan seed.
    pub seed: u64,
    /// The smallest size an expansion may reach (at least [`MIN_SIZE`]; the CLI raises it to the
    /// smallest L/d whose rounded N still makes a box of 3 d at the point's φ).
    pub min_size: f64,
    /// The modes that steer the sequence (`[vortex, cluster]`; `--modes`, or the preset's figure).
    /// A mode that does not steer still gets a verdict at every size run, so the report gives
    /// its bracket, only not narrowed to the tolerance.
    pub steering: [bool; 2],
}

/// Steering modes (`[vortex, cluster]`) as the plan lists them (`["vortex", "cluster"]`).
pub fn steering_modes(steering: [bool; 2]) -> Vec<Mode> {
    Mode::BOTH
        .iter()
        .zip(steering)
        .filter(|(_, s)| *s)
        .map(|(m, _)| *m)
        .collect()
}

/// What the bisection needs of one finished replica.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Reached the final cpp without collapse.
    pub reached: bool,
    /// Vortex verdict.
    pub vortex: bool,
    /// Cluster verdict.
    pub cluster: bool,
}

impl Outcome {
    fn unstable(&self, mode: Mode) -> bool {
        match mode {
            Mode::Vortex => self.vortex,
            Mode::Cluster => self.cluster,
        }
    }
}

/// A size's verdict for one mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// All R replicas ran, none unstable, 85% rule passed.
    Stable,
    /// At least one counted replica unstable, 85% rule passed.
    Unstable,
    /// Neither (incomplete, or excluded by the 85% rule).
    Undecided,
}

/// Where a point's bisection stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// These replicas must run next.
    Pending(Vec<WorkItem>),
    /// Finished: the sizes visited, in order.
    Done(Vec<f64>),
}

/// `l` on the 0.01 d grid (computed as hundredths, so 12.5 is exactly 12.5).
fn round(l: f64) -> f64 {
    (l / RESOLUTION).round() / 100.0
}

/// One visited size.
#[derive(Debug, Clone)]
struct Visit {
    size: f64,
    verdict: [Verdict; 2],
}

fn verdicts(done: &[Outcome], replicas: usize) -> [Verdict; 2] {
    let runs = done.len();
    let reached: Vec<&Outcome> = done.iter().filter(|o| o.reached).collect();
    let pass = !reached.is_empty() && reached.len() as f64 >= MIN_REACHED_SHARE * runs as f64;
    Mode::BOTH.map(|m| {
        if !pass {
            Verdict::Undecided
        } else if reached.iter().any(|o| o.unstable(m)) {
            Verdict::Unstable
        } else if runs >= replicas {
            Verdict::Stable
        } else {
            Verdict::Undecided
        }
    })
}

/// A mode's current bracket from the visits: (largest stable size below the smallest unstable
/// one, the smallest unstable one).
fn bracket_of(visits: &[Visit], k: usize) -> (Option<f64>, Option<f64>) {
    let upper = visits
        .iter()
        .filter(|v| v.verdict[k] == Verdict::Unstable)
        .map(|v| v.size)
        .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.min(s))));
    let lower = visits
        .iter()
        .filter(|v| v.verdict[k] == Verdict::Stable && upper.is_none_or(|u| v.size < u))
        .map(|v| v.size)
        .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.max(s))));
    (lower, upper)
}

/// The size a mode asks for next and its priority (expansions first, then the bracket width
/// in tolerances); `None`: converged or given up.
fn proposal(visits: &[Visit], k: usize, ends: (f64, f64), s: &Settings) -> Option<(f64, f64)> {
    let tol = s.tolerance;
    let min_size = s.min_size.max(MIN_SIZE);
    let sizes: Vec<f64> = visits.iter().map(|v| v.size).collect();
    let smallest = sizes.iter().copied().fold(f64::INFINITY, f64::min);
    let largest = sizes.iter().copied().fold(0.0, f64::max);
    let seen = |s: f64| sizes.iter().any(|&x| (x - s).abs() < 0.5 * RESOLUTION);
    let (lower, upper) = bracket_of(visits, k);
    let candidate = match (lower, upper) {
        (_, None) => {
            let expanded_up = sizes.iter().filter(|&&s| s > ends.1).count();
            (expanded_up < MAX_EXPANSIONS).then(|| (round(largest * EXPANSION), f64::INFINITY))
        }
        (None, Some(_)) => {
            let expanded_down = sizes.iter().filter(|&&s| s < ends.0).count();
            let next = (round(smallest / EXPANSION)).max((min_size / RESOLUTION).ceil() / 100.0);
            (expanded_down < MAX_EXPANSIONS && next < smallest).then_some((next, f64::INFINITY))
        }
        (Some(lo), Some(up)) => {
            let w = tol.width(lo);
            (up - lo > w).then(|| (round(0.5 * (lo + up)), (up - lo) / w))
        }
    }?;
    (!seen(candidate.0)).then_some(candidate)
}

/// Replay the bisection of point (e, φ) with initial ends `ends` from its finished replicas
/// (`done[size bits][replica]`): the replicas to run next, or the sizes visited.
pub fn replay(
    e: f64,
    phi: f64,
    ends: (f64, f64),
    s: &Settings,
    done: &HashMap<u64, HashMap<usize, Outcome>>,
) -> Step {
    let mut visits: Vec<Visit> = Vec::new();
    loop {
        // The next size and the modes that need it.
        let (size, needs): (f64, [bool; 2]) = match visits.len() {
            0 => (ends.0, s.steering),
            1 => (ends.1, s.steering),
            _ => {
                let props: Vec<Option<(f64, f64)>> = (0..2)
                    .map(|k| {
                        s.steering[k]
                            .then(|| proposal(&visits, k, ends, s))
                            .flatten()
                    })
                    .collect();
                let pick = match (props[0], props[1]) {
                    (None, None) => None,
                    (Some(a), None) => Some(a.0),
                    (None, Some(b)) => Some(b.0),
                    (Some(a), Some(b)) => Some(if b.1 > a.1 { b.0 } else { a.0 }),
                };
                let Some(size) = pick else {
                    return Step::Done(visits.iter().map(|v| v.size).collect());
                };
                let needs = [0, 1].map(|k| {
                    let (lo, up) = bracket_of(&visits, k);
                    s.steering[k]
                        && (props[k].is_some_and(|p| p.0 == size)
                            || (lo.is_none_or(|l| size > l) && up.is_none_or(|u| size < u)))
                });
                (size, needs)
            }
        };
        if visits.len() >= MAX_SIZES {
            return Step::Done(visits.iter().map(|v| v.size).collect());
        }
        let at = done.get(&size.to_bits());
        let finished = |r: usize| at.is_some_and(|m| m.contains_key(&r));
        let mut taken: Vec<Outcome> = Vec::new();
        let mut stop_at = None;
        for r in 0..s.replicas {
            let Some(o) = at.and_then(|m| m.get(&r)) else {
                break;
            };
            taken.push(*o);
            if s.early_stop
                && verdicts(&taken, s.replicas)
                    .iter()
                    .zip(needs)
                    .all(|(v, n)| !n || *v == Verdict::Unstable)
            {
                stop_at = Some(r);
                break;
            }
        }
        // Replicas run in aligned blocks of `chunk` (all R without early stopping), and a block
        // once started is finished even past the stopping index: so the replicas run are a
        // function of the finished ones and the block size, whatever the kill point.
        let chunk = if s.early_stop {
            s.chunk.max(1)
        } else {
            s.replicas
        };
        let block_of = |r: usize| {
            let b = r / chunk * chunk;
            b..(b + chunk).min(s.replicas)
        };
        let next: Vec<usize> = match stop_at {
            Some(i) => block_of(i).filter(|&r| !finished(r)).collect(),
            None if taken.len() < s.replicas => {
                block_of(taken.len()).filter(|&r| !finished(r)).collect()
            }
            None => Vec::new(),
        };
        if !next.is_empty() {
            let items = next
                .into_iter()
                .map(|r| WorkItem {
                    e,
                    phi,
                    l_over_d: size,
                    replica: r,
                    seed: replica_seed(s.seed, e, phi, size, r),
                })
                .collect();
            return Step::Pending(items);
        }
        visits.push(Visit {
            size,
            verdict: verdicts(&taken, s.replicas),
        });
    }
}

/// The initial ends of a point from theory: whole diameters from 0.8× the smallest to 1.2× the
/// largest critical length of both Sonine variants (as the presets), at least 3 d, over the
/// modes that steer (`[vortex, cluster]`). Only the steering modes: a mode that does not steer
/// gets a verdict at the sizes the others visit, so its theory value must not widen the range —
/// a vortex-only bisection at e = 0.8, φ = 0.1 would otherwise start at 1.2 × L_cluster = 43 d
/// (N ≈ 15 000) where L_vortex is 20.7 d (issue 25). Where no steering mode has a theory value
/// (no instability in either variant) the other mode's values give the range, and with none at
/// all it is [3 d, 12 d].
pub fn theory_ends(e: f64, phi: f64, steering: [bool; 2]) -> (f64, f64) {
    use crate::theory::{evaluate, Sonine};
    let lengths = |use_mode: [bool; 2]| {
        let mut ls = Vec::new();
        for v in [Sonine::Standard, Sonine::Modified] {
            let c = evaluate(e, phi, v);
            ls.extend(c.l_vortex.filter(|_| use_mode[0]));
            ls.extend(c.l_cluster.filter(|_| use_mode[1]));
        }
        ls
    };
    let mut ls = lengths(steering);
    if ls.is_empty() {
        ls = lengths([true, true]);
    }
    if ls.is_empty() {
        return (MIN_SIZE, 4.0 * MIN_SIZE);
    }
    let lo = (0.8 * ls.iter().copied().fold(f64::INFINITY, f64::min))
        .floor()
        .max(MIN_SIZE);
    let hi = (1.2 * ls.iter().copied().fold(0.0, f64::max))
        .ceil()
        .max(lo + 1.0);
    (lo, hi)
}

/// The paper's full grid for the same resolution: sizes from `lo` to `hi` spaced by the
/// tolerance (at the lower end when relative), R replicas each.
pub fn full_grid_runs(ends: (f64, f64), tol: Tolerance, replicas: usize) -> usize {
    let step = tol.width(ends.0);
    (((ends.1 - ends.0) / step + 1e-9).floor() as usize + 1) * replicas
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ends come from the steering modes' theory values only (issue 25: a vortex-only
    /// bisection at e = 0.8, φ = 0.1 started at 1.2 × L_cluster = 43 d, where L_vortex is 20.7 d).
    /// Expected: 0.8× the smallest and 1.2× the largest of the steering modes' lengths over both
    /// Sonine variants, rounded out to whole diameters — computed here from the theory module.
    #[test]
    fn theory_ends_come_from_the_steering_modes_only() {
        use crate::theory::{evaluate, Sonine};
        let (e, phi) = (0.8, 0.1);
        let of = |pick: fn(&crate::theory::Coefficients) -> Option<f64>| -> Vec<f64> {
            [Sonine::Standard, Sonine::Modified]
                .iter()
                .filter_map(|v| pick(&evaluate(e, phi, *v)))
                .collect()
        };
        let vortex = of(|c| c.l_vortex);
        let cluster = of(|c| c.l_cluster);
        assert_eq!(
            (vortex.len(), cluster.len()),
            (2, 2),
            "both modes unstable here"
        );
        let ends = |ls: &[f64]| {
            let lo = (0.8 * ls.iter().copied().fold(f64::INFINITY, f64::min)).floor();
            let hi = (1.2 * ls.iter().copied().fold(0.0, f64::max)).ceil();
            (lo.max(MIN_SIZE), hi)
        };
        let all: Vec<f64> = vortex.iter().chain(&cluster).copied().collect();
        assert_eq!(theory_ends(e, phi, [true, false]), ends(&vortex));
        assert_eq!(theory_ends(e, phi, [false, true]), ends(&cluster));
        assert_eq!(theory_ends(e, phi, [true, true]), ends(&all));
        // The point of the change: the vortex-only range stops well below 1.2 × L_cluster.
        assert!(theory_ends(e, phi, [true, false]).1 < 1.2 * cluster[0]);
    }

    #[test]
    fn tolerance_parses_absolute_and_relative() {
        assert_eq!(Tolerance::parse("1").unwrap(), Tolerance::Absolute(1.0));
        assert_eq!(Tolerance::parse("5%").unwrap(), Tolerance::Relative(0.05));
        for bad in ["0", "-1", "x", "100%", "0.01", "nan"] {
            assert_eq!(Tolerance::parse(bad).unwrap_err().option, "--tolerance");
        }
        assert_eq!(
            full_grid_runs((10.0, 20.0), Tolerance::Absolute(1.0), 50),
            550
        );
    }
}
