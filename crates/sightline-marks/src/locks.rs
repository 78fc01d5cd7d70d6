//! Lock front covers (escutcheons) A–D, the four locks of seed 001's experiment (Fig. 8, the
//! keyholes marked in Fig. 9): their physical shape (outline, thickness, keyhole position) and
//! the artwork of their front face, so the simulator prints the same cover the door
//! application teaches from ([`lock_cover_image`], keyhole in image pixels).
//!
//! The paper shows the covers only as photographs and gives no dimensions. Ours are four
//! distinct designs of common escutcheon shapes, sized like real ones (DIN 18251 cover plates
//! are 40–60 mm wide, 70–120 mm tall; round key rosettes 50–60 mm across; 5–10 mm proud of the
//! leaf): a brushed-steel plate (A), a tall brass stadium (B), a black cover with a cylinder ring
//! (C) and a chrome round rosette (D). Each is textured like a real cover — engraved brand
//! lettering in the project's one font, screw heads, a bevelled edge lit from above, brushing
//! or ornaments — so that ORB finds keypoints on it, not only on its outline. The brand names
//! are invented.
//!
//! Artwork coordinates: millimetres from the top-left corner of the cover's bounding box, x
//! right, y down (as the robot sees the cover). The keyhole is a round bit over a slot that
//! widens downwards ([`KEYHOLE`]); its point is the bit's centre.

use crate::marks::{Prim, Rgb, raster_size, rasterize, srgb, srgb_image, text, text_width};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The four cover designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum LockDesign {
    /// Brushed-steel rounded plate, 44 × 88 mm, 7 mm thick, two cross-head screws.
    A,
    /// Brass stadium, 34 × 110 mm, 6 mm thick, two slotted screws, grooves and knurling.
    B,
    /// Black satin plate, 56 × 76 mm, 8 mm thick, a steel cylinder ring, four screws.
    C,
    /// Chrome round rosette, Ø 58 mm, 7 mm thick, a sunburst around the keyhole.
    D,
}

/// The keyhole cut through every cover, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyholeShape {
    /// Radius of the round bit.
    pub bit_radius_m: f64,
    /// Half-width of the slot where it leaves the bit.
    pub slot_top_half_width_m: f64,
    /// Half-width of the slot at its bottom.
    pub slot_bottom_half_width_m: f64,
    /// From the bit's centre down to the slot's bottom.
    pub slot_length_m: f64,
}

/// A classic keyhole: a 9 mm bit over an 11 mm slot widening from 3.4 to 5.4 mm.
pub const KEYHOLE: KeyholeShape = KeyholeShape {
    bit_radius_m: 0.0045,
    slot_top_half_width_m: 0.0017,
    slot_bottom_half_width_m: 0.0027,
    slot_length_m: 0.011,
};

/// The physical cover of a design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LockCover {
    /// Width of the outline's bounding box, metres.
    pub width_m: f64,
    /// Height of the outline's bounding box, metres.
    pub height_m: f64,
    /// Corner radius of the rounded-rectangle outline, metres (half the width: a stadium; half
    /// of a square's side: a disc).
    pub corner_radius_m: f64,
    /// How far the front surface stands in front of the leaf, metres.
    pub thickness_m: f64,
    /// The keyhole bit's centre from the bounding box's top-left corner, x right, y down, metres.
    pub keyhole_m: [f64; 2],
    /// The brand printed on it.
    pub brand: &'static str,
}

impl LockDesign {
    /// A, B, C, D.
    pub const ALL: [LockDesign; 4] = [LockDesign::A, LockDesign::B, LockDesign::C, LockDesign::D];

    /// The design's letter.
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::B => "B",
            Self::C => "C",
            Self::D => "D",
        }
    }

    /// The design named by its letter (either case, surrounding blanks ignored).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.name().eq_ignore_ascii_case(name.trim()))
    }

    /// Its shape, size and keyhole.
    pub fn cover(self) -> LockCover {
        let mm = |v: f64| v / 1000.0;
        let (w, h, r, t, key, brand) = match self {
            Self::A => (44.0, 88.0, 5.0, 7.0, [22.0, 56.0], "ARKON"),
            Self::B => (34.0, 110.0, 17.0, 6.0, [17.0, 64.0], "BOLTIX"),
            Self::C => (56.0, 76.0, 3.0, 8.0, [28.0, 44.0], "CERBA"),
            Self::D => (58.0, 58.0, 29.0, 7.0, [29.0, 32.0], "DUVAL"),
        };
        LockCover {
            width_m: mm(w),
            height_m: mm(h),
            corner_radius_m: mm(r),
            thickness_m: mm(t),
            keyhole_m: [mm(key[0]), mm(key[1])],
            brand,
        }
    }
}

impl std::fmt::Display for LockDesign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A rounded rectangle as two rectangles and four discs.
fn rounded(out: &mut Vec<Prim>, [x0, y0, x1, y1]: [f64; 4], r: f64, c: Rgb) {
    let r = r.min(0.5 * (x1 - x0)).min(0.5 * (y1 - y0)).max(0.0);
    out.push(Prim::Rect { x0: x0 + r, y0, x1: x1 - r, y1, c });
    out.push(Prim::Rect { x0, y0: y0 + r, x1, y1: y1 - r, c });
    for (cx, cy) in [(x0 + r, y0 + r), (x1 - r, y0 + r), (x0 + r, y1 - r), (x1 - r, y1 - r)] {
        out.push(Prim::Circle { cx, cy, r, c });
    }
}

/// Colours of a metal finish: face, bevel highlight (lit from above left), bevel shadow,
/// engraving.
#[derive(Clone, Copy)]
struct Finish {
    face: Rgb,
    light: Rgb,
    shadow: Rgb,
    engraved: Rgb,
}

/// The outline with a bevel of `width` mm (bright on its top-left, dark on its bottom-right),
/// the face inside it.
fn bevelled(out: &mut Vec<Prim>, cover: &LockCover, width: f64, f: &Finish) {
    let (w, h, r) = (cover.width_m * 1000.0, cover.height_m * 1000.0, cover.corner_radius_m * 1000.0);
    rounded(out, [0.0, 0.0, w, h], r, f.shadow);
    rounded(out, [0.0, 0.0, w - 0.45 * width, h - 0.45 * width], r, f.light);
    rounded(out, [width, width, w - width, h - width], r - width, f.face);
}

/// A screw head of radius `r` at (cx, cy): dark rim, lit dome, a slot at `angle` (radians) or a
/// cross.
fn screw(out: &mut Vec<Prim>, (cx, cy): (f64, f64), r: f64, cross: bool, angle: f64, f: &Finish) {
    out.push(Prim::Circle { cx, cy, r, c: f.shadow });
    out.push(Prim::Circle { cx: cx - 0.1 * r, cy: cy - 0.1 * r, r: 0.82 * r, c: f.light });
    out.push(Prim::Circle { cx: cx + 0.05 * r, cy: cy + 0.05 * r, r: 0.6 * r, c: f.face });
    let slots: &[f64] = if cross { &[0.0, std::f64::consts::FRAC_PI_2] } else { &[0.0] };
    for da in slots {
        let (dx, dy) = ((angle + da).cos() * 0.75 * r, (angle + da).sin() * 0.75 * r);
        out.push(Prim::Segment { a: [cx - dx, cy - dy], b: [cx + dx, cy + dy], half_width: 0.14 * r, c: f.engraved });
    }
}

/// The keyhole in the lock's dark interior colour.
fn keyhole(out: &mut Vec<Prim>, [kx, ky]: [f64; 2]) {
    let c = srgb(10, 10, 10);
    let k = KEYHOLE;
    let (r, t, b, l) = (
        k.bit_radius_m * 1000.0,
        k.slot_top_half_width_m * 1000.0,
        k.slot_bottom_half_width_m * 1000.0,
        k.slot_length_m * 1000.0,
    );
    // The slot leaves the bit where its sides meet the circle.
    let j = ky + (r * r - t * t).sqrt();
    out.push(Prim::Circle { cx: kx, cy: ky, r, c });
    out.push(Prim::Tri { p: [[kx - t, j], [kx + t, j], [kx + b, ky + l]], c });
    out.push(Prim::Tri { p: [[kx - t, j], [kx + b, ky + l], [kx - b, ky + l]], c });
}

/// Text centred on x = `cx` with its top at `y`.
fn centred_text(out: &mut Vec<Prim>, s: &str, cx: f64, y: f64, cell: f64, c: Rgb) {
    text(out, s, cx - 0.5 * text_width(s, cell), y, cell, c);
}

/// Fine brushing: thin horizontal streaks a little lighter or darker than the face.
fn brushing(out: &mut Vec<Prim>, rng: &mut ChaCha8Rng, [x0, y0, x1, y1]: [f64; 4], n: usize, tones: [Rgb; 2]) {
    for _ in 0..n {
        let y = rng.random_range(y0..y1);
        let xa = rng.random_range(x0..x1);
        let len = rng.random_range(4.0..(x1 - x0).max(4.5));
        let c = tones[rng.random_range(0..2)];
        out.push(Prim::Segment { a: [xa, y], b: [(xa + len).min(x1), y], half_width: rng.random_range(0.06..0.16), c });
    }
}

/// The design's background (outside the outline, never seen on the prism) and its shapes.
fn artwork(design: LockDesign) -> (Rgb, Vec<Prim>) {
    let cover = design.cover();
    let (w, h) = (cover.width_m * 1000.0, cover.height_m * 1000.0);
    let key = [cover.keyhole_m[0] * 1000.0, cover.keyhole_m[1] * 1000.0];
    let mut rng = ChaCha8Rng::seed_from_u64(0x10C4_C0E2 ^ design as u64);
    let mut p = Vec::new();
    let finish = match design {
        LockDesign::A => Finish {
            face: srgb(172, 174, 178),
            light: srgb(228, 230, 233),
            shadow: srgb(92, 94, 99),
            engraved: srgb(48, 50, 55),
        },
        LockDesign::B => Finish {
            face: srgb(198, 158, 78),
            light: srgb(246, 218, 146),
            shadow: srgb(108, 78, 30),
            engraved: srgb(70, 48, 18),
        },
        LockDesign::C => Finish {
            face: srgb(40, 40, 44),
            light: srgb(122, 122, 128),
            shadow: srgb(12, 12, 14),
            engraved: srgb(205, 205, 210),
        },
        LockDesign::D => Finish {
            face: srgb(206, 209, 213),
            light: srgb(250, 250, 252),
            shadow: srgb(88, 90, 95),
            engraved: srgb(60, 62, 68),
        },
    };
    let f = &finish;
    match design {
        LockDesign::A => {
            bevelled(&mut p, &cover, 2.5, f);
            brushing(&mut p, &mut rng, [3.0, 3.0, w - 3.0, h - 3.0], 70, [srgb(186, 188, 192), srgb(156, 158, 163)]);
            centred_text(&mut p, cover.brand, w / 2.0, 13.0, 1.0, f.engraved);
            p.push(Prim::Segment { a: [8.0, 22.5], b: [w - 8.0, 22.5], half_width: 0.35, c: f.engraved });
            centred_text(&mut p, "A-40", w / 2.0, 26.0, 0.6, f.engraved);
            p.push(Prim::Ring { cx: key[0], cy: key[1] + 2.0, r0: 8.4, r1: 9.6, c: f.shadow });
            p.push(Prim::Ring { cx: key[0], cy: key[1] + 2.0, r0: 9.6, r1: 10.2, c: f.light });
            centred_text(&mut p, "DIN 18251", w / 2.0, 70.0, 0.45, f.engraved);
            screw(&mut p, (w / 2.0, 7.0), 2.6, true, 0.3, f);
            screw(&mut p, (w / 2.0, h - 7.0), 2.6, true, 1.1, f);
        }
        LockDesign::B => {
            bevelled(&mut p, &cover, 2.0, f);
            brushing(&mut p, &mut rng, [4.0, 14.0, w - 4.0, h - 14.0], 40, [srgb(212, 172, 92), srgb(180, 140, 64)]);
            for y in [27.0, 30.0, 33.0] {
                p.push(Prim::Segment { a: [6.0, y], b: [w - 6.0, y], half_width: 0.4, c: f.shadow });
                p.push(Prim::Segment { a: [6.0, y + 0.8], b: [w - 6.0, y + 0.8], half_width: 0.25, c: f.light });
            }
            centred_text(&mut p, cover.brand, w / 2.0, 38.0, 0.75, f.engraved);
            // Knurled band: a row of diamonds.
            for k in 0..7 {
                let x = 6.5 + 3.5 * k as f64;
                let c = if k % 2 == 0 { f.shadow } else { f.light };
                p.push(Prim::Tri { p: [[x, 84.0], [x + 1.75, 81.0], [x + 3.5, 84.0]], c });
                p.push(Prim::Tri { p: [[x, 84.0], [x + 1.75, 87.0], [x + 3.5, 84.0]], c: f.engraved });
            }
            centred_text(&mut p, "NO 7", w / 2.0, 90.0, 0.55, f.engraved);
            screw(&mut p, (w / 2.0, 12.0), 2.8, false, 0.5, f);
            screw(&mut p, (w / 2.0, h - 12.0), 2.8, false, 1.9, f);
        }
        LockDesign::C => {
            bevelled(&mut p, &cover, 1.8, f);
            centred_text(&mut p, cover.brand, w / 2.0, 16.0, 1.4, f.engraved);
            // Steel cylinder ring around the keyhole.
            p.push(Prim::Circle { cx: key[0], cy: key[1] + 2.5, r: 11.5, c: srgb(96, 96, 100) });
            p.push(Prim::Circle { cx: key[0] - 0.3, cy: key[1] + 2.2, r: 10.8, c: srgb(196, 196, 202) });
            p.push(Prim::Circle { cx: key[0], cy: key[1] + 2.5, r: 9.0, c: srgb(150, 150, 156) });
            p.push(Prim::Ring { cx: key[0], cy: key[1] + 2.5, r0: 7.6, r1: 8.2, c: srgb(80, 80, 84) });
            // Warning chevrons.
            for k in 0..8 {
                let x = 12.0 + 4.0 * k as f64;
                let c = if k % 2 == 0 { srgb(230, 190, 30) } else { srgb(20, 20, 20) };
                p.push(Prim::Tri { p: [[x, 66.0], [x + 2.0, 60.0], [x + 4.0, 66.0]], c });
            }
            centred_text(&mut p, "SECURITY 3", w / 2.0, 68.5, 0.5, f.engraved);
            for (x, y, a) in [(6.0, 6.0, 0.2), (w - 6.0, 6.0, 0.9), (6.0, h - 6.0, 1.4), (w - 6.0, h - 6.0, 0.6)] {
                screw(&mut p, (x, y), 2.4, true, a, &Finish { face: srgb(170, 170, 176), ..*f });
            }
        }
        LockDesign::D => {
            bevelled(&mut p, &cover, 2.2, f);
            let (cx, cy) = (w / 2.0, h / 2.0);
            p.push(Prim::Ring { cx, cy, r0: 24.0, r1: 25.0, c: f.shadow });
            p.push(Prim::Ring { cx: cx - 0.3, cy: cy - 0.3, r0: 25.0, r1: 25.5, c: f.light });
            // Sunburst around the keyhole, open below it for the slot.
            for k in 0..16 {
                let a = std::f64::consts::TAU * k as f64 / 16.0;
                if (a - std::f64::consts::FRAC_PI_2).abs() < 0.45 {
                    continue;
                }
                let (dx, dy) = (a.cos(), a.sin());
                p.push(Prim::Segment {
                    a: [cx + 11.0 * dx, cy + 11.0 * dy],
                    b: [cx + 14.5 * dx, cy + 14.5 * dy],
                    half_width: if k % 2 == 0 { 0.55 } else { 0.3 },
                    c: f.engraved,
                });
            }
            centred_text(&mut p, cover.brand, cx, 44.0, 0.8, f.engraved);
            screw(&mut p, (8.0, cy), 2.4, false, 0.4, f);
            screw(&mut p, (w - 8.0, cy), 2.4, false, 2.2, f);
        }
    }
    keyhole(&mut p, key);
    (f.shadow, p)
}

/// The cover's front face at `pixels_per_mm` as linear RGB (0–1) texels, row-major: width,
/// height, texels (the simulator prints this on its covers; [`lock_cover_image`] is it in sRGB).
/// The image spans the outline's bounding box.
pub fn lock_cover_linear(design: LockDesign, pixels_per_mm: f64) -> (usize, usize, Vec<[f32; 3]>) {
    let cover = design.cover();
    let (bg, prims) = artwork(design);
    rasterize(bg, &prims, [cover.width_m * 1000.0, cover.height_m * 1000.0], pixels_per_mm)
}

/// The cover's flat front image at `pixels_per_mm` (sRGB, the outline's bounding box) and its
/// keyhole's position in image pixels (pixel centres at integers), for teaching the lock model.
pub fn lock_cover_image(design: LockDesign, pixels_per_mm: f64) -> (RgbImage, [f64; 2]) {
    let (w, h, lin) = lock_cover_linear(design, pixels_per_mm);
    (srgb_image(w, h, &lin), keyhole_pixel(design, pixels_per_mm))
}

/// Where [`lock_cover_image`] at `pixels_per_mm` shows the keyhole's bit centre, pixels.
pub fn keyhole_pixel(design: LockDesign, pixels_per_mm: f64) -> [f64; 2] {
    let cover = design.cover();
    let size_mm = [cover.width_m * 1000.0, cover.height_m * 1000.0];
    let (w, h) = raster_size(size_mm, pixels_per_mm);
    [
        cover.keyhole_m[0] * 1000.0 * w as f64 / size_mm[0] - 0.5,
        cover.keyhole_m[1] * 1000.0 * h as f64 / size_mm[1] - 0.5,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(img: &RgbImage, [x, y]: [f64; 2]) -> f64 {
        let p = img.get_pixel(x.round() as u32, y.round() as u32);
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    }

    /// Each design fills its bounding box at the asked resolution, shows a black keyhole at the
    /// keyhole pixel and metal 7 mm beside it, and differs from every other design.
    #[test]
    fn covers_are_sized_show_their_keyhole_and_differ() {
        let ppmm = 4.0;
        let images: Vec<_> = LockDesign::ALL.iter().map(|d| lock_cover_image(*d, ppmm)).collect();
        for (d, (img, key)) in LockDesign::ALL.iter().zip(&images) {
            let c = d.cover();
            assert_eq!(img.dimensions(), ((c.width_m * 4000.0) as u32, (c.height_m * 4000.0) as u32), "{d}");
            assert!(grey(img, *key) < 15.0, "{d}: keyhole pixel {}", grey(img, *key));
            // Beside the bit (7 mm to the right) is the cover, not the hole.
            assert!(grey(img, [key[0] + 7.0 * ppmm, key[1]]) > 30.0, "{d}: beside the keyhole");
            assert_eq!(LockDesign::from_name(&d.name().to_lowercase()), Some(*d));
            assert!(c.keyhole_m[0] < c.width_m && c.keyhole_m[1] + KEYHOLE.slot_length_m < c.height_m, "{d}");
        }
        assert_eq!(images[0].0, lock_cover_image(LockDesign::A, ppmm).0, "deterministic");
        assert_eq!(LockDesign::from_name("E"), None);
        // Two designs compared over their common top-left region differ in most pixels.
        for i in 0..4 {
            for j in i + 1..4 {
                let (a, b) = (&images[i].0, &images[j].0);
                let (w, h) = (a.width().min(b.width()), a.height().min(b.height()));
                let differing = (0..h)
                    .flat_map(|y| (0..w).map(move |x| (x, y)))
                    .filter(|&(x, y)| {
                        let (p, q) = (a.get_pixel(x, y), b.get_pixel(x, y));
                        (0..3).any(|c| p[c].abs_diff(q[c]) > 20)
                    })
                    .count();
                assert!(differing > (w * h) as usize / 2, "designs {i} and {j} differ in {differing} pixels only");
            }
        }
    }

    /// The keyhole pixel follows the resolution (pixel centres at integers).
    #[test]
    fn keyhole_pixel_scales_with_resolution() {
        let a = keyhole_pixel(LockDesign::A, 1.0);
        let b = keyhole_pixel(LockDesign::A, 10.0);
        assert!((a[0] - 21.5).abs() < 1e-9 && (a[1] - 55.5).abs() < 1e-9, "{a:?}");
        assert!((b[0] - 219.5).abs() < 1e-9 && (b[1] - 559.5).abs() < 1e-9, "{b:?}");
    }
}
