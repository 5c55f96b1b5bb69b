//! The R-independent thresholds of issue 17 on synthetic data of known truth: the logistic fit
//! of the unstable fraction (src/scan/fit.rs), the growth-rate window on noisy
//! exponential-then-plateau signals and the zero crossing of growth rates in L
//! (src/scan/growth.rs), and the measured-ζ self-consistent length (src/scan/cooling.rs).

use granhcs_gpu::scan::fit::{fit, likely_bracket, logistic, Count};
use granhcs_gpu::scan::growth::{self, zero_crossing};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// Seeded Bernoulli verdicts: `r` replicas at each size of `sizes`, unstable with probability
/// logistic((L − h)/w).
fn synthetic_scan(rng: &mut impl Rng, sizes: &[f64], r: usize, h: f64, w: f64) -> Vec<Count> {
    sizes
        .iter()
        .map(|&l| {
            let p = logistic((l - h) / w);
            Count {
                l,
                unstable: (0..r).filter(|_| rng.random::<f64>() < p).count(),
                of: r,
            }
        })
        .collect()
}

fn grid_14_24() -> Vec<f64> {
    (14..=24).map(|l| l as f64).collect()
}

#[test]
fn the_logistic_fit_recovers_a_known_curve() {
    // R = 200 per size: the Fisher information for L½ is Σ R p(1 − p)/w² ≈ 330 at w = 0.6 on this
    // grid, σ(L½) ≈ 0.055; 4σ ≈ 0.22. The 10–90% width 2 ln 9·w = 2.64 has σ ≈ 10%; 35% allowed.
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (h, w) = (19.3, 0.6);
    let counts = synthetic_scan(&mut rng, &grid_14_24(), 200, h, w);
    let f = fit(&counts).expect("a fit");
    assert!((f.l_half - h).abs() < 0.22, "{f:?}");
    let (lo, up) = (f.lower95.unwrap(), f.upper95.unwrap());
    assert!(lo < h && h < up, "{f:?}");
    assert!(up - lo < 0.5, "interval too wide for R = 200: {f:?}");
    let width = 2.0 * 9f64.ln() * w;
    assert!(
        (f.width() - width).abs() < 0.35 * width,
        "{} vs {width}",
        f.width()
    );
    // The bracket R = 50 would most likely draw: the first size with an unstable replica is
    // where 1 − (1 − p)^50 first dominates: p(17) = 2.1%, 1 − 0.979^50 = 66%; p(16) = 0.4%,
    // 18%. So [16, 17], well below L½ = 19.3: the paper's bracket sits on the curve's foot.
    let (lower, upper, prob) = likely_bracket(&f, &grid_14_24(), 50).unwrap();
    assert_eq!((lower, upper), (Some(16.0), 17.0), "p = {prob}");
}

#[test]
fn the_fits_95_percent_interval_covers_the_truth_90_to_98_percent_of_the_time() {
    // 400 synthetic scans (R = 20 per size, sizes 14..24, L½ = 19.3, w = 0.6, seed 11). For a
    // correct 95% interval the number covering is Binomial(400, 0.95): σ = √(400·0.95·0.05)
    // = 4.4 scans (1.1%), so 90–98% is −4.6σ to +2.8σ around 95%.
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let (h, w, scans) = (19.3, 0.6, 400);
    let mut covered = 0;
    for _ in 0..scans {
        let counts = synthetic_scan(&mut rng, &grid_14_24(), 20, h, w);
        let Some(f) = fit(&counts) else { continue };
        if f.lower95.is_some_and(|lo| lo <= h) && f.upper95.is_some_and(|up| up >= h) {
            covered += 1;
        }
    }
    let share = covered as f64 / scans as f64;
    println!("coverage {share}");
    assert!((0.90..=0.98).contains(&share), "coverage {share}");
}

#[test]
fn no_fit_without_both_verdicts() {
    let all_stable: Vec<Count> = grid_14_24()
        .iter()
        .map(|&l| Count {
            l,
            unstable: 0,
            of: 10,
        })
        .collect();
    assert!(fit(&all_stable).is_none());
    let one_size = [Count {
        l: 20.0,
        unstable: 3,
        of: 10,
    }];
    assert!(fit(&one_size).is_none());
}

/// X(c) = F(ν + G/(1 + G/S)), G = exp(2sc), S = 10⁴ (growth.rs's logistic test curve), with the
/// thermal part ν log-normal of σ = 0.33 in ln (a χ² of 18 degrees of freedom: P(1)'s thermal
/// scatter) and a coherent grown part with 5% scatter, every `every` cpp up to 150 cpp.
fn noisy_growth(rng: &mut impl Rng, s: f64, every: f64) -> (Vec<f64>, Vec<f64>) {
    let thermal: Normal<f64> = Normal::new(0.0, 0.33).unwrap();
    let coherent: Normal<f64> = Normal::new(0.0, 0.05).unwrap();
    let n = (150.0 / every) as usize;
    (0..=n)
        .map(|i| {
            let c = i as f64 * every;
            let g = (2.0 * s * c).exp();
            let nu = thermal.sample(rng).exp();
            (
                c,
                3.0 * (nu + g / (1.0 + g / 1e4) * coherent.sample(rng).exp()),
            )
        })
        .unzip()
}

#[test]
fn the_growth_window_recovers_a_known_rate_from_dense_noisy_samples() {
    // Amplitude rates 0.04–0.09 per cpp (the theory's range at e = 0.25, issue 17). Expected
    // error of one fit: the window's curvature bias (within 6% of 2s at its ends, growth.rs)
    // plus the least-squares scatter, which the fit's own stderr estimates; 6% + 4 stderr per
    // fit, and over 20 seeds the mean within 6% + 4 standard errors of the mean.
    for s in [0.04, 0.06, 0.09] {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut rates = Vec::new();
        for _ in 0..20 {
            let (c, x) = noisy_growth(&mut rng, s, 1.0);
            let f = granhcs_gpu::growth_fit::fit(&c, &x).expect("a window");
            assert!(
                (f.rate - s).abs() <= 0.06 * s + 4.0 * f.stderr,
                "s = {s}: {f:?}"
            );
            assert!(
                f.samples >= 8,
                "s = {s}: only {} samples in the window",
                f.samples
            );
            rates.push(f.rate);
        }
        let m = rates.iter().sum::<f64>() / 20.0;
        let sd = (rates.iter().map(|r| (r - m).powi(2)).sum::<f64>() / 19.0).sqrt();
        assert!(
            (m - s).abs() <= 0.06 * s + 4.0 * sd / 20f64.sqrt(),
            "s = {s}: mean {m} ± {sd}"
        );
    }
}

#[test]
fn sparse_samples_miss_fast_growth_that_dense_samples_resolve() {
    // The diagnosis in miniature: at s = 0.09 the rise from floor to plateau takes
    // ln(10⁴)/(2s) ≈ 51 cpp; every 10 cpp the 30–70% window holds about two samples (no fit or a
    // biased one), every cpp about twenty.
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let (c, x) = noisy_growth(&mut rng, 0.09, 10.0);
    let sparse = granhcs_gpu::growth_fit::fit(&c, &x);
    let (c, x) = noisy_growth(&mut rng, 0.09, 1.0);
    let dense = granhcs_gpu::growth_fit::fit(&c, &x).unwrap();
    assert!(dense.samples >= 10, "{dense:?}");
    assert!(sparse.is_none_or(|f| f.samples < 5), "{sparse:?}");
}

#[test]
fn the_zero_crossing_recovers_a_known_threshold_with_honest_intervals() {
    // s(L) = a − b/L², a = 0.1, L₀ = 20 (b = 40), 8 replicas at each of L = 23, 26, 29, 32 with
    // Gaussian scatter σ = 0.006 (the measured rates' scatter is of this order). Fieller's
    // interval is exact for this model: over 400 sets (seed 5) the coverage is
    // Binomial(400, 0.95), σ = 1.1%; 90–98% allowed as for the logistic fit.
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let noise: Normal<f64> = Normal::new(0.0, 0.006).unwrap();
    let (a, l0) = (0.1, 20.0);
    let b = a * l0 * l0;
    let mut covered = 0;
    let mut estimates = Vec::new();
    for _ in 0..400 {
        let pts: Vec<(f64, f64)> = [23.0, 26.0, 29.0, 32.0]
            .iter()
            .flat_map(|&l| (0..8).map(move |_| l))
            .map(|l: f64| (l, a - b / (l * l) + noise.sample(&mut rng)))
            .collect();
        let z = zero_crossing(&pts).expect("a crossing");
        estimates.push(z.at.l_zero);
        if z.at.lower95.is_some_and(|lo| lo <= l0) && z.at.upper95.is_some_and(|up| up >= l0) {
            covered += 1;
        }
    }
    let share = covered as f64 / 400.0;
    assert!((0.90..=0.98).contains(&share), "coverage {share}");
    let m = estimates.iter().sum::<f64>() / 400.0;
    // The estimator's scatter here is ≈ 0.5 d; its mean over 400 within 0.15 of the truth.
    assert!((m - l0).abs() < 0.15, "mean L0 {m}");
}

#[test]
fn student_t_quantiles_match_tables() {
    // Two-sided 95% t quantiles (any statistics table): ν = 1: 12.706, 5: 2.571, 30: 2.042.
    for (nu, t) in [(1, 12.706), (5, 2.571), (30, 2.042)] {
        assert!(
            (granhcs_gpu::stats::student_t95(nu) - t).abs() < 1e-3,
            "ν = {nu}"
        );
    }
}

#[test]
fn dense_growth_rates_of_real_replicas_follow_the_measured_zeta_theory() {
    // A small fast case: e = 0.25, φ = 0.1, L/d = 18 (N = 1114), where P(1) grows e-fold in a few
    // cpp and saturates by ~20 cpp (issue 17). Six replicas, 40 cpp, each fitted from the dense
    // samples of src/protocol/growth_sampling.rs. Expected: the transverse rate
    // s⊥/ω = ζ/(2ω) − ηk²/(nω) of the modified theory with ζ₀* scaled to the cooling rate the
    // boxes show while the mode grows (R over cpp 0–20, ≈ 0.26 against Enskog's 0.323;
    // docs/theory-measured-zeta.md). The plain theory gives 0.079 and the regular 10-cpp
    // samples about 0.02 (issue 17); the measured-ζ value is ≈ 0.05. Tolerance: 4 standard
    // errors of the six-replica mean (replica scatter ≈ 0.01, so ≈ 0.016) plus 10% for what
    // Navier–Stokes order and the 30–70% window leave out.
    use granhcs_gpu::engine::edmd::run_edmd;
    use granhcs_gpu::protocol::growth_sampling::GrowthSampler;
    use granhcs_gpu::protocol::observers::SpectraObserver;
    use granhcs_gpu::protocol::{log_temperature_slope, Observer, Scene};
    use granhcs_gpu::scan::brackets::Mode;
    use granhcs_gpu::theory::measured::{evaluate_measured, ZetaScope};
    use granhcs_gpu::theory::Sonine;
    let (e, phi, l) = (0.25, 0.1, 18.0);
    let mut rates = Vec::new();
    let mut cooling = Vec::new();
    let mut box_l = 0.0;
    for seed in 1..=6u64 {
        let scene = Scene {
            e,
            phi,
            l_over_d: Some(l),
            cpp: 40.0,
            sample_every: 2.0,
            seed,
            ..Scene::default()
        }
        .resolve()
        .unwrap();
        let mut obs: Vec<Box<dyn Observer>> = vec![
            Box::new(SpectraObserver::new()),
            Box::new(GrowthSampler::new()),
        ];
        let (record, state) = run_edmd(&scene, None, &mut obs, &mut |_| {}).unwrap();
        let keys = obs[1].finish(&state, &record).unwrap();
        let dense = &keys[0].1;
        let fit = &dense["vortex"];
        assert!(
            fit["samples"].as_u64().unwrap() >= 8,
            "seed {seed}: {dense}"
        );
        rates.push(fit["rate"].as_f64().unwrap());
        cooling.push(-log_temperature_slope(&record.rows, 0.0, 20.0).unwrap());
        box_l = record.box_length;
    }
    let k = rates.len() as f64;
    let mean = rates.iter().sum::<f64>() / k;
    let sd = (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
    let r = cooling.iter().sum::<f64>() / k;
    let kk = 2.0 * std::f64::consts::PI / box_l;
    let theory = evaluate_measured(e, phi, Sonine::Modified, r, ZetaScope::Everywhere)
        .hydro()
        .s_transverse_per_cpp(kk);
    let plain = growth::theory_rate(e, phi, box_l, Mode::Vortex, Sonine::Modified);
    println!("fitted {mean:.4} ± {sd:.4} (sd), cooling {r:.4}, measured-zeta theory {theory:.4}, plain {plain:.4}");
    assert!(
        (mean - theory).abs() <= 4.0 * sd / k.sqrt() + 0.1 * theory,
        "fitted {mean} ± {sd} against {theory} (R = {r})"
    );
    assert!(
        mean > 0.035,
        "the dense fit measures the growth, not the saturation: {mean}"
    );
}
