//! Four squared nearest-image distances at once with AVX2, in f64 (256-bit vectors) and f32
//! (128-bit): the filter that the neighbour builds and the fused pass run before their scalar
//! work, on x86-64 CPUs that have AVX2; and the fused pass's kicks and drift in f64.
//!
//! Why: both loops test many pairs and keep few (the build keeps about one candidate in twenty,
//! the pass finds about one listed pair in ten in contact), and the scalar test, a nearest-image
//! fold with a branch per coordinate, was most of their cost. Here four positions are transposed
//! into x, y and z vectors and folded with compares and blends. The arithmetic is
//! [`crate::dem::real::minimum_image3`] and [`crate::dem::real::dot3`]'s, the same IEEE
//! operations in the same order, so each squared distance equals the scalar one bit for bit and
//! a filter built on it keeps exactly the pairs the scalar test keeps.

use std::arch::x86_64::*;

use crate::dem::real::{Real, Vec4};

/// A precision's four-lane vector and the operations the filter needs (f64: `__m256d`, f32:
/// `__m128`, both used with AVX2's VEX encoding).
///
/// # Safety
/// Every method needs a CPU with AVX2.
pub(in crate::dem::cpu) trait Lanes: Real {
    /// Four values of this precision.
    type V: Copy;
    /// `x` in every lane.
    unsafe fn splat(x: Self) -> Self::V;
    /// Four positions (rows x, y, z, w) transposed into their x, y and z columns.
    unsafe fn columns(p: [&Vec4<Self>; 4]) -> [Self::V; 3];
    /// a + b.
    unsafe fn v_add(a: Self::V, b: Self::V) -> Self::V;
    /// a − b.
    unsafe fn v_sub(a: Self::V, b: Self::V) -> Self::V;
    /// a · b.
    unsafe fn v_mul(a: Self::V, b: Self::V) -> Self::V;
    /// `if_set` where `mask` (a lane's sign bit) is set, else `a`.
    unsafe fn blend(a: Self::V, if_set: Self::V, mask: Self::V) -> Self::V;
    /// Mask of a > b (false for NaN).
    unsafe fn greater(a: Self::V, b: Self::V) -> Self::V;
    /// Mask of a < b (false for NaN).
    unsafe fn less(a: Self::V, b: Self::V) -> Self::V;
    /// Mask of !(a ≥ b) (true for NaN).
    unsafe fn not_at_or_above(a: Self::V, b: Self::V) -> Self::V;
    /// Bit k set where lane k of the mask is.
    unsafe fn bits(mask: Self::V) -> u32;
}

/// The methods of [`Lanes`] that are one intrinsic each, for the vector type `$v` and the
/// intrinsics of its width (the two impls differ only in these names).
macro_rules! one_intrinsic_lanes {
    ($v:ty: add $add:ident, sub $sub:ident, mul $mul:ident, blend $blend:ident,
     cmp $cmp:ident, movemask $movemask:ident) => {
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn v_add(a: $v, b: $v) -> $v {
            $add(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn v_sub(a: $v, b: $v) -> $v {
            $sub(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn v_mul(a: $v, b: $v) -> $v {
            $mul(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn blend(a: $v, if_set: $v, mask: $v) -> $v {
            $blend(a, if_set, mask)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn greater(a: $v, b: $v) -> $v {
            $cmp::<_CMP_GT_OQ>(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn less(a: $v, b: $v) -> $v {
            $cmp::<_CMP_LT_OQ>(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn not_at_or_above(a: $v, b: $v) -> $v {
            $cmp::<_CMP_NGE_UQ>(a, b)
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn bits(mask: $v) -> u32 {
            $movemask(mask) as u32
        }
    };
}

impl Lanes for f64 {
    type V = __m256d;
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn splat(x: f64) -> __m256d {
        _mm256_set1_pd(x)
    }
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn columns(p: [&Vec4<f64>; 4]) -> [__m256d; 3] {
        let [p0, p1, p2, p3] = p.map(|row| _mm256_loadu_pd(row.as_ptr()));
        let xz01 = _mm256_unpacklo_pd(p0, p1);
        let yw01 = _mm256_unpackhi_pd(p0, p1);
        let xz23 = _mm256_unpacklo_pd(p2, p3);
        let yw23 = _mm256_unpackhi_pd(p2, p3);
        [
            _mm256_permute2f128_pd::<0x20>(xz01, xz23),
            _mm256_permute2f128_pd::<0x20>(yw01, yw23),
            _mm256_permute2f128_pd::<0x31>(xz01, xz23),
        ]
    }
    one_intrinsic_lanes!(__m256d: add _mm256_add_pd, sub _mm256_sub_pd, mul _mm256_mul_pd,
        blend _mm256_blendv_pd, cmp _mm256_cmp_pd, movemask _mm256_movemask_pd);
}

impl Lanes for f32 {
    type V = __m128;
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn splat(x: f32) -> __m128 {
        _mm_set1_ps(x)
    }
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn columns(p: [&Vec4<f32>; 4]) -> [__m128; 3] {
        let [p0, p1, p2, p3] = p.map(|row| _mm_loadu_ps(row.as_ptr()));
        let xy01 = _mm_unpacklo_ps(p0, p1);
        let zw01 = _mm_unpackhi_ps(p0, p1);
        let xy23 = _mm_unpacklo_ps(p2, p3);
        let zw23 = _mm_unpackhi_ps(p2, p3);
        [
            _mm_movelh_ps(xy01, xy23),
            _mm_movehl_ps(xy23, xy01),
            _mm_movelh_ps(zw01, zw23),
        ]
    }
    one_intrinsic_lanes!(__m128: add _mm_add_ps, sub _mm_sub_ps, mul _mm_mul_ps,
        blend _mm_blendv_ps, cmp _mm_cmp_ps, movemask _mm_movemask_ps);
}

/// Whether `R` is `L` (to call a [`Lanes`] path from code generic over [`Real`]).
pub(in crate::dem::cpu) fn is<R: 'static, L: 'static>() -> bool {
    std::any::TypeId::of::<R>() == std::any::TypeId::of::<L>()
}

/// The box for the fold: L, L/2 and −L/2 in every lane.
pub(in crate::dem::cpu) struct Fold<L: Lanes> {
    l: L::V,
    half_l: L::V,
    minus_half_l: L::V,
}

impl<L: Lanes> Clone for Fold<L> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<L: Lanes> Copy for Fold<L> {}

impl<L: Lanes> Fold<L> {
    /// The fold of a cube of side `l` (`half_l` = l/2).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::dem::cpu) unsafe fn new(l: L, half_l: L) -> Self {
        Self {
            l: L::splat(l),
            half_l: L::splat(half_l),
            minus_half_l: L::splat(-half_l),
        }
    }

    /// `minimum_image3`'s fold of one coordinate in four lanes: x − L above L/2, x + L below
    /// −L/2 (the two exclude each other), x otherwise (NaN included).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn fold(self, x: L::V) -> L::V {
        let x_down = L::blend(x, L::v_sub(x, self.l), L::greater(x, self.half_l));
        L::blend(x_down, L::v_add(x, self.l), L::less(x, self.minus_half_l))
    }

    /// |nearest image of (a − b)|² in four lanes, from a's and b's coordinates as columns:
    /// `dot3(minimum_image3(sub3(a, b)))`, lane by lane.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::dem::cpu) unsafe fn squared_distance(self, a: Columns<L>, b: Columns<L>) -> L::V {
        let [rx, ry, rz] = [0, 1, 2].map(|c| self.fold(L::v_sub(a.0[c], b.0[c])));
        // dot3's order: (x·x + y·y) + z·z.
        L::v_add(
            L::v_add(L::v_mul(rx, rx), L::v_mul(ry, ry)),
            L::v_mul(rz, rz),
        )
    }
}

/// The x, y and z coordinates of four positions, one vector each.
pub(in crate::dem::cpu) struct Columns<L: Lanes>([L::V; 3]);

impl<L: Lanes> Clone for Columns<L> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<L: Lanes> Copy for Columns<L> {}

impl<L: Lanes> Columns<L> {
    /// One position in all four lanes.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::dem::cpu) unsafe fn splat(p: Vec4<L>) -> Self {
        Self([L::splat(p[0]), L::splat(p[1]), L::splat(p[2])])
    }

    /// Four positions transposed into columns.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::dem::cpu) unsafe fn of(p: [&Vec4<L>; 4]) -> Self {
        Self(L::columns(p))
    }
}

/// Bit k set where lane k of `r2` is below `limit` (false for NaN): the build's `<` test.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(in crate::dem::cpu) unsafe fn below<L: Lanes>(r2: L::V, limit: L) -> u32 {
    L::bits(L::less(r2, L::splat(limit)))
}

/// Bit k set where lane k of `r2` is not at or above `limit` (true for NaN): the complement of
/// the pass's `>=` skip, so that a NaN reaches the scalar code as it would without the filter.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(in crate::dem::cpu) unsafe fn not_at_or_above<L: Lanes>(r2: L::V, limit: L) -> u32 {
    L::bits(L::not_at_or_above(r2, L::splat(limit)))
}

/// Bit k set where `slots[k]` equals `slot`.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(in crate::dem::cpu) unsafe fn equal_to(slots: &[u32; 4], slot: u32) -> u32 {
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
pub(in crate::dem::cpu) unsafe fn kick_kick_drift(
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
