//! A state a run starts from that it did not make itself (`run --from DUMP`): the checks on it (a
//! box at least one diameter wide, no overlapping spheres, a finite, non-zero temperature; each
//! failure one line naming `--from` and the real cause, said before any engine is built, where an
//! engine would report it as something else: dem's "springs too soft", edmd's rescale factor 0),
//! and the [`Origin`] of a run that continues another's clock.

use glam::DVec3;

use crate::error::InputError;
use crate::state::{minimum_image, ParticleState};

/// Two spheres closer than this (in d) overlap. A dump is written with `{:e}` (17 significant
/// digits), and edmd's contacts are at 1 within a few ulp, so only a real overlap is this far in.
pub const OVERLAP_TOLERANCE: f64 = 1e-9;

/// Refuse a start state that no engine can run (`option` is the flag that gave it). `soft`: the
/// engine is a soft-sphere one, on which spheres in contact overlap (a dem dump has such pairs),
/// so only overlaps beyond its largest, [`crate::dem::config::MAX_OVERLAP`], are refused; on edmd
/// every overlap is.
pub fn check_start_state(
    state: &ParticleState,
    option: &str,
    file: &str,
    soft: bool,
) -> Result<(), InputError> {
    let l = state.box_length;
    if !(l.is_finite() && l >= 1.0) {
        return Err(InputError::new(
            option,
            format!("'{file}' has a box of side L = {l} d, smaller than one diameter: a periodic box must hold a sphere"),
        ));
    }
    if state.n() < 2 {
        return Err(InputError::new(
            option,
            format!(
                "'{file}' has {} particles: at least 2 are needed",
                state.n()
            ),
        ));
    }
    let t = state.temperature();
    if !(t.is_finite() && t > 0.0) {
        return Err(InputError::new(
            option,
            format!(
                "'{file}' has velocities whose temperature is {t:e} (infinite, NaN or zero): a run rescales the temperature to T0 = 1 and needs a finite, positive one"
            ),
        ));
    }
    if soft {
        let limit = crate::dem::config::MAX_OVERLAP;
        if let Some((i, j, r)) = first_closer_than(state, 1.0 - limit) {
            return Err(InputError::new(
                option,
                format!(
                    "'{file}' has particles {} and {} overlapping by {:.6} d (centres {r:.6} d apart), more than the {limit} d the soft-sphere engines allow",
                    i + 1,
                    j + 1,
                    1.0 - r
                ),
            ));
        }
    } else if let Some((i, j, r)) = first_overlap(state) {
        return Err(InputError::new(
            option,
            format!(
                "'{file}' has particles {} and {} overlapping (centres {r:.6} d apart, below one diameter): the spheres are hard, a start state must have none",
                i + 1,
                j + 1
            ),
        ));
    }
    Ok(())
}

/// The first pair (i < j) closer than 1 − [`OVERLAP_TOLERANCE`], by a cell list (cells of side
/// ≥ 1, so every overlapping pair is in neighbouring cells); all pairs when the grid has fewer
/// than 3 cells a side (neighbours would repeat).
pub fn first_overlap(state: &ParticleState) -> Option<(usize, usize, f64)> {
    first_closer_than(state, 1.0 - OVERLAP_TOLERANCE)
}

/// The first pair (i < j) whose centres are closer than `distance` ≤ 1 (the cell list of
/// [`first_overlap`]).
pub fn first_closer_than(state: &ParticleState, distance: f64) -> Option<(usize, usize, f64)> {
    let l = state.box_length;
    let limit = distance.powi(2);
    let close = |i: usize, j: usize| -> Option<(usize, usize, f64)> {
        let r2 = minimum_image(state.positions[i] - state.positions[j], l).length_squared();
        (r2 < limit).then(|| (i.min(j), i.max(j), r2.sqrt()))
    };
    // The one cell rule (`crate::cells`): cells of side ≥ 1 ≥ `distance`, at most k·N of them.
    let per_side = crate::cells::cells_per_side(l, 1.0, state.n(), 1 << 10) as usize;
    if per_side < 3 {
        for i in 0..state.n() {
            for j in (i + 1)..state.n() {
                if let Some(hit) = close(i, j) {
                    return Some(hit);
                }
            }
        }
        return None;
    }
    let side = l / per_side as f64;
    let cell = |x: DVec3| -> [usize; 3] {
        let c = |v: f64| ((v.rem_euclid(l) / side) as usize).min(per_side - 1);
        [c(x.x), c(x.y), c(x.z)]
    };
    let index = |c: [usize; 3]| (c[0] * per_side + c[1]) * per_side + c[2];
    let mut cells: std::collections::HashMap<usize, Vec<usize>> = Default::default();
    for (i, x) in state.positions.iter().enumerate() {
        cells.entry(index(cell(*x))).or_default().push(i);
    }
    for (i, x) in state.positions.iter().enumerate() {
        let c = cell(*x);
        for nc in crate::cells::stencil(c, per_side) {
            for &j in cells.get(&index(nc)).into_iter().flatten() {
                if j > i {
                    if let Some(hit) = close(i, j) {
                        return Some(hit);
                    }
                }
            }
        }
    }
    None
}

/// Where a run starts on the clock of the run it continues: zero cpp, collisions and time and a
/// unit rescaling factor for a fresh run (and for a dump that does not say where it was taken);
/// for `run --from` a dump of ours, the dump's cpp, physical time and rescaling factor. The run
/// loop adds it to what the engine counts from its own start (docs/run.md "Restarts").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Origin {
    /// Collisions per particle since the melt at the start.
    pub cpp: f64,
    /// Collisions since the melt at the start (cpp·N/2).
    pub collisions: u64,
    /// Physical time since the melt at the start.
    pub time: f64,
    /// The factor S between the engine's velocities at its start and the physical ones.
    pub velocity_scale: f64,
    /// ln of `time` (−∞ at 0) and of `velocity_scale`: exact where those have left f64's
    /// range ([`crate::protocol::scales`]).
    pub ln_time: f64,
    /// ln S.
    pub ln_velocity_scale: f64,
}

impl Default for Origin {
    fn default() -> Self {
        Self {
            cpp: 0.0,
            collisions: 0,
            time: 0.0,
            velocity_scale: 1.0,
            ln_time: f64::NEG_INFINITY,
            ln_velocity_scale: 0.0,
        }
    }
}

impl Origin {
    /// The origin of a run continued from a dump of `state` taken at `cpp` and physical time
    /// `time` with cumulative rescaling factor S (the dump's velocities are S times the physical
    /// ones), each as (plain value, logarithm): the plain one as the dump wrote it (infinite
    /// where it had left f64's range), the logarithm exact. Every engine starts by scaling the
    /// state to exactly T0, one more factor √(T0/T), which the origin's factor includes.
    pub fn continuing(
        state: &ParticleState,
        cpp: f64,
        time: (f64, f64),
        velocity_scale: (f64, f64),
    ) -> Self {
        let t = state.temperature();
        let f = (crate::protocol::T0 / t).sqrt();
        Self {
            cpp,
            collisions: crate::protocol::collisions_at(cpp, state.n()),
            time: time.0,
            velocity_scale: velocity_scale.0 * f,
            ln_time: time.1,
            ln_velocity_scale: velocity_scale.1 + f.ln(),
        }
    }

    /// ln of the time on the continued clock, given ln of the engine's own physical time.
    pub fn time_at(&self, ln_engine_time: f64) -> f64 {
        super::scales::ln_add(self.ln_time, self.ln_velocity_scale + ln_engine_time)
    }

    /// ln of the cumulative factor, given ln of the engine's own.
    pub fn scale_at(&self, ln_engine_scale: f64) -> f64 {
        self.ln_velocity_scale + ln_engine_scale
    }

    /// Whether this is the start of a fresh count (cpp 0).
    pub fn is_fresh(&self) -> bool {
        *self == Self::default()
    }

    /// The first of the points 0, `every`, 2·`every`, … at or above this origin (within
    /// round-off of a dump taken at one of them), as its index: samples and dumps continue on
    /// the grid of the run that was continued.
    pub fn first_index(&self, every: f64) -> u64 {
        (self.cpp / every + 1e-9).floor().max(0.0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cell_list_finds_the_same_overlaps_as_all_pairs() {
        // The slow control: a fresh random state (no overlaps) and the same with one sphere moved
        // onto another, against min_pair_distance_all_pairs.
        let mut state = crate::state::initial_state(500, 0.2, 1.0, 3).unwrap();
        assert!(state.min_pair_distance_all_pairs() >= 1.0 - OVERLAP_TOLERANCE);
        assert_eq!(first_overlap(&state), None);
        state.positions[77] = state.positions[12] + DVec3::new(0.3, 0.2, 0.0);
        let hit = first_overlap(&state).expect("the moved sphere overlaps");
        assert_eq!((hit.0, hit.1), (12, 77));
        assert!((hit.2 - state.min_pair_distance_all_pairs()).abs() < 1e-12);
        // Across the periodic boundary.
        let mut state = crate::state::initial_state(500, 0.2, 1.0, 3).unwrap();
        let l = state.box_length;
        state.positions[0] = DVec3::new(0.1, 5.0, 5.0);
        state.positions[1] = DVec3::new(l - 0.2, 5.0, 5.0);
        assert!(state.separation(0, 1).length() < 0.31);
        assert!(first_overlap(&state).is_some());
        // A dilute box (N = 50, φ = 10⁻⁴: L = 64 d, capped at 9 cells per side of side 7.1 d)
        // finds the same pairs, across its boundary too.
        let mut state = crate::state::initial_state(50, 1e-4, 1.0, 3).unwrap();
        let l = state.box_length;
        assert_eq!(crate::cells::cells_per_side(l, 1.0, 50, 1 << 10), 9);
        assert_eq!(first_overlap(&state), None);
        state.positions[30] = state.positions[4] + DVec3::new(0.0, 0.5, 0.4);
        let hit = first_overlap(&state).expect("the moved sphere overlaps");
        assert_eq!((hit.0, hit.1), (4, 30));
        assert!((hit.2 - state.min_pair_distance_all_pairs()).abs() < 1e-12);
        state.positions[30] = DVec3::new(l - 0.1, l - 0.2, 0.3);
        state.positions[4] = DVec3::new(0.3, 0.1, l - 0.1);
        assert_eq!(first_overlap(&state).map(|h| (h.0, h.1)), Some((4, 30)));
    }
}
