//! `precess track CONFIG VIDEO --out CSV [--json]` (SPEC §12 "Video"): the axis φ (unwrapped),
//! the curvature k and the quality of every frame of a YUV4MPEG2 video, as a CSV that
//! `identify precession --csv` reads. The estimator lives in `precess::sense::camera`; this
//! module opens the files, times the estimator alone, and reports.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use precess::config::CameraSetup;
use precess::sense::camera::video::{VideoError, Y4mReader};
use precess::sense::camera::{AxisUnwrapper, Estimator, EstimatorSettings};

use super::{CliError, CliResult};

/// Arguments of `track`.
#[derive(Args, Debug)]
pub struct TrackArgs {
    /// The config: [shell] and [camera] are read (e.g. `include = "paper.toml"` and a
    /// [camera] table; see config/camera.toml).
    pub config: PathBuf,
    /// The video: a YUV4MPEG2 file or FIFO, or `-` for stdin (e.g. `ffmpeg -i lab.mp4 -f
    /// yuv4mpegpipe -pix_fmt gray -`).
    pub video: String,
    /// The CSV to write: `t_s,phi_rad,k_per_m,quality`, one line per frame (φ and k empty
    /// where the frame is unreadable, quality 0).
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout (frames, fps, estimator_ms_per_frame, quality).
    #[arg(long)]
    pub json: bool,
}

/// A video being read, from a file or stdin.
pub(super) type Video = Y4mReader<Box<dyn Read>>;

/// Opens VIDEO (`-`: stdin) and reads its header, with the file's length when it is a
/// regular file. Errors are bad input (exit 2).
pub(super) fn open_video(video: &str) -> Result<(Video, Option<u64>), CliError> {
    let (reader, len): (Box<dyn Read>, Option<u64>) = if video == "-" {
        (
            Box::new(BufReader::with_capacity(1 << 20, std::io::stdin())),
            None,
        )
    } else {
        let f = File::open(video)
            .map_err(|e| CliError::bad_input(format!("VIDEO {video}: cannot open: {e}")))?;
        let meta = f
            .metadata()
            .map_err(|e| CliError::bad_input(format!("VIDEO {video}: {e}")))?;
        if meta.is_dir() {
            return Err(CliError::bad_input(format!(
                "VIDEO {video}: is a directory, not a YUV4MPEG2 stream"
            )));
        }
        let len = meta.is_file().then_some(meta.len());
        (Box::new(BufReader::with_capacity(1 << 20, f)), len)
    };
    let name = if video == "-" { "<stdin>" } else { video };
    let r = Y4mReader::new(reader).map_err(|e| video_error(name, &e))?;
    Ok((r, len))
}

/// A video error as the user reads it: bad input (exit 2), except a failing read (exit 1).
pub(super) fn video_error(name: &str, e: &VideoError) -> CliError {
    match e {
        VideoError::Io(io) if io.kind() != std::io::ErrorKind::InvalidData => {
            CliError::failure(format!("VIDEO {name}: {e}"))
        }
        _ => CliError::bad_input(format!("VIDEO {name}: {e}")),
    }
}

/// Checks that the video's frames have the camera's size.
pub(super) fn check_size<R: Read>(
    name: &str,
    r: &Y4mReader<R>,
    setup: &CameraSetup,
    config: &Path,
) -> Result<(), CliError> {
    let c = &setup.camera;
    if r.width() != c.width_px as usize || r.height() != c.height_px as usize {
        return Err(CliError::bad_input(format!(
            "VIDEO {name}: {} × {} frames, but {} says [camera] width_px × height_px = {} × {}",
            r.width(),
            r.height(),
            config.display(),
            c.width_px,
            c.height_px
        )));
    }
    Ok(())
}

/// Loads the [shell] + [camera] config (exit 2 on error).
pub(super) fn load_setup(config: &Path) -> Result<CameraSetup, CliError> {
    CameraSetup::load(config).map_err(|e| CliError::bad_input(e.to_string()))
}

/// A bar on stderr when it is a terminal: frames of a file (its length known), or a
/// spinner counting the frames of a stream.
fn frames_bar(total: Option<u64>) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    match total {
        Some(n) => {
            let b = ProgressBar::new(n);
            if let Ok(s) = ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} frames ({per_sec}) eta {eta}",
            ) {
                b.set_style(s.progress_chars("=> "));
            }
            b
        }
        None => {
            let b = ProgressBar::new_spinner();
            if let Ok(s) =
                ProgressStyle::with_template("{spinner} {elapsed_precise} {pos} frames ({per_sec})")
            {
                b.set_style(s);
            }
            b
        }
    }
}

#[derive(Serialize)]
struct QualityStats {
    mean: f64,
    min: f64,
    median: f64,
    p10: f64,
}

#[derive(Serialize)]
struct Range {
    mean: f64,
    min: f64,
    max: f64,
}

#[derive(Serialize)]
struct TrackJson {
    frames: u64,
    fps: f64,
    width_px: usize,
    height_px: usize,
    estimator_ms_per_frame: f64,
    estimator_ms_max: f64,
    read: u64,
    unreadable: BTreeMap<&'static str, u64>,
    quality: QualityStats,
    k_per_m: Option<Range>,
    phi_first_rad: Option<f64>,
    phi_last_rad: Option<f64>,
    out: String,
}

/// Runs `track`.
pub fn run(a: TrackArgs) -> CliResult {
    let setup = load_setup(&a.config)?;
    let name = if a.video == "-" {
        "<stdin>"
    } else {
        a.video.as_str()
    };
    let (mut reader, file_len) = open_video(&a.video)?;
    check_size(name, &reader, &setup, &a.config)?;
    let mut est = Estimator::new(setup.geometry(), EstimatorSettings::default())
        .map_err(|e| CliError::bad_input(format!("{}: {e}", a.config.display())))?;
    let out_file = File::create(&a.out)
        .map_err(|e| CliError::failure(format!("--out {}: cannot create: {e}", a.out.display())))?;
    let mut out = BufWriter::new(out_file);
    let write_err =
        |e: std::io::Error| CliError::failure(format!("--out {}: {e}", a.out.display()));
    writeln!(out, "t_s,phi_rad,k_per_m,quality").map_err(write_err)?;
    let (num, den) = reader.fps_ratio();
    let total = file_len.map(|len| {
        let per_frame = reader.frame_bytes() as u64 + 6;
        len.saturating_sub(reader.bytes_read()) / per_frame
    });
    let bar = frames_bar(total);
    let mut unwrap = AxisUnwrapper::new();
    let mut seconds = 0.0f64;
    let mut slowest = 0.0f64;
    let mut qualities = Vec::new();
    let mut ks = Vec::new();
    let mut unreadable: BTreeMap<&'static str, u64> = BTreeMap::new();
    let (mut first, mut last) = (None, None);
    let mut n: u64 = 0;
    let result = loop {
        let frame = match reader.next_frame() {
            Ok(Some(f)) => f,
            Ok(None) => break Ok(()),
            Err(e) => break Err(e),
        };
        let t0 = Instant::now();
        let e = est.estimate(&frame);
        let dt = t0.elapsed().as_secs_f64();
        // The frame has the stream's size, checked against the camera above.
        let e = e.map_err(|e| CliError::bad_input(format!("VIDEO {name}: frame {n}: {e}")))?;
        seconds += dt;
        slowest = slowest.max(dt);
        let t_s = n as f64 * den as f64 / num as f64;
        let phi = e.phi_rad.and_then(|p| unwrap.push(p));
        match (phi, e.k_per_m) {
            (Some(p), Some(k)) => {
                writeln!(out, "{t_s:.6},{p:.9},{k:.6},{:.4}", e.quality).map_err(write_err)?;
                first.get_or_insert(p);
                last = Some(p);
                ks.push(k);
            }
            _ => {
                writeln!(out, "{t_s:.6},,,0").map_err(write_err)?;
                let why = e.unreadable.map_or("no_fit", |u| u.as_str());
                *unreadable.entry(why).or_default() += 1;
            }
        }
        qualities.push(if phi.is_some() { e.quality } else { 0.0 });
        n += 1;
        bar.inc(1);
    };
    bar.finish_and_clear();
    out.flush().map_err(write_err)?;
    if let Err(e) = result {
        let mut err = video_error(name, &e);
        err.message = format!(
            "{}; {} holds the {n} frame(s) before it",
            err.message,
            a.out.display()
        );
        return Err(err);
    }
    report(
        &a,
        Tally {
            n,
            fps: reader.fps(),
            size: (reader.width(), reader.height()),
            seconds,
            slowest,
            qualities,
            ks,
            unreadable,
            first,
            last,
        },
    );
    Ok(())
}

/// What the frames of a stream gave.
struct Tally {
    n: u64,
    fps: f64,
    size: (usize, usize),
    seconds: f64,
    slowest: f64,
    qualities: Vec<f64>,
    ks: Vec<f64>,
    unreadable: BTreeMap<&'static str, u64>,
    first: Option<f64>,
    last: Option<f64>,
}

/// Prints the summary (JSON with --json).
fn report(a: &TrackArgs, t: Tally) {
    let Tally {
        n,
        fps,
        size,
        seconds,
        slowest,
        qualities,
        ks,
        unreadable,
        first,
        last,
    } = t;
    let read = ks.len() as u64;
    let mut sorted = qualities.clone();
    sorted.sort_by(f64::total_cmp);
    let pick = |f: f64| {
        if sorted.is_empty() {
            0.0
        } else {
            sorted[((sorted.len() - 1) as f64 * f).round() as usize]
        }
    };
    let quality = QualityStats {
        mean: if sorted.is_empty() {
            0.0
        } else {
            sorted.iter().sum::<f64>() / sorted.len() as f64
        },
        min: pick(0.0),
        median: pick(0.5),
        p10: pick(0.1),
    };
    let k_range = (!ks.is_empty()).then(|| Range {
        mean: ks.iter().sum::<f64>() / ks.len() as f64,
        min: ks.iter().copied().fold(f64::INFINITY, f64::min),
        max: ks.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    });
    let ms = if n > 0 { seconds * 1e3 / n as f64 } else { 0.0 };
    if a.json {
        let j = TrackJson {
            frames: n,
            fps,
            width_px: size.0,
            height_px: size.1,
            estimator_ms_per_frame: ms,
            estimator_ms_max: slowest * 1e3,
            read,
            unreadable,
            quality,
            k_per_m: k_range,
            phi_first_rad: first,
            phi_last_rad: last,
            out: a.out.display().to_string(),
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&j).expect("serialisable")
        );
    } else {
        println!(
            "{n} frames at {:.3} fps: {read} read, {} unreadable; quality mean {:.3}; estimator \
             {ms:.3} ms/frame; wrote {}",
            fps,
            n - read,
            quality.mean,
            a.out.display()
        );
    }
}
