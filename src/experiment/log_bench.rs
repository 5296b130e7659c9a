//! `precess bench log`: where a logged run's time and bytes go.
//!
//! 1. The run itself (the embedded default, or a given config, in virtual time on the sim
//!    backend) with its log and without: wall time, records, bytes, bytes per tick.
//! 2. Per topic: ns per record of the fast encoder ([`JsonMessage`]) against serde_json,
//!    and the JSON bytes per record, on the messages the run logged (read back).
//! 3. The zstd level against size and speed: the same messages written through the log's
//!    MCAP writer into memory at each level (the plateau's first [`LEVEL_TICKS`] ticks, so
//!    that the slow levels finish): bytes per tick of the whole file (chunks, message
//!    indexes, summary) and MB/s of uncompressed records.

use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

use crate::backend::factory::HardwareOptions;
use crate::config::Config;
use crate::log::json::JsonMessage;
use crate::log::mcap_file::{McapFile, McapFileOptions};
use crate::log::{
    ActuationCommand, LogOptions, LogWriter, LoopTiming, ShellState, TopicMessage, read,
};
use crate::runtime::VirtualClock;
use crate::runtime::control_loop::{LoopOptions, LoopSettings, Progress, StopSignal, run_loop};

/// Ticks of the zstd level table (from the start of the plateau).
pub const LEVEL_TICKS: usize = 8000;

/// The zstd levels of the table (negative: zstd's fast modes).
pub const LEVELS: [i32; 8] = [-5, -1, 1, 2, 3, 6, 9, 19];

/// One topic's encoding cost.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TopicRow {
    /// The topic.
    pub topic: &'static str,
    /// Records of this topic in the run.
    pub records: usize,
    /// Mean JSON bytes per record.
    pub json_bytes_per_record: f64,
    /// ns per record, the log's encoder.
    pub encode_ns: f64,
    /// ns per record, `serde_json::to_writer` (what the log used before).
    pub serde_json_ns: f64,
}

/// One zstd level.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LevelRow {
    /// zstd level.
    pub level: i32,
    /// File bytes per tick (chunks, message indexes, summary).
    pub bytes_per_tick: f64,
    /// Of which message index bytes per tick (uncompressed by the format).
    pub index_bytes_per_tick: f64,
    /// Uncompressed record bytes per second through the writer at this level, MB/s.
    pub mb_per_s: f64,
    /// ns per record through the writer (framing, index, compression, CRC).
    pub ns_per_record: f64,
}

/// The JSON of `precess bench log --json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LogBenchReport {
    /// Ticks of the run.
    pub ticks: u64,
    /// Records written.
    pub records: u64,
    /// Wall time of the run with its log, s (best of `repeats`).
    pub run_with_log_s: f64,
    /// Wall time of the same run without a log, s (best of `repeats`).
    pub run_without_log_s: f64,
    /// Size of the log, bytes.
    pub bytes: u64,
    /// Bytes per tick.
    pub bytes_per_tick: f64,
    /// The zstd level the log uses.
    pub zstd_level: i32,
    /// Encoding per topic.
    pub topics: Vec<TopicRow>,
    /// zstd level against size and speed.
    pub levels: Vec<LevelRow>,
    /// Runs per timing.
    pub repeats: usize,
}

/// Why the bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum LogBenchError {
    /// The config (or its backend) is not a virtual-time sim run.
    #[error("{0}")]
    BadInput(String),
    /// The run failed.
    #[error("the run failed: {0}")]
    Run(String),
    /// The log could not be written or read back.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
}

/// One virtual-time run; (wall s, ticks, records written).
fn run_once(cfg: &Config, log: Option<&Path>) -> Result<(f64, u64, u64), LogBenchError> {
    let run = |e: &dyn std::fmt::Display| LogBenchError::Run(e.to_string());
    let mut backend = cfg
        .backend_plan(&HardwareOptions::default())
        .and_then(|plan| plan.open())
        .map_err(|e| run(&e))?;
    if backend.kind().as_str() != "sim" {
        return Err(LogBenchError::BadInput(format!(
            "{}: bench log runs the sim backend in virtual time (backend.kind = \"sim\")",
            cfg.provenance.root()
        )));
    }
    let mut actuator = cfg.actuator().map_err(|e| run(&e))?;
    let settings = LoopSettings::from_config(
        cfg,
        &LoopOptions {
            duration_s: None,
            virtual_time: true,
            scene: false,
        },
    );
    let writer = match log {
        Some(path) => {
            let mut options = LogOptions::default().with_config(
                cfg.to_toml_string().map_err(|e| run(&e))?,
                cfg.to_json().map_err(|e| run(&e))?,
            );
            options.compression_threads = 2;
            Some(LogWriter::create(path, options)?)
        }
        None => None,
    };
    let started = Instant::now();
    let report = run_loop(
        &mut VirtualClock::new(),
        backend.as_mut(),
        &mut actuator,
        writer.as_ref().map(|(_, s)| s),
        &settings,
        &StopSignal::new(),
        &Progress::new(),
    )
    .map_err(|e| run(&e))?;
    let mut records = 0;
    if let Some((w, s)) = writer {
        drop(s);
        records = w.finish()?.records_written;
    }
    Ok((
        started.elapsed().as_secs_f64(),
        report.last_tick + 1,
        records,
    ))
}

/// Best of `repeats` passes of `f` over `n` items, ns per item.
fn ns_per_item(n: usize, repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        f();
        best = best.min(t0.elapsed().as_nanos() as f64 / n.max(1) as f64);
    }
    best
}

fn topic_row<T: TopicMessage + JsonMessage + serde::de::DeserializeOwned>(
    path: &Path,
    repeats: usize,
) -> Result<(TopicRow, Vec<(u64, T)>), LogBenchError> {
    let msgs: Vec<(u64, T)> = read::topic::<T>(path)?
        .map(|m| m.map(|s| (s.log_time_ns, s.message)))
        .collect::<Result<_, _>>()?;
    let mut buf = Vec::with_capacity(1 << 16);
    let mut bytes = 0usize;
    for (_, m) in &msgs {
        buf.clear();
        m.write_json(&mut buf);
        bytes += buf.len();
    }
    let n = msgs.len();
    let encode_ns = ns_per_item(n, repeats, || {
        for (_, m) in &msgs {
            buf.clear();
            m.write_json(&mut buf);
            std::hint::black_box(&buf);
        }
    });
    let serde_json_ns = ns_per_item(n, repeats, || {
        for (_, m) in &msgs {
            buf.clear();
            serde_json::to_writer(&mut buf, m).expect("a Vec takes any JSON");
            std::hint::black_box(&buf);
        }
    });
    Ok((
        TopicRow {
            topic: T::TOPIC,
            records: n,
            json_bytes_per_record: bytes as f64 / n.max(1) as f64,
            encode_ns,
            serde_json_ns,
        },
        msgs,
    ))
}

/// The per-tick messages of ticks `range`, interleaved as the loop sends them.
struct Ticks {
    commands: Vec<(u64, ActuationCommand)>,
    states: Vec<(u64, ShellState)>,
    timings: Vec<(u64, LoopTiming)>,
}

fn level_row(ticks: &Ticks, level: i32, repeats: usize) -> Result<LevelRow, LogBenchError> {
    let n = ticks
        .commands
        .len()
        .min(ticks.states.len())
        .min(ticks.timings.len());
    let mut best = f64::INFINITY;
    let mut bytes = 0u64;
    let mut index_bytes = 0u64;
    let mut uncompressed = 0u64;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let mut file = McapFile::create(
            Cursor::new(Vec::with_capacity(8 << 20)),
            McapFileOptions {
                chunk_size: LogOptions::default().chunk_size as usize,
                zstd_level: level,
                compression_threads: 0,
                library: "bench".into(),
            },
        )
        .map_err(|e| LogBenchError::Run(e.to_string()))?;
        let io = |e: std::io::Error| LogBenchError::Run(e.to_string());
        let ids = [
            file.add_schema("a", "jsonschema", b"{}").map_err(io)?,
            file.add_schema("b", "jsonschema", b"{}").map_err(io)?,
            file.add_schema("c", "jsonschema", b"{}").map_err(io)?,
        ];
        let ch = [
            file.add_channel(ids[0], "/actuation/command", "json")
                .map_err(io)?,
            file.add_channel(ids[1], "/shell/state", "json")
                .map_err(io)?,
            file.add_channel(ids[2], "/loop/timing", "json")
                .map_err(io)?,
        ];
        for i in 0..n {
            let (t, m) = &ticks.commands[i];
            file.write_message(ch[0], i as u32, *t, |b| {
                m.write_json(b);
                Ok::<(), ()>(())
            })
            .map_err(io)?
            .ok();
            let (t, m) = &ticks.states[i];
            file.write_message(ch[1], i as u32, *t, |b| {
                m.write_json(b);
                Ok::<(), ()>(())
            })
            .map_err(io)?
            .ok();
            let (t, m) = &ticks.timings[i];
            file.write_message(ch[2], i as u32, *t, |b| {
                m.write_json(b);
                Ok::<(), ()>(())
            })
            .map_err(io)?
            .ok();
        }
        file.finish().map_err(io)?;
        best = best.min(t0.elapsed().as_secs_f64());
        let stats = file.stats();
        index_bytes = stats.message_index_bytes;
        uncompressed = stats.uncompressed_bytes;
        bytes = file.into_inner().into_inner().len() as u64;
    }
    Ok(LevelRow {
        level,
        bytes_per_tick: bytes as f64 / n.max(1) as f64,
        index_bytes_per_tick: index_bytes as f64 / n.max(1) as f64,
        mb_per_s: uncompressed as f64 / best / 1e6,
        ns_per_record: best * 1e9 / (3 * n).max(1) as f64,
    })
}

fn window<T: Clone>(v: &[T], start: usize, end: usize) -> Vec<T> {
    v[start.min(v.len())..end.min(v.len())].to_vec()
}

/// Runs the bench on `cfg` (a virtual-time sim run), writing its log in `dir`.
pub fn run(cfg: &Config, dir: &Path, repeats: usize) -> Result<LogBenchReport, LogBenchError> {
    let path = dir.join("bench-log.mcap");
    let mut with_log = f64::INFINITY;
    let mut without_log = f64::INFINITY;
    let (mut ticks, mut records) = (0, 0);
    for _ in 0..repeats.max(1) {
        let _ = std::fs::remove_file(&path);
        let (s, n, r) = run_once(cfg, Some(&path))?;
        with_log = with_log.min(s);
        (ticks, records) = (n, r);
        without_log = without_log.min(run_once(cfg, None)?.0);
    }
    let bytes = std::fs::metadata(&path)
        .map_err(|source| crate::log::LogError::Io {
            path: path.clone(),
            source,
        })?
        .len();
    let (command_row, commands) = topic_row::<ActuationCommand>(&path, repeats)?;
    let (state_row, states) = topic_row::<ShellState>(&path, repeats)?;
    let (timing_row, timings) = topic_row::<LoopTiming>(&path, repeats)?;
    let plateau = cfg
        .actuator()
        .map_err(|e| LogBenchError::Run(e.to_string()))?;
    let start = (plateau.envelope.ramp_in_ticks() as usize).min(commands.len());
    let end = (start + LEVEL_TICKS).min(commands.len());
    let sample = Ticks {
        commands: window(&commands, start, end),
        states: window(&states, start, end),
        timings: window(&timings, start, end),
    };
    let levels = LEVELS
        .iter()
        .map(|&l| level_row(&sample, l, repeats))
        .collect::<Result<_, _>>()?;
    Ok(LogBenchReport {
        ticks,
        records,
        run_with_log_s: with_log,
        run_without_log_s: without_log,
        bytes,
        bytes_per_tick: bytes as f64 / ticks.max(1) as f64,
        zstd_level: LogOptions::default().zstd_level,
        topics: vec![command_row, state_row, timing_row],
        levels,
        repeats,
    })
}
