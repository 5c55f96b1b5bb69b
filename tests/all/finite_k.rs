//! Transport at finite k (docs/finite-k.md): the mode densities by phase tables against the
//! naive sums, the correlator and estimators on synthetic linear processes whose rates are known,
//! equipartition in a short elastic run, the measured-input theory against the plain one, and
//! `transport`'s refusals. The long physical validations are `#[ignore = "validation: …"]`
//! (docs/finite-k.md §7 records their last results).

use granhcs_gpu::cli::transport::TransportArgs;
use granhcs_gpu::engine::transport::measure;
use granhcs_gpu::finite_k::correlator::Correlator;
use granhcs_gpu::finite_k::estimators::{
    exponential_rate, integral_rate, longitudinal_modes, Window,
};
use granhcs_gpu::finite_k::fields::{fields, naive_fields, ModeField, ModeSet};
use granhcs_gpu::theory::measured_transport::{
    evaluate_measured_transport, heat_combination, MeasuredInputs,
};
use granhcs_gpu::theory::{evaluate, haff, measured::ZetaScope, Sonine};
use rand::{Rng, SeedableRng};
use rustfft::num_complex::Complex64;

/// The t quantile the command hands to the driver.

#[test]
fn the_mode_densities_by_phase_tables_equal_the_naive_sums() {
    let mut state = granhcs_gpu::state::initial_state(300, 0.1, 1.0, 7).unwrap();
    // A mean flow and a non-unit temperature: the fields are in the state's thermal units.
    for v in &mut state.velocities {
        *v = *v * 1.7 + glam::DVec3::new(0.2, 0.0, 0.0);
    }
    let set = ModeSet::up_to(9).unwrap();
    assert_eq!(
        set.k2,
        vec![1, 2, 3, 4, 5, 6, 8, 9],
        "|n|^2 = 7 has no mode"
    );
    assert_eq!(
        (0..3).map(|g| set.modes_in(g)).collect::<Vec<_>>(),
        vec![3, 6, 4],
        "the ±k pairs of |n|^2 = 1, 2, 3"
    );
    let fast = fields(&state, &set).unwrap();
    let slow = naive_fields(&state, &set).unwrap();
    // Round-off of N = 300 terms of order 1 each: 1e-10 is far above it, far below any error.
    let close = |a: Complex64, b: Complex64| (a - b).norm() < 1e-10 * (1.0 + b.norm());
    for (m, (f, s)) in fast.iter().zip(&slow).enumerate() {
        assert!(close(f.rho, s.rho), "rho of mode {m}");
        assert!(close(f.energy, s.energy), "energy of mode {m}");
        assert!(close(f.j_long, s.j_long), "j_long of mode {m}");
        for c in 0..3 {
            assert!(close(f.j_perp[c], s.j_perp[c]), "j_perp of mode {m}");
        }
        // j⊥ is transverse.
        let k = set.modes[m];
        let dot: Complex64 = (0..3).map(|c| f.j_perp[c] * k[c] as f64).sum();
        assert!(dot.norm() < 1e-9, "j_perp·k = {dot} for mode {m}");
    }
}

/// The shell-1 fields of the dense growth sampler (`first_shell_fields`, the cheap shell-1 sum)
/// are the general `fields` of |n|² = 1 to round-off: the same state with a mean flow and a
/// non-unit temperature as above; 1e-10 for the same reason.
#[test]
fn first_shell_fields_are_the_general_fields_of_shell_one() {
    let mut state = granhcs_gpu::state::initial_state(300, 0.1, 1.0, 7).unwrap();
    for v in &mut state.velocities {
        *v = *v * 1.7 + glam::DVec3::new(0.2, 0.0, 0.0);
    }
    let set = ModeSet::up_to(1).unwrap();
    let general = fields(&state, &set).unwrap();
    let shell1 = granhcs_gpu::spectra::first_shell_modes(&state).unwrap();
    let (amps, cheap) =
        granhcs_gpu::finite_k::fields::first_shell_fields(&state, state.temperature()).unwrap();
    assert_eq!(amps, shell1, "the shell-1 amplitudes it comes from");
    assert_eq!(cheap.len(), 3, "the three |n|^2 = 1 modes");
    let close = |a: Complex64, b: Complex64| (a - b).norm() < 1e-10 * (1.0 + b.norm());
    for (m, (f, g)) in cheap.iter().zip(&general).enumerate() {
        assert!(close(f.rho, g.rho), "rho of mode {m}: {} {}", f.rho, g.rho);
        assert!(close(f.energy, g.energy), "energy of mode {m}");
        assert!(close(f.j_long, g.j_long), "j_long of mode {m}");
        for c in 0..3 {
            assert!(close(f.j_perp[c], g.j_perp[c]), "j_perp of mode {m}");
        }
    }
}

/// One standard normal deviate (Box–Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// A stationary linear process x(t + Δ) = A x(t) + noise with C(0) = I, for A = exp(MΔ) of the
/// normal matrix M = diag(−Γ_h) ⊕ [[−Γ_s, −ω], [ω, −Γ_s]] (one real mode and a damped pair),
/// and an independent transverse pair decaying at Γ⊥: `samples` samples of `modes` modes.
fn synthetic(
    modes: usize,
    samples: usize,
    dt: f64,
    (g_perp, g_heat, g_sound, w): (f64, f64, f64, f64),
    seed: u64,
) -> Correlator {
    let set = ModeSet::up_to(1).unwrap();
    assert_eq!(set.modes.len(), 3);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut corr = Correlator::new(set, 1, 60);
    let (ap, ah, asd) = (
        (-g_perp * dt).exp(),
        (-g_heat * dt).exp(),
        (-g_sound * dt).exp(),
    );
    let (c, s) = ((w * dt).cos(), (w * dt).sin());
    // Each mode: real and imaginary parts run the same real process independently.
    let mut x = vec![[[0.0f64; 5]; 2]; modes];
    for _ in 0..samples {
        for m in x.iter_mut() {
            for part in m.iter_mut() {
                let z: Vec<f64> = (0..5).map(|_| normal(&mut rng)).collect();
                let [p1, p2, h, s1, s2] = *part;
                // C(0) = I is kept by noise of variance 1 − a² (A is a contraction: normal M).
                part[0] = ap * p1 + (1.0 - ap * ap).sqrt() * z[0];
                part[1] = ap * p2 + (1.0 - ap * ap).sqrt() * z[1];
                part[2] = ah * h + (1.0 - ah * ah).sqrt() * z[2];
                part[3] = asd * (c * s1 - s * s2) + (1.0 - asd * asd).sqrt() * z[3];
                part[4] = asd * (s * s1 + c * s2) + (1.0 - asd * asd).sqrt() * z[4];
            }
        }
        let fields: Vec<ModeField> = (0..3)
            .map(|m| {
                let z = |i: usize| Complex64::new(x[m][0][i], x[m][1][i]);
                ModeField {
                    rho: z(2),
                    energy: z(3),
                    // The correlator correlates i·j∥: give j∥ = −i·x so that i·j∥ = x.
                    j_long: Complex64::new(0.0, -1.0) * z(4),
                    j_perp: [z(0), z(1), Complex64::new(0.0, 0.0)],
                }
            })
            .collect();
        corr.push(fields);
    }
    corr
}

#[test]
fn the_correlator_and_estimators_recover_the_rates_of_a_known_linear_process() {
    // Γ⊥ = 0.3, Γ_h = 0.25, sound −0.2 ± 0.5i per unit time, sampled every 0.25 over 40 000
    // samples of 3 modes (re and im parts apart). Expected scatter: C(t)/C(0) over T = 10⁴ with
    // 2·3·2 = 12 independent transverse series has a standard error ≈ √(1/(12ΓT)) ≈ 0.005, so the
    // slope of ln r over the window t ∈ [1, ln(1/0.15)/Γ ≈ 6.3] is good to ≈ (0.005/0.15)/5 ≈
    // 0.007, 2% of Γ⊥. The tolerance, 8%, is four such errors.
    let dt = 0.25;
    let corr = synthetic(3, 40_000, dt, (0.3, 0.25, 0.2, 0.5), 11);
    let c = corr.correlations();
    let w = Window {
        from: 1.0,
        floor: 0.15,
    };
    let perp = exponential_rate(dt, &c.perp[0], w).unwrap();
    assert!((perp.rate / 0.3 - 1.0).abs() < 0.08, "{perp:?}");
    // For a single exponential the integral route agrees; its trapezoid bias (ΓΔ)²/12 is 0.05%.
    let int = integral_rate(dt, &c.perp[0], 0.05, perp.rate).unwrap();
    assert!((int / 0.3 - 1.0).abs() < 0.08, "{int}");
    // C⊥(0) = ⟨|z|²⟩ = 2 per polarisation (unit variance of the real and the imaginary part,
    // N = 1), known to ≈ 1/√(12·ΓT) ≈ 0.5%: 5% is ten such errors.
    assert!((c.perp[0][0] / 2.0 - 1.0).abs() < 0.05, "{}", c.perp[0][0]);
    let long = longitudinal_modes(dt, &c.long[0], w);
    let (h, g, f) = (
        long.heat.unwrap().rate,
        long.sound_damping.unwrap().rate,
        long.sound_frequency.unwrap().rate,
    );
    // The same scatter argument with 6 series per variable: about 3% each; 12% is four.
    assert!((h / 0.25 - 1.0).abs() < 0.12, "heat {h}");
    assert!((g / 0.2 - 1.0).abs() < 0.12, "sound damping {g}");
    assert!((f / 0.5 - 1.0).abs() < 0.12, "sound frequency {f}");
}

/// 3×3 matrix product.
fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|l| a[i][l] * b[l][j]).sum();
        }
    }
    c
}

/// exp(m) by its Taylor series (‖m‖ ≲ 0.5 here: 30 terms are exact to round-off).
fn mat_exp(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut sum = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut term = sum;
    for n in 1..30 {
        term = mat_mul(&term, m).map(|r| r.map(|x| x / n as f64));
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += term[i][j];
            }
        }
    }
    sum
}

#[test]
fn the_heat_combination_of_the_theorys_own_cooling_matrix_is_returned_by_the_estimators() {
    // Issue 26 item 1 / docs/finite-k.md §4: a linear process driven by white noise whose
    // generator is the theory's own longitudinal matrix M(k) of the HCS, ζ terms included
    // (modified Sonine, e = 0.25, φ = 0.10, k = 2π/10: eigenvalues −0.067 and −0.622 ± 0.384i
    // per cpp), and a transverse current at the theory's s⊥ = ζ/2 − νk² (−0.105 per cpp), run
    // through the same correlator, estimators and jackknife as `transport`, must give back
    // κ*C_p − μ* = 0.787 and η* = 1.281 (the theory's). Regression: C(t) = e^{Mt}C(0) for any
    // stationary noise, so the estimators are exact up to the noise; the check is against four
    // of their own jackknife standard errors over 8 replicas, and those errors must be small
    // (below 5% of the value, which 8 × 5000 cpp gives: the slow real mode, 1/0.067 = 15 cpp,
    // has ≈ 2700 independent stretches over 3 modes × 2 parts × 8 replicas) so that the test
    // can fail.
    use granhcs_gpu::finite_k::analysis::{analyse, Clock, ReplicaRun, Settings};
    let (e, phi, l) = (0.25, 0.1, 10.0);
    let c = evaluate(e, phi, Sonine::Modified);
    let h = c.hydro();
    let k = 2.0 * std::f64::consts::PI / l;
    let dt = 0.25;
    // Per cpp: M/ω; one step of Δ cpp is A = exp(MΔ/ω).
    let m = h
        .longitudinal_matrix(k)
        .map(|r| r.map(|x| x * dt / h.omega));
    let a = mat_exp(&m);
    let a_perp = (h.s_transverse_per_cpp(k) * dt).exp();
    let clock = Clock {
        omega: h.omega,
        cooling_rate: h.zeta / h.omega,
        contact: None,
    };
    let set = ModeSet::up_to(1).unwrap();
    let runs: Vec<ReplicaRun> = (0..8)
        .map(|r| {
            let mut rng = rand::rngs::StdRng::seed_from_u64(100 + r);
            let mut corr = Correlator::new(set.clone(), 1, 200);
            // Each mode's real and imaginary parts: a longitudinal triple (unit isotropic noise;
            // the stationary C(0) is whatever it makes) and two transverse components.
            let mut x = vec![[[0.0f64; 5]; 2]; 3];
            for step in 0..(20_000 + 4_000) {
                for md in x.iter_mut() {
                    for part in md.iter_mut() {
                        let z: Vec<f64> = (0..5).map(|_| normal(&mut rng)).collect();
                        let old = [part[2], part[3], part[4]];
                        for i in 0..3 {
                            part[2 + i] = (0..3).map(|j| a[i][j] * old[j]).sum::<f64>() + z[2 + i];
                        }
                        let q = (1.0 - a_perp * a_perp).sqrt();
                        part[0] = a_perp * part[0] + q * z[0];
                        part[1] = a_perp * part[1] + q * z[1];
                    }
                }
                // 4000 steps (1000 cpp, 15 times the slowest relaxation) to forget the start.
                if step < 4_000 {
                    continue;
                }
                let fields: Vec<ModeField> = (0..3)
                    .map(|md| {
                        let zc = |i: usize| Complex64::new(x[md][0][i], x[md][1][i]);
                        ModeField {
                            rho: zc(2),
                            energy: zc(3),
                            // i·j∥ is the third variable.
                            j_long: Complex64::new(0.0, -1.0) * zc(4),
                            j_perp: [zc(0), zc(1), Complex64::new(0.0, 0.0)],
                        }
                    })
                    .collect();
                corr.push(fields);
            }
            ReplicaRun {
                correlations: corr.correlations(),
                clock,
            }
        })
        .collect();
    let settings = Settings {
        dt,
        window: Window {
            from: 1.0,
            floor: 0.15,
        },
        integral_floor: 0.05,
    };
    let an = analyse(&runs, &settings, l, (e, phi)).unwrap();
    let g = &an.groups[0];
    assert!(g.shear_decayed);
    for (name, est, want) in [
        ("heat combination", g.heat_combination, heat_combination(&c)),
        ("eta*", g.eta_star, c.transport.eta),
    ] {
        let est = est.unwrap_or_else(|| panic!("{name}: no estimate"));
        let se = est.se.unwrap();
        eprintln!("{name}: {} ± {se} (want {want})", est.value);
        assert!(se < 0.05 * want, "{name}: se {se} too large to test");
        assert!(
            (est.value - want).abs() < 4.0 * se,
            "{name}: {} vs {want}",
            est.value
        );
    }
}

fn small_elastic(out: Option<std::path::PathBuf>) -> TransportArgs {
    TransportArgs {
        e: 1.0,
        phi: 0.1,
        l_over_d: Some(10.0),
        n: None,
        replicas: 4,
        seed: 3,
        cpp: 400.0,
        melt_cpp: 10.0,
        from_cpp: 20.0,
        sample_dt: 0.25,
        max_lag: 10.0,
        k2_max: 3,
        fit_from: 1.0,
        fit_floor: 0.15,
        integral_floor: 0.05,
        flux_split: false,
        out,
        force: false,
        thresholds: None,
    }
}

#[test]
fn equal_time_correlations_of_the_elastic_gas_are_at_equipartition() {
    // In equilibrium the velocities of different particles are uncorrelated with each other and
    // with the positions, so per particle ⟨|j⊥|²⟩/2N = ⟨|i j∥|²⟩/N = T/m = 1 (w in thermal
    // units) and ⟨|ε|²⟩/N = Var(½w²) = 3/2 for a Maxwellian; the constraint of fixed total
    // momentum and energy moves these by O(1/N) = 0.5% at N = 191. Tolerance: four jackknife
    // standard errors over the 4 replicas plus that 1/N, with the errors checked to be small
    // (under 5%) so the test can fail.
    let out = crate::common::scratch("finite_k_equipartition");
    let o = measure(&small_elastic(Some(out.clone())).options(), &mut |_| {}).unwrap();
    let n = o.scene.particles() as f64;
    assert_eq!(o.runs.len(), 4);
    for (g, gr) in o.analysis.groups.iter().enumerate() {
        let c = gr.c_perp0.unwrap();
        let se = c.se.unwrap();
        assert!(se < 0.05, "group {g}: se {se}");
        assert!((c.value - 1.0).abs() < 4.0 * se + 1.0 / n, "C⊥(0) = {c:?}");
        let runs: Vec<_> = o.runs.iter().map(|r| r.correlations.clone()).collect();
        let mean = granhcs_gpu::finite_k::correlator::Correlations::mean(&runs).unwrap();
        let b = mean.long[g][0];
        // Same tolerance argument; the replicas' spread of the mean gives the error here.
        let spread = |f: &dyn Fn(&[[f64; 3]; 3]) -> f64, want: f64| {
            let v: Vec<f64> = runs.iter().map(|r| f(&r.long[g][0])).collect();
            let m = v.iter().sum::<f64>() / 4.0;
            let se = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 12.0).sqrt();
            assert!(se < 0.05 * want, "group {g}: se {se}");
            assert!(
                (f(&b) - want).abs() < 4.0 * se + want / n,
                "group {g}: {} vs {want}",
                f(&b)
            );
        };
        spread(&|b| b[1][1], 1.5);
        spread(&|b| b[2][2], 1.0);
    }
    // The files: transport.json with its keys, correlations.csv with every replica and the mean.
    let json = crate::common::read_json(&out.join("transport.json"));
    for key in [
        "command",
        "scene",
        "settings",
        "omega",
        "cooling_rate",
        "groups",
        "git_rev",
    ] {
        assert!(json.get(key).is_some(), "transport.json lacks {key}");
    }
    let g0 = &json["groups"][0];
    for key in [
        "k",
        "k_lambda",
        "nu",
        "nu_integral",
        "heat_diffusivity",
        "sound_speed",
        "theory",
    ] {
        assert!(g0.get(key).is_some(), "groups[0] lacks {key}");
    }
    let csv = std::fs::read_to_string(out.join("correlations.csv")).unwrap();
    let replicas: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(
        replicas,
        ["0", "1", "2", "3", "mean"].into_iter().collect(),
        "replica column"
    );
}

#[test]
fn the_clock_of_a_long_cooling_run_is_the_collision_frequency_at_t0() {
    // Expected (docs/theory.md §7): in the rescaled HCS, ω = ω_E(1 − a2/16) collisions per
    // particle per unit of the rescaled time and R = −d ln T/d cpp = haff_rate(e). Over 1500 cpp
    // at e = 0.25 the physical T falls to e^−480, past where T_a·T_b underflows (a bug this test
    // caught: τ stopped and ω came out 50% high). Enskog's collision frequency with
    // Carnahan–Starling's χ and the HCS's a2 is good to a few per cent at φ = 0.1 in a box far
    // below both critical lengths (L = 8 d against 13 and 11–14 d): 5%. MD cools more slowly
    // than Haff's law at e = 0.25 (15–27% in a scan's stable boxes, docs/theory-measured-zeta.md;
    // velocity correlations Enskog leaves out): R must be between 0.6 and 1.02 of Haff's.
    let args = TransportArgs {
        e: 0.25,
        l_over_d: Some(8.0),
        replicas: 2,
        cpp: 1500.0,
        max_lag: 5.0,
        ..small_elastic(None)
    };
    let o = measure(&args.options(), &mut |_| {}).unwrap();
    let c = evaluate(0.25, 0.1, Sonine::Standard);
    let omega = c.hydro().omega;
    let (w, r) = (o.analysis.omega.value, o.analysis.cooling_rate.value);
    assert!((w / omega - 1.0).abs() < 0.05, "omega {w} vs {omega}");
    // MD cools more slowly than Haff's law at e = 0.25 (15–27% in a scan's stable boxes,
    // docs/theory-measured-zeta.md; velocity correlations Enskog leaves out): R must be between
    // 0.6 and 1.02 of Haff's.
    let haff = haff::haff_rate(0.25);
    assert!(
        r > 0.6 * haff && r < 1.02 * haff,
        "cooling {r} vs Haff {haff}"
    );
}

#[test]
fn measured_inputs_equal_to_enskogs_give_the_plain_theory_exactly() {
    // Issue 26 item 2's test: the measured-input theory with the theory's own ζ, η* and
    // κ*C_p − μ* is the plain theory, bit for bit.
    for &(e, phi) in &[(0.25, 0.05), (0.25, 0.15), (0.4, 0.1), (0.9, 0.3)] {
        for sonine in Sonine::ALL {
            let plain = evaluate(e, phi, sonine);
            let inputs = MeasuredInputs {
                cooling_rate: Some(haff::haff_rate(e)),
                eta: Some(plain.transport.eta),
                heat: Some(heat_combination(&plain)),
            };
            let m = evaluate_measured_transport(e, phi, sonine, inputs, ZetaScope::Everywhere);
            assert_eq!(m.l_vortex, plain.l_vortex, "{e} {phi} {sonine:?}");
            assert_eq!(m.l_cluster, plain.l_cluster, "{e} {phi} {sonine:?}");
            assert_eq!(m.transport, plain.transport, "{e} {phi} {sonine:?}");
            // And a measured η* four times Enskog's doubles L_vortex (L ∝ √η*), L_cluster kept.
            let f = evaluate_measured_transport(
                e,
                phi,
                sonine,
                MeasuredInputs {
                    eta: Some(4.0 * plain.transport.eta),
                    ..inputs
                },
                ZetaScope::Everywhere,
            );
            let ratio = f.l_vortex.unwrap() / plain.l_vortex.unwrap();
            assert!((ratio - 2.0).abs() < 1e-12, "{ratio}");
            assert_eq!(f.l_cluster, plain.l_cluster);
        }
    }
}

#[test]
fn transport_refuses_bad_input_in_one_line_naming_the_option() {
    let run = |args: &[&str]| {
        crate::common::bin()
            .arg("transport")
            .args(args)
            .output()
            .unwrap()
    };
    crate::common::assert_refused(&run(&["--replicas", "1"]), "--replicas", "at least 2");
    crate::common::assert_refused(&run(&["--k2-max", "10"]), "--k2-max", "outside 1..=9");
    crate::common::assert_refused(&run(&["--cpp", "100"]), "--cpp", "ten times --max-lag");
    crate::common::assert_refused(
        &run(&["--sample-dt", "1e-9"]),
        "--sample-dt",
        "one collision",
    );
    crate::common::assert_refused(&run(&["--max-lag", "0.5"]), "--max-lag", "4 to 100000");
    crate::common::assert_refused(&run(&["--fit-floor", "1.5"]), "--fit-floor", "(0, 1)");
    crate::common::assert_refused(&run(&["--e", "1.5"]), "--e", "");
    // A folder with an earlier transport's files is kept unless --force.
    let out = crate::common::scratch("finite_k_refusal");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("transport.json"), "{}").unwrap();
    crate::common::assert_refused(&run(&["--out", out.to_str().unwrap()]), "--out", "--force");
    // --thresholds reads kept files and measures nothing: with a measurement's option it is
    // refused by clap, and a folder without a cooling-state transport.json is refused naming it.
    let empty = crate::common::scratch("finite_k_thresholds_empty");
    std::fs::create_dir_all(&empty).unwrap();
    let dir = empty.to_str().unwrap();
    let both = run(&["--thresholds", dir, "--e", "0.3"]);
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("--thresholds"));
    crate::common::assert_refused(
        &run(&["--thresholds", dir]),
        "--thresholds",
        "no transport.json",
    );
}

/// The long elastic measurement of the validations: 8 replicas of `cpp` cpp at (φ, L/d).
fn elastic(
    phi: f64,
    l: f64,
    cpp: f64,
    max_lag: f64,
    sample_dt: f64,
) -> granhcs_gpu::engine::transport::Outcome {
    let args = TransportArgs {
        phi,
        l_over_d: Some(l),
        replicas: 8,
        seed: 1,
        cpp,
        from_cpp: 50.0,
        max_lag,
        sample_dt,
        ..small_elastic(None)
    };
    measure(&args.options(), &mut |line| eprintln!("{line}")).unwrap()
}

/// The 95% half-width of an estimate (jackknife se times t at replicas − 1 dof).
fn half95(e: &granhcs_gpu::finite_k::analysis::Estimate) -> f64 {
    granhcs_gpu::stats::student_t95(e.replicas - 1) * e.se.unwrap()
}

#[test]
#[ignore = "validation: nu(k) at the lowest k of an L = 40 d box at phi = 0.05 against Enskog, and two halves of the replicas against each other (about 5 min on 2 idle cores); last results in docs/finite-k.md §7"]
fn validation_nu_at_small_k_is_enskogs_at_phi_005() {
    // Expected: ν_E = η*η₀/n of `theory` at e = 1 (docs/theory.md §8, the e → 1 forms), 1.984 at
    // φ = 0.05. At the lowest k of L = 40 d, kλ = 0.33; the k-dependence measured at |n|² = 2, 3
    // of the same box (−2.5%, −6.4% at kλ = 0.46, 0.57, i.e. about −0.2(kλ)²) puts ν(k₁) about
    // 2% below ν(0), inside the ±5% 95% interval of 8 replicas: Enskog must lie in that interval.
    // The dilute gas is where Enskog is exact to O(φ) and MD agrees (AGW70), so a miss is the
    // instrument's.
    let o = elastic(0.05, 40.0, 2000.0, 30.0, 0.25);
    let enskog = evaluate(1.0, 0.05, Sonine::Standard).hydro();
    let nu_e = enskog.eta / enskog.n;
    let g1 = &o.analysis.groups[0];
    let nu = g1.nu.unwrap();
    let h = half95(&nu);
    eprintln!(
        "phi 0.05 L 40: nu(k1) = {} ± {h} (95%), Enskog {nu_e}",
        nu.value
    );
    assert!(h < 0.1 * nu_e, "the interval is too wide to test: ±{h}");
    assert!(
        (nu.value - nu_e).abs() < h,
        "nu(k1) {} ± {h} vs Enskog {nu_e}",
        nu.value
    );
    // The replicas a value is fitted on are not those it is tested on: ν from replicas 0–3 and
    // from 4–7 agree within their joint 95% interval (independent seeds).
    let (a, b) = (
        granhcs_gpu::finite_k::analysis::analyse(
            &o.runs[..4],
            &o.settings,
            o.scene.l_over_d.unwrap(),
            (o.scene.e, o.scene.phi),
        )
        .unwrap(),
        granhcs_gpu::finite_k::analysis::analyse(
            &o.runs[4..],
            &o.settings,
            o.scene.l_over_d.unwrap(),
            (o.scene.e, o.scene.phi),
        )
        .unwrap(),
    );
    for (ga, gb) in a.groups.iter().zip(&b.groups) {
        let (na, nb) = (ga.nu.unwrap(), gb.nu.unwrap());
        let joint = half95(&na).hypot(half95(&nb));
        assert!(
            (na.value - nb.value).abs() < joint,
            "|n|^2 = {}: {} vs {} (joint ±{joint})",
            ga.k2,
            na.value,
            nb.value
        );
    }
}

#[test]
#[ignore = "validation: nu(k) at phi = 0.15, L = 20 d (k lambda = 0.16) against Enskog and the literature's ratio, and the exponential and integral estimators against each other at small k (about 5 min on 2 idle cores); last results in docs/finite-k.md §7"]
fn validation_nu_at_small_k_at_phi_015_and_the_two_estimators_agree() {
    // Expected: MD's shear viscosity over Enskog's at φ = 0.15 (V/V₀ ≈ 4.9) is 1.00–1.05 (AGW70,
    // unchecked: docs/finite-k.md); at kλ = 0.16 the k-dependence is under 1% (−0.2(kλ)², the
    // φ = 0.05 box). So ν(k₁)/ν_E must lie in [0.97, 1.08] within its 95% interval. The two
    // estimators meet as kλ → 0 (docs/finite-k.md §3): at kλ = 0.16 they must agree within their
    // joint interval.
    let o = elastic(0.15, 20.0, 3000.0, 200.0, 0.5);
    let enskog = evaluate(1.0, 0.15, Sonine::Standard).hydro();
    let nu_e = enskog.eta / enskog.n;
    let g1 = &o.analysis.groups[0];
    let (nu, int) = (g1.nu.unwrap(), g1.nu_integral.unwrap());
    let (h, hi) = (half95(&nu), half95(&int));
    eprintln!(
        "phi 0.15 L 20: nu(k1) = {} ± {h}, integral {} ± {hi}, Enskog {nu_e}",
        nu.value, int.value
    );
    let ratio = nu.value / nu_e;
    assert!(
        ratio + h / nu_e > 0.97 && ratio - h / nu_e < 1.08,
        "ratio {ratio} ± {}",
        h / nu_e
    );
    assert!(
        (nu.value - int.value).abs() < h.hypot(hi),
        "{} vs {}",
        nu.value,
        int.value
    );
    // The sound speed at small k is the adiabatic one of the equation of state,
    // c² = (T/m)(p*C_p + 2p*²/3) (docs/finite-k.md §4), with Carnahan–Starling's p* and C_p
    // (docs/theory.md §2), accurate to well under 1% at φ = 0.15: within the 95% interval or
    // 0.5%, whichever is wider.
    let (p, cp) = (
        granhcs_gpu::theory::chi::p_star(1.0, 0.15),
        granhcs_gpu::theory::chi::c_p(1.0, 0.15),
    );
    let c = (p * cp + 2.0 * p * p / 3.0).sqrt();
    let sound = g1.sound_speed.unwrap();
    eprintln!("sound speed {} ± {} vs {c}", sound.value, half95(&sound));
    assert!(
        (sound.value - c).abs() < half95(&sound).max(0.005 * c),
        "{sound:?} vs {c}"
    );
}
