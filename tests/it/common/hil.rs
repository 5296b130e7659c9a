//! Helpers of the hardware-in-the-loop tests: the `hil-sim` binary, a running `hil-sim` with
//! its stdout lines, the controller against it, a raw peer on the pseudo-terminal.
//!
//! `hil-sim` is a binary of the `precess` package (its sources in `hil-sim/`), so cargo
//! builds it with the tests and names it in `CARGO_BIN_EXE_hil-sim`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

/// The SocketCAN interface of the VM tests (`tests/vcan/run.sh`).
pub const VCAN: &str = "vcan0";

/// The tests share 2 cores with real-time loops: one at a time, alone on the machine
/// ([`super::exclusive`]).
pub fn serial_guard() -> std::sync::RwLockWriteGuard<'static, ()> {
    super::exclusive()
}

/// Path of the `hil-sim` binary: the one cargo built for these tests
/// (`CARGO_BIN_EXE_hil-sim`), or `HIL_SIM_BIN` (a prebuilt one, as in the SocketCAN VM of
/// `tests/vcan/run.sh`).
pub fn hil_sim_bin() -> PathBuf {
    std::env::var_os("HIL_SIM_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_hil-sim")),
        PathBuf::from,
    )
}

/// A running `hil-sim --pty` and its stdout lines.
pub struct HilSim {
    /// The process.
    pub child: Child,
    /// The pseudo-terminal path (first stdout line).
    pub port: String,
    lines: Receiver<(Instant, String)>,
    /// Every line seen so far.
    pub seen: Vec<(Instant, String)>,
}

impl HilSim {
    /// Starts `hil-sim --pty --protocol P [--log LOG] CONFIG`.
    pub fn start(protocol: &str, config: &str, log: Option<&Path>) -> Self {
        Self::spawn(protocol, config, log, &[], &[])
    }

    /// [`start`](Self::start) with more options (`--feedback-hz 100`, ...).
    pub fn start_with_options(
        protocol: &str,
        config: &str,
        log: Option<&Path>,
        extra: &[&str],
    ) -> Self {
        Self::spawn(protocol, config, log, &[], extra)
    }

    /// Starts `hil-sim --pty --protocol P [--log LOG] [--fault F]... CONFIG`; for the
    /// protocol `can`, `hil-sim --can vcan0 ...` (its port is then the interface).
    pub fn start_with(protocol: &str, config: &str, log: Option<&Path>, faults: &[&str]) -> Self {
        Self::spawn(protocol, config, log, faults, &[])
    }

    fn spawn(
        protocol: &str,
        config: &str,
        log: Option<&Path>,
        faults: &[&str],
        extra: &[&str],
    ) -> Self {
        let mut cmd = Command::new(hil_sim_bin());
        if protocol == "can" {
            cmd.args(["--can", VCAN]);
        } else {
            cmd.args(["--pty", "--protocol", protocol]);
        }
        cmd.args(extra);
        if let Some(l) = log {
            cmd.arg("--log").arg(l);
        }
        for f in faults {
            cmd.arg("--fault").arg(f);
        }
        cmd.arg(config)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("spawn hil-sim");
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send((Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        let (_, port) = rx
            .recv_timeout(Duration::from_secs(10))
            .expect("hil-sim printed no pseudo-terminal path");
        assert!(
            port.starts_with("/dev/") || port == VCAN,
            "first line is not a path: {port:?}"
        );
        Self {
            child,
            port,
            lines: rx,
            seen: Vec::new(),
        }
    }

    /// Waits for a line satisfying `pred` (also among lines already seen after `since`).
    pub fn wait_for(
        &mut self,
        since: Instant,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> Option<(Instant, String)> {
        if let Some(l) = self.seen.iter().find(|(t, l)| *t >= since && pred(l)) {
            return Some(l.clone());
        }
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.0 >= since && pred(&l.1) {
                        return Some(l);
                    }
                }
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    return None;
                }
            }
        }
    }

    /// Waits (10 s at most) for the line `session active` after `since`: a controller is
    /// being served. Fails the test otherwise.
    pub fn wait_for_session(&mut self, since: Instant) {
        assert!(
            self.wait_for(since, Duration::from_secs(10), |l| l == "session active")
                .is_some(),
            "no session: {:?}",
            self.seen
        );
    }

    /// SIGTERM, then the exit status.
    pub fn stop(mut self) -> std::process::ExitStatus {
        // SAFETY: signalling our own child.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        super::process::wait_with_timeout(&mut self.child, Duration::from_secs(10))
            .expect("hil-sim did not stop on SIGTERM")
    }
}

impl Drop for HilSim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `precess run CONFIG --port P --arm --no-realtime --duration D --log LOG`.
pub fn controller(config: &str, port: &str, duration_s: f64, log: &Path) -> Command {
    let mut c = super::process::precess();
    c.args([
        "run",
        config,
        "--port",
        port,
        "--arm",
        "--no-realtime",
        "--duration",
    ])
    .arg(duration_s.to_string())
    .arg("--log")
    .arg(log);
    c
}

/// Opens the pseudo-terminal slave like a misbehaving peer would (raw, no controlling tty).
pub fn open_raw(path: &str) -> std::fs::File {
    use std::os::unix::fs::OpenOptionsExt;
    let f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
        .open(path)
        .unwrap_or_else(|e| panic!("open {path}: {e}"));
    let mut t = nix::sys::termios::tcgetattr(&f).unwrap();
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(&f, nix::sys::termios::SetArg::TCSANOW, &t).unwrap();
    f
}
