//! Enskog kinetic theory of the homogeneous cooling state of smooth inelastic hard spheres at
//! Navier–Stokes order, in the standard and modified first Sonine approximations (docs/theory.md):
//! transport coefficients, the critical lengths L_vortex/d and L_cluster/d, growth rates of the
//! linearised equations, Haff's cooling rate per collision, the figure of the critical lengths,
//! and the same with a measured cooling rate ([`measured`]).
//!
//! Everything is a pure f64 function of (e, φ, variant); [`evaluate`] gathers one point.

pub mod chi;
pub mod critical;
pub mod eigen;
pub mod haff;
pub mod measured;
pub mod measured_transport;
pub mod plot;
pub mod sonine;
pub mod stability;
pub mod transport;

pub use eigen::Complex;
pub use sonine::Sonine;
pub use stability::Hydro;

/// Every quantity of docs/theory.md at one (e, φ, variant). Reduced quantities as in GD99; lengths in
/// units of d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// Restitution coefficient e (α).
    pub e: f64,
    /// Solids fraction φ.
    pub phi: f64,
    /// The Sonine variant.
    pub sonine: Sonine,
    /// χ (Carnahan–Starling).
    pub chi: f64,
    /// ∂φ ln χ.
    pub dlnchi_dphi: f64,
    /// HCS cumulant a₂.
    pub a2: f64,
    /// Reduced pressure p*.
    pub p_star: f64,
    /// Reduced cooling rate ζ₀*.
    pub zeta0: f64,
    /// Collision frequency ν_η*.
    pub nu_eta: f64,
    /// Collision frequency ν_κ* (= ν_μ*).
    pub nu_kappa: f64,
    /// The transport coefficients η_k*, γ*, η*, κ_k*, κ*, μ_k*, μ* ([`transport::Transport`]).
    pub transport: transport::Transport,
    /// g = 1 + φ ∂φ ln χ.
    pub g: f64,
    /// C_p = 1 + φ ∂φ ln p*.
    pub cp: f64,
    /// L_vortex/d; `None` where the transverse mode is stable at every L.
    pub l_vortex: Option<f64>,
    /// L_cluster/d; `None` where the longitudinal mode is stable at every L.
    pub l_cluster: Option<f64>,
    /// d ln T/d(cpp) in the HCS (negative).
    pub dlnt_dcpp: f64,
}

impl Coefficients {
    /// −d ln T/d(cpp), the contract's `haff_rate`.
    pub fn haff_rate(&self) -> f64 {
        -self.dlnt_dcpp
    }

    /// The dimensional coefficients for growth rates.
    pub fn hydro(&self) -> Hydro {
        Hydro::new(self)
    }

    /// Whether the longitudinal equations are ill-posed: κ*C_p − μ* ≤ 0 while the gas cools, so
    /// the effective heat diffusivity is negative and short waves grow at every L (the standard
    /// variant below e ≈ 0.19 in the dilute limit, 0.17 at φ = 0.1; never the modified one in
    /// (0, 1]). L_cluster is then `None`, though not because the mode is stable.
    pub fn heat_mode_ill_posed(&self) -> bool {
        self.zeta0 > 0.0 && self.transport.kappa * self.cp - self.transport.mu <= 0.0
    }

    /// Which instability sets in at the smaller box: `Some("vortex")`, `Some("cluster")`, or
    /// `None` where neither is unstable at any L or the heat mode is ill-posed.
    pub fn first_instability(&self) -> Option<&'static str> {
        if self.heat_mode_ill_posed() {
            return None;
        }
        match (self.l_vortex, self.l_cluster) {
            (Some(v), Some(c)) => Some(if v <= c { "vortex" } else { "cluster" }),
            (Some(_), None) => Some("vortex"),
            (None, Some(_)) => Some("cluster"),
            (None, None) => None,
        }
    }
}

/// Evaluate docs/theory.md at restitution `e` ∈ (0, 1] and solids fraction `phi` ∈ (0, 0.494).
pub fn evaluate(e: f64, phi: f64, sonine: Sonine) -> Coefficients {
    evaluate_with(e, phi, sonine, 1.0, measured::ZetaScope::Everywhere)
}

/// [`evaluate`] with the reduced cooling rate ζ₀* multiplied by `zeta_scale` where `scope` says
/// ([`measured`]): in the stability conditions (critical lengths, growth rates, Haff's rate) and,
/// for [`measured::ZetaScope::Everywhere`], in the transport coefficients too. `zeta_scale` = 1
/// is the plain theory whatever the scope.
pub fn evaluate_with(
    e: f64,
    phi: f64,
    sonine: Sonine,
    zeta_scale: f64,
    scope: measured::ZetaScope,
) -> Coefficients {
    let zeta_theory = chi::zeta0_star(e, phi);
    let zeta0 = zeta_scale * zeta_theory;
    let t = match scope {
        measured::ZetaScope::Everywhere => transport::transport_with_zeta0(e, phi, sonine, zeta0),
        measured::ZetaScope::Stability => transport::transport(e, phi, sonine),
    };
    let g = chi::g_factor(phi);
    let cp = chi::c_p(e, phi);
    Coefficients {
        e,
        phi,
        sonine,
        chi: chi::chi(phi),
        dlnchi_dphi: chi::dlnchi_dphi(phi),
        a2: chi::a2(e),
        p_star: chi::p_star(e, phi),
        zeta0,
        nu_eta: sonine.nu_eta(e, phi),
        nu_kappa: sonine.nu_kappa(e, phi),
        g,
        cp,
        l_vortex: critical::l_vortex(phi, t.eta, zeta0),
        l_cluster: critical::l_cluster(phi, t.kappa, t.mu, zeta0, cp, g),
        transport: t,
        dlnt_dcpp: zeta_scale * haff::dlnt_dcpp(e),
    }
}
