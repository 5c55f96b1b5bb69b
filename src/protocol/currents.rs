//! The observer of transport at finite k (docs/finite-k.md): at its own cadence (every Δ cpp,
//! finer than the regular samples) it takes the mode densities of the state ([`fields`]) into a
//! [`Correlator`], and keeps the clock the rates are converted with: the rescaled time
//! τ = ∫√(T/T0) dt (the time of the rescaled state, which is the physical time in an elastic
//! gas) and ln T, whose slope against cpp is the cooling rate. Samples before `from_cpp` (the
//! gas settling into its equilibrium or its HCS) are left out.
//!
//! Every [`CONTACT_EVERY`] cpp it also takes the contact value g(d⁺) of the pair correlation
//! (`pair_correlation`, the line through the bins within 0.1 d of contact), whose mean the
//! analysis sets beside Carnahan–Starling's χ: the Enskog theory's collision frequency, cooling
//! rate and collisional transport are all ∝ χ (issue 26 item 5, candidate (d)).
//!
//! With the flux split on ([`CurrentsObserver::with_flux_split`]; docs/finite-k.md §3.5) it asks
//! the engine for the collisional change of the currents between its samples
//! ([`Observer::impulse_modes`]) and takes the kinetic-stress rate at each, so the correlator
//! splits the shear decay into its streaming and collisional parts (`finite_k::flux`).
//!
//! What it measured is handed at the run's end ([`Observer::finish`]) to a [`Sink`] the caller
//! holds, so the command reads the correlations back without downcasting the observer.

use std::sync::{Arc, Mutex};

use super::{Observer, Sample};
use crate::finite_k::analysis::{Clock, ReplicaRun};
use crate::finite_k::correlator::Correlator;
use crate::finite_k::fields::{fields, kinetic_stress_rate, transverse, ModeSet};

/// cpp between the states whose g(d⁺) is taken: 800 states over a 4000-cpp run, each a
/// histogram of every pair within 1.2 d (O(N) with the cell list), a few per cent of the fields'
/// cost.
pub const CONTACT_EVERY: f64 = 5.0;

/// g(r) is histogrammed on [0, `CONTACT_RANGE`] in bins of 0.02 d (as tests/all/pair_correlation.rs
/// validates the contact line), and the line is fitted over (1, 1.1] d.
const CONTACT_RANGE: f64 = 1.2;

/// What the observer has measured so far, readable by whoever made it.
pub type Sink = Arc<Mutex<Option<ReplicaRun>>>;

/// The currents observer of one replica.
pub struct CurrentsObserver {
    set: ModeSet,
    every: f64,
    lags: usize,
    from_cpp: f64,
    correlator: Option<Correlator>,
    /// (cpp, τ, ln T) of the samples taken.
    clock: Vec<(f64, f64, f64)>,
    /// (ln of the physical time, ln T) of the previous sample, for the step of τ.
    last: Option<(f64, f64)>,
    tau: f64,
    /// The next cpp at which g(d⁺) is taken, and the sum and count of those taken.
    next_contact: f64,
    contact: (f64, u64),
    sink: Sink,
    /// Whether the flux split is taken.
    flux: bool,
}

impl CurrentsObserver {
    /// Sample the modes `set` every `every` cpp from `from_cpp` on, correlating lags
    /// 0..=`lags`; the results go to `sink`.
    pub fn new(set: ModeSet, every: f64, lags: usize, from_cpp: f64, sink: Sink) -> Self {
        Self {
            set,
            every,
            lags,
            from_cpp,
            correlator: None,
            clock: Vec::new(),
            last: None,
            tau: 0.0,
            next_contact: from_cpp,
            contact: (0.0, 0),
            sink,
            flux: false,
        }
    }

    /// Also split the shear decay into its streaming and collisional parts (the engine must
    /// give the collisions' impulses: edmd).
    pub fn with_flux_split(mut self) -> Self {
        self.flux = true;
        self
    }

    /// The clock of the samples so far: ω = Δcpp/Δτ and the least-squares cooling rate.
    fn measured_clock(&self) -> Option<Clock> {
        let (first, last) = (self.clock.first()?, self.clock.last()?);
        let omega = (last.0 - first.0) / (last.1 - first.1);
        let cpp: Vec<f64> = self.clock.iter().map(|c| c.0).collect();
        let ln_t: Vec<f64> = self.clock.iter().map(|c| c.2).collect();
        let (slope, _) = crate::growth_fit::slope(&cpp, &ln_t)?;
        let (sum, count) = self.contact;
        omega.is_finite().then_some(Clock {
            omega,
            cooling_rate: -slope,
            contact: (count > 0).then(|| sum / count as f64),
        })
    }
}

impl Observer for CurrentsObserver {
    fn name(&self) -> &str {
        "currents"
    }

    fn cadence(&self) -> Option<f64> {
        Some(self.every)
    }

    fn impulse_modes(&self) -> Option<Vec<[i64; 3]>> {
        self.flux
            .then(|| self.set.modes.iter().map(|m| m.map(i64::from)).collect())
    }

    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        // τ advances by √T dt, with T the geometric mean of the step's ends (exact for the
        // exponential cooling between two samples up to O((ζΔt)²)). Written in logarithms: a
        // cooling run's T leaves f64's range (the product of two such T underflowed to 0 past
        // ln T ≈ −354, and stopped τ), and so, later, does its physical time.
        if let Some((ln_t0, ln_temp0)) = self.last {
            let ln_t1 = sample.ln_time;
            if ln_t1.is_finite() {
                let step = -(ln_t0 - ln_t1).exp_m1(); // (t1 − t0)/t1, t0 = 0 included
                self.tau += (ln_t1 + 0.25 * (ln_temp0 + sample.ln_temperature)).exp() * step;
            }
        }
        self.last = Some((sample.ln_time, sample.ln_temperature));
        if sample.cpp + 1e-9 < self.from_cpp {
            return Ok(Vec::new());
        }
        let flux = if self.flux {
            let sums = sample
                .impulse_transfer
                .as_ref()
                .ok_or("the engine gave no collision impulses for the flux split")?;
            let c = sample.state.temperature().sqrt();
            Some(crate::finite_k::flux::FluxSample {
                collisional: self
                    .set
                    .modes
                    .iter()
                    .zip(sums)
                    .map(|(&m, s)| transverse(m, s.map(|z| z / c)))
                    .collect(),
                stress: kinetic_stress_rate(sample.state, &self.set)?,
                ln_temperature: sample.ln_temperature,
                tau: self.tau,
            })
        } else {
            None
        };
        if sample.cpp + 1e-9 >= self.next_contact && sample.state.box_length >= 2.0 * CONTACT_RANGE
        {
            self.next_contact += CONTACT_EVERY;
            let g = crate::pair_correlation::pair_correlation(
                sample.state,
                CONTACT_RANGE,
                (CONTACT_RANGE / 0.02).round() as usize,
            )
            .map_err(|e| e.to_string())?;
            if let Some(c) = g.contact_value(0.1) {
                self.contact.0 += c;
                self.contact.1 += 1;
            }
        }
        let now = fields(sample.state, &self.set)?;
        let correlator = self
            .correlator
            .get_or_insert_with(|| Correlator::new(self.set.clone(), sample.state.n(), self.lags));
        correlator.push_with_flux(now, flux);
        self.clock
            .push((sample.cpp, self.tau, sample.ln_temperature));
        Ok(Vec::new())
    }

    fn finish(
        &mut self,
        _state: &crate::state::ParticleState,
        _record: &super::RunRecord,
    ) -> Result<Vec<(String, serde_json::Value)>, String> {
        let (Some(c), Some(clock)) = (&self.correlator, self.measured_clock()) else {
            return Err(format!(
                "no samples after cpp {} to correlate: the run ended before it",
                self.from_cpp
            ));
        };
        let samples = c.samples();
        *self.sink.lock().map_err(|e| e.to_string())? = Some(ReplicaRun {
            correlations: c.correlations(),
            clock,
        });
        Ok(vec![("currents_samples".to_string(), samples.into())])
    }
}
