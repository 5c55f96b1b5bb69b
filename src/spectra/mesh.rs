//! The mesh method for the mode amplitudes: deposit mass and momentum onto an M³ grid with a
//! B-spline window, 3-D FFT (rustfft), divide by the window's transform.
//!
//! The grid holds G(m) = Σ_j w(x_m − x_j) (and u_j-weighted copies), so its discrete transform
//! Σ_m G(m) exp(i k·x_m) equals Σ_j exp(i k·x_j) · Ŵ(k) plus aliases from the modes
//! k + 2πM n/L. For the order-p B-spline Ŵ(k) = Π_axes sinc(k_α h/2)^p (h = L/M); dividing by it
//! leaves only the aliases, whose relative weight at |n_α| ≤ S is about
//! (sin(πS/M)/(π − πS/M))^p per neighbour: 3·10⁻⁴ for TSC at M = 16·S. The measured error is in
//! BENCHMARKS.md and in the direct-vs-mesh test.
//!
//! The four real fields (ρ, p_x, p_y, p_z) travel as two complex grids, ρ + i·p_x and
//! p_y + i·p_z, and are separated after the FFT by Hermitian symmetry: a real field's transform
//! obeys A(−k) = conj A(k), so for F = A + iB, A(k) = (F(k) + conj F(−k))/2 and
//! B(k) = (F(k) − conj F(−k))/(2i).

use std::sync::Arc;

use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

use super::direct::PREFACTOR;
use super::{modes, ModeAmplitudes, SpectraError, Window};
use crate::state::{wrap_position, ParticleState};
use glam::DVec3;

/// Default points per side for `shells` shells: the power of two ≥ 16·S. Sixteen points per
/// wavelength of the highest mode keeps the TSC alias error near 10⁻³ (module docs) while a
/// 64³ grid (S = 4) costs a few ms to transform.
pub fn default_grid(shells: usize) -> usize {
    (16 * shells).next_power_of_two()
}

/// Per-axis window start index and weights of a coordinate `u` in grid units.
#[inline]
fn stencil(window: Window, u: f64) -> (i64, [f64; 4]) {
    match window {
        Window::Cic => {
            let base = u.floor();
            let f = u - base;
            (base as i64, [1.0 - f, f, 0.0, 0.0])
        }
        Window::Tsc => {
            let c = u.round();
            let d = u - c;
            (
                c as i64 - 1,
                [
                    0.5 * (0.5 - d).powi(2),
                    0.75 - d * d,
                    0.5 * (0.5 + d).powi(2),
                    0.0,
                ],
            )
        }
        Window::Pcs => {
            let base = u.floor();
            let f = u - base;
            let f2 = f * f;
            let f3 = f2 * f;
            (
                base as i64 - 1,
                [
                    (1.0 - f).powi(3) / 6.0,
                    (4.0 - 6.0 * f2 + 3.0 * f3) / 6.0,
                    (1.0 + 3.0 * f + 3.0 * f2 - 3.0 * f3) / 6.0,
                    f3 / 6.0,
                ],
            )
        }
    }
}

/// The transform of the window along one axis at integer mode `n` on an `m`-point grid:
/// sinc(πn/M)^p.
fn window_transform(window: Window, n: i32, m: usize) -> f64 {
    if n == 0 {
        return 1.0;
    }
    let x = std::f64::consts::PI * n as f64 / m as f64;
    (x.sin() / x).powi(window.order() as i32)
}

/// Deposit ρ and momentum onto the grid: cells[(ix·M + iy)·M + iz] = [ρ, p_x, p_y, p_z] (m = 1,
/// without the 1/2π). Parallel over x planes: particles are bucketed by the first x plane of
/// their window, and each plane gathers from the p buckets that reach it, so no two threads
/// write the same cell and the sum order is fixed.
fn deposit(state: &ParticleState, window: Window, m: usize) -> Vec<[f64; 4]> {
    let p = window.order();
    let l = state.box_length;
    let scale = m as f64 / l;
    let mi = m as i64;
    // Counting sort by first x plane, copying (scaled wrapped position, velocity) into bucket
    // order: each plane then reads its particles from contiguous memory. (Reading them through
    // an index array instead costs two cache misses per particle and plane, which made the
    // deposit slower than the whole direct sum at N = 10⁶.) Wrapping first keeps every stencil
    // index in [−2, M + 1], so any state, even one with unwrapped coordinates, deposits safely.
    let scaled: Vec<DVec3> = state
        .positions
        .iter()
        .map(|x| wrap_position(*x, l) * scale)
        .collect();
    let start_x: Vec<usize> = scaled
        .iter()
        .map(|x| stencil(window, x.x).0.rem_euclid(mi) as usize)
        .collect();
    let mut offsets = vec![0usize; m + 1];
    for &s in &start_x {
        offsets[s + 1] += 1;
    }
    for i in 0..m {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut sorted = vec![(DVec3::ZERO, DVec3::ZERO); state.n()];
    for ((&s, x), u) in start_x.iter().zip(&scaled).zip(&state.velocities) {
        sorted[fill[s]] = (*x, *u);
        fill[s] += 1;
    }
    drop(scaled);

    let mut cells = vec![[0.0f64; 4]; m * m * m];
    cells
        .par_chunks_mut(m * m)
        .enumerate()
        .for_each(|(ix, plane)| {
            for o in 0..p {
                let bucket = (ix + m - o) % m;
                for &(x, u) in &sorted[offsets[bucket]..offsets[bucket + 1]] {
                    let wx = stencil(window, x.x).1[o];
                    let (sy, wy) = stencil(window, x.y);
                    let (sz, wz) = stencil(window, x.z);
                    // Stencil starts lie in [−2, M] for coordinates in [0, M]: one conditional
                    // add or subtract wraps them, where rem_euclid would cost a division per cell.
                    let wrap = |i: i64| -> usize {
                        (if i < 0 {
                            i + mi
                        } else if i >= mi {
                            i - mi
                        } else {
                            i
                        }) as usize
                    };
                    let iz_of: [usize; 4] = std::array::from_fn(|d| wrap(sz + d as i64));
                    for (dy, &wyv) in wy.iter().enumerate().take(p) {
                        let iy = wrap(sy + dy as i64);
                        let wxy = wx * wyv;
                        for (dz, &wzv) in wz.iter().enumerate().take(p) {
                            let iz = iz_of[dz];
                            let w = wxy * wzv;
                            let cell = &mut plane[iy * m + iz];
                            cell[0] += w;
                            cell[1] += w * u.x;
                            cell[2] += w * u.y;
                            cell[3] += w * u.z;
                        }
                    }
                }
            }
        });
    cells
}

/// The unnormalised 3-D transform F(n) = Σ_m G(m) exp(+2πi n·m/M) (rustfft's "inverse"
/// direction, matching the sign of paper Eqs. 2–3) of an M³ grid laid out (x, y, z) with z
/// contiguous, pruned to the modes −S ≤ n_α ≤ S that the shells need. Each axis is a full
/// rustfft transform of length M; after each one only the 2S + 1 wanted frequencies are kept,
/// so the second and third axes work on (2S + 1)/M of the data. (A full 3-D FFT of 64³ points
/// costs more than the deposit of 10⁴ particles, and all but 9³ of its outputs were thrown away.)
/// Returns w³ values, w = 2S + 1, indexed ((a + S)·w + (b + S))·w + (c + S).
fn pruned_fft3(mut data: Vec<Complex64>, m: usize, shells: usize) -> Vec<Complex64> {
    let fft: Arc<dyn Fft<f64>> = FftPlanner::<f64>::new().plan_fft_inverse(m);
    let scratch_len = fft.get_inplace_scratch_len();
    let w = 2 * shells + 1;
    let wanted: Vec<usize> = (-(shells as i64)..=shells as i64)
        .map(|n| n.rem_euclid(m as i64) as usize)
        .collect();
    let zero = Complex64::new(0.0, 0.0);
    // Axis z: every row, in place.
    data.par_chunks_mut(m).for_each_init(
        || vec![zero; scratch_len],
        |scratch, row| fft.process_with_scratch(row, scratch),
    );
    // Axis y, per x plane: gather the column (fixed z frequency), transform, keep w frequencies.
    // Output laid out [ix][jy][jz].
    let mut reduced = vec![zero; m * w * w];
    reduced
        .par_chunks_mut(w * w)
        .zip(data.par_chunks(m * m))
        .for_each_init(
            || (vec![zero; m], vec![zero; scratch_len]),
            |(line, scratch), (out, plane)| {
                for (jz, &kz) in wanted.iter().enumerate() {
                    for (iy, v) in line.iter_mut().enumerate() {
                        *v = plane[iy * m + kz];
                    }
                    fft.process_with_scratch(line, scratch);
                    for (jy, &ky) in wanted.iter().enumerate() {
                        out[jy * w + jz] = line[ky];
                    }
                }
            },
        );
    drop(data);
    // Axis x: w² lines of length M.
    let mut result = vec![zero; w * w * w];
    let mut line = vec![zero; m];
    let mut scratch = vec![zero; scratch_len];
    for jyz in 0..w * w {
        for (ix, v) in line.iter_mut().enumerate() {
            *v = reduced[ix * w * w + jyz];
        }
        fft.process_with_scratch(&mut line, &mut scratch);
        for (jx, &kx) in wanted.iter().enumerate() {
            result[jx * w * w + jyz] = line[kx];
        }
    }
    result
}

/// Amplitudes of the half-space modes of shells 1..=`shells` by the mesh method on a `grid`³ grid.
pub fn amplitudes(
    state: &ParticleState,
    shells: usize,
    window: Window,
    grid: usize,
) -> Result<ModeAmplitudes, SpectraError> {
    let m = grid;
    if m <= 2 * shells {
        return Err(SpectraError::GridTooCoarse {
            grid,
            shells,
            min: 2 * shells,
        });
    }
    let cells = deposit(state, window, m);
    let a: Vec<Complex64> = cells.iter().map(|c| Complex64::new(c[0], c[1])).collect();
    let b: Vec<Complex64> = cells.iter().map(|c| Complex64::new(c[2], c[3])).collect();
    drop(cells);
    let a = pruned_fft3(a, m, shells);
    let b = pruned_fft3(b, m, shells);

    let modes = modes::half_modes(shells);
    let (s, w) = (shells as i32, 2 * shells + 1);
    let index = |n: [i32; 3]| -> usize {
        let o = |c: i32| (c + s) as usize;
        (o(n[0]) * w + o(n[1])) * w + o(n[2])
    };
    let half_i = Complex64::new(0.0, 0.5);
    let mut rho = Vec::with_capacity(modes.len());
    let mut p = Vec::with_capacity(modes.len());
    for &n in &modes {
        let (ip, im) = (index(n), index([-n[0], -n[1], -n[2]]));
        let w: f64 = n.iter().map(|&c| window_transform(window, c, m)).product();
        let f = PREFACTOR / w;
        // A = (F(k) + conj F(−k))/2, B = (F(k) − conj F(−k))/(2i) = −(i/2)(F(k) − conj F(−k)).
        let (fa, fa_m) = (a[ip], a[im].conj());
        let (fb, fb_m) = (b[ip], b[im].conj());
        rho.push((fa + fa_m) * 0.5 * f);
        p.push([
            -(fa - fa_m) * half_i * f,
            (fb + fb_m) * 0.5 * f,
            -(fb - fb_m) * half_i * f,
        ]);
    }
    Ok(ModeAmplitudes {
        box_length: state.box_length,
        shells,
        modes,
        rho,
        p,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_window_distributes_unit_weight() {
        for window in [Window::Cic, Window::Tsc, Window::Pcs] {
            for u in [0.0, 0.25, 0.5, 0.999, 3.7] {
                let (_, w) = stencil(window, u);
                let sum: f64 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-14, "{window:?} {u}");
                // The first moment puts the centre of mass at the particle.
                let (s, w) = stencil(window, u);
                let centre: f64 = w
                    .iter()
                    .enumerate()
                    .map(|(i, w)| (s as f64 + i as f64) * w)
                    .sum();
                assert!((centre - u).abs() < 1e-12, "{window:?} {u}");
            }
        }
    }
}
