//! Planes: least-squares fit, a RANSAC estimator, and ray–plane intersection.
//!
//! * Fit: the normal is the singular vector of the smallest singular value of the centred
//!   points' 3×3 scatter matrix (the SVD of seed 003 §3.3); the RMS distance follows from that
//!   singular value, `rms = sqrt(σ_min / n)`. One pass over the points, shifted by the first
//!   point for numerical stability.
//! * Ray–plane intersection (seed 001 Eq. 2–4): a ray `l₀ + s·l` meets the plane through `p₀`
//!   with normal `n` at `s = (p₀ − l₀)·n / (l·n)`.

use crate::ransac::Estimator;
use crate::{GeometryError, Point3, RigidTransform, Vector3};
use nalgebra::Matrix3;

/// A plane `normal · p + d = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3,
    /// Offset: `d = −normal · p` for any point p on the plane.
    pub d: f64,
}

impl Plane {
    /// The plane through `point` with `normal` (normalized here).
    pub fn from_point_normal(point: &Point3, normal: &Vector3) -> Result<Self, GeometryError> {
        let normal = normal
            .try_normalize(1e-12)
            .ok_or_else(|| GeometryError::Degenerate("plane normal has zero length".to_string()))?;
        Ok(Self { normal, d: -normal.dot(&point.coords) })
    }

    /// The plane through three points, `None` when they are collinear.
    pub fn from_three_points(a: &Point3, b: &Point3, c: &Point3) -> Option<Self> {
        let normal = (b - a).cross(&(c - a)).try_normalize(1e-12)?;
        Some(Self { normal, d: -normal.dot(&a.coords) })
    }

    /// Signed distance of a point (positive on the side the normal points to).
    pub fn signed_distance(&self, point: &Point3) -> f64 {
        self.normal.dot(&point.coords) + self.d
    }

    /// The point of the plane closest to the origin.
    pub fn point(&self) -> Point3 {
        Point3::from(-self.d * self.normal)
    }

    /// The same plane with its normal flipped, if needed, to point towards `towards`.
    pub fn oriented_towards(self, towards: &Point3) -> Self {
        if self.signed_distance(towards) < 0.0 { Self { normal: -self.normal, d: -self.d } } else { self }
    }

    /// The plane re-expressed in another frame: `a_from_b` applied to a plane in b.
    pub fn transformed(&self, a_from_b: &RigidTransform) -> Self {
        let normal = a_from_b.transform_vector(&self.normal);
        let point = a_from_b.transform_point(&self.point());
        Self { normal, d: -normal.dot(&point.coords) }
    }

    /// Angle between the normals of two planes, radians, ignoring orientation (0 … π/2).
    pub fn angle_to(&self, other: &Plane) -> f64 {
        self.normal.dot(&other.normal).abs().min(1.0).acos()
    }
}

/// A least-squares plane with its quality.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlaneFit {
    /// The plane.
    pub plane: Plane,
    /// Centroid of the fitted points.
    pub centroid: Point3,
    /// RMS point-to-plane distance, metres.
    pub rms_m: f64,
    /// Number of points fitted.
    pub points: usize,
}

/// Fits a plane to points by least squares (SVD of the scatter matrix).
pub fn fit_plane<I>(points: I) -> Result<PlaneFit, GeometryError>
where
    I: IntoIterator<Item = Point3>,
{
    let mut iter = points.into_iter();
    let Some(first) = iter.next() else {
        return Err(GeometryError::TooFewPoints { found: 0, needed: 3 });
    };
    let mut n = 1usize;
    let mut sum = Vector3::zeros();
    let mut scatter = Matrix3::zeros();
    for (index, p) in std::iter::once(first).chain(iter).enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(GeometryError::NonFinite { what: "plane fit points", index });
        }
        let q = p - first;
        sum += q;
        scatter += q * q.transpose();
        n = index + 1;
    }
    if n < 3 {
        return Err(GeometryError::TooFewPoints { found: n, needed: 3 });
    }
    let mean = sum / n as f64;
    let centred = scatter - n as f64 * mean * mean.transpose();
    let svd = centred.svd(true, false);
    let Some(u) = svd.u else {
        return Err(GeometryError::Degenerate("SVD of the plane scatter failed".to_string()));
    };
    let (mut smallest, mut middle, mut largest) = (0, 0, 0);
    for i in 0..3 {
        if svd.singular_values[i] < svd.singular_values[smallest] {
            smallest = i;
        }
        if svd.singular_values[i] > svd.singular_values[largest] {
            largest = i;
        }
    }
    for i in 0..3 {
        if i != smallest && i != largest {
            middle = i;
        }
    }
    if smallest == largest || svd.singular_values[middle] <= 1e-12 * svd.singular_values[largest].max(1e-300) {
        return Err(GeometryError::Degenerate(format!("the {n} points are collinear or coincident")));
    }
    let normal = u.column(smallest).into_owned().normalize();
    let centroid = first + mean;
    let rms_m = (svd.singular_values[smallest].max(0.0) / n as f64).sqrt();
    Ok(PlaneFit { plane: Plane { normal, d: -normal.dot(&centroid.coords) }, centroid, rms_m, points: n })
}

/// RANSAC estimator for planes over single-precision cloud points (residual: distance, metres).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlaneEstimator;

impl Estimator for PlaneEstimator {
    type Datum = nalgebra::Point3<f32>;
    type Model = Plane;
    const MIN_SAMPLES: usize = 3;

    fn fit_minimal(&self, sample: &[&Self::Datum]) -> Option<Plane> {
        let [a, b, c] = [sample[0], sample[1], sample[2]].map(|p| p.cast::<f64>());
        Plane::from_three_points(&a, &b, &c)
    }

    fn fit_least_squares(&self, inliers: &[&Self::Datum]) -> Option<Plane> {
        fit_plane(inliers.iter().map(|p| p.cast::<f64>())).ok().map(|fit| fit.plane)
    }

    #[inline]
    fn residual(&self, plane: &Plane, p: &Self::Datum) -> f64 {
        let n = &plane.normal;
        (n.x * p.x as f64 + n.y * p.y as f64 + n.z * p.z as f64 + plane.d).abs()
    }
}

/// A ray with a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Point3,
    /// Unit direction.
    pub direction: Vector3,
}

impl Ray {
    /// A ray from `origin` along `direction` (normalized here).
    pub fn new(origin: Point3, direction: Vector3) -> Result<Self, GeometryError> {
        let direction = direction
            .try_normalize(1e-12)
            .ok_or_else(|| GeometryError::Degenerate("ray direction has zero length".to_string()))?;
        Ok(Self { origin, direction })
    }

    /// The camera ray through a pixel, expressed in the base frame (seed 001 Eq. 2–3).
    pub fn from_pixel(camera: &crate::PinholeCamera, base_from_camera: &RigidTransform, pixel: &crate::Pixel) -> Self {
        let origin = base_from_camera.transform_point(&Point3::origin());
        let direction = base_from_camera.transform_vector(&camera.ray_direction(pixel));
        Self { origin, direction }
    }

    /// The point at distance `s` along the ray.
    pub fn at(&self, s: f64) -> Point3 {
        self.origin + s * self.direction
    }

    /// Intersection with a plane in front of the origin (seed 001 Eq. 4); `None` when the ray is
    /// parallel to the plane or the plane lies behind.
    pub fn intersect_plane(&self, plane: &Plane) -> Option<Point3> {
        let denominator = self.direction.dot(&plane.normal);
        if denominator.abs() < 1e-12 {
            return None;
        }
        let s = (plane.point() - self.origin).dot(&plane.normal) / denominator;
        (s >= 0.0).then(|| self.at(s))
    }
}
