//! What a run will cost before it starts: wall time from the cost model of [`super::cost`] and
//! memory from measured bytes per particle, checked against a sane bound and the memory this
//! machine has free, so that `--cpp 1e30` or `--n 100000000` is refused with the figure (naming
//! the option) instead of running for ever or exhausting the machine.

use super::cost::{self, AdapterProfile, CostQuery};
use super::EngineOptions;
use crate::error::InputError;
use crate::protocol::engine::EngineKind;

/// Longest predicted wall time a run accepts: one year. Beyond it a run is a typo or a
/// misunderstanding of cpp (`--cpp 1e30` would take 10²⁷ s), never a plan.
pub const MAX_PREDICTED_S: f64 = 365.25 * 86_400.0;

/// A predicted wall time above this is said in one line before the run (one minute).
pub const NOTE_PREDICTED_S: f64 = 60.0;

/// Peak resident bytes per particle of a run on `kind`, measured:
/// - edmd: 290 B at N = 10⁷ (issue 19's measurement of VmHWM; cells, event queue, state);
/// - dem-cpu: the edmd melt (290 B, freed before the engine is built) and then the state twice
///   (2 × 48 B) plus the f64 engine's 205–241 B (TESTING.md, "dem extremes": VmHWM at N = 10⁶):
///   about 340 B, taken as 350;
/// - dem-gpu: on the host, the edmd melt (290 B) per replica of the batch (the device memory is
///   the adapter's, not checked here).
pub fn bytes_per_particle(kind: EngineKind) -> f64 {
    match kind {
        EngineKind::Edmd => 290.0,
        EngineKind::DemCpu => 350.0,
        EngineKind::DemGpu => 290.0,
    }
}

/// The memory this machine has available to a new allocation (`MemAvailable` of /proc/meminfo),
/// in bytes; `None` where /proc is not there.
pub fn mem_available_bytes() -> Option<f64> {
    crate::machine::mem_available_bytes()
}

/// Refuse a run of `n` particles on `kind` (`batch` replicas held at once) whose predicted peak
/// memory is above `available` bytes, naming `option` (the flag that set N).
pub fn check_memory(
    kind: EngineKind,
    n: usize,
    batch: usize,
    available: Option<f64>,
    option: &str,
) -> Result<(), InputError> {
    let need = bytes_per_particle(kind) * n as f64 * batch.max(1) as f64;
    match available {
        Some(free) if need > free => Err(InputError::new(
            option,
            format!(
                "N = {n}{} on {} needs about {:.1} GB ({:.0} bytes per particle, measured), and this machine has {:.1} GB available (MemAvailable): use fewer particles",
                if batch > 1 { format!(" × {batch} replicas") } else { String::new() },
                kind.name(),
                need / 1e9,
                bytes_per_particle(kind),
                free / 1e9
            ),
        )),
        _ => Ok(()),
    }
}

/// The predicted wall seconds per cpp of `kind` for `n` particles with `options` (the cost
/// model's prediction; dem-gpu at the adapter `--adapter` selects), or `None` where the model
/// has no figure (dem-gpu without an adapter).
pub fn predicted_s_per_cpp(options: &EngineOptions, kind: EngineKind, n: usize) -> Option<f64> {
    let settings = options.dem_settings(kind).ok()?;
    let adapter = if kind == EngineKind::DemGpu {
        cost::adapter_profile(options.adapter.as_deref())
    } else {
        AdapterProfile::None
    };
    let choice = cost::choose(&CostQuery {
        n,
        softness: settings.softness,
        steps_per_contact: settings.steps_per_contact,
        cores: std::thread::available_parallelism().map_or(1, |c| c.get()),
        adapter,
    });
    choice
        .predictions
        .iter()
        .find(|p| p.engine == kind)
        .map(|p| p.s_per_cpp)
}

/// Refuse a run whose predicted wall time (`cpp` collisions per particle, `replicas` run one
/// after another unless `batched`) is above [`MAX_PREDICTED_S`], naming `--cpp`; otherwise the
/// one line to print about the cost when it is above [`NOTE_PREDICTED_S`].
pub fn check_time(
    kind: EngineKind,
    s_per_cpp: Option<f64>,
    cpp: f64,
    replicas: usize,
    batched: bool,
) -> Result<Option<String>, InputError> {
    let Some(s_per_cpp) = s_per_cpp else {
        return Ok(None);
    };
    let runs = if batched { 1.0 } else { replicas.max(1) as f64 };
    let total = s_per_cpp * cpp * runs;
    let words = format!(
        "predicted {} on {} ({s_per_cpp:.2e} s per cpp from the cost model{})",
        duration_words(total),
        kind.name(),
        if runs > 1.0 {
            format!(", {replicas} replicas one after another")
        } else {
            String::new()
        }
    );
    if total > MAX_PREDICTED_S {
        return Err(InputError::new(
            "--cpp",
            format!("{cpp} cpp is {words}, beyond the one-year bound: ask for fewer cpp"),
        ));
    }
    Ok((total > NOTE_PREDICTED_S).then(|| format!("cost: {words}")))
}

/// A duration in the largest unit that keeps it readable ("3.2 h", "4.1e27 years").
pub fn duration_words(s: f64) -> String {
    let year = 365.25 * 86_400.0;
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 2.0 * 86_400.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s < year {
        format!("{:.1} days", s / 86_400.0)
    } else {
        format!("{:.2e} years", s / year)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_beyond_the_memory_available_is_refused_with_the_figure() {
        // 10⁸ particles on edmd: 290 B each is 29 GB, above 23 GB and below 64 GB.
        let err = check_memory(EngineKind::Edmd, 100_000_000, 1, Some(23e9), "--n").unwrap_err();
        assert_eq!(err.option, "--n");
        assert!(err.message.contains("29.0 GB"), "{err}");
        assert!(err.message.contains("23.0 GB"), "{err}");
        assert!(check_memory(EngineKind::Edmd, 100_000_000, 1, Some(64e9), "--n").is_ok());
        // A dem-gpu batch holds every replica's state on the host.
        assert!(check_memory(EngineKind::DemGpu, 10_000_000, 8, Some(20e9), "--n").is_err());
        assert!(check_memory(EngineKind::DemGpu, 10_000_000, 1, Some(20e9), "--n").is_ok());
        // Without /proc nothing is refused.
        assert!(check_memory(EngineKind::DemCpu, 100_000_000, 1, None, "--n").is_ok());
    }

    #[test]
    fn a_run_beyond_a_year_is_refused_and_a_long_one_is_said() {
        // edmd at N = 2096: 2096/2/6.0e5 = 1.75e-3 s per cpp.
        let s = 2096.0 / 2.0 / 6.0e5;
        let err = check_time(EngineKind::Edmd, Some(s), 1e30, 1, false).unwrap_err();
        assert_eq!(err.option, "--cpp");
        assert!(err.message.contains("years"), "{err}");
        assert_eq!(
            check_time(EngineKind::Edmd, Some(s), 400.0, 1, false).unwrap(),
            None
        );
        // 1e6 cpp: 1747 s, said in minutes; 8 replicas one after another: 8 times that.
        let note = check_time(EngineKind::Edmd, Some(s), 1e6, 1, false)
            .unwrap()
            .unwrap();
        assert!(note.contains("29.1 min"), "{note}");
        let note = check_time(EngineKind::Edmd, Some(s), 1e6, 8, false)
            .unwrap()
            .unwrap();
        assert!(note.contains("3.9 h"), "{note}");
        assert!(check_time(EngineKind::DemGpu, None, 1e30, 1, true)
            .unwrap()
            .is_none());
    }
}
