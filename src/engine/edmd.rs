//! edmd behind the engine interface: its own elastic melt on the same simulation (so a run
//! continues the melt's event sequence), a rescaling to T0 every `rescale_every` cpp inside
//! `advance_to_cpp`, physical time reconstructed through the rescalings, whole collisions as the
//! clock (a cpp is reached at `round(cpp·N/2)` collisions), and collapse as a stop.

use std::time::Instant;

use crate::edmd::{
    CalendarQueue, Edmd, EdmdConfig, EdmdError, EventQueue, HeapQueue, QueueKind, RunEnd,
};
use crate::protocol::engine::{Engine, EngineError, EngineKeys, EngineKind, Stop};
use crate::protocol::{collisions_at, ProtocolError, Scene, T0};
use crate::state::{initial_state, ParticleState};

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
    /// Cumulative rescale factor S.
    scale: f64,
    /// Physical time since the melt, and the engine time already counted in it.
    time: f64,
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

impl EdmdEngine<CalendarQueue> {
    /// The engine with the calendar queue (the default).
    pub fn new(scene: &Scene, start: Option<ParticleState>) -> Result<Self, ProtocolError> {
        Self::with_queue(scene, start, CalendarQueue::new())
    }
}

impl<Q: EventQueue> EdmdEngine<Q> {
    /// Build from `start` (a dump: no melt) or the scene's initial state, run the elastic melt,
    /// scale to exactly T0 and switch to the scene's restitution and TC model.
    pub fn with_queue(
        scene: &Scene,
        start: Option<ParticleState>,
        queue: Q,
    ) -> Result<Self, ProtocolError> {
        let from_dump = start.is_some();
        let queue_name = queue.name();
        let state = match start {
            Some(s) => s,
            None => initial_state(scene.particles(), scene.phi, T0, scene.seed)?,
        };
        let n = state.n();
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
        // Start the dissipative run at exactly T0 (the melt conserves energy to round-off; a
        // dump may be at any temperature, and its physical T is then reported relative to it).
        let t_start = sim.temperature();
        if t_start > 0.0 {
            sim.scale_velocities((T0 / t_start).sqrt());
        }
        sim.set_restitution(scene.e)?;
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
            time: 0.0,
            engine_time_counted: 0.0,
            stop: None,
            queue: queue_name,
            sim,
        };
        engine.count_time();
        Ok(engine)
    }

    /// The melt's collisions.
    pub fn melt_collisions(&self) -> u64 {
        self.melt_collisions
    }

    fn done(&self) -> u64 {
        self.sim.collisions() - self.melt_collisions
    }

    /// Add the engine time since the last count, in physical units, to the physical time.
    fn count_time(&mut self) {
        let t = self.sim.time();
        self.time += self.scale * (t - self.engine_time_counted);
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
    fn temperature(&self, _r: usize) -> Option<f64> {
        // From the state at the sample (as the observers see it).
        None
    }
    fn states(&mut self) -> Result<Vec<ParticleState>, EngineError> {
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
}
