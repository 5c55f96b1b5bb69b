//! `granhcs-gpu bench`: the engines timed on identical systems in one process (a table with the
//! ratios, or JSON per docs/output-contract.md), and with `--trade` the speed–accuracy trade of dem-cpu and
//! dem-gpu against edmd (table, CSV, Pareto plot) written to `--out`.

use super::outln;

use std::path::PathBuf;

use clap::ValueEnum;

use crate::bench::device::Device;
use crate::bench::plan::{BenchPlan, DemPoint, System, Windows};
use crate::bench::trade::{self, TradePlan};
use crate::bench::{run_plan, table_header, table_line};
use crate::cli::args::{parse_list, AdmissionArgs, DeviceArgs, SeedArgs, TcArgs};
use crate::dem::config::{DEFAULT_SOFTNESS, DEFAULT_STEPS_PER_CONTACT};
use crate::error::InputError;
use crate::precision::Precision;
use crate::protocol::engine::EngineKind;
use crate::ranges::{check_phi, check_restitution, positive};
use crate::state::box_length_for;

/// Output format of `bench`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchFormat {
    /// A table with the ratios, for people.
    Table,
    /// An array of objects (docs/output-contract.md keys), for scripts.
    Json,
}

/// Options of `bench`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct BenchArgs {
    /// Engines, comma-separated: edmd, dem-cpu, dem-gpu. The first that runs is the reference of
    /// the ratios [default: edmd,dem-cpu,dem-gpu].
    #[arg(long, value_name = "LIST")]
    pub engines: Option<String>,
    /// Particle counts (LIST) [default: 2096].
    #[arg(long, value_name = "LIST")]
    pub n: Option<String>,
    /// Solids fractions (LIST) [default: 0.05].
    #[arg(long, value_name = "LIST")]
    pub phi: Option<String>,
    /// Restitution coefficients (LIST) [default: 0.4].
    #[arg(long, value_name = "LIST")]
    pub e: Option<String>,
    /// dem: softness values ε = t_c/t_E (LIST) [default: the run default; with --trade
    /// 0.001,0.003,0.01,0.03,0.1 for dem-cpu and 0.01,0.03,0.1 for dem-gpu; given, both
    /// engines run the list].
    #[arg(long, value_name = "LIST")]
    pub softness: Option<String>,
    /// dem: steps per contact (LIST) [default: the run default; with --trade 10,20,50,100 for
    /// dem-cpu and 10,20,50 for dem-gpu; given, both engines run the list].
    #[arg(long, value_name = "LIST")]
    pub steps_per_contact: Option<String>,
    /// dem: precisions, f32 and/or f64 (comma list) [default: f64 on dem-cpu, f32 on dem-gpu;
    /// with --trade f64,f32].
    #[arg(long, value_name = "LIST")]
    pub precision: Option<String>,
    /// dem-cpu thread counts (LIST; each a rayon pool of its own) [default: all cores; with
    /// --trade 1].
    #[arg(long, value_name = "LIST")]
    pub threads: Option<String>,
    /// Collisions per particle of each measured window (at least 0.2 s is timed); with --trade
    /// the cpp of each run [default: 1; 20 with --trade].
    #[arg(long, value_name = "C")]
    pub cpp: Option<f64>,
    /// Warm-up before the first window, in cpp [default: 0.3].
    #[arg(long, value_name = "C")]
    pub warmup_cpp: Option<f64>,
    /// Windows per engine, interleaved between engines; the best is reported [default: 3].
    #[arg(long, value_name = "R")]
    pub repeats: Option<usize>,
    /// `--tc` (edmd's TC model), shared by run, scan and bench.
    #[command(flatten)]
    pub collapse: TcArgs,
    /// `--adapter` (dem-gpu) and `--max-neighbours` (dem), as `run`'s.
    #[command(flatten)]
    pub device: DeviceArgs,
    /// `--no-time-limit`, shared by run, scan and bench.
    #[command(flatten)]
    pub admission: AdmissionArgs,
    /// `--seed`, shared by run and bench.
    #[command(flatten)]
    pub initial: SeedArgs,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: BenchFormat,
    /// Measure the speed–accuracy trade of the dem engines against edmd instead (one N, φ, e):
    /// writes trade.csv, trade.md, pareto.svg and pareto.png to --out.
    #[arg(long)]
    pub trade: bool,
    /// --trade: the dem engines measured, comma-separated: dem-cpu, dem-gpu [default:
    /// dem-cpu,dem-gpu where an adapter opens, else dem-cpu with a note].
    #[arg(long, value_name = "LIST")]
    pub trade_engines: Option<String>,
    /// --trade: dem seeds per point [default: 2].
    #[arg(long, value_name = "R")]
    pub seeds: Option<u64>,
    /// --trade: edmd seeds (the reference) [default: 16].
    #[arg(long, value_name = "R")]
    pub edmd_seeds: Option<u64>,
    /// --trade: skip points whose S/ε (steps per cpp, what a point costs) is above this
    /// [default: 20000, which leaves out ε = 0.001 at S ≥ 50 and ε = 0.003 at S = 100, the
    /// costliest third of the default grid; scripts/bench-trade.sh passes 100000].
    #[arg(long, value_name = "STEPS")]
    pub max_steps_per_cpp: Option<f64>,
    /// --trade: output folder (created if missing).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// --trade: redraw pareto.svg and pareto.png from --out's trade.csv (give the --n, --phi and
    /// --e it was measured at), measuring nothing.
    #[arg(long)]
    pub replot: bool,
    /// Print dem-gpu's cost model instead, measuring nothing: per kernel the bytes per particle,
    /// per step the dispatches and barriers, and the predicted particle-steps/s on an H100 for
    /// each --n [default: 10000,100000,1000000] and for batches of 16 to 1024 × 2096 spheres.
    #[arg(long)]
    pub cost_model: bool,
}

fn counts(option: &str, text: &str, lo: usize, hi: usize) -> Result<Vec<usize>, InputError> {
    parse_list(option, text)?
        .into_iter()
        .map(|v| {
            if v.fract() != 0.0 || v < lo as f64 || v > hi as f64 {
                Err(InputError::new(
                    option,
                    format!("{v} is not a whole number in [{lo}, {hi}]"),
                ))
            } else {
                Ok(v as usize)
            }
        })
        .collect()
}

fn precisions(text: &str) -> Result<Vec<Precision>, InputError> {
    text.split(',')
        .map(|p| match p.trim() {
            "f32" => Ok(Precision::F32),
            "f64" => Ok(Precision::F64),
            other => Err(InputError::new(
                "--precision",
                format!("'{other}' is not a precision: write f32, f64 or f32,f64"),
            )),
        })
        .collect()
}

/// `--trade-engines`: dem-cpu and/or dem-gpu.
fn trade_engines(text: &str) -> Result<Vec<EngineKind>, InputError> {
    let mut out = Vec::new();
    for name in text.split(',') {
        match EngineKind::parse(name) {
            Some(e @ (EngineKind::DemCpu | EngineKind::DemGpu)) => {
                if !out.contains(&e) {
                    out.push(e);
                }
            }
            _ => {
                return Err(InputError::new(
                    "--trade-engines",
                    format!(
                        "'{}' is not a dem engine: choose from dem-cpu, dem-gpu (edmd is the reference)",
                        name.trim()
                    ),
                ))
            }
        }
    }
    Ok(out)
}

/// The plan from the flags, checked (every refusal happens here, before any work).
fn plan(args: &BenchArgs) -> Result<(BenchPlan, Vec<Option<Precision>>), InputError> {
    let engines: Vec<EngineKind> = args
        .engines
        .as_deref()
        .unwrap_or("edmd,dem-cpu,dem-gpu")
        .split(',')
        .map(|name| {
            EngineKind::parse(name).ok_or_else(|| {
                InputError::new(
                    "--engines",
                    format!(
                        "'{}' is not an engine: choose from edmd, dem-cpu, dem-gpu",
                        name.trim()
                    ),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    if let Some(t) = &args.trade_engines {
        trade_engines(t)?;
    }
    crate::protocol::dem::check_max_neighbours(args.device.max_neighbours)?;
    let ns = counts("--n", args.n.as_deref().unwrap_or("2096"), 2, 10_000_000)?;
    let phis = parse_list("--phi", args.phi.as_deref().unwrap_or("0.05"))?;
    for w in check_phi("--phi", &phis)? {
        eprintln!("{w}");
    }
    let es = parse_list("--e", args.e.as_deref().unwrap_or("0.4"))?;
    check_restitution("--e", &es)?;
    let (soft_default, spc_default) = if args.trade {
        ("0.001,0.003,0.01,0.03,0.1", "10,20,50,100")
    } else {
        ("", "")
    };
    let softness = match args.softness.as_deref() {
        Some(t) => parse_list("--softness", t)?,
        None if args.trade => parse_list("--softness", soft_default)?,
        None => vec![DEFAULT_SOFTNESS],
    };
    for &s in &softness {
        if !(s > 0.0 && s <= 1.0) {
            return Err(InputError::new(
                "--softness",
                format!("{s} is outside the allowed range (0, 1]"),
            ));
        }
    }
    let spc = match args.steps_per_contact.as_deref() {
        Some(t) => parse_list("--steps-per-contact", t)?,
        None if args.trade => parse_list("--steps-per-contact", spc_default)?,
        None => vec![DEFAULT_STEPS_PER_CONTACT],
    };
    for &s in &spc {
        if !(5.0..=100_000.0).contains(&s) {
            return Err(InputError::new(
                "--steps-per-contact",
                format!("{s} is outside the allowed range [5, 100000]"),
            ));
        }
    }
    let precision: Vec<Option<Precision>> = match args.precision.as_deref() {
        Some(t) => precisions(t)?.into_iter().map(Some).collect(),
        None if args.trade => vec![Some(Precision::F64), Some(Precision::F32)],
        None => vec![None],
    };
    let threads = match args.threads.as_deref() {
        Some(t) => counts("--threads", t, 1, 1024)?,
        None if args.trade => vec![1],
        None => vec![crate::machine::cores()],
    };
    let cpp = positive(
        "--cpp",
        args.cpp.unwrap_or(if args.trade { 20.0 } else { 1.0 }),
    )?;
    if cpp > 1e5 {
        return Err(InputError::new("--cpp", format!("{cpp} is above 100000")));
    }
    let warmup_cpp = args.warmup_cpp.unwrap_or(0.3);
    if !(warmup_cpp >= 0.0 && warmup_cpp.is_finite()) {
        return Err(InputError::new(
            "--warmup-cpp",
            format!("{warmup_cpp} must be zero or positive"),
        ));
    }
    let repeats = args.repeats.unwrap_or(3);
    if repeats == 0 {
        return Err(InputError::new("--repeats", "must be at least 1"));
    }
    if let Some(tc) = args.collapse.tc {
        positive("--tc", tc)?;
    }
    let mut systems = Vec::new();
    for &n in &ns {
        for &phi in &phis {
            // dem needs a box of at least twice d + skin (skin ≤ 1): refuse before the melt.
            let l = box_length_for(n, phi);
            if l < 4.0 && engines.iter().any(|&e| e != EngineKind::Edmd) {
                return Err(InputError::new(
                    "--n",
                    format!("N = {n} at φ = {phi} gives a box of {l:.2} d, below the 4 d the dem engines need"),
                ));
            }
            for &e in &es {
                systems.push(System { n, phi, e });
            }
        }
    }
    let dem_points = softness
        .iter()
        .flat_map(|&s| {
            spc.iter().flat_map({
                let precision = precision.clone();
                move |&k| {
                    precision.clone().into_iter().map(move |p| DemPoint {
                        softness: s,
                        steps_per_contact: k,
                        precision: p,
                    })
                }
            })
        })
        .collect();
    Ok((
        BenchPlan {
            engines,
            systems,
            dem_points,
            threads,
            windows: Windows {
                cpp,
                warmup_cpp,
                repeats,
            },
            tc: args.collapse.tc,
            adapter: args.device.adapter.clone(),
            seed: args.initial.seed.unwrap_or(1),
            max_neighbours: args.device.max_neighbours,
        },
        precision,
    ))
}

/// Run `bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let (plan, precision) = plan(&args)?;
    if args.cost_model {
        return cost_model(&args, &plan);
    }
    if args.trade {
        return run_trade(&args, &plan, &precision);
    }
    for flag in trade_only(&args) {
        if flag.1 {
            return Err(InputError::new(flag.0, "applies to --trade only").into());
        }
    }
    plan.admit(args.admission.no_time_limit)?;
    let wants_gpu = plan.engines.contains(&EngineKind::DemGpu);
    let device = Device::open(wants_gpu, plan.adapter.as_deref());
    let table = args.format == BenchFormat::Table;
    if table {
        outln!(
            "bench: {} system(s), best of {} windows of ≥ {} cpp (≥ {} s), engines interleaved; \
             {} cores, load average {}",
            plan.systems.len(),
            plan.windows.repeats,
            plan.windows.cpp,
            crate::bench::window::MIN_WINDOW_S,
            crate::machine::cores(),
            crate::machine::load_average().map_or("?".into(), |l| format!("{l:.2}"))
        );
        if wants_gpu {
            outln!("dem-gpu adapter: {}", device.adapter_name());
        }
        outln!("{}", table_header());
    }
    let mut skipped_said = false;
    let records = run_plan(&plan, &device, |r| {
        if table {
            outln!("{}", table_line(r));
        }
        if let (Some(why), false) = (&r.skipped, skipped_said) {
            eprintln!("note: {} was skipped: {why}", r.engine);
            skipped_said = true;
        }
    })
    .map_err(|e| anyhow::anyhow!("bench: {e}"))?;
    if table {
        outln!(
            "speedup: the reference's wall seconds per 100 cpp over this engine's (same system); \
             load average at the end {}",
            crate::machine::load_average().map_or("?".into(), |l| format!("{l:.2}"))
        );
    } else {
        let json: Vec<_> = records.iter().map(|r| r.to_json()).collect();
        outln!("{}", serde_json::to_string_pretty(&json)?);
    }
    Ok(())
}

fn run_trade(
    args: &BenchArgs,
    plan: &BenchPlan,
    precision: &[Option<Precision>],
) -> anyhow::Result<()> {
    let Some(out) = &args.out else {
        return Err(
            InputError::new("--out", "--trade needs --out DIR for its table and plot").into(),
        );
    };
    if plan.systems.len() != 1 {
        return Err(InputError::new(
            "--n",
            "--trade measures one system: give one --n, one --phi and one --e",
        )
        .into());
    }
    if plan.threads.len() != 1 {
        return Err(InputError::new("--threads", "--trade takes one thread count").into());
    }
    if args.engines.is_some() {
        return Err(InputError::new(
            "--engines",
            "--trade compares the dem engines against edmd: choose them with --trade-engines",
        )
        .into());
    }
    if args.replot {
        let path = out.join("trade.csv");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            InputError::new("--replot", format!("cannot read {}: {e}", path.display()))
        })?;
        let result = trade::csv::read_csv(&text, plan.systems[0])
            .map_err(|e| InputError::new("--replot", format!("{}: {e}", path.display())))?;
        for name in ["pareto.svg", "pareto.png"] {
            trade::report::plot(&result, &out.join(name))
                .map_err(|e| anyhow::anyhow!("bench --trade: {e}"))?;
        }
        eprintln!("redrawn from {}", path.display());
        super::wrote::say_wrote(&[out.join("pareto.svg"), out.join("pareto.png")]);
        return Ok(());
    }
    let seeds = args.seeds.unwrap_or(2);
    if seeds == 0 || args.edmd_seeds == Some(0) {
        return Err(InputError::new("--seeds", "must be at least 1").into());
    }
    let softness = distinct_of(plan, |p| p.softness);
    let spc = distinct_of(plan, |p| p.steps_per_contact);
    let max_steps_per_cpp = positive(
        "--max-steps-per-cpp",
        args.max_steps_per_cpp.unwrap_or(20_000.0),
    )?;
    // The adapter opens last, after every flag is checked (it takes a moment).
    let mut engines = match &args.trade_engines {
        Some(t) => trade_engines(t)?,
        None => vec![EngineKind::DemCpu, EngineKind::DemGpu],
    };
    let wants_gpu = engines.contains(&EngineKind::DemGpu);
    let device = Device::open(wants_gpu, plan.adapter.as_deref());
    if wants_gpu {
        if let Some(why) = device.unavailable(Precision::F32) {
            if args.device.adapter.is_some() {
                return Err(InputError::new("--adapter", format!("dem-gpu: {why}")).into());
            }
            if args.trade_engines.is_some() {
                return Err(InputError::new(
                    "--trade-engines",
                    format!("dem-gpu cannot run here: {why}"),
                )
                .into());
            }
            eprintln!("note: dem-gpu was skipped in the trade: {why}");
            engines.retain(|&e| e != EngineKind::DemGpu);
        } else {
            eprintln!("trade: dem-gpu on {}", device.adapter_name());
        }
    }
    let trade_plan = TradePlan {
        system: plan.systems[0],
        softness,
        steps_per_contact: spc,
        precisions: precision
            .iter()
            .map(|p| p.unwrap_or(Precision::F64))
            .collect(),
        cpp: plan.windows.cpp,
        seeds,
        edmd_seeds: args.edmd_seeds.unwrap_or(16),
        threads: plan.threads[0],
        max_steps_per_cpp,
        max_neighbours: plan.max_neighbours,
        engines,
        // dem-gpu's smaller default grid (see --softness, --steps-per-contact).
        gpu_softness: match args.softness {
            Some(_) => distinct_of(plan, |p| p.softness),
            None => vec![0.01, 0.03, 0.1],
        },
        gpu_steps_per_contact: match args.steps_per_contact {
            Some(_) => distinct_of(plan, |p| p.steps_per_contact),
            None => vec![10.0, 20.0, 50.0],
        },
    };
    let command: String = std::env::args()
        .skip(1)
        .fold("granhcs-gpu".to_string(), |acc, a| acc + " " + &a);
    trade_plan.admit(args.admission.no_time_limit)?;
    let result = trade::measure(&trade_plan, &device, |line| eprintln!("trade: {line}"))
        .map_err(|e| anyhow::anyhow!("bench --trade: {e}"))?;
    trade::report::write_all(&result, out, &command)
        .map_err(|e| anyhow::anyhow!("bench --trade: {e}"))?;
    let text = trade::report::markdown(&result, &command);
    outln!("{text}");
    let files: Vec<PathBuf> = ["trade.csv", "trade.md", "pareto.svg", "pareto.png"]
        .iter()
        .map(|name| out.join(name))
        .collect();
    super::wrote::say_wrote(&files);
    Ok(())
}

/// The options only `--trade` reads, and whether each was given.
fn trade_only(args: &BenchArgs) -> [(&'static str, bool); 6] {
    [
        ("--trade-engines", args.trade_engines.is_some()),
        ("--seeds", args.seeds.is_some()),
        ("--edmd-seeds", args.edmd_seeds.is_some()),
        ("--max-steps-per-cpp", args.max_steps_per_cpp.is_some()),
        ("--out", args.out.is_some()),
        ("--replot", args.replot),
    ]
}

/// One field of the plan's dem points (softness, steps per contact), in order, once each.
fn distinct_of(plan: &BenchPlan, field: impl Fn(&DemPoint) -> f64) -> Vec<f64> {
    let mut all: Vec<f64> = Vec::new();
    for value in plan.dem_points.iter().map(field) {
        if !all.contains(&value) {
            all.push(value);
        }
    }
    all
}

/// `--cost-model`: dem-gpu's predicted cost ([`crate::bench::gpu_cost`]) for each φ and dem
/// point of the plan (precision: f32 unless f64 is asked for, as dem-gpu runs).
fn cost_model(args: &BenchArgs, plan: &BenchPlan) -> anyhow::Result<()> {
    // The model reads N, φ, ε, S and the precision; a flag that only a measurement reads would be
    // silently ignored here, so it is refused.
    for flag in [
        ("--trade", args.trade),
        ("--engines", args.engines.is_some()),
        ("--e", args.e.is_some()),
        ("--threads", args.threads.is_some()),
        ("--cpp", args.cpp.is_some()),
        ("--warmup-cpp", args.warmup_cpp.is_some()),
        ("--repeats", args.repeats.is_some()),
        ("--tc", args.collapse.tc.is_some()),
        ("--adapter", args.device.adapter.is_some()),
        ("--max-neighbours", args.device.max_neighbours.is_some()),
        ("--seed", args.initial.seed.is_some()),
        ("--format", args.format != BenchFormat::Table),
    ]
    .into_iter()
    .chain(trade_only(args))
    {
        if flag.1 {
            return Err(InputError::new(
                flag.0,
                "does not apply to --cost-model (it reads --n, --phi, --softness, \
                 --steps-per-contact and --precision only)",
            )
            .into());
        }
    }
    let mut ns: Vec<usize> = Vec::new();
    for s in &plan.systems {
        if !ns.contains(&s.n) {
            ns.push(s.n);
        }
    }
    if args.n.is_none() {
        ns = vec![10_000, 100_000, 1_000_000];
    }
    let mut phis: Vec<f64> = Vec::new();
    for s in &plan.systems {
        if !phis.contains(&s.phi) {
            phis.push(s.phi);
        }
    }
    for &phi in &phis {
        for p in &plan.dem_points {
            let real_bytes = if p.precision == Some(Precision::F64) {
                8
            } else {
                4
            };
            outln!(
                "{}",
                crate::bench::gpu_cost::report(
                    phi,
                    p.softness,
                    p.steps_per_contact,
                    real_bytes,
                    &ns,
                    &[16, 64, 256, 1024],
                )
            );
        }
    }
    Ok(())
}
