use std::net::SocketAddr;
use std::path::PathBuf;
use thiserror::Error;

/// Errors starting or running the server; each names the address or file involved.
#[derive(Debug, Error)]
pub enum ServerError {
    /// A port that could not be bound (in use, no permission).
    #[error("cannot bind the {what} port {addr}: {source}")]
    Bind {
        /// `tcp` or `http`.
        what: &'static str,
        /// The address asked for.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// A non-loopback address without a token (set `token`, or `allow_open` to accept this).
    #[error(
        "refusing to serve {addr} without a token: set a token (clients then send AUTH <token> first) or allow_open"
    )]
    InsecureBind {
        /// The address.
        addr: SocketAddr,
    },
    /// A Zenoh listen endpoint off loopback without `allow_open`: Zenoh queries carry no token.
    #[error(
        "refusing to listen for Zenoh on {endpoint}: Zenoh queries carry no token; listen on loopback and connect to \
         a router, or allow_open"
    )]
    OpenZenoh {
        /// The endpoint.
        endpoint: String,
    },
    /// Zenoh failed: opening the session, declaring a key, closing.
    #[error("zenoh: {what}: {message}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// Zenoh's error.
        message: String,
    },
    /// A configuration value that cannot work.
    #[error("server configuration: {0}")]
    Config(String),
    /// The audit log could not be opened.
    #[error("audit log {}: {source}", path.display())]
    Audit {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A server task ended abnormally (panicked).
    #[error("server task {what} failed: {message}")]
    Task {
        /// Which task.
        what: &'static str,
        /// The panic or error.
        message: String,
    },
}
