//! Collisions per second of the edmd engine on one core, for BENCHMARKS.md: elastic melt of 10
//! cpp first (untimed), then `EPP` collisions per particle timed, the way the DynamO recipe in
//! (docs/peers/dynamo.md) times `dynarun`. Usage:
//! `cargo run --release --example edmd_rate -- [N] [PHI] [E] [EPP] [heap|calendar] [rescale|plain] [CELL] [TC|off] [K] [LISTS] [RENUMBER]`
//! (K: at most K cells per particle, `inf` for the uncapped grid; default the engine's,
//! `granhcs_gpu::cells::CELLS_PER_PARTICLE`; LISTS: `auto` (default), `off` (the 27 cells) or a
//! neighbour-list shell width δ in d; RENUMBER: renumber in cell order at every RENUMBER-th
//! rescale, default the engine's, `granhcs_gpu::edmd::sim::RENUMBER_EVERY`). The engine time at
//! the end (`time=`) tells whether two settings ran the same trajectory.

use std::num::NonZeroU32;
use std::time::Instant;

use granhcs_gpu::edmd::{CalendarQueue, Edmd, EdmdConfig, EventQueue, HeapQueue, Lists};
use granhcs_gpu::state::initial_state;

/// CPU time of this thread in seconds ([`granhcs_gpu::machine::thread_cpu_s`]; wall time
/// where the platform has no such clock), so that the figure is not distorted by other
/// processes sharing the core.
fn cpu_seconds(wall: &Instant) -> f64 {
    granhcs_gpu::machine::thread_cpu_s().unwrap_or_else(|| wall.elapsed().as_secs_f64())
}

/// One benchmark case.
#[derive(Clone, Copy)]
struct Case {
    n: usize,
    phi: f64,
    e: f64,
    epp: f64,
    rescale: bool,
    cell: f64,
    tc: Option<f64>,
    k: f64,
    lists: Lists,
    renumber_every: NonZeroU32,
}

fn run<Q: EventQueue>(case: &Case, q: Q) {
    let Case {
        n,
        phi,
        e,
        epp,
        rescale,
        cell,
        tc,
        k,
        lists,
        renumber_every,
    } = *case;
    let state = initial_state(n, phi, 1.0, 1).expect("initial state");
    let config = EdmdConfig {
        min_cell_side: cell,
        cells_per_particle: k,
        lists,
        renumber_every,
        ..EdmdConfig::elastic()
    };
    let mut sim = Edmd::new(&state, config, q).expect("engine");
    sim.run_collisions((10.0 * n as f64 / 2.0) as u64, |_| {});
    sim.set_restitution(e).expect("e");
    sim.set_tc(tc);
    let start = sim.collisions();
    let target = start + (epp * n as f64 / 2.0) as u64;
    let t0 = Instant::now();
    let c0 = cpu_seconds(&t0);
    let ev0 = sim.events();
    // Rescale to T = 1 every cpp, as the run protocol does.
    let per_cpp = (n as u64 / 2).max(1);
    while sim.collisions() < target {
        let next = (sim.collisions() + per_cpp).min(target);
        if sim.run_collisions(next, |_| {}) != granhcs_gpu::edmd::RunEnd::Reached {
            println!(
                "stopped: collapse or no events at {} collisions",
                sim.collisions()
            );
            break;
        }
        if rescale {
            let t = sim.temperature();
            sim.scale_velocities((1.0 / t).sqrt());
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds(&t0) - c0;
    let coll = sim.collisions() - start;
    println!(
        "N={n} phi={phi} e={e} tc={tc:?} queue={} cells/side={} shell={:?} collisions={coll} events={} wall={wall:.3}s cpu={cpu:.3}s collisions/s(cpu)={:.3e} events/s(cpu)={:.3e} time={:?}",
        std::any::type_name::<Q>().rsplit("::").next().unwrap_or("?"),
        sim.cells_per_side(),
        sim.shell(),
        sim.events() - ev0,
        coll as f64 / cpu,
        (sim.events() - ev0) as f64 / cpu,
        sim.total_time()
    );
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let get = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let queue = get(5, "heap");
    // Each option parsed straight into its field of the case.
    let case = Case {
        n: get(1, "10976").parse().expect("N"),
        phi: get(2, "0.05").parse().expect("phi"),
        e: get(3, "1.0").parse().expect("e"),
        epp: get(4, "100").parse().expect("EPP"),
        rescale: get(6, "rescale") == "rescale",
        cell: get(7, "1.0").parse().expect("cell side"),
        tc: a
            .get(8)
            .filter(|t| t.as_str() != "off")
            .map(|t| t.parse().expect("tc")),
        k: match a.get(9) {
            Some(k) => k.parse().expect("K"),
            None => granhcs_gpu::cells::CELLS_PER_PARTICLE,
        },
        lists: match a.get(10).map(String::as_str) {
            None | Some("auto") => Lists::Auto,
            Some("off") => Lists::Off,
            Some(d) => Lists::On {
                delta: d.parse().expect("LISTS: auto, off or a shell width"),
            },
        },
        renumber_every: match a.get(11) {
            Some(k) => k.parse().expect("RENUMBER: a whole number ≥ 1"),
            None => granhcs_gpu::edmd::sim::RENUMBER_EVERY,
        },
    };
    match queue.as_str() {
        "calendar" => run(&case, CalendarQueue::new()),
        _ => run(&case, HeapQueue::new()),
    }
}
