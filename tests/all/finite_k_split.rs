//! The split of the time origins by the shear modes' energy (`finite_k::split`, issue 26 item 5
//! candidate (c); docs/finite-k.md §3.4): on a linear Gaussian process both halves of either split
//! decay at the process's rate, and the share of the small half is the χ²₄ probability of a value
//! at or below its mean; where the damping follows a slow variable outside the mode the small
//! half of the own split decays faster, and where it rises with the other modes' energy the large
//! half of the others split does. The correlator and the estimator are the
//! instrument's own (`Correlator`, `exponential_rate`).

use granhcs_gpu::finite_k::correlator::Correlator;
use granhcs_gpu::finite_k::estimators::{exponential_rate, Window};
use granhcs_gpu::finite_k::fields::{ModeField, ModeSet};
use rand::{Rng, SeedableRng};
use rustfft::num_complex::Complex64;

/// One standard normal deviate (Box–Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// The damping of a |n|² = 1 mode at one step: its rate from the telegraph state s = ±1 and the
/// mean energy E₂ of the |n|² = 2 modes (both known at the step).
type Rate = dyn Fn(f64, f64) -> f64;

/// Transverse processes of the |n|² = 1 (3 modes) and |n|² = 2 (6 modes) groups, N = 1, two
/// polarisations × re/im = 4 real series per mode (C⊥(0) = 2 per polarisation at unit variance),
/// sampled every `dt` for `samples` samples: x(t + Δ) = a·x(t) + √(1 − e^{−2Γ₀Δ})·z, with
/// a = exp(−Γ₁Δ) and Γ₁ = `rate1(s, E₂)` for the |n|² = 1 modes (Γ₀ = 0.3 sets their noise),
/// and a = exp(−`rate2`·Δ) with matching noise (unit variance) for the |n|² = 2 modes. s is a
/// telegraph signal ±1 that flips with probability 0.01·Δ per step (a slow variable outside the
/// modes). `rate1` = 0.3: the linear process with C(t)/C(0) = e^{−0.3t}.
fn process(samples: usize, dt: f64, rate1: &Rate, rate2: f64, seed: u64) -> Correlator {
    let set = ModeSet::up_to(2).unwrap();
    assert_eq!(set.modes.len(), 9);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut corr = Correlator::new(set.clone(), 1, 40);
    let mut x = vec![[0.0f64; 4]; 9];
    let mut s = 1.0;
    let energy = |v: &[f64; 4]| v.iter().map(|a| a * a).sum::<f64>() / 2.0;
    for _ in 0..samples {
        if rng.random::<f64>() < 0.01 * dt {
            s = -s;
        }
        let e2 = (0..9)
            .filter(|&m| set.group[m] == 1)
            .map(|m| energy(&x[m]))
            .sum::<f64>()
            / 6.0;
        for (m, v) in x.iter_mut().enumerate() {
            let (gamma, noise) = if set.group[m] == 0 {
                (rate1(s, e2), (1.0 - (-2.0 * 0.3 * dt).exp()).sqrt())
            } else {
                (rate2, (1.0 - (-2.0 * rate2 * dt).exp()).sqrt())
            };
            let a = (-gamma * dt).exp();
            for c in v.iter_mut() {
                *c = a * *c + noise * normal(&mut rng);
            }
        }
        let zero = Complex64::new(0.0, 0.0);
        let fields: Vec<ModeField> = x
            .iter()
            .map(|v| ModeField {
                rho: zero,
                energy: zero,
                j_long: zero,
                j_perp: [Complex64::new(v[0], v[1]), Complex64::new(v[2], v[3]), zero],
            })
            .collect();
        corr.push(fields);
    }
    corr
}

const W: Window = Window {
    from: 1.0,
    floor: 0.15,
};

fn rate(dt: f64, c: &[f64]) -> f64 {
    exponential_rate(dt, c, W).unwrap().rate
}

#[test]
fn both_halves_of_a_linear_process_decay_at_its_rate() {
    // Γ = 0.3 (|n|² = 1) and 0.5 (|n|² = 2), 60 000 samples every 0.25. Expected scatter: the
    // whole of group 1 (3 modes × 4 real series over T = 1.5·10⁴) gives C(t)/C(0) to
    // ≈ √(1/(12ΓT)) ≈ 0.0043, its rate over the window t ∈ [1, 6.3] to ≈ (0.0043/0.15)/5 ≈ 2%;
    // a half has about half the origins (√2): ≈ 3%. Tolerance 12% of Γ, four such errors.
    let dt = 0.25;
    let c = process(60_000, dt, &|_, _| 0.3, 0.5, 5).correlations();
    let s = &c.split[0];
    let others = s
        .others
        .as_ref()
        .expect("two groups: the others split exists");
    for (name, half) in [
        ("own small", &s.own.small),
        ("own large", &s.own.large),
        ("others small", &others.small),
        ("others large", &others.large),
    ] {
        let r = rate(dt, half);
        assert!((r / 0.3 - 1.0).abs() < 0.12, "{name}: {r}");
    }
    // The share at or below the mean of e = |x|²/2 with |x|² ~ χ²₄ scaled: P(χ²₄ ≤ 4) =
    // 1 − e^{−2}(1 + 2) = 0.594. Its scatter: ≈ 3·ΓT·2 = 2.7·10⁴ nearly independent draws
    // (a decay time apart), 0.5/√(2.7·10⁴) ≈ 0.003; tolerance 0.02.
    let p = 1.0 - (-2.0f64).exp() * 3.0;
    assert!(
        (s.own.small_fraction - p).abs() < 0.02,
        "{} against {p}",
        s.own.small_fraction
    );
    // The small half holds less than the mean, the large more: C⊥(0) of each against the whole.
    assert!(s.own.small[0] < c.perp[0][0] && s.own.large[0] > c.perp[0][0]);
    // With one group there are no others.
    let one = Correlator::new(ModeSet::up_to(1).unwrap(), 1, 4).correlations();
    assert!(one.split.iter().all(|s| s.others.is_none()));
}

#[test]
fn the_halves_split_where_the_damping_follows_a_slow_variable_or_the_other_modes() {
    // (i) own: Γ₁ = 0.3·(1 ± 0.5) switching slowly (every ≈ 400 time units) between 0.15 and
    // 0.45 at a fixed noise, so a mode's variance is ∝ 1/Γ₁: the small-amplitude origins fall
    // mostly in the fast epochs and decay faster. A Python model of the same process (20 000
    // samples) gave 0.300 against 0.169 per unit time; the halves' scatter is ≈ 3% (previous
    // test), so "small at least 1.3 times large" fails only if the split does not work.
    // (ii) others: Γ₁ = 0.3·E₂/2 (E₂/2 is 1 on average) with slow |n|² = 2 modes (Γ₂ = 0.05, a
    // correlation time of 20 against 1/Γ₁ ≈ 3): origins where the other modes hold more energy
    // decay faster (model: 0.317 against 0.248): "large at least 1.15 times small". The same
    // model found the own split blind to (ii) (0.270, 0.266) and the others split blind to (i).
    let dt = 0.25;
    let c = process(60_000, dt, &|s, _| 0.3 * (1.0 + 0.5 * s), 0.5, 7).correlations();
    let (small, large) = (
        rate(dt, &c.split[0].own.small),
        rate(dt, &c.split[0].own.large),
    );
    assert!(small > 1.3 * large, "own: small {small}, large {large}");
    let c = process(60_000, dt, &|_, e2| 0.3 * e2 / 2.0, 0.05, 9).correlations();
    let o = c.split[0].others.as_ref().unwrap();
    let (small, large) = (rate(dt, &o.small), rate(dt, &o.large));
    assert!(large > 1.15 * small, "others: small {small}, large {large}");
}
