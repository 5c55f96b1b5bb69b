//! The mode-energy measurement of [`crate::spectra::mode_energy`] at every spectra sample: its
//! `timeseries.csv` columns and its `mode_energy` summary for `result.json` and every
//! replicas.jsonl line (issue 17, item 1). The spectra observer holds one [`ModeEnergyRecorder`]
//! and hands it the detector's onsets at the end, so the summary averages the samples before
//! any instability.
//!
//! Columns (fractions of the total kinetic energy; `_eq`: as multiples of the equipartition
//! share; NaN where the sample carries no particles, as dem-gpu's samples between state
//! readbacks): `ke_t1`, `ke_t2`, `ke_t3` (transverse, |n|² = 1, 2, 3), `ke_l1`, `ke_l2`, `ke_l3`
//! (longitudinal), `ke_t1_eq` … `ke_l3_eq`, and `temperature_thermal` (physical units).
//!
//! Summary window: the samples after cpp 0 (the elastic melt's state, not yet cooling) and
//! before the first excited sample of the earliest unstable mode (two samples before the
//! detector's onset); the whole run (after cpp 0) for a replica stable in both modes.

use serde_json::{json, Value};

use super::Sample;
use crate::spectra::mode_energy::{mode_energy, mode_energy_from_amplitudes, SQUARED_SHELLS};
use crate::spectra::ModeAmplitudes;

/// The column names, in order.
pub fn columns() -> Vec<String> {
    let mut c = Vec::new();
    for suffix in ["", "_eq"] {
        for part in ["t", "l"] {
            for q in SQUARED_SHELLS {
                c.push(format!("ke_{part}{q}{suffix}"));
            }
        }
    }
    c.push("temperature_thermal".into());
    c
}

/// The per-sample values and the summary of one run.
#[derive(Debug, Default)]
pub struct ModeEnergyRecorder {
    /// (cpp, the 12 fractions and multiples, T_thermal/T) per measured sample.
    samples: Vec<(f64, [f64; 12], f64)>,
}

impl ModeEnergyRecorder {
    /// The row of one sample (one value per [`columns`]).
    pub fn sample(&mut self, sample: &Sample<'_>) -> Vec<f64> {
        self.sample_from(sample, None)
    }

    /// [`Self::sample`], from the direct-sum amplitudes (at least 2 shells) of the sample's
    /// state where the caller has them (the spectra observer's), so they are not summed again.
    pub fn sample_from(&mut self, sample: &Sample<'_>, amps: Option<&ModeAmplitudes>) -> Vec<f64> {
        let m = match amps {
            Some(a) => mode_energy_from_amplitudes(sample.state, a),
            None => mode_energy(sample.state),
        };
        let Some(m) = m else {
            return vec![f64::NAN; 13];
        };
        let mut v = [0.0; 12];
        let parts = [
            m.transverse_fraction(),
            m.longitudinal_fraction(),
            m.transverse_equipartition(),
            m.longitudinal_equipartition(),
        ];
        for (i, p) in parts.iter().enumerate() {
            v[3 * i..3 * i + 3].copy_from_slice(p);
        }
        let ratio = m.thermal_ratio();
        self.samples.push((sample.cpp, v, ratio));
        let mut row = v.to_vec();
        // NaN, not the 0 it underflows to, where the physical temperature has left f64's range.
        let thermal = sample.temperature * ratio;
        row.push(if thermal.is_normal() {
            thermal
        } else {
            f64::NAN
        });
        row
    }

    /// The `mode_energy` summary: the means over the samples after cpp 0 and before the
    /// instability: the detector's `onset` (the earliest of the unstable modes) is its third
    /// consecutive excited sample, so the two samples before it are left out too. `None`: stable,
    /// every sample after cpp 0.
    pub fn summary(&self, onset: Option<f64>) -> Value {
        let until = match onset {
            None => f64::INFINITY,
            Some(c) => {
                let at = self.samples.iter().position(|s| s.0 >= c).unwrap_or(0);
                at.checked_sub(2).map_or(0.0, |i| self.samples[i].0)
            }
        };
        let used: Vec<&(f64, [f64; 12], f64)> = self
            .samples
            .iter()
            .filter(|s| s.0 > 0.0 && s.0 < until)
            .collect();
        let k = used.len();
        let mean = |i: usize| -> Value {
            if k == 0 {
                Value::Null
            } else {
                json!(used.iter().map(|s| s.1[i]).sum::<f64>() / k as f64)
            }
        };
        let triple = |from: usize| Value::Array((from..from + 3).map(mean).collect());
        json!({
            "squared_shells": SQUARED_SHELLS,
            "from_cpp": used.first().map(|s| s.0),
            "to_cpp": used.last().map(|s| s.0),
            "samples": k,
            "until_onset": onset,
            "transverse_fraction": triple(0),
            "longitudinal_fraction": triple(3),
            "transverse_equipartition": triple(6),
            "longitudinal_equipartition": triple(9),
            "thermal_temperature_ratio": if k == 0 { Value::Null } else {
                json!(used.iter().map(|s| s.2).sum::<f64>() / k as f64)
            },
        })
    }
}
