//! The particle state that every engine and observer shares, and seeded initial states.
//!
//! Units (docs/model.md §1): diameter d = 1, mass m = 1, temperature T = m⟨V²⟩/3 with V the velocity
//! relative to the mean. Positions live in the periodic cube [0, L)³. Everything is f64 here;
//! the GPU engine converts at its boundary.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Solids fraction above which random sequential placement is replaced by an fcc lattice: random
/// sequential addition jams near φ ≈ 0.38 and slows down long before.
pub const PHI_RANDOM_PLACEMENT_MAX: f64 = 0.3;

/// Failures while building an initial state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// Random placement could not fit all spheres.
    #[error("random placement placed only {placed} of {n} spheres at phi = {phi}: use a lower --phi (random placement jams near 0.38)")]
    Jammed {
        /// Spheres placed before giving up.
        placed: usize,
        /// Spheres asked for.
        n: usize,
        /// The solids fraction asked for.
        phi: f64,
    },
    /// Too few particles for a state with zero momentum and a temperature.
    #[error(
        "{n} particles: at least 2 are needed for zero total momentum at a finite temperature"
    )]
    TooFewParticles {
        /// Particles asked for.
        n: usize,
    },
    /// The fcc lattice does not fit at this density.
    #[error("an fcc lattice of {n} spheres does not fit in a box of side {box_length} without overlaps: lower --phi")]
    LatticeOverlaps {
        /// Particles asked for.
        n: usize,
        /// Box side in units of d.
        box_length: f64,
    },
}

/// Box side L (units of d) that gives `n` spheres of diameter 1 the solids fraction `phi`.
pub fn box_length_for(n: usize, phi: f64) -> f64 {
    (n as f64 * std::f64::consts::PI / (6.0 * phi)).cbrt()
}

/// Number of spheres (rounded, at least 2) for a box of side `l_over_d` at solids fraction `phi`.
/// Recompute the box with [`box_length_for`] so that φ is exact (docs/model.md §1).
pub fn n_for(l_over_d: f64, phi: f64) -> usize {
    ((6.0 * phi * l_over_d.powi(3) / std::f64::consts::PI).round() as usize).max(2)
}

/// Solids fraction of `n` unit spheres in a cube of side `box_length`.
pub fn phi_of(n: usize, box_length: f64) -> f64 {
    n as f64 * std::f64::consts::PI / (6.0 * box_length.powi(3))
}

/// Positions and velocities of N unit spheres (m = 1, d = 1) in a periodic cube.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleState {
    /// Side L of the periodic cube, in units of d.
    pub box_length: f64,
    /// Positions, each component in [0, L).
    pub positions: Vec<DVec3>,
    /// Velocities.
    pub velocities: Vec<DVec3>,
}

impl ParticleState {
    /// Number of particles.
    pub fn n(&self) -> usize {
        self.positions.len()
    }

    /// Solids fraction φ = Nπd³/(6L³).
    pub fn phi(&self) -> f64 {
        phi_of(self.n(), self.box_length)
    }

    /// Mean velocity (total momentum / N, with m = 1).
    pub fn mean_velocity(&self) -> DVec3 {
        if self.velocities.is_empty() {
            return DVec3::ZERO;
        }
        self.total_momentum() / self.n() as f64
    }

    /// Total momentum Σ m v (m = 1).
    pub fn total_momentum(&self) -> DVec3 {
        self.velocities.iter().copied().sum()
    }

    /// Kinetic energy Σ ½ m v² (m = 1), including the mean flow.
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self
            .velocities
            .iter()
            .map(|v| v.length_squared())
            .sum::<f64>()
    }

    /// Granular temperature T = m⟨V²⟩/3, V relative to the mean velocity.
    pub fn temperature(&self) -> f64 {
        let mean = self.mean_velocity();
        let sum: f64 = self
            .velocities
            .iter()
            .map(|v| (*v - mean).length_squared())
            .sum();
        sum / (3.0 * self.n() as f64)
    }

    /// Fourth cumulant a2 = ⟨V⁴⟩/(5⟨V²⟩²/3) − 1 (zero for a Maxwellian).
    pub fn a2(&self) -> f64 {
        let mean = self.mean_velocity();
        let (mut s2, mut s4) = (0.0, 0.0);
        for v in &self.velocities {
            let w2 = (*v - mean).length_squared();
            s2 += w2;
            s4 += w2 * w2;
        }
        let n = self.n() as f64;
        let (m2, m4) = (s2 / n, s4 / n);
        m4 / (5.0 * m2 * m2 / 3.0) - 1.0
    }

    /// Multiply every velocity by `factor`.
    pub fn scale_velocities(&mut self, factor: f64) {
        for v in &mut self.velocities {
            *v *= factor;
        }
    }

    /// Rescale velocities so that T = `t0`; returns the factor applied (√(t0/T)).
    pub fn rescale_to_temperature(&mut self, t0: f64) -> f64 {
        let factor = (t0 / self.temperature()).sqrt();
        self.scale_velocities(factor);
        factor
    }

    /// Subtract the mean velocity so that the total momentum is zero.
    pub fn remove_mean_velocity(&mut self) {
        let mean = self.mean_velocity();
        for v in &mut self.velocities {
            *v -= mean;
        }
    }

    /// Nearest-image separation x_i − x_j.
    pub fn separation(&self, i: usize, j: usize) -> DVec3 {
        minimum_image(self.positions[i] - self.positions[j], self.box_length)
    }

    /// The smallest pair distance (O(N²): for tests and checks on small states).
    pub fn min_pair_distance_all_pairs(&self) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..self.n() {
            for j in (i + 1)..self.n() {
                best = best.min(self.separation(i, j).length());
            }
        }
        best
    }
}

/// Map a separation vector to its nearest periodic image in a cube of side `l`.
pub fn minimum_image(mut r: DVec3, l: f64) -> DVec3 {
    r.x -= l * (r.x / l).round();
    r.y -= l * (r.y / l).round();
    r.z -= l * (r.z / l).round();
    r
}

/// Wrap a position into [0, L)³.
pub fn wrap_position(mut x: DVec3, l: f64) -> DVec3 {
    for c in [&mut x.x, &mut x.y, &mut x.z] {
        // Most coordinates are already inside: for c in [+0, L) the rule below gives c itself
        // (floor 0, c − L·0 = c), and for finite positive doubles the bit patterns order as the
        // values do (−0 has the sign bit, so it takes the rule, which makes it +0). The test is
        // what keeps libm's `floor` (a call on the baseline x86-64 target) out of a sample's
        // state copy; [`wrap_position_by_floor`] is its control.
        if c.to_bits() < l.to_bits() {
            continue;
        }
        *c -= l * (*c / l).floor();
        // `floor` can leave exactly L after round-off for tiny negative inputs.
        if *c >= l {
            *c -= l;
        }
    }
    x
}

/// [`wrap_position`] by its rule alone, every coordinate through `floor`: the control of its
/// early exit (unit test `wrapping_skips_only_what_the_rule_leaves_alone`).
#[cfg(test)]
fn wrap_position_by_floor(mut x: DVec3, l: f64) -> DVec3 {
    for c in [&mut x.x, &mut x.y, &mut x.z] {
        *c -= l * (*c / l).floor();
        if *c >= l {
            *c -= l;
        }
    }
    x
}

/// A fresh state: non-overlapping positions (random sequential placement up to φ = 0.3, an fcc
/// lattice with random vacancies above), Maxwellian velocities with zero total momentum and
/// temperature exactly `t0`. The same `seed` gives the same state.
pub fn initial_state(n: usize, phi: f64, t0: f64, seed: u64) -> Result<ParticleState, StateError> {
    if n < 2 {
        return Err(StateError::TooFewParticles { n });
    }
    let box_length = box_length_for(n, phi);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let positions = if phi <= PHI_RANDOM_PLACEMENT_MAX {
        random_positions(n, box_length, &mut rng)?
    } else {
        fcc_positions(n, box_length, &mut rng)?
    };
    let velocities = maxwellian_velocities(n, t0, &mut rng);
    Ok(ParticleState {
        box_length,
        positions,
        velocities,
    })
}

/// Maxwellian velocities with zero total momentum and temperature exactly `t0`.
pub fn maxwellian_velocities(n: usize, t0: f64, rng: &mut impl Rng) -> Vec<DVec3> {
    let mut state = ParticleState {
        box_length: 1.0,
        positions: vec![DVec3::ZERO; n],
        velocities: (0..n)
            .map(|_| {
                DVec3::new(
                    rng.sample(StandardNormal),
                    rng.sample(StandardNormal),
                    rng.sample(StandardNormal),
                )
            })
            .collect(),
    };
    state.remove_mean_velocity();
    state.rescale_to_temperature(t0);
    state.velocities
}

/// Cells per side of the grid that random sequential placement uses for its overlap test for
/// `n` spheres in a box of side `box_length`: the one rule of [`crate::cells`] (cells of side
/// ≥ d, so overlaps are only possible with the 27 surrounding cells; at most k·N cells, at most
/// 2^10 per side), so a dilute box costs O(N), not (L/d)³. The admission
/// (`engine::admission`) counts it from here.
pub fn placement_cells_per_side(box_length: f64, n: usize) -> usize {
    crate::cells::cells_per_side(box_length, 1.0, n, 1 << 10) as usize
}

/// Random sequential placement of unit spheres with a cell grid for the overlap test: one head
/// per cell and one link per sphere (4 B each; a `Vec` per cell was 24 B of header per cell).
/// The cells only make the test fast: it rejects a candidate that overlaps any placed sphere,
/// whatever the grid, so the positions are those of the plain all-pairs test for a seed.
fn random_positions(
    n: usize,
    box_length: f64,
    rng: &mut impl Rng,
) -> Result<Vec<DVec3>, StateError> {
    let cells_per_side = placement_cells_per_side(box_length, n);
    random_positions_on(n, box_length, cells_per_side, rng)
}

/// [`random_positions`] on a grid of `cells_per_side` (below 3: the all-pairs test, the control
/// its unit test compares the grid's placements with).
fn random_positions_on(
    n: usize,
    box_length: f64,
    cells_per_side: usize,
    rng: &mut impl Rng,
) -> Result<Vec<DVec3>, StateError> {
    const NONE: u32 = u32::MAX;
    let cell_side = box_length / cells_per_side as f64;
    let cell_of = |x: DVec3| -> [usize; 3] {
        let c = |v: f64| ((v / cell_side) as usize).min(cells_per_side - 1);
        [c(x.x), c(x.y), c(x.z)]
    };
    let index = |c: [usize; 3]| (c[0] * cells_per_side + c[1]) * cells_per_side + c[2];
    let mut head: Vec<u32> = vec![NONE; cells_per_side.pow(3)];
    let mut next: Vec<u32> = Vec::with_capacity(n);
    let mut positions: Vec<DVec3> = Vec::with_capacity(n);
    // At φ = 0.3 random sequential addition needs a few tries per sphere at the end; 1000 per
    // sphere on average is far beyond that, so running out means the density is unreachable.
    let max_attempts = 1000 * n as u64 + 100_000;
    let mut attempts = 0u64;
    let reach = if cells_per_side >= 3 { 1 } else { 0 };
    while positions.len() < n {
        attempts += 1;
        if attempts > max_attempts {
            return Err(StateError::Jammed {
                placed: positions.len(),
                n,
                phi: phi_of(n, box_length),
            });
        }
        let x = DVec3::new(
            rng.random::<f64>() * box_length,
            rng.random::<f64>() * box_length,
            rng.random::<f64>() * box_length,
        );
        let x = wrap_position(x, box_length);
        let c = cell_of(x);
        let overlaps = if reach == 0 {
            // Fewer than 3 cells per side: neighbour cells would repeat; test all placed spheres.
            positions
                .iter()
                .any(|p| minimum_image(x - *p, box_length).length_squared() < 1.0)
        } else {
            crate::cells::stencil(c, cells_per_side).iter().any(|&nc| {
                let mut j = head[index(nc)];
                while j != NONE {
                    let r = minimum_image(x - positions[j as usize], box_length);
                    if r.length_squared() < 1.0 {
                        return true;
                    }
                    j = next[j as usize];
                }
                false
            })
        };
        if !overlaps {
            let cell = index(c);
            next.push(head[cell]);
            head[cell] = positions.len() as u32;
            positions.push(x);
        }
    }
    Ok(positions)
}

/// An fcc lattice of the smallest size holding `n` sites, with randomly chosen vacancies.
fn fcc_positions(n: usize, box_length: f64, rng: &mut impl Rng) -> Result<Vec<DVec3>, StateError> {
    let mut cells = 1usize;
    while 4 * cells.pow(3) < n {
        cells += 1;
    }
    let a = box_length / cells as f64;
    // Nearest-neighbour distance of fcc is a/√2; it must be at least d = 1 (small slack so that
    // exact touching from round-off is not an overlap).
    if a / std::f64::consts::SQRT_2 < 1.0 - 1e-12 {
        return Err(StateError::LatticeOverlaps { n, box_length });
    }
    let basis = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut sites = Vec::with_capacity(4 * cells.pow(3));
    for i in 0..cells {
        for j in 0..cells {
            for k in 0..cells {
                for b in basis {
                    let x = (DVec3::new(i as f64, j as f64, k as f64) + b + 0.25) * a;
                    sites.push(wrap_position(x, box_length));
                }
            }
        }
    }
    // Partial Fisher–Yates: the first n sites after shuffling are a uniform random subset.
    for i in 0..n {
        let j = rng.random_range(i..sites.len());
        sites.swap(i, j);
    }
    sites.truncate(n);
    Ok(sites)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placement_on_the_capped_grid_is_the_all_pairs_placement() {
        // N = 60 at φ = 0.002 (L = 25 d): the cap leaves 9 cells per side of the 25 that fit;
        // the all-pairs test (1 cell), the capped grid and the uncapped one (25 per side) accept
        // the same candidates, so the same seed places the same spheres, bit for bit.
        let (n, phi) = (60, 0.002);
        let l = box_length_for(n, phi);
        assert_eq!(placement_cells_per_side(l, n), 9);
        let place = |per_side: usize| {
            let mut rng = rand::rngs::StdRng::seed_from_u64(3);
            random_positions_on(n, l, per_side, &mut rng).unwrap()
        };
        let all_pairs = place(1);
        assert_eq!(place(9), all_pairs);
        assert_eq!(place(l.floor() as usize), all_pairs);
        // Dense enough that candidates are rejected (φ = 0.3, the grid uncapped there), too.
        let (n, phi) = (400, 0.3);
        let l = box_length_for(n, phi);
        let mut a = rand::rngs::StdRng::seed_from_u64(4);
        let mut b = rand::rngs::StdRng::seed_from_u64(4);
        assert_eq!(
            random_positions_on(n, l, placement_cells_per_side(l, n), &mut a).unwrap(),
            random_positions_on(n, l, 1, &mut b).unwrap()
        );
    }

    #[test]
    fn a_fresh_state_has_exact_temperature_zero_momentum_and_no_overlaps() {
        for (n, phi) in [(500, 0.05), (500, 0.3), (500, 0.45), (2, 0.01)] {
            let s = initial_state(n, phi, 1.0, 7).unwrap();
            assert_eq!(s.n(), n);
            assert!((s.phi() - phi).abs() < 1e-12 * phi);
            assert!((s.temperature() - 1.0).abs() < 1e-12);
            assert!(s.total_momentum().length() < 1e-10);
            assert!(
                s.min_pair_distance_all_pairs() >= 1.0 - 1e-9,
                "n={n} phi={phi}"
            );
            for x in &s.positions {
                for c in x.to_array() {
                    assert!((0.0..s.box_length).contains(&c));
                }
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_state_and_another_seed_does_not() {
        let a = initial_state(100, 0.1, 1.0, 3).unwrap();
        let b = initial_state(100, 0.1, 1.0, 3).unwrap();
        let c = initial_state(100, 0.1, 1.0, 4).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn a2_of_a_large_maxwellian_is_near_zero() {
        // For N independent Maxwellian velocities the standard error of a2 is about √(8/(3N))
        // (delta method on ⟨V⁴⟩/⟨V²⟩²): 0.0016 at N = 10⁶; 5σ ≈ 0.008.
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let velocities = maxwellian_velocities(1_000_000, 1.0, &mut rng);
        let s = ParticleState {
            box_length: 1.0,
            positions: vec![DVec3::ZERO; velocities.len()],
            velocities,
        };
        assert!(s.a2().abs() < 0.008, "a2 = {}", s.a2());
    }

    #[test]
    fn too_few_particles_and_unreachable_densities_are_refused() {
        assert!(matches!(
            initial_state(1, 0.1, 1.0, 1),
            Err(StateError::TooFewParticles { .. })
        ));
        assert!(matches!(
            initial_state(100, 0.8, 1.0, 1),
            Err(StateError::LatticeOverlaps { .. })
        ));
    }

    #[test]
    fn minimum_image_and_wrap_stay_in_range() {
        let l = 10.0;
        let r = minimum_image(DVec3::new(9.0, -9.0, 5.1), l);
        assert!((r - DVec3::new(-1.0, 1.0, -4.9)).length() < 1e-12);
        let x = wrap_position(DVec3::new(-1e-17, 10.0, 23.0), l);
        for c in x.to_array() {
            assert!((0.0..l).contains(&c));
        }
    }

    #[test]
    fn wrapping_skips_only_what_the_rule_leaves_alone() {
        // The early exit of `wrap_position` must give the bits of the rule itself: the edges
        // (±0, L and its neighbours, tiny negatives, far images, subnormals) and 10⁵ uniform
        // coordinates in (−2L, 3L), at two box lengths.
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for l in [10.0_f64, 218.7799306405283] {
            let below = f64::from_bits(l.to_bits() - 1);
            let above = f64::from_bits(l.to_bits() + 1);
            let mut cs = vec![
                0.0,
                -0.0,
                l,
                below,
                above,
                -1e-17,
                -l,
                2.0 * l,
                5e-324,
                -5e-324,
                1e-300,
                -below,
            ];
            cs.extend((0..100_000).map(|_| rng.random_range(-2.0 * l..3.0 * l)));
            for c in cs {
                let x = DVec3::new(c, l - c, c * 0.5);
                let (fast, rule) = (wrap_position(x, l), wrap_position_by_floor(x, l));
                for (a, b) in fast.to_array().iter().zip(rule.to_array()) {
                    assert_eq!(a.to_bits(), b.to_bits(), "c = {c:e}, l = {l}");
                }
            }
        }
    }
}
