//! Diagnostics on stderr, the way the field expects them: `RUST_LOG` (tracing's
//! `EnvFilter`), or `-v`/`-q` around the default (warnings and errors).
//!
//! | flags | stderr shows |
//! |---|---|
//! | `-qq` | nothing |
//! | `-q` | errors (and no progress line or final report of `run`) |
//! | (none) | warnings and errors |
//! | `-v` | + info |
//! | `-vv` | + debug |
//! | `-vvv` | + trace |
//!
//! `RUST_LOG` (e.g. `RUST_LOG=precess=debug,foxglove=warn`), when set and valid, replaces the
//! level from the flags. `/log` in the MCAP file keeps INFO and above whatever stderr shows.

use tracing_subscriber::EnvFilter;
use tracing_subscriber::Layer;
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::layer::SubscriberExt;

/// `-v`/`-q` counts, from the global flags.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Verbosity {
    /// `-v` given this many times.
    pub verbose: u8,
    /// `-q` given this many times.
    pub quiet: u8,
}

impl Verbosity {
    /// The stderr level the flags ask for (before `RUST_LOG`).
    pub fn level(self) -> LevelFilter {
        match i16::from(self.verbose) - i16::from(self.quiet) {
            i16::MIN..=-2 => LevelFilter::OFF,
            -1 => LevelFilter::ERROR,
            0 => LevelFilter::WARN,
            1 => LevelFilter::INFO,
            2 => LevelFilter::DEBUG,
            _ => LevelFilter::TRACE,
        }
    }

    /// `-q` or more: no progress line, no final report.
    pub fn is_quiet(self) -> bool {
        self.quiet > self.verbose
    }
}

/// The stderr filter: `RUST_LOG` if set and valid, else the flags' level. An invalid
/// `RUST_LOG` is reported once and ignored.
fn stderr_filter(v: Verbosity) -> EnvFilter {
    let fallback = || EnvFilter::default().add_directive(v.level().into());
    match std::env::var("RUST_LOG") {
        Ok(spec) if !spec.trim().is_empty() => match EnvFilter::try_new(&spec) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("precess: ignoring RUST_LOG={spec:?}: {e}");
                fallback()
            }
        },
        _ => fallback(),
    }
}

/// Installs the process's subscriber: stderr (filtered as above), plus `extra` (the MCAP
/// `/log` layer of `run`, with its own filter) and the live view's overflow counter.
pub fn install<L>(v: Verbosity, extra: Option<L>)
where
    L: Layer<tracing_subscriber::Registry> + Send + Sync + 'static,
{
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_filter(stderr_filter(v));
    let subscriber = tracing_subscriber::registry()
        .with(extra)
        .with(precess::log::live::LiveOverflowLayer)
        .with(stderr);
    let _ = tracing::subscriber::set_global_default(subscriber);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_to_levels() {
        let v = |verbose, quiet| Verbosity { verbose, quiet }.level();
        assert_eq!(v(0, 0), LevelFilter::WARN);
        assert_eq!(v(1, 0), LevelFilter::INFO);
        assert_eq!(v(3, 0), LevelFilter::TRACE);
        assert_eq!(v(0, 1), LevelFilter::ERROR);
        assert_eq!(v(0, 2), LevelFilter::OFF);
        assert!(
            Verbosity {
                verbose: 0,
                quiet: 1
            }
            .is_quiet()
        );
    }
}
