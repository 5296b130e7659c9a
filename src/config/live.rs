//! `[live]`: the Foxglove live view of `precess run --live` (SPEC §11).

use std::net::{IpAddr, Ipv4Addr, SocketAddr, ToSocketAddrs};

use serde::{Deserialize, Serialize};

/// Default `[live] bind` of `precess run --live`.
pub const DEFAULT_BIND: &str = "127.0.0.1:8765";
/// Default `[live] hz`.
pub const DEFAULT_HZ: f64 = 50.0;

/// A live view address that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BindError {
    /// The address is not `IP:PORT` (or `localhost:PORT`).
    #[error("live view address {text:?}: {reason}")]
    BadAddress {
        /// What was given.
        text: String,
        /// What is wrong.
        reason: String,
    },
    /// A non-loopback address without the explicit permission.
    #[error(
        "live view address {addr} is not a loopback address: anyone who can reach it sees the \
         run; pass --live-bind-any to allow it"
    )]
    NotLoopback {
        /// The address.
        addr: SocketAddr,
    },
}

/// Parses a live view address: `IP:PORT`, `[IPv6]:PORT` or `localhost:PORT`.
///
/// # Errors
/// [`BindError::BadAddress`] naming the text.
pub fn parse_bind(text: &str) -> Result<SocketAddr, BindError> {
    let bad = |reason: &str| BindError::BadAddress {
        text: text.to_owned(),
        reason: reason.to_owned(),
    };
    if let Ok(addr) = text.parse::<SocketAddr>() {
        return Ok(addr);
    }
    const EXPECTED: &str = "expected IP:PORT, e.g. 127.0.0.1:8765 (a path here? put CONFIG \
                            before --live, or write --live=ADDR)";
    let Some((host, port)) = text.rsplit_once(':') else {
        return Err(bad(EXPECTED));
    };
    let port: u16 = port
        .parse()
        .map_err(|_| bad("the port must be a number in 0..=65535"))?;
    if host.eq_ignore_ascii_case("localhost") {
        return Ok(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port));
    }
    // A host name: accepted only if it resolves (the loopback check applies to the result).
    match (host, port).to_socket_addrs() {
        Ok(mut addrs) => addrs
            .next()
            .ok_or_else(|| bad("the host name resolves to no address")),
        Err(_) => Err(bad(EXPECTED)),
    }
}

/// Checks the exposure rule: loopback always, anything else only with `allow_any`. Returns
/// whether a warning is due (a non-loopback address that was allowed).
///
/// # Errors
/// [`BindError::NotLoopback`].
pub fn check_exposure(addr: SocketAddr, allow_any: bool) -> Result<bool, BindError> {
    if addr.ip().is_loopback() {
        Ok(false)
    } else if allow_any {
        Ok(true)
    } else {
        Err(BindError::NotLoopback { addr })
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_and_exposure() {
        assert_eq!(
            parse_bind("127.0.0.1:8765").unwrap(),
            "127.0.0.1:8765".parse().unwrap()
        );
        assert_eq!(parse_bind("localhost:9").unwrap().port(), 9);
        assert_eq!(parse_bind("[::1]:8765").unwrap().ip().to_string(), "::1");
        let e = parse_bind("config/sim.toml").unwrap_err().to_string();
        assert!(
            e.contains("\"config/sim.toml\"") && e.contains("--live=ADDR"),
            "{e}"
        );
        assert!(parse_bind("127.0.0.1:99999").is_err());
        let any: SocketAddr = "0.0.0.0:8765".parse().unwrap();
        assert!(
            check_exposure(any, false)
                .unwrap_err()
                .to_string()
                .contains("--live-bind-any")
        );
        assert!(check_exposure(any, true).unwrap());
        assert!(!check_exposure("127.0.0.1:1".parse().unwrap(), false).unwrap());
    }
}
