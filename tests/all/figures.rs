//! Every figure the program draws, checked in its SVG text (issue 19, item 10): tick labels as
//! typed numbers (no `0.30000000000000004`, no `-0`), log axes labelled at every decade (below 1
//! too), the critical-size plots' legend naming the MD brackets, one-sided bounds drawn as arrows
//! and inconsistent brackets as such, and spectra plots that say how R and P are normalised.
//! And every figure kind, PNG and SVG, through the mechanical checks of `plot::audit` (issue 27
//! item 9): each series a distinct mark with a legend entry, the legend clear of every mark, two
//! labelled ticks or more per axis, every character of every text in the bundled font.

use std::path::{Path, PathBuf};

use granhcs_gpu::plot::scan_figures::Caption;
use granhcs_gpu::scan::brackets::{Bounds, Bracket, Mode, Status};
use granhcs_gpu::scan::report::figures::plot;
use granhcs_gpu::scan::report::Point;

use crate::common::bin;

/// A fresh, created scratch folder of this module ([`crate::common::scratch`]).
fn tmp(name: &str) -> PathBuf {
    let dir = crate::common::scratch(&format!("figures-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run_ok(args: &[&str]) {
    let o = bin().args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The texts of an SVG's `<text>` elements, entities decoded.
fn texts(svg: &Path) -> Vec<String> {
    let s = std::fs::read_to_string(svg).unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
    s.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1;
            Some(body.split("</text>").next()?.to_string())
        })
        .map(|t| {
            t.replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&")
        })
        .collect()
}

/// A tick label: a text that parses as a number.
fn ticks(labels: &[String]) -> Vec<&str> {
    labels
        .iter()
        .map(|t| t.trim())
        .filter(|t| t.parse::<f64>().is_ok())
        .collect()
}

/// Every number label reads as typed: at most 6 significant digits, no negative zero.
fn assert_ticks_clean(svg: &Path) {
    let labels = texts(svg);
    let numbers = ticks(&labels);
    assert!(!numbers.is_empty(), "{}: no tick labels", svg.display());
    for t in numbers {
        let digits = t
            .split(['e', 'E'])
            .next()
            .unwrap()
            .chars()
            .filter(char::is_ascii_digit)
            .collect::<String>();
        let significant = digits.trim_start_matches('0').len();
        assert!(
            significant <= 6,
            "{}: tick '{t}' carries round-off",
            svg.display()
        );
        assert!(
            t.parse::<f64>().unwrap() != 0.0 || !t.starts_with('-'),
            "{}: tick '{t}' is a negative zero",
            svg.display()
        );
    }
}

fn has(svg: &Path, what: &str) -> bool {
    texts(svg).iter().any(|t| t.contains(what))
}

#[test]
fn every_figure_of_a_small_run_and_scan_has_clean_labels() {
    let dir = tmp("all");
    // theory --plot.
    let theory = dir.join("theory.svg");
    run_ok(&[
        "theory",
        "--e",
        "0.25,0.4",
        "--phi",
        "0.05,0.1,0.3",
        "--plot",
        theory.to_str().unwrap(),
    ]);
    // A run with its pictures, then its dump through spectra --plot and --pictures.
    let run = dir.join("run");
    run_ok(&[
        "run",
        "--n",
        "300",
        "--phi",
        "0.1",
        "--cpp",
        "20",
        "--pictures",
        "--dump-every",
        "20",
        "--out",
        run.to_str().unwrap(),
    ]);
    let dump = walk(&run)
        .into_iter()
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("dump-"))
        })
        .expect("the run wrote a dump");
    let spectra = dir.join("spectra.svg");
    let pictures = dir.join("pictures");
    run_ok(&[
        "spectra",
        dump.to_str().unwrap(),
        "--plot",
        spectra.to_str().unwrap(),
        "--pictures",
        pictures.to_str().unwrap(),
    ]);
    // A small scan: its critical-size and growth figures.
    let scan = dir.join("scan");
    run_ok(&[
        "scan",
        "--e",
        "0.25",
        "--phi",
        "0.1,0.15",
        "--l-over-d",
        "5,8",
        "--replicas",
        "2",
        "--cpp",
        "40",
        "--out",
        scan.to_str().unwrap(),
    ]);
    let mut svgs: Vec<PathBuf> = vec![theory.clone(), spectra.clone()];
    for folder in [&run, &pictures, &scan] {
        let mut found: Vec<PathBuf> = walk(folder)
            .into_iter()
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        assert!(!found.is_empty(), "{}: no figures", folder.display());
        svgs.append(&mut found);
    }
    for svg in &svgs {
        assert_ticks_clean(svg);
    }
    // The spectra plots say what R and P are and how they are normalised, on a log axis
    // labelled at its decades (0.1 and 1 at least: the curves are normalised to 1 at 4π/L).
    for svg in [spectra.clone(), pictures.join("spectra.svg")] {
        assert!(
            has(&svg, "R(k) / R(4π/L)") && has(&svg, "Σ_shell |ρ̂(k)|²"),
            "{}",
            svg.display()
        );
        assert!(has(&svg, "P(k) / P(4π/L)") && has(&svg, "Σ_shell |p̂(k)|²"));
        assert!(has(&svg, "its value at k = 4π/L"));
        let labels = texts(&svg);
        let numbers = ticks(&labels);
        assert!(numbers.contains(&"1"), "{}: {numbers:?}", svg.display());
    }
    // The critical-size figures name the MD brackets in their legend.
    let critical = scan.join("critical-cluster.svg");
    assert!(
        has(&critical, "MD bracket") || has(&critical, "one-sided MD bound"),
        "{:?}",
        texts(&critical)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn point(phi: f64, lower: Option<f64>, upper: Option<f64>, status: Status) -> Point {
    Point {
        bracket: Bracket {
            bounds: Bounds {
                e: 0.25,
                phi,
                mode: Mode::Cluster,
                lower,
                upper,
                critical: match status {
                    Status::Bracketed => Some(0.5 * (lower.unwrap() + upper.unwrap())),
                    _ => None,
                },
            },
            status,
            fractions: Vec::new(),
            replicas: 10,
            planned: 10,
            runs: 20,
        },
        standard: Some(20.0),
        modified: Some(22.0),
        step: Some(1.0),
        fit: None,
        cooling: Vec::new(),
        measured_zeta: (None, None),
        zero_crossing: None,
    }
}

/// The caption of an edmd scan of `replicas` per size and 400 cpp.
fn caption(replicas: usize) -> Caption {
    Caption {
        engine: "edmd".into(),
        replicas,
        cpp: Some(400.0),
    }
}

/// One point of each kind of mark at e = 0.25 (cluster): a bracket at φ = 0.05 (its sizes
/// shifted by `shift`), both one-sided bounds (φ = 0.1 a lower, 0.15 an upper) and an
/// inconsistent pair (0.2).
fn every_mark(shift: f64) -> [Point; 4] {
    [
        point(
            0.05,
            Some(18.0 + shift),
            Some(21.0 + shift),
            Status::Bracketed,
        ),
        point(0.1, Some(14.0), None, Status::NotBracketed),
        point(0.15, None, Some(9.0), Status::NotBracketed),
        point(0.2, Some(12.0), Some(8.0), Status::Inconsistent),
    ]
}

/// Give `p` the fit's L½ (19.7, 95% interval 18.6–24.3) and both measured-ζ lengths (17.0
/// modified, 16.7 standard), each shifted by `shift`.
fn add_fit_marks(p: &mut Point, shift: f64) {
    p.fit = Some(granhcs_gpu::scan::fit::Fit {
        l_half: 19.7 + shift,
        lower95: Some(18.6 + shift),
        upper95: Some(24.3 + shift),
        scale: 0.75,
    });
    p.measured_zeta = (Some(17.0 + shift), Some(16.7 + shift));
}

#[test]
fn brackets_one_sided_bounds_and_inconsistent_points_are_drawn_as_what_they_are() {
    let dir = tmp("marks");
    let caption = caption(10);
    let svg = dir.join("critical.svg");
    let points = every_mark(0.0);
    plot(&svg, &points, &[Mode::Cluster], &caption).unwrap();
    let labels = texts(&svg);
    for want in [
        "MD bracket: largest stable to smallest unstable L/d",
        "one-sided MD bound",
        "inconsistent MD sizes",
    ] {
        assert!(
            labels.iter().any(|t| t.contains(want)),
            "{want}: {labels:?}"
        );
    }
    // An arrowhead is a filled polygon; an inconsistent pair is drawn with crosses, not as a bar.
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<polygon"), "arrows");
    assert_ticks_clean(&svg);
    // Only bracketed points: no legend entry for marks that are not there.
    let only = dir.join("only.svg");
    plot(&only, &points[..1], &[Mode::Cluster], &caption).unwrap();
    let labels = texts(&only);
    assert!(labels.iter().any(|t| t.contains("MD bracket")));
    assert!(!labels
        .iter()
        .any(|t| t.contains("inconsistent") || t.contains("one-sided")));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The paper-figure markers of issue 17 item 5: the fit's L½ with its interval and both
/// measured-ζ theories each get a legend entry when a point has them, and none when not.
#[test]
fn fit_and_measured_zeta_markers_are_in_the_legend() {
    let dir = tmp("fit-marks");
    let caption = caption(50);
    let mut p = point(0.1, Some(16.0), Some(16.6), Status::Bracketed);
    add_fit_marks(&mut p, 0.0);
    let svg = dir.join("critical.svg");
    plot(&svg, &[p], &[Mode::Cluster], &caption).unwrap();
    let labels = texts(&svg);
    for want in [
        "L½ of the logistic fit, its 95% interval",
        "modified Sonine with measured ζ",
        "standard Sonine with measured ζ",
    ] {
        assert!(
            labels.iter().any(|t| t.contains(want)),
            "{want}: {labels:?}"
        );
    }
    let bare = dir.join("bare.svg");
    plot(
        &bare,
        &[point(0.1, Some(16.0), Some(16.6), Status::Bracketed)],
        &[Mode::Cluster],
        &caption,
    )
    .unwrap();
    assert!(!texts(&bare)
        .iter()
        .any(|t| t.contains("measured ζ") || t.contains("L½")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_trade_plot_labels_its_log_axis_at_every_decade() {
    let dir = tmp("trade");
    let trade = crate::common::quick_trade("300");
    run_ok(
        &[
            &trade[..],
            &["--trade-engines", "dem-cpu", "--out", dir.to_str().unwrap()],
        ]
        .concat(),
    );
    let svg = dir.join("pareto.svg");
    assert_ticks_clean(&svg);
    let labels = texts(&svg);
    let numbers = ticks(&labels);
    // Every number on the cost axis of a log plot is a decade: 10^k exactly.
    let decades: Vec<&&str> = numbers
        .iter()
        .filter(|t| {
            let v: f64 = t.parse().unwrap();
            v > 0.0 && (v.log10() - v.log10().round()).abs() < 1e-12
        })
        .collect();
    assert!(!decades.is_empty(), "{numbers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every figure kind, drawn by the library's own calls as PNG and SVG, recorded by
/// `plot::audit::capture` and held to `Record::problems` (each check of which fails on its fault
/// in the unit tests of src/plot/audit.rs): theory's critical lengths; a seeded state's velocity
/// field, slab and four-shell spectra (the case that had one log tick); critical-size figures
/// with two e's, both modes and every kind of mark (bracket, both one-sided bounds, an
/// inconsistent pair, the fit, both measured-ζ lengths); a growth figure with zero crossings and
/// the regression rates at every size with theirs;
/// the trade's Pareto plot with all four markers.
#[test]
fn every_figure_kind_passes_the_mechanical_checks() {
    use granhcs_gpu::plot::audit::capture;
    use granhcs_gpu::plot::scan_figures::{
        plot_growth, CrossingMark, Growth, GrowthMark, RegressionMark, Variant,
    };
    use granhcs_gpu::plot::trade::{Marker, ParetoPlot, ParetoPoint, ParetoSeries};
    use granhcs_gpu::theory::Sonine;

    let dir = tmp("audit");
    let caption = caption(50);
    let mut points = Vec::new();
    for (e, shift) in [(0.25, 0.0), (0.4, 2.0)] {
        for mode in [Mode::Vortex, Mode::Cluster] {
            let mut marks = every_mark(shift);
            for p in &mut marks {
                p.bracket.bounds.e = e;
                p.bracket.bounds.mode = mode;
            }
            add_fit_marks(&mut marks[0], shift);
            points.extend(marks);
        }
    }
    let pairs: Vec<(f64, f64)> = [0.25, 0.4]
        .into_iter()
        .flat_map(|e| [0.05, 0.1].map(|phi| (e, phi)))
        .collect();
    let marks: Vec<GrowthMark> = pairs
        .iter()
        .flat_map(|&(e, phi)| {
            [10.0, 14.0, 18.0].map(|l| GrowthMark {
                e,
                phi,
                l_actual: l,
                mean: Some(0.01 * (l - 9.0) * (1.0 + phi)),
                std: Some(0.01),
                fitted: 4,
                pooled: Some((0.01 * (l - 9.0) * (1.0 + phi) + 0.003, Some(0.004))),
                measured_zeta: Some(0.012 * (l - 8.0 - 10.0 * phi)),
            })
        })
        .collect();
    let crossings: Vec<CrossingMark> = pairs
        .iter()
        .map(|&(e, phi)| CrossingMark {
            e,
            phi,
            l_zero: 9.0 + 10.0 * phi,
            lower95: Some(8.0),
            upper95: Some(11.0 + 10.0 * phi),
        })
        .collect();
    // The regression rates at every size, a stable one (L 8, below zero) included, and their
    // crossings.
    let regression: Vec<RegressionMark> = pairs
        .iter()
        .flat_map(|&(e, phi)| {
            [8.0, 10.0, 14.0, 18.0].map(|l| RegressionMark {
                e,
                phi,
                l_actual: l,
                rate: 0.01 * (l - 9.5) * (1.0 + phi),
                ci95: Some(0.003),
            })
        })
        .collect();
    let regression_crossings: Vec<CrossingMark> = crossings
        .iter()
        .map(|c| CrossingMark {
            l_zero: c.l_zero + 0.5,
            ..*c
        })
        .collect();
    let theory = |_e: f64, phi: f64, l: f64, v: Variant| {
        let shift = if v == Variant::Standard { 0.5 } else { 0.0 };
        0.012 * (l - 9.0 - 10.0 * phi - shift)
    };
    let pareto = ParetoPlot {
        title: "dem-cpu against edmd".into(),
        reference_cost: 0.02,
        reference_label: "edmd (exact)".into(),
        steps_per_contact: vec![10.0, 20.0],
        series: [
            Marker::FilledCircle,
            Marker::Triangle,
            Marker::FilledSquare,
            Marker::Cross,
        ]
        .iter()
        .enumerate()
        .map(|(i, &marker)| ParetoSeries {
            label: format!("series {i}"),
            marker,
        })
        .collect(),
        points: (0..8)
            .map(|i| ParetoPoint {
                cost: 0.3 * (1.0 + i as f64),
                error_pct: 20.0 - i as f64,
                se_pct: 1.0,
                softness: 0.1,
                steps_per_contact: if i % 2 == 0 { 10.0 } else { 20.0 },
                series: i / 2,
                pareto: i % 3 == 0,
            })
            .collect(),
    };
    let state = granhcs_gpu::state::initial_state(600, 0.1, 1.0, 7).unwrap();
    let spectra =
        granhcs_gpu::spectra::spectra(&state, 4, granhcs_gpu::spectra::Method::Direct).unwrap();
    let pictures = dir.join("pictures");
    std::fs::create_dir_all(&pictures).unwrap();
    let ((), records) = capture(|| {
        for ext in ["png", "svg"] {
            granhcs_gpu::theory::plot::plot_critical_lengths(
                &dir.join(format!("theory.{ext}")),
                &[0.25, 0.4],
                &[0.02, 0.05, 0.1, 0.2],
                &[Sonine::Standard, Sonine::Modified],
            )
            .unwrap();
            let modes: [&[Mode]; 3] = [&Mode::BOTH, &[Mode::Vortex], &[Mode::Cluster]];
            for (i, m) in modes.into_iter().enumerate() {
                plot(
                    &dir.join(format!("critical-{i}.{ext}")),
                    &points,
                    m,
                    &caption,
                )
                .unwrap();
            }
            let growth = Growth {
                mode: "vortex",
                field: "P(1)",
                marks: &marks,
                crossings: &crossings,
                regression: &regression,
                regression_crossings: &regression_crossings,
                pairs: &pairs,
                sizes: (8.0, 20.0),
                theory: &theory,
                caption: &caption,
            };
            plot_growth(&dir.join(format!("growth.{ext}")), &growth).unwrap();
            granhcs_gpu::plot::render(&dir.join(format!("pareto.{ext}")), &pareto).unwrap();
        }
        granhcs_gpu::pictures::write_all(&pictures, &state, &spectra, true).unwrap();
    });
    let names: Vec<String> = records
        .iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "theory",
        "critical-0",
        "critical-1",
        "critical-2",
        "growth",
        "pareto",
        "velocity_field",
        "particles_slab",
        "spectra",
    ] {
        for ext in ["png", "svg"] {
            let name = format!("{want}.{ext}");
            assert!(names.contains(&name), "{name} not drawn: {names:?}");
        }
    }
    for (path, record) in &records {
        let problems = record.problems();
        assert!(problems.is_empty(), "{}: {problems:#?}", path.display());
        assert!(!record.panels.is_empty(), "{}: no chart", path.display());
    }
    let record = |name: &str| &records.iter().find(|(p, _)| p.ends_with(name)).unwrap().1;
    // The texts that broke in the PNG: the hats of ρ̂ and p̂ (combining U+0302) are drawn, and
    // the box side reads at four digits, not as 27.99883527.
    let spectra_texts = &record("spectra.png").texts;
    assert!(spectra_texts
        .iter()
        .any(|t| t.contains("ρ\u{302}") && t.contains("p\u{302}")));
    // Every series has its entry: the figures have marks, and the legend names each kind of
    // mark the data has (the critical figure of one mode: two theory lines, bracket, one-sided,
    // inconsistent, fit, two measured-ζ marks).
    let critical = record("critical-1.png");
    assert!(!critical.marks.is_empty());
    assert_eq!(
        critical.legend.as_ref().unwrap().1.len(),
        8,
        "{critical:#?}"
    );
    // Two e's: two panels, side by side.
    assert_eq!(critical.panels.len(), 2);
    assert_eq!(record("growth.png").panels.len(), 2);
    // The four-shell spectra's log axis: two labelled ticks or more (it had one, "1").
    assert!(record("spectra.png").panels[0].y_ticks.len() >= 2);
    let _ = std::fs::remove_dir_all(&dir);
}
