//! The scene: what one `run` simulates, as a TOML file and/or command-line flags (docs/model.md §1, §6).
//!
//! Every field documents its units and why its default is what it is. The resolved scene (N and
//! L both filled in) is embedded whole in `result.json`, so a result describes itself.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::start::Origin;
use crate::error::InputError;
use crate::ranges::{check_phi, check_restitution, positive, shown};
use crate::state::{box_length_for, n_for};

/// The default N: the paper's Fig. 1 system (e = 0.4, φ = 0.05, N = 2096).
pub const DEFAULT_N: usize = 2096;
/// The most particles a run accepts: about 150 bytes each in edmd (15 GB at this limit).
pub const MAX_N: usize = 100_000_000;

/// Which event queue edmd runs on (the scene's `queue`; the engine adapter makes it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QueueKind {
    /// `crate::edmd::HeapQueue`.
    Heap,
    /// `crate::edmd::CalendarQueue`.
    Calendar,
}

/// One simulation: physics, protocol and outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Normal restitution coefficient e in (0, 1]. Default 0.4 (paper Fig. 1).
    pub e: f64,
    /// Solids fraction φ = Nπd³/(6L³) in (0, 0.494). Default 0.05 (paper Fig. 1).
    pub phi: f64,
    /// Number of spheres; give this or `l_over_d` (default 2096 when neither is given).
    pub n: Option<usize>,
    /// Box side L/d; N is then rounded from it and L recomputed so that φ is exact.
    pub l_over_d: Option<f64>,
    /// Collisions per particle after the melt at which the run ends. Default 400 (the paper's
    /// runs). A run continued from a dump counts on from the dump's cpp (docs/run.md).
    pub cpp: f64,
    /// Collisions per particle between samples. Default 10 (the paper's spectra sampling).
    pub sample_every: f64,
    /// Collisions per particle between velocity rescalings to T0 = 1. Default 1: T then never
    /// drops below e^−0.33 of T0 between rescalings even at e = 0.25, and one rescale costs about
    /// one event per particle (1% of a cpp).
    pub rescale_every: f64,
    /// Elastic melt before dissipation starts, in collisions per particle. Default 10 (docs/model.md §1);
    /// skipped when starting `from` a dump.
    pub melt_cpp: f64,
    /// Seed of the initial state. Default 1.
    pub seed: u64,
    /// TC model (Luding & McNamara 1998): collisions within this time (units of d/√(T0/m), the
    /// rescaled clock) of either partner's previous one are elastic. Off by default.
    pub tc: Option<f64>,
    /// The shear hold (`--hold-shear K2`, edmd only): at every rescaling the transverse current
    /// of every wave vector with 1 ≤ |n|² ≤ K2 is taken out of the velocities
    /// ([`super::shear_hold`]; docs/run.md). Off by default, and then absent from result.json.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hold_shear: Option<u32>,
    /// Event queue of edmd (`heap` or `calendar`). Default calendar: as fast or faster than the
    /// heap at every N measured in BENCHMARKS.md (1.5× at N = 10 976, φ = 0.05).
    pub queue: QueueKind,
    /// Sample the R and P spectra (and run the instability detector). Default true; a Haff-law
    /// run sets it false and computes no spectra.
    pub spectra: bool,
    /// Write an extended-XYZ dump every this many cpp. Off by default.
    pub dump_every: Option<f64>,
    /// Draw the paper's Figs. 1–2 at the end. Default false.
    pub pictures: bool,
    /// Start from this dump instead of a fresh state (no melt).
    pub from: Option<PathBuf>,
    /// Where the run starts on the clock of the run it continues (a `from` dump of ours: its
    /// cpp, time and rescaling factor; docs/run.md "Restarts"). Not a key of the scene file or
    /// of result.json's `scene`: it is read from the dump, so the scene still reruns as written.
    #[serde(skip)]
    pub origin: Origin,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            e: 0.4,
            phi: 0.05,
            n: None,
            l_over_d: None,
            cpp: 400.0,
            sample_every: 10.0,
            rescale_every: 1.0,
            melt_cpp: 10.0,
            seed: 1,
            tc: None,
            hold_shear: None,
            queue: QueueKind::Calendar,
            spectra: true,
            dump_every: None,
            pictures: false,
            from: None,
            origin: Origin::default(),
        }
    }
}

/// A scene file that TOML or the scene's keys reject, as one line with its place:
/// `FILE:LINE:COLUMN: not a valid scene: MESSAGE (at `THE LINE`)`, the line quoted so that the
/// key is named (the toml crate's message says "duplicate key" or "invalid type: string \"2096\",
/// expected usize" without it; issue 27 item 2).
pub fn scene_file_error(file: &str, text: &str, err: &toml::de::Error) -> InputError {
    let message = err.message().replace('\n', " ");
    let Some(span) = err.span() else {
        return InputError::new(file, format!("not a valid scene: {message}"));
    };
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |k| k + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |k| start + k);
    let line = text[..start].matches('\n').count() + 1;
    let column = text[line_start..start].chars().count() + 1;
    let quoted = text[line_start..line_end].trim();
    InputError::new(
        format!("{file}:{line}:{column}"),
        format!("not a valid scene: {message} (at `{quoted}`)"),
    )
}

impl Scene {
    /// Parse a scene from TOML text (unknown keys refused, naming the file).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, InputError> {
        toml::from_str(text).map_err(|e| scene_file_error(file, text, &e))
    }

    /// Check every value (naming the option to change) and fill in both N and L/d.
    pub fn resolve(mut self) -> Result<Self, InputError> {
        check_restitution("--e", &[self.e])?;
        check_phi("--phi", &[self.phi])?;
        positive("--cpp", self.cpp)?;
        positive("--sample-every", self.sample_every)?;
        positive("rescale_every", self.rescale_every)?;
        if !(self.melt_cpp.is_finite() && self.melt_cpp >= 0.0) {
            return Err(InputError::new("melt_cpp", "must be zero or positive"));
        }
        if let Some(tc) = self.tc {
            positive("--tc", tc)?;
        }
        if let Some(d) = self.dump_every {
            positive("--dump-every", d)?;
        }
        let n = match (self.n, self.l_over_d) {
            (Some(_), Some(_)) => {
                return Err(InputError::new(
                    "--n",
                    "give either --n or --l-over-d (in a scene file: n or l_over_d), not both",
                ))
            }
            (Some(n), None) => n,
            (None, Some(l)) => {
                positive("--l-over-d", l)?;
                n_for(l, self.phi)
            }
            (None, None) => DEFAULT_N,
        };
        // The option the user set N with: an error about N names it.
        let size_option = if self.l_over_d.is_some() {
            "--l-over-d"
        } else {
            "--n"
        };
        if n < 2 {
            return Err(InputError::new(
                size_option,
                format!("{n} particles: at least 2 are needed"),
            ));
        }
        if n > MAX_N {
            return Err(InputError::new(
                size_option,
                format!("{n} particles is above the limit of {MAX_N} (about 150 bytes each)"),
            ));
        }
        let l = box_length_for(n, self.phi);
        if l < 3.0 {
            return Err(InputError::new(
                size_option,
                format!(
                    "N = {n} at phi = {} gives L/d = {l:.3}, below the 3 diameters edmd needs: use more particles or a lower --phi",
                    self.phi
                ),
            ));
        }
        // Samples finer than one collision (2/N cpp) cannot be taken: edmd's clock is whole
        // collisions, so they were silently clipped. Checked here, so that run and scan refuse
        // the same interval with the same line.
        let one_collision = 2.0 / n as f64;
        if self.sample_every < one_collision {
            return Err(InputError::new(
                "--sample-every",
                format!(
                    "{} cpp is finer than one collision (2/N = {one_collision:.3e} cpp at N = {n}): samples cannot be closer than that; use --sample-every {one_collision:.3e} or more",
                    shown(self.sample_every)
                ),
            ));
        }
        if let Some(k2) = self.hold_shear {
            super::shear_hold::check("--hold-shear", k2, n)?;
        }
        self.n = Some(n);
        self.l_over_d = Some(l);
        Ok(self)
    }

    /// N (after [`Scene::resolve`]).
    pub fn particles(&self) -> usize {
        self.n.unwrap_or(DEFAULT_N)
    }
}
