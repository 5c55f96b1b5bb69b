//! Dense samples of R(1) and P(1) while a mode grows (issue 17, item 4), for the growth-rate fit
//! of [`crate::growth_fit`]: at e = 0.25 P(1) grows e-fold in a few cpp and saturates by about
//! 20 cpp, so the regular samples every 10 cpp leave one or two points in the exponential window.
//!
//! An own-cadence observer (no `timeseries.csv` columns, so the detector and its three
//! consecutive samples are untouched), called every [`DENSE_EVERY`] cpp. Shell 1 (6 modes, 3
//! amplitudes) is summed by [`crate::spectra::first_shell_modes`] (no phase tables, vector
//! lanes: about 95 instructions per particle, issue 25 item 2; up to [`AMPLITUDES_UNTIL_CPP`] by
//! [`crate::finite_k::fields::first_shell_fields`], the same sum with ε in its pass), and the
//! adaptive rule keeps the count small: it is computed
//! - every call while a field is *active*: its last value is more than [`WAKE_RISE`] above its
//!   floor (the cpp-0 value) in ln and it has not reached its first saturation
//!   ([`crate::growth_fit::first_saturation`]);
//! - otherwise only every [`QUIET_EVERY`] cpp (a stable replica costs a fifth of a dense one);
//!   the calls in between compute nothing, and say so ([`Observer::reads_state`]), so that the
//!   loop does not copy the engine's state for them.
//!
//! Since the fit's window starts at 30% of a rise of at least ln 20 ≈ 3 (0.9 above the floor),
//! waking at 0.5 above it puts the window inside the dense stretch. At the end it fits both
//! fields and returns them as `growth_dense` ({"vortex", "cluster", "samples", "every_cpp"});
//! the scan keeps a fit only for a mode the detector found unstable. Every computed sample goes
//! out too, as `growth_series` (the scan's pooled estimator fits them across replicas).
//!
//! The amplitudes (issue 26 item 3, [`Amplitudes`]): at **every** call up to
//! [`AMPLITUDES_UNTIL_CPP`], whatever the adaptive rule says, the complex ρ, ε, j∥ and j⊥ of
//! shell 1's three half-space wave vectors ([`crate::finite_k::fields::first_shell_fields`]), as
//! `growth_amplitudes`: what the scan's regression estimator ([`crate::scan::growth_regression`])
//! pairs at lags τ. Its CI is set by the number of τ = 1 cpp pairs, which the quiet stretches
//! would thin to about half where no field grows (VALIDATION.md "What limits the cluster rate's
//! CI"); a sample at a call costs an O(N) pass beside O(N) collisions per cpp (measured there).
//! The extra samples are **not** pushed into the series: `growth_dense` and `growth_series` keep
//! their meaning (the adaptive rule's samples), because the pooled estimator
//! ([`crate::scan::growth_pooled`]) interpolates the series onto its grid and places its window
//! on the mean curve, so samples at cpp 1–4 moved a pooled vortex rate (0.0436 → 0.0454 at
//! e = 0.25, φ = 0.10, L = 16 d). Reading the state at a sample perturbs no trajectory: the
//! calls lie at whole cpp, where a scan's edmd rescales (`rescale_every` = 1) and so
//! synchronises every particle anyway, so the read's own synchronisation
//! ([`crate::edmd::Edmd::write_state`]) leaves the rescale nothing to move (a run with the sampler
//! against one with no observer, bit for bit: tests/all/growth_sampling.rs).

use serde_json::{json, Value};

use super::{Observer, RunRecord, Sample};
use crate::finite_k::fields::{first_shell_fields, ModeField, ModeSet};
use crate::growth_fit::{first_saturation, fit, GrowthFit};
use crate::spectra::first_shell_modes;
use crate::state::ParticleState;

/// cpp between calls.
pub const DENSE_EVERY: f64 = 1.0;

/// cpp between computed samples while no field is active.
pub const QUIET_EVERY: f64 = 5.0;

/// Rise of ln X(1) above its floor that makes a field active.
pub const WAKE_RISE: f64 = 0.5;

/// The last cpp at which [`Amplitudes`] are recorded: the linear stretch the regression
/// estimator uses ends by the first saturation, 10–40 cpp at the sizes of interest, and a stable
/// box's decay is measured well inside 100 cpp; beyond it the amplitudes would only lengthen the
/// line (36 numbers per sample).
pub const AMPLITUDES_UNTIL_CPP: f64 = 100.0;

/// The complex amplitudes of shell 1's three half-space wave vectors (0,0,1), (0,1,0), (1,0,0)
/// at each computed sample up to [`AMPLITUDES_UNTIL_CPP`]: ρ(k), ε(k), j∥(k) and j⊥(k) (x, y, z)
/// of [`crate::finite_k::fields::first_shell_fields`] (velocities in units of the state's thermal speed), each
/// sample's numbers as (re, im) per wave vector, in f32.
#[derive(Debug, Default)]
struct Amplitudes {
    cpp: Vec<f64>,
    rho: Vec<Vec<f32>>,
    energy: Vec<Vec<f32>>,
    j_long: Vec<Vec<f32>>,
    j_perp: Vec<Vec<f32>>,
}

impl Amplitudes {
    /// Whether the sample at `cpp` is recorded (nothing past [`AMPLITUDES_UNTIL_CPP`]).
    fn wanted(cpp: f64) -> bool {
        cpp <= AMPLITUDES_UNTIL_CPP + 1e-9
    }

    /// Record the fields `f` of the sample at `cpp`.
    fn push(&mut self, cpp: f64, f: &[ModeField]) {
        let pairs = |z: &mut dyn Iterator<Item = rustfft::num_complex::Complex64>| {
            z.flat_map(|z| [z.re as f32, z.im as f32])
                .collect::<Vec<f32>>()
        };
        self.cpp.push(cpp);
        self.rho.push(pairs(&mut f.iter().map(|m| m.rho)));
        self.energy.push(pairs(&mut f.iter().map(|m| m.energy)));
        self.j_long.push(pairs(&mut f.iter().map(|m| m.j_long)));
        self.j_perp
            .push(pairs(&mut f.iter().flat_map(|m| m.j_perp.into_iter())));
    }

    /// The `growth_amplitudes` value.
    fn to_json(&self) -> Value {
        let modes = ModeSet::up_to(1).map(|s| s.modes).unwrap_or_default();
        json!({
            "cpp": self.cpp,
            "modes": modes,
            "rho": self.rho,
            "energy": self.energy,
            "j_long": self.j_long,
            "j_perp": self.j_perp,
        })
    }
}

/// One field's dense series.
#[derive(Debug, Default)]
struct Series {
    cpp: Vec<f64>,
    x: Vec<f64>,
    /// ln of each `x`, taken once as it is pushed (the rule asks at every call).
    ln_x: Vec<f64>,
    /// [`Series::active`] of the series as it stands, judged once per push: the rule asks at
    /// every call, and the saturation test reads the whole series.
    active: bool,
}

impl Series {
    fn push(&mut self, cpp: f64, x: f64) {
        self.cpp.push(cpp);
        self.x.push(x);
        self.ln_x.push(x.ln());
        self.active = self.judge_active();
    }

    /// Growing and not yet saturated.
    fn active(&self) -> bool {
        self.active
    }

    /// [`Series::active`] from the samples.
    fn judge_active(&self) -> bool {
        let (Some(&first), Some(&last)) = (self.ln_x.first(), self.ln_x.last()) else {
            return false;
        };
        last - first > WAKE_RISE && first_saturation(&self.cpp, &self.ln_x).is_none()
    }

    fn fit(&self) -> Option<GrowthFit> {
        fit(&self.cpp, &self.x)
    }
}

/// The dense sampler of R(1) (clusters) and P(1) (vortices).
#[derive(Debug, Default)]
pub struct GrowthSampler {
    cluster: Series,
    vortex: Series,
    last_computed: Option<f64>,
    amplitudes: Amplitudes,
}

impl GrowthSampler {
    /// Empty series.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the sample at `cpp` is computed (the module's adaptive rule).
    fn wanted(&self, cpp: f64) -> bool {
        match self.last_computed {
            None => true,
            Some(c) => {
                cpp - c >= QUIET_EVERY - 1e-9 || self.cluster.active() || self.vortex.active()
            }
        }
    }

    /// The fits of both fields and the sampling, as the `growth_dense` value.
    pub fn summary(&self) -> Value {
        let one = |s: &Series| s.fit().map_or(Value::Null, GrowthFit::to_json);
        json!({
            "vortex": one(&self.vortex),
            "cluster": one(&self.cluster),
            "samples": self.vortex.cpp.len(),
            "every_cpp": DENSE_EVERY,
        })
    }
}

impl GrowthSampler {
    /// Compute the sample at `sample.cpp`: with `series`, R(1) and P(1)/T into the series (the
    /// adaptive rule's samples); with `amplitudes`, shell 1's fields into [`Amplitudes`]. Where
    /// both are asked the series' shell-1 sum is the one the fields' pass takes.
    fn take(&mut self, sample: &Sample<'_>, series: bool, amplitudes: bool) -> Result<(), String> {
        // The temperature of the velocities the sums are taken from: P(1) is divided by it,
        // and the amplitudes' velocities are in units of its square root.
        let t_engine = sample.state.temperature();
        let shell1 = if amplitudes {
            let (shell1, fields) = first_shell_fields(sample.state, t_engine)?;
            self.amplitudes.push(sample.cpp, &fields);
            shell1
        } else if series {
            first_shell_modes(sample.state).map_err(|e| e.to_string())?
        } else {
            return Ok(());
        };
        if !series {
            return Ok(());
        }
        let sp = shell1.spectra();
        self.last_computed = Some(sample.cpp);
        // P(1) over the temperature of the velocities it was computed from: the velocity field
        // in units of the thermal speed (docs/theory.md's w = u/√T), whose growth the theory's s⊥
        // gives, free of the cooling between two rescalings.
        let p1 = if t_engine > 0.0 {
            sp.p[0] / t_engine
        } else {
            f64::NAN
        };
        self.cluster.push(sample.cpp, sp.r[0]);
        self.vortex.push(sample.cpp, p1);
        Ok(())
    }

    /// Every computed sample of both fields, as the `growth_series` value (issue 26 item 3: the
    /// pooled estimator of [`crate::scan::growth_pooled`] fits the replicas' series together, not
    /// each replica's own fit): `{"cpp": [...], "vortex": [P(1)/T, ...], "cluster": [R(1), ...]}`,
    /// the fields in f32 (7 digits, ample for ln X; a line stays a few kB).
    pub fn series(&self) -> Value {
        let f32s = |x: &[f64]| x.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        json!({
            "cpp": self.vortex.cpp,
            "vortex": f32s(&self.vortex.x),
            "cluster": f32s(&self.cluster.x),
        })
    }
}

impl Observer for GrowthSampler {
    fn name(&self) -> &str {
        "growth-sampling"
    }

    fn cadence(&self) -> Option<f64> {
        Some(DENSE_EVERY)
    }

    fn reads_state(&self, cpp: f64) -> bool {
        // A quiet call past the amplitudes' stretch computes nothing: the loop need not copy the
        // engine's state for it.
        self.wanted(cpp) || Amplitudes::wanted(cpp)
    }

    fn finish(
        &mut self,
        _state: &ParticleState,
        _record: &RunRecord,
    ) -> Result<Vec<(String, Value)>, String> {
        Ok(vec![
            ("growth_dense".into(), self.summary()),
            ("growth_series".into(), self.series()),
            ("growth_amplitudes".into(), self.amplitudes.to_json()),
        ])
    }

    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        if sample.state.n() > 0 {
            self.take(
                sample,
                self.wanted(sample.cpp),
                Amplitudes::wanted(sample.cpp),
            )?;
        }
        Ok(Vec::new())
    }
}
