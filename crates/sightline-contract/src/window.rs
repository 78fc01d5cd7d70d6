//! Frame windows: the consecutive frames one answer reads, oldest first, newest last.

use crate::TaskError;
use sightline_scene::Frame;

/// How many consecutive frames an application reads per answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowSpec {
    /// Frames one answer needs (the sheet's temporal median: 3).
    pub frames: usize,
    /// Most frames it can use (the sheet's second look: 30); at least `frames`. A caller that
    /// keeps a window of the latest frames keeps this many.
    pub most: usize,
}

impl WindowSpec {
    /// One frame per answer.
    pub const SINGLE: Self = Self { frames: 1, most: 1 };

    /// `frames` per answer, up to `most` when there are; both at least 1.
    pub fn new(frames: usize, most: usize) -> Self {
        let frames = frames.max(1);
        Self { frames, most: most.max(frames) }
    }
}

/// Consecutive frames of one source, oldest first; never empty.
#[derive(Debug, Clone)]
pub struct FrameWindow<'a> {
    frames: Vec<&'a Frame>,
}

impl<'a> FrameWindow<'a> {
    /// A window of `frames`, oldest first; an error when there are none.
    pub fn new(frames: Vec<&'a Frame>) -> Result<Self, TaskError> {
        if frames.is_empty() {
            return Err(TaskError::BadInput { source_name: "frame window".into(), message: "no frames".into() });
        }
        Ok(Self { frames })
    }

    /// A window of consecutive `frames` held in a slice, oldest first; an error when empty.
    pub fn from_slice(frames: &'a [Frame]) -> Result<Self, TaskError> {
        Self::new(frames.iter().collect())
    }

    /// A window of one frame.
    pub fn single(frame: &'a Frame) -> Self {
        Self { frames: vec![frame] }
    }

    /// The frame answered for: the newest.
    pub fn newest(&self) -> &'a Frame {
        self.frames[self.frames.len() - 1]
    }

    /// Every frame, oldest first.
    pub fn frames(&self) -> &[&'a Frame] {
        &self.frames
    }

    /// How many frames the window holds (at least 1).
    pub fn count(&self) -> usize {
        self.frames.len()
    }

    /// The newest `n` frames (all of them when fewer; at least the newest).
    pub fn latest(&self, n: usize) -> FrameWindow<'a> {
        let n = n.clamp(1, self.frames.len());
        Self { frames: self.frames[self.frames.len() - n..].to_vec() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_geometry::PinholeCamera;
    use sightline_scene::CameraRig;

    fn frame(index: usize) -> Frame {
        Frame {
            index,
            timestamp_s: index as f64,
            color: image::RgbImage::new(2, 2),
            depth: None,
            rig: CameraRig::color_only(PinholeCamera::new(2, 2, 1.0, 1.0, 0.5, 0.5)),
            base_from_camera: Default::default(),
        }
    }

    #[test]
    fn a_window_is_never_empty_and_its_newest_frame_is_the_last() {
        assert!(FrameWindow::new(Vec::new()).is_err());
        let frames: Vec<Frame> = (0..5).map(frame).collect();
        let window = FrameWindow::new(frames.iter().collect()).expect("window");
        assert_eq!(window.newest().index, 4);
        assert_eq!(window.count(), 5);
        let latest = window.latest(3);
        assert_eq!(latest.frames().iter().map(|f| f.index).collect::<Vec<_>>(), [2, 3, 4]);
        assert_eq!(window.latest(0).count(), 1);
        assert_eq!(window.latest(9).count(), 5);
    }

    #[test]
    fn a_spec_wants_at_least_one_frame_and_uses_at_least_what_it_wants() {
        assert_eq!(WindowSpec::new(0, 0), WindowSpec::SINGLE);
        assert_eq!(WindowSpec::new(3, 2), WindowSpec { frames: 3, most: 3 });
        assert_eq!(WindowSpec::new(3, 30).most, 30);
    }
}
