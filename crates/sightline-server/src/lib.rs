//! Transports of sightline: the TCP line protocol robot controllers speak (and JSON lines on
//! the same port for other clients), the audit log, and the live web dashboard.
//!
//! The server is given a [`FrameSource`] (a replayed or watched scene folder, a simulated cell
//! behind an [`sightline_scene::FnSource`]), an application as an `Arc<dyn Locator>` and,
//! optionally, a function that draws a report on its frame. It keeps the newest frames (the
//! application's [`sightline_contract::WindowSpec`]) and the cell's state, locates every target
//! on each new frame in the background as soon as it arrives, answers each request from the
//! newest completed report (or from the next frame's, with `NEXT`), runs the application on a
//! bounded blocking pool and caches reports per (frame, query). `GRASP` and `PLACE` stand for
//! the application's [`sightline_contract::Roles`]. With the cargo feature `zenoh` it also
//! answers the same requests over Zenoh and publishes every report. `docs/PROTOCOL.md` is the
//! protocol reference.
//!
//! It knows the applications only through the contract: it depends on no algorithm crate.
//!
//! # Under faults and abuse
//!
//! - **No stale pose**: while the source is failing or its newest frame is older than
//!   [`ServerConfig::max_frame_age`], poses are refused (`ERR SOURCE_FAILED`, `ERR
//!   STALE_FRAME`, with the cause), and the dashboard shows why in red.
//! - **No lock-out**: at most [`ServerConfig::max_clients`] line-protocol connections and
//!   [`ServerConfig::max_clients_per_peer`] from one address; a connection beyond either takes
//!   the slot of the oldest one that has not made a request (with a token: not authenticated),
//!   so idle or trickling connections never shut a working client out. The dashboard takes at
//!   most [`ServerConfig::max_http_connections`] connections, each with
//!   [`ServerConfig::http_header_timeout`] to send its headers, and
//!   [`ServerConfig::max_event_streams`] event streams; its picture is drawn once per report.
//! - **No leaked token**: a token has at least [`MIN_TOKEN_LEN`] characters; it is never
//!   written to the audit log or the dashboard, nor echoed, whatever the shape of the line; after
//!   three wrong tokens from one address, its next tries wait 250 ms, doubling up to 4 s.
//! - **No lost audit record** (the durability promise, [`audit`]): a reply's record is handed
//!   to the operating system before the reply is sent (a pose whose record cannot be written
//!   within 1 s is withheld, `ERR AUDIT`), and synced to the disk within 1 s or 64 records,
//!   and at stop; `STATUS` counts the records that failed (`audit_errors=`).
//!
//! ```no_run
//! # async fn demo(locator: std::sync::Arc<dyn sightline_contract::Locator>) -> Result<(), sightline_server::ServerError> {
//! use sightline_scene::SceneReplay;
//! use sightline_server::{Server, ServerConfig};
//! let source = SceneReplay::open("scenes/labware", true, std::time::Duration::from_millis(100))
//!     .map_err(|e| sightline_server::ServerError::Config(e.to_string()))?;
//! let server = Server::start(ServerConfig::default(), Box::new(source), locator, None).await?;
//! println!("TCP {} dashboard {:?}", server.tcp_addr(), server.http_addr());
//! server.run_until(tokio::time::sleep(std::time::Duration::from_secs(60))).await
//! # }
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod audit;
pub mod bench;
mod dashboard;
mod engine;
mod error;
mod exchange;
pub mod protocol;
mod tcp;
#[cfg(feature = "zenoh")]
mod zenoh_transport;

pub use bench::{BenchResult, bench_clients};
pub use error::ServerError;
pub use protocol::{ErrorCode, Mode, ProtocolError, Reply, Request, format_reply, parse_request};
#[cfg(feature = "zenoh")]
pub use zenoh_transport::{DEFAULT_ZENOH_PORT, ZenohConfig};

use audit::{AuditLog, AuditRecord};
use engine::{Engine, SourceHealth};
use sightline_contract::{Locator, Report};
use sightline_geometry::PoseFormat;
use sightline_scene::{Frame, FrameSource};
use std::collections::{BTreeMap, VecDeque};
use std::future::Future;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::TcpListener;
use tokio::sync::{broadcast, watch};
use tokio::task::JoinHandle;

/// Draws a report on its frame (polygons, crosses, verdict colours) for the dashboard.
pub type AnnotateFn = Arc<dyn Fn(&Frame, &Report) -> image::RgbImage + Send + Sync>;

/// Default TCP port of the line protocol.
pub const DEFAULT_PORT: u16 = 5020;
/// Default port of the dashboard.
pub const DEFAULT_HTTP_PORT: u16 = 5080;
/// Shortest token accepted: 16 characters. With the wrong-token backoff (at most one guess per
/// few seconds per address) a random 16-character token is out of reach of guessing.
pub const MIN_TOKEN_LEN: usize = 16;

/// Everything the server needs to know besides its source and application.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address of the line protocol (default 127.0.0.1).
    pub bind: IpAddr,
    /// Its port; 0 picks a free one ([`Server::tcp_addr`] tells which).
    pub port: u16,
    /// Address of the dashboard (default 127.0.0.1).
    pub http_bind: IpAddr,
    /// Its port (0 = any free one); `None` runs no dashboard.
    pub http_port: Option<u16>,
    /// JSON-lines audit file, appended to.
    pub audit: Option<PathBuf>,
    /// Shared token (printable ASCII, at least [`MIN_TOKEN_LEN`] characters): when set, a
    /// client's first command must be `AUTH <token>`, and the dashboard, when not on loopback,
    /// wants `?token=<token>`. After three wrong tokens from one address its next tries wait
    /// (`ERR AUTH_FAILED … retry in N ms`), doubling up to a few seconds.
    pub token: Option<String>,
    /// Serve a non-loopback address without a token (refused otherwise).
    pub allow_open: bool,
    /// A connection with no complete request for this long is closed (`ERR IDLE_TIMEOUT`).
    pub idle_timeout: Duration,
    /// A client that does not take a reply within this long is disconnected.
    pub write_timeout: Duration,
    /// How long `NEXT` waits for a new frame (`ERR TIMEOUT`).
    pub wait_timeout: Duration,
    /// Answers from a frame older than this are refused while the source is live
    /// (`ERR STALE_FRAME`); `None`: three of the source's periods plus one second.
    pub max_frame_age: Option<Duration>,
    /// Longest request line, bytes before the `\n` (at most [`protocol::MAX_LINE`]).
    pub max_line: usize,
    /// Line-protocol connections at most (default 256). A connection beyond it takes the slot
    /// of the oldest connection that has not yet made a request (with a token: not yet
    /// authenticated), which is told `ERR BUSY` and closed; when every connection has, it is
    /// answered `ERR BUSY` and closed itself. So idle connections never lock a working client
    /// out: the slots of clients that made a request are kept.
    pub max_clients: usize,
    /// Line-protocol connections from one IP address at most (default 128, half of the default
    /// `max_clients`: no one address takes every slot, and a load test's 64 clients on loopback
    /// fit), with the same rule for a connection beyond it.
    pub max_clients_per_peer: usize,
    /// Dashboard connections at most (default 64: a few browsers with their event streams and
    /// picture requests); one beyond it gets `503` and is closed at once, so half-open HTTP
    /// connections cannot use up the process's descriptors.
    pub max_http_connections: usize,
    /// A dashboard connection that has not sent a request's complete headers within this long
    /// (default 10 s; also the longest wait between requests on a kept-alive connection) is
    /// closed.
    pub http_header_timeout: Duration,
    /// Event streams (`/events`) open at once at most (default 16); one more gets `503`.
    pub max_event_streams: usize,
    /// Pose encoding of a new connection (`FORMAT` changes it per connection).
    pub default_format: PoseFormat,
    /// Kind for `GRASP <id>` instead of the application's ([`sightline_contract::Roles`]).
    pub grasp_kind: Option<String>,
    /// Kind for `PLACE <id>` instead of the application's.
    pub place_kind: Option<String>,
    /// Locator runs at once (0 = one per core).
    pub workers: usize,
    /// Join a Zenoh network: the locate queryable and the detections publisher.
    #[cfg(feature = "zenoh")]
    pub zenoh: Option<ZenohConfig>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: DEFAULT_PORT,
            http_bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            http_port: Some(DEFAULT_HTTP_PORT),
            audit: None,
            token: None,
            allow_open: false,
            idle_timeout: Duration::from_secs(600),
            write_timeout: Duration::from_secs(10),
            wait_timeout: Duration::from_secs(5),
            max_frame_age: None,
            max_line: protocol::MAX_LINE,
            max_clients: 256,
            max_clients_per_peer: 128,
            max_http_connections: 64,
            http_header_timeout: Duration::from_secs(10),
            max_event_streams: 16,
            default_format: PoseFormat::Abb,
            grasp_kind: None,
            place_kind: None,
            workers: 0,
            #[cfg(feature = "zenoh")]
            zenoh: None,
        }
    }
}

impl ServerConfig {
    /// Loopback, free ports for both servers (for tests and benchmarks).
    pub fn ephemeral() -> Self {
        Self { port: 0, http_port: Some(0), ..Self::default() }
    }

    fn check(&self) -> Result<(), ServerError> {
        if self.max_line == 0 || self.max_line > protocol::MAX_LINE {
            return Err(ServerError::Config(format!("max_line {} must be 1..={}", self.max_line, protocol::MAX_LINE)));
        }
        if self.max_frame_age.is_some_and(|age| age.is_zero()) {
            return Err(ServerError::Config("max_frame_age must be above zero".into()));
        }
        for (name, value) in [
            ("max_clients", self.max_clients),
            ("max_clients_per_peer", self.max_clients_per_peer),
            ("max_http_connections", self.max_http_connections),
            ("max_event_streams", self.max_event_streams),
        ] {
            if value == 0 {
                return Err(ServerError::Config(format!("{name} must be at least 1")));
            }
        }
        if self.http_header_timeout.is_zero() {
            return Err(ServerError::Config("http_header_timeout must be above zero".into()));
        }
        if let Some(token) = &self.token {
            // Neither message quotes the token: it may be on a screen or in a log.
            if !token.bytes().all(|b| b.is_ascii_graphic()) {
                return Err(ServerError::Config("the token must be printable ASCII without spaces".into()));
            }
            if token.len() < MIN_TOKEN_LEN {
                return Err(ServerError::Config(format!(
                    "the token has {} characters, at least {MIN_TOKEN_LEN} are needed (e.g. `openssl rand -hex 16`)",
                    token.len()
                )));
            }
        }
        let open = |ip: IpAddr| !ip.is_loopback() && self.token.is_none() && !self.allow_open;
        if open(self.bind) {
            return Err(ServerError::InsecureBind { addr: SocketAddr::new(self.bind, self.port) });
        }
        if let Some(port) = self.http_port.filter(|_| open(self.http_bind)) {
            return Err(ServerError::InsecureBind { addr: SocketAddr::new(self.http_bind, port) });
        }
        #[cfg(feature = "zenoh")]
        if let Some(zenoh) = &self.zenoh {
            zenoh.check(self.allow_open)?;
        }
        Ok(())
    }
}

/// A connected client, as the dashboard lists it.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct ClientInfo {
    pub id: u64,
    pub peer: String,
    pub connected_unix: f64,
    pub requests: u64,
    pub last: String,
    /// Its IP address, for the per-peer cap.
    #[serde(skip)]
    pub ip: IpAddr,
    /// It has made a request (with a token: authenticated): its slot is kept.
    #[serde(skip)]
    pub established: bool,
    /// Tells its task to close it, its slot given to a newer connection.
    #[serde(skip)]
    pub evict: Arc<tokio::sync::Notify>,
}

/// State shared by the server's tasks.
pub(crate) struct Shared {
    pub config: ServerConfig,
    pub engine: Engine,
    pub audit: AuditLog,
    pub annotate: Option<AnnotateFn>,
    pub source_name: String,
    pub tcp_addr: SocketAddr,
    pub http_addr: Option<SocketAddr>,
    pub started: Instant,
    pub clients: Mutex<BTreeMap<u64, ClientInfo>>,
    pub next_client: AtomicU64,
    /// Wrong tokens per address, for the backoff.
    pub auth_failures: Mutex<exchange::AuthFailures>,
    pub requests: AtomicU64,
    /// Dashboard events, JSON text.
    pub events: broadcast::Sender<Arc<str>>,
    /// The latest exchanges, JSON text, for a page that opens late.
    pub history: Mutex<VecDeque<Arc<str>>>,
    pub shutdown: watch::Receiver<bool>,
}

/// A running server: its addresses, and the handle to stop it.
pub struct Server {
    tcp_addr: SocketAddr,
    http_addr: Option<SocketAddr>,
    shutdown: watch::Sender<bool>,
    tasks: Vec<(&'static str, JoinHandle<Result<(), ServerError>>)>,
    audit: AuditLog,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server").field("tcp_addr", &self.tcp_addr).field("http_addr", &self.http_addr).finish()
    }
}

impl Server {
    /// Binds the ports, opens the audit log and starts serving; returns once both ports
    /// listen.
    pub async fn start(
        config: ServerConfig,
        source: Box<dyn FrameSource>,
        locator: Arc<dyn Locator>,
        annotate: Option<AnnotateFn>,
    ) -> Result<Self, ServerError> {
        config.check()?;
        let tcp_want = SocketAddr::new(config.bind, config.port);
        let tcp = TcpListener::bind(tcp_want).await.map_err(|source| ServerError::Bind {
            what: "tcp",
            addr: tcp_want,
            source,
        })?;
        let tcp_addr = tcp.local_addr().map_err(|source| ServerError::Bind { what: "tcp", addr: tcp_want, source })?;
        let http = match config.http_port {
            Some(port) => {
                let want = SocketAddr::new(config.http_bind, port);
                let listener = TcpListener::bind(want).await.map_err(|source| ServerError::Bind {
                    what: "http",
                    addr: want,
                    source,
                })?;
                let addr =
                    listener.local_addr().map_err(|source| ServerError::Bind { what: "http", addr: want, source })?;
                Some((listener, addr))
            }
            None => None,
        };
        let http_addr = http.as_ref().map(|(_, addr)| *addr);
        #[cfg(feature = "zenoh")]
        let zenoh = match &config.zenoh {
            Some(zenoh) => Some(zenoh_transport::open(zenoh).await?),
            None => None,
        };
        let audit = match &config.audit {
            Some(path) => AuditLog::open(path).map_err(|source| ServerError::Audit { path: path.clone(), source })?,
            None => AuditLog::disabled(),
        };
        let workers = match config.workers {
            0 => std::thread::available_parallelism().map_or(2, usize::from),
            n => n,
        };
        let (frames_tx, frames_rx) = watch::channel(None);
        let (shutdown_tx, shutdown_rx) = watch::channel(false);
        let health = Arc::new(SourceHealth::default());
        let window = locator.window().most;
        let max_frame_age = config.max_frame_age.unwrap_or_else(|| 3 * source.period() + Duration::from_secs(1));
        let engine = Engine::new(locator, frames_rx, health.clone(), workers, (config.wait_timeout, max_frame_age));
        let source_name = source.describe();
        let mut start = AuditRecord::now("start");
        start.note = Some(format!(
            "tcp {tcp_addr}, dashboard {}, task {}, source {source_name}",
            http_addr.map_or("off".to_string(), |a| a.to_string()),
            engine.task_name()
        ));
        audit.write(&start).await;
        let shared = Arc::new(Shared {
            config,
            engine,
            audit: audit.clone(),
            annotate,
            source_name,
            tcp_addr,
            http_addr,
            started: Instant::now(),
            clients: Mutex::new(BTreeMap::new()),
            next_client: AtomicU64::new(1),
            auth_failures: Mutex::new(exchange::AuthFailures::default()),
            requests: AtomicU64::new(0),
            events: broadcast::channel(1024).0,
            history: Mutex::new(VecDeque::new()),
            shutdown: shutdown_rx.clone(),
        });
        let mut tasks: Vec<(&'static str, JoinHandle<Result<(), ServerError>>)> = Vec::new();
        tasks.push((
            "source",
            tokio::spawn(async move {
                engine::drive_source(source, window, frames_tx, health, shutdown_rx).await;
                Ok(())
            }),
        ));
        let prefetch_shared = shared.clone();
        let prefetch_shutdown = shared.shutdown.clone();
        tasks.push((
            "prefetch",
            tokio::spawn(async move {
                prefetch_shared.engine.prefetch(prefetch_shutdown).await;
                Ok(())
            }),
        ));
        let tcp_shared = shared.clone();
        tasks.push((
            "tcp",
            tokio::spawn(async move {
                tcp::accept_loop(tcp, tcp_shared).await;
                Ok(())
            }),
        ));
        #[cfg(feature = "zenoh")]
        if let Some(zenoh) = zenoh {
            tasks.push(("zenoh", tokio::spawn(zenoh_transport::serve(zenoh, shared.clone()))));
        }
        if let Some((listener, _)) = http {
            tasks.push(("dashboard", tokio::spawn(dashboard::serve(listener, shared.clone()))));
            tasks.push(("dashboard reports", tokio::spawn(dashboard::forward_reports(shared.clone()))));
        }
        Ok(Self { tcp_addr, http_addr, shutdown: shutdown_tx, tasks, audit })
    }

    /// Where the line protocol listens.
    pub fn tcp_addr(&self) -> SocketAddr {
        self.tcp_addr
    }

    /// Where the dashboard listens, if it runs.
    pub fn http_addr(&self) -> Option<SocketAddr> {
        self.http_addr
    }

    /// Stops accepting, closes every connection after its current request, and waits for
    /// the tasks to end.
    pub async fn shutdown(self) -> Result<(), ServerError> {
        self.shutdown.send_replace(true);
        let mut first_error = None;
        for (what, task) in self.tasks {
            let result = match task.await {
                Ok(result) => result,
                Err(e) => Err(ServerError::Task { what, message: e.to_string() }),
            };
            if let Err(e) = result {
                first_error.get_or_insert(e);
            }
        }
        self.audit.write(&AuditRecord::now("stop")).await;
        // The durability promise (crate::audit): every record is on the disk at stop.
        self.audit.sync().await;
        first_error.map_or(Ok(()), Err)
    }

    /// Serves until `signal` completes, then shuts down.
    pub async fn run_until(self, signal: impl Future<Output = ()>) -> Result<(), ServerError> {
        signal.await;
        self.shutdown().await
    }
}

/// Starts the server and serves until `shutdown` completes. [`Server::start`] does the same
/// and also tells the bound addresses.
pub async fn run(
    config: ServerConfig,
    source: Box<dyn FrameSource>,
    locator: Arc<dyn Locator>,
    annotate: Option<AnnotateFn>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServerError> {
    Server::start(config, source, locator, annotate).await?.run_until(shutdown).await
}
