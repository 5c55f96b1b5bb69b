//! The one admission: before any engine allocates, what the work will cost — the memory the
//! engines will really hold (particles, neighbour lists, cell grids, GPU buffers) and the wall
//! time from the cost model of [`super::cost`] — checked against the memory this machine has
//! free and a sane time bound, so that `--cpp 1e30`, `--n 100000000` or a dilute box whose cell
//! grids outgrow the machine is refused with the figure, naming the option to change, instead
//! of running for ever or aborting in an allocation. `run` (restarts too), `scan` and `bench`
//! admit through [`admit`]; the rules and their bounds live here only.
//!
//! Cell grids are counted from the engines' own sizing functions ([`crate::state::
//! placement_cells_per_side`], [`crate::edmd::sim::cells_per_side`], [`crate::dem::setup::
//! cells_per_side`] and [`crate::dem::setup::max_neighbours`]), so the estimate follows the
//! code. All of them stand on the one rule of [`crate::cells`]: at most k·N cells, so a grid's
//! memory is O(N) at any density and a dilute box is as cheap as a dense one of the same N.

use super::cost::{self, AdapterProfile, CostQuery};
use super::EngineOptions;
use crate::error::InputError;
use crate::protocol::engine::EngineKind;
use crate::ranges::shown;

/// Longest predicted wall time a command accepts without `--no-time-limit`: 7 days. That is
/// the longest job most cluster queues take (a Slurm partition's usual MaxTime) and 300 times the
/// longest plan this project runs (the paper's Figs. 3–4 by bisection at R = 50, 21 min on 2
/// cores); a run predicted longer is a typo or a misreading of cpp (`--cpp 1e308` is 10²⁹⁷
/// years), or a plan that belongs in shards (`scan --shard`) or is asked for on purpose with
/// `--no-time-limit`. The cost model is within a factor of about 2 of measured rates
/// (BENCHMARKS.md), far inside the margin between a plan and a typo.
pub const MAX_PREDICTED_S: f64 = 7.0 * 86_400.0;

/// [`MAX_PREDICTED_S`] in the words the refusals use.
const BOUND_WORDS: &str = "the 7-day bound (docs/run.md, \"Admission\")";

/// Bytes per particle of the edmd engine beside its cell heads and event queue, counted from its
/// layout ([`crate::edmd::sim::BYTES_PER_PARTICLE`]: the particle 64 B, next events 32 B, index,
/// cell, the kept cell order, last collision and rapid count 21 B). With its queue and cells this is a large run's
/// peak: a sample's state is held in place of the heads and queue ([`edmd_phases`]). At N = 10⁶,
/// φ = 0.05 the estimate is within 5% of the peak resident memory measured (183.2 MB against
/// 187.3 MB measured before the kept cell order's 4 B, about 8 MB of which is the program: docs/benchmarks-log.md, "edmd memory ≤ 200 B";
/// tests/all/edmd.rs, `edmd_peak_memory_is_the_admissions_estimate`).
pub const EDMD_BYTES_PER_PARTICLE: f64 = crate::edmd::sim::BYTES_PER_PARTICLE as f64;

/// Bytes per particle of a [`crate::state::ParticleState`]: positions and velocities, f64.
pub const STATE_BYTES_PER_PARTICLE: usize = 2 * std::mem::size_of::<glam::DVec3>();

/// Bytes per particle of a dem engine beyond its neighbour lists and cell grid: 350 B peak at
/// N = 10⁶, φ = 0.05, f64 (TESTING.md, "dem extremes": the state twice, 2 × 48 B, and the f64
/// engine's 205–241 B, taken as 350), less that box's lists (18 slots × 9 B = 162 B).
pub const DEM_BYTES_PER_PARTICLE: f64 = 188.0;

/// Bytes per neighbour-list slot of a dem engine: the neighbour and its packed pair partner (u32
/// each) and the pair's owner (u8): `dem::cpu::DemBuffers`.
pub const DEM_BYTES_PER_SLOT: f64 = 9.0;

/// Bytes per cell of a dem grid: the cell counts and cell starts (u32 each) and the scan's
/// scratch (one u32 per cell at its first level).
pub const DEM_BYTES_PER_CELL: f64 = 12.0;

/// Bytes per cell of random sequential placement's grid: one u32 head per cell (`state::
/// random_positions`); the links are counted per particle ([`PLACEMENT_BYTES_PER_PARTICLE`]).
pub const PLACEMENT_BYTES_PER_CELL: f64 = 4.0;

/// Bytes per particle while placing: the positions (24 B) and the cell links (4 B), then the
/// velocities drawn after them (24 B, and `maxwellian_velocities`' scratch positions, 24 B):
/// the two phases summed, an upper bound.
pub const PLACEMENT_BYTES_PER_PARTICLE: f64 = 76.0;

/// The skin the dem estimate assumes for the list radius d + skin: the engine's
/// [`crate::dem::config::DEFAULT_SKIN`] (auto's skin is near it at φ = 0.05; at lower density
/// it grows, and the lists with it, but they are then a small part of a dilute box).
const ASSUMED_SKIN: f64 = crate::dem::config::DEFAULT_SKIN;

/// One kind of work an admission is asked about: `runs` replica runs of `n` particles in a box
/// of side `box_length` on `kind`, each `engine_cpp` collisions per particle (melt included).
#[derive(Debug, Clone, PartialEq)]
pub struct Work {
    /// The engine.
    pub kind: EngineKind,
    /// Particles per replica.
    pub n: usize,
    /// Box side L/d.
    pub box_length: f64,
    /// Collisions per particle each run makes, melt included (a restart: from the dump's cpp).
    pub engine_cpp: f64,
    /// The melt's part of `engine_cpp` (0 for a restart), so that a refusal names `--melt-cpp`
    /// when the melt is what makes the run long.
    pub melt_cpp: f64,
    /// Replica runs of this work.
    pub runs: usize,
    /// Whether the initial state is placed here (random sequential addition, whose grid is
    /// counted), rather than read from a dump or put on a lattice.
    pub placed: bool,
}

/// Where an estimate's bytes go, at the peak of one replica.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Memory {
    /// The particles: state and engine arrays that grow with N.
    pub particles: f64,
    /// Neighbour lists (dem).
    pub neighbour_lists: f64,
    /// Cell grids (placement, edmd, dem): at most k·N cells each (`crate::cells`).
    pub cell_grids: f64,
    /// dem-gpu's device buffers (held on the host too where the adapter is a CPU driver).
    pub gpu_buffers: f64,
    /// edmd's event queue (the calendar's nodes, bucket heads and bitmap:
    /// [`crate::edmd::CalendarQueue::bytes_for`]).
    pub event_queue: f64,
}

impl Memory {
    /// Bytes in all.
    pub fn total(&self) -> f64 {
        self.particles
            + self.neighbour_lists
            + self.cell_grids
            + self.gpu_buffers
            + self.event_queue
    }
}

/// The peak memory of one replica of `kind` with `n` particles in a box of side `l`; `placed`:
/// its initial state is placed at random here. The phases do not overlap (the placement's grid
/// is freed before the melt, edmd's melt before a dem engine is built), so the peak is the
/// largest phase.
pub fn replica_memory(kind: EngineKind, n: usize, l: f64, placed: bool) -> Memory {
    let n_f = n as f64;
    let placement = if placed {
        let cells = crate::cells::cells(crate::state::placement_cells_per_side(l, n) as u32);
        Memory {
            particles: PLACEMENT_BYTES_PER_PARTICLE * n_f,
            cell_grids: PLACEMENT_BYTES_PER_CELL * cells,
            ..Memory::default()
        }
    } else {
        Memory::default()
    };
    let edmd_cells = crate::edmd::sim::cells_per_side(
        l,
        crate::edmd::sim::DEFAULT_MIN_CELL_SIDE,
        n,
        crate::cells::CELLS_PER_PARTICLE,
    )
    // A u32 head per cell and the occupancy bitmap (`edmd::cells::CellGrid::bytes_for`).
    .map_or(0.0, |m| crate::edmd::cells::CellGrid::bytes_for(m) as f64);
    // A run parks the engine at its samples from PARK_FROM particles on; the melt of a dem
    // engine always does (`melted_state`).
    // Dense boxes keep neighbour lists (`crate::edmd::Lists::Auto`, φ ≥ LIST_PHI): their slots
    // at first width, held through every phase (the melt is at the same density).
    let edmd_lists = crate::edmd::Lists::Auto.bytes_per_particle(n, l) as f64 * n_f;
    let edmd = largest(edmd_phases(
        n,
        edmd_cells,
        edmd_lists,
        n >= super::edmd::PARK_FROM,
    ));
    let melt = largest(edmd_phases(n, edmd_cells, edmd_lists, true));
    let dem = || {
        let radius = 1.0 + ASSUMED_SKIN;
        let cells = crate::cells::cells(crate::dem::setup::cells_per_side(l, radius, n));
        let slots = f64::from(crate::dem::setup::max_neighbours(n, l, radius));
        Memory {
            particles: DEM_BYTES_PER_PARTICLE * n_f,
            neighbour_lists: DEM_BYTES_PER_SLOT * slots * n_f,
            cell_grids: DEM_BYTES_PER_CELL * cells,
            ..Memory::default()
        }
    };
    let phases = match kind {
        EngineKind::Edmd => vec![placement, edmd],
        EngineKind::DemCpu => vec![placement, melt, dem()],
        EngineKind::DemGpu => {
            // The host melts each replica on edmd; the device holds the dem arrays.
            let device = dem();
            vec![
                placement,
                Memory {
                    gpu_buffers: device.total(),
                    ..melt
                },
            ]
        }
    };
    largest(phases)
}

/// The phase with the most bytes.
fn largest(phases: impl IntoIterator<Item = Memory>) -> Memory {
    phases.into_iter().fold(
        Memory::default(),
        |a, b| if b.total() > a.total() { b } else { a },
    )
}

/// The phases of an edmd engine of `n` particles on a grid of `grid` bytes with `lists` bytes of
/// neighbour lists (0 in a dilute box; the largest phase is its peak):
/// running (its arrays, cell heads and calendar); a rescale (the calendar given back while the
/// renumbering's scratch is held: `Edmd::scale_velocities`); a sample (a state out beside the
/// engine, which gives up its heads and calendar meanwhile where `parked`: `Edmd::park`). The
/// set-up holds the starting state beside the particles and heads only (`Edmd::from_state`,
/// below the running phase at every density).
fn edmd_phases(n: usize, grid: f64, lists: f64, parked: bool) -> [Memory; 3] {
    let n_f = n as f64;
    let running = Memory {
        particles: EDMD_BYTES_PER_PARTICLE * n_f,
        neighbour_lists: lists,
        cell_grids: grid,
        event_queue: crate::edmd::CalendarQueue::bytes_for(n) as f64,
        ..Memory::default()
    };
    let rescale = Memory {
        particles: running.particles + crate::edmd::sim::RENUMBER_BYTES_PER_PARTICLE as f64 * n_f,
        event_queue: 0.0,
        ..running
    };
    let with_state = Memory {
        particles: running.particles + STATE_BYTES_PER_PARTICLE as f64 * n_f,
        ..running
    };
    let sample = if parked {
        Memory {
            cell_grids: 0.0,
            event_queue: 0.0,
            ..with_state
        }
    } else {
        with_state
    };
    [running, rescale, sample]
}

/// The predicted wall seconds per cpp of `kind` for `n` particles in a box of side `box_length`
/// with `options` (the cost model's prediction; dem-gpu at the adapter `--adapter` selects;
/// edmd's scaled by [`cost::edmd_density_factor`] for the cell crossings of a dilute box), or
/// `None` where the model has no figure (dem-gpu without an adapter).
pub fn predicted_s_per_cpp(
    options: &EngineOptions,
    kind: EngineKind,
    n: usize,
    box_length: f64,
) -> Option<f64> {
    let settings = options.dem_settings(kind).ok()?;
    let adapter = if kind == EngineKind::DemGpu {
        cost::adapter_profile(options.adapter.as_deref())
    } else {
        AdapterProfile::None
    };
    let choice = cost::choose(&CostQuery {
        n,
        softness: settings.softness,
        steps_per_contact: settings.steps_per_contact,
        cores: crate::machine::cores(),
        adapter,
    });
    let factor = match kind {
        EngineKind::Edmd => cost::edmd_density_factor(n, crate::state::phi_of(n, box_length)),
        _ => 1.0,
    };
    choice
        .predictions
        .iter()
        .find(|p| p.engine == kind)
        .map(|p| p.s_per_cpp * factor)
}

/// What an admission is asked: the works a command will start and how it runs them.
#[derive(Debug, Clone)]
pub struct Request<'a> {
    /// The engine options (dem settings, adapter) the works run with.
    pub options: &'a EngineOptions,
    /// Every work the command will run.
    pub works: Vec<Work>,
    /// Replica runs held and advanced at once: scan's `--jobs`; for `run`, the replicas of a
    /// dem-gpu batch (one engine advances them together), else 1.
    pub at_once: usize,
    /// Replica engines alive at once where that is more than `at_once` (bench keeps every
    /// engine of a system alive to interleave their windows, though only one runs at a time);
    /// `None`: `at_once`.
    pub held: Option<usize>,
    /// The option that set N (or the box), named when the memory does not fit.
    pub size_option: &'static str,
    /// The option that set the run length, named when the time is beyond [`MAX_PREDICTED_S`].
    pub cpp_option: &'static str,
    /// `--no-time-limit`: a prediction beyond [`MAX_PREDICTED_S`] is said, not refused (the
    /// memory is still checked: a run that cannot fit cannot run).
    pub no_time_limit: bool,
}

/// What an admitted request will cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Admitted {
    /// Peak bytes: the largest replica's [`Memory`] times the replicas held at once.
    pub peak_bytes: f64,
    /// The largest replica's memory, by part.
    pub largest: Memory,
    /// Predicted wall seconds in all (`None`: the cost model has no figure, dem-gpu without an
    /// adapter).
    pub seconds: Option<f64>,
    /// The estimate in one line, printed before the work by `run` and `scan`: `cost: predicted
    /// … on ENGINE (… s per cpp from the cost model); peak memory about … (particles …, cell
    /// grids …) of … available`.
    pub note: String,
}

/// The one admission: estimate `request`'s peak memory and wall time and refuse, naming the
/// option, when the memory is above `available` bytes (`None`: unknown, nothing refused) or the
/// time above [`MAX_PREDICTED_S`] (unless `no_time_limit`). Called before anything is
/// allocated.
pub fn admit(request: &Request<'_>, available: Option<f64>) -> Result<Admitted, InputError> {
    let at_once = request.at_once.max(1);
    let total_runs: usize = request.works.iter().map(|w| w.runs.max(1)).sum();
    let held = request
        .held
        .unwrap_or(at_once)
        .max(1)
        .min(total_runs.max(1));
    // Memory: the largest replica, `held` of them at once (a scan's jobs may all take it).
    let mut largest: Option<(&Work, Memory)> = None;
    for work in &request.works {
        let m = replica_memory(work.kind, work.n, work.box_length, work.placed);
        if largest.is_none_or(|(_, l)| m.total() > l.total()) {
            largest = Some((work, m));
        }
    }
    let (peak_bytes, largest_memory) = match largest {
        Some((work, memory)) => {
            let software_gpu = work.kind == EngineKind::DemGpu
                && matches!(
                    cost::adapter_profile(request.options.adapter.as_deref()),
                    AdapterProfile::Software
                );
            // A hardware GPU's buffers are in its own memory, which wgpu does not report; a CPU
            // driver's (lavapipe) are in this machine's.
            let host = if work.kind == EngineKind::DemGpu && !software_gpu {
                memory.total() - memory.gpu_buffers
            } else {
                memory.total()
            };
            let peak = host * held as f64;
            if let Some(free) = available.filter(|free| peak > *free) {
                return Err(memory_refusal(request, work, &memory, held, peak, free));
            }
            (peak, memory)
        }
        None => (0.0, Memory::default()),
    };
    // Time: each work's runs in rounds of `at_once` (a dem-gpu batch costs about one run).
    let mut seconds = Some(0.0);
    let mut rates = Vec::new();
    for work in &request.works {
        match predicted_s_per_cpp(request.options, work.kind, work.n, work.box_length) {
            Some(s_per_cpp) => {
                let rounds = work.runs.max(1).div_ceil(at_once) as f64;
                seconds = seconds.map(|t| t + s_per_cpp * work.engine_cpp * rounds);
                rates.push((work, s_per_cpp, rounds));
            }
            None => seconds = None,
        }
    }
    let memory_words = memory_words(&largest_memory, held, peak_bytes, available);
    let Some(total) = seconds else {
        return Ok(Admitted {
            peak_bytes,
            largest: largest_memory,
            seconds: None,
            note: format!(
                "cost: no time predicted (the cost model has no figure for dem-gpu without an adapter); {memory_words}"
            ),
        });
    };
    let words = match rates.as_slice() {
        [(work, s_per_cpp, rounds)] => format!(
            "predicted {} on {} ({s_per_cpp:.2e} s per cpp from the cost model{}{})",
            duration_words(total),
            work.kind.name(),
            match work.kind {
                EngineKind::Edmd => {
                    let phi = crate::state::phi_of(work.n, work.box_length);
                    let factor = cost::edmd_density_factor(work.n, phi);
                    if factor > 1.05 {
                        format!(", {factor:.2e} times its measured rate's cost for the cell crossings of a box this dilute")
                    } else {
                        String::new()
                    }
                }
                _ => String::new(),
            },
            if *rounds > 1.0 {
                format!(", {} replicas one after another", work.runs)
            } else {
                String::new()
            }
        ),
        _ => format!(
            "predicted {} for {total_runs} replica runs, {at_once} at once (the cost model's s per cpp at each N)",
            duration_words(total)
        ),
    };
    // A NaN prediction (a dem setting that makes the cost model's arithmetic meaningless) is
    // beyond the bound as much as an infinite one.
    if !request.no_time_limit && (total.is_nan() || total > MAX_PREDICTED_S) {
        return Err(time_refusal(request, &rates, &words));
    }
    Ok(Admitted {
        peak_bytes,
        largest: largest_memory,
        seconds: Some(total),
        note: format!("cost: {words}; {memory_words}"),
    })
}

/// A replica's memory by part, as the estimate and the refusal say it ("particles 2.5 GB, cell
/// grids 0.4 GB").
fn memory_parts(memory: &Memory) -> String {
    let mut parts = vec![format!("particles {}", bytes_words(memory.particles))];
    if memory.neighbour_lists > 0.0 {
        parts.push(format!(
            "neighbour lists {}",
            bytes_words(memory.neighbour_lists)
        ));
    }
    parts.push(format!("cell grids {}", bytes_words(memory.cell_grids)));
    if memory.event_queue > 0.0 {
        parts.push(format!("event queue {}", bytes_words(memory.event_queue)));
    }
    if memory.gpu_buffers > 0.0 {
        parts.push(format!("GPU buffers {}", bytes_words(memory.gpu_buffers)));
    }
    parts.join(", ")
}

/// The memory half of the estimate's line: the peak, its parts, what the machine has.
fn memory_words(largest: &Memory, held: usize, peak: f64, available: Option<f64>) -> String {
    format!(
        "peak memory about {}{} ({}) of {}",
        bytes_words(peak),
        if held > 1 {
            format!(" for {held} replicas at once")
        } else {
            String::new()
        },
        memory_parts(largest),
        match available {
            Some(free) => format!("{} available", bytes_words(free)),
            None => "an unknown amount available".to_string(),
        }
    )
}

/// Bytes in the unit that keeps them readable ("740 kB", "12.5 GB"; decimal units).
pub fn bytes_words(b: f64) -> String {
    if b < 1e3 {
        format!("{b:.0} B")
    } else if b < 1e6 {
        format!("{:.0} kB", b / 1e3)
    } else if b < 1e9 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} GB", b / 1e9)
    }
}

/// The one line that refuses a request for its time, naming what the user set that makes it
/// long: a dem setting whose every cpp costs more than the bound (`--softness 1e-320` means 10³²⁰
/// steps per cpp), an edmd box so dilute that one cpp does (`--phi`), else `--melt-cpp` where the
/// melt is most of the run, else the run length.
fn time_refusal(request: &Request<'_>, rates: &[(&Work, f64, f64)], words: &str) -> InputError {
    let options = request.options;
    if let Some((work, s_per_cpp, _)) = rates
        .iter()
        .find(|(w, s, _)| w.kind.is_dem() && (s.is_nan() || *s > MAX_PREDICTED_S))
    {
        let (option, value) = match (options.softness, options.steps_per_contact) {
            (Some(eps), _) => ("--softness", shown(eps)),
            (None, Some(s)) => ("--steps-per-contact", shown(s)),
            (None, None) => ("--backend", work.kind.name().to_string()),
        };
        return InputError::new(
            option,
            format!(
                "{value} makes one cpp on {} cost {s_per_cpp:.2e} s in the cost model, beyond {BOUND_WORDS} for any run: ask for a larger --softness or fewer --steps-per-contact, or add --no-time-limit",
                work.kind.name()
            ),
        );
    }
    // edmd's cost per cpp grows with the cell crossings of a dilute box: where one cpp alone is
    // beyond the bound, no run length helps, the density does (`run --phi 1e-300` named --cpp).
    if let Some((work, s_per_cpp, _)) = rates
        .iter()
        .find(|(w, s, _)| w.kind == EngineKind::Edmd && (s.is_nan() || *s > MAX_PREDICTED_S))
    {
        let phi = work.n as f64 * std::f64::consts::PI / 6.0 / work.box_length.powi(3);
        return InputError::new(
            "--phi",
            format!(
                "a box this dilute (phi = {phi:.3e}, N = {} in L = {:.4e} d) makes one cpp on edmd cost {s_per_cpp:.2e} s in the cost model (its cell crossings), beyond {BOUND_WORDS} for any run: ask for a larger --phi, or add --no-time-limit",
                work.n, work.box_length
            ),
        );
    }
    let cpp = request
        .works
        .iter()
        .map(|w| w.engine_cpp)
        .fold(0.0, f64::max);
    let melt = request.works.iter().map(|w| w.melt_cpp).fold(0.0, f64::max);
    if melt > cpp - melt {
        return InputError::new(
            "--melt-cpp",
            format!(
                "a melt of {} cpp makes the run {words}, beyond {BOUND_WORDS}: ask for a shorter melt, or add --no-time-limit",
                shown(melt)
            ),
        );
    }
    InputError::new(
        request.cpp_option,
        format!(
            "{} cpp is {words}, beyond {BOUND_WORDS}: ask for fewer cpp, or add --no-time-limit",
            shown(cpp)
        ),
    )
}

/// The one line that refuses `work` for memory: the figure by part, what the machine has, and
/// which change helps (fewer particles, or a denser box where the cell grids dominate).
fn memory_refusal(
    request: &Request<'_>,
    work: &Work,
    memory: &Memory,
    held: usize,
    peak: f64,
    free: f64,
) -> InputError {
    // Every part grows as N (the cell grids too, `crate::cells`), so fewer particles (or fewer
    // at once) is the one change that helps.
    InputError::new(
        request.size_option,
        format!(
            "N = {}{} in a box of L = {:.4} d on {} needs about {} ({}; measured and derived in engine/admission.rs), and this machine has {} available (MemAvailable): use fewer particles",
            work.n,
            if held > 1 { format!(" × {held} replicas at once") } else { String::new() },
            work.box_length,
            work.kind.name(),
            bytes_words(peak),
            memory_parts(memory),
            bytes_words(free)
        ),
    )
}

/// A duration in the largest unit that keeps it readable ("3.2 h", "4.1e27 years").
pub fn duration_words(s: f64) -> String {
    let year = 365.25 * 86_400.0;
    if s < 10.0 {
        format!("{s:.1} s")
    } else if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 2.0 * 86_400.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s < year {
        format!("{:.1} days", s / 86_400.0)
    } else {
        format!("{:.2e} years", s / year)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> EngineOptions {
        EngineOptions::default()
    }

    fn work(kind: EngineKind, n: usize, box_length: f64, engine_cpp: f64, runs: usize) -> Work {
        Work {
            kind,
            n,
            box_length,
            engine_cpp,
            melt_cpp: 0.0,
            runs,
            placed: true,
        }
    }

    fn request(works: Vec<Work>, at_once: usize) -> Request<'static> {
        static OPTIONS: std::sync::OnceLock<EngineOptions> = std::sync::OnceLock::new();
        Request {
            options: OPTIONS.get_or_init(options),
            works,
            at_once,
            held: None,
            size_option: "--n",
            cpp_option: "--cpp",
            no_time_limit: false,
        }
    }

    use crate::edmd::CalendarQueue;

    #[test]
    fn edmd_memory_is_the_measured_figure_at_the_measured_density() {
        // N = 10⁶ at φ = 0.05: L = 218.8, 218³ = 1.036·10⁷ cells of 4 B (41.4 MB) and
        // their occupancy bitmap (1.5 MB); the calendar's
        // 10⁶ nodes of 16 B, a bit each, and 2²¹ + 1 heads of 4 B with their bitmap (24.8 MB);
        // the engine's 117 B per particle beside them (117.0 MB): 183.2 MB, the running phase
        // (a sample holds its 48 B state in place of the heads and calendar: 165 MB). Measured:
        // a peak resident 182 908 kB = 187.3 MB (docs/benchmarks-log.md, "edmd memory ≤ 200 B":
        // the whole process, `run --backend edmd --n 1000000 --phi 0.05 --e 1 --cpp 4
        // --sample-every 2 --melt-cpp 2 --no-spectra` under /usr/bin/time -v, of which about 8 MB
        // is the program itself). The estimate must stay within 15% of it (the validation test
        // `edmd_peak_memory_is_the_admissions_estimate` measures it again).
        let l = crate::state::box_length_for(1_000_000, 0.05);
        let m = replica_memory(EngineKind::Edmd, 1_000_000, l, false);
        // The heads and the occupancy bitmap: 218² rows of ⌈220/64⌉ = 4 words, and a spare.
        let grid = 4.0 * 218f64.powi(3) + 8.0 * (218.0 * 218.0 * 4.0 + 1.0);
        assert_eq!(m.cell_grids, grid, "{m:?}");
        let bits = |k: usize| k.div_ceil(64) * 8;
        let queue = 16 * 1_000_000 + bits(1_000_000) + 4 * ((1 << 21) + 1) + bits(1 << 21);
        assert_eq!(m.event_queue, queue as f64, "{m:?}");
        assert_eq!(m.particles, 117e6, "{m:?}");
        let measured = 182_908.0 * 1024.0;
        assert!((m.total() / measured - 1.0).abs() < 0.15, "{m:?}");
        // At φ = 0.3 the grid is 120³ cells (6.9 MB): the sample, 117 + 48 B per particle with
        // no heads or calendar (165 MB), is the peak, above the running 148.7 MB.
        let l = crate::state::box_length_for(1_000_000, 0.3);
        let dense = replica_memory(EngineKind::Edmd, 1_000_000, l, false);
        assert_eq!(dense.particles, 165e6, "{dense:?}");
        assert_eq!(
            (dense.cell_grids, dense.event_queue),
            (0.0, 0.0),
            "{dense:?}"
        );
        // Below PARK_FROM the engine keeps its heads and calendar through a sample: N = 10⁵ at
        // φ = 0.05 (101³ cells) holds the state beside all of them.
        let n = 100_000;
        let l = crate::state::box_length_for(n, 0.05);
        let small = replica_memory(EngineKind::Edmd, n, l, false);
        assert!(n < crate::engine::edmd::PARK_FROM);
        assert_eq!(small.particles, 165.0 * n as f64, "{small:?}");
        let grid = 4.0 * 101f64.powi(3) + 8.0 * (101.0 * 101.0 * 2.0 + 1.0);
        assert_eq!(small.cell_grids, grid, "{small:?}");
        assert_eq!(small.event_queue, CalendarQueue::bytes_for(n) as f64);
        // Where the engine keeps neighbour lists (`Lists::Auto`: φ ≥ LIST_PHI) their slots are
        // counted, at every phase; a box of φ = 0.3 has none (above: its particles are 165 B).
        assert_eq!(dense.neighbour_lists, 0.0, "{dense:?}");
        for phi in [0.45, 0.6] {
            let l = crate::state::box_length_for(n, phi);
            let listed = replica_memory(EngineKind::Edmd, n, l, false);
            let per = crate::edmd::Lists::Auto.bytes_per_particle(n, l);
            assert_eq!(
                per > 0,
                phi >= crate::edmd::neighbours::LIST_PHI,
                "φ = {phi}"
            );
            assert_eq!(listed.neighbour_lists, (per * n) as f64, "{listed:?}");
        }
    }

    #[test]
    fn a_dilute_box_costs_what_its_particles_cost() {
        // 100 spheres at φ = 10⁻⁷: L = 806.1 d. Before the cap on cells (`crate::cells`) the
        // placement grid's 806³ = 5.2·10⁸ cells of 24 B were 12 519 843 000 B, to the byte the
        // allocation that aborted `run --phi 1e-7 --n 100` on 99e4dbd ("memory allocation of
        // 12519843000 bytes failed"). Now every grid has at most 16 cells per particle: 11³ =
        // 1331 placement heads of 4 B, as many edmd heads of 4 B with their occupancy bitmap
        // (11² rows of a word, and a spare: 976 B); dem's 11³ cells of 12 B.
        let l = crate::state::box_length_for(100, 1e-7);
        let m = replica_memory(EngineKind::Edmd, 100, l, true);
        assert_eq!(m.cell_grids, 4.0 * 1331.0 + 8.0 * (121.0 + 1.0), "{m:?}");
        assert!(m.total() < 1e5, "{m:?}");
        let dem = replica_memory(EngineKind::DemCpu, 100, l, true);
        let k = crate::cells::CELLS_PER_PARTICLE;
        assert!(dem.cell_grids <= DEM_BYTES_PER_CELL * k * 100.0, "{dem:?}");
        // Admitted on a machine with a megabyte free, and the line says the figure.
        let admitted = admit(
            &request(vec![work(EngineKind::Edmd, 100, l, 420.0, 1)], 1),
            Some(1e6),
        )
        .unwrap();
        assert!(
            admitted.note.contains("cell grids 6 kB") && admitted.note.contains("1.0 MB available"),
            "{}",
            admitted.note
        );
        // The same N in a dense box costs the same order: the grids are O(N) at any density.
        let dense = crate::state::box_length_for(100, 0.05);
        let dense = replica_memory(EngineKind::Edmd, 100, dense, true).total();
        assert!(m.total() < 2.0 * dense, "{m:?} against {dense}");
    }

    #[test]
    fn many_particles_are_refused_with_the_figure_and_a_batch_counts_every_replica() {
        // 10⁸ particles on edmd at φ = 0.05 from a dump: 117 B each, 27 B of calendar and 4 B
        // for each of 1015³ cells with their occupancy bitmap (1015² rows of 16 words: 0.13 GB)
        // are 18.7 GB, above 17 GB and below 64 GB.
        let l = crate::state::box_length_for(100_000_000, 0.05);
        let one = |kind, runs, at_once, free| {
            let from_dump = Work {
                placed: false,
                ..work(kind, 100_000_000, l, 1.0, runs)
            };
            admit(&request(vec![from_dump], at_once), Some(free))
        };
        let err = one(EngineKind::Edmd, 1, 1, 17e9).unwrap_err();
        assert!(err.message.contains("use fewer particles"), "{err}");
        assert!(err.message.contains("17.0 GB available"), "{err}");
        assert!(err.message.contains("about 18.7 GB"), "{err}");
        assert!(one(EngineKind::Edmd, 1, 1, 64e9).is_ok());
        // Four replicas held at once (scan --jobs 4, or a dem-gpu batch) need four times that.
        let err = one(EngineKind::Edmd, 8, 4, 64e9).unwrap_err();
        assert!(err.message.contains("× 4 replicas at once"), "{err}");
        // Placed here instead, the placement phase (1015³ heads of 4 B: 4.2 GB, and 76 B per
        // particle) stays below the engine's, which is the peak.
        let placed = replica_memory(EngineKind::Edmd, 100_000_000, l, true);
        let from_dump = replica_memory(EngineKind::Edmd, 100_000_000, l, false);
        assert_eq!(placed, from_dump);
        let placement_heads = PLACEMENT_BYTES_PER_CELL * 1015f64.powi(3);
        assert!(placement_heads + 76e8 < placed.total(), "{placed:?}");
        // Without /proc nothing is refused.
        assert!(admit(
            &request(vec![work(EngineKind::DemCpu, 100_000_000, l, 1.0, 1)], 1),
            None
        )
        .is_ok());
    }

    #[test]
    fn a_run_beyond_the_bound_is_refused_unless_asked_for_and_every_estimate_is_said() {
        // edmd at N = 2096 in the cost model: about 1.06e-3 s per cpp (1048 collisions at
        // 9.9e5 per second).
        let l = crate::state::box_length_for(2096, 0.05);
        let s = predicted_s_per_cpp(&options(), EngineKind::Edmd, 2096, l).unwrap();
        let run = |cpp: f64, runs, no_time_limit| {
            admit(
                &Request {
                    no_time_limit,
                    ..request(vec![work(EngineKind::Edmd, 2096, l, cpp, runs)], 1)
                },
                None,
            )
        };
        let err = run(1e30, 1, false).unwrap_err();
        assert_eq!(err.option, "--cpp");
        assert!(err.message.contains("years"), "{err}");
        assert!(err.message.contains("7-day bound"), "{err}");
        assert!(err.message.contains("--no-time-limit"), "{err}");
        // The bound is 7 days: 8 days refused, 6 admitted.
        let day = 86_400.0;
        assert!(run(8.0 * day / s, 1, false).is_err());
        assert!(run(6.0 * day / s, 1, false).is_ok());
        // --no-time-limit admits what the bound refuses, and still says the prediction.
        let unlimited = run(1e30, 1, true).unwrap();
        assert!(
            unlimited.note.contains("years on edmd"),
            "{}",
            unlimited.note
        );
        // A short run is said too, time and memory: one line.
        let short = run(400.0, 1, false).unwrap().note;
        assert!(
            short.starts_with("cost: predicted 0.4 s on edmd"),
            "{short}"
        );
        assert!(short.contains("; peak memory about "), "{short}");
        assert!(short.contains("an unknown amount available"), "{short}");
        assert_eq!(short.lines().count(), 1);
        // In the cost model's own figure.
        let cpp = 600.0 / s;
        let note = run(cpp, 1, false).unwrap().note;
        assert!(
            note.starts_with("cost: predicted 10.0 min on edmd"),
            "{note}"
        );
        // 8 replicas one after another: 8 times that.
        let eight = run(cpp, 8, false).unwrap();
        assert!((eight.seconds.unwrap() - 4800.0).abs() < 1e-6, "{eight:?}");
        assert!(eight.note.contains("8 replicas one after another"));
    }

    #[test]
    fn a_scan_sums_its_works_in_rounds_of_its_jobs() {
        // Two sizes, 4 replicas each, 2 at once: 2 rounds of each size.
        let works: Vec<Work> = [1000usize, 3000]
            .iter()
            .map(|&n| {
                work(
                    EngineKind::Edmd,
                    n,
                    crate::state::box_length_for(n, 0.05),
                    1e4,
                    4,
                )
            })
            .collect();
        let expected: f64 = works
            .iter()
            .map(|w| {
                predicted_s_per_cpp(&options(), w.kind, w.n, w.box_length).unwrap()
                    * w.engine_cpp
                    * 2.0
            })
            .sum();
        let admitted = admit(&request(works, 2), None).unwrap();
        assert!((admitted.seconds.unwrap() - expected).abs() < 1e-9 * expected);
        // The peak is the larger size's replica, twice.
        let big = replica_memory(
            EngineKind::Edmd,
            3000,
            crate::state::box_length_for(3000, 0.05),
            true,
        );
        assert_eq!(admitted.peak_bytes, 2.0 * big.total());
    }
}
