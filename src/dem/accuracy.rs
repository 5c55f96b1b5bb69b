//! Warnings for dem settings the engines run but cannot run accurately, each with the error
//! measured against edmd (docs/extremes.md, "Accuracy warnings"; issue 19 item 5). The protocol's
//! `check_settings` prints them before the run; nothing here refuses.
//!
//! Two limits, both measured with dem-cpu (f64, S = 30) against edmd from the same melted states,
//! the Haff rate per cpp over 10–20 cpp (tests/all/extremes.rs, `measure_softness_against_edmd`
//! and `measure_small_n_against_edmd`, 2026-12-21):
//! - the softness ε: soft spheres collide for a fraction ε of the mean free time, and the gas of
//!   overlapping pairs is not the hard-sphere gas: the error grows with ε, and sooner in a dilute
//!   gas (negative: fewer collisions) than in a dense one (positive);
//! - the number of spheres N: each rescale to T0 biases the energy by about −Var(P)/KE², with P
//!   the elastic energy of the open contacts, ∝ ε/N (src/dem/rescaling.rs); below N ≈ 30 that
//!   bias is several % of the cooling.

/// A measured error of dem's Haff rate against edmd's: dem/edmd − 1 and its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredError {
    /// Solids fraction φ of the measurement.
    pub phi: f64,
    /// Softness ε.
    pub softness: f64,
    /// Number of spheres.
    pub n: usize,
    /// Restitution e.
    pub e: f64,
    /// dem/edmd − 1 of the Haff rate (mean over seeds).
    pub error: f64,
    /// Standard error of that mean over the seeds.
    pub standard_error: f64,
}

/// The error the warnings allow: the trade table's default rule (docs/trade/trade.md: 2%).
pub const MAX_EXPECTED_ERROR: f64 = 0.02;

const fn row(phi: f64, softness: f64, n: usize, e: f64, error: f64, se: f64) -> MeasuredError {
    MeasuredError {
        phi,
        softness,
        n,
        e,
        error,
        standard_error: se,
    }
}

/// The softness measurements, N = 1000, e = 0.8, 3 seeds, 10 cpp (`measure_softness_against_edmd`),
/// and the trade table's ε = 0.1 row (N = 2096, e = 0.4, S = 10–100, dem-cpu f64: −3.0 … −3.4%).
/// Within 1% at ε ≤ 0.03 for φ = 0.05 and at ε ≤ 0.1 for φ = 0.3.
pub const SOFTNESS_ERRORS: &[MeasuredError] = &[
    row(0.05, 0.03, 1000, 0.8, -0.0023, 0.0084),
    row(0.05, 0.1, 1000, 0.8, -0.0491, 0.0163),
    row(0.05, 0.1, 2096, 0.4, -0.0325, 0.0035),
    row(0.3, 0.03, 1000, 0.8, -0.0016, 0.0017),
    row(0.3, 0.1, 1000, 0.8, -0.0061, 0.0108),
    row(0.3, 0.3, 1000, 0.8, 0.0304, 0.0163),
    row(0.3, 1.0, 1000, 0.8, 0.0437, 0.0117),
];

/// The small-N measurements, φ = 0.05, ε = 0.01, 8 seeds, 20 cpp (`measure_small_n_against_edmd`).
pub const SMALL_N_ERRORS: &[MeasuredError] = &[
    row(0.05, 0.01, 4, 0.9, 0.114, 0.069),
    row(0.05, 0.01, 10, 0.9, 0.081, 0.042),
    row(0.05, 0.01, 30, 0.9, 0.029, 0.031),
    row(0.05, 0.01, 100, 0.9, 0.030, 0.016),
    row(0.05, 0.01, 4, 0.99, 0.017, 0.126),
    row(0.05, 0.01, 10, 0.99, -0.083, 0.064),
];

/// Below this N a run warns (the measured error at N = 10 is 8% ± 4%, at N = 30 3% ± 3%).
pub const MIN_ACCURATE_N: usize = 30;

/// The measured rows of the φ nearest to `phi` (the dilute or the dense set).
fn nearest_phi(rows: &[MeasuredError], phi: f64) -> Vec<MeasuredError> {
    let nearest = rows
        .iter()
        .map(|r| r.phi)
        .min_by(|a, b| (a - phi).abs().total_cmp(&(b - phi).abs()))
        .unwrap_or(phi);
    rows.iter().copied().filter(|r| r.phi == nearest).collect()
}

fn percent(r: &MeasuredError) -> String {
    format!(
        "{:+.1}% ± {:.1}% at ε = {}, N = {}, e = {}",
        100.0 * r.error,
        100.0 * r.standard_error,
        r.softness,
        r.n,
        r.e
    )
}

/// The warnings for a dem run of `n` spheres at solids fraction `phi` and softness `softness`,
/// each one line naming the option to change (the caller prefixes `warning: `).
pub fn accuracy_warnings(phi: f64, n: usize, softness: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    let rows = nearest_phi(SOFTNESS_ERRORS, phi);
    // The largest measured ε still within MAX_EXPECTED_ERROR (and within twice it at two
    // standard errors), and the measured rows that are not: between the two the error is not
    // measured, so a setting past the limit quotes the rows beyond it.
    let accurate = |r: &MeasuredError| {
        r.error.abs() + 2.0 * r.standard_error <= 2.0 * MAX_EXPECTED_ERROR
            && r.error.abs() <= MAX_EXPECTED_ERROR
    };
    let limit = rows
        .iter()
        .filter(|r| accurate(r))
        .map(|r| r.softness)
        .fold(0.0, f64::max);
    let off: Vec<String> = rows.iter().filter(|r| !accurate(r)).map(percent).collect();
    if limit > 0.0 && softness > limit && !off.is_empty() {
        warnings.push(format!(
            "--softness {softness}: softer than dem is accurate at phi = {phi} (measured at phi = {}: within {:.0}% up to ε = {limit}); against edmd its Haff rate was {} (docs/extremes.md): use --softness {limit} or less",
            rows[0].phi,
            100.0 * MAX_EXPECTED_ERROR,
            off.join(", ")
        ));
    }
    if n < MIN_ACCURATE_N {
        let measured: Vec<String> = SMALL_N_ERRORS
            .iter()
            .filter(|r| r.n < MIN_ACCURATE_N)
            .map(percent)
            .collect();
        warnings.push(format!(
            "--n {n}: too few spheres for dem to cool as hard spheres do (each rescale to T0 biases the energy by the fluctuation of the contacts' elastic energy, ∝ ε/N); against edmd its Haff rate was {} (docs/extremes.md): use --n {MIN_ACCURATE_N} or more, or --backend edmd",
            measured.join(", ")
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_quiet_and_the_measured_inaccurate_settings_warn() {
        // ε = 0.01, N = 2096 (the defaults), φ from 0.05 to 0.3: quiet.
        for phi in [0.01, 0.05, 0.15, 0.3, 0.45] {
            assert!(accuracy_warnings(phi, 2096, 0.01).is_empty(), "{phi}");
        }
        // Dilute: ε = 0.1 was −3 … −5%: warns naming --softness with 0.03.
        let w = accuracy_warnings(0.05, 2096, 0.1);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("--softness 0.1:") && w[0].contains("--softness 0.03 or less"),
            "{}",
            w[0]
        );
        assert!(w[0].contains("-4.9%"), "{}", w[0]);
        // Dense: ε = 0.1 is fine, ε = 1 was +4.4%: warns with 0.1.
        assert!(accuracy_warnings(0.3, 2096, 0.1).is_empty());
        let w = accuracy_warnings(0.3, 2096, 1.0);
        assert!(
            w.len() == 1 && w[0].contains("+4.4%") && w[0].contains("--softness 0.1 or less"),
            "{w:?}"
        );
        // N = 4 warns naming --n, N = 30 does not.
        let w = accuracy_warnings(0.05, 4, 0.01);
        assert!(
            w.len() == 1 && w[0].starts_with("--n 4:") && w[0].contains("+11.4%"),
            "{w:?}"
        );
        assert!(accuracy_warnings(0.05, 30, 0.01).is_empty());
    }
}
