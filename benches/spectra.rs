//! Criterion benchmarks of the spectra: the phase-table direct sum and the mesh (TSC, 64³), at
//! N = 10⁴ and 10⁶ particles, S = 4 shells (the detector's needs plus one), and both at
//! N = 10⁵, S = 8 (TSC, 128³), near where `spectra::choose_method` switches; and the observers'
//! sums at the N of the scan's boxes (2 048 and 7 075 at φ = 0.05): the 4-shell direct sum, the
//! first-shell sum of the dense growth samples and the mode energies.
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
    let mut group = c.benchmark_group("spectra_s8");
    group.sample_size(10);
    let (n, shells) = (100_000usize, 8);
    let state = gas(n);
    let mesh = Method::Mesh {
        window: Window::Tsc,
        grid: mesh::default_grid(shells),
    };
    for (name, method) in [("direct", Method::Direct), ("mesh_tsc_128", mesh)] {
        group.bench_with_input(BenchmarkId::new(name, n), &state, |b, s| {
            b.iter(|| spectra::spectra(black_box(s), shells, method).unwrap())
        });
    }
    group.finish();
}

/// What a scan's replica computes at each sample, in its typical boxes (issue 25 item 2).
fn bench_observer_sums(c: &mut Criterion) {
    let mut group = c.benchmark_group("observer_sums");
    for n in [2048usize, 7075] {
        let state = gas(n);
        group.bench_with_input(BenchmarkId::new("direct_s4", n), &state, |b, s| {
            b.iter(|| spectra::direct::amplitudes(black_box(s), 4))
        });
        group.bench_with_input(BenchmarkId::new("first_shell", n), &state, |b, s| {
            b.iter(|| spectra::first_shell_spectra(black_box(s)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("mode_energy", n), &state, |b, s| {
            b.iter(|| spectra::mode_energy::mode_energy(black_box(s)))
        });
    }
    group.finish();
}

/// The benchmark group (what `criterion_group!` would generate, written out so it carries a doc
/// comment for the crate's missing_docs lint).
pub fn benches() {
    let mut c = Criterion::default().configure_from_args();
    bench_spectra(&mut c);
    bench_observer_sums(&mut c);
}

criterion_main!(benches);
