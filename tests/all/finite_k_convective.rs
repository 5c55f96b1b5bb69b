//! The streaming part of the shear decay split into the resolved modes' convective stress and the
//! thermal remainder (issue 26 item 5, candidate (g); docs/finite-k.md §3.6): the mode sum on a
//! hand-built flow of two shear modes against its analytic value, against the real-space product
//! of the resolved flow (the slow control), and in the elastic equilibrium gas against the size
//! that equipartition and Gaussian mode coupling give, with the parts summing to the streaming
//! part.

use glam::DVec3;
use granhcs_gpu::cli::transport::TransportArgs;
use granhcs_gpu::engine::transport::measure;
use granhcs_gpu::finite_k::convective::{naive_convective_rate, Convective};
use granhcs_gpu::finite_k::fields::{fields, kinetic_stress_rate, ModeSet};
use granhcs_gpu::state::{initial_state, ParticleState};
use rustfft::num_complex::Complex64;

/// `m` particles a side on a simple cubic lattice of side `l`, at rest.
fn lattice(m: usize, l: f64) -> ParticleState {
    let h = l / m as f64;
    let mut positions = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                positions.push(DVec3::new(
                    (i as f64 + 0.5) * h,
                    (j as f64 + 0.5) * h,
                    (k as f64 + 0.5) * h,
                ));
            }
        }
    }
    ParticleState {
        box_length: l,
        velocities: vec![DVec3::ZERO; positions.len()],
        positions,
    }
}

#[test]
fn the_convective_rate_of_two_shear_modes_is_their_analytic_value() {
    // The flow u = a ẑ cos(2π(x + y)/L) + b x̂ cos(2πy/L): a shear mode of n = (1, 1, 0) and one
    // of n = (0, 1, 0), on a lattice (the lattice sums of e^{iq·x} are exact: N δ_{q,0} for
    // |q_a| < 6), no thermal motion. In w = u/√T, T = ⟨u²⟩/3 = (a² + b²)/6. At k = 2π(1, 0, 0)/L
    // the stress n u u has Π_zx(k) = N a_w b_w/4 (the cos(2πx/L) term of cos(x + y)cos(y)) and
    // no other component (u_x² = b² cos²(2πy/L) does not vary along x), so
    //   P⊥(k) = i k Π_zx ẑ = i (2π/L) N a_w b_w/4 ẑ.
    // The mode sum holds it at every cutoff |n|² ≤ C from 2 on (the pair (1,1,0), (0,−1,0))
    // and not at C = 1 (no pair). The distinct particles' part is that less (pairs/N) P(k), and
    // P(k) of this flow is the same i k Π_zx ẑ: (1 − pairs/N) of it, pairs = 8 and 16 at C = 2, 3.
    let (a, b, l) = (0.7, -1.3, 9.0);
    let mut s = lattice(6, l);
    let base = 2.0 * std::f64::consts::PI / l;
    for (x, u) in s.positions.iter().zip(s.velocities.iter_mut()) {
        *u = DVec3::new(b * (base * x.y).cos(), 0.0, a * (base * (x.x + x.y)).cos());
    }
    let t = (a * a + b * b) / 6.0;
    assert!(
        (s.temperature() / t - 1.0).abs() < 1e-12,
        "T = {}",
        s.temperature()
    );
    let n = s.n();
    let set = ModeSet::up_to(3).unwrap();
    let conv = Convective::new(&set, l, &[1, 2, 3]).unwrap();
    let f = fields(&s, &set).unwrap();
    let stress = kinetic_stress_rate(&s, &set).unwrap();
    let m = set.modes.iter().position(|&x| x == [1, 0, 0]).unwrap();
    let want = Complex64::new(0.0, base * n as f64 * a * b / (4.0 * t));
    let raw = conv.rates_with_self(&f, n);
    let distinct = conv.rates(&f, &stress, n);
    for (i, c) in [1, 2, 3].into_iter().enumerate() {
        let pairs = conv.pairs(m, c);
        assert_eq!(pairs, [0, 8, 16][i], "C = {c}: ordered pairs of (1, 0, 0)");
        let expect = if c == 1 {
            Complex64::new(0.0, 0.0)
        } else {
            want
        };
        let close = |z: Complex64, w: Complex64| (z - w).norm() <= 1e-9 * want.norm();
        assert!(
            close(raw[i][m][2], expect),
            "C = {c}: {} vs {expect}",
            raw[i][m][2]
        );
        assert!(close(raw[i][m][0], 0.0.into()) && close(raw[i][m][1], 0.0.into()));
        let d = expect * (1.0 - pairs as f64 / n as f64);
        assert!(
            close(distinct[i][m][2], d),
            "C = {c}: {} vs {d}",
            distinct[i][m][2]
        );
    }
    assert!(
        (stress[m][2] - want).norm() <= 1e-9 * want.norm(),
        "the flow's own stress rate: {}",
        stress[m][2]
    );
}

#[test]
fn the_mode_sum_equals_the_real_space_product_of_the_resolved_flow() {
    // The slow control: the resolved current j_res(r) = (1/V) Σ_{|n|²≤C} j(q) e^{−iq·r} on a grid
    // (j by sin and cos), n̄ u u = j_res j_res/n̄ at each point and its Fourier sum at k, exact for
    // a grid finer than the band of the product (6 > 2⌊√C⌋ + 1). Against the mode sum (phase
    // tables, the pair list) for every mode of |n|² ≤ 3 and C = 1, 2, 3, on a thermal state with
    // a mean flow and T away from 1: equal to round-off.
    let mut s = initial_state(120, 0.1, 1.0, 4).unwrap();
    for v in &mut s.velocities {
        *v = *v * 1.4 + DVec3::new(0.1, 0.0, -0.2);
    }
    let set = ModeSet::up_to(3).unwrap();
    let cut = [1, 2, 3];
    let conv = Convective::new(&set, s.box_length, &cut).unwrap();
    let fast = conv.rates_with_self(&fields(&s, &set).unwrap(), s.n());
    let mut big = 0.0f64;
    for (i, &c) in cut.iter().enumerate() {
        for (m, &k) in set.modes.iter().enumerate() {
            let slow = naive_convective_rate(&s, k, c, 6);
            for a in 0..3 {
                big = big.max(slow[a].norm());
                assert!(
                    (fast[i][m][a] - slow[a]).norm() < 1e-9,
                    "C = {c}, mode {k:?}: {} vs {}",
                    fast[i][m][a],
                    slow[a]
                );
            }
        }
    }
    assert!(big > 0.1, "the rates are not all zero: {big}");
}

#[test]
fn a_cutoff_outside_the_measured_shells_is_refused() {
    let set = ModeSet::up_to(3).unwrap();
    let e = Convective::new(&set, 9.0, &[4]).unwrap_err();
    assert!(e.contains("outside the measured shells"), "{e}");
}

#[test]
fn in_the_elastic_gas_the_convective_part_is_of_mode_coupling_size_and_the_parts_sum() {
    // Expected: in equilibrium the modes are at equipartition, ⟨|j(q)|²⟩ = N T per polarisation,
    // all of it the particles' own (self) terms, which the convective part leaves out, so at
    // equal times it is uncorrelated with j(k). What remains is the resolved modes' mode
    // coupling: for Gaussian modes the convective flux is −∫ M(t − s) C⊥(s) ds with the memory
    // M = Σ_pairs (k·G k)(tr G)/(N C⊥(0)) of the measured pair correlations (`mode_coupling_rate`),
    // O(pairs/N) of the decay: at N = 98 and C = 2, 3, 4 (8, 16, 18 pairs) a few per cent of η*.
    // The Gaussian estimate leaves out the collisions' decorrelation of the pairs, so it is an
    // upper size, not the value: measured in 8 × 4000 cpp at φ = 0.15, L = 9 the convective part
    // is 0.47 and 0.41 of it at C = 2, 3 and 0.26 at C = 9 (docs/finite-k.md §7.4). Tested: at every cutoff
    // the convective η* lies in [−4 se, η*_MC + 4 se] (se its jackknife error over the 4
    // replicas), and under 10% of η*; and, algebra, convective + thermal = the streaming part to
    // round-off (rates and η*), zero pairs at C = 1 for |n|² = 1 (no pair q, k − q both on the
    // first shell) and a part of exactly zero there.
    let args = TransportArgs {
        e: 1.0,
        phi: 0.15,
        l_over_d: Some(7.0),
        n: None,
        replicas: 4,
        seed: 3,
        cpp: 600.0,
        melt_cpp: 10.0,
        from_cpp: 20.0,
        sample_dt: 0.25,
        max_lag: 30.0,
        k2_max: 4,
        fit_from: 1.0,
        fit_floor: 0.15,
        integral_floor: 0.05,
        flux_split: true,
        out: None,
        force: false,
        thresholds: None,
    };
    let o = measure(&args.options(), &mut |_| {}).unwrap();
    let g = &o.analysis.groups[0];
    let f = g.flux.as_ref().expect("|n|² = 1 decayed and was split");
    let eta = g.eta_star.unwrap().value;
    let kin_rate = f.rates_cpp[0].unwrap().value;
    let kin_eta = f.eta_star_kinetic.unwrap().value;
    assert_eq!(
        f.convective.iter().map(|c| c.cutoff_k2).collect::<Vec<_>>(),
        vec![1, 2, 3, 4]
    );
    for c in &f.convective {
        let conv = c.eta_star_convective.unwrap();
        let se = conv.se.unwrap();
        let mc = c.eta_star_mode_coupling.unwrap().value;
        let thermal = c.eta_star_thermal.unwrap().value;
        eprintln!(
            "C = {}: pairs {}, η*_conv = {:.4} ± {se:.4} (mode coupling {mc:.4}), thermal {thermal:.4}, η* {eta:.4}",
            c.cutoff_k2, c.pairs, conv.value
        );
        assert!(
            (conv.value + thermal - kin_eta).abs() <= 1e-12 * kin_eta,
            "C = {}: the parts sum to the streaming η*",
            c.cutoff_k2
        );
        let rates = c.rate_cpp.unwrap().value + c.thermal_rate_cpp.unwrap().value;
        assert!((rates - kin_rate).abs() <= 1e-12 * kin_rate.abs());
        if c.cutoff_k2 == 1 {
            assert_eq!(c.pairs, 0.0);
            assert_eq!(conv.value, 0.0);
            continue;
        }
        assert!(c.pairs > 0.0);
        assert!(
            conv.value >= -4.0 * se && conv.value <= mc + 4.0 * se,
            "C = {}: η*_conv {} ± {se} outside [−4 se, mode coupling {mc} + 4 se]",
            c.cutoff_k2,
            conv.value
        );
        assert!(
            conv.value < 0.1 * eta,
            "C = {}: {} of η* {eta}",
            c.cutoff_k2,
            conv.value
        );
    }
    let keys = &o.json["groups"][0]["flux_split"]["convective"][1];
    for key in [
        "cutoff_k2",
        "pairs",
        "rate_cpp",
        "thermal_rate_cpp",
        "thermal_rate_stress_cpp",
        "share_of_kinetic",
        "eta_star_convective",
        "eta_star_thermal",
        "mode_coupling_rate_cpp",
        "eta_star_mode_coupling",
    ] {
        assert!(!keys[key].is_null(), "transport.json has {key}: {keys}");
    }
}
