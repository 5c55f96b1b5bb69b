//! What the commands say (issue 19 items 7 and 9): every command names the files it wrote in one
//! `wrote: …` line on stderr (and `run` without `--out` that nothing was written), `scan` shows an
//! ETA on a terminal and plain lines in a pipe, and the help texts say each default once, with no
//! rustdoc link syntax, agreeing with the README, docs/run.md and result.json.

use std::path::Path;
use std::process::{Command, Output};

use granhcs_gpu::dem::config::{DEFAULT_SOFTNESS, DEFAULT_STEPS_PER_CONTACT};
use granhcs_gpu::protocol::scene::DEFAULT_N;
use granhcs_gpu::protocol::Scene;
use serde_json::Value;

fn bin() -> Command {
    let mut c = Command::new(crate::common::bin_path());
    // A pipe, not a terminal: the plain form of every message.
    c.env_remove("CI");
    c
}

use crate::common::scratch;

fn ok(out: &Output) -> (String, String) {
    crate::common::assert_ok(out, "the command")
}

/// The files of the one `wrote: ` line in `stderr` (a series `A … B (k files)` as its two ends).
fn wrote(stderr: &str) -> Vec<String> {
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("wrote: "))
        .collect();
    assert_eq!(lines.len(), 1, "not one wrote line: {stderr}");
    lines[0]["wrote: ".len()..]
        .split(", ")
        .flat_map(|part| {
            let part = part.split(" (").next().unwrap_or(part);
            part.split(" … ").map(str::to_string).collect::<Vec<_>>()
        })
        .collect()
}

/// Every file a `wrote:` line named exists.
fn assert_all_exist(files: &[String]) {
    for f in files {
        assert!(Path::new(f).is_file(), "named but missing: {f}");
    }
}

/// `inner` (a shell command) under a pseudo-terminal of 80 columns (util-linux `script`), its
/// output as the terminal got it; `None` where `script` is missing.
fn under_pty(inner: &str) -> Option<String> {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: no `script` (util-linux)");
        return None;
    }
    let out = Command::new("script")
        .args([
            "-qec",
            &format!("stty cols 80 2>/dev/null; {inner}"),
            "/dev/null",
        ])
        .env_remove("CI")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{text}");
    Some(text)
}

#[test]
fn run_names_its_files_dumps_and_pictures_and_without_out_says_nothing_was_written() {
    let dir = scratch("msg-run");
    let out = bin()
        .args(["run", "--n", "300", "--cpp", "20", "--dump-every", "10"])
        .args(["--pictures", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let (stdout, stderr) = ok(&out);
    let files = wrote(&stderr);
    let d = dir.display();
    for f in [
        "result.json",
        "timeseries.csv",
        "velocity_field.svg",
        "spectra.png",
    ] {
        assert!(files.contains(&format!("{d}/{f}")), "no {f} in {files:?}");
    }
    // Three dumps (cpp 0, 10, 20): a series, given by its ends.
    assert!(
        files.contains(&format!("{d}/dump-00000.00.xyz")),
        "{files:?}"
    );
    assert!(
        files.contains(&format!("{d}/dump-00020.00.xyz")),
        "{files:?}"
    );
    assert!(stderr.contains("(3 files)"), "{stderr}");
    assert_all_exist(&files);
    assert!(
        !stdout.contains("wrote"),
        "the file list is on stderr: {stdout}"
    );
    // Without --out: one line, also in a pipe, and no file list.
    let out = bin()
        .args([
            "run",
            "--n",
            "300",
            "--cpp",
            "5",
            "--sample-every",
            "1",
            "--no-spectra",
        ])
        .output()
        .unwrap();
    let (_, stderr) = ok(&out);
    assert!(
        stderr.contains("nothing was written (give --out DIR"),
        "{stderr}"
    );
    assert!(!stderr.contains("wrote:"), "{stderr}");
}

#[test]
fn spectra_theory_and_merge_name_the_files_they_wrote() {
    let dir = scratch("msg-spectra");
    ok(&bin()
        .args(["run", "--n", "300"])
        .args(crate::common::DUMP_AT_CPP_2)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap());
    let dump = dir.join("dump-00002.00.xyz");
    let plot = dir.join("spectra-plot.svg");
    let pictures = dir.join("pictures");
    let out = bin()
        .arg("spectra")
        .arg(&dump)
        .arg("--plot")
        .arg(&plot)
        .arg("--pictures")
        .arg(&pictures)
        .output()
        .unwrap();
    let (stdout, stderr) = ok(&out);
    assert!(
        stdout.contains("shell"),
        "the table stays on stdout: {stdout}"
    );
    let files = wrote(&stderr);
    assert!(files.contains(&plot.display().to_string()), "{files:?}");
    assert!(
        files
            .iter()
            .filter(|f| f.starts_with(&pictures.display().to_string()))
            .count()
            >= 2,
        "{files:?}"
    );
    assert_all_exist(&files);
    // --format json keeps stdout one JSON document.
    let out = bin()
        .arg("spectra")
        .arg(&dump)
        .args(["--format", "json", "--plot"])
        .arg(&plot)
        .output()
        .unwrap();
    let (stdout, stderr) = ok(&out);
    serde_json::from_str::<Value>(&stdout).expect("stdout is JSON");
    assert_eq!(wrote(&stderr), vec![plot.display().to_string()]);
    // Nothing asked, nothing said.
    let (_, stderr) = ok(&bin().arg("spectra").arg(&dump).output().unwrap());
    assert!(!stderr.contains("wrote"), "{stderr}");

    let crit = dir.join("crit.svg");
    let out = bin()
        .args(["theory", "--e", "0.4", "--phi", "0.1", "--plot"])
        .arg(&crit)
        .output()
        .unwrap();
    let (_, stderr) = ok(&out);
    assert_eq!(wrote(&stderr), vec![crit.display().to_string()]);
    assert!(crit.is_file());
}

/// A tiny scan: 2 sizes × 3 replicas at e = 0.5, φ = 0.1, 60 cpp, one replica at a time.
fn tiny_scan(out: &Path) -> Vec<String> {
    let mut args: Vec<String> = [
        "scan",
        "--e",
        "0.5",
        "--phi",
        "0.1",
        "--l-over-d",
        "10,14",
        "--replicas",
        "3",
        "--cpp",
        "60",
        "--jobs",
        "1",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.push(out.display().to_string());
    args
}

#[test]
fn scan_in_a_pipe_prints_plain_progress_lines_and_names_its_report_files() {
    let dir = scratch("msg-scan-pipe");
    let out = bin().args(tiny_scan(&dir)).output().unwrap();
    let (stdout, stderr) = ok(&out);
    for text in [&stdout, &stderr] {
        assert!(!text.contains('\x1b'), "an escape code in a pipe: {text:?}");
    }
    // One plain line per replica, with the time left.
    let progress: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("scan: ") && l.contains(" replicas (e = "))
        .collect();
    assert_eq!(progress.len(), 6, "{stderr}");
    assert!(progress[5].starts_with("scan: 6/6 replicas"), "{stderr}");
    assert!(progress.iter().all(|l| l.ends_with(" left")), "{stderr}");
    assert!(stdout.contains("L/d"), "the report table: {stdout}");
    let files = wrote(&stderr);
    assert_eq!(files[0], dir.join("replicas.jsonl").display().to_string());
    for f in [
        "report.json",
        "report.md",
        "critical.svg",
        "growth-cluster.png",
    ] {
        assert!(files.contains(&dir.join(f).display().to_string()), "{f}");
    }
    assert_all_exist(&files);
    // Every file of the folder is named, apart from the folder's own bookkeeping.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            files.contains(&path.display().to_string()) || name.starts_with("scan."),
            "{name} was written but not named: {files:?}"
        );
    }
    // merge says the same of its folder.
    let merged = scratch("msg-scan-merged");
    let out = crate::common::folders_into("merge", &[&dir], &merged);
    let (_, stderr) = ok(&out);
    let files = wrote(&stderr);
    assert_eq!(files.len(), 12, "{files:?}");
    assert_all_exist(&files);
}

#[test]
fn scan_on_a_terminal_shows_an_eta_and_the_report_survives_the_bar() {
    let dir = scratch("msg-scan-pty");
    let args: Vec<String> = tiny_scan(&dir).iter().map(|a| format!("'{a}'")).collect();
    let inner = format!(
        "'{}' {}",
        crate::common::bin_path().display(),
        args.join(" ")
    );
    let Some(text) = under_pty(&inner) else {
        return;
    };
    assert!(
        text.contains(" elapsed, ETA "),
        "no ETA on the terminal: {text:?}"
    );
    // The bar's last erase comes before the report and the file list.
    let after_last_erase = text.rsplit("\x1b[2K").next().unwrap_or("");
    assert!(
        after_last_erase.contains("L/d") && after_last_erase.contains("wrote: "),
        "the report is not after the bar's last erase: {text:?}"
    );
}

/// The option blocks of a help text: from one `-x`/`--xyz`/`<ARG>`/`[ARG]` line to the next.
fn option_blocks(help: &str) -> Vec<String> {
    let mut blocks: Vec<String> = Vec::new();
    for line in help.lines() {
        let t = line.trim_start();
        let indent = line.len() - t.len();
        let starts = indent >= 2
            && (t.starts_with("--")
                || (t.starts_with('-') && t[1..].starts_with(|c: char| c.is_ascii_alphanumeric()))
                || t.starts_with('<')
                || t.starts_with('['));
        if starts || blocks.is_empty() {
            blocks.push(String::new());
        }
        if let Some(b) = blocks.last_mut() {
            b.push_str(t);
            b.push('\n');
        }
    }
    blocks
}

const SUBCOMMANDS: [&str; 7] = [
    "run", "scan", "merge", "theory", "spectra", "bench", "adapters",
];

fn help(args: &[&str]) -> String {
    let out = bin().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}");
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn help_texts_have_no_rustdoc_links_and_say_each_default_once() {
    let mut pages = vec![help(&["--help"])];
    for c in SUBCOMMANDS {
        for flag in ["--help", "-h"] {
            pages.push(help(&[c, flag]));
        }
    }
    for page in &pages {
        for b in option_blocks(page) {
            assert!(
                !b.contains("[`") && !b.contains("]("),
                "rustdoc link syntax: {b}"
            );
            assert!(
                b.matches("[default").count() <= 1,
                "a default said twice: {b}"
            );
        }
    }
}

/// The `[default: …]` of `option` in `page` (the text up to the first `,` or `]`).
fn help_default(page: &str, option: &str) -> String {
    let block = option_blocks(page)
        .into_iter()
        .find(|b| b.starts_with(&format!("{option} ")) || b.starts_with(&format!("{option}\n")))
        .unwrap_or_else(|| panic!("no {option} in {page}"));
    let flat = block.split_whitespace().collect::<Vec<_>>().join(" ");
    let at = flat
        .find("[default: ")
        .unwrap_or_else(|| panic!("{option} says no default: {flat}"));
    flat[at + "[default: ".len()..]
        .split([',', ']'])
        .next()
        .unwrap()
        .trim()
        .to_string()
}

/// The number right after `prefix` in `text` (whitespace between words ignored).
fn number_after(text: &str, prefix: &str) -> f64 {
    let flat = text.split_whitespace().collect::<Vec<_>>().join(" ");
    let at = flat
        .find(prefix)
        .unwrap_or_else(|| panic!("'{prefix}' not found"));
    let rest = &flat[at + prefix.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("no number after '{prefix}': {rest:.40}"))
}

#[test]
fn each_default_reads_the_same_in_help_readme_docs_and_result_json() {
    let source = crate::common::source_dir();
    let readme = std::fs::read_to_string(source.join("README.md")).unwrap();
    let run_md = std::fs::read_to_string(source.join("docs/run.md")).unwrap();
    let run_help = help(&["run", "--help"]);
    let scan_help = help(&["scan", "--help"]);
    // The dem setting: the code's constants.
    for page in [&run_help, &scan_help] {
        assert_eq!(
            help_default(page, "--steps-per-contact").parse::<f64>(),
            Ok(DEFAULT_STEPS_PER_CONTACT)
        );
        assert_eq!(
            help_default(page, "--softness").parse::<f64>(),
            Ok(DEFAULT_SOFTNESS)
        );
    }
    assert_eq!(number_after(&readme, "the defaults ε = "), DEFAULT_SOFTNESS);
    assert_eq!(
        number_after(&readme, &format!("ε = {DEFAULT_SOFTNESS}, S = ")),
        DEFAULT_STEPS_PER_CONTACT
    );
    assert_eq!(
        number_after(&run_md, "`--steps-per-contact` S (default "),
        DEFAULT_STEPS_PER_CONTACT
    );
    assert_eq!(
        number_after(&run_md, "`--softness` ε = t_c/t_E (default "),
        DEFAULT_SOFTNESS
    );
    // The scene: Scene::default() and DEFAULT_N.
    let scene = Scene::default();
    for (option, value) in [
        ("--e", scene.e),
        ("--phi", scene.phi),
        ("--n", DEFAULT_N as f64),
        ("--cpp", scene.cpp),
        ("--sample-every", scene.sample_every),
        ("--seed", scene.seed as f64),
        ("--melt-cpp", scene.melt_cpp),
    ] {
        assert_eq!(
            help_default(&run_help, option).parse::<f64>(),
            Ok(value),
            "run {option}"
        );
    }
    assert_eq!(number_after(&readme, "system, e = "), scene.e);
    assert_eq!(number_after(&readme, "e = 0.4, φ = "), scene.phi);
    assert_eq!(number_after(&readme, "φ = 0.05, N = "), DEFAULT_N as f64);
    assert_eq!(number_after(&readme, "N = 2096, "), scene.cpp);
    // result.json of a run given none of them: the same values.
    let dir = scratch("msg-defaults");
    ok(&bin()
        .args(["run", "--no-spectra", "--out"])
        .arg(&dir)
        .output()
        .unwrap());
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(r["e"].as_f64(), Some(scene.e));
    assert_eq!(r["phi"].as_f64(), Some(scene.phi));
    assert_eq!(r["n"].as_u64(), Some(DEFAULT_N as u64));
    assert_eq!(r["scene"]["cpp"].as_f64(), Some(scene.cpp));
    assert_eq!(
        r["scene"]["sample_every"].as_f64(),
        Some(scene.sample_every)
    );
    assert_eq!(r["seed"].as_u64(), Some(scene.seed));
    // A dem run given no dem setting records the defaults.
    let dir = scratch("msg-defaults-dem");
    ok(&bin()
        .args(["run", "--backend", "dem-cpu", "--n", "250", "--cpp", "0.5"])
        .args(["--sample-every", "0.5", "--no-spectra", "--out"])
        .arg(&dir)
        .output()
        .unwrap());
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(r["softness"].as_f64(), Some(DEFAULT_SOFTNESS));
    assert_eq!(
        r["steps_per_contact"].as_f64(),
        Some(DEFAULT_STEPS_PER_CONTACT)
    );
}

#[test]
fn no_doc_comment_holds_a_measured_table() {
    // Measurements live in docs/ (docs/benchmarks-log.md and the pages it names), dated and with
    // their commands; a doc comment links there. A table row is a `///` or `//!` line that starts
    // with `|` and has at least three.
    let mut files = Vec::new();
    crate::common::rust_files(&crate::common::source_dir().join("src"), &mut files);
    let mut rows = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let t = line.trim_start();
            let body = t
                .strip_prefix("///")
                .or_else(|| t.strip_prefix("//!"))
                .map(str::trim_start);
            if body.is_some_and(|b| b.starts_with('|') && b.matches('|').count() >= 3) {
                rows.push(format!("{}:{}: {t}", f.display(), i + 1));
            }
        }
    }
    assert!(
        rows.is_empty(),
        "tables in doc comments:\n{}",
        rows.join("\n")
    );
}

/// A bisection's later sizes follow from each round's verdicts, so its progress lines give the
/// round and say that the time left is the round's (a whole-scan ETA would promise too early an
/// end: `scan --preset paper-figs --bisect` said "about 5 min left" of 21 at its start).
#[test]
fn a_bisecting_scan_says_its_eta_is_the_rounds() {
    let dir = scratch("msg-scan-rounds");
    let out = bin()
        .args(["scan", "--e", "0.25", "--phi", "0.15", "--l-over-d", "4,9"])
        .args(["--bisect", "--replicas", "2", "--cpp", "40", "--jobs", "1"])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let (_, stderr) = ok(&out);
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains(" replicas (e = "))
        .collect();
    assert!(!lines.is_empty(), "{stderr}");
    assert!(
        lines
            .iter()
            .all(|l| l.starts_with("scan round ") && l.ends_with(" left in this round")),
        "{stderr}"
    );
}

#[test]
fn every_commands_stdout_is_its_results_alone_and_parses_as_its_format() {
    // Issue 27 item 1: prose and progress on stderr, so that a pipe reads results only.
    use crate::common::{assert_ok, bin as program, scratch as fresh};
    let stdout =
        |args: &[&str]| assert_ok(&program().args(args).output().unwrap(), &args.join(" ")).0;
    for args in [
        &["theory", "--e", "0.25", "--phi", "0.1", "--format", "json"][..],
        &[
            "theory",
            "--e",
            "0.25",
            "--phi",
            "0.1",
            "--format",
            "json",
            "--k",
            "1",
            "--l-over-d",
            "20",
        ][..],
        &crate::common::quick_bench("edmd", "2")[..],
    ] {
        let text = stdout(args);
        assert!(
            serde_json::from_str::<serde_json::Value>(&text).is_ok(),
            "{args:?}: {text}"
        );
    }
    // `adapters` lists wgpu's adapters: a build without the gpu feature has none to list.
    #[cfg(feature = "gpu")]
    {
        let text = stdout(&["adapters", "--format", "json"]);
        assert!(
            serde_json::from_str::<serde_json::Value>(&text).is_ok(),
            "adapters: {text}"
        );
    }
    let csv = stdout(&[
        "theory", "--e", "0.25,0.4", "--phi", "0.1", "--format", "csv",
    ]);
    let widths: Vec<usize> = csv.lines().map(|l| l.split(',').count()).collect();
    assert!(
        widths.len() == 5 && widths.iter().all(|w| *w == widths[0]),
        "{csv}"
    );
    // run: the result lines only (what it reached, the verdict), per replica with --replicas.
    let dir = fresh("streams-run");
    let d = dir.to_str().unwrap();
    let text = stdout(&[
        "run",
        "--n",
        "300",
        "--cpp",
        "20",
        "--replicas",
        "2",
        "--out",
        d,
    ]);
    assert_eq!(text.lines().count(), 4, "{text}");
    for line in text.lines() {
        let line = line
            .split_once(": ")
            .filter(|(r, _)| r.starts_with("replica "))
            .map_or(line, |p| p.1);
        assert!(
            line.starts_with("reached ") || line.starts_with("verdict: "),
            "{line}\n{text}"
        );
    }
    // scan and merge: the report's Markdown, exactly report.md.
    let scan_dir = fresh("streams-scan");
    let s = scan_dir.to_str().unwrap();
    let text = stdout(&[
        "scan",
        "--e",
        "0.25",
        "--l-over-d",
        "6,8",
        "--replicas",
        "2",
        "--cpp",
        "20",
        "--out",
        s,
    ]);
    assert_eq!(
        text,
        std::fs::read_to_string(scan_dir.join("report.md")).unwrap()
    );
    let merged = fresh("streams-merge");
    let text = stdout(&["merge", s, "--out", merged.to_str().unwrap()]);
    assert_eq!(
        text,
        std::fs::read_to_string(merged.join("report.md")).unwrap()
    );
    // spectra of a dump.
    let data = crate::common::source_dir().join("tests/data/ours_state.extxyz");
    let text = stdout(&["spectra", data.to_str().unwrap(), "--format", "json"]);
    assert!(
        serde_json::from_str::<serde_json::Value>(&text).is_ok(),
        "{text}"
    );
}
