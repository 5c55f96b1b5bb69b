// φ = 0.45: the fcc start melted by edmd, then 3 cpp at e = 0.8, ε = 0.01, S = 50, N = 500
// (ν/√T = 26 per particle per unit time, 35× the φ = 0.05 rate, so contacts are frequent
// and often simultaneous). Same melted state on both engines. Measured (seeds 1–3): Haff
// rate +0.3 … +1.2%, ν/√T −0.2 … −0.3% (ε = 0.03: ν −0.7 … −1.1%; ε = 0.003: within
// ±0.05%). Bounds 3% and 1.5%: about 2.5× and 4.5× the largest measured paired difference
// at ε = 0.01 (paired runs decorrelate within a few cpp, so the scatter of a 3-cpp rate is
// about ±1%).
//! The extremes table (docs/extremes.md, issue 8 item 3; issue 5 item 5): one test per row that
//! no other file covers. The limits of the soft-sphere engines in e, φ, N, L/d, ε, S, run length
//! and precision: what works, what warns, what is refused and with which message. Rows checked
//! elsewhere name their test in docs/extremes.md. Ignored tests hold the measurements the limits
//! were chosen from.

use granhcs_gpu::dem::calibration::{calibrate, contact_time_for_softness, two_body_collision};
use granhcs_gpu::dem::contact_law::SpringDashpot;
use granhcs_gpu::dem::real::Real;

/// A quasi-random point of [0, L)³ for the j-th trial collision (the R3 sequence), so that the
/// f32 rounding of coordinates of every size in the box is sampled.
fn centre(j: usize, l: f64) -> [f64; 3] {
    let a = [0.819_172_513_4, 0.671_043_606_6, 0.549_520_940_6];
    a.map(|a| l * ((0.5 + a * (j + 1) as f64) % 1.0))
}

/// Mean and rms over `trials` of 1 − e_r², the fraction of the normal motion's kinetic energy
/// lost (or gained) in a collision, with e_r = `restitution(j)` of trial j; `None` if a trial
/// gives none (its collision did not end).
fn energy_error_stats(
    trials: usize,
    mut restitution: impl FnMut(usize) -> Option<f64>,
) -> Option<(f64, f64)> {
    let (mut mean, mut sq) = (0.0, 0.0);
    for j in 0..trials {
        let e = restitution(j)?;
        let err = 1.0 - e * e;
        mean += err / trials as f64;
        sq += err * err / trials as f64;
    }
    Some((mean, sq.sqrt()))
}

/// Energy error per contact of an elastic (γ = 0) head-on collision at relative speed 1 in
/// precision `R`, for contact time `t_c`, S steps per contact, the pair centred at quasi-random
/// points of a box of side `l` (`l` = 0: at the origin): mean and rms over `trials` phases and
/// points of 1 − e_r², the fraction of the kinetic energy of the normal motion lost (or gained);
/// `None` if a collision did not end (f32 near ρ = 1, see `f32_resolution_ratio`).
fn elastic_energy_error<R: Real>(t_c: f64, s: f64, l: f64, trials: usize) -> Option<(f64, f64)> {
    let law = SpringDashpot::nominal(1.0, t_c);
    let dt = t_c / s;
    energy_error_stats(trials, |j| {
        let phase = (j as f64 + 0.5) / trials as f64;
        let o = two_body_collision::<R>(
            law.k,
            0.0,
            dt,
            1.0,
            [0.3, 0.5, 0.8],
            phase,
            centre(j, l),
            100 * s as usize,
        )?;
        Some(o.restitution)
    })
}

#[test]
#[ignore = "measurement: calibration error and phase spread against S at small e (issue 5 item 5), ~20 s"]
fn measure_calibration_against_steps_per_contact_at_small_e() {
    // cargo test --release --test all measure_calibration_against_steps_per_contact_at_small_e \
    //   -- --ignored --nocapture
    for e in [0.05, 0.1, 0.2, 0.4, 0.8, 0.9, 0.99, 0.999] {
        for s in [5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0] {
            for precision in ["f64", "f32"] {
                let c = if precision == "f64" {
                    calibrate::<f64>(e, 0.0163, s)
                } else {
                    calibrate::<f32>(e, 0.0163, s)
                };
                match c {
                    Ok(c) => println!(
                        "e = {e}, S = {s}, {precision}: calibrated {:.6} (err {:+.1e}) [{:.4}, {:.4}] spread {:.4} = {:.3} e, gamma factor {:.4}, nominal {:.5} (err {:+.4}), contact steps {}..{}",
                        c.calibrated.mean,
                        c.calibrated.mean - e,
                        c.calibrated.min,
                        c.calibrated.max,
                        c.calibrated.spread(),
                        c.calibrated.spread() / e,
                        c.gamma_factor(),
                        c.nominal.mean,
                        c.nominal.mean - e,
                        c.calibrated.contact_steps_min,
                        c.calibrated.contact_steps_max
                    ),
                    Err(err) => println!("e = {e}, S = {s}, {precision}: {err}"),
                }
            }
        }
    }
}

#[test]
#[ignore = "measurement: energy error per contact in f32 and f64 against eps and L (issue 5 item 5), ~30 s"]
fn measure_energy_error_per_contact_in_f32_and_f64() {
    // cargo test --release --test all measure_energy_error_per_contact_in_f32_and_f64 \
    //   -- --ignored --nocapture
    let phi = 0.05;
    for softness in [0.03, 0.01, 0.003, 0.001, 0.0003] {
        let t_c = contact_time_for_softness(softness, phi, 1.0);
        for s in [20.0, 50.0] {
            let dt = t_c / s;
            for l in [0.0, 28.0, 100.0, 200.0] {
                let (m64, r64) = elastic_energy_error::<f64>(t_c, s, l, 1024).unwrap();
                let Some((m32, r32)) = elastic_energy_error::<f32>(t_c, s, l, 1024) else {
                    println!("eps = {softness}, S = {s}, L = {l}: f32: a collision did not end");
                    continue;
                };
                // ulp of f32 at the largest coordinate, against the distance a pair closes per
                // step at relative speed 1.
                let ulp = if l > 0.0 {
                    (l as f32).next_up_ulp()
                } else {
                    0.0
                };
                println!(
                    "eps = {softness}, S = {s}, L = {l}: t_c {t_c:.3e}, dt {dt:.2e}, ulp32(L)/dt {:.3}; f64 mean {m64:+.2e} rms {r64:.2e}; f32 mean {m32:+.2e} rms {r32:.2e}",
                    ulp / dt
                );
            }
        }
    }
}

/// How a precision holds positions, for [`energy_error_by_positions`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Positions {
    /// The engines' way: x ← x + v·dt, separation x_i − x_j (coordinates of size L rounded).
    Plain,
    /// x = x_b + u with u ← u + v·dt since an anchor x_b (the build's position): the drift no
    /// longer accumulates rounding, but the separation is still x_i − x_j of rounded x.
    DriftFromAnchor,
    /// Separation (x_b,i − x_b,j) + (u_i − u_j): the anchors' difference is exact for nearby
    /// anchors (Sterbenz), and u carries the motion at the resolution of its own small size.
    Anchored,
}

/// [`elastic_energy_error`]'s collisions (the same geometry, phases and box points, the engine's
/// kick, drift and pair force) with positions held the way `how` says: mean and rms of 1 − e_r²;
/// `None` if a collision did not end.
fn energy_error_by_positions<R: Real>(
    t_c: f64,
    s: f64,
    l: f64,
    trials: usize,
    how: Positions,
) -> Option<(f64, f64)> {
    use granhcs_gpu::dem::contact_law::{pair_force, DIAMETER};
    use granhcs_gpu::dem::integrator::{drift_one, kick_one};
    use granhcs_gpu::dem::real::{sub3, Vec4};
    let law = SpringDashpot::nominal(1.0, t_c);
    let dt = t_c / s;
    let (dt_r, half_dt, k, d) = (
        R::from_f64(dt),
        R::from_f64(0.5 * dt),
        R::from_f64(law.k),
        R::from_f64(DIAMETER),
    );
    let direction = [0.3, 0.5, 0.8];
    let norm = direction.iter().map(|c: &f64| c * c).sum::<f64>().sqrt();
    let unit = direction.map(|c| c / norm);
    energy_error_stats(trials, |j| {
        let phase = (j as f64 + 0.5) / trials as f64;
        let c = centre(j, l);
        let separation = DIAMETER + dt * (1.0 + phase);
        let vec = |a: [f64; 3]| -> Vec4<R> {
            [
                R::from_f64(a[0]),
                R::from_f64(a[1]),
                R::from_f64(a[2]),
                R::ZERO,
            ]
        };
        let at = |s: f64| vec([0, 1, 2].map(|i| c[i] + s * unit[i]));
        let anchor = [at(-0.5 * separation), at(0.5 * separation)];
        let mut x = anchor;
        let mut u = [[R::ZERO; 4]; 2];
        let mut v = [vec(unit.map(|c| 0.5 * c)), vec(unit.map(|c| -0.5 * c))];
        let approach = |v: &[Vec4<R>; 2]| -> f64 {
            (0..3)
                .map(|i| (v[0][i].to_f64() - v[1][i].to_f64()) * unit[i])
                .sum()
        };
        let before = approach(&v);
        let mut f = [[R::ZERO; 4]; 2];
        let mut contact_steps = 0;
        let mut restitution = None;
        for _ in 0..100 * s as usize {
            for p in 0..2 {
                v[p] = kick_one(v[p], f[p], half_dt);
                match how {
                    Positions::Plain => x[p] = drift_one(x[p], v[p], dt_r),
                    Positions::DriftFromAnchor => {
                        u[p] = drift_one(u[p], v[p], dt_r);
                        x[p] = [0, 1, 2, 3].map(|i| anchor[p][i] + u[p][i]);
                    }
                    Positions::Anchored => u[p] = drift_one(u[p], v[p], dt_r),
                }
            }
            let r = match how {
                Positions::Anchored => {
                    let (a, b) = (sub3(anchor[0], anchor[1]), sub3(u[0], u[1]));
                    [0, 1, 2, 3].map(|i| a[i] + b[i])
                }
                _ => sub3(x[0], x[1]),
            };
            let overlapping = match pair_force(r, sub3(v[0], v[1]), d, k, R::ZERO) {
                Some((force, _)) => {
                    contact_steps += 1;
                    f = [force, [-force[0], -force[1], -force[2], R::ZERO]];
                    true
                }
                None => {
                    f = [[R::ZERO; 4]; 2];
                    false
                }
            };
            for p in 0..2 {
                v[p] = kick_one(v[p], f[p], half_dt);
            }
            if contact_steps > 0 && !overlapping {
                restitution = Some(-approach(&v) / before);
                break;
            }
        }
        restitution
    })
}

#[test]
#[ignore = "measurement: f32's energy error per contact with positions anchored at the build, ~1 s"]
fn measure_f32_energy_error_with_anchored_positions() {
    // cargo test --release --test all measure_f32_energy_error_with_anchored_positions \
    //   -- --ignored --nocapture
    // docs/extremes.md, Precision: what would lift f32's limit in large boxes.
    let phi = 0.05;
    let fmt = |r: Option<(f64, f64)>| match r {
        Some((m, rms)) => format!("rms {rms:.2e} mean {m:+.2e}"),
        None => "a collision did not end".to_string(),
    };
    for softness in [0.01, 0.003, 0.001] {
        let t_c = contact_time_for_softness(softness, phi, 1.0);
        for s in [20.0, 50.0] {
            for l in [28.0, 100.0, 200.0, 1000.0] {
                let plain = energy_error_by_positions::<f32>(t_c, s, l, 1024, Positions::Plain);
                // The control: the local loop is the engine's collision, bit for bit.
                assert_eq!(
                    plain,
                    elastic_energy_error::<f32>(t_c, s, l, 1024),
                    "the plain loop must be two_body_collision's"
                );
                let rho = (l as f32).next_up_ulp() / (t_c / s);
                println!(
                    "eps = {softness}, S = {s}, L = {l}, rho {rho:.3}: f64 {}; f32 plain {}; drift from anchor {}; anchored {}",
                    fmt(elastic_energy_error::<f64>(t_c, s, l, 1024)),
                    fmt(plain),
                    fmt(energy_error_by_positions::<f32>(t_c, s, l, 1024, Positions::DriftFromAnchor)),
                    fmt(energy_error_by_positions::<f32>(t_c, s, l, 1024, Positions::Anchored)),
                );
            }
        }
    }
}

/// The spacing of f32 values at x (for the measurement printout).
trait UlpOf {
    fn next_up_ulp(self) -> f64;
}

impl UlpOf for f32 {
    fn next_up_ulp(self) -> f64 {
        (f32::from_bits(self.to_bits() + 1) - self) as f64
    }
}

/// edmd and dem-cpu (f64) from the same melted state: (Haff rate per cpp, ν/√T) of each, and
/// dem-cpu's largest overlap and contacts per particle at the end; the dem engine rescales every
/// `rescale_every` steps (`Some(1)`: at every check, as the engines did before issue 19 item 5;
/// `None`: the engine's own interval).
#[expect(
    clippy::too_many_arguments,
    reason = "the scene, the dem settings and the override"
)]
fn dem_against_edmd(
    e: f64,
    phi: f64,
    n: usize,
    cpp: f64,
    softness: f64,
    s: f64,
    seed: u64,
    rescale_every: Option<u64>,
) -> ((f64, f64), (f64, f64)) {
    use granhcs_gpu::dem::cpu::DemCpu;
    use granhcs_gpu::dem::setup::RunSetup;
    use granhcs_gpu::engine::dem_cpu::CpuEngine;
    use granhcs_gpu::engine::edmd::{melted_state, run_edmd};
    use granhcs_gpu::precision::Precision;
    use granhcs_gpu::protocol::{log_temperature_slope, run_engine, Scene};
    let scene = Scene {
        e,
        phi,
        n: Some(n),
        cpp,
        sample_every: 0.25,
        spectra: false,
        seed,
        ..Scene::default()
    }
    .resolve()
    .unwrap();
    let (edmd, _) = run_edmd(&scene, None, &mut [], &mut |_| {}).unwrap();
    let (state, melt) = melted_state(&scene, seed, None).unwrap();
    let settings = crate::common::dem_settings(softness, s, Precision::F64);
    // As `cpu_engine` makes it (DemCpu::new is from_setup of the calibrated setup).
    let mut setup = RunSetup::<f64>::calibrated(&state, &settings.config(e)).unwrap();
    if let Some(every) = rescale_every {
        setup.rescale_every = every;
    }
    let mut engine = CpuEngine {
        engine: DemCpu::from_setup(&state, setup).unwrap(),
        settings,
    };
    let (dem, _) = run_engine(&scene, &mut engine, &mut [Vec::new()], &[melt], &mut |_| {})
        .unwrap()
        .swap_remove(0);
    let m = |rows: &[granhcs_gpu::protocol::Row]| {
        (
            -log_temperature_slope(rows, 0.0, cpp).unwrap(),
            crate::common::reduced_frequency(rows),
        )
    };
    (m(&edmd.rows), m(&dem.rows))
}

#[test]
#[ignore = "measurement: dem-cpu against edmd at phi = 0.45 against eps, ~1 min"]
fn measure_dense_gas_against_edmd() {
    // cargo test --release --test all measure_dense_gas_against_edmd -- --ignored --nocapture
    for softness in [0.03, 0.01, 0.003] {
        for seed in 1..=3 {
            let clock = std::time::Instant::now();
            let (ed, dm) = dem_against_edmd(0.8, 0.45, 500, 3.0, softness, 50.0, seed, None);
            println!(
                "phi 0.45, e 0.8, N 500, eps {softness}, seed {seed}: haff edmd {:.4} dem {:.4} ({:+.2}%), nu/sqrtT edmd {:.4} dem {:.4} ({:+.2}%) [{:.1} s]",
                ed.0,
                dm.0,
                100.0 * (dm.0 / ed.0 - 1.0),
                ed.1,
                dm.1,
                100.0 * (dm.1 / ed.1 - 1.0),
                clock.elapsed().as_secs_f64()
            );
        }
    }
}

/// VmHWM (peak resident memory) of this process in kB, where /proc exists.
fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
#[ignore = "validation: dem-cpu with a million spheres (memory and speed), ~1 min, ~1 GB"]
fn dem_cpu_runs_a_million_spheres() {
    // cargo test --release --test all dem_cpu_runs_a_million_spheres -- --ignored --nocapture
    // N = 10⁶ at φ = 0.05 (L/d = 218.8, grid 185³ cells at the default skin), ε = 0.01, S = 50,
    // e = 0.4, from a random placement (no melt: the placement has no overlaps), both precisions.
    // Asserts: it runs 200 steps without error, momentum stays zero, and the peak resident memory
    // stays below 1 kB per particle (the buffers are ~0.4 kB per particle in f64; see
    // TESTING.md for the measured figures).
    use granhcs_gpu::dem::config::DemConfig;
    use granhcs_gpu::dem::cpu::DemCpu;
    let n = 1_000_000;
    let clock = std::time::Instant::now();
    let state = granhcs_gpu::state::initial_state(n, 0.05, 1.0, 1).unwrap();
    println!(
        "N = {n}: state in {:.1} s, VmHWM {:?} kB",
        clock.elapsed().as_secs_f64(),
        peak_rss_kb()
    );
    fn run<R: Real>(state: &granhcs_gpu::state::ParticleState) -> (f64, f64, f64) {
        let config = DemConfig {
            e: 0.4,
            softness: 0.01,
            ..Default::default()
        };
        let clock = std::time::Instant::now();
        let mut engine = DemCpu::<R>::new(state, &config).unwrap();
        let setup = clock.elapsed().as_secs_f64();
        engine.advance(10).unwrap();
        let clock = std::time::Instant::now();
        let steps = 200;
        let red = engine.advance(steps).unwrap();
        let per_step = clock.elapsed().as_secs_f64() / steps as f64;
        let p = red.momentum;
        let p =
            (p[0].to_f64().abs() + p[1].to_f64().abs() + p[2].to_f64().abs()) / state.n() as f64;
        assert!(p < 1e-5, "{} momentum per particle {p}", R::NAME);
        (setup, per_step, engine.cpp())
    }
    let base = peak_rss_kb();
    let (setup, per_step, cpp) = run::<f64>(&state);
    let after64 = peak_rss_kb();
    let (setup32, per_step32, _) = run::<f32>(&state);
    let after32 = peak_rss_kb();
    println!(
        "N = {n}: f64 setup {setup:.1} s, {:.1} ms/step ({:.2e} particle-steps/s), {cpp:.3} cpp in 210 steps; f32 setup {setup32:.1} s, {:.1} ms/step; VmHWM before {base:?}, after f64 {after64:?}, after f32 {after32:?} kB (load {})",
        1e3 * per_step,
        n as f64 / per_step,
        1e3 * per_step32,
        std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim()
    );
    if let (Some(b), Some(a)) = (base, after64) {
        let per_particle = (a.saturating_sub(b) * 1024) as f64 / n as f64;
        println!("f64 engine: {per_particle:.0} bytes per particle");
        assert!(per_particle < 1024.0, "{per_particle} bytes per particle");
    }
}

use crate::common::bin;

/// Run `run ARGS`; returns (exit code, stderr).
fn run_cli(args: &[&str]) -> (Option<i32>, String) {
    let out = bin().arg("run").args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// e = 0.05 at 5 steps per contact (after `--backend`): below the 6 that the calibration needs at
/// that e; both dem engines refuse it (the settings check is the protocol's).
const TOO_FEW_STEPS_AT_E_0_05: &[&str] = &["--e", "0.05", "--steps-per-contact", "5"];

/// L/d = 200 (N = 763 944 at φ = 0.05), ε = 0.001, S = 50 (after `--backend`): a box where f32
/// cannot resolve a contact, refused by both dem engines before the state is made. S = 50 as in
/// the checks of `f32_in_a_large_stiff_box_warns_or_is_refused_naming_precision` (ρ ∝ S: at the
/// default 30, ρ = 0.35 passes).
const LARGE_STIFF_BOX: &[&str] = &[
    "--l-over-d",
    "200",
    "--softness",
    "0.001",
    "--steps-per-contact",
    "50",
];

/// A refusal: exit 2, one `error:` line naming `option` and containing `words`.
fn assert_refused(args: &[&str], option: &str, words: &str) {
    let clock = std::time::Instant::now();
    let (code, err) = run_cli(args);
    assert_eq!(code, Some(2), "{args:?}: {err}");
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(err.starts_with("error:"), "{err}");
    assert!(
        err.contains(option),
        "{args:?}: '{err}' does not name {option}"
    );
    assert!(
        err.contains(words),
        "{args:?}: '{err}' does not say '{words}'"
    );
    // Before heavy work: no melt, no state of the asked N.
    assert!(
        clock.elapsed().as_secs_f64() < 5.0,
        "{args:?} took {:?}",
        clock.elapsed()
    );
}

/// The settings check of a resolved scene.
fn check(
    e: f64,
    phi: f64,
    l_over_d: f64,
    softness: f64,
    s: f64,
    precision: granhcs_gpu::precision::Precision,
) -> Result<Vec<String>, granhcs_gpu::error::InputError> {
    use granhcs_gpu::protocol::dem::check_settings;
    let scene = granhcs_gpu::protocol::Scene {
        e,
        phi,
        l_over_d: Some(l_over_d),
        ..Default::default()
    }
    .resolve()
    .unwrap();
    check_settings(&scene, &crate::common::dem_settings(softness, s, precision))
}

/// The S a spread warning asks for ("use --steps-per-contact S or more").
fn asked_steps(warning: &str) -> f64 {
    warning
        .split("use --steps-per-contact ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no S in '{warning}'"))
}

#[test]
fn e_0999_calibrates_to_1e_4_in_both_precisions() {
    // Issue 5 item 5: the calibration must still reach the 1e-4 target (docs/model.md §4) at e = 0.999,
    // where γ is 1/800 of its e = 0.4 value and the Verlet error is of the size of 1 − e. Measured
    // error ≤ 1e-7 at every S from 5 to 100 in both precisions (TESTING.md).
    for s in [10.0, 50.0] {
        let c64 = calibrate::<f64>(0.999, 0.0163, s).unwrap();
        let c32 = calibrate::<f32>(0.999, 0.0163, s).unwrap();
        for c in [c64, c32] {
            assert!(
                (c.calibrated.mean - 0.999).abs() < 1e-4,
                "S = {s} {}: {}",
                c.precision,
                c.calibrated.mean
            );
            // Every phase stays dissipative at S = 50 (measured max 0.9991); at S = 10 some gain
            // energy (max 1.0012), which is what the spread warning is for.
            if s == 50.0 {
                assert!(c.calibrated.max < 1.0, "{:?}", c.calibrated);
            }
        }
    }
    use granhcs_gpu::precision::Precision::F64;
    assert!(check(0.999, 0.05, 28.0, 0.01, 50.0, F64)
        .unwrap()
        .is_empty());
    // S = 10 warns (some phases gain energy); the S it asks for is found by calibrating (the
    // 1/S estimate would say 168): the measured spread at e = 0.999 is quiet from S ≈ 25–30 on.
    let w = check(0.999, 0.05, 28.0, 0.01, 10.0, F64).unwrap();
    assert!(w.len() == 1 && w[0].contains("gain energy"), "{w:?}");
    let asked = asked_steps(&w[0]);
    assert!((15.0..=40.0).contains(&asked), "{w:?}");
}

#[test]
fn e_005_needs_6_steps_per_contact_and_warns_below_about_26() {
    // The dashpot-dominated law (γ t_c = 6): calibrated to 1e-5 from S = 6 up (measured), not at
    // S = 5 (a test collision does not end), and its phase spread is 6.2/S of e against 1.9/S at
    // e = 0.4 (MAX_RELATIVE_PHASE_SPREAD's measurement), so it warns below S ≈ 26.
    use granhcs_gpu::dem::calibration::MAX_RELATIVE_PHASE_SPREAD;
    use granhcs_gpu::precision::Precision::{F32, F64};
    for s in [6.0, 20.0, 100.0] {
        let c = calibrate::<f64>(0.05, 0.0163, s).unwrap();
        assert!((c.calibrated.mean - 0.05).abs() < 1e-4, "S = {s}: {c:?}");
    }
    assert!(calibrate::<f64>(0.05, 0.0163, 5.0).is_err());
    // spread ∝ 1/S: S·spread/e = 6.7 at S = 20, 6.2 at S = 100 (measured).
    let a = calibrate::<f64>(0.05, 0.0163, 20.0).unwrap();
    let b = calibrate::<f64>(0.05, 0.0163, 100.0).unwrap();
    let (ka, kb) = (20.0 * a.calibrated.spread(), 100.0 * b.calibrated.spread());
    assert!((ka / kb - 1.0).abs() < 0.15, "{ka} {kb}");
    assert!((kb / 0.05 - 6.2).abs() < 0.3, "{kb}");
    assert!(a.relative_spread() > MAX_RELATIVE_PHASE_SPREAD);
    for precision in [F64, F32] {
        let err = check(0.05, 0.05, 28.0, 0.01, 5.0, precision).unwrap_err();
        assert_eq!(err.option, "--steps-per-contact");
        assert!(err.message.contains("at least 6"), "{err}");
        let w = check(0.05, 0.05, 28.0, 0.01, 20.0, precision).unwrap();
        // The S it asks for (found by calibrating): 26–27 from the measured 6.2–6.7/S.
        assert!(w.len() == 1 && w[0].contains("e = 0.05"), "{w:?}");
        let asked = asked_steps(&w[0]);
        assert!((24.0..=30.0).contains(&asked), "{w:?}");
        assert!(check(0.05, 0.05, 28.0, 0.01, 50.0, precision)
            .unwrap()
            .is_empty());
    }
}

#[test]
fn a_time_step_too_large_for_the_contact_is_refused_with_the_limit() {
    // Below 5 steps per contact for any e (velocity Verlet's stability limit is S = π/2; the CLI
    // bound keeps a margin) and, at e = 0.05, below the 6 the calibration needs.
    assert_refused(
        &["--backend", "dem-cpu", "--steps-per-contact", "4"],
        "--steps-per-contact",
        "[5, 100000]",
    );
    assert_refused(
        &[&["--backend", "dem-cpu"], TOO_FEW_STEPS_AT_E_0_05].concat(),
        "--steps-per-contact",
        "at least 6",
    );
}

#[test]
fn f32_in_a_large_stiff_box_warns_or_is_refused_naming_precision() {
    // L/d = 200 at φ = 0.05 (N = 763 944). The energy error per contact of f32 there, measured by
    // the two-body collisions of `elastic_energy_error` spread over the box, against f64's:
    // ε = 0.003, S = 50 (ρ = 0.196): f32 rms 2.0e-2, f64 1.9e-5 (the integrator's own error).
    use granhcs_gpu::dem::real::{f32_energy_error_per_contact, f32_resolution_ratio};
    use granhcs_gpu::precision::Precision::{F32, F64};
    let t_c = contact_time_for_softness(0.003, 0.05, 1.0);
    let (_, rms32) = elastic_energy_error::<f32>(t_c, 50.0, 200.0, 512).unwrap();
    let (_, rms64) = elastic_energy_error::<f64>(t_c, 50.0, 200.0, 512).unwrap();
    let rho = f32_resolution_ratio(200.0, t_c / 50.0, 1.0);
    assert!(rms64 < 3e-5, "f64 {rms64}");
    assert!(rms32 > 100.0 * rms64, "f32 {rms32} f64 {rms64}");
    // The documented envelope holds (and is not loose by more than 10×).
    let bound = f32_energy_error_per_contact(rho);
    assert!(
        rms32 < bound && rms32 > 0.1 * bound,
        "{rms32} against {bound}"
    );
    // ε = 0.001: ρ = 0.59 > 0.5, refused in f32, fine in f64.
    let err = check(0.4, 0.05, 200.0, 0.001, 50.0, F32).unwrap_err();
    assert_eq!(err.option, "--precision");
    assert!(err.message.contains("f64"), "{err}");
    assert!(check(0.4, 0.05, 200.0, 0.001, 50.0, F64)
        .unwrap()
        .is_empty());
    // ε = 0.01: ρ = 0.059, predicted error 3.6e-2 per contact: below 5% of 1 − e² at e = 0.4
    // (0.84), above it at e = 0.8 (0.36): quiet, then a warning naming --precision.
    assert!(check(0.4, 0.05, 200.0, 0.01, 50.0, F32).unwrap().is_empty());
    let w = check(0.8, 0.05, 200.0, 0.01, 50.0, F32).unwrap();
    assert!(w.len() == 1 && w[0].contains("--precision f64"), "{w:?}");
    assert!(check(0.8, 0.05, 200.0, 0.01, 50.0, F64).unwrap().is_empty());
    // e = 1 in f32: no dissipation to compare with; warns against f64's energy conservation.
    let w = check(1.0, 0.05, 28.0, 0.01, 50.0, F32).unwrap();
    assert!(w.len() == 1 && w[0].contains("elastic"), "{w:?}");
    assert!(check(1.0, 0.05, 28.0, 0.01, 50.0, F64).unwrap().is_empty());
    // The default box of N = 2096 (L = 28) at e = 0.8 is quiet in f32 (ρ = 0.007).
    assert!(check(0.8, 0.05, 28.0, 0.01, 50.0, F32).unwrap().is_empty());
    // Through the CLI: refused before the state of 763 944 spheres is made.
    assert_refused(
        &[
            &["--backend", "dem-cpu", "--precision", "f32"],
            LARGE_STIFF_BOX,
        ]
        .concat(),
        "--precision",
        "f32 cannot resolve",
    );
}

#[test]
fn a_dense_gas_at_phi_045_runs_on_dem_cpu_and_agrees_with_edmd() {
    // φ = 0.45: the fcc start melted by edmd, then 3 cpp at e = 0.8, ε = 0.01, S = 50, N = 500
    // (ν/√T = 26 per particle per unit time, 35× the φ = 0.05 rate, so contacts are frequent and
    // often simultaneous). Same melted state on both engines. Measured (seeds 1–3): Haff rate +0.3 … +1.2%, ν/√T
    // −0.2 … −0.3% (ε = 0.03: ν −0.7 … −1.1%; ε = 0.003: within ±0.05%). Bounds 3% and 1.5%: about
    // 2.5× and 4.5× the largest measured paired difference at ε = 0.01 (paired runs decorrelate within
    // a few cpp, so the scatter of a 3-cpp rate is about ±1%).
    let (ed, dm) = dem_against_edmd(0.8, 0.45, 500, 3.0, 0.01, 50.0, 1, None);
    assert!((dm.0 / ed.0 - 1.0).abs() < 0.03, "Haff {ed:?} {dm:?}");
    assert!((dm.1 / ed.1 - 1.0).abs() < 0.015, "nu {ed:?} {dm:?}");
}

#[test]
fn an_overlap_runaway_stops_a_cli_run_naming_softness() {
    // ε = 1 at φ = 0.01 (t_c = t_E = 7.2): a pair at the thermal speed would overlap by 2.3 d:
    // refused before any work, naming --softness with the largest ε that passes (0.17).
    assert_refused(
        &[
            "--backend",
            "dem-cpu",
            "--softness",
            "1",
            "--phi",
            "0.01",
            "--n",
            "300",
        ],
        "--softness",
        "0.17",
    );
    // ε = 0.15 (t_c = 1.08): a pair at the thermal speed overlaps by 0.34 d < MAX_OVERLAP = 0.4 d,
    // so the run starts, but the faster pairs of the Maxwellian pass 0.4 d within the first
    // cpp: the run stops with an error naming --softness (exit 1: the input was legal, the run
    // failed).
    let (code, err) = run_cli(&[
        "--backend",
        "dem-cpu",
        "--softness",
        "0.15",
        "--phi",
        "0.01",
        "--n",
        "300",
        "--cpp",
        "2",
        "--sample-every",
        "1",
        "--no-spectra",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("--softness"), "{err}");
    assert!(err.contains("overlap"), "{err}");
}

#[cfg(feature = "gpu")]
mod gpu {
    use super::*;
    use crate::common::gpu_or_skip;

    #[test]
    fn dem_gpu_refuses_what_dem_cpu_refuses_and_runs_a_dense_gas() {
        // The settings check is the protocol's, shared by both dem engines, and runs before the
        // adapter is opened: these refusals need no GPU.
        assert_refused(
            &[&["--backend", "dem-gpu"], TOO_FEW_STEPS_AT_E_0_05].concat(),
            "--steps-per-contact",
            "at least 6",
        );
        // 100 cpp: the default 400 (and the melt) of 7.6·10⁵ spheres at ε = 0.001 on lavapipe
        // is predicted at 18 days, beyond the admission's 7-day bound, which speaks first.
        assert_refused(
            &[
                &["--backend", "dem-gpu"],
                LARGE_STIFF_BOX,
                &["--cpp", "100"],
            ]
            .concat(),
            "--precision",
            "f32 cannot resolve",
        );
        assert_refused(
            &["--backend", "dem-gpu", "--softness", "1", "--phi", "0.01"],
            "--softness",
            "0.17",
        );
        // φ = 0.45 (fcc start melted by edmd), N = 256, 0.5 cpp in f32 (lavapipe: a few s).
        let Some(_ctx) = gpu_or_skip("dem_gpu_refuses_what_dem_cpu_refuses_and_runs_a_dense_gas")
        else {
            return;
        };
        let (code, err) = run_cli(&[
            "--backend",
            "dem-gpu",
            "--phi",
            "0.45",
            "--n",
            "256",
            "--cpp",
            "0.5",
            "--sample-every",
            "0.5",
            "--no-spectra",
        ]);
        assert_eq!(code, Some(0), "{err}");
    }

    /// Assert that two identical batched dem-gpu runs ([`replicas_that_differ`]) write the same
    /// timeseries.csv for every replica, byte for byte.
    fn assert_same_timeseries(test: &str, n: usize, replicas: usize, cpp: f64, seed: u64) {
        let differ = replicas_that_differ(test, n, replicas, cpp, seed);
        assert!(
            differ.is_empty(),
            "replicas {differ:?} differ between two identical runs"
        );
    }

    /// Two identical batched dem-gpu runs (`n` spheres, `replicas` replicas, `cpp` cpp, a sample
    /// every 0.25 cpp, seed `seed`, f32): the replicas whose timeseries.csv differ between them.
    fn replicas_that_differ(
        test: &str,
        n: usize,
        replicas: usize,
        cpp: f64,
        seed: u64,
    ) -> Vec<usize> {
        let Some(_ctx) = gpu_or_skip(test) else {
            return Vec::new();
        };
        let base =
            std::env::temp_dir().join(format!("granhcs-determinism-{test}-{}", std::process::id()));
        let run = |name: &str| -> Vec<Vec<u8>> {
            let out = base.join(name);
            let (code, err) = run_cli(&[
                "--backend",
                "dem-gpu",
                "--n",
                &n.to_string(),
                "--cpp",
                &cpp.to_string(),
                "--sample-every",
                "0.25",
                "--replicas",
                &replicas.to_string(),
                "--seed",
                &seed.to_string(),
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, Some(0), "{err}");
            (0..replicas)
                .map(|r| {
                    let file = out.join(format!("replica-{r:03}")).join("timeseries.csv");
                    std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
                })
                .collect()
        };
        let (first, second) = (run("a"), run("b"));
        let _ = std::fs::remove_dir_all(&base);
        assert!(first.iter().all(|a| a.len() > 100), "a short timeseries");
        (0..replicas).filter(|&r| first[r] != second[r]).collect()
    }

    #[test]
    fn dem_gpu_gives_the_same_timeseries_for_the_same_seed() {
        // Issue 19 item 5: two identical dem-gpu scans differed in 1 replica of 9. Nothing in a
        // run may depend on the order in which the device's threads finish (the binning's
        // atomics): two identical batched runs must write the same timeseries.csv for every
        // replica, byte for byte. Small: N = 256, 3 replicas, 2 cpp (a few s on lavapipe).
        let test = "dem_gpu_gives_the_same_timeseries_for_the_same_seed";
        assert_same_timeseries(test, 256, 3, 2.0, 7);
    }

    #[test]
    #[ignore = "validation: dem-gpu determinism at N = 2000, 4 replicas, 2 cpp, ~1 min on lavapipe"]
    fn dem_gpu_gives_the_same_timeseries_for_the_same_seed_at_n_2000() {
        // GRANHCS_REQUIRE_GPU=1 cargo test --release --test all dem_gpu_gives_the_same_timeseries_for_the_same_seed_at_n_2000 -- --ignored
        // The same as above where the races are frequent enough to show: on lavapipe at
        // 688dfd3 + issue 19's rescaling, replica 2 of 4 differed (from byte 123, the second
        // sample) in each of two pairs of runs (2026-12-21), while 1 cpp and N = 256 showed
        // nothing. Engineer dem's deterministic binning (slot by rank of index) is the fix.
        let test = "dem_gpu_gives_the_same_timeseries_for_the_same_seed_at_n_2000";
        assert_same_timeseries(test, 2000, 4, 2.0, 3);
    }

    #[test]
    #[ignore = "validation: dem-gpu with a million spheres on the adapter, ~1 min on lavapipe"]
    fn dem_gpu_runs_a_million_spheres() {
        // GRANHCS_REQUIRE_GPU=1 cargo test --release --test all dem_gpu_runs_a_million_spheres -- --ignored --nocapture
        // N = 10⁶ at φ = 0.05 (L/d = 218.8), the defaults (ε = 0.01, S = 30, f32), 0.02 cpp
        // after the edmd melt, through the CLI: it must fit the adapter's storage-binding limit
        // (lavapipe: 128 MiB) and run without an overflow, NaN or overlap stop. Measured
        // 2026-12-14 on lavapipe (2 cores, idle): 70 steps, 1.47e7 particle-steps/s, 64 s in
        // all (the melt of 10⁶ spheres included).
        let Some(_ctx) = gpu_or_skip("dem_gpu_runs_a_million_spheres") else {
            return;
        };
        let out = std::env::temp_dir().join(format!("granhcs-extremes-1e6-{}", std::process::id()));
        let o = bin()
            .args([
                "run",
                "--backend",
                "dem-gpu",
                "--n",
                "1000000",
                "--cpp",
                "0.02",
            ])
            .args(["--sample-every", "0.01", "--no-spectra", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap())
                .unwrap();
        assert_eq!(r["n"], 1_000_000);
        assert!(r["cpp_reached"].as_f64().unwrap() >= 0.02, "{r}");
        assert!(r["steps"].as_u64().unwrap() > 0);
        println!(
            "N = 10⁶ on dem-gpu: {} steps, {:.3e} particle-steps/s, wall {:.1} s",
            r["steps"],
            r["particle_steps_per_s"].as_f64().unwrap_or(f64::NAN),
            r["wall_s"].as_f64().unwrap_or(f64::NAN)
        );
        let _ = std::fs::remove_dir_all(out);
    }

    #[test]
    fn dem_gpu_refuses_f64_on_an_adapter_without_shader_f64() {
        // lavapipe has SHADER_F64; GRANHCS_GPU_NO_F64 opens it as an adapter without it would be
        // opened (src/gpu/context.rs), so the refusal of docs/extremes.md is reached for real.
        let Some(_ctx) = gpu_or_skip("dem_gpu_refuses_f64_on_an_adapter_without_shader_f64") else {
            return;
        };
        let out = bin()
            .env(granhcs_gpu::gpu::context::NO_F64_ENV, "1")
            .args([
                "run",
                "--backend",
                "dem-gpu",
                "--precision",
                "f64",
                "--n",
                "64",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or("");
        assert!(
            line.contains("--precision") && line.contains("SHADER_F64") && line.contains("f32"),
            "{err}"
        );
    }
}

#[test]
fn dem_cpu_runs_through_the_inelastic_collapse_that_stops_edmd() {
    // e = 0.05, φ = 0.25, N = 1000: edmd collapses within a few cpp (run_cli.rs
    // `a_dense_gas_at_e_005_collapses_and_the_tc_model_prevents_it`); soft spheres cannot (a
    // contact lasts t_c, so no infinite sequence of collisions in finite time). dem-cpu at the
    // default ε = 0.01, S = 50 (no spread warning at e = 0.05) runs 3 cpp and cools.
    use granhcs_gpu::engine::dem_cpu::cpu_engine;
    use granhcs_gpu::engine::edmd::melted_state;
    use granhcs_gpu::precision::Precision;
    use granhcs_gpu::protocol::{run_engine, Scene};
    let scene = Scene {
        e: 0.05,
        phi: 0.25,
        n: Some(1000),
        cpp: 3.0,
        sample_every: 1.0,
        spectra: false,
        ..Scene::default()
    }
    .resolve()
    .unwrap();
    let settings = crate::common::dem_settings(0.01, 50.0, Precision::F64);
    assert!(
        granhcs_gpu::protocol::dem::check_settings(&scene, &settings)
            .unwrap()
            .is_empty()
    );
    let (state, melt) = melted_state(&scene, 1, None).unwrap();
    let mut engine = cpu_engine(&state, 0.05, &settings).unwrap();
    let (record, _) = run_engine(
        &scene,
        engine.as_mut(),
        &mut [Vec::new()],
        &[melt],
        &mut |_| {},
    )
    .unwrap()
    .swap_remove(0);
    assert!(record.cpp_reached >= 3.0 && !record.collapsed);
    // Haff: −d ln T/d cpp ≈ 0.34 (1 − e²) (0.286 at e = 0.4, `granhcs-gpu theory`), so after
    // 3 cpp T ≈ e^{−1.0} = 0.37; below 0.5 says it cooled at about that rate.
    assert!(record.rows.last().unwrap().temperature < 0.5);
}

#[test]
fn a_box_below_twice_the_list_radius_is_refused_naming_n_or_l() {
    // The cell grid needs L ≥ 2(d + skin) for a unique nearest image: N = 4 at φ = 0.01 has
    // L = 5.94, refused with a skin of 2 (list radius 3), accepted with the default skin.
    use granhcs_gpu::dem::config::DemConfig;
    use granhcs_gpu::dem::cpu::DemCpu;
    use granhcs_gpu::dem::error::DemError;
    let state = granhcs_gpu::state::initial_state(4, 0.01, 1.0, 1).unwrap();
    let config = DemConfig {
        skin: Some(2.0),
        ..Default::default()
    };
    let err = DemCpu::<f64>::new(&state, &config).unwrap_err();
    assert!(matches!(err, DemError::BoxTooSmall { .. }), "{err}");
    assert!(err.to_string().contains("--l-over-d"), "{err}");
    assert!(DemCpu::<f64>::new(&state, &DemConfig::default()).is_ok());
}

/// An elastic (e = 1) dem-cpu engine (f64, checks every 10 steps) for the melted state of `n`
/// spheres at φ = 0.05 of `seed`; `rescale_every` overrides the engine's rescale interval (steps).
fn elastic_engine(
    n: usize,
    softness: f64,
    s: f64,
    rescale: bool,
    rescale_every: Option<u64>,
    seed: u64,
) -> granhcs_gpu::dem::cpu::DemCpu<f64> {
    use granhcs_gpu::dem::config::DemConfig;
    use granhcs_gpu::dem::cpu::DemCpu;
    use granhcs_gpu::dem::setup::RunSetup;
    use granhcs_gpu::engine::edmd::melted_state;
    use granhcs_gpu::protocol::Scene;
    let scene = Scene {
        e: 1.0,
        n: Some(n),
        seed,
        ..Scene::default()
    }
    .resolve()
    .unwrap();
    let (state, _) = melted_state(&scene, seed, None).unwrap();
    let config = DemConfig {
        e: 1.0,
        softness,
        steps_per_contact: s,
        rescale,
        ..DemConfig::default()
    };
    let mut setup = RunSetup::<f64>::calibrated(&state, &config).unwrap();
    if let Some(every) = rescale_every {
        setup.rescale_every = every;
    }
    DemCpu::from_setup(&state, setup).unwrap()
}

/// The cooling of an elastic (e = 1) dem-cpu run of `n` spheres at φ = 0.05 from the melted state
/// of `seed`, for `cpp` collisions per particle, checks every 10 steps: the slope −d ln T/d cpp
/// of the physical temperature (a least-squares line through one sample per cpp), the same slope
/// of the total energy KE + Σ ½kδ² (meaningful without rescaling only), and the mean elastic
/// share P/KE at the samples. `rescale_every`: steps between rescales (`Some(1)`: at every
/// check, the engines before issue 19; `None`: the engine's own interval); `rescale`: off
/// for a free elastic run.
fn elastic_cooling(
    n: usize,
    softness: f64,
    s: f64,
    rescale: bool,
    rescale_every: Option<u64>,
    cpp: f64,
    seed: u64,
) -> (f64, f64, f64) {
    let mut engine = elastic_engine(n, softness, s, rescale, rescale_every, seed);
    let (mut kinetic, mut total, mut share) = (Vec::new(), Vec::new(), 0.0);
    for c in 0..=cpp as usize {
        engine.advance_to_cpp(c as f64, u64::MAX).unwrap();
        let x = engine.cpp();
        kinetic.push((x, engine.physical_temperature().ln()));
        let p = engine.elastic_energy();
        total.push((x, (engine.kinetic_energy() + p).ln()));
        share += p / engine.kinetic_energy() / (cpp + 1.0);
    }
    (-log_slope(&kinetic), -log_slope(&total), share)
}

/// Least-squares slope of the points (x, y).
fn log_slope(pts: &[(f64, f64)]) -> f64 {
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / m, sy / m);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
#[ignore = "measurement: the causes of dem's cooling at e = 1 (issue 19 item 5), ~1 min"]
fn measure_the_cooling_at_e_1_against_its_candidate_causes() {
    // cargo test --release --test all measure_the_cooling_at_e_1 -- --ignored --nocapture
    // 1. The integrator, contact by contact: elastic head-on pairs, 1024 phases (f64).
    let t_c = contact_time_for_softness(0.01, 0.05, 1.0);
    for s in [20.0, 30.0, 50.0, 100.0] {
        let (mean, rms) = elastic_energy_error::<f64>(t_c, s, 0.0, 1024).unwrap();
        println!("two-body, S = {s}: 1 - e_r^2 mean {mean:+.2e}, rms {rms:.2e}; Haff-equivalent -dlnE/dcpp = mean/3 = {:+.1e}", mean / 3.0);
    }
    // 2. Whole runs: rescaling at every check (before), free (no rescaling), every 100 and
    //    1000 steps, the engine's interval.
    for (n, eps, s, rescale, every) in [
        (300, 0.01, 30.0, true, Some(1)),
        (300, 0.01, 30.0, false, None),
        (300, 0.01, 30.0, true, Some(100)),
        (300, 0.01, 30.0, true, Some(1000)),
        (300, 0.01, 30.0, true, None),
        (300, 0.01, 100.0, true, Some(1)),
        (300, 0.003, 30.0, true, Some(1)),
        (3000, 0.01, 30.0, true, Some(1)),
        (3000, 0.01, 30.0, true, None),
    ] {
        for seed in [1, 2, 3] {
            let t = std::time::Instant::now();
            let (kinetic, total, share) = elastic_cooling(n, eps, s, rescale, every, 10.0, seed);
            println!(
                "N = {n}, eps = {eps}, S = {s}, rescale {rescale} every {every:?} steps, seed {seed}: -dlnT/dcpp {kinetic:+.2e}, -dlnE/dcpp {total:+.2e}, P/KE {share:.2e} ({:.1} s)",
                t.elapsed().as_secs_f64()
            );
        }
    }
}

#[test]
#[ignore = "measurement: dem-cpu against edmd at e = 0.99, rescaling at every check and at the engine's interval, ~2 min"]
fn measure_e_099_against_edmd() {
    // cargo test --release --test all measure_e_099_against_edmd -- --ignored --nocapture
    for n in [300, 1000] {
        for every in [Some(1), None] {
            let mut ratios = Vec::new();
            for seed in 1..=6 {
                let ((edmd, _), (dem, _)) =
                    dem_against_edmd(0.99, 0.05, n, 10.0, 0.01, 30.0, seed, every);
                println!("N = {n}, rescale every {every:?}, seed {seed}: Haff per cpp edmd {edmd:.5}, dem {dem:.5}, dem/edmd - 1 = {:+.3}", dem / edmd - 1.0);
                ratios.push(dem / edmd - 1.0);
            }
            let (m, sd) = crate::common::mean_sd(&ratios);
            println!(
                "N = {n}, rescale every {every:?}: mean {m:+.4} ± {:.4} (sd {sd:.4})",
                sd / (ratios.len() as f64).sqrt()
            );
        }
    }
}

/// The physical total energy (KE + Σ ½kδ²)·F⁻² of an elastic dem-cpu run (N = 300, φ = 0.05,
/// ε = 0.01, S = 30, rescaling on as every run has it, checks every 10 steps) from the melted
/// state of `seed`: its relative change from cpp 1 to cpp 21, with the engine's rescale interval
/// (`None`) or an override in steps (`Some(1)`: every check, the engines before issue 19).
/// F is the cumulative velocity factor: a rescale by s is the physical system with its
/// velocities and its stiffness seen in units scaled by s, so what the physical gas conserves
/// is the simulated total energy divided by F².
fn elastic_energy_change(seed: u64, rescale_every: Option<u64>) -> f64 {
    let mut engine = elastic_engine(300, 0.01, 30.0, true, rescale_every, seed);
    let mut physical_energy = |cpp: f64| {
        engine.advance_to_cpp(cpp, u64::MAX).unwrap();
        (engine.kinetic_energy() + engine.elastic_energy())
            * (-2.0 * engine.log_velocity_scale()).exp()
    };
    // From cpp 1: the melted state has no overlaps, and the first contacts take up the elastic
    // share (about 2.5e-3 of KE at ε = 0.01) out of the kinetic energy.
    let start = physical_energy(1.0);
    physical_energy(21.0) / start - 1.0
}

#[test]
fn an_elastic_dem_run_conserves_its_total_energy_through_the_rescalings() {
    // Issue 19 item 5: at e = 1 dem-cpu and dem-gpu lost 0.1% of T per cpp (N = 300). The cause
    // was the rescaling at every check (src/dem/rescaling.rs): each rescale scales KE but not
    // the elastic energy P of the open contacts, a bias −E[ΔP²]/(2 KE²) per rescale, 300 times
    // a cpp. Measured over cpp 1 → 21 (seeds 1–6, 2026-12-21): rescaling at every check
    // −1.65e-2 … −1.78e-2; the engine's interval (one rescale per 10 cpp at e = 1) −7.5e-5 …
    // +3.4e-5; no rescale at all −1.2e-4 … +2.1e-4.
    //
    // The bound is the integrator's error. Velocity Verlet conserves a shadow energy inside a
    // contact, but the force switches on and off inside a step, so each contact changes the
    // energy by a random amount with (nearly) zero mean: head-on, 1 − e_r² has rms 8.6e-5 and
    // phase mean below 1e-8 at S = 30, ∝ S⁻³ (`measure_the_cooling_at_e_1_against_its_candidate_causes`);
    // in the gas, where most contacts are oblique and the error scales with the whole relative
    // speed, the same runs without rescaling walk by an rms 1.2e-4 over 20 cpp (6 seeds above,
    // a per-contact rms near 1e-3 through (2/3)·rms·√(C/(2N))). Bound 4e-4 on each of 3 seeds:
    // 3× that rms, 2× the largest free change, 40× below rescaling at every check (the control).
    for seed in 1..=3 {
        let change = elastic_energy_change(seed, None);
        assert!(change.abs() < 4e-4, "seed {seed}: {change:+.2e}");
    }
    let before = elastic_energy_change(1, Some(1));
    assert!(before < -4e-3, "rescaling at every check: {before:+.2e}");
}

#[test]
fn e_0999999_calibrates_in_a_few_trials() {
    // Issue 19 item 5: the calibration at e = 0.999999 took 56 s before any output. Bisection
    // from [0, γ_critical/2] must shrink its bracket 10⁶-fold before it reaches the root
    // γ ≈ −2 ln e/t_c: 25–60 phase-averaged trials per calibration, and `check_settings` runs
    // a dozen calibrations to find the S it asks for. The secant search (calibration.rs) takes
    // MEASURED_TRIALS. Bound: 12 trials for e ≥ 0.9, 40 below (at small e and S the phase mean is
    // a staircase at 1e-6 and the search ends by shrinking the bracket), each at most 2048
    // phases × 3S steps (a contact is S steps plus the approach and separation).
    let t_c = contact_time_for_softness(0.01, 0.05, 1.0);
    let mut failures = Vec::new();
    for e in [0.05, 0.4, 0.9, 0.99, 0.999, 0.999999] {
        for s in [10.0, 30.0, 100.0] {
            let c = calibrate::<f64>(e, t_c, s).unwrap();
            println!(
                "e = {e}, S = {s}: {} trials, {} steps, error {:+.1e}",
                c.trials,
                c.steps,
                c.calibrated.mean - e
            );
            let most = if e >= 0.9 { 12 } else { 40 };
            let per_trial = 2048 * (3.0 * s) as u64;
            if (c.calibrated.mean - e).abs() > 1e-5
                || c.trials > most
                || c.steps > c.trials as u64 * per_trial
            {
                failures.push((e, s, c.trials, c.steps, c.calibrated.mean));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn dem_cools_as_edmd_does_at_e_099() {
    // Issue 19 item 5: dem cooled 8–11% faster than edmd at e = 0.99 (the rescaling bias, see
    // `an_elastic_dem_run_conserves_its_total_energy_through_the_rescalings`). dem-cpu (f64,
    // ε = 0.01, S = 30) and edmd from the same melted states, N = 300, φ = 0.05, 10 cpp, seeds
    // 1–6: the mean over seeds of dem's Haff rate per cpp over edmd's, minus 1. Measured
    // (`measure_e_099_against_edmd`, 2026-12-21): rescaling at every check +10.1% ± 1.8%
    // (+2.8% ± 1.0% at N = 1000: the bias ∝ 1/N); the engine's interval −0.4% ± 1.5%
    // (N = 1000: −0.2% ± 1.0%). Expected: agreement within the trade table's accuracy at
    // ε = 0.01 (docs/trade/trade.md: −1.0% … 0% at S = 10–100, e = 0.4). Tolerance 6%: that 1%
    // plus 3 standard errors of a 6-seed mean, from the per-seed scatter of the ratio, 3.7–4.5%
    // (a 10-cpp rate carries the noise of 1500 collisions' dissipation on each engine).
    let ratios: Vec<f64> = (1..=6)
        .map(|seed| {
            let ((edmd, _), (dem, _)) =
                dem_against_edmd(0.99, 0.05, 300, 10.0, 0.01, 30.0, seed, None);
            dem / edmd - 1.0
        })
        .collect();
    let mean = ratios.iter().sum::<f64>() / 6.0;
    assert!(mean.abs() < 0.06, "{ratios:?}: mean {mean:+.4}");
}

#[test]
#[ignore = "measurement: dem-cpu against edmd at small N (issue 19 item 5), ~1 min"]
fn measure_small_n_against_edmd() {
    // cargo test --release --test all measure_small_n_against_edmd -- --ignored --nocapture
    for e in [0.9, 0.99] {
        for n in [4, 10, 30, 100] {
            for every in [Some(1), None] {
                let mut ratios = Vec::new();
                for seed in 1..=8 {
                    let ((edmd, _), (dem, _)) =
                        dem_against_edmd(e, 0.05, n, 20.0, 0.01, 30.0, seed, every);
                    ratios.push(dem / edmd);
                }
                let (m, sd) = crate::common::mean_sd(&ratios);
                println!(
                    "e = {e}, N = {n}, rescale every {every:?}: dem/edmd Haff rate {m:.3} ± {:.3}",
                    sd / (ratios.len() as f64).sqrt()
                );
            }
        }
    }
}

#[test]
#[ignore = "measurement: dem-cpu against edmd against the softness at phi = 0.05 and 0.3 (issue 19 item 5), ~1 min"]
fn measure_softness_against_edmd() {
    // cargo test --release --test all measure_softness_against_edmd -- --ignored --nocapture
    for (phi, eps) in [
        (0.05, 0.03),
        (0.05, 0.1),
        (0.3, 0.01),
        (0.3, 0.03),
        (0.3, 0.1),
        (0.3, 0.3),
        (0.3, 1.0),
    ] {
        let mut ratios = Vec::new();
        for seed in 1..=3 {
            let ((edmd, _), (dem, _)) =
                dem_against_edmd(0.8, phi, 1000, 10.0, eps, 30.0, seed, None);
            ratios.push(dem / edmd - 1.0);
        }
        let m = ratios.iter().sum::<f64>() / 3.0;
        let sd = (ratios.iter().map(|r| (r - m).powi(2)).sum::<f64>() / 2.0).sqrt();
        println!(
            "e = 0.8, phi = {phi}, eps = {eps}: dem/edmd - 1 (Haff rate) {m:+.4} ± {:.4} {ratios:?}",
            sd / 3f64.sqrt()
        );
    }
}
