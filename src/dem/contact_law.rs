//! The soft-sphere contact law, stated once for the CPU: a linear spring-dashpot along the line of
//! centres, no tangential force, no clamping (docs/model.md §4).
//!
//! For a pair i, j with r = x_i − x_j (nearest image), n̂ = r/|r|, overlap δ = d − |r| > 0 and
//! overlap rate δ̇ = −n̂·(v_i − v_j), the force on i is F = (k δ + γ m_eff δ̇) n̂ and the force on j
//! is −F. With m_eff = m/2 the overlap obeys δ̈ + γ δ̇ + (k/m_eff) δ = 0, so for contact time t_c
//! and restitution e in continuous time
//!   γ = −2 ln(e)/t_c,   k = m_eff (π² + ln²e)/t_c².
//! The dashpot is not clamped: near the end of a contact γ m_eff δ̇ < 0 outweighs k δ and the
//! force turns slightly attractive. Clamping it at zero would change e (0.405 → 0.475 measured in
//! a reference code at e = 0.4), and the continuous-time formulas above assume no clamping.
//!
//! The discrete integrator shifts the realised restitution; [`super::calibration`] corrects γ so
//! that the phase-averaged restitution of velocity Verlet equals e.

use super::real::{dot3, Real, Vec4};

/// Particle mass (docs/model.md §1: m = 1; the kernels divide forces by nothing).
pub const MASS: f64 = 1.0;
/// Effective mass of a pair of equal spheres, m/2.
pub const M_EFF: f64 = MASS / 2.0;
/// Particle diameter (docs/model.md §1: d = 1).
pub const DIAMETER: f64 = 1.0;

/// Spring constant k and damping rate γ (per unit effective mass, units 1/time, as LAMMPS'
/// `gran/hooke` γ_n) of the linear spring-dashpot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringDashpot {
    /// Spring constant k (force per unit overlap).
    pub k: f64,
    /// Damping rate γ (1/time); the dashpot force is γ m_eff δ̇.
    pub gamma: f64,
}

impl SpringDashpot {
    /// The continuous-time law with restitution `e` and contact time `t_c`:
    /// γ = −2 ln(e)/t_c, k = m_eff (π² + ln²e)/t_c².
    pub fn nominal(e: f64, t_c: f64) -> Self {
        let ln_e = e.ln();
        Self {
            k: M_EFF * (std::f64::consts::PI.powi(2) + ln_e * ln_e) / (t_c * t_c),
            gamma: -2.0 * ln_e / t_c,
        }
    }

    /// Contact time in continuous time, π/ω with ω² = k/m_eff − γ²/4 (the time from δ = 0 back to
    /// δ = 0; `None` if over-damped).
    pub fn contact_time(&self) -> Option<f64> {
        let omega2 = self.k / M_EFF - 0.25 * self.gamma * self.gamma;
        (omega2 > 0.0).then(|| std::f64::consts::PI / omega2.sqrt())
    }

    /// Restitution in continuous time, exp(−γ t_c/2).
    pub fn continuous_restitution(&self) -> Option<f64> {
        self.contact_time()
            .map(|t_c| (-0.5 * self.gamma * t_c).exp())
    }

    /// The product γ m_eff that multiplies δ̇ in the force.
    pub fn gamma_m_eff(&self) -> f64 {
        self.gamma * M_EFF
    }
}

/// Magnitude of the normal force along n̂ (positive = repulsive) for overlap `delta` > 0 and
/// overlap rate `delta_dot`: k δ + γ m_eff δ̇, never clamped.
#[inline(always)]
pub fn normal_force<R: Real>(k: R, gamma_m_eff: R, delta: R, delta_dot: R) -> R {
    k * delta + gamma_m_eff * delta_dot
}

/// The force on i from j for separation `r` = x_i − x_j (already the nearest image) and relative
/// velocity `v_rel` = v_i − v_j, or `None` when the spheres do not overlap (|r| ≥ d). Also returns
/// the overlap δ. This is the one place the kernels and the calibration evaluate the law.
#[inline(always)]
pub fn pair_force<R: Real>(
    r: Vec4<R>,
    v_rel: Vec4<R>,
    diameter: R,
    k: R,
    gamma_m_eff: R,
) -> Option<(Vec4<R>, R)> {
    let dist2 = dot3(r, r);
    if dist2 >= diameter * diameter {
        return None;
    }
    let dist = dist2.sqrt();
    let inv_dist = R::ONE / dist;
    let n = [r[0] * inv_dist, r[1] * inv_dist, r[2] * inv_dist, R::ZERO];
    let delta = diameter - dist;
    let delta_dot = -dot3(n, v_rel);
    let f = normal_force(k, gamma_m_eff, delta, delta_dot);
    Some(([f * n[0], f * n[1], f * n[2], R::ZERO], delta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_law_has_the_asked_contact_time_and_restitution_in_continuous_time() {
        // Analytic: the damped oscillator δ̈ + γδ̇ + ω0²δ = 0 leaves δ = 0 after π/ω with
        // |δ̇| reduced by exp(−γπ/(2ω)); the formulas invert that exactly (round-off only).
        for e in [0.05, 0.4, 0.8, 0.999] {
            let law = SpringDashpot::nominal(e, 0.02);
            assert!((law.contact_time().unwrap() - 0.02).abs() < 1e-14);
            assert!((law.continuous_restitution().unwrap() - e).abs() < 1e-12);
        }
    }

    #[test]
    fn the_force_is_a_spring_plus_an_unclamped_dashpot_along_the_centres() {
        // r along x, overlap 0.01; separating at 1.0 (δ̇ = −1): k δ − γ m_eff = 100·0.01 − 5 < 0,
        // attractive, which must not be clamped.
        let r = [0.99f64, 0.0, 0.0, 0.0];
        let (f, delta) = pair_force(r, [1.0, 0.0, 0.0, 0.0], 1.0, 100.0, 5.0).unwrap();
        assert!((delta - 0.01).abs() < 1e-15);
        assert!((f[0] - (1.0 - 5.0)).abs() < 1e-12, "{f:?}");
        assert_eq!((f[1], f[2]), (0.0, 0.0));
        assert!(pair_force([1.0f64, 0.0, 0.0, 0.0], [0.0; 4], 1.0, 100.0, 5.0).is_none());
    }
}
