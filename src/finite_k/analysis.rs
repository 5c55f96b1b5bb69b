//! From the correlations of independent replicas to transport at finite k (docs/finite-k.md
//! §3–4): the rates of [`super::estimators`] on the replicas' mean correlations, converted to
//! ν(k), the heat mode's diffusivity and the sound modes with the measured clock, each with a
//! jackknife standard error over the replicas (every replica left out in turn: the spread of a
//! nonlinear fit of a mean is what it measures, and the replicas are independent by seed).
//!
//! Units: the correlator's lags are in cpp; a rate per cpp times ω, the measured cpp per unit
//! of the rescaled time (T = T0 = 1, d = m = 1), is a rate per unit time. In the rescaled
//! cooling state the rescaled transverse current grows at s⊥ = ζ/2 − νk² (docs/finite-k.md
//! §2), so ν = (Γ⊥ + ζ/2)/k² with Γ⊥ its measured decay rate and ζ = ω·R, R the measured
//! cooling rate per cpp (0 in the elastic gas).

use super::correlator::Correlations;
use super::estimators::{exponential_rate, integral_rate, longitudinal_modes, Window};
use super::flux::{all_part_rates, part_rates, PARTS};
use crate::theory::measured_transport::{eta_from_shear_decay, heat_from_determinant};
use crate::theory::{evaluate, Coefficients, Sonine};

/// How the rates are fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The sampling interval Δ in cpp (the correlator's lag unit).
    pub dt: f64,
    /// The exponential and matrix fits' window (`from` in cpp).
    pub window: Window,
    /// Where the integral estimator's trapezoid ends (r first at or below this).
    pub integral_floor: f64,
}

/// The measured clock of one replica.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// cpp per unit of the rescaled time (the collision frequency per particle at T0).
    pub omega: f64,
    /// −d ln T/d(cpp) over the measurement (0 in the elastic gas).
    pub cooling_rate: f64,
    /// The contact value g(d⁺) of the pair correlation, the mean over the states sampled for
    /// it (`protocol::currents`); `None` where none was.
    pub contact: Option<f64>,
}

/// What one replica measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplicaRun {
    /// Its correlations.
    pub correlations: Correlations,
    /// Its clock.
    pub clock: Clock,
}

/// A value with its jackknife standard error over `replicas` replicas (`se` is `None` with one
/// replica; a 95% interval is value ± t₀.₉₇₅(replicas − 1)·se).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimate from the mean of all replicas.
    pub value: f64,
    /// Jackknife standard error.
    pub se: Option<f64>,
    /// Replicas.
    pub replicas: usize,
}

/// The transport of one |n|² group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupResult {
    /// |n|².
    pub k2: i64,
    /// The wavenumber 2π|n|/L (1/d).
    pub k: f64,
    /// ±k pairs averaged.
    pub modes: usize,
    /// C⊥(k, 0)/N (1 at equipartition).
    pub c_perp0: Option<Estimate>,
    /// C_ρρ(k, 0)/N = S(k).
    pub structure_factor: Option<Estimate>,
    /// Decay rate of C⊥ per cpp, exponential estimator.
    pub shear_rate_cpp: Option<Estimate>,
    /// ν(k) from the exponential estimator (d²/unit time).
    pub nu: Option<Estimate>,
    /// ν(k) from the integral (memory-function) estimator.
    pub nu_integral: Option<Estimate>,
    /// Heat mode decay rate per cpp (matrix estimator).
    pub heat_rate_cpp: Option<Estimate>,
    /// Heat mode diffusivity Γ_h/k² per unit time (with the cooling terms of the granular case
    /// inside: docs/finite-k.md §4).
    pub heat_diffusivity: Option<Estimate>,
    /// Sound damping per cpp.
    pub sound_damping_cpp: Option<Estimate>,
    /// Sound speed ω_s/k (units of the thermal speed √(T0/m)).
    pub sound_speed: Option<Estimate>,
    /// Whether C⊥(k, t) decayed: a positive rate and at least one e-fold within the lags. A box
    /// above its vortex threshold has a growing lowest shear mode (not a stationary state):
    /// there the shear estimates are `None` and this says why.
    pub shear_decayed: bool,
    /// η* at this k in the theory's clock ([`eta_from_shear_decay`]: the value that puts the
    /// theory's zero crossing, with the measured cooling rate, where the measured rate has it).
    pub eta_star: Option<Estimate>,
    /// det M(k) = λ_h·|λ_s|² = −Γ_h(Γ_s² + ω_s²) per cpp³, the product of the three measured
    /// longitudinal eigenvalues (docs/finite-k.md §4).
    pub longitudinal_det_cpp: Option<Estimate>,
    /// κ*C_p − μ* at this k from that determinant ([`heat_from_determinant`]).
    pub heat_combination: Option<Estimate>,
    /// C_{i j∥, i j∥}(k, 0)/N (1 at equipartition): with C⊥(0) the energy the shell's
    /// collective modes hold above equipartition.
    pub c_long0: Option<Estimate>,
    /// The shear estimates over the origins split by the shear modes' energy
    /// ([`super::split`]): `[small, large]` halves of each split.
    pub split_own: [HalfResult; 2],
    /// … split by the other groups' energy (every field `None` with one group).
    pub split_others: [HalfResult; 2],
    /// The shear decay split into its streaming and collisional parts ([`super::flux`]), where
    /// the replicas took the flux correlations and C⊥ decayed.
    pub flux: Option<FluxResult>,
}

/// The streaming part's convective share at one cutoff (docs/finite-k.md §3.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvectiveResult {
    /// The cutoff |n|² ≤ C of the resolved modes.
    pub cutoff_k2: i64,
    /// Ordered pairs (q, k − q) per mode of the group within it.
    pub pairs: f64,
    /// Γ_conv per cpp over the window: the resolved modes' convective stress.
    pub rate_cpp: Option<Estimate>,
    /// Γ_kin − Γ_conv: the thermal remainder of the streaming part.
    pub thermal_rate_cpp: Option<Estimate>,
    /// … with the streaming part from the stress trapezoid.
    pub thermal_rate_stress_cpp: Option<Estimate>,
    /// Γ_conv/Γ_kin: the convective share of the streaming part.
    pub share_of_kinetic: Option<Estimate>,
    /// η*·Γ_conv/(Γ_kin + Γ_coll): the convective part of η* (apportioned as the other parts).
    pub eta_star_convective: Option<Estimate>,
    /// η*·(Γ_kin − Γ_conv)/(Γ_kin + Γ_coll): its thermal remainder; with the convective part it
    /// sums to [`FluxResult::eta_star_kinetic`].
    pub eta_star_thermal: Option<Estimate>,
    /// Γ_conv per cpp that Gaussian mode coupling of the measured modes gives
    /// ([`super::convective::Convective::mode_coupling_rate`]): its expectation in an
    /// equilibrium gas.
    pub mode_coupling_rate_cpp: Option<Estimate>,
    /// … as η*, apportioned as [`ConvectiveResult::eta_star_convective`].
    pub eta_star_mode_coupling: Option<Estimate>,
}

/// The shear decay's parts over the exponential fit's window ([`super::flux::part_rates`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FluxResult {
    /// Γ_X per cpp of each part over the window, in [`super::flux::PART_NAMES`]' order
    /// (kinetic, collisional, ζ, kinetic by the stress); the ζ part is ≈ −R/2 (a growth).
    pub rates_cpp: [Option<Estimate>; super::flux::PARTS],
    /// Γ_kin + Γ_coll + Γ_ζ: the window's −ΔC/∫C, to set beside the exponential fit's Γ⊥ (equal
    /// for an exponential C⊥).
    pub sum_cpp: Option<Estimate>,
    /// Γ_coll/(Γ_kin + Γ_coll): the collisional share of the viscous decay over the window.
    pub collisional_share: Option<Estimate>,
    /// … over the window's later half only (a share that drifted along the window would differ).
    pub collisional_share_late: Option<Estimate>,
    /// … with the kinetic part from the stress trapezoid (the second estimator).
    pub collisional_share_stress: Option<Estimate>,
    /// η* of the kinetic part: [`GroupResult::eta_star`] (the exponential fit's, the kept value)
    /// times 1 − the collisional share.
    pub eta_star_kinetic: Option<Estimate>,
    /// … of the collisional part: η* times the collisional share.
    pub eta_star_collisional: Option<Estimate>,
    /// η* from the window's parts directly, (Γ_kin + Γ_coll)·ω_th·n/(k²η₀): beside η* it says how
    /// far the window's mean rate is from the fit's.
    pub eta_star_window: Option<Estimate>,
    /// The window's lags [from, to) in cpp (of the fit on all replicas).
    pub window_cpp: [f64; 2],
    /// The streaming part split into the resolved modes' convective stress and the thermal
    /// remainder, per cutoff (empty where it was not measured).
    pub convective: Vec<ConvectiveResult>,
}

/// The shear estimates over one half of a split of the origins ([`super::split`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HalfResult {
    /// C⊥(k, 0)/N over the half's origins.
    pub c_perp0: Option<Estimate>,
    /// The decay rate of its C⊥ per cpp (exponential estimator, the same window).
    pub shear_rate_cpp: Option<Estimate>,
    /// η* from that rate and the box's cooling rate (as [`GroupResult::eta_star`]).
    pub eta_star: Option<Estimate>,
    /// The share of (mode, origin) pairs in this half.
    pub fraction: Option<Estimate>,
}

/// The transport of every group, and the clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Per |n|² group.
    pub groups: Vec<GroupResult>,
    /// ω (mean over replicas, with its jackknife error).
    pub omega: Estimate,
    /// The cooling rate per cpp.
    pub cooling_rate: Estimate,
    /// g(d⁺) (`None` unless every replica sampled it).
    pub contact: Option<Estimate>,
}

/// det M = λ_h·|λ_s|² per cpp³ of a longitudinal fit: −Γ_h(Γ_s² + ω_s²); `None` unless all
/// three were fitted.
fn determinant(f: &super::estimators::LongitudinalFit) -> Option<f64> {
    let (h, d, w) = (f.heat?.rate, f.sound_damping?.rate, f.sound_frequency?.rate);
    Some(-h * (d * d + w * w))
}

/// Picks one half of a split from a replica set's correlations: its C⊥ and its share.
type Pick = dyn Fn(&Correlations) -> Option<(&Vec<f64>, f64)>;

/// The shear rate of C⊥ `perp`, only where it decays (a box above threshold grows: [`decays`]).
fn shear_fit(s: Settings, perp: &[f64]) -> Option<super::estimators::RateFit> {
    exponential_rate(s.dt, perp, s.window).filter(|f| f.rate > 0.0 && decays(perp))
}

/// The share of a split's (mode, origin) pairs in its small (`true`) or large half.
fn frac(h: &super::split::Halves, small: bool) -> f64 {
    if small {
        h.small_fraction
    } else {
        1.0 - h.small_fraction
    }
}

/// The mean of the replicas `runs` (correlations and clock).
fn pooled(runs: &[&ReplicaRun]) -> Option<(Correlations, Clock)> {
    let c: Vec<Correlations> = runs.iter().map(|r| r.correlations.clone()).collect();
    let n = runs.len() as f64;
    Some((
        Correlations::mean(&c)?,
        Clock {
            omega: runs.iter().map(|r| r.clock.omega).sum::<f64>() / n,
            cooling_rate: runs.iter().map(|r| r.clock.cooling_rate).sum::<f64>() / n,
            contact: runs
                .iter()
                .map(|r| r.clock.contact)
                .sum::<Option<f64>>()
                .map(|x| x / n),
        },
    ))
}

/// Jackknife of `f` over the pooled sets: `sets[0]` all replicas, `sets[1..]` each one left out.
fn jackknife(
    sets: &[(Correlations, Clock)],
    f: &dyn Fn(&Correlations, &Clock) -> Option<f64>,
) -> Option<Estimate> {
    let value = f(&sets[0].0, &sets[0].1)?;
    let replicas = if sets.len() == 1 { 1 } else { sets.len() - 1 };
    let se = if replicas < 2 {
        None
    } else {
        let loo: Option<Vec<f64>> = sets[1..].iter().map(|(c, k)| f(c, k)).collect();
        loo.map(|v| {
            let r = v.len() as f64;
            let m = v.iter().sum::<f64>() / r;
            ((r - 1.0) / r * v.iter().map(|x| (x - m).powi(2)).sum::<f64>()).sqrt()
        })
    };
    Some(Estimate {
        value,
        se,
        replicas,
    })
}

/// Whether the normalised correlation `c` decays: C(0) > 0 and C(t)/C(0) below 1/e at some lag
/// (at least one e-fold inside the lags correlated). A growing or barely decaying mode gives no
/// rate: its state is not stationary, or the lags are too short to say.
pub fn decays(c: &[f64]) -> bool {
    match c.first() {
        Some(&c0) if c0 > 0.0 => c.iter().any(|&v| v / c0 < (-1.0f64).exp()),
        _ => false,
    }
}

/// The transport at every group of the replicas `runs` in a box of side `box_length` of the
/// scene (e, φ) = `point` (its equation of state and Enskog collision frequency convert the
/// measured rates to η* and κ*C_p − μ*: the Sonine variant does not enter them); `None`
/// without replicas or with replicas of different modes.
pub fn analyse(
    runs: &[ReplicaRun],
    settings: &Settings,
    box_length: f64,
    point: (f64, f64),
) -> Option<Analysis> {
    let theory: Coefficients = evaluate(point.0, point.1, Sonine::Modified);
    let all: Vec<&ReplicaRun> = runs.iter().collect();
    let mut sets = vec![pooled(&all)?];
    if runs.len() > 1 {
        for i in 0..runs.len() {
            let rest: Vec<&ReplicaRun> = all
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, r)| *r)
                .collect();
            sets.push(pooled(&rest)?);
        }
    }
    let first = &sets[0].0;
    let s = *settings;
    let theory = &theory;
    let sets = &sets;
    let groups = (0..first.k2.len())
        .map(|g| {
            let k = 2.0 * std::f64::consts::PI * (first.k2[g] as f64).sqrt() / box_length;
            let shear = move |c: &Correlations| shear_fit(s, &c.perp[g]);
            let integral = move |c: &Correlations| {
                integral_rate(s.dt, &c.perp[g], s.integral_floor, shear(c)?.rate)
            };
            let long = move |c: &Correlations| longitudinal_modes(s.dt, &c.long[g], s.window);
            let est = |f: &dyn Fn(&Correlations, &Clock) -> Option<f64>| jackknife(sets, f);
            // One half of a split: the same estimators on C⊥ over its origins only.
            let half = |pick: &Pick| {
                let rate = |c: &Correlations| Some(shear_fit(s, pick(c)?.0)?.rate);
                HalfResult {
                    c_perp0: est(&|c, _| pick(c)?.0.first().copied()),
                    shear_rate_cpp: est(&|c, _| rate(c)),
                    eta_star: est(&|c, t| {
                        Some(eta_from_shear_decay(theory, k, rate(c)?, t.cooling_rate))
                    }),
                    fraction: est(&|c, _| Some(pick(c)?.1)),
                }
            };
            let own = |small: bool| {
                half(&move |c: &Correlations| {
                    let h = &c.split[g].own;
                    Some((if small { &h.small } else { &h.large }, frac(h, small)))
                })
            };
            let others = |small: bool| {
                half(&move |c: &Correlations| {
                    let h = c.split[g].others.as_ref()?;
                    Some((if small { &h.small } else { &h.large }, frac(h, small)))
                })
            };
            // The flux parts over the lags of the exponential fit's window (each subset its own).
            // The exponential fit's window [from, to) in lags (each subset its own).
            let window = move |c: &Correlations| {
                let fit = shear(c)?;
                Some((
                    (fit.from / s.dt).round() as usize,
                    (fit.to / s.dt).round() as usize,
                ))
            };
            let parts = move |c: &Correlations| {
                let (from, to) = window(c)?;
                part_rates(s.dt, &c.perp[g], &c.flux.as_ref()?[g], from, to)
            };
            let late = move |c: &Correlations| {
                let (from, to) = window(c)?;
                part_rates(s.dt, &c.perp[g], &c.flux.as_ref()?[g], (from + to) / 2, to)
            };
            let all_parts = move |c: &Correlations| {
                let (from, to) = window(c)?;
                all_part_rates(s.dt, &c.perp[g], &c.flux.as_ref()?[g], from, to)
            };
            let share = |p: [f64; PARTS], kin: usize| p[1] / (p[kin] + p[1]);
            let eta = move |c: &Correlations, t: &Clock| {
                Some(eta_from_shear_decay(
                    theory,
                    k,
                    shear(c)?.rate,
                    t.cooling_rate,
                ))
            };
            let flux = shear(first)
                .filter(|_| first.flux.is_some())
                .map(|fit| FluxResult {
                    rates_cpp: std::array::from_fn(|x| est(&move |c, _| Some(parts(c)?[x]))),
                    sum_cpp: est(&|c, _| {
                        let p = parts(c)?;
                        Some(p[0] + p[1] + p[2])
                    }),
                    collisional_share: est(&|c, _| Some(share(parts(c)?, 0))),
                    collisional_share_late: est(&|c, _| Some(share(late(c)?, 0))),
                    collisional_share_stress: est(&|c, _| Some(share(parts(c)?, 3))),
                    eta_star_kinetic: est(&|c, t| Some(eta(c, t)? * (1.0 - share(parts(c)?, 0)))),
                    eta_star_collisional: est(&|c, t| Some(eta(c, t)? * share(parts(c)?, 0))),
                    eta_star_window: est(&|c, _| {
                        let p = parts(c)?;
                        Some(eta_from_shear_decay(theory, k, p[0] + p[1], 0.0))
                    }),
                    window_cpp: [fit.from, fit.to],
                    convective: first.flux.as_ref().map_or_else(Vec::new, |f| {
                        let f = &f[g];
                        let top = *first.k2.last().unwrap_or(&1);
                        let geometry = super::fields::ModeSet::up_to(top).ok().and_then(|set| {
                            let c =
                                super::convective::Convective::new(&set, box_length, &f.cutoffs)
                                    .ok()?;
                            let members: Vec<usize> = (0..set.modes.len())
                                .filter(|&m| set.group[m] == g)
                                .collect();
                            Some((c, members))
                        });
                        let geometry = &geometry;
                        let n_particles = Some(f.particles).filter(|&n| n > 0);
                        (0..f.cutoffs.len())
                            .map(|i| {
                                let x = PARTS + i;
                                // The parts of a subset: (Γ_kin, Γ_coll, Γ_stress, Γ_conv).
                                let p = move |c: &Correlations| {
                                    let r = all_parts(c)?;
                                    Some((r[0], r[1], r[3], *r.get(x)?))
                                };
                                let cutoff = f.cutoffs[i];
                                // The mode-coupling expectation over the subset's own window.
                                let mc = move |c: &Correlations, t: &Clock| {
                                    let (conv, members) = geometry.as_ref()?;
                                    let long: Vec<Vec<f64>> = c
                                        .long
                                        .iter()
                                        .map(|g| g.iter().map(|b| b[2][2]).collect())
                                        .collect();
                                    let measured = super::convective::MeasuredModes {
                                        perp: &c.perp,
                                        long: &long,
                                        k2: &c.k2,
                                    };
                                    conv.mode_coupling_rate(
                                        members,
                                        cutoff,
                                        &measured,
                                        g,
                                        n_particles?,
                                        s.dt,
                                        t.omega,
                                        window(c)?,
                                    )
                                };
                                ConvectiveResult {
                                    mode_coupling_rate_cpp: est(&|c, t| mc(c, t)),
                                    eta_star_mode_coupling: est(&|c, t| {
                                        let (kin, coll, _, _) = p(c)?;
                                        Some(eta(c, t)? * mc(c, t)? / (kin + coll))
                                    }),
                                    cutoff_k2: f.cutoffs[i],
                                    pairs: f.pairs[i],
                                    rate_cpp: est(&|c, _| Some(p(c)?.3)),
                                    thermal_rate_cpp: est(&|c, _| {
                                        let (kin, _, _, conv) = p(c)?;
                                        Some(kin - conv)
                                    }),
                                    thermal_rate_stress_cpp: est(&|c, _| {
                                        let (_, _, stress, conv) = p(c)?;
                                        Some(stress - conv)
                                    }),
                                    share_of_kinetic: est(&|c, _| {
                                        let (kin, _, _, conv) = p(c)?;
                                        Some(conv / kin)
                                    }),
                                    eta_star_convective: est(&|c, t| {
                                        let (kin, coll, _, conv) = p(c)?;
                                        Some(eta(c, t)? * conv / (kin + coll))
                                    }),
                                    eta_star_thermal: est(&|c, t| {
                                        let (kin, coll, _, conv) = p(c)?;
                                        Some(eta(c, t)? * (kin - conv) / (kin + coll))
                                    }),
                                }
                            })
                            .collect()
                    }),
                });
            GroupResult {
                flux,
                k2: first.k2[g],
                k,
                modes: first.modes[g],
                c_perp0: est(&|c, _| c.perp[g].first().copied()),
                structure_factor: est(&|c, _| c.long[g].first().map(|b| b[0][0])),
                shear_rate_cpp: est(&|c, _| Some(shear(c)?.rate)),
                nu: est(&|c, t| Some(t.omega * (shear(c)?.rate + 0.5 * t.cooling_rate) / (k * k))),
                nu_integral: est(&|c, t| {
                    Some(t.omega * (integral(c)? + 0.5 * t.cooling_rate) / (k * k))
                }),
                heat_rate_cpp: est(&|c, _| Some(long(c).heat?.rate)),
                heat_diffusivity: est(&|c, t| Some(t.omega * long(c).heat?.rate / (k * k))),
                sound_damping_cpp: est(&|c, _| Some(long(c).sound_damping?.rate)),
                sound_speed: est(&|c, t| Some(t.omega * long(c).sound_frequency?.rate / k)),
                shear_decayed: shear(first).is_some(),
                eta_star: est(&|c, t| {
                    Some(eta_from_shear_decay(
                        theory,
                        k,
                        shear(c)?.rate,
                        t.cooling_rate,
                    ))
                }),
                longitudinal_det_cpp: est(&|c, _| determinant(&long(c))),
                c_long0: est(&|c, _| c.long[g].first().map(|b| b[2][2])),
                split_own: [own(true), own(false)],
                split_others: [others(true), others(false)],
                heat_combination: est(&|c, t| {
                    let det = determinant(&long(c))?;
                    Some(heat_from_determinant(
                        theory,
                        k,
                        det,
                        t.omega,
                        t.cooling_rate,
                    ))
                }),
            }
        })
        .collect();
    Some(Analysis {
        groups,
        omega: jackknife(sets, &|_, t| Some(t.omega))?,
        cooling_rate: jackknife(sets, &|_, t| Some(t.cooling_rate))?,
        contact: jackknife(sets, &|_, t| t.contact),
    })
}
