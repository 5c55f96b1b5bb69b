//! The smooth inelastic hard-sphere collision rule, as a pure function of the two velocities, the
//! contact normal and the restitution coefficient (docs/model.md §4).
//!
//! v1' = v1 − (1+e)/2 (v12·n̂) n̂,  v2' = v2 + (1+e)/2 (v12·n̂) n̂, with v12 = v1 − v2 and n̂ the unit
//! vector from sphere 2 to sphere 1. Equal masses: momentum is conserved exactly in exact
//! arithmetic, and the kinetic energy drops by (1 − e²)/4 (v12·n̂)².

use glam::DVec3;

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

#[cfg(test)]
mod tests {
    use super::*;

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
