//! The speed–accuracy trade of the soft-sphere engines (issue 8 item 2): for each softness ε,
//! steps per contact S and precision, the error against edmd (same e, φ, N) in the Haff rate per
//! cpp, a2 and the reduced collision frequency ν/√T, and the cost in wall seconds per 100 cpp;
//! the Pareto front of error against cost, drawn as SVG and PNG; the default (ε, S) chosen from it.
//!
//! Method. edmd runs `edmd_seeds` seeds, dem-cpu `seeds` seeds (the first ones of edmd's, so each
//! dem replica starts from the same melted state as an edmd one), all with the run protocol
//! (melt, rescaling to T0, samples every cpp, no spectra) over `cpp` collisions per particle.
//! Per run: the Haff rate −d ln T/d cpp (least squares over the whole run), the mean a2 from
//! `a2_from` cpp on (a2 relaxes within a few cpp), ν/√T = Σ Δcpp / Σ Δt·√T̄. The errors are
//! dem/edmd − 1 of the seed means (a2: the difference), with one standard error from the scatter
//! of the seeds of both engines added in quadrature. The error a point is ranked by is the larger
//! of the Haff-rate and frequency errors in absolute value. The cost is CPU seconds (all threads
//! of the process, [`super::process_cpu_s`]) per 100 cpp on `threads` threads: on the shared
//! machine the wall time of a run included up to 3× of other processes' time, CPU time does not.
//! dem's includes its edmd melt (10 cpp of edmd, under 1% of a dem run); edmd's is scaled by
//! cpp/(cpp + melt) to remove its melt. Points with S/ε above `max_steps_per_cpp` are skipped.

use std::io::Write;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::System;
use crate::dem::cpu::DemCpu;
use crate::dem::real::Real;
use crate::plot_font::FAMILY;
use crate::protocol::dem::{melted_state, run_dem, CpuEngine, DemPrecision, DemSettings};
use crate::protocol::{log_temperature_slope, mean_a2, run_edmd, Row, RunRecord, Scene};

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
    pub precisions: Vec<DemPrecision>,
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
    /// Softness ε.
    pub softness: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// Precision.
    pub precision: DemPrecision,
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

fn dem_run<R: Real + 'static>(
    scene: &Scene,
    settings: &DemSettings,
    pool: &rayon::ThreadPool,
) -> Result<RunRecord, String> {
    let (state, melt) = melted_state(scene, scene.seed, None).map_err(|e| e.to_string())?;
    let config = settings.config(scene.e);
    let engine = DemCpu::<R>::new(&state, &config).map_err(|e| e.to_string())?;
    let mut engine = CpuEngine(engine);
    pool.install(|| {
        run_dem(scene, &mut engine, &mut [Vec::new()], &[melt], &mut |_| {})
            .map(|mut v| v.swap_remove(0).0)
            .map_err(|e| e.to_string())
    })
}

/// Measure the trade; `progress` gets one line per finished point.
pub fn measure(plan: &TradePlan, mut progress: impl FnMut(&str)) -> Result<Trade, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.threads)
        .build()
        .map_err(|e| e.to_string())?;
    let mut edmd_runs = Vec::new();
    let mut edmd_cpu_s = 0.0;
    for seed in 1..=plan.edmd_seeds.max(plan.seeds) {
        let s = scene(plan, seed)?;
        let cpu0 = super::process_cpu_s();
        let (rec, _) = run_edmd(&s, None, &mut [], &mut |_| {}).map_err(|e| e.to_string())?;
        edmd_cpu_s += super::cpu_since(cpu0) * s.cpp / (s.cpp + s.melt_cpp);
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
    for &precision in &plan.precisions {
        for &s in &plan.steps_per_contact {
            for &eps in &plan.softness {
                if s / eps > plan.max_steps_per_cpp {
                    progress(&format!(
                        "eps {eps} S {s} {}: skipped, S/eps = {:.0} steps per cpp is above --max-steps-per-cpp",
                        precision.name(),
                        s / eps
                    ));
                    continue;
                }
                let settings = DemSettings {
                    softness: eps,
                    steps_per_contact: s,
                    precision,
                    max_neighbours: None,
                };
                let mut runs = Vec::new();
                let cpu0 = super::process_cpu_s();
                for seed in 1..=plan.seeds {
                    let sc = scene(plan, seed)?;
                    let rec = match precision {
                        DemPrecision::F32 => dem_run::<f32>(&sc, &settings, &pool),
                        DemPrecision::F64 => dem_run::<f64>(&sc, &settings, &pool),
                    }
                    .map_err(|e| format!("eps {eps}, S {s}, {}: {e}", precision.name()))?;
                    runs.push(rec);
                }
                let dem = observe(&runs, plan.cpp);
                let engine_s = super::cpu_since(cpu0);
                let cpp: f64 = runs.iter().map(|r| r.cpp_reached).sum();
                let steps: u64 = runs.iter().map(|r| r.events).sum();
                let p = TradePoint {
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
                    "eps {eps} S {s} {}: haff {:+.2}% ± {:.2}, a2 {:+.4} ± {:.4}, nu {:+.2}% ± {:.2}, {:.2} s/100cpp",
                    precision.name(),
                    100.0 * p.haff_error.mean,
                    100.0 * p.haff_error.se,
                    p.a2_error.mean,
                    p.a2_error.se,
                    100.0 * p.frequency_error.mean,
                    100.0 * p.frequency_error.se,
                    p.cpu_s_per_100cpp
                ));
                points.push(p);
            }
        }
    }
    mark_pareto(&mut points);
    Ok(Trade {
        plan: plan.clone(),
        edmd,
        edmd_cpu_s_per_100cpp: 100.0 * edmd_engine_s / edmd_cpp,
        points,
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
            "dem-cpu,{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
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

/// `trade.md`: the same numbers as a Markdown table, in percent.
pub fn markdown(trade: &Trade, chosen: Option<&TradePoint>, command: &str) -> String {
    let p = &trade.plan;
    let mut out = format!(
        "# The trade: dem-cpu against edmd (N = {}, φ = {}, e = {})\n\n\
         Generated by `{command}` ({} cpp per run, dem {} seeds, edmd {} seeds, dem-cpu on {} \
         thread(s); date {}, load average {}). Errors are dem/edmd − 1 (a2: dem − edmd) ± one \
         standard error of the seed means; cost is CPU seconds (the dem-cpu threads) per 100 cpp. ★ marks \
         the Pareto front of max(|Haff|, |ν|) against cost.\n\n\
         edmd: Haff rate {:.5} ± {:.5} per cpp, a2 {:.4} ± {:.4}, ν/√T {:.4} ± {:.4}, \
         {:.3} CPU s per 100 cpp.\n\n\
         | ε | S | precision | Haff rate | a2 | ν/√T | CPU s / 100 cpp | particle-steps per CPU s | front |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        p.system.n,
        p.system.phi,
        p.system.e,
        p.cpp,
        p.seeds,
        p.edmd_seeds.max(p.seeds),
        p.threads,
        utc_date(),
        super::load_average().map_or("?".into(), |l| format!("{l:.2}")),
        trade.edmd.haff_rate.mean,
        trade.edmd.haff_rate.se,
        trade.edmd.a2.mean,
        trade.edmd.a2.se,
        trade.edmd.frequency.mean,
        trade.edmd.frequency.se,
        trade.edmd_cpu_s_per_100cpp,
    );
    for q in &trade.points {
        out.push_str(&format!(
            "| {} | {} | {} | {:+.2}% ± {:.2} | {:+.4} ± {:.4} | {:+.2}% ± {:.2} | {:.3} | {:.2e} | {} |\n",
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
    match chosen {
        Some(c) => out.push_str(&format!(
            "\nDefault rule (`choose_default`, tolerance 2%): the cheapest point whose Haff-rate \
             and ν errors are within 2% at two standard errors: ε = {}, S = {}, {} \
             ({:.3} CPU s per 100 cpp).\n",
            c.softness,
            c.steps_per_contact,
            c.precision.name(),
            c.cpu_s_per_100cpp
        )),
        None => out.push_str("\nNo point is within 2% at two standard errors.\n"),
    }
    out
}

/// The current UTC date and time, `YYYY-MM-DD HH:MM UTC` (no date crate: civil from days).
pub fn utc_date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// Write `trade.csv`, `trade.md`, `pareto.svg` and `pareto.png` into `dir`.
pub fn write_all(trade: &Trade, dir: &Path, command: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let chosen = choose_default(&trade.points, 0.02);
    let write = |name: &str, text: &str| -> Result<(), String> {
        let path = dir.join(name);
        std::fs::File::create(&path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .map_err(|e| format!("writing {}: {e}", path.display()))
    };
    write("trade.csv", &csv(trade))?;
    write("trade.md", &markdown(trade, chosen, command))?;
    plot(trade, &dir.join("pareto.svg"))?;
    plot(trade, &dir.join("pareto.png"))
}

/// Colours by S (one per listed S), markers by precision (circle f64, triangle f32).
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
    if !crate::plot_font::ensure_registered() {
        return Err("the bundled font could not be registered".into());
    }
    let size = (1000, 700);
    let is_svg = path.extension().is_some_and(|e| e == "svg");
    let err = |e: String| format!("drawing {}: {e}", path.display());
    if is_svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(&root, trade).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw(&root, trade).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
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
    let ymax = trade
        .points
        .iter()
        .map(|p| 100.0 * (p.error() + p.error_se()))
        .fold(1.0f64, f64::max)
        * 1.1;
    let p = &trade.plan;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "dem-cpu against edmd: error against cost (N = {}, φ = {}, e = {})",
                p.system.n, p.system.phi, p.system.e
            ),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(72)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("cost: CPU seconds per 100 collisions per particle (log)")
        .y_desc("error: max(|Haff rate|, |ν/√T|) against edmd (%)")
        .light_line_style(RGBColor(238, 238, 238))
        .axis_desc_style((FAMILY, 18))
        .label_style((FAMILY, 15))
        .draw()
        .map_err(err)?;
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
    for (k, &s) in p.steps_per_contact.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        for &prec in &p.precisions {
            let pts: Vec<&TradePoint> = trade
                .points
                .iter()
                .filter(|q| q.steps_per_contact == s && q.precision == prec)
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
            let label = format!("S = {s}, {}", prec.name());
            match prec {
                DemPrecision::F64 => {
                    chart
                        .draw_series(xy.iter().map(|&c| Circle::new(c, 5, color.filled())))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
                }
                DemPrecision::F32 => {
                    chart
                        .draw_series(
                            xy.iter()
                                .map(|&c| TriangleMarker::new(c, 6, color.stroke_width(2))),
                        )
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            TriangleMarker::new((x + 10, y), 6, color.stroke_width(2))
                        });
                }
            }
        }
    }
    crate::plot_font::draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14, 0.85)?;
    Ok(())
}
