//! The CPU soft-sphere engine (dem-cpu): the kernels of the WGSL engine (dem-gpu) run on rayon, one
//! file per kernel with the shader's name ([`mirror`]), the engine's own fast paths beside them
//! ([`fast`]), and the host logic that sequences them. Its settings, errors and reduction are the
//! shared core's ([`crate::dem::config`], [`crate::dem::error`], [`crate::dem::reduction`]).
//!
//! One step (velocity Verlet, docs/model.md §4), as the kernels run it ([`DemCpu::step`], the mirror of
//! dem-gpu kernel by kernel):
//! 1. [`mirror::kick_drift()`]: v_{n+½} = v_n + F_n dt/2, x_{n+1} = wrap(x_n + v_{n+½} dt);
//! 2. [`fast::rebuild_bound::reduce_max_speed_sq`]; if the rebuild bound passes half the skin (below),
//!    rebuild: [`mirror::cell_count()`] → [`mirror::cell_scan()`] →
//!    [`mirror::cell_scatter()`] → [`reorder`](mirror::gather) (every
//!    per-particle buffer into cell order; `particle_id` remembers who is where) →
//!    [`fast::half_stencil_build()`] (the lists of the GPU's
//!    [`mirror::neighbour_build()`], as sets, from half the search; on a
//!    list overflow, grow the capacity and build again) → [`fast::pack_pairs()`];
//! 3. [`mirror::contact_forces()`]: F_{n+1} from x_{n+1} and v_{n+½}, contacts,
//!    new collisions, overlaps;
//! 4. [`mirror::kick()`]: v_{n+1} = v_{n+½} + F_{n+1} dt/2.
//!
//! [`DemCpu::advance`], what runs use, does the same in one pass per step: 3, 4 and the next
//! step's 1 fused ([`fast::packed_step()`]: dem-cpu's own pass, not the
//! shader `force_kick_drift.wgsl`, which fuses the same step by another algorithm) over the packed
//! lists, with the same arithmetic in the same order, so its result is bit for bit that of
//! [`DemCpu::step`] (tested). Measured on one thread (`examples/dem_kernel_times.rs`, N = 19 652,
//! φ = 0.15, ε = 0.048, f64, load 3–5): 3.3–3.7·10⁷ particle-steps per CPU second kernel by
//! kernel, 5.1–5.8·10⁷ fused.
//!
//! Every [`DemConfig::check_every`] steps [`mirror::reduce_particles()`] + [`mirror::reduce_final()`]
//! give the kinetic energy, momentum, contact and collision counts and the largest overlap; a NaN
//! or an overlap beyond [`MAX_OVERLAP`] stops the run with an error naming the option to change,
//! and velocities are rescaled to T0 ([`mirror::rescale()`]), which keeps the softness
//! ε = t_c/t_E fixed (t_E ∝ 1/√T) while the cumulative factor keeps physical time and temperature.
//!
//! Buffers are allocated once, in [`DemCpu::with_law`]; a step allocates nothing. The one exception
//! is a neighbour-list overflow, which grows the list capacity (the GPU host does the same on its
//! overflow flag); the initial capacity is twice the expected count plus 16, so after the first
//! build that is rare.
//!
//! ## Rebuild policy (measured; the default skin is [`crate::dem::config`]'s)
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

pub mod fast;
pub mod mirror;

use crate::dem::contact_law::{SpringDashpot, DIAMETER};
use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{from_dvec3, to_dvec3, Real, Vec4};
use crate::dem::reduction::Reduction;
use crate::dem::setup::RunSetup;
use crate::state::ParticleState;

use crate::dem::config::{DemConfig, MAX_OVERLAP};
use crate::dem::error::DemError;
use crate::dem::setup::initial_positions;

use crate::dem::params::workgroups;
use fast::rebuild_bound::{max_of, reduce_max_speed_sq};
use fast::{PackedPairs, Simd, Then};
use mirror::cell_scan::ScanScratch;
use mirror::neighbour_build::{Lists, Search};
use mirror::{
    cell_count, cell_scan, cell_scatter, contact_forces, kick, kick_drift, neighbour_build,
    reduce_final, reduce_particles, reorder, rescale,
};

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
    /// Scratch of the fast build: each list's forward count ([`fast::half_stencil_build()`]).
    pub forward_count: Vec<u32>,
    /// Neighbour lists, `max_neighbours` per particle.
    pub neighbours: Vec<u32>,
    /// The lists packed per workgroup (dem-cpu's fast path, [`fast::pack_pairs()`]): partner slots.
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
    /// [`fast::half_stencil_build()`], the engine's: the same pairs from half the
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
        simd: Simd,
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
            ListBuild::HalfStencil => fast::half_stencil_build(
                Search {
                    grid,
                    sim,
                    positions: &self.positions,
                    cell_start: &self.cell_start,
                    simd,
                },
                Lists {
                    neighbour_count: &mut self.neighbour_count,
                    neighbours: &mut self.neighbours,
                    position_at_build: &mut self.position_at_build,
                    displacement: &mut self.displacement,
                },
                &mut self.forward_count,
            ),
        }
    }

    /// Bin the particles into cells, the counting sort's three passes: each particle's cell and
    /// slot ([`cell_count::cell_count`], the counts cleared first), the cell starts
    /// ([`cell_scan::cell_scan`]) and the sorted index ([`cell_scatter::cell_scatter`]), which the
    /// spatial sort then gathers by.
    pub fn bin_cells(&mut self, grid: &GridParams, sim: &SimParams<R>) {
        cell_count::clear_counts(grid, &mut self.cell_counts);
        cell_count::cell_count(
            grid,
            sim,
            &self.positions,
            &mut self.cell_of,
            &mut self.cell_slot,
            &mut self.cell_counts,
        );
        cell_scan::cell_scan(&self.cell_counts, &mut self.cell_start, &mut self.scan);
        cell_scatter::cell_scatter(
            grid,
            &self.cell_of,
            &self.cell_slot,
            &self.cell_start,
            &mut self.sorted_index,
        );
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

    /// One fused pass ([`fast::packed_step()`]) on these buffers: reads the front
    /// positions and velocities and the packed lists, writes the back pair (which the caller
    /// swaps in), the forces, counters and partials.
    pub fn packed_step(&mut self, grid: &GridParams, sim: &SimParams<R>, then: Then, simd: Simd) {
        fast::packed_step(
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
    simd: Simd,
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
            simd: Simd::detect(),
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
        kick_drift(
            &self.setup.grid,
            &self.setup.sim,
            &b.forces,
            &mut b.velocities,
            &mut b.positions,
            &mut b.displacement,
            &mut b.displacement_sq,
        );
        let max_v2 = reduce_max_speed_sq(
            &self.setup.grid,
            &b.velocities,
            &mut b.displacement_partials,
        );
        if self.moved_past_half_skin(max_v2) {
            self.rebuild();
        }
        self.forces_pass();
        let b = &mut self.buffers;
        kick(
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
    /// The fast path: each step is one fused pass ([`fast::packed_step()`]) that also opens the next
    /// step, so between checks a step walks the particles once instead of four times; a step
    /// that a check follows stops at v_{n+1} and runs the check's first reduction pass on the
    /// way, and the step after a check starts with [`fast::kick_drift_max_speed()`] (kick,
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
                    fast::kick_drift_max_speed(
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
                    .packed_step(&self.setup.grid, &self.setup.sim, then, self.simd);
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
                    self.last = reduce_final(&self.buffers.partials);
                    self.check_reduced()?;
                }
            }
            Ok(self.last)
        })
    }

    /// Advance in blocks of `check_every` steps until the collisions per particle since the start
    /// reach `cpp` (overshooting by less than one block), or `max_steps` steps have been taken in
    /// this call. Returns the steps taken. The clock a run driver needs (docs/model.md §1: cpp).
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
                rescale(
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
        b.bin_cells(&self.setup.grid, &self.setup.sim);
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
        fast::pack_pairs(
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
        reduce_particles(
            &self.setup.grid,
            &b.velocities,
            &b.contacts,
            &b.collisions,
            &mut b.max_overlap,
            &mut b.partials,
        );
        self.last = reduce_final(&b.partials);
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
