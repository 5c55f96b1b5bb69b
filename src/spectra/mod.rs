//! Fourier spectra of mass and momentum (paper Eqs. 2–6, docs/model.md §2): per-mode amplitudes
//! ρ̂(k), p̂(k) and the shell sums R(s), P(s) and the transverse P⊥(s).
//!
//! ρ̂(k) = (m/2π) Σ_j exp(i k·x_j) and p̂(k) = (m/2π) Σ_j u_j exp(i k·x_j) for k = 2πn/L, with
//! m = 1 (docs/model.md §1; [`Spectra::scaled_to_mass`] rescales for another uniform mass). Shells are
//! defined in [`modes`]. Three ways to compute the amplitudes, each checking the next:
//! - [`direct::naive_amplitudes`]: sin/cos per particle and mode; the slow, obviously correct
//!   control;
//! - [`direct::amplitudes`]: per-axis phase tables (one complex exponential per particle and axis,
//!   then products), laid out for vectors, rayon-parallel; exact to round-off;
//!   [`direct::first_shell_amplitudes`] is its cheap shell-1 form for the dense growth samples
//!   (with [`direct::first_shell_amplitudes_weighted`], one more density in the same pass);
//! - [`mesh::amplitudes`]: deposit onto an M³ grid with a B-spline window, 3-D FFT, deconvolve;
//!   approximate (aliasing), fast for large N.
//!
//! [`Method::Auto`] picks by the rule in [`choose_method`]. [`mode_energy`] splits the kinetic
//! energy of the lowest modes into transverse and longitudinal parts.

pub mod direct;
pub mod mesh;
pub mod mode_energy;
pub mod modes;

use glam::DVec3;
use rustfft::num_complex::Complex64;

use crate::state::ParticleState;
pub use modes::Mode;

/// The largest number of shells accepted: the direct cost grows like S³ and the mesh grid
/// like (16·S)³; beyond 32 shells neither is what this program is for (the detector needs 3).
pub const MAX_SHELLS: usize = 32;

/// Failures of a spectra computation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectraError {
    /// Zero or too many shells asked for.
    #[error("--shells: {0} is outside the allowed range 1..={MAX_SHELLS}")]
    BadShells(usize),
    /// The box side is not a positive finite number.
    #[error("--box: the box side {0} is not a positive finite number")]
    BadBox(f64),
    /// A position or velocity is NaN or infinite.
    #[error("particle {index} has a non-finite position or velocity")]
    NonFinite {
        /// Index of the offending particle.
        index: usize,
    },
    /// The mesh grid cannot represent the requested shells.
    #[error("mesh grid {grid}³ is too coarse for {shells} shells: it needs more than {min} points per side")]
    GridTooCoarse {
        /// Points per side asked for.
        grid: usize,
        /// Shells asked for.
        shells: usize,
        /// 2·S: below this, the requested modes alias onto each other.
        min: usize,
    },
}

/// Amplitudes of the half-space modes of shells 1..=S (see [`modes::is_half_space`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ModeAmplitudes {
    /// Box side L the modes refer to.
    pub box_length: f64,
    /// Number of shells.
    pub shells: usize,
    /// The half-space modes, in the order of [`modes::half_modes`].
    pub modes: Vec<Mode>,
    /// ρ̂(k) for each mode (m = 1).
    pub rho: Vec<Complex64>,
    /// p̂(k) for each mode, x, y, z components (m = 1).
    pub p: Vec<[Complex64; 3]>,
}

impl ModeAmplitudes {
    /// Shell sums R(s), P(s), P⊥(s) over all modes of each shell (both members of each ±k pair).
    pub fn spectra(&self) -> Spectra {
        let s = self.shells;
        let mut r = vec![0.0; s];
        let mut p = vec![0.0; s];
        let mut p_transverse = vec![0.0; s];
        for (i, &m) in self.modes.iter().enumerate() {
            let shell = modes::shell_of(m) - 1;
            let p2: f64 = self.p[i].iter().map(|c| c.norm_sqr()).sum();
            // p̂⊥ = p̂ − (p̂·k̂)k̂ ⇒ |p̂⊥|² = |p̂|² − |p̂·k̂|² (k̂ real).
            let khat = DVec3::new(m[0] as f64, m[1] as f64, m[2] as f64).normalize();
            let pk = self.p[i][0] * khat.x + self.p[i][1] * khat.y + self.p[i][2] * khat.z;
            // Each half-space mode stands for itself and its mirror −k (equal moduli).
            r[shell] += 2.0 * self.rho[i].norm_sqr();
            p[shell] += 2.0 * p2;
            p_transverse[shell] += 2.0 * (p2 - pk.norm_sqr()).max(0.0);
        }
        Spectra {
            modes_per_shell: modes::modes_per_shell(s),
            r,
            p,
            p_transverse,
        }
    }
}

/// Shell spectra of one state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Spectra {
    /// Modes in each shell (6, 26, 90, …).
    pub modes_per_shell: Vec<usize>,
    /// R(s) = Σ_shell |ρ̂|², s = 1..=S (index s − 1).
    pub r: Vec<f64>,
    /// P(s) = Σ_shell |p̂|².
    pub p: Vec<f64>,
    /// P⊥(s) = Σ_shell |p̂ − (p̂·k̂)k̂|²: the shear (vortex) part of P alone.
    pub p_transverse: Vec<f64>,
}

impl Spectra {
    /// The spectra for particles of mass `mass` instead of 1 (ρ̂ and p̂ are proportional to m, so
    /// every sum scales with m²; `u` stays the velocity).
    pub fn scaled_to_mass(mut self, mass: f64) -> Self {
        let f = mass * mass;
        for v in self
            .r
            .iter_mut()
            .chain(self.p.iter_mut())
            .chain(self.p_transverse.iter_mut())
        {
            *v *= f;
        }
        self
    }
}

/// B-spline mass-assignment windows for the mesh method (order = points per axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Window {
    /// Cloud in cell (order 2, linear).
    Cic,
    /// Triangular-shaped cloud (order 3, quadratic).
    Tsc,
    /// Piecewise cubic spline (order 4).
    Pcs,
}

impl Window {
    /// Grid points per axis the window touches (its B-spline order p); its Fourier transform is
    /// sinc(k h/2)^p per axis.
    pub fn order(self) -> usize {
        match self {
            Window::Cic => 2,
            Window::Tsc => 3,
            Window::Pcs => 4,
        }
    }
}

/// How to compute the amplitudes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Pick by N and S with [`choose_method`].
    Auto,
    /// Phase-table direct sum ([`direct::amplitudes`]): exact.
    Direct,
    /// Grid and FFT ([`mesh::amplitudes`]) with `grid` points per side.
    Mesh {
        /// The deposit window.
        window: Window,
        /// Points per side M of the grid.
        grid: usize,
    },
}

/// Cost constants of the rule in [`choose_method`], measured with `benches/spectra.rs` on 2 cores
/// (BENCHMARKS.md, "Spectra"): seconds per particle-mode product of the direct sum. Recalibrated
/// after issue 25 item 2 made the sum ~3× cheaper (2026-12-25, a loaded host): 1.4–2.8 ns per
/// product measured alone, and 0.70–0.93 of the mesh's time at N = 10⁶, S = 4 in the same runs,
/// i.e. 0.94–1.25 ns against the mesh constants below (measured on a quiet host): 1.3 ns. …
pub const DIRECT_S_PER_PRODUCT: f64 = 1.3e-9;
/// … seconds per particle and window cell of the mesh deposit (≈ 0.16 µs per particle for the
/// 27 cells of TSC, from 172 ms at N = 10⁶) …
pub const MESH_S_PER_DEPOSIT: f64 = 6.0e-9;
/// … and seconds per grid point of the mesh's fixed part (grids, FFTs: ≈ 9.5 ms for 64³).
pub const MESH_S_PER_GRID_POINT: f64 = 3.6e-8;

/// The most shells [`choose_method`] hands to the mesh: 8 shells need a 128³ grid (two complex
/// grids of 34 MB each); more would cost more memory than the direct sum costs time.
pub const MESH_MAX_SHELLS: usize = 8;

/// Estimated seconds (2 cores) for the direct sum and for the TSC mesh on its default grid.
pub fn estimated_seconds(n: usize, shells: usize) -> (f64, f64) {
    let h = modes::half_modes(shells).len() as f64;
    let m = mesh::default_grid(shells) as f64;
    let p = Window::Tsc.order() as f64;
    let direct = DIRECT_S_PER_PRODUCT * n as f64 * h;
    let mesh = MESH_S_PER_GRID_POINT * m.powi(3) + MESH_S_PER_DEPOSIT * n as f64 * p.powi(3);
    (direct, mesh)
}

/// The method [`Method::Auto`] uses for `n` particles and `shells` shells: the mesh (TSC window
/// on a [`mesh::default_grid`]`(S)`³ grid) when [`estimated_seconds`] says it takes less than half
/// the time of the direct sum and S ≤ [`MESH_MAX_SHELLS`]; otherwise the direct sum. The factor
/// two favours the exact method where the saving is small. At S = 4 that is never: the 128
/// modes' direct sum (0.17 µs per particle) costs less than twice the TSC deposit (27 cells,
/// 0.16 µs), so the exact sum is used at any N (measured: the direct sum is as fast as the mesh
/// at N = 10⁶). At S = 8 (1 054 modes) the switch is near N ≈ 1.4·10⁵.
pub fn choose_method(n: usize, shells: usize) -> Method {
    let (direct, mesh_cost) = estimated_seconds(n, shells);
    if shells <= MESH_MAX_SHELLS && mesh_cost < 0.5 * direct {
        Method::Mesh {
            window: Window::Tsc,
            grid: mesh::default_grid(shells),
        }
    } else {
        Method::Direct
    }
}

/// Check the shells and the box, the inputs shared by every method.
fn validate_frame(state: &ParticleState, shells: usize) -> Result<(), SpectraError> {
    if shells == 0 || shells > MAX_SHELLS {
        return Err(SpectraError::BadShells(shells));
    }
    if !(state.box_length.is_finite() && state.box_length > 0.0) {
        return Err(SpectraError::BadBox(state.box_length));
    }
    Ok(())
}

/// Check that every position and velocity is finite, naming the first that is not.
fn validate_particles(state: &ParticleState) -> Result<(), SpectraError> {
    for (index, (x, u)) in state.positions.iter().zip(&state.velocities).enumerate() {
        if !(x.is_finite() && u.is_finite()) {
            return Err(SpectraError::NonFinite { index });
        }
    }
    Ok(())
}

/// A direct sum's amplitudes, with the particles checked after it rather than before: a
/// non-finite position or velocity always makes an amplitude non-finite (NaN or ±∞ passes
/// through the exponential, every product and every sum; 0·∞ is NaN), so the pass over the
/// particles that names it is needed only then (it cost as much as a tenth of the first-shell
/// sum). Finite particles whose sums overflow are returned as they are, as before.
fn checked_after(
    state: &ParticleState,
    amps: ModeAmplitudes,
) -> Result<ModeAmplitudes, SpectraError> {
    let finite =
        amps.rho.iter().all(|c| c.is_finite()) && amps.p.iter().flatten().all(|c| c.is_finite());
    if !finite {
        validate_particles(state)?;
    }
    Ok(amps)
}

/// Amplitudes of shells 1..=`shells` by `method`.
pub fn amplitudes(
    state: &ParticleState,
    shells: usize,
    method: Method,
) -> Result<ModeAmplitudes, SpectraError> {
    validate_frame(state, shells)?;
    let method = match method {
        Method::Auto => choose_method(state.n(), shells),
        m => m,
    };
    match method {
        Method::Auto | Method::Direct => checked_after(state, direct::amplitudes(state, shells)),
        Method::Mesh { window, grid } => {
            // The deposit indexes the grid by position: the particles are checked first.
            validate_particles(state)?;
            mesh::amplitudes(state, shells, window, grid)
        }
    }
}

/// Shell 1's spectra R(1), P(1), P⊥(1) by [`direct::first_shell_amplitudes`]: the cheap sum
/// the dense growth samples take every cpp (equal to the direct sum's to round-off).
pub fn first_shell_spectra(state: &ParticleState) -> Result<Spectra, SpectraError> {
    Ok(first_shell_modes(state)?.spectra())
}

/// Shell 1's mode amplitudes ρ̂, p̂ by [`direct::first_shell_amplitudes`], checked as every
/// spectrum is: what [`first_shell_spectra`] reduces, for a caller that needs the amplitudes
/// too (the dense growth sampler's `growth_amplitudes`).
pub fn first_shell_modes(state: &ParticleState) -> Result<ModeAmplitudes, SpectraError> {
    validate_frame(state, 1)?;
    checked_after(state, direct::first_shell_amplitudes(state))
}

/// [`first_shell_modes`] and, from the same pass, shell 1's amplitudes of the density
/// (1/2π) Σ_j q(u_j) e^{ik·x_j} ([`direct::first_shell_amplitudes_weighted`]); ρ̂ and p̂ are
/// checked as [`first_shell_modes`] checks them.
pub fn first_shell_modes_weighted(
    state: &ParticleState,
    q: &(impl Fn(DVec3) -> f64 + Sync),
) -> Result<(ModeAmplitudes, Vec<Complex64>), SpectraError> {
    validate_frame(state, 1)?;
    let (amps, weighted) = direct::first_shell_amplitudes_weighted(state, q);
    Ok((checked_after(state, amps)?, weighted))
}

/// Shell spectra R, P, P⊥ of shells 1..=`shells` (m = 1) by `method`.
pub fn spectra(
    state: &ParticleState,
    shells: usize,
    method: Method,
) -> Result<Spectra, SpectraError> {
    Ok(amplitudes(state, shells, method)?.spectra())
}
