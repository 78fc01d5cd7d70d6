//! Convex hulls: Andrew's monotone chain in 2D, and quickhull in 3D (Barber, Dobkin & Huhdanpaa
//! 1996) with its facets merged into convex polygons.
//!
//! Written here rather than taken from a crate: `chull` (the maintained-looking one) was last
//! released in 2020 and calls its fast hull "non-robust", and `qhull` binds the C library; the
//! stable-pose search needs only a few hundred lines with stated tolerances.
//!
//! Tolerances, relative to the points' bounding-box diagonal `D`: a point is outside a hull
//! triangle when it lies more than [`OUTSIDE_TOLERANCE`]·`D` above its plane (points closer are
//! treated as on the hull and not added); hull triangles whose vertices all lie within the
//! coplanar tolerance (the caller's, e.g. [`crate::poses::COPLANAR_TOLERANCE`]) of one plane
//! form one facet.

use crate::CadError;
use sightline_geometry::{Point3, Vector3};
use std::collections::{HashMap, HashSet};

/// Outside test of quickhull, relative to the bounding-box diagonal: far above `f64` rounding of
/// the plane distances (1e-16) and far below an STL's `f32` resolution (6e-8).
pub const OUTSIDE_TOLERANCE: f64 = 1e-10;

/// Indices of the convex hull of `points`, counter-clockwise, without collinear points (Andrew's
/// monotone chain). Fewer than three distinct points give them as they are.
pub fn convex_hull_2d(points: &[[f64; 2]]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a][0].total_cmp(&points[b][0]).then(points[a][1].total_cmp(&points[b][1])));
    order.dedup_by(|a, b| points[*a] == points[*b]);
    if order.len() < 3 {
        return order;
    }
    let cross = |o: usize, a: usize, b: usize| {
        let (o, a, b) = (points[o], points[a], points[b]);
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<usize> = Vec::with_capacity(2 * order.len());
    for pass in 0..2 {
        let start = hull.len();
        let sweep: Box<dyn Iterator<Item = &usize>> =
            if pass == 0 { Box::new(order.iter()) } else { Box::new(order.iter().rev()) };
        for &q in sweep {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Area of a simple polygon (shoelace), positive when counter-clockwise.
pub fn polygon_area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
}

/// The convex hull of a point set: its triangles, counter-clockwise seen from outside, over the
/// input points' indices.
#[derive(Debug, Clone)]
pub struct ConvexHull {
    points: Vec<Point3>,
    triangles: Vec<[usize; 3]>,
    diameter: f64,
}

/// One face of a convex hull: the convex polygon of its coplanar triangles.
#[derive(Debug, Clone)]
pub struct Facet {
    /// Unit outward normal.
    pub normal: Vector3,
    /// Plane offset: `normal · x = offset` on the facet, `< offset` inside the hull.
    pub offset: f64,
    /// The polygon's corners (indices into [`ConvexHull::points`]), counter-clockwise seen from
    /// outside, without collinear points.
    pub corners: Vec<usize>,
    /// Area, units squared.
    pub area: f64,
}

/// A hull triangle during construction.
struct Face {
    v: [usize; 3],
    normal: Vector3,
    offset: f64,
    outside: Vec<usize>,
    alive: bool,
}

impl Face {
    fn new(points: &[Point3], v: [usize; 3]) -> Self {
        let [a, b, c] = v.map(|i| points[i]);
        let normal = (b - a).cross(&(c - a)).normalize();
        Self { v, normal, offset: normal.dot(&a.coords), outside: Vec::new(), alive: true }
    }

    fn height(&self, p: &Point3) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }

    fn edges(&self) -> [(usize, usize); 3] {
        let [a, b, c] = self.v;
        [(a, b), (b, c), (c, a)]
    }
}

impl ConvexHull {
    /// The hull of `points` (quickhull); refuses fewer than four points, non-finite ones, and
    /// points that span no volume, naming the set `name`.
    pub fn new(name: &str, points: Vec<Point3>) -> Result<Self, CadError> {
        let degenerate = |reason: &str| CadError::Degenerate { mesh: name.to_string(), reason: reason.to_string() };
        if let Some((index, v)) = points.iter().enumerate().find(|(_, v)| !v.coords.iter().all(|c| c.is_finite())) {
            return Err(CadError::NonFiniteVertex { mesh: name.to_string(), index, vertex: [v.x, v.y, v.z] });
        }
        if points.len() < 4 {
            return Err(degenerate("fewer than four points"));
        }
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &points {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        let diameter = (hi - lo).norm();
        let eps = OUTSIDE_TOLERANCE * diameter;
        // Initial tetrahedron: two extreme points, the farthest from their line, the farthest from
        // their plane.
        let farthest = |score: &dyn Fn(&Point3) -> f64| {
            (0..points.len()).max_by(|&a, &b| score(&points[a]).total_cmp(&score(&points[b]))).unwrap_or(0)
        };
        let p0 = farthest(&|p| -p.x);
        let p1 = farthest(&|p| (p - points[p0]).norm());
        let axis = (points[p1] - points[p0]).try_normalize(0.0).ok_or_else(|| degenerate("all points coincide"))?;
        let off_line = |p: &Point3| {
            let d = p - points[p0];
            (d - axis * axis.dot(&d)).norm()
        };
        let p2 = farthest(&off_line);
        if off_line(&points[p2]) <= eps {
            return Err(degenerate("all points on a line"));
        }
        let plane_normal = (points[p1] - points[p0]).cross(&(points[p2] - points[p0])).normalize();
        let p3 = farthest(&|p| plane_normal.dot(&(p - points[p0])).abs());
        let lift = plane_normal.dot(&(points[p3] - points[p0]));
        if lift.abs() <= eps {
            return Err(degenerate("all points on a plane"));
        }
        let (a, b) = if lift > 0.0 { (p1, p0) } else { (p0, p1) };
        let mut faces: Vec<Face> =
            [[a, b, p2], [a, p3, b], [b, p3, p2], [a, p2, p3]].into_iter().map(|v| Face::new(&points, v)).collect();
        let mut edge_face: HashMap<(usize, usize), usize> = HashMap::new();
        for (f, face) in faces.iter().enumerate() {
            for e in face.edges() {
                edge_face.insert(e, f);
            }
        }
        let seeds = [p0, p1, p2, p3];
        for i in (0..points.len()).filter(|i| !seeds.contains(i)) {
            assign_outside(&points, &mut faces, 0..4, i, eps);
        }
        while let Some(f) = faces.iter().position(|face| face.alive && !face.outside.is_empty()) {
            let apex = *faces[f]
                .outside
                .iter()
                .max_by(|&&a, &&b| faces[f].height(&points[a]).total_cmp(&faces[f].height(&points[b])))
                .unwrap_or(&faces[f].outside[0]);
            // Visible region: faces reachable from `f` across edges that see the apex.
            let mut visible = vec![f];
            let mut seen: HashSet<usize> = HashSet::from([f]);
            let mut k = 0;
            while k < visible.len() {
                for (u, v) in faces[visible[k]].edges() {
                    if let Some(&g) = edge_face.get(&(v, u))
                        && !seen.contains(&g)
                        && faces[g].height(&points[apex]) > eps
                    {
                        seen.insert(g);
                        visible.push(g);
                    }
                }
                k += 1;
            }
            let horizon: Vec<(usize, usize)> = visible
                .iter()
                .flat_map(|&g| faces[g].edges())
                .filter(|&(u, v)| edge_face.get(&(v, u)).is_none_or(|g| !seen.contains(g)))
                .collect();
            let mut orphans = Vec::new();
            for &g in &visible {
                faces[g].alive = false;
                orphans.append(&mut faces[g].outside);
                for e in faces[g].edges() {
                    if edge_face.get(&e) == Some(&g) {
                        edge_face.remove(&e);
                    }
                }
            }
            let first_new = faces.len();
            for (u, v) in horizon {
                let face = Face::new(&points, [u, v, apex]);
                for e in face.edges() {
                    edge_face.insert(e, faces.len());
                }
                faces.push(face);
            }
            let new_faces = first_new..faces.len();
            for i in orphans.into_iter().filter(|&i| i != apex) {
                assign_outside(&points, &mut faces, new_faces.clone(), i, eps);
            }
        }
        let triangles = faces.into_iter().filter(|f| f.alive).map(|f| f.v).collect();
        Ok(Self { points, triangles, diameter })
    }

    /// The points the hull was built from (hull triangles and facets index into them).
    pub fn points(&self) -> &[Point3] {
        &self.points
    }

    /// The hull triangles, counter-clockwise seen from outside.
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// Bounding-box diagonal of the points.
    pub fn diameter(&self) -> f64 {
        self.diameter
    }

    /// The hull's facets: triangles whose vertices all lie within `coplanar_tolerance`·diameter
    /// of one plane merged into one convex polygon (grown across shared edges from the largest
    /// triangle first, each facet keeping the plane of its largest triangle).
    pub fn facets(&self, coplanar_tolerance: f64) -> Vec<Facet> {
        let tol = coplanar_tolerance * self.diameter;
        let planes: Vec<(Vector3, f64, f64)> = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.points[i]);
                let cross = (b - a).cross(&(c - a));
                let n = cross.normalize();
                (n, n.dot(&a.coords), 0.5 * cross.norm())
            })
            .collect();
        let mut edge_triangle: HashMap<(usize, usize), usize> = HashMap::new();
        for (k, t) in self.triangles.iter().enumerate() {
            for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                edge_triangle.insert(e, k);
            }
        }
        let mut by_area: Vec<usize> = (0..self.triangles.len()).collect();
        by_area.sort_by(|&a, &b| planes[b].2.total_cmp(&planes[a].2));
        let mut taken = vec![false; self.triangles.len()];
        let mut facets = Vec::new();
        for seed in by_area {
            if taken[seed] {
                continue;
            }
            let (normal, offset, _) = planes[seed];
            let on_plane =
                |t: &[usize; 3]| t.iter().all(|&i| (normal.dot(&self.points[i].coords) - offset).abs() <= tol);
            taken[seed] = true;
            let mut members = vec![seed];
            let mut k = 0;
            while k < members.len() {
                let t = self.triangles[members[k]];
                for (u, v) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    if let Some(&g) = edge_triangle.get(&(v, u))
                        && !taken[g]
                        && planes[g].0.dot(&normal) > 0.0
                        && on_plane(&self.triangles[g])
                    {
                        taken[g] = true;
                        members.push(g);
                    }
                }
                k += 1;
            }
            let mut vertices: Vec<usize> = members.iter().flat_map(|&m| self.triangles[m]).collect();
            vertices.sort_unstable();
            vertices.dedup();
            let (e1, e2) = plane_basis(&normal);
            let flat: Vec<[f64; 2]> =
                vertices.iter().map(|&i| [e1.dot(&self.points[i].coords), e2.dot(&self.points[i].coords)]).collect();
            let order = convex_hull_2d(&flat);
            let polygon: Vec<[f64; 2]> = order.iter().map(|&j| flat[j]).collect();
            facets.push(Facet {
                normal,
                offset,
                corners: order.iter().map(|&j| vertices[j]).collect(),
                area: polygon_area(&polygon),
            });
        }
        facets
    }
}

/// Puts point `i` in the outside set of the new face (among `candidates`) it lies highest above,
/// if any lies more than `eps` below it.
fn assign_outside(points: &[Point3], faces: &mut [Face], candidates: std::ops::Range<usize>, i: usize, eps: f64) {
    let best = candidates
        .map(|f| (f, faces[f].height(&points[i])))
        .filter(|&(_, h)| h > eps)
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((f, _)) = best {
        faces[f].outside.push(i);
    }
}

/// An orthonormal basis `(e1, e2)` of the plane with unit normal `n`, with `e1 × e2 = n` (so
/// counter-clockwise in the basis is counter-clockwise seen from the side `n` points to).
pub fn plane_basis(n: &Vector3) -> (Vector3, Vector3) {
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = helper.cross(n).normalize();
    (e1, n.cross(&e1))
}
