use super::render::{Ellipse, ellipse_belt, fill_ellipse};
use super::*;
use image::{GrayImage, Luma};
use proptest::prelude::*;
use std::path::PathBuf;

/// A mask from a row-major bit pattern.
fn mask_from(width: u32, height: u32, bits: &[bool]) -> GrayImage {
    GrayImage::from_fn(width, height, |x, y| Luma([if bits[(y * width + x) as usize] { 255 } else { 0 }]))
}

/// Labels by breadth-first flood fill in raster order of the seeds (the independent oracle).
fn flood_labels(mask: &GrayImage, connectivity: Connectivity) -> Vec<u32> {
    let (w, h) = (mask.width() as i64, mask.height() as i64);
    let mut labels = vec![0u32; (w * h) as usize];
    let mut next = 0;
    for start in 0..(w * h) {
        if mask.as_raw()[start as usize] == 0 || labels[start as usize] != 0 {
            continue;
        }
        next += 1;
        labels[start as usize] = next;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let diagonal = dx != 0 && dy != 0;
                    if (dx == 0 && dy == 0) || (diagonal && connectivity == Connectivity::Four) {
                        continue;
                    }
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w || ny >= h {
                        continue;
                    }
                    let j = (ny * w + nx) as usize;
                    if mask.as_raw()[j] != 0 && labels[j] == 0 {
                        labels[j] = next;
                        stack.push(j as i64);
                    }
                }
            }
        }
    }
    labels
}

/// Per-pixel moments of the pixels with `label` (centroid x, y; σxx, σyy, σxy).
fn direct_moments(labels: &[u32], width: usize, label: u32) -> [f64; 5] {
    let points: Vec<(f64, f64)> = labels
        .iter()
        .enumerate()
        .filter(|(_, l)| **l == label)
        .map(|(i, _)| ((i % width) as f64, (i / width) as f64))
        .collect();
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let cy = points.iter().map(|p| p.1).sum::<f64>() / n;
    let m = |f: &dyn Fn(&(f64, f64)) -> f64| points.iter().map(f).sum::<f64>() / n;
    [cx, cy, m(&|p| (p.0 - cx) * (p.0 - cx)), m(&|p| (p.1 - cy) * (p.1 - cy)), m(&|p| (p.0 - cx) * (p.1 - cy))]
}

/// MATLAB's `regionprops` orientation and axes, transcribed from its algorithm (y negated,
/// `1/12` added, the two-branch `atan`): the oracle of [`Blob::to_matlab`].
fn matlab_reference(labels: &[u32], width: usize, label: u32) -> (f64, f64, f64) {
    let [_, _, xx, yy, xy] = direct_moments(labels, width, label);
    let (uxx, uyy, uxy) = (xx + 1.0 / 12.0, yy + 1.0 / 12.0, -xy);
    let common = ((uxx - uyy).powi(2) + 4.0 * uxy * uxy).sqrt();
    let major = 2.0 * 2f64.sqrt() * (uxx + uyy + common).sqrt();
    let minor = 2.0 * 2f64.sqrt() * (uxx + uyy - common).max(0.0).sqrt();
    let (num, den) = if uyy > uxx {
        (uyy - uxx + ((uyy - uxx).powi(2) + 4.0 * uxy * uxy).sqrt(), 2.0 * uxy)
    } else {
        (2.0 * uxy, uxx - uyy + ((uxx - uyy).powi(2) + 4.0 * uxy * uxy).sqrt())
    };
    let orientation = if num == 0.0 && den == 0.0 { 0.0 } else { (num / den).atan().to_degrees() };
    (orientation, major, minor)
}

/// Difference of two axis angles in degrees, modulo 180°.
fn axis_angle_difference_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn labelling_matches_flood_fill(
        bits in prop::collection::vec(prop::bool::weighted(0.45), 17 * 13),
        eight in any::<bool>(),
    ) {
        let mask = mask_from(17, 13, &bits);
        let connectivity = if eight { Connectivity::Eight } else { Connectivity::Four };
        let labelling = label_components(&mask, connectivity).unwrap();
        let expected = flood_labels(&mask, connectivity);
        prop_assert_eq!(labelling.label_image().into_raw(), expected.clone());
        for blob in labelling.blobs() {
            let [cx, cy, xx, yy, xy] = direct_moments(&expected, 17, blob.label);
            prop_assert!((blob.centroid_x - cx).abs() < 1e-9 && (blob.centroid_y - cy).abs() < 1e-9);
            prop_assert!((blob.sigma_xx - xx).abs() < 1e-9);
            prop_assert!((blob.sigma_yy - yy).abs() < 1e-9);
            prop_assert!((blob.sigma_xy - xy).abs() < 1e-9);
            let (orientation, major, minor) = matlab_reference(&expected, 17, blob.label);
            let matlab = blob.to_matlab();
            prop_assert!(axis_angle_difference_deg(matlab.orientation_deg, orientation) < 1e-6,
                "{} vs MATLAB {}", matlab.orientation_deg, orientation);
            prop_assert!(matlab.orientation_deg > -90.0 && matlab.orientation_deg <= 90.0);
            prop_assert!((matlab.major_axis_length - major).abs() < 1e-9);
            prop_assert!((matlab.minor_axis_length - minor).abs() < 1e-9);
            prop_assert_eq!(matlab.centroid, [blob.centroid_x + 1.0, blob.centroid_y + 1.0]);
        }
    }

    #[test]
    fn distance_transform_is_exact(bits in prop::collection::vec(prop::bool::weighted(0.8), 15 * 11)) {
        let mask = mask_from(15, 11, &bits);
        let distance = squared_distance_transform(&mask).unwrap();
        let background: Vec<(i64, i64)> =
            (0..15 * 11).filter(|&i| !bits[i]).map(|i| ((i % 15) as i64, (i / 15) as i64)).collect();
        for y in 0..11i64 {
            for x in 0..15i64 {
                let brute = background.iter().map(|&(bx, by)| (bx - x).pow(2) + (by - y).pow(2)).min();
                let got = distance.get_pixel(x as u32, y as u32)[0];
                prop_assert_eq!(got, brute.map_or(f64::INFINITY, |d| d as f64));
            }
        }
    }

    #[test]
    fn otsu_maximises_between_class_variance(pixels in prop::collection::vec(any::<u8>(), 2..300)) {
        let image = GrayImage::from_raw(pixels.len() as u32, 1, pixels.clone()).unwrap();
        let level = otsu_level(&image).unwrap();
        let variance = |t: u8| {
            let (lo, hi): (Vec<f64>, Vec<f64>) = (
                pixels.iter().filter(|&&v| v <= t).map(|&v| f64::from(v)).collect(),
                pixels.iter().filter(|&&v| v > t).map(|&v| f64::from(v)).collect(),
            );
            if lo.is_empty() || hi.is_empty() { return -1.0; }
            let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
            lo.len() as f64 * hi.len() as f64 * (mean(&lo) - mean(&hi)).powi(2)
        };
        let best = (0..=255u8).map(variance).fold(f64::NEG_INFINITY, f64::max);
        if best >= 0.0 {
            prop_assert!(variance(level) >= best * (1.0 - 1e-12), "level {} gives {} < {}", level, variance(level), best);
        }
    }

    #[test]
    fn adaptive_and_closing_match_brute_force(
        pixels in prop::collection::vec(any::<u8>(), 9 * 7),
        radius in 1u32..4,
        offset in -20i32..20,
    ) {
        let image = GrayImage::from_raw(9, 7, pixels).unwrap();
        let config = AdaptiveMean { radius, offset, foreground: Foreground::Brighter };
        let adaptive = adaptive_mean_threshold(&image, &config).unwrap();
        let window = |x: i64, y: i64, r: i64| {
            let mut values = Vec::new();
            for wy in (y - r).max(0)..=(y + r).min(6) {
                for wx in (x - r).max(0)..=(x + r).min(8) {
                    values.push(image.get_pixel(wx as u32, wy as u32)[0]);
                }
            }
            values
        };
        let closed = close_3x3(&adaptive).unwrap();
        let dilated = GrayImage::from_fn(9, 7, |x, y| {
            let mut v = 0;
            for wy in (y as i64 - 1).max(0)..=(y as i64 + 1).min(6) {
                for wx in (x as i64 - 1).max(0)..=(x as i64 + 1).min(8) {
                    v = v.max(adaptive.get_pixel(wx as u32, wy as u32)[0]);
                }
            }
            Luma([v])
        });
        for y in 0..7i64 {
            for x in 0..9i64 {
                let values = window(x, y, i64::from(radius));
                let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len() as f64;
                let v = f64::from(image.get_pixel(x as u32, y as u32)[0]);
                let expected = if v - mean > f64::from(offset) { 255 } else { 0 };
                prop_assert_eq!(adaptive.get_pixel(x as u32, y as u32)[0], expected);
                let mut eroded = 255;
                for wy in (y - 1).max(0)..=(y + 1).min(6) {
                    for wx in (x - 1).max(0)..=(x + 1).min(8) {
                        eroded = eroded.min(dilated.get_pixel(wx as u32, wy as u32)[0]);
                    }
                }
                prop_assert_eq!(closed.get_pixel(x as u32, y as u32)[0], eroded);
            }
        }
    }
}

#[test]
fn belt_frame_blobs_match_the_rendered_ellipses() {
    let (frame, ellipses) = ellipse_belt(640, 360, 8, 5, 3);
    let (_, blobs) = detect_blobs(&frame, &BlobConfig::default()).unwrap();
    assert_eq!(blobs.len(), ellipses.len());
    for e in &ellipses {
        let blob = blobs
            .iter()
            .min_by(|p, q| {
                let d = |b: &Blob| (b.centroid_x - e.centre[0]).hypot(b.centroid_y - e.centre[1]);
                d(p).total_cmp(&d(q))
            })
            .unwrap();
        // Digitisation error (and the closing's) of a filled ellipse against its exact centre and
        // angle: at most 0.13 px and 0.8° measured on these 40 ellipses (semi-axes 18–32 px by 5–26 px).
        assert!((blob.centroid_x - e.centre[0]).hypot(blob.centroid_y - e.centre[1]) < 0.2, "{blob:?} vs {e:?}");
        assert!((blob.major_axis_length - 2.0 * e.a).abs() < 1.0, "{blob:?} vs {e:?}");
        assert!((blob.minor_axis_length - 2.0 * e.b).abs() < 1.0, "{blob:?} vs {e:?}");
        // The rendered angle is from +x towards +y (clockwise as displayed): MATLAB's is its negative.
        let matlab = blob.to_matlab().orientation_deg;
        assert!(axis_angle_difference_deg(matlab, -e.angle.to_degrees()) < 1.0, "{matlab} vs {e:?}");
    }
}

#[test]
fn band_blobs_come_from_the_hsv_segmentation() {
    // Blue bands (hue 240°) on grey, the paper's band colour, and one red mark that must not pass.
    let mut image = image::RgbImage::from_pixel(160, 100, image::Rgb([120, 120, 120]));
    let mut paint = |e: &Ellipse, colour: [u8; 3]| {
        let mut mask = GrayImage::new(160, 100);
        fill_ellipse(&mut mask, e, 255);
        for (x, y, p) in mask.enumerate_pixels() {
            if p[0] != 0 {
                image.put_pixel(x, y, image::Rgb(colour));
            }
        }
    };
    let bands = [
        Ellipse { centre: [40.0, 30.0], a: 20.0, b: 8.0, angle: 0.3 },
        Ellipse { centre: [110.0, 65.0], a: 25.0, b: 10.0, angle: -1.0 },
    ];
    for e in &bands {
        paint(e, [30, 40, 200]);
    }
    paint(&Ellipse { centre: [40.0, 75.0], a: 15.0, b: 10.0, angle: 0.0 }, [200, 30, 30]);
    let blue = crate::preprocess::HsvSegmentation {
        hue_bands: vec![crate::preprocess::HueBand { min_deg: 200.0, max_deg: 260.0 }],
        min_saturation: 0.4,
        min_value: 0.2,
    };
    let (_, blobs) = detect_band_blobs(&image, &blue, &BlobConfig::default()).unwrap();
    assert_eq!(blobs.len(), 2, "{blobs:?}");
    for (blob, e) in blobs.iter().zip(&bands) {
        assert!((blob.centroid_x - e.centre[0]).hypot(blob.centroid_y - e.centre[1]) < 0.2, "{blob:?} vs {e:?}");
    }
}

#[test]
fn contrast_profile_finds_the_dark_band() {
    // A bright horizontal bar 80 × 20 px with a dark band over its last eighth (x ≥ 130).
    let mut mask = GrayImage::new(200, 80);
    let mut grey = GrayImage::from_pixel(200, 80, Luma([30]));
    for y in 30..50 {
        for x in 60..140 {
            mask.put_pixel(x, y, Luma([255]));
            grey.put_pixel(x, y, Luma([if x >= 130 { 60 } else { 200 }]));
        }
    }
    let labelling = label_components(&mask, Connectivity::Eight).unwrap();
    let blob = labelling.blobs()[0];
    assert!((blob.orientation_rad.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // Major axis 4·√(σxx) = 4·√((80² − 1) / 12) ≈ 92.4 px (the equivalent ellipse of a bar is
    // 2/√3 times its length): 6 points at ±7.7, ±23.1, ±38.5 px from x = 99.5, all on the bar.
    let profile = contrast_profile(&grey, &blob, 6).unwrap();
    assert_eq!(profile.centroid_value, 200.0);
    let half_step = blob.major_axis_length / 12.0;
    let first = if blob.major_axis_direction()[0] > 0.0 { 0 } else { 5 };
    assert!((profile.points[first][0] - (blob.centroid_x - 5.0 * half_step)).abs() < 1e-9);
    assert!((profile.points[first][1] - blob.centroid_y).abs() < 1e-9);
    let dark_end = 5 - first;
    assert_eq!(profile.strongest(), Some(dark_end));
    assert!((profile.diffs[dark_end] - 140.0).abs() < 1e-9, "{profile:?}");
    for (i, d) in profile.diffs.iter().enumerate() {
        if i != dark_end {
            assert_eq!(*d, 0.0, "{profile:?}");
        }
    }
    assert!(matches!(contrast_profile(&grey, &blob, 0), Err(crate::VisionError::InvalidParameter { name: "k", .. })));
    let tiny = GrayImage::new(50, 50);
    assert!(matches!(contrast_profile(&tiny, &blob, 3), Err(crate::VisionError::PointOutsideImage { .. })));
}

#[test]
fn touching_ellipses_split_into_two() {
    let left = Ellipse { centre: [60.3, 70.6], a: 34.0, b: 20.0, angle: 0.35 };
    let right = Ellipse { centre: [0.0, 0.0], a: 30.0, b: 22.0, angle: -0.6 };
    // Move the right ellipse along +x until it no longer overlaps the left one, then one pixel back.
    let overlaps = |e: &Ellipse| {
        (0..160).any(|y| {
            (0..220).any(|x| left.contains(f64::from(x), f64::from(y)) && e.contains(f64::from(x), f64::from(y)))
        })
    };
    let mut right = Ellipse { centre: [60.3, 78.2], ..right };
    while overlaps(&right) {
        right.centre[0] += 0.5;
    }
    right.centre[0] -= 1.0;
    let mut mask = GrayImage::new(220, 160);
    fill_ellipse(&mut mask, &left, 255);
    fill_ellipse(&mut mask, &right, 255);
    let labelling = label_components(&mask, Connectivity::Eight).unwrap();
    assert_eq!(labelling.blobs().len(), 1, "the ellipses must touch");
    let whole = labelling.blobs()[0];
    let pieces = split_touching(&labelling, &whole, &SplitConfig::default()).unwrap();
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    assert_eq!(pieces.iter().map(|p| p.area).sum::<u64>(), whole.area);
    for truth in [left, right] {
        let nearest = pieces
            .iter()
            .map(|p| (p.centroid_x - truth.centre[0]).hypot(p.centroid_y - truth.centre[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1.0, "centroid {nearest} px from {truth:?}: {pieces:?}");
    }
    // A single ellipse stays whole.
    let mut single = GrayImage::new(220, 160);
    fill_ellipse(&mut single, &left, 255);
    let labelling = label_components(&single, Connectivity::Eight).unwrap();
    let pieces = split_touching(&labelling, &labelling.blobs()[0], &SplitConfig::default()).unwrap();
    assert_eq!(pieces, vec![labelling.blobs()[0]]);
}

#[test]
fn bad_input_is_refused() {
    let empty = GrayImage::new(0, 4);
    assert!(matches!(otsu_level(&empty), Err(crate::VisionError::EmptyImage { .. })));
    assert!(matches!(label_components(&empty, Connectivity::Four), Err(crate::VisionError::EmptyImage { .. })));
    let image = GrayImage::new(4, 4);
    let zero_radius = AdaptiveMean { radius: 0, offset: 0, foreground: Foreground::Darker };
    assert!(matches!(
        adaptive_mean_threshold(&image, &zero_radius),
        Err(crate::VisionError::InvalidParameter { name: "radius", .. })
    ));
    let mut mask = GrayImage::new(4, 4);
    mask.put_pixel(1, 1, Luma([255]));
    let labelling = label_components(&mask, Connectivity::Four).unwrap();
    let blob = labelling.blobs()[0];
    let bad_ratio = SplitConfig { marker_ratio: 1.0, ..SplitConfig::default() };
    assert!(split_touching(&labelling, &blob, &bad_ratio).is_err());
    let stranger = Blob { label: 7, ..blob };
    assert!(split_touching(&labelling, &stranger, &SplitConfig::default()).is_err());
}

/// One row of `ellipse_blobs.csv` (scikit-image columns).
struct OracleBlob {
    area: u64,
    row: f64,
    col: f64,
    orientation_rad: f64,
    major: f64,
    minor: f64,
    eccentricity: f64,
}

fn data_dir() -> PathBuf {
    let Some(dir) = std::env::var_os("SIGHTLINE_DATA") else {
        panic!("SIGHTLINE_DATA is not set (point it at the shared data folder)");
    };
    PathBuf::from(dir)
}

fn read_oracle() -> Vec<OracleBlob> {
    let path = data_dir().join("oracles/ellipse_blobs.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let idx = ["area", "sk_centroid_row", "sk_centroid_col", "sk_orientation_rad", "sk_axis_major", "sk_axis_minor"]
        .map(column);
    let ecc = column("sk_eccentricity");
    lines
        .filter(|l| !l.is_empty())
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|t| t.parse().expect("number")).collect();
            OracleBlob {
                area: v[idx[0]] as u64,
                row: v[idx[1]],
                col: v[idx[2]],
                orientation_rad: v[idx[3]],
                major: v[idx[4]],
                minor: v[idx[5]],
                eccentricity: v[ecc],
            }
        })
        .collect()
}

/// The coins image through scikit-image's "Label image regions" pipeline (Otsu, 3×3 closing,
/// border blobs cleared, 8-connectivity, area ≥ 100: `peers/bench/ellipse.py`) against the
/// oracle scikit-image 0.26 wrote: centroids ≤ 0.1 px, orientations ≤ 0.5°, and MATLAB's
/// convention derived from scikit-image's as documented.
#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn coins_match_the_scikit_image_oracle() {
    let path = data_dir().join("skimage_coins/coins.png");
    let coins = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_luma8();
    assert_eq!(otsu_level(&coins).unwrap(), 107, "the oracle's Otsu level");
    let (_, blobs) = detect_blobs(&coins, &BlobConfig::default()).unwrap();
    let oracle = read_oracle();
    assert_eq!(blobs.len(), oracle.len());
    for o in &oracle {
        let blob = blobs
            .iter()
            .find(|b| (b.centroid_x - o.col).hypot(b.centroid_y - o.row) < 0.1)
            .unwrap_or_else(|| panic!("no blob within 0.1 px of ({}, {})", o.col, o.row));
        assert_eq!(blob.area, o.area);
        // The oracle prints 8 decimals of radians: 0.5° is far above its rounding.
        assert!((blob.orientation_rad - o.orientation_rad).abs().to_degrees() <= 0.5);
        assert!((blob.orientation_rad - o.orientation_rad).abs() < 1e-7);
        assert!((blob.major_axis_length - o.major).abs() < 1e-5 && (blob.minor_axis_length - o.minor).abs() < 1e-5);
        assert!((blob.eccentricity - o.eccentricity).abs() < 1e-5);
        let matlab = blob.to_matlab();
        assert!((matlab.centroid[0] - (o.col + 1.0)).abs() <= 0.1 && (matlab.centroid[1] - (o.row + 1.0)).abs() <= 0.1);
        let expected_deg = axis_angle_difference_deg(matlab.orientation_deg, o.orientation_rad.to_degrees() - 90.0);
        assert!(expected_deg <= 0.5, "MATLAB {} vs scikit-image {}", matlab.orientation_deg, o.orientation_rad);
    }
}
