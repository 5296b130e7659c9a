//! `precess identify precession` through the binary: a synthetic measurement written as the
//! paper's ImageJ CSV, the JSON fit, `--write` (the written config loads and carries the
//! fitted values), `--figure`, and bad CSVs → exit 2 naming the line.

use crate::common;

use std::f64::consts::{PI, TAU};
use std::path::PathBuf;
use std::process::{Command, Output};

use precess::config::Config;
use precess::model::precession_fit::{PrecessionModel, PrecessionParameters};
use precess::model::{ActuatorParams, ShellParams};

fn precess(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_precess"))
        .args(args)
        .output()
        .expect("runs")
}

fn temp(name: &str) -> PathBuf {
    common::scratch(name).join(name)
}

fn paper_toml() -> String {
    format!("{}/config/paper.toml", env!("CARGO_MANIFEST_DIR"))
}

const TRUTH: PrecessionParameters = PrecessionParameters {
    alpha: 1.06,
    d13: 0.0,
    d23: 0.0,
    chi_scale: 1.05,
    phase_offset_rad: 0.04,
};

/// 2000 samples, φ mod π, a deterministic ±3.5 mrad noise.
fn synthetic_csv(path: &PathBuf) {
    let m = PrecessionModel {
        shell: ShellParams::paper(),
        actuators: ActuatorParams::paper(),
        amplitude_v: 1500.0,
    };
    let n = 2000;
    let t: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
    let mut phi = vec![0.0; n];
    m.predict(&TRUTH, &t, &mut phi).unwrap();
    let mut s = String::from("t_phase_rad,phi_rad\n");
    let mut state: u64 = 12345;
    for (ti, p) in t.iter().zip(&phi) {
        // Sum of four uniforms: nearly Gaussian, σ = 3.5 mrad.
        let mut u = 0.0;
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            u += (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
        let noisy = (p + 0.0035 * u * 3f64.sqrt()).rem_euclid(PI);
        s.push_str(&format!("{ti},{noisy}\n"));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn fits_a_synthetic_measurement_and_writes_a_config() {
    let csv = temp("data.csv");
    synthetic_csv(&csv);
    let out = temp("fitted.toml");
    let svg = temp("fit.svg");
    let o = precess(&[
        "identify",
        "precession",
        "--csv",
        csv.to_str().unwrap(),
        "--amplitude",
        "1500",
        "--config",
        &paper_toml(),
        "--fit",
        "alpha,chi_scale,phase_offset",
        "--json",
        "--write",
        out.to_str().unwrap(),
        "--figure",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["samples"], 2000);
    assert_eq!(j["residuals_rad"].as_array().unwrap().len(), 2000);
    for (name, want) in [
        ("alpha", TRUTH.alpha),
        ("chi_scale", TRUTH.chi_scale),
        ("phase_offset", TRUTH.phase_offset_rad),
    ] {
        let (v, s) = (
            j["fitted"][name]["value"].as_f64().unwrap(),
            j["fitted"][name]["sigma"].as_f64().unwrap(),
        );
        assert!(
            (v - want).abs() <= 3.0 * s && s > 0.0,
            "{name}: {v} ± {s} vs {want}"
        );
    }
    assert_eq!(j["fixed"]["d13"], 0.0);
    assert!(j["rms_residual_rad"].as_f64().unwrap() < 0.005);
    // The written config: includes paper.toml, overrides alpha and the couplings.
    let cfg = Config::load_for_model(&out).unwrap();
    let alpha = j["fitted"]["alpha"]["value"].as_f64().unwrap();
    let chi = j["fitted"]["chi_scale"]["value"].as_f64().unwrap();
    assert_eq!(cfg.shell.alpha, alpha);
    assert!((cfg.actuators.chi1_per_v_m - (-2.46e-4 * chi)).abs() < 1e-18);
    assert!((cfg.actuators.chi2_per_v_m - 1.07e-4 * chi).abs() < 1e-18);
    assert_eq!(cfg.shell.nu, 0.329);
    let figure = std::fs::read_to_string(&svg).unwrap();
    assert!(figure.starts_with("<svg") && figure.contains("fitted model"));
    for p in [csv, out, svg] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn bad_csvs_exit_2_naming_the_line() {
    let cases: [(&str, &str, &str); 5] = [
        ("empty", "", "empty"),
        ("nan", "t_phase_rad,phi_rad\n0.0,1.0\n0.1,nan\n", "line 3"),
        (
            "non_monotone",
            "t_phase_rad,phi_rad\n0.0,1.0\n0.2,1.1\n0.1,1.2\n",
            "line 4",
        ),
        ("columns", "time,angle\n0.0,1.0\n", "line 1"),
        ("fields", "t_phase_rad,phi_rad\n0.0,1.0\n0.1\n", "line 3"),
    ];
    for (name, text, want) in cases {
        let csv = temp(&format!("{name}.csv"));
        std::fs::write(&csv, text).unwrap();
        let o = precess(&[
            "identify",
            "precession",
            "--csv",
            csv.to_str().unwrap(),
            "--amplitude",
            "1500",
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(want) && err.contains(csv.to_str().unwrap()),
            "{name}: {err}"
        );
        let _ = std::fs::remove_file(csv);
    }
}

#[test]
fn bad_flags_exit_2_naming_them() {
    let csv = temp("flags.csv");
    std::fs::write(&csv, "t_phase_rad,phi_rad\n0,1\n0.1,1\n0.2,1\n").unwrap();
    let c = csv.to_str().unwrap();
    for (args, want) in [
        (vec!["--amplitude", "0"], "--amplitude"),
        (vec!["--amplitude", "1500", "--fit", "alpha,beta"], "--fit"),
        (vec!["--amplitude", "1500", "--fit", "alpha,alpha"], "--fit"),
        (
            vec!["--amplitude", "1500", "--write", "x.toml"],
            "--write needs --config",
        ),
    ] {
        let mut full = vec!["identify", "precession", "--csv", c];
        full.extend(args.iter().copied());
        let o = precess(&full);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(want),
            "{args:?}"
        );
    }
    let o = precess(&[
        "identify",
        "precession",
        "--csv",
        "/nonexistent/x.csv",
        "--amplitude",
        "1500",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--csv /nonexistent/x.csv: cannot read"));
    let _ = std::fs::remove_file(csv);
}
