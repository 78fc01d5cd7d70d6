//! The audit log: every request and its reply appended to a JSON-lines file, one `write` per
//! line on a file opened for appending, before the reply is sent, so that a lab can trace which
//! pose a robot was given and when.
//!
//! Record fields (`docs/PROTOCOL.md`, "Audit log"): `t_unix` (seconds since the epoch), `event`
//! (`start`, `connect`, `exchange`, `disconnect`, `stop`), `client` (connection number), `peer`,
//! and for exchanges `seq`, `request`, `reply`, `code`, `frame_index`, `format`, `pose`
//! (the encoded values the robot was given) and `latency_ms`.

use crate::protocol::Mode;
use serde::Serialize;
use sightline_geometry::PoseFormat;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use tokio::sync::oneshot;

/// One audit record.
#[derive(Debug, Clone, Default, Serialize)]
pub struct AuditRecord {
    /// Seconds since the Unix epoch.
    pub t_unix: f64,
    /// `start`, `connect`, `exchange`, `disconnect` or `stop`.
    pub event: &'static str,
    /// Connection number (from 1), when about a connection.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub client: Option<u64>,
    /// The client's address.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peer: Option<String>,
    /// The request's sequence number.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seq: Option<u32>,
    /// The request line as received (non-ASCII bytes shown as `\xNN`; long lines clipped).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub request: Option<String>,
    /// The reply line as sent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reply: Option<String>,
    /// `OK` or the error code.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub code: Option<&'static str>,
    /// The frame the answer was computed on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_index: Option<usize>,
    /// Pose format of the connection at the time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub format: Option<&'static str>,
    /// The pose values sent, in `format`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose: Option<Vec<f64>>,
    /// From the end of the request line to the reply, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency_ms: Option<f64>,
    /// Free text (`start`: addresses; `disconnect`: why).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl AuditRecord {
    /// A record of `event` stamped now.
    pub fn now(event: &'static str) -> Self {
        let t_unix = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        Self { t_unix, event, ..Self::default() }
    }
}

/// Shows received bytes as text: printable ASCII as is, others as `\xNN`, at most `max` bytes.
pub fn show_bytes(bytes: &[u8], max: usize) -> String {
    let mut out = String::with_capacity(bytes.len().min(max) + 16);
    for &b in bytes.iter().take(max) {
        if (0x20..0x7f).contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("\\x{b:02x}"));
        }
    }
    if bytes.len() > max {
        out.push_str(&format!("... ({} bytes)", bytes.len()));
    }
    out
}

/// A record and, when the caller waits, where to say whether it was written.
type Job = (String, Option<oneshot::Sender<bool>>);

/// Longest wait for one record; a sink that takes longer is stalled, and records fail at once
/// until it has caught up.
const WRITE_TIMEOUT: Duration = Duration::from_secs(1);

/// Handle to the audit writer thread; cloning is cheap. A log without a file discards records.
#[derive(Debug, Clone)]
pub(crate) struct AuditLog {
    jobs: Option<mpsc::Sender<Job>>,
    pub errors: Arc<AtomicU64>,
    /// Set when a write timed out, cleared when the writer finishes a record.
    stalled: Arc<AtomicBool>,
}

impl AuditLog {
    pub fn disabled() -> Self {
        Self { jobs: None, errors: Arc::new(AtomicU64::new(0)), stalled: Arc::new(AtomicBool::new(false)) }
    }

    /// Opens `path` for appending (creating it) and starts the writer thread.
    pub fn open(path: &Path) -> Result<Self, std::io::Error> {
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        let (jobs, queue) = mpsc::channel::<Job>();
        let errors = Arc::new(AtomicU64::new(0));
        let stalled = Arc::new(AtomicBool::new(false));
        let (thread_errors, thread_stalled) = (errors.clone(), stalled.clone());
        std::thread::Builder::new()
            .name("sightline-audit".into())
            .spawn(move || writer(file, queue, thread_errors, thread_stalled))?;
        Ok(Self { jobs: Some(jobs), errors, stalled })
    }

    /// Appends `record` and waits until it is written: true when it is (or the log is
    /// disabled), false when the write failed, took over a second, or the sink is stalled
    /// (each counted in `errors`).
    pub async fn write(&self, record: &AuditRecord) -> bool {
        let Some(jobs) = &self.jobs else { return true };
        let (done, written) = oneshot::channel();
        let sent = !self.stalled.load(Ordering::Relaxed)
            && serde_json::to_string(record).ok().is_some_and(|line| jobs.send((line, Some(done))).is_ok());
        let ok = sent
            && match tokio::time::timeout(WRITE_TIMEOUT, written).await {
                Ok(result) => result.unwrap_or(false),
                Err(_) => {
                    self.stalled.store(true, Ordering::Relaxed);
                    false
                }
            };
        if !ok {
            self.errors.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Appends `record` without waiting.
    pub fn write_later(&self, record: &AuditRecord) {
        let Some(jobs) = &self.jobs else { return };
        let sent = serde_json::to_string(record).ok().is_some_and(|line| jobs.send((line, None)).is_ok());
        if !sent {
            self.errors.fetch_add(1, Ordering::Relaxed);
        }
    }
}

fn writer(mut file: File, queue: mpsc::Receiver<Job>, errors: Arc<AtomicU64>, stalled: Arc<AtomicBool>) {
    for (mut line, done) in queue {
        line.push('\n');
        // One write per record on an O_APPEND file: records never interleave.
        let written = file.write_all(line.as_bytes()).and_then(|()| file.flush()).is_ok();
        if !written && done.is_none() {
            errors.fetch_add(1, Ordering::Relaxed);
        }
        // A write returned: the sink takes records again.
        stalled.store(false, Ordering::Relaxed);
        if let Some(done) = done {
            let _ = done.send(written);
        }
    }
}

/// One exchange as it went over the wire, for the record.
pub(crate) struct Sent<'a> {
    /// The TCP connection number; `None` for a Zenoh query.
    pub client: Option<u64>,
    pub peer: &'a str,
    /// The request as logged (the exchange's `shown_request`).
    pub request: &'a str,
    pub reply: &'a str,
    /// How the reply was written, and its pose format.
    pub mode: Mode,
    pub format: PoseFormat,
    /// From the end of the request to the reply.
    pub latency_ms: f64,
}
