//! The camera commands through the binary: `precess track` (CSV, JSON, stdin, 4:2:0 input,
//! an unreadable frame, every bad input → exit 2 naming what), `precess identify camera`
//! (offset, mirror and principal point of a camera that has all three wrong in its config),
//! `identify precession` on a track CSV, and `precess bench vision`.

use std::f64::consts::{PI, TAU};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

use precess::config::CameraSetup;
use precess::experiment::vision_bench::{PAPER_K_PER_M, VisionCase, axis_error_rad};
use precess::model::precession_fit::{PrecessionModel, PrecessionParameters};
use precess::model::{ActuatorParams, ShellParams};
use precess::sense::camera::render::{self, Scene};
use precess::sense::camera::{CameraGeometry, Side};

use crate::common;
use crate::common::process::precess;
use crate::vision::camera_toml;

fn run(args: &[&str]) -> Output {
    precess().args(args).output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A YUV4MPEG2 stream of `frames` (grey, W × H) in colour space `c` (mono or 420jpeg,
/// chroma planes constant).
fn y4m(g: &CameraGeometry, frames: &[Vec<u8>], fps: u32, c: &str) -> Vec<u8> {
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    let mut out = format!("YUV4MPEG2 W{w} H{h} F{fps}:1 Ip A1:1 C{c}\n").into_bytes();
    for f in frames {
        out.extend_from_slice(b"FRAME\n");
        out.extend_from_slice(f);
        if c.starts_with("420") {
            out.extend(std::iter::repeat_n(
                128u8,
                2 * w.div_ceil(2) * h.div_ceil(2),
            ));
        }
    }
    out
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The scene of `case` at material φ.
fn frame_at(case: &VisionCase, n: usize, phi: f64) -> Vec<u8> {
    let mut s: Scene = case.scene(n);
    s.phi_rad = phi;
    render::render(&s).unwrap()
}

/// A case of the worst degradations on the concave side at the paper's distance.
fn case() -> VisionCase {
    VisionCase::new(Side::Concave, 0.8, 0.8, PAPER_K_PER_M, 8)
}

fn truth(n: usize) -> f64 {
    // Through φ = π: the CSV's φ is unwrapped.
    3.0 + (5.0 * n as f64).to_radians()
}

#[test]
fn track_writes_the_csv_and_the_json_summary() {
    let dir = common::scratch("track");
    let c = case();
    let mut frames: Vec<Vec<u8>> = (0..8).map(|n| frame_at(&c, n, truth(n))).collect();
    // Frame 5 is black: unreadable.
    frames[5] = vec![0; 640 * 480];
    let video = write(&dir, "clip.y4m", &y4m(&c.geometry, &frames, 15, "420jpeg"));
    let cfg = write(&dir, "cam.toml", camera_toml(&c.geometry).as_bytes());
    let csv = dir.join("phi.csv");
    let o = run(&[
        "track",
        cfg.to_str().unwrap(),
        video.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--json",
    ]);
    common::process::assert_success(&o);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["frames"], 8);
    assert_eq!(j["fps"], 15.0);
    assert_eq!(j["read"], 7);
    assert_eq!(j["unreadable"]["dark"], 1);
    assert!(j["estimator_ms_per_frame"].as_f64().unwrap() > 0.0);
    assert!(j["quality"]["mean"].as_f64().unwrap() > 0.3);
    assert_eq!(j["quality"]["min"], 0.0);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t_s,phi_rad,k_per_m,quality");
    assert_eq!(lines.len(), 9);
    assert_eq!(lines[6], format!("{:.6},,,0", 5.0 / 15.0));
    let mut prev: Option<f64> = None;
    for (n, line) in lines[1..].iter().enumerate() {
        if n == 5 {
            continue;
        }
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert!((f[0] - n as f64 / 15.0).abs() < 1e-6);
        let err = axis_error_rad(f[1], truth(n)).to_degrees();
        assert!(err.abs() < 0.3, "frame {n}: {err}°");
        assert!((f[2] / PAPER_K_PER_M - 1.0).abs() < 0.05);
        assert!(f[3] > 0.0 && f[3] <= 1.0);
        // Unwrapped: each step the true 5° (10° over the black frame), never a jump of π.
        if let Some(p) = prev {
            let step = (f[1] - p).to_degrees();
            assert!((4.5..=10.5).contains(&step), "frame {n}: step {step}°");
        }
        prev = Some(f[1]);
    }
    // The same stream on stdin gives the same CSV.
    let csv2 = dir.join("phi2.csv");
    let mut child = precess()
        .args([
            "track",
            cfg.to_str().unwrap(),
            "-",
            "--out",
            csv2.to_str().unwrap(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read(&video).unwrap())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    common::process::assert_success(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("8 frames"));
    assert_eq!(std::fs::read_to_string(&csv2).unwrap(), text);
}

#[test]
fn track_bad_inputs_exit_2_naming_what_is_wrong() {
    let dir = common::scratch("track-bad");
    let c = case();
    let good_cfg = camera_toml(&c.geometry);
    let one = frame_at(&c, 0, 0.3);
    let good_video = y4m(&c.geometry, &[one.clone(), one.clone()], 15, "mono");
    let small = CameraGeometry {
        width_px: 320,
        height_px: 240,
        ..c.geometry
    };
    let paper = format!(
        "include = \"{}/config/paper.toml\"\n",
        env!("CARGO_MANIFEST_DIR")
    );
    let cases: Vec<(&str, String, Vec<u8>, Vec<&str>)> = vec![
        (
            "no camera",
            paper.clone(),
            good_video.clone(),
            vec!["missing table [camera]"],
        ),
        (
            "unknown key",
            good_cfg.replace("focal_px", "focal"),
            good_video.clone(),
            vec!["unknown key `focal` in [camera]"],
        ),
        (
            "too close",
            good_cfg.replace("distance_m = 0.8", "distance_m = 0.1"),
            good_video.clone(),
            vec!["camera.distance_m = 0.1", "shell.radius_m = 0.1225"],
        ),
        (
            "bad side",
            good_cfg.replace("side = \"concave\"", "side = \"top\""),
            good_video.clone(),
            vec!["camera.side", "top"],
        ),
        (
            "principal point",
            good_cfg.replace("principal_point_px = [319.5", "principal_point_px = [700"),
            good_video.clone(),
            vec!["camera.principal_point_px[0] = 700", "inside the image"],
        ),
        (
            "NaN focal",
            good_cfg.replace("focal_px = ", "focal_px = nan #"),
            good_video.clone(),
            vec!["camera.focal_px = NaN"],
        ),
        (
            "empty video",
            good_cfg.clone(),
            Vec::new(),
            vec!["empty input"],
        ),
        (
            "not y4m",
            good_cfg.clone(),
            b"P5\n640 480\n255\n".to_vec(),
            vec!["not a YUV4MPEG2 stream"],
        ),
        (
            "wrong size",
            good_cfg.clone(),
            y4m(&small, &[vec![0; 320 * 240]], 15, "mono"),
            vec!["320 × 240 frames", "640 × 480"],
        ),
        (
            "truncated",
            good_cfg.clone(),
            good_video[..good_video.len() - 1000].to_vec(),
            vec!["frame 1", "truncated", "holds the 1 frame(s) before it"],
        ),
        (
            "bad frame header",
            good_cfg.clone(),
            {
                let mut v = good_video.clone();
                let at = v.len() - 640 * 480 - 6;
                v[at..at + 5].copy_from_slice(b"FRAMX");
                v
            },
            vec!["frame 1: malformed frame header"],
        ),
        (
            "colour space",
            good_cfg.clone(),
            b"YUV4MPEG2 W640 H480 F15:1 C411\n".to_vec(),
            vec!["unsupported colour space", "411"],
        ),
        (
            "zero rate",
            good_cfg.clone(),
            b"YUV4MPEG2 W640 H480 F0:0 Cmono\n".to_vec(),
            vec!["frame rate F0:0"],
        ),
    ];
    for (name, cfg, video, wants) in cases {
        let cfg_path = write(&dir, "c.toml", cfg.as_bytes());
        let video_path = write(&dir, "v.y4m", &video);
        let csv = dir.join("o.csv");
        let o = run(&[
            "track",
            cfg_path.to_str().unwrap(),
            video_path.to_str().unwrap(),
            "--out",
            csv.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for w in wants {
            assert!(err.contains(w), "{name}: `{w}` not in {err}");
        }
        if name == "truncated" {
            let text = std::fs::read_to_string(&csv).unwrap();
            assert_eq!(
                text.lines().count(),
                2,
                "{name}: the frame before the cut is kept"
            );
        }
    }
    let cfg_path = write(&dir, "c.toml", good_cfg.as_bytes());
    let o = run(&[
        "track",
        cfg_path.to_str().unwrap(),
        "/nonexistent/v.y4m",
        "--out",
        "x.csv",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("VIDEO /nonexistent/v.y4m: cannot open"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn identify_camera_finds_the_offset_the_mirror_and_the_centre() {
    let dir = common::scratch("identify-camera");
    // The real camera: turned by 0.35 rad, mirrored, the disk's centre off the image centre.
    let mut c = case();
    c.geometry.phi_offset_rad = 0.35;
    c.geometry.mirror = true;
    c.geometry.principal_point_px = [327.0, 233.5];
    // Its config knows none of that.
    let told = CameraGeometry {
        phi_offset_rad: 0.0,
        mirror: false,
        principal_point_px: CameraGeometry::image_centre_px(640, 480),
        ..c.geometry
    };
    let cfg = write(&dir, "cam.toml", camera_toml(&told).as_bytes());
    let rest: Vec<Vec<u8>> = (0..6).map(|n| frame_at(&c, n, 0.0)).collect();
    // φ increases by 3° a frame (from x1 toward x2).
    let turn: Vec<Vec<u8>> = (0..8)
        .map(|n| frame_at(&c, n + 10, (3.0 * n as f64).to_radians()))
        .collect();
    let rest_v = write(&dir, "rest.y4m", &y4m(&c.geometry, &rest, 10, "mono"));
    let turn_v = write(&dir, "turn.y4m", &y4m(&c.geometry, &turn, 10, "mono"));
    let out = dir.join("identified.toml");
    let o = run(&[
        "identify",
        "camera",
        cfg.to_str().unwrap(),
        rest_v.to_str().unwrap(),
        "--motion",
        turn_v.to_str().unwrap(),
        "--motion-sign",
        "+1",
        "--write",
        out.to_str().unwrap(),
        "--json",
    ]);
    common::process::assert_success(&o);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["mirror"], true);
    assert_eq!(j["mirror_identified"], true);
    let offset = j["phi_offset_rad"].as_f64().unwrap();
    assert!(
        axis_error_rad(offset, 0.35).to_degrees().abs() < 0.2,
        "{offset}"
    );
    let pp = &j["principal_point_px"];
    assert!((pp[0].as_f64().unwrap() - 327.0).abs() < 0.3, "{pp}");
    assert!((pp[1].as_f64().unwrap() - 233.5).abs() < 0.3, "{pp}");
    assert_eq!(j["rest"]["read"], 6);
    // The written config: CONFIG included, the three keys overridden.
    let setup = CameraSetup::load(&out).unwrap();
    assert_eq!(setup.camera.phi_offset_rad, offset);
    assert!(setup.camera.mirror);
    assert_eq!(setup.camera.focal_px, c.geometry.focal_px);
    // Tracking the turn with it gives the material φ.
    let csv = dir.join("turn.csv");
    let o = run(&[
        "track",
        out.to_str().unwrap(),
        turn_v.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    common::process::assert_success(&o);
    let text = std::fs::read_to_string(&csv).unwrap();
    for (n, line) in text.lines().skip(1).enumerate() {
        let phi: f64 = line.split(',').nth(1).unwrap().parse().unwrap();
        let err = axis_error_rad(phi, (3.0 * n as f64).to_radians()).to_degrees();
        assert!(err.abs() < 0.3, "frame {n}: {err}°");
    }
    // Without --motion the mirror is kept from CONFIG and said so.
    let out2 = dir.join("no-motion.toml");
    let o = run(&[
        "identify",
        "camera",
        cfg.to_str().unwrap(),
        rest_v.to_str().unwrap(),
        "--write",
        out2.to_str().unwrap(),
    ]);
    common::process::assert_success(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("kept from CONFIG"));
    // Bad input.
    for (args, want) in [
        (
            vec!["--motion", turn_v.to_str().unwrap(), "--motion-sign", "2"],
            "--motion-sign 2",
        ),
        (
            vec!["--motion", rest_v.to_str().unwrap(), "--motion-sign", "-1"],
            "turns by",
        ),
    ] {
        let mut a = vec![
            "identify",
            "camera",
            cfg.to_str().unwrap(),
            rest_v.to_str().unwrap(),
            "--write",
            out2.to_str().unwrap(),
        ];
        a.extend(args);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(want), "{want}: {}", stderr(&o));
    }
    let o = run(&[
        "identify",
        "camera",
        cfg.to_str().unwrap(),
        rest_v.to_str().unwrap(),
        "--write",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is CONFIG itself"));
}

#[test]
fn identify_precession_reads_the_track_csv_with_the_runs_law() {
    let dir = common::scratch("track-csv");
    let m = PrecessionModel {
        shell: ShellParams::paper(),
        actuators: ActuatorParams::paper(),
        amplitude_v: 1500.0,
    };
    let truth = PrecessionParameters {
        alpha: 1.06,
        d13: 0.0,
        d23: 0.0,
        chi_scale: 1.0,
        phase_offset_rad: 0.0,
    };
    let n = 400;
    let t: Vec<f64> = (0..n).map(|i| TAU * i as f64 / n as f64).collect();
    let mut phi = vec![0.0; n];
    m.predict(&truth, &t, &mut phi).unwrap();
    // The same measurement as the paper's CSV and as a track CSV of a run at ω = π/30
    // starting at phase 0.2 (t_s = (t − 0.2)/ω), with unreadable frames in between.
    let (omega, phase0) = (PI / 30.0, 0.2);
    let mut paper = String::from("t_phase_rad,phi_rad\n");
    let mut track = String::from("t_s,phi_rad,k_per_m,quality\n");
    for (i, (ti, p)) in t.iter().zip(&phi).enumerate() {
        let ts = (ti - phase0) / omega;
        let ti = phase0 + omega * ts;
        paper.push_str(&format!("{ti:.12},{:.9}\n", p.rem_euclid(PI)));
        track.push_str(&format!("{ts:.12},{:.9},4.36,0.9\n", p.rem_euclid(PI)));
        if i % 50 == 7 {
            track.push_str(&format!("{:.12},,,0\n", ts + 0.01));
        }
    }
    let paper_csv = write(&dir, "paper.csv", paper.as_bytes());
    let track_csv = write(&dir, "track.csv", track.as_bytes());
    let fit = |csv: &Path, extra: &[&str]| {
        let mut a = vec![
            "identify",
            "precession",
            "--csv",
            csv.to_str().unwrap(),
            "--amplitude",
            "1500",
            "--fit",
            "alpha",
            "--json",
        ];
        a.extend(extra);
        let o = run(&a);
        common::process::assert_success(&o);
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let a = fit(&paper_csv, &[]);
    let b = fit(
        &track_csv,
        &["--rate-rad-per-s", "pi/30", "--phase0-rad", "0.2"],
    );
    assert_eq!(a["samples"], n);
    assert_eq!(b["samples"], n);
    let (va, vb) = (
        a["fitted"]["alpha"]["value"].as_f64().unwrap(),
        b["fitted"]["alpha"]["value"].as_f64().unwrap(),
    );
    assert!(
        (va - 1.06).abs() < 1e-3 && (va - vb).abs() < 1e-9,
        "{va} {vb}"
    );
    // A track CSV needs the law; the paper's CSV refuses it.
    let o = run(&[
        "identify",
        "precession",
        "--csv",
        track_csv.to_str().unwrap(),
        "--amplitude",
        "1500",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("give --rate-rad-per-s"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "identify",
        "precession",
        "--csv",
        paper_csv.to_str().unwrap(),
        "--amplitude",
        "1500",
        "--rate-rad-per-s",
        "0.1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("apply to a `precess track` CSV"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bench_vision_writes_its_tables_and_figure() {
    let dir = common::scratch("bench-vision");
    let o = run(&[
        "bench",
        "vision",
        "--frames",
        "2",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    common::process::assert_success(&o);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let settings = j["settings"].as_array().unwrap();
    assert!(settings.len() >= 5);
    assert_eq!(settings.iter().filter(|r| r["default"] == true).count(), 1);
    assert!(
        settings
            .iter()
            .all(|r| r["ms_per_frame"].as_f64().unwrap() > 0.0)
    );
    assert_eq!(j["cases"].as_array().unwrap().len(), 16);
    assert!(j["lighting"].as_array().unwrap().len() >= 4);
    let svg = std::fs::read_to_string(dir.join("vision.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("estimator time"));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("vision.json")).unwrap()).unwrap();
    assert_eq!(file, j);
}
