//! `granhcs-gpu scan`: the paper's replica protocol over a grid of (e, φ, L/d) (docs/model.md §5, docs/output-contract.md):
//! R replicas per size on edmd, one line per finished replica in `DIR/replicas.jsonl` (resumed
//! when the command is run again), then `DIR/report.json`, `DIR/report.md`, `DIR/critical.svg`
//! and the table on stdout.

use super::outln;

pub mod progress;

use std::collections::HashMap;
use std::path::PathBuf;

use clap::ValueEnum;
use serde_json::json;

use crate::cli::args::{parse_list, DemArgs};
use crate::error::InputError;
use crate::protocol::engine::{EngineChoice, EngineKind};
use crate::ranges::{check_phi, check_restitution};
use crate::scan::bisect::{self, Tolerance};
use crate::scan::brackets::Replica;
use crate::scan::grid::{shard_of, work_list_points, Preset, Shard, MAX_RUNS};
use crate::scan::report::write_all;
use crate::scan::runner::{pending, read_existing, run_items, RunConfig, REPLICAS_FILE};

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
    /// TC model against inelastic collapse (rescaled time units d/√(T0/m)) [default: off; 1e-4
    /// when given without a value].
    #[arg(long, value_name = "TC", num_args = 0..=1, default_missing_value = "1e-4")]
    pub tc: Option<f64>,
    /// Output folder (created if missing; its parent must exist). Rerunning with the same
    /// arguments resumes from DIR/replicas.jsonl.
    #[arg(long)]
    pub out: PathBuf,
}

/// `--out`'s check, shared with `merge` (it lives in [`crate::cli::args`]).
pub use crate::cli::args::check_out_dir;

/// The engine of the scan from the flags, checked (dem options only with a dem engine, --tc
/// only with edmd); `first`: the scan's first point, for auto.
fn engine_from(
    args: &ScanArgs,
    first: Option<(f64, f64, f64)>,
) -> anyhow::Result<crate::engine::EngineSpec> {
    let edmd_only = if args.tc.is_some() {
        vec!["--tc"]
    } else {
        Vec::new()
    };
    let options = args.dem.options(edmd_only);
    let kind = match args.backend {
        EngineChoice::Auto => {
            let (e, phi, l) = first.unwrap_or((0.25, 0.05, 10.0));
            let scene = crate::protocol::Scene {
                e,
                phi,
                l_over_d: Some(l),
                ..Default::default()
            }
            .resolve()?;
            let choice = options.choose(scene.particles())?;
            outln!("{}", choice.reason);
            choice.engine
        }
        EngineChoice::Kind(k) => k,
    };
    options.check_apply(kind, false)?;
    let (spec, notes) = options.spec(kind)?;
    for line in notes {
        outln!("{line}");
    }
    Ok(spec)
}

/// A point to bisect: (e, φ, its initial ends, the steering modes `[vortex, cluster]`).
pub type BisectPoint = (f64, f64, (f64, f64), [bool; 2]);

/// Run `scan`.
pub fn run(args: ScanArgs) -> anyhow::Result<()> {
    let explicit_sizes = args.l_over_d.is_some();
    let preset = args.preset.map(|p| match p {
        PresetArg::PaperFig3 => Preset::PaperFig3,
        PresetArg::PaperFig4 => Preset::PaperFig4,
        PresetArg::PaperFigs => Preset::PaperFigs,
    });
    // The modes that steer a bisection at e: --modes, else the preset's figure, else both.
    let steering = |e: f64| match (args.modes, preset) {
        (Some(m), _) => m.steering(),
        (None, Some(p)) => p.steering(e),
        (None, None) => [true, true],
    };
    let points: Vec<(f64, f64, Vec<f64>)> = match preset {
        Some(p) => p.points(),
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
    if !(args.sample_every.is_finite() && args.sample_every > 0.0 && args.sample_every <= args.cpp)
    {
        return Err(InputError::new(
            "--sample-every",
            format!(
                "{} must be positive and at most --cpp {}",
                args.sample_every, args.cpp
            ),
        )
        .into());
    }
    for (name, given) in [
        ("--tolerance", args.tolerance.is_some()),
        ("--early-stop", args.early_stop.is_some()),
        ("--modes", args.modes.is_some()),
    ] {
        if given && !args.bisect {
            return Err(InputError::new(
                name,
                "applies to --bisect only (a full grid runs every size's R replicas)",
            )
            .into());
        }
    }
    let tolerance = Tolerance::parse(args.tolerance.as_deref().unwrap_or("1"))?;
    // Bisection ends per point: the two given sizes, the preset's ends, or theory's.
    let ends: Vec<BisectPoint> = if args.bisect {
        let mut v = Vec::new();
        for (e, phi, sizes) in &points {
            let end = if explicit_sizes {
                match sizes.as_slice() {
                    [a, b] if a < b => (*a, *b),
                    _ => {
                        return Err(InputError::new(
                            "--l-over-d",
                            "with --bisect give exactly two sizes, a stable one and a larger unstable one (e.g. 8,20), or leave it out for the theory's ends",
                        )
                        .into())
                    }
                }
            } else if args.preset.is_some() {
                (sizes[0], *sizes.last().unwrap_or(&sizes[0]))
            } else {
                bisect::theory_ends(*e, *phi)
            };
            v.push((*e, *phi, end, steering(*e)));
        }
        v
    } else {
        Vec::new()
    };
    let runs: u128 = if args.bisect {
        ends.iter()
            .map(|p| {
                bisect::full_grid_runs(p.2, tolerance, args.replicas) as u128
                    + (2 * bisect::MAX_EXPANSIONS * args.replicas) as u128
            })
            .sum()
    } else {
        points
            .iter()
            .map(|p| p.2.len() as u128 * args.replicas as u128)
            .sum()
    };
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
    // Every size must make a valid scene (N ≥ 2, L ≥ 3) before any run starts; with --bisect the
    // ends and the farthest expansions.
    let mut check_sizes: Vec<(f64, f64, f64)> = Vec::new();
    if args.bisect {
        for (e, phi, (lo, hi), _) in &ends {
            let far = hi * bisect::EXPANSION.powi(bisect::MAX_EXPANSIONS as i32);
            for l in [*lo, *hi, far] {
                check_sizes.push((*e, *phi, l));
            }
        }
    } else {
        for (e, phi, sizes) in &points {
            check_sizes.extend(sizes.iter().map(|&l| (*e, *phi, l)));
        }
    }
    for &(e, phi, l) in &check_sizes {
        crate::protocol::Scene {
            e,
            phi,
            l_over_d: Some(l),
            cpp: args.cpp,
            ..Default::default()
        }
        .resolve()?;
    }
    let engine = engine_from(&args, check_sizes.first().copied())?;
    let is_gpu = engine.kind() == EngineKind::DemGpu;
    std::fs::create_dir_all(&args.out).map_err(|e| {
        InputError::new(
            "--out",
            format!("cannot create '{}': {e}", args.out.display()),
        )
    })?;
    // One owner per folder: held until this function returns.
    let _lock = crate::scan::folder::claim(&args.out, "--out")?;
    let path = args.out.join(REPLICAS_FILE);
    // An empty file even for a shard with nothing to do (more shards than points), so that
    // `merge` takes every shard's folder.
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| InputError::new("--out", format!("cannot write '{}': {e}", path.display())))?;
    let existing = read_existing(&path)?;
    if let Some(m) = &existing.repaired {
        eprintln!("warning: {m}");
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        if is_gpu {
            args.replicas
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    });
    let early_stop = match args.early_stop.unwrap_or(EarlyStop::Auto) {
        EarlyStop::On => true,
        EarlyStop::Off => false,
        EarlyStop::Auto => !engine.kind().can_collapse(),
    };
    let mut cfg = RunConfig {
        cpp: args.cpp,
        sample_every: args.sample_every,
        engine,
        tc: args.tc,
        jobs,
        plan: json!({"kind": "grid", "replicas": args.replicas}),
        plans: Vec::new(),
    };
    check_folder(&args, &cfg, &points, &existing)?;
    if args.bisect {
        let mine: Vec<BisectPoint> = ends
            .iter()
            .enumerate()
            .filter(|(k, _)| k % shard.count == shard.index)
            .map(|(_, p)| *p)
            .collect();
        cfg.plans = mine
            .iter()
            .map(|(e, phi, (lo, hi), steer)| {
                (
                    *e,
                    *phi,
                    json!({
                        "kind": "bisect",
                        "replicas": args.replicas,
                        "lo": lo,
                        "hi": hi,
                        "tolerance": tolerance.text(),
                        "early_stop": early_stop,
                        "modes": bisect::steering_names(*steer),
                    }),
                )
            })
            .collect();
        let settings = bisect::Settings {
            replicas: args.replicas,
            tolerance,
            early_stop,
            chunk: jobs,
            seed: args.seed,
            min_size: bisect::MIN_SIZE,
            steering: [true, true],
        };
        outln!(
            "scan: bisecting {} of {} (e, phi) points in this shard ({}/{}), {} replicas per size, tolerance {}, early stop {}, on {} ({jobs} at once, {} cpp each)",
            mine.len(),
            ends.len(),
            shard.index,
            shard.count,
            args.replicas,
            tolerance.text(),
            if early_stop { "on" } else { "off" },
            cfg.engine.kind().name(),
            args.cpp
        );
        let mut round = 0;
        loop {
            let lines = read_existing(&path)?.lines;
            let todo = bisect_pending(&mine, &settings, &lines);
            if todo.is_empty() {
                break;
            }
            round += 1;
            eprintln!("scan: round {round}: {} replicas to run", todo.len());
            run_with_progress(&todo, &cfg, &path, Some(round))?;
        }
    } else {
        let items = shard_of(work_list_points(&points, args.replicas, args.seed), shard);
        let todo = pending(&items, &existing.lines);
        outln!(
            "scan: {} replica runs in this shard ({}/{}), {} already done, {} to run on {} ({jobs} at once, {} cpp each)",
            items.len(),
            shard.index,
            shard.count,
            items.len() - todo.len(),
            todo.len(),
            cfg.engine.kind().name(),
            args.cpp
        );
        run_with_progress(&todo, &cfg, &path, None)?;
    }
    let all = read_existing(&path)?;
    let table = write_all(&args.out, &all.lines)?;
    crate::cli::write_stdout(&table)?;
    let mut files = vec![path.clone()];
    files.extend(crate::cli::wrote::report_files(&args.out));
    crate::cli::wrote::say_wrote(&files);
    Ok(())
}

/// [`run_items`] with the progress of [`progress::ScanProgress`] (a bar with an ETA on a
/// terminal, a plain line per replica otherwise), each replica weighed by its N; the bar is
/// cleared before this returns. `round`: the bisection round (its ETA is the round's).
fn run_with_progress(
    todo: &[crate::scan::grid::WorkItem],
    cfg: &RunConfig,
    path: &std::path::Path,
    round: Option<usize>,
) -> anyhow::Result<()> {
    let particles = |w: &crate::scan::grid::WorkItem| {
        crate::protocol::Scene {
            e: w.e,
            phi: w.phi,
            l_over_d: Some(w.l_over_d),
            ..Default::default()
        }
        .resolve()
        .map_or(1.0, |s| s.particles() as f64)
    };
    let mut progress = progress::ScanProgress::new(todo, particles);
    if let Some(r) = round {
        progress = progress.in_round(r);
    }
    let result = run_items(todo, cfg, path, &|item| progress.replica_done(item));
    progress.finish();
    Ok(result?)
}

/// The smallest L/d (on the bisection's 0.01 d grid, from 3 d up) that makes a valid scene at
/// (e, φ): N is rounded from L/d and L recomputed, which can fall below the 3 d edmd needs.
pub fn smallest_size(e: f64, phi: f64) -> f64 {
    (300..3000)
        .map(|h| h as f64 / 100.0)
        .find(|&l| {
            crate::protocol::Scene {
                e,
                phi,
                l_over_d: Some(l),
                ..Default::default()
            }
            .resolve()
            .is_ok()
        })
        .unwrap_or(30.0)
}

/// The replicas every point of `mine` needs next (empty: all bisections finished).
pub fn bisect_pending(
    mine: &[BisectPoint],
    settings: &bisect::Settings,
    lines: &[serde_json::Value],
) -> Vec<crate::scan::grid::WorkItem> {
    let mut todo = Vec::new();
    for &(e, phi, end, steering) in mine {
        let mut done: HashMap<u64, HashMap<usize, bisect::Outcome>> = HashMap::new();
        for v in lines {
            let Ok(r) = Replica::from_json(v) else {
                continue;
            };
            if r.e != e || r.phi != phi {
                continue;
            }
            done.entry(r.l_over_d.to_bits()).or_default().insert(
                r.replica,
                bisect::Outcome {
                    reached: r.reached(),
                    vortex: r.vortex == Some(true),
                    cluster: r.cluster == Some(true),
                },
            );
        }
        let s = bisect::Settings {
            min_size: smallest_size(e, phi),
            steering,
            ..*settings
        };
        if let bisect::Step::Pending(items) = bisect::replay(e, phi, end, &s, &done) {
            todo.extend(items);
        }
    }
    todo
}

/// Resume only what this call would have run itself: refuse (one line naming the option) lines
/// or a stored plan from another engine, seed, run length, sampling or model, store the plan
/// on first use, and report lines that repeat a replica with another verdict or lie outside this
/// call's (e, φ) points.
fn check_folder(
    args: &ScanArgs,
    cfg: &RunConfig,
    points: &[(f64, f64, Vec<f64>)],
    existing: &crate::scan::runner::Existing,
) -> Result<(), InputError> {
    let mut plan = serde_json::Map::new();
    let dem = cfg.engine.dem_settings();
    plan.insert("engine".into(), json!(cfg.engine.kind().name()));
    plan.insert("cpp".into(), json!(cfg.cpp));
    plan.insert("sample_every".into(), json!(cfg.sample_every));
    plan.insert("seed".into(), json!(args.seed));
    plan.insert("tc".into(), json!(args.tc));
    plan.insert("softness".into(), json!(dem.map(|d| d.softness)));
    plan.insert(
        "steps_per_contact".into(),
        json!(dem.map(|d| d.steps_per_contact)),
    );
    plan.insert("precision".into(), json!(dem.map(|d| d.precision.name())));
    plan.insert(
        "max_neighbours".into(),
        json!(dem.and_then(|d| d.max_neighbours)),
    );
    crate::scan::folder::check_and_store(&args.out, &plan, &existing.lines)?;
    for c in &existing.conflicts {
        eprintln!("warning: {c}");
    }
    let outside: Vec<&serde_json::Value> = existing
        .lines
        .iter()
        .filter(|v| {
            !points
                .iter()
                .any(|p| v["e"].as_f64() == Some(p.0) && v["phi"].as_f64() == Some(p.1))
        })
        .collect();
    if let Some(v) = outside.first() {
        eprintln!(
            "warning: {} of {}'s {} replicas are at (e, phi) points outside this call's grid (e.g. e = {}, phi = {}): the report includes them",
            outside.len(),
            args.out.display(),
            existing.lines.len(),
            v["e"],
            v["phi"]
        );
    }
    Ok(())
}
