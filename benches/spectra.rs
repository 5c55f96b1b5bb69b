//! Criterion benchmarks of the spectra: the phase-table direct sum and the mesh (TSC, 64³), at
//! N = 10⁴ and 10⁶ particles, S = 4 shells (the detector's needs plus one).
//!
//! Run: `cargo bench --profile release --no-default-features --bench spectra` (the release
//! profile reuses the test build). Figures are in BENCHMARKS.md, "Spectra".

use std::hint::black_box;

use criterion::{criterion_main, BenchmarkId, Criterion};
use glam::DVec3;
use granhcs_gpu::spectra::{self, mesh, Method, Window};
use granhcs_gpu::state::{maxwellian_velocities, ParticleState};
use rand::{Rng, SeedableRng};

/// Uniform positions at φ = 0.1 and Maxwellian velocities: the cost does not depend on the
/// structure, only on N and S.
fn gas(n: usize) -> ParticleState {
    let l = (n as f64 * std::f64::consts::PI / (6.0 * 0.1)).cbrt();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let positions = (0..n)
        .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()) * l)
        .collect();
    ParticleState {
        box_length: l,
        positions,
        velocities: maxwellian_velocities(n, 1.0, &mut rng),
    }
}

fn bench_spectra(c: &mut Criterion) {
    let shells = 4;
    let mut group = c.benchmark_group("spectra_s4");
    // A direct sum over 10⁶ particles takes about a second on 2 cores: 10 samples suffice.
    group.sample_size(10);
    for n in [10_000usize, 1_000_000] {
        let state = gas(n);
        let methods = [
            ("direct", Method::Direct),
            (
                "mesh_tsc_64",
                Method::Mesh {
                    window: Window::Tsc,
                    grid: mesh::default_grid(shells),
                },
            ),
        ];
        for (name, method) in methods {
            group.bench_with_input(BenchmarkId::new(name, n), &state, |b, s| {
                b.iter(|| spectra::spectra(black_box(s), shells, method).unwrap())
            });
        }
    }
    group.finish();
}

/// The benchmark group (what `criterion_group!` would generate, written out so it carries a doc
/// comment for the crate's missing_docs lint).
pub fn benches() {
    let mut c = Criterion::default().configure_from_args();
    bench_spectra(&mut c);
}

criterion_main!(benches);
