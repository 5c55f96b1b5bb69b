//! The convective (Reynolds) stress of the resolved modes, the fifth part of the flux split
//! (issue 26 item 5, candidate (g); docs/finite-k.md §3.6).
//!
//! The streaming part of the shear decay (`super::flux`) is the divergence of the kinetic stress
//! Π_ab(k) = Σ_i w_a w_b e^{ik·x_i}. Part of it is the stress that the coarse-grained flow of the
//! box's own modes carries, n u_a u_b; the rest is thermal (the particles' velocities about that
//! flow, and the flow of the modes not resolved). With the resolved current
//! j_res(r) = (1/V) Σ_{q∈S} j(q) e^{−iq·r} (S: every q = 2πn/L with 1 ≤ |n|² ≤ C, both signs,
//! j(−q) = j(q)*) and u = j_res/n̄ to leading order in the density fluctuation, the Fourier
//! component at k of n̄ u_a u_b is
//!
//!   Π^conv_ab(k) = (1/N) Σ_{q ∈ S, k−q ∈ S} j_a(q) j_b(k − q),
//!
//! and its streaming rate, the convective part of dj(k)/dτ, is
//!
//!   P^conv(k) = i Σ_b k_b Π^conv_·b(k) = (i/N) Σ_q j(q) (k·j(k − q)),  projected ⊥ k.
//!
//! What the approximation drops: the local density, n u u = (j j/n̄)(1 − δn/n̄ + …), so terms of
//! order j j δn/n̄² (three resolved fields); and every mode outside S, whose stress stays in the
//! thermal remainder.
//!
//! The self terms. j(q) j(k − q) = Σ_{i,l} w_i w_l e^{iq·x_i + i(k−q)·x_l}, and its i = l terms are
//! Σ_i w_i w_i e^{ik·x_i} = Π(k), the whole kinetic stress, for every pair: the sum holds
//! (pairs/N)·Π(k) of shot noise whatever the flow. At equipartition ⟨|j(q)|²⟩ = N T is all self
//! term (velocities of distinct particles uncorrelated), so a mode's flow is its distinct-particle
//! part. The convective part reported is therefore that of the distinct particles,
//! P^conv − (pairs/N)·P(k) ([`Convective::rates`]); [`Convective::rates_with_self`] is the plain
//! sum. In an equilibrium gas it vanishes at equal times and is of the order of the resolved
//! pairs' mode coupling, O(pairs/N) (tests/all/finite_k_convective.rs); in the cooling state it
//! measures the flow of the excited modes.
//!
//! The pairs are found once per mode set ([`Convective::new`]) for every cutoff C asked for: a
//! pair (q, k − q) belongs to every cutoff at or above max(|q|², |k − q|²), so the rates of all
//! cutoffs come from one pass over the pairs. [`naive_convective_rate`] is the slow control: the
//! resolved flow on a real-space grid from the particles by sin and cos, n̄ u u there, and its
//! Fourier sum at k.

use std::collections::HashMap;

use rustfft::num_complex::Complex64;

use super::fields::{transverse, ModeField, ModeSet};
use crate::spectra::modes::{norm2, Mode};
use crate::state::ParticleState;

/// One pair (q, k − q) of mode `m`'s sum: where each field is found, and the cutoff it needs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pair {
    /// Index of ±q among the set's modes, and whether it is −(that mode) (then j(q) = j*).
    q: (usize, bool),
    /// … of k − q.
    rest: (usize, bool),
    /// max(|q|², |k − q|²): the smallest cutoff that holds the pair.
    level: i64,
}

/// The convective parts of one mode set in a box of side `box_length`, for each cutoff of
/// `cutoffs`.
#[derive(Debug, Clone, PartialEq)]
pub struct Convective {
    box_length: f64,
    cutoffs: Vec<i64>,
    /// Per mode of the set, its pairs.
    pairs: Vec<Vec<Pair>>,
    modes: Vec<Mode>,
}

impl Convective {
    /// The pairs of every mode of `set` whose both members have |n|² ≤ the largest cutoff.
    /// `Err` (the reason) for a cutoff outside 1..=the set's largest |n|².
    pub fn new(set: &ModeSet, box_length: f64, cutoffs: &[i64]) -> Result<Self, String> {
        let top = *set.k2.last().unwrap_or(&0);
        if let Some(c) = cutoffs.iter().find(|&&c| !(1..=top).contains(&c)) {
            return Err(format!(
                "cutoff |n|^2 <= {c} is outside the measured shells 1..={top}"
            ));
        }
        let at: HashMap<Mode, usize> = set.modes.iter().enumerate().map(|(i, &m)| (m, i)).collect();
        // A wave vector of S as (index, conjugated), or None outside the measured modes.
        let find = |n: Mode| -> Option<(usize, bool)> {
            at.get(&n)
                .map(|&i| (i, false))
                .or_else(|| at.get(&n.map(|c| -c)).map(|&i| (i, true)))
        };
        let max = cutoffs.iter().copied().max().unwrap_or(0);
        let pairs = set
            .modes
            .iter()
            .map(|&k| {
                let mut out = Vec::new();
                for &m in &set.modes {
                    for q in [m, m.map(|c| -c)] {
                        let rest = [k[0] - q[0], k[1] - q[1], k[2] - q[2]];
                        let level = norm2(q).max(norm2(rest));
                        if norm2(rest) == 0 || level > max {
                            continue;
                        }
                        if let (Some(a), Some(b)) = (find(q), find(rest)) {
                            out.push(Pair {
                                q: a,
                                rest: b,
                                level,
                            });
                        }
                    }
                }
                out
            })
            .collect();
        Ok(Self {
            box_length,
            cutoffs: cutoffs.to_vec(),
            pairs,
            modes: set.modes.clone(),
        })
    }

    /// The cutoffs, in the order of [`Convective::rates`]' rows.
    pub fn cutoffs(&self) -> &[i64] {
        &self.cutoffs
    }

    /// The ordered pairs (q, k − q) of mode `m` within cutoff `c`.
    pub fn pairs(&self, m: usize, c: i64) -> usize {
        self.pairs[m].iter().filter(|p| p.level <= c).count()
    }

    /// The convective rates of the distinct particles, `[cutoff][mode]`: [`Convective::rates_with_self`]
    /// less each pair's self term, (pairs/N)·P⊥(k) with `stress` the kinetic-stress rate P⊥ of
    /// each mode (`fields::kinetic_stress_rate`) — the part that measures the flow (module
    /// documentation).
    pub fn rates(
        &self,
        f: &[ModeField],
        stress: &[[Complex64; 3]],
        n: usize,
    ) -> Vec<Vec<[Complex64; 3]>> {
        let mut out = self.rates_with_self(f, n);
        for (row, &c) in out.iter_mut().zip(&self.cutoffs) {
            for (m, r) in row.iter_mut().enumerate() {
                let w = self.pairs(m, c) as f64 / n as f64;
                for a in 0..3 {
                    r[a] -= stress[m][a] * w;
                }
            }
        }
        out
    }

    /// P^conv⊥(k) of every mode (module documentation) for every cutoff: `[cutoff][mode]`, from
    /// the fields `f` of the set's modes in a state of `n` particles (w's units, as `f`), the
    /// self terms included.
    pub fn rates_with_self(&self, f: &[ModeField], n: usize) -> Vec<Vec<[Complex64; 3]>> {
        let base = 2.0 * std::f64::consts::PI / self.box_length;
        let full: Vec<[Complex64; 3]> = f
            .iter()
            .zip(&self.modes)
            .map(|(x, &m)| current(m, x))
            .collect();
        let get = |(i, conj): (usize, bool)| {
            if conj {
                full[i].map(|z| z.conj())
            } else {
                full[i]
            }
        };
        let mut out =
            vec![vec![[Complex64::new(0.0, 0.0); 3]; self.modes.len()]; self.cutoffs.len()];
        for (m, pairs) in self.pairs.iter().enumerate() {
            let k = self.modes[m].map(|c| c as f64 * base);
            for p in pairs {
                let (jq, jr) = (get(p.q), get(p.rest));
                let kj: Complex64 = (0..3).map(|b| jr[b] * k[b]).sum();
                let term = [0, 1, 2].map(|a| jq[a] * kj);
                for (row, &c) in out.iter_mut().zip(&self.cutoffs) {
                    if p.level <= c {
                        for a in 0..3 {
                            row[m][a] += term[a];
                        }
                    }
                }
            }
        }
        let scale = Complex64::new(0.0, 1.0 / n as f64);
        for row in &mut out {
            for (m, r) in row.iter_mut().enumerate() {
                *r = transverse(self.modes[m], r.map(|z| z * scale));
            }
        }
        out
    }
}

/// The measured current correlations the mode-coupling expectation is built from, per |n|²
/// group of the set and lag: C⊥ and C∥ = C_{i j∥, i j∥} per particle (`correlator`).
pub struct MeasuredModes<'a> {
    /// C⊥(|n|², ℓ) per group.
    pub perp: &'a [Vec<f64>],
    /// C∥(|n|², ℓ) per group.
    pub long: &'a [Vec<f64>],
    /// The |n|² of each group.
    pub k2: &'a [i64],
}

impl Convective {
    /// The convective part's rate that Gaussian mode coupling of the resolved modes gives, per
    /// cpp, for group `g` (its modes' mean) at cutoff `c`, over the window of lags [`from`, `to`)
    /// sampled every `dt` cpp, in a state of `n` particles with `omega` cpp per unit time.
    ///
    /// The distinct-particle convective rate correlated with itself factorises, for Gaussian
    /// modes, into pairs of the measured current correlations G_ab(q, t) = (δ_ab − q̂_a q̂_b)
    /// C⊥(q, t) + q̂_a q̂_b C∥(q, t):
    ///   K(t) = ½ Σ_{(q, r = k − q)} [tr(P⊥ G(q)) (k·G(r)·k) + (G(q)k)·P⊥(G(r)k)]
    /// (P⊥ the projector ⊥ k; the ½ per polarisation), the memory M = K/(N C⊥(k, 0)), whose flux
    /// is f(t) = −∫₀ᵗ M(t − s) C⊥(k, s) ds, and the rate over the window −∫f/∫C⊥, as the
    /// measured parts are. The leading order of mode-coupling theory (the convective nonlinearity
    /// at second order; the kinetic stress's own correlation with the pairs is zero at equal
    /// times for the distinct particles): in an equilibrium gas it is the expectation of the
    /// measured convective part. `None` where a lag or a group is missing.
    #[allow(
        clippy::too_many_arguments,
        reason = "the geometry, the measured correlations and the window are all inputs of one formula"
    )]
    pub fn mode_coupling_rate(
        &self,
        group_modes: &[usize],
        c: i64,
        measured: &MeasuredModes<'_>,
        k_group: usize,
        n: usize,
        dt: f64,
        omega: f64,
        window: (usize, usize),
    ) -> Option<f64> {
        let (from, to) = window;
        let base = 2.0 * std::f64::consts::PI / self.box_length;
        let perp_k = measured.perp.get(k_group)?;
        if to <= from || to >= perp_k.len() {
            return None;
        }
        let group_of = |m: Mode| measured.k2.iter().position(|&x| x == norm2(m));
        let lags = to + 1;
        let mut kernel = vec![0.0; lags];
        for &m in group_modes {
            let k = self.modes[m].map(|x| x as f64 * base);
            let k2: f64 = k.iter().map(|x| x * x).sum();
            let proj = |a: usize, b: usize| f64::from(u8::from(a == b)) - k[a] * k[b] / k2;
            for p in self.pairs[m].iter().filter(|p| p.level <= c) {
                let (q, r) = (self.modes[p.q.0], self.modes[p.rest.0]);
                let (gq, gr) = (group_of(q)?, group_of(r)?);
                for (l, kl) in kernel.iter_mut().enumerate() {
                    let g = |v: Mode, gi: usize| -> [[f64; 3]; 3] {
                        let (cp, cl) = (measured.perp[gi][l], measured.long[gi][l]);
                        let n2 = norm2(v) as f64;
                        std::array::from_fn(|a| {
                            std::array::from_fn(|b| {
                                let qq = v[a] as f64 * v[b] as f64 / n2;
                                f64::from(u8::from(a == b)) * cp + qq * (cl - cp)
                            })
                        })
                    };
                    let (a_, b_) = (g(q, gq), g(r, gr));
                    let tr: f64 = (0..3)
                        .flat_map(|a| (0..3).map(move |b| (a, b)))
                        .map(|(a, b)| proj(a, b) * a_[a][b])
                        .sum();
                    let kgk: f64 = (0..3)
                        .flat_map(|a| (0..3).map(move |b| (a, b)))
                        .map(|(a, b)| k[a] * b_[a][b] * k[b])
                        .sum();
                    let gqk: [f64; 3] =
                        std::array::from_fn(|a| (0..3).map(|b| a_[a][b] * k[b]).sum());
                    let grk: [f64; 3] =
                        std::array::from_fn(|a| (0..3).map(|b| b_[a][b] * k[b]).sum());
                    let cross: f64 = (0..3)
                        .flat_map(|a| (0..3).map(move |b| (a, b)))
                        .map(|(a, b)| gqk[a] * proj(a, b) * grk[b])
                        .sum();
                    *kl += 0.5 * (tr * kgk + cross);
                }
            }
        }
        // Per unit time², per mode of the group, over N C⊥(k, 0); then per cpp².
        let scale = 1.0 / (group_modes.len() as f64 * n as f64 * perp_k[0] * omega * omega);
        let memory: Vec<f64> = kernel.iter().map(|x| x * scale).collect();
        // f(ℓ) = −∫₀^{ℓΔ} M(ℓΔ − s) C⊥(s) ds by the trapezoid.
        let flux: Vec<f64> = (0..lags)
            .map(|l| {
                let terms = (0..=l).map(|s| {
                    let w = if s == 0 || s == l { 0.5 } else { 1.0 };
                    w * memory[l - s] * perp_k[s]
                });
                -dt * if l == 0 { 0.0 } else { terms.sum::<f64>() }
            })
            .collect();
        let num: f64 = (from..to).map(|l| 0.5 * (flux[l] + flux[l + 1]) * dt).sum();
        let area: f64 = (from..to)
            .map(|l| 0.5 * (perp_k[l] + perp_k[l + 1]) * dt)
            .sum();
        (area > 0.0).then(|| -num / area)
    }
}

/// The whole current j(k) = j∥ k̂ + j⊥ of a mode's fields.
fn current(m: Mode, f: &ModeField) -> [Complex64; 3] {
    let k = [m[0] as f64, m[1] as f64, m[2] as f64];
    let norm = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
    [0, 1, 2].map(|a| f.j_perp[a] + f.j_long * (k[a] / norm))
}

/// The slow control of [`Convective::rates`] for mode `k` and cutoff `c`: the resolved current
/// j_res(r) = (1/V) Σ_{1≤|n|²≤c} j(q) e^{−iq·r} on a grid of `grid`³ points (j by sin and cos from
/// the particles, w = u/√T), Π_ab = j_res,a j_res,b/n̄ at each point, and P⊥ = i k·Π(k) with
/// Π(k) = ∫ e^{ik·r} Π dr by the grid's sum: exact for grid > 2√c + |k| (the product is band
/// limited, so the trapezoid sum of the periodic integrand is its integral).
pub fn naive_convective_rate(
    state: &ParticleState,
    k: Mode,
    c: i64,
    grid: usize,
) -> [Complex64; 3] {
    let l = state.box_length;
    let base = 2.0 * std::f64::consts::PI / l;
    let t = state.temperature();
    let cs = t.sqrt();
    let r = (c as f64).sqrt().floor() as i32;
    let mut qs: Vec<(Mode, [Complex64; 3])> = Vec::new();
    for a in -r..=r {
        for b in -r..=r {
            for d in -r..=r {
                let q = [a, b, d];
                if !(1..=c).contains(&norm2(q)) {
                    continue;
                }
                let mut j = [Complex64::new(0.0, 0.0); 3];
                for (x, u) in state.positions.iter().zip(&state.velocities) {
                    let ph = base * (q[0] as f64 * x.x + q[1] as f64 * x.y + q[2] as f64 * x.z);
                    let e = Complex64::new(ph.cos(), ph.sin());
                    j[0] += e * (u.x / cs);
                    j[1] += e * (u.y / cs);
                    j[2] += e * (u.z / cs);
                }
                qs.push((q, j));
            }
        }
    }
    let v = l * l * l;
    let nbar = state.n() as f64 / v;
    let h = l / grid as f64;
    let mut pi = [[Complex64::new(0.0, 0.0); 3]; 3];
    for ix in 0..grid {
        for iy in 0..grid {
            for iz in 0..grid {
                let p = [ix as f64 * h, iy as f64 * h, iz as f64 * h];
                let mut jr = [Complex64::new(0.0, 0.0); 3];
                for (q, j) in &qs {
                    let ph = -base * (q[0] as f64 * p[0] + q[1] as f64 * p[1] + q[2] as f64 * p[2]);
                    let e = Complex64::new(ph.cos(), ph.sin()) / v;
                    for a in 0..3 {
                        jr[a] += j[a] * e;
                    }
                }
                let ph = base * (k[0] as f64 * p[0] + k[1] as f64 * p[1] + k[2] as f64 * p[2]);
                let e = Complex64::new(ph.cos(), ph.sin()) * (h * h * h / nbar);
                for a in 0..3 {
                    for b in 0..3 {
                        pi[a][b] += jr[a] * jr[b] * e;
                    }
                }
            }
        }
    }
    let kv = k.map(|x| x as f64 * base);
    let rate = [0, 1, 2]
        .map(|a| Complex64::new(0.0, 1.0) * (0..3).map(|b| pi[a][b] * kv[b]).sum::<Complex64>());
    transverse(k, rate)
}
