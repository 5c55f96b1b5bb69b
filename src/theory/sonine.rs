//! The two first-Sonine variants and the collision frequencies ν_η*, ν_κ* (= ν_μ*) they give;
//! this is the only place where the variants differ (docs/theory.md §3).

use super::chi::{a2, chi};

/// Which first-Sonine approximation of the Navier–Stokes distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sonine {
    /// Standard: Maxwellian weight (Garzó & Dufty, PRE 59, 5895 (1999)).
    Standard,
    /// Modified: HCS weight (Garzó, Santos & Montanero, Physica A 376, 94 (2007)).
    Modified,
}

impl Sonine {
    /// Both variants, standard first.
    pub const ALL: [Sonine; 2] = [Sonine::Standard, Sonine::Modified];

    /// The name used in outputs: `standard` or `modified`.
    pub fn name(self) -> &'static str {
        match self {
            Sonine::Standard => "standard",
            Sonine::Modified => "modified",
        }
    }

    /// Reduced collision frequency of the shear viscosity, ν_η* = χ(3−α)(1+α)/4 · (1 + c a₂)
    /// with c = −1/32 (standard) or 7/16 (modified).
    pub fn nu_eta(self, e: f64, phi: f64) -> f64 {
        let a = a2(e);
        let correction = match self {
            Sonine::Standard => 1.0 - a / 32.0,
            Sonine::Modified => 1.0 + 7.0 * a / 16.0,
        };
        chi(phi) * (3.0 - e) * (1.0 + e) / 4.0 * correction
    }

    /// Reduced collision frequency of the heat flux, ν_κ* = ν_μ* =
    /// χ(1+α)/3 · [1 + 33(1−α)/16 + c(α) a₂] with c = (19 − 3α)/512 (standard) or
    /// (947 − 579α)/256 (modified).
    pub fn nu_kappa(self, e: f64, phi: f64) -> f64 {
        let a = a2(e);
        let c = match self {
            Sonine::Standard => (19.0 - 3.0 * e) / 512.0,
            Sonine::Modified => (947.0 - 579.0 * e) / 256.0,
        };
        chi(phi) * (1.0 + e) / 3.0 * (1.0 + 33.0 * (1.0 - e) / 16.0 + c * a)
    }
}

impl std::fmt::Display for Sonine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
