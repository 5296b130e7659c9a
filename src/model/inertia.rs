//! Kinetic energy of the precessing cylinder: the inertia I(θ) of the `dynamic` fidelity and
//! its derivative I'(θ), with the in-plane velocity of the isometric embedding counted.
//!
//! # The embedding and its velocity
//!
//! The material point x of the flat disk, with ξ = x·e(φ) and η = x·e⊥(φ), sits on the
//! inextensible cylinder of curvature k about the generator e⊥(φ) at
//! `r = (sin kξ / k) e + η e⊥ + ((1 − cos kξ)/k) e_z` (an exact isometry, clamped at the
//! centre: `geometry::embed_point_m`). As φ(t), k(t) change, ξ̇ = η φ̇, η̇ = −ξ φ̇,
//! ė = φ̇ e⊥, ė⊥ = −φ̇ e, so with z = kξ
//!
//! ```text
//! ṙ = [η (cos z − 1) φ̇ + u_k k̇] e + [(sin z/k − ξ) φ̇] e⊥ + [η sin z φ̇ + w_k k̇] e_z,
//! u_k = ∂(sin kξ/k)/∂k,   w_k = ∂((1 − cos kξ)/k)/∂k.
//! ```
//!
//! The terms in φ̇ are odd in η and those in k̇ even, so the cross term vanishes on the
//! symmetric disk and `T = ½ ρh ∫|ṙ|² dA = ½ (J_φ φ̇² + J_k k̇²) ρh` with
//!
//! ```text
//! J_φ(k) = ∫ [η² (2 − 2 cos z) + ξ² (sin z/z − 1)²] dA        (transverse + in-plane)
//! J_k(k) = ∫ ξ⁴ (z² + 2 − 2z sin z − 2 cos z)/z⁴ dA             (|u_k|² + |w_k|²)
//! ```
//!
//! The transverse parts alone are η² sin²z and ξ⁴((sin z)/z − (1 − cos z)/z²)²
//! ([`j_phi`], [`j_k`], the first model); the in-plane velocity adds
//! (z⁴/4)η² + …, i.e. about 4 % to J_φ and 8 % to J_k at the paper's kL ≈ 0.53. Both → the
//! same small-curvature limits πk²L⁶/24 and πL⁶/32.
//!
//! With κm slaved to θ (first of eq:kmtheta, k̄ frozen within a step) k = k(θ), φ = φ(θ) and
//!
//! ```text
//! I(θ)  = ρh [φ'² J_φ(k) + k'² J_k(k)]
//! I'(θ) = ρh [2φ'φ'' J_φ + φ'² J_φ,k k' + 2k'k'' J_k + k'³ J_k,k]
//! ```
//!
//! with φ', φ'', k', k'' in closed form from the cone point (no finite differences).
//!
//! # Evaluation
//!
//! For kL ≤ 2: power series in y = (kL)², from the disk moments
//! `∫_{|x|≤1} x^{2p} y^{2q} dA = Γ(p+½)Γ(q+½)/Γ(p+q+2)` (20 terms, exact to rounding);
//! beyond: Gauss–Chebyshev quadrature of the second kind in ξ (η integrated exactly), with
//! 24 + 2kL nodes. A test checks both against each other and I(θ) against a brute-force 2-D
//! quadrature of |∂r/∂θ|² from the embedding itself.

use std::f64::consts::PI;

use super::cone::Cone;
use super::energy::Potential;

/// Series terms (in y = (kL)²).
const TERMS: usize = 20;

/// `∫ x^{2p} y^{2q} dA` over the unit disk: Γ(p+½)Γ(q+½)/Γ(p+q+2).
pub fn unit_disk_moment(p: usize, q: usize) -> f64 {
    // m(0, q) = Γ(½)Γ(q+½)/Γ(q+2); m(p, q) = m(p−1, q)(p − ½)/(p + q + 1).
    let mut m0 = PI; // m(0, 0)
    for j in 1..=q {
        // m(0, j) = m(0, j−1)(j − ½)/(j + 1)
        m0 *= (j as f64 - 0.5) / (j as f64 + 1.0);
    }
    let mut m = m0;
    for i in 1..=p {
        m *= (i as f64 - 0.5) / ((i + q) as f64 + 1.0);
    }
    m
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|i| i as f64).product()
}

/// The disk integrals J_φ, J_k and their k-derivatives at one curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integrals {
    /// J_φ(k), m⁴ (∫ over the disk of squared lengths per unit φ̇).
    pub j_phi: f64,
    /// dJ_φ/dk, m⁵.
    pub dj_phi_dk: f64,
    /// J_k(k), m⁶.
    pub j_k: f64,
    /// dJ_k/dk, m⁷.
    pub dj_k_dk: f64,
}

/// Precomputed series coefficients of J_φ and J_k for one disk radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskInertia {
    radius_m: f64,
    /// J_φ/L⁴ = Σ_{n≥1} phi[n] yⁿ.
    phi: [f64; TERMS + 1],
    /// J_k/L⁶ = Σ_{n≥0} k[n] yⁿ.
    k: [f64; TERMS + 1],
}

impl DiskInertia {
    /// Series for a disk of radius `radius_m`.
    pub fn new(radius_m: f64) -> Self {
        let mut phi = [0.0; TERMS + 1];
        let mut k = [0.0; TERMS + 1];
        // (sin z/z − 1) = Σ_{m≥1} s_m z^{2m}.
        let s = |m: usize| -> f64 {
            let sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
            sign / factorial(2 * m + 1)
        };
        for (n, slot) in phi.iter_mut().enumerate().skip(1) {
            let sign = if n.is_multiple_of(2) { -1.0 } else { 1.0 };
            // η²(2 − 2 cos z): 2(−1)^{n+1} z^{2n}/(2n)!
            let c1 = 2.0 * sign / factorial(2 * n);
            // ξ²(sin z/z − 1)²: Σ_{m=1}^{n−1} s_m s_{n−m} z^{2n}
            let c2: f64 = (1..n).map(|m| s(m) * s(n - m)).sum();
            *slot = c1 * unit_disk_moment(n, 1) + c2 * unit_disk_moment(n + 1, 0);
        }
        for (j, slot) in k.iter_mut().enumerate() {
            // ξ⁴ f3(z), f3 = Σ_{n≥2} 2(−1)^n (2n−1)/(2n)! z^{2n−4}: term n = j + 2.
            let n = j + 2;
            let sign = if n.is_multiple_of(2) { 1.0 } else { -1.0 };
            let c3 = 2.0 * sign * (2 * n - 1) as f64 / factorial(2 * n);
            *slot = c3 * unit_disk_moment(n, 0);
        }
        Self { radius_m, phi, k }
    }

    /// The disk radius L, m.
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// J_φ, J_k and their k-derivatives at curvature `k_per_m`.
    pub fn integrals(&self, k_per_m: f64) -> Integrals {
        let l = self.radius_m;
        if (k_per_m * l).abs() <= 2.0 {
            self.series(k_per_m)
        } else {
            quadrature(k_per_m, l)
        }
    }

    /// The work of one [`integrals`](Self::integrals) call at `k_per_m`, in quadrature points
    /// (the series branch counts as 32): what a caller with a work budget charges for it.
    pub fn evaluation_cost(&self, k_per_m: f64) -> u64 {
        let kl = k_per_m * self.radius_m;
        if kl.abs() <= 2.0 {
            32
        } else {
            24 + 2 * (kl.abs().ceil().min(1012.0) as u64)
        }
    }

    /// The series branch (valid for any k, accurate for kL ≲ 3).
    pub fn series(&self, k_per_m: f64) -> Integrals {
        let l = self.radius_m;
        let y = (k_per_m * l).powi(2);
        let dy_dk = 2.0 * k_per_m * l * l;
        // Horner for Σ c_n yⁿ and Σ n c_n y^{n−1}.
        let horner = |c: &[f64]| -> (f64, f64) {
            let (mut v, mut d) = (0.0, 0.0);
            for &cn in c.iter().rev() {
                d = d * y + v;
                v = v * y + cn;
            }
            (v, d)
        };
        let (jp, djp) = horner(&self.phi);
        let (jk, djk) = horner(&self.k);
        let (l4, l6) = (l.powi(4), l.powi(6));
        Integrals {
            j_phi: l4 * jp,
            dj_phi_dk: l4 * djp * dy_dk,
            j_k: l6 * jk,
            dj_k_dk: l6 * djk * dy_dk,
        }
    }
}

/// f1 = 2 − 2cos z and f1'.
fn f1(z: f64) -> (f64, f64) {
    (4.0 * (0.5 * z).sin().powi(2), 2.0 * z.sin())
}

/// f2 = (sin z/z − 1)² and f2'.
fn f2(z: f64) -> (f64, f64) {
    let (g, dg) = if z.abs() < 1e-2 {
        let z2 = z * z;
        (
            -z2 / 6.0 + z2 * z2 / 120.0 - z2 * z2 * z2 / 5040.0,
            -z / 3.0 + z2 * z / 30.0 - z2 * z2 * z / 840.0,
        )
    } else {
        let (s, c) = z.sin_cos();
        (s / z - 1.0, (z * c - s) / (z * z))
    };
    (g * g, 2.0 * g * dg)
}

/// f3 = (z² + 2 − 2z sin z − 2 cos z)/z⁴ and f3'.
fn f3(z: f64) -> (f64, f64) {
    if z.abs() < 1.0 {
        // Σ_{n≥2} 2(−1)^n (2n−1)/(2n)! z^{2n−4}
        let z2 = z * z;
        let (mut v, mut d) = (0.0, 0.0);
        let mut pow = 1.0; // z^{2n−4}
        for n in 2..14usize {
            let sign = if n.is_multiple_of(2) { 1.0 } else { -1.0 };
            let c = 2.0 * sign * (2 * n - 1) as f64 / factorial(2 * n);
            v += c * pow;
            if n > 2 {
                d += c * (2 * n - 4) as f64 * pow / z;
            }
            pow *= z2;
        }
        if z == 0.0 {
            d = 0.0;
        }
        (v, d)
    } else {
        let (s, c) = z.sin_cos();
        let num = z * z + 2.0 - 2.0 * z * s - 2.0 * c;
        let dnum = 2.0 * z * (1.0 - c);
        let z4 = z.powi(4);
        (num / z4, (dnum * z - 4.0 * num) / (z4 * z))
    }
}

/// The quadrature branch: Gauss–Chebyshev of the second kind in x = ξ/L.
pub fn quadrature(k_per_m: f64, radius_m: f64) -> Integrals {
    let l = radius_m;
    let kl = k_per_m * l;
    // min before the cast: a huge (or non-finite) kL must not overflow the count.
    let n = 24 + 2 * (kl.abs().ceil().min(1012.0) as usize);
    let (mut jp, mut djp, mut jk, mut djk) = (0.0, 0.0, 0.0, 0.0);
    for i in 1..=n {
        let ang = PI * i as f64 / (n + 1) as f64;
        let x = ang.cos();
        let w = PI / (n + 1) as f64 * ang.sin().powi(2);
        let z = kl * x;
        let (a, da) = f1(z);
        let (b, db) = f2(z);
        let (c, dc) = f3(z);
        let one_m = 1.0 - x * x;
        let x2 = x * x;
        // ∂z/∂k = L x
        jp += w * ((2.0 / 3.0) * one_m * a + 2.0 * x2 * b);
        djp += w * ((2.0 / 3.0) * one_m * da + 2.0 * x2 * db) * l * x;
        jk += w * 2.0 * x2 * x2 * c;
        djk += w * 2.0 * x2 * x2 * dc * l * x;
    }
    let (l4, l6) = (l.powi(4), l.powi(6));
    Integrals {
        j_phi: l4 * jp,
        dj_phi_dk: l4 * djp,
        j_k: l6 * jk,
        dj_k_dk: l6 * djk,
    }
}

/// J₂(x) by the trapezoid rule on Bessel's integral (exponentially convergent).
fn bessel_j2(x: f64) -> f64 {
    let n = 32 + (2.0 * x.abs()) as usize;
    let mut sum = 0.0;
    for i in 0..n {
        let tau = PI * (i as f64 + 0.5) / n as f64;
        sum += (2.0 * tau - x * tau.sin()).cos();
    }
    sum / n as f64
}

/// The transverse part of J_φ alone (the first model's inertia, kept as a reference for the
/// size of the in-plane terms): ∫η² sin²(kξ) dA = πL⁴/8 − πL²J₂(2kL)/(4k²)
/// = (πL⁴/4) Σ_{m≥1} (−1)^{m+1} (kL)^{2m}/(m!(m+2)!) → πk²L⁶/24.
pub fn j_phi(k_per_m: f64, radius_m: f64) -> f64 {
    let l = radius_m;
    let y = (k_per_m * l).powi(2);
    if y <= 25.0 {
        let mut term = 1.0 / 6.0; // m = 1: 1/(1! 3!)
        let mut sum = 0.0;
        let mut pow = y;
        for m in 1..60 {
            let t = term * pow;
            sum += if m % 2 == 1 { t } else { -t };
            if t.abs() < 1e-18 * sum.abs() {
                break;
            }
            pow *= y;
            term /= ((m + 1) * (m + 3)) as f64;
        }
        PI * l.powi(4) / 4.0 * sum
    } else {
        PI * l.powi(4) / 8.0 - PI * l * l * bessel_j2(2.0 * k_per_m * l) / (4.0 * k_per_m * k_per_m)
    }
}

/// The transverse part of J_k alone, ∫(∂w/∂k)² dA (Gauss–Chebyshev of the second kind, 48
/// nodes) → πL⁶/32.
pub fn j_k(k_per_m: f64, radius_m: f64) -> f64 {
    const N: usize = 48;
    let l = radius_m;
    let mut sum = 0.0;
    for i in 1..=N {
        let ang = PI * i as f64 / (N + 1) as f64;
        let x = ang.cos();
        let weight = PI / (N + 1) as f64 * ang.sin().powi(2);
        let xi = l * x;
        let z = k_per_m * xi;
        // ∂w/∂k = ξ² g(z), g = sin z / z − (1 − cos z)/z²
        let g = if z.abs() < 1e-3 {
            0.5 - z * z / 8.0 + z.powi(4) / 144.0
        } else {
            z.sin() / z - 2.0 * (0.5 * z).sin().powi(2) / (z * z)
        };
        let f = xi * xi * g;
        sum += weight * f * f;
    }
    2.0 * l * l * sum
}

/// k, φ and their θ-derivatives along the cone at one θ (κm slaved to θ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeRates {
    /// Curvature magnitude k, 1/m.
    pub k: f64,
    /// dk/dθ.
    pub dk: f64,
    /// d²k/dθ².
    pub d2k: f64,
    /// dφ/dθ.
    pub dphi: f64,
    /// d²φ/dθ².
    pub d2phi: f64,
}

/// The Voigt direction of the cone point, v(θ) = e0 + ec cos θ + es sin θ (k = κm v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeBasis {
    e0: [f64; 3],
    ec: [f64; 3],
    es: [f64; 3],
}

impl ConeBasis {
    /// From the cone's (linear) map (κm, cos θ, sin θ) → Voigt.
    pub fn new(cone: &Cone) -> Self {
        let e0 = cone.voigt_at_sc(1.0, 0.0, 0.0);
        let vc = cone.voigt_at_sc(1.0, 0.0, 1.0);
        let vs = cone.voigt_at_sc(1.0, 1.0, 0.0);
        Self {
            e0,
            ec: [0, 1, 2].map(|i| vc[i] - e0[i]),
            es: [0, 1, 2].map(|i| vs[i] - e0[i]),
        }
    }

    /// k, φ and their derivatives at θ on `pot`.
    pub fn rates(&self, pot: &Potential, theta: f64) -> ShapeRates {
        let (s, c) = theta.sin_cos();
        self.rates_sc(pot, s, c)
    }

    /// [`ConeBasis::rates`] from sin θ and cos θ (one `sin_cos` for the shape and κm).
    pub fn rates_sc(&self, pot: &Potential, s: f64, c: f64) -> ShapeRates {
        let at = |c0: f64, cc: f64, cs: f64| -> [f64; 3] {
            [0, 1, 2].map(|i| c0 * self.e0[i] + cc * self.ec[i] + cs * self.es[i])
        };
        let v = at(1.0, c, s);
        let v1 = at(0.0, -s, c);
        let v2 = at(0.0, -c, -s);
        let (km, km1, km2) = pot.kappa_m_derivs_sc(s, c);
        let tau = v[0] + v[1];
        let tau1 = v1[0] + v1[1];
        let tau2 = v2[0] + v2[1];
        // tan 2φ = q/p with p = v0 − v1, q = v2 (v = τ (cos²φ, sin²φ, sin 2φ)).
        let (p, p1, p2) = (v[0] - v[1], v1[0] - v1[1], v2[0] - v2[1]);
        let (q, q1, q2) = (v[2], v1[2], v2[2]);
        let den = p * p + q * q;
        let num = q1 * p - q * p1;
        let dnum = q2 * p - q * p2;
        let dden = 2.0 * (p * p1 + q * q1);
        ShapeRates {
            k: km * tau,
            dk: km1 * tau + km * tau1,
            d2k: km2 * tau + 2.0 * km1 * tau1 + km * tau2,
            dphi: 0.5 * num / den,
            d2phi: 0.5 * (dnum * den - num * dden) / (den * den),
        }
    }
}

/// I(θ) and I'(θ), kg·m², from the shape rates and the disk integrals (`rho_h` = ρh, kg/m²).
pub fn inertia_and_slope(rates: &ShapeRates, j: &Integrals, rho_h: f64) -> (f64, f64) {
    let r = rates;
    let i = rho_h * (r.dphi * r.dphi * j.j_phi + r.dk * r.dk * j.j_k);
    let di = rho_h
        * (2.0 * r.dphi * r.d2phi * j.j_phi
            + r.dphi * r.dphi * j.dj_phi_dk * r.dk
            + 2.0 * r.dk * r.d2k * j.j_k
            + r.dk * r.dk * j.dj_k_dk * r.dk);
    (i, di)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_moments() {
        assert!((unit_disk_moment(0, 0) - PI).abs() < 1e-15);
        assert!((unit_disk_moment(1, 0) - PI / 4.0).abs() < 1e-15);
        assert!((unit_disk_moment(0, 1) - PI / 4.0).abs() < 1e-15);
        assert!((unit_disk_moment(1, 1) - PI / 24.0).abs() < 1e-15);
        assert!((unit_disk_moment(2, 0) - PI / 8.0).abs() < 1e-15);
    }

    #[test]
    fn series_equals_quadrature_and_limits() {
        let l = 0.1225;
        let d = DiskInertia::new(l);
        for kl in [0.05, 0.3, 0.534, 1.0, 1.7, 2.0, 2.5] {
            let k = kl / l;
            let (a, b) = (d.series(k), quadrature(k, l));
            for (x, y) in [
                (a.j_phi, b.j_phi),
                (a.dj_phi_dk, b.dj_phi_dk),
                (a.j_k, b.j_k),
                (a.dj_k_dk, b.dj_k_dk),
            ] {
                assert!(
                    (x - y).abs() < 1e-12 * y.abs().max(1e-30),
                    "kL={kl}: {x} vs {y}"
                );
            }
            // dJ/dk against a central difference.
            let h = 1e-5 * k;
            let (p, m) = (d.integrals(k + h), d.integrals(k - h));
            assert!(
                (a.dj_phi_dk - (p.j_phi - m.j_phi) / (2.0 * h)).abs() < 1e-7 * a.dj_phi_dk.abs()
            );
            assert!(
                (a.dj_k_dk - (p.j_k - m.j_k) / (2.0 * h)).abs() < 1e-6 * a.dj_k_dk.abs().max(1e-12)
            );
        }
        // Small-curvature limits: πk²L⁶/24 and πL⁶/32.
        let k = 1e-4;
        let j = d.integrals(k);
        assert!((j.j_phi - PI * k * k * l.powi(6) / 24.0).abs() < 1e-7 * j.j_phi);
        assert!((j.j_k - PI * l.powi(6) / 32.0).abs() < 1e-7 * j.j_k);
        // The in-plane velocity adds about 4 % and 8 % at the paper's kL ≈ 0.53.
        let k = 4.36;
        let j = d.integrals(k);
        let rp = j.j_phi / j_phi(k, l) - 1.0;
        let rk = j.j_k / j_k(k, l) - 1.0;
        assert!((0.02..0.06).contains(&rp), "J_φ +{rp}");
        assert!((0.05..0.11).contains(&rk), "J_k +{rk}");
    }

    #[test]
    fn j_phi_closed_form_matches_small_curvature_limit_and_quadrature() {
        let l: f64 = 0.1225;
        let k = 1e-3;
        let lim = PI * k * k * l.powi(6) / 24.0;
        assert!((j_phi(k, l) - lim).abs() < 1e-6 * lim);
        // Independent 2-D midpoint quadrature at kL = 0.53 and at kL = 6 (Bessel branch).
        for k in [4.36, 49.0] {
            let (nr, np) = (400, 400);
            let mut q = 0.0;
            for i in 0..nr {
                let r = l * (i as f64 + 0.5) / nr as f64;
                for j in 0..np {
                    let psi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
                    let (s, c) = psi.sin_cos();
                    q += (r * s).powi(2) * (k * r * c).sin().powi(2) * r;
                }
            }
            q *= (l / nr as f64) * (2.0 * PI / np as f64);
            let got = j_phi(k, l);
            assert!((got - q).abs() < 1e-4 * q, "k={k}: {got} vs {q}");
        }
    }

    #[test]
    fn j_k_small_curvature_limit() {
        let l: f64 = 0.1225;
        let lim = PI * l.powi(6) / 32.0;
        assert!((j_k(1e-4, l) - lim).abs() < 1e-6 * lim);
    }
}
