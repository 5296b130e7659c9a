//! The configuration error: every variant names the file, and where it applies the key path
//! and the bad value.

use std::io;

/// A configuration that cannot be used. Exit code 2 (bad input, SPEC §9).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The top-level file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file, as given.
        file: String,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// TOML syntax error; `message` is toml's, with line and column.
    #[error("{file}: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// toml's message (line, column, excerpt).
        message: String,
    },
    /// An `include` could not be read.
    #[error("{file}: include = {include:?}: cannot read {resolved}: {source}")]
    IncludeRead {
        /// The including file.
        file: String,
        /// The `include` value as written.
        include: String,
        /// The file it refers to.
        resolved: String,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// An `include` leads back to a file already being included.
    #[error("{file}: include = {include:?}: include cycle: {}", chain.join(" -> "))]
    IncludeCycle {
        /// The including file.
        file: String,
        /// The `include` value as written.
        include: String,
        /// The files of the cycle, first to last (the last is a repeat).
        chain: Vec<String>,
    },
    /// The chain of `include`s is deeper than [`MAX_INCLUDE_DEPTH`](super::source::MAX_INCLUDE_DEPTH).
    #[error("{file}: include = {include:?}: more than {max_depth} nested includes")]
    IncludeDepth {
        /// The including file (at the depth limit).
        file: String,
        /// The `include` value as written.
        include: String,
        /// The limit.
        max_depth: usize,
    },
    /// A key no table of this config knows (catches typos; `deny_unknown_fields`).
    #[error("{file}: unknown key `{key}` in {}", table_name(table))]
    UnknownKey {
        /// The file that sets it.
        file: String,
        /// The table's path (`waveform`, `backend.can`; empty for the top level).
        table: String,
        /// The unknown key.
        key: String,
    },
    /// A required table is in neither the file nor its includes.
    #[error("{file}: missing table [{table}] (needed in this file or in one of its includes)")]
    MissingTable {
        /// The top-level file.
        file: String,
        /// The table.
        table: String,
    },
    /// A value of the wrong type, a missing key or an unknown variant (serde's message).
    #[error("{file}: {key}: {message}")]
    Type {
        /// The file that sets the key (or the top-level file).
        file: String,
        /// Key path, e.g. `loop.rate_hz`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value out of its range or inconsistent with another.
    #[error("{file}: {key} = {value}: {reason}")]
    Invalid {
        /// The file that sets the key.
        file: String,
        /// Key path, e.g. `waveform.amplitude_v`.
        key: String,
        /// The bad value as written (strings quoted).
        value: String,
        /// The rule it breaks.
        reason: String,
    },
    /// The validated config could not be written as TOML or JSON (should not happen).
    #[error("cannot serialise the config: {0}")]
    Serialize(String),
}

fn table_name(table: &str) -> String {
    if table.is_empty() {
        "the top level".to_owned()
    } else {
        format!("[{table}]")
    }
}

impl ConfigError {
    /// Process exit code for this error: 2, "bad input" (SPEC §9).
    pub fn exit_code(&self) -> i32 {
        2
    }

    /// The file the error is about.
    pub fn file(&self) -> &str {
        match self {
            ConfigError::Read { file, .. }
            | ConfigError::Syntax { file, .. }
            | ConfigError::IncludeRead { file, .. }
            | ConfigError::IncludeCycle { file, .. }
            | ConfigError::IncludeDepth { file, .. }
            | ConfigError::UnknownKey { file, .. }
            | ConfigError::MissingTable { file, .. }
            | ConfigError::Type { file, .. }
            | ConfigError::Invalid { file, .. } => file,
            ConfigError::Serialize(_) => "",
        }
    }
}
