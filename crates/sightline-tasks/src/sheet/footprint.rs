//! A part's region mapped into the depth image (step 1 of [`super::analyzer`]): the pixels whose
//! ray (Eq. 2 inverted, then Eq. 3 `base_from_camera`) meets the sheet plane inside the part's
//! inset outline, and those meeting the top of a part lying on the floor below its cut-out. The
//! regions are looked up on rasters of the sheet plane ([`InsetRaster`], 2 mm cells) filled in
//! time linear in the outline's vertices (module `raster`).

use super::config::SheetConfig;
use super::landing::LandingGrid;
use super::layout::Part;
use super::raster::{Grid, bounding_box, cells_at_least};
use nalgebra::Point3;
use sightline_geometry::{PinholeCamera, Pixel, RigidTransform};

/// A part's measuring circle mapped into the depth image (step 1 of [`super::analyzer`]).
#[derive(Debug, Clone)]
pub(super) struct PartMask {
    /// Circle radius, metres.
    pub(super) radius_m: f64,
    /// Circle centre in the depth image.
    pub(super) centre_px: Option<[f64; 2]>,
    /// Circle radius in the depth image at the centre's depth.
    pub(super) radius_px: Option<f64>,
    /// Row-major indices of the footprint's pixels inside the image.
    pub(super) pixels: Vec<u32>,
    /// Footprint pixels outside the image.
    pub(super) outside: usize,
    /// Pixels whose ray meets the top of a part lying on the floor on the landing grid, and
    /// their cells.
    pub(super) landing_pixels: Vec<u32>,
    pub(super) landing_cells: Vec<u32>,
    /// The places a part that fell through the cut-out can lie.
    pub(super) landing: LandingGrid,
    /// Radius of the measured region around the part centre, metres.
    pub(super) reach_m: f64,
    /// The part's outline in the sheet frame and its centre (for the whole-part refit).
    pub(super) outline: Vec<[f64; 2]>,
    pub(super) centre_xy: [f64; 2],
    /// Where the whole-part refit may take points: the outline inset by `edge_margin_m`.
    pub(super) inset: InsetRaster,
    /// Why the part cannot be seen at all, when so.
    pub(super) not_visible: Option<String>,
}

/// Maps a part into the depth image (step 1 of [`super::analyzer`]): its footprint on the sheet plane
/// inset by `edge_margin_m`, and its footprint on the top of a part lying on the floor straight
/// below the cut-out; plus the measuring circle for the picture.
pub(super) fn part_mask(
    camera: &PinholeCamera,
    base_from_camera: &RigidTransform,
    camera_from_base: &RigidTransform,
    part: &Part,
    cfg: &SheetConfig,
) -> PartMask {
    let (centre, radius_m) = part.measuring_circle();
    let outline = part.outline();
    let reach_m = cfg.radius_factor * part.inscribed_radius_m();
    let mut mask = PartMask {
        radius_m,
        centre_px: None,
        radius_px: None,
        pixels: Vec::new(),
        outside: 0,
        landing_pixels: Vec::new(),
        landing_cells: Vec::new(),
        landing: LandingGrid::default(),
        reach_m,
        outline: Vec::new(),
        centre_xy: [part.x_m, part.y_m],
        inset: InsetRaster::new(&outline, cfg.edge_margin_m),
        not_visible: None,
    };
    let centre_cam = camera_from_base.transform_point(&Point3::new(centre[0], centre[1], cfg.sheet_z_m));
    let Some(centre_px) = camera.project(&centre_cam) else {
        mask.not_visible =
            Some(format!("part centre is behind the camera (z = {:.3} m in the camera frame)", centre_cam.z));
        return mask;
    };
    mask.centre_px = Some([centre_px.x, centre_px.y]);
    mask.radius_px = Some(radius_m * camera.fx / centre_cam.z);
    let sheet =
        Footprint { region: &mask.inset, plane_z: cfg.sheet_z_m, within: Some(([part.x_m, part.y_m], reach_m)) };
    match sheet.pixels(camera, base_from_camera, camera_from_base) {
        Some((pixels, _, outside)) => (mask.pixels, mask.outside) = (pixels, outside),
        None => {
            mask.not_visible = Some("the part's footprint reaches behind the camera".to_string());
            return mask;
        }
    }
    // The landing grid's square on the top of a part lying on the floor.
    mask.landing = LandingGrid::new(part, &outline, cfg.fall_slide_m);
    let e = mask.landing.half_side_m();
    let square = [[-e, -e], [e, -e], [e, e], [-e, e]].map(|[x, y]| [part.x_m + x, part.y_m + y]);
    let landing_region = InsetRaster::new(&square, 0.0);
    let landing = Footprint {
        region: &landing_region,
        plane_z: cfg.sheet_z_m - cfg.floor_depth_m + cfg.thickness_m,
        within: None,
    };
    if let Some((pixels, hits, _)) = landing.pixels(camera, base_from_camera, camera_from_base) {
        for (pixel, [x, y]) in pixels.into_iter().zip(hits) {
            if let Some(cell) = mask.landing.cell(x - part.x_m, y - part.y_m) {
                mask.landing_pixels.push(pixel);
                mask.landing_cells.push(cell);
            }
        }
    }
    mask.outline = outline;
    mask
}

/// A polygon's inside less a margin on a grid of `CELL_M` cells (sheet frame; coarser for parts
/// over 8 m so that the grid stays within `MAX_CELLS`): one lookup per point where
/// [`signed_edge_distance`](sightline_geometry::polygon::signed_edge_distance) walks every edge,
/// for the footprint's pixels and the whole-part refit. Built by a scanline fill
/// ([`cells_at_least`]), in time linear in the outline's vertices.
#[derive(Debug, Clone)]
pub(super) struct InsetRaster {
    grid: Grid,
    inside: Vec<bool>,
}

impl InsetRaster {
    /// Cell side, metres: under a depth pixel's footprint on the sheet (≈ 2.8 mm at 1.7 m for the
    /// Kinect v1's 580 px focal length), so the region's edge moves by less than a pixel.
    const CELL_M: f64 = 0.002;
    /// Most cells of one raster (16 M: 16 MB).
    const MAX_CELLS: f64 = 16.0e6;

    pub(super) fn new(outline: &[[f64; 2]], margin_m: f64) -> Self {
        let (lo, hi) = bounding_box(outline);
        if !(lo[0].is_finite() && hi[0].is_finite() && lo[1].is_finite() && hi[1].is_finite()) {
            return Self { grid: Grid { origin: [0.0; 2], cell: Self::CELL_M, cols: 0, rows: 0 }, inside: Vec::new() };
        }
        // Grown by an outside margin, so that the cells around the outline are on the grid.
        let grow = (-margin_m).max(0.0);
        let (lo, hi) = ([lo[0] - grow, lo[1] - grow], [hi[0] + grow, hi[1] + grow]);
        let area = (hi[0] - lo[0] + Self::CELL_M) * (hi[1] - lo[1] + Self::CELL_M);
        let cell = Self::CELL_M.max((area / Self::MAX_CELLS).sqrt());
        let grid = Grid::covering(lo, hi, cell);
        Self { inside: cells_at_least(outline, &grid, margin_m), grid }
    }

    /// The grid's box in the sheet frame, `([x_min, y_min], [x_max, y_max])`.
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let g = &self.grid;
        (g.origin, [g.origin[0] + g.cols as f64 * g.cell, g.origin[1] + g.rows as f64 * g.cell])
    }

    #[inline]
    pub(super) fn contains(&self, x: f64, y: f64) -> bool {
        self.grid.cell_of(x, y).is_some_and(|(i, j)| self.inside[j * self.grid.cols + i])
    }
}

/// A region of a horizontal plane: the points of `region` (an outline less a margin) at height
/// `plane_z`, and within the disc `within` (centre, radius) when given.
struct Footprint<'a> {
    region: &'a InsetRaster,
    plane_z: f64,
    within: Option<([f64; 2], f64)>,
}

impl Footprint<'_> {
    /// The depth pixels whose ray (Eq. 2 inverted, then Eq. 3) meets the plane inside the region:
    /// row-major indices inside the image, where their rays meet the plane (`[x, y]`, base
    /// frame) and the count outside the image; `None` when the region reaches behind the camera.
    fn pixels(
        &self,
        camera: &PinholeCamera,
        base_from_camera: &RigidTransform,
        camera_from_base: &RigidTransform,
    ) -> Option<(Vec<u32>, Vec<[f64; 2]>, usize)> {
        // Image bounding box: the corners of the region's box.
        let (lo, hi) = self.region.bounds();
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (x, y) in [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])] {
            let px = camera.project(&camera_from_base.transform_point(&Point3::new(x, y, self.plane_z)))?;
            u0 = u0.min(px.x);
            v0 = v0.min(px.y);
            u1 = u1.max(px.x);
            v1 = v1.max(px.y);
        }
        let (u0, v0, u1, v1) =
            ((u0 - 2.0).floor() as i64, (v0 - 2.0).floor() as i64, (u1 + 2.0).ceil() as i64, (v1 + 2.0).ceil() as i64);
        let (w, h) = (camera.width as i64, camera.height as i64);
        let r = base_from_camera.rotation_matrix();
        let o = base_from_camera.translation();
        let (mut pixels, mut hits, mut outside) = (Vec::new(), Vec::new(), 0);
        for v in v0..=v1 {
            for u in u0..=u1 {
                let (rx, ry) = camera.normalized(&Pixel::new(u as f64, v as f64));
                // Ray direction in the base frame, meeting the plane.
                let dz = r[(2, 0)] * rx + r[(2, 1)] * ry + r[(2, 2)];
                if dz.abs() < 1e-12 {
                    continue;
                }
                let s = (self.plane_z - o.z) / dz;
                if s <= 0.0 {
                    continue;
                }
                let qx = o.x + s * (r[(0, 0)] * rx + r[(0, 1)] * ry + r[(0, 2)]);
                let qy = o.y + s * (r[(1, 0)] * rx + r[(1, 1)] * ry + r[(1, 2)]);
                if self.within.is_some_and(|(c, r)| (qx - c[0]).hypot(qy - c[1]) > r) || !self.region.contains(qx, qy) {
                    continue;
                }
                if u >= 0 && v >= 0 && u < w && v < h {
                    pixels.push((v * w + u) as u32);
                    hits.push([qx, qy]);
                } else {
                    outside += 1;
                }
            }
        }
        Some((pixels, hits, outside))
    }
}
