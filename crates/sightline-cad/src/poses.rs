//! Stable resting poses of a rigid part dropped on a flat belt, and the height of its point of
//! interest in each (seed 002: "the distance from the object's lying surface and the POI along the
//! z axis is measured in a CAD software platform for the n different poses").
//!
//! A part at rest on a plane touches it with a facet of its convex hull; the rest is stable when
//! the centre of mass, projected along the facet's normal, falls strictly inside the facet
//! (margin above [`COPLANAR_TOLERANCE`]·D, D the hull's bounding-box diagonal). Coplanar hull
//! triangles are merged first (within [`COPLANAR_TOLERANCE`]·D of one plane).
//!
//! Ranking, by the quasi-static landing probability (Goldberg et al. 1999, "Part pose statistics:
//! estimators and experiments"): a part released in a uniformly random orientation first lands on
//! the facet its centre-of-mass ray hits, with probability the facet's solid angle seen from the
//! centre of mass over 4π (Van Oosterom & Strackee 1983 per fan triangle); on an unstable facet
//! it topples across the edge that the segment from the facet's centroid to the projected centre
//! of mass crosses, onto the neighbouring facet (the centre of mass drops with each topple, so the
//! chain ends on a stable facet). A pose's probability is the sum over the facets that end on it.
//!
//! Classes: poses equivalent under the part's symmetry have the same resting signature — centre
//! of mass height, point-of-interest height, contact area and footprint area (the belt-plane
//! hull of the posed part) — and are merged when every entry agrees within
//! [`ClassOptions::symmetry_tolerance`]·D (lengths) or ·D² (areas). A curved surface exported as
//! facets rests on whichever of two neighbouring facets its centre of mass is nearer over: with
//! [`ClassOptions::rocking_deg`] set, stable facets sharing an edge whose normals differ by at
//! most that angle are one rest (off by default: on a true polyhedron they are two). Classes are
//! the connected sets under both; each keeps its most probable pose as representative and the
//! sum of its members' probabilities.

use crate::hull::{ConvexHull, Facet, convex_hull_2d, plane_basis, polygon_area};
use crate::{CadError, Mesh};
use nalgebra::UnitQuaternion;
use sightline_geometry::polygon::signed_edge_distance;
use sightline_geometry::{Point3, RigidTransform, Vector3};
use std::collections::HashMap;

/// Facet merging and strict-inside margin, relative to the hull's diagonal: 1e-6·D is 0.1 µm on
/// a 125 mm part, above an STL's `f32` rounding (about 4e-8·D) and far below any real chamfer.
pub const COPLANAR_TOLERANCE: f64 = 1e-6;

/// How stable poses are merged into classes (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassOptions {
    /// Signature tolerance relative to the hull's diagonal D. The default, 1e-5·D (1.25 µm on a
    /// 125 mm part), absorbs `f32` rounding of mirrored vertices, not a real difference in
    /// resting height.
    pub symmetry_tolerance: f64,
    /// Largest angle between the normals of two stable facets sharing an edge for them to be one
    /// rest, degrees; 0 (the default) merges by symmetry alone. Set it to about the tessellation's
    /// angular step for a part whose curved surfaces were exported as facets.
    pub rocking_deg: f64,
}

impl Default for ClassOptions {
    fn default() -> Self {
        Self { symmetry_tolerance: 1e-5, rocking_deg: 0.0 }
    }
}

/// One stable resting pose.
#[derive(Debug, Clone)]
pub struct RestingPose {
    /// Index of the resting facet among [`StablePoses::facets`].
    pub facet: usize,
    /// Belt frame (z up, belt surface z = 0) from object frame: the resting facet on z = 0, the
    /// centre of mass above the belt origin, the yaw the smallest rotation gives (any yaw about z
    /// is the same pose).
    pub belt_from_object: RigidTransform,
    /// Outward normal of the resting facet, object frame (points into the belt).
    pub down: Vector3,
    /// Height of the centre of mass above the belt, mesh units.
    pub com_height: f64,
    /// Height of the point of interest above the belt, mesh units (when one was given).
    pub poi_height: Option<f64>,
    /// Distance from the projected centre of mass to the facet's nearest edge, mesh units: how
    /// far the part must be pushed sideways before it tips.
    pub margin: f64,
    /// Quasi-static probability of ending at rest on this facet.
    pub probability: f64,
    /// Area of the resting facet, units squared.
    pub contact_area: f64,
    /// Area of the posed part's outline seen from above, units squared.
    pub footprint_area: f64,
}

/// Stable poses equivalent under the part's symmetry.
#[derive(Debug, Clone)]
pub struct PoseClass {
    /// The most probable member.
    pub representative: RestingPose,
    /// Every member, the representative first.
    pub members: Vec<RestingPose>,
    /// Sum of the members' probabilities.
    pub probability: f64,
    /// Lowest and highest point-of-interest height among the members (when a POI was given).
    pub poi_height_range: Option<[f64; 2]>,
}

/// The result of [`stable_poses`].
#[derive(Debug, Clone)]
pub struct StablePoses {
    /// The hull the poses rest on.
    pub hull: ConvexHull,
    /// Its facets (coplanar triangles merged).
    pub facets: Vec<Facet>,
    /// Centre of mass, object frame.
    pub centre_of_mass: Point3,
    /// Every stable pose, most probable first.
    pub poses: Vec<RestingPose>,
    /// The classes, most probable first.
    pub classes: Vec<PoseClass>,
}

/// Stable resting poses of `mesh` (module doc), with the height of `poi` (object frame, mesh
/// units) in each when given; poses merged into classes as `options` say.
pub fn stable_poses(mesh: &Mesh, poi: Option<Point3>, options: &ClassOptions) -> Result<StablePoses, CadError> {
    if let Some(p) = poi.filter(|p| !p.coords.iter().all(|c| c.is_finite())) {
        return Err(CadError::BadInput {
            what: "point of interest",
            value: format!("{:?}", [p.x, p.y, p.z]),
            reason: "not finite",
        });
    }
    for (what, value) in [("symmetry tolerance", options.symmetry_tolerance), ("rocking angle", options.rocking_deg)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(CadError::BadInput {
                what, value: value.to_string(), reason: "expected a finite number ≥ 0"
            });
        }
    }
    let com = mesh.mass_properties()?.centre_of_mass;
    let mut used: Vec<u32> = mesh.triangles().iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let hull = ConvexHull::new(mesh.name(), used.iter().map(|&i| mesh.vertices()[i as usize]).collect())?;
    let facets = hull.facets(COPLANAR_TOLERANCE);
    let d = hull.diameter();
    let points = hull.points();

    // Per facet: the centre of mass projected into the facet's plane (2D basis), its polygon, the
    // margin, and the solid angle seen from the centre of mass.
    struct Seen {
        polygon: Vec<[f64; 2]>,
        foot: [f64; 2],
        margin: f64,
        solid_angle: f64,
    }
    let seen: Vec<Seen> = facets
        .iter()
        .map(|f| {
            let (e1, e2) = plane_basis(&f.normal);
            let flat = |p: &Point3| [e1.dot(&p.coords), e2.dot(&p.coords)];
            let polygon: Vec<[f64; 2]> = f.corners.iter().map(|&i| flat(&points[i])).collect();
            let foot = flat(&com);
            let corners: Vec<Vector3> = f.corners.iter().map(|&i| points[i] - com).collect();
            let solid_angle = (1..corners.len().saturating_sub(1))
                .map(|k| triangle_solid_angle(&corners[0], &corners[k], &corners[k + 1]))
                .sum();
            Seen { margin: signed_edge_distance(&polygon, foot), polygon, foot, solid_angle }
        })
        .collect();
    let stable: Vec<bool> = seen.iter().map(|s| s.margin > COPLANAR_TOLERANCE * d).collect();

    // Topple graph: an unstable facet hands its solid angle to the neighbour across the crossed
    // edge (the facet sharing both of the edge's corners).
    let mut corner_facets: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, f) in facets.iter().enumerate() {
        for &c in &f.corners {
            corner_facets.entry(c).or_default().push(k);
        }
    }
    let com_height = |k: usize| facets[k].offset - facets[k].normal.dot(&com.coords);
    let next: Vec<Option<usize>> = (0..facets.len())
        .map(|k| {
            if stable[k] {
                return None;
            }
            let s = &seen[k];
            let n = s.polygon.len();
            let centroid = s.polygon.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n as f64, a[1] + p[1] / n as f64]);
            let edge = (0..n)
                .find(|&i| segments_cross(centroid, s.foot, s.polygon[i], s.polygon[(i + 1) % n]))
                .unwrap_or_else(|| {
                    // The foot lies on the facet's boundary (margin within tolerance): tip across
                    // the nearest edge.
                    (0..n)
                        .min_by(|&a, &b| {
                            let dist =
                                |i: usize| signed_edge_distance(&[s.polygon[i], s.polygon[(i + 1) % n]], s.foot).abs();
                            dist(a).total_cmp(&dist(b))
                        })
                        .unwrap_or(0)
                });
            let (u, v) = (facets[k].corners[edge], facets[k].corners[(edge + 1) % n]);
            let shared = |c: usize| corner_facets.get(&c).into_iter().flatten().copied().filter(move |&g| g != k);
            shared(u)
                .find(|g| facets[*g].corners.contains(&v))
                .or_else(|| shared(u).chain(shared(v)).min_by(|&a, &b| com_height(a).total_cmp(&com_height(b))))
                .filter(|&g| com_height(g) < com_height(k))
        })
        .collect();
    let mut probability = vec![0.0; facets.len()];
    for (k, s) in seen.iter().enumerate() {
        let mut at = k;
        for _ in 0..facets.len() {
            match next[at] {
                Some(g) => at = g,
                None => break,
            }
        }
        if stable[at] {
            probability[at] += s.solid_angle / (4.0 * std::f64::consts::PI);
        }
    }

    let mut poses: Vec<RestingPose> = (0..facets.len())
        .filter(|&k| stable[k])
        .map(|k| {
            let f = &facets[k];
            let rotation = UnitQuaternion::rotation_between(&f.normal, &-Vector3::z())
                .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
            let lifted = rotation * com.coords;
            let belt_from_object = RigidTransform::from_parts(rotation, Vector3::new(-lifted.x, -lifted.y, f.offset));
            let outline: Vec<[f64; 2]> = points
                .iter()
                .map(|p| {
                    let q = rotation * p.coords;
                    [q.x, q.y]
                })
                .collect();
            let footprint: Vec<[f64; 2]> = convex_hull_2d(&outline).into_iter().map(|i| outline[i]).collect();
            RestingPose {
                facet: k,
                belt_from_object,
                down: f.normal,
                com_height: com_height(k),
                poi_height: poi.map(|p| f.offset - f.normal.dot(&p.coords)),
                margin: seen[k].margin,
                probability: probability[k],
                contact_area: f.area,
                footprint_area: polygon_area(&footprint),
            }
        })
        .collect();
    poses.sort_by(|a, b| b.probability.total_cmp(&a.probability).then(b.margin.total_cmp(&a.margin)));

    let (len_tol, area_tol) = (options.symmetry_tolerance * d, options.symmetry_tolerance * d * d);
    let symmetric = |a: &RestingPose, b: &RestingPose| {
        (a.com_height - b.com_height).abs() <= len_tol
            && a.poi_height.zip(b.poi_height).is_none_or(|(x, y)| (x - y).abs() <= len_tol)
            && (a.contact_area - b.contact_area).abs() <= area_tol
            && (a.footprint_area - b.footprint_area).abs() <= area_tol
    };
    let cos_rocking = options.rocking_deg.to_radians().cos();
    let rocking = |a: &RestingPose, b: &RestingPose| {
        options.rocking_deg > 0.0
            && a.down.dot(&b.down) >= cos_rocking
            && facets[a.facet].corners.iter().filter(|c| facets[b.facet].corners.contains(c)).count() >= 2
    };
    // Connected sets under either relation (poses are few: a quadratic pass is enough).
    let mut class_of: Vec<usize> = (0..poses.len()).collect();
    fn root(class_of: &mut [usize], mut i: usize) -> usize {
        while class_of[i] != i {
            class_of[i] = class_of[class_of[i]];
            i = class_of[i];
        }
        i
    }
    for i in 0..poses.len() {
        for j in 0..i {
            if symmetric(&poses[i], &poses[j]) || rocking(&poses[i], &poses[j]) {
                let (a, b) = (root(&mut class_of, i), root(&mut class_of, j));
                // The earlier (more probable) pose stays the root.
                class_of[a.max(b)] = a.min(b);
            }
        }
    }
    let mut classes: Vec<PoseClass> = Vec::new();
    let mut class_index: HashMap<usize, usize> = HashMap::new();
    for (i, pose) in poses.iter().enumerate() {
        let r = root(&mut class_of, i);
        let k = *class_index.entry(r).or_insert_with(|| {
            classes.push(PoseClass {
                representative: poses[r].clone(),
                members: Vec::new(),
                probability: 0.0,
                poi_height_range: None,
            });
            classes.len() - 1
        });
        let class = &mut classes[k];
        class.probability += pose.probability;
        class.members.push(pose.clone());
        class.poi_height_range = pose.poi_height.map(|h| match class.poi_height_range {
            Some([lo, hi]) => [lo.min(h), hi.max(h)],
            None => [h, h],
        });
    }
    classes.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    Ok(StablePoses { hull, facets, centre_of_mass: com, poses, classes })
}

/// Solid angle of the triangle with corners `a`, `b`, `c` (vectors from the eye), steradians
/// (Van Oosterom & Strackee 1983): `tan(Ω/2) = |a·(b×c)| / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|)`.
fn triangle_solid_angle(a: &Vector3, b: &Vector3, c: &Vector3) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let numerator = a.dot(&b.cross(c)).abs();
    let denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * numerator.atan2(denominator)
}

/// True when segments `p q` and `a b` cross (touching counts).
fn segments_cross(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> bool {
    let side = |o: [f64; 2], u: [f64; 2], v: [f64; 2]| (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0]);
    let (d1, d2) = (side(a, b, p), side(a, b, q));
    let (d3, d4) = (side(p, q, a), side(p, q, b));
    d1 * d2 <= 0.0 && d3 * d4 <= 0.0
}
