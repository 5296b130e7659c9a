//! `precess run --json`: the final summary as one JSON object on stdout.
//!
//! ```json
//! {"exit": "completed" | "stopped" | "fault" | "feedback_lost", "signals": 0,
//!  "fault": null | {"error", "safe_state_ok"}, "feedback_lost": null | {"silent_ms"},
//!  "wall_s": 0.31, "ticks": 64001, "last_tick": 64000,
//!  "timing": {"ticks", "lateness_us": {"p50", "p99", "p999", "max"}, "lateness_min_us",
//!             "work_us": {"p50", "p99", "max"}, "overruns", "skipped"},
//!  "snaps": 0, "trips": 0, "recoveries": 0,
//!  "clamped_ticks": [0, 0, 0], "slew_limited_ticks": [0, 0, 0],
//!  "nonfinite_commands": 0, "last_out_v": [0.0, 0.0, 0.0],
//!  "log": null (--no-log) | {"path", "records_written", "records_dropped", "bytes",
//!                            "failed", "error": null | "..."},
//!  "servo": null | {"snaps", "outliers", "feedback_lost", "aborted", "learned_bands",
//!                   "model_bands"},
//!  "live": null | {"clients", "subscriptions", "published", "decimated", "overflow_notices"}}
//! ```

use std::path::Path;
use std::time::Duration;

use precess::log::{LogError, LogStats};
use precess::runtime::control_loop::{LoopExit, LoopReport};
use serde_json::json;

/// How the run's log ended.
pub struct LogOutcome<'a> {
    /// The file.
    pub path: &'a Path,
    /// What it holds (zeros when finishing it failed).
    pub stats: &'a LogStats,
    /// Why it failed, if it did at the finish.
    pub error: Option<&'a LogError>,
}

/// The summary of a finished run as JSON text (`log`: `None` with `--no-log`).
pub fn summary_json(r: &LoopReport, log: Option<LogOutcome<'_>>, wall: Duration) -> String {
    let (exit, signals, fault, feedback_lost) = match &r.exit {
        LoopExit::Completed => ("completed", 0, None, None),
        LoopExit::Stopped { signals } => ("stopped", *signals, None, None),
        LoopExit::Fault {
            error,
            safe_state_ok,
        } => (
            "fault",
            0,
            Some(json!({"error": error.to_string(), "safe_state_ok": safe_state_ok})),
            None,
        ),
        LoopExit::FeedbackLost { silent_ms } => (
            "feedback_lost",
            0,
            None,
            Some(json!({ "silent_ms": silent_ms })),
        ),
    };
    let live = log.as_ref().and_then(|l| l.stats.live);
    let log = log.map(|l| {
        json!({
            "path": l.path.display().to_string(),
            "records_written": l.stats.records_written,
            "records_dropped": l.stats.records_dropped,
            "bytes": l.stats.bytes,
            "failed": r.log_failed || l.error.is_some(),
            "error": l.error.map(ToString::to_string),
        })
    });
    let servo = r.servo.as_ref().map(|s| {
        json!({
            "snaps": s.snaps,
            "outliers": s.outliers,
            "feedback_lost": s.feedback_lost,
            "aborted": s.aborted,
            "learned_bands": s.learned_bands,
            "model_bands": s.model_bands,
        })
    });
    let value = json!({
        "exit": exit,
        "signals": signals,
        "fault": fault,
        "feedback_lost": feedback_lost,
        "wall_s": wall.as_secs_f64(),
        "ticks": r.timing.ticks,
        "last_tick": r.last_tick,
        "timing": r.timing,
        "snaps": r.snaps,
        "trips": r.trips,
        "recoveries": r.recoveries,
        "clamped_ticks": r.clamped_ticks,
        "slew_limited_ticks": r.slew_limited_ticks,
        "nonfinite_commands": r.nonfinite_commands,
        "last_out_v": r.last_out_v,
        "log": log,
        "servo": servo,
        "live": live,
    });
    serde_json::to_string_pretty(&value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
