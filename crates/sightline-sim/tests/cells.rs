//! Cell generators: ground truth lands on the rendered marks, the same seed gives the same bytes,
//! knobs are checked by name.

use sightline_sim::{CellKind, generate, render_cell};

fn o(k: &str, v: &str) -> (String, String) {
    (k.to_string(), v.to_string())
}

/// Bilinear grey level at a sub-pixel position (pixel centres at integers).
fn grey_at(img: &image::RgbImage, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (ax, ay) = (x - x0, y - y0);
    let g = |u: f64, v: f64| {
        let p = img
            .get_pixel(u.clamp(0.0, img.width() as f64 - 1.0) as u32, v.clamp(0.0, img.height() as f64 - 1.0) as u32);
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    };
    let top = g(x0, y0) * (1.0 - ax) + g(x0 + 1.0, y0) * ax;
    let bottom = g(x0, y0 + 1.0) * (1.0 - ax) + g(x0 + 1.0, y0 + 1.0) * ax;
    top * (1.0 - ay) + bottom * ay
}

#[test]
fn mark_corners_land_on_the_rendered_mark() {
    // Flat white marks on black lids, no noise or blur: each edge of the ground-truth polygon must
    // sit where the rendered intensity crosses half-way between inside and outside.
    let overrides = [
        o("flat_marks", "true"),
        o("noise", "false"),
        o("blur_px", "0"),
        o("depth_model", "ideal"),
        o("holder_marks", "false"),
        o("positions", "2,4,7"),
    ];
    let (frame, gt) = render_cell(CellKind::Labware, 5, 0, &overrides).unwrap();
    let marks: Vec<_> = gt.iter().filter(|g| g.class == "labware_mark").collect();
    assert_eq!(marks.len(), 3);
    for mark in marks {
        let c = &mark.corners_px;
        assert_eq!(c.len(), 4);
        for k in 0..4 {
            let (a, b) = (c[k], c[(k + 1) % 4]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt();
            // Outward normal of a clockwise (in image, y down) polygon.
            let (nx, ny) = (dy / len, -dx / len);
            for frac in [0.3, 0.5, 0.7] {
                let (mx, my) = (a[0] + dx * frac, a[1] + dy * frac);
                let profile: Vec<f64> = (-40..=40)
                    .map(|i| grey_at(&frame.color, mx + nx * i as f64 * 0.1, my + ny * i as f64 * 0.1))
                    .collect();
                let inside = profile[0];
                let outside = profile[80];
                assert!(inside > outside + 60.0, "mark {} edge {k}: inside {inside} outside {outside}", mark.obj_id);
                let half = 0.5 * (inside + outside);
                let crossing = (0..80)
                    .find(|&i| profile[i] >= half && profile[i + 1] < half)
                    .map(|i| (i as f64 - 40.0) * 0.1 + 0.1 * (profile[i] - half) / (profile[i] - profile[i + 1]))
                    .unwrap();
                assert!(
                    crossing.abs() < 0.6,
                    "mark {} edge {k}: rendered edge {crossing:.2} px from ground truth",
                    mark.obj_id
                );
            }
        }
        let centre = mark.pixels_of_interest["mark_centre"];
        assert!(grey_at(&frame.color, centre[0], centre[1]) > 150.0);
        assert_eq!(mark.attributes["visible"], serde_json::json!(true));
        assert_eq!(mark.attributes["occluded_fraction"], serde_json::json!(0.0));
    }
}

#[test]
fn occlusion_is_measured_not_assumed() {
    let overrides = [o("occlusion", "0.4"), o("occluded_position", "3"), o("positions", "3"), o("noise", "false")];
    let (_, gt) = render_cell(CellKind::Labware, 1, 0, &overrides).unwrap();
    let mark = gt.iter().find(|g| g.class == "labware_mark").unwrap();
    let f = mark.attributes["occluded_fraction"].as_f64().unwrap();
    assert!((f - 0.4).abs() < 0.1, "occluded fraction {f}");
}

#[test]
fn same_seed_gives_identical_files() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let overrides = [o("positions", "1,5"), o("lighting", "N_L")];
    generate(CellKind::Labware, 9, 2, &overrides, a.path(), &|_, _| {}).unwrap();
    generate(CellKind::Labware, 9, 2, &overrides, b.path(), &|_, _| {}).unwrap();
    let mut files = Vec::new();
    for sub in ["", "rgb", "depth"] {
        for entry in std::fs::read_dir(a.path().join(sub)).unwrap() {
            let path = entry.unwrap().path();
            if path.is_file() {
                files.push(path.strip_prefix(a.path()).unwrap().to_path_buf());
            }
        }
    }
    assert!(files.len() >= 7, "{files:?}");
    for f in files {
        assert_eq!(
            std::fs::read(a.path().join(&f)).unwrap(),
            std::fs::read(b.path().join(&f)).unwrap(),
            "{f:?} differs"
        );
    }
    let other = render_cell(CellKind::Labware, 10, 0, &overrides).unwrap().0.color;
    let first = image::open(a.path().join("rgb/000000.png")).unwrap().to_rgb8();
    assert_ne!(other, first, "a different seed gives a different frame");
}

#[test]
fn knobs_are_checked_by_name() {
    let err = render_cell(CellKind::Labware, 1, 0, &[o("lightning", "N")]).unwrap_err().to_string();
    assert!(err.contains("lightning") && err.contains("lighting"), "{err}");
    let err = render_cell(CellKind::Labware, 1, 0, &[o("lighting", "dusk")]).unwrap_err().to_string();
    assert!(err.contains("dusk"), "{err}");
    let err = render_cell(CellKind::Labware, 1, 0, &[o("positions", "0,9")]).unwrap_err().to_string();
    assert!(err.contains("positions"), "{err}");
    assert!("kitchen".parse::<CellKind>().is_err());
}

#[test]
fn sheet_parts_follow_the_given_states_and_tilts() {
    let overrides = [
        o("grid_cols", "2"),
        o("grid_rows", "2"),
        o("states", "aligned,tilted,fallen,absent"),
        o("tilts_deg", "0,22"),
        o("depth_model", "ideal"),
        o("noise", "false"),
    ];
    let (frame, gt) = render_cell(CellKind::Sheet, 3, 0, &overrides).unwrap();
    let states: Vec<_> = gt.iter().map(|g| g.state.clone().unwrap()).collect();
    assert_eq!(states, ["aligned", "tilted", "fallen", "absent"]);
    assert_eq!(gt[1].tilt_deg, Some(22.0));
    // The tilted part's frame really is tilted by 22° against the sheet's z.
    let z = gt[1].base_from_object.transform_vector(&sightline_geometry::Vector3::z());
    assert!((z.z.acos().to_degrees() - 22.0).abs() < 1e-9);
    // Ideal depth at the aligned part's centre: the ray through that depth pixel meets z = 0.
    let depth = frame.depth.as_ref().unwrap();
    let cam = frame.rig.depth.unwrap();
    let base_from_depth = frame.base_from_depth_camera();
    let centre = gt[0].points_of_interest["part_centre"];
    let p =
        base_from_depth.inverse().transform_point(&sightline_geometry::Point3::new(centre[0], centre[1], centre[2]));
    let px = cam.project(&p).unwrap();
    let (u, v) = (px.x.round(), px.y.round());
    let z_px = depth.get(u as u32, v as u32).unwrap() as f64;
    let ray = base_from_depth.transform_vector(&cam.unproject(&sightline_geometry::Pixel::new(u, v), 1.0).coords);
    let eye = base_from_depth.transform_point(&sightline_geometry::Point3::origin());
    let z_plane = -eye.z / ray.z; // depth (along the optical axis, z = 1 per unit) where the ray meets z = 0
    assert!((z_px - z_plane).abs() < 1e-5, "depth {z_px} vs plane {z_plane}");
    assert!((1.0..1.8).contains(&z_px), "part at {z_px} m");
    // What the depth camera could know: every present part's top, the landing zone of the empty
    // cut-outs only.
    let seen = |g: &sightline_scene::GtObject, key: &str| g.attributes.get(key).and_then(|v| v.as_f64());
    assert!(seen(&gt[0], "seen_landing_zone").is_none() && seen(&gt[1], "seen_landing_zone").is_none());
    assert!(seen(&gt[2], "seen_top").is_some() && seen(&gt[3], "seen_top").is_none());
    assert!(seen(&gt[0], "seen_top").unwrap() > 0.9, "an aligned part's top in full view");

    // Straight below an overhead camera (1.35 m above the sheet) the sheet hides most of the
    // landing zone's 30 mm ring around a 100 mm square cut-out: what shows is the 101 mm hole
    // magnified by the perspective down to the tray, (1.35 + 0.203) / (1.35 + 0.003) = 1.148, so
    // at most 0.1159² / 0.0248 m² = 0.541 of the zone, less what the slats (2 mm plates, 150 mm
    // tall, every 50 mm) cut from rays a few degrees off vertical.
    let dir = tempfile::tempdir().unwrap();
    let layout = dir.path().join("layout.csv");
    std::fs::write(&layout, "id,x_m,y_m,shape,width_m,height_m\n1,0.6,0.4,rect,0.1,0.1\n2,0.3,0.4,rect,0.1,0.1\n")
        .unwrap();
    let overhead = [
        o("layout", layout.to_str().unwrap()),
        o("states", "absent,fallen"),
        o("elevation_deg", "90"),
        o("depth_model", "ideal"),
        o("noise", "false"),
    ];
    let (_, gt) = render_cell(CellKind::Sheet, 3, 0, &overhead).unwrap();
    let zone = seen(&gt[0], "seen_landing_zone").unwrap();
    assert!((0.35..=0.542).contains(&zone), "absent part's landing zone seen {zone}");
    let top = seen(&gt[1], "seen_top").unwrap();
    assert!((0.0..=1.0).contains(&top), "fallen part's top seen {top}");
}

/// `seen_top` counts only what the depth model can measure: a part tilted 30° away from a camera
/// at 40° elevation (from −x, the part's normal turned to +x) meets the rays at about 80° from its
/// normal, past the Kinect v1's 75° grazing limit, though the whole top is in line of sight.
#[test]
fn a_part_seen_edge_on_beyond_the_grazing_limit_is_not_seen() {
    let seen_top = |model: &str| {
        let overrides = [
            o("grid_cols", "1"),
            o("grid_rows", "1"),
            o("states", "tilted"),
            o("tilts_deg", "30"),
            o("tilt_axis_deg", "90"),
            o("elevation_deg", "40"),
            o("depth_model", model),
        ];
        let (_, gt) = render_cell(CellKind::Sheet, 3, 0, &overrides).unwrap();
        gt[0].attributes["seen_top"].as_f64().unwrap()
    };
    let (ideal, kinect) = (seen_top("ideal"), seen_top("kinect_v1"));
    assert!(ideal > 0.9, "in line of sight: {ideal}");
    assert!(kinect < 0.1, "beyond 75°: {kinect}");
}

fn rgb_at(img: &image::RgbImage, px: [f64; 2]) -> [f64; 3] {
    let p = img.get_pixel(px[0].round() as u32, px[1].round() as u32);
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

#[test]
fn door_keyhole_pixel_shows_the_keyhole_and_parts_are_in_view() {
    let quiet = [o("noise", "false"), o("blur_px", "0"), o("depth_model", "ideal")];
    // Arm camera at a quarter of its 1280×960 resolution, looking at the keyhole.
    let mut arm = quiet.to_vec();
    arm.extend([o("camera", "arm"), o("image_scale", "0.25"), o("metal", "steel")]);
    let (frame, gt) = render_cell(CellKind::Door, 4, 0, &arm).unwrap();
    assert!(frame.depth.is_none(), "the arm camera is color only");
    assert_eq!((frame.color.width(), frame.color.height()), (320, 240));
    let key = gt.iter().find(|g| g.class == "keyhole").unwrap();
    let lock = gt.iter().find(|g| g.class == "lock").unwrap();
    assert_eq!(key.points_of_interest["keyhole"], lock.points_of_interest["keyhole"]);
    let px = lock.pixels_of_interest["keyhole"];
    assert!((px[0] - 159.5).abs() < 0.5 && (px[1] - 119.5).abs() < 0.5, "keyhole at {px:?}, not centred");
    // The keyhole shows the lock's dark interior; the escutcheon 1 cm beside it is bright metal.
    let inside = rgb_at(&frame.color, px);
    assert!(inside.iter().all(|c| *c < 40.0), "keyhole pixel {inside:?}");
    let px_per_m = 320.0 / (2.0 * 0.30 * 11.5f64.to_radians().tan());
    let plate = rgb_at(&frame.color, [px[0] + 0.01 * px_per_m, px[1]]);
    assert!(plate.iter().all(|c| *c > 90.0), "escutcheon pixel {plate:?}");

    // Head camera (Kinect v1, half resolution): every part projects into the image, the door
    // centre's depth is the door plane's, the frame posts are left and right of the leaf.
    let mut head = quiet.to_vec();
    head.push(o("image_scale", "0.5"));
    let (frame, gt) = render_cell(CellKind::Door, 4, 0, &head).unwrap();
    let classes: Vec<&str> = gt.iter().map(|g| g.class.as_str()).collect();
    assert_eq!(classes, ["door_plane", "door_handle", "lock", "keyhole", "doorplate", "light_switch"]);
    for g in &gt {
        let c = g.pixels_of_interest["centre"];
        assert!((0.0..320.0).contains(&c[0]) && (0.0..240.0).contains(&c[1]), "{} at {c:?}", g.class);
        assert!(g.attributes.contains_key("width_m") && g.attributes.contains_key("height_m"), "{} sizes", g.class);
    }
    let plane = &gt[0];
    let (l, r) = (plane.pixels_of_interest["frame_left_bottom"], plane.pixels_of_interest["frame_right_bottom"]);
    assert!(l[0] < plane.pixels_of_interest["centre"][0] && r[0] > plane.pixels_of_interest["centre"][0]);
    let depth = frame.depth.as_ref().unwrap();
    let cam = frame.rig.depth.unwrap();
    let centre = plane.points_of_interest["centre"];
    let p = frame
        .base_from_depth_camera()
        .inverse()
        .transform_point(&sightline_geometry::Point3::new(centre[0], centre[1], centre[2]));
    let dpx = cam.project(&p).unwrap();
    let z = depth.get(dpx.x.round() as u32, dpx.y.round() as u32).unwrap() as f64;
    assert!((z - p.z).abs() < 0.01, "door depth {z} vs {}", p.z);
}

#[test]
fn door_and_belt_are_deterministic_by_seed() {
    for (cell, knobs) in [
        (CellKind::Door, vec![o("image_scale", "0.25")]),
        (CellKind::Belt, vec![o("image_width_px", "320"), o("image_height_px", "240"), o("count", "4")]),
    ] {
        let (a, ga) = render_cell(cell, 7, 0, &knobs).unwrap();
        let (b, gb) = render_cell(cell, 7, 0, &knobs).unwrap();
        assert_eq!(a.color, b.color, "{cell}: same seed, same bytes");
        assert_eq!(serde_json::to_string(&ga).unwrap(), serde_json::to_string(&gb).unwrap());
        let (c, _) = render_cell(cell, 8, 0, &knobs).unwrap();
        assert_ne!(a.color, c.color, "{cell}: another seed, another frame");
    }
}

#[test]
fn shaver_poi_lies_on_the_object_and_poses_differ_in_blue() {
    let knobs = [
        o("image_width_px", "400"),
        o("image_height_px", "300"),
        o("count", "3"),
        o("poses", "back_up,side,back_down"),
        o("noise", "false"),
        o("blur_px", "0"),
        o("camera_height_m", "0.5"),
    ];
    let (frame, gt) = render_cell(CellKind::Belt, 2, 0, &knobs).unwrap();
    let states: Vec<_> = gt.iter().map(|g| g.state.clone().unwrap()).collect();
    assert_eq!(states, ["back_up", "side", "back_down"]);
    let heights: Vec<f64> = gt.iter().map(|g| g.attributes["height_m"].as_f64().unwrap()).collect();
    assert!(heights[0] != heights[1] && heights[1] != heights[2] && heights[0] != heights[2], "{heights:?}");
    for (g, h) in gt.iter().zip(&heights) {
        assert!((g.points_of_interest["poi"][2] - h).abs() < 1e-12);
        // The POI pixel is on the handle (white body or blue band), not on the dark belt.
        let c = rgb_at(&frame.color, g.pixels_of_interest["poi"]);
        assert!(c.iter().cloned().fold(0.0, f64::max) > 110.0, "{:?} POI pixel {c:?} is belt", g.state);
        let o = g.attributes["orientation_deg"].as_f64().unwrap();
        assert!(o > -90.0 && o <= 90.0);
    }
    // Blueness at the POI's top point: the band faces up in back_up, is hidden in back_down.
    let blue = |g: &sightline_scene::GtObject| {
        let c = rgb_at(&frame.color, g.pixels_of_interest["poi_top"]);
        c[2] - 0.5 * (c[0] + c[1])
    };
    assert!(blue(&gt[0]) > 60.0, "back_up band {}", blue(&gt[0]));
    assert!(blue(&gt[2]) < 20.0, "back_down band {}", blue(&gt[2]));
}

#[test]
fn door_and_belt_knobs_are_checked_by_name() {
    let err = render_cell(CellKind::Door, 1, 0, &[o("camera", "tail")]).unwrap_err().to_string();
    assert!(err.contains("camera") && err.contains("tail"), "{err}");
    let err = render_cell(CellKind::Door, 1, 0, &[o("door_width", "1")]).unwrap_err().to_string();
    assert!(err.contains("door_width") && err.contains("door_width_m"), "{err}");
    let err =
        render_cell(CellKind::Door, 1, 0, &[o("camera", "arm"), o("parts", "handle"), o("arm_target", "keyhole")])
            .unwrap_err()
            .to_string();
    assert!(err.contains("arm_target") && err.contains("lock"), "{err}");
    let err = render_cell(CellKind::Door, 1, 0, &[o("arm_eye", "1,2")]).unwrap_err().to_string();
    assert!(err.contains("arm_eye"), "{err}");
    let err = render_cell(CellKind::Belt, 1, 0, &[o("poses", "upside")]).unwrap_err().to_string();
    assert!(err.contains("poses") && err.contains("upside"), "{err}");
    let err = render_cell(CellKind::Belt, 1, 0, &[o("count", "0")]).unwrap_err().to_string();
    assert!(err.contains("count"), "{err}");
    let err =
        render_cell(CellKind::Belt, 1, 0, &[o("count", "40"), o("camera_height_m", "0.3")]).unwrap_err().to_string();
    assert!(err.contains("count") && err.contains("placed only"), "{err}");
}
