//! The paper's pictures (Figs. 1–2) from any state: the coarse-grained velocity field as arrows in
//! a slice, the particles in a slab of thickness L/10, and the spectra R(k), P(k) against k.
//! SVG or PNG (by the file's extension) through the shared [`crate::plot`].

use std::path::{Path, PathBuf};

use glam::DVec3;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plot::audit::Audit;
use crate::plot::axes::{draw_mesh, figure_number, log_axis, log_extent, AxisText, Scale};
use crate::plot::font::FAMILY;
use crate::plot::legend::{self, Entry, Key};
use crate::plot::symbol::{self, Shape, Symbol};
use crate::plot::{e2s, legend_strip, render, DrawResult, Figure, ImageFormat};
use crate::spectra::Spectra;
use crate::state::ParticleState;

/// Cells per side for the velocity field: paper Fig. 1 averages over square cells of side L/5.
pub const FIELD_CELLS: usize = 5;
/// The slab of the particle picture is L/10 thick (paper Fig. 2).
pub const SLAB_FRACTION: f64 = 0.1;

/// A picture that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PicturesError {
    /// The file name does not end in .svg or .png.
    #[error("'{0}': a picture must end in .svg or .png")]
    Extension(String),
    /// Drawing or writing failed (or the bundled font could not be registered).
    #[error("{message}")]
    Draw {
        /// The picture's path.
        path: String,
        /// What the backend reported.
        message: String,
    },
}

/// Mean velocity and particle count of each cell of a `cells`³ grid over the box, indexed
/// `(ix·cells + iy)·cells + iz`. Empty cells have zero velocity.
pub fn coarse_grained_velocity(state: &ParticleState, cells: usize) -> Vec<(DVec3, usize)> {
    let mut sum = vec![(DVec3::ZERO, 0usize); cells.pow(3)];
    let h = state.box_length / cells as f64;
    let index = |c: f64| ((c / h) as usize).min(cells - 1);
    for (x, u) in state.positions.iter().zip(&state.velocities) {
        let i = (index(x.x) * cells + index(x.y)) * cells + index(x.z);
        sum[i].0 += *u;
        sum[i].1 += 1;
    }
    sum.into_iter()
        .map(|(s, n)| (if n > 0 { s / n as f64 } else { DVec3::ZERO }, n))
        .collect()
}

/// Write `picture` as SVG or PNG by the extension of `path`.
fn write_picture(path: &Path, picture: &impl Figure) -> Result<(), PicturesError> {
    if ImageFormat::of(path).is_none() {
        return Err(PicturesError::Extension(path.display().to_string()));
    }
    render(path, picture).map_err(|message| PicturesError::Draw {
        path: path.display().to_string(),
        message,
    })
}

/// The square x–y chart of one box face (both velocity-field and slab pictures use it).
fn box_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    caption: &str,
    l: f64,
    audit: &Audit,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, String> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, (FAMILY, 14))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..l, 0.0..l)
        .map_err(e2s)?;
    draw_mesh(
        &mut chart,
        ("x / d", Scale::Linear),
        ("y / d", Scale::Linear),
        AxisText {
            desc: 14,
            labels: 14,
        },
        audit,
    )?;
    Ok(chart)
}

/// Paper Fig. 1a–b: mean velocity (u_x, u_y) of the cells of side L/5 in one layer of cells.
struct VelocityField<'a> {
    state: &'a ParticleState,
    layer: usize,
}

impl Figure for VelocityField<'_> {
    fn size(&self) -> (u32, u32) {
        (640, 640)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let l = self.state.box_length;
        let c = FIELD_CELLS;
        let h = l / c as f64;
        let cells = coarse_grained_velocity(self.state, c);
        let layer: Vec<(f64, f64, DVec3)> = (0..c)
            .flat_map(|ix| (0..c).map(move |iy| (ix, iy)))
            .map(|(ix, iy)| {
                let (u, _) = cells[(ix * c + iy) * c + self.layer];
                ((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h, u)
            })
            .collect();
        let umax = layer
            .iter()
            .map(|(_, _, u)| u.truncate().length())
            .fold(0.0, f64::max);
        // The longest arrow spans 0.9 of a cell, so arrows never overlap.
        let scale = if umax > 0.0 { 0.9 * h / umax } else { 0.0 };
        root.fill(&WHITE).map_err(e2s)?;
        let caption = format!(
            "mean velocity in cells of L/5, z/d in [{:.3}, {:.3}); longest arrow |u| = {umax:.3} √(T0/m)",
            self.layer as f64 * h,
            (self.layer + 1) as f64 * h
        );
        let mut chart = box_chart(root, &caption, l, audit)?;
        let colour = RGBColor(31, 90, 170);
        for (x, y, u) in layer {
            let (dx, dy) = (u.x * scale, u.y * scale);
            let (x0, y0) = (x - dx / 2.0, y - dy / 2.0);
            let (x1, y1) = (x + dx / 2.0, y + dy / 2.0);
            let len = (dx * dx + dy * dy).sqrt();
            let mut paths = vec![vec![(x0, y0), (x1, y1)]];
            if len > 0.0 {
                // Arrowhead: two strokes at ±25° from the shaft, 30% of its length.
                let (ux, uy) = (dx / len, dy / len);
                let head = 0.3 * len;
                for sign in [1.0f64, -1.0] {
                    let (s, co) = (sign * 25f64.to_radians()).sin_cos();
                    let (hx, hy) = (ux * co - uy * s, ux * s + uy * co);
                    paths.push(vec![(x1, y1), (x1 - head * hx, y1 - head * hy)]);
                }
            }
            chart
                .draw_series(
                    paths
                        .into_iter()
                        .map(|p| PathElement::new(p, colour.stroke_width(2))),
                )
                .map_err(e2s)?;
        }
        Ok(())
    }
}

/// Paper Fig. 2a–c: the particles whose centres lie in a slab z ∈ [z0, z0 + L/10), drawn at their
/// true diameter d.
struct Slab<'a> {
    state: &'a ParticleState,
    z0: f64,
}

impl Figure for Slab<'_> {
    fn size(&self) -> (u32, u32) {
        (640, 640)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let l = self.state.box_length;
        let thickness = SLAB_FRACTION * l;
        root.fill(&WHITE).map_err(e2s)?;
        let inside: Vec<DVec3> = self
            .state
            .positions
            .iter()
            .copied()
            .filter(|x| (x.z - self.z0).rem_euclid(l) < thickness)
            .collect();
        let caption = format!(
            "{} of {} particles with z/d in [{:.3}, {:.3}) (slab of L/10)",
            inside.len(),
            self.state.n(),
            self.z0,
            self.z0 + thickness
        );
        let mut chart = box_chart(root, &caption, l, audit)?;
        let (xr, _) = chart.plotting_area().get_pixel_range();
        let px_per_d = (xr.end - xr.start) as f64 / l;
        let radius = (0.5 * px_per_d).max(1.0) as i32;
        chart
            .draw_series(
                inside.iter().map(|x| {
                    Circle::new((x.x, x.y), radius, RGBColor(200, 60, 40).mix(0.6).filled())
                }),
            )
            .map_err(e2s)?;
        Ok(())
    }
}

/// One curve of the spectra plot: legend, colour, points.
type Series = (&'static str, RGBColor, Vec<(f64, f64)>);

/// The spectra plot's chart size left of its legend, and the legend's text size, px.
const SPECTRA_CHART: (u32, u32) = (720, 480);
const SPECTRA_LEGEND: u32 = 14;

/// Paper Figs. 1c and 2d: R(k) and P(k), each normalised to its value at k = 4π/L (shell 2), on
/// a logarithmic axis against k = 2πs/L in units of 1/d.
struct SpectraPlot<'a> {
    spectra: &'a Spectra,
    box_length: f64,
    with_p: bool,
}

impl SpectraPlot<'_> {
    fn k(&self, s: usize) -> f64 {
        2.0 * std::f64::consts::PI * s as f64 / self.box_length
    }

    /// The curves drawn: R, and P when the state has velocities (a curve whose shell 2 is
    /// empty cannot be normalised and is left out).
    fn series(&self) -> Vec<Series> {
        let normalised = |v: &[f64]| -> Option<Vec<(f64, f64)>> {
            let r2 = *v.get(1)?;
            (r2 > 0.0).then(|| {
                v.iter()
                    .enumerate()
                    .filter(|(_, &x)| x > 0.0)
                    .map(|(i, &x)| (self.k(i + 1), x / r2))
                    .collect()
            })
        };
        let mut series: Vec<Series> = Vec::new();
        if let Some(r) = normalised(&self.spectra.r) {
            series.push((
                "R(k) / R(4π/L): mass, R = Σ_shell |ρ̂(k)|²",
                RGBColor(200, 60, 40),
                r,
            ));
        }
        if self.with_p {
            if let Some(p) = normalised(&self.spectra.p) {
                series.push((
                    "P(k) / P(4π/L): momentum, P = Σ_shell |p̂(k)|²",
                    RGBColor(31, 90, 170),
                    p,
                ));
            }
        }
        series
    }

    fn entries(series: &[Series]) -> Vec<Entry> {
        series
            .iter()
            .map(|(name, colour, _)| Entry::new(*name, spectra_key(*colour)))
            .collect()
    }
}

/// A spectrum's key: a solid line with a dot at each shell.
fn spectra_key(colour: RGBColor) -> Key {
    Key::Line {
        color: colour,
        dashed: false,
        marker: Some(Symbol {
            size: 4,
            ..Symbol::filled(Shape::Circle, colour)
        }),
    }
}

impl Figure for SpectraPlot<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, _) = legend::extent(&Self::entries(&self.series()), SPECTRA_LEGEND);
        (SPECTRA_CHART.0 + w as u32 + 24, SPECTRA_CHART.1)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let series = self.series();
        let entries = Self::entries(&series);
        let y_range = log_extent(
            series
                .iter()
                .flat_map(|(_, _, pts)| pts.iter().map(|&(_, y)| y)),
            2.0,
        );
        let shells = self.spectra.r.len();
        let (body, strip) = legend_strip(root, &entries, SPECTRA_LEGEND, 24)?;
        // The box side at four significant digits: a melted state's side is 27.99883527, and
        // the title says what a reader compares, not the round-off.
        let mut chart = ChartBuilder::on(&body)
            .caption(
                format!(
                    "shell spectra, k = 2πs/L, L/d = {}; ρ̂, p̂ = (m/2π) Σ_j (1, u_j) exp(ik·x_j)",
                    figure_number(self.box_length, 4)
                ),
                (FAMILY, 15),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..self.k(shells) * 1.05, log_axis(y_range))
            .map_err(e2s)?;
        draw_mesh(
            &mut chart,
            ("k · d", Scale::Linear),
            (
                "spectrum / its value at k = 4π/L (shell 2), log",
                Scale::Log,
            ),
            AxisText {
                desc: 14,
                labels: 14,
            },
            audit,
        )?;
        for (_, colour, pts) in series {
            let key = spectra_key(colour);
            for p in &pts {
                audit.mark(chart.backend_coord(p), key);
            }
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(e2s)?;
            if let Key::Line {
                marker: Some(m), ..
            } = key
            {
                for p in &pts {
                    symbol::draw(root, chart.backend_coord(p), m)?;
                }
            }
        }
        let top = chart.plotting_area().get_pixel_range().1.start;
        legend::draw(&strip, (8, top), &entries, SPECTRA_LEGEND, audit)
    }
}

/// Draw the velocity field of cell layer `layer` (0..5 along z) to `path` (.svg or .png).
pub fn velocity_field(
    path: &Path,
    state: &ParticleState,
    layer: usize,
) -> Result<(), PicturesError> {
    write_picture(
        path,
        &VelocityField {
            state,
            layer: layer.min(FIELD_CELLS - 1),
        },
    )
}

/// Draw the particles with z in [z0, z0 + L/10) to `path` (.svg or .png).
pub fn particle_slab(path: &Path, state: &ParticleState, z0: f64) -> Result<(), PicturesError> {
    write_picture(path, &Slab { state, z0 })
}

/// Draw R(k) and (when `with_p`) P(k) to `path` (.svg or .png).
pub fn spectra_plot(
    path: &Path,
    spectra: &Spectra,
    box_length: f64,
    with_p: bool,
) -> Result<(), PicturesError> {
    write_picture(
        path,
        &SpectraPlot {
            spectra,
            box_length,
            with_p,
        },
    )
}

/// Write all three pictures into `dir` as SVG and PNG: `velocity_field`, `particles_slab`,
/// `spectra` (`.svg`, `.png`). Returns the files written.
pub fn write_all(
    dir: &Path,
    state: &ParticleState,
    spectra: &Spectra,
    with_velocities: bool,
) -> Result<Vec<PathBuf>, PicturesError> {
    let mut written = Vec::new();
    for ext in ["svg", "png"] {
        if with_velocities {
            let p = dir.join(format!("velocity_field.{ext}"));
            velocity_field(&p, state, 0)?;
            written.push(p);
        }
        let p = dir.join(format!("particles_slab.{ext}"));
        particle_slab(&p, state, 0.0)?;
        written.push(p);
        let p = dir.join(format!("spectra.{ext}"));
        spectra_plot(&p, spectra, state.box_length, with_velocities)?;
        written.push(p);
    }
    Ok(written)
}
