//! Critical-size brackets from replica records (docs/model.md §5): per (e, φ, mode), the lower bound
//! (largest L/d with no unstable replica), the upper bound (smallest L/d with at least one), their
//! mean, `inconsistent` when lower > upper, the paper's 85% rule, and the unstable fraction per
//! size with its Clopper–Pearson 95% interval (the beta quantile computed here, no dependency).

use super::line::StoredLine;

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

/// One size of one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Fraction {
    /// Grid L/d.
    pub l_over_d: f64,
    /// Unstable replicas among those that reached the final cpp.
    pub unstable: usize,
    /// Replicas that reached the final cpp without collapse.
    pub of: usize,
    /// All finished replicas of this size.
    pub runs: usize,
    /// Clopper–Pearson 95% interval of the unstable fraction.
    pub ci95: (f64, f64),
    /// Fails the 85% rule.
    pub excluded: bool,
    /// All planned replicas ran (see [`Replica::planned`]); an incomplete size with no unstable
    /// replica (a bisection stopped early for the other mode, or one shard of a grid) is never
    /// a lower bound.
    pub complete: bool,
}

/// The bracket of one (e, φ, mode).
#[derive(Debug, Clone, PartialEq)]
pub struct Bracket {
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
    let mut sizes: Vec<f64> = records.iter().map(|r| r.l_over_d).collect();
    sizes.sort_by(f64::total_cmp);
    sizes.dedup();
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
        e,
        phi,
        mode,
        lower,
        upper,
        critical,
        status,
        replicas: fractions.iter().map(|f| f.runs).max().unwrap_or(0),
        planned,
        runs: records.len(),
        fractions,
    }
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / off_zero(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // Each m takes two terms of the fraction: the even one, then the odd one.
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz_step(
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            &mut c,
            &mut d,
        );
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// `x`, or a tiny number of its size where it is 0 to round-off (Lentz's guard against a
/// division by zero).
fn off_zero(x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    if x.abs() < TINY {
        TINY
    } else {
        x
    }
}

/// One term `aa` of a continued fraction by the modified Lentz method: `d` and `c` updated,
/// and the factor `d·c` by which the fraction's value changes returned.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    *d = 1.0 / off_zero(1.0 + aa * *d);
    *c = off_zero(1.0 + aa / *c);
    *d * *c
}

/// The regularized incomplete beta I_x(a, b), a, b > 0, x in [0, 1].
pub fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The p-quantile of Beta(a, b): bisection on [`inc_beta`] (monotone in x) to 1e-14.
pub fn beta_quantile(p: f64, a: f64, b: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if inc_beta(a, b, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-14 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The Clopper–Pearson (exact binomial) interval of k successes in n trials at level 1 − alpha;
/// (0, 1) when n = 0.
pub fn clopper_pearson(k: usize, n: usize, alpha: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        beta_quantile(alpha / 2.0, kf, nf - kf + 1.0)
    };
    let hi = if k == n {
        1.0
    } else {
        beta_quantile(1.0 - alpha / 2.0, kf + 1.0, nf - kf)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_tables() {
        let (lo, hi) = clopper_pearson(0, 50, 0.05);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.0711).abs() < 1e-4, "{hi}");
        let (lo, hi) = clopper_pearson(1, 50, 0.05);
        assert!((lo - 0.00051).abs() < 1e-5, "{lo}");
        assert!((hi - 0.1065).abs() < 1e-4, "{hi}");
        let (lo, hi) = clopper_pearson(25, 50, 0.05);
        assert!((lo - 0.3553).abs() < 1e-4, "{lo}");
        assert!((hi - 0.6447).abs() < 1e-4, "{hi}");
    }
}
