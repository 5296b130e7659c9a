//! Shell and actuator parameters (paper eq:Dmatrix, eq:barkv) with validation.

use std::f64::consts::PI;

/// Mass density the paper prints for its copper disk, kg/m³ (section 5a: δ ≃ 9690);
/// `config/paper.toml` keeps it.
pub const COPPER_DENSITY_KG_PER_M3: f64 = 9690.0;

/// Density of copper, kg/m³: the default of `[shell] density_kg_per_m3` (the paper's 9690
/// is about 8 % above any copper).
pub const DEFAULT_DENSITY_KG_PER_M3: f64 = 8960.0;

/// An invalid model parameter: names the parameter, its value and the violated condition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter outside its admissible range (or not finite).
    #[error("model parameter {name} = {value}: {condition}")]
    InvalidParameter {
        /// Parameter name as in the config (`nu`, `beta`, ...).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The condition it violates.
        condition: &'static str,
    },
    /// The non-orthotropic entries d13, d23 make the stiffness matrix of eq:Dmatrix not
    /// positive definite.
    #[error(
        "model parameter {name} = {value}: the stiffness D/D = [[1, nu, d13], [nu, beta, d23], \
         [d13, d23, alpha(1-nu)/2]] must be positive definite: (beta d13² - 2 nu d13 d23 + \
         d23²)/(beta - nu²) = {coupling} must be below alpha(1 - nu)/2 = {shear}"
    )]
    NotPositiveDefinite {
        /// `d13` or `d23`: the entry named (d23 unless d13 alone already fails).
        name: &'static str,
        /// Its value.
        value: f64,
        /// (β d13² − 2ν d13 d23 + d23²)/(β − ν²).
        coupling: f64,
        /// α(1 − ν)/2.
        shear: f64,
    },
    /// An input curvature or voltage that is not finite.
    #[error("non-finite input {name} = {value}")]
    NonFiniteInput {
        /// What the input was.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    condition: &'static str,
) -> Result<(), ModelError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(ModelError::InvalidParameter {
            name,
            value,
            condition,
        })
    }
}

/// The dimensionless material parameters of eq:Dmatrix: enough for the cone geometry and
/// every equilibrium (the energy per unit `2D`).
///
/// The stiffness matrix is D·D̂ with, in Voigt form (k11, k22, 2k12),
///
/// ```text
/// D̂ = [[1,   ν,   d13],
///      [ν,   β,   d23],
///      [d13, d23, α(1−ν)/2]]
/// ```
///
/// `d13 = d23 = 0` is the paper's orthotropic shell; non-zero values (the paper's
/// "non-vanishing D13, D23 terms") are solved exactly by the rotated cone frame of
/// [`super::frame`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Poisson ratio ν (requires ν² < β).
    pub nu: f64,
    /// Ratio of Young moduli β = E₂/E₁ (0 < β ≤ 1).
    pub beta: f64,
    /// Dimensionless shear stiffness α (> 0; 1 for an isotropic material).
    pub alpha: f64,
    /// D13/D: bending–twist coupling of k11 with 2k12 (0 for the paper's orthotropic shell).
    pub d13: f64,
    /// D23/D: bending–twist coupling of k22 with 2k12.
    pub d23: f64,
}

impl Material {
    /// Validates the conditions of eq:Dmatrix (positive-definite stiffness), all finite; an
    /// orthotropic material (d13 = d23 = 0).
    pub fn new(nu: f64, beta: f64, alpha: f64) -> Result<Self, ModelError> {
        check(
            "beta",
            beta,
            0.0 < beta && beta <= 1.0,
            "must satisfy 0 < beta <= 1 (eq:Dmatrix)",
        )?;
        check(
            "nu",
            nu,
            nu * nu < beta,
            "must satisfy nu^2 < beta (eq:Dmatrix)",
        )?;
        check("alpha", alpha, alpha > 0.0, "must be > 0 (eq:Dmatrix)")?;
        Ok(Self {
            nu,
            beta,
            alpha,
            d13: 0.0,
            d23: 0.0,
        })
    }

    /// A material with the non-orthotropic entries d13 = D13/D and d23 = D23/D, validated so
    /// that D̂ stays positive definite (its orthotropic block is, so the condition is that the
    /// Schur complement of the shear entry is positive).
    pub fn with_coupling(
        nu: f64,
        beta: f64,
        alpha: f64,
        d13: f64,
        d23: f64,
    ) -> Result<Self, ModelError> {
        let base = Self::new(nu, beta, alpha)?;
        check("d13", d13, true, "must be finite")?;
        check("d23", d23, true, "must be finite")?;
        let shear = alpha * (1.0 - nu) / 2.0;
        let coupling = |d13: f64, d23: f64| {
            (beta * d13 * d13 - 2.0 * nu * d13 * d23 + d23 * d23) / (beta - nu * nu)
        };
        let c = coupling(d13, d23);
        if !(c.is_finite() && c < shear) {
            let (name, value) = if coupling(d13, 0.0) >= shear {
                ("d13", d13)
            } else {
                ("d23", d23)
            };
            return Err(ModelError::NotPositiveDefinite {
                name,
                value,
                coupling: c,
                shear,
            });
        }
        let m = Self { d13, d23, ..base };
        // Positive definite but singular to rounding (the frame cannot be built): refuse it
        // here rather than solve a different shell later.
        if !m.is_orthotropic() && super::frame::Frame::new(&m).is_none() {
            return Err(ModelError::NotPositiveDefinite {
                name: if d23 == 0.0 { "d13" } else { "d23" },
                value: if d23 == 0.0 { d13 } else { d23 },
                coupling: c,
                shear,
            });
        }
        Ok(m)
    }

    /// Whether d13 = d23 = 0 (the paper's orthotropic form, solved in closed form on the
    /// paper's cone coordinates).
    pub fn is_orthotropic(&self) -> bool {
        self.d13 == 0.0 && self.d23 == 0.0
    }

    /// D̂ = D/D in Voigt form (rows of the symmetric matrix).
    pub fn stiffness_matrix(&self) -> [[f64; 3]; 3] {
        let g = self.alpha * (1.0 - self.nu) / 2.0;
        [
            [1.0, self.nu, self.d13],
            [self.nu, self.beta, self.d23],
            [self.d13, self.d23, g],
        ]
    }

    /// The same material with d13 = d23 = 0.
    pub fn orthotropic_part(&self) -> Self {
        Self {
            d13: 0.0,
            d23: 0.0,
            ..*self
        }
    }
}

/// The shell of the paper: material, bending stiffness, geometry and plastic curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShellParams {
    /// Dimensionless material parameters.
    pub material: Material,
    /// Bending stiffness D of eq:Dmatrix, N·m³ (includes the disk area: D = S·E₁h³/(12(1−ν²))).
    pub bending_stiffness_nm3: f64,
    /// Disk radius L, m.
    pub radius_m: f64,
    /// Disk thickness h, m.
    pub thickness_m: f64,
    /// Isotropic plastic curvature k̄P, 1/m (any sign: negative bends the other way).
    pub plastic_curvature_per_m: f64,
    /// Mass density ρ, kg/m³ (for the `dynamic` fidelity's inertia; default
    /// [`DEFAULT_DENSITY_KG_PER_M3`]).
    pub density_kg_per_m3: f64,
}

impl ShellParams {
    /// Validates every parameter; the error names the first bad one.
    pub fn new(
        material: Material,
        bending_stiffness_nm3: f64,
        radius_m: f64,
        thickness_m: f64,
        plastic_curvature_per_m: f64,
    ) -> Result<Self, ModelError> {
        check(
            "bending_stiffness_nm3",
            bending_stiffness_nm3,
            bending_stiffness_nm3 > 0.0,
            "must be > 0 (eq:Dmatrix)",
        )?;
        check("radius_m", radius_m, radius_m > 0.0, "must be > 0")?;
        check("thickness_m", thickness_m, thickness_m > 0.0, "must be > 0")?;
        check(
            "plastic_curvature_per_m",
            plastic_curvature_per_m,
            true,
            "must be finite",
        )?;
        Ok(Self {
            material,
            bending_stiffness_nm3,
            radius_m,
            thickness_m,
            plastic_curvature_per_m,
            density_kg_per_m3: DEFAULT_DENSITY_KG_PER_M3,
        })
    }

    /// The same shell with mass density `density_kg_per_m3` (finite, > 0).
    pub fn with_density(self, density_kg_per_m3: f64) -> Result<Self, ModelError> {
        check(
            "density_kg_per_m3",
            density_kg_per_m3,
            density_kg_per_m3 > 0.0,
            "must be > 0",
        )?;
        Ok(Self {
            density_kg_per_m3,
            ..self
        })
    }

    /// The paper's prototype with MFCs (section 5b, SPEC §8), as `config/paper.toml`:
    /// D = 0.0183 N·m³, β = 1, ν = 0.329, α = 1.08 (identified), L = 122.5 mm, h = 0.3 mm,
    /// k̄P = 3.28 1/m, and the density the paper prints, 9690 kg/m³.
    pub fn paper() -> Self {
        Self::new(
            Material::new(0.329, 1.0, 1.08).expect("valid"),
            0.0183,
            0.1225,
            0.0003,
            3.28,
        )
        .and_then(|s| s.with_density(COPPER_DENSITY_KG_PER_M3))
        .expect("valid")
    }

    /// Critical inelastic curvature of the extensible model, eq:bifextensible:
    /// k̄* = 8 h / ((1+ν)^{3/2} L²). The inextensible model needs |k̄P| ≳ 2 k̄*.
    pub fn extensible_critical_curvature_per_m(&self) -> f64 {
        8.0 * self.thickness_m / ((1.0 + self.material.nu).powf(1.5) * self.radius_m.powi(2))
    }

    /// A warning when |k̄P| < 2·k̄* (eq:bifextensible): the inextensible model is then out of
    /// its range of validity.
    pub fn validity_warning(&self) -> Option<String> {
        let k_star = self.extensible_critical_curvature_per_m();
        (self.plastic_curvature_per_m.abs() < 2.0 * k_star).then(|| {
            format!(
                "plastic curvature |{}| 1/m < 2 k* = {:.4} 1/m (eq:bifextensible): the inextensible \
                 uniform-curvature model is out of its range",
                self.plastic_curvature_per_m,
                2.0 * k_star
            )
        })
    }
}

/// MFC actuators (eq:barkv): couplings χ₁ (along the fibres), χ₂ (across) and the three
/// directions φᵢ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorParams {
    /// Curvature per volt along the actuator axis, 1/(V·m).
    pub chi1_per_v_m: f64,
    /// Curvature per volt across the actuator axis, 1/(V·m).
    pub chi2_per_v_m: f64,
    /// Directions φ₁, φ₂, φ₃ of the three actuator pairs, rad.
    pub directions_rad: [f64; 3],
}

impl ActuatorParams {
    /// Validates (finite values; χ₁ ≠ χ₂ so that the actuation is not purely isotropic).
    pub fn new(
        chi1_per_v_m: f64,
        chi2_per_v_m: f64,
        directions_rad: [f64; 3],
    ) -> Result<Self, ModelError> {
        check("chi1_per_v_m", chi1_per_v_m, true, "must be finite")?;
        check(
            "chi2_per_v_m",
            chi2_per_v_m,
            chi2_per_v_m != chi1_per_v_m,
            "must differ from chi1_per_v_m (otherwise the actuation cannot rotate the curvature)",
        )?;
        for d in directions_rad {
            check("directions_rad", d, true, "must be finite")?;
        }
        Ok(Self {
            chi1_per_v_m,
            chi2_per_v_m,
            directions_rad,
        })
    }

    /// The paper's MFC 8514P1 pairs: χ₁ = −2.46e−4, χ₂ = 1.07e−4 1/(V·m), φ = π/2, −π/6, π/6.
    pub fn paper() -> Self {
        Self::new(-2.46e-4, 1.07e-4, [PI / 2.0, -PI / 6.0, PI / 6.0]).expect("valid")
    }
}
