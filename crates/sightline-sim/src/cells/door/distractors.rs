//! Distractors (`distractors=true`, on by default in scan mode): things on a door and its wall
//! that are not door parts, so that a labeller must call them `unknown` or filter them (seed 001
//! §V-B labels "unknown objects" too). Two stickers on the leaf's hinge half (a printed label
//! 90 × 60 mm in the style of the lid marks, a coloured dot Ø 50–80 mm), an A3 poster (420 ×
//! 280 mm) on the wall beyond the hinge-side post with its centre at 1.35–1.60 m, and a second
//! light switch on that wall at 0.95–1.10 m — outside the door frame, where the switch filter
//! keeps it, so the ground truth calls it a distractor of kind `light_switch` and an application
//! must not take it for the door's switch. Positions are drawn from the door's seed; stickers
//! never overlap a part.
//!
//! Ground truth: class `distractor`, ids 1…4, attributes `kind` (`sticker`, `poster`,
//! `light_switch`), `on` (`door` or `wall`), `width_m`, `height_m`; point `centre`.

use super::{GtItem, facing, light_switch, rect_corners};
use crate::SimError;
use crate::desc::{Material, SceneDesc, Shape, TextureDesc};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use sightline_geometry::Point3;
use sightline_marks::MarkKind;
use sightline_scene::GtObject;

/// Where distractors may go.
pub(super) struct Places {
    /// The wall's front surface, x in metres.
    pub wall_x: f64,
    /// The leaf's front surface, x in metres.
    pub leaf_x: f64,
    /// The leaf's lateral extent less a margin, y in metres (low, high).
    pub leaf_span: (f64, f64),
    /// +1 when the hinges are on the robot's left (world +y), −1 on its right.
    pub hinge_side: f64,
    /// The hinge-side casing's outer edge, y in metres.
    pub hinge_wall_y: f64,
}

/// Print stand-off of stickers and posters from their surface, metres.
const PRINT_PROUD: f64 = 0.0005;

/// Adds the distractors to `d` and returns their ground truth; `parts` are the door's parts,
/// which stickers avoid.
pub(super) fn add(
    d: &mut SceneDesc,
    rng: &mut ChaCha8Rng,
    places: &Places,
    parts: &[GtItem],
    plastic: usize,
) -> Result<Vec<GtItem>, SimError> {
    let mut out = Vec::new();
    let (lo, hi) = places.leaf_span;
    let mid = 0.5 * (lo + hi);
    // Lateral and vertical extent of every part as the robot sees it.
    let boxes: Vec<[f64; 4]> = parts
        .iter()
        .filter(|p| p.gt.class != "door_plane" && !p.corners.is_empty())
        .map(|p| {
            let ys = p.corners.iter().map(|c| c.y);
            let zs = p.corners.iter().map(|c| c.z);
            [
                ys.clone().fold(f64::INFINITY, f64::min),
                ys.fold(f64::NEG_INFINITY, f64::max),
                zs.clone().fold(f64::INFINITY, f64::min),
                zs.fold(f64::NEG_INFINITY, f64::max),
            ]
        })
        .collect();
    let mut placed: Vec<[f64; 4]> = Vec::new();
    // A free spot on the leaf's hinge half for a w × h sticker; `None` after 50 tries.
    let spot = |rng: &mut ChaCha8Rng, w: f64, h: f64, placed: &[[f64; 4]]| -> Option<(f64, f64)> {
        let (near, far) = if places.hinge_side > 0.0 { (mid, hi) } else { (lo, mid) };
        (0..50).find_map(|_| {
            let y = rng.random_range(near + w / 2.0..far - w / 2.0);
            let z = rng.random_range(0.45..1.80);
            let b = [y - w / 2.0 - 0.01, y + w / 2.0 + 0.01, z - h / 2.0 - 0.01, z + h / 2.0 + 0.01];
            let free = boxes.iter().chain(placed).all(|q| b[1] < q[0] || b[0] > q[1] || b[3] < q[2] || b[2] > q[3]);
            free.then_some((y, z))
        })
    };
    let label = MarkKind::Decoy.size();
    if let Some((y, z)) = spot(rng, label.width_m, label.height_m, &placed) {
        let id = rng.random_range(1..=60);
        let material = d.add_material(
            Material::glossy([1.0; 3], 0.06, 30.0).with_texture(TextureDesc::Mark { mark: MarkKind::Decoy, id }),
        );
        let centre = Point3::new(places.leaf_x - PRINT_PROUD, y, z);
        d.add(Shape::Quad { width: label.width_m, height: label.height_m }, material, facing(centre)?);
        placed.push([
            y - label.width_m / 2.0,
            y + label.width_m / 2.0,
            z - label.height_m / 2.0,
            z + label.height_m / 2.0,
        ]);
        out.push(item(out.len() + 1, "sticker", "door", centre, label.width_m, label.height_m)?);
    }
    let r = rng.random_range(0.025..=0.04);
    if let Some((y, z)) = spot(rng, 2.0 * r, 2.0 * r, &placed) {
        let colour =
            [[0.75, 0.08, 0.06], [0.85, 0.70, 0.05], [0.08, 0.45, 0.12], [0.06, 0.18, 0.65]][rng.random_range(0..4)];
        let material = d.add_material(Material::glossy(colour, 0.06, 30.0));
        let centre = Point3::new(places.leaf_x - PRINT_PROUD, y, z);
        d.add(Shape::Disc { radius: r }, material, facing(centre)?);
        out.push(item(out.len() + 1, "sticker", "door", centre, 2.0 * r, 2.0 * r)?);
    }
    // The poster and the second switch on the wall beyond the hinge-side post.
    let s = places.hinge_side;
    let (pw, ph) = (0.42, 0.28);
    let y = places.hinge_wall_y + s * (rng.random_range(0.10..=0.30) + pw / 2.0);
    let z = rng.random_range(1.35..=1.60);
    let id = rng.random_range(61..=120);
    let material =
        d.add_material(Material::matte([1.0; 3]).with_texture(TextureDesc::Mark { mark: MarkKind::Decoy, id }));
    let centre = Point3::new(places.wall_x - PRINT_PROUD, y, z);
    d.add(Shape::Quad { width: pw, height: ph }, material, facing(centre)?);
    out.push(item(out.len() + 1, "poster", "wall", centre, pw, ph)?);
    let y = places.hinge_wall_y + s * (rng.random_range(0.10..=0.25) + 0.04);
    let z = rng.random_range(0.95..=1.10);
    let mut gt = GtObject::new(out.len() as u32 + 1, "distractor", facing(Point3::origin())?);
    gt.attributes.insert("kind".into(), serde_json::json!("light_switch"));
    gt.attributes.insert("on".into(), serde_json::json!("wall"));
    out.push(light_switch(d, plastic, places.wall_x, y, z, gt)?);
    Ok(out)
}

/// Ground truth of a flat distractor centred at `centre`, facing the robot.
fn item(obj_id: usize, kind: &str, on: &str, centre: Point3, w: f64, h: f64) -> Result<GtItem, SimError> {
    let mut gt = GtObject::new(obj_id as u32, "distractor", facing(centre)?);
    gt.attributes.insert("kind".into(), serde_json::json!(kind));
    gt.attributes.insert("on".into(), serde_json::json!(on));
    gt.attributes.insert("width_m".into(), serde_json::json!(w));
    gt.attributes.insert("height_m".into(), serde_json::json!(h));
    let mut item = GtItem::new(gt);
    item.points.insert("centre".into(), centre);
    item.corners = rect_corners(&centre, w, h);
    Ok(item)
}
