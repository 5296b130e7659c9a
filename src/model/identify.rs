//! Parameters from bench measurements (paper section 5a–b, Table 1 and the Appendix): pure
//! inversions of the model's relations.
//!
//! - [`curvature_from_displacement`]: the curvature k of a cylindrical configuration from the
//!   displacement w of its peripheral point, inverting eq:wkrel `w = (1 − cos kL)/k` exactly
//!   (not its small-curvature form `w ≈ kL²/2`);
//! - [`plastic_curvature_square_symmetric`]: k̄P = mean(k⁽ᵃ⁾, k⁽ᵇ⁾)/(1+ν) (section 3c: for
//!   β = 1, α > 1 and an isotropic k̄ the stable configurations have k = k̄(1+ν));
//! - [`alpha_from_critical_mass`]: the shear-stiffness ratio α from the critical mass of the
//!   hanging-mass test, inverting the lower critical force f_c1 of eq:stabmarginforf in
//!   closed form.
//!
//! # The hanging-mass test (Appendix), as read here
//!
//! The shell is clamped at its centre in configuration (a); two identical masses m hang at
//! the two opposite peripheral points on the curved direction (the ends of the x₁ diameter,
//! point A and its opposite). Each mass pulls with `f = m·g` (g = [`STANDARD_GRAVITY_M_PER_S2`])
//! against the displacement w of its point, so the load potential is `+2 f w`: the factor 2
//! of eq:Utot's `L_f = −2 f L² κm (1+cos θ)/(2√(1+ν))` is the *two* masses, and
//! `L²κm(1+cos θ)/(2√(1+ν)) = kL²/2 · cos²(ψ−φ)` (β = 1) is the small-curvature w of one
//! loaded point. The printed minus sign means the masses flatten the curved direction: the
//! loaded configuration loses stability at f_c1 and the shell switches to (b), where the
//! loaded points lie on a straight generator. (eq:Utot labels the loaded configuration
//! θ = 0; with this crate's eq:phitheta, φ = (π − θ)/2 for β = 1, configuration (a) is θ = π.
//! The result does not depend on the label.)
//!
//! Minimising `E_t = D‖κ − κ̄‖² + 2 f w` over κm and testing the θθ entry of the Hessian at
//! the loaded equilibrium gives, for β = 1, exactly eq:stabmarginforf:
//!
//! ```text
//! f_c1 = F · (α−1)(√β−ν) / (α(√β−ν) + ν),   f_c2 = F = D κ̄m √(1+ν) / L²,
//! κ̄m = √(1+ν/√β) · k̄P (1+√β)/2                       (eq:ccoorho, isotropic k̄P)
//! ```
//!
//! (f_c2 is the force that flattens the loaded direction, κm = 0.) With r = f/F ∈ [0, 1),
//! f_c1 is a Möbius map of α and inverts to
//!
//! ```text
//! α = (A + ν r) / (A (1 − r)),   A = √β − ν.
//! ```
//!
//! For β ≠ 1 the printed formula is used as it stands (the paper's prototype has β = 1).
//!
//! Against the paper: 32 g without MFC (D = 0.0148, ν = 0.33, k̄P = 4.2) gives α = 1.090 and
//! 28 g with MFC (D = 0.0183, ν = 0.329, k̄P = 3.28) gives α = 1.081, both within the
//! paper's 1.08 ± 0.02 (and ±5 g moves α by ±0.015, the paper's ±0.02). The other readings
//! do not reproduce it: f = 2mg (both masses' weight as "f") gives 1.19 and 1.18; f = mg/2
//! (one mass split over two points) gives 1.044 and 1.040.
//!
//! eq:alphaid, `α ≃ 1 + f_c1 L² √β (1−ν) / (k̄m Y t³ (√β − ν))`, is the linearisation of the
//! inversion about α = 1 but disagrees with it as printed: (i) it is not dimensionless with Y
//! a Young modulus and t a thickness (f L²/(κ Y t³) is an area; D of eq:Dmatrix carries the
//! disk area S); (ii) the exact linearisation is `α ≃ 1 + r √β/(√β − ν)` with
//! `r = f L²/(D κ̄m √(1+ν))`, i.e. its factor "Y t³/(1−ν)" stands where D √(1+ν) (κ̄m/k̄m)
//! should be. The correct linearisation gives 1.085 and 1.077 for the two rows: close to the
//! exact values because α − 1 is small. [`alpha_linearised`] evaluates it.

use super::params::ModelError;

/// Standard gravity, m/s² (the weight of a hanging mass is m·g).
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// x = kL at the maximum of `w(k) L⁻¹ = (1 − cos x)/x`: the root of `x sin x = 1 − cos x`
/// in (0, π) (≈ 2.3311).
pub fn max_displacement_kl() -> f64 {
    // h(x) = x sin x − (1 − cos x) is > 0 on (0, x*) and < 0 on (x*, π): bisect.
    let h = |x: f64| x * x.sin() - (1.0 - x.cos());
    let (mut lo, mut hi) = (2.0f64, 3.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if h(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
        if hi - lo <= f64::EPSILON * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The largest peripheral displacement a disk of radius `radius_m` bent into a cylinder can
/// have: `w_max = (1 − cos x*)/x* · L ≈ 0.7246 L` (eq:wkrel at its maximum over k).
pub fn max_peripheral_displacement_m(radius_m: f64) -> f64 {
    let x = max_displacement_kl();
    (1.0 - x.cos()) / x * radius_m
}

/// An identification input outside the model's range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// A displacement that no cylinder of that radius can have (|w| ≥ w_max) or not finite.
    #[error(
        "displacement {w_m} m: must be finite with |w| < {w_max_m} m, the largest peripheral \
         displacement of a disk of radius {radius_m} m (eq:wkrel: w_max ≈ 0.7246 L)"
    )]
    DisplacementOutOfRange {
        /// The measured displacement, m.
        w_m: f64,
        /// The largest possible one, m.
        w_max_m: f64,
        /// The disk radius, m.
        radius_m: f64,
    },
    /// A negative or non-finite mass.
    #[error("mass {mass_kg} kg: must be finite and >= 0")]
    InvalidMass {
        /// The mass, kg.
        mass_kg: f64,
    },
    /// A mass whose weight reaches the flattening force f_c2: no α > 0 explains it.
    #[error(
        "mass {mass_kg} kg: its weight {force_n} N reaches the flattening force f_c2 = {fc2_n} N \
         (eq:stabmarginforf); f_c1 < f_c2 for every alpha"
    )]
    MassTooLarge {
        /// The mass, kg.
        mass_kg: f64,
        /// Its weight m·g, N.
        force_n: f64,
        /// f_c2, N.
        fc2_n: f64,
    },
    /// A model parameter outside its range (names the parameter).
    #[error(transparent)]
    Parameter(#[from] ModelError),
}

fn check_positive(name: &'static str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::InvalidParameter {
            name,
            value,
            condition: "must be > 0",
        })
    }
}

/// eq:wkrel: w(k) = (1 − cos kL)/k, written `2 sin²(kL/2)/k` (exact as k → 0, odd in k).
pub fn displacement_of_curvature_m(k_per_m: f64, radius_m: f64) -> f64 {
    super::geometry::peripheral_displacement_m(k_per_m, 0.0, radius_m, 0.0)
}

/// The curvature k of a cylinder whose peripheral point on the curved direction is displaced
/// by `w_m` (eq:wkrel inverted exactly).
///
/// w(k) increases from 0 at k = 0 to its maximum w_max ≈ 0.7246 L at kL = x* ≈ 2.3311 and
/// then decreases: every w ∈ (0, w_max) has two roots. This returns the smaller one, the
/// physical branch kL < x* (the other has the disk's edge curling past the vertical). The
/// root is bracketed in (0, x*/L] and found by safeguarded Newton (bisection fallback) to
/// machine precision. w is odd in k: a negative w gives the negative k. Errors when w is
/// not finite or |w| ≥ w_max.
pub fn curvature_from_displacement(w_m: f64, radius_m: f64) -> Result<f64, IdentifyError> {
    check_positive("radius_m", radius_m)?;
    let x_star = max_displacement_kl();
    let w_max_m = max_peripheral_displacement_m(radius_m);
    if !(w_m.is_finite() && w_m.abs() < w_max_m) {
        return Err(IdentifyError::DisplacementOutOfRange {
            w_m,
            w_max_m,
            radius_m,
        });
    }
    if w_m == 0.0 {
        return Ok(0.0);
    }
    // Dimensionless: y = |w|/L = (1 − cos x)/x, x ∈ (0, x*].
    let y = w_m.abs() / radius_m;
    let f = |x: f64| {
        let h = 0.5 * x;
        // (1 − cos x)/x = 2 sin²(x/2)/x = sin(h) · sin(h)/h
        h.sin() * (h.sin() / h) - y
    };
    let df = |x: f64| (x * x.sin() - (1.0 - x.cos())) / (x * x);
    let (mut lo, mut hi) = (0.0f64, x_star);
    let mut x = (2.0 * y).min(0.5 * x_star); // small-curvature guess, kL ≈ 2w/L
    for _ in 0..200 {
        let fx = f(x);
        if fx == 0.0 {
            break;
        }
        if fx < 0.0 {
            lo = x
        } else {
            hi = x
        }
        let d = df(x);
        let mut next = x - fx / d;
        if !(d > 0.0 && next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - x).abs() <= 4.0 * f64::EPSILON * x {
            x = next;
            break;
        }
        x = next;
    }
    Ok(w_m.signum() * x / radius_m)
}

/// k̄P of a square-symmetric shell (β = 1, α > 1) with isotropic inelastic curvature from the
/// curvatures of its two stable configurations: k̄P = mean(k⁽ᵃ⁾, k⁽ᵇ⁾)/(1+ν) (section 3c).
pub fn plastic_curvature_square_symmetric(k_a_per_m: f64, k_b_per_m: f64, nu: f64) -> f64 {
    0.5 * (k_a_per_m + k_b_per_m) / (1.0 + nu)
}

/// The curvature identification of Table 1's first columns.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurvatureIdentification {
    /// k⁽ᵃ⁾, 1/m.
    pub k_a_per_m: f64,
    /// k⁽ᵇ⁾, 1/m.
    pub k_b_per_m: f64,
    /// k̄P = mean(k)/(1+ν), 1/m.
    pub plastic_curvature_per_m: f64,
}

/// Which measurement was out of range in [`identify_curvature`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Configuration {
    /// Configuration (a), φ = 0.
    A,
    /// Configuration (b), φ = π/2.
    B,
}

/// k⁽ᵃ⁾, k⁽ᵇ⁾ and k̄P from the peripheral displacements of the two stable configurations.
/// A displacement error says which configuration it came from.
pub fn identify_curvature(
    w_a_m: f64,
    w_b_m: f64,
    radius_m: f64,
    nu: f64,
) -> Result<CurvatureIdentification, (Option<Configuration>, IdentifyError)> {
    if !(nu.is_finite() && -1.0 < nu && nu < 1.0) {
        return Err((
            None,
            ModelError::InvalidParameter {
                name: "nu",
                value: nu,
                condition: "must satisfy -1 < nu < 1",
            }
            .into(),
        ));
    }
    let k_a =
        curvature_from_displacement(w_a_m, radius_m).map_err(|e| (tag(&e, Configuration::A), e))?;
    let k_b =
        curvature_from_displacement(w_b_m, radius_m).map_err(|e| (tag(&e, Configuration::B), e))?;
    Ok(CurvatureIdentification {
        k_a_per_m: k_a,
        k_b_per_m: k_b,
        plastic_curvature_per_m: plastic_curvature_square_symmetric(k_a, k_b, nu),
    })
}

fn tag(e: &IdentifyError, c: Configuration) -> Option<Configuration> {
    matches!(e, IdentifyError::DisplacementOutOfRange { .. }).then_some(c)
}

/// The shell quantities the hanging-mass test depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassTestShell {
    /// D, N·m³ (includes the disk area, eq:Dmatrix).
    pub bending_stiffness_nm3: f64,
    /// ν.
    pub nu: f64,
    /// β.
    pub beta: f64,
    /// Isotropic k̄P, 1/m.
    pub plastic_curvature_per_m: f64,
    /// L, m.
    pub radius_m: f64,
}

impl MassTestShell {
    /// Validates (D > 0, L > 0, 0 < β ≤ 1, ν² < β, k̄P ≠ 0 finite); the error names the
    /// parameter.
    pub fn validate(&self) -> Result<(), ModelError> {
        check_positive("bending_stiffness_nm3", self.bending_stiffness_nm3)?;
        check_positive("radius_m", self.radius_m)?;
        super::params::Material::new(self.nu, self.beta, 1.0)?;
        let k = self.plastic_curvature_per_m;
        if !(k.is_finite() && k != 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "plastic_curvature_per_m",
                value: k,
                condition: "must be finite and non-zero (a flat shell has no critical mass)",
            });
        }
        Ok(())
    }

    /// κ̄m of the isotropic k̄P (eq:ccoorho): √(1+ν/√β) · k̄P (1+√β)/2.
    pub fn kappa_bar_m(&self) -> f64 {
        let sb = self.beta.sqrt();
        (1.0 + self.nu / sb).sqrt() * self.plastic_curvature_per_m * (1.0 + sb) / 2.0
    }

    /// f_c2 = D |κ̄m| √(1+ν)/L² (eq:stabmarginforf), N: the force per mass that flattens the
    /// loaded direction.
    pub fn flattening_force_n(&self) -> f64 {
        self.bending_stiffness_nm3 * self.kappa_bar_m().abs() * (1.0 + self.nu).sqrt()
            / self.radius_m.powi(2)
    }

    /// f_c1(α) of eq:stabmarginforf, N per mass (the forward map, for checks and round trips).
    pub fn critical_force_n(&self, alpha: f64) -> f64 {
        let a = self.beta.sqrt() - self.nu;
        self.flattening_force_n() * (alpha - 1.0) * a / (alpha * a + self.nu)
    }

    /// The critical mass m_c = f_c1(α)/g, kg.
    pub fn critical_mass_kg(&self, alpha: f64) -> f64 {
        self.critical_force_n(alpha) / STANDARD_GRAVITY_M_PER_S2
    }
}

/// α from the critical mass `mass_kg` of each of the two hanging masses (f = m·g per mass;
/// see the module doc): the exact inverse of f_c1 in eq:stabmarginforf,
/// α = (A + ν r)/(A(1 − r)), A = √β − ν, r = f/f_c2. A zero mass gives α = 1 (isotropic).
pub fn alpha_from_critical_mass(shell: &MassTestShell, mass_kg: f64) -> Result<f64, IdentifyError> {
    shell.validate()?;
    if !(mass_kg.is_finite() && mass_kg >= 0.0) {
        return Err(IdentifyError::InvalidMass { mass_kg });
    }
    let force_n = mass_kg * STANDARD_GRAVITY_M_PER_S2;
    let fc2_n = shell.flattening_force_n();
    let r = force_n / fc2_n;
    if r >= 1.0 {
        return Err(IdentifyError::MassTooLarge {
            mass_kg,
            force_n,
            fc2_n,
        });
    }
    let a = shell.beta.sqrt() - shell.nu;
    Ok((a + shell.nu * r) / (a * (1.0 - r)))
}

/// The linearisation of [`alpha_from_critical_mass`] about α = 1, α ≃ 1 + r √β/(√β − ν)
/// with r = f/f_c2: what eq:alphaid should read (see the module doc).
pub fn alpha_linearised(shell: &MassTestShell, mass_kg: f64) -> Result<f64, IdentifyError> {
    shell.validate()?;
    if !(mass_kg.is_finite() && mass_kg >= 0.0) {
        return Err(IdentifyError::InvalidMass { mass_kg });
    }
    let r = mass_kg * STANDARD_GRAVITY_M_PER_S2 / shell.flattening_force_n();
    let sb = shell.beta.sqrt();
    Ok(1.0 + r * sb / (sb - shell.nu))
}

/// α with its interval for a mass uncertainty ±`mass_uncertainty_kg` (α is increasing in
/// the mass; the lower mass is floored at 0).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AlphaIdentification {
    /// α at the nominal mass.
    pub alpha: f64,
    /// α at m − δm.
    pub alpha_min: f64,
    /// α at m + δm.
    pub alpha_max: f64,
}

/// [`alpha_from_critical_mass`] at m and m ± δm.
pub fn alpha_with_uncertainty(
    shell: &MassTestShell,
    mass_kg: f64,
    mass_uncertainty_kg: f64,
) -> Result<AlphaIdentification, IdentifyError> {
    if !(mass_uncertainty_kg.is_finite() && mass_uncertainty_kg >= 0.0) {
        return Err(IdentifyError::InvalidMass {
            mass_kg: mass_uncertainty_kg,
        });
    }
    let alpha = alpha_from_critical_mass(shell, mass_kg)?;
    Ok(AlphaIdentification {
        alpha,
        alpha_min: alpha_from_critical_mass(shell, (mass_kg - mass_uncertainty_kg).max(0.0))?,
        alpha_max: alpha_from_critical_mass(shell, mass_kg + mass_uncertainty_kg)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maximum_of_wkrel() {
        let x = max_displacement_kl();
        assert!((x - 2.3311).abs() < 1e-4, "{x}");
        assert!((max_peripheral_displacement_m(1.0) - 0.7246).abs() < 1e-4);
    }

    #[test]
    fn inversion_is_exact_on_the_physical_branch() {
        let l = 0.1225;
        for kl in [1e-9, 1e-3, 0.1, 0.5, 1.0, 2.0, 2.33] {
            let k = kl / l;
            let w = displacement_of_curvature_m(k, l);
            let back = curvature_from_displacement(w, l).unwrap();
            assert!((back - k).abs() <= 1e-9 * k, "kl={kl}: {back} vs {k}");
            let neg = curvature_from_displacement(-w, l).unwrap();
            assert_eq!(neg, -back);
        }
    }
}
