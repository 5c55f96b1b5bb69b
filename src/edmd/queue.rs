//! Event queues behind one trait: a binary heap, a calendar (bucket) queue, and a slow reference.
//!
//! The engine pushes a new entry whenever a particle's next event changes and never deletes the
//! old one; it drops stale entries (an older stamp) when they are popped. A queue may keep them
//! (lazy invalidation: [`HeapQueue`], [`ReferenceQueue`]) or let a push supersede the particle's
//! previous entry ([`CalendarQueue`]). Either way the sequence of *valid* entries popped must be
//! the same, smallest [`QueueEntry::key`] (time, then particle) first: the contract test in
//! `tests/all/edmd.rs` checks that against [`ReferenceQueue`].

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::event::QueueEntry;

/// A priority queue of events: smallest time first.
pub trait EventQueue {
    /// Add an entry (its time must not be earlier than the last popped time). It supersedes
    /// every earlier entry of the same particle.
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
    /// Whether a push supersedes the particle's earlier entry, so that every entry popped is its
    /// particle's latest and the engine need not compare stamps (a superseding queue need not
    /// store them: [`CalendarQueue`] returns 0).
    fn supersedes(&self) -> bool {
        false
    }
    /// Forget `particle`'s entry: its next event is now at no finite time. Without it a
    /// superseding queue would pop the superseded entry; a lazy queue drops it when popped, by
    /// its stamp (the default does nothing).
    fn remove(&mut self, _particle: u32) {}
    /// Drop every entry and give the memory back (a [`EventQueue::reset`] keeps it for the next
    /// entries). The queue is then empty, as after `reset` for one particle; the engine calls
    /// it while a sample's state is out and [`EventQueue::reset`]s it, and pushes every
    /// particle's next event again, before the next pop (`edmd::sim::Edmd::park`, issue 25's
    /// memory).
    fn release(&mut self);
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
    fn release(&mut self) {
        self.heap = BinaryHeap::new();
    }
}

/// A calendar queue (Brown 1988; the bounded priority queue of Paul 2007 that DynamO uses):
/// buckets of width w covering the near future cyclically, an overflow list beyond it.
///
/// Intrusive: the queue holds at most one entry per particle (a push supersedes that particle's
/// previous entry, which is unlinked in O(1)), kept in doubly linked lists threaded through
/// per-particle nodes, so there are no stale entries to pop, no stamps to keep, and no
/// allocation after [`EventQueue::reset`]. Push is O(1); pop scans the current bucket (about one
/// entry) and finds the next non-empty bucket through a bitmap of the occupied buckets (one bit
/// each, 64 to a word: a `trailing_zeros` instead of a test per empty bucket, whose outcome is a
/// coin toss the branch predictor loses about once per pop); the overflow is redistributed each
/// time the calendar completes a cycle. The bucket width is set by [`EventQueue::reset`] from the
/// mean event delay so that a bucket holds about one entry. Particle indices must be below the
/// `particles` given to `reset` (the queue grows for larger ones, slowly).
///
/// A node is 16 B (time, next, prev; issue 25's memory): the first node of a list keeps its
/// list's slot in `prev`, tagged [`HEAD`] (so no node stores its slot), and which nodes are in
/// the overflow is a bit per particle.
#[derive(Debug)]
pub struct CalendarQueue {
    /// First node of each bucket; index `mask + 1` is the overflow list.
    head: Vec<u32>,
    /// Bit b of word b / 64 is set while bucket b's list is not empty (the overflow has none).
    occupied: Vec<u64>,
    nodes: Vec<Node>,
    /// Bit i of word i / 64 is set while particle i's node is in the overflow list.
    in_overflow: Vec<u64>,
    mask: u64,
    origin: f64,
    inv_width: f64,
    /// Absolute index of the bucket being drained.
    current: u64,
    len: usize,
    overflow_len: usize,
    /// Pops, empty buckets skipped and entries scanned since the last tuning.
    pops: u64,
    skipped: u64,
    scanned: u64,
    /// Time of the last pop.
    now: f64,
}

/// One particle's entry: its time and its neighbours in its list.
#[derive(Debug, Clone, Copy)]
struct Node {
    time: f64,
    next: u32,
    /// The previous node; `HEAD | slot` for the first node of list `slot`; [`NIL`] while the
    /// particle has no entry.
    prev: u32,
}

const NIL: u32 = u32::MAX;

/// The tag of a `prev` that holds the slot of the node's list, not a node: node indices and
/// slots stay at most 2^30 ([`CalendarQueue::MAX_PARTICLES`] = 2^29, twice as many buckets),
/// below the tag, so the tagged value never loses its slot or reaches [`NIL`].
const HEAD: u32 = 1 << 31;

/// Bucket indices beyond this (far-future times) all land in the overflow: 2^62, so that
/// `current + mask + 1` never overflows a u64.
const FAR: f64 = 4.611_686_018_427_388e18;

impl Node {
    /// A particle with no entry: in no list, at time 0.
    const EMPTY: Node = Node {
        time: 0.0,
        next: NIL,
        prev: NIL,
    };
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
            head: Vec::new(),
            occupied: Vec::new(),
            nodes: Vec::new(),
            in_overflow: Vec::new(),
            mask: 0,
            origin: 0.0,
            inv_width: 1.0,
            current: 0,
            len: 0,
            overflow_len: 0,
            pops: 0,
            skipped: 0,
            scanned: 0,
            now: 0.0,
        };
        q.reset(0.0, 1.0, 1);
        q
    }

    /// Re-size the buckets from the entries held now, when the last pops skipped or scanned
    /// too many (a gas cooling without rescaling spreads its events out in time by orders of
    /// magnitude; a heating one crowds them).
    #[cold]
    #[inline(never)]
    fn tune(&mut self) {
        let pops = self.pops.max(1);
        let (skipped, scanned) = (self.skipped / pops, self.scanned / pops);
        self.pops = 0;
        self.skipped = 0;
        self.scanned = 0;
        if skipped <= 8 && scanned <= 8 {
            return;
        }
        let mut held = Vec::with_capacity(self.len);
        let (mut sum, mut count) = (0.0, 0usize);
        for i in 0..self.nodes.len() as u32 {
            if self.nodes[i as usize].prev != NIL {
                let node = self.nodes[i as usize];
                held.push(QueueEntry {
                    time: node.time,
                    particle: i,
                    stamp: 0,
                });
                if node.time.is_finite() {
                    sum += node.time - self.now;
                    count += 1;
                }
            }
        }
        let mean = if count > 0 { sum / count as f64 } else { 1.0 };
        let particles = self.nodes.len();
        let now = self.now;
        self.reset(now, mean, particles);
        for e in held {
            self.push(e);
        }
    }

    /// Make room for particle index `i` (callers that did not announce this many particles).
    #[cold]
    #[inline(never)]
    fn grow(&mut self, i: usize) {
        let n = (i + 1).next_power_of_two();
        assert!(
            n <= Self::MAX_PARTICLES,
            "particle index {i} beyond the calendar's 2^29"
        );
        self.nodes.resize(n, Node::EMPTY);
        self.in_overflow.resize(n.div_ceil(64), 0);
    }

    /// Most particles a calendar holds: 2^29 (5·10⁸, 100 GB of engine), so that its at most
    /// 2^30 buckets and the overflow's slot stay below the [`HEAD`] tag.
    pub const MAX_PARTICLES: usize = 1 << 29;

    #[inline(always)]
    fn overflow_bit(&self, i: u32) -> bool {
        self.in_overflow[i as usize >> 6] >> (i & 63) & 1 == 1
    }

    #[inline(always)]
    fn set_overflow_bit(&mut self, i: u32, on: bool) {
        let word = &mut self.in_overflow[i as usize >> 6];
        *word = (*word & !(1 << (i & 63))) | (u64::from(on) << (i & 63));
    }

    /// Buckets of the calendar for `particles` entries: 2N rounded up to a power of two (a mask,
    /// not a division, maps a bucket to its slot), at least one word of the bitmap.
    pub fn buckets_for(particles: usize) -> usize {
        (2 * particles.max(1)).next_power_of_two().max(64)
    }

    /// Bytes a calendar sized for `particles` holds: a node per particle, a head per bucket
    /// (and the overflow's), a bit per bucket. What the admission counts as the event queue.
    pub fn bytes_for(particles: usize) -> usize {
        let buckets = Self::buckets_for(particles);
        let particles = particles.max(1);
        particles * std::mem::size_of::<Node>()
            + particles.div_ceil(64) * std::mem::size_of::<u64>()
            + (buckets + 1) * std::mem::size_of::<u32>()
            + buckets / 64 * std::mem::size_of::<u64>()
    }

    #[inline]
    fn overflow_slot(&self) -> u32 {
        (self.mask + 1) as u32
    }

    /// The absolute bucket of `time`: ⌊(time − origin)/w⌋, at least the current bucket; far
    /// (or infinite) times give [`FAR`], beyond any calendar. The clamp to [0, FAR] first makes
    /// the float → int conversion a plain truncation (no saturation to handle).
    #[inline(always)]
    fn index_of(&self, time: f64) -> u64 {
        let x = ((time - self.origin) * self.inv_width).clamp(0.0, FAR);
        (x as i64 as u64).max(self.current)
    }

    /// Put node `i` at the head of list `slot`. Without branches (whether the bucket was empty
    /// is a coin toss the predictor lost at about a third of the pushes): the old head's `prev`
    /// is written through a select (node `i`'s own, overwritten next, where there is no old
    /// head), and the bucket's bit is set whether or not it was (the overflow's "bit" is a zero
    /// OR-ed into word 0).
    #[inline(always)]
    fn link(&mut self, i: u32, slot: u32) {
        let h = self.head[slot as usize];
        let before = if h != NIL { h } else { i };
        self.nodes[before as usize].prev = i;
        let node = &mut self.nodes[i as usize];
        node.next = h;
        node.prev = HEAD | slot;
        let bucket = u64::from(slot != self.overflow_slot()) << (slot & 63);
        self.occupied[(u64::from(slot) & self.mask) as usize >> 6] |= bucket;
        self.head[slot as usize] = i;
    }

    /// Take node `i` (linked) out of its list; the first node of a list knows the list's slot.
    #[inline(always)]
    fn unlink(&mut self, i: u32) {
        let Node { next, prev, .. } = self.nodes[i as usize];
        debug_assert_ne!(prev, NIL, "node {i} is in no list");
        if prev & HEAD != 0 {
            let slot = prev & !HEAD;
            self.head[slot as usize] = next;
            if next == NIL && slot != self.overflow_slot() {
                self.occupied[slot as usize >> 6] &= !(1 << (slot & 63));
            }
        } else {
            self.nodes[prev as usize].next = next;
        }
        if next != NIL {
            // The next node takes `i`'s place: its previous node, or its list's tagged slot.
            self.nodes[next as usize].prev = prev;
        }
        self.nodes[i as usize].prev = NIL;
    }

    /// Unlink node `i` if it has an entry, keeping the counts.
    #[inline(always)]
    fn take_out(&mut self, i: u32) {
        if self.nodes[i as usize].prev != NIL {
            if self.overflow_bit(i) {
                self.set_overflow_bit(i, false);
                self.overflow_len -= 1;
            }
            self.unlink(i);
            self.len -= 1;
        }
    }

    /// Put node `i` (unlinked) into its bucket or the overflow.
    #[inline(always)]
    fn place(&mut self, i: u32) {
        let k = self.index_of(self.nodes[i as usize].time);
        if k < self.current + self.mask + 1 {
            self.link(i, (k & self.mask) as u32);
        } else {
            self.link(i, self.overflow_slot());
            self.set_overflow_bit(i, true);
            self.overflow_len += 1;
        }
    }

    /// Move overflow entries that now fall inside the calendar into their buckets.
    #[cold]
    #[inline(never)]
    fn redistribute(&mut self) {
        let horizon = self.current + self.mask + 1;
        let mut i = self.head[self.overflow_slot() as usize];
        while i != NIL {
            let next = self.nodes[i as usize].next;
            if self.index_of(self.nodes[i as usize].time) < horizon {
                self.unlink(i);
                self.set_overflow_bit(i, false);
                self.overflow_len -= 1;
                self.place(i);
            }
            i = next;
        }
    }

    /// Every bucket is empty and every entry beyond the calendar: jump to the earliest one.
    #[cold]
    #[inline(never)]
    fn jump_to_overflow(&mut self) {
        let mut earliest = u64::MAX;
        let mut j = self.head[self.overflow_slot() as usize];
        while j != NIL {
            earliest = earliest.min(self.index_of(self.nodes[j as usize].time));
            j = self.nodes[j as usize].next;
        }
        self.current = earliest;
        self.redistribute();
    }

    /// Advance `current` to the next non-empty bucket (redistributing the overflow at each
    /// completed cycle, jumping ahead when only the overflow holds entries). `len` > 0.
    #[inline]
    fn seek(&mut self) {
        loop {
            let b = self.current & self.mask;
            let word = self.occupied[(b >> 6) as usize] >> (b & 63);
            if word != 0 {
                let skip = u64::from(word.trailing_zeros());
                self.current += skip;
                self.skipped += skip;
                return;
            }
            if self.len == self.overflow_len {
                self.jump_to_overflow();
                continue;
            }
            // Nothing occupied in the rest of this word: on to the next word (buckets come in
            // whole words, so a cycle ends at a word's end).
            let skip = 64 - (b & 63);
            self.current += skip;
            self.skipped += skip;
            if self.current & self.mask == 0 {
                self.redistribute();
            }
        }
    }
}

impl EventQueue for CalendarQueue {
    #[inline]
    fn push(&mut self, entry: QueueEntry) {
        let i = entry.particle;
        if i as usize >= self.nodes.len() {
            self.grow(i as usize);
        }
        self.take_out(i);
        self.nodes[i as usize].time = entry.time;
        self.place(i);
        self.len += 1;
    }

    #[inline]
    fn pop(&mut self) -> Option<QueueEntry> {
        if self.len == 0 {
            return None;
        }
        if self.pops >= self.nodes.len() as u64 + 64 {
            self.tune();
        }
        self.pops += 1;
        self.seek();
        let mut i = self.head[(self.current & self.mask) as usize];
        let mut best = i;
        let mut best_key = (self.nodes[i as usize].time.to_bits(), i);
        i = self.nodes[i as usize].next;
        while i != NIL {
            self.scanned += 1;
            let key = (self.nodes[i as usize].time.to_bits(), i);
            if key < best_key {
                best = i;
                best_key = key;
            }
            i = self.nodes[i as usize].next;
        }
        // The current bucket is never the overflow.
        self.unlink(best);
        self.len -= 1;
        let time = self.nodes[best as usize].time;
        self.now = time;
        Some(QueueEntry {
            time,
            particle: best,
            // No stamps kept: every entry popped is its particle's latest (`supersedes`).
            stamp: 0,
        })
    }

    fn len(&self) -> usize {
        self.len
    }

    fn reset(&mut self, now: f64, mean_delay: f64, particles: usize) {
        // Whole words of the bitmap (64 buckets each): a cycle ends at a word's end.
        let buckets = Self::buckets_for(particles);
        self.head.clear();
        self.head.resize(buckets + 1, NIL);
        self.occupied.clear();
        self.occupied.resize(buckets / 64, 0);
        assert!(
            particles <= Self::MAX_PARTICLES,
            "{particles} particles: the calendar holds at most 2^29"
        );
        self.nodes.clear();
        self.nodes.resize(particles.max(1), Node::EMPTY);
        self.in_overflow.clear();
        self.in_overflow.resize(particles.max(1).div_ceil(64), 0);
        self.mask = buckets as u64 - 1;
        // N entries spread over ~mean_delay (roughly exponentially): width mean_delay/N puts
        // about one entry per bucket, and the 2N buckets reach 2 mean delays ahead.
        let delay = if mean_delay.is_finite() && mean_delay > 0.0 {
            mean_delay
        } else {
            1.0
        };
        self.inv_width = particles.max(1) as f64 / delay;
        self.origin = now;
        self.current = 0;
        self.len = 0;
        self.overflow_len = 0;
        self.now = now;
    }

    fn name(&self) -> &'static str {
        "calendar"
    }

    fn supersedes(&self) -> bool {
        true
    }

    fn remove(&mut self, particle: u32) {
        if (particle as usize) < self.nodes.len() {
            self.take_out(particle);
        }
    }

    fn release(&mut self) {
        // `reset` keeps the vectors' capacity: new ones give it back, then a calendar for one.
        self.head = Vec::new();
        self.occupied = Vec::new();
        self.nodes = Vec::new();
        self.in_overflow = Vec::new();
        let now = self.now;
        self.reset(now, 1.0, 1);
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
    fn release(&mut self) {
        self.entries = Vec::new();
    }
}
