//! The CPU soft-sphere engine (dem-cpu): the kernels of the WGSL engine (dem-gpu) run on rayon, one
//! file per kernel with the shader's name, and the host logic that sequences them.
//!
//! One step (velocity Verlet, DESIGN §4), as the kernels run it ([`DemCpu::step`], the mirror of
//! dem-gpu kernel by kernel):
//! 1. [`integrate::kick_drift`]: v_{n+½} = v_n + F_n dt/2, x_{n+1} = wrap(x_n + v_{n+½} dt);
//! 2. [`reduce::reduce_max_speed_sq`]; if the rebuild bound passes half the skin (below),
//!    rebuild: [`cell_count`](cell_count::cell_count) → [`cell_scan`](cell_scan::cell_scan) →
//!    [`cell_scatter`](cell_scatter::cell_scatter) → [`reorder`](reorder::gather) (every
//!    per-particle buffer into cell order; `particle_id` remembers who is where) →
//!    [`half_stencil_build`](neighbour_build::half_stencil_build) (the lists of the GPU's
//!    [`neighbour_build`](neighbour_build::neighbour_build), as sets, from half the search; on a
//!    list overflow, grow the capacity and build again) → [`pack_pairs`](pack_pairs::pack_pairs);
//! 3. [`contact_forces`](contact_forces::contact_forces): F_{n+1} from x_{n+1} and v_{n+½}, contacts,
//!    new collisions, overlaps;
//! 4. [`integrate::kick`]: v_{n+1} = v_{n+½} + F_{n+1} dt/2.
//!
//! [`DemCpu::advance`], what runs use, does the same in one pass per step: 3, 4 and the next
//! step's 1 fused ([`force_kick_drift`](force_kick_drift::force_kick_drift)) over the packed
//! lists, with the same arithmetic in the same order, so its result is bit for bit that of
//! [`DemCpu::step`] (tested). Measured on one thread (`examples/dem_kernel_times.rs`, N = 19 652,
//! φ = 0.15, ε = 0.048, f64, load 3–5): 3.3–3.7·10⁷ particle-steps per CPU second kernel by
//! kernel, 5.1–5.8·10⁷ fused.
//!
//! Every [`DemConfig::check_every`] steps [`reduce::reduce_particles`] + [`reduce::reduce_final`]
//! give the kinetic energy, momentum, contact and collision counts and the largest overlap; a NaN
//! or an overlap beyond [`MAX_OVERLAP`] stops the run with an error naming the option to change,
//! and velocities are rescaled to T0 ([`integrate::rescale`]), which keeps the softness
//! ε = t_c/t_E fixed (t_E ∝ 1/√T) while the cumulative factor keeps physical time and temperature.
//!
//! Buffers are allocated once, in [`DemCpu::with_law`]; a step allocates nothing. The one exception
//! is a neighbour-list overflow, which grows the list capacity (the GPU host does the same on its
//! overflow flag); the initial capacity is twice the expected count plus 16, so after the first
//! build that is rare.
//!
//! ## Default skin and rebuild policy (measured)
//! Policy: the lists are rebuilt when a bound on every particle's distance from its position at
//! the last build passes half the skin, tested every step (two particles closing from both sides
//! need skin/2 each). The bound is Σ_steps max_j |v_j|·dt ≥ |Σ_steps v_i·dt| for every i: one
//! max-reduction of |v|² per step, which the fused pass computes on the fly, instead of a
//! per-particle displacement read and written every step (that stream was a third of the fused
//! pass at N = 2·10⁵, where the buffers leave the cache). Between rebuilds (tens of steps) a
//! particle flies free (its mean free time is S/ε ≈ 10³ steps), so the fastest particle's path
//! is nearly the largest displacement and the bound rebuilds about as often (measured: 47 against
//! 48 rebuilds in 2000 steps at N = 19 652, φ = 0.15; 195 against 196 in 10⁴ at N = 2048,
//! φ = 0.05). A fixed rebuild interval would need the same bound plus a margin and cannot
//! guarantee no lost pair. (`kick_drift` still accumulates the per-particle displacement: it is
//! the mirror of dem-gpu's kernel, whose rebuild flag uses it.)
//!
//! Skin: the best skin grows with the distance a particle moves per step and shrinks with the
//! density (a rebuild costs about 7 steps at N = 2096; a longer list costs every step in
//! proportion to n·(d + skin)³), so it is not one number. Measured (2026-12-14, 1 thread of a
//! shared 2-core Xeon, best of 3 × 12 rounds × 300 steps with the skins interleaved; N = 2096,
//! e = 0.4, S = 50, f64; µs per step and, in brackets, steps per rebuild; the command is the
//! ignored test `measure_time_per_step_against_skin` in tests/all/dem_cpu.rs):
//!
//! | skin | φ=0.05 ε=0.01 | φ=0.15 ε=0.01 | φ=0.05 ε=0.1 | φ=0.15 ε=0.1 |
//! |------|---------------|---------------|--------------|--------------|
//! | 0.05 | 30.8 (21)     | 25.1 (92)     | 95.5 (3)     | 61.5 (8)     |
//! | 0.1  | 26.7 (41)     | 25.3 (180)    | 72.0 (5)     | 49.2 (16)    |
//! | 0.15 | 25.5 (61)     | 27.7 (277)    | 63.4 (7)     | 46.6 (24)    |
//! | 0.2  | 25.8 (82)     | 28.5 (360)    | 57.3 (9)     | 46.1 (31)    |
//! | 0.3  | 26.8 (120)    | 33.7 (600)    | 53.8 (13)    | 47.9 (47)    |
//! | 0.4  | 28.1 (157)    | 40.2 (720)    | 50.9 (17)    | 53.3 (62)    |
//! | 0.6  | 31.6 (240)    | 53.6 (1200)   | 51.0 (25)    | 64.9 (92)    |
//! | auto | 25.7 (73) s=0.180 | 25.2 (97) s=0.052 | 50.1 (23) s=0.569 | 45.9 (26) s=0.165 |
//!
//! Minimising rebuild cost ∝ v·dt/s plus list cost ∝ n·(1 + s)³ gives s² ∝ v·dt/n for small s,
//! so the default is [`auto_skin`]: s = 3.45·√(√T0·dt/n), fitted to the φ = 0.05, ε = 0.01
//! optimum (0.18) and consistent with φ = 0.15 (0.05); the two ε = 0.1 columns were predicted
//! (0.57, 0.16) before they were measured. In all four the default is within 1% of the column's
//! best time, where any single fixed skin loses 10–25% in some column. (f32 runs at the same
//! speed on the CPU: the code is scalar.) The table predates the fused pass, which made a list
//! entry cheaper; rechecked on the fused path at the LAMMPS comparison's systems
//! (`SKIN=… examples/dem_kernel_times`, per CPU second, load 3.5–5): N = 2048, φ = 0.05,
//! ε = 0.036: auto (0.34) 6.8–7.1·10⁷, 0.5 6.2·10⁷, 0.7 4.3·10⁷; N = 19 652, φ = 0.15, ε = 0.048:
//! auto (0.11) 5.1–5.5·10⁷, 0.2 5.4·10⁷, 0.3 3.7·10⁷. The default stays.

#[cfg(target_arch = "x86_64")]
mod avx2;
pub mod cell_count;
pub mod cell_scan;
pub mod cell_scatter;
pub mod contact_forces;
pub mod force_kick_drift;
pub mod integrate;
pub mod neighbour_build;
pub mod pack_pairs;
pub mod reduce;
pub mod reorder;

use crate::dem::calibration::CalibrationError;
use crate::dem::contact_law::{SpringDashpot, DIAMETER};
use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{from_dvec3, to_dvec3, wrap1, Real, Vec4};
use crate::dem::setup::RunSetup;
use crate::state::ParticleState;

use cell_scan::ScanScratch;
use force_kick_drift::{PackedPairs, Then};
use reduce::{max_of, workgroups, Reduction};

/// The default softness ε = t_c/t_E of `run` and `bench` (`--softness`), chosen from the trade
/// (BENCHMARKS.md, "The trade: Pareto front"; docs/trade/trade.md): at N = 2096, φ = 0.05,
/// e = 0.4, pooled over S, ε = 0.01 is −0.7% in the Haff rate (−0.5% for S ≤ 50) and −0.2% in
/// the collision frequency ν against edmd, where ε = 0.03 is a resolved −0.8% in both (ν's
/// deficit repeats in both engines and both runs) and ε = 0.1 −3%; ε ≤ 0.003 gains < 0.4% for
/// 3× the cost. The trade's own cheapest-within-2% rule picks ε = 0.03; the default keeps
/// ε = 0.01 for ν, the clock of every observable.
pub const DEFAULT_SOFTNESS: f64 = 0.01;

/// The default steps per contact S of `run`, `scan` and `bench` (`--steps-per-contact`), from two
/// measurements. The trade (BENCHMARKS.md, "The trade: Pareto front"; docs/trade/trade.md) and
/// the S sweep at ε = 0.01 (BENCHMARKS.md, "Against S"): S = 10…100 made no resolved difference
/// to the Haff rate, a2 or the collision frequency (the calibration fixes the phase-mean
/// restitution at every S ≥ 6), and the cost is ∝ S. The extremes (docs/extremes.md,
/// [`crate::dem::calibration::MAX_RELATIVE_PHASE_SPREAD`]): the realised restitution of a single
/// collision spreads over the contact phase ∝ 1/S, and the least S that keeps that spread within
/// ±12.5% is 26 at e = 0.05 and 25 at e = 0.999 (9–16 in between). S = 30 is the round value
/// above both: quiet at every e from 0.05 to 0.999 and 1.7× cheaper than the earlier 50. (The
/// trade alone would allow 20, which warns at the extreme e.) The engine's own
/// [`DemConfig::default`] keeps S = 50, the setting of the kernel-level tests.
pub const DEFAULT_STEPS_PER_CONTACT: f64 = 30.0;

/// A fixed skin (units of d) for tests and explicit setups: the measured optimum at φ = 0.05,
/// ε = 0.01, S = 50. Runs from a [`DemConfig`] use [`auto_skin`] unless a skin is given.
pub const DEFAULT_SKIN: f64 = 0.2;

/// Coefficient of [`auto_skin`], fitted to the measured best skin 0.18 at φ = 0.05, ε = 0.01,
/// S = 50 (dt = 2.60e-4, n = 0.0955): 0.18/√(2.60e-4/0.0955).
pub const AUTO_SKIN_COEFFICIENT: f64 = 3.45;

/// The default skin (units of d) for time step `dt`, number density `n` (per d³) and temperature
/// `t0`: 3.45·√(√T0·dt/n), clamped to [0.05, 1]. See the module documentation for the measurement.
pub fn auto_skin(dt: f64, n: f64, t0: f64) -> f64 {
    (AUTO_SKIN_COEFFICIENT * (t0.sqrt() * dt / n).sqrt()).clamp(0.05, 1.0)
}

/// Largest overlap accepted, as a fraction of d. A head-on pair at 8√T0 (a one-in-10⁶ tail speed)
/// overlaps by 8√T0·t_c/π times 0.69 at e = 0.4 (1 at e → 1): 0.23 d (0.33 d) at ε = 0.1,
/// φ = 0.05, the softest setting the validation uses, so 0.4 d is outside normal operation there
/// and still well before spheres pass through each other. At lower φ the same ε means a longer
/// t_c and larger overlaps, and this stop is what tells the user to lower `--softness`.
pub const MAX_OVERLAP: f64 = 0.4;

/// Settings of a dem-cpu run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemConfig {
    /// Coefficient of restitution e ∈ (0, 1].
    pub e: f64,
    /// Softness ε = t_c/t_E at T0 (`--softness`).
    pub softness: f64,
    /// Steps per contact S: dt = t_c/S (`--steps-per-contact`).
    pub steps_per_contact: f64,
    /// Neighbour-list skin in units of d; `None` picks [`auto_skin`].
    pub skin: Option<f64>,
    /// The temperature the run starts at and is rescaled to.
    pub t0: f64,
    /// Rescale velocities to T0 at each check (false: let the gas cool, for tests of Haff's law
    /// in physical time and of energy conservation).
    pub rescale: bool,
    /// Steps between checks (reductions, NaN/overlap checks, rescaling). T falls by about
    /// (1−e²)/3·ε/S per step, 5.6e-5 at e = 0.4, ε = 0.01, S = 50, so 10 steps keep T within
    /// 6e-4 of T0.
    pub check_every: u64,
}

impl Default for DemConfig {
    fn default() -> Self {
        Self {
            e: 0.4,
            softness: 0.01,
            steps_per_contact: 50.0,
            skin: None,
            t0: 1.0,
            rescale: true,
            check_every: 10,
        }
    }
}

/// Failures of the soft-sphere engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// The contact law could not be calibrated.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The box cannot hold the cell grid with a unique nearest image.
    #[error("the box side {box_length} is below twice the neighbour radius {list_radius} (d + skin): use a larger --n or --l-over-d")]
    BoxTooSmall {
        /// Box side L.
        box_length: f64,
        /// d + skin.
        list_radius: f64,
    },
    /// A non-positive skin or time step.
    #[error("{option}: {value} must be positive and finite")]
    NonPositive {
        /// The option at fault.
        option: &'static str,
        /// Its value.
        value: f64,
    },
    /// NaN or infinity in the velocities or overlaps.
    #[error("the state became NaN or infinite at step {step}: the time step is too large for the contact, raise --steps-per-contact")]
    NonFinite {
        /// The step at which it was found.
        step: u64,
    },
    /// Overlaps beyond [`MAX_OVERLAP`]·d.
    #[error("an overlap of {overlap:.3} d at step {step} exceeds {MAX_OVERLAP} d: the springs are too soft, lower --softness (or raise --steps-per-contact)")]
    OverlapRunaway {
        /// The step at which it was found.
        step: u64,
        /// The largest overlap (units of d).
        overlap: f64,
    },
}

/// The positions of `state` in precision `R`, wrapped into [0, L)³ (the engines' initial
/// position buffer, in the state's particle order).
pub fn initial_positions<R: Real>(state: &ParticleState, sim: &SimParams<R>) -> Vec<Vec4<R>> {
    let l = state.box_length;
    // Wrap in f64 first (a `--from` dump may hold unwrapped positions), then again in R (a
    // coordinate just below L can round to L).
    state
        .positions
        .iter()
        .map(|&x| {
            let p = from_dvec3::<R>(crate::state::wrap_position(x, l));
            let l_r = sim.box_length;
            [
                wrap1(p[0], l_r),
                wrap1(p[1], l_r),
                wrap1(p[2], l_r),
                R::ZERO,
            ]
        })
        .collect()
}

/// Every per-run buffer of the engine, in the layout the GPU buffers will have. Allocated once.
#[derive(Debug, Clone)]
pub struct DemBuffers<R> {
    /// Positions in [0, L)³.
    pub positions: Vec<Vec4<R>>,
    /// Velocities (v_n between steps, v_{n+½} inside).
    pub velocities: Vec<Vec4<R>>,
    /// Contact forces F_n.
    pub forces: Vec<Vec4<R>>,
    /// Positions at the last neighbour-list build.
    pub position_at_build: Vec<Vec4<R>>,
    /// Displacement since the last build (Σ v·dt, unwrapped).
    pub displacement: Vec<Vec4<R>>,
    /// Squared displacement since the last build.
    pub displacement_sq: Vec<R>,
    /// Cell of each particle.
    pub cell_of: Vec<u32>,
    /// Slot of each particle within its cell.
    pub cell_slot: Vec<u32>,
    /// Particles per cell.
    pub cell_counts: Vec<u32>,
    /// First sorted slot of each cell; one longer than the cells (the last entry is N).
    pub cell_start: Vec<u32>,
    /// Slots (before the spatial sort) in cell order: the gather source of each sorted slot.
    pub sorted_index: Vec<u32>,
    /// True neighbour count per particle (may exceed the capacity: overflow).
    pub neighbour_count: Vec<u32>,
    /// Scratch of the fast build: each list's forward count ([`neighbour_build::half_stencil_build`]).
    pub forward_count: Vec<u32>,
    /// Neighbour lists, `max_neighbours` per particle.
    pub neighbours: Vec<u32>,
    /// The lists packed per workgroup (dem-cpu's fast path, [`pack_pairs`]): partner slots.
    pub pair_partner: Vec<u32>,
    /// The owner of each packed pair: its slot within the workgroup.
    pub pair_owner: Vec<u8>,
    /// Packed pairs per workgroup.
    pub pair_count: Vec<u32>,
    /// Current contacts per particle.
    pub contacts: Vec<u32>,
    /// Collisions per particle since the start (each collision counts for both partners).
    pub collisions: Vec<u32>,
    /// Largest overlap per particle since the last reduction.
    pub max_overlap: Vec<R>,
    /// The particle (index in the state the engine was made from) held in each slot.
    pub particle_id: Vec<u32>,
    /// Back buffers of the spatial sort, swapped with the front ones after each gather.
    pub back: ParticleBackBuffers<R>,
    /// One reduction partial per workgroup.
    pub partials: Vec<Reduction<R>>,
    /// One max-displacement partial per workgroup.
    pub displacement_partials: Vec<R>,
    /// Scratch of the blocked scan.
    pub scan: ScanScratch,
}

/// The destinations of the spatial sort's gathers, one per per-particle buffer.
#[derive(Debug, Clone)]
pub struct ParticleBackBuffers<R> {
    /// Positions.
    pub positions: Vec<Vec4<R>>,
    /// Velocities.
    pub velocities: Vec<Vec4<R>>,
    /// Forces.
    pub forces: Vec<Vec4<R>>,
    /// Contacts.
    pub contacts: Vec<u32>,
    /// Collisions.
    pub collisions: Vec<u32>,
    /// Largest overlaps.
    pub max_overlap: Vec<R>,
    /// Particle ids.
    pub particle_id: Vec<u32>,
}

/// Which neighbour build fills the lists ([`DemBuffers::build_lists`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ListBuild {
    /// [`neighbour_build::neighbour_build`], the GPU kernel's mirror.
    Mirror,
    /// [`neighbour_build::half_stencil_build`], the engine's: the same pairs from half the
    /// search, in another order.
    HalfStencil,
}

impl<R: Real> DemBuffers<R> {
    /// Fill the neighbour lists of these buffers (cell-sorted positions and cell starts in;
    /// counts, lists, positions at build and zeroed displacements out) with `build`.
    pub fn build_lists(
        &mut self,
        grid: &GridParams,
        sim: &SimParams<R>,
        simd: force_kick_drift::Simd,
        build: ListBuild,
    ) {
        match build {
            ListBuild::Mirror => neighbour_build::neighbour_build(
                grid,
                sim,
                &self.positions,
                &self.cell_start,
                &mut self.neighbour_count,
                &mut self.neighbours,
                &mut self.position_at_build,
                &mut self.displacement,
                simd,
            ),
            ListBuild::HalfStencil => neighbour_build::half_stencil_build(
                grid,
                sim,
                &self.positions,
                &self.cell_start,
                &mut self.neighbour_count,
                &mut self.neighbours,
                &mut self.position_at_build,
                &mut self.displacement,
                simd,
                &mut self.forward_count,
            ),
        }
    }

    /// The unfused force pass ([`contact_forces::contact_forces`]) on these buffers, over each
    /// particle's own list.
    pub fn contact_forces(&mut self, grid: &GridParams, sim: &SimParams<R>) {
        contact_forces::contact_forces(
            grid,
            sim,
            &self.positions,
            &self.velocities,
            &self.neighbour_count,
            &self.neighbours,
            &mut self.forces,
            &mut self.contacts,
            &mut self.collisions,
            &mut self.max_overlap,
        );
    }

    /// One fused pass ([`force_kick_drift::force_kick_drift`]) on these buffers: reads the front
    /// positions and velocities and the packed lists, writes the back pair (which the caller
    /// swaps in), the forces, counters and partials.
    pub fn force_kick_drift(
        &mut self,
        grid: &GridParams,
        sim: &SimParams<R>,
        then: Then,
        simd: force_kick_drift::Simd,
    ) {
        force_kick_drift::force_kick_drift(
            grid,
            sim,
            &self.positions,
            &self.velocities,
            PackedPairs {
                partner: &self.pair_partner,
                owner: &self.pair_owner,
                count: &self.pair_count,
            },
            &mut self.back.positions,
            &mut self.back.velocities,
            &mut self.forces,
            &mut self.contacts,
            &mut self.collisions,
            &mut self.max_overlap,
            &mut self.displacement_partials,
            &mut self.partials,
            then,
            simd,
        );
    }

    /// The capacity of every buffer, in a fixed order (tests check that steps leave it unchanged).
    pub fn capacities(&self) -> Vec<usize> {
        vec![
            self.positions.capacity(),
            self.velocities.capacity(),
            self.forces.capacity(),
            self.position_at_build.capacity(),
            self.displacement.capacity(),
            self.displacement_sq.capacity(),
            self.cell_of.capacity(),
            self.cell_slot.capacity(),
            self.cell_counts.capacity(),
            self.cell_start.capacity(),
            self.sorted_index.capacity(),
            self.neighbour_count.capacity(),
            self.neighbours.capacity(),
            self.pair_partner.capacity(),
            self.pair_owner.capacity(),
            self.pair_count.capacity(),
            self.contacts.capacity(),
            self.collisions.capacity(),
            self.max_overlap.capacity(),
            self.particle_id.capacity(),
            self.back.positions.capacity(),
            self.back.velocities.capacity(),
            self.back.forces.capacity(),
            self.back.contacts.capacity(),
            self.back.collisions.capacity(),
            self.back.max_overlap.capacity(),
            self.back.particle_id.capacity(),
            self.partials.capacity(),
            self.displacement_partials.capacity(),
            self.scan.capacity(),
        ]
    }
}

/// The CPU soft-sphere engine in precision `R`.
#[derive(Debug, Clone)]
pub struct DemCpu<R: Real> {
    setup: RunSetup<R>,
    buffers: DemBuffers<R>,
    steps: u64,
    rebuilds: u64,
    /// Bound on every particle's distance from its position at the last build (see
    /// [`Self::moved_past_half_skin`]).
    drift_bound: f64,
    /// The fused pass's instruction set, detected once.
    simd: force_kick_drift::Simd,
    capacity_growths: u64,
    log_velocity_scale: f64,
    physical_time: f64,
    last: Reduction<R>,
}

impl<R: Real> DemCpu<R> {
    /// An engine for `state` with the calibrated law of `config` (t_c from the softness at the
    /// state's φ and T0, γ calibrated in precision `R`).
    pub fn new(state: &ParticleState, config: &DemConfig) -> Result<Self, DemError> {
        Self::from_setup(state, RunSetup::calibrated(state, config)?)
    }

    /// An engine for `state` with an explicit law and time step (tests, and `--from` restarts
    /// that carry their own law). No rescaling until [`Self::set_rescaling`].
    pub fn with_law(
        state: &ParticleState,
        law: SpringDashpot,
        dt: f64,
        skin: f64,
    ) -> Result<Self, DemError> {
        Self::from_setup(state, RunSetup::with_law(state, law, dt, skin)?)
    }

    /// An engine for `state` with `setup` (made for this state).
    pub fn from_setup(state: &ParticleState, setup: RunSetup<R>) -> Result<Self, DemError> {
        let (grid, sim) = (setup.grid, setup.sim);
        let n = grid.n as usize;
        let (n_cells, max_neighbours) = (grid.n_cells, grid.max_neighbours);
        let positions = initial_positions(state, &sim);
        let velocities: Vec<Vec4<R>> = state.velocities.iter().map(|&v| from_dvec3(v)).collect();
        let wg = workgroups(n);
        let buffers = DemBuffers {
            positions,
            velocities,
            forces: vec![[R::ZERO; 4]; n],
            position_at_build: vec![[R::ZERO; 4]; n],
            displacement: vec![[R::ZERO; 4]; n],
            displacement_sq: vec![R::ZERO; n],
            cell_of: vec![0; n],
            cell_slot: vec![0; n],
            cell_counts: vec![0; n_cells as usize],
            cell_start: vec![0; n_cells as usize + 1],
            sorted_index: vec![0; n],
            neighbour_count: vec![0; n],
            forward_count: vec![0; n],
            neighbours: vec![0; n * max_neighbours as usize],
            pair_partner: vec![0; n * max_neighbours as usize],
            pair_owner: vec![0; n * max_neighbours as usize],
            pair_count: vec![0; wg],
            contacts: vec![0; n],
            collisions: vec![0; n],
            max_overlap: vec![R::ZERO; n],
            particle_id: (0..n as u32).collect(),
            back: ParticleBackBuffers {
                positions: vec![[R::ZERO; 4]; n],
                velocities: vec![[R::ZERO; 4]; n],
                forces: vec![[R::ZERO; 4]; n],
                contacts: vec![0; n],
                collisions: vec![0; n],
                max_overlap: vec![R::ZERO; n],
                particle_id: vec![0; n],
            },
            partials: vec![Reduction::default(); wg],
            displacement_partials: vec![R::ZERO; wg],
            scan: ScanScratch::new(n_cells as usize),
        };
        let mut engine = Self {
            setup,
            buffers,
            steps: 0,
            rebuilds: 0,
            drift_bound: 0.0,
            simd: force_kick_drift::Simd::detect(),
            capacity_growths: 0,
            log_velocity_scale: 0.0,
            physical_time: 0.0,
            last: Reduction::default(),
        };
        // Forces at t = 0 (no collision is counted for pairs already overlapping at the start:
        // their previous separation is computed from v_0 like any other step's).
        engine.rebuild();
        engine.forces_pass();
        engine.buffers.collisions.fill(0);
        engine.reduce();
        Ok(engine)
    }

    /// Set the neighbour-list capacity per particle and rebuild (growing it again if the lists
    /// need more). An allocation: for tests of the overflow path and for tuning, never per step.
    pub fn set_neighbour_capacity(&mut self, max_neighbours: u32) {
        self.setup.grid.max_neighbours = max_neighbours.max(1);
        let len = self.setup.grid.n as usize * self.setup.grid.max_neighbours as usize;
        self.buffers.neighbours = vec![0; len];
        self.buffers.pair_partner = vec![0; len];
        self.buffers.pair_owner = vec![0; len];
        // The forces of this step stay: the new lists hold the same pairs (a second force pass
        // would count this step's new collisions twice).
        self.rebuild();
    }

    /// Turn rescaling to `t0` at each check on or off.
    pub fn set_rescaling(&mut self, on: bool, t0: f64) {
        self.setup.set_rescaling(on, t0);
    }

    /// One velocity-Verlet step (no checks; see [`Self::advance`]).
    pub fn step(&mut self) {
        let b = &mut self.buffers;
        integrate::kick_drift(
            &self.setup.grid,
            &self.setup.sim,
            &b.forces,
            &mut b.velocities,
            &mut b.positions,
            &mut b.displacement,
            &mut b.displacement_sq,
        );
        let max_v2 = reduce::reduce_max_speed_sq(
            &self.setup.grid,
            &b.velocities,
            &mut b.displacement_partials,
        );
        if self.moved_past_half_skin(max_v2) {
            self.rebuild();
        }
        self.forces_pass();
        let b = &mut self.buffers;
        integrate::kick(
            &self.setup.grid,
            &self.setup.sim,
            &b.forces,
            &mut b.velocities,
        );
        self.steps += 1;
        self.physical_time += self.setup.dt * self.log_velocity_scale.exp();
    }

    /// The rebuild test after a drift whose largest squared speed was `max_v2`: adds the largest
    /// speed times dt to the bound on every particle's distance from its position at the last
    /// build (|Σ v_i dt| ≤ Σ max_j |v_j| dt) and says whether the bound passed half the skin.
    fn moved_past_half_skin(&mut self, max_v2: R) -> bool {
        self.drift_bound += max_v2.to_f64().sqrt() * self.setup.dt;
        self.drift_bound > 0.5 * self.setup.skin
    }

    /// Advance `steps` steps, checking (and rescaling, if on) every `check_every` steps and at the
    /// end. Returns the last reduction.
    ///
    /// The fast path: each step is one fused pass ([`force_kick_drift`]) that also opens the next
    /// step, so between checks a step walks the particles once instead of four times; a step
    /// that a check follows stops at v_{n+1} and runs the check's first reduction pass on the
    /// way, and the step after a check starts with [`integrate::kick_drift_max_speed`] (kick,
    /// drift and the rebuild bound in one pass). The result equals [`Self::step`] repeated, with
    /// [`Self::check`] at the same steps, bit for bit (tested).
    pub fn advance(&mut self, steps: u64) -> Result<Reduction<R>, DemError> {
        // Run the loop on a rayon worker: each kernel's parallel loop is then started from inside
        // the pool instead of being injected from outside and waited for on a lock, which cost
        // about a quarter of a step at N = 2096 on one thread (measured with perf).
        rayon::scope(|_| {
            // True when the last pass already kicked and drifted into the next step.
            let mut opened = false;
            for s in 1..=steps {
                let check_now = s % self.setup.check_every == 0 || s == steps;
                if !opened {
                    let b = &mut self.buffers;
                    integrate::kick_drift_max_speed(
                        &self.setup.grid,
                        &self.setup.sim,
                        &b.forces,
                        &mut b.velocities,
                        &mut b.positions,
                        &mut b.displacement_partials,
                    );
                }
                let max_v2 = max_of(
                    &self.buffers.displacement_partials[..workgroups(self.setup.grid.n as usize)],
                );
                if self.moved_past_half_skin(max_v2) {
                    self.rebuild();
                }
                let then = if check_now {
                    Then::Stop
                } else {
                    Then::KickDrift
                };
                self.buffers
                    .force_kick_drift(&self.setup.grid, &self.setup.sim, then, self.simd);
                let b = &mut self.buffers;
                std::mem::swap(&mut b.velocities, &mut b.back.velocities);
                if then == Then::KickDrift {
                    std::mem::swap(&mut b.positions, &mut b.back.positions);
                }
                opened = then == Then::KickDrift;
                self.steps += 1;
                self.physical_time += self.setup.dt * self.log_velocity_scale.exp();
                if check_now {
                    // The Stop pass ran the reduction's first pass.
                    self.last = reduce::reduce_final(&self.buffers.partials);
                    self.check_reduced()?;
                }
            }
            Ok(self.last)
        })
    }

    /// Advance in blocks of `check_every` steps until the collisions per particle since the start
    /// reach `cpp` (overshooting by less than one block), or `max_steps` steps have been taken in
    /// this call. Returns the steps taken. The clock a run driver needs (DESIGN §1: cpp).
    pub fn advance_to_cpp(&mut self, cpp: f64, max_steps: u64) -> Result<u64, DemError> {
        let mut taken = 0;
        while self.cpp() < cpp && taken < max_steps {
            let block = self.setup.check_every.min(max_steps - taken);
            self.advance(block)?;
            taken += block;
        }
        Ok(taken)
    }

    /// Reduce, stop on NaN or overlap runaway, rescale to T0 if on.
    pub fn check(&mut self) -> Result<Reduction<R>, DemError> {
        self.reduce();
        self.check_reduced()
    }

    /// [`Self::check`] after its reduction (`self.last` is current).
    fn check_reduced(&mut self) -> Result<Reduction<R>, DemError> {
        let r = self.last;
        if !r.finite {
            return Err(DemError::NonFinite { step: self.steps });
        }
        let overlap = r.max_overlap.to_f64() / DIAMETER;
        if overlap > MAX_OVERLAP {
            return Err(DemError::OverlapRunaway {
                step: self.steps,
                overlap,
            });
        }
        if self.setup.rescales_at(self.steps) {
            let t = self.temperature();
            if t > 0.0 {
                let factor = (self.setup.t0 / t).sqrt();
                integrate::rescale(
                    &self.setup.grid,
                    R::from_f64(factor),
                    &mut self.buffers.velocities,
                );
                self.log_velocity_scale += factor.ln();
                // The reduction of the rescaled velocities, without a second pass over them:
                // the sums scale exactly in real arithmetic (round-off apart), and the overlaps
                // were reset by the reduction above, so a second pass would read zeros. (It was
                // one of a check's three passes over the particles.)
                let f = R::from_f64(factor);
                self.last.kinetic_energy = self.last.kinetic_energy * f * f;
                for c in 0..3 {
                    self.last.momentum[c] *= f;
                }
                self.last.max_overlap = R::ZERO;
            }
        }
        Ok(self.last)
    }

    /// Cell binning and neighbour lists (growing the capacity on overflow).
    fn rebuild(&mut self) {
        let b = &mut self.buffers;
        cell_count::clear_counts(&self.setup.grid, &mut b.cell_counts);
        cell_count::cell_count(
            &self.setup.grid,
            &self.setup.sim,
            &b.positions,
            &mut b.cell_of,
            &mut b.cell_slot,
            &mut b.cell_counts,
        );
        cell_scan::cell_scan(&b.cell_counts, &mut b.cell_start, &mut b.scan);
        cell_scatter::cell_scatter(
            &self.setup.grid,
            &b.cell_of,
            &b.cell_slot,
            &b.cell_start,
            &mut b.sorted_index,
        );
        // Spatial sort: gather every per-particle buffer into cell order, then swap.
        let g = &self.setup.grid;
        let k = &b.sorted_index;
        reorder::gather(g, k, &b.positions, &mut b.back.positions);
        reorder::gather(g, k, &b.velocities, &mut b.back.velocities);
        reorder::gather(g, k, &b.forces, &mut b.back.forces);
        reorder::gather(g, k, &b.contacts, &mut b.back.contacts);
        reorder::gather(g, k, &b.collisions, &mut b.back.collisions);
        reorder::gather(g, k, &b.max_overlap, &mut b.back.max_overlap);
        reorder::gather(g, k, &b.particle_id, &mut b.back.particle_id);
        std::mem::swap(&mut b.positions, &mut b.back.positions);
        std::mem::swap(&mut b.velocities, &mut b.back.velocities);
        std::mem::swap(&mut b.forces, &mut b.back.forces);
        std::mem::swap(&mut b.contacts, &mut b.back.contacts);
        std::mem::swap(&mut b.collisions, &mut b.back.collisions);
        std::mem::swap(&mut b.max_overlap, &mut b.back.max_overlap);
        std::mem::swap(&mut b.particle_id, &mut b.back.particle_id);
        loop {
            let b = &mut self.buffers;
            b.build_lists(
                &self.setup.grid,
                &self.setup.sim,
                self.simd,
                ListBuild::HalfStencil,
            );
            // The overflow flag: on the GPU an atomicMax the host reads back.
            let needed = b.neighbour_count.iter().copied().max().unwrap_or(0);
            if needed <= self.setup.grid.max_neighbours {
                break;
            }
            self.setup.grid.max_neighbours = needed + needed / 4 + 4;
            let len = self.setup.grid.n as usize * self.setup.grid.max_neighbours as usize;
            b.neighbours.resize(len, 0);
            b.pair_partner.resize(len, 0);
            b.pair_owner.resize(len, 0);
            self.capacity_growths += 1;
        }
        let b = &mut self.buffers;
        pack_pairs::pack_pairs(
            &self.setup.grid,
            &b.neighbour_count,
            &b.neighbours,
            &mut b.pair_partner,
            &mut b.pair_owner,
            &mut b.pair_count,
        );
        self.rebuilds += 1;
        self.drift_bound = 0.0;
    }

    fn forces_pass(&mut self) {
        self.buffers
            .contact_forces(&self.setup.grid, &self.setup.sim);
    }

    /// Run the reductions now.
    pub fn reduce(&mut self) -> Reduction<R> {
        let b = &mut self.buffers;
        reduce::reduce_particles(
            &self.setup.grid,
            &b.velocities,
            &b.contacts,
            &b.collisions,
            &mut b.max_overlap,
            &mut b.partials,
        );
        self.last = reduce::reduce_final(&b.partials);
        self.last
    }

    /// The last reduction.
    pub fn last_reduction(&self) -> Reduction<R> {
        self.last
    }

    /// Temperature of the last reduction, T = (2 KE − |P|²/N)/(3N) (m = 1), in simulation units.
    pub fn temperature(&self) -> f64 {
        let n = self.setup.grid.n as f64;
        let p = self.last.momentum;
        let p2 = (0..3).map(|c| p[c].to_f64().powi(2)).sum::<f64>();
        (2.0 * self.last.kinetic_energy.to_f64() - p2 / n) / (3.0 * n)
    }

    /// Physical temperature: the simulated one undone by the cumulative rescale factor.
    pub fn physical_temperature(&self) -> f64 {
        self.temperature() * (-2.0 * self.log_velocity_scale).exp()
    }

    /// Physical time since the start (each step lasts dt times the cumulative rescale factor).
    pub fn physical_time(&self) -> f64 {
        self.physical_time
    }

    /// ln of the cumulative factor by which velocities have been rescaled.
    pub fn log_velocity_scale(&self) -> f64 {
        self.log_velocity_scale
    }

    /// Collisions since the start (as of the last reduction).
    pub fn collisions(&self) -> u64 {
        self.last.collisions / 2
    }

    /// Collisions per particle, cpp = 2·collisions/N (as of the last reduction).
    pub fn cpp(&self) -> f64 {
        self.last.collisions as f64 / self.setup.grid.n as f64
    }

    /// Overlapping pairs now (as of the last reduction).
    pub fn contacts(&self) -> u64 {
        self.last.contacts / 2
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Neighbour-list builds so far (including the initial one).
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// How often the neighbour-list capacity had to grow (an allocation each).
    pub fn capacity_growths(&self) -> u64 {
        self.capacity_growths
    }

    /// The law, step, skin, rescaling and parameter blocks of the run.
    pub fn setup(&self) -> &RunSetup<R> {
        &self.setup
    }

    /// The buffers (read only: for tests, dumps and observers).
    pub fn buffers(&self) -> &DemBuffers<R> {
        &self.buffers
    }

    /// The state in f64 (positions in [0, L)³, simulated velocities), particles in the order of
    /// the state the engine was made from (undoing the spatial sort).
    pub fn to_state(&self) -> ParticleState {
        let b = &self.buffers;
        let n = self.setup.grid.n as usize;
        let mut positions = vec![glam::DVec3::ZERO; n];
        let mut velocities = vec![glam::DVec3::ZERO; n];
        for (slot, &id) in b.particle_id.iter().enumerate() {
            positions[id as usize] = to_dvec3(b.positions[slot]);
            velocities[id as usize] = to_dvec3(b.velocities[slot]);
        }
        ParticleState {
            box_length: self.setup.sim.box_length.to_f64(),
            positions,
            velocities,
        }
    }

    /// Elastic energy Σ_pairs ½ k δ² of the overlapping pairs (serial, f64; for energy checks).
    pub fn elastic_energy(&self) -> f64 {
        let b = &self.buffers;
        let cap = self.setup.grid.max_neighbours as usize;
        let l = self.setup.sim.box_length.to_f64();
        let mut energy = 0.0;
        for i in 0..self.setup.grid.n as usize {
            let count = (b.neighbour_count[i] as usize).min(cap);
            for &j in &b.neighbours[i * cap..i * cap + count] {
                let j = j as usize;
                if j <= i {
                    continue;
                }
                let r = crate::state::minimum_image(
                    to_dvec3(b.positions[i]) - to_dvec3(b.positions[j]),
                    l,
                );
                let delta = DIAMETER - r.length();
                if delta > 0.0 {
                    energy += 0.5 * self.setup.law.k * delta * delta;
                }
            }
        }
        energy
    }

    /// Kinetic energy of the last reduction.
    pub fn kinetic_energy(&self) -> f64 {
        self.last.kinetic_energy.to_f64()
    }
}
