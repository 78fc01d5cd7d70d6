use thiserror::Error;

/// Errors of the applications: unusable input, named.
#[derive(Debug, Error)]
pub enum TaskError {
    /// A target kind the application does not know (`LOCATE sprocket 3`).
    #[error("unknown target kind {kind:?} (known: {known})")]
    UnknownKind {
        /// The kind asked for.
        kind: String,
        /// The kinds this application knows, comma-separated.
        known: String,
    },
    /// A target id the catalog does not hold.
    #[error("unknown {kind} id {id} (catalog has: {known})")]
    UnknownId {
        /// The kind.
        kind: String,
        /// The id asked for.
        id: u32,
        /// Ids the catalog has, comma-separated.
        known: String,
    },
    /// The frame lacks something the application needs (depth, a camera).
    #[error("frame {index}: {what}")]
    BadFrame {
        /// Frame index.
        index: usize,
        /// What is missing or wrong.
        what: String,
    },
    /// A configuration, catalog or layout that cannot be used.
    #[error("{source_name}: {message}")]
    BadInput {
        /// The file or input name.
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// A geometry failure on the way.
    #[error(transparent)]
    Geometry(#[from] sightline_geometry::GeometryError),
    /// A scene file problem.
    #[error(transparent)]
    Scene(#[from] sightline_scene::SceneError),
}
