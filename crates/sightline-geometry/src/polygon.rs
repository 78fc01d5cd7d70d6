//! Plane polygons given as closed vertex lists: the even–odd point-in-polygon test over one or
//! more rings (an outline and its holes) and the signed distance to the boundary, shared by the
//! sheet application (part footprints) and the simulator (prism faces, where a fallen part may
//! land).

/// True when `p` lies inside the region bounded by `rings` by the even–odd rule: a ray from `p`
/// along +x crosses the rings' edges an odd number of times. Rings are closed implicitly (last
/// vertex to first); holes are rings of their own, in any orientation. Points exactly on an edge
/// may fall either way; empty rings count as no edges.
pub fn inside_even_odd<R: AsRef<[[f64; 2]]>>(rings: &[R], p: [f64; 2]) -> bool {
    let mut inside = false;
    for ring in rings {
        let ring = ring.as_ref();
        for (i, a) in ring.iter().enumerate() {
            let b = ring[(i + 1) % ring.len()];
            if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `p` to the closed polygon's boundary, positive inside and negative outside
/// (even–odd rule), in the polygon's units. `-∞` for an empty polygon.
pub fn signed_edge_distance(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for (i, a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % polygon.len()];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len_sq = dx * dx + dy * dy;
        let t = if len_sq > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
        let (ex, ey) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
        best = best.min(ex * ex + ey * ey);
    }
    if inside_even_odd(&[polygon], p) { best.sqrt() } else { -best.sqrt() }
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

    #[test]
    fn rings_with_holes_by_the_even_odd_rule() {
        let outline = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        // A hole wound the same way as the outline, and an island inside the hole.
        let hole = vec![[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]];
        let island = vec![[1.5, 1.5], [2.5, 1.5], [2.5, 2.5], [1.5, 2.5]];
        let rings = [outline.clone(), hole.clone(), island];
        assert!(inside_even_odd(&rings, [0.5, 0.5]));
        assert!(!inside_even_odd(&rings, [1.2, 2.0]));
        assert!(inside_even_odd(&rings, [2.0, 2.0]));
        assert!(!inside_even_odd(&rings, [5.0, 2.0]));
        assert!(!inside_even_odd(&[hole.clone(), outline.clone()], [2.0, 2.0]), "ring order does not matter");
        let l_shape = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        assert!(inside_even_odd(&[l_shape], [0.5, 1.5]));
        assert!(!inside_even_odd(&[l_shape], [1.5, 1.5]));
        let empty: [&[[f64; 2]]; 2] = [&[], &outline];
        assert!(inside_even_odd(&empty, [2.0, 2.0]));
        assert!(!inside_even_odd::<Vec<[f64; 2]>>(&[], [2.0, 2.0]));
    }
}
