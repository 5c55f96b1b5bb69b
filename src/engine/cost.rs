//! `auto`'s cost model: predicted wall seconds per cpp of each engine for the scene, from rates
//! measured at several N (BENCHMARKS.md), the dem setting that fixes the accuracy asked for, the
//! cores and the adapter found; the engine the numbers favour wins, and the reason is one
//! sentence.
//!
//! edmd costs N/2 collisions per cpp at R(N) collisions per second on one core; a dem engine
//! N·S/ε particle-steps per cpp (S/ε steps per mean free time) at P(N) particle-steps per second.
//! Accuracy: edmd is exact; a dem run's error is set by (ε, S) (BENCHMARKS.md, "The trade: Pareto
//! front": ≤ 0.5% in the Haff rate at the defaults ε = 0.01, S = 20–30, about 1% at ε = 0.03,
//! S = 20, about 3.5% at ε = 0.1, S = 10), so the user asks for an accuracy by giving them (the
//! defaults otherwise) and the model prices the dem engines at that setting.
//!
//! Density: the rates were measured at φ = 0.05 ([`EDMD_RATES_PHI`]). Below it edmd's cell
//! crossings outnumber its collisions more and more (3λ/s per collision, the mean free path λ
//! over the cell side s, [`edmd_events_per_collision`]), so the admission scales edmd's figure by
//! [`edmd_density_factor`] (×18 at φ = 0.001 and N = 2000, ×6.8·10³ at φ = 10⁻⁷ and N = 100):
//! its printed estimate and its
//! time bound then hold for a dilute box too. `auto`'s comparison ([`choose`]) stays at the
//! measured density: a dem engine's cost per cpp does not fall with φ, but its springs do soften
//! (t_c = ε t_E grows as 1/φ), and below φ ≈ 6·10⁻⁴ the default ε is refused for its overlaps
//! (`protocol::dem::check_settings`), so an auto that priced edmd's crossings would pick there an
//! engine that cannot run.

use crate::protocol::engine::EngineKind;

/// edmd's collisions per second on one core against N: calendar queue, e = 0.4 rescaled every
/// cpp, φ = 0.05; it falls as the system outgrows the caches. Each row as
/// `scripts/calibrate-cost.sh` measures it (best of K interleaved rounds): N = 2·10³ … 10⁵
/// `bench --engines edmd --n N --phi 0.05 --e 0.4 --cpp 5 --repeats 3` per CPU second
/// (collisions_per_s / cpu_per_wall); N = 10⁶ the whole `run` process at e = 1 (`--cpp 4
/// --melt-cpp 2 --sample-every 2 --no-spectra`: 3·10⁶ collisions over its user + system
/// seconds, set-up included).
///
/// Measured 2026-12-25 06:24 UTC on the 2-core host, quiet (load 0.7–0.8), main d7afb3e: N =
/// 2·10³, 10⁴, 4.9·10⁴, 10⁵ at 9.95·10⁵, 7.9·10⁵, 3.3·10⁵, 2.5·10⁵, N = 10⁶ 1.2·10⁵ (3·10⁶
/// collisions in 25.6 s of user time). Checked with the script 2026-12-25 11:08–11:09 UTC,
/// commit b6f0d6b (branch `obs`; edmd as main c87cf76), K = 2, load 1.5–2.5: 9.2·10⁵, 7.2·10⁵,
/// 3.3·10⁵, 2.6·10⁵, 1.3·10⁵ (0.92, 0.92, 1.00, 1.03, 1.07 of these constants: none more than
/// 25% off, so none changed). A run at load 12–14 an hour earlier gave 0.71–0.75 at N ≥ 10⁴
/// (the load's shared caches, not the engine: docs/benchmarks-log.md, "The cost model's
/// recalibration tool"). Recalibrated after the day's engine changes (renumbering every 8th
/// rescale, the folded observers): the script twice, K = 3, 2026-12-25 11:55–11:59 UTC, main
/// 714463b, load 0.8–1.1 with nothing else running: best of 3 1.02·10⁶ / 9.3·10⁵, 8.1 / 8.3·10⁵,
/// **7.4 / 7.2·10⁵**, **3.2 / 4.7·10⁵**, 1.26 / 1.45·10⁵ at N = 2·10³ … 10⁶ (the rounds at
/// 4.9·10⁴ are bimodal, 3.1–3.4·10⁵ or 5.8–7.4·10⁵, in both runs). Changed: the two rows more
/// than 25% off, each to the lower of the two runs' best (the admission errs on the slow side).
/// Recalibrated after session 16's engine changes (the cells' occupancy bitmap, the branch-free
/// list scans): the script twice, K = 3, 2026-12-25 16:52–16:57 UTC, main adc73bf, load 1.0–1.3
/// with nothing else running: best of 3 1.16 / 1.18·10⁶, **1.05 / 1.03·10⁶**, 6.8 / 7.9·10⁵,
/// 3.95 / 3.65·10⁵, 1.47 / 1.32·10⁵ at N = 2·10³ … 10⁶ (1.16–1.18, 1.31–1.33, 0.95–1.10,
/// 1.14–1.23, 1.10–1.23 of the constants before). Changed: the one row more than 25% off in both
/// runs, N = 10⁴, to 1.0·10⁶ (the lower best, rounded down).
pub const EDMD_COLLISIONS_PER_S: &[(f64, f64)] = &[
    (2.0e3, 1.0e6),
    (1.0e4, 1.0e6),
    (4.9e4, 7.2e5),
    (1.0e5, 3.2e5),
    (1.0e6, 1.2e5),
];

/// The solids fraction edmd's rates ([`EDMD_COLLISIONS_PER_S`]) were measured at.
pub const EDMD_RATES_PHI: f64 = 0.05;

/// edmd's events per collision for `n` spheres at solids fraction `phi`: the collision and the
/// cell crossings between two collisions, 3λ/s. A sphere crosses the walls normal to each axis
/// at ⟨|v_k|⟩/s, 3⟨|v_k|⟩/s = 1.5⟨|v|⟩/s in all, and collides at ⟨|v|⟩/λ, two spheres to a
/// collision; λ = 1/(√2 π n χ(φ)) is Enskog's mean free path and s the side of edmd's cells for
/// that box (`edmd::sim::cells_per_side`, the one cell rule). Measured (N = 2000, φ = 0.01, 47
/// cells per side): 35 events per collision, as 1 + 3λ/s = 35.
pub fn edmd_events_per_collision(n: usize, phi: f64) -> f64 {
    let l = crate::state::box_length_for(n, phi);
    let per_side = crate::edmd::sim::cells_per_side(
        l,
        crate::edmd::sim::DEFAULT_MIN_CELL_SIDE,
        n,
        crate::cells::CELLS_PER_PARTICLE,
    )
    .unwrap_or(3);
    let side = l / f64::from(per_side);
    let density = 6.0 * phi / std::f64::consts::PI;
    let free_path = 1.0
        / (std::f64::consts::SQRT_2
            * std::f64::consts::PI
            * density
            * crate::theory::chi::chi(phi));
    let events = 1.0 + 3.0 * free_path / side;
    // A box so dilute that λ and s both overflow: no finite number of events.
    if events.is_nan() {
        f64::INFINITY
    } else {
        events
    }
}

/// The factor on edmd's cost per cpp at `phi` against the measured rates ([`EDMD_RATES_PHI`]):
/// the ratio of events per collision, at least 1. An upper bound in the dilute limit, where a
/// crossing (9 cells scanned) costs less than a collision (27, twice): measured 1–2.6× fewer
/// seconds than it predicts from φ = 10⁻⁷ to 10⁻³ (BENCHMARKS.md, "edmd: the cell cap"). Above
/// φ = 0.05 it is 1: fewer crossings there, but each collision scans fuller cells, and the
/// measured rates at φ = 0.15–0.30 are within 1.5× of those at 0.05.
pub fn edmd_density_factor(n: usize, phi: f64) -> f64 {
    (edmd_events_per_collision(n, phi) / edmd_events_per_collision(n, EDMD_RATES_PHI)).max(1.0)
}

/// dem-cpu's particle-steps per second on one thread against N (BENCHMARKS.md, dem-cpu, "The 2×
/// target met at every N", 2026-12-15, commit d023fe8, φ = 0.05, best of 3).
pub const DEM_CPU_PARTICLE_STEPS_PER_S: &[(f64, f64)] =
    &[(2.048e3, 1.20e8), (1.9652e4, 7.95e7), (2.02612e5, 6.39e7)];

/// dem-cpu's speed-up per added thread against N, from the same table's two-thread runs (two
/// threads over one: 1.10 at N = 2 048, 1.96 at 19 652, 1.75 at 202 612): small systems do not
/// fill two cores.
pub const DEM_CPU_THREAD_EFFICIENCY: &[(f64, f64)] =
    &[(2.048e3, 0.10), (1.9652e4, 0.96), (2.02612e5, 0.75)];

/// Particle-steps per second of dem-gpu on lavapipe (Mesa's software Vulkan driver), measured on
/// the 2-core build host (BENCHMARKS.md, dem-gpu, 2026-12-14/15: 0.7–1.45·10⁷ per wall second at
/// N = 2096–20 000, f32).
pub const LAVAPIPE_PARTICLE_STEPS_PER_S: f64 = 1.0e7;

/// Particle-steps per second **assumed** for dem-gpu on a hardware GPU: an estimate, not a
/// measurement (issue 6's target for an H100-class GPU at N = 10⁶, f32, from published GPU MD/DEM
/// figures, ≈ 1.5–3·10⁸ on older cards, and the H100's bandwidth); `scripts/gpu-check.sh`
/// measures it where a GPU is found.
pub const GPU_PARTICLE_STEPS_PER_S: f64 = 2.0e9;

/// The adapter dem-gpu would run on, as the cost model sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum AdapterProfile {
    /// No adapter (or a build without the `gpu` feature): dem-gpu cannot run.
    None,
    /// A software driver on the CPU cores (lavapipe): [`LAVAPIPE_PARTICLE_STEPS_PER_S`].
    Software,
    /// A hardware GPU with this many particle-steps per second (measured, or
    /// [`GPU_PARTICLE_STEPS_PER_S`] as the estimate), and whether the figure is measured.
    Hardware {
        /// Particle-steps per second.
        particle_steps_per_s: f64,
        /// Whether it was measured on this adapter (else the estimate).
        measured: bool,
    },
}

/// What the cost model is asked.
#[derive(Debug, Clone, PartialEq)]
pub struct CostQuery {
    /// Particles.
    pub n: usize,
    /// Softness ε of a dem run (the accuracy asked for, with `steps_per_contact`).
    pub softness: f64,
    /// Steps per contact S of a dem run.
    pub steps_per_contact: f64,
    /// CPU cores dem-cpu may use.
    pub cores: usize,
    /// The adapter found.
    pub adapter: AdapterProfile,
}

/// One engine's prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// The engine.
    pub engine: EngineKind,
    /// Predicted wall seconds per cpp.
    pub s_per_cpp: f64,
}

/// `auto`'s decision: the engine, every prediction, and why in one sentence.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The engine with the least predicted cost.
    pub engine: EngineKind,
    /// Every engine that can run, cheapest first.
    pub predictions: Vec<Prediction>,
    /// One sentence: the choice, then the figures behind it (`auto chose edmd, the fastest engine
    /// for N = 2096: predicted … s per cpp on edmd (…) against … s on dem-cpu (…) and …`).
    pub reason: String,
}

/// Piecewise-linear interpolation of `table` in (ln N, ln rate), constant beyond its ends (a
/// rate is not extrapolated past what was measured).
pub fn rate_at(table: &[(f64, f64)], n: f64) -> f64 {
    let (first, last) = (table[0], table[table.len() - 1]);
    if n <= first.0 {
        return first.1;
    }
    if n >= last.0 {
        return last.1;
    }
    let k = table
        .iter()
        .position(|p| p.0 >= n)
        .unwrap_or(table.len() - 1);
    let (a, b) = (table[k - 1], table[k]);
    if b.0 == n {
        return b.1;
    }
    let t = (n.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
    (a.1.ln() + t * (b.1.ln() - a.1.ln())).exp()
}

/// The predictions for `q` and the engine they favour.
pub fn choose(q: &CostQuery) -> Choice {
    let n = q.n as f64;
    let steps_per_cpp = q.steps_per_contact / q.softness;
    let edmd_rate = rate_at(EDMD_COLLISIONS_PER_S, n);
    let threads = 1.0 + (q.cores.max(1) - 1) as f64 * rate_at(DEM_CPU_THREAD_EFFICIENCY, n);
    let cpu_rate = rate_at(DEM_CPU_PARTICLE_STEPS_PER_S, n) * threads;
    let mut predictions = vec![
        Prediction {
            engine: EngineKind::Edmd,
            s_per_cpp: n / 2.0 / edmd_rate,
        },
        Prediction {
            engine: EngineKind::DemCpu,
            s_per_cpp: n * steps_per_cpp / cpu_rate,
        },
    ];
    let gpu = match q.adapter {
        AdapterProfile::None => None,
        AdapterProfile::Software => Some((LAVAPIPE_PARTICLE_STEPS_PER_S, "measured on lavapipe")),
        AdapterProfile::Hardware {
            particle_steps_per_s,
            measured,
        } => Some((
            particle_steps_per_s,
            if measured {
                "measured on this adapter"
            } else {
                "an estimate for a hardware GPU, not a measurement"
            },
        )),
    };
    if let Some((rate, _)) = gpu {
        predictions.push(Prediction {
            engine: EngineKind::DemGpu,
            s_per_cpp: n * steps_per_cpp / rate,
        });
    }
    // Cheapest first; edmd (exact) wins ties.
    predictions.sort_by(|a, b| a.s_per_cpp.total_cmp(&b.s_per_cpp));
    let best = predictions[0];
    // One sentence a researcher reads at a glance: the choice first, then its figures.
    // `unit`: "s per cpp" for the first figure, "s" for the ones compared with it.
    let figure = |p: &Prediction, unit: &str| match p.engine {
        EngineKind::Edmd => format!(
            "{:.2e} {unit} on edmd ({edmd_rate:.1e} collisions/s)",
            p.s_per_cpp
        ),
        EngineKind::DemCpu => format!(
            "{:.2e} {unit} on dem-cpu ({cpu_rate:.1e} particle-steps/s on {} cores)",
            p.s_per_cpp, q.cores
        ),
        EngineKind::DemGpu => format!(
            "{:.2e} {unit} on dem-gpu ({:.0e} particle-steps/s, {})",
            p.s_per_cpp,
            gpu.map_or(0.0, |g| g.0),
            gpu.map_or("", |g| g.1)
        ),
    };
    let others: Vec<String> = predictions[1..].iter().map(|p| figure(p, "s")).collect();
    let reason = format!(
        "auto chose {}, the fastest engine for N = {}: predicted {} against {}, the dem engines \
         at ε = {}, S = {} ({} steps per cpp){}.",
        best.engine.name(),
        q.n,
        figure(&best, "s per cpp"),
        others.join(" and "),
        q.softness,
        q.steps_per_contact,
        steps_per_cpp,
        if gpu.is_none() {
            "; no adapter for dem-gpu"
        } else {
            ""
        },
    );
    Choice {
        engine: best.engine,
        predictions,
        reason,
    }
}

/// One line on the dem-gpu speed the cost model assumes for an adapter: measured for a software
/// driver (lavapipe), an estimate for hardware. Quoted by `run` and `adapters`.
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

/// The profile of the adapter `name` would select (the best one when `None`), without opening a
/// device; [`AdapterProfile::None`] when there is none or the build has no `gpu` feature.
pub fn adapter_profile(name: Option<&str>) -> AdapterProfile {
    #[cfg(feature = "gpu")]
    {
        use crate::gpu::adapters::{enumerate, instance, select_adapter, DeviceKind};
        crate::gpu::quiet_vulkan_loader();
        let found: Vec<_> = enumerate(&instance()).into_iter().map(|a| a.1).collect();
        match select_adapter(&found, name) {
            Ok(c) if found[c.index].device_type == DeviceKind::Cpu => AdapterProfile::Software,
            Ok(_) => AdapterProfile::Hardware {
                particle_steps_per_s: GPU_PARTICLE_STEPS_PER_S,
                measured: false,
            },
            Err(_) => AdapterProfile::None,
        }
    }
    #[cfg(not(feature = "gpu"))]
    {
        let _ = name;
        AdapterProfile::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn query(n: usize, softness: f64, s: f64, cores: usize, adapter: AdapterProfile) -> CostQuery {
        CostQuery {
            n,
            softness,
            steps_per_contact: s,
            cores,
            adapter,
        }
    }

    const ESTIMATE: AdapterProfile = AdapterProfile::Hardware {
        particle_steps_per_s: GPU_PARTICLE_STEPS_PER_S,
        measured: false,
    };

    #[test]
    fn the_rate_tables_are_interpolated_in_log_log_and_held_constant_beyond_their_ends() {
        // The table's own rows (recalibrations change them; the rule is what is tested).
        let t = EDMD_COLLISIONS_PER_S;
        assert_eq!(rate_at(t, 100.0), t[0].1);
        assert_eq!(rate_at(t, 1.0e7), t[t.len() - 1].1);
        assert_eq!(rate_at(t, t[1].0), t[1].1);
        // Halfway in ln N between two rows: the geometric mean of their rates.
        let mid = (t[1].0 * t[2].0).sqrt();
        let want = (t[1].1 * t[2].1).sqrt();
        assert!((rate_at(EDMD_COLLISIONS_PER_S, mid) / want - 1.0).abs() < 1e-12);
    }

    /// The paper's systems at the validated accuracy (ε = 0.01, S = 30): edmd, whatever the
    /// adapter (BENCHMARKS.md, break-even: dem-cpu 15–30× slower, dem-gpu at the H100 estimate
    /// 1.2× slower at N = 2·10³).
    #[test]
    fn edmd_wins_the_papers_systems_at_the_validated_accuracy() {
        for adapter in [AdapterProfile::None, AdapterProfile::Software, ESTIMATE] {
            let c = choose(&query(2096, 0.01, 30.0, 2, adapter));
            assert_eq!(c.engine, EngineKind::Edmd, "{}", c.reason);
            assert!(
                c.reason
                    .starts_with("auto chose edmd, the fastest engine for N = 2096: predicted"),
                "{}",
                c.reason
            );
        }
    }

    /// At N = 2·10⁵ and a coarse accuracy (ε = 0.1, S = 10: about 3.5% in the Haff rate) dem-cpu
    /// on 2 cores is 0.4× edmd's cost (BENCHMARKS.md, break-even table); without an adapter it
    /// is chosen, and on one core it still is (0.8×).
    #[test]
    fn dem_cpu_wins_a_large_system_at_a_coarse_accuracy_without_a_gpu() {
        for cores in [1, 2] {
            let c = choose(&query(200_000, 0.1, 10.0, cores, AdapterProfile::None));
            assert_eq!(c.engine, EngineKind::DemCpu, "{}", c.reason);
            assert!(
                c.reason.starts_with("auto chose dem-cpu, the fastest"),
                "{}",
                c.reason
            );
        }
        // A software adapter does not change it: lavapipe is slower than dem-cpu.
        let c = choose(&query(200_000, 0.1, 10.0, 2, AdapterProfile::Software));
        assert_eq!(c.engine, EngineKind::DemCpu, "{}", c.reason);
    }

    /// With a hardware adapter at the estimate, dem-gpu overtakes edmd at large N even at the
    /// validated accuracy (0.44× at N = 2·10⁵, break-even table); the reason says the figure is an
    /// estimate.
    #[test]
    fn dem_gpu_wins_a_large_system_given_a_hardware_adapter_profile() {
        let c = choose(&query(200_000, 0.01, 20.0, 2, ESTIMATE));
        assert_eq!(c.engine, EngineKind::DemGpu, "{}", c.reason);
        assert!(c.reason.contains("estimate"), "{}", c.reason);
        // The same system without the adapter: edmd (dem-cpu is 8× slower at this accuracy).
        let c = choose(&query(200_000, 0.01, 20.0, 2, AdapterProfile::None));
        assert_eq!(c.engine, EngineKind::Edmd, "{}", c.reason);
    }

    /// edmd slows as N grows: its predicted cost per particle rises, so the break-even with
    /// dem-gpu moves to smaller N as N grows (at 2·10³ edmd, at 2·10⁵ dem-gpu, above).
    #[test]
    fn edmds_cost_per_particle_grows_with_n() {
        let per_particle = |n: usize| {
            let c = choose(&query(n, 0.01, 30.0, 1, AdapterProfile::None));
            let p = c.predictions.iter().find(|p| p.engine == EngineKind::Edmd);
            p.map_or(f64::NAN, |p| p.s_per_cpp / n as f64)
        };
        assert!(per_particle(100_000) > 2.5 * per_particle(2_000));
    }
}
