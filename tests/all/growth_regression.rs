//! The regression growth rate (src/scan/growth_regression.rs; issue 26 item 3) on synthetic linear
//! processes with a known propagator: shell 1's three wave vectors, each a complex (ρ, ε, i j∥)
//! triple x(c + 1) = A x(c) + B ξ with white Gaussian ξ and random initial amplitudes, and a
//! transverse pair j⊥(c + 1) = e^{s⊥} j⊥(c) + η, sampled as the dense sampler does (cpp 0, then
//! every cpp from 5 on, the odd ones 2/N late as edmd's whole-collision clock puts them). Fixed
//! seeds; each tolerance is derived in its test. The measurements on real scans are in
//! VALIDATION.md, "The regression estimator".

use glam::DMat3;
use granhcs_gpu::scan::brackets::Mode;
use granhcs_gpu::scan::growth_regression::{regression, RegressionGrowth, Window};
use granhcs_gpu::scan::line::GrowthAmplitudes;
use granhcs_gpu::theory::eigen::eigenvalues_3x3;
use granhcs_gpu::theory::{evaluate, Sonine};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Last cpp sampled, and the window fitted: origins 5..=59, τ = 1 (the default rule's lag).
pub(crate) const CPP: usize = 60;
const WINDOW: Window = Window {
    from_cpp: 5.0,
    to_cpp: CPP as f64,
    tau: 1.0,
};

/// The forcing's Cholesky factor (correlated, unequal: the regression must not care).
const B: [[f64; 3]; 3] = [[0.3, 0.0, 0.0], [0.1, 0.5, 0.0], [0.0, 0.2, 0.4]];

/// Row-major matrix times vector.
fn apply(a: &[[f64; 3]; 3], x: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|j| a[i][j] * x[j]).sum())
}

/// One replica of the process with longitudinal one-step propagator `a` (row-major) and
/// transverse factor `perp`.
pub(crate) fn replica(rng: &mut StdRng, a: &[[f64; 3]; 3], perp: f64) -> GrowthAmplitudes {
    let mut g = || rng.sample::<f64, _>(StandardNormal);
    // Per wave vector: real and imaginary parts of x, and of two transverse polarisations.
    let mut x: Vec<[[f64; 3]; 2]> = (0..3).map(|_| [[g(), g(), g()], [g(), g(), g()]]).collect();
    let mut p: Vec<[f64; 4]> = (0..3).map(|_| [g(), g(), g(), g()]).collect();
    let mut out = GrowthAmplitudes {
        cpp: Vec::new(),
        modes: vec![[0, 0, 1], [0, 1, 0], [1, 0, 0]],
        rho: Vec::new(),
        energy: Vec::new(),
        j_long: Vec::new(),
        j_perp: Vec::new(),
    };
    for c in 0..=CPP {
        if c == 0 || c >= 5 {
            // edmd's clock: a sample lands up to 2/N after its target (N odd).
            out.cpp
                .push(c as f64 + if c % 2 == 1 { 0.0006 } else { 0.0 });
            let pair = |f: &dyn Fn(&[[f64; 3]; 2]) -> [f64; 2]| -> Vec<f64> {
                x.iter().flat_map(f).collect()
            };
            out.rho.push(pair(&|v| [v[0][0], v[1][0]]));
            out.energy.push(pair(&|v| [v[0][1], v[1][1]]));
            // The third variable is i·j∥: j∥ = −i·x₃ = (Im x₃, −Re x₃).
            out.j_long.push(pair(&|v| [v[1][2], -v[0][2]]));
            // j⊥ along two axes (x, y) of each wave vector, z empty: 3 complex components.
            out.j_perp.push(
                p.iter()
                    .flat_map(|q| [q[0], q[1], q[2], q[3], 0.0, 0.0])
                    .collect(),
            );
        }
        for v in x.iter_mut() {
            for part in v.iter_mut() {
                let xi = apply(&B, &[g(), g(), g()]);
                let next = apply(a, part);
                *part = [0, 1, 2].map(|i| next[i] + xi[i]);
            }
        }
        for q in p.iter_mut() {
            for u in q.iter_mut() {
                *u = perp * *u + 0.3 * g();
            }
        }
    }
    out
}

/// A set of `n` replicas.
fn set(rng: &mut StdRng, a: &[[f64; 3]; 3], perp: f64, n: usize) -> Vec<GrowthAmplitudes> {
    (0..n).map(|_| replica(rng, a, perp)).collect()
}

/// The one-step propagator with a real eigenvalue e^{s} and a damped rotation e^{−γ ± iω}, in a
/// skewed basis P (A = P·D·P⁻¹: non-normal, as the hydrodynamic matrix is).
pub(crate) fn propagator(s: f64, gamma: f64, omega: f64) -> [[f64; 3]; 3] {
    let p = DMat3::from_cols_array_2d(&[[1.0, 0.2, 0.1], [0.3, 1.0, -0.2], [0.0, 0.4, 1.0]]);
    let e = (-gamma).exp();
    let (c, sn) = (omega.cos(), omega.sin());
    let d = DMat3::from_cols_array_2d(&[
        [s.exp(), 0.0, 0.0],
        [0.0, e * c, e * sn],
        [0.0, -e * sn, e * c],
    ]);
    (p * d * p.inverse()).transpose().to_cols_array_2d()
}

/// The estimates of `sets` independent sets of 50 replicas.
fn estimates(
    seed: u64,
    a: &[[f64; 3]; 3],
    perp: f64,
    sets: usize,
    mode: Mode,
) -> Vec<RegressionGrowth> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..sets)
        .map(|_| {
            let reps = set(&mut rng, a, perp, 50);
            let refs: Vec<&GrowthAmplitudes> = reps.iter().collect();
            regression(&refs, mode, WINDOW).expect("a rate")
        })
        .collect()
}

/// Mean and sample sd.
pub(crate) fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

/// The checks of a known rate over independent sets: (1) no bias: the sets' mean within 3 of its
/// standard errors (sd/√sets) of the truth; (2) the jackknife standard error is the scatter: the
/// sets' mean stderr within 30% of the sd across sets (with 40 sets the sd itself is known to
/// ±11%, 1/√(2·39), and the jackknife of a ratio estimator to about ±10%: 30% is about 2σ of their
/// quotient); (3) the CI covers: at least 34 of 40 intervals contain the truth (95% expected, 38;
/// binomial sd 1.4; 34 is 2.9 sd below).
fn check_known(name: &str, truth: f64, est: &[RegressionGrowth]) {
    let rates: Vec<f64> = est.iter().map(|r| r.estimate.rate).collect();
    let (m, sd) = mean_sd(&rates);
    let n = est.len() as f64;
    assert!(
        (m - truth).abs() < 3.0 * sd / n.sqrt(),
        "{name}: mean {m} ± {} against {truth}",
        sd / n.sqrt()
    );
    let se = est.iter().map(|r| r.estimate.stderr.unwrap()).sum::<f64>() / n;
    assert!(
        (se / sd - 1.0).abs() < 0.3,
        "{name}: jackknife se {se}, sd across sets {sd}"
    );
    let covered = est
        .iter()
        .filter(|r| (r.estimate.rate - truth).abs() <= r.estimate.ci95.unwrap())
        .count();
    assert!(
        covered >= 34,
        "{name}: {covered} of {} intervals cover {truth}",
        est.len()
    );
    eprintln!("{name}: truth {truth}, mean {m:.5}, sd {sd:.5}, jackknife se {se:.5}, covered {covered}/40");
}

#[test]
fn the_regression_recovers_a_known_growing_eigenvalue_and_its_ci_covers() {
    // Cluster: A with a real eigenvalue e^{0.05} (growing 0.05 per cpp, 20-fold over the window)
    // beside a sound-like pair e^{−0.2 ± 0.3i}; vortex: j⊥ growing at 0.07 per cpp.
    let a = propagator(0.05, 0.2, 0.3);
    let perp = 0.07f64.exp();
    check_known("cluster", 0.05, &estimates(1, &a, perp, 40, Mode::Cluster));
    check_known("vortex", 0.07, &estimates(2, &a, perp, 40, Mode::Vortex));
}

#[test]
fn the_regression_measures_a_decaying_mode_as_negative() {
    // A stable box: the real mode decays at 0.03 per cpp, the transverse one at 0.05.
    let a = propagator(-0.03, 0.2, 0.3);
    let perp = (-0.05f64).exp();
    check_known("cluster", -0.03, &estimates(3, &a, perp, 40, Mode::Cluster));
    check_known("vortex", -0.05, &estimates(4, &a, perp, 40, Mode::Vortex));
}

/// exp(m) by scaling and squaring (2¹⁶ steps of a second-order Taylor: error ~|m|³/2³²).
fn mat_exp(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let k = 16;
    let a = DMat3::from_cols_array_2d(m).transpose() * (0.5f64).powi(k);
    let mut e = DMat3::IDENTITY + a + a * a * 0.5;
    for _ in 0..k {
        e = e * e;
    }
    e.transpose().to_cols_array_2d()
}

#[test]
fn the_theorys_own_cluster_mode_is_returned_at_a_box_of_the_scans() {
    // The theory's longitudinal matrix M(k) of the HCS (modified Sonine, e = 0.25, φ = 0.10,
    // L = 20 d: the cluster mode grows at +0.049 per cpp, the sound pair decays), per cpp, as the
    // one-step propagator: the estimator must return the theory's s(k) (the scans measure
    // −0.012 to −0.020 there, VALIDATION.md), over 40 sets of 50 replicas with the checks of
    // `check_known`.
    let c = evaluate(0.25, 0.1, Sonine::Modified);
    let h = c.hydro();
    let k = 2.0 * std::f64::consts::PI / 20.0;
    let m = h.longitudinal_matrix(k).map(|r| r.map(|x| x / h.omega));
    let a = mat_exp(&m);
    let lambda = eigenvalues_3x3(&a)
        .iter()
        .filter(|z| z.im == 0.0)
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let truth = lambda.ln();
    let theory = h.s_longitudinal_per_cpp(k)[0].re;
    assert!(
        (truth - theory).abs() < 1e-6,
        "exp(M) {truth}, theory {theory}"
    );
    assert!(
        theory > 0.04,
        "the theory's box is cluster-unstable: {theory}"
    );
    check_known("theory M", truth, &estimates(5, &a, 1.0, 40, Mode::Cluster));
}

#[test]
fn the_jackknife_is_the_literal_delete_one() {
    // The estimator's standard error subtracts each replica's sums from the totals; the slow
    // control redoes the whole regression on each subset of n − 1 replicas.
    let a = propagator(0.05, 0.2, 0.3);
    let mut rng = StdRng::seed_from_u64(9);
    let reps = set(&mut rng, &a, 1.05, 12);
    let refs: Vec<&GrowthAmplitudes> = reps.iter().collect();
    for mode in Mode::BOTH {
        let r = regression(&refs, mode, WINDOW).unwrap();
        let n = refs.len();
        let th: Vec<f64> = (0..n)
            .map(|i| {
                let less: Vec<&GrowthAmplitudes> =
                    (0..n).filter(|&j| j != i).map(|j| refs[j]).collect();
                regression(&less, mode, WINDOW).unwrap().estimate.rate
            })
            .collect();
        let m = th.iter().sum::<f64>() / n as f64;
        let se = ((n as f64 - 1.0) / n as f64 * th.iter().map(|x| (x - m) * (x - m)).sum::<f64>())
            .sqrt();
        let fast = r.estimate.stderr.unwrap();
        assert!(
            (fast / se - 1.0).abs() < 1e-9,
            "{mode:?}: {fast} against {se}"
        );
        assert_eq!(r.replicas, n);
    }
}

/// `reps` thinned as the dense sampler's adaptive rule thins a replica: every sample while it is
/// "active", then every 5 cpp once it goes quiet. Here a replica goes quiet at the first cpp
/// c ≥ 15 at which the |ρ|² of its three wave vectors has fallen below its value at cpp 5: a rule
/// on the replica's own past and present only, as the sampler's (whether the sample at c + 1 is
/// computed is decided from the samples up to c), so the pairs (c, c + 1) kept are selected by
/// x(c) and earlier, never by the forcing that follows.
fn thinned(reps: &[GrowthAmplitudes]) -> Vec<GrowthAmplitudes> {
    let rho2 = |a: &GrowthAmplitudes, s: usize| a.rho[s].iter().map(|v| v * v).sum::<f64>();
    reps.iter()
        .map(|a| {
            let at5 = a.cpp.iter().position(|&c| c.round() == 5.0).unwrap();
            let quiet = (0..a.cpp.len())
                .find(|&s| a.cpp[s] >= 15.0 && rho2(a, s) < rho2(a, at5))
                .map_or(f64::INFINITY, |s| a.cpp[s].round());
            let keep: Vec<usize> = (0..a.cpp.len())
                .filter(|&s| {
                    let c = a.cpp[s].round();
                    c <= quiet || (c - quiet) % 5.0 == 0.0
                })
                .collect();
            let pick = |v: &Vec<Vec<f64>>| keep.iter().map(|&s| v[s].clone()).collect();
            GrowthAmplitudes {
                cpp: keep.iter().map(|&s| a.cpp[s]).collect(),
                modes: a.modes.clone(),
                rho: pick(&a.rho),
                energy: pick(&a.energy),
                j_long: pick(&a.j_long),
                j_perp: pick(&a.j_perp),
            }
        })
        .collect()
}

#[test]
fn the_samplers_quiet_stretch_leaves_the_rate_unbiased_and_widens_its_ci_as_the_pairs_fall() {
    // What limits the cluster rows' CI on the scans (VALIDATION.md "What limits the cluster
    // rate's CI"): the τ = 1 pairs that the adaptive sampler leaves. A decaying cluster mode
    // (−0.02 per cpp, the scans' regime at L 20–24 d) over 40 sets of 50 replicas, each set
    // estimated twice: every sample (55 origins per wave vector), and thinned by the sampler's
    // kind of rule (`thinned`). (1) The thinned estimate is unbiased and its CI covers
    // (`check_known`): a selection on the past does not bias the regression. (2) Its CI is wider
    // by the square root of the pair ratio: for the least squares of a regression with
    // independent innovations var ∝ 1/Σ|x|², which with every pair weighted alike at each origin
    // is ∝ 1/pairs. Tolerance 15%: each set's se scatters by about 10% (`check_known`), their
    // mean over 40 sets by 1.6%; the rest allows for the thinned origins not being a uniform
    // sample of the window (they lie early, where the amplitudes are not yet stationary).
    let a = propagator(-0.02, 0.2, 0.3);
    let mut rng = StdRng::seed_from_u64(11);
    let (mut dense, mut thin) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let reps = set(&mut rng, &a, 1.0, 50);
        let less = thinned(&reps);
        let r: Vec<&GrowthAmplitudes> = reps.iter().collect();
        let l: Vec<&GrowthAmplitudes> = less.iter().collect();
        dense.push(regression(&r, Mode::Cluster, WINDOW).expect("a rate"));
        thin.push(regression(&l, Mode::Cluster, WINDOW).expect("a rate"));
    }
    check_known("dense", -0.02, &dense);
    check_known("thinned", -0.02, &thin);
    let mean = |v: &[RegressionGrowth], f: &dyn Fn(&RegressionGrowth) -> f64| {
        v.iter().map(f).sum::<f64>() / v.len() as f64
    };
    let pairs = mean(&dense, &|r| r.pairs as f64) / mean(&thin, &|r| r.pairs as f64);
    let se = mean(&thin, &|r| r.estimate.stderr.unwrap())
        / mean(&dense, &|r| r.estimate.stderr.unwrap());
    assert!(pairs > 1.5, "the thinning must drop pairs: ratio {pairs}");
    assert!(
        (se / pairs.sqrt() - 1.0).abs() < 0.15,
        "se ratio {se} against √(pair ratio) {}",
        pairs.sqrt()
    );
    eprintln!(
        "pairs dense/thinned {pairs:.3}, se thinned/dense {se:.3}, √ {:.3}",
        pairs.sqrt()
    );
}

#[test]
fn a_markov_process_has_the_same_rate_at_every_lag() {
    // For x(c + 1) = A x(c) + ξ the lag-τ regression estimates A^τ, whose real eigenvalue is
    // e^{sτ}: `lag_rates` (τ = 1..5 cpp) must all return s. So the fall of ln λ(τ)/τ with τ on
    // the scans (by 0.009–0.034 per cpp from τ = 1 to 2, 6–16× its jackknife CI, VALIDATION.md)
    // is the simulation's dynamics, not the estimator's. Checked over the 40 sets of
    // `the_regression_measures_a_decaying_mode_as_negative`'s process: each lag's mean within 3 of
    // its own standard errors (sd/√40) of the truth.
    let a = propagator(-0.03, 0.2, 0.3);
    let est = estimates(3, &a, 1.0, 40, Mode::Cluster);
    for tau in 0..est[0].lag_rates.len() {
        let r: Vec<f64> = est.iter().map(|e| e.lag_rates[tau].unwrap()).collect();
        let (m, sd) = mean_sd(&r);
        assert!(
            (m + 0.03).abs() < 3.0 * sd / (r.len() as f64).sqrt(),
            "τ = {}: mean {m} ± {}",
            tau + 1,
            sd / (r.len() as f64).sqrt()
        );
        eprintln!("τ = {}: {m:.5} (sd {sd:.5})", tau + 1);
    }
}
