//! Ray casting over the scene's primitives: exact ray–primitive intersections in each object's
//! local frame, a BVH over the objects' world boxes, and a BVH over each mesh's triangles
//! (Möller–Trumbore). Infinite planes are tested on every ray, outside the BVH.

use crate::SimError;
use crate::bvh::{Aabb, Bvh, RayInv};
use crate::desc::{MeshSource, SceneDesc, Shape};
use nalgebra::{Isometry3, Matrix3};
use sightline_geometry::polygon::inside_even_odd;
use sightline_geometry::{Point3, Vector3};
use std::sync::Arc;

/// Smallest accepted hit distance, metres (self-intersection guard).
pub(crate) const T_MIN: f64 = 1e-7;

/// Where a ray met a surface.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// World point.
    pub point: Point3,
    /// World unit normal, turned to face the ray's origin.
    pub normal: Vector3,
    /// Texture coordinates.
    pub uv: [f64; 2],
    /// Metres covered by one unit of u and of v (for texture filtering).
    pub uv_extent: [f64; 2],
    /// Index of the object hit.
    pub object: u32,
}

#[derive(Debug, Clone, Copy)]
struct LocalHit {
    t: f64,
    normal: Vector3,
    uv: [f64; 2],
    uv_extent: [f64; 2],
}

/// A hit before its surface is evaluated: the distance, which part of the primitive (box axis,
/// cylinder side or cap, prism face, mesh triangle) and what that part needs to give its normal
/// and uv later (a prism wall's edge and position along it, a mesh triangle's barycentrics).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    t: f64,
    part: u32,
    aux: [f64; 3],
}

/// A triangle mesh with its own BVH.
#[derive(Debug, Clone)]
pub(crate) struct Mesh {
    vertices: Vec<Point3>,
    triangles: Vec<[u32; 3]>,
    normals: Option<Vec<Vector3>>,
    bvh: Bvh,
    bounds: Aabb,
}

impl Mesh {
    pub fn new(vertices: Vec<Point3>, triangles: Vec<[u32; 3]>, smooth: bool) -> Result<Self, SimError> {
        let n = vertices.len() as u32;
        if let Some(bad) = triangles.iter().find(|t| t.iter().any(|&i| i >= n)) {
            return Err(SimError::InvalidScene(format!("mesh triangle {bad:?} refers past {n} vertices")));
        }
        if triangles.is_empty() {
            return Err(SimError::InvalidScene("mesh has no triangles".to_string()));
        }
        let boxes: Vec<Aabb> =
            triangles.iter().map(|t| Aabb::from_points(t.iter().map(|&i| &vertices[i as usize]))).collect();
        let bvh = Bvh::build(&boxes);
        let bounds = Aabb::from_points(vertices.iter());
        let normals = smooth.then(|| {
            let mut acc = vec![Vector3::zeros(); vertices.len()];
            for t in &triangles {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                let face = (b - a).cross(&(c - a)); // area-weighted
                for &i in t {
                    acc[i as usize] += face;
                }
            }
            acc.into_iter().map(|v| v.try_normalize(1e-30).unwrap_or(Vector3::z())).collect()
        });
        Ok(Self { vertices, triangles, normals, bvh, bounds })
    }

    /// Reads a binary or ASCII STL file.
    pub fn from_stl(path: &std::path::Path, scale: f64) -> Result<Self, SimError> {
        let mut file = std::fs::File::open(path).map_err(|source| SimError::Io {
            action: "reading",
            path: path.into(),
            source,
        })?;
        let stl =
            stl_io::read_stl(&mut file).map_err(|e| SimError::Parse { path: path.into(), reason: e.to_string() })?;
        let vertices = stl
            .vertices
            .iter()
            .map(|v| Point3::new(v[0] as f64 * scale, v[1] as f64 * scale, v[2] as f64 * scale))
            .collect();
        let triangles = stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
        Self::new(vertices, triangles, false)
    }

    fn candidate(&self, o: &Point3, d: &Vector3, t_max: f64) -> Option<Candidate> {
        let ray = RayInv::new(o, d);
        let mut bary = (0.0, 0.0);
        let (tri, t) = self.bvh.closest(&ray, t_max, |prim, tmax| {
            let [a, b, c] = self.triangles[prim as usize].map(|i| self.vertices[i as usize]);
            let (t, u, v) = moller_trumbore(o, d, &a, &b, &c)?;
            (t < tmax).then(|| {
                bary = (u, v);
                t
            })
        })?;
        // `bary` holds the last accepted candidate, which is the closest: candidates are only
        // accepted when closer than every earlier one.
        Some(Candidate { t, part: tri, aux: [bary.0, bary.1, 0.0] })
    }

    /// Normal and uv at the local point `p` of candidate `c` (triangle `c.part`).
    fn surface(&self, p: &Point3, c: &Candidate) -> LocalHit {
        let [ia, ib, ic] = self.triangles[c.part as usize];
        let normal = match &self.normals {
            Some(ns) => {
                let [u, v, _] = c.aux;
                ns[ia as usize] * (1.0 - u - v) + ns[ib as usize] * u + ns[ic as usize] * v
            }
            None => {
                let [a, b, c] = [ia, ib, ic].map(|i| self.vertices[i as usize]);
                (b - a).cross(&(c - a))
            }
        };
        let ext = [self.bounds.max[0] - self.bounds.min[0], self.bounds.max[1] - self.bounds.min[1]];
        let uv = [(p.x - self.bounds.min[0]) / ext[0].max(1e-9), (self.bounds.max[1] - p.y) / ext[1].max(1e-9)];
        LocalHit { t: c.t, normal, uv, uv_extent: ext }
    }

    fn occluded(&self, o: &Point3, d: &Vector3, t_max: f64) -> bool {
        let ray = RayInv::new(o, d);
        self.bvh.any(&ray, t_max, |prim, tmax| {
            let [a, b, c] = self.triangles[prim as usize].map(|i| self.vertices[i as usize]);
            moller_trumbore(o, d, &a, &b, &c).is_some_and(|(t, _, _)| t < tmax)
        })
    }
}

#[inline]
fn moller_trumbore(o: &Point3, d: &Vector3, a: &Point3, b: &Point3, c: &Point3) -> Option<(f64, f64, f64)> {
    let e1 = b - a;
    let e2 = c - a;
    let p = d.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-18 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(&e1);
    let v = d.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(&q) * inv;
    (t > T_MIN).then_some((t, u, v))
}

/// Geometry in compiled form.
#[derive(Debug, Clone)]
enum Geom {
    Plane,
    Quad { hw: f64, hh: f64 },
    Box { half: Vector3 },
    Cylinder { r: f64, hh: f64 },
    Disc { r: f64 },
    Capsule { r: f64, hl: f64 },
    Ellipsoid { radii: Vector3 },
    Prism { rings: Vec<Vec<[f64; 2]>>, thickness: f64, min: [f64; 2], max: [f64; 2] },
    Mesh(Arc<Mesh>),
}

#[derive(Debug, Clone)]
struct Object {
    geom: Geom,
    world_from_object: Isometry3<f64>,
    /// `object_from_world` as a matrix and translation (cheaper to apply than a quaternion).
    rot: Matrix3<f64>,
    trans: Vector3,
}

impl Object {
    #[inline]
    fn to_local(&self, origin: &Point3, dir: &Vector3) -> (Point3, Vector3) {
        (Point3::from(self.rot * origin.coords + self.trans), self.rot * dir)
    }
}

/// Ray-castable form of a [`SceneDesc`]'s geometry.
#[derive(Debug, Clone)]
pub(crate) struct Tracer {
    objects: Vec<Object>,
    bvh: Bvh,
    /// Object ids of the bounded objects in BVH primitive order (primitive i → objects[bounded[i]]).
    bounded: Vec<u32>,
    /// Infinite planes: object id, world unit normal n and offset c of the plane n·p = c (tested
    /// in world space: cheaper than moving every ray into the plane's frame).
    planes: Vec<(u32, Vector3, f64)>,
}

impl Tracer {
    /// Compiles the geometry; `meshes` caches loaded STL files by path.
    pub fn new(desc: &SceneDesc) -> Result<Self, SimError> {
        let mut objects = Vec::with_capacity(desc.objects.len());
        for (index, object) in desc.objects.iter().enumerate() {
            if object.material >= desc.materials.len() {
                return Err(SimError::InvalidScene(format!(
                    "object {index} uses material {} but there are {}",
                    object.material,
                    desc.materials.len()
                )));
            }
            let positive = |what: &str, v: f64| {
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(SimError::InvalidScene(format!("object {index}: {what} = {v} must be positive")))
                }
            };
            let geom = match &object.shape {
                Shape::Plane => Geom::Plane,
                Shape::Quad { width, height } => {
                    Geom::Quad { hw: 0.5 * positive("width", *width)?, hh: 0.5 * positive("height", *height)? }
                }
                Shape::Box { size } => Geom::Box {
                    half: Vector3::new(
                        0.5 * positive("size x", size[0])?,
                        0.5 * positive("size y", size[1])?,
                        0.5 * positive("size z", size[2])?,
                    ),
                },
                Shape::Cylinder { radius, height } => {
                    Geom::Cylinder { r: positive("radius", *radius)?, hh: 0.5 * positive("height", *height)? }
                }
                Shape::Disc { radius } => Geom::Disc { r: positive("radius", *radius)? },
                Shape::Capsule { radius, length } => {
                    Geom::Capsule { r: positive("radius", *radius)?, hl: 0.5 * length.max(0.0) }
                }
                Shape::Ellipsoid { radii } => Geom::Ellipsoid {
                    radii: Vector3::new(
                        positive("radius x", radii[0])?,
                        positive("radius y", radii[1])?,
                        positive("radius z", radii[2])?,
                    ),
                },
                Shape::Prism { outline, holes, thickness } => {
                    if outline.len() < 3 || holes.iter().any(|h| h.len() < 3) {
                        return Err(SimError::InvalidScene(format!("object {index}: prism rings need ≥ 3 points")));
                    }
                    let mut min = [f64::INFINITY; 2];
                    let mut max = [f64::NEG_INFINITY; 2];
                    for p in outline {
                        for k in 0..2 {
                            min[k] = min[k].min(p[k]);
                            max[k] = max[k].max(p[k]);
                        }
                    }
                    let mut rings = vec![outline.clone()];
                    rings.extend(holes.iter().cloned());
                    Geom::Prism { rings, thickness: positive("thickness", *thickness)?, min, max }
                }
                Shape::Mesh { source, scale } => {
                    let scale = positive("scale", *scale)?;
                    let mesh = match source {
                        MeshSource::Stl { path } => Mesh::from_stl(path, scale)?,
                        MeshSource::Inline { vertices, triangles } => Mesh::new(
                            vertices.iter().map(|v| Point3::new(v[0] * scale, v[1] * scale, v[2] * scale)).collect(),
                            triangles.clone(),
                            true,
                        )?,
                    };
                    Geom::Mesh(Arc::new(mesh))
                }
            };
            let world_from_object = object.world_from_object.0;
            let inv = world_from_object.inverse();
            objects.push(Object {
                geom,
                world_from_object,
                rot: inv.rotation.to_rotation_matrix().into_inner(),
                trans: inv.translation.vector,
            });
        }
        Ok(Self::from_objects(objects))
    }

    fn from_objects(objects: Vec<Object>) -> Self {
        let mut boxes = Vec::new();
        let mut bounded = Vec::new();
        let mut planes = Vec::new();
        for (i, o) in objects.iter().enumerate() {
            match local_bounds(&o.geom) {
                None => {
                    let n = o.world_from_object.transform_vector(&Vector3::z());
                    planes.push((i as u32, n, n.dot(&o.world_from_object.translation.vector)));
                }
                Some(local) => {
                    let mut world = Aabb::EMPTY;
                    for c in local.corners() {
                        world.grow_point(&o.world_from_object.transform_point(&c));
                    }
                    boxes.push(world);
                    bounded.push(i as u32);
                }
            }
        }
        let bvh = Bvh::build(&boxes);
        Self { objects, bvh, bounded, planes }
    }

    /// Closest hit along a unit-direction ray.
    pub fn intersect(&self, origin: &Point3, dir: &Vector3, t_max: f64) -> Option<Hit> {
        let ray = RayInv::new(origin, dir);
        let mut best: Option<(u32, Candidate)> = None;
        let mut t_best = t_max;
        for &(i, n, c) in &self.planes {
            if let Some(t) = plane_t(&n, c, origin, dir)
                && t < t_best
            {
                t_best = t;
                best = Some((i, Candidate { t, part: 0, aux: [0.0; 3] }));
            }
        }
        let mut found: Option<(u32, Candidate)> = None;
        self.bvh.closest(&ray, t_best, |prim, tmax| {
            let i = self.bounded[prim as usize];
            let c = self.candidate(i, origin, dir, tmax)?;
            found = Some((i, c));
            Some(c.t)
        });
        if let Some(f) = found {
            best = Some(f);
        }
        let (i, c) = best?;
        let o = &self.objects[i as usize];
        let (lo, ld) = o.to_local(origin, dir);
        let h = surface_local(&o.geom, &lo, &ld, &c);
        let mut normal = o.world_from_object.transform_vector(&h.normal).try_normalize(1e-30).unwrap_or(-dir);
        if normal.dot(dir) > 0.0 {
            normal = -normal;
        }
        Some(Hit { t: h.t, point: origin + dir * h.t, normal, uv: h.uv, uv_extent: h.uv_extent, object: i })
    }

    /// True when something lies on the ray closer than `t_max`.
    pub fn occluded(&self, origin: &Point3, dir: &Vector3, t_max: f64) -> bool {
        if self.planes.iter().any(|(_, n, c)| plane_t(n, *c, origin, dir).is_some_and(|t| t < t_max)) {
            return true;
        }
        let ray = RayInv::new(origin, dir);
        self.bvh.any(&ray, t_max, |prim, tmax| {
            let i = self.bounded[prim as usize];
            let o = &self.objects[i as usize];
            if let Geom::Mesh(mesh) = &o.geom {
                let (lo, ld) = o.to_local(origin, dir);
                return mesh.occluded(&lo, &ld, tmax);
            }
            self.candidate(i, origin, dir, tmax).is_some()
        })
    }

    /// Object `index`'s nearest hit on the world ray, closer than `t_max`.
    #[inline]
    fn candidate(&self, index: u32, origin: &Point3, dir: &Vector3, t_max: f64) -> Option<Candidate> {
        let o = &self.objects[index as usize];
        let (lo, ld) = o.to_local(origin, dir);
        let c = candidate_local(&o.geom, &lo, &ld, t_max)?;
        (c.t > T_MIN && c.t < t_max).then_some(c)
    }
}

fn local_bounds(geom: &Geom) -> Option<Aabb> {
    let sym = |x: f64, y: f64, z: f64| Aabb { min: [-x, -y, -z], max: [x, y, z] };
    Some(match geom {
        Geom::Plane => return None,
        Geom::Quad { hw, hh } => sym(*hw, *hh, 1e-9),
        Geom::Box { half } => sym(half.x, half.y, half.z),
        Geom::Cylinder { r, hh } => sym(*r, *r, *hh),
        Geom::Disc { r } => sym(*r, *r, 1e-9),
        Geom::Capsule { r, hl } => sym(*r, *r, hl + r),
        Geom::Ellipsoid { radii } => sym(radii.x, radii.y, radii.z),
        Geom::Prism { thickness, min, max, .. } => {
            Aabb { min: [min[0], min[1], 0.0], max: [max[0], max[1], *thickness] }
        }
        Geom::Mesh(m) => m.bounds,
    })
}

/// Distance to the world plane n·p = c along a ray, when above T_MIN.
#[inline]
fn plane_t(n: &Vector3, c: f64, o: &Point3, d: &Vector3) -> Option<f64> {
    let nd = n.dot(d);
    if nd.abs() < 1e-300 {
        return None;
    }
    let t = (c - n.dot(&o.coords)) / nd;
    (t > T_MIN).then_some(t)
}

fn plane_z(o: &Point3, d: &Vector3, z: f64) -> Option<f64> {
    if d.z.abs() < 1e-300 {
        return None;
    }
    let t = (z - o.z) / d.z;
    (t > T_MIN).then_some(t)
}

/// Smallest root above T_MIN of a t² + 2 b t + c = 0.
fn quadratic(a: f64, b: f64, c: f64) -> [Option<f64>; 2] {
    let disc = b * b - a * c;
    if disc < 0.0 || a == 0.0 {
        return [None, None];
    }
    let s = disc.sqrt();
    // Numerically stable pair of roots.
    let q = if b > 0.0 { -(b + s) } else { -(b - s) };
    let (r1, r2) = (q / a, if q != 0.0 { c / q } else { -b / a });
    let (lo, hi) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
    [(lo > T_MIN).then_some(lo), (hi > T_MIN).then_some(hi)]
}

/// Nearest intersection of a local ray with a primitive, closer than `t_max`: the distance and
/// which part was hit, nothing else — most candidates lose to a closer one, so normals and uv
/// are computed by [`surface_local`] for the winner only.
fn candidate_local(geom: &Geom, o: &Point3, d: &Vector3, t_max: f64) -> Option<Candidate> {
    let at = |t: f64| (t < t_max).then_some(Candidate { t, part: 0, aux: [0.0; 3] });
    match geom {
        Geom::Plane => at(plane_z(o, d, 0.0)?),
        Geom::Quad { hw, hh } => {
            let t = plane_z(o, d, 0.0)?;
            let p = o + d * t;
            if p.x.abs() <= *hw && p.y.abs() <= *hh { at(t) } else { None }
        }
        Geom::Disc { r } => {
            let t = plane_z(o, d, 0.0)?;
            let p = o + d * t;
            if p.x * p.x + p.y * p.y <= r * r { at(t) } else { None }
        }
        Geom::Box { half } => {
            let mut t0 = f64::NEG_INFINITY;
            let mut t1 = f64::INFINITY;
            let mut axis0 = 0;
            let mut axis1 = 0;
            for k in 0..3 {
                if d[k].abs() < 1e-300 {
                    if o[k].abs() > half[k] {
                        return None;
                    }
                    continue;
                }
                let inv = 1.0 / d[k];
                let (mut a, mut b) = ((-half[k] - o[k]) * inv, (half[k] - o[k]) * inv);
                if a > b {
                    std::mem::swap(&mut a, &mut b);
                }
                if a > t0 {
                    t0 = a;
                    axis0 = k;
                }
                if b < t1 {
                    t1 = b;
                    axis1 = k;
                }
            }
            if t0 > t1 {
                return None;
            }
            let (t, axis) = if t0 > T_MIN {
                (t0, axis0)
            } else if t1 > T_MIN {
                (t1, axis1)
            } else {
                return None;
            };
            (t < t_max).then_some(Candidate { t, part: axis as u32, aux: [0.0; 3] })
        }
        Geom::Cylinder { r, hh } => {
            let mut best: Option<Candidate> = None;
            let a = d.x * d.x + d.y * d.y;
            if let Some(t) = quadratic(a, o.x * d.x + o.y * d.y, o.x * o.x + o.y * o.y - r * r)
                .into_iter()
                .flatten()
                .find(|t| (o.z + d.z * t).abs() <= *hh)
            {
                best = closer(best, t, t_max, 0, [0.0; 3]);
            }
            for (part, z) in [(1, -*hh), (2, *hh)] {
                if let Some(t) = plane_z(o, d, z) {
                    let p = o + d * t;
                    if p.x * p.x + p.y * p.y <= r * r {
                        best = closer(best, t, t_max, part, [0.0; 3]);
                    }
                }
            }
            best
        }
        Geom::Capsule { r, hl } => {
            let mut best: Option<Candidate> = None;
            let a = d.x * d.x + d.y * d.y;
            if let Some(t) = quadratic(a, o.x * d.x + o.y * d.y, o.x * o.x + o.y * o.y - r * r)
                .into_iter()
                .flatten()
                .find(|t| (o.z + d.z * t).abs() <= *hl)
            {
                best = closer(best, t, t_max, 0, [0.0; 3]);
            }
            for (part, zc) in [(1, -*hl), (2, *hl)] {
                let oc = Vector3::new(o.x, o.y, o.z - zc);
                for t in quadratic(d.norm_squared(), oc.dot(d), oc.norm_squared() - r * r).into_iter().flatten() {
                    let pz = o.z + d.z * t;
                    if (pz - zc) * zc.signum() >= 0.0 || *hl == 0.0 {
                        best = closer(best, t, t_max, part, [zc, 0.0, 0.0]);
                    }
                }
            }
            best
        }
        Geom::Ellipsoid { radii } => {
            let os = Vector3::new(o.x / radii.x, o.y / radii.y, o.z / radii.z);
            let ds = Vector3::new(d.x / radii.x, d.y / radii.y, d.z / radii.z);
            at(quadratic(ds.norm_squared(), os.dot(&ds), os.norm_squared() - 1.0).into_iter().flatten().next()?)
        }
        Geom::Prism { rings, thickness, .. } => {
            let mut best: Option<Candidate> = None;
            for (part, z) in [(0, 0.0), (1, *thickness)] {
                if let Some(t) = plane_z(o, d, z)
                    && t < t_max
                    && best.is_none_or(|b| t < b.t)
                {
                    let p = o + d * t;
                    if inside_even_odd(rings, [p.x, p.y]) {
                        best = Some(Candidate { t, part, aux: [0.0; 3] });
                    }
                }
            }
            // Side walls: every edge of every ring is a vertical rectangle.
            for ring in rings {
                for i in 0..ring.len() {
                    let a = ring[i];
                    let b = ring[(i + 1) % ring.len()];
                    let e = [b[0] - a[0], b[1] - a[1]];
                    let denom = d.x * e[1] - d.y * e[0];
                    if denom.abs() < 1e-300 {
                        continue;
                    }
                    let w = [a[0] - o.x, a[1] - o.y];
                    let t = (w[0] * e[1] - w[1] * e[0]) / denom;
                    let s = (w[0] * d.y - w[1] * d.x) / denom;
                    if !(0.0..=1.0).contains(&s) || t <= T_MIN || t >= t_max || best.is_some_and(|h| t >= h.t) {
                        continue;
                    }
                    let z = o.z + t * d.z;
                    if (0.0..=*thickness).contains(&z) {
                        best = Some(Candidate { t, part: 2, aux: [e[0], e[1], s] });
                    }
                }
            }
            best
        }
        Geom::Mesh(mesh) => mesh.candidate(o, d, t_max),
    }
}

/// `best` or the hit at `t` if that is closer and below `t_max`.
#[inline]
fn closer(best: Option<Candidate>, t: f64, t_max: f64, part: u32, aux: [f64; 3]) -> Option<Candidate> {
    if t < t_max && best.is_none_or(|b| t < b.t) { Some(Candidate { t, part, aux }) } else { best }
}

/// Normal and texture coordinates of the winning candidate `c` of a local ray.
fn surface_local(geom: &Geom, o: &Point3, d: &Vector3, c: &Candidate) -> LocalHit {
    let t = c.t;
    let p = o + d * t;
    let (normal, uv, uv_extent) = match geom {
        Geom::Plane => (Vector3::z(), [p.x - fast_floor(p.x), -p.y - fast_floor(-p.y)], [1.0, 1.0]),
        Geom::Quad { hw, hh } => {
            (Vector3::z(), [(p.x + hw) / (2.0 * hw), (hh - p.y) / (2.0 * hh)], [2.0 * hw, 2.0 * hh])
        }
        Geom::Disc { r } => (Vector3::z(), [(p.x + r) / (2.0 * r), (r - p.y) / (2.0 * r)], [2.0 * r, 2.0 * r]),
        Geom::Box { half } => {
            let axis = c.part as usize;
            let mut normal = Vector3::zeros();
            normal[axis] = p[axis].signum();
            // Face uv: the two other axes, texture up along the next axis.
            let (ua, va) = match axis {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let uv = [(p[ua] + half[ua]) / (2.0 * half[ua]), (half[va] - p[va]) / (2.0 * half[va])];
            (normal, uv, [2.0 * half[ua], 2.0 * half[va]])
        }
        Geom::Cylinder { r, hh } => match c.part {
            0 => {
                let u = p.y.atan2(p.x) / std::f64::consts::TAU + 0.5;
                (Vector3::new(p.x, p.y, 0.0), [u, (hh - p.z) / (2.0 * hh)], [std::f64::consts::TAU * r, 2.0 * hh])
            }
            part => (
                Vector3::new(0.0, 0.0, if part == 1 { -1.0 } else { 1.0 }),
                [(p.x + r) / (2.0 * r), (r - p.y) / (2.0 * r)],
                [2.0 * r, 2.0 * r],
            ),
        },
        Geom::Capsule { r, hl } => {
            let normal = match c.part {
                0 => Vector3::new(p.x, p.y, 0.0),
                _ => Vector3::new(p.x, p.y, p.z - c.aux[0]),
            };
            let u = p.y.atan2(p.x) / std::f64::consts::TAU + 0.5;
            let len = 2.0 * (hl + r);
            (normal, [u, (hl + r - p.z) / len], [std::f64::consts::TAU * r, len])
        }
        Geom::Ellipsoid { radii } => {
            let normal = Vector3::new(p.x / (radii.x * radii.x), p.y / (radii.y * radii.y), p.z / (radii.z * radii.z));
            let u = p.y.atan2(p.x) / std::f64::consts::TAU + 0.5;
            let v = 0.5 - (p.z / radii.z).clamp(-1.0, 1.0).asin() / std::f64::consts::PI;
            (normal, [u, v], [std::f64::consts::TAU * radii.x, 2.0 * radii.z])
        }
        Geom::Prism { thickness, min, max, .. } => match c.part {
            2 => {
                let [ex, ey, s] = c.aux;
                let len = (ex * ex + ey * ey).sqrt();
                (Vector3::new(ey, -ex, 0.0), [s, (thickness - p.z) / thickness], [len, *thickness])
            }
            part => {
                let ext = [max[0] - min[0], max[1] - min[1]];
                (
                    Vector3::new(0.0, 0.0, if part == 1 { 1.0 } else { -1.0 }),
                    [(p.x - min[0]) / ext[0], (max[1] - p.y) / ext[1]],
                    ext,
                )
            }
        },
        Geom::Mesh(mesh) => return mesh.surface(&p, c),
    };
    LocalHit { t, normal, uv, uv_extent }
}

/// `x.floor()` without the libm call (baseline x86-64 has no rounding instruction); exact for
/// |x| < 2⁶³.
#[inline]
fn fast_floor(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x { i - 1.0 } else { i }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::desc::Material;
    use sightline_geometry::RigidTransform;

    fn scene_with(shape: Shape) -> Tracer {
        let mut desc = SceneDesc::default();
        let m = desc.add_material(Material::matte([0.5; 3]));
        desc.add(shape, m, RigidTransform::from_translation(Vector3::new(0.0, 0.0, 2.0)));
        Tracer::new(&desc).unwrap()
    }

    fn t_along_z(tracer: &Tracer, x: f64, y: f64) -> Option<f64> {
        tracer.intersect(&Point3::new(x, y, 0.0), &Vector3::z(), f64::INFINITY).map(|h| h.t)
    }

    #[test]
    fn primitives_hit_where_expected() {
        let cases: Vec<(Shape, f64)> = vec![
            (Shape::Plane, 2.0),
            (Shape::Quad { width: 1.0, height: 1.0 }, 2.0),
            (Shape::Disc { radius: 0.5 }, 2.0),
            (Shape::Box { size: [1.0, 1.0, 0.4] }, 1.8),
            (Shape::Cylinder { radius: 0.5, height: 0.4 }, 1.8),
            (Shape::Ellipsoid { radii: [0.5, 0.5, 0.3] }, 1.7),
            (Shape::Capsule { radius: 0.2, length: 0.6 }, 1.5),
            (
                Shape::Prism {
                    outline: vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]],
                    holes: vec![],
                    thickness: 0.1,
                },
                2.0,
            ),
        ];
        for (shape, expected) in cases {
            let name = format!("{shape:?}");
            let tracer = scene_with(shape);
            let t = t_along_z(&tracer, 0.0, 0.0).unwrap_or(f64::NAN);
            assert!((t - expected).abs() < 1e-12, "{name}: t = {t}, expected {expected}");
        }
        let tracer = scene_with(Shape::Quad { width: 1.0, height: 1.0 });
        assert!(t_along_z(&tracer, 0.6, 0.0).is_none());
    }

    #[test]
    fn prism_holes_let_rays_through() {
        let square = |h: f64| vec![[-h, -h], [h, -h], [h, h], [-h, h]];
        let tracer = scene_with(Shape::Prism { outline: square(1.0), holes: vec![square(0.2)], thickness: 0.01 });
        assert!(t_along_z(&tracer, 0.0, 0.0).is_none());
        assert!(t_along_z(&tracer, 0.5, 0.0).is_some());
    }

    #[test]
    fn mesh_hits_its_triangles() {
        let shape = Shape::Mesh {
            source: MeshSource::Inline {
                vertices: vec![[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2]],
            },
            scale: 1.0,
        };
        let tracer = scene_with(shape);
        assert!((t_along_z(&tracer, 0.0, 0.0).unwrap_or(0.0) - 2.0).abs() < 1e-12);
        assert!(t_along_z(&tracer, 0.9, 0.9).is_none());
    }
}
