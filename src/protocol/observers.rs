//! The observers a scene can switch on: spectra with the instability detector, extended-XYZ
//! dumps, and the paper's pictures of the final state. Each sees only [`Sample`]s (copies of the
//! state); none touches the engine.

use std::path::PathBuf;

use serde_json::Value;

use super::mode_energy::{self, ModeEnergyRecorder};
use super::{Observer, RunRecord, Sample};
use crate::detector::Detectors;
use crate::dump::RunKeys;
use crate::spectra::{amplitudes, choose_method, spectra, Method};
use crate::state::ParticleState;

/// Shells written to `timeseries.csv` (R1…R4, P1…P4, docs/output-contract.md); the detector needs 3.
pub const SHELLS: usize = 4;

/// R and P spectra at every sample, fed to the two detectors (vortices from P, clusters from R),
/// and the energy in the lowest momentum modes ([`mode_energy`]).
///
/// P is computed from the rescaled velocities (T ≈ T0): every shell scales by the same factor
/// S², so the detector's ratios are those of the physical velocities. The mode energies reuse the
/// 4-shell direct sum's amplitudes where `Method::Auto` chose it (N below about 10⁵).
#[derive(Debug, Default)]
pub struct SpectraObserver {
    detectors: Detectors,
    energy: ModeEnergyRecorder,
}

impl SpectraObserver {
    /// Fresh detectors.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Observer for SpectraObserver {
    fn name(&self) -> &str {
        "spectra"
    }

    fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = (1..=SHELLS).map(|s| format!("R{s}")).collect();
        c.extend((1..=SHELLS).map(|s| format!("P{s}")));
        c.extend(mode_energy::columns());
        c
    }

    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        let computed;
        // The direct sum's amplitudes, where it is the method (`Method::Auto`'s choice), serve
        // the mode energies too (its shells 1–2 are the same bits as their own sum).
        let mut exact = None;
        let sp = match sample.spectra {
            Some(sp) => sp,
            None => {
                let method = choose_method(sample.state.n(), SHELLS);
                let amps = amplitudes(sample.state, SHELLS, method).map_err(|e| e.to_string())?;
                computed = amps.spectra();
                exact = (method == Method::Direct).then_some(amps);
                &computed
            }
        };
        self.detectors
            .push(sample.cpp, &sp.r, &sp.p)
            .map_err(|e| e.to_string())?;
        let mut row = sp.r.clone();
        row.extend(&sp.p);
        row.extend(self.energy.sample_from(sample, exact.as_ref()));
        Ok(row)
    }

    fn finish(
        &mut self,
        _state: &ParticleState,
        _record: &RunRecord,
    ) -> Result<Vec<(String, Value)>, String> {
        let to = |r| serde_json::to_value(r).map_err(|e| e.to_string());
        let (vortex, cluster) = self.detectors.results();
        let onset = [&vortex, &cluster]
            .iter()
            .filter(|r| r.unstable)
            .filter_map(|r| r.onset_cpp)
            .reduce(f64::min);
        Ok(vec![
            ("vortex".into(), to(vortex)?),
            ("cluster".into(), to(cluster)?),
            ("mode_energy".into(), self.energy.summary(onset)),
        ])
    }
}

/// Extended-XYZ dumps `DIR/dump-CPP.xyz` every `every` cpp (rescaled velocities, with the
/// physical time, the cpp, the rescaling factor and the run's parameters in the comment line,
/// [`crate::dump::run_keys`]); readable by `run --from` (which continues the run), ASE and OVITO.
#[derive(Debug)]
pub struct DumpObserver {
    dir: PathBuf,
    every: f64,
    run: RunKeys,
    written: Vec<PathBuf>,
}

impl DumpObserver {
    /// Dumps into `dir` every `every` cpp of the run `run` describes (its `velocity_scale` is
    /// filled in at each dump).
    pub fn new(dir: PathBuf, every: f64, run: RunKeys) -> Self {
        Self {
            dir,
            every,
            run,
            written: Vec::new(),
        }
    }
}

impl Observer for DumpObserver {
    fn name(&self) -> &str {
        "dump"
    }

    fn cadence(&self) -> Option<f64> {
        Some(self.every)
    }

    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        let path = self.dir.join(format!("dump-{:08.2}.xyz", sample.cpp));
        // The plain time and factor where they fit f64, their logarithms always (a restart
        // reads either, docs/output-contract.md "Dumps").
        let run = RunKeys {
            velocity_scale: super::scales::shown(sample.velocity_scale, sample.ln_velocity_scale),
            ln_velocity_scale: Some(sample.ln_velocity_scale),
            ln_time: sample.ln_time.is_finite().then_some(sample.ln_time),
            ..self.run.clone()
        };
        crate::dump::extxyz::write_file_with_run(
            &path,
            sample.state,
            super::scales::shown(sample.time, sample.ln_time),
            Some(sample.cpp),
            &run,
        )
        .map_err(|e| e.to_string())?;
        self.written.push(path);
        Ok(Vec::new())
    }

    fn finish(
        &mut self,
        _state: &ParticleState,
        _record: &RunRecord,
    ) -> Result<Vec<(String, Value)>, String> {
        Ok(vec![files_key("dumps", &self.written)])
    }
}

/// The paper's Figs. 1–2 of the final state (velocity field in L/5 cells, a slab of L/10, the R
/// and P spectra) as SVG and PNG in `dir`.
#[derive(Debug)]
pub struct PicturesObserver {
    dir: PathBuf,
}

impl PicturesObserver {
    /// Pictures into `dir`.
    pub fn new(dir: PathBuf) -> Self {
        Self { dir }
    }
}

impl Observer for PicturesObserver {
    fn name(&self) -> &str {
        "pictures"
    }

    fn cadence(&self) -> Option<f64> {
        // Only the final state is drawn.
        Some(f64::INFINITY)
    }

    fn sample(&mut self, _sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        Ok(Vec::new())
    }

    fn finish(
        &mut self,
        state: &ParticleState,
        _record: &RunRecord,
    ) -> Result<Vec<(String, Value)>, String> {
        let sp = spectra(state, SHELLS, Method::Auto).map_err(|e| e.to_string())?;
        let files =
            crate::pictures::write_all(&self.dir, state, &sp, true).map_err(|e| e.to_string())?;
        Ok(vec![files_key("pictures", &files)])
    }
}

/// An observer's summary key listing the files it wrote: `key` and their paths as strings.
fn files_key(key: &str, files: &[PathBuf]) -> (String, Value) {
    let paths = files.iter().map(|p| Value::from(p.display().to_string()));
    (key.into(), Value::Array(paths.collect()))
}
