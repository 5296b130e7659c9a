//! The sweep's error type: every variant names what it concerns; bad input (exit 2) is told
//! from a runtime failure (exit 1).

use std::path::{Path, PathBuf};

use crate::backend::BackendError;
use crate::config::ConfigError;
use crate::log::LogError;
use crate::model::ModelError;
use crate::runtime::RuntimeError;

/// A sweep failure. [`is_bad_input`](Self::is_bad_input) tells exit 2 from exit 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The config is invalid (at load or at a sweep point).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The config has no `[sweep]` table.
    #[error(
        "{file}: no [sweep] table: `precess sweep` needs `[sweep] rates_rad_per_s` and \
         `amplitudes_v` (see config/sweep-rates.toml)"
    )]
    NoSweep {
        /// The config file.
        file: String,
    },
    /// The shell or actuator parameters are out of the model's range.
    #[error("{file}: {source}")]
    Model {
        /// The config file.
        file: String,
        /// The model's error.
        source: ModelError,
    },
    /// A bad option (e.g. a tolerance).
    #[error("{0}")]
    BadOption(String),
    /// The configured backend could not be opened or started.
    #[error("backend: {error}; nothing was written beyond the start-up")]
    Backend {
        /// The backend's error.
        error: crate::backend::BackendError,
    },
    /// Logging failed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A result file could not be encoded.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The loop could not run.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// A run ended on a backend fault.
    #[error("run {name}: backend fault: {error}; safe state {}", if *safe_state_ok { "reached (0 V)" } else { "NOT confirmed" })]
    Fault {
        /// The run.
        name: String,
        /// The backend's error.
        error: BackendError,
        /// Whether 0 V was confirmed.
        safe_state_ok: bool,
    },
    /// A figure could not be drawn.
    #[error("figure {path}: {message}")]
    Plot {
        /// The figure file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Stopped by a signal: finished runs are kept, the rest is done by a rerun.
    #[error(
        "interrupted: {done} of {total} runs finished (their MCAP and result files are kept); \
         run the same command again to resume"
    )]
    Interrupted {
        /// Runs with a result file.
        done: usize,
        /// Runs in the sweep.
        total: usize,
    },
}

impl SweepError {
    /// Whether this is bad input (exit 2) rather than a runtime failure (exit 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            SweepError::Config(_)
                | SweepError::NoSweep { .. }
                | SweepError::Model { .. }
                | SweepError::BadOption(_)
        )
    }
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_owned(),
        source,
    }
}
