//! The few distributions the statistics of the program need, in pure f64: ln Γ, the regularised
//! incomplete beta and its quantile, Student's t and the Clopper–Pearson binomial interval. They
//! sit in the lowest layers because the scan's brackets and growth rates (layer 11), the transport
//! measurement (layer 10) and the finite-k analysis all need them, and none of those may import
//! another's (ARCHITECTURE.md). Beside them, the sample's distinct values and their smallest
//! spacing ([`distinct`], [`smallest_step`]): a scan point's sizes, which the brackets, the
//! logistic fit, the report and the growth fit each take.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / off_zero(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // Each m takes two terms of the fraction: the even one, then the odd one.
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz_step(
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            &mut c,
            &mut d,
        );
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// `x`, or a tiny number of its size where it is 0 to round-off (Lentz's guard against a
/// division by zero).
fn off_zero(x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    if x.abs() < TINY {
        TINY
    } else {
        x
    }
}

/// One term `aa` of a continued fraction by the modified Lentz method: `d` and `c` updated,
/// and the factor `d·c` by which the fraction's value changes returned.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    *d = 1.0 / off_zero(1.0 + aa * *d);
    *c = off_zero(1.0 + aa / *c);
    *d * *c
}

/// The regularized incomplete beta I_x(a, b), a, b > 0, x in [0, 1].
pub fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The p-quantile of Beta(a, b): bisection on [`inc_beta`] (monotone in x) to 1e-14.
pub fn beta_quantile(p: f64, a: f64, b: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if inc_beta(a, b, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-14 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The Clopper–Pearson (exact binomial) interval of k successes in n trials at level 1 − alpha;
/// (0, 1) when n = 0.
pub fn clopper_pearson(k: usize, n: usize, alpha: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        beta_quantile(alpha / 2.0, kf, nf - kf + 1.0)
    };
    let hi = if k == n {
        1.0
    } else {
        beta_quantile(1.0 - alpha / 2.0, kf + 1.0, nf - kf)
    };
    (lo, hi)
}

/// Student's t two-sided 95% quantile at `dof` degrees of freedom, from the beta quantile:
/// P(|T| > t) = I_x(ν/2, ½) with x = ν/(ν + t²).
pub fn student_t95(dof: usize) -> f64 {
    let nu = dof as f64;
    let x = beta_quantile(0.05, 0.5 * nu, 0.5);
    (nu * (1.0 - x) / x).sqrt()
}

/// `values` ascending, each once (by `f64::total_cmp`).
pub fn distinct(mut values: Vec<f64>) -> Vec<f64> {
    values.sort_by(f64::total_cmp);
    values.dedup();
    values
}

/// The smallest difference of neighbours in `sorted` (ascending); `None` below two values.
pub fn smallest_step(sorted: &[f64]) -> Option<f64> {
    sorted.windows(2).map(|w| w[1] - w[0]).reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_tables() {
        // Tabulated exact binomial intervals (e.g. Clopper & Pearson 1934; any statistics table),
        // to the 4 digits tables give.
        let (lo, hi) = clopper_pearson(0, 50, 0.05);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.0711).abs() < 1e-4, "{hi}");
        let (lo, hi) = clopper_pearson(1, 50, 0.05);
        assert!((lo - 0.00051).abs() < 1e-5, "{lo}");
        assert!((hi - 0.1065).abs() < 1e-4, "{hi}");
        let (lo, hi) = clopper_pearson(25, 50, 0.05);
        assert!((lo - 0.3553).abs() < 1e-4, "{lo}");
        assert!((hi - 0.6447).abs() < 1e-4, "{hi}");
    }

    #[test]
    fn student_t95_matches_tables() {
        // Two-sided 95% quantiles of Student's t from the standard table (4 digits).
        for (dof, t) in [(1, 12.706), (4, 2.776), (10, 2.228), (49, 2.010)] {
            assert!(
                (student_t95(dof) - t).abs() < 1e-3,
                "dof {dof}: {}",
                student_t95(dof)
            );
        }
    }
}
