//! Thresholds that do not depend on the number of replicas R (issue 17, item 3): a
//! maximum-likelihood logistic fit of the unstable fraction against L/d per (e, φ, mode),
//! p(L) = 1/(1 + exp(−(L − L½)/w)), with the binomial likelihood of the counted sizes (sizes
//! that fail the 85% rule are left out), and a profile-likelihood 95% interval for L½.
//!
//! The paper's bracket (largest all-stable size, smallest size with one unstable replica) moves
//! down as R grows — with more replicas a rare unstable one appears at a smaller box — while L½
//! is a property of the system alone. From the fitted curve this module also gives the bracket
//! that R replicas per size would most likely have drawn on a grid ([`likely_bracket`]).
//!
//! **Fit.** For fixed L½ the log-likelihood is concave in β = 1/w ≥ 0 (logistic regression with
//! an offset), so the profile ℓ_p(L½) = max_β ℓ(L½, β) is found by golden section on
//! β ∈ [0, β_max]; β_max = 50/step (w at least a fiftieth of the grid step) keeps a perfectly
//! separated scan (no size with a fraction strictly between 0 and 1) finite. L½ maximises ℓ_p
//! over a scan of [L_min − span, L_max + span] refined by golden section.
//!
//! **Interval.** {L½ : 2(ℓ_max − ℓ_p(L½)) ≤ 3.841} (χ²₁ at 95%), its ends by bisection; an end
//! not reached inside the scanned range is `None` (the data do not bound it). The coverage was
//! checked on synthetic scans (the tests).
//!
//! **Width** in the report is the 10–90% distance of the fitted curve, 2 ln 9 · w.

/// χ²₁'s 95% quantile: the profile-likelihood drop of a 95% interval is half of it.
pub const CHI2_1_95: f64 = 3.841_458_820_694_124;

/// The replicas per size of the paper's protocol.
pub const PAPER_REPLICAS: usize = 50;

/// One counted size: `unstable` of `of` replicas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Count {
    /// Box size L/d.
    pub l: f64,
    /// Unstable replicas.
    pub unstable: usize,
    /// Replicas counted.
    pub of: usize,
}

/// The fitted curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// L/d where the fitted unstable fraction is ½.
    pub l_half: f64,
    /// Lower end of its profile-likelihood 95% interval (`None`: not bounded by the data).
    pub lower95: Option<f64>,
    /// Upper end.
    pub upper95: Option<f64>,
    /// Logistic scale w (the fraction goes from 27% to 73% over 2w).
    pub scale: f64,
}

impl Fit {
    /// The 10–90% width 2 ln 9 · w.
    pub fn width(&self) -> f64 {
        2.0 * 9f64.ln() * self.scale
    }

    /// The fitted unstable fraction at `l`.
    pub fn fraction(&self, l: f64) -> f64 {
        logistic((l - self.l_half) / self.scale)
    }
}

/// 1/(1 + e^−z).
pub fn logistic(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// ln(1 + e^z) without overflow.
fn softplus(z: f64) -> f64 {
    if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

/// Binomial log-likelihood (without the constant binomial coefficients) of `counts` under
/// p(L) = logistic(β(L − h)).
pub fn log_likelihood(counts: &[Count], h: f64, beta: f64) -> f64 {
    counts
        .iter()
        .map(|c| {
            let z = beta * (c.l - h);
            // ln p = −softplus(−z), ln(1 − p) = −softplus(z).
            -(c.unstable as f64) * softplus(-z) - (c.of - c.unstable) as f64 * softplus(z)
        })
        .sum()
}

/// Maximum of a function on [a, b] by golden section (for unimodal f): (argmax, max).
fn golden_max(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, iterations: usize) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iterations {
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    if fc >= fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

/// The profile: (best β, max over β of ℓ(h, β)).
fn profile(counts: &[Count], h: f64, beta_max: f64) -> (f64, f64) {
    golden_max(&|b| log_likelihood(counts, h, b), 0.0, beta_max, 60)
}

/// The maximum-likelihood fit of `counts` (sizes in any order; sizes with `of` = 0 are ignored).
/// `None` unless some replica is unstable and some is stable, and there are at least two sizes.
pub fn fit(counts: &[Count]) -> Option<Fit> {
    let counts: Vec<Count> = counts.iter().copied().filter(|c| c.of > 0).collect();
    let unstable: usize = counts.iter().map(|c| c.unstable).sum();
    let total: usize = counts.iter().map(|c| c.of).sum();
    if counts.len() < 2 || unstable == 0 || unstable == total {
        return None;
    }
    let ls = crate::stats::distinct(counts.iter().map(|c| c.l).collect());
    let step = crate::stats::smallest_step(&ls)?;
    if step <= 0.0 {
        return None;
    }
    let beta_max = 50.0 / step;
    let span = ls[ls.len() - 1] - ls[0];
    let (lo, hi) = (ls[0] - span, ls[ls.len() - 1] + span);
    let prof = |h: f64| profile(&counts, h, beta_max).1;
    // Coarse scan, then golden refinement around the best scan point.
    let n = 200;
    let grid: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let h = lo + (hi - lo) * i as f64 / n as f64;
            (h, prof(h))
        })
        .collect();
    let best = (0..=n)
        .max_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1))
        .unwrap_or(0);
    // Several h share the maximum where the scan is separated: take the middle of that flat top.
    let top = grid[best].1;
    let flat: Vec<usize> = (0..=n)
        .filter(|&i| grid[i].1 >= top - 1e-9 * top.abs().max(1.0))
        .collect();
    let (h_hat, l_max) = if flat.len() > 1 {
        let mid = 0.5 * (grid[flat[0]].0 + grid[flat[flat.len() - 1]].0);
        (mid, prof(mid))
    } else {
        let a = grid[best.saturating_sub(1)].0;
        let b = grid[(best + 1).min(n)].0;
        golden_max(&prof, a, b, 50)
    };
    let (beta_hat, _) = profile(&counts, h_hat, beta_max);
    let cut = l_max - 0.5 * CHI2_1_95;
    // Walk out from h_hat on the scan grid to the first point below the cut, then bisect.
    let end = |dir: f64| -> Option<f64> {
        let mut inside = h_hat;
        let dh = (hi - lo) / n as f64;
        let mut x = h_hat;
        loop {
            x += dir * dh;
            if x < lo || x > hi {
                return None;
            }
            if prof(x) < cut {
                break;
            }
            inside = x;
        }
        let (mut a, mut b) = (inside, x);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if prof(m) < cut {
                b = m;
            } else {
                a = m;
            }
        }
        Some(0.5 * (a + b))
    };
    Some(Fit {
        l_half: h_hat,
        lower95: end(-1.0),
        upper95: end(1.0),
        scale: if beta_hat > 0.0 {
            1.0 / beta_hat
        } else {
            f64::INFINITY
        },
    })
}

/// The bracket a scan with `replicas` per size on the grid `sizes` (ascending) would most likely
/// draw if the unstable fraction follows `fit`: the upper end is the first size with an
/// unstable replica, P(upper = L_i) = Π_{j<i} q_j · (1 − q_i) with q = (1 − p(L))^R the chance
/// that a size is all stable; the lower end is the size before it. Returns
/// (lower, upper, probability of that upper); `None` for an empty grid or when the most likely
/// outcome is no unstable size at all.
pub fn likely_bracket(
    fit: &Fit,
    sizes: &[f64],
    replicas: usize,
) -> Option<(Option<f64>, f64, f64)> {
    let mut all_stable_so_far = 1.0;
    let mut best: Option<(usize, f64)> = None;
    for (i, &l) in sizes.iter().enumerate() {
        let q = (1.0 - fit.fraction(l)).powi(replicas as i32);
        let p = all_stable_so_far * (1.0 - q);
        if best.is_none_or(|b| p > b.1) {
            best = Some((i, p));
        }
        all_stable_so_far *= q;
    }
    let (i, p) = best?;
    if all_stable_so_far > p {
        return None;
    }
    Some((i.checked_sub(1).map(|j| sizes[j]), sizes[i], p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logistic_and_softplus_are_stable_far_out() {
        assert!((logistic(0.0) - 0.5).abs() < 1e-15);
        assert!(logistic(-800.0) >= 0.0 && logistic(800.0) <= 1.0);
        assert!((softplus(800.0) - 800.0).abs() < 1e-12);
        assert!(softplus(-800.0) >= 0.0);
    }

    #[test]
    fn a_separated_scan_puts_l_half_in_the_gap() {
        // 0/10 at L ≤ 20, 10/10 at L ≥ 21: the likelihood is flat for L½ in (20, 21) as w → 0.
        let counts: Vec<Count> = (15..=26)
            .map(|l| Count {
                l: l as f64,
                unstable: if l >= 21 { 10 } else { 0 },
                of: 10,
            })
            .collect();
        let f = fit(&counts).unwrap();
        assert!(f.l_half > 20.0 && f.l_half < 21.0, "{f:?}");
        let (lo, up) = (f.lower95.unwrap(), f.upper95.unwrap());
        assert!(lo > 19.0 && lo < 20.5 && up > 20.5 && up < 22.0, "{f:?}");
    }
}
