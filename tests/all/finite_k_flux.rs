//! The shear decay split into its streaming and collisional parts (issue 26 item 5, candidate
//! (f); docs/finite-k.md §3.5): edmd's impulse sums against a slow control built from the
//! states around every collision, the trajectory the same bits with the sums on and off, and the
//! split's two estimators of the streaming part against each other in a cooling run.

use granhcs_gpu::cli::transport::TransportArgs;
use granhcs_gpu::edmd::collision::{naive_phase, ImpulseTransfer};
use granhcs_gpu::edmd::{CalendarQueue, Edmd, EdmdConfig, Lists, Step};
use granhcs_gpu::engine::transport::measure;
use granhcs_gpu::finite_k::fields::ModeSet;
use granhcs_gpu::state::{initial_state, ParticleState};
use rustfft::num_complex::Complex64;

fn modes() -> Vec<[i64; 3]> {
    let set = ModeSet::up_to(3).unwrap();
    set.modes.iter().map(|m| m.map(i64::from)).collect()
}

/// j(k) = Σ v e^{ik·x} of every mode, by sin and cos.
fn currents(s: &ParticleState, modes: &[[i64; 3]]) -> Vec<[Complex64; 3]> {
    let base = 2.0 * std::f64::consts::PI / s.box_length;
    modes
        .iter()
        .map(|m| {
            let mut j = [Complex64::new(0.0, 0.0); 3];
            for (x, v) in s.positions.iter().zip(&s.velocities) {
                let p = naive_phase(m, base, *x);
                for a in 0..3 {
                    j[a] += p * v[a];
                }
            }
            j
        })
        .collect()
}

fn config(e: f64, lists: Lists) -> EdmdConfig {
    EdmdConfig {
        restitution: e,
        lists,
        ..EdmdConfig::elastic()
    }
}

#[test]
fn the_impulse_sums_are_the_collisional_change_of_the_currents_and_leave_the_trajectory_alone() {
    // Expected, exactly (to round-off): a collision changes v_a by Δv and v_b by −Δv at one
    // instant, so j(k) jumps by Δv(e^{ik·x_a} − e^{ik·x_b}); between collisions every v is
    // constant, so j(k) changes by Σ v (e^{ik·x(t₂)} − e^{ik·x(t₁)}). The control takes the
    // states before and after each event (a third twin: reading the state synchronises the
    // particles, which may round differently) and sums both by sin and cos; their sum must be
    // j(end) − j(start), and the collisional part the engine's sums. The twin without sums must
    // run the same collisions and end in the same bits. Cells (φ = 0.1) and neighbour lists
    // (φ = 0.3), inelastic, with rescales on the bit-identity twins.
    let modes = modes();
    for (phi, lists) in [(0.1, Lists::Off), (0.3, Lists::Auto)] {
        let state = initial_state(300, phi, 1.0, 5).unwrap();
        let mut plain = Edmd::new(&state, config(0.6, lists), CalendarQueue::new()).unwrap();
        let mut summed = Edmd::new(&state, config(0.6, lists), CalendarQueue::new()).unwrap();
        summed.set_impulse_transfer(Some(ImpulseTransfer::new(&modes, state.box_length)));
        let mut collisions = 0;
        while collisions < 1500 {
            let (a, b) = (plain.step(), summed.step());
            assert_eq!(a, b, "φ = {phi}: the same events");
            if let Step::Collision(_) = a {
                collisions += 1;
                if collisions % 400 == 0 {
                    plain.scale_velocities(1.3);
                    summed.scale_velocities(1.3);
                }
            }
        }
        let (sa, sb) = (plain.state(), summed.state());
        assert_eq!(sa, sb, "φ = {phi}: the same state, bit for bit");

        // The control.
        let mut twin = Edmd::new(&state, config(0.6, lists), CalendarQueue::new()).unwrap();
        twin.set_impulse_transfer(Some(ImpulseTransfer::new(&modes, state.box_length)));
        let start = twin.state();
        let mut before = start.clone();
        let zero = [Complex64::new(0.0, 0.0); 3];
        let (mut coll, mut stream) = (vec![zero; modes.len()], vec![zero; modes.len()]);
        let base = 2.0 * std::f64::consts::PI / state.box_length;
        let mut n = 0;
        while n < 800 {
            let step = twin.step();
            let after = twin.state();
            for (m, mode) in modes.iter().enumerate() {
                for (i, v) in before.velocities.iter().enumerate() {
                    let d = naive_phase(mode, base, after.positions[i])
                        - naive_phase(mode, base, before.positions[i]);
                    for a in 0..3 {
                        stream[m][a] += d * v[a];
                    }
                }
            }
            if let Step::Collision(c) = step {
                n += 1;
                let (i, j) = (c.pair.0 as usize, c.pair.1 as usize);
                let dv = after.velocities[i] - before.velocities[i];
                for (m, mode) in modes.iter().enumerate() {
                    let d = naive_phase(mode, base, after.positions[i])
                        - naive_phase(mode, base, after.positions[j]);
                    for a in 0..3 {
                        coll[m][a] += d * dv[a];
                    }
                }
            }
            before = after;
        }
        let sums = twin.take_impulse_transfer().unwrap();
        let (j0, j1) = (currents(&start, &modes), currents(&before, &modes));
        for m in 0..modes.len() {
            for a in 0..3 {
                let scale = j0[m][a].norm().max(1.0);
                assert!(
                    (sums[m][a] - coll[m][a]).norm() < 1e-10 * scale,
                    "φ = {phi}, mode {m}: engine {} vs control {}",
                    sums[m][a],
                    coll[m][a]
                );
                let total = j1[m][a] - j0[m][a];
                assert!(
                    (total - stream[m][a] - coll[m][a]).norm() < 1e-9 * scale,
                    "φ = {phi}, mode {m}: Δj {total} vs streaming {} + collisional {}",
                    stream[m][a],
                    coll[m][a]
                );
            }
        }
        assert!(
            coll.iter().flatten().any(|z| z.norm() > 1e-3),
            "the collisions transfer something"
        );
    }
}

/// A short cooling measurement at φ = 0.15 (the collisional share of η* about a third).
fn cooling(flux_split: bool) -> TransportArgs {
    TransportArgs {
        e: 0.5,
        phi: 0.15,
        l_over_d: Some(8.0),
        n: None,
        replicas: 3,
        seed: 7,
        cpp: 400.0,
        melt_cpp: 10.0,
        from_cpp: 20.0,
        sample_dt: 0.25,
        max_lag: 30.0,
        k2_max: 2,
        fit_from: 1.0,
        fit_floor: 0.15,
        integral_floor: 0.05,
        flux_split,
        out: None,
        force: false,
        thresholds: None,
    }
}

#[test]
fn the_flux_split_leaves_the_measurement_alone_and_its_two_streaming_estimates_agree() {
    // (i) With the split on, the dynamics and every existing number are the same bits: η* of
    // every group equal to the run without it. (ii) The streaming part two ways: the remainder
    // Δj − Δj_coll − Δj_ζ (exact, through the engine's sums) and the trapezoid of the kinetic
    // stress (no engine sums). They differ by the trapezoid's error over a quarter of a cpp,
    // a jump at each collision that falls anywhere in the interval, zero on average: 0.2–0.6%
    // in trial runs of this size and in 8 × 4000 cpp, so 2% on the shares is several times it.
    // (iii) The ζ part is the normalisation by the falling T, −R/2 per cpp of a decaying mode to
    // first order in RΔ (R ≈ 0.24 here, RΔ ≈ 0.06): within 5% of −R/2. (iv) The parts' own η*
    // (the window's mean rate) beside the fit's: equal for an exponential C⊥; measured 3–4%
    // below it in 8 × 4000 cpp (the decay starts slower than exponential), so within 10%.
    let off = measure(&cooling(false).options(), &mut |_| {}).unwrap();
    let on = measure(&cooling(true).options(), &mut |_| {}).unwrap();
    assert!(off.analysis.groups.iter().all(|g| g.flux.is_none()));
    let r = on.analysis.cooling_rate.value;
    assert_eq!(r, off.analysis.cooling_rate.value);
    let mut split = 0;
    for (a, b) in off.analysis.groups.iter().zip(&on.analysis.groups) {
        assert_eq!(a.eta_star, b.eta_star, "|n|² = {}: η* unchanged", a.k2);
        assert_eq!(a.split_own, b.split_own);
        let Some(f) = &b.flux else {
            assert!(
                !b.shear_decayed,
                "|n|² = {}: a decayed group is split",
                a.k2
            );
            continue;
        };
        split += 1;
        let value = |x: Option<granhcs_gpu::finite_k::analysis::Estimate>| x.unwrap().value;
        let (share, stress) = (
            value(f.collisional_share),
            value(f.collisional_share_stress),
        );
        assert!(
            (share / stress - 1.0).abs() < 0.02,
            "|n|² = {}: collisional share {share} vs with the stress {stress}",
            a.k2
        );
        let [kin, coll, zeta, _] = f.rates_cpp.map(value);
        assert!(coll > 0.0 && kin > 0.0, "both parts damp: {kin}, {coll}");
        assert!(
            (zeta / (-0.5 * r) - 1.0).abs() < 0.05,
            "|n|² = {}: ζ part {zeta} vs −R/2 = {}",
            a.k2,
            -0.5 * r
        );
        let (eta, window) = (value(b.eta_star), value(f.eta_star_window));
        assert!(
            (window / eta - 1.0).abs() < 0.10,
            "|n|² = {}: the parts' η* {window} vs the fit's {eta}",
            a.k2
        );
        let parts = value(f.eta_star_kinetic) + value(f.eta_star_collisional);
        assert!((parts / eta - 1.0).abs() < 1e-12, "the parts apportion η*");
    }
    assert!(split > 0, "some group decayed and was split");
    assert!(
        on.json["groups"][0]["flux_split"].is_object()
            || on.json["groups"][1]["flux_split"].is_object()
    );
}

#[test]
#[ignore = "validation: the elastic gas's kinetic/collisional split of eta at the lowest k of the candidates' boxes against Enskog's (about 1 min on 2 idle cores: 64 s on 2026-12-25); last results in docs/finite-k.md §7.3"]
fn validation_the_elastic_split_is_enskogs() {
    // Expected: Enskog's collisional share of the shear viscosity, 1 − η_k*/η* of `theory` at
    // e = 1 (docs/theory.md §8's e → 1 forms: η* = η_k*[1 + (4/5)φχ]… with the collisional
    // transfer's own part): 0.4213 at φ = 0.15 and 0.2570 at φ = 0.10. At kλ = 0.36–0.48 the
    // measured η* is 4–8% below Enskog's (docs/finite-k.md §7), the two parts falling alike
    // (the collisional transfer over one diameter loses ≈ (kd)²/10 = 3–5% at kd = 0.5–0.7, the
    // kinetic part its kλ share), so the share is taken as the k → 0 one within the 95%
    // jackknife interval of 8 replicas × 4000 cpp (±0.008–0.009). The same boxes, seeds and
    // settings as VALIDATION.md's candidate (f) (b-e1-p15-L9, b-e1-p10-L11.75).
    for (phi, l) in [(0.15, 9.0), (0.10, 11.75)] {
        let args = TransportArgs {
            e: 1.0,
            phi,
            l_over_d: Some(l),
            replicas: 8,
            seed: 1,
            cpp: 4000.0,
            from_cpp: 50.0,
            max_lag: 80.0,
            k2_max: 3,
            ..cooling(true)
        };
        let o = measure(&args.options(), &mut |line| eprintln!("{line}")).unwrap();
        let t = granhcs_gpu::theory::evaluate(1.0, phi, granhcs_gpu::theory::Sonine::Modified)
            .transport;
        let want = 1.0 - t.eta_k / t.eta;
        let g = &o.analysis.groups[0];
        let f = g.flux.as_ref().expect("split");
        let share = f.collisional_share.unwrap();
        let half = granhcs_gpu::stats::student_t95(share.replicas - 1) * share.se.unwrap();
        eprintln!(
            "φ = {phi}, L = {l}: collisional share {:.4} ± {half:.4} (Enskog {want:.4}), with the stress {:.4}",
            share.value,
            f.collisional_share_stress.unwrap().value
        );
        assert!(
            (share.value - want).abs() <= half,
            "φ = {phi}: share {} ± {half} vs Enskog {want}",
            share.value
        );
    }
}

#[test]
fn the_kinetic_stress_rate_by_phase_tables_equals_the_naive_sums() {
    // The stress rate's two phase-table passes (the six Σ w_a w_b e^{ik·x}) against sin and cos
    // per particle and mode: equal to round-off (1e-9 of the sums' size, √N ≈ 20 here), with a
    // mean flow and T away from 1 so that the scaling by √T is exercised.
    use granhcs_gpu::finite_k::fields::{kinetic_stress_rate, naive_kinetic_stress_rate};
    let mut state = initial_state(400, 0.1, 1.0, 9).unwrap();
    for v in &mut state.velocities {
        *v = *v * 1.6 + glam::DVec3::new(0.1, -0.2, 0.05);
    }
    let set = ModeSet::up_to(9).unwrap();
    let (fast, slow) = (
        kinetic_stress_rate(&state, &set).unwrap(),
        naive_kinetic_stress_rate(&state, &set).unwrap(),
    );
    for (m, (a, b)) in fast.iter().zip(&slow).enumerate() {
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).norm() < 1e-9,
                "mode {m}: {} vs {}",
                a[c],
                b[c]
            );
        }
    }
    assert!(slow.iter().flatten().any(|z| z.norm() > 1.0));
}
