//! The audit log: every request and its reply appended to a JSON-lines file, one `write` per
//! line on a file opened for appending, before the reply is sent, so that a lab can trace which
//! pose a robot was given and when.
//!
//! # Durability
//!
//! - A record is handed to the operating system (`write` returned) before its reply is sent:
//!   it survives the server's crash or kill. A record that cannot be written in
//!   [`WRITE_TIMEOUT`] withholds the reply's pose (`ERR AUDIT`) and is counted (`STATUS`
//!   `audit_errors=`).
//! - It reaches the disk (`fsync`, on a thread of its own so that no reply waits for the disk)
//!   within [`SYNC_INTERVAL`] (1 s) of being written, or once [`SYNC_EVERY`] (64) records are
//!   waiting, whichever comes first; and at stop, after the `stop` record, before
//!   [`crate::Server::shutdown`] returns. A power loss loses at most the last second's records.
//! - A sink that cannot be synced (a pipe, a terminal, `/dev/null`) is written without syncs; a
//!   failed sync is counted like a failed write. The dashboard's `/api/state` says how many
//!   records were written and how many of them are known to be on disk (`audit`).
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

/// What the writer thread is asked to do.
enum Job {
    /// Append a record and, when the caller waits, say whether it was written.
    Record(String, Option<oneshot::Sender<bool>>),
    /// Sync every record written so far to the disk, then say so.
    Sync(oneshot::Sender<()>),
}

/// Longest wait for one record; a sink that takes longer is stalled, and records fail at once
/// until it has caught up.
const WRITE_TIMEOUT: Duration = Duration::from_secs(1);
/// Longest time a written record waits for its `fsync`.
const SYNC_INTERVAL: Duration = Duration::from_secs(1);
/// Records written since the last `fsync` that start the next one at once.
const SYNC_EVERY: u64 = 64;

/// The log's counters, shared by its handles and threads.
#[derive(Debug, Default)]
pub(crate) struct AuditCounts {
    /// Records that could not be written or synced.
    pub errors: AtomicU64,
    /// Records written.
    pub written: AtomicU64,
    /// Records known to be on the disk (the written count at the last successful `fsync`).
    pub synced: AtomicU64,
}

/// Handle to the audit writer thread; cloning is cheap. A log without a file discards records.
#[derive(Debug, Clone)]
pub(crate) struct AuditLog {
    jobs: Option<mpsc::Sender<Job>>,
    pub counts: Arc<AuditCounts>,
    /// Set when a write timed out, cleared when the writer finishes a record.
    stalled: Arc<AtomicBool>,
}

impl AuditLog {
    pub fn disabled() -> Self {
        Self { jobs: None, counts: Arc::default(), stalled: Arc::new(AtomicBool::new(false)) }
    }

    /// Opens `path` for appending (creating it) and starts the writer and sync threads.
    pub fn open(path: &Path) -> Result<Self, std::io::Error> {
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        let sync_file = file.try_clone()?;
        let (jobs, queue) = mpsc::channel::<Job>();
        let (nudge, nudges) = mpsc::channel::<()>();
        let counts = Arc::new(AuditCounts::default());
        let stalled = Arc::new(AtomicBool::new(false));
        let (writer_counts, sync_counts, writer_stalled) = (counts.clone(), counts.clone(), stalled.clone());
        std::thread::Builder::new()
            .name("sightline-audit-sync".into())
            .spawn(move || syncer(&sync_file, &nudges, &sync_counts))?;
        std::thread::Builder::new()
            .name("sightline-audit".into())
            .spawn(move || writer(file, queue, nudge, writer_counts, writer_stalled))?;
        Ok(Self { jobs: Some(jobs), counts, stalled })
    }

    /// Waits until every record written so far is on the disk (or the sync failed, counted in
    /// `errors`); at once for a log without a file.
    pub async fn sync(&self) {
        let Some(jobs) = &self.jobs else { return };
        let (done, synced) = oneshot::channel();
        if jobs.send(Job::Sync(done)).is_ok() {
            let _ = synced.await;
        }
    }

    /// Appends `record` and waits until it is written: true when it is (or the log is
    /// disabled), false when the write failed, took over a second, or the sink is stalled
    /// (each counted in `errors`).
    pub async fn write(&self, record: &AuditRecord) -> bool {
        let Some(jobs) = &self.jobs else { return true };
        let (done, written) = oneshot::channel();
        let sent = !self.stalled.load(Ordering::Relaxed)
            && serde_json::to_string(record).ok().is_some_and(|line| jobs.send(Job::Record(line, Some(done))).is_ok());
        let ok = sent
            && match tokio::time::timeout(WRITE_TIMEOUT, written).await {
                Ok(result) => result.unwrap_or(false),
                Err(_) => {
                    self.stalled.store(true, Ordering::Relaxed);
                    false
                }
            };
        if !ok {
            self.counts.errors.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Appends `record` without waiting.
    pub fn write_later(&self, record: &AuditRecord) {
        let Some(jobs) = &self.jobs else { return };
        let sent = serde_json::to_string(record).ok().is_some_and(|line| jobs.send(Job::Record(line, None)).is_ok());
        if !sent {
            self.counts.errors.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What syncing `file` found.
enum Synced {
    Done,
    Failed,
    /// The sink cannot be synced (a pipe, a terminal, `/dev/null`).
    Unsupported,
}

/// Syncs `file` if records were written since the last sync, and counts the outcome.
fn sync_written(file: &File, counts: &AuditCounts) -> Synced {
    let written = counts.written.load(Ordering::Relaxed);
    if written <= counts.synced.load(Ordering::Relaxed) {
        return Synced::Done;
    }
    match file.sync_data() {
        Ok(()) => {
            counts.synced.fetch_max(written, Ordering::Relaxed);
            Synced::Done
        }
        Err(e) if matches!(e.kind(), std::io::ErrorKind::InvalidInput | std::io::ErrorKind::Unsupported) => {
            Synced::Unsupported
        }
        Err(_) => {
            counts.errors.fetch_add(1, Ordering::Relaxed);
            Synced::Failed
        }
    }
}

/// Syncs the written records every [`SYNC_INTERVAL`] and whenever the writer nudges, until the
/// writer ends.
fn syncer(file: &File, nudges: &mpsc::Receiver<()>, counts: &AuditCounts) {
    loop {
        if let Err(mpsc::RecvTimeoutError::Disconnected) = nudges.recv_timeout(SYNC_INTERVAL) {
            return;
        }
        if let Synced::Unsupported = sync_written(file, counts) {
            return;
        }
    }
}

fn writer(
    mut file: File,
    queue: mpsc::Receiver<Job>,
    nudge: mpsc::Sender<()>,
    counts: Arc<AuditCounts>,
    stalled: Arc<AtomicBool>,
) {
    for job in queue {
        let (mut line, done) = match job {
            Job::Record(line, done) => (line, done),
            Job::Sync(done) => {
                sync_written(&file, &counts);
                let _ = done.send(());
                continue;
            }
        };
        line.push('\n');
        // One write per record on an O_APPEND file: records never interleave.
        let written = file.write_all(line.as_bytes()).and_then(|()| file.flush()).is_ok();
        if written {
            let count = counts.written.fetch_add(1, Ordering::Relaxed) + 1;
            if count - counts.synced.load(Ordering::Relaxed) >= SYNC_EVERY {
                // The sync thread may have ended (an unsyncable sink).
                let _ = nudge.send(());
            }
        } else if done.is_none() {
            counts.errors.fetch_add(1, Ordering::Relaxed);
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

#[cfg(test)]
mod tests {
    use super::*;

    async fn write_records(log: &AuditLog, count: u64) {
        for _ in 0..count {
            assert!(log.write(&AuditRecord::now("exchange")).await, "a temporary file takes records");
        }
    }

    /// Waits (at most 5 s) until `synced` reaches `want`; the count then.
    async fn synced_reaches(counts: &AuditCounts, want: u64) -> u64 {
        for _ in 0..500 {
            if counts.synced.load(Ordering::Relaxed) >= want {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        counts.synced.load(Ordering::Relaxed)
    }

    #[tokio::test]
    async fn records_reach_the_disk_in_a_batch_in_time_and_at_stop() {
        let dir = tempfile::tempdir().expect("temp dir");
        let log = AuditLog::open(&dir.path().join("audit.jsonl")).expect("opens");
        // A full batch is synced without waiting for the interval.
        write_records(&log, SYNC_EVERY).await;
        assert_eq!(synced_reaches(&log.counts, SYNC_EVERY).await, SYNC_EVERY);
        // A lone record is synced by the interval.
        write_records(&log, 1).await;
        assert_eq!(synced_reaches(&log.counts, SYNC_EVERY + 1).await, SYNC_EVERY + 1);
        // An explicit sync (the one at stop) covers every record before it.
        write_records(&log, 3).await;
        log.sync().await;
        let counts = &log.counts;
        assert_eq!(counts.synced.load(Ordering::Relaxed), SYNC_EVERY + 4);
        assert_eq!(
            (counts.written.load(Ordering::Relaxed), counts.errors.load(Ordering::Relaxed)),
            (SYNC_EVERY + 4, 0)
        );
    }

    #[cfg(target_os = "linux")]
    #[tokio::test]
    async fn a_sink_that_cannot_sync_is_written_without_errors() {
        let log = AuditLog::open(Path::new("/dev/null")).expect("opens");
        write_records(&log, 2).await;
        log.sync().await;
        let counts = &log.counts;
        assert_eq!((counts.written.load(Ordering::Relaxed), counts.errors.load(Ordering::Relaxed)), (2, 0));
    }
}
