//! The catalog of taught marks (seed 000 §4: "the process starts with an offline step by
//! capturing an image of the target to be saved in the database as a matching reference").
//!
//! Teaching resamples any picture of a mark to [`TeachConfig::px_per_mm`] at the mark's physical
//! size, blurs it slightly (the camera's optics), pads it by edge replication so that keypoints
//! can sit on the mark's border (ORB keeps 19 px from an image's border), runs the cell's
//! photometric [`PreprocessChain`] and ORB, and keeps the keypoints that fall on the mark.
//! Keypoints are stored in *mark coordinates*: the mark covers `[0, W] × [0, H]` (continuous,
//! `W = round(width_mm · px_per_mm)`), so its corners are `(0,0) (W,0) (W,H) (0,H)` and its centre
//! `(W/2, H/2)`.
//!
//! On disk a catalog is a folder: `catalog.json` (format name, version, list of marks) and one
//! `KIND_ID.json` per mark (size, teach settings, keypoints, descriptors as 64 hex digits). Every
//! load error names the file.

use super::config::TeachConfig;
use image::RgbImage;
use serde::{Deserialize, Serialize};
use sightline_vision::VisionError;
use sightline_vision::features::{Descriptor, KeyPoint, detect_and_compute};
use sightline_vision::preprocess::{PreprocessChain, WorkImage};
use std::fmt;
use std::path::{Path, PathBuf};

/// Format name written in `catalog.json`.
pub const CATALOG_FORMAT: &str = "sightline-labware-catalog";
/// Format name written in each mark file.
pub const MARK_FORMAT: &str = "sightline-labware-mark";
/// Version of both files written by this code; older or newer versions are refused.
pub const CATALOG_VERSION: u32 = 2;
/// Name of the index file in a catalog folder.
pub const INDEX_FILE: &str = "catalog.json";

/// What a mark identifies: a labware lid (grasp target) or a holder (place target).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkClass {
    /// A lid mark (seed 000 Fig. 12, 16): the labware to grasp.
    Labware,
    /// A placing mark in front of a holder (Fig. 18): where to put it.
    Holder,
}

impl MarkClass {
    /// Both classes.
    pub const ALL: [MarkClass; 2] = [MarkClass::Labware, MarkClass::Holder];

    /// `labware` or `holder`, as in [`crate::TargetQuery`].
    pub fn as_str(self) -> &'static str {
        match self {
            MarkClass::Labware => "labware",
            MarkClass::Holder => "holder",
        }
    }

    /// Parses `labware` or `holder` (case-insensitive).
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "labware" => Some(MarkClass::Labware),
            "holder" => Some(MarkClass::Holder),
            _ => None,
        }
    }
}

impl fmt::Display for MarkClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a catalog could not be taught, loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum CatalogError {
    /// A file could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// `reading`, `writing`, `creating`.
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file that is not what it claims to be (bad JSON, wrong format name, bad descriptor…).
    #[error("corrupt catalog file {path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file of another format version.
    #[error("catalog file {path} has version {found}, this build reads version {supported}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this code reads.
        supported: u32,
    },
    /// A catalog with no marks.
    #[error("catalog {path} holds no marks (teach some with `sightline teach mark`)")]
    Empty {
        /// The folder (or `<memory>`).
        path: PathBuf,
    },
    /// A teach input or setting that cannot be used.
    #[error("teaching {kind}:{id}: {message}")]
    BadTeach {
        /// Class of the mark.
        kind: MarkClass,
        /// Its id.
        id: u32,
        /// What is wrong.
        message: String,
    },
    /// The feature stage failed on a reference image.
    #[error("teaching {kind}:{id}: {source}")]
    Vision {
        /// Class of the mark.
        kind: MarkClass,
        /// Its id.
        id: u32,
        /// The vision error.
        source: VisionError,
    },
}

/// One taught mark: its identity, physical size and reference features in mark coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct TaughtMark {
    /// Labware or holder.
    pub kind: MarkClass,
    /// Id within the kind.
    pub id: u32,
    /// Physical width and height (along the reference image's x and y), millimetres.
    pub size_mm: [f64; 2],
    /// Resolution of the reference, pixels per millimetre.
    pub px_per_mm: f64,
    /// Reference size `[W, H]` in pixels (`round(size_mm · px_per_mm)`).
    pub size_px: [u32; 2],
    /// Keypoints in mark coordinates (the mark covers `[0, W] × [0, H]`).
    pub keypoints: Vec<KeyPoint>,
    /// `descriptors[i]` describes `keypoints[i]`.
    pub descriptors: Vec<Descriptor>,
    /// The photometric chain the reference went through (the scene must go through the same).
    pub preprocess: PreprocessChain,
    /// The reference after the chain, `W × H` grey levels row by row: what the scene must look
    /// like where the mark is seen (appearance verification of a detection).
    pub appearance: Vec<u8>,
}

impl TaughtMark {
    /// `kind:id`, e.g. `labware:8`.
    pub fn label(&self) -> String {
        format!("{}:{}", self.kind, self.id)
    }

    /// File name of this mark inside a catalog folder, e.g. `labware_008.json`.
    pub fn file_name(&self) -> String {
        format!("{}_{:03}.json", self.kind, self.id)
    }

    /// Reference size in pixels as floats `(W, H)`.
    pub fn size_px_f64(&self) -> (f64, f64) {
        (f64::from(self.size_px[0]), f64::from(self.size_px[1]))
    }
}

/// The marks a cell knows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Catalog {
    marks: Vec<TaughtMark>,
}

impl Catalog {
    /// An empty catalog.
    pub fn new() -> Self {
        Self::default()
    }

    /// The marks, sorted by kind then id.
    pub fn marks(&self) -> &[TaughtMark] {
        &self.marks
    }

    /// Number of marks.
    pub fn len(&self) -> usize {
        self.marks.len()
    }

    /// Whether the catalog is empty.
    pub fn is_empty(&self) -> bool {
        self.marks.is_empty()
    }

    /// The mark `kind:id`, if taught.
    pub fn get(&self, kind: MarkClass, id: u32) -> Option<&TaughtMark> {
        self.marks.iter().find(|m| m.kind == kind && m.id == id)
    }

    /// Ids taught for a kind, ascending.
    pub fn ids(&self, kind: MarkClass) -> Vec<u32> {
        self.marks.iter().filter(|m| m.kind == kind).map(|m| m.id).collect()
    }

    /// Adds (or replaces) a taught mark, keeping the order by kind then id.
    pub fn insert(&mut self, mark: TaughtMark) {
        self.marks.retain(|m| !(m.kind == mark.kind && m.id == mark.id));
        let at = self.marks.partition_point(|m| (m.kind, m.id) < (mark.kind, mark.id));
        self.marks.insert(at, mark);
    }

    /// Teaches a mark from any picture of it (the whole picture is the mark, `size_mm` wide and
    /// high) and adds it, replacing an earlier mark of the same kind and id.
    ///
    /// Errors: [`CatalogError::BadTeach`] for a non-positive or non-finite size, an empty image
    /// or a bad teach setting; [`CatalogError::Vision`] when the feature stage fails or finds
    /// too few keypoints on the mark.
    pub fn teach(
        &mut self,
        kind: MarkClass,
        id: u32,
        image: &RgbImage,
        size_mm: [f64; 2],
        preprocess: &PreprocessChain,
        config: &TeachConfig,
    ) -> Result<&TaughtMark, CatalogError> {
        let mark = teach_mark(kind, id, image, size_mm, preprocess, config)?;
        self.insert(mark);
        self.get(kind, id).ok_or(CatalogError::BadTeach { kind, id, message: "lost after insert".into() })
    }

    /// Reads a catalog folder written by [`Catalog::save`].
    ///
    /// Errors: [`CatalogError::Io`] for a missing or unreadable file, [`CatalogError::Corrupt`]
    /// or [`CatalogError::Version`] naming the bad file, [`CatalogError::Empty`] for a catalog
    /// without marks.
    pub fn load(dir: &Path) -> Result<Self, CatalogError> {
        let index_path = dir.join(INDEX_FILE);
        let index: IndexFile = read_json(&index_path)?;
        if index.format != CATALOG_FORMAT {
            return Err(CatalogError::Corrupt {
                path: index_path,
                message: format!("format is {:?}, expected {CATALOG_FORMAT:?}", index.format),
            });
        }
        if index.version != CATALOG_VERSION {
            return Err(CatalogError::Version { path: index_path, found: index.version, supported: CATALOG_VERSION });
        }
        let mut catalog = Catalog::new();
        for entry in &index.marks {
            if entry.file.contains('/') || entry.file.contains('\\') || entry.file.contains("..") {
                return Err(CatalogError::Corrupt {
                    path: index_path.clone(),
                    message: format!("mark file name {:?} must be a plain file name", entry.file),
                });
            }
            let path = dir.join(&entry.file);
            let file: MarkFile = read_json(&path)?;
            let mark = file.into_mark(&path)?;
            if mark.kind != entry.kind || mark.id != entry.id {
                return Err(CatalogError::Corrupt {
                    path,
                    message: format!(
                        "holds {}:{} but {INDEX_FILE} lists it as {}:{}",
                        mark.kind, mark.id, entry.kind, entry.id
                    ),
                });
            }
            if catalog.get(mark.kind, mark.id).is_some() {
                return Err(CatalogError::Corrupt {
                    path: index_path.clone(),
                    message: format!("{} is listed twice", mark.label()),
                });
            }
            catalog.insert(mark);
        }
        if catalog.is_empty() {
            return Err(CatalogError::Empty { path: dir.to_path_buf() });
        }
        Ok(catalog)
    }

    /// Writes the catalog into `dir` (created if needed): `catalog.json` and one file per mark.
    ///
    /// Errors: [`CatalogError::Io`] naming the file; [`CatalogError::Empty`] for an empty catalog.
    pub fn save(&self, dir: &Path) -> Result<(), CatalogError> {
        if self.is_empty() {
            return Err(CatalogError::Empty { path: dir.to_path_buf() });
        }
        std::fs::create_dir_all(dir).map_err(|source| CatalogError::Io {
            action: "creating",
            path: dir.to_path_buf(),
            source,
        })?;
        let mut entries = Vec::with_capacity(self.marks.len());
        for mark in &self.marks {
            let file = mark.file_name();
            write_json(&dir.join(&file), &MarkFile::from_mark(mark))?;
            entries.push(IndexEntry { kind: mark.kind, id: mark.id, size_mm: mark.size_mm, file });
        }
        let index = IndexFile { format: CATALOG_FORMAT.to_string(), version: CATALOG_VERSION, marks: entries };
        write_json(&dir.join(INDEX_FILE), &index)
    }
}

/// Teaches one mark without adding it anywhere (see [`Catalog::teach`]).
pub fn teach_mark(
    kind: MarkClass,
    id: u32,
    image: &RgbImage,
    size_mm: [f64; 2],
    preprocess: &PreprocessChain,
    config: &TeachConfig,
) -> Result<TaughtMark, CatalogError> {
    let bad = |message: String| CatalogError::BadTeach { kind, id, message };
    if !size_mm.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(bad(format!("size {}x{} mm must be positive", size_mm[0], size_mm[1])));
    }
    if image.width() == 0 || image.height() == 0 {
        return Err(bad(format!("the image is empty ({}x{})", image.width(), image.height())));
    }
    if !(config.px_per_mm.is_finite() && config.px_per_mm > 0.0) {
        return Err(bad(format!("px_per_mm {} must be positive", config.px_per_mm)));
    }
    if !(config.blur_sigma_px.is_finite() && config.blur_sigma_px >= 0.0) {
        return Err(bad(format!("blur_sigma_px {} must be >= 0", config.blur_sigma_px)));
    }
    super::config::check_photometric(preprocess).map_err(bad)?;
    let w = (size_mm[0] * config.px_per_mm).round().max(1.0) as u32;
    let h = (size_mm[1] * config.px_per_mm).round().max(1.0) as u32;
    if w < 16 || h < 16 || w > 4096 || h > 4096 {
        return Err(bad(format!("reference would be {w}x{h} px; choose px_per_mm so both sides are 16–4096 px")));
    }
    let resized = image::imageops::resize(image, w, h, image::imageops::FilterType::Triangle);
    let blurred =
        if config.blur_sigma_px > 0.0 { image::imageops::blur(&resized, config.blur_sigma_px as f32) } else { resized };
    let pad = config.pad_px;
    let padded = RgbImage::from_fn(w + 2 * pad, h + 2 * pad, |x, y| {
        let sx = x.saturating_sub(pad).min(w - 1);
        let sy = y.saturating_sub(pad).min(h - 1);
        *blurred.get_pixel(sx, sy)
    });
    let vision = |source| CatalogError::Vision { kind, id, source };
    let processed = preprocess.apply(WorkImage::Rgb(padded)).map_err(vision)?;
    let gray = processed.image.into_gray().map_err(vision)?;
    let features = detect_and_compute(&gray, &config.orb).map_err(vision)?;
    let appearance = image::imageops::crop_imm(&gray, pad, pad, w, h).to_image().into_raw();
    let (wf, hf, off) = (f64::from(w), f64::from(h), f64::from(pad) - 0.5);
    let mut keypoints = Vec::new();
    let mut descriptors = Vec::new();
    for (kp, d) in features.keypoints.iter().zip(&features.descriptors) {
        // Padded pixel centre (x, y) ↦ mark coordinate x − pad + 0.5.
        let (x, y) = (f64::from(kp.x) - off, f64::from(kp.y) - off);
        if x >= 0.0 && y >= 0.0 && x <= wf && y <= hf {
            keypoints.push(KeyPoint { x: x as f32, y: y as f32, ..*kp });
            descriptors.push(*d);
        }
    }
    if keypoints.len() < config.min_keypoints {
        return Err(CatalogError::Vision {
            kind,
            id,
            source: VisionError::TooFewCorrespondences { found: keypoints.len(), needed: config.min_keypoints },
        });
    }
    Ok(TaughtMark {
        kind,
        id,
        size_mm,
        px_per_mm: config.px_per_mm,
        size_px: [w, h],
        keypoints,
        descriptors,
        preprocess: preprocess.clone(),
        appearance,
    })
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct IndexFile {
    format: String,
    version: u32,
    marks: Vec<IndexEntry>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct IndexEntry {
    kind: MarkClass,
    id: u32,
    size_mm: [f64; 2],
    file: String,
}

/// One stored keypoint with its descriptor as 64 hex digits (word 0 first, each word big-endian).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredFeature {
    x: f32,
    y: f32,
    angle: f32,
    response: f32,
    level: u8,
    size: f32,
    descriptor: String,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkFile {
    format: String,
    version: u32,
    kind: MarkClass,
    id: u32,
    size_mm: [f64; 2],
    px_per_mm: f64,
    size_px: [u32; 2],
    preprocess: PreprocessChain,
    features: Vec<StoredFeature>,
    /// [`TaughtMark::appearance`] as hex, two digits per pixel.
    appearance: String,
}

fn bytes_to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn bytes_from_hex(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) || !text.is_ascii() {
        return None;
    }
    (0..text.len() / 2).map(|i| u8::from_str_radix(&text[2 * i..2 * i + 2], 16).ok()).collect()
}

fn descriptor_to_hex(d: &Descriptor) -> String {
    d.iter().map(|w| format!("{w:016x}")).collect()
}

fn descriptor_from_hex(text: &str) -> Option<Descriptor> {
    if text.len() != 64 || !text.is_ascii() {
        return None;
    }
    let mut d = [0u64; 4];
    for (i, word) in d.iter_mut().enumerate() {
        *word = u64::from_str_radix(&text[16 * i..16 * (i + 1)], 16).ok()?;
    }
    Some(d)
}

impl MarkFile {
    fn from_mark(mark: &TaughtMark) -> Self {
        Self {
            format: MARK_FORMAT.to_string(),
            version: CATALOG_VERSION,
            kind: mark.kind,
            id: mark.id,
            size_mm: mark.size_mm,
            px_per_mm: mark.px_per_mm,
            size_px: mark.size_px,
            preprocess: mark.preprocess.clone(),
            features: mark
                .keypoints
                .iter()
                .zip(&mark.descriptors)
                .map(|(k, d)| StoredFeature {
                    x: k.x,
                    y: k.y,
                    angle: k.angle,
                    response: k.response,
                    level: k.level,
                    size: k.size,
                    descriptor: descriptor_to_hex(d),
                })
                .collect(),
            appearance: bytes_to_hex(&mark.appearance),
        }
    }

    fn into_mark(self, path: &Path) -> Result<TaughtMark, CatalogError> {
        let corrupt = |message: String| CatalogError::Corrupt { path: path.to_path_buf(), message };
        if self.format != MARK_FORMAT {
            return Err(corrupt(format!("format is {:?}, expected {MARK_FORMAT:?}", self.format)));
        }
        if self.version != CATALOG_VERSION {
            return Err(CatalogError::Version {
                path: path.to_path_buf(),
                found: self.version,
                supported: CATALOG_VERSION,
            });
        }
        if !self.size_mm.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(corrupt(format!("size_mm {:?} must be positive", self.size_mm)));
        }
        if !(self.px_per_mm.is_finite() && self.px_per_mm > 0.0) || self.size_px.contains(&0) {
            return Err(corrupt(format!("px_per_mm {} / size_px {:?} must be positive", self.px_per_mm, self.size_px)));
        }
        if self.features.is_empty() {
            return Err(corrupt("no features".to_string()));
        }
        let (w, h) = (self.size_px[0] as f32, self.size_px[1] as f32);
        let mut keypoints = Vec::with_capacity(self.features.len());
        let mut descriptors = Vec::with_capacity(self.features.len());
        for (i, f) in self.features.iter().enumerate() {
            let inside = f.x.is_finite() && f.y.is_finite() && (0.0..=w).contains(&f.x) && (0.0..=h).contains(&f.y);
            if !inside || !f.angle.is_finite() {
                return Err(corrupt(format!("feature {i} at ({}, {}) lies outside the {w}x{h} mark", f.x, f.y)));
            }
            let d = descriptor_from_hex(&f.descriptor)
                .ok_or_else(|| corrupt(format!("feature {i}: descriptor {:?} is not 64 hex digits", f.descriptor)))?;
            keypoints.push(KeyPoint {
                x: f.x,
                y: f.y,
                angle: f.angle,
                response: f.response,
                level: f.level,
                size: f.size,
            });
            descriptors.push(d);
        }
        let pixels = self.size_px[0] as usize * self.size_px[1] as usize;
        let appearance = bytes_from_hex(&self.appearance)
            .filter(|a| a.len() == pixels)
            .ok_or_else(|| corrupt(format!("appearance must be {pixels} pixels as hex, two digits each")))?;
        Ok(TaughtMark {
            kind: self.kind,
            id: self.id,
            size_mm: self.size_mm,
            px_per_mm: self.px_per_mm,
            size_px: self.size_px,
            keypoints,
            descriptors,
            preprocess: self.preprocess,
            appearance,
        })
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, CatalogError> {
    let text = std::fs::read_to_string(path).map_err(|source| CatalogError::Io {
        action: "reading",
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| CatalogError::Corrupt { path: path.to_path_buf(), message: e.to_string() })
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), CatalogError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| CatalogError::Corrupt { path: path.to_path_buf(), message: e.to_string() })?;
    std::fs::write(path, text + "\n").map_err(|source| CatalogError::Io {
        action: "writing",
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trip() {
        let d = [0x0123_4567_89ab_cdef, u64::MAX, 0, 42];
        let text = descriptor_to_hex(&d);
        assert_eq!(text.len(), 64);
        assert_eq!(descriptor_from_hex(&text), Some(d));
        assert_eq!(descriptor_from_hex("xyz"), None);
        assert_eq!(descriptor_from_hex(&"g".repeat(64)), None);
    }
}
