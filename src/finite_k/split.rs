//! C⊥(k, t) over the time origins split in two by how excited the shear modes are at the
//! origin (issue 26 item 5, candidate (c); docs/finite-k.md §3.4). Two splits, both against the
//! running mean of the same quantity over the samples so far (so no threshold is chosen):
//!
//! - **own**: a (mode, origin) pair is "small" when that mode's transverse energy at the origin,
//!   e_m = |j⊥(k_m, t₀)|²/(2N) per polarisation (1 at equipartition), is at or below the running
//!   mean of e over its |n|² group;
//! - **others**: every mode of group g at an origin is "small" when the mean e of the modes of
//!   the *other* groups at that origin is at or below its running mean (an eddy viscosity, the
//!   damping of one mode by the sea of the others, decays the "large" origins faster).
//!
//! Why it is a test: for a stationary Gaussian process in which mode m is uncorrelated with the
//! other modes, E[j_m(t) | every mode at t₀] = r(t)·j_m(t₀) (Gaussian regression), so
//! E[j_m(t)·j_m(t₀)* | A] = r(t)·E[|j_m(t₀)|² | A] for any event A decided at t₀: both halves of
//! either split have the C(t)/C(0) of the whole (the running mean also depends on earlier
//! samples; once it has settled it is a constant). What splits them (tests/all/finite_k_split.rs):
//! a damping rate that follows a slow variable outside the mode splits "own" (a mode's variance is
//! its noise over its rate, so the small-amplitude origins fall in the fast epochs and decay
//! faster); a damping that rises with the other modes' energy splits "others". A damping that
//! rises with the mode's own instantaneous amplitude was *not* separated by the own split in a
//! synthetic test (both halves 0.47 per unit time): a mode far above its mean relaxes back within
//! the fit window's start.

use super::fields::{ModeField, ModeSet};

/// The transverse energy per polarisation of one mode, |j⊥|²/(2N) (1 at equipartition).
pub fn perp_energy(f: &ModeField, n: usize) -> f64 {
    f.j_perp.iter().map(|z| z.norm_sqr()).sum::<f64>() / (2.0 * n as f64)
}

/// Which half each mode of one sample falls in, decided when the sample is taken.
#[derive(Debug, Clone, PartialEq)]
pub struct Flags {
    /// Per mode: its own energy at or below its group's running mean.
    pub own_small: Vec<bool>,
    /// Per group: the other groups' mean energy at or below its running mean (`None` with one
    /// group: there are no others).
    pub others_small: Vec<Option<bool>>,
}

/// The running means the flags are decided against.
#[derive(Debug, Clone)]
pub struct RunningMeans {
    set: ModeSet,
    n: usize,
    samples: u64,
    own: Vec<f64>,
    others: Vec<f64>,
}

impl RunningMeans {
    /// No samples yet, for the modes `set` of `n` particles.
    pub fn new(set: ModeSet, n: usize) -> Self {
        let groups = set.k2.len();
        Self {
            set,
            n,
            samples: 0,
            own: vec![0.0; groups],
            others: vec![0.0; groups],
        }
    }

    /// Add the sample `now` to the means (it counts in its own threshold: the first sample is
    /// "small" by definition), then flag its modes.
    pub fn flags(&mut self, now: &[ModeField]) -> Flags {
        let groups = self.set.k2.len();
        let e: Vec<f64> = now.iter().map(|f| perp_energy(f, self.n)).collect();
        let mut sum = vec![0.0; groups];
        for (m, &x) in e.iter().enumerate() {
            sum[self.set.group[m]] += x;
        }
        let count: Vec<f64> = (0..groups).map(|g| self.set.modes_in(g) as f64).collect();
        let (total, all) = (sum.iter().sum::<f64>(), count.iter().sum::<f64>());
        let others: Vec<Option<f64>> = (0..groups)
            .map(|g| (all > count[g]).then(|| (total - sum[g]) / (all - count[g])))
            .collect();
        self.samples += 1;
        let w = 1.0 / self.samples as f64;
        for g in 0..groups {
            self.own[g] += w * (sum[g] / count[g] - self.own[g]);
            if let Some(o) = others[g] {
                self.others[g] += w * (o - self.others[g]);
            }
        }
        Flags {
            own_small: e
                .iter()
                .enumerate()
                .map(|(m, &x)| x <= self.own[self.set.group[m]])
                .collect(),
            others_small: (0..groups)
                .map(|g| others[g].map(|o| o <= self.others[g]))
                .collect(),
        }
    }
}

/// C⊥(lag)/N over the origins of each half, and the share of (mode, origin) pairs in the small
/// half at lag 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Halves {
    /// Over the "small" origins.
    pub small: Vec<f64>,
    /// Over the "large" origins.
    pub large: Vec<f64>,
    /// The fraction of (mode, origin) pairs that were "small".
    pub small_fraction: f64,
}

/// Both splits of one |n|² group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSplit {
    /// Split by the mode's own energy.
    pub own: Halves,
    /// Split by the other groups' energy (`None` with one group).
    pub others: Option<Halves>,
}

/// Sums per group and lag: [own, others] × [small, large], with their (mode, origin) counts.
#[derive(Debug, Clone)]
pub struct SplitSums {
    sums: Vec<Vec<[[f64; 2]; 2]>>,
    counts: Vec<Vec<[[u64; 2]; 2]>>,
}

impl SplitSums {
    /// Zero sums for `groups` groups and lags 0..=`lags`.
    pub fn new(groups: usize, lags: usize) -> Self {
        Self {
            sums: vec![vec![[[0.0; 2]; 2]; lags + 1]; groups],
            counts: vec![vec![[[0; 2]; 2]; lags + 1]; groups],
        }
    }

    /// Add the product `perp` (the per-polarisation C⊥ product of mode `m` of group `g`) at
    /// `lag` to the halves its origin's `flags` name.
    pub fn add(&mut self, g: usize, m: usize, lag: usize, flags: &Flags, perp: f64) {
        let own = usize::from(!flags.own_small[m]);
        self.sums[g][lag][0][own] += perp;
        self.counts[g][lag][0][own] += 1;
        if let Some(small) = flags.others_small[g] {
            let half = usize::from(!small);
            self.sums[g][lag][1][half] += perp;
            self.counts[g][lag][1][half] += 1;
        }
    }

    /// The halves of every group on lags 0..`lags`, per particle and (mode, origin) pair; a half
    /// without a pair at some lag reads NaN there.
    pub fn halves(&self, n: usize, lags: usize) -> Vec<GroupSplit> {
        let half = |g: usize, which: usize| -> Option<Halves> {
            let c = &self.counts[g];
            let at0 = c[0][which][0] + c[0][which][1];
            (at0 > 0).then(|| {
                let mean = |h: usize| -> Vec<f64> {
                    (0..lags)
                        .map(|l| self.sums[g][l][which][h] / (n as f64 * c[l][which][h] as f64))
                        .collect()
                };
                Halves {
                    small: mean(0),
                    large: mean(1),
                    small_fraction: c[0][which][0] as f64 / at0 as f64,
                }
            })
        };
        (0..self.sums.len())
            .map(|g| GroupSplit {
                own: half(g, 0).unwrap_or(Halves {
                    small: vec![f64::NAN; lags],
                    large: vec![f64::NAN; lags],
                    small_fraction: f64::NAN,
                }),
                others: half(g, 1),
            })
            .collect()
    }
}

/// The equal-weight mean of several replicas' splits of one group (on the first `lags` lags);
/// `others` only where every replica has it.
pub fn mean_split(all: &[&GroupSplit], lags: usize) -> GroupSplit {
    let w = 1.0 / all.len() as f64;
    let mean = |get: &dyn Fn(&GroupSplit) -> Option<&Halves>| -> Option<Halves> {
        let hs: Option<Vec<&Halves>> = all.iter().map(|s| get(s)).collect();
        let hs = hs?;
        let avg = |f: &dyn Fn(&Halves) -> &Vec<f64>| -> Vec<f64> {
            (0..lags)
                .map(|l| w * hs.iter().map(|h| f(h)[l]).sum::<f64>())
                .collect()
        };
        Some(Halves {
            small: avg(&|h| &h.small),
            large: avg(&|h| &h.large),
            small_fraction: w * hs.iter().map(|h| h.small_fraction).sum::<f64>(),
        })
    };
    GroupSplit {
        own: mean(&|s| Some(&s.own)).expect("own is always present"),
        others: mean(&|s| s.others.as_ref()),
    }
}
