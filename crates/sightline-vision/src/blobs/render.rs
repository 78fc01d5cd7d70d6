//! Filled ellipses on a grey belt, for the blob tests and `benches/blobs.rs`: exact truth
//! (centre, axes, angle) without data files. Not part of the library: the unit tests compile it
//! as `#[cfg(test)] mod render` and the bench through `#[path]`, so it uses nothing from the
//! crate.

use image::{GrayImage, Luma};

/// An ellipse: centre `(x, y)` px, semi-axes `a ≥ b` px, and the angle of the `a` axis from the
/// image x axis towards +y (clockwise as displayed), radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// Centre `(x, y)`, px.
    pub centre: [f64; 2],
    /// Semi-major axis, px.
    pub a: f64,
    /// Semi-minor axis, px.
    pub b: f64,
    /// Angle of the major axis from +x towards +y, radians.
    pub angle: f64,
}

impl Ellipse {
    /// Whether the point `(x, y)` lies inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        (u / self.a).powi(2) + (v / self.b).powi(2) <= 1.0
    }
}

/// Sets to `value` every pixel whose centre lies inside `ellipse`.
pub fn fill_ellipse(image: &mut GrayImage, ellipse: &Ellipse, value: u8) {
    let [cx, cy] = ellipse.centre;
    let (w, h) = (f64::from(image.width()), f64::from(image.height()));
    let (x0, x1) = ((cx - ellipse.a).floor().max(0.0), (cx + ellipse.a).ceil().min(w - 1.0));
    let (y0, y1) = ((cy - ellipse.a).floor().max(0.0), (cy + ellipse.a).ceil().min(h - 1.0));
    for y in y0 as u32..=y1 as u32 {
        for x in x0 as u32..=x1 as u32 {
            if ellipse.contains(f64::from(x), f64::from(y)) {
                image.put_pixel(x, y, Luma([value]));
            }
        }
    }
}

/// A `width` × `height` belt (grey ramp 40–80) with `columns` × `rows` bright (200) ellipses,
/// one per grid cell with a random size, angle and offset that keep it inside its cell; the
/// same seed gives the same frame.
pub fn ellipse_belt(width: u32, height: u32, columns: u32, rows: u32, seed: u64) -> (GrayImage, Vec<Ellipse>) {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut image = GrayImage::from_fn(width, height, |x, y| Luma([(40 + (x + y) * 40 / (width + height)) as u8]));
    let (cell_w, cell_h) = (f64::from(width) / f64::from(columns), f64::from(height) / f64::from(rows));
    let mut ellipses = Vec::new();
    for row in 0..rows {
        for column in 0..columns {
            let a = (0.25 + 0.2 * uniform()) * cell_w.min(cell_h);
            let b = a * (0.3 + 0.5 * uniform());
            let slack = (0.5 * cell_w.min(cell_h) - a - 2.0).max(0.0);
            let centre = [
                (f64::from(column) + 0.5) * cell_w + slack * (2.0 * uniform() - 1.0),
                (f64::from(row) + 0.5) * cell_h + slack * (2.0 * uniform() - 1.0),
            ];
            let ellipse = Ellipse { centre, a, b, angle: std::f64::consts::PI * uniform() };
            fill_ellipse(&mut image, &ellipse, 200);
            ellipses.push(ellipse);
        }
    }
    (image, ellipses)
}
