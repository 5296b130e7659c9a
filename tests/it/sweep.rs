//! `precess sweep` as a process: a short two-rate sweep with thresholds by simulation
//! (summary.json, thresholds against `uc threshold`, SVG figures, finished MCAPs), a rerun
//! that skips finished runs, a run redone after an "interruption", and bad input (exit 2).

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Instant, SystemTime};

use common::process::{assert_success, precess};
use common::{repo, scratch};

use std::f64::consts::TAU;

/// Bisection tolerance of the test sweep, volts.
const TOL_V: f64 = 2.0;

/// Two fast rates, one cycle, 200 Hz, short ramps, coarse thresholds.
fn short_config(dir: &Path) -> PathBuf {
    let path = dir.join("short.toml");
    let text = format!(
        r#"include = "{}"

[sweep]
rates_rad_per_s = ["pi/5", "pi/10"]
amplitudes_v = [1500.0]
cycles = 1.0
thresholds = true

[waveform]
ramp_in_s = 0.5
ramp_out_s = 0.5

[loop]
rate_hz = 200
"#,
        repo("config/paper.toml").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// `precess sweep CONFIG --out OUT ARGS`.
fn sweep_with(config: &Path, out: &Path, args: &[&str]) -> Output {
    precess()
        .args(["sweep"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .unwrap()
}

/// The test sweep at the test tolerance.
fn sweep(config: &Path, out: &Path) -> Output {
    sweep_with(
        config,
        out,
        &["--threshold-tolerance-v", &TOL_V.to_string()],
    )
}

fn mtimes(dir: &Path) -> BTreeMap<String, SystemTime> {
    std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().modified().unwrap(),
            )
        })
        .collect()
}

fn check_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let t = text.trim();
    assert!(
        t.starts_with("<svg"),
        "{}: does not start with <svg",
        path.display()
    );
    assert!(
        t.ends_with("</svg>"),
        "{}: does not end with </svg>",
        path.display()
    );
    assert_eq!(
        t.matches("<svg").count(),
        t.matches("</svg>").count(),
        "{}: unbalanced <svg>",
        path.display()
    );
    assert!(
        t.contains("<path") || t.contains("<polyline"),
        "{}: no <path> or <polyline>",
        path.display()
    );
}

#[test]
fn short_sweep_summary_figures_thresholds_and_resume() {
    let dir = scratch("short");
    let config = short_config(&dir);
    let out = dir.join("out");
    let o = sweep(&config, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "sweep failed: {stderr}");

    // summary.json: every rate precesses fully at 1500 V, smoothly (above V̄**).
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{summary}");
    for r in runs {
        for k in [
            "rate_rad_per_s",
            "amplitude_v",
            "total_rotation_rad",
            "snaps",
        ] {
            assert!(r.get(k).is_some(), "runs[] lacks {k}: {r}");
        }
        assert_eq!(r["amplitude_v"], 1500.0);
        let rot = r["total_rotation_rad"].as_f64().unwrap();
        assert!(
            (rot.abs() - TAU).abs() < 1e-3,
            "not one full precession: {r}"
        );
        assert_eq!(r["snaps"], 0, "{r}");
    }
    let dynamic = summary["dynamic_runs"].as_array().unwrap();
    assert_eq!(dynamic.len(), 2);
    for r in dynamic {
        let d = r["max_abs_diff_from_quasi_static_rad"].as_f64().unwrap();
        // At π/5 the actuation is only ~10× slower than the shell: the dynamic θ lags by a
        // tenth of a radian where θ moves fastest (t ≈ π/2, 3π/2); at the paper's rates it is
        // far smaller (docs/sweep.md).
        assert!(d.is_finite() && d < 0.3, "{r}");
    }

    // Thresholds by simulation against `uc threshold` on the same shell.
    let th = &summary["thresholds"];
    assert_eq!(th["source"], "simulation");
    let model = precess()
        .args(["uc", "threshold"])
        .arg(&config)
        .args(["--json", "--steps", "8192", "--tolerance-v", "0.001"])
        .output()
        .unwrap();
    assert!(model.status.success());
    let model: serde_json::Value = serde_json::from_slice(&model.stdout).unwrap();
    let v_star = th["v_star"].as_f64().unwrap();
    let v_dstar = th["v_double_star"].as_f64().unwrap();
    // The bisection returns the upper end of its last bracket: sim ∈ [model, model + tol]
    // up to the tracker's fold location on ticks instead of 8192 phase steps (≪ 1 V). The
    // ramp in ends at t = 0 (phase aligned) and starts from configuration (a), the branch of
    // the global minimum at t = 0, so it does not change the branch (docs/sweep.md).
    let m_star = model["v_star"].as_f64().unwrap();
    let m_dstar = model["v_double_star_tracked"].as_f64().unwrap();
    assert!(
        (v_star - m_star).abs() <= TOL_V + 0.5,
        "V* sim {v_star} vs model {m_star}"
    );
    assert!(
        (v_dstar - m_dstar).abs() <= TOL_V + 0.5,
        "V** sim {v_dstar} vs model {m_dstar}"
    );
    assert_eq!(
        th["v_double_star_linear"].as_f64().unwrap(),
        model["v_double_star_linear"].as_f64().unwrap()
    );

    // Figures are SVG with drawn paths; the report links them.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let mut n_svg = 0;
    for e in std::fs::read_dir(out.join("figures")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "svg") {
            check_svg(&p);
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            assert!(
                report.contains(&format!("figures/{name}")),
                "{name} not in report"
            );
            n_svg += 1;
        }
    }
    assert!(n_svg >= 6, "{n_svg} figures");
    assert!(report.contains("## Thresholds"));

    // One finished MCAP per run.
    let before = mtimes(&out);
    let mcaps: Vec<&String> = before.keys().filter(|k| k.ends_with(".mcap")).collect();
    assert_eq!(mcaps.len(), 4, "{before:?}");
    for m in &mcaps {
        let s = precess::log::summarize(&out.join("runs").join(m)).unwrap();
        assert!(!s.truncated, "{m}: not finished");
        assert_eq!(s.last_out_v, Some([0.0; 3]), "{m}: does not end at 0 V");
    }
    assert!(!before.keys().any(|k| k.ends_with(".tmp")));

    // A rerun skips every finished run: files untouched (its speed is not a test: a
    // skipped run is seen in the message and the unchanged files).
    let o = sweep(&config, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("4 of 4 runs already finished"), "{stderr}");
    assert_eq!(mtimes(&out), before, "a rerun rewrote run files");

    // A run without its result file (interrupted) is redone; the others are kept.
    let victim = "qs_pi-10_1500V";
    std::fs::remove_file(out.join("runs").join(format!("{victim}.json"))).unwrap();
    std::fs::write(out.join("runs").join(format!("{victim}.json.tmp")), "{").unwrap();
    let o = sweep(&config, &out);
    assert_success(&o);
    let after = mtimes(&out);
    for (k, t) in &before {
        if k.starts_with(victim) {
            assert_ne!(after.get(k), Some(t), "{k} not redone");
        } else {
            assert_eq!(after.get(k), Some(t), "{k} rewritten");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_naming_it() {
    let dir = scratch("bad");
    // A run config without [sweep].
    let o = sweep_with(&repo("config/sim.toml"), &dir.join("out"), &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("sim.toml") && stderr.contains("[sweep]"),
        "{stderr}"
    );
    assert!(!dir.join("out").exists(), "bad input wrote output");
    // An invalid sweep value names the key.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        format!(
            "include = \"{}\"\n[sweep]\nrates_rad_per_s = [-1.0]\namplitudes_v = [1500.0]\n",
            repo("config/paper.toml").display()
        ),
    )
    .unwrap();
    let o = sweep_with(&bad, &dir.join("out"), &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    // (the first sweep rate also fills `[waveform]`, which is checked first)
    assert!(
        stderr.contains("bad.toml") && stderr.contains("rate_rad_per_s = -1"),
        "{stderr}"
    );
    // A bad tolerance and --jobs 0 too.
    for args in [vec!["--threshold-tolerance-v", "0"], vec!["--jobs", "0"]] {
        let o = sweep_with(&repo("config/sweep-rates.toml"), &dir.join("out2"), &args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert!(!dir.join("out2").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn realtime_runs_on_the_real_clock_and_refuses_missing_hardware() {
    let dir = scratch("rt");
    let config = dir.join("rt.toml");
    std::fs::write(
        &config,
        format!(
            "include = \"{}\"\n[sweep]\nrates_rad_per_s = [\"2*pi\"]\namplitudes_v = [1500.0]\n\
             thresholds = false\n[waveform]\nramp_in_s = 0.1\nramp_out_s = 0.1\n[loop]\nrate_hz = 200\n",
            repo("config/paper.toml").display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let started = Instant::now();
    let o = sweep_with(&config, &out, &["--realtime", "--no-dynamic"]);
    let wall = started.elapsed().as_secs_f64();
    assert_success(&o);
    // 1.2 s of actuation on the real clock.
    assert!(wall >= 1.2, "{wall} s: not real time");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rot = summary["runs"][0]["total_rotation_rad"].as_f64().unwrap();
    assert!((rot.abs() - TAU).abs() < 1e-3, "{summary}");

    // A hardware backend goes through the same factory as `precess run`: a device that is
    // not a serial bridge fails to start, exit 1 before any run.
    let hw = dir.join("hw.toml");
    let text = std::fs::read_to_string(&config).unwrap()
        + "[backend]\nkind = \"serial\"\n[backend.serial]\nport = \"/dev/null\"\n\
           [backend.calibration]\ngain_v_per_v = [150.0, 150.0, 150.0]\ndac_bits = 16\n\
           dac_min_v = -10.0\ndac_max_v = 10.0\n";
    std::fs::write(&hw, text).unwrap();
    let o = sweep_with(&hw, &dir.join("out-hw"), &["--realtime", "--no-dynamic"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("backend"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
