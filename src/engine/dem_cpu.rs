//! dem-cpu behind the engine interface: one replica per engine, on the caller's rayon pool.

use crate::dem::config::DemConfig;
use crate::dem::cpu::DemCpu;
use crate::dem::real::Real;
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::{Engine, EngineError, EngineKeys, EngineKind};
use crate::state::ParticleState;

/// dem-cpu as a one-replica [`Engine`].
#[derive(Debug)]
pub struct CpuEngine<R: Real> {
    /// The engine.
    pub engine: DemCpu<R>,
    /// The settings it was made with (its result keys).
    pub settings: DemSettings,
}

impl<R: Real> Engine for CpuEngine<R> {
    fn kind(&self) -> EngineKind {
        EngineKind::DemCpu
    }
    fn replicas(&self) -> usize {
        1
    }
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), EngineError> {
        self.engine
            .advance_to_cpp(cpp, u64::MAX)
            .map(|_| ())
            .map_err(EngineError::from)
    }
    fn cpp(&self, _r: usize) -> f64 {
        self.engine.cpp()
    }
    fn collisions(&self, _r: usize) -> u64 {
        self.engine.collisions()
    }
    fn events(&self, _r: usize) -> u64 {
        self.engine.steps()
    }
    fn physical_time(&self, _r: usize) -> f64 {
        self.engine.physical_time()
    }
    fn velocity_scale(&self, _r: usize) -> f64 {
        self.engine.log_velocity_scale().exp()
    }
    fn ln_physical_time(&self, _r: usize) -> f64 {
        // dem sums its time in plain f64 (src/dem/): exact until S passes 1e308.
        self.engine.physical_time().ln()
    }
    fn ln_velocity_scale(&self, _r: usize) -> f64 {
        self.engine.log_velocity_scale()
    }
    fn temperature(&self, _r: usize) -> Option<f64> {
        Some(self.engine.temperature())
    }
    fn states(&mut self) -> Result<Vec<ParticleState>, EngineError> {
        Ok(vec![self.engine.to_state()])
    }
    fn steps(&self) -> u64 {
        self.engine.steps()
    }
    fn cells_per_side(&self) -> u32 {
        self.engine.setup().grid.cells_per_side
    }
    fn keys(&self, _r: usize) -> EngineKeys {
        EngineKeys::Dem(
            self.settings
                .keys(self.engine.steps(), self.engine.setup().dt, 1),
        )
    }
}

/// A dem-cpu engine for `state` with `settings` (f32 or f64, `--max-neighbours` applied).
pub fn cpu_engine(
    state: &ParticleState,
    e: f64,
    settings: &DemSettings,
) -> Result<Box<dyn Engine>, EngineError> {
    fn make<R: Real + 'static>(
        state: &ParticleState,
        config: &DemConfig,
        settings: &DemSettings,
    ) -> Result<Box<dyn Engine>, EngineError> {
        let mut engine = DemCpu::<R>::new(state, config)?;
        if let Some(c) = settings.max_neighbours {
            engine.set_neighbour_capacity(c);
        }
        Ok(Box::new(CpuEngine {
            engine,
            settings: *settings,
        }))
    }
    let config = settings.config(e);
    match settings.precision {
        Precision::F32 => make::<f32>(state, &config, settings),
        Precision::F64 => make::<f64>(state, &config, settings),
    }
}
