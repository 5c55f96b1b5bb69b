//! The conserved densities of a hard-sphere gas at the box's lowest wave vectors, from the
//! particles: ρ(k) = Σ_j e^{ik·x_j}, j(k) = Σ_j w_j e^{ik·x_j} split into its longitudinal part
//! j∥ = j·k̂ and its transverse part j⊥ = j − j∥k̂, and ε(k) = Σ_j (½w_j² − 3/2) e^{ik·x_j}, with
//! w = u/√T the velocities in units of the state's thermal speed (the paper's rescaling made
//! exact at every sample). Modes are grouped by |n|² (k = 2πn/L): |n|² = 1, 2, 3 hold 6, 12, 8
//! wave vectors, i.e. 3, 6, 4 ±k pairs.
//!
//! The sums reuse the spectra's phase tables ([`crate::spectra::direct::amplitudes`]): one pass
//! for ρ and j, one for ε (a state whose x-velocity is ½w² − 3/2); shell 1 alone
//! ([`first_shell_fields`]) takes all of them in one pass of the cheap shell-1 sum.
//! [`naive_fields`] is the slow control, sin and cos per particle and mode.

use glam::DVec3;
use rustfft::num_complex::Complex64;

use crate::spectra::direct::PREFACTOR;
use crate::spectra::modes::{self, Mode};
use crate::spectra::ModeAmplitudes;
use crate::state::ParticleState;

/// The largest |n|² a measurement takes: 9 (shell 3 of the spectra). Beyond it kλ passes 1 in
/// every box of interest, where hydrodynamics is not what is measured.
pub const MAX_K2: i64 = 9;

/// The wave vectors measured: every half-space mode with |n|² in `k2` (each stands for its −k).
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSet {
    /// The |n|² of each group, ascending, every one with at least one mode.
    pub k2: Vec<i64>,
    /// The half-space modes, in the order of the spectra's `half_modes(shells)`, those kept.
    pub modes: Vec<Mode>,
    /// The group (index into `k2`) of each kept mode.
    pub group: Vec<usize>,
    /// Where each kept mode sits among the spectra's half-space modes of `shells` shells.
    index: Vec<usize>,
    /// Spectra shells covering |n|² ≤ max k2.
    shells: usize,
    /// The resolved modes' convective stress to split off the streaming part, where the flux
    /// split asks for it ([`ModeSet::with_convective`]; `super::convective`).
    convective: Option<Box<super::convective::Convective>>,
}

impl ModeSet {
    /// Every |n|² from 1 to `k2_max` that has modes (|n|² = 7 has none). `Err`: the reason, for
    /// the option that set it.
    pub fn up_to(k2_max: i64) -> Result<Self, String> {
        if !(1..=MAX_K2).contains(&k2_max) {
            return Err(format!(
                "{k2_max} is outside 1..={MAX_K2} (|n|^2 of the lowest wave vectors)"
            ));
        }
        let shells = (1..).find(|s: &i64| s * s >= k2_max).unwrap_or(1) as usize;
        let half = modes::half_modes(shells);
        let mut k2: Vec<i64> = Vec::new();
        let (mut kept, mut group, mut index) = (Vec::new(), Vec::new(), Vec::new());
        for q in 1..=k2_max {
            let before = kept.len();
            for (i, &m) in half.iter().enumerate() {
                if modes::norm2(m) == q {
                    kept.push(m);
                    group.push(k2.len());
                    index.push(i);
                }
            }
            if kept.len() > before {
                k2.push(q);
            }
        }
        Ok(Self {
            k2,
            modes: kept,
            group,
            index,
            shells,
            convective: None,
        })
    }

    /// The same modes, and with the flux split the convective part of the resolved modes at
    /// every cutoff |n|² ≤ C of `cutoffs` in a box of side `box_length` (docs/finite-k.md §3.6).
    /// `Err`: a cutoff outside the measured shells.
    pub fn with_convective(mut self, box_length: f64, cutoffs: &[i64]) -> Result<Self, String> {
        let c = super::convective::Convective::new(&self, box_length, cutoffs)?;
        self.convective = Some(Box::new(c));
        Ok(self)
    }

    /// The convective parts asked for, if any.
    pub fn convective(&self) -> Option<&super::convective::Convective> {
        self.convective.as_deref()
    }

    /// Modes (±k pairs) in group `g`.
    pub fn modes_in(&self, g: usize) -> usize {
        self.group.iter().filter(|&&x| x == g).count()
    }

    /// |k| of group `g` in a box of side `l` (units of 1/d).
    pub fn k(&self, g: usize, l: f64) -> f64 {
        2.0 * std::f64::consts::PI * (self.k2[g] as f64).sqrt() / l
    }
}

/// The densities of one half-space mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeField {
    /// ρ(k) = Σ e^{ik·x}.
    pub rho: Complex64,
    /// ε(k) = Σ (½w² − 3/2) e^{ik·x}.
    pub energy: Complex64,
    /// j∥(k) = j(k)·k̂.
    pub j_long: Complex64,
    /// j⊥(k) = j(k) − j∥k̂ (x, y, z).
    pub j_perp: [Complex64; 3],
}

/// The thermal speed the velocities are measured in: √T of the state (T relative to the mean
/// flow, as [`ParticleState::temperature`]); `Err` for a state without thermal motion.
fn thermal_speed(state: &ParticleState) -> Result<f64, String> {
    thermal_speed_of(state.temperature())
}

/// √t for the temperature `t` of a state; `Err` where it is not a positive finite number.
fn thermal_speed_of(t: f64) -> Result<f64, String> {
    if !(t.is_finite() && t > 0.0) {
        return Err(format!(
            "the state's temperature is {t}: no thermal speed to scale by"
        ));
    }
    Ok(t.sqrt())
}

/// A particle's thermal energy ½w² − 3/2 in units of T, w = u/c for the thermal speed c: the
/// weight of the energy density ε(k), written once for every path that sums it.
fn thermal_energy(u: DVec3, c: f64) -> f64 {
    0.5 * (u / c).length_squared() - 1.5
}

/// Split j into j∥ and j⊥ along the mode's unit vector.
fn project(m: Mode, rho: Complex64, energy: Complex64, j: [Complex64; 3]) -> ModeField {
    let (j_long, j_perp) = split_along(m, j);
    ModeField {
        rho,
        energy,
        j_long,
        j_perp,
    }
}

/// A vector density j(k) split along mode `m`'s unit vector: (j·k̂, j − (j·k̂)k̂).
fn split_along(m: Mode, j: [Complex64; 3]) -> (Complex64, [Complex64; 3]) {
    let khat = DVec3::new(m[0] as f64, m[1] as f64, m[2] as f64).normalize();
    let kh = [khat.x, khat.y, khat.z];
    let j_long = j[0] * kh[0] + j[1] * kh[1] + j[2] * kh[2];
    (j_long, [0, 1, 2].map(|a| j[a] - j_long * kh[a]))
}

/// The transverse part j − (j·k̂)k̂ of a vector density of mode `m`.
pub fn transverse(m: Mode, j: [Complex64; 3]) -> [Complex64; 3] {
    split_along(m, j).1
}

/// The streaming rate of the transverse currents, per mode of `set`: the transverse part of
/// P(k) = i Σ_j w_j (k·w_j) e^{ik·x_j} (w = u/√T), the time derivative of j(k) = Σ w e^{ik·x}
/// between collisions per unit of the rescaled time (docs/finite-k.md §3.5: the divergence of the
/// kinetic stress Σ w w e^{ik·x}). From the six sums Σ w_a w_b e^{ik·x}, two phase-table passes.
pub fn kinetic_stress_rate(
    state: &ParticleState,
    set: &ModeSet,
) -> Result<Vec<[Complex64; 3]>, String> {
    let c = thermal_speed(state)?;
    let method = crate::spectra::Method::Direct;
    let with = |f: &dyn Fn(DVec3) -> DVec3| ParticleState {
        box_length: state.box_length,
        positions: state.positions.clone(),
        velocities: state.velocities.iter().map(|u| f(*u / c)).collect(),
    };
    let diag = with(&|w| w * w);
    let off = with(&|w| DVec3::new(w.x * w.y, w.x * w.z, w.y * w.z));
    let a = crate::spectra::amplitudes(&diag, set.shells, method).map_err(|e| e.to_string())?;
    let b = crate::spectra::amplitudes(&off, set.shells, method).map_err(|e| e.to_string())?;
    let plain = 1.0 / PREFACTOR;
    let base = 2.0 * std::f64::consts::PI / state.box_length;
    Ok(set
        .modes
        .iter()
        .zip(&set.index)
        .map(|(&m, &i)| {
            let (d, o) = (a.p[i], b.p[i]);
            // T_ab = Σ w_a w_b e^{ik·x}: diagonal from `d`, (xy, xz, yz) from `o`.
            let t = [[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]];
            let rate = [0, 1, 2].map(|r| {
                let kt: Complex64 = (0..3).map(|q| t[r][q] * (m[q] as f64)).sum();
                Complex64::new(0.0, base * plain) * kt
            });
            transverse(m, rate)
        })
        .collect())
}

/// The slow control of [`kinetic_stress_rate`]: sin and cos per particle and mode.
pub fn naive_kinetic_stress_rate(
    state: &ParticleState,
    set: &ModeSet,
) -> Result<Vec<[Complex64; 3]>, String> {
    let c = thermal_speed(state)?;
    let base = 2.0 * std::f64::consts::PI / state.box_length;
    Ok(set
        .modes
        .iter()
        .map(|&m| {
            let k = DVec3::new(m[0] as f64, m[1] as f64, m[2] as f64) * base;
            let mut p = [Complex64::new(0.0, 0.0); 3];
            for (x, u) in state.positions.iter().zip(&state.velocities) {
                let w = *u / c;
                let kx = k.dot(*x);
                let z = Complex64::new(0.0, 1.0) * Complex64::new(kx.cos(), kx.sin()) * k.dot(w);
                p[0] += z * w.x;
                p[1] += z * w.y;
                p[2] += z * w.z;
            }
            transverse(m, p)
        })
        .collect())
}

/// The densities of every mode of `set` in `state` (phase tables, exact to round-off).
pub fn fields(state: &ParticleState, set: &ModeSet) -> Result<Vec<ModeField>, String> {
    let c = thermal_speed(state)?;
    let scaled = ParticleState {
        box_length: state.box_length,
        positions: state.positions.clone(),
        velocities: state.velocities.iter().map(|u| *u / c).collect(),
    };
    let method = crate::spectra::Method::Direct;
    let a = crate::spectra::amplitudes(&scaled, set.shells, method).map_err(|e| e.to_string())?;
    let thermal = thermal_energy_state(state, c, scaled.positions);
    let b = crate::spectra::amplitudes(&thermal, set.shells, method).map_err(|e| e.to_string())?;
    // The spectra carry the paper's 1/(2π); these sums are plain (velocities already in w).
    let energy: Vec<Complex64> = b.p.iter().map(|p| p[0]).collect();
    Ok(mode_fields(set, &a, &energy, 1.0))
}

/// The state whose "x-velocity" is each particle's thermal energy ½w² − 3/2 (w = u/c), on
/// `positions` (the state's own): a velocity sum over it is the energy density ε(k).
fn thermal_energy_state(state: &ParticleState, c: f64, positions: Vec<DVec3>) -> ParticleState {
    ParticleState {
        box_length: state.box_length,
        positions,
        velocities: state
            .velocities
            .iter()
            .map(|u| DVec3::new(thermal_energy(*u, c), 0.0, 0.0))
            .collect(),
    }
}

/// The fields of `set`'s modes from the sums `a` (ρ, p) and `energy` (ε's amplitude of each of
/// the spectra's modes, with their 1/(2π)), without the spectra's 1/(2π); `current` divides p
/// into w's units (1 where the velocities were w).
fn mode_fields(
    set: &ModeSet,
    a: &ModeAmplitudes,
    energy: &[Complex64],
    current: f64,
) -> Vec<ModeField> {
    let plain = 1.0 / PREFACTOR;
    set.modes
        .iter()
        .zip(&set.index)
        .map(|(&m, &i)| {
            project(
                m,
                a.rho[i] * plain,
                energy[i] * plain,
                a.p[i].map(|z| z * (plain / current)),
            )
        })
        .collect()
}

/// [`fields`] of shell 1's three modes (|n|² = 1, as [`ModeSet::up_to`]`(1)` orders them) by the
/// cheap shell-1 sum, with the state's shell-1 amplitudes ρ̂, p̂ it comes from
/// ([`crate::spectra::first_shell_modes_weighted`]: one exponential per axis and particle, no
/// phase tables, no copy of the state: the current is summed in the state's units and divided by
/// the thermal speed once, and ε is the weighted density of the same pass). What the dense growth
/// sampler records at every sample up to cpp 100 (`growth_amplitudes`), where [`fields`]' two
/// general passes and state copies took the observers from 4.6% to 7.0% of the exact protocol's
/// replica time and a second shell-1 pass for ε still cost 5.4% (issue 25 item 2). `temperature`
/// is the state's [`ParticleState::temperature`], which the sampler has taken already (it
/// divides P(1) by it). The same bits as the separate passes (the shell-1 sum of the state, and
/// that of a state whose x-velocities are the thermal energies: this module's tests); equal to
/// [`fields`] to round-off (tests/all/finite_k.rs).
pub fn first_shell_fields(
    state: &ParticleState,
    temperature: f64,
) -> Result<(ModeAmplitudes, Vec<ModeField>), String> {
    let c = match thermal_speed_of(temperature) {
        Ok(c) => c,
        // A non-finite particle is named first, as the shell-1 sum names it.
        Err(e) => {
            crate::spectra::first_shell_modes(state).map_err(|e| e.to_string())?;
            return Err(e);
        }
    };
    let set = ModeSet::up_to(1)?;
    let (shell1, energy) =
        crate::spectra::first_shell_modes_weighted(state, &|u| thermal_energy(u, c))
            .map_err(|e| e.to_string())?;
    let fields = mode_fields(&set, &shell1, &energy, c);
    Ok((shell1, fields))
}

/// The slow control of [`fields`]: sin and cos of k·x for every particle and mode, serial.
pub fn naive_fields(state: &ParticleState, set: &ModeSet) -> Result<Vec<ModeField>, String> {
    let c = thermal_speed(state)?;
    let two_pi_over_l = 2.0 * std::f64::consts::PI / state.box_length;
    Ok(set
        .modes
        .iter()
        .map(|&m| {
            let zero = Complex64::new(0.0, 0.0);
            let (mut rho, mut energy, mut j) = (zero, zero, [zero; 3]);
            for (x, u) in state.positions.iter().zip(&state.velocities) {
                let kx =
                    two_pi_over_l * (m[0] as f64 * x.x + m[1] as f64 * x.y + m[2] as f64 * x.z);
                let phase = Complex64::new(kx.cos(), kx.sin());
                let w = *u / c;
                rho += phase;
                energy += phase * thermal_energy(*u, c);
                j[0] += phase * w.x;
                j[1] += phase * w.y;
                j[2] += phase * w.z;
            }
            project(m, rho, energy, j)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What [`first_shell_fields`] computed before ε joined the shell-1 pass: the state's own
    /// shell-1 sum for ρ and j, and a second one over a copy of the state whose x-velocities are
    /// the thermal energies for ε. The control of the folded pass.
    fn separate_passes(state: &ParticleState, t: f64) -> (ModeAmplitudes, Vec<ModeField>) {
        let c = thermal_speed_of(t).unwrap();
        let shell1 = crate::spectra::first_shell_modes(state).unwrap();
        let thermal = thermal_energy_state(state, c, state.positions.clone());
        let b = crate::spectra::direct::first_shell_amplitudes(&thermal);
        let energy: Vec<Complex64> = b.p.iter().map(|p| p[0]).collect();
        let set = ModeSet::up_to(1).unwrap();
        let fields = mode_fields(&set, &shell1, &energy, c);
        (shell1, fields)
    }

    /// Every number of the fields as its bits (`==` would take −0 for +0).
    fn bits(f: &[ModeField]) -> Vec<u64> {
        f.iter()
            .flat_map(|m| {
                [
                    m.rho,
                    m.energy,
                    m.j_long,
                    m.j_perp[0],
                    m.j_perp[1],
                    m.j_perp[2],
                ]
            })
            .flat_map(|z| [z.re.to_bits(), z.im.to_bits()])
            .collect()
    }

    #[test]
    fn the_folded_shell_one_pass_gives_the_separate_passes_bits() {
        // Sizes across the lane group (4) and the chunk (2048) boundaries, a mean flow and a
        // temperature away from 1 (so that the scaling by c is not the identity).
        for (n, seed) in [
            (2, 1),
            (3, 2),
            (4, 3),
            (5, 4),
            (301, 5),
            (2048 + 7, 6),
            (5000, 7),
        ] {
            let mut state = crate::state::initial_state(n, 0.05, 1.0, seed).unwrap();
            for v in &mut state.velocities {
                *v = *v * 1.7 + DVec3::new(0.2, -0.1, 0.05);
            }
            let t = state.temperature();
            let (a, f) = first_shell_fields(&state, t).unwrap();
            let (b, g) = separate_passes(&state, t);
            assert_eq!(a, b, "N = {n}: ρ̂, p̂");
            assert_eq!(bits(&f), bits(&g), "N = {n}: the fields");
            assert!(
                f.iter().all(|m| m.energy.norm() > 0.0),
                "N = {n}: ε is summed"
            );
        }
    }

    #[test]
    fn a_state_without_thermal_motion_is_refused_after_its_particles_are_checked() {
        let mut state = crate::state::initial_state(10, 0.05, 1.0, 1).unwrap();
        state.velocities.iter_mut().for_each(|v| *v = DVec3::X);
        let e = first_shell_fields(&state, state.temperature()).unwrap_err();
        assert!(e.contains("no thermal speed"), "{e}");
        state.velocities[3].y = f64::NAN;
        let e = first_shell_fields(&state, state.temperature()).unwrap_err();
        assert!(e.contains("particle 3"), "{e}");
    }
}
