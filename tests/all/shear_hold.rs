//! The shear hold (`--hold-shear K2`, src/protocol/shear_hold.rs; issue 26 item 5): the
//! projection takes out exactly the held modes' transverse currents (their longitudinal
//! currents and the zero momentum kept, the other shells moved only by the plane waves'
//! overlap), edmd's `replace_velocities` goes on exactly, the hold is refused on the dem engines
//! and enters the scan's identity, a run without it is the run it always was, and in a box above
//! the vortex threshold it keeps the paper's detector from finding vortices.

use glam::DVec3;
use granhcs_gpu::edmd::sim::{Edmd, EdmdConfig};
use granhcs_gpu::edmd::CalendarQueue;
use granhcs_gpu::finite_k::fields::{naive_fields, ModeField, ModeSet};
use granhcs_gpu::protocol::shear_hold::{check, hold};
use granhcs_gpu::scan::identity::Protocol;
use granhcs_gpu::scan::plan::ScanPlan;
use granhcs_gpu::state::{initial_state, ParticleState};
use rand::{Rng, SeedableRng};

use crate::common::{assert_ok, assert_refused, bin, read_json, scratch};

/// A thermal gas of `n` spheres at φ = 0.10 (seed 3) with a shear wave v_x += a·sin(2πy/L) and
/// a sound wave v_y += b·cos(2πy/L) laid over it (a vortex and a longitudinal mode of
/// |n|² = 1), momentum zero.
fn waved_gas(n: usize, a: f64, b: f64) -> ParticleState {
    let mut s = initial_state(n, 0.10, 1.0, 3).unwrap();
    let k = 2.0 * std::f64::consts::PI / s.box_length;
    for (x, v) in s.positions.iter().zip(s.velocities.iter_mut()) {
        v.x += a * (k * x.y).sin();
        v.y += b * (k * x.y).cos();
    }
    let mean = s.velocities.iter().copied().sum::<DVec3>() / n as f64;
    for v in &mut s.velocities {
        *v -= mean;
    }
    s
}

/// The currents of every mode of `set`, in the velocities' own units (the control's fields are
/// in units of the thermal speed: multiplied back).
fn currents(state: &ParticleState, set: &ModeSet) -> Vec<ModeField> {
    let c = state.temperature().sqrt();
    naive_fields(state, set)
        .unwrap()
        .into_iter()
        .map(|f| ModeField {
            rho: f.rho,
            energy: f.energy,
            j_long: f.j_long * c,
            j_perp: f.j_perp.map(|j| j * c),
        })
        .collect()
}

fn perp_norm(f: &ModeField) -> f64 {
    f.j_perp.iter().map(|j| j.norm_sqr()).sum::<f64>().sqrt()
}

/// The change of every current (j∥ and j⊥) of mode `i` from `a` to `b`.
fn moved(a: &ModeField, b: &ModeField) -> f64 {
    ((b.j_long - a.j_long).norm_sqr()
        + (0..3)
            .map(|c| (b.j_perp[c] - a.j_perp[c]).norm_sqr())
            .sum::<f64>())
    .sqrt()
}

/// `state` after the hold of `set`, and the removal.
fn held(state: &ParticleState, set: &ModeSet) -> (ParticleState, f64) {
    let mut after = state.clone();
    let r = hold(
        set,
        after.box_length,
        &after.positions,
        &mut after.velocities,
    )
    .unwrap();
    let ke = |s: &ParticleState| s.velocities.iter().map(|v| v.length_squared()).sum::<f64>() / 2.0;
    assert!(
        (ke(state) - ke(&after) - r.energy).abs() < 1e-9,
        "the removal is the energy moved"
    );
    (after, r.energy)
}

#[test]
fn the_hold_removes_exactly_the_held_transverse_currents_and_keeps_the_rest() {
    let n = 2000;
    // The scale of a thermal current: |j| ~ √(N T) = 45 per component; round-off of sums of
    // 2000 terms of order 1 is ~1e-13 of that, so 1e-10 of it is "zero to rounding".
    let scale = (n as f64).sqrt();
    let (a, b) = (0.5, 0.4);
    let thermal = waved_gas(n, 0.0, 0.0);
    let waved = waved_gas(n, a, b);
    let sheared = waved_gas(n, a, 0.0);
    for k2 in [1_u32, 3] {
        let set = check("--hold-shear", k2, n).unwrap();
        let functions = (1 + 2 * set.modes.len()) as f64;
        // The control: |n|² up to K2 + 2, the held shells and those above them.
        let all = ModeSet::up_to(i64::from(k2) + 2).unwrap();
        let (after_thermal, _) = held(&thermal, &set);
        let (after_waved, removed) = held(&waved, &set);
        let (after_sheared, _) = held(&sheared, &set);
        let j = |s: &ParticleState| currents(s, &all);
        let (jt, jta) = (j(&thermal), j(&after_thermal));
        let (jw, jwa) = (j(&waved), j(&after_waved));
        let jsa = j(&after_sheared);
        for (i, m) in all.modes.iter().enumerate() {
            let q = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]) as u32;
            if q <= k2 {
                for (before, after, what) in [(&jt, &jta, "thermal"), (&jw, &jwa, "waved")] {
                    assert!(
                        perp_norm(&after[i]) < 1e-10 * scale,
                        "K2 {k2}, {what}, mode {m:?}: j⊥ {} left of {}",
                        perp_norm(&after[i]),
                        perp_norm(&before[i])
                    );
                    assert!(
                        (after[i].j_long - before[i].j_long).norm() < 1e-10 * scale,
                        "K2 {k2}, {what}, mode {m:?}: j∥ moved from {} to {}",
                        before[i].j_long,
                        after[i].j_long
                    );
                }
            } else {
                // Not held: moved only through the sampled plane waves' overlap with this mode,
                // Σ_i φ_p(x_i) e^{−ik′·x_i} ~ √N per function, times the coefficients of the
                // removed currents, |j held|/(N/2) ~ 2√(T/N): about 2√T per function, summed in
                // quadrature over the M − 1 = 6 (K2 = 1) or 26 (K2 = 3) functions of a thermal
                // gas, 2√(M − 1)·√T ≈ 5 or 10 against a thermal |j| of 45·√3 per mode. The
                // bound is 3 times that (a projection onto the wrong modes moves them by the
                // whole removed current, ~45, and a wrong normalisation by a share of it).
                let bound = 3.0 * 2.0 * (functions - 1.0).sqrt() * thermal.temperature().sqrt();
                let m_t = moved(&jt[i], &jta[i]);
                assert!(
                    m_t < bound,
                    "K2 {k2}, mode {m:?} (not held) moved by {m_t} > {bound}"
                );
                // The shear wave (a current of a·N/2 = 500) is taken out with what it added
                // to the other modes: held with and without it, they agree within the same
                // bound (the hold is linear in the velocities and the wave lies in the held
                // functions' span: only its overlap with the other held rows remains).
                let m_s = moved(&jta[i], &jsa[i]);
                assert!(
                    m_s < bound,
                    "K2 {k2}, mode {m:?}: the wave left {m_s} > {bound}"
                );
                assert!(jwa[i].rho == jw[i].rho, "positions are not touched");
            }
        }
        for s in [&after_thermal, &after_waved] {
            let p = s.velocities.iter().copied().sum::<DVec3>();
            assert!(p.length() < 1e-10, "momentum {p} after the hold");
        }
        // The energy: the hold is linear in the velocities (positions fixed), so with the
        // shear wave W = a·sin(2πy/L) x̂ over the thermal V0 it removes ½|W|² + ⟨V0, W⟩ (the
        // wave and its cross term, ±a√(NT/2) ≈ 16) plus the thermal gas's own removal, up to
        // what the wave leaves through its overlap with the other held rows (|V′(W)| of order
        // a·√M, an energy of a few units against ½|W|² = 125: bound 2% of it).
        let (_, removed_thermal) = held(&thermal, &set);
        let (_, removed_sheared) = held(&sheared, &set);
        let w: Vec<DVec3> = (sheared.velocities.iter().zip(&thermal.velocities))
            .map(|(s, t)| *s - *t)
            .collect();
        let half_w2 = w.iter().map(|v| v.length_squared()).sum::<f64>() / 2.0;
        let cross: f64 = w
            .iter()
            .zip(&thermal.velocities)
            .map(|(w, v)| w.dot(*v))
            .sum();
        assert!((half_w2 - 0.25 * n as f64 * a * a).abs() < 0.1 * half_w2);
        let expected = half_w2 + cross + removed_thermal;
        assert!(
            (removed_sheared - expected).abs() < 0.02 * half_w2,
            "K2 {k2}: removed {removed_sheared}, expected {expected} (wave {half_w2}, cross {cross}, thermal {removed_thermal})"
        );
        assert!(removed > 0.0);
    }
}

#[test]
fn in_a_thermal_gas_the_hold_removes_about_equipartition() {
    // Without a wave the held modes hold 2T per ±k pair on average (the module's unit): over
    // 40 independent thermal gases (N = 1000, K2 = 1: 3 pairs, 12 quadratic degrees of
    // freedom, so one removal has a relative sd of about √(2/12) = 0.41), the mean removal
    // is 1 within 3 sd/√40 = 0.19.
    let n = 1000;
    let held = check("--hold-shear", 1, n).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut sum = 0.0;
    for seed in 0..40 {
        let mut s = initial_state(n, 0.10, 1.0, 100 + seed).unwrap();
        for v in &mut s.velocities {
            *v = DVec3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng));
        }
        // Momentum zero first: the hold's removal would otherwise count ½P²/N ≈ 3T/2 of it.
        let mean = s.velocities.iter().copied().sum::<DVec3>() / n as f64;
        for v in &mut s.velocities {
            *v -= mean;
        }
        let r = hold(&held, s.box_length, &s.positions, &mut s.velocities).unwrap();
        sum += r.relative();
    }
    let mean = sum / 40.0;
    assert!(
        (mean - 1.0).abs() < 0.19,
        "mean removal {mean} of equipartition"
    );
}

fn gauss(rng: &mut impl Rng) -> f64 {
    // Box–Muller.
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

#[test]
fn replacing_the_velocities_by_themselves_goes_on_with_the_same_collisions() {
    // The engine's hook synchronises, hands the velocities out and predicts every event again:
    // with the velocities handed back unchanged, the next collisions are the untouched twin's
    // (the same pairs in the same order; the predictions are recomputed from the synchronised
    // positions, which can differ from the stored ones by round-off only).
    let state = initial_state(500, 0.10, 1.0, 5).unwrap();
    let config = EdmdConfig {
        restitution: 0.5,
        ..EdmdConfig::elastic()
    };
    let mut a = Edmd::new(&state, config, CalendarQueue::new()).unwrap();
    let mut b = Edmd::new(&state, config, CalendarQueue::new()).unwrap();
    a.run_collisions(1000, |_| {});
    b.run_collisions(1000, |_| {});
    b.replace_velocities(|_, _, _| {});
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    a.run_collisions(1300, |c| pa.push(c.pair));
    b.run_collisions(1300, |c| pb.push(c.pair));
    assert_eq!(pa, pb);
    let (sa, sb) = (a.state(), b.state());
    for (x, y) in sa.positions.iter().zip(&sb.positions) {
        assert!((*x - *y).length() < 1e-9);
    }
}

/// The smallest run the refusals need (one cpp, a sample every cpp).
const SMALL: &str = "--e 0.25 --phi 0.1 --l-over-d 8 --cpp 1 --sample-every 1";

#[test]
fn the_hold_is_refused_where_it_cannot_work() {
    let run = |args: &[&str]| bin().arg("run").args(args).output().unwrap();
    let small: Vec<&str> = SMALL.split(' ').collect();
    for backend in ["dem-cpu", "dem-gpu"] {
        let mut a = small.to_vec();
        a.extend(["--backend", backend, "--hold-shear", "1"]);
        assert_refused(&run(&a), "--hold-shear", "edmd only");
    }
    for (k2, words) in [("0", "outside 1..=9"), ("10", "outside 1..=9")] {
        let mut a = small.to_vec();
        a.extend(["--hold-shear", k2]);
        assert_refused(&run(&a), "--hold-shear", words);
    }
    // L = 8 at φ = 0.1: N = 98, below the 10 × 27 particles K2 = 3 needs.
    let mut a = small.to_vec();
    a.extend(["--hold-shear", "3"]);
    assert_refused(&run(&a), "--hold-shear", "a larger box");
    // A scene file's key is refused on dem too (no silent ignoring), by the run loop itself.
    let dir = scratch("shear-hold-scene");
    let scene = crate::common::scene_file(
        &dir,
        "e = 0.25\nphi = 0.1\nl_over_d = 10\ncpp = 1\nsample_every = 1\nhold_shear = 1\n",
    );
    let out = bin()
        .args(["run", scene.to_str().unwrap(), "--backend", "dem-cpu"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--hold-shear") && err.contains("edmd only"),
        "{err}"
    );
    let out = bin()
        .arg("scan")
        .args(&small)
        .args(["--backend", "dem-cpu", "--hold-shear", "1", "--out"])
        .arg(dir.join("scan"))
        .output()
        .unwrap();
    assert_refused(&out, "--hold-shear", "edmd only");
}

#[test]
fn the_hold_is_part_of_the_scans_identity_and_off_changes_nothing() {
    // An edmd plan as a scan writes it (no layout, no digest).
    let plan: ScanPlan = serde_json::from_str(
        r#"{"engine":"edmd","cpp":50.0,"sample_every":10.0,"seed":7,"tc":null,"softness":null,"steps_per_contact":null,"precision":null,"max_neighbours":null}"#,
    )
    .unwrap();
    let off = Protocol::of_plan(&plan).unwrap();
    // The canonical JSON of a protocol without the hold is the one every scan so far hashed
    // (src/scan/identity.rs's own test holds the same text): off changes no digest.
    assert_eq!(
        serde_json::to_string(&off).unwrap(),
        r#"{"engine":"edmd","cpp":50.0,"sample_every":10.0,"melt_cpp":10.0,"rescale_every":1.0,"queue":"calendar","tc":null,"softness":null,"steps_per_contact":null,"precision":null,"max_neighbours":null}"#
    );
    let held = ScanPlan {
        hold_shear: Some(1),
        ..plan.clone()
    };
    let on = Protocol::of_plan(&held).unwrap();
    assert_ne!(off.digest(), on.digest());
    let three = Protocol::of_plan(&ScanPlan {
        hold_shear: Some(3),
        ..plan.clone()
    })
    .unwrap();
    assert_ne!(on.digest(), three.digest());
    let d = plan.difference(&held).unwrap();
    assert_eq!((d.field, d.option), ("hold_shear", "--hold-shear"));
    assert!(!plan.to_text().contains("hold_shear"));

    // A run: with the hold, the scene states it and the time series has its column; without,
    // neither (the golden tests hold the rest of an unchanged run byte for byte).
    let (with, without) = (scratch("shear-hold-on"), scratch("shear-hold-off"));
    for (dir, hold) in [(&with, true), (&without, false)] {
        let mut c = bin();
        c.args("run --e 0.25 --phi 0.1 --l-over-d 12 --cpp 20".split(' '));
        c.args(["--sample-every", "5", "--out"]).arg(dir);
        if hold {
            c.args(["--hold-shear", "1"]);
        }
        assert_ok(&c.output().unwrap(), "run");
    }
    let scene = |d: &std::path::Path| read_json(&d.join("result.json"))["scene"].clone();
    assert_eq!(scene(&with)["hold_shear"], 1);
    assert!(scene(&without).get("hold_shear").is_none());
    let header = |d: &std::path::Path| {
        std::fs::read_to_string(d.join("timeseries.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    assert!(header(&with).contains(",shear_removed,"));
    assert!(!header(&without).contains("shear_removed"));
    // The hold's column: 20 cpp, a hold every cpp: rows at 5, 10, 15, 20 report the mean of
    // the holds since the previous row, all positive (energy taken out), the first the thermal
    // gas's own share (about 1; the melt leaves equipartition), later ones the one-cpp regrowth.
    let text = std::fs::read_to_string(with.join("timeseries.csv")).unwrap();
    let col = header(&with)
        .split(',')
        .position(|c| c == "shear_removed")
        .unwrap();
    let values: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(values[0], 0.0, "no hold before the first row");
    assert!(values[1..].iter().all(|&v| v > 0.0), "{values:?}");

    // A scan folder run with the hold refuses a resume without it, naming the option.
    let folder = scratch("shear-hold-scan");
    let scan = |hold: bool| {
        let mut c = bin();
        c.args("scan --e 0.25 --phi 0.1 --l-over-d 12 --replicas 2".split(' '));
        c.args(["--cpp", "10", "--jobs", "1", "--out"]).arg(&folder);
        if hold {
            c.args(["--hold-shear", "1"]);
        }
        c.output().unwrap()
    };
    assert_ok(&scan(true), "scan --hold-shear 1");
    let plan = read_json(&folder.join("scan.json"));
    assert_eq!(plan["hold_shear"], 1);
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(folder.join("replicas.jsonl"))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(line["scene"]["hold_shear"], 1);
    assert_eq!(line["protocol"], plan["protocol"]);
    // report.md says that the thresholds are not the paper's protocol's (a plain scan's report.md
    // is unchanged: growth_regression_sizes.rs rebuilds a kept one byte for byte).
    let md = std::fs::read_to_string(folder.join("report.md")).unwrap();
    assert!(
        md.starts_with("Shear modes held down (`--hold-shear 1`)"),
        "{md}"
    );
    assert_refused(&scan(false), "--hold-shear", "");
}

/// The replicas of `run --replicas 8` at e = 0.25, φ = 0.10, L = 16, 400 cpp (seeds 1–8) whose
/// paper's detector calls them vortex-unstable.
fn vortex_unstable(dir: &std::path::Path, extra: &[&str]) -> usize {
    let mut c = bin();
    c.args("run --e 0.25 --phi 0.10 --l-over-d 16 --cpp 400".split(' '));
    c.args(["--replicas", "8", "--seed", "1", "--out"])
        .arg(dir)
        .args(extra);
    assert_ok(&c.output().unwrap(), "run --replicas 8");
    std::fs::read_to_string(dir.join("replicas.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v["vortex"]["unstable"] == true)
        .count()
}

#[test]
fn holding_shell_one_keeps_the_detector_from_finding_vortices_above_the_threshold() {
    // L = 16 lies above MD's vortex L½ = 13.05 [13.03, 14.46] (VALIDATION.md, R = 50), where
    // `run --replicas 16` found vortices in 16 of 16 (VALIDATION.md "Clusters in a vortex-laden
    // gas"): p ≥ 0.79 (Clopper–Pearson 95% lower bound of 16/16), so 8 replicas give at least
    // 6 with probability ≥ 0.78 at that bound and 0.99 at p = 0.95. Measured (these seeds,
    // 2026-12-25): 8 of 8, the detector's mean excess 7–68%. With the hold (K2 = 1, every cpp)
    // shell 1 keeps its longitudinal currents (a third of its equipartition) and what its
    // transverse ones regrow in one cpp (0.03–0.2 of equipartition, the `shear_removed`
    // column), so P(1) ≈ 6 modes × ~0.4 against P(2) ≈ 26 × 1: the detector's P(1) > P(2)
    // cannot hold at any sample, and none of 8 may be unstable (measured: 0, no sample
    // excited).
    let free = vortex_unstable(&scratch("shear-hold-free"), &[]);
    let held = vortex_unstable(&scratch("shear-hold-held"), &["--hold-shear", "1"]);
    assert!(free >= 6, "{free} of 8 vortex-unstable without the hold");
    assert_eq!(held, 0, "{held} of 8 vortex-unstable with the hold");
}
