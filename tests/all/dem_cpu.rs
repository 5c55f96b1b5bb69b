//! The CPU soft-sphere engine (dem-cpu) against its slow controls and exact cases: binning and
//! scan against serial versions, neighbour lists against the all-pairs search (and every
//! overlapping pair listed at every step), energy conservation at e = 1, the calibrated
//! restitution through the whole engine, the collision counter on a planted case and against the
//! pair-history count in a gas, f32 against f64, the fused pass in AVX2 against its baseline
//! build, the spatial sort invisible from outside, no allocation per step, and the runaway/NaN
//! stops. Ignored tests hold the measurements behind
//! BENCHMARKS.md (skin table, throughput against N) and the f32 restitution away from the origin.

use glam::DVec3;
use granhcs_gpu::dem::calibration::calibrate;
use granhcs_gpu::dem::config::{DemConfig, DEFAULT_SKIN};
use granhcs_gpu::dem::contact_law::SpringDashpot;
use granhcs_gpu::dem::cpu::fast::{Simd, Then};
use granhcs_gpu::dem::cpu::mirror::cell_count::cell_index;
use granhcs_gpu::dem::cpu::mirror::cell_scan::exclusive_scan_serial;
use granhcs_gpu::dem::cpu::mirror::neighbour_build::all_pairs_lists;
use granhcs_gpu::dem::cpu::{DemCpu, ListBuild};
use granhcs_gpu::dem::error::DemError;
use granhcs_gpu::dem::real::Real;
use granhcs_gpu::state::{initial_state, ParticleState};

use crate::common::calibrated_collision;

/// The engine's lists as sorted sets, one per particle.
fn lists_of<R: Real>(engine: &DemCpu<R>) -> Vec<Vec<u32>> {
    let b = engine.buffers();
    let cap = engine.setup().grid.max_neighbours as usize;
    (0..engine.setup().grid.n as usize)
        .map(|i| {
            let count = b.neighbour_count[i] as usize;
            assert!(count <= cap, "overflow left in place");
            let mut l = b.neighbours[i * cap..i * cap + count].to_vec();
            l.sort_unstable();
            l
        })
        .collect()
}

/// Binning invariants after a build and its spatial sort: the counts are the cells' populations,
/// the starts their serial scan, every slot of cell c holds a particle inside cell c, and the
/// sorted index and the particle ids are permutations.
fn check_binning<R: Real>(engine: &DemCpu<R>) {
    let b = engine.buffers();
    let (grid, sim) = (&engine.setup().grid, &engine.setup().sim);
    let n = grid.n as usize;
    let mut population = vec![0u32; grid.n_cells as usize];
    for x in &b.position_at_build {
        population[cell_index(*x, grid, sim) as usize] += 1;
    }
    assert_eq!(population, b.cell_counts);
    assert_eq!(b.cell_start, exclusive_scan_serial(&b.cell_counts));
    for c in 0..grid.n_cells as usize {
        for s in b.cell_start[c]..b.cell_start[c + 1] {
            assert_eq!(
                cell_index(b.position_at_build[s as usize], grid, sim) as usize,
                c
            );
        }
    }
    for perm in [&b.sorted_index, &b.particle_id] {
        let mut seen = vec![false; n];
        for &i in perm.iter() {
            assert!(!seen[i as usize], "{i} twice");
            seen[i as usize] = true;
        }
    }
}

/// Where `engine` has rebuilt since the count `seen` (which is moved on): its binning
/// ([`check_binning`]) and its lists against all pairs at the build's positions.
fn check_new_build<R: Real>(engine: &DemCpu<R>, seen: &mut u64) {
    if engine.rebuilds() != *seen {
        *seen = engine.rebuilds();
        check_binning(engine);
        assert_eq!(
            lists_of(engine),
            all_pairs_lists(&engine.setup().sim, &engine.buffers().position_at_build)
        );
    }
}

/// A calibrated engine at ε = 0.05, S = 50, with rescaling.
fn engine_f64(n: usize, phi: f64, e: f64, seed: u64) -> DemCpu<f64> {
    let state = initial_state(n, phi, 1.0, seed).unwrap();
    DemCpu::<f64>::new(
        &state,
        &DemConfig {
            e,
            softness: 0.05,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn binning_scan_and_lists_equal_the_slow_controls_after_every_rebuild() {
    // Both precisions, a dilute and a dense gas, boxes of only 2 cells per side (where a
    // 27-cell stencil would visit cells twice and the engine's half-stencil build gives way to
    // the full one), and of 3 and 4 cells per side (the half stencil's smallest). The last case's skin makes 2 cells of 1.9 d
    // hold about 15 particles per stencil run, more than the build gathers without a branch
    // (neighbour_build's RUN_CHUNK = 8), so its fallback, a run tested in pieces, is compared too.
    // The last is dilute (φ = 0.001, L = 47 d): the cap of `granhcs_gpu::cells` gives it 14 cells
    // per side (at most 16 per particle) where 36 of side d + skin would fit, so its cells are
    // wider than the list radius, and its lists must still be the all-pairs ones.
    for (n, phi, skin) in [
        (400, 0.05, None),
        (400, 0.3, None),
        (8, 0.1, None),
        (60, 0.3, Some(0.9)),
        (27, 0.1, Some(0.6)),
        (64, 0.1, Some(0.4)),
        (200, 0.001, Some(0.3)),
    ] {
        let state = initial_state(n, phi, 1.0, 5).unwrap();
        // Soft and coarse so that 600 steps move particles by several skins even at φ = 0.3
        // (but at φ = 0.001, where t_E is 70 times longer, ε = 0.005: its contacts at ε = 0.1
        // would overlap beyond what the calibration reaches).
        let config = DemConfig {
            softness: if phi < 0.01 { 0.005 } else { 0.1 },
            steps_per_contact: 20.0,
            skin,
            ..Default::default()
        };
        let mut e64 = DemCpu::<f64>::new(&state, &config).unwrap();
        let mut e32 = DemCpu::<f32>::new(&state, &config).unwrap();
        match n {
            8 | 60 => assert_eq!(e64.setup().grid.cells_per_side, 2),
            // The smallest boxes that take the half-stencil build, where its forward rows wrap.
            27 => assert_eq!(e64.setup().grid.cells_per_side, 3),
            64 => assert_eq!(e64.setup().grid.cells_per_side, 4),
            200 => {
                let l = state.box_length;
                assert_eq!((l / 1.3).floor(), 36.0, "L = {l}");
                assert_eq!(e64.setup().grid.cells_per_side, 14);
            }
            _ => {}
        }
        let mut builds = (0, 0);
        for _ in 0..600 {
            check_new_build(&e64, &mut builds.0);
            check_new_build(&e32, &mut builds.1);
            e64.advance(1).unwrap();
            e32.advance(1).unwrap();
        }
        // The run must have rebuilt, or the loop checked only the initial build.
        assert!(
            e64.rebuilds() > 2 && e32.rebuilds() > 2,
            "n = {n}: {builds:?}"
        );
    }
}

#[test]
fn the_lists_hold_every_overlapping_pair_at_every_step() {
    // The skin guarantee: with rebuilds when the largest displacement passes skin/2, no pair that
    // overlaps now can be missing from the lists built earlier. Checked by all-pairs at radius d
    // on the current positions, every step, with a deliberately small skin (many rebuilds).
    let state = initial_state(300, 0.2, 1.0, 9).unwrap();
    let mut engine = DemCpu::<f64>::new(
        &state,
        &DemConfig {
            softness: 0.1,
            steps_per_contact: 10.0,
            skin: Some(0.05),
            ..Default::default()
        },
    )
    .unwrap();
    let mut overlapping_seen = 0;
    for _ in 0..400 {
        engine.advance(1).unwrap();
        let lists = lists_of(&engine);
        let mut sim = engine.setup().sim;
        sim.list_radius_sq = 1.0;
        let overlapping = all_pairs_lists(&sim, &engine.buffers().positions);
        for (i, partners) in overlapping.iter().enumerate() {
            for j in partners {
                assert!(lists[i].binary_search(j).is_ok(), "pair {i}-{j} missed");
                overlapping_seen += 1;
            }
        }
    }
    assert!(overlapping_seen > 100, "{overlapping_seen}");
    assert!(engine.rebuilds() > 10);
}

#[test]
fn energy_is_conserved_at_e_1() {
    // e = 1: no dashpot; velocity Verlet with a linear spring conserves E = KE + Σ ½kδ² up to its
    // integration error, which comes from the contacts (each begins and ends inside a step) and
    // must shrink fast with S. N = 500, φ = 0.1, ε = 0.05, ≈ 6 collisions per particle, no
    // rescaling. Measured |ΔE|/E at the end (largest over 60 samples): S = 25: 2.8e-4 (3.0e-4),
    // S = 50: 2.1e-5 (2.8e-5), S = 100: 2.0e-6 (9.6e-6), i.e. ~S^-3.5, no secular drift.
    // Bounds: 1e-4 at S = 50 (3.5× margin on the worst sample), and S = 100 at least 4× better
    // than S = 50 (a second-order integrator; a force or bookkeeping bug does not converge).
    let run = |s: f64| -> (f64, f64, f64) {
        let state = initial_state(500, 0.1, 1.0, 3).unwrap();
        let config = DemConfig {
            e: 1.0,
            softness: 0.05,
            steps_per_contact: s,
            rescale: false,
            ..Default::default()
        };
        let mut engine = DemCpu::<f64>::new(&state, &config).unwrap();
        assert_eq!(engine.setup().law.gamma, 0.0);
        let energy = |e: &DemCpu<f64>| e.kinetic_energy() + e.elastic_energy();
        let e0 = energy(&engine);
        let mut worst = 0.0f64;
        let steps = (120.0 * s) as u64;
        for _ in 0..60 {
            engine.advance(steps / 60).unwrap();
            worst = worst.max((energy(&engine) - e0).abs() / e0);
            let p = engine.last_reduction().momentum;
            assert!((p[0].abs() + p[1].abs() + p[2].abs()) < 1e-10, "{p:?}");
        }
        ((energy(&engine) - e0).abs() / e0, worst, engine.cpp())
    };
    let (end50, worst50, cpp) = run(50.0);
    assert!(cpp > 5.0, "too few collisions: {cpp}");
    assert!(
        end50 < 1e-4 && worst50 < 1e-4,
        "S = 50: end {end50}, worst {worst50}"
    );
    let (end100, _, _) = run(100.0);
    assert!(end100 < end50 / 4.0, "S = 100: {end100} vs S = 50: {end50}");
}

/// Two spheres approaching head-on along `u` at relative speed 1 in a box of side 10, centred on
/// `center`, with the contact starting at `phase` of the second step (as in the calibration).
fn planted_pair(u: DVec3, center: DVec3, phase: f64, dt: f64) -> ParticleState {
    let u = u.normalize();
    let s = 1.0 + dt * (1.0 + phase);
    let l = 10.0;
    let wrap = |x: DVec3| granhcs_gpu::state::wrap_position(x, l);
    ParticleState {
        box_length: l,
        positions: vec![wrap(center - 0.5 * s * u), wrap(center + 0.5 * s * u)],
        velocities: vec![0.5 * u, -0.5 * u],
    }
}

#[test]
fn a_two_body_collision_through_the_whole_engine_gives_the_calibrated_restitution() {
    // The engine must reproduce the calibration's collision phase by phase (same arithmetic up to
    // the wrap and the nearest image: 1e-9 in f64, 1e-4 in f32 where positions near L = 10 carry
    // 1e-6 absolute rounding on overlaps of ~1e-2), including across the periodic boundary.
    let c64 = calibrate::<f64>(0.4, 0.05, 20.0).unwrap();
    let c32 = calibrate::<f32>(0.4, 0.05, 20.0).unwrap();
    let mut mean = 0.0;
    let phases = 16;
    for j in 0..phases {
        let phase = (j as f64 + 0.5) / phases as f64;
        for (u, center) in [
            (DVec3::X, DVec3::splat(5.0)),
            (DVec3::new(1.0, -2.0, 0.5), DVec3::new(0.1, 9.9, 5.0)),
        ] {
            let expect =
                calibrated_collision::<f64>(&c64, u.normalize().to_array(), phase, [0.0; 3])
                    .restitution;
            let state = planted_pair(u, center, phase, c64.dt);
            let e64 = run_pair::<f64>(&state, c64.law(), c64.dt, u);
            assert!(
                (e64 - expect).abs() < 1e-9,
                "phase {phase}: {e64} vs {expect}"
            );
            let state = planted_pair(u, center, phase, c32.dt);
            let e32 = run_pair::<f32>(&state, c32.law(), c32.dt, u);
            assert!(
                (e32 - expect).abs() < 1e-4,
                "f32 phase {phase}: {e32} vs {expect}"
            );
            if u == DVec3::X {
                mean += e64 / phases as f64;
            }
        }
    }
    // Sixteen phases average the phase dependence (spread 0.04 at S = 20) to about the spread
    // over 16 (midpoint rule on a function with one jump): e within 0.04/16 = 2.5e-3.
    assert!((mean - 0.4).abs() < 2.5e-3, "mean {mean}");
}

/// Run a planted pair until it separates; the restitution along `u`.
fn run_pair<R: Real>(state: &ParticleState, law: SpringDashpot, dt: f64, u: DVec3) -> f64 {
    let u = u.normalize();
    let mut engine = DemCpu::<R>::with_law(state, law, dt, DEFAULT_SKIN).unwrap();
    let mut touched = false;
    for _ in 0..10_000 {
        engine.advance(1).unwrap();
        if engine.contacts() > 0 {
            touched = true;
        } else if touched {
            assert_eq!(engine.collisions(), 1);
            let s = engine.to_state();
            return -(s.velocities[0] - s.velocities[1]).dot(u);
        }
    }
    panic!("the pair never separated");
}

#[test]
fn the_collision_counter_counts_a_planted_set_of_collisions_exactly() {
    // 27 pairs on a lattice of spacing 12 (L = 36), each approaching at speed v0 ∈ [0.5, 2] with
    // impact parameter b: they collide iff b < d. b avoids 0.98–1.02 (where rounding could decide)
    // and includes grazing 0.9–0.98 contacts of a few steps. S = 10, where testing the old overlap
    // with the end-of-step velocity would miss 14–19% of contacts (docs/model.md §4). Rebounding spheres
    // travel at most 4·1 + 0.75 from their centre in the run, so pairs never meet each other.
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(42);
    let (mut positions, mut velocities) = (Vec::new(), Vec::new());
    let mut expected = 0;
    for a in 0..3 {
        for b_ in 0..3 {
            for c in 0..3 {
                let center = DVec3::new(a as f64, b_ as f64, c as f64) * 12.0 + 6.0;
                let u = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
                let u = u.normalize();
                let w = u.any_orthonormal_vector();
                let b: f64 = match rng.random_range(0..3) {
                    0 => rng.random_range(0.0..0.9),
                    1 => rng.random_range(0.9..0.98),
                    _ => rng.random_range(1.02..1.6),
                };
                if b < 1.0 {
                    expected += 1;
                }
                let v0: f64 = rng.random_range(0.5..2.0);
                positions.push(center - 0.75 * u + 0.5 * b * w);
                positions.push(center + 0.75 * u - 0.5 * b * w);
                velocities.push(0.5 * v0 * u);
                velocities.push(-0.5 * v0 * u);
            }
        }
    }
    let state = ParticleState {
        box_length: 36.0,
        positions,
        velocities,
    };
    let c = calibrate::<f64>(0.4, 0.05, 10.0).unwrap();
    let mut engine = DemCpu::<f64>::with_law(&state, c.law(), c.dt, DEFAULT_SKIN).unwrap();
    engine.advance((4.0 / c.dt) as u64).unwrap();
    assert!(expected > 10 && expected < 27, "a poor draw: {expected}");
    assert_eq!(engine.collisions(), expected);
    assert_eq!(engine.contacts(), 0);
}

#[test]
fn a_step_allocates_nothing_and_runs_are_deterministic() {
    // Buffers are allocated once: after warm-up, thousands of steps with rebuilds leave every
    // capacity and every buffer address unchanged. Fixed workgroup blocks and serial combination
    // of partials make two runs bitwise equal whatever rayon's scheduling.
    let mut a = engine_f64(600, 0.15, 0.4, 21);
    let mut b = engine_f64(600, 0.15, 0.4, 21);
    let capacities = a.buffers().capacities();
    // The spatial sort swaps front and back buffers, so compare the pair of addresses.
    let addresses = |e: &DemCpu<f64>| {
        let b = e.buffers();
        let mut p = [
            b.positions.as_ptr() as usize,
            b.back.positions.as_ptr() as usize,
        ];
        p.sort_unstable();
        (p, b.neighbours.as_ptr(), b.partials.as_ptr())
    };
    let before = addresses(&a);
    let rebuilds = a.rebuilds();
    a.advance(2000).unwrap();
    b.advance(2000).unwrap();
    assert!(a.rebuilds() > rebuilds + 5, "{}", a.rebuilds());
    assert_eq!(a.capacity_growths(), 0);
    assert_eq!(a.buffers().capacities(), capacities);
    assert_eq!(addresses(&a), before);
    assert_eq!(a.to_state(), b.to_state());
    assert_eq!(a.collisions(), b.collisions());
}

#[test]
fn a_list_overflow_grows_the_capacity_instead_of_losing_pairs() {
    let mut engine = engine_f64(400, 0.3, 0.4, 2);
    engine.set_neighbour_capacity(2);
    assert!(engine.capacity_growths() >= 1);
    assert!(engine.setup().grid.max_neighbours > 2);
    assert_eq!(
        lists_of(&engine),
        all_pairs_lists(&engine.setup().sim, &engine.buffers().position_at_build)
    );
    engine.advance(50).unwrap();
}

#[test]
fn rescaling_holds_t0_and_keeps_the_physical_clock() {
    // With rescaling, T returns to T0 at each check (to round-off) while the cumulative factor
    // records the cooling: physical T = T·exp(−2 ln F) must fall, and a run without rescaling from
    // the same state must reach the same physical T at the same physical time only approximately
    // (the contacts differ), so here: physical T strictly below T0 and the factor above 1.
    let mut engine = engine_f64(500, 0.1, 0.4, 8);
    engine.advance(3000).unwrap();
    assert!(
        (engine.temperature() - 1.0).abs() < 1e-12,
        "{}",
        engine.temperature()
    );
    assert!(engine.log_velocity_scale() > 0.0);
    assert!(engine.physical_temperature() < 0.99);
    assert!(engine.physical_time() > engine.steps() as f64 * engine.setup().dt);
    // Haff per cpp (a first look; the 2% comparison with edmd is a validation test): d ln T/d cpp
    // = −(1 − e²)/3 · (1 + 3a2/16) ≈ −0.28 at e = 0.4. Over ~3 cpp: within 20% (few collisions,
    // start from a Maxwellian, and ε = 0.05 is soft).
    let rate = -engine.physical_temperature().ln() / engine.cpp();
    assert!(engine.cpp() > 2.0, "{}", engine.cpp());
    assert!(
        (rate - 0.28).abs() < 0.056,
        "rate {rate} over {} cpp",
        engine.cpp()
    );
}

#[test]
fn advance_to_cpp_stops_within_one_check_of_the_target() {
    // One check block (10 steps) holds about N·ω_E·dt/2·10 = 0.5 collisions at N = 500,
    // φ = 0.1, ε = 0.05, S = 50, i.e. 0.002 cpp; allow 0.01.
    let mut engine = engine_f64(500, 0.1, 0.4, 31);
    let steps = engine.advance_to_cpp(1.0, 1_000_000).unwrap();
    assert!(
        steps > 0 && engine.cpp() >= 1.0 && engine.cpp() < 1.01,
        "{}",
        engine.cpp()
    );
    assert_eq!(engine.steps(), steps);
    // A step limit stops it early.
    let before = engine.steps();
    assert_eq!(engine.advance_to_cpp(100.0, 25).unwrap(), 25);
    assert_eq!(engine.steps(), before + 25);
}

#[test]
fn a_runaway_or_a_nan_stops_with_the_option_to_change() {
    // A spring so soft that spheres pass deep into each other: an overlap runaway naming
    // --softness. A time step beyond the Verlet stability limit (ω dt > 2): NaN or runaway.
    let state = initial_state(400, 0.2, 1.0, 4).unwrap();
    let soft = DemCpu::<f64>::new(
        &state,
        &DemConfig {
            softness: 5.0,
            ..Default::default()
        },
    );
    let err = soft.unwrap().advance(5000).unwrap_err();
    assert!(matches!(err, DemError::OverlapRunaway { .. }), "{err}");
    assert!(err.to_string().contains("--softness"));

    let law = SpringDashpot::nominal(0.4, 0.01);
    let mut unstable = DemCpu::<f64>::with_law(&state, law, 0.01, DEFAULT_SKIN).unwrap();
    let err = unstable.advance(20_000).unwrap_err();
    assert!(
        matches!(
            err,
            DemError::NonFinite { .. } | DemError::OverlapRunaway { .. }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("--steps-per-contact") || err.to_string().contains("--softness")
    );
}

#[test]
#[ignore = "measurement: skin timing table for BENCHMARKS.md, ~1 min"]
fn measure_time_per_step_against_skin() {
    // RAYON_NUM_THREADS=1 cargo test --release --no-default-features --test all \
    //   measure_time_per_step_against_skin -- --ignored --nocapture
    // N = 2096, e = 0.4, ε = 0.01, S = 50, rescaling on, f64 and f32. One engine per skin, warmed
    // up 300 steps, then 12 rounds of 300 steps each, the skins interleaved within a round so that
    // load from other processes on this shared machine hits all of them alike; the best round of
    // each is reported (the least disturbed), with the steps per rebuild over all rounds.
    // SOFTNESS=0.1 (env) repeats it at ten times the time step.
    let softness: f64 = std::env::var("SOFTNESS").map_or(0.01, |s| s.parse().unwrap());
    // None: the default, auto_skin.
    let skins = [
        Some(0.05),
        Some(0.1),
        Some(0.15),
        Some(0.2),
        Some(0.3),
        Some(0.4),
        Some(0.6),
        None,
    ];
    for phi in [0.05, 0.15] {
        let state = initial_state(2096, phi, 1.0, 1).unwrap();
        let config = |skin| DemConfig {
            skin,
            softness,
            ..Default::default()
        };
        let mut e64: Vec<DemCpu<f64>> = skins
            .iter()
            .map(|&s| DemCpu::new(&state, &config(s)).unwrap())
            .collect();
        let mut e32: Vec<DemCpu<f32>> = skins
            .iter()
            .map(|&s| DemCpu::new(&state, &config(s)).unwrap())
            .collect();
        let start: Vec<(u64, u64)> = e64
            .iter_mut()
            .map(|e| {
                e.advance(300).unwrap();
                (e.rebuilds(), e.steps())
            })
            .collect();
        for e in &mut e32 {
            e.advance(300).unwrap();
        }
        let mut best = vec![[f64::INFINITY; 2]; skins.len()];
        for _ in 0..12 {
            for k in 0..skins.len() {
                let t = std::time::Instant::now();
                e64[k].advance(300).unwrap();
                best[k][0] = best[k][0].min(t.elapsed().as_secs_f64() / 300.0);
                let t = std::time::Instant::now();
                e32[k].advance(300).unwrap();
                best[k][1] = best[k][1].min(t.elapsed().as_secs_f64() / 300.0);
            }
        }
        for k in 0..skins.len() {
            let skin = match skins[k] {
                Some(s) => format!("{s}"),
                None => format!("auto {:.3}", e64[k].setup().skin),
            };
            let per_rebuild = (e64[k].steps() - start[k].1) as f64
                / (e64[k].rebuilds() - start[k].0).max(1) as f64;
            println!(
                "| {phi} | {skin} | {:.1} | {:.1} | {per_rebuild:.0} | {:.2e} | {:.2e} |",
                best[k][0] * 1e6,
                best[k][1] * 1e6,
                2096.0 / best[k][0],
                2096.0 / best[k][1],
            );
        }
    }
}

#[test]
#[ignore = "measurement: throughput against N for BENCHMARKS.md, ~1 min"]
fn measure_throughput_against_n() {
    // RAYON_NUM_THREADS=1 cargo test --release --no-default-features --test all \
    //   measure_throughput_against_n -- --ignored --nocapture
    // f32, φ = 0.15, e = 0.4, ε = 0.01, S = 50, default skin: 1000 steps after 200.
    for n in [2096usize, 20_000, 200_000] {
        let state = initial_state(n, 0.15, 1.0, 1).unwrap();
        let mut e = DemCpu::<f32>::new(&state, &DemConfig::default()).unwrap();
        e.advance(200).unwrap();
        let t = std::time::Instant::now();
        e.advance(1000).unwrap();
        let dt = t.elapsed().as_secs_f64() / 1000.0;
        println!(
            "N = {n}: {:.1} us/step, {:.1} M particle-steps/s, skin {:.3}, rebuilds {}",
            dt * 1e6,
            n as f64 / dt / 1e6,
            e.setup().skin,
            e.rebuilds()
        );
    }
}

#[test]
fn the_spatial_sort_is_invisible_from_outside() {
    // The construction builds lists and so sorts the particles by cell; the state read back must
    // still be the input state, particle by particle (f64 holds it exactly), and the slots must
    // really have been permuted (or the test would prove nothing).
    let state = initial_state(500, 0.1, 1.0, 13).unwrap();
    let engine = DemCpu::<f64>::new(&state, &DemConfig::default()).unwrap();
    assert_eq!(engine.to_state(), state);
    let moved = engine
        .buffers()
        .particle_id
        .iter()
        .enumerate()
        .filter(|(slot, &id)| *slot != id as usize)
        .count();
    assert!(moved > 400, "{moved}");
}

/// Overlapping pairs (i < j, by particle id) of a state, by an all-pairs search.
fn overlapping_pairs(state: &ParticleState) -> std::collections::HashSet<(usize, usize)> {
    let mut pairs = std::collections::HashSet::new();
    for i in 0..state.n() {
        for j in (i + 1)..state.n() {
            if state.separation(i, j).length_squared() < 1.0 {
                pairs.insert((i, j));
            }
        }
    }
    pairs
}

#[test]
fn the_memoryless_collision_count_equals_the_pair_history_count_in_a_gas() {
    // Slow control: keep the set of overlapping pairs of the previous step and count pairs that
    // overlap now and did not then. The engine's memoryless test (previous separation from the
    // drift velocity) must give the same count. docs/model.md §4 also says that using the end-of-step
    // velocity instead misses 2–3% of contacts at S = 50 and 14–19% at S = 10; that variant is
    // computed here from the same states and its miss fraction checked against those ranges,
    // widened by the counting noise of 1–2 thousand collisions. Measured here (e = 0.4, φ = 0.2,
    // ε = 0.1): 12.7% of 2011 at S = 10, 2.5% of 1098 at S = 50; the memoryless count equals
    // the pair-history count exactly at both.
    for (s, steps, miss_range) in [(10.0, 1500, (0.10, 0.23)), (50.0, 4000, (0.01, 0.045))] {
        let state = initial_state(300, 0.2, 1.0, 17).unwrap();
        let config = DemConfig {
            softness: 0.1,
            steps_per_contact: s,
            ..Default::default()
        };
        let mut engine = DemCpu::<f64>::new(&state, &config).unwrap();
        let dt = engine.setup().dt;
        let mut previous = overlapping_pairs(&engine.to_state());
        let (mut exact, mut end_velocity) = (0u64, 0u64);
        let start = engine.collisions();
        for _ in 0..steps {
            engine.advance(1).unwrap();
            let now_state = engine.to_state();
            let now = overlapping_pairs(&now_state);
            for &(i, j) in &now {
                if !previous.contains(&(i, j)) {
                    exact += 1;
                }
                // x_{n−1} ≈ x_n − v_n·dt with v_n the end-of-step velocity.
                let back = now_state.separation(i, j)
                    - (now_state.velocities[i] - now_state.velocities[j]) * dt;
                if back.length_squared() >= 1.0 {
                    end_velocity += 1;
                }
            }
            previous = now;
        }
        let counted = engine.collisions() - start;
        assert!(exact > 500, "S = {s}: only {exact} collisions");
        assert_eq!(counted, exact, "S = {s}");
        let miss = 1.0 - end_velocity as f64 / exact as f64;
        assert!(
            miss > miss_range.0 && miss < miss_range.1,
            "S = {s}: end-of-step velocity misses {miss:.3} of {exact}"
        );
        println!("S = {s}: {exact} collisions, end-of-step velocity misses {miss:.3}");
    }
}

#[test]
fn f32_and_f64_engines_agree_over_a_short_horizon() {
    // Same state, same law (the f64 calibration, so that only the arithmetic differs), 50 steps
    // at ε = 0.05, S = 50, φ = 0.15, N = 500 (L = 14): 16 collisions. Particles that did not
    // collide only carry the f32 rounding of their velocity (measured median |Δv| = 3.4e-8).
    // Colliding ones differ by the f32 resolution of the overlap: positions near L = 14 carry
    // ulp ≈ 1e-6, against overlaps of ~5e-3, i.e. 2e-4 relative force noise per step (measured
    // max |Δv| = 7.2e-4 after one collision). This is f32's real limit, not a bug (the calibration
    // at the origin does not see it; issue 5 item 5 measures it per contact). Bounds: median
    // 1e-7, max 5e-3, equal collision counts. A kernel that differs between the precisions (a
    // missing cast, a wrong f32 constant) is off by ≫ 1e-2 in every contact.
    let state = initial_state(500, 0.15, 1.0, 23).unwrap();
    let c = calibrate::<f64>(0.4, 0.05 / 3.06, 50.0).unwrap();
    let mut e64 = DemCpu::<f64>::with_law(&state, c.law(), c.dt, 0.1).unwrap();
    let mut e32 = DemCpu::<f32>::with_law(&state, c.law(), c.dt, 0.1).unwrap();
    e64.advance(50).unwrap();
    e32.advance(50).unwrap();
    assert!(e64.collisions() > 5, "{}", e64.collisions());
    assert_eq!(e64.collisions(), e32.collisions());
    let (a, b) = (e64.to_state(), e32.to_state());
    let mut dv: Vec<f64> = a
        .velocities
        .iter()
        .zip(&b.velocities)
        .map(|(p, q)| (*p - *q).length())
        .collect();
    dv.sort_by(f64::total_cmp);
    let (median, max) = (dv[dv.len() / 2], dv[dv.len() - 1]);
    assert!(median < 1e-7 && max < 5e-3, "median {median}, max {max}");
    let dx = a
        .positions
        .iter()
        .zip(&b.positions)
        .map(|(p, q)| granhcs_gpu::state::minimum_image(*p - *q, a.box_length).length())
        .fold(0.0f64, f64::max);
    assert!(dx < 1e-4, "dx {dx}");
}

#[test]
#[ignore = "measurement: f32 restitution away from the origin (issue 5 item 5), ~1 s"]
fn measure_f32_restitution_away_from_the_origin() {
    // cargo test --release --no-default-features --test all \
    //   measure_f32_restitution_away_from_the_origin -- --ignored --nocapture
    // The calibration runs its collisions at the origin, where f32 resolves overlaps finely. In a
    // box, coordinates near L carry ulp(L) ≈ 6e-8·L of rounding against overlaps of ~5e-3 at
    // ε = 0.05 (t_c = 0.0163), S = 50, e = 0.4. Measured 2026-12-14 (2048 phases, oblique):
    // L = 0: 0.400007 [0.3928, 0.4081]; 14: 0.399701 [0.3923, 0.4087]; 50: 0.400313
    // [0.3916, 0.4109]; 200: 0.401745 [0.3852, 0.4124]. The per-collision noise over 2048 phases
    // leaves σ ≈ 1e-4 on the mean, so at L = 200 the f32 bias (+1.7e-3) is real: f32 cannot hold
    // the 1e-4 target there, which is what item 5 asks the engine to warn about.
    let c = calibrate::<f32>(0.4, 0.0163, 50.0).unwrap();
    for l in [0.0, 14.0, 50.0, 200.0] {
        let (mut mean, mut lo, mut hi) = (0.0, f64::INFINITY, 0.0f64);
        let phases = 2048;
        for j in 0..phases {
            let phase = (j as f64 + 0.5) / phases as f64;
            let center = [l * 0.93, l * 0.71, l * 0.87];
            let o = calibrated_collision::<f32>(&c, [0.3, 0.5, 0.8], phase, center);
            mean += o.restitution / phases as f64;
            lo = lo.min(o.restitution);
            hi = hi.max(o.restitution);
        }
        println!("L = {l}: f32 phase mean {mean:.6} [{lo:.4}, {hi:.4}]");
    }
}

/// Steps through the slow path: [`DemCpu::step`] (kick_drift, max displacement, rebuild,
/// contact_forces, kick: one kernel at a time) with [`DemCpu::check`] where `advance` checks.
fn advance_kernel_by_kernel<R: Real>(engine: &mut DemCpu<R>, steps: u64, check_every: u64) {
    for s in 1..=steps {
        engine.step();
        if s % check_every == 0 || s == steps {
            engine.check().unwrap();
        }
    }
}

#[test]
fn the_fused_step_equals_the_kernel_by_kernel_step_bit_for_bit() {
    // advance runs force_kick_drift (one pass: forces, the closing half kick, the next step's
    // half kick and drift) between checks; step runs the unfused kernels. The fused pass does
    // the same operations in the same order, so the two must agree exactly: positions,
    // velocities, forces, counters, rebuild decisions, the rescaling and the physical clock.
    // On an x86-64 CPU with AVX2 the fused pass runs its AVX2 build and the unfused kernels the
    // baseline one, so this is also the test that the two instruction sets agree bit for bit.
    // Soft and coarse (ε = 0.1, S = 20) so that 250 steps hold several rebuilds and contacts;
    // blocks of 7 and a tail of 250 mod 7 cover check steps at block ends and at the end.
    fn compare<R: Real>(phi: f64) {
        let state = initial_state(500, phi, 1.0, 33).unwrap();
        let config = DemConfig {
            softness: 0.1,
            steps_per_contact: 20.0,
            check_every: 7,
            ..Default::default()
        };
        let mut fused = DemCpu::<R>::new(&state, &config).unwrap();
        let mut slow = DemCpu::<R>::new(&state, &config).unwrap();
        fused.advance(130).unwrap();
        fused.advance(120).unwrap();
        advance_kernel_by_kernel(&mut slow, 130, 7);
        advance_kernel_by_kernel(&mut slow, 120, 7);
        assert!(
            fused.rebuilds() > 3,
            "{}: {} rebuilds",
            R::NAME,
            fused.rebuilds()
        );
        assert!(
            fused.collisions() > 50,
            "{}: {}",
            R::NAME,
            fused.collisions()
        );
        assert_eq!(fused.rebuilds(), slow.rebuilds());
        assert_eq!(fused.steps(), slow.steps());
        let (a, b) = (fused.buffers(), slow.buffers());
        assert!(a.positions == b.positions, "{}: positions", R::NAME);
        assert!(a.velocities == b.velocities, "{}: velocities", R::NAME);
        assert!(a.forces == b.forces, "{}: forces", R::NAME);
        assert_eq!(a.contacts, b.contacts);
        assert_eq!(a.collisions, b.collisions);
        assert_eq!(a.particle_id, b.particle_id);
        assert_eq!(fused.physical_time(), slow.physical_time());
        assert_eq!(fused.log_velocity_scale(), slow.log_velocity_scale());
        assert_eq!(fused.last_reduction(), slow.last_reduction());
    }
    for phi in [0.05, 0.25] {
        compare::<f64>(phi);
        compare::<f32>(phi);
    }
}

#[test]
fn the_build_is_the_same_in_avx2_and_baseline() {
    // neighbour_build (the GPU's mirror) and half_stencil_build (the engine's) test their
    // candidates four at a time in AVX2 (f64, on x86-64 CPUs that have it) and one by one
    // otherwise, with the same arithmetic in the same order: each build's lists must be equal
    // exactly, order included, since the pass sums forces in list order; and the two builds
    // must find the same pairs. A dense gas, where
    // many candidates are partners, and a 2-cell box whose 15-particle stencil runs take the
    // build's fallback (tested in pieces), in both precisions.
    fn compare<R: Real>(n: usize, phi: f64, skin: Option<f64>) {
        let state = initial_state(n, phi, 1.0, 3).unwrap();
        let config = DemConfig {
            softness: 0.1,
            steps_per_contact: 20.0,
            skin,
            ..Default::default()
        };
        let mut engine = DemCpu::<R>::new(&state, &config).unwrap();
        engine.advance(50).unwrap();
        let (grid, sim) = (engine.setup().grid, engine.setup().sim);
        let cap = grid.max_neighbours as usize;
        let build = |simd: Simd, half: bool| {
            let mut b = engine.buffers().clone();
            let which = if half {
                ListBuild::HalfStencil
            } else {
                ListBuild::Mirror
            };
            b.build_lists(&grid, &sim, simd, which);
            let lists: Vec<Vec<u32>> = (0..n)
                .map(|i| {
                    let count = (b.neighbour_count[i] as usize).min(cap);
                    b.neighbours[i * cap..i * cap + count].to_vec()
                })
                .collect();
            (b.neighbour_count, lists)
        };
        for half in [false, true] {
            let (fast, slow) = (build(Simd::detect(), half), build(Simd::Baseline, half));
            let what = format!("{} n = {n}, half stencil {half}", R::NAME);
            assert_eq!(fast.0, slow.0, "{what}: counts");
            assert_eq!(fast.1, slow.1, "{what}: lists");
            let entries: u32 = fast.0.iter().sum();
            assert!(entries as usize > n, "{what}: {entries} entries");
        }
        // The engine's half-stencil build finds the mirror's pairs, in another order.
        let sorted = |mut lists: Vec<Vec<u32>>| {
            lists.iter_mut().for_each(|l| l.sort_unstable());
            lists
        };
        let (full, half) = (build(Simd::detect(), false), build(Simd::detect(), true));
        assert_eq!(
            full.0,
            half.0,
            "{} n = {n}: counts of the two builds",
            R::NAME
        );
        assert_eq!(
            sorted(full.1),
            sorted(half.1),
            "{} n = {n}: the two builds",
            R::NAME
        );
    }
    if Simd::detect() == Simd::Baseline {
        println!("no AVX2 on this CPU: both builds take the scalar test");
    }
    for (n, phi, skin) in [
        (500, 0.25, None),
        (60, 0.3, Some(0.9)),
        (64, 0.3, Some(0.4)),
    ] {
        compare::<f64>(n, phi, skin);
        compare::<f32>(n, phi, skin);
    }
}

#[test]
fn the_fused_pass_is_the_same_in_avx2_and_baseline() {
    // force_kick_drift's body is compiled twice, for the target's baseline and, on x86-64, for
    // AVX2, and the engine picks one at run time. Both run the same IEEE operations in the same
    // order (Rust does not contract into FMAs), so every output must be equal exactly: both
    // variants of the pass, f32 and f64, on a dense soft gas where many listed pairs overlap.
    // On a CPU without AVX2 both runs take the baseline, and the test says so.
    fn compare<R: Real>() {
        let state = initial_state(500, 0.25, 1.0, 7).unwrap();
        let config = DemConfig {
            softness: 0.1,
            steps_per_contact: 20.0,
            ..Default::default()
        };
        let mut engine = DemCpu::<R>::new(&state, &config).unwrap();
        engine.advance(77).unwrap();
        let (grid, sim) = (engine.setup().grid, engine.setup().sim);
        for then in [Then::KickDrift, Then::Stop] {
            let run = |simd: Simd| {
                let mut copy = engine.buffers().clone();
                copy.packed_step(&grid, &sim, then, simd);
                copy
            };
            let (fast, slow) = (run(Simd::detect()), run(Simd::Baseline));
            let what = format!("{} {then:?}", R::NAME);
            assert!(
                fast.back.velocities == slow.back.velocities,
                "{what}: velocities"
            );
            assert!(fast.forces == slow.forces, "{what}: forces");
            assert_eq!(fast.contacts, slow.contacts, "{what}");
            assert_eq!(fast.collisions, slow.collisions, "{what}");
            assert!(fast.max_overlap == slow.max_overlap, "{what}: overlaps");
            match then {
                Then::KickDrift => {
                    assert!(
                        fast.back.positions == slow.back.positions,
                        "{what}: positions"
                    );
                    assert!(
                        fast.displacement_partials == slow.displacement_partials,
                        "{what}: speeds"
                    );
                }
                Then::Stop => {
                    assert!(fast.partials == slow.partials, "{what}: reductions");
                    // The contact path must have run: overlapping pairs at this density.
                    let overlapping: u32 = fast.contacts.iter().sum();
                    assert!(overlapping > 20, "{what}: {overlapping} contacts");
                }
            }
        }
    }
    if Simd::detect() == Simd::Baseline {
        println!("no AVX2 on this CPU: both runs take the baseline build");
    }
    compare::<f64>();
    compare::<f32>();
}
