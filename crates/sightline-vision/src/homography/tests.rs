use super::*;
use proptest::prelude::*;

/// Deterministic uniform numbers in [0, 1) for test data.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn make_h(angle: f64, scale: f64, tx: f64, ty: f64, p1: f64, p2: f64) -> Homography {
    let (s, c) = angle.sin_cos();
    Homography::from_matrix(Matrix3::new(scale * c, -scale * s, tx, scale * s, scale * c, ty, p1, p2, 1.0))
        .expect("test homography is regular")
}

fn corners_640() -> [Point2<f64>; 4] {
    rectangle_corners(640.0, 480.0)
}

proptest! {
    #[test]
    fn dlt_recovers_exact_homographies(
        angle in -1.0f64..1.0,
        scale in 0.5f64..2.0,
        tx in -100.0f64..100.0,
        ty in -100.0f64..100.0,
        p1 in -4e-4f64..4e-4,
        p2 in -4e-4f64..4e-4,
        n in 4usize..40,
        seed in 0u64..1000,
    ) {
        let h = make_h(angle, scale, tx, ty, p1, p2);
        let mut rng = Lcg(seed);
        let corr: Vec<Correspondence> = (0..n)
            .map(|_| {
                let src = Point2::new(rng.next() * 640.0, rng.next() * 480.0);
                Correspondence { src, dst: h.project(src).expect("finite") }
            })
            .collect();
        // Skip the rare nearly-degenerate draws (three points almost collinear among four).
        let refs: Vec<&Correspondence> = corr.iter().collect();
        prop_assume!(n > 4 || HomographyEstimator::sample_ok(&refs));
        let est = dlt(&corr).expect("dlt");
        let err = est.mean_transfer_difference(&h, &corners_640());
        prop_assert!(err < 1e-6, "corner error {err} px");
        prop_assert!((est.matrix - h.matrix).norm() < 1e-6 * h.matrix.norm());
    }
}

fn noisy_outlier_set(seed: u64) -> (Homography, Vec<Correspondence>) {
    let h = make_h(0.3, 1.3, 40.0, -25.0, 2e-4, -1e-4);
    let mut rng = Lcg(seed);
    let corr = (0..200)
        .map(|i| {
            let src = Point2::new(rng.next() * 640.0, rng.next() * 480.0);
            let dst = if i % 2 == 0 {
                let p = h.project(src).expect("finite");
                // ±0.5 px uniform noise on inliers.
                Point2::new(p.x + rng.next() - 0.5, p.y + rng.next() - 0.5)
            } else {
                Point2::new(rng.next() * 900.0 - 100.0, rng.next() * 700.0 - 100.0)
            };
            Correspondence { src, dst }
        })
        .collect();
    (h, corr)
}

#[test]
fn ransac_recovers_homography_with_half_outliers_and_is_reproducible() {
    let (h, corr) = noisy_outlier_set(7);
    let config = RansacConfig { inlier_threshold: 2.0, max_iterations: 2000, confidence: 0.999, seed: 42 };
    let fit = estimate_homography(&corr, &config, 20).expect("ransac");
    let err = fit.model.mean_transfer_difference(&h, &corners_640());
    println!("corner error {err:.4} px, {} inliers, {} iterations", fit.inliers.len(), fit.iterations);
    assert!(err < 0.5, "corner error {err} px");
    // All true inliers (even indices) found, at most a few lucky outliers.
    let true_found = fit.inliers.iter().filter(|&&i| i % 2 == 0).count();
    assert_eq!(true_found, 100);
    assert!(fit.inliers.len() <= 105, "{} inliers", fit.inliers.len());
    let again = estimate_homography(&corr, &config, 20).expect("ransac");
    assert_eq!(again.model, fit.model);
    assert_eq!(again.inliers, fit.inliers);
    assert_eq!(again.iterations, fit.iterations);
}

#[test]
fn degenerate_and_short_inputs_are_typed_errors() {
    let line: Vec<Correspondence> = (0..6)
        .map(|i| {
            let p = Point2::new(f64::from(i) * 10.0, f64::from(i) * 5.0);
            Correspondence { src: p, dst: p }
        })
        .collect();
    assert_eq!(dlt(&line[..3]), Err(VisionError::TooFewCorrespondences { found: 3, needed: 4 }));
    assert_eq!(dlt(&line), Err(VisionError::DegenerateHomography { points: 6 }));
    let same = vec![line[0]; 5];
    assert_eq!(dlt(&same), Err(VisionError::DegenerateHomography { points: 5 }));
    let refs: Vec<&Correspondence> = line[..4].iter().collect();
    assert!(HomographyEstimator.fit_minimal(&refs).is_none());
    assert!(matches!(
        estimate_homography(&line, &RansacConfig { inlier_threshold: 1.0, ..RansacConfig::default() }, 4),
        Err(VisionError::Ransac(_))
    ));
    assert!(matches!(
        estimate_homography(&line[..2], &RansacConfig::default(), 4),
        Err(VisionError::TooFewCorrespondences { found: 2, needed: 4 })
    ));
}

#[test]
fn mirrored_samples_are_rejected() {
    let src = [(0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0)];
    let corr: Vec<Correspondence> =
        src.iter().map(|&(x, y)| Correspondence { src: Point2::new(x, y), dst: Point2::new(-x, y) }).collect();
    let refs: Vec<&Correspondence> = corr.iter().collect();
    assert!(HomographyEstimator.fit_minimal(&refs).is_none());
    // The plain DLT still solves it (a mirror is a valid homography).
    assert!(dlt(&corr).is_ok());
}

#[test]
fn rectangle_checks_report_geometry() {
    let id = Homography::identity().check_rectangle(200.0, 100.0);
    assert!(id.finite && id.convex && id.orientation_preserved);
    assert!((id.area - 20_000.0).abs() < 1e-9 && (id.area_ratio - 1.0).abs() < 1e-12);
    assert!((id.aspect_ratio - 2.0).abs() < 1e-12 && (id.reference_aspect_ratio - 2.0).abs() < 1e-12);
    assert!(id.max_skew_deg < 1e-9);

    let rotated = make_h(0.5, 2.0, 300.0, 10.0, 0.0, 0.0).check_rectangle(200.0, 100.0);
    assert!(rotated.convex && (rotated.area_ratio - 4.0).abs() < 1e-9 && rotated.max_skew_deg < 1e-9);

    // Shear by 0.5: corner angles 90° ± atan(0.5) = ±26.57°.
    let shear = Homography::from_matrix(Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)).expect("regular");
    let q = shear.check_rectangle(200.0, 100.0);
    assert!((q.max_skew_deg - 0.5f64.atan().to_degrees()).abs() < 1e-9, "{}", q.max_skew_deg);

    let mirror = Homography::from_matrix(Matrix3::new(-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)).expect("regular");
    let m = mirror.check_rectangle(200.0, 100.0);
    assert!(m.convex && !m.orientation_preserved);

    // The line at infinity crosses the rectangle: the projected quadrilateral self-intersects.
    let wild = Homography::from_matrix(Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -0.01, 0.0, 1.0)).expect("regular");
    assert!(!wild.check_rectangle(200.0, 100.0).convex);
}

/// Root-mean-square forward reprojection error, px.
fn rms(h: &Homography, corr: &[Correspondence]) -> f64 {
    let sum: f64 = corr.iter().map(|c| HomographyEstimator.residual(h, c).powi(2)).sum();
    (sum / corr.len() as f64).sqrt()
}

#[test]
fn refinement_lowers_the_reprojection_and_corner_errors_on_noisy_points() {
    // Strong perspective, points in one part of the image only: where the algebraic fit is
    // furthest from the maximum-likelihood one.
    let h = make_h(0.4, 1.1, 60.0, 30.0, 8e-4, -5e-4);
    let (mut dlt_err, mut lm_err) = (0.0, 0.0);
    for seed in 0..20u64 {
        let mut rng = Lcg(seed + 100);
        let corr: Vec<Correspondence> = (0..60)
            .map(|_| {
                let src = Point2::new(rng.next() * 400.0, rng.next() * 300.0);
                let p = h.project(src).expect("finite");
                // ±1.5 px uniform noise.
                Correspondence { src, dst: Point2::new(p.x + 3.0 * rng.next() - 1.5, p.y + 3.0 * rng.next() - 1.5) }
            })
            .collect();
        let algebraic = dlt(&corr).expect("dlt");
        let refined = refine_homography(&algebraic, &corr).expect("refine");
        assert!(rms(&refined, &corr) <= rms(&algebraic, &corr), "seed {seed}: cost went up");
        dlt_err += algebraic.mean_transfer_difference(&h, &corners_640());
        lm_err += refined.mean_transfer_difference(&h, &corners_640());
    }
    println!("mean corner error over 20 noisy sets: DLT {:.3} px, refined {:.3} px", dlt_err / 20.0, lm_err / 20.0);
    assert!(lm_err < 0.95 * dlt_err, "refined {lm_err} vs DLT {dlt_err}");

    // From a start off by several pixels it converges to the noise-free answer.
    let mut rng = Lcg(5);
    let exact: Vec<Correspondence> = (0..30)
        .map(|_| {
            let src = Point2::new(rng.next() * 640.0, rng.next() * 480.0);
            Correspondence { src, dst: h.project(src).expect("finite") }
        })
        .collect();
    let off = Homography::from_matrix(Matrix3::new(1.0, 0.01, 6.0, -0.01, 1.0, -4.0, 0.0, 0.0, 1.0) * h.matrix)
        .expect("regular");
    let refined = refine_homography(&off, &exact).expect("refine");
    assert!(refined.mean_transfer_difference(&h, &corners_640()) < 1e-6);
    assert!(matches!(
        refine_homography(&h, &exact[..3]),
        Err(VisionError::TooFewCorrespondences { found: 3, needed: 4 })
    ));
}
