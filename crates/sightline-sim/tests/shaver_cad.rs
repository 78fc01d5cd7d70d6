//! The belt cell's CAD check (issue 25): the stable poses of the shaver STL the simulator writes,
//! computed from its convex hull, against the simulator's three poses and POI heights.

use sightline_cad::{CLASS_TOLERANCE, Mesh, stable_poses};
use sightline_geometry::{Point3, Vector3};
use sightline_sim::cells::{ShaverEntry, write_shaver};

/// The simulator's poses: name, the object-frame direction that faces the belt, POI height (mm).
const SIM_POSES: [(&str, [f64; 3], f64); 3] =
    [("back_up", [0.0, 0.0, -1.0], 4.5), ("side", [0.0, 1.0, 0.0], 8.5), ("back_down", [0.0, 0.0, 1.0], 6.5)];

/// POI heights agree within 0.05 mm (the tessellation of the 36-sided section tilts each rest by
/// a few degrees; a tilt θ lowers an axis height h to h·cos θ, under 0.04 mm here).
const POI_TOLERANCE_MM: f64 = 0.05;

/// Tilts up to 6° from the simulator's rests count as that rest (the section's facets are 10°
/// apart, so a rest on an edge settles within 10° of it).
const TILT_TOLERANCE_DEG: f64 = 6.0;

#[test]
fn shaver_stl_rests_in_the_simulators_three_poses_at_its_poi_heights() {
    let dir = tempfile::tempdir().unwrap();
    write_shaver(dir.path()).unwrap();
    let entry: ShaverEntry =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("shaver.json")).unwrap()).unwrap();
    assert_eq!((entry.name.as_str(), entry.units.as_str()), ("shaver", "mm"));
    assert_eq!(entry.poi, [-20.0, 0.0, 0.0]);
    let mesh = Mesh::read_stl(&dir.path().join(&entry.stl)).unwrap();
    let poi = Point3::from(entry.poi);
    let result = stable_poses(&mesh, Some(poi), CLASS_TOLERANCE).unwrap();

    for class in &result.classes {
        let r = &class.representative;
        eprintln!(
            "class: {} members, p = {:.4}, down = {:.4?}, COM height {:.4} mm, POI height {:.4} mm, margin {:.4} mm",
            class.members.len(),
            class.probability,
            r.down.as_slice(),
            r.com_height,
            r.poi_height.unwrap(),
            r.margin
        );
    }
    // Every stable pose is one of the simulator's, its POI height the
    // simulator's within tolerance; each of the simulator's poses has at least one.
    let mut found = [0; 3];
    for pose in &result.poses {
        let (k, tilt) = SIM_POSES
            .iter()
            .enumerate()
            .map(|(k, (_, down, _))| {
                let down = Vector3::from(*down);
                // Either side for `side`.
                let cos = if k == 1 { pose.down.dot(&down).abs() } else { pose.down.dot(&down) };
                (k, cos.clamp(-1.0, 1.0).acos().to_degrees())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let (name, _, height) = SIM_POSES[k];
        assert!(tilt <= TILT_TOLERANCE_DEG, "a stable pose {tilt:.2}° from {name} (down {:?})", pose.down);
        let poi_height = pose.poi_height.unwrap();
        assert!(
            (poi_height - height).abs() <= POI_TOLERANCE_MM,
            "{name}: POI at {poi_height:.4} mm, the simulator's {height} mm"
        );
        found[k] += 1;
    }
    assert!(found.iter().all(|&n| n > 0), "poses per simulator pose: {found:?}");
}
