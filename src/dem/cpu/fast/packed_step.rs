//! dem-cpu's packed step, the fused fast path of the step: one pass over the particles computes
//! each one's contact force, closes its step with the second half kick and, unless a check
//! follows, opens the next step with the first half kick and the drift. It does what
//! `shaders/force_kick_drift.wgsl` does (the same kicks and drift in the same order) by another
//! algorithm, hence another name: the CPU walks per-workgroup packed pairs (see
//! [`super::pack_pairs()`]) where the shader loops over each particle's own list, and the CPU tests
//! for a rebuild on a max-speed bound (`DemCpu::advance`) where the shader raises a per-particle
//! displacement flag. The unfused kernels stay the kernel-by-kernel mirror of dem-gpu.
//!
//! Why: the unfused step (`kick_drift`, the max reduction, `contact_forces`, `kick`) walks every
//! per-particle buffer four times; at the paper's dilute densities a particle has about one list
//! entry, so those walks, not the pairs, were most of a step (`examples/dem_kernel_times.rs`:
//! kick_drift + max reduction + kick were a third of the step at N = 19 652, φ = 0.15).
//!
//! Every neighbour reads the positions and velocities of this step, so the new ones go to back
//! buffers (`positions_out`, `velocities_out`) that the engine swaps in after the pass. The
//! arithmetic is that of the unfused kernels in the same order (two [`kick_one`] with F·dt/2, then
//! [`drift_wrapped`]), so a fused run equals the kernel-by-kernel run bit for bit
//! (tested in tests/all/dem_cpu.rs); the unfused kernels stay as its slow control and as the
//! kernel-by-kernel mirror of dem-gpu.

use rayon::prelude::*;

use crate::dem::params::{GridParams, SimParams, WORKGROUP_SIZE};
use crate::dem::real::{dot3, larger, minimum_image3, sub3, Real, Vec4};

use crate::dem::cpu::mirror::contact_forces::is_new_collision;

use super::Simd;
use crate::dem::contact_law::pair_force;
use crate::dem::integrator::{drift_wrapped, kick_one};
use crate::dem::reduction::Reduction;

/// What the pass does after the force and the closing half kick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Then {
    /// Stop at v_{n+1} (a check follows): writes `velocities_out` and `forces`, and runs the
    /// check's first reduction pass on the way (each workgroup's [`Reduction`] partial from
    /// v_{n+1} and its counters, resetting the running max overlap, exactly as
    /// [`crate::dem::cpu::mirror::reduce_particles()`] would next); positions and the max-speed partials are
    /// left alone. One pass over the particles fewer per check.
    Stop,
    /// Open the next step: v_{n+3/2} = v_{n+1} + F·dt/2, x_{n+2} = wrap(x_{n+1} + v_{n+3/2}·dt),
    /// and the largest |v_{n+3/2}|² per workgroup (the rebuild bound, see `DemCpu::advance`).
    /// F is not stored: nothing reads it before the next [`Then::Stop`] pass rewrites it.
    KickDrift,
}

/// The fused pass, one workgroup at a time: first the workgroup's pairs in one flat loop (see
/// [`super::pack_pairs()`]), accumulating each owner's force, contacts, new collisions and largest
/// overlap exactly as [`crate::dem::cpu::mirror::contact_forces::ContactInputs::contacts_of`] does (same pairs, same order, same
/// arithmetic), then a loop over the workgroup's particles for the kicks and the drift. Reads
/// x_{n+1} (`positions`) and v_{n+½} (`velocities`); writes F_{n+1} (`forces`), the contact
/// counters as [`crate::dem::cpu::mirror::contact_forces::contact_forces`] does, and the new velocities (and, with
/// [`Then::KickDrift`], positions and the max-speed partials).
///
/// Bindings in order: grid, sim, positions (read), velocities (read), pair partners, owners and
/// counts per workgroup (read), positions out (write), velocities out (write), forces (write),
/// contacts (write), collisions (read-write), max overlap (read-write), max-speed partials
/// (write, one per workgroup), reduction partials (write with [`Then::Stop`], one per
/// workgroup), then, and the instruction set to run in ([`Simd::detect`]; the engine detects it
/// once).
#[expect(clippy::too_many_arguments, reason = "mirrors the WGSL bindings")]
pub fn packed_step<R: Real>(
    grid: &GridParams,
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    velocities: &[Vec4<R>],
    pairs: PackedPairs<'_>,
    positions_out: &mut [Vec4<R>],
    velocities_out: &mut [Vec4<R>],
    forces: &mut [Vec4<R>],
    contacts: &mut [u32],
    collisions: &mut [u32],
    max_overlap: &mut [R],
    speed_partials: &mut [R],
    reduction_partials: &mut [Reduction<R>],
    then: Then,
    simd: Simd,
) {
    let n = grid.n as usize;
    let w = WORKGROUP_SIZE;
    let region = w * grid.max_neighbours as usize;
    positions_out[..n]
        .par_chunks_mut(w)
        .zip(velocities_out[..n].par_chunks_mut(w))
        .zip(forces[..n].par_chunks_mut(w))
        .zip(contacts[..n].par_chunks_mut(w))
        .zip(collisions[..n].par_chunks_mut(w))
        .zip(max_overlap[..n].par_chunks_mut(w))
        .zip(speed_partials[..n.div_ceil(w)].par_iter_mut())
        .zip(reduction_partials[..n.div_ceil(w)].par_iter_mut())
        .enumerate()
        .for_each(
            |(
                workgroup,
                (
                    (
                        (
                            ((((positions_out, velocities_out), forces), contacts), collisions),
                            max_overlap,
                        ),
                        speed_partial,
                    ),
                    reduction,
                ),
            )| {
                let count = pairs.count[workgroup] as usize;
                let at = workgroup * region;
                let group = Workgroup {
                    base: workgroup * w,
                    partners: &pairs.partner[at..at + count],
                    owners: &pairs.owner[at..at + count],
                    positions_out,
                    velocities_out,
                    forces,
                    contacts,
                    collisions,
                    max_overlap,
                    speed_partial,
                    reduction,
                };
                simd.run(sim, positions, velocities, group, then);
            },
        );
}

/// One workgroup's share of the pass: its packed pairs and its slices of the outputs.
struct Workgroup<'a, R> {
    /// Slot of the workgroup's first particle.
    base: usize,
    partners: &'a [u32],
    owners: &'a [u8],
    positions_out: &'a mut [Vec4<R>],
    velocities_out: &'a mut [Vec4<R>],
    forces: &'a mut [Vec4<R>],
    contacts: &'a mut [u32],
    collisions: &'a mut [u32],
    max_overlap: &'a mut [R],
    speed_partial: &'a mut R,
    reduction: &'a mut Reduction<R>,
}

impl Simd {
    #[inline(always)]
    fn run<R: Real>(
        self,
        sim: &SimParams<R>,
        positions: &[Vec4<R>],
        velocities: &[Vec4<R>],
        group: Workgroup<'_, R>,
        then: Then,
    ) {
        // `then` becomes a constant so that each variant's particle loop is compiled on its own
        // (with both in one loop, the unused reduction slowed the common KickDrift pass).
        match (self, then) {
            (Simd::Baseline, Then::KickDrift) => {
                workgroup_pass::<R, false, false>(sim, positions, velocities, group);
            }
            (Simd::Baseline, Then::Stop) => {
                workgroup_pass::<R, true, false>(sim, positions, velocities, group);
            }
            // SAFETY (both): `detect` saw AVX2 on this CPU.
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Then::KickDrift) => unsafe {
                workgroup_pass_avx2::<R, false>(sim, positions, velocities, group);
            },
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Then::Stop) => unsafe {
                workgroup_pass_avx2::<R, true>(sim, positions, velocities, group);
            },
        }
    }
}

/// [`workgroup_pass`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn workgroup_pass_avx2<R: Real, const STOP: bool>(
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    velocities: &[Vec4<R>],
    group: Workgroup<'_, R>,
) {
    workgroup_pass::<R, STOP, true>(sim, positions, velocities, group);
}

/// One workgroup (`STOP`: [`Then::Stop`]; `AVX2`: compiled inside [`workgroup_pass_avx2`]):
/// first its pairs in one flat loop, accumulating each owner's force, contacts, new collisions
/// and largest overlap exactly as [`crate::dem::cpu::mirror::contact_forces::ContactInputs::contacts_of`] does (same pairs, same
/// order, same arithmetic), then its particles' kicks and drift.
#[inline(always)]
fn workgroup_pass<R: Real, const STOP: bool, const AVX2: bool>(
    sim: &SimParams<R>,
    positions: &[Vec4<R>],
    velocities: &[Vec4<R>],
    group: Workgroup<'_, R>,
) {
    let Workgroup {
        base,
        partners,
        owners,
        positions_out: x_wg,
        velocities_out: v_wg,
        forces: f_wg,
        contacts: c_wg,
        collisions: n_wg,
        max_overlap: o_wg,
        speed_partial,
        reduction,
    } = group;
    let d2 = sim.diameter * sim.diameter;
    let len = v_wg.len();
    // Forces and contacts start from zero each step; collisions and overlaps accumulate. The
    // forces gather on the stack and reach `forces` only when a check follows (one stream of
    // writes fewer per step).
    let mut force_of = [[R::ZERO; 4]; WORKGROUP_SIZE];
    c_wg.fill(0);
    let mut pair = |k: usize| {
        let (i, j, local) = (
            base + owners[k] as usize,
            partners[k] as usize,
            owners[k] as usize,
        );
        let r = minimum_image3(
            sub3(positions[i], positions[j]),
            sim.box_length,
            sim.half_box_length,
        );
        // Most listed pairs are apart: test before loading the velocities.
        if dot3(r, r) >= d2 {
            return;
        }
        let v_rel = sub3(velocities[i], velocities[j]);
        if let Some((f, delta)) = pair_force(r, v_rel, sim.diameter, sim.k, sim.gamma_m_eff) {
            let acc = &mut force_of[local];
            *acc = [acc[0] + f[0], acc[1] + f[1], acc[2] + f[2], R::ZERO];
            c_wg[local] += 1;
            o_wg[local] = o_wg[local].max(delta);
            if is_new_collision(r, v_rel, sim.dt, d2) {
                n_wg[local] += 1;
            }
        }
    };
    #[cfg(target_arch = "x86_64")]
    {
        use super::avx2::is;
        use bytemuck::{cast, cast_slice};
        let (l, half_l) = (sim.box_length, sim.half_box_length);
        // R is f64 or f32 (`is`): the casts change the type's name only (bytemuck checks the
        // sizes). SAFETY (both): AVX2 is only set inside `workgroup_pass_avx2`, which runs on
        // AVX2 CPUs.
        if AVX2 && is::<R, f64>() {
            let (l, half_l, d2) = (cast::<R, f64>(l), cast(half_l), cast(d2));
            let x = cast_slice(positions);
            unsafe { close_pairs_avx2(x, base, partners, owners, (l, half_l, d2), &mut pair) };
        } else if AVX2 && is::<R, f32>() {
            let (l, half_l, d2) = (cast::<R, f32>(l), cast(half_l), cast(d2));
            let x = cast_slice(positions);
            unsafe { close_pairs_avx2(x, base, partners, owners, (l, half_l, d2), &mut pair) };
        } else {
            (0..partners.len()).for_each(&mut pair);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    (0..partners.len()).for_each(&mut pair);
    let mut max_v2 = R::ZERO;
    let mut reduced = Reduction::empty();
    for local in 0..len {
        let gid = base + local;
        let force = force_of[local];
        let v_full = kick_one(velocities[gid], force, sim.half_dt);
        if STOP {
            f_wg[local] = force;
            v_wg[local] = v_full;
            reduced.add_particle(v_full, c_wg[local], n_wg[local], o_wg[local]);
            o_wg[local] = R::ZERO;
            continue;
        }
        #[cfg(target_arch = "x86_64")]
        if AVX2 && super::avx2::is::<R, f64>() {
            // R is f64 (as in the pair filter above); the same arithmetic as the lines below.
            let cast = |a: &Vec4<R>| -> Vec4<f64> { bytemuck::cast(*a) };
            let (x, v, f) = (cast(&positions[gid]), cast(&velocities[gid]), cast(&force));
            let (h, dt, l) = (
                sim.half_dt.to_f64(),
                sim.dt.to_f64(),
                sim.box_length.to_f64(),
            );
            // SAFETY: AVX2 is only set inside `workgroup_pass_avx2`, which runs on AVX2 CPUs.
            let (x_new, v_half, speed2) =
                unsafe { super::avx2::kick_kick_drift(&x, &v, &f, h, dt, l) };
            x_wg[local] = bytemuck::cast(x_new);
            v_wg[local] = bytemuck::cast(v_half);
            max_v2 = larger(max_v2, R::from_f64(speed2));
            continue;
        }
        let v_half = kick_one(v_full, force, sim.half_dt);
        x_wg[local] = drift_wrapped(positions[gid], v_half, sim.dt, sim.box_length);
        v_wg[local] = v_half;
        max_v2 = larger(max_v2, dot3(v_half, v_half));
    }
    if STOP {
        *reduction = reduced;
    } else {
        *speed_partial = max_v2;
    }
}

/// Call `pair(k)` for every packed pair k that may be in contact, in order: the pairs in fours
/// through [`super::avx2`]'s filter (exactly the scalar `dot3(r, r) >= d²` skip, NaN passing),
/// the rest one by one. `pair` repeats the scalar test, so the filter only saves work: about one
/// listed pair in ten is in contact at the paper's densities, and the fold's branches were a
/// third of the pass.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn close_pairs_avx2<L: super::avx2::Lanes>(
    positions: &[Vec4<L>],
    base: usize,
    partners: &[u32],
    owners: &[u8],
    (l, half_l, d2): (L, L, L),
    pair: &mut impl FnMut(usize),
) {
    use super::avx2::{not_at_or_above, Columns, Fold};
    let fold = Fold::new(l, half_l);
    let whole = partners.len() / 4 * 4;
    for start in (0..whole).step_by(4) {
        let js: &[u32; 4] = partners[start..start + 4].try_into().expect("four");
        let is: &[u8; 4] = owners[start..start + 4].try_into().expect("four");
        let them = Columns::of(js.map(|j| &positions[j as usize]));
        let owners_at = Columns::of(is.map(|i| &positions[base + i as usize]));
        let mut close = not_at_or_above::<L>(fold.squared_distance(owners_at, them), d2);
        while close != 0 {
            pair(start + close.trailing_zeros() as usize);
            close &= close - 1;
        }
    }
    (whole..partners.len()).for_each(pair);
}

/// The packed lists of [`super::pack_pairs()`], read-only.
#[derive(Debug, Clone, Copy)]
pub struct PackedPairs<'a> {
    /// Partner slot of each pair.
    pub partner: &'a [u32],
    /// Owner of each pair: its slot within the workgroup.
    pub owner: &'a [u8],
    /// Pairs per workgroup.
    pub count: &'a [u32],
}
