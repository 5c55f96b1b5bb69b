//! The run protocol on the soft-sphere engines (dem-cpu, dem-gpu): their settings, checked
//! before any work, on the same scenes, samples, observers and [`super::RunRecord`] as edmd.
//!
//! **Melt.** The elastic melt is run by edmd at e = 1 and its final state handed to the dem
//! engine (`crate::engine::edmd::melted_state` says why).
//!
//! **Clock and samples.** cpp is the dem collision counter (a new overlap after a drift counts
//! one collision, docs/model.md §4) since the hand-over. The engine advances in blocks of its check
//! interval (10 steps) until every replica has reached the next sample's cpp; a sample is taken
//! at the cpp actually reached (at most one block past the target: about 0.002 cpp at ε = 0.01,
//! S = 50). Velocities are rescaled to T0 at every check (every 10 steps), which keeps ε fixed;
//! physical time and temperature come from the engine's cumulative factor.
//!
//! **Batches.** An engine may hold B replicas (dem-gpu's batch). Each replica has its own
//! observers and record; the batch advances until the slowest replica reaches the target, so the
//! others sample slightly past it. dem-cpu runs one replica per engine.

use super::engine::{DemKeys, EngineKind};
use super::{Scene, T0};
use crate::dem::calibration::{
    calibrate_with_phases, contact_time_for_softness, CalibrationError, CALIBRATION_PHASES,
    MAX_RELATIVE_PHASE_SPREAD,
};
use crate::dem::config::{DemConfig, DEFAULT_SOFTNESS, DEFAULT_STEPS_PER_CONTACT, MAX_OVERLAP};
use crate::dem::real::{
    f32_energy_error_per_contact, f32_resolution_ratio, ulp_f32,
    F32_MAX_ERROR_FRACTION_OF_DISSIPATION, F32_MAX_RESOLUTION_RATIO,
};
use crate::error::InputError;
use crate::precision::Precision;

/// `--max-neighbours`: at least 1 where given (shared by every command that takes it).
pub fn check_max_neighbours(max_neighbours: Option<u32>) -> Result<(), InputError> {
    if max_neighbours == Some(0) {
        return Err(InputError::new("--max-neighbours", "must be at least 1"));
    }
    Ok(())
}

/// The precision a dem engine runs at when `--precision` is not given: f32 on dem-gpu (every
/// adapter has it; f64 runs at a fraction of the rate on most GPUs), f64 on dem-cpu (as fast as
/// f32 there, BENCHMARKS.md).
pub fn default_precision(engine: EngineKind) -> Precision {
    match engine {
        EngineKind::DemGpu => Precision::F32,
        _ => Precision::F64,
    }
}

/// The dem options of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemSettings {
    /// Softness ε = t_c/t_E (`--softness`).
    pub softness: f64,
    /// Steps per contact S (`--steps-per-contact`).
    pub steps_per_contact: f64,
    /// Float precision (`--precision`).
    pub precision: Precision,
    /// Neighbour-list capacity per particle (`--max-neighbours`); `None`: the engine's default.
    pub max_neighbours: Option<u32>,
}

impl DemSettings {
    /// (ε, S, precision): the point a bench record or a trade row names.
    pub fn point(&self) -> (f64, f64, Precision) {
        (self.softness, self.steps_per_contact, self.precision)
    }

    /// The settings from `--softness`, `--steps-per-contact`, `--precision` and
    /// `--max-neighbours` (each `None`: the default, the precision's per engine), checked (one
    /// line naming the option); shared by `run`, `scan` and `bench`.
    pub fn from_options(
        softness: Option<f64>,
        steps_per_contact: Option<f64>,
        precision: Option<Precision>,
        max_neighbours: Option<u32>,
        engine: EngineKind,
    ) -> Result<Self, InputError> {
        let softness = softness.unwrap_or(DEFAULT_SOFTNESS);
        if !(softness > 0.0 && softness <= 1.0) {
            return Err(InputError::new(
                "--softness",
                format!("{softness} is outside the allowed range (0, 1]"),
            ));
        }
        let s = steps_per_contact.unwrap_or(DEFAULT_STEPS_PER_CONTACT);
        if !(5.0..=100_000.0).contains(&s) {
            return Err(InputError::new(
                "--steps-per-contact",
                format!("{s} is outside the allowed range [5, 100000]"),
            ));
        }
        check_max_neighbours(max_neighbours)?;
        Ok(DemSettings {
            softness,
            steps_per_contact: s,
            precision: precision.unwrap_or_else(|| default_precision(engine)),
            max_neighbours,
        })
    }

    /// The result keys of a dem run with these settings.
    pub fn keys(&self, steps: u64, dt: f64, batch_replicas: usize) -> DemKeys {
        DemKeys {
            steps,
            dt,
            softness: self.softness,
            steps_per_contact: self.steps_per_contact,
            precision: self.precision,
            max_neighbours: self.max_neighbours,
            batch_replicas,
            melt_engine: "edmd",
        }
    }

    /// The engine configuration for restitution `e` (rescaling to T0 every 10 steps).
    pub fn config(&self, e: f64) -> DemConfig {
        DemConfig {
            e,
            softness: self.softness,
            steps_per_contact: self.steps_per_contact,
            skin: None,
            t0: T0,
            rescale: true,
            check_every: 10,
        }
    }
}

/// The limits of a dem run that can be known before any work (docs/extremes.md): `Err` refuses
/// it (one line naming the option to change), `Ok` holds the warnings to print. Checks, in the
/// run's precision, with `scene` resolved (its L is the box the run will have):
///
/// - the softness against the density: a pair meeting at the thermal speed must not overlap by
///   more than [`MAX_OVERLAP`] (refused naming `--softness`, with the largest ε that passes);
/// - the calibration itself (about 0.1 s): where a test collision does not end or the phase mean
///   cannot reach e, the time step is too large for the contact: refused naming
///   `--steps-per-contact` with the least S that calibrates (e = 0.05 needs 6: at S = 5 its
///   dashpot over-damps the discrete collision);
/// - the phase spread of the realised restitution against [`MAX_RELATIVE_PHASE_SPREAD`]: a
///   warning naming `--steps-per-contact` with the S that meets it;
/// - f32's resolution of the box against the step ([`f32_resolution_ratio`]): refused above
///   [`F32_MAX_RESOLUTION_RATIO`], a warning where its energy error per contact exceeds
///   [`F32_MAX_ERROR_FRACTION_OF_DISSIPATION`] of 1 − e², both naming `--precision`.
pub fn check_settings(scene: &Scene, settings: &DemSettings) -> Result<Vec<String>, InputError> {
    // The soft-sphere engines rescale when T can have fallen by 1% (src/dem/rescaling.rs: each
    // rescale of a spring gas costs energy, so they rescale as seldom as the cooling allows); a
    // scene's `rescale_every` is edmd's, and would be silently ignored here.
    if scene.rescale_every != Scene::default().rescale_every {
        return Err(InputError::new(
            "rescale_every",
            format!(
                "{} cpp applies to edmd only: dem-cpu and dem-gpu rescale to T0 when T can have \
                 fallen by 1% (src/dem/rescaling.rs); remove it from the scene or use --backend edmd",
                scene.rescale_every
            ),
        ));
    }
    let e = scene.e;
    let s = settings.steps_per_contact;
    let t_c = contact_time_for_softness(settings.softness, scene.phi, T0);
    let box_length = scene
        .l_over_d
        .unwrap_or_else(|| crate::state::box_length_for(scene.particles(), scene.phi));
    // A pair meeting at the thermal speed √T0 overlaps by up to √T0·t_c/π (undamped; less with
    // the dashpot). Beyond MAX_OVERLAP the engine would stop at the first such contact, and the
    // two-body trials of the calibration (at unit speed) pass through each other: the springs
    // are too soft for this density (t_E, hence t_c = ε t_E, grows like 1/φ).
    let overlap = T0.sqrt() * t_c / std::f64::consts::PI;
    if overlap > MAX_OVERLAP {
        let softness_max = settings.softness * MAX_OVERLAP / overlap;
        return Err(InputError::new(
            "--softness",
            format!(
                "{} at phi = {} gives the contact time t_c = {t_c:.3}, in which a pair meeting at the thermal speed overlaps by {overlap:.2} d, beyond the {MAX_OVERLAP} d the engine stops at: use --softness {softness_max:.3} or less",
                settings.softness, scene.phi
            ),
        ));
    }
    let calibrate_in = |s: f64, phases: usize| match settings.precision {
        Precision::F32 => calibrate_with_phases::<f32>(e, t_c, s, phases),
        Precision::F64 => calibrate_with_phases::<f64>(e, t_c, s, phases),
    };
    let cal = match calibrate_in(s, CALIBRATION_PHASES) {
        Ok(cal) => cal,
        Err(CalibrationError::Restitution { .. }) => {
            return Err(InputError::new("--e", format!("{e} must lie in (0, 1]")))
        }
        Err(CalibrationError::ContactTime { t_c }) => {
            return Err(InputError::new(
                "--softness",
                format!("gives the contact time {t_c}, which must be positive and finite"),
            ))
        }
        Err(err) => {
            // The least S that calibrates, by whole steps (a few cheap trials: each one
            // that fails ends within ~S steps per phase).
            let least = (1..=64)
                .map(|k| s.floor() + k as f64)
                .find(|&s| calibrate_in(s, 256).is_ok());
            let limit = least.map_or_else(|| "far more".to_string(), |l| format!("at least {l}"));
            return Err(InputError::new(
                "--steps-per-contact",
                format!(
                    "{s} steps per contact make the time step t_c/S too large for the contact at e = {e} ({err}); this e needs {limit}"
                ),
            ));
        }
    };
    let mut warnings = Vec::new();
    warnings.extend(crate::dem::accuracy::accuracy_warnings(
        scene.phi,
        scene.particles(),
        settings.softness,
    ));
    if let Some(estimate) = cal.steps_needed() {
        // The estimate assumes spread ∝ 1/S; near e = 1 it falls faster, so search below it
        // (calibrations with 256 phases, a few hundredths of a second each).
        let fine = |s: f64| {
            calibrate_in(s, 256).is_ok_and(|c| c.relative_spread() <= MAX_RELATIVE_PHASE_SPREAD)
        };
        let (mut lo, mut hi) = (s.floor(), estimate);
        while !fine(hi) && hi < 1e5 {
            (lo, hi) = (hi, 2.0 * hi);
        }
        while hi - lo > 1.0 {
            let mid = (0.5 * (lo + hi)).floor();
            if fine(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let spread = cal.calibrated.spread();
        let what = if spread / e >= cal.relative_spread() {
            format!(
                "the restitution of a collision varies by ±{:.0}% of e",
                50.0 * spread / e
            )
        } else {
            format!(
                "the energy a collision dissipates, 1 − e², varies by ±{:.0}% (phases up to {:.5} {})",
                50.0 * cal.relative_spread(),
                cal.calibrated.max,
                if cal.calibrated.max > 1.0 {
                    "gain energy"
                } else {
                    "dissipate least"
                }
            )
        };
        warnings.push(format!(
            "--steps-per-contact {s}: at e = {e} {what} with where the contact begins within a step (the mean over phases is calibrated to e; above ±{:.1}% the run is not trusted): use --steps-per-contact {hi} or more",
            50.0 * MAX_RELATIVE_PHASE_SPREAD
        ));
    }
    if settings.precision == Precision::F32 {
        let rho = f32_resolution_ratio(box_length, cal.dt, T0);
        let error = f32_energy_error_per_contact(rho);
        let why = format!(
            "f32 rounds coordinates up to L = {box_length:.1} to {:.1e}, {rho:.3} of the {:.1e} a pair closes per step at the thermal speed (dt = {:.2e}), an energy error of up to {error:.1e} per contact (measured envelope 0.15·√ratio)",
            ulp_f32(box_length),
            T0.sqrt() * cal.dt,
            cal.dt
        );
        if rho > F32_MAX_RESOLUTION_RATIO {
            return Err(InputError::new(
                "--precision",
                format!(
                    "f32 cannot resolve this run: {why}, and above a ratio of {F32_MAX_RESOLUTION_RATIO} collisions stop ending: use --precision f64 (or a larger --softness, fewer --steps-per-contact, a smaller box)"
                ),
            ));
        }
        let dissipation = 1.0 - e * e;
        if e >= 1.0 {
            // No dissipation to compare with: warn where f32's error per contact is 50× f64's
            // (1.9e-5 at S = 50).
            if error > 1e-3 {
                warnings.push(format!(
                "--precision f32: {why}; an elastic run (e = 1) conserves energy to about 2e-5 per contact in f64 at S = 50: use --precision f64 for energy conservation"
                ));
            }
        } else if error > F32_MAX_ERROR_FRACTION_OF_DISSIPATION * dissipation {
            warnings.push(format!(
                "--precision f32: {why}, more than {:.0}% of the {dissipation:.3} of the normal energy a collision at e = {e} dissipates: use --precision f64 for this run",
                100.0 * F32_MAX_ERROR_FRACTION_OF_DISSIPATION
            ));
        }
    }
    Ok(warnings)
}
