//! Seed 001: door parts (handle, lock covers with keyholes, doorplate) and a light switch beside
//! the door, seen by a Kinect v1 on a robot's head and by a narrow 2D camera on its arm (Velma:
//! 640×480 Kinect with 57°/62° HFOV, Prosilica GC1290C 1280×960 with a 12 mm lens, 23° HFOV, §VI).
//!
//! Base frame: the robot base on the floor, x forward (towards the wall), y left, z up. The wall's
//! front surface is the plane x = `wall_distance_m`; the door opening is centred at y =
//! `door_offset_m` (± seeded jitter), the leaf recessed 2 cm behind the wall surface in an opening
//! framed by two vertical posts and a lintel (casing 7 cm wide, 1.5 cm proud of the wall): the
//! posts are the two strong near-vertical lines the paper's Hough step selects (§V-A). The handle
//! (a lever or a round knob on a rosette), the lock covers and the doorplate (printed `ROOM nnn`)
//! are on the leaf, on the side away from the hinges (`handle_side`); the light switch is on the
//! wall beside the post on the handle side.
//!
//! Lock covers are the four designs A–D of `sightline_marks::LockDesign` (the paper's Fig. 8/9
//! locks), textured with the same artwork the door application teaches from
//! (`sightline_marks::lock_cover_image`): a prism of the design's outline and thickness (6–8 mm)
//! on the leaf, the keyhole cut through it with the lock's dark interior behind. One cover of
//! `lock_design` under the handle, or several (`locks=A,C`, as on the paper's test door, Fig. 8)
//! in a row from the latch side towards the hinges, `lock_spacing_m` apart.
//!
//! Object frames of every part (and of `door_plane`): origin at the centre of the part's front
//! surface, x to the right as the robot sees the door (world −y), y up (world z), z out of the door
//! towards the robot (world −x). `keyhole`'s point is the centre of the keyhole's round bit, on the
//! cover's front surface, `thickness_m` in front of the leaf — where a key goes in (the paper's
//! Fig. 9 marks).
//!
//! Cameras (`camera`): `head` — Kinect v1 color + depth at `head_height_m` (1.5–1.7 m for Velma's
//! head) looking at (wall, door centre, `head_target_height_m`); `arm` — color only, its optical
//! axis along the door normal through `arm_target` at `arm_distance_m` (as the paper requires for
//! the close view, §II), optionally turned by `arm_yaw_deg` / `arm_pitch_deg`, or placed anywhere
//! with `arm_eye` and `arm_look_at` (base frame, metres).
//!
//! Each frame index of a door scene is a different door, except in scan mode (`scan=true`,
//! [`scan`]): one door for the whole scene, seen by the head's successive scans and then by the
//! arm camera at each part. `cell=random` draws the door itself ([`random`]); `distractors`
//! (on by default in scan mode) adds stickers, a poster and a second switch ([`distractors`]).

mod distractors;
mod random;
mod scan;

use super::{CellScene, GtItem, check_range, frame_seed, kinect_v1_rig, look_at};
use crate::desc::{Light, Material, SceneDesc, Shape, TextureDesc};
use crate::sensor::color::ColorSensor;
use crate::sensor::depth::DepthModel;
use crate::{CameraDesc, CellKind, SimError};
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sightline_geometry::{Distortion, PinholeCamera, Point3, RigidTransform, Vector3};
use sightline_marks::{KEYHOLE, LockDesign};
use sightline_scene::GtObject;

/// Parts that can be left out with `parts`.
const PARTS: [&str; 4] = ["handle", "lock", "doorplate", "light_switch"];
/// What the arm camera can look at.
const TARGETS: [&str; 7] = ["keyhole", "lock", "handle", "doorplate", "light_switch", "door", "frame"];

/// Knobs of the door cell (all settable by name as `key=value`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DoorConfig {
    /// `head` (Kinect v1 color + depth) or `arm` (1280×960 color, 23° HFOV).
    pub camera: String,
    /// What the arm camera looks at: keyhole, lock, handle, doorplate, light_switch, door, frame.
    pub arm_target: String,
    /// Arm camera distance from its target along the door normal, metres.
    pub arm_distance_m: f64,
    /// Arm camera turned about the vertical through the target, degrees (+ = from the left).
    pub arm_yaw_deg: f64,
    /// Arm camera raised about the horizontal through the target, degrees (+ = from above).
    pub arm_pitch_deg: f64,
    /// Explicit arm camera position (base frame, 3 numbers); empty = from the target knobs.
    pub arm_eye: Vec<f64>,
    /// Explicit arm camera look-at point (base frame, 3 numbers); needs `arm_eye`.
    pub arm_look_at: Vec<f64>,
    /// Distance from the robot base to the wall surface, metres.
    pub wall_distance_m: f64,
    /// Lateral position of the door centre, metres (+ = left).
    pub door_offset_m: f64,
    /// Door leaf width, metres.
    pub door_width_m: f64,
    /// Door leaf height, metres.
    pub door_height_m: f64,
    /// `right` or `left`: the side of the handle and lock as the robot sees the door.
    pub handle_side: String,
    /// Height of the handle axis above the floor, metres.
    pub handle_height_m: f64,
    /// Height of the keyhole above the floor, metres.
    pub lock_height_m: f64,
    /// Height of the doorplate centre, metres.
    pub doorplate_height_m: f64,
    /// Height of the light switch centre, metres.
    pub switch_height_m: f64,
    /// Gap between the door post and the light switch edge, metres.
    pub switch_gap_m: f64,
    /// Parts present (handle, lock, doorplate, light_switch).
    pub parts: Vec<String>,
    /// Seeded jitter of the door position and the part heights, uniform ±, metres.
    pub jitter_m: f64,
    /// Head camera height above the floor, metres.
    pub head_height_m: f64,
    /// Height of the head camera's look-at point on the wall, metres.
    pub head_target_height_m: f64,
    /// `N` (room light), `dim`, or `side_lamp` (a lamp to the side: strong gradient, glare on metal).
    pub lighting: String,
    /// `brass` or `steel` fittings; empty = chosen by seed.
    pub metal: String,
    /// `kinect_v1` or `ideal` (head camera).
    pub depth_model: String,
    /// Store depth PNGs as raw 11-bit Kinect values (else millimetres).
    pub raw_depth: bool,
    /// Color exposure (radiance that saturates = 1/exposure).
    pub exposure: f64,
    /// Sensor noise on or off.
    pub noise: bool,
    /// Optical blur σ, pixels.
    pub blur_px: f64,
    /// Scale of both cameras' image size (1 = the papers' cameras; smaller for fast tests).
    pub image_scale: f64,
    /// `lever` or `knob`: the handle's type.
    pub handle: String,
    /// Design (A, B, C or D) of the one lock cover when `locks` is empty.
    pub lock_design: String,
    /// Several lock covers in a row at `lock_height_m` (designs, e.g. `A,C`); empty = one of
    /// `lock_design`.
    pub locks: Vec<String>,
    /// Distance between the keyholes of neighbouring covers in `locks`, metres.
    pub lock_spacing_m: f64,
    /// Scan mode: one door for the whole scene, head scans then arm views ([`scan`]).
    pub scan: bool,
    /// Head target height of the first scan (the door's top), metres.
    pub scan_top_m: f64,
    /// Head target height of the last scan, metres.
    pub scan_bottom_m: f64,
    /// Largest step between successive head target heights, metres.
    pub scan_step_m: f64,
    /// `fixed` (the knobs as given) or `random` (the door drawn from the seed, [`random`]).
    pub cell: String,
    /// Stickers, a poster and a second switch ([`distractors`]); unset = on in scan mode only.
    pub distractors: Option<bool>,
}

impl Default for DoorConfig {
    fn default() -> Self {
        Self {
            camera: "head".into(),
            arm_target: "keyhole".into(),
            arm_distance_m: 0.30,
            arm_yaw_deg: 0.0,
            arm_pitch_deg: 0.0,
            arm_eye: Vec::new(),
            arm_look_at: Vec::new(),
            wall_distance_m: 1.8,
            door_offset_m: 0.0,
            door_width_m: 0.90,
            door_height_m: 2.0,
            handle_side: "right".into(),
            handle_height_m: 1.05,
            lock_height_m: 0.93,
            doorplate_height_m: 1.55,
            switch_height_m: 1.10,
            switch_gap_m: 0.12,
            parts: PARTS.iter().map(|p| p.to_string()).collect(),
            jitter_m: 0.02,
            head_height_m: 1.6,
            head_target_height_m: 1.1,
            lighting: "N".into(),
            metal: String::new(),
            depth_model: "kinect_v1".into(),
            raw_depth: true,
            exposure: 1.3,
            noise: true,
            blur_px: 0.6,
            image_scale: 1.0,
            handle: "lever".into(),
            lock_design: "A".into(),
            locks: Vec::new(),
            lock_spacing_m: 0.12,
            scan: false,
            scan_top_m: 2.0,
            scan_bottom_m: 0.3,
            scan_step_m: 0.3,
            cell: "fixed".into(),
            distractors: None,
        }
    }
}

/// Casing (frame post) width and how far it stands proud of the wall, metres.
const POST_W: f64 = 0.07;
const POST_PROUD: f64 = 0.015;
/// Door leaf recess behind the wall surface and thickness, metres.
const LEAF_RECESS: f64 = 0.02;
const LEAF_T: f64 = 0.04;
/// Lever handle: length, square section, standoff of its axis from the leaf, rosette radius.
const LEVER_L: f64 = 0.13;
const LEVER_S: f64 = 0.018;
const LEVER_STANDOFF: f64 = 0.055;
const ROSETTE_R: f64 = 0.026;
/// Round knob: neck length from the leaf, knob radius and depth, metres (a 54 mm knob 75 mm out).
const KNOB_NECK: f64 = 0.035;
const KNOB_R: f64 = 0.027;
const KNOB_DEPTH: f64 = 0.040;
/// Doorplate and switch sizes, metres.
const SIGN_W: f64 = 0.16;
const SIGN_H: f64 = 0.055;
const SIGN_T: f64 = 0.003;
const SWITCH_W: f64 = 0.080;
const SWITCH_T: f64 = 0.010;
const ROCKER_W: f64 = 0.036;
const ROCKER_H: f64 = 0.050;
const ROCKER_T: f64 = 0.005;

impl DoorConfig {
    /// The defaults with `key=value` overrides applied and checked.
    pub fn from_overrides(overrides: &[(String, String)]) -> Result<Self, SimError> {
        let config: Self = crate::knobs::apply("door", &Self::default(), overrides)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every knob's range.
    pub fn validate(&self) -> Result<(), SimError> {
        let one_of = |key: &str, value: &str, allowed: &[&str]| {
            if allowed.contains(&value) {
                Ok(())
            } else {
                Err(SimError::bad(key, value, format!("expected one of {}", allowed.join(", "))))
            }
        };
        one_of("camera", &self.camera, &["head", "arm"])?;
        one_of("arm_target", &self.arm_target, &TARGETS)?;
        one_of("handle_side", &self.handle_side, &["right", "left"])?;
        one_of("lighting", &self.lighting, &["N", "dim", "side_lamp"])?;
        one_of("metal", &self.metal, &["", "brass", "steel"])?;
        one_of("depth_model", &self.depth_model, &["kinect_v1", "ideal"])?;
        one_of("handle", &self.handle, &["lever", "knob"])?;
        one_of("cell", &self.cell, &["fixed", "random"])?;
        for (key, design) in
            std::iter::once(("lock_design", &self.lock_design)).chain(self.locks.iter().map(|l| ("locks", l)))
        {
            if LockDesign::from_name(design).is_none() {
                return Err(SimError::bad(key, design, "expected a lock design A, B, C or D"));
            }
        }
        check_range("lock_spacing_m", self.lock_spacing_m, 0.03, 0.5)?;
        check_range("scan_top_m", self.scan_top_m, 0.2, 2.5)?;
        check_range("scan_bottom_m", self.scan_bottom_m, 0.0, self.scan_top_m)?;
        check_range("scan_step_m", self.scan_step_m, 0.05, 2.5)?;
        for p in &self.parts {
            one_of("parts", p, &PARTS)?;
        }
        check_range("arm_distance_m", self.arm_distance_m, 0.08, 3.0)?;
        check_range("arm_yaw_deg", self.arm_yaw_deg, -70.0, 70.0)?;
        check_range("arm_pitch_deg", self.arm_pitch_deg, -70.0, 70.0)?;
        for (key, v) in [("arm_eye", &self.arm_eye), ("arm_look_at", &self.arm_look_at)] {
            if !(v.is_empty() || v.len() == 3 && v.iter().all(|x| x.is_finite())) {
                return Err(SimError::bad(key, format!("{v:?}"), "expected 3 finite numbers x,y,z or nothing"));
            }
        }
        if self.arm_eye.is_empty() != self.arm_look_at.is_empty() {
            return Err(SimError::bad(
                "arm_look_at",
                format!("{:?}", self.arm_look_at),
                "arm_eye and arm_look_at are given together",
            ));
        }
        check_range("wall_distance_m", self.wall_distance_m, 0.5, 4.0)?;
        check_range("door_offset_m", self.door_offset_m, -1.0, 1.0)?;
        check_range("door_width_m", self.door_width_m, 0.6, 1.3)?;
        check_range("door_height_m", self.door_height_m, 1.8, 2.4)?;
        let top = self.door_height_m - 0.1;
        check_range("handle_height_m", self.handle_height_m, 0.3, top)?;
        check_range("lock_height_m", self.lock_height_m, 0.3, top)?;
        check_range("doorplate_height_m", self.doorplate_height_m, 0.3, top)?;
        check_range("switch_height_m", self.switch_height_m, 0.3, 2.2)?;
        check_range("switch_gap_m", self.switch_gap_m, 0.02, 1.0)?;
        check_range("jitter_m", self.jitter_m, 0.0, 0.1)?;
        check_range("head_height_m", self.head_height_m, 1.0, 2.2)?;
        check_range("head_target_height_m", self.head_target_height_m, 0.0, 2.5)?;
        check_range("exposure", self.exposure, 0.01, 100.0)?;
        check_range("blur_px", self.blur_px, 0.0, 10.0)?;
        check_range("image_scale", self.image_scale, 0.05, 1.0)?;
        let has = |p: &str| self.parts.iter().any(|q| q == p);
        if has("handle") && has("lock") {
            // Every cover's outline clears the rosette by 5 mm (the seeded jitter aside).
            for design in self.lock_designs() {
                let c = design.cover();
                let (top, bottom) =
                    (self.lock_height_m + c.keyhole_m[1], self.lock_height_m + c.keyhole_m[1] - c.height_m);
                let (r_top, r_bottom) =
                    (self.handle_height_m + ROSETTE_R + 0.005, self.handle_height_m - ROSETTE_R - 0.005);
                if top > r_bottom && bottom < r_top {
                    return Err(SimError::bad(
                        "lock_height_m",
                        self.lock_height_m,
                        format!(
                            "lock cover {design} spans {bottom:.3}–{top:.3} m and meets the handle's rosette at {} m",
                            self.handle_height_m
                        ),
                    ));
                }
            }
        }
        if has("lock") {
            let reach = self.lock_spacing_m * (self.lock_designs().len() as f64 - 1.0) + 0.065 + 0.03;
            if reach > self.door_width_m - 0.03 {
                return Err(SimError::bad(
                    "locks",
                    self.locks.join(","),
                    format!(
                        "{} covers {} m apart do not fit on a {} m leaf",
                        self.locks.len(),
                        self.lock_spacing_m,
                        self.door_width_m
                    ),
                ));
            }
        }
        let needs = match self.arm_target.as_str() {
            "keyhole" => "lock",
            "light_switch" => "light_switch",
            t @ ("lock" | "handle" | "doorplate") => t,
            _ => "",
        };
        if self.camera == "arm" && self.arm_eye.is_empty() && !needs.is_empty() && !has(needs) {
            return Err(SimError::bad("arm_target", &self.arm_target, format!("the door has no {needs} (parts)")));
        }
        Ok(())
    }

    /// The lock covers on the door, latch side first.
    fn lock_designs(&self) -> Vec<LockDesign> {
        let names = if self.locks.is_empty() { std::slice::from_ref(&self.lock_design) } else { &self.locks[..] };
        names.iter().filter_map(|n| LockDesign::from_name(n)).collect()
    }

    pub(crate) fn scene(&self, seed: u64, frame_index: usize) -> Result<CellScene, SimError> {
        // One door per scene in scan mode, one per frame otherwise.
        let door_seed = frame_seed(seed, CellKind::Door, if self.scan { 0 } else { frame_index });
        let (config, palette) = if self.cell == "random" {
            let (config, palette) = random::draw(self, door_seed);
            config.validate()?;
            (config, Some(palette))
        } else {
            (self.clone(), None)
        };
        let door = config.build(door_seed, palette)?;
        if self.scan {
            let frames = config.scan_views(&door);
            let count = frames.len();
            let frame = frames.into_iter().nth(frame_index).ok_or_else(|| {
                SimError::bad("frames", frame_index + 1, format!("the scan of this door has {count} frames"))
            })?;
            return config.shoot(door, frame.view.clone(), Some(&frame));
        }
        let view = if config.camera == "head" {
            View::Head { target_height_m: config.head_target_height_m }
        } else if !config.arm_eye.is_empty() {
            let p = |v: &[f64]| Point3::new(v[0], v[1], v[2]);
            View::ArmFrom { eye: p(&config.arm_eye), look_at: p(&config.arm_look_at) }
        } else {
            View::Arm { target: config.arm_target_point(&door)? }
        };
        config.shoot(door, view, None)
    }

    /// The door with every part, its lights and ground truth (no camera yet); `palette`
    /// replaces the seeded choice of colours (random doors).
    fn build(&self, door_seed: u64, palette: Option<Palette>) -> Result<Door, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(door_seed);
        let jitter = |rng: &mut ChaCha8Rng| {
            if self.jitter_m > 0.0 { rng.random_range(-self.jitter_m..=self.jitter_m) } else { 0.0 }
        };
        let has = |p: &str| self.parts.iter().any(|q| q == p);
        let wx = self.wall_distance_m;
        let door_y = self.door_offset_m + jitter(&mut rng);
        let (dw, dh) = (self.door_width_m, self.door_height_m);
        let handle_z = self.handle_height_m + jitter(&mut rng);
        let lock_z = self.lock_height_m + jitter(&mut rng);
        let sign_z = self.doorplate_height_m + jitter(&mut rng);
        let switch_z = self.switch_height_m + jitter(&mut rng);
        let room: u32 = rng.random_range(100..=499);
        let palette_index = rng.random_range(0..PALETTES.len());
        let brass = match self.metal.as_str() {
            "brass" => true,
            "steel" => false,
            _ => rng.random_bool(0.5),
        };
        let palette = palette.unwrap_or(PALETTES[palette_index]);
        // +1 when the handle is on the robot's right (world −y).
        let side = if self.handle_side == "right" { -1.0 } else { 1.0 };

        let mut d = SceneDesc { background: [0.3, 0.3, 0.32], ..Default::default() };
        let floor = d.add_material(Material::matte([0.32, 0.30, 0.27]).with_texture(TextureDesc::Grain {
            seed: 21,
            texels_u: 64,
            texels_v: 64,
            contrast: 0.12,
        }));
        d.add(Shape::Plane, floor, RigidTransform::identity());
        let wall = d.add_material(Material::matte(palette.wall));
        let post = d.add_material(Material::glossy(palette.casing, 0.05, 20.0));
        let leaf = d.add_material(Material::glossy(palette.leaf, 0.05, 15.0).with_texture(TextureDesc::Grain {
            seed: 22,
            texels_u: 32,
            texels_v: 256,
            contrast: 0.08,
        }));
        let metal_c = if brass { [0.70, 0.52, 0.24] } else { [0.62, 0.62, 0.64] };
        let metal = d.add_material(Material::glossy(metal_c, 0.45, 90.0).with_ir(0.5));
        let cavity = d.add_material(Material::matte([0.015, 0.015, 0.015]).with_ir(0.03));
        let white_plastic = d.add_material(Material::glossy([0.86, 0.86, 0.84], 0.06, 30.0));
        // Wall with the opening: three boxes (left, right, above) 12 cm deep behind x = wx.
        let (wall_t, wall_h, wall_half) = (0.12, 2.8, 2.5);
        let gap = 0.004;
        let (open_l, open_r) = (door_y + dw / 2.0 + gap, door_y - dw / 2.0 - gap);
        let open_top = dh + 0.01;
        let wall_box = |d: &mut SceneDesc, y0: f64, y1: f64, z0: f64, z1: f64| {
            d.add(
                Shape::Box { size: [wall_t, (y1 - y0).abs(), z1 - z0] },
                wall,
                RigidTransform::from_translation(Vector3::new(wx + wall_t / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0)),
            )
        };
        wall_box(&mut d, open_l, door_y + wall_half, 0.0, wall_h);
        wall_box(&mut d, door_y - wall_half, open_r, 0.0, wall_h);
        wall_box(&mut d, open_r, open_l, open_top, wall_h);
        // Casing: two posts and a lintel, proud of the wall.
        let post_h = open_top + POST_W;
        let mut post_inner = Vec::new();
        for (s, edge) in [(1.0, open_l), (-1.0, open_r)] {
            let y = edge + s * POST_W / 2.0;
            d.add(
                Shape::Box { size: [POST_PROUD, POST_W, post_h] },
                post,
                RigidTransform::from_translation(Vector3::new(wx - POST_PROUD / 2.0, y, post_h / 2.0)),
            );
            post_inner.push(edge);
        }
        d.add(
            Shape::Box { size: [POST_PROUD, open_l - open_r + 2.0 * POST_W, POST_W] },
            post,
            RigidTransform::from_translation(Vector3::new(wx - POST_PROUD / 2.0, door_y, open_top + POST_W / 2.0)),
        );
        // Leaf, recessed; its front surface is the door plane.
        let leaf_x = wx + LEAF_RECESS;
        let leaf_bottom = 0.008;
        d.add(
            Shape::Box { size: [LEAF_T, dw, dh - leaf_bottom] },
            leaf,
            RigidTransform::from_translation(Vector3::new(leaf_x + LEAF_T / 2.0, door_y, (dh + leaf_bottom) / 2.0)),
        );
        let mut items = Vec::new();
        let mut gt_plane = GtObject::new(1, "door_plane", facing(Point3::new(leaf_x, door_y, dh / 2.0))?);
        gt_plane.attributes.insert("width_m".into(), serde_json::json!(dw));
        gt_plane.attributes.insert("height_m".into(), serde_json::json!(dh));
        gt_plane.attributes.insert("normal".into(), serde_json::json!([-1.0, 0.0, 0.0]));
        // Plane n·p = d with n towards the robot: −x = −leaf_x.
        gt_plane.attributes.insert("plane".into(), serde_json::json!([-1.0, 0.0, 0.0, -leaf_x]));
        gt_plane.attributes.insert("handle_side".into(), serde_json::json!(self.handle_side));
        gt_plane.attributes.insert("wall_distance_m".into(), serde_json::json!(wx));
        let mut plane = GtItem::new(gt_plane);
        let (yl, yr) = (door_y + dw / 2.0, door_y - dw / 2.0);
        plane.corners = vec![
            Point3::new(leaf_x, yl, dh),
            Point3::new(leaf_x, yr, dh),
            Point3::new(leaf_x, yr, leaf_bottom),
            Point3::new(leaf_x, yl, leaf_bottom),
        ];
        plane.points.insert("centre".into(), Point3::new(leaf_x, door_y, dh / 2.0));
        // The inner edges of the posts, at the casing's front, floor to lintel: the frame lines.
        for (name, y) in [("frame_left", post_inner[0]), ("frame_right", post_inner[1])] {
            plane.points.insert(format!("{name}_top"), Point3::new(wx - POST_PROUD, y, open_top));
            plane.points.insert(format!("{name}_bottom"), Point3::new(wx - POST_PROUD, y, 0.0));
        }
        items.push(plane);

        // Fittings sit this far from the leaf's latch edge.
        let fitting_y = door_y + side * (dw / 2.0 - 0.065);
        let front = leaf_x;
        if has("handle") {
            d.add(
                Shape::Cylinder { radius: ROSETTE_R, height: 0.010 },
                metal,
                facing(Point3::new(front - 0.005, fitting_y, handle_z))?,
            );
            let mut gt;
            let mut points = Vec::new();
            // Bounding rectangle of the handle as the robot sees it: lateral extent, height, depth.
            let (y0, y1, height, front_of_handle);
            if self.handle == "knob" {
                d.add(
                    Shape::Cylinder { radius: 0.009, height: KNOB_NECK },
                    metal,
                    facing(Point3::new(front - KNOB_NECK / 2.0, fitting_y, handle_z))?,
                );
                d.add(
                    Shape::Ellipsoid { radii: [KNOB_R, KNOB_R, KNOB_DEPTH / 2.0] },
                    metal,
                    facing(Point3::new(front - KNOB_NECK - KNOB_DEPTH / 2.0, fitting_y, handle_z))?,
                );
                front_of_handle = front - KNOB_NECK - KNOB_DEPTH;
                let centre = Point3::new(front_of_handle, fitting_y, handle_z);
                gt = GtObject::new(1, "door_handle", facing(centre)?);
                gt.attributes.insert("knob_radius_m".into(), serde_json::json!(KNOB_R));
                gt.attributes.insert("standoff_m".into(), serde_json::json!(KNOB_NECK + KNOB_DEPTH));
                points.push(("centre", centre));
                points.push(("grip", centre));
                (y0, y1, height) = (fitting_y + KNOB_R, fitting_y - KNOB_R, 2.0 * KNOB_R);
            } else {
                d.add(
                    Shape::Cylinder { radius: 0.009, height: LEVER_STANDOFF },
                    metal,
                    facing(Point3::new(front - LEVER_STANDOFF / 2.0, fitting_y, handle_z))?,
                );
                // The lever points from the rosette towards the hinges.
                let centre = Point3::new(front - LEVER_STANDOFF, fitting_y, handle_z);
                let lever_mid = Point3::new(centre.x, fitting_y - side * (LEVER_L / 2.0 - LEVER_S / 2.0), handle_z);
                d.add(Shape::Box { size: [LEVER_L, LEVER_S, LEVER_S] }, metal, facing(lever_mid)?);
                front_of_handle = centre.x - LEVER_S / 2.0;
                gt = GtObject::new(1, "door_handle", facing(Point3::new(front_of_handle, fitting_y, handle_z))?);
                gt.attributes.insert("lever_length_m".into(), serde_json::json!(LEVER_L));
                gt.attributes.insert("lever_section_m".into(), serde_json::json!(LEVER_S));
                gt.attributes.insert("standoff_m".into(), serde_json::json!(LEVER_STANDOFF + LEVER_S / 2.0));
                points.push(("centre", Point3::new(front_of_handle, fitting_y, handle_z)));
                points.push(("grip", Point3::new(front_of_handle, lever_mid.y, handle_z)));
                (y0, y1, height) =
                    (fitting_y + side * ROSETTE_R, fitting_y - side * (LEVER_L - LEVER_S / 2.0), 2.0 * ROSETTE_R);
            }
            gt.attributes.insert("handle_type".into(), serde_json::json!(self.handle));
            gt.attributes.insert("rosette_radius_m".into(), serde_json::json!(ROSETTE_R));
            gt.attributes.insert("width_m".into(), serde_json::json!((y0 - y1).abs()));
            gt.attributes.insert("height_m".into(), serde_json::json!(height));
            gt.attributes.insert("axis_height_m".into(), serde_json::json!(handle_z));
            gt.attributes.insert("metal".into(), serde_json::json!(if brass { "brass" } else { "steel" }));
            let mut item = GtItem::new(gt);
            for (name, p) in points {
                item.points.insert(name.into(), p);
            }
            let c = Point3::new(front_of_handle, (y0 + y1) / 2.0, handle_z);
            item.corners = rect_corners(&c, (y0 - y1).abs(), height);
            items.push(item);
        }
        if has("lock") {
            for (k, design) in self.lock_designs().into_iter().enumerate() {
                // Keyholes in a row from the latch side towards the hinges.
                let key_y = fitting_y - side * self.lock_spacing_m * k as f64;
                items.extend(lock_cover(&mut d, design, k as u32 + 1, front, key_y, lock_z, cavity)?);
            }
        }
        if has("doorplate") {
            let centre = Point3::new(front - SIGN_T, door_y, sign_z);
            let text = format!("ROOM {room}");
            let object =
                d.add_material(Material::glossy([1.0; 3], 0.08, 40.0).with_texture(sign_texture(&text, brass)));
            d.add(
                Shape::Box { size: [SIGN_W, SIGN_H, SIGN_T] },
                object,
                facing(Point3::new(front - SIGN_T / 2.0, door_y, sign_z))?,
            );
            let mut gt = GtObject::new(1, "doorplate", facing(centre)?);
            gt.attributes.insert("width_m".into(), serde_json::json!(SIGN_W));
            gt.attributes.insert("height_m".into(), serde_json::json!(SIGN_H));
            gt.attributes.insert("text".into(), serde_json::json!(text));
            let mut item = GtItem::new(gt);
            item.points.insert("centre".into(), centre);
            item.corners = rect_corners(&centre, SIGN_W, SIGN_H);
            items.push(item);
        }
        // The casing's outer edge on the handle side and on the hinge side.
        let outer_edge = |s: f64| if s < 0.0 { open_r - POST_W } else { open_l + POST_W };
        if has("light_switch") {
            // On the wall beside the post on the handle side.
            let y = outer_edge(side) + side * (self.switch_gap_m + SWITCH_W / 2.0);
            items.push(light_switch(
                &mut d,
                white_plastic,
                wx,
                y,
                switch_z,
                GtObject::new(1, "light_switch", facing(Point3::origin())?),
            )?);
        }
        if self.distractors.unwrap_or(self.scan) {
            let mut rng = crate::noise::rng(door_seed, crate::noise::Stream::Scene, DISTRACTOR_STREAM);
            let leaf_span = (door_y - dw / 2.0 + 0.03, door_y + dw / 2.0 - 0.03);
            let places = distractors::Places {
                wall_x: wx,
                leaf_x,
                leaf_span,
                hinge_side: -side,
                hinge_wall_y: outer_edge(-side),
            };
            items.extend(distractors::add(&mut d, &mut rng, &places, &items, white_plastic)?);
        }

        // Lights.
        match self.lighting.as_str() {
            "dim" => {
                d.lights.push(Light::Ambient { irradiance: [0.10, 0.10, 0.10] });
                d.lights.push(Light::Directional {
                    direction: Vector3::new(0.6, 0.15, -0.8),
                    irradiance: [0.22, 0.21, 0.20],
                    shadows: true,
                });
            }
            "side_lamp" => {
                d.lights.push(Light::Ambient { irradiance: [0.15, 0.15, 0.16] });
                d.lights.push(Light::Point {
                    position: Point3::new(wx - 0.9, door_y - side * 1.3, 1.9),
                    intensity: [1.6, 1.5, 1.3],
                    shadows: true,
                });
            }
            _ => {
                d.lights.push(Light::Ambient { irradiance: [0.30, 0.30, 0.30] });
                d.lights.push(Light::Directional {
                    direction: Vector3::new(0.6, 0.15, -0.8),
                    irradiance: [0.50, 0.50, 0.48],
                    shadows: true,
                });
            }
        }
        let frame_y = if self.handle_side == "right" { open_r } else { open_l };
        Ok(Door { desc: d, items, door_y, leaf_x, frame_y })
    }

    /// The scene of `door` seen by one camera; `scan` labels the frames of a scan.
    fn shoot(&self, door: Door, view: View, scan: Option<&scan::ScanFrame>) -> Result<CellScene, SimError> {
        let Door { desc, mut items, door_y, .. } = door;
        let sensor = ColorSensor {
            exposure: self.exposure as f32,
            noise: self.noise,
            blur_px: self.blur_px as f32,
            ..ColorSensor::default()
        };
        let scale = |intr: PinholeCamera| -> PinholeCamera {
            if self.image_scale >= 1.0 {
                return intr;
            }
            let (w, h) = (
                ((intr.width as f64 * self.image_scale).round() as u32).max(8),
                ((intr.height as f64 * self.image_scale).round() as u32).max(8),
            );
            let (sx, sy) = (w as f64 / intr.width as f64, h as f64 / intr.height as f64);
            PinholeCamera::new(w, h, intr.fx * sx, intr.fy * sy, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0)
                .with_distortion(intr.distortion)
        };
        let (camera, color, depth) = match view {
            View::Head { target_height_m } => {
                let eye = Point3::new(0.0, door_y, self.head_height_m);
                let target = Point3::new(self.wall_distance_m, door_y, target_height_m);
                let model = if self.depth_model == "ideal" { DepthModel::Ideal } else { DepthModel::kinect_v1() };
                let (mut color, mut depth) = kinect_v1_rig(look_at(eye, target, Vector3::z())?, model, self.raw_depth);
                color.intrinsics = scale(color.intrinsics);
                depth.camera.intrinsics = scale(depth.camera.intrinsics);
                ("head", color, Some(depth))
            }
            View::Arm { target } => {
                let (yaw, pitch) = (self.arm_yaw_deg.to_radians(), self.arm_pitch_deg.to_radians());
                let towards = Vector3::new(-pitch.cos() * yaw.cos(), pitch.cos() * yaw.sin(), pitch.sin());
                let pose = look_at(target + towards * self.arm_distance_m, target, Vector3::z())?;
                ("arm", CameraDesc { intrinsics: scale(arm_camera()), world_from_camera: pose }, None)
            }
            View::ArmFrom { eye, look_at: target } => {
                let pose = look_at(eye, target, Vector3::z())?;
                ("arm", CameraDesc { intrinsics: scale(arm_camera()), world_from_camera: pose }, None)
            }
        };
        let sensor = if camera == "arm" { ColorSensor { full_well_e: 10_000.0, ..sensor } } else { sensor };
        for item in &mut items {
            item.gt.attributes.insert("camera".into(), serde_json::json!(camera));
        }
        if let Some(frame) = scan {
            scan::label(&mut items, frame);
        }
        Ok(CellScene { desc, color, sensor, depth, items })
    }

    /// World point the arm camera looks at (`frame`: on the handle-side post's inner edge at the
    /// head target height; `door`: the leaf centre).
    fn arm_target_point(&self, door: &Door) -> Result<Point3, SimError> {
        let point = |class: &str, name: &str| {
            door.point(class, 1, name).ok_or_else(|| {
                SimError::bad("arm_target", &self.arm_target, format!("the door has no {class} (parts)"))
            })
        };
        match self.arm_target.as_str() {
            "keyhole" => point("lock", "keyhole"),
            "lock" => point("lock", "centre"),
            "handle" => point("door_handle", "centre"),
            "doorplate" => point("doorplate", "centre"),
            "light_switch" => point("light_switch", "centre"),
            "frame" => Ok(Point3::new(self.wall_distance_m - POST_PROUD, door.frame_y, self.head_target_height_m)),
            _ => Ok(Point3::new(door.leaf_x, door.door_y, self.door_height_m / 2.0)),
        }
    }
}

/// Colours of a door cell, linear RGB.
#[derive(Debug, Clone, Copy)]
pub(super) struct Palette {
    wall: [f32; 3],
    casing: [f32; 3],
    leaf: [f32; 3],
}

/// The fixed cell's three colour schemes (the seed picks one).
const PALETTES: [Palette; 3] = [
    Palette { wall: [0.78, 0.76, 0.70], casing: [0.12, 0.08, 0.05], leaf: [0.55, 0.36, 0.20] },
    Palette { wall: [0.70, 0.72, 0.74], casing: [0.85, 0.85, 0.83], leaf: [0.35, 0.22, 0.12] },
    Palette { wall: [0.80, 0.74, 0.62], casing: [0.30, 0.20, 0.12], leaf: [0.82, 0.82, 0.80] },
];

/// Stream index of the distractors' draws (`noise::rng` with `Stream::Scene`).
const DISTRACTOR_STREAM: u64 = 0xD157;

/// A built door before a camera looks at it.
struct Door {
    desc: SceneDesc,
    items: Vec<GtItem>,
    /// Lateral position of the door centre, metres.
    door_y: f64,
    /// The leaf's front surface (the door plane), x in metres.
    leaf_x: f64,
    /// The inner edge of the post on the handle side, y in metres.
    frame_y: f64,
}

impl Door {
    /// The named point of the ground-truth item `class` / `obj_id`.
    fn point(&self, class: &str, obj_id: u32, name: &str) -> Option<Point3> {
        self.items
            .iter()
            .find(|i| i.gt.class == class && i.gt.obj_id == obj_id)
            .and_then(|i| i.points.get(name).copied())
    }
}

/// What one frame's camera is.
#[derive(Debug, Clone)]
enum View {
    /// The head's Kinect looking at the door centre at this height.
    Head { target_height_m: f64 },
    /// The arm camera along the door normal (turned by `arm_yaw_deg` / `arm_pitch_deg`) through
    /// this point, `arm_distance_m` away.
    Arm { target: Point3 },
    /// The arm camera placed explicitly.
    ArmFrom { eye: Point3, look_at: Point3 },
}

/// A frame facing the robot at a point: x right (world −y), y up, z towards the robot.
fn facing(p: Point3) -> Result<RigidTransform, SimError> {
    Ok(RigidTransform::from_matrix_parts(
        Matrix3::from_columns(&[-Vector3::y(), Vector3::z(), -Vector3::x()]),
        p.coords,
    )?)
}

/// A lock cover of `design` on the leaf whose front is x = `leaf_x`, its keyhole at (`key_y`,
/// `key_z`), the lock's dark interior behind the keyhole: the `lock` and `keyhole` ground truth.
fn lock_cover(
    d: &mut SceneDesc,
    design: LockDesign,
    obj_id: u32,
    leaf_x: f64,
    key_y: f64,
    key_z: f64,
    cavity: usize,
) -> Result<[GtItem; 2], SimError> {
    let c = design.cover();
    let cover_front = leaf_x - c.thickness_m;
    // Bounding-box centre: the keyhole is keyhole_m from its top-left corner (x right = world −y).
    let (centre_y, centre_z) = (key_y + c.keyhole_m[0] - c.width_m / 2.0, key_z + c.keyhole_m[1] - c.height_m / 2.0);
    // In the cover's frame (x right, y up, from the box centre).
    let key_local = [c.keyhole_m[0] - c.width_m / 2.0, c.height_m / 2.0 - c.keyhole_m[1]];
    let outline = rounded_rect(c.width_m / 2.0, c.height_m / 2.0, c.corner_radius_m);
    let material = d.add_material(
        Material::glossy([1.0; 3], if design == LockDesign::C { 0.08 } else { 0.3 }, 60.0)
            .with_texture(TextureDesc::LockCover { design })
            .with_ir(0.5),
    );
    // Extruded from the leaf towards the robot (the facing frame's +z).
    d.add(
        Shape::Prism { outline, holes: vec![keyhole_outline(key_local[0], key_local[1])], thickness: c.thickness_m },
        material,
        facing(Point3::new(leaf_x, centre_y, centre_z))?,
    );
    let k = KEYHOLE;
    let (cavity_w, cavity_h) = (2.0 * k.bit_radius_m + 0.006, k.bit_radius_m + k.slot_length_m + 0.006);
    d.add(
        Shape::Box { size: [0.0015, cavity_w, cavity_h] },
        cavity,
        RigidTransform::from_translation(Vector3::new(
            leaf_x - 0.001,
            key_y,
            key_z + k.bit_radius_m - k.bit_radius_m / 2.0 - k.slot_length_m / 2.0,
        )),
    );
    let centre = Point3::new(cover_front, centre_y, centre_z);
    let keyhole = Point3::new(cover_front, key_y, key_z);
    let mut gt = GtObject::new(obj_id, "lock", facing(centre)?);
    gt.attributes.insert("design".into(), serde_json::json!(design.name()));
    gt.attributes.insert("brand".into(), serde_json::json!(c.brand));
    gt.attributes.insert("width_m".into(), serde_json::json!(c.width_m));
    gt.attributes.insert("height_m".into(), serde_json::json!(c.height_m));
    gt.attributes.insert("thickness_m".into(), serde_json::json!(c.thickness_m));
    gt.attributes.insert("keyhole_height_m".into(), serde_json::json!(key_z));
    let mut lock = GtItem::new(gt);
    lock.points.insert("centre".into(), centre);
    lock.points.insert("keyhole".into(), keyhole);
    lock.corners = rect_corners(&centre, c.width_m, c.height_m);
    let kh = k.bit_radius_m + k.slot_length_m;
    let key_box_centre = Point3::new(cover_front, key_y, key_z + k.bit_radius_m - kh / 2.0);
    let mut gt = GtObject::new(obj_id, "keyhole", facing(keyhole)?);
    gt.attributes.insert("design".into(), serde_json::json!(design.name()));
    gt.attributes.insert("bit_radius_m".into(), serde_json::json!(k.bit_radius_m));
    gt.attributes.insert("width_m".into(), serde_json::json!(2.0 * k.bit_radius_m));
    gt.attributes.insert("height_m".into(), serde_json::json!(kh));
    gt.attributes.insert("thickness_m".into(), serde_json::json!(c.thickness_m));
    let mut key = GtItem::new(gt);
    key.points.insert("centre".into(), keyhole);
    key.points.insert("keyhole".into(), keyhole);
    key.corners = rect_corners(&key_box_centre, 2.0 * k.bit_radius_m, kh);
    Ok([lock, key])
}

/// A light switch (plate and rocker) on the wall x = `wall_x` centred at (`y`, `z`); `gt` gets
/// its pose, sizes and points.
fn light_switch(
    d: &mut SceneDesc,
    plastic: usize,
    wall_x: f64,
    y: f64,
    z: f64,
    mut gt: GtObject,
) -> Result<GtItem, SimError> {
    let centre = Point3::new(wall_x - SWITCH_T - ROCKER_T, y, z);
    d.add(
        Shape::Box { size: [SWITCH_W, SWITCH_W, SWITCH_T] },
        plastic,
        facing(Point3::new(wall_x - SWITCH_T / 2.0, y, z))?,
    );
    d.add(
        Shape::Box { size: [ROCKER_W, ROCKER_H, ROCKER_T] },
        plastic,
        facing(Point3::new(wall_x - SWITCH_T - ROCKER_T / 2.0, y, z))?,
    );
    gt.base_from_object = facing(centre)?;
    gt.attributes.insert("width_m".into(), serde_json::json!(SWITCH_W));
    gt.attributes.insert("height_m".into(), serde_json::json!(SWITCH_W));
    gt.attributes.insert("rocker_m".into(), serde_json::json!([ROCKER_W, ROCKER_H]));
    let mut item = GtItem::new(gt);
    item.points.insert("centre".into(), centre);
    item.corners = rect_corners(&Point3::new(wall_x - SWITCH_T, y, z), SWITCH_W, SWITCH_W);
    Ok(item)
}

/// The arm camera: 1280×960, 23° horizontal field of view (12 mm lens on a 1/3″ sensor), square
/// pixels, slight barrel distortion.
pub(crate) fn arm_camera() -> PinholeCamera {
    let vfov = 2.0 * ((11.5f64).to_radians().tan() * 960.0 / 1280.0).atan().to_degrees();
    PinholeCamera::from_fov(1280, 960, 23.0, vfov).with_distortion(Distortion { k1: -0.03, ..Default::default() })
}

/// The 4 corners (top-left clockwise, as the robot sees them) of a w × h rectangle on a plane
/// facing the robot, centred at `c`.
fn rect_corners(c: &Point3, w: f64, h: f64) -> Vec<Point3> {
    let (hw, hh) = (w / 2.0, h / 2.0);
    vec![
        Point3::new(c.x, c.y + hw, c.z + hh),
        Point3::new(c.x, c.y - hw, c.z + hh),
        Point3::new(c.x, c.y - hw, c.z - hh),
        Point3::new(c.x, c.y + hw, c.z - hh),
    ]
}

/// A rounded rectangle ring centred at the origin (corner radius `r` up to half a side: a
/// stadium or a disc), without repeated vertices.
fn rounded_rect(hw: f64, hh: f64, r: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for (cx, cy, a0) in
        [(hw - r, hh - r, 0.0), (-hw + r, hh - r, 90.0), (-hw + r, -hh + r, 180.0), (hw - r, -hh + r, 270.0)]
    {
        for k in 0..=12 {
            let a = (a0 + 7.5 * k as f64).to_radians();
            let p = [cx + r * a.cos(), cy + r * a.sin()];
            let repeated = |q: &[f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]) < 1e-9;
            if !(out.last().is_some_and(repeated) || out.len() > 2 && repeated(&out[0])) {
                out.push(p);
            }
        }
    }
    out
}

/// The keyhole of every cover ([`KEYHOLE`]): a round bit centred at (x, y) over a slot
/// widening downwards.
fn keyhole_outline(x: f64, y: f64) -> Vec<[f64; 2]> {
    let k = KEYHOLE;
    let r = k.bit_radius_m;
    let join = -(r * r - k.slot_top_half_width_m * k.slot_top_half_width_m).sqrt();
    let a0 = join.atan2(k.slot_top_half_width_m);
    let a1 = std::f64::consts::PI - a0;
    let n = 24;
    let mut out: Vec<[f64; 2]> = (0..=n)
        .map(|i| {
            let a = a0 + (a1 - a0) * i as f64 / n as f64;
            [x + r * a.cos(), y + r * a.sin()]
        })
        .collect();
    out.push([x - k.slot_bottom_half_width_m, y - k.slot_length_m]);
    out.push([x + k.slot_bottom_half_width_m, y - k.slot_length_m]);
    out
}

/// A printed sign: dark text on a brushed-metal or white plate.
fn sign_texture(text: &str, brass: bool) -> TextureDesc {
    use sightline_marks::font::{GLYPH_H, GLYPH_W, ink};
    let scale = 4usize;
    let chars: Vec<char> = text.chars().collect();
    let cols = chars.len() * (GLYPH_W + 1) + 5;
    let rows = GLYPH_H + 6;
    // Stretch horizontally so the texture has the plate's aspect ratio.
    let (w, h) = ((SIGN_W / SIGN_H * (rows * scale) as f64) as usize, rows * scale);
    let (bg, fg) = if brass { ([196u8, 160, 90], [40u8, 30, 20]) } else { ([235u8, 235, 230], [25u8, 25, 30]) };
    let mut srgb = Vec::with_capacity(w * h * 3);
    for yy in 0..h {
        for xx in 0..w {
            let (col, row) = (xx * cols / w, yy / scale);
            let inked = row >= 3 && col >= 3 && {
                let (c, gc) = ((col - 3) / (GLYPH_W + 1), (col - 3) % (GLYPH_W + 1));
                chars.get(c).is_some_and(|ch| ink(*ch, gc, row - 3))
            };
            srgb.extend_from_slice(if inked { &fg } else { &bg });
        }
    }
    TextureDesc::Pixels { width: w as u32, height: h as u32, srgb }
}
