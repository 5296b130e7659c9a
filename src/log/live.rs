//! The live view (`precess run --live`, `hil-sim --live`): a Foxglove WebSocket server fed by
//! the log writer thread (SPEC §11).
//!
//! [`LiveServer::start`] binds the address at once (so a port in use is an error before the
//! run outputs anything) and serves the Foxglove WebSocket protocol (`foxglove.websocket.v1`)
//! on a runtime of its own: one tokio worker thread, started before the real-time set-up, so
//! it never runs at the tick's priority. Hand it to the log through
//! [`LogOptions::live`](super::LogOptions::live): the writer thread then advertises every
//! channel it registers in the MCAP file, with the same schema bytes (so a topic added to the
//! log is in the live view without further code), and offers each record it has just
//! encoded for the file to [`LiveFeed::offer`]:
//!
//! - nothing is done for a channel no client subscribes to (`has_sinks()`);
//! - every topic but `/events` and `/log` is decimated to `[live] hz` in wall-clock time (a
//!   virtual-time run does not flood a client); `/events` and `/log` are never decimated;
//! - the bytes are the ones just written to the file: no second encoding.
//!
//! The tick thread does not know the server exists. The server never makes the writer wait:
//! each client has a bounded outbox (`BACKLOG_MESSAGES`); past it the server drops that
//! client's oldest messages. The foxglove crate does not count those drops; it reports "outbox
//! for client ... full" through `tracing` (at most every 30 s), which
//! [`LiveOverflowLayer`] counts as [`LiveStats::overflow_notices`].
//!
//! Read-only: no capability is advertised, so a client's `advertise` (publishing), service
//! calls and parameter writes are refused by the server with an error status.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use tracing::Subscriber;
use tracing_subscriber::layer::{Context as LayerContext, Layer};

use super::messages::topics;

/// Highest accepted `[live] hz`.
pub const MAX_HZ: f64 = 1000.0;
/// Messages queued per client before the server drops that client's oldest ones.
pub const BACKLOG_MESSAGES: usize = 1024;
/// Topics sent in full, never decimated.
pub const UNDECIMATED_TOPICS: [&str; 2] = [topics::EVENTS, topics::LOG];

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// The decimation rate is out of range.
    #[error("live view rate {hz} Hz: must lie in (0, {MAX_HZ}]")]
    BadRate {
        /// The rate given.
        hz: f64,
    },
    /// The port is in use (or binding failed otherwise).
    #[error("live view: cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The server's runtime or the server itself could not start.
    #[error("live view on {addr}: cannot start the server: {reason}")]
    Start {
        /// The address.
        addr: SocketAddr,
        /// The cause.
        reason: String,
    },
    /// A channel could not be registered with the server.
    #[error("live view: cannot advertise {topic}: {reason}")]
    Channel {
        /// The topic.
        topic: String,
        /// The cause.
        reason: String,
    },
}

/// What the live view should serve.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// Address to listen on (port 0: any free port, see [`LiveServer::local_addr`]).
    pub bind: SocketAddr,
    /// Decimation rate of every topic but `/events` and `/log`, Hz of wall-clock time.
    pub hz: f64,
    /// Server name shown by Foxglove (`precess`, `hil-sim`).
    pub name: String,
}

/// What the live view did, written to the log as a `live` info event at the end and returned
/// with [`LogStats`](super::LogStats).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct LiveStats {
    /// Client connections accepted.
    pub clients: u64,
    /// Subscriptions made by clients (all channels, all clients).
    pub subscriptions: u64,
    /// Messages handed to the server for subscribed clients.
    pub published: u64,
    /// Messages held back by the decimation.
    pub decimated: u64,
    /// Times the server reported a client's outbox full: each means that client lost at least
    /// one message (the oldest of its queue). The crate reports at most one every 30 s.
    pub overflow_notices: u64,
}

/// Counters shared by the server's listener, the writer's feed and [`LiveOverflowLayer`].
#[derive(Debug, Default)]
struct Counters {
    clients: AtomicU64,
    subscriptions: AtomicU64,
    published: AtomicU64,
    decimated: AtomicU64,
}

/// Outbox-full notices of every live server in this process (the crate's notice names no
/// server).
static OVERFLOW_NOTICES: AtomicU64 = AtomicU64::new(0);

/// Counts the foxglove server's "outbox for client ... full" notices (its only report of a
/// slow client losing messages). Add it to the process's tracing subscriber next to the
/// others; it records nothing else.
#[derive(Debug, Default, Clone, Copy)]
pub struct LiveOverflowLayer;

impl<S: Subscriber> Layer<S> for LiveOverflowLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: LayerContext<'_, S>) {
        if !event.metadata().target().starts_with("foxglove") {
            return;
        }
        struct Find(bool);
        impl tracing::field::Visit for Find {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                if f.name() == "message" && format!("{v:?}").contains("outbox for client") {
                    self.0 = true;
                }
            }
        }
        let mut find = Find(false);
        event.record(&mut find);
        if find.0 {
            OVERFLOW_NOTICES.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// For tools without a subscriber of their own (`hil-sim`): warnings and errors on stderr
/// (the server's among them) and the [`LiveOverflowLayer`]. Does nothing if a global
/// subscriber is already set.
pub fn install_stderr_subscriber() {
    use tracing_subscriber::layer::SubscriberExt;
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_filter(tracing_subscriber::filter::LevelFilter::WARN);
    let subscriber = tracing_subscriber::registry()
        .with(LiveOverflowLayer)
        .with(stderr);
    let _ = tracing::subscriber::set_global_default(subscriber);
}

struct Listener {
    counters: Arc<Counters>,
}

impl ServerListener for Listener {
    fn on_client_connect(&self) {
        self.counters.clients.fetch_add(1, Ordering::Relaxed);
        tracing::info!("live view: client connected");
    }

    fn on_client_disconnect(&self) {
        tracing::info!("live view: client disconnected");
    }

    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        self.counters.subscriptions.fetch_add(1, Ordering::Relaxed);
        tracing::debug!(topic = channel.topic(), "live view: subscribed");
    }
}

struct Inner {
    /// Declared first: stopped (dropped) before the runtime it runs on.
    handle: Mutex<Option<foxglove::WebSocketServerHandle>>,
    context: Arc<Context>,
    runtime: Mutex<Option<tokio::runtime::Runtime>>,
    addr: SocketAddr,
    hz: f64,
    counters: Arc<Counters>,
    overflow_at_start: u64,
}

/// A running Foxglove WebSocket server. Cheap to clone (a handle); stops with
/// [`stop`](Self::stop) or when the last clone is dropped.
#[derive(Clone)]
pub struct LiveServer {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.inner.addr)
            .field("hz", &self.inner.hz)
            .finish_non_exhaustive()
    }
}

impl PartialEq for LiveServer {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
    }
}

impl LiveServer {
    /// Binds `options.bind` and starts serving (no channel yet: the log writer adds them).
    /// Call it before the real-time set-up, so the server's thread keeps normal priority.
    ///
    /// # Errors
    /// [`LiveError::BadRate`], [`LiveError::Bind`] (port in use: the message names the
    /// address), [`LiveError::Start`].
    pub fn start(options: &LiveOptions) -> Result<LiveServer, LiveError> {
        let addr = options.bind;
        if !(options.hz.is_finite() && options.hz > 0.0 && options.hz <= MAX_HZ) {
            return Err(LiveError::BadRate { hz: options.hz });
        }
        // Bind once ourselves first: the crate's error loses the address, ours names it.
        let probe =
            std::net::TcpListener::bind(addr).map_err(|source| LiveError::Bind { addr, source })?;
        drop(probe);
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .max_blocking_threads(1)
            .thread_name("precess-live")
            .enable_all()
            .build()
            .map_err(|e| LiveError::Start {
                addr,
                reason: e.to_string(),
            })?;
        let context = Context::new();
        let counters = Arc::new(Counters::default());
        let server = WebSocketServer::new()
            .name(options.name.clone())
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .message_backlog_size(BACKLOG_MESSAGES)
            .listener(Arc::new(Listener {
                counters: counters.clone(),
            }))
            .server_info(HashMap::from([(
                "precess_version".to_owned(),
                env!("CARGO_PKG_VERSION").to_owned(),
            )]));
        let handle = runtime.block_on(server.start()).map_err(|e| match e {
            foxglove::FoxgloveError::Bind(source) => LiveError::Bind { addr, source },
            other => LiveError::Start {
                addr,
                reason: other.to_string(),
            },
        })?;
        let bound = SocketAddr::new(addr.ip(), handle.port());
        Ok(LiveServer {
            inner: Arc::new(Inner {
                handle: Mutex::new(Some(handle)),
                context,
                runtime: Mutex::new(Some(runtime)),
                addr: bound,
                hz: options.hz,
                counters,
                overflow_at_start: OVERFLOW_NOTICES.load(Ordering::Relaxed),
            }),
        })
    }

    /// The address served (with the actual port when bound to port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.inner.addr
    }

    /// The URL a Foxglove client opens (`ws://127.0.0.1:8765`).
    pub fn url(&self) -> String {
        format!("ws://{}", self.inner.addr)
    }

    /// The decimation rate, Hz.
    pub fn hz(&self) -> f64 {
        self.inner.hz
    }

    /// What the server did so far.
    pub fn stats(&self) -> LiveStats {
        let c = &self.inner.counters;
        LiveStats {
            clients: c.clients.load(Ordering::Relaxed),
            subscriptions: c.subscriptions.load(Ordering::Relaxed),
            published: c.published.load(Ordering::Relaxed),
            decimated: c.decimated.load(Ordering::Relaxed),
            overflow_notices: OVERFLOW_NOTICES
                .load(Ordering::Relaxed)
                .saturating_sub(self.inner.overflow_at_start),
        }
    }

    /// Stops serving: closes every connection and the listening socket (waits at most
    /// about a second). Idempotent.
    pub fn stop(&self) {
        let handle = self.inner.handle.lock().ok().and_then(|mut h| h.take());
        if let Some(shutdown) = handle.map(|h| h.stop()) {
            let runtime = self.inner.runtime.lock().ok().and_then(|mut r| r.take());
            if let Some(rt) = runtime {
                let _ = rt.block_on(async {
                    tokio::time::timeout(Duration::from_secs(1), shutdown.wait()).await
                });
                rt.shutdown_timeout(Duration::from_millis(200));
            }
        }
    }

    /// The writer thread's side: channels and decimation.
    pub(crate) fn feed(&self) -> LiveFeed {
        LiveFeed {
            server: self.clone(),
            channels: Vec::new(),
            period: Duration::from_secs_f64(1.0 / self.inner.hz),
            now: Instant::now(),
            decimated: 0,
        }
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        if let Some(handle) = self.handle.get_mut().ok().and_then(Option::take) {
            handle.stop().detach_all();
        }
        if let Some(rt) = self.runtime.get_mut().ok().and_then(Option::take) {
            rt.shutdown_background();
        }
    }
}

/// One advertised channel of the feed.
struct FeedChannel {
    channel: Arc<RawChannel>,
    decimated: bool,
    next_due: Instant,
}

/// The writer thread's handle on the server: one channel per registered log channel.
pub(crate) struct LiveFeed {
    server: LiveServer,
    /// By the writer's topic index.
    channels: Vec<Option<FeedChannel>>,
    period: Duration,
    /// Wall-clock time of the current batch ([`tick`](Self::tick)).
    now: Instant,
    /// Decimated since the last [`tick`](Self::tick) (added to the shared counter there, not
    /// per record).
    decimated: u64,
}

impl LiveFeed {
    /// Advertises `topic` (JSON messages, `jsonschema` schema `schema_name` = `schema`) as
    /// the writer's topic `index`.
    pub(crate) fn add_channel(
        &mut self,
        index: usize,
        topic: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Result<(), LiveError> {
        let channel = ChannelBuilder::new(topic)
            .context(&self.server.inner.context)
            .message_encoding("json")
            .schema(Schema::new(schema_name, "jsonschema", schema.to_vec()))
            .build_raw()
            .map_err(|e| LiveError::Channel {
                topic: topic.to_owned(),
                reason: e.to_string(),
            })?;
        if self.channels.len() <= index {
            self.channels.resize_with(index + 1, || None);
        }
        self.channels[index] = Some(FeedChannel {
            channel,
            decimated: !UNDECIMATED_TOPICS.contains(&topic),
            next_due: self.now,
        });
        Ok(())
    }

    /// Reads the wall clock once for the records that follow (once per writer batch).
    pub(crate) fn tick(&mut self) {
        self.now = Instant::now();
        self.publish_counts();
    }

    fn publish_counts(&mut self) {
        if self.decimated > 0 {
            let c = &self.server.inner.counters;
            c.decimated.fetch_add(self.decimated, Ordering::Relaxed);
            self.decimated = 0;
        }
    }

    /// Offers the JSON `data` just written for topic `index` at `log_time_ns`. Never waits:
    /// the server queues it per subscribed client (dropping a slow client's oldest).
    pub(crate) fn offer(&mut self, index: usize, log_time_ns: u64, data: &[u8]) {
        let Some(Some(ch)) = self.channels.get_mut(index) else {
            return;
        };
        if !ch.channel.has_sinks() {
            return;
        }
        if ch.decimated {
            if self.now < ch.next_due {
                self.decimated += 1;
                return;
            }
            ch.next_due += self.period;
            if ch.next_due <= self.now {
                ch.next_due = self.now + self.period;
            }
        }
        ch.channel.log_with_meta(
            data,
            PartialMetadata {
                log_time: Some(log_time_ns),
            },
        );
        let counters = &self.server.inner.counters;
        counters.published.fetch_add(1, Ordering::Relaxed);
    }

    /// What the server did so far.
    pub(crate) fn stats(&mut self) -> LiveStats {
        self.publish_counts();
        self.server.stats()
    }
}

impl Drop for LiveFeed {
    fn drop(&mut self) {
        for ch in self.channels.iter().flatten() {
            ch.channel.close();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn port_in_use_names_the_address() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = taken.local_addr().unwrap();
        let e = LiveServer::start(&LiveOptions {
            bind: addr,
            hz: 50.0,
            name: "test".into(),
        })
        .unwrap_err();
        assert!(matches!(e, LiveError::Bind { .. }), "{e}");
        assert!(e.to_string().contains(&addr.to_string()), "{e}");
    }

    #[test]
    fn starts_on_a_free_port_and_stops() {
        let server = LiveServer::start(&LiveOptions {
            bind: "127.0.0.1:0".parse().unwrap(),
            hz: 50.0,
            name: "test".into(),
        })
        .unwrap();
        let addr = server.local_addr();
        assert_ne!(addr.port(), 0);
        let mut feed = server.feed();
        feed.add_channel(0, "/loop/timing", "precess.LoopTiming", b"{}")
            .unwrap();
        // Nobody subscribed: nothing is published or counted.
        feed.offer(0, 1, b"{}");
        assert_eq!(server.stats(), LiveStats::default());
        drop(feed);
        server.stop();
        // The port is free again.
        std::net::TcpListener::bind(addr).unwrap();
        let e = LiveServer::start(&LiveOptions {
            bind: addr,
            hz: 0.0,
            name: "test".into(),
        })
        .unwrap_err();
        assert!(e.to_string().contains("0 Hz"), "{e}");
    }
}
