//! edmd: event-driven molecular dynamics of smooth inelastic hard spheres in a periodic cube, the
//! exact reference engine of granhcs-gpu (docs/model.md §4).
//!
//! Split as STYLE principle 13 asks: the collision rule ([`collision`]), free flight and root
//! finding ([`dynamics`]), the cell grid and its crossings ([`cells`]), the event records
//! ([`event`]), the queues behind a trait ([`queue`]), the neighbour lists of dense gases ([`neighbours`]) and their scan ([`list_scan`]), the engine itself ([`sim`]) and the slow
//! all-pairs control it is tested against ([`mod@reference`]). Observers see [`event::Collision`]
//! records and copies of the state; they never touch the engine.

pub mod cells;
pub mod collision;
pub mod dynamics;
pub mod event;
pub mod list_scan;
pub mod neighbours;
pub mod queue;
pub mod reference;
pub mod sim;

pub use neighbours::Lists;
pub use queue::{CalendarQueue, EventQueue, HeapQueue, ReferenceQueue};
pub use reference::ReferenceEdmd;
pub use sim::{CollapseCriterion, CollapseInfo, Edmd, EdmdConfig, EdmdError, RunEnd, Step};

/// The unit tests' uniform numbers in [0, 1) from `seed`: a 64-bit LCG (Knuth's MMIX constants),
/// its top 53 bits. Fixed sequences, no dependency.
#[cfg(test)]
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
