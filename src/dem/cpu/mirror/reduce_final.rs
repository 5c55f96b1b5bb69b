//! Pass 2 of the check's reduction: the workgroups' partials combined in block order (mirror of
//! `shaders/reduce_final.wgsl`, which runs it as a tree of passes and, in batches, per replica).

use crate::dem::real::Real;
use crate::dem::reduction::Reduction;

/// Pass 2: combine the partials in block order.
pub fn reduce_final<R: Real>(partials: &[Reduction<R>]) -> Reduction<R> {
    let mut total = Reduction::<R>::empty();
    for p in partials {
        total.kinetic_energy += p.kinetic_energy;
        for c in 0..3 {
            total.momentum[c] += p.momentum[c];
        }
        total.contacts += p.contacts;
        total.collisions += p.collisions;
        total.max_overlap = total.max_overlap.max(p.max_overlap);
        total.finite &= p.finite;
    }
    total.finite &= total.kinetic_energy.is_finite();
    total
}
