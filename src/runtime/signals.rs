//! Signals → a [`StopSignal`] count, on a tokio current-thread runtime of its own (tokio
//! runs everything that is not the tick), and a watchdog for a tick that no longer runs.
//!
//! - SIGINT, SIGTERM, SIGHUP (a closed terminal, a dropped SSH session) and SIGQUIT count as
//!   stop requests: the first starts the soft stop, a second one means 0 V at once.
//! - SIGUSR1, SIGUSR2, SIGTSTP (Ctrl-Z: suspending a controller that holds the amplifier at
//!   voltage would trip its far end and leave the output to whoever resumes it), SIGTTIN,
//!   SIGTTOU (a background run writing to the terminal must not be stopped) and SIGXFSZ (a
//!   file-size limit then fails the write with `EFBIG`, which the log reports as a fault,
//!   instead of killing the process) are ignored. SIGPIPE is ignored by the Rust runtime.
//! - The watcher thread asks for SCHED_FIFO above the tick's priority when permitted, so a
//!   busy tick cannot starve it; it sleeps in the kernel until a signal arrives.
//! - [`Watchdog`]: once a signal has arrived, if the tick counter does not move for the
//!   watchdog's timeout (the tick is stuck somewhere), the watchdog's emergency action runs
//!   on the watcher thread (0 V through the backend's I/O thread, the log finished) and the
//!   process exits with code 1. A hang anywhere cannot make SIGTERM useless.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::control_loop::{Progress, StopSignal};

/// Priority of the signal-watcher thread under SCHED_FIFO (the tick asks for 80).
pub const WATCHER_PRIORITY: i32 = 90;

/// Exit code after the watchdog's emergency action (a runtime failure).
pub const EMERGENCY_EXIT_CODE: i32 = 1;

/// What the watcher does when the tick no longer runs after a signal.
pub struct Watchdog {
    /// The tick counter the loop publishes.
    pub progress: Progress,
    /// How long the counter may stand still after a signal before the tick counts as hung.
    pub timeout: Duration,
    /// Cleared once the loop has returned: from then on a still counter is normal.
    pub armed: Arc<AtomicBool>,
    /// The emergency action (0 V, log finished); the process exits after it.
    pub on_hang: Box<dyn FnOnce() + Send>,
}

impl Watchdog {
    /// The timeout for a loop ticking at `rate_hz`: 2 s, or three periods if longer.
    pub fn timeout_for_rate(rate_hz: u32) -> Duration {
        let three_periods = Duration::from_secs_f64(3.0 / f64::from(rate_hz.max(1)));
        three_periods.max(Duration::from_secs(2))
    }
}

/// Signals ignored for the whole process (see the module docs).
const IGNORED: [nix::sys::signal::Signal; 6] = {
    use nix::sys::signal::Signal::*;
    [SIGUSR1, SIGUSR2, SIGTSTP, SIGTTIN, SIGTTOU, SIGXFSZ]
};

/// Ignores the signals of the module docs for the whole process. [`watch`] does it too;
/// call it first where files are written before the watcher starts (a file-size limit
/// raises SIGXFSZ at the first write past it).
///
/// # Errors
/// The disposition could not be set.
pub fn ignore_signals() -> std::io::Result<()> {
    use nix::sys::signal::{SigHandler, signal};
    for s in IGNORED {
        // SAFETY: installing SIG_IGN runs no code of ours in signal context.
        unsafe { signal(s, SigHandler::SigIgn) }.map_err(std::io::Error::from)?;
    }
    Ok(())
}

fn raise_priority() {
    // Failure (not permitted) is harmless: the watcher then runs at normal priority.
    let _ = super::rt::set_sched_fifo(WATCHER_PRIORITY);
}

/// Installs the handlers (before returning, so no signal is missed) and counts each stop
/// signal into `stop` on a background thread, printing `first` after the first signal and
/// `second` after every further one (on stderr).
///
/// # Errors
/// The runtime, the handlers or the thread could not be created.
pub fn watch(stop: StopSignal, first: &'static str, second: &'static str) -> std::io::Result<()> {
    spawn(stop, first, second, None)
}

/// [`watch`] with a [`Watchdog`] for a tick that stops running.
///
/// # Errors
/// The runtime, the handlers or the thread could not be created.
pub fn watch_with_watchdog(
    stop: StopSignal,
    first: &'static str,
    second: &'static str,
    watchdog: Watchdog,
) -> std::io::Result<()> {
    spawn(stop, first, second, Some(watchdog))
}

fn spawn(
    stop: StopSignal,
    first: &'static str,
    second: &'static str,
    watchdog: Option<Watchdog>,
) -> std::io::Result<()> {
    ignore_signals()?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let mut streams = rt.block_on(async {
        use tokio::signal::unix::{SignalKind, signal};
        Ok::<_, std::io::Error>([
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
            signal(SignalKind::hangup())?,
            signal(SignalKind::quit())?,
        ])
    })?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            raise_priority();
            rt.block_on(async move {
                let mut watchdog = watchdog;
                let mut hang_check: Option<(u64, Instant)> = None;
                loop {
                    let [int, term, hup, quit] = &mut streams;
                    let poll = tokio::time::sleep(Duration::from_millis(100));
                    tokio::select! {
                        _ = int.recv() => {}
                        _ = term.recv() => {}
                        _ = hup.recv() => {}
                        _ = quit.recv() => {}
                        _ = poll => {
                            if let (Some(w), Some((tick, since))) = (&watchdog, hang_check) {
                                match hung(w, tick, since) {
                                    Some(true) => {
                                        if let Some(w) = watchdog.take() {
                                            emergency(w);
                                        }
                                    }
                                    Some(false) => hang_check = Some((w.progress.tick(), Instant::now())),
                                    None => {}
                                }
                            }
                            continue;
                        }
                    }
                    stop.raise();
                    eprintln!(
                        "\nprecess: {}",
                        if stop.count() == 1 { first } else { second }
                    );
                    if let Some(w) = &watchdog
                        && hang_check.is_none()
                    {
                        hang_check = Some((w.progress.tick(), Instant::now()));
                    }
                }
            })
        })?;
    Ok(())
}

/// `Some(true)`: the tick stood still for the timeout while armed; `Some(false)`: it moved
/// (restart the check); `None`: keep waiting.
fn hung(w: &Watchdog, tick_then: u64, since: Instant) -> Option<bool> {
    if !w.armed.load(Ordering::Acquire) {
        return None;
    }
    if w.progress.tick() != tick_then {
        return Some(false);
    }
    (since.elapsed() >= w.timeout).then_some(true)
}

fn emergency(w: Watchdog) -> ! {
    eprintln!(
        "\nprecess: the control loop has not run for {:.1} s after the stop signal: \
         emergency stop (0 V through the backend's I/O thread, log finished), exit {}",
        w.timeout.as_secs_f64(),
        EMERGENCY_EXIT_CODE
    );
    (w.on_hang)();
    std::process::exit(EMERGENCY_EXIT_CODE);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watchdog(armed: bool) -> Watchdog {
        Watchdog {
            progress: Progress::new(),
            timeout: Duration::from_millis(50),
            armed: Arc::new(AtomicBool::new(armed)),
            on_hang: Box::new(|| {}),
        }
    }

    #[test]
    fn a_still_counter_is_a_hang_only_after_the_timeout_and_while_armed() {
        let w = watchdog(true);
        let now = Instant::now();
        assert_eq!(hung(&w, 0, now), None);
        let long_ago = now - Duration::from_millis(60);
        assert_eq!(hung(&w, 0, long_ago), Some(true));
        assert_eq!(hung(&w, 7, long_ago), Some(false), "the counter moved");
        let disarmed = watchdog(false);
        assert_eq!(hung(&disarmed, 0, long_ago), None);
    }

    #[test]
    fn the_timeout_covers_slow_loops() {
        assert_eq!(Watchdog::timeout_for_rate(1000), Duration::from_secs(2));
        assert_eq!(Watchdog::timeout_for_rate(1), Duration::from_secs(3));
    }
}
