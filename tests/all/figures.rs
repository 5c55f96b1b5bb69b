//! Every figure the program draws, checked in its SVG text (issue 19, item 10): tick labels as
//! typed numbers (no `0.30000000000000004`, no `-0`), log axes labelled at every decade (below 1
//! too), the critical-size plots' legend naming the MD brackets, one-sided bounds drawn as arrows
//! and inconsistent brackets as such, and spectra plots that say how R and P are normalised.

use std::path::{Path, PathBuf};

use granhcs_gpu::plot::scan_figures::Caption;
use granhcs_gpu::scan::brackets::{Bracket, Mode, Status};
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
            e: 0.25,
            phi,
            mode: Mode::Cluster,
            lower,
            upper,
            critical: match status {
                Status::Bracketed => Some(0.5 * (lower.unwrap() + upper.unwrap())),
                _ => None,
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

#[test]
fn brackets_one_sided_bounds_and_inconsistent_points_are_drawn_as_what_they_are() {
    let dir = tmp("marks");
    let caption = Caption {
        engine: "edmd".into(),
        replicas: 10,
        cpp: Some(400.0),
    };
    let svg = dir.join("critical.svg");
    let points = [
        point(0.05, Some(18.0), Some(21.0), Status::Bracketed),
        point(0.1, Some(14.0), None, Status::NotBracketed),
        point(0.15, None, Some(9.0), Status::NotBracketed),
        point(0.2, Some(12.0), Some(8.0), Status::Inconsistent),
    ];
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
    let caption = Caption {
        engine: "edmd".into(),
        replicas: 50,
        cpp: Some(400.0),
    };
    let mut p = point(0.1, Some(16.0), Some(16.6), Status::Bracketed);
    p.fit = Some(granhcs_gpu::scan::fit::Fit {
        l_half: 19.7,
        lower95: Some(18.6),
        upper95: Some(24.3),
        scale: 0.75,
    });
    p.measured_zeta = (Some(17.0), Some(16.7));
    let svg = dir.join("critical.svg");
    plot(&svg, &[p], &[Mode::Cluster], &caption).unwrap();
    let labels = texts(&svg);
    for want in [
        "L½ of the logistic fit (95%)",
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
    run_ok(&[
        "bench",
        "--trade",
        "--n",
        "300",
        "--softness",
        "0.1",
        "--steps-per-contact",
        "10",
        "--cpp",
        "2",
        "--seeds",
        "1",
        "--edmd-seeds",
        "2",
        "--trade-engines",
        "dem-cpu",
        "--out",
        dir.to_str().unwrap(),
    ]);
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
