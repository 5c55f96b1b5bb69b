//! The engines behind the protocol's one interface ([`crate::protocol::engine::Engine`]): one
//! adapter per engine (edmd, dem-cpu, dem-gpu), the [`EngineSpec`] every command builds them
//! from, the one sequence melt → engine → run loop → result that `run`, `scan` and the bench's
//! trade share ([`run_replicas`], [`Finished::result`]), and `auto`'s cost model ([`cost`]).

pub mod admission;
pub mod cost;
pub mod dem_cpu;
#[cfg(feature = "gpu")]
pub mod dem_gpu;
pub mod edmd;
pub mod transport;
pub mod transport_inputs;

use std::path::Path;
use std::time::Instant;

use crate::error::InputError;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::{Engine, EngineKind};
use crate::protocol::output::{write_result, write_timeseries, RunResult};
use crate::protocol::{run_engine_streaming, Observer, Progress, ProtocolError, RunRecord, Scene};
use crate::state::ParticleState;

/// An engine and its options, as every command asks for it (edmd's TC model and queue are in
/// the scene).
#[derive(Debug, Clone)]
pub enum EngineSpec {
    /// Event-driven hard spheres.
    Edmd,
    /// Soft spheres on the CPU, one replica per engine.
    DemCpu(DemSettings),
    /// Soft spheres on a GPU: the replicas given together advance as one batch.
    #[cfg(feature = "gpu")]
    DemGpu(DemSettings, std::sync::Arc<crate::gpu::GpuContext>),
}

impl EngineSpec {
    /// Which engine.
    pub fn kind(&self) -> EngineKind {
        match self {
            EngineSpec::Edmd => EngineKind::Edmd,
            EngineSpec::DemCpu(_) => EngineKind::DemCpu,
            #[cfg(feature = "gpu")]
            EngineSpec::DemGpu(..) => EngineKind::DemGpu,
        }
    }

    /// The dem settings (`None` on edmd).
    pub fn dem_settings(&self) -> Option<&DemSettings> {
        match self {
            EngineSpec::Edmd => None,
            EngineSpec::DemCpu(d) => Some(d),
            #[cfg(feature = "gpu")]
            EngineSpec::DemGpu(d, _) => Some(d),
        }
    }

    /// Whether one engine holds several replicas (dem-gpu's batch); else one engine each.
    pub fn batches(&self) -> bool {
        self.kind() == EngineKind::DemGpu
    }

    /// The engine for the replicas `scenes` (one scene unless [`EngineSpec::batches`]), melted
    /// (edmd melts itself; the dem engines start from edmd's melt), from `start` (a dump, for the
    /// first replica) where given; with each replica's melt collisions.
    pub fn build(
        &self,
        scenes: &[Scene],
        start: Option<ParticleState>,
    ) -> Result<(Box<dyn Engine>, Vec<u64>), ProtocolError> {
        assert!(
            scenes.len() == 1 || (self.batches() && !scenes.is_empty()),
            "one scene per engine except in a batch"
        );
        match self {
            EngineSpec::Edmd => {
                let (engine, melt) = edmd::edmd_engine(&scenes[0], start)?;
                Ok((engine, vec![melt]))
            }
            EngineSpec::DemCpu(settings) => {
                let s = &scenes[0];
                let (state, melt) = edmd::melted_state(s, s.seed, start)?;
                Ok((dem_cpu::cpu_engine(&state, s.e, settings)?, vec![melt]))
            }
            #[cfg(feature = "gpu")]
            EngineSpec::DemGpu(settings, ctx) => {
                let mut start = start;
                let mut states = Vec::with_capacity(scenes.len());
                let mut melts = Vec::with_capacity(scenes.len());
                for s in scenes {
                    let (state, melt) = edmd::melted_state(s, s.seed, start.take())?;
                    states.push(state);
                    melts.push(melt);
                }
                let engine = dem_gpu::gpu_engine(ctx, &states, scenes[0].e, settings)?;
                Ok((engine, melts))
            }
        }
    }
}

/// One finished replica: its scene, record, final state and observers, and the wall seconds it
/// (its batch) took.
pub struct Finished {
    /// The replica's scene (its seed).
    pub scene: Scene,
    /// What the run loop recorded.
    pub record: RunRecord,
    /// The final state (rescaled velocities).
    pub state: ParticleState,
    /// The replica's observers, for their final keys.
    pub observers: Vec<Box<dyn Observer>>,
    /// Wall seconds of the replica (of its batch on dem-gpu), melt included.
    pub wall_s: f64,
}

impl Finished {
    /// The observers' final keys, `timeseries.csv` and `result.json` in `out` (nothing written
    /// without it), and the result.
    pub fn result(&mut self, out: Option<&Path>) -> Result<RunResult, ProtocolError> {
        let clock = Instant::now();
        let mut keys = Vec::new();
        for o in self.observers.iter_mut() {
            let more =
                o.finish(&self.state, &self.record)
                    .map_err(|message| ProtocolError::Observer {
                        name: o.name().to_string(),
                        message,
                    })?;
            keys.extend(more);
        }
        let written = |path: &Path| {
            let path = path.display().to_string();
            move |source| ProtocolError::Write { path, source }
        };
        if let Some(out) = out {
            std::fs::create_dir_all(out).map_err(written(out))?;
            let csv = out.join("timeseries.csv");
            write_timeseries(&csv, &self.record).map_err(written(&csv))?;
        }
        self.record.timing.output_s = clock.elapsed().as_secs_f64();
        let result = RunResult::new(&self.scene, &self.record, keys, self.wall_s);
        if let Some(out) = out {
            let json = out.join("result.json");
            write_result(&json, &result.to_value()).map_err(written(&json))?;
        }
        Ok(result)
    }
}

/// Run the replicas `scenes` (each with its own seed) on `spec`, from `start` (a dump) for the
/// first: one engine after another, or one batch of all on dem-gpu. `observers(r)` makes replica
/// r's observers; `done(r, finished)` is called as each replica (or batch) finishes.
pub fn run_replicas<E: From<ProtocolError>>(
    spec: &EngineSpec,
    scenes: &[Scene],
    start: Option<ParticleState>,
    observers: &mut dyn FnMut(usize) -> Vec<Box<dyn Observer>>,
    progress: &mut dyn FnMut(&Progress),
    done: impl FnMut(usize, Finished) -> Result<(), E>,
) -> Result<(), E> {
    run_replicas_streaming(spec, scenes, start, observers, &|_| None, progress, done)
}

/// [`run_replicas`], with replica r's `timeseries.csv` written row by row as the run goes to
/// `timeseries(r)` (when `Some`): a run killed part way leaves the rows it had.
pub fn run_replicas_streaming<E: From<ProtocolError>>(
    spec: &EngineSpec,
    scenes: &[Scene],
    start: Option<ParticleState>,
    observers: &mut dyn FnMut(usize) -> Vec<Box<dyn Observer>>,
    timeseries: &dyn Fn(usize) -> Option<std::path::PathBuf>,
    progress: &mut dyn FnMut(&Progress),
    mut done: impl FnMut(usize, Finished) -> Result<(), E>,
) -> Result<(), E> {
    let groups: Vec<std::ops::Range<usize>> = if spec.batches() {
        std::iter::once(0..scenes.len()).collect()
    } else {
        (0..scenes.len()).map(|r| r..r + 1).collect()
    };
    let mut start = start;
    for group in groups {
        let clock = Instant::now();
        let mine = &scenes[group.clone()];
        let (mut engine, melts) = spec.build(mine, start.take())?;
        let mut lists: Vec<Vec<Box<dyn Observer>>> = group.clone().map(&mut *observers).collect();
        let paths: Vec<Option<std::path::PathBuf>> = group.clone().map(timeseries).collect();
        let runs = run_engine_streaming(
            &mine[0],
            engine.as_mut(),
            &mut lists,
            &melts,
            &paths,
            progress,
        )?;
        let wall_s = clock.elapsed().as_secs_f64();
        for ((r, (record, state)), observers) in group.zip(runs).zip(lists) {
            let finished = Finished {
                scene: scenes[r].clone(),
                record,
                state,
                observers,
                wall_s,
            };
            done(r, finished)?;
        }
    }
    Ok(())
}

/// The engine settings read from the environment (dem-gpu's A/B switches, `GRANHCS_GPU_VARIANTS`,
/// src/dem/gpu/variants.rs), checked: every command checks them before any work, so that a bad
/// value is bad input; `Err` is the one-line reason. The kernels read the same variable later.
pub fn check_environment() -> Result<(), String> {
    #[cfg(feature = "gpu")]
    crate::dem::gpu::variants::variants_from_env()?;
    Ok(())
}

/// The engine options every command takes, parsed but not yet checked (the clap group
/// `cli::args::EngineArgs` fills it).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EngineOptions {
    /// `--softness`.
    pub softness: Option<f64>,
    /// `--steps-per-contact`.
    pub steps_per_contact: Option<f64>,
    /// `--precision`.
    pub precision: Option<crate::precision::Precision>,
    /// `--max-neighbours`.
    pub max_neighbours: Option<u32>,
    /// `--adapter`.
    pub adapter: Option<String>,
    /// edmd-only options given (`--tc`, `--queue`), by name.
    pub edmd_only: Vec<&'static str>,
}

impl EngineOptions {
    /// Refuse options that do not apply to `kind` (one line naming the option; `by_auto`: the
    /// engine is auto's choice, which the message says).
    pub fn check_apply(&self, kind: EngineKind, by_auto: bool) -> Result<(), InputError> {
        let dem_only = [
            ("--softness", self.softness.is_some()),
            ("--steps-per-contact", self.steps_per_contact.is_some()),
            ("--precision", self.precision.is_some()),
            ("--max-neighbours", self.max_neighbours.is_some()),
            ("--adapter", self.adapter.is_some()),
        ];
        if !kind.is_dem() {
            if let Some((name, _)) = dem_only.iter().find(|o| o.1) {
                return Err(InputError::new(
                    *name,
                    format!(
                        "applies to --backend dem-cpu or dem-gpu only, and the engine is edmd{}",
                        if by_auto { " (auto's choice)" } else { "" }
                    ),
                ));
            }
            return Ok(());
        }
        if let Some(name) = self.edmd_only.first() {
            return Err(InputError::new(
                *name,
                format!("applies to --backend edmd only, not {}", kind.name()),
            ));
        }
        if kind == EngineKind::DemCpu && self.adapter.is_some() {
            return Err(InputError::new(
                "--adapter",
                "applies to --backend dem-gpu only (dem-cpu runs on the CPU)",
            ));
        }
        #[cfg(not(feature = "gpu"))]
        if kind == EngineKind::DemGpu {
            return Err(InputError::new(
                "--backend",
                "dem-gpu is not in this build (built without the `gpu` feature): use dem-cpu, or rebuild with default features",
            ));
        }
        Ok(())
    }

    /// The dem settings these options give `kind` (defaults per engine), checked.
    pub fn dem_settings(&self, kind: EngineKind) -> Result<DemSettings, InputError> {
        DemSettings::from_options(
            self.softness,
            self.steps_per_contact,
            self.precision,
            self.max_neighbours,
            kind,
        )
    }

    /// `auto`'s choice for a scene of `n` particles: the cost model at the dem setting these
    /// options ask for (the defaults otherwise), on the cores here and the adapter `--adapter`
    /// would select.
    pub fn choose(&self, n: usize) -> Result<cost::Choice, InputError> {
        let d = self.dem_settings(EngineKind::DemCpu)?;
        Ok(cost::choose(&cost::CostQuery {
            n,
            softness: d.softness,
            steps_per_contact: d.steps_per_contact,
            cores: crate::machine::cores(),
            adapter: cost::adapter_profile(self.adapter.as_deref()),
        }))
    }

    /// The engine `kind` with these options, checked; dem-gpu opens its device (the lines to
    /// print about it are returned). Bad input is an [`InputError`] naming the option.
    pub fn spec(&self, kind: EngineKind) -> Result<(EngineSpec, Vec<String>), InputError> {
        let settings = self.dem_settings(kind)?;
        match kind {
            EngineKind::Edmd => Ok((EngineSpec::Edmd, Vec::new())),
            EngineKind::DemCpu => Ok((EngineSpec::DemCpu(settings), Vec::new())),
            #[cfg(feature = "gpu")]
            EngineKind::DemGpu => {
                let (ctx, notes) = open_gpu(self.adapter.as_deref(), settings.precision)?;
                Ok((
                    EngineSpec::DemGpu(settings, std::sync::Arc::new(ctx)),
                    notes,
                ))
            }
            #[cfg(not(feature = "gpu"))]
            EngineKind::DemGpu => Err(InputError::new(
                "--backend",
                "dem-gpu is not in this build (built without the `gpu` feature): use dem-cpu, or rebuild with default features",
            )),
        }
    }
}

/// The device whose name contains `adapter` (the best one when `None`), as dem-gpu opens it: the
/// one opening every command shares (`bench` keeps the failure, to skip dem-gpu with its reason).
#[cfg(feature = "gpu")]
pub fn open_device(adapter: Option<&str>) -> Result<crate::gpu::GpuContext, crate::gpu::GpuError> {
    crate::gpu::quiet_vulkan_loader();
    crate::gpu::GpuContext::new(adapter)
}

/// Open the dem-gpu device whose name contains `adapter` (the best one when `None`), refusing
/// f64 where it lacks SHADER_F64; with the lines to print about it (which adapter, and a note
/// where it is a software driver).
#[cfg(feature = "gpu")]
pub fn open_gpu(
    adapter: Option<&str>,
    precision: crate::precision::Precision,
) -> Result<(crate::gpu::GpuContext, Vec<String>), InputError> {
    use crate::gpu::{adapters::DeviceKind, GpuError};
    let ctx = match open_device(adapter) {
        Ok(ctx) => ctx,
        Err(e @ GpuError::NoMatchingAdapter { .. }) => {
            return Err(InputError::new("--adapter", e.to_string()))
        }
        Err(e) => return Err(InputError::new("--backend", format!("dem-gpu: {e}"))),
    };
    if precision == crate::precision::Precision::F64 && !ctx.has_f64() {
        return Err(InputError::new(
            "--precision",
            format!(
                "f64 needs SHADER_F64, which the adapter '{}' lacks: use --precision f32",
                ctx.adapter.name
            ),
        ));
    }
    let mut notes = vec![format!("adapter: {} ({})", ctx.adapter.name, ctx.reason)];
    if ctx.adapter.device_type == DeviceKind::Cpu {
        notes.push(format!(
            "note: '{}' is a software driver on the CPU cores: dem-cpu is faster on this machine \
             ({})",
            ctx.adapter.name,
            cost::dem_gpu_speed_note(true)
        ));
    }
    Ok((ctx, notes))
}
