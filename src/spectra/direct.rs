//! Direct sums over particles for the mode amplitudes ρ̂(k), p̂(k): the phase-table method and
//! its naive control.
//!
//! Phase tables: for each particle and axis, one complex exponential e = exp(2πi x/L) and its
//! powers e^n for |n| ≤ S by repeated multiplication; exp(i k·x) for k = 2π(a, b, c)/L is then
//! the product of three table entries. That replaces 2·H sin/cos evaluations per particle
//! (H modes) by 3 and two complex products per mode.

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::{modes, ModeAmplitudes};
use crate::state::ParticleState;

/// Particles per parallel work item. Partial sums are added in chunk order, so results do not
/// depend on the number of threads (reproducible runs from reproducible seeds).
const CHUNK: usize = 2048;

/// (m/2π) with m = 1: the prefactor of paper Eqs. 2–3.
pub(crate) const PREFACTOR: f64 = 1.0 / (2.0 * std::f64::consts::PI);

/// Amplitudes of the half-space modes of shells 1..=`shells` by phase tables (exact to round-off).
pub fn amplitudes(state: &ParticleState, shells: usize) -> ModeAmplitudes {
    let modes = modes::half_modes(shells);
    let h = modes.len();
    let s = shells as i32;
    let width = (2 * s + 1) as usize;
    let two_pi_over_l = 2.0 * std::f64::consts::PI / state.box_length;
    // Table offsets of each mode's three factors (index n + S in the table of its axis).
    let offsets: Vec<[usize; 3]> = modes
        .iter()
        .map(|m| {
            [
                (m[0] + s) as usize,
                width + (m[1] + s) as usize,
                2 * width + (m[2] + s) as usize,
            ]
        })
        .collect();

    let partials: Vec<Vec<[Complex64; 4]>> = state
        .positions
        .par_chunks(CHUNK)
        .zip(state.velocities.par_chunks(CHUNK))
        .map(|(xs, us)| {
            let mut acc = vec![[Complex64::new(0.0, 0.0); 4]; h];
            let mut table = vec![Complex64::new(0.0, 0.0); 3 * width];
            for (x, u) in xs.iter().zip(us) {
                for (axis, &coord) in x.to_array().iter().enumerate() {
                    let base = axis * width;
                    let e = Complex64::from_polar(1.0, two_pi_over_l * coord);
                    let centre = base + s as usize;
                    table[centre] = Complex64::new(1.0, 0.0);
                    for n in 1..=s as usize {
                        table[centre + n] = table[centre + n - 1] * e;
                        table[centre - n] = table[centre + n].conj();
                    }
                }
                for (a, off) in acc.iter_mut().zip(&offsets) {
                    let phase = table[off[0]] * table[off[1]] * table[off[2]];
                    a[0] += phase;
                    a[1] += phase * u.x;
                    a[2] += phase * u.y;
                    a[3] += phase * u.z;
                }
            }
            acc
        })
        .collect();
    finish(state, shells, modes, partials)
}

/// Sum the per-chunk partials in order and apply the prefactor.
fn finish(
    state: &ParticleState,
    shells: usize,
    modes: Vec<modes::Mode>,
    partials: Vec<Vec<[Complex64; 4]>>,
) -> ModeAmplitudes {
    let h = modes.len();
    let mut total = vec![[Complex64::new(0.0, 0.0); 4]; h];
    for part in &partials {
        for (t, p) in total.iter_mut().zip(part) {
            for c in 0..4 {
                t[c] += p[c];
            }
        }
    }
    ModeAmplitudes {
        box_length: state.box_length,
        shells,
        modes,
        rho: total.iter().map(|t| t[0] * PREFACTOR).collect(),
        p: total
            .iter()
            .map(|t| [t[1] * PREFACTOR, t[2] * PREFACTOR, t[3] * PREFACTOR])
            .collect(),
    }
}

/// The slow control: exp(i k·x_j) from sin and cos for every particle and mode, serial,
/// written as paper Eqs. 2–3 read. O(N·H) trigonometric calls: for tests on small N only.
pub fn naive_amplitudes(state: &ParticleState, shells: usize) -> ModeAmplitudes {
    let modes = modes::half_modes(shells);
    let two_pi_over_l = 2.0 * std::f64::consts::PI / state.box_length;
    let mut total = vec![[Complex64::new(0.0, 0.0); 4]; modes.len()];
    for (m, t) in modes.iter().zip(total.iter_mut()) {
        for (x, u) in state.positions.iter().zip(&state.velocities) {
            let kx = two_pi_over_l * (m[0] as f64 * x.x + m[1] as f64 * x.y + m[2] as f64 * x.z);
            let phase = Complex64::new(kx.cos(), kx.sin());
            t[0] += phase;
            t[1] += phase * u.x;
            t[2] += phase * u.y;
            t[3] += phase * u.z;
        }
    }
    finish(state, shells, modes, vec![total])
}
