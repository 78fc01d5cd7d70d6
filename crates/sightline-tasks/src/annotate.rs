//! Drawing helpers for annotated pictures: lines of any thickness, polylines and polygons,
//! outlined and filled circles, crosses, filled rectangles, text labels in the project's 5×7 bitmap
//! font ([`sightline_marks::font`]) scaled by an integer factor, and [`depth_to_grey`] (seed 003 Fig. 6b: darker = farther,
//! black = no reading).
//!
//! Coordinates are pixels with pixel centres at integer coordinates (OpenCV's convention): pixel
//! `(x, y)` covers `[x − ½, x + ½] × [y − ½, y + ½]`. Every shape is rasterised by testing pixel
//! centres against the exact geometry (distance to a segment, to a circle), so a shape looks the
//! same wherever it lies and anything outside the image is clipped silently.

use image::{Rgb, RgbImage};
use sightline_geometry::DepthImage;
use sightline_marks::font;

/// Green: an aligned / good target.
pub const GREEN: Rgb<u8> = Rgb([0, 200, 0]);
/// Orange: a tilted / doubtful target.
pub const ORANGE: Rgb<u8> = Rgb([255, 140, 0]);
/// Red: a fallen, absent or failed target.
pub const RED: Rgb<u8> = Rgb([230, 0, 0]);
/// Blue.
pub const BLUE: Rgb<u8> = Rgb([0, 90, 255]);
/// Yellow.
pub const YELLOW: Rgb<u8> = Rgb([255, 230, 0]);
/// White.
pub const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
/// Black.
pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);

/// Width of one glyph cell in font pixels (5 columns + 1 spacing).
pub const GLYPH_ADVANCE: u32 = font::GLYPH_W as u32 + 1;
/// Height of one text line in font pixels (7 rows + 1 spacing).
pub const LINE_HEIGHT: u32 = font::GLYPH_H as u32 + 1;
/// A character the font lacks: a hollow box.
const MISSING_GLYPH: [u8; 7] = [0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F];

/// Sets a pixel if it lies inside the image.
#[inline]
pub fn put_pixel(image: &mut RgbImage, x: i64, y: i64, color: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u64) < image.width() as u64 && (y as u64) < image.height() as u64 {
        image.put_pixel(x as u32, y as u32, color);
    }
}

/// Inclusive pixel range covering `[lo, hi]`, clipped to `0..size`; `None` when empty.
fn clip_range(lo: f64, hi: f64, size: u32) -> Option<(i64, i64)> {
    if !(lo.is_finite() && hi.is_finite()) || size == 0 {
        return None;
    }
    let first = lo.floor().max(0.0) as i64;
    let last = hi.ceil().min(size as f64 - 1.0) as i64;
    (first <= last).then_some((first, last))
}

/// Squared distance from `p` to the segment `a`–`b`.
fn distance_sq_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length_sq = dx * dx + dy * dy;
    let t = if length_sq > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length_sq).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (p[0] - (a[0] + t * dx), p[1] - (a[1] + t * dy));
    ex * ex + ey * ey
}

/// Draws the segment `from`–`to` with the given thickness in pixels (at least 1): every pixel
/// whose centre lies within `thickness / 2` of the segment.
pub fn draw_thick_line(image: &mut RgbImage, from: [f64; 2], to: [f64; 2], thickness: f64, color: Rgb<u8>) {
    let half = 0.5 * thickness.max(1.0);
    let reach_sq = half * half + 1e-9;
    let Some((x0, x1)) = clip_range(from[0].min(to[0]) - half, from[0].max(to[0]) + half, image.width()) else {
        return;
    };
    let Some((y0, y1)) = clip_range(from[1].min(to[1]) - half, from[1].max(to[1]) + half, image.height()) else {
        return;
    };
    for y in y0..=y1 {
        for x in x0..=x1 {
            if distance_sq_to_segment([x as f64, y as f64], from, to) <= reach_sq {
                image.put_pixel(x as u32, y as u32, color);
            }
        }
    }
}

/// Draws a one-pixel segment (8-connected).
pub fn draw_line(image: &mut RgbImage, from: [f64; 2], to: [f64; 2], color: Rgb<u8>) {
    draw_thick_line(image, from, to, 1.0, color);
}

/// Draws the segments joining consecutive `points`, and the last to the first when `closed`
/// (a polygon outline).
pub fn draw_polyline(image: &mut RgbImage, points: &[[f64; 2]], closed: bool, thickness: f64, color: Rgb<u8>) {
    for pair in points.windows(2) {
        draw_thick_line(image, pair[0], pair[1], thickness, color);
    }
    if closed && points.len() > 2 {
        draw_thick_line(image, points[points.len() - 1], points[0], thickness, color);
    }
}

/// Fills a polygon (even–odd rule, pixel centres inside the outline).
pub fn fill_polygon(image: &mut RgbImage, points: &[[f64; 2]], color: Rgb<u8>) {
    if points.len() < 3 {
        return;
    }
    let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
    let Some((y0, y1)) = clip_range(lo, hi, image.height()) else {
        return;
    };
    let mut crossings: Vec<f64> = Vec::with_capacity(points.len());
    for y in y0..=y1 {
        let yc = y as f64;
        crossings.clear();
        for (i, a) in points.iter().enumerate() {
            let b = points[(i + 1) % points.len()];
            if (a[1] <= yc) != (b[1] <= yc) {
                crossings.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
            }
        }
        crossings.sort_by(f64::total_cmp);
        for span in crossings.chunks_exact(2) {
            if let Some((x0, x1)) = clip_range(span[0], span[1], image.width()) {
                for x in x0..=x1 {
                    let xc = x as f64;
                    if xc >= span[0] && xc <= span[1] {
                        image.put_pixel(x as u32, y as u32, color);
                    }
                }
            }
        }
    }
}

/// Draws a circle outline: pixels whose centre lies within `thickness / 2` of the circle of
/// `radius` around `centre`.
pub fn draw_circle(image: &mut RgbImage, centre: [f64; 2], radius: f64, thickness: f64, color: Rgb<u8>) {
    let half = 0.5 * thickness.max(1.0);
    let outer = radius + half;
    let inner = (radius - half).max(0.0);
    let (inner_sq, outer_sq) = (inner * inner - 1e-9, outer * outer + 1e-9);
    let Some((x0, x1)) = clip_range(centre[0] - outer, centre[0] + outer, image.width()) else {
        return;
    };
    let Some((y0, y1)) = clip_range(centre[1] - outer, centre[1] + outer, image.height()) else {
        return;
    };
    for y in y0..=y1 {
        let dy = y as f64 - centre[1];
        for x in x0..=x1 {
            let dx = x as f64 - centre[0];
            let d_sq = dx * dx + dy * dy;
            if d_sq >= inner_sq && d_sq <= outer_sq {
                image.put_pixel(x as u32, y as u32, color);
            }
        }
    }
}

/// Fills the disc of `radius` around `centre` (pixel centres at distance ≤ radius).
pub fn fill_circle(image: &mut RgbImage, centre: [f64; 2], radius: f64, color: Rgb<u8>) {
    let reach_sq = radius * radius + 1e-9;
    let Some((x0, x1)) = clip_range(centre[0] - radius, centre[0] + radius, image.width()) else {
        return;
    };
    let Some((y0, y1)) = clip_range(centre[1] - radius, centre[1] + radius, image.height()) else {
        return;
    };
    for y in y0..=y1 {
        let dy = y as f64 - centre[1];
        for x in x0..=x1 {
            let dx = x as f64 - centre[0];
            if dx * dx + dy * dy <= reach_sq {
                image.put_pixel(x as u32, y as u32, color);
            }
        }
    }
}

/// Draws an upright cross (`+`) with arms of `half_size` pixels.
pub fn draw_cross(image: &mut RgbImage, centre: [f64; 2], half_size: f64, thickness: f64, color: Rgb<u8>) {
    let [x, y] = centre;
    draw_thick_line(image, [x - half_size, y], [x + half_size, y], thickness, color);
    draw_thick_line(image, [x, y - half_size], [x, y + half_size], thickness, color);
}

/// Draws a diagonal cross (`×`) with arms reaching `half_size` pixels along each axis.
pub fn draw_x(image: &mut RgbImage, centre: [f64; 2], half_size: f64, thickness: f64, color: Rgb<u8>) {
    let [x, y] = centre;
    draw_thick_line(image, [x - half_size, y - half_size], [x + half_size, y + half_size], thickness, color);
    draw_thick_line(image, [x - half_size, y + half_size], [x + half_size, y - half_size], thickness, color);
}

/// Fills the axis-aligned rectangle with top-left pixel `(x, y)` and the given size (clipped).
pub fn fill_rect(image: &mut RgbImage, x: i64, y: i64, width: u32, height: u32, color: Rgb<u8>) {
    let x0 = x.max(0);
    let y0 = y.max(0);
    let x1 = (x + width as i64).min(image.width() as i64);
    let y1 = (y + height as i64).min(image.height() as i64);
    for yy in y0..y1 {
        for xx in x0..x1 {
            image.put_pixel(xx as u32, yy as u32, color);
        }
    }
}

/// Size in pixels of `text` drawn at `scale` (lines split at `\n`): width of the longest line,
/// height of all lines. The last column/row of spacing is included.
pub fn text_size(text: &str, scale: u32) -> (u32, u32) {
    let scale = scale.max(1);
    let lines = text.split('\n');
    let (mut width, mut count) = (0u32, 0u32);
    for line in lines {
        width = width.max(line.chars().count() as u32 * GLYPH_ADVANCE * scale);
        count += 1;
    }
    (width, count * LINE_HEIGHT * scale)
}

/// Draws `text` with its top-left corner at pixel `(x, y)`, each font pixel a `scale × scale`
/// block; `\n` starts a new line. Characters outside the font are drawn as a hollow box.
/// Returns the drawn size, as [`text_size`].
pub fn draw_text(image: &mut RgbImage, x: i64, y: i64, text: &str, scale: u32, color: Rgb<u8>) -> (u32, u32) {
    let scale = scale.max(1);
    let s = scale as i64;
    for (row, line) in text.split('\n').enumerate() {
        let top = y + row as i64 * (LINE_HEIGHT as i64) * s;
        for (index, c) in line.chars().enumerate() {
            let left = x + index as i64 * (GLYPH_ADVANCE as i64) * s;
            let rows = font::glyph(c).unwrap_or(MISSING_GLYPH);
            for (row, bits) in rows.iter().enumerate() {
                for col in 0..font::GLYPH_W {
                    if bits >> (font::GLYPH_W - 1 - col) & 1 == 1 {
                        fill_rect(image, left + col as i64 * s, top + row as i64 * s, scale, scale, color);
                    }
                }
            }
        }
    }
    text_size(text, scale)
}

/// Draws `text` on a filled background box with a one-font-pixel margin, top-left at `(x, y)`;
/// readable on any picture. Returns the box size.
pub fn draw_label(
    image: &mut RgbImage,
    x: i64,
    y: i64,
    text: &str,
    scale: u32,
    color: Rgb<u8>,
    background: Rgb<u8>,
) -> (u32, u32) {
    let scale = scale.max(1);
    let (w, h) = text_size(text, scale);
    fill_rect(image, x, y, w + scale, h + scale, background);
    draw_text(image, x + scale as i64, y + scale as i64, text, scale, color);
    (w + scale, h + scale)
}

/// Renders depth as grey, as seed 003 Fig. 6b: `near` (and nearer) white (255), `far` (and
/// farther) dark grey (32), linear between; invalid pixels (NaN) black so "no reading" never
/// looks like "far".
pub fn depth_to_grey(depth: &DepthImage, near: f64, far: f64) -> RgbImage {
    let span = if (far - near).abs() > f64::EPSILON { far - near } else { 1.0 };
    let mut image = RgbImage::new(depth.width(), depth.height());
    for (pixel, &z) in image.pixels_mut().zip(depth.as_slice()) {
        if z.is_nan() {
            continue;
        }
        let t = ((z as f64 - near) / span).clamp(0.0, 1.0);
        let grey = (255.0 - t * (255.0 - 32.0)).round() as u8;
        *pixel = Rgb([grey, grey, grey]);
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(image: &RgbImage, color: Rgb<u8>) -> usize {
        image.pixels().filter(|p| **p == color).count()
    }

    #[test]
    fn horizontal_line_covers_its_pixels_exactly() {
        let mut image = RgbImage::new(20, 10);
        draw_line(&mut image, [2.0, 5.0], [12.0, 5.0], RED);
        assert_eq!(count(&image, RED), 11);
        assert_eq!(*image.get_pixel(2, 5), RED);
        assert_eq!(*image.get_pixel(12, 5), RED);
        assert_eq!(*image.get_pixel(13, 5), BLACK);
        assert_eq!(*image.get_pixel(7, 4), BLACK);
    }

    #[test]
    fn diagonal_line_is_connected() {
        let mut image = RgbImage::new(20, 20);
        draw_line(&mut image, [0.0, 0.0], [19.0, 19.0], WHITE);
        for i in 0..20 {
            assert_eq!(*image.get_pixel(i, i), WHITE);
        }
    }

    #[test]
    fn thick_line_has_its_thickness() {
        let mut image = RgbImage::new(30, 30);
        draw_thick_line(&mut image, [5.0, 15.0], [25.0, 15.0], 5.0, GREEN);
        let column: Vec<bool> = (0..30).map(|y| *image.get_pixel(15, y) == GREEN).collect();
        assert_eq!(column.iter().filter(|&&b| b).count(), 5);
        assert!(column[13] && column[17] && !column[12] && !column[18]);
    }

    #[test]
    fn shapes_outside_the_image_are_clipped() {
        let mut image = RgbImage::new(10, 10);
        draw_line(&mut image, [-50.0, -50.0], [-10.0, -3.0], RED);
        fill_circle(&mut image, [100.0, 100.0], 5.0, RED);
        draw_circle(&mut image, [f64::NAN, 3.0], 5.0, 1.0, RED);
        draw_text(&mut image, -100, -100, "ABC", 3, RED);
        assert_eq!(count(&image, RED), 0);
        draw_line(&mut image, [-5.0, 5.0], [50.0, 5.0], RED);
        assert_eq!(count(&image, RED), 10);
    }

    #[test]
    fn filled_circle_is_symmetric_and_has_the_right_area() {
        let mut image = RgbImage::new(101, 101);
        fill_circle(&mut image, [50.0, 50.0], 20.0, BLUE);
        let area = count(&image, BLUE) as f64;
        let expected = std::f64::consts::PI * 400.0;
        assert!((area - expected).abs() / expected < 0.03, "{area} vs {expected}");
        for (dx, dy) in [(20, 0), (0, 20)] {
            assert_eq!(*image.get_pixel(50 + dx, 50 + dy), BLUE);
            assert_eq!(*image.get_pixel(50 - dx, 50 - dy), BLUE);
        }
        assert_eq!(*image.get_pixel(71, 50), BLACK);
    }

    #[test]
    fn circle_outline_is_a_ring() {
        let mut image = RgbImage::new(101, 101);
        draw_circle(&mut image, [50.0, 50.0], 30.0, 3.0, ORANGE);
        assert_eq!(*image.get_pixel(50, 50), BLACK);
        assert_eq!(*image.get_pixel(80, 50), ORANGE);
        assert_eq!(*image.get_pixel(81, 50), ORANGE);
        assert_eq!(*image.get_pixel(79, 50), ORANGE);
        assert_eq!(*image.get_pixel(82, 50), BLACK);
        assert_eq!(*image.get_pixel(50, 20), ORANGE);
    }

    #[test]
    fn polygon_outline_and_fill() {
        let square = [[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]];
        let mut outline = RgbImage::new(30, 30);
        draw_polyline(&mut outline, &square, true, 1.0, WHITE);
        assert_eq!(count(&outline, WHITE), 40);
        let mut filled = RgbImage::new(30, 30);
        fill_polygon(&mut filled, &square, WHITE);
        // Half-open rows (the bottom edge row is not inside), full columns.
        assert_eq!(count(&filled, WHITE), 110);
    }

    #[test]
    fn cross_has_two_arms() {
        let mut image = RgbImage::new(21, 21);
        draw_cross(&mut image, [10.0, 10.0], 5.0, 1.0, YELLOW);
        assert_eq!(count(&image, YELLOW), 21);
        let mut image = RgbImage::new(21, 21);
        draw_x(&mut image, [10.0, 10.0], 5.0, 1.0, YELLOW);
        assert_eq!(count(&image, YELLOW), 21);
    }

    #[test]
    fn text_renders_the_fonts_glyphs_and_scales() {
        let ink_cells =
            |c: char| (0..7).flat_map(|r| (0..5).map(move |k| (k, r))).filter(move |&(k, r)| font::ink(c, k, r));
        let mut image = RgbImage::new(64, 32);
        let size = draw_text(&mut image, 0, 0, "1", 1, WHITE);
        assert_eq!(size, (6, 8));
        for (col, row) in ink_cells('1') {
            assert_eq!(*image.get_pixel(col as u32, row as u32), WHITE, "cell {col},{row}");
        }
        assert_eq!(count(&image, WHITE), ink_cells('1').count());
        let mut scaled = RgbImage::new(64, 32);
        draw_text(&mut scaled, 0, 0, "1", 3, WHITE);
        assert_eq!(count(&scaled, WHITE), 9 * ink_cells('1').count());
        assert_eq!(text_size("ab\nabcd", 2), (48, 32));
    }

    #[test]
    fn a_character_the_font_lacks_is_a_hollow_box() {
        let mut image = RgbImage::new(8, 8);
        draw_text(&mut image, 0, 0, "\u{2603}", 1, WHITE);
        assert_eq!(count(&image, WHITE), 2 * 5 + 2 * 5);
    }

    #[test]
    fn label_draws_background_then_text() {
        let mut image = RgbImage::new(40, 20);
        let (w, h) = draw_label(&mut image, 1, 1, "Hi", 1, BLACK, WHITE);
        assert_eq!((w, h), (13, 9));
        assert_eq!(*image.get_pixel(1, 1), WHITE);
        assert!(count(&image, BLACK) > 0);
    }

    #[test]
    fn depth_grey_is_darker_when_farther_and_black_when_invalid() {
        let depth = DepthImage::new(4, 1, vec![0.5, 1.0, 2.0, f32::NAN]).unwrap();
        let grey = depth_to_grey(&depth, 1.0, 2.0);
        assert_eq!(*grey.get_pixel(0, 0), WHITE);
        assert_eq!(*grey.get_pixel(1, 0), WHITE);
        assert_eq!(*grey.get_pixel(2, 0), Rgb([32, 32, 32]));
        assert_eq!(*grey.get_pixel(3, 0), BLACK);
    }
}
