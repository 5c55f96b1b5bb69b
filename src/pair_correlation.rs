//! The pair correlation g(r) of a state and its contact value, checked against the
//! Carnahan–Starling χ(φ) = (1 − φ/2)/(1 − φ)³ that the Enskog theory uses.
//!
//! g(r) = V/(N(N−1)) · (pairs per unit volume at distance r, counted once per pair, times 2):
//! with N(N−1) rather than N², independent uniform positions give exactly ⟨g⟩ = 1 in every bin.

use rayon::prelude::*;

use crate::state::{minimum_image, ParticleState};

/// Carnahan–Starling contact value of the hard-sphere pair correlation,
/// χ(φ) = (1 − φ/2)/(1 − φ)³ (Carnahan & Starling, J. Chem. Phys. 51, 635 (1969)).
pub fn carnahan_starling_chi(phi: f64) -> f64 {
    crate::theory::chi::chi(phi)
}

/// Failures of a g(r) computation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PairCorrelationError {
    /// r_max must be positive and at most L/2 (beyond that a pair has no unique distance).
    #[error("r_max {r_max} must lie in (0, L/2 = {half_box}]")]
    BadRange {
        /// Asked for.
        r_max: f64,
        /// L/2.
        half_box: f64,
    },
    /// At least one bin and two particles are needed.
    #[error("g(r) needs at least 2 particles and 1 bin (got {n} particles, {bins} bins)")]
    TooSmall {
        /// Particles.
        n: usize,
        /// Bins.
        bins: usize,
    },
}

/// A histogram estimate of g(r).
#[derive(Debug, Clone, PartialEq)]
pub struct PairCorrelation {
    /// Bin width, in d.
    pub dr: f64,
    /// Bin centres, in d.
    pub r: Vec<f64>,
    /// g at each bin.
    pub g: Vec<f64>,
    /// Pairs counted in each bin.
    pub pairs: Vec<u64>,
    /// The expected pair count of each bin for independent uniform positions (g = 1).
    pub ideal_pairs: Vec<f64>,
}

impl PairCorrelation {
    /// The contact value g(d⁺): a least-squares straight line through the bins whose centres lie
    /// in (1, 1 + `width`], evaluated at r = 1. A line, not the first bin alone: g falls steeply
    /// off contact, so the first bin's average sits below g(1⁺) by about half a bin's slope.
    /// None when fewer than two bins qualify.
    pub fn contact_value(&self, width: f64) -> Option<f64> {
        let pts: Vec<(f64, f64)> = self
            .r
            .iter()
            .zip(&self.g)
            .filter(|(r, _)| **r > 1.0 && **r <= 1.0 + width)
            .map(|(r, g)| (*r, *g))
            .collect();
        if pts.len() < 2 {
            return None;
        }
        let n = pts.len() as f64;
        let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let (mx, my) = (sx / n, sy / n);
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let slope = sxy / sxx;
        Some(my + slope * (1.0 - mx))
    }
}

/// g(r) on `bins` bins over [0, `r_max`]. A cell list (cells ≥ r_max) makes it O(N) when the box
/// holds at least 3 cells per side; otherwise all pairs are visited.
pub fn pair_correlation(
    state: &ParticleState,
    r_max: f64,
    bins: usize,
) -> Result<PairCorrelation, PairCorrelationError> {
    let n = state.n();
    let l = state.box_length;
    if n < 2 || bins == 0 {
        return Err(PairCorrelationError::TooSmall { n, bins });
    }
    if !(r_max > 0.0 && r_max <= 0.5 * l) {
        return Err(PairCorrelationError::BadRange {
            r_max,
            half_box: 0.5 * l,
        });
    }
    let dr = r_max / bins as f64;
    let r2max = r_max * r_max;
    let bin_of = |d2: f64| -> Option<usize> {
        (d2 < r2max).then(|| ((d2.sqrt() / dr) as usize).min(bins - 1))
    };
    let cells = (l / r_max).floor() as usize;
    let counts: Vec<u64> = if cells >= 3 {
        let h = l / cells as f64;
        let cell = |c: f64| ((c / h) as usize).min(cells - 1);
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); cells.pow(3)];
        for (i, x) in state.positions.iter().enumerate() {
            members[(cell(x.x) * cells + cell(x.y)) * cells + cell(x.z)].push(i as u32);
        }
        (0..cells.pow(3))
            .into_par_iter()
            .map(|c| {
                let mut hist = vec![0u64; bins];
                let (cx, cy, cz) = (c / (cells * cells), (c / cells) % cells, c % cells);
                for dx in [cells - 1, 0, 1] {
                    for dy in [cells - 1, 0, 1] {
                        for dz in [cells - 1, 0, 1] {
                            let o = (((cx + dx) % cells) * cells + (cy + dy) % cells) * cells
                                + (cz + dz) % cells;
                            for &i in &members[c] {
                                for &j in &members[o] {
                                    // Each unordered pair once: i < j.
                                    if i < j {
                                        let r = minimum_image(
                                            state.positions[i as usize]
                                                - state.positions[j as usize],
                                            l,
                                        );
                                        if let Some(b) = bin_of(r.length_squared()) {
                                            hist[b] += 1;
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
                hist
            })
            .reduce(
                || vec![0u64; bins],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            )
    } else {
        let mut hist = vec![0u64; bins];
        for i in 0..n {
            for j in (i + 1)..n {
                if let Some(b) = bin_of(state.separation(i, j).length_squared()) {
                    hist[b] += 1;
                }
            }
        }
        hist
    };
    let volume = l.powi(3);
    let pairs_total = n as f64 * (n as f64 - 1.0) / 2.0;
    let mut r = Vec::with_capacity(bins);
    let mut g = Vec::with_capacity(bins);
    let mut ideal_pairs = Vec::with_capacity(bins);
    for (b, &count) in counts.iter().enumerate() {
        let (r0, r1) = (b as f64 * dr, (b + 1) as f64 * dr);
        let shell = 4.0 / 3.0 * std::f64::consts::PI * (r1.powi(3) - r0.powi(3));
        let ideal = pairs_total * shell / volume;
        r.push(0.5 * (r0 + r1));
        g.push(count as f64 / ideal);
        ideal_pairs.push(ideal);
    }
    Ok(PairCorrelation {
        dr,
        r,
        g,
        pairs: counts,
        ideal_pairs,
    })
}
