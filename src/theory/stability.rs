//! Growth rates of the Navier–Stokes–Enskog equations linearised about the HCS (docs/theory.md,
//! "Growth rates"; Garzó, PRE 72, 021106 (2005)): the transverse rate s⊥(k), the three
//! eigenvalues of the longitudinal 3×3 matrix, both per unit time at T = m = d = 1 and per
//! collision per particle, and the critical wavenumbers found numerically as their zero crossings
//! (which must agree with the closed forms of [`super::critical`]).

use std::f64::consts::PI;

use super::eigen::{eigenvalues_3x3, Complex};
use super::Coefficients;

/// GD99's first-order cooling-rate coefficient ζ_U (ζ = ζ₀ + ζ_U ∇·u) as used here: 0, i.e. not
/// implemented. It changes the longitudinal s(k) away from its zero crossing, not the crossing.
pub const ZETA_U: f64 = 0.0;

/// Dimensional hydrodynamic coefficients at the reference state T = m = d = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hydro {
    /// Number density n = 6φ/π.
    pub n: f64,
    /// Cooling rate ζ = ζ₀* ν₀.
    pub zeta: f64,
    /// Shear viscosity η = η* η₀.
    pub eta: f64,
    /// Bulk viscosity γ* η₀.
    pub bulk: f64,
    /// Thermal conductivity κ = κ* κ₀.
    pub kappa: f64,
    /// Diffusive heat conductivity μ = μ* κ₀/n.
    pub mu: f64,
    /// Reduced pressure p*.
    pub p_star: f64,
    /// g = 1 + φ ∂φ ln χ.
    pub g: f64,
    /// C_p = 1 + φ ∂φ ln p*.
    pub cp: f64,
    /// First-order cooling-rate coefficient ζ_U (see [`ZETA_U`]).
    pub zeta_u: f64,
    /// Collision frequency per particle ω = ω_E(1 − a₂/16), to express rates per cpp.
    pub omega: f64,
}

impl Hydro {
    /// The dimensional coefficients of one theory point.
    pub fn new(c: &Coefficients) -> Self {
        let n = 6.0 * c.phi / PI;
        let eta0 = 5.0 / (16.0 * PI.sqrt());
        let nu0 = n / eta0;
        let kappa0 = 15.0 * eta0 / 4.0;
        Self {
            n,
            zeta: c.zeta0 * nu0,
            eta: c.transport.eta * eta0,
            bulk: c.transport.gamma * eta0,
            kappa: c.transport.kappa * kappa0,
            mu: c.transport.mu * kappa0 / n,
            p_star: c.p_star,
            g: c.g,
            cp: c.cp,
            zeta_u: ZETA_U,
            omega: 4.0 * PI.sqrt() * n * c.chi * (1.0 - c.a2 / 16.0),
        }
    }

    /// Transverse growth rate per unit time: s⊥(k) = ζ/2 − η k²/(m n).
    pub fn s_transverse(&self, k: f64) -> f64 {
        0.5 * self.zeta - self.eta * k * k / self.n
    }

    /// The longitudinal matrix M(k) acting on (δn/n, δT/T, w∥) (docs/theory.md).
    pub fn longitudinal_matrix(&self, k: f64) -> [[f64; 3]; 3] {
        let d_kappa = 2.0 * self.kappa / (3.0 * self.n);
        let d_mu = 2.0 * self.mu / 3.0;
        let nu_l = (4.0 / 3.0 * self.eta + self.bulk) / self.n;
        let k2 = k * k;
        [
            [0.0, 0.0, -k],
            [
                -(self.zeta * self.g + d_mu * k2),
                -(0.5 * self.zeta + d_kappa * k2),
                -2.0 / 3.0 * (self.p_star + 1.5 * self.zeta_u) * k,
            ],
            [
                k * self.p_star * self.cp,
                k * self.p_star,
                0.5 * self.zeta - nu_l * k2,
            ],
        ]
    }

    /// The three longitudinal growth rates per unit time, largest real part first.
    pub fn s_longitudinal(&self, k: f64) -> [Complex; 3] {
        eigenvalues_3x3(&self.longitudinal_matrix(k))
    }

    /// s⊥(k) per collision per particle (divided by ω).
    pub fn s_transverse_per_cpp(&self, k: f64) -> f64 {
        self.s_transverse(k) / self.omega
    }

    /// The longitudinal growth rates per collision per particle (divided by ω).
    pub fn s_longitudinal_per_cpp(&self, k: f64) -> [Complex; 3] {
        self.s_longitudinal(k)
            .map(|z| Complex::new(z.re / self.omega, z.im / self.omega))
    }

    /// Closed-form transverse critical wavenumber k⊥ = √(nζ/(2η)) (in 1/d).
    pub fn k_vortex(&self) -> Option<f64> {
        let k2 = self.n * self.zeta / (2.0 * self.eta);
        (k2.is_finite() && k2 > 0.0).then(|| k2.sqrt())
    }

    /// Closed-form longitudinal critical wavenumber k∥² = (3/4)nζ(2g − C_p)/(C_p κ − nμ) (T = 1).
    pub fn k_cluster(&self) -> Option<f64> {
        let k2 = 0.75 * self.n * self.zeta * (2.0 * self.g - self.cp)
            / (self.cp * self.kappa - self.n * self.mu);
        (k2.is_finite() && k2 > 0.0).then(|| k2.sqrt())
    }

    /// The transverse critical wavenumber found numerically: the zero crossing of s⊥(k).
    pub fn k_vortex_numeric(&self) -> Option<f64> {
        find_crossing(|k| self.s_transverse(k), self.k_scale())
    }

    /// The longitudinal critical wavenumber found numerically: the zero crossing of the largest
    /// real part of the eigenvalues of M(k).
    pub fn k_cluster_numeric(&self) -> Option<f64> {
        find_crossing(|k| self.s_longitudinal(k)[0].re, self.k_scale())
    }

    /// A wavenumber of the order of the critical ones (√ of a rate over a diffusivity), to start
    /// the bracketing from.
    fn k_scale(&self) -> f64 {
        (self.n * self.zeta.abs() / self.eta).sqrt().max(1e-12)
    }
}

/// The k > 0 where `f` changes sign from positive (small k) to negative (large k), by bracketing
/// from `scale` and bisection to round-off; `None` where f is not positive at small k or never
/// turns negative (the mode is stable at every L, or unstable at every L).
fn find_crossing(f: impl Fn(f64) -> f64, scale: f64) -> Option<f64> {
    let mut lo = scale * 1e-6;
    if f(lo).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let mut hi = scale;
    let mut tries = 0;
    while f(hi) > 0.0 {
        lo = hi;
        hi *= 2.0;
        tries += 1;
        if tries > 200 || !hi.is_finite() {
            return None;
        }
    }
    // Bisection: robust whatever the shape of f; 200 halvings exhaust the f64 mantissa.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}
