//! The quasi-static tracker across folds and θ = 0/2π, and the dynamic fidelity's finite-time
//! snap, checked against the independent reference of `tests/common/uc_reference.rs`.

use crate::common;

use std::f64::consts::{PI, TAU};

use common::uc_reference as r;
use precess::model::dynamic::DynamicShell;
use precess::model::threshold::CardioidActuation;
use precess::model::tracker::QuasiStaticTracker;
use precess::model::{ActuatorParams, ShellParams, wrap_tau};

fn setup() -> (CardioidActuation, f64, f64) {
    let shell = ShellParams::paper();
    let act = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let (a, b) = (act.cone.a, act.cone.b);
    (act, a, b)
}

/// At 1000 V (between V̄* and V̄**): two snaps per cycle, half a cycle apart with equal Δθ;
/// the branch exists just before each fold and is gone just after (independent scan);
/// between snaps θ moves continuously, through θ = 0 (unwrapped, no 2π jump).
#[test]
fn tracker_across_folds_and_through_zero() {
    let (act, a, b) = setup();
    let m = precess::model::Material::new(0.329, 1.0, 1.08).unwrap();
    let kap = |t: f64| r::kappa_of(m.nu, m.beta, m.alpha, act.kbar(1000.0, t));
    let steps = 20_000;
    let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, act.kbar(1000.0, 0.0));
    let mut snaps = Vec::new();
    let mut prev = tr.theta_unwrapped();
    let dt = TAU / steps as f64;
    for i in 1..=steps {
        let t = i as f64 * dt;
        let out = tr.step(act.kbar(1000.0, t));
        if let Some(s) = out.snap {
            snaps.push((t - dt + s.fraction * dt, s));
        } else {
            assert!(
                (out.theta_unwrapped - prev).abs() < 0.05,
                "jump without snap at t={t}"
            );
            // Every tracked state is a stable root of the paper's equation.
            let roots = r::scan_roots(a, b, kap(t), 4000);
            assert!(
                roots
                    .iter()
                    .any(|x| r::angle_dist(*x, wrap_tau(out.theta_unwrapped)) < 1e-6)
            );
        }
        prev = out.theta_unwrapped;
    }
    assert_eq!(snaps.len(), 2, "{snaps:?}");
    let (t1, s1) = snaps[0];
    let (t2, s2) = snaps[1];
    assert!((t2 - t1 - PI).abs() < 1e-6, "snaps at {t1}, {t2}");
    assert!((s1.dtheta() - s2.dtheta()).abs() < 1e-6);
    assert!(t1 > PI / 2.0 && t1 < PI, "paper: the fold is at t_c > π/2");
    // Fold: the branch near θ_before exists at t1 − 1e−5, is gone at t1 + 1e−5.
    let near = |t: f64, th: f64| {
        r::scan_roots(a, b, kap(t), 200_000)
            .iter()
            .any(|x| r::angle_dist(*x, wrap_tau(th)) < 0.02)
    };
    assert!(near(t1 - 1e-5, s1.theta_before));
    assert!(!near(t1 + 1e-5, s1.theta_before));
    // Landing is a stable root (U'' > 0 by finite differences).
    let ka = kap(t1 + 1e-9);
    assert!(r::d2_energy(a, b, ka, s1.theta_after, 1e-4) > 0.0);
    // Full precession, θ unwrapped through 0 and −π.
    assert!((tr.theta_unwrapped() - (PI - TAU)).abs() < 1e-9);
}

/// The dynamic fidelity: the snap takes finite time (θ lags the quasi-static jump, then
/// settles on it); away from folds (t ∈ [0.2, 1.2], the fold is at 1.64) it follows the
/// quasi-static branch closely.
#[test]
fn dynamic_snap_takes_finite_time() {
    let (act, _, _) = setup();
    let shell = ShellParams::paper();
    let rate = PI / 30.0;
    let hz = 1000.0;
    let mut dynm = DynamicShell::new(shell, act.kbar(1000.0, 0.0), 0.05);
    let mut fold_tick = None;
    let mut settle_tick = None;
    let mut max_lag_far: f64 = 0.0;
    for i in 1..=60_000u64 {
        let t = rate * i as f64 / hz;
        let s = dynm.step(act.kbar(1000.0, t), 1.0 / hz);
        assert!(s.theta_unwrapped.is_finite() && s.theta_dot.is_finite());
        let lag = (s.theta_unwrapped - dynm.quasi_static_theta()).abs();
        if s.fold.is_some() && fold_tick.is_none() {
            fold_tick = Some(i);
        }
        if let Some(f) = fold_tick {
            if settle_tick.is_none() && i > f && lag < 0.01 {
                settle_tick = Some(i);
            }
        } else if t > 0.2 && t < 1.2 {
            max_lag_far = max_lag_far.max(lag);
        }
    }
    let (f, s) = (
        fold_tick.expect("a fold at 1000 V"),
        settle_tick.expect("settles"),
    );
    let duration_s = (s - f) as f64 / hz;
    assert!(
        duration_s > 0.02 && duration_s < 5.0,
        "snap duration {duration_s} s"
    );
    assert!(max_lag_far < 0.02, "lag away from folds {max_lag_far}");
}
