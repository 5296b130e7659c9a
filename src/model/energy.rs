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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Potential {
    /// Target curvature κ̄ in cone coordinates.
    pub kappa_bar: [f64; 3],
    a: f64,
    b: f64,
    /// G coefficient of cos θ.
    pub p: f64,
    /// G coefficient of −sin θ.
    pub r: f64,
    /// G coefficient of sin θ cos θ.
    pub s: f64,
    /// ‖κ̄‖², the energy scale.
    pub norm_sq: f64,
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
        let (a, b) = (cone.a, cone.b);
        let [km, kd, kt] = kappa_bar;
        Self {
            kappa_bar,
            a,
            b,
            p: 2.0 * b * (1.0 + a * a) * kt,
            r: 2.0 * a * (1.0 + b * b) * kd,
            s: 2.0 * (a * a - b * b) * km,
            norm_sq: km * km + kd * kd + kt * kt,
        }
    }

    /// The potential of a Voigt target curvature k̄.
    pub fn from_voigt(cone: &Cone, kbar_voigt: [f64; 3]) -> Self {
        Self::new(cone, cone.voigt_to_kappa(kbar_voigt))
    }

    /// Natural magnitude of the G coefficients for this ‖κ̄‖ (used for scale-aware tolerances).
    pub fn g_scale(&self) -> f64 {
        let (a, b) = (self.a, self.b);
        2.0 * (b * (1.0 + a * a))
            .max(a * (1.0 + b * b))
            .max(a * a + b * b)
            * self.norm_sq.sqrt()
    }

    /// N(θ) and Q(θ) from sin θ and cos θ.
    #[inline]
    fn nq(&self, s: f64, c: f64) -> (f64, f64) {
        let [km, kd, kt] = self.kappa_bar;
        let n = km + self.a * kd * c + self.b * kt * s;
        let q = 1.0 + self.a * self.a * c * c + self.b * self.b * s * s;
        (n, q)
    }

    /// κm(θ) = N/Q, the optimal axial coordinate at angle θ.
    #[inline]
    pub fn kappa_m(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let (n, q) = self.nq(s, c);
        n / q
    }

    /// G(θ) and G'(θ).
    #[inline]
    pub fn g_dg(&self, theta: f64) -> (f64, f64) {
        let (s, c) = theta.sin_cos();
        self.g_dg_sc(s, c)
    }

    /// G and G' from sin θ and cos θ.
    #[inline]
    pub fn g_dg_sc(&self, s: f64, c: f64) -> (f64, f64) {
        let g = self.p * c - self.r * s + self.s * s * c;
        let dg = -self.p * s - self.r * c + self.s * (c * c - s * s);
        (g, dg)
    }

    /// U(θ) = ½‖κ(θ) − κ̄‖² with κ(θ) the cone point at κm(θ), computed component-wise (no
    /// cancellation when κ̄ is on the cone and U ≈ 0).
    pub fn energy(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.energy_sc(s, c)
    }

    /// [`Potential::energy`] from sin θ and cos θ.
    pub fn energy_sc(&self, s: f64, c: f64) -> f64 {
        let (n, q) = self.nq(s, c);
        let km = n / q;
        let [bm, bd, bt] = self.kappa_bar;
        let (dm, dd, dt) = (km - bm, km * self.a * c - bd, km * self.b * s - bt);
        0.5 * (dm * dm + dd * dd + dt * dt)
    }

    /// U'(θ), U''(θ) and the intermediate quantities.
    #[inline]
    pub fn eval(&self, theta: f64) -> Eval {
        let (s, c) = theta.sin_cos();
        self.eval_sc(s, c)
    }

    /// [`Potential::eval`] from sin θ and cos θ.
    #[inline]
    pub fn eval_sc(&self, s: f64, c: f64) -> Eval {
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

    /// U'(θ) only.
    #[inline]
    pub fn du(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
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
