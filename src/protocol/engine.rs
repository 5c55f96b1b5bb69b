//! The one engine interface the run protocol drives (edmd, dem-cpu, dem-gpu and any next
//! engine): replicas, advance to a cpp, a per-replica sample, the states for spectra and dumps,
//! the engine's own result keys, typed errors. The adapters that implement it live in
//! `crate::engine`, next to the engines; the protocol knows nothing of an engine's insides.

use glam::DVec3;

use crate::dem::error::DemError;
use crate::edmd::EdmdError;
use crate::spectra::Spectra;
use crate::state::ParticleState;

/// The engines, declared once for every layer (`--backend`, `--engines`, the `engine` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    /// Event-driven hard spheres (exact; one CPU core per replica).
    Edmd,
    /// Soft spheres on the CPU (rayon).
    DemCpu,
    /// Soft spheres on a GPU through wgpu (needs the `gpu` feature and an adapter).
    DemGpu,
}

impl EngineKind {
    /// Every engine, in the order of the tables.
    pub const ALL: [EngineKind; 3] = [EngineKind::Edmd, EngineKind::DemCpu, EngineKind::DemGpu];

    /// The name on the command line and in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Edmd => "edmd",
            EngineKind::DemCpu => "dem-cpu",
            EngineKind::DemGpu => "dem-gpu",
        }
    }

    /// Parse a name of [`EngineKind::name`].
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == text.trim())
    }

    /// Whether this is a soft-sphere engine (the dem options apply).
    pub fn is_dem(self) -> bool {
        self != EngineKind::Edmd
    }

    /// Whether a replica can end in inelastic collapse (hard spheres only): where it cannot, a
    /// scan's verdict on a size can stop at its first unstable replica (docs/model.md §5).
    pub fn can_collapse(self) -> bool {
        self == EngineKind::Edmd
    }
}

/// `--backend`: an engine, or `auto` (the cost model's choice, `crate::engine::cost`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngineChoice {
    /// The engine the measured cost model predicts fastest for the scene.
    Auto,
    /// This engine.
    Kind(EngineKind),
}

impl clap::ValueEnum for EngineChoice {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            EngineChoice::Auto,
            EngineChoice::Kind(EngineKind::Edmd),
            EngineChoice::Kind(EngineKind::DemCpu),
            EngineChoice::Kind(EngineKind::DemGpu),
        ]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        use clap::builder::PossibleValue;
        Some(match self {
            EngineChoice::Auto => PossibleValue::new("auto").help(
                "The engine the measured cost model predicts fastest for the scene, from N, the \
                 dem settings and the adapter found (it says why)",
            ),
            EngineChoice::Kind(k) => {
                let v = k.to_possible_value()?;
                PossibleValue::new(k.name()).help(v.get_help().cloned().unwrap_or_default())
            }
        })
    }
}

impl EngineChoice {
    /// "auto" or the engine's name.
    pub fn name(self) -> &'static str {
        match self {
            EngineChoice::Auto => "auto",
            EngineChoice::Kind(k) => k.name(),
        }
    }
}

/// Why an engine stopped before the cpp it was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Inelastic collapse (edmd): the run is excluded from statistics.
    Collapsed,
    /// No event left to process (nothing moves).
    NoEvents,
}

/// An engine's failure, with the engine's own error kept (each names the option to change).
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// edmd refused the state or configuration.
    #[error(transparent)]
    Edmd(#[from] EdmdError),
    /// dem-cpu refused the settings or stopped (calibration, box, NaN, overlap runaway).
    #[error(transparent)]
    Dem(#[from] DemError),
    /// dem-gpu refused the settings, stopped, or its device failed.
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    DemGpu(#[from] crate::dem::gpu::DemGpuError),
}

/// The engine's own keys of `result.json` and `replicas.jsonl` (docs/output-contract.md), typed: flattened
/// into the result beside the keys every engine has.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum EngineKeys {
    /// edmd: events (collisions and cell crossings), the queue, the TC model time.
    Edmd {
        /// Events after the melt.
        events: u64,
        /// The event queue.
        queue: &'static str,
        /// TC model time (`None`: off).
        tc: Option<f64>,
    },
    /// dem-cpu and dem-gpu.
    Dem(DemKeys),
}

/// What a dem result adds to result.json (docs/output-contract.md).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DemKeys {
    /// Steps taken (the batch's: every replica takes the same steps).
    pub steps: u64,
    /// Time step (engine units).
    pub dt: f64,
    /// Softness ε.
    pub softness: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// Float precision.
    pub precision: crate::precision::Precision,
    /// Neighbour-list capacity asked for (`None`: the engine's default).
    pub max_neighbours: Option<u32>,
    /// Replicas advanced together (the GPU batch; 1 on dem-cpu).
    pub batch_replicas: usize,
    /// The engine of the elastic melt.
    pub melt_engine: &'static str,
}

/// What [`Engine::replace_velocities`] hands a replica's velocities to: the box side, the
/// positions (wrapped into the box) and the velocities to change in place, in the state's
/// particle order.
pub type VelocityChange<'a> = dyn FnMut(f64, &[DVec3], &mut [DVec3]) + 'a;

/// An engine holding one or more replicas, as the protocol's run loop
/// ([`super::run_engine`]) drives it.
pub trait Engine: Send {
    /// Which engine this is.
    fn kind(&self) -> EngineKind;
    /// The adapter it runs on: "cpu" for the CPU engines, else the wgpu adapter's name.
    fn adapter(&self) -> String {
        "cpu".into()
    }
    /// Replicas held.
    fn replicas(&self) -> usize;
    /// Advance until every replica has reached `cpp` (see [`Engine::reached`]) or the engine
    /// stops ([`Engine::stop`]).
    fn advance_to_cpp(&mut self, cpp: f64) -> Result<(), EngineError>;
    /// Whether replica `r` has reached `cpp` (an event engine counts whole collisions).
    fn reached(&self, r: usize, cpp: f64) -> bool {
        self.cpp(r) >= cpp
    }
    /// Why the engine stopped short, if it did (no more samples are taken then).
    fn stop(&self) -> Option<Stop> {
        None
    }
    /// cpp of replica `r` since the start of the dissipative run.
    fn cpp(&self, r: usize) -> f64;
    /// Collisions of replica `r` since the start (each pair contact once).
    fn collisions(&self, r: usize) -> u64;
    /// The engine's own unit of work since the start, the `events` column of timeseries.csv
    /// (edmd: events; dem: steps).
    fn events(&self, r: usize) -> u64;
    /// Physical time of replica `r` since the start (reconstructed through the rescalings).
    fn physical_time(&self, r: usize) -> f64;
    /// Replica `r`'s cumulative velocity rescale factor S.
    fn velocity_scale(&self, r: usize) -> f64;
    /// ln of [`Engine::physical_time`] (−∞ at time 0), carried as a logarithm so that it stays
    /// exact where the plain time has overflowed ([`super::scales`]).
    fn ln_physical_time(&self, r: usize) -> f64;
    /// ln of [`Engine::velocity_scale`], likewise.
    fn ln_velocity_scale(&self, r: usize) -> f64;
    /// Engine (rescaled) temperature of replica `r`, where the engine keeps it; `None`: from
    /// the state.
    fn temperature(&self, r: usize) -> Option<f64>;
    /// Every replica's state (rescaled velocities).
    fn states(&mut self) -> Result<Vec<ParticleState>, EngineError>;
    /// Every replica's spectra of shells 1..=4 when the engine computes them itself; `None`: the
    /// observers compute them from the states.
    fn spectra(&mut self) -> Result<Option<Vec<Spectra>>, EngineError> {
        Ok(None)
    }
    /// a2 of replica `r` now, where the engine computes it itself; `None`: from the state.
    fn a2(&self, _r: usize) -> Option<f64> {
        None
    }
    /// A counter that grows whenever the engine's state changes (steps or events): the loop reads
    /// the states again only when it moved.
    fn steps(&self) -> u64;
    /// Cells per side of the engine's grid.
    fn cells_per_side(&self) -> u32;
    /// Seconds spent before the dissipative run that count as engine time (edmd's own melt).
    fn setup_s(&self) -> f64 {
        0.0
    }
    /// The engine's own result keys for replica `r`.
    fn keys(&self, r: usize) -> EngineKeys;
    /// Bring replica `r` to one time, hand `change` its box side, positions and (rescaled)
    /// velocities in the state's particle order, and go on from the velocities it leaves: the
    /// hook of the shear hold ([`super::shear_hold`]). `false`: this engine cannot (nothing
    /// was called or changed; the run loop refuses the scene before it starts).
    fn replace_velocities(&mut self, _r: usize, _change: &mut VelocityChange<'_>) -> bool {
        false
    }
    /// Whether [`Engine::replace_velocities`] works on this engine (edmd).
    fn replaces_velocities(&self) -> bool {
        false
    }
    /// Sum, from now on, the collisional change of the currents j(k) = Σ v e^{ik·x} of replica
    /// `r` at the half-space modes `modes` (k = 2πn/L; docs/finite-k.md §3.5). `false`: this
    /// engine cannot (edmd can; the dem engines have no collision instants).
    fn track_impulse_transfer(&mut self, _r: usize, _modes: &[[i64; 3]]) -> bool {
        false
    }
    /// Those sums since the last call, per mode (x, y, z), in the units of the (rescaled)
    /// velocities now, and zero again; `None` where they are not taken.
    fn take_impulse_transfer(
        &mut self,
        _r: usize,
    ) -> Option<Vec<[rustfft::num_complex::Complex64; 3]>> {
        None
    }
}
