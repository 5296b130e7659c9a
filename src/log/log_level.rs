//! [`LogLevel`]: the `level` of a `/log` line, as `foxglove.Log` wants it (a number).

use std::borrow::Cow;
use std::fmt;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `foxglove.LogLevel`: written as its number (0 unknown, 1 debug, 2 info, 3 warning,
/// 4 error, 5 fatal), so Foxglove's Log panel colours and filters `/log`.
///
/// Reads both the number and the level names of files written before `/log` became
/// `foxglove.Log` (`"INFO"`, `"WARN"`, ...). Compares equal to its name
/// (`LogLevel::Warning == "WARN"`, `"WARNING"` too). tracing's TRACE has no Foxglove
/// level: it is written as DEBUG.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum LogLevel {
    /// 0.
    #[default]
    Unknown,
    /// 1 (also tracing's TRACE).
    Debug,
    /// 2.
    Info,
    /// 3.
    Warning,
    /// 4.
    Error,
    /// 5.
    Fatal,
}

impl LogLevel {
    /// The `foxglove.LogLevel` number.
    pub fn number(self) -> u8 {
        self as u8
    }

    /// The level of a number; `None` outside 0..=5.
    pub fn from_number(n: u64) -> Option<Self> {
        Some(match n {
            0 => Self::Unknown,
            1 => Self::Debug,
            2 => Self::Info,
            3 => Self::Warning,
            4 => Self::Error,
            5 => Self::Fatal,
            _ => return None,
        })
    }

    /// The name as tracing spells it (`WARN`, not `WARNING`), `UNKNOWN` and `FATAL` for the
    /// two levels tracing does not have.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Unknown => "UNKNOWN",
            Self::Debug => "DEBUG",
            Self::Info => "INFO",
            Self::Warning => "WARN",
            Self::Error => "ERROR",
            Self::Fatal => "FATAL",
        }
    }

    /// The level of a name, case-insensitive (`TRACE` → debug, `WARNING` → warning);
    /// anything else is unknown.
    pub fn from_name(name: &str) -> Self {
        match name.to_ascii_uppercase().as_str() {
            "TRACE" | "DEBUG" => Self::Debug,
            "INFO" => Self::Info,
            "WARN" | "WARNING" => Self::Warning,
            "ERROR" => Self::Error,
            "FATAL" => Self::Fatal,
            _ => Self::Unknown,
        }
    }
}

impl From<tracing::Level> for LogLevel {
    fn from(level: tracing::Level) -> Self {
        match level {
            tracing::Level::TRACE | tracing::Level::DEBUG => Self::Debug,
            tracing::Level::INFO => Self::Info,
            tracing::Level::WARN => Self::Warning,
            tracing::Level::ERROR => Self::Error,
        }
    }
}

impl From<&str> for LogLevel {
    fn from(name: &str) -> Self {
        Self::from_name(name)
    }
}

impl PartialEq<&str> for LogLevel {
    fn eq(&self, other: &&str) -> bool {
        *self == Self::from_name(other)
            && (*self != Self::Unknown || other.eq_ignore_ascii_case("UNKNOWN"))
    }
}

impl fmt::Display for LogLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for LogLevel {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(self.number())
    }
}

impl<'de> Deserialize<'de> for LogLevel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = LogLevel;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a foxglove.LogLevel number 0..=5 or a level name")
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<LogLevel, E> {
                LogLevel::from_number(n)
                    .ok_or_else(|| E::custom(format!("log level {n} is not in 0..=5")))
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<LogLevel, E> {
                u64::try_from(n)
                    .ok()
                    .and_then(LogLevel::from_number)
                    .ok_or_else(|| E::custom(format!("log level {n} is not in 0..=5")))
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<LogLevel, E> {
                Ok(LogLevel::from_name(s))
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl JsonSchema for LogLevel {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> Cow<'static, str> {
        "foxglove.LogLevel".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "DEBUG", "const": 1},
                {"title": "INFO", "const": 2},
                {"title": "WARNING", "const": 3},
                {"title": "ERROR", "const": 4},
                {"title": "FATAL", "const": 5}
            ]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_names_and_old_files() {
        assert_eq!(serde_json::to_string(&LogLevel::Warning).unwrap(), "3");
        let new: LogLevel = serde_json::from_str("4").unwrap();
        let old: LogLevel = serde_json::from_str("\"WARN\"").unwrap();
        assert_eq!((new, old), (LogLevel::Error, LogLevel::Warning));
        assert!(serde_json::from_str::<LogLevel>("9").is_err());
        assert_eq!(LogLevel::Info, "INFO");
        assert_eq!(LogLevel::Warning, "WARNING");
        assert!(LogLevel::Unknown != "INFO" && LogLevel::Unknown != "bogus");
        assert_eq!(LogLevel::from(tracing::Level::TRACE), LogLevel::Debug);
    }
}
