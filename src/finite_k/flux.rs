//! The shear mode's decay split into its streaming (kinetic) and collisional (impulse-transfer)
//! parts (issue 26 item 5, candidate (f); docs/finite-k.md §3.5).
//!
//! Between two samples p → q the transverse current j⊥(k) = Σ w e^{ik·x} (w = u/√T, T the
//! state's temperature) changes by exactly
//!
//!   Δj = Δj_coll + Δj_kin + Δj_ζ,
//!
//! - Δj_coll = Σ over the collisions in (p, q] of Δv_i (e^{ik·x_i} − e^{ik·x_j}), summed by the
//!   engine at each collision instant (`edmd::collision::ImpulseTransfer`, in the velocity
//!   units at q) and divided by √T_q: the impulse carried across the contact distance;
//! - Δj_ζ = j(p)(√(T_p/T_q) − 1): the normalisation by the falling temperature, the +ζ/2 of the
//!   rescaled variables (docs/finite-k.md §2), exact from the two samples' T (a rescaling of every
//!   velocity changes neither w nor the current in w's units);
//! - Δj_kin = Δj − Δj_coll − Δj_ζ: the streaming of the particles between collisions (and the
//!   round-off of the rescalings' mean-velocity removal).
//!
//! A second, independent estimate of the streaming part: the trapezoid of the kinetic-stress rate
//! P(k) = i Σ w (k·w) e^{ik·x} (`fields::kinetic_stress_rate`, per unit of the rescaled time τ),
//! Δj_stress = ½Δτ[P(p)√(T_p/T_q) + P(q)], whose error is that of a trapezoid over a quarter of a
//! collision time (unbiased on average for the collision jumps, which fall anywhere in the
//! interval) — it does not use the engine's sums at all.
//!
//! Correlated with the current at every earlier origin, F_X(ℓ) = ⟨Δj_X(t₀ + ℓΔ → t₀ + (ℓ+1)Δ)·
//! j⊥(t₀)*⟩/2 (per polarisation, per particle, the real part as C⊥): the four flux correlations
//! sum to C⊥(ℓ+1) − C⊥(ℓ), so over any window of lags the decay rate splits exactly into
//! [`part_rates`]: Γ_X = −Σ_ℓ F_X(ℓ) / (Δ Σ_ℓ ½[C⊥(ℓ) + C⊥(ℓ+1)]).
//!
//! Where the mode set carries the resolved modes' convective stress (`super::convective`), one
//! more part per cutoff follows the four: the trapezoid of the convective streaming rate,
//! Δj_conv = ½Δτ[P^conv(p)√(T_p/T_q) + P^conv(q)] (the stress trapezoid's rule, P^conv being
//! quadratic in w as P is), a part *of* the streaming one: the thermal remainder is Δj_kin −
//! Δj_conv (docs/finite-k.md §3.6).

use rustfft::num_complex::Complex64;

use super::convective::Convective;
use super::fields::ModeField;

/// What the flux split needs of one sample besides its fields.
#[derive(Debug, Clone, PartialEq)]
pub struct FluxSample {
    /// Per mode the transverse collisional change of the current since the previous sample, in
    /// w's units at this sample (the engine's sum over √T of this state); unused at the first
    /// sample.
    pub collisional: Vec<[Complex64; 3]>,
    /// Per mode the transverse kinetic-stress rate P⊥(k) at this sample.
    pub stress: Vec<[Complex64; 3]>,
    /// ln T (physical) of this sample.
    pub ln_temperature: f64,
    /// The rescaled time τ of this sample.
    pub tau: f64,
}

/// The parts of one interval's change, per mode: [kinetic, collisional, ζ, kinetic by the
/// stress].
pub type Increments = Vec<[[Complex64; 3]; PARTS]>;

/// How many parts: kinetic (remainder), collisional, ζ, kinetic (stress trapezoid).
pub const PARTS: usize = 4;

/// The names of the parts, in their order (the keys of transport.json's `flux_split`).
pub const PART_NAMES: [&str; PARTS] = ["kinetic", "collisional", "zeta", "kinetic_stress"];

/// The parts of the change of every mode's transverse current from sample `p` to sample `q`
/// (module documentation).
pub fn increments(p: (&[ModeField], &FluxSample), q: (&[ModeField], &FluxSample)) -> Increments {
    let ratio = (0.5 * (p.1.ln_temperature - q.1.ln_temperature)).exp();
    let dtau = q.1.tau - p.1.tau;
    (0..q.0.len())
        .map(|m| {
            let (jp, jq) = (&p.0[m].j_perp, &q.0[m].j_perp);
            let mut out = [[Complex64::new(0.0, 0.0); 3]; PARTS];
            for a in 0..3 {
                let coll = q.1.collisional[m][a];
                let zeta = jp[a] * (ratio - 1.0);
                out[0][a] = jq[a] - jp[a] - coll - zeta;
                out[1][a] = coll;
                out[2][a] = zeta;
                out[3][a] = 0.5 * dtau * (p.1.stress[m][a] * ratio + q.1.stress[m][a]);
            }
            out
        })
        .collect()
}

/// The convective parts of the same interval: per mode, per cutoff of `conv`, the trapezoid
/// ½Δτ[P^conv(p)√(T_p/T_q) + P^conv(q)] of the convective rates `p.0`, `q.0`
/// ([`Convective::rates`], `[cutoff][mode]`) of the two samples.
pub fn convective_increments(
    p: (&[Vec<[Complex64; 3]>], &FluxSample),
    q: (&[Vec<[Complex64; 3]>], &FluxSample),
) -> Vec<Vec<[Complex64; 3]>> {
    let ratio = (0.5 * (p.1.ln_temperature - q.1.ln_temperature)).exp();
    let dtau = q.1.tau - p.1.tau;
    let modes = q.0.first().map_or(0, Vec::len);
    (0..modes)
        .map(|m| {
            p.0.iter()
                .zip(q.0)
                .map(|(a, b)| [0, 1, 2].map(|x| 0.5 * dtau * (a[m][x] * ratio + b[m][x])))
                .collect()
        })
        .collect()
}

/// The per-polarisation product ½ Re Σ_a x_a·y_a* of a part with an origin's current.
pub fn product(x: &[Complex64; 3], origin: &[Complex64; 3]) -> f64 {
    0.5 * (0..3).map(|a| (x[a] * origin[a].conj()).re).sum::<f64>()
}

/// F_X(ℓ) per group: the sums, and the normalised correlations.
#[derive(Debug, Clone)]
pub struct FluxSums {
    /// [group][lag][part]: the [`PARTS`] parts, then one convective part per cutoff.
    sums: Vec<Vec<Vec<f64>>>,
    /// Origins at each lag.
    origins: Vec<u64>,
    /// The convective cutoffs (|n|²) and, per group, the mean ordered pairs per mode at each.
    cutoffs: Vec<i64>,
    pairs: Vec<Vec<f64>>,
}

impl FluxSums {
    /// Zero sums for `groups` groups and lags 0..`lags` (lag ℓ: the interval from ℓ to ℓ + 1).
    pub fn new(groups: usize, lags: usize) -> Self {
        Self {
            sums: vec![vec![vec![0.0; PARTS]; lags]; groups],
            origins: vec![0; lags],
            cutoffs: Vec::new(),
            pairs: vec![Vec::new(); groups],
        }
    }

    /// Zero sums with the convective parts of `conv` too; `group` is each mode's group.
    pub fn with_convective(groups: usize, lags: usize, conv: &Convective, group: &[usize]) -> Self {
        let cutoffs = conv.cutoffs().to_vec();
        let pairs = (0..groups)
            .map(|g| {
                let members: Vec<usize> = (0..group.len()).filter(|&m| group[m] == g).collect();
                cutoffs
                    .iter()
                    .map(|&c| {
                        let total: usize = members.iter().map(|&m| conv.pairs(m, c)).sum();
                        total as f64 / members.len().max(1) as f64
                    })
                    .collect()
            })
            .collect();
        Self {
            sums: vec![vec![vec![0.0; PARTS + cutoffs.len()]; lags]; groups],
            origins: vec![0; lags],
            cutoffs,
            pairs,
        }
    }

    /// Lags held.
    pub fn lags(&self) -> usize {
        self.origins.len()
    }

    /// Count one more origin at `lag`.
    pub fn count(&mut self, lag: usize) {
        self.origins[lag] += 1;
    }

    /// Add the products of mode `m` (group `g`) at `lag`.
    pub fn add(&mut self, g: usize, lag: usize, parts: &[[Complex64; 3]], origin: &[Complex64; 3]) {
        for (s, x) in self.sums[g][lag].iter_mut().zip(parts) {
            *s += product(x, origin);
        }
    }

    /// F_X(ℓ)/N per group on lags 0..`lags` (those with an origin), per mode and origin.
    pub fn normalised(&self, n: usize, modes: &[usize]) -> Vec<FluxLags> {
        let lags = self.origins.iter().take_while(|&&o| o > 0).count();
        (0..self.sums.len())
            .map(|g| {
                let norm = |l: usize| 1.0 / (n as f64 * modes[g] as f64 * self.origins[l] as f64);
                FluxLags {
                    parts: (0..PARTS + self.cutoffs.len())
                        .map(|x| (0..lags).map(|l| self.sums[g][l][x] * norm(l)).collect())
                        .collect(),
                    cutoffs: self.cutoffs.clone(),
                    pairs: self.pairs[g].clone(),
                    particles: n,
                }
            })
            .collect()
    }
}

/// The flux correlations of one group: `parts[X][ℓ]` = F_X(ℓ)/N, X over [`PART_NAMES`].
#[derive(Debug, Clone, PartialEq)]
pub struct FluxLags {
    /// Per part, per lag: the [`PARTS`] parts, then the convective part of each cutoff.
    pub parts: Vec<Vec<f64>>,
    /// The convective parts' cutoffs |n|² ≤ C (empty without them).
    pub cutoffs: Vec<i64>,
    /// The ordered pairs (q, k − q) per mode of the group within each cutoff.
    pub pairs: Vec<f64>,
    /// N of the state.
    pub particles: usize,
}

impl FluxLags {
    /// The equal-weight mean of several replicas' (on the first `lags` lags).
    pub fn mean(all: &[&FluxLags], lags: usize) -> FluxLags {
        let w = 1.0 / all.len() as f64;
        let width = all.iter().map(|f| f.parts.len()).min().unwrap_or(0);
        let first = all.first();
        FluxLags {
            parts: (0..width)
                .map(|x| {
                    (0..lags)
                        .map(|l| w * all.iter().map(|f| f.parts[x][l]).sum::<f64>())
                        .collect()
                })
                .collect(),
            cutoffs: first.map_or_else(Vec::new, |f| f.cutoffs.clone()),
            pairs: first.map_or_else(Vec::new, |f| f.pairs.clone()),
            particles: first.map_or(0, |f| f.particles),
        }
    }

    /// Lags held.
    pub fn lags(&self) -> usize {
        self.parts.first().map_or(0, Vec::len)
    }
}

/// The decay rates of the parts over the lags `[from, to)` (intervals ℓ → ℓ + 1) of C⊥ `perp`
/// sampled every `dt`: Γ_X = −Σ F_X / (dt Σ ½[C(ℓ) + C(ℓ+1)]) per unit of `dt`, in
/// [`PART_NAMES`]' order. `None` where the window is empty or beyond the lags held.
pub fn part_rates(
    dt: f64,
    perp: &[f64],
    flux: &FluxLags,
    from: usize,
    to: usize,
) -> Option<[f64; PARTS]> {
    let all = all_part_rates(dt, perp, flux, from, to)?;
    Some(std::array::from_fn(|x| all[x]))
}

/// [`part_rates`] of every part held: the [`PARTS`] parts, then the convective part of each of
/// `flux.cutoffs`.
pub fn all_part_rates(
    dt: f64,
    perp: &[f64],
    flux: &FluxLags,
    from: usize,
    to: usize,
) -> Option<Vec<f64>> {
    if to <= from || to > flux.lags() || to >= perp.len() {
        return None;
    }
    let area: f64 = (from..to).map(|l| 0.5 * (perp[l] + perp[l + 1]) * dt).sum();
    if area.is_nan() || area <= 0.0 {
        return None;
    }
    Some(
        flux.parts
            .iter()
            .map(|p| -(from..to).map(|l| p[l]).sum::<f64>() / area)
            .collect(),
    )
}
