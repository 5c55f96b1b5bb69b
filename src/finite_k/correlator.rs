//! Time correlations of the mode densities over many time origins: every sample is an origin,
//! and each new sample is paired with the `lags` before it (a ring buffer), so a run of M samples
//! gives M − ℓ products at lag ℓ. Per |n|² group:
//!
//! - C⊥(k, ℓΔ) = ⟨j⊥(k, t + ℓΔ)·j⊥(k, t)*⟩ / 2, the transverse current per polarisation;
//! - C_ab(k, ℓΔ) = ⟨x_a(k, t + ℓΔ) x_b(k, t)*⟩ for x = (ρ, ε, i j∥), the longitudinal block.
//!
//! ⟨…⟩ is the mean over time origins and over the ±k pairs of the group. A pair's two members
//! give complex conjugate products, so their mean is the real part, which is what is kept; with
//! i j∥ in place of j∥ (continuity: ∂ρ/∂t = i|k| j∥) every entry of the block is real. All are
//! divided by N: in an elastic gas in equilibrium C⊥(k, 0) = C_{i j∥, i j∥}(k, 0) = T/m = 1 (w is
//! in thermal units), C_εε(k, 0) = 3/2 and C_ρρ(k, 0) = S(k), the static structure factor.

use super::fields::{ModeField, ModeSet};
use super::flux::{convective_increments, increments, FluxLags, FluxSample, FluxSums};
use super::split::{mean_split, Flags, GroupSplit, RunningMeans, SplitSums};

/// The longitudinal variables, in the order of the block's rows and columns.
pub const LONGITUDINAL: [&str; 3] = ["rho", "energy", "i_j_long"];

/// A 3×3 real matrix, row-major.
pub type Block = [[f64; 3]; 3];

/// The accumulating correlator of one replica.
#[derive(Debug, Clone)]
pub struct Correlator {
    set: ModeSet,
    n: usize,
    lags: usize,
    /// The last `lags + 1` samples with their split flags, newest at `(head − 1) mod len`.
    ring: Vec<(Vec<ModeField>, Flags)>,
    head: usize,
    filled: usize,
    perp: Vec<Vec<f64>>,
    long: Vec<Vec<Block>>,
    origins: Vec<u64>,
    /// The running means the origins are split against, and C⊥ over each half ([`super::split`]).
    means: RunningMeans,
    split: SplitSums,
    /// The flux split ([`super::flux`]) where samples come with a [`FluxSample`]: its sums, and
    /// the previous sample's.
    flux: Option<FluxSums>,
    last_flux: Option<FluxSample>,
    /// The previous sample's convective rates (`[cutoff][mode]`), where the set asks for them.
    last_convective: Option<Vec<Vec<[rustfft::num_complex::Complex64; 3]>>>,
}

/// The longitudinal variables of one mode: (ρ, ε, i j∥).
fn longitudinal(f: &ModeField) -> [rustfft::num_complex::Complex64; 3] {
    let i = rustfft::num_complex::Complex64::new(0.0, 1.0);
    [f.rho, f.energy, i * f.j_long]
}

impl Correlator {
    /// An empty correlator for the modes `set` of a state of `n` particles, lags 0..=`lags`.
    pub fn new(set: ModeSet, n: usize, lags: usize) -> Self {
        let groups = set.k2.len();
        Self {
            means: RunningMeans::new(set.clone(), n),
            split: SplitSums::new(groups, lags),
            set,
            n,
            lags,
            ring: Vec::with_capacity(lags + 1),
            head: 0,
            filled: 0,
            perp: vec![vec![0.0; lags + 1]; groups],
            long: vec![vec![[[0.0; 3]; 3]; lags + 1]; groups],
            origins: vec![0; lags + 1],
            flux: None,
            last_flux: None,
            last_convective: None,
        }
    }

    /// The modes measured.
    pub fn set(&self) -> &ModeSet {
        &self.set
    }

    /// Add the sample `now` (the densities of every mode of the set, equally spaced in time
    /// after the previous one) and its products with the samples before it.
    pub fn push(&mut self, now: Vec<ModeField>) {
        self.push_with_flux(now, None);
    }

    /// [`Correlator::push`], and where `flux` is given (at every sample of a run, or never) the
    /// flux split of the interval from the previous sample ([`super::flux`]).
    pub fn push_with_flux(&mut self, now: Vec<ModeField>, flux: Option<FluxSample>) {
        assert_eq!(now.len(), self.set.modes.len(), "one field per mode");
        let len = self.lags + 1;
        let flags = self.means.flags(&now);
        if self.ring.len() < len {
            self.ring.push((now, flags));
        } else {
            self.ring[self.head] = (now, flags);
        }
        let newest = self.head;
        self.head = (self.head + 1) % len;
        self.filled = (self.filled + 1).min(len);
        let now = &self.ring[newest].0;
        for lag in 0..self.filled {
            let (then, flags) = &self.ring[(newest + len - lag) % len];
            self.origins[lag] += 1;
            for (m, (a, b)) in now.iter().zip(then).enumerate() {
                let g = self.set.group[m];
                let perp: f64 = (0..3).map(|c| (a.j_perp[c] * b.j_perp[c].conj()).re).sum();
                self.perp[g][lag] += 0.5 * perp;
                // The origin is `then`: its flags say which half the product belongs to.
                self.split.add(g, m, lag, flags, 0.5 * perp);
                let (xa, xb) = (longitudinal(a), longitudinal(b));
                for (r, xr) in xa.iter().enumerate() {
                    for (c, xc) in xb.iter().enumerate() {
                        self.long[g][lag][r][c] += (xr * xc.conj()).re;
                    }
                }
            }
        }
        if let Some(q) = flux {
            self.add_flux(newest, q);
        }
    }

    /// The interval from the previous sample to the newest (at ring slot `newest`, whose flux
    /// sample is `q`), correlated with every origin up to `lags` intervals back.
    fn add_flux(&mut self, newest: usize, q: FluxSample) {
        let len = self.lags + 1;
        let groups = self.set.k2.len();
        let (set, lags) = (&self.set, self.lags);
        let sums = self.flux.get_or_insert_with(|| match set.convective() {
            Some(c) => FluxSums::with_convective(groups, lags, c, &set.group),
            None => FluxSums::new(groups, lags),
        });
        let conv = set
            .convective()
            .map(|c| c.rates(&self.ring[newest].0, &q.stress, self.n));
        if let Some(p) = &self.last_flux {
            let prev = (newest + len - 1) % len;
            let mut parts: Vec<Vec<[rustfft::num_complex::Complex64; 3]>> =
                increments((&self.ring[prev].0, p), (&self.ring[newest].0, &q))
                    .into_iter()
                    .map(|a| a.to_vec())
                    .collect();
            if let (Some(a), Some(b)) = (&self.last_convective, &conv) {
                let extra = convective_increments((a, p), (b, &q));
                for (part, x) in parts.iter_mut().zip(extra) {
                    part.extend(x);
                }
            }
            for lag in 0..self.filled - 1 {
                let origin = &self.ring[(prev + len - lag) % len].0;
                sums.count(lag);
                for (m, part) in parts.iter().enumerate() {
                    sums.add(self.set.group[m], lag, part, &origin[m].j_perp);
                }
            }
        }
        self.last_flux = Some(q);
        self.last_convective = conv;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> u64 {
        self.origins[0]
    }

    /// The correlations so far, normalised (per particle, per mode, per origin); lags without
    /// an origin yet are left out.
    pub fn correlations(&self) -> Correlations {
        let lags = self.origins.iter().take_while(|&&o| o > 0).count();
        let groups = self.set.k2.len();
        let norm = |g: usize, lag: usize| {
            1.0 / (self.n as f64 * self.set.modes_in(g) as f64 * self.origins[lag] as f64)
        };
        Correlations {
            k2: self.set.k2.clone(),
            modes: (0..groups).map(|g| self.set.modes_in(g)).collect(),
            origins: self.origins[..lags].to_vec(),
            perp: (0..groups)
                .map(|g| (0..lags).map(|l| self.perp[g][l] * norm(g, l)).collect())
                .collect(),
            long: (0..groups)
                .map(|g| {
                    (0..lags)
                        .map(|l| self.long[g][l].map(|row| row.map(|x| x * norm(g, l))))
                        .collect()
                })
                .collect(),
            split: self.split.halves(self.n, lags),
            flux: self.flux.as_ref().map(|f| {
                let modes: Vec<usize> = (0..groups).map(|g| self.set.modes_in(g)).collect();
                f.normalised(self.n, &modes)
            }),
        }
    }
}

/// Normalised correlations of one replica (or the mean of several), per |n|² group, lag
/// 0, 1, … in units of the sampling interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Correlations {
    /// |n|² of each group.
    pub k2: Vec<i64>,
    /// ±k pairs in each group.
    pub modes: Vec<usize>,
    /// Time origins at each lag.
    pub origins: Vec<u64>,
    /// C⊥(k, lag)/N per group.
    pub perp: Vec<Vec<f64>>,
    /// The longitudinal block C_ab(k, lag)/N per group (a, b over [`LONGITUDINAL`]).
    pub long: Vec<Vec<Block>>,
    /// C⊥ per group over the origins split by the shear modes' energy ([`super::split`]).
    pub split: Vec<GroupSplit>,
    /// The flux correlations F_X(ℓ) per group ([`super::flux`]), where they were taken.
    pub flux: Option<Vec<FluxLags>>,
}

impl Correlations {
    /// The mean of several replicas' correlations (equal weights), on the lags all of them
    /// have; `None` for none, or for correlations of different modes.
    pub fn mean(all: &[Correlations]) -> Option<Correlations> {
        let first = all.first()?;
        if all.iter().any(|c| c.k2 != first.k2) {
            return None;
        }
        let lags = all.iter().map(|c| c.origins.len()).min()?;
        let w = 1.0 / all.len() as f64;
        let groups = first.k2.len();
        let mut out = Correlations {
            k2: first.k2.clone(),
            modes: first.modes.clone(),
            origins: vec![0; lags],
            perp: vec![vec![0.0; lags]; groups],
            long: vec![vec![[[0.0; 3]; 3]; lags]; groups],
            split: (0..groups)
                .map(|g| mean_split(&all.iter().map(|c| &c.split[g]).collect::<Vec<_>>(), lags))
                .collect(),
            flux: all
                .iter()
                .map(|c| c.flux.as_ref())
                .collect::<Option<Vec<_>>>()
                .map(|f| {
                    let flags = f.iter().flat_map(|g| g.iter().map(FluxLags::lags)).min();
                    let lags = flags.unwrap_or(0);
                    (0..groups)
                        .map(|g| FluxLags::mean(&f.iter().map(|c| &c[g]).collect::<Vec<_>>(), lags))
                        .collect()
                }),
        };
        for c in all {
            for l in 0..lags {
                out.origins[l] += c.origins[l];
                for g in 0..groups {
                    out.perp[g][l] += w * c.perp[g][l];
                    for r in 0..3 {
                        for s in 0..3 {
                            out.long[g][l][r][s] += w * c.long[g][l][r][s];
                        }
                    }
                }
            }
        }
        Some(out)
    }
}
