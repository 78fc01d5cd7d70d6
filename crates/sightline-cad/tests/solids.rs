//! Stable poses of solids whose answer is known in closed form: boxes, a regular prism (a
//! cylinder's approximation), tetrahedra; and the refusals of bad meshes.

use sightline_cad::{CadError, ClassOptions, ConvexHull, Mesh, stable_poses};
use sightline_geometry::{Point3, Vector3};
use std::f64::consts::PI;

/// An axis-aligned box with half extents `h`, centred at `centre`.
fn cuboid(h: [f64; 3], centre: Point3) -> Mesh {
    let vertices: Vec<Point3> = (0..8)
        .map(|i| {
            let s = |bit: usize| if i & (1 << bit) != 0 { 1.0 } else { -1.0 };
            centre + Vector3::new(s(0) * h[0], s(1) * h[1], s(2) * h[2])
        })
        .collect();
    // Counter-clockwise seen from outside, two triangles per side.
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    Mesh::new("box", vertices, triangles).unwrap()
}

/// A regular `n`-gon prism of circumradius `r` along z, from z = 0 to `length`, capped by fans
/// around the cap centres.
fn prism(n: usize, r: f64, length: f64) -> Mesh {
    let mut vertices = Vec::new();
    for z in [0.0, length] {
        for k in 0..n {
            let a = 2.0 * PI * k as f64 / n as f64;
            vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
        }
    }
    vertices.push(Point3::new(0.0, 0.0, 0.0));
    vertices.push(Point3::new(0.0, 0.0, length));
    let (bottom, top, n32) = (2 * n as u32, 2 * n as u32 + 1, n as u32);
    let mut triangles = Vec::new();
    for k in 0..n32 {
        let j = (k + 1) % n32;
        triangles.push([k, j, n32 + j]);
        triangles.push([k, n32 + j, n32 + k]);
        triangles.push([bottom, j, k]);
        triangles.push([top, n32 + k, n32 + j]);
    }
    Mesh::new("prism", vertices, triangles).unwrap()
}

fn tetrahedron(v: [[f64; 3]; 4]) -> Mesh {
    let vertices: Vec<Point3> = v.iter().map(|p| Point3::from(*p)).collect();
    let mut triangles = vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];
    // Wind each face away from the opposite vertex.
    for t in &mut triangles {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let other = (0..4).find(|i| !t.contains(i)).unwrap();
        if (b - a).cross(&(c - a)).dot(&(vertices[other as usize] - a)) > 0.0 {
            t.swap(1, 2);
        }
    }
    Mesh::new("tetrahedron", vertices, triangles).unwrap()
}

/// Solid angle of a `2p × 2q` rectangle seen from a point at distance `h` on its axis.
fn rectangle_solid_angle(p: f64, q: f64, h: f64) -> f64 {
    4.0 * (p * q / (h * (h * h + p * p + q * q).sqrt())).atan()
}

#[test]
fn box_with_three_different_sides_has_three_classes_at_its_half_extents() {
    let h = [0.01, 0.02, 0.035];
    let mesh = cuboid(h, Point3::new(0.3, -0.2, 0.1));
    let mass = mesh.mass_properties().unwrap();
    assert!((mass.volume - 8.0 * h[0] * h[1] * h[2]).abs() < 1e-15);
    assert!((mass.centre_of_mass - Point3::new(0.3, -0.2, 0.1)).norm() < 1e-12);
    // The POI at the centre: at the centre of mass's height in every pose.
    let result = stable_poses(&mesh, Some(mass.centre_of_mass), &ClassOptions::default()).unwrap();
    assert_eq!(result.facets.len(), 6);
    assert_eq!(result.poses.len(), 6);
    assert_eq!(result.classes.len(), 3);
    // Most probable first: resting on the largest side (smallest half extent up).
    for (class, k) in result.classes.iter().zip([0, 1, 2]) {
        assert_eq!(class.members.len(), 2);
        let rep = &class.representative;
        assert!((rep.com_height - h[k]).abs() < 1e-12, "class {k}: {}", rep.com_height);
        assert!((rep.poi_height.unwrap() - h[k]).abs() < 1e-12, "class {k}: {:?}", rep.poi_height);
        let (p, q) = match k {
            0 => (h[1], h[2]),
            1 => (h[0], h[2]),
            _ => (h[0], h[1]),
        };
        let expected = 2.0 * rectangle_solid_angle(p, q, h[k]) / (4.0 * PI);
        assert!((class.probability - expected).abs() < 1e-12, "class {k}: {} vs {expected}", class.probability);
        assert!((rep.margin - p.min(q)).abs() < 1e-12);
        assert!((rep.contact_area - 4.0 * p * q).abs() < 1e-15);
    }
    let total: f64 = result.classes.iter().map(|c| c.probability).sum();
    assert!((total - 1.0).abs() < 1e-12);

    // A POI on the +x side tells resting on +x (POI on the belt) from resting on −x (2h₀ up);
    // on ±y it is h₁ up, on ±z h₂.
    let poi = Point3::new(0.3 + h[0], -0.2, 0.1);
    let result = stable_poses(&mesh, Some(poi), &ClassOptions::default()).unwrap();
    assert_eq!(result.classes.len(), 4);
    let mut poi_heights: Vec<f64> = result.classes.iter().map(|c| c.representative.poi_height.unwrap()).collect();
    poi_heights.sort_by(f64::total_cmp);
    for (got, want) in poi_heights.iter().zip([0.0, 2.0 * h[0], h[1], h[2]]) {
        assert!((got - want).abs() < 1e-12, "POI heights {poi_heights:?}");
    }
}

#[test]
fn rocking_merges_stable_neighbours_within_the_angle_only() {
    let mesh = cuboid([0.01, 0.02, 0.035], Point3::origin());
    let classes =
        |rocking_deg| stable_poses(&mesh, None, &ClassOptions { rocking_deg, ..Default::default() }).unwrap().classes;
    // Neighbouring sides of a box are 90° apart.
    assert_eq!(classes(89.0).len(), 3);
    let merged = classes(91.0);
    assert_eq!(merged.len(), 1);
    assert_eq!(merged[0].members.len(), 6);
    assert!((merged[0].probability - 1.0).abs() < 1e-12);
}

#[test]
fn cube_has_one_class_of_six() {
    let result = stable_poses(&cuboid([0.5; 3], Point3::origin()), None, &ClassOptions::default()).unwrap();
    assert_eq!(result.classes.len(), 1);
    let class = &result.classes[0];
    assert_eq!(class.members.len(), 6);
    assert!((class.probability - 1.0).abs() < 1e-12);
    for m in &class.members {
        assert!((m.com_height - 0.5).abs() < 1e-12);
        assert!((m.probability - 1.0 / 6.0).abs() < 1e-12);
    }
}

#[test]
fn prism_rests_on_its_ends_or_any_side() {
    let (n, r, length) = (24, 0.02, 0.1);
    let result = stable_poses(&prism(n, r, length), None, &ClassOptions::default()).unwrap();
    // The cap fans' centres are merged into the caps: n sides and 2 ends.
    assert_eq!(result.facets.len(), n + 2);
    assert_eq!(result.classes.len(), 2);
    let (ends, sides) = if result.classes[0].members.len() == 2 {
        (&result.classes[0], &result.classes[1])
    } else {
        (&result.classes[1], &result.classes[0])
    };
    assert_eq!(ends.members.len(), 2);
    assert_eq!(sides.members.len(), n);
    assert!((ends.representative.com_height - length / 2.0).abs() < 1e-12);
    let apothem = r * (PI / n as f64).cos();
    assert!((sides.representative.com_height - apothem).abs() < 1e-12);
    // Each side of a regular prism is seen from the centre of mass under the same solid angle.
    let side_width = 2.0 * r * (PI / n as f64).sin();
    let side = rectangle_solid_angle(side_width / 2.0, length / 2.0, apothem) / (4.0 * PI);
    assert!((sides.probability - n as f64 * side).abs() < 1e-9, "{} vs {}", sides.probability, n as f64 * side);
    assert!((ends.probability + sides.probability - 1.0).abs() < 1e-12);
}

#[test]
fn regular_tetrahedron_rests_at_its_inradius() {
    let s = 0.05;
    let v = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
        .map(|p| p.map(|c| c * s / (2.0 * 2f64.sqrt())));
    let result = stable_poses(&tetrahedron(v), None, &ClassOptions::default()).unwrap();
    assert_eq!(result.classes.len(), 1);
    assert_eq!(result.classes[0].members.len(), 4);
    for m in &result.classes[0].members {
        assert!((m.com_height - s * 6f64.sqrt() / 12.0).abs() < 1e-12);
        assert!((m.probability - 0.25).abs() < 1e-12);
    }
}

#[test]
fn corner_tetrahedron_has_two_classes() {
    let result = stable_poses(
        &tetrahedron([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        Some(Point3::origin()),
        &ClassOptions::default(),
    )
    .unwrap();
    assert_eq!(result.classes.len(), 2);
    let corner = result.classes.iter().find(|c| c.members.len() == 3).unwrap();
    let slanted = result.classes.iter().find(|c| c.members.len() == 1).unwrap();
    assert!((corner.representative.com_height - 0.25).abs() < 1e-12);
    assert!((corner.representative.margin - 0.25).abs() < 1e-12);
    assert!(corner.members.iter().all(|m| m.poi_height.unwrap().abs() < 1e-12));
    assert!((slanted.representative.com_height - 3f64.sqrt() / 12.0).abs() < 1e-12);
    assert!((slanted.representative.poi_height.unwrap() - 1.0 / 3f64.sqrt()).abs() < 1e-12);
}

#[test]
fn tetrahedron_does_not_rest_on_a_face_its_centre_of_mass_overhangs() {
    // The centre of mass (1, 0.25, 0.125) projects outside the base triangle (x + y ≤ 1).
    let result = stable_poses(
        &tetrahedron([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [3.0, 0.0, 0.5]]),
        None,
        &ClassOptions::default(),
    )
    .unwrap();
    assert_eq!(result.facets.len(), 4);
    assert!(result.poses.iter().all(|p| p.down.dot(&-Vector3::z()) < 0.999), "rests on the base");
    assert!(result.poses.len() < 4);
    let total: f64 = result.poses.iter().map(|p| p.probability).sum();
    assert!((total - 1.0).abs() < 1e-12, "the base's probability topples onto a stable face: {total}");
}

#[test]
fn stl_round_trips_binary_and_reads_ascii() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = cuboid([1.0, 2.0, 3.0], Point3::new(0.5, 0.25, 0.0));
    let path = dir.path().join("box.stl");
    mesh.write_stl(&path).unwrap();
    let back = Mesh::read_stl(&path).unwrap();
    assert_eq!(back.name(), path.display().to_string());
    assert_eq!(back.triangles().len(), 12);
    let mass = back.mass_properties().unwrap();
    assert!((mass.volume - 48.0).abs() < 1e-9);
    assert!((mass.centre_of_mass - Point3::new(0.5, 0.25, 0.0)).norm() < 1e-9);

    let ascii = dir.path().join("tetra.stl");
    let facet = |n: &str, v: [&str; 3]| {
        format!("facet normal {n}\nouter loop\nvertex {}\nvertex {}\nvertex {}\nendloop\nendfacet\n", v[0], v[1], v[2])
    };
    let text = [
        "solid tetra\n".to_string(),
        facet("0 0 -1", ["0 0 0", "0 1 0", "1 0 0"]),
        facet("0 -1 0", ["0 0 0", "1 0 0", "0 0 1"]),
        facet("-1 0 0", ["0 0 0", "0 0 1", "0 1 0"]),
        facet("1 1 1", ["1 0 0", "0 1 0", "0 0 1"]),
        "endsolid tetra\n".to_string(),
    ]
    .concat();
    std::fs::write(&ascii, text).unwrap();
    let tetra = Mesh::read_stl(&ascii).unwrap();
    assert!((tetra.mass_properties().unwrap().volume - 1.0 / 6.0).abs() < 1e-12);
}

#[test]
fn bad_meshes_are_refused_naming_the_mesh() {
    let good = cuboid([1.0; 3], Point3::origin());
    let (v, t) = (good.vertices().to_vec(), good.triangles().to_vec());
    assert!(matches!(Mesh::new("m", v.clone(), vec![]), Err(CadError::Empty { .. })));
    let mut nan = v.clone();
    nan[3].y = f64::NAN;
    let err = Mesh::new("nan.stl", nan, t.clone()).unwrap_err();
    assert!(matches!(err, CadError::NonFiniteVertex { index: 3, .. }));
    assert!(err.to_string().contains("nan.stl"), "{err}");
    assert!(matches!(Mesh::new("m", v.clone(), vec![[0, 1, 8]]), Err(CadError::VertexOutOfRange { vertex: 8, .. })));
    // A missing triangle: open.
    let open = Mesh::new("open.stl", v.clone(), t[1..].to_vec()).unwrap();
    let err = open.mass_properties().unwrap_err();
    assert!(matches!(err, CadError::NotClosed { .. }), "{err}");
    assert!(err.to_string().contains("open.stl"), "{err}");
    assert!(stable_poses(&open, None, &ClassOptions::default()).is_err());
    // Wound inwards.
    let flipped = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    assert!(matches!(Mesh::new("m", v.clone(), flipped).unwrap().mass_properties(), Err(CadError::InsideOut { .. })));
    // A flat square, both sides: closed but no volume.
    let flat = Mesh::new("flat", v.clone(), vec![[0, 1, 3], [0, 3, 2], [0, 3, 1], [0, 2, 3]]).unwrap();
    assert!(matches!(flat.mass_properties(), Err(CadError::Degenerate { .. })));
    assert!(matches!(ConvexHull::new("flat", v[..4].to_vec()), Err(CadError::Degenerate { .. })));
    // A bad point of interest or tolerance.
    assert!(matches!(
        stable_poses(&good, Some(Point3::new(f64::INFINITY, 0.0, 0.0)), &ClassOptions::default()),
        Err(CadError::BadInput { .. })
    ));
    assert!(matches!(
        stable_poses(&good, None, &ClassOptions { rocking_deg: -1.0, ..Default::default() }),
        Err(CadError::BadInput { .. })
    ));
    let missing = Mesh::read_stl(std::path::Path::new("/nonexistent/part.stl")).unwrap_err();
    assert!(missing.to_string().contains("/nonexistent/part.stl"), "{missing}");
}
