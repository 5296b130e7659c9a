//! `precess run CONFIG`: the real-time (or virtual-time) control loop.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use clap::Args;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use precess::backend::BackendKind;
use precess::backend::{BackendPlan, EmergencyStop, FactoryError, HardwareOptions};
use precess::config::Config;
use precess::config::live::{check_exposure, parse_bind};
use precess::control::Servo;
use precess::log::live::{self, LiveOptions, LiveServer};
use precess::log::messages::EventKind;
use precess::log::{
    EventDetail, FaultReason, LogError, LogOptions, LogSender, LogStats, LogWriter,
    McapTracingLayer, Record,
};
use precess::runtime::control_loop::{
    LoopExit, LoopOptions, LoopReport, LoopSettings, Progress, StopSignal, run_loop, run_servo_loop,
};
use precess::runtime::signals::Watchdog;
use precess::runtime::{Clock, MonotonicClock, RealtimeOptions, VirtualClock};

use super::logging::{self, Verbosity};
use super::run_meta::{RUN_METADATA_NAME, RunFacts, run_metadata, source_attachments};
use super::{CliError, CliResult, progress};

/// Arguments of `precess run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// TOML run configuration, e.g. config/sim.toml (default: the embedded copy of
    /// config/sim.toml, so the binary runs without any file).
    pub config: Option<PathBuf>,
    /// Run as fast as the CPU allows on a virtual clock (bit-identical between runs);
    /// log times are then ns since the start.
    #[arg(long)]
    pub virtual_time: bool,
    /// Stop (soft, with the configured ramp out) after this many seconds of run time.
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// MCAP log file (default: the config's `[log] path`).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Override the backend's device (serial path or CAN interface).
    #[arg(long)]
    pub port: Option<String>,
    /// Allow a hardware backend to output anything but 0 V.
    #[arg(long)]
    pub arm: bool,
    /// Do not request SCHED_FIFO / mlockall / timer slack (real-time runs).
    #[arg(long)]
    pub no_realtime: bool,
    /// Write no MCAP file at all (only with --virtual-time: for measuring the loop's
    /// throughput).
    #[arg(long, requires = "virtual_time")]
    pub no_log: bool,
    /// Serve a Foxglove live view (WebSocket, read-only) on ADDR (default: `[live] bind`,
    /// 127.0.0.1:8765), fed by the log writer (so not with --no-log). Put it after CONFIG,
    /// or write --live=ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, conflicts_with = "no_log")]
    pub live: Option<Option<String>>,
    /// Allow --live on a non-loopback address (anyone who can reach it sees the run).
    #[arg(long, requires = "live")]
    pub live_bind_any: bool,
    /// Print the final summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Binds the live view if `--live` was given: before anything else is output, so a port in
/// use is an exit 2 that names it.
fn start_live(a: &RunArgs, cfg: &Config) -> Result<Option<LiveServer>, CliError> {
    let Some(addr) = &a.live else {
        return Ok(None);
    };
    let text = addr.as_deref().unwrap_or(&cfg.live.bind);
    let bad = |e: &dyn std::fmt::Display| CliError::bad_input(format!("--live: {e}"));
    let bind = parse_bind(text).map_err(|e| bad(&e))?;
    let exposed = check_exposure(bind, a.live_bind_any).map_err(|e| bad(&e))?;
    let server = LiveServer::start(&LiveOptions {
        bind,
        hz: cfg.live.hz,
        name: "precess".to_owned(),
    })
    .map_err(|e| match e {
        live::LiveError::Start { .. } => CliError::failure(format!("--live: {e}")),
        e => bad(&e),
    })?;
    if exposed {
        eprintln!(
            "warning: the live view listens on {} (not loopback): anyone who can reach this \
             machine can watch the run (read-only)",
            server.local_addr()
        );
    }
    Ok(Some(server))
}

/// `{timestamp}` → UTC `YYYYMMDDTHHMMSSZ`.
fn timestamp() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil from days (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Everything `precess run` checks before it touches a file or a device (exit code 2).
struct Prepared {
    cfg: Config,
    config_name: String,
    actuator: precess::actuation::Actuator,
    backend: BackendPlan,
    /// The servo, with `[servo]`.
    servo: Option<Servo>,
    /// `None` with `--no-log`: no file at all.
    log_path: Option<PathBuf>,
    /// The live view (`--live`), already listening.
    live: Option<LiveServer>,
}

/// The config, the arguments, the model, the backend's settings and the log path: all
/// checked, nothing opened but the live view's socket (`--live`, bound first so that a port
/// in use is an exit 2 before anything else is output).
fn prepare(a: &RunArgs, verbosity: Verbosity) -> Result<Prepared, CliError> {
    let cfg = match &a.config {
        Some(p) => Config::load(p),
        None => Config::load_embedded_default(),
    }
    .map_err(|e| CliError::bad_input(e.to_string()))?;
    let config_name = a.config.as_ref().map_or_else(
        || "embedded config/sim.toml".to_owned(),
        |p| p.display().to_string(),
    );
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::bad_input(format!(
            "--duration {d}: must be a finite number of seconds > 0"
        )));
    }
    let live = start_live(a, &cfg)?;
    if let Some(server) = &live
        && !verbosity.is_quiet()
    {
        eprintln!(
            "live view: {} (Foxglove or Lichtblick: Open connection → Foxglove WebSocket), \
             {} Hz",
            server.url(),
            server.hz()
        );
    }
    let shell = cfg
        .shell_params()
        .map_err(|e| CliError::bad_input(format!("{config_name}: {e}")))?;
    if let Some(w) = shell.validity_warning() {
        eprintln!("warning: {w}");
    }
    let actuator = cfg
        .actuator()
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    // The servo (with [servo]): its model, limits and reference check come before any
    // file or device is opened, so a refused reference outputs nothing.
    let servo = match &cfg.servo {
        Some(_) => Some(servo_of(&cfg, &config_name)?),
        None => None,
    };
    let opts = HardwareOptions {
        port: a.port.clone(),
        arm: a.arm,
    };
    let backend = cfg.backend_plan(&opts).map_err(|e| match e {
        FactoryError::BadInput(m) => CliError::bad_input(format!("{config_name}: {m}")),
        other => CliError::failure(other.to_string()),
    })?;
    if a.port.is_some() && cfg.backend.kind == BackendKind::Sim {
        eprintln!("note: --port is ignored by the sim backend");
    }
    let log_path = if a.no_log {
        None
    } else {
        let path = a
            .log
            .clone()
            .unwrap_or_else(|| PathBuf::from(cfg.log.path.replace("{timestamp}", &timestamp())));
        refuse_config_as_log(&path, &cfg)?;
        Some(path)
    };
    Ok(Prepared {
        cfg,
        config_name,
        actuator,
        backend,
        servo,
        log_path,
        live,
    })
}

/// The log must not overwrite a file the config was read from (the config, an include).
fn refuse_config_as_log(log: &Path, cfg: &Config) -> Result<(), CliError> {
    let canonical = std::fs::canonicalize(log).ok().or_else(|| {
        let parent = log.parent().filter(|p| !p.as_os_str().is_empty());
        let dir = std::fs::canonicalize(parent.unwrap_or(Path::new("."))).ok()?;
        Some(dir.join(log.file_name()?))
    });
    let Some(canonical) = canonical else {
        return Ok(()); // The log's directory does not exist yet: it is no config file.
    };
    if let Some(f) = cfg
        .provenance
        .files()
        .iter()
        .find(|f| Path::new(f.as_str()) == canonical)
    {
        return Err(CliError::bad_input(format!(
            "--log {}: is the config file {f}: refusing to overwrite it",
            log.display()
        )));
    }
    Ok(())
}

/// The open run log.
struct OpenLog {
    writer: LogWriter,
    sender: LogSender,
    path: PathBuf,
    /// The validated config as written in the `config` record (its hash goes into `run`).
    validated_toml: String,
}

/// Creates (and locks) the log, feeding the live view if there is one: a bad path or a log
/// another run holds is bad input.
fn open_log(p: &Prepared) -> Result<Option<OpenLog>, CliError> {
    let Some(path) = &p.log_path else {
        return Ok(None);
    };
    let toml = p
        .cfg
        .to_toml_string()
        .map_err(|e| CliError::failure(e.to_string()))?;
    let json = p
        .cfg
        .to_json()
        .map_err(|e| CliError::failure(e.to_string()))?;
    let mut options = LogOptions::default().with_config(toml.clone(), json);
    options.scene = p.cfg.log.scene_hz > 0.0;
    options.servo = p.servo.is_some();
    options.attachments = source_attachments(&p.cfg);
    options.live = p.live.clone();
    let (writer, sender) = LogWriter::create(path, options).map_err(|e| match e {
        LogError::Create { .. } | LogError::Locked { .. } => CliError::bad_input(e.to_string()),
        other => CliError::failure(other.to_string()),
    })?;
    if !writer.has_disk_reserve() {
        eprintln!(
            "warning: log {}: no disk space could be reserved; if the disk fills, the file's \
             end (the failure event and the summary) is lost",
            path.display()
        );
    }
    Ok(Some(OpenLog {
        writer,
        sender,
        path: path.clone(),
        validated_toml: toml,
    }))
}

/// Runs `precess run`: every check first (exit 2), then the log (exit 2 for a bad path),
/// then the backend (hardware handshake), then the loop.
pub fn run(a: RunArgs, verbosity: Verbosity) -> CliResult {
    precess::runtime::signals::ignore_signals()
        .map_err(|e| CliError::failure(format!("cannot set the signal dispositions: {e}")))?;
    let prepared = prepare(&a, verbosity)?;
    let log = open_log(&prepared)?;
    let Prepared {
        cfg,
        config_name,
        mut actuator,
        backend,
        mut servo,
        live,
        ..
    } = prepared;
    let sender = log.as_ref().map(|l| l.sender.clone());
    install_tracing(sender.clone(), settings_epoch(a.virtual_time), verbosity);
    let log_name = log
        .as_ref()
        .map_or_else(|| "none".to_owned(), |l| l.path.display().to_string());
    tracing::info!(config = %config_name, log = %log_name, virtual_time = a.virtual_time, "run starting");
    let control = watch_signals(&a, &cfg, sender.clone())?;

    let backend = match backend.open() {
        Ok(b) => b,
        Err(e) => {
            return Err(backend_not_opened(
                e,
                &config_name,
                log,
                sender,
                live.as_ref(),
            ));
        }
    };

    #[cfg(debug_assertions)]
    let backend = super::test_hooks::wrap(backend);
    let mut backend = backend;
    if let Ok(mut slot) = control.emergency.lock() {
        *slot = backend.emergency_stop();
    }
    let rate_hz = cfg.r#loop.rate_hz;
    let total_ticks = (cfg.duration_s() * f64::from(rate_hz)).round() as u64;
    let bar = if verbosity.is_quiet() || a.json {
        indicatif::ProgressBar::hidden()
    } else {
        progress::run_bar(control.progress.clone(), total_ticks, f64::from(rate_hz))
    };

    let settings = LoopSettings::from_config(
        &cfg,
        &LoopOptions {
            duration_s: a.duration,
            virtual_time: a.virtual_time,
            scene: true,
        },
    );
    let started = std::time::Instant::now();
    let (mut clock, realtime) = RunClock::start(&a, sender.as_ref())?;
    if let Some(l) = &log {
        write_run_metadata(
            l,
            &RunFacts {
                validated_toml: &l.validated_toml,
                config_name: &config_name,
                config: &cfg,
                arm: a.arm,
                virtual_time: a.virtual_time,
                realtime,
                live_url: live.as_ref().map(LiveServer::url),
            },
        );
    }
    let clock = clock.as_dyn();
    let result = match servo.as_mut() {
        Some(s) => run_servo_loop(
            clock,
            backend.as_mut(),
            &mut actuator,
            s,
            sender.as_ref(),
            &settings,
            &control.stop,
            &control.progress,
        ),
        None => run_loop(
            clock,
            backend.as_mut(),
            &mut actuator,
            sender.as_ref(),
            &settings,
            &control.stop,
            &control.progress,
        ),
    };
    control.watchdog_armed.store(false, Ordering::Release);
    if !a.virtual_time {
        precess::runtime::release_cpu_dma_latency();
    }
    bar.finish_and_clear();
    drop(backend);
    let report = result.map_err(|e| CliError::failure(e.to_string()))?;
    let end = teardown(log, sender, live.as_ref());
    let log_name = end
        .path
        .as_ref()
        .map_or_else(|| "none (--no-log)".to_owned(), |p| p.display().to_string());
    if a.json {
        print_json(&report, &end, started.elapsed());
    } else if !verbosity.is_quiet() {
        print_report(&report, &log_name, &end.stats, started.elapsed());
        print_live_stats(&end.stats, cfg.live.hz);
    }
    exit_status(&report, &cfg, &log_name, end.error)
}

/// A backend that did not open: the log finished and the live view stopped, the error as
/// the exit (2 for bad input, else 1).
fn backend_not_opened(
    e: FactoryError,
    config_name: &str,
    log: Option<OpenLog>,
    sender: Option<LogSender>,
    live: Option<&LiveServer>,
) -> CliError {
    let message = format!("{e}; nothing was written beyond the start-up");
    tracing::error!("{message}");
    let end = teardown(log, sender, live);
    if let (Some(path), Some(le)) = (&end.path, &end.error) {
        eprintln!("precess: log {}: {le}", path.display());
    }
    match e {
        FactoryError::BadInput(m) => CliError::bad_input(format!("{config_name}: {m}")),
        _ => CliError::failure(message),
    }
}

/// `--json`: the run's summary on stdout.
fn print_json(report: &LoopReport, end: &LogEnd, wall: Duration) {
    let log = end.path.as_deref().map(|p| super::run_json::LogOutcome {
        path: p,
        stats: &end.stats,
        error: end.error.as_ref(),
    });
    println!("{}", super::run_json::summary_json(report, log, wall));
}

/// The live view's statistics on stderr, if it ran.
fn print_live_stats(stats: &LogStats, hz: f64) {
    if let Some(l) = &stats.live {
        eprintln!(
            "live view: {} client(s), {} messages sent, {} held back by the {hz} Hz \
             decimation, {} outbox-full notice(s)",
            l.clients, l.published, l.decimated, l.overflow_notices
        );
    }
}

/// What stops the loop from outside and what the watchdog needs: the stop signal, the loop's
/// progress, the backend's emergency stop (filled in once the backend is open) and whether
/// the watchdog is still armed.
struct RunControl {
    stop: StopSignal,
    progress: Progress,
    emergency: Arc<Mutex<Option<EmergencyStop>>>,
    watchdog_armed: Arc<AtomicBool>,
}

/// Installs the signal handlers (first signal: ramp down; second: 0 V now) and the watchdog
/// for a loop stuck after a signal.
fn watch_signals(
    a: &RunArgs,
    cfg: &Config,
    sender: Option<LogSender>,
) -> Result<RunControl, CliError> {
    let control = RunControl {
        stop: StopSignal::new(),
        progress: Progress::new(),
        emergency: Arc::default(),
        watchdog_armed: Arc::new(AtomicBool::new(true)),
    };
    let watchdog = Watchdog {
        progress: control.progress.clone(),
        timeout: Watchdog::timeout_for_rate(cfg.r#loop.rate_hz),
        armed: control.watchdog_armed.clone(),
        on_hang: emergency_action(
            control.emergency.clone(),
            sender,
            control.progress.clone(),
            (a.virtual_time, cfg.r#loop.rate_hz),
        ),
    };
    precess::runtime::signals::watch_with_watchdog(
        control.stop.clone(),
        "signal received: ramping down to 0 V (again: 0 V at once)",
        "second signal: 0 V now",
        watchdog,
    )
    .map_err(|e| CliError::failure(format!("cannot install the signal handlers: {e}")))?;
    Ok(control)
}

/// The run's clock: virtual (`--virtual-time`) or the monotonic clock after the real-time
/// set-up.
enum RunClock {
    Virtual(VirtualClock),
    Real(MonotonicClock),
}

impl RunClock {
    /// The clock, and the real-time set-up as the `run` record states it. In real time the
    /// set-up is applied (unless `--no-realtime`) and reported as a `realtime` event.
    fn start(a: &RunArgs, sender: Option<&LogSender>) -> Result<(Self, String), CliError> {
        if a.virtual_time {
            return Ok((
                Self::Virtual(VirtualClock::new()),
                "none: virtual time".to_owned(),
            ));
        }
        let mut clock = MonotonicClock::new().map_err(|e| CliError::failure(e.to_string()))?;
        let opts = if a.no_realtime {
            RealtimeOptions::none()
        } else {
            RealtimeOptions::best_effort()
        };
        let rt = precess::runtime::apply(&opts);
        let now = clock.now_ns();
        if let Some(s) = sender {
            s.send(Record::event(
                clock.to_unix_epoch_ns(now),
                0.0,
                EventKind::Realtime,
                EventDetail::Text(rt.to_string()),
            ));
        }
        Ok((Self::Real(clock), rt.to_string()))
    }

    fn as_dyn(&mut self) -> &mut dyn Clock {
        match self {
            Self::Virtual(c) => c,
            Self::Real(c) => c,
        }
    }
}

/// Writes the `run` metadata record. Does not wait (the backend is running). It fails only
/// if the log already failed, which the loop sees and stops on.
fn write_run_metadata(l: &OpenLog, facts: &RunFacts<'_>) {
    if let Err(e) = l
        .writer
        .write_metadata(RUN_METADATA_NAME, run_metadata(facts))
    {
        tracing::error!("log {}: the run metadata record: {e}", l.path.display());
    }
}

/// How the run's log ended.
struct LogEnd {
    /// The log file (`None` with `--no-log`).
    path: Option<PathBuf>,
    /// Its statistics (default if there is no log or finishing it failed).
    stats: LogStats,
    /// The error that finished the log, if any.
    error: Option<LogError>,
}

/// The end of a run, after the loop or after a backend that did not open: the log finished
/// (the run's own sender dropped first), then the live view stopped.
fn teardown(log: Option<OpenLog>, sender: Option<LogSender>, live: Option<&LiveServer>) -> LogEnd {
    drop(sender);
    let end = match log {
        None => LogEnd {
            path: None,
            stats: LogStats::default(),
            error: None,
        },
        Some(l) => {
            let (stats, error) = match l.writer.finish() {
                Ok(stats) => (stats, None),
                Err(e) => (LogStats::default(), Some(e)),
            };
            LogEnd {
                path: Some(l.path),
                stats,
                error,
            }
        }
    };
    if let Some(server) = live {
        server.stop();
    }
    end
}

/// The exit of a run whose loop returned a report: exit 1 for a lost feedback, a backend
/// fault or a failed log, naming it.
fn exit_status(
    report: &LoopReport,
    cfg: &Config,
    log_name: &str,
    log_error: Option<LogError>,
) -> CliResult {
    if let LoopExit::FeedbackLost { silent_ms } = &report.exit {
        return Err(CliError::failure(format!(
            "servo: no feedback sample for {silent_ms:.0} ms (servo.feedback_abort_ms): soft stop \
             to 0 V"
        )));
    }
    if let LoopExit::Fault {
        error,
        safe_state_ok,
    } = &report.exit
    {
        return Err(CliError::failure(format!(
            "backend fault: {error}; safe state {}{}",
            if *safe_state_ok {
                "reached (0 V)"
            } else {
                "NOT confirmed"
            },
            if report.recoveries > 0 {
                format!(
                    "; after {} recoveries (backend.max_recoveries = {})",
                    report.recoveries, cfg.backend.max_recoveries
                )
            } else {
                String::new()
            }
        )));
    }
    if let Some(e) = log_error {
        return Err(CliError::failure(format!(
            "log {log_name}: {e}; the run was stopped (soft stop to 0 V) when the log failed"
        )));
    }
    if report.log_failed {
        return Err(CliError::failure(format!(
            "log {log_name} failed during the run; the run was stopped (soft stop to 0 V)"
        )));
    }
    Ok(())
}

/// The watchdog's action for a loop stuck after a stop signal: 0 V through the backend's I/O
/// thread (hardware), a `fault` event, the log finished.
fn emergency_action(
    emergency: Arc<Mutex<Option<EmergencyStop>>>,
    sender: Option<LogSender>,
    progress: Progress,
    (virtual_time, rate_hz): (bool, u32),
) -> Box<dyn FnOnce() + Send> {
    Box::new(move || {
        let handle = emergency.lock().ok().and_then(|s| s.clone());
        if let Some(h) = handle {
            let confirmed = h.trigger();
            eprintln!(
                "precess: 0 V codes {}",
                if confirmed {
                    "confirmed by the I/O thread"
                } else {
                    "NOT confirmed (the far end's watchdog drops it to 0 V)"
                }
            );
        }
        if let Some(s) = sender {
            let t_s = progress.tick() as f64 / f64::from(rate_hz.max(1));
            let now_ns = if virtual_time {
                (t_s * 1e9) as u64
            } else {
                SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64)
            };
            s.send(Record::event(
                now_ns,
                t_s,
                EventKind::Fault,
                EventDetail::Fault {
                    channel: None,
                    reason: FaultReason::TickHung,
                },
            ));
            if !s.finish_now(Duration::from_secs(3)) {
                eprintln!("precess: the log could not be finished in time");
            }
        }
    })
}

fn print_report(r: &LoopReport, log: &str, stats: &LogStats, wall: Duration) {
    let how = match &r.exit {
        _ if r.log_failed => "STOPPED (the log failed)".to_owned(),
        LoopExit::Completed => "completed".to_owned(),
        LoopExit::Stopped { signals } => format!("stopped by {signals} signal(s)"),
        LoopExit::Fault { .. } => "FAULT".to_owned(),
        LoopExit::FeedbackLost { .. } => "STOPPED: feedback lost".to_owned(),
    };
    let t = &r.timing;
    let trips = if r.trips > 0 {
        format!("{} trips, {} recoveries; ", r.trips, r.recoveries)
    } else {
        String::new()
    };
    eprintln!(
        "run {how}: {} ticks in {:.3} s wall; lateness p50 {:.1} µs p99 {:.1} µs max {:.1} µs; {} overruns, {} skipped; \
         {trips}{} snaps; clamped ticks {:?}; last output {:?} V; log {} ({} records, {} dropped)",
        t.ticks,
        wall.as_secs_f64(),
        t.lateness_us.p50,
        t.lateness_us.p99,
        t.lateness_us.max,
        t.overruns,
        t.skipped,
        r.snaps,
        r.clamped_ticks,
        r.last_out_v,
        log,
        stats.records_written,
        stats.records_dropped
    );
    if let Some(s) = &r.servo {
        eprintln!(
            "servo: {} snaps detected, {} outliers rejected, feedback lost {} time(s); \
             unreachable bands of the plant (learned) {:?} rad, of the model {:?} rad",
            s.snaps, s.outliers, s.feedback_lost, s.learned_bands, s.model_bands
        );
    }
}

/// The servo of `cfg` (exit 2 if its reference cannot be reached), its limits on stderr.
fn servo_of(cfg: &Config, config_name: &str) -> Result<Servo, CliError> {
    let servo = cfg
        .servo_plan()
        .and_then(|plan| Servo::new(&plan))
        .map_err(|e| CliError::bad_input(format!("{config_name}: {e}")))?;
    let l = servo.limits();
    eprintln!(
        "servo: {} shape at {} V; rate limit |dφ/dt| ≤ {:.3} rad/s, |d²φ/dt²| ≤ {:.3} rad/s² \
         (ω_n,min = {:.2} rad/s); {} unreachable band(s) of the model",
        cfg.shape().name(),
        cfg.waveform.amplitude_v,
        l.velocity_rad_per_s,
        l.acceleration_rad_per_s2,
        servo.table().omega_n_min(),
        servo.table().bands().count()
    );
    Ok(servo)
}

/// Log times for `/log`: Unix-epoch ns in real time, ns since the start in virtual time.
fn settings_epoch(virtual_time: bool) -> Option<Instant> {
    virtual_time.then(Instant::now)
}

/// tracing → stderr (`-v`/`-q`/`RUST_LOG`, default warnings and errors) and, with a log,
/// → `/log` (info and above).
fn install_tracing(
    sender: Option<LogSender>,
    virtual_start: Option<Instant>,
    verbosity: Verbosity,
) {
    let layer = sender.map(|s| {
        let layer = McapTracingLayer::new(s);
        match virtual_start {
            Some(start) => layer.with_clock(move || {
                let ns = start.elapsed().as_nanos() as u64;
                (ns, ns as f64 * 1e-9)
            }),
            None => layer,
        }
    });
    logging::install(verbosity, layer);
}
