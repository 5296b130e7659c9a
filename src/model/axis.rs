//! The cone relation θ ↔ axis φ of a shell (eq:phitheta): what a sensor that sees the axis
//! measures, and what the servo commands, in the model's own angle.

use std::f64::consts::PI;

use crate::model::{Cone, ShellParams};

/// The cone relation θ ↔ axis φ of a shell (eq:phitheta), the same on both nappes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisMap {
    cone: Cone,
    quarter_root_beta: f64,
}

impl AxisMap {
    /// For a cone (the nappe, the sign of k̄P, does not change the axis).
    pub fn new(cone: Cone, _plastic_curvature_per_m: f64) -> Self {
        Self {
            cone,
            quarter_root_beta: cone.material.beta.sqrt().sqrt(),
        }
    }

    /// For a shell.
    pub fn of_shell(shell: &ShellParams) -> Self {
        Self::new(Cone::new(shell.material), shell.plastic_curvature_per_m)
    }

    /// The axis φ ∈ (−π/2, π/2] of the cylinder at cone angle θ (for β = 1: (π − θ)/2 mod π).
    #[inline]
    pub fn phi_of_theta(&self, theta: f64) -> f64 {
        self.cone.cylinder(1.0, theta).1
    }

    /// A cone angle θ whose axis is φ (the inverse of [`phi_of_theta`](Self::phi_of_theta)
    /// modulo 2π): `θ = π − 2·atan2(β^¼ sin φ, cos φ)`.
    #[inline]
    pub fn theta_of_phi(&self, phi: f64) -> f64 {
        let (s, c) = phi.sin_cos();
        PI - 2.0 * (self.quarter_root_beta * s).atan2(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_map_round_trips_for_any_beta() {
        for beta in [1.0, 0.7, 0.3] {
            let m = crate::model::Material::new(0.2, beta, 1.08).unwrap();
            let a = AxisMap::new(Cone::new(m), 1.0);
            for i in 0..200 {
                let phi = -1.5 + 0.015 * i as f64;
                let back = a.phi_of_theta(a.theta_of_phi(phi));
                let d = (back - phi + 0.5 * PI).rem_euclid(PI) - 0.5 * PI;
                assert!(d.abs() < 1e-12, "β {beta} φ {phi}: {back}");
            }
        }
    }
}
