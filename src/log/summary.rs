//! `precess log summary FILE`: what a run did, read back from its MCAP log.
//!
//! The file is read with [`LogReader`], front to back, so a log whose process was killed (no
//! summary section, no footer, maybe a half-written chunk) is summarised up to its last
//! complete chunk and flagged `truncated` instead of failing.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use super::error::LogError;
use super::messages::topics;
use super::options::CONFIG_METADATA_NAME;
use super::read::{Entry, LogReader, Metadata, ReadStatus};

/// Three percentiles and the maximum of a distribution, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PercentilesUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

/// The servo's error over a run with `[servo]` (from `/servo/state`, every tick that had
/// a measurement): |reference − measured axis|.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServoSummary {
    /// `/servo/state` messages.
    pub ticks: u64,
    /// Ticks with a measured axis (the error is known).
    pub measured_ticks: u64,
    /// New samples received.
    pub samples: u64,
    /// Median |error|, rad.
    pub error_p50_rad: f64,
    /// 95th percentile of |error|, rad.
    pub error_p95_rad: f64,
    /// 99th percentile of |error|, rad.
    pub error_p99_rad: f64,
    /// Largest |error|, rad.
    pub error_max_rad: f64,
    /// RMS error, rad.
    pub error_rms_rad: f64,
    /// Samples rejected as outliers.
    pub outliers: u64,
    /// Snaps detected from the measurements.
    pub snaps: u64,
    /// Ticks with the feedback lost (phase held).
    pub feedback_lost_ticks: u64,
    /// Ticks with the reference in a band (axis held at its edge).
    pub band_hold_ticks: u64,
}

/// A fault event of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEntry {
    /// Run time of the fault, seconds.
    pub t_s: f64,
    /// The event's detail text.
    pub detail: String,
}

/// What a run did, from its log. Serializes to JSON; [`Display`](fmt::Display) gives the
/// human-readable report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The file summarised.
    pub path: PathBuf,
    /// The file ended early (killed process, disk full, damage): everything up to the last
    /// readable record is counted.
    pub truncated: bool,
    /// Why reading stopped early, when `truncated`.
    pub read_error: Option<String>,
    /// The validated configuration from the `config` metadata record (its `json` key when
    /// present, otherwise the record's keys as strings).
    pub config: Option<serde_json::Value>,
    /// `backend.kind` from the configuration.
    pub backend: Option<String>,
    /// `waveform.rate_rad_per_s` from the configuration.
    pub rate_rad_per_s: Option<f64>,
    /// `waveform.amplitude_v` from the configuration.
    pub amplitude_v: Option<f64>,
    /// `loop.rate_hz` from the configuration.
    pub loop_rate_hz: Option<f64>,
    /// Messages per topic.
    pub message_counts: BTreeMap<String, u64>,
    /// Messages in all.
    pub messages: u64,
    /// Smallest log time, ns.
    pub first_log_time_ns: Option<u64>,
    /// Largest log time, ns.
    pub last_log_time_ns: Option<u64>,
    /// Last minus first log time, seconds.
    pub duration_s: f64,
    /// Ticks: `/loop/timing` messages, or `/actuation/command` messages if there are none.
    pub ticks: u64,
    /// Tick lateness from `/loop/timing` (early wake-ups count as 0).
    pub lateness_us: Option<PercentilesUs>,
    /// Work time per tick from `/loop/timing`.
    pub work_us: Option<PercentilesUs>,
    /// Overruns (the largest `overruns` counter seen).
    pub overruns: u64,
    /// Ticks with the clamp active, per channel.
    pub clamped_ticks: [u64; 3],
    /// Ticks with the slew-rate limit active, per channel.
    pub slew_limited_ticks: [u64; 3],
    /// Snap-throughs: the larger of the `snap` events and the `/shell/state` ticks with
    /// `snap = true` (a run may log either or both).
    pub snaps: u64,
    /// Events per kind.
    pub events: BTreeMap<String, u64>,
    /// Every fault event.
    pub faults: Vec<FaultEntry>,
    /// Recoveries after trips (`recovered` events, `on_trip = "recover"`).
    pub recoveries: u64,
    /// Records the writer dropped (the largest `dropped_records` count).
    pub dropped_records: u64,
    /// The last `/actuation/command` output voltages, volts: a clean run ends at 0 V.
    pub last_out_v: Option<[f64; 3]>,
    /// Run time of the last `/actuation/command`, seconds.
    pub last_command_t_s: Option<f64>,
    /// Messages on known topics whose JSON could not be decoded.
    pub undecodable: u64,
    /// The `run` metadata record (precess version, git revision, host, armed, real-time
    /// settings, config hash), when the file has one.
    pub run: Option<BTreeMap<String, String>>,
    /// `/log` lines per level name (`INFO`, `WARN`, ...).
    pub log_levels: BTreeMap<String, u64>,
    /// The live view's counts from its final `live` info event (`clients`, `subscriptions`,
    /// `published`, `decimated`, `overflow_notices`: messages a slow client lost), when the
    /// run served one.
    pub live: Option<BTreeMap<String, u64>>,
    /// The log failed during the run (a `fault` event with reason `log_disk_full` or
    /// `log_write_error`): its run time and reason. Records after it were not written.
    pub log_failure: Option<FaultEntry>,
    /// Records not written after a log failure (the `records_lost` event).
    pub records_lost: u64,
    /// The servo's error percentiles (runs with `[servo]`).
    pub servo: Option<ServoSummary>,
}

/// Reads the log at `path` and summarises it. Fails only if the file cannot be read or is
/// not an MCAP file at all; a truncated or damaged tail gives `truncated: true`.
pub fn summarize(path: &Path) -> Result<RunSummary, LogError> {
    let mut reader = LogReader::open(path)?;
    let mut acc = Accumulator::default();
    while let Some(entry) = reader.next_entry() {
        match entry? {
            Entry::Metadata(m) => acc.metadata(m),
            Entry::Message(m) => {
                acc.message(&m.channel.topic, m.log_time_ns, m.data);
                *acc.counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
            }
        }
    }
    let (truncated, read_error) = match reader.status() {
        ReadStatus::Truncated { reason } => (true, Some(reason.clone())),
        ReadStatus::Complete | ReadStatus::Reading => (false, None),
    };
    Ok(acc.into_summary(path.to_owned(), truncated, read_error))
}

// The views below read only what the summary needs, every field optional: a summary reads
// files of other versions (fields may be added) and non-finite floats (written as `null`),
// which the strict schema types of `log::read::topic` would refuse.

#[derive(Deserialize)]
struct TimingView {
    lateness_ns: Option<i64>,
    work_ns: Option<u64>,
    overruns: Option<u64>,
}

#[derive(Deserialize)]
struct CommandView {
    t_s: Option<f64>,
    out_v: Option<[Option<f64>; 3]>,
    clamped: Option<[bool; 3]>,
    slew_limited: Option<[bool; 3]>,
}

#[derive(Deserialize)]
struct StateView {
    snap: Option<bool>,
}

#[derive(Deserialize)]
struct LogView {
    level: Option<super::messages::LogLevel>,
}

#[derive(Deserialize)]
struct ServoView {
    error_rad: Option<f64>,
    new_sample: Option<bool>,
    outlier: Option<bool>,
    snap: Option<bool>,
    feedback_lost: Option<bool>,
    band_hold: Option<bool>,
}

#[derive(Deserialize)]
struct EventView {
    t_s: Option<f64>,
    kind: String,
    detail: Option<String>,
    data: Option<serde_json::Value>,
}

/// Running totals while the file streams by.
struct Accumulator {
    config: Option<serde_json::Value>,
    counts: BTreeMap<String, u64>,
    first: Option<u64>,
    last: Option<u64>,
    lateness: Histogram<u64>,
    work: Histogram<u64>,
    overruns: u64,
    clamped: [u64; 3],
    slew: [u64; 3],
    snap_events: u64,
    snap_states: u64,
    events: BTreeMap<String, u64>,
    faults: Vec<FaultEntry>,
    dropped: u64,
    last_out_v: Option<[f64; 3]>,
    last_command_t_s: Option<f64>,
    undecodable: u64,
    run: Option<BTreeMap<String, String>>,
    log_levels: BTreeMap<String, u64>,
    live: Option<BTreeMap<String, u64>>,
    log_failure: Option<FaultEntry>,
    records_lost: u64,
    servo_errors: Vec<f64>,
    servo_counts: [u64; 6],
}

/// The counts of a `live k=v ...` info event.
fn live_counts(detail: &str) -> Option<BTreeMap<String, u64>> {
    let rest = detail.strip_prefix("live ")?;
    Some(
        rest.split_whitespace()
            .filter_map(|kv| {
                let (k, v) = kv.split_once('=')?;
                Some((k.to_owned(), v.parse().ok()?))
            })
            .collect(),
    )
}

impl Default for Accumulator {
    fn default() -> Self {
        // Three significant figures, auto-resizing: cannot fail.
        let histogram = || Histogram::new(3).expect("3 significant figures are valid");
        Self {
            config: None,
            counts: BTreeMap::new(),
            first: None,
            last: None,
            lateness: histogram(),
            work: histogram(),
            overruns: 0,
            clamped: [0; 3],
            slew: [0; 3],
            snap_events: 0,
            snap_states: 0,
            events: BTreeMap::new(),
            faults: Vec::new(),
            dropped: 0,
            last_out_v: None,
            last_command_t_s: None,
            undecodable: 0,
            run: None,
            log_levels: BTreeMap::new(),
            live: None,
            log_failure: None,
            records_lost: 0,
            servo_errors: Vec::new(),
            servo_counts: [0; 6],
        }
    }
}

/// `n` from a `dropped_records` event: structured data first, then the `n=` text.
fn dropped_count(ev: &EventView) -> Option<u64> {
    ev.data
        .as_ref()
        .and_then(|d| d.pointer("/count/n"))
        .and_then(serde_json::Value::as_u64)
        .or_else(|| {
            ev.detail
                .as_deref()?
                .split_whitespace()
                .find_map(|kv| kv.strip_prefix("n="))?
                .parse()
                .ok()
        })
}

fn percentiles(h: &Histogram<u64>) -> Option<PercentilesUs> {
    if h.is_empty() {
        return None;
    }
    let us = |ns: u64| ns as f64 / 1000.0;
    Some(PercentilesUs {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
    })
}

impl Accumulator {
    fn metadata(&mut self, m: Metadata) {
        if m.name == "run" {
            self.run = Some(m.metadata);
            return;
        }
        if m.name != CONFIG_METADATA_NAME {
            return;
        }
        let parsed = m
            .metadata
            .get("json")
            .and_then(|j| serde_json::from_str::<serde_json::Value>(j).ok());
        self.config = parsed.or_else(|| {
            (!m.metadata.is_empty()).then(|| {
                serde_json::Value::Object(
                    m.metadata
                        .into_iter()
                        .map(|(k, v)| (k, serde_json::Value::String(v)))
                        .collect(),
                )
            })
        });
    }

    fn message(&mut self, topic: &str, log_time: u64, data: &[u8]) {
        self.first = Some(self.first.map_or(log_time, |f| f.min(log_time)));
        self.last = Some(self.last.map_or(log_time, |l| l.max(log_time)));
        let ok = match topic {
            topics::LOOP_TIMING => serde_json::from_slice::<TimingView>(data)
                .map(|t| {
                    if let Some(l) = t.lateness_ns {
                        let _ = self.lateness.record(l.max(0).unsigned_abs());
                    }
                    if let Some(w) = t.work_ns {
                        let _ = self.work.record(w);
                    }
                    self.overruns = self.overruns.max(t.overruns.unwrap_or(0));
                })
                .is_ok(),
            topics::ACTUATION_COMMAND => serde_json::from_slice::<CommandView>(data)
                .map(|c| {
                    for i in 0..3 {
                        self.clamped[i] += u64::from(c.clamped.is_some_and(|f| f[i]));
                        self.slew[i] += u64::from(c.slew_limited.is_some_and(|f| f[i]));
                    }
                    if let Some(v) = c.out_v {
                        self.last_out_v = Some(v.map(|x| x.unwrap_or(f64::NAN)));
                    }
                    self.last_command_t_s = c.t_s.or(self.last_command_t_s);
                })
                .is_ok(),
            topics::SERVO_STATE => serde_json::from_slice::<ServoView>(data)
                .map(|s| {
                    if let Some(e) = s.error_rad.filter(|e| e.is_finite()) {
                        self.servo_errors.push(e.abs());
                    }
                    let flags = [
                        s.new_sample,
                        s.outlier,
                        s.snap,
                        s.feedback_lost,
                        s.band_hold,
                    ];
                    self.servo_counts[0] += 1;
                    for (c, f) in self.servo_counts[1..].iter_mut().zip(flags) {
                        *c += u64::from(f == Some(true));
                    }
                })
                .is_ok(),
            topics::SHELL_STATE => serde_json::from_slice::<StateView>(data)
                .map(|s| self.snap_states += u64::from(s.snap == Some(true)))
                .is_ok(),
            topics::EVENTS => serde_json::from_slice::<EventView>(data)
                .map(|ev| {
                    match ev.kind.as_str() {
                        "snap" => self.snap_events += 1,
                        "fault" => {
                            let entry = FaultEntry {
                                t_s: ev.t_s.unwrap_or(f64::NAN),
                                detail: ev.detail.clone().unwrap_or_default(),
                            };
                            if self.log_failure.is_none() && entry.detail.contains("reason=log_") {
                                self.log_failure = Some(entry.clone());
                            }
                            self.faults.push(entry);
                        }
                        "dropped_records" => {
                            self.dropped = self.dropped.max(dropped_count(&ev).unwrap_or(0));
                        }
                        "info" => {
                            if let Some(c) = ev.detail.as_deref().and_then(live_counts) {
                                self.live = Some(c);
                            }
                        }
                        "records_lost" => {
                            self.records_lost =
                                self.records_lost.max(dropped_count(&ev).unwrap_or(0));
                        }
                        _ => {}
                    }
                    *self.events.entry(ev.kind).or_insert(0) += 1;
                })
                .is_ok(),
            topics::LOG => serde_json::from_slice::<LogView>(data)
                .map(|l| {
                    let name = l.level.unwrap_or_default().as_str().to_owned();
                    *self.log_levels.entry(name).or_insert(0) += 1;
                })
                .is_ok(),
            _ => true,
        };
        self.undecodable += u64::from(!ok);
    }

    fn servo_summary(&mut self) -> Option<ServoSummary> {
        let [ticks, samples, outliers, snaps, lost, band] = self.servo_counts;
        if ticks == 0 {
            return None;
        }
        let e = &mut self.servo_errors;
        e.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if e.is_empty() {
                f64::NAN
            } else {
                e[((e.len() - 1) as f64 * p).round() as usize]
            }
        };
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt();
        Some(ServoSummary {
            ticks,
            measured_ticks: e.len() as u64,
            samples,
            error_p50_rad: q(0.5),
            error_p95_rad: q(0.95),
            error_p99_rad: q(0.99),
            error_max_rad: q(1.0),
            error_rms_rad: rms,
            outliers,
            snaps,
            feedback_lost_ticks: lost,
            band_hold_ticks: band,
        })
    }

    fn into_summary(
        mut self,
        path: PathBuf,
        truncated: bool,
        read_error: Option<String>,
    ) -> RunSummary {
        let servo = self.servo_summary();
        let pointer_f64 = |p: &str| self.config.as_ref()?.pointer(p)?.as_f64();
        let backend = self
            .config
            .as_ref()
            .and_then(|c| c.pointer("/backend/kind"))
            .and_then(|k| k.as_str())
            .map(str::to_owned);
        let count = |t: &str| self.counts.get(t).copied().unwrap_or(0);
        let ticks = match count(topics::LOOP_TIMING) {
            0 => count(topics::ACTUATION_COMMAND),
            n => n,
        };
        let duration_s = match (self.first, self.last) {
            (Some(f), Some(l)) => (l - f) as f64 * 1e-9,
            _ => 0.0,
        };
        RunSummary {
            path,
            truncated,
            read_error,
            backend,
            rate_rad_per_s: pointer_f64("/waveform/rate_rad_per_s"),
            amplitude_v: pointer_f64("/waveform/amplitude_v"),
            loop_rate_hz: pointer_f64("/loop/rate_hz"),
            messages: self.counts.values().sum(),
            first_log_time_ns: self.first,
            last_log_time_ns: self.last,
            duration_s,
            ticks,
            lateness_us: percentiles(&self.lateness),
            work_us: percentiles(&self.work),
            overruns: self.overruns,
            clamped_ticks: self.clamped,
            slew_limited_ticks: self.slew,
            snaps: self.snap_events.max(self.snap_states),
            dropped_records: self.dropped,
            recoveries: self.events.get("recovered").copied().unwrap_or(0),
            last_out_v: self.last_out_v,
            last_command_t_s: self.last_command_t_s,
            undecodable: self.undecodable,
            run: self.run,
            log_levels: self.log_levels,
            live: self.live,
            log_failure: self.log_failure,
            records_lost: self.records_lost,
            servo,
            config: self.config,
            message_counts: self.counts,
            events: self.events,
            faults: self.faults,
        }
    }
}

fn fmt_percentiles(
    f: &mut fmt::Formatter<'_>,
    name: &str,
    p: &Option<PercentilesUs>,
) -> fmt::Result {
    match p {
        Some(p) => writeln!(
            f,
            "{name:<12} p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1} µs",
            p.p50, p.p99, p.p999, p.max
        ),
        None => writeln!(f, "{name:<12} (no /loop/timing)"),
    }
}

/// Faults listed one per line in the text report; the JSON has them all.
const MAX_FAULT_LINES: usize = 10;

impl fmt::Display for RunSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.fmt_run(f)?;
        self.fmt_timing(f)?;
        self.fmt_events(f)?;
        self.fmt_log_and_live(f)?;
        if let Some(s) = &self.servo {
            fmt_servo(f, s)?;
        }
        if self.undecodable > 0 {
            writeln!(f, "undecodable  {} messages", self.undecodable)?;
        }
        match (self.last_out_v, self.last_command_t_s) {
            (Some([a, b, c]), t) => writeln!(
                f,
                "last output  [{a:.3}, {b:.3}, {c:.3}] V{}",
                t.map(|t| format!(" at t = {t:.6} s")).unwrap_or_default()
            ),
            (None, _) => writeln!(f, "last output  (no /actuation/command)"),
        }
    }
}

impl RunSummary {
    /// The text report's head: the file, whether it is complete, the run and its config, the
    /// messages per topic.
    fn fmt_run(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "run log      {}", self.path.display())?;
        if self.truncated {
            writeln!(
                f,
                "status       TRUNCATED (read up to the last complete chunk: {})",
                self.read_error.as_deref().unwrap_or("unknown")
            )?;
        } else {
            writeln!(f, "status       complete")?;
        }
        let opt = |v: Option<f64>, unit: &str| match v {
            Some(v) => format!("{v} {unit}"),
            None => "?".to_owned(),
        };
        if let Some(run) = &self.run {
            let get = |k: &str| run.get(k).map_or("?", String::as_str);
            writeln!(
                f,
                "precess      {} (git {}) on {}; armed {}; real time: {}",
                get("precess_version"),
                get("git_revision"),
                get("host"),
                get("armed"),
                get("realtime")
            )?;
        }
        writeln!(
            f,
            "config       backend {}, amplitude {}, rate {}, loop {}",
            self.backend.as_deref().unwrap_or("?"),
            opt(self.amplitude_v, "V"),
            opt(self.rate_rad_per_s, "rad/s"),
            opt(self.loop_rate_hz, "Hz"),
        )?;
        writeln!(
            f,
            "duration     {:.3} s, {} ticks, {} messages",
            self.duration_s, self.ticks, self.messages
        )?;
        for (topic, n) in &self.message_counts {
            writeln!(f, "  {topic:<22} {n}")?;
        }
        Ok(())
    }

    /// The loop's timing and the safety chain's work: lateness, work, overruns, clamped and
    /// slew-limited ticks, snaps.
    fn fmt_timing(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt_percentiles(f, "lateness", &self.lateness_us)?;
        fmt_percentiles(f, "work", &self.work_us)?;
        writeln!(f, "overruns     {}", self.overruns)?;
        writeln!(
            f,
            "clamped      {:?} ticks per channel; slew-limited {:?}",
            self.clamped_ticks, self.slew_limited_ticks
        )?;
        writeln!(f, "snaps        {}", self.snaps)
    }

    /// Events, faults (the first [`MAX_FAULT_LINES`]), recoveries and dropped records.
    fn fmt_events(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.events.is_empty() {
            writeln!(f, "events       {}", counts_text(&self.events))?;
        }
        if self.faults.is_empty() {
            writeln!(f, "faults       none")?;
        } else {
            writeln!(f, "faults       {}", self.faults.len())?;
            for fault in self.faults.iter().take(MAX_FAULT_LINES) {
                writeln!(f, "  t = {:.6} s: {}", fault.t_s, fault.detail)?;
            }
            if self.faults.len() > MAX_FAULT_LINES {
                writeln!(
                    f,
                    "  ... and {} more (see the JSON summary)",
                    self.faults.len() - MAX_FAULT_LINES
                )?;
            }
        }
        if self.recoveries > 0 {
            writeln!(
                f,
                "recoveries   {} (after trips, from 0 V)",
                self.recoveries
            )?;
        }
        writeln!(f, "dropped      {} records", self.dropped_records)
    }

    /// The `/log` lines by level, the live view's statistics and a failure of the log.
    fn fmt_log_and_live(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.log_levels.is_empty() {
            writeln!(f, "log lines    {}", counts_text(&self.log_levels))?;
        }
        if let Some(live) = &self.live {
            let get = |k: &str| live.get(k).copied().unwrap_or(0);
            writeln!(
                f,
                "live view    {} client(s), {} messages sent, {} decimated, {} outbox-full \
                 notice(s) (a slow client lost messages)",
                get("clients"),
                get("published"),
                get("decimated"),
                get("overflow_notices")
            )?;
        }
        if let Some(lf) = &self.log_failure {
            writeln!(
                f,
                "LOG FAILED   at t = {:.6} s ({}): {} records after it were not written; the \
                 run stopped softly to 0 V, which this file does not show",
                lf.t_s, lf.detail, self.records_lost
            )?;
        }
        Ok(())
    }
}

/// `name n, name n, …` of a count per name.
fn counts_text<N: fmt::Display>(counts: &BTreeMap<String, N>) -> String {
    let list: Vec<String> = counts.iter().map(|(k, n)| format!("{k} {n}")).collect();
    list.join(", ")
}

/// The servo's line pair: the error's percentiles, then outliers, snaps and feedback.
fn fmt_servo(f: &mut fmt::Formatter<'_>, s: &ServoSummary) -> fmt::Result {
    let deg = |r: f64| r.to_degrees();
    writeln!(
        f,
        "servo        |error| p50 {:.4}°  p95 {:.4}°  p99 {:.4}°  max {:.4}°  rms {:.4}° \
         ({} of {} ticks measured, {} samples)",
        deg(s.error_p50_rad),
        deg(s.error_p95_rad),
        deg(s.error_p99_rad),
        deg(s.error_max_rad),
        deg(s.error_rms_rad),
        s.measured_ticks,
        s.ticks,
        s.samples
    )?;
    writeln!(
        f,
        "             {} outliers, {} snaps detected, feedback lost {} ticks, band hold {} ticks",
        s.outliers, s.snaps, s.feedback_lost_ticks, s.band_hold_ticks
    )
}
