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
use crate::dem::cpu::{DemConfig, DemCpu};
use crate::dem::real::Real;
use crate::edmd::{CalendarQueue, Edmd, EdmdConfig, EdmdError, RunEnd};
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
        self.0.dt()
    }
    fn cells_per_side(&self) -> u32 {
        self.0.grid().cells_per_side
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
            self.0.dt()
        }
        fn cells_per_side(&self) -> u32 {
            self.0.grid().cells_per_side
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
