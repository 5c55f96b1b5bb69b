//! The driver of `granhcs-gpu transport` (issue 26; docs/finite-k.md): independent edmd replicas
//! of one scene, elastic (e = 1) or in the rescaled cooling state, each observed by
//! `protocol::currents`; the shear, heat and sound rates at |n|² = 1..=K of the box with
//! jackknife 95% intervals over the replicas (`finite_k::analysis`), the theory beside them, and
//! `transport.json` and `correlations.csv` rewritten and appended as each replica ends, so a run
//! cut short leaves what it had; and [`thresholds`], the self-consistent thresholds of kept
//! boxes. Here, in the engine layer, because it starts engines (`run_replicas`, the one
//! admission); `finite_k` below it only fits (ARCHITECTURE.md).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use serde_json::{json, Map, Value};

use crate::engine::{admission, run_replicas, EngineOptions, EngineSpec};
use crate::error::InputError;
use crate::finite_k::analysis::{
    analyse, Analysis, ConvectiveResult, Estimate, FluxResult, GroupResult, HalfResult, ReplicaRun,
    Settings,
};
use crate::finite_k::correlator::LONGITUDINAL;
use crate::finite_k::estimators::Window;
use crate::finite_k::fields::ModeSet;
use crate::finite_k::flux::PART_NAMES;
use crate::protocol::currents::{CurrentsObserver, Sink};
use crate::protocol::engine::EngineKind;
use crate::protocol::{Observer, Scene};
use crate::theory::measured_transport::{
    evaluate_measured_transport, heat_combination, heat_eigenvalue, thresholds_with_measured,
    BoxTransport, MeasuredInputs, Threshold,
};
use crate::theory::{evaluate, measured::ZetaScope, Sonine};

/// What `transport` measures: the typed options of the command (`cli::transport` fills them
/// from its flags; a binding would fill them the same way). The errors name the flags.
#[derive(Debug, Clone, PartialEq)]
pub struct TransportOptions {
    /// Normal restitution coefficient e in (0, 1]: 1 is the elastic equilibrium gas, below 1
    /// the rescaled cooling state of the paper's protocol.
    pub e: f64,
    /// Solids fraction φ in (0, 0.494).
    pub phi: f64,
    /// Box side L/d (N is rounded from it, L recomputed so that φ is exact) [default: 20].
    pub l_over_d: Option<f64>,
    /// Number of spheres (instead of --l-over-d).
    pub n: Option<usize>,
    /// Independent replicas (seeds SEED, SEED+1, …); the 95% intervals are jackknife intervals
    /// over them, so at least 2.
    pub replicas: usize,
    /// Seed of the first replica.
    pub seed: u64,
    /// Collisions per particle of each replica after the melt.
    pub cpp: f64,
    /// Elastic melt before the run, in cpp.
    pub melt_cpp: f64,
    /// The first cpp correlated (before it the gas settles: its long-wave structure, and the
    /// HCS where e < 1).
    pub from_cpp: f64,
    /// cpp between the samples of the currents (the lag unit).
    pub sample_dt: f64,
    /// The longest lag correlated, in cpp.
    pub max_lag: f64,
    /// Measure |n|² = 1..=K (|n|² = 1, 2, 3 hold 3, 6, 4 ±k pairs).
    pub k2_max: i64,
    /// The exponential and matrix fits start at this lag (cpp).
    pub fit_from: f64,
    /// … and end before the first lag where C(t)/C(0) (or the mode's eigenvalue) is at or below
    /// this.
    pub fit_floor: f64,
    /// The integral estimator integrates until C⊥(t)/C⊥(0) first falls to this, and adds an
    /// exponential tail.
    pub integral_floor: f64,
    /// Also split the shear decay into its streaming and collisional parts (docs/finite-k.md
    /// §3.5): edmd sums the collisions' impulse transfer at the measured wave vectors and the
    /// observer takes the kinetic stress at each sample (the dynamics are the same bits).
    pub flux_split: bool,
    /// Output folder for transport.json and correlations.csv (nothing is written without it).
    pub out: Option<PathBuf>,
    /// Replace --out whole when it holds another transport's or command's results (refused
    /// otherwise).
    pub force: bool,
}

/// Refuse what cannot be measured, naming the option, before any work.
fn check(opts: &TransportOptions) -> Result<(ModeSet, Scene, usize), InputError> {
    let scene = Scene {
        e: opts.e,
        phi: opts.phi,
        n: opts.n,
        l_over_d: opts.l_over_d.or(opts.n.is_none().then_some(20.0)),
        cpp: opts.cpp,
        sample_every: opts.cpp,
        melt_cpp: opts.melt_cpp,
        seed: opts.seed,
        spectra: false,
        ..Scene::default()
    }
    .resolve()?;
    if opts.replicas < 2 {
        return Err(InputError::new(
            "--replicas",
            format!(
                "{}: the intervals are jackknife intervals over replicas, so at least 2 are needed",
                opts.replicas
            ),
        ));
    }
    opts.seed
        .checked_add(opts.replicas as u64 - 1)
        .ok_or_else(|| {
            InputError::new(
                "--seed",
                "SEED + replicas passes 2^64 - 1: use a smaller --seed",
            )
        })?;
    let set = ModeSet::up_to(opts.k2_max).map_err(|m| InputError::new("--k2-max", m))?;
    let one_collision = 2.0 / scene.particles() as f64;
    if !(opts.sample_dt.is_finite() && opts.sample_dt >= one_collision) {
        return Err(InputError::new(
            "--sample-dt",
            format!(
                "{} cpp: must be at least one collision, 2/N = {one_collision:.3e} cpp",
                opts.sample_dt
            ),
        ));
    }
    let lags = opts.max_lag / opts.sample_dt;
    if !(lags.is_finite() && (4.0..=100_000.0).contains(&lags)) {
        return Err(InputError::new(
            "--max-lag",
            format!(
                "{} cpp is {lags:.0} samples of --sample-dt {}: give 4 to 100000 samples",
                opts.max_lag, opts.sample_dt
            ),
        ));
    }
    if !(opts.from_cpp.is_finite() && opts.from_cpp >= 0.0) {
        return Err(InputError::new("--from-cpp", "must be zero or positive"));
    }
    // Every lag needs many origins: the run after --from-cpp is at least ten longest lags.
    if opts.cpp - opts.from_cpp < 10.0 * opts.max_lag {
        return Err(InputError::new(
            "--cpp",
            format!(
                "{} cpp leaves {} cpp after --from-cpp {}, under ten times --max-lag {}: give --cpp {} or more",
                opts.cpp,
                opts.cpp - opts.from_cpp,
                opts.from_cpp,
                opts.max_lag,
                opts.from_cpp + 10.0 * opts.max_lag
            ),
        ));
    }
    if !(opts.fit_from.is_finite() && opts.fit_from >= 0.0 && opts.fit_from < opts.max_lag) {
        return Err(InputError::new(
            "--fit-from",
            format!("must be in [0, --max-lag {}) cpp", opts.max_lag),
        ));
    }
    for (name, v) in [
        ("--fit-floor", opts.fit_floor),
        ("--integral-floor", opts.integral_floor),
    ] {
        if !(v > 0.0 && v < 1.0) {
            return Err(InputError::new(name, format!("{v}: must be in (0, 1)")));
        }
    }
    if let Some(out) = &opts.out {
        // Whose folder it is, and whether it may be written, is the folder guard's to say, at
        // the claim before the first replica ([`measure`]); only a file in the way is checked here.
        crate::folder::check_not_a_file("--out", out)?;
    }
    Ok((set, scene, lags.round() as usize))
}

/// What `transport` measured: the settings, the replicas' runs, and the analysis of them.
pub struct Outcome {
    /// The resolved scene (of the first replica).
    pub scene: Scene,
    /// The fit settings.
    pub settings: Settings,
    /// Each finished replica's correlations and clock.
    pub runs: Vec<ReplicaRun>,
    /// The analysis of all of them.
    pub analysis: Analysis,
    /// The result file's object.
    pub json: Value,
}

/// `transport` without printing: the checks, the admission, the replicas, the files (with
/// `--out`) and the result. `say` is handed the prose: the work and its cost once admitted, then
/// a line as each replica ends. The 95% intervals use [`crate::stats::student_t95`].
pub fn measure(opts: &TransportOptions, say: &mut dyn FnMut(&str)) -> anyhow::Result<Outcome> {
    let (set, scene, lags) = check(opts)?;
    let n = scene.particles();
    let box_length = crate::state::box_length_for(n, scene.phi);
    // With the flux split, the streaming part is split further at every cutoff |n|² ≤ C of the
    // measured shells: the resolved modes' convective stress and the thermal rest (§3.6).
    let set = if opts.flux_split {
        let cutoffs = set.k2.clone();
        set.with_convective(box_length, &cutoffs)
            .map_err(|m| InputError::new("--k2-max", m))?
    } else {
        set
    };
    let admitted = admission::admit(
        &admission::Request {
            options: &EngineOptions::default(),
            works: vec![admission::Work {
                kind: EngineKind::Edmd,
                n,
                box_length,
                engine_cpp: scene.cpp + scene.melt_cpp,
                melt_cpp: scene.melt_cpp,
                runs: opts.replicas,
                placed: scene.phi <= crate::state::PHI_RANDOM_PLACEMENT_MAX,
            }],
            at_once: 1,
            held: None,
            size_option: if opts.n.is_some() {
                "--n"
            } else {
                "--l-over-d"
            },
            cpp_option: "--cpp",
            no_time_limit: false,
        },
        crate::machine::mem_available_bytes(),
    )?;
    let settings = Settings {
        dt: opts.sample_dt,
        window: Window {
            from: opts.fit_from,
            floor: opts.fit_floor,
        },
        integral_floor: opts.integral_floor,
    };
    // The one folder guard: created, locked for this process, refused (naming --out and what
    // would be lost) when it holds any command's results, an earlier transport's included,
    // unless --force, which replaces it whole.
    let claim = match &opts.out {
        Some(out) => {
            let replace = if opts.force {
                crate::folder::Replace::Force
            } else {
                crate::folder::Replace::Refuse
            };
            let claim =
                crate::folder::claim(out, crate::folder::Kind::Transport, "--out", replace)?;
            if let Some(note) = claim.note() {
                say(&note);
            }
            Some(claim)
        }
        None => None,
    };
    // The prose after the claim, so that a refused folder is the only line said.
    say(&format!(
        "transport: edmd, e = {}, phi = {}, N = {n}, L/d = {box_length:.3}, {} replicas of {} cpp (correlated from cpp {}, every {} cpp, lags to {} cpp), |n|^2 = 1..={}",
        scene.e, scene.phi, opts.replicas, opts.cpp, opts.from_cpp, opts.sample_dt, opts.max_lag, opts.k2_max
    ));
    say(&admitted.note);
    let files = match &opts.out {
        Some(out) => {
            let csv = out.join("correlations.csv");
            let mut f = std::fs::File::create(&csv)
                .with_context(|| format!("creating {}", csv.display()))?;
            f.write_all(csv_header().as_bytes())?;
            Some((out.join("transport.json"), csv, f))
        }
        None => None,
    };
    let mut files = files;
    let scenes: Vec<Scene> = (0..opts.replicas)
        .map(|r| Scene {
            seed: scene.seed + r as u64,
            ..scene.clone()
        })
        .collect();
    let sinks: Vec<Sink> = (0..opts.replicas).map(|_| Sink::default()).collect();
    let clock = std::time::Instant::now();
    let mut runs: Vec<ReplicaRun> = Vec::new();
    let mut last: Option<(Analysis, Value)> = None;
    run_replicas(
        &EngineSpec::Edmd,
        &scenes,
        None,
        &mut |r| -> Vec<Box<dyn Observer>> {
            let o = CurrentsObserver::new(
                set.clone(),
                opts.sample_dt,
                lags,
                opts.from_cpp,
                sinks[r].clone(),
            );
            vec![Box::new(if opts.flux_split {
                o.with_flux_split()
            } else {
                o
            })]
        },
        &mut |_| {},
        |r, mut finished| -> anyhow::Result<()> {
            // The observers' finish hands the correlations to the sink.
            finished.result(None)?;
            let run = sinks[r]
                .lock()
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .take()
                .context("the currents observer measured nothing")?;
            if let Some((json_path, csv_path, csv)) = &mut files {
                csv.write_all(csv_rows(&r.to_string(), &run, settings.dt).as_bytes())
                    .and_then(|()| csv.flush())
                    .with_context(|| format!("writing {}", csv_path.display()))?;
                runs.push(run);
                if runs.len() >= 2 {
                    let a = analyse(&runs, &settings, box_length, (scene.e, scene.phi))
                        .context("the replicas measured different modes")?;
                    let value =
                        result_json(opts, &scene, &a, runs.len(), clock.elapsed().as_secs_f64());
                    crate::atomic::write(
                        json_path,
                        serde_json::to_string_pretty(&value)?.as_bytes(),
                    )
                    .with_context(|| format!("writing {}", json_path.display()))?;
                    last = Some((a, value));
                }
            } else {
                runs.push(run);
            }
            say(&format!("replica {} of {} done", r + 1, opts.replicas));
            Ok(())
        },
    )?;
    let (analysis, json) = match last {
        Some(l) => l,
        None => {
            let a = analyse(&runs, &settings, box_length, (scene.e, scene.phi))
                .context("no replica finished")?;
            let v = result_json(opts, &scene, &a, runs.len(), clock.elapsed().as_secs_f64());
            (a, v)
        }
    };
    if let Some((_, csv_path, csv)) = &mut files {
        // The replicas' mean, as the fits saw it.
        let mean = crate::finite_k::correlator::Correlations::mean(
            &runs
                .iter()
                .map(|r| r.correlations.clone())
                .collect::<Vec<_>>(),
        );
        if let Some(mean) = mean {
            let pooled = ReplicaRun {
                correlations: mean,
                clock: runs[0].clock,
            };
            csv.write_all(csv_rows("mean", &pooled, settings.dt).as_bytes())
                .and_then(|()| csv.flush())
                .with_context(|| format!("writing {}", csv_path.display()))?;
        }
    }
    // The lock is held until every file is whole.
    drop(claim);
    Ok(Outcome {
        scene,
        settings,
        runs,
        analysis,
        json,
    })
}

/// The header of `correlations.csv` (docs/output-contract.md).
fn csv_header() -> String {
    let mut h = vec![
        "replica".to_string(),
        "k2".into(),
        "lag_cpp".into(),
        "origins".into(),
        "c_perp".into(),
    ];
    for a in LONGITUDINAL {
        for b in LONGITUDINAL {
            h.push(format!("c_{a}__{b}"));
        }
    }
    h.join(",") + "\n"
}

/// The rows of one replica (or of the mean).
fn csv_rows(replica: &str, run: &ReplicaRun, dt: f64) -> String {
    let c = &run.correlations;
    let mut out = String::new();
    for (g, k2) in c.k2.iter().enumerate() {
        for l in 0..c.origins.len() {
            let mut row = vec![
                replica.to_string(),
                k2.to_string(),
                format!("{}", l as f64 * dt),
                c.origins[l].to_string(),
                format!("{:e}", c.perp[g][l]),
            ];
            row.extend(c.long[g][l].iter().flatten().map(|x| format!("{x:e}")));
            out.push_str(&(row.join(",") + "\n"));
        }
    }
    out
}

/// An estimate's object: value, jackknife se and the 95% interval (t at replicas − 1 dof).
fn est(e: &Option<Estimate>) -> Value {
    match e {
        None => Value::Null,
        Some(e) => {
            let half =
                e.se.map(|se| crate::stats::student_t95(e.replicas - 1) * se);
            json!({
                "value": e.value,
                "se": e.se,
                "ci95": half.map(|h| [e.value - h, e.value + h]),
            })
        }
    }
}

/// The `[small, large]` halves of one split of the origins (finite_k::split).
fn split_json(h: &[HalfResult; 2]) -> Value {
    let one = |h: &HalfResult| {
        json!({
            "fraction": est(&h.fraction),
            "c_perp0": est(&h.c_perp0),
            "shear_rate_cpp": est(&h.shear_rate_cpp),
            "eta_star": est(&h.eta_star),
        })
    };
    json!({"small": one(&h[0]), "large": one(&h[1])})
}

/// The streaming part's convective share at each cutoff (finite_k::convective).
fn convective_json(c: &ConvectiveResult) -> Value {
    json!({
        "cutoff_k2": c.cutoff_k2,
        "pairs": c.pairs,
        "rate_cpp": est(&c.rate_cpp),
        "thermal_rate_cpp": est(&c.thermal_rate_cpp),
        "thermal_rate_stress_cpp": est(&c.thermal_rate_stress_cpp),
        "share_of_kinetic": est(&c.share_of_kinetic),
        "eta_star_convective": est(&c.eta_star_convective),
        "eta_star_thermal": est(&c.eta_star_thermal),
        "mode_coupling_rate_cpp": est(&c.mode_coupling_rate_cpp),
        "eta_star_mode_coupling": est(&c.eta_star_mode_coupling),
    })
}

/// The shear decay's streaming and collisional parts of one group (finite_k::flux).
fn flux_json(f: &FluxResult) -> Value {
    let rates: Map<String, Value> = PART_NAMES
        .iter()
        .zip(&f.rates_cpp)
        .map(|(n, r)| (n.to_string(), est(r)))
        .collect();
    json!({
        "rate_cpp": rates,
        "rate_sum_cpp": est(&f.sum_cpp),
        "collisional_share": est(&f.collisional_share),
        "collisional_share_late": est(&f.collisional_share_late),
        "collisional_share_stress": est(&f.collisional_share_stress),
        "eta_star_kinetic": est(&f.eta_star_kinetic),
        "eta_star_collisional": est(&f.eta_star_collisional),
        "eta_star_window": est(&f.eta_star_window),
        "window_cpp": f.window_cpp,
        "convective": f.convective.iter().map(convective_json).collect::<Vec<_>>(),
    })
}

/// The theory beside one group, for one Sonine variant: Enskog's ν, heat-mode diffusivity and
/// sound, and where e < 1 the critical lengths with this box's measured inputs.
fn theory_json(e: f64, phi: f64, sonine: Sonine, g: &GroupResult, a: &Analysis) -> Value {
    let c = evaluate(e, phi, sonine);
    let h = c.hydro();
    let k = g.k;
    let z = h.s_longitudinal(k);
    let sound = z.iter().find(|z| z.im > 0.0);
    let mut m = Map::new();
    m.insert("nu".into(), json!(h.eta / h.n));
    m.insert("shear_rate_cpp".into(), json!(-h.s_transverse_per_cpp(k)));
    m.insert(
        "heat_diffusivity".into(),
        json!(heat_eigenvalue(&h, k).map(|s| -s / (k * k))),
    );
    m.insert("sound_speed".into(), json!(sound.map(|s| s.im / k)));
    m.insert("heat_combination".into(), json!(heat_combination(&c)));
    m.insert("eta_star".into(), json!(c.transport.eta));
    m.insert("eta_star_kinetic".into(), json!(c.transport.eta_k));
    // The measured inputs at this k (docs/finite-k.md §4): η* from the shear decay and
    // κ*C_p − μ* from the longitudinal determinant, both in the theory's clock, and the cooling
    // rate where the gas cools.
    let rate = (e < 1.0).then_some(a.cooling_rate.value);
    let eta = g.eta_star.map(|x| x.value);
    let heat = g.heat_combination.map(|x| x.value);
    m.insert("eta_star_measured".into(), json!(eta));
    m.insert("heat_combination_measured".into(), json!(heat));
    let lengths = |inputs: MeasuredInputs| {
        let c = evaluate_measured_transport(e, phi, sonine, inputs, ZetaScope::Everywhere);
        json!({"l_vortex": c.l_vortex, "l_cluster": c.l_cluster})
    };
    m.insert(
        "critical".into(),
        json!({
            "plain": lengths(MeasuredInputs::default()),
            "measured_zeta": lengths(MeasuredInputs { cooling_rate: rate, ..Default::default() }),
            "measured_zeta_and_transport": lengths(MeasuredInputs { cooling_rate: rate, eta, heat }),
        }),
    );
    Value::Object(m)
}

/// `transport.json` (docs/output-contract.md, "transport").
fn result_json(
    opts: &TransportOptions,
    scene: &Scene,
    a: &Analysis,
    replicas: usize,
    wall_s: f64,
) -> Value {
    let lambda = crate::theory::critical::lambda_b(scene.phi) / crate::theory::chi::chi(scene.phi);
    let groups: Vec<Value> = a
        .groups
        .iter()
        .map(|g| {
            let theory: Map<String, Value> = Sonine::ALL
                .iter()
                .map(|&s| {
                    (
                        s.name().to_string(),
                        theory_json(scene.e, scene.phi, s, g, a),
                    )
                })
                .collect();
            json!({
                "k2": g.k2,
                "k": g.k,
                "k_lambda": g.k * lambda,
                "modes": g.modes,
                "c_perp0": est(&g.c_perp0),
                "structure_factor": est(&g.structure_factor),
                "shear_rate_cpp": est(&g.shear_rate_cpp),
                "nu": est(&g.nu),
                "nu_integral": est(&g.nu_integral),
                "heat_rate_cpp": est(&g.heat_rate_cpp),
                "heat_diffusivity": est(&g.heat_diffusivity),
                "sound_damping_cpp": est(&g.sound_damping_cpp),
                "sound_speed": est(&g.sound_speed),
                "shear_decayed": g.shear_decayed,
                "eta_star": est(&g.eta_star),
                "longitudinal_det_cpp": est(&g.longitudinal_det_cpp),
                "heat_combination": est(&g.heat_combination),
                "c_long0": est(&g.c_long0),
                "split": {
                    "own": split_json(&g.split_own),
                    "others": if g.split_others[0].fraction.is_some() {
                        split_json(&g.split_others)
                    } else {
                        Value::Null
                    },
                },
                "flux_split": g.flux.as_ref().map(flux_json),
                "theory": theory,
            })
        })
        .collect();
    json!({
        "command": "transport",
        "version": crate::protocol::output::VERSION,
        "git_rev": crate::protocol::output::git_rev(),
        "engine": "edmd",
        "scene": scene,
        "settings": {
            "replicas": opts.replicas,
            "replicas_done": replicas,
            "seed": opts.seed,
            "from_cpp": opts.from_cpp,
            "sample_dt": opts.sample_dt,
            "max_lag": opts.max_lag,
            "k2_max": opts.k2_max,
            "fit_from": opts.fit_from,
            "fit_floor": opts.fit_floor,
            "integral_floor": opts.integral_floor,
            "flux_split": opts.flux_split,
        },
        "lambda_enskog": lambda,
        "omega": est(&Some(a.omega)),
        "cooling_rate": est(&Some(a.cooling_rate)),
        "contact_value": est(&a.contact),
        "contact_value_carnahan_starling": crate::theory::chi::chi(scene.phi),
        "omega_theory": crate::theory::haff::collision_frequency(scene.e, scene.phi),
        "groups": groups,
        "wall_s": wall_s,
    })
}

/// `transport --thresholds DIR`: the thresholds of every (e, φ) of the kept boxes in `dir`.
pub fn thresholds(dir: &std::path::Path) -> anyhow::Result<Value> {
    // The one reader and its rule (boxes whose lowest shear mode grew are left out).
    let points = super::transport_inputs::read(&[dir.to_path_buf()], "--thresholds")?;
    let th = |t: &Threshold| json!({"value": t.value, "lo": t.lo, "hi": t.hi});
    let rows: Vec<Value> = points
        .iter()
        .map(|p| {
            let (e, phi, list, left_out) = (&p.e, &p.phi, &p.boxes, &p.left_out_growing);
            let boxes: Vec<BoxTransport> = list.iter().map(|(_, b)| b.clone()).collect();
            let t = thresholds_with_measured(*e, *phi, &boxes, (4.0, 80.0));
            let per = |a: &[Threshold; 2]| -> Map<String, Value> {
                Sonine::ALL
                    .iter()
                    .zip(a)
                    .map(|(s, t)| (s.name().to_string(), th(t)))
                    .collect()
            };
            let theory: Map<String, Value> = Sonine::ALL
                .iter()
                .map(|&s| {
                    let c = evaluate(*e, *phi, s);
                    (
                        s.name().to_string(),
                        json!({"l_vortex": c.l_vortex, "l_cluster": c.l_cluster,
                               "eta_star": c.transport.eta, "heat_combination": heat_combination(&c)}),
                    )
                })
                .collect();
            json!({
                "e": e,
                "phi": phi,
                "boxes": list.iter().map(|(n, b)| json!({"file": n, "l_over_d": b.l})).collect::<Vec<_>>(),
                "left_out_growing": left_out
                    .iter()
                    .map(|(n, l)| json!({"file": n, "l_over_d": l}))
                    .collect::<Vec<_>>(),
                "plain": theory,
                "vortex": {
                    "measured_zeta": per(&t.vortex_zeta),
                    "measured_zeta_and_transport": th(&t.vortex),
                    "eta_star_at_threshold": t.eta_at_threshold,
                },
                "cluster": {
                    "measured_zeta": per(&t.cluster_zeta),
                    "measured_zeta_and_transport": th(&t.cluster),
                    "heat_combination_at_threshold": t.heat_at_threshold,
                },
            })
        })
        .collect();
    Ok(
        json!({"command": "transport --thresholds", "version": crate::protocol::output::VERSION,
              "git_rev": crate::protocol::output::git_rev(), "points": rows}),
    )
}
