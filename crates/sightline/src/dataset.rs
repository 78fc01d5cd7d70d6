//! The folder a command reads: a sightline/BOP scene or a TUM RGB-D sequence
//! ([`Recording`]), with a TUM sequence's intrinsics as the user gives them.

use anyhow::{Context, Result, bail};
use sightline_geometry::{OrganizedCloud, PinholeCamera};
use sightline_scene::{Frame, Recording};
use std::path::PathBuf;

/// A recording named on the command line.
#[derive(Debug, clap::Args)]
pub struct SceneInput {
    /// Scene folder or TUM RGB-D folder.
    pub scene: PathBuf,
    /// A TUM folder's colour intrinsics: a JSON camera (width, height, fx, fy, cx, cy,
    /// distortion). Without it: `camera.json` beside `rgb.txt`, else the folder's TUM camera
    /// (freiburg1/2/3) by name.
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
}

impl SceneInput {
    /// Opens the recording.
    pub fn open(&self) -> Result<Recording> {
        let camera = match &self.intrinsics {
            Some(path) => {
                let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
                Some(serde_json::from_str::<PinholeCamera>(&text).with_context(|| format!("{}", path.display()))?)
            }
            None => None,
        };
        Ok(Recording::open(&self.scene, camera)?)
    }
}

/// Frame `index`'s depth back-projected into the base frame, with the frame for context.
pub fn base_cloud(recording: &Recording, index: usize) -> Result<(Frame, OrganizedCloud)> {
    let frame = recording.frame(index)?;
    let (Some(depth), Some(depth_camera)) = (&frame.depth, &frame.rig.depth) else {
        bail!("frame {index} has no depth image");
    };
    let mut cloud = sightline_geometry::back_project(depth, depth_camera)
        .with_context(|| format!("back-projecting frame {index}"))?;
    cloud.transform(&frame.base_from_depth_camera());
    Ok((frame, cloud))
}
