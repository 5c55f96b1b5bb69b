//! A whole scan, as `scan` (and a binding) runs it: [`run_scan`] checks the [`ScanOptions`], owns
//! the folder, stores and checks its plan, runs the grid or the bisection's rounds (each round's
//! replicas follow from the lines finished before it, [`bisect_pending`]) and writes the report;
//! what a user should see while it runs goes through [`Progress`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::bisect::{self, Tolerance};
use super::brackets::Replica;
use super::grid::{shard_of, work_list_points, Preset, Shard, WorkItem, MAX_RUNS};
use super::line::{json_number, Plan, StoredLine};
use super::plan::{PlanPoint, ScanPlan};
use super::report::{self, Report};
use super::runner::{pending, read_existing, run_items, Existing, RunConfig, REPLICAS_FILE};
use super::ScanError;
use crate::engine::{admission, EngineOptions, EngineSpec};
use crate::error::InputError;
use crate::protocol::engine::{EngineChoice, EngineKind};
use crate::protocol::Scene;
use crate::ranges::{check_phi, check_restitution, positive};

/// The sizes of a grid when none are given (d).
pub const DEFAULT_SIZES: [f64; 6] = [10.0, 12.0, 14.0, 16.0, 18.0, 20.0];

/// What a scan is asked to do (the flags of `scan`, parsed; docs/scan.md).
#[derive(Debug, Clone)]
pub struct ScanOptions {
    /// Restitution coefficients (unused with a preset).
    pub e: Vec<f64>,
    /// Solids fractions (unused with a preset).
    pub phi: Vec<f64>,
    /// Box sizes: the grid, or a bisection's two ends; `None`: [`DEFAULT_SIZES`], or with
    /// `bisect` the theory's ends.
    pub l_over_d: Option<Vec<f64>>,
    /// The paper's points instead of `e`, `phi`, `l_over_d`.
    pub preset: Option<Preset>,
    /// Replicas R per size.
    pub replicas: usize,
    /// The engine, or auto.
    pub backend: EngineChoice,
    /// The engine options (dem settings, device, the edmd-only options given).
    pub engine: EngineOptions,
    /// Bisect in L/d instead of a full grid.
    pub bisect: bool,
    /// Bisection: the bracket width to stop at (`None`: 1 d).
    pub tolerance: Option<Tolerance>,
    /// Bisection: the steering modes `[vortex, cluster]` (`None`: the preset's, else both).
    pub modes: Option<[bool; 2]>,
    /// Bisection: stop a size at its first unstable replica (`None`: auto, on where no replica
    /// can collapse).
    pub early_stop: Option<bool>,
    /// The scan seed.
    pub seed: u64,
    /// cpp per replica after the melt.
    pub cpp: f64,
    /// cpp between spectrum samples.
    pub sample_every: f64,
    /// This process's shard.
    pub shard: Shard,
    /// Replicas run at once (`None`: the cores; R on dem-gpu).
    pub jobs: Option<usize>,
    /// edmd's TC model time.
    pub tc: Option<f64>,
    /// edmd's shear hold (`--hold-shear K2`; `None`: off), part of the protocol.
    pub hold_shear: Option<u32>,
    /// `--no-time-limit`: the admission says a prediction beyond its bound instead of refusing.
    pub no_time_limit: bool,
    /// The scan folder.
    pub out: PathBuf,
    /// Resume `out` with more sizes or more replicas than its plan (issue 24 item 9; anything
    /// else that differs is refused with or without it).
    pub extend: bool,
    /// Store each replica's shell spectra in its line (`spectra`: what `detect` re-judges). Not
    /// part of the protocol: a replica is the same run with or without it.
    pub keep_spectra: bool,
}

/// What a finished scan hands back.
#[derive(Debug, Clone)]
pub struct ScanOutcome {
    /// report.json as written.
    pub report: Report,
    /// report.md as written (what `scan` prints).
    pub markdown: String,
    /// The files written, replicas.jsonl first.
    pub files: Vec<PathBuf>,
}

/// What a scan tells its user while it runs. The CLI prints status lines on stdout, notices on
/// stderr, and draws a bar or plain lines for the replicas.
pub trait Progress: Sync {
    /// A status line (the engine chosen, what runs).
    fn status(&self, line: &str);
    /// A line beside the results: a warning (with its `warning: `), a bisection round.
    fn notice(&self, line: &str);
    /// `todo` is about to run; `round`: the bisection round (its ETA is the round's).
    fn start(&self, todo: &[WorkItem], round: Option<usize>);
    /// One replica's line was written.
    fn replica_done(&self, item: &WorkItem);
    /// The replicas of the last `start` have ended (also after a failure).
    fn finish(&self);
}

/// A point to bisect: (e, φ, its initial ends, the steering modes `[vortex, cluster]`).
pub type BisectPoint = (f64, f64, (f64, f64), [bool; 2]);

/// The engine of the scan, checked (dem options only with a dem engine, --tc only with edmd);
/// `first`: the scan's first point, for auto.
fn engine_of(
    options: &ScanOptions,
    first: Option<(f64, f64, f64)>,
    progress: &dyn Progress,
) -> Result<EngineSpec, InputError> {
    let engine = &options.engine;
    let kind = match options.backend {
        EngineChoice::Auto => {
            let (e, phi, l) = first.unwrap_or((0.25, 0.05, 10.0));
            let scene = Scene {
                e,
                phi,
                l_over_d: Some(l),
                ..Default::default()
            }
            .resolve()?;
            let choice = engine.choose(scene.particles())?;
            progress.status(&choice.reason);
            choice.engine
        }
        EngineChoice::Kind(k) => k,
    };
    engine.check_apply(kind, false)?;
    let (spec, notes) = engine.spec(kind)?;
    for line in notes {
        progress.status(&line);
    }
    Ok(spec)
}

/// The options with each list value once (first occurrences, in order): `--e 0.25,0.25` would
/// run every replica twice and write each line twice. A repeat is said in one note per list.
fn distinct_values(options: &ScanOptions, progress: &dyn Progress) -> ScanOptions {
    let once = |option: &str, values: &[f64]| -> Vec<f64> {
        let mut kept: Vec<f64> = Vec::with_capacity(values.len());
        for &v in values {
            if !kept.contains(&v) {
                kept.push(v);
            }
        }
        if kept.len() < values.len() {
            progress.notice(&format!(
                "note: {option} repeats {} value(s); each value runs once",
                values.len() - kept.len()
            ));
        }
        kept
    };
    let mut distinct = options.clone();
    distinct.e = once("--e", &options.e);
    distinct.phi = once("--phi", &options.phi);
    distinct.l_over_d = options.l_over_d.as_deref().map(|l| once("--l-over-d", l));
    distinct
}

/// The points of the options: `(e, φ, sizes)`, checked.
fn points_of(
    options: &ScanOptions,
    progress: &dyn Progress,
) -> Result<Vec<(f64, f64, Vec<f64>)>, InputError> {
    if let Some(p) = options.preset {
        return Ok(p.points());
    }
    check_restitution("--e", &options.e)?;
    for w in check_phi("--phi", &options.phi)? {
        progress.notice(&w);
    }
    let sizes = options
        .l_over_d
        .clone()
        .unwrap_or_else(|| DEFAULT_SIZES.to_vec());
    if let Some(&l) = sizes.iter().find(|&&l| l < 3.0) {
        return Err(InputError::new(
            "--l-over-d",
            format!("{l} is below the 3 diameters edmd needs"),
        ));
    }
    Ok(options
        .e
        .iter()
        .flat_map(|&e| options.phi.iter().map(move |&phi| (e, phi)))
        .map(|(e, phi)| (e, phi, sizes.clone()))
        .collect())
}

/// The checks of the run options that need no folder.
fn check_numbers(options: &ScanOptions) -> Result<(), InputError> {
    if options.replicas == 0 {
        return Err(InputError::new("--replicas", "must be at least 1"));
    }
    positive("--cpp", options.cpp)?;
    if let Some(tc) = options.tc {
        positive("--tc", tc)?;
    }
    if options.jobs == Some(0) {
        return Err(InputError::new("--jobs", "must be at least 1"));
    }
    let every = options.sample_every;
    if !(every.is_finite() && every > 0.0 && every <= options.cpp) {
        return Err(InputError::new(
            "--sample-every",
            format!("{every} must be positive and at most --cpp {}", options.cpp),
        ));
    }
    for (name, given) in [
        ("--tolerance", options.tolerance.is_some()),
        ("--early-stop", options.early_stop.is_some()),
        ("--modes", options.modes.is_some()),
    ] {
        if given && !options.bisect {
            return Err(InputError::new(
                name,
                "applies to --bisect only (a full grid runs every size's R replicas)",
            ));
        }
    }
    Ok(())
}

/// Run a scan: every replica of the options' grid (or bisection) not yet in `out`'s
/// replicas.jsonl, then the report rebuilt from all the folder's lines.
pub fn run_scan(options: &ScanOptions, progress: &dyn Progress) -> Result<ScanOutcome, ScanError> {
    let options = &distinct_values(options, progress);
    let points = points_of(options, progress)?;
    check_numbers(options)?;
    let tolerance = options.tolerance.unwrap_or(Tolerance::Absolute(1.0));
    // The modes that steer a bisection at e: `modes`, else the preset's figure, else both.
    let steering = |e: f64| match (options.modes, options.preset) {
        (Some(m), _) => m,
        (None, Some(p)) => p.steering(e),
        (None, None) => [true, true],
    };
    // Bisection ends per point: the two given sizes, the preset's ends, or theory's.
    let ends: Vec<BisectPoint> = if options.bisect {
        let mut v = Vec::new();
        for (e, phi, sizes) in &points {
            let end = if options.l_over_d.is_some() && options.preset.is_none() {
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
            } else if options.preset.is_some() {
                (sizes[0], *sizes.last().unwrap_or(&sizes[0]))
            } else {
                bisect::theory_ends(*e, *phi, steering(*e))
            };
            v.push((*e, *phi, end, steering(*e)));
        }
        v
    } else {
        Vec::new()
    };
    let replicas = options.replicas;
    let runs: u128 = if options.bisect {
        ends.iter()
            .map(|p| {
                bisect::full_grid_runs(p.2, tolerance, replicas) as u128
                    + (2 * bisect::MAX_EXPANSIONS * replicas) as u128
            })
            .sum()
    } else {
        points
            .iter()
            .map(|p| p.2.len() as u128 * replicas as u128)
            .sum()
    };
    if runs > MAX_RUNS as u128 {
        return Err(InputError::new(
            "--replicas",
            format!("the grid has {runs} replica runs, above the limit of {MAX_RUNS}: fewer e, phi, L/d or replicas"),
        )
        .into());
    }
    let shard = options.shard;
    let out = &options.out;
    crate::folder::check_parent("--out", out)?;
    // Every size must make a valid scene (N ≥ 2, L ≥ 3) before any run starts; with a bisection
    // the ends and the farthest expansions.
    let mut check_sizes: Vec<(f64, f64, f64)> = Vec::new();
    if options.bisect {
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
    let mut scenes = Vec::with_capacity(check_sizes.len());
    for &(e, phi, l) in &check_sizes {
        scenes.push(
            Scene {
                e,
                phi,
                l_over_d: Some(l),
                cpp: options.cpp,
                sample_every: options.sample_every,
                hold_shear: options.hold_shear,
                ..Default::default()
            }
            .resolve()?,
        );
    }
    let engine = engine_of(options, check_sizes.first().copied(), progress)?;
    let is_gpu = engine.kind() == EngineKind::DemGpu;
    let jobs = options.jobs.unwrap_or_else(|| {
        if is_gpu {
            replicas
        } else {
            crate::machine::cores()
        }
    });
    // More threads than replica runs wait for nothing, and far more than the cores only thrash
    // (`--jobs 2000` for 2 replicas took 49 s instead of 0.5 s): at most the runs, and on the
    // CPU at most 4 per core. dem-gpu's jobs are its batch, held by one device thread.
    let cap = if is_gpu {
        runs
    } else {
        runs.min(4 * crate::machine::cores() as u128)
    }
    .max(1) as usize;
    let jobs = if jobs > cap {
        if options.jobs.is_some() {
            progress.notice(&format!(
                "note: --jobs {jobs} is more than this scan can use; running {cap} at once (at most the replica runs{})",
                if is_gpu { "" } else { " and 4 per CPU core" }
            ));
        }
        cap
    } else {
        jobs
    };
    // The one admission, before the folder is claimed or any state allocated: every size (a
    // bisection's ends and farthest expansions) with all its replicas, `jobs` at once.
    let admitted = admission::admit(
        &admission::Request {
            options: &options.engine,
            works: scenes
                .iter()
                .map(|scene| admission::Work {
                    kind: engine.kind(),
                    n: scene.particles(),
                    box_length: crate::state::box_length_for(scene.particles(), scene.phi),
                    engine_cpp: scene.melt_cpp + scene.cpp,
                    melt_cpp: scene.melt_cpp,
                    runs: replicas,
                    placed: scene.phi <= crate::state::PHI_RANDOM_PLACEMENT_MAX,
                })
                .collect(),
            at_once: jobs,
            held: None,
            size_option: "--l-over-d",
            cpp_option: "--cpp",
            no_time_limit: options.no_time_limit,
        },
        crate::machine::mem_available_bytes(),
    )?;
    progress.status(&admitted.note);
    // One owner per folder: held until this function returns.
    // A scan resumes its own folder and writes into no other command's.
    let claim = crate::folder::claim(
        out,
        crate::folder::Kind::Scan,
        "--out",
        crate::folder::Replace::RefuseNoForce,
    )?;
    if let Some(note) = claim.note() {
        progress.notice(&note);
    }
    let path = out.join(REPLICAS_FILE);
    // An empty file even for a shard with nothing to do (more shards than points), so that
    // `merge` takes every shard's folder.
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| InputError::new("--out", format!("cannot write '{}': {e}", path.display())))?;
    let existing = read_existing(&path)?;
    if let Some(m) = &existing.repaired {
        progress.notice(&format!("warning: {m}"));
    }
    let early_stop = options
        .early_stop
        .unwrap_or_else(|| !engine.kind().can_collapse());
    // Every point's plan (all shards'), as its lines state it and scan.json's layout holds it.
    let layout: Vec<PlanPoint> = if options.bisect {
        ends.iter()
            .map(|(e, phi, (lo, hi), steer)| PlanPoint {
                e: *e,
                phi: *phi,
                sizes: None,
                plan: Plan::Bisect {
                    replicas,
                    lo: *lo,
                    hi: *hi,
                    tolerance: tolerance.text(),
                    early_stop,
                    modes: Some(bisect::steering_modes(*steer)),
                },
            })
            .collect()
    } else {
        points
            .iter()
            .map(|(e, phi, sizes)| {
                let mut sizes = sizes.clone();
                sizes.sort_by(f64::total_cmp);
                PlanPoint {
                    e: *e,
                    phi: *phi,
                    sizes: Some(sizes),
                    plan: Plan::Grid { replicas },
                }
            })
            .collect()
    };
    let mut cfg = RunConfig {
        cpp: options.cpp,
        sample_every: options.sample_every,
        engine,
        tc: options.tc,
        hold_shear: options.hold_shear,
        jobs,
        plan: Plan::Grid { replicas },
        plans: Vec::new(),
        scan_seed: options.seed,
        protocol: String::new(),
        keep_spectra: options.keep_spectra,
    };
    let plan = plan_of(options, &cfg, &layout);
    cfg.protocol = plan.protocol.clone().unwrap_or_default();
    check_folder(options, &plan, &points, &existing, progress)?;
    if options.bisect {
        let mine: Vec<BisectPoint> = ends
            .iter()
            .enumerate()
            .filter(|(k, _)| k % shard.count == shard.index)
            .map(|(_, p)| *p)
            .collect();
        cfg.plans = layout
            .iter()
            .enumerate()
            .filter(|(k, _)| k % shard.count == shard.index)
            .map(|(_, p)| (p.e, p.phi, p.plan.clone()))
            .collect();
        let settings = bisect::Settings {
            replicas,
            tolerance,
            early_stop,
            chunk: jobs,
            seed: options.seed,
            min_size: bisect::MIN_SIZE,
            steering: [true, true],
        };
        progress.status(&format!(
            "scan: bisecting {} of {} (e, phi) points in this shard ({}/{}), {} replicas per size, tolerance {}, early stop {}, on {} ({jobs} at once, {} cpp each)",
            mine.len(),
            ends.len(),
            shard.index,
            shard.count,
            replicas,
            tolerance.text(),
            if early_stop { "on" } else { "off" },
            cfg.engine.kind().name(),
            options.cpp
        ));
        let mut round = 0;
        loop {
            let lines = read_existing(&path)?.lines;
            let todo = bisect_pending(&mine, &settings, &lines);
            if todo.is_empty() {
                break;
            }
            round += 1;
            progress.notice(&format!(
                "scan: round {round}: {} replicas to run",
                todo.len()
            ));
            run_reporting(&todo, &cfg, &path, Some(round), progress)?;
        }
    } else {
        let items = shard_of(work_list_points(&points, replicas, options.seed), shard);
        let todo = pending(&items, &existing.lines);
        progress.status(&format!(
            "scan: {} replica runs in this shard ({}/{}), {} already done, {} to run on {} ({jobs} at once, {} cpp each)",
            items.len(),
            shard.index,
            shard.count,
            items.len() - todo.len(),
            todo.len(),
            cfg.engine.kind().name(),
            options.cpp
        ));
        run_reporting(&todo, &cfg, &path, None, progress)?;
    }
    let all = read_existing(&path)?;
    let written = report::write_all(out, &all.lines, &layout)?;
    let mut files = vec![path];
    files.extend(written.files);
    Ok(ScanOutcome {
        report: written.report,
        markdown: written.markdown,
        files,
    })
}

/// [`run_items`] between the progress' `start` and `finish`.
fn run_reporting(
    todo: &[WorkItem],
    cfg: &RunConfig,
    path: &Path,
    round: Option<usize>,
    progress: &dyn Progress,
) -> Result<(), ScanError> {
    progress.start(todo, round);
    let result = run_items(todo, cfg, path, &|item| progress.replica_done(item));
    progress.finish();
    result
}

/// The smallest L/d (on the bisection's 0.01 d grid, from 3 d up) that makes a valid scene at
/// (e, φ): N is rounded from L/d and L recomputed, which can fall below the 3 d edmd needs.
pub fn smallest_size(e: f64, phi: f64) -> f64 {
    (300..3000)
        .map(|h| h as f64 / 100.0)
        .find(|&l| {
            Scene {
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
    lines: &[StoredLine],
) -> Vec<WorkItem> {
    let mut todo = Vec::new();
    for &(e, phi, end, steering) in mine {
        let mut done: HashMap<u64, HashMap<usize, bisect::Outcome>> = HashMap::new();
        for v in lines.iter().filter(|v| v.at(e, phi)) {
            let r = Replica::of(v);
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

/// The plan of a scan: the engine and every option that changes a replica's result, its
/// protocol digest, and its `layout` (every point's sizes and plan).
pub fn plan_of(options: &ScanOptions, cfg: &RunConfig, layout: &[PlanPoint]) -> ScanPlan {
    let dem = cfg.engine.dem_settings();
    let mut plan = ScanPlan {
        engine: Some(cfg.engine.kind().name().to_string()),
        cpp: Some(cfg.cpp),
        sample_every: Some(cfg.sample_every),
        seed: Some(options.seed),
        tc: Some(options.tc),
        softness: Some(dem.map(|d| d.softness)),
        steps_per_contact: Some(dem.map(|d| d.steps_per_contact)),
        precision: Some(dem.map(|d| d.precision.name().to_string())),
        max_neighbours: Some(dem.and_then(|d| d.max_neighbours)),
        hold_shear: options.hold_shear,
        protocol: None,
        points: Some(layout.to_vec()),
    };
    plan.protocol = plan.protocol_digest();
    plan
}

/// Resume only what this call would have run itself: refuse (one line naming the option) lines
/// or a stored plan from another engine, seed, run length, sampling or model, or another layout
/// that is not an `--extend`ed one, store the plan on first use (or extended), and report lines
/// that repeat a replica with another verdict or lie outside this call's (e, φ) points.
fn check_folder(
    options: &ScanOptions,
    plan: &ScanPlan,
    points: &[(f64, f64, Vec<f64>)],
    existing: &Existing,
    progress: &dyn Progress,
) -> Result<(), ScanError> {
    super::folder::check_and_store(&options.out, plan, &existing.lines, options.extend)?;
    for c in &existing.conflicts {
        progress.notice(&format!("warning: {c}"));
    }
    let outside: Vec<&StoredLine> = existing
        .lines
        .iter()
        .filter(|v| !points.iter().any(|p| v.at(p.0, p.1)))
        .collect();
    if let Some(v) = outside.first() {
        progress.notice(&format!(
            "warning: {} of {}'s {} replicas are at (e, phi) points outside this call's grid (e.g. e = {}, phi = {}): the report includes them",
            outside.len(),
            options.out.display(),
            existing.lines.len(),
            json_number(v.e),
            json_number(v.phi)
        ));
    }
    Ok(())
}
