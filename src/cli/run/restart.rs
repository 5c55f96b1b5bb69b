//! `run --from DUMP`: what a run takes from the dump it starts from (docs/run.md "Restarts").
//!
//! A dump of ours carries the run it was taken from ([`crate::dump::run_keys`]): e, φ, the
//! engine and its options, the seed, the TC model, the melt, and the clock (cpp, physical time,
//! rescaling factor). Each is taken unless a flag or a scene-file key gives another value, which
//! is refused (one line naming it and `--override-dump`) unless `--override-dump` is given; the
//! run then continues the dump's cpp count and time. A dump without the keys (an older one of
//! ours, ASE's, LAMMPS') runs as before: defaults and flags, the count from cpp 0, and the line
//! printed says which values are the defaults. N and the box are the dump's always.

use std::collections::BTreeSet;
use std::fmt::Display;
use std::path::Path;

use clap::ValueEnum;

use super::{QueueArg, RunArgs};
use crate::dump::{read_dump, Dump};
use crate::engine::EngineOptions;
use crate::error::InputError;
use crate::precision::Precision;
use crate::protocol::dem::DemSettings;
use crate::protocol::engine::{EngineChoice, EngineKind};
use crate::protocol::scene::QueueKind;
use crate::protocol::start::{check_start_state, Origin};
use crate::protocol::Scene;
use crate::state::ParticleState;

/// The flag that lets given values win over the dump's.
pub(super) const OVERRIDE: &str = "--override-dump";

/// A restart's start: the state, the engine the dump's run used (`None`: the dump does not say,
/// or `--backend` overrode it), and the line that says what was taken.
pub(super) struct Restart {
    /// The dump's state (rescaled velocities).
    pub(super) state: ParticleState,
    /// The engine to run on when the dump chose it.
    pub(super) engine: Option<EngineKind>,
    /// One line: what was taken from the dump, what was given, what is a default.
    pub(super) line: String,
}

/// The run keys a restart writes into its own dumps, and a fresh run into its: the scene, the
/// engine and its settings (the rescaling factor is added at each dump).
pub(super) fn dump_keys(
    scene: &Scene,
    kind: EngineKind,
    dem: &DemSettings,
) -> crate::dump::RunKeys {
    let edmd = kind == EngineKind::Edmd;
    crate::dump::RunKeys {
        e: Some(scene.e),
        phi: Some(scene.phi),
        engine: Some(kind.name().to_string()),
        seed: Some(scene.seed),
        velocity_scale: None,
        rescale_every: Some(scene.rescale_every),
        melt_cpp: Some(scene.melt_cpp),
        tc: edmd.then_some(scene.tc),
        queue: edmd.then(|| queue_name(scene.queue).to_string()),
        hold_shear: if edmd { scene.hold_shear } else { None },
        softness: (!edmd).then_some(dem.softness),
        steps_per_contact: (!edmd).then_some(dem.steps_per_contact),
        precision: (!edmd).then(|| dem.precision.name().to_string()),
        max_neighbours: if edmd { None } else { dem.max_neighbours },
        ln_velocity_scale: None,
        ln_time: None,
    }
}

fn queue_name(q: QueueKind) -> &'static str {
    match q {
        QueueKind::Heap => "heap",
        QueueKind::Calendar => "calendar",
    }
}

fn show_tc(tc: &Option<f64>) -> String {
    tc.map_or_else(|| "off".to_string(), |t| t.to_string())
}

/// Refuse the flags a `--from` dump makes meaningless: it fixes N and the box (hence φ), and a
/// run from it has no melt.
fn check_from_flags(args: &RunArgs) -> Result<(), InputError> {
    let fixed = [
        ("--n", args.n.is_some(), "N"),
        ("--phi", args.phi.is_some(), "phi"),
        ("--l-over-d", args.l_over_d.is_some(), "the box"),
        (
            "--melt-cpp",
            args.melt_cpp.is_some(),
            "the start (a run from a dump has no melt)",
        ),
    ];
    match fixed.iter().find(|f| f.1) {
        Some((flag, _, what)) => Err(InputError::new(
            *flag,
            format!("cannot be given with --from: the dump fixes {what}; drop {flag} (or --from)"),
        )),
        None => Ok(()),
    }
}

/// Read the `--from` dump (positions and velocities are both needed; the state is checked once
/// the engine is known).
fn read_start(path: &Path) -> Result<Dump, InputError> {
    let dump = read_dump(path, None).map_err(|e| InputError::new("--from", e.to_string()))?;
    let file = path.display().to_string();
    if !dump.has_velocities {
        return Err(InputError::new(
            "--from",
            format!("'{file}' has no velocities: a run needs positions and velocities"),
        ));
    }
    Ok(dump)
}

/// The keys the scene file (if any) sets, with the file's name.
fn scene_file_keys(args: &RunArgs) -> Result<Option<(String, BTreeSet<String>)>, InputError> {
    let Some(path) = &args.scene else {
        return Ok(None);
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(&name, format!("cannot read the scene file: {e}")))?;
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| crate::protocol::scene::scene_file_error(&name, &text, &e))?;
    Ok(Some((name, table.keys().cloned().collect())))
}

/// Takes each value from the dump, or from where the run was given it, and remembers which.
struct Taker<'a> {
    file: &'a str,
    scene_file: Option<(String, BTreeSet<String>)>,
    overriding: bool,
    taken: Vec<String>,
    given: Vec<String>,
    defaults: Vec<String>,
    overridden: Vec<String>,
}

impl Taker<'_> {
    /// Where the value of `key` was given: the flag `flag` (when `by_flag`), else the scene
    /// file's key; `None` where it is the default.
    fn source(&self, flag: &str, by_flag: bool, key: &str) -> Option<String> {
        if by_flag {
            return Some(flag.to_string());
        }
        match &self.scene_file {
            Some((name, keys)) if keys.contains(key) => Some(format!("{name}: {key}")),
            _ => None,
        }
    }

    /// [`Taker::take`] of the scene key `key`, given by the flag `flag.0` where `flag.1`.
    fn take_key<T: PartialEq + Clone>(
        &mut self,
        key: &str,
        dump: Option<T>,
        flag: (&str, bool),
        current: T,
        show: impl Fn(&T) -> String,
    ) -> Result<T, InputError> {
        let source = self.source(flag.0, flag.1, key);
        self.take(key, dump, source, current, show)
    }

    /// The value of `name` for the run: the dump's (`dump`) unless a given one (`current`,
    /// from `source`) differs, which is refused without [`OVERRIDE`]; `current` where the dump
    /// does not say.
    fn take<T: PartialEq + Clone>(
        &mut self,
        name: &str,
        dump: Option<T>,
        source: Option<String>,
        current: T,
        show: impl Fn(&T) -> String,
    ) -> Result<T, InputError> {
        match (dump, source) {
            (None, None) => {
                self.defaults.push(format!("{name} = {}", show(&current)));
                Ok(current)
            }
            (None, Some(src)) => {
                self.given.push(format!("{name} = {} ({src})", show(&current)));
                Ok(current)
            }
            (Some(d), None) => {
                self.taken.push(format!("{name} = {}", show(&d)));
                Ok(d)
            }
            (Some(d), Some(_)) if d == current => {
                self.taken.push(format!("{name} = {}", show(&d)));
                Ok(d)
            }
            (Some(d), Some(src)) if self.overriding => {
                self.overridden.push(format!(
                    "{name} = {} ({src}; the dump's {})",
                    show(&current),
                    show(&d)
                ));
                Ok(current)
            }
            (Some(d), Some(src)) => Err(InputError::new(
                src.clone(),
                format!(
                    "{} contradicts {name} = {} of the run '{}' continues: drop {src} to continue that run, or add {OVERRIDE} to run with {} from its state",
                    show(&current),
                    show(&d),
                    self.file,
                    show(&current)
                ),
            )),
        }
    }

    /// The one line that says where every value came from.
    fn line(&self, head: String, clock: &str) -> String {
        let mut parts = vec![head];
        let list = |what: &str, v: &[String]| format!("{what}: {}", v.join(", "));
        if !self.taken.is_empty() {
            parts.push(list("from the dump", &self.taken));
        }
        if !self.overridden.is_empty() {
            parts.push(list("overridden", &self.overridden));
        }
        if !self.given.is_empty() {
            parts.push(list("given", &self.given));
        }
        if !self.defaults.is_empty() {
            parts.push(list("defaults (the dump does not say)", &self.defaults));
        }
        parts.push(clock.to_string());
        parts.join("; ")
    }
}

fn num<T: Display>(v: &T) -> String {
    v.to_string()
}

/// Read the dump `path` and fill `scene` (and the dem settings in `options`) from it as the
/// module documentation says; the scene is resolved again (a failure names `--from`).
pub(super) fn restart(
    args: &RunArgs,
    scene: &mut Scene,
    options: &mut EngineOptions,
    path: &Path,
) -> Result<Restart, InputError> {
    check_from_flags(args)?;
    let dump = read_start(path)?;
    let file = path.display().to_string();
    let state = dump.state;
    let keys = dump.run;
    // An edited header is refused before anything is built on it (issue 24 item 8).
    keys.check(dump.cpp, dump.time).map_err(|why| {
        InputError::new(
            "--from",
            format!("'{file}' says {why}: the file was edited or is damaged"),
        )
    })?;
    let n = state.n();
    let mut t = Taker {
        file: &file,
        scene_file: scene_file_keys(args)?,
        overriding: args.override_dump,
        taken: Vec::new(),
        given: Vec::new(),
        defaults: Vec::new(),
        overridden: Vec::new(),
    };

    // N and the box are the dump's; a scene file that says otherwise is refused (one that
    // agrees is fine, so a scene file can restart its own run).
    let phi = match keys.phi {
        Some(p) if (p - state.phi()).abs() <= 1e-9 * p => p,
        Some(p) => {
            return Err(InputError::new(
                "--from",
                format!(
                    "'{file}' says phi={p}, but its N = {n} and box L = {} give phi = {}: the file was edited or is damaged",
                    state.box_length,
                    state.phi()
                ),
            ))
        }
        None => state.phi(),
    };
    if let Some((name, set)) = &t.scene_file {
        let disagree = |key: &str, theirs: String| {
            InputError::new(
                format!("{name}: {key}"),
                format!(
                    "{theirs} disagrees with '{file}' (N = {n}, phi = {phi}, L/d = {}): a run from a dump has the dump's N and box; remove {key} from the scene file (or --from)",
                    state.box_length
                ),
            )
        };
        // `scene` is resolved: the N that the file's n or l_over_d gives.
        for key in ["n", "l_over_d"] {
            if set.contains(key) && scene.n != Some(n) {
                let theirs = scene.n.map_or(String::new(), |m| m.to_string());
                return Err(disagree(key, format!("{key} (giving N = {theirs})")));
            }
        }
        if set.contains("phi") && (scene.phi - phi).abs() > 1e-9 * phi {
            return Err(disagree("phi", format!("phi = {}", scene.phi)));
        }
    }
    scene.n = Some(n);
    scene.l_over_d = None;
    scene.phi = phi;

    scene.e = t.take_key("e", keys.e, ("--e", args.e.is_some()), scene.e, num)?;
    scene.seed = t.take_key(
        "seed",
        keys.seed,
        ("--seed", args.initial.seed.is_some()),
        scene.seed,
        num,
    )?;
    // No flag sets these two: only the scene file can contradict the dump.
    let (rescale_every, melt_cpp) = (scene.rescale_every, scene.melt_cpp);
    scene.rescale_every = t.take_key(
        "rescale_every",
        keys.rescale_every,
        ("", false),
        rescale_every,
        num,
    )?;
    scene.melt_cpp = t.take_key("melt_cpp", keys.melt_cpp, ("", false), melt_cpp, num)?;

    // The engine: the dump's unless --backend names another.
    let dumped_engine = match keys.engine.as_deref() {
        None => None,
        Some(name) => Some(EngineKind::parse(name).ok_or_else(|| {
            InputError::new(
                "--from",
                format!("'{file}' says engine={name}, which is none of edmd, dem-cpu, dem-gpu"),
            )
        })?),
    };
    let asked_engine = match args.backend {
        EngineChoice::Auto => None,
        EngineChoice::Kind(k) => Some(k),
    };
    let engine = match (dumped_engine, asked_engine) {
        (None, _) => {
            t.take(
                "engine",
                None,
                asked_engine.map(|_| "--backend".to_string()),
                args.backend.name(),
                |s| s.to_string(),
            )?;
            None
        }
        (Some(d), asked) => {
            let chosen = t.take(
                "engine",
                Some(d),
                asked.map(|_| "--backend".to_string()),
                asked.unwrap_or(d),
                |k| k.name().to_string(),
            )?;
            (chosen == d).then_some(d)
        }
    };
    let runs_on = engine.or(asked_engine);
    // Soft spheres in contact overlap: a dem dump has such pairs, which edmd cannot start from
    // (`auto` with a dump that names no engine is checked as edmd, its usual choice).
    check_start_state(&state, "--from", &file, runs_on.is_some_and(|k| k.is_dem()))?;
    // The engine's options, where the dump's run was on the same kind of engine.
    let same_kind = |k: EngineKind| dumped_engine.is_none_or(|d| d.is_dem() == k.is_dem());
    if let Some(kind) = runs_on.filter(|k| same_kind(*k)) {
        if kind == EngineKind::Edmd {
            scene.tc = t.take(
                "tc",
                keys.tc,
                t.source("--tc", args.collapse.tc.is_some(), "tc"),
                scene.tc,
                show_tc,
            )?;
            let queue = match keys.queue.as_deref() {
                None => None,
                Some("calendar") => Some(QueueKind::Calendar),
                Some("heap") => Some(QueueKind::Heap),
                Some(other) => {
                    return Err(InputError::new(
                        "--from",
                        format!("'{file}' says queue={other}, which is neither calendar nor heap"),
                    ))
                }
            };
            scene.queue = t.take(
                "queue",
                queue,
                t.source("--queue", args.queue.is_some(), "queue"),
                scene.queue,
                |q| queue_name(*q).to_string(),
            )?;
            // The hold continues with the run it held (the dump says hold_shear=K2 only then);
            // a dump without the key leaves `--hold-shear` as given.
            scene.hold_shear = t.take(
                "hold_shear",
                keys.hold_shear.map(Some),
                t.source("--hold-shear", args.hold.hold_shear.is_some(), "hold_shear"),
                scene.hold_shear,
                |k| k.map_or_else(|| "off".to_string(), |k| k.to_string()),
            )?;
        } else {
            let defaults = DemSettings::from_options(None, None, None, None, kind)?;
            let precision = match keys.precision.as_deref() {
                None => None,
                Some(p) => Some(Precision::from_str(p, true).map_err(|_| {
                    InputError::new(
                        "--from",
                        format!("'{file}' says precision={p}, which is neither f32 nor f64"),
                    )
                })?),
            };
            let softness = t.take(
                "softness",
                keys.softness,
                t.source("--softness", options.softness.is_some(), ""),
                options.softness.unwrap_or(defaults.softness),
                num,
            )?;
            let steps = t.take(
                "steps_per_contact",
                keys.steps_per_contact,
                t.source(
                    "--steps-per-contact",
                    options.steps_per_contact.is_some(),
                    "",
                ),
                options
                    .steps_per_contact
                    .unwrap_or(defaults.steps_per_contact),
                num,
            )?;
            let precision = t.take(
                "precision",
                precision,
                t.source("--precision", options.precision.is_some(), ""),
                options.precision.unwrap_or(defaults.precision),
                |p| p.name().to_string(),
            )?;
            // The neighbour capacity is no physics: taken where the dump's run asked for one.
            if keys.max_neighbours.is_some() || options.max_neighbours.is_some() {
                options.max_neighbours = t
                    .take(
                        "max_neighbours",
                        keys.max_neighbours,
                        t.source("--max-neighbours", options.max_neighbours.is_some(), ""),
                        options.max_neighbours.unwrap_or(0),
                        num,
                    )
                    .map(Some)?;
            }
            options.softness = Some(softness);
            options.steps_per_contact = Some(steps);
            options.precision = Some(precision);
        }
    }

    // The clock: continued where the dump says where it was (cpp, time and the rescaling
    // factor, all three: without the factor its time and temperature cannot be continued). The
    // time and the factor are each (plain, ln): from the plain key where the dump wrote one,
    // else from its logarithm (a long run's, beyond f64's range).
    let both = |plain: Option<f64>, ln: Option<f64>| match (plain, ln) {
        (Some(p), l) => Some((p, l.unwrap_or(p.ln()))),
        (None, Some(l)) => Some((l.exp(), l)),
        (None, None) => None,
    };
    let show = |(p, l): (f64, f64)| {
        if crate::protocol::scales::fits(p, l) {
            format!("{p:.6e}")
        } else {
            format!("e^{l:.6}")
        }
    };
    let time = both(dump.time, keys.ln_time);
    let scale = both(keys.velocity_scale, keys.ln_velocity_scale);
    let clock = match (dump.cpp, time, scale) {
        (Some(cpp), Some(time), Some(scale)) => {
            scene.origin = Origin::continuing(&state, cpp, time, scale);
            format!(
                "continuing at cpp {cpp} (time {}, velocity scale {})",
                show(time),
                show(scale)
            )
        }
        (cpp, time, _) => {
            scene.origin = Origin::default();
            if cpp.is_some() || time.is_some() {
                "the count starts at cpp 0 (the dump has no velocity_scale, so its cpp and Time are not continued)".to_string()
            } else {
                "the count starts at cpp 0".to_string()
            }
        }
    };
    let end_source = t
        .source("--cpp", args.cpp.is_some(), "cpp")
        .unwrap_or_else(|| "--cpp".to_string());
    if scene.cpp <= scene.origin.cpp {
        return Err(InputError::new(
            end_source,
            format!(
                "{} is where the run ends, and '{file}' is already at cpp {}: a run from a dump continues its count, so give --cpp above {} (e.g. --cpp {} for {} more)",
                scene.cpp,
                scene.origin.cpp,
                scene.origin.cpp,
                scene.origin.cpp + scene.cpp,
                scene.cpp
            ),
        ));
    }
    let resolved = scene.clone().resolve().map_err(|e| {
        InputError::new(
            "--from",
            format!("'{file}' gives a scene that is refused: {e}"),
        )
    })?;
    *scene = resolved;
    let head = format!(
        "starting from {file} (N = {n}, phi = {:.6}; no melt)",
        scene.phi
    );
    let mut line = t.line(head, &clock);
    if keys.is_empty() {
        line.push_str(" (the dump carries no run keys: an older or a foreign file)");
    }
    line.push_str(&format!(", up to cpp {}", scene.cpp));
    Ok(Restart {
        state,
        engine,
        line,
    })
}

/// `--queue`'s value as the scene's.
pub(super) fn queue_kind(q: QueueArg) -> QueueKind {
    match q {
        QueueArg::Heap => QueueKind::Heap,
        QueueArg::Calendar => QueueKind::Calendar,
    }
}
