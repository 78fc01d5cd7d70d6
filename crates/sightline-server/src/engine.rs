//! The newest frame, the locator behind a bounded blocking pool, and the per-(frame, query)
//! report cache: 64 clients asking the same thing on the same frame cost one locate.

use crate::protocol::ErrorCode;
use crate::source::{FrameSource, SourcePoll};
use sightline_scene::Frame;
use sightline_tasks::{Locator, Report, TargetQuery, TargetReport, TaskError};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
use tokio::sync::{OnceCell, Semaphore, watch};

/// Most distinct queries cached per frame; further ones are computed without caching.
const MAX_CACHED_QUERIES: usize = 256;

/// A frame as received from the source. `generation` counts frames received (from 1), so a
/// looping replay's frames stay distinct in the cache although their indices repeat.
#[derive(Debug)]
pub(crate) struct FrameEntry {
    pub generation: u64,
    pub frame: Frame,
    pub received: Instant,
}

/// One locator run.
#[derive(Debug)]
pub(crate) struct Computed {
    pub report: Report,
    pub recognition_ms: f64,
}

/// A failure answered to the client as `ERR CODE message`.
pub(crate) type Failure = (ErrorCode, String);

type LocateResult = Result<Arc<Computed>, Failure>;

/// What a locate request gets.
#[derive(Debug)]
pub(crate) struct Answer {
    pub entry: Arc<FrameEntry>,
    pub computed: Arc<Computed>,
    pub targets: Vec<TargetReport>,
    pub cached: bool,
}

/// The newest report, for the dashboard; `serial` increases with every locator run.
#[derive(Debug)]
pub(crate) struct LatestReport {
    pub serial: u64,
    pub entry: Arc<FrameEntry>,
    pub computed: Arc<Computed>,
}

#[derive(Default)]
struct Cache {
    generation: u64,
    entries: HashMap<String, Arc<OnceCell<LocateResult>>>,
}

/// Source health, for `STATUS` and the dashboard.
#[derive(Debug, Default)]
pub(crate) struct SourceHealth {
    pub frames: AtomicU64,
    pub last_error: Mutex<Option<String>>,
}

pub(crate) struct Engine {
    locator: Arc<dyn Locator>,
    frames: watch::Receiver<Option<Arc<FrameEntry>>>,
    cache: Mutex<Cache>,
    permits: Arc<Semaphore>,
    wait_timeout: Duration,
    pub locates: AtomicU64,
    pub health: Arc<SourceHealth>,
    reports: watch::Sender<Option<Arc<LatestReport>>>,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

fn query_key(query: &TargetQuery) -> String {
    match query {
        TargetQuery::All => "all".to_string(),
        TargetQuery::Kind(kind) => kind.clone(),
        TargetQuery::One { kind, id } => format!("{kind}:{id}"),
    }
}

fn task_failure(error: &TaskError) -> Failure {
    let code = match error {
        TaskError::UnknownKind { .. } | TaskError::UnknownId { .. } => ErrorCode::UnknownTarget,
        TaskError::BadFrame { .. } => ErrorCode::BadFrame,
        _ => ErrorCode::LocateFailed,
    };
    (code, error.to_string())
}

impl Engine {
    pub fn new(
        locator: Arc<dyn Locator>,
        frames: watch::Receiver<Option<Arc<FrameEntry>>>,
        health: Arc<SourceHealth>,
        workers: usize,
        wait_timeout: Duration,
    ) -> Self {
        Self {
            locator,
            frames,
            cache: Mutex::new(Cache::default()),
            permits: Arc::new(Semaphore::new(workers.max(1))),
            wait_timeout,
            locates: AtomicU64::new(0),
            health,
            reports: watch::Sender::new(None),
        }
    }

    pub fn task_name(&self) -> &str {
        self.locator.name()
    }

    pub fn latest_frame(&self) -> Option<Arc<FrameEntry>> {
        self.frames.borrow().clone()
    }

    pub fn subscribe_reports(&self) -> watch::Receiver<Option<Arc<LatestReport>>> {
        self.reports.subscribe()
    }

    /// The newest frame, or with `next` the first one newer than the newest at call time.
    async fn frame(&self, next: bool) -> Result<Arc<FrameEntry>, Failure> {
        let mut frames = self.frames.clone();
        let current = frames.borrow_and_update().clone();
        if !next {
            return current.ok_or((ErrorCode::NoFrame, "the source has produced no frame yet".to_string()));
        }
        let after = current.map_or(0, |e| e.generation);
        let wait = frames.wait_for(|f| f.as_ref().is_some_and(|e| e.generation > after));
        match tokio::time::timeout(self.wait_timeout, wait).await {
            Ok(Ok(entry)) => entry.clone().ok_or((ErrorCode::Internal, "frame vanished".to_string())),
            Ok(Err(_)) => Err((ErrorCode::NoFrame, "the source has stopped".to_string())),
            Err(_) => Err((ErrorCode::Timeout, format!("no new frame within {} ms", self.wait_timeout.as_millis()))),
        }
    }

    /// Locates `query` on the newest (or next) frame, through the cache.
    pub async fn locate(&self, query: TargetQuery, next: bool) -> Result<Answer, Failure> {
        let entry = self.frame(next).await?;
        let cell = {
            let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
            if entry.generation > cache.generation {
                cache.generation = entry.generation;
                cache.entries.clear();
            }
            let key = query_key(&query);
            match cache.entries.get(&key) {
                Some(cell) if entry.generation == cache.generation => cell.clone(),
                _ if entry.generation == cache.generation && cache.entries.len() < MAX_CACHED_QUERIES => {
                    cache.entries.entry(key).or_default().clone()
                }
                // An older frame than the cache's, or a full cache: not shared.
                _ => Arc::new(OnceCell::new()),
            }
        };
        let mut ran = false;
        let result = cell
            .get_or_init(|| {
                ran = true;
                self.compute(entry.clone(), query.clone())
            })
            .await
            .clone();
        let computed = result?;
        let targets = select_targets(&computed.report, &query)?;
        Ok(Answer { entry, computed, targets, cached: !ran })
    }

    async fn compute(&self, entry: Arc<FrameEntry>, query: TargetQuery) -> LocateResult {
        let permit = self
            .permits
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| (ErrorCode::Internal, "locator pool closed".to_string()))?;
        let locator = self.locator.clone();
        let job_entry = entry.clone();
        // The permit moves into the job so that the pool bound holds even when the request
        // that started it is dropped (its client vanished).
        let job = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            let started = Instant::now();
            let result = locator.locate(&job_entry.frame, &query);
            (result, started.elapsed())
        });
        let (result, took) = job.await.map_err(|e| {
            let what = if e.is_panic() { "panicked" } else { "was cancelled" };
            (ErrorCode::Internal, format!("the {} application {what} on frame {}", self.task_name(), entry.frame.index))
        })?;
        self.locates.fetch_add(1, Ordering::Relaxed);
        let computed = Arc::new(Computed { report: result.map_err(|e| task_failure(&e))?, recognition_ms: ms(took) });
        let computed_for_dashboard = computed.clone();
        self.reports.send_modify(|latest| {
            let serial = latest.as_ref().map_or(1, |l| l.serial + 1);
            *latest = Some(Arc::new(LatestReport { serial, entry, computed: computed_for_dashboard }));
        });
        Ok(computed)
    }
}

fn select_targets(report: &Report, query: &TargetQuery) -> Result<Vec<TargetReport>, Failure> {
    match query {
        TargetQuery::All => Ok(report.targets.clone()),
        TargetQuery::Kind(kind) => Ok(report.targets.iter().filter(|t| &t.kind == kind).cloned().collect()),
        TargetQuery::One { kind, id } => report.target(kind, *id).map(|t| vec![t.clone()]).ok_or_else(|| {
            (ErrorCode::Internal, format!("the {} application's report has no {kind} {id}", report.task))
        }),
    }
}

/// Polls `source` every period on a blocking thread and publishes each new frame, until
/// `shutdown` turns true. A finished source keeps its last frame.
pub(crate) async fn drive_source(
    mut source: Box<dyn FrameSource>,
    frames: watch::Sender<Option<Arc<FrameEntry>>>,
    health: Arc<SourceHealth>,
    mut shutdown: watch::Receiver<bool>,
) {
    let period = source.period();
    let mut generation = 0u64;
    let set_error = |error: Option<String>| *health.last_error.lock().unwrap_or_else(PoisonError::into_inner) = error;
    loop {
        let started = Instant::now();
        let polled = tokio::task::spawn_blocking(move || {
            let result = source.poll_frame();
            (source, result)
        })
        .await;
        let Ok((back, result)) = polled else {
            set_error(Some("the frame source panicked; no new frames".to_string()));
            break;
        };
        source = back;
        match result {
            Ok(SourcePoll::Frame(frame)) => {
                generation += 1;
                frames.send_replace(Some(Arc::new(FrameEntry { generation, frame: *frame, received: Instant::now() })));
                health.frames.fetch_add(1, Ordering::Relaxed);
                set_error(None);
            }
            Ok(SourcePoll::Pending) => {}
            Ok(SourcePoll::Finished) => break,
            Err(e) => set_error(Some(e.to_string())),
        }
        let pause = period.saturating_sub(started.elapsed()).max(Duration::from_millis(1));
        tokio::select! {
            _ = tokio::time::sleep(pause) => {}
            _ = shutdown.wait_for(|&stop| stop) => return,
        }
    }
    // Keep the sender (and so the last frame) until shutdown.
    let _ = shutdown.wait_for(|&stop| stop).await;
    drop(frames);
}
