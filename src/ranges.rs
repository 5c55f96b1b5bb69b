//! The accepted ranges of the restitution e and the solids fraction φ, checked by every entry
//! point before any work: the subcommands' options (`cli`) and scene files (`protocol::scene`).

use crate::error::InputError;

/// The freezing point of hard spheres: above it the homogeneous fluid is not the stable phase and
/// the Carnahan–Starling χ used by the theory no longer describes it.
pub const PHI_FREEZING: f64 = 0.494;

/// Above this solids fraction the Enskog Navier–Stokes theory is least reliable (velocity
/// correlations): accepted with a warning.
pub const PHI_WARN: f64 = 0.3;

/// Check restitution coefficients: each must lie in (0, 1].
pub fn check_restitution(option: &str, values: &[f64]) -> Result<(), InputError> {
    for &e in values {
        if !(e > 0.0 && e <= 1.0) {
            return Err(InputError::new(
                option,
                format!("restitution {e} is outside the allowed range (0, 1]"),
            ));
        }
    }
    Ok(())
}

/// Check solids fractions: each must lie in (0, 0.494). Returns one warning line for values above
/// 0.3, where the theory is least reliable.
pub fn check_phi(option: &str, values: &[f64]) -> Result<Vec<String>, InputError> {
    let mut warnings = Vec::new();
    for &phi in values {
        if !(phi > 0.0 && phi < PHI_FREEZING) {
            return Err(InputError::new(
                option,
                format!(
                    "solids fraction {phi} is outside the allowed range (0, {PHI_FREEZING}) (0.494 is the hard-sphere freezing point)"
                ),
            ));
        }
        if phi > PHI_WARN && warnings.is_empty() {
            warnings.push(format!(
                "warning: {option} {phi} is above {PHI_WARN}, where the Enskog Navier–Stokes theory is least reliable"
            ));
        }
    }
    Ok(warnings)
}

/// `v` as a message shows it: as typed for ordinary magnitudes, in e-notation below 10⁻⁴ or from
/// 10⁶ (Rust's `{}` writes 1e-320 with 320 digits and 1e30 with 31).
pub fn shown(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

/// `v` if it is a positive finite number, else the one refusal naming `option` (every command's
/// cpp, sample interval, TC and softness are checked here, so they are refused alike).
pub fn positive(option: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(InputError::new(
            option,
            format!("{v} must be a positive number"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_and_phi_ranges_are_enforced() {
        assert!(check_restitution("--e", &[1.0, 0.01]).is_ok());
        assert!(check_restitution("--e", &[0.0]).is_err());
        assert!(check_restitution("--e", &[1.0001]).is_err());
        assert!(check_phi("--phi", &[0.0]).is_err());
        assert!(check_phi("--phi", &[0.494]).is_err());
        assert_eq!(check_phi("--phi", &[0.1]).unwrap().len(), 0);
        assert_eq!(check_phi("--phi", &[0.35]).unwrap().len(), 1);
    }
}
