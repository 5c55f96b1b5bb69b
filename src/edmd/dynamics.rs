//! Free streaming and the pair collision time of hard spheres, robust to round-off.
//!
//! Two spheres of diameter 1 with separation r and relative velocity v touch when
//! |r + v t|² = 1, i.e. v² t² + 2 b t + c = 0 with b = r·v and c = r² − 1. Rules that keep the
//! event loop sound when round-off leaves a pair slightly overlapping:
//! - a separating pair (b ≥ 0) never collides, overlapping or not;
//! - an approaching pair (b < 0) found overlapping (c ≤ 0) collides at once (t = 0);
//! - otherwise the smaller root is taken in the form c / (−b + √(b² − v²c)), which has no
//!   cancellation (the textbook (−b − √…)/v² loses digits when v²c ≪ b²).

use glam::DVec3;

/// Position after free flight for a time `dt`.
#[inline]
pub fn stream(position: DVec3, velocity: DVec3, dt: f64) -> DVec3 {
    position + velocity * dt
}

/// Time from now until two unit spheres with separation `r` (x1 − x2, the image that matters)
/// and relative velocity `v` (v1 − v2) touch, or `None` if they never do in free flight.
/// Never negative.
#[inline]
pub fn pair_collision_time(r: DVec3, v: DVec3) -> Option<f64> {
    let b = r.dot(v);
    if b >= 0.0 {
        return None;
    }
    let c = r.length_squared() - 1.0;
    if c <= 0.0 {
        return Some(0.0);
    }
    let v2 = v.length_squared();
    let disc = b * b - v2 * c;
    if disc < 0.0 {
        return None;
    }
    Some(c / (-b + disc.sqrt()))
}

/// Time for a coordinate `x` moving at `v` to reach the cell wall at `lower` (if v < 0) or
/// `upper` (if v > 0); infinite if v = 0. Never negative (a particle a round-off outside its cell
/// crosses at once).
#[inline]
pub fn wall_time(x: f64, v: f64, lower: f64, upper: f64) -> f64 {
    if v > 0.0 {
        ((upper - x) / v).max(0.0)
    } else if v < 0.0 {
        ((lower - x) / v).max(0.0)
    } else {
        f64::INFINITY
    }
}

/// Time from now until a sphere at offset `r` from its neighbour-list centre, moving at `v`, is
/// `radius` from that centre (the shell event of [`super::neighbours`]): the positive root of
/// |r + v t|² = radius², taken in the form without cancellation for either sign of b = r·v.
/// Zero if it is already there or beyond, infinite if it does not move.
#[inline]
pub fn shell_exit_time(r: DVec3, v: DVec3, radius: f64) -> f64 {
    let c = r.length_squared() - radius * radius;
    if c >= 0.0 {
        return 0.0;
    }
    let v2 = v.length_squared();
    if v2 == 0.0 {
        return f64::INFINITY;
    }
    let b = r.dot(v);
    let root = (b * b - v2 * c).sqrt();
    if b >= 0.0 {
        -c / (b + root)
    } else {
        (root - b) / v2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_head_on_pair_meets_when_the_gap_closes() {
        // Centres 3 apart, closing at speed 2: the gap of 2 closes after 1.
        let t = pair_collision_time(DVec3::new(3.0, 0.0, 0.0), DVec3::new(-2.0, 0.0, 0.0));
        assert!((t.unwrap() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_grazing_miss_and_a_separating_pair_never_collide() {
        // Impact parameter 1.01 > 1: a miss.
        assert!(
            pair_collision_time(DVec3::new(5.0, 1.01, 0.0), DVec3::new(-1.0, 0.0, 0.0)).is_none()
        );
        assert!(pair_collision_time(DVec3::new(0.999, 0.0, 0.0), DVec3::X).is_none());
    }

    #[test]
    fn an_approaching_overlapping_pair_collides_at_once() {
        assert_eq!(
            pair_collision_time(DVec3::new(0.999, 0.0, 0.0), -DVec3::X),
            Some(0.0)
        );
    }

    #[test]
    fn the_root_is_accurate_for_a_slow_nearly_touching_pair() {
        // r = 1 + 1e-12 along x, closing at 1e-3: t = 1e-9 (the textbook root loses ~4 digits).
        let t = pair_collision_time(
            DVec3::new(1.0 + 1e-12, 0.0, 0.0),
            DVec3::new(-1e-3, 0.0, 0.0),
        )
        .unwrap();
        let gap = (1.0f64 + 1e-12) - 1.0;
        assert!((t - gap / 1e-3).abs() < 1e-6 * t, "t = {t}");
    }
    #[test]
    fn the_shell_exit_is_where_the_sphere_is_the_radius_from_its_centre() {
        // Both signs of r·v, from the centre, and a start beyond the radius.
        for (r, v) in [
            (DVec3::new(0.1, -0.05, 0.02), DVec3::new(0.3, 1.0, -2.0)),
            (DVec3::new(0.1, -0.05, 0.02), DVec3::new(-0.3, 1.0, -2.0)),
            (DVec3::new(0.2, 0.0, 0.0), DVec3::new(1e-3, 0.0, 0.0)),
            (DVec3::ZERO, DVec3::new(0.0, 0.0, 4.0)),
        ] {
            let t = shell_exit_time(r, v, 0.25);
            assert!(t > 0.0);
            let at = (r + v * t).length();
            assert!((at - 0.25).abs() < 1e-15, "r {r} v {v}: {at}");
        }
        assert_eq!(
            shell_exit_time(DVec3::new(0.3, 0.0, 0.0), DVec3::X, 0.25),
            0.0
        );
        assert_eq!(
            shell_exit_time(DVec3::ZERO, DVec3::ZERO, 0.25),
            f64::INFINITY
        );
    }
}
