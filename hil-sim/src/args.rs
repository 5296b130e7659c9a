//! The command line and the exit codes: 0 after a signal, 2 bad input, 1 runtime failure.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};

/// The protocol on a pseudo-terminal or serial device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Protocol {
    /// The binary serial D/A bridge protocol (docs/serial-protocol.md).
    Serial,
    /// A Lawicel SLCAN adapter in front of a CANopen CiA 401 module.
    Slcan,
}

/// Simulated HVA1500-3 amplifier + shell for hardware-in-the-loop runs.
#[derive(Debug, Parser)]
#[command(name = "hil-sim", version)]
pub struct Args {
    /// Create a pseudo-terminal and print its path on the first line of stdout.
    #[arg(long, conflicts_with_all = ["serial", "can"])]
    pub pty: bool,
    /// Listen on this serial device.
    #[arg(long, value_name = "PATH", conflicts_with = "can")]
    pub serial: Option<String>,
    /// Listen on this SocketCAN interface (CANopen directly).
    #[arg(long, value_name = "IFACE")]
    pub can: Option<String>,
    /// Wire protocol on a pseudo-terminal or serial device (default: from the config's
    /// backend.kind, else serial).
    #[arg(long, value_enum)]
    pub protocol: Option<Protocol>,
    /// Write an MCAP log of what hil-sim received and simulated.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Rate of the measured-state feedback, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub feedback_hz: f64,
    /// Delay of each feedback sample from measurement to sending, ms (a camera's latency).
    #[arg(long, default_value_t = 0.0)]
    pub feedback_latency_ms: f64,
    /// Gaussian noise on the measured θ, rad (standard deviation).
    #[arg(long, default_value_t = 0.0)]
    pub feedback_noise_rad: f64,
    /// Seed of the feedback noise.
    #[arg(long, default_value_t = 1)]
    pub feedback_seed: u64,
    /// Fault injection: stop sending feedback this many seconds after a controller became
    /// active (the wire and the amplifier carry on).
    #[arg(long)]
    pub feedback_stop_after_s: Option<f64>,
    /// Amplifier first-order lag time constant, ms (0: ideal amplifier).
    #[arg(long, default_value_t = 0.0)]
    pub lag_ms: f64,
    /// Serve a Foxglove live view (WebSocket, read-only) of hil-sim's log on ADDR (default
    /// 127.0.0.1:8766, beside the controller's 8765; `[live] hz` applies). Needs --log. Put it
    /// after CONFIG, or write --live=ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, requires = "log")]
    pub live: Option<Option<String>>,
    /// Allow --live on a non-loopback address (anyone who can reach it sees the run).
    #[arg(long, requires = "live")]
    pub live_bind_any: bool,
    /// Inject a fault (repeatable): reset@T, heartbeat_stop@T[:D], emcy@T, bus_off@T:D,
    /// stall@T:D, drop=P%, corrupt=P%, delay=D, seed=N (T from the session's first frame;
    /// docs/safety.md).
    #[arg(long, value_name = "ITEM")]
    pub fault: Vec<String>,
    /// The run configuration the controller uses (shell, calibration, CANopen settings).
    pub config: PathBuf,
}

/// Default address of `hil-sim --live`.
pub const DEFAULT_LIVE_BIND: &str = "127.0.0.1:8766";

impl Args {
    /// Checks the numeric options.
    ///
    /// # Errors
    /// [`Failure::BadInput`] naming the option and its value.
    pub fn check(&self) -> Result<(), Failure> {
        if !(self.feedback_hz.is_finite() && self.feedback_hz > 0.0 && self.feedback_hz <= 1000.0) {
            return Err(Failure::BadInput(format!(
                "--feedback-hz {}: must lie in (0, 1000]",
                self.feedback_hz
            )));
        }
        if !(self.feedback_latency_ms.is_finite()
            && (0.0..=1000.0).contains(&self.feedback_latency_ms))
        {
            return Err(Failure::BadInput(format!(
                "--feedback-latency-ms {}: must lie in [0, 1000]",
                self.feedback_latency_ms
            )));
        }
        if !(self.feedback_noise_rad.is_finite() && (0.0..=1.0).contains(&self.feedback_noise_rad))
        {
            return Err(Failure::BadInput(format!(
                "--feedback-noise-rad {}: must lie in [0, 1]",
                self.feedback_noise_rad
            )));
        }
        if let Some(s) = self.feedback_stop_after_s
            && !(s.is_finite() && s >= 0.0)
        {
            return Err(Failure::BadInput(format!(
                "--feedback-stop-after-s {s}: must be finite and >= 0"
            )));
        }
        if !(self.lag_ms.is_finite() && self.lag_ms >= 0.0) {
            return Err(Failure::BadInput(format!(
                "--lag-ms {}: must be finite and >= 0",
                self.lag_ms
            )));
        }
        Ok(())
    }
}

/// Why hil-sim stopped other than by a signal.
#[derive(Debug)]
pub enum Failure {
    /// The configuration or command line cannot work (exit code 2).
    BadInput(String),
    /// Something failed while running (exit code 1).
    Runtime(String),
}

impl Failure {
    /// Prints the message on stderr and gives the exit code.
    pub fn report(self) -> ExitCode {
        let (m, code) = match self {
            Failure::BadInput(m) => (m, 2),
            Failure::Runtime(m) => (m, 1),
        };
        eprintln!("hil-sim: {m}");
        ExitCode::from(code)
    }
}
