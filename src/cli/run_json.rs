//! `precess run --json`: the final summary as one JSON object on stdout.
//!
//! ```json
//! {"exit": "completed", "signals": 0, "fault": null, "wall_s": 0.31, "ticks": 64001,
//!  "timing": {"ticks", "lateness_us": {"p50", "p99", "p999", "max"}, "lateness_min_us",
//!             "work_us": {"p50", "p99", "max"}, "overruns", "skipped"},
//!  "snaps": 0, "clamped_ticks": [0, 0, 0], "slew_limited_ticks": [0, 0, 0],
//!  "nonfinite_commands": 0, "last_out_v": [0.0, 0.0, 0.0],
//!  "log": {"path", "records_written", "records_dropped", "bytes"},
//!  "live": null | {"clients", "subscriptions", "published", "decimated", "overflow_notices"}}
//! ```

use std::path::Path;
use std::time::Duration;

use precess::log::LogStats;
use precess::runtime::control_loop::{LoopExit, LoopReport};
use serde_json::json;

/// The summary of a finished run as JSON text.
pub fn summary_json(r: &LoopReport, log: &Path, stats: &LogStats, wall: Duration) -> String {
    let (exit, signals, fault) = match &r.exit {
        LoopExit::Completed => ("completed", 0, None),
        LoopExit::Stopped { signals } => ("stopped", *signals, None),
        LoopExit::Fault {
            error,
            safe_state_ok,
        } => (
            "fault",
            0,
            Some(json!({"error": error.to_string(), "safe_state_ok": safe_state_ok})),
        ),
    };
    let value = json!({
        "exit": exit,
        "signals": signals,
        "fault": fault,
        "wall_s": wall.as_secs_f64(),
        "ticks": r.timing.ticks,
        "last_tick": r.last_tick,
        "timing": r.timing,
        "snaps": r.snaps,
        "clamped_ticks": r.clamped_ticks,
        "slew_limited_ticks": r.slew_limited_ticks,
        "nonfinite_commands": r.nonfinite_commands,
        "last_out_v": r.last_out_v,
        "log": {
            "path": log.display().to_string(),
            "records_written": stats.records_written,
            "records_dropped": stats.records_dropped,
            "bytes": stats.bytes,
        },
        "live": stats.live,
    });
    serde_json::to_string_pretty(&value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
