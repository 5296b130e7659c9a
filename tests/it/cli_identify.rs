//! `precess identify` and `precess scene` through the binary: JSON shapes, the config round
//! trip (identify → config → prediction) and bad input (exit 2 naming the flag).

use crate::common;

use std::process::Output;

fn precess(args: &[&str]) -> Output {
    common::process::precess()
        .args(args)
        .output()
        .expect("runs")
}

fn paper_toml() -> String {
    common::repo("config/paper.toml").display().to_string()
}

fn json(out: &Output) -> serde_json::Value {
    common::process::assert_success(out);
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn bad(out: &Output, flag: &str) {
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(flag), "stderr should name {flag}: {err}");
}

#[test]
fn curvature_json_reproduces_table1() {
    let j = json(&precess(&[
        "identify",
        "curvature",
        "--w-a",
        "0.041",
        "--w-b",
        "0.040",
        "--radius-m",
        "0.1225",
        "--nu",
        "0.33",
        "--json",
    ]));
    let f = |k: &str| j[k].as_f64().unwrap();
    assert!((f("k_a_per_m") - 5.7).abs() < 0.05);
    assert!((f("k_b_per_m") - 5.5).abs() < 0.05);
    assert!((f("plastic_curvature_per_m") - 4.2).abs() < 0.05);
    assert_eq!(j.as_object().unwrap().len(), 3);
}

#[test]
fn alpha_json_reproduces_table1() {
    let j = json(&precess(&[
        "identify",
        "alpha",
        "--critical-mass-kg",
        "0.032",
        "--bending-stiffness-nm3",
        "0.0148",
        "--nu",
        "0.33",
        "--plastic-curvature-per-m",
        "4.2",
        "--radius-m",
        "0.1225",
        "--json",
    ]));
    assert!((j["alpha"].as_f64().unwrap() - 1.08).abs() <= 0.02, "{j}");
    assert!(j.get("alpha_min").is_none());
    // With MFC, parameters from the config (D = 0.0183, ν = 0.329, k̄P = 3.28).
    let j = json(&precess(&[
        "identify",
        "alpha",
        "--critical-mass-kg",
        "0.028",
        "--mass-uncertainty-kg",
        "0.005",
        "--config",
        &paper_toml(),
        "--json",
    ]));
    let (a, lo, hi) = (
        j["alpha"].as_f64().unwrap(),
        j["alpha_min"].as_f64().unwrap(),
        j["alpha_max"].as_f64().unwrap(),
    );
    assert!((a - 1.08).abs() <= 0.02 && lo < a && a < hi, "{j}");
}

#[test]
fn identify_writes_a_config_the_other_commands_accept() {
    let tmp = common::scratch("identify_writes");
    let c1 = tmp.join("curv.toml");
    let c2 = tmp.join("alpha.toml");
    let dir = tmp.join("scene");
    // Equal displacements: the square-symmetric model must predict exactly that w at A.
    let w = "0.032";
    json(&precess(&[
        "identify",
        "curvature",
        "--w-a",
        w,
        "--w-b",
        w,
        "--config",
        &paper_toml(),
        "--write",
        c1.to_str().unwrap(),
        "--json",
    ]));
    json(&precess(&[
        "identify",
        "alpha",
        "--critical-mass-kg",
        "0.028",
        "--config",
        c1.to_str().unwrap(),
        "--write",
        c2.to_str().unwrap(),
        "--json",
    ]));
    let cfg = precess::config::Config::load_for_model(&c2).unwrap();
    assert!((cfg.shell.alpha - 1.08).abs() <= 0.02);
    let kp = cfg.shell.plastic_curvature_per_m;
    assert!((kp - 3.3).abs() < 0.1, "{kp}");
    // Prediction: the bending test's starting configuration (a) has w_A = the measured w.
    let out = precess(&[
        "scene",
        "bending-test",
        c2.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    let j = json(&out);
    let w_a = j["w_a_start_m"].as_f64().unwrap();
    assert!((w_a - 0.032).abs() < 1e-12, "{w_a}");
    for ext in ["svg", "csv", "json"] {
        assert!(dir.join(format!("bending-test.{ext}")).is_file());
    }
    for p in [&c1, &c2] {
        let _ = std::fs::remove_file(p);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_naming_the_flag() {
    bad(
        &precess(&[
            "identify",
            "alpha",
            "--critical-mass-kg",
            "-0.005",
            "--config",
            &paper_toml(),
        ]),
        "--critical-mass-kg",
    );
    // w ≥ w_max ≈ 0.7246 L = 8.88 cm.
    bad(
        &precess(&[
            "identify",
            "curvature",
            "--w-a",
            "0.0888",
            "--w-b",
            "0.04",
            "--radius-m",
            "0.1225",
            "--nu",
            "0.33",
        ]),
        "--w-a",
    );
    bad(
        &precess(&[
            "identify",
            "curvature",
            "--w-a",
            "0.04",
            "--w-b",
            "0.2",
            "--radius-m",
            "0.1225",
            "--nu",
            "0.33",
        ]),
        "--w-b",
    );
    bad(
        &precess(&[
            "identify",
            "curvature",
            "--w-a",
            "0.04",
            "--w-b",
            "0.04",
            "--radius-m",
            "0.1225",
        ]),
        "--nu",
    );
    bad(
        &precess(&[
            "identify",
            "alpha",
            "--critical-mass-kg",
            "0.03",
            "--config",
            &paper_toml(),
            "--nu",
            "1.2",
        ]),
        "--nu",
    );
    bad(
        &precess(&[
            "identify",
            "alpha",
            "--critical-mass-kg",
            "0.03",
            "--bending-stiffness-nm3",
            "0.0148",
            "--nu",
            "0.33",
            "--plastic-curvature-per-m",
            "4.2",
            "--radius-m",
            "0.1225",
            "--write",
            "/tmp/never-written.toml",
        ]),
        "--write",
    );
    // A mass heavy enough to flatten the shell: no α explains it.
    bad(
        &precess(&[
            "identify",
            "alpha",
            "--critical-mass-kg",
            "1.0",
            "--config",
            &paper_toml(),
        ]),
        "--critical-mass-kg",
    );
    bad(
        &precess(&[
            "scene",
            "bending-test",
            "/nonexistent.toml",
            "--out",
            "/tmp/x",
        ]),
        "/nonexistent.toml",
    );
}
