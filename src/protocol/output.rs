//! `result.json` and `timeseries.csv` of a run, with exactly the keys and columns of docs/output-contract.md
//! (other tools read them: extend, never rename).

use std::io::Write;
use std::path::Path;

use serde_json::{Map, Value};

use super::engine::{EngineKeys, EngineKind};
use super::{log_temperature_slope, mean_a2, scales, Row, RunRecord, Scene};

/// The crate version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git revision the binary was built from (set by build.rs; "unknown" outside a checkout).
pub fn git_rev() -> &'static str {
    option_env!("GRANHCS_GIT_REV").unwrap_or("unknown")
}

/// The detector's verdict on one mode, as `result.json`'s `vortex` and `cluster` hold it
/// (docs/output-contract.md): the keys of [`crate::detector::DetectorResult`], each `null` where
/// there is nothing to say, so that "no verdict" ([`Verdict::default`], a scene without spectra)
/// has the same four keys as a verdict.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    /// The mode went unstable; `None`: not judged.
    pub unstable: Option<bool>,
    /// cpp of the third consecutive excited sample.
    pub onset_cpp: Option<f64>,
    /// The averaged percent difference since onset.
    pub mean_pct_diff: Option<f64>,
    /// The excited shell at onset.
    pub shell: Option<usize>,
    /// Why `unstable` is `None` (issue 24 item 15); `None` where there is a verdict.
    pub withheld: Option<Withheld>,
}

/// Why a run has no verdict on a mode (docs/run.md "Verdicts").
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Withheld {
    /// The scene sampled no spectra.
    NoSpectra,
    /// Fewer particles than [`crate::detector::MIN_PARTICLES`].
    TooFewParticles,
    /// The run collapsed before the mode showed an instability: it is not known to be stable.
    Collapsed,
}

impl Verdict {
    /// The verdict an observer returned under `key` (the detector's keys), withheld where it
    /// would mean nothing (docs/run.md "Verdicts"): no observer returned one (a scene without
    /// spectra), the run has fewer than [`crate::detector::MIN_PARTICLES`] particles (`n`), or
    /// it `collapsed` before the mode went unstable.
    fn take(observers: &mut Map<String, Value>, key: &str, n: usize, collapsed: bool) -> Self {
        let found: Option<Verdict> = observers
            .remove(key)
            .and_then(|v| serde_json::from_value(v).ok());
        let Some(mut v) = found else {
            return Verdict {
                withheld: Some(Withheld::NoSpectra),
                ..Verdict::default()
            };
        };
        let why = if n < crate::detector::MIN_PARTICLES {
            Some(Withheld::TooFewParticles)
        } else if collapsed && v.unstable != Some(true) {
            Some(Withheld::Collapsed)
        } else {
            None
        };
        if why.is_some() {
            v.unstable = None;
            v.withheld = why;
        }
        v
    }
}

/// `result.json` (docs/output-contract.md), typed: the keys every engine has, then the engine's own keys and
/// the observers' (the detector's `vortex` and `cluster` have their fixed place; any other
/// observer's summary keys are appended). Serialised key for key as the contract says.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunResult {
    /// The engine that ran.
    pub engine: EngineKind,
    /// "cpu" for the CPU engines, else the wgpu adapter's name.
    pub adapter: String,
    /// Seed of the initial state.
    pub seed: u64,
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Particles.
    pub n: usize,
    /// Box side L/d (a scan's line: the grid value, the box in `l_over_d_actual`).
    pub l_over_d: f64,
    /// cpp reached after the melt.
    pub cpp_reached: f64,
    /// Whether inelastic collapse ended the run.
    pub collapsed: bool,
    /// Wall seconds of the whole run.
    pub wall_s: f64,
    /// The resolved scene.
    pub scene: Scene,
    /// The crate version.
    pub version: &'static str,
    /// The git revision of the build.
    pub git_rev: &'static str,
    /// The detector's vortex verdict (the default, all null, without spectra).
    pub vortex: Verdict,
    /// The detector's cluster verdict.
    pub cluster: Verdict,
    /// Collisions after the melt.
    pub collisions: u64,
    /// Collisions of the melt.
    pub melt_collisions: u64,
    /// Cells per side of the engine's grid.
    pub cells_per_side: u32,
    /// Physical time at the end; `None` (null) where it has left f64's range (`ln_time`).
    pub time: Option<f64>,
    /// The cumulative velocity rescale factor S at the end; `None` likewise.
    pub velocity_scale: Option<f64>,
    /// −d ln T/d cpp fitted over the whole run (docs/theory.md's haff_rate is the same quantity).
    pub haff_rate_measured: Option<f64>,
    /// Mean a2 from cpp 50 (or the end, if sooner) on.
    pub a2_mean: Option<f64>,
    /// Collisions per second of engine time (edmd: melt included; dem: the batch's).
    pub collisions_per_s: f64,
    /// Where the time went.
    pub timing: TimingKeys,
    /// The engine's own keys.
    #[serde(flatten)]
    pub engine_keys: EngineKeys,
    /// dem: particle-steps per second of engine time (the batch's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particle_steps_per_s: Option<f64>,
    /// ln of the physical time at the end, exact at any length (issue 24 item 7; null only at
    /// time 0).
    pub ln_time: Option<f64>,
    /// ln S at the end, exact at any length.
    pub ln_velocity_scale: f64,
    /// Every other observer's summary keys, in their order.
    #[serde(flatten)]
    pub observers: Map<String, Value>,
}

/// `timing` of result.json.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct TimingKeys {
    /// Seconds in the engine (edmd: melt included).
    pub events_s: f64,
    /// Seconds in observers.
    pub observers_s: f64,
    /// Seconds writing outputs.
    pub output_s: f64,
}

impl RunResult {
    /// The result of a finished run. `observer_keys` are what the observers returned at the end
    /// (the detector gives `vortex` and `cluster`); `wall_s` is the whole run's wall time.
    pub fn new(
        scene: &Scene,
        record: &RunRecord,
        observer_keys: Vec<(String, Value)>,
        wall_s: f64,
    ) -> Self {
        let mut observers: Map<String, Value> = observer_keys.into_iter().collect();
        let vortex = Verdict::take(&mut observers, "vortex", record.n, record.collapsed);
        let cluster = Verdict::take(&mut observers, "cluster", record.n, record.collapsed);
        let engine_s = record.timing.events_s;
        let per_s = |x: f64| if engine_s > 0.0 { x / engine_s } else { 0.0 };
        // This run's own collisions (a run continued from a dump counts on from the dump's).
        let own = record.collisions - scene.origin.collisions.min(record.collisions);
        let (collisions_per_s, particle_steps_per_s) = match &record.engine_keys {
            EngineKeys::Edmd { .. } => (per_s((own + record.melt_collisions) as f64), None),
            // For a batch: the whole batch's throughput (all replicas advance in the same steps).
            EngineKeys::Dem(d) => {
                let b = d.batch_replicas as f64;
                (
                    per_s(own as f64 * b),
                    Some(per_s(record.n as f64 * b * d.steps as f64)),
                )
            }
        };
        RunResult {
            engine: record.engine,
            adapter: record.adapter.clone(),
            seed: scene.seed,
            e: scene.e,
            phi: scene.phi,
            n: record.n,
            l_over_d: record.box_length,
            cpp_reached: record.cpp_reached,
            collapsed: record.collapsed,
            wall_s,
            scene: scene.clone(),
            version: VERSION,
            git_rev: git_rev(),
            vortex,
            cluster,
            collisions: record.collisions,
            melt_collisions: record.melt_collisions,
            cells_per_side: record.cells_per_side,
            time: scales::shown(record.time, record.ln_time),
            velocity_scale: scales::shown(record.velocity_scale, record.ln_velocity_scale),
            haff_rate_measured: log_temperature_slope(&record.rows, 0.0, f64::INFINITY).map(|s| -s),
            a2_mean: mean_a2(
                &record.rows,
                50.0_f64.min(record.cpp_reached),
                f64::INFINITY,
            ),
            collisions_per_s,
            timing: TimingKeys {
                events_s: record.timing.events_s,
                observers_s: record.timing.observers_s,
                output_s: record.timing.output_s,
            },
            engine_keys: record.engine_keys.clone(),
            particle_steps_per_s,
            ln_time: record.ln_time.is_finite().then_some(record.ln_time),
            ln_velocity_scale: record.ln_velocity_scale,
            observers,
        }
    }

    /// As a JSON object (what result.json holds).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
}

/// A line of `run --replicas`' replicas.jsonl: the keys `scan` writes that a replica has
/// (docs/output-contract.md), typed; the dem settings are null on edmd.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplicaLine {
    /// Replica number (its seed is the scene's plus this).
    pub replica: usize,
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Box side L/d.
    pub l_over_d: f64,
    /// Particles.
    pub n: usize,
    /// Seed.
    pub seed: u64,
    /// Engine.
    pub engine: EngineKind,
    /// Adapter.
    pub adapter: String,
    /// Whether inelastic collapse ended the run.
    pub collapsed: bool,
    /// cpp reached.
    pub cpp_reached: f64,
    /// The vortex verdict.
    pub vortex: Verdict,
    /// The cluster verdict.
    pub cluster: Verdict,
    /// dem: softness.
    pub softness: Option<f64>,
    /// dem: steps per contact.
    pub steps_per_contact: Option<f64>,
    /// dem: precision.
    pub precision: Option<crate::precision::Precision>,
    /// Measured cooling rate.
    pub haff_rate_measured: Option<f64>,
    /// Mean a2.
    pub a2_mean: Option<f64>,
    /// Wall seconds.
    pub wall_s: f64,
}

impl ReplicaLine {
    /// The line of replica `replica` with result `r`.
    pub fn new(r: &RunResult, replica: usize) -> Self {
        let dem = match &r.engine_keys {
            EngineKeys::Dem(d) => Some(d),
            EngineKeys::Edmd { .. } => None,
        };
        ReplicaLine {
            replica,
            e: r.e,
            phi: r.phi,
            l_over_d: r.l_over_d,
            n: r.n,
            seed: r.seed,
            engine: r.engine,
            adapter: r.adapter.clone(),
            collapsed: r.collapsed,
            cpp_reached: r.cpp_reached,
            vortex: r.vortex.clone(),
            cluster: r.cluster.clone(),
            softness: dem.map(|d| d.softness),
            steps_per_contact: dem.map(|d| d.steps_per_contact),
            precision: dem.map(|d| d.precision),
            haff_rate_measured: r.haff_rate_measured,
            a2_mean: r.a2_mean,
            wall_s: r.wall_s,
        }
    }
}

/// Build `result.json` as a JSON object (see [`RunResult`]).
pub fn result_json(
    scene: &Scene,
    record: &RunRecord,
    observer_keys: Vec<(String, Value)>,
    wall_s: f64,
) -> Value {
    RunResult::new(scene, record, observer_keys, wall_s).to_value()
}

/// Write `timeseries.csv`: cpp, physical time and temperature, a2, collisions, events, then the
/// observers' columns.
/// Written whole ([`crate::atomic::write_with`]): it replaces the file the run streamed.
pub fn write_timeseries(path: &Path, record: &RunRecord) -> std::io::Result<()> {
    crate::atomic::write_with(path, |mut w| {
        write_timeseries_header(&mut w, &record.columns)?;
        for r in &record.rows {
            write_timeseries_row(&mut w, r)?;
        }
        Ok(())
    })
}

/// The header line of `timeseries.csv`: the fixed columns, the observers' `columns`, then the
/// logarithms (added by issue 24 item 7, hence last).
pub fn write_timeseries_header(w: &mut impl Write, columns: &[String]) -> std::io::Result<()> {
    write!(w, "cpp,time,temperature,a2,collisions,events")?;
    for c in columns {
        write!(w, ",{c}")?;
    }
    writeln!(w, ",ln_time,ln_temperature")
}

/// One row of `timeseries.csv` (the same text whether streamed as the run goes or written at
/// the end).
pub fn write_timeseries_row(w: &mut impl Write, r: &Row) -> std::io::Result<()> {
    // A plain value that has left f64's range is an empty cell (docs/output-contract.md), never
    // the 0 or inf it has become; its logarithm is in the last columns.
    let cell = |x: f64, keep: bool| if keep { x.to_string() } else { String::new() };
    write!(
        w,
        "{},{},{},{},{},{}",
        r.cpp,
        cell(r.time, scales::fits(r.time, r.ln_time)),
        cell(r.temperature, scales::fits(r.temperature, r.ln_temperature)),
        r.a2,
        r.collisions,
        r.events
    )?;
    for v in &r.extra {
        write!(w, ",{v}")?;
    }
    // ln_time is -inf at time 0 (exact, and read back as such by Rust and Python).
    writeln!(w, ",{},{}", r.ln_time, r.ln_temperature)
}

/// Write `result.json` (pretty, keys in the order above), whole ([`crate::atomic::write`]).
pub fn write_result(path: &Path, result: &Value) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(result).map_err(std::io::Error::other)?;
    crate::atomic::write(path, (text + "\n").as_bytes())
}

/// The verdict in plain words, e.g. "stable to vortices; clusters from 140 cpp".
pub fn verdict(result: &RunResult) -> String {
    if result.collapsed {
        return format!(
            "inelastic collapse at {:.1} cpp: the run is excluded from statistics (try --tc)",
            result.cpp_reached
        );
    }
    let word = |v: &Verdict, noun: &str| -> String {
        match v.unstable {
            None if v.withheld == Some(Withheld::TooFewParticles) => format!(
                "{noun}: no verdict (N = {} is below the {} particles one needs, docs/run.md \"Verdicts\")",
                result.n,
                crate::detector::MIN_PARTICLES
            ),
            None => format!("{noun}: not measured (no spectra in this scene)"),
            Some(false) => format!("stable to {noun}"),
            Some(true) => match v.onset_cpp {
                Some(c) => format!("{noun} from {c:.0} cpp"),
                None => format!("unstable to {noun}"),
            },
        }
    };
    format!(
        "{}; {}",
        word(&result.vortex, "vortices"),
        word(&result.cluster, "clusters")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_verdict_serialises_as_the_untyped_one_did() {
        // "No verdict" was `{"unstable": null, "onset_cpp": null, "mean_pct_diff": null,
        // "shell": null}` built by hand; the typed default must give the same bytes, and a
        // detector's result must come back through the parse unchanged.
        let none =
            serde_json::to_string(&Verdict::take(&mut Map::new(), "vortex", 100, false)).unwrap();
        assert_eq!(
            none,
            r#"{"unstable":null,"onset_cpp":null,"mean_pct_diff":null,"shell":null,"withheld":"no_spectra"}"#
        );
        let detected = crate::detector::DetectorResult {
            unstable: true,
            onset_cpp: Some(140.0),
            mean_pct_diff: Some(12.5),
            shell: Some(2),
        };
        let value = serde_json::to_value(&detected).unwrap();
        let mut keys = Map::new();
        keys.insert("cluster".into(), value.clone());
        let typed = Verdict::take(&mut keys, "cluster", 100, false);
        let mut expected = value.clone();
        expected["withheld"] = Value::Null;
        assert_eq!(serde_json::to_value(&typed).unwrap(), expected);
        assert!(keys.is_empty());
        // Withheld: too few particles whatever the detector said; a collapse only where the
        // mode had not gone unstable (an instability seen before the collapse stands).
        keys.insert("cluster".into(), value.clone());
        let few = Verdict::take(&mut keys, "cluster", 2, false);
        assert_eq!(
            (few.unstable, few.withheld),
            (None, Some(Withheld::TooFewParticles))
        );
        keys.insert("cluster".into(), value.clone());
        let seen = Verdict::take(&mut keys, "cluster", 100, true);
        assert_eq!((seen.unstable, seen.withheld), (Some(true), None));
        let mut stable = value;
        stable["unstable"] = Value::Bool(false);
        keys.insert("cluster".into(), stable);
        let cut = Verdict::take(&mut keys, "cluster", 100, true);
        assert_eq!(
            (cut.unstable, cut.withheld),
            (None, Some(Withheld::Collapsed))
        );
    }
}
