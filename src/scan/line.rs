//! One line of a scan folder's `replicas.jsonl` (docs/output-contract.md), typed both ways:
//! [`ScanLine`] as a finished replica writes it (result.json's keys, then the scan's), and
//! [`StoredLine`] as the scan reads one back: the fields that the plan check, the brackets, the
//! bisection, the growth rates and the cooling rates use, with the line's text, which `merge` and
//! the repair of a torn file copy unchanged (so no key of a line is lost or reordered by reading).

use serde::{Deserialize, Deserializer, Serialize};

use super::brackets::Mode;
use crate::protocol::output::RunResult;
use crate::protocol::{Row, RunRecord};

/// The replicas.jsonl record of a finished run: `result.json`'s keys with `l_over_d` the grid
/// value, plus `replica`, `l_over_d_actual`, `cpp_target`, `plan`, `growth` (the fitted growth
/// rates of [`super::growth`]) and the scan's identity, `scan_seed` and `protocol`
/// ([`super::identity`]; issue 24 item 4).
#[derive(Debug, Clone, Serialize)]
pub struct ScanLine {
    /// The run's result, `l_over_d` set to the grid value.
    #[serde(flatten)]
    pub result: RunResult,
    /// Replica number within its size.
    pub replica: usize,
    /// The box side the run had (N is rounded from the grid's L/d).
    pub l_over_d_actual: f64,
    /// The cpp asked for.
    pub cpp_target: f64,
    /// The scan's plan for this point.
    pub plan: Plan,
    /// The fitted growth rates.
    pub growth: LineGrowth,
    /// The scan's `--seed` (the replica's own seed is `seed`, derived from it and the point).
    pub scan_seed: u64,
    /// The scan's protocol digest ([`super::identity::Protocol::digest`]).
    pub protocol: String,
    /// The shell spectra at every sample (`scan --keep-spectra`; absent without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spectra: Option<SpectraSeries>,
}

/// A line's `spectra` (`scan --keep-spectra`): the mass and momentum shell spectra R(s), P(s),
/// s = 1..=4, at every sample of the run, as the detector read them (timeseries.csv's `R1`…`P4`
/// columns of a `run`). What `detect` re-judges with other detector rules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectraSeries {
    /// cpp of each sample.
    pub cpp: Vec<f64>,
    /// R(1..=4) at each sample.
    #[serde(rename = "R")]
    pub r: Vec<Vec<f64>>,
    /// P(1..=4) at each sample.
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
}

impl SpectraSeries {
    /// The series of a finished run, from its time-series columns `R1`… and `P1`… (`None` when
    /// the run sampled no spectra).
    pub fn of(record: &RunRecord) -> Option<Self> {
        let columns = |prefix: char| -> Vec<usize> {
            (1..)
                .map_while(|s| {
                    let name = format!("{prefix}{s}");
                    record.columns.iter().position(|c| *c == name)
                })
                .collect()
        };
        let (r, p) = (columns('R'), columns('P'));
        if r.is_empty() || p.is_empty() {
            return None;
        }
        let pick = |row: &Row, at: &[usize]| at.iter().map(|&i| row.extra[i]).collect();
        Some(SpectraSeries {
            cpp: record.rows.iter().map(|row| row.cpp).collect(),
            r: record.rows.iter().map(|row| pick(row, &r)).collect(),
            p: record.rows.iter().map(|row| pick(row, &p)).collect(),
        })
    }
}

/// A line's `growth_series` (issue 26 item 3): every sample the dense sampler computed
/// ([`crate::protocol::growth_sampling`]: every cpp while a field grows, else every 5), the
/// series the pooled estimator ([`super::growth_pooled`]) fits across replicas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrowthSeries {
    /// cpp of each sample.
    pub cpp: Vec<f64>,
    /// P(1)/T at each sample (the vortex field).
    pub vortex: Vec<f64>,
    /// R(1) at each sample (the cluster field).
    pub cluster: Vec<f64>,
}

impl GrowthSeries {
    /// The field of `mode`.
    pub fn of(&self, mode: Mode) -> &[f64] {
        match mode {
            Mode::Vortex => &self.vortex,
            Mode::Cluster => &self.cluster,
        }
    }
}

/// A line's `growth_amplitudes` (issue 26 item 3): the complex amplitudes of shell 1's three
/// half-space wave vectors at every sample the dense sampler computed up to
/// [`crate::protocol::growth_sampling::AMPLITUDES_UNTIL_CPP`], what the regression estimator
/// ([`super::growth_regression`]) pairs at lags τ. Each sample's row holds (re, im) per wave
/// vector in the order of `modes`: ρ(k), ε(k) and j∥(k) 6 numbers each, j⊥(k) 18 (x, y, z per
/// wave vector), velocities in units of the state's thermal speed ([`crate::finite_k::fields`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrowthAmplitudes {
    /// cpp of each sample.
    pub cpp: Vec<f64>,
    /// The wave vectors n (k = 2πn/L).
    pub modes: Vec<[i32; 3]>,
    /// ρ(k) per sample.
    pub rho: Vec<Vec<f64>>,
    /// ε(k) per sample.
    pub energy: Vec<Vec<f64>>,
    /// j∥(k) per sample.
    pub j_long: Vec<Vec<f64>>,
    /// j⊥(k) per sample.
    pub j_perp: Vec<Vec<f64>>,
}

/// A line's `plan`: what produced it, and what the report needs to know of the scan beyond the
/// replicas (R for completeness, the bisection's ends and tolerance for the saved runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Plan {
    /// A full grid.
    Grid {
        /// Replicas per size.
        replicas: usize,
    },
    /// A bisection in L/d ([`super::bisect`]).
    Bisect {
        /// Replicas per size.
        replicas: usize,
        /// The stable end (d).
        lo: f64,
        /// The unstable end (d).
        hi: f64,
        /// `--tolerance` as written ([`super::bisect::Tolerance::text`]).
        tolerance: String,
        /// Whether a size stopped at its first unstable replica.
        early_stop: bool,
        /// The steering modes (absent in lines written before `--modes`, which steered by both).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        modes: Option<Vec<Mode>>,
    },
}

impl Plan {
    /// The replicas planned per size.
    pub fn replicas(&self) -> usize {
        match self {
            Plan::Grid { replicas } | Plan::Bisect { replicas, .. } => *replicas,
        }
    }
}

/// A line's `growth`: per mode the fitted growth ([`LineFit`]) or `null`, and whether the fits used
/// the dense samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LineGrowth {
    /// The vortex mode's fit (P(1)).
    #[serde(default)]
    pub vortex: Option<LineFit>,
    /// The cluster mode's fit (R(1)).
    #[serde(default)]
    pub cluster: Option<LineFit>,
    /// The fits of the dense sampler (true) or of the regular columns (false; also lines written
    /// before the key existed).
    #[serde(default)]
    pub dense: bool,
}

impl LineGrowth {
    /// The fit of `mode`.
    pub fn of(&self, mode: Mode) -> Option<&LineFit> {
        match mode {
            Mode::Vortex => self.vortex.as_ref(),
            Mode::Cluster => self.cluster.as_ref(),
        }
    }
}

/// One fitted growth as a line stores it (`null` numbers are kept as `None`: a non-finite value is
/// written as `null`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Amplitude growth rate per cpp.
    pub rate: Option<f64>,
    /// Its standard error.
    pub stderr: Option<f64>,
    /// cpp of the window's first sample.
    pub from_cpp: Option<f64>,
    /// cpp of its last sample.
    pub to_cpp: Option<f64>,
    /// Samples in the window.
    pub samples: usize,
}

/// A detector verdict as a line stores it; only `unstable` is read by the scan (the verdict's
/// other keys stay in the line's text).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
pub struct LineVerdict {
    /// The mode went unstable (`None`: not measured).
    #[serde(default)]
    pub unstable: Option<bool>,
}

/// The keys of a line's `scene` that a scan's plan and its protocol ([`super::identity`]) record.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct LineScene {
    /// cpp between samples.
    #[serde(default)]
    pub sample_every: Option<f64>,
    /// edmd's TC model (`Some(None)`: off; `None`: not recorded).
    #[serde(default, deserialize_with = "present")]
    pub tc: Option<Option<f64>>,
    /// The elastic melt's cpp.
    #[serde(default)]
    pub melt_cpp: Option<f64>,
    /// cpp between rescalings.
    #[serde(default)]
    pub rescale_every: Option<f64>,
    /// edmd's event queue.
    #[serde(default)]
    pub queue: Option<String>,
    /// edmd's shear hold (absent: off).
    #[serde(default)]
    pub hold_shear: Option<u32>,
}

/// A replicas.jsonl line as read back. The option fields that a line may lack (older lines, or
/// keys of the dem engines on an edmd line) are `None` when absent; a key that may be `null` is
/// `Some(None)` then, so that "not recorded" and "off" stay apart.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct StoredLine {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The grid's box size.
    pub l_over_d: f64,
    /// Replica index within the size.
    pub replica: usize,
    /// Seed of the replica's initial state.
    #[serde(default)]
    pub seed: Option<u64>,
    /// The engine that ran.
    #[serde(default)]
    pub engine: Option<String>,
    /// Inelastic collapse ended the run.
    pub collapsed: bool,
    /// cpp reached.
    pub cpp_reached: f64,
    /// cpp asked for.
    pub cpp_target: f64,
    /// The vortex verdict.
    #[serde(default)]
    pub vortex: Option<LineVerdict>,
    /// The cluster verdict.
    #[serde(default)]
    pub cluster: Option<LineVerdict>,
    /// −d ln T/d cpp over the run.
    #[serde(default)]
    pub haff_rate_measured: Option<f64>,
    /// The box side run.
    #[serde(default)]
    pub l_over_d_actual: Option<f64>,
    /// The scene's keys a plan records.
    #[serde(default)]
    pub scene: Option<LineScene>,
    /// dem: softness.
    #[serde(default, deserialize_with = "present")]
    pub softness: Option<Option<f64>>,
    /// dem: steps per contact.
    #[serde(default, deserialize_with = "present")]
    pub steps_per_contact: Option<Option<f64>>,
    /// dem: precision.
    #[serde(default, deserialize_with = "present")]
    pub precision: Option<Option<String>>,
    /// dem: neighbour-list capacity.
    #[serde(default, deserialize_with = "present")]
    pub max_neighbours: Option<Option<u32>>,
    /// The plan (absent in lines of older scans).
    #[serde(default)]
    pub plan: Option<Plan>,
    /// The growth fits (absent in lines of older scans).
    #[serde(default)]
    pub growth: Option<LineGrowth>,
    /// The scan's seed (absent in lines written before issue 24 item 4).
    #[serde(default)]
    pub scan_seed: Option<u64>,
    /// The scan's protocol digest (absent likewise: [`super::identity::line_protocol`] derives
    /// it).
    #[serde(default)]
    pub protocol: Option<String>,
    /// The shell spectra at every sample (`scan --keep-spectra`).
    #[serde(default)]
    pub spectra: Option<SpectraSeries>,
    /// Every dense sample of P(1)/T and R(1) (absent in lines written before issue 26 item 3).
    #[serde(default)]
    pub growth_series: Option<GrowthSeries>,
    /// The complex amplitudes of shell 1 at the dense samples (absent in lines written before
    /// issue 26 item 3's regression estimator).
    #[serde(default)]
    pub growth_amplitudes: Option<GrowthAmplitudes>,
    /// The line as it stands in the file (without its newline).
    #[serde(skip)]
    pub text: String,
}

/// A key that is present (possibly `null`) becomes `Some`; with `#[serde(default)]` an absent key
/// stays `None`.
pub(crate) fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

impl StoredLine {
    /// Parse one line of replicas.jsonl.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut line: StoredLine = serde_json::from_str(text).map_err(|e| e.to_string())?;
        line.text = text.to_string();
        Ok(line)
    }

    /// The verdict of `mode` (`None`: not measured).
    pub fn unstable(&self, mode: Mode) -> Option<bool> {
        match mode {
            Mode::Vortex => self.vortex.and_then(|v| v.unstable),
            Mode::Cluster => self.cluster.and_then(|v| v.unstable),
        }
    }

    /// The fitted growth rate of `mode`, if any.
    pub fn growth_rate(&self, mode: Mode) -> Option<f64> {
        self.growth.as_ref()?.of(mode)?.rate
    }

    /// Whether the line belongs to point (e, φ).
    pub fn at(&self, e: f64, phi: f64) -> bool {
        self.e == e && self.phi == phi
    }
}

/// A number as JSON writes it (`10.0`, not Rust's `10`): how the messages quote a line's values.
pub fn json_number(x: f64) -> String {
    serde_json::to_string(&x).unwrap_or_else(|_| x.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys every line has had since the first scans.
    const OLDEST: &str = r#"{"e":0.25,"phi":0.05,"l_over_d":10.0,"replica":1,"collapsed":false,"cpp_reached":50.0,"cpp_target":50.0}"#;

    #[test]
    fn a_line_without_the_newer_keys_reads_with_them_not_recorded() {
        let line = StoredLine::parse(OLDEST).unwrap();
        assert_eq!(
            (line.replica, line.plan.clone(), line.growth.clone()),
            (1, None, None)
        );
        assert_eq!(line.unstable(Mode::Vortex), None);
        assert_eq!((line.softness, line.scene.clone()), (None, None));
        assert_eq!((line.scan_seed, line.protocol.clone()), (None, None));
        // Its text is kept as read: merge and repair copy it unchanged.
        assert_eq!(line.text, OLDEST);
    }

    #[test]
    fn null_and_absent_stay_apart() {
        // tc off (null) is a value a plan compares; a dem key absent on an edmd line is not.
        let text = OLDEST.replace(
            '}',
            r#","scene":{"sample_every":10.0,"tc":null},"vortex":{"unstable":true}}"#,
        );
        let line = StoredLine::parse(&text).unwrap();
        assert_eq!(line.scene.as_ref().unwrap().tc, Some(None));
        assert_eq!(line.softness, None);
        assert_eq!(line.unstable(Mode::Vortex), Some(true));
        assert_eq!(line.unstable(Mode::Cluster), None);
    }

    #[test]
    fn plans_are_written_key_for_key_as_before() {
        // The order of the `json!` objects the scan wrote before these types (preserve_order).
        let bisect = Plan::Bisect {
            replicas: 2,
            lo: 10.0,
            hi: 24.0,
            tolerance: "1".into(),
            early_stop: false,
            modes: Some(vec![Mode::Cluster]),
        };
        assert_eq!(
            serde_json::to_string(&bisect).unwrap(),
            r#"{"kind":"bisect","replicas":2,"lo":10.0,"hi":24.0,"tolerance":"1","early_stop":false,"modes":["cluster"]}"#
        );
        let grid = Plan::Grid { replicas: 50 };
        assert_eq!(
            serde_json::to_string(&grid).unwrap(),
            r#"{"kind":"grid","replicas":50}"#
        );
        // A bisection line written before `--modes` reads without modes.
        let old: Plan = serde_json::from_str(
            r#"{"kind":"bisect","replicas":2,"lo":10.0,"hi":24.0,"tolerance":"5%","early_stop":true}"#,
        )
        .unwrap();
        assert!(matches!(old, Plan::Bisect { modes: None, .. }));
        assert_eq!(old.replicas(), 2);
    }
}
