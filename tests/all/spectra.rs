//! Spectra on planted fields with exact amplitudes, on the ideal gas against its expectation, and
//! the three methods against each other (naive sin/cos → phase tables → mesh).

use std::f64::consts::PI;

use glam::DVec3;
use granhcs_gpu::spectra::{self, direct, mesh, modes, Method, Spectra, Window};
use granhcs_gpu::state::{maxwellian_velocities, ParticleState};
use rand::{Rng, SeedableRng};

/// (m/2π)² with m = 1: |ρ̂|² and |p̂|² carry it (paper Eqs. 2–3).
const PREF2: f64 = 1.0 / (4.0 * PI * PI);

fn tsc(shells: usize) -> Method {
    Method::Mesh {
        window: Window::Tsc,
        grid: mesh::default_grid(shells),
    }
}

/// Spectra of `state` by the naive control, the phase tables and the TSC mesh, each with the
/// tolerances the planted tests hold it to: (relative error of a lit shell, dark shells over the
/// lit one). The direct sums are exact up to round-off: amplitudes carry ~1e-16·N, so dark
/// shells sit near 1e-30 of the lit one and 1e-20 is loose. The mesh carries aliases: on these
/// lattices the lattice's own Fourier peaks (amplitude N/2π, twice the lit wave's) at
/// n' = n − 64·j fold onto mode n weighted by (sin(πn/64)/(π − πn/64))³, 2.9·10⁻⁴ at n = 4
/// (TSC, M = 64): (2·2.9e-4)² ≈ 3·10⁻⁷ per mode of shell 4; measured dark/lit ratios reach
/// 1.0·10⁻⁶ (period L/2 wave, shell 4), so 1e-5 dark and 1e-3 on the lit shell.
fn all_methods(state: &ParticleState, shells: usize) -> [(Spectra, f64, f64); 3] {
    [
        (
            direct::naive_amplitudes(state, shells).spectra(),
            1e-12,
            1e-20,
        ),
        (
            spectra::spectra(state, shells, Method::Direct).unwrap(),
            1e-12,
            1e-20,
        ),
        (
            spectra::spectra(state, shells, tsc(shells)).unwrap(),
            1e-3,
            1e-5,
        ),
    ]
}

/// Particles on planes x_i = (i + 0.3)L/M, plane i holding `occupancy[i]` copies of a K×K grid in
/// (y, z) (overlaps are allowed: the spectra are defined for any positions). For K = 5 every mode
/// with 0 < |b| or |c| ≤ 4 sums to zero over the (y, z) grid, so only (a, 0, 0) modes survive,
/// with ρ̂ = (m/2π) K² Σ_i occupancy_i exp(2πi a (i + 0.3)/M).
fn planes(occupancy: &[usize], box_length: f64) -> ParticleState {
    let (m, k) = (occupancy.len(), 5);
    let mut positions = Vec::new();
    for (i, &q) in occupancy.iter().enumerate() {
        for _ in 0..q {
            for j in 0..k {
                for l in 0..k {
                    positions.push(DVec3::new(
                        (i as f64 + 0.3) * box_length / m as f64,
                        (j as f64 + 0.1) * box_length / k as f64,
                        (l as f64 + 0.7) * box_length / k as f64,
                    ));
                }
            }
        }
    }
    let velocities = vec![DVec3::ZERO; positions.len()];
    ParticleState {
        box_length,
        positions,
        velocities,
    }
}

/// The occupancies q_i = q0 (1 + A cos(2π w i/M)) with q0 = 2, A = 1: integers for M/w = 6
/// (cos(πj/3) ∈ {±1, ±½}). They sample the density n(x) = n̄(1 + A cos(2πwx/L)), whose exact
/// amplitude is ρ̂(±w,0,0) = (m/2π)·N·A/2 (Σ_i cos² = M/2 holds exactly on the planes).
fn cosine_occupancy(planes: usize, wavenumber: usize) -> Vec<usize> {
    (0..planes)
        .map(|i| {
            let c = (2.0 * PI * (wavenumber * i) as f64 / planes as f64).cos();
            (2.0 + 2.0 * c).round() as usize
        })
        .collect()
}

/// `values[s]` (the spectrum `what` of shell s + 1) is below `bound` at every `s` of `shells`:
/// shells the state leaves dark.
fn assert_dark(values: &[f64], shells: impl IntoIterator<Item = usize>, bound: f64, what: &str) {
    for s in shells {
        assert!(
            values[s] < bound,
            "{what}({}) = {} should vanish (below {bound})",
            s + 1,
            values[s]
        );
    }
}

fn assert_close(got: f64, want: f64, rtol: f64, what: &str) {
    assert!(
        (got - want).abs() <= rtol * want.abs(),
        "{what}: got {got}, want {want} (rtol {rtol})"
    );
}

#[test]
fn a_density_wave_of_period_l_lights_up_r1_with_its_exact_amplitude() {
    // 6 planes, occupancies 4,3,1,0,1,3: the first x-alias is a = ±5 (shell 5), outside S = 4.
    let state = planes(&cosine_occupancy(6, 1), 13.0);
    let n = state.n() as f64;
    assert_eq!(state.n(), 300);
    // Two modes (±1,0,0) with |ρ̂|² = (m/2π)² (N A/2)², A = 1.
    let r1 = 2.0 * PREF2 * (n / 2.0).powi(2);
    for (spec, tol, dark) in all_methods(&state, 4) {
        assert_close(spec.r[0], r1, tol, "R(1)");
        assert_dark(&spec.r, 1..4, dark * r1, "R");
    }
}

#[test]
fn a_density_wave_of_period_half_l_lights_up_r2_with_its_exact_amplitude() {
    // 12 planes repeating 4,3,1,0,1,3: ρ̂ lives at a = ±2 (shell 2); aliases at a = ±10.
    let state = planes(&cosine_occupancy(12, 2), 9.0);
    let n = state.n() as f64;
    let r2 = 2.0 * PREF2 * (n / 2.0).powi(2);
    for (spec, tol, dark) in all_methods(&state, 4) {
        assert_close(spec.r[1], r2, tol, "R(2)");
        assert_dark(&spec.r, [0, 2, 3], dark * r2, "R");
    }
}

/// A simple cubic lattice of 6³ sites (offset from the origin) with velocity field `u(y)`.
/// Lattice sums of exp(2πi n x_j/L) over 6 points vanish for 0 < |n| ≤ 4, so ρ̂ = 0 in shells 1–4.
fn lattice_with_flow(box_length: f64, u: impl Fn(f64) -> DVec3) -> ParticleState {
    let m = 6;
    let h = box_length / m as f64;
    let mut positions = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                positions.push(DVec3::new(
                    (i as f64 + 0.2) * h,
                    (j as f64 + 0.45) * h,
                    (k as f64 + 0.8) * h,
                ));
            }
        }
    }
    let velocities = positions.iter().map(|x| u(x.y)).collect();
    ParticleState {
        box_length,
        positions,
        velocities,
    }
}

#[test]
fn a_shear_flow_lights_up_p1_and_its_transverse_part_with_the_exact_amplitude() {
    // u_x = U sin(2πy/L): p̂_x(0,±1,0) = (m/2π) U Σ_j sin θ_j e^{±iθ_j} = (m/2π) U (±i N/2), since
    // over 6 lattice planes Σ sin θ cos θ = 0 and Σ sin² θ = 6/2 exactly. The next y-alias is
    // b = ±5 (shell 5). Two modes: P(1) = 2 (m U N/(4π))², all of it transverse (p̂ ⊥ k).
    let (l, u0) = (11.0, 0.7);
    let state = lattice_with_flow(l, |y| DVec3::new(u0 * (2.0 * PI * y / l).sin(), 0.0, 0.0));
    let n = state.n() as f64;
    let p1 = 2.0 * (u0 * n / (4.0 * PI)).powi(2);
    for (spec, tol, dark) in all_methods(&state, 4) {
        assert_close(spec.p[0], p1, tol, "P(1)");
        assert_close(spec.p_transverse[0], p1, tol, "P⊥(1)");
        assert_dark(&spec.p, 1..4, dark * p1, "P");
        // A lattice: no density mode in shells 1–4.
        assert_dark(&spec.r, 0..4, dark * p1, "R");
    }
}

#[test]
fn a_longitudinal_wave_lights_up_p1_but_not_its_transverse_part() {
    // u_y = U sin(2πy/L): the same |p̂| as the shear flow, but p̂ ∥ k, so P⊥(1) = 0.
    let (l, u0) = (11.0, 0.7);
    let state = lattice_with_flow(l, |y| DVec3::new(0.0, u0 * (2.0 * PI * y / l).sin(), 0.0));
    let n = state.n() as f64;
    let p1 = 2.0 * (u0 * n / (4.0 * PI)).powi(2);
    for (spec, tol, dark) in all_methods(&state, 4) {
        assert_close(spec.p[0], p1, tol, "P(1)");
        assert_dark(&spec.p_transverse, [0], dark * p1, "P⊥");
    }
}

/// Independent uniform positions (overlaps allowed) and Maxwellian velocities at T = 1.
fn ideal_gas(n: usize, box_length: f64, seed: u64) -> ParticleState {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let positions = (0..n)
        .map(|_| {
            DVec3::new(
                rng.random::<f64>() * box_length,
                rng.random::<f64>() * box_length,
                rng.random::<f64>() * box_length,
            )
        })
        .collect();
    let velocities = maxwellian_velocities(n, 1.0, &mut rng);
    ParticleState {
        box_length,
        positions,
        velocities,
    }
}

/// Mean and sample variance.
fn mean_var(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

#[test]
fn the_ideal_gas_gives_its_expected_spectra_within_the_spread_over_seeds() {
    // Expectation: for independent uniform x_j and a lattice k ≠ 0, E e^{ik·(x_j − x_l)} = δ_jl, so
    // E|Σ_j e^{ik·x_j}|² = N and ⟨R(s)⟩ = modes_s · N m²/(4π²). Given the velocities,
    // E|Σ_j u_jα e^{ik·x_j}|² = Σ_j u_jα², and Σ_j |u_j|² = 3NT/m exactly (maxwellian_velocities
    // fixes T = 1 and zero momentum), so ⟨P(s)⟩ = modes_s · 3NmT/(4π²); P⊥ keeps 2 of the 3
    // components: ⟨P⊥(s)⟩ = (2/3)⟨P(s)⟩.
    //
    // Tolerance from the variance: Σ_j e^{ik·x_j}/√N is, for large N, a complex Gaussian, so
    // |ρ̂(k)|² is exponential (variance = mean²) and different half-space modes are uncorrelated
    // (their covariance is O(1/N) of the mean², from E e^{i(k−k')·x} = 0 for k ≠ k'). A shell
    // counts each of its modes_s/2 independent pairs twice, so Var R(s)/⟨R(s)⟩² = 2/modes_s; for P
    // the three components add three independent exponentials, so Var P/⟨P⟩² = 2/(3·modes_s); for
    // P⊥ two: 1/modes_s. Over n independent seeds the mean's relative standard error is
    // √(that/n). We allow 4 standard errors (a false failure has probability ≈ 6·10⁻⁵ per check),
    // and also check that the sample variance agrees with the derived one within 25%: a sum of
    // k iid exponentials has excess kurtosis 6/k, so the sample variance over n seeds has a
    // relative spread √((2 + 6/k)/n); the worst case, R(1) with k = 3, gives √(4/1200) = 0.058,
    // so 25% is more than 4σ.
    let (n, l, seeds, shells) = (400usize, 10.0, 1200u64, 4usize);
    let counts = modes::modes_per_shell(shells);
    let mut r = vec![Vec::new(); shells];
    let mut p = vec![Vec::new(); shells];
    let mut pt = vec![Vec::new(); shells];
    for seed in 0..seeds {
        let spec = spectra::spectra(&ideal_gas(n, l, 1000 + seed), shells, Method::Direct).unwrap();
        for s in 0..shells {
            r[s].push(spec.r[s]);
            p[s].push(spec.p[s]);
            pt[s].push(spec.p_transverse[s]);
        }
    }
    let nn = n as f64;
    for s in 0..shells {
        let modes_s = counts[s] as f64;
        let cases = [
            ("R", &r[s], modes_s * nn * PREF2, 2.0 / modes_s),
            (
                "P",
                &p[s],
                modes_s * 3.0 * nn * PREF2,
                2.0 / (3.0 * modes_s),
            ),
            ("P⊥", &pt[s], modes_s * 2.0 * nn * PREF2, 1.0 / modes_s),
        ];
        for (name, xs, expected, rel_var) in cases {
            let (mean, var) = mean_var(xs);
            let se = (rel_var / seeds as f64).sqrt();
            eprintln!(
                "{name}({}): mean/expected − 1 = {:+.4} ({:+.2} standard errors of {se:.4}), variance ratio {:.3}",
                s + 1,
                mean / expected - 1.0,
                (mean / expected - 1.0) / se,
                var / (rel_var * expected * expected)
            );
            assert!(
                (mean / expected - 1.0).abs() < 4.0 * se,
                "{name}({}) mean {mean} vs expected {expected}: {:.4} standard errors",
                s + 1,
                (mean / expected - 1.0) / se
            );
            let var_ratio = var / (rel_var * expected * expected);
            assert!(
                (0.75..1.25).contains(&var_ratio),
                "{name}({}) variance ratio {var_ratio} (derived variance is off)",
                s + 1
            );
        }
    }
}

#[test]
fn phase_tables_match_the_naive_sum_to_round_off() {
    for (n, shells, seed) in [(2, 1, 1), (37, 4, 2), (500, 6, 3), (5000, 2, 4)] {
        let state = ideal_gas(n, 7.3, seed);
        let naive = direct::naive_amplitudes(&state, shells);
        let fast = direct::amplitudes(&state, shells);
        assert_eq!(naive.modes, fast.modes);
        // Round-off of ~S complex products per factor, summed over N terms of modulus ≤ |u|.
        let scale = n as f64 * 5.0 / (2.0 * PI);
        for i in 0..naive.modes.len() {
            assert!((naive.rho[i] - fast.rho[i]).norm() < 1e-12 * scale);
            for c in 0..3 {
                let d = (naive.p[i][c] - fast.p[i][c]).norm();
                assert!(
                    d < 1e-12 * scale,
                    "n {n} S {shells} mode {:?}: {d:e} vs {scale}",
                    naive.modes[i]
                );
            }
        }
    }
}

/// The round-off bound of a direct sum against the naive control, for the amplitude of a mode of
/// shells ≤ S with weights w_j (1 for ρ̂, one velocity component for p̂), positions within R boxes
/// of the origin (R = max |x|/L, at least 1):
/// - each term's phase is off by at most (100·R + 30)·S·ε: the naive argument
///   2π(a x + b y + c z)/L carries ≲ 3ε of its modulus, ≤ 2π·3S·R; the tables' e^n carries n
///   complex products (≲ 4ε each), its exponential's argument error 2π·R·2ε and the polynomial's
///   own ≤ 4ε (`cis_turns`), for each of three factors: (57 + 38)·R·S + (12 + 12)·S;
/// - a sequential sum of N terms adds at most (N − 1)·ε·Σ|w_j| (Higham's γ_{N−1}), in each of the
///   two sums;
///
/// so |fast − naive| ≤ (2N + (100·R + 20)·S)·ε·Σ|w_j|/(2π). A wrong mode, sign or weight moves an
/// amplitude by O(√N) terms, orders of magnitude above it.
fn round_off_bound(n: usize, shells: usize, reach: f64, sum_abs_w: f64) -> f64 {
    let phase = (100.0 * reach.max(1.0) + 30.0) * shells as f64;
    (2.0 * n as f64 + phase) * f64::EPSILON * sum_abs_w / (2.0 * PI)
}

/// `fast` against the naive control's amplitudes within [`round_off_bound`], every mode and
/// component.
fn assert_within_round_off(state: &ParticleState, fast: &spectra::ModeAmplitudes, what: &str) {
    let naive = direct::naive_amplitudes(state, fast.shells);
    assert_eq!(naive.modes, fast.modes);
    let n = state.n();
    let reach = state
        .positions
        .iter()
        .map(|x| x.abs().max_element() / state.box_length)
        .fold(1.0, f64::max);
    let abs_u = |c: usize| state.velocities.iter().map(|u| u[c].abs()).sum::<f64>();
    let (rho_tol, p_tol) = (
        round_off_bound(n, fast.shells, reach, n as f64),
        [0, 1, 2].map(|c| round_off_bound(n, fast.shells, reach, abs_u(c))),
    );
    for i in 0..naive.modes.len() {
        let d = (naive.rho[i] - fast.rho[i]).norm();
        assert!(
            d <= rho_tol,
            "{what}: ρ̂{:?}: {d:e} > {rho_tol:e}",
            naive.modes[i]
        );
        for (c, tol) in p_tol.iter().enumerate() {
            let d = (naive.p[i][c] - fast.p[i][c]).norm();
            assert!(
                d <= *tol,
                "{what}: p̂{:?}[{c}]: {d:e} > {tol:e}",
                naive.modes[i]
            );
        }
    }
}

#[test]
fn the_vectorised_direct_sums_match_the_naive_control_within_their_round_off() {
    // N across the kernel's lane (4), block (32) and chunk (2048) sizes and the scan's boxes
    // (N ≈ 2 000 and 7 000 at φ = 0.05: L ≈ 27.6 and 41.9); small, scan-sized and large boxes;
    // every second case also with positions unwrapped by up to three boxes.
    let cases = [
        (2, 3.0, 1),
        (5, 3.0, 4),
        (100, 5.0, 2),
        (2049, 27.6, 4),
        (2049, 27.6, 6),
        (7075, 41.9, 4),
        (300, 200.0, 3),
    ];
    for (k, &(n, l, shells)) in cases.iter().enumerate() {
        let mut state = ideal_gas(n, l, 100 + k as u64);
        let mut rng = rand::rngs::StdRng::seed_from_u64(k as u64);
        for pass in ["wrapped", "unwrapped"] {
            let what = format!("N = {n}, L = {l}, S = {shells}, {pass}");
            assert_within_round_off(&state, &direct::amplitudes(&state, shells), &what);
            let first = direct::first_shell_amplitudes(&state);
            assert_within_round_off(&state, &first, &format!("{what}, first shell"));
            if k % 2 == 0 {
                break;
            }
            for x in &mut state.positions {
                let mut shift = || rng.random_range(-3..=3) as f64 * l;
                *x += DVec3::new(shift(), shift(), shift());
            }
        }
    }
}

#[test]
fn the_first_shell_spectra_are_the_direct_sums_to_round_off_and_refuse_bad_states() {
    let state = ideal_gas(3000, 30.0, 9);
    let fast = spectra::first_shell_spectra(&state).unwrap();
    let exact = spectra::spectra(&state, 1, Method::Direct).unwrap();
    // R(1) = 2 Σ|ρ̂|² over 3 modes: a relative error of the amplitudes of δ moves it by ≲ 2δ;
    // round_off_bound / |ρ̂| ≈ (2N)·ε·N/(2π)/(√N/2π) ~ 10⁻⁹ here.
    for (a, b) in [(fast.r[0], exact.r[0]), (fast.p[0], exact.p[0])] {
        assert!((a - b).abs() <= 1e-9 * b, "{a} vs {b}");
    }
    assert_eq!(fast.modes_per_shell, vec![6]);
    let mut bad = state.clone();
    bad.velocities[7].y = f64::NAN;
    assert!(spectra::first_shell_spectra(&bad).is_err());
}

#[test]
fn a_non_finite_particle_is_named_by_every_method() {
    // The direct sums check the particles only where their amplitudes came out non-finite
    // (src/spectra/mod.rs, `checked_after`): every kind of bad value must still be named.
    let state = ideal_gas(300, 12.0, 5);
    let bad_values = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    for (k, &v) in bad_values.iter().enumerate() {
        for position in [true, false] {
            let mut bad = state.clone();
            let index = 40 + 70 * k;
            if position {
                bad.positions[index].z = v;
            } else {
                bad.velocities[index].x = v;
            }
            let named = Err(spectra::SpectraError::NonFinite { index });
            for method in [Method::Direct, Method::Auto, tsc(4)] {
                let got = spectra::amplitudes(&bad, 4, method).map(|_| ());
                assert_eq!(
                    got,
                    named,
                    "{v} in a {}",
                    ["velocity", "position"][position as usize]
                );
            }
            let first = spectra::first_shell_spectra(&bad).map(|_| ());
            assert_eq!(first, named);
        }
    }
    assert!(spectra::amplitudes(&state, 4, Method::Direct).is_ok());
}

/// Largest relative difference of R and P over shells 1..=S between two spectra.
fn max_rel_diff(a: &Spectra, b: &Spectra) -> f64 {
    a.r.iter()
        .zip(&b.r)
        .chain(a.p.iter().zip(&b.p))
        .map(|(x, y)| ((x - y) / y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn mesh_and_direct_agree_on_a_random_gas_of_1e5_particles() {
    // Measured (seed 5, N = 10⁵, L = 50, S = 4, grid 64³), max relative difference of R and P over
    // shells 1–4 (also in BENCHMARKS.md): CIC 4.2e-4, TSC 6.1e-5, PCS 2.1e-7. The tolerances are
    // about 3× the measured values, since the alias error is itself random (it depends on the
    // configuration); the order of the three is the 1/M^(2p)-like ordering the window theory
    // predicts, which is what makes the numbers trustworthy and not luck.
    let state = ideal_gas(100_000, 50.0, 5);
    let exact = spectra::spectra(&state, 4, Method::Direct).unwrap();
    for (window, tol) in [
        (Window::Cic, 1.5e-3),
        (Window::Tsc, 2e-4),
        (Window::Pcs, 1e-6),
    ] {
        let approx = spectra::spectra(&state, 4, Method::Mesh { window, grid: 64 }).unwrap();
        let d = max_rel_diff(&approx, &exact);
        eprintln!("direct vs mesh {window:?} 64³, N = 1e5, shells 1-4: max rel diff {d:.3e}");
        assert!(d < tol, "{window:?}: {d}");
    }
}

#[test]
fn auto_picks_direct_for_small_systems_and_the_mesh_for_large_ones() {
    assert_eq!(spectra::choose_method(2096, 4), Method::Direct);
    assert!(matches!(
        spectra::choose_method(1_000_000, 8),
        Method::Mesh { .. }
    ));
    assert_eq!(spectra::choose_method(1_000_000, 12), Method::Direct);
}

#[test]
fn bad_inputs_are_refused_with_errors_not_panics() {
    let state = ideal_gas(10, 5.0, 1);
    assert!(spectra::spectra(&state, 0, Method::Auto).is_err());
    assert!(spectra::spectra(
        &state,
        4,
        Method::Mesh {
            window: Window::Tsc,
            grid: 8
        }
    )
    .is_err());
    let mut bad = state.clone();
    bad.positions[3].x = f64::NAN;
    assert!(spectra::spectra(&bad, 4, Method::Auto).is_err());
    let mut bad = state;
    bad.box_length = 0.0;
    assert!(spectra::spectra(&bad, 4, Method::Auto).is_err());
}

#[test]
fn the_coarse_grained_velocity_field_averages_each_cell_of_l_over_5() {
    use granhcs_gpu::pictures::{coarse_grained_velocity, FIELD_CELLS};
    // 10³ lattice sites, two per cell side of L/5: every cell holds exactly 8 particles.
    let l = 10.0;
    let mut positions = Vec::new();
    for i in 0..10 {
        for j in 0..10 {
            for k in 0..10 {
                positions.push(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5));
            }
        }
    }
    // u_x = sin(2πy/L): a cell's mean is the mean of sin over its two y planes, whose sign is
    // that of sin at the cell centre (cells 0–1 positive, 3–4 negative, 2 straddles 0 → 0).
    let velocities = positions
        .iter()
        .map(|x| DVec3::new((2.0 * PI * x.y / l).sin(), 1.0, -2.0))
        .collect();
    let state = ParticleState {
        box_length: l,
        positions,
        velocities,
    };
    let cells = coarse_grained_velocity(&state, FIELD_CELLS);
    for ix in 0..5 {
        for iy in 0..5 {
            for iz in 0..5 {
                let (u, count) = cells[(ix * 5 + iy) * 5 + iz];
                assert_eq!(count, 8);
                let y = [2.0 * iy as f64 + 0.5, 2.0 * iy as f64 + 1.5];
                let want = y.iter().map(|y| (2.0 * PI * y / l).sin()).sum::<f64>() / 2.0;
                assert!((u.x - want).abs() < 1e-12);
                assert!((u.y - 1.0).abs() < 1e-12 && (u.z + 2.0).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn unwrapped_coordinates_give_the_spectra_of_the_wrapped_state() {
    // exp(ik·(x + nL)) = exp(ik·x): every method must see a periodic image as the same particle.
    let state = ideal_gas(3000, 12.0, 8);
    let mut shifted = state.clone();
    for (i, x) in shifted.positions.iter_mut().enumerate() {
        *x += DVec3::new(12.0, -24.0, 36.0) * (i % 3) as f64;
    }
    for method in [Method::Direct, tsc(4)] {
        let a = spectra::spectra(&state, 4, method).unwrap();
        let b = spectra::spectra(&shifted, 4, method).unwrap();
        // Round-off: shifts of up to 72 = 6L lose ~3 bits of each coordinate.
        assert!(
            max_rel_diff(&b, &a) < 1e-9,
            "{method:?}: {}",
            max_rel_diff(&b, &a)
        );
    }
}

#[test]
fn the_method_rule_switches_to_the_mesh_near_1_4e5_particles_at_eight_shells_never_at_four() {
    // The documented switch points of spectra::choose_method (recalibrated in issue 25 item 2:
    // the 4-shell direct sum costs less than twice the mesh's deposit at any N).
    let is_mesh = |n, s| matches!(spectra::choose_method(n, s), Method::Mesh { .. });
    assert!(!is_mesh(1_000_000, 4) && !is_mesh(100_000_000, 4));
    assert!(!is_mesh(100_000, 8) && is_mesh(200_000, 8));
}

// --- Where the kinetic energy is (issue 17, item 1): src/spectra/mode_energy.rs ---

/// The mode energies written out as their definition reads, independently of the phase tables
/// and the half-space doubling: for every n with |n|² = 1, 2, 3 (both members of each pair),
/// p̃ = Σ_j u_j (cos k·x_j + i sin k·x_j), E⊥ = |p̃ − (p̃·k̂)k̂|²/(2N), E∥ = |p̃·k̂|²/(2N).
fn mode_energy_by_direct_sum(s: &ParticleState) -> ([f64; 3], [f64; 3]) {
    let (mut t, mut l) = ([0.0; 3], [0.0; 3]);
    let n = s.n() as f64;
    for a in -2i32..=2 {
        for b in -2i32..=2 {
            for c in -2i32..=2 {
                let q = a * a + b * b + c * c;
                if !(1..=3).contains(&q) {
                    continue;
                }
                let nv = DVec3::new(a as f64, b as f64, c as f64);
                let k = nv * (2.0 * PI / s.box_length);
                let (mut re, mut im) = (DVec3::ZERO, DVec3::ZERO);
                for (x, u) in s.positions.iter().zip(&s.velocities) {
                    let ph = k.dot(*x);
                    re += *u * ph.cos();
                    im += *u * ph.sin();
                }
                let kh = nv.normalize();
                let par = re.dot(kh).powi(2) + im.dot(kh).powi(2);
                let all = re.length_squared() + im.length_squared();
                l[q as usize - 1] += par / (2.0 * n);
                t[q as usize - 1] += (all - par) / (2.0 * n);
            }
        }
    }
    (t, l)
}

#[test]
fn mode_energy_matches_a_direct_sum_over_particles() {
    use granhcs_gpu::spectra::mode_energy::mode_energy;
    // A gas with a planted shear wave u_y = 0.5 cos(2πx/L) on |n|² = 1, so the transverse part
    // is far above the thermal level and both paths must agree on a large and a small number.
    let mut s = ideal_gas(700, 11.0, 5);
    for (x, u) in s.positions.iter().zip(s.velocities.iter_mut()) {
        u.y += 0.5 * (2.0 * PI * x.x / 11.0).cos();
    }
    let m = mode_energy(&s).unwrap();
    let (t, l) = mode_energy_by_direct_sum(&s);
    // Both are sums of ~N terms of size ~1 in f64: round-off ~1e-16·√N relative; 1e-12 is the
    // issue's bound and leaves three orders of magnitude.
    for q in 0..3 {
        assert!(
            (m.transverse[q] - t[q]).abs() <= 1e-12 * t[q],
            "t{q}: {} vs {}",
            m.transverse[q],
            t[q]
        );
        assert!(
            (m.longitudinal[q] - l[q]).abs() <= 1e-12 * l[q],
            "l{q}: {} vs {}",
            m.longitudinal[q],
            l[q]
        );
    }
    // The planted wave: E⊥(|n|²=1) ≈ N·0.25/4 = 43.75 above a thermal level ~6·T = 6.
    assert!(m.transverse[0] > 30.0, "{m:?}");
    assert!((m.total - s.kinetic_energy()).abs() < 1e-12 * m.total);
}

#[test]
fn mode_energy_of_an_equilibrium_gas_is_equipartition() {
    use granhcs_gpu::spectra::mode_energy::{mode_energy, MODES_PER_SQUARED_SHELL};
    // e = 1 equilibrium: independent Maxwellian velocities (uniform positions). Expected: every
    // multiple of equipartition is 1 and the thermal ratio is 1 (module documentation).
    // Scatter of one sample: the M modes of a shell are M/2 independent complex vectors; the
    // transverse part holds 2 complex = 4 real Gaussian components each, so E⊥ ∝ χ² with
    // ν⊥ = 2M degrees of freedom (relative variance 2/ν⊥), E∥ with ν∥ = M; dividing by the
    // total energy (3N degrees of freedom) adds 2/(3N). Over K independent samples the mean
    // multiple has σ = √((2/ν + 2/(3N))/K); we allow 4σ (a false failure in ~1/16000 per value).
    let (n, k) = (500usize, 400usize);
    let mut sum_t = [0.0; 3];
    let mut sum_l = [0.0; 3];
    let mut sum_ratio = 0.0;
    for seed in 0..k as u64 {
        let m = mode_energy(&ideal_gas(n, 20.0, 1000 + seed)).unwrap();
        let (t, l) = (m.transverse_equipartition(), m.longitudinal_equipartition());
        for q in 0..3 {
            sum_t[q] += t[q] / k as f64;
            sum_l[q] += l[q] / k as f64;
        }
        sum_ratio += m.thermal_ratio() / k as f64;
    }
    for q in 0..3 {
        let modes = MODES_PER_SQUARED_SHELL[q] as f64;
        for (what, mean, dof) in [
            ("transverse", sum_t[q], 2.0 * modes),
            ("longitudinal", sum_l[q], modes),
        ] {
            let sigma = ((2.0 / dof + 2.0 / (3.0 * n as f64)) / k as f64).sqrt();
            assert!(
                (mean - 1.0).abs() <= 4.0 * sigma,
                "{what} |n|² = {}: {mean} against 1 ± {sigma}",
                q + 1
            );
        }
    }
    // The thermal ratio: the 78 mode degrees of freedom out of 3N fluctuate with the same
    // χ² law; σ of one sample ≈ (78/3N)·√(2/78) ≈ 0.0088, over K samples 4.5σ ≈ 0.002.
    assert!((sum_ratio - 1.0).abs() < 0.002, "thermal ratio {sum_ratio}");
}

#[test]
fn mode_energy_from_the_spectra_observers_amplitudes_is_mode_energy_bit_for_bit() {
    use granhcs_gpu::spectra::mode_energy::{mode_energy, mode_energy_from_amplitudes};
    // The spectra observer hands its 4-shell direct sum to the mode energies (issue 25 item 2);
    // the direct sum gives each mode the same bits whatever the shells, so nothing may move.
    for (n, seed) in [(100, 1), (2049, 2)] {
        let s = ideal_gas(n, 15.0, seed);
        let four = direct::amplitudes(&s, 4);
        assert_eq!(mode_energy_from_amplitudes(&s, &four), mode_energy(&s));
        assert!(mode_energy(&s).is_some());
    }
    // Amplitudes that cannot serve are refused, not misread: one shell lacks |n|² = 2, 3.
    let s = ideal_gas(500, 15.0, 3);
    assert_eq!(
        mode_energy_from_amplitudes(&s, &direct::amplitudes(&s, 1)),
        None
    );
}
