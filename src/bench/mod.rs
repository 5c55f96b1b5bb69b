//! Throughput of the engines on identical systems, measured in one process (`granhcs-gpu bench`,
//! docs/output-contract.md): collisions/s, particle-steps/s and the figure a user waits for, wall seconds per
//! 100 cpp, with the ratio between engines on the same work.
//!
//! Method. For every system (N, φ, e) one melted state is made (the run protocol's elastic melt,
//! [`melted_state`]) and every engine starts from it. Each engine is warmed up (`warmup_cpp`, so
//! that neighbour lists and queues have their steady-state size), then measured in windows of at
//! least `cpp` collisions per particle and [`MIN_WINDOW_S`] seconds; the engines take turns window
//! by window (a load spike from other processes then hits all of them alike) and the best of
//! `repeats` windows is kept. Velocities are rescaled to T0 as in `run` (edmd every cpp, dem every
//! 10 steps), so the work is that of a real run of the paper's protocol, observers excluded.
//!
//! The trade between accuracy and cost is in [`trade`].

pub mod gpu_cost;
pub mod trade;

use std::time::Instant;

use serde_json::Value;

use crate::engine::edmd::melted_state;
use crate::engine::EngineSpec;
use crate::machine::{cores, cpu_since, load_average, process_cpu_s};
use crate::precision::Precision;
use crate::protocol::dem::{default_precision, DemSettings};
use crate::protocol::engine::{Engine, EngineKind, Stop};
use crate::protocol::{Observer, Paused, RunLoop, Scene};
use crate::state::ParticleState;

/// The shortest measured window (seconds): shorter ones are dominated by timer and scheduling
/// noise (edmd runs 2 cpp of N = 2096 in about 4 ms).
pub const MIN_WINDOW_S: f64 = 0.2;

/// One system every engine runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct System {
    /// Particles.
    pub n: usize,
    /// Solids fraction.
    pub phi: f64,
    /// Restitution.
    pub e: f64,
}

/// One soft-sphere setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemPoint {
    /// Softness ε.
    pub softness: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// Precision; `None`: the engine's default (f64 on dem-cpu, f32 on dem-gpu, as in `run`).
    pub precision: Option<Precision>,
}

impl DemPoint {
    /// The settings `engine` runs this point with (its default precision where none is given).
    pub fn settings(&self, engine: EngineKind, max_neighbours: Option<u32>) -> DemSettings {
        DemSettings {
            softness: self.softness,
            steps_per_contact: self.steps_per_contact,
            precision: self.precision.unwrap_or_else(|| default_precision(engine)),
            max_neighbours,
        }
    }
}

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchPlan {
    /// Engines, in the order of the table (the first one that runs is the ratios' reference).
    pub engines: Vec<EngineKind>,
    /// Systems.
    pub systems: Vec<System>,
    /// Soft-sphere settings (every dem engine runs each).
    pub dem_points: Vec<DemPoint>,
    /// dem-cpu thread counts (each its own rayon pool); edmd is single-threaded.
    pub threads: Vec<usize>,
    /// Collisions per particle of one measured window (at least; see [`MIN_WINDOW_S`]).
    pub cpp: f64,
    /// Warm-up before the first window, in cpp.
    pub warmup_cpp: f64,
    /// Windows per engine; the best is kept.
    pub repeats: usize,
    /// edmd's TC model (`--tc`), for systems that collapse without it.
    pub tc: Option<f64>,
    /// dem-gpu adapter (substring of its name).
    pub adapter: Option<String>,
    /// Seed of the initial state.
    pub seed: u64,
    /// dem: neighbour-list capacity per particle (`--max-neighbours`; `None`: the default).
    pub max_neighbours: Option<u32>,
}

/// One measured (or skipped) engine on one system: a line of the table, an object of the JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Engine name.
    pub engine: &'static str,
    /// "cpu" for the CPU engines, else the wgpu adapter's name.
    pub adapter: String,
    /// Threads the engine ran on (edmd 1; dem-cpu its pool; dem-gpu 1 host thread).
    pub threads: usize,
    /// Cores of this machine (`available_parallelism`).
    pub cores: usize,
    /// The system.
    pub system: System,
    /// The soft-sphere setting (`None` for edmd).
    pub dem: Option<(f64, f64, Precision)>,
    /// Best window: collisions per second of wall time.
    pub collisions_per_s: Option<f64>,
    /// Best window: particle-steps per second (dem only).
    pub particle_steps_per_s: Option<f64>,
    /// Best window: wall seconds per 100 collisions per particle.
    pub wall_s_per_100cpp: Option<f64>,
    /// cpp of the best window.
    pub window_cpp: Option<f64>,
    /// CPU seconds over wall seconds of the best window, all threads of the process: about
    /// `threads` on an idle machine, less where other processes held the cores. Throughput per
    /// CPU second is the throughput divided by this.
    pub cpu_per_wall: Option<f64>,
    /// The engine whose wall_s_per_100cpp the ratio divides (the first one in the plan that ran).
    pub reference: Option<&'static str>,
    /// reference's wall_s_per_100cpp / this one's: above 1, this engine does the same work faster.
    pub speedup: Option<f64>,
    /// edmd: inelastic collapses met (each restarted from the melted state).
    pub collapses: u64,
    /// Why the engine did not run, when it did not.
    pub skipped: Option<String>,
    /// The 1-minute load average when the record was made.
    pub load_average: Option<f64>,
}

impl Record {
    /// The JSON object of docs/output-contract.md (`bench`), plus `window_cpp`, `cpu_per_wall`, `reference`, `speedup`,
    /// `collapses`, `skipped`, `load_average`, `version` and `git_rev`.
    pub fn to_json(&self) -> Value {
        let (softness, steps_per_contact, precision) = match self.dem {
            Some((s, k, p)) => (Some(s), Some(k), Some(p)),
            None => (None, None, None),
        };
        let line = RecordJson {
            engine: self.engine,
            adapter: &self.adapter,
            threads: self.threads,
            cores: self.cores,
            system: self.system,
            dem: DemColumns {
                softness,
                steps_per_contact,
                precision,
            },
            collisions_per_s: self.collisions_per_s,
            particle_steps_per_s: self.particle_steps_per_s,
            wall_s_per_100cpp: self.wall_s_per_100cpp,
            window_cpp: self.window_cpp,
            cpu_per_wall: self.cpu_per_wall,
            reference: self.reference,
            speedup: self.speedup,
            collapses: self.collapses,
            skipped: self.skipped.as_deref(),
            load_average: self.load_average,
            version: crate::protocol::output::VERSION,
            git_rev: crate::protocol::output::git_rev(),
        };
        serde_json::to_value(line).unwrap_or(Value::Null)
    }
}

/// One object of `bench --format json` (docs/output-contract.md), typed; the keys in this order.
#[derive(serde::Serialize)]
struct RecordJson<'a> {
    engine: &'static str,
    adapter: &'a str,
    threads: usize,
    cores: usize,
    #[serde(flatten)]
    system: System,
    /// The dem setting (null on edmd, which has none).
    #[serde(flatten)]
    dem: DemColumns,
    collisions_per_s: Option<f64>,
    particle_steps_per_s: Option<f64>,
    wall_s_per_100cpp: Option<f64>,
    window_cpp: Option<f64>,
    cpu_per_wall: Option<f64>,
    reference: Option<&'static str>,
    speedup: Option<f64>,
    collapses: u64,
    skipped: Option<&'a str>,
    load_average: Option<f64>,
    version: &'static str,
    git_rev: &'static str,
}

/// The dem columns of a bench record.
#[derive(serde::Serialize)]
struct DemColumns {
    softness: Option<f64>,
    steps_per_contact: Option<f64>,
    precision: Option<Precision>,
}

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
    fn wall_per_100cpp(&self) -> f64 {
        100.0 * self.wall_s / self.cpp
    }
}

/// One engine setting held across windows: the protocol's run loop ([`RunLoop`], the loop `run`
/// and `scan` drive) on the engine, paused at the end of each window, so that a window times
/// what a run does between samples. The bench scene samples once, at its start (before the
/// warm-up), and never ends; there are no observers. dem-cpu runs in its own rayon pool. An
/// edmd collapse restarts the engine from the melted state. dem-gpu's windows end where the
/// loop stops the engine, with its check readback, so they include waiting for the device.
struct Timed {
    spec: EngineSpec,
    scene: Scene,
    /// The melted state every (re)start begins from.
    start: ParticleState,
    engine: Box<dyn Engine>,
    run: RunLoop,
    pool: Option<rayon::ThreadPool>,
    n: u64,
    collapses: u64,
}

/// The run loop's observer lists for a one-replica engine without observers.
fn no_observers(none: &mut Vec<Box<dyn Observer>>) -> [&mut [Box<dyn Observer>]; 1] {
    [none.as_mut_slice()]
}

impl Timed {
    /// `spec` started from the melted `state` (restitution `e`, edmd's TC model `tc`) and warmed
    /// up to `warmup_cpp` through the loop; dem-cpu on `pool`.
    fn new(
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
    fn window(&mut self, cpp: f64) -> Result<Window, String> {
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

/// The device dem-gpu runs on (opened as every command opens it, [`crate::engine::open_device`]),
/// or why it cannot run.
pub struct Device {
    #[cfg(feature = "gpu")]
    ctx: Result<std::sync::Arc<crate::gpu::GpuContext>, String>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.adapter_name())
    }
}

impl Device {
    /// Open the adapter (`name`: a substring of its name) when `wanted`; otherwise none.
    pub fn open(wanted: bool, name: Option<&str>) -> Self {
        #[cfg(feature = "gpu")]
        {
            let ctx = if wanted {
                crate::engine::open_device(name)
                    .map(std::sync::Arc::new)
                    .map_err(|e| e.to_string())
            } else {
                Err("not asked for".into())
            };
            Self { ctx }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = (wanted, name);
            Self {}
        }
    }

    /// The adapter's name, or why there is none.
    pub fn adapter_name(&self) -> String {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Ok(c) => c.adapter.name.clone(),
                Err(e) => format!("none ({e})"),
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            "none (this build has no gpu feature)".into()
        }
    }

    /// Why dem-gpu cannot run `precision` here, or `None` when it can.
    pub fn unavailable(&self, precision: Precision) -> Option<String> {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Err(e) => Some(format!("no adapter: {e}")),
                Ok(c) if precision == Precision::F64 && !c.has_f64() => Some(format!(
                    "f64 needs SHADER_F64, which '{}' lacks",
                    c.adapter.name
                )),
                Ok(_) => None,
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = precision;
            Some("this build has no gpu feature (built with --no-default-features)".into())
        }
    }

    /// Whether the adapter is a software driver on the CPU cores (lavapipe): its work is then
    /// CPU time of this process.
    pub fn is_software(&self) -> bool {
        #[cfg(feature = "gpu")]
        {
            self.ctx
                .as_ref()
                .is_ok_and(|c| c.adapter.device_type == crate::gpu::adapters::DeviceKind::Cpu)
        }
        #[cfg(not(feature = "gpu"))]
        {
            false
        }
    }

    /// dem-gpu with `settings` on this device, as every command asks for it, or why it cannot
    /// run here.
    pub fn spec(&self, settings: DemSettings) -> Result<EngineSpec, String> {
        #[cfg(feature = "gpu")]
        {
            match &self.ctx {
                Ok(ctx) => Ok(EngineSpec::DemGpu(settings, ctx.clone())),
                Err(e) => Err(e.clone()),
            }
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = settings;
            Err("this build has no gpu feature".into())
        }
    }
}

/// The melted state of `system` (seed `seed`): the state every engine starts from.
pub fn melted(system: System, seed: u64) -> Result<ParticleState, String> {
    let scene = Scene {
        e: system.e,
        phi: system.phi,
        n: Some(system.n),
        seed,
        spectra: false,
        ..Scene::default()
    }
    .resolve()
    .map_err(|e| e.to_string())?;
    melted_state(&scene, seed, None)
        .map(|(s, _)| s)
        .map_err(|e| e.to_string())
}

/// Run the plan. `line` receives each finished record (for a live table). Records of one system
/// share a reference (the first engine of the plan that ran on it).
pub fn run_plan(
    plan: &BenchPlan,
    device: &Device,
    mut line: impl FnMut(&Record),
) -> Result<Vec<Record>, String> {
    let cores = cores();
    let mut all = Vec::new();
    for &system in &plan.systems {
        let state = melted(system, plan.seed)?;
        // (template record, runner) for every engine setting on this system.
        let mut runners: Vec<(Record, Option<Timed>)> = Vec::new();
        let blank = |engine: EngineKind, adapter: String, threads: usize, dem| Record {
            engine: engine.name(),
            adapter,
            threads,
            cores,
            system,
            dem,
            collisions_per_s: None,
            particle_steps_per_s: None,
            wall_s_per_100cpp: None,
            window_cpp: None,
            cpu_per_wall: None,
            reference: None,
            speedup: None,
            collapses: 0,
            skipped: None,
            load_average: None,
        };
        for &engine in &plan.engines {
            match engine {
                EngineKind::Edmd => {
                    // No warm-up: edmd has no lists to grow, and its queue is sized at the start.
                    let r = Timed::new(EngineSpec::Edmd, &state, system.e, plan.tc, None, 0.0)?;
                    runners.push((blank(engine, "cpu".into(), 1, None), Some(r)));
                }
                EngineKind::DemCpu => {
                    for p in &plan.dem_points {
                        let settings = p.settings(engine, plan.max_neighbours);
                        let point = (
                            settings.softness,
                            settings.steps_per_contact,
                            settings.precision,
                        );
                        for &t in &plan.threads {
                            let pool = rayon::ThreadPoolBuilder::new()
                                .num_threads(t)
                                .build()
                                .map_err(|e| e.to_string())?;
                            let r = Timed::new(
                                EngineSpec::DemCpu(settings),
                                &state,
                                system.e,
                                None,
                                Some(pool),
                                plan.warmup_cpp,
                            )?;
                            runners.push((blank(engine, "cpu".into(), t, Some(point)), Some(r)));
                        }
                    }
                }
                EngineKind::DemGpu => {
                    for p in &plan.dem_points {
                        let settings = p.settings(engine, plan.max_neighbours);
                        let point = (
                            settings.softness,
                            settings.steps_per_contact,
                            settings.precision,
                        );
                        let mut rec = blank(engine, device.adapter_name(), 1, Some(point));
                        match device.unavailable(point.2) {
                            Some(why) => {
                                rec.adapter = "none".into();
                                rec.skipped = Some(why);
                                runners.push((rec, None));
                            }
                            None => {
                                let r = Timed::new(
                                    device.spec(settings)?,
                                    &state,
                                    system.e,
                                    None,
                                    None,
                                    plan.warmup_cpp,
                                )?;
                                runners.push((rec, Some(r)));
                            }
                        }
                    }
                }
            }
        }
        // Interleave: every engine's window k before any engine's window k + 1.
        let mut best: Vec<Option<Window>> = vec![None; runners.len()];
        for _ in 0..plan.repeats.max(1) {
            for (k, (_, runner)) in runners.iter_mut().enumerate() {
                let Some(runner) = runner else { continue };
                let w = runner.window(plan.cpp)?;
                if best[k].is_none_or(|b| w.wall_per_100cpp() < b.wall_per_100cpp()) {
                    best[k] = Some(w);
                }
            }
        }
        let load = load_average();
        let mut records: Vec<Record> = Vec::new();
        for ((mut rec, runner), w) in runners.into_iter().zip(best) {
            if let (Some(runner), Some(w)) = (runner, w) {
                rec.collisions_per_s = Some(w.collisions as f64 / w.wall_s);
                rec.particle_steps_per_s =
                    (rec.engine != "edmd").then(|| w.particle_steps as f64 / w.wall_s);
                rec.wall_s_per_100cpp = Some(w.wall_per_100cpp());
                rec.window_cpp = Some(w.cpp);
                rec.cpu_per_wall = (w.cpu_s > 0.0).then(|| w.cpu_s / w.wall_s);
                rec.collapses = runner.collapses;
            }
            rec.load_average = load;
            records.push(rec);
        }
        let reference = records
            .iter()
            .find(|r| r.wall_s_per_100cpp.is_some())
            .map(|r| (r.engine, r.wall_s_per_100cpp.unwrap_or(f64::NAN)));
        for rec in &mut records {
            if let (Some((name, base)), Some(w)) = (reference, rec.wall_s_per_100cpp) {
                rec.reference = Some(name);
                rec.speedup = Some(base / w);
            }
            line(rec);
        }
        all.extend(records);
    }
    Ok(all)
}

/// The table: one line per record, the ratio to the system's reference engine last.
pub fn table_header() -> String {
    format!(
        "{:<8} {:>7} {:>5} {:>4} {:>7} {:>5} {:>4} {:>3} {:>11} {:>11} {:>10} {:>8} {:>13}  {}",
        "engine",
        "n",
        "phi",
        "e",
        "eps",
        "S",
        "prec",
        "thr",
        "coll/s",
        "p-steps/s",
        "s/100cpp",
        "cpu/wall",
        "speedup",
        "adapter"
    )
}

/// One line of the table for `r`.
pub fn table_line(r: &Record) -> String {
    let num = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
    let (eps, s, p) = match r.dem {
        Some((e, s, p)) => (format!("{e}"), format!("{s}"), p.name().to_string()),
        None => ("-".into(), "-".into(), "-".into()),
    };
    let speedup = match (r.speedup, r.reference) {
        (Some(x), Some(name)) => format!("{x:.3}× {name}"),
        _ => "-".into(),
    };
    let mut line = format!(
        "{:<8} {:>7} {:>5} {:>4} {:>7} {:>5} {:>4} {:>3} {:>11} {:>11} {:>10} {:>8} {:>13}  {}",
        r.engine,
        r.system.n,
        r.system.phi,
        r.system.e,
        eps,
        s,
        p,
        r.threads,
        num(r.collisions_per_s),
        num(r.particle_steps_per_s),
        r.wall_s_per_100cpp
            .map_or("-".to_string(), |v| format!("{v:.3}")),
        r.cpu_per_wall
            .map_or("-".to_string(), |v| format!("{v:.2}")),
        speedup,
        r.adapter
    );
    if let Some(why) = &r.skipped {
        line.push_str(&format!("  skipped: {why}"));
    }
    if r.collapses > 0 {
        line.push_str(&format!("  ({} collapses, restarted)", r.collapses));
    }
    line
}
