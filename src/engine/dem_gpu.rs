//! dem-gpu behind the engine interface: a batch of B replicas in one submit stream; a2 and the
//! spectra are summed on the device, so the states are read back only where an observer needs
//! them. The device counts a contact once from each side: the adapter halves it.

use std::sync::Arc;

use crate::dem::gpu::{DemGpu, DemGpuError, DemKernels};
use crate::dem::real::Real;
use crate::gpu::GpuContext;
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::{Engine, EngineError, EngineKeys, EngineKind};
use crate::protocol::observers::SHELLS;
use crate::spectra::Spectra;
use crate::state::ParticleState;

/// dem-gpu (a batch of B replicas) as an [`Engine`].
#[derive(Debug)]
pub struct GpuEngine<R: Real> {
    /// The engine.
    pub engine: DemGpu<R>,
    /// The settings it was made with (its result keys).
    pub settings: DemSettings,
    /// The adapter's name.
    pub adapter: String,
}

/// dem-gpu's failure (the engine's own, or its device's) as the interface's.
fn dem(e: impl Into<DemGpuError>) -> EngineError {
    EngineError::DemGpu(e.into())
}

impl<R: Real + bytemuck::Pod> Engine for GpuEngine<R> {
    fn kind(&self) -> EngineKind {
        EngineKind::DemGpu
    }
    fn adapter(&self) -> String {
        self.adapter.clone()
    }
    fn replicas(&self) -> usize {
        self.engine.replicas()
    }
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), EngineError> {
        self.engine
            .advance_to_cpp(cpp, u64::MAX)
            .map(|_| ())
            .map_err(dem)
    }
    fn cpp(&self, r: usize) -> f64 {
        self.engine.replica_cpp(r)
    }
    fn collisions(&self, r: usize) -> u64 {
        // Each contact is counted by both particles on the device.
        self.engine.replica_reduction(r).collisions / 2
    }
    fn events(&self, _r: usize) -> u64 {
        self.engine.steps()
    }
    fn physical_time(&self, r: usize) -> f64 {
        self.engine.replica_physical_time(r)
    }
    fn velocity_scale(&self, r: usize) -> f64 {
        self.engine.replica_log_velocity_scale(r).exp()
    }
    fn ln_physical_time(&self, r: usize) -> f64 {
        // dem sums its time in plain f64 (src/dem/): exact until S passes 1e308.
        self.engine.replica_physical_time(r).ln()
    }
    fn ln_velocity_scale(&self, r: usize) -> f64 {
        self.engine.replica_log_velocity_scale(r)
    }
    fn temperature(&self, r: usize) -> Option<f64> {
        Some(self.engine.replica_temperature(r))
    }
    fn states(&mut self) -> Result<Vec<ParticleState>, EngineError> {
        self.engine.to_states().map_err(dem)
    }
    fn a2(&self, r: usize) -> Option<f64> {
        Some(self.engine.replica_a2(r))
    }
    fn spectra(&mut self) -> Result<Option<Vec<Spectra>>, EngineError> {
        let a = self.engine.replica_amplitudes(SHELLS).map_err(dem)?;
        Ok(Some(a.iter().map(|a| a.spectra()).collect()))
    }
    fn steps(&self) -> u64 {
        self.engine.steps()
    }
    fn cells_per_side(&self) -> u32 {
        self.engine.setup().grid.cells_per_side
    }
    fn keys(&self, _r: usize) -> EngineKeys {
        EngineKeys::Dem(self.settings.keys(
            self.engine.steps(),
            self.engine.setup().dt,
            self.engine.replicas(),
        ))
    }
}

/// A dem-gpu engine for the batch `states` on `ctx` (the caller has checked that the adapter
/// supports the precision).
pub fn gpu_engine(
    ctx: &GpuContext,
    states: &[ParticleState],
    e: f64,
    settings: &DemSettings,
) -> Result<Box<dyn Engine>, EngineError> {
    fn make<R: Real + bytemuck::Pod + 'static>(
        ctx: &GpuContext,
        states: &[ParticleState],
        e: f64,
        settings: &DemSettings,
    ) -> Result<Box<dyn Engine>, EngineError> {
        let kernels = Arc::new(DemKernels::new(ctx, settings.precision).map_err(dem)?);
        let mut engine =
            DemGpu::<R>::new_batch(ctx, kernels, states, &settings.config(e)).map_err(dem)?;
        if let Some(c) = settings.max_neighbours {
            engine.set_neighbour_capacity(c).map_err(dem)?;
        }
        Ok(Box::new(GpuEngine {
            engine,
            settings: *settings,
            adapter: ctx.adapter.name.clone(),
        }))
    }
    match settings.precision {
        Precision::F32 => make::<f32>(ctx, states, e, settings),
        Precision::F64 => make::<f64>(ctx, states, e, settings),
    }
}
