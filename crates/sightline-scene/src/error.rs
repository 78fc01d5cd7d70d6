use std::path::PathBuf;
use thiserror::Error;

/// Errors reading or writing scenes; every variant names the file and what is wrong with it.
#[derive(Debug, Error)]
pub enum SceneError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A JSON file that does not parse or has unknown or missing keys.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said (line, column, key).
        message: String,
    },
    /// A PNG or JPEG that does not decode, or cannot be encoded.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// An image whose size or pixel format is not what the scene says.
    #[error("{}: {message}", path.display())]
    BadImage {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A frame index the scene does not have.
    #[error("scene {} has no frame {index} (it has {count})", scene.display())]
    NoSuchFrame {
        /// The scene folder.
        scene: PathBuf,
        /// Requested index.
        index: usize,
        /// Frames available.
        count: usize,
    },
    /// Geometry that is not usable (a camera with zero focal length, a non-rotation).
    #[error("{}: {source}", path.display())]
    Geometry {
        /// The file.
        path: PathBuf,
        /// The geometry error.
        source: sightline_geometry::GeometryError,
    },
}

impl SceneError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
    pub(crate) fn parse(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::Parse { path: path.into(), message: message.to_string() }
    }
}
