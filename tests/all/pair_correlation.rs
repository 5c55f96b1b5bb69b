//! g(r): the ideal gas gives 1, a lattice gives its coordination shell, and equilibrium hard
//! spheres give the Carnahan–Starling contact value.

use glam::DVec3;
use granhcs_gpu::pair_correlation::{carnahan_starling_chi, pair_correlation};
use granhcs_gpu::state::{initial_state, minimum_image, wrap_position, ParticleState};
use rand::{Rng, SeedableRng};

#[test]
fn carnahan_starling_has_its_known_values_and_virial_slope() {
    assert_eq!(carnahan_starling_chi(0.0), 1.0);
    // (1 − 0.05)/0.9³ = 0.95/0.729.
    assert!((carnahan_starling_chi(0.1) - 0.95 / 0.729).abs() < 1e-15);
    // The exact second virial term: χ = 1 + (5/2)φ + O(φ²).
    let h = 1e-6;
    assert!(((carnahan_starling_chi(h) - 1.0) / h - 2.5).abs() < 1e-4);
}

#[test]
fn independent_uniform_positions_give_g_equal_to_one_within_counting_noise() {
    // Pair counts per bin are sums of nearly independent indicators: variance ≈ mean, so each
    // bin's g has relative standard deviation 1/√(ideal pairs). Allow 5σ per bin (40 bins, so
    // a false alarm needs a ≥ 5σ excursion: probability ≈ 2·10⁻⁵).
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let l = 20.0;
    let state = ParticleState {
        box_length: l,
        positions: (0..4000)
            .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()) * l)
            .collect(),
        velocities: vec![DVec3::ZERO; 4000],
    };
    let g = pair_correlation(&state, 4.0, 40).unwrap();
    for b in 1..40 {
        let sigma = 1.0 / g.ideal_pairs[b].sqrt();
        assert!(
            (g.g[b] - 1.0).abs() < 5.0 * sigma,
            "bin {b} at r = {}: g = {} (σ = {sigma})",
            g.r[b],
            g.g[b]
        );
    }
    // The cell list (r_max = 4 gives 5 cells per side) and all pairs (r_max = 9 gives 2) agree on
    // the bins they share.
    let all_pairs = pair_correlation(&state, 8.0, 80).unwrap();
    assert_eq!(&all_pairs.pairs[..40], &g.pairs[..]);
}

#[test]
fn a_simple_cubic_lattice_puts_six_neighbours_at_the_lattice_spacing() {
    let (m, a) = (8usize, 1.5);
    let mut positions = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                positions.push(DVec3::new(i as f64, j as f64, k as f64) * a + 0.1);
            }
        }
    }
    let n = positions.len();
    let state = ParticleState {
        box_length: m as f64 * a,
        positions,
        velocities: vec![DVec3::ZERO; n],
    };
    // 17 bins: the spacing 1.5 falls mid-bin (12.75 bin widths), not on an edge where round-off
    // could move pairs to the neighbouring bin.
    let g = pair_correlation(&state, 2.0, 17).unwrap();
    let bin = (a / g.dr) as usize;
    // 6 neighbours per particle, each pair once: 3N pairs; nothing closer.
    assert_eq!(g.pairs[bin], 3 * n as u64);
    assert!(g.pairs[..bin].iter().all(|&c| c == 0));
}

/// Hard-sphere Metropolis Monte Carlo: `sweeps` × N trial displacements, each uniform in a
/// cube of side 2δ, refused when it overlaps. Its stationary distribution is the equilibrium
/// hard-sphere one, whatever the start.
fn hard_sphere_mc(state: &mut ParticleState, sweeps: usize, delta: f64, rng: &mut impl Rng) {
    let l = state.box_length;
    let n = state.n();
    for _ in 0..sweeps {
        for _ in 0..n {
            let i = rng.random_range(0..n);
            let step = DVec3::new(
                rng.random_range(-delta..delta),
                rng.random_range(-delta..delta),
                rng.random_range(-delta..delta),
            );
            let trial = wrap_position(state.positions[i] + step, l);
            let overlaps = (0..n).any(|j| {
                j != i && minimum_image(trial - state.positions[j], l).length_squared() < 1.0
            });
            if !overlaps {
                state.positions[i] = trial;
            }
        }
    }
}

/// Contact value of equilibrium hard spheres at φ = 0.2 by Monte Carlo, with its standard error
/// and the contact value of the random-sequential-addition start: (MC, standard error, RSA).
///
/// The chain starts from random sequential addition and relaxes for 100 sweeps; then `blocks`
/// blocks of `per_block` samples, 3 sweeps apart. The standard error comes from the spread of
/// the block estimates (a block of 60+ sweeps is much longer than the contact value's
/// correlation time at δ = 0.12, so blocks are nearly independent).
fn mc_contact_value(blocks: usize, per_block: usize) -> (f64, f64, f64) {
    let (n, phi, bins, r_max) = (500, 0.2, 150, 3.0);
    let mut state = initial_state(n, phi, 1.0, 23).unwrap();
    let mut zero = pair_correlation(&state, r_max, bins).unwrap();
    let rsa = zero.contact_value(0.1).unwrap();
    zero.g.iter_mut().for_each(|g| *g = 0.0);
    let mut rng = rand::rngs::StdRng::seed_from_u64(29);
    hard_sphere_mc(&mut state, 100, 0.12, &mut rng);
    let mut block_values = Vec::new();
    let mut total = zero.clone();
    for _ in 0..blocks {
        let mut block = zero.clone();
        for _ in 0..per_block {
            hard_sphere_mc(&mut state, 3, 0.12, &mut rng);
            let g = pair_correlation(&state, r_max, bins).unwrap();
            for ((b, t), v) in block.g.iter_mut().zip(total.g.iter_mut()).zip(&g.g) {
                *b += v / per_block as f64;
                *t += v / (blocks * per_block) as f64;
            }
        }
        block_values.push(block.contact_value(0.1).unwrap());
    }
    let m = block_values.iter().sum::<f64>() / blocks as f64;
    let var = block_values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    (
        total.contact_value(0.1).unwrap(),
        (var / blocks as f64).sqrt(),
        rsa,
    )
}

/// Tolerance on |MC − CS|: 3 standard errors plus 1% for Carnahan–Starling itself (within
/// ~0.5% of simulations at φ = 0.2) and for extrapolating a straight line over (1, 1.1] (g is
/// convex there, so the line ends slightly below g(1⁺)).
fn contact_tolerance(se: f64, chi: f64) -> f64 {
    3.0 * se + 0.01 * chi
}

/// The Monte Carlo contact value at φ = 0.2 ([`mc_contact_value`] of `blocks` × `per_block`
/// samples) asserted to be χ_CS within [`contact_tolerance`]; returns the RSA start's value, χ_CS
/// and the tolerance.
fn assert_carnahan_starling_contact(blocks: usize, per_block: usize) -> (f64, f64, f64) {
    let phi = 0.2;
    let (contact, se, rsa) = mc_contact_value(blocks, per_block);
    let chi = carnahan_starling_chi(phi);
    let tol = contact_tolerance(se, chi);
    eprintln!(
        "contact value: MC {contact:.4} ± {se:.4}, RSA start {rsa:.4}, CS {chi:.4}, tol {tol:.4}"
    );
    assert!(
        (contact - chi).abs() < tol,
        "MC {contact} vs CS {chi} (tol {tol})"
    );
    (rsa, chi, tol)
}

#[test]
fn equilibrium_hard_spheres_have_the_carnahan_starling_contact_value() {
    // φ = 0.2: χ_CS = 0.9/0.8³ = 1.758. 200 samples (≈ 2 s): standard error ≈ 0.9%, so this
    // catches a normalisation error of g of a few percent, not the 3% between the RSA start and
    // equilibrium; the validation below has the statistics for that.
    assert_carnahan_starling_contact(10, 20);
}

#[test]
#[ignore = "validation: ~15 s; 1000 MC samples tell equilibrium from the RSA start"]
fn equilibrium_hard_spheres_match_carnahan_starling_closely_enough_to_exclude_rsa() {
    let (rsa, chi, tol) = assert_carnahan_starling_contact(20, 50);
    assert!(
        (rsa - chi).abs() > tol,
        "the window should exclude the RSA start {rsa}"
    );
}
