//! Frame sources: where a live application's frames come from, polled in order. The service
//! polls its source every [`FrameSource::period`] on a blocking thread and keeps the newest
//! frames (as many as its application's window wants); a camera driver implements the trait too.
//!
//! - [`SceneReplay`]: a recording (scene folder or TUM sequence) played back, looping or once.
//! - [`DirectoryWatch`]: a scene folder another program is writing; polled for new frames.
//! - [`StillFrame`]: one frame, once.
//! - [`FnSource`]: any closure `frame number → Frame` at a fixed period; sightline-sim's
//!   simulated cells live are one.

use crate::{Frame, Recording, Scene};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What one poll of a source gave.
#[derive(Debug)]
pub enum SourcePoll {
    /// A new frame.
    Frame(Box<Frame>),
    /// Nothing new yet.
    Pending,
    /// The source will never give another frame (a replay played once); the last one stays.
    Finished,
}

/// A source failure; the server reports it in `STATUS` and on the dashboard and polls again.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{source_name}: {message}")]
pub struct SourceError {
    /// The source (folder, generator name).
    pub source_name: String,
    /// What went wrong.
    pub message: String,
}

/// A producer of frames, polled by the server on a blocking thread.
pub trait FrameSource: Send {
    /// One line saying what this is (`replay of DIR (12 frames, looping)`).
    fn describe(&self) -> String;
    /// How long to wait between polls.
    fn period(&self) -> Duration;
    /// Returns the next frame if there is one now. May block for up to about one period
    /// (loading and decoding images).
    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError>;
}

/// A recording played back at a fixed period.
#[derive(Debug)]
pub struct SceneReplay {
    scene: Recording,
    next: usize,
    looping: bool,
    period: Duration,
}

impl SceneReplay {
    /// Opens `dir` ([`Recording::open`], a TUM sequence with its intrinsics found as there);
    /// frames follow each other every `period`, from the first again after the last when
    /// `looping`.
    pub fn open(dir: impl AsRef<Path>, looping: bool, period: Duration) -> Result<Self, SourceError> {
        let dir = dir.as_ref();
        let scene = Recording::open(dir, None)
            .map_err(|e| SourceError { source_name: dir.display().to_string(), message: e.to_string() })?;
        Ok(Self::new(scene, looping, period))
    }

    /// Plays back an opened recording.
    pub fn new(scene: Recording, looping: bool, period: Duration) -> Self {
        Self { scene, next: 0, looping, period }
    }
}

impl FrameSource for SceneReplay {
    fn describe(&self) -> String {
        let mode = if self.looping { "looping" } else { "once" };
        format!("replay of {} ({} frames, {mode})", self.scene.dir().display(), self.scene.len())
    }

    fn period(&self) -> Duration {
        self.period
    }

    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        if self.next >= self.scene.len() {
            if !self.looping || self.scene.is_empty() {
                return Ok(SourcePoll::Finished);
            }
            self.next = 0;
        }
        let index = self.next;
        self.next += 1;
        let frame = self
            .scene
            .frame(index)
            .map_err(|e| SourceError { source_name: self.scene.dir().display().to_string(), message: e.to_string() })?;
        Ok(SourcePoll::Frame(Box::new(frame)))
    }
}

/// A scene folder that another program (a camera driver, the simulator) writes to. Every
/// `interval` the watch re-reads `scene_camera.json` and, when it lists a frame id higher than
/// the last one served, loads the newest such frame (frames in between are skipped: the server
/// answers from the newest). Writers should write a frame's images first and then replace
/// `scene_camera.json` atomically (write a temporary file, rename it).
#[derive(Debug)]
pub struct DirectoryWatch {
    dir: PathBuf,
    interval: Duration,
    last_id: Option<u32>,
}

impl DirectoryWatch {
    /// Default polling interval.
    pub const DEFAULT_INTERVAL: Duration = Duration::from_millis(200);

    /// Watches `dir` (which need not hold a scene yet), polling every `interval`.
    pub fn new(dir: impl Into<PathBuf>, interval: Duration) -> Self {
        Self { dir: dir.into(), interval, last_id: None }
    }
}

impl FrameSource for DirectoryWatch {
    fn describe(&self) -> String {
        format!("watch of {} (every {} ms)", self.dir.display(), self.interval.as_millis())
    }

    fn period(&self) -> Duration {
        self.interval
    }

    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        if !self.dir.join("scene_camera.json").is_file() {
            return Ok(SourcePoll::Pending);
        }
        let error =
            |e: crate::SceneError| SourceError { source_name: self.dir.display().to_string(), message: e.to_string() };
        let scene = Scene::open(&self.dir).map_err(error)?;
        let Some((index, &id)) = scene.frame_ids().iter().enumerate().next_back() else {
            return Ok(SourcePoll::Pending);
        };
        if self.last_id.is_some_and(|last| id <= last) {
            return Ok(SourcePoll::Pending);
        }
        let frame = scene.frame(index).map_err(error)?;
        self.last_id = Some(id);
        Ok(SourcePoll::Frame(Box::new(Frame { index: id as usize, ..frame })))
    }
}

/// One frame given once, then no more (a snapshot served as it is; a replay played once
/// keeps it as the newest frame).
#[derive(Debug)]
pub struct StillFrame(Option<Frame>);

impl StillFrame {
    /// A source that gives `frame` on its first poll and is finished after it.
    pub fn new(frame: Frame) -> Self {
        Self(Some(frame))
    }
}

impl FrameSource for StillFrame {
    fn describe(&self) -> String {
        "one still frame".into()
    }

    fn period(&self) -> Duration {
        Duration::from_millis(5)
    }

    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        Ok(self.0.take().map_or(SourcePoll::Finished, |f| SourcePoll::Frame(Box::new(f))))
    }
}

/// The closure behind an [`FnSource`].
pub type FrameFn = Box<dyn FnMut(usize) -> Result<Frame, String> + Send>;

/// Frames made by a closure, one every `period`: frame number 0, 1, 2… (sightline-sim's cells
/// live: `FnSource::new("sim labware", period, move |i| render_cell(…, i, …))`).
pub struct FnSource {
    name: String,
    period: Duration,
    next: usize,
    make: FrameFn,
}

impl FnSource {
    /// A source named `name` calling `make(n)` for frame `n`, every `period`.
    pub fn new(
        name: impl Into<String>,
        period: Duration,
        make: impl FnMut(usize) -> Result<Frame, String> + Send + 'static,
    ) -> Self {
        Self { name: name.into(), period, next: 0, make: Box::new(make) }
    }
}

impl std::fmt::Debug for FnSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnSource")
            .field("name", &self.name)
            .field("period", &self.period)
            .field("next", &self.next)
            .finish()
    }
}

impl FrameSource for FnSource {
    fn describe(&self) -> String {
        format!("{} (every {} ms)", self.name, self.period.as_millis())
    }

    fn period(&self) -> Duration {
        self.period
    }

    fn poll_frame(&mut self) -> Result<SourcePoll, SourceError> {
        let n = self.next;
        self.next += 1;
        (self.make)(n)
            .map(|frame| SourcePoll::Frame(Box::new(frame)))
            .map_err(|message| SourceError { source_name: self.name.clone(), message })
    }
}
