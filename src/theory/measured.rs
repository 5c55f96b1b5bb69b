//! The theory with a measured cooling rate (issue 17, item 2; docs/theory-measured-zeta.md):
//! ζ₀* scaled by R/haff_rate(e), R = −d ln T/d(cpp) measured in MD, and the self-consistent box
//! size at which such a theory's critical length equals the box whose cooling was measured.
//!
//! Where the scaled ζ₀* enters is a choice ([`ZetaScope`]): the two stability conditions only
//! (L_vortex ∝ √(η*/ζ₀*), L_cluster ∝ √((κ*C_p − μ*)/(ζ₀*(2g − C_p))), the growth rates and
//! Haff's rate), or also the Chapman–Enskog transport coefficients, whose ζ₀* terms
//! (ν_η* − ζ₀*/2, ν_κ* − 2ζ₀*, μ_k*) come from the same cooling of the reference state.
//! [`ZetaScope::Everywhere`] is the default; the document gives the reasons.

use super::{evaluate_with, haff, Coefficients, Sonine};

/// Where a measured ζ₀* replaces the theory's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZetaScope {
    /// In the stability conditions and in η*, κ*, μ* (the default).
    #[default]
    Everywhere,
    /// In the stability conditions only; η*, κ*, μ* keep the theory's ζ₀*.
    Stability,
}

impl ZetaScope {
    /// The name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            ZetaScope::Everywhere => "everywhere",
            ZetaScope::Stability => "stability",
        }
    }
}

/// The factor R/haff_rate(e) by which a measured cooling rate `rate` scales ζ₀*.
pub fn zeta_scale(e: f64, rate: f64) -> f64 {
    rate / haff::haff_rate(e)
}

/// The theory at (e, φ, variant) with the cooling rate per cpp `rate` in place of Haff's:
/// `haff_rate()` of the result is `rate`.
pub fn evaluate_measured(
    e: f64,
    phi: f64,
    sonine: Sonine,
    rate: f64,
    scope: ZetaScope,
) -> Coefficients {
    evaluate_with(e, phi, sonine, zeta_scale(e, rate), scope)
}

/// The box size L at which `critical(rate(L)) = L`, where `rate(L)` is a measured cooling rate
/// as a function of the box (interpolated between the measured sizes) and `critical(R)` the
/// critical length of the theory with that rate: the first sign change of critical(rate(L)) − L
/// on [lo, hi], scanned in 400 steps and refined by bisection to 1e-9 relative. `None` where
/// the difference never changes sign there (or the theory is stable at every L).
pub fn self_consistent_length(
    rate: &dyn Fn(f64) -> f64,
    critical: &dyn Fn(f64) -> Option<f64>,
    (lo, hi): (f64, f64),
) -> Option<f64> {
    let f = |l: f64| critical(rate(l)).map(|c| c - l);
    let steps = 400;
    let at = |i: usize| lo + (hi - lo) * i as f64 / steps as f64;
    let mut prev = (at(0), f(at(0)));
    for i in 1..=steps {
        let l = at(i);
        let v = f(l);
        if let (Some(a), Some(b)) = (prev.1, v) {
            if a == 0.0 {
                return Some(prev.0);
            }
            if a.signum() != b.signum() {
                let (mut x0, mut x1, mut f0) = (prev.0, l, a);
                while x1 - x0 > 1e-9 * x1.abs() {
                    let m = 0.5 * (x0 + x1);
                    match f(m) {
                        Some(fm) if fm.signum() == f0.signum() => (x0, f0) = (m, fm),
                        Some(_) => x1 = m,
                        None => return None,
                    }
                }
                return Some(0.5 * (x0 + x1));
            }
        }
        prev = (l, v);
    }
    None
}

/// Linear interpolation of `(x, y)` points (ascending x) at `x`, constant beyond the ends.
pub fn interpolate(points: &[(f64, f64)], x: f64) -> Option<f64> {
    let first = points.first()?;
    let last = points.last()?;
    if x <= first.0 {
        return Some(first.1);
    }
    if x >= last.0 {
        return Some(last.1);
    }
    points.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (x >= x0 && x <= x1).then(|| y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_inside_and_flat_outside() {
        let p = [(10.0, 0.2), (20.0, 0.3)];
        assert_eq!(interpolate(&p, 5.0), Some(0.2));
        assert_eq!(interpolate(&p, 25.0), Some(0.3));
        assert!((interpolate(&p, 15.0).unwrap() - 0.25).abs() < 1e-15);
        assert_eq!(interpolate(&[], 1.0), None);
    }

    #[test]
    fn a_constant_rate_gives_the_theory_length() {
        // With rate(L) constant, the fixed point is the critical length itself.
        let c = |_r: f64| Some(23.5);
        let l = self_consistent_length(&|_l| 0.3, &c, (5.0, 60.0)).unwrap();
        assert!((l - 23.5).abs() < 1e-7, "{l}");
    }
}
