//! Roots of a real quartic, for the half-angle form of the equilibrium equation.
//!
//! Ferrari's method with the resolvent cubic, each root then polished by Newton steps on the
//! original polynomial in complex arithmetic. Callers polish again on the trigonometric
//! equation, so this only has to land in the right basin; it never panics and returns four
//! (possibly complex) roots for any finite input with a non-zero leading coefficient.

/// A complex number (just what the quartic needs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, k: f64) -> Self {
        Self::new(self.re * k, self.im * k)
    }
    fn div(self, o: Self) -> Self {
        // Smith's algorithm.
        if o.re.abs() >= o.im.abs() {
            let r = o.im / o.re;
            let d = o.re + o.im * r;
            Self::new((self.re + self.im * r) / d, (self.im - self.re * r) / d)
        } else {
            let r = o.re / o.im;
            let d = o.re * r + o.im;
            Self::new((self.re * r + self.im) / d, (self.im * r - self.re) / d)
        }
    }
    fn norm(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// |z|², for comparisons (no `hypot`: the polish compares residuals, it needs no
    /// correctly scaled modulus).
    fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    fn is_zero(self) -> bool {
        self.re == 0.0 && self.im == 0.0
    }
    /// Principal square root.
    fn sqrt(self) -> Self {
        if self.re == 0.0 && self.im == 0.0 {
            return Self::default();
        }
        let m = self.norm();
        let t = ((m + self.re.abs()) * 0.5).sqrt();
        if self.re >= 0.0 {
            Self::new(t, self.im / (2.0 * t))
        } else {
            Self::new(self.im.abs() / (2.0 * t), t.copysign(self.im))
        }
    }
}

/// Roots of the monic quadratic z² + b z + c (complex coefficients), computed stably.
fn quadratic(b: Complex, c: Complex) -> [Complex; 2] {
    let disc = b.mul(b).sub(c.scale(4.0)).sqrt();
    // q = −(b + sign·√disc)/2 with the sign that avoids cancellation.
    let sum = if b.re * disc.re + b.im * disc.im >= 0.0 {
        b.add(disc)
    } else {
        b.sub(disc)
    };
    let q = sum.scale(-0.5);
    if q.is_zero() {
        return [Complex::default(); 2];
    }
    [q, c.div(q)]
}

/// Largest real root of the monic cubic m³ + b2 m² + b1 m + b0.
fn largest_cubic_root(b2: f64, b1: f64, b0: f64) -> f64 {
    // Depressed: m = y − b2/3, y³ + p y + q = 0.
    let shift = b2 / 3.0;
    let p = b1 - b2 * shift;
    let q = 2.0 * shift * shift * shift - b1 * shift + b0;
    let half_q = 0.5 * q;
    let third_p = p / 3.0;
    let disc = half_q * half_q + third_p * third_p * third_p;
    let y = if disc > 0.0 {
        // One real root (Cardano), written to avoid cancellation.
        let sq = disc.sqrt();
        let u = (-half_q - sq.copysign(half_q)).cbrt();
        if u == 0.0 { 0.0 } else { u - third_p / u }
    } else {
        // Three real roots: the largest is 2√(−p/3) cos(φ/3).
        let r = (-third_p).max(0.0).sqrt();
        if r == 0.0 {
            0.0
        } else {
            let cos_arg = (-half_q / (r * r * r)).clamp(-1.0, 1.0);
            2.0 * r * (cos_arg.acos() / 3.0).cos()
        }
    };
    let mut m = y - shift;
    // Newton polish on the original cubic.
    for _ in 0..3 {
        let f = ((m + b2) * m + b1) * m + b0;
        let df = (3.0 * m + 2.0 * b2) * m + b1;
        if df == 0.0 || !df.is_finite() {
            break;
        }
        let step = f / df;
        if !step.is_finite() {
            break;
        }
        m -= step;
    }
    m
}

/// Evaluates the monic quartic z⁴ + a3 z³ + a2 z² + a1 z + a0 and its derivative.
fn eval_monic(a: [f64; 4], z: Complex) -> (Complex, Complex) {
    let [a3, a2, a1, a0] = a;
    let mut f = Complex::new(1.0, 0.0);
    let mut df = Complex::default();
    for coef in [a3, a2, a1, a0] {
        df = df.mul(z).add(f);
        f = f.mul(z).add(Complex::new(coef, 0.0));
    }
    (f, df)
}

/// [`eval_monic`] at a real point: the same operations in the same order on the real parts.
#[inline]
fn eval_monic_real(a: [f64; 4], x: f64) -> (f64, f64) {
    let mut f = 1.0;
    let mut df = 0.0;
    for coef in a {
        df = df * x + f;
        f = f * x + coef;
    }
    (f, df)
}

/// The two Newton steps of [`solve_quartic`]'s polish for a real root.
fn polish_real(a: [f64; 4], mut x: f64) -> f64 {
    for _ in 0..2 {
        let (f, df) = eval_monic_real(a, x);
        if df == 0.0 {
            break;
        }
        let step = f / df;
        if !step.is_finite() {
            break;
        }
        let cand = x - step;
        let fc = eval_monic_real(a, cand).0;
        if fc * fc <= f * f {
            x = cand;
        }
    }
    x
}

/// The four roots of e4 z⁴ + e3 z³ + e2 z² + e1 z + e0 (e4 ≠ 0).
pub fn solve_quartic(e: [f64; 5]) -> [Complex; 4] {
    let [e4, e3, e2, e1, e0] = e;
    let a = [e3 / e4, e2 / e4, e1 / e4, e0 / e4];
    let [a3, a2, a1, a0] = a;
    // Depressed quartic y⁴ + p y² + q y + r, z = y − a3/4.
    let sh = a3 * 0.25;
    let sh2 = sh * sh;
    let p = a2 - 6.0 * sh2;
    let q = a1 - 2.0 * a2 * sh + 8.0 * sh2 * sh;
    let r = a0 - a1 * sh + a2 * sh2 - 3.0 * sh2 * sh2;
    let ys: [Complex; 4] = if q.abs() <= 1e-14 * (1.0 + p.abs() + r.abs().sqrt()) {
        // Biquadratic: y² = w with w² + p w + r = 0.
        let [w1, w2] = quadratic(Complex::new(p, 0.0), Complex::new(r, 0.0));
        let (s1, s2) = (w1.sqrt(), w2.sqrt());
        [s1, s1.scale(-1.0), s2, s2.scale(-1.0)]
    } else {
        // (y² + p/2 + m)² = 2m y² − q y + (m² + m p + p²/4 − r): the right side is a perfect
        // square when 8m³ + 8p m² + (2p² − 8r) m − q² = 0 with m > 0.
        let m = largest_cubic_root(p, 0.25 * p * p - r, -0.125 * q * q).max(f64::MIN_POSITIVE);
        let s2m = (2.0 * m).sqrt();
        let h = q / (2.0 * s2m);
        let [y1, y2] = quadratic(Complex::new(-s2m, 0.0), Complex::new(0.5 * p + m + h, 0.0));
        let [y3, y4] = quadratic(Complex::new(s2m, 0.0), Complex::new(0.5 * p + m - h, 0.0));
        [y1, y2, y3, y4]
    };
    let mut roots = ys.map(|y| y.sub(Complex::new(sh, 0.0)));
    for z in roots.iter_mut() {
        // Only nearly real roots matter to the caller; it polishes them again on the
        // trigonometric form.
        if z.im.abs() > 1e-2 * (1.0 + z.re.abs()) {
            continue;
        }
        if z.im == 0.0 {
            // A real root (the usual case): the same Newton steps in real arithmetic, the
            // same values bit for bit (the complex products' imaginary parts are all zero).
            z.re = polish_real(a, z.re);
            continue;
        }
        for _ in 0..2 {
            let (f, df) = eval_monic(a, *z);
            if df.is_zero() {
                break;
            }
            let step = f.div(df);
            if !(step.re.is_finite() && step.im.is_finite()) {
                break;
            }
            let cand = z.sub(step);
            // Keep the polish only if it improves the residual.
            if eval_monic(a, cand).0.norm_sqr() <= f.norm_sqr() {
                *z = cand;
            }
        }
    }
    roots
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_roots(roots_true: [f64; 4]) {
        // (z − r1)(z − r2)(z − r3)(z − r4)
        let [r1, r2, r3, r4] = roots_true;
        let e3 = -(r1 + r2 + r3 + r4);
        let e2 = r1 * r2 + r1 * r3 + r1 * r4 + r2 * r3 + r2 * r4 + r3 * r4;
        let e1 = -(r1 * r2 * r3 + r1 * r2 * r4 + r1 * r3 * r4 + r2 * r3 * r4);
        let e0 = r1 * r2 * r3 * r4;
        let got = solve_quartic([1.0, e3, e2, e1, e0]);
        for t in roots_true {
            let best = got
                .iter()
                .map(|z| Complex::new(z.re - t, z.im).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-9 * (1.0 + t.abs()),
                "root {t} not found in {got:?}"
            );
        }
    }

    #[test]
    fn distinct_real_roots() {
        check_roots([-2.0, -0.5, 0.3, 4.0]);
        check_roots([1.0, 2.0, 3.0, 4.0]);
        check_roots([-1e-3, 1e-3, 7.0, -9.0]);
    }

    #[test]
    fn biquadratic_and_zero_roots() {
        check_roots([-1.0, 1.0, -2.0, 2.0]);
        check_roots([0.0, 0.0, 1.0, -1.0]);
    }

    #[test]
    fn complex_pair() {
        // (z² + 1)(z − 1)(z − 2)
        let got = solve_quartic([1.0, -3.0, 3.0, -3.0, 2.0]);
        let real: Vec<f64> = got
            .iter()
            .filter(|z| z.im.abs() < 1e-9)
            .map(|z| z.re)
            .collect();
        assert_eq!(real.len(), 2, "{got:?}");
    }
}
