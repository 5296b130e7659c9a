//! `precess run CONFIG`: the real-time (or virtual-time) control loop.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use clap::Args;
use precess::config::{BackendKind, Config};
use precess::log::messages::EventKind;
use precess::log::{EventDetail, LogOptions, LogWriter, McapTracingLayer, Record};
use precess::runtime::control_loop::{
    LoopExit, LoopOptions, LoopReport, LoopSettings, Progress, StopSignal, run_loop,
};
use precess::runtime::{Clock, MonotonicClock, RealtimeOptions, VirtualClock};

use super::{CliError, CliResult, progress, watch_signals};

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
    /// Write no MCAP file (only with --virtual-time: for measuring the loop's throughput).
    #[arg(long, requires = "virtual_time")]
    pub no_log: bool,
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

/// Runs `precess run`.
pub fn run(a: RunArgs) -> CliResult {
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
    let shell = cfg
        .shell_params()
        .map_err(|e| CliError::bad_input(format!("{config_name}: {e}")))?;
    if let Some(w) = shell.validity_warning() {
        eprintln!("warning: {w}");
    }
    let mut actuator = cfg
        .actuator()
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    let rate_hz = cfg.r#loop.rate_hz;
    let opts = precess::backend::factory::HardwareOptions {
        port: a.port.clone(),
        arm: a.arm,
    };
    let mut backend = match precess::backend::factory::open_backend(&cfg, &opts) {
        Ok(b) => b,
        Err(precess::backend::factory::FactoryError::BadInput(m)) => {
            return Err(CliError::bad_input(format!("{config_name}: {m}")));
        }
        Err(e) => {
            return Err(CliError::failure(format!(
                "{e}; nothing was written beyond the start-up"
            )));
        }
    };
    if a.port.is_some() && cfg.backend.kind == BackendKind::Sim {
        eprintln!("note: --port is ignored by the sim backend");
    }

    let log_path = a
        .log
        .clone()
        .unwrap_or_else(|| PathBuf::from(cfg.log.path.replace("{timestamp}", &timestamp())));
    let toml = cfg
        .to_toml_string()
        .map_err(|e| CliError::failure(e.to_string()))?;
    let json = cfg
        .to_json()
        .map_err(|e| CliError::failure(e.to_string()))?;
    let mut options = LogOptions::default().with_config(toml, json);
    options.scene = cfg.log.scene_hz > 0.0;
    let log_path = if a.no_log {
        std::env::temp_dir().join(format!("precess-nolog-{}.mcap", std::process::id()))
    } else {
        log_path
    };
    let (writer, sender) =
        LogWriter::create(&log_path, options).map_err(|e| CliError::failure(e.to_string()))?;

    install_tracing(sender.clone(), settings_epoch(a.virtual_time));
    tracing::info!(config = %config_name, log = %log_path.display(), virtual_time = a.virtual_time, "run starting");
    let stop = StopSignal::new();
    watch_signals(
        &stop,
        "signal received: ramping down to 0 V (again: 0 V at once)",
    )?;
    let progress = Progress::new();
    let total_ticks = (cfg.duration_s() * f64::from(rate_hz)).round() as u64;
    let bar = progress::run_bar(progress.clone(), total_ticks, f64::from(rate_hz));

    let settings = LoopSettings::from_config(
        &cfg,
        &LoopOptions {
            duration_s: a.duration,
            virtual_time: a.virtual_time,
            scene: true,
        },
    );
    let started = std::time::Instant::now();
    let log_sender = (!a.no_log).then_some(&sender);
    let (mut virtual_clock, mut real_clock);
    let clock: &mut dyn Clock = if a.virtual_time {
        virtual_clock = VirtualClock::new();
        &mut virtual_clock
    } else {
        real_clock = MonotonicClock::new().map_err(|e| CliError::failure(e.to_string()))?;
        let opts = if a.no_realtime {
            RealtimeOptions::none()
        } else {
            RealtimeOptions::best_effort()
        };
        let rt = precess::runtime::apply(&opts);
        let now = real_clock.now_ns();
        sender.send(Record::event(
            real_clock.to_unix_epoch_ns(now),
            0.0,
            EventKind::Realtime,
            EventDetail::Text(rt.to_string()),
        ));
        &mut real_clock
    };
    let result = run_loop(
        clock,
        backend.as_mut(),
        &mut actuator,
        log_sender,
        &settings,
        &stop,
        &progress,
    );
    if !a.virtual_time {
        precess::runtime::release_cpu_dma_latency();
    }
    bar.finish_and_clear();
    let report = result.map_err(|e| CliError::failure(e.to_string()))?;
    let stats = writer
        .finish()
        .map_err(|e| CliError::failure(format!("log {}: {e}", log_path.display())))?;
    print_report(
        &report,
        &log_path,
        stats.records_written,
        stats.records_dropped,
        started.elapsed(),
    );
    match report.exit {
        LoopExit::Completed | LoopExit::Stopped { .. } => Ok(()),
        LoopExit::Fault {
            error,
            safe_state_ok,
        } => Err(CliError::failure(format!(
            "backend fault: {error}; safe state {}{}",
            if safe_state_ok {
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
        ))),
    }
}

fn print_report(r: &LoopReport, log: &Path, written: u64, dropped: u64, wall: Duration) {
    let how = match &r.exit {
        LoopExit::Completed => "completed".to_owned(),
        LoopExit::Stopped { signals } => format!("stopped by {signals} signal(s)"),
        LoopExit::Fault { .. } => "FAULT".to_owned(),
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
        log.display(),
        written,
        dropped
    );
}

/// Log times for `/log`: Unix-epoch ns in real time, ns since the start in virtual time.
fn settings_epoch(virtual_time: bool) -> Option<Instant> {
    virtual_time.then(Instant::now)
}

/// tracing → stderr (warnings and errors) and → `/log` (info and above).
fn install_tracing(sender: precess::log::LogSender, virtual_start: Option<Instant>) {
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    let mut layer = McapTracingLayer::new(sender);
    if let Some(start) = virtual_start {
        layer = layer.with_clock(move || {
            let ns = start.elapsed().as_nanos() as u64;
            (ns, ns as f64 * 1e-9)
        });
    }
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_filter(tracing_subscriber::filter::LevelFilter::WARN);
    let subscriber = tracing_subscriber::registry().with(layer).with(stderr);
    let _ = tracing::subscriber::set_global_default(subscriber);
}
