//! The smooth inelastic hard-sphere collision rule, as a pure function of the two velocities, the
//! contact normal and the restitution coefficient (docs/model.md §4).
//!
//! v1' = v1 − (1+e)/2 (v12·n̂) n̂,  v2' = v2 + (1+e)/2 (v12·n̂) n̂, with v12 = v1 − v2 and n̂ the unit
//! vector from sphere 2 to sphere 1. Equal masses: momentum is conserved exactly in exact
//! arithmetic, and the kinetic energy drops by (1 − e²)/4 (v12·n̂)².
//!
//! Also [`ImpulseTransfer`]: the collisional part of the change of the currents j(k) = Σ v e^{ik·x}
//! at chosen wave vectors, summed at the collision instants (issue 26 item 5: the shear mode's
//! decay split into its streaming and collisional parts, docs/finite-k.md §3.5). Off unless an
//! engine is handed one ([`crate::edmd::Edmd::set_impulse_transfer`]).

use glam::DVec3;
use rustfft::num_complex::Complex64;

/// Post-collision velocities of two equal spheres.
///
/// `normal` must be the unit vector from sphere 2 to sphere 1 at contact. A pair that is not
/// approaching (v12·n̂ ≥ 0) is returned unchanged: such a pair is separating and must never be
/// made to collide (round-off must not reverse a separating pair).
#[inline]
pub fn collide(v1: DVec3, v2: DVec3, normal: DVec3, restitution: f64) -> (DVec3, DVec3) {
    let approach = (v1 - v2).dot(normal);
    if approach >= 0.0 {
        return (v1, v2);
    }
    let dv = normal * (0.5 * (1.0 + restitution) * approach);
    (v1 - dv, v2 + dv)
}

/// Kinetic energy lost in a collision of two unit-mass spheres with normal approach speed
/// `approach` = v12·n̂ < 0: (1 − e²)/4 · approach².
#[inline]
pub fn energy_loss(approach: f64, restitution: f64) -> f64 {
    0.25 * (1.0 - restitution * restitution) * approach * approach
}

/// The collisional change of the currents j(k) = Σ_j v_j e^{ik·x_j} at the wave vectors
/// k = 2πn/L of `modes`, summed over the collisions since it was last taken: a collision changes
/// v_i by Δv and v_j by −Δv (equal masses, momentum conserved pairwise) at one instant, so it
/// changes j(k) by Δv (e^{ik·x_i} − e^{ik·x_j}), the impulse carried across the contact distance;
/// between collisions j(k) changes only by streaming (the phases moving). The sums are kept in
/// the units of the velocities now: a rescale of every velocity by f ([`Self::rescale`])
/// multiplies them by f, so that they stay the change of the rescaled current. They are taken
/// and zeroed at each reading ([`Self::take`]): a cumulative sum over a cooling run would mix
/// impulses hundreds of e-folds apart in size and lose the late ones to round-off.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpulseTransfer {
    modes: Vec<[i64; 3]>,
    /// 2π/L.
    base: f64,
    /// The largest |n_a| of any mode (the powers of the per-axis phase computed).
    max_n: usize,
    /// Per mode, the summed Δj (x, y, z components) since the last [`Self::take`].
    sums: Vec<[Complex64; 3]>,
}

impl ImpulseTransfer {
    /// Nothing summed yet, for the half-space modes `modes` (integer n of k = 2πn/L) of a box of
    /// side `box_length`.
    pub fn new(modes: &[[i64; 3]], box_length: f64) -> Self {
        let max_n = modes
            .iter()
            .flat_map(|m| m.iter().map(|c| c.unsigned_abs() as usize))
            .max()
            .unwrap_or(0);
        Self {
            modes: modes.to_vec(),
            base: 2.0 * std::f64::consts::PI / box_length,
            max_n,
            sums: vec![[Complex64::new(0.0, 0.0); 3]; modes.len()],
        }
    }

    /// The modes summed.
    pub fn modes(&self) -> &[[i64; 3]] {
        &self.modes
    }

    /// Per mode the summed collisional Δj (x, y, z) since the last call, in the units of the
    /// velocities now; the sums start again from zero.
    pub fn take(&mut self) -> Vec<[Complex64; 3]> {
        let zero = vec![[Complex64::new(0.0, 0.0); 3]; self.modes.len()];
        std::mem::replace(&mut self.sums, zero)
    }

    /// Every velocity was multiplied by `factor`: so is the change of the currents so far.
    pub fn rescale(&mut self, factor: f64) {
        for m in &mut self.sums {
            for z in m.iter_mut() {
                *z *= factor;
            }
        }
    }

    /// e^{i n θ_a} for n = 0..=max_n of each axis a, θ_a = 2πx_a/L: three sin/cos per particle,
    /// the powers by products (what a mode's phase is built from).
    fn axis_powers(&self, x: DVec3) -> [[Complex64; 4]; 3] {
        let mut out = [[Complex64::new(1.0, 0.0); 4]; 3];
        for (a, theta) in [x.x, x.y, x.z].into_iter().enumerate() {
            let (s, c) = (self.base * theta).sin_cos();
            let z = Complex64::new(c, s);
            for n in 1..=self.max_n.min(3) {
                out[a][n] = out[a][n - 1] * z;
            }
        }
        out
    }

    /// e^{ik·x} of mode `m` from the per-axis powers.
    fn phase(m: &[i64; 3], p: &[[Complex64; 4]; 3]) -> Complex64 {
        (0..3).fold(Complex64::new(1.0, 0.0), |acc, a| {
            let z = p[a][m[a].unsigned_abs() as usize];
            acc * if m[a] < 0 { z.conj() } else { z }
        })
    }

    /// A collision at which particle i (at `xi`) changed velocity by `dv` and particle j (at
    /// `xj`) by −`dv`.
    pub fn add(&mut self, xi: DVec3, xj: DVec3, dv: DVec3) {
        if self.max_n > 3 {
            // Components beyond ±3 (|n|² > 9, which no measurement takes): the direct phases.
            for (m, sum) in self.modes.iter().zip(&mut self.sums) {
                let d = naive_phase(m, self.base, xi) - naive_phase(m, self.base, xj);
                for (a, s) in sum.iter_mut().enumerate() {
                    *s += d * dv[a];
                }
            }
            return;
        }
        let (pi, pj) = (self.axis_powers(xi), self.axis_powers(xj));
        for (m, sum) in self.modes.iter().zip(&mut self.sums) {
            let d = Self::phase(m, &pi) - Self::phase(m, &pj);
            sum[0] += d * dv.x;
            sum[1] += d * dv.y;
            sum[2] += d * dv.z;
        }
    }
}

/// e^{ik·x} of mode `m` (k = `base`·n) by one sin/cos: the slow control of
/// [`ImpulseTransfer`]'s products.
pub fn naive_phase(m: &[i64; 3], base: f64, x: DVec3) -> Complex64 {
    let kx = base * (m[0] as f64 * x.x + m[1] as f64 * x.y + m[2] as f64 * x.z);
    Complex64::new(kx.cos(), kx.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_impulse_sums_are_the_direct_phases_follow_the_rescalings_and_restart_when_taken() {
        // Modes with components up to ±3 (|n|² ≤ 9) and a negative one; positions outside the
        // box too (the phases are periodic).
        let modes = [[1, 0, 0], [0, -1, 1], [1, 1, -1], [0, 0, 3], [2, -2, 1]];
        let l = 7.3;
        let mut t = ImpulseTransfer::new(&modes, l);
        let mut next = crate::edmd::uniform(11);
        let mut r = |s: f64| DVec3::new(s * next(), s * next(), s * next());
        let mut expect = vec![[Complex64::new(0.0, 0.0); 3]; modes.len()];
        for c in 0..50 {
            if c == 20 || c == 35 {
                t.rescale(1.7);
                expect.iter_mut().flatten().for_each(|z| *z *= 1.7);
            }
            if c == 40 {
                // A reading: the sums so far, then zero again.
                let taken = t.take();
                for (got, want) in taken.iter().zip(&expect) {
                    assert!((0..3).all(|a| (got[a] - want[a]).norm() < 1e-12));
                }
                expect
                    .iter_mut()
                    .flatten()
                    .for_each(|z| *z = Complex64::new(0.0, 0.0));
            }
            let (xi, xj, dv) = (r(2.0 * l) - DVec3::splat(l / 2.0), r(l), r(1.0));
            t.add(xi, xj, dv);
            for (m, e) in modes.iter().zip(&mut expect) {
                let d = naive_phase(m, 2.0 * std::f64::consts::PI / l, xi)
                    - naive_phase(m, 2.0 * std::f64::consts::PI / l, xj);
                for a in 0..3 {
                    e[a] += d * dv[a];
                }
            }
        }
        for (got, want) in t.take().iter().zip(&expect) {
            for a in 0..3 {
                assert!((got[a] - want[a]).norm() < 1e-12, "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn a_head_on_collision_reverses_the_normal_velocity_times_e() {
        let n = DVec3::X;
        let (a, b) = collide(
            DVec3::new(-1.0, 0.3, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            n,
            0.5,
        );
        // Relative normal velocity −2 becomes +1 (e = 0.5); tangential parts are untouched.
        assert!(((a - b).dot(n) - 1.0).abs() < 1e-15);
        assert_eq!(a.y, 0.3);
        assert!((a + b - DVec3::new(0.0, 0.3, 0.0)).length() < 1e-15);
        let before = 0.5 * (1.0 + 0.09 + 1.0);
        let after = 0.5 * (a.length_squared() + b.length_squared());
        assert!((before - after - energy_loss(-2.0, 0.5)).abs() < 1e-14);
    }

    #[test]
    fn a_separating_pair_is_left_alone() {
        let (a, b) = collide(DVec3::X, -DVec3::X, DVec3::X, 0.3);
        assert_eq!((a, b), (DVec3::X, -DVec3::X));
    }
}
