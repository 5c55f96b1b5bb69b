//! The growth-rate fit of an unstable mode (docs: the window rule in `crate::scan::growth`'s
//! module documentation): the exponential growth of P(1) (vortex) or R(1) (cluster) against cpp,
//! fitted over the window where it is exponential, and its first saturation. Below both of its
//! users: the run protocol's dense sampling ([`crate::protocol::growth_sampling`], which stops
//! sampling densely at the first saturation) and the scan's replica lines and reports.
//!
//! **Convention.** A squared amplitude grows at twice the amplitude's rate, so the stored `rate`
//! is half the fitted slope of ln X(1) against cpp: directly the s(k)/ω of
//! [`crate::theory::Hydro`] (amplitude growth per collision per particle).

use serde_json::{json, Value};

/// The least rise of ln X(1) above its floor that has an exponential stretch worth fitting.
pub const MIN_RISE: f64 = 2.995_732_273_553_991; // ln 20

/// Samples without a new maximum that mark the first saturation …
pub const STALL: usize = 3;

/// … spanning at least this many cpp: with dense samples (every cpp) three samples are too short
/// a pause, the noise of a slow rise makes them; with the regular 10 cpp, three samples are 30.
pub const STALL_CPP: f64 = 5.0;

/// Lower and upper cut of the window, as fractions of the rise.
pub const WINDOW: (f64, f64) = (0.3, 0.7);

/// One fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowthFit {
    /// Amplitude growth rate per cpp (half the slope of ln X(1)).
    pub rate: f64,
    /// Its standard error from the least-squares residuals.
    pub stderr: f64,
    /// cpp of the window's first sample.
    pub from_cpp: f64,
    /// cpp of its last sample.
    pub to_cpp: f64,
    /// Samples in the window.
    pub samples: usize,
}

impl GrowthFit {
    /// The replica line's object.
    pub fn to_json(self) -> Value {
        json!({
            "rate": self.rate,
            "stderr": self.stderr,
            "from_cpp": self.from_cpp,
            "to_cpp": self.to_cpp,
            "samples": self.samples,
        })
    }
}

/// Least-squares slope of y against x and its standard error (`None` below 3 points).
pub fn slope(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let b = sxy / sxx;
    let ssr: f64 = x
        .iter()
        .zip(y)
        .map(|(a, c)| {
            let r = c - my - b * (a - mx);
            r * r
        })
        .sum();
    Some((b, (ssr / (nf - 2.0) / sxx).sqrt()))
}

/// The first saturation of y = ln X(1) sampled at `cpp` (module documentation): the index of the
/// running maximum once it is [`MIN_RISE`] above the floor y[0] and has not grown for [`STALL`]
/// samples spanning at least [`STALL_CPP`]; `None` where that has not happened (yet).
pub fn first_saturation(cpp: &[f64], y: &[f64]) -> Option<usize> {
    let floor = *y.first()?;
    let (mut best, mut best_i, mut since) = (floor, 0, 0);
    for (i, &v) in y.iter().enumerate().skip(1) {
        if v > best {
            (best, best_i, since) = (v, i, 0);
        } else {
            since += 1;
            let long = cpp
                .get(i)
                .zip(cpp.get(best_i))
                .is_some_and(|(a, b)| a - b >= STALL_CPP);
            if since >= STALL && long && best - floor >= MIN_RISE {
                return Some(best_i);
            }
        }
    }
    None
}

/// The rise of y = ln X(1) sampled at `cpp` that the window rule measures: the maximum of y up to
/// its first saturation (the whole series where there is none) above the floor y[0], and the
/// index of that last sample; `None` for an empty series.
pub fn rise(cpp: &[f64], y: &[f64]) -> Option<(f64, usize)> {
    let floor = *y.first()?;
    // Later slow drifts (the nonlinear regime) are not part of the fit.
    let last = first_saturation(cpp, y).unwrap_or(y.len() - 1);
    let top = y[..=last].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some((top - floor, last))
}

/// The window between the levels `floor + WINDOW.0·rise` and `floor + WINDOW.1·rise` of y: from
/// the first sample from which y stays above the lower level for three samples to the first later
/// sample at or above the upper one (indices of both).
pub fn window_between(y: &[f64], floor: f64, rise: f64) -> Option<(usize, usize)> {
    let (lo, hi) = (floor + WINDOW.0 * rise, floor + WINDOW.1 * rise);
    let start = (0..y.len().saturating_sub(2)).find(|&i| y[i..i + 3].iter().all(|&v| v >= lo))?;
    let end = (start..y.len()).find(|&j| y[j] >= hi)?;
    Some((start, end))
}

/// The window of the rule of the module documentation on y = ln X(1) sampled at `cpp`: the
/// indices of its first and last samples (`None` where there is no exponential stretch). The one
/// window rule: [`fit`] applies it to one replica's series; the scan's pooled estimator
/// (`crate::scan::growth_pooled`) applies its levels, with the replicas' median [`rise`], to
/// their mean curve.
pub fn window(cpp: &[f64], y: &[f64]) -> Option<(usize, usize)> {
    if cpp.len() != y.len() || y.is_empty() {
        return None;
    }
    let (rise, last) = rise(cpp, y)?;
    if rise < MIN_RISE {
        return None;
    }
    window_between(&y[..=last], y[0], rise)
}

/// Fit the growth of a positive series `x1` sampled at `cpp` by the window rule of the module
/// documentation; `None` where there is no exponential stretch.
pub fn fit(cpp: &[f64], x1: &[f64]) -> Option<GrowthFit> {
    if cpp.len() != x1.len() || cpp.len() < 5 || x1.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return None;
    }
    let y: Vec<f64> = x1.iter().map(|v| v.ln()).collect();
    let (start, end) = window(cpp, &y)?;
    let (b, se) = slope(&cpp[start..=end], &y[start..=end])?;
    Some(GrowthFit {
        rate: 0.5 * b,
        stderr: 0.5 * se,
        from_cpp: cpp[start],
        to_cpp: cpp[end],
        samples: end - start + 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_noise_has_no_growth() {
        let c: Vec<f64> = (0..41).map(|i| 10.0 * i as f64).collect();
        let x: Vec<f64> = (0..41)
            .map(|i| 1.0 + 0.3 * ((i * 7 % 5) as f64 / 5.0))
            .collect();
        assert_eq!(fit(&c, &x), None);
    }
}
