use std::path::PathBuf;
use thiserror::Error;

/// Errors of the CAD crate; each names the mesh (its file, or the name it was given) or the input.
#[derive(Debug, Error)]
pub enum CadError {
    /// An STL file that could not be opened, read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("reading", "writing").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A mesh with no triangles.
    #[error("mesh {mesh}: no triangles")]
    Empty {
        /// The mesh.
        mesh: String,
    },
    /// A vertex with a NaN or infinite coordinate.
    #[error("mesh {mesh}: vertex {index} is not finite ({vertex:?})")]
    NonFiniteVertex {
        /// The mesh.
        mesh: String,
        /// Index of the vertex.
        index: usize,
        /// Its coordinates.
        vertex: [f64; 3],
    },
    /// A triangle naming a vertex the mesh does not have.
    #[error("mesh {mesh}: triangle {triangle} names vertex {vertex}, but there are {vertices} vertices")]
    VertexOutOfRange {
        /// The mesh.
        mesh: String,
        /// Index of the triangle.
        triangle: usize,
        /// The vertex index it names.
        vertex: u32,
        /// How many vertices the mesh has.
        vertices: usize,
    },
    /// A mesh whose points span no volume (all on a point, a line or a plane).
    #[error("mesh {mesh}: degenerate, {reason}")]
    Degenerate {
        /// The mesh.
        mesh: String,
        /// What is degenerate.
        reason: String,
    },
    /// A surface that does not close a solid: its vector area (zero for a closed surface) is too
    /// large a fraction of its area.
    #[error(
        "mesh {mesh}: not a closed surface (vector area {open_fraction:.2e} of the total area, at most {tolerance:.0e} allowed): holes or unmatched triangles"
    )]
    NotClosed {
        /// The mesh.
        mesh: String,
        /// |Σ vector area| / Σ area.
        open_fraction: f64,
        /// The largest fraction accepted.
        tolerance: f64,
    },
    /// A closed surface whose triangles are wound inwards (negative signed volume).
    #[error("mesh {mesh}: signed volume {volume:.3e} is negative: triangles are wound clockwise seen from outside")]
    InsideOut {
        /// The mesh.
        mesh: String,
        /// The signed volume, mesh units cubed.
        volume: f64,
    },
    /// A point of interest, tolerance or other number that is not usable.
    #[error("bad {what} {value}: {reason}")]
    BadInput {
        /// Which input.
        what: &'static str,
        /// Its value, as given.
        value: String,
        /// Why it was refused.
        reason: &'static str,
    },
}
