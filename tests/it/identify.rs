//! Identification from bench measurements: Table 1 of the paper reproduced from its own
//! measurements, the hanging-mass stability threshold checked against the model's energy,
//! round trips and bad input.

use std::f64::consts::PI;

use precess::model::Cone;
use precess::model::geometry::peripheral_displacement_m;
use precess::model::identify::{
    IdentifyError, MassTestShell, STANDARD_GRAVITY_M_PER_S2, alpha_from_critical_mass,
    alpha_linearised, alpha_with_uncertainty, curvature_from_displacement, identify_curvature,
    max_peripheral_displacement_m,
};
use precess::model::{Material, equilibria};

const L: f64 = 0.1225;

fn no_mfc() -> MassTestShell {
    MassTestShell {
        bending_stiffness_nm3: 0.0148,
        nu: 0.33,
        beta: 1.0,
        plastic_curvature_per_m: 4.2,
        radius_m: L,
    }
}

fn with_mfc() -> MassTestShell {
    MassTestShell {
        bending_stiffness_nm3: 0.0183,
        nu: 0.329,
        beta: 1.0,
        plastic_curvature_per_m: 3.28,
        radius_m: L,
    }
}

#[test]
fn table1_curvatures_without_mfc() {
    let id = identify_curvature(0.041, 0.040, L, 0.33).unwrap();
    eprintln!("without MFC: {id:?}");
    assert!((id.k_a_per_m - 5.7).abs() < 0.05, "{id:?}");
    assert!((id.k_b_per_m - 5.5).abs() < 0.05, "{id:?}");
    assert!((id.plastic_curvature_per_m - 4.2).abs() < 0.05, "{id:?}");
}

#[test]
fn table1_curvatures_with_mfc() {
    let id = identify_curvature(0.032, 0.031, L, 0.329).unwrap();
    eprintln!("with MFC: {id:?}");
    assert!((id.k_a_per_m - 4.4).abs() < 0.05, "{id:?}");
    assert!((id.k_b_per_m - 4.2).abs() < 0.05, "{id:?}");
    // Table 1: k̄P = 3.3 ± 0.1 (the CLPT value of eq:CPLTMFC is 3.28).
    assert!((id.plastic_curvature_per_m - 3.3).abs() < 0.1, "{id:?}");
}

#[test]
fn exact_inversion_differs_from_small_curvature_form() {
    // kL²/2 would give 5.46 1/m for 4.1 cm; the exact relation gives ≈ 5.7.
    let k = curvature_from_displacement(0.041, L).unwrap();
    let small = 2.0 * 0.041 / (L * L);
    assert!(k - small > 0.15, "{k} vs {small}");
}

#[test]
fn table1_alpha_from_critical_masses() {
    let a0 = alpha_from_critical_mass(&no_mfc(), 0.032).unwrap();
    let a1 = alpha_from_critical_mass(&with_mfc(), 0.028).unwrap();
    eprintln!(
        "alpha: 32 g -> {a0}, 28 g -> {a1}; linearised {} / {}",
        alpha_linearised(&no_mfc(), 0.032).unwrap(),
        alpha_linearised(&with_mfc(), 0.028).unwrap()
    );
    for a in [a0, a1] {
        assert!((a - 1.08).abs() <= 0.02, "{a}");
    }
    // ±5 g: about the paper's ±0.02.
    let u = alpha_with_uncertainty(&no_mfc(), 0.032, 0.005).unwrap();
    eprintln!("32 ± 5 g: {u:?}");
    assert!(u.alpha_min < u.alpha && u.alpha < u.alpha_max);
    assert!(u.alpha_max - u.alpha < 0.025 && u.alpha - u.alpha_min < 0.025);
}

#[test]
fn alpha_round_trips_through_the_critical_force() {
    for shell in [no_mfc(), with_mfc()] {
        for alpha in [1.0, 1.01, 1.08, 1.5, 3.0] {
            let m = shell.critical_mass_kg(alpha);
            let back = alpha_from_critical_mass(&shell, m).unwrap();
            assert!(
                (back - alpha).abs() < 1e-12 * alpha,
                "{alpha} -> {m} -> {back}"
            );
        }
    }
}

/// Reduced energy of the loaded shell (β = 1), independent of the paper's formula: κm
/// minimised exactly for each θ, E = D‖κ − κ̄‖² + 2 f w with w the small-curvature
/// displacement kL² cos²φ/2 of each loaded point (ψ = 0 and π).
fn loaded_energy(cone: &Cone, d: f64, kbar: f64, f: f64, theta: f64) -> f64 {
    let kb = cone.voigt_to_kappa([kbar, kbar, 0.0]);
    // E(κm) = D[|κm p − κ̄|²] + 2 f κm c, p the unit-κm cone point: quadratic in κm.
    let p = cone.point(1.0, theta);
    let (k1, phi) = cone.cylinder(1.0, theta);
    let c = k1 * L * L * phi.cos().powi(2) / 2.0;
    let pp: f64 = p.iter().map(|x| x * x).sum();
    let pk: f64 = p.iter().zip(kb).map(|(x, y)| x * y).sum();
    let km = (d * pk - f * c) / (d * pp);
    let dist: f64 = p.iter().zip(kb).map(|(x, y)| (km * x - y).powi(2)).sum();
    d * dist + 2.0 * f * km * c
}

#[test]
fn critical_force_matches_the_energy_hessian() {
    for shell in [no_mfc(), with_mfc()] {
        for alpha in [1.02, 1.08, 1.3] {
            let cone = Cone::new(Material::new(shell.nu, 1.0, alpha).unwrap());
            // Configuration (a): φ = 0 is θ = π here.
            let (_, phi) = cone.cylinder(1.0, PI);
            assert!(phi.abs() < 1e-12);
            let fc1 = shell.critical_force_n(alpha);
            let h = 1e-4;
            let curv = |f: f64| {
                let e = |t: f64| {
                    loaded_energy(
                        &cone,
                        shell.bending_stiffness_nm3,
                        shell.plastic_curvature_per_m,
                        f,
                        t,
                    )
                };
                (e(PI + h) - 2.0 * e(PI) + e(PI - h)) / (h * h)
            };
            assert!(curv(0.99 * fc1) > 0.0, "alpha {alpha}: stable below f_c1");
            assert!(curv(1.01 * fc1) < 0.0, "alpha {alpha}: unstable above f_c1");
        }
    }
}

#[test]
fn identified_curvature_predicts_the_measured_displacement() {
    // identify → k̄P, α → the model's stable configurations → their peripheral displacement.
    let id = identify_curvature(0.041, 0.040, L, 0.33).unwrap();
    let alpha = alpha_from_critical_mass(&no_mfc(), 0.032).unwrap();
    let kp = id.plastic_curvature_per_m;
    let eq = equilibria(Material::new(0.33, 1.0, alpha).unwrap(), [kp, kp, 0.0]).unwrap();
    let stable: Vec<_> = eq.as_slice().iter().filter(|e| e.stable).collect();
    assert_eq!(stable.len(), 2);
    for e in stable {
        let w = peripheral_displacement_m(e.k, e.phi, L, e.phi);
        // The model has one k for both (square symmetry): the mean of the two measurements.
        assert!((w - 0.0405).abs() < 5e-4, "w = {w}");
    }
}

#[test]
fn bad_input_is_an_error() {
    let wmax = max_peripheral_displacement_m(L);
    assert!((wmax / L - 0.7246).abs() < 1e-4);
    assert!(matches!(
        curvature_from_displacement(wmax, L),
        Err(IdentifyError::DisplacementOutOfRange { .. })
    ));
    assert!(curvature_from_displacement(f64::NAN, L).is_err());
    assert!(curvature_from_displacement(0.01, -1.0).is_err());
    assert!(matches!(
        alpha_from_critical_mass(&no_mfc(), -0.001),
        Err(IdentifyError::InvalidMass { .. })
    ));
    let heavy = no_mfc().flattening_force_n() / STANDARD_GRAVITY_M_PER_S2;
    assert!(matches!(
        alpha_from_critical_mass(&no_mfc(), heavy),
        Err(IdentifyError::MassTooLarge { .. })
    ));
    let mut s = no_mfc();
    s.nu = 1.2;
    assert!(matches!(
        alpha_from_critical_mass(&s, 0.03),
        Err(IdentifyError::Parameter(_))
    ));
}
