//! Property tests of the hull and the poses on random convex solids (the hulls of random points):
//! every pose's rotation is proper and puts its facet on z = 0 with the whole hull above, and the
//! landing probabilities add up to one.

use proptest::prelude::*;
use sightline_cad::{ClassOptions, ConvexHull, Mesh, stable_poses};
use sightline_geometry::Point3;

fn cloud() -> impl Strategy<Value = Vec<Point3>> {
    // Anisotropic clouds (scale per axis) so that classes and unstable facets both occur.
    (prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 8..40), (0.2f64..3.0, 0.2f64..3.0, 0.2f64..3.0))
        .prop_map(|(p, s)| p.into_iter().map(|(x, y, z)| Point3::new(x * s.0, y * s.1, z * s.2)).collect())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn hull_contains_every_point_and_is_closed(points in cloud()) {
        let hull = ConvexHull::new("cloud", points.clone()).unwrap();
        let tol = 1e-9 * hull.diameter();
        for t in hull.triangles() {
            let [a, b, c] = t.map(|i| hull.points()[i]);
            let n = (b - a).cross(&(c - a)).normalize();
            for p in &points {
                prop_assert!(n.dot(&(p - a)) <= tol, "a point {} above a hull triangle", n.dot(&(p - a)));
            }
        }
        // Hull triangles as a mesh: closed, wound outwards.
        let triangles = hull.triangles().iter().map(|t| t.map(|i| i as u32)).collect();
        let mesh = Mesh::new("hull", points, triangles).unwrap();
        prop_assert!(mesh.mass_properties().unwrap().volume > 0.0);
    }

    #[test]
    fn poses_rest_their_facet_on_the_belt_with_the_hull_above(points in cloud()) {
        let hull = ConvexHull::new("cloud", points.clone()).unwrap();
        let triangles = hull.triangles().iter().map(|t| t.map(|i| i as u32)).collect();
        let mesh = Mesh::new("hull", points, triangles).unwrap();
        let result = stable_poses(&mesh, Some(Point3::new(0.1, 0.2, 0.3)), &ClassOptions::default()).unwrap();
        prop_assert!(!result.poses.is_empty());
        let tol = 1e-9 * result.hull.diameter();
        let total: f64 = result.poses.iter().map(|p| p.probability).sum();
        prop_assert!((total - 1.0).abs() < 1e-9, "probabilities add up to {total}");
        for pose in &result.poses {
            let r = pose.belt_from_object.rotation_matrix();
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
            prop_assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-12);
            prop_assert!(pose.margin > 0.0);
            for &c in &result.facets[pose.facet].corners {
                let z = pose.belt_from_object.transform_point(&result.hull.points()[c]).z;
                prop_assert!(z.abs() <= tol, "facet corner at z = {z}");
            }
            for p in result.hull.points() {
                prop_assert!(pose.belt_from_object.transform_point(p).z >= -tol);
            }
            let com = pose.belt_from_object.transform_point(&result.centre_of_mass);
            prop_assert!((com.z - pose.com_height).abs() <= tol && com.x.abs() <= tol && com.y.abs() <= tol);
        }
    }
}
