//! What a check reduces over the particles ([`Reduction`]: kinetic energy, momentum, contact and
//! collision counts, the deepest overlap, finiteness), shared by both engines: dem-cpu's
//! reductions produce it, dem-gpu's history ring is read back into it.

use crate::dem::real::{dot3, larger, Real, Vec4};

/// One workgroup's (or, after a final pass, the whole system's) sums and maxima.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reduction<R> {
    /// Σ v²/2 (m = 1), including any mean flow.
    pub kinetic_energy: R,
    /// Σ v (m = 1); w unused.
    pub momentum: Vec4<R>,
    /// Σ of per-particle contact counts: twice the number of overlapping pairs.
    pub contacts: u64,
    /// Σ of per-particle collision counts: twice the number of collisions so far.
    pub collisions: u64,
    /// Largest overlap since the last reduction.
    pub max_overlap: R,
    /// False if any velocity component or overlap is NaN or infinite.
    pub finite: bool,
}

impl<R: Real> Reduction<R> {
    /// Nothing reduced yet (finite).
    pub fn empty() -> Self {
        Self {
            finite: true,
            ..Default::default()
        }
    }

    /// Add one particle (velocity, contact and collision counts, running max overlap): pass 1's
    /// step, shared by dem-cpu's `reduce_particles` (the mirror of the shader) and its fused pass (`packed_step` before
    /// a check), which must reduce in the same order with the same arithmetic.
    #[inline(always)]
    #[expect(clippy::needless_range_loop, reason = "mirrors WGSL")]
    pub fn add_particle(&mut self, v: Vec4<R>, contacts: u32, collisions: u32, overlap: R) {
        self.kinetic_energy += R::HALF * dot3(v, v);
        for c in 0..3 {
            self.momentum[c] += v[c];
        }
        self.contacts += u64::from(contacts);
        self.collisions += u64::from(collisions);
        self.max_overlap = larger(self.max_overlap, overlap);
        self.finite &=
            v[0].is_finite() && v[1].is_finite() && v[2].is_finite() && overlap.is_finite();
    }
}
