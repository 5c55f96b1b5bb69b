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

use std::io::Write;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Device, System};
use crate::engine::edmd::run_edmd;
use crate::engine::EngineSpec;
use crate::machine::{cpu_since, load_averages, process_cpu_s};
use crate::plot::font::FAMILY;
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::EngineKind;
use crate::protocol::{log_temperature_slope, mean_a2, run_engine, Row, RunRecord, Scene};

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
                    "{name} eps {eps} S {s} {}: haff {:+.2}% ± {:.2}, a2 {:+.4} ± {:.4}, nu {:+.2}% ± {:.2}, {:.2} CPU s/100cpp{}",
                    precision.name(),
                    100.0 * p.haff_error.mean,
                    100.0 * p.haff_error.se,
                    p.a2_error.mean,
                    p.a2_error.se,
                    100.0 * p.frequency_error.mean,
                    100.0 * p.frequency_error.se,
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

/// Mark the points no other point dominates (cheaper or as cheap, and more accurate or as
/// accurate, strictly better in one).
pub fn mark_pareto(points: &mut [TradePoint]) {
    let keys: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.cpu_s_per_100cpp, p.error()))
        .collect();
    for (i, p) in points.iter_mut().enumerate() {
        let (c, e) = keys[i];
        p.pareto = !keys
            .iter()
            .enumerate()
            .any(|(j, &(cj, ej))| j != i && cj <= c && ej <= e && (cj < c || ej < e));
    }
}

/// The default rule: the cheapest point whose Haff-rate and frequency errors are within
/// `tolerance` even at two standard errors (|mean| + 2·se ≤ tolerance).
pub fn choose_default(points: &[TradePoint], tolerance: f64) -> Option<&TradePoint> {
    points
        .iter()
        .filter(|p| {
            p.haff_error.mean.abs() + 2.0 * p.haff_error.se <= tolerance
                && p.frequency_error.mean.abs() + 2.0 * p.frequency_error.se <= tolerance
        })
        .min_by(|a, b| a.cpu_s_per_100cpp.total_cmp(&b.cpu_s_per_100cpp))
}

/// The CSV columns of `trade.csv`.
pub const CSV_HEADER: &str = "engine,softness,steps_per_contact,precision,haff_rate,haff_rate_se,haff_error,haff_error_se,a2,a2_se,a2_error,a2_error_se,frequency,frequency_se,frequency_error,frequency_error_se,error,cpu_s_per_100cpp,particle_steps_per_cpu_s,pareto";

/// `trade.csv`: edmd's row first (errors 0 by definition), then one row per point.
pub fn csv(trade: &Trade) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    let o = &trade.edmd;
    out.push_str(&format!(
        "edmd,,,f64,{},{},0,0,{},{},0,0,{},{},0,0,0,{},,true\n",
        o.haff_rate.mean,
        o.haff_rate.se,
        o.a2.mean,
        o.a2.se,
        o.frequency.mean,
        o.frequency.se,
        trade.edmd_cpu_s_per_100cpp
    ));
    for p in &trade.points {
        let d = &p.dem;
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.engine.name(),
            p.softness,
            p.steps_per_contact,
            p.precision.name(),
            d.haff_rate.mean,
            d.haff_rate.se,
            p.haff_error.mean,
            p.haff_error.se,
            d.a2.mean,
            d.a2.se,
            p.a2_error.mean,
            p.a2_error.se,
            d.frequency.mean,
            d.frequency.se,
            p.frequency_error.mean,
            p.frequency_error.se,
            p.error(),
            p.cpu_s_per_100cpp,
            p.particle_steps_per_cpu_s,
            p.pareto
        ));
    }
    out
}

/// The default rule's choice for `engine`'s points alone (see [`choose_default`]).
pub fn choose_default_for(
    points: &[TradePoint],
    engine: EngineKind,
    tolerance: f64,
) -> Option<TradePoint> {
    let own: Vec<TradePoint> = points
        .iter()
        .filter(|p| p.engine == engine)
        .copied()
        .collect();
    choose_default(&own, tolerance).copied()
}

/// Read back a `trade.csv` written by [`csv`] (to redraw the plot without measuring again,
/// `bench --trade --replot`): the edmd row and the points. The plan's engines, grids and
/// precisions are those of the rows, in order; `system` is the one measured (the CSV does not
/// hold it); what the CSV does not hold either (cpp, seeds, threads, adapter, load) is 0 or
/// `None`, so the result is for [`csv`] and [`plot`], not for [`markdown`].
pub fn read_csv(text: &str, system: System) -> Result<Trade, String> {
    let mut lines = text.lines();
    if lines.next() != Some(CSV_HEADER) {
        return Err("the first line is not trade.csv's header".into());
    }
    let mut edmd = None;
    let mut points = Vec::new();
    for (k, line) in lines.enumerate() {
        let bad = |what: &str| format!("line {}: {what}", k + 2);
        let v: Vec<&str> = line.split(',').collect();
        if v.len() != CSV_HEADER.split(',').count() {
            return Err(bad("wrong number of columns"));
        }
        let num = |i: usize| -> Result<f64, String> {
            v[i].parse::<f64>()
                .map_err(|_| bad(&format!("'{}' is not a number", v[i])))
        };
        let est = |i: usize| -> Result<Estimate, String> {
            Ok(Estimate {
                mean: num(i)?,
                se: num(i + 1)?,
            })
        };
        let obs = Observables {
            haff_rate: est(4)?,
            a2: est(8)?,
            frequency: est(12)?,
        };
        if v[0] == "edmd" {
            edmd = Some((obs, num(17)?));
            continue;
        }
        let engine = match EngineKind::parse(v[0]) {
            Some(e @ (EngineKind::DemCpu | EngineKind::DemGpu)) => e,
            _ => return Err(bad(&format!("'{}' is not a dem engine", v[0]))),
        };
        let precision = match v[3] {
            "f32" => Precision::F32,
            "f64" => Precision::F64,
            other => return Err(bad(&format!("'{other}' is not a precision"))),
        };
        points.push(TradePoint {
            engine,
            softness: num(1)?,
            steps_per_contact: num(2)?,
            precision,
            dem: obs,
            haff_error: est(6)?,
            a2_error: est(10)?,
            frequency_error: est(14)?,
            cpu_s_per_100cpp: num(17)?,
            particle_steps_per_cpu_s: num(18)?,
            pareto: v[19] == "true",
        });
    }
    let (edmd, edmd_cost) = edmd.ok_or("no edmd row")?;
    let mut engines: Vec<EngineKind> = Vec::new();
    let mut precisions: Vec<Precision> = Vec::new();
    let (mut cpu_grid, mut gpu_grid) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    for q in &points {
        if !engines.contains(&q.engine) {
            engines.push(q.engine);
        }
        if !precisions.contains(&q.precision) {
            precisions.push(q.precision);
        }
        let (eps, spc): &mut (Vec<f64>, Vec<f64>) = match q.engine {
            EngineKind::DemGpu => &mut gpu_grid,
            _ => &mut cpu_grid,
        };
        if !eps.contains(&q.softness) {
            eps.push(q.softness);
        }
        if !spc.contains(&q.steps_per_contact) {
            spc.push(q.steps_per_contact);
        }
    }
    Ok(Trade {
        plan: TradePlan {
            system,
            softness: cpu_grid.0,
            steps_per_contact: cpu_grid.1,
            precisions,
            cpp: 0.0,
            seeds: 0,
            edmd_seeds: 0,
            threads: 0,
            max_steps_per_cpp: f64::INFINITY,
            max_neighbours: None,
            engines,
            gpu_softness: gpu_grid.0,
            gpu_steps_per_contact: gpu_grid.1,
        },
        edmd,
        edmd_cpu_s_per_100cpp: edmd_cost,
        points,
        gpu_adapter: None,
        gpu_software: false,
        load_start: None,
    })
}

/// `trade.md`: the same numbers as a Markdown table, in percent, with the facts a reader needs
/// to weigh them (command, commit, load, adapter, what the cost of each engine is).
pub fn markdown(trade: &Trade, command: &str) -> String {
    let p = &trade.plan;
    let load = |l: Option<String>| l.unwrap_or_else(|| "?".into());
    let engines: Vec<&str> = p.engines.iter().map(|e| e.name()).collect();
    let mut out = format!(
        "# The trade: {} against edmd (N = {}, φ = {}, e = {})\n\n\
         Generated by `{command}` at commit `{}` ({} cpp per run, dem {} seeds, edmd {} seeds, \
         dem-cpu on {} thread(s); finished {}; load average (1, 5, 15 min, as `uptime`) {} at \
         the start, {} at the end, on {} cores shared with other work). Errors are dem/edmd − 1 (a2: dem − edmd) ± one \
         standard error of the seed means. Cost is CPU seconds per 100 cpp: for dem-cpu all \
         threads of the process during the runs (its edmd melt included), for edmd one core. \
         ★ marks the Pareto front of max(|Haff|, |ν|) against cost, both engines' points in one \
         front.\n\n",
        engines.join(" and "),
        p.system.n,
        p.system.phi,
        p.system.e,
        crate::protocol::output::git_rev(),
        p.cpp,
        p.seeds,
        p.edmd_seeds.max(p.seeds),
        p.threads,
        utc_date(),
        load(trade.load_start.clone()),
        load(load_averages()),
        super::cores(),
    );
    if let Some(adapter) = &trade.gpu_adapter {
        if trade.gpu_software {
            out.push_str(&format!(
                "dem-gpu ran on '{adapter}', a software Vulkan driver on this machine's CPU cores: \
                 its cost column is the CPU seconds of this process during `run_engine` (the \
                 driver's threads are the process's), i.e. what the emulated GPU costs the CPU, \
                 **not a GPU's time**. It leaves out the engine's construction (shader \
                 compilation, paid once per run). dem-gpu ran a smaller grid (ε × S below): on \
                 this driver a point costs several times dem-cpu's.\n\n"
            ));
        } else {
            out.push_str(&format!(
                "dem-gpu ran on '{adapter}': its cost column is the host CPU seconds of this \
                 process during `run_engine`, not the GPU's time (wall seconds are the figure for \
                 a GPU: `granhcs-gpu bench`).\n\n"
            ));
        }
    }
    out.push_str(&format!(
        "edmd: Haff rate {:.5} ± {:.5} per cpp, a2 {:.4} ± {:.4}, ν/√T {:.4} ± {:.4}, \
         {:.3} CPU s per 100 cpp.\n\n\
         | engine | ε | S | precision | Haff rate | a2 | ν/√T | CPU s / 100 cpp | particle-steps per CPU s | front |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        trade.edmd.haff_rate.mean,
        trade.edmd.haff_rate.se,
        trade.edmd.a2.mean,
        trade.edmd.a2.se,
        trade.edmd.frequency.mean,
        trade.edmd.frequency.se,
        trade.edmd_cpu_s_per_100cpp,
    ));
    for q in &trade.points {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:+.2}% ± {:.2} | {:+.4} ± {:.4} | {:+.2}% ± {:.2} | {:.3} | {:.2e} | {} |\n",
            q.engine.name(),
            q.softness,
            q.steps_per_contact,
            q.precision.name(),
            100.0 * q.haff_error.mean,
            100.0 * q.haff_error.se,
            q.a2_error.mean,
            q.a2_error.se,
            100.0 * q.frequency_error.mean,
            100.0 * q.frequency_error.se,
            q.cpu_s_per_100cpp,
            q.particle_steps_per_cpu_s,
            if q.pareto { "★" } else { "" }
        ));
    }
    out.push_str(
        "\nDefault rule (`choose_default`, tolerance 2%): the cheapest point whose Haff-rate and \
         ν errors are within 2% at two standard errors, per engine:\n",
    );
    for &engine in &p.engines {
        match choose_default_for(&trade.points, engine, 0.02) {
            Some(c) => out.push_str(&format!(
                "- {}: ε = {}, S = {}, {} ({:.3} CPU s per 100 cpp).\n",
                engine.name(),
                c.softness,
                c.steps_per_contact,
                c.precision.name(),
                c.cpu_s_per_100cpp
            )),
            None => out.push_str(&format!(
                "- {}: no point is within 2% at two standard errors.\n",
                engine.name()
            )),
        }
    }
    out.push_str(
        "\nThe defaults actually chosen (ε = 0.01, S = 30) and why they differ from this rule: \
         BENCHMARKS.md, \"The trade: Pareto front\".\n",
    );
    out
}

/// The current UTC date and time, `YYYY-MM-DD HH:MM UTC`: the minutes of RFC 3339's
/// `YYYY-MM-DDTHH:MM:SSZ` ([`humantime`]).
pub fn utc_date() -> String {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    format!("{} {} UTC", &stamp[..10], &stamp[11..16])
}

/// Write `trade.csv`, `trade.md`, `pareto.svg` and `pareto.png` into `dir`.
pub fn write_all(trade: &Trade, dir: &Path, command: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let write = |name: &str, text: &str| -> Result<(), String> {
        let path = dir.join(name);
        std::fs::File::create(&path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .map_err(|e| format!("writing {}: {e}", path.display()))
    };
    write("trade.csv", &csv(trade))?;
    write("trade.md", &markdown(trade, command))?;
    plot(trade, &dir.join("pareto.svg"))?;
    plot(trade, &dir.join("pareto.png"))
}

/// Colours by S (one per listed S); markers by engine and precision (see [`draw`]).
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(60, 60, 60),
];

/// The Pareto plot: error (%) against cost (s per 100 cpp, log), error bars of one standard
/// error, the front joined by a line, edmd's cost as a vertical line (its error is 0).
pub fn plot(trade: &Trade, path: &Path) -> Result<(), String> {
    crate::plot::render(path, &TradeFigure(trade))
}

/// The Pareto plot of one trade, for the shared [`crate::plot::render`].
struct TradeFigure<'a>(&'a Trade);

impl crate::plot::Figure for TradeFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw(root, self.0)
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, trade: &Trade) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let costs = trade
        .points
        .iter()
        .map(|p| p.cpu_s_per_100cpp)
        .chain([trade.edmd_cpu_s_per_100cpp]);
    let (lo, hi) = costs.fold((f64::INFINITY, 0.0f64), |(l, h), c| (l.min(c), h.max(c)));
    let (lo, hi) = (lo / 1.5, hi * 1.5);
    // Headroom above the data for the legend in the upper right (edmd, the front, one line per
    // S and per engine and precision), so that it covers no point: each line takes about 3% of
    // the plot's height.
    let mut s_seen: Vec<u64> = Vec::new();
    let mut kinds: Vec<(EngineKind, Precision)> = Vec::new();
    for q in &trade.points {
        if !s_seen.contains(&q.steps_per_contact.to_bits()) {
            s_seen.push(q.steps_per_contact.to_bits());
        }
        if !kinds.contains(&(q.engine, q.precision)) {
            kinds.push((q.engine, q.precision));
        }
    }
    let legend_lines = (2 + s_seen.len() + kinds.len()) as f64;
    let ymax = trade
        .points
        .iter()
        .map(|p| 100.0 * (p.error() + p.error_se()))
        .fold(1.0f64, f64::max)
        * 1.1
        / (1.0 - 0.032 * legend_lines).max(0.4);
    let p = &trade.plan;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{} against edmd: error against cost (N = {}, φ = {}, e = {})",
                p.engines
                    .iter()
                    .map(|e| e.name())
                    .collect::<Vec<_>>()
                    .join(", "),
                p.system.n,
                p.system.phi,
                p.system.e
            ),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(72)
        .build_cartesian_2d(crate::plot::axes::log_axis(lo..hi), 0.0..ymax)
        .map_err(err)?;
    {
        use crate::plot::axes::{draw_mesh, AxisText, Scale};
        draw_mesh(
            &mut chart,
            (
                "cost: CPU seconds per 100 collisions per particle (log)",
                Scale::Log,
            ),
            (
                "error: max(|Haff rate|, |ν/√T|) against edmd (%)",
                Scale::Linear,
            ),
            AxisText {
                desc: 18,
                labels: 15,
            },
        )?;
    }
    // edmd: exact, at its cost.
    let gray = RGBColor(90, 90, 90);
    chart
        .draw_series(LineSeries::new(
            [
                (trade.edmd_cpu_s_per_100cpp, 0.0),
                (trade.edmd_cpu_s_per_100cpp, ymax),
            ],
            gray.stroke_width(2),
        ))
        .map_err(err)?
        .label(format!(
            "edmd (exact): {:.3} CPU s / 100 cpp",
            trade.edmd_cpu_s_per_100cpp
        ))
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], gray.stroke_width(2)));
    // The front.
    let mut front: Vec<(f64, f64)> = trade
        .points
        .iter()
        .filter(|q| q.pareto)
        .map(|q| (q.cpu_s_per_100cpp, 100.0 * q.error()))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart
        .draw_series(LineSeries::new(front, BLACK.stroke_width(1)))
        .map_err(err)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    // Colour by S, marker by engine and precision: dem-cpu f64 filled circle, f32 triangle;
    // dem-gpu f64 filled square, f32 cross.
    for (k, &s) in p.all_steps_per_contact().iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        for &engine in &p.engines {
            for &prec in &p.precisions {
                let pts: Vec<&TradePoint> = trade
                    .points
                    .iter()
                    .filter(|q| {
                        q.engine == engine && q.steps_per_contact == s && q.precision == prec
                    })
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                for q in &pts {
                    let (x, y, se) = (q.cpu_s_per_100cpp, 100.0 * q.error(), 100.0 * q.error_se());
                    chart
                        .draw_series(LineSeries::new(
                            [(x, (y - se).max(0.0)), (x, y + se)],
                            color.mix(0.5).stroke_width(1),
                        ))
                        .map_err(err)?;
                    chart
                        .draw_series([Text::new(
                            format!("ε={}", q.softness),
                            (x * 1.04, y),
                            (FAMILY, 12).into_font().color(&color),
                        )])
                        .map_err(err)?;
                }
                let xy: Vec<(f64, f64)> = pts
                    .iter()
                    .map(|q| (q.cpu_s_per_100cpp, 100.0 * q.error()))
                    .collect();
                match (engine, prec) {
                    (EngineKind::DemGpu, Precision::F64) => {
                        chart
                            .draw_series(xy.iter().map(|&c| {
                                EmptyElement::at(c)
                                    + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                            }))
                            .map_err(err)?;
                    }
                    (EngineKind::DemGpu, Precision::F32) => {
                        chart
                            .draw_series(
                                xy.iter().map(|&c| Cross::new(c, 5, color.stroke_width(2))),
                            )
                            .map_err(err)?;
                    }
                    (_, Precision::F64) => {
                        chart
                            .draw_series(xy.iter().map(|&c| Circle::new(c, 5, color.filled())))
                            .map_err(err)?;
                    }
                    (_, Precision::F32) => {
                        chart
                            .draw_series(
                                xy.iter()
                                    .map(|&c| TriangleMarker::new(c, 6, color.stroke_width(2))),
                            )
                            .map_err(err)?;
                    }
                }
            }
        }
    }
    // The legend: one line per S (its colour) and one per engine and precision drawn (its
    // marker, in grey), not one per combination, so that it stays short.
    for (k, &s) in p.all_steps_per_contact().iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        if !trade.points.iter().any(|q| q.steps_per_contact == s) {
            continue;
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("S = {s}"))
            .legend(move |(x, y)| {
                Rectangle::new([(x + 3, y - 4), (x + 17, y + 4)], color.filled())
            });
    }
    let grey = RGBColor(80, 80, 80);
    for &engine in &p.engines {
        for &prec in &p.precisions {
            if !trade
                .points
                .iter()
                .any(|q| q.engine == engine && q.precision == prec)
            {
                continue;
            }
            let label = format!("{} {}", engine.name(), prec.name());
            let series = chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(err)?
                .label(label);
            match (engine, prec) {
                (EngineKind::DemGpu, Precision::F64) => series.legend(move |(x, y)| {
                    Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], grey.filled())
                }),
                (EngineKind::DemGpu, Precision::F32) => {
                    series.legend(move |(x, y)| Cross::new((x + 10, y), 5, grey.stroke_width(2)))
                }
                (_, Precision::F64) => {
                    series.legend(move |(x, y)| Circle::new((x + 10, y), 5, grey.filled()))
                }
                (_, Precision::F32) => series.legend(move |(x, y)| {
                    TriangleMarker::new((x + 10, y), 6, grey.stroke_width(2))
                }),
            };
        }
    }
    crate::plot::font::draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14, 0.85)?;
    Ok(())
}
