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

pub mod device;
pub mod gpu_cost;
pub mod plan;
pub mod trade;
pub mod window;

use serde_json::Value;

use crate::engine::edmd::melted_state;
use crate::engine::EngineSpec;
use crate::machine::{cores, load_average};
use crate::precision::Precision;
use crate::protocol::engine::EngineKind;
use crate::protocol::Scene;
use crate::state::ParticleState;
use device::Device;
use plan::{BenchPlan, System};
use window::{Timed, Window};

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
                        let point = settings.point();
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
                                plan.windows.warmup_cpp,
                            )?;
                            runners.push((blank(engine, "cpu".into(), t, Some(point)), Some(r)));
                        }
                    }
                }
                EngineKind::DemGpu => {
                    for p in &plan.dem_points {
                        let settings = p.settings(engine, plan.max_neighbours);
                        let point = settings.point();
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
                                    plan.windows.warmup_cpp,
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
        for _ in 0..plan.windows.repeats.max(1) {
            for (k, (_, runner)) in runners.iter_mut().enumerate() {
                let Some(runner) = runner else { continue };
                let w = runner.window(plan.windows.cpp)?;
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
