//! The failures both soft-sphere engines report ([`DemError`]): calibration, box, input, NaN and
//! overlap runaway, each naming the option to change.

use crate::dem::calibration::CalibrationError;
use crate::dem::config::MAX_OVERLAP;

/// Failures of the soft-sphere engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// The contact law could not be calibrated.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The box cannot hold the cell grid with a unique nearest image.
    #[error("the box side {box_length} is below twice the neighbour radius {list_radius} (d + skin): use a larger --n or --l-over-d")]
    BoxTooSmall {
        /// Box side L.
        box_length: f64,
        /// d + skin.
        list_radius: f64,
    },
    /// A non-positive skin or time step.
    #[error("{option}: {value} must be positive and finite")]
    NonPositive {
        /// The option at fault.
        option: &'static str,
        /// Its value.
        value: f64,
    },
    /// NaN or infinity in the velocities or overlaps.
    #[error("the state became NaN or infinite at step {step}: the time step is too large for the contact, raise --steps-per-contact")]
    NonFinite {
        /// The step at which it was found.
        step: u64,
    },
    /// Overlaps beyond [`MAX_OVERLAP`]·d.
    #[error("an overlap of {overlap:.3} d at step {step} exceeds {MAX_OVERLAP} d: the springs are too soft, lower --softness (or raise --steps-per-contact)")]
    OverlapRunaway {
        /// The step at which it was found.
        step: u64,
        /// The largest overlap (units of d).
        overlap: f64,
    },
}
