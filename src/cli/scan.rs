//! `granhcs-gpu scan`: the paper's replica protocol over a grid of (e, φ, L/d) (docs/model.md §5, docs/output-contract.md):
//! R replicas per size on edmd, one line per finished replica in `DIR/replicas.jsonl` (resumed
//! when the command is run again), then `DIR/report.json`, `DIR/report.md`, `DIR/critical.svg`
//! and the table on stdout. This module parses the flags into [`ScanOptions`] and prints;
//! [`crate::scan::driver::run_scan`] does the scan.

pub mod progress;

use std::path::PathBuf;
use std::sync::Mutex;

use clap::ValueEnum;

use crate::cli::args::{parse_list, scan_error, AdmissionArgs, DemArgs, HoldArgs, TcArgs};
use crate::protocol::engine::EngineChoice;
use crate::scan::bisect::Tolerance;
use crate::scan::driver::{run_scan, Progress, ScanOptions};
use crate::scan::grid::{Preset, Shard, WorkItem};

/// `--early-stop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EarlyStop {
    /// On where no replica can collapse (dem-cpu, dem-gpu), off on edmd.
    Auto,
    /// A size is unstable at its first unstable replica, even on edmd (the 85% rule then sees
    /// only the replicas run).
    On,
    /// Every size runs all R replicas.
    Off,
}

/// The presets of `--preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// The paper's Fig. 3: L_cluster at e = 0.25 and 0.4.
    PaperFig3,
    /// The paper's Fig. 4: L_vortex and L_cluster at e = 0.25.
    PaperFig4,
    /// Both figures in one scan, the e = 0.25 replicas shared: Fig. 4's points and Fig. 3's
    /// e = 0.4 (clusters).
    PaperFigs,
}

/// The modes of `--modes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModesArg {
    /// Vortex brackets steer the bisection.
    Vortex,
    /// Cluster brackets steer the bisection.
    Cluster,
    /// Both.
    Both,
}

impl ModesArg {
    /// `[vortex, cluster]`.
    fn steering(self) -> [bool; 2] {
        match self {
            ModesArg::Vortex => [true, false],
            ModesArg::Cluster => [false, true],
            ModesArg::Both => [true, true],
        }
    }
}

/// Options of `scan`.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// Restitution coefficients e in (0, 1]: `x`, `x,y,…` or `start:stop:step` [default: 0.25].
    #[arg(long)]
    pub e: Option<String>,
    /// Solids fractions φ in (0, 0.494), a LIST as for --e [default: 0.05].
    #[arg(long)]
    pub phi: Option<String>,
    /// Box sizes L/d (particle diameters, each ≥ 3), a LIST as for --e [default: 10:20:2].
    #[arg(long)]
    pub l_over_d: Option<String>,
    /// The paper's points instead of --e/--phi/--l-over-d: `paper-fig3` (clusters, e = 0.25 and
    /// 0.4), `paper-fig4` (vortices and clusters, e = 0.25) or `paper-figs` (both figures, the
    /// e = 0.25 replicas shared), φ = 0.05, 0.10, 0.15, L/d in whole diameters from 0.8× to 1.2×
    /// the theory values of the modes the figure shows; with --bisect those modes steer.
    #[arg(long, value_enum, conflicts_with_all = ["e", "phi", "l_over_d"])]
    pub preset: Option<PresetArg>,
    /// Replicas R per (e, φ, L/d) (the paper: 50).
    #[arg(long, default_value_t = 50)]
    pub replicas: usize,
    /// Engine: dem-cpu runs one replica per thread (--jobs), dem-gpu advances
    /// the replicas of a size as batches of --jobs; auto is `run --backend auto`'s choice for the
    /// scan's first point.
    #[arg(long, value_enum, default_value = "edmd")]
    pub backend: EngineChoice,
    /// The dem and device options, as `run`'s.
    #[command(flatten)]
    pub dem: DemArgs,
    /// Bisect in L/d per (e, φ) instead of running a full grid: between the two sizes of
    /// --l-over-d (a stable and an unstable one), or without it between 0.8× and 1.2× the theory
    /// values (the preset's ends with --preset); one sequence of sizes serves both modes
    /// [default: off, the full grid].
    #[arg(long)]
    pub bisect: bool,
    /// Bisection: stop a mode when its bracket is at most this wide: diameters (`1`) or percent of
    /// the lower bound (`5%`) [default: 1].
    #[arg(long, value_name = "T")]
    pub tolerance: Option<String>,
    /// Bisection: the modes whose brackets choose the next size (the other mode still gets a
    /// verdict at every size run, its bracket not narrowed) [default: both; a preset's figure
    /// modes].
    #[arg(long, value_enum)]
    pub modes: Option<ModesArg>,
    /// Bisection: stop a size at its first unstable replica (for the modes that need the size)
    /// [default: auto: on for dem engines, off for edmd, where collapse makes the 85% rule need
    /// all R replicas].
    #[arg(long, value_enum)]
    pub early_stop: Option<EarlyStop>,
    /// Scan seed: every replica's seed is derived from it and (e, φ, L/d, replica).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Collisions per particle per replica after the melt (the paper: 400).
    #[arg(long, default_value_t = 400.0)]
    pub cpp: f64,
    /// Collisions per particle between spectrum samples (the detector and the growth fits read
    /// them; the paper: 10).
    #[arg(long, default_value_t = 10.0, value_name = "C")]
    pub sample_every: f64,
    /// Run only shard i of n (0 ≤ i < n) of the (e, φ, L/d, replica) list, or of the (e, φ)
    /// points with --bisect [default: 0/1, all].
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// Replicas run at once: threads on the CPU, the batch size on dem-gpu [default: the number of
    /// CPU cores; R on dem-gpu].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// `--tc` (edmd's TC model), shared by run, scan and bench.
    #[command(flatten)]
    pub collapse: TcArgs,
    /// `--hold-shear` (edmd's shear hold), shared by run and scan: another protocol, so part of
    /// the scan's identity.
    #[command(flatten)]
    pub hold: HoldArgs,
    /// `--no-time-limit`, shared by run, scan and bench.
    #[command(flatten)]
    pub admission: AdmissionArgs,
    /// Output folder (created if missing; its parent must exist). Rerunning with the same
    /// arguments resumes from DIR/replicas.jsonl.
    #[arg(long)]
    pub out: PathBuf,
    /// Resume DIR with more sizes (--l-over-d) or more replicas (--replicas) than its scan
    /// planned; every other option must be the folder's (docs/scan.md "Resume and extend").
    #[arg(long)]
    pub extend: bool,
    /// Store each replica's shell spectra R(s), P(s) at every sample in its replicas.jsonl line
    /// (key `spectra`, about 6 kB a line at 400 cpp), so that `detect` can judge them again with
    /// other detector rules. Not part of the scan's identity: a folder may be resumed with or
    /// without it.
    #[arg(long)]
    pub keep_spectra: bool,
}

impl ScanArgs {
    /// The options of the library's scan, the lists parsed (each names its flag when it is bad).
    pub fn options(&self) -> anyhow::Result<ScanOptions> {
        let list = |name: &str, text: &Option<String>, default: &str| {
            if self.preset.is_some() {
                return Ok(Vec::new());
            }
            parse_list(name, text.as_deref().unwrap_or(default))
        };
        let e = list("--e", &self.e, "0.25")?;
        let phi = list("--phi", &self.phi, "0.05")?;
        let l_over_d = match &self.l_over_d {
            Some(text) => Some(parse_list("--l-over-d", text)?),
            None => None,
        };
        let edmd_only = [
            ("--tc", self.collapse.tc.is_some()),
            ("--hold-shear", self.hold.hold_shear.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, given)| given.then_some(name))
        .collect();
        Ok(ScanOptions {
            e,
            phi,
            l_over_d,
            preset: self.preset.map(|p| match p {
                PresetArg::PaperFig3 => Preset::PaperFig3,
                PresetArg::PaperFig4 => Preset::PaperFig4,
                PresetArg::PaperFigs => Preset::PaperFigs,
            }),
            replicas: self.replicas,
            backend: self.backend,
            engine: self.dem.options(edmd_only),
            bisect: self.bisect,
            tolerance: self
                .tolerance
                .as_deref()
                .map(Tolerance::parse)
                .transpose()?,
            modes: self.modes.map(ModesArg::steering),
            early_stop: self.early_stop.and_then(|s| match s {
                EarlyStop::Auto => None,
                EarlyStop::On => Some(true),
                EarlyStop::Off => Some(false),
            }),
            seed: self.seed,
            cpp: self.cpp,
            sample_every: self.sample_every,
            shard: match &self.shard {
                Some(s) => Shard::parse(s)?,
                None => Shard::ALL,
            },
            jobs: self.jobs,
            tc: self.collapse.tc,
            hold_shear: self.hold.hold_shear,
            no_time_limit: self.admission.no_time_limit,
            out: self.out.clone(),
            extend: self.extend,
            keep_spectra: self.keep_spectra,
        })
    }
}

/// Run `scan`.
pub fn run(args: ScanArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let progress = CliProgress::default();
    let outcome = run_scan(&options, &progress).map_err(scan_error)?;
    // A scan with nothing left to run starts no work: its status lines are said now.
    progress.release();
    crate::cli::write_stdout(&outcome.markdown)?;
    crate::cli::wrote::say_wrote(&outcome.files);
    Ok(())
}

/// The scan's [`Progress`] on the command line: status lines (held until the work starts) and
/// notices on stderr, and
/// [`progress::ScanProgress`] (a bar with an ETA on a terminal, a plain line per replica
/// otherwise) for the replicas, each weighed by its N.
struct CliProgress {
    current: Mutex<Option<progress::ScanProgress>>,
    /// Status lines said before the first replica starts (the estimate, what runs), held until
    /// it does: a refusal after them (the folder guard, the plan check) is then the only line
    /// the user sees (issue 27 items 1 and 3: validate first, then talk).
    held: Mutex<Option<Vec<String>>>,
}

impl Default for CliProgress {
    fn default() -> Self {
        Self {
            current: Mutex::new(None),
            held: Mutex::new(Some(Vec::new())),
        }
    }
}

impl CliProgress {
    /// Say the held status lines (on stderr) and hold no more.
    fn release(&self) {
        let held = self.held.lock().unwrap_or_else(|p| p.into_inner()).take();
        for line in held.unwrap_or_default() {
            eprintln!("{line}");
        }
    }
}

impl Progress for CliProgress {
    fn status(&self, line: &str) {
        // Prose on stderr, so that stdout is the report's Markdown alone (issue 27 item 1).
        match self.held.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            Some(held) => held.push(line.to_string()),
            None => eprintln!("{line}"),
        }
    }

    fn notice(&self, line: &str) {
        eprintln!("{line}");
    }

    fn start(&self, todo: &[WorkItem], round: Option<usize>) {
        self.release();
        let particles = |w: &WorkItem| {
            crate::protocol::Scene {
                e: w.e,
                phi: w.phi,
                l_over_d: Some(w.l_over_d),
                ..Default::default()
            }
            .resolve()
            .map_or(1.0, |s| s.particles() as f64)
        };
        let mut p = progress::ScanProgress::new(todo, particles);
        if let Some(r) = round {
            p = p.in_round(r);
        }
        *self.current.lock().unwrap_or_else(|p| p.into_inner()) = Some(p);
    }

    fn replica_done(&self, item: &WorkItem) {
        if let Some(p) = &*self.current.lock().unwrap_or_else(|p| p.into_inner()) {
            p.replica_done(item);
        }
    }

    fn finish(&self) {
        // Dropping the progress clears its bar, before the report is printed.
        if let Some(p) = self
            .current
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            p.finish();
        }
    }
}
