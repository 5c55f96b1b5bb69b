//! edmd behind the engine interface: its own elastic melt on the same simulation (so a run
//! continues the melt's event sequence), a rescaling to T0 every `rescale_every` cpp inside
//! `advance_to_cpp`, physical time reconstructed through the rescalings, whole collisions as the
//! clock (a cpp is reached at `round(cpp·N/2)` collisions), and collapse as a stop. Also the
//! one elastic melt every engine starts from ([`melt`]: edmd continues it, the dem engines are
//! handed its state, [`melted_state`]).

use std::time::Instant;

use crate::edmd::{CalendarQueue, Edmd, EdmdConfig, EdmdError, EventQueue, HeapQueue, RunEnd};
use crate::protocol::engine::{Engine, EngineError, EngineKeys, EngineKind, Stop, VelocityChange};
use crate::protocol::scene::QueueKind;
use crate::protocol::{
    collisions_at, run_engine_with, Observer, Progress, ProtocolError, RunRecord, Scene, T0,
};
use crate::state::{initial_state, ParticleState};

/// From this many particles on, the engine gives up its cell heads and event queue while a
/// sample's state is out ([`Edmd::park`]): at φ = 0.05 they are 65 B of the engine's 178 B per
/// particle, so the sample's 48 B then take their place instead of adding to the peak (issue
/// 25's memory: 187 B per particle at N = 10⁶, from 243). Rebuilding them costs about 210
/// instructions per particle at each sample: +1.6% of a run of N = 2^17 sampled every 2 cpp,
/// under 1% of the time at N = 10⁶ (docs/benchmarks-log.md, "edmd memory ≤ 200 B"), 20 times
/// that per cpp for samples every 0.1 cpp; below 2^17 particles (every scan's boxes, whose
/// growth samples come every few hundredths of a cpp) the memory is small and the engine keeps
/// them. Exact either way: the same events (tests/all/edmd.rs).
pub const PARK_FROM: usize = 1 << 17;

/// One edmd replica.
#[derive(Debug)]
pub struct EdmdEngine<Q: EventQueue> {
    sim: Edmd<Q>,
    n: usize,
    melt_collisions: u64,
    melt_events: u64,
    melt_s: f64,
    rescale_every: f64,
    next_rescale: u64,
    tc: Option<f64>,
    /// Cumulative rescale factor S, and its logarithm (which stays in range at any length).
    scale: f64,
    ln_scale: f64,
    /// Physical time since the melt, its logarithm, and the engine time already counted in it.
    time: f64,
    ln_time: f64,
    engine_time_counted: f64,
    stop: Option<Stop>,
    queue: &'static str,
}

/// An edmd engine for `scene` (its queue) from `start` or a fresh state, melted; with the melt's
/// collisions.
pub fn edmd_engine(
    scene: &Scene,
    start: Option<ParticleState>,
) -> Result<(Box<dyn Engine>, u64), ProtocolError> {
    fn make<Q: EventQueue + Send + 'static>(
        e: EdmdEngine<Q>,
    ) -> Result<(Box<dyn Engine>, u64), ProtocolError> {
        let melt = e.melt_collisions;
        Ok((Box::new(e), melt))
    }
    match scene.queue {
        QueueKind::Heap => make(EdmdEngine::with_queue(scene, start, HeapQueue::new())?),
        QueueKind::Calendar => make(EdmdEngine::with_queue(scene, start, CalendarQueue::new())?),
    }
}

/// The state replica `seed` of `scene` starts from: `start` (a dump: no melt) or the scene's
/// initial state; with the collisions of the elastic melt it is to be given.
fn start_state(
    scene: &Scene,
    seed: u64,
    start: Option<ParticleState>,
) -> Result<(ParticleState, u64), ProtocolError> {
    Ok(match start {
        Some(s) => (s, 0),
        None => {
            let s = initial_state(scene.particles(), scene.phi, T0, seed)?;
            let melt = collisions_at(scene.melt_cpp, s.n());
            (s, melt)
        }
    })
}

/// The elastic melt (docs/model.md §1): `collisions` elastic collisions of edmd from `state`, so
/// that positions carry the equilibrium pair structure. Refused where nothing moves (the box is
/// too small for a collision).
///
/// `state` is taken and dropped as soon as the engine holds its own copy of the particles, before
/// the rest of the engine is allocated ([`Edmd::from_state`]): the engine's arrays and a second
/// state (48 B per particle) would otherwise be held together (issue 25's memory).
fn melt<Q: EventQueue>(
    state: ParticleState,
    collisions: u64,
    queue: Q,
) -> Result<Edmd<Q>, EngineError> {
    let box_length = state.box_length;
    let mut sim = Edmd::from_state(state, EdmdConfig::elastic(), queue)?;
    if collisions > 0 && sim.run_collisions(collisions, |_| {}) == RunEnd::NoEvents {
        return Err(EdmdError::BoxTooSmall { box_length }.into());
    }
    Ok(sim)
}

/// The initial state of replica seed `seed` after the elastic melt, at exactly T0, as the dem
/// engines are handed it; with `start` (a dump) no melt. Returns the state and the melt's
/// collisions. edmd runs the melt at e = 1, where it is exact (no softness error, energy
/// conserved to round-off) and fast (10 cpp of N = 2096 take milliseconds, where dem at ε = 0.01,
/// S = 50 needs 5 000 steps per cpp), and every engine then starts its dissipative run from the
/// same melted state for a given seed, so dem and edmd runs are comparable replica by replica.
/// The handed-over state has no overlaps (hard spheres at most touch).
pub fn melted_state(
    scene: &Scene,
    seed: u64,
    start: Option<ParticleState>,
) -> Result<(ParticleState, u64), ProtocolError> {
    let (mut state, collisions) = start_state(scene, seed, start)?;
    let mut melted = 0;
    // A dump is not melted again, and needs no edmd (a dem dump may hold overlaps).
    if collisions > 0 {
        let mut sim = melt(state, collisions, CalendarQueue::new())?;
        melted = sim.collisions();
        // The engine is dropped next: its heads and queue go before the state is copied out.
        sim.park();
        state = sim.state();
    }
    let t = state.temperature();
    if t > 0.0 {
        let f = (T0 / t).sqrt();
        for v in &mut state.velocities {
            *v *= f;
        }
    }
    Ok((state, melted))
}

/// Run `scene` (resolved) on edmd (the scene's queue) from `start` (or a fresh state, melted by
/// edmd itself), with the given observers, through the protocol's one run loop.
pub fn run_edmd(
    scene: &Scene,
    start: Option<ParticleState>,
    observers: &mut [Box<dyn Observer>],
    progress: &mut dyn FnMut(&Progress),
) -> Result<(RunRecord, ParticleState), ProtocolError> {
    let (mut engine, melt) = edmd_engine(scene, start)?;
    run_engine_with(
        scene,
        engine.as_mut(),
        &mut [observers],
        &[melt],
        &[None],
        progress,
    )
    .map(|mut v| v.swap_remove(0))
}

impl<Q: EventQueue> EdmdEngine<Q> {
    /// Build from `start` (a dump: no melt) or the scene's initial state, run the elastic melt,
    /// scale to exactly T0 and switch to the scene's restitution and TC model.
    pub fn with_queue(
        scene: &Scene,
        start: Option<ParticleState>,
        queue: Q,
    ) -> Result<Self, ProtocolError> {
        let queue_name = queue.name();
        let (state, collisions) = start_state(scene, scene.seed, start)?;
        let n = state.n();
        let clock = Instant::now();
        // edmd continues the melt's own simulation (the run goes on from its event sequence);
        // the state is the melt's to drop.
        let mut sim = melt(state, collisions, queue)?;
        // Start the dissipative run at exactly T0 (the melt conserves energy to round-off; a
        // dump may be at any temperature, and its physical T is then reported relative to it).
        let t_start = sim.temperature();
        if t_start > 0.0 {
            sim.scale_velocities((T0 / t_start).sqrt());
        }
        sim.set_restitution(scene.e).map_err(EngineError::from)?;
        sim.set_tc(scene.tc);
        let mut engine = Self {
            n,
            melt_collisions: sim.collisions(),
            melt_events: sim.events(),
            melt_s: clock.elapsed().as_secs_f64(),
            rescale_every: scene.rescale_every,
            next_rescale: 1,
            tc: scene.tc,
            scale: 1.0,
            ln_scale: 0.0,
            time: 0.0,
            ln_time: f64::NEG_INFINITY,
            engine_time_counted: 0.0,
            stop: None,
            queue: queue_name,
            sim,
        };
        engine.count_time();
        Ok(engine)
    }

    fn done(&self) -> u64 {
        self.sim.collisions() - self.melt_collisions
    }

    /// Add the engine time since the last count, in physical units, to the physical time.
    fn count_time(&mut self) {
        let t = self.sim.time();
        self.time += self.scale * (t - self.engine_time_counted);
        let step = self.ln_scale + (t - self.engine_time_counted).ln();
        self.ln_time = crate::protocol::scales::ln_add(self.ln_time, step);
        self.engine_time_counted = t;
    }
}

impl<Q: EventQueue + Send> Engine for EdmdEngine<Q> {
    fn kind(&self) -> EngineKind {
        EngineKind::Edmd
    }
    fn replicas(&self) -> usize {
        1
    }
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), EngineError> {
        let goal = collisions_at(cpp, self.n);
        loop {
            // Rescale to T0 where due (after the caller's sample: only velocities change).
            let done = self.done();
            if done >= collisions_at(self.next_rescale as f64 * self.rescale_every, self.n) {
                let t_engine = self.sim.temperature();
                if t_engine > 0.0 {
                    let f = (T0 / t_engine).sqrt();
                    self.sim.scale_velocities(f);
                    self.scale *= f;
                    self.ln_scale += f.ln();
                    self.engine_time_counted = 0.0;
                }
                self.next_rescale += 1;
            }
            let rescale_at = collisions_at(self.next_rescale as f64 * self.rescale_every, self.n);
            let target = goal.min(rescale_at).max(done + 1);
            match self
                .sim
                .run_collisions(self.melt_collisions + target, |_| {})
            {
                RunEnd::Reached => self.count_time(),
                RunEnd::Collapsed => {
                    self.count_time();
                    self.stop = Some(Stop::Collapsed);
                    return Ok(());
                }
                RunEnd::NoEvents => {
                    self.stop = Some(Stop::NoEvents);
                    return Ok(());
                }
            }
            if self.done() >= goal {
                return Ok(());
            }
        }
    }
    fn reached(&self, _r: usize, cpp: f64) -> bool {
        self.done() >= collisions_at(cpp, self.n)
    }
    fn stop(&self) -> Option<Stop> {
        self.stop
    }
    fn cpp(&self, _r: usize) -> f64 {
        2.0 * self.done() as f64 / self.n as f64
    }
    fn collisions(&self, _r: usize) -> u64 {
        self.done()
    }
    fn events(&self, _r: usize) -> u64 {
        self.sim.events() - self.melt_events
    }
    fn physical_time(&self, _r: usize) -> f64 {
        self.time
    }
    fn velocity_scale(&self, _r: usize) -> f64 {
        self.scale
    }
    fn ln_physical_time(&self, _r: usize) -> f64 {
        self.ln_time
    }
    fn ln_velocity_scale(&self, _r: usize) -> f64 {
        self.ln_scale
    }
    fn temperature(&self, _r: usize) -> Option<f64> {
        // From the state at the sample (as the observers see it).
        None
    }
    fn states(&mut self) -> Result<Vec<ParticleState>, EngineError> {
        // A large engine gives up its cell heads and queue while the state is out (the run loop
        // drops the state after the sample's observers; the engine rebuilds them, exactly, at
        // its next event): see [`PARK_FROM`].
        if self.n >= PARK_FROM {
            self.sim.park();
        }
        Ok(vec![self.sim.state()])
    }
    fn steps(&self) -> u64 {
        self.sim.events()
    }
    fn cells_per_side(&self) -> u32 {
        self.sim.cells_per_side()
    }
    fn setup_s(&self) -> f64 {
        self.melt_s
    }
    fn keys(&self, r: usize) -> EngineKeys {
        EngineKeys::Edmd {
            events: self.events(r),
            queue: self.queue,
            tc: self.tc,
        }
    }
    fn replace_velocities(&mut self, _r: usize, change: &mut VelocityChange<'_>) -> bool {
        // The clock and the rescale factor go on: the new velocities are the rescaled ones.
        self.sim.replace_velocities(change);
        true
    }
    fn replaces_velocities(&self) -> bool {
        true
    }
    fn track_impulse_transfer(&mut self, _r: usize, modes: &[[i64; 3]]) -> bool {
        let l = self.sim.box_length();
        self.sim
            .set_impulse_transfer(Some(crate::edmd::collision::ImpulseTransfer::new(modes, l)));
        true
    }
    fn take_impulse_transfer(
        &mut self,
        _r: usize,
    ) -> Option<Vec<[rustfft::num_complex::Complex64; 3]>> {
        self.sim.take_impulse_transfer()
    }
}
