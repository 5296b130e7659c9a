//! Non-orthotropic bending stiffness (d13, d23 ≠ 0): every equilibrium exactly, on a rotated
//! cone that the orthotropic solver handles unchanged.
//!
//! # Derivation
//!
//! With D̂ = D/D the Voigt stiffness of [`Material`] and H = D̂/2, the energy per unit 2D is
//! `U = E_b/(2D) = ¼ (k − k̄)ᵀ D̂ (k − k̄) = ½ (k − k̄)ᵀ H (k − k̄) = ½‖x − x̄‖²` for any
//! linear map x = T k with `TᵀT = H` (eq:bendiag for a general D). Inextensibility is the quadratic cone
//! `det k = k11 k22 − (2k12)²/4 = kᵀ C k = 0`, `C = [[0, ½, 0], [½, 0, 0], [0, 0, −¼]]`.
//! Among all T with TᵀT = H, choose the one that also diagonalises the cone: the
//! H-orthonormal eigenvectors V of the generalised symmetric problem `C v = λ H v`
//! (`VᵀHV = I`, `VᵀCV = Λ`) give `T = V⁻¹ = VᵀH` and, in x = T k,
//!
//! ```text
//! U = ½‖x − x̄‖²,   det k = xᵀΛx = λm (xm² − xd²/a'² − xt²/b'²),
//! a'² = λm/(−λd),  b'² = λm/(−λt)
//! ```
//!
//! C has inertia (1, 2) (eigenvalues ½, −½, −¼) and T is invertible, so by Sylvester's law
//! exactly one λ is positive. That is the paper's problem eq:mincone on a cone with
//! semi-axes a', b': the quartic solver, stability, neutrality and scale handling apply
//! unchanged, with θ the angle on this rotated cone. A point `xm (1, a' cos θ, b' sin θ)`
//! maps back to `k = xm · V diag(1, a', b') (1, cos θ, sin θ)`, a rank-one curvature
//! k·e(φ)⊗e(φ) (det k = 0), whose k and φ are read off as in the orthotropic case.
//!
//! For an orthotropic D̂ the eigenvectors are the paper's eq:ccoorho (V = its inverse,
//! λm = 1/(√β+ν), a' = a, b' = b); the orthotropic path keeps the closed form and never
//! comes here. The columns of V are ordered and signed to match the paper's axes as
//! d13, d23 → 0 (the positive eigenvalue first with κm > 0; then the eigenvector more
//! aligned with the paper's κd axis, κd > 0; then κt > 0), so θ is continuous in d13, d23.
//!
//! Equivalently (the φ-parametrisation): on the cylinder k = k (cos²φ, sin²φ, 2 sin φ cos φ)
//! the optimal k is `nᵀHk̄ / nᵀHn` and `U(φ) = ½k̄ᵀHk̄ − (nᵀHk̄)²/(2 nᵀHn)`; each θ ∈ [0, 2π)
//! is one generator direction φ mod π, so the stationary points are the same set. The tests
//! and the bench check the frame against a brute-force minimisation in φ.
//!
//! # Numerics
//!
//! H = LLᵀ (Cholesky), A = L⁻¹ C L⁻ᵀ, A = QΛQᵀ (symmetric eigen), V = L⁻ᵀ Q; built once per
//! material. Every call then costs the orthotropic solver plus two 3×3 products.

use nalgebra::{Matrix3, Vector3};

use super::params::Material;

/// The rotated cone frame of a non-orthotropic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// T: Voigt k → frame coordinates x, with ‖x‖² = ½ kᵀD̂k.
    pub to_frame: Matrix3<f64>,
    /// V = T⁻¹: frame coordinates → Voigt k.
    pub from_frame: Matrix3<f64>,
    /// V diag(1, a', b'): the cone point (xm, θ) is `xm · on_cone · (1, cos θ, sin θ)`.
    pub on_cone: Matrix3<f64>,
    /// Semi-axis a' of the rotated cone.
    pub a: f64,
    /// Semi-axis b' of the rotated cone.
    pub b: f64,
    /// The eigenvalues (λm > 0, λd, λt < 0) of `C v = λ H v`.
    pub lambda: [f64; 3],
}

/// a·b as an unevaluated sum (hi, lo), exact (fused multiply-add).
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// a + b as an unevaluated sum (hi, lo), exact.
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// xᵀ M y in about twice the working precision (compensated sums of exact products).
fn dot_compensated(x: &Vector3<f64>, m: &Matrix3<f64>, y: &Vector3<f64>) -> f64 {
    let (mut hi, mut lo) = (0.0f64, 0.0f64);
    for i in 0..3 {
        for j in 0..3 {
            let (p1, e1) = two_prod(x[i], m[(i, j)]);
            let (p, e2) = two_prod(p1, y[j]);
            let (s, e3) = two_sum(hi, p);
            hi = s;
            lo += e3 + e2 + e1 * y[j];
        }
    }
    hi + lo
}

/// One first-order correction V ← V(I + X) of approximate H-orthonormal eigenvectors of
/// `C v = λ H v`, from residuals E₁ = VᵀHV − I and E₂ = VᵀCV − Λ computed in compensated
/// arithmetic: X + Xᵀ = −E₁ and XᵀΛ + ΛX = −offdiag(E₂), i.e.
/// `X_ij = (λ_j E₁_ij − E₂_ij)/(λ_i − λ_j)` (i ≠ j), `X_ii = −E₁_ii/2`. Recovers the digits
/// the Cholesky route loses when D̂ is ill-conditioned (ν → √β, couplings near the edge of
/// positive definiteness). Off-diagonal terms of (nearly) equal eigenvalues are left alone
/// (any basis of that eigenspace is exact).
fn refine(h: &Matrix3<f64>, v: Matrix3<f64>, lambda: [f64; 3]) -> (Matrix3<f64>, [f64; 3]) {
    let c = Matrix3::new(0.0, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, -0.25);
    let cols: [Vector3<f64>; 3] = [0, 1, 2].map(|i| v.column(i).into_owned());
    let mut x = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let e1 = dot_compensated(&cols[i], h, &cols[j]) - if i == j { 1.0 } else { 0.0 };
            if i == j {
                x[(i, i)] = -0.5 * e1;
            } else {
                let gap = lambda[i] - lambda[j];
                if gap.abs() > 1e-8 * (lambda[i].abs() + lambda[j].abs()) {
                    let e2 = dot_compensated(&cols[i], &c, &cols[j]);
                    x[(i, j)] = (lambda[j] * e1 - e2) / gap;
                }
            }
        }
    }
    let v_new = v + v * x;
    let cols: [Vector3<f64>; 3] = [0, 1, 2].map(|i| v_new.column(i).into_owned());
    let lambda_new = [0, 1, 2]
        .map(|i| dot_compensated(&cols[i], &c, &cols[i]) / dot_compensated(&cols[i], h, &cols[i]));
    (v_new, lambda_new)
}

/// The map of the paper's eq:ccoorho, κ = M k, for the orthotropic part of `m`: the cone's
/// coordinates of an orthotropic D, and here what orders and signs the rotated frame's
/// eigenvectors.
pub(super) fn orthotropic_to_kappa(m: &Material) -> Matrix3<f64> {
    let sb = m.beta.sqrt();
    let s_plus = (1.0 + m.nu / sb).sqrt();
    let s_minus = (1.0 - m.nu / sb).sqrt();
    let s_shear = ((1.0 - m.nu) * m.alpha).sqrt();
    Matrix3::new(
        s_plus * 0.5,
        s_plus * 0.5 * sb,
        0.0,
        -s_minus * 0.5,
        s_minus * 0.5 * sb,
        0.0,
        0.0,
        0.0,
        0.5 * s_shear,
    )
}

impl Frame {
    /// The frame of a validated material (positive-definite D̂). Returns None only if the
    /// decomposition fails numerically (D̂ singular to rounding), which validation excludes.
    pub fn new(material: &Material) -> Option<Self> {
        let d = material.stiffness_matrix();
        let h = Matrix3::from_fn(|i, j| 0.5 * d[i][j]);
        let c = Matrix3::new(0.0, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, -0.25);
        let l = h.cholesky()?.l();
        let l_inv = l.try_inverse()?;
        let a_mat = l_inv * c * l_inv.transpose();
        let a_sym = 0.5 * (a_mat + a_mat.transpose());
        let eig = a_sym.symmetric_eigen();
        let v_all = l_inv.transpose() * eig.eigenvectors;
        let lam = eig.eigenvalues;
        // Order: the positive eigenvalue, then the column more aligned with the paper's κd.
        let im = (0..3).max_by(|&i, &j| lam[i].total_cmp(&lam[j]))?;
        if lam[im].is_nan() || lam[im] <= 0.0 {
            return None;
        }
        let others: Vec<usize> = (0..3).filter(|&i| i != im).collect();
        let t0 = orthotropic_to_kappa(material);
        let y = |i: usize| t0 * v_all.column(i);
        let align_d = |i: usize| {
            let yi = y(i);
            yi[1].abs() / yi.norm()
        };
        let (id, it) = if align_d(others[0]) >= align_d(others[1]) {
            (others[0], others[1])
        } else {
            (others[1], others[0])
        };
        if !(lam[id] < 0.0 && lam[it] < 0.0) {
            return None;
        }
        let signed = |i: usize, comp: usize| -> Vector3<f64> {
            let v = v_all.column(i).into_owned();
            if y(i)[comp] < 0.0 { -v } else { v }
        };
        let mut v = Matrix3::from_columns(&[signed(im, 0), signed(id, 1), signed(it, 2)]);
        let mut lambda = [lam[im], lam[id], lam[it]];
        for _ in 0..2 {
            (v, lambda) = refine(&h, v, lambda);
        }
        let a = (lambda[0] / -lambda[1]).sqrt();
        let b = (lambda[0] / -lambda[2]).sqrt();
        // T = V⁻¹ = VᵀH = Λ⁻¹VᵀC: the second form has no cancellation (C is a signed
        // permutation times ½, ¼), where VᵀH loses digits along a soft direction of H.
        let cv = c * v;
        let to_frame = Matrix3::from_fn(|i, j| cv[(j, i)] / lambda[i]);
        let on_cone = v * Matrix3::from_diagonal(&Vector3::new(1.0, a, b));
        let frame = Self {
            to_frame,
            from_frame: v,
            on_cone,
            a,
            b,
            lambda,
        };
        let finite = |m: &Matrix3<f64>| m.iter().all(|x| x.is_finite());
        (finite(&to_frame) && finite(&v) && a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0)
            .then_some(frame)
    }

    /// Voigt k → frame x.
    #[inline]
    pub fn to_frame(&self, k: [f64; 3]) -> [f64; 3] {
        let x = self.to_frame * Vector3::from(k);
        [x[0], x[1], x[2]]
    }

    /// Frame x → Voigt k.
    #[inline]
    pub fn from_frame(&self, x: [f64; 3]) -> [f64; 3] {
        let k = self.from_frame * Vector3::from(x);
        [k[0], k[1], k[2]]
    }

    /// Voigt curvature of the rotated-cone point (xm, θ) from sin θ and cos θ.
    #[inline]
    pub fn voigt_at_sc(&self, x_m: f64, s: f64, c: f64) -> [f64; 3] {
        let m = &self.on_cone;
        [
            x_m * (m[(0, 0)] + m[(0, 1)] * c + m[(0, 2)] * s),
            x_m * (m[(1, 0)] + m[(1, 1)] * c + m[(1, 2)] * s),
            x_m * (m[(2, 0)] + m[(2, 1)] * c + m[(2, 2)] * s),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(m: &[[f64; 3]; 3], x: [f64; 3], y: [f64; 3]) -> f64 {
        (0..3)
            .map(|i| (0..3).map(|j| x[i] * m[i][j] * y[j]).sum::<f64>())
            .sum()
    }

    #[test]
    fn frame_diagonalises_energy_and_cone() {
        let m = Material::with_coupling(0.329, 0.9, 1.08, 0.05, -0.03).unwrap();
        let f = Frame::new(&m).unwrap();
        let d = m.stiffness_matrix();
        for k in [[1.0, 0.0, 0.0], [0.3, -2.0, 0.7], [0.0, 0.0, 1.0]] {
            let x = f.to_frame(k);
            let e = 0.5 * quad(&d, k, k);
            let nx = x.iter().map(|v| v * v).sum::<f64>();
            assert!((e - nx).abs() < 1e-14 * (1.0 + e), "{e} vs {nx}");
            let det = k[0] * k[1] - 0.25 * k[2] * k[2];
            let l = f.lambda;
            let det_x = l[0] * x[0] * x[0] + l[1] * x[1] * x[1] + l[2] * x[2] * x[2];
            assert!(
                (det - det_x).abs() < 1e-14 * (1.0 + det.abs()),
                "{det} vs {det_x}"
            );
            let back = f.from_frame(x);
            for i in 0..3 {
                assert!((back[i] - k[i]).abs() < 1e-14);
            }
        }
        // Cone points are rank one.
        for i in 0..16 {
            let th = i as f64 * 0.4;
            let k = f.voigt_at_sc(2.0, th.sin(), th.cos());
            assert!((k[0] * k[1] - 0.25 * k[2] * k[2]).abs() < 1e-13);
        }
    }
}
