//! The lab scenes on the paper's prototype: the numbers they show and the files they write.

use crate::common;

use std::f64::consts::{PI, TAU};

use common::uc_reference as r;
use precess::experiment::scene::{
    BendingTestOptions, BranchesOptions, PrecessionOptions, SceneOutput, SceneSetup,
    SnapThroughOptions, bending_test, branches, precession, snap_through, write_scene,
};
use precess::model::{ActuatorParams, ShellParams};

fn paper() -> SceneSetup {
    SceneSetup {
        shell: ShellParams::paper(),
        actuators: ActuatorParams::paper(),
        amplitude_v: 1500.0,
        rate_rad_per_s: PI / 30.0,
        loop_rate_hz: 1000.0,
        damping_ratio: 0.05,
    }
}

/// Start tags minus end tags, with a stack: the SVG is balanced XML-ish.
fn assert_balanced(svg: &str) {
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("<path") || svg.contains("<polyline"));
    let mut stack: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..j];
        rest = &rest[j + 1..];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') {
            let name = tag.split_whitespace().next().unwrap_or("").to_owned();
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
}

fn check_files(scene: &dyn SceneOutput, keys: &[&str]) {
    let dir = common::scratch(scene.name());
    let paths = write_scene(&dir, scene).unwrap();
    assert_balanced(&std::fs::read_to_string(&paths.svg).unwrap());
    let csv = std::fs::read_to_string(&paths.csv).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), scene.columns().join(","));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), scene.rows().len());
    for r in &rows {
        assert_eq!(r.split(',').count(), scene.columns().len());
        assert!(
            r.split(',')
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
            "{r}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&paths.json).unwrap()).unwrap();
    for k in keys {
        assert!(json.get(k).is_some(), "missing key {k} in {json}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bending_test_bends_point_a_by_about_two_millimetres_then_snaps() {
    let b = bending_test(&paper(), &BendingTestOptions::default()).unwrap();
    let s = &b.summary;
    eprintln!("{s:?}");
    assert_eq!(b.v_bar_v.len(), 151);
    // Configuration (a): φ = 0, θ = π, k = k̄P(1+ν); point A shows the full w(a).
    assert!(b.phi_rad[0].abs() < 1e-12 && (b.theta_rad[0] - PI).abs() < 1e-12);
    assert!((b.k_per_m[0] - 3.28 * 1.329).abs() < 1e-9);
    assert!((s.w_a_start_m - 0.0319).abs() < 2e-4);
    // V2 = V3 flatten x1: w_A decreases; ~2 mm before (a) folds near 925 V.
    assert!(b.w_a_m.windows(2).all(|w| w[1] <= w[0]));
    let v_snap = s.first_snap_v.unwrap();
    assert!((900.0..960.0).contains(&v_snap), "{v_snap}");
    let dw = s.dw_a_before_snap_m.unwrap();
    assert!((-2.5e-3..-1.5e-3).contains(&dw), "{dw}");
    assert_eq!(s.snaps, 1);
    check_files(
        &b,
        &[
            "point_a",
            "dw_a_m",
            "first_snap_v",
            "w_a_start_m",
            "fold_v",
            "table",
            "b_dw_end_m",
            "branch_dw_a_end_m",
        ],
    );
}

/// eq:barkv written out for the paper's directions (π/2, −π/6, π/6) and V1 = 0, V2 = V3 = V.
fn bending_kbar(v: f64) -> [f64; 3] {
    let (x1, x2, kp) = (-2.46e-4, 1.07e-4, 3.28);
    let mut k = [kp, kp, 0.0];
    for phi in [-PI / 6.0, PI / 6.0] {
        let (s, c) = f64::sin_cos(phi);
        k[0] += (x1 * c * c + x2 * s * s) * v;
        k[1] += (x1 * s * s + x2 * c * c) * v;
    }
    k
}

/// Both readings against closed forms derived here for β = 1 (k̄12 = 0 in this test, so
/// θ = π and θ = 0 are equilibria at every voltage): on θ = π, k = k̄11 + νk̄22 and U'' ∝
/// −(R + S), so the fold is R + S = 0, i.e. 2a(1+b²)κ̄d + 2(a²−b²)κ̄m = 0 with eq:ccoorho and
/// eq:defsemiaxes; on θ = 0 (reading (b)), k = k̄22 + νk̄11 and the shell stays stable.
#[test]
fn bending_test_both_readings_against_closed_forms() {
    let b = bending_test(&paper(), &BendingTestOptions::default()).unwrap();
    let s = &b.summary;
    let (nu, alpha) = (0.329f64, 1.08f64);
    let a = ((1.0 - nu) / (1.0 + nu)).sqrt();
    let bb = (alpha * (1.0 - nu) / (1.0 + nu)).sqrt();
    let fold_fn = |v: f64| {
        let k = bending_kbar(v);
        let km = (1.0 + nu).sqrt() * (k[0] + k[1]) / 2.0;
        let kd = (1.0 - nu).sqrt() * (k[1] - k[0]) / 2.0;
        2.0 * a * (1.0 + bb * bb) * kd + 2.0 * (a * a - bb * bb) * km
    };
    let (mut lo, mut hi) = (0.0, 1500.0);
    assert!(fold_fn(lo) < 0.0 && fold_fn(hi) > 0.0);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if fold_fn(m) < 0.0 { lo = m } else { hi = m }
    }
    let fold = s.fold_v.unwrap();
    assert!((fold - lo).abs() < 1e-5, "fold {fold} vs closed form {lo}");
    // The tracker snaps at the same fold.
    assert!((s.first_snap_v.unwrap() - fold).abs() < 1e-3);
    let l = 0.1225;
    let w = |k: f64| (1.0 - (k * l).cos()) / k;
    for (i, &v) in b.v_bar_v.iter().enumerate() {
        let k = bending_kbar(v);
        let ka = k[0] + nu * k[1];
        let kb = k[1] + nu * k[0];
        assert!((b.w_a_branch_m[i] - w(ka)).abs() < 1e-12, "branch at {v} V");
        assert_eq!(b.branch_stable[i], v < fold, "stability at {v} V");
        assert!((b.w_b_end_m[i] - w(kb)).abs() < 1e-12, "(b) at {v} V");
        assert!((b.theta_branch_rad[i] - PI).abs() < 1e-9);
    }
    // Reading (b) never folds; reading (a)'s branch goes on past the fold, unstable.
    assert_eq!(s.b_snaps, 0);
    assert!(!s.branch_stable_end);
    // The numbers of the table in docs/identify-and-scenes.md.
    assert!((s.fold_dw_a_m.unwrap() + 1.964e-3).abs() < 2e-6);
    assert!((s.branch_dw_a_end_m + 3.196e-3).abs() < 2e-6);
    assert!((s.b_dw_end_m + 0.695e-3).abs() < 2e-6);
    assert!(s.table.iter().any(|r| r.v_bar_v == fold));
}

/// The stable bending range of configuration (a) does not depend on the couplings χ: scaling
/// them moves the fold in voltage (∝ 1/scale), not the displacement at it.
#[test]
fn bending_range_at_the_fold_is_independent_of_the_couplings() {
    let base = bending_test(&paper(), &BendingTestOptions::default()).unwrap();
    let mut setup = paper();
    setup.actuators.chi1_per_v_m *= 0.62;
    setup.actuators.chi2_per_v_m *= 0.62;
    let scaled = bending_test(&setup, &BendingTestOptions::default()).unwrap();
    let (f0, f1) = (base.summary.fold_v.unwrap(), scaled.summary.fold_v.unwrap());
    assert!((f1 - f0 / 0.62).abs() < 1e-3, "{f0} {f1}");
    let (d0, d1) = (
        base.summary.fold_dw_a_m.unwrap(),
        scaled.summary.fold_dw_a_m.unwrap(),
    );
    assert!((d0 - d1).abs() < 1e-9, "{d0} vs {d1}");
}

#[test]
fn precession_travel_is_about_three_centimetres() {
    let p = precession(&paper(), &PrecessionOptions::default()).unwrap();
    let s = &p.summary;
    eprintln!("{s:?}");
    assert!(s.snaps.is_empty(), "1500 V > V**: no snap");
    assert!((s.rotation_theta_rad.abs() - TAU).abs() < 1e-6);
    assert!((s.rotation_phi_rad.abs() - PI).abs() < 1e-6);
    // Conclusions: 3.2 cm (measured); the UC model's peripheral point travels kL²/2-ish.
    assert!((0.030..0.033).contains(&s.travel_m), "{}", s.travel_m);
    assert!(s.w_a_min_m.abs() < 1e-9);
    check_files(
        &p,
        &["travel_m", "rotation_theta_rad", "snaps", "amplitude_v"],
    );
}

#[test]
fn snap_through_is_resolved_in_time() {
    let st = snap_through(&paper(), &SnapThroughOptions::default()).unwrap();
    let s = &st.summary;
    eprintln!("{s:?}");
    assert!(s.v_star_v < s.amplitude_v && s.amplitude_v < s.v_double_star_v);
    assert!(s.jump_rad.abs() > 0.5, "{}", s.jump_rad);
    let d = s.duration_s.expect("settles");
    let first = s.first_arrival_s.unwrap();
    assert!(0.0 < first && first <= d && d < 3.0, "{first} {d}");
    // The window: 1 s before to 3 s after the fold, one sample per tick.
    assert!((st.tau_s[0] + 1.0).abs() < 2e-3);
    assert!((st.tau_s.last().unwrap() - 3.0).abs() < 2e-3);
    // Before the fold the dynamic shell follows the quasi-static branch closely; at the end
    // of the window it is back on it.
    let i0 = st.tau_s.iter().position(|&t| t >= -0.5).unwrap();
    assert!((st.theta_rad[i0] - st.theta_qs_rad[i0]).abs() < 0.01 * s.jump_rad.abs());
    let n = st.tau_s.len() - 1;
    assert!((st.theta_rad[n] - st.theta_qs_rad[n]).abs() < 0.01 * s.jump_rad.abs());
    check_files(
        &st,
        &[
            "duration_s",
            "jump_rad",
            "amplitude_v",
            "v_star_v",
            "v_double_star_v",
        ],
    );
}

/// Fig. 6: the three regimes; every point drawn is a root of the paper's equation (second of
/// eq:kmtheta, written independently in `tests/common/uc_reference.rs`) with the right
/// stability; the plotted angle is π − θ, which for β = 1 is 2φ, and the tracked path runs
/// 0 → 2π above V̄** as in the paper's plots.
#[test]
fn branches_show_every_equilibrium_in_three_regimes() {
    let b = branches(&paper(), &BranchesOptions::default()).unwrap();
    let s = &b.summary;
    eprintln!("{s:?}");
    assert!(s.orthotropic);
    let (vs, vss) = (s.v_star_v.unwrap(), s.v_double_star_v.unwrap());
    assert!(
        (vs - 636.7).abs() < 0.5 && (vss - 1264.3).abs() < 0.5,
        "{vs} {vss}"
    );
    let [hi, mid, lo] = [&s.amplitudes[0], &s.amplitudes[1], &s.amplitudes[2]];
    assert!(hi.amplitude_v > vss && hi.max_equilibria == 2 && hi.snaps.is_empty());
    assert!((hi.rotation_rad - TAU).abs() < 1e-9);
    assert!(mid.max_equilibria == 4 && mid.snaps.len() == 2);
    assert!((mid.rotation_rad - TAU).abs() < 1e-9);
    assert!(lo.amplitude_v < vs && lo.rotation_rad.abs() < 1e-9 && lo.snaps.is_empty());
    let shell = ShellParams::paper();
    let act = precess::model::threshold::CardioidActuation::new(&shell, &ActuatorParams::paper());
    let (a, bb) = r::semi_axes(0.329, 1.0, 1.08);
    for p in b.points.iter().filter(|p| p.branch >= 0).step_by(7) {
        let v = s.amplitudes[p.amplitude_index].amplitude_v;
        let kk = r::kappa_of(0.329, 1.0, 1.08, act.kbar(v, p.t_rad));
        let res = r::kmtheta_residual(a, bb, kk, p.theta_rad);
        assert!(res.abs() < 1e-12, "residual {res} at {p:?}");
        let d2 = r::d2_energy(a, bb, kk, p.theta_rad, 1e-4);
        if d2.abs() > 1e-6 {
            assert_eq!(p.stable, d2 > 0.0, "{p:?}");
        }
        let want = (PI - p.theta_rad).rem_euclid(TAU);
        assert!(r::angle_dist(p.theta_paper_rad, want) < 1e-12);
        assert!(
            r::angle_dist(p.theta_paper_rad, 2.0 * p.phi_rad) < 1e-9,
            "2φ at {p:?}"
        );
    }
    // The tracked path above V̄** in the paper's convention: 0 at t = 0, 2π at t = 2π,
    // increasing; this crate's θ runs π → −π.
    let path: Vec<_> = b
        .points
        .iter()
        .filter(|p| p.amplitude_index == 0 && p.branch < 0)
        .collect();
    assert!(path[0].theta_paper_rad.abs() < 1e-12 && (path[0].theta_rad - PI).abs() < 1e-12);
    let end = path.last().unwrap();
    assert!((end.theta_paper_rad - TAU).abs() < 1e-9 && (end.theta_rad + PI).abs() < 1e-9);
    assert!(
        path.windows(2)
            .all(|w| w[1].theta_paper_rad >= w[0].theta_paper_rad)
    );
    check_files(
        &b,
        &["amplitudes", "theta_paper", "v_star_v", "v_double_star_v"],
    );
}
