//! The event-driven engine: cell list, one queue entry per particle with lazy invalidation, and
//! delayed states (a particle's position is advanced only when an event touches it).
//!
//! Bookkeeping (docs/model.md §4). Each particle stores its position at its own time stamp `t`; its
//! position now is x + v (now − t). It owns one live queue entry: the earlier of its best
//! predicted collision and its next cell-wall crossing ([`NextEvent`]). Invariant: for every pair
//! that will collide next, the member that changed last (velocity or neighbourhood) has predicted
//! it, and either holds it or holds an earlier event whose processing repeats the prediction.
//! Hence:
//! - after a collision both partners predict against all 27 neighbour cells;
//! - after a crossing the particle only scans the 9 cells that became neighbours and keeps its
//!   stored collision (its trajectory did not change), unless that partner has collided since;
//! - a popped collision whose partner has collided since (its count changed) is stale: the
//!   particle predicts again from scratch.
//!
//! With [`EdmdConfig::lists`] on (on request, or by default from φ ≥ [`super::neighbours::LIST_PHI`], today 0.36)
//! the engine predicts against neighbour lists instead ([`super::neighbours`]): after a collision a sphere predicts
//! against its list only, and its second event is the *shell event* (it may have moved δ/2 from
//! where its list was built; it renews the list through cells of side ≥ d + δ and predicts
//! against the whole new list) in place of the cell crossings, which the lists do without.
//!
//! Velocity rescaling ([`Edmd::scale_velocities`]) synchronises every particle, removes the mean
//! velocity, maps the predicted times, and at every [`EdmdConfig::renumber_every`]-th rescale
//! renumbers the particles in cell order for memory locality (the sums over the particles run in
//! the cell order of the last rescale, so that when it renumbers changes no sum; only the
//! queue's tie-break by slot index still sees the numbering);
//! collisions and states are always reported with the starting state's indices.
//!
//! Inelastic collapse (infinitely many collisions in a finite time, McNamara & Young 1992) is
//! detected when one particle suffers [`CollapseCriterion::count`] consecutive collisions each
//! less than [`CollapseCriterion::interval`] after its previous one. The optional TC model
//! (Luding & McNamara 1998) makes a collision elastic when either partner collided less than
//! `tc` before, which removes the collapse.

use std::f64::consts::PI;
use std::num::NonZeroU32;

use glam::DVec3;

use super::cells::{coords, face, CellCoords, CellGrid, NEIGHBOURS};
use super::collision::{collide, ImpulseTransfer};
use super::dynamics::pair_collision_time;
use super::event::{Collision, NextEvent, QueueEntry, NONE};
use super::list_scan::{earliest, exit_time, Flight, Probe};
use super::neighbours::{code_of, index_of, Lists, NeighbourLists, CODE_BITS};
use super::queue::EventQueue;
use crate::state::{minimum_image, wrap_position, ParticleState};

/// Failures of the event-driven engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EdmdError {
    /// The box holds fewer than 3 cells of side ≥ d per side.
    #[error("box side L/d = {box_length:.3} is below 3: the event-driven engine needs at least 3 cells of one diameter per side; use more particles (--n) or a lower --phi")]
    BoxTooSmall {
        /// Box side in units of d.
        box_length: f64,
    },
    /// Two spheres of the starting state overlap.
    #[error("spheres {i} and {j} of the starting state overlap (distance {distance:.6} < 1): hard spheres cannot start overlapping")]
    Overlap {
        /// First sphere.
        i: usize,
        /// Second sphere.
        j: usize,
        /// Their centre distance in units of d.
        distance: f64,
    },
    /// A position or velocity is NaN or infinite.
    #[error("particle {0} has a non-finite position or velocity")]
    NonFinite(usize),
    /// The restitution coefficient is outside (0, 1].
    #[error("restitution {0} is outside (0, 1]")]
    Restitution(f64),
    /// Neighbour lists asked for with a shell outside (0, 1) d, or in a box that does not hold
    /// 3 cells of d + δ per side.
    #[error("neighbour-list shell δ = {delta} needs 0 < δ < 1 and a box of at least 3(1 + δ) d (L/d = {box_length:.3}): use a smaller shell, more particles (--n) or the cells (Lists::Off)")]
    Shell {
        /// Box side in units of d.
        box_length: f64,
        /// The shell width asked for.
        delta: f64,
    },
}

/// Default smallest cell side, in units of d.
pub const DEFAULT_MIN_CELL_SIDE: f64 = 1.0;

/// When a particle counts as collapsing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollapseCriterion {
    /// A collision less than this engine time after the particle's previous one is "rapid".
    /// Default 1e-9 (units of d/√(T0/m), the time to cross a diameter at the rescaled
    /// temperature T0 = 1): reached only after dozens of geometrically shrinking collision
    /// intervals, and about 10⁻⁹ of a mean free time in a fluid.
    pub interval: f64,
    /// This many consecutive rapid collisions of one particle mean collapse. Default 20: in the
    /// three-sphere collapse the normal velocities shrink by ~2.5 per collision and reach
    /// round-off (after which the cluster moves rigidly) within ~40 collisions, so the count must
    /// be well below that; a fluid never gives even two such collisions in a row. A byte: the
    /// engine counts each particle's run of rapid collisions in one (1 B per particle, not 4).
    pub count: u8,
}

impl Default for CollapseCriterion {
    fn default() -> Self {
        Self {
            interval: 1e-9,
            count: 20,
        }
    }
}

/// What the engine simulates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdmdConfig {
    /// Normal restitution coefficient e in (0, 1].
    pub restitution: f64,
    /// TC model: a collision within this engine time of either partner's previous collision is
    /// elastic. `None` switches it off.
    pub tc: Option<f64>,
    /// Collapse detection.
    pub collapse: CollapseCriterion,
    /// Smallest cell side (≥ 1 = d). Wider cells mean fewer crossing events but more pairs per
    /// prediction; see BENCHMARKS.md for the measured best. Ignored where it would leave fewer
    /// than 3 cells per side.
    pub min_cell_side: f64,
    /// At most this many cells per particle ([`crate::cells::CELLS_PER_PARTICLE`] by default;
    /// infinite: the uncapped grid of ⌊L/d⌋³ cells, the control in tests/all/edmd.rs).
    pub cells_per_particle: f64,
    /// Neighbour lists or the 27 cells ([`Lists::Auto`]: lists from φ ≥
    /// [`super::neighbours::LIST_PHI`]). With lists the cells are at least d + δ wide.
    pub lists: Lists,
    /// Renumber the particles in cell order at every this many rescales
    /// ([`Edmd::scale_velocities`]), the first one included ([`RENUMBER_EVERY`] by default; 1:
    /// at every rescale, the control in tests/all/edmd.rs). Between renumberings the engine
    /// keeps the cell order it would have numbered the particles in, and sums over them in that
    /// order ([`Edmd::momentum`]), so the rescale factors and the removed mean velocity are
    /// those of renumbering at every rescale. What still depends on the numbering is the
    /// queue's tie-break (time, then slot index: [`super::event::QueueEntry::key`]): two events
    /// at the same time to the last bit (an overlapping pair collides at once, at `now`) may
    /// then be taken in the other order, and the trajectory changes from there.
    pub renumber_every: NonZeroU32,
}

/// Default [`EdmdConfig::renumber_every`]: every 8th rescale, 6% fewer instructions at φ = 0.05
/// than every one, the same events in the tests and the goldens (docs/benchmarks-log.md, "edmd
/// at low density (issue 25, 2026-12-25, branch edmdlow)").
pub const RENUMBER_EVERY: NonZeroU32 = NonZeroU32::new(8).unwrap();

impl EdmdConfig {
    /// Elastic spheres, no TC, default collapse criterion.
    pub fn elastic() -> Self {
        Self {
            restitution: 1.0,
            tc: None,
            collapse: CollapseCriterion::default(),
            min_cell_side: DEFAULT_MIN_CELL_SIDE,
            cells_per_particle: crate::cells::CELLS_PER_PARTICLE,
            lists: Lists::Auto,
            renumber_every: RENUMBER_EVERY,
        }
    }
}

/// How a run of [`Edmd::run_collisions`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The requested number of collisions was reached.
    Reached,
    /// Inelastic collapse was detected (see [`Edmd::collapsed`]).
    Collapsed,
    /// No event is left (all particles at rest or flying apart forever).
    NoEvents,
}

/// The result of one processed event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// A pair collided.
    Collision(Collision),
    /// A particle crossed a cell wall, or (with neighbour lists) renewed its list.
    Crossing,
    /// The queue is empty.
    Idle,
}

/// Where collapse was detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollapseInfo {
    /// The particle with too many rapid collisions.
    pub particle: usize,
    /// Engine time.
    pub time: f64,
    /// Collisions so far.
    pub collisions: u64,
}

/// One particle: position at its own time `t`, velocity, collision count and the next particle in
/// its cell. 64 bytes: one cache line per neighbour visited in the pair loop.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Particle {
    x: DVec3,
    v: DVec3,
    t: f64,
    count: u32,
    next: u32,
}

/// The neighbour-list scan reads a candidate's flight from its record ([`super::list_scan`]).
impl Flight for Particle {
    #[inline(always)]
    fn position(&self) -> DVec3 {
        self.x
    }
    #[inline(always)]
    fn velocity(&self) -> DVec3 {
        self.v
    }
    #[inline(always)]
    fn stamp(&self) -> f64 {
        self.t
    }
}

/// Bytes the engine holds per particle beside its cell heads and its event queue: the particle
/// (64 B), its next events (32 B), its original index and its cell (4 B each), the cell order
/// of the last renumbering that the sums follow between renumberings (4 B; [`EdmdConfig::
/// renumber_every`]), its last collision's time (8 B) and its run of rapid collisions (1 B): 117 B.
/// The admission counts from it.
/// Lists, where on (φ ≥ [`super::neighbours::LIST_PHI`]), are held beside it
/// ([`Lists::bytes_per_particle`], 154 B at φ = 0.45; not counted by the admission yet).
pub const BYTES_PER_PARTICLE: usize = std::mem::size_of::<Particle>()
    + std::mem::size_of::<NextEvent>()
    + 3 * std::mem::size_of::<u32>()
    + std::mem::size_of::<f64>()
    + std::mem::size_of::<u8>();

/// Scratch bytes per particle of the renumbering at a rescale ([`Edmd::scale_velocities`]): the
/// cell order and its inverse (4 B each; and a bit per particle, rounded away), held while the
/// engine has given its queue back (it is rebuilt after the renumbering).
pub const RENUMBER_BYTES_PER_PARTICLE: usize = 2 * std::mem::size_of::<u32>();

/// The event-driven hard-sphere engine over event queue `Q`.
pub struct Edmd<Q: EventQueue> {
    config: EdmdConfig,
    p: Vec<Particle>,
    /// Original index (as in the starting state) of each internal slot: particles are renumbered
    /// in cell order at every [`EdmdConfig::renumber_every`]-th rescale so that neighbours sit
    /// close in memory.
    id: Vec<u32>,
    /// The slots in the cell order of the last rescale, where that rescale did not renumber
    /// (empty where it did, or before the first: then the slots' own order is that order). The
    /// sums over the particles run in it ([`Edmd::sum_in_cell_order`]): their rounding is then
    /// that of renumbering at every rescale, whatever `renumber_every`.
    cell_order: Vec<u32>,
    /// Rescales so far (a renumbering is due at every `renumber_every`-th, the first included).
    rescales: u64,
    /// Each particle's cell, as coordinates (its index is [`CellGrid::index`] of them).
    cell: Vec<CellCoords>,
    next: Vec<NextEvent>,
    last_collision: Vec<f64>,
    /// Each particle's run of consecutive rapid collisions (saturating; compared with
    /// [`CollapseCriterion::count`], a byte too).
    rapid: Vec<u8>,
    grid: CellGrid,
    /// The neighbour lists, where they are on (dense gases); `None`: the 27 cells and crossings.
    lists: Option<NeighbourLists>,
    queue: Q,
    /// The cell heads and the queue are given back while a sample's state is out
    /// ([`Edmd::park`]), rebuilt before the next event.
    parked: bool,
    now: f64,
    elapsed_before: f64,
    collisions: u64,
    events: u64,
    stale: u64,
    collapsed: Option<CollapseInfo>,
    /// The collisional change of chosen currents, summed at each collision where one was handed
    /// over ([`Edmd::set_impulse_transfer`]); `None` (the default): nothing is summed.
    transfer: Option<ImpulseTransfer>,
}

impl<Q: EventQueue> std::fmt::Debug for Edmd<Q> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Edmd")
            .field("n", &self.p.len())
            .field("now", &self.now)
            .field("collisions", &self.collisions)
            .field("events", &self.events)
            .field("queue", &self.queue.name())
            .finish()
    }
}

/// Cells per side of the engine's grid for `n` particles in a box of side `l`: the one rule of
/// [`crate::cells`] (cells at least `min_cell_side` wide, and d; at most `cells_per_particle`
/// cells per particle, at most 2^10 per side so that a cell index fits a u32), and at least 3
/// per side, which the 27-cell stencil needs to visit 27 distinct cells (`None`: the box is
/// under 3 d). Where `min_cell_side` leaves fewer than 3 cells, cells of side d are used.
pub fn cells_per_side(
    l: f64,
    min_cell_side: f64,
    n: usize,
    cells_per_particle: f64,
) -> Option<u32> {
    if !(l.is_finite() && l >= 3.0) {
        return None;
    }
    let rule = |side: f64| crate::cells::cells_per_side_with(l, side, n, cells_per_particle, 1024);
    let wide = rule(min_cell_side.max(1.0));
    let per_side = if wide >= 3 { wide } else { rule(1.0) };
    Some(per_side.max(3))
}

/// Reorder `v` in place so that `v[k]` becomes the old `v[order[k]]` (`order` a permutation of
/// `0..v.len()`): the gather `order.iter().map(|&o| v[o])` without its copy, by following the
/// permutation's cycles (`seen`: scratch, one bit per element). tests/all/edmd.rs compares it
/// with that gather on random permutations.
pub fn permute_in_place<T: Copy>(v: &mut [T], order: &[u32], seen: &mut Vec<u64>) {
    assert_eq!(v.len(), order.len(), "one source index per element");
    seen.clear();
    seen.resize(v.len().div_ceil(64), 0);
    for start in 0..v.len() {
        if seen[start / 64] >> (start % 64) & 1 == 1 {
            continue;
        }
        let first = v[start];
        let mut k = start;
        loop {
            seen[k / 64] |= 1 << (k % 64);
            let from = order[k] as usize;
            if from == start {
                v[k] = first;
                break;
            }
            v[k] = v[from];
            k = from;
        }
    }
}

impl<Q: EventQueue> Edmd<Q> {
    /// An engine at time 0 from `state` (positions wrapped into the box; overlaps refused).
    pub fn new(state: &ParticleState, config: EdmdConfig, queue: Q) -> Result<Self, EdmdError> {
        let (grid, p, cell) = Self::particles_of(state, &config)?;
        Self::assemble(grid, p, cell, config, queue)
    }

    /// [`Edmd::new`], taking `state` and dropping it once the particles are copied, before the
    /// next events and the queue are allocated: the 48 B per particle of the state are then not
    /// held beside the whole engine (the set-up's peak of a large run, issue 25's memory).
    pub fn from_state(
        state: ParticleState,
        config: EdmdConfig,
        queue: Q,
    ) -> Result<Self, EdmdError> {
        let (grid, p, cell) = Self::particles_of(&state, &config)?;
        drop(state);
        Self::assemble(grid, p, cell, config, queue)
    }

    /// The grid (its lists filled), the particles and their cells from `state`, refused where
    /// `config` or the state cannot be simulated.
    fn particles_of(
        state: &ParticleState,
        config: &EdmdConfig,
    ) -> Result<(CellGrid, Vec<Particle>, Vec<CellCoords>), EdmdError> {
        if !(config.restitution > 0.0 && config.restitution <= 1.0) {
            return Err(EdmdError::Restitution(config.restitution));
        }
        let l = state.box_length;
        let n = state.n();
        let delta = config.lists.delta(n, l);
        let min_side = config.min_cell_side.max(delta.map_or(1.0, |d| 1.0 + d));
        let per_side = cells_per_side(l, min_side, n, config.cells_per_particle)
            .ok_or(EdmdError::BoxTooSmall { box_length: l })?;
        if let Some(delta) = delta {
            // cells_per_side falls back to cells of d where wide ones leave fewer than 3.
            if !(delta > 0.0 && delta < 1.0 && l / per_side as f64 >= 1.0 + delta) {
                return Err(EdmdError::Shell {
                    box_length: l,
                    delta,
                });
            }
        }
        let mut grid = CellGrid::new(l, per_side);
        let mut p = Vec::with_capacity(n);
        let mut cell = Vec::with_capacity(n);
        for i in 0..n {
            let (x, v) = (state.positions[i], state.velocities[i]);
            if !(x.is_finite() && v.is_finite()) {
                return Err(EdmdError::NonFinite(i));
            }
            let x = wrap_position(x, l);
            let c = grid.cell_of(x);
            p.push(Particle {
                x,
                v,
                t: 0.0,
                count: 0,
                next: grid.head[c as usize],
            });
            grid.head[c as usize] = i as u32;
            cell.push(CellCoords::pack(coords(c, per_side)));
        }
        Ok((grid, p, cell))
    }

    /// The engine at time 0 over particles `p` in cells `cell` of `grid`: overlaps refused,
    /// every next event predicted, the queue filled.
    fn assemble(
        grid: CellGrid,
        p: Vec<Particle>,
        cell: Vec<CellCoords>,
        config: EdmdConfig,
        queue: Q,
    ) -> Result<Self, EdmdError> {
        let n = p.len();
        // The lists' shell as `particles_of` chose it (it refused a box too small for it).
        let l = grid.box_length;
        let delta = config.lists.delta(n, l);
        let mut sim = Self {
            config,
            p,
            id: (0..n as u32).collect(),
            cell_order: Vec::new(),
            rescales: 0,
            cell,
            next: vec![NextEvent::EMPTY; n],
            last_collision: vec![f64::NEG_INFINITY; n],
            rapid: vec![0; n],
            grid,
            lists: delta.map(|d| NeighbourLists::new(n, n as f64 * PI / 6.0 / l.powi(3), d, l)),
            queue,
            parked: false,
            now: 0.0,
            elapsed_before: 0.0,
            collisions: 0,
            events: 0,
            stale: 0,
            collapsed: None,
            transfer: None,
        };
        sim.refill_occupancy();
        sim.check_overlaps()?;
        if let Some(lists) = &mut sim.lists {
            lists
                .centre
                .copy_from_slice(&sim.p.iter().map(|p| p.x).collect::<Vec<_>>());
            for i in 0..n {
                sim.pair_up(i, false);
            }
        }
        sim.predict_all();
        Ok(sim)
    }

    /// Refuse overlapping starts (a round-off of 1e-9 in the distance is tolerated: dumps carry
    /// positions to limited precision, and a touching pair is resolved by the overlap rule).
    fn check_overlaps(&self) -> Result<(), EdmdError> {
        for i in 0..self.p.len() {
            let c = self.cell[i].unpack();
            for d in NEIGHBOURS {
                let (nc, shift) = self.grid.neighbour(c, d);
                let mut b = self.grid.head[nc as usize];
                while b != NONE {
                    let j = b as usize;
                    if j > i {
                        let r = self.p[i].x - (self.p[j].x + shift);
                        let dist = r.length();
                        if dist < 1.0 - 1e-9 {
                            return Err(EdmdError::Overlap {
                                i,
                                j,
                                distance: dist,
                            });
                        }
                    }
                    b = self.p[j].next;
                }
            }
        }
        Ok(())
    }

    /// Predict every particle's next event and rebuild the queue.
    fn predict_all(&mut self) {
        for i in 0..self.p.len() {
            self.advance(i);
            self.predict_full_record(i);
        }
        self.rebuild_queue();
    }

    /// Empty the queue and push every particle's stored next event (stamps bumped).
    fn rebuild_queue(&mut self) {
        let n = self.p.len();
        let mut sum = 0.0;
        let mut finite = 0usize;
        for ne in &self.next {
            let t = ne.time();
            if t.is_finite() {
                sum += t - self.now;
                finite += 1;
            }
        }
        let mean_delay = if finite > 0 { sum / finite as f64 } else { 1.0 };
        self.queue.reset(self.now, mean_delay, n);
        for i in 0..n {
            self.push(i);
        }
    }

    /// Number of particles.
    pub fn n(&self) -> usize {
        self.p.len()
    }

    /// Engine time since the last rescale or rebase.
    pub fn time(&self) -> f64 {
        self.now
    }

    /// Engine time since the start, summed over rebases (in the units of each segment).
    pub fn total_time(&self) -> f64 {
        self.elapsed_before + self.now
    }

    /// Collisions processed.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Events processed: collisions and cell crossings (stale queue entries are not counted).
    pub fn events(&self) -> u64 {
        self.events
    }

    /// Stale queue entries popped and dropped, plus collisions found stale and re-predicted.
    pub fn stale_events(&self) -> u64 {
        self.stale
    }

    /// Cells per side of the grid.
    pub fn cells_per_side(&self) -> u32 {
        self.grid.per_side
    }

    /// The configuration in use.
    pub fn config(&self) -> &EdmdConfig {
        &self.config
    }

    /// Change the restitution (after an elastic melt). Predictions do not depend on it.
    pub fn set_restitution(&mut self, e: f64) -> Result<(), EdmdError> {
        if !(e > 0.0 && e <= 1.0) {
            return Err(EdmdError::Restitution(e));
        }
        self.config.restitution = e;
        Ok(())
    }

    /// Switch the TC model on (`Some(tc)`) or off.
    pub fn set_tc(&mut self, tc: Option<f64>) {
        self.config.tc = tc;
    }

    /// Where collapse was detected, if it was (the particle as an index of the starting state).
    pub fn collapsed(&self) -> Option<CollapseInfo> {
        self.collapsed.map(|c| CollapseInfo {
            particle: self.id[c.particle] as usize,
            ..c
        })
    }

    /// Advance particle `i` to now.
    #[inline]
    fn advance(&mut self, i: usize) {
        let p = &mut self.p[i];
        p.x += p.v * (self.now - p.t);
        p.t = self.now;
    }

    /// Bring every particle to now (positions exact up to round-off, wrapped into the box).
    pub fn synchronize(&mut self) {
        for i in 0..self.p.len() {
            self.advance(i);
        }
    }

    /// Copy the state at the current time into `state` (resized as needed).
    pub fn write_state(&mut self, state: &mut ParticleState) {
        self.synchronize();
        state.box_length = self.grid.box_length;
        state.positions.clear();
        state.velocities.clear();
        state.positions.resize(self.p.len(), DVec3::ZERO);
        state.velocities.resize(self.p.len(), DVec3::ZERO);
        for (p, &id) in self.p.iter().zip(&self.id) {
            state.positions[id as usize] = wrap_position(p.x, self.grid.box_length);
            state.velocities[id as usize] = p.v;
        }
    }

    /// The state at the current time.
    pub fn state(&mut self) -> ParticleState {
        let mut s = ParticleState {
            box_length: self.grid.box_length,
            positions: Vec::new(),
            velocities: Vec::new(),
        };
        self.write_state(&mut s);
        s
    }

    /// `f` of every particle summed in the order the particles would be numbered in had every
    /// rescale renumbered them: the cell order of the last rescale (`cell_order`), which
    /// is the slots' own order where that rescale renumbered. A float sum's rounding depends on
    /// its order, and the rescale factor and the removed mean velocity come from these sums: in
    /// the slots' order, skipping a renumbering would change every trajectory in its last bits.
    fn sum_in_cell_order<T: std::iter::Sum<T>>(&self, f: impl Fn(&Particle) -> T) -> T {
        if self.cell_order.is_empty() {
            self.p.iter().map(f).sum()
        } else {
            self.cell_order
                .iter()
                .map(|&s| f(&self.p[s as usize]))
                .sum()
        }
    }

    /// Kinetic energy Σ ½ v² (m = 1).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.sum_in_cell_order(|p| p.v.length_squared())
    }

    /// Total momentum Σ v, summed in the cell order of the last rescale (so that it does not
    /// depend on when the particles were last renumbered: [`EdmdConfig::renumber_every`]).
    pub fn momentum(&self) -> DVec3 {
        self.sum_in_cell_order(|p| p.v)
    }

    /// Granular temperature m⟨V²⟩/3 relative to the mean velocity (summed as
    /// [`Edmd::momentum`] is).
    pub fn temperature(&self) -> f64 {
        let n = self.p.len() as f64;
        let mean = self.momentum() / n;
        self.sum_in_cell_order(|p| (p.v - mean).length_squared()) / (3.0 * n)
    }

    /// Replace every velocity v by `factor`·(v − v̄), v̄ the mean velocity, and restart the clock
    /// at 0. For hard spheres this only relabels time: relative velocities, hence every
    /// predicted collision, keep their order at delay/`factor` from now, so the sequence of
    /// collisions is unchanged (tested). Removing v̄ matters: the total momentum is zero only to
    /// round-off, and repeated rescaling by factors > 1 (a cooling gas) would otherwise amplify
    /// that drift until the whole gas streams across the cells (after ~250 cpp at e = 0.4, where
    /// the cumulative factor reaches 10¹⁵). Cell crossings are predicted again.
    pub fn scale_velocities(&mut self, factor: f64) {
        assert!(
            factor > 0.0 && factor.is_finite(),
            "rescale factor {factor}"
        );
        self.synchronize();
        if let Some(t) = &mut self.transfer {
            t.rescale(factor);
        }
        let now = self.now;
        let mean = self.momentum() / self.p.len() as f64;
        let map = |t: f64| (t - now) / factor;
        for i in 0..self.p.len() {
            let p = &mut self.p[i];
            p.v = (p.v - mean) * factor;
            p.t = 0.0;
            let (dt, axis, dir) = match &self.lists {
                None => self.grid.crossing(self.cell[i].unpack(), p.x, p.v),
                Some(lists) => (
                    exit_time(p.x - lists.centre[i], p.v, lists.exit_radius),
                    0,
                    1,
                ),
            };
            let ne = &mut self.next[i];
            ne.collision_time = map(ne.collision_time);
            ne.crossing_time = dt;
            ne.crossing_axis = axis;
            ne.crossing_dir = dir;
            let last = &mut self.last_collision[i];
            *last = map(*last);
        }
        self.elapsed_before += now;
        self.now = 0.0;
        self.rebuild_after_velocity_change();
    }

    /// After every particle's velocity changed at one time (all synchronised, every next event
    /// stored again for the new velocities): the cell order taken, the particles renumbered in
    /// it where due ([`EdmdConfig::renumber_every`]; else the order kept for the sums,
    /// [`Edmd::sum_in_cell_order`]), and the queue rebuilt. The queue is given back first, so
    /// that the renumbering's scratch is not held beside it (a large run's peak, issue 25's
    /// memory); parked heads are needed for the cell order.
    fn rebuild_after_velocity_change(&mut self) {
        self.queue.release();
        self.restore_heads();
        self.parked = false;
        let mut order = std::mem::take(&mut self.cell_order);
        self.take_cell_order(&mut order);
        if self.rescales % u64::from(self.config.renumber_every.get()) == 0 {
            self.renumber(&order);
        } else {
            self.cell_order = order;
        }
        self.rescales += 1;
        self.rebuild_queue();
    }

    /// The slots cell by cell, each cell's list in its link order, into `order` (cleared first).
    /// The lists' order depends on no numbering (arrivals are linked at the head, and
    /// [`Edmd::renumber`] relinks each list in the order it had), so neither does this one.
    fn take_cell_order(&self, order: &mut Vec<u32>) {
        order.clear();
        order.reserve_exact(self.p.len());
        let mut walk = |head: u32| {
            let mut b = head;
            while b != NONE {
                order.push(b);
                b = self.p[b as usize].next;
            }
        };
        if self.grid.occupancy.is_empty() {
            self.grid.head.iter().for_each(|&h| walk(h));
        } else {
            // The occupied cells only, in the same order (most heads are empty when dilute).
            self.grid
                .for_each_occupied(|cell| walk(self.grid.head[cell as usize]));
        }
        debug_assert_eq!(order.len(), self.p.len());
    }

    /// Renumber the particles in `order` (the cell order of [`Edmd::take_cell_order`]; all at
    /// the same time stamp, between events), so that the particles of neighbouring cells are
    /// close in memory: at N = 10⁵ the pair loop is otherwise bound by cache misses. Observers
    /// never see it: collisions and states use the original indices.
    fn renumber(&mut self, order: &[u32]) {
        let n = self.p.len();
        let mut new_of_old = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        // In place, array by array (a gathered copy of each would hold it twice: 64 B per
        // particle at the peak of a large run, beside the state the run loop holds).
        let mut seen = Vec::new();
        permute_in_place(&mut self.p, order, &mut seen);
        permute_in_place(&mut self.id, order, &mut seen);
        permute_in_place(&mut self.cell, order, &mut seen);
        permute_in_place(&mut self.rapid, order, &mut seen);
        permute_in_place(&mut self.last_collision, order, &mut seen);
        permute_in_place(&mut self.next, order, &mut seen);
        for ne in &mut self.next {
            if ne.partner != NONE {
                ne.partner = new_of_old[ne.partner as usize];
            }
        }
        if let Some(c) = &mut self.collapsed {
            c.particle = new_of_old[c.particle] as usize;
        }
        if let Some(lists) = &mut self.lists {
            lists.renumber(order, &new_of_old, &mut seen);
        }
        // Rebuild the cell lists in the new numbering: each in its old order (new indices
        // ascend along it), linked from the last particle up.
        self.grid.head.iter_mut().for_each(|h| *h = NONE);
        for i in (0..n).rev() {
            let c = self.grid.index(self.cell[i].unpack());
            self.link(i, c);
        }
        self.refill_occupancy();
    }

    /// The grid's occupancy bitmap from its heads, where the engine scans by cells (with
    /// neighbour lists it is neither kept nor read: empty). After every change of the heads
    /// that is not a crossing's (which [`CellGrid::mark`]s the two cells itself).
    fn refill_occupancy(&mut self) {
        if self.lists.is_none() {
            self.grid.fill_occupancy();
        } else {
            self.grid.occupancy = Vec::new();
        }
    }

    /// Push particle `i`'s stored next event under a fresh stamp (no push if it has none).
    #[inline(always)]
    fn push(&mut self, i: usize) {
        let ne = &mut self.next[i];
        ne.stamp = ne.stamp.wrapping_add(1);
        let time = ne.time();
        if time.is_finite() {
            self.queue.push(QueueEntry {
                time,
                particle: i as u32,
                stamp: ne.stamp,
            });
        } else {
            // A superseding queue must forget the old entry; a lazy one drops it by its stamp.
            self.queue.remove(i as u32);
        }
    }

    /// Best collision of particle `i` (at now) with the particles of the cell list starting at
    /// `b`, seen through `shift` (none unless `SHIFTED`: an interior cell's neighbours need none,
    /// and x + 0.0 is not free), folded into `best` = (time, partner, partner count).
    ///
    /// `i` itself is not skipped by a test: it is at now, so its own separation and relative
    /// velocity are exactly zero, and [`pair_collision_time`] of a pair that is not approaching
    /// (r·v = 0) is `None`. That saves a branch per sphere visited.
    #[inline(always)]
    fn scan_list<const SHIFTED: bool>(
        &self,
        i: usize,
        xi: DVec3,
        vi: DVec3,
        mut b: u32,
        shift: DVec3,
        best: &mut (f64, u32, u32),
    ) {
        debug_assert_eq!(self.p[i].t, self.now);
        let now = self.now;
        while b != NONE {
            let pb = &self.p[b as usize];
            let mut xb = pb.x + pb.v * (now - pb.t);
            if SHIFTED {
                xb += shift;
            }
            if let Some(dt) = pair_collision_time(xi - xb, vi - pb.v) {
                let t = now + dt;
                if t < best.0 {
                    *best = (t, b, pb.count);
                }
            }
            b = pb.next;
        }
    }

    /// Fold into `best` particle `i`'s collisions with the occupied cells among those at
    /// offsets `ds` from cell `c`: bit k of `occupied` set where cell `ds[k]` holds a particle
    /// ([`CellGrid::full_mask`], [`CellGrid::face_mask`]). Those cells are visited in the order
    /// of `ds` (the set bits from the lowest), so the same cells in the same order as a walk of
    /// every cell, the same ties: by the fixed index offsets `offsets` where `c` is interior,
    /// else through [`CellGrid::boundary_neighbour`] and its periodic shifts.
    ///
    /// Most cells are empty at φ = 0.05, about half at 0.3: the bitmap's rows say which in a few
    /// reads, where reading each cell's head was a load, a compare and a store per cell on
    /// cache lines of their own (docs/benchmarks-log.md, "edmd at φ ≤ 0.30: the occupancy
    /// bitmap").
    #[inline(always)]
    fn scan_cells<const OFFSETS: usize>(
        &self,
        i: usize,
        c: [u32; 3],
        ds: &[[i32; 3]],
        offsets: &[i32; OFFSETS],
        occupied: u32,
        best: &mut (f64, u32, u32),
    ) {
        debug_assert!(ds.len() <= OFFSETS && ds.len() <= 27 && OFFSETS.is_power_of_two());
        debug_assert_eq!(occupied, self.grid.mask_by_heads(c, ds), "cell {c:?}");
        let (xi, vi) = (self.p[i].x, self.p[i].v);
        let mut mask = occupied;
        if self.grid.is_interior(c) {
            let ci = self.grid.index(c) as i32;
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                // k < ds.len() ≤ OFFSETS (a power of two): the mask needs no bounds check.
                let h = self.grid.head[(ci + offsets[k & (OFFSETS - 1)]) as usize];
                self.scan_list::<false>(i, xi, vi, h, DVec3::ZERO, best);
            }
        } else {
            let axes = self.grid.boundary_axes(c);
            let m = self.grid.per_side;
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let (nc, shift) = CellGrid::boundary_neighbour(&axes, m, ds[k]);
                self.scan_list::<true>(i, xi, vi, self.grid.head[nc as usize], shift, best);
            }
        }
    }

    /// Predict particle `i`'s collisions against all its candidates (its neighbour list, else
    /// the 27 neighbour cells) and its next crossing (shell event, else cell crossing). `i` must
    /// be at now.
    #[inline]
    fn predict_full_record(&mut self, i: usize) {
        if self.lists.is_some() {
            self.predict_list_record(i);
            return;
        }
        let c = self.cell[i].unpack();
        let mut best = (f64::INFINITY, NONE, 0u32);
        let occupied = self.grid.full_mask(c);
        self.scan_cells(
            i,
            c,
            &NEIGHBOURS,
            self.grid.full_offsets(),
            occupied,
            &mut best,
        );
        let (xi, vi) = (self.p[i].x, self.p[i].v);
        self.record_prediction(i, c, xi, vi, best);
    }

    /// Store particle `i`'s predicted collision `best` (time, partner, partner's count) and its
    /// next wall crossing out of cell `c` (both predictions write the record the same way).
    #[inline]
    fn record_prediction(
        &mut self,
        i: usize,
        c: [u32; 3],
        xi: DVec3,
        vi: DVec3,
        best: (f64, u32, u32),
    ) {
        let (dt, axis, dir) = self.grid.crossing(c, xi, vi);
        let ne = &mut self.next[i];
        ne.collision_time = best.0;
        ne.partner = best.1;
        ne.partner_count = best.2;
        ne.crossing_time = self.now + dt;
        ne.crossing_axis = axis;
        ne.crossing_dir = dir;
    }

    /// Process the next valid event.
    pub fn step(&mut self) -> Step {
        loop {
            let Some(entry) = self.queue.pop() else {
                if self.parked {
                    self.unpark();
                    continue;
                }
                return Step::Idle;
            };
            let i = entry.particle as usize;
            // A superseding queue pops only latest entries (and keeps no stamps).
            if !self.queue.supersedes() && entry.stamp != self.next[i].stamp {
                self.stale += 1;
                continue;
            }
            self.now = entry.time;
            let ne = self.next[i];
            if ne.crossing_time <= ne.collision_time {
                self.events += 1;
                if self.lists.is_some() {
                    self.renew_list(i);
                } else {
                    self.cross(i, ne.crossing_axis as usize, ne.crossing_dir);
                }
                return Step::Crossing;
            }
            let j = ne.partner as usize;
            if self.p[j].count != ne.partner_count {
                // The partner collided since: predict again from scratch.
                self.stale += 1;
                self.advance(i);
                self.predict_full_record(i);
                self.push(i);
                continue;
            }
            self.events += 1;
            return Step::Collision(self.collide(i, j));
        }
    }

    /// Move particle `i` into the next cell along `axis` (direction `dir`), wrapping across the
    /// box, and update its prediction with the 9 cells that became neighbours.
    fn cross(&mut self, i: usize, axis: usize, dir: i8) {
        self.advance(i);
        let m = self.grid.per_side;
        let mut c = self.cell[i].unpack();
        let from = c;
        let old = self.grid.index(c);
        // Selects, not branches, on the direction (a coin toss at every crossing); only the
        // wrap across the box, one crossing in M along that axis, branches.
        // (Written as arithmetic: the compiler turned `if up { … } else { … }` into a branch.)
        let up = u32::from(dir > 0);
        let k = c[axis];
        let wraps = k == up * (m - 1);
        let stepped = (k + 2 * up).wrapping_sub(1);
        let wrapped = (1 - up) * (m - 1);
        c[axis] = if wraps { wrapped } else { stepped };
        if wraps {
            let up = up == 1;
            let shift = if up {
                -self.grid.box_length
            } else {
                self.grid.box_length
            };
            self.p[i].x[axis] += shift;
        }
        let new = self.grid.index(c);
        self.unlink(i, old);
        let left_empty = self.grid.head[old as usize] == NONE;
        self.grid.mark(from, !left_empty);
        self.link(i, new);
        self.grid.mark(c, true);
        self.cell[i] = CellCoords::pack(c);

        let ne = self.next[i];
        let partner_valid =
            ne.partner == NONE || self.p[ne.partner as usize].count == ne.partner_count;
        if !partner_valid {
            self.predict_full_record(i);
        } else {
            let mut best = (ne.collision_time, ne.partner, ne.partner_count);
            let offsets = self.grid.face_offsets(axis, dir);
            let occupied = self.grid.face_mask(c, axis, dir);
            self.scan_cells(i, c, face(axis, dir), offsets, occupied, &mut best);
            let (xi, vi) = (self.p[i].x, self.p[i].v);
            self.record_prediction(i, c, xi, vi, best);
        }
        self.push(i);
    }

    /// [`predict_full_record`](Self::predict_full_record) with lists: the collisions against
    /// `i`'s list and its shell event. Only collisions before the shell event are kept (the
    /// search starts from its time): the renewal predicts against the whole new list again, so
    /// a later one would be found there (as in Smallenburg's code).
    fn predict_list_record(&mut self, i: usize) {
        let lists = self.lists.as_ref().expect("lists are on");
        let (xi, vi) = (self.p[i].x, self.p[i].v);
        let exit = self.now + exit_time(xi - lists.centre[i], vi, lists.exit_radius);
        let now = self.now;
        // Each entry: the neighbour and the image it is seen through (no minimum image). The
        // least time below the shell event wins (the earlier entry on a tie, as with cells),
        // four candidates at a time and without a branch ([`super::list_scan`]).
        let (entries, count) = lists.padded(i);
        let probe = Probe {
            x: xi,
            v: vi,
            now,
            limit: exit,
        };
        let (t, k) = earliest(&self.p, entries, count, &lists.shifts, &probe);
        let ne = &mut self.next[i];
        match k {
            None => {
                ne.collision_time = f64::INFINITY;
                ne.partner = NONE;
                ne.partner_count = 0;
            }
            Some(k) => {
                let b = index_of(entries[k]);
                ne.collision_time = t;
                ne.partner = b as u32;
                ne.partner_count = self.p[b].count;
            }
        }
        ne.crossing_time = exit;
        ne.crossing_axis = 0;
        ne.crossing_dir = 1;
    }

    /// Pair particle `i` (its list centre set and binned) with every sphere whose centre is
    /// within d + δ of its own, found in those of the 27 cells around its centre's that reach
    /// within d + δ of it: all of them (`all`, at
    /// a renewal) or those of higher index (the first build, which visits every sphere).
    fn pair_up(&mut self, i: usize, all: bool) {
        let c = self.cell[i].unpack();
        let (grid, p) = (&self.grid, &self.p);
        let lists = self.lists.as_mut().expect("lists are on");
        let ci = lists.centre[i];
        let interior = grid.is_interior(c);
        let (index, m) = (grid.index(c) as i32, grid.per_side);
        let axes = grid.boundary_axes(c);
        // The squared distance from the centre to the neighbour layer −1, 0, +1 along each axis:
        // a cell farther than d + δ can hold no partner (with a side near d + δ, about a quarter
        // of the 27 cells), skipped with a margin of 10⁻⁹ against round-off.
        let gap2 = |k: usize| {
            let lo = c[k] as f64 * grid.side;
            let (below, above) = (ci[k] - lo, lo + grid.side - ci[k]);
            [below * below, 0.0, above * above]
        };
        let gaps = [gap2(0), gap2(1), gap2(2)];
        let reach = lists.cut2 * (1.0 + 1e-9);
        for (d, &off) in NEIGHBOURS.iter().zip(grid.full_offsets()) {
            let g = |k: usize| gaps[k][(d[k] + 1) as usize];
            if g(0) + g(1) + g(2) >= reach {
                continue;
            }
            let (nc, shift) = if interior {
                ((index + off) as u32, DVec3::ZERO)
            } else {
                CellGrid::boundary_neighbour(&axes, m, *d)
            };
            let code = code_of(shift);
            let mut b = grid.head[nc as usize];
            while b != NONE {
                let j = b as usize;
                b = p[j].next;
                let near = (ci - (lists.centre[j] + shift)).length_squared() < lists.cut2;
                if all {
                    // A renewal: each sphere visited is written after i's last entry and counted
                    // where near (no branch on the distance, a coin toss at ~1 in 5); i goes
                    // into its new neighbours' lists after the walk.
                    lists.offer(i, (j as u32) << CODE_BITS | code, near & (j != i));
                } else if j > i && near {
                    lists.pair(i, j, code);
                }
            }
        }
        if all {
            lists.mirror(i);
        }
    }

    /// The shell event of particle `i`: it may be δ/2 from its list centre. It is brought to
    /// now and wrapped into the box (its new centre), moved to its centre's cell, taken out of
    /// its old neighbours' lists and paired with its new ones, and predicts against them.
    fn renew_list(&mut self, i: usize) {
        self.advance(i);
        let x = wrap_position(self.p[i].x, self.grid.box_length);
        self.p[i].x = x;
        let lists = self.lists.as_mut().expect("lists are on");
        lists.forget(i);
        lists.centre[i] = x;
        let old = self.grid.index(self.cell[i].unpack());
        let new = self.grid.cell_of(x);
        if new != old {
            self.unlink(i, old);
            self.link(i, new);
            self.cell[i] = CellCoords::pack(coords(new, self.grid.per_side));
        }
        self.pair_up(i, true);
        self.predict_list_record(i);
        self.push(i);
    }

    /// The grid's occupancy bitmap as the crossings kept it and as one filled afresh from the
    /// heads ([`CellGrid::fill_occupancy`]): the control of its upkeep (tests/all/edmd.rs).
    /// `None` where it is not kept (neighbour lists, or parked).
    pub fn occupancy_and_fresh(&self) -> Option<[Vec<u64>; 2]> {
        if self.lists.is_some() || self.parked {
            return None;
        }
        let mut fresh = self.grid.clone();
        fresh.fill_occupancy();
        Some([self.grid.occupancy.clone(), fresh.occupancy])
    }

    /// The neighbour lists' shell width δ, or `None` where the engine uses the 27 cells.
    pub fn shell(&self) -> Option<f64> {
        self.lists.as_ref().map(|l| l.delta)
    }

    /// The neighbour lists' entries as they are (sorted; internal indices, image codes) and as
    /// a fresh all-pairs search over the list centres (minimum image, and the code of the shift
    /// it takes) finds them: the control of the incremental maintenance
    /// (tests/all/edmd_neighbours.rs). `None` without lists.
    pub fn lists_and_all_pairs(&self) -> Option<[Vec<Vec<u32>>; 2]> {
        let lists = self.lists.as_ref()?;
        let (n, l) = (self.p.len(), self.grid.box_length);
        let mut fresh = vec![Vec::new(); n];
        for (i, row) in fresh.iter_mut().enumerate() {
            for j in 0..n {
                let direct = lists.centre[i] - lists.centre[j];
                let r = minimum_image(direct, l);
                if j != i && r.length_squared() < lists.cut2 {
                    // c_i − (c_j + shift) = r.
                    row.push((j as u32) << CODE_BITS | code_of(direct - r));
                }
            }
            row.sort_unstable();
        }
        Some([lists.sorted(), fresh])
    }

    /// Take particle `i` out of `cell`'s list, found by walking it from the head (singly
    /// linked: see [`CellGrid::head`]); the other particles keep their order.
    #[inline]
    fn unlink(&mut self, i: usize, cell: u32) {
        let next = self.p[i].next;
        let mut b = self.grid.head[cell as usize];
        if b as usize == i {
            self.grid.head[cell as usize] = next;
            return;
        }
        while self.p[b as usize].next as usize != i {
            b = self.p[b as usize].next;
        }
        self.p[b as usize].next = next;
    }

    #[inline]
    fn link(&mut self, i: usize, cell: u32) {
        self.p[i].next = self.grid.head[cell as usize];
        self.grid.head[cell as usize] = i as u32;
    }

    /// Give up the cell heads (and their occupancy bitmap) and the event queue until the next
    /// event: 41 B and 24 B of the
    /// engine's 178 B per particle at φ = 0.05, which a sample's state (48 B) is then held in
    /// place of (issue 25's memory: the engine's caller parks it while a large state is out).
    /// Both come back exactly, before the next event is popped: each cell's head is the one
    /// particle of that cell no link points to (the lists' order lives in the links), and the
    /// queue gets every particle's stored next event again, which it pops in the same order
    /// (by key, whatever its buckets: the queues' contract). tests/all/edmd.rs runs an engine
    /// parked between events against one never parked, event for event.
    pub fn park(&mut self) {
        if !self.parked {
            self.grid.head = Vec::new();
            self.grid.occupancy = Vec::new();
            self.queue.release();
            self.parked = true;
        }
    }

    /// Rebuild what [`Edmd::park`] gave up.
    #[cold]
    fn unpark(&mut self) {
        self.restore_heads();
        self.rebuild_queue();
        self.parked = false;
    }

    /// The cell heads again from the links, where parked (the queue is the caller's).
    fn restore_heads(&mut self) {
        if !self.parked {
            return;
        }
        let n = self.p.len();
        let mut linked = vec![0u64; n.div_ceil(64)];
        for p in &self.p {
            if p.next != NONE {
                linked[p.next as usize / 64] |= 1 << (p.next % 64);
            }
        }
        self.grid.head = vec![NONE; (self.grid.per_side as usize).pow(3)];
        for i in 0..n {
            if linked[i / 64] >> (i % 64) & 1 == 0 {
                let c = self.grid.index(self.cell[i].unpack()) as usize;
                debug_assert_eq!(self.grid.head[c], NONE, "two heads for cell {c}");
                self.grid.head[c] = i as u32;
            }
        }
        self.refill_occupancy();
    }

    /// Collide `i` and `j` now and predict both again.
    fn collide(&mut self, i: usize, j: usize) -> Collision {
        self.advance(i);
        self.advance(j);
        let r = minimum_image(self.p[i].x - self.p[j].x, self.grid.box_length);
        let normal = r / r.length();
        let mut e = self.config.restitution;
        if let Some(tc) = self.config.tc {
            if self.now - self.last_collision[i] < tc || self.now - self.last_collision[j] < tc {
                e = 1.0;
            }
        }
        let (vi, vj) = (self.p[i].v, self.p[j].v);
        let approach = (vi - vj).dot(normal);
        let (vi2, vj2) = collide(vi, vj, normal, e);
        if let Some(t) = &mut self.transfer {
            t.add(self.p[i].x, self.p[j].x, vi2 - vi);
        }
        self.p[i].v = vi2;
        self.p[j].v = vj2;
        self.p[i].count = self.p[i].count.wrapping_add(1);
        self.p[j].count = self.p[j].count.wrapping_add(1);
        self.collisions += 1;
        for k in [i, j] {
            if self.now - self.last_collision[k] < self.config.collapse.interval {
                self.rapid[k] = self.rapid[k].saturating_add(1);
                if self.rapid[k] >= self.config.collapse.count && self.collapsed.is_none() {
                    self.collapsed = Some(CollapseInfo {
                        particle: k,
                        time: self.now,
                        collisions: self.collisions,
                    });
                }
            } else {
                self.rapid[k] = 0;
            }
            self.last_collision[k] = self.now;
        }
        self.predict_full_record(i);
        self.predict_full_record(j);
        self.push(i);
        self.push(j);
        let (i, j) = (self.id[i] as usize, self.id[j] as usize);
        let (a, b, normal) = if i < j {
            (i, j, normal)
        } else {
            (j, i, -normal)
        };
        Collision {
            time: self.now,
            pair: (a as u32, b as u32),
            approach,
            normal,
            restitution: e,
        }
    }

    /// Process events until `target` collisions in total have happened, collapse is detected, or
    /// no event is left; every collision is shown to `observer`.
    pub fn run_collisions(&mut self, target: u64, mut observer: impl FnMut(&Collision)) -> RunEnd {
        while self.collisions < target {
            if self.collapsed.is_some() {
                return RunEnd::Collapsed;
            }
            match self.step() {
                Step::Collision(c) => observer(&c),
                Step::Crossing => {}
                Step::Idle => return RunEnd::NoEvents,
            }
        }
        if self.collapsed.is_some() {
            RunEnd::Collapsed
        } else {
            RunEnd::Reached
        }
    }

    /// The box side.
    pub fn box_length(&self) -> f64 {
        self.grid.box_length
    }

    /// Sum the collisional change of the currents `transfer` names from now on (`None`: stop).
    /// Only read by the engine's collisions: the trajectory is the same bits with it or
    /// without (tests/all/finite_k_flux.rs). The shear hold's velocity changes
    /// ([`Edmd::replace_velocities`]) are not collisions and are not summed.
    pub fn set_impulse_transfer(&mut self, transfer: Option<ImpulseTransfer>) {
        self.transfer = transfer;
    }

    /// The collisional sums since the last call, where they are taken ([`ImpulseTransfer::take`]).
    pub fn take_impulse_transfer(&mut self) -> Option<Vec<[rustfft::num_complex::Complex64; 3]>> {
        self.transfer.as_mut().map(ImpulseTransfer::take)
    }

    /// Bring every particle to now, let `change` replace the velocities (it is handed the box
    /// side, the positions wrapped into the box and the velocities, both in the starting state's
    /// particle order), and predict every particle's next event again and rebuild the queue, as
    /// a fresh engine does ([`Edmd::predict_all`]). Unlike [`Edmd::scale_velocities`] this is not a
    /// relabelling of time: new relative velocities make new collisions, so every stored
    /// prediction is void. The clock, the collision counts and the collapse bookkeeping go on.
    /// What the shear hold of the run protocol uses (`--hold-shear`,
    /// `crate::protocol::shear_hold`).
    pub fn replace_velocities(&mut self, change: impl FnOnce(f64, &[DVec3], &mut [DVec3])) {
        let mut state = self.state();
        change(state.box_length, &state.positions, &mut state.velocities);
        for (p, &id) in self.p.iter_mut().zip(&self.id) {
            p.v = state.velocities[id as usize];
        }
        // Parked heads are needed by the predictions; the queue is rebuilt by predict_all.
        self.restore_heads();
        self.parked = false;
        self.predict_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edmd::{CalendarQueue, HeapQueue};
    use crate::state::initial_state;

    /// Two engines from one state, `collisions` collisions on: the same numbers everywhere.
    fn twins<Q: EventQueue>(queue: fn() -> Q, collisions: u64) -> (Edmd<Q>, Edmd<Q>) {
        let state = initial_state(3000, 0.2, 1.0, 5).unwrap();
        let run = || {
            let mut sim = Edmd::new(&state, EdmdConfig::elastic(), queue()).unwrap();
            sim.run_collisions(collisions, |_| {});
            sim.scale_velocities(1.3);
            sim.run_collisions(2 * collisions, |_| {});
            sim
        };
        (run(), run())
    }

    fn parked_heads_and_queue_come_back_exactly<Q: EventQueue>(queue: fn() -> Q) {
        let (mut parked, mut kept) = twins(queue, 4000);
        assert_eq!(parked.grid.head, kept.grid.head, "the twins differ");
        parked.park();
        assert!(parked.grid.head.capacity() == 0 && parked.queue.is_empty());
        parked.restore_heads();
        assert_eq!(parked.grid.head, kept.grid.head, "{}", kept.queue.name());
        parked.rebuild_queue();
        parked.parked = false;
        // The same entries in the same order (a lazy queue's stale entries dropped).
        let valid = |sim: &mut Edmd<Q>| {
            let mut keys = Vec::new();
            while let Some(e) = sim.queue.pop() {
                if sim.queue.supersedes() || e.stamp == sim.next[e.particle as usize].stamp {
                    keys.push(e.key());
                }
            }
            keys
        };
        let (a, b) = (valid(&mut parked), valid(&mut kept));
        assert_eq!(a.len(), 3000, "one entry per particle");
        assert_eq!(a, b, "{}", kept.queue.name());
    }

    #[test]
    fn parking_gives_the_heads_and_queue_back_and_they_come_back_exactly() {
        parked_heads_and_queue_come_back_exactly(CalendarQueue::new);
        parked_heads_and_queue_come_back_exactly(HeapQueue::new);
    }
}
