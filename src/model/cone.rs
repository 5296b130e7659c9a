//! The change of coordinates k ↔ κ (eq:ccoorho) and the cone of inextensible curvatures
//! (eq:defsemiaxes, eq:conedef, eq:konC).
//!
//! Voigt curvature `k = (k11, k22, 2k12)`; cone coordinates `κ = (κm, κd, κt)` in which the
//! bending energy is `D‖κ − κ̄‖²` (eq:bendiag) and inextensibility (det k = 0) is the cone
//! `κd²/a² + κt²/b² = κm²`. Points on the cone are `κm (1, a cos θ, b sin θ)` with κm ∈ ℝ
//! (both nappes: κm < 0 is a shell bent the other way).

use nalgebra::{Matrix3, Vector3};

use super::frame::Frame;
use super::params::Material;

/// Precomputed cone geometry and coordinate maps for one material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    /// Semi-axis a = √((√β − ν)/(√β + ν)) (eq:defsemiaxes).
    pub a: f64,
    /// Semi-axis b = √(α(1 − ν)/(√β + ν)) (eq:defsemiaxes).
    pub b: f64,
    /// The material.
    pub material: Material,
    sqrt_beta: f64,
    quarter_root_beta: f64,
    /// √(1 + ν/√β)
    s_plus: f64,
    /// √(1 − ν/√β)
    s_minus: f64,
    /// a / s_minus = √(√β/(√β+ν)), finite even as ν → √β (a → 0).
    a_over_s_minus: f64,
    /// √((1 − ν) α)
    s_shear: f64,
    to_kappa: Matrix3<f64>,
    /// The rotated cone frame when D is not orthotropic (d13 or d23 ≠ 0): then the
    /// "cone coordinates" κ are the frame coordinates x of [`Frame`], θ is the angle on the
    /// rotated cone (not the paper's θ of eq:konC) and a, b are its semi-axes a', b'.
    frame: Option<Frame>,
}

impl Cone {
    /// Builds the cone of a (validated) material: the paper's closed form (eq:ccoorho,
    /// eq:defsemiaxes) when d13 = d23 = 0, else the rotated frame of [`Frame`].
    pub fn new(material: Material) -> Self {
        if material.is_orthotropic() {
            Self::orthotropic(material)
        } else {
            Self::general(material)
        }
    }

    /// The rotated-frame route for any material, orthotropic included (equal to the closed
    /// form to rounding for orthotropic D: a test checks 1e−14). The decomposition cannot fail
    /// for a material from [`Material::with_coupling`], which refuses a D̂ singular to
    /// rounding; for an orthotropic material it falls back to the closed form.
    pub fn general(material: Material) -> Self {
        let mut cone = Self::orthotropic(material);
        if let Some(frame) = Frame::new(&material) {
            cone.a = frame.a;
            cone.b = frame.b;
            cone.frame = Some(frame);
        }
        cone
    }

    /// Whether θ is the paper's cone coordinate (orthotropic D, no rotated frame).
    pub fn is_orthotropic(&self) -> bool {
        self.frame.is_none()
    }

    /// The rotated frame (None for orthotropic D).
    pub fn frame(&self) -> Option<&Frame> {
        self.frame.as_ref()
    }

    fn orthotropic(material: Material) -> Self {
        let Material {
            nu, beta, alpha, ..
        } = material;
        let sb = beta.sqrt();
        let a = ((sb - nu) / (sb + nu)).sqrt();
        let b = (alpha * (1.0 - nu) / (sb + nu)).sqrt();
        let s_plus = (1.0 + nu / sb).sqrt();
        let s_minus = (1.0 - nu / sb).sqrt();
        let s_shear = ((1.0 - nu) * alpha).sqrt();
        // κ = M k with k = (k11, k22, g = 2k12)  (eq:ccoorho).
        let to_kappa = super::frame::orthotropic_to_kappa(&material);
        Self {
            a,
            b,
            material,
            sqrt_beta: sb,
            quarter_root_beta: sb.sqrt(),
            s_plus,
            s_minus,
            a_over_s_minus: (sb / (sb + nu)).sqrt(),
            s_shear,
            to_kappa,
            frame: None,
        }
    }

    /// Voigt `k = (k11, k22, 2k12)` → `κ = (κm, κd, κt)` (eq:ccoorho; the rotated frame's
    /// coordinates when D is not orthotropic).
    pub fn voigt_to_kappa(&self, k_voigt: [f64; 3]) -> [f64; 3] {
        if let Some(f) = &self.frame {
            return f.to_frame(k_voigt);
        }
        let v = self.to_kappa * Vector3::from(k_voigt);
        [v[0], v[1], v[2]]
    }

    /// `κ = (κm, κd, κt)` → Voigt `k = (k11, k22, 2k12)`, the inverse of eq:ccoorho.
    pub fn kappa_to_voigt(&self, kappa: [f64; 3]) -> [f64; 3] {
        if let Some(f) = &self.frame {
            return f.from_frame(kappa);
        }
        let [km, kd, kt] = kappa;
        let m = km / self.s_plus;
        let d = kd / self.s_minus;
        [m - d, (m + d) / self.sqrt_beta, 2.0 * kt / self.s_shear]
    }

    /// The cone point `κm (1, a cos θ, b sin θ)` (eq:konC).
    pub fn point(&self, kappa_m: f64, theta: f64) -> [f64; 3] {
        let (s, c) = theta.sin_cos();
        [kappa_m, kappa_m * self.a * c, kappa_m * self.b * s]
    }

    /// Voigt curvature of the cone point (κm, θ), computed without dividing by a (so it stays
    /// finite as ν → √β).
    pub fn voigt_at(&self, kappa_m: f64, theta: f64) -> [f64; 3] {
        let (s, c) = theta.sin_cos();
        self.voigt_at_sc(kappa_m, s, c)
    }

    /// [`Cone::voigt_at`] from sin θ and cos θ.
    #[inline]
    pub fn voigt_at_sc(&self, kappa_m: f64, s: f64, c: f64) -> [f64; 3] {
        if let Some(f) = &self.frame {
            return f.voigt_at_sc(kappa_m, s, c);
        }
        let m = kappa_m / self.s_plus;
        let d = kappa_m * c * self.a_over_s_minus;
        [
            m - d,
            (m + d) / self.sqrt_beta,
            2.0 * kappa_m * self.b * s / self.s_shear,
        ]
    }

    /// Magnitude k and axis φ ∈ (−π/2, π/2] of the cylindrical shape `k e(φ)⊗e(φ)` at (κm, θ).
    ///
    /// Derived from the rank-one Voigt tensor (k11 − k22 = k cos 2φ, 2k12 = k sin 2φ,
    /// k = k11 + k22); it equals eq:phitheta: for β = 1, k = 2κm/√(1+ν) and φ = (π − θ)/2
    /// (mod π). (The paper's figure caption `k = κm/√(1+ν)` misses the factor 2.) k carries
    /// the sign of κm: negative on the other nappe.
    pub fn cylinder(&self, kappa_m: f64, theta: f64) -> (f64, f64) {
        Self::cylinder_of_voigt(self.voigt_at(kappa_m, theta))
    }

    /// k and φ of a rank-one Voigt curvature (see [`Cone::cylinder`]).
    #[inline]
    pub fn cylinder_of_voigt(k: [f64; 3]) -> (f64, f64) {
        let magnitude = k[0] + k[1];
        let sign = if magnitude < 0.0 { -1.0 } else { 1.0 };
        let mut phi = 0.5 * (sign * k[2]).atan2(sign * (k[0] - k[1]));
        if phi <= -std::f64::consts::FRAC_PI_2 {
            phi += std::f64::consts::PI;
        }
        (magnitude, phi)
    }

    /// k from eq:phitheta directly (used as an independent check; the paper's orthotropic
    /// cone only, whatever the material's d13, d23).
    pub fn curvature_eq_phitheta(&self, kappa_m: f64, theta: f64) -> f64 {
        let sb = self.sqrt_beta;
        kappa_m * (1.0 + sb + theta.cos() * (1.0 - sb))
            / (self.quarter_root_beta * (sb + self.material.nu).sqrt())
    }

    /// The cone function c(κ) = κd²/a² + κt²/b² − κm² (eq:conedef); zero on the cone.
    pub fn cone_function(&self, kappa: [f64; 3]) -> f64 {
        kappa[1].powi(2) / self.a.powi(2) + kappa[2].powi(2) / self.b.powi(2) - kappa[0].powi(2)
    }
}
