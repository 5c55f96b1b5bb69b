//! What `bench` measures: the systems every engine runs, the soft-sphere settings, the engines,
//! threads and windows ([`BenchPlan`]).

use crate::precision::Precision;
use crate::protocol::dem::{default_precision, DemSettings};
use crate::protocol::engine::EngineKind;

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

/// How each engine setting is timed: a warm-up, then `repeats` windows of `cpp` each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Windows {
    /// Collisions per particle of one measured window (at least; see [`MIN_WINDOW_S`]).
    pub cpp: f64,
    /// Warm-up before the first window, in cpp.
    pub warmup_cpp: f64,
    /// Windows per engine; the best is kept.
    pub repeats: usize,
}

impl Windows {
    /// The cpp one engine setting runs after its melt: the warm-up and every window.
    pub fn total_cpp(&self) -> f64 {
        self.warmup_cpp + self.cpp * self.repeats.max(1) as f64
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
    /// The warm-up and the measured windows of each engine setting.
    pub windows: Windows,
    /// edmd's TC model (`--tc`), for systems that collapse without it.
    pub tc: Option<f64>,
    /// dem-gpu adapter (substring of its name).
    pub adapter: Option<String>,
    /// Seed of the initial state.
    pub seed: u64,
    /// dem: neighbour-list capacity per particle (`--max-neighbours`; `None`: the default).
    pub max_neighbours: Option<u32>,
}

impl BenchPlan {
    /// The plan through the one admission ([`crate::engine::admission::admit`]) before any
    /// state is melted: per dem point (its own softness and steps for the cost model), every
    /// system's engines, each run for the melt, the warm-up and its windows, all of a system's
    /// engines alive at once (their windows interleave). Refuses naming `--n` or `--cpp`
    /// (the time only without `no_time_limit`, `--no-time-limit`).
    pub fn admit(&self, no_time_limit: bool) -> Result<(), crate::error::InputError> {
        use crate::engine::admission::{admit, Request, Work};
        let melt_cpp = crate::protocol::Scene::default().melt_cpp;
        let windows_cpp = self.windows.total_cpp();
        let points: Vec<Option<&DemPoint>> = if self.dem_points.is_empty() {
            vec![None]
        } else {
            self.dem_points.iter().map(Some).collect()
        };
        for point in points {
            let options = crate::engine::EngineOptions {
                softness: point.map(|p| p.softness),
                steps_per_contact: point.map(|p| p.steps_per_contact),
                precision: point.and_then(|p| p.precision),
                max_neighbours: self.max_neighbours,
                adapter: self.adapter.clone(),
                edmd_only: Vec::new(),
            };
            for system in &self.systems {
                let works: Vec<Work> = self
                    .engines
                    .iter()
                    .map(|&kind| Work {
                        kind,
                        n: system.n,
                        box_length: crate::state::box_length_for(system.n, system.phi),
                        engine_cpp: melt_cpp + windows_cpp,
                        melt_cpp,
                        runs: 1,
                        placed: system.phi <= crate::state::PHI_RANDOM_PLACEMENT_MAX,
                    })
                    .collect();
                let held = works.len() * self.threads.len().max(1);
                admit(
                    &Request {
                        options: &options,
                        works,
                        at_once: 1,
                        held: Some(held),
                        size_option: "--n",
                        cpp_option: "--cpp",
                        no_time_limit,
                    },
                    crate::machine::mem_available_bytes(),
                )?;
            }
        }
        Ok(())
    }
}
