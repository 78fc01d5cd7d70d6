//! Tests against peer outputs in `$SIGHTLINE_DATA/oracles/` (ignored without the data).

use sightline_geometry::{Point3, kabsch};
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(std::env::var("SIGHTLINE_DATA").expect("SIGHTLINE_DATA names the shared data folder"))
}

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn kabsch_matches_scipy_numpy_oracle() {
    let text = std::fs::read_to_string(data_dir().join("oracles/kabsch_oracle.json")).unwrap();
    let oracle: serde_json::Value = serde_json::from_str(&text).unwrap();
    let points = |key: &str| -> Vec<Point3> {
        oracle[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| Point3::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()))
            .collect()
    };
    let fit = kabsch(&points("src"), &points("dst")).unwrap();
    let rotation = fit.b_from_a.rotation_matrix();
    let translation = fit.b_from_a.translation();
    for row in 0..3 {
        for col in 0..3 {
            let expected = oracle["R_kabsch"][row][col].as_f64().unwrap();
            assert!(
                (rotation[(row, col)] - expected).abs() < 1e-9,
                "R[{row}][{col}] {} vs {expected}",
                rotation[(row, col)]
            );
        }
        let expected = oracle["t_kabsch"][row].as_f64().unwrap();
        assert!((translation[row] - expected).abs() < 1e-9, "t[{row}] {} vs {expected}", translation[row]);
    }
    let rms = oracle["rmsd_m"].as_f64().unwrap();
    assert!((fit.rms_m - rms).abs() < 1e-9, "rms {} vs {rms}", fit.rms_m);
}
