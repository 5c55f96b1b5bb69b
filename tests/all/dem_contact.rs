//! The soft-sphere contact law and its calibration (docs/model.md §4): what velocity Verlet does to the
//! restitution over the contact phase, and that the calibrated γ puts the phase average on e.

use granhcs_gpu::dem::calibration::{
    calibrate, contact_time_for_softness, enskog_collision_rate, phase_stats, phase_stats_at,
    CalibrationError, CALIBRATION_PHASES, CALIBRATION_TOLERANCE,
};
use granhcs_gpu::dem::contact_law::SpringDashpot;

/// Any contact time: with t_c fixed to S steps everything is scale free in t_c (k ∝ 1/t_c²,
/// γ ∝ 1/t_c, dt ∝ t_c), so the value only sets the units. 0.02 is the order of ε = 0.01 at φ = 0.05.
const T_C: f64 = 0.02;

#[test]
fn uncalibrated_velocity_verlet_at_e_0_4_and_s_50_gives_the_documented_phase_range() {
    // docs/model.md §4: at e = 0.4, S = 50, velocity Verlet gives 0.390–0.405 over the phase, mean
    // ≈ 0.3965 (and LAMMPS in.collide, one phase: 0.405). Quoted to three decimals, hence the
    // half-unit tolerances on the ends and ±5e-4 on the mean.
    let law = SpringDashpot::nominal(0.4, T_C);
    let stats = phase_stats::<f64>(law.k, law.gamma, T_C / 50.0, CALIBRATION_PHASES).unwrap();
    assert!((stats.mean - 0.3965).abs() < 5e-4, "{stats:?}");
    assert!((stats.min - 0.390).abs() < 1e-3, "{stats:?}");
    assert!((stats.max - 0.405).abs() < 1e-3, "{stats:?}");
    // The uncalibrated bias is larger than the calibration tolerance by a factor ~35: that is why
    // the calibration exists.
    assert!(0.4 - stats.mean > 30.0 * CALIBRATION_TOLERANCE);
}

#[test]
fn f32_and_f64_both_calibrate_to_1e_4_at_several_e_and_s() {
    // docs/model.md §4: the phase-averaged restitution equals e within 1e-4 in both precisions. The
    // calibration re-measures its own result; here the result is measured again independently of
    // its bookkeeping (a fresh phase scan with twice the phases).
    for (e, s) in [
        (0.4, 10.0),
        (0.4, 50.0),
        (0.8, 20.0),
        (0.999, 50.0),
        (0.05, 50.0),
    ] {
        let c64 = calibrate::<f64>(e, T_C, s).unwrap();
        let c32 = calibrate::<f32>(e, T_C, s).unwrap();
        for (c, mean) in [
            (
                c64,
                phase_stats::<f64>(c64.k, c64.gamma, c64.dt, 2 * CALIBRATION_PHASES)
                    .unwrap()
                    .mean,
            ),
            (
                c32,
                phase_stats::<f32>(c32.k, c32.gamma, c32.dt, 2 * CALIBRATION_PHASES)
                    .unwrap()
                    .mean,
            ),
        ] {
            assert!(
                (mean - e).abs() < CALIBRATION_TOLERANCE,
                "e = {e}, S = {s}, {}: phase mean {mean}",
                c.precision
            );
            // The two precisions need the same correction to within the f32 noise of e̅ (~1e-5
            // relative over the phase), far below the correction itself (~1% at S = 50).
        }
        assert!(
            (c64.gamma_factor() - c32.gamma_factor()).abs() < 2e-3,
            "e = {e}, S = {s}: f64 {} f32 {}",
            c64.gamma_factor(),
            c32.gamma_factor()
        );
    }
}

#[test]
fn the_phase_averaged_restitution_does_not_depend_on_impact_speed_or_direction() {
    // The linear law is scale free: doubling the speed doubles δ at every step, so e(phase) is
    // exactly speed independent, and rotating the line of centres only changes round-off. A
    // speed-dependent law (Hertz, or a clamped dashpot) would fail this by ≫ 1e-9.
    let c = calibrate::<f64>(0.4, T_C, 50.0).unwrap();
    let reference = phase_stats_at::<f64>(c.k, c.gamma, c.dt, 256, 1.0, [1.0, 0.0, 0.0]).unwrap();
    for (v0, dir) in [
        (0.1, [1.0, 0.0, 0.0]),
        (10.0, [1.0, 0.0, 0.0]),
        (1.0, [0.3, -0.8, 0.52]),
        (3.7, [-0.1, 0.2, -0.97]),
    ] {
        let stats = phase_stats_at::<f64>(c.k, c.gamma, c.dt, 256, v0, dir).unwrap();
        assert!(
            (stats.mean - reference.mean).abs() < 1e-9,
            "v0 = {v0}, direction {dir:?}: {} vs {}",
            stats.mean,
            reference.mean
        );
        assert!((stats.min - reference.min).abs() < 1e-9);
        assert!((stats.max - reference.max).abs() < 1e-9);
    }
}

#[test]
fn the_phase_spread_shrinks_like_one_over_s() {
    // docs/model.md §4: the spread over the phase shrinks like 1/S (the last step's dashpot impulse
    // γ·dt·e appears or not). Fit log(spread) = a + p·log S over S = 10, 20, 50, 100: measured
    // p = −1.07 (the O(1/S²) terms steepen it slightly at S = 10). Tolerance ±0.15 in p: a
    // 1/S² law (p = −2) or a constant (p = 0) fails by far.
    let ss = [10.0, 20.0, 50.0, 100.0];
    let spreads: Vec<f64> = ss
        .iter()
        .map(|&s| calibrate::<f64>(0.4, T_C, s).unwrap().calibrated.spread())
        .collect();
    let xs: Vec<f64> = ss.iter().map(|s: &f64| s.ln()).collect();
    let ys: Vec<f64> = spreads.iter().map(|s| s.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / 4.0, ys.iter().sum::<f64>() / 4.0);
    let p = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    assert!((p + 1.0).abs() < 0.15, "exponent {p}, spreads {spreads:?}");
    // And S·spread stays within a factor 1.3 across the range (a second reading of "like 1/S").
    let scaled: Vec<f64> = ss.iter().zip(&spreads).map(|(s, w)| s * w).collect();
    let (lo, hi) = scaled.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    });
    assert!(hi / lo < 1.3, "S·spread = {scaled:?}");
}

#[test]
fn the_contact_lasts_t_c_within_one_step_at_every_phase() {
    // The spring sets t_c = π/ω; the discrete contact (steps whose force evaluation sees an
    // overlap) must last t_c to within one step at every phase, with the calibrated law. The
    // calibration moves γ by −3.3% at S = 10 (−0.9% at S = 50) with k fixed, which lengthens
    // π/ω by 0.28% (0.07%) of t_c: 0.03 dt at S = 10, 0.04 dt at S = 50; bound 0.05 dt.
    for s in [10.0, 50.0] {
        let c = calibrate::<f64>(0.4, T_C, s).unwrap();
        let t_c_law = c.law().contact_time().unwrap();
        assert!((t_c_law - T_C).abs() < 0.05 * c.dt, "S = {s}: {t_c_law}");
        for j in 0..64 {
            let phase = (j as f64 + 0.5) / 64.0;
            let o =
                crate::common::calibrated_collision::<f64>(&c, [1.0, 0.0, 0.0], phase, [0.0; 3]);
            let duration = o.contact_steps as f64 * c.dt;
            assert!(
                (duration - T_C).abs() <= c.dt * (1.0 + 1e-9),
                "S = {s}, phase {phase}: {} steps",
                o.contact_steps
            );
        }
    }
}

#[test]
fn the_softness_sets_t_c_through_the_enskog_collision_time() {
    // 1/t_E = 4√π n χ √T0 with n = 6φ/π, χ = (1 − φ/2)/(1 − φ)³. At φ = 0.05: n = 0.0954930,
    // χ = 0.975/0.857375 = 1.137192, 4√π = 7.089815, so 1/t_E = 0.769910 (hand evaluation, 6
    // digits). docs/peers/lammps.md quotes ε = 0.0363 for its t_c = τ_mf/50 at
    // φ = 0.05, i.e. t_c·ω_E with τ_mf = 1/(√2 π n).
    let rate = enskog_collision_rate(0.05, 1.0);
    assert!((rate - 0.769910).abs() < 2e-6, "{rate}");
    let n = 6.0 * 0.05 / std::f64::consts::PI;
    let tau_mf = 1.0 / (2f64.sqrt() * std::f64::consts::PI * n);
    assert!(((tau_mf / 50.0) * rate - 0.0363).abs() < 1e-4);
    // ε ∝ t_c and t_E ∝ 1/√T0.
    let t_c = contact_time_for_softness(0.01, 0.05, 1.0);
    assert!((t_c * rate - 0.01).abs() < 1e-15);
    assert!((contact_time_for_softness(0.01, 0.05, 4.0) - 0.5 * t_c).abs() < 1e-15);
}

#[test]
fn impossible_calibrations_are_refused_with_the_option_to_change() {
    let too_few = calibrate::<f64>(0.4, T_C, 2.0).unwrap_err();
    assert!(matches!(too_few, CalibrationError::TooFewSteps { .. }));
    assert!(too_few.to_string().contains("--steps-per-contact"));
    assert!(matches!(
        calibrate::<f64>(1.2, T_C, 50.0),
        Err(CalibrationError::Restitution { .. })
    ));
    assert!(calibrate::<f64>(0.4, 0.0, 50.0)
        .unwrap_err()
        .to_string()
        .contains("--softness"));
}

#[test]
#[ignore = "report: prints the calibration table (γ factors, phase spreads) for BENCHMARKS/notes, ~2 s"]
fn print_calibration_table() {
    // cargo test --release --no-default-features --test all print_calibration_table -- --ignored --nocapture
    for e in [0.05, 0.4, 0.8, 0.999] {
        for s in [10.0, 20.0, 50.0, 100.0] {
            for (name, c) in [
                ("f64", calibrate::<f64>(e, T_C, s)),
                ("f32", calibrate::<f32>(e, T_C, s)),
            ] {
                match c {
                    Ok(c) => println!(
                        "e={e} S={s} {name}: gamma/gamma_nom={:.6} mean={:.6} spread={:.5} [{:.5}, {:.5}] uncalibrated mean={:.5} [{:.5}, {:.5}] contact steps {}-{}",
                        c.gamma_factor(),
                        c.calibrated.mean,
                        c.calibrated.spread(),
                        c.calibrated.min,
                        c.calibrated.max,
                        c.nominal.mean,
                        c.nominal.min,
                        c.nominal.max,
                        c.calibrated.contact_steps_min,
                        c.calibrated.contact_steps_max
                    ),
                    Err(err) => println!("e={e} S={s} {name}: {err}"),
                }
            }
        }
    }
}
