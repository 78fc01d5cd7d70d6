//! Real photographs with ground-truth homographies: the Oxford "Affine Covariant Regions" data
//! (Mikolajczyk et al., IJCV 2005), read from `$SIGHTLINE_DATA/oxford_affine` (see its
//! SOURCE.txt). Metric: mean distance of the 4 corners of img1, mapped by the estimated and by
//! the ground-truth homography, which must stay below 2 px.

use nalgebra::Matrix3;
use sightline_vision::features::{OrbConfig, detect_and_compute};
use sightline_vision::homography::{Homography, rectangle_corners};
use sightline_vision::{PlanarConfig, match_planar};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    let Some(dir) = std::env::var_os("SIGHTLINE_DATA") else {
        panic!("SIGHTLINE_DATA is not set (point it at the shared data folder)");
    };
    PathBuf::from(dir).join("oxford_affine")
}

fn read_h(path: &Path) -> Matrix3<f64> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: Vec<f64> = text.split_whitespace().map(|t| t.parse().expect("number")).collect();
    assert_eq!(v.len(), 9, "{}", path.display());
    Matrix3::from_row_slice(&v)
}

fn gray(path: &Path) -> image::GrayImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_luma8()
}

/// Runs ORB + matching + RANSAC on one pair and returns the corner error in px.
fn pair_error(seq_dir: &str, target: &str, truth: Matrix3<f64>) -> f64 {
    let dir = data_dir().join(seq_dir);
    let img1 = gray(&dir.join("img1.png"));
    let img2 = gray(&dir.join(format!("{target}.png")));
    let cfg = OrbConfig { n_features: 3000, ..OrbConfig::default() };
    let t0 = std::time::Instant::now();
    let f1 = detect_and_compute(&img1, &cfg).expect("features img1");
    let f2 = detect_and_compute(&img2, &cfg).expect("features target");
    let planar = match_planar(&f1, &f2, &PlanarConfig::default()).expect("planar match");
    let elapsed = t0.elapsed();
    let truth = Homography::from_matrix(truth).expect("regular ground truth");
    let corners = rectangle_corners(f64::from(img1.width()), f64::from(img1.height()));
    let err = planar.scene_from_reference.mean_transfer_difference(&truth, &corners);
    let refined = match_planar(&f1, &f2, &PlanarConfig { refine: true, ..PlanarConfig::default() })
        .expect("planar match with refinement");
    let err_refined = refined.scene_from_reference.mean_transfer_difference(&truth, &corners);
    println!("{seq_dir} img1->{target}: corner error without LM refinement {err:.3} px, with {err_refined:.3} px");
    println!(
        "{seq_dir} img1->{target}: {}x{} , kp {}/{}, tentative {}, inliers {}, iterations {}, corner error {err:.3} px, \
         convex {}, skew {:.1} deg ({:.0} ms)",
        img1.width(),
        img1.height(),
        f1.len(),
        f2.len(),
        planar.tentative_matches,
        planar.inlier_count,
        planar.iterations,
        planar.quad.convex,
        planar.quad.max_skew_deg,
        elapsed.as_secs_f64() * 1e3
    );
    err
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn bikes_img1_to_img2() {
    let h = read_h(&data_dir().join("H/bikes/H1to2p"));
    let err = pair_error("bikes", "img2", h);
    assert!(err < 2.0, "corner error {err} px");
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn bikes_img1_to_img3() {
    let h = read_h(&data_dir().join("H/bikes/H1to3p"));
    let err = pair_error("bikes", "img3", h);
    assert!(err < 2.0, "corner error {err} px");
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn graf_halfres_img1_to_img2() {
    // Ground truth is for the full-resolution images: H_half = S · H · S⁻¹, S = diag(½, ½, 1).
    let s = Matrix3::new(0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0);
    let s_inv = Matrix3::new(2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0);
    let h = s * read_h(&data_dir().join("H/graf/H1to2p")) * s_inv;
    let err = pair_error("graf_halfres", "img2", h);
    assert!(err < 2.0, "corner error {err} px");
}
