//! The run protocol of the paper (DESIGN §1, §3): initial state, elastic melt, dissipation with
//! velocity rescaling to T0 (the cumulative factor kept, so that physical time and temperature
//! are reconstructed), the clock in collisions per particle (cpp), samples for the observers, and
//! the end at the requested cpp or at inelastic collapse.
//!
//! Rescaling convention: engine velocities are v_engine = S·v_physical with S the product of all
//! rescale factors so far. Positions are the same, so an engine time step dt is a physical step
//! S·dt, and T_physical = T_engine/S². For hard spheres this is exact (the collision sequence is
//! unchanged; tested), and it keeps the engine's numbers near 1 however far the gas has cooled.

pub mod dem;
pub mod growth_sampling;
pub mod mode_energy;
pub mod observers;
pub mod output;
pub mod scene;

use std::time::Instant;

use crate::edmd::{
    CalendarQueue, Edmd, EdmdConfig, EdmdError, EventQueue, HeapQueue, QueueKind, RunEnd,
};
use crate::state::{initial_state, ParticleState, StateError};

pub use scene::Scene;

/// Temperature the rescaling keeps (units of m·(d/time)²): the initial temperature.
pub const T0: f64 = 1.0;

/// Failures while running the protocol.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// The initial state could not be built.
    #[error(transparent)]
    State(#[from] StateError),
    /// The engine refused the state or configuration.
    #[error(transparent)]
    Engine(#[from] EdmdError),
    /// The soft-sphere engine stopped (the message names the option to change).
    #[error("{0}")]
    Dem(String),
    /// An observer failed.
    #[error("observer {name}: {message}")]
    Observer {
        /// The observer's name.
        name: String,
        /// What went wrong.
        message: String,
    },
}

/// What an observer sees at each sample. It never touches the engine.
#[derive(Debug)]
pub struct Sample<'a> {
    /// Sample number, 0 at the end of the melt.
    pub index: usize,
    /// Collisions per particle since the end of the melt.
    pub cpp: f64,
    /// Collisions since the end of the melt.
    pub collisions: u64,
    /// Physical time since the end of the melt (reconstructed through the rescalings).
    pub time: f64,
    /// Physical temperature.
    pub temperature: f64,
    /// Fourth cumulant a2 of the velocity distribution.
    pub a2: f64,
    /// The state now, with rescaled velocities (T ≈ T0); physical velocities are these divided
    /// by `velocity_scale`.
    pub state: &'a ParticleState,
    /// The cumulative rescale factor S.
    pub velocity_scale: f64,
    /// Shell spectra (shells 1..=4) already computed by the engine (dem-gpu sums the modes on
    /// the device); `None`: observers compute them from `state`.
    pub spectra: Option<&'a crate::spectra::Spectra>,
}

/// A sampling observer: energy, spectra, detector, dumps, pictures.
pub trait Observer {
    /// A short name for errors and the timing report.
    fn name(&self) -> &str;
    /// Extra `timeseries.csv` columns this observer fills at every sample.
    fn columns(&self) -> Vec<String> {
        Vec::new()
    }
    /// `None`: called at every sample (every `sample_every` cpp). `Some(c)`: called every c cpp
    /// instead (from cpp 0; infinite: never), and then it must have no columns.
    fn cadence(&self) -> Option<f64> {
        None
    }
    /// Look at one sample; return one value per column of [`Observer::columns`].
    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String>;
    /// At the end of the run (final state, rescaled velocities): keys to add to `result.json`.
    fn finish(
        &mut self,
        _state: &ParticleState,
        _record: &RunRecord,
    ) -> Result<Vec<(String, serde_json::Value)>, String> {
        Ok(Vec::new())
    }
}

/// One row of the time series.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Collisions per particle.
    pub cpp: f64,
    /// Physical time.
    pub time: f64,
    /// Physical temperature.
    pub temperature: f64,
    /// Fourth cumulant.
    pub a2: f64,
    /// Collisions since the melt.
    pub collisions: u64,
    /// Events since the melt (collisions and cell crossings).
    pub events: u64,
    /// The observers' columns, in order.
    pub extra: Vec<f64>,
}

/// Where the wall-clock time went.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Seconds in the event loop (melt included) and rescalings.
    pub events_s: f64,
    /// Seconds in observers.
    pub observers_s: f64,
    /// Seconds writing outputs (filled in by the writer).
    pub output_s: f64,
}

/// The outcome of one run.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// Particles.
    pub n: usize,
    /// Box side L/d.
    pub box_length: f64,
    /// Collisions per particle reached after the melt.
    pub cpp_reached: f64,
    /// Collisions after the melt.
    pub collisions: u64,
    /// Events after the melt (collisions and cell crossings).
    pub events: u64,
    /// Collisions of the melt.
    pub melt_collisions: u64,
    /// Whether inelastic collapse ended the run.
    pub collapsed: bool,
    /// Physical time at the end.
    pub time: f64,
    /// The cumulative velocity rescale factor S at the end.
    pub velocity_scale: f64,
    /// Cells per side of the engine's grid.
    pub cells_per_side: u32,
    /// The queue used.
    pub queue: &'static str,
    /// The observers' column names.
    pub columns: Vec<String>,
    /// The time series.
    pub rows: Vec<Row>,
    /// Where the time went.
    pub timing: Timing,
}

/// Progress as shown on a terminal.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// cpp reached.
    pub cpp: f64,
    /// cpp asked for.
    pub target_cpp: f64,
    /// Collisions per second of wall time so far (after the melt).
    pub collisions_per_s: f64,
}

/// Run `scene` (resolved) on edmd from `start` (or a fresh state), with the given observers.
pub fn run_edmd(
    scene: &Scene,
    start: Option<ParticleState>,
    observers: &mut [Box<dyn Observer>],
    progress: &mut dyn FnMut(&Progress),
) -> Result<(RunRecord, ParticleState), ProtocolError> {
    match scene.queue {
        QueueKind::Heap => run_with(scene, start, observers, progress, HeapQueue::new()),
        QueueKind::Calendar => run_with(scene, start, observers, progress, CalendarQueue::new()),
    }
}

pub(crate) fn collisions_at(cpp: f64, n: usize) -> u64 {
    (cpp * n as f64 / 2.0).round() as u64
}

fn run_with<Q: EventQueue>(
    scene: &Scene,
    start: Option<ParticleState>,
    observers: &mut [Box<dyn Observer>],
    progress: &mut dyn FnMut(&Progress),
    queue: Q,
) -> Result<(RunRecord, ParticleState), ProtocolError> {
    let queue_name = queue.name();
    let from_dump = start.is_some();
    let state = match start {
        Some(s) => s,
        None => initial_state(scene.particles(), scene.phi, T0, scene.seed)?,
    };
    let n = state.n();
    let mut timing = Timing::default();
    let clock = Instant::now();
    let mut sim = Edmd::new(&state, EdmdConfig::elastic(), queue)?;
    // Melt: elastic collisions so that positions carry the equilibrium pair structure.
    let melt = if from_dump {
        0
    } else {
        collisions_at(scene.melt_cpp, n)
    };
    if sim.run_collisions(melt, |_| {}) == RunEnd::NoEvents && melt > 0 {
        return Err(EdmdError::BoxTooSmall {
            box_length: state.box_length,
        }
        .into());
    }
    let melt_collisions = sim.collisions();
    let melt_events = sim.events();
    // Start the dissipative run at exactly T0 (the melt conserves energy to round-off; a dump may
    // be at any temperature, and its physical T is then reported relative to it).
    let t_start = sim.temperature();
    let mut scale = 1.0;
    if t_start > 0.0 {
        let f = (T0 / t_start).sqrt();
        sim.scale_velocities(f);
    }
    sim.set_restitution(scene.e)?;
    sim.set_tc(scene.tc);
    timing.events_s += clock.elapsed().as_secs_f64();

    let columns: Vec<String> = observers
        .iter()
        .filter(|o| o.cadence().is_none())
        .flat_map(|o| o.columns())
        .collect();
    let mut rows = Vec::new();
    let mut snapshot = ParticleState {
        box_length: state.box_length,
        positions: Vec::new(),
        velocities: Vec::new(),
    };
    let end = collisions_at(scene.cpp, n);
    let mut time = 0.0;
    let mut engine_time_counted = 0.0;
    let (mut next_rescale, mut next_sample) = (1u64, 0u64);
    // Per-observer checkpoints for observers with their own cadence.
    let cadences: Vec<Option<f64>> = observers.iter().map(|o| o.cadence()).collect();
    let mut next_own: Vec<u64> = vec![0; observers.len()];
    let own_at = |k: u64, c: f64| -> u64 {
        if c.is_finite() {
            collisions_at(k as f64 * c, n)
        } else {
            u64::MAX
        }
    };
    let run_clock = Instant::now();
    let mut collapsed = false;
    loop {
        let done = sim.collisions() - melt_collisions;
        let t = sim.time();
        time += scale * (t - engine_time_counted);
        engine_time_counted = t;
        // Sample (before rescaling: the state is the same, only velocities change).
        let sample_at = collisions_at(next_sample as f64 * scene.sample_every, n);
        let regular = done >= sample_at && !collapsed;
        let due: Vec<bool> = cadences
            .iter()
            .zip(&next_own)
            .map(|(c, &k)| !collapsed && c.is_some_and(|c| done >= own_at(k, c)))
            .collect();
        if regular || due.iter().any(|&d| d) {
            let clock = Instant::now();
            sim.write_state(&mut snapshot);
            let t_engine = snapshot.temperature();
            let sample = Sample {
                index: next_sample as usize,
                cpp: 2.0 * done as f64 / n as f64,
                collisions: done,
                time,
                temperature: t_engine / (scale * scale),
                a2: snapshot.a2(),
                state: &snapshot,
                velocity_scale: scale,
                spectra: None,
            };
            let mut extra = Vec::with_capacity(columns.len());
            for (k, o) in observers.iter_mut().enumerate() {
                let call = match cadences[k] {
                    None => regular,
                    Some(_) => due[k],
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
                if cadences[k].is_none() {
                    extra.extend(values);
                } else {
                    next_own[k] += 1;
                }
            }
            if regular {
                rows.push(Row {
                    cpp: sample.cpp,
                    time,
                    temperature: sample.temperature,
                    a2: sample.a2,
                    collisions: done,
                    events: sim.events() - melt_events,
                    extra,
                });
                next_sample += 1;
            }
            timing.observers_s += clock.elapsed().as_secs_f64();
        }
        if collapsed || done >= end {
            break;
        }
        let rescale_at = collisions_at(next_rescale as f64 * scene.rescale_every, n);
        if done >= rescale_at {
            let t_engine = sim.temperature();
            if t_engine > 0.0 {
                let f = (T0 / t_engine).sqrt();
                sim.scale_velocities(f);
                scale *= f;
                engine_time_counted = 0.0;
            }
            next_rescale += 1;
        }
        let sample_at = collisions_at(next_sample as f64 * scene.sample_every, n);
        let rescale_at = collisions_at(next_rescale as f64 * scene.rescale_every, n);
        let own = cadences
            .iter()
            .zip(&next_own)
            .filter_map(|(c, &k)| c.map(|c| own_at(k, c)))
            .min()
            .unwrap_or(u64::MAX);
        let target = end.min(sample_at).min(rescale_at).min(own).max(done + 1);
        let clock = Instant::now();
        let outcome = sim.run_collisions(melt_collisions + target, |_| {});
        timing.events_s += clock.elapsed().as_secs_f64();
        match outcome {
            RunEnd::Reached => {}
            RunEnd::Collapsed => collapsed = true,
            RunEnd::NoEvents => break,
        }
        let wall = run_clock.elapsed().as_secs_f64();
        let done = sim.collisions() - melt_collisions;
        progress(&Progress {
            cpp: 2.0 * done as f64 / n as f64,
            target_cpp: scene.cpp,
            collisions_per_s: if wall > 0.0 { done as f64 / wall } else { 0.0 },
        });
    }
    let done = sim.collisions() - melt_collisions;
    let final_state = sim.state();
    let record = RunRecord {
        n,
        box_length: state.box_length,
        cpp_reached: 2.0 * done as f64 / n as f64,
        collisions: done,
        events: sim.events() - melt_events,
        melt_collisions,
        collapsed,
        time,
        velocity_scale: scale,
        cells_per_side: sim.cells_per_side(),
        queue: queue_name,
        columns,
        rows,
        timing,
    };
    Ok((record, final_state))
}

/// Least-squares slope of ln T against cpp over the rows with `from ≤ cpp ≤ to`: the measured
/// cooling rate is minus this. `None` with fewer than two rows.
pub fn log_temperature_slope(rows: &[Row], from: f64, to: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.cpp >= from && r.cpp <= to && r.temperature > 0.0)
        .map(|r| (r.cpp, r.temperature.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let k = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / k;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / k;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Mean of a2 over the rows with `from ≤ cpp ≤ to`.
pub fn mean_a2(rows: &[Row], from: f64, to: f64) -> Option<f64> {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r.cpp >= from && r.cpp <= to)
        .map(|r| r.a2)
        .collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}
