//! The linear stability of the HCS with measured transport (issue 26 item 2; docs/finite-k.md
//! §5): the theory of [`super::evaluate_with`] (a measured cooling rate, [`super::measured`])
//! with the shear viscosity η* and the heat mode's combination κ*C_p − μ* replaced by values
//! measured at k = 2π/L, the inversions that turn a measured decay rate into those values, and
//! the thresholds where the critical length equals the box whose transport was measured.
//!
//! Why these two inputs: the transverse rate s⊥(k) = ζ/2 − ηk²/(mn) holds η alone, and the
//! longitudinal zero crossing, k∥² = (3/4)nζ(2g − C_p)/(C_pκ − nμ), holds κ and μ only through
//! C_pκ − nμ = (κ₀)(κ*C_p − μ*): the same combination the heat mode's rate measures at small k
//! (−λ_h = k²(D_κC_p − D_μ)/(C_p + 2p*/3) + O(ζ), docs/finite-k.md §4). κ* and μ* apart are not
//! measured this way; a measured combination scales both by one factor, which leaves the
//! crossing (hence L_cluster) exact and s(k) away from it a choice, said where it is reported.

use std::f64::consts::PI;

use super::stability::Hydro;
use super::{critical, evaluate_with, measured, Coefficients, Sonine};

/// Measured inputs of the stability problem; `None`: the theory's own.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasuredInputs {
    /// The cooling rate per cpp, −d ln T/d(cpp) ([`measured::zeta_scale`]).
    pub cooling_rate: Option<f64>,
    /// η* at the box's k (reduced as in GD99: η/η₀).
    pub eta: Option<f64>,
    /// κ*C_p − μ* at the box's k (reduced).
    pub heat: Option<f64>,
}

/// The dilute elastic shear viscosity η₀ = (5/(16d²))√(mT/π) at m = T = d = 1.
pub fn eta0() -> f64 {
    5.0 / (16.0 * PI.sqrt())
}

/// κ*C_p − μ* of a theory point: what the heat mode measures.
pub fn heat_combination(c: &Coefficients) -> f64 {
    c.transport.kappa * c.cp - c.transport.mu
}

/// The theory at (e, φ, variant) with `inputs` in place of its own (a measured cooling rate
/// entering where `scope` says). η* replaces the theory's; a measured κ*C_p − μ* scales κ* and
/// μ* by one factor f = measured/theory (kinetic parts too, so the coefficients stay
/// consistent). The critical lengths are recomputed from them; with every input equal to the
/// theory's own the result is the plain theory exactly.
pub fn evaluate_measured_transport(
    e: f64,
    phi: f64,
    sonine: Sonine,
    inputs: MeasuredInputs,
    scope: measured::ZetaScope,
) -> Coefficients {
    let scale = inputs
        .cooling_rate
        .map_or(1.0, |r| measured::zeta_scale(e, r));
    let mut c = evaluate_with(e, phi, sonine, scale, scope);
    if let Some(eta) = inputs.eta {
        c.transport.eta = eta;
    }
    if let Some(heat) = inputs.heat {
        let f = heat / heat_combination(&c);
        let t = &mut c.transport;
        (t.kappa, t.kappa_k, t.mu, t.mu_k) = (f * t.kappa, f * t.kappa_k, f * t.mu, f * t.mu_k);
    }
    c.l_vortex = critical::l_vortex(phi, c.transport.eta, c.zeta0);
    c.l_cluster = critical::l_cluster(phi, c.transport.kappa, c.transport.mu, c.zeta0, c.cp, c.g);
    c
}

/// η* from the measured decay rate `gamma_cpp` (per cpp) of the rescaled transverse current at
/// wavenumber `k` in a state cooling at `rate_cpp` (−d ln T/d cpp), for the theory point `c`
/// (its equation of state and density; its own ζ is not used). The rescaled current decays at
/// Γ = νk² − R/2 per cpp (docs/finite-k.md §2), so ν = (Γ + R/2)/k² per cpp, and η* is the
/// reduced viscosity that gives this per-cpp rate in the theory's clock (ω of [`Hydro`]):
/// η* = (Γ + R/2)·ω·n/(k²η₀). Per cpp, so that the theory with the measured cooling rate
/// ([`measured::zeta_scale`]: ζ = R·ω) and this η* has its zero crossing exactly where the
/// measured rate has it, whatever the measured collision frequency (docs/finite-k.md §4).
pub fn eta_from_shear_decay(c: &Coefficients, k: f64, gamma_cpp: f64, rate_cpp: f64) -> f64 {
    let h = Hydro::new(c);
    (gamma_cpp + 0.5 * rate_cpp) * h.omega * h.n / (k * k * eta0())
}

/// The heat mode of the longitudinal matrix at `k`: its real eigenvalue where the other two are
/// a complex pair (propagating sound); `None` where all three are real (the modes cannot be
/// named by this rule).
pub fn heat_eigenvalue(h: &Hydro, k: f64) -> Option<f64> {
    let z = h.s_longitudinal(k);
    let real: Vec<f64> = z.iter().filter(|z| z.im == 0.0).map(|z| z.re).collect();
    (real.len() == 1).then(|| real[0])
}

/// det M(k) of the longitudinal matrix (per unit time³), in closed form: expanding along its
/// first row (0, 0, −k), det M = k²p*[ζ(g − C_p/2) − k²(C_pD_κ − D_μ)] (docs/finite-k.md §4).
/// It holds the transport only through C_pD_κ − D_μ ∝ κ*C_p − μ*: neither η, the bulk
/// viscosity nor ζ_U enter (they sit in the third column's lower entries, which the expansion
/// never reaches), and it vanishes exactly at the cluster threshold.
pub fn longitudinal_determinant(h: &Hydro, k: f64) -> f64 {
    let k2 = k * k;
    let x = (2.0 / (3.0 * h.n)) * (h.cp * h.kappa - h.n * h.mu);
    k2 * h.p_star * (h.zeta * (h.g - 0.5 * h.cp) - k2 * x)
}

/// κ*C_p − μ* from a measured det M(k) = λ₁λ₂λ₃ per cpp³ (`det_cpp`, the product of the three
/// eigenvalues of G(t) = C(t)C(0)⁻¹'s generator), at wavenumber `k`, in a state cooling at
/// `rate_cpp` with `omega` collisions per particle per unit time at T0 = 1 (measured), for the
/// theory point `c`'s equation of state (p*, g, C_p; its transport is not used). Per cpp,
/// det_cpp = (k²p*/ω²)[R(g − C_p/2) − k²X], X = (C_pD_κ − D_μ)/ω (the pressure couples at k·p*
/// per unit time, hence ω²); X is then returned in the theory's clock, times 3n/(2κ₀), so that
/// [`evaluate_measured_transport`] with the measured cooling rate puts its cluster threshold
/// where the measured determinant changes sign.
pub fn heat_from_determinant(
    c: &Coefficients,
    k: f64,
    det_cpp: f64,
    omega: f64,
    rate_cpp: f64,
) -> f64 {
    let h = Hydro::new(c);
    let k2 = k * k;
    let x_cpp = (rate_cpp * (h.g - 0.5 * h.cp) - det_cpp * omega * omega / (k2 * h.p_star)) / k2;
    let kappa0 = 15.0 * eta0() / 4.0;
    x_cpp * h.omega * 3.0 * h.n / (2.0 * kappa0)
}

/// A measured value and its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// The estimate.
    pub value: f64,
    /// The interval's lower end.
    pub lo: f64,
    /// The interval's upper end.
    pub hi: f64,
}

/// What one |n|² shell of a box measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShellTransport {
    /// Its wavenumber 2π|n|/L (1/d).
    pub k: f64,
    /// η* at k ([`eta_from_shear_decay`]); `None` where C⊥ did not decay.
    pub eta: Option<Measured>,
    /// κ*C_p − μ* at k ([`heat_from_determinant`]).
    pub heat: Option<Measured>,
}

/// What one box of side `l` (d) measured: its cooling rate per cpp and its shells.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxTransport {
    /// The box side L/d.
    pub l: f64,
    /// −d ln T/d cpp of the box.
    pub cooling_rate: Measured,
    /// The shells |n|² = 1, 2, ….
    pub shells: Vec<ShellTransport>,
}

/// A self-consistent threshold and its interval (`None` where no L in the range solves it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Threshold {
    /// critical(inputs(L)) = L with the inputs' estimates.
    pub value: Option<f64>,
    /// … with each input at the end of its 95% interval that lowers the critical length (η* and
    /// κ*C_p − μ* at their lower ends, the cooling rate at its upper end), all together.
    pub lo: Option<f64>,
    /// … at the ends that raise it.
    pub hi: Option<f64>,
}

/// The thresholds of one (e, φ) from its boxes (docs/finite-k.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredThresholds {
    /// L_vortex with the boxes' cooling rate only, per variant ([`Sonine::ALL`] order).
    pub vortex_zeta: [Threshold; 2],
    /// L_cluster with the boxes' cooling rate only, per variant.
    pub cluster_zeta: [Threshold; 2],
    /// L_vortex with the cooling rate and η*(k = 2π/L): the same for both variants (η* replaces
    /// the variant's, and ζ₀* is the HCS's, the same in both).
    pub vortex: Threshold,
    /// L_cluster with the cooling rate and κ*C_p − μ* at k = 2π/L (variant-free likewise).
    pub cluster: Threshold,
    /// η* at k = 2π/L_vortex as interpolated there (`None` without a vortex threshold).
    pub eta_at_threshold: Option<f64>,
    /// κ*C_p − μ* at k = 2π/L_cluster as interpolated there.
    pub heat_at_threshold: Option<f64>,
}

/// The self-consistent thresholds of the point (e, φ) from the boxes measured there: the
/// cooling rate is interpolated in the box size L between the boxes, η* and κ*C_p − μ* in the
/// length 2π/k between all shells of all boxes ([`measured::interpolate`]: linear inside, the
/// nearest measured value beyond the ends, which for clusters is the smallest k measured, since
/// boxes above the vortex threshold are not stationary), and critical(inputs(L)) = L is solved
/// on `range` by [`measured::self_consistent_length`].
pub fn thresholds_with_measured(
    e: f64,
    phi: f64,
    boxes: &[BoxTransport],
    range: (f64, f64),
) -> MeasuredThresholds {
    let sorted = |mut v: Vec<(f64, Measured)>| {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let rates = sorted(boxes.iter().map(|b| (b.l, b.cooling_rate)).collect());
    let shells = |pick: &dyn Fn(&ShellTransport) -> Option<Measured>| {
        sorted(
            boxes
                .iter()
                .flat_map(|b| b.shells.iter())
                .filter_map(|s| Some((2.0 * PI / s.k, pick(s)?)))
                .collect(),
        )
    };
    let etas = shells(&|s| s.eta);
    let heats = shells(&|s| s.heat);
    // Which end of each input's interval: 0 the estimate, −1 the end lowering L, +1 raising it.
    let at = |points: &[(f64, Measured)], l: f64, side: i32, rising: bool| {
        let pick = |m: &Measured| match (side, rising) {
            (0, _) => m.value,
            (s, true) if s < 0 => m.lo,
            (_, true) => m.hi,
            (s, false) if s < 0 => m.hi,
            (_, false) => m.lo,
        };
        let p: Vec<(f64, f64)> = points.iter().map(|(x, m)| (*x, pick(m))).collect();
        measured::interpolate(&p, l)
    };
    let solve = |critical: &dyn Fn(f64, i32) -> Option<f64>| {
        let one =
            |side: i32| measured::self_consistent_length(&|l| l, &|l| critical(l, side), range);
        Threshold {
            value: one(0),
            lo: one(-1),
            hi: one(1),
        }
    };
    let lengths = |sonine: Sonine, l: f64, side: i32, eta: bool, heat: bool| {
        let inputs = MeasuredInputs {
            // A faster cooling lowers both lengths.
            cooling_rate: at(&rates, l, side, false),
            eta: if eta { at(&etas, l, side, true) } else { None },
            heat: if heat {
                at(&heats, l, side, true)
            } else {
                None
            },
        };
        evaluate_measured_transport(e, phi, sonine, inputs, measured::ZetaScope::Everywhere)
    };
    let per_variant = |cluster: bool| {
        Sonine::ALL.map(|s| {
            solve(&|l, side| {
                let c = lengths(s, l, side, false, false);
                if cluster {
                    c.l_cluster
                } else {
                    c.l_vortex
                }
            })
        })
    };
    let (vortex_zeta, cluster_zeta) = (per_variant(false), per_variant(true));
    let vortex = if etas.is_empty() {
        Threshold::default()
    } else {
        solve(&|l, side| lengths(Sonine::Modified, l, side, true, false).l_vortex)
    };
    let cluster = if heats.is_empty() {
        Threshold::default()
    } else {
        solve(&|l, side| lengths(Sonine::Modified, l, side, false, true).l_cluster)
    };
    MeasuredThresholds {
        vortex_zeta,
        cluster_zeta,
        vortex,
        cluster,
        eta_at_threshold: vortex.value.and_then(|l| at(&etas, l, 0, true)),
        heat_at_threshold: cluster.value.and_then(|l| at(&heats, l, 0, true)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inversions_return_the_theory_inputs_from_the_theory_rates() {
        for sonine in Sonine::ALL {
            for &(e, phi, l) in &[(0.25, 0.1, 12.0), (0.3, 0.05, 20.0), (0.25, 0.15, 7.0)] {
                let c = super::super::evaluate(e, phi, sonine);
                let h = c.hydro();
                let k = 2.0 * PI / l;
                let rate = h.zeta / h.omega;
                let gamma = -h.s_transverse_per_cpp(k);
                let eta = eta_from_shear_decay(&c, k, gamma, rate);
                assert!((eta / c.transport.eta - 1.0).abs() < 1e-12, "{eta}");
                // The closed-form determinant is the product of the three eigenvalues.
                let z = h.s_longitudinal(k);
                let prod = z[0] * z[1] * z[2];
                let det = longitudinal_determinant(&h, k);
                assert!((prod.re / det - 1.0).abs() < 1e-9 && prod.im.abs() < 1e-9 * det.abs());
                let w3 = h.omega.powi(3);
                let heat = heat_from_determinant(&c, k, det / w3, h.omega, rate);
                assert!((heat / heat_combination(&c) - 1.0).abs() < 1e-12, "{heat}");
                // Neither η nor the bulk viscosity moves it.
                let other = Hydro {
                    eta: 3.0 * h.eta,
                    bulk: 5.0 * h.bulk + 1.0,
                    ..h
                };
                let d2 = longitudinal_determinant(&other, k);
                let z2 = other.s_longitudinal(k);
                let p2 = z2[0] * z2[1] * z2[2];
                assert!((p2.re / d2 - 1.0).abs() < 1e-9 && (d2 / det - 1.0).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn boxes_measuring_the_theorys_own_inputs_give_its_lengths_and_both_variants_agree() {
        // Boxes whose η*, κ*C_p − μ* are the modified theory's at every k and whose cooling is
        // Haff's: the thresholds with measured transport are the plain modified lengths (the
        // fixed point of a constant input is the critical length itself).
        let (e, phi) = (0.3, 0.1);
        let c = super::super::evaluate(e, phi, Sonine::Modified);
        let m = |v: f64| Measured {
            value: v,
            lo: 0.98 * v,
            hi: 1.02 * v,
        };
        let boxes: Vec<BoxTransport> = [10.0, 11.5]
            .iter()
            .map(|&l| BoxTransport {
                l,
                cooling_rate: m(super::super::haff::haff_rate(e)),
                shells: (1..=3)
                    .map(|n| ShellTransport {
                        k: 2.0 * PI * (n as f64).sqrt() / l,
                        eta: Some(m(c.transport.eta)),
                        heat: Some(m(heat_combination(&c))),
                    })
                    .collect(),
            })
            .collect();
        let t = thresholds_with_measured(e, phi, &boxes, (4.0, 60.0));
        let close = |a: Option<f64>, b: Option<f64>| (a.unwrap() / b.unwrap() - 1.0).abs() < 1e-6;
        assert!(close(t.vortex.value, c.l_vortex), "{t:?}");
        assert!(close(t.cluster.value, c.l_cluster), "{t:?}");
        assert!(close(t.vortex_zeta[1].value, c.l_vortex), "{t:?}");
        // η* 2% low at its lower end: L ∝ √η*, so the lower end is √0.98 of it (ζ 2% faster
        // too: √(0.98/1.02) in all).
        let lo = t.vortex.lo.unwrap() / t.vortex.value.unwrap();
        assert!((lo - (0.98f64 / 1.02).sqrt()).abs() < 1e-3, "{lo}");
    }
}
