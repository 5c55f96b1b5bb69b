//! scratch
use granhcs_gpu::bench::process_cpu_s;
use granhcs_gpu::dem::cpu::{
    cell_count, cell_scan, cell_scatter, neighbour_build, pack_pairs, reorder, DemConfig, DemCpu,
};
use granhcs_gpu::state::initial_state;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a[1].parse().unwrap();
    let phi: f64 = a[2].parse().unwrap();
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .unwrap();
    let state = initial_state(n, phi, 1.0, 1).unwrap();
    let config = DemConfig {
        skin: std::env::var("SKIN").ok().map(|s| s.parse().unwrap()),
        softness: 0.0481,
        steps_per_contact: 50.0,
        ..DemConfig::default()
    };
    let mut engine = DemCpu::<f64>::new(&state, &config).unwrap();
    engine.advance(300).unwrap();
    let grid = *engine.grid();
    let sim = *engine.sim();
    let mut b = engine.buffers().clone();
    let reps = (2e6 / n as f64) as usize + 1;
    let mut t = [0.0f64; 6];
    rayon::scope(|_| {
        for _ in 0..reps {
            let c0 = process_cpu_s().unwrap();
            cell_count::clear_counts(&grid, &mut b.cell_counts);
            cell_count::cell_count(
                &grid,
                &sim,
                &b.positions,
                &mut b.cell_of,
                &mut b.cell_slot,
                &mut b.cell_counts,
            );
            let c1 = process_cpu_s().unwrap();
            cell_scan::cell_scan(&b.cell_counts, &mut b.cell_start, &mut b.scan);
            cell_scatter::cell_scatter(
                &grid,
                &b.cell_of,
                &b.cell_slot,
                &b.cell_start,
                &mut b.sorted_index,
            );
            let c2 = process_cpu_s().unwrap();
            let k = &b.sorted_index;
            reorder::gather(&grid, k, &b.positions, &mut b.back.positions);
            reorder::gather(&grid, k, &b.velocities, &mut b.back.velocities);
            reorder::gather(&grid, k, &b.forces, &mut b.back.forces);
            reorder::gather(&grid, k, &b.contacts, &mut b.back.contacts);
            reorder::gather(&grid, k, &b.collisions, &mut b.back.collisions);
            reorder::gather(&grid, k, &b.max_overlap, &mut b.back.max_overlap);
            reorder::gather(&grid, k, &b.particle_id, &mut b.back.particle_id);
            let c3 = process_cpu_s().unwrap();
            neighbour_build::neighbour_build(
                &grid,
                &sim,
                &b.back.positions,
                &b.cell_start,
                &mut b.neighbour_count,
                &mut b.neighbours,
                &mut b.position_at_build,
                &mut b.displacement,
            );
            let c4 = process_cpu_s().unwrap();
            pack_pairs::pack_pairs(
                &grid,
                &b.neighbour_count,
                &b.neighbours,
                &mut b.pair_partner,
                &mut b.pair_owner,
                &mut b.pair_count,
            );
            let c5 = process_cpu_s().unwrap();
            for (i, (x, y)) in [(c0, c1), (c1, c2), (c2, c3), (c3, c4), (c4, c5)]
                .iter()
                .enumerate()
            {
                t[i] += y - x;
            }
        }
    });
    // fused pass alone
    {
        use granhcs_gpu::dem::cpu::force_kick_drift::{force_kick_drift, PackedPairs, Then};
        let mut b = engine.buffers().clone();
        let reps = (4e7 / n as f64) as usize + 1;
        for then in [Then::KickDrift, Then::Stop] {
            let c0 = process_cpu_s().unwrap();
            rayon::scope(|_| {
                for _ in 0..reps {
                    force_kick_drift(
                        &grid,
                        &sim,
                        &b.positions,
                        &b.velocities,
                        PackedPairs {
                            partner: &b.pair_partner,
                            owner: &b.pair_owner,
                            count: &b.pair_count,
                        },
                        &mut b.back.positions,
                        &mut b.back.velocities,
                        &mut b.forces,
                        &mut b.contacts,
                        &mut b.collisions,
                        &mut b.max_overlap,
                        &mut b.displacement_partials,
                        then,
                    );
                }
            });
            println!(
                "fused {then:?}: {:.2} ns/particle",
                (process_cpu_s().unwrap() - c0) / (reps * n) as f64 * 1e9
            );
        }
        let pairs: u32 = b.pair_count.iter().sum();
        println!("{:.2} pairs/particle", pairs as f64 / n as f64);
    }
    for (i, name) in ["count", "scan+scatter", "gather x7", "build", "pack"]
        .iter()
        .enumerate()
    {
        println!(
            "{name:>14}: {:.1} ns/particle",
            t[i] / (reps * n) as f64 * 1e9
        );
    }
}
