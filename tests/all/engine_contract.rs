//! The engine contract, stamped out over every [`EngineKind`]: what any engine behind the
//! protocol's interface must do, checked through the one sequence every command uses
//! ([`EngineSpec::build`] → `run_engine` → [`Finished::result`], via `run_replicas`). A fourth
//! engine added to `EngineKind::ALL` and `contract_spec` gets every check here for free.
//!
//! - **Same start.** Every engine starts from the same melted state for a seed: N, the box and
//!   the melt's collisions agree.
//! - **Energy at e = 1.** With the rescaling to T0 the physical temperature T_engine/S² carries
//!   the kinetic energy; at e = 1 it must stay at T0. edmd is exact (round-off, bound 1e-9 on
//!   every sample). A soft-sphere engine holds a fluctuating part of the energy in its springs
//!   (the pairs in contact, about ε of the particles), which the kinetic temperature does not see:
//!   measured up to 1.05% at N = 250 and 0.5% at N = 1000 (ε = 0.01), so each sample is held to
//!   2e-2 and the drift, the mean of the last four samples over the mean of the four before (the
//!   same spring share in both), to 5e-3; f64 errs by ~2e-5 per contact (docs/extremes.md), ~1e-4
//!   over these 4 cpp, and a restitution of 0.99 instead of 1 would lose 1.3% between the halves.
//! - **The cpp clock.** The run ends at the cpp asked for, at most one check block past it on a
//!   dem engine (10 steps ≈ 10/(S/ε) cpp) and to the collision on edmd; the samples are at or
//!   past multiples of `sample_every`.
//! - **Haff.** At e = 0.8 the measured −d ln T/d cpp agrees with theory (docs/theory.md, first Sonine
//!   approximation: ζ/ω = 0.1200 + a₂ terms) within 6%: the theory's own error against edmd at
//!   this e is ~1% (tests/all/theory.rs, run_dem.rs's validation), a single short run of N = 500
//!   fits its slope to ~1–2% (ln T falls by 1.2 over 10 cpp, the noise of ln T per sample is
//!   √(2/3N) ≈ 0.04), and ε = 0.01 adds ≤ 0.5% (BENCHMARKS.md, the trade).
//! - **Result keys.** result.json holds the keys every engine has, plus exactly its engine's
//!   own (docs/output-contract.md): the sets of the golden files written at 688dfd3.

use granhcs_gpu::engine::{run_replicas, EngineSpec};
use granhcs_gpu::precision::Precision;
use granhcs_gpu::protocol::dem::DemSettings;
use granhcs_gpu::protocol::engine::EngineKind;
use granhcs_gpu::protocol::{ProtocolError, RunRecord, Scene, T0};
use serde_json::Value;

/// The dem settings of the contract: the validated defaults, f64 where the engine has it.
fn settings(precision: Precision) -> DemSettings {
    DemSettings::from_options(None, None, Some(precision), None, EngineKind::DemCpu).unwrap()
}

/// The engine `kind` for the contract, or `None` (with a skip line) where it cannot run here.
/// Returns the spec and the bounds on |T/T0 − 1| at e = 1 per sample and on the drift.
fn contract_spec(kind: EngineKind) -> Option<(EngineSpec, Bounds)> {
    match kind {
        EngineKind::Edmd => Some((EngineSpec::Edmd, (1e-9, 1e-9))),
        EngineKind::DemCpu => Some((
            EngineSpec::DemCpu(settings(Precision::F64)),
            SOFT_SPHERE_BOUNDS,
        )),
        EngineKind::DemGpu => gpu_spec(),
    }
}

/// Bounds on |T/T0 − 1| per sample and on the drift between the halves of an elastic run.
type Bounds = (f64, f64);

/// A soft-sphere engine's bounds in f64 (see the module documentation).
const SOFT_SPHERE_BOUNDS: Bounds = (2e-2, 5e-3);

#[cfg(feature = "gpu")]
fn gpu_spec() -> Option<(EngineSpec, Bounds)> {
    // Take the shared lock's check for an adapter (and its skip line); the engine opens its own
    // device.
    let ctx = crate::common::gpu_or_skip("engine contract: dem-gpu")?;
    let precision = if ctx.has_f64() {
        Precision::F64
    } else {
        Precision::F32
    };
    drop(ctx);
    let (ctx, _) = granhcs_gpu::engine::open_gpu(None, precision).unwrap();
    // f32 rounds the positions to ~1e-6 of L: its energy error per contact is ~50× f64's
    // (~5e-3 over these 4 cpp), which the drift bound then allows on top.
    let bound = if precision == Precision::F64 {
        SOFT_SPHERE_BOUNDS
    } else {
        (SOFT_SPHERE_BOUNDS.0, 2.0 * SOFT_SPHERE_BOUNDS.1)
    };
    Some((
        EngineSpec::DemGpu(settings(precision), std::sync::Arc::new(ctx)),
        bound,
    ))
}

#[cfg(not(feature = "gpu"))]
fn gpu_spec() -> Option<(EngineSpec, Bounds)> {
    None
}

/// One run of `scene` on `spec` through the shared sequence: the record and result.json.
fn run(spec: &EngineSpec, scene: &Scene) -> (RunRecord, Value) {
    let mut out = None;
    run_replicas(
        spec,
        std::slice::from_ref(scene),
        None,
        &mut |_| Vec::new(),
        &mut |_| {},
        |_, mut finished| -> Result<(), ProtocolError> {
            let result = finished.result(None)?.to_value();
            out = Some((finished.record, result));
            Ok(())
        },
    )
    .unwrap();
    out.unwrap()
}

fn scene(e: f64, n: usize, cpp: f64, sample_every: f64) -> Scene {
    Scene {
        e,
        phi: 0.05,
        n: Some(n),
        cpp,
        sample_every,
        seed: 7,
        spectra: false,
        ..Scene::default()
    }
    .resolve()
    .unwrap()
}

/// The keys of a golden result.json.
fn golden_keys(dir: &str) -> Vec<String> {
    let path = crate::common::source_dir()
        .join("tests/golden/688dfd3")
        .join(dir)
        .join("result.json");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

fn contract(kind: EngineKind) {
    let Some((spec, (energy_bound, drift_bound))) = contract_spec(kind) else {
        eprintln!("engine contract: {}: skipped here", kind.name());
        return;
    };
    let name = kind.name();

    // Same start, energy at e = 1, the clock.
    let elastic = scene(1.0, 1000, 4.0, 0.5);
    let (record, result) = run(&spec, &elastic);
    let (edmd, _) = run(&EngineSpec::Edmd, &elastic);
    assert_eq!(record.n, edmd.n, "{name}: N");
    assert_eq!(record.box_length, edmd.box_length, "{name}: box");
    assert_eq!(record.melt_collisions, edmd.melt_collisions, "{name}: melt");
    assert_eq!(record.engine, kind, "{name}: engine");
    for row in &record.rows {
        assert!(
            (row.temperature / T0 - 1.0).abs() < energy_bound,
            "{name}: T/T0 = {} at cpp {} (bound {energy_bound})",
            row.temperature / T0,
            row.cpp
        );
    }
    let mean = |rows: &[granhcs_gpu::protocol::Row]| {
        rows.iter().map(|r| r.temperature).sum::<f64>() / rows.len() as f64
    };
    let drift = mean(&record.rows[5..9]) / mean(&record.rows[1..5]) - 1.0;
    assert!(
        drift.abs() < drift_bound,
        "{name}: T drifts by {drift:.2e} at e = 1 (bound {drift_bound})"
    );
    let block = if kind.is_dem() {
        let d = spec.dem_settings().unwrap();
        10.0 * d.softness / d.steps_per_contact * 1.5
    } else {
        2.0 / record.n as f64
    };
    assert!(
        record.cpp_reached >= elastic.cpp && record.cpp_reached <= elastic.cpp + block,
        "{name}: reached {} for {} (block {block})",
        record.cpp_reached,
        elastic.cpp
    );
    assert_eq!(record.rows.len(), 9, "{name}: samples at 0, 0.5, …, 4 cpp");
    for (k, row) in record.rows.iter().enumerate() {
        let at = k as f64 * elastic.sample_every;
        assert!(
            row.cpp >= at - 1e-12 && row.cpp <= at + block,
            "{name}: sample {k} at {} cpp",
            row.cpp
        );
    }

    // Result keys: the common ones and the engine's own, as in the golden files.
    let golden = match kind {
        EngineKind::Edmd => "run-edmd",
        EngineKind::DemCpu => "run-demcpu",
        EngineKind::DemGpu => "run-demgpu",
    };
    // 688dfd3's keys, plus only those the contract gained since (golden.rs's ADDED).
    let mut keys: Vec<String> = result
        .as_object()
        .unwrap()
        .keys()
        .filter(|k| !crate::golden::ADDED.iter().any(|(n, _)| n == k))
        .cloned()
        .collect();
    keys.sort();
    assert_eq!(keys, golden_keys(golden), "{name}: result.json keys");
    assert_eq!(result["engine"], name);

    // Haff.
    let cooling = scene(0.8, 500, 10.0, 1.0);
    let (_, result) = run(&spec, &cooling);
    let measured = result["haff_rate_measured"].as_f64().unwrap();
    let theory = granhcs_gpu::theory::haff::haff_rate(0.8);
    assert!(
        (measured / theory - 1.0).abs() < 0.06,
        "{name}: Haff rate {measured:.5} against theory {theory:.5}"
    );
    eprintln!(
        "engine contract: {name}: |T/T0 − 1| ≤ {:.1e} and drift {drift:.1e} at e = 1, Haff {measured:.5} (theory {theory:.5})",
        record
            .rows
            .iter()
            .map(|r| (r.temperature / T0 - 1.0).abs())
            .fold(0.0, f64::max)
    );
}

macro_rules! contract_tests {
    ($($test:ident => $kind:expr),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                contract($kind);
            }
        )*
        /// Every engine kind has its contract test above.
        #[test]
        fn every_engine_kind_has_a_contract_test() {
            let stamped = [$($kind),*];
            for kind in EngineKind::ALL {
                assert!(stamped.contains(&kind), "{} has no contract test", kind.name());
            }
        }
    };
}

contract_tests! {
    edmd_keeps_the_engine_contract => EngineKind::Edmd,
    dem_cpu_keeps_the_engine_contract => EngineKind::DemCpu,
    dem_gpu_keeps_the_engine_contract => EngineKind::DemGpu,
}
