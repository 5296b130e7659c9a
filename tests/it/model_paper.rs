//! The model against the paper's analytic results (SPEC §3 "Checks") and the hard cases
//! (SPEC §3), each its own test. References are written in `tests/common/uc_reference.rs`
//! from the paper's equations, independently of `precess::model`.

use crate::common;

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use common::uc_reference as r;
use precess::model::piezo::{PiezoMap, cardioid_closed_form, cardioid_volts};
use precess::model::threshold::{CardioidActuation, ThresholdOptions, track_cycle};
use precess::model::{
    ActuatorParams, Cone, Equilibria, Material, ShellParams, equilibria, threshold,
};

fn thetas(e: &Equilibria) -> Vec<(f64, bool)> {
    e.as_slice().iter().map(|e| (e.theta, e.stable)).collect()
}

fn assert_angles(got: &[(f64, bool)], want: &[(f64, bool)], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {got:?}, want {want:?}");
    for (w, s) in want {
        assert!(
            got.iter()
                .any(|(g, gs)| r::angle_dist(*g, *w) < tol && gs == s),
            "missing ({w}, stable={s}) in {got:?}"
        );
    }
}

/// Section 3c: α > 1 ⇒ stable θ ∈ {0, π} with k = k̄(1+ν); unstable π/2, 3π/2.
#[test]
fn square_symmetric_alpha_above_one() {
    for (nu, alpha, kbar) in [(0.329, 1.08, 3.28), (0.3, 1.5, 1.0), (0.1, 2.0, 50.0)] {
        let e = equilibria(Material::new(nu, 1.0, alpha).unwrap(), [kbar, kbar, 0.0]).unwrap();
        assert_angles(
            &thetas(&e),
            &[
                (0.0, true),
                (FRAC_PI_2, false),
                (PI, true),
                (1.5 * PI, false),
            ],
            1e-14,
        );
        for eq in e.as_slice().iter().filter(|e| e.stable) {
            let k = kbar * (1.0 + nu);
            assert!((eq.k - k).abs() < 1e-13 * k, "k {} vs {}", eq.k, k);
        }
    }
}

/// Section 3c: α < 1 ⇒ stable θ ∈ {π/2, 3π/2} with k = 2k̄(1+ν)/(1+ν+α−αν).
#[test]
fn square_symmetric_alpha_below_one() {
    for (nu, alpha, kbar) in [(0.329, 0.9, 3.28), (0.3, 0.5, 1.0)] {
        let e = equilibria(Material::new(nu, 1.0, alpha).unwrap(), [kbar, kbar, 0.0]).unwrap();
        assert_angles(
            &thetas(&e),
            &[
                (0.0, false),
                (FRAC_PI_2, true),
                (PI, false),
                (1.5 * PI, true),
            ],
            1e-14,
        );
        let want = 2.0 * kbar * (1.0 + nu) / (1.0 + nu + alpha - alpha * nu);
        for eq in e.as_slice().iter().filter(|e| e.stable) {
            assert!((eq.k - want).abs() < 1e-13 * want);
            // φ = ±π/4 from the material axes.
            assert!((eq.phi.abs() - PI / 4.0).abs() < 1e-14);
        }
    }
}

/// α = 1 exactly: neutral (U constant), k = k̄(1+ν) for every θ.
#[test]
fn alpha_exactly_one_is_neutral() {
    let e = equilibria(Material::new(0.329, 1.0, 1.0).unwrap(), [3.28, 3.28, 0.0]).unwrap();
    match e {
        Equilibria::Neutral { kappa_m, energy } => {
            let cone = Cone::new(Material::new(0.329, 1.0, 1.0).unwrap());
            let (k, _) = cone.cylinder(kappa_m, 1.234);
            assert!((k - 3.28 * 1.329).abs() < 1e-13);
            assert!(energy.is_finite());
        }
        other => panic!("expected neutral, got {other:?}"),
    }
}

/// α = 1 ± 1e−12: not neutral; four equilibria at 0, π/2, π, 3π/2 whose stability follows
/// the sign of α − 1.
#[test]
fn alpha_one_plus_minus_1e_minus_12() {
    for (alpha, stable_at_zero) in [(1.0 + 1e-12, true), (1.0 - 1e-12, false)] {
        let e = equilibria(Material::new(0.329, 1.0, alpha).unwrap(), [3.28, 3.28, 0.0]).unwrap();
        assert!(!e.is_neutral(), "alpha = {alpha}");
        assert_angles(
            &thetas(&e),
            &[
                (0.0, stable_at_zero),
                (FRAC_PI_2, !stable_at_zero),
                (PI, stable_at_zero),
                (1.5 * PI, !stable_at_zero),
            ],
            1e-12,
        );
    }
}

/// ν → √β (a → 0): finite results, roots of the paper's equation, det k = 0.
#[test]
fn nu_close_to_sqrt_beta() {
    for beta in [1.0f64, 0.5] {
        let nu = beta.sqrt() * (1.0 - 1e-9);
        let m = Material::new(nu, beta, 1.1).unwrap();
        let kb = [3.0, 3.3, 0.7];
        let e = equilibria(m, kb).unwrap();
        assert!(!e.as_slice().is_empty());
        let (a, b) = r::semi_axes(nu, beta, 1.1);
        let kk = r::kappa_of(nu, beta, 1.1, kb);
        for eq in e.as_slice() {
            assert!(
                eq.theta.is_finite()
                    && eq.k.is_finite()
                    && eq.phi.is_finite()
                    && eq.energy.is_finite()
            );
            let [k11, k22, g] = eq.k_voigt;
            assert!((k11 * k22 - 0.25 * g * g).abs() < 1e-9 * (k11 * k11 + k22 * k22 + g * g));
            // Multiply the paper's equation by a to keep it finite as a → 0.
            let res = a * r::kmtheta_residual(a, b, kk, eq.theta);
            assert!(res.abs() < 1e-10, "residual {res}");
        }
    }
}

/// k̄ = 0: every θ is the flat shell: neutral, energy 0, no NaN.
#[test]
fn kbar_zero() {
    let e = equilibria(Material::new(0.329, 1.0, 1.08).unwrap(), [0.0, 0.0, 0.0]).unwrap();
    assert_eq!(
        e,
        Equilibria::Neutral {
            energy: 0.0,
            kappa_m: 0.0
        }
    );
}

/// k̄ on the cone: an equilibrium at that very point with U = 0, stable.
#[test]
fn kbar_on_the_cone() {
    let m = Material::new(0.329, 0.8, 1.2).unwrap();
    let cone = Cone::new(m);
    for theta in [0.0, 0.3, FRAC_PI_2, 2.0, PI, 4.0, 1.5 * PI] {
        let kb = cone.voigt_at(3.5, theta);
        let e = equilibria(m, kb).unwrap();
        let hit = e
            .as_slice()
            .iter()
            .find(|q| r::angle_dist(q.theta, theta) < 1e-10)
            .unwrap_or_else(|| panic!("no equilibrium at {theta}: {e:?}"));
        assert!(hit.stable);
        assert!(hit.energy < 1e-24, "U = {}", hit.energy);
        assert!((hit.kappa_m - 3.5).abs() < 1e-12);
    }
}

/// |k̄| from 1e−9 to 1e6: θ and stability invariant.
#[test]
fn scale_invariance() {
    let m = Material::new(0.31, 0.9, 1.07).unwrap();
    let kb = [3.1, 3.4, -0.2];
    let base = thetas(&equilibria(m, kb).unwrap());
    for s in [1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e6] {
        let e = equilibria(m, kb.map(|x| x * s)).unwrap();
        assert_angles(&thetas(&e), &base, 1e-12);
    }
}

/// Negative k̄P (the other nappe): same θ and stability, κm and k change sign.
#[test]
fn negative_plastic_curvature() {
    let m = Material::new(0.329, 1.0, 1.08).unwrap();
    let pos = equilibria(m, [3.28, 3.3, 0.1]).unwrap();
    let neg = equilibria(m, [-3.28, -3.3, -0.1]).unwrap();
    assert_angles(&thetas(&neg), &thetas(&pos), 1e-13);
    for (p, n) in pos.as_slice().iter().zip(neg.as_slice()) {
        assert!((p.kappa_m + n.kappa_m).abs() < 1e-13 && (p.k + n.k).abs() < 1e-13);
    }
}

/// Phase t = π/2 of the cardioid (cos t = 0: where eq:theta2 divides by zero) and roots at
/// θ = π/2 exactly.
#[test]
fn phase_pi_over_two_and_theta_pi_over_two() {
    let shell = ShellParams::paper();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    for v in [0.0, 636.7, 1264.27, 1500.0] {
        let pot = act.potential(v, FRAC_PI_2);
        let e = precess::model::equilibria_of(&act.cone, &pot);
        assert!(
            e.as_slice()
                .iter()
                .all(|q| q.theta.is_finite() && q.energy.is_finite())
        );
        assert!(e.as_slice().len() >= 2);
    }
    // θ = π/2 is a root for any isotropic k̄ (κ̄d = κ̄t = 0).
    let e = equilibria(
        Material::new(0.2, 0.7, 1.3).unwrap(),
        [2.0, 2.0 / 0.7f64.sqrt(), 0.0],
    )
    .unwrap();
    assert!(
        e.as_slice()
            .iter()
            .any(|q| q.theta == FRAC_PI_2 || r::angle_dist(q.theta, FRAC_PI_2) < 1e-15)
    );
}

/// eq:phitheta: k and φ from the rank-one Voigt tensor agree with the paper's formulas for β ≠ 1.
#[test]
fn cylinder_matches_eq_phitheta() {
    let m = Material::new(0.25, 0.6, 1.1).unwrap();
    let cone = Cone::new(m);
    for i in 0..50 {
        let theta = TAU * i as f64 / 50.0 + 0.01;
        let (k, phi) = cone.cylinder(2.0, theta);
        assert!((k - cone.curvature_eq_phitheta(2.0, theta)).abs() < 1e-12);
        let want = ((1.0 / 0.6f64.powf(0.25)) * ((PI - theta) / 2.0).tan()).atan();
        assert!(
            r::angle_dist(2.0 * phi, 2.0 * want) < 1e-12,
            "θ={theta}: φ {phi} vs {want}"
        );
    }
    // β = 1: k = 2κm/√(1+ν) (the figure caption's κm/√(1+ν) misses the factor 2).
    let c1 = Cone::new(Material::new(0.329, 1.0, 1.08).unwrap());
    assert!((c1.cylinder(1.0, 0.4).0 - 2.0 / 1.329f64.sqrt()).abs() < 1e-14);
}

/// The piezo law at the cardioids reproduces the closed form after eq:cardioids.
#[test]
fn piezo_cardioid_closed_form() {
    let shell = ShellParams::paper();
    let act = ActuatorParams::paper();
    let map = PiezoMap::new(&act, &shell.material, 0.0);
    for i in 0..64 {
        let t = TAU * i as f64 / 64.0;
        for v in [1.0, 700.0, 1500.0] {
            let got = map.kbar_voigt(cardioid_volts(v, t));
            let want = cardioid_closed_form(&act, shell.material.alpha, v, t);
            for j in 0..3 {
                assert!((got[j] - want[j]).abs() < 1e-15 * v, "t={t} v={v} j={j}");
            }
        }
    }
}

/// The energy reported equals ½‖κ−κ̄‖² = E_b/(2D) computed from the stiffness matrix of
/// eq:Dmatrix in Voigt form, an independent route.
#[test]
fn energy_matches_bending_energy() {
    let (nu, beta, alpha) = (0.3, 0.8, 1.2);
    let kb = [3.0, 2.5, 0.4];
    let e = equilibria(Material::new(nu, beta, alpha).unwrap(), kb).unwrap();
    for q in e.as_slice() {
        let d = [
            q.k_voigt[0] - kb[0],
            q.k_voigt[1] - kb[1],
            q.k_voigt[2] - kb[2],
        ];
        // E_b/D = ½ dᵀ D̂ d, D̂ = [[1, ν, 0], [ν, β, 0], [0, 0, α(1−ν)/2]]; U = E_b/(2D).
        let quad = d[0] * d[0]
            + 2.0 * nu * d[0] * d[1]
            + beta * d[1] * d[1]
            + alpha * (1.0 - nu) / 2.0 * d[2] * d[2];
        let u = 0.25 * quad;
        assert!(
            (q.energy - u).abs() < 1e-13 * (1.0 + u),
            "{} vs {u}",
            q.energy
        );
    }
}

/// V̄** for β = 1 in closed form. With the cardioids, κ̄d = −√(1−ν)X cos t and
/// κ̄t = √(1−ν)X sin t/√α (X = 3(χ₂−χ₁)V̄/8), κ̄m = √(1+ν)(k̄P + 3(χ₁+χ₂)V̄/4) is constant in t,
/// and four roots exist iff |P|^{2/3} + |R|^{2/3} < |S|^{2/3} (normals to an ellipse). The
/// minimum over t of the left side is min(|P₀|, |R₀|)^{2/3} (a concave function of sin² t),
/// and for α > 1 it is |P₀|; |P₀| = |S| gives the linear equation
/// 2X/(1+ν) = (α−1)(k̄P + 3(χ₁+χ₂)V̄/4): eq:thresholdUC with k̄P replaced by the actual
/// isotropic curvature.
#[test]
fn v_double_star_closed_form_beta_one() {
    for alpha in [1.08, 1.065, 1.2] {
        let mut shell = ShellParams::paper();
        shell.material = Material::new(0.329, 1.0, alpha).unwrap();
        let act = ActuatorParams::paper();
        let (x1, x2) = (act.chi1_per_v_m, act.chi2_per_v_m);
        let (nu, kp) = (0.329, shell.plastic_curvature_per_m);
        // 2/(1+ν)·3(χ₂−χ₁)V/8 = (α−1)(kp + 3(χ₁+χ₂)V/4)
        let v = 4.0 * (alpha - 1.0) * (1.0 + nu) * kp
            / (3.0 * (x2 - x1) - 3.0 * (alpha - 1.0) * (1.0 + nu) * (x1 + x2));
        let ca = CardioidActuation::new(&shell, &act);
        let opts = ThresholdOptions {
            tolerance_v: 1e-7,
            ..Default::default()
        };
        let got = threshold::v_double_star(&ca, &opts, 1000.0).unwrap();
        assert!(
            (got - v).abs() < 1e-5,
            "alpha {alpha}: {got} vs closed form {v}"
        );
    }
}

/// Thresholds bracketed by an independent overdamped simulation (gradient flow written in
/// the test): just below V̄* no precession; just above, a full precession with snaps; just
/// below V̄** a snap; just above, a full precession without any snap.
#[test]
fn thresholds_bracketed_by_independent_gradient_flow() {
    let shell = ShellParams::paper();
    let act = ActuatorParams::paper();
    let opts = ThresholdOptions {
        tolerance_v: 1e-3,
        steps_per_cycle: 1 << 14,
        ..Default::default()
    };
    let th = threshold::thresholds(&shell, &act, &opts);
    let (vs, vss) = (th.v_star.unwrap(), th.v_double_star.unwrap());
    assert!(vs < vss && vss < 1500.0, "{th:?}");
    let (nu, beta, alpha) = (0.329, 1.0, 1.08);
    let (a, b) = r::semi_axes(nu, beta, alpha);
    let map = PiezoMap::new(&act, &shell.material, shell.plastic_curvature_per_m);
    let run = |v: f64, phases: usize| -> (f64, bool) {
        let kat = |t: f64| r::kappa_of(nu, beta, alpha, map.kbar_voigt(cardioid_volts(v, t)));
        // start in the global minimum at t = 0 (θ = π: κ̄d < 0 there)
        let flow = r::gradient_flow_cycle(a, b, kat, PI, phases, 30);
        (
            flow.path.last().unwrap() - flow.path[0],
            flow.visited_concave,
        )
    };
    // A snap-through is the flow crossing a region where U'' < 0.
    let (rot, snapped) = run(vs - 2.0, 40_000);
    assert!(
        rot.abs() < 0.5 && !snapped,
        "below V* = {vs}: rotation {rot}"
    );
    let (rot, snapped) = run(vs + 2.0, 40_000);
    assert!(
        (rot.abs() - TAU).abs() < 0.1 && snapped,
        "above V*: rotation {rot}, snapped {snapped}"
    );
    let (rot, snapped) = run(vss - 5.0, 200_000);
    assert!(
        (rot.abs() - TAU).abs() < 0.1 && snapped,
        "below V** = {vss}: rotation {rot}, snapped {snapped}"
    );
    let (rot, snapped) = run(vss + 5.0, 200_000);
    assert!(
        (rot.abs() - TAU).abs() < 0.1 && !snapped,
        "above V**: rotation {rot}, snapped {snapped}"
    );
}

/// Amplitudes exactly at V̄* and V̄**: no NaN anywhere in a tracked cycle.
#[test]
fn amplitudes_exactly_at_thresholds() {
    let shell = ShellParams::paper();
    let act = ActuatorParams::paper();
    let opts = ThresholdOptions {
        tolerance_v: 1e-3,
        steps_per_cycle: 1 << 12,
        ..Default::default()
    };
    let th = threshold::thresholds(&shell, &act, &opts);
    let ca = CardioidActuation::new(&shell, &act);
    for v in [th.v_star.unwrap(), th.v_double_star.unwrap()] {
        let c = track_cycle(&ca, v, 4096);
        assert!(
            c.theta_end.is_finite() && c.snaps.iter().all(|(t, d)| t.is_finite() && d.is_finite())
        );
    }
}

/// Roots of the second of eq:kmtheta by a dense scan + bisection on [off, off + 2π) (the
/// window starts off the roots θ = 0, π that uniaxial targets put exactly on a sample).
fn scan_roots_offset(a: f64, b: f64, kk: [f64; 3], n: usize, off: f64) -> Vec<f64> {
    r::scan_bisect(|t| r::kmtheta_residual(a, b, kk, t + off), TAU, n)
        .into_iter()
        .map(|t| (t + off).rem_euclid(TAU))
        .collect()
}

/// Reference κm of the first of eq:kmtheta (linear in κ̄: no overflow at any scale).
fn ref_kappa_m(a: f64, b: f64, kk: [f64; 3], theta: f64) -> f64 {
    let (s, c) = theta.sin_cos();
    (kk[0] + a * kk[1] * c + b * kk[2] * s) / (1.0 + a * a * c * c + b * b * s * s)
}

/// |k̄| from 1e−300 to 1e300 per component and at mixed scales (one component 1e−300,
/// another 1; 1e300 beside 1e−300; the smallest normal double; near the largest): θ against
/// a dense scan of the paper's equation at the actual scale (linear in κ̄, so the scan needs no
/// normalisation), stability against the reference U'' of κ̄ normalised here in the test, κm
/// and k against eq:kmtheta/eq:phitheta, the energy against the reference where it is a
/// finite double. Before the fix, 1e154 reported "neutral" and 1e−170 four unstable roots.
#[test]
fn scale_extremes_per_component_and_mixed() {
    let (nu, beta, alpha) = (0.31, 0.9, 1.07);
    let m = Material::new(nu, beta, alpha).unwrap();
    let (a, b) = r::semi_axes(nu, beta, alpha);
    let (sb, qb) = (beta.sqrt(), beta.powf(0.25));
    let shapes = [
        [3.1, 3.4, -0.2],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, -0.7, 0.3],
    ];
    let mut cases: Vec<[f64; 3]> = Vec::new();
    for e in (-300..=300).step_by(20) {
        let s = 10f64.powi(e);
        for sh in shapes {
            cases.push(sh.map(|x| x * s));
        }
        // One component at this scale, the others at 1.
        cases.push([s, 1.0, 0.5]);
        cases.push([1.0, 1.0, s]);
    }
    cases.extend([
        [1e-300, 1.0, 0.3],
        [1.0, 1e-300, 1e-300],
        [1e-300, 1e-300, 1.0],
        [1e300, 1e-300, 2e299],
        [1e-300, 3e300, -1e300],
        [
            f64::MIN_POSITIVE,
            2.0 * f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ],
        [1e307, 1.1e307, -2e306],
    ]);
    for kb in cases {
        let e = equilibria(m, kb).unwrap();
        let kk = r::kappa_of(nu, beta, alpha, kb);
        let smax = kk.iter().fold(0.0f64, |x, y| x.max(y.abs()));
        let kk_n = kk.map(|x| x / smax);
        let reference = scan_roots_offset(a, b, kk, 20_000, 0.123_456_7);
        assert!(!e.is_neutral(), "{kb:?} reported neutral");
        assert_eq!(
            e.as_slice().len(),
            reference.len(),
            "{kb:?}: {:?} vs {reference:?}",
            thetas(&e)
        );
        for t in &reference {
            let q = e
                .as_slice()
                .iter()
                .find(|q| r::angle_dist(q.theta, *t) < 1e-9)
                .unwrap_or_else(|| panic!("{kb:?}: root {t} missed: {:?}", thetas(&e)));
            let d2 = r::d2_energy(a, b, kk_n, q.theta, 1e-4);
            if d2.abs() > 1e-6 {
                assert_eq!(q.stable, d2 > 0.0, "{kb:?}: stability at {}", q.theta);
            }
            let km = ref_kappa_m(a, b, kk_n, q.theta) * smax;
            assert!(
                (q.kappa_m - km).abs() <= 1e-12 * smax,
                "{kb:?}: κm {} vs {km}",
                q.kappa_m
            );
            let k = km * (1.0 + sb + q.theta.cos() * (1.0 - sb)) / (qb * (sb + nu).sqrt());
            assert!(
                (q.k - k).abs() <= 1e-12 * smax * 3.0,
                "{kb:?}: k {} vs {k}",
                q.k
            );
            assert!(q.phi.is_finite() && q.k_voigt.iter().all(|x| x.is_finite()));
            let u_ref = r::energy(a, b, kk_n, q.theta) * smax * smax;
            assert!(!q.energy.is_nan());
            if u_ref.is_finite() {
                assert!(
                    (q.energy - u_ref).abs() <= 1e-12 * smax * smax,
                    "{kb:?}: U {} vs {u_ref}",
                    q.energy
                );
            } else {
                assert!(q.energy.is_infinite(), "{kb:?}: U {}", q.energy);
            }
        }
        assert!(
            e.as_slice().iter().any(|q| q.stable),
            "{kb:?}: no stable root"
        );
    }
}

/// The tracker at extreme scales: one cardioid cycle of k̄(t)·s for s = 2^±990 and 1e±300
/// follows the same θ path, with the same snaps, as at s = 1 (θ is scale invariant; the
/// path at s = 1 is checked against the independent gradient flow in
/// `thresholds_bracketed_by_independent_gradient_flow` and `tests/it/model_tracker.rs`).
#[test]
fn tracker_at_extreme_scales() {
    use precess::model::tracker::QuasiStaticTracker;
    let shell = ShellParams::paper();
    let ca = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let run = |s: f64| {
        let mut tr =
            QuasiStaticTracker::at_global_minimum(ca.cone, ca.kbar(1000.0, 0.0).map(|x| x * s));
        let mut path = vec![tr.theta_unwrapped()];
        let mut snaps = 0;
        for i in 1..=2000 {
            let out = tr.step(ca.kbar(1000.0, TAU * i as f64 / 2000.0).map(|x| x * s));
            snaps += out.snap_count;
            path.push(out.theta_unwrapped);
        }
        (path, snaps)
    };
    let (base, base_snaps) = run(1.0);
    assert_eq!(base_snaps, 2);
    for s in [
        2f64.powi(-990),
        2f64.powi(990),
        1e-300,
        1e300,
        1e-170,
        1e154,
    ] {
        let (path, snaps) = run(s);
        assert_eq!(snaps, base_snaps, "scale {s}");
        let err = path
            .iter()
            .zip(&base)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-12, "scale {s}: θ path differs by {err}");
    }
}
