//! The physical scales of a long run as logarithms (issue 24 item 7). The rescaling keeps the
//! engines' velocities near √T0, and the physical temperature T = T_engine/S², the factor S and
//! the time (which grows like S) are reconstructed from it: at small e they pass the range of a
//! normal f64 within a few thousand cpp (T below 2.2e-308 from cpp ≈ 2600 at e = 0.4, the time
//! above 1.8e308 from ≈ 5200). Their logarithms stay near −10³…10³ at any length.
//!
//! The plain values are still computed as before, operation for operation, so that while they
//! fit their bits are those of earlier versions (tests/all/golden.rs compares them); the logs are
//! carried beside them and are taken over where the plain value is no longer normal.

/// ln(eᵃ + eᵇ) without leaving f64's range (a sum of two logarithms' numbers); −∞ is the log of 0.
pub fn ln_add(a: f64, b: f64) -> f64 {
    let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
    if lo == f64::NEG_INFINITY {
        return hi;
    }
    hi + (lo - hi).exp().ln_1p()
}

/// Whether `x`, whose logarithm is `ln_x`, is a value the plain columns and keys may show: a
/// normal f64, or an exact 0 (ln −∞: the time at the start); never a subnormal (digits lost),
/// a 0 that is an underflow, or an infinity.
pub fn fits(x: f64, ln_x: f64) -> bool {
    x.is_normal() || (x == 0.0 && ln_x == f64::NEG_INFINITY)
}

/// ln of a quantity whose plain value is `plain` and whose carried logarithm is `carried`:
/// ln(plain) where the plain value is normal (so the two columns agree to the bit there), the
/// carried logarithm beyond.
pub fn ln_of(plain: f64, carried: f64) -> f64 {
    if plain.is_normal() && plain > 0.0 {
        plain.ln()
    } else {
        carried
    }
}

/// The plain value for output: `Some` where it [`fits`], `None` (null, an empty cell) beyond.
pub fn shown(x: f64, ln_x: f64) -> Option<f64> {
    fits(x, ln_x).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_add_as_the_numbers_do_and_pass_the_range() {
        let (a, b) = (3.0_f64, 5.0_f64);
        assert!((ln_add(a.ln(), b.ln()) - 8.0_f64.ln()).abs() < 1e-15);
        assert_eq!(ln_add(f64::NEG_INFINITY, 2.0), 2.0);
        assert_eq!(ln_add(2.0, f64::NEG_INFINITY), 2.0);
        // 1e300 + 1e300 overflows nothing in logs: ln 2 + 300 ln 10.
        let l = 300.0 * 10.0_f64.ln();
        assert!((ln_add(l, l) - (l + 2.0_f64.ln())).abs() < 1e-12);
        let inf = f64::INFINITY;
        assert!(fits(0.0, -inf) && fits(1.0, 0.0) && !fits(1e-310, -713.8));
        assert!(!fits(0.0, -800.0) && !fits(inf, 800.0) && !fits(f64::NAN, 0.0));
        assert_eq!(ln_of(2.0, 7.0), 2.0_f64.ln());
        assert_eq!(ln_of(0.0, -800.0), -800.0);
        assert_eq!(shown(f64::INFINITY, 800.0), None);
    }
}
