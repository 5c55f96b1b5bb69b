//! The dense growth sampler (src/protocol/growth_sampling.rs; issue 26 item 3): the amplitudes
//! at every call up to AMPLITUDES_UNTIL_CPP leave the series to the adaptive rule, and reading
//! the state at its calls leaves an edmd run's trajectory bit for bit as it is without observers.
//! Fixed seeds; nothing statistical.

use granhcs_gpu::engine::edmd::run_edmd;
use granhcs_gpu::growth_fit::first_saturation;
use granhcs_gpu::protocol::growth_sampling::{
    GrowthSampler, AMPLITUDES_UNTIL_CPP, DENSE_EVERY, QUIET_EVERY, WAKE_RISE,
};
use granhcs_gpu::protocol::{Observer, RunRecord, Sample, Scene};
use granhcs_gpu::state::ParticleState;
use serde_json::Value;

/// A scan's scene (rescaled at every cpp, as every scan is) with regular samples at the start and
/// the end only, so that the sampler's calls are the only state reads between them.
fn scene(n: usize, cpp: f64, seed: u64) -> Scene {
    Scene {
        e: 0.25,
        phi: 0.1,
        n: Some(n),
        cpp,
        sample_every: cpp,
        seed,
        ..Scene::default()
    }
    .resolve()
    .unwrap()
}

fn run(scene: &Scene, observers: &mut [Box<dyn Observer>]) -> (RunRecord, ParticleState) {
    run_edmd(scene, None, observers, &mut |_| {}).unwrap()
}

/// An observer that reads the state at every call of its own cadence (a sum, so that the read
/// is used): a stand-in for any dense reader.
struct Reader {
    every: f64,
    /// Whether its calls read the state (else the loop only stops the engine there).
    reads: bool,
    sum: f64,
}

impl Observer for Reader {
    fn name(&self) -> &str {
        "reader"
    }
    fn cadence(&self) -> Option<f64> {
        Some(self.every)
    }
    fn reads_state(&self, _cpp: f64) -> bool {
        self.reads
    }
    fn sample(&mut self, sample: &Sample<'_>) -> Result<Vec<f64>, String> {
        if self.reads {
            self.sum += sample.state.positions.iter().map(|p| p.x).sum::<f64>();
        }
        Ok(Vec::new())
    }
}

/// Every number of two runs' ends, as bits.
fn bits(r: &RunRecord, s: &ParticleState) -> (Vec<u64>, Vec<[u64; 6]>) {
    let head = vec![
        r.collisions,
        r.melt_collisions,
        r.steps(),
        r.time.to_bits(),
        r.velocity_scale.to_bits(),
        r.ln_time.to_bits(),
        u64::from(r.collapsed),
    ];
    let particles = s
        .positions
        .iter()
        .zip(&s.velocities)
        .map(|(x, v)| {
            [
                x.x.to_bits(),
                x.y.to_bits(),
                x.z.to_bits(),
                v.x.to_bits(),
                v.y.to_bits(),
                v.z.to_bits(),
            ]
        })
        .collect();
    (head, particles)
}

#[test]
fn the_samplers_state_reads_leave_the_run_bit_for_bit_as_without_observers() {
    // The claim under test (VALIDATION.md, "What limits the cluster rate's CI"): a sample reads
    // the state through Edmd::write_state, which synchronises every particle (x += v·(now − t)),
    // so a read could change the rounding of every later position. At whole cpp it cannot: the
    // engine rescales there (rescale_every = 1) and the rescale synchronises at the same instant,
    // so the rescale finds every particle at now already and moves nothing. Compared: the final
    // state (every position and velocity), the collisions, events, time and rescale factor of a
    // run with the sampler (which reads at every cpp up to 100 since item 3's change) and of one
    // with no observer, over 150 cpp at e = 0.25 (past AMPLITUDES_UNTIL_CPP, so the quiet calls
    // past it are in too), two seeds.
    for seed in [3, 11] {
        let s = scene(600, 150.0, seed);
        let (r0, s0) = run(&s, &mut []);
        let mut dense: Vec<Box<dyn Observer>> = vec![Box::new(GrowthSampler::new())];
        let (r1, s1) = run(&s, &mut dense);
        assert!(r0.collisions > 40_000, "{}", r0.collisions);
        assert_eq!(bits(&r0, &s0), bits(&r1, &s1), "seed {seed}");
        // Any reader at whole cpp alike.
        let mut reader: Vec<Box<dyn Observer>> = vec![Box::new(Reader {
            every: DENSE_EVERY,
            reads: true,
            sum: 0.0,
        })];
        let (r2, s2) = run(&s, &mut reader);
        assert_eq!(bits(&r0, &s0), bits(&r2, &s2), "seed {seed}, reader");
    }
    // The sampler's calls are at whole cpp because its cadence is the scans' rescaling interval.
    assert_eq!(DENSE_EVERY, Scene::default().rescale_every);
}

#[test]
fn the_comparison_is_sensitive_a_read_between_two_rescalings_moves_the_trajectory() {
    // The control that shows the test above can fail: a reader at every 0.5 cpp synchronises
    // between two rescalings, which rounds x + v·(t₁ − t₀) + v·(t₂ − t₁) instead of
    // x + v·(t₂ − t₀); the last bits differ and the chaotic dynamics grows them. (Should edmd's
    // state read ever stop writing the synchronised positions back, this changes: then say so
    // here and in src/protocol/growth_sampling.rs, whose calls would then be free to lie between
    // rescalings.)
    let s = scene(600, 60.0, 3);
    let (r0, s0) = run(&s, &mut []);
    let half = |reads| -> (RunRecord, ParticleState) {
        let mut o: Vec<Box<dyn Observer>> = vec![Box::new(Reader {
            every: 0.5,
            reads,
            sum: 0.0,
        })];
        run(&s, &mut o)
    };
    // Stopping the engine there without a read leaves the trajectory as it is (every position,
    // velocity and collision); only the physical clock, summed once per stop (EdmdEngine's
    // count_time), rounds differently, within 1e-12 of it.
    let (r1, s1) = half(false);
    assert_eq!(bits(&r0, &s0).1, bits(&r1, &s1).1, "stops alone");
    assert_eq!((r0.collisions, r0.steps()), (r1.collisions, r1.steps()));
    assert!(
        (r1.time / r0.time - 1.0).abs() < 1e-12,
        "{} {}",
        r0.time,
        r1.time
    );
    // The read is what moves it.
    let (r2, s2) = half(true);
    assert_eq!(r0.collisions, r2.collisions, "the same stopping rule");
    assert_ne!(
        bits(&r0, &s0).1,
        bits(&r2, &s2).1,
        "reads between rescalings"
    );
}

/// The sampler's three outputs of a run.
fn outputs(scene: &Scene) -> (Value, Value, Value) {
    let mut obs: Vec<Box<dyn Observer>> = vec![Box::new(GrowthSampler::new())];
    let (record, state) = run(scene, &mut obs);
    let mut out = obs[0].finish(&state, &record).unwrap();
    let mut take = |k: &str| {
        let i = out.iter().position(|(n, _)| n == k).unwrap();
        out.remove(i).1
    };
    (
        take("growth_dense"),
        take("growth_series"),
        take("growth_amplitudes"),
    )
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn the_amplitudes_are_taken_at_every_call_and_the_series_keeps_the_adaptive_rule() {
    // Item 3's change: the amplitudes at every call up to AMPLITUDES_UNTIL_CPP, the series
    // (growth_series, growth_dense) only at the adaptive rule's samples. The rule (module
    // documentation), replayed on the series itself: after a sample the next one is a call later
    // (DENSE_EVERY) while either field is active — more than WAKE_RISE above its cpp-0 value in
    // ln, not yet at its first saturation — and QUIET_EVERY later otherwise. Two boxes: N = 400
    // at φ = 0.1 (L ≈ 12.8 d, below both thresholds: quiet stretches throughout) and N = 3 000
    // (L ≈ 21.9 d, vortex-unstable: a dense stretch), 150 cpp each.
    let mut quiet_seen = false;
    let mut dense_seen = false;
    for (n, seed) in [(400, 5), (3000, 7)] {
        let s = scene(n, 150.0, seed);
        let (dense, series, amps) = outputs(&s);
        let a_cpp = floats(&amps["cpp"]);
        let want: Vec<f64> = (0..=AMPLITUDES_UNTIL_CPP as usize)
            .map(|c| c as f64 * DENSE_EVERY)
            .collect();
        assert_eq!(a_cpp.len(), want.len(), "N = {n}: {a_cpp:?}");
        for (a, w) in a_cpp.iter().zip(&want) {
            // A sample lies at the first whole collision at or past its cpp: up to 2/N late.
            assert!(*a >= *w && a - w <= 2.0 / n as f64 + 1e-12, "{a} for {w}");
        }
        for k in ["rho", "energy", "j_long", "j_perp"] {
            assert_eq!(amps[k].as_array().unwrap().len(), a_cpp.len(), "{k}");
        }
        let c = floats(&series["cpp"]);
        let fields: Vec<Vec<f64>> = ["vortex", "cluster"]
            .iter()
            .map(|f| floats(&series[*f]).iter().map(|x| x.ln()).collect())
            .collect();
        assert_eq!(dense["samples"].as_u64().unwrap() as usize, c.len());
        assert!(c.len() < a_cpp.len() + 50, "the series is not every call");
        for i in 0..c.len() - 1 {
            let active = fields
                .iter()
                .any(|y| y[i] - y[0] > WAKE_RISE && first_saturation(&c[..=i], &y[..=i]).is_none());
            let gap = c[i + 1] - c[i];
            let expect = if active { DENSE_EVERY } else { QUIET_EVERY };
            assert!(
                (gap - expect).abs() < 0.01,
                "N = {n}: after cpp {} (active {active}) the next series sample is {gap} later",
                c[i]
            );
            quiet_seen |= !active;
            dense_seen |= active;
        }
    }
    assert!(
        quiet_seen && dense_seen,
        "both stretches of the rule were tested"
    );
}
