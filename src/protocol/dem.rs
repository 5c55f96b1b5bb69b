//! The run protocol on the soft-sphere engines (dem-cpu, dem-gpu): the same scenes, initial
//! state, melt, samples, observers and [`RunRecord`] as [`super::run_edmd`].
//!
//! **Melt.** The elastic melt is run by edmd at e = 1 and its final state handed to the dem
//! engine. At e = 1 edmd is exact (no softness error, energy conserved to round-off) and fast
//! (10 cpp of N = 2096 take milliseconds, where dem at ε = 0.01, S = 50 needs 5 000 steps per
//! cpp), and every engine then starts its dissipative run from the *same* melted state for a
//! given seed, so dem and edmd runs are comparable replica by replica. The handed-over state has
//! no overlaps (hard spheres at most touch).
//!
//! **Clock and samples.** cpp is the dem collision counter (a new overlap after a drift counts
//! one collision, DESIGN §4) since the hand-over. The engine advances in blocks of its check
//! interval (10 steps) until every replica has reached the next sample's cpp; a sample is taken
//! at the cpp actually reached (at most one block past the target: about 0.002 cpp at ε = 0.01,
//! S = 50). Velocities are rescaled to T0 at every check (every 10 steps), which keeps ε fixed;
//! physical time and temperature come from the engine's cumulative factor.
//!
//! **Batches.** An engine may hold B replicas (dem-gpu's batch). Each replica has its own
//! observers and record; the batch advances until the slowest replica reaches the target, so the
//! others sample slightly past it. dem-cpu runs one replica per engine.

use std::time::Instant;

use super::{Observer, Progress, ProtocolError, Row, RunRecord, Sample, Scene, Timing, T0};
use crate::dem::calibration::{
    calibrate_with_phases, contact_time_for_softness, CalibrationError, CALIBRATION_PHASES,
    MAX_RELATIVE_PHASE_SPREAD,
};
use crate::dem::cpu::{DemConfig, DemCpu, MAX_OVERLAP};
use crate::dem::real::Real;
use crate::dem::real::{
    f32_energy_error_per_contact, f32_resolution_ratio, ulp_f32,
    F32_MAX_ERROR_FRACTION_OF_DISSIPATION, F32_MAX_RESOLUTION_RATIO,
};
use crate::edmd::{CalendarQueue, Edmd, EdmdConfig, EdmdError, RunEnd};
use crate::error::InputError;
use crate::spectra::Spectra;
use crate::state::{initial_state, ParticleState};

/// Shells the engines' own spectra cover (as [`super::observers::SHELLS`]).
pub const SHELLS: usize = super::observers::SHELLS;

/// Float precision of a dem run (`--precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemPrecision {
    /// 32-bit floats.
    F32,
    /// 64-bit floats.
    F64,
}

impl DemPrecision {
    /// "f32" or "f64", as in result.json.
    pub fn name(self) -> &'static str {
        match self {
            DemPrecision::F32 => "f32",
            DemPrecision::F64 => "f64",
        }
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
    pub precision: DemPrecision,
    /// Neighbour-list capacity per particle (`--max-neighbours`); `None`: the engine's default.
    pub max_neighbours: Option<u32>,
}

impl DemSettings {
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
        DemPrecision::F32 => calibrate_with_phases::<f32>(e, t_c, s, phases),
        DemPrecision::F64 => calibrate_with_phases::<f64>(e, t_c, s, phases),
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
    if settings.precision == DemPrecision::F32 {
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

/// A dem engine holding one or more replicas, as the protocol drives it.
pub trait DemEngine {
    /// Replicas held.
    fn replicas(&self) -> usize;
    /// Advance until every replica's cpp reaches `cpp`.
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), String>;
    /// cpp of replica `r` since the start.
    fn cpp(&self, r: usize) -> f64;
    /// Collisions of replica `r` since the start.
    fn collisions(&self, r: usize) -> u64;
    /// Physical time of replica `r` since the start.
    fn physical_time(&self, r: usize) -> f64;
    /// ln of replica `r`'s cumulative velocity rescale factor.
    fn log_velocity_scale(&self, r: usize) -> f64;
    /// Engine (rescaled) temperature of replica `r` at the last check.
    fn temperature(&self, r: usize) -> f64;
    /// Every replica's state (rescaled velocities).
    fn states(&mut self) -> Result<Vec<ParticleState>, String>;
    /// Every replica's spectra of shells 1..=[`SHELLS`] when the engine computes them itself;
    /// `None`: the observers compute them from the states.
    fn spectra(&mut self) -> Result<Option<Vec<Spectra>>, String> {
        Ok(None)
    }
    /// a2 of replica `r` now, where the engine computes it itself (dem-gpu: from moments summed
    /// on the device); `None`: from the state.
    fn a2(&self, _r: usize) -> Option<f64> {
        None
    }
    /// Steps taken.
    fn steps(&self) -> u64;
    /// Time step (engine units).
    fn dt(&self) -> f64;
    /// Cells per side of the binning grid.
    fn cells_per_side(&self) -> u32;
}

/// dem-cpu as a one-replica [`DemEngine`].
#[derive(Debug)]
pub struct CpuEngine<R: Real>(pub DemCpu<R>);

impl<R: Real> DemEngine for CpuEngine<R> {
    fn replicas(&self) -> usize {
        1
    }
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), String> {
        self.0
            .advance_to_cpp(cpp, u64::MAX)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
    fn cpp(&self, _r: usize) -> f64 {
        self.0.cpp()
    }
    fn collisions(&self, _r: usize) -> u64 {
        self.0.collisions()
    }
    fn physical_time(&self, _r: usize) -> f64 {
        self.0.physical_time()
    }
    fn log_velocity_scale(&self, _r: usize) -> f64 {
        self.0.log_velocity_scale()
    }
    fn temperature(&self, _r: usize) -> f64 {
        self.0.temperature()
    }
    fn states(&mut self) -> Result<Vec<ParticleState>, String> {
        Ok(vec![self.0.to_state()])
    }
    fn steps(&self) -> u64 {
        self.0.steps()
    }
    fn dt(&self) -> f64 {
        self.0.setup().dt
    }
    fn cells_per_side(&self) -> u32 {
        self.0.setup().grid.cells_per_side
    }
}

/// A dem-cpu engine for `state` with `settings` (f32 or f64).
pub fn cpu_engine(
    state: &ParticleState,
    e: f64,
    settings: &DemSettings,
) -> Result<Box<dyn DemEngine>, ProtocolError> {
    fn make<R: Real + 'static>(
        state: &ParticleState,
        config: &DemConfig,
        cap: Option<u32>,
    ) -> Result<Box<dyn DemEngine>, ProtocolError> {
        let mut engine =
            DemCpu::<R>::new(state, config).map_err(|e| ProtocolError::Dem(e.to_string()))?;
        if let Some(c) = cap {
            engine.set_neighbour_capacity(c);
        }
        Ok(Box::new(CpuEngine(engine)))
    }
    let config = settings.config(e);
    match settings.precision {
        DemPrecision::F32 => make::<f32>(state, &config, settings.max_neighbours),
        DemPrecision::F64 => make::<f64>(state, &config, settings.max_neighbours),
    }
}

/// The initial state of replica seed `seed` after the elastic melt (run by edmd at e = 1, see the
/// module documentation), at exactly T0; with `start` (a dump) no melt. Returns the state and the
/// melt's collisions.
pub fn melted_state(
    scene: &Scene,
    seed: u64,
    start: Option<ParticleState>,
) -> Result<(ParticleState, u64), ProtocolError> {
    let (mut state, melt) = match start {
        Some(s) => (s, 0),
        None => {
            let s = initial_state(scene.particles(), scene.phi, T0, seed)?;
            let melt = super::collisions_at(scene.melt_cpp, s.n());
            (s, melt)
        }
    };
    let mut collisions = 0;
    if melt > 0 {
        let mut sim = Edmd::new(&state, EdmdConfig::elastic(), CalendarQueue::new())?;
        if sim.run_collisions(melt, |_| {}) == RunEnd::NoEvents {
            return Err(EdmdError::BoxTooSmall {
                box_length: state.box_length,
            }
            .into());
        }
        collisions = sim.collisions();
        state = sim.state();
    }
    let t = state.temperature();
    if t > 0.0 {
        let f = (T0 / t).sqrt();
        for v in &mut state.velocities {
            *v *= f;
        }
    }
    Ok((state, collisions))
}

/// Run the dissipative part of `scene` on `engine` (made from melted states), one observer list
/// per replica. Returns each replica's record and final state.
pub fn run_dem(
    scene: &Scene,
    engine: &mut dyn DemEngine,
    observers: &mut [Vec<Box<dyn Observer>>],
    melt_collisions: &[u64],
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<(RunRecord, ParticleState)>, ProtocolError> {
    let b = engine.replicas();
    assert_eq!(observers.len(), b, "one observer list per replica");
    assert_eq!(melt_collisions.len(), b, "one melt count per replica");
    let clock = Instant::now();
    let mut timings = vec![Timing::default(); b];
    let columns: Vec<String> = observers[0]
        .iter()
        .filter(|o| o.cadence().is_none())
        .flat_map(|o| o.columns())
        .collect();
    let cadences: Vec<Vec<Option<f64>>> = observers
        .iter()
        .map(|os| os.iter().map(|o| o.cadence()).collect())
        .collect();
    let mut next_own: Vec<Vec<u64>> = cadences.iter().map(|c| vec![0; c.len()]).collect();
    let mut rows: Vec<Vec<Row>> = vec![Vec::new(); b];
    let mut next_sample = 0u64;
    let mut engine_s = 0.0;
    let mut states: Vec<ParticleState> = Vec::new();
    // Steps at the last sample and at the last state readback (they differ only where the
    // engine gives a2 and the spectra itself).
    let (mut sampled_at, mut read_at) = (None, None);
    loop {
        let target = next_sample as f64 * scene.sample_every;
        let least = (0..b).map(|r| engine.cpp(r)).fold(f64::INFINITY, f64::min);
        let regular = least >= target;
        let due: Vec<Vec<bool>> = (0..b)
            .map(|r| {
                cadences[r]
                    .iter()
                    .zip(&next_own[r])
                    .map(|(c, &k)| {
                        c.is_some_and(|c| c.is_finite() && engine.cpp(r) >= k as f64 * c)
                    })
                    .collect()
            })
            .collect();
        let own_due = due.iter().flatten().any(|&d| d);
        if regular || own_due {
            let t_obs = Instant::now();
            let spectra = if regular {
                engine.spectra().map_err(ProtocolError::Dem)?
            } else {
                None
            };
            // Where the engine gives a2 and the spectra (dem-gpu, on the device), the state is read
            // back only for the first and last samples and for own-cadence observers (dumps);
            // the other samples see a state without particles, which the spectra observer does
            // not read when it is handed the spectra.
            let a2: Option<Vec<f64>> = (0..b).map(|r| engine.a2(r)).collect();
            let read = states.is_empty()
                || least >= scene.cpp
                || own_due
                || a2.is_none()
                || (regular && spectra.is_none());
            sampled_at = Some(engine.steps());
            if read {
                states = engine.states().map_err(ProtocolError::Dem)?;
                read_at = sampled_at;
            }
            let blank: Vec<ParticleState> = if read {
                Vec::new()
            } else {
                let empty = |s: &ParticleState| ParticleState {
                    box_length: s.box_length,
                    positions: Vec::new(),
                    velocities: Vec::new(),
                };
                states.iter().map(empty).collect()
            };
            let shown = if read { &states } else { &blank };
            for r in 0..b {
                let scale = engine.log_velocity_scale(r).exp();
                let state = &shown[r];
                let sample = Sample {
                    index: next_sample as usize,
                    cpp: engine.cpp(r),
                    collisions: engine.collisions(r),
                    time: engine.physical_time(r),
                    temperature: engine.temperature(r) / (scale * scale),
                    a2: a2.as_ref().map_or_else(|| state.a2(), |a| a[r]),
                    state,
                    velocity_scale: scale,
                    spectra: spectra.as_ref().map(|s| &s[r]),
                };
                let mut extra = Vec::with_capacity(columns.len());
                for (k, o) in observers[r].iter_mut().enumerate() {
                    let call = match cadences[r][k] {
                        None => regular,
                        Some(_) => due[r][k],
                    };
                    if !call {
                        continue;
                    }
                    let values = o
                        .sample(&sample)
                        .map_err(|message| ProtocolError::Observer {
                            name: o.name().to_string(),
                            message,
                        })?;
                    if cadences[r][k].is_none() {
                        extra.extend(values);
                    } else {
                        next_own[r][k] += 1;
                    }
                }
                if regular {
                    rows[r].push(Row {
                        cpp: sample.cpp,
                        time: sample.time,
                        temperature: sample.temperature,
                        a2: sample.a2,
                        collisions: sample.collisions,
                        events: engine.steps(),
                        extra,
                    });
                }
            }
            if regular {
                next_sample += 1;
            }
            let spent = t_obs.elapsed().as_secs_f64();
            for t in &mut timings {
                t.observers_s += spent / b as f64;
            }
        }
        if least >= scene.cpp {
            break;
        }
        let sample_at = next_sample as f64 * scene.sample_every;
        let own = (0..b)
            .flat_map(|r| {
                cadences[r]
                    .iter()
                    .zip(&next_own[r])
                    .filter_map(|(c, &k)| c.filter(|c| c.is_finite()).map(|c| k as f64 * c))
                    .collect::<Vec<_>>()
            })
            .fold(f64::INFINITY, f64::min);
        let goal = scene.cpp.min(sample_at).min(own);
        let t_run = Instant::now();
        engine.advance_to_cpp(goal).map_err(ProtocolError::Dem)?;
        engine_s += t_run.elapsed().as_secs_f64();
        let least = (0..b).map(|r| engine.cpp(r)).fold(f64::INFINITY, f64::min);
        let wall = clock.elapsed().as_secs_f64();
        let n = states.first().map_or(1, ParticleState::n) as f64;
        progress(&Progress {
            cpp: least,
            target_cpp: scene.cpp,
            collisions_per_s: if wall > 0.0 {
                least * n * b as f64 / 2.0 / wall
            } else {
                0.0
            },
        });
    }
    if states.is_empty() || read_at != sampled_at {
        states = engine.states().map_err(ProtocolError::Dem)?;
    }
    let mut out = Vec::with_capacity(b);
    for (r, state) in states.into_iter().enumerate() {
        let mut timing = timings[r];
        timing.events_s = engine_s;
        let record = RunRecord {
            n: state.n(),
            box_length: state.box_length,
            cpp_reached: engine.cpp(r),
            collisions: engine.collisions(r),
            events: engine.steps(),
            melt_collisions: melt_collisions[r],
            collapsed: false,
            time: engine.physical_time(r),
            velocity_scale: engine.log_velocity_scale(r).exp(),
            cells_per_side: engine.cells_per_side(),
            queue: "none",
            columns: columns.clone(),
            rows: std::mem::take(&mut rows[r]),
            timing,
        };
        out.push((record, state));
    }
    Ok(out)
}

#[cfg(feature = "gpu")]
pub use gpu_engine::{gpu_engine, GpuEngine};

#[cfg(feature = "gpu")]
mod gpu_engine {
    use std::sync::Arc;

    use super::{DemEngine, DemPrecision, DemSettings, ProtocolError, SHELLS};
    use crate::dem::gpu::{DemGpu, DemKernels};
    use crate::dem::real::Real;
    use crate::gpu::{GpuContext, Precision};
    use crate::spectra::Spectra;
    use crate::state::ParticleState;

    /// dem-gpu (a batch of B replicas) as a [`DemEngine`]; spectra are summed on the device.
    #[derive(Debug)]
    pub struct GpuEngine<R: Real>(pub DemGpu<R>);

    impl<R: Real + bytemuck::Pod> DemEngine for GpuEngine<R> {
        fn replicas(&self) -> usize {
            self.0.replicas()
        }
        fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), String> {
            self.0
                .advance_to_cpp(cpp, u64::MAX)
                .map(|_| ())
                .map_err(|e| e.to_string())
        }
        fn cpp(&self, r: usize) -> f64 {
            self.0.replica_cpp(r)
        }
        fn collisions(&self, r: usize) -> u64 {
            self.0.replica_reduction(r).collisions / 2
        }
        fn physical_time(&self, r: usize) -> f64 {
            self.0.replica_physical_time(r)
        }
        fn log_velocity_scale(&self, r: usize) -> f64 {
            self.0.replica_log_velocity_scale(r)
        }
        fn temperature(&self, r: usize) -> f64 {
            self.0.replica_temperature(r)
        }
        fn states(&mut self) -> Result<Vec<ParticleState>, String> {
            self.0.to_states().map_err(|e| e.to_string())
        }
        fn a2(&self, r: usize) -> Option<f64> {
            Some(self.0.replica_a2(r))
        }
        fn spectra(&mut self) -> Result<Option<Vec<Spectra>>, String> {
            let a = self
                .0
                .replica_amplitudes(SHELLS)
                .map_err(|e| e.to_string())?;
            Ok(Some(a.iter().map(|a| a.spectra()).collect()))
        }
        fn steps(&self) -> u64 {
            self.0.steps()
        }
        fn dt(&self) -> f64 {
            self.0.setup().dt
        }
        fn cells_per_side(&self) -> u32 {
            self.0.setup().grid.cells_per_side
        }
    }

    /// A dem-gpu engine for the batch `states` on `ctx` (the caller has checked that the adapter
    /// supports the precision).
    pub fn gpu_engine(
        ctx: &GpuContext,
        states: &[ParticleState],
        e: f64,
        settings: &DemSettings,
    ) -> Result<Box<dyn DemEngine>, ProtocolError> {
        fn make<R: Real + bytemuck::Pod + 'static>(
            ctx: &GpuContext,
            precision: Precision,
            states: &[ParticleState],
            e: f64,
            settings: &DemSettings,
        ) -> Result<Box<dyn DemEngine>, ProtocolError> {
            let dem = |e: String| ProtocolError::Dem(e);
            let kernels =
                Arc::new(DemKernels::new(ctx, precision).map_err(|e| dem(e.to_string()))?);
            let mut engine = DemGpu::<R>::new_batch(ctx, kernels, states, &settings.config(e))
                .map_err(|e| dem(e.to_string()))?;
            if let Some(c) = settings.max_neighbours {
                engine
                    .set_neighbour_capacity(c)
                    .map_err(|e| dem(e.to_string()))?;
            }
            Ok(Box::new(GpuEngine(engine)))
        }
        match settings.precision {
            DemPrecision::F32 => make::<f32>(ctx, Precision::F32, states, e, settings),
            DemPrecision::F64 => make::<f64>(ctx, Precision::F64, states, e, settings),
        }
    }
}
