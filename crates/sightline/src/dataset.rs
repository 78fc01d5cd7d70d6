//! Opens whatever folder the user names: a sightline/BOP scene or a TUM RGB-D sequence.

use anyhow::{Context, Result, bail};
use sightline_geometry::PinholeCamera;
use sightline_scene::{Frame, GtObject, Scene, TumSequence};
use std::path::Path;

/// A folder of frames.
pub enum Dataset {
    /// `scene_camera.json` and friends.
    Scene(Scene),
    /// `rgb.txt` / `depth.txt`.
    Tum(TumSequence),
}

/// TUM fr1 intrinsics (the sequences' published calibration).
const TUM_FR1: PinholeCamera = PinholeCamera {
    width: 640,
    height: 480,
    fx: 517.3,
    fy: 516.5,
    cx: 318.6,
    cy: 255.3,
    distortion: sightline_geometry::Distortion { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 },
};

impl Dataset {
    pub fn open(dir: &Path) -> Result<Self> {
        if dir.join("scene_camera.json").is_file() {
            return Ok(Self::Scene(Scene::open(dir)?));
        }
        if dir.join("rgb.txt").is_file() {
            return Ok(Self::Tum(TumSequence::open(dir, TUM_FR1)?));
        }
        if !dir.is_dir() {
            bail!("{}: no such folder", dir.display());
        }
        bail!("{}: neither a scene (scene_camera.json) nor a TUM folder (rgb.txt)", dir.display())
    }

    pub fn len(&self) -> usize {
        match self {
            Self::Scene(s) => s.len(),
            Self::Tum(t) => t.len(),
        }
    }

    pub fn frame(&self, index: usize) -> Result<Frame> {
        let frame = match self {
            Self::Scene(s) => s.frame(index)?,
            Self::Tum(t) => t.frame(index)?,
        };
        Ok(frame)
    }

    pub fn ground_truth(&self, index: usize) -> Result<&[GtObject]> {
        match self {
            Self::Scene(s) => Ok(s.ground_truth(index)?),
            Self::Tum(_) => Ok(&[]),
        }
    }

    /// The frame's depth back-projected into the base frame, with the frame for context.
    pub fn base_cloud(&self, index: usize) -> Result<(Frame, sightline_geometry::OrganizedCloud)> {
        let frame = self.frame(index)?;
        let (Some(depth), Some(depth_camera)) = (&frame.depth, &frame.rig.depth) else {
            bail!("frame {index} has no depth image");
        };
        let mut cloud = sightline_geometry::back_project(depth, depth_camera)
            .with_context(|| format!("back-projecting frame {index}"))?;
        cloud.transform(&frame.base_from_depth_camera());
        Ok((frame, cloud))
    }
}
