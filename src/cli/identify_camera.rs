//! `precess identify camera CONFIG VIDEO --write OUT [--motion CLIP --motion-sign ±1]`: the
//! camera's calibration from clips of the shell.
//!
//! - VIDEO shows the shell at rest in configuration (a), φ = 0. Every readable frame gives
//!   the disk's image centre and the image angle of the bending direction (the estimator run
//!   with `phi_offset_rad = 0`, no mirror). Their means give `principal_point_px` (a second
//!   pass re-estimates with it) and the offset.
//! - A mirror cannot be seen at rest (φ = 0 is its own mirror image), nor from the patches
//!   (their pattern is symmetric). `--motion CLIP` is a clip in which the axis turns in a
//!   known sense: `--motion-sign +1` if φ increases (from x1 toward x2), −1 if it decreases.
//!   The image's sense of turning against the known one gives `mirror`. (Under the cardioid
//!   law at ω > 0 the model's axis turns toward +φ: `precess uc track CONFIG --amplitude V
//!   --json` prints φ(t); a clip of the first part of such a run is a known motion.)
//! - Then `phi_offset_rad = −s·φ_image(rest)` (s = −1 when mirrored), reduced to (−π/2, π/2]
//!   (φ is an axis, meaningful mod π), so that the rest clip reads φ = 0.
//!
//! OUT includes CONFIG and overrides `[camera] phi_offset_rad`, `mirror` (when identified)
//! and `principal_point_px`.

use std::io::Read;
use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use precess::config::CameraSetup;
use precess::sense::camera::video::Y4mReader;
use precess::sense::camera::{AxisUnwrapper, CameraGeometry, Estimator, EstimatorSettings};

use super::track::{check_size, load_setup, open_video, video_error};
use super::{CliError, CliResult};

/// Arguments of `identify camera`.
#[derive(Args, Debug)]
pub struct CameraArgs {
    /// The config ([shell] and [camera]; the [camera] values are the starting point).
    config: PathBuf,
    /// A clip of the shell at rest in configuration (a), φ = 0 (YUV4MPEG2 file or `-`).
    video: String,
    /// Write the identified [camera] keys into FILE: a config that includes CONFIG.
    #[arg(long, value_name = "FILE")]
    write: PathBuf,
    /// A clip in which the axis turns in a known sense, to find `mirror`.
    #[arg(long, value_name = "CLIP", requires = "motion_sign")]
    motion: Option<String>,
    /// The known sense of the turn in --motion: +1 if φ increases, −1 if it decreases.
    #[arg(long, allow_hyphen_values = true, requires = "motion")]
    motion_sign: Option<i32>,
    /// Frames read from each clip, at most.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    max_frames: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Smallest turn of the motion clip that tells the mirror, rad (3°).
const MIN_TURN_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;

/// Reads up to `max` frames into memory (the rest clip is estimated twice).
fn read_frames<R: Read>(
    name: &str,
    r: &mut Y4mReader<R>,
    max: u64,
) -> Result<Vec<Vec<u8>>, CliError> {
    let mut frames = Vec::new();
    while (frames.len() as u64) < max {
        match r.next_frame() {
            Ok(Some(f)) => {
                let mut buf = Vec::with_capacity(f.width() * f.height());
                for v in 0..f.height() {
                    buf.extend_from_slice(f.row(v));
                }
                frames.push(buf);
            }
            Ok(None) => break,
            Err(e) => return Err(video_error(name, &e)),
        }
    }
    if frames.is_empty() {
        return Err(CliError::bad_input(format!("VIDEO {name}: no frames")));
    }
    Ok(frames)
}

/// Per readable frame: (image axis angle in [0, π), centre).
fn estimate_all(
    g: CameraGeometry,
    frames: &[Vec<u8>],
    name: &str,
) -> Result<Vec<(f64, [f64; 2])>, CliError> {
    let mut est = Estimator::new(g, EstimatorSettings::default())
        .map_err(|e| CliError::bad_input(format!("camera: {e}")))?;
    let (w, h) = (g.width_px as usize, g.height_px as usize);
    let mut out = Vec::new();
    for data in frames {
        let f = precess::sense::camera::GreyFrame::new(data, w, h, w)
            .map_err(|e| CliError::bad_input(format!("VIDEO {name}: {e}")))?;
        let e = est
            .estimate(&f)
            .map_err(|e| CliError::bad_input(format!("VIDEO {name}: {e}")))?;
        if let Some(phi) = e.phi_rad {
            out.push((phi, e.centre_px));
        }
    }
    let need = frames.len().div_ceil(2);
    if out.len() < need {
        return Err(CliError::bad_input(format!(
            "VIDEO {name}: only {} of {} frames are readable (run `precess track` on it to see \
             why): check [camera] and the lighting",
            out.len(),
            frames.len()
        )));
    }
    Ok(out)
}

/// Circular mean of axes (mod π) and their rms spread about it, rad.
fn axis_mean(phis: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let (s, c) = phis.clone().fold((0.0, 0.0), |(s, c), p| {
        (s + (2.0 * p).sin(), c + (2.0 * p).cos())
    });
    let mean = 0.5 * s.atan2(c);
    let n = phis.clone().count().max(1) as f64;
    let spread = (phis
        .map(|p| {
            let d = (p - mean).rem_euclid(std::f64::consts::PI);
            let d = if d > std::f64::consts::FRAC_PI_2 {
                d - std::f64::consts::PI
            } else {
                d
            };
            d * d
        })
        .sum::<f64>()
        / n)
        .sqrt();
    (mean, spread)
}

fn mean_centre(rows: &[(f64, [f64; 2])]) -> ([f64; 2], f64) {
    let n = rows.len() as f64;
    let c = rows
        .iter()
        .fold([0.0, 0.0], |a, r| [a[0] + r.1[0], a[1] + r.1[1]]);
    let c = [c[0] / n, c[1] / n];
    let spread = (rows
        .iter()
        .map(|r| (r.1[0] - c[0]).powi(2) + (r.1[1] - c[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    (c, spread)
}

#[derive(Serialize)]
struct RestJson {
    frames: usize,
    read: usize,
    phi_image_rad: f64,
    phi_spread_rad: f64,
    centre_spread_px: f64,
}

#[derive(Serialize)]
struct MotionJson {
    frames: usize,
    read: usize,
    image_turn_rad: f64,
    motion_sign: i32,
}

#[derive(Serialize)]
struct CameraJson {
    phi_offset_rad: f64,
    mirror: bool,
    mirror_identified: bool,
    principal_point_px: [f64; 2],
    rest: RestJson,
    motion: Option<MotionJson>,
    written: String,
}

/// Runs `identify camera`.
pub fn run(a: CameraArgs) -> CliResult {
    if let Some(s) = a.motion_sign
        && s != 1
        && s != -1
    {
        return Err(CliError::bad_input(format!(
            "--motion-sign {s}: must be +1 (φ increases) or -1 (φ decreases)"
        )));
    }
    if a.motion.as_deref() == Some("-") && a.video == "-" {
        return Err(CliError::bad_input(
            "VIDEO and --motion cannot both be `-` (stdin)",
        ));
    }
    let setup = load_setup(&a.config)?;
    let base_abs = std::fs::canonicalize(&a.config)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", a.config.display())))?;
    if std::fs::canonicalize(&a.write).is_ok_and(|o| o == base_abs) {
        return Err(CliError::bad_input(format!(
            "--write {}: is CONFIG itself (it would include itself)",
            a.write.display()
        )));
    }
    let g0 = CameraGeometry {
        phi_offset_rad: 0.0,
        mirror: false,
        ..setup.geometry()
    };
    // The rest clip, twice: the centre, then the axis about it.
    let rest_name = if a.video == "-" {
        "<stdin>"
    } else {
        a.video.as_str()
    };
    let (mut reader, _) = open_video(&a.video)?;
    check_size(rest_name, &reader, &setup, &a.config)?;
    let rest = read_frames(rest_name, &mut reader, a.max_frames)?;
    let first = estimate_all(g0, &rest, rest_name)?;
    let (centre, _) = mean_centre(&first);
    let g1 = CameraGeometry {
        principal_point_px: centre,
        ..g0
    };
    g1.validate().map_err(|e| {
        CliError::bad_input(format!(
            "VIDEO {rest_name}: the disk's centre {centre:?} is off the image: {e}"
        ))
    })?;
    let second = estimate_all(g1, &rest, rest_name)?;
    let (centre, centre_spread) = mean_centre(&second);
    let (phi_img, phi_spread) = axis_mean(second.iter().map(|r| r.0));
    warn_spread(phi_spread);
    let g2 = CameraGeometry {
        principal_point_px: centre,
        ..g0
    };
    // The mirror, from the motion clip.
    let (mirror, motion) = identify_mirror(&a, &setup, g2)?;
    let s = if mirror { -1.0 } else { 1.0 };
    let half = std::f64::consts::FRAC_PI_2;
    let mut offset = (-s * phi_img).rem_euclid(std::f64::consts::PI);
    if offset > half {
        offset -= std::f64::consts::PI;
    }
    write_camera(
        &base_abs,
        &a.write,
        offset,
        mirror,
        motion.is_some(),
        centre,
    )?;
    let j = CameraJson {
        phi_offset_rad: offset,
        mirror,
        mirror_identified: motion.is_some(),
        principal_point_px: centre,
        rest: RestJson {
            frames: rest.len(),
            read: second.len(),
            phi_image_rad: phi_img,
            phi_spread_rad: phi_spread,
            centre_spread_px: centre_spread,
        },
        motion,
        written: a.write.display().to_string(),
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&j).expect("serialisable")
        );
    } else {
        println!(
            "phi_offset_rad = {:.6} ({:.3}°), mirror = {}{}, principal_point_px = [{:.2}, {:.2}]",
            offset,
            offset.to_degrees(),
            mirror,
            if j.mirror_identified {
                ""
            } else {
                " (kept from CONFIG: give --motion and --motion-sign to identify it)"
            },
            centre[0],
            centre[1]
        );
        println!(
            "rest clip: {} of {} frames read, axis spread {:.3}° rms, centre spread {:.3} px rms",
            j.rest.read,
            j.rest.frames,
            phi_spread.to_degrees(),
            centre_spread
        );
    }
    Ok(())
}

/// `mirror` from the motion clip (the sense of its turn in the image against the known
/// one), or the configured value without one.
fn identify_mirror(
    a: &CameraArgs,
    setup: &CameraSetup,
    g2: CameraGeometry,
) -> Result<(bool, Option<MotionJson>), CliError> {
    Ok(match (&a.motion, a.motion_sign) {
        (Some(clip), Some(sign)) => {
            let name = if clip == "-" {
                "<stdin>"
            } else {
                clip.as_str()
            };
            let (mut r, _) = open_video(clip)?;
            check_size(name, &r, setup, &a.config)?;
            let frames = read_frames(name, &mut r, a.max_frames)?;
            let rows = estimate_all(g2, &frames, name)?;
            let mut unwrap = AxisUnwrapper::new();
            let phis: Vec<f64> = rows.iter().filter_map(|r| unwrap.push(r.0)).collect();
            let turn = phis.last().copied().unwrap_or(0.0) - phis.first().copied().unwrap_or(0.0);
            if turn.abs() < MIN_TURN_RAD {
                return Err(CliError::bad_input(format!(
                    "--motion {name}: the axis turns by {:.2}° only: at least 3° are needed to \
                     tell the mirror",
                    turn.to_degrees()
                )));
            }
            let mirror = turn.signum() as i32 != sign;
            (
                mirror,
                Some(MotionJson {
                    frames: frames.len(),
                    read: rows.len(),
                    image_turn_rad: turn,
                    motion_sign: sign,
                }),
            )
        }
        _ => (setup.camera.mirror, None),
    })
}

fn warn_spread(phi_spread: f64) {
    if phi_spread > 1.0f64.to_radians() {
        eprintln!(
            "precess: warning: the rest clip's axis spreads by {:.2}° rms: did the shell move?",
            phi_spread.to_degrees()
        );
    }
}

fn write_camera(
    base_abs: &Path,
    out: &Path,
    offset: f64,
    mirror: bool,
    mirror_identified: bool,
    centre: [f64; 2],
) -> Result<(), CliError> {
    let mut cam = toml::Table::new();
    cam.insert("phi_offset_rad".into(), toml::Value::Float(offset));
    if mirror_identified {
        cam.insert("mirror".into(), toml::Value::Boolean(mirror));
    }
    cam.insert(
        "principal_point_px".into(),
        toml::Value::Array(vec![
            toml::Value::Float(centre[0]),
            toml::Value::Float(centre[1]),
        ]),
    );
    let mut top = toml::Table::new();
    top.insert(
        "include".into(),
        toml::Value::String(base_abs.display().to_string()),
    );
    top.insert("camera".into(), toml::Value::Table(cam));
    let text = format!(
        "# Written by `precess identify camera`: the identified [camera] keys over the included \
         config.\n{}",
        toml::to_string(&top).map_err(|e| CliError::failure(e.to_string()))?
    );
    std::fs::write(out, text)
        .map_err(|e| CliError::failure(format!("--write {}: {e}", out.display())))?;
    CameraSetup::load(out).map_err(|e| {
        CliError::bad_input(format!(
            "--write {}: not a valid config: {e}",
            out.display()
        ))
    })?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
