//! The work list of a scan: every (e, φ, L/d, replica) with its seed, derived only from the scan
//! seed and the point (so shards, reruns and merges agree), and `--shard i/n` splitting it.

use crate::error::InputError;

/// The most replica runs one scan accepts (a typo guard: 10^6 runs is years of CPU).
pub const MAX_RUNS: usize = 1_000_000;

/// One replica run to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkItem {
    /// Restitution coefficient.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Box side L/d as given on the grid (the run rounds N and recomputes L so that φ is exact).
    pub l_over_d: f64,
    /// Replica index, 0-based.
    pub replica: usize,
    /// Seed of the replica's initial state.
    pub seed: u64,
}

/// The identity of a replica: exact bits of (e, φ, L/d) and the replica index.
pub type Key = (u64, u64, u64, usize);

impl WorkItem {
    /// This item's key (what resume and merge deduplicate by).
    pub fn key(&self) -> Key {
        key(self.e, self.phi, self.l_over_d, self.replica)
    }
}

/// The key of a replica.
pub fn key(e: f64, phi: f64, l_over_d: f64, replica: usize) -> Key {
    (e.to_bits(), phi.to_bits(), l_over_d.to_bits(), replica)
}

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of replica `replica` at (e, φ, L/d) in a scan with seed `scan_seed`: a SplitMix64
/// hash chain over the exact bits, so it depends on nothing else (not the grid, shard or order).
pub fn replica_seed(scan_seed: u64, e: f64, phi: f64, l_over_d: f64, replica: usize) -> u64 {
    let mut h = splitmix(scan_seed);
    for v in [
        e.to_bits(),
        phi.to_bits(),
        l_over_d.to_bits(),
        replica as u64,
    ] {
        h = splitmix(h ^ v);
    }
    h
}

/// A shard `i/n`: this process runs the items with index ≡ i (mod n), i in 0..n.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole list.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n` (0 ≤ i < n, as Slurm's array task ids 0..n−1).
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let bad = |m: String| InputError::new("--shard", m);
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| bad(format!("'{text}' is not i/n (e.g. 0/4)")))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{text}': shard index '{i}' is not a whole number")))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{text}': shard count '{n}' is not a whole number")))?;
        if n == 0 {
            return Err(bad(format!("'{text}': the shard count must be at least 1")));
        }
        if i >= n {
            return Err(bad(format!(
                "'{text}': the index must be below the count (0 ≤ i < n, 0-based)"
            )));
        }
        Ok(Shard { index: i, count: n })
    }
}

/// The full grid: every e × φ × L/d × replica, in that nesting order, with seeds.
pub fn work_list(
    es: &[f64],
    phis: &[f64],
    sizes: &[f64],
    replicas: usize,
    scan_seed: u64,
) -> Vec<WorkItem> {
    let mut v = Vec::with_capacity(es.len() * phis.len() * sizes.len() * replicas);
    for &e in es {
        for &phi in phis {
            for &l in sizes {
                for r in 0..replicas {
                    v.push(WorkItem {
                        e,
                        phi,
                        l_over_d: l,
                        replica: r,
                        seed: replica_seed(scan_seed, e, phi, l, r),
                    });
                }
            }
        }
    }
    v
}

/// The work list of points that each have their own sizes: `(e, φ, sizes)`, R replicas each.
pub fn work_list_points(
    points: &[(f64, f64, Vec<f64>)],
    replicas: usize,
    scan_seed: u64,
) -> Vec<WorkItem> {
    points
        .iter()
        .flat_map(|(e, phi, sizes)| work_list(&[*e], &[*phi], sizes, replicas, scan_seed))
        .collect()
}

/// The presets of the paper's figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Fig. 3: clusters at e = 0.25 and 0.4, φ = 0.05, 0.10, 0.15.
    PaperFig3,
    /// Fig. 4: vortices and clusters at e = 0.25, φ = 0.05, 0.10, 0.15.
    PaperFig4,
    /// Both figures in one scan: e = 0.25 (both modes, shared by the two figures) and e = 0.4
    /// (clusters), φ = 0.05, 0.10, 0.15.
    PaperFigs,
}

impl Preset {
    /// The points with their L/d grids: whole diameters from 0.8× the smallest to 1.2× the largest
    /// theory value (both Sonine variants; the modes the figure shows), at least 3.
    pub fn points(self) -> Vec<(f64, f64, Vec<f64>)> {
        use crate::theory::{evaluate, Sonine};
        let es: &[f64] = match self {
            Preset::PaperFig3 | Preset::PaperFigs => &[0.25, 0.4],
            Preset::PaperFig4 => &[0.25],
        };
        let mut out = Vec::new();
        for &e in es {
            let vortex = self.steering(e)[0];
            for phi in [0.05, 0.10, 0.15] {
                let mut ls = Vec::new();
                for s in [Sonine::Standard, Sonine::Modified] {
                    let c = evaluate(e, phi, s);
                    ls.extend(c.l_cluster);
                    if vortex {
                        ls.extend(c.l_vortex);
                    }
                }
                let lo = (0.8 * ls.iter().copied().fold(f64::INFINITY, f64::min))
                    .floor()
                    .max(3.0);
                let hi = (1.2 * ls.iter().copied().fold(0.0, f64::max))
                    .ceil()
                    .max(lo);
                let sizes = (lo as usize..=hi as usize).map(|l| l as f64).collect();
                out.push((e, phi, sizes));
            }
        }
        out
    }
}

impl Preset {
    /// The modes (`[vortex, cluster]`) the figures show at `e`: the ones whose brackets steer a
    /// bisection and set the grid's range.
    pub fn steering(self, e: f64) -> [bool; 2] {
        match self {
            Preset::PaperFig3 => [false, true],
            Preset::PaperFig4 => [true, true],
            Preset::PaperFigs => [e == 0.25, true],
        }
    }
}

/// The items of `shard`.
pub fn shard_of(items: Vec<WorkItem>, shard: Shard) -> Vec<WorkItem> {
    items
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % shard.count == shard.index)
        .map(|(_, w)| w)
        .collect()
}
