//! The timed windows of `bench`'s throughput table: an engine setting held across windows on the
//! protocol's run loop ([`Timed`]), and what one window measured ([`Window`]).

use std::time::Instant;

use crate::engine::EngineSpec;
use crate::machine::{cpu_since, process_cpu_s};
use crate::protocol::engine::{Engine, Stop};
use crate::protocol::{Observer, Paused, RunLoop, Scene};
use crate::state::ParticleState;

/// The shortest measured window (seconds): shorter ones are dominated by timer and scheduling
/// noise (edmd runs 2 cpp of N = 2096 in about 4 ms).
pub const MIN_WINDOW_S: f64 = 0.2;

/// One measured window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Window {
    /// Wall seconds.
    pub wall_s: f64,
    /// CPU seconds of the whole process during the window (0 where unknown).
    pub cpu_s: f64,
    /// Collisions per particle advanced.
    pub cpp: f64,
    /// Collisions.
    pub collisions: u64,
    /// Particle-steps (dem), 0 for edmd.
    pub particle_steps: u64,
}

impl Window {
    /// Wall seconds per 100 cpp.
    pub fn wall_per_100cpp(&self) -> f64 {
        100.0 * self.wall_s / self.cpp
    }
}

/// One engine setting held across windows: the protocol's run loop ([`RunLoop`], the loop `run`
/// and `scan` drive) on the engine, paused at the end of each window, so that a window times
/// what a run does between samples. The bench scene samples once, at its start (before the
/// warm-up), and never ends; there are no observers. dem-cpu runs in its own rayon pool. An
/// edmd collapse restarts the engine from the melted state. dem-gpu's windows end where the
/// loop stops the engine, with its check readback, so they include waiting for the device.
pub(crate) struct Timed {
    spec: EngineSpec,
    scene: Scene,
    /// The melted state every (re)start begins from.
    start: ParticleState,
    engine: Box<dyn Engine>,
    run: RunLoop,
    pool: Option<rayon::ThreadPool>,
    n: u64,
    /// edmd: inelastic collapses met so far (each restarted from the melted state).
    pub(crate) collapses: u64,
}

/// The run loop's observer lists for a one-replica engine without observers.
fn no_observers(none: &mut Vec<Box<dyn Observer>>) -> [&mut [Box<dyn Observer>]; 1] {
    [none.as_mut_slice()]
}

impl Timed {
    /// `spec` started from the melted `state` (restitution `e`, edmd's TC model `tc`) and warmed
    /// up to `warmup_cpp` through the loop; dem-cpu on `pool`.
    pub(crate) fn new(
        spec: EngineSpec,
        state: &ParticleState,
        e: f64,
        tc: Option<f64>,
        pool: Option<rayon::ThreadPool>,
        warmup_cpp: f64,
    ) -> Result<Self, String> {
        let scene = Scene {
            e,
            phi: state.phi(),
            n: Some(state.n()),
            tc,
            spectra: false,
            cpp: f64::INFINITY,
            sample_every: f64::INFINITY,
            ..Scene::default()
        };
        let (engine, run) = Self::start(&spec, &scene, state)?;
        let mut timed = Timed {
            spec,
            scene,
            start: state.clone(),
            engine,
            run,
            pool,
            n: state.n() as u64,
            collapses: 0,
        };
        timed.installed(|t| t.advance(warmup_cpp).map(|_| ()))?;
        Ok(timed)
    }

    /// The engine from `state` (no melt again) and its loop.
    fn start(
        spec: &EngineSpec,
        scene: &Scene,
        state: &ParticleState,
    ) -> Result<(Box<dyn Engine>, RunLoop), String> {
        let (engine, melts) = spec
            .build(std::slice::from_ref(scene), Some(state.clone()))
            .map_err(|e| e.to_string())?;
        let mut none = Vec::new();
        let run = RunLoop::new(
            scene,
            engine.as_ref(),
            &no_observers(&mut none),
            &melts,
            &[None],
        )
        .map_err(|e| e.to_string())?;
        Ok((engine, run))
    }

    /// Run `f` in the engine's pool (dem-cpu), else here.
    fn installed<T: Send>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, String> + Send,
    ) -> Result<T, String> {
        match self.pool.take() {
            Some(p) => {
                let out = p.install(|| f(self));
                self.pool = Some(p);
                out
            }
            None => f(self),
        }
    }

    /// The loop to `cpp` (the engine's clock); whether the run is over (a stop).
    fn advance(&mut self, cpp: f64) -> Result<Paused, String> {
        let mut none = Vec::new();
        self.run
            .run_to(
                self.engine.as_mut(),
                &mut no_observers(&mut none),
                cpp,
                &mut |_| {},
            )
            .map_err(|e| e.to_string())
    }

    /// One window: at least `cpp` and [`MIN_WINDOW_S`], timed.
    pub(crate) fn window(&mut self, cpp: f64) -> Result<Window, String> {
        self.installed(|t| t.measure(cpp))
    }

    fn measure(&mut self, cpp: f64) -> Result<Window, String> {
        let start = |e: &dyn Engine| (e.cpp(0), e.steps(), e.collisions(0));
        let (mut c0, mut s0, mut k0) = start(self.engine.as_ref());
        let (mut done_cpp, mut done_steps, mut done_collisions) = (0.0, 0, 0);
        let cpu0 = process_cpu_s();
        let clock = Instant::now();
        let mut goal = c0;
        while done_cpp + self.engine.cpp(0) - c0 < cpp
            || clock.elapsed().as_secs_f64() < MIN_WINDOW_S
        {
            goal += cpp.min(1.0);
            if self.advance(goal)? == Paused::At {
                continue;
            }
            match self.engine.stop() {
                Some(Stop::Collapsed) => {
                    self.collapses += 1;
                    if self.collapses > 100 {
                        return Err("edmd collapses at every restart: use --tc".into());
                    }
                    done_cpp += self.engine.cpp(0) - c0;
                    done_steps += self.engine.steps() - s0;
                    done_collisions += self.engine.collisions(0) - k0;
                    (self.engine, self.run) = Self::start(&self.spec, &self.scene, &self.start)?;
                    (c0, s0, k0) = start(self.engine.as_ref());
                    goal = c0;
                }
                Some(Stop::NoEvents) => return Err("edmd: no events (box too small)".into()),
                None => return Err("the bench's run ended".into()),
            }
        }
        let e = &self.engine;
        Ok(Window {
            wall_s: clock.elapsed().as_secs_f64(),
            cpu_s: cpu_since(cpu0),
            cpp: done_cpp + e.cpp(0) - c0,
            collisions: done_collisions + e.collisions(0) - k0,
            particle_steps: (done_steps + e.steps() - s0) * self.n,
        })
    }
}
