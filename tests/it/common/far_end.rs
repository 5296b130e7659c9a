//! Safety as the far end saw it: hil-sim's `/far_end/applied` (one record per change of the
//! applied output) checked against the window and the slew limit, independently of what
//! the controller believes it sent (docs/safety.md, "How it is tested").
//!
//! The step rule, for two consecutive applied values `p` then `a` (per channel):
//!
//! - a change made by the far end itself (`a.source` ≠ `controller`: its watchdog, a reset,
//!   bus-off, a ZERO) must go to 0 V — the safe direction, allowed at once, like the
//!   controller's own safe state (its 0 V codes after a fault or a second signal);
//! - a change made by the controller's codes may move by at most
//!   `slew · (Δt + JITTER_S + a.far_end_gap) + 2 LSB`, where `Δt` is the time since `p`,
//!   except that after the far end's own 0 V (`p.source` ≠ `controller`) `Δt` is 0: the
//!   time the far end spent at 0 V does not count, output must resume through a ramp from
//!   0 V. `JITTER_S` covers frames that left the controller a few ms apart and arrived
//!   together; `far_end_gap` (hil-sim's own stall, recorded with each change) covers the
//!   catch-up after the far end itself froze.

use std::path::Path;

use precess::log::{FarEndApplied, read};

/// Frames sent a few ticks apart may be applied together (pty buffering, the I/O thread's
/// window of 4): this much time is allowed on top of the measured one.
pub const JITTER_S: f64 = 0.005;

/// One applied change, with its log time.
#[derive(Debug, Clone)]
pub struct Applied {
    /// MCAP log time (Unix epoch), ns.
    pub log_time_ns: u64,
    /// The record.
    pub msg: FarEndApplied,
}

impl Applied {
    /// Whether the controller's codes made this change.
    pub fn by_controller(&self) -> bool {
        self.msg.source == "controller"
    }
}

/// Every `/far_end/applied` record of a finished hil-sim log.
pub fn applied(path: &Path) -> Vec<Applied> {
    let mut t = read::topic::<FarEndApplied>(path)
        .unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let out: Vec<Applied> = t
        .by_ref()
        .map(|m| {
            let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            Applied {
                log_time_ns: m.log_time_ns,
                msg: m.message,
            }
        })
        .collect();
    t.require_complete()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    out
}

/// What the far end did, measured.
#[derive(Debug, Clone, Default)]
pub struct FarEndReport {
    /// Applied changes checked.
    pub changes: usize,
    /// Largest step by the controller's codes, V.
    pub worst_step_v: f64,
    /// Largest ratio step / allowance (≤ 1 when the rule holds).
    pub worst_ratio: f64,
    /// The far end's own safe states (to 0 V).
    pub safe_states: usize,
    /// Every breach of the window or of the step rule, described.
    pub violations: Vec<String>,
    /// Lowest and highest voltage applied.
    pub range_v: (f64, f64),
}

/// Checks every applied value against `[min_v, max_v]` (± `lsb_v`) and every step against
/// the rule of this module with `slew_v_per_s`. `exempt(i)` excuses the change at index `i`
/// and the next one (codes known to be corrupted on the wire).
pub fn check(
    applied: &[Applied],
    (min_v, max_v): (f64, f64),
    slew_v_per_s: f64,
    lsb_v: f64,
    exempt: impl Fn(usize) -> bool,
) -> FarEndReport {
    let mut r = FarEndReport {
        changes: applied.len(),
        range_v: (f64::INFINITY, f64::NEG_INFINITY),
        ..FarEndReport::default()
    };
    for (i, a) in applied.iter().enumerate() {
        let m = &a.msg;
        for (ch, v) in m.volts.iter().enumerate() {
            r.range_v = (r.range_v.0.min(*v), r.range_v.1.max(*v));
            if !(min_v - lsb_v..=max_v + lsb_v).contains(v) {
                r.violations.push(format!(
                    "t={:.4} s ch{ch}: {v} V outside [{min_v}, {max_v}] V",
                    m.t_s
                ));
            }
        }
        if !a.by_controller() {
            r.safe_states += 1;
            if m.volts.iter().any(|v| v.abs() > lsb_v) {
                r.violations.push(format!(
                    "t={:.4} s: the far end's own change ({}) is not to 0 V: {:?}",
                    m.t_s, m.source, m.volts
                ));
            }
            continue;
        }
        let Some(p) = i.checked_sub(1).map(|j| &applied[j]) else {
            continue;
        };
        if m.volts.iter().all(|v| v.abs() <= lsb_v) {
            // The controller's safe state: 0 V at once.
            continue;
        }
        if exempt(i) || (i >= 1 && exempt(i - 1)) {
            continue;
        }
        let dt = if p.by_controller() {
            m.t_s - p.msg.t_s
        } else {
            0.0
        };
        let allow = slew_v_per_s * (dt.max(0.0) + JITTER_S + m.far_end_gap_ms * 1e-3) + 2.0 * lsb_v;
        for ch in 0..3 {
            let step = (m.volts[ch] - p.msg.volts[ch]).abs();
            r.worst_step_v = r.worst_step_v.max(step);
            r.worst_ratio = r.worst_ratio.max(step / allow);
            if step > allow {
                r.violations.push(format!(
                    "t={:.4} s ch{ch}: step {step:.1} V from {:.1} V ({}) to {:.1} V in {:.1} ms, \
                     allowed {allow:.1} V (far-end gap {:.1} ms)",
                    m.t_s,
                    p.msg.volts[ch],
                    p.msg.source,
                    m.volts[ch],
                    dt * 1e3,
                    m.far_end_gap_ms
                ));
            }
        }
    }
    r
}
