//! `[live]`: the Foxglove live view of `precess run --live` (SPEC §11).

use serde::{Deserialize, Serialize};

use crate::log::live::{DEFAULT_BIND, DEFAULT_HZ};

/// `[live]`: where `--live` (without an address) listens and how often it sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// `IP:PORT` to listen on (default `127.0.0.1:8765`); a non-loopback address also needs
    /// `--live-bind-any`.
    pub bind: String,
    /// Wall-clock decimation of every topic but `/events` and `/log`, Hz, in (0, 1000]
    /// (default 50).
    pub hz: f64,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            bind: DEFAULT_BIND.to_owned(),
            hz: DEFAULT_HZ,
        }
    }
}

impl LiveConfig {
    /// Whether this is the default (then it is not written out with the config).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}
