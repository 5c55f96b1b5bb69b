//! Direct sums over particles for the mode amplitudes ρ̂(k), p̂(k): the phase-table method, the
//! first-shell sum of the dense growth samples, and their naive control.
//!
//! Phase tables: for each particle and axis, one complex exponential e = exp(2πi x/L) and its
//! powers e^n for |n| ≤ S by repeated multiplication; exp(i k·x) for k = 2π(a, b, c)/L is then
//! the product of three table entries. That replaces 2·H sin/cos evaluations per particle
//! (H modes) by 3 exponentials and two complex products per mode. The exponentials come from
//! [`cis_turns`]' polynomial, four particles per vector (within a few ulp of libm's sin and cos,
//! which cost ~130 instructions a call and did not vectorise: 14% of the sum, issue 25 item 2).
//!
//! The kernel ([`amplitudes`]) is laid out for vectors without changing a single rounding:
//! - the tables and the products e_x^a e_y^b of the pairs (a, b) the modes use are formed four
//!   particles at a time, one per vector lane (the exponentials, the powers and the products are
//!   the same operations in every lane), and written to each particle's row, the pairs in order
//!   of a² + b² ((0, 0) first); the modes of one c ("a column") are then those whose (a, b) come
//!   first in that order, so a column's products are consecutive entries of split real/imaginary
//!   arrays, multiplied by one e_z^c, and its accumulators consecutive slots (columns padded to
//!   whole vectors of [`LANES`] modes; the padding slots are thrown away; 140 slots for the 128
//!   modes of S = 4);
//! - every mode still adds its particles' terms one after another in particle order, with the
//!   operations of the per-particle loop it replaced ((e_x^a·e_y^b)·e_z^c, then the term and its
//!   three velocity multiples), so the amplitudes are the same bits as that loop's (the unit
//!   tests keep it as the control). A block of [`BLOCK`] particles is
//!   added to a vector of accumulators while it sits in registers;
//! - on x86-64 CPUs with AVX2 the same code is compiled for 256-bit vectors (no FMA: Rust never
//!   contracts a·b + c, so the bits do not depend on the CPU).
//!
//! [`first_shell_amplitudes`] is the cheap sum of shell 1 alone, taken every cpp by the growth
//! sampler: no tables, the same three exponentials ([`cis_turns`]) and particles in vector lanes.
//! It agrees with [`amplitudes`] to round-off, not bit for bit (its sums run over lanes).
//! [`first_shell_amplitudes_weighted`] adds one more density (a weight of each particle's
//! velocity: the sampler's energy density) to that one pass.
//!
//! The mode lists and the layout of each S are built once and kept (a sort of the modes cost
//! more than a first-shell sum over two thousand particles).

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::{modes, ModeAmplitudes};
use crate::state::ParticleState;
use glam::DVec3;

/// Particles per parallel work item. Partial sums are added in chunk order, so results do not
/// depend on the number of threads (reproducible runs from reproducible seeds).
const CHUNK: usize = 2048;

/// Modes per vector of the phase-table kernel (four f64: one AVX2 register, two SSE2 ones).
const LANES: usize = 4;

/// Particles added to one vector of accumulators while it is held in registers: the eight
/// accumulator vectors are loaded and stored once per block instead of once per particle.
const BLOCK: usize = 32;

/// The eight sums of [`LANES`] slots: ρ re, ρ im, p_x re, p_x im, p_y re, p_y im, p_z re, p_z im.
type Sums = [[f64; LANES]; 8];

/// (m/2π) with m = 1: the prefactor of paper Eqs. 2–3.
pub(crate) const PREFACTOR: f64 = 1.0 / (2.0 * std::f64::consts::PI);

/// The modes sharing one c: their (a, b) are a prefix of [`Layout::pair_rect`] (from its second
/// entry where c ≤ 0, (0, 0) being valid only for c > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Column {
    /// z-table index c + S of the column's factor e_z^c.
    z: usize,
    /// Index in [`Layout::pairs`] of the column's first (a, b).
    pair: usize,
    /// First accumulator slot.
    slot: usize,
    /// Vectors of [`LANES`] slots (the column's modes, padded).
    vectors: usize,
}

/// The half-space modes of S shells arranged for the kernel.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    /// Shells S.
    s: usize,
    /// Entries of one axis's table, 2S + 1 (n = −S..=S at index n + S).
    width: usize,
    /// The table indices (a + S, b + S) of each pair (a, b) whose products e_x^a e_y^b the
    /// columns read, the pairs ordered by a² + b² ((0, 0) first), so that the (a, b) of any c
    /// are a prefix.
    pairs: Vec<(usize, usize)>,
    /// Length of a particle's row of products (re or im): the pairs, then zeros, so that a
    /// column's padded last vector reads finite values.
    pair_width: usize,
    columns: Vec<Column>,
    /// Accumulator slots (modes plus padding).
    slots: usize,
    /// Slot of each mode of [`modes::half_modes`], in its order.
    slot_of_mode: Vec<usize>,
}

impl Layout {
    fn new(shells: usize, modes: &[modes::Mode]) -> Self {
        let s = shells as i32;
        let width = 2 * shells + 1;
        let mut keys: Vec<[i32; 2]> = Vec::new();
        for m in modes {
            if !keys.contains(&[m[0], m[1]]) {
                keys.push([m[0], m[1]]);
            }
        }
        if !keys.contains(&[0, 0]) {
            keys.push([0, 0]);
        }
        // Stable: ties keep the modes' order; (0, 0) is the only pair of norm 0.
        keys.sort_by_key(|k| k[0] * k[0] + k[1] * k[1]);
        let mut columns = Vec::new();
        let mut slot = 0;
        for c in -s..=s {
            let pair = usize::from(c <= 0);
            let end = keys
                .iter()
                .position(|k| k[0] * k[0] + k[1] * k[1] + c * c > s * s)
                .unwrap_or(keys.len());
            if end <= pair {
                continue;
            }
            let vectors = (end - pair).div_ceil(LANES);
            columns.push(Column {
                z: (c + s) as usize,
                pair,
                slot,
                vectors,
            });
            slot += vectors * LANES;
        }
        let slot_of_mode = modes
            .iter()
            .map(|m| {
                let col = columns.iter().find(|col| col.z == (m[2] + s) as usize);
                let col = col.expect("every mode's c has a column");
                let at = keys.iter().position(|k| *k == [m[0], m[1]]).unwrap();
                col.slot + at - col.pair
            })
            .collect();
        Layout {
            s: shells,
            width,
            pair_width: (keys.len() + LANES).next_multiple_of(LANES),
            pairs: keys
                .iter()
                .map(|k| ((k[0] + s) as usize, (k[1] + s) as usize))
                .collect(),
            columns,
            slots: slot,
            slot_of_mode,
        }
    }
}

/// The layout of S shells, built once for every S up to [`super::MAX_SHELLS`] (`None` above).
fn kept_layout(shells: usize) -> Option<&'static Layout> {
    const KEPT: usize = super::MAX_SHELLS;
    static LAYOUTS: [std::sync::OnceLock<Layout>; KEPT] =
        [const { std::sync::OnceLock::new() }; KEPT];
    let slot = LAYOUTS.get(shells.checked_sub(1)?)?;
    Some(slot.get_or_init(|| Layout::new(shells, &modes::half_modes(shells))))
}

/// Amplitudes of the half-space modes of shells 1..=`shells` by phase tables (exact to round-off).
pub fn amplitudes(state: &ParticleState, shells: usize) -> ModeAmplitudes {
    let modes = modes::half_modes(shells);
    let built;
    let layout = match kept_layout(shells) {
        Some(kept) => kept,
        None => {
            built = Layout::new(shells, &modes);
            &built
        }
    };
    let inv_l = 1.0 / state.box_length;
    let partials: Vec<Vec<[Complex64; 4]>> = state
        .positions
        .par_chunks(CHUNK)
        .zip(state.velocities.par_chunks(CHUNK))
        .map(|(xs, us)| {
            let acc = chunk_sums(layout, inv_l, xs, us);
            layout
                .slot_of_mode
                .iter()
                .map(|&slot| {
                    let (v, l) = (&acc[slot / LANES], slot % LANES);
                    [0, 1, 2, 3].map(|c| Complex64::new(v[2 * c][l], v[2 * c + 1][l]))
                })
                .collect()
        })
        .collect();
    finish(state, shells, modes, partials)
}

/// One chunk's sums, on the best vectors this CPU has (the same bits on every path).
fn chunk_sums(layout: &Layout, inv_l: f64, xs: &[DVec3], us: &[DVec3]) -> Vec<Sums> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked on the line above.
        return unsafe { chunk_sums_avx2(layout, inv_l, xs, us) };
    }
    chunk_sums_portable(layout, inv_l, xs, us)
}

/// [`chunk_kernel`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn chunk_sums_avx2(layout: &Layout, inv_l: f64, xs: &[DVec3], us: &[DVec3]) -> Vec<Sums> {
    chunk_kernel(layout, inv_l, xs, us)
}

/// [`chunk_kernel`] for the target's baseline (SSE2 on x86-64).
fn chunk_sums_portable(layout: &Layout, inv_l: f64, xs: &[DVec3], us: &[DVec3]) -> Vec<Sums> {
    chunk_kernel(layout, inv_l, xs, us)
}

/// The sums of one chunk of particles, one [`Sums`] per vector of slots (slot j in lane j % LANES
/// of vector j / LANES); `inv_l` = 1/L.
#[inline(always)]
fn chunk_kernel(layout: &Layout, inv_l: f64, xs: &[DVec3], us: &[DVec3]) -> Vec<Sums> {
    let (s, width, pw) = (layout.s, layout.width, layout.pair_width);
    assert!(layout.pairs.iter().all(|&(a, b)| a < width && b < width));
    let mut acc = vec![[[0.0; LANES]; 8]; layout.slots / LANES];
    // One row per particle of the block: its products e_x^a e_y^b (re, then im, `pw` each) and
    // its z table (re, then im).
    let row = 2 * pw + 2 * width;
    let mut rows = vec![0.0; BLOCK * row];
    // The three axes' tables of four particles (one per lane): [axis][re, im][n + S].
    let mut tables: [[Vec<[f64; LANES]>; 2]; 3] =
        std::array::from_fn(|_| [vec![[0.0; LANES]; width], vec![[0.0; LANES]; width]]);
    // The pairs' products of four particles, [pair][lane] (zeros past the pairs).
    let (mut xy_re, mut xy_im) = (vec![[0.0; LANES]; pw], vec![[0.0; LANES]; pw]);
    let pairs = layout.pairs.len();
    for (bx, bu) in xs.chunks(BLOCK).zip(us.chunks(BLOCK)) {
        let e = block_exponentials(inv_l, bx);
        // The tables and the products of the pairs, four particles at a time in vector lanes
        // (Complex64's operations, lane by lane), then each lane's values into its particle's
        // row, where the columns read them a vector of pairs at a time.
        for (g, quad) in rows
            .chunks_mut(LANES * row)
            .take(bx.len().div_ceil(LANES))
            .enumerate()
        {
            let lanes = g * LANES..(g + 1) * LANES;
            for (axis, [re, im]) in tables.iter_mut().enumerate() {
                let er: &[f64; LANES] = e[axis][0][lanes.clone()].try_into().unwrap();
                let ei: &[f64; LANES] = e[axis][1][lanes.clone()].try_into().unwrap();
                powers((*er, *ei), s, re, im);
            }
            let [[x_re, x_im], [y_re, y_im], [z_re, z_im]] = &tables;
            for ((&(a, b), pr), pi) in layout.pairs.iter().zip(&mut xy_re).zip(&mut xy_im) {
                let (xr, xi, yr, yi) = (&x_re[a], &x_im[a], &y_re[b], &y_im[b]);
                *pr = std::array::from_fn(|l| xr[l] * yr[l] - xi[l] * yi[l]);
                *pi = std::array::from_fn(|l| xr[l] * yi[l] + xi[l] * yr[l]);
            }
            // Into the rows: four pairs of four lanes at a time, a 4×4 transpose (the lane of
            // every load and store known at compile time: a lane chosen at run time cost a
            // spill to the stack per value).
            let valid = (bx.len() - g * LANES).min(LANES);
            let mut each = quad.chunks_exact_mut(row);
            let rs: [&mut [f64]; LANES] = std::array::from_fn(|_| each.next().unwrap());
            let transposed = |v: &[[f64; LANES]]| -> [[f64; LANES]; LANES] {
                let v: &[[f64; LANES]; LANES] = v.try_into().unwrap();
                std::array::from_fn(|l| std::array::from_fn(|i| v[i][l]))
            };
            for k in (0..pairs).step_by(LANES) {
                let (t_re, t_im) = (
                    transposed(&xy_re[k..k + LANES]),
                    transposed(&xy_im[k..k + LANES]),
                );
                for l in 0..LANES {
                    if l < valid {
                        rs[l][k..k + LANES].copy_from_slice(&t_re[l]);
                        rs[l][pw + k..pw + k + LANES].copy_from_slice(&t_im[l]);
                    }
                }
            }
            for (n, (t_re, t_im)) in z_re.iter().zip(z_im).enumerate() {
                for l in 0..LANES {
                    if l < valid {
                        (rs[l][2 * pw + n], rs[l][2 * pw + width + n]) = (t_re[l], t_im[l]);
                    }
                }
            }
        }
        for col in &layout.columns {
            for q in 0..col.vectors {
                let v = col.slot / LANES + q;
                let o = col.pair + q * LANES;
                let mut a = acc[v];
                for (r, u) in rows.chunks_exact(row).zip(bu) {
                    let xr: &[f64; LANES] = r[o..o + LANES].try_into().unwrap();
                    let xi: &[f64; LANES] = r[pw + o..pw + o + LANES].try_into().unwrap();
                    let (zr, zi) = (r[2 * pw + col.z], r[2 * pw + width + col.z]);
                    for l in 0..LANES {
                        // (xr + i xi)(zr + i zi), as Complex64's product forms it.
                        let pr = xr[l] * zr - xi[l] * zi;
                        let pi = xr[l] * zi + xi[l] * zr;
                        a[0][l] += pr;
                        a[1][l] += pi;
                        a[2][l] += pr * u.x;
                        a[3][l] += pi * u.x;
                        a[4][l] += pr * u.y;
                        a[5][l] += pi * u.y;
                        a[6][l] += pr * u.z;
                        a[7][l] += pi * u.z;
                    }
                }
                acc[v] = a;
            }
        }
    }
    acc
}

/// exp(2πi x_axis/L) of each particle of a block, [axis][re, im][particle] ([`BLOCK`] entries;
/// those past the block's particles are exp(0)), four particles per vector ([`cis_lanes`]).
#[inline(always)]
fn block_exponentials(inv_l: f64, xs: &[DVec3]) -> [[[f64; BLOCK]; 2]; 3] {
    let mut e = [[[0.0; BLOCK]; 2]; 3];
    for (g, quad) in xs.chunks(LANES).enumerate() {
        let lanes = g * LANES..(g + 1) * LANES;
        for (axis, e) in e.iter_mut().enumerate() {
            let t: [f64; LANES] =
                std::array::from_fn(|l| quad.get(l).map_or(0.0, |x| x[axis] * inv_l));
            let (c, s) = cis_lanes(t);
            e[0][lanes.clone()].copy_from_slice(&c);
            e[1][lanes.clone()].copy_from_slice(&s);
        }
    }
    e
}

/// The phase tables of one axis for W particles (one per lane), split re/im: e^n at index
/// n + S for |n| ≤ S, from e = (re, im), by repeated multiplication and conjugation
/// (Complex64's product and `conj`, operation for operation: the bits of the per-particle loop
/// this kernel replaced).
#[inline(always)]
fn powers<const W: usize>(
    e: ([f64; W], [f64; W]),
    s: usize,
    re: &mut [[f64; W]],
    im: &mut [[f64; W]],
) {
    let (er, ei) = e;
    (re[s], im[s]) = ([1.0; W], [0.0; W]);
    for n in 1..=s {
        let (pr, pi) = (re[s + n - 1], im[s + n - 1]);
        re[s + n] = std::array::from_fn(|l| pr[l] * er[l] - pi[l] * ei[l]);
        im[s + n] = std::array::from_fn(|l| pr[l] * ei[l] + pi[l] * er[l]);
        re[s - n] = re[s + n];
        im[s - n] = im[s + n].map(|v| -v);
    }
}

/// exp(2πi t) for a position in turns t (= x/L), accurate to a few ulp, from polynomials that
/// compile to vector code (no branch, no table, no libm call): t is reduced to the nearest
/// quarter turn m/4 (m mod 4 taken from m − 4·round(m/4) ∈ {−2, …, 2}), the rest r ∈ [−⅛, ⅛]
/// turn gives θ = 2πr ∈ [−π/4, π/4], where the Taylor series of cos θ to θ¹⁶ and of sin θ to θ¹⁵
/// leave remainders below 3·10⁻¹⁸ and 10⁻¹⁶·|sin θ|; the quarter turn rotates the result exactly
/// (its cos and sin, 0 or ±1, come from exact polynomials in m). Exact reduction for |t| < 2⁴⁹,
/// beyond which f64 no longer resolves a particle's phase anyway.
pub fn cis_turns(t: f64) -> (f64, f64) {
    let (c, s) = cis_lanes([t]);
    (c[0], s[0])
}

/// [`cis_turns`] of W values at once, each step written over the lanes so that it compiles to
/// vector instructions.
#[inline(always)]
fn cis_lanes<const W: usize>(t: [f64; W]) -> ([f64; W], [f64; W]) {
    // Adding and subtracting 1.5·2⁵² rounds to the nearest integer for |y| < 2⁵¹.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // 1/n! for the series of cos (even n) and sin (odd n).
    const C: [f64; 9] = [
        1.0,
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
    ];
    const S: [f64; 8] = [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
    ];
    let m = t.map(|t| (4.0 * t + ROUND) - ROUND);
    let theta: [f64; W] =
        std::array::from_fn(|l| 2.0 * std::f64::consts::PI * (t[l] - 0.25 * m[l]));
    let z = theta.map(|x| x * x);
    let mut cos = [C[8]; W];
    for c in C[..8].iter().rev() {
        cos = std::array::from_fn(|l| cos[l] * z[l] + c);
    }
    let mut sin = [S[7]; W];
    for c in S[..7].iter().rev() {
        sin = std::array::from_fn(|l| sin[l] * z[l] + c);
    }
    let sin: [f64; W] = std::array::from_fn(|l| sin[l] * theta[l]);
    // The quarter turns q = m mod 4 as q' = m − 4·round(m/4) ∈ {−2, …, 2}: cos(πq'/2) =
    // (6 − 7q'² + q'⁴)/6 and sin(πq'/2) = q'(4 − q'²)/3, exact for these integers.
    let q = m.map(|m| m - 4.0 * ((0.25 * m + ROUND) - ROUND));
    let q2 = q.map(|q| q * q);
    let cq: [f64; W] = std::array::from_fn(|l| (6.0 - 7.0 * q2[l] + q2[l] * q2[l]) / 6.0);
    let sq: [f64; W] = std::array::from_fn(|l| q[l] * (4.0 - q2[l]) / 3.0);
    (
        std::array::from_fn(|l| cq[l] * cos[l] - sq[l] * sin[l]),
        std::array::from_fn(|l| cq[l] * sin[l] + sq[l] * cos[l]),
    )
}

/// Particles per lane group of [`first_shell_amplitudes`].
const SHELL1_LANES: usize = 4;

/// Amplitudes of shell 1 alone (the half-space modes (0,0,1), (0,1,0), (1,0,0), as
/// [`amplitudes`]`(state, 1)` orders them), cheaply: the growth sampler takes them every cpp.
/// Each mode's phase is one exponential, exp(2πi x_axis/L), from [`cis_turns`]; particles sit in
/// [`SHELL1_LANES`] lanes whose sums are added at the end of each chunk, lane by lane (a fixed
/// order: reproducible, independent of the threads). Equal to [`amplitudes`] to round-off.
pub fn first_shell_amplitudes(state: &ParticleState) -> ModeAmplitudes {
    first_shell_sums::<false>(state, &|_| 0.0).0
}

/// [`first_shell_amplitudes`] and, in the same pass over the particles (the same exponentials),
/// the amplitudes of one more density, (1/2π) Σ_j q(u_j) e^{ik·x_j} for a per-particle weight
/// q of the velocity (the prefactor as ρ̂'s), one per mode: what the dense growth sampler's energy
/// density ε(k) needs (`finite_k::fields::first_shell_fields`), which took a second shell-1 pass
/// over a copy of the positions before. Both results are the bits of the separate passes:
/// `first_shell_amplitudes(state)`, and the x-current p̂_x of `first_shell_amplitudes` of the
/// state whose x-velocities are q(u_j) (the same products added in the same order;
/// tests/all/first_shell_weighted.rs).
pub fn first_shell_amplitudes_weighted(
    state: &ParticleState,
    q: &(impl Fn(DVec3) -> f64 + Sync),
) -> (ModeAmplitudes, Vec<Complex64>) {
    first_shell_sums::<true>(state, q)
}

/// The sums of [`first_shell_amplitudes_weighted`]; without `WEIGHTED` the weight's sums are
/// neither formed nor returned whole (zeros).
fn first_shell_sums<const WEIGHTED: bool>(
    state: &ParticleState,
    q: &(impl Fn(DVec3) -> f64 + Sync),
) -> (ModeAmplitudes, Vec<Complex64>) {
    let inv_l = 1.0 / state.box_length;
    let partials: Vec<Vec<[Complex64; 5]>> = state
        .positions
        .par_chunks(CHUNK)
        .zip(state.velocities.par_chunks(CHUNK))
        .map(|(xs, us)| first_shell_chunk::<WEIGHTED>(inv_l, xs, us, q))
        .collect();
    let mut weighted = [Complex64::new(0.0, 0.0); 3];
    for part in &partials {
        for (t, p) in weighted.iter_mut().zip(part) {
            *t += p[4];
        }
    }
    let four = partials
        .iter()
        .map(|part| part.iter().map(|p| [p[0], p[1], p[2], p[3]]).collect())
        .collect();
    let amps = finish(state, 1, modes::half_modes(1), four);
    (amps, weighted.iter().map(|t| t * PREFACTOR).collect())
}

/// One chunk of [`first_shell_sums`], on the best vectors this CPU has.
fn first_shell_chunk<const WEIGHTED: bool>(
    inv_l: f64,
    xs: &[DVec3],
    us: &[DVec3],
    q: &impl Fn(DVec3) -> f64,
) -> Vec<[Complex64; 5]> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked on the line above.
        return unsafe { first_shell_avx2::<WEIGHTED>(inv_l, xs, us, q) };
    }
    first_shell_kernel::<WEIGHTED>(inv_l, xs, us, q)
}

/// [`first_shell_kernel`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn first_shell_avx2<const WEIGHTED: bool>(
    inv_l: f64,
    xs: &[DVec3],
    us: &[DVec3],
    q: &impl Fn(DVec3) -> f64,
) -> Vec<[Complex64; 5]> {
    first_shell_kernel::<WEIGHTED>(inv_l, xs, us, q)
}

/// The sums of one chunk for the modes z, y, x (the order of `half_modes(1)`): ρ, p_x, p_y, p_z
/// and the weight q's density (zero without `WEIGHTED`).
#[inline(always)]
fn first_shell_kernel<const WEIGHTED: bool>(
    inv_l: f64,
    xs: &[DVec3],
    us: &[DVec3],
    q: &impl Fn(DVec3) -> f64,
) -> Vec<[Complex64; 5]> {
    const W: usize = SHELL1_LANES;
    // acc[mode][component][lane]; components as in [`Sums`], then the weight's re, im.
    let mut acc = [[[0.0; W]; 10]; 3];
    let whole = xs.len() / W * W;
    for (x, u) in xs[..whole].chunks_exact(W).zip(us[..whole].chunks_exact(W)) {
        let lane = |l: usize| (x[l], u[l]);
        let qs = if WEIGHTED {
            std::array::from_fn(|l| q(u[l]))
        } else {
            [0.0; W]
        };
        first_shell_add::<W, WEIGHTED>(&mut acc, inv_l, std::array::from_fn(lane), None, qs);
    }
    if whole < xs.len() {
        // Lanes past the end of the chunk: position and velocity 0, weight 0 (a weight of 1
        // leaves a term's bits as they are, so the whole groups above need none), q 0 (as the
        // x-velocity 0 of a separate pass's padding: the same signed zeros).
        let (x, u) = (&xs[whole..], &us[whole..]);
        let lane = |l: usize| {
            x.get(l)
                .zip(u.get(l))
                .map_or_else(Default::default, |(x, u)| (*x, *u))
        };
        let w = std::array::from_fn(|l| if l < x.len() { 1.0 } else { 0.0 });
        let qs = std::array::from_fn(|l| match u.get(l) {
            Some(&u) if WEIGHTED => q(u),
            _ => 0.0,
        });
        first_shell_add::<W, WEIGHTED>(&mut acc, inv_l, std::array::from_fn(lane), Some(w), qs);
    }
    acc.iter()
        .map(|a| {
            let sum = |c: usize| a[c].iter().sum::<f64>();
            [0, 1, 2, 3, 4].map(|c| Complex64::new(sum(2 * c), sum(2 * c + 1)))
        })
        .collect()
}

/// Add W particles (position, velocity) to the first-shell sums `acc`, each term weighted by
/// `w` where given (the padded lanes of a chunk's last group), and, with `WEIGHTED`, the
/// particles' weights `q` to the last two components (as a separate pass would add them as the
/// x-velocities: the same products).
#[inline(always)]
fn first_shell_add<const W: usize, const WEIGHTED: bool>(
    acc: &mut [[[f64; W]; 10]; 3],
    inv_l: f64,
    lanes: [(DVec3, DVec3); W],
    w: Option<[f64; W]>,
    q: [f64; W],
) {
    let ux: [f64; W] = lanes.map(|p| p.1.x);
    let uy: [f64; W] = lanes.map(|p| p.1.y);
    let uz: [f64; W] = lanes.map(|p| p.1.z);
    let coords = [
        lanes.map(|p| p.0.z * inv_l),
        lanes.map(|p| p.0.y * inv_l),
        lanes.map(|p| p.0.x * inv_l),
    ];
    for (a, t) in acc.iter_mut().zip(coords) {
        let (mut re, mut im) = cis_lanes(t);
        if let Some(w) = w {
            re = std::array::from_fn(|l| re[l] * w[l]);
            im = std::array::from_fn(|l| im[l] * w[l]);
        }
        for l in 0..W {
            let (re, im) = (re[l], im[l]);
            a[0][l] += re;
            a[1][l] += im;
            a[2][l] += re * ux[l];
            a[3][l] += im * ux[l];
            a[4][l] += re * uy[l];
            a[5][l] += im * uy[l];
            a[6][l] += re * uz[l];
            a[7][l] += im * uz[l];
            if WEIGHTED {
                a[8][l] += re * q[l];
                a[9][l] += im * q[l];
            }
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_state(n: usize, l: f64, seed: u64) -> ParticleState {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut v = || DVec3::new(rng.random(), rng.random(), rng.random());
        let positions = (0..n).map(|_| v() * l).collect();
        let velocities = (0..n).map(|_| v() * 2.0 - DVec3::ONE).collect();
        ParticleState {
            box_length: l,
            positions,
            velocities,
        }
    }

    /// The phase-table sum as it was written before the vector layout (per particle, every
    /// mode's three table entries multiplied and added in turn), its exponentials from
    /// [`cis_turns`]: the kernel must give its bits.
    fn per_particle(state: &ParticleState, shells: usize) -> ModeAmplitudes {
        let modes = modes::half_modes(shells);
        let s = shells as i32;
        let width = (2 * s + 1) as usize;
        let inv_l = 1.0 / state.box_length;
        let partials = state
            .positions
            .chunks(CHUNK)
            .zip(state.velocities.chunks(CHUNK))
            .map(|(xs, us)| {
                let mut acc = vec![[Complex64::new(0.0, 0.0); 4]; modes.len()];
                let mut table = vec![Complex64::new(0.0, 0.0); 3 * width];
                for (x, u) in xs.iter().zip(us) {
                    for (axis, &coord) in x.to_array().iter().enumerate() {
                        let centre = axis * width + s as usize;
                        let (re, im) = cis_turns(coord * inv_l);
                        let e = Complex64::new(re, im);
                        table[centre] = Complex64::new(1.0, 0.0);
                        for n in 1..=s as usize {
                            table[centre + n] = table[centre + n - 1] * e;
                            table[centre - n] = table[centre + n].conj();
                        }
                    }
                    for (a, m) in acc.iter_mut().zip(&modes) {
                        let at = |axis: usize| table[axis * width + (m[axis] + s) as usize];
                        let phase = at(0) * at(1) * at(2);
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

    #[test]
    fn the_vector_layout_gives_the_per_particle_loop_bit_for_bit() {
        // Sizes across the lane (4), block (32) and chunk (2048) boundaries; shells 1–6.
        for (n, shells) in [(1, 1), (5, 2), (33, 3), (100, 4), (2048 + 37, 4), (300, 6)] {
            let state = random_state(n, 13.7, n as u64);
            let (fast, slow) = (amplitudes(&state, shells), per_particle(&state, shells));
            assert_eq!(fast, slow, "N = {n}, S = {shells}");
        }
    }

    #[test]
    fn the_avx2_and_baseline_kernels_give_the_same_bits() {
        let state = random_state(999, 21.0, 7);
        let modes = modes::half_modes(4);
        let layout = Layout::new(4, &modes);
        let inv_l = 1.0 / state.box_length;
        let (xs, us) = (&state.positions[..], &state.velocities[..]);
        let base = chunk_sums_portable(&layout, inv_l, xs, us);
        let best = chunk_sums(&layout, inv_l, xs, us);
        assert!(base.iter().flatten().flatten().any(|&x| x != 0.0));
        assert_eq!(base, best);
        let q = |u: DVec3| u.length_squared() - 1.0;
        assert_eq!(
            first_shell_kernel::<true>(inv_l, xs, us, &q),
            first_shell_chunk::<true>(inv_l, xs, us, &q)
        );
    }

    #[test]
    fn the_layout_covers_every_mode_once() {
        for shells in [1, 2, 4, 7] {
            let modes = modes::half_modes(shells);
            let layout = Layout::new(shells, &modes);
            let mut slots = layout.slot_of_mode.clone();
            slots.sort_unstable();
            slots.dedup();
            assert_eq!(slots.len(), modes.len());
            assert!(layout.slots < modes.len() + LANES * layout.columns.len());
            assert!(slots.iter().all(|&j| j < layout.slots));
            assert_eq!(kept_layout(shells), Some(&layout));
        }
        assert_eq!(kept_layout(0), None);
        assert_eq!(kept_layout(super::super::MAX_SHELLS + 1), None);
    }

    #[test]
    fn the_phase_tables_are_libms_phases_to_round_off() {
        // The kernel's tables (`block_exponentials`, then `powers`) against libm's cos and sin
        // of n·θ, θ = 2πx/L, for |n| ≤ S. Round-off, per entry e^n (R = |x|/L, |θ| ≤ 2πR):
        // - the table: t = x·(1/L) carries 2ε|t| (two roundings), i.e. 2ε|θ| of phase; the
        //   polynomial adds ≤ 4ε (`cis_turns_is_cos_and_sin_to_a_few_ulp`: its remainder and
        //   roundings, the quarter-turn rotation being exact); each of the n − 1 products of
        //   unit complex numbers adds ≤ √5·ε (Brent, Percival and Zimmermann's bound for the
        //   schoolbook product) and carries the factor's error along, so e^n is within
        //   n·(2|θ| + 4 + 3)ε;
        // - libm's side: (2π/L)·x carries 3ε|θ|, the product by n one more rounding, cos and sin
        //   one ulp: (4n|θ| + 1)ε.
        // Hence |Δ| ≤ (n·(6|θ| + 7) + 1)·ε. A wrong power, sign or axis is off by O(1).
        let mut rng = rand::rngs::StdRng::seed_from_u64(17);
        let mut worst: f64 = 0.0;
        for (n, l, shells) in [(1, 3.0, 1), (32, 27.6, 4), (37, 41.9, 4), (100, 200.0, 8)] {
            // Positions in the box and unwrapped by up to three boxes either side.
            let xs: Vec<DVec3> = (0..n)
                .map(|_| {
                    let mut c = || rng.random_range(-3.0..4.0) * l;
                    DVec3::new(c(), c(), c())
                })
                .collect();
            let w = 2 * shells + 1;
            let (mut re, mut im) = (vec![[0.0]; w], vec![[0.0]; w]);
            for block in xs.chunks(BLOCK) {
                let e = block_exponentials(1.0 / l, block);
                for (j, x) in block.iter().enumerate() {
                    for axis in 0..3 {
                        powers(([e[axis][0][j]], [e[axis][1][j]]), shells, &mut re, &mut im);
                        let theta = 2.0 * std::f64::consts::PI / l * x[axis];
                        for k in -(shells as i32)..=shells as i32 {
                            let (c, s) = ((k as f64 * theta).cos(), (k as f64 * theta).sin());
                            let i = (k + shells as i32) as usize;
                            let err = (re[i][0] - c).abs().max((im[i][0] - s).abs());
                            let n = k.unsigned_abs() as f64;
                            let allowed = (n * (6.0 * theta.abs() + 7.0) + 1.0) * f64::EPSILON;
                            assert!(
                                err <= allowed,
                                "L {l}, S {shells}, n {k}, θ {theta}: {err:e}"
                            );
                            worst = worst.max(err / allowed);
                        }
                    }
                }
            }
        }
        assert!(worst > 0.0, "the comparison must see some round-off");
    }

    #[test]
    fn cis_turns_is_cos_and_sin_to_a_few_ulp() {
        // libm's sin and cos of 2πt are within an ulp of the truth; the polynomial's remainders
        // are below 10⁻¹⁶ (cis_turns' documentation) and its ~20 roundings stay near 1 ulp, plus
        // the rounding of 2πt itself (|2πt|·ε, up to 2·10⁻¹⁵ at |t| = 3, in both).
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        let specials = [0.0, 0.125, -0.125, 0.25, 0.375, 0.5, -0.5, 0.75, 1.0, 2.999];
        for i in 0..200_000 {
            let t: f64 = if i < specials.len() {
                specials[i]
            } else {
                rng.random_range(-3.0..3.0)
            };
            let (c, s) = cis_turns(t);
            let th = 2.0 * std::f64::consts::PI * t;
            let err = (c - th.cos()).abs().max((s - th.sin()).abs());
            let allowed = 4.0 * f64::EPSILON * (1.0 + th.abs());
            assert!(err <= allowed, "t = {t}: {err:e} > {allowed:e}");
            worst = worst.max(err / (f64::EPSILON * (1.0 + th.abs())));
        }
        assert!(worst > 0.0, "the comparison must see some round-off");
        // The quarter turns are exact.
        assert_eq!(cis_turns(0.25), (0.0, 1.0));
        assert_eq!(cis_turns(-0.5), (-1.0, 0.0));
        assert_eq!(cis_turns(0.75), (0.0, -1.0));
    }

    #[test]
    fn the_first_shell_sum_is_the_direct_sum_to_round_off() {
        for n in [1, 3, 4, 5, 1000, 2048 + 5] {
            let state = random_state(n, 17.0, 11 + n as u64);
            let (fast, exact) = (first_shell_amplitudes(&state), amplitudes(&state, 1));
            assert_eq!(fast.modes, exact.modes);
            // Each term has |w| ≤ √3 (ρ: 1); N·ε·Σ|w| bounds the summation error of either
            // sum, and the phases differ by a few ulp (`cis_turns_is_cos_and_sin_to_a_few_ulp`).
            let tol = (n as f64 + 16.0) * f64::EPSILON * n as f64 * 3f64.sqrt() * PREFACTOR;
            for i in 0..3 {
                assert!((fast.rho[i] - exact.rho[i]).norm() <= tol, "N = {n}");
                for c in 0..3 {
                    assert!((fast.p[i][c] - exact.p[i][c]).norm() <= tol, "N = {n}");
                }
            }
        }
    }
}
