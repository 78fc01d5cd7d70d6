//! `UndistortMap` turns an image taken through a distorting lens into the ideal pinhole image.

use sightline_geometry::{Distortion, PinholeCamera, UndistortMap};

/// A checkerboard of 16-pixel squares in the ideal (undistorted) image plane.
fn checker(u: f64, v: f64) -> u8 {
    if ((u / 16.0).floor() as i64 + (v / 16.0).floor() as i64) % 2 == 0 { 220 } else { 30 }
}

#[test]
fn undistorting_a_distorted_checkerboard_restores_it() {
    let camera = PinholeCamera::new(320, 240, 300.0, 300.0, 159.5, 119.5).with_distortion(Distortion {
        k1: -0.28,
        k2: 0.08,
        p1: 0.001,
        p2: -0.0005,
        k3: 0.0,
    });
    // The distorted photograph: the pixel at distorted position (u, v) shows what the ideal
    // camera sees at the undistorted position of the same ray.
    let mut distorted = vec![0u8; 320 * 240];
    for v in 0..240 {
        for u in 0..320 {
            let (x, y) = camera.normalized(&sightline_geometry::Pixel::new(u as f64, v as f64));
            distorted[v * 320 + u] = checker(camera.fx * x + camera.cx, camera.fy * y + camera.cy);
        }
    }
    let map = UndistortMap::new(&camera);
    let mut restored = vec![0u8; 320 * 240];
    map.undistort_image(&distorted, 1, &mut restored).unwrap();
    let mut compared = 0;
    let mut agree = 0;
    for v in 20..220 {
        for u in 20..300 {
            compared += 1;
            let ideal = checker(u as f64, v as f64);
            if (restored[v * 320 + u] as i32 - ideal as i32).abs() < 60 {
                agree += 1;
            }
        }
    }
    let fraction = agree as f64 / compared as f64;
    // Disagreement only along square edges (bilinear blending over one pixel).
    assert!(fraction > 0.9, "only {fraction:.3} of pixels restored");
    // Without undistortion the distorted image disagrees far more.
    let raw_agree = (20..220)
        .flat_map(|v| (20..300).map(move |u| (u, v)))
        .filter(|&(u, v)| (distorted[v * 320 + u] as i32 - checker(u as f64, v as f64) as i32).abs() < 60)
        .count() as f64
        / compared as f64;
    assert!(raw_agree < fraction - 0.1, "distorted {raw_agree:.3} vs restored {fraction:.3}");
    let mut wrong_size = vec![0u8; 10];
    assert!(map.undistort_image(&distorted, 1, &mut wrong_size).is_err());
}
