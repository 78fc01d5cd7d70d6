//! Triangle meshes of solids: STL in and out (binary or ASCII, via `stl_io`) and the mass
//! properties of the closed solid they bound, from signed tetrahedron volumes: with `o` any
//! reference point, each triangle `(a, b, c)` spans `V_i = (a−o)·((b−o)×(c−o))/6` with centroid
//! `(o+a+b+c)/4`; `V = ΣV_i` and the centre of mass (uniform density) is `ΣV_i·c_i / V`.
//!
//! The surface must be closed for that to hold: its vector area `Σ(b−a)×(c−a)/2` is zero exactly
//! when the volume does not depend on `o`. A mesh whose vector area exceeds
//! [`CLOSED_TOLERANCE`] of its total area is refused, as is one wound inwards (negative volume).

use crate::CadError;
use sightline_geometry::{Point3, Vector3};
use std::path::Path;

/// Largest |vector area| / area accepted as closed. An STL's `f32` rounding leaves about 1e-7
/// (relative); a missing triangle of a 1000-triangle mesh leaves about 1e-3.
pub const CLOSED_TOLERANCE: f64 = 1e-5;

/// A triangle mesh, counter-clockwise seen from outside, with the name errors call it by.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    name: String,
    vertices: Vec<Point3>,
    triangles: Vec<[u32; 3]>,
}

/// Volume and centre of mass of the solid a closed mesh bounds (uniform density).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Volume, mesh units cubed (positive).
    pub volume: f64,
    /// Centre of mass, object frame.
    pub centre_of_mass: Point3,
}

impl Mesh {
    /// A mesh from vertices and triangles; refuses no triangles, vertex indices out of range and
    /// non-finite vertices, naming the mesh `name`.
    pub fn new(name: impl Into<String>, vertices: Vec<Point3>, triangles: Vec<[u32; 3]>) -> Result<Self, CadError> {
        let name = name.into();
        if triangles.is_empty() {
            return Err(CadError::Empty { mesh: name });
        }
        if let Some((index, v)) = vertices.iter().enumerate().find(|(_, v)| !v.coords.iter().all(|c| c.is_finite())) {
            return Err(CadError::NonFiniteVertex { mesh: name, index, vertex: [v.x, v.y, v.z] });
        }
        for (triangle, t) in triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&i| i as usize >= vertices.len()) {
                return Err(CadError::VertexOutOfRange { mesh: name, triangle, vertex, vertices: vertices.len() });
            }
        }
        Ok(Self { name, vertices, triangles })
    }

    /// Reads a binary or ASCII STL file (coordinates in the file's units).
    pub fn read_stl(path: &Path) -> Result<Self, CadError> {
        let io = |source| CadError::Io { action: "reading", path: path.to_path_buf(), source };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let stl = stl_io::read_stl(&mut file).map_err(io)?;
        let vertices = stl.vertices.iter().map(|v| Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)).collect();
        let triangles = stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
        Self::new(path.display().to_string(), vertices, triangles)
    }

    /// Writes the mesh as a binary STL (`f32` coordinates, facet normals from the winding).
    pub fn write_stl(&self, path: &Path) -> Result<(), CadError> {
        let io = |source| CadError::Io { action: "writing", path: path.to_path_buf(), source };
        let vertex = |p: &Point3| stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32]);
        let triangles: Vec<stl_io::Triangle> = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                let n = (b - a).cross(&(c - a)).try_normalize(0.0).unwrap_or_else(Vector3::zeros);
                stl_io::Triangle {
                    normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                    vertices: [vertex(&a), vertex(&b), vertex(&c)],
                }
            })
            .collect();
        let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
        stl_io::write_stl(&mut file, triangles.iter()).map_err(io)?;
        std::io::Write::flush(&mut file).map_err(io)
    }

    /// The name errors call the mesh by (its file for a mesh read from one).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The vertices, object frame.
    pub fn vertices(&self) -> &[Point3] {
        &self.vertices
    }

    /// The triangles, as vertex indices.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Diagonal of the axis-aligned box around the vertices the triangles use: the length that
    /// relative tolerances are scaled by.
    pub fn diameter(&self) -> f64 {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in self.triangles.iter().flatten().map(|&i| self.vertices[i as usize]) {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        (hi - lo).norm()
    }

    /// Volume and centre of mass of the closed solid (module doc); refuses an open surface, one
    /// wound inwards and one that bounds no volume.
    pub fn mass_properties(&self) -> Result<MassProperties, CadError> {
        let diameter = self.diameter();
        // Reference point at a vertex keeps the terms small for a mesh far from its origin.
        let o = self.vertices[self.triangles[0][0] as usize];
        let (mut volume, mut moment) = (0.0, Vector3::zeros());
        let (mut area, mut vector_area) = (0.0, Vector3::zeros());
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices[i as usize] - o);
            let cross = (b - a).cross(&(c - a));
            area += 0.5 * cross.norm();
            vector_area += 0.5 * cross;
            let v = a.dot(&b.cross(&c)) / 6.0;
            volume += v;
            moment += v * (a + b + c) / 4.0;
        }
        if area <= 0.0 || diameter <= 0.0 {
            return Err(CadError::Degenerate {
                mesh: self.name.clone(),
                reason: "every triangle has zero area".into(),
            });
        }
        let open_fraction = vector_area.norm() / area;
        if open_fraction > CLOSED_TOLERANCE {
            return Err(CadError::NotClosed { mesh: self.name.clone(), open_fraction, tolerance: CLOSED_TOLERANCE });
        }
        // A closed surface of area A encloses at most A^1.5/(6√π) (a sphere); one enclosing a
        // billionth of that is flat.
        if volume.abs() <= 1e-9 * area.powf(1.5) {
            return Err(CadError::Degenerate {
                mesh: self.name.clone(),
                reason: format!("encloses no volume ({volume:.3e} for an area of {area:.3e})"),
            });
        }
        if volume < 0.0 {
            return Err(CadError::InsideOut { mesh: self.name.clone(), volume });
        }
        Ok(MassProperties { volume, centre_of_mass: o + moment / volume })
    }
}
