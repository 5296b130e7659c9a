//! Whole `precess run` servo runs in virtual time on the sim backend, one per reference
//! kind, matched and mismatched plants, read back from the log with `precess::log::read`:
//! the targets of issue 11 with margins, measured on the simulator's truth (`/shell/state`)
//! against the reference the servo logged (`/servo/state`). Also the refusal of an
//! unreachable reference (exit 2, nothing output) and lost feedback (hold, then a soft stop
//! to 0 V, exit 1, a finished log).

use crate::common;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use common::process::precess;
use common::{repo, scratch};
use precess::log::read;
use precess::log::{ActuationCommand, Event, ServoState, ShellState};

/// A config in `dir` including the repository's `paper.toml`, with `body`.
fn config(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "include = {:?}\n{body}\n[backend]\nkind = \"sim\"\n",
        repo("config/paper.toml").display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The window at 2000 V, 1 s ramp in, 0.5 s out.
const WINDOW: &str = "[waveform]\nshape = \"window\"\namplitude_v = 2000.0\nrate_rad_per_s = 1.0\nramp_in_s = 1.0\nramp_out_s = 0.5\n";
/// The cardioid at 1500 V.
const CARDIOID: &str =
    "[waveform]\namplitude_v = 1500.0\nrate_rad_per_s = 1.0\nramp_in_s = 1.0\nramp_out_s = 0.5\n";
/// 30 Hz, 33 ms, 0.2° on θ, and the servo told the latency.
const CAMERA: &str = "[sensor]\nrate_hz = 30.0\nlatency_ms = 33.0\nnoise_rad = 0.0035\n";

struct Run {
    status: std::process::ExitStatus,
    stderr: String,
    log: PathBuf,
}

fn run(cfg: &Path) -> Run {
    let log = cfg.with_extension("mcap");
    let out = precess()
        .arg("run")
        .arg(cfg)
        .arg("--virtual-time")
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    Run {
        status: out.status,
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        log,
    }
}

fn topic<T: precess::log::TopicMessage + serde::de::DeserializeOwned>(log: &Path) -> Vec<T> {
    let mut t = read::topic::<T>(log).unwrap();
    let v: Vec<T> = t.by_ref().map(|m| m.unwrap().message).collect();
    t.require_complete().unwrap();
    v
}

/// Per tick: (t_s, reference φ, true φ unwrapped, truth snap).
fn trace(log: &Path) -> Vec<(f64, f64, f64, bool)> {
    let servo = topic::<ServoState>(log);
    let shell = topic::<ShellState>(log);
    assert_eq!(servo.len(), shell.len());
    let mut u = 0.0f64;
    servo
        .iter()
        .zip(&shell)
        .map(|(s, sh)| {
            assert_eq!(s.t_s, sh.t_s);
            u = sh.phi_rad + PI * ((u - sh.phi_rad) / PI).round();
            (s.t_s, s.reference_phi_rad, u, sh.snap)
        })
        .collect()
}

/// RMS and max |true − reference| in degrees over run times [from, to).
fn error_deg(tr: &[(f64, f64, f64, bool)], from: f64, to: f64) -> (f64, f64) {
    let e: Vec<f64> = tr
        .iter()
        .filter(|x| x.0 >= from && x.0 < to)
        .map(|x| (x.2 - x.1).to_degrees())
        .collect();
    assert!(!e.is_empty());
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    (rms, e.iter().fold(0.0f64, |m, x| m.max(x.abs())))
}

fn ok(r: &Run) {
    assert!(r.status.success(), "{:?}\n{}", r.status, r.stderr);
}

fn snaps(tr: &[(f64, f64, f64, bool)]) -> usize {
    tr.iter().filter(|x| x.3).count()
}

#[test]
fn hold_with_a_camera_on_a_mismatched_shell_and_feedforward_only() {
    let dir = scratch("hold");
    let body = |fb: bool| {
        format!(
            "{WINDOW}[servo]\nreference = \"hold\"\nphi_rad = 1.0\nduration_s = 5.0\nfeedback = {fb}\n\
             sensor_latency_ms = 33.0\n{CAMERA}[plant]\nalpha = 1.10\n"
        )
    };
    let fb = run(&config(&dir, "fb", &body(true)));
    ok(&fb);
    let ff = run(&config(&dir, "ff", &body(false)));
    ok(&ff);
    // Plateau from 1 s to 6 s; measured over its last 3 s.
    let (rms_fb, max_fb) = error_deg(&trace(&fb.log), 3.0, 6.0);
    let (rms_ff, _) = error_deg(&trace(&ff.log), 3.0, 6.0);
    assert!(rms_fb <= 0.25, "hold error {rms_fb}° RMS (target 0.5°)");
    assert!(max_fb <= 0.5, "hold max error {max_fb}°");
    assert!(
        rms_ff >= 1.0,
        "the mismatch the feedback corrects: {rms_ff}°"
    );
    assert!(
        rms_ff / rms_fb >= 10.0,
        "ff {rms_ff}° vs fb {rms_fb}° (target 5×)"
    );
    // The servo's own view: error percentiles in the summary.
    let s = precess::log::summarize(&fb.log).unwrap();
    let servo = s.servo.clone().expect("a servo summary");
    assert!(
        servo.samples > 100 && servo.error_p50_rad < 0.01,
        "{servo:?}"
    );
    assert!(format!("{s}").contains("servo        |error| p50"));
}

#[test]
fn a_90_degree_step_settles_quickly_without_overshoot_or_snap() {
    let dir = scratch("step");
    let body = format!(
        "{WINDOW}[servo]\nreference = \"steps\"\nsteps = [[0.0, \"pi/9\"], [1.5, \"11*pi/18\"]]\n\
         duration_s = 4.5\nsensor_latency_ms = 33.0\n{CAMERA}[plant]\nalpha = 1.065\n"
    );
    let r = run(&config(&dir, "step", &body));
    ok(&r);
    let tr = trace(&r.log);
    let (step_t, target) = (1.0 + 1.5, 11.0 * PI / 18.0);
    let last_out = tr
        .iter()
        .filter(|x| x.0 >= step_t && x.0 < 1.0 + 4.5)
        .filter(|x| (x.2 - target).abs().to_degrees() > 0.5)
        .map(|x| x.0)
        .fold(step_t, f64::max);
    let overshoot = tr
        .iter()
        .filter(|x| x.0 >= step_t)
        .map(|x| (x.2 - target).to_degrees())
        .fold(0.0f64, f64::max);
    assert!(
        last_out - step_t <= 1.2,
        "settles in {} s (target 1.5 s)",
        last_out - step_t
    );
    assert!(overshoot <= 1.0, "overshoot {overshoot}° (target 2°)");
    assert_eq!(snaps(&tr), 0);
}

#[test]
fn turning_at_pi_over_30_tracks_within_a_degree() {
    let dir = scratch("rate");
    let body = format!(
        "{WINDOW}[servo]\nreference = \"rate\"\nrate_rad_per_s = \"pi/30\"\nturns = 1.0\n\
         sensor_latency_ms = 33.0\n{CAMERA}[plant]\nchi_scale = 0.8\n"
    );
    let r = run(&config(&dir, "rate", &body));
    ok(&r);
    let tr = trace(&r.log);
    let (rms, max) = error_deg(&tr, 1.5, 31.0);
    assert!(rms <= 0.5, "tracking {rms}° RMS (target 1°)");
    assert!(max <= 1.5, "tracking max {max}°");
    assert_eq!(snaps(&tr), 0);
    // One half-turn of the axis: the shell's θ turned by −2π.
    let end = tr.iter().rfind(|x| x.0 <= 31.0).unwrap();
    assert!((end.2 - PI).abs() < 0.02, "{}", end.2);
}

#[test]
fn a_trajectory_is_followed_exactly_by_the_matched_model() {
    let dir = scratch("trajectory");
    let csv = repo("tests/fixtures/run/servo_trajectory.csv");
    let body = format!(
        "{WINDOW}[servo]\nreference = \"trajectory\"\ntrajectory_csv = {:?}\n",
        csv.display().to_string()
    );
    let r = run(&config(&dir, "traj", &body));
    ok(&r);
    let tr = trace(&r.log);
    // The reference is the CSV's linear interpolation (independent: computed here).
    let rows: Vec<(f64, f64)> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    for x in tr.iter().filter(|x| x.0 >= 1.0 && x.0 < 17.0).step_by(97) {
        let tau = x.0 - 1.0;
        let i = rows
            .iter()
            .rposition(|r| r.0 <= tau)
            .unwrap()
            .min(rows.len() - 2);
        let (a, b) = (rows[i], rows[i + 1]);
        let want = a.1 + (b.1 - a.1) * (tau - a.0) / (b.0 - a.0);
        assert!(
            (x.1 - want).abs() < 1e-9,
            "reference at τ {tau}: {} vs {want}",
            x.1
        );
    }
    // Ideal sensor (the default without [sensor]), matched plant: the rate limit of the
    // shaper (well above this trajectory's 0.4 rad/s) and the table are all there is.
    let (rms, _) = error_deg(&tr, 1.5, 17.0);
    assert!(rms <= 0.05, "{rms}°");
}

#[test]
fn ideal_sensor_and_matched_plant_hold_within_1e_4_rad() {
    let dir = scratch("ideal");
    let body =
        format!("{CARDIOID}[servo]\nreference = \"hold\"\nphi_rad = \"pi/5\"\nduration_s = 4.0\n");
    let r = run(&config(&dir, "ideal", &body));
    ok(&r);
    let (_, max) = error_deg(&trace(&r.log), 3.0, 5.0);
    assert!(max.to_radians() <= 1e-5, "{max}° (target 1e-4 rad)");
}

#[test]
fn a_plant_band_costs_one_snap_is_reported_and_never_limit_cycles() {
    // Cardioid at 1500 V and α = 1.10: the real shell folds near 45° (needs ≈ 1565 V); the
    // model (α = 1.08) does not know it. Hold inside the band, then come back out of it.
    let dir = scratch("band");
    let body = format!(
        "{CARDIOID}[servo]\nreference = \"steps\"\nsteps = [[0.0, \"pi/4\"], [6.0, \"pi/9\"]]\n\
         duration_s = 9.0\nsensor_latency_ms = 33.0\n{CAMERA}[plant]\nalpha = 1.10\n"
    );
    let r = run(&config(&dir, "band", &body));
    ok(&r);
    let tr = trace(&r.log);
    // Into the band: one snap; back out across it: one more. Never more.
    let into = tr.iter().filter(|x| x.3 && x.0 < 7.0).count();
    let back = tr.iter().filter(|x| x.3 && x.0 >= 7.0).count();
    assert_eq!((into, back), (1, 1), "snaps into / back: {into} / {back}");
    let events = topic::<Event>(&r.log);
    let kind = |k: &str| events.iter().filter(|e| e.kind.as_str() == k).count();
    assert!(kind("servo_snap") >= 1 && kind("band") >= 1, "{events:?}");
    // Held at the band's edge: no wandering in the band.
    let held: Vec<f64> = tr
        .iter()
        .filter(|x| x.0 > 4.0 && x.0 < 7.0)
        .map(|x| x.2)
        .collect();
    let spread = held.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x))
        - held.iter().fold(f64::INFINITY, |m, &x| m.min(x));
    assert!(
        spread.to_degrees() < 0.5,
        "axis wanders by {}°",
        spread.to_degrees()
    );
    // Back out: the lower target is reached.
    let (rms, _) = error_deg(&tr, 8.5, 10.0);
    assert!(rms <= 0.5, "{rms}°");
    assert!(
        r.stderr
            .contains("unreachable bands of the plant (learned) [("),
        "{}",
        r.stderr
    );
}

#[test]
fn a_reference_the_model_cannot_reach_is_refused_before_any_output() {
    let dir = scratch("refuse");
    // 1000 V: between V̄* and V̄** of the paper's shell: bands around ±45°.
    let body = "[waveform]\namplitude_v = 1000.0\nrate_rad_per_s = 1.0\n[servo]\nreference = \"hold\"\nphi_rad = \"pi/4\"\n";
    let r = run(&config(&dir, "refuse", body));
    assert_eq!(r.status.code(), Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("servo reference φ = 0.785398 rad (45.000°) lies in the unreachable band"),
        "{}",
        r.stderr
    );
    assert!(!r.log.exists(), "nothing is output, not even a log");
}

#[test]
fn lost_feedback_holds_the_phase_then_stops_at_0_v_with_a_finished_log() {
    let dir = scratch("lost");
    let body = format!(
        "{WINDOW}[servo]\nreference = \"hold\"\nphi_rad = 0.5\nduration_s = 20.0\n\
         feedback_timeout_ms = 200\nfeedback_abort_ms = 1000\nsensor_latency_ms = 33.0\n\
         {CAMERA}stop_after_s = 3.0\n"
    );
    let r = run(&config(&dir, "lost", &body));
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("feedback_abort_ms"), "{}", r.stderr);
    let events = topic::<Event>(&r.log); // require_complete: the log is finished
    let at = |k: &str| events.iter().find(|e| e.kind.as_str() == k).map(|e| e.t_s);
    let lost = at("feedback_lost").expect("feedback_lost event");
    let fault = at("fault").expect("fault event");
    // The last sample is delivered at ≈ 3 s; lost 200 ms later, aborted 1 s later.
    assert!((lost - 3.2).abs() < 0.05, "lost at {lost}");
    assert!((fault - 4.0).abs() < 0.05, "fault at {fault}");
    let f = events.iter().find(|e| e.kind.as_str() == "fault").unwrap();
    assert_eq!(f.detail, "reason=feedback_lost");
    // Between the two the phase is held, open loop.
    let servo = topic::<ServoState>(&r.log);
    let held: Vec<f64> = servo
        .iter()
        .filter(|s| s.t_s > lost + 0.01 && s.t_s < fault)
        .map(|s| s.phase_rad)
        .collect();
    assert!(
        held.len() > 500 && held.iter().all(|&p| p == held[0]),
        "phase not held"
    );
    assert!(
        servo
            .iter()
            .filter(|s| s.t_s > lost + 0.01)
            .all(|s| s.feedback_lost)
    );
    // The soft stop ended at 0 V, well before the 21 s plateau would have.
    let cmd = topic::<ActuationCommand>(&r.log);
    let last = cmd.last().unwrap();
    assert_eq!(last.out_v, [0.0; 3]);
    assert!(last.t_s < fault + 1.0, "stopped at {}", last.t_s);
}

#[test]
fn without_servo_a_run_has_no_servo_channel_and_the_same_config() {
    let dir = scratch("plain");
    let log = dir.join("plain.mcap");
    let out = precess()
        .args(["run", "--virtual-time", "--duration", "3", "--log"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = precess::log::summarize(&log).unwrap();
    assert!(s.servo.is_none());
    assert!(!s.message_counts.contains_key("/servo/state"));
    let cfg = s.config.unwrap();
    for key in ["servo", "sensor", "plant"] {
        assert!(cfg.get(key).is_none(), "{key} in {cfg}");
    }
    assert!(cfg["waveform"].get("shape").is_none());
}
