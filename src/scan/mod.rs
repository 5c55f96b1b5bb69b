//! Replica scans of the paper's protocol (docs/model.md §5): a whole scan from typed options
//! ([`driver::run_scan`]) and the merge of shards ([`merge::merge`]); the (e, φ, L/d, replica)
//! work list and its seeds ([`grid`]), running it with resume and shards ([`runner`]), the typed
//! replica lines ([`line`]) with their scan's identity ([`identity`]) and plan ([`plan`],
//! checked against a folder by [`folder`]), the
//! critical-size brackets with Clopper–Pearson intervals and the 85% rule ([`brackets`]),
//! bisection in L/d ([`bisect`]), the R-independent logistic fit of the unstable fraction
//! ([`fit`]), measured growth rates and their zero crossing ([`growth`]; the regression rate at
//! every size and its zero crossing, [`regression_sizes`], with kept transport boxes as theory
//! inputs, [`crate::engine::transport_inputs`]), cooling rates
//! ([`cooling`]), and `report.json` with report.md and its figures ([`report`]); the detector
//! study over stored spectra ([`detector_study`], `granhcs-gpu detect`).

pub mod bisect;
pub mod brackets;
pub mod cooling;
pub mod detector_study;
pub mod driver;
pub mod fit;
pub mod folder;
pub mod grid;
pub mod growth;
pub mod growth_pooled;
pub mod growth_regression;
pub mod identity;
pub mod line;
pub mod merge;
pub mod plan;
pub mod regression_sizes;
pub mod report;
pub mod runner;

use crate::error::InputError;

/// Failures of a scan or a merge: bad input ([`InputError`], one line naming the option), or
/// while running.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// Bad input or a folder that may not be written.
    #[error(transparent)]
    Input(#[from] InputError),
    /// Reading or writing a scan file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A replica run failed.
    #[error("replica e = {e}, phi = {phi}, L/d = {l_over_d}, #{replica}: {message}")]
    Replica {
        /// Restitution.
        e: f64,
        /// Solids fraction.
        phi: f64,
        /// Box size asked for.
        l_over_d: f64,
        /// Replica index.
        replica: usize,
        /// What went wrong.
        message: String,
    },
    /// A line of replicas.jsonl that is not the last is corrupt.
    #[error("{path}: line {line} is not a replica record ({message}); only a truncated last line is repaired")]
    Corrupt {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// Drawing or writing a figure failed: the plotting module's message, which names the file
    /// (so it is not said twice, as `Io`'s "{path}: …" would).
    #[error("{0}")]
    Figure(String),
}
