//! `granhcs-gpu run`: one simulation of a scene (TOML and/or flags) on the chosen engine, with
//! `result.json`, `timeseries.csv` and a verdict in plain words (DESIGN §6).

use super::outln;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::ValueEnum;
use serde_json::json;

use crate::dump::read_dump;
use crate::edmd::QueueKind;
use crate::error::InputError;
use crate::protocol::dem::{cpu_engine, melted_state, run_dem, DemPrecision, DemSettings};
use crate::protocol::observers::{DumpObserver, PicturesObserver, SpectraObserver};
use crate::protocol::output::{
    insert_dem_keys, result_json, verdict, write_result, write_timeseries, DemKeys,
};
use crate::protocol::{run_edmd, Observer, Progress, RunRecord, Scene};
use crate::state::ParticleState;

/// Engines `run` can use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The engine predicted fastest for the scene by the measured cost model (see
    /// [`choose_backend`]): edmd for the paper's systems.
    Auto,
    /// Event-driven hard spheres (exact; one CPU core).
    Edmd,
    /// Soft spheres on the CPU (rayon; all cores).
    DemCpu,
    /// Soft spheres on a GPU through wgpu (needs the `gpu` feature and an adapter).
    DemGpu,
}

impl Backend {
    /// The name in result.json.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Edmd => "edmd",
            Backend::DemCpu => "dem-cpu",
            Backend::DemGpu => "dem-gpu",
        }
    }
}

/// `--precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    /// 32-bit floats (dem-gpu's default).
    F32,
    /// 64-bit floats (dem-cpu's default; on dem-gpu only where the adapter has SHADER_F64).
    F64,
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
    /// dem: softness ε = t_c/t_E, the contact time over the Enskog mean free time at T0
    /// [default: 0.01, the setting validated against edmd].
    #[arg(long, value_name = "EPS")]
    pub softness: Option<f64>,
    /// dem: time steps per contact S, dt = t_c/S [default: 20, chosen from the measured trade,
    /// BENCHMARKS.md].
    #[arg(long, value_name = "S")]
    pub steps_per_contact: Option<f64>,
    /// dem: float precision [default: f64 on dem-cpu (as fast as f32 there), f32 on dem-gpu].
    #[arg(long, value_enum)]
    pub precision: Option<PrecisionArg>,
    /// Independent replicas with seeds SEED, SEED+1, …: DIR/replica-000/… and DIR/replicas.jsonl
    /// (dem-gpu advances them in one batch; edmd and dem-cpu run them one after another)
    /// [default: 1].
    #[arg(long, value_name = "B")]
    pub replicas: Option<usize>,
    /// dem-gpu: adapter to use (a case-insensitive part of its name, see `adapters`)
    /// [default: the best device type].
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// dem: neighbour-list capacity per particle [default: twice the expected count plus 16,
    /// grown on dem-cpu, an error naming this option on dem-gpu].
    #[arg(long, value_name = "M")]
    pub max_neighbours: Option<u32>,
}

/// Measured edmd speed behind `auto` (BENCHMARKS.md: calendar queue, N = 2096, φ = 0.05, one core
/// of the build host): collisions per second. Re-measured by `granhcs-gpu bench` (BENCHMARKS.md,
/// "The trade: Pareto front", 2026-12-14): 5.2–6.2e5 collisions per CPU second at N = 2096, so
/// the constant stands.
pub const EDMD_COLLISIONS_PER_S: f64 = 5.7e5;
/// Particle-steps per second **assumed** for dem-gpu on a hardware GPU in `auto`: an estimate,
/// not a measurement. It is issue 6's target for an H100-class GPU at N = 10⁶, φ = 0.15, f32,
/// set from published figures (GPU MD codes ≈ 1.5·10⁸ particle-steps/s on older cards, GPU DEM
/// codes ≈ 3·10⁸) and the H100's bandwidth; no hardware GPU has run dem-gpu yet
/// (`scripts/gpu-check.sh` measures it; BENCHMARKS.md, dem-gpu).
pub const GPU_PARTICLE_STEPS_PER_S: f64 = 2.0e9;
/// Particle-steps per second of dem-gpu on lavapipe (Mesa's software Vulkan driver), measured on
/// the 2-core build host (BENCHMARKS.md, dem-gpu, 2026-12-14: 0.7–1.1·10⁷ per wall second at
/// N = 2096–20 000, f32, at load average ≈ 12, 2–7·10⁶ at 18; 1.0–1.3·10⁷ per CPU second at
/// N = 20 000; 1.1–1.45·10⁷ per wall second after the fused pass, 2026-12-15): the figure `auto`
/// and the notes quote for a software adapter.
pub const LAVAPIPE_PARTICLE_STEPS_PER_S: f64 = 1.0e7;

/// One line on the dem-gpu speed `auto` assumes for an adapter: measured for a software driver
/// (lavapipe), an estimate for hardware. Quoted by `run` and `adapters`.
pub fn dem_gpu_speed_note(software: bool) -> String {
    if software {
        format!(
            "dem-gpu on a software driver runs on the CPU cores: measured {LAVAPIPE_PARTICLE_STEPS_PER_S:.0e} \
             particle-steps/s on lavapipe (2 cores), below dem-cpu on the same cores"
        )
    } else {
        format!(
            "dem-gpu on a hardware GPU: {GPU_PARTICLE_STEPS_PER_S:.0e} particle-steps/s is an \
             estimate (issue 6's H100 target from published GPU MD/DEM figures), not yet measured"
        )
    }
}

/// The `auto` cost rule: predicted wall seconds per cpp of edmd, N/2 collisions at
/// [`EDMD_COLLISIONS_PER_S`], against dem-gpu, N·S/ε particle-steps (S/ε steps per mean free
/// time) at [`GPU_PARTICLE_STEPS_PER_S`] on a hardware adapter. dem-gpu needs S/ε = 2 000 steps per
/// cpp at the defaults (ε = 0.01, S = 30), so with these figures edmd is predicted faster at every
/// N, by 1.7× (2.8× while the default S was 50). The margin is thin: edmd's rate falls with N
/// (2.2e5 collisions/s at N = 10⁵, BENCHMARKS.md), which would make dem-gpu faster at large N if
/// the H100 figure is reached; that needs the H100 measurement before the rule changes
/// (BENCHMARKS.md, "The trade: Pareto front", break-even). dem-cpu (1.0–1.6·10⁸ particle-steps
/// per second on one thread on the paper's systems at ε = 0.01, S = 50, 36–60× edmd's wall time
/// per cpp there: `bench`, 2026-12-15 05:13 UTC) is never chosen: at the defaults it needs
/// N·3 000 particle-steps per cpp, some 20–35× edmd's cost. Returns the engine and the reason.
pub fn choose_backend(scene: &Scene) -> (Backend, String) {
    let n = scene.particles() as f64;
    let edmd = n / 2.0 / EDMD_COLLISIONS_PER_S;
    use crate::dem::cpu::{DEFAULT_SOFTNESS as EPS, DEFAULT_STEPS_PER_CONTACT as S};
    let gpu = n * S / EPS / GPU_PARTICLE_STEPS_PER_S;
    let lavapipe = n * S / EPS / LAVAPIPE_PARTICLE_STEPS_PER_S;
    let why = format!(
        "auto: predicted {edmd:.2e} s/cpp on edmd against {gpu:.2e} s/cpp on dem-gpu even on a \
         hardware GPU at an estimated (not measured) {GPU_PARTICLE_STEPS_PER_S:.0e} \
         particle-steps/s, {lavapipe:.2e} s/cpp on lavapipe at the measured \
         {LAVAPIPE_PARTICLE_STEPS_PER_S:.0e} (ε = {EPS}, S = {S}): edmd is the fastest engine for \
         this scene"
    );
    (Backend::Edmd, why)
}

/// The dem settings from the flags (defaults per engine), checked.
fn dem_settings(args: &RunArgs, backend: Backend) -> Result<DemSettings, InputError> {
    dem_settings_from(
        args.softness,
        args.steps_per_contact,
        args.precision,
        args.max_neighbours,
        backend,
    )
}

/// The dem settings from `--softness`, `--steps-per-contact`, `--precision` and
/// `--max-neighbours` (defaults per engine), checked; shared by `run` and `scan`.
pub fn dem_settings_from(
    softness: Option<f64>,
    steps_per_contact: Option<f64>,
    precision: Option<PrecisionArg>,
    max_neighbours: Option<u32>,
    backend: Backend,
) -> Result<DemSettings, InputError> {
    let softness = softness.unwrap_or(crate::dem::cpu::DEFAULT_SOFTNESS);
    if !(softness > 0.0 && softness <= 1.0) {
        return Err(InputError::new(
            "--softness",
            format!("{softness} is outside the allowed range (0, 1]"),
        ));
    }
    let s = steps_per_contact.unwrap_or(crate::dem::cpu::DEFAULT_STEPS_PER_CONTACT);
    if !(5.0..=100_000.0).contains(&s) {
        return Err(InputError::new(
            "--steps-per-contact",
            format!("{s} is outside the allowed range [5, 100000]"),
        ));
    }
    if max_neighbours == Some(0) {
        return Err(InputError::new("--max-neighbours", "must be at least 1"));
    }
    let precision = match (precision, backend) {
        (Some(PrecisionArg::F32), _) => DemPrecision::F32,
        (Some(PrecisionArg::F64), _) => DemPrecision::F64,
        (None, Backend::DemGpu) => DemPrecision::F32,
        (None, _) => DemPrecision::F64,
    };
    Ok(DemSettings {
        softness,
        steps_per_contact: s,
        precision,
        max_neighbours,
    })
}

/// Refuse options that do not apply to `backend` (one line naming the option).
fn check_options(args: &RunArgs, backend: Backend) -> Result<(), InputError> {
    let dem_only = [
        ("--softness", args.softness.is_some()),
        ("--steps-per-contact", args.steps_per_contact.is_some()),
        ("--precision", args.precision.is_some()),
        ("--max-neighbours", args.max_neighbours.is_some()),
        ("--adapter", args.adapter.is_some()),
    ];
    let edmd_only = [
        ("--tc", args.tc.is_some()),
        ("--queue", args.queue.is_some()),
    ];
    match backend {
        Backend::Edmd | Backend::Auto => {
            if let Some((name, _)) = dem_only.iter().find(|o| o.1) {
                return Err(InputError::new(
                    *name,
                    format!(
                        "applies to --backend dem-cpu or dem-gpu only, and the engine is edmd{}",
                        if args.backend == Backend::Auto {
                            " (auto's choice)"
                        } else {
                            ""
                        }
                    ),
                ));
            }
        }
        Backend::DemCpu | Backend::DemGpu => {
            if let Some((name, _)) = edmd_only.iter().find(|o| o.1) {
                return Err(InputError::new(
                    *name,
                    format!("applies to --backend edmd only, not {}", backend.name()),
                ));
            }
            if backend == Backend::DemCpu && args.adapter.is_some() {
                return Err(InputError::new(
                    "--adapter",
                    "applies to --backend dem-gpu only (dem-cpu runs on the CPU)",
                ));
            }
        }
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
    #[cfg(not(feature = "gpu"))]
    if backend == Backend::DemGpu {
        return Err(InputError::new(
            "--backend",
            "dem-gpu is not in this build (built without the `gpu` feature): use dem-cpu, or rebuild with default features",
        ));
    }
    Ok(())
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

/// One replica's outputs: observers' final keys, timeseries.csv and result.json in `out`, and the
/// result object.
fn finish_replica(
    scene: &Scene,
    mut record: RunRecord,
    state: &ParticleState,
    observers: &mut [Box<dyn Observer>],
    out: Option<&Path>,
    wall_s: f64,
    dem: Option<(&DemKeys, Backend)>,
) -> anyhow::Result<serde_json::Value> {
    let out_clock = Instant::now();
    let mut keys = Vec::new();
    for o in observers.iter_mut() {
        let more = o
            .finish(state, &record)
            .map_err(|m| anyhow::anyhow!("observer {}: {m}", o.name()))?;
        keys.extend(more);
    }
    if let Some(out) = out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        write_timeseries(&out.join("timeseries.csv"), &record)
            .with_context(|| format!("writing {}", out.join("timeseries.csv").display()))?;
    }
    record.timing.output_s = out_clock.elapsed().as_secs_f64();
    let mut result = result_json(scene, &record, keys, wall_s);
    if let (Some((d, backend)), Some(m)) = (dem, result.as_object_mut()) {
        insert_dem_keys(m, &record, d, backend.name());
    }
    if let Some(out) = out {
        write_result(&out.join("result.json"), &result)
            .with_context(|| format!("writing {}", out.join("result.json").display()))?;
    }
    Ok(result)
}

/// The line of `replicas.jsonl` for one replica (the keys `scan` writes, DESIGN §6).
pub fn replica_line(result: &serde_json::Value, replica: usize) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    m.insert("replica".into(), json!(replica));
    for k in [
        "e",
        "phi",
        "l_over_d",
        "n",
        "seed",
        "engine",
        "adapter",
        "collapsed",
        "cpp_reached",
        "vortex",
        "cluster",
        "softness",
        "steps_per_contact",
        "precision",
        "haff_rate_measured",
        "a2_mean",
        "wall_s",
    ] {
        m.insert(
            k.into(),
            result.get(k).cloned().unwrap_or(serde_json::Value::Null),
        );
    }
    serde_json::Value::Object(m)
}

fn print_result(result: &serde_json::Value, prefix: &str) {
    let rate = result["haff_rate_measured"]
        .as_f64()
        .map_or(String::new(), |r| {
            format!(", cooling rate -dlnT/dcpp = {r:.4}")
        });
    outln!(
        "{prefix}reached {:.1} cpp ({} collisions) in {:.2} s{rate}",
        result["cpp_reached"].as_f64().unwrap_or(0.0),
        result["collisions"],
        result["wall_s"].as_f64().unwrap_or(0.0),
    );
    outln!("{prefix}verdict: {}", verdict(result));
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
            outln!(
                "starting from {} (N = {}, phi = {:.6}; no melt)",
                path.display(),
                state.n(),
                scene.phi
            );
            Some(state)
        }
        None => None,
    };
    let backend = match args.backend {
        Backend::Auto => {
            check_options(&args, Backend::Auto)?;
            let (b, why) = choose_backend(&scene);
            outln!("engine: {} ({why})", b.name());
            b
        }
        b => b,
    };
    check_options(&args, backend)?;
    let settings = dem_settings(&args, backend)?;
    if matches!(backend, Backend::DemCpu | Backend::DemGpu) {
        for w in crate::protocol::dem::check_settings(&scene, &settings)? {
            eprintln!("warning: {w}");
        }
    }
    let replicas = args.replicas.unwrap_or(1);
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).map_err(|e| {
            InputError::new("--out", format!("cannot create '{}': {e}", out.display()))
        })?;
    }
    let n = scene.particles();
    let dem_words = match backend {
        Backend::DemCpu | Backend::DemGpu => format!(
            ", softness {}, {} steps per contact, {}",
            settings.softness,
            settings.steps_per_contact,
            settings.precision.name()
        ),
        _ => String::new(),
    };
    outln!(
        "{}: e = {}, phi = {}, N = {n}, L/d = {:.3}, {} cpp after a {}-cpp elastic melt{}, seed {}{}{dem_words}",
        backend.name(),
        scene.e,
        scene.phi,
        scene.l_over_d.unwrap_or(0.0),
        scene.cpp,
        scene.melt_cpp,
        if backend == Backend::Edmd { "" } else { " (by edmd)" },
        scene.seed,
        if replicas > 1 {
            format!(" (+0..{replicas} for {replicas} replicas)")
        } else {
            String::new()
        }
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
    // Replica r: seed + r, in DIR/replica-rrr when there are several.
    let scene_of = |r: usize| {
        let mut s = scene.clone();
        s.seed = scene.seed + r as u64;
        s
    };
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
            Some((
                std::fs::File::create(&path)
                    .with_context(|| format!("creating {}", path.display()))?,
                path,
            ))
        }
        _ => None,
    };
    let mut emit = |result: &serde_json::Value, r: usize| -> anyhow::Result<()> {
        let prefix = if replicas > 1 {
            format!("replica {r}: ")
        } else {
            String::new()
        };
        print_result(result, &prefix);
        if let Some((file, path)) = &mut jsonl {
            writeln!(file, "{}", replica_line(result, r))
                .and_then(|()| file.flush())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(())
    };
    match backend {
        Backend::Edmd | Backend::Auto => {
            let mut start = start;
            for r in 0..replicas {
                let clock = Instant::now();
                let s = scene_of(r);
                let out = out_of(r);
                let mut observers = observers_for(&s, out.as_deref());
                let (record, final_state) =
                    run_edmd(&s, start.take(), &mut observers, &mut progress)?;
                let result = finish_replica(
                    &s,
                    record,
                    &final_state,
                    &mut observers,
                    out.as_deref(),
                    clock.elapsed().as_secs_f64(),
                    None,
                )?;
                emit(&result, r)?;
            }
        }
        Backend::DemCpu => {
            let mut start = start;
            for r in 0..replicas {
                let clock = Instant::now();
                let s = scene_of(r);
                let out = out_of(r);
                let (state, melt) = melted_state(&s, s.seed, start.take())?;
                let mut engine = cpu_engine(&state, s.e, &settings)?;
                let dt = engine.dt();
                let mut observers = vec![observers_for(&s, out.as_deref())];
                let (record, final_state) =
                    run_dem(&s, engine.as_mut(), &mut observers, &[melt], &mut progress)?
                        .swap_remove(0);
                let keys = DemKeys {
                    adapter: "cpu".into(),
                    dt,
                    settings,
                    batch: 1,
                };
                let result = finish_replica(
                    &s,
                    record,
                    &final_state,
                    &mut observers[0],
                    out.as_deref(),
                    clock.elapsed().as_secs_f64(),
                    Some((&keys, backend)),
                )?;
                emit(&result, r)?;
            }
        }
        Backend::DemGpu => {
            #[cfg(not(feature = "gpu"))]
            return Err(InputError::new(
                "--backend",
                format!(
                    "dem-gpu is not in this build (refused after {:.1} s)",
                    wall.elapsed().as_secs_f64()
                ),
            )
            .into());
            #[cfg(feature = "gpu")]
            {
                let ctx = open_gpu(&args, settings.precision)?;
                let mut states = Vec::with_capacity(replicas);
                let mut melts = Vec::with_capacity(replicas);
                let mut start = start;
                for r in 0..replicas {
                    let s = scene_of(r);
                    let (state, melt) = melted_state(&s, s.seed, start.take())?;
                    states.push(state);
                    melts.push(melt);
                }
                let mut engine =
                    crate::protocol::dem::gpu_engine(&ctx, &states, scene.e, &settings)?;
                drop(states);
                let dt = engine.dt();
                let mut observers: Vec<Vec<Box<dyn Observer>>> = (0..replicas)
                    .map(|r| observers_for(&scene_of(r), out_of(r).as_deref()))
                    .collect();
                let runs = run_dem(
                    &scene,
                    engine.as_mut(),
                    &mut observers,
                    &melts,
                    &mut progress,
                )?;
                let keys = DemKeys {
                    adapter: ctx.adapter.name.clone(),
                    dt,
                    settings,
                    batch: replicas,
                };
                let wall_s = wall.elapsed().as_secs_f64();
                for (r, (record, final_state)) in runs.into_iter().enumerate() {
                    let result = finish_replica(
                        &scene_of(r),
                        record,
                        &final_state,
                        &mut observers[r],
                        out_of(r).as_deref(),
                        wall_s,
                        Some((&keys, backend)),
                    )?;
                    emit(&result, r)?;
                }
            }
        }
    }
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    if let Some(out) = &args.out {
        if replicas > 1 {
            outln!(
                "wrote {} and {replicas} replica folders",
                out.join("replicas.jsonl").display()
            );
        } else {
            outln!(
                "wrote {} and {}",
                out.join("result.json").display(),
                out.join("timeseries.csv").display()
            );
        }
    }
    Ok(())
}

/// Open the dem-gpu device (`--adapter`), refusing f64 where the adapter lacks SHADER_F64.
#[cfg(feature = "gpu")]
fn open_gpu(args: &RunArgs, precision: DemPrecision) -> anyhow::Result<crate::gpu::GpuContext> {
    open_gpu_adapter(args.adapter.as_deref(), precision)
}

/// Open the dem-gpu device whose name contains `adapter` (the best one when `None`), refusing
/// f64 where it lacks SHADER_F64; shared by `run` and `scan`.
#[cfg(feature = "gpu")]
pub fn open_gpu_adapter(
    adapter: Option<&str>,
    precision: DemPrecision,
) -> anyhow::Result<crate::gpu::GpuContext> {
    use crate::gpu::{adapters::DeviceKind, GpuContext, GpuError};
    crate::gpu::quiet_vulkan_loader();
    let ctx = match GpuContext::new(adapter) {
        Ok(ctx) => ctx,
        Err(e @ GpuError::NoMatchingAdapter { .. }) => {
            return Err(InputError::new("--adapter", e.to_string()).into())
        }
        Err(e) => return Err(InputError::new("--backend", format!("dem-gpu: {e}")).into()),
    };
    if precision == DemPrecision::F64 && !ctx.has_f64() {
        return Err(InputError::new(
            "--precision",
            format!(
                "f64 needs SHADER_F64, which the adapter '{}' lacks: use --precision f32",
                ctx.adapter.name
            ),
        )
        .into());
    }
    outln!("adapter: {} ({})", ctx.adapter.name, ctx.reason);
    if ctx.adapter.device_type == DeviceKind::Cpu {
        outln!(
            "note: '{}' is a software driver on the CPU cores: dem-cpu is faster on this machine \
             ({})",
            ctx.adapter.name,
            dem_gpu_speed_note(true)
        );
    }
    Ok(ctx)
}
