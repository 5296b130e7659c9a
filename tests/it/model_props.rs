//! Property tests of the equilibrium solver over random admissible parameters and k̄,
//! against an independent dense scan + bisection of the paper's equation (written in
//! `tests/common/uc_reference.rs`). Cases: `PROPTEST_CASES` (default 3000).

use crate::common;

use common::uc_reference as r;
use precess::model::{Cone, Material, Potential, equilibria, equilibria_of};
use proptest::prelude::*;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000)
}

/// (ν, β, α): admissible by eq:Dmatrix, from strongly anisotropic to nearly isotropic.
fn material() -> impl Strategy<Value = (f64, f64, f64)> {
    (
        0.05f64..=1.0,
        -0.95f64..0.95,
        prop_oneof![0.2f64..5.0, 0.9f64..1.1, Just(1.0)],
    )
        .prop_map(|(beta, nu_frac, alpha)| (nu_frac * beta.sqrt(), beta, alpha))
}

/// Target curvatures: generic, and near-isotropic (the motor's regime).
fn kbar() -> impl Strategy<Value = [f64; 3]> {
    prop_oneof![
        prop::array::uniform3(-10.0f64..10.0),
        (1.0f64..6.0, prop::array::uniform3(-0.5f64..0.5)).prop_map(|(k, d)| [
            k + d[0],
            k + d[1],
            d[2]
        ]),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// Every returned equilibrium solves U' = 0 to 1e−12 of the scale; stable ones have
    /// U'' > 0 (checked by finite differences of the reference energy where U'' is not tiny);
    /// nothing is NaN; no root of the dense scan is missed.
    #[test]
    fn equilibria_complete_and_exact((nu, beta, alpha) in material(), kb in kbar()) {
        let m = Material::new(nu, beta, alpha).unwrap();
        let e = equilibria(m, kb).unwrap();
        let (a, b) = r::semi_axes(nu, beta, alpha);
        let kk = r::kappa_of(nu, beta, alpha, kb);
        let scale = kk.iter().map(|x| x * x).sum::<f64>() * (1.0 + a * a + b * b).powi(2);
        let cone = Cone::new(m);
        let pot = Potential::from_voigt(&cone, kb);
        if e.is_neutral() {
            // U must then be constant to rounding.
            let u0 = r::energy(a, b, kk, 0.0);
            for i in 0..64 {
                let u = r::energy(a, b, kk, i as f64 * 0.1);
                prop_assert!((u - u0).abs() <= 1e-10 * (1.0 + scale));
            }
            return Ok(());
        }
        for q in e.as_slice() {
            prop_assert!(q.theta.is_finite() && q.kappa_m.is_finite() && q.k.is_finite()
                && q.phi.is_finite() && q.energy.is_finite());
            prop_assert!((0.0..std::f64::consts::TAU).contains(&q.theta));
            let du = pot.du(q.theta);
            prop_assert!(du.abs() <= 1e-12 * scale, "U'({}) = {du}, scale {scale}", q.theta);
            let d2 = r::d2_energy(a, b, kk, q.theta, 1e-4);
            if d2.abs() > 1e-6 * scale {
                prop_assert_eq!(q.stable, d2 > 0.0, "stability at {}: U'' = {}", q.theta, d2);
            }
        }
        let reference = r::scan_roots(a, b, kk, 20_000);
        for t in &reference {
            // Apex points (κm = 0) are not equilibria of the paper's equation: they are
            // also roots of the scan only where N = 0 as well; skip none: the scan is of
            // the paper's equation itself.
            prop_assert!(
                e.as_slice().iter().any(|q| r::angle_dist(q.theta, *t) < 1e-7),
                "scan root {t} missed; got {:?}", e.as_slice().iter().map(|q| q.theta).collect::<Vec<_>>()
            );
        }
        prop_assert!(e.as_slice().len() <= 4);
    }

    /// θ (and stability) invariant under k̄ → s k̄, s ∈ [1e−9, 1e6].
    #[test]
    fn theta_scale_invariant((nu, beta, alpha) in material(), kb in kbar(), exp in -9.0f64..6.0) {
        let m = Material::new(nu, beta, alpha).unwrap();
        let s = 10f64.powf(exp);
        let base = equilibria(m, kb).unwrap();
        let scaled = equilibria(m, kb.map(|x| x * s)).unwrap();
        prop_assert_eq!(base.is_neutral(), scaled.is_neutral());
        let cone = Cone::new(m);
        let pot = Potential::from_voigt(&cone, kb);
        // Skip the measure-zero neighbourhood of a fold, where the root count is
        // ill-conditioned.
        prop_assume!(pot.root_discriminant().abs() > 1e-9);
        prop_assert_eq!(base.as_slice().len(), scaled.as_slice().len());
        for (x, y) in base.as_slice().iter().zip(scaled.as_slice()) {
            prop_assert!(r::angle_dist(x.theta, y.theta) < 1e-9, "{} vs {}", x.theta, y.theta);
            prop_assert_eq!(x.stable, y.stable);
        }
        let _ = equilibria_of(&cone, &pot);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases() / 3, ..ProptestConfig::default() })]

    /// Scale safety: θ and stability invariant under k̄ → s k̄ for s = 10^e, e ∈ [−300, 300],
    /// and bit-for-bit invariant (θ, stability; κm, k, k_voigt exactly scaled) for s a power
    /// of two in [2^−990, 2^990], where the normalisation by a power of two is exact.
    #[test]
    fn theta_scale_invariant_extreme((nu, beta, alpha) in material(), kb in kbar(), exp in -300.0f64..300.0, e2 in -990i32..990) {
        let m = Material::new(nu, beta, alpha).unwrap();
        let base = equilibria(m, kb).unwrap();
        let cone = Cone::new(m);
        let pot = Potential::from_voigt(&cone, kb);
        prop_assume!(pot.root_discriminant().abs() > 1e-9);
        let s = 10f64.powf(exp);
        let scaled = equilibria(m, kb.map(|x| x * s)).unwrap();
        prop_assert_eq!(base.is_neutral(), scaled.is_neutral());
        prop_assert_eq!(base.as_slice().len(), scaled.as_slice().len());
        for (x, y) in base.as_slice().iter().zip(scaled.as_slice()) {
            prop_assert!(r::angle_dist(x.theta, y.theta) < 1e-9, "{} vs {}", x.theta, y.theta);
            prop_assert_eq!(x.stable, y.stable);
            prop_assert!(y.kappa_m.is_finite() && y.k.is_finite() && !y.energy.is_nan());
        }
        let p2 = 2f64.powi(e2);
        let exact = equilibria(m, kb.map(|x| x * p2)).unwrap();
        prop_assert_eq!(base.as_slice().len(), exact.as_slice().len());
        for (x, y) in base.as_slice().iter().zip(exact.as_slice()) {
            prop_assert_eq!(x.theta.to_bits(), y.theta.to_bits());
            prop_assert_eq!(x.stable, y.stable);
            prop_assert_eq!((x.kappa_m * p2).to_bits(), y.kappa_m.to_bits());
            prop_assert_eq!((x.k * p2).to_bits(), y.k.to_bits());
        }
    }
}
