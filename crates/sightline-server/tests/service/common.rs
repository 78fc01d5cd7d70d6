//! Test doubles: a fake application, tiny frames made in memory, sources, a line client.
#![allow(dead_code)]

use sightline_contract::{CellState, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError};
use sightline_geometry::{RigidTransform, Vector3};
use sightline_scene::{Frame, FrameSource, SourceError, SourcePoll};
use sightline_server::{Server, ServerConfig};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};

#[path = "../../../sightline-scene/tests/support/mod.rs"]
mod frames;
pub use frames::{WIDTH, tiny_frame};

/// The fake application: kinds `labware` and `holder`, ids 1..=8. Id 7 is "tilted" (not
/// actionable); a frame without depth gives `no_depth`; kind `panic` panics; kind `strict`
/// fails with `BadFrame` on a frame without depth. Each locate sleeps `cost` and is counted.
pub struct FakeLocator {
    pub calls: AtomicUsize,
    pub cost: Duration,
}

impl FakeLocator {
    pub fn new(cost: Duration) -> Arc<Self> {
        Arc::new(Self { calls: AtomicUsize::new(0), cost })
    }

    pub fn calls(&self) -> usize {
        self.calls.load(Ordering::SeqCst)
    }
}

pub const KINDS: [&str; 2] = ["labware", "holder"];

fn target(frame: &Frame, kind: &str, id: u32) -> TargetReport {
    let centre = [2.0 + id as f64, 3.0];
    let base = TargetReport {
        id,
        kind: kind.to_string(),
        state: "found".into(),
        actionable: true,
        reason: format!("fake {kind} {id} on frame {}", frame.index),
        score: 0.9,
        polygon_px: vec![
            [centre[0] - 1.0, 2.0],
            [centre[0] + 1.0, 2.0],
            [centre[0] + 1.0, 4.0],
            [centre[0] - 1.0, 4.0],
        ],
        centre_px: Some(centre),
        pose: Some(RigidTransform::from_translation(Vector3::new(id as f64 * 0.1, frame.index as f64 * 0.001, 0.5))),
        approach_pose: None,
        details: BTreeMap::new(),
    };
    if frame.depth.is_none() {
        return TargetReport {
            state: "no_depth".into(),
            actionable: false,
            pose: None,
            reason: format!("frame {} has no depth image", frame.index),
            ..base
        };
    }
    if id == 7 {
        return TargetReport { state: "tilted".into(), actionable: false, reason: "tilt 31.0 deg > 10".into(), ..base };
    }
    base
}

impl Locator for FakeLocator {
    fn name(&self) -> &str {
        "fake"
    }

    fn roles(&self) -> Roles {
        Roles::new(Some("labware"), Some("holder"))
    }

    fn locate(&self, window: &FrameWindow<'_>, _: &mut CellState, query: &TargetQuery) -> Result<Report, TaskError> {
        let frame = window.newest();
        self.calls.fetch_add(1, Ordering::SeqCst);
        std::thread::sleep(self.cost);
        let check_kind = |kind: &str| {
            if kind == "panic" {
                panic!("fake locator asked to panic");
            }
            if kind == "strict" && frame.depth.is_none() {
                return Err(TaskError::BadFrame { index: frame.index, what: "no depth image".into() });
            }
            if kind == "strict" || KINDS.contains(&kind) {
                Ok(())
            } else {
                Err(TaskError::UnknownKind { kind: kind.to_string(), known: KINDS.join(", ") })
            }
        };
        let targets = match query {
            TargetQuery::All => KINDS.iter().flat_map(|k| (1..=8).map(move |id| target(frame, k, id))).collect(),
            TargetQuery::Kind(kind) => {
                check_kind(kind)?;
                (1..=8).map(|id| target(frame, kind, id)).collect()
            }
            TargetQuery::One { kind, id } => {
                check_kind(kind)?;
                if !(1..=8).contains(id) {
                    return Err(TaskError::UnknownId { kind: kind.clone(), id: *id, known: "1..8".into() });
                }
                vec![target(frame, kind, *id)]
            }
        };
        Ok(Report {
            task: "fake".into(),
            frame_index: frame.index,
            targets,
            timings_ms: vec![("detect".into(), 1.5), ("localize".into(), 0.5), ("total".into(), 2.0)],
        })
    }
}

/// A source that never has a frame (a camera not started yet).
pub struct NoFrames;

impl FrameSource for NoFrames {
    fn describe(&self) -> String {
        "no frames".into()
    }
    fn period(&self) -> Duration {
        Duration::from_millis(20)
    }
    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        Ok(SourcePoll::Pending)
    }
}

/// A fresh frame with depth every `period`.
pub fn stream_source(period: Duration) -> Box<dyn FrameSource> {
    Box::new(sightline_scene::FnSource::new("tiny stream", period, |i| Ok(tiny_frame(i, true))))
}

pub fn config() -> ServerConfig {
    ServerConfig {
        idle_timeout: Duration::from_secs(20),
        wait_timeout: Duration::from_secs(2),
        ..ServerConfig::ephemeral()
    }
}

pub async fn start(config: ServerConfig, source: Box<dyn FrameSource>, locator: Arc<FakeLocator>) -> Server {
    Server::start(config, source, locator, None).await.expect("server starts on loopback")
}

/// Waits until the server has a frame (PING is answered before; LOCATE needs one).
pub async fn wait_for_frame(client: &mut Client) {
    for _ in 0..200 {
        let reply = client.ask("STATUS").await;
        if !reply.contains("frame=-") {
            return;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("no frame within 1 s");
}

/// A line client.
pub struct Client {
    pub read: BufReader<OwnedReadHalf>,
    pub write: OwnedWriteHalf,
}

impl Client {
    pub async fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).await.expect("connects to loopback");
        let (read, write) = stream.into_split();
        Self { read: BufReader::new(read), write }
    }

    pub async fn send_raw(&mut self, bytes: &[u8]) {
        self.write.write_all(bytes).await.expect("send");
    }

    /// The next reply line, without `\n`; `None` when the server closed.
    pub async fn line(&mut self) -> Option<String> {
        let mut line = String::new();
        let read = tokio::time::timeout(Duration::from_secs(10), self.read.read_line(&mut line))
            .await
            .expect("a reply within 10 s")
            .expect("read");
        if read == 0 { None } else { Some(line.trim_end_matches('\n').to_string()) }
    }

    pub async fn ask(&mut self, request: &str) -> String {
        self.send_raw(format!("{request}\n").as_bytes()).await;
        self.line().await.unwrap_or_else(|| panic!("server closed instead of answering {request:?}"))
    }
}

/// GET `path` from the dashboard at `addr`: the response's headers and body.
pub async fn http_get(addr: std::net::SocketAddr, path: &str) -> (String, Vec<u8>) {
    http_get_as(addr, path, &addr.to_string()).await
}

/// GET `path` naming `host` as the `Host`: the response's headers and body.
pub async fn http_get_as(addr: std::net::SocketAddr, path: &str, host: &str) -> (String, Vec<u8>) {
    let mut stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let request = format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n");
    stream.write_all(request.as_bytes()).await.expect("send");
    let mut bytes = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut bytes))
        .await
        .expect("in time")
        .expect("read");
    let split = bytes.windows(4).position(|w| w == b"\r\n\r\n").expect("headers end");
    (String::from_utf8_lossy(&bytes[..split]).into_owned(), bytes[split + 4..].to_vec())
}
