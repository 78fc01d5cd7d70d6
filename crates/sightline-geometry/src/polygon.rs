//! Plane polygons given as closed vertex lists: the signed distance to the boundary, shared by
//! the sheet application (part footprints) and the simulator (where a fallen part may land).

/// Distance from `p` to the closed polygon's boundary, positive inside and negative outside
/// (even–odd rule), in the polygon's units. `-∞` for an empty polygon.
pub fn signed_edge_distance(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut inside = false;
    let mut best = f64::INFINITY;
    for (i, a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % polygon.len()];
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
            inside = !inside;
        }
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len_sq = dx * dx + dy * dy;
        let t = if len_sq > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
        let (ex, ey) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
        best = best.min(ex * ex + ey * ey);
    }
    if inside { best.sqrt() } else { -best.sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_distances() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!((signed_edge_distance(&square, [0.5, 0.5]) - 0.5).abs() < 1e-12);
        assert!((signed_edge_distance(&square, [0.9, 0.5]) - 0.1).abs() < 1e-12);
        assert!((signed_edge_distance(&square, [1.5, 0.5]) + 0.5).abs() < 1e-12);
        assert!((signed_edge_distance(&square, [2.0, 2.0]) + 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(signed_edge_distance(&[], [0.0, 0.0]), f64::NEG_INFINITY);
    }
}
