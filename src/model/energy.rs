//! The one-degree-of-freedom energy U(θ) (eq:mincone2 with κm eliminated by the first of
//! eq:kmtheta) and its derivatives.
//!
//! With c = cos θ, s = sin θ:
//!
//! ```text
//! N(θ) = κ̄m + a κ̄d c + b κ̄t s,    Q(θ) = 1 + a² c² + b² s²  (> 0)
//! κm(θ) = N/Q                       (first of eq:kmtheta)
//! U(θ)  = ½‖κ̄‖² − N²/(2Q)
//! G(θ)  = 2N'Q − NQ' = P c − R s + S s c,
//!         P = 2b(1+a²)κ̄t,  R = 2a(1+b²)κ̄d,  S = 2(a²−b²)κ̄m
//! U'(θ) = −N G / (2Q²)
//! ```
//!
//! `G = 0` is the second of eq:kmtheta multiplied by 2a(1+b²): a degree-2 trigonometric
//! polynomial with at most four roots. At a root, `U'' = −N G'/(2Q²)`, so a root is stable
//! iff `N G' < 0`. The other zeros of U' (N = 0, κm = 0: the flat shell, the apex of the
//! cone) are maxima of U(θ) (U = ½‖κ̄‖² there, its largest value) and are not equilibria of
//! the paper's equation; a downhill motion never reaches them.

use super::cone::Cone;

/// U(θ) for one target curvature κ̄: coefficients precomputed, evaluations cheap.
///
/// **Scale safety.** κ̄ is stored divided by a power of two `scale` close to its largest
/// component (exact: no rounding), so every internal quantity is O(1) whatever |κ̄| is, from
/// the smallest normal double to the largest; results are scaled back on the way out
/// (κm by `scale`, U and its derivatives by `scale²`). Because the scale is a power of two,
/// results for ordinary |κ̄| are bit-for-bit those of the unnormalised formulas. The
/// `*_unit` methods give the normalised values (`U/scale²`), which never overflow or
/// underflow: solvers decide signs (stability, descent direction) on those.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Potential {
    /// Target curvature κ̄ in cone coordinates, divided by `scale`.
    pub kappa_bar: [f64; 3],
    /// The power of two κ̄ was divided by (1 for κ̄ = 0).
    pub scale: f64,
    a: f64,
    b: f64,
    /// G coefficient of cos θ (of the normalised κ̄).
    pub p: f64,
    /// G coefficient of −sin θ (of the normalised κ̄).
    pub r: f64,
    /// G coefficient of sin θ cos θ (of the normalised κ̄).
    pub s: f64,
    /// ‖κ̄‖²/scale², the normalised energy scale.
    pub norm_sq: f64,
}

/// The power of two nearest below `m` (finite, > 0), or 1 for 0 and non-finite `m`: dividing
/// by it is exact, and brings `m` into [1, 2).
pub fn power_of_two_scale(m: f64) -> f64 {
    if !(m.is_finite() && m > 0.0) {
        return 1.0;
    }
    let exp = ((m.to_bits() >> 52) & 0x7ff) as i32;
    if exp == 0 {
        // Subnormal: 2^(e − 1074) with e the position of the leading bit.
        let lead = 63 - m.to_bits().leading_zeros() as i32;
        return f64::from_bits(1u64 << lead);
    }
    f64::from_bits((exp as u64) << 52)
}

/// `v / scale` for a `scale` from [`power_of_two_scale`], bit for bit, by multiplying with
/// the reciprocal (also a power of two, so both round the same exact quotient once) where
/// that reciprocal is a normal double; by division otherwise (subnormal or huge scales).
#[inline]
fn divide_by_scale(v: [f64; 3], scale: f64) -> [f64; 3] {
    let exp = (scale.to_bits() >> 52) & 0x7ff;
    if (1..=2045).contains(&exp) && scale.to_bits() & ((1u64 << 52) - 1) == 0 {
        // 2^(e − 1023) → 2^(1023 − e): biased exponent 2046 − e.
        let inv = f64::from_bits((2046 - exp) << 52);
        v.map(|x| x * inv)
    } else {
        v.map(|x| x / scale)
    }
}

/// One Newton step on U' = 0 ([`Potential::newton_unit_sc`]), normalised units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonStep {
    /// N·G = −2Q²U': zero exactly where U' is.
    pub ng: f64,
    /// Q².
    pub q2: f64,
    /// 2Q³U'': its sign is that of U'' (Q > 0).
    pub d2u_times_2q3: f64,
    /// −U'/U''.
    pub step: f64,
}

/// Values of the potential and its first two derivatives at one θ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eval {
    /// U'(θ)
    pub du: f64,
    /// U''(θ)
    pub d2u: f64,
    /// N(θ) (κm = N/Q)
    pub n: f64,
    /// Q(θ)
    pub q: f64,
    /// G(θ)
    pub g: f64,
}

impl Potential {
    /// The potential of target κ̄ (cone coordinates) on `cone`.
    pub fn new(cone: &Cone, kappa_bar: [f64; 3]) -> Self {
        let m = kappa_bar[0]
            .abs()
            .max(kappa_bar[1].abs())
            .max(kappa_bar[2].abs());
        let scale = power_of_two_scale(m);
        Self::normalised(cone, divide_by_scale(kappa_bar, scale), scale)
    }

    /// The potential of a Voigt target curvature k̄ (normalised before the change of
    /// coordinates, so that no intermediate overflows or turns subnormal).
    pub fn from_voigt(cone: &Cone, kbar_voigt: [f64; 3]) -> Self {
        let m = kbar_voigt[0]
            .abs()
            .max(kbar_voigt[1].abs())
            .max(kbar_voigt[2].abs());
        let scale = power_of_two_scale(m);
        Self::normalised(
            cone,
            cone.voigt_to_kappa(divide_by_scale(kbar_voigt, scale)),
            scale,
        )
    }

    fn normalised(cone: &Cone, kappa_bar: [f64; 3], scale: f64) -> Self {
        let (a, b) = (cone.a, cone.b);
        let [km, kd, kt] = kappa_bar;
        Self {
            kappa_bar,
            scale,
            a,
            b,
            p: 2.0 * b * (1.0 + a * a) * kt,
            r: 2.0 * a * (1.0 + b * b) * kd,
            s: 2.0 * (a * a - b * b) * km,
            norm_sq: km * km + kd * kd + kt * kt,
        }
    }

    /// The target κ̄ in cone coordinates (physical units; may overflow only if κ̄ itself
    /// was near the largest double).
    pub fn kappa_bar_physical(&self) -> [f64; 3] {
        self.kappa_bar.map(|x| x * self.scale)
    }

    /// Natural magnitude of the (normalised) G coefficients, for scale-aware tolerances.
    pub fn g_scale(&self) -> f64 {
        let (a, b) = (self.a, self.b);
        2.0 * (b * (1.0 + a * a))
            .max(a * (1.0 + b * b))
            .max(a * a + b * b)
            * self.norm_sq.sqrt()
    }

    /// N(θ) and Q(θ) from sin θ and cos θ (N of the normalised κ̄).
    #[inline]
    pub(crate) fn nq(&self, s: f64, c: f64) -> (f64, f64) {
        let [km, kd, kt] = self.kappa_bar;
        let n = km + self.a * kd * c + self.b * kt * s;
        let q = 1.0 + self.a * self.a * c * c + self.b * self.b * s * s;
        (n, q)
    }

    /// κm(θ) = N/Q, the optimal axial coordinate at angle θ.
    #[inline]
    pub fn kappa_m(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.kappa_m_sc(s, c)
    }

    /// [`Potential::kappa_m`] from sin θ and cos θ.
    #[inline]
    pub fn kappa_m_sc(&self, s: f64, c: f64) -> f64 {
        let (n, q) = self.nq(s, c);
        n / q * self.scale
    }

    /// κm(θ) and its first two derivatives in θ (physical units), for the kinetic energy of
    /// the `dynamic` fidelity: with κm = N/Q, `κm' = (N'Q − NQ')/Q²` and
    /// `κm'' = (N''Q − NQ'')/Q² − 2Q'(N'Q − NQ')/Q³`.
    pub fn kappa_m_derivs(&self, theta: f64) -> (f64, f64, f64) {
        let (s, c) = theta.sin_cos();
        self.kappa_m_derivs_sc(s, c)
    }

    /// [`Potential::kappa_m_derivs`] from sin θ and cos θ.
    #[inline]
    pub fn kappa_m_derivs_sc(&self, s: f64, c: f64) -> (f64, f64, f64) {
        let [_, kd, kt] = self.kappa_bar;
        let (a, b) = (self.a, self.b);
        let (n, q) = self.nq(s, c);
        let dn = -a * kd * s + b * kt * c;
        let d2n = -a * kd * c - b * kt * s;
        let w = 2.0 * (b * b - a * a);
        let dq = w * s * c;
        let d2q = w * (c * c - s * s);
        let num = dn * q - n * dq;
        let k0 = n / q;
        let k1 = num / (q * q);
        let k2 = (d2n * q - n * d2q) / (q * q) - 2.0 * dq * num / (q * q * q);
        (k0 * self.scale, k1 * self.scale, k2 * self.scale)
    }

    /// G(θ) and G'(θ) of the normalised κ̄ (G is linear in κ̄: only its sign and roots
    /// matter).
    #[inline]
    pub fn g_dg(&self, theta: f64) -> (f64, f64) {
        let (s, c) = theta.sin_cos();
        self.g_dg_sc(s, c)
    }

    /// G and G' from sin θ and cos θ (normalised).
    #[inline]
    pub fn g_dg_sc(&self, s: f64, c: f64) -> (f64, f64) {
        let g = self.p * c - self.r * s + self.s * s * c;
        let dg = -self.p * s - self.r * c + self.s * (c * c - s * s);
        (g, dg)
    }

    /// U(θ) = ½‖κ(θ) − κ̄‖² with κ(θ) the cone point at κm(θ), computed component-wise (no
    /// cancellation when κ̄ is on the cone and U ≈ 0). +∞ only when the true value exceeds
    /// the largest double (|κ̄| ≳ 1e154).
    pub fn energy(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.energy_sc(s, c)
    }

    /// [`Potential::energy`] from sin θ and cos θ.
    pub fn energy_sc(&self, s: f64, c: f64) -> f64 {
        self.energy_unit_sc(s, c) * self.scale * self.scale
    }

    /// U(θ)/scale²: the energy of the normalised κ̄ (never overflows).
    pub fn energy_unit_sc(&self, s: f64, c: f64) -> f64 {
        let (n, q) = self.nq(s, c);
        self.energy_unit_at(s, c, n / q)
    }

    /// [`Potential::energy_unit_sc`] given κm/scale = N/Q at that angle (for callers that
    /// have it already).
    #[inline]
    pub(crate) fn energy_unit_at(&self, s: f64, c: f64, km: f64) -> f64 {
        let [bm, bd, bt] = self.kappa_bar;
        let (dm, dd, dt) = (km - bm, km * self.a * c - bd, km * self.b * s - bt);
        0.5 * (dm * dm + dd * dd + dt * dt)
    }

    /// U'(θ), U''(θ) and the intermediate quantities, in physical units (U', U'' by
    /// scale², N and G by scale).
    #[inline]
    pub fn eval(&self, theta: f64) -> Eval {
        let (s, c) = theta.sin_cos();
        self.eval_sc(s, c)
    }

    /// [`Potential::eval`] from sin θ and cos θ.
    #[inline]
    pub fn eval_sc(&self, s: f64, c: f64) -> Eval {
        let e = self.eval_unit_sc(s, c);
        let s2 = self.scale * self.scale;
        Eval {
            du: e.du * s2,
            d2u: e.d2u * s2,
            n: e.n * self.scale,
            q: e.q,
            g: e.g * self.scale,
        }
    }

    /// [`Potential::eval`] of the normalised κ̄ (U/scale²): what solvers use for signs and
    /// Newton steps, free of overflow and underflow.
    #[inline]
    pub fn eval_unit(&self, theta: f64) -> Eval {
        let (s, c) = theta.sin_cos();
        self.eval_unit_sc(s, c)
    }

    /// [`Potential::eval_unit`] from sin θ and cos θ.
    #[inline]
    pub fn eval_unit_sc(&self, s: f64, c: f64) -> Eval {
        let [_, kd, kt] = self.kappa_bar;
        let (n, q) = self.nq(s, c);
        let dn = -self.a * kd * s + self.b * kt * c;
        let dq = 2.0 * (self.b * self.b - self.a * self.a) * s * c;
        let (g, dg) = self.g_dg_sc(s, c);
        let q2 = q * q;
        let du = -n * g / (2.0 * q2);
        let d2u = -(dn * g + n * dg) / (2.0 * q2) + n * g * dq / (q2 * q);
        Eval { du, d2u, n, q, g }
    }

    /// The Newton step −U'/U'' on the normalised U at (sin θ, cos θ), with the quantities
    /// the continuation checks, in one division: with U' = −NG/(2Q²) and
    /// `U'' = (−(N'G + NG')Q + 2NGQ')/(2Q³)`, the step is `NGQ / (2Q³U'')`, and
    /// `|U'|` compares between two angles as `|NG|/Q²`.
    #[inline]
    pub fn newton_unit_sc(&self, s: f64, c: f64) -> NewtonStep {
        let [_, kd, kt] = self.kappa_bar;
        let (n, q) = self.nq(s, c);
        let dn = -self.a * kd * s + self.b * kt * c;
        let dq = 2.0 * (self.b * self.b - self.a * self.a) * s * c;
        let (g, dg) = self.g_dg_sc(s, c);
        let ng = n * g;
        let d2u_times_2q3 = -(dn * g + n * dg) * q + 2.0 * ng * dq;
        NewtonStep {
            ng,
            q2: q * q,
            d2u_times_2q3,
            step: ng * q / d2u_times_2q3,
        }
    }

    /// U'(θ) only (physical units).
    #[inline]
    pub fn du(&self, theta: f64) -> f64 {
        self.du_unit(theta) * self.scale * self.scale
    }

    /// [`Potential::du`] from sin θ and cos θ.
    #[inline]
    pub fn du_sc(&self, s: f64, c: f64) -> f64 {
        self.du_unit_sc(s, c) * self.scale * self.scale
    }

    /// U'(θ)/scale².
    #[inline]
    pub fn du_unit(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.du_unit_sc(s, c)
    }

    /// [`Potential::du_unit`] from sin θ and cos θ.
    #[inline]
    pub fn du_unit_sc(&self, s: f64, c: f64) -> f64 {
        let (n, q) = self.nq(s, c);
        let (g, _) = self.g_dg_sc(s, c);
        -n * g / (2.0 * q * q)
    }

    /// The root-count discriminant of G (the astroid of the normals-to-an-ellipse problem):
    /// `|P|^{2/3} + |R|^{2/3} − |S|^{2/3}`, normalised by `max(|P|,|R|,|S|)^{2/3}`.
    /// Negative: four distinct roots; positive: two; zero: a double root (a fold).
    pub fn root_discriminant(&self) -> f64 {
        let m = self.p.abs().max(self.r.abs()).max(self.s.abs());
        if m == 0.0 {
            return 0.0;
        }
        let f = |x: f64| (x.abs() / m).cbrt().powi(2);
        f(self.p) + f(self.r) - f(self.s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_of_two_scale_is_exact_and_brackets() {
        for m in [
            1.0,
            1.5,
            3.28,
            1e-300,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            1e-310,
        ] {
            let s = power_of_two_scale(m);
            let r = m / s;
            assert!((1.0..2.0).contains(&r), "{m}: {r}");
            assert_eq!(r * s, m, "exact for {m}");
        }
        assert_eq!(power_of_two_scale(0.0), 1.0);
        assert_eq!(power_of_two_scale(f64::NAN), 1.0);
    }

    #[test]
    fn divide_by_scale_is_division_bit_for_bit() {
        let xs = [
            1.0,
            -3.28,
            0.1,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            1e-310,
            -0.0,
            123456.789,
        ];
        for m in xs
            .iter()
            .chain(&[1e300, 1e-300, 2.0f64.powi(1023), 2.0f64.powi(-1022)])
        {
            let scale = power_of_two_scale(m.abs());
            for &x in &xs {
                let got = divide_by_scale([x, -x, x * 0.75], scale);
                let want = [x / scale, -x / scale, x * 0.75 / scale];
                for (g, w) in got.iter().zip(want) {
                    assert_eq!(g.to_bits(), w.to_bits(), "{x} / {scale}");
                }
            }
        }
    }
}
