//! Critical-size brackets from replica records (docs/model.md §5): per (e, φ, mode), the lower bound
//! (largest L/d with no unstable replica), the upper bound (smallest L/d with at least one), their
//! mean, `inconsistent` when lower > upper, the paper's 85% rule, and the unstable fraction per
//! size with its Clopper–Pearson 95% interval (the beta quantile computed here, no dependency).

use super::line::StoredLine;
use crate::stats::clopper_pearson;

/// The share of a size's replicas that must reach the final cpp without collapse (the paper's
/// hard-sphere rule) for the size to count.
pub const MIN_REACHED_SHARE: f64 = 0.85;

/// What the brackets need of one finished replica.
#[derive(Debug, Clone, PartialEq)]
pub struct Replica {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Grid box size L/d.
    pub l_over_d: f64,
    /// Replica index.
    pub replica: usize,
    /// Inelastic collapse ended the run.
    pub collapsed: bool,
    /// cpp reached.
    pub cpp_reached: f64,
    /// cpp asked for.
    pub cpp_target: f64,
    /// Vortex verdict (`None`: not measured).
    pub vortex: Option<bool>,
    /// Cluster verdict.
    pub cluster: Option<bool>,
    /// The replicas the scan planned per size (`plan.replicas` of the line; `None` in lines of
    /// older scans): a size with fewer runs and no unstable replica is not known to be stable.
    pub planned: Option<usize>,
}

impl Replica {
    /// What the brackets need of a replicas.jsonl line.
    pub fn of(line: &StoredLine) -> Self {
        Replica {
            e: line.e,
            phi: line.phi,
            l_over_d: line.l_over_d,
            replica: line.replica,
            collapsed: line.collapsed,
            cpp_reached: line.cpp_reached,
            cpp_target: line.cpp_target,
            vortex: line.unstable(Mode::Vortex),
            cluster: line.unstable(Mode::Cluster),
            planned: line.plan.as_ref().map(|p| p.replicas()),
        }
    }

    /// Whether the run reached its final cpp without collapse (the 85% rule's count).
    pub fn reached(&self) -> bool {
        !self.collapsed && self.cpp_reached >= self.cpp_target * (1.0 - 1e-9) - 1e-9
    }

    /// The verdict for `mode`.
    pub fn unstable(&self, mode: Mode) -> Option<bool> {
        match mode {
            Mode::Vortex => self.vortex,
            Mode::Cluster => self.cluster,
        }
    }
}

/// The two instabilities (written by their [`Mode::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Shear (vortex) mode.
    Vortex,
    /// Heat (cluster) mode.
    Cluster,
}

impl Mode {
    /// Both, vortex first.
    pub const BOTH: [Mode; 2] = [Mode::Vortex, Mode::Cluster];
    /// The report's name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Vortex => "vortex",
            Mode::Cluster => "cluster",
        }
    }
}

/// The bracket's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// lower < upper (or equal), both found.
    Bracketed,
    /// A stable size above an unstable one.
    Inconsistent,
    /// Only stable or only unstable sizes.
    NotBracketed,
    /// No size passes the 85% rule.
    Excluded,
}

impl Status {
    /// The report's name.
    pub fn name(self) -> &'static str {
        match self {
            Status::Bracketed => "bracketed",
            Status::Inconsistent => "inconsistent",
            Status::NotBracketed => "not_bracketed",
            Status::Excluded => "excluded",
        }
    }
}

/// One size of one point; serialized as an element of a report.json point's `fractions`
/// (docs/output-contract.md), its fields in the file's key order.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fraction {
    /// Grid L/d.
    pub l_over_d: f64,
    /// Unstable replicas among those that reached the final cpp.
    pub unstable: usize,
    /// Replicas that reached the final cpp without collapse.
    pub of: usize,
    /// Clopper–Pearson 95% interval of the unstable fraction (written `[lower, upper]`).
    pub ci95: (f64, f64),
    /// All finished replicas of this size.
    pub runs: usize,
    /// Fails the 85% rule.
    pub excluded: bool,
    /// All planned replicas ran (see [`Replica::planned`]); an incomplete size with no unstable
    /// replica (a bisection stopped early for the other mode, or one shard of a grid) is never
    /// a lower bound.
    pub complete: bool,
}

/// Where one mode sets in at one (e, φ), as far as the sizes run tell: the part of a
/// [`Bracket`] that report.json's points carry as it is (flattened, their first keys).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bounds {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode.
    pub mode: Mode,
    /// Largest counted L/d with no unstable replica.
    pub lower: Option<f64>,
    /// Smallest counted L/d with at least one unstable replica.
    pub upper: Option<f64>,
    /// (lower + upper)/2 when bracketed.
    pub critical: Option<f64>,
}

/// The bracket of one (e, φ, mode).
#[derive(Debug, Clone, PartialEq)]
pub struct Bracket {
    /// The point, the mode and the bounds.
    pub bounds: Bounds,
    /// Outcome.
    pub status: Status,
    /// Per size, ascending L/d.
    pub fractions: Vec<Fraction>,
    /// The most replicas at any size (R: what the point holds).
    pub replicas: usize,
    /// The replicas its lines' plan asks per size (0 for lines that state no plan).
    pub planned: usize,
    /// All runs of this point.
    pub runs: usize,
}

/// The bracket of `mode` from the replicas of one (e, φ) point (any order).
pub fn bracket(e: f64, phi: f64, mode: Mode, records: &[&Replica]) -> Bracket {
    let sizes = crate::stats::distinct(records.iter().map(|r| r.l_over_d).collect());
    // The replicas planned per size: the most any line of the point states, so that after
    // `--extend` added replicas, a size whose lines all predate it is incomplete too (issue 24
    // item 9).
    let planned = records.iter().filter_map(|r| r.planned).max().unwrap_or(0);
    let mut fractions = Vec::new();
    for &l in &sizes {
        let at: Vec<&&Replica> = records.iter().filter(|r| r.l_over_d == l).collect();
        let reached: Vec<&&Replica> = at.iter().copied().filter(|r| r.reached()).collect();
        let unstable = reached
            .iter()
            .filter(|r| r.unstable(mode) == Some(true))
            .count();
        let of = reached.len();
        let excluded = (of as f64) < MIN_REACHED_SHARE * at.len() as f64 || of == 0;
        fractions.push(Fraction {
            complete: at.len() >= planned,
            l_over_d: l,
            unstable,
            of,
            runs: at.len(),
            ci95: clopper_pearson(unstable, of, 0.05),
            excluded,
        });
    }
    let counted: Vec<&Fraction> = fractions.iter().filter(|f| !f.excluded).collect();
    let lower = counted
        .iter()
        .filter(|f| f.unstable == 0 && f.complete)
        .map(|f| f.l_over_d)
        .fold(None, |m: Option<f64>, l| Some(m.map_or(l, |m| m.max(l))));
    let upper = counted
        .iter()
        .filter(|f| f.unstable > 0)
        .map(|f| f.l_over_d)
        .fold(None, |m: Option<f64>, l| Some(m.map_or(l, |m| m.min(l))));
    let (status, critical) = if counted.is_empty() {
        (Status::Excluded, None)
    } else {
        match (lower, upper) {
            (Some(lo), Some(up)) if lo > up => (Status::Inconsistent, None),
            (Some(lo), Some(up)) => (Status::Bracketed, Some(0.5 * (lo + up))),
            _ => (Status::NotBracketed, None),
        }
    };
    Bracket {
        bounds: Bounds {
            e,
            phi,
            mode,
            lower,
            upper,
            critical,
        },
        status,
        replicas: fractions.iter().map(|f| f.runs).max().unwrap_or(0),
        planned,
        runs: records.len(),
        fractions,
    }
}
