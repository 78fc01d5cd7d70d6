//! The belt cell's CAD check (issue 25): the stable poses of the shaver STL the simulator writes,
//! computed from its convex hull, against the simulator's three poses and POI heights.

use sightline_cad::{ClassOptions, Mesh, stable_poses};
use sightline_geometry::{Point3, Vector3};
use sightline_sim::CellKind;
use sightline_sim::cells::ShaverEntry;

/// The simulator's poses: name, the object-frame direction that faces the belt, POI height (mm).
const SIM_POSES: [(&str, [f64; 3], f64); 3] =
    [("back_up", [0.0, 0.0, -1.0], 4.5), ("side", [0.0, 1.0, 0.0], 8.5), ("back_down", [0.0, 0.0, 1.0], 6.5)];

/// POI heights agree within 0.05 mm (the tessellation of the 36-sided section tilts each rest by
/// a few degrees; a tilt θ lowers an axis height h to h·cos θ, under 0.04 mm here).
const POI_TOLERANCE_MM: f64 = 0.05;

/// The section's facets are 10° apart around the axis: stable facets sharing an edge within that
/// are one rest.
const ROCKING_DEG: f64 = 10.0;

#[test]
fn shaver_stl_rests_in_the_simulators_three_poses_at_its_poi_heights() {
    // As `sim belt` writes it: beside one rendered frame.
    let dir = tempfile::tempdir().unwrap();
    let overrides = [("count".to_string(), "1".to_string()), ("noise".to_string(), "false".to_string())];
    sightline_sim::generate(CellKind::Belt, 7, 1, &overrides, dir.path(), &|_, _| {}).unwrap();
    let entry: ShaverEntry =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("shaver.json")).unwrap()).unwrap();
    assert_eq!((entry.name.as_str(), entry.units.as_str()), ("shaver", "mm"));
    assert!((Point3::from(entry.poi) - Point3::new(-20.0, 0.0, 0.0)).norm() < 1e-9, "POI {:?}", entry.poi);
    let mesh = Mesh::read_stl(&dir.path().join(&entry.stl)).unwrap();
    let poi = Point3::from(entry.poi);

    let options = ClassOptions { rocking_deg: ROCKING_DEG, ..Default::default() };
    let result = stable_poses(&mesh, Some(poi), &options).unwrap();
    for class in &result.classes {
        let r = &class.representative;
        eprintln!(
            "class: {} members, p = {:.4}, down = {:.4?}, COM height {:.4} mm, POI height {:.4?} mm, margin {:.4} mm",
            class.members.len(),
            class.probability,
            r.down.as_slice(),
            r.com_height,
            class.poi_height_range.unwrap(),
            r.margin
        );
    }
    assert_eq!(result.classes.len(), 3);
    let mut matched = [false; 3];
    for class in &result.classes {
        let down = class.representative.down;
        // Either side for `side`.
        let k = SIM_POSES
            .iter()
            .position(|(_, d, _)| {
                let cos = down.dot(&Vector3::from(*d));
                cos > 0.99 || (d[1] != 0.0 && cos < -0.99)
            })
            .unwrap_or_else(|| panic!("a class resting on {down:?}, none of the simulator's"));
        let (name, _, height) = SIM_POSES[k];
        matched[k] = true;
        for m in &class.members {
            let h = m.poi_height.unwrap();
            assert!((h - height).abs() <= POI_TOLERANCE_MM, "{name}: POI at {h:.4} mm, the simulator's {height} mm");
        }
    }
    assert_eq!(matched, [true; 3]);

    // By symmetry alone the side splits in two: the section's back (6.5 mm) and front (4.5 mm)
    // differ, so the facets beside the simulator's side line tilt 3.7° towards the back and 5.3°
    // towards the front, and the simulator's own rests (on those edges) are not the CAD's.
    let by_symmetry = stable_poses(&mesh, Some(poi), &ClassOptions::default()).unwrap();
    assert_eq!(by_symmetry.classes.len(), 4);
    assert!(
        by_symmetry
            .poses
            .iter()
            .all(|p| SIM_POSES.iter().all(|(_, d, _)| p.down.dot(&Vector3::from(*d)).abs() < 0.9999))
    );
}
