//! The shear hold (`--hold-shear K2`; docs/run.md "Holding the shear modes down"): at every
//! rescaling the transverse current of every wave vector with 1 ≤ |n|² ≤ K2 is taken out of the
//! particles' velocities, so that no vortex can grow at those wave vectors, while their
//! longitudinal currents (the density and sound modes a cluster grows from) and the total
//! momentum (zero) are kept. The test of issue 26 item 5: do MD's clusters need the vortices?
//!
//! The projection. Let φ_p(x) be the M = 1 + 2m functions 1, cos(k·x), sin(k·x) of the m held
//! half-space wave vectors (k = 2πn/L; each stands for its −k), S = Σ_i φ(x_i)φ(x_i)ᵀ their Gram
//! matrix over the particles (M × M) and B = Σ_i φ(x_i) v_iᵀ (M × 3) the currents: row 0 is the
//! momentum, the cos and sin rows of k are Re j(k) and −Im j(k) of j(k) = Σ_i v_i e^{−ik·x_i}. The
//! wanted currents B′ are row 0 = 0 and, for each k, the rows' longitudinal parts k̂(k̂·b). The
//! smallest change of the 3N velocities (in Σ|Δv_i|², i.e. the least kinetic energy moved) that
//! gives B′ is Δv_i = Aᵀφ(x_i) with S A = B′ − B, so that Σ_i φ(x_i)(v_i + Δv_i)ᵀ = B′ exactly (to
//! round-off): the held modes' j⊥ becomes 0, their j∥ and every other particle-space direction
//! orthogonal to the φ_p are untouched. Other wave vectors' currents change only through the
//! φ_p's overlap with them on the particles (Σ_i φ_p(x_i) e^{−ik′·x_i}, of order √N against N):
//! plane waves sampled at particle positions are not exactly orthogonal, which is why the
//! change is solved through S rather than written as −(2/N) Re j⊥ e^{ik·x} (that would leave
//! j⊥ at O(1/√N) of its value and move momentum and j∥).
//!
//! The record: the kinetic energy the hold took out, Σ½v² before minus after (m = 1), in units of
//! the held modes' equipartition 2·m·T (each ±k pair has two transverse polarisations with a cos
//! and a sin part, four quadratic degrees of freedom of ½T each; T the engine's temperature
//! before the hold), per hold: 1 means the modes held a thermal gas's share, ≫ 1 a vortex.
//!
//! The cadence: at every rescaling (`rescale_every`, 1 cpp by default), after the sample of that
//! cpp and before the rescaling to T0, so every sample shows what grew back in one rescaling
//! interval, and the rescale restores T = T0 as in the paper's protocol. Why not more often: at
//! the boxes studied the fastest vortex grows at s ≤ 0.1 per cpp (VALIDATION.md's growth rates),
//! a factor e^0.1 = 1.1 per cpp, so a mode zeroed every cpp regrows only to its one-cpp thermal
//! share and never to a vortex; each hold costs a synchronisation and a re-prediction of every
//! event, about what one rescaling costs.

use glam::DVec3;

use crate::error::InputError;
use crate::finite_k::fields::{ModeSet, MAX_K2};
use crate::spectra::modes::Mode;

/// The time-series column of the hold: the energy removed per hold since the previous row, in
/// units of the held modes' equipartition (module docs).
pub const COLUMN: &str = "shear_removed";

/// The least particles per basis function: below it the Gram matrix of the sampled plane waves
/// is far from N/2 times the identity and the projection would move the other modes' currents
/// by a large share (their overlap is of order √N per function).
pub const PARTICLES_PER_FUNCTION: usize = 10;

/// The hold's wave vectors for `--hold-shear K2`, checked: K2 in 1..=9 (the lowest wave vectors,
/// as [`crate::finite_k`] measures them) and at least [`PARTICLES_PER_FUNCTION`] particles per
/// basis function of the projection. One line naming `option`.
pub fn check(option: &str, k2: u32, n: usize) -> Result<ModeSet, InputError> {
    let set = ModeSet::up_to(i64::from(k2)).map_err(|e| InputError::new(option, e))?;
    let functions = 1 + 2 * set.modes.len();
    if n < PARTICLES_PER_FUNCTION * functions {
        return Err(InputError::new(
            option,
            format!(
                "{k2} holds {} wave vectors ({functions} functions), and N = {n} is below the \
                 {} particles the projection needs ({PARTICLES_PER_FUNCTION} per function): use \
                 a smaller K2 or a larger box (max K2 is {MAX_K2})",
                set.modes.len(),
                PARTICLES_PER_FUNCTION * functions
            ),
        ));
    }
    Ok(set)
}

/// What one hold did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Removal {
    /// Kinetic energy taken out, Σ½v² before minus after (m = 1, engine units).
    pub energy: f64,
    /// The held modes' equipartition energy 2·m·T, T the temperature before the hold.
    pub equipartition: f64,
}

impl Removal {
    /// The energy removed in units of the held modes' equipartition.
    pub fn relative(&self) -> f64 {
        self.energy / self.equipartition
    }
}

/// The basis functions 1, cos(k·x), sin(k·x) of `modes` at `x` (box side `l`), into `out`.
fn basis(modes: &[Mode], l: f64, x: DVec3, out: &mut [f64]) {
    out[0] = 1.0;
    let two_pi_over_l = 2.0 * std::f64::consts::PI / l;
    for (m, pair) in modes.iter().zip(out[1..].chunks_exact_mut(2)) {
        let kx = two_pi_over_l * (m[0] as f64 * x.x + m[1] as f64 * x.y + m[2] as f64 * x.z);
        let (s, c) = kx.sin_cos();
        pair[0] = c;
        pair[1] = s;
    }
}

/// Solve S X = B in place (`b` holds B, M rows of 3, and becomes X) for the symmetric positive
/// definite `s` (M × M, row-major; overwritten by its Cholesky factor). `Err` where S is not
/// positive definite (a degenerate particle configuration).
fn cholesky_solve(s: &mut [f64], b: &mut [DVec3], m: usize) -> Result<(), String> {
    for j in 0..m {
        let mut d = s[j * m + j];
        for k in 0..j {
            d -= s[j * m + k] * s[j * m + k];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(format!(
                "the plane waves' Gram matrix is singular at function {j}"
            ));
        }
        let d = d.sqrt();
        s[j * m + j] = d;
        for i in j + 1..m {
            let mut v = s[i * m + j];
            for k in 0..j {
                v -= s[i * m + k] * s[j * m + k];
            }
            s[i * m + j] = v / d;
        }
    }
    // L y = b, then Lᵀ x = y.
    for i in 0..m {
        let mut v = b[i];
        for k in 0..i {
            v -= s[i * m + k] * b[k];
        }
        b[i] = v / s[i * m + i];
    }
    for i in (0..m).rev() {
        let mut v = b[i];
        for k in i + 1..m {
            v -= s[k * m + i] * b[k];
        }
        b[i] = v / s[i * m + i];
    }
    Ok(())
}

/// Take the transverse current of every wave vector of `set` out of `velocities` (particles at
/// `positions`, box side `l`), keeping their longitudinal currents and setting the momentum to
/// zero, by the least change of the velocities (module docs). `Err`: a singular Gram matrix.
pub fn hold(
    set: &ModeSet,
    l: f64,
    positions: &[DVec3],
    velocities: &mut [DVec3],
) -> Result<Removal, String> {
    let modes = &set.modes;
    let m = 1 + 2 * modes.len();
    let n = positions.len();
    let mut phi = vec![0.0; n * m];
    let mut gram = vec![0.0; m * m];
    let mut currents = vec![DVec3::ZERO; m];
    for ((x, v), f) in positions
        .iter()
        .zip(velocities.iter())
        .zip(phi.chunks_exact_mut(m))
    {
        basis(modes, l, *x, f);
        for (p, &fp) in f.iter().enumerate() {
            currents[p] += fp * *v;
            // The lower triangle only: the factorisation reads no more.
            for (q, &fq) in f[..=p].iter().enumerate() {
                gram[p * m + q] += fp * fq;
            }
        }
    }
    let before: f64 = velocities.iter().map(|v| v.length_squared()).sum::<f64>() / 2.0;
    let mean = currents[0] / n as f64;
    let temperature = velocities
        .iter()
        .map(|v| (*v - mean).length_squared())
        .sum::<f64>()
        / (3.0 * n as f64);
    // B′ − B: the momentum to zero, each held row's transverse part to zero.
    let mut change = vec![DVec3::ZERO; m];
    change[0] = -currents[0];
    for (k, mode) in modes.iter().enumerate() {
        let khat = DVec3::new(mode[0] as f64, mode[1] as f64, mode[2] as f64).normalize();
        for p in [1 + 2 * k, 2 + 2 * k] {
            let b = currents[p];
            change[p] = -(b - khat * khat.dot(b));
        }
    }
    cholesky_solve(&mut gram, &mut change, m)?;
    for (v, f) in velocities.iter_mut().zip(phi.chunks_exact(m)) {
        *v += f
            .iter()
            .zip(&change)
            .fold(DVec3::ZERO, |acc, (&fp, a)| acc + fp * *a);
    }
    let after: f64 = velocities.iter().map(|v| v.length_squared()).sum::<f64>() / 2.0;
    Ok(Removal {
        energy: before - after,
        equipartition: 2.0 * modes.len() as f64 * temperature,
    })
}
