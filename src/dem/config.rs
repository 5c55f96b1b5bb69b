//! The settings of a soft-sphere run shared by both engines (dem-cpu, dem-gpu): [`DemConfig`] and
//! the defaults of `run`, `scan` and `bench`, each with its reason and where it was measured
//! (BENCHMARKS.md, docs/trade/trade.md, docs/extremes.md), the default skin ([`auto_skin`]) and
//! the overlap stop ([`MAX_OVERLAP`]).
//!
//! ## Default skin (measured)
//! The best skin grows with the distance a particle moves per step and shrinks with the density
//! (a rebuild costs about 7 steps at N = 2096; a longer list costs every step in proportion to
//! n·(d + skin)³), so it is not one number. Minimising rebuild cost ∝ v·dt/s plus list cost
//! ∝ n·(1 + s)³ gives s² ∝ v·dt/n for small s, so the default is [`auto_skin`]:
//! s = 3.45·√(√T0·dt/n), fitted to the measured optimum at φ = 0.05, ε = 0.01 and within 1% of the
//! best time at every φ and ε measured, where any fixed skin loses 10–25% somewhere. The
//! measurements (time per step against the skin, and the recheck on the fused path):
//! docs/benchmarks-log.md, "Neighbour-list skin and rebuild policy"; the command is the ignored
//! test `measure_time_per_step_against_skin` in tests/all/dem_cpu.rs.

/// The default softness ε = t_c/t_E of `run` and `bench` (`--softness`), chosen from the trade
/// (BENCHMARKS.md, "The trade: Pareto front"; docs/trade/trade.md): at N = 2096, φ = 0.05,
/// e = 0.4, pooled over S, ε = 0.01 is −0.7% in the Haff rate (−0.5% for S ≤ 50) and −0.2% in
/// the collision frequency ν against edmd, where ε = 0.03 is a resolved −0.8% in both (ν's
/// deficit repeats in both engines and both runs) and ε = 0.1 −3%; ε ≤ 0.003 gains < 0.4% for
/// 3× the cost. The trade's own cheapest-within-2% rule picks ε = 0.03; the default keeps
/// ε = 0.01 for ν, the clock of every observable.
pub const DEFAULT_SOFTNESS: f64 = 0.01;

/// The default steps per contact S of `run`, `scan` and `bench` (`--steps-per-contact`), from two
/// measurements. The trade (BENCHMARKS.md, "The trade: Pareto front"; docs/trade/trade.md) and
/// the S sweep at ε = 0.01 (BENCHMARKS.md, "Against S"): S = 10…100 made no resolved difference
/// to the Haff rate, a2 or the collision frequency (the calibration fixes the phase-mean
/// restitution at every S ≥ 6), and the cost is ∝ S. The extremes (docs/extremes.md,
/// [`crate::dem::calibration::MAX_RELATIVE_PHASE_SPREAD`]): the realised restitution of a single
/// collision spreads over the contact phase ∝ 1/S, and the least S that keeps that spread within
/// ±12.5% is 26 at e = 0.05 and 25 at e = 0.999 (9–16 in between). S = 30 is the round value
/// above both: quiet at every e from 0.05 to 0.999 and 1.7× cheaper than the earlier 50. (The
/// trade alone would allow 20, which warns at the extreme e.) The engine's own
/// [`DemConfig::default`] keeps S = 50, the setting of the kernel-level tests.
pub const DEFAULT_STEPS_PER_CONTACT: f64 = 30.0;

/// A fixed skin (units of d) for tests and explicit setups: the measured optimum at φ = 0.05,
/// ε = 0.01, S = 50. Runs from a [`DemConfig`] use [`auto_skin`] unless a skin is given.
pub const DEFAULT_SKIN: f64 = 0.2;

/// Coefficient of [`auto_skin`], fitted to the measured best skin 0.18 at φ = 0.05, ε = 0.01,
/// S = 50 (dt = 2.60e-4, n = 0.0955): 0.18/√(2.60e-4/0.0955).
pub const AUTO_SKIN_COEFFICIENT: f64 = 3.45;

/// The default skin (units of d) for time step `dt`, number density `n` (per d³) and temperature
/// `t0`: 3.45·√(√T0·dt/n), clamped to [0.05, 1]. See the module documentation for the measurement.
pub fn auto_skin(dt: f64, n: f64, t0: f64) -> f64 {
    (AUTO_SKIN_COEFFICIENT * (t0.sqrt() * dt / n).sqrt()).clamp(0.05, 1.0)
}

/// Largest overlap accepted, as a fraction of d. A head-on pair at 8√T0 (a one-in-10⁶ tail speed)
/// overlaps by 8√T0·t_c/π times 0.69 at e = 0.4 (1 at e → 1): 0.23 d (0.33 d) at ε = 0.1,
/// φ = 0.05, the softest setting the validation uses, so 0.4 d is outside normal operation there
/// and still well before spheres pass through each other. At lower φ the same ε means a longer
/// t_c and larger overlaps, and this stop is what tells the user to lower `--softness`.
pub const MAX_OVERLAP: f64 = 0.4;

/// Settings of a soft-sphere run (dem-cpu and dem-gpu alike).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemConfig {
    /// Coefficient of restitution e ∈ (0, 1].
    pub e: f64,
    /// Softness ε = t_c/t_E at T0 (`--softness`).
    pub softness: f64,
    /// Steps per contact S: dt = t_c/S (`--steps-per-contact`).
    pub steps_per_contact: f64,
    /// Neighbour-list skin in units of d; `None` picks [`auto_skin`].
    pub skin: Option<f64>,
    /// The temperature the run starts at and is rescaled to.
    pub t0: f64,
    /// Rescale velocities to T0 at each check (false: let the gas cool, for tests of Haff's law
    /// in physical time and of energy conservation).
    pub rescale: bool,
    /// Steps between checks (reductions, NaN/overlap checks, rescaling). T falls by about
    /// (1−e²)/3·ε/S per step, 5.6e-5 at e = 0.4, ε = 0.01, S = 50, so 10 steps keep T within
    /// 6e-4 of T0.
    pub check_every: u64,
}

impl Default for DemConfig {
    fn default() -> Self {
        Self {
            e: 0.4,
            softness: 0.01,
            steps_per_contact: 50.0,
            skin: None,
            t0: 1.0,
            rescale: true,
            check_every: 10,
        }
    }
}
