//! The BOP-style scene folder: reading frames with their cameras and ground truth, and writing
//! them (the simulator's output). `docs/FORMAT.md` documents every key.

use crate::{CameraRig, Frame, GtObject, SceneError};
use serde::{Deserialize, Serialize};
use sightline_geometry::depth::DepthRange;
use sightline_geometry::{DepthEncoding, DepthImage, RigidTransform};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One entry of `scene_camera.json`: the cameras and poses of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameCamera {
    /// BOP: color intrinsics `[fx, 0, cx, 0, fy, cy, 0, 0, 1]` (must agree with `rig.color`).
    pub cam_k: [f64; 9],
    /// BOP: millimetres per depth unit (1.0 for millimetre PNGs; informative for other encodings).
    pub depth_scale: f64,
    /// Cameras (sightline extension): color, optional depth, `color_from_depth`.
    pub rig: CameraRig,
    /// `base_from_camera` of the color camera at capture time (sightline extension).
    pub base_from_camera: RigidTransform,
    /// How `depth/NNNNNN.png` encodes distance; absent when the frame has no depth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_encoding: Option<DepthEncoding>,
    /// Readings outside this range are invalid.
    #[serde(default = "any_range")]
    pub depth_range: DepthRange,
    /// Capture time, seconds.
    #[serde(default)]
    pub timestamp_s: f64,
}

fn any_range() -> DepthRange {
    DepthRange { min_m: 0.0, max_m: f64::MAX }
}

impl FrameCamera {
    fn new(frame: &Frame, depth_encoding: Option<DepthEncoding>, depth_range: DepthRange) -> Self {
        let c = &frame.rig.color;
        let depth_scale = match depth_encoding {
            Some(DepthEncoding::Scaled { metres_per_unit }) => metres_per_unit * 1000.0,
            _ => 1.0,
        };
        Self {
            cam_k: [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
            depth_scale,
            rig: frame.rig,
            base_from_camera: frame.base_from_camera,
            depth_encoding,
            depth_range,
            timestamp_s: frame.timestamp_s,
        }
    }

    fn check(&self, path: &Path, key: &str) -> Result<(), SceneError> {
        let c = &self.rig.color;
        let expected = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0];
        if self.cam_k.iter().zip(expected).any(|(a, b)| (a - b).abs() > 1e-9 * (1.0 + b.abs())) {
            return Err(SceneError::parse(path, format!("frame {key}: cam_k disagrees with rig.color")));
        }
        let in_frame =
            |error: sightline_geometry::GeometryError| SceneError::parse(path, format!("frame {key}: {error}"));
        self.rig.validate().map_err(|error| SceneError::parse(path, format!("frame {key}: {error}")))?;
        self.depth_encoding.as_ref().map_or(Ok(()), DepthEncoding::validate).map_err(in_frame)?;
        self.depth_range.validate().map_err(in_frame)?;
        if self.depth_encoding.is_some() && self.rig.depth.is_none() {
            return Err(SceneError::parse(path, format!("frame {key}: depth_encoding given but rig.depth missing")));
        }
        Ok(())
    }
}

/// A scene folder opened for reading.
#[derive(Debug, Clone)]
pub struct Scene {
    dir: PathBuf,
    ids: Vec<u32>,
    cameras: BTreeMap<u32, FrameCamera>,
    ground_truth: BTreeMap<u32, Vec<GtObject>>,
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| SceneError::parse(path, e))
}

fn keyed<T>(path: &Path, map: BTreeMap<String, T>) -> Result<BTreeMap<u32, T>, SceneError> {
    map.into_iter()
        .map(|(key, value)| {
            key.parse::<u32>()
                .map(|id| (id, value))
                .map_err(|_| SceneError::parse(path, format!("frame key {key:?} is not a frame number")))
        })
        .collect()
}

impl Scene {
    /// Opens a scene folder: reads `scene_camera.json` and, if present, `scene_gt.json`.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, SceneError> {
        let dir = dir.as_ref().to_path_buf();
        let camera_path = dir.join("scene_camera.json");
        if !camera_path.is_file() {
            return Err(SceneError::io(
                &camera_path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "missing: not a scene folder"),
            ));
        }
        let cameras = keyed(&camera_path, read_json::<BTreeMap<String, FrameCamera>>(&camera_path)?)?;
        for (id, camera) in &cameras {
            camera.check(&camera_path, &format!("{id:06}"))?;
        }
        let gt_path = dir.join("scene_gt.json");
        let ground_truth = if gt_path.is_file() {
            keyed(&gt_path, read_json::<BTreeMap<String, Vec<GtObject>>>(&gt_path)?)?
        } else {
            BTreeMap::new()
        };
        if let Some(id) = ground_truth.keys().find(|id| !cameras.contains_key(id)) {
            return Err(SceneError::parse(&gt_path, format!("frame {id:06} is not in scene_camera.json")));
        }
        let ids = cameras.keys().copied().collect();
        Ok(Self { dir, ids, cameras, ground_truth })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// True when the scene has no frames.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Frame ids (the keys of `scene_camera.json`), ascending.
    pub fn frame_ids(&self) -> &[u32] {
        &self.ids
    }

    fn id(&self, index: usize) -> Result<u32, SceneError> {
        self.ids.get(index).copied().ok_or(SceneError::NoSuchFrame {
            scene: self.dir.clone(),
            index,
            count: self.ids.len(),
        })
    }

    /// Camera entry of the `index`-th frame.
    pub fn camera(&self, index: usize) -> Result<&FrameCamera, SceneError> {
        let id = self.id(index)?;
        Ok(&self.cameras[&id])
    }

    /// Ground truth of the `index`-th frame (empty when the scene has none).
    pub fn ground_truth(&self, index: usize) -> Result<&[GtObject], SceneError> {
        let id = self.id(index)?;
        Ok(self.ground_truth.get(&id).map(Vec::as_slice).unwrap_or(&[]))
    }

    /// Loads the `index`-th frame's images.
    pub fn frame(&self, index: usize) -> Result<Frame, SceneError> {
        let id = self.id(index)?;
        let camera = &self.cameras[&id];
        let color = read_color(&self.dir.join("rgb"), id, camera.rig.color.width, camera.rig.color.height)?;
        let depth = match (camera.depth_encoding, camera.rig.depth) {
            (Some(encoding), Some(depth_camera)) => {
                let path = self.dir.join("depth").join(format!("{id:06}.png"));
                Some(read_depth_png(
                    &path,
                    encoding,
                    camera.depth_range,
                    Some((depth_camera.width, depth_camera.height)),
                )?)
            }
            _ => None,
        };
        Ok(Frame {
            index,
            timestamp_s: camera.timestamp_s,
            color,
            depth,
            rig: camera.rig,
            base_from_camera: camera.base_from_camera,
        })
    }
}

fn read_color(dir: &Path, id: u32, width: u32, height: u32) -> Result<image::RgbImage, SceneError> {
    let png = dir.join(format!("{id:06}.png"));
    // A PNG entry of any kind (a folder, a broken link) is the file meant: the error names it.
    let path = if png.symlink_metadata().is_ok() { png } else { dir.join(format!("{id:06}.jpg")) };
    let color = read_rgb(&path)?;
    if color.dimensions() != (width, height) {
        return Err(SceneError::BadImage {
            path,
            message: format!("image is {}x{} but the camera is {width}x{height}", color.width(), color.height()),
        });
    }
    Ok(color)
}

/// Checks that `path` is a regular file (after links), with an error that says what it is instead:
/// missing, a folder, or what the system said (a link loop, no permission).
pub(crate) fn regular_file(path: &Path) -> Result<(), SceneError> {
    use std::io::ErrorKind::{InvalidInput, NotFound};
    let (kind, what) = match std::fs::metadata(path) {
        Ok(meta) if meta.is_file() => return Ok(()),
        Ok(meta) if meta.is_dir() => (InvalidInput, "a folder, not a file"),
        Ok(_) => (InvalidInput, "not a regular file"),
        Err(error) if error.kind() == NotFound => (NotFound, "missing"),
        Err(error) => return Err(SceneError::io(path, error)),
    };
    Err(SceneError::io(path, std::io::Error::new(kind, what)))
}

/// Largest image [`read_rgb`] decodes, pixels: a 50-megapixel photograph. It bounds the memory a
/// decode and its RGB conversion take (about 0.4 GB at the bound) whatever file is given.
pub const MAX_IMAGE_PIXELS: u64 = 50_000_000;

/// Reads an 8-bit color image (PNG or JPEG) of at most [`MAX_IMAGE_PIXELS`].
pub fn read_rgb(path: &Path) -> Result<image::RgbImage, SceneError> {
    regular_file(path)?;
    let image_error = |source| SceneError::Image { path: path.to_path_buf(), source };
    let reader = || -> Result<_, SceneError> {
        image::ImageReader::open(path)
            .map_err(|e| SceneError::io(path, e))?
            .with_guessed_format()
            .map_err(|e| SceneError::io(path, e))
    };
    let (width, height) = reader()?.into_dimensions().map_err(image_error)?;
    if u64::from(width) * u64::from(height) > MAX_IMAGE_PIXELS {
        return Err(SceneError::BadImage {
            path: path.to_path_buf(),
            message: format!("{width}x{height} is larger than the {MAX_IMAGE_PIXELS} pixels an image may have"),
        });
    }
    Ok(reader()?.decode().map_err(image_error)?.into_rgb8())
}

/// Reads a 16-bit single-channel depth PNG and decodes it; `expected` checks the size.
pub fn read_depth_png(
    path: &Path,
    encoding: DepthEncoding,
    range: DepthRange,
    expected: Option<(u32, u32)>,
) -> Result<DepthImage, SceneError> {
    regular_file(path)?;
    let image = image::open(path).map_err(|source| SceneError::Image { path: path.to_path_buf(), source })?;
    let image::DynamicImage::ImageLuma16(raw) = image else {
        return Err(SceneError::BadImage {
            path: path.to_path_buf(),
            message: format!("depth must be a 16-bit grey PNG, found {:?}", image.color()),
        });
    };
    if let Some((width, height)) = expected
        && raw.dimensions() != (width, height)
    {
        return Err(SceneError::BadImage {
            path: path.to_path_buf(),
            message: format!("depth is {}x{} but the depth camera is {width}x{height}", raw.width(), raw.height()),
        });
    }
    DepthImage::from_raw(raw.width(), raw.height(), raw.as_raw(), encoding, range)
        .map_err(|source| SceneError::Geometry { path: path.to_path_buf(), source })
}

/// Reads a binary PGM (P5, maxval > 255) whose samples are *little-endian* (as NYU Depth v2's
/// raw dumps are, despite the PGM standard) and decodes them.
pub fn read_depth_pgm_le(path: &Path, encoding: DepthEncoding, range: DepthRange) -> Result<DepthImage, SceneError> {
    let bytes = std::fs::read(path).map_err(|e| SceneError::io(path, e))?;
    let bad = |message: String| SceneError::BadImage { path: path.to_path_buf(), message };
    let mut fields = Vec::new();
    let mut at = 0;
    while fields.len() < 4 && at < bytes.len() {
        while at < bytes.len() && bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        if bytes.get(at) == Some(&b'#') {
            while at < bytes.len() && bytes[at] != b'\n' {
                at += 1;
            }
            continue;
        }
        let start = at;
        while at < bytes.len() && !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..at]).into_owned());
    }
    at += 1;
    if fields.len() < 4 || fields[0] != "P5" {
        return Err(bad("not a binary PGM (P5) header".to_string()));
    }
    let parse = |s: &str| s.parse::<u32>().map_err(|_| bad(format!("bad PGM header field {s:?}")));
    let (width, height, maxval) = (parse(&fields[1])?, parse(&fields[2])?, parse(&fields[3])?);
    if maxval < 256 {
        return Err(bad(format!("PGM maxval {maxval}: expected 16-bit samples")));
    }
    let expected = width as usize * height as usize * 2;
    let data = bytes.get(at..).unwrap_or(&[]);
    if data.len() < expected {
        return Err(bad(format!("{width}x{height} needs {expected} bytes of samples, found {}", data.len())));
    }
    let raw: Vec<u16> = data[..expected].chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
    DepthImage::from_raw(width, height, &raw, encoding, range)
        .map_err(|source| SceneError::Geometry { path: path.to_path_buf(), source })
}

/// Writes a scene folder frame by frame; [`SceneWriter::finish`] writes the JSON files.
#[derive(Debug)]
pub struct SceneWriter {
    dir: PathBuf,
    cameras: BTreeMap<String, FrameCamera>,
    ground_truth: BTreeMap<String, Vec<GtObject>>,
}

impl SceneWriter {
    /// Creates the folder (and `rgb/`, `depth/`).
    pub fn create(dir: impl AsRef<Path>) -> Result<Self, SceneError> {
        let dir = dir.as_ref().to_path_buf();
        for sub in ["rgb", "depth"] {
            let path = dir.join(sub);
            std::fs::create_dir_all(&path).map_err(|e| SceneError::io(&path, e))?;
        }
        Ok(Self { dir, cameras: BTreeMap::new(), ground_truth: BTreeMap::new() })
    }

    /// The folder being written.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes one frame's images now and keeps its camera entry and ground truth for `finish`.
    /// `depth_encoding` says how to store the depth image (ignored when the frame has none).
    pub fn write_frame(
        &mut self,
        frame: &Frame,
        ground_truth: &[GtObject],
        depth_encoding: DepthEncoding,
        depth_range: DepthRange,
    ) -> Result<(), SceneError> {
        let id = frame.index as u32;
        let color_path = self.dir.join("rgb").join(format!("{id:06}.png"));
        frame.color.save(&color_path).map_err(|source| SceneError::Image { path: color_path.clone(), source })?;
        let encoding = match &frame.depth {
            Some(depth) => {
                let path = self.dir.join("depth").join(format!("{id:06}.png"));
                let raw = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
                    depth.width(),
                    depth.height(),
                    depth.to_raw(depth_encoding),
                )
                .ok_or_else(|| SceneError::BadImage { path: path.clone(), message: "depth buffer size".into() })?;
                raw.save(&path).map_err(|source| SceneError::Image { path: path.clone(), source })?;
                Some(depth_encoding)
            }
            None => None,
        };
        let key = format!("{id:06}");
        self.cameras.insert(key.clone(), FrameCamera::new(frame, encoding, depth_range));
        self.ground_truth.insert(key, ground_truth.to_vec());
        Ok(())
    }

    /// Writes `scene_camera.json` and `scene_gt.json`; returns the folder.
    pub fn finish(self) -> Result<PathBuf, SceneError> {
        write_json(&self.dir.join("scene_camera.json"), &self.cameras)?;
        write_json(&self.dir.join("scene_gt.json"), &self.ground_truth)?;
        Ok(self.dir)
    }
}

/// Writes pretty JSON with a trailing newline.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), SceneError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| SceneError::parse(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| SceneError::io(path, e))
}
