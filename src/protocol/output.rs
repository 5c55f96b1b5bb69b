//! `result.json` and `timeseries.csv` of a run, with exactly the keys and columns of DESIGN §6
//! (other tools read them: extend, never rename).

use std::io::Write;
use std::path::Path;

use serde_json::{json, Map, Value};

use super::dem::DemSettings;
use super::{log_temperature_slope, mean_a2, RunRecord, Scene};

/// The crate version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git revision the binary was built from (set by build.rs; "unknown" outside a checkout).
pub fn git_rev() -> &'static str {
    option_env!("GRANHCS_GIT_REV").unwrap_or("unknown")
}

/// The detector fields of `result.json` when no detector ran (a scene without spectra).
pub fn no_verdict() -> Value {
    json!({"unstable": null, "onset_cpp": null, "mean_pct_diff": null, "shell": null})
}

/// What a dem result adds to result.json.
#[derive(Debug)]
pub struct DemKeys {
    /// Adapter name ("cpu" for dem-cpu).
    pub adapter: String,
    /// Time step.
    pub dt: f64,
    /// The dem options.
    pub settings: DemSettings,
    /// Replicas advanced together (the GPU batch; 1 on dem-cpu).
    pub batch: usize,
}

/// Turn edmd's result keys into a dem result's (DESIGN §6: `steps`, `dt`, `softness`,
/// `steps_per_contact`, `precision`, …); shared by `run` and `scan`
/// (`engine`: `dem-cpu` or `dem-gpu`).
pub fn insert_dem_keys(m: &mut Map<String, Value>, record: &RunRecord, d: &DemKeys, engine: &str) {
    m.insert("engine".into(), json!(engine));
    m.insert("adapter".into(), json!(d.adapter));
    for k in ["events", "queue", "tc"] {
        m.remove(k);
    }
    m.insert("steps".into(), json!(record.events));
    m.insert("dt".into(), json!(d.dt));
    m.insert("softness".into(), json!(d.settings.softness));
    m.insert(
        "steps_per_contact".into(),
        json!(d.settings.steps_per_contact),
    );
    m.insert("precision".into(), json!(d.settings.precision.name()));
    m.insert("max_neighbours".into(), json!(d.settings.max_neighbours));
    m.insert("batch_replicas".into(), json!(d.batch));
    m.insert("melt_engine".into(), json!("edmd"));
    let engine_s = record.timing.events_s;
    let (ps, cs) = if engine_s > 0.0 {
        (
            (record.n * d.batch) as f64 * record.events as f64 / engine_s,
            record.collisions as f64 * d.batch as f64 / engine_s,
        )
    } else {
        (0.0, 0.0)
    };
    // For a batch: the whole batch's throughput (all replicas advance in the same steps).
    m.insert("particle_steps_per_s".into(), json!(ps));
    m.insert("collisions_per_s".into(), json!(cs));
}

/// Build `result.json`. `observer_keys` are what the observers returned at the end (the detector
/// gives `vortex` and `cluster`); `wall_s` is the whole run's wall time.
pub fn result_json(
    scene: &Scene,
    record: &RunRecord,
    observer_keys: Vec<(String, Value)>,
    wall_s: f64,
) -> Value {
    let mut extra: Map<String, Value> = observer_keys.into_iter().collect();
    let vortex = extra.remove("vortex").unwrap_or_else(no_verdict);
    let cluster = extra.remove("cluster").unwrap_or_else(no_verdict);
    let mut m = Map::new();
    m.insert("engine".into(), json!("edmd"));
    // No GPU adapter: edmd runs on one CPU core.
    m.insert("adapter".into(), json!("cpu"));
    m.insert("seed".into(), json!(scene.seed));
    m.insert("e".into(), json!(scene.e));
    m.insert("phi".into(), json!(scene.phi));
    m.insert("n".into(), json!(record.n));
    m.insert("l_over_d".into(), json!(record.box_length));
    m.insert("cpp_reached".into(), json!(record.cpp_reached));
    m.insert("collapsed".into(), json!(record.collapsed));
    m.insert("wall_s".into(), json!(wall_s));
    m.insert(
        "scene".into(),
        serde_json::to_value(scene).unwrap_or(Value::Null),
    );
    m.insert("version".into(), json!(VERSION));
    m.insert("git_rev".into(), json!(git_rev()));
    m.insert("vortex".into(), vortex);
    m.insert("cluster".into(), cluster);
    m.insert("collisions".into(), json!(record.collisions));
    m.insert("events".into(), json!(record.events));
    m.insert("melt_collisions".into(), json!(record.melt_collisions));
    m.insert("tc".into(), json!(scene.tc));
    m.insert("queue".into(), json!(record.queue));
    m.insert("cells_per_side".into(), json!(record.cells_per_side));
    m.insert("time".into(), json!(record.time));
    m.insert("velocity_scale".into(), json!(record.velocity_scale));
    // −d ln T/d cpp fitted over the whole run (THEORY.md's haff_rate is the same quantity).
    m.insert(
        "haff_rate_measured".into(),
        json!(log_temperature_slope(&record.rows, 0.0, f64::INFINITY).map(|s| -s)),
    );
    m.insert(
        "a2_mean".into(),
        json!(mean_a2(
            &record.rows,
            50.0_f64.min(record.cpp_reached),
            f64::INFINITY
        )),
    );
    m.insert(
        "collisions_per_s".into(),
        json!(if record.timing.events_s > 0.0 {
            (record.collisions + record.melt_collisions) as f64 / record.timing.events_s
        } else {
            0.0
        }),
    );
    m.insert(
        "timing".into(),
        json!({
            "events_s": record.timing.events_s,
            "observers_s": record.timing.observers_s,
            "output_s": record.timing.output_s,
        }),
    );
    for (k, v) in extra {
        m.insert(k, v);
    }
    Value::Object(m)
}

/// Write `timeseries.csv`: cpp, physical time and temperature, a2, collisions, events, then the
/// observers' columns.
pub fn write_timeseries(path: &Path, record: &RunRecord) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(w, "cpp,time,temperature,a2,collisions,events")?;
    for c in &record.columns {
        write!(w, ",{c}")?;
    }
    writeln!(w)?;
    for r in &record.rows {
        write!(
            w,
            "{},{},{},{},{},{}",
            r.cpp, r.time, r.temperature, r.a2, r.collisions, r.events
        )?;
        for v in &r.extra {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}

/// Write `result.json` (pretty, keys in the order above).
pub fn write_result(path: &Path, result: &Value) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(result).map_err(std::io::Error::other)?;
    std::fs::write(path, text + "\n")
}

/// The verdict in plain words, e.g. "stable to vortices; clusters from 140 cpp".
pub fn verdict(result: &Value) -> String {
    if result["collapsed"].as_bool() == Some(true) {
        return format!(
            "inelastic collapse at {:.1} cpp: the run is excluded from statistics (try --tc)",
            result["cpp_reached"].as_f64().unwrap_or(0.0)
        );
    }
    let word = |key: &str, noun: &str| -> String {
        let r = &result[key];
        match r["unstable"].as_bool() {
            None => format!("{noun}: not measured (no spectra in this scene)"),
            Some(false) => format!("stable to {noun}"),
            Some(true) => match r["onset_cpp"].as_f64() {
                Some(c) => format!("{noun} from {c:.0} cpp"),
                None => format!("unstable to {noun}"),
            },
        }
    };
    format!(
        "{}; {}",
        word("vortex", "vortices"),
        word("cluster", "clusters")
    )
}
