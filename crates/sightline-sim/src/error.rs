use std::path::PathBuf;
use thiserror::Error;

/// Errors of the simulator; each names the offending key, value or file.
#[derive(Debug, Error)]
pub enum SimError {
    /// A cell name that is not one of `labware`, `door`, `belt`, `sheet`.
    #[error("unknown cell {name:?}: expected one of labware, door, belt, sheet")]
    UnknownCell {
        /// The name given.
        name: String,
    },
    /// An override key that the cell's configuration does not have.
    #[error("unknown key {key:?} for the {cell} cell; valid keys: {valid}")]
    UnknownKey {
        /// The cell.
        cell: &'static str,
        /// The key given.
        key: String,
        /// Comma-separated valid keys.
        valid: String,
    },
    /// A value that does not parse or is out of range for its key.
    #[error("bad value {value:?} for {key:?}: {reason}")]
    BadValue {
        /// The key.
        key: String,
        /// The value given.
        value: String,
        /// Why it was refused.
        reason: String,
    },
    /// A scene description that cannot be rendered.
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    /// A file that could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("reading", "writing", "creating").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A file whose contents could not be parsed.
    #[error("parsing {path}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// An error of the geometry core.
    #[error(transparent)]
    Geometry(#[from] sightline_geometry::GeometryError),
    /// An error of the CAD crate (the shaver's mesh or its STL).
    #[error(transparent)]
    Cad(#[from] sightline_cad::CadError),
    /// An error writing the scene folder.
    #[error("scene output: {0}")]
    Scene(String),
}

impl SimError {
    /// Shorthand for [`SimError::BadValue`].
    pub(crate) fn bad(key: &str, value: impl ToString, reason: impl ToString) -> Self {
        Self::BadValue { key: key.to_string(), value: value.to_string(), reason: reason.to_string() }
    }
}
