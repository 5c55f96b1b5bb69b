//! The instability detector of the paper (docs/model.md §3): a pure state machine per field, fed one
//! spectrum sample at a time.
//!
//! Momentum field (vortices): a sample is *excited* when P(1) > P(2). Once
//! [`CONSECUTIVE_REQUIRED`] consecutive samples are excited, the detector starts averaging the
//! percent difference 100·(P(1) − P(2))/P(2) over that sample and every later one, to the end of
//! the run, whatever those later samples show. The run is unstable when that average is > 0.
//!
//! Mass field (clusters): a sample is excited when R(1) > R(2) (one cluster of period L) or
//! R(2) > R(3) (two clusters, period L/2). Its percent difference is that of the excited shell
//! against the next one; when both are excited the larger of the two is taken, and when neither
//! is (later in a run) the larger (less negative) of the two as well: this is "the excited shell
//! against the next one" extended to every sample, and it keeps a one-cluster run that later
//! splits into two clusters (paper Fig. 2c) counted as clustered. On an exact tie of the two
//! differences shell 1 wins (the period-L cluster precedes the period-L/2 one in the paper).
//!
//! Comparisons are strict: P(1) = P(2) is not an excitation, and an average of exactly 0 is
//! stable.
//!
//! [`Rule`] holds the detector's parameters; [`Rule::PAPER`] is the paper's (3 consecutive
//! samples, excited above 0%, unstable above 0%, from the first sample, against the next shell)
//! and the only rule the run protocol uses. The others exist for the detector study
//! ([`crate::scan::detector_study`], issue 26 item 4): the same stored spectra judged with one
//! parameter changed, to see whether a threshold belongs to the physics or to the instrument.

use serde::{Deserialize, Serialize};

/// Consecutive excited samples needed before averaging starts (paper: "once 3 consecutive
/// measurements show … excitations").
pub const CONSECUTIVE_REQUIRED: usize = 3;

/// What a percent difference is taken against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reference {
    /// The next shell: P(1) vs P(2); R(1) vs R(2) and R(2) vs R(3) (the paper).
    NextShell,
    /// The mean of every higher shell up to 4: P(1) vs mean P(2..4); R(1) vs mean R(2..4) and
    /// R(2) vs mean R(3..4). Shell sums grow with the shell's mode count (6, 26, 90, 134), so this
    /// is a stricter bar than the next shell, not a neutral one (the detector study says how much).
    HigherShells,
}

/// The detector's parameters (module docs); [`Rule::PAPER`] is the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// Consecutive excited samples before averaging starts (paper: 3).
    pub consecutive: usize,
    /// A sample is excited when its percent difference exceeds this (paper: 0).
    pub excited_above_pct: f64,
    /// The run is unstable when the average since onset exceeds this (paper: 0).
    pub unstable_above_pct: f64,
    /// Samples before this cpp neither start nor count towards the onset (paper: 0, none).
    pub earliest_onset_cpp: f64,
    /// What a shell is compared with (paper: the next shell).
    pub reference: Reference,
}

impl Rule {
    /// The paper's detector.
    pub const PAPER: Rule = Rule {
        consecutive: CONSECUTIVE_REQUIRED,
        excited_above_pct: 0.0,
        unstable_above_pct: 0.0,
        earliest_onset_cpp: 0.0,
        reference: Reference::NextShell,
    };

    /// Shells a sample must hold for `field` under this rule: 2 (vortices) or 3 (clusters)
    /// against the next shell, 4 against the higher shells.
    pub fn shells_needed(&self, field: Field) -> usize {
        match self.reference {
            Reference::NextShell => field.shells_needed(),
            Reference::HigherShells => 4,
        }
    }
}

/// The fewest particles whose verdict means something (issue 24 item 15, docs/run.md
/// "Verdicts"): the detector reads the lowest shells, and the 26 wavevectors with |n|² ≤ 3 carry
/// [`crate::spectra::mode_energy::MODE_DEGREES_OF_FREEDOM`] = 78 velocity degrees of freedom. A
/// gas of N ≤ 26 has no more than that in all (3N ≤ 78): its "modes" are the whole gas, with no
/// thermal background for an excitation to stand out from (the mode-energy instrument refuses
/// such states for the same reason). Below this N a run's verdict is withheld.
pub const MIN_PARTICLES: usize = crate::spectra::mode_energy::MODE_DEGREES_OF_FREEDOM / 3 + 1;

/// Which spectrum a detector watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Field {
    /// Momentum spectrum P: velocity vortices (shear mode).
    Vortex,
    /// Mass spectrum R: clusters (heat mode).
    Cluster,
}

impl Field {
    /// Shells a sample must hold: 2 for P(1) vs P(2), 3 for R(2) vs R(3).
    pub fn shells_needed(self) -> usize {
        match self {
            Field::Vortex => 2,
            Field::Cluster => 3,
        }
    }
}

/// A sample the detector cannot judge.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectorError {
    /// Too few shells in the sample.
    #[error("spectrum sample at cpp {cpp} has {got} shells; the {field:?} detector needs {need}")]
    TooFewShells {
        /// The sample's cpp.
        cpp: f64,
        /// Shells given.
        got: usize,
        /// Shells needed.
        need: usize,
        /// The detector's field.
        field: Field,
    },
    /// A value is NaN, infinite, negative, or a reference shell is zero (percent difference
    /// undefined).
    #[error(
        "spectrum sample at cpp {cpp}: shell {shell} is {value}, not a positive finite number"
    )]
    BadValue {
        /// The sample's cpp.
        cpp: f64,
        /// The shell (1-based).
        shell: usize,
        /// Its value.
        value: f64,
    },
    /// Samples must come in increasing cpp.
    #[error(
        "spectrum sample at cpp {cpp} comes after cpp {previous}: samples must be in time order"
    )]
    OutOfOrder {
        /// The sample's cpp.
        cpp: f64,
        /// The previous sample's cpp.
        previous: f64,
    },
}

/// The verdict for one field; embedded in `result.json` as `vortex` and `cluster` (docs/output-contract.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorResult {
    /// Average percent difference > 0 (false also when averaging never started).
    pub unstable: bool,
    /// cpp of the sample where averaging started (the third consecutive excited one); null if
    /// it never started.
    pub onset_cpp: Option<f64>,
    /// The average percent difference since onset; null if averaging never started.
    pub mean_pct_diff: Option<f64>,
    /// The excited shell at onset (1 for vortices; 1 or 2 for clusters); null if none.
    pub shell: Option<usize>,
}

/// The state machine for one field.
#[derive(Debug, Clone, PartialEq)]
pub struct Detector {
    field: Field,
    rule: Rule,
    consecutive: usize,
    previous_cpp: Option<f64>,
    onset_cpp: Option<f64>,
    shell: Option<usize>,
    sum_pct: f64,
    averaged: usize,
}

impl Detector {
    /// A fresh detector for `field` with the paper's rule.
    pub fn new(field: Field) -> Self {
        Self::with_rule(field, Rule::PAPER)
    }

    /// A fresh detector for `field` with `rule` (the detector study's variants).
    pub fn with_rule(field: Field, rule: Rule) -> Self {
        Self {
            field,
            rule,
            consecutive: 0,
            previous_cpp: None,
            onset_cpp: None,
            shell: None,
            sum_pct: 0.0,
            averaged: 0,
        }
    }

    /// The field this detector watches.
    pub fn field(&self) -> Field {
        self.field
    }

    /// Feed one sample: `spectrum[s − 1]` is P(s) (vortex) or R(s) (cluster) at `cpp`. Extra
    /// shells are ignored. On error the detector is unchanged.
    pub fn push(&mut self, cpp: f64, spectrum: &[f64]) -> Result<(), DetectorError> {
        let need = self.rule.shells_needed(self.field);
        if spectrum.len() < need {
            return Err(DetectorError::TooFewShells {
                cpp,
                got: spectrum.len(),
                need,
                field: self.field,
            });
        }
        for (i, &value) in spectrum[..need].iter().enumerate() {
            // Shell 1 may be 0 (a perfect lattice); the shells used as denominators may not.
            let ok = value.is_finite() && (value > 0.0 || (i == 0 && value == 0.0));
            if !ok {
                return Err(DetectorError::BadValue {
                    cpp,
                    shell: i + 1,
                    value,
                });
            }
        }
        if let Some(previous) = self.previous_cpp {
            // NaN compares as neither greater nor smaller: require Greater, so NaN is refused too.
            if cpp.partial_cmp(&previous) != Some(std::cmp::Ordering::Greater) {
                return Err(DetectorError::OutOfOrder { cpp, previous });
            }
        }
        self.previous_cpp = Some(cpp);
        let (pct, shell) = percent_difference(self.field, self.rule.reference, spectrum);
        if self.onset_cpp.is_none() {
            if pct > self.rule.excited_above_pct && cpp >= self.rule.earliest_onset_cpp {
                self.consecutive += 1;
            } else {
                self.consecutive = 0;
            }
            if self.consecutive >= self.rule.consecutive.max(1) {
                self.onset_cpp = Some(cpp);
                self.shell = Some(shell);
            }
        }
        if self.onset_cpp.is_some() {
            self.sum_pct += pct;
            self.averaged += 1;
        }
        Ok(())
    }

    /// The verdict on the samples so far.
    pub fn result(&self) -> DetectorResult {
        let mean = (self.averaged > 0).then(|| self.sum_pct / self.averaged as f64);
        DetectorResult {
            unstable: mean.is_some_and(|m| m > self.rule.unstable_above_pct),
            onset_cpp: self.onset_cpp,
            mean_pct_diff: mean,
            shell: self.shell,
        }
    }
}

/// The percent difference of one sample and the shell it refers to (module docs), against
/// `reference`.
fn percent_difference(field: Field, reference: Reference, spectrum: &[f64]) -> (f64, usize) {
    let against = |s: usize| match reference {
        Reference::NextShell => spectrum[s],
        Reference::HigherShells => {
            let higher = &spectrum[s..4];
            higher.iter().sum::<f64>() / higher.len() as f64
        }
    };
    let d = |s: usize| 100.0 * (spectrum[s - 1] - against(s)) / against(s);
    match field {
        Field::Vortex => (d(1), 1),
        Field::Cluster => {
            let (d1, d2) = (d(1), d(2));
            if d2 > d1 {
                (d2, 2)
            } else {
                (d1, 1)
            }
        }
    }
}

/// The two detectors of a run (vortices from P, clusters from R), fed together at each sample:
/// what an engine's per-sample observer holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Detectors {
    /// Watches P(1) vs P(2).
    pub vortex: Detector,
    /// Watches R(1) vs R(2) and R(2) vs R(3).
    pub cluster: Detector,
}

impl Default for Detectors {
    fn default() -> Self {
        Self::new()
    }
}

impl Detectors {
    /// Fresh detectors for both fields.
    pub fn new() -> Self {
        Self::with_rule(Rule::PAPER)
    }

    /// Fresh detectors for both fields with `rule`.
    pub fn with_rule(rule: Rule) -> Self {
        Self {
            vortex: Detector::with_rule(Field::Vortex, rule),
            cluster: Detector::with_rule(Field::Cluster, rule),
        }
    }

    /// Feed one sample: the mass spectrum `r` and momentum spectrum `p` (index s − 1) at `cpp`.
    /// Either both detectors take the sample or, on error, neither does.
    pub fn push(&mut self, cpp: f64, r: &[f64], p: &[f64]) -> Result<(), DetectorError> {
        let before = self.vortex.clone();
        self.vortex.push(cpp, p)?;
        if let Err(e) = self.cluster.push(cpp, r) {
            self.vortex = before;
            return Err(e);
        }
        Ok(())
    }

    /// (vortex, cluster) verdicts so far.
    pub fn results(&self) -> (DetectorResult, DetectorResult) {
        (self.vortex.result(), self.cluster.result())
    }
}

/// Run a detector for `field` over a whole sequence of (cpp, spectrum) samples.
pub fn detect<'a>(
    field: Field,
    samples: impl IntoIterator<Item = (f64, &'a [f64])>,
) -> Result<DetectorResult, DetectorError> {
    let mut detector = Detector::new(field);
    for (cpp, spectrum) in samples {
        detector.push(cpp, spectrum)?;
    }
    Ok(detector.result())
}
