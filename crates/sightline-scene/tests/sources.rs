//! Frame sources over real scene folders: replay (looping and once) and a watched folder.

mod support;

use sightline_geometry::DepthEncoding;
use sightline_geometry::depth::DepthRange;
use sightline_scene::{DirectoryWatch, FnSource, FrameSource, SceneReplay, SceneWriter, SourcePoll};
use std::path::Path;
use std::time::Duration;
use support::tiny_frame;

fn write_scene(dir: &Path, frames: std::ops::Range<usize>) {
    let mut writer = SceneWriter::create(dir).expect("scene folder");
    for i in frames {
        writer
            .write_frame(&tiny_frame(i, i % 2 == 0), &[], DepthEncoding::MILLIMETRES, DepthRange::ANY)
            .expect("frame");
    }
    writer.finish().expect("scene files");
}

fn indices(source: &mut dyn FrameSource, polls: usize) -> Vec<Option<usize>> {
    (0..polls)
        .map(|_| match source.poll_frame().expect("poll") {
            SourcePoll::Frame(frame) => Some(frame.index),
            SourcePoll::Pending | SourcePoll::Finished => None,
        })
        .collect()
}

#[test]
fn replay_loops_or_plays_once() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_scene(dir.path(), 0..3);
    let mut looping = SceneReplay::open(dir.path(), true, Duration::from_millis(10)).expect("scene");
    assert_eq!(indices(&mut looping, 7), [Some(0), Some(1), Some(2), Some(0), Some(1), Some(2), Some(0)]);
    assert!(looping.describe().contains("3 frames, looping"));
    let mut once = SceneReplay::open(dir.path(), false, Duration::from_millis(10)).expect("scene");
    assert_eq!(indices(&mut once, 4), [Some(0), Some(1), Some(2), None]);
    assert!(matches!(once.poll_frame(), Ok(SourcePoll::Finished)));
    // Depth survives the round trip where the frame had it.
    let mut replay = SceneReplay::open(dir.path(), false, Duration::ZERO).expect("scene");
    let depths: Vec<bool> = (0..3)
        .map(|_| match replay.poll_frame() {
            Ok(SourcePoll::Frame(frame)) => frame.depth.is_some(),
            other => panic!("expected a frame, got {other:?}"),
        })
        .collect();
    assert_eq!(depths, [true, false, true]);
    assert!(SceneReplay::open(dir.path().join("missing"), true, Duration::ZERO).is_err());
}

#[test]
fn a_watched_folder_serves_its_newest_frame() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = dir.path().join("live");
    let mut watch = DirectoryWatch::new(&scene, DirectoryWatch::DEFAULT_INTERVAL);
    assert_eq!(indices(&mut watch, 2), [None, None], "nothing there yet");
    write_scene(&scene, 0..2);
    assert_eq!(indices(&mut watch, 2), [Some(1), None], "the newest frame, once");
    write_scene(&scene, 0..5);
    assert_eq!(indices(&mut watch, 2), [Some(4), None], "frames in between are skipped");
    std::fs::write(scene.join("scene_camera.json"), "{ half written").expect("write");
    assert!(watch.poll_frame().is_err(), "a broken file is reported");
    write_scene(&scene, 0..6);
    assert_eq!(indices(&mut watch, 1), [Some(5)], "and the watch recovers");
}

#[test]
fn a_closure_source_numbers_its_frames() {
    let mut source = FnSource::new("gen", Duration::from_millis(40), |i| {
        if i == 2 { Err("sensor hiccup".to_string()) } else { Ok(tiny_frame(i, true)) }
    });
    assert_eq!(source.period(), Duration::from_millis(40));
    assert!(matches!(source.poll_frame(), Ok(SourcePoll::Frame(f)) if f.index == 0));
    assert!(matches!(source.poll_frame(), Ok(SourcePoll::Frame(f)) if f.index == 1));
    assert_eq!(source.poll_frame().map(|_| ()).map_err(|e| e.to_string()), Err("gen: sensor hiccup".to_string()));
    assert!(matches!(source.poll_frame(), Ok(SourcePoll::Frame(f)) if f.index == 3));
}
