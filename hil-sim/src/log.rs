//! hil-sim's own MCAP log (`--log FILE`): what it received (`/dac/write`), what it applied
//! (`/far_end/applied`, one message per change: the controller's codes, its own safe state,
//! a reset), what the plant did (`/shell/state`, `/actuation/command` with the amplifier's
//! target and output) and its events. Log times are Unix-epoch nanoseconds.

use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use precess::backend::BackendKind;
use precess::config::Config;
use precess::log::messages::EventKind;
use precess::log::{
    ActuationCommand, DacWrite, EventDetail, FarEndApplied, LiveServer, LogOptions, LogSender,
    LogWriter, Record, ShellState, WriteResult,
};

use crate::args::Failure;
use crate::plant::Plant;

/// The log, or nothing when `--log` is not given.
pub struct SimLog {
    log: Option<(LogWriter, LogSender)>,
    epoch_ns: u64,
}

/// Seconds of `now_ns`.
fn secs(now_ns: u64) -> f64 {
    now_ns as f64 * 1e-9
}

impl SimLog {
    /// Creates the file at `path` (with the configuration as metadata), if given, feeding the
    /// live view `live` if any. Times passed to the other methods count from now.
    ///
    /// # Errors
    /// [`Failure::Runtime`] if the file cannot be created.
    pub fn open(
        path: Option<&Path>,
        cfg: &Config,
        live: Option<LiveServer>,
    ) -> Result<Self, Failure> {
        let log = match path {
            Some(p) => {
                let toml = cfg
                    .to_toml_string()
                    .map_err(|e| Failure::Runtime(e.to_string()))?;
                let json = cfg.to_json().map_err(|e| Failure::Runtime(e.to_string()))?;
                let options = LogOptions {
                    far_end: true,
                    live,
                    ..LogOptions::default()
                };
                Some(
                    LogWriter::create(p, options.with_config(toml, json))
                        .map_err(|e| Failure::Runtime(format!("log {}: {e}", p.display())))?,
                )
            }
            None => None,
        };
        let epoch_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Ok(Self { log, epoch_ns })
    }

    fn send(&self, record: Record) {
        if let Some((_, tx)) = &self.log {
            tx.send_blocking(record);
        }
    }

    /// An event with a text detail.
    pub fn event(&self, now_ns: u64, kind: EventKind, text: String) {
        if self.log.is_some() {
            self.send(Record::event(
                self.epoch_ns + now_ns,
                secs(now_ns),
                kind,
                EventDetail::Text(text),
            ));
        }
    }

    /// The codes a controller wrote (`clamped`: outside the DAC's range).
    pub fn dac_write(
        &self,
        now_ns: u64,
        backend: BackendKind,
        sequence: u64,
        (codes, volts): ([i32; 3], [f64; 3]),
        clamped: bool,
    ) {
        self.send(Record::dac_write(
            self.epoch_ns + now_ns,
            DacWrite {
                t_s: secs(now_ns),
                backend,
                sequence,
                codes,
                volts,
                result: if clamped {
                    WriteResult::Protocol
                } else {
                    WriteResult::Ok
                },
            },
        ));
    }

    /// The output now applied (`/far_end/applied`).
    pub fn applied(
        &self,
        now_ns: u64,
        codes: [i32; 3],
        volts: [f64; 3],
        source: &str,
        far_end_gap_ms: f64,
    ) {
        if self.log.is_none() {
            return;
        }
        self.send(Record::FarEndApplied {
            log_time_ns: self.epoch_ns + now_ns,
            msg: FarEndApplied {
                t_s: secs(now_ns),
                codes,
                volts,
                source: source.to_owned(),
                far_end_gap_ms,
            },
        });
    }

    /// The plant's state: the shell and the amplifier's target and output.
    pub fn plant(&self, now_ns: u64, plant: &Plant) {
        if self.log.is_none() {
            return;
        }
        let t_s = secs(now_ns);
        let s = plant.sample();
        self.send(Record::shell_state(
            self.epoch_ns + now_ns,
            ShellState::from_sample(t_s, &s),
        ));
        self.send(Record::command(
            self.epoch_ns + now_ns,
            ActuationCommand {
                t_s,
                phase_rad: 0.0,
                amplitude_v: 0.0,
                envelope: 1.0,
                raw_v: plant.target_v(),
                out_v: plant.out_v(),
                clamped: plant.clamped(),
                slew_limited: [false; 3],
            },
        ));
    }

    /// Closes the queue and finishes the file.
    ///
    /// # Errors
    /// [`Failure::Runtime`] if the file cannot be finished.
    pub fn finish(self) -> Result<(), Failure> {
        if let Some((writer, tx)) = self.log {
            drop(tx);
            writer
                .finish()
                .map_err(|e| Failure::Runtime(format!("log: {e}")))?;
        }
        Ok(())
    }
}
