//! `granhcs-gpu scan`: the paper's replica protocol over a grid of (e, φ, L/d) (DESIGN §5–6):
//! R replicas per size on edmd, one line per finished replica in `DIR/replicas.jsonl` (resumed
//! when the command is run again), then `DIR/report.json`, `DIR/report.md`, `DIR/critical.svg`
//! and the table on stdout.

use super::outln;

use std::path::{Path, PathBuf};

use clap::ValueEnum;

use crate::cli::args::{check_phi, check_restitution, parse_list};
use crate::error::InputError;
use crate::scan::grid::{shard_of, work_list_points, Preset, Shard, MAX_RUNS};
use crate::scan::report::write_all;
use crate::scan::runner::{pending, read_existing, run_items, RunConfig, REPLICAS_FILE};

/// Engines `scan` can drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScanBackend {
    /// Event-driven hard spheres (exact; one CPU core per replica).
    Edmd,
}

/// The presets of `--preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// The paper's Fig. 3: L_cluster at e = 0.25 and 0.4.
    PaperFig3,
    /// The paper's Fig. 4: L_vortex and L_cluster at e = 0.25.
    PaperFig4,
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
    /// 0.4) or `paper-fig4` (vortices and clusters, e = 0.25), φ = 0.05, 0.10, 0.15, L/d in whole
    /// diameters from 0.8× to 1.2× the theory values [default: none].
    #[arg(long, value_enum, conflicts_with_all = ["e", "phi", "l_over_d"])]
    pub preset: Option<PresetArg>,
    /// Replicas R per (e, φ, L/d) (the paper: 50) [default: 50].
    #[arg(long, default_value_t = 50)]
    pub replicas: usize,
    /// Engine [default: edmd].
    #[arg(long, value_enum, default_value = "edmd")]
    pub backend: ScanBackend,
    /// Scan seed: every replica's seed is derived from it and (e, φ, L/d, replica) [default: 1].
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Collisions per particle per replica after the melt (the paper: 400) [default: 400].
    #[arg(long, default_value_t = 400.0)]
    pub cpp: f64,
    /// Run only shard i of n (0 ≤ i < n) of the (e, φ, L/d, replica) list [default: 0/1, all].
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// Replicas run at once, one thread each [default: the number of CPU cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// TC model against inelastic collapse (rescaled time units d/√(T0/m)) [default: off; 1e-4
    /// when given without a value].
    #[arg(long, value_name = "TC", num_args = 0..=1, default_missing_value = "1e-4")]
    pub tc: Option<f64>,
    /// Output folder (created if missing; its parent must exist). Rerunning with the same
    /// arguments resumes from DIR/replicas.jsonl.
    #[arg(long)]
    pub out: PathBuf,
}

/// Check that `out` can be created: its parent folder must exist.
pub fn check_out_dir(option: &str, out: &Path) -> Result<(), InputError> {
    if let Some(parent) = out.parent() {
        if !parent.as_os_str().is_empty() && !parent.is_dir() {
            return Err(InputError::new(
                option,
                format!(
                    "the parent folder '{}' of '{}' does not exist",
                    parent.display(),
                    out.display()
                ),
            ));
        }
    }
    if out.exists() && !out.is_dir() {
        return Err(InputError::new(
            option,
            format!("'{}' exists and is not a folder", out.display()),
        ));
    }
    Ok(())
}

/// Run `scan`.
pub fn run(args: ScanArgs) -> anyhow::Result<()> {
    let points: Vec<(f64, f64, Vec<f64>)> = match args.preset {
        Some(p) => match p {
            PresetArg::PaperFig3 => Preset::PaperFig3,
            PresetArg::PaperFig4 => Preset::PaperFig4,
        }
        .points(),
        None => {
            let es = parse_list("--e", args.e.as_deref().unwrap_or("0.25"))?;
            check_restitution("--e", &es)?;
            let phis = parse_list("--phi", args.phi.as_deref().unwrap_or("0.05"))?;
            for w in check_phi("--phi", &phis)? {
                eprintln!("{w}");
            }
            let sizes = parse_list("--l-over-d", args.l_over_d.as_deref().unwrap_or("10:20:2"))?;
            if let Some(&l) = sizes.iter().find(|&&l| l < 3.0) {
                return Err(InputError::new(
                    "--l-over-d",
                    format!("{l} is below the 3 diameters edmd needs"),
                )
                .into());
            }
            es.iter()
                .flat_map(|&e| phis.iter().map(move |&phi| (e, phi)))
                .map(|(e, phi)| (e, phi, sizes.clone()))
                .collect()
        }
    };
    if args.replicas == 0 {
        return Err(InputError::new("--replicas", "must be at least 1").into());
    }
    if !(args.cpp.is_finite() && args.cpp > 0.0) {
        return Err(
            InputError::new("--cpp", format!("{} must be a positive number", args.cpp)).into(),
        );
    }
    if let Some(tc) = args.tc {
        if !(tc.is_finite() && tc > 0.0) {
            return Err(InputError::new("--tc", format!("{tc} must be a positive number")).into());
        }
    }
    if args.jobs == Some(0) {
        return Err(InputError::new("--jobs", "must be at least 1").into());
    }
    let runs: u128 = points
        .iter()
        .map(|p| p.2.len() as u128 * args.replicas as u128)
        .sum();
    if runs > MAX_RUNS as u128 {
        return Err(InputError::new(
            "--replicas",
            format!("the grid has {runs} replica runs, above the limit of {MAX_RUNS}: fewer e, phi, L/d or replicas"),
        )
        .into());
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    check_out_dir("--out", &args.out)?;
    // Every size must make a valid scene (N ≥ 2, L ≥ 3) before any run starts.
    for (e, phi, sizes) in &points {
        for &l in sizes {
            crate::protocol::Scene {
                e: *e,
                phi: *phi,
                l_over_d: Some(l),
                cpp: args.cpp,
                ..Default::default()
            }
            .resolve()?;
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| {
        InputError::new(
            "--out",
            format!("cannot create '{}': {e}", args.out.display()),
        )
    })?;
    let items = shard_of(work_list_points(&points, args.replicas, args.seed), shard);
    let path = args.out.join(REPLICAS_FILE);
    let existing = read_existing(&path)?;
    if let Some(m) = &existing.repaired {
        eprintln!("warning: {m}");
    }
    let todo = pending(&items, &existing.lines);
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    outln!(
        "scan: {} replica runs in this shard ({}/{}), {} already done, {} to run on {jobs} threads ({} cpp each)",
        items.len(),
        shard.index,
        shard.count,
        items.len() - todo.len(),
        todo.len(),
        args.cpp
    );
    let cfg = RunConfig {
        cpp: args.cpp,
        tc: args.tc,
        jobs,
    };
    run_items(&todo, &cfg, &path, &|done, total| {
        if done == total || done % 10 == 0 {
            eprintln!("scan: {done}/{total} replicas finished");
        }
    })?;
    let all = read_existing(&path)?;
    let table = write_all(&args.out, &all.lines)?;
    print!("{table}");
    outln!(
        "wrote {}, {}, {} and {}",
        path.display(),
        args.out.join("report.json").display(),
        args.out.join("report.md").display(),
        args.out.join("critical.svg").display()
    );
    Ok(())
}
