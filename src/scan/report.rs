//! `report.json` (DESIGN §6), the Markdown table and the critical-size figure of a scan, all
//! rebuilt from replicas.jsonl alone (so `merge` gives the same report as an unsharded scan).
//!
//! Per (e, φ, mode): the bracket of [`super::brackets`], both Sonine variants' critical length,
//! and `agrees` per variant: the theory value lies inside [lower, upper] widened by one grid step
//! on each side (the step is the smallest spacing of that point's sizes; `null` unless bracketed).

use std::path::Path;

use plotters::prelude::*;
use serde_json::{json, Value};

use super::brackets::{bracket, Bracket, Mode, Replica, Status};
use crate::plot_font::{ensure_registered, FAMILY};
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
}

impl Point {
    /// Whether `theory` lies in the bracket widened by one grid step (None unless bracketed).
    pub fn agrees(&self, theory: Option<f64>) -> Option<bool> {
        let b = &self.bracket;
        if b.status != Status::Bracketed {
            return None;
        }
        let (lo, up, t) = (b.lower?, b.upper?, theory?);
        let w = self.step.unwrap_or(0.0);
        Some(t >= lo - w && t <= up + w)
    }
}

fn theory_length(e: f64, phi: f64, mode: Mode, sonine: Sonine) -> Option<f64> {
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
        let mut sizes: Vec<f64> = here.iter().map(|r| r.l_over_d).collect();
        sizes.sort_by(f64::total_cmp);
        sizes.dedup();
        let step = sizes
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))));
        for mode in Mode::BOTH {
            out.push(Point {
                bracket: bracket(e, phi, mode, &here),
                standard: theory_length(e, phi, mode, Sonine::Standard),
                modified: theory_length(e, phi, mode, Sonine::Modified),
                step,
            });
        }
    }
    out
}

/// `report.json`: `{"engine", "cpp", "points": [...]}` with the keys of DESIGN §6 per point;
/// `excluded` lists the sizes that fail the 85% rule.
pub fn report_json(points: &[Point], engine: &str, cpp: Option<f64>) -> Value {
    let pts: Vec<Value> = points
        .iter()
        .map(|p| {
            let b = &p.bracket;
            json!({
                "e": b.e,
                "phi": b.phi,
                "mode": b.mode.name(),
                "lower": b.lower,
                "upper": b.upper,
                "critical": b.critical,
                "status": b.status.name(),
                "fractions": b.fractions.iter().map(|f| json!({
                    "l_over_d": f.l_over_d,
                    "unstable": f.unstable,
                    "of": f.of,
                    "ci95": [f.ci95.0, f.ci95.1],
                    "runs": f.runs,
                    "excluded": f.excluded,
                    "complete": f.complete,
                })).collect::<Vec<_>>(),
                "theory": {"standard": p.standard, "modified": p.modified},
                "agrees": {"standard": p.agrees(p.standard), "modified": p.agrees(p.modified)},
                "grid_step": p.step,
                "replicas": b.replicas,
                "runs": b.runs,
                "excluded": b.fractions.iter().filter(|f| f.excluded).map(|f| f.l_over_d).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({
        "engine": engine,
        "cpp": cpp,
        "version": crate::protocol::output::VERSION,
        "git_rev": crate::protocol::output::git_rev(),
        "points": pts,
    })
}

fn opt(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.2}"))
}

/// The Markdown table of the points (brackets beside both theories; which variant agrees).
pub fn table(points: &[Point]) -> String {
    let mut s = String::from(
        "| e | phi | mode | R | lower | upper | critical | status | L std | L mod | agrees |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        let b = &p.bracket;
        let agrees = match (p.agrees(p.standard), p.agrees(p.modified)) {
            (Some(true), Some(true)) => "both",
            (Some(true), _) => "standard",
            (_, Some(true)) => "modified",
            (Some(false), _) | (_, Some(false)) => "neither",
            _ => "–",
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            b.e,
            b.phi,
            b.mode.name(),
            b.replicas,
            opt(b.lower),
            opt(b.upper),
            opt(b.critical),
            b.status.name(),
            opt(p.standard),
            opt(p.modified),
            agrees
        ));
    }
    s
}

/// Draw critical L/d against φ: both theory curves per (e, mode) and the MD brackets as bars
/// (SVG). The caption names the engine and R.
pub fn plot(path: &Path, points: &[Point], engine: &str) -> Result<(), String> {
    if !ensure_registered() {
        return Err("the bundled font could not be registered".into());
    }
    let root = SVGBackend::new(path, (1000, 700)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<std::io::Error>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let mut es: Vec<f64> = points.iter().map(|p| p.bracket.e).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    let phi_max = points.iter().map(|p| p.bracket.phi).fold(0.0, f64::max);
    let (x0, x1) = (0.005, (phi_max * 1.25).max(0.06));
    let curve = |e: f64, mode: Mode, s: Sonine| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|i| x0 + (x1 - x0) * i as f64 / 100.0)
            .filter_map(|phi| theory_length(e, phi, mode, s).map(|l| (phi, l)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let mut ymax: f64 = points
        .iter()
        .flat_map(|p| [p.bracket.upper, p.bracket.lower, p.standard, p.modified])
        .flatten()
        .fold(0.0, f64::max);
    ymax = if ymax > 0.0 { ymax * 1.5 } else { 10.0 };
    let r = points.iter().map(|p| p.bracket.replicas).max().unwrap_or(0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Critical box size: MD brackets ({engine}, R = {r}) and theory"),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("solids fraction φ")
        .y_desc("critical L/d (particle diameters)")
        .axis_desc_style((FAMILY, 20))
        .label_style((FAMILY, 16))
        .draw()
        .map_err(err)?;
    let palette = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    let mut k = 0;
    for &e in &es {
        for mode in Mode::BOTH {
            let color = palette[k % palette.len()];
            k += 1;
            for (s, dashed) in [(Sonine::Standard, true), (Sonine::Modified, false)] {
                let pts = curve(e, mode, s);
                let label = format!("{} e={e} {:?}", mode.name(), s);
                if dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
                        });
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 21, y)], color.stroke_width(2))
                        });
                }
            }
            let dx = if mode == Mode::Vortex { -0.002 } else { 0.002 };
            for p in points
                .iter()
                .filter(|p| p.bracket.e == e && p.bracket.mode == mode)
            {
                let b = &p.bracket;
                if let (Some(lo), Some(up)) = (b.lower, b.upper) {
                    let x = b.phi + dx;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x, lo), (x, up)],
                            color.stroke_width(3),
                        )))
                        .map_err(err)?;
                    if let Some(c) = b.critical {
                        chart
                            .draw_series(std::iter::once(Circle::new((x, c), 4, color.filled())))
                            .map_err(err)?;
                    }
                }
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(|e| e.to_string())
}

/// Rebuild `report.json`, `report.md` and `critical.svg` in `dir` from `lines`; returns the table.
pub fn write_all(dir: &Path, lines: &[Value]) -> Result<String, super::ScanError> {
    let records: Vec<Replica> = lines
        .iter()
        .filter_map(|v| Replica::from_json(v).ok())
        .collect();
    let engine = lines
        .first()
        .and_then(|v| v["engine"].as_str())
        .unwrap_or("edmd")
        .to_string();
    let cpp = records.first().map(|r| r.cpp_target);
    let pts = points(&records);
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |source| super::ScanError::Io { path: p, source }
    };
    let report = report_json(&pts, &engine, cpp);
    let path = dir.join("report.json");
    let text = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(io(&path))?;
    let t = table(&pts);
    let path = dir.join("report.md");
    std::fs::write(&path, &t).map_err(io(&path))?;
    let path = dir.join("critical.svg");
    plot(&path, &pts, &engine).map_err(|m| super::ScanError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(m),
    })?;
    Ok(t)
}
