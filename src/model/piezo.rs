//! The MFC map voltages → inelastic curvature (eq:barkv, eq:actuationsplitk).

use super::params::{ActuatorParams, Material};

/// Precomputed piezo coupling: k̄ = k̄P (1, 1, 0) + Σᵢ χ̄(φᵢ) Vᵢ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiezoMap {
    /// χ̄(φᵢ) for each actuator pair (Voigt, 1/(V·m)).
    pub chi_bar: [[f64; 3]; 3],
    /// k̄P, 1/m.
    pub plastic_curvature_per_m: f64,
}

impl PiezoMap {
    /// eq:barkv: χ̄(φ) = (χ₁ cos²φ + χ₂ sin²φ, χ₁ sin²φ + χ₂ cos²φ, (χ₁ − χ₂) sin 2φ / α).
    ///
    /// For a non-orthotropic material (d13, d23 ≠ 0) each χ̄ becomes D̂⁻¹ D̂₀ χ̄, D̂₀ the
    /// orthotropic part: eq:barkv is the CLPT inelastic curvature k̄ = D̂₀⁻¹ m of the moment m
    /// the MFC pair exerts (its 1/α is D̂₀⁻¹ acting on the shear moment); the actuators'
    /// moment does not depend on the disk's D13, D23, so the inelastic curvature of the same
    /// moment on the actual shell is D̂⁻¹ m. The orthotropic path is untouched (bit for bit).
    pub fn new(
        actuators: &ActuatorParams,
        material: &Material,
        plastic_curvature_per_m: f64,
    ) -> Self {
        let (x1, x2) = (actuators.chi1_per_v_m, actuators.chi2_per_v_m);
        let chi_bar = actuators.directions_rad.map(|phi| {
            let (s, c) = phi.sin_cos();
            [
                x1 * c * c + x2 * s * s,
                x1 * s * s + x2 * c * c,
                (x1 - x2) * (2.0 * phi).sin() / material.alpha,
            ]
        });
        let chi_bar = if material.is_orthotropic() {
            chi_bar
        } else {
            couple(material, chi_bar)
        };
        Self {
            chi_bar,
            plastic_curvature_per_m,
        }
    }

    /// k̄(V) in Voigt form (k̄11, k̄22, 2k̄12), 1/m.
    #[inline]
    pub fn kbar_voigt(&self, volts: [f64; 3]) -> [f64; 3] {
        let kp = self.plastic_curvature_per_m;
        let mut k = [kp, kp, 0.0];
        for (chi, v) in self.chi_bar.iter().zip(volts) {
            for j in 0..3 {
                k[j] += chi[j] * v;
            }
        }
        k
    }
}

/// χ̄ → D̂⁻¹ D̂₀ χ̄ (see [`PiezoMap::new`]); unchanged if D̂ cannot be factored (validation
/// excludes that).
fn couple(material: &Material, chi_bar: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    use nalgebra::{Matrix3, Vector3};
    let m = |d: [[f64; 3]; 3]| Matrix3::from_fn(|i, j| d[i][j]);
    let d = m(material.stiffness_matrix());
    let d0 = m(material.orthotropic_part().stiffness_matrix());
    let Some(chol) = d.cholesky() else {
        return chi_bar;
    };
    chi_bar.map(|c| {
        let x = chol.solve(&(d0 * Vector3::from(c)));
        [x[0], x[1], x[2]]
    })
}

/// The closed form given after eq:cardioids for the piezo part of k̄ under the cardioid law:
/// `3(χ₁+χ₂)V̄/4 (1,1,0) + 3(χ₂−χ₁)V̄/8 (cos t, −cos t, 2 sin t/α)`. Valid for the paper's
/// directions π/2, −π/6, π/6 only; used as a check.
pub fn cardioid_closed_form(
    actuators: &ActuatorParams,
    alpha: f64,
    amplitude_v: f64,
    t: f64,
) -> [f64; 3] {
    let (x1, x2) = (actuators.chi1_per_v_m, actuators.chi2_per_v_m);
    let iso = 3.0 * (x1 + x2) * amplitude_v / 4.0;
    let dev = 3.0 * (x2 - x1) * amplitude_v / 8.0;
    [
        iso + dev * t.cos(),
        iso - dev * t.cos(),
        dev * 2.0 * t.sin() / alpha,
    ]
}

/// The cardioid voltages of eq:cardioids at phase t (before any ramp or clamp).
#[inline]
pub fn cardioid_volts(amplitude_v: f64, t: f64) -> [f64; 3] {
    const SHIFT: f64 = 2.0 * std::f64::consts::PI / 3.0;
    let v = |x: f64| 0.5 * amplitude_v * (1.0 + x.cos());
    [v(t), v(t - SHIFT), v(t + SHIFT)]
}
