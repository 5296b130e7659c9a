//! `precess uc equilibria` through the binary: the SPEC §9 JSON shape with the added
//! non-orthotropic fields, `--d13/--d23`, their validation (exit 2 naming the flag) and the
//! scale extremes of issue 12.

use crate::common;

use std::process::{Command, Output};

fn precess(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_precess"))
        .args(args)
        .output()
        .expect("runs")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn equilibria(extra: &[&str], kbar: &str) -> serde_json::Value {
    let mut args = vec![
        "uc",
        "equilibria",
        "--nu",
        "0.329",
        "--beta",
        "1",
        "--alpha",
        "1.08",
        "--kbar",
        kbar,
        "--json",
    ];
    args.extend_from_slice(extra);
    json(&precess(&args))
}

#[test]
fn orthotropic_json_keeps_the_spec_shape() {
    let j = equilibria(&[], "3.28,3.28,0");
    assert_eq!(j["neutral"], false);
    assert_eq!(j["orthotropic"], true);
    assert!(j.get("theta_coordinate").is_none());
    let eqs = j["equilibria"].as_array().unwrap();
    assert_eq!(eqs.len(), 4);
    for e in eqs {
        for k in [
            "theta", "kappa_m", "k", "phi", "energy", "stable", "k_voigt",
        ] {
            assert!(e.get(k).is_some(), "missing {k} in {e}");
        }
    }
}

#[test]
fn non_orthotropic_json_reports_phi_k_and_says_theta_is_not_a_cone_coordinate() {
    let j = equilibria(&["--d13", "0.02", "--d23", "-0.01"], "3.28,3.28,0");
    assert_eq!(j["orthotropic"], false);
    let note = j["theta_coordinate"].as_str().unwrap();
    assert!(note.contains("not the paper's cone coordinate"), "{note}");
    let eqs = j["equilibria"].as_array().unwrap();
    assert_eq!(eqs.len(), 4);
    let stable = eqs.iter().filter(|e| e["stable"] == true).count();
    assert_eq!(stable, 2);
    for e in eqs {
        let kv: Vec<f64> = e["k_voigt"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let (k, phi) = (e["k"].as_f64().unwrap(), e["phi"].as_f64().unwrap());
        // k_voigt = k (cos²φ, sin²φ, sin 2φ): a cylinder.
        let want = [
            k * phi.cos().powi(2),
            k * phi.sin().powi(2),
            k * (2.0 * phi).sin(),
        ];
        for i in 0..3 {
            assert!((kv[i] - want[i]).abs() < 1e-12 * k.abs(), "{e}");
        }
    }
    // The coupling breaks the symmetry of the paper's shell: the stable axes are no longer
    // exactly 0 and π/2.
    let phis: Vec<f64> = eqs
        .iter()
        .filter(|e| e["stable"] == true)
        .map(|e| e["phi"].as_f64().unwrap())
        .collect();
    assert!(
        phis.iter()
            .all(|p| p.abs() > 1e-3 && (p.abs() - std::f64::consts::FRAC_PI_2).abs() > 1e-3)
    );
}

#[test]
fn bad_coupling_exits_2_naming_the_flag() {
    for (flag, v) in [("--d13", "0.7"), ("--d23", "0.9"), ("--d13", "nan")] {
        let out = precess(&[
            "uc",
            "equilibria",
            "--nu",
            "0.329",
            "--alpha",
            "1.08",
            "--kbar",
            "3.28,3.28,0",
            flag,
            v,
        ]);
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{err}");
    }
}

#[test]
fn scale_extremes_on_the_command_line() {
    // Before issue 12: 1e154 gave "neutral", 1e−170 four roots none stable.
    for kbar in [
        "1e154,1e154,0",
        "1e-170,1e-170,0",
        "1e-300,1e-300,0",
        "1e300,1e300,0",
    ] {
        let j = equilibria(&[], kbar);
        assert_eq!(j["neutral"], false, "{kbar}");
        let eqs = j["equilibria"].as_array().unwrap();
        assert_eq!(eqs.len(), 4, "{kbar}");
        let stable = eqs.iter().filter(|e| e["stable"] == true).count();
        assert_eq!(stable, 2, "{kbar}: {j}");
    }
}

/// `bench model --json` keeps its SPEC §9 keys and adds the general-D rows, whose error
/// against the brute-force minimisation in φ meets the 1e−12 rad target.
#[test]
fn bench_model_json_keeps_keys_and_adds_general_rows() {
    let j = json(&precess(&["bench", "model", "--inputs", "10", "--json"]));
    for k in ["equilibria_ns", "tracker_step_ns", "max_error_rad", "table"] {
        assert!(j.get(k).is_some(), "missing {k}");
    }
    for row in j["table"].as_array().unwrap() {
        for k in ["method", "tolerance", "ns_per_call", "max_error_rad"] {
            assert!(row.get(k).is_some(), "missing {k} in {row}");
        }
    }
    let methods: Vec<&str> = j["table"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["method"].as_str().unwrap())
        .collect();
    assert!(methods.iter().any(|m| m.starts_with("general-D quartic")));
    assert!(methods.iter().any(|m| m.starts_with("general-D tracker")));
    assert!(j["general_max_error_rad"].as_f64().unwrap() < 1e-12, "{j}");
    assert!(j["max_error_rad"].as_f64().unwrap() < 1e-12);
    assert!(j["general_equilibria_ns"].as_f64().unwrap() > 0.0);
}

/// `precess scene branches` (Fig. 6) through the binary: the three files and the summary on
/// stdout, the three regimes for the paper's shell.
#[test]
fn scene_branches_writes_its_files() {
    let dir = common::scratch("branches");
    let out = precess(&[
        "scene",
        "branches",
        &format!("{}/config/paper.toml", env!("CARGO_MANIFEST_DIR")),
        "--out",
        dir.to_str().unwrap(),
    ]);
    let j = json(&out);
    assert_eq!(j["scene"], "branches");
    let regimes: Vec<&str> = j["amplitudes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["regime"].as_str().unwrap())
        .collect();
    assert_eq!(
        regimes,
        ["above_v_double_star", "between_thresholds", "below_v_star"]
    );
    for ext in ["svg", "csv", "json"] {
        assert!(dir.join(format!("branches.{ext}")).is_file(), "{ext}");
    }
}
