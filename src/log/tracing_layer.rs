//! [`McapTracingLayer`]: forwards `tracing` events to the `/log` topic.

use std::fmt::{self, Write as _};
use std::sync::Arc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use tracing::field::{Field, Visit};
use tracing::{Event as TracingEvent, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

use super::messages::{LogLevel, LogLine};
use super::record::Record;
use super::scene::FoxgloveTime;
use super::sender::LogSender;

/// Source of (MCAP log time in ns, run time `t_s` in s) for log lines.
pub type LogClock = Arc<dyn Fn() -> (u64, f64) + Send + Sync>;

/// A `tracing_subscriber` layer that sends every event at or above a level (INFO by default)
/// as a [`LogLine`] to `/log`, through the same queue as everything else.
///
/// Formatting allocates: this is for the non-real-time threads. The layer never disables
/// events for other layers; it filters on its own. By default the log time is the wall clock
/// (Unix-epoch ns) and `t_s` counts from the layer's creation; virtual-time runs should pass
/// their own clock with [`with_clock`](Self::with_clock).
pub struct McapTracingLayer {
    sender: LogSender,
    max_level: Level,
    clock: LogClock,
    /// The process named in `foxglove.Log` `name` (`precess`, `hil-sim`).
    process: &'static str,
}

impl fmt::Debug for McapTracingLayer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("McapTracingLayer")
            .field("max_level", &self.max_level)
            .finish_non_exhaustive()
    }
}

impl McapTracingLayer {
    /// Forwards INFO, WARN and ERROR events to `sender`.
    pub fn new(sender: LogSender) -> Self {
        let start = Instant::now();
        let clock: LogClock = Arc::new(move || {
            let unix_ns = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
            (unix_ns, start.elapsed().as_secs_f64())
        });
        Self {
            sender,
            max_level: Level::INFO,
            clock,
            process: "precess",
        }
    }

    /// Names the process in each line's `foxglove.Log` `name` (default `precess`).
    pub fn with_process_name(mut self, process: &'static str) -> Self {
        self.process = process;
        self
    }

    /// Forwards events up to `level` in verbosity (e.g. `Level::DEBUG` adds DEBUG).
    pub fn with_max_level(mut self, level: Level) -> Self {
        self.max_level = level;
        self
    }

    /// Uses `clock` for the log time (ns) and `t_s` (s) of each line.
    pub fn with_clock(mut self, clock: impl Fn() -> (u64, f64) + Send + Sync + 'static) -> Self {
        self.clock = Arc::new(clock);
        self
    }
}

/// Collects the `message` field and the other fields as ` key=value`.
#[derive(Default)]
struct LineVisitor {
    message: String,
    fields: String,
}

impl Visit for LineVisitor {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            let _ = write!(self.fields, " {}={value}", field.name());
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        } else {
            let _ = write!(self.fields, " {}={value:?}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for McapTracingLayer {
    fn on_event(&self, event: &TracingEvent<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        // Level order: ERROR < WARN < INFO < DEBUG < TRACE.
        if *meta.level() > self.max_level {
            return;
        }
        let mut visitor = LineVisitor::default();
        event.record(&mut visitor);
        let mut message = visitor.message;
        if !visitor.fields.is_empty() {
            if message.is_empty() {
                message = visitor.fields.trim_start().to_owned();
            } else {
                message.push_str(&visitor.fields);
            }
        }
        let (log_time_ns, t_s) = (self.clock)();
        self.sender.send(Record::log_line(
            log_time_ns,
            LogLine {
                t_s,
                level: LogLevel::from(*meta.level()),
                target: meta.target().to_owned(),
                message,
                timestamp: FoxgloveTime::from_ns(log_time_ns),
                name: format!("{}/{}", self.process, meta.target()),
                file: meta.file().unwrap_or_default().to_owned(),
                line: meta.line().unwrap_or(0),
            },
        ));
    }
}
