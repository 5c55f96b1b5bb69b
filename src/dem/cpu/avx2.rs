//! Four squared nearest-image distances at once in f64 with AVX2: the filter that the neighbour
//! build and the fused pass run before their scalar work, on x86-64 CPUs that have AVX2.
//!
//! Why: both loops test many pairs and keep few (the build keeps about one candidate in twenty,
//! the pass finds about one listed pair in ten in contact), and the scalar test, a nearest-image
//! fold with a branch per coordinate, was most of their cost. Here four positions are transposed
//! into x, y and z vectors and folded with compares and blends. The arithmetic is
//! [`crate::dem::real::minimum_image3`] and [`crate::dem::real::dot3`]'s, the same IEEE
//! operations in the same order, so each squared distance equals the scalar one bit for bit and
//! a filter built on it keeps exactly the pairs the scalar test keeps.

use std::arch::x86_64::*;

use crate::dem::real::Vec4;

/// The box for the fold: L, L/2 and −L/2 in every lane.
#[derive(Clone, Copy)]
pub struct Fold {
    l: __m256d,
    half_l: __m256d,
    minus_half_l: __m256d,
}

impl Fold {
    /// The fold of a cube of side `l` (`half_l` = l/2).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn new(l: f64, half_l: f64) -> Self {
        Self {
            l: _mm256_set1_pd(l),
            half_l: _mm256_set1_pd(half_l),
            minus_half_l: _mm256_set1_pd(-half_l),
        }
    }

    /// `minimum_image3`'s fold of one coordinate in four lanes: x − L above L/2, x + L below
    /// −L/2 (the two exclude each other), x otherwise (NaN included).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn fold(self, x: __m256d) -> __m256d {
        let above = _mm256_cmp_pd::<_CMP_GT_OQ>(x, self.half_l);
        let below = _mm256_cmp_pd::<_CMP_LT_OQ>(x, self.minus_half_l);
        let x_down = _mm256_blendv_pd(x, _mm256_sub_pd(x, self.l), above);
        _mm256_blendv_pd(x_down, _mm256_add_pd(x, self.l), below)
    }

    /// |nearest image of (a − b)|² in four lanes, from a's and b's coordinates as columns:
    /// `dot3(minimum_image3(sub3(a, b)))`, lane by lane.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn squared_distance(self, a: Columns, b: Columns) -> __m256d {
        let rx = self.fold(_mm256_sub_pd(a.x, b.x));
        let ry = self.fold(_mm256_sub_pd(a.y, b.y));
        let rz = self.fold(_mm256_sub_pd(a.z, b.z));
        // dot3's order: (x·x + y·y) + z·z.
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(rx, rx), _mm256_mul_pd(ry, ry)),
            _mm256_mul_pd(rz, rz),
        )
    }
}

/// The x, y and z coordinates of four positions, one vector each.
#[derive(Clone, Copy)]
pub struct Columns {
    x: __m256d,
    y: __m256d,
    z: __m256d,
}

impl Columns {
    /// One position in all four lanes.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn splat(p: Vec4<f64>) -> Self {
        Self {
            x: _mm256_set1_pd(p[0]),
            y: _mm256_set1_pd(p[1]),
            z: _mm256_set1_pd(p[2]),
        }
    }

    /// Four positions (rows x, y, z, w) transposed into columns.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn of(p: [&Vec4<f64>; 4]) -> Self {
        let [p0, p1, p2, p3] = p.map(|row| _mm256_loadu_pd(row.as_ptr()));
        let xz01 = _mm256_unpacklo_pd(p0, p1);
        let yw01 = _mm256_unpackhi_pd(p0, p1);
        let xz23 = _mm256_unpacklo_pd(p2, p3);
        let yw23 = _mm256_unpackhi_pd(p2, p3);
        Self {
            x: _mm256_permute2f128_pd::<0x20>(xz01, xz23),
            y: _mm256_permute2f128_pd::<0x20>(yw01, yw23),
            z: _mm256_permute2f128_pd::<0x31>(xz01, xz23),
        }
    }
}

/// Bit k set where lane k of `r2` is below `limit` (false for NaN): the build's `<` test.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn below(r2: __m256d, limit: f64) -> u32 {
    _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_set1_pd(limit))) as u32
}

/// Bit k set where lane k of `r2` is not at or above `limit` (true for NaN): the complement of
/// the pass's `>=` skip, so that a NaN reaches the scalar code as it would without the filter.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn not_at_or_above(r2: __m256d, limit: f64) -> u32 {
    _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NGE_UQ>(r2, _mm256_set1_pd(limit))) as u32
}

/// Bit k set where `slots[k]` equals `slot`.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn equal_to(slots: &[u32; 4], slot: u32) -> u32 {
    let v = _mm_loadu_si128(slots.as_ptr().cast());
    let eq = _mm_cmpeq_epi32(v, _mm_set1_epi32(slot as i32));
    _mm_movemask_ps(_mm_castsi128_ps(eq)) as u32
}

/// One particle's closing and opening half kicks and its wrapped drift, in f64 in one 256-bit
/// register per vector: v_full = v + (dt/2)·F, v_half = v_full + (dt/2)·F,
/// x_new = wrap(x + dt·v_half), and |v_half|²; the same operations in the same order as
/// `kick_one` twice, `drift_wrapped` and `dot3` (lane by lane, w included), so the same bits.
/// Returns (x_new, v_half, |v_half|²).
///
/// Why: LLVM built the scalar version's kicks as two 128-bit halves and the drift as one 256-bit
/// vector, with inserts between them.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn kick_kick_drift(
    x: &Vec4<f64>,
    v: &Vec4<f64>,
    f: &Vec4<f64>,
    half_dt: f64,
    dt: f64,
    l: f64,
) -> (Vec4<f64>, Vec4<f64>, f64) {
    let kick = _mm256_mul_pd(_mm256_set1_pd(half_dt), _mm256_loadu_pd(f.as_ptr()));
    let v_full = _mm256_add_pd(_mm256_loadu_pd(v.as_ptr()), kick);
    let v_half = _mm256_add_pd(v_full, kick);
    let moved = _mm256_add_pd(
        _mm256_loadu_pd(x.as_ptr()),
        _mm256_mul_pd(_mm256_set1_pd(dt), v_half),
    );
    // wrap1 lane by lane: + L below 0, then − L at or above L (NaN stays).
    let l = _mm256_set1_pd(l);
    let below = _mm256_cmp_pd::<_CMP_LT_OQ>(moved, _mm256_setzero_pd());
    let up = _mm256_blendv_pd(moved, _mm256_add_pd(moved, l), below);
    let beyond = _mm256_cmp_pd::<_CMP_GE_OQ>(up, l);
    let wrapped = _mm256_blendv_pd(up, _mm256_sub_pd(up, l), beyond);
    // dot3's order: (x·x + y·y) + z·z.
    let squares = _mm256_mul_pd(v_half, v_half);
    let xy = _mm256_castpd256_pd128(squares);
    let zw = _mm256_extractf128_pd::<1>(squares);
    let speed2 = _mm_cvtsd_f64(_mm_add_sd(_mm_add_sd(xy, _mm_unpackhi_pd(xy, xy)), zw));
    let mut x_new = [0.0; 4];
    let mut v_new = [0.0; 4];
    _mm256_storeu_pd(x_new.as_mut_ptr(), wrapped);
    _mm256_storeu_pd(v_new.as_mut_ptr(), v_half);
    (x_new, v_new, speed2)
}
