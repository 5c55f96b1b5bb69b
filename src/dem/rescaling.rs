//! How often the soft-sphere engines rescale velocities to T0: as seldom as the softness allows,
//! because each rescale of a soft-sphere gas costs energy (issue 19 item 5, docs/extremes.md
//! "Why dem cooled at e = 1").
//!
//! Rescaling all velocities by one factor s is an exact symmetry for hard spheres (it re-labels
//! time). For springs it is exact only if the stiffness is rescaled by s² too; the engines keep
//! k (that keeps the softness), so the elastic energy P = Σ ½kδ² of the contacts open at the
//! rescale is not scaled with the kinetic energy K. With the factor from K alone, s² = K0/K,
//! and K = K0 + P_prev − P between rescales at e = 1, so s² − 1 ≈ (P − P_prev)/K0: each rescale
//! leaves the reconstructed physical temperature a bias −E[(P − P_prev)²]/(2 K0²) < 0, a drift
//! proportional to the number of rescales. Rescaling at every check (10 steps, about 300 times a
//! cpp at ε = 0.01, S = 30) made an elastic gas of N = 300 lose 0.1% of T per cpp (measured:
//! `measure_the_cooling_at_e_1_against_its_candidate_causes` in tests/all/extremes.rs) and made
//! e = 0.99 cool 8–11% faster than edmd.
//!
//! A rescale is needed only to keep the softness ε = t_c/t_E ∝ √T near its asked value. So the
//! engines rescale once T can have fallen by [`RESCALE_TEMPERATURE_STEP`] (from Haff's law per
//! step, (1 − e²)/3 · ε/S), and at least once per [`MAX_CPP_BETWEEN_RESCALES`] cpp (10), never more
//! often than at every check. The rest of the bias, the part of P·(s² − 1) linear in the cooling,
//! is a fixed fraction ⟨P⟩/K0 (about ε/2, 0.5% at ε = 0.01) of the cooling, whatever the interval.

/// The fall of T between two rescales (1%): ε changes by half of it, which moves no measured
/// rate beyond the trade table's scatter (docs/trade/trade.md: ε from 0.003 to 0.03 at S = 30
/// agree within 1%).
pub const RESCALE_TEMPERATURE_STEP: f64 = 0.01;

/// The longest interval between rescales, in collisions per particle: at e = 1 nothing needs a
/// rescale (T stays), and each rescale biases the energy by about −Var(P)/KE², measured near
/// 1e-5 at N = 300, ε = 0.01 (`an_elastic_dem_run_conserves_its_total_energy_through_the_rescalings`
/// in tests/all/extremes.rs), ∝ ε/N. One rescale per 10 cpp keeps that bias at 1e-6 per cpp.
pub const MAX_CPP_BETWEEN_RESCALES: f64 = 10.0;

/// Steps between rescales for restitution `e`, softness ε and S steps per contact, a multiple
/// of `check_every` (at least one check): the steps in which T falls by
/// [`RESCALE_TEMPERATURE_STEP`] at Haff's rate (1 − e²)/3 per cpp, with S/ε steps per cpp (the
/// mean free time t_E is t_c/ε = S·dt/ε), capped at [`MAX_CPP_BETWEEN_RESCALES`] cpp.
pub fn rescale_interval(e: f64, softness: f64, steps_per_contact: f64, check_every: u64) -> u64 {
    let check_every = check_every.max(1);
    let steps_per_cpp = steps_per_contact / softness;
    let haff_per_cpp = (1.0 - e * e) / 3.0;
    let cpp = if haff_per_cpp > 0.0 {
        (RESCALE_TEMPERATURE_STEP / haff_per_cpp).min(MAX_CPP_BETWEEN_RESCALES)
    } else {
        MAX_CPP_BETWEEN_RESCALES
    };
    let checks = (cpp * steps_per_cpp / check_every as f64).floor();
    // The float-to-int cast saturates (NaN to 0), so an absurd input still gives one check.
    (checks as u64).max(1) * check_every
}

/// Whether a check at step `step` (steps counted from the engine's start) rescales, for the
/// interval `interval` (steps) and checks every `check_every` steps: the check that falls within
/// the first `check_every` steps of each multiple of the interval. Checks come every
/// `check_every` steps (plus one at the end of an advance), so every window of that length holds
/// one, and the interval is kept whatever step an advance starts at. A pure function of the step,
/// so that dem-cpu and dem-gpu (whose host decides before the checks run on the device) rescale
/// at the same checks.
pub fn rescales_at(step: u64, interval: u64, check_every: u64) -> bool {
    step % interval.max(1) < check_every.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_follows_haff_and_is_capped_at_one_cpp() {
        // S/ε = 3000 steps per cpp. e = 0.4: Haff 0.28 per cpp, 1% in 0.0357 cpp = 107 steps,
        // floored to checks of 10: 100. e = 0.99: 1.51 cpp = 4523 steps, floored: 4520.
        // e = 0.9999: 150 cpp, capped at 10 cpp = 30 000. e = 1: 30 000.
        assert_eq!(rescale_interval(0.4, 0.01, 30.0, 10), 100);
        assert_eq!(rescale_interval(0.99, 0.01, 30.0, 10), 4520);
        assert_eq!(rescale_interval(0.9999, 0.01, 30.0, 10), 30_000);
        assert_eq!(rescale_interval(1.0, 0.01, 30.0, 10), 30_000);
        // e = 0.05 at ε = 0.1, S = 5 (50 steps per cpp): 0.03 cpp is 1.5 steps, so every check.
        assert_eq!(rescale_interval(0.05, 0.1, 5.0, 10), 10);
        assert_eq!(rescale_interval(0.4, f64::NAN, 30.0, 10), 10);
    }

    #[test]
    fn one_check_in_each_interval_rescales_whatever_the_start() {
        for start in [0u64, 3, 7, 10] {
            let rescaled: Vec<u64> = (1..=100)
                .map(|k| start + 10 * k)
                .filter(|&t| rescales_at(t, 100, 10))
                .collect();
            assert_eq!(rescaled.len(), 10, "start {start}: {rescaled:?}");
            assert!(rescaled.windows(2).all(|w| w[1] - w[0] == 100));
        }
        // Interval 1: every check.
        assert!((1..50).all(|t| rescales_at(t, 1, 10)));
    }
}
