//! Random doors (`cell=random`): the door is drawn from the door's seed (the scene seed in scan
//! mode, the frame's otherwise), the same seed giving the same door. Uniform ranges, chosen to
//! span ordinary interior doors (DIN 18101 leaves 0.74–1.01 m wide, 1.985–2.11 m tall, handle
//! axis at 1.05 m; DIN 18015-3 switch height 1.05 m) and to keep every part in the head camera's
//! view from 1.6–2.0 m:
//!
//! | what | range |
//! | --- | --- |
//! | `door_width_m` | 0.70–1.00 m |
//! | `door_height_m` | 1.95–2.15 m |
//! | `door_offset_m` | the knob ± 0.15 m |
//! | `wall_distance_m` | 1.6–2.0 m |
//! | `head_height_m` | 1.50–1.70 m |
//! | `handle_side` | right or left (½ each) |
//! | `handle` | lever (0.6) or knob (0.4) |
//! | `handle_height_m` | 0.95–1.10 m |
//! | `lock_design` | A, B, C or D (¼ each; `locks`, when given, are kept) |
//! | `lock_height_m` | the keyhole 1–8 cm lower than the lowest that keeps every cover's top 5 mm (plus twice `jitter_m`) below the rosette |
//! | `doorplate_height_m` | 1.40–1.65 m |
//! | `switch_height_m` | 1.00–1.30 m |
//! | `switch_gap_m` | 0.05–0.25 m |
//! | `lighting` | N, dim or side_lamp (⅓ each) |
//! | wall colour | grey 0.55–0.85 (linear), each channel tinted ± 0.05 |
//! | leaf colour | hue 0–360°, saturation 0.1–0.6, value 0.15–0.85 |
//! | casing colour | dark (0.05–0.30) or light (0.70–0.90) grey, ½ each, tinted ± 0.03 |
//!
//! Every other knob (parts, cameras, sensors, scan, `metal`, `jitter_m`) stays as given.

use super::{DoorConfig, Palette, ROSETTE_R};
use crate::noise::{Stream, rng};
use rand::Rng;
use sightline_marks::LockDesign;

/// Stream index of the random door's draws.
const RANDOM_DOOR_STREAM: u64 = 0xD00A;

/// The door of `door_seed` and its colours.
pub(super) fn draw(config: &DoorConfig, door_seed: u64) -> (DoorConfig, Palette) {
    let mut r = rng(door_seed, Stream::Scene, RANDOM_DOOR_STREAM);
    let mut c = config.clone();
    c.door_width_m = r.random_range(0.70..=1.00);
    c.door_height_m = r.random_range(1.95..=2.15);
    c.door_offset_m = (config.door_offset_m + r.random_range(-0.15..=0.15)).clamp(-1.0, 1.0);
    c.wall_distance_m = r.random_range(1.6..=2.0);
    c.head_height_m = r.random_range(1.50..=1.70);
    c.handle_side = if r.random_bool(0.5) { "right" } else { "left" }.into();
    c.handle = if r.random_bool(0.6) { "lever" } else { "knob" }.into();
    c.handle_height_m = r.random_range(0.95..=1.10);
    c.lock_design = LockDesign::ALL[r.random_range(0..4)].name().into();
    let highest_top = c.lock_designs().iter().map(|d| d.cover().keyhole_m[1]).fold(0.0, f64::max);
    let clear = c.handle_height_m - ROSETTE_R - 0.005 - 2.0 * c.jitter_m - highest_top;
    c.lock_height_m = clear - r.random_range(0.01..=0.08);
    c.doorplate_height_m = r.random_range(1.40..=1.65);
    c.switch_height_m = r.random_range(1.00..=1.30);
    c.switch_gap_m = r.random_range(0.05..=0.25);
    c.lighting = ["N", "dim", "side_lamp"][r.random_range(0..3)].into();
    let tint = |r: &mut rand_chacha::ChaCha8Rng, v: f32, t: f32| -> [f32; 3] {
        [0; 3].map(|_| (v + r.random_range(-t..=t)).clamp(0.0, 1.0))
    };
    let grey = r.random_range(0.55..=0.85);
    let wall = tint(&mut r, grey, 0.05);
    let leaf = hsv(r.random_range(0.0..360.0), r.random_range(0.1..=0.6), r.random_range(0.15..=0.85));
    let casing_grey = if r.random_bool(0.5) { r.random_range(0.05..=0.30) } else { r.random_range(0.70..=0.90) };
    let casing = tint(&mut r, casing_grey, 0.03);
    (c, Palette { wall, casing, leaf })
}

/// HSV (degrees, 0–1, 0–1) to RGB.
fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}
