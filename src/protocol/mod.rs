//! The run protocol of the paper (docs/model.md §1, §3): initial state, elastic melt, dissipation with
//! velocity rescaling to T0 (the cumulative factor kept, so that physical time and temperature
//! are reconstructed), the clock in collisions per particle (cpp), samples for the observers, and
//! the end at the requested cpp or at inelastic collapse.
//!
//! Rescaling convention: engine velocities are v_engine = S·v_physical with S the product of all
//! rescale factors so far. Positions are the same, so an engine time step dt is a physical step
//! S·dt, and T_physical = T_engine/S². For hard spheres this is exact (the collision sequence is
//! unchanged; tested), and it keeps the engine's numbers near 1 however far the gas has cooled.
//!
//! A run continued from a dump ([`start::Origin`], the scene's `origin`) counts on from the
//! dump's cpp, collisions and time, and its S starts at the dump's: the loop adds the origin to
//! what the engine counts from its own start, so engines know nothing of restarts.

pub mod currents;
pub mod dem;
pub mod engine;
pub mod growth_sampling;
pub mod mode_energy;
pub mod observers;
pub mod output;
pub mod scales;
pub mod scene;
pub mod shear_hold;
pub mod start;

use std::time::Instant;

use crate::state::{ParticleState, StateError};

pub use engine::{Engine, EngineError, EngineKeys, EngineKind, Stop};
pub use scene::Scene;

/// Temperature the rescaling keeps (units of m·(d/time)²): the initial temperature.
pub const T0: f64 = 1.0;

/// Failures while running the protocol.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// The initial state could not be built.
    #[error(transparent)]
    State(#[from] StateError),
    /// An engine refused the state or configuration, or failed while running.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// An output file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A scene the run loop cannot run (one line naming the option).
    #[error(transparent)]
    Input(#[from] crate::error::InputError),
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
    /// Fourth cumulant a2 of the velocity distribution (NaN at a sample taken for own-cadence
    /// observers alone where the engine does not give it: no row needs it, and no such observer
    /// reads it).
    pub a2: f64,
    /// The state now, with rescaled velocities (T ≈ T0); physical velocities are these divided
    /// by `velocity_scale`.
    pub state: &'a ParticleState,
    /// The cumulative rescale factor S.
    pub velocity_scale: f64,
    /// ln of the time, the temperature and the rescale factor: exact where the plain values
    /// above have left f64's range ([`scales`]).
    pub ln_time: f64,
    /// ln T (physical).
    pub ln_temperature: f64,
    /// ln S.
    pub ln_velocity_scale: f64,
    /// Shell spectra (shells 1..=4) already computed by the engine (dem-gpu sums the modes on
    /// the device); `None`: observers compute them from `state`.
    pub spectra: Option<&'a crate::spectra::Spectra>,
    /// The collisional change of the currents an observer asked for since its previous call
    /// ([`Observer::impulse_modes`], [`Engine::take_impulse_transfer`]), in the units of
    /// `state`'s velocities; `None` where no observer called at this sample asked.
    pub impulse_transfer: Option<Vec<[rustfft::num_complex::Complex64; 3]>>,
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
    /// Whether the call of an own-cadence observer at `cpp` reads the sample's state. Where no
    /// observer called at a sample without a row does, the loop does not copy the engine's
    /// state for it (the growth sampler's quiet calls): the sample then carries a state without
    /// particles, and `temperature` and `a2` computed from none (NaN where the engine does not
    /// give them). Regular samples always read it (their rows need T and a2).
    fn reads_state(&self, _cpp: f64) -> bool {
        true
    }
    /// The half-space modes (k = 2πn/L) whose collisional current changes this observer reads
    /// from [`Sample::impulse_transfer`]; `None` (the default): none. A run whose engine cannot
    /// sum them is refused.
    fn impulse_modes(&self) -> Option<Vec<[i64; 3]>> {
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
    /// ln of the physical time (−∞ at time 0), exact at any length ([`scales`]).
    pub ln_time: f64,
    /// ln of the physical temperature, exact at any length.
    pub ln_temperature: f64,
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
    /// Collisions of the melt.
    pub melt_collisions: u64,
    /// Whether inelastic collapse ended the run.
    pub collapsed: bool,
    /// Physical time at the end.
    pub time: f64,
    /// The cumulative velocity rescale factor S at the end.
    pub velocity_scale: f64,
    /// ln of `time` and of `velocity_scale`, exact where those have left f64's range.
    pub ln_time: f64,
    /// ln S.
    pub ln_velocity_scale: f64,
    /// Cells per side of the engine's grid.
    pub cells_per_side: u32,
    /// The engine that ran.
    pub engine: EngineKind,
    /// "cpu" for the CPU engines, else the wgpu adapter's name.
    pub adapter: String,
    /// The engine's own result keys.
    pub engine_keys: EngineKeys,
    /// The observers' column names.
    pub columns: Vec<String>,
    /// The time series.
    pub rows: Vec<Row>,
    /// Where the time went.
    pub timing: Timing,
}

impl RunRecord {
    /// The engine's own work after the melt: edmd's events, a dem engine's steps.
    pub fn steps(&self) -> u64 {
        match &self.engine_keys {
            EngineKeys::Edmd { events, .. } => *events,
            EngineKeys::Dem(d) => d.steps,
        }
    }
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

pub(crate) fn collisions_at(cpp: f64, n: usize) -> u64 {
    (cpp * n as f64 / 2.0).round() as u64
}

/// The run loop of every engine: the dissipative part of `scene` on `engine` (made from melted
/// states), one observer list per replica, `melt_collisions` the melt's collisions of each.
/// Samples every `sample_every` cpp (and at each observer's own cadence) once every replica has
/// reached it; returns each replica's record and final state.
pub fn run_engine(
    scene: &Scene,
    engine: &mut dyn Engine,
    observers: &mut [Vec<Box<dyn Observer>>],
    melt_collisions: &[u64],
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<(RunRecord, ParticleState)>, ProtocolError> {
    let none = vec![None; observers.len()];
    run_engine_streaming(scene, engine, observers, melt_collisions, &none, progress)
}

/// [`run_engine`], writing replica r's `timeseries.csv` rows to `timeseries[r]` (when given) as
/// each sample is taken, flushed, so that a run killed part way leaves the rows it had (the
/// caller writes the whole file again at the end, the same text).
pub fn run_engine_streaming(
    scene: &Scene,
    engine: &mut dyn Engine,
    observers: &mut [Vec<Box<dyn Observer>>],
    melt_collisions: &[u64],
    timeseries: &[Option<std::path::PathBuf>],
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<(RunRecord, ParticleState)>, ProtocolError> {
    let mut lists: Vec<&mut [Box<dyn Observer>]> =
        observers.iter_mut().map(|o| o.as_mut_slice()).collect();
    run_engine_with(
        scene,
        engine,
        &mut lists,
        melt_collisions,
        timeseries,
        progress,
    )
}

/// A `timeseries.csv` written row by row as the run goes: append-only, each row whole or not
/// at all ([`crate::atomic::append_whole_line`]; the run's end replaces the file whole).
struct StreamedTimeseries {
    path: std::path::PathBuf,
    file: std::fs::File,
}

impl StreamedTimeseries {
    fn create(path: &std::path::Path, columns: &[String]) -> Result<Self, ProtocolError> {
        let fail = |source| ProtocolError::Write {
            path: path.display().to_string(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(fail)?;
        }
        // Opened for appending (a cut-back append then leaves no hole), emptied first.
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .and_then(|f| f.set_len(0).map(|()| f))
            .map_err(fail)?;
        let mut header = Vec::new();
        if let Err(e) = output::write_timeseries_header(&mut header, columns)
            .and_then(|()| crate::atomic::append_whole_line(&mut file, &header))
        {
            // No header, no file: an empty timeseries.csv is nobody's result.
            let _ = std::fs::remove_file(path);
            return Err(fail(e));
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    fn row(&mut self, row: &Row) -> Result<(), ProtocolError> {
        let mut line = Vec::new();
        output::write_timeseries_row(&mut line, row)
            .and_then(|()| crate::atomic::append_whole_line(&mut self.file, &line))
            .map_err(|source| ProtocolError::Write {
                path: self.path.display().to_string(),
                source,
            })
    }
}

/// The run loop of every engine, paused and resumed where its caller asks: [`run_engine`] runs
/// it to the scene's end in one go, and `bench` times it window by window
/// ([`RunLoop::run_to`]), so that the figures `bench` reports are those of the loop that `run`
/// and `scan` drive. It holds the loop's bookkeeping only; the engine and the observers are
/// handed to each call (the same ones every time), so a caller may hold many loops at once.
pub struct RunLoop {
    scene: Scene,
    replicas: usize,
    clock: Instant,
    timings: Vec<Timing>,
    columns: Vec<String>,
    streams: Vec<Option<StreamedTimeseries>>,
    cadences: Vec<Vec<Option<f64>>>,
    next_own: Vec<Vec<u64>>,
    rows: Vec<Vec<Row>>,
    next_sample: u64,
    engine_s: f64,
    /// The states of the last readback, held only from the sample at the run's end to
    /// [`RunLoop::finish`]; between samples they are emptied to their box length (what a sample
    /// that reads no state shows): a state held beside the engine while it runs would be 48 B
    /// per particle of a large run's peak (issue 25's memory).
    states: Vec<ParticleState>,
    /// Whether `states` hold their particles (from the sample at the end on).
    held: bool,
    melt_collisions: Vec<u64>,
    /// Steps at the last state readback (they differ from the steps at the last sample only
    /// where the engine gives a2 and the spectra itself).
    read_at: Option<u64>,
    /// The shear hold (`scene.hold_shear`, [`shear_hold`]): its wave vectors, the index k of
    /// its next hold (at k·rescale_every cpp of the engine's clock, k ≥ 1), and per replica the
    /// sum of the removals (in equipartition units) and their count since the last row.
    hold: Option<crate::finite_k::fields::ModeSet>,
    next_hold: u64,
    removed: Vec<(f64, u32)>,
    /// Whether the observers' impulse sums ([`Observer::impulse_modes`]) were asked of the
    /// engine (at the first [`RunLoop::run_to`]), and per replica which observers read them
    /// (the sums are taken from the engine only at a sample that calls one).
    impulses_asked: bool,
    impulse_readers: Vec<Vec<bool>>,
}

/// Where [`RunLoop::run_to`] left the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Paused {
    /// Every replica has reached the cpp asked for; the run can go on.
    At,
    /// The run is over: the scene's cpp reached, or the engine stopped ([`Engine::stop`]).
    Over,
}

impl RunLoop {
    /// The loop for the dissipative part of `scene` on `engine` (made from melted states), with
    /// these observer lists (one per replica: their columns and cadences are read here),
    /// `melt_collisions` the melt's collisions of each replica, and replica r's `timeseries.csv`
    /// rows written to `timeseries[r]` (when given) as each sample is taken.
    pub fn new(
        scene: &Scene,
        engine: &dyn Engine,
        observers: &[&mut [Box<dyn Observer>]],
        melt_collisions: &[u64],
        timeseries: &[Option<std::path::PathBuf>],
    ) -> Result<Self, ProtocolError> {
        let b = engine.replicas();
        assert_eq!(
            timeseries.len(),
            b,
            "one timeseries path (or none) per replica"
        );
        assert_eq!(observers.len(), b, "one observer list per replica");
        assert_eq!(melt_collisions.len(), b, "one melt count per replica");
        let clock = Instant::now();
        let hold = match scene.hold_shear {
            Some(k2) if !engine.replaces_velocities() => {
                return Err(crate::error::InputError::new(
                    "--hold-shear",
                    format!(
                        "{k2}: applies to --backend edmd only, not {}",
                        engine.kind().name()
                    ),
                )
                .into())
            }
            Some(k2) => Some(shear_hold::check("--hold-shear", k2, scene.particles())?),
            None => None,
        };
        let mut columns: Vec<String> = observers[0]
            .iter()
            .filter(|o| o.cadence().is_none())
            .flat_map(|o| o.columns())
            .collect();
        if hold.is_some() {
            columns.push(shear_hold::COLUMN.to_string());
        }
        let streams: Vec<Option<StreamedTimeseries>> = timeseries
            .iter()
            .map(|p| {
                p.as_deref()
                    .map(|p| StreamedTimeseries::create(p, &columns))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        let cadences: Vec<Vec<Option<f64>>> = observers
            .iter()
            .map(|os| os.iter().map(|o| o.cadence()).collect())
            .collect();
        let origin = scene.origin;
        // Own cadences continue on their grid (from 0 when fresh).
        let next_own: Vec<Vec<u64>> = cadences
            .iter()
            .map(|c| {
                c.iter()
                    .map(|c| match c {
                        Some(c) if c.is_finite() => origin.first_index(*c),
                        _ => 0,
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            scene: scene.clone(),
            replicas: b,
            clock,
            timings: vec![Timing::default(); b],
            columns,
            streams,
            cadences,
            next_own,
            rows: vec![Vec::new(); b],
            next_sample: 0,
            engine_s: engine.setup_s(),
            states: Vec::new(),
            held: false,
            melt_collisions: melt_collisions.to_vec(),
            read_at: None,
            hold,
            next_hold: 1,
            removed: vec![(0.0, 0); b],
            impulses_asked: false,
            impulse_readers: vec![Vec::new(); b],
        })
    }

    /// The cpp of sample `k`: the start, then the multiples of sample_every above it (0, s, 2s,
    /// … when fresh).
    fn sample_target(&self, k: u64) -> f64 {
        let origin = self.scene.origin;
        if k == 0 {
            origin.cpp
        } else {
            (origin.first_index(self.scene.sample_every) + k) as f64 * self.scene.sample_every
        }
    }

    /// Whether replica `r` has reached `cpp` on the clock of the run this one continues (what
    /// the engine counts from its own start is added to the origin, zero for a fresh run).
    fn reached(&self, engine: &dyn Engine, r: usize, cpp: f64) -> bool {
        engine.reached(r, (cpp - self.scene.origin.cpp).max(0.0))
    }

    fn all_reached(&self, engine: &dyn Engine, cpp: f64) -> bool {
        (0..self.replicas).all(|r| self.reached(engine, r, cpp))
    }

    /// Run until every replica has reached `pause` cpp (on the run's clock), sampling on the
    /// way, or until the run is over. With `pause` at or past the scene's cpp this is the whole
    /// run, and the engine is asked for the same goals as without pauses.
    pub fn run_to(
        &mut self,
        engine: &mut dyn Engine,
        observers: &mut [&mut [Box<dyn Observer>]],
        pause: f64,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Paused, ProtocolError> {
        let b = self.replicas;
        let origin = self.scene.origin;
        self.ask_impulses(engine, observers)?;
        loop {
            if engine.stop().is_some() {
                return Ok(Paused::Over);
            }
            let target = self.sample_target(self.next_sample);
            let regular = self.all_reached(engine, target);
            let due: Vec<Vec<bool>> = (0..b)
                .map(|r| {
                    self.cadences[r]
                        .iter()
                        .zip(&self.next_own[r])
                        .map(|(c, &k)| {
                            c.is_some_and(|c| {
                                c.is_finite() && self.reached(engine, r, k as f64 * c)
                            })
                        })
                        .collect()
                })
                .collect();
            let own_due = due.iter().flatten().any(|&d| d);
            let at_end = self.all_reached(engine, self.scene.cpp);
            if regular || own_due {
                // The state is copied for the own-cadence observers only where one of those due
                // reads it (the copy cost as much as a first-shell sum, issue 25 item 2).
                let own_reads = (0..b).any(|r| {
                    let cpp = origin.cpp + engine.cpp(r);
                    (observers[r].iter().zip(&due[r])).any(|(o, &d)| d && o.reads_state(cpp))
                });
                self.sample(
                    engine,
                    observers,
                    regular,
                    &due,
                    own_reads || at_end,
                    at_end,
                )?;
            }
            if at_end {
                return Ok(Paused::Over);
            }
            self.hold_shear(engine)?;
            if self.all_reached(engine, pause) {
                return Ok(Paused::At);
            }
            let sample_at = self.sample_target(self.next_sample);
            let own = (0..b)
                .flat_map(|r| {
                    self.cadences[r]
                        .iter()
                        .zip(&self.next_own[r])
                        .filter_map(|(c, &k)| c.filter(|c| c.is_finite()).map(|c| k as f64 * c))
                        .collect::<Vec<_>>()
                })
                .fold(f64::INFINITY, f64::min);
            let hold_at = match self.hold {
                Some(_) => origin.cpp + self.next_hold as f64 * self.scene.rescale_every,
                None => f64::INFINITY,
            };
            let goal = self
                .scene
                .cpp
                .min(sample_at)
                .min(own)
                .min(pause)
                .min(hold_at);
            let t_run = Instant::now();
            engine.advance_to_cpp(goal - origin.cpp)?;
            self.engine_s += t_run.elapsed().as_secs_f64();
            let least = origin.cpp + (0..b).map(|r| engine.cpp(r)).fold(f64::INFINITY, f64::min);
            let wall = self.clock.elapsed().as_secs_f64();
            let collisions: u64 = (0..b).map(|r| engine.collisions(r)).sum();
            progress(&Progress {
                cpp: least,
                target_cpp: self.scene.cpp,
                collisions_per_s: if wall > 0.0 {
                    collisions as f64 / wall
                } else {
                    0.0
                },
            });
        }
    }

    /// Once, before the first step: the engine sums the collisional change of the currents an
    /// observer asks for ([`Observer::impulse_modes`]); an engine that cannot is refused.
    fn ask_impulses(
        &mut self,
        engine: &mut dyn Engine,
        observers: &[&mut [Box<dyn Observer>]],
    ) -> Result<(), ProtocolError> {
        if std::mem::replace(&mut self.impulses_asked, true) {
            return Ok(());
        }
        for (r, os) in observers.iter().enumerate() {
            self.impulse_readers[r] = os.iter().map(|o| o.impulse_modes().is_some()).collect();
            if self.impulse_readers[r].iter().filter(|&&x| x).count() > 1 {
                // The engine's sums are taken (and zeroed) by one reader.
                return Err(ProtocolError::Observer {
                    name: "impulse transfer".to_string(),
                    message: "more than one observer of a replica asks for it".to_string(),
                });
            }
            for o in os.iter() {
                if let Some(modes) = o.impulse_modes() {
                    if !engine.track_impulse_transfer(r, &modes) {
                        return Err(ProtocolError::Observer {
                            name: o.name().to_string(),
                            message: format!(
                                "needs the collisions' impulses, which {} does not give",
                                engine.kind().name()
                            ),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Take a sample: the regular one (`regular`: rows and every observer without a cadence of
    /// its own) and/or the own-cadence observers `due`; `must_read`: the state is read back
    /// whatever the engine gives itself (the last sample, dumps, an own-cadence observer that
    /// reads it: [`Observer::reads_state`]); `keep`: the states are held for [`RunLoop::finish`]
    /// (the sample at the end), else emptied once the observers have seen them.
    fn sample(
        &mut self,
        engine: &mut dyn Engine,
        observers: &mut [&mut [Box<dyn Observer>]],
        regular: bool,
        due: &[Vec<bool>],
        must_read: bool,
        keep: bool,
    ) -> Result<(), ProtocolError> {
        let b = self.replicas;
        let origin = self.scene.origin;
        let t_obs = Instant::now();
        let spectra = if regular { engine.spectra()? } else { None };
        // Where the engine gives a2 and the spectra (dem-gpu, on the device), the state is read
        // back only for the first and last samples and for own-cadence observers that read it
        // (dumps, the growth sampler's computed samples); the other samples see a state without
        // particles, which the spectra observer does not read when it is handed the spectra.
        // Other engines' regular samples read it for their rows' a2 and spectra.
        let a2: Option<Vec<f64>> = (0..b).map(|r| engine.a2(r)).collect();
        let read =
            self.read_at.is_none() || must_read || (regular && (a2.is_none() || spectra.is_none()));
        if read {
            // The old states go first: held beside the new ones they would double the peak.
            self.states.clear();
            self.states = engine.states()?;
            self.held = true;
            self.read_at = Some(engine.steps());
        }
        // Without a readback the sample shows the last states emptied (their box length only).
        let shown = &self.states;
        for r in 0..b {
            let scale = origin.velocity_scale * engine.velocity_scale(r);
            let state = &shown[r];
            let t_engine = engine.temperature(r).unwrap_or_else(|| state.temperature());
            let (time, temperature) = (
                origin.time + origin.velocity_scale * engine.physical_time(r),
                t_engine / (scale * scale),
            );
            let ln_scale = origin.scale_at(engine.ln_velocity_scale(r));
            let ln_s = scales::ln_of(scale, ln_scale);
            let sample = Sample {
                index: self.next_sample as usize,
                cpp: origin.cpp + engine.cpp(r),
                collisions: origin.collisions + engine.collisions(r),
                time,
                temperature,
                a2: match &a2 {
                    Some(a) => a[r],
                    None if regular => state.a2(),
                    None => f64::NAN,
                },
                state,
                velocity_scale: scale,
                spectra: spectra.as_ref().map(|s| &s[r]),
                ln_time: scales::ln_of(time, origin.time_at(engine.ln_physical_time(r))),
                ln_temperature: scales::ln_of(temperature, t_engine.ln() - 2.0 * ln_s),
                ln_velocity_scale: ln_s,
                impulse_transfer: if self.impulse_readers[r]
                    .iter()
                    .zip(&self.cadences[r])
                    .zip(&due[r])
                    .any(|((&reads, c), &d)| reads && if c.is_none() { regular } else { d })
                {
                    engine.take_impulse_transfer(r)
                } else {
                    None
                },
            };
            let mut extra = Vec::with_capacity(self.columns.len());
            for (k, o) in observers[r].iter_mut().enumerate() {
                let call = match self.cadences[r][k] {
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
                if self.cadences[r][k].is_none() {
                    extra.extend(values);
                } else {
                    self.next_own[r][k] += 1;
                }
            }
            if regular && self.hold.is_some() {
                // The mean removal per hold since the previous row (0: none since).
                let (sum, count) = std::mem::take(&mut self.removed[r]);
                extra.push(if count > 0 { sum / count as f64 } else { 0.0 });
            }
            if regular {
                self.rows[r].push(Row {
                    cpp: sample.cpp,
                    time: sample.time,
                    temperature: sample.temperature,
                    a2: sample.a2,
                    collisions: sample.collisions,
                    events: engine.events(r),
                    extra,
                    ln_time: sample.ln_time,
                    ln_temperature: sample.ln_temperature,
                });
                if let (Some(stream), Some(row)) = (&mut self.streams[r], self.rows[r].last()) {
                    stream.row(row)?;
                }
            }
        }
        if regular {
            self.next_sample += 1;
        }
        if !keep {
            for s in &mut self.states {
                s.positions = Vec::new();
                s.velocities = Vec::new();
            }
            self.held = false;
        }
        let spent = t_obs.elapsed().as_secs_f64();
        for t in &mut self.timings {
            t.observers_s += spent / b as f64;
        }
        Ok(())
    }

    /// The shear hold where it is due: once every replica has reached the next multiple of
    /// `rescale_every` on the engine's own clock (where the engine rescales next), after that
    /// cpp's sample and before the rescaling ([`shear_hold`] says why there).
    fn hold_shear(&mut self, engine: &mut dyn Engine) -> Result<(), ProtocolError> {
        let Some(set) = &self.hold else {
            return Ok(());
        };
        let at = self.next_hold as f64 * self.scene.rescale_every;
        if !(0..self.replicas).all(|r| engine.reached(r, at)) {
            return Ok(());
        }
        let t_hold = Instant::now();
        for r in 0..self.replicas {
            let mut removal = Err(String::new());
            let replaced = engine.replace_velocities(r, &mut |l, x, v| {
                removal = shear_hold::hold(set, l, x, v);
            });
            debug_assert!(replaced, "refused in RunLoop::new");
            let removal = removal.map_err(|message| ProtocolError::Observer {
                name: "shear hold".into(),
                message,
            })?;
            self.removed[r].0 += removal.relative();
            self.removed[r].1 += 1;
        }
        self.next_hold += 1;
        // The velocities changed without a step: the next sample reads the state again.
        self.read_at = None;
        self.engine_s += t_hold.elapsed().as_secs_f64();
        Ok(())
    }

    /// End the run: each replica's record and final state.
    pub fn finish(
        mut self,
        engine: &mut dyn Engine,
    ) -> Result<Vec<(RunRecord, ParticleState)>, ProtocolError> {
        let origin = self.scene.origin;
        if !self.held || self.read_at != Some(engine.steps()) {
            self.states.clear();
            self.states = engine.states()?;
        }
        let collapsed = engine.stop() == Some(Stop::Collapsed);
        let mut out = Vec::with_capacity(self.replicas);
        for (r, state) in std::mem::take(&mut self.states).into_iter().enumerate() {
            let mut timing = self.timings[r];
            timing.events_s = self.engine_s;
            let time = origin.time + origin.velocity_scale * engine.physical_time(r);
            let velocity_scale = origin.velocity_scale * engine.velocity_scale(r);
            let record = RunRecord {
                n: state.n(),
                box_length: state.box_length,
                cpp_reached: origin.cpp + engine.cpp(r),
                collisions: origin.collisions + engine.collisions(r),
                melt_collisions: self.melt_collisions[r],
                collapsed,
                time,
                velocity_scale,
                ln_time: scales::ln_of(time, origin.time_at(engine.ln_physical_time(r))),
                ln_velocity_scale: scales::ln_of(
                    velocity_scale,
                    origin.scale_at(engine.ln_velocity_scale(r)),
                ),
                cells_per_side: engine.cells_per_side(),
                engine: engine.kind(),
                adapter: engine.adapter(),
                engine_keys: engine.keys(r),
                columns: self.columns.clone(),
                rows: std::mem::take(&mut self.rows[r]),
                timing,
            };
            out.push((record, state));
        }
        Ok(out)
    }
}

/// [`run_engine_streaming`] with the observer lists borrowed: the whole run, unpaused.
pub(crate) fn run_engine_with(
    scene: &Scene,
    engine: &mut dyn Engine,
    observers: &mut [&mut [Box<dyn Observer>]],
    melt_collisions: &[u64],
    timeseries: &[Option<std::path::PathBuf>],
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<(RunRecord, ParticleState)>, ProtocolError> {
    let mut run = RunLoop::new(scene, engine, observers, melt_collisions, timeseries)?;
    run.run_to(engine, observers, scene.cpp, progress)?;
    run.finish(engine)
}

/// Least-squares slope of ln T against cpp over the rows with `from ≤ cpp ≤ to`: the measured
/// cooling rate is minus this. `None` with fewer than two rows.
pub fn log_temperature_slope(rows: &[Row], from: f64, to: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.cpp >= from && r.cpp <= to && r.ln_temperature.is_finite())
        .map(|r| (r.cpp, r.ln_temperature))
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
