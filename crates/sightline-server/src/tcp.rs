//! The TCP side: accepting connections, `\n` framing with a line limit, one task per
//! connection answering its requests in order (through [`crate::exchange`]).

use crate::audit::AuditRecord;
use crate::audit::Sent;
use crate::exchange::{self, Session};
use crate::protocol::{ErrorCode, Mode, ProtocolError, Reply, format_reply, parse_request_limited};
use crate::{ClientInfo, Shared};
use std::collections::BTreeMap;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::Ordering;
use std::sync::{Arc, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio::io::{AsyncBufReadExt, AsyncRead, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;
use tokio::net::tcp::OwnedWriteHalf;
use tokio::sync::Notify;
use tokio::task::JoinSet;

/// A line without `\n` after this many times the limit closes the connection.
const DISCARD_FACTOR: usize = 16;

/// One framed line.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum RawLine {
    /// The bytes before the `\n`.
    Complete(Vec<u8>),
    /// A line over the limit, discarded; `ended` is false when the client sent so much
    /// without a `\n` that the connection is given up.
    TooLong { len: usize, ended: bool },
}

/// `\n` framing over a byte stream, holding at most `max` bytes of a line.
pub(crate) struct LineReader<R> {
    inner: BufReader<R>,
    max: usize,
}

impl<R: AsyncRead + Unpin> LineReader<R> {
    pub fn new(inner: R, max: usize) -> Self {
        Self { inner: BufReader::new(inner), max }
    }

    /// The next line; `None` at the end of the stream (a last line without `\n` is dropped:
    /// the framing is explicit).
    pub async fn next_line(&mut self) -> io::Result<Option<RawLine>> {
        let mut line = Vec::new();
        let mut len = 0usize;
        loop {
            let buf = self.inner.fill_buf().await?;
            if buf.is_empty() {
                return Ok(None);
            }
            let newline = buf.iter().position(|&b| b == b'\n');
            let chunk = &buf[..newline.unwrap_or(buf.len())];
            len += chunk.len();
            if len <= self.max {
                line.extend_from_slice(chunk);
            }
            let used = chunk.len() + usize::from(newline.is_some());
            self.inner.consume(used);
            if newline.is_some() {
                return Ok(Some(if len > self.max {
                    RawLine::TooLong { len, ended: true }
                } else {
                    RawLine::Complete(line)
                }));
            }
            if len > self.max.saturating_mul(DISCARD_FACTOR) {
                return Ok(Some(RawLine::TooLong { len, ended: false }));
            }
        }
    }
}

pub(crate) async fn accept_loop(listener: tokio::net::TcpListener, shared: Arc<Shared>) {
    accept_until_shutdown(listener, &shared, |stream, peer, connections| {
        let id = shared.next_client.fetch_add(1, Ordering::Relaxed);
        // Admitted here, in the order of arrival, so that a newer connection never takes the
        // slot of one accepted before it had a chance to run.
        let admitted = admit(&shared, id, peer);
        connections.spawn(connection(stream, peer, id, admitted, shared.clone()));
    })
    .await;
}

/// The accept loop of both listeners (robot port and dashboard): accepts until the server shuts
/// down, hands each connection to `serve` (which spawns it on the set), reaps finished ones as
/// it goes, waits instead of spinning when `accept` fails (out of file descriptors and the like),
/// and returns once every connection has ended.
pub(crate) async fn accept_until_shutdown(
    listener: tokio::net::TcpListener,
    shared: &Shared,
    mut serve: impl FnMut(TcpStream, SocketAddr, &mut JoinSet<()>),
) {
    let mut shutdown = shared.shutdown.clone();
    let mut connections = JoinSet::new();
    loop {
        let accepted = tokio::select! {
            _ = shutdown.wait_for(|&stop| stop) => break,
            accepted = listener.accept() => accepted,
        };
        while connections.try_join_next().is_some() {}
        match accepted {
            Ok((stream, peer)) => serve(stream, peer, &mut connections),
            Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    }
    drop(listener);
    while connections.join_next().await.is_some() {}
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

async fn send(write: &mut OwnedWriteHalf, line: &str, timeout: Duration) -> bool {
    let mut bytes = Vec::with_capacity(line.len() + 1);
    bytes.extend_from_slice(line.as_bytes());
    bytes.push(b'\n');
    matches!(tokio::time::timeout(timeout, write.write_all(&bytes)).await, Ok(Ok(())))
}

/// Which connection makes room for a new one from `ip`: `Ok(None)` when there is room,
/// `Ok(Some(id))` the oldest connection not yet established from that peer (when the peer is at
/// `per_peer`) or from anyone (when the server is at `total`), `Err` why there is none.
fn make_room(
    clients: &BTreeMap<u64, ClientInfo>,
    ip: IpAddr,
    total: usize,
    per_peer: usize,
) -> Result<Option<u64>, String> {
    let oldest_waiting =
        |from_peer: bool| clients.values().find(|c| !c.established && (!from_peer || c.ip == ip)).map(|c| c.id);
    if clients.values().filter(|c| c.ip == ip).count() >= per_peer {
        return oldest_waiting(true).map(Some).ok_or_else(|| format!("{per_peer} clients connected from {ip}"));
    }
    if clients.len() >= total {
        return oldest_waiting(false).map(Some).ok_or_else(|| format!("{total} clients connected"));
    }
    Ok(None)
}

/// Registers connection `id` from `peer`, closing the connection whose slot it takes; the
/// handle that closes it in turn, or the reason it is refused.
fn admit(shared: &Shared, id: u64, peer: SocketAddr) -> Result<Arc<Notify>, String> {
    let config = &shared.config;
    let mut clients = shared.clients.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(victim) = make_room(&clients, peer.ip(), config.max_clients, config.max_clients_per_peer)?
        && let Some(info) = clients.remove(&victim)
    {
        // A permit is stored if its task is not waiting yet.
        info.evict.notify_one();
    }
    let evict = Arc::new(Notify::new());
    let info = ClientInfo {
        id,
        peer: peer.to_string(),
        connected_unix: unix_now(),
        requests: 0,
        last: String::new(),
        ip: peer.ip(),
        established: false,
        evict: evict.clone(),
    };
    clients.insert(id, info);
    Ok(evict)
}

/// Marks connection `id` as established: its slot is no longer given to newer connections.
fn establish(shared: &Shared, id: u64) {
    if let Some(info) = shared.clients.lock().unwrap_or_else(PoisonError::into_inner).get_mut(&id) {
        info.established = true;
    }
}

async fn connection(
    stream: TcpStream,
    peer: SocketAddr,
    id: u64,
    admitted: Result<Arc<Notify>, String>,
    shared: Arc<Shared>,
) {
    let _ = stream.set_nodelay(true);
    let config = &shared.config;
    let peer_text = peer.to_string();
    let (read, mut write) = stream.into_split();
    let mut record = AuditRecord::now("connect");
    record.client = Some(id);
    record.peer = Some(peer_text.clone());
    let evict = match admitted {
        Ok(evict) => evict,
        Err(why) => {
            let reply = format_reply(
                None,
                Mode::Text,
                &Reply::Error { code: ErrorCode::Busy, message: why },
                config.default_format,
            );
            record.note = Some(reply.clone());
            shared.audit.write_later(&record);
            let _ = send(&mut write, &reply, config.write_timeout).await;
            return;
        }
    };
    shared.audit.write_later(&record);
    crate::dashboard::clients_changed(&shared);

    let mut lines = LineReader::new(read, config.max_line);
    let mut session = Session::new(config);
    session.peer = Some(peer.ip());
    let mut established = false;
    let mut shutdown = shared.shutdown.clone();
    let why = loop {
        let read = tokio::select! {
            _ = shutdown.wait_for(|&stop| stop) => break "server shutting down",
            () = evict.notified() => None,
            read = tokio::time::timeout(config.idle_timeout, lines.next_line()) => Some(read),
        };
        let Some(read) = read else {
            let message = if config.token.is_some() {
                "a newer connection took the slot of this one, which had not authenticated"
            } else {
                "a newer connection took the slot of this one, which had made no request"
            };
            let reply = Reply::Error { code: ErrorCode::Busy, message: message.to_string() };
            let _ =
                send(&mut write, &format_reply(None, Mode::Text, &reply, session.format), config.write_timeout).await;
            break "slot given to a newer connection";
        };
        let line = match read {
            Err(_) => {
                let reply = format_reply(
                    None,
                    Mode::Text,
                    &Reply::Error {
                        code: ErrorCode::IdleTimeout,
                        message: format!("no request for {} s, closing", config.idle_timeout.as_secs_f64()),
                    },
                    session.format,
                );
                let _ = send(&mut write, &reply, config.write_timeout).await;
                break "idle timeout";
            }
            Ok(Err(_)) => break "read error",
            Ok(Ok(None)) => break "closed by the client",
            Ok(Ok(Some(line))) => line,
        };
        let started = Instant::now();
        let mut outcome = exchange::answer(parse(&line, config.max_line), &mut session, &shared).await;
        let reply = outcome.line(outcome.mode, session.format);
        let request = match &line {
            RawLine::Complete(bytes) => outcome.shown_request(bytes, config.max_line, config.token.as_deref()),
            RawLine::TooLong { len, .. } => format!("({len} bytes, over the limit)"),
        };
        let sent = Sent {
            client: Some(id),
            peer: &peer_text,
            request: &request,
            reply: &reply,
            mode: outcome.mode,
            format: session.format,
            latency_ms: started.elapsed().as_secs_f64() * 1000.0,
        };
        let written = exchange::record(&shared, &outcome, sent).await;
        let reply =
            if !written && outcome.withhold_pose() { outcome.line(outcome.mode, session.format) } else { reply };
        if session.authed && !established {
            established = true;
            establish(&shared, id);
        }
        if !send(&mut write, &reply, config.write_timeout).await {
            break "client gone before its reply";
        }
        if outcome.close {
            break "closed after the reply";
        }
        if let RawLine::TooLong { ended: false, .. } = line {
            break "line without end";
        }
    };
    let _ = write.shutdown().await;
    shared.clients.lock().unwrap_or_else(PoisonError::into_inner).remove(&id);
    let mut record = AuditRecord::now("disconnect");
    record.client = Some(id);
    record.peer = Some(peer_text);
    record.note = Some(why.to_string());
    shared.audit.write_later(&record);
    crate::dashboard::clients_changed(&shared);
}

/// The request of one framed line.
fn parse(line: &RawLine, max_line: usize) -> Result<crate::Request, ProtocolError> {
    match line {
        RawLine::Complete(bytes) => parse_request_limited(bytes, max_line),
        RawLine::TooLong { len, ended } => Err(ProtocolError {
            seq: None,
            mode: Mode::Text,
            code: ErrorCode::LineTooLong,
            message: if *ended {
                format!("line of {len} bytes, limit {max_line}")
            } else {
                format!("over {len} bytes without a newline, closing")
            },
            secret: false,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn frame_all(input: &[u8], max: usize) -> Vec<RawLine> {
        let mut reader = LineReader::new(input, max);
        let mut lines = Vec::new();
        while let Some(line) = reader.next_line().await.expect("in-memory reads do not fail") {
            lines.push(line);
        }
        lines
    }

    #[tokio::test]
    async fn framing_splits_merged_sends_and_rejects_long_lines() {
        let long = [b'x'; 20];
        let mut input = b"1 PING\n2 PING\r\n\n".to_vec();
        input.extend_from_slice(&long);
        input.extend_from_slice(b"\n3 PING\n4 PI");
        let lines = frame_all(&input, 10).await;
        assert_eq!(
            lines,
            vec![
                RawLine::Complete(b"1 PING".to_vec()),
                RawLine::Complete(b"2 PING\r".to_vec()),
                RawLine::Complete(Vec::new()),
                RawLine::TooLong { len: 20, ended: true },
                RawLine::Complete(b"3 PING".to_vec()),
            ]
        );
        let endless = vec![b'y'; 10 * DISCARD_FACTOR + 5];
        assert!(matches!(frame_all(&endless, 10).await.as_slice(), [RawLine::TooLong { ended: false, .. }]));
    }
}
