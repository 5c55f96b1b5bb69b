//! The detector study (issue 26 item 4, `granhcs-gpu detect`): the shell spectra a scan stored
//! (`scan --keep-spectra`) judged again with the paper's detector and with variants that each
//! change one of its parameters, and the brackets and logistic thresholds L½ of each, beside the
//! growth rates' zero crossing. A threshold that moves with the rule belongs to the instrument; one
//! that stays belongs to the physics.
//!
//! The paper's rule is the control: judged again, it must give every stored verdict (the run's
//! detector read the same numbers, stored exactly), and the study counts the lines where it does
//! not. Brackets and fits are the report's own ([`super::report::points`]), fed the variant's
//! verdicts in place of the stored ones, so the rules are compared on identical footing.

use serde::Serialize;

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::brackets::{Mode, Replica};
use super::folder::claim_out;
use super::growth;
use super::line::StoredLine;
use super::report;
use super::runner::{line_key, read_folder};
use super::ScanError;
use crate::detector::{Detectors, Reference, Rule};
use crate::error::InputError;

/// One detector rule of the study: its name (what `--rules` takes), what it changes from the
/// paper's, and the rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variant {
    /// Its name.
    pub name: &'static str,
    /// What it changes, in words.
    pub change: &'static str,
    /// The rule.
    pub rule: Rule,
}

/// The study's rules, the paper's first. Each changes one parameter, in the direction that makes
/// a verdict harder (later or stricter) or easier (earlier or looser) to reach:
/// - `consecutive-1`, `consecutive-5`: the onset after 1 or 5 consecutive excited samples (not 3);
/// - `onset-after-100`: no onset before cpp 100 (the first quarter of a 400-cpp run: what the
///   melt's and the first samples' fluctuations can excite);
/// - `excited-above-10`: a sample is excited only when its shell exceeds the next by 10%;
/// - `unstable-above-10`: the average since onset must exceed 10% (not 0): a stricter verdict with
///   the same onset, so its unstable replicas are a subset of the paper's;
/// - `higher-shells`: each shell against the mean of the higher shell sums up to 4, not the next
///   one alone. Shells are radial (6, 26, 90, 134 modes in shells 1–4, `spectra::modes`), so at
///   equipartition the mean of P(2..4) sums 83 modes' energy against P(2)'s 26: a bar on P(1)
///   about 3.2× higher per mode — the excitation threshold raised, not a neutral reference.
pub const VARIANTS: &[Variant] = &[
    Variant {
        name: "paper",
        change: "the paper's: 3 consecutive, excited above 0%, unstable above 0%, from cpp 0, against the next shell",
        rule: Rule::PAPER,
    },
    Variant {
        name: "consecutive-1",
        change: "onset at the first excited sample",
        rule: Rule {
            consecutive: 1,
            ..Rule::PAPER
        },
    },
    Variant {
        name: "consecutive-5",
        change: "onset after 5 consecutive excited samples",
        rule: Rule {
            consecutive: 5,
            ..Rule::PAPER
        },
    },
    Variant {
        name: "onset-after-100",
        change: "no onset before cpp 100",
        rule: Rule {
            earliest_onset_cpp: 100.0,
            ..Rule::PAPER
        },
    },
    Variant {
        name: "excited-above-10",
        change: "excited only above 10%",
        rule: Rule {
            excited_above_pct: 10.0,
            ..Rule::PAPER
        },
    },
    Variant {
        name: "unstable-above-10",
        change: "unstable only when the mean since onset exceeds 10%",
        rule: Rule {
            unstable_above_pct: 10.0,
            ..Rule::PAPER
        },
    },
    Variant {
        name: "higher-shells",
        change: "each shell against the mean of the higher shell sums up to 4 (a bar about 3.2× higher per mode)",
        rule: Rule {
            reference: Reference::HigherShells,
            ..Rule::PAPER
        },
    },
];

/// The variants named in `text` (comma-separated names of [`VARIANTS`], or `all`), in the table's
/// order; the paper's is always included (it is the control). Bad names are refused naming
/// `--rules`.
pub fn parse_variants(text: &str) -> Result<Vec<Variant>, InputError> {
    let names: Vec<&str> = text.split(',').map(str::trim).collect();
    if names == ["all"] {
        return Ok(VARIANTS.to_vec());
    }
    let known = || {
        VARIANTS
            .iter()
            .map(|v| v.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    for n in &names {
        if !VARIANTS.iter().any(|v| v.name == *n) {
            return Err(InputError::new(
                "--rules",
                format!(
                    "'{n}' is not a detector rule; give 'all' or some of: {}",
                    known()
                ),
            ));
        }
    }
    Ok(VARIANTS
        .iter()
        .filter(|v| v.name == "paper" || names.contains(&v.name))
        .copied()
        .collect())
}

/// One size of one (point, mode, rule): `unstable` of `of` counted replicas.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizeCount {
    /// Grid L/d.
    pub l_over_d: f64,
    /// Unstable replicas.
    pub unstable: usize,
    /// Replicas counted (reached the final cpp without collapse).
    pub of: usize,
}

/// One (e, φ, mode, rule) of the study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode.
    pub mode: Mode,
    /// The rule's name.
    pub rule: &'static str,
    /// The bracket's status (as report.json's).
    pub status: &'static str,
    /// The bracket: largest all-stable size, smallest with an unstable replica.
    pub lower: Option<f64>,
    /// Its upper end.
    pub upper: Option<f64>,
    /// The logistic threshold (report.json's `l_half`).
    pub l_half: Option<f64>,
    /// Its 95% interval's lower end.
    pub l_half_lower95: Option<f64>,
    /// Its upper end.
    pub l_half_upper95: Option<f64>,
    /// Per size, ascending.
    pub sizes: Vec<SizeCount>,
}

/// A point's growth-rate zero crossing (the paper detector's unstable replicas' fitted rates,
/// [`growth::zero_crossings`]): the detector-independent estimate of the threshold beside the
/// rules' (its selection still uses the paper's verdicts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StudyCrossing {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode.
    pub mode: Mode,
    /// L/d where the fitted rate is zero.
    pub l_zero: f64,
    /// Its 95% interval's lower end.
    pub lower95: Option<f64>,
    /// Its upper end.
    pub upper95: Option<f64>,
}

/// What the study found (detect.json).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Study {
    /// The rules, in order.
    pub rules: Vec<Variant>,
    /// Lines read (each replica once).
    pub lines: usize,
    /// Lines left out because they carry no `spectra` (a scan without `--keep-spectra`).
    pub without_spectra: usize,
    /// Lines whose stored verdict the paper's rule, judged again, does not give (the control:
    /// 0 unless the spectra or the detector changed), each as "e, φ, L/d, replica, mode".
    pub paper_mismatches: Vec<String>,
    /// Every (e, φ, mode, rule).
    pub points: Vec<StudyPoint>,
    /// The growth rates' zero crossings.
    pub zero_crossings: Vec<StudyCrossing>,
}

/// A line's (vortex, cluster) verdicts under `rule`, from its stored spectra; a verdict the line
/// withholds (collapse, too few particles: `None`) stays withheld.
fn judge(line: &StoredLine, rule: Rule) -> Result<(Option<bool>, Option<bool>), String> {
    let Some(series) = &line.spectra else {
        return Err("no spectra".into());
    };
    let mut d = Detectors::with_rule(rule);
    for ((cpp, r), p) in series.cpp.iter().zip(&series.r).zip(&series.p) {
        d.push(*cpp, r, p).map_err(|e| e.to_string())?;
    }
    let (v, c) = d.results();
    let keep = |stored: Option<bool>, now: bool| stored.map(|_| now);
    Ok((
        keep(line.unstable(Mode::Vortex), v.unstable),
        keep(line.unstable(Mode::Cluster), c.unstable),
    ))
}

/// The study of `lines` (each replica once) under `rules`.
pub fn study(lines: &[StoredLine], rules: &[Variant]) -> Result<Study, InputError> {
    let all = lines.len();
    let kept: Vec<StoredLine> = report::canonical(lines)
        .into_iter()
        .filter(|l| l.spectra.is_some())
        .collect();
    if kept.is_empty() {
        return Err(InputError::new(
            "DIR",
            format!(
                "none of the {} lines carries spectra: run the scan with --keep-spectra",
                lines.len()
            ),
        ));
    }
    let where_ = |l: &StoredLine| {
        format!(
            "e = {}, phi = {}, L/d = {}, replica {}",
            l.e, l.phi, l.l_over_d, l.replica
        )
    };
    let mut points = Vec::new();
    let mut paper_mismatches = Vec::new();
    for variant in rules {
        let mut records = Vec::with_capacity(kept.len());
        for line in &kept {
            let (vortex, cluster) = judge(line, variant.rule).map_err(|m| {
                InputError::new(
                    "DIR",
                    format!("{}: its spectra cannot be judged: {m}", where_(line)),
                )
            })?;
            if variant.rule == Rule::PAPER {
                for (mode, now) in [(Mode::Vortex, vortex), (Mode::Cluster, cluster)] {
                    if now != line.unstable(mode) {
                        paper_mismatches.push(format!("{}, {}", where_(line), mode.name()));
                    }
                }
            }
            records.push(Replica {
                vortex,
                cluster,
                ..Replica::of(line)
            });
        }
        for p in report::points(&records) {
            let b = &p.bracket;
            points.push(StudyPoint {
                e: b.bounds.e,
                phi: b.bounds.phi,
                mode: b.bounds.mode,
                rule: variant.name,
                status: b.status.name(),
                lower: b.bounds.lower,
                upper: b.bounds.upper,
                l_half: p.fit.map(|f| f.l_half),
                l_half_lower95: p.fit.and_then(|f| f.lower95),
                l_half_upper95: p.fit.and_then(|f| f.upper95),
                sizes: b
                    .fractions
                    .iter()
                    .filter(|f| !f.excluded)
                    .map(|f| SizeCount {
                        l_over_d: f.l_over_d,
                        unstable: f.unstable,
                        of: f.of,
                    })
                    .collect(),
            });
        }
    }
    let zero_crossings = growth::zero_crossings(&kept)
        .into_iter()
        .map(|(e, phi, mode, z)| StudyCrossing {
            e,
            phi,
            mode,
            l_zero: z.at.l_zero,
            lower95: z.at.lower95,
            upper95: z.at.upper95,
        })
        .collect();
    Ok(Study {
        rules: rules.to_vec(),
        lines: all,
        without_spectra: all - kept.len(),
        paper_mismatches,
        points,
        zero_crossings,
    })
}

/// detect.md: per (e, φ, mode) a table of the rules' brackets and thresholds, the shift of each
/// threshold from the paper rule's, and the per-size counts; the zero crossing under it.
pub fn markdown(study: &Study) -> String {
    let num = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.2}"));
    let mut out = String::from("# Detector study (`granhcs-gpu detect`)\n\n");
    out.push_str(&format!(
        "{} replica lines, {} with spectra ({} without, left out). The paper's rule judged again gives {} of the stored verdicts{}.\n\n",
        study.lines,
        study.lines - study.without_spectra,
        study.without_spectra,
        if study.paper_mismatches.is_empty() { "every one" } else { "not all" },
        if study.paper_mismatches.is_empty() {
            String::new()
        } else {
            format!(" ({} differ: {})", study.paper_mismatches.len(), study.paper_mismatches.join("; "))
        }
    ));
    out.push_str("| rule | what it changes |\n|---|---|\n");
    for v in &study.rules {
        out.push_str(&format!("| {} | {} |\n", v.name, v.change));
    }
    let mut heads: Vec<(f64, f64, Mode)> =
        study.points.iter().map(|p| (p.e, p.phi, p.mode)).collect();
    heads.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then((a.2 as u8).cmp(&(b.2 as u8)))
    });
    heads.dedup();
    for (e, phi, mode) in heads {
        out.push_str(&format!("\n## e = {e}, φ = {phi}, {}\n\n", mode.name()));
        out.push_str("| rule | status | bracket | L½ [95%] | L½ − paper's | unstable/counted per L/d |\n|---|---|---|---|---|---|\n");
        let here: Vec<&StudyPoint> = study
            .points
            .iter()
            .filter(|p| p.e == e && p.phi == phi && p.mode == mode)
            .collect();
        let paper = here
            .iter()
            .find(|p| p.rule == "paper")
            .and_then(|p| p.l_half);
        for p in &here {
            let shift = match (p.l_half, paper) {
                (Some(l), Some(q)) if p.rule != "paper" => format!("{:+.2}", l - q),
                _ => "–".to_string(),
            };
            let sizes: Vec<String> = p
                .sizes
                .iter()
                .map(|s| format!("{}: {}/{}", s.l_over_d, s.unstable, s.of))
                .collect();
            out.push_str(&format!(
                "| {} | {} | [{}, {}] | {} [{}, {}] | {} | {} |\n",
                p.rule,
                p.status,
                num(p.lower),
                num(p.upper),
                num(p.l_half),
                num(p.l_half_lower95),
                num(p.l_half_upper95),
                shift,
                sizes.join(", ")
            ));
        }
        if let Some(z) = study
            .zero_crossings
            .iter()
            .find(|z| z.e == e && z.phi == phi && z.mode == mode)
        {
            out.push_str(&format!(
                "\nGrowth-rate zero crossing (the paper rule's unstable replicas): {} [{}, {}].\n",
                num(Some(z.l_zero)),
                num(z.lower95),
                num(z.upper95)
            ));
        }
    }
    out
}

/// What `detect` is asked to do.
#[derive(Debug, Clone)]
pub struct DetectOptions {
    /// Scan folders (shards of one scan, or scans of several points), each with a replicas.jsonl;
    /// a replica in several is taken from the first.
    pub dirs: Vec<PathBuf>,
    /// The rules ([`parse_variants`]).
    pub rules: Vec<Variant>,
    /// Where detect.json and detect.md go (`None`: nowhere; the caller prints the Markdown).
    pub out: Option<PathBuf>,
    /// Empty `out` first when it holds anything (instead of refusing).
    pub force: bool,
}

/// What a finished `detect` hands back.
#[derive(Debug, Clone)]
pub struct DetectOutcome {
    /// The study.
    pub study: Study,
    /// detect.md.
    pub markdown: String,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Read `options.dirs` (only read: the scan folders are never written), judge their spectra by
/// every rule, and write detect.json and detect.md into `options.out`. `notice` gets the
/// warnings of reading (torn last lines left out, repeated replicas).
pub fn detect(options: &DetectOptions, notice: &dyn Fn(&str)) -> Result<DetectOutcome, ScanError> {
    if let Some(out) = &options.out {
        crate::folder::check_parent("--out", out)?;
    }
    let mut seen = HashSet::new();
    let mut lines = Vec::new();
    for d in &options.dirs {
        for l in read_folder(d, "not judged", notice)?.lines {
            if seen.insert(line_key(&l)) {
                lines.push(l);
            }
        }
    }
    let study = study(&lines, &options.rules)?;
    let markdown = markdown(&study);
    let mut files = Vec::new();
    if let Some(out) = &options.out {
        // Held (locked) until the files are written.
        let _claim = claim_out(out, crate::folder::Kind::Detect, options.force, notice)?;
        let json = serde_json::to_string_pretty(&study).map_err(|e| io_error(out, e.into()))?;
        for (name, text) in [
            ("detect.json", json + "\n"),
            ("detect.md", markdown.clone()),
        ] {
            let path = out.join(name);
            crate::atomic::write(&path, text.as_bytes()).map_err(|e| io_error(&path, e))?;
            files.push(path);
        }
    }
    Ok(DetectOutcome {
        study,
        markdown,
        files,
    })
}

/// A failed write of `path`.
fn io_error(path: &Path, source: std::io::Error) -> ScanError {
    ScanError::Io {
        path: path.display().to_string(),
        source,
    }
}
