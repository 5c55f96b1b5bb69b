//! `granhcs-gpu run`: one simulation of a scene (TOML and/or flags) on the chosen engine, with
//! `result.json`, `timeseries.csv` and a verdict in plain words (DESIGN §6).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::ValueEnum;

use crate::dump::read_dump;
use crate::edmd::QueueKind;
use crate::error::InputError;
use crate::protocol::observers::{DumpObserver, PicturesObserver, SpectraObserver};
use crate::protocol::output::{result_json, verdict, write_result, write_timeseries};
use crate::protocol::{run_edmd, Observer, Progress, Scene};
use crate::state::ParticleState;

/// Engines `run` can use. Only engines that exist in this build are listed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The fastest engine for the scene (edmd while it is the only one `run` drives).
    Auto,
    /// Event-driven hard spheres (exact; one CPU core).
    Edmd,
}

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
    pub backend: Backend,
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
    /// Collisions per particle to run after the melt [default: 400].
    #[arg(long)]
    pub cpp: Option<f64>,
    /// Collisions per particle between samples [default: 10].
    #[arg(long)]
    pub sample_every: Option<f64>,
    /// Seed of the initial state [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder for result.json and timeseries.csv (created if missing; nothing is written
    /// without it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start from this extended-XYZ dump instead of a fresh state (no melt).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Write an extended-XYZ dump every C collisions per particle (needs --out).
    #[arg(long, value_name = "C")]
    pub dump_every: Option<f64>,
    /// Draw the paper's Figs. 1–2 of the final state (needs --out).
    #[arg(long)]
    pub pictures: bool,
    /// TC model (Luding & McNamara 1998) against inelastic collapse: collisions within TC
    /// (rescaled time units d/√(T0/m)) of a partner's previous one are elastic [default: 1e-4].
    #[arg(long, value_name = "TC", num_args = 0..=1, default_missing_value = "1e-4")]
    pub tc: Option<f64>,
    /// Skip the spectra and the instability detector (a Haff-law run).
    #[arg(long)]
    pub no_spectra: bool,
    /// Elastic melt before dissipation, in collisions per particle [default: 10].
    #[arg(long)]
    pub melt_cpp: Option<f64>,
    /// edmd's event queue [default: calendar].
    #[arg(long, value_enum)]
    pub queue: Option<QueueArg>,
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
    if let Some(v) = args.seed {
        scene.seed = v;
    }
    if let Some(v) = args.tc {
        scene.tc = Some(v);
    }
    if args.no_spectra {
        scene.spectra = false;
    }
    if let Some(v) = args.melt_cpp {
        scene.melt_cpp = v;
    }
    if let Some(q) = args.queue {
        scene.queue = match q {
            QueueArg::Heap => QueueKind::Heap,
            QueueArg::Calendar => QueueKind::Calendar,
        };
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

/// The observers the scene asks for (nothing it does not ask for is computed).
fn observers_for(scene: &Scene, out: Option<&Path>) -> Vec<Box<dyn Observer>> {
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    if scene.spectra {
        observers.push(Box::new(SpectraObserver::new()));
    }
    if let (Some(every), Some(out)) = (scene.dump_every, out) {
        observers.push(Box::new(DumpObserver::new(out.to_path_buf(), every)));
    }
    if let (true, Some(out)) = (scene.pictures, out) {
        observers.push(Box::new(PicturesObserver::new(out.to_path_buf())));
    }
    observers
}

/// Read the `--from` dump (positions and velocities are both needed).
fn read_start(path: &Path) -> Result<ParticleState, InputError> {
    let dump = read_dump(path, None).map_err(|e| InputError::new("--from", e.to_string()))?;
    if !dump.has_velocities {
        return Err(InputError::new(
            "--from",
            format!(
                "'{}' has no velocities: a run needs positions and velocities",
                path.display()
            ),
        ));
    }
    Ok(dump.state)
}

/// Run `run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let wall = Instant::now();
    let mut scene = scene_from_args(&args)?;
    // A dump fixes N and L (hence phi): the scene takes them from it, and is checked again.
    let start = match scene.from.clone() {
        Some(path) => {
            let state = read_start(&path)?;
            scene.n = Some(state.n());
            scene.l_over_d = None;
            scene.phi = state.phi();
            scene = scene.resolve()?;
            println!(
                "starting from {} (N = {}, phi = {:.6}; no melt)",
                path.display(),
                state.n(),
                scene.phi
            );
            Some(state)
        }
        None => None,
    };
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).map_err(|e| {
            InputError::new("--out", format!("cannot create '{}': {e}", out.display()))
        })?;
    }
    let mut observers = observers_for(&scene, args.out.as_deref());
    if args.backend == Backend::Auto {
        println!("engine: edmd (auto: the only engine `run` drives so far)");
    }
    let n = scene.particles();
    println!(
        "edmd: e = {}, phi = {}, N = {n}, L/d = {:.3}, {} cpp after a {}-cpp elastic melt, seed {}",
        scene.e,
        scene.phi,
        scene.l_over_d.unwrap_or(0.0),
        scene.cpp,
        scene.melt_cpp,
        scene.seed
    );
    let interactive = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
    let bar = if interactive {
        let bar = indicatif::ProgressBar::new((scene.cpp * 10.0).round() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {msg} ETA {eta}") {
            bar.set_style(style);
        }
        Some(bar)
    } else {
        None
    };
    let mut progress = |p: &Progress| {
        if let Some(bar) = &bar {
            bar.set_position((p.cpp * 10.0).round() as u64);
            bar.set_message(format!(
                "{:.1}/{} cpp, {:.2e} collisions/s",
                p.cpp, p.target_cpp, p.collisions_per_s
            ));
        }
    };
    let (mut record, final_state) = run_edmd(&scene, start, &mut observers, &mut progress)?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let out_clock = Instant::now();
    let mut keys = Vec::new();
    for o in observers.iter_mut() {
        let more = o
            .finish(&final_state, &record)
            .map_err(|m| anyhow::anyhow!("observer {}: {m}", o.name()))?;
        keys.extend(more);
    }
    if let Some(out) = &args.out {
        write_timeseries(&out.join("timeseries.csv"), &record)
            .with_context(|| format!("writing {}", out.join("timeseries.csv").display()))?;
    }
    record.timing.output_s = out_clock.elapsed().as_secs_f64();
    let result = result_json(&scene, &record, keys, wall.elapsed().as_secs_f64());
    if let Some(out) = &args.out {
        write_result(&out.join("result.json"), &result)
            .with_context(|| format!("writing {}", out.join("result.json").display()))?;
    }
    println!(
        "reached {:.1} cpp ({} collisions, {} events) in {:.2} s: {:.3e} collisions/s",
        record.cpp_reached,
        record.collisions,
        record.events,
        record.timing.events_s,
        result["collisions_per_s"].as_f64().unwrap_or(0.0)
    );
    if let Some(rate) = result["haff_rate_measured"].as_f64() {
        println!("cooling rate -dlnT/dcpp = {rate:.4}");
    }
    println!("verdict: {}", verdict(&result));
    if let Some(out) = &args.out {
        println!(
            "wrote {} and {}",
            out.join("result.json").display(),
            out.join("timeseries.csv").display()
        );
    }
    Ok(())
}
