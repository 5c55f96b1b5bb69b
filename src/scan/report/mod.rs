//! A scan's report, rebuilt from replicas.jsonl alone (so `merge` gives the same report as an
//! unsharded scan): the points and their brackets, the typed `report.json`
//! (docs/output-contract.md: [`Report`]), and [`write_all`], which writes it with `report.md`
//! ([`markdown`]) and the figures ([`figures`]); the bisection summary is [`bisection`]'s.
//!
//! Per (e, φ, mode): the bracket of [`super::brackets`], both Sonine variants' critical length,
//! and `agrees` per variant: the theory value lies inside [lower, upper] widened by one grid step
//! on each side (the step is the smallest spacing of that point's sizes; `null` unless bracketed).

pub mod bisection;
pub mod figures;
pub mod markdown;
pub mod regression;

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::brackets::{bracket, Bounds, Bracket, Fraction, Mode, Replica, Status};
use super::cooling::{self, SizeRate};
use super::fit::{self, Fit, PAPER_REPLICAS};
use super::growth::{self, GrowthPoint, ZeroCrossing};
use super::growth_pooled::{AlignedGrowth, PooledGrowth};
use super::growth_regression::RegressionGrowth;
use super::line::StoredLine;
use super::plan::PlanPoint;
use super::regression_sizes::{self, RegressionPoint};
use crate::engine::transport_inputs::PointBoxes;
use crate::theory::{evaluate, Sonine};

/// One row of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The bracket.
    pub bracket: Bracket,
    /// Standard-Sonine critical length (None: stable at every L).
    pub standard: Option<f64>,
    /// Modified-Sonine critical length.
    pub modified: Option<f64>,
    /// Smallest spacing of the sizes (the widening of `agrees`).
    pub step: Option<f64>,
    /// The R-independent threshold: the logistic fit of the unstable fraction ([`fit`]).
    pub fit: Option<Fit>,
    /// The stable replicas' cooling rate per size ([`cooling`]; filled by [`add_measured`]).
    pub cooling: Vec<SizeRate>,
    /// The measured-ζ theory's self-consistent critical length (standard, modified).
    pub measured_zeta: (Option<f64>, Option<f64>),
    /// The zero crossing of the fitted growth rates in L ([`growth::zero_crossing`]).
    pub zero_crossing: Option<ZeroCrossing>,
}

impl Point {
    /// Whether `theory` lies in the bracket widened by one grid step (None unless bracketed).
    pub fn agrees(&self, theory: Option<f64>) -> Option<bool> {
        let b = &self.bracket;
        if b.status != Status::Bracketed {
            return None;
        }
        let (lo, up, t) = (b.bounds.lower?, b.bounds.upper?, theory?);
        let w = self.step.unwrap_or(0.0);
        Some(t >= lo - w && t <= up + w)
    }
}

/// The theory's critical length of `mode` at (e, φ) in variant `sonine`.
pub fn theory_length(e: f64, phi: f64, mode: Mode, sonine: Sonine) -> Option<f64> {
    let c = evaluate(e, phi, sonine);
    match mode {
        Mode::Vortex => c.l_vortex,
        Mode::Cluster => c.l_cluster,
    }
}

/// The points of a set of replicas: every (e, φ) in ascending order, vortex then cluster.
pub fn points(records: &[Replica]) -> Vec<Point> {
    let mut eps: Vec<(f64, f64)> = records.iter().map(|r| (r.e, r.phi)).collect();
    eps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    eps.dedup();
    let mut out = Vec::new();
    for (e, phi) in eps {
        let here: Vec<&Replica> = records
            .iter()
            .filter(|r| r.e == e && r.phi == phi)
            .collect();
        let sizes = crate::stats::distinct(here.iter().map(|r| r.l_over_d).collect());
        let step = crate::stats::smallest_step(&sizes);
        for mode in Mode::BOTH {
            let bracket = bracket(e, phi, mode, &here);
            out.push(Point {
                fit: fit_of(&bracket),
                bracket,
                standard: theory_length(e, phi, mode, Sonine::Standard),
                modified: theory_length(e, phi, mode, Sonine::Modified),
                step,
                cooling: Vec::new(),
                measured_zeta: (None, None),
                zero_crossing: None,
            });
        }
    }
    out
}

/// The logistic fit of a bracket's counted sizes (those that pass the 85% rule).
fn fit_of(b: &Bracket) -> Option<Fit> {
    let counts: Vec<fit::Count> = b
        .fractions
        .iter()
        .filter(|f| !f.excluded)
        .map(|f| fit::Count {
            l: f.l_over_d,
            unstable: f.unstable,
            of: f.of,
        })
        .collect();
    fit::fit(&counts)
}

/// Fill each point's measured cooling rates, measured-ζ theory and growth-rate zero crossing
/// from the scan's lines.
pub fn add_measured(points: &mut [Point], lines: &[StoredLine]) {
    let crossings = growth::zero_crossings(lines);
    for p in points.iter_mut() {
        p.zero_crossing = crossings
            .iter()
            .find(|c| {
                (c.0, c.1, c.2)
                    == (
                        p.bracket.bounds.e,
                        p.bracket.bounds.phi,
                        p.bracket.bounds.mode,
                    )
            })
            .map(|c| c.3);
        let Bounds { e, phi, mode, .. } = p.bracket.bounds;
        p.cooling = cooling::size_rates(lines, e, phi);
        let scope = crate::theory::measured::ZetaScope::default();
        let sc = |s| cooling::self_consistent(e, phi, mode, s, &p.cooling, scope);
        p.measured_zeta = (sc(Sonine::Standard), sc(Sonine::Modified));
    }
}

/// The grid a paper-protocol scan of this point would run: from its smallest to its largest
/// size in steps of its smallest spacing.
pub fn paper_grid(p: &Point) -> Vec<f64> {
    let sizes: Vec<f64> = p.bracket.fractions.iter().map(|f| f.l_over_d).collect();
    let (Some(&lo), Some(&hi), Some(step)) = (sizes.first(), sizes.last(), p.step) else {
        return sizes;
    };
    let k = ((hi - lo) / step).round() as usize;
    (0..=k).map(|i| lo + step * i as f64).collect()
}

/// `report.json`, key for key (docs/output-contract.md).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The engine of the first line (`"edmd"` when there is none).
    pub engine: String,
    /// The run length of the first line.
    pub cpp: Option<f64>,
    /// The crate version.
    pub version: &'static str,
    /// The git revision of the build.
    pub git_rev: &'static str,
    /// One per (e, φ, mode).
    pub points: Vec<ReportPoint>,
    /// One per (e, φ, L/d, mode) with unstable replicas.
    pub growth: Vec<ReportGrowth>,
    /// One per (e, φ, mode) with amplitudes: the regression rate at every size and its zero
    /// crossing ([`regression`]); no key where there is none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub regression_rates: Vec<regression::ReportRegressionPoint>,
    /// `None` (`null`) for a grid.
    pub bisection: Option<bisection::Summary>,
}

/// A value per Sonine variant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variants<T> {
    /// Standard Sonine.
    pub standard: T,
    /// Modified Sonine.
    pub modified: T,
}

/// The (standard, modified) pairs of [`GrowthPoint`] and [`crate::scan::regression_sizes`].
impl<T> From<(T, T)> for Variants<T> {
    fn from((standard, modified): (T, T)) -> Self {
        Variants { standard, modified }
    }
}

/// A point of `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ReportPoint {
    /// e, φ, the mode's name, the largest size with no unstable replica, the smallest with one,
    /// and (lower + upper)/2: the bracket's own keys.
    #[serde(flatten)]
    pub bounds: Bounds,
    /// The bracket's [`Status::name`].
    pub status: &'static str,
    /// Per size.
    pub fractions: Vec<Fraction>,
    /// Both variants' critical length, plain and with the measured cooling rate.
    pub theory: ReportTheory,
    /// Theory inside the widened bracket, per variant.
    pub agrees: Variants<Option<bool>>,
    /// The logistic fit.
    pub fit: Option<ReportFit>,
    /// The bracket R = 50 would most likely have drawn.
    pub paper_bracket_r50: Option<LikelyBracket>,
    /// The stable replicas' cooling rate per size.
    pub cooling: Vec<SizeRate>,
    /// The growth rates' zero crossing.
    pub zero_crossing: Option<ZeroCrossing>,
    /// The widening of `agrees`.
    pub grid_step: Option<f64>,
    /// R.
    pub replicas: usize,
    /// Replicas run at this point.
    pub runs: usize,
    /// Sizes excluded by the 85% rule.
    pub excluded: Vec<f64>,
    /// The replicas per size the point's lines plan (`plan.replicas`; after `--extend`, the
    /// extended count; 0 for lines without a plan). Issue 24 item 9.
    pub planned_replicas: usize,
    /// Every size holds its planned replicas (`fractions[].complete` all true) and every size
    /// the folder's plan names has run.
    pub complete: bool,
}

/// A point's `theory`.
#[derive(Debug, Clone, Serialize)]
pub struct ReportTheory {
    /// Standard Sonine's critical length.
    pub standard: Option<f64>,
    /// Modified Sonine's.
    pub modified: Option<f64>,
    /// Both with the measured cooling rate.
    pub measured_zeta: Variants<Option<f64>>,
}

/// A point's `fit` (d).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReportFit {
    /// L½.
    pub l_half: f64,
    /// Its 95% interval's lower end.
    pub l_half_lower95: Option<f64>,
    /// Its upper end.
    pub l_half_upper95: Option<f64>,
    /// The 10–90% width.
    pub width: f64,
}

/// A point's `paper_bracket_r50`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LikelyBracket {
    /// R.
    pub replicas: usize,
    /// Lower bound (`None`: the grid's first size is the upper one).
    pub lower: Option<f64>,
    /// Upper bound.
    pub upper: f64,
    /// Its probability.
    pub probability: f64,
}

/// One (e, φ, L/d, mode) of `growth`.
#[derive(Debug, Clone, Serialize)]
pub struct ReportGrowth {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Grid size.
    pub l_over_d: f64,
    /// Mean actual box side.
    pub l_over_d_actual: f64,
    /// The mode.
    pub mode: Mode,
    /// Unstable replicas.
    pub unstable: usize,
    /// Fitted ones.
    pub fitted: usize,
    /// Mean rate (1/cpp).
    pub mean: Option<f64>,
    /// Its standard deviation.
    pub std: Option<f64>,
    /// Its standard error.
    pub sem: Option<f64>,
    /// s(2π/L) per cpp.
    pub theory: Variants<f64>,
    /// The pooled rate with its CI (issue 26 item 3; `null` without dense series or a window):
    /// the replicas' mean curve of ln X(1) fitted over the window rule's window on it, the CI
    /// the jackknife's over replicas ([`crate::scan::growth_pooled`]).
    pub pooled: Option<PooledGrowth>,
    /// The pooled rate of the replicas aligned at their half-rise crossings with its CI (issue
    /// 26 item 3; `null` without dense series or a window): each replica shifted to cross its
    /// own floor + ½ rise at τ = 0, the mean curve fitted over the window rule's window on it,
    /// the CI the jackknife's over replicas ([`crate::scan::growth_pooled::aligned`]).
    pub pooled_aligned: Option<AlignedGrowth>,
    /// The regression rate of every replica of the size with its CI (issue 26 item 3; `null`
    /// without amplitudes): the largest real eigenvalue λ of the propagator G(τ) of shell 1's
    /// (ρ, ε, i j∥) amplitudes (clusters) or the regression of j⊥ (vortices), pooled over every
    /// replica of the size, wave vectors and origins ([`crate::scan::growth_regression`]).
    pub regression: Option<RegressionGrowth>,
    /// s(2π/L) per cpp with the stable replicas' measured cooling rate (`null` without one).
    pub theory_measured_zeta: Option<Variants<f64>>,
}

impl ReportGrowth {
    /// The report's object of a growth point.
    pub fn of(g: &GrowthPoint) -> Self {
        let n = g.rates.len();
        ReportGrowth {
            e: g.e,
            phi: g.phi,
            l_over_d: g.l_over_d,
            l_over_d_actual: g.l_actual,
            mode: g.mode,
            unstable: g.unstable,
            fitted: n,
            mean: g.mean(),
            std: g.std(),
            sem: g.std().map(|s| s / (n as f64).sqrt()),
            theory: g.theory.into(),
            pooled: g.pooled,
            pooled_aligned: g.pooled_aligned,
            regression: g.regression.clone(),
            theory_measured_zeta: g.theory_measured_zeta.map(Into::into),
        }
    }
}

/// The `fit` of a point (`None` without a fit) and the bracket R = 50 would most likely have
/// drawn on [`paper_grid`].
pub fn fit_summary(p: &Point) -> (Option<ReportFit>, Option<LikelyBracket>) {
    let Some(f) = p.fit else {
        return (None, None);
    };
    let fit = ReportFit {
        l_half: f.l_half,
        l_half_lower95: f.lower95,
        l_half_upper95: f.upper95,
        width: f.width(),
    };
    let likely = fit::likely_bracket(&f, &paper_grid(p), PAPER_REPLICAS).map(
        |(lower, upper, probability)| LikelyBracket {
            replicas: PAPER_REPLICAS,
            lower,
            upper,
            probability,
        },
    );
    (Some(fit), likely)
}

impl ReportPoint {
    /// The report's object of a point; `excluded` lists the sizes that fail the 85% rule.
    pub fn of(p: &Point) -> Self {
        let b = &p.bracket;
        let (fit, likely) = fit_summary(p);
        ReportPoint {
            bounds: b.bounds,
            status: b.status.name(),
            fractions: b.fractions.clone(),
            theory: ReportTheory {
                standard: p.standard,
                modified: p.modified,
                measured_zeta: Variants {
                    standard: p.measured_zeta.0,
                    modified: p.measured_zeta.1,
                },
            },
            agrees: Variants {
                standard: p.agrees(p.standard),
                modified: p.agrees(p.modified),
            },
            fit,
            paper_bracket_r50: likely,
            cooling: p.cooling.clone(),
            zero_crossing: p.zero_crossing,
            grid_step: p.step,
            replicas: b.replicas,
            runs: b.runs,
            excluded: b
                .fractions
                .iter()
                .filter(|f| f.excluded)
                .map(|f| f.l_over_d)
                .collect(),
            planned_replicas: b.planned,
            complete: b.fractions.iter().all(|f| f.complete),
        }
    }
}

/// Everything a report is made of, computed once from the lines.
#[derive(Debug, Clone)]
pub struct Built {
    /// The points.
    pub points: Vec<Point>,
    /// The growth points.
    pub growth: Vec<GrowthPoint>,
    /// The growth rates' zero crossings.
    pub crossings: Vec<growth::PointCrossing>,
    /// The regression rates at every size and their zero crossings.
    pub regression: Vec<RegressionPoint>,
    /// `report.json`.
    pub report: Report,
    /// The engine as the captions name it (with the dem setting).
    pub engine_words: String,
    /// The lines it was built from, in [`canonical`] order (what the figures read).
    pub lines: Vec<StoredLine>,
}

/// `lines` in the one order every reduction of a report reads them in: by (e, φ, L/d,
/// replica), then by the line's text (so that two lines of one key, which a merge of diverging
/// shards can hold, have one order too). Lines arrive in the order replicas finished (`--jobs`),
/// a resume appended them or shards were merged, and a floating-point sum depends on its order:
/// without this, two identical scans gave growth means 1 ulp apart (issue 24 item 11). The
/// report is a function of the set of lines, byte for byte.
pub fn canonical(lines: &[StoredLine]) -> Vec<StoredLine> {
    let mut out = lines.to_vec();
    out.sort_by(|a, b| {
        a.e.total_cmp(&b.e)
            .then(a.phi.total_cmp(&b.phi))
            .then(a.l_over_d.total_cmp(&b.l_over_d))
            .then(a.replica.cmp(&b.replica))
            .then_with(|| a.text.cmp(&b.text))
    });
    out
}

/// The records of `lines`, each planned for at least the replicas its point has in `layout`
/// (the folder's scan.json; empty: the lines alone): after `--extend` a point whose lines all
/// predate it still lacks replicas (issue 24 item 9).
fn planned_records(lines: &[StoredLine], layout: &[PlanPoint]) -> Vec<Replica> {
    lines
        .iter()
        .map(|v| {
            let mut r = Replica::of(v);
            if let Some(p) = layout.iter().find(|p| v.at(p.e, p.phi)) {
                r.planned = Some(r.planned.unwrap_or(0).max(p.plan.replicas()));
            }
            r
        })
        .collect()
}

/// Build the report of `lines` (in any order: they are read in [`canonical`] order); `layout`
/// (the folder's plan, or empty) says what each point was planned to hold.
pub fn build(lines: &[StoredLine], layout: &[PlanPoint]) -> Built {
    build_with(lines, layout, &[])
}

/// [`build`] with kept transport boxes as the theory's measured inputs beside the regression
/// rates (`merge --transport`; empty: none).
pub fn build_with(lines: &[StoredLine], layout: &[PlanPoint], transport: &[PointBoxes]) -> Built {
    let lines = &canonical(lines)[..];
    let records = planned_records(lines, layout);
    let first = lines.first();
    let engine = first
        .and_then(|v| v.engine.clone())
        .unwrap_or_else(|| "edmd".to_string());
    let engine_words = match first.and_then(|v| v.softness.flatten()) {
        Some(eps) if engine != "edmd" => format!(
            "{engine}, ε = {eps}, S = {}, {}",
            // As JSON writes it (`30.0`), `null` when the line has none.
            first.map_or("null".to_string(), |v| {
                serde_json::to_string(&v.steps_per_contact.flatten()).unwrap_or_default()
            }),
            first
                .and_then(|v| v.precision.clone().flatten())
                .unwrap_or_else(|| "?".to_string())
        ),
        _ => engine.clone(),
    };
    let cpp = records.first().map(|r| r.cpp_target);
    let mut pts = points(&records);
    add_measured(&mut pts, lines);
    let growth = growth::points(lines);
    let crossings = growth::zero_crossings(lines);
    let regression = regression_sizes::points(lines, &growth, transport);
    let report = Report {
        engine,
        cpp,
        version: crate::protocol::output::VERSION,
        git_rev: crate::protocol::output::git_rev(),
        points: pts
            .iter()
            .map(|p| {
                let mut point = ReportPoint::of(p);
                // A planned size with no line yet leaves the point incomplete too.
                let planned_sizes = layout
                    .iter()
                    .find(|l| l.e == point.bounds.e && l.phi == point.bounds.phi)
                    .and_then(|l| l.sizes.as_deref())
                    .unwrap_or_default();
                point.complete &= planned_sizes
                    .iter()
                    .all(|l| point.fractions.iter().any(|f| f.l_over_d == *l));
                point
            })
            .collect(),
        growth: growth.iter().map(ReportGrowth::of).collect(),
        regression_rates: regression.iter().map(Into::into).collect(),
        bisection: bisection::summary(lines),
    };
    Built {
        points: pts,
        growth,
        crossings,
        regression,
        report,
        engine_words,
        lines: lines.to_vec(),
    }
}

/// The files [`write_all`] writes into `dir`, in the order the `wrote:` line names them:
/// report.json, report.md, critical.svg and per mode critical-MODE and growth-MODE as SVG and PNG.
pub fn files(dir: &Path) -> Vec<PathBuf> {
    let mut files = vec![
        dir.join("report.json"),
        dir.join("report.md"),
        dir.join("critical.svg"),
    ];
    for kind in ["critical", "growth"] {
        for mode in Mode::BOTH {
            for ext in ["svg", "png"] {
                files.push(dir.join(format!("{kind}-{}.{ext}", mode.name())));
            }
        }
    }
    files
}

/// What [`write_all`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// report.json.
    pub report: Report,
    /// report.md.
    pub markdown: String,
    /// The files ([`files`]).
    pub files: Vec<PathBuf>,
}

/// Rebuild `report.json`, `report.md` and the figures ([`files`]) in `dir` from `lines` and
/// the folder's `layout` ([`build`]).
pub fn write_all(
    dir: &Path,
    lines: &[StoredLine],
    layout: &[PlanPoint],
) -> Result<Written, super::ScanError> {
    write_all_with(dir, lines, layout, &[])
}

/// [`write_all`] with kept transport boxes ([`build_with`]).
pub fn write_all_with(
    dir: &Path,
    lines: &[StoredLine],
    layout: &[PlanPoint],
    transport: &[PointBoxes],
) -> Result<Written, super::ScanError> {
    let built = build_with(lines, layout, transport);
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |source| super::ScanError::Io { path: p, source }
    };
    let path = dir.join("report.json");
    let text = serde_json::to_string_pretty(&built.report).unwrap_or_default() + "\n";
    crate::atomic::write(&path, text.as_bytes()).map_err(io(&path))?;
    let t = markdown::report_md(&built);
    let path = dir.join("report.md");
    crate::atomic::write(&path, t.as_bytes()).map_err(io(&path))?;
    figures::write_figures(dir, &built, &built.lines)?;
    Ok(Written {
        report: built.report,
        markdown: t,
        files: files(dir),
    })
}
