//! The event-driven engine against its all-pairs reference, exact invariants, round-off rules,
//! inelastic collapse and the TC model; the queue contract for every queue.

use glam::DVec3;
use granhcs_gpu::edmd::event::QueueEntry;
use granhcs_gpu::edmd::{
    CalendarQueue, Edmd, EdmdConfig, EdmdError, EventQueue, HeapQueue, ReferenceEdmd,
    ReferenceQueue, RunEnd, Step,
};
use granhcs_gpu::state::{initial_state, ParticleState};
use rand::{Rng, SeedableRng};

fn config(e: f64) -> EdmdConfig {
    EdmdConfig {
        restitution: e,
        ..EdmdConfig::elastic()
    }
}

/// Collision pairs of the fast engine, in order.
fn fast_pairs<Q: EventQueue>(state: &ParticleState, e: f64, q: Q, count: usize) -> Vec<(u32, u32)> {
    let mut sim = Edmd::new(state, config(e), q).unwrap();
    let mut pairs = Vec::with_capacity(count);
    sim.run_collisions(count as u64, |c| pairs.push(c.pair));
    pairs
}

/// The next `count` collision pairs of the all-pairs reference.
fn reference_pairs(reference: &mut ReferenceEdmd, count: usize) -> Vec<(u32, u32)> {
    (0..count)
        .map(|_| {
            let (a, b) = reference.step().unwrap();
            (a as u32, b as u32)
        })
        .collect()
}

#[test]
fn the_fast_engine_collides_the_same_pairs_as_the_all_pairs_reference() {
    // N = 4000 at phi = 0.05 (L = 34.7, 34 cells per side), 10⁴ collisions ≈ 5 cpp, inelastic so
    // that the velocity update matters; both queues. Chaos parts two exact trajectories after some
    // tens of cpp; over 5 cpp round-off differences stay ~1e-12 relative, far below the spacing
    // between consecutive events, so the sequences must agree exactly.
    let state = initial_state(4000, 0.05, 1.0, 2024).unwrap();
    let count = 10_000;
    let mut reference = ReferenceEdmd::new(&state, 0.8).unwrap();
    let expected = reference_pairs(&mut reference, count);
    for (name, got) in [
        ("heap", fast_pairs(&state, 0.8, HeapQueue::new(), count)),
        (
            "calendar",
            fast_pairs(&state, 0.8, CalendarQueue::new(), count),
        ),
    ] {
        let first_difference = expected.iter().zip(&got).position(|(a, b)| a != b);
        assert_eq!(got.len(), count, "{name}");
        assert_eq!(first_difference, None, "{name}: first differing collision");
    }
}

#[test]
fn energy_and_momentum_are_conserved_to_round_off_at_e_1() {
    // 2·10⁵ collisions (100 cpp) at N = 4000: each collision changes the energy by a few ulps,
    // a random walk of ~√(2·10⁵)·1e-16 ≈ 5e-14 relative; 1e-11 leaves room yet catches any
    // systematic loss (a wrong normal or an inelastic update loses ~1e-3 per collision).
    let state = initial_state(4000, 0.1, 1.0, 5).unwrap();
    let e0 = state.kinetic_energy();
    let mut sim = Edmd::new(&state, config(1.0), CalendarQueue::new()).unwrap();
    assert_eq!(sim.run_collisions(200_000, |_| {}), RunEnd::Reached);
    let s = sim.state();
    assert!(
        ((s.kinetic_energy() - e0) / e0).abs() < 1e-11,
        "dE/E = {}",
        (s.kinetic_energy() - e0) / e0
    );
    assert!(
        s.total_momentum().length() < 1e-9,
        "P = {}",
        s.total_momentum()
    );
    assert!(
        s.min_pair_distance_all_pairs() > 1.0 - 1e-9,
        "overlap after 10⁵ collisions"
    );
}

#[test]
fn inelastic_collisions_lose_exactly_the_energy_the_rule_says() {
    // Sum of (1 − e²)/4 (v12·n)² over the collisions = the kinetic energy lost, to round-off.
    let state = initial_state(1000, 0.05, 1.0, 9).unwrap();
    let e0 = state.kinetic_energy();
    let mut sim = Edmd::new(&state, config(0.6), HeapQueue::new()).unwrap();
    let mut lost = 0.0;
    sim.run_collisions(20_000, |c| {
        lost += 0.25 * (1.0 - c.restitution.powi(2)) * c.approach.powi(2)
    });
    let e1 = sim.kinetic_energy();
    assert!(lost > 0.1 * e0, "too little loss to test: {lost}");
    assert!(
        ((e0 - e1) - lost).abs() < 1e-10 * e0,
        "lost {} vs {}",
        e0 - e1,
        lost
    );
}

/// Three spheres on the x axis of a large box: sphere 0 moving at +1 towards spheres 1 and 2 at
/// rest, `gap` apart; sphere 0 reaches sphere 1 at t = 3. Steps until t > 6 (the burst of
/// collisions is over) or collapse; returns (collisions, collapsed).
fn three_on_a_line(e: f64, tc: Option<f64>, gap: f64) -> (u64, bool) {
    let y = 10.0;
    let state = ParticleState {
        box_length: 20.0,
        positions: vec![
            DVec3::new(4.0, y, y),
            DVec3::new(8.0, y, y),
            DVec3::new(9.0 + gap, y, y),
        ],
        velocities: vec![DVec3::X, DVec3::ZERO, DVec3::ZERO],
    };
    let mut sim = Edmd::new(
        &state,
        EdmdConfig {
            restitution: e,
            tc,
            ..EdmdConfig::elastic()
        },
        HeapQueue::new(),
    )
    .unwrap();
    while sim.time() <= 6.0 && sim.collapsed().is_none() {
        assert_ne!(sim.step(), Step::Idle);
        assert!(
            sim.collisions() < 1_000_000,
            "runaway at t = {}",
            sim.time()
        );
    }
    (sim.collisions(), sim.collapsed().is_some())
}

#[test]
fn three_spheres_on_a_line_collapse_below_7_minus_4_sqrt_3_and_not_above() {
    // McNamara & Young, Phys. Fluids A 4, 496 (1992): three inelastic rods collide infinitely
    // often in finite time iff e < 7 − 4√3 ≈ 0.0718. At e = 0.05 the engine must report
    // collapse; at e = 0.1 (and 0.08, just above the threshold) the burst ends after finitely many
    // collisions and the spheres fly apart.
    // Two starts: spheres 1 and 2 touching (the burst happens at one instant) and 0.3 apart (the
    // collision intervals shrink geometrically towards a finite collapse time).
    for gap in [0.0, 0.3] {
        let (n, collapsed) = three_on_a_line(0.05, None, gap);
        assert!(
            collapsed,
            "gap {gap}, e = 0.05: no collapse after {n} collisions"
        );
        assert!(n < 1000, "collapse took {n} collisions to detect");
        for e in [0.1, 0.08] {
            let (n, collapsed) = three_on_a_line(e, None, gap);
            assert!(
                !collapsed && n < 1000,
                "gap {gap}, e = {e}: {n} collisions, collapsed {collapsed}"
            );
        }
        // The TC model (Luding & McNamara 1998) makes the rapid collisions elastic: no collapse.
        let (n, collapsed) = three_on_a_line(0.05, Some(1e-4), gap);
        assert!(
            !collapsed && n < 100,
            "gap {gap}, TC: {n} collisions, collapsed {collapsed}"
        );
    }
}

fn two_spheres(distance: f64, closing_speed: f64) -> ParticleState {
    ParticleState {
        box_length: 10.0,
        positions: vec![
            DVec3::new(5.0, 5.0, 5.0),
            DVec3::new(5.0 + distance, 5.0, 5.0),
        ],
        velocities: vec![
            DVec3::new(0.5 * closing_speed, 0.0, 0.0),
            DVec3::new(-0.5 * closing_speed, 0.0, 0.0),
        ],
    }
}

#[test]
fn an_approaching_pair_found_overlapping_collides_at_once() {
    // A round-off overlap (distance 1 − 1e-12) with the pair closing: collide at t = 0.
    let mut sim = Edmd::new(
        &two_spheres(1.0 - 1e-12, 1.0),
        config(0.5),
        HeapQueue::new(),
    )
    .unwrap();
    match sim.step() {
        Step::Collision(c) => {
            assert_eq!(c.time, 0.0);
            assert_eq!(c.pair, (0, 1));
        }
        other => panic!("expected a collision at once, got {other:?}"),
    }
}

#[test]
fn a_separating_pair_never_recollides_even_when_overlapping() {
    // Overlapping by round-off but separating, and then a collided pair (which separates): in
    // the periodic box of side 10 they meet again only through an image, after travelling ~8.
    for state in [two_spheres(1.0 - 1e-12, -1.0), two_spheres(3.0, 1.0)] {
        let mut sim = Edmd::new(&state, config(0.9), HeapQueue::new()).unwrap();
        // Collisions before t = 6 only: the next event after one at t < 6 may be the image
        // meeting at t = 8 (with 2 spheres the grid has 3 cells of 3.3 d per side, and its
        // crossings can be over 2 time units apart).
        let mut times = Vec::new();
        while sim.time() < 6.0 {
            if let Step::Collision(c) = sim.step() {
                if c.time < 6.0 {
                    times.push(c.time);
                }
            }
        }
        assert!(times.len() <= 1, "re-collided at {times:?}");
        if let Some(t) = times.first() {
            assert!((t - 2.0).abs() < 1e-12, "first contact at {t}");
        }
    }
}

#[test]
fn boxes_below_three_diameters_and_overlapping_starts_are_refused_with_a_reason() {
    // N = 2 at phi = 0.05 gives L = 2.76: fewer than 3 cells of side 1.
    let small = initial_state(2, 0.05, 1.0, 1).unwrap();
    let err = Edmd::new(&small, config(1.0), HeapQueue::new()).unwrap_err();
    assert!(matches!(err, EdmdError::BoxTooSmall { .. }));
    assert!(err.to_string().contains("--n"), "{err}");
    // N = 2 at phi = 0.001 (L = 10.2) runs.
    let dilute = initial_state(2, 0.001, 1.0, 1).unwrap();
    let mut sim = Edmd::new(&dilute, config(1.0), HeapQueue::new()).unwrap();
    assert_eq!(sim.run_collisions(10, |_| {}), RunEnd::Reached);
    let err = Edmd::new(&two_spheres(0.5, 0.0), config(1.0), HeapQueue::new()).unwrap_err();
    assert!(
        matches!(err, EdmdError::Overlap { i: 0, j: 1, .. }),
        "{err}"
    );
}

#[test]
fn a_dense_fcc_start_at_phi_045_melts_without_overlaps() {
    // phi = 0.45 starts from the fcc lattice (random placement jams near 0.38); 10 cpp of elastic
    // melt must keep every pair apart.
    let state = initial_state(2048, 0.45, 1.0, 3).unwrap();
    let mut sim = Edmd::new(&state, config(1.0), CalendarQueue::new()).unwrap();
    assert_eq!(sim.run_collisions(10 * 1024, |_| {}), RunEnd::Reached);
    let s = sim.state();
    assert!(s.min_pair_distance_all_pairs() > 1.0 - 1e-9);
    assert!((s.temperature() - 1.0).abs() < 1e-10);
}

/// The queue contract (STYLE principle 8): random pushes (a push supersedes the particle's earlier
/// entries, as in the engine), removals and pops, never earlier than the last popped time; the
/// valid entries popped (latest stamp of their particle) must come in the same order as from the
/// reference list.
fn check_event_queue<Q: EventQueue>(mut q: Q) {
    let mut reference = ReferenceQueue::new();
    let mut rng = rand::rngs::StdRng::seed_from_u64(77);
    let particles = 500;
    q.reset(0.0, 1.0, particles);
    reference.reset(0.0, 1.0, particles);
    let mut latest = vec![u32::MAX; particles];
    let mut now = 0.0;
    // A superseding queue (the calendar) pops only latest entries and keeps no stamps.
    let pop_valid = |q: &mut dyn EventQueue, latest: &[u32]| loop {
        match q.pop() {
            None => return None,
            Some(e) if q.supersedes() || e.stamp == latest[e.particle as usize] => return Some(e),
            Some(_) => continue,
        }
    };
    let mut popped = 0;
    let mut stamp = 0u32;
    for step in 0..200_000u32 {
        let pushes = if step < 500 {
            1
        } else {
            rng.random_range(0..3)
        };
        for _ in 0..pushes {
            // Mostly near-future events, some far beyond the calendar, some exact ties; the
            // time scale grows 10⁵-fold over the run (a gas cooling without rescaling), which
            // makes the calendar re-size its buckets.
            let spread = 10f64.powf(step as f64 / 40_000.0);
            let dt = spread
                * match rng.random_range(0..10) {
                    0 => 1e3 * rng.random::<f64>(),
                    1 => 0.0,
                    _ => rng.random::<f64>().powi(3) * 2.0,
                };
            stamp += 1;
            let e = QueueEntry {
                time: now + dt,
                particle: rng.random_range(0..particles as u32),
                stamp,
            };
            latest[e.particle as usize] = stamp;
            q.push(e);
            reference.push(e);
        }
        // Now and then a particle's next event goes to no finite time: its entry is forgotten
        // (the engine's `remove`; the reference list keeps it, stale by its stamp).
        if step % 97 == 0 {
            let p = rng.random_range(0..particles as u32);
            q.remove(p);
            reference.remove(p);
            latest[p as usize] = u32::MAX - 1;
        }
        let (a, b) = (
            pop_valid(&mut q, &latest),
            pop_valid(&mut reference, &latest),
        );
        assert_eq!(
            a.map(|e| e.key()),
            b.map(|e| e.key()),
            "{} at step {step}",
            q.name()
        );
        if let Some(e) = a {
            now = e.time;
            latest[e.particle as usize] = u32::MAX - 1;
            popped += 1;
        }
    }
    assert!(popped > 100_000, "{popped} valid pops");
    // Given back (`release`), the queue is empty and, reset, works again from the last time.
    q.release();
    assert!(
        q.is_empty() && q.pop().is_none(),
        "{} after release",
        q.name()
    );
    q.reset(now, 1.0, particles);
    for (k, dt) in [3.0, 1.0, 2.0].into_iter().enumerate() {
        q.push(QueueEntry {
            time: now + dt,
            particle: k as u32,
            stamp: 0,
        });
    }
    let order: Vec<u32> = std::iter::from_fn(|| q.pop()).map(|e| e.particle).collect();
    assert_eq!(order, [1, 2, 0], "{} after release and reset", q.name());
}

#[test]
fn the_in_place_permutation_is_the_gather() {
    // The renumbering at each rescale reorders the engine's arrays in place; the control is the
    // plain gather v'[k] = v[order[k]], on random permutations (long cycles, fixed points, the
    // identity, one element).
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let mut seen = Vec::new();
    for n in [0usize, 1, 2, 63, 64, 65, 1000] {
        for round in 0..4 {
            let mut order: Vec<u32> = (0..n as u32).collect();
            if round > 0 {
                for k in (1..n).rev() {
                    order.swap(k, rng.random_range(0..=k));
                }
            }
            let v: Vec<(u64, u8)> = (0..n).map(|k| (rng.random::<u64>(), k as u8)).collect();
            let gathered: Vec<(u64, u8)> = order.iter().map(|&o| v[o as usize]).collect();
            let mut w = v.clone();
            granhcs_gpu::edmd::sim::permute_in_place(&mut w, &order, &mut seen);
            assert_eq!(w, gathered, "n {n} round {round}");
        }
    }
}

#[test]
fn every_queue_pops_in_the_order_of_the_reference_list() {
    check_event_queue(HeapQueue::new());
    check_event_queue(CalendarQueue::new());
}

#[test]
fn rescaling_velocities_does_not_change_the_sequence_of_collisions() {
    // docs/model.md §1: for hard spheres a common velocity factor only relabels time. Same seed, one run
    // rescaled every 50 collisions (to T0, and by arbitrary factors 3 and 0.2), one not: the
    // same pairs over the first cpp (1000 collisions at N = 2000) and after it (3 cpp in all).
    let state = initial_state(2000, 0.05, 1.0, 8).unwrap();
    let plain = fast_pairs(&state, 0.4, CalendarQueue::new(), 3000);
    for factors in [None, Some([3.0, 0.2])] {
        let mut sim = Edmd::new(&state, config(0.4), CalendarQueue::new()).unwrap();
        let mut pairs = Vec::new();
        let mut k = 0;
        while pairs.len() < 3000 {
            sim.run_collisions(sim.collisions() + 50, |c| pairs.push(c.pair));
            let f = match factors {
                None => (1.0 / sim.temperature()).sqrt(),
                Some(f) => f[k % 2],
            };
            sim.scale_velocities(f);
            k += 1;
        }
        let first_difference = plain.iter().zip(&pairs).position(|(a, b)| a != b);
        assert_eq!(first_difference, None, "factors {factors:?}");
    }
}

/// Every collision of `sim` over `rounds` rounds of `every` collisions, as bits, with a sample's
/// state read after each round (and the engine parked first where `park`), every third round
/// followed by a rescale to T = 1; and the final state's bits.
fn sampled_run<Q: EventQueue>(
    mut sim: Edmd<Q>,
    park: bool,
    rounds: u64,
    every: u64,
) -> (Vec<[u64; 7]>, u64, Vec<u64>) {
    let mut seen = Vec::new();
    let mut record = |c: &granhcs_gpu::edmd::event::Collision| {
        let n = c.normal.to_array().map(f64::to_bits);
        let (a, b) = (u64::from(c.pair.0), u64::from(c.pair.1));
        seen.push([
            c.time.to_bits(),
            a << 32 | b,
            c.approach.to_bits(),
            n[0],
            n[1],
            n[2],
            c.restitution.to_bits(),
        ]);
    };
    for k in 0..rounds {
        sim.run_collisions(sim.collisions() + every, &mut record);
        if park {
            sim.park();
        }
        let _ = sim.state();
        if k % 3 == 2 {
            let f = (1.0 / sim.temperature()).sqrt();
            sim.scale_velocities(f);
        }
    }
    let end = sim.state();
    let bits = (end.positions.iter().chain(&end.velocities))
        .flat_map(|v| v.to_array().map(f64::to_bits))
        .collect();
    (seen, sim.events(), bits)
}

#[test]
fn a_parked_engine_runs_the_same_events_as_one_never_parked() {
    // `Edmd::park` (issue 25's memory) gives up the cell heads and the queue while a sample's
    // state is out; they are rebuilt before the next event. Exact by construction: the same
    // collisions bit for bit (times, pairs, normals, the restitution the TC model applied),
    // the same events and the same final state as the engine never parked, with samples after
    // every round, rescales after some of them (a rescale of a parked engine) and each queue.
    // N = 2000 at φ = 0.05 (cells of one diameter, mostly crossings) and 0.3, e = 0.4 with TC.
    for (phi, seed) in [(0.05, 3), (0.3, 4)] {
        let state = initial_state(2000, phi, 1.0, seed).unwrap();
        let cfg = EdmdConfig {
            tc: Some(1e-4),
            ..config(0.4)
        };
        let calendar = |park| {
            let sim = Edmd::new(&state, cfg, CalendarQueue::new()).unwrap();
            sampled_run(sim, park, 12, 700)
        };
        let heap = |park| {
            let sim = Edmd::new(&state, cfg, HeapQueue::new()).unwrap();
            sampled_run(sim, park, 12, 700)
        };
        for (name, (kept, parked)) in [
            ("calendar", (calendar(false), calendar(true))),
            ("heap", (heap(false), heap(true))),
        ] {
            assert_eq!(kept.0.len(), 12 * 700, "{name}, φ = {phi}");
            let first = kept.0.iter().zip(&parked.0).position(|(a, b)| a != b);
            assert_eq!(first, None, "{name}, φ = {phi}: first differing collision");
            assert_eq!(
                (kept.1, &kept.2),
                (parked.1, &parked.2),
                "{name}, φ = {phi}"
            );
        }
    }
}

#[test]
fn renumbering_at_every_kth_rescale_runs_the_events_of_renumbering_at_every_one() {
    // `EdmdConfig::renumber_every` (issue 25): the renumbering in cell order only moves the
    // particles in memory, and the sums that set each rescale (the mean velocity removed, the
    // temperature) run in the cell order of the last rescale whether it renumbered or not, so
    // where no two events tie to the last bit (the queue breaks a tie by slot index, the one
    // thing left that sees the numbering; these runs have none: checked by this test passing)
    // the collisions must be those of renumbering at every rescale bit for bit (times, pairs,
    // normals, restitutions), with the same events and final state: 18 rounds of 400 collisions
    // at N = 2000, a rescale after every third (6 rescales), renumbering at every 2nd, 4th and
    // only the first; φ = 0.05 and 0.3, e = 0.4 with TC, both queues. The collapse particle
    // and the lists' renumbering are covered by the same runs' state (no collapse here).
    // Were the sums in the slots' order instead, the rescale factor would differ in its last
    // bit after the first skipped renumbering and every later collision with it.
    for (phi, seed) in [(0.05, 13), (0.3, 14)] {
        let state = initial_state(2000, phi, 1.0, seed).unwrap();
        let run = |every: u32, calendar: bool| {
            let cfg = EdmdConfig {
                tc: Some(1e-4),
                renumber_every: std::num::NonZeroU32::new(every).unwrap(),
                ..config(0.4)
            };
            if calendar {
                sampled_run(
                    Edmd::new(&state, cfg, CalendarQueue::new()).unwrap(),
                    false,
                    18,
                    400,
                )
            } else {
                sampled_run(
                    Edmd::new(&state, cfg, HeapQueue::new()).unwrap(),
                    false,
                    18,
                    400,
                )
            }
        };
        for calendar in [true, false] {
            let control = run(1, calendar);
            assert_eq!(control.0.len(), 18 * 400);
            for every in [2, 4, 1000] {
                let got = run(every, calendar);
                let first = control.0.iter().zip(&got.0).position(|(a, b)| a != b);
                let at =
                    format!("φ = {phi}, renumbering every {every} rescales, calendar {calendar}");
                assert_eq!(first, None, "{at}: first differing collision");
                assert_eq!((control.1, &control.2), (got.1, &got.2), "{at}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Physics validations. Each states the expected value, its source and why the tolerance is what
// it is. Long ones are ignored by default; TESTING.md has the command and their last results.

use granhcs_gpu::engine::edmd::run_edmd;
use granhcs_gpu::protocol::{log_temperature_slope, mean_a2, Observer, RunRecord, Scene};

use granhcs_gpu::theory::chi::{a2 as a2_sonine, chi as chi_cs};
use granhcs_gpu::theory::haff::haff_rate as haff_rate_sonine;

fn protocol_run(e: f64, phi: f64, n: usize, cpp: f64, sample_every: f64, seed: u64) -> RunRecord {
    let scene = Scene {
        e,
        phi,
        n: Some(n),
        cpp,
        sample_every,
        seed,
        spectra: false,
        ..Scene::default()
    }
    .resolve()
    .unwrap();
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    run_edmd(&scene, None, &mut observers, &mut |_| {})
        .unwrap()
        .0
}

#[test]
fn the_elastic_collision_frequency_is_enskog_with_carnahan_starling_chi() {
    // In equilibrium the collision frequency per particle is exactly ω = 4√π n d² g(d) √(T/m)
    // (Chapman & Cowling; g(d) the contact value), and Carnahan–Starling gives g(d) within
    // 0.5% up to φ = 0.3 (Kolafa, Labík & Malijevský, PCCP 6, 2335 (2004), Table 4). Measured
    // over 40 cpp of N = 2000 after the melt: ~4·10⁴ collisions, a Poisson-like error of 0.5%.
    // Tolerance 2% (the issue's).
    for phi in [0.05, 0.15, 0.25] {
        let r = protocol_run(1.0, phi, 2000, 40.0, 40.0, 4);
        let n_density = 6.0 * phi / std::f64::consts::PI;
        let omega_enskog = 4.0 * std::f64::consts::PI.sqrt() * n_density * chi_cs(phi);
        let omega = r.cpp_reached / r.time;
        let rel = omega / omega_enskog - 1.0;
        assert!(
            rel.abs() < 0.02,
            "phi = {phi}: omega = {omega}, Enskog {omega_enskog} ({rel:+.4})"
        );
    }
}

#[test]
fn energy_and_momentum_are_conserved_over_a_million_elastic_collisions() {
    // 10⁶ collisions at N = 2000, phi = 0.15: a random walk of round-off, ~√10⁶·1e-16 = 1e-13
    // relative; 1e-10 catches any systematic error (one wrong collision loses ~1e-4).
    let state = initial_state(2000, 0.15, 1.0, 12).unwrap();
    let e0 = state.kinetic_energy();
    let mut sim = Edmd::new(&state, config(1.0), CalendarQueue::new()).unwrap();
    assert_eq!(sim.run_collisions(1_000_000, |_| {}), RunEnd::Reached);
    let rel = (sim.kinetic_energy() - e0) / e0;
    assert!(rel.abs() < 1e-10, "dE/E = {rel}");
    assert!(sim.momentum().length() < 1e-9, "P = {}", sim.momentum());
}

/// Cooling rate −d ln T/d cpp fitted over cpp 20–cpp of `replicas` runs (the first 20 cpp are
/// the relaxation of a2 from its Maxwellian 0 to the HCS value), with its standard error.
fn measured_haff_rate(e: f64, n: usize, cpp: f64, replicas: u64) -> (f64, f64) {
    let rates: Vec<f64> = (0..replicas)
        .map(|k| {
            let r = protocol_run(e, 0.05, n, cpp, 5.0, 100 + k);
            assert!(!r.collapsed);
            -log_temperature_slope(&r.rows, 20.0, cpp).unwrap()
        })
        .collect();
    let m = rates.iter().sum::<f64>() / rates.len() as f64;
    let var = rates.iter().map(|r| (r - m).powi(2)).sum::<f64>() / (rates.len() as f64 - 1.0);
    (m, (var / rates.len() as f64).sqrt())
}

#[test]
#[ignore = "validation: ~15 s on one core"]
fn haff_cooling_rate_per_collision_matches_first_sonine_theory() {
    // docs/theory.md: −d ln T/d cpp = (1/3)(1−α²)(1+3a2/16)/(1−a2/16), 0.0631 at e = 0.9 (within 2%)
    // and 0.2860 at e = 0.4 (within 4%); the tolerances: exact
    // hard spheres cool more slowly per collision than first Sonine at strong dissipation, 2–4%
    // in boxes below L_vortex). Boxes: e = 0.4 in L = 20 = 0.69 L_vortex (modified Sonine
    // L_vortex = 28.8 at phi = 0.05); e = 0.9 in L = 27.7 (L_vortex ≈ 64). Four replicas of 400
    // cpp each: the replica scatter of the rate is ~0.5%, well inside the tolerance.
    for (e, n, tol) in [(0.9, 2000, 0.02), (0.4, 764, 0.04)] {
        let (rate, se) = measured_haff_rate(e, n, 400.0, 4);
        let theory = haff_rate_sonine(e);
        let rel = rate / theory - 1.0;
        println!(
            "Haff e = {e}: measured {rate:.5} ± {se:.5}, first Sonine {theory:.5} ({rel:+.4})"
        );
        assert!(rel.abs() < tol, "e = {e}: {rate} vs {theory} ({rel:+.4})");
    }
}

#[test]
fn haff_cooling_rate_is_close_to_theory_in_a_short_run() {
    // The quick version of the validation above (one replica of 100 cpp at e = 0.4, L = 20):
    // the same first-Sonine 0.2860 within 6% (4% model error plus ~2% scatter of one short run).
    let (rate, _) = measured_haff_rate(0.4, 764, 100.0, 2);
    let theory = haff_rate_sonine(0.4);
    assert!((rate / theory - 1.0).abs() < 0.06, "{rate} vs {theory}");
}

#[test]
#[ignore = "validation: ~25 s on one core"]
fn the_hcs_a2_matches_first_sonine_within_the_known_model_error() {
    // docs/theory.md's first-Sonine a2 (van Noije & Ernst 1998): 0.0847 at e = 0.4, −0.0126 at
    // e = 0.8. It neglects the higher Sonine terms, which DSMC and MD of the HCS resolve
    // (Huthmann, Orza & Brito, Granular Matter 2, 189 (2000); Santos & Montanero, Granular
    // Matter 11, 157 (2009), a2 against α): of order 0.01 at α = 0.4 and a few 1e-3 at α = 0.8,
    // hence the margins 0.015 and 0.005 on top of twice the statistical error. Average over
    // cpp 50–400 sampled every 2 cpp (175 samples, ~1 cpp correlation) of 6 replicas: the
    // standard error is estimated from the replica scatter.
    for (e, n, margin) in [(0.8, 2000, 0.005), (0.4, 1000, 0.015)] {
        let values: Vec<f64> = (0..6)
            .map(|k| {
                let r = protocol_run(e, 0.05, n, 400.0, 2.0, 200 + k);
                mean_a2(&r.rows, 50.0, 400.0).unwrap()
            })
            .collect();
        let m = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() as f64 - 1.0);
        let se = (var / values.len() as f64).sqrt();
        let theory = a2_sonine(e);
        println!("a2 e = {e}: measured {m:.5} ± {se:.5}, first Sonine {theory:.5}");
        assert!(
            (m - theory).abs() < 2.0 * se + margin,
            "e = {e}: a2 {m} ± {se} vs {theory}"
        );
    }
}

#[test]
#[ignore = "validation: ~20 s, 0.6 GB peak"]
fn a_million_spheres_and_a_box_of_200_diameters_run() {
    // N = 10⁶ at phi = 0.05 (L/d = 218) and L/d = 200 at phi = 0.05 (N = 763 944): 1 cpp each of
    // elastic collisions, with no overlap found by the engine's own check at a restart.
    for n in [1_000_000, granhcs_gpu::state::n_for(200.0, 0.05)] {
        let state = initial_state(n, 0.05, 1.0, 1).unwrap();
        let mut sim = Edmd::new(&state, config(0.5), CalendarQueue::new()).unwrap();
        assert_eq!(sim.run_collisions(n as u64 / 2, |_| {}), RunEnd::Reached);
        let after = sim.state();
        assert!(Edmd::new(&after, config(0.5), HeapQueue::new()).is_ok());
        if let Ok(status) = std::fs::read_to_string("/proc/self/status") {
            for line in status.lines().filter(|l| l.starts_with("VmHWM")) {
                println!("N = {n}: {line}");
            }
        }
    }
}

#[test]
fn the_elastic_contact_value_of_g_is_carnahan_starling_at_phi_025() {
    // g(d⁺) of equilibrium hard spheres at phi = 0.25: Carnahan–Starling χ = 2.370, accurate to
    // 0.3% there (Kolafa, Labík & Malijevský 2004). Measured from 40 snapshots 1 cpp apart of
    // N = 2000 after the melt (~700 pairs per snapshot within 0.05 of contact: 4% each, 0.6% for
    // the average), with the line fit over 0.1 d of `contact_value`. Tolerance 2% (the issue's).
    let state = initial_state(2000, 0.25, 1.0, 21).unwrap();
    let mut sim = Edmd::new(&state, config(1.0), CalendarQueue::new()).unwrap();
    sim.run_collisions(10_000, |_| {});
    let mut sum = 0.0;
    for k in 1..=40u64 {
        sim.run_collisions(10_000 + k * 1000, |_| {});
        let g = granhcs_gpu::pair_correlation::pair_correlation(&sim.state(), 2.0, 80).unwrap();
        sum += g.contact_value(0.1).unwrap();
    }
    let g_contact = sum / 40.0;
    let rel = g_contact / chi_cs(0.25) - 1.0;
    assert!(
        rel.abs() < 0.02,
        "g(1+) = {g_contact}, CS {} ({rel:+.4})",
        chi_cs(0.25)
    );
}

/// Collisions as (pair, time), in order.
type Collisions = Vec<((u32, u32), f64)>;

/// The collisions of the fast engine with `config`, its state after `count` collisions and its
/// cells per side.
fn collisions_on(
    state: &ParticleState,
    config: EdmdConfig,
    count: usize,
) -> (Collisions, ParticleState, u32) {
    let mut sim = Edmd::new(state, config, CalendarQueue::new()).unwrap();
    let mut seen = Vec::with_capacity(count);
    assert_eq!(
        sim.run_collisions(count as u64, |c| seen.push((c.pair, c.time))),
        RunEnd::Reached
    );
    let per_side = sim.cells_per_side();
    (seen, sim.state(), per_side)
}

/// Largest difference of two states' positions (nearest image) and velocities.
fn state_difference(a: &ParticleState, b: &ParticleState) -> f64 {
    let l = a.box_length;
    a.positions
        .iter()
        .zip(&b.positions)
        .map(|(x, y)| granhcs_gpu::state::minimum_image(*x - *y, l).length())
        .chain(
            a.velocities
                .iter()
                .zip(&b.velocities)
                .map(|(u, w)| (*u - *w).length()),
        )
        .fold(0.0, f64::max)
}

/// The cap on cells (`granhcs_gpu::cells`, at most 16 per particle) changes only how fast the
/// engine finds events, not which: N = 200 at φ = 0.002 (L = 37.4 d) on the capped grid (14
/// cells per side, side 2.7 d) and on the uncapped one (37 per side, as before the cap) collide
/// the same pairs at the same times (to 10⁻⁹) as the all-pairs reference, and end in the same
/// state to 10⁻⁶ d. 100 collisions: each sphere collides about once; with a mean free path of 58 d a
/// round-off grows ~58-fold per collision, and by the 190th the reference and the uncapped grid
/// (the engine before the cap) part on a near-tie, so a longer comparison measures chaos.
#[test]
fn the_capped_cell_grid_collides_as_the_uncapped_grid_and_the_reference() {
    let (n, count) = (200, 100);
    let state = initial_state(n, 0.002, 1.0, 11).unwrap();
    let (capped, capped_state, m_capped) = collisions_on(&state, config(0.8), count);
    let uncapped_config = EdmdConfig {
        cells_per_particle: f64::INFINITY,
        ..config(0.8)
    };
    let (uncapped, uncapped_state, m_uncapped) = collisions_on(&state, uncapped_config, count);
    assert_eq!((m_capped, m_uncapped), (14, 37));
    let mut reference = ReferenceEdmd::new(&state, 0.8).unwrap();
    let expected = reference_pairs(&mut reference, count);
    let pairs = |c: &[((u32, u32), f64)]| c.iter().map(|p| p.0).collect::<Vec<_>>();
    assert_eq!(pairs(&capped), expected, "capped against the reference");
    assert_eq!(pairs(&uncapped), expected, "uncapped against the reference");
    for (a, b) in capped.iter().zip(&uncapped) {
        assert!((a.1 - b.1).abs() <= 1e-9 * b.1, "times {a:?} and {b:?}");
    }
    assert!((capped.last().unwrap().1 - reference.time()).abs() < 1e-9 * reference.time());
    // Measured 5.6e-8 and 2.7e-8: round-offs grown through about one collision per sphere.
    let d = state_difference(&capped_state, &uncapped_state);
    assert!(d < 1e-6, "capped and uncapped states differ by {d}");
    let d = state_difference(&capped_state, &reference.state());
    assert!(d < 1e-6, "capped and reference states differ by {d}");
}

/// The fewest cells the engine uses: a very dilute gas (φ = 10⁻⁶, N = 2..30: L = 102–250 d and
/// mean free paths of 10⁵ d, every sphere crossing the whole box many times between collisions)
/// on grids of 3 cells per side (k = 1: every N here), 3–4 (k = 4), the default's 3–7 (k = 16)
/// and 5–12 (k = 64), so the periodic wall crossings with neighbours that are each other's
/// images on both sides are exercised. Compared with the all-pairs reference: the collisions up
/// to the first in which a sphere collides again, pair for pair, at their times to 10⁻⁹
/// (measured 1.4·10⁻¹³; 63 collisions). Not beyond: the two engines move a sphere through 10⁵ d in
/// different steps and round differently (1.3·10⁻⁹ in the time of a second collision), and at
/// this density one collision turns a difference in direction into one in position λ/d ≈ 10⁵
/// times larger, so a grazing second or third collision can be a miss in the other engine (the
/// uncapped grid of before the cap parts from the reference there too, at N = 4 and 5).
#[test]
fn a_very_dilute_gas_on_three_or_more_cells_collides_as_the_reference() {
    let mut seen_sides = std::collections::BTreeSet::new();
    let (mut worst, mut compared) = (0.0f64, 0usize);
    for n in 2..=30usize {
        let state = initial_state(n, 1e-6, 1.0, 100 + n as u64).unwrap();
        // The reference's collisions of spheres that have not collided yet.
        let mut reference = ReferenceEdmd::new(&state, 0.8).unwrap();
        let mut collided = vec![0u32; n];
        let mut expected = Vec::new();
        loop {
            let (a, b) = reference.step().unwrap();
            if collided[a] > 0 || collided[b] > 0 {
                break;
            }
            collided[a] += 1;
            collided[b] += 1;
            expected.push(((a as u32, b as u32), reference.time()));
        }
        compared += expected.len();
        for k in [1.0, 4.0, granhcs_gpu::cells::CELLS_PER_PARTICLE, 64.0] {
            let config = EdmdConfig {
                cells_per_particle: k,
                ..config(0.8)
            };
            let (got, _, per_side) = collisions_on(&state, config, expected.len());
            seen_sides.insert(per_side);
            if k == 1.0 {
                assert_eq!(per_side, 3, "N = {n}: k = 1 leaves the minimum of 3");
            }
            for (g, e) in got.iter().zip(&expected) {
                assert_eq!(g.0, e.0, "N = {n}, {per_side} cells per side");
                worst = worst.max((g.1 - e.1).abs() / e.1);
            }
        }
    }
    assert!(worst < 1e-9, "times against the reference: {worst:e}");
    assert!(compared > 30, "{compared} collisions compared");
    // Every grid from 3 to 12 cells per side was run.
    assert_eq!(seen_sides, (3..=12).collect());
}

/// The occupancy bitmap of the cell grid (`CellGrid::occupancy`, which the scans read in place
/// of every neighbour cell's head) is what a fill from the heads gives after every crossing,
/// rescale (with its renumbering) and park: checked every 50 events over 4 000 events at
/// φ = 0.05 (N = 2000, 27 cells per side: rows of one word) and 0.3 (15 per side), and in a
/// dilute box on the uncapped grid (N = 300, φ = 3·10⁻⁴, 80 per side: rows of two words, whose
/// end copies straddle words), both queues' engines alike (the bitmap is the grid's). The events
/// themselves are compared with the all-pairs reference by the tests above and below; this one
/// holds the upkeep, so that a missed mark shows where it happens, not as a missed collision.
#[test]
fn the_occupancy_bitmap_stays_the_heads_through_crossings_rescales_and_parks() {
    for (n, phi, k, per_side) in [
        (2000, 0.05, granhcs_gpu::cells::CELLS_PER_PARTICLE, 27),
        (2000, 0.3, granhcs_gpu::cells::CELLS_PER_PARTICLE, 15),
        (300, 3e-4, f64::INFINITY, 80),
    ] {
        let state = initial_state(n, phi, 1.0, 21).unwrap();
        let cfg = EdmdConfig {
            cells_per_particle: k,
            renumber_every: std::num::NonZeroU32::new(2).unwrap(),
            ..config(0.8)
        };
        let mut sim = Edmd::new(&state, cfg, CalendarQueue::new()).unwrap();
        assert_eq!(sim.cells_per_side(), per_side, "φ = {phi}");
        let (mut crossings, mut checks) = (0, 0);
        for round in 0..80 {
            for _ in 0..50 {
                if sim.step() == Step::Crossing {
                    crossings += 1;
                }
            }
            if round % 20 == 19 {
                sim.park();
                assert!(sim.occupancy_and_fresh().is_none(), "parked: none kept");
                let _ = sim.state();
                sim.scale_velocities(1.1);
            }
            let [kept, fresh] = sim.occupancy_and_fresh().expect("the cells are on");
            assert_eq!(kept, fresh, "φ = {phi}, after round {round}");
            checks += 1;
        }
        assert!(crossings > 1000, "φ = {phi}: {crossings} crossings");
        assert_eq!(checks, 80);
    }
}

/// The grid of rows of several words (above): its collisions are the all-pairs reference's,
/// pair for pair at their times to 10⁻⁹, up to the first in which a sphere collides again (as
/// in the very dilute test above, whose grids are all of one-word rows; beyond that a
/// difference of rounding between the two engines is amplified λ/d ≈ 400 times per collision).
/// About 6 such collisions per start of 300 spheres: 8 starts.
#[test]
fn a_grid_of_more_than_63_cells_per_side_collides_as_the_reference() {
    let n = 300;
    let mut compared = 0;
    for seed in 33..41 {
        let state = initial_state(n, 3e-4, 1.0, seed).unwrap();
        let mut reference = ReferenceEdmd::new(&state, 0.8).unwrap();
        let mut collided = vec![false; n];
        let mut expected = Vec::new();
        loop {
            let (a, b) = reference.step().unwrap();
            if collided[a] || collided[b] {
                break;
            }
            collided[a] = true;
            collided[b] = true;
            expected.push(((a as u32, b as u32), reference.time()));
        }
        let uncapped = EdmdConfig {
            cells_per_particle: f64::INFINITY,
            ..config(0.8)
        };
        let (got, _, per_side) = collisions_on(&state, uncapped, expected.len());
        assert_eq!(per_side, 80);
        for (g, e) in got.iter().zip(&expected) {
            assert_eq!(g.0, e.0, "seed {seed}");
            assert!(
                (g.1 - e.1).abs() <= 1e-9 * e.1,
                "seed {seed}: {g:?} against {e:?}"
            );
        }
        compared += expected.len();
    }
    assert!(compared >= 30, "{compared} collisions compared");
}

/// The peak resident memory (VmHWM, kB) of `command` run to its end, polled from
/// /proc/PID/status every 20 ms (VmHWM only grows, so the last poll before the exit is the peak
/// up to the final 20 ms, which write the outputs and allocate little); `None` without /proc.
fn peak_rss_of(command: &mut std::process::Command) -> Option<(u64, std::process::Output)> {
    let child = command
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the program starts");
    let status = format!("/proc/{}/status", child.id());
    let peak = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let watch = {
        let peak = peak.clone();
        std::thread::spawn(move || {
            while let Ok(s) = std::fs::read_to_string(&status) {
                let kb = s
                    .lines()
                    .find(|l| l.starts_with("VmHWM"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse().ok());
                match kb {
                    Some(kb) => peak.fetch_max(kb, std::sync::atomic::Ordering::Relaxed),
                    // A zombie has no VmHWM line: the run is over.
                    None => break,
                };
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        })
    };
    let out = child.wait_with_output().expect("the program ends");
    watch.join().unwrap();
    let kb = peak.load(std::sync::atomic::Ordering::Relaxed);
    (kb > 0).then_some((kb, out))
}

#[test]
#[ignore = "validation: the admission's edmd memory against a measured peak, N = 10⁶, ~1 min, 0.25 GB"]
fn edmd_peak_memory_is_the_admissions_estimate() {
    // cargo test --release --test all edmd_peak_memory_is_the_admissions_estimate -- --ignored \
    //   --nocapture
    // The whole process of the issue-25 memory run (N = 10⁶, φ = 0.05, e = 1, 4 cpp after a
    // 2-cpp melt, no spectra): its peak resident memory must be the admission's estimate
    // (engine/admission.rs, `replica_memory`) within 15%. The estimate counts the engine's
    // arrays from their layout, the calendar and the cell heads (the running phase: a sample's
    // state is held while the engine has given its heads and calendar back, `Edmd::park`),
    // about 96% of the peak; the rest is the program itself (about 8 MB: a 2 000-particle run
    // peaks at 7.7 MB) and the allocator's slack. Last result: docs/benchmarks-log.md, "edmd
    // memory ≤ 200 B and e < 1 rates".
    let n = 1_000_000;
    let out = crate::common::scratch("edmd_peak_memory");
    let Some((kb, output)) = peak_rss_of(crate::common::bin().args([
        "run",
        "--backend",
        "edmd",
        "--n",
        "1000000",
        "--phi",
        "0.05",
        "--e",
        "1",
        "--cpp",
        "4",
        "--sample-every",
        "2",
        "--melt-cpp",
        "2",
        "--no-spectra",
        "--out",
        out.to_str().unwrap(),
    ])) else {
        eprintln!("edmd peak memory: skipped: no /proc");
        return;
    };
    crate::common::assert_ok(&output, "the N = 10⁶ edmd run");
    let _ = std::fs::remove_dir_all(&out);
    let l = granhcs_gpu::state::box_length_for(n, 0.05);
    let m = granhcs_gpu::engine::admission::replica_memory(
        granhcs_gpu::protocol::EngineKind::Edmd,
        n,
        l,
        true,
    );
    let measured = kb as f64 * 1024.0;
    println!(
        "N = {n}: peak resident {:.1} MB ({:.0} B per particle); estimate {:.1} MB ({m:?}), ratio {:.3}",
        measured / 1e6,
        measured / n as f64,
        m.total() / 1e6,
        m.total() / measured
    );
    assert!(
        (m.total() / measured - 1.0).abs() < 0.15,
        "estimate {} B against {measured} B measured",
        m.total()
    );
}
