//! The pooled growth rate (src/scan/growth_pooled.rs; issue 26 item 3) on a synthetic process
//! with a known rate: a linear stochastic mode growing at s per cpp from a thermal amplitude,
//! forced by white noise, seen through a saturating top. Fixed seeds throughout; each tolerance is
//! derived in its test. The measurements on real scans are in VALIDATION.md, "Growth rates you
//! can lean on (issue 26 item 3)".

use granhcs_gpu::growth_fit::fit;
use granhcs_gpu::scan::growth_pooled::{
    aligned, aligned_jackknife_control, jackknife_control, on_grid, pooled, PooledGrowth,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// The synthetic process: 6 complex amplitudes (shell 1's three half-space modes, two
/// polarisations each, as P(1) sums them), each a(c + 1) = e^s a(c) + η with complex Gaussian
/// η of variance `FORCING` per step and a(0) of variance 1 (the thermal level); the observed
/// field is X = x/(1 + x/SATURATION), x = Σ|a|², sampled at cpp 0 and then every cpp from 5 on
/// (the dense sampler's pattern: quiet until the field wakes).
const MODES: usize = 6;
const FORCING: f64 = 0.01;
const SATURATION: f64 = 6.0e4;
const CPP: usize = 200;

/// One replica's samples: (cpp, X).
type Series = (Vec<f64>, Vec<f64>);

/// One replica's (cpp, X) series at amplitude rate `s`.
fn replica(rng: &mut StdRng, s: f64) -> Series {
    let mut gauss = |var: f64| -> (f64, f64) {
        let k = (0.5 * var).sqrt();
        (
            k * rng.sample::<f64, _>(StandardNormal),
            k * rng.sample::<f64, _>(StandardNormal),
        )
    };
    let mut a: Vec<(f64, f64)> = (0..MODES).map(|_| gauss(1.0)).collect();
    let grow = s.exp();
    let (mut cpp, mut x) = (Vec::new(), Vec::new());
    for c in 0..=CPP {
        if c == 0 || c >= 5 {
            let lin: f64 = a.iter().map(|(re, im)| re * re + im * im).sum();
            cpp.push(c as f64);
            x.push(lin / (1.0 + lin / SATURATION));
        }
        for m in a.iter_mut() {
            let (dr, di) = gauss(FORCING);
            *m = (grow * m.0 + dr, grow * m.1 + di);
        }
    }
    (cpp, x)
}

/// One replica that stays at the thermal level until cpp `onset` (each mode an AR(1) process of
/// unit variance, a(c + 1) = ρ a(c) + √(1 − ρ²) η, ρ = 0.5), then grows as [`replica`]'s; the
/// observed field as there, on the grid directly (every cpp).
fn late_replica(rng: &mut StdRng, s: f64, onset: usize) -> Vec<f64> {
    let mut gauss = |var: f64| -> (f64, f64) {
        let k = (0.5 * var).sqrt();
        (
            k * rng.sample::<f64, _>(StandardNormal),
            k * rng.sample::<f64, _>(StandardNormal),
        )
    };
    let mut a: Vec<(f64, f64)> = (0..MODES).map(|_| gauss(1.0)).collect();
    let (grow, rho) = (s.exp(), 0.5_f64);
    let quiet = (1.0 - rho * rho).sqrt();
    let mut y = Vec::new();
    for c in 0..=CPP {
        let lin: f64 = a.iter().map(|(re, im)| re * re + im * im).sum();
        y.push((lin / (1.0 + lin / SATURATION)).ln());
        for m in a.iter_mut() {
            *m = if c < onset {
                let (dr, di) = gauss(1.0);
                (rho * m.0 + quiet * dr, rho * m.1 + quiet * di)
            } else {
                let (dr, di) = gauss(FORCING);
                (grow * m.0 + dr, grow * m.1 + di)
            };
        }
    }
    y
}

/// `n` replicas' curves on the pooled estimator's grid, with their series.
fn curves(rng: &mut StdRng, s: f64, n: usize) -> (Vec<Vec<f64>>, Vec<Series>) {
    let series: Vec<_> = (0..n).map(|_| replica(rng, s)).collect();
    let curves = series
        .iter()
        .map(|(c, x)| on_grid(c, x, CPP + 1).unwrap())
        .collect();
    (curves, series)
}

/// The window of `p` as grid indices.
fn window_of(p: &PooledGrowth) -> (usize, usize) {
    (p.from_cpp as usize, p.to_cpp as usize)
}

/// The window rule's bias on this process: X = x/(1 + x/S) has d ln X/dc = 2s/(1 + x/S), and at
/// the window's upper end (70% of a rise of ln(S/x(0)) ≈ ln 10⁴ ≈ 9.2) x/S ≈ e^(−0.3·9.2) =
/// 0.063, so the local rate there is 6% low and the window's average less than that (the module
/// documentation of scan::growth: the same shape, the same 6%). The forcing adds to the mean's
/// growth per cpp MODES·FORCING/x in the ln, against the growth e^{2s} − 1; at the lower end of the
/// window x ≈ 6 e^(0.3·9.2) ≈ 95, so at s = 0.03 (the slowest here) 0.06/(0.062·95) = 1.0%. So the
/// pooled rate lies within 6% of s below and 1.5% above (rounded up), plus its statistical error.
const WINDOW_BIAS: (f64, f64) = (0.06, 0.015);

/// Assert that an estimate `rate` ± `ci` (its 95% interval) recovers the known rate `s`: within
/// [s(1 − WINDOW_BIAS.0) − ci, s(1 + WINDOW_BIAS.1) + ci], the window rule's bias plus the
/// estimate's statistical error; `what` says which estimate and window, for the failure message.
fn assert_recovers_within_window_bias(s: f64, rate: f64, ci: f64, what: &str) {
    assert!(
        rate >= s * (1.0 - WINDOW_BIAS.0) - ci && rate <= s * (1.0 + WINDOW_BIAS.1) + ci,
        "s = {s}: {what}"
    );
}

#[test]
fn the_pooled_rate_recovers_a_known_rate_within_its_ci_and_the_window_rules_bias() {
    for (seed, s) in [(1u64, 0.05), (2, 0.08), (3, 0.03)] {
        let mut rng = StdRng::seed_from_u64(seed);
        let (c, series) = curves(&mut rng, s, 50);
        let p = pooled(&c, None).expect("a window on the mean curve");
        let ci = p.estimate.ci95.unwrap();
        assert_eq!(p.replicas, 50);
        let what = format!(
            "pooled {} ± {ci} over [{}, {}]",
            p.estimate.rate, p.from_cpp, p.to_cpp
        );
        assert_recovers_within_window_bias(s, p.estimate.rate, ci, &what);
        // On a clean exponential today's per-replica estimator is precise too, and the two
        // agree: the mean of the fits is inside the pooled CI widened by the fits' own t·sem.
        let fits: Vec<f64> = series
            .iter()
            .filter_map(|(c, x)| fit(c, x).map(|f| f.rate))
            .collect();
        assert!(fits.len() >= 45, "s = {s}: {} fits of 50", fits.len());
        let n = fits.len() as f64;
        let mean = fits.iter().sum::<f64>() / n;
        let sd = (fits.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let sem95 = 2.02 * sd / n.sqrt();
        assert!(
            (mean - p.estimate.rate).abs() <= ci + sem95,
            "s = {s}: per-replica {mean} ± {sem95} against pooled {} ± {ci}",
            p.estimate.rate
        );
    }
}

#[test]
fn the_pooled_ci_covers_on_held_out_replicas_at_its_stated_rate() {
    // The window is chosen on one set of replicas (A), the rate and CI are measured on others
    // (B, 100 independent sets of 50), and the CI is held against the rate at that window of a
    // pool of 2000 further replicas (its own standard error is √(50/2000) ≈ 0.16 of a set's, so
    // it stands in for the estimator's limit). A 95% CI covers 95 of 100 sets on average; the
    // binomial standard deviation is 2.2, so fewer than 88 (3 of them below) fails.
    let s = 0.05;
    let mut rng = StdRng::seed_from_u64(26);
    let (a, _) = curves(&mut rng, s, 50);
    let w = window_of(&pooled(&a, None).unwrap());
    let (pool, _) = curves(&mut rng, s, 2000);
    let limit = pooled(&pool, Some(w)).unwrap().estimate.rate;
    let mut covered = 0;
    for _ in 0..100 {
        let (b, _) = curves(&mut rng, s, 50);
        let p = pooled(&b, Some(w)).unwrap();
        if (p.estimate.rate - limit).abs() <= p.estimate.ci95.unwrap() {
            covered += 1;
        }
    }
    assert!((88..=100).contains(&covered), "covered {covered} of 100");
    // And that limit is the known rate within the window rule's bias (the test above).
    assert!(
        limit >= s * (1.0 - WINDOW_BIAS.0) && limit <= s * (1.0 + WINDOW_BIAS.1),
        "limit {limit} at window {w:?}"
    );
}

#[test]
fn the_pooled_standard_error_is_the_literal_jackknife() {
    // The fast path (the mean and spread of the replicas' own slopes over the common window)
    // against the slow control (n mean curves with one replica deleted, each fitted): equal to
    // round-off, since the slope is linear in the curve.
    let mut rng = StdRng::seed_from_u64(7);
    let (c, _) = curves(&mut rng, 0.06, 20);
    let p = pooled(&c, None).unwrap();
    let (rate, se) = jackknife_control(&c, window_of(&p)).unwrap();
    assert!(
        (p.estimate.rate - rate).abs() <= 1e-12 * rate.abs(),
        "{} {rate}",
        p.estimate.rate
    );
    let fast = p.estimate.stderr.unwrap();
    assert!((fast - se).abs() <= 1e-9 * se, "{fast} {se}");
}

#[test]
fn a_flat_series_has_no_pooled_rate_and_one_replica_no_ci() {
    // A stable box's field: noise about a level, no rise of ln 20 on the mean curve.
    let mut rng = StdRng::seed_from_u64(3);
    let (c, _) = curves(&mut rng, -0.05, 20);
    assert_eq!(pooled(&c, None), None);
    // One growing replica: a rate, no interval.
    let (one, _) = curves(&mut rng, 0.05, 1);
    let p = pooled(&one, None).unwrap();
    assert_eq!(
        (p.estimate.stderr, p.estimate.ci95, p.replicas),
        (None, None, 1)
    );
}

#[test]
fn the_aligned_rate_recovers_a_known_rate_where_onsets_scatter_and_the_unaligned_one_does_not() {
    // Onsets drawn uniformly in 5..=100 cpp (sd 27 cpp) while the 30–70% window spans 0.4 of a
    // rise of ln(S/6) ≈ 9.2 at slope 2s: 37 cpp at s = 0.05, 23 at s = 0.08, so the replicas are at different
    // stages inside any common window and the unaligned mean curve is smeared (its slope is the
    // mean slope of those that are inside their rise there, lowered by those still on the floor
    // or already at the top). Aligned at each one's half-rise crossing, the window sees every
    // replica in its own exponential stretch: the rate is s within the window rule's bias (the
    // first test's WINDOW_BIAS, the same curve shape) and its CI.
    for (seed, s) in [(11u64, 0.05), (12, 0.08)] {
        let mut rng = StdRng::seed_from_u64(seed);
        let c: Vec<Vec<f64>> = (0..50)
            .map(|_| {
                let onset = rng.random_range(5..=100);
                late_replica(&mut rng, s, onset)
            })
            .collect();
        let p = aligned(&c).expect("a window on the aligned mean curve");
        let ci = p.estimate.ci95.unwrap();
        let u = pooled(&c, None).expect("a window on the unaligned mean curve");
        assert_eq!(p.replicas, 50);
        let what = format!(
            "aligned {} ± {ci} over τ [{}, {}]",
            p.estimate.rate, p.from_tau, p.to_tau
        );
        assert_recovers_within_window_bias(s, p.estimate.rate, ci, &what);
        // The target of issue 26 item 3 is met here: ±10% of the value.
        assert!(
            ci <= 0.1 * p.estimate.rate,
            "s = {s}: ci {ci} of {}",
            p.estimate.rate
        );
        // The alignment removed the onset scatter: the crossings scatter as the onsets do
        // (sd of U(5, 100) = 95/√12 = 27.4 cpp; the sample sd of 50 uniform draws has a relative
        // standard error √((1.8 − 1)/(4·50)) = 6.3%, so ±20% is 3σ; the crossings' own jitter
        // about onset + 46 cpp, a few cpp, adds in quadrature and is negligible against 27).
        let sd = p.crossing_sd.unwrap();
        assert!((21.9..=32.9).contains(&sd), "s = {s}: crossing sd {sd}");
        // The process does smear the unaligned mean curve: its pooled rate lies below the
        // window rule's band by more than its CI, i.e. this test tells the two apart.
        assert!(
            u.estimate.rate + u.estimate.ci95.unwrap() < s * (1.0 - WINDOW_BIAS.0),
            "s = {s}: unaligned {} ± {}",
            u.estimate.rate,
            u.estimate.ci95.unwrap()
        );
    }
}

#[test]
fn the_aligned_standard_error_is_the_literal_jackknife_with_the_alignment_redone() {
    // The fast path (sd of the replicas' own slopes over the aligned window / √n) against the
    // slow control (each delete-one subset aligned and averaged afresh, fitted over the same τ
    // window): equal to round-off, since each replica's shift and level are its own.
    let mut rng = StdRng::seed_from_u64(8);
    let c: Vec<Vec<f64>> = (0..20)
        .map(|_| {
            let onset = rng.random_range(5..=40);
            late_replica(&mut rng, 0.06, onset)
        })
        .collect();
    let p = aligned(&c).unwrap();
    let control = aligned_jackknife_control(&c).unwrap();
    let fast = p.estimate.stderr.unwrap();
    assert!((fast - control).abs() <= 1e-9 * control, "{fast} {control}");
}

#[test]
fn without_onset_scatter_the_aligned_and_unaligned_rates_agree() {
    // The first test's process (every replica starts growing at cpp 0): the alignment has
    // nothing to remove, and the two estimators of the same replicas agree within the
    // quadrature sum of their 95% half-widths (their windows differ by the crossing jitter, so
    // they are not identical).
    let mut rng = StdRng::seed_from_u64(1);
    let (c, _) = curves(&mut rng, 0.05, 50);
    let (u, a) = (pooled(&c, None).unwrap(), aligned(&c).unwrap());
    let tol = u.estimate.ci95.unwrap().hypot(a.estimate.ci95.unwrap());
    assert!(
        (u.estimate.rate - a.estimate.rate).abs() <= tol,
        "{} {} ± {tol}",
        u.estimate.rate,
        a.estimate.rate
    );
}
