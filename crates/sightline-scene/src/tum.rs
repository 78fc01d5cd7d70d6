//! TUM RGB-D sequences: `rgb.txt` and `depth.txt` (`timestamp path` lines, `#` comments),
//! depth PNGs at 5000 counts per metre, and optionally `groundtruth.txt`
//! (`timestamp tx ty tz qx qy qz qw`, the camera in the world frame). Color and depth are
//! associated by nearest timestamp within 20 ms, as TUM's `associate.py`.

use crate::scene::{read_depth_png, read_rgb};
use crate::{CameraRig, Frame, SceneError};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, PinholeCamera, RigidTransform};
use std::path::{Path, PathBuf};

/// Largest color–depth time difference accepted as one capture, seconds.
const MAX_ASSOCIATION_GAP_S: f64 = 0.02;

/// An opened TUM RGB-D folder.
#[derive(Debug, Clone)]
pub struct TumSequence {
    dir: PathBuf,
    camera: PinholeCamera,
    pairs: Vec<(f64, PathBuf, PathBuf)>,
    trajectory: Vec<(f64, RigidTransform)>,
}

fn read_list(path: &Path) -> Result<Vec<(f64, Vec<String>)>, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut fields = line.split_whitespace();
        let stamp = fields
            .next()
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| SceneError::parse(path, format!("line {}: no timestamp", n + 1)))?;
        rows.push((stamp, fields.map(str::to_string).collect()));
    }
    Ok(rows)
}

impl TumSequence {
    /// Opens a TUM folder with the given (e.g. fr1 or PrimeSense default) intrinsics.
    pub fn open(dir: impl AsRef<Path>, camera: PinholeCamera) -> Result<Self, SceneError> {
        let dir = dir.as_ref().to_path_buf();
        let single = |path: &Path, rows: Vec<(f64, Vec<String>)>| -> Result<Vec<(f64, String)>, SceneError> {
            rows.into_iter()
                .enumerate()
                .map(|(i, (t, f))| {
                    f.into_iter()
                        .next()
                        .map(|name| (t, name))
                        .ok_or_else(|| SceneError::parse(path, format!("entry {}: no file name", i + 1)))
                })
                .collect()
        };
        let rgb_path = dir.join("rgb.txt");
        let depth_path = dir.join("depth.txt");
        let rgb = single(&rgb_path, read_list(&rgb_path)?)?;
        let depth = single(&depth_path, read_list(&depth_path)?)?;
        let mut pairs = Vec::new();
        for (t, name) in &rgb {
            let nearest = depth.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()));
            if let Some((td, depth_name)) = nearest
                && (td - t).abs() <= MAX_ASSOCIATION_GAP_S
            {
                pairs.push((*t, dir.join(name), dir.join(depth_name)));
            }
        }
        let gt_path = dir.join("groundtruth.txt");
        let mut trajectory = Vec::new();
        if gt_path.is_file() {
            for (i, (t, f)) in read_list(&gt_path)?.into_iter().enumerate() {
                let v: Vec<f64> = f.iter().filter_map(|s| s.parse().ok()).collect();
                if v.len() != 7 {
                    return Err(SceneError::parse(&gt_path, format!("entry {}: expected 7 numbers", i + 1)));
                }
                let q = UnitQuaternion::from_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]));
                trajectory.push((t, RigidTransform::from_parts(q, Vector3::new(v[0], v[1], v[2]))));
            }
        }
        Ok(Self { dir, camera, pairs, trajectory })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of associated color–depth pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when nothing could be associated.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Loads the `index`-th pair; `base_from_camera` is the nearest ground-truth pose (identity
    /// without `groundtruth.txt`).
    pub fn frame(&self, index: usize) -> Result<Frame, SceneError> {
        let (t, rgb, depth) = self.pairs.get(index).ok_or(SceneError::NoSuchFrame {
            scene: self.dir.clone(),
            index,
            count: self.pairs.len(),
        })?;
        let color = read_rgb(rgb)?;
        let size = Some((self.camera.width, self.camera.height));
        let depth = read_depth_png(depth, DepthEncoding::TUM, DepthRange::ANY, size)?;
        let base_from_camera = self
            .trajectory
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map(|(_, pose)| *pose)
            .unwrap_or_default();
        Ok(Frame {
            index,
            timestamp_s: *t,
            color,
            depth: Some(depth),
            rig: CameraRig::registered(self.camera),
            base_from_camera,
        })
    }
}
