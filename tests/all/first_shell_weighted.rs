//! The shell-1 sum with one more density in its pass (`first_shell_amplitudes_weighted`, the
//! dense growth sampler's ρ, j and ε in one pass, issue 25 item 2) against the separate passes it
//! replaced: the plain shell-1 sum for ρ̂, p̂ and a second one over a copy of the state whose
//! x-velocities are the weights. Bit for bit: the fold adds the same products in the same order.

use glam::DVec3;
use granhcs_gpu::spectra::{self, direct};
use granhcs_gpu::state::ParticleState;

/// The amplitudes' numbers as bits (`==` would take −0 for +0).
fn bits(z: impl IntoIterator<Item = rustfft::num_complex::Complex64>) -> Vec<u64> {
    z.into_iter()
        .flat_map(|z| [z.re.to_bits(), z.im.to_bits()])
        .collect()
}

#[test]
fn the_weighted_shell_one_pass_gives_the_separate_passes_bits() {
    // A weight of the velocity as the sampler's ε is (½|u/c|² − 3/2), and sizes across the lane
    // group (4) and the chunk (2048) boundaries, positions unwrapped by a box or two.
    let q = |u: DVec3| 0.5 * (u / 1.3).length_squared() - 1.5;
    for (n, seed) in [
        (2, 1),
        (3, 2),
        (4, 3),
        (7, 4),
        (1000, 5),
        (2048, 6),
        (2048 + 3, 7),
    ] {
        let mut state = granhcs_gpu::state::initial_state(n, 0.05, 1.7, seed).unwrap();
        let l = state.box_length;
        for (i, x) in state.positions.iter_mut().enumerate() {
            *x += DVec3::new((i % 3) as f64 - 1.0, (i % 5) as f64 - 2.0, 0.0) * l;
        }
        let (amps, weighted) = direct::first_shell_amplitudes_weighted(&state, &q);
        let plain = direct::first_shell_amplitudes(&state);
        assert_eq!(amps.modes, plain.modes);
        assert_eq!(
            bits(amps.rho.clone()),
            bits(plain.rho.clone()),
            "N = {n}: ρ̂"
        );
        let p = |a: &spectra::ModeAmplitudes| bits(a.p.iter().flatten().copied());
        assert_eq!(p(&amps), p(&plain), "N = {n}: p̂");
        let as_velocity = ParticleState {
            box_length: l,
            positions: state.positions.clone(),
            velocities: state
                .velocities
                .iter()
                .map(|&u| DVec3::new(q(u), 0.0, 0.0))
                .collect(),
        };
        let separate = direct::first_shell_amplitudes(&as_velocity);
        let expected = bits(separate.p.iter().map(|p| p[0]));
        assert_eq!(
            bits(weighted.clone()),
            expected,
            "N = {n}: the weighted density"
        );
        assert!(weighted.iter().all(|z| z.norm() > 0.0), "N = {n}: summed");
        // The checked form gives the same numbers.
        let (checked, again) = spectra::first_shell_modes_weighted(&state, &q).unwrap();
        assert_eq!((checked, again), (amps, weighted));
    }
}

#[test]
fn the_weighted_shell_one_pass_names_a_non_finite_particle() {
    let mut state = granhcs_gpu::state::initial_state(50, 0.05, 1.0, 9).unwrap();
    state.positions[17].z = f64::INFINITY;
    let e = spectra::first_shell_modes_weighted(&state, &|u: DVec3| u.x).unwrap_err();
    assert!(e.to_string().contains("particle 17"), "{e}");
}
