//! edmd's neighbour lists (dense gases) against the all-pairs reference and the cell path, event
//! for event; the incremental lists against a fresh all-pairs build; when lists are on; refusals.

use granhcs_gpu::edmd::{
    CalendarQueue, Edmd, EdmdConfig, EdmdError, HeapQueue, Lists, ReferenceEdmd, RunEnd,
};
use granhcs_gpu::state::initial_state;

fn config(e: f64, lists: Lists) -> EdmdConfig {
    EdmdConfig {
        restitution: e,
        lists,
        ..EdmdConfig::elastic()
    }
}

/// A melted state: `melt` elastic collisions of the cell path from the seeded start (at φ ≥ 0.38
/// the start is an fcc lattice, whose regular collisions would test little).
fn melted(n: usize, phi: f64, seed: u64, melt: u64) -> granhcs_gpu::state::ParticleState {
    let state = initial_state(n, phi, 1.0, seed).unwrap();
    let mut sim = Edmd::new(&state, config(1.0, Lists::Off), CalendarQueue::new()).unwrap();
    assert_eq!(sim.run_collisions(melt, |_| {}), RunEnd::Reached);
    sim.state()
}

/// Pairs and times of `count` collisions of the fast engine with `lists`, rescaled to T = 1
/// every `rescale_every` collisions (0: never) as the run protocol does.
fn collisions(
    state: &granhcs_gpu::state::ParticleState,
    e: f64,
    lists: Lists,
    count: u64,
    rescale_every: u64,
) -> Vec<((u32, u32), f64)> {
    let mut sim = Edmd::new(state, config(e, lists), HeapQueue::new()).unwrap();
    let mut seen = Vec::new();
    let (mut t0, mut scale) = (0.0, 1.0);
    while sim.collisions() < count {
        let next = if rescale_every == 0 {
            count
        } else {
            (sim.collisions() + rescale_every).min(count)
        };
        // Times in the unrescaled clock: a rescale by f divides later delays by f.
        sim.run_collisions(next, |c| seen.push((c.pair, t0 + c.time * scale)));
        if rescale_every > 0 {
            t0 += sim.time() * scale;
            let f = (1.0 / sim.temperature()).sqrt();
            scale /= f;
            sim.scale_velocities(f);
        }
    }
    seen
}

/// The lists find the collisions the all-pairs reference and the 27 cells find, pair for pair at
/// the same times (to 10⁻⁹ relative), at φ = 0.30 and 0.45 (N = 500 and 864: L = 9.6 and 9.6 d,
/// 6 cells of ≥ 1.5 d per side, so boundary cells and their minimum image are most of the
/// cells), with a narrow shell and the default (δ = 0.3, 0.6) and inelastic collisions (e = 0.8).
/// 2 collisions per particle after a melt of 5: chaos at these densities parts two exact
/// trajectories that round differently after some cpp (the cell path and the lists advance
/// spheres in different steps), so the comparison stops well before.
#[test]
fn neighbour_lists_collide_as_the_all_pairs_reference_and_the_cells() {
    for (n, phi) in [(500usize, 0.30), (864, 0.45)] {
        let state = melted(n, phi, 5, 5 * n as u64 / 2);
        let count = 2 * n as u64 / 2 * 2;
        let mut reference = ReferenceEdmd::new(&state, 0.8).unwrap();
        let expected: Vec<((u32, u32), f64)> = (0..count)
            .map(|_| {
                let (a, b) = reference.step().unwrap();
                ((a as u32, b as u32), reference.time())
            })
            .collect();
        let cells = collisions(&state, 0.8, Lists::Off, count, 0);
        for lists in [Lists::On { delta: 0.3 }, Lists::On { delta: 0.6 }] {
            let got = collisions(&state, 0.8, lists, count, 0);
            for (name, other) in [("reference", &expected), ("cells", &cells)] {
                let first = other.iter().zip(&got).position(|(a, b)| a.0 != b.0);
                assert_eq!(first, None, "φ {phi} {lists:?} against the {name}");
                let worst = other
                    .iter()
                    .zip(&got)
                    .map(|(a, b)| (a.1 - b.1).abs() / a.1)
                    .fold(0.0, f64::max);
                assert!(
                    worst < 1e-9,
                    "φ {phi} {lists:?} times against {name}: {worst:e}"
                );
            }
        }
    }
}

/// Rescaling (every 100 collisions, as the run protocol does every cpp, with the renumbering of
/// the particles and their lists) changes neither the lists' collisions nor, after it, the
/// lists themselves against a fresh all-pairs build over the list centres.
#[test]
fn rescaled_lists_collide_as_unrescaled_ones_and_stay_the_all_pairs_lists() {
    let state = melted(500, 0.45, 7, 2500);
    let lists = Lists::On { delta: 0.6 };
    let plain = collisions(&state, 0.8, lists, 1000, 0);
    let rescaled = collisions(&state, 0.8, lists, 1000, 100);
    let first = plain.iter().zip(&rescaled).position(|(a, b)| a.0 != b.0);
    assert_eq!(first, None, "rescaled against plain");

    let mut sim = Edmd::new(&state, config(0.8, lists), CalendarQueue::new()).unwrap();
    for k in 1..=5 {
        sim.run_collisions(k * 2000, |_| {});
        let [kept, fresh] = sim.lists_and_all_pairs().unwrap();
        assert_eq!(kept, fresh, "after {} collisions", sim.collisions());
        sim.scale_velocities((1.0 / sim.temperature()).sqrt());
        let [kept, fresh] = sim.lists_and_all_pairs().unwrap();
        assert_eq!(
            kept,
            fresh,
            "after the rescale at {} collisions",
            sim.collisions()
        );
    }
    // Many renewals happened (a sphere moves ~0.06 d between collisions at φ = 0.45, so it
    // renews about every 5 of its collisions at δ = 0.6): the lists were exercised.
    assert!(
        sim.events() > sim.collisions() * 11 / 10,
        "{} events",
        sim.events()
    );
}

/// Auto keeps the cells below `LIST_PHI` (0.44: where lists win in CPU time; docs/benchmarks-log.md
/// "edmd neighbour lists"), and so the dilute trajectories and golden files, and in dense boxes
/// too small for 3 cells of d + δ; lists asked for are on at any φ; bad shells and boxes too
/// small for them are refused.
#[test]
fn lists_are_on_in_dense_gases_only_and_bad_shells_are_refused() {
    let shell = |n: usize, phi: f64, lists: Lists| {
        let state = initial_state(n, phi, 1.0, 1).unwrap();
        Edmd::new(&state, config(1.0, lists), CalendarQueue::new()).map(|s| s.shell())
    };
    use granhcs_gpu::edmd::neighbours::{DEFAULT_DELTA, LIST_PHI};
    assert_eq!(shell(2048, 0.05, Lists::Auto), Ok(None));
    assert_eq!(shell(2048, 0.3, Lists::Auto), Ok(None));
    assert_eq!(
        shell(2048, 0.45, Lists::Auto),
        Ok((0.45 >= LIST_PHI).then_some(DEFAULT_DELTA))
    );
    assert_eq!(
        shell(
            2048,
            0.45,
            Lists::On {
                delta: DEFAULT_DELTA
            }
        ),
        Ok(Some(DEFAULT_DELTA))
    );
    assert_eq!(shell(2048, 0.45, Lists::Off), Ok(None));
    assert_eq!(shell(2048, 0.05, Lists::On { delta: 0.3 }), Ok(Some(0.3)));
    // L = 4.43 d at N = 50, φ = 0.3: fewer than 3 cells of 1.6 d.
    assert!(matches!(
        shell(50, 0.3, Lists::On { delta: 0.6 }),
        Err(EdmdError::Shell { .. })
    ));
    // Auto's rule above LIST_PHI (where it is below 0.6): a box under 3(1 + δ) = 4.8 d keeps
    // the cells. (n spheres in a box of side l are at φ = nπ/(6l³).)
    let n_at = |phi: f64, l: f64| (phi * 6.0 * l.powi(3) / std::f64::consts::PI).ceil() as usize;
    if LIST_PHI < 0.6 {
        assert_eq!(Lists::Auto.delta(n_at(0.6, 4.0), 4.0), None);
        assert_eq!(Lists::Auto.delta(n_at(0.6, 5.2), 5.2), Some(DEFAULT_DELTA));
    }
    for delta in [0.0, 1.0, f64::NAN] {
        assert!(matches!(
            shell(2048, 0.45, Lists::On { delta }),
            Err(EdmdError::Shell { .. })
        ));
    }
}
