//! What dem-gpu should cost on a hardware GPU, before it is measured (`granhcs-gpu bench
//! --cost-model`; issue 18 item 6): per kernel of the default (fused) step, the bytes each
//! particle reads and writes, from the buffers' element sizes and the accesses the shader makes;
//! per step the dispatches and pipeline barriers; and from these the rate a bandwidth-bound GPU
//! gives, N·B / (dispatches · t_dispatch + bytes / bandwidth).
//!
//! The tables below are read off `shaders/*.wgsl` and name each buffer as the shader and the
//! kernel registry (`dem_kernels!` in src/dem/gpu/kernels.rs, which holds the binding numbers and
//! kinds) do; the test `gpu_cost_model_matches_the_shaders` (tests/all/gpu_cost.rs) checks,
//! through naga and the registry, that every storage binding of every modelled kernel is listed,
//! with the element size the shader declares, and that a binding the model writes is
//! `read_write`.
//!
//! What the model counts. *Streamed* bytes are accesses at the invocation's own index (or its
//! own list), which a warp makes to consecutive addresses: device memory must move them. *Gathered*
//! bytes are accesses at another particle's or a cell's index (a neighbour's position, a cell
//! start): after the spatial sort these mostly hit the L2 cache (positions of 10⁶ particles are
//! 16 MB in f32, the H100's L2 50 MB), so the bandwidth bound counts streamed bytes only and the
//! gathered ones are printed beside them. The neighbour lists are stored particle-major
//! (`i·max_neighbours + k`), so a warp's list reads touch one 32-byte sector per particle: the
//! list read is counted as whole sectors. Accesses of one word for the whole dispatch (the stats
//! word, indirect arguments) are left out of the bytes but not of the dispatch count.
//!
//! What it does not count: arithmetic (a few hundred flops per particle-step, far below the
//! H100's 67 TFLOP/s in f32 at these byte counts), the host's recording and submit (overlapped
//! with the device once a submit is queued), the copy back at the end of an odd submit, and
//! latency-bound passes (the serial loops over replicas of `reduce_final`'s last pass and of
//! `cpp_gate` are charged [`SERIAL_REPLICA_S`] per replica per check instead).

use crate::dem::calibration::contact_time_for_softness;
use crate::dem::config::auto_skin;
use crate::dem::params::WORKGROUP_SIZE;
use crate::protocol::T0;

/// H100 SXM memory bandwidth by the datasheet (bytes/s); the figure issue 18 names.
pub const H100_BANDWIDTH: f64 = 3.35e12;

/// Assumed cost of one dependent dispatch on a hardware GPU through Vulkan (seconds): the launch
/// plus the pipeline barrier before it, which drains the GPU. An assumption, not a measurement:
/// 2–5 µs is what dependent dispatches usually cost on current NVIDIA GPUs; the first hardware
/// run's smallest N (10⁴, where bytes cost under a microsecond per step) measures it.
pub const DISPATCH_S: f64 = 3e-6;

/// Assumed cost per replica per check of the passes that loop over replicas in one invocation
/// (`reduce_final`'s last pass: a load and an 8-level tree per replica; `cpp_gate`): seconds.
pub const SERIAL_REPLICA_S: f64 = 0.5e-6;

/// Inputs per workgroup of `cell_scan` (shaders/cell_scan.wgsl `BLOCK`).
const SCAN_BLOCK: f64 = 256.0;
/// Particles per workgroup of `reduce_particles` (its WG_SIZE² = 64²).
const REDUCE_PARTICLES_BLOCK: f64 = 4096.0;
/// Bytes of one device-memory sector (the granularity of a scattered read).
const SECTOR: f64 = 32.0;

/// The element type of a storage buffer, as the shader declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// `vec4<real>`.
    Vec4Real,
    /// `real`.
    Real,
    /// `u32` (or `atomic<u32>`).
    U32,
    /// `vec4<u32>`.
    Vec4U32,
}

impl Element {
    /// Bytes of one element when `real` is `real_bytes` wide (4: f32, 8: f64).
    pub fn bytes(self, real_bytes: u64) -> u64 {
        match self {
            Element::Vec4Real => 4 * real_bytes,
            Element::Real => real_bytes,
            Element::U32 => 4,
            Element::Vec4U32 => 16,
        }
    }
}

/// What an access count is per.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Per {
    /// Per particle slot (the invocation's own index).
    Particle,
    /// Per entry of the particle's neighbour list.
    ListEntry,
    /// Per pair in contact (a listed pair that overlaps).
    Contact,
    /// Per candidate of the neighbour search (every particle of the 27 stencil cells).
    Candidate,
    /// Per cell of the grid (all replicas).
    Cell,
    /// Per partial sum of the reduction (one per [`REDUCE_PARTICLES_BLOCK`] particles).
    Partial,
    /// A few words for the whole dispatch (stats, indirect arguments): no bytes counted.
    Dispatch,
}

/// One buffer access pattern of a kernel, by the buffer's name in the shader and in the kernel
/// registry (`crate::dem::gpu::kernels`, which holds its binding number and kind).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Access {
    /// The shader's name of the buffer.
    pub name: &'static str,
    /// Its element type.
    pub element: Element,
    /// Elements read per item.
    pub reads: f64,
    /// Elements written per item.
    pub writes: f64,
    /// What an item is.
    pub per: Per,
    /// At another item's index (a gather or scatter), not the invocation's own.
    pub gathered: bool,
}

const fn a(
    name: &'static str,
    element: Element,
    reads: f64,
    writes: f64,
    per: Per,
    gathered: bool,
) -> Access {
    Access {
        name,
        element,
        reads,
        writes,
        per,
        gathered,
    }
}

/// When a kernel runs in the default (fused) stepping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum When {
    /// Every step between checks.
    Step,
    /// Once per check (every `check_every` steps).
    Check,
    /// At a rebuild (its dispatches are recorded every step, empty when no rebuild is due).
    Rebuild,
}

/// One kernel (or pipeline variant of one file) of the fused step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelCost {
    /// The pipeline's name in the kernel registry (`DEM_PIPELINES` of src/dem/gpu/kernels.rs,
    /// which gives its file and bindings).
    pub name: &'static str,
    /// When it runs.
    pub when: When,
    /// Its storage accesses (uniforms are left out).
    pub accesses: &'static [Access],
}

use Element::{Real, Vec4Real, Vec4U32, U32};
use Per::{Candidate, Cell, Contact, Dispatch, ListEntry, Partial, Particle};

/// force_kick_drift.wgsl's accesses; its two pipelines (DRIFT true and false) differ only in the
/// writes (and the collision and overlap reads) given.
macro_rules! force_kick_accesses {
    (forces $fw:expr, contacts $cw:expr, collisions $kr:expr, $kw:expr,
     max_overlap $mr:expr, $mw:expr, stats $sw:expr) => {
        [
            a("positions", Vec4Real, 1.0, 0.0, Particle, false),
            a("positions", Vec4Real, 1.0, 0.0, ListEntry, true),
            a("velocities", Vec4Real, 1.0, 0.0, Particle, false),
            a("velocities", Vec4Real, 1.0, 0.0, Contact, true),
            a("position_at_build", Vec4Real, 1.0, 0.0, Particle, false),
            a("neighbours", U32, 1.0, 0.0, ListEntry, false),
            a("forces", Vec4Real, 0.0, $fw, Particle, false),
            a("contacts", U32, 0.0, $cw, Particle, false),
            a("collisions", U32, $kr, $kw, Particle, false),
            a("max_overlap", Real, $mr, $mw, Particle, false),
            a("positions_out", Vec4Real, 0.0, 1.0, Particle, false),
            a("velocities_out", Vec4Real, 0.0, 1.0, Particle, false),
            a("stats", U32, 0.0, $sw, Dispatch, false),
        ]
    };
}

/// The kernels of the default (fused) path, as recorded by `DemGpu::submit_block`.
pub const KERNELS: &[KernelCost] = &[
    KernelCost {
        name: "rebuild_test",
        when: When::Step,
        accesses: &[
            a("full_args", U32, 1.0, 0.0, Dispatch, false),
            a("dispatch_args", U32, 0.0, 1.0, Dispatch, false),
            a("stats", U32, 1.0, 1.0, Dispatch, false),
        ],
    },
    // Between checks: force, both kicks and the drift (DRIFT = true).
    KernelCost {
        name: "force_kick_drift",
        when: When::Step,
        accesses: &force_kick_accesses!(forces 0.0, contacts 0.0, collisions 0.0, 0.0,
            max_overlap 0.0, 0.0, stats 1.0),
    },
    // The step before a check: DRIFT = false (force_kick) replaces force_kick_drift and stores
    // what the check reads (forces, contacts, the collisions and overlaps carried in w).
    KernelCost {
        name: "force_kick",
        when: When::Check,
        accesses: &force_kick_accesses!(forces 1.0, contacts 1.0, collisions 1.0, 1.0,
            max_overlap 1.0, 1.0, stats 0.0),
    },
    KernelCost {
        name: "reduce_particles",
        when: When::Check,
        accesses: &[
            a("velocities", Vec4Real, 1.0, 0.0, Particle, false),
            a("contacts", U32, 1.0, 0.0, Particle, false),
            a("collisions", U32, 1.0, 0.0, Particle, false),
            a("max_overlap", Real, 1.0, 1.0, Particle, false),
            a("partials_real", Vec4Real, 0.0, 2.0, Partial, false),
            a("partials_u32", Vec4U32, 0.0, 1.0, Partial, false),
            a("last_totals", Vec4Real, 1.0, 0.0, Dispatch, false),
            // The NaN/overflow bit test reads positions as well as velocities.
            a("positions", Vec4Real, 1.0, 0.0, Particle, false),
        ],
    },
    // Every pass of the reduction after reduce_particles (the inner ones and the last, which
    // records the history); bytes per partial of the first level (later levels are 1/256 of it).
    KernelCost {
        name: "reduce_final",
        when: When::Check,
        accesses: &[
            a("in_real", Vec4Real, 2.0, 0.0, Partial, false),
            a("in_u32", Vec4U32, 1.0, 0.0, Partial, false),
            a("out_real", Vec4Real, 0.0, 2.0 / 256.0, Partial, false),
            a("out_u32", Vec4U32, 0.0, 1.0 / 256.0, Partial, false),
            a("history_real", Vec4Real, 0.0, 2.0, Dispatch, false),
            a("history_u32", Vec4U32, 0.0, 1.0, Dispatch, false),
            a("stats", U32, 1.0, 1.0, Dispatch, false),
        ],
    },
    KernelCost {
        name: "rescale",
        when: When::Check,
        accesses: &[
            a("reduction", Vec4Real, 1.0, 0.0, Dispatch, false),
            a("stats", U32, 1.0, 0.0, Dispatch, false),
            a("velocities", Vec4Real, 1.0, 1.0, Particle, false),
            a("history_real", Vec4Real, 0.0, 1.0, Dispatch, false),
        ],
    },
    KernelCost {
        name: "cpp_gate",
        when: When::Check,
        accesses: &[
            a("reduction_u32", Vec4U32, 1.0, 0.0, Dispatch, false),
            a("goal", U32, 1.0, 0.0, Dispatch, false),
            a("gate_args", U32, 0.0, 1.0, Dispatch, false),
        ],
    },
    // The first step after a check starts with kick_drift (its force was kept by force_kick).
    KernelCost {
        name: "kick_drift",
        when: When::Check,
        accesses: &[
            a("forces", Vec4Real, 1.0, 0.0, Particle, false),
            a("velocities", Vec4Real, 1.0, 1.0, Particle, false),
            a("positions", Vec4Real, 1.0, 1.0, Particle, false),
            a("displacement", Vec4Real, 1.0, 1.0, Particle, false),
            a("displacement_sq", Real, 0.0, 1.0, Particle, false),
            a("stats", U32, 0.0, 1.0, Dispatch, false),
            a("position_at_build", Vec4Real, 1.0, 0.0, Particle, false),
        ],
    },
    KernelCost {
        name: "cell_count",
        when: When::Rebuild,
        accesses: &[
            a("positions", Vec4Real, 1.0, 0.0, Particle, false),
            a("cell_of", U32, 0.0, 1.0, Particle, false),
            a("cell_slot", U32, 0.0, 1.0, Particle, false),
            a("cell_counts", U32, 1.0, 1.0, Particle, true),
        ],
    },
    // The scan of the cell counts (level 0 scan and add; the higher levels are 1/256 of it).
    KernelCost {
        name: "cell_scan",
        when: When::Rebuild,
        accesses: &[
            a("input", U32, 1.0, 1.0, Cell, false),
            a("output", U32, 1.0, 2.0, Cell, false),
            a("block_sums", U32, 1.0 / 256.0, 1.0 / 256.0, Cell, false),
        ],
    },
    // Twice per rebuild: once with cell_count's atomic slots, once with cell_rank's (the
    // deterministic order within a cell).
    KernelCost {
        name: "cell_scatter",
        when: When::Rebuild,
        accesses: &[
            a("cell_of", U32, 2.0, 0.0, Particle, false),
            a("cell_slot", U32, 2.0, 0.0, Particle, false),
            a("cell_start", U32, 2.0, 0.0, Particle, true),
            a("sorted_index", U32, 0.0, 2.0, Particle, true),
        ],
    },
    // Each particle's rank of index in its cell: its cell's run of the sorted index (the
    // particles per cell, a 27th of the stencil's candidates) and the run's two ends.
    KernelCost {
        name: "cell_rank",
        when: When::Rebuild,
        accesses: &[
            a("cell_of", U32, 1.0, 0.0, Particle, false),
            a("cell_start", U32, 2.0, 0.0, Particle, true),
            a("sorted_index", U32, 1.0 / 27.0, 0.0, Candidate, true),
            a("cell_slot", U32, 0.0, 1.0, Particle, false),
        ],
    },
    // Two dispatches (gather front → back, copy back → front): two of everything per particle.
    KernelCost {
        name: "reorder",
        when: When::Rebuild,
        accesses: &[
            a("index", U32, 2.0, 0.0, Particle, false),
            a("src_positions", Vec4Real, 2.0, 0.0, Particle, false),
            a("src_velocities", Vec4Real, 2.0, 0.0, Particle, false),
            a("src_forces", Vec4Real, 2.0, 0.0, Particle, false),
            a("src_collisions", U32, 2.0, 0.0, Particle, false),
            a("src_max_overlap", Real, 2.0, 0.0, Particle, false),
            a("src_particle_id", U32, 2.0, 0.0, Particle, false),
            a("dst_positions", Vec4Real, 0.0, 2.0, Particle, false),
            a("dst_velocities", Vec4Real, 0.0, 2.0, Particle, false),
            a("dst_forces", Vec4Real, 0.0, 2.0, Particle, false),
            a("dst_collisions", U32, 0.0, 2.0, Particle, false),
            a("dst_max_overlap", Real, 0.0, 2.0, Particle, false),
            a("dst_particle_id", U32, 0.0, 2.0, Particle, false),
        ],
    },
    // 3 × 3 rows of the stencil, two runs of cells each, two cell starts per run.
    KernelCost {
        name: "neighbour_build",
        when: When::Rebuild,
        accesses: &[
            a("positions", Vec4Real, 1.0, 0.0, Particle, false),
            a("positions", Vec4Real, 1.0, 0.0, Candidate, true),
            a("cell_start", U32, 36.0, 0.0, Particle, true),
            a("neighbour_count", U32, 0.0, 1.0, Particle, false),
            a("neighbours", U32, 0.0, 1.0, ListEntry, false),
            a("position_at_build", Vec4Real, 0.0, 1.0, Particle, false),
            a("displacement", Vec4Real, 0.0, 1.0, Particle, false),
            a("stats", U32, 1.0, 0.0, Dispatch, false),
        ],
    },
];

/// One system to predict: N particles per replica, B replicas, φ, softness ε, steps per contact
/// S, the width of `real`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostInputs {
    /// Particles per replica.
    pub n: usize,
    /// Replicas side by side.
    pub replicas: usize,
    /// Solids fraction.
    pub phi: f64,
    /// Softness ε = t_c/t_E.
    pub softness: f64,
    /// Steps per contact S.
    pub steps_per_contact: f64,
    /// Bytes of `real`: 4 (f32) or 8 (f64).
    pub real_bytes: u64,
    /// Steps between checks (the run default, 10).
    pub check_every: f64,
    /// Whether rescaling runs at each check (the run protocol's default).
    pub rescale: bool,
    /// Whether `cpp_gate` runs (advance_to_cpp, the run protocol's and bench's way).
    pub cpp_gate: bool,
}

impl CostInputs {
    /// The run protocol's settings for N, B, φ, ε, S and precision.
    pub fn new(
        n: usize,
        replicas: usize,
        phi: f64,
        softness: f64,
        steps_per_contact: f64,
        real_bytes: u64,
    ) -> Self {
        CostInputs {
            n,
            replicas,
            phi,
            softness,
            steps_per_contact,
            real_bytes,
            check_every: 10.0,
            rescale: true,
            cpp_gate: true,
        }
    }
}

/// The sizes the kernels' loops run over, derived as the engine derives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sizes {
    /// Time step t_c/S (the calibration's, to within its few per cent).
    pub dt: f64,
    /// The default skin ([`auto_skin`]).
    pub skin: f64,
    /// Cells per replica (cells_per_side³ by `dem::setup::cells_per_side`, as `run_parameters`).
    pub cells_per_replica: f64,
    /// Mean neighbour-list length: pairs within d + skin in a uniform gas, n·4π/3·(d + skin)³
    /// (an underestimate by about the contact value of g(r), χ(φ), near the surface).
    pub list_entries: f64,
    /// Mean pairs in contact per particle, ν·t_c = ε (each contact lasts t_c and a particle has
    /// ν collisions per unit time).
    pub contacts: f64,
    /// Stencil candidates per particle: 27 cells × particles per cell.
    pub candidates: f64,
    /// Steps between rebuilds: half the skin over the fastest particle's step, v_max·dt, with
    /// v_max where N·B Maxwell draws at T0 expect one faster speed.
    pub steps_per_rebuild: f64,
    /// Levels of the cell scan.
    pub scan_levels: u32,
    /// Passes of `reduce_final`.
    pub reduce_final_passes: u32,
}

/// The speed that one of `draws` Maxwell speeds (3D, unit variance per component) exceeds:
/// the root of draws · P(|v| > v) = 1, P(|v| > v) = erfc(v/√2) + √(2/π)·v·e^{−v²/2}.
pub fn expected_max_speed(draws: f64) -> f64 {
    let tail = |v: f64| {
        // erfc(v/√2) ≤ √(2/π)·e^{−v²/2}/v is a few per cent of the second term at v ≥ 3.
        let gauss = (-v * v / 2.0).exp() * (2.0 / std::f64::consts::PI).sqrt();
        gauss * (v + 1.0 / v)
    };
    let (mut lo, mut hi) = (1.0_f64, 12.0_f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if draws * tail(mid) > 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

impl Sizes {
    /// The sizes for `c`.
    pub fn of(c: &CostInputs) -> Sizes {
        let density = 6.0 * c.phi / std::f64::consts::PI;
        let box_length = (c.n as f64 / density).cbrt();
        let dt = contact_time_for_softness(c.softness, c.phi, T0) / c.steps_per_contact;
        let skin = auto_skin(dt, density, T0);
        let radius = 1.0 + skin;
        let cells_per_replica =
            crate::cells::cells(crate::dem::setup::cells_per_side(box_length, radius, c.n));
        let list_entries = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let candidates = 27.0_f64.min(cells_per_replica) * c.n as f64 / cells_per_replica;
        let draws = (c.n * c.replicas) as f64;
        let v_max = expected_max_speed(draws) * T0.sqrt();
        let steps_per_rebuild = (0.5 * skin / (v_max * dt)).max(1.0);
        let mut scan_levels = 1;
        let mut len = cells_per_replica * c.replicas as f64 + 1.0;
        while (len / SCAN_BLOCK).ceil() > 1.0 {
            len = (len / SCAN_BLOCK).ceil();
            scan_levels += 1;
        }
        let mut reduce_final_passes = 1;
        let mut per = (c.n as f64 / REDUCE_PARTICLES_BLOCK).ceil().max(1.0);
        while per > WORKGROUP_SIZE as f64 {
            per = (per / WORKGROUP_SIZE as f64).ceil();
            reduce_final_passes += 1;
        }
        Sizes {
            dt,
            skin,
            cells_per_replica,
            list_entries,
            contacts: c.softness,
            candidates,
            steps_per_rebuild,
            scan_levels,
            reduce_final_passes,
        }
    }

    /// Items of `per` per particle slot.
    fn per_particle(&self, per: Per, c: &CostInputs) -> f64 {
        match per {
            Per::Particle => 1.0,
            Per::ListEntry => self.list_entries,
            Per::Contact => self.contacts,
            Per::Candidate => self.candidates,
            Per::Cell => self.cells_per_replica / c.n as f64,
            Per::Partial => 1.0 / REDUCE_PARTICLES_BLOCK,
            Per::Dispatch => 0.0,
        }
    }
}

/// Bytes per particle slot of one run of a kernel: streamed reads and writes, gathered reads and
/// writes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bytes {
    /// Read at the invocation's own index.
    pub streamed_read: f64,
    /// Written at the invocation's own index.
    pub streamed_written: f64,
    /// Read at another index.
    pub gathered_read: f64,
    /// Written at another index.
    pub gathered_written: f64,
}

impl Bytes {
    /// What device memory must move at least (streamed reads and writes).
    pub fn streamed(&self) -> f64 {
        self.streamed_read + self.streamed_written
    }
    /// Everything, gathers included.
    pub fn total(&self) -> f64 {
        self.streamed() + self.gathered_read + self.gathered_written
    }
    fn add(&mut self, o: Bytes, times: f64) {
        self.streamed_read += o.streamed_read * times;
        self.streamed_written += o.streamed_written * times;
        self.gathered_read += o.gathered_read * times;
        self.gathered_written += o.gathered_written * times;
    }
}

/// Bytes per particle slot of one run of `k` for `c` (the neighbour lists' own reads counted in
/// whole 32-byte sectors: each particle's list is its own stretch of memory).
pub fn kernel_bytes(k: &KernelCost, c: &CostInputs, s: &Sizes) -> Bytes {
    let mut out = Bytes::default();
    for x in k.accesses {
        let element = x.element.bytes(c.real_bytes) as f64;
        let items = s.per_particle(x.per, c);
        let mut read = x.reads * items * element;
        let write = x.writes * items * element;
        if x.per == Per::ListEntry && !x.gathered && read > 0.0 {
            read = (read / SECTOR).ceil() * SECTOR;
        }
        if x.gathered {
            out.gathered_read += read;
            out.gathered_written += write;
        } else {
            out.streamed_read += read;
            out.streamed_written += write;
        }
    }
    out
}

/// Dispatches of one run of `k` (reorder: 2; cell_scatter: 2, before and after cell_rank;
/// cell_scan: scan and add per level but the last; reduce_final: its passes).
pub fn kernel_dispatches(k: &KernelCost, s: &Sizes) -> u32 {
    match k.name {
        "reorder" | "cell_scatter" => 2,
        "cell_scan" => 2 * s.scan_levels - 1,
        "reduce_final" => s.reduce_final_passes,
        _ => 1,
    }
}

/// Whether a kernel writes any buffer: wgpu records a pipeline barrier before a dispatch whose
/// bind group holds a buffer in a writable storage use that an earlier dispatch of the pass used
/// (it never skips a barrier between two writable uses), and every writing kernel here shares a
/// written buffer (`stats`, the particle data) with the one before it.
fn writes_anything(k: &KernelCost) -> bool {
    k.accesses.iter().any(|x| x.writes > 0.0)
}

/// Whether `k` runs at all for `c`.
fn runs(k: &KernelCost, c: &CostInputs) -> bool {
    match k.name {
        "rescale" => c.rescale,
        "cpp_gate" => c.cpp_gate,
        _ => true,
    }
}

/// The prediction for one system.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The inputs.
    pub inputs: CostInputs,
    /// The sizes derived from them.
    pub sizes: Sizes,
    /// Per kernel: name, when, dispatches per run, bytes per particle slot per run.
    pub kernels: Vec<(&'static str, When, u32, Bytes)>,
    /// Dispatches per step, amortised (the rebuild's are recorded every step, empty or not).
    pub dispatches_per_step: f64,
    /// Pipeline barriers per step, amortised.
    pub barriers_per_step: f64,
    /// Bytes per particle-step, amortised over checks and rebuilds.
    pub bytes_per_particle_step: Bytes,
    /// Fixed seconds per step: dispatches × [`DISPATCH_S`] + the serial replica loops.
    pub fixed_s_per_step: f64,
    /// Seconds per step at `bandwidth`: fixed + streamed bytes / bandwidth.
    pub s_per_step: f64,
    /// Particle-steps per second N·B / s_per_step.
    pub particle_steps_per_s: f64,
}

/// Predict `c` at `bandwidth` bytes/s.
pub fn predict(c: &CostInputs, bandwidth: f64) -> Prediction {
    let s = Sizes::of(c);
    let mut kernels = Vec::new();
    let (mut dispatches, mut barriers) = (0.0, 0.0);
    let mut bytes = Bytes::default();
    for k in KERNELS.iter().filter(|k| runs(k, c)) {
        let b = kernel_bytes(k, c, &s);
        let d = kernel_dispatches(k, &s);
        // Dispatches recorded per step, and how often their bytes move per step.
        let (recorded, moved) = match k.when {
            When::Step if k.name == "force_kick_drift" => {
                (1.0 - 1.0 / c.check_every, 1.0 - 1.0 / c.check_every)
            }
            When::Step => (1.0, 1.0),
            When::Check => (1.0 / c.check_every, 1.0 / c.check_every),
            When::Rebuild => (1.0, 1.0 / s.steps_per_rebuild),
        };
        dispatches += recorded * f64::from(d);
        if writes_anything(k) {
            barriers += recorded * f64::from(d);
        }
        bytes.add(b, moved);
        kernels.push((k.name, k.when, d, b));
    }
    let serial =
        SERIAL_REPLICA_S * c.replicas as f64 * (1.0 + f64::from(c.cpp_gate)) / c.check_every;
    let fixed = dispatches * DISPATCH_S + serial;
    let slots = (c.n * c.replicas) as f64;
    let s_per_step = fixed + slots * bytes.streamed() / bandwidth;
    Prediction {
        inputs: *c,
        sizes: s,
        kernels,
        dispatches_per_step: dispatches,
        barriers_per_step: barriers,
        bytes_per_particle_step: bytes,
        fixed_s_per_step: fixed,
        s_per_step,
        particle_steps_per_s: slots / s_per_step,
    }
}

/// The smallest value of `grow(k)`'s size, k = 1, 2, …, up to `limit`, whose prediction reaches
/// `rate` particle-steps/s; `None` if none does.
pub fn smallest_reaching(
    rate: f64,
    limit: usize,
    bandwidth: f64,
    grow: impl Fn(usize) -> CostInputs,
) -> Option<usize> {
    // Rates grow with size here (the fixed cost is shared), so a doubling search then a bisection.
    let reaches = |k: usize| predict(&grow(k), bandwidth).particle_steps_per_s >= rate;
    let mut hi = 1;
    while !reaches(hi) {
        hi *= 2;
        if hi > limit {
            return None;
        }
    }
    let mut lo = hi / 2;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if reaches(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Issue 18's goal: particle-steps/s at N = 10⁶ in f32.
pub const GOAL_RATE: f64 = 2e9;
/// Issue 18's goal for batches: of [`GOAL_RATE`], with replicas of this many spheres.
pub const GOAL_BATCH_FRACTION: f64 = 0.5;
/// The batch replicas' size.
pub const GOAL_BATCH_N: usize = 2096;

/// The text of `bench --cost-model` for one (φ, ε, S, precision) and the given N (one replica
/// each) and replica counts (of [`GOAL_BATCH_N`] spheres).
pub fn report(
    phi: f64,
    softness: f64,
    steps_per_contact: f64,
    real_bytes: u64,
    ns: &[usize],
    batches: &[usize],
) -> String {
    use std::fmt::Write;
    let precision = if real_bytes == 4 { "f32" } else { "f64" };
    let mut out = String::new();
    let at = |n, b| CostInputs::new(n, b, phi, softness, steps_per_contact, real_bytes);
    let _ = writeln!(
        out,
        "dem-gpu cost model (fused path; phi = {phi}, softness = {softness}, S = \
         {steps_per_contact}, {precision}; bandwidth {:.2} TB/s, {:.1} us per dispatch and \
         barrier, {:.1} us per replica per check): a prediction, not a measurement",
        H100_BANDWIDTH / 1e12,
        DISPATCH_S * 1e6,
        SERIAL_REPLICA_S * 1e6
    );
    let first = predict(
        &at(ns.first().copied().unwrap_or(1_000_000), 1),
        H100_BANDWIDTH,
    );
    let _ = writeln!(
        out,
        "bytes per particle slot per run of each kernel (N = {}; streamed read + written, \
         gathered):",
        first.inputs.n
    );
    let _ = writeln!(
        out,
        "  {:<17} {:<8} {:>10} {:>9} {:>9} {:>9}",
        "kernel", "when", "dispatches", "read", "written", "gathered"
    );
    for (name, when, d, b) in &first.kernels {
        let _ = writeln!(
            out,
            "  {:<17} {:<8} {:>10} {:>9.1} {:>9.1} {:>9.1}",
            name,
            format!("{when:?}").to_lowercase(),
            d,
            b.streamed_read,
            b.streamed_written,
            b.gathered_read + b.gathered_written
        );
    }
    let _ = writeln!(
        out,
        "  {:>10} {:>3} {:>8} {:>6} {:>8} {:>8} {:>10} {:>11} {:>10} {:>12}",
        "N",
        "B",
        "skin",
        "list",
        "steps/rb",
        "disp/st",
        "barrier/st",
        "B/part-step",
        "fixed us",
        "part-steps/s"
    );
    let line = |out: &mut String, p: &Prediction| {
        let _ = writeln!(
            out,
            "  {:>10} {:>3} {:>8.3} {:>6.2} {:>8.0} {:>8.2} {:>10.2} {:>11.1} {:>10.1} {:>12.3e}",
            p.inputs.n,
            p.inputs.replicas,
            p.sizes.skin,
            p.sizes.list_entries,
            p.sizes.steps_per_rebuild,
            p.dispatches_per_step,
            p.barriers_per_step,
            p.bytes_per_particle_step.streamed(),
            p.fixed_s_per_step * 1e6,
            p.particle_steps_per_s
        );
    };
    for &n in ns {
        line(&mut out, &predict(&at(n, 1), H100_BANDWIDTH));
    }
    for &b in batches {
        line(&mut out, &predict(&at(GOAL_BATCH_N, b), H100_BANDWIDTH));
    }
    let n_goal = smallest_reaching(GOAL_RATE, 1 << 26, H100_BANDWIDTH, |n| at(n, 1));
    let b_goal = smallest_reaching(
        GOAL_RATE * GOAL_BATCH_FRACTION,
        1 << 16,
        H100_BANDWIDTH,
        |b| at(GOAL_BATCH_N, b),
    );
    let show = |v: Option<usize>| {
        v.map_or("never (below the goal at any size)".into(), |v| {
            v.to_string()
        })
    };
    let _ = writeln!(
        out,
        "goal {GOAL_RATE:.0e} particle-steps/s: predicted from N = {} (one replica); {:.0e} with \
         replicas of {GOAL_BATCH_N}: from B = {}",
        show(n_goal),
        GOAL_RATE * GOAL_BATCH_FRACTION,
        show(b_goal)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernel(name: &str) -> &'static KernelCost {
        KERNELS.iter().find(|k| k.name == name).expect("modelled")
    }

    #[test]
    fn force_kick_drift_bytes_are_the_shaders_accesses_times_the_element_sizes() {
        // force_kick_drift.wgsl with DRIFT, per particle: reads positions[i], velocities[i],
        // position_at_build[i] (3 vec4<real>), its list (u32 per entry, in 32-byte sectors),
        // positions[j] per entry and velocities[j] per contact (gathers); writes positions_out[i]
        // and velocities_out[i] (2 vec4<real>).
        for (real_bytes, vec4) in [(4_u64, 16.0), (8, 32.0)] {
            let c = CostInputs::new(100_000, 1, 0.15, 0.01, 30.0, real_bytes);
            let s = Sizes::of(&c);
            let b = kernel_bytes(kernel("force_kick_drift"), &c, &s);
            let list = (4.0 * s.list_entries / 32.0).ceil() * 32.0;
            assert_eq!(b.streamed_read, 3.0 * vec4 + list);
            assert_eq!(b.streamed_written, 2.0 * vec4);
            let gathered = vec4 * s.list_entries + vec4 * s.contacts;
            assert!((b.gathered_read - gathered).abs() < 1e-9 * gathered);
            assert_eq!(b.gathered_written, 0.0);
        }
    }

    #[test]
    fn reorder_moves_every_per_particle_buffer_twice() {
        // reorder.wgsl: index, 3 vec4 and 3 four-byte words read, the same written, per dispatch;
        // two dispatches per rebuild. f32: (4 + 48 + 12) read, 60 written, times 2.
        let c = CostInputs::new(10_000, 1, 0.15, 0.01, 30.0, 4);
        let s = Sizes::of(&c);
        let b = kernel_bytes(kernel("reorder"), &c, &s);
        assert_eq!(b.streamed_read, 2.0 * (4.0 + 48.0 + 12.0));
        assert_eq!(b.streamed_written, 2.0 * 60.0);
        assert_eq!(kernel_dispatches(kernel("reorder"), &s), 2);
    }

    #[test]
    fn sizes_follow_the_engine_rules() {
        // N = 10⁶, φ = 0.15: L = (N·π/(6φ))^(1/3) = 151.7; the default skin at ε = 0.01, S = 30
        // is 3.45·√(dt/n) with dt = t_c/S, t_c = ε/ν_E. Cells of side ≥ 1 + skin.
        let c = CostInputs::new(1_000_000, 1, 0.15, 0.01, 30.0, 4);
        let s = Sizes::of(&c);
        let density = 0.9 / std::f64::consts::PI;
        let l = (1e6 / density).cbrt();
        assert!((l - 151.7).abs() < 0.1, "{l}");
        let side = (l / (1.0 + s.skin)).floor();
        assert_eq!(s.cells_per_replica, side.powi(3));
        // 2.9·10⁶ cells: 256 → 11 200 → 44 → 1 block, three levels.
        assert_eq!(s.scan_levels, 3);
        // 245 partials fit one workgroup of 256: one reduce_final pass.
        assert_eq!(s.reduce_final_passes, 1);
        // One in 10⁶ Maxwell speeds exceeds about 5.3 (N·P(|v| > v) = 1).
        let v = expected_max_speed(1e6);
        assert!((5.0..5.6).contains(&v), "{v}");
    }

    #[test]
    fn the_step_counts_the_dispatches_that_submit_block_records() {
        // Per step: rebuild_test, the rebuild (cell_count 1, cell_scan 2L − 1, cell_scatter 2,
        // cell_rank 1, reorder 2, neighbour_build 1: 2L + 6) and force_kick_drift or force_kick;
        // per check
        // (1 in 10 steps): kick_drift, reduce_particles, the reduce_final passes, rescale,
        // cpp_gate.
        let c = CostInputs::new(1_000_000, 1, 0.15, 0.01, 30.0, 4);
        let p = predict(&c, H100_BANDWIDTH);
        let l = f64::from(p.sizes.scan_levels);
        let per_check = 1.0 + 1.0 + f64::from(p.sizes.reduce_final_passes) + 1.0 + 1.0;
        let expected = 1.0 + (2.0 * l + 6.0) + 1.0 + per_check / 10.0;
        assert!(
            (p.dispatches_per_step - expected).abs() < 1e-12,
            "{}",
            p.dispatches_per_step
        );
        assert_eq!(p.barriers_per_step, p.dispatches_per_step);
        // The rate is what the two terms give.
        let t = p.dispatches_per_step * DISPATCH_S
            + SERIAL_REPLICA_S * 2.0 / 10.0
            + 1e6 * p.bytes_per_particle_step.streamed() / H100_BANDWIDTH;
        assert!((p.particle_steps_per_s - 1e6 / t).abs() < 1e-6 * p.particle_steps_per_s);
    }

    #[test]
    fn the_goal_search_finds_the_first_size_that_reaches_the_rate() {
        let at = |n| CostInputs::new(n, 1, 0.15, 0.01, 30.0, 4);
        let n = smallest_reaching(GOAL_RATE, 1 << 26, H100_BANDWIDTH, at).expect("reached");
        assert!(predict(&at(n), H100_BANDWIDTH).particle_steps_per_s >= GOAL_RATE);
        assert!(predict(&at(n - 1), H100_BANDWIDTH).particle_steps_per_s < GOAL_RATE);
    }
}
