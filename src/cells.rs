//! The one rule for the size of every cell grid: random placement's (`state`), the dump overlap
//! check's (`protocol::start`), edmd's (`edmd::sim::cells_per_side`), the dem grids of dem-cpu
//! and dem-gpu (`dem::setup::cells_per_side`), and the counts of them that the admission and
//! dem-gpu's cost model make.
//!
//! A cell may be any length at least the interaction range (the diameter d, or dem's list radius
//! d + skin): two particles within range then sit in neighbouring cells, however wide the cells
//! are. So a grid need not have (L/range)³ cells, which grows with the box volume and made a
//! dilute gas cost gigabytes (`run --phi 1e-7 --n 100` asked for 12.5 GB of placement cells);
//! it is capped at [`CELLS_PER_PARTICLE`] cells per particle, so that every grid's memory and
//! the work of sweeping it are O(N) whatever the density. Each grid adds only the ceiling its
//! index width or device limits need, and each engine its own minimum (edmd needs 3 per side).
//!
//! The cap touches only boxes more dilute than φ = π/(6k) = 0.033 with cells of side d (there
//! the (L/d)³ cells are π/(6φ) ≤ k per particle, and ⌊L⌋³ ≤ L³); at φ ≥ 0.033, the paper's
//! densities (0.05–0.15) and every golden file's among them, the grids are exactly what they
//! were. BENCHMARKS.md ("edmd: the cell cap") holds the measurement that chose k.
//!
//! What the cap costs or gains edmd (for whoever tunes its speed, issue 25): fewer, wider cells
//! mean fewer crossing events (3λ/s per collision, λ the mean free path, s the cell side) and
//! more spheres per scanned cell; below φ ≈ 0.03 the first wins, measured in instructions at
//! every k from 8 to 64 and in CPU time from 10⁻⁴ to 0.02. At k = 16 against the uncapped grid:
//! −50% of the instructions at φ = 0.003 (−66% at 0.001), ×6.6 collisions per CPU second at
//! 10⁻³ and ×19 at 10⁻⁴; the grid's memory is at most 64 B per particle. k = 8 was fewer
//! instructions still, but would change the grids at φ = 0.05 (below).

/// k: a grid has at most k·N cells. 16 is above the 10.5 cells per particle of the paper's
/// lowest density (φ = 0.05, cells of side d: π/(6φ)), so no grid there or above changes; below
/// it, fewer cells were faster at every k measured down to 8 (BENCHMARKS.md, "edmd: the cell
/// cap"), but k < 10.5 would change the grids, hence the trajectories, at φ = 0.05. It bounds
/// edmd's cells at 16 × 4 B = 64 B per particle beside its 248 B of particle arrays, dem's at
/// 16 × 12 B = 192 B.
pub const CELLS_PER_PARTICLE: f64 = 16.0;

/// The most cells per side a grid for `n` particles may have: the largest m with m³ ≤ k·n,
/// `k` = `cells_per_particle` (infinite: no cap, the uncapped control of the tests).
pub fn max_cells_per_side(n: usize, cells_per_particle: f64) -> u64 {
    let budget = cells_per_particle * n as f64;
    if budget.is_nan() || budget <= 0.0 {
        return 0;
    }
    if !budget.is_finite() {
        return u64::MAX;
    }
    let cube = |m: u64| (m as f64).powi(3);
    // cbrt is within an ulp; step to the exact integer either side.
    let mut m = budget.cbrt().floor() as u64;
    while cube(m + 1) <= budget {
        m += 1;
    }
    while m > 0 && cube(m) > budget {
        m -= 1;
    }
    m
}

/// Cells per side of a grid for `n` particles in a box of side `box_length` whose cells must be
/// at least `range` wide: as many as fit (⌊L/range⌋), at most [`max_cells_per_side`] for
/// [`CELLS_PER_PARTICLE`], at most `ceiling`, and at least 1 (an engine that needs more says so).
pub fn cells_per_side(box_length: f64, range: f64, n: usize, ceiling: u32) -> u32 {
    cells_per_side_with(box_length, range, n, CELLS_PER_PARTICLE, ceiling)
}

/// [`cells_per_side`] with another cap of `cells_per_particle` cells per particle (edmd takes it
/// from its configuration so that its tests can build the uncapped grid as a control, and its
/// speed can be measured against k).
pub fn cells_per_side_with(
    box_length: f64,
    range: f64,
    n: usize,
    cells_per_particle: f64,
    ceiling: u32,
) -> u32 {
    let fit = box_length / range;
    // NaN and negative ratios fit nothing; `as` saturates an infinite one.
    let fit = if fit >= 1.0 { fit.floor() as u64 } else { 1 };
    let cap = max_cells_per_side(n, cells_per_particle).max(1);
    fit.min(cap).min(u64::from(ceiling)).max(1) as u32
}

/// The 27 cells around cell `c` (itself included) of a periodic grid of `per_side` ≥ 3 cells
/// per side, x outermost and each offset in the order −1, 0, +1: the stencil that the random
/// placement (`state`) and the dump overlap check (`protocol::start`) sweep.
/// An array, not an iterator: the placement's test over a lazy flat_map cost 2.6× its
/// instructions (callgrind, N = 400).
pub fn stencil(c: [usize; 3], per_side: usize) -> [[usize; 3]; 27] {
    let offsets = [per_side - 1, 0, 1];
    let mut out = [[0; 3]; 27];
    let mut k = 0;
    for dx in offsets {
        for dy in offsets {
            for dz in offsets {
                out[k] = [
                    (c[0] + dx) % per_side,
                    (c[1] + dy) % per_side,
                    (c[2] + dz) % per_side,
                ];
                k += 1;
            }
        }
    }
    out
}

/// Cells of a grid of `per_side` cells per side, as a float (the admission's counts).
pub fn cells(per_side: u32) -> f64 {
    f64::from(per_side).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_is_the_largest_cube_within_k_n() {
        // 64 · 100 = 6400: 18³ = 5832 ≤ 6400 < 19³ = 6859; 16 · 100 = 1600: 11³ = 1331.
        assert_eq!(max_cells_per_side(100, 64.0), 18);
        assert_eq!(max_cells_per_side(100, 16.0), 11);
        // Exact cubes are reached, not missed by the cube root's rounding.
        for m in [1u64, 2, 3, 10, 47, 1000] {
            assert_eq!(max_cells_per_side((m * m * m) as usize, 1.0), m);
            assert_eq!(max_cells_per_side((m * m * m - 1) as usize, 1.0), m - 1);
        }
        assert_eq!(max_cells_per_side(5, f64::INFINITY), u64::MAX);
        assert_eq!(max_cells_per_side(0, 64.0), 0);
    }

    #[test]
    fn normal_densities_keep_cells_of_one_range_and_dilute_ones_are_capped() {
        let l = |n: usize, phi: f64| (n as f64 * std::f64::consts::PI / 6.0 / phi).cbrt();
        // φ ≥ 0.033: ⌊L/d⌋ cells per side, as before the cap (the golden files' boxes among them:
        // N = 49 at L = 8, N = 1000 at φ = 0.05).
        for (n, phi) in [
            (33, 0.05),
            (49, 0.05),
            (1000, 0.05),
            (2096, 0.05),
            (500, 0.034),
            (20_000, 0.3),
        ] {
            let box_length = l(n, phi);
            assert_eq!(
                cells_per_side(box_length, 1.0, n, 1024),
                box_length.floor() as u32,
                "N = {n}, φ = {phi}"
            );
        }
        assert_eq!(cells_per_side(8.0, 1.0, 49, 1024), 8);
        // φ = 1e-7, N = 100: L = 806 d, but 11 cells per side (1331 ≤ 16 N).
        let box_length = l(100, 1e-7);
        assert_eq!(cells_per_side(box_length, 1.0, 100, 1024), 11);
        assert!(cells(cells_per_side(box_length, 1.0, 100, 1024)) <= 16.0 * 100.0);
        // Every N at φ = 0.05 keeps its grid (⌊L⌋³ ≤ L³ = 10.47 N < 16 N), up to 10⁶.
        for n in (2..1_000_000).step_by(997) {
            let box_length = l(n, 0.05);
            let fit = box_length.floor() as u32;
            assert_eq!(
                cells_per_side(box_length, 1.0, n, 1024),
                fit.max(1),
                "N = {n}"
            );
        }
        // The ceiling and the floor of 1.
        assert_eq!(cells_per_side_with(1e6, 1.0, 1, f64::INFINITY, 1024), 1024);
        assert_eq!(cells_per_side(0.5, 1.0, 10, 1024), 1);
        assert_eq!(cells_per_side(f64::NAN, 1.0, 10, 1024), 1);
        assert_eq!(cells_per_side(f64::INFINITY, 1.0, 10, 1024), 5);
    }
}
