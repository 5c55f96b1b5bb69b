//! The events of the engine and the records that observers receive.
//!
//! Each particle owns exactly one live entry in the event queue: the earlier of its best predicted
//! collision and its next cell-wall crossing. An entry is valid while its `stamp` equals the
//! particle's current stamp (lazy invalidation: stale entries stay in the queue and are dropped
//! when popped); a predicted collision is valid while the partner's collision count is unchanged.

use glam::DVec3;

/// "No partner" / "no particle" marker in u32 index fields.
pub const NONE: u32 = u32::MAX;

/// One entry of the event queue: particle `particle` has an event at `time`, valid if `stamp`
/// still equals that particle's stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueueEntry {
    /// Absolute engine time of the event (≥ the time it was predicted at).
    pub time: f64,
    /// The particle whose event this is.
    pub particle: u32,
    /// The particle's stamp when the entry was pushed.
    pub stamp: u32,
}

impl QueueEntry {
    /// The total order of the queue: time first (times are never negative, so their bit patterns
    /// order like the numbers), then particle index, so that ties are broken deterministically.
    #[inline]
    pub fn key(&self) -> (u64, u32) {
        (self.time.to_bits(), self.particle)
    }
}

/// The next events predicted for one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NextEvent {
    /// Time of the best predicted collision (infinite if none).
    pub collision_time: f64,
    /// Partner of that collision, or [`NONE`].
    pub partner: u32,
    /// The partner's collision count when the collision was predicted.
    pub partner_count: u32,
    /// Time of the next cell-wall crossing.
    pub crossing_time: f64,
    /// Axis (0, 1, 2) of that crossing.
    pub crossing_axis: u8,
    /// Direction of that crossing: +1 or −1.
    pub crossing_dir: i8,
    /// Stamp of the particle's live queue entry.
    pub stamp: u32,
}

impl NextEvent {
    /// No event at all.
    pub const EMPTY: NextEvent = NextEvent {
        collision_time: f64::INFINITY,
        partner: NONE,
        partner_count: 0,
        crossing_time: f64::INFINITY,
        crossing_axis: 0,
        crossing_dir: 1,
        stamp: 0,
    };

    /// Time of the particle's next event.
    #[inline]
    pub fn time(&self) -> f64 {
        self.collision_time.min(self.crossing_time)
    }
}

/// A collision as an observer sees it (after it happened).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Engine time of the collision.
    pub time: f64,
    /// The two particles, lower index first.
    pub pair: (u32, u32),
    /// Normal relative velocity before the collision, (v_i − v_j)·n̂ < 0.
    pub approach: f64,
    /// Unit normal from the higher-index particle to the lower-index one.
    pub normal: DVec3,
    /// The restitution actually applied (1 when the TC model made it elastic).
    pub restitution: f64,
}
