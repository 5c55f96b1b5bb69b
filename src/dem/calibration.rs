//! Calibration of the dashpot: the γ for which velocity Verlet, at the engine's precision and time
//! step, realises the asked restitution e on average over contact phases (docs/model.md §4).
//!
//! The continuous-time formulas of [`super::contact_law`] give e exactly only for dt → 0. With
//! dt = t_c/S the realised restitution of one head-on collision depends on where inside a step the
//! contact begins (its *phase*): the last step of a contact may or may not still see the
//! attractive end of the dashpot, a jump of about γ·dt·e in the outgoing speed. Averaged over
//! uniformly distributed phases (what a gas samples) the bias is smooth in γ, so a bisection on γ,
//! with k fixed, makes the phase average equal e. Each trial runs two-body head-on collisions
//! through [`kick_one`] / [`drift_one`] (the engine's `integrate` functions)
//! and [`pair_force`] in the precision `R`, i.e. exactly the arithmetic of the engine's step.
//!
//! The trial collisions run at the origin. In f32 that is the best case: in a box, coordinates
//! near L carry rounding of ulp(L) ≈ 6e-8·L against overlaps of ~v·t_c/π, which adds noise to
//! each collision and, at L = 200, biases the phase mean by +1.7e-3 at ε = 0.05, S = 50
//! (measured: the ignored test `measure_f32_restitution_away_from_the_origin`); up to L ≈ 50 the
//! bias stays within ±3e-4. f64 is unaffected at any box size used here.
//!
//! The contact time is set from the softness ε = t_c/t_E, with t_E the Enskog mean time between
//! collisions of one particle at T0: 1/t_E = 4√π n d² χ(φ) √(T0/m), n = 6φ/π.

use rayon::prelude::*;

use super::contact_law::{pair_force, SpringDashpot, DIAMETER, M_EFF};
use super::integrator::{drift_one, kick_one};
use super::real::{sub3, Real, Vec4};

/// Phases sampled per trial γ (midpoints (j + ½)/P). The phase-averaged e of P discrete phases
/// differs from the continuous average by at most about the phase jump / P; the jump is about
/// 0.7·e/S (0.03 at e = 0.4, S = 10), so 2048 phases keep that error near 1e-5, ten times below
/// the 1e-4 target, at about 0.1 s per calibration on one core at S = 100.
pub const CALIBRATION_PHASES: usize = 2048;

/// The asked accuracy of the phase-averaged restitution (docs/model.md §4).
pub const CALIBRATION_TOLERANCE: f64 = 1e-4;

/// Fewest steps per contact accepted: velocity Verlet is unstable for ω·dt ≥ 2 (S ≤ π/2), and
/// below 4 steps the phase spread of e exceeds 0.1 at e = 0.4, which no calibration of the mean
/// can make physical.
pub const MIN_STEPS_PER_CONTACT: f64 = 4.0;

/// Largest accepted phase spread of the realised restitution, relative to what it disturbs (see
/// [`Calibration::relative_spread`]): above it a run warns, naming `--steps-per-contact`.
///
/// Measured (the ignored test `measure_calibration_against_steps_per_contact_at_small_e` in
/// tests/all/extremes.rs, 2048 phases, f64 and f32 alike): the calibrated phase mean reaches e
/// within 1e-5 at every S ≥ 6 and every e from 0.05 to 0.999, but the spread max − min over the
/// phase, ∝ 1/S, is S·spread/e = 6.2 at e = 0.05, 4.9 at 0.1, 3.3 at 0.2, 1.9 at 0.4: the
/// dashpot-dominated law needs three times the steps of e = 0.4 for the same relative scatter of
/// the outgoing speed. Near e = 1 the spread is small against e but not against the dissipation
/// 1 − e²: at e = 0.999 some phases *gain* energy below S ≈ 15. A bound of 0.25 (±12.5%) keeps
/// S = 50 and the default S = 30 quiet from e = 0.05 to 0.999 (measured also at 0.1, 0.2, 0.8, 0.9, 0.99) and
/// asks for S ≳ 26 at e = 0.05, S ≳ 9 at
/// e = 0.4, S ≳ 25 at e = 0.999 (the exact table is in docs/extremes.md).
pub const MAX_RELATIVE_PHASE_SPREAD: f64 = 0.25;

/// Why a calibration could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// e outside (0, 1].
    #[error("--e: the restitution {e} must lie in (0, 1]")]
    Restitution {
        /// The asked restitution.
        e: f64,
    },
    /// Too few steps per contact for a stable, meaningful integration.
    #[error("--steps-per-contact: {s} is below the minimum {MIN_STEPS_PER_CONTACT} (velocity Verlet needs at least about 4 steps per contact to resolve it)")]
    TooFewSteps {
        /// The asked steps per contact.
        s: f64,
    },
    /// Non-positive or non-finite contact time (from the softness).
    #[error("--softness: the contact time {t_c} must be positive and finite")]
    ContactTime {
        /// The contact time that came out.
        t_c: f64,
    },
    /// A trial collision did not end (over-damped or unstable).
    #[error("a two-body test collision did not end within {steps} steps (γ = {gamma:.1}): raise --steps-per-contact")]
    NoSeparation {
        /// Steps run.
        steps: usize,
        /// The γ tried.
        gamma: f64,
    },
    /// The bisection ended outside the tolerance (the precision cannot resolve e).
    #[error("the calibrated phase-averaged restitution is {reached} instead of {e} (tolerance {CALIBRATION_TOLERANCE}) in {precision}: use --precision f64 or raise --steps-per-contact")]
    NotReached {
        /// The asked restitution.
        e: f64,
        /// The phase average reached.
        reached: f64,
        /// `f32` or `f64`.
        precision: &'static str,
    },
}

/// Enskog collision frequency of one particle, 1/t_E = 4√π n d² χ √(T/m), with n = 6φ/(π d³).
pub fn enskog_collision_rate(phi: f64, temperature: f64) -> f64 {
    let n = 6.0 * phi / std::f64::consts::PI;
    4.0 * std::f64::consts::PI.sqrt()
        * n
        * crate::theory::chi::chi(phi)
        * (temperature / 1.0).sqrt()
}

/// Contact time t_c = ε·t_E for softness ε at solids fraction φ and temperature T0.
pub fn contact_time_for_softness(softness: f64, phi: f64, t0: f64) -> f64 {
    softness / enskog_collision_rate(phi, t0)
}

/// What one two-body head-on collision did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionOutcome {
    /// Realised restitution −(n̂·v₁₂)_after/(n̂·v₁₂)_before.
    pub restitution: f64,
    /// Steps whose force evaluation found the pair overlapping.
    pub contact_steps: usize,
    /// Largest overlap seen.
    pub max_overlap: f64,
    /// Steps integrated, approach and separation included (the cost of the trial).
    pub steps: usize,
}

/// Restitution statistics over the contact phases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseStats {
    /// Phases sampled.
    pub phases: usize,
    /// Mean realised restitution over the phases.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Fewest steps in contact.
    pub contact_steps_min: usize,
    /// Most steps in contact.
    pub contact_steps_max: usize,
    /// Steps integrated over all phases (the cost of the trial).
    pub steps: u64,
}

impl PhaseStats {
    /// max − min of the restitution over the phase.
    pub fn spread(&self) -> f64 {
        self.max - self.min
    }
}

/// One head-on collision of two unit spheres (m = 1, d = 1) approaching at relative speed `v0`
/// along the unit vector `direction`, integrated by velocity Verlet in precision `R` with the
/// engine's own kick, drift and force functions. The contact begins (in continuous motion) at the
/// fraction `phase` ∈ [0, 1) of the second step. The pair is centred on `center` (coordinates of
/// the size a box holds give f32 its real rounding; the calibration uses the origin).
#[expect(
    clippy::too_many_arguments,
    reason = "the physical inputs of one collision"
)]
pub fn two_body_collision<R: Real>(
    k: f64,
    gamma: f64,
    dt: f64,
    v0: f64,
    direction: [f64; 3],
    phase: f64,
    center: [f64; 3],
    max_steps: usize,
) -> Option<CollisionOutcome> {
    let norm = (direction[0].powi(2) + direction[1].powi(2) + direction[2].powi(2)).sqrt();
    let u = direction.map(|c| c / norm);
    // Gap so that the surfaces meet after (1 + phase) steps of free flight.
    let separation = DIAMETER + v0 * dt * (1.0 + phase);
    let point = |s: f64| -> Vec4<R> {
        [
            R::from_f64(center[0] + s * u[0]),
            R::from_f64(center[1] + s * u[1]),
            R::from_f64(center[2] + s * u[2]),
            R::ZERO,
        ]
    };
    let vel = |s: f64| -> Vec4<R> {
        [
            R::from_f64(s * u[0]),
            R::from_f64(s * u[1]),
            R::from_f64(s * u[2]),
            R::ZERO,
        ]
    };
    let mut x = [point(-0.5 * separation), point(0.5 * separation)];
    let mut v = [vel(0.5 * v0), vel(-0.5 * v0)];
    let mut f = [[R::ZERO; 4]; 2];
    let (dt_r, half_dt) = (R::from_f64(dt), R::from_f64(0.5 * dt));
    let (diameter, k_r, gm) = (
        R::from_f64(DIAMETER),
        R::from_f64(k),
        R::from_f64(gamma * M_EFF),
    );
    let approach = |v: &[Vec4<R>; 2]| -> f64 {
        (0..3)
            .map(|c| (v[0][c].to_f64() - v[1][c].to_f64()) * u[c])
            .sum()
    };
    let before = approach(&v);
    let (mut contact_steps, mut max_overlap) = (0usize, 0.0f64);
    for step in 1..=max_steps {
        for p in 0..2 {
            v[p] = kick_one(v[p], f[p], half_dt);
            x[p] = drift_one(x[p], v[p], dt_r);
        }
        let overlapping = match pair_force(sub3(x[0], x[1]), sub3(v[0], v[1]), diameter, k_r, gm) {
            Some((force, delta)) => {
                contact_steps += 1;
                max_overlap = max_overlap.max(delta.to_f64());
                f = [force, [-force[0], -force[1], -force[2], R::ZERO]];
                true
            }
            None => {
                f = [[R::ZERO; 4]; 2];
                false
            }
        };
        for p in 0..2 {
            v[p] = kick_one(v[p], f[p], half_dt);
        }
        if contact_steps > 0 && !overlapping {
            return Some(CollisionOutcome {
                restitution: -approach(&v) / before,
                contact_steps,
                max_overlap,
                steps: step,
            });
        }
    }
    None
}

/// Restitution over `phases` uniformly spaced contact phases (midpoints) for one (k, γ, dt).
pub fn phase_stats<R: Real>(
    k: f64,
    gamma: f64,
    dt: f64,
    phases: usize,
) -> Result<PhaseStats, CalibrationError> {
    phase_stats_at::<R>(k, gamma, dt, phases, 1.0, [1.0, 0.0, 0.0])
}

/// [`phase_stats`] for collisions at relative speed `v0` along `direction` (the calibration uses
/// speed 1 along x: the linear law makes the result independent of both, which a test checks).
pub fn phase_stats_at<R: Real>(
    k: f64,
    gamma: f64,
    dt: f64,
    phases: usize,
    v0: f64,
    direction: [f64; 3],
) -> Result<PhaseStats, CalibrationError> {
    let max_steps = max_steps_for(k, dt);
    let outcomes: Vec<Option<CollisionOutcome>> = (0..phases)
        .into_par_iter()
        .map(|j| {
            let phase = (j as f64 + 0.5) / phases as f64;
            two_body_collision::<R>(k, gamma, dt, v0, direction, phase, [0.0; 3], max_steps)
        })
        .collect();
    let mut stats = PhaseStats {
        phases,
        mean: 0.0,
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
        contact_steps_min: usize::MAX,
        contact_steps_max: 0,
        steps: 0,
    };
    // Serial sum in phase order: the same result on any number of threads.
    for o in outcomes {
        let o = o.ok_or(CalibrationError::NoSeparation {
            steps: max_steps,
            gamma,
        })?;
        stats.mean += o.restitution;
        stats.min = stats.min.min(o.restitution);
        stats.max = stats.max.max(o.restitution);
        stats.contact_steps_min = stats.contact_steps_min.min(o.contact_steps);
        stats.contact_steps_max = stats.contact_steps_max.max(o.contact_steps);
        stats.steps += o.steps as u64;
    }
    stats.mean /= phases as f64;
    Ok(stats)
}

/// Steps that surely cover approach, contact and separation: two of free flight plus ten
/// undamped contact times.
fn max_steps_for(k: f64, dt: f64) -> usize {
    let t_free = std::f64::consts::PI / (k / M_EFF).sqrt();
    (10.0 * t_free / dt).ceil() as usize + 4
}

/// A calibrated contact law: what the engine runs with, and what it was measured to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// The asked restitution e.
    pub e: f64,
    /// The nominal contact time t_c (from the softness).
    pub t_c: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// The time step dt = t_c/S.
    pub dt: f64,
    /// Spring constant k (nominal, unchanged by the calibration).
    pub k: f64,
    /// The calibrated damping rate γ.
    pub gamma: f64,
    /// The continuous-time γ = −2 ln(e)/t_c.
    pub gamma_nominal: f64,
    /// Restitution over the phase with the calibrated γ.
    pub calibrated: PhaseStats,
    /// Restitution over the phase with the nominal γ (the uncalibrated formula's error).
    pub nominal: PhaseStats,
    /// `f32` or `f64`: the precision the trials ran in.
    pub precision: &'static str,
    /// Phase-averaged trials run (each [`PhaseStats`] one), the nominal one included.
    pub trials: usize,
    /// Two-body steps integrated over all trials: the calibration's cost (about 20 ns each on
    /// one core in f64).
    pub steps: u64,
}

impl Calibration {
    /// γ_calibrated / γ_nominal (1 at e = 1, where both are 0).
    pub fn gamma_factor(&self) -> f64 {
        if self.gamma_nominal == 0.0 {
            1.0
        } else {
            self.gamma / self.gamma_nominal
        }
    }

    /// The phase spread of the realised restitution relative to what it disturbs: the outgoing
    /// normal speed (spread/e) and the energy a collision dissipates (2e·spread/(1 − e²), the
    /// spread of 1 − e_r²); the larger of the two. 0 at e = 1 (no dashpot; the elastic error is
    /// the energy test's business).
    pub fn relative_spread(&self) -> f64 {
        if self.e >= 1.0 {
            return 0.0;
        }
        let spread = self.calibrated.spread();
        (spread / self.e).max(2.0 * self.e * spread / (1.0 - self.e * self.e))
    }

    /// The steps per contact at which [`Self::relative_spread`] falls to
    /// [`MAX_RELATIVE_PHASE_SPREAD`], from spread ∝ 1/S (measured; near e = 1 the spread falls
    /// faster, so this is an upper estimate), rounded up; `None` when it already does.
    pub fn steps_needed(&self) -> Option<f64> {
        let r = self.relative_spread();
        (r > MAX_RELATIVE_PHASE_SPREAD)
            .then(|| (self.steps_per_contact * r / MAX_RELATIVE_PHASE_SPREAD).ceil())
    }

    /// The calibrated law.
    pub fn law(&self) -> SpringDashpot {
        SpringDashpot {
            k: self.k,
            gamma: self.gamma,
        }
    }
}

/// Calibrate γ for restitution `e`, contact time `t_c` and `steps_per_contact` S in precision `R`,
/// with [`CALIBRATION_PHASES`] phases.
pub fn calibrate<R: Real>(
    e: f64,
    t_c: f64,
    steps_per_contact: f64,
) -> Result<Calibration, CalibrationError> {
    calibrate_with_phases::<R>(e, t_c, steps_per_contact, CALIBRATION_PHASES)
}

/// [`calibrate`] with a chosen number of phases.
pub fn calibrate_with_phases<R: Real>(
    e: f64,
    t_c: f64,
    steps_per_contact: f64,
    phases: usize,
) -> Result<Calibration, CalibrationError> {
    if !(e > 0.0 && e <= 1.0) {
        return Err(CalibrationError::Restitution { e });
    }
    if steps_per_contact.is_nan()
        || steps_per_contact < MIN_STEPS_PER_CONTACT
        || !steps_per_contact.is_finite()
    {
        return Err(CalibrationError::TooFewSteps {
            s: steps_per_contact,
        });
    }
    if !(t_c > 0.0 && t_c.is_finite()) {
        return Err(CalibrationError::ContactTime { t_c });
    }
    let dt = t_c / steps_per_contact;
    let nominal_law = SpringDashpot::nominal(e, t_c);
    let k = nominal_law.k;
    let (mut trials, mut steps) = (0usize, 0u64);
    let mut mean = |gamma: f64| {
        let stats = phase_stats::<R>(k, gamma, dt, phases)?;
        trials += 1;
        steps += stats.steps;
        Ok::<_, CalibrationError>(stats)
    };
    let nominal = mean(nominal_law.gamma)?;
    let mut result = Calibration {
        e,
        t_c,
        steps_per_contact,
        dt,
        k,
        gamma: nominal_law.gamma,
        gamma_nominal: nominal_law.gamma,
        calibrated: nominal,
        nominal,
        precision: R::NAME,
        trials: 0,
        steps: 0,
    };
    if e == 1.0 {
        // Elastic: no dashpot at all, so energy is conserved by the spring alone; there is
        // nothing to calibrate (the phase average is 1 up to the O(1/S²) Verlet error).
        result.trials = 1;
        result.steps = nominal.steps;
        return Ok(result);
    }
    // The root of f(γ) = e̅(γ) − e, which decreases with γ, by a safeguarded secant (Illinois)
    // in a bracket [lo, hi] with f(lo) > 0 > f(hi). f is nearly linear in γ (the discrete bias
    // is a smooth shift of the damping), so the secant lands within the tolerance in a few
    // trials where bisection from [0, γ_critical/2] took 25–60: at e → 1 the root, about
    // −2 ln e/t_c, is 10⁻⁶ of that bracket (56 s of calibrations at e = 0.999999, issue 19).
    // Bracket: f(0) (elastic, e̅ ≈ 1, measured because 1 − e can be as small as its Verlet
    // error) and the nominal γ; the upper end doubles, at most half-way to critical damping
    // 2√(k/m_eff) (beyond it the overlap never returns to zero and no collision ends), until
    // f < 0.
    let gamma_critical = 2.0 * (k / M_EFF).sqrt();
    let (mut lo, mut f_lo) = (0.0, mean(0.0)?.mean - e);
    let (mut hi, mut hi_stats) = (nominal_law.gamma, nominal);
    let mut widenings = 0;
    while hi_stats.mean > e {
        widenings += 1;
        (lo, f_lo) = (hi, hi_stats.mean - e);
        hi = (2.0 * hi).min(hi + 0.5 * (gamma_critical - hi));
        hi_stats = match mean(hi) {
            Ok(stats) if widenings < 60 => stats,
            _ => {
                return Err(CalibrationError::NotReached {
                    e,
                    reached: hi_stats.mean,
                    precision: R::NAME,
                })
            }
        };
    }
    let mut f_hi = hi_stats.mean - e;
    let mut best = (f_hi.abs(), hi, hi_stats);
    // Which end moved last (Illinois: halve the other end's f when one end keeps moving).
    let mut side = 0i8;
    for _ in 0..60 {
        // Resolution beyond 1e-3 of the tolerance is spent on round-off. The phase mean is a
        // staircase at fine scale (each phase's collision gains or loses a step at some γ: steps
        // of about 0.7e/S/phases, 2e-7 at e = 0.05, S = 10), where the secant can only shrink the
        // bracket: a γ resolved to 1e-9 moves e̅ by less than 1e-9.
        if best.0 < 1e-3 * CALIBRATION_TOLERANCE || hi - lo < 1e-9 * hi {
            break;
        }
        let secant = hi - f_hi * (hi - lo) / (f_hi - f_lo);
        // Inside the bracket, or bisect (round-off in f can put the secant outside).
        let mid = if secant > lo && secant < hi {
            secant
        } else {
            0.5 * (lo + hi)
        };
        let stats = mean(mid)?;
        let err = stats.mean - e;
        if err.abs() < best.0 {
            best = (err.abs(), mid, stats);
        }
        if err > 0.0 {
            (lo, f_lo) = (mid, err);
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            (hi, f_hi) = (mid, err);
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    result.gamma = best.1;
    result.calibrated = best.2;
    result.trials = trials;
    result.steps = steps;
    if best.0 > CALIBRATION_TOLERANCE {
        return Err(CalibrationError::NotReached {
            e,
            reached: best.2.mean,
            precision: R::NAME,
        });
    }
    Ok(result)
}
