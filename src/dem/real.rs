//! The floating-point type of the soft-sphere engine (f32 or f64) and the vec4 helpers that
//! mirror WGSL's `vec4<f32>` / `vec4<f64>` particle buffers.
//!
//! Particle buffers hold `[R; 4]` per particle (x, y, z and an unused w), the layout of a WGSL
//! `array<vec4<f32>>` (a `vec3` in a storage buffer is padded to 16 bytes anyway), so a buffer can
//! be cast to bytes with bytemuck and uploaded as it is.

use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A particle vector: x, y, z and an unused w (the layout of WGSL's `vec4`). Every engine buffer
/// keeps w = 0, and the element-wise helpers below ([`sub3`], [`add_scaled3`],
/// [`minimum_image3`], and `integrator::drift_wrapped`) treat w like x, y and z, which keeps it 0
/// (0 − 0, 0 + s·0, fold(0), wrap(0)). Why: four equal lanes are one 256-bit operation in f64
/// under AVX2 (dem-cpu's fused pass, `packed_step`) where three lanes and a constant w
/// were a 128-bit pair, a scalar and shuffles; that was a quarter of the pass (measured at
/// N = 2048, φ = 0.05). x, y and z are computed exactly as before, bit for bit.
pub type Vec4<R> = [R; 4];

/// The float type the engine runs in: f32 (the GPU's default) or f64.
///
/// Only what the kernels use; conversions to and from f64 happen at the engine's boundary.
pub trait Real:
    Copy
    + Send
    + Sync
    + Debug
    + Display
    + Default
    + PartialOrd
    + bytemuck::Pod
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Sum
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// ½.
    const HALF: Self;
    /// The name given to `--precision` (`f32` or `f64`).
    const NAME: &'static str;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Nearest value of this type (round to nearest).
    fn from_f64(x: f64) -> Self;
    /// Exact widening to f64.
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Round half away from zero (WGSL's `round` rounds half to even; the two differ only at
    /// exactly half a box, where both images are equally near).
    fn round(self) -> Self;
    /// Largest integer not above.
    fn floor(self) -> Self;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// The larger of two values.
    fn max(self, other: Self) -> Self;
    /// The smaller of two values.
    fn min(self, other: Self) -> Self;
    /// Truncate towards zero to an integer index (callers guarantee range).
    fn to_u32(self) -> u32;
}

macro_rules! impl_real {
    ($t:ty, $name:literal) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const HALF: Self = 0.5;
            const NAME: &'static str = $name;
            const EPSILON: Self = <$t>::EPSILON;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn to_u32(self) -> u32 {
                self as u32
            }
            // The methods that are the type's own inherent ones, forwarded by name.
            forward_to_inherent!($t:
                sqrt() -> Self, round() -> Self, floor() -> Self, is_finite() -> bool,
                max(other) -> Self, min(other) -> Self);
        }
    };
}

/// `fn NAME(self, ARGS: Self) -> OUT { <T>::NAME(self, ARGS) }`, `#[inline(always)]`, for each
/// `NAME(ARGS) -> OUT` listed: the [`Real`] methods that are the float type's inherent methods.
macro_rules! forward_to_inherent {
    ($t:ty: $($method:ident($($arg:ident),*) -> $out:ty),* $(,)?) => {
        $(
            #[inline(always)]
            fn $method(self $(, $arg: Self)*) -> $out {
                <$t>::$method(self $(, $arg)*)
            }
        )*
    };
}

impl_real!(f32, "f32");
impl_real!(f64, "f64");

/// The larger of a running maximum `m` (never NaN) and `x`, keeping `m` when `x` is NaN: the
/// same value as `m.max(x)`, in one compare and select. `max`'s NaN handling sat on the
/// loop-carried chain of every per-workgroup max (the largest |v|² of dem-cpu's rebuild bound)
/// and made a pass over 2048 particles slower than the same work split in two passes (measured).
#[inline(always)]
pub fn larger<R: Real>(m: R, x: R) -> R {
    if x > m {
        x
    } else {
        m
    }
}

/// a − b, lane by lane (w − w = 0; see [`Vec4`]).
#[inline(always)]
pub fn sub3<R: Real>(a: Vec4<R>, b: Vec4<R>) -> Vec4<R> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

/// a + s·b, lane by lane (w stays 0; see [`Vec4`]).
#[inline(always)]
pub fn add_scaled3<R: Real>(a: Vec4<R>, s: R, b: Vec4<R>) -> Vec4<R> {
    [
        a[0] + s * b[0],
        a[1] + s * b[1],
        a[2] + s * b[2],
        a[3] + s * b[3],
    ]
}

/// a · b on x, y, z.
#[inline(always)]
pub fn dot3<R: Real>(a: Vec4<R>, b: Vec4<R>) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Nearest periodic image of a separation in a cube of side `l` (`half_l` = l/2), for separations
/// in (−3l/2, 3l/2): differences of two wrapped positions, or displacements of less than a box.
/// A compare and one subtraction per component (WGSL: `select`), instead of `round`, which is a
/// library call on baseline x86-64 and cost a third of a step when it was used here. w is folded
/// too (it stays 0; see [`Vec4`]).
#[inline(always)]
pub fn minimum_image3<R: Real>(r: Vec4<R>, l: R, half_l: R) -> Vec4<R> {
    let fold = |x: R| {
        if x > half_l {
            x - l
        } else if x < -half_l {
            x + l
        } else {
            x
        }
    };
    [fold(r[0]), fold(r[1]), fold(r[2]), fold(r[3])]
}

/// Nearest periodic image for any separation, r − l·round(r/l): the general form, for slow
/// controls that must not share [`minimum_image3`]'s shortcut.
pub fn minimum_image3_general<R: Real>(r: Vec4<R>, l: R) -> Vec4<R> {
    let inv_l = R::ONE / l;
    [
        r[0] - l * (r[0] * inv_l).round(),
        r[1] - l * (r[1] * inv_l).round(),
        r[2] - l * (r[2] * inv_l).round(),
        R::ZERO,
    ]
}

/// Wrap one coordinate into [0, l), for x in [−l, 2l) (a step moves a particle by less than a
/// box; the overlap-runaway check stops runs long before that could fail). x − l is exact there
/// (Sterbenz), and x + l rounding up to exactly l for a tiny negative x is folded to 0.
#[inline(always)]
pub fn wrap1<R: Real>(x: R, l: R) -> R {
    let mut w = x;
    if w < R::ZERO {
        w += l;
    }
    if w >= l {
        w -= l;
    }
    w
}

/// A vec4 from an f64 vector (w = 0).
pub fn from_dvec3<R: Real>(v: glam::DVec3) -> Vec4<R> {
    [
        R::from_f64(v.x),
        R::from_f64(v.y),
        R::from_f64(v.z),
        R::ZERO,
    ]
}

/// The f64 vector of a vec4's x, y, z.
pub fn to_dvec3<R: Real>(v: Vec4<R>) -> glam::DVec3 {
    glam::DVec3::new(v[0].to_f64(), v[1].to_f64(), v[2].to_f64())
}

/// The spacing of f32 values at `x` > 0 (one unit in the last place).
pub fn ulp_f32(x: f64) -> f64 {
    let f = x.abs() as f32;
    (f32::from_bits(f.to_bits() + 1) - f) as f64
}

/// f32 position resolution of a run: ρ = ulp_f32(L)/(√T0·dt), the rounding of the largest
/// coordinates against the distance a pair closing at the thermal speed √T0 moves in one step.
/// In f64 the same ratio is 2⁻²⁹ times smaller and never matters here.
///
/// Measured (the ignored test `measure_energy_error_per_contact_in_f32_and_f64` in
/// tests/all/extremes.rs; elastic head-on pairs at unit speed placed all over the box, 1024
/// phases; φ = 0.05, ε = 0.03 … 0.0003, S = 20 and 50, L = 28 … 200): f64's energy error per
/// contact is that of the integrator alone (rms 1.9e-5 at S = 50, 2.9e-4 at S = 20, at every L
/// and ε); f32's rms is below [`F32_ENERGY_ERROR_COEFFICIENT`]·√ρ at every point (ρ = 0.007,
/// the default box of N = 2096: 2.1e-3; ρ = 0.06, L = 200 at ε = 0.01: 6.9e-3; ρ = 0.59:
/// 3.0e-2), and near ρ = 1 a collision in f32 no longer ends (the pair cannot resolve its own
/// motion).
pub fn f32_resolution_ratio(box_length: f64, dt: f64, t0: f64) -> f64 {
    ulp_f32(box_length) / (t0.sqrt() * dt)
}

/// Upper envelope of the measured f32 energy error per contact: rms ≤ 0.15·√ρ (largest measured
/// ratio 0.124, at S = 20; see [`f32_resolution_ratio`]).
pub const F32_ENERGY_ERROR_COEFFICIENT: f64 = 0.15;

/// f32 is refused above this ρ: a step moves a pair by fewer than two ulps of its coordinates,
/// the energy error per contact reaches several % (3e-2 measured at ρ = 0.59) and just above it
/// collisions stop ending.
pub const F32_MAX_RESOLUTION_RATIO: f64 = 0.5;

/// f32 warns when its energy error per contact, [`F32_ENERGY_ERROR_COEFFICIENT`]·√ρ, exceeds this
/// fraction of the energy a collision is meant to dissipate, 1 − e² (so always at e = 1): a random
/// 5% error on each collision's dissipation is the largest we call good enough.
pub const F32_MAX_ERROR_FRACTION_OF_DISSIPATION: f64 = 0.05;

/// The f32 energy error per contact predicted for ρ (the measured envelope).
pub fn f32_energy_error_per_contact(rho: f64) -> f64 {
    F32_ENERGY_ERROR_COEFFICIENT * rho.sqrt()
}
