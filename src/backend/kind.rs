//! Which D/A backend a run uses: the one name shared by the config (`backend.kind`), the
//! backends themselves and the log (`/dac/write`'s `backend`).

use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which D/A backend: `backend.kind` in the config, what `DacBackend::kind` reports, and the
/// `backend` field of `/dac/write` (the same lower-case names in TOML, JSON and the schema).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// The UC model in-process (default; no arming).
    #[default]
    Sim,
    /// CANopen CiA 401 over SocketCAN.
    Can,
    /// The same CANopen frames through a Lawicel serial-line CAN adapter.
    Slcan,
    /// The binary serial D/A bridge protocol.
    Serial,
}

impl BackendKind {
    /// The config spelling (also the JSON value and the name in messages).
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Sim => "sim",
            BackendKind::Can => "can",
            BackendKind::Slcan => "slcan",
            BackendKind::Serial => "serial",
        }
    }
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}
