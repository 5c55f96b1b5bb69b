//! `granhcs-gpu run`: one simulation of a scene (TOML and/or flags) on the chosen engine, with
//! `result.json`, `timeseries.csv` and a verdict in plain words (docs/output-contract.md).

mod restart;

use super::outln;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::ValueEnum;

use crate::cli::args::{fixed, AdmissionArgs, DemArgs, HoldArgs, SeedArgs, TcArgs};
use crate::engine::{admission, run_replicas_streaming, EngineOptions};
use crate::error::InputError;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::{EngineChoice, EngineKind};
use crate::protocol::observers::{DumpObserver, PicturesObserver, SpectraObserver};
use crate::protocol::output::{verdict, ReplicaLine, RunResult};
use crate::protocol::{Observer, Progress, Scene};

/// Event queue choice (a developer knob; both give the same collisions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum QueueArg {
    /// Binary heap with lazy invalidation.
    Heap,
    /// Calendar (bucket) queue: O(1) per event.
    Calendar,
}

/// Options of `run`. Flags override the scene file; the scene file overrides the defaults
/// (e = 0.4, φ = 0.05, N = 2096, 400 cpp: the paper's Fig. 1 system).
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// Scene file (TOML, keys as in result.json's `scene`).
    pub scene: Option<PathBuf>,
    /// Engine.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: EngineChoice,
    /// Normal restitution coefficient e in (0, 1] [default: 0.4].
    #[arg(long)]
    pub e: Option<f64>,
    /// Solids fraction φ in (0, 0.494) [default: 0.05].
    #[arg(long)]
    pub phi: Option<f64>,
    /// Number of spheres [default: 2096].
    #[arg(long, conflicts_with = "l_over_d")]
    pub n: Option<usize>,
    /// Box side L/d (N is rounded from it, L recomputed so that φ is exact).
    #[arg(long)]
    pub l_over_d: Option<f64>,
    /// Collisions per particle after the melt at which the run ends (from a dump of ours: on
    /// the dump's continued count) [default: 400].
    #[arg(long)]
    pub cpp: Option<f64>,
    /// Collisions per particle between samples [default: 10].
    #[arg(long)]
    pub sample_every: Option<f64>,
    /// `--seed`, shared by run and bench.
    #[command(flatten)]
    pub initial: SeedArgs,
    /// Output folder for result.json and timeseries.csv (created if missing; nothing is written
    /// without it). A folder with another run's or command's results is refused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace --out whole when it holds another run's or command's results.
    #[arg(long)]
    pub force: bool,
    /// Start from this extended-XYZ dump instead of a fresh state (no melt). A dump of ours
    /// continues its run: e, the engine and its options, the seed and the TC model are taken
    /// from it, and the cpp count and time go on from its cpp (so --cpp is where the continued
    /// run ends); a flag that contradicts it is refused.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// With --from: run with the flags (and scene-file keys) given where they contradict the
    /// dump's values, instead of refusing them.
    #[arg(long)]
    pub override_dump: bool,
    /// Write an extended-XYZ dump every C collisions per particle (needs --out).
    #[arg(long, value_name = "C")]
    pub dump_every: Option<f64>,
    /// Draw the paper's Figs. 1–2 of the final state (needs --out).
    #[arg(long)]
    pub pictures: bool,
    /// `--tc` (edmd's TC model), shared by run, scan and bench.
    #[command(flatten)]
    pub collapse: TcArgs,
    /// `--hold-shear` (edmd's shear hold), shared by run and scan.
    #[command(flatten)]
    pub hold: HoldArgs,
    /// Skip the spectra and the instability detector (a Haff-law run).
    #[arg(long)]
    pub no_spectra: bool,
    /// Elastic melt before dissipation, in collisions per particle [default: 10].
    #[arg(long)]
    pub melt_cpp: Option<f64>,
    /// edmd's event queue [default: calendar].
    #[arg(long, value_enum)]
    pub queue: Option<QueueArg>,
    /// The dem and device options (`--softness`, `--steps-per-contact`, `--precision`,
    /// `--adapter`, `--max-neighbours`).
    #[command(flatten)]
    pub dem: DemArgs,
    /// Independent replicas with seeds SEED, SEED+1, …: DIR/replica-000/… and DIR/replicas.jsonl
    /// (dem-gpu advances them in one batch; edmd and dem-cpu run them one after another)
    /// [default: 1].
    #[arg(long, value_name = "B")]
    pub replicas: Option<usize>,
    /// `--no-time-limit`, shared by run, scan and bench.
    #[command(flatten)]
    pub admission: AdmissionArgs,
}

/// The engine options of `run` as the engine layer takes them.
fn engine_options(args: &RunArgs) -> EngineOptions {
    let edmd_only = [
        ("--tc", args.collapse.tc.is_some()),
        ("--queue", args.queue.is_some()),
        ("--hold-shear", args.hold.hold_shear.is_some()),
    ];
    args.dem
        .options(edmd_only.iter().filter(|o| o.1).map(|o| o.0).collect())
}

/// Refuse what no engine could accept (replicas without a folder, or from one dump).
fn check_replicas(args: &RunArgs) -> Result<(), InputError> {
    // --force replaces the --out folder; without one it would be accepted and mean nothing.
    if args.force && args.out.is_none() {
        return Err(InputError::new(
            "--force",
            "replaces the --out folder whole, and no --out was given: drop --force or give --out DIR",
        ));
    }
    if args.replicas == Some(0) {
        return Err(InputError::new("--replicas", "must be at least 1"));
    }
    if args.replicas.unwrap_or(1) > 1 {
        if args.out.is_none() {
            return Err(InputError::new(
                "--replicas",
                "needs --out DIR for DIR/replica-000/… and DIR/replicas.jsonl",
            ));
        }
        if args.from.is_some() {
            return Err(InputError::new(
                "--replicas",
                "with --from every replica would start from the same state: give one seed each instead",
            ));
        }
    }
    Ok(())
}

/// Refuse samples the run cannot take: none after the one at its start (`--sample-every` above
/// the run's length, whether given or the default 10 above a short `--cpp`; `scan` refuses the
/// same). A run from a dump is as long as from the dump's cpp to --cpp. (Samples finer than one
/// collision are refused by `Scene::resolve`, for run and scan alike.)
fn check_sampling(args: &RunArgs, scene: &Scene) -> Result<(), InputError> {
    let length = scene.cpp - scene.origin.cpp;
    if scene.sample_every > length {
        let run = if scene.origin.is_fresh() {
            format!("--cpp {}", scene.cpp)
        } else {
            format!(
                "the {length} cpp from the dump's cpp {} to --cpp {}",
                scene.origin.cpp, scene.cpp
            )
        };
        let start = scene.origin.cpp;
        return Err(if args.sample_every.is_some() {
            InputError::new(
                "--sample-every",
                format!(
                    "{} is above {run}: the only sample would be the one at cpp {start}, and a verdict needs more; use --sample-every {length} or less",
                    scene.sample_every
                ),
            )
        } else {
            InputError::new(
                "--cpp",
                format!(
                    "{run} is shorter than one sample interval (--sample-every {}, the default or the scene's): the only sample would be the one at cpp {start}, and a verdict needs more; give --sample-every {length} or less, or a longer --cpp",
                    scene.sample_every
                ),
            )
        });
    }
    Ok(())
}

/// The seeds of `replicas` replicas (seed, seed + 1, …), refused naming `--seed` where they
/// would wrap past 2⁶⁴ − 1 to 0 (and repeat another run's seeds).
fn replica_seeds(seed: u64, replicas: usize) -> Result<Vec<u64>, InputError> {
    (0..replicas as u64)
        .map(|r| {
            seed.checked_add(r).ok_or_else(|| {
                InputError::new(
                    "--seed",
                    format!(
                        "{seed} + {} replicas passes 2^64 - 1 (the seeds would wrap to 0): use --seed {} or less",
                        replicas,
                        u64::MAX - (replicas as u64 - 1)
                    ),
                )
            })
        })
        .collect()
}

/// The scene from the file (if any) with the flags applied, resolved and checked.
pub fn scene_from_args(args: &RunArgs) -> Result<Scene, InputError> {
    let mut scene = match &args.scene {
        Some(path) => {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| InputError::new(&name, format!("cannot read the scene file: {e}")))?;
            Scene::from_toml(&text, &name)?
        }
        None => Scene::default(),
    };
    if let Some(v) = args.e {
        scene.e = v;
    }
    if let Some(v) = args.phi {
        scene.phi = v;
    }
    if let Some(v) = args.n {
        scene.n = Some(v);
        scene.l_over_d = None;
    }
    if let Some(v) = args.l_over_d {
        scene.l_over_d = Some(v);
        scene.n = None;
    }
    if let Some(v) = args.cpp {
        scene.cpp = v;
    }
    if let Some(v) = args.sample_every {
        scene.sample_every = v;
    }
    if let Some(v) = args.initial.seed {
        scene.seed = v;
    }
    if let Some(v) = args.collapse.tc {
        scene.tc = Some(v);
    }
    if let Some(k2) = args.hold.hold_shear {
        scene.hold_shear = Some(k2);
    }
    if args.no_spectra {
        scene.spectra = false;
    }
    if let Some(v) = args.melt_cpp {
        scene.melt_cpp = v;
    }
    if let Some(q) = args.queue {
        scene.queue = restart::queue_kind(q);
    }
    if let Some(v) = args.dump_every {
        scene.dump_every = Some(v);
    }
    if args.pictures {
        scene.pictures = true;
    }
    if let Some(p) = &args.from {
        scene.from = Some(p.clone());
    }
    if args.override_dump && scene.from.is_none() {
        return Err(InputError::new(
            "--override-dump",
            "applies only with --from DUMP (it lets flags win over the dump's values)",
        ));
    }
    let needs_out = scene.dump_every.is_some() || scene.pictures;
    if needs_out && args.out.is_none() {
        return Err(InputError::new(
            if scene.pictures {
                "--pictures"
            } else {
                "--dump-every"
            },
            "needs --out DIR to write into",
        ));
    }
    scene.resolve()
}

/// The observers the scene asks for (nothing it does not ask for is computed); the dumps carry
/// the run (`kind`, `dem`) so that `run --from` continues it.
fn observers_for(
    scene: &Scene,
    out: Option<&Path>,
    kind: EngineKind,
    dem: &DemSettings,
) -> Vec<Box<dyn Observer>> {
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    if scene.spectra {
        observers.push(Box::new(SpectraObserver::new()));
    }
    if let (Some(every), Some(out)) = (scene.dump_every, out) {
        let keys = restart::dump_keys(scene, kind, dem);
        observers.push(Box::new(DumpObserver::new(out.to_path_buf(), every, keys)));
    }
    if let (true, Some(out)) = (scene.pictures, out) {
        observers.push(Box::new(PicturesObserver::new(out.to_path_buf())));
    }
    observers
}

fn print_result(result: &RunResult, prefix: &str) {
    // A few particles cool, but not as a gas does (docs/run.md "Verdicts"): said with the rate.
    let few = if result.n < crate::detector::MIN_PARTICLES {
        format!(
            " (of {} particles, below the {} a verdict needs: not Haff's law of a gas)",
            result.n,
            crate::detector::MIN_PARTICLES
        )
    } else {
        String::new()
    };
    let rate = result.haff_rate_measured.map_or(String::new(), |r| {
        format!(", cooling rate -dlnT/dcpp = {}{few}", fixed(r, 4))
    });
    outln!(
        "{prefix}reached {:.1} cpp ({} collisions) in {:.2} s{rate}",
        result.cpp_reached,
        result.collisions,
        result.wall_s,
    );
    outln!("{prefix}verdict: {}", verdict(result));
}

/// What a caller of [`run_with`] sees of a run while it goes: the CLI prints and draws a bar
/// ([`run`]); a binding (the Python package) collects the lines, samples and results. The
/// checks, the admission, the folder guard and the files are [`run_with`]'s, the same for both.
pub trait RunHooks {
    /// A status line (the engine chosen, the system, the cost): the CLI prints it on stdout.
    fn say(&mut self, line: &str);
    /// A warning without its `warning: ` (the CLI prints it on stderr with it).
    fn warn(&mut self, line: &str) {
        eprintln!("warning: {line}");
    }
    /// The engines are about to start; the run ends at `target_cpp`.
    fn start(&mut self, _target_cpp: f64) {}
    /// The protocol's progress (after each sample).
    fn progress(&mut self, _progress: &Progress) {}
    /// Observers to add after replica `replica`'s own (a binding's live samples); none by
    /// default.
    fn observers(&mut self, _replica: usize) -> Vec<Box<dyn Observer>> {
        Vec::new()
    }
    /// Replica `replica` of `replicas` has ended: its result (files written where `--out` was
    /// given) and what the run loop recorded (the time series, the final state).
    fn finished(
        &mut self,
        replica: usize,
        replicas: usize,
        result: &RunResult,
        finished: &crate::engine::Finished,
    ) -> anyhow::Result<()>;
    /// Every replica has ended; `written`: the files (empty without `--out`).
    fn done(&mut self, out: Option<&Path>, written: &[PathBuf]);
}

/// The CLI's hooks: prose on stderr, a bar on a terminal, the results and verdicts on stdout,
/// the `wrote:` line.
#[derive(Default)]
struct CliHooks {
    bar: Option<indicatif::ProgressBar>,
    /// Prose said before the work starts (the engine chosen, the header, the estimate), held
    /// until it does: a refusal after them is then the only line the user sees (issue 27
    /// items 1 and 3: validate first, then talk).
    held: Vec<String>,
    started: bool,
}

impl RunHooks for CliHooks {
    fn say(&mut self, line: &str) {
        // Prose goes to stderr, so that stdout holds the results alone (issue 27 item 1).
        if self.started {
            eprintln!("{line}");
        } else {
            self.held.push(line.to_string());
        }
    }

    fn start(&mut self, target_cpp: f64) {
        self.started = true;
        for line in self.held.drain(..) {
            eprintln!("{line}");
        }
        let interactive = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
        if interactive {
            let bar = indicatif::ProgressBar::new((target_cpp * 10.0).round() as u64);
            // `wide_msg` truncates the message to the terminal's width: a bar line that wrapped
            // (80 columns) made the final clear erase the line above it, the verdict.
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{bar:30} ETA {eta} {wide_msg}")
            {
                bar.set_style(style);
            }
            self.bar = Some(bar);
        }
    }

    fn progress(&mut self, p: &Progress) {
        if let Some(bar) = &self.bar {
            bar.set_position((p.cpp * 10.0).round() as u64);
            bar.set_message(format!(
                "{:.1}/{} cpp, {:.2e} collisions/s",
                p.cpp, p.target_cpp, p.collisions_per_s
            ));
        }
    }

    fn finished(
        &mut self,
        r: usize,
        replicas: usize,
        result: &RunResult,
        _finished: &crate::engine::Finished,
    ) -> anyhow::Result<()> {
        let prefix = if replicas > 1 {
            format!("replica {r}: ")
        } else {
            String::new()
        };
        // The bar is finished (one replica) or set aside (several) before the verdict is
        // printed, so that no redraw or final clear lands on it.
        match &self.bar {
            Some(bar) if replicas == 1 => {
                bar.finish_and_clear();
                print_result(result, &prefix);
            }
            Some(bar) => bar.suspend(|| print_result(result, &prefix)),
            None => print_result(result, &prefix),
        }
        Ok(())
    }

    fn done(&mut self, out: Option<&Path>, written: &[PathBuf]) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        match out {
            None => {
                eprintln!("nothing was written (give --out DIR for result.json and timeseries.csv)")
            }
            Some(_) => super::wrote::say_wrote(written),
        }
    }
}

/// Run `run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    run_with(args, &mut CliHooks::default())
}

/// `run` with its lines, progress and results going to `hooks`: every check, the admission, the
/// folder guard and the files of `run` (the one place they are made, for the CLI and the Python
/// package alike).
pub fn run_with(args: RunArgs, hooks: &mut dyn RunHooks) -> anyhow::Result<()> {
    let hooks = std::cell::RefCell::new(hooks);
    let say = |line: &str| hooks.borrow_mut().say(line);
    let mut scene = scene_from_args(&args)?;
    let mut options = engine_options(&args);
    // A dump fixes N and L (hence phi), and one of ours the rest of the run it continues
    // (restart.rs): the scene and the dem options take them from it, and are checked again.
    let restart = match scene.from.clone() {
        Some(path) => Some(restart::restart(&args, &mut scene, &mut options, &path)?),
        None => None,
    };
    check_sampling(&args, &scene)?;
    // An --out that cannot be a folder is said before anything else is (issue 27 item 3: it
    // came after the engine line, as "cannot create 'afile': File exists").
    if let Some(out) = &args.out {
        crate::folder::check_not_a_file("--out", out)?;
    }
    let (start, dumped_engine) = match restart {
        Some(r) => {
            say(&r.line);
            (Some(r.state), r.engine)
        }
        None => (None, None),
    };
    let by_auto = args.backend == EngineChoice::Auto && dumped_engine.is_none();
    let kind = match (dumped_engine, args.backend) {
        (Some(k), _) => k,
        (None, EngineChoice::Auto) => {
            let choice = options.choose(scene.particles())?;
            say(&choice.reason);
            choice.engine
        }
        (None, EngineChoice::Kind(k)) => k,
    };
    options.check_apply(kind, by_auto)?;
    check_replicas(&args)?;
    let replicas = args.replicas.unwrap_or(1);
    let seeds = replica_seeds(scene.seed, replicas)?;
    let n_option = if scene.from.is_some() {
        "--from"
    } else if args.l_over_d.is_some() {
        "--l-over-d"
    } else {
        "--n"
    };
    // A dem-gpu batch holds and advances every replica at once; the other engines run them
    // one after another.
    let at_once = if kind == EngineKind::DemGpu {
        replicas
    } else {
        1
    };
    // A restart has no melt: it runs from the dump's cpp to --cpp.
    let melt_cpp = if scene.from.is_some() {
        0.0
    } else {
        scene.melt_cpp
    };
    let admitted = admission::admit(
        &admission::Request {
            options: &options,
            works: vec![admission::Work {
                kind,
                n: scene.particles(),
                box_length: crate::state::box_length_for(scene.particles(), scene.phi),
                engine_cpp: scene.cpp - scene.origin.cpp + melt_cpp,
                melt_cpp,
                runs: replicas,
                placed: scene.from.is_none() && scene.phi <= crate::state::PHI_RANDOM_PLACEMENT_MAX,
            }],
            at_once,
            held: None,
            size_option: n_option,
            cpp_option: "--cpp",
            no_time_limit: args.admission.no_time_limit,
        },
        crate::machine::mem_available_bytes(),
    )?;
    let cost_note = admitted.note;
    let settings = options.dem_settings(kind)?;
    if kind.is_dem() {
        for w in crate::protocol::dem::check_settings(&scene, &settings)? {
            hooks.borrow_mut().warn(&w);
        }
    }
    // The folder guard: created, refused if it holds other results (unless --force), and held
    // until the run ends.
    let _claim = match &args.out {
        Some(out) => {
            let kind = if replicas > 1 {
                crate::folder::Kind::Replicas
            } else {
                crate::folder::Kind::Run
            };
            let replace = if args.force {
                crate::folder::Replace::Force
            } else {
                crate::folder::Replace::Refuse
            };
            let claim = crate::folder::claim(out, kind, "--out", replace)?;
            if let Some(note) = claim.note() {
                eprintln!("{note}");
            }
            Some(claim)
        }
        None => None,
    };
    let n = scene.particles();
    let dem_words = if kind.is_dem() {
        format!(
            ", softness {}, {} steps per contact, {}",
            settings.softness,
            settings.steps_per_contact,
            settings.precision.name()
        )
    } else {
        String::new()
    };
    // A restart has no melt: it runs from the dump's cpp to --cpp.
    let span = if scene.from.is_some() {
        format!(
            "cpp {} to {} from the dump (no melt)",
            scene.origin.cpp, scene.cpp
        )
    } else {
        format!(
            "{} cpp after a {}-cpp elastic melt{}",
            scene.cpp,
            scene.melt_cpp,
            if kind == EngineKind::Edmd {
                ""
            } else {
                " (by edmd)"
            }
        )
    };
    say(&format!(
        "{}: e = {}, phi = {}, N = {n}, L/d = {:.3}, {span}, seed {}{}{dem_words}",
        kind.name(),
        scene.e,
        scene.phi,
        scene.l_over_d.unwrap_or(0.0),
        scene.seed,
        if replicas > 1 {
            format!(" (+0..{replicas} for {replicas} replicas)")
        } else {
            String::new()
        }
    ));
    say(&cost_note);
    let (spec, notes) = options.spec(kind)?;
    for line in notes {
        say(&line);
    }
    hooks.borrow_mut().start(scene.cpp);
    let mut progress = |p: &Progress| hooks.borrow_mut().progress(p);
    // Replica r: seed + r, in DIR/replica-rrr when there are several.
    let scenes: Vec<Scene> = seeds
        .iter()
        .map(|&seed| Scene {
            seed,
            ..scene.clone()
        })
        .collect();
    let out_of = |r: usize| -> Option<PathBuf> {
        let out = args.out.as_ref()?;
        Some(if replicas > 1 {
            out.join(format!("replica-{r:03}"))
        } else {
            out.clone()
        })
    };
    let mut jsonl = match (&args.out, replicas > 1) {
        (Some(out), true) => {
            let path = out.join("replicas.jsonl");
            // Append-only like a scan's (each line whole or not at all), emptied first.
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .and_then(|f| f.set_len(0).map(|()| f))
                .with_context(|| format!("creating {}", path.display()))?;
            Some((file, path))
        }
        _ => None,
    };
    // timeseries.csv grows as the samples arrive (result.json comes at the end).
    let mut written: Vec<PathBuf> = jsonl.iter().map(|j| j.1.clone()).collect();
    run_replicas_streaming(
        &spec,
        &scenes,
        start,
        &mut |r| {
            let mut list = observers_for(&scenes[r], out_of(r).as_deref(), kind, &settings);
            list.extend(hooks.borrow_mut().observers(r));
            list
        },
        &|r| out_of(r).map(|d| d.join("timeseries.csv")),
        &mut progress,
        |r, mut finished| -> anyhow::Result<()> {
            let result = finished.result(out_of(r).as_deref())?;
            if let Some(dir) = out_of(r) {
                written.extend(super::wrote::run_files(&dir, &result.observers));
            }
            hooks
                .borrow_mut()
                .finished(r, replicas, &result, &finished)?;
            if let Some((file, path)) = &mut jsonl {
                let line = serde_json::to_string(&ReplicaLine::new(&result, r))? + "\n";
                crate::atomic::append_whole_line(file, line.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(())
        },
    )?;
    hooks.borrow_mut().done(args.out.as_deref(), &written);
    Ok(())
}
