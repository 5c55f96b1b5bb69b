//! Where the kinetic energy is: the energy held in the lowest momentum modes of the box, split
//! into the transverse (shear, vortex) and longitudinal (sound/heat) parts, and the *thermal*
//! temperature left once those modes are taken out (issue 17, item 1).
//!
//! **Definition** (m = 1; [`super::direct`]'s amplitudes without the paper's 1/2π prefactor):
//! for a wave vector k = 2πn/L, p̃(k) = Σ_j u_j exp(i k·x_j), and the mode holds
//! E(k) = |p̃(k)|²/(2N). A velocity field U cos(k·x) on top of the thermal motion gives
//! E(k) + E(−k) = N U²/4, its kinetic energy, which is why the mode energy is normalised this way.
//! The transverse part is |p̃ − (p̃·k̂)k̂|²/(2N), the longitudinal part |p̃·k̂|²/(2N).
//!
//! **Shells** here are the exact |n|² = 1, 2, 3 (6, 12, 8 modes counting ±n), not the spectra's
//! rounded shells of [`super::modes`] (whose shell 2 holds |n|² = 2, 3, 4).
//!
//! **Equipartition.** With independent velocities of temperature T (any positions),
//! ⟨|p̃(k)|²⟩ = 3NT, so each mode holds T/2 per velocity component: the M modes of a shell hold
//! M·T in their transverse part (2 components) and M·T/2 in their longitudinal part, fractions
//! 2M/(3N) and M/(3N) of the total kinetic energy 3NT/2. The "multiple of equipartition" is the
//! measured fraction over that share: 1 in equilibrium, ≫ 1 where a hydrodynamic mode has grown.
//!
//! **Thermal temperature**: the kinetic energy outside the 26 modes of |n|² ≤ 3 per remaining
//! degree of freedom, T_th = 2(E − E_modes)/(3N − 3·26), so that T_th = T in equilibrium (the
//! modes' 78 degrees of freedom are removed with their energy). Kinetic energy is ½Σu² of the
//! velocities as given (the protocol's total momentum is zero).

use glam::DVec3;

use super::direct;
use super::modes::norm2;
use super::ModeAmplitudes;
use crate::state::ParticleState;

/// The exact shells |n|² = 1, 2, 3 measured.
pub const SQUARED_SHELLS: [i64; 3] = [1, 2, 3];

/// Modes (both members of each ±n pair) with |n|² = 1, 2, 3.
pub const MODES_PER_SQUARED_SHELL: [usize; 3] = [6, 12, 8];

/// Velocity degrees of freedom of all measured modes: 3 components × 26 modes.
pub const MODE_DEGREES_OF_FREEDOM: usize = 78;

/// The energy split of one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeEnergy {
    /// Particles N.
    pub n: usize,
    /// Total kinetic energy ½Σu² (m = 1).
    pub total: f64,
    /// Transverse energy of the modes with |n|² = 1, 2, 3.
    pub transverse: [f64; 3],
    /// Longitudinal energy of the same modes.
    pub longitudinal: [f64; 3],
}

impl ModeEnergy {
    /// Transverse energies as fractions of the total kinetic energy.
    pub fn transverse_fraction(&self) -> [f64; 3] {
        self.transverse.map(|x| x / self.total)
    }

    /// Longitudinal energies as fractions of the total kinetic energy.
    pub fn longitudinal_fraction(&self) -> [f64; 3] {
        self.longitudinal.map(|x| x / self.total)
    }

    /// The equipartition shares of the transverse parts, 2M/(3N) (module documentation).
    pub fn transverse_share(&self) -> [f64; 3] {
        MODES_PER_SQUARED_SHELL.map(|m| 2.0 * m as f64 / (3.0 * self.n as f64))
    }

    /// The equipartition shares of the longitudinal parts, M/(3N).
    pub fn longitudinal_share(&self) -> [f64; 3] {
        MODES_PER_SQUARED_SHELL.map(|m| m as f64 / (3.0 * self.n as f64))
    }

    /// Transverse fractions as multiples of their equipartition share.
    pub fn transverse_equipartition(&self) -> [f64; 3] {
        let s = self.transverse_share();
        let f = self.transverse_fraction();
        [f[0] / s[0], f[1] / s[1], f[2] / s[2]]
    }

    /// Longitudinal fractions as multiples of their equipartition share.
    pub fn longitudinal_equipartition(&self) -> [f64; 3] {
        let s = self.longitudinal_share();
        let f = self.longitudinal_fraction();
        [f[0] / s[0], f[1] / s[1], f[2] / s[2]]
    }

    /// Energy in all measured modes.
    pub fn in_modes(&self) -> f64 {
        self.transverse.iter().sum::<f64>() + self.longitudinal.iter().sum::<f64>()
    }

    /// Thermal temperature 2(E − E_modes)/(3N − 78) in the units of the velocities given.
    pub fn thermal_temperature(&self) -> f64 {
        2.0 * (self.total - self.in_modes()) / (3 * self.n - MODE_DEGREES_OF_FREEDOM) as f64
    }

    /// Thermal temperature over the whole temperature 2E/(3N): 1 in equilibrium.
    pub fn thermal_ratio(&self) -> f64 {
        self.thermal_temperature() / (2.0 * self.total / (3.0 * self.n as f64))
    }
}

/// The energy split of `state` (m = 1), from the phase-table amplitudes of
/// [`direct::amplitudes`] (each half-space mode counted for itself and its mirror −n).
/// `None` for a state with fewer particles than the modes' degrees of freedom need
/// (3N ≤ 78) or no kinetic energy.
pub fn mode_energy(state: &ParticleState) -> Option<ModeEnergy> {
    let total = measurable(state)?;
    // |n|² ≤ 3 lies inside the spectra's shells 1 and 2.
    Some(split(state, total, &direct::amplitudes(state, 2)))
}

/// [`mode_energy`] from amplitudes already computed: `amps` must be [`direct::amplitudes`] of
/// `state` with at least 2 shells (the spectra observer's 4-shell sum; the direct sum gives each
/// mode the same bits whatever the shells, so this equals [`mode_energy`] exactly). `None` where
/// [`mode_energy`] gives `None`, or where `amps` has fewer than 2 shells or another box.
pub fn mode_energy_from_amplitudes(
    state: &ParticleState,
    amps: &ModeAmplitudes,
) -> Option<ModeEnergy> {
    if amps.shells < 2 || amps.box_length != state.box_length {
        return None;
    }
    let total = measurable(state)?;
    Some(split(state, total, amps))
}

/// The total kinetic energy, where the state can be measured (see [`mode_energy`]).
fn measurable(state: &ParticleState) -> Option<f64> {
    if 3 * state.n() <= MODE_DEGREES_OF_FREEDOM {
        return None;
    }
    let total = state.kinetic_energy();
    (total > 0.0 && total.is_finite()).then_some(total)
}

/// The split of `total` by the modes |n|² = 1, 2, 3 of `amps`.
fn split(state: &ParticleState, total: f64, amps: &ModeAmplitudes) -> ModeEnergy {
    let n = state.n();
    // The amplitudes carry the paper's 1/2π; p̃ = 2π p̂.
    let unscale = (1.0 / direct::PREFACTOR).powi(2);
    let (mut transverse, mut longitudinal) = ([0.0; 3], [0.0; 3]);
    for (m, p) in amps.modes.iter().zip(&amps.p) {
        let q = norm2(*m);
        let Some(s) = SQUARED_SHELLS.iter().position(|&x| x == q) else {
            continue;
        };
        let khat = DVec3::new(m[0] as f64, m[1] as f64, m[2] as f64).normalize();
        let p2: f64 = p.iter().map(|c| c.norm_sqr()).sum::<f64>() * unscale;
        let pk = (p[0] * khat.x + p[1] * khat.y + p[2] * khat.z).norm_sqr() * unscale;
        // Both members of the ±n pair: 2 × |p̃|²/(2N).
        longitudinal[s] += pk / n as f64;
        transverse[s] += (p2 - pk).max(0.0) / n as f64;
    }
    ModeEnergy {
        n,
        total,
        transverse,
        longitudinal,
    }
}
