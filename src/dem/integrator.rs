//! The velocity-Verlet steps of one particle (m = 1), shared by both engines' CPU code and the
//! two-body calibration, so that the calibration integrates exactly as the engine does:
//! [`kick_one`] (v + F·dt/2), [`drift_one`] (x + v·dt) and [`drift_wrapped`] (the drift folded
//! into [0, L)³). Moved here from `dem::cpu::integrate`; the formulas are unchanged.

use crate::dem::real::{add_scaled3, wrap1, Real, Vec4};

/// One particle's half kick: v + F·dt/2 (m = 1).
#[inline(always)]
pub fn kick_one<R: Real>(v: Vec4<R>, f: Vec4<R>, half_dt: R) -> Vec4<R> {
    add_scaled3(v, half_dt, f)
}

/// One particle's drift, without wrap: x + v·dt.
#[inline(always)]
pub fn drift_one<R: Real>(x: Vec4<R>, v: Vec4<R>, dt: R) -> Vec4<R> {
    add_scaled3(x, dt, v)
}

/// One particle's drift wrapped into [0, L)³: wrap(x + v·dt), w wrapped too (it stays 0; see
/// [`crate::dem::real::Vec4`]). Shared by dem-cpu's `kick_drift`
/// and its fused pass, so both move particles with the same arithmetic.
#[inline(always)]
pub fn drift_wrapped<R: Real>(x: Vec4<R>, v: Vec4<R>, dt: R, box_length: R) -> Vec4<R> {
    let moved_to = drift_one(x, v, dt);
    [
        wrap1(moved_to[0], box_length),
        wrap1(moved_to[1], box_length),
        wrap1(moved_to[2], box_length),
        wrap1(moved_to[3], box_length),
    ]
}
