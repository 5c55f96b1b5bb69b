//! The speed–accuracy trade of the soft-sphere engines (issue 8 item 2): for each engine
//! (dem-cpu, dem-gpu), softness ε, steps per contact S and precision, the error against edmd
//! (same e, φ, N) in the Haff rate per cpp, a2 and the reduced collision frequency ν/√T, and the
//! cost in CPU seconds per 100 cpp; the Pareto front of error against cost over both engines'
//! points, drawn as SVG and PNG; the default (ε, S) chosen from it.
//!
//! Method. edmd runs `edmd_seeds` seeds, each dem engine `seeds` seeds (the first ones of edmd's,
//! so each dem replica starts from the same melted state as an edmd one), one run per seed (as
//! `run` does; dem-gpu with a batch of one replica), all with the run protocol
//! (melt, rescaling to T0, samples every cpp, no spectra) over `cpp` collisions per particle.
//! Per run: the Haff rate −d ln T/d cpp (least squares over the whole run), the mean a2 from
//! `a2_from` cpp on (a2 relaxes within a few cpp), ν/√T = Σ Δcpp / Σ Δt·√T̄. The errors are
//! dem/edmd − 1 of the seed means (a2: the difference), with one standard error from the scatter
//! of the seeds of both engines added in quadrature. The error a point is ranked by is the larger
//! of the Haff-rate and frequency errors in absolute value. The cost is CPU seconds (all threads
//! of the process, [`crate::machine::process_cpu_s`]) per 100 cpp on `threads` threads: on the shared
//! machine the wall time of a run included up to 3× of other processes' time, CPU time does not.
//! dem-cpu's includes its edmd melt (10 cpp of edmd, under 1% of a dem run); edmd's is scaled by
//! cpp/(cpp + melt) to remove its melt. dem-gpu's is the process's CPU seconds during `run_engine`
//! only: on a software adapter (lavapipe) the device's threads are this process's threads, so it
//! is the CPU cost of the emulated GPU; on a real GPU it is only the host's share (the GPU's own
//! time is not in it, and wall seconds are the figure there). It leaves out the melt and the
//! engine's construction (shader compilation, a one-off of seconds on lavapipe that a long run
//! pays once). Points with S/ε above `max_steps_per_cpp` are skipped.

pub mod csv;
pub mod pareto;
pub mod report;

use super::device::Device;
use super::plan::System;
use crate::engine::edmd::run_edmd;
use crate::engine::EngineSpec;
use crate::machine::{cpu_since, load_averages, process_cpu_s};
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::EngineKind;
use crate::protocol::{log_temperature_slope, mean_a2, run_engine, Row, RunRecord, Scene};
use pareto::mark_pareto;

/// What the trade measures.
#[derive(Debug, Clone, PartialEq)]
pub struct TradePlan {
    /// The system (e, φ, N) both engines run.
    pub system: System,
    /// Softness values ε.
    pub softness: Vec<f64>,
    /// Steps per contact S.
    pub steps_per_contact: Vec<f64>,
    /// Precisions.
    pub precisions: Vec<Precision>,
    /// cpp per run.
    pub cpp: f64,
    /// dem seeds per point (1..=seeds).
    pub seeds: u64,
    /// edmd seeds (1..=edmd_seeds); at least `seeds`.
    pub edmd_seeds: u64,
    /// dem-cpu threads.
    pub threads: usize,
    /// Skip points whose S/ε (steps per cpp, the cost) exceeds this.
    pub max_steps_per_cpp: f64,
    /// The dem engines measured, in order ([`EngineKind::DemCpu`], [`EngineKind::DemGpu`]).
    pub engines: Vec<EngineKind>,
    /// dem-gpu's softness values (a smaller grid: on lavapipe a point costs 10–100× dem-cpu's).
    pub gpu_softness: Vec<f64>,
    /// dem-gpu's steps per contact.
    pub gpu_steps_per_contact: Vec<f64>,
    /// Neighbour-list capacity per particle (`--max-neighbours`; `None`: the default).
    pub max_neighbours: Option<u32>,
}

impl TradePlan {
    /// The (ε, S) grid `engine` runs.
    pub fn grid(&self, engine: EngineKind) -> (&[f64], &[f64]) {
        match engine {
            EngineKind::DemGpu => (&self.gpu_softness, &self.gpu_steps_per_contact),
            _ => (&self.softness, &self.steps_per_contact),
        }
    }

    /// The trade through the one admission ([`crate::engine::admission::admit`]) before any
    /// run: the edmd reference's seeds, then every dem engine's (ε, S) point (its own settings
    /// for the cost model) with its seeds and precisions, each run one after another for the
    /// melt and `cpp`. Refuses naming `--n` or `--cpp` (the time only without `no_time_limit`,
    /// `--no-time-limit`).
    pub fn admit(&self, no_time_limit: bool) -> Result<(), crate::error::InputError> {
        use crate::engine::admission::{admit, Request, Work};
        let system = self.system;
        let work = |kind, runs: u64| Work {
            kind,
            n: system.n,
            box_length: crate::state::box_length_for(system.n, system.phi),
            engine_cpp: crate::protocol::Scene::default().melt_cpp + self.cpp,
            melt_cpp: crate::protocol::Scene::default().melt_cpp,
            runs: runs.max(1) as usize,
            placed: system.phi <= crate::state::PHI_RANDOM_PLACEMENT_MAX,
        };
        let check = |options: &crate::engine::EngineOptions, works: Vec<Work>| {
            admit(
                &Request {
                    options,
                    works,
                    at_once: 1,
                    held: None,
                    size_option: "--n",
                    cpp_option: "--cpp",
                    no_time_limit,
                },
                crate::machine::mem_available_bytes(),
            )
            .map(|_| ())
        };
        check(
            &crate::engine::EngineOptions::default(),
            vec![work(EngineKind::Edmd, self.edmd_seeds)],
        )?;
        for &engine in &self.engines {
            let (softness, steps) = self.grid(engine);
            for (&eps, &s) in softness
                .iter()
                .flat_map(|e| steps.iter().map(move |s| (e, s)))
            {
                let options = crate::engine::EngineOptions {
                    softness: Some(eps),
                    steps_per_contact: Some(s),
                    max_neighbours: self.max_neighbours,
                    ..crate::engine::EngineOptions::default()
                };
                let runs = self.seeds * self.precisions.len().max(1) as u64;
                check(&options, vec![work(engine, runs)])?;
            }
        }
        Ok(())
    }

    /// Every S of either grid, in order of first appearance (the plot's colours).
    pub fn all_steps_per_contact(&self) -> Vec<f64> {
        let mut all: Vec<f64> = Vec::new();
        for &s in self
            .steps_per_contact
            .iter()
            .chain(&self.gpu_steps_per_contact)
        {
            if !all.contains(&s) {
                all.push(s);
            }
        }
        all
    }
}

/// Mean and standard error of the mean of some samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean (0 with one sample).
    pub se: f64,
}

impl Estimate {
    /// Mean and standard error of `v`.
    pub fn of(v: &[f64]) -> Self {
        let k = v.len() as f64;
        let mean = v.iter().sum::<f64>() / k;
        let se = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt()
        } else {
            0.0
        };
        Self { mean, se }
    }
}

/// The three observables of one engine setting over its seeds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observables {
    /// Haff rate per cpp, −d ln T/d cpp.
    pub haff_rate: Estimate,
    /// Mean a2.
    pub a2: Estimate,
    /// Reduced collision frequency ν/√T (cpp per unit time at T = 1).
    pub frequency: Estimate,
}

impl Observables {
    /// The three in the order of trade.csv's columns: Haff rate, a2, ν/√T.
    pub fn each(&self) -> [Estimate; 3] {
        [self.haff_rate, self.a2, self.frequency]
    }
}

/// One point of the trade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TradePoint {
    /// The dem engine ([`EngineKind::DemCpu`] or [`EngineKind::DemGpu`]).
    pub engine: EngineKind,
    /// Softness ε.
    pub softness: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// Precision.
    pub precision: Precision,
    /// dem's observables.
    pub dem: Observables,
    /// Haff rate: dem/edmd − 1 and its standard error.
    pub haff_error: Estimate,
    /// a2: dem − edmd and its standard error.
    pub a2_error: Estimate,
    /// ν/√T: dem/edmd − 1 and its standard error.
    pub frequency_error: Estimate,
    /// Cost: CPU seconds of the process per 100 cpp (see the module documentation).
    pub cpu_s_per_100cpp: f64,
    /// Particle-steps per CPU second of the dem runs.
    pub particle_steps_per_cpu_s: f64,
    /// Whether no other point is both cheaper and more accurate.
    pub pareto: bool,
}

impl TradePoint {
    /// What the point is, as the first cells of a row of trade.csv and report.md: engine, ε, S,
    /// precision, joined by `sep`.
    pub fn setting_cells(&self, sep: &str) -> String {
        let cells = [
            self.engine.name().to_string(),
            self.softness.to_string(),
            self.steps_per_contact.to_string(),
            self.precision.name().to_string(),
        ];
        cells.join(sep)
    }

    /// The errors of [`Observables::each`], in its order: Haff rate, a2, ν/√T.
    pub fn errors(&self) -> [Estimate; 3] {
        [self.haff_error, self.a2_error, self.frequency_error]
    }

    /// The point's three errors as the progress line and report.md write them: the Haff rate
    /// and ν/√T in percent, a2 absolute, each `± its standard error` (`sep` between them).
    pub fn errors_text(&self, labels: [&str; 3], sep: &str) -> String {
        let percent = |e: Estimate| format!("{:+.2}% ± {:.2}", 100.0 * e.mean, 100.0 * e.se);
        let a2 = format!("{:+.4} ± {:.4}", self.a2_error.mean, self.a2_error.se);
        let cells = [percent(self.haff_error), a2, percent(self.frequency_error)];
        labels
            .iter()
            .zip(cells)
            .map(|(label, cell)| format!("{label}{cell}"))
            .collect::<Vec<_>>()
            .join(sep)
    }

    /// The error the point is ranked by: max(|Haff-rate error|, |frequency error|).
    pub fn error(&self) -> f64 {
        self.haff_error
            .mean
            .abs()
            .max(self.frequency_error.mean.abs())
    }

    /// The standard error of [`Self::error`] (of whichever term is the larger).
    pub fn error_se(&self) -> f64 {
        if self.haff_error.mean.abs() >= self.frequency_error.mean.abs() {
            self.haff_error.se
        } else {
            self.frequency_error.se
        }
    }
}

/// The whole trade: the reference and the points.
#[derive(Debug, Clone, PartialEq)]
pub struct Trade {
    /// The plan measured.
    pub plan: TradePlan,
    /// edmd's observables.
    pub edmd: Observables,
    /// edmd's wall seconds per 100 cpp (one core).
    pub edmd_cpu_s_per_100cpp: f64,
    /// The points.
    pub points: Vec<TradePoint>,
    /// dem-gpu's adapter name (`None` when dem-gpu was not measured).
    pub gpu_adapter: Option<String>,
    /// Whether that adapter is a software driver on the CPU (lavapipe).
    pub gpu_software: bool,
    /// The 1-, 5- and 15-minute load averages (as `uptime` prints them) when the measurement
    /// began.
    pub load_start: Option<String>,
}

/// Reduced collision frequency ν/√T: Σ Δcpp / Σ Δt·√T̄ over the samples (T̄ the geometric mean
/// of the interval's ends), which removes the cooling.
pub fn reduced_frequency(rows: &[Row]) -> f64 {
    let (mut c, mut t) = (0.0, 0.0);
    for w in rows.windows(2) {
        c += w[1].cpp - w[0].cpp;
        t += (w[1].time - w[0].time) * (w[0].temperature * w[1].temperature).powf(0.25);
    }
    c / t
}

/// The cpp from which a2 is averaged: a2 relaxes from the melt's Maxwellian within a few cpp.
pub fn a2_from(cpp: f64) -> f64 {
    (0.25 * cpp).min(10.0)
}

fn observe(runs: &[RunRecord], cpp: f64) -> Observables {
    let haff: Vec<f64> = runs
        .iter()
        .map(|r| -log_temperature_slope(&r.rows, 0.0, cpp).unwrap_or(f64::NAN))
        .collect();
    let a2: Vec<f64> = runs
        .iter()
        .map(|r| mean_a2(&r.rows, a2_from(cpp), cpp).unwrap_or(f64::NAN))
        .collect();
    let nu: Vec<f64> = runs.iter().map(|r| reduced_frequency(&r.rows)).collect();
    Observables {
        haff_rate: Estimate::of(&haff),
        a2: Estimate::of(&a2),
        frequency: Estimate::of(&nu),
    }
}

/// dem/edmd − 1 with the relative standard errors added in quadrature.
fn ratio_error(dem: Estimate, edmd: Estimate) -> Estimate {
    let r = dem.mean / edmd.mean;
    Estimate {
        mean: r - 1.0,
        se: r * ((dem.se / dem.mean).powi(2) + (edmd.se / edmd.mean).powi(2)).sqrt(),
    }
}

fn scene(plan: &TradePlan, seed: u64) -> Result<Scene, String> {
    Scene {
        e: plan.system.e,
        phi: plan.system.phi,
        n: Some(plan.system.n),
        cpp: plan.cpp,
        sample_every: 1.0,
        spectra: false,
        seed,
        ..Scene::default()
    }
    .resolve()
    .map_err(|e| e.to_string())
}

/// One dem run of `scene` on `engine` (dem-cpu on `pool`, dem-gpu on `device`), melted and
/// built as every run is ([`EngineSpec::build`]); returns the record and the CPU seconds of the
/// process during the run loop and during the melt and the engine's construction (see the
/// module documentation).
fn dem_run(
    engine: EngineKind,
    scene: &Scene,
    settings: &DemSettings,
    device: &Device,
    pool: &rayon::ThreadPool,
) -> Result<(RunRecord, f64, f64), String> {
    let spec = match engine {
        EngineKind::DemGpu => device.spec(*settings)?,
        _ => EngineSpec::DemCpu(*settings),
    };
    let cpu0 = process_cpu_s();
    let (mut dem, melt) = spec
        .build(std::slice::from_ref(scene), None)
        .map_err(|e| e.to_string())?;
    let setup_s = cpu_since(cpu0);
    let cpu0 = process_cpu_s();
    let rec = pool
        .install(|| run_engine(scene, dem.as_mut(), &mut [Vec::new()], &melt, &mut |_| {}))
        .map(|mut v| v.swap_remove(0).0)
        .map_err(|e| e.to_string())?;
    Ok((rec, cpu_since(cpu0), setup_s))
}

/// Measure the trade; `progress` gets one line per finished point. `device` is dem-gpu's adapter
/// (unused when the plan has no dem-gpu); dem-gpu's f64 points are skipped, with a line, where
/// the adapter lacks SHADER_F64.
pub fn measure(
    plan: &TradePlan,
    device: &Device,
    mut progress: impl FnMut(&str),
) -> Result<Trade, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.threads)
        .build()
        .map_err(|e| e.to_string())?;
    let load_start = load_averages();
    let mut edmd_runs = Vec::new();
    let mut edmd_cpu_s = 0.0;
    for seed in 1..=plan.edmd_seeds.max(plan.seeds) {
        let s = scene(plan, seed)?;
        let cpu0 = process_cpu_s();
        let (rec, _) = run_edmd(&s, None, &mut [], &mut |_| {}).map_err(|e| e.to_string())?;
        edmd_cpu_s += cpu_since(cpu0) * s.cpp / (s.cpp + s.melt_cpp);
        if rec.collapsed {
            return Err(format!(
                "edmd collapsed at {:.1} cpp (seed {seed}): choose a system that stays homogeneous",
                rec.cpp_reached
            ));
        }
        edmd_runs.push(rec);
    }
    let edmd = observe(&edmd_runs, plan.cpp);
    let edmd_engine_s = edmd_cpu_s;
    let edmd_cpp: f64 = edmd_runs.iter().map(|r| r.cpp_reached).sum();
    progress(&format!(
        "edmd ({} seeds): haff rate {:.5} ± {:.5}, a2 {:.4} ± {:.4}, nu/sqrtT {:.4} ± {:.4}",
        edmd_runs.len(),
        edmd.haff_rate.mean,
        edmd.haff_rate.se,
        edmd.a2.mean,
        edmd.a2.se,
        edmd.frequency.mean,
        edmd.frequency.se
    ));
    let mut points = Vec::new();
    let mut gpu_adapter = None;
    for &engine in &plan.engines {
        if engine == EngineKind::DemGpu {
            gpu_adapter = Some(device.adapter_name());
        }
        let (softness, spc) = plan.grid(engine);
        for &precision in &plan.precisions {
            if engine == EngineKind::DemGpu {
                if let Some(why) = device.unavailable(precision) {
                    progress(&format!("dem-gpu {}: skipped, {why}", precision.name()));
                    continue;
                }
            }
            for &s in spc {
                for &eps in softness {
                    let name = engine.name();
                    if s / eps > plan.max_steps_per_cpp {
                        progress(&format!(
                        "{name} eps {eps} S {s} {}: skipped, S/eps = {:.0} steps per cpp is above --max-steps-per-cpp",
                        precision.name(),
                        s / eps
                    ));
                        continue;
                    }
                    let settings = DemSettings {
                        softness: eps,
                        steps_per_contact: s,
                        precision,
                        max_neighbours: plan.max_neighbours,
                    };
                    let mut runs = Vec::new();
                    let cpu0 = process_cpu_s();
                    let (mut gpu_s, mut setup_s) = (0.0, 0.0);
                    for seed in 1..=plan.seeds {
                        let sc = scene(plan, seed)?;
                        let rec = dem_run(engine, &sc, &settings, device, &pool)
                            .map(|(r, c, k)| {
                                gpu_s += c;
                                setup_s += k;
                                r
                            })
                            .map_err(|e| {
                                format!("{name} eps {eps}, S {s}, {}: {e}", precision.name())
                            })?;
                        runs.push(rec);
                    }
                    let dem = observe(&runs, plan.cpp);
                    let engine_s = match engine {
                        EngineKind::DemGpu => gpu_s,
                        _ => cpu_since(cpu0),
                    };
                    let cpp: f64 = runs.iter().map(|r| r.cpp_reached).sum();
                    let steps: u64 = runs.iter().map(RunRecord::steps).sum();
                    let p = TradePoint {
                        engine,
                        softness: eps,
                        steps_per_contact: s,
                        precision,
                        dem,
                        haff_error: ratio_error(dem.haff_rate, edmd.haff_rate),
                        a2_error: Estimate {
                            mean: dem.a2.mean - edmd.a2.mean,
                            se: dem.a2.se.hypot(edmd.a2.se),
                        },
                        frequency_error: ratio_error(dem.frequency, edmd.frequency),
                        cpu_s_per_100cpp: 100.0 * engine_s / cpp,
                        particle_steps_per_cpu_s: steps as f64 * plan.system.n as f64 / engine_s,
                        pareto: false,
                    };
                    progress(&format!(
                        "{name} eps {eps} S {s} {}: {}, {:.2} CPU s/100cpp{}",
                        precision.name(),
                        p.errors_text(["haff ", "a2 ", "nu "], ", "),
                        p.cpu_s_per_100cpp,
                        if engine == EngineKind::DemGpu {
                            format!(" (+ {setup_s:.1} CPU s of engine construction, not counted)")
                        } else {
                            String::new()
                        }
                    ));
                    points.push(p);
                }
            }
        }
    }
    mark_pareto(&mut points);
    Ok(Trade {
        plan: plan.clone(),
        edmd,
        edmd_cpu_s_per_100cpp: 100.0 * edmd_engine_s / edmd_cpp,
        points,
        gpu_adapter,
        gpu_software: device.is_software(),
        load_start,
    })
}
