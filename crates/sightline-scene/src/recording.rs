//! A folder of recorded frames, opened by what it holds: a sightline/BOP scene
//! (`scene_camera.json`) or a TUM RGB-D sequence (`rgb.txt`). A TUM folder carries no
//! intrinsics; they come from the caller, else from `camera.json` beside `rgb.txt` (a
//! [`PinholeCamera`] as JSON), else from the TUM camera the folder's name says (`freiburg1`,
//! `freiburg2`, `freiburg3`: the dataset's published calibrations), else the folder is refused.

use crate::{Frame, GtObject, Scene, SceneError, TumSequence};
use sightline_geometry::{Distortion, PinholeCamera};
use std::path::Path;

/// The published colour intrinsics of the TUM RGB-D cameras, by the name in their sequences'
/// folders. Without their lens distortion: a sequence's depth is registered to its colour
/// image by the camera's driver, pixel for pixel, and back-projected without undistortion (the
/// dataset's own tools do the same).
const TUM_CAMERAS: [(&str, PinholeCamera); 3] = [
    ("freiburg1", tum_camera(517.3, 516.5, 318.6, 255.3)),
    ("freiburg2", tum_camera(520.9, 521.0, 325.1, 249.7)),
    ("freiburg3", tum_camera(535.4, 539.2, 320.1, 247.6)),
];

const fn tum_camera(fx: f64, fy: f64, cx: f64, cy: f64) -> PinholeCamera {
    PinholeCamera {
        width: 640,
        height: 480,
        fx,
        fy,
        cx,
        cy,
        distortion: Distortion { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 },
    }
}

/// An opened folder of frames.
#[derive(Debug, Clone)]
pub enum Recording {
    /// `scene_camera.json` and friends (docs/FORMAT.md).
    Scene(Scene),
    /// `rgb.txt` / `depth.txt`.
    Tum(TumSequence),
}

impl Recording {
    /// Opens `dir`; `tum_camera` gives a TUM folder's intrinsics (see the module doc for the
    /// others' sources).
    pub fn open(dir: impl AsRef<Path>, tum_camera: Option<PinholeCamera>) -> Result<Self, SceneError> {
        let dir = dir.as_ref();
        if dir.join("scene_camera.json").is_file() {
            return Ok(Self::Scene(Scene::open(dir)?));
        }
        if dir.join("rgb.txt").is_file() {
            let camera = match tum_camera {
                Some(camera) => {
                    camera.validate().map_err(|e| SceneError::parse(dir, format!("the given intrinsics: {e}")))?;
                    camera
                }
                None => tum_intrinsics(dir)?,
            };
            return Ok(Self::Tum(TumSequence::open(dir, camera)?));
        }
        let message = if dir.is_dir() {
            "neither a scene (scene_camera.json) nor a TUM sequence (rgb.txt)"
        } else {
            "no such folder"
        };
        Err(SceneError::parse(dir, message))
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        match self {
            Self::Scene(s) => s.dir(),
            Self::Tum(t) => t.dir(),
        }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        match self {
            Self::Scene(s) => s.len(),
            Self::Tum(t) => t.len(),
        }
    }

    /// True when the folder holds no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Loads frame `index` (0-based, in recording order).
    pub fn frame(&self, index: usize) -> Result<Frame, SceneError> {
        match self {
            Self::Scene(s) => s.frame(index),
            Self::Tum(t) => t.frame(index),
        }
    }

    /// Frame `index`'s ground truth (none for a TUM sequence: its ground truth is the camera's
    /// trajectory, in the frame's `base_from_camera`).
    pub fn ground_truth(&self, index: usize) -> Result<&[GtObject], SceneError> {
        match self {
            Self::Scene(s) => s.ground_truth(index),
            Self::Tum(_) => Ok(&[]),
        }
    }
}

/// A TUM folder's intrinsics from `camera.json` beside it, or from the camera its name says.
pub fn tum_intrinsics(dir: &Path) -> Result<PinholeCamera, SceneError> {
    let file = dir.join("camera.json");
    if file.is_file() {
        let text = std::fs::read_to_string(&file).map_err(|e| SceneError::io(&file, e))?;
        let camera: PinholeCamera = serde_json::from_str(&text).map_err(|e| SceneError::parse(&file, e.to_string()))?;
        camera.validate().map_err(|e| SceneError::parse(&file, e.to_string()))?;
        return Ok(camera);
    }
    let name = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let name = name.file_name().map(|n| n.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    TUM_CAMERAS.iter().find(|(camera, _)| name.contains(camera)).map(|(_, camera)| *camera).ok_or_else(|| {
        SceneError::parse(
            dir,
            "a TUM sequence without intrinsics: put camera.json beside rgb.txt, give them \
             (--intrinsics), or keep the folder's TUM name (freiburg1/2/3)",
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tum_folder(name: &str) -> tempfile::TempDir {
        let root = tempfile::tempdir().expect("tempdir");
        let dir = root.path().join(name);
        std::fs::create_dir(&dir).expect("mkdir");
        std::fs::write(dir.join("rgb.txt"), "# none\n").expect("rgb.txt");
        std::fs::write(dir.join("depth.txt"), "# none\n").expect("depth.txt");
        root
    }

    #[test]
    fn a_tum_folder_takes_its_cameras_published_intrinsics_by_name() {
        let root = tum_folder("rgbd_dataset_freiburg2_desk");
        let camera = tum_intrinsics(&root.path().join("rgbd_dataset_freiburg2_desk")).expect("intrinsics");
        assert_eq!((camera.fx, camera.cy), (520.9, 249.7));
    }

    #[test]
    fn camera_json_beside_a_tum_folder_wins_and_a_nameless_one_is_refused() {
        let root = tum_folder("my_sequence");
        let dir = root.path().join("my_sequence");
        let error = Recording::open(&dir, None).unwrap_err().to_string();
        assert!(error.contains("camera.json"), "{error}");
        let camera = PinholeCamera::new(640, 480, 600.0, 601.0, 320.0, 240.0);
        std::fs::write(dir.join("camera.json"), serde_json::to_string(&camera).expect("json")).expect("write");
        assert_eq!(tum_intrinsics(&dir).expect("intrinsics"), camera);
        let given = PinholeCamera::new(640, 480, 500.0, 500.0, 320.0, 240.0);
        assert!(matches!(Recording::open(&dir, Some(given)), Ok(Recording::Tum(_))));
    }

    #[test]
    fn a_folder_of_neither_kind_is_named_in_the_error() {
        let root = tempfile::tempdir().expect("tempdir");
        let error = Recording::open(root.path(), None).unwrap_err().to_string();
        assert!(error.contains("neither a scene"), "{error}");
        assert!(Recording::open(root.path().join("missing"), None).unwrap_err().to_string().contains("no such folder"));
    }
}
