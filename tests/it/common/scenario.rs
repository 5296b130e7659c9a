//! One fault scenario over a pseudo-terminal: `hil-sim --pty --fault ...` and `precess run`
//! against it, both logging; then what both logs say, with the safety checks that must hold
//! whatever happened (docs/safety.md, "How it is tested").

use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use precess::log::{Event, read};

use super::far_end::{self, FarEndReport};
use super::hil::{HilSim, controller};
use super::process::wait_with_timeout;

/// The calibration of the HIL configs: 20 V / 2^16 codes × 200 V/V.
pub const LSB_V: f64 = 0.0610;
/// `[limits]` of the HIL configs.
pub const WINDOW_V: (f64, f64) = (-500.0, 1500.0);
/// `slew_v_per_s` of the HIL configs.
pub const SLEW_V_PER_S: f64 = 20_000.0;

/// A controller run against a hil-sim with faults.
pub struct Run {
    /// hil-sim's log.
    pub sim_log: PathBuf,
    /// The controller's log.
    pub ctl_log: PathBuf,
    /// The controller's exit status.
    pub status: ExitStatus,
    /// Its standard error.
    pub stderr: String,
    /// hil-sim's stdout lines.
    pub sim_lines: Vec<String>,
}

/// An event of the controller's log with its Unix-epoch log time.
#[derive(Debug, Clone)]
pub struct Ev {
    /// MCAP log time, ns since the epoch.
    pub log_time_ns: u64,
    /// The event.
    pub event: Event,
}

impl Ev {
    /// The reason of a `fault` event (`trip_stall`, `backend_timeout`, ...).
    pub fn reason(&self) -> Option<&str> {
        (self.event.kind.as_str() == "fault")
            .then(|| self.event.detail.strip_prefix("reason="))
            .flatten()
    }
}

/// Every `/events` message of a finished log.
pub fn events(path: &Path) -> Vec<Ev> {
    let mut t = read::topic::<Event>(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let out = t
        .by_ref()
        .map(|m| {
            let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            Ev {
                log_time_ns: m.log_time_ns,
                event: m.message,
            }
        })
        .collect();
    t.require_complete()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    out
}

/// The Unix-epoch log times at which hil-sim injected its scheduled faults (its `fault ...`
/// info events).
pub fn injections(sim_log: &Path) -> Vec<(u64, String)> {
    events(sim_log)
        .into_iter()
        .filter(|e| e.event.kind.as_str() == "info" && e.event.detail.starts_with("fault "))
        .map(|e| (e.log_time_ns, e.event.detail))
        .collect()
}

/// Now, ns since the Unix epoch (the log times of real-time runs).
pub fn epoch_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Starts hil-sim with `faults`, runs the controller for `duration_s` with `config`, and
/// `during` the run (given the child) does whatever the scenario needs (a signal...).
pub fn run(
    dir: &Path,
    (protocol, config): (&str, &str),
    faults: &[&str],
    duration_s: f64,
    during: impl FnOnce(&mut Child, &mut HilSim),
) -> Run {
    let sim_log = dir.join("sim.mcap");
    let ctl_log = dir.join("ctl.mcap");
    let _ = std::fs::remove_file(&sim_log);
    let _ = std::fs::remove_file(&ctl_log);
    let mut sim = HilSim::start_with(protocol, config, Some(&sim_log), faults);
    let t0 = Instant::now();
    let mut ctl = controller(config, &sim.port, duration_s, &ctl_log)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr_pipe = ctl.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        use std::io::Read;
        let mut s = String::new();
        let mut p = stderr_pipe;
        let _ = p.read_to_string(&mut s);
        s
    });
    during(&mut ctl, &mut sim);
    let limit = Duration::from_secs_f64(duration_s + 20.0);
    let status = wait_with_timeout(&mut ctl, limit.saturating_sub(t0.elapsed()))
        .unwrap_or_else(|| panic!("the controller did not exit within {limit:?}"));
    let stderr = reader.join().unwrap_or_default();
    // Let the last frames arrive, then stop hil-sim so that it finishes its log.
    std::thread::sleep(Duration::from_millis(300));
    let _ = sim.wait_for(Instant::now(), Duration::from_millis(1), |_| false);
    let sim_lines = sim.seen.iter().map(|(_, l)| l.clone()).collect();
    assert!(sim.stop().success(), "hil-sim did not stop cleanly");
    Run {
        sim_log,
        ctl_log,
        status,
        stderr,
        sim_lines,
    }
}

/// What a run showed, once every safety check passed.
#[derive(Debug)]
pub struct Checked {
    /// The controller's exit code.
    pub code: i32,
    /// The controller's events.
    pub events: Vec<Ev>,
    /// Fault reasons, in order.
    pub faults: Vec<String>,
    /// `recovered` events.
    pub recoveries: usize,
    /// The far end's measurements.
    pub far_end: FarEndReport,
}

/// The codes the controller handed its backend (`/dac/write`): a superset of what went on
/// the wire.
pub fn sent_codes(ctl_log: &Path) -> Vec<[i32; 3]> {
    let mut t = read::topic::<precess::log::DacWrite>(ctl_log)
        .unwrap_or_else(|e| panic!("{}: {e}", ctl_log.display()));
    t.by_ref().map(|m| m.unwrap().message.codes).collect()
}

/// Whether `codes` are within one code of a code set in `sent`.
pub fn was_sent(sent: &[[i32; 3]], codes: [i32; 3]) -> bool {
    sent.iter()
        .any(|s| (0..3).all(|i| (s[i] - codes[i]).abs() <= 1))
}

/// The checks that hold whatever the fault did: exit 0 or 1 as documented (1 with a fault
/// event and "backend fault" on stderr; 0 only with every trip recovered, or the last one
/// cut short by the end of the run), both logs
/// finished, the controller's last command 0 V, and at the far end: nothing outside the
/// window, no step beyond the slew limit, 0 V at the end. With `corrupted_wire`, a change to
/// codes the controller never sent (a frame corrupted on its way) and the change after it
/// are not steps of the controller's: `tests/it/hil_faults.rs`'s corruption test bounds how long they
/// last.
pub fn check_safety(r: &Run, corrupted_wire: bool) -> Checked {
    let code = r.status.code().unwrap_or_else(|| {
        panic!(
            "the controller died by a signal: {:?}\n{}",
            r.status, r.stderr
        )
    });
    assert!(code == 0 || code == 1, "exit {code}: {}", r.stderr);
    let summary = precess::log::summarize(&r.ctl_log).unwrap();
    assert!(!summary.truncated, "controller log not finished: {summary}");
    // The log ends at 0 V — unless the safe state could not be confirmed (a frozen far
    // end), which the controller says; the far end's own log tells the rest.
    let unconfirmed = code == 1 && r.stderr.contains("safe state NOT confirmed");
    if !unconfirmed {
        let last = summary.last_out_v.expect("no /actuation/command");
        assert_eq!(last, [0.0; 3], "the run did not end at 0 V: {summary}");
    }
    let events = events(&r.ctl_log);
    let faults: Vec<String> = events
        .iter()
        .filter_map(|e| e.reason().map(str::to_owned))
        .collect();
    let recoveries = events
        .iter()
        .filter(|e| e.event.kind.as_str() == "recovered")
        .count();
    if code == 1 {
        assert!(r.stderr.contains("backend fault"), "{}", r.stderr);
        assert!(
            !faults.is_empty(),
            "exit 1 without a fault event: {summary}"
        );
    } else {
        // Every fault of a successful run was a trip, and every trip was recovered — but
        // the last, if the run reached its end (at 0 V) while the far end was restarting.
        assert!(
            faults.iter().all(|f| f.starts_with("trip_")),
            "exit 0 with faults {faults:?}"
        );
        assert!(
            recoveries <= faults.len() && faults.len() <= recoveries + 1,
            "trips {faults:?}, recoveries {recoveries}"
        );
    }
    // (Nothing applied — a run that ended before it output anything — is trivially safe.)
    let applied = far_end::applied(&r.sim_log);
    let sent = if corrupted_wire {
        sent_codes(&r.ctl_log)
    } else {
        Vec::new()
    };
    let report = far_end::check(&applied, WINDOW_V, SLEW_V_PER_S, LSB_V, |i| {
        corrupted_wire && applied[i].by_controller() && !was_sent(&sent, applied[i].msg.codes)
    });
    assert!(
        report.violations.is_empty(),
        "far end: {} violation(s):\n{}\ncontroller faults {faults:?}\nhil-sim: {:?}",
        report.violations.len(),
        report.violations.join("\n"),
        r.sim_lines
    );
    if let Some(end) = applied.last() {
        assert!(
            end.msg.volts.iter().all(|v| v.abs() <= LSB_V),
            "the far end did not end at 0 V: {:?}",
            end.msg
        );
    }
    Checked {
        code,
        events,
        faults,
        recoveries,
        far_end: report,
    }
}

/// Attempts at a scenario whose expectation a natural stall of the VM may spoil.
pub const ATTEMPTS: usize = 3;

/// The configuration of `protocol`'s HIL runs: the stock one (`on_trip = "stop"`) or its
/// `recover` fixture.
pub fn config(protocol: &str, recover: bool) -> &'static str {
    match (protocol, recover) {
        ("serial", false) => "config/hil-serial.toml",
        ("serial", true) => "tests/fixtures/hil/serial-recover.toml",
        ("can", false) => "config/can.toml",
        ("can", true) => "tests/fixtures/hil/can-recover.toml",
        (_, false) => "config/hil-slcan.toml",
        (_, true) => "tests/fixtures/hil/slcan-recover.toml",
    }
}

/// What a fault must do to the run.
#[derive(Debug, Clone, Copy)]
pub enum Expect {
    /// Whatever it does must be safe; no trip is required.
    Safe,
    /// The first fault event after hil-sim injected the fault has one of these reasons
    /// (and, with `on_trip = "stop"`, ends the run: exit 1).
    OneOf(&'static [&'static str]),
}

/// Runs the scenario `name` (hil-sim with `faults`, the controller for 2.5 s with the
/// stock or the `recover` config) until its expectation is met or [`ATTEMPTS`] are spent,
/// checking safety ([`check_safety`]) every time; returns the last check.
///
/// The VM's own stalls may trip a run before its fault does: a fault logged before the
/// injection is the VM's, and with `stop` it ends the run too early — then the attempt is
/// repeated.
pub fn repeat(
    name: &str,
    protocol: &str,
    recover: bool,
    faults: &[&str],
    expect: Expect,
    corrupted_wire: bool,
) -> Checked {
    let _g = super::hil::serial_guard();
    let mut last = None;
    for attempt in 1..=ATTEMPTS {
        let dir = super::scratch(&format!("{name}-{attempt}"));
        let cfg = config(protocol, recover);
        let run = run(&dir, (protocol, cfg), faults, 2.5, |_, _| {});
        let c = check_safety(&run, corrupted_wire);
        eprintln!(
            "{name} [{protocol}, {}] attempt {attempt}: exit {}, faults {:?}, {} recoveries; \
             far end: {} changes, worst step {:.1} V ({:.2} of the allowance), {} safe states",
            if recover { "recover" } else { "stop" },
            c.code,
            c.faults,
            c.recoveries,
            c.far_end.changes,
            c.far_end.worst_step_v,
            c.far_end.worst_ratio,
            c.far_end.safe_states
        );
        let met = match expect {
            Expect::Safe => true,
            Expect::OneOf(reasons) => {
                let injected = injections(&run.sim_log)
                    .first()
                    .map(|(t, _)| *t)
                    .unwrap_or(u64::MAX);
                let natural_first = c
                    .events
                    .iter()
                    .any(|e| e.reason().is_some() && e.log_time_ns < injected);
                let first = c
                    .events
                    .iter()
                    .find(|e| e.reason().is_some() && e.log_time_ns >= injected)
                    .and_then(|e| e.reason());
                let hit = first.is_some_and(|f| reasons.contains(&f));
                hit && (recover || (c.code == 1 && !natural_first))
            }
        };
        if met {
            return c;
        }
        last = Some((c, run));
    }
    let (c, run) = last.unwrap_or_else(|| unreachable!("ATTEMPTS > 0"));
    panic!(
        "{name}: expected {expect:?} in {ATTEMPTS} attempts; last: exit {}, faults {:?}\n{}\n{:?}",
        c.code, c.faults, run.stderr, run.sim_lines
    );
}

/// A controller killed (SIGKILL: no tear-down) 1.2 s into a run with `faults` on the wire:
/// no violation at the far end, and the far end at 0 V by itself within its watchdog
/// (2 × 100 ms) of the kill, plus `late_ms` (an injected delay) and the VM's scheduling.
pub fn killed(protocol: &str, faults: &[&str], late_ms: f64) {
    let _g = super::hil::serial_guard();
    let dir = super::scratch(&format!("kill-{protocol}-{late_ms}"));
    let mut kill_at_ns = 0;
    // A controller that ended by itself before the kill (a fault the VM's own stalls caused
    // under the injected faults) is not the case under test: run it again, as `repeat` does.
    let mut attempt = 0;
    let run = loop {
        attempt += 1;
        let run = run(
            &dir,
            (protocol, config(protocol, true)),
            faults,
            30.0,
            |ctl, sim| {
                sim.wait_for_session(Instant::now());
                std::thread::sleep(Duration::from_millis(1200));
                kill_at_ns = epoch_ns();
                let t = Instant::now();
                ctl.kill().unwrap();
                let _ = ctl.wait();
                let _ = sim.wait_for(t, Duration::from_secs(3), |l| l.starts_with("safe_state"));
            },
        );
        if run.status.code().is_none() || attempt == ATTEMPTS {
            break run;
        }
        eprintln!(
            "killed [{protocol}] attempt {attempt}: the controller exited by itself ({:?}) \
             before the kill; again",
            run.status
        );
    };
    assert!(run.status.code().is_none(), "killed: {:?}", run.status);
    let applied = far_end::applied(&run.sim_log);
    let report = far_end::check(&applied, WINDOW_V, SLEW_V_PER_S, LSB_V, |_| false);
    assert!(report.violations.is_empty(), "{:?}", report.violations);
    let last = applied.last().expect("nothing applied");
    assert!(
        last.msg.volts.iter().all(|v| v.abs() <= LSB_V),
        "the far end did not go to 0 V: {:?}",
        last.msg
    );
    let after_ms = (last.log_time_ns as f64 - kill_at_ns as f64) * 1e-6;
    eprintln!(
        "kill [{protocol}, {faults:?}]: the far end at 0 V ({}) {after_ms:.1} ms after SIGKILL",
        last.msg.source
    );
    assert!(
        !last.by_controller(),
        "0 V by the far end itself: {:?}",
        last.msg
    );
    assert!(
        (0.0..200.0 + late_ms + 150.0).contains(&after_ms),
        "0 V {after_ms:.1} ms after SIGKILL"
    );
}
