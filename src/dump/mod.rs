//! Particle dumps: extended XYZ (written and read; OVITO and ASE open ours, we read theirs) and
//! LAMMPS text dumps (read). Our extended XYZ also carries the run it was taken from
//! ([`run_keys`]), so that `run --from` continues that run.
//!
//! Every reader returns a [`Dump`] or a [`DumpError`] whose message is one line naming the file,
//! the line number and what was expected there; no input makes a reader panic. Files with several
//! frames give their first frame. Positions are wrapped into [0, L)³ (other programs may store
//! unwrapped coordinates or a box that does not start at the origin; the spectra and g(r) are
//! translation invariant, so only the wrap matters).

pub mod extxyz;
pub mod lammps;
pub mod run_keys;

use std::path::Path;

pub use run_keys::RunKeys;

use crate::state::{wrap_position, ParticleState};

/// Which format a dump was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Extended (or plain) XYZ.
    ExtXyz,
    /// LAMMPS text dump (`dump … custom …`).
    Lammps,
}

/// A particle configuration read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Dump {
    /// Positions (wrapped into the box) and velocities (zero where the file has none).
    pub state: ParticleState,
    /// Whether the file gave velocities (or momenta and masses).
    pub has_velocities: bool,
    /// The particles' mass when the file states one (all equal; unequal masses are refused).
    pub mass: Option<f64>,
    /// The time stored in the file (`Time=` in extended XYZ, `ITEM: TIME` in LAMMPS).
    pub time: Option<f64>,
    /// Collisions per particle (`cpp=` in our extended XYZ).
    pub cpp: Option<f64>,
    /// The run the dump was taken from (our extended XYZ; empty for other files).
    pub run: RunKeys,
    /// The format it was read from.
    pub format: Format,
    /// What the reader assumed for the user to be told (e.g. masses taken from the species).
    pub notes: Vec<String>,
}

/// A dump that could not be read or written. Displayed on one line.
#[derive(Debug, thiserror::Error)]
pub enum DumpError {
    /// The file could not be opened, read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The content is not what the format requires.
    #[error("{file}:{line}: expected {expected}, found '{found}'")]
    Parse {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What the format requires there.
        expected: String,
        /// What is there (shortened).
        found: String,
    },
    /// Neither the file nor the caller gives the box.
    #[error("{file}: the file does not give the box side (no Lattice=\"…\" or box bounds): give it with --box L")]
    NoBox {
        /// The file.
        file: String,
    },
}

/// Shorten what was found for an error message.
pub(crate) fn shorten(text: &str) -> String {
    const MAX: usize = 60;
    let text = text.trim_end();
    if text.chars().count() <= MAX {
        text.to_string()
    } else {
        let cut: String = text.chars().take(MAX).collect();
        format!("{cut}…")
    }
}

/// A parse error builder for one file.
pub(crate) struct Context<'a> {
    pub(crate) file: &'a str,
}

impl Context<'_> {
    pub(crate) fn err(&self, line: usize, expected: impl Into<String>, found: &str) -> DumpError {
        DumpError::Parse {
            file: self.file.to_string(),
            line,
            expected: expected.into(),
            found: shorten(found),
        }
    }

    /// The file ends at `line`, where particle `k` (0-based) of `n` was due; `what` names it
    /// ("particle", "atom").
    pub(crate) fn ends_early(&self, line: usize, what: &str, k: usize, n: usize) -> DumpError {
        self.err(
            line,
            format!("{what} {} of {n} (the file ends early)", k + 1),
            "",
        )
    }

    /// Check a particle's stated radius: lengths here are in units of the diameter d, so every
    /// sphere must have radius ½ (a file in other units would silently give wrong spectra and a
    /// wrong φ). Refused, with the factor that converts the file.
    pub(crate) fn unit_radius(
        &self,
        line: usize,
        radius: f64,
        token: &str,
    ) -> Result<(), DumpError> {
        if (2.0 * radius - 1.0).abs() <= 1e-9 {
            return Ok(());
        }
        Err(self.err(
            line,
            format!(
                "radius 0.5 (lengths are in particle diameters d; this file's spheres have diameter {}: multiply its positions and box by {})",
                2.0 * radius,
                1.0 / (2.0 * radius)
            ),
            token,
        ))
    }

    /// Parse a finite float or say what was expected.
    pub(crate) fn float(&self, line: usize, what: &str, token: &str) -> Result<f64, DumpError> {
        match token.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(line, format!("{what} (a finite number)"), token)),
        }
    }
}

/// Read a dump, telling the format from its first line (`ITEM:` starts a LAMMPS dump; anything
/// else is read as extended XYZ). `box_length`, when given, overrides the file's box (and is
/// required when the file has none).
pub fn read_dump(path: &Path, box_length: Option<f64>) -> Result<Dump, DumpError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| DumpError::Io {
        file: file.clone(),
        source,
    })?;
    read_dump_str(&text, &file, box_length)
}

/// [`read_dump`] on text already in memory; `file` names it in errors.
pub fn read_dump_str(text: &str, file: &str, box_length: Option<f64>) -> Result<Dump, DumpError> {
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    if first.trim_start().starts_with("ITEM:") {
        lammps::parse(text, file, box_length)
    } else {
        extxyz::parse(text, file, box_length)
    }
}

/// Assemble a state: wrap positions into the box, and zero velocities where there are none.
pub(crate) fn finish_state(
    box_length: f64,
    positions: Vec<glam::DVec3>,
    velocities: Option<Vec<glam::DVec3>>,
) -> (ParticleState, bool) {
    let n = positions.len();
    let has = velocities.is_some();
    let state = ParticleState {
        box_length,
        positions: positions
            .into_iter()
            .map(|x| wrap_position(x, box_length))
            .collect(),
        velocities: velocities.unwrap_or_else(|| vec![glam::DVec3::ZERO; n]),
    };
    (state, has)
}
