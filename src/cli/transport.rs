//! `granhcs-gpu transport`: transport at finite k measured from the particles (issue 26;
//! docs/finite-k.md). Parses its flags into `engine::transport::TransportOptions`, calls
//! `engine::transport::measure` (or, with `--thresholds DIR`, `engine::transport::thresholds`)
//! and prints one line per |n|² group (or the thresholds' JSON).

use std::path::PathBuf;

use super::outln;
use crate::engine::transport::{measure, thresholds, TransportOptions};
use crate::finite_k::analysis::Estimate;
use crate::theory::{evaluate, Sonine};

/// Options of `transport`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct TransportArgs {
    /// Normal restitution coefficient e in (0, 1]: 1 is the elastic equilibrium gas, below 1
    /// the rescaled cooling state of the paper's protocol.
    #[arg(long, default_value_t = 1.0)]
    pub e: f64,
    /// Solids fraction φ in (0, 0.494).
    #[arg(long, default_value_t = 0.05)]
    pub phi: f64,
    /// Box side L/d (N is rounded from it, L recomputed so that φ is exact) [default: 20].
    #[arg(long, conflicts_with = "n")]
    pub l_over_d: Option<f64>,
    /// Number of spheres (instead of --l-over-d).
    #[arg(long)]
    pub n: Option<usize>,
    /// Independent replicas (seeds SEED, SEED+1, …); the 95% intervals are jackknife intervals
    /// over them, so at least 2.
    #[arg(long, default_value_t = 8)]
    pub replicas: usize,
    /// Seed of the first replica.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Collisions per particle of each replica after the melt.
    #[arg(long, default_value_t = 2000.0)]
    pub cpp: f64,
    /// Elastic melt before the run, in cpp.
    #[arg(long, default_value_t = 10.0)]
    pub melt_cpp: f64,
    /// The first cpp correlated (before it the gas settles: its long-wave structure, and the
    /// HCS where e < 1).
    #[arg(long, default_value_t = 50.0)]
    pub from_cpp: f64,
    /// cpp between the samples of the currents (the lag unit).
    #[arg(long, default_value_t = 0.25)]
    pub sample_dt: f64,
    /// The longest lag correlated, in cpp.
    #[arg(long, default_value_t = 20.0)]
    pub max_lag: f64,
    /// Measure |n|² = 1..=K (|n|² = 1, 2, 3 hold 3, 6, 4 ±k pairs).
    #[arg(long, default_value_t = 3)]
    pub k2_max: i64,
    /// The exponential and matrix fits start at this lag (cpp).
    #[arg(long, default_value_t = 1.0)]
    pub fit_from: f64,
    /// … and end before the first lag where C(t)/C(0) (or the mode's eigenvalue) is at or below
    /// this.
    #[arg(long, default_value_t = 0.15)]
    pub fit_floor: f64,
    /// The integral estimator integrates until C⊥(t)/C⊥(0) first falls to this, and adds an
    /// exponential tail.
    #[arg(long, default_value_t = 0.05)]
    pub integral_floor: f64,
    /// Also split the shear decay into its streaming (kinetic) and collisional parts
    /// (docs/finite-k.md §3.5): edmd sums each collision's impulse transfer at the measured
    /// wave vectors (the trajectories are the same bits) and the kinetic stress is taken at each
    /// sample; adds `flux_split` to every group of transport.json.
    #[arg(long)]
    pub flux_split: bool,
    /// Output folder for transport.json and correlations.csv (nothing is written without it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace --out whole when it holds another transport's or command's results (refused
    /// otherwise).
    #[arg(long)]
    pub force: bool,
    /// Measure nothing: read every transport.json-like `*.json` in DIR (one per box, the cooling
    /// state), group them by (e, φ) and print the self-consistent thresholds with the boxes'
    /// cooling rate and with their k-dependent η* and κ*C_p − μ* (docs/finite-k.md §5) as JSON.
    /// Alone: every other option belongs to a measurement.
    #[arg(long, exclusive = true, value_name = "DIR")]
    pub thresholds: Option<PathBuf>,
}

impl TransportArgs {
    /// The typed options of the measurement.
    pub fn options(&self) -> TransportOptions {
        TransportOptions {
            e: self.e,
            phi: self.phi,
            l_over_d: self.l_over_d,
            n: self.n,
            replicas: self.replicas,
            seed: self.seed,
            cpp: self.cpp,
            melt_cpp: self.melt_cpp,
            from_cpp: self.from_cpp,
            sample_dt: self.sample_dt,
            max_lag: self.max_lag,
            k2_max: self.k2_max,
            fit_from: self.fit_from,
            fit_floor: self.fit_floor,
            integral_floor: self.integral_floor,
            flux_split: self.flux_split,
            out: self.out.clone(),
            force: self.force,
        }
    }
}

/// Run `transport`: measure, then print one line per |n|² group (or, with `--thresholds`, the
/// thresholds of kept boxes).
pub fn run(args: TransportArgs) -> anyhow::Result<()> {
    if let Some(dir) = &args.thresholds {
        outln!("{}", serde_json::to_string_pretty(&thresholds(dir)?)?);
        return Ok(());
    }
    let outcome = measure(&args.options(), &mut |line| eprintln!("{line}"))?;
    let enskog = evaluate(outcome.scene.e, outcome.scene.phi, Sonine::Standard).hydro();
    outln!(
        "k2  k*d     nu(k) [95%]                 nu_integral   nu_Enskog  heat D(k)  sound c(k)"
    );
    for (g, v) in outcome
        .analysis
        .groups
        .iter()
        .zip(outcome.json["groups"].as_array().into_iter().flatten())
    {
        let ci = &v["nu"]["ci95"];
        let show = |e: &Option<Estimate>| e.map_or("-".to_string(), |e| format!("{:.4}", e.value));
        outln!(
            "{:<3} {:.4}  {} [{}, {}]  {}  {:.4}  {}  {}",
            g.k2,
            g.k,
            show(&g.nu),
            ci[0].as_f64().map_or("-".into(), |x| format!("{x:.4}")),
            ci[1].as_f64().map_or("-".into(), |x| format!("{x:.4}")),
            show(&g.nu_integral),
            enskog.eta / enskog.n,
            show(&g.heat_diffusivity),
            show(&g.sound_speed),
        );
    }
    if let Some(out) = &args.out {
        super::wrote::say_wrote(&[out.join("transport.json"), out.join("correlations.csv")]);
    }
    Ok(())
}
