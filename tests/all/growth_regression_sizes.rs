//! The regression rate at every size and its zero crossing in L (src/scan/regression_sizes.rs;
//! report.json's `regression_rates`, issue 26 item 3) on synthetic lines whose amplitudes follow
//! known rates (the generator of tests/all/growth_regression.rs: one-step propagators with a real
//! eigenvalue e^{s(L)} and a transverse factor e^{s⊥(L)}, s = a(1 − (L₀/L)²), so that the model of
//! the crossing holds exactly); the report of a folder without amplitudes unchanged byte for byte;
//! the theory with measured transport at a kept box's own size equal to that box's measured shear
//! decay; `merge --transport` refused where nothing would use it. Fixed seeds; each tolerance is
//! derived in its test.

use std::path::PathBuf;

use granhcs_gpu::engine::transport_inputs;
use granhcs_gpu::scan::brackets::Mode;
use granhcs_gpu::scan::growth_regression::{regression, RegressionGrowth, Window};
use granhcs_gpu::scan::line::{GrowthAmplitudes, StoredLine};
use granhcs_gpu::scan::regression_sizes::{theory_measured_transport, zero_crossing};
use granhcs_gpu::scan::report;
use granhcs_gpu::stats::student_t95;
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde_json::{json, Value};

use crate::common::{bin, scratch, source_dir};
use crate::growth_regression::{mean_sd, propagator, replica, CPP};

/// The cluster mode's rate per cpp at box side `l`: +0.05 at L → ∞, zero at L = 22.
fn s_cluster(l: f64) -> f64 {
    0.05 * (1.0 - (22.0 / l).powi(2))
}

/// The vortex mode's: +0.06 at L → ∞, zero at L = 18.
fn s_vortex(l: f64) -> f64 {
    0.06 * (1.0 - (18.0 / l).powi(2))
}

/// `n` replicas of the box `l`: the longitudinal propagator with the cluster eigenvalue beside a
/// damped pair, the transverse factor of the vortex rate.
fn size_set(rng: &mut StdRng, l: f64, n: usize) -> Vec<GrowthAmplitudes> {
    let a = propagator(s_cluster(l), 0.2, 0.3);
    (0..n)
        .map(|_| replica(rng, &a, s_vortex(l).exp()))
        .collect()
}

/// The synthetic scan's sizes.
const SIZES: [f64; 5] = [12.0, 16.0, 20.0, 24.0, 28.0];

/// Replica lines of e = 0.25, φ = 0.10 at `SIZES`, 50 replicas each, their verdicts the sign of
/// the rates (stable where s < 0), the box side exactly L.
fn lines(seed: u64) -> Vec<StoredLine> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::new();
    for l in SIZES {
        for (replica, a) in size_set(&mut rng, l, 50).into_iter().enumerate() {
            let text = json!({
                "e": 0.25, "phi": 0.1, "l_over_d": l, "replica": replica,
                "seed": 1000 * l as u64 + replica as u64,
                "engine": "edmd", "collapsed": false,
                "cpp_reached": CPP as f64, "cpp_target": CPP as f64,
                "vortex": {"unstable": s_vortex(l) > 0.0},
                "cluster": {"unstable": s_cluster(l) > 0.0},
                "l_over_d_actual": l,
                "growth_amplitudes": a,
            })
            .to_string();
            out.push(StoredLine::parse(&text).unwrap());
        }
    }
    out
}

#[test]
fn the_report_has_the_regression_rate_at_every_size_stable_ones_included_and_their_crossing() {
    // Each size's rate within 4 of its jackknife standard errors of the truth: the estimator is
    // unbiased and its jackknife se within 30% of the true scatter (tests/all/growth_regression.rs,
    // 40 sets), so with the se right a 4-se miss has probability 6·10⁻⁵ per check, and 0.5% with
    // the se 30% low (2.8 true sd). The crossing within its own 95% interval of the truth (its
    // coverage over many sets is the next test's).
    let built = report::build(&lines(26), &[]);
    assert_eq!(built.regression.len(), 2, "one point per mode");
    for p in &built.regression {
        let (truth, l0): (fn(f64) -> f64, f64) = match p.mode {
            Mode::Vortex => (s_vortex, 18.0),
            Mode::Cluster => (s_cluster, 22.0),
        };
        let ls: Vec<f64> = p.sizes.iter().map(|s| s.l_over_d).collect();
        assert_eq!(ls, SIZES.to_vec(), "{:?}: every size", p.mode);
        for s in &p.sizes {
            let r = &s.regression;
            let want = truth(s.l_over_d);
            let se = r.estimate.stderr.unwrap();
            assert!(
                (r.estimate.rate - want).abs() < 4.0 * se,
                "{:?} L {}: {} ± {se} against {want}",
                p.mode,
                s.l_over_d,
                r.estimate.rate
            );
            assert_eq!(s.replicas, 50);
            assert_eq!(s.unstable, if want > 0.0 { 50 } else { 0 });
            // The stable sizes have no growth point: the regression rate is the only rate there.
            let in_growth = built
                .growth
                .iter()
                .any(|g| g.mode == p.mode && g.l_over_d == s.l_over_d);
            assert_eq!(in_growth, want > 0.0, "{:?} L {}", p.mode, s.l_over_d);
        }
        let z = p.crossing.as_ref().expect("a crossing");
        assert!(!z.extrapolated);
        let (lo, up) = (z.at.lower95.unwrap(), z.at.upper95.unwrap());
        assert!(lo <= l0 && l0 <= up, "{:?}: {z:?} against {l0}", p.mode);
        eprintln!(
            "{:?}: L₀ {:.3} [{lo:.3}, {up:.3}] (truth {l0}), sizes {:?}, χ² {:.2} ({})",
            p.mode, z.at.l_zero, z.sizes, z.chi2, z.dof
        );
    }
    let json = serde_json::to_value(&built.report).unwrap();
    assert_eq!(json["regression_rates"].as_array().unwrap().len(), 2);
    let md = granhcs_gpu::scan::report::markdown::report_md(&built);
    assert!(
        md.contains("Regression growth rates at every size")
            && md.contains("Zero crossing of the regression rates")
    );
}

#[test]
fn the_crossing_is_unbiased_and_its_jackknife_interval_covers() {
    // 40 independent scans of four sizes (16, 20, 24, 28; 50 replicas each) straddling both
    // crossings, through the library's regression and zero_crossing. Checks as
    // tests/all/growth_regression.rs's `check_known`: (1) the mean L₀ within 3 of its standard
    // errors (sd/√40) of the truth (the model holds exactly, so only the ratio −a/b's O(se²)
    // bias remains, far below); (2) the jackknife se of x₀ = 1/L₀² (from the interval's lower end:
    // h = 1/lo² − x₀ = t·se) within 30% of the sd of x₀ across scans (sd known to ±11% from 40
    // scans, the jackknife to about ±10%); (3) at least 34 of 40 intervals cover the truth (38
    // expected, binomial sd 1.4).
    let mut rng = StdRng::seed_from_u64(2026);
    let sizes = [16.0, 20.0, 24.0, 28.0];
    let window = Window {
        from_cpp: 5.0,
        to_cpp: CPP as f64,
        tau: 1.0,
    };
    let mut found: [Vec<(f64, f64, Option<f64>)>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..40 {
        let sets: Vec<Vec<GrowthAmplitudes>> =
            sizes.iter().map(|&l| size_set(&mut rng, l, 50)).collect();
        for (m, mode) in Mode::BOTH.into_iter().enumerate() {
            let rates: Vec<RegressionGrowth> = sets
                .iter()
                .map(|s| regression(&s.iter().collect::<Vec<_>>(), mode, window).unwrap())
                .collect();
            let input: Vec<(f64, &RegressionGrowth)> =
                sizes.iter().copied().zip(rates.iter()).collect();
            let z = zero_crossing(&input).expect("a crossing");
            found[m].push((z.at.l_zero, z.at.lower95.unwrap(), z.at.upper95));
        }
    }
    for (m, mode) in Mode::BOTH.into_iter().enumerate() {
        let l0 = if mode == Mode::Vortex { 18.0 } else { 22.0 };
        let f = &found[m];
        let ls: Vec<f64> = f.iter().map(|z| z.0).collect();
        let (mean, sd) = mean_sd(&ls);
        assert!(
            (mean - l0).abs() < 3.0 * sd / 40f64.sqrt(),
            "{mode:?}: mean L₀ {mean} ± {} against {l0}",
            sd / 40f64.sqrt()
        );
        let xs: Vec<f64> = ls.iter().map(|l| 1.0 / (l * l)).collect();
        let (_, sd_x) = mean_sd(&xs);
        let se_x = f
            .iter()
            .map(|z| (1.0 / (z.1 * z.1) - 1.0 / (z.0 * z.0)) / student_t95(49))
            .sum::<f64>()
            / 40.0;
        assert!(
            (se_x / sd_x - 1.0).abs() < 0.3,
            "{mode:?}: jackknife se {se_x} against sd {sd_x}"
        );
        let covered = f
            .iter()
            .filter(|z| z.1 <= l0 && z.2.is_none_or(|u| l0 <= u))
            .count();
        assert!(covered >= 34, "{mode:?}: {covered} of 40 cover {l0}");
        eprintln!("{mode:?}: L₀ mean {mean:.3} sd {sd:.3} (truth {l0}), se_x/sd_x {:.2}, covered {covered}/40", se_x / sd_x);
    }
}

/// The fixture folder: 11 replica lines of e = 0.4, φ = 0.15 (L 9, 12, 15; edmd, 400 cpp, no
/// amplitudes: the lines of /tmp/gr/figs and s40_15, VALIDATION.md "Growth rates you can lean
/// on"), with the report.json and report.md `merge` wrote from them at d6ac810, before the
/// regression rates per size existed.
fn fixture() -> PathBuf {
    source_dir().join("tests/data/report-no-amplitudes")
}

#[test]
fn the_report_of_a_folder_without_amplitudes_is_unchanged() {
    let dir = fixture();
    let text = std::fs::read_to_string(dir.join("replicas.jsonl")).unwrap();
    let lines: Vec<StoredLine> = text
        .lines()
        .map(|l| StoredLine::parse(l).unwrap())
        .collect();
    let built = report::build(&lines, &[]);
    assert!(built.regression.is_empty());
    let mut now = serde_json::to_value(&built.report).unwrap();
    let mut then: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    // The build's identity differs by construction; everything else must not.
    for v in [&mut now, &mut then] {
        v["git_rev"] = Value::Null;
        v["version"] = Value::Null;
    }
    assert!(
        now.get("regression_rates").is_none(),
        "no new key without data"
    );
    assert_eq!(now, then, "report.json");
    let md = report::markdown::report_md(&built);
    assert_eq!(
        md,
        std::fs::read_to_string(dir.join("report.md")).unwrap(),
        "report.md"
    );
}

#[test]
fn the_theory_with_a_boxs_own_measured_transport_is_its_measured_shear_decay() {
    // s⊥ = ζ/2 − νk² per cpp with the box's cooling rate and the η* inverted from its shear decay
    // Γ (theory::measured_transport::eta_from_shear_decay) is −Γ at the box's own k: the
    // interpolation in L and in 2π/k lands on the box itself (rounding only: 1e-9 relative).
    let dir = source_dir().join("docs/validation/finite-k");
    let points = transport_inputs::read(std::slice::from_ref(&dir), "--transport").unwrap();
    let p = points
        .iter()
        .find(|p| p.e == 0.25 && p.phi == 0.1)
        .expect("boxes at e = 0.25, φ = 0.10");
    let boxes: Vec<_> = p.boxes.iter().map(|(_, b)| b.clone()).collect();
    assert!(boxes.len() >= 2);
    for (name, b) in &p.boxes {
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap();
        let gamma = v["groups"][0]["shear_rate_cpp"]["value"].as_f64().unwrap();
        let s = theory_measured_transport(0.25, 0.1, b.l, Mode::Vortex, &boxes).unwrap();
        assert!(
            (s + gamma).abs() < 1e-9 * gamma.abs(),
            "{name}: s⊥ {s} against −Γ = {}",
            -gamma
        );
    }
    // Without boxes there is no such theory.
    assert_eq!(
        theory_measured_transport(0.25, 0.1, 12.0, Mode::Vortex, &[]),
        None
    );
}

#[test]
fn merge_refuses_transport_boxes_that_nothing_would_use() {
    // The fixture's lines hold no amplitudes: boxes at its point would stand beside no
    // regression rate.
    let out = scratch("regression-transport-unused");
    let _ = std::fs::remove_dir_all(&out);
    let o = bin()
        .args(["merge"])
        .arg(fixture())
        .arg("--out")
        .arg(&out)
        .arg("--transport")
        .arg(source_dir().join("docs/validation/finite-k"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--transport"), "{err}");
    assert!(!out.join("report.json").exists(), "refused before writing");
}
