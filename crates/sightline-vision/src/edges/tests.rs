//! Canny against imageproc's (an independent implementation), step edges, segments on drawn
//! lines and contours of hand-computed shapes.

use super::*;
use crate::synthetic::textured_scene;
use image::{GrayImage, Luma};
use imageproc::drawing::{draw_filled_circle_mut, draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;
use proptest::prelude::*;

fn fixed(low: f32, high: f32) -> CannyConfig {
    CannyConfig { sigma: 1.4, thresholds: CannyThresholds::Fixed { low, high } }
}

/// Fraction of `a`'s edge pixels with an edge pixel of `b` within one pixel (8-neighbourhood).
fn matched_fraction(a: &GrayImage, b: &GrayImage) -> f64 {
    let (w, h) = a.dimensions();
    let (mut total, mut matched) = (0usize, 0usize);
    for (x, y, p) in a.enumerate_pixels() {
        if p[0] == 0 {
            continue;
        }
        total += 1;
        let near = (y.saturating_sub(1)..=(y + 1).min(h - 1))
            .any(|v| (x.saturating_sub(1)..=(x + 1).min(w - 1)).any(|u| b.get_pixel(u, v)[0] != 0));
        matched += usize::from(near);
    }
    if total == 0 { 1.0 } else { matched as f64 / total as f64 }
}

fn edge_count(image: &GrayImage) -> usize {
    image.pixels().filter(|p| p[0] != 0).count()
}

/// Equal within one pixel to imageproc's Canny on cluttered scenes. With one threshold
/// (hysteresis has nothing to follow) at least 99 % of either map's edge pixels have one of the
/// other's within one pixel; the rest comes from the smoothing's rounding (ours keeps 1/16
/// level, imageproc truncates to whole levels twice), and ours has fewer pixels since imageproc
/// keeps both pixels of a tied maximum (two-pixel lines). With two thresholds, 99 % of
/// imageproc's edge pixels are still near ours, but ours has more: imageproc's hysteresis skips
/// the north and north-east neighbours and so drops the weak parts of edges that leave their
/// strong seed upwards (measured: 4–15 % of our pixels on these scenes).
#[test]
fn canny_matches_imageproc_within_one_pixel() {
    for (seed, low, high) in
        [(1, 60.0, 60.0), (2, 30.0, 30.0), (3, 120.0, 120.0), (1, 40.0, 100.0), (2, 20.0, 60.0), (3, 80.0, 200.0)]
    {
        let image = textured_scene(320, 240, seed);
        let ours = canny(&image, &fixed(low, high)).expect("canny").edges;
        let theirs = imageproc::edges::canny(&image, low, high);
        let (theirs_near_ours, ours_near_theirs) = (matched_fraction(&theirs, &ours), matched_fraction(&ours, &theirs));
        let (n_ours, n_theirs) = (edge_count(&ours), edge_count(&theirs));
        let report = format!(
            "seed {seed}, thresholds ({low}, {high}): {n_ours} edge pixels vs imageproc's {n_theirs}; \
             theirs near ours {theirs_near_ours:.4}, ours near theirs {ours_near_theirs:.4}"
        );
        assert!(theirs_near_ours >= 0.99, "{report}");
        if low == high {
            assert!(ours_near_theirs >= 0.99, "{report}");
            assert!(n_ours <= n_theirs && n_ours * 10 >= n_theirs * 8, "{report}");
        }
    }
}

#[test]
fn canny_rejects_bad_input() {
    assert!(matches!(
        canny(&GrayImage::new(0, 5), &CannyConfig::default()),
        Err(crate::VisionError::EmptyImage { .. })
    ));
    assert!(matches!(
        canny(&GrayImage::new(2, 5), &CannyConfig::default()),
        Err(crate::VisionError::ImageTooSmall { .. })
    ));
    let image = GrayImage::new(8, 8);
    for config in [
        fixed(10.0, 5.0),
        fixed(-1.0, 5.0),
        fixed(1.0, f32::NAN),
        CannyConfig { sigma: 0.0, ..CannyConfig::default() },
        CannyConfig {
            thresholds: CannyThresholds::Auto { non_edge_fraction: 1.0, low_ratio: 0.4 },
            ..CannyConfig::default()
        },
    ] {
        assert!(matches!(canny(&image, &config), Err(crate::VisionError::InvalidParameter { .. })), "{config:?}");
    }
}

/// Automatic thresholds: `high` leaves the asked fraction of pixels below it.
#[test]
fn automatic_thresholds_follow_the_histogram() {
    let image = textured_scene(200, 150, 4);
    let config = CannyConfig {
        thresholds: CannyThresholds::Auto { non_edge_fraction: 0.8, low_ratio: 0.5 },
        ..CannyConfig::default()
    };
    let result = canny(&image, &config).expect("canny");
    assert!((result.low - 0.5 * result.high).abs() < 1e-4);
    assert!(result.high > 0.0 && edge_count(&result.edges) > 0);
    // At the same thresholds given by hand the map is the same.
    assert_eq!(canny(&image, &fixed(result.low, result.high)).expect("canny").edges, result.edges);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// An ideal vertical or horizontal step between columns (rows) `at − 1` and `at` gives,
    /// on every interior line across it, exactly one edge pixel, at `at − 1` or `at`.
    #[test]
    fn step_edge_gives_one_pixel_line(at in 3u32..37, dark in 0u8..100, contrast in 40u8..155, vertical in any::<bool>()) {
        // 40 px across the step, 30 lines along it.
        let (across, lines) = (40u32, 30u32);
        let (w, h) = if vertical { (across, lines) } else { (lines, across) };
        let pixel = |k: u32, line: u32| if vertical { (k, line) } else { (line, k) };
        let image = GrayImage::from_fn(w, h, |x, y| Luma([if (if vertical { x } else { y }) < at { dark } else { dark + contrast }]));
        let edges = canny(&image, &fixed(10.0, 20.0)).expect("canny").edges;
        for line in 1..lines - 1 {
            let hits: Vec<u32> = (0..across)
                .filter(|&k| {
                    let (x, y) = pixel(k, line);
                    edges.get_pixel(x, y)[0] != 0
                })
                .collect();
            prop_assert!(hits.len() == 1 && (hits[0] + 1 == at || hits[0] == at), "line {line}: {hits:?}, step at {at}");
        }
    }

    /// A straight dark/bright boundary at any angle: every edge pixel lies within 1 px of it and
    /// the segment found on it has its angle within 2°.
    #[test]
    fn oblique_step_gives_a_segment_on_the_line(angle_deg in 0.0f64..180.0, offset in -10.0f64..10.0) {
        let (w, h) = (80u32, 80u32);
        let (s, c) = angle_deg.to_radians().sin_cos();
        let (cx, cy) = (40.0 + offset, 40.0);
        // The boundary through (cx, cy) with direction (c, s); its normal (−s, c).
        let side = |x: f64, y: f64| -(x - cx) * s + (y - cy) * c;
        let image = GrayImage::from_fn(w, h, |x, y| Luma([if side(f64::from(x), f64::from(y)) < 0.0 { 60 } else { 180 }]));
        let edges = canny(&image, &fixed(20.0, 50.0)).expect("canny").edges;
        for (x, y, p) in edges.enumerate_pixels() {
            if p[0] != 0 {
                prop_assert!(side(f64::from(x), f64::from(y)).abs() <= 1.0, "edge pixel ({x}, {y}) off the line");
            }
        }
        let segments = detect_segments(&edges, &SegmentConfig::default()).expect("segments");
        let best = segments.first().copied();
        prop_assert!(best.is_some(), "no segment");
        let Some(best) = best else { return Ok(()) };
        let difference = (best.angle.to_degrees() - angle_deg).abs();
        prop_assert!(difference.min(180.0 - difference) <= 2.0, "segment angle {} vs {angle_deg}", best.angle.to_degrees());
        prop_assert!(best.length >= 60.0, "segment length {}", best.length);
    }
}

/// Drawn lines come back as segments with their length, angle and full support; a dashed
/// line is merged into one segment whose score is its inked fraction.
#[test]
fn segments_of_drawn_lines() {
    let mut edges = GrayImage::new(200, 200);
    draw_line_segment_mut(&mut edges, (20.0, 10.0), (30.0, 190.0), Luma([255]));
    draw_line_segment_mut(&mut edges, (60.0, 100.0), (180.0, 100.0), Luma([255]));
    // Dashes of 12 px every 18 px: gaps of 6 px, under the default merge gap.
    for k in 0..8 {
        let y0 = 20.0 + 18.0 * k as f32;
        draw_line_segment_mut(&mut edges, (150.0, y0), (150.0, y0 + 11.0), Luma([255]));
    }
    let segments = detect_segments(&edges, &SegmentConfig::default()).expect("segments");
    assert_eq!(segments.len(), 3, "{segments:#?}");
    let slanted = segments.iter().find(|s| s.midpoint().x < 40.0).expect("slanted line");
    assert!((slanted.length - (10f64.hypot(180.0))).abs() < 1.5, "{slanted:?}");
    assert!((slanted.angle_from_vertical_deg() - (10f64 / 180.0).atan().to_degrees()).abs() < 0.5, "{slanted:?}");
    assert!(slanted.score > 0.99, "{slanted:?}");
    let horizontal = segments.iter().find(|s| s.angle_from_vertical_deg() > 80.0).expect("horizontal line");
    assert!((horizontal.length - 120.0).abs() < 1.5 && horizontal.score > 0.99, "{horizontal:?}");
    let dashed = segments.iter().find(|s| (s.midpoint().x - 150.0).abs() < 1.0).expect("dashed line");
    assert!((dashed.length - 137.0).abs() < 1.5, "{dashed:?}");
    // 138 samples; each of the 7 gaps of 6 px leaves 4 with no ink within one pixel.
    assert!((dashed.score - (138.0 - 7.0 * 4.0) / 138.0).abs() < 1e-9, "{dashed:?}");
}

#[test]
fn segments_reject_bad_input() {
    let edges = GrayImage::new(10, 10);
    assert!(matches!(
        detect_segments(&GrayImage::new(0, 3), &SegmentConfig::default()),
        Err(crate::VisionError::EmptyImage { .. })
    ));
    for config in [
        SegmentConfig { min_length: -1.0, ..SegmentConfig::default() },
        SegmentConfig { max_deviation: f64::NAN, ..SegmentConfig::default() },
        SegmentConfig { merge_angle_deg: 91.0, ..SegmentConfig::default() },
    ] {
        assert!(
            matches!(detect_segments(&edges, &config), Err(crate::VisionError::InvalidParameter { .. })),
            "{config:?}"
        );
    }
}

#[test]
fn door_frame_is_the_strongest_near_vertical_pair() {
    let mut edges = GrayImage::new(320, 240);
    // Posts: long near-vertical lines at x ≈ 60 and x ≈ 250; distractors: a short vertical
    // line, a long line 40° from vertical and a long horizontal (the lintel).
    draw_line_segment_mut(&mut edges, (60.0, 10.0), (64.0, 230.0), Luma([255]));
    draw_line_segment_mut(&mut edges, (250.0, 5.0), (248.0, 235.0), Luma([255]));
    draw_line_segment_mut(&mut edges, (100.0, 100.0), (100.0, 160.0), Luma([255]));
    draw_line_segment_mut(&mut edges, (200.0, 20.0), (200.0 + 200.0 * 40f32.to_radians().tan(), 220.0), Luma([255]));
    draw_line_segment_mut(&mut edges, (60.0, 8.0), (250.0, 8.0), Luma([255]));
    let segments = detect_segments(&edges, &SegmentConfig::default()).expect("segments");
    let frame = door_frame_lines(&segments, 160.0, 30.0).expect("door frame");
    assert!((frame.left.midpoint().x - 62.0).abs() < 1.0 && frame.left.length > 200.0, "{frame:?}");
    assert!((frame.right.midpoint().x - 249.0).abs() < 1.0 && frame.right.length > 200.0, "{frame:?}");
    assert!(door_frame_lines(&segments, 10.0, 30.0).is_none(), "nothing left of column 10");
    assert_eq!(near_vertical(&segments, 30.0).count(), 3);
}

fn filled(width: u32, height: u32, draw: impl FnOnce(&mut GrayImage)) -> GrayImage {
    let mut mask = GrayImage::new(width, height);
    draw(&mut mask);
    mask
}

#[test]
fn square_is_a_perfect_rectangle() {
    let mask = filled(40, 40, |m| draw_filled_rect_mut(m, Rect::at(5, 8).of_size(20, 12), Luma([255])));
    let contours = find_contours(&mask).expect("contours");
    assert_eq!(contours.len(), 1);
    assert_eq!(contours[0].kind, BorderKind::Outer);
    // The border's pixels: the perimeter of a 20 × 12 block.
    assert_eq!(contours[0].points.len(), 2 * (19 + 11));
    let f = shape_features(&contours[0].points).expect("features");
    assert!((f.area - 19.0 * 11.0).abs() < 1e-9, "{f:?}");
    assert!((f.rectangularity() - 1.0).abs() < 1e-9, "{f:?}");
    assert!((f.circle_diameter - 19f64.hypot(11.0)).abs() < 1e-9, "{f:?}");
    assert!((f.centroid - nalgebra::Point2::new(14.5, 13.5)).norm() < 1e-9, "{f:?}");
}

#[test]
fn rotated_square_is_still_a_rectangle() {
    // A square turned 30°, drawn by its pixel centres.
    let (s, c) = 30f64.to_radians().sin_cos();
    let mask = GrayImage::from_fn(80, 80, |x, y| {
        let (dx, dy) = (f64::from(x) - 40.0, f64::from(y) - 40.0);
        Luma([if (c * dx + s * dy).abs() <= 15.0 && (-s * dx + c * dy).abs() <= 15.0 { 255 } else { 0 }])
    });
    let contours = find_contours(&mask).expect("contours");
    assert_eq!(contours.len(), 1);
    let f = shape_features(&contours[0].points).expect("features");
    assert!(f.rectangularity() > 0.93, "{f:?}");
}

#[test]
fn disc_fills_its_circle() {
    let mask = filled(100, 100, |m| draw_filled_circle_mut(m, (50, 50), 30, Luma([255])));
    let contours = find_contours(&mask).expect("contours");
    assert_eq!(contours.len(), 1);
    let f = shape_features(&contours[0].points).expect("features");
    assert!(f.circularity() > 0.95, "{f:?}");
    assert!((f.circle_diameter - 60.0).abs() <= 1.0, "{f:?}");
    assert!((f.centroid - nalgebra::Point2::new(50.0, 50.0)).norm() < 0.1, "{f:?}");
    // π/4 of its bounding square.
    assert!((f.rectangularity() - std::f64::consts::FRAC_PI_4).abs() < 0.03, "{f:?}");
}

#[test]
fn thin_lines_are_neither_rectangles_nor_discs() {
    for (from, to) in [((10.0, 20.0), (70.0, 20.0)), ((10.0, 10.0), (60.0, 70.0))] {
        let mask = filled(80, 80, |m| draw_line_segment_mut(m, from, to, Luma([255])));
        let contours = find_contours(&mask).expect("contours");
        assert_eq!(contours.len(), 1);
        let f = shape_features(&contours[0].points).expect("features");
        assert!(f.rectangularity() < 0.1 && f.circularity() < 0.05, "{from:?}–{to:?}: {f:?}");
        let length = f64::from(to.0 - from.0).hypot(f64::from(to.1 - from.1));
        assert!((f.circle_diameter - length).abs() < 1.5, "{f:?}");
    }
    // A curved thin arc: a ring's quarter, 2 px wide.
    let mask = GrayImage::from_fn(80, 80, |x, y| {
        let r = f64::from(x).hypot(f64::from(y));
        Luma([if (50.0..52.0).contains(&r) { 255 } else { 0 }])
    });
    let f = shape_features(&find_contours(&mask).expect("contours")[0].points).expect("features");
    assert!(f.rectangularity() < 0.2 && f.circularity() < 0.1, "arc: {f:?}");
}

/// A ring: outer border, hole border (child of it), and a dot in the hole (child of the hole).
#[test]
fn holes_and_nesting() {
    let mask = filled(60, 60, |m| {
        draw_filled_rect_mut(m, Rect::at(5, 5).of_size(50, 50), Luma([255]));
        draw_filled_rect_mut(m, Rect::at(15, 15).of_size(30, 30), Luma([0]));
        draw_filled_rect_mut(m, Rect::at(28, 28).of_size(1, 1), Luma([255]));
    });
    let contours = find_contours(&mask).expect("contours");
    let kinds: Vec<(BorderKind, Option<usize>, usize)> =
        contours.iter().map(|c| (c.kind, c.parent, c.points.len())).collect();
    assert_eq!(
        kinds,
        vec![(BorderKind::Outer, None, 4 * 49), (BorderKind::Hole, Some(0), 4 * 30), (BorderKind::Outer, Some(1), 1)]
    );
    assert!(find_contours(&GrayImage::new(0, 0)).is_err());
    assert!(find_contours(&GrayImage::new(5, 5)).expect("contours").is_empty());
}
