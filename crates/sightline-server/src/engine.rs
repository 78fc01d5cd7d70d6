//! The newest frames (as many as the application's window wants), the locator behind a bounded
//! blocking pool with the cell's state, the per-(frame, query) report cache, and the background
//! locate of every new frame: each frame is located once, for every target, as soon as it
//! arrives, and requests are answered from the newest completed report, so clients on a live
//! source do not wait for a locate (`NEXT` still waits for the next one).
//!
//! A stateless application's locates run concurrently on the pool; a stateful one's take the
//! cell's state one at a time.

use crate::protocol::ErrorCode;
use sightline_contract::{CellState, FrameWindow, Locator, Report, Roles, TargetQuery, TargetReport, TaskError};
use sightline_scene::{Frame, FrameSource, SourcePoll};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
#[cfg(feature = "zenoh")]
use tokio::sync::broadcast;
use tokio::sync::{OnceCell, Semaphore, watch};

/// Most (frame, query) reports cached; further ones are computed without caching.
const MAX_CACHED_QUERIES: usize = 256;
/// Reports queued for a slow subscriber (the Zenoh publisher) before it skips some.
#[cfg(feature = "zenoh")]
const REPORT_QUEUE: usize = 64;

/// A frame as received from the source, with the frames before it that the application's
/// window holds. `generation` counts frames received (from 1), so a looping replay's frames
/// stay distinct in the cache although their indices repeat.
#[derive(Debug)]
pub(crate) struct FrameEntry {
    pub generation: u64,
    pub frame: Arc<Frame>,
    /// The window ending with `frame`, oldest first.
    pub window: Vec<Arc<Frame>>,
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

/// A report as it was made; `serial` increases with every locator run.
#[derive(Debug)]
pub(crate) struct LatestReport {
    pub serial: u64,
    pub entry: Arc<FrameEntry>,
    pub computed: Arc<Computed>,
}

/// The background locate of every target on one frame.
struct Prefetched {
    entry: Arc<FrameEntry>,
    result: LocateResult,
}

/// Reports by (frame generation, query). Entries of frames older than the newest completed
/// background locate are dropped: no request is answered from those frames any more.
#[derive(Default)]
struct Cache {
    floor: u64,
    entries: HashMap<(u64, String), Arc<OnceCell<LocateResult>>>,
}

/// Source health, for `STATUS`, the dashboard and the freshness check of every answer.
#[derive(Debug, Default)]
pub(crate) struct SourceHealth {
    pub frames: AtomicU64,
    pub last_error: Mutex<Option<String>>,
    /// The source will give no more frames (a snapshot, a replay played once).
    pub finished: AtomicBool,
}

pub(crate) struct Engine {
    locator: Arc<dyn Locator>,
    /// The cell's state, for a stateful application.
    state: Option<Arc<Mutex<CellState>>>,
    frames: watch::Receiver<Option<Arc<FrameEntry>>>,
    cache: Mutex<Cache>,
    completed: Mutex<Option<Arc<Prefetched>>>,
    permits: Arc<Semaphore>,
    wait_timeout: Duration,
    /// Oldest frame an answer may come from while the source is live.
    max_frame_age: Duration,
    pub locates: AtomicU64,
    pub health: Arc<SourceHealth>,
    serial: AtomicU64,
    /// The newest report, for the dashboard.
    latest: watch::Sender<Option<Arc<LatestReport>>>,
    /// Every report, for the Zenoh publisher.
    #[cfg(feature = "zenoh")]
    reports: broadcast::Sender<Arc<LatestReport>>,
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
        (wait_timeout, max_frame_age): (Duration, Duration),
    ) -> Self {
        let state = locator.new_state();
        let state = (!state.is_stateless()).then(|| Arc::new(Mutex::new(state)));
        Self {
            locator,
            state,
            frames,
            cache: Mutex::new(Cache::default()),
            completed: Mutex::new(None),
            permits: Arc::new(Semaphore::new(workers.max(1))),
            wait_timeout,
            max_frame_age,
            locates: AtomicU64::new(0),
            health,
            serial: AtomicU64::new(0),
            latest: watch::Sender::new(None),
            #[cfg(feature = "zenoh")]
            reports: broadcast::channel(REPORT_QUEUE).0,
        }
    }

    pub fn task_name(&self) -> &str {
        self.locator.name()
    }

    /// The kinds `GRASP` and `PLACE` stand for.
    pub fn roles(&self) -> Roles {
        self.locator.roles()
    }

    pub fn latest_frame(&self) -> Option<Arc<FrameEntry>> {
        self.frames.borrow().clone()
    }

    /// The newest report (for the dashboard).
    pub fn subscribe_latest(&self) -> watch::Receiver<Option<Arc<LatestReport>>> {
        self.latest.subscribe()
    }

    /// Every report from now on (for the Zenoh publisher).
    #[cfg(feature = "zenoh")]
    pub fn subscribe_reports(&self) -> broadcast::Receiver<Arc<LatestReport>> {
        self.reports.subscribe()
    }

    /// Refuses an answer from `entry` that the robot must not act on: while the source is failing
    /// (`SOURCE_FAILED`, with its error), or from a frame older than the maximum age while the
    /// source is live (`STALE_FRAME`). A finished source's last frame is answered at any age.
    fn check_fresh(&self, entry: &FrameEntry) -> Result<(), Failure> {
        self.refusal(Some(entry)).map_or(Ok(()), Err)
    }

    /// Why a pose asked for now would be refused, if it would (the dashboard's warning): the
    /// check of [`Self::check_fresh`] on the frame answers come from (the newest completed
    /// report's, else the newest frame), and a failing source before any frame.
    pub fn staleness(&self) -> Option<Failure> {
        let entry = self.completed().map(|done| done.entry.clone()).or_else(|| self.latest_frame());
        self.refusal(entry.as_deref())
    }

    fn refusal(&self, entry: Option<&FrameEntry>) -> Option<Failure> {
        let failing = self.health.last_error.lock().unwrap_or_else(PoisonError::into_inner).clone();
        if let Some(cause) = failing {
            let newest = match entry {
                Some(entry) => format!(
                    "its newest good frame {} is {} ms old",
                    entry.frame.index,
                    entry.received.elapsed().as_millis()
                ),
                None => "it has given no frame yet".to_string(),
            };
            return Some((ErrorCode::SourceFailed, format!("the frame source is failing: {cause}; {newest}")));
        }
        let entry = entry?;
        let age = entry.received.elapsed();
        (age > self.max_frame_age && !self.health.finished.load(Ordering::Relaxed)).then(|| {
            (
                ErrorCode::StaleFrame,
                format!(
                    "frame {} is {} ms old (at most {} ms): the source has given no newer frame",
                    entry.frame.index,
                    age.as_millis(),
                    self.max_frame_age.as_millis()
                ),
            )
        })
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

    fn completed(&self) -> Option<Arc<Prefetched>> {
        self.completed.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Locates `query`: without `next` from the newest completed report of every target (or,
    /// before the first one, the one being made); with `next` from the report of the first
    /// frame newer than the newest at call time. A query that report does not answer (an
    /// unknown kind or id, a failed locate) gets its own locate on the same frame, whose error
    /// is the application's own.
    pub async fn locate(&self, query: TargetQuery, next: bool) -> Result<Answer, Failure> {
        let (entry, (all, ran)) = match self.completed().filter(|_| !next) {
            Some(done) => (done.entry.clone(), (done.result.clone(), false)),
            None => {
                let entry = self.frame(next).await?;
                let all = self.cached(&entry, &TargetQuery::All).await;
                (entry, all)
            }
        };
        self.check_fresh(&entry)?;
        let covered = all.as_ref().ok().and_then(|c| covered(&c.report, &query).map(|t| (c.clone(), t)));
        if let Some((computed, targets)) = covered {
            return Ok(Answer { entry, computed, targets, cached: !ran });
        }
        if query == TargetQuery::All {
            // `all` is the error of this very query.
            return Err(all.err().unwrap_or((ErrorCode::Internal, "report vanished".to_string())));
        }
        let (result, ran) = self.cached(&entry, &query).await;
        let computed = result?;
        let targets = select_targets(&computed.report, &query)?;
        Ok(Answer { entry, computed, targets, cached: !ran })
    }

    /// The shared cell of (frame, query), or a private one for a frame no longer cached or a
    /// full cache.
    fn cell(&self, generation: u64, query: &TargetQuery) -> Arc<OnceCell<LocateResult>> {
        let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
        let key = (generation, query_key(query));
        if generation < cache.floor {
            return Arc::new(OnceCell::new());
        }
        if let Some(cell) = cache.entries.get(&key) {
            return cell.clone();
        }
        if cache.entries.len() >= MAX_CACHED_QUERIES {
            return Arc::new(OnceCell::new());
        }
        cache.entries.entry(key).or_default().clone()
    }

    /// The report of `query` on `entry` through the cache, and whether this call ran it.
    async fn cached(&self, entry: &Arc<FrameEntry>, query: &TargetQuery) -> (LocateResult, bool) {
        let cell = self.cell(entry.generation, query);
        let mut ran = false;
        let result = cell
            .get_or_init(|| {
                ran = true;
                self.compute(entry.clone(), query.clone())
            })
            .await
            .clone();
        (result, ran)
    }

    /// Locates every target of each new frame as soon as it arrives (frames that come while a
    /// locate runs are skipped but the newest) and keeps the newest completed report, until
    /// `shutdown` turns true.
    pub async fn prefetch(&self, mut shutdown: watch::Receiver<bool>) {
        let mut frames = self.frames.clone();
        let mut done = 0u64;
        loop {
            let newer = tokio::select! {
                _ = shutdown.wait_for(|&stop| stop) => return,
                newer = frames.wait_for(|f| f.as_ref().is_some_and(|e| e.generation > done)) => {
                    newer.map(|f| f.clone())
                }
            };
            let Ok(Some(entry)) = newer else { return };
            done = entry.generation;
            let result = tokio::select! {
                _ = shutdown.wait_for(|&stop| stop) => return,
                (result, _) = self.cached(&entry, &TargetQuery::All) => result,
            };
            {
                let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
                cache.floor = entry.generation;
                cache.entries.retain(|(generation, _), _| *generation >= entry.generation);
            }
            *self.completed.lock().unwrap_or_else(PoisonError::into_inner) =
                Some(Arc::new(Prefetched { entry, result }));
        }
    }

    async fn compute(&self, entry: Arc<FrameEntry>, query: TargetQuery) -> LocateResult {
        let permit = self
            .permits
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| (ErrorCode::Internal, "locator pool closed".to_string()))?;
        let locator = self.locator.clone();
        let state = self.state.clone();
        let job_entry = entry.clone();
        // The permit moves into the job so that the pool bound holds even when the request
        // that started it is dropped (its client vanished).
        let job = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            let started = Instant::now();
            let result =
                FrameWindow::new(job_entry.window.iter().map(|f| &**f).collect()).and_then(|window| match state {
                    Some(state) => {
                        let mut state = state.lock().unwrap_or_else(PoisonError::into_inner);
                        locator.locate(&window, &mut state, &query)
                    }
                    None => locator.locate(&window, &mut CellState::stateless(), &query),
                });
            (result, started.elapsed())
        });
        let (result, took) = job.await.map_err(|e| {
            let what = if e.is_panic() { "panicked" } else { "was cancelled" };
            (ErrorCode::Internal, format!("the {} application {what} on frame {}", self.task_name(), entry.frame.index))
        })?;
        self.locates.fetch_add(1, Ordering::Relaxed);
        let computed = Arc::new(Computed { report: result.map_err(|e| task_failure(&e))?, recognition_ms: ms(took) });
        let serial = self.serial.fetch_add(1, Ordering::Relaxed) + 1;
        let made = Arc::new(LatestReport { serial, entry, computed: computed.clone() });
        self.latest.send_if_modified(|latest| {
            // Reports of an older frame finishing late do not replace a newer one.
            let newer = latest.as_ref().is_none_or(|l| l.entry.generation <= made.entry.generation);
            if newer {
                *latest = Some(made.clone());
            }
            newer
        });
        // No subscriber is fine.
        #[cfg(feature = "zenoh")]
        let _ = self.reports.send(made);
        Ok(computed)
    }
}

/// The targets of `report` that answer `query`, if it has them.
fn covered(report: &Report, query: &TargetQuery) -> Option<Vec<TargetReport>> {
    match query {
        TargetQuery::All => Some(report.targets.clone()),
        TargetQuery::Kind(kind) => {
            let targets: Vec<TargetReport> = report.targets.iter().filter(|t| &t.kind == kind).cloned().collect();
            (!targets.is_empty()).then_some(targets)
        }
        TargetQuery::One { kind, id } => report.target(kind, *id).map(|t| vec![t.clone()]),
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

/// Polls `source` every period on a blocking thread and publishes each new frame with the
/// `window` frames that end with it, until `shutdown` turns true. A finished source keeps its
/// last frame.
pub(crate) async fn drive_source(
    mut source: Box<dyn FrameSource>,
    window: usize,
    frames: watch::Sender<Option<Arc<FrameEntry>>>,
    health: Arc<SourceHealth>,
    mut shutdown: watch::Receiver<bool>,
) {
    let period = source.period();
    let mut generation = 0u64;
    let mut latest: VecDeque<Arc<Frame>> = VecDeque::with_capacity(window.max(1));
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
                let frame = Arc::new(*frame);
                if latest.len() >= window.max(1) {
                    latest.pop_front();
                }
                latest.push_back(frame.clone());
                let window = latest.iter().cloned().collect();
                frames.send_replace(Some(Arc::new(FrameEntry { generation, frame, window, received: Instant::now() })));
                health.frames.fetch_add(1, Ordering::Relaxed);
                set_error(None);
            }
            Ok(SourcePoll::Pending) => {}
            Ok(SourcePoll::Finished) => {
                health.finished.store(true, Ordering::Relaxed);
                break;
            }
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
