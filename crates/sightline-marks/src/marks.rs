//! Printed marks of seed 000: lid marks with labware name, type and number on a dark textured
//! background (Fig. 12), red-white lid marks (Fig. 16), holder placing marks (Fig. 18), and decoys
//! in the lid style that belong to no catalog (for false-positive tests).
//!
//! A mark is a list of vector shapes in millimetres, rasterized at any resolution with 3×3
//! supersampling (averaged in linear light), so a reference image "taught" at one scale and the
//! texture the renderer prints on a lid are the same design. The background pattern of each mark
//! is seeded by its kind and id, so two ids differ both in their text and in their texture.

use crate::font::{GLYPH_H, GLYPH_W, ink};
use crate::srgb::{linear_to_srgb, srgb_to_linear_lut};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Families of marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkKind {
    /// Lid mark: name, type and number on a dark textured background (seed 000 Fig. 12).
    Lid,
    /// Red shapes and text on white, for HSV red filtering (seed 000 Fig. 16).
    LidRedWhite,
    /// Placing mark in front of a holder (seed 000 Fig. 18).
    Holder,
    /// In the lid style, but in no catalog.
    Decoy,
}

impl MarkKind {
    /// Physical size of the printed mark.
    pub fn size(self) -> MarkSize {
        match self {
            Self::Lid | Self::LidRedWhite | Self::Decoy => MarkSize { width_m: 0.090, height_m: 0.060 },
            Self::Holder => MarkSize { width_m: 0.080, height_m: 0.050 },
        }
    }

    /// Class name used in the ground truth.
    pub fn class(self) -> &'static str {
        match self {
            Self::Lid | Self::LidRedWhite => "labware_mark",
            Self::Holder => "holder_mark",
            Self::Decoy => "decoy_mark",
        }
    }
}

/// Width and height of a printed mark, metres (width along the image's x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MarkSize {
    /// Along the image's rows.
    pub width_m: f64,
    /// Along the image's columns.
    pub height_m: f64,
}

/// Number of lid marks in the catalog: ids 1..=LID_CATALOG_SIZE.
pub const LID_CATALOG_SIZE: u32 = 24;

/// Names printed on lid marks (indexed by id).
const NAMES: [&str; 8] = ["TUBES", "VIALS", "PLATE", "FLASK", "MWAVE", "CUVET", "BOTTL", "DWELL"];
const TYPES: [&str; 6] = ["RACK-6", "RACK-12", "SBS-96", "SBS-24", "MW-6", "T-48"];
const DECOY_NAMES: [&str; 4] = ["SAMPL", "WASTE", "BUFFR", "STOCK"];

pub(crate) type Rgb = [f32; 3];

/// A filled vector shape in millimetres (x right, y down), drawn in one colour.
#[derive(Debug, Clone)]
pub(crate) enum Prim {
    Rect { x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb },
    Circle { cx: f64, cy: f64, r: f64, c: Rgb },
    Ring { cx: f64, cy: f64, r0: f64, r1: f64, c: Rgb },
    Tri { p: [[f64; 2]; 3], c: Rgb },
    Segment { a: [f64; 2], b: [f64; 2], half_width: f64, c: Rgb },
}

impl Prim {
    fn bounds(&self) -> [f64; 4] {
        match self {
            Prim::Rect { x0, y0, x1, y1, .. } => [*x0, *y0, *x1, *y1],
            Prim::Circle { cx, cy, r, .. } | Prim::Ring { cx, cy, r1: r, .. } => [cx - r, cy - r, cx + r, cy + r],
            Prim::Tri { p, .. } => {
                let xs = p.map(|q| q[0]);
                let ys = p.map(|q| q[1]);
                [
                    xs.iter().copied().fold(f64::INFINITY, f64::min),
                    ys.iter().copied().fold(f64::INFINITY, f64::min),
                    xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ys.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ]
            }
            Prim::Segment { a, b, half_width, .. } => [
                a[0].min(b[0]) - half_width,
                a[1].min(b[1]) - half_width,
                a[0].max(b[0]) + half_width,
                a[1].max(b[1]) + half_width,
            ],
        }
    }

    fn colour(&self) -> Rgb {
        match self {
            Prim::Rect { c, .. }
            | Prim::Circle { c, .. }
            | Prim::Ring { c, .. }
            | Prim::Tri { c, .. }
            | Prim::Segment { c, .. } => *c,
        }
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Prim::Rect { x0, y0, x1, y1, .. } => x >= *x0 && x < *x1 && y >= *y0 && y < *y1,
            Prim::Circle { cx, cy, r, .. } => (x - cx).powi(2) + (y - cy).powi(2) <= r * r,
            Prim::Ring { cx, cy, r0, r1, .. } => {
                let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                d2 <= r1 * r1 && d2 >= r0 * r0
            }
            Prim::Tri { p, .. } => {
                let s = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
                let (d0, d1, d2) = (s(p[0], p[1]), s(p[1], p[2]), s(p[2], p[0]));
                (d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0)
            }
            Prim::Segment { a, b, half_width, .. } => {
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len2 = (ex * ex + ey * ey).max(1e-12);
                let t = (((x - a[0]) * ex + (y - a[1]) * ey) / len2).clamp(0.0, 1.0);
                let (px, py) = (a[0] + t * ex - x, a[1] + t * ey - y);
                px * px + py * py <= half_width * half_width
            }
        }
    }
}

pub(crate) fn srgb(r: u8, g: u8, b: u8) -> Rgb {
    let lut = srgb_to_linear_lut();
    [lut[r as usize], lut[g as usize], lut[b as usize]]
}

/// Text as one rectangle per ink cell; `x`, `y` top-left, `cell` the cell size, mm.
pub(crate) fn text(out: &mut Vec<Prim>, s: &str, x: f64, y: f64, cell: f64, c: Rgb) {
    for (k, ch) in s.chars().enumerate() {
        let gx = x + k as f64 * (GLYPH_W + 1) as f64 * cell;
        for row in 0..GLYPH_H {
            for col in 0..GLYPH_W {
                if ink(ch, col, row) {
                    let (x0, y0) = (gx + col as f64 * cell, y + row as f64 * cell);
                    out.push(Prim::Rect { x0, y0, x1: x0 + cell, y1: y0 + cell, c });
                }
            }
        }
    }
}

pub(crate) fn text_width(s: &str, cell: f64) -> f64 {
    let n = s.chars().count() as f64;
    (n * (GLYPH_W + 1) as f64 - 1.0) * cell
}
/// The mark's big number in the bottom-right corner, on a box of `fill`, `ink` strokes.
fn number_box(prims: &mut Vec<Prim>, number: &str, w: f64, h: f64, fill: Rgb, ink: Rgb) {
    let cell = 3.6;
    let nw = text_width(number, cell);
    let (nx, ny) = (w - nw - 5.0, h - 7.0 * cell - 5.0);
    prims.push(Prim::Rect { x0: nx - 2.5, y0: ny - 2.5, x1: nx + nw + 2.5, y1: ny + 7.0 * cell + 2.5, c: fill });
    text(prims, number, nx, ny, cell, ink);
}

/// Random shapes over a region.
fn scatter(
    out: &mut Vec<Prim>,
    rng: &mut ChaCha8Rng,
    region: [f64; 4],
    count: usize,
    palette: &[Rgb],
    size: (f64, f64),
) {
    for _ in 0..count {
        let c = palette[rng.random_range(0..palette.len())];
        let x = rng.random_range(region[0]..region[2]);
        let y = rng.random_range(region[1]..region[3]);
        let s = rng.random_range(size.0..size.1);
        match rng.random_range(0..4) {
            0 => out.push(Prim::Circle { cx: x, cy: y, r: 0.5 * s, c }),
            1 => {
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let p = [0.0, 2.1, 4.2].map(|o: f64| {
                    let r = s * rng.random_range(0.45..0.8);
                    [x + r * (a + o).cos(), y + r * (a + o).sin()]
                });
                out.push(Prim::Tri { p, c });
            }
            2 => {
                let a = rng.random_range(0.0..std::f64::consts::PI);
                let l = 1.2 * s;
                out.push(Prim::Segment {
                    a: [x - l * a.cos(), y - l * a.sin()],
                    b: [x + l * a.cos(), y + l * a.sin()],
                    half_width: rng.random_range(0.3..0.9),
                    c,
                });
            }
            _ => out.push(Prim::Ring { cx: x, cy: y, r0: 0.3 * s, r1: 0.5 * s, c }),
        }
    }
}

fn seed_for(kind: MarkKind, id: u32) -> u64 {
    let k = match kind {
        MarkKind::Lid => 1u64,
        MarkKind::LidRedWhite => 2,
        MarkKind::Holder => 3,
        MarkKind::Decoy => 4,
    };
    (k << 32 | id as u64) ^ 0x5EED_3A2C_0000_0000
}

/// The design of a mark: background colour and shapes, in mm (x right, y down).
fn design(kind: MarkKind, id: u32) -> (Rgb, Vec<Prim>) {
    let size = kind.size();
    let (w, h) = (size.width_m * 1000.0, size.height_m * 1000.0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed_for(kind, id));
    let mut prims = Vec::new();
    match kind {
        MarkKind::Lid | MarkKind::Decoy => {
            let hue = rng.random_range(0..4);
            let bg = [srgb(18, 24, 58), srgb(14, 46, 30), srgb(52, 26, 18), srgb(40, 18, 52)][hue];
            let palette = [
                srgb(60, 70, 120),
                srgb(30, 90, 80),
                srgb(110, 60, 40),
                srgb(90, 90, 90),
                srgb(20, 20, 20),
                srgb(140, 110, 40),
            ];
            scatter(&mut prims, &mut rng, [0.0, 0.0, w, h], 70, &palette, (2.0, 9.0));
            // Text panel: name, type and a large number (Fig. 12).
            let light = srgb(245, 245, 240);
            let accent = srgb(250, 200, 40);
            let (name, typ, number) = if kind == MarkKind::Decoy {
                (
                    DECOY_NAMES[id as usize % DECOY_NAMES.len()].to_string(),
                    "NO-ID".to_string(),
                    format!("{}", 100 + id % 900),
                )
            } else {
                (
                    NAMES[id as usize % NAMES.len()].to_string(),
                    TYPES[id as usize % TYPES.len()].to_string(),
                    format!("{id}"),
                )
            };
            prims.push(Prim::Rect {
                x0: 3.0,
                y0: 3.0,
                x1: 3.0 + text_width(&name, 1.4) + 3.0,
                y1: 3.0 + 7.0 * 1.4 + 3.0,
                c: srgb(8, 8, 10),
            });
            text(&mut prims, &name, 4.5, 4.5, 1.4, light);
            text(&mut prims, &typ, 4.5, 19.0, 1.0, accent);
            number_box(&mut prims, &number, w, h, srgb(8, 8, 10), light);
            // A few bright accents spread over the texture for corner features.
            scatter(&mut prims, &mut rng, [2.0, 30.0, w * 0.5, h - 2.0], 10, &[light, accent], (1.5, 4.0));
            // Light frame.
            for (x0, y0, x1, y1) in [(0.0, 0.0, w, 1.2), (0.0, h - 1.2, w, h), (0.0, 0.0, 1.2, h), (w - 1.2, 0.0, w, h)]
            {
                prims.push(Prim::Rect { x0, y0, x1, y1, c: srgb(200, 200, 200) });
            }
            (bg, prims)
        }
        MarkKind::LidRedWhite => {
            let red = srgb(205, 22, 30);
            let pink = srgb(235, 120, 120);
            scatter(&mut prims, &mut rng, [0.0, 0.0, w, h], 45, &[red, pink], (2.0, 8.0));
            let white = srgb(250, 250, 250);
            let name = NAMES[id as usize % NAMES.len()];
            prims.push(Prim::Rect { x0: 3.0, y0: 3.0, x1: 3.0 + text_width(name, 1.4) + 3.0, y1: 15.8, c: white });
            text(&mut prims, name, 4.5, 4.5, 1.4, red);
            let number = format!("{id}");
            number_box(&mut prims, &number, w, h, white, red);
            for (x0, y0, x1, y1) in [(0.0, 0.0, w, 1.5), (0.0, h - 1.5, w, h), (0.0, 0.0, 1.5, h), (w - 1.5, 0.0, w, h)]
            {
                prims.push(Prim::Rect { x0, y0, x1, y1, c: red });
            }
            (srgb(248, 248, 246), prims)
        }
        MarkKind::Holder => {
            let black = srgb(12, 12, 12);
            let grey = srgb(120, 120, 120);
            // Shapes of 3–8 mm: at the ~1.2 px/mm the robot sees the bench with, smaller ones
            // blur away and the eight marks would differ by their digit only.
            scatter(&mut prims, &mut rng, [0.0, 0.0, w, h], 45, &[black, grey], (3.0, 8.0));
            let white = srgb(250, 250, 250);
            // Crosshair target on the left, number on the right.
            let (tx, ty) = (15.0, h * 0.5);
            prims.push(Prim::Circle { cx: tx, cy: ty, r: 10.0, c: white });
            prims.push(Prim::Ring { cx: tx, cy: ty, r0: 7.0, r1: 9.0, c: black });
            prims.push(Prim::Circle { cx: tx, cy: ty, r: 3.0, c: black });
            prims.push(Prim::Segment { a: [tx - 10.0, ty], b: [tx + 10.0, ty], half_width: 0.5, c: black });
            prims.push(Prim::Segment { a: [tx, ty - 10.0], b: [tx, ty + 10.0], half_width: 0.5, c: black });
            let number = format!("H{id}");
            let cell = 2.6;
            let nw = text_width(&number, cell);
            let (nx, ny) = (w - nw - 5.0, h * 0.5 - 3.5 * cell);
            prims.push(Prim::Rect {
                x0: nx - 2.0,
                y0: ny - 2.0,
                x1: nx + nw + 2.0,
                y1: ny + 7.0 * cell + 2.0,
                c: white,
            });
            text(&mut prims, &number, nx, ny, cell, black);
            text(&mut prims, "PLACE", nx, 3.0, 0.8, black);
            for (x0, y0, x1, y1) in [(0.0, 0.0, w, 2.0), (0.0, h - 2.0, w, h), (0.0, 0.0, 2.0, h), (w - 2.0, 0.0, w, h)]
            {
                prims.push(Prim::Rect { x0, y0, x1, y1, c: black });
            }
            (srgb(236, 236, 230), prims)
        }
    }
}

/// Rasterizes a mark at `pixels_per_mm` (its size is [`MarkKind::size`]); deterministic.
pub fn mark_image(kind: MarkKind, id: u32, pixels_per_mm: f64) -> RgbImage {
    let (w, h, lin) = mark_linear(kind, id, pixels_per_mm);
    srgb_image(w, h, &lin)
}

/// Linear texels (row-major) as an 8-bit sRGB image.
pub(crate) fn srgb_image(w: usize, h: usize, lin: &[[f32; 3]]) -> RgbImage {
    let mut out = RgbImage::new(w as u32, h as u32);
    for (p, t) in out.pixels_mut().zip(lin) {
        p.0 = t.map(|c| (linear_to_srgb(c) * 255.0).round() as u8);
    }
    out
}

const SS: usize = 3;

/// Rasterizes a mark at `pixels_per_mm` as linear RGB (0–1) texels, row-major: width, height,
/// texels (the simulator prints this on its lids; [`mark_image`] is it in sRGB).
pub fn mark_linear(kind: MarkKind, id: u32, pixels_per_mm: f64) -> (usize, usize, Vec<[f32; 3]>) {
    let size = kind.size();
    let (bg, prims) = design(kind, id);
    rasterize(bg, &prims, [size.width_m * 1000.0, size.height_m * 1000.0], pixels_per_mm)
}

/// Image size in pixels of a design `size_mm` wide and high at `pixels_per_mm` (non-positive or
/// non-finite resolutions count as 1 px/mm), as [`rasterize`] makes it.
pub(crate) fn raster_size(size_mm: [f64; 2], pixels_per_mm: f64) -> (usize, usize) {
    let ppmm = if pixels_per_mm.is_finite() && pixels_per_mm > 0.0 { pixels_per_mm } else { 1.0 };
    (((size_mm[0] * ppmm).round() as usize).max(1), ((size_mm[1] * ppmm).round() as usize).max(1))
}

/// Rasterizes shapes over a background into a design `size_mm` wide and high, with 3×3
/// supersampling averaged in linear light: width, height, linear texels (row-major). Later
/// shapes cover earlier ones.
pub(crate) fn rasterize(
    bg: Rgb,
    prims: &[Prim],
    size_mm: [f64; 2],
    pixels_per_mm: f64,
) -> (usize, usize, Vec<[f32; 3]>) {
    let (w, h) = raster_size(size_mm, pixels_per_mm);
    let (sw, sh) = (w * SS, h * SS);
    // Samples per mm, per axis, so the design fills the image exactly.
    let (sx, sy) = (sw as f64 / size_mm[0], sh as f64 / size_mm[1]);
    let mut buf = vec![bg; sw * sh];
    for prim in prims {
        let b = prim.bounds();
        let (x0, y0) = (((b[0] * sx).floor().max(0.0)) as usize, ((b[1] * sy).floor().max(0.0)) as usize);
        let (x1, y1) = (((b[2] * sx).ceil() as usize).min(sw), ((b[3] * sy).ceil() as usize).min(sh));
        let c = prim.colour();
        for y in y0..y1 {
            let my = (y as f64 + 0.5) / sy;
            for x in x0..x1 {
                if prim.contains((x as f64 + 0.5) / sx, my) {
                    buf[y * sw + x] = c;
                }
            }
        }
    }
    let mut out = vec![[0.0f32; 3]; w * h];
    let norm = 1.0 / (SS * SS) as f32;
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f32; 3];
            for dy in 0..SS {
                for dx in 0..SS {
                    let t = buf[(y * SS + dy) * sw + x * SS + dx];
                    for c in 0..3 {
                        acc[c] += t[c];
                    }
                }
            }
            out[y * w + x] = acc.map(|v| v * norm);
        }
    }
    (w, h, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_are_deterministic_sized_and_distinct() {
        let a = mark_image(MarkKind::Lid, 3, 2.0);
        assert_eq!((a.width(), a.height()), (180, 120));
        assert_eq!(a, mark_image(MarkKind::Lid, 3, 2.0));
        let b = mark_image(MarkKind::Lid, 4, 2.0);
        let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
        assert!(differing > a.pixels().len() / 3, "ids 3 and 4 differ in {differing} pixels only");
        // Dark background: the mean of a lid mark is well below mid grey; red-white is bright.
        let mean = |img: &RgbImage| {
            img.pixels().map(|p| p.0.iter().map(|&c| c as f64).sum::<f64>() / 3.0).sum::<f64>()
                / img.pixels().len() as f64
        };
        assert!(mean(&a) < 90.0, "lid mean {}", mean(&a));
        assert!(mean(&mark_image(MarkKind::LidRedWhite, 3, 2.0)) > 150.0);
        assert_eq!(mark_image(MarkKind::Holder, 2, 1.0).dimensions(), (80, 50));
    }
}
