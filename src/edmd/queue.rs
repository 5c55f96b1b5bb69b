//! Event queues behind one trait: a binary heap, a calendar (bucket) queue, and a slow reference.
//!
//! All three hold [`QueueEntry`]s with lazy invalidation: the engine pushes a new entry whenever a
//! particle's next event changes and never deletes the old one; the engine drops stale entries
//! when they are popped. Popping must return the entry with the smallest [`QueueEntry::key`]
//! (time, then particle), so all queues give the same event sequence, which the contract test in
//! `tests/all/edmd.rs` checks against [`ReferenceQueue`].

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::event::QueueEntry;

/// A priority queue of events: smallest time first.
pub trait EventQueue {
    /// Add an entry (its time must not be earlier than the last popped time).
    fn push(&mut self, entry: QueueEntry);
    /// Remove and return the entry with the smallest key.
    fn pop(&mut self) -> Option<QueueEntry>;
    /// Number of entries held (stale ones included).
    fn len(&self) -> usize;
    /// True if no entry is held.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Drop every entry and prepare for entries from `now` on, with `mean_delay` the typical time
    /// from now to a particle's next event and `particles` the number of live entries (a calendar
    /// queue sizes its buckets from these; a heap ignores them).
    fn reset(&mut self, now: f64, mean_delay: f64, particles: usize);
    /// A short name for reports and benchmarks.
    fn name(&self) -> &'static str;
}

/// Which queue an engine uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QueueKind {
    /// [`HeapQueue`].
    Heap,
    /// [`CalendarQueue`].
    Calendar,
}

/// Heap element ordered so that [`BinaryHeap`] (a max-heap) pops the smallest key.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MinEntry(QueueEntry);

impl Eq for MinEntry {}
impl PartialOrd for MinEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for MinEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.key().cmp(&self.0.key())
    }
}

/// A binary heap (std's) with lazy invalidation: O(log n) push and pop.
#[derive(Debug, Default)]
pub struct HeapQueue {
    heap: BinaryHeap<MinEntry>,
}

impl HeapQueue {
    /// An empty heap.
    pub fn new() -> Self {
        Self::default()
    }
}

impl EventQueue for HeapQueue {
    #[inline]
    fn push(&mut self, entry: QueueEntry) {
        self.heap.push(MinEntry(entry));
    }
    #[inline]
    fn pop(&mut self) -> Option<QueueEntry> {
        self.heap.pop().map(|m| m.0)
    }
    fn len(&self) -> usize {
        self.heap.len()
    }
    fn reset(&mut self, _now: f64, _mean_delay: f64, particles: usize) {
        self.heap.clear();
        self.heap.reserve(2 * particles);
    }
    fn name(&self) -> &'static str {
        "heap"
    }
}

/// A calendar queue (Brown 1988; the bounded priority queue of Paul 2007 used by DynamO):
/// buckets of width w covering the near future cyclically, an unsorted overflow list beyond it.
///
/// Push is O(1); pop scans the current bucket (a few entries) and skips empty buckets. The
/// overflow is redistributed each time the calendar completes a cycle. Bucket width is set by
/// [`EventQueue::reset`] from the mean event delay so that a bucket holds about one live entry.
#[derive(Debug)]
pub struct CalendarQueue {
    buckets: Vec<Vec<QueueEntry>>,
    overflow: Vec<QueueEntry>,
    mask: u64,
    origin: f64,
    inv_width: f64,
    /// Absolute index of the bucket being drained.
    current: u64,
    len: usize,
}

impl Default for CalendarQueue {
    fn default() -> Self {
        Self::new()
    }
}

impl CalendarQueue {
    /// An empty calendar (sized on the first [`EventQueue::reset`]).
    pub fn new() -> Self {
        let mut q = Self {
            buckets: Vec::new(),
            overflow: Vec::new(),
            mask: 0,
            origin: 0.0,
            inv_width: 1.0,
            current: 0,
            len: 0,
        };
        q.reset(0.0, 1.0, 1);
        q
    }

    #[inline]
    fn index_of(&self, time: f64) -> u64 {
        let x = (time - self.origin) * self.inv_width;
        // Saturating float→int cast: far-future (or infinite) times land in the overflow.
        let k = (x as u64).min(u64::MAX / 4);
        k.max(self.current)
    }

    #[inline]
    fn horizon(&self) -> u64 {
        self.current + self.mask + 1
    }

    /// Move overflow entries that now fall inside the calendar into their buckets.
    fn redistribute(&mut self) {
        let horizon = self.horizon();
        let mut i = 0;
        while i < self.overflow.len() {
            let k = self.index_of(self.overflow[i].time);
            if k < horizon {
                let e = self.overflow.swap_remove(i);
                self.buckets[(k & self.mask) as usize].push(e);
            } else {
                i += 1;
            }
        }
    }
}

impl EventQueue for CalendarQueue {
    #[inline]
    fn push(&mut self, entry: QueueEntry) {
        let k = self.index_of(entry.time);
        self.len += 1;
        if k < self.horizon() {
            self.buckets[(k & self.mask) as usize].push(entry);
        } else {
            self.overflow.push(entry);
        }
    }

    fn pop(&mut self) -> Option<QueueEntry> {
        if self.len == 0 {
            return None;
        }
        loop {
            let b = &mut self.buckets[(self.current & self.mask) as usize];
            if !b.is_empty() {
                let mut best = 0;
                let mut best_key = b[0].key();
                for (i, e) in b.iter().enumerate().skip(1) {
                    let k = e.key();
                    if k < best_key {
                        best = i;
                        best_key = k;
                    }
                }
                self.len -= 1;
                return Some(b.swap_remove(best));
            }
            if self.len == self.overflow.len() {
                // Every entry is beyond the calendar: jump to the earliest one.
                let earliest = self
                    .overflow
                    .iter()
                    .map(|e| self.index_of(e.time))
                    .min()
                    .unwrap_or(self.current);
                self.current = earliest;
                self.redistribute();
                continue;
            }
            self.current += 1;
            if self.current & self.mask == 0 {
                self.redistribute();
            }
        }
    }

    fn len(&self) -> usize {
        self.len
    }

    fn reset(&mut self, now: f64, mean_delay: f64, particles: usize) {
        let buckets = (2 * particles.max(1)).next_power_of_two().max(16);
        if self.buckets.len() != buckets {
            self.buckets = vec![Vec::with_capacity(4); buckets];
        } else {
            self.buckets.iter_mut().for_each(Vec::clear);
        }
        self.overflow.clear();
        self.mask = buckets as u64 - 1;
        // N live entries spread over ~mean_delay (roughly exponentially): width mean_delay/N puts
        // about one live entry per bucket, and the 2N buckets reach 2 mean delays ahead.
        let delay = if mean_delay.is_finite() && mean_delay > 0.0 {
            mean_delay
        } else {
            1.0
        };
        let width = delay / particles.max(1) as f64;
        self.inv_width = 1.0 / width;
        self.origin = now;
        self.current = 0;
        self.len = 0;
    }

    fn name(&self) -> &'static str {
        "calendar"
    }
}

/// The slow control: an unsorted list, popped by a full scan. Obviously correct; O(n) per pop.
#[derive(Debug, Default)]
pub struct ReferenceQueue {
    entries: Vec<QueueEntry>,
}

impl ReferenceQueue {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }
}

impl EventQueue for ReferenceQueue {
    fn push(&mut self, entry: QueueEntry) {
        self.entries.push(entry);
    }
    fn pop(&mut self) -> Option<QueueEntry> {
        let best = self
            .entries
            .iter()
            .enumerate()
            .min_by_key(|(_, e)| e.key())
            .map(|(i, _)| i)?;
        Some(self.entries.swap_remove(best))
    }
    fn len(&self) -> usize {
        self.entries.len()
    }
    fn reset(&mut self, _now: f64, _mean_delay: f64, _particles: usize) {
        self.entries.clear();
    }
    fn name(&self) -> &'static str {
        "reference"
    }
}
