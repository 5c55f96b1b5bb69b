//! Neighbour lists of the event-driven engine for dense gases: each sphere keeps the spheres whose
//! list centres lie within a shell of d + δ of its own, and predicts collisions against those
//! only (at φ = 0.45 and δ = 0.6 d some 11 centres by the ideal-gas count, more with the contact
//! peak of g(r), against some 23 spheres in the 27 cells of side d, and 27 cell heads).
//!
//! The rule (after Smallenburg, Eur. Phys. J. E 45, 22 (2022), his "Single" variant; written
//! here from the rule, not his code). Sphere i's list was built when i was at its *centre*
//! c_i (its position then, wrapped into the box); i renews its list before it is δ/2 from c_i
//! (the *shell event*, [`crate::edmd::dynamics::shell_exit_time`], which replaces the cell
//! crossings while lists are on). Two spheres touch only at distance d, so at a collision their
//! centres are at most d + δ/2 + δ/2 apart: listing every pair with |c_i − c_j| < d + δ misses
//! none. The
//! criterion is on the two *centres*, so it is symmetric, and the lists are kept symmetric: a
//! renewal takes i out of its old neighbours' lists and writes it into its new ones'
//! ([`NeighbourLists::forget`], [`NeighbourLists::pair`]). The engine's invariant then holds as
//! with cells: after a renewal i predicts against its whole new list (it changed last), and a
//! prediction another sphere holds with i stays a true free-flight collision.
//!
//! Each entry carries, beside the neighbour's index, the periodic image it is seen through from
//! the list's owner (a code of 27, [`NeighbourLists::shifts`]), fixed while the two centres are:
//! positions stay unwrapped from their centres between renewals, so r = x_i − (x_j + shift) is
//! the pair's separation without a minimum image (whose `round` was a third of the list path's
//! instructions). A renewal rewrites every entry of the renewed sphere, in both directions.
//!
//! The centres are binned in the engine's cell grid, of cells at least d + δ wide (the 27 around a
//! centre hold every centre within d + δ); a sphere's cell is its centre's and changes only at its
//! renewal. Storage: a fixed number of slots per sphere (`stride`, u32 indices) and a u16 count,
//! the stride doubled on the rare overflow, and the centre (24 B): 154 B per sphere at φ = 0.45
//! and the default δ (32 slots), held only where lists are on (φ ≥ [`LIST_PHI`], or [`Lists::On`],
//! [`Lists::bytes_per_particle`]); the dilute layout is untouched.

use glam::DVec3;

/// Shell width δ (units of d) of [`Lists::Auto`]: chosen by measurement (docs/benchmarks-log.md,
/// "edmd neighbour lists").
pub const DEFAULT_DELTA: f64 = 0.6;

/// Solids fraction from which [`Lists::Auto`] turns lists on: 0.36. Why: CPU time decides (a
/// renewal walks two arrays per visited sphere, which instruction counts do not price). After the
/// branch-free list scans (session 16, branch edhigh: one candidate's time without a branch, four
/// lanes at a time, renewals without a branch on the distance) a quiet host (2026-12-25
/// 16:36–16:40 UTC, load 1.3–1.7, main 647442a, `edmd_rate N PHI E EPP calendar rescale 1.0 off
/// 16 off|0.6`, interleaved pairs, collisions per CPU second) gave at N = 10 976, e = 1: φ = 0.45
/// lists 1.49–1.61·10⁶ against cells 6.7–7.0·10⁵ (2.3×); 0.40 1.26–1.32·10⁶ against 6.2–7.6·10⁵
/// (1.7×); 0.375 lists won 4 of 4 (best 1.43×); 0.35 won 6 of 7 (best 1.27×), at e = 0.4 a tie
/// (best 7.92 against 7.81·10⁵); 0.30 the cells won 3 of 3 (best 0.98×; N = 2 048: 0.93×). So
/// the lists start just above the tie, at 0.36. Before (session 15) the crossover was near 0.43
/// and the constant 0.44; before that 1 (never), after measurements under load 9–17 that lost in
/// three of four (docs/benchmarks-log.md, "edmd neighbour lists"). The dilute gases of the paper
/// (φ ≤ 0.15) and the golden files keep the cells either way.
pub const LIST_PHI: f64 = 0.36;

/// How the engine finds a sphere's collision candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lists {
    /// Lists of shell [`DEFAULT_DELTA`] from φ ≥ [`LIST_PHI`] where the box holds 3 cells of
    /// d + δ per side; the 27 cells of the grid otherwise.
    Auto,
    /// The 27 cells of the grid (with cell crossings), at any φ.
    Off,
    /// Lists of shell width `delta` (in (0, 1) d) at any φ; the box must hold 3 cells of
    /// d + δ per side.
    On {
        /// Shell width δ in units of d.
        delta: f64,
    },
}

impl Lists {
    /// The shell width to use for `n` spheres in a box of side `l`, or `None` for the cells.
    pub fn delta(self, n: usize, l: f64) -> Option<f64> {
        match self {
            Lists::Off => None,
            Lists::On { delta } => Some(delta),
            Lists::Auto => {
                let phi = n as f64 * std::f64::consts::PI / 6.0 / l.powi(3);
                (phi >= LIST_PHI && l >= 3.0 * (1.0 + DEFAULT_DELTA)).then_some(DEFAULT_DELTA)
            }
        }
    }

    /// Bytes per sphere the lists take at first for `n` spheres in a box of side `l` (0 where
    /// they are off): what a memory estimate adds to the engine's [`crate::edmd::sim::BYTES_PER_PARTICLE`]
    /// in dense gases (a stride that widens on an overflow doubles its slots' part).
    pub fn bytes_per_particle(self, n: usize, l: f64) -> usize {
        let phi = n as f64 * std::f64::consts::PI / 6.0 / l.powi(3);
        self.delta(n, l).map_or(0, |d| {
            bytes_per_particle(NeighbourLists::first_stride(phi, d))
        })
    }
}

/// The symmetric neighbour lists and their centres.
#[derive(Debug, Clone)]
pub struct NeighbourLists {
    /// Shell width δ.
    pub delta: f64,
    /// Squared list cut-off (d + δ)².
    pub cut2: f64,
    /// The radius about its centre at which a sphere renews its list: δ/2, less 10⁻¹⁰ d so that
    /// round-off in the exit time never lets a sphere past δ/2 (its positions carry ~10⁻¹³ d).
    pub exit_radius: f64,
    /// Slots per sphere.
    stride: usize,
    count: Vec<u16>,
    slots: Vec<u32>,
    /// Where each sphere was when its list was built (wrapped into the box).
    pub centre: Vec<DVec3>,
    /// The periodic shift of each image code: code (a+1)·9 + (b+1)·3 + (c+1) is the shift
    /// L·(a, b, c), a, b, c ∈ {−1, 0, 1}; 32 entries so that a code masked to 5 bits needs no
    /// bounds check.
    pub shifts: [DVec3; 32],
}

/// Bits of an entry below the neighbour's index: its image code.
pub const CODE_BITS: u32 = 5;

/// The image code of a shift whose components are −L, 0 or L (their signs).
#[inline]
pub fn code_of(shift: DVec3) -> u32 {
    let s = |x: f64| (i32::from(x > 0.0) - i32::from(x < 0.0) + 1) as u32;
    s(shift.x) * 9 + s(shift.y) * 3 + s(shift.z)
}

/// An entry's neighbour index.
#[inline(always)]
pub fn index_of(entry: u32) -> usize {
    (entry >> CODE_BITS) as usize
}

/// Bytes per sphere of lists with `stride` slots: the slots, the count and the centre.
pub const fn bytes_per_particle(stride: usize) -> usize {
    stride * std::mem::size_of::<u32>() + std::mem::size_of::<u16>() + std::mem::size_of::<DVec3>()
}

impl NeighbourLists {
    /// Empty lists for `n` spheres at solids fraction `phi`, centres at the origin. The first
    /// stride is twice the mean count expected in the shell (ideal-gas estimate, 8 more, in
    /// multiples of 8), so that overflows ([`Self::pair`] doubles it) are rare.
    pub fn new(n: usize, phi: f64, delta: f64, box_length: f64) -> Self {
        assert!(delta > 0.0 && delta < 1.0, "shell width {delta}");
        assert!(
            n < 1 << (32 - CODE_BITS),
            "{n} spheres: an entry holds indices below 2^27"
        );
        let mut shifts = [DVec3::ZERO; 32];
        for (code, s) in shifts.iter_mut().enumerate().take(27) {
            let axis = |k: usize| ((code / k) % 3) as f64 - 1.0;
            *s = DVec3::new(axis(9), axis(3), axis(1)) * box_length;
        }
        let stride = Self::first_stride(phi, delta);
        Self {
            delta,
            cut2: (1.0 + delta) * (1.0 + delta),
            exit_radius: 0.5 * delta - 1e-10,
            stride,
            count: vec![0; n],
            slots: vec![0; n * stride],
            centre: vec![DVec3::ZERO; n],
            shifts,
        }
    }

    /// The first stride at solids fraction `phi` and shell `delta` (see [`Self::new`]).
    pub fn first_stride(phi: f64, delta: f64) -> usize {
        let density = 6.0 * phi / std::f64::consts::PI;
        let mean = density * 4.0 / 3.0 * std::f64::consts::PI * ((1.0 + delta).powi(3) - 1.0);
        ((2.0 * mean) as usize + 8).next_multiple_of(8)
    }

    /// Slots per sphere now.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Sphere `i`'s entries: neighbour index << [`CODE_BITS`] | image code.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        let s = i * self.stride;
        &self.slots[s..s + self.count[i] as usize]
    }

    /// Sphere `i`'s entries ([`Self::of`]) and the slots after them up to a multiple of 4 (the
    /// stride is a multiple of 8), for a scan four entries at a time that masks the lanes past the
    /// count ([`super::list_scan::earliest`]). Every slot holds the entry of some sphere: slots
    /// start at zero (sphere 0), and only entries are ever written (appends, the swap of
    /// [`Self::forget`], the renumbering's and the widening's copies into zeroed slots), so a
    /// padding slot indexes a sphere too and its lane reads a real record.
    #[inline(always)]
    pub fn padded(&self, i: usize) -> (&[u32], usize) {
        let s = i * self.stride;
        let c = self.count[i] as usize;
        (&self.slots[s..s + c.next_multiple_of(4)], c)
    }

    /// Empty every list.
    pub fn clear(&mut self) {
        self.count.iter_mut().for_each(|c| *c = 0);
    }

    /// Append `j` to `i`'s list and `i` to `j`'s (the pair is within the cut-off), `j` seen
    /// from `i` through image `code` (and `i` from `j` through the opposite one, 26 − code).
    #[inline]
    pub fn pair(&mut self, i: usize, j: usize, code: u32) {
        self.append(i, (j as u32) << CODE_BITS | code);
        self.append(j, (i as u32) << CODE_BITS | (26 - code));
    }

    /// Write `entry` after `i`'s last and count it where `keep` (a renewal's candidate, kept
    /// without a branch on its distance; [`Self::mirror`] then enters `i` in the lists of those
    /// kept). A full list is widened only for an entry kept, as [`Self::pair`] widens it.
    #[inline(always)]
    pub fn offer(&mut self, i: usize, entry: u32, keep: bool) {
        let c = self.count[i] as usize;
        if c == self.stride {
            if !keep {
                return;
            }
            self.widen();
        }
        self.slots[i * self.stride + c] = entry;
        self.count[i] += u16::from(keep);
    }

    /// Enter `i` in the list of every sphere of its own, through the opposite image (after
    /// [`Self::offer`]s: the lists are then what [`Self::pair`] of each would have made, in the
    /// same order).
    pub fn mirror(&mut self, i: usize) {
        for k in 0..self.count[i] as usize {
            let entry = self.slots[i * self.stride + k];
            self.append(
                index_of(entry),
                (i as u32) << CODE_BITS | (26 - (entry & 31)),
            );
        }
    }

    #[inline]
    fn append(&mut self, i: usize, j: u32) {
        if self.count[i] as usize == self.stride {
            self.widen();
        }
        self.slots[i * self.stride + self.count[i] as usize] = j;
        self.count[i] += 1;
    }

    /// Double the slots per sphere, keeping every list.
    #[cold]
    fn widen(&mut self) {
        let (old, new) = (self.stride, 2 * self.stride);
        assert!(new < u16::MAX as usize, "neighbour list of {new} slots");
        let mut slots = vec![0; self.count.len() * new];
        for (i, &c) in self.count.iter().enumerate() {
            let c = c as usize;
            slots[i * new..i * new + c].copy_from_slice(&self.slots[i * old..i * old + c]);
        }
        self.slots = slots;
        self.stride = new;
    }

    /// Take `i` out of the lists of its neighbours and empty its own (before a renewal).
    /// Each neighbour's list loses `i` by a swap with its last entry.
    pub fn forget(&mut self, i: usize) {
        let s = i * self.stride;
        for k in 0..self.count[i] as usize {
            let j = index_of(self.slots[s + k]);
            let sj = j * self.stride;
            let cj = self.count[j] as usize;
            // Found by a scan of the whole list with a conditional move, not a search that
            // stops at it: the stop was a mispredicted branch per neighbour.
            let at = self.slots[sj..sj + cj]
                .iter()
                .enumerate()
                .fold(
                    usize::MAX,
                    |at, (k, &m)| if index_of(m) == i { k } else { at },
                );
            assert!(at != usize::MAX, "neighbour lists are symmetric");
            self.slots[sj + at] = self.slots[sj + cj - 1];
            self.count[j] -= 1;
        }
        self.count[i] = 0;
    }

    /// Renumber: sphere `k` becomes the old `order[k]` (`new_of_old` its inverse), as the engine
    /// renumbers its particles ([`crate::edmd::sim::permute_in_place`] on the centres and counts;
    /// the slots are gathered, `stride` u32 per sphere, once per rescale).
    pub fn renumber(&mut self, order: &[u32], new_of_old: &[u32], seen: &mut Vec<u64>) {
        super::sim::permute_in_place(&mut self.centre, order, seen);
        let st = self.stride;
        let mut slots = vec![0u32; self.slots.len()];
        for (k, &old) in order.iter().enumerate() {
            let (old, c) = (old as usize, self.count[old as usize] as usize);
            for (to, &from) in slots[k * st..k * st + c]
                .iter_mut()
                .zip(&self.slots[old * st..old * st + c])
            {
                *to = new_of_old[index_of(from)] << CODE_BITS | (from & ((1 << CODE_BITS) - 1));
            }
        }
        self.slots = slots;
        super::sim::permute_in_place(&mut self.count, order, seen);
    }

    /// Every list's entries as a sorted vector (tests: the incremental lists against a fresh
    /// build).
    pub fn sorted(&self) -> Vec<Vec<u32>> {
        (0..self.count.len())
            .map(|i| {
                let mut l = self.of(i).to_vec();
                l.sort_unstable();
                l
            })
            .collect()
    }
}
