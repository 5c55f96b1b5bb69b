//! Eigenvalues of a real 3×3 matrix, complex in general: the characteristic cubic solved in
//! closed form (trigonometric or Cardano, whichever is stable) and every root polished by Newton
//! steps on the cubic. Used for the longitudinal growth rates; small enough to test completely.

use std::ops::{Add, Div, Mul, Sub};

/// A complex number (only what the eigenvalue solver and its callers need).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    /// `re + i im`.
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }

    /// A real number.
    pub const fn real(re: f64) -> Self {
        Self { re, im: 0.0 }
    }

    /// |z|, without overflow.
    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }

    /// The complex conjugate.
    pub fn conj(self) -> Self {
        Self::new(self.re, -self.im)
    }
}

impl Add for Complex {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
}

impl Sub for Complex {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
}

impl Mul for Complex {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}

impl Div for Complex {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
}

/// The roots of the monic cubic λ³ + aλ² + bλ + c, real ones with zero imaginary part, a complex
/// pair as exact conjugates; sorted by real part (largest first), then imaginary part.
pub fn cubic_roots(a: f64, b: f64, c: f64) -> [Complex; 3] {
    // Depressed cubic t³ + pt + q with λ = t − a/3.
    let shift = a / 3.0;
    let p = b - a * a / 3.0;
    let q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
    let disc = (q / 2.0).powi(2) + (p / 3.0).powi(3);
    let mut roots = if disc < 0.0 {
        // Three distinct real roots (p < 0 here): the trigonometric form has no cancellation.
        let r = (-p / 3.0).sqrt();
        let arg = (-q / (2.0 * r * r * r)).clamp(-1.0, 1.0);
        let theta = arg.acos() / 3.0;
        let tau = 2.0 * std::f64::consts::PI / 3.0;
        [0.0, 1.0, 2.0].map(|j| Complex::real(2.0 * r * (theta - j * tau).cos() - shift))
    } else {
        // One real root and a complex pair (or repeated real roots when disc = 0). Cardano with
        // the larger-magnitude cube root first, so u + v does not cancel.
        let sq = disc.sqrt();
        let u = -(q.signum()) * (q.abs() / 2.0 + sq).cbrt();
        let v = if u == 0.0 { 0.0 } else { -p / (3.0 * u) };
        let re = -(u + v) / 2.0 - shift;
        let im = 3f64.sqrt() / 2.0 * (u - v).abs();
        [
            Complex::real(u + v - shift),
            Complex::new(re, im),
            Complex::new(re, -im),
        ]
    };
    for root in roots.iter_mut() {
        *root = polish(a, b, c, *root);
    }
    // Keep a complex pair exactly conjugate after polishing.
    if roots[1].im != 0.0 {
        roots[2] = roots[1].conj();
    }
    sort_roots(&mut roots);
    roots
}

/// Newton steps on the cubic from `z`, kept only while they lower |P(z)|.
fn polish(a: f64, b: f64, c: f64, mut z: Complex) -> Complex {
    let ca = Complex::real(a);
    let cb = Complex::real(b);
    let cc = Complex::real(c);
    let eval = |z: Complex| -> (Complex, Complex) {
        let p = ((z + ca) * z + cb) * z + cc;
        let dp = (Complex::real(3.0) * z + Complex::real(2.0) * ca) * z + cb;
        (p, dp)
    };
    let (mut pz, mut dpz) = eval(z);
    for _ in 0..8 {
        if pz.abs() == 0.0 || dpz.abs() == 0.0 {
            break;
        }
        let next = z - pz / dpz;
        let (pn, dpn) = eval(next);
        // Stop unless strictly better (also when NaN).
        if pn.abs().partial_cmp(&pz.abs()) != Some(std::cmp::Ordering::Less) {
            break;
        }
        z = next;
        pz = pn;
        dpz = dpn;
    }
    z
}

/// Sort by real part, largest first; ties by imaginary part, largest first.
fn sort_roots(roots: &mut [Complex; 3]) {
    roots.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
}

/// The three eigenvalues of the real 3×3 matrix `m` (row-major), sorted as [`cubic_roots`].
///
/// The matrix is scaled by its largest entry first so that the cubic's coefficients neither
/// overflow nor underflow.
pub fn eigenvalues_3x3(m: &[[f64; 3]; 3]) -> [Complex; 3] {
    let scale = m.iter().flatten().fold(0.0f64, |acc, x| acc.max(x.abs()));
    if scale == 0.0 || !scale.is_finite() {
        let v = if scale == 0.0 { 0.0 } else { f64::NAN };
        return [Complex::real(v); 3];
    }
    let s = m.map(|row| row.map(|x| x / scale));
    let trace = s[0][0] + s[1][1] + s[2][2];
    let minors = s[0][0] * s[1][1] - s[0][1] * s[1][0] + s[0][0] * s[2][2] - s[0][2] * s[2][0]
        + s[1][1] * s[2][2]
        - s[1][2] * s[2][1];
    let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
        - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
        + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
    cubic_roots(-trace, minors, -det).map(|z| Complex::new(z.re * scale, z.im * scale))
}
