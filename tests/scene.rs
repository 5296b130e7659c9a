//! The lab scenes on the paper's prototype: the numbers they show and the files they write.

mod common;

use std::f64::consts::{PI, TAU};

use precess::experiment::scene::{
    BendingTestOptions, PrecessionOptions, SceneOutput, SceneSetup, SnapThroughOptions,
    bending_test, precession, snap_through, write_scene,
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
    check_files(&b, &["point_a", "dw_a_m", "first_snap_v", "w_a_start_m"]);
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
